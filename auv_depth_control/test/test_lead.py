"""Tests of the Tustin-discretized lead compensator (auv_depth_control.lead).

Families: gains (DC gain K, high-frequency gain K / alpha, coefficients equal the closed-form
Tustin map), phase (maximum lead asin((1 - alpha) / (1 + alpha)) at 1 / (T sqrt(alpha))),
reset (bumpless and steady-state resets), validation.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.signal import dfreqresp, lfilter

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.lead import LeadCompensator, LeadConfig

CASES = [  # (K, T, alpha, dt)
    (1.0, 2.0, 0.1, 0.02),
    (2.5, 0.7, 0.3, 0.01),
    (-0.8, 5.0, 0.05, 0.1),
]


def _freq(lead, w):
    """Discrete frequency response at w rad/s."""
    _, h = dfreqresp(([lead.b0, lead.b1], [1.0, lead.a1], lead.dt), w=np.atleast_1d(w) * lead.dt)
    return h


# --- gains -----------------------------------------------------------------------------------

@pytest.mark.parametrize('k,t,alpha,dt', CASES)
def test_coefficients_are_the_tustin_map(k, t, alpha, dt):
    """b0, b1, a1 equal the bilinear transform of K (T s + 1) / (alpha T s + 1) (1e-12)."""
    lead = LeadCompensator(LeadConfig(k, t, alpha), dt)
    den = 2.0 * alpha * t + dt
    assert_allclose([lead.b0, lead.b1, lead.a1],
                    [k * (2.0 * t + dt) / den, k * (dt - 2.0 * t) / den,
                     (dt - 2.0 * alpha * t) / den], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('k,t,alpha,dt', CASES)
def test_step_response_first_sample_and_final_value(k, t, alpha, dt):
    """The step response starts at b0 (-> K / alpha as dt -> 0) and settles at the DC gain K."""
    lead = LeadCompensator(LeadConfig(k, t, alpha), dt)
    n = int(round(40.0 * alpha * t / dt)) + 10       # 40 time constants of the pole
    y = [lead(1.0) for _ in range(n)]
    assert_allclose(y[0], k * (2.0 * t + dt) / (2.0 * alpha * t + dt), rtol=1e-12)
    # K / alpha - b0 = K dt (1 - alpha) / (alpha (2 alpha T + dt)) <= (K / alpha) dt / (2 alpha T)
    assert abs(y[0] - k / alpha) <= abs(k / alpha) * dt / (2.0 * alpha * t)
    assert_allclose(y[-1], k, rtol=1e-12)


def test_first_sample_tends_to_high_frequency_gain():
    """As dt shrinks, the first step-response sample approaches K / alpha."""
    errors = [abs(LeadCompensator(LeadConfig(1.0, 2.0, 0.1), dt)(1.0) - 10.0)
              for dt in (0.1, 0.01, 0.001)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.03


@pytest.mark.parametrize('k,t,alpha,dt', CASES)
def test_frequency_response_dc_and_nyquist(k, t, alpha, dt):
    """|H| is K at w = 0 and exactly K / alpha at Nyquist (Tustin maps s = inf to z = -1)."""
    lead = LeadCompensator(LeadConfig(k, t, alpha), dt)
    _, h = dfreqresp(([lead.b0, lead.b1], [1.0, lead.a1], dt), w=np.array([0.0, math.pi]))
    assert_allclose(h.real, [k, k / alpha], rtol=1e-12)
    assert_allclose(h.imag, 0.0, atol=1e-12 * abs(k / alpha))


# --- phase -----------------------------------------------------------------------------------

@pytest.mark.parametrize('k,t,alpha,dt', CASES)
def test_phase_lead_at_the_geometric_mean_frequency(k, t, alpha, dt):
    """The phase lead at w = 1 / (T sqrt(alpha)) is asin((1 - alpha) / (1 + alpha)).

    Tustin evaluates the continuous response at (2 / dt) tan(w dt / 2) instead of w, a relative
    shift of (w dt)^2 / 12 (<= 0.02 here) where the phase curve is flat: the phase error is
    second order in that shift, well under 1e-3 rad. At the pre-warped frequency
    (2 / dt) atan(w dt / 2) the lead is exact, and no frequency gives more.
    """
    cfg = LeadConfig(k, t, alpha)
    lead = LeadCompensator(cfg, dt)
    expected = math.asin((1.0 - alpha) / (1.0 + alpha))
    assert cfg.max_phase_lead == pytest.approx(expected, rel=1e-15)
    w_m = 1.0 / (t * math.sqrt(alpha))
    sign = math.copysign(1.0, k)
    phase = np.angle(sign * _freq(lead, w_m))[0]
    assert phase == pytest.approx(expected, abs=1e-3)
    w_warped = 2.0 / dt * math.atan(w_m * dt / 2.0)
    assert np.angle(sign * _freq(lead, w_warped))[0] == pytest.approx(expected, abs=1e-12)
    w = w_m * np.logspace(-2.0, 2.0, 4001)
    w = w[w < math.pi / dt]
    assert np.max(np.angle(sign * _freq(lead, w))) <= expected + 1e-12


# --- reset -----------------------------------------------------------------------------------

@pytest.mark.parametrize('k,t,alpha,dt', CASES + [(2.0, 1.0, 0.25, 0.5)])
def test_bumpless_reset_gives_y_next(k, t, alpha, dt):
    """After reset(u, y) the next output for input u is y; the last case has a1 = 0."""
    lead = LeadCompensator(LeadConfig(k, t, alpha), dt)
    for _ in range(5):
        lead(0.3)
    lead.reset(0.7, y=-1.25)
    assert lead.output == -1.25
    # A second bumpless reset from the reported output keeps the same next output.
    lead.reset(0.7, y=lead.output)
    assert lead(0.7) == pytest.approx(-1.25, abs=1e-12)
    # ... and the output then converges to K u.
    for _ in range(int(40.0 * alpha * t / dt) + 20):
        y = lead(0.7)
    assert y == pytest.approx(k * 0.7, abs=1e-9)


def test_steady_reset_holds_k_u():
    """reset(u) sets the steady state for input u: the output stays at K u."""
    lead = LeadCompensator(LeadConfig(1.5, 2.0, 0.1), 0.02)
    lead.reset(0.4)
    assert lead.output == pytest.approx(0.6)
    assert_allclose([lead(0.4) for _ in range(10)], 0.6, rtol=1e-12)


def test_difference_equation_matches_lfilter():
    """A random input through the compensator equals lfilter((b0, b1), (1, a1)) (1e-12)."""
    lead = LeadCompensator(LeadConfig(1.0, 2.0, 0.1), 0.02)
    u = np.random.default_rng(0).normal(size=500)
    assert_allclose([lead(v) for v in u], lfilter([lead.b0, lead.b1], [1.0, lead.a1], u),
                    rtol=1e-12, atol=1e-12)


# --- validation ------------------------------------------------------------------------------

@pytest.mark.parametrize('alpha', [0.0, 1.0, 1.5, -0.1, float('nan')])
def test_alpha_outside_zero_one_is_refused(alpha):
    """alpha must be in (0, 1) (a lead, not a lag): ConfigError naming lead.alpha."""
    with pytest.raises(ConfigError, match=r'^lead\.alpha'):
        LeadConfig(1.0, 2.0, alpha)


@pytest.mark.parametrize('kwargs,field', [
    (dict(time_constant=0.0), r'^lead\.time_constant'),
    (dict(time_constant=-1.0), r'^lead\.time_constant'),
    (dict(gain=float('inf')), r'^lead\.gain'),
])
def test_bad_lead_parameters_are_refused(kwargs, field):
    """A non-positive T or a non-finite gain raises ConfigError naming it."""
    with pytest.raises(ConfigError, match=field):
        LeadConfig(**{'gain': 1.0, 'time_constant': 2.0, 'alpha': 0.1, **kwargs})


@pytest.mark.parametrize('dt', [0.0, -0.01, float('nan'), float('inf')])
def test_bad_dt_is_refused(dt):
    """dt must be finite and > 0."""
    with pytest.raises(ConfigError, match='^dt'):
        LeadCompensator(LeadConfig(1.0, 2.0, 0.1), dt)
