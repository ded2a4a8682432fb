"""The observer's depth noise over speed (``observer.depth_noise_speed`` / ``_exponent``).

Family "schedule": below ``depth_noise_speed`` the depth variance the filter assumes is
depth_noise^2 (U_n / U)^(2 exponent), which lowers the filter's depth gain; at and above U_n
(table1's 3 m/s) the filter is the unscheduled one to the bit.
Family "fin activity" (issue 17): the REMUS 100 holding 10 m at 0.8 and 1.0 m/s with 2 cm
depth noise, the shipped configuration: RMS commanded fin rate over the last 60 s <= 0.1
rad/s, and above it with the schedule off (the test can fail).
Family "checks": bad values are refused naming the parameter.
"""

import math

import numpy as np
import pytest

from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.observer import DepthObserver, ObserverConfig
from auv_depth_control.parameters.controller import default_controller_config
from auv_plant_sim.remus import plant_for, remus_model
from auv_plant_sim.simulator import ActuatorConfig, NoiseConfig

DT = 0.02
ON = ObserverConfig(enabled=True, depth_noise_speed=3.0, depth_noise_exponent=1.25)
OFF = ObserverConfig(enabled=True)


def _track(cfg, speed, n=1500, seed=4):
    """A vehicle pitching (theta = 0.05 sin 0.4 t) at ``speed``: the measured depth is its
    kinematics plus 2 cm of noise."""
    rng = np.random.default_rng(seed)
    obs = DepthObserver(cfg)
    out = []
    for k in range(n):
        t = k * DT
        z = 10.0 + speed * 0.05 / 0.4 * (math.cos(0.4 * t) - 1.0)   # z_dot = -U theta
        out.append((obs.update(DT, z + 0.02 * rng.standard_normal(), 0.05 * math.sin(0.4 * t),
                               0.02 * math.cos(0.4 * t), speed), z))
    return out, obs


@pytest.mark.parametrize('speed', [3.0, 4.5])
def test_at_and_above_the_speed_the_filter_is_unchanged_to_the_bit(speed):
    a, pa = _track(ON, speed)
    b, pb = _track(OFF, speed)
    assert a == b and pa.covariance == pb.covariance


def test_below_the_speed_the_depth_variance_and_gain_follow_the_schedule():
    obs = DepthObserver(ON)
    for u in (0.8, 1.0, 1.5, 2.5):
        assert obs.depth_variance(u) == pytest.approx(0.02 ** 2 * (3.0 / u) ** 2.5, rel=1e-12)
    assert obs.depth_variance(3.0) == 0.02 ** 2 and obs.depth_variance(5.0) == 0.02 ** 2
        # The filtered depth follows the noise less at low speed: its error std over the run.
    slow, _ = _track(ON, 1.0)
    slow_off, _ = _track(OFF, 1.0)
    s_on = np.std([e.depth - z for e, z in slow[500:]])
    s_off = np.std([e.depth - z for e, z in slow_off[500:]])
    assert s_on < 0.8 * s_off


def test_the_batched_schedule_equals_the_scalar_one():
    from auv_depth_control.backend import ARRAY
    speeds = np.array([0.8, 1.0, 2.0, 3.0])
    rng = np.random.default_rng(5)
    zs = 10.0 + 0.02 * rng.standard_normal((200, 4))
    batch = DepthObserver(ON, ARRAY)
    single = [DepthObserver(ON) for _ in speeds]
    for k in range(200):
        eb = batch.update(DT, zs[k], np.zeros(4), np.zeros(4), speeds)
        for i, s in enumerate(single):
            e = s.update(DT, float(zs[k, i]), 0.0, 0.0, float(speeds[i]))
            assert abs(e.depth - eb.depth[i]) < 1e-12 and abs(e.heave - eb.heave[i]) < 1e-12


def _hold_rate(cfg, speed, seed=102, duration=120.0):
    """The REMUS 100 holding 10 m (fin 0.4 rad, 0.5 rad/s, 0.1 s; 2 cm depth noise): RMS
    commanded fin rate over the last 60 s, rad/s."""
    plant = plant_for(remus_model(speed=speed, step_speed=speed), DT,
                      ActuatorConfig(0.4, 0.5, 0.1), noise=NoiseConfig(depth_std=0.02, seed=seed),
                      x0=(0.0, 10.0, 0.0))
    ctrl = DualLoopController(cfg, DT)
    n = int(round(duration / DT))
    d = np.empty(n)
    for k in range(n):
        m = plant.measure()
        d[k] = ctrl.update(10.0, m.depth, m.pitch, 0.0, pitch_rate=m.pitch_rate, speed=m.speed)
        plant.step(d[k])
    w = int(60.0 / DT)
    return float(np.sqrt(np.mean((np.diff(d[-w - 1:]) / DT) ** 2)))


@pytest.mark.parametrize('speed', [0.8, 1.0])
def test_low_speed_hold_fin_rate_is_within_the_target(speed):
    assert _hold_rate(default_controller_config(), speed) <= 0.1
    off = default_controller_config(**{'observer.depth_noise_speed': 0.0})
    assert _hold_rate(off, speed) > 0.1


@pytest.mark.parametrize('field', ['depth_noise_speed', 'depth_noise_exponent'])
def test_bad_schedule_values_are_refused(field):
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ConfigError, match=f'^observer.{field}:'):
            ObserverConfig(**{field: bad})
