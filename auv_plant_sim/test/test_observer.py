"""Tests of the depth observer (auv_depth_control.observer).

Families: accuracy (on the simulator with depth noise the filtered depth and rate are far better
than the raw measurement and the differenced depth), heave (a constant heave disturbance is
estimated), speed (a change of U is followed), consistency (the steady covariance agrees with
the empirical error), input checks (non-finite input refused, state unchanged; reset).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_depth_control.observer import DepthObserver, ObserverConfig
from auv_plant_sim.simulator import DepthPlanePlant, DisturbanceConfig, NoiseConfig

MODEL = model_from_preset('table1')
DT = 0.02


def run(cfg, n=6000, dist=DisturbanceConfig(), noise=NoiseConfig(depth_std=0.02, seed=1),
        delta=lambda t: 0.1 * math.sin(0.3 * t), use_rate=False, speed=None):
    plant = DepthPlanePlant(MODEL, DT, disturbance=dist, noise=noise, x0=(0.0, 10.0, 0.0))
    obs = DepthObserver(cfg)
    rows = []
    for k in range(n):
        m = plant.measure()
        u = m.speed if speed is None else speed
        est = obs.update(DT, m.depth, m.pitch, m.pitch_rate, u,
                         m.depth_rate if use_rate else None)
        q, z, th = plant.state
        heave = dist.heave_rate if plant.t >= dist.heave_rate_start else 0.0
        rows.append((plant.t, z, -plant.speed * th + heave, heave, m.depth, est.depth,
                     est.depth_rate, est.heave))
        plant.step(delta(plant.t))
    return np.array(rows)


def test_filtered_depth_and_rate_beat_the_raw_signals():
    """Depth noise 0.02 m, a manoeuvring vehicle: the depth error RMS is below a third of the
    sensor's (0.02 m), the rate error RMS below 0.02 m/s where the differenced depth has
    0.02 sqrt(2) / 0.02 = 1.4 m/s."""
    r = run(ObserverConfig(enabled=True))[500:]
    assert np.sqrt(np.mean((r[:, 5] - r[:, 1]) ** 2)) < 0.02 / 3
    assert np.sqrt(np.mean((r[:, 6] - r[:, 2]) ** 2)) < 0.02
    raw_rate = np.diff(r[:, 4]) / DT
    assert np.sqrt(np.mean((raw_rate - r[1:, 2]) ** 2)) > 1.0


def test_constant_heave_is_estimated():
    """0.1 m/s of heave from 20 s: 60 s later the estimate is within 5 mm/s of it."""
    r = run(ObserverConfig(enabled=True), n=5000,
            dist=DisturbanceConfig(heave_rate=0.1, heave_rate_start=20.0))
    t = r[:, 0]
    assert np.max(np.abs(r[t > 80, 7] - 0.1)) < 0.005
    assert np.max(np.abs(r[(t > 5) & (t < 19.9), 7])) < 0.01   # after the start-up transient


def test_measured_depth_rate_improves_the_rate_estimate():
    """Fusing a depth rate with 0.02 m/s noise: rate error RMS lower than without it."""
    cfg = ObserverConfig(enabled=True, use_depth_rate=True)
    a = run(cfg, n=3000)[500:]
    b = run(cfg, n=3000, use_rate=True)[500:]
    ea = np.sqrt(np.mean((a[:, 6] - a[:, 2]) ** 2))
    eb = np.sqrt(np.mean((b[:, 6] - b[:, 2]) ** 2))
    assert eb < 0.8 * ea


def test_speed_change_is_followed():
    """U x 0.6 from 30 s with the true speed given: the rate estimate stays within 3 cm/s
    and w does not absorb the speed change (|w| < 0.01 m/s); given a wrong (nominal) speed the
    heave estimate absorbs the difference -(U_true - U) theta, and the depth stays right."""
    dist = DisturbanceConfig(speed_scale=0.6, speed_scale_start=30.0)
    r = run(ObserverConfig(enabled=True), n=4000, dist=dist, delta=lambda t: 0.1)
    t = r[:, 0]
    assert np.max(np.abs(r[t > 35, 6] - r[t > 35, 2])) < 0.03
    assert np.max(np.abs(r[t > 35, 7])) < 0.01
    w = run(ObserverConfig(enabled=True), n=4000, dist=dist, delta=lambda t: 0.1, speed=3.0)
    assert np.max(np.abs(w[t > 60, 5] - w[t > 60, 1])) < 0.02
    assert np.max(np.abs(w[t > 60, 7])) > 0.05


def test_steady_covariance_matches_the_empirical_error():
    """With the filter's noise model true (no unmodelled motion beyond the process noise it
    assumes, the vehicle cruising), the depth error std agrees with sqrt(P_zz) within 30 %
    (the process noise is an upper bound here, the filter is conservative: ratio <= 1.3)."""
    cfg = ObserverConfig(enabled=True)
    plant = DepthPlanePlant(MODEL, DT, noise=NoiseConfig(depth_std=0.02, seed=2),
                            x0=(0.0, 10.0, 0.0))
    obs = DepthObserver(cfg)
    err = []
    for k in range(8000):
        m = plant.measure()
        e = obs.update(DT, m.depth, m.pitch, m.pitch_rate, 3.0)
        err.append(e.depth - plant.state[1])
        plant.step(0.0)
    sd = np.std(err[1000:])
    pzz = math.sqrt(obs.covariance[0][0])
    assert 0.5 < sd / pzz <= 1.3


def test_non_finite_input_is_refused_and_changes_nothing():
    obs = DepthObserver(ObserverConfig(enabled=True))
    obs.update(DT, 1.0, 0.0, 0.0, 3.0)
    obs.update(DT, 1.01, 0.0, 0.0, 3.0)
    before = (obs.estimate(), obs.covariance)
    for bad in ((math.nan, 1.0, 0.0, 0.0, 3.0), (DT, math.inf, 0.0, 0.0, 3.0),
                (DT, 1.0, math.nan, 0.0, 3.0), (DT, 1.0, 0.0, math.nan, 3.0),
                (DT, 1.0, 0.0, 0.0, math.nan), (0.0, 1.0, 0.0, 0.0, 3.0)):
        with pytest.raises(ValueError):
            obs.update(*bad)
        assert (obs.estimate(), obs.covariance) == before
    with pytest.raises(ValueError):
        obs.update(DT, 1.0, 0.0, 0.0, 3.0, depth_rate=math.nan)
    assert (obs.estimate(), obs.covariance) == before


def test_reset_restarts_from_the_next_measurement():
    obs = DepthObserver(ObserverConfig(enabled=True))
    obs.update(DT, 1.0, 0.1, 0.0, 3.0)
    obs.reset()
    assert obs.estimate() is None
    e = obs.update(DT, 5.0, -0.05, 0.0, 2.0)
    assert (e.depth, e.pitch, e.heave) == (5.0, -0.05, 0.0)
    assert_allclose(e.depth_rate, 0.1, rtol=1e-15)


def test_bad_configuration_is_refused():
    with pytest.raises(ConfigError, match='observer.depth_noise'):
        ObserverConfig(depth_noise=0.0)
    with pytest.raises(ConfigError, match='observer.pitch_noise'):
        ObserverConfig(pitch_noise=math.nan)
