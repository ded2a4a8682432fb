"""Mechanism tests of the depth observer (auv_depth_control.observer), on known answers.

Families: the filter is the textbook Kalman filter (state and covariance agree with a numpy
matrix implementation over random inputs, dt, speeds and an intermittent depth rate), noiseless
kinematics are tracked exactly, a constant heave is estimated from depth alone, the depth
estimate's variance is below the sensor's, the variance floors, the first update, checks.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.observer import DepthObserver, ObserverConfig

DT = 0.02
R_MIN = 1e-12


class MatrixKalman:
    """x = [z, theta, w]; z' = z + dt (w - U theta) - U dt^2 / 2 q, theta' = theta + dt q."""

    def __init__(self, c):
        self.c = c
        self.x = None

    def _fuse(self, h, y, r):
        h = np.asarray(h, float)
        s = h @ self.P @ h + r
        k = self.P @ h / s
        self.x = self.x + k * (y - h @ self.x)
        self.P = self.P - np.outer(k, h @ self.P)

    def update(self, dt, z, th, q, u, zr=None):
        c = self.c
        if self.x is None:
            self.x = np.array([z, th, 0.0])
            self.P = np.diag([c.depth_noise ** 2, max(c.pitch_noise ** 2, R_MIN),
                              c.heave_initial_std ** 2])
        else:
            uo, qo = self.u, self.q
            F = np.array([[1.0, -uo * dt, dt], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
            g = np.array([-uo * dt * dt / 2, dt, 0.0])
            self.x = F @ self.x + g * qo
            self.P = F @ self.P @ F.T + c.pitch_rate_noise ** 2 * np.outer(g, g) + np.diag(
                [c.depth_process_noise ** 2 * dt, 0.0, c.heave_process_noise ** 2 * dt])
            self._fuse([1.0, 0.0, 0.0], z, c.depth_noise ** 2)
            self._fuse([0.0, 1.0, 0.0], th, max(c.pitch_noise ** 2, R_MIN))
        if zr is not None and c.use_depth_rate:
            self._fuse([0.0, -u, 1.0], zr, max(c.depth_rate_noise ** 2, R_MIN))
        self.u, self.q = u, q
        return self.x, -u * self.x[1] + self.x[2]


CONFIGS = [
    ObserverConfig(enabled=True),
    ObserverConfig(enabled=True, use_depth_rate=True, depth_noise=0.05, pitch_noise=0.003,
                   pitch_rate_noise=0.01, depth_rate_noise=0.03, depth_process_noise=0.02,
                   heave_process_noise=0.01, heave_initial_std=0.3),
    ObserverConfig(enabled=True, use_depth_rate=True, pitch_noise=0.0, depth_rate_noise=0.0,
                   pitch_rate_noise=0.0, depth_process_noise=0.0, heave_process_noise=0.0),
]


@pytest.mark.parametrize('cfg', CONFIGS)
def test_agrees_with_the_matrix_kalman_filter(cfg):
    """Random measurements, dt in [0.01, 0.1], U in [0.5, 3], a depth rate on half of the
    steps: state, estimate and covariance equal the matrix filter's to rounding."""
    rng = np.random.default_rng(3)
    obs, ref = DepthObserver(cfg), MatrixKalman(cfg)
    for k in range(300):
        dt = rng.uniform(0.01, 0.1)
        z, th, q = 10.0 + rng.normal(0, 0.5), rng.normal(0, 0.1), rng.normal(0, 0.05)
        u = rng.uniform(0.5, 3.0)
        zr = rng.normal(0, 0.2) if (k % 2 or k == 0) else None
        est = obs.update(dt, z, th, q, u, zr)
        x, rate = ref.update(dt, z, th, q, u, zr)
        assert_allclose([est.depth, est.pitch, est.heave], x, rtol=1e-9, atol=1e-11)
        assert est.depth_rate == pytest.approx(rate, rel=1e-9, abs=1e-11)
        assert_allclose(obs.covariance, ref.P, rtol=1e-8, atol=1e-15)


def test_depth_rate_is_ignored_unless_enabled():
    a = DepthObserver(ObserverConfig(enabled=True))
    b = DepthObserver(ObserverConfig(enabled=True))
    for k in range(50):
        ea = a.update(DT, 1.0 + 0.01 * k, 0.0, 0.0, 2.0, depth_rate=5.0)
        eb = b.update(DT, 1.0 + 0.01 * k, 0.0, 0.0, 2.0)
        assert ea == eb


def test_noiseless_kinematics_are_tracked_exactly():
    """Constant pitch rate 0.01 rad/s at U = 2: theta = 0.05 + q t, z = 5 - U (0.05 t + q t^2
    / 2). The prediction is exact, so every innovation is zero: the estimate is the truth and
    the heave stays 0."""
    obs = DepthObserver(ObserverConfig(enabled=True))
    u, q, th0 = 2.0, 0.01, 0.05
    for k in range(500):
        t = k * DT
        th = th0 + q * t
        z = 5.0 - u * (th0 * t + 0.5 * q * t * t)
        e = obs.update(DT, z, th, q, u)
        assert e.depth == pytest.approx(z, abs=1e-10)
        assert e.pitch == pytest.approx(th, abs=1e-12)
        assert e.heave == pytest.approx(0.0, abs=1e-9)
        assert e.depth_rate == pytest.approx(-u * th, abs=1e-9)


def test_constant_heave_is_estimated_from_depth_alone():
    """Level (theta = 0) and sinking at w = 0.07 m/s: the heave estimate converges to w and
    the depth rate estimate to w; with the speed changing the estimate stays (theta = 0)."""
    obs = DepthObserver(ObserverConfig(enabled=True))
    for k in range(3000):
        e = obs.update(DT, 3.0 + 0.07 * k * DT, 0.0, 0.0, 1.5 if k < 1500 else 2.5)
    assert e.heave == pytest.approx(0.07, abs=1e-4)
    assert e.depth_rate == pytest.approx(0.07, abs=1e-4)
    assert obs.covariance[2][2] < 0.1 ** 2 / 100


def test_depth_estimate_variance_is_below_the_sensor_noise():
    """Level at 10 m, depth noise 0.05 m: the estimate's error variance after the start-up is
    below a tenth of the sensor's, and the filter's own P_zz is below the sensor variance."""
    cfg = ObserverConfig(enabled=True, depth_noise=0.05)
    rng = np.random.default_rng(7)
    obs = DepthObserver(cfg)
    err = []
    for k in range(4000):
        e = obs.update(DT, 10.0 + rng.normal(0, 0.05), 0.0, 0.0, 2.0)
        err.append(e.depth - 10.0)
    var = np.var(err[1000:])
    assert var < 0.05 ** 2 / 10
    assert obs.covariance[0][0] < 0.05 ** 2 / 10


def test_first_update_initializes_from_the_measurements():
    c = ObserverConfig(enabled=True, depth_noise=0.03, pitch_noise=0.0, heave_initial_std=0.2)
    obs = DepthObserver(c)
    assert not obs.started and obs.covariance is None and obs.estimate() is None
    e = obs.update(DT, 4.0, 0.1, 0.02, 2.0)
    assert obs.started
    assert (e.depth, e.pitch, e.heave) == (4.0, 0.1, 0.0)
    assert e.depth_rate == pytest.approx(-0.2, rel=1e-15)
    assert obs.covariance == [[0.03 ** 2, 0.0, 0.0], [0.0, R_MIN, 0.0], [0.0, 0.0, 0.2 ** 2]]
    # the pitch rate of the first update is the input of the first prediction
    e = obs.update(DT, 4.0, 0.1, 0.0, 2.0)
    assert e.pitch > 0.1


def test_first_update_fuses_a_measured_depth_rate():
    """use_depth_rate: the first update fuses the depth rate, so the heave estimate moves
    toward rate + U theta; without the option it stays 0."""
    c = ObserverConfig(enabled=True, use_depth_rate=True)
    e = DepthObserver(c).update(DT, 4.0, 0.0, 0.0, 2.0, depth_rate=0.1)
    p_ww, r = c.heave_initial_std ** 2, c.depth_rate_noise ** 2
    # H = [0, -U, 1]: s = U^2 P_tt + P_ww + r, K_w = P_ww / s
    s = 4.0 * c.pitch_noise ** 2 + p_ww + r
    assert e.heave == pytest.approx(p_ww / s * 0.1, rel=1e-12)
    assert DepthObserver(ObserverConfig(enabled=True)).update(
        DT, 4.0, 0.0, 0.0, 2.0, depth_rate=0.1).heave == 0.0


def test_noiseless_depth_rate_on_the_first_update_is_well_posed():
    """depth_rate_noise 0, heave_initial_std 0, U = 0: the first update's depth-rate fusion
    has the variance floor too (it divided by zero: s = U^2 P_tt + P_ww + r = 0)."""
    c = ObserverConfig(enabled=True, use_depth_rate=True, heave_initial_std=0.0,
                       depth_rate_noise=0.0)
    e = DepthObserver(c).update(DT, 1.0, 0.0, 0.0, 0.0, depth_rate=0.1)
    assert all(math.isfinite(v) for v in (e.depth, e.pitch, e.heave, e.depth_rate))


def test_non_finite_depth_rate_is_refused_even_when_not_used():
    obs = DepthObserver(ObserverConfig(enabled=True))
    obs.update(DT, 1.0, 0.0, 0.0, 2.0)
    before = (obs.estimate(), obs.covariance)
    for dt in (-DT, 0.0):
        with pytest.raises(ValueError, match='dt'):
            obs.update(dt, 1.0, 0.0, 0.0, 2.0)
    with pytest.raises(ValueError, match='non-finite'):
        obs.update(DT, 1.0, 0.0, 0.0, 2.0, depth_rate=math.inf)
    assert (obs.estimate(), obs.covariance) == before


FIELDS = ('depth_noise', 'pitch_noise', 'pitch_rate_noise', 'depth_rate_noise',
          'depth_process_noise', 'heave_process_noise', 'heave_initial_std')


@pytest.mark.parametrize('field', FIELDS)
def test_every_noise_field_refuses_negative_and_non_finite(field):
    for bad in (-1e-6, math.nan, math.inf):
        with pytest.raises(ConfigError, match=f'^observer.{field}:'):
            ObserverConfig(**{field: bad})
    if field != 'depth_noise':
        assert getattr(ObserverConfig(**{field: 0.0}), field) == 0.0


def test_defaults():
    c = ObserverConfig()
    assert (c.enabled, c.depth_noise, c.pitch_noise, c.pitch_rate_noise, c.depth_rate_noise,
            c.use_depth_rate, c.depth_process_noise, c.heave_process_noise,
            c.heave_initial_std) == (False, 0.02, 0.001, 0.002, 0.02, False, 0.01, 0.002, 0.1)
