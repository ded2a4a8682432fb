"""What the plant simulator must do at its edges (auv_plant_sim.simulator).

Families: boundaries (each disturbance is active from exactly its start time: times here are
exact binary fractions, so t == start really happens), measurement (measure() on a plant with
actuator lag reads the plant state, not the actuator's), lag and disturbances (with a lag the
disturbances still act directly on the plant), reset (reset forgets the actuator's memory),
limits (amplitude before rate), defaults (an ideal actuator, no disturbance, no noise),
configuration (immutable; every field validated, the boundaries of the valid ranges accepted).
"""

import dataclasses
import math

from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_plant_sim.simulator import ActuatorConfig, DepthPlanePlant, DisturbanceConfig, NoiseConfig

MODEL = model_from_preset('table1')
DT = 0.25          # exact in binary: k * DT is exact, so the boundary t == start is reached


def make(dt=DT, **kwargs):
    return DepthPlanePlant(MODEL, dt, **kwargs)


# --- boundaries ------------------------------------------------------------------------------

def test_pitch_moment_acts_from_exactly_its_start_time():
    """The step that starts at t == pitch_moment_start already feels the moment; the one
    before does not."""
    plant = make(disturbance=DisturbanceConfig(pitch_moment=5.0, pitch_moment_start=0.5))
    plant.step(0.0)
    plant.step(0.0)                 # steps starting at t = 0 and 0.25: no moment
    assert plant.t == 0.5 and plant.state == (0.0, 0.0, 0.0)
    plant.step(0.0)                 # starts at t = 0.5 exactly
    assert plant.state[0] > 0.0


def test_heave_acts_from_exactly_its_start_time():
    """Depth drifts by w dt per step from the step starting at t == heave_rate_start, and
    measure() reports the heave in depth_rate from that time on."""
    plant = make(disturbance=DisturbanceConfig(heave_rate=0.2, heave_rate_start=0.5))
    depths, rates = [], []
    for _ in range(4):
        rates.append(plant.measure().depth_rate)
        plant.step(0.0)
        depths.append(plant.state[1])
    assert_allclose(depths, [0.0, 0.0, 0.05, 0.1], rtol=0, atol=1e-15)
    assert rates == [0.0, 0.0, 0.2, 0.2]


def test_output_disturbance_shows_from_exactly_its_start_time():
    """measure().depth includes the output disturbance from t == output_depth_start on."""
    plant = make(disturbance=DisturbanceConfig(output_depth=2.0, output_depth_start=0.5))
    seen = []
    for _ in range(4):
        seen.append(plant.measure().depth - plant.state[1])
        plant.step(0.0)
    assert seen == [0.0, 0.0, 2.0, 2.0]


# --- measurement -----------------------------------------------------------------------------

def test_measure_reads_the_plant_state_with_actuator_lag():
    """With a lagged actuator (a 4-state model), measure() gives depth, pitch and pitch rate of
    the plant, the time, and depth_rate = a_z theta (+ heave)."""
    plant = make(0.05, actuator=ActuatorConfig(time_constant=0.3),
                 disturbance=DisturbanceConfig(heave_rate=0.01), x0=(0.01, 2.0, -0.02))
    for _ in range(40):
        plant.step(0.1)
    q, z, theta = plant.state
    m = plant.measure()
    assert plant.delta_s != 0.0 and len(plant.state) == 3
    assert (m.t, m.depth, m.pitch, m.pitch_rate) == (plant.t, z, theta, q)
    assert m.depth_rate == pytest.approx(MODEL.coefficients[3] * theta + 0.01, abs=1e-15)


# --- lag and disturbances --------------------------------------------------------------------

@pytest.mark.parametrize('dist', [DisturbanceConfig(pitch_moment=3.0),
                                  DisturbanceConfig(heave_rate=0.1)])
def test_disturbances_act_on_the_plant_with_a_lagged_actuator(dist):
    """With zero command the lag is irrelevant: a lagged plant moves under a disturbance
    exactly like the plant without lag."""
    lagged = make(0.05, actuator=ActuatorConfig(time_constant=0.3), disturbance=dist)
    ideal = make(0.05, disturbance=dist)
    for _ in range(60):
        lagged.step(0.0)
        ideal.step(0.0)
    assert max(abs(v) for v in ideal.state) > 1e-3
    assert_allclose(lagged.state, ideal.state, rtol=1e-12, atol=1e-15)


# --- reset -----------------------------------------------------------------------------------

@pytest.mark.parametrize('tau', [0.0, 0.2])
def test_reset_forgets_the_rate_limiter_and_actuator(tau):
    """After reset the rate limit ramps again from 0, as on a fresh plant."""
    cfg = ActuatorConfig(rate_limit=0.4, time_constant=tau)
    plant, fresh = make(0.05, actuator=cfg), make(0.05, actuator=cfg)
    for _ in range(100):
        plant.step(0.3)
    plant.reset()
    assert plant.delta_s == 0.0
    for _ in range(5):
        plant.step(0.3)
        fresh.step(0.3)
    assert plant.delta_s == fresh.delta_s
    assert plant.state == fresh.state


# --- limits ----------------------------------------------------------------------------------

def test_amplitude_limit_acts_before_the_rate_limit():
    """A large command ramps at the rate limit up to the amplitude limit, never beyond it."""
    plant = make(0.1, actuator=ActuatorConfig(limit=0.2, rate_limit=0.5))
    out = []
    for _ in range(8):
        plant.step(1.0)
        out.append(plant.delta_s)
    assert_allclose(out, [0.05, 0.1, 0.15, 0.2, 0.2, 0.2, 0.2, 0.2], rtol=0, atol=1e-15)
    plant.step(-1.0)
    assert plant.delta_s == pytest.approx(0.15, abs=1e-15)


# --- defaults --------------------------------------------------------------------------------

def test_defaults_are_ideal():
    """By default the actuator passes any command unchanged, there is no disturbance and no
    noise: the measured depth is the true depth."""
    assert ActuatorConfig() == ActuatorConfig(0.0, 0.0, 0.0)
    assert DisturbanceConfig() == DisturbanceConfig(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert NoiseConfig() == NoiseConfig(0.0, 0.0, 0)
    plant = make()
    for cmd in (5.0, -5.0, 0.3):
        plant.step(cmd)
        assert plant.delta_s == cmd
        m = plant.measure()
        assert (m.depth, m.pitch) == (plant.state[1], plant.state[2])


def test_dt_is_a_float():
    """An integer dt is stored as a float (the time stamps are floats)."""
    plant = make(1)
    assert isinstance(plant.dt, float)
    plant.step(0.0)
    assert isinstance(plant.t, float) and plant.t == 1.0


# --- configuration ---------------------------------------------------------------------------

@pytest.mark.parametrize('cfg', [ActuatorConfig(), DisturbanceConfig(), NoiseConfig()])
def test_configurations_are_immutable(cfg):
    """The configuration records are frozen."""
    name = dataclasses.fields(cfg)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(cfg, name, 1.0)


@pytest.mark.parametrize('build,field', [
    (lambda: make(-0.1), '^dt'),
    (lambda: ActuatorConfig(limit=float('nan')), '^actuator.limit'),
    (lambda: ActuatorConfig(rate_limit=-1.0), '^actuator.rate_limit'),
    (lambda: ActuatorConfig(time_constant=float('inf')), '^actuator.time_constant'),
    (lambda: NoiseConfig(depth_bias=float('nan')), '^noise.depth_bias'),
    (lambda: NoiseConfig(depth_std=float('inf')), '^noise.depth_std'),
] + [(lambda n=n: DisturbanceConfig(**{n: math.inf}), f'^disturbance.{n}')
     for n in ('output_depth', 'output_depth_start', 'pitch_moment', 'pitch_moment_start',
               'heave_rate', 'heave_rate_start')])
def test_every_field_is_validated(build, field):
    """Each field of each configuration is checked: ConfigError naming it."""
    with pytest.raises(ConfigError, match=field):
        build()


def test_boundaries_of_the_valid_ranges_are_accepted():
    """Zero (an effect switched off) is valid for every actuator field and the noise std;
    negative disturbances are valid; dt may be tiny."""
    ActuatorConfig(limit=0.0, rate_limit=0.0, time_constant=0.0)
    NoiseConfig(depth_std=0.0, depth_bias=-1.0)
    DisturbanceConfig(output_depth=-1.0, pitch_moment=-2.0, heave_rate=-0.1,
                      heave_rate_start=-5.0)
    assert make(1e-6).dt == 1e-6
