"""Wave filtering in the depth observer (``observer.wave_*``).

Family "separation": a vehicle level at 10 m carried by a regular heave wave (period 5 to
15 s): with the wave model the filter's depth (the one the loops use) moves a fraction of
the wave's motion and its wave estimate follows the wave; without it the depth estimate
follows the wave. A constant heave is still estimated as heave (not as wave).
Family "closed loop": under an 8 s wave of 0.1 m/s at 3 m/s the loop with wave filtering moves
the true depth less than without it (both modes); a 10 m step still meets 2 % overshoot.
Family "one law": the wave model batched on arrays equals the scalar filter.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from auv_depth_control.backend import ARRAY
from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.model import model_from_preset
from auv_depth_control.observer import DepthObserver, ObserverConfig
from auv_depth_control.parameters.controller import default_controller_config
from auv_plant_sim.simulator import ActuatorConfig, DepthPlanePlant, DisturbanceConfig, NoiseConfig

DT = 0.02
U = 3.0
WAVE = {'observer.wave_enabled': True}


def _observe(cfg, period, amp=0.1, heave=0.0, n=6000, seed=2):
    """Level flight at 10 m + wave displacement (amp T / 2 pi) sin + a constant heave."""
    rng = np.random.default_rng(seed)
    obs = DepthObserver(cfg)
    w0 = 2.0 * math.pi / period
    est, wave = [], []
    for k in range(n):
        t = k * DT
        z = 10.0 - amp / w0 * math.cos(w0 * t) + heave * t
        e = obs.update(DT, z + 0.02 * rng.standard_normal(), 0.0, 0.0, U)
        est.append(e.depth - heave * t)
        wave.append((e.wave, -amp / w0 * math.cos(w0 * t), e.heave))
    return np.array(est[n // 2:]), np.array(wave[n // 2:])


@pytest.mark.parametrize('period', [5.0, 8.0, 15.0])
def test_the_wave_model_takes_the_wave_out_of_the_depth(period):
    on = ObserverConfig(enabled=True, wave_enabled=True, wave_period=8.0)
    off = ObserverConfig(enabled=True)
    z_on, w = _observe(on, period)
    z_off, _ = _observe(off, period)
    wave_p2p = 2.0 * 0.1 * period / (2.0 * math.pi)
    assert np.ptp(z_off) > 0.8 * wave_p2p        # without: the estimate follows the wave
    assert np.ptp(z_on) < 0.5 * np.ptp(z_off)    # with: a fraction of it
    assert np.corrcoef(w[:, 0], w[:, 1])[0, 1] > 0.9


def test_a_constant_heave_is_heave_not_wave():
    on = ObserverConfig(enabled=True, wave_enabled=True)
    _, w = _observe(on, 8.0, amp=0.0, heave=0.05)
    assert np.mean(w[:, 2]) == pytest.approx(0.05, abs=0.01)
    assert np.max(np.abs(w[:, 0])) < 0.05


def _loop(cfg, period=None, target=10.0, z0=10.0, n=7500):
    plant = DepthPlanePlant(replace(model_from_preset('table1'), a_z=-U), DT,
                            ActuatorConfig(0.4, 0.5, 0.1), DisturbanceConfig(),
                            NoiseConfig(depth_std=0.02, pitch_std=0.001, pitch_rate_std=0.002,
                                        seed=1), x0=(0.0, z0, 0.0))
    ctrl = DualLoopController(cfg, DT)
    z = np.empty(n)
    for k in range(n):
        if period is not None:
            plant.disturbance = replace(plant.disturbance, heave_rate=0.1 * math.sin(
                2.0 * math.pi * k * DT / period))
        m = plant.measure()
        plant.step(ctrl.update(target, m.depth, m.pitch, pitch_rate=m.pitch_rate,
                               speed=m.speed, depth_rate=m.depth_rate))
        z[k] = plant.state[1]
    return z


@pytest.mark.parametrize('mode', ['pid', 'fuzzy_lead'])
def test_in_closed_loop_the_wave_filter_lowers_the_wave_motion(mode):
    tail = slice(-3000, None)
    off = np.ptp(_loop(default_controller_config(mode=mode), 8.0)[tail])
    on = np.ptp(_loop(default_controller_config(mode=mode, **WAVE), 8.0)[tail])
    uncontrolled = 2.0 * 0.1 * 8.0 / (2.0 * math.pi)
    assert on < 0.8 * off
    assert on < 1.2 * uncontrolled
    step = _loop(default_controller_config(mode=mode, **WAVE), target=10.0, z0=0.0, n=5000)
    assert (np.max(step) - 10.0) / 10.0 <= 0.02


def test_the_wave_model_batched_equals_the_scalar_filter():
    cfg = ObserverConfig(enabled=True, wave_enabled=True, use_depth_rate=True)
    rng = np.random.default_rng(3)
    m = 4
    zs = 10.0 + 0.1 * rng.standard_normal((300, m))
    th = 0.01 * rng.standard_normal((300, m))
    speed = np.array([1.0, 1.5, 2.0, 3.0])
    batch = DepthObserver(cfg, ARRAY)
    single = [DepthObserver(cfg) for _ in range(m)]
    for k in range(300):
        eb = batch.update(DT, zs[k], th[k], th[k], speed, depth_rate=th[k])
        for i in range(m):
            e = single[i].update(DT, float(zs[k, i]), float(th[k, i]), float(th[k, i]),
                                 float(speed[i]), depth_rate=float(th[k, i]))
            assert abs(e.depth - eb.depth[i]) < 1e-12 and abs(e.wave - eb.wave[i]) < 1e-12


def _gain(cfg, period, n_periods=12, amp=0.1):
    """Steady amplitude ratio filtered depth / measured depth for a depth sinusoid of ``period``
    (level flight, no noise): the observer's transfer from the measured to the loop's depth."""
    obs = DepthObserver(cfg)
    n = int(round(n_periods * period / DT))
    w0 = 2.0 * math.pi / period
    out = np.empty(n)
    for k in range(n):
        out[k] = obs.update(DT, 10.0 + amp * math.sin(w0 * k * DT), 0.0, 0.0, U).depth
    # The amplitude of the component at the input's frequency over the second half (a least-
    # squares fit of sin, cos and a line: the slow start-up transient is not part of it).
    t = np.arange(n)[n // 2:] * DT
    a = np.column_stack([np.sin(w0 * t), np.cos(w0 * t), np.ones_like(t), t])
    c = np.linalg.lstsq(a, out[n // 2:], rcond=None)[0]
    return math.hypot(c[0], c[1]) / amp


def _dive(cfg, n=3000, explained=True):
    """A 10 m dive at 3 m/s, theta = -0.1 (1 - cos(2 pi t / T)) over T = 10 / (0.1 U), then
    level (the measured depth is its kinematics, exact; no noise): the largest errors of the
    filtered depth and of the wave estimate."""
    obs = DepthObserver(cfg)
    period = 10.0 / (0.1 * U)
    w = 2.0 * math.pi / period
    err, wave = [], []
    for k in range(n):
        t = min(k * DT, period)
        th = -0.1 * (1.0 - math.cos(w * t))
        q = -0.1 * w * math.sin(w * t) if k * DT < period else 0.0
        z = U * 0.1 * (t - math.sin(w * t) / w)
        e = obs.update(DT, z, th, q, U) if explained else obs.update(DT, z, 0.0, 0.0, U)
        err.append(e.depth - z)
        wave.append(e.wave)
    return np.abs(err).max(), np.abs(wave).max()


WIDE = ObserverConfig(enabled=True, wave_enabled=True, wave_period=8.0, wave_damping=1.0,
                      wave_std=0.5)


def test_the_wave_model_attenuates_the_band_and_passes_the_step_frequencies():
    """The filtered depth the loops use, against a measured depth sinusoid (motion that the
    pitch does not explain): in the wave band (5-15 s) the wide wave model passes at most a
    fifth of it where the filter without it passes it whole. A 10 m dive, whose depth the
    measured pitch explains, passes untouched: the filtered depth within 1 cm of the true one
    and the wave estimate below 1 cm (the model attenuates unexplained motion only; slow
    unexplained motion, a constant heave, is heave: test_a_constant_heave_is_heave_not_wave)."""
    off = ObserverConfig(enabled=True)
    for period in (5.0, 8.0, 12.0, 15.0):
        assert _gain(off, period) > 0.95
        assert _gain(WIDE, period) < 0.2
    err, wave = _dive(WIDE)
    assert err < 0.01 and wave < 0.01
    _, unexplained = _dive(WIDE, explained=False)   # the same depth without its pitch
    assert unexplained > 0.1


def test_the_wave_feedforward_takes_part_of_the_wave_out():
    """observer.wave_feedforward 0.5 under an 8 s wave at 3 m/s (pid): the true depth moves
    less than uncontrolled (the wave model alone leaves it at about 1.1x)."""
    tail = slice(-3000, None)
    uncontrolled = 2.0 * 0.1 * 8.0 / (2.0 * math.pi)
    alone = np.ptp(_loop(default_controller_config(mode='pid', **WAVE), 8.0)[tail])
    ff = np.ptp(_loop(default_controller_config(
        mode='pid', **WAVE, **{'observer.wave_feedforward': 0.5}), 8.0)[tail])
    assert alone > 1.0 * uncontrolled
    assert ff < 0.85 * uncontrolled


ADAPTIVE = ObserverConfig(enabled=True, wave_enabled=True, wave_period=8.0, wave_damping=0.2,
                          wave_adaptive=True)


@pytest.mark.parametrize('period', [5.0, 12.0, 18.0])
def test_the_adaptive_model_finds_the_wave_period_and_opens_its_gate(period):
    """From its initial 8 s the adaptive wave model's period goes to the wave's (within 10 %)
    and its gate opens under a 0.1 m/s heave wave in 2 cm depth noise."""
    obs = DepthObserver(ADAPTIVE)
    rng = np.random.default_rng(4)
    w0 = 2.0 * math.pi / period
    for k in range(int(300.0 / DT)):
        z = 10.0 - 0.1 / w0 * math.cos(w0 * k * DT)
        obs.update(DT, z + 0.02 * rng.standard_normal(), 0.0, 0.0, U)
    assert obs.wave_period_estimate == pytest.approx(period, rel=0.1)
    assert obs.wave_gate == 1.0


@pytest.mark.parametrize('heave', [0.0, 0.05])
def test_the_adaptive_gate_stays_shut_in_calm_water_a_constant_heave_and_a_dive(heave):
    """Calm level flight in 2 cm noise, a constant heave (a ramp the pitch does not explain)
    and a 10 m dive (that the pitch explains) leave the gate at 0 and the period at 8 s:
    the wave feed-forward does nothing there."""
    obs = DepthObserver(ADAPTIVE)
    rng = np.random.default_rng(5)
    gate = []
    for k in range(int(200.0 / DT)):
        e = obs.update(DT, 10.0 + heave * k * DT + 0.02 * rng.standard_normal(), 0.0, 0.0, U)
        gate.append(obs.wave_gate)
        assert e.wave_ff_rate == 0.0 or obs.wave_gate > 0.0
    assert max(gate) == 0.0 and obs.wave_period_estimate == 8.0
    dive = DepthObserver(ADAPTIVE)
    period = 10.0 / (0.1 * U)
    w = 2.0 * math.pi / period
    for k in range(int(120.0 / DT)):
        t = min(k * DT, period)
        th = -0.1 * (1.0 - math.cos(w * t))
        q = -0.1 * w * math.sin(w * t) if k * DT < period else 0.0
        dive.update(DT, U * 0.1 * (t - math.sin(w * t) / w), th, q, U)
        assert dive.wave_gate == 0.0


def test_the_adaptive_wave_feedforward_with_lead_holds_below_the_uncontrolled_motion():
    """table1 at 3 m/s (pid) under a 5 s wave, where the inner loop is too slow for the plain
    feed-forward (about 1.7x): with the estimated period and the wave rate predicted 1.4 s
    ahead the true depth moves less than uncontrolled; a 10 m step keeps 2 % overshoot."""
    on = {'observer.wave_enabled': True, 'observer.wave_adaptive': True,
          'observer.wave_damping': 0.2, 'observer.wave_feedforward': 0.5,
          'observer.wave_feedforward_lead': 1.4}
    tail = slice(-3000, None)
    uncontrolled = 2.0 * 0.1 * 5.0 / (2.0 * math.pi)
    z = _loop(default_controller_config(mode='pid', **on), 5.0, n=10000)
    assert np.ptp(z[tail]) < 1.0 * uncontrolled
    step = _loop(default_controller_config(mode='pid', **on), target=10.0, z0=0.0, n=5000)
    assert (np.max(step) - 10.0) / 10.0 <= 0.02


def test_the_adaptive_wave_model_is_scalar_only():
    from auv_depth_control.exceptions import ConfigError
    with pytest.raises(ConfigError, match='observer.wave_adaptive'):
        DepthObserver(ADAPTIVE, ARRAY)
