"""Tests of the discrete depth-plane simulator (auv_plant_sim.simulator).

Families: actuator (amplitude limit, rate limit, first-order lag), disturbances (each starts at
its start time and acts where it should), noise (reproducible per seed), robustness (a
non-finite command is held; invalid configuration is refused).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import solve_ivp

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset, PRESETS
from auv_plant_sim.simulator import (
    ActuatorConfig,
    DepthPlanePlant,
    DisturbanceConfig,
    NoiseConfig,
)

MODEL = model_from_preset('table1')


def make(dt=0.01, **kwargs):
    return DepthPlanePlant(MODEL, dt, **kwargs)


# --- actuator --------------------------------------------------------------------------------

@pytest.mark.parametrize('cmd,expected', [(1.0, 0.2), (-1.0, -0.2), (0.05, 0.05)])
def test_amplitude_limit(cmd, expected):
    """A command beyond actuator.limit is clipped to +-limit; one within it passes unchanged."""
    plant = make(actuator=ActuatorConfig(limit=0.2))
    plant.step(cmd)
    assert plant.delta_s == expected


def test_rate_limit_is_never_exceeded():
    """With a rate limit, |delta_s change| <= rate_limit * dt on every step of a random run."""
    dt, rate = 0.02, 0.5
    plant = make(dt, actuator=ActuatorConfig(limit=0.4, rate_limit=rate))
    rng = np.random.default_rng(3)
    prev = plant.delta_s
    changes = []
    for cmd in rng.uniform(-1.0, 1.0, 2000):
        plant.step(cmd)
        changes.append(plant.delta_s - prev)
        prev = plant.delta_s
        assert abs(plant.delta_s) <= 0.4
    changes = np.abs(changes)
    # One ulp of slack: prev + rate * dt is computed in floating point.
    assert changes.max() <= rate * dt * (1.0 + 1e-12)
    # The limit is active (the random commands ask for more), so the test has teeth.
    assert changes.max() >= rate * dt * (1.0 - 1e-12)


def test_rate_limit_ramps_at_the_rate():
    """A step command under a rate limit becomes a ramp of slope rate_limit until reached."""
    dt, rate = 0.01, 0.3
    plant = make(dt, actuator=ActuatorConfig(rate_limit=rate))
    out = []
    for _ in range(60):
        plant.step(0.1)
        out.append(plant.delta_s)
    k = np.arange(1, 61)
    assert_allclose(out, np.minimum(rate * dt * k, 0.1), atol=1e-15, rtol=0)


def test_first_order_lag_matches_analytic_response():
    """With time_constant tau a unit command gives delta_s(t) = 1 - exp(-t / tau) (1e-12)."""
    dt, tau = 0.01, 0.4
    plant = make(dt, actuator=ActuatorConfig(time_constant=tau))
    t, d = [], []
    for _ in range(300):
        t.append(plant.step(1.0))
        d.append(plant.delta_s)
    assert_allclose(d, 1.0 - np.exp(-np.array(t) / tau), atol=1e-12, rtol=0)


def test_first_order_lag_drives_the_plant_exactly():
    """The pitch and depth with a lagged actuator equal an ODE solution driven by the lag."""
    dt, tau, n = 0.05, 0.4, 60
    plant = make(dt, actuator=ActuatorConfig(time_constant=tau))
    for _ in range(n):
        plant.step(0.1)

    def f(t, x):
        return MODEL.f(t, x, 0.1 * (1.0 - math.exp(-t / tau)))

    sol = solve_ivp(f, (0.0, n * dt), [0.0, 0.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-14)
    assert_allclose(plant.state, sol.y[:, -1], atol=1e-8, rtol=0)


def test_limits_act_before_the_lag():
    """Amplitude and rate limits shape the command that then goes through the lag."""
    dt, tau = 0.01, 0.2
    plant = make(dt, actuator=ActuatorConfig(limit=0.1, time_constant=tau))
    for _ in range(200):
        plant.step(5.0)
    # The lag converges to the limited command 0.1, not to 5.
    assert_allclose(plant.delta_s, 0.1 * (1.0 - math.exp(-2.0 / tau)), atol=1e-12)


# --- disturbances ----------------------------------------------------------------------------

def test_output_disturbance_starts_at_its_time_and_is_not_in_the_state():
    """The output step shows in measure().depth from its start time but never in the state."""
    dist = DisturbanceConfig(output_depth=2.0, output_depth_start=0.5)
    plant, clean = make(0.1, disturbance=dist), make(0.1)
    for _ in range(10):
        m = plant.measure()
        expected = plant.state[1] + (2.0 if m.t >= 0.5 - 1e-12 else 0.0)
        assert m.depth == pytest.approx(expected, abs=1e-12)
        plant.step(0.05)
        clean.step(0.05)
        assert plant.state == clean.state
    assert plant.measure().depth - plant.state[1] == pytest.approx(2.0, abs=1e-12)


def test_pitch_moment_starts_at_its_time_with_the_right_sign():
    """A pitch-moment step leaves the state alone before its start and pitches up after."""
    dist = DisturbanceConfig(pitch_moment=5.0, pitch_moment_start=0.3)
    plant, clean = make(0.1, disturbance=dist), make(0.1)
    for _ in range(3):      # steps starting at t = 0, 0.1, 0.2
        plant.step(0.0)
        clean.step(0.0)
    assert plant.state == clean.state == (0.0, 0.0, 0.0)
    plant.step(0.0)          # starts at t = 0.3: the moment acts
    q, _, _ = plant.state
    # Over one step the theta coupling is negligible (a_theta dt^2 / 6 ~ 1e-3 relative), so
    # q = (M / inertia) (1 - exp(a_q dt)) / (-a_q).
    a_q = MODEL.coefficients[0]
    assert q == pytest.approx(5.0 / MODEL.inertia * (1.0 - math.exp(a_q * 0.1)) / -a_q,
                              rel=1e-2)


def test_heave_rate_gives_depth_drift():
    """A constant heave rate with zero pitch makes z grow as w (t - start), exactly."""
    dist = DisturbanceConfig(heave_rate=0.05, heave_rate_start=1.0)
    plant = make(0.1, disturbance=dist)
    for _ in range(50):
        plant.step(0.0)
    assert plant.t == pytest.approx(5.0)
    assert_allclose(plant.state, (0.0, 0.05 * 4.0, 0.0), atol=1e-12, rtol=0)
    assert plant.measure().depth_rate == pytest.approx(0.05, abs=1e-12)


# --- noise -----------------------------------------------------------------------------------

def _noisy_depths(seed, n=200, **kwargs):
    plant = make(0.1, noise=NoiseConfig(depth_std=0.1, seed=seed, **kwargs))
    out = []
    for _ in range(n):
        out.append(plant.measure().depth - plant.state[1])
        plant.step(0.0)
    return np.array(out)


def test_noise_is_reproducible_with_the_same_seed():
    """Two plants with the same seed produce the same noise sequence; reset restarts it."""
    a, b = _noisy_depths(11), _noisy_depths(11)
    assert_allclose(a, b, rtol=0, atol=0)
    plant = make(0.1, noise=NoiseConfig(depth_std=0.1, seed=11))
    first = [plant.measure().depth for _ in range(5)]
    plant.reset()
    assert [plant.measure().depth for _ in range(5)] == first


def test_noise_differs_with_another_seed():
    """Another seed gives another noise sequence."""
    assert not np.allclose(_noisy_depths(11), _noisy_depths(12))


def test_noise_statistics_and_bias():
    """The measured-depth error has the configured bias as mean and depth_std as spread."""
    e = _noisy_depths(5, n=4000, depth_bias=0.3)
    # Standard errors with n = 4000: mean 0.1/sqrt(n) = 0.0016, std 0.1/sqrt(2n) = 0.0011;
    # tolerances are five of them.
    assert abs(e.mean() - 0.3) < 0.008
    assert abs(e.std() - 0.1) < 0.0056


# --- robustness ------------------------------------------------------------------------------

@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
@pytest.mark.parametrize('tau', [0.0, 0.2])
def test_non_finite_command_is_held(bad, tau):
    """A non-finite command keeps the previous command: the state stays finite and as if held."""
    plant = make(0.01, actuator=ActuatorConfig(time_constant=tau))
    ref = make(0.01, actuator=ActuatorConfig(time_constant=tau))
    for _ in range(10):
        plant.step(0.1)
        ref.step(0.1)
    for _ in range(10):
        plant.step(bad)
        ref.step(0.1)
    assert all(math.isfinite(v) for v in plant.state)
    assert_allclose(plant.state, ref.state, rtol=0, atol=0)
    assert plant.delta_s == ref.delta_s


def test_time_and_reset():
    """t advances by dt per step from the reset time; reset sets the state and clears delta."""
    plant = make(0.25)
    plant.step(0.1)
    plant.step(0.1)
    assert plant.t == pytest.approx(0.5)
    plant.reset((0.1, 5.0, -0.2), t=10.0)
    assert plant.t == 10.0
    assert plant.state == (0.1, 5.0, -0.2)
    assert plant.delta_s == 0.0
    m = plant.measure()
    assert (m.depth, m.pitch, m.pitch_rate) == (5.0, -0.2, 0.1)
    assert m.depth_rate == pytest.approx(-3.0 * -0.2)


@pytest.mark.parametrize('build,field', [
    (lambda: make(0.0), '^dt'),
    (lambda: make(float('nan')), '^dt'),
    (lambda: ActuatorConfig(limit=-0.1), '^actuator.limit'),
    (lambda: ActuatorConfig(rate_limit=float('inf')), '^actuator.rate_limit'),
    (lambda: ActuatorConfig(time_constant=-1.0), '^actuator.time_constant'),
    (lambda: DisturbanceConfig(heave_rate=float('nan')), '^disturbance.heave_rate'),
    (lambda: NoiseConfig(depth_std=-0.1), '^noise.depth_std'),
])
def test_invalid_configuration_is_refused(build, field):
    """Invalid dt, actuator, disturbance or noise settings raise ConfigError naming the field."""
    with pytest.raises(ConfigError, match=field):
        build()


# --- pitch and pitch-rate noise, speed changes -----------------------------------------------

def test_pitch_noise_statistics_and_depth_stream_unchanged():
    """pitch_std and pitch_rate_std add white noise of that std (5 % on 20000 samples: the
    std of a sample std is about 0.5 %); the depth noise draws come first, so the depth
    readings are the same as without pitch noise."""
    kw = dict(depth_std=0.02, seed=4)
    a = make(0.02, noise=NoiseConfig(**kw))
    b = make(0.02, noise=NoiseConfig(pitch_std=0.003, pitch_rate_std=0.01, **kw))
    da, db, pb, qb = [], [], [], []
    for _ in range(20000):
        ma, mb = a.measure(), b.measure()
        da.append(ma.depth)
        db.append(mb.depth)
        pb.append(mb.pitch)
        qb.append(mb.pitch_rate)
    assert_allclose(np.std(pb), 0.003, rtol=0.05)
    assert_allclose(np.std(qb), 0.01, rtol=0.05)
    assert abs(np.corrcoef(pb, qb)[0, 1]) < 0.05
    # Depth: the same first draw; later ones differ (the stream is shared), same statistics.
    assert da[0] == db[0]
    assert_allclose(np.std(db), 0.02, rtol=0.05)


def test_speed_step_switches_to_the_scaled_model_at_its_start():
    """speed_scale 0.6 from 2 s: up to 2 s the plant equals the nominal one, afterwards it
    equals a plant of the model with U x 0.6 started from that state (to rounding); the
    measured depth rate and the reported speed follow U."""
    dist = DisturbanceConfig(speed_scale=0.6, speed_scale_start=2.0)
    p = make(0.02, disturbance=dist, x0=(0.0, 5.0, -0.1))
    n = make(0.02, x0=(0.0, 5.0, -0.1))
    for _ in range(100):
        assert p.speed == 3.0
        p.step(0.1)
        n.step(0.1)
    assert p.state == n.state
    s = DepthPlanePlant(MODEL.scaled(u=0.6), 0.02, x0=p.state)
    for _ in range(200):
        p.step(-0.05)
        s.step(-0.05)
    assert_allclose(p.state, s.state, rtol=1e-12, atol=1e-12)
    m = p.measure()
    assert_allclose(m.speed, 1.8, rtol=1e-15)
    assert_allclose(m.depth_rate, -1.8 * p.state[2], rtol=1e-15)


def test_bad_speed_scale_is_refused():
    with pytest.raises(ConfigError, match='disturbance.speed_scale'):
        DisturbanceConfig(speed_scale=0.0)
    with pytest.raises(ConfigError, match='noise.pitch_std'):
        NoiseConfig(pitch_std=-1.0)


# --- signs -----------------------------------------------------------------------------------

@pytest.mark.parametrize('preset', sorted(PRESETS))
def test_positive_stern_plane_pitches_nose_down_and_dives(preset):
    """A positive delta_s held for 3 s makes pitch negative (nose down) and depth increase."""
    plant = DepthPlanePlant(model_from_preset(preset), 0.01)
    plant.step(0.1)
    q, _, _ = plant.state
    assert q < 0.0
    for _ in range(299):
        plant.step(0.1)
    q, z, theta = plant.state
    assert theta < 0.0
    assert z > 0.0
