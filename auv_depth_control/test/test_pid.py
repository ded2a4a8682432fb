"""Tests of the discrete PID (auv_depth_control.pid).

Families: input checks (bad dt or non-finite inputs raise ValueError and change nothing),
terms (P, I, derivative on measurement with its filter), limits, anti-windup (clamping and
back-calculation recover from saturation faster than none), bumpless (reset(output) and
set_gains keep the output continuous), gains validation.
"""

import copy
from dataclasses import replace
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.pid import ANTI_WINDUP, Pid, PidGains


def _warm(gains=PidGains(kp=1.0, ki=0.5, kd=0.2, derivative_filter=0.05)):
    pid = Pid(gains)
    for k in range(20):
        pid.update(1.0, 0.05 * k, 0.01)
    return pid


def _snapshot(pid):
    return (pid.integral, pid.output, pid.unsaturated, pid.saturated, pid._d, pid._y_prev)


# --- input checks ----------------------------------------------------------------------------

@pytest.mark.parametrize('dt', [0.0, -0.01, float('nan'), float('inf')])
def test_bad_dt_raises_and_leaves_state_unchanged(dt):
    """dt <= 0 or non-finite raises ValueError; the next good update is as if it never came."""
    pid, twin = _warm(), _warm()
    before = _snapshot(pid)
    with pytest.raises(ValueError, match='dt'):
        pid.update(1.0, 0.5, dt)
    assert _snapshot(pid) == before
    assert pid.update(1.0, 0.9, 0.01) == twin.update(1.0, 0.9, 0.01)


@pytest.mark.parametrize('sp,meas', [(float('nan'), 0.0), (0.0, float('inf')),
                                     (-float('inf'), 0.0)])
def test_non_finite_input_raises_and_leaves_state_unchanged(sp, meas):
    """A non-finite setpoint or measurement raises ValueError without touching the state."""
    pid, twin = _warm(), _warm()
    before = _snapshot(pid)
    with pytest.raises(ValueError, match='non-finite'):
        pid.update(sp, meas, 0.01)
    assert _snapshot(pid) == before
    assert pid.update(1.0, 0.9, 0.01) == twin.update(1.0, 0.9, 0.01)


# --- terms -----------------------------------------------------------------------------------

def test_proportional_and_integral_terms():
    """u = kp e + ki sum(e dt): the integral is the state, accumulated after each output."""
    pid = Pid(PidGains(kp=2.0, ki=0.5))
    out = [pid.update(1.0, 0.0, 0.1) for _ in range(4)]
    assert_allclose(out, [2.0 + 0.05 * k for k in range(4)], rtol=1e-15)


def test_no_derivative_kick_on_a_setpoint_step():
    """Derivative acts on the measurement: a setpoint step gives no derivative spike."""
    pid = Pid(PidGains(kd=1.0))
    for _ in range(3):
        assert pid.update(0.0, 0.0, 0.01) == 0.0
    assert pid.update(10.0, 0.0, 0.01) == 0.0
    # A measurement step of the same size does give -kd dy/dt.
    assert pid.update(10.0, 0.1, 0.01) == pytest.approx(-1.0 * 0.1 / 0.01)


def test_derivative_filter_is_first_order():
    """With filter Tf, a measurement ramp of slope r gives D -> -kd r as 1 - (Tf/(Tf+dt))^k."""
    kd, tf, dt, r = 0.5, 0.1, 0.01, 2.0
    pid = Pid(PidGains(kd=kd, derivative_filter=tf))
    pid.update(0.0, 0.0, dt)
    out = [pid.update(0.0, r * dt * k, dt) for k in range(1, 51)]
    k = np.arange(1, 51)
    assert_allclose(out, -kd * r * (1.0 - (tf / (tf + dt)) ** k), rtol=1e-12)


# --- limits ----------------------------------------------------------------------------------

def test_output_limits():
    """The output is clipped to [output_min, output_max] and flagged as saturated."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=2.0))
    assert pid.update(1.0, 0.0, 0.01) == 2.0 and pid.saturated
    assert pid.unsaturated == pytest.approx(10.0)
    assert pid.update(-1.0, 0.0, 0.01) == -1.0 and pid.saturated
    assert pid.update(0.05, 0.0, 0.01) == pytest.approx(0.5) and not pid.saturated


@pytest.mark.parametrize('anti_windup', ANTI_WINDUP)
def test_proportional_only_has_no_memory_of_saturation(anti_windup):
    """Without integral action, the output after a saturated stretch is again exactly kp e."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=1.0, anti_windup=anti_windup))
    for _ in range(50):
        pid.update(1.0, 0.0, 0.01)
    assert pid.update(0.03, 0.0, 0.01) == pytest.approx(0.3, abs=1e-15)
    assert pid.integral == 0.0


def test_per_step_limits_narrow_the_range():
    """limits=(lo, hi) narrows the output range for one step only."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=1.0))
    assert pid.update(1.0, 0.0, 0.01, limits=(-0.2, 0.3)) == 0.3
    assert pid.update(1.0, 0.0, 0.01) == 1.0


# --- anti-windup -----------------------------------------------------------------------------

def _integrator_run(anti_windup, duration=60.0, dt=0.01):
    """PI control of y' = u, |u| <= 1, for a setpoint step of 10 (saturates for ~8 s)."""
    pid = Pid(PidGains(kp=1.0, ki=0.5, output_min=-1.0, output_max=1.0,
                       anti_windup=anti_windup))
    y, ts, ys = 0.0, [], []
    for k in range(int(duration / dt)):
        y += pid.update(10.0, y, dt) * dt
        ts.append((k + 1) * dt)
        ys.append(y)
    return _step_response(np.array(ts), np.array(ys), 10.0)


def _step_response(t, y, target, band=0.02):
    """Overshoot (% of the step), 2 % settling time (inside the band from then to the end)
    and the final error of a 0 -> target step; kept here so that the controller's tests need
    no simulator package (auv_plant_sim.studies.metrics computes the same)."""
    out = np.abs(y - target) > band * abs(target)
    last_out = np.nonzero(out)[0]
    settle = float(t[last_out[-1] + 1]) if len(last_out) and last_out[-1] + 1 < len(t) else \
        (float(t[0]) if not len(last_out) else math.nan)
    return {'overshoot_pct': max(0.0, float(np.max(y) - target) / target * 100.0),
            'settling_time': settle, 'steady_state_error': float(target - y[-1])}


def test_anti_windup_recovers_faster_than_none():
    """Clamping and back-calculation overshoot less and settle sooner than no anti-windup."""
    none = _integrator_run('none')
    assert none['overshoot_pct'] > 50.0      # the wound-up integral overshoots a lot
    for strategy in ('clamp', 'back_calculation'):
        m = _integrator_run(strategy)
        assert m['overshoot_pct'] < 0.2 * none['overshoot_pct']
        assert m['settling_time'] < 0.5 * none['settling_time']
        assert abs(m['steady_state_error']) < 1e-6


def test_clamp_freezes_integral_while_saturated():
    """With clamping the integral does not grow while the output is saturated the same way."""
    pid = Pid(PidGains(kp=1.0, ki=1.0, output_min=-1.0, output_max=1.0, anti_windup='clamp'))
    for _ in range(100):
        pid.update(5.0, 0.0, 0.01)
    assert pid.integral == 0.0 and pid.saturated


def test_back_calculation_pulls_the_integral_back():
    """Back-calculation bounds the integral while saturated (it settles where the pull
    (u_sat - u) / Tt balances ki e), whereas with none it grows without bound."""
    g = dict(kp=1.0, ki=1.0, output_min=-1.0, output_max=1.0, tracking_time=0.5)
    bc = Pid(PidGains(anti_windup='back_calculation', **g))
    none = Pid(PidGains(anti_windup='none', **g))
    for _ in range(2000):
        bc.update(5.0, 0.0, 0.01)
        none.update(5.0, 0.0, 0.01)
    # Equilibrium: ki e = (u - u_sat) / Tt with u = kp e + I: I = u_sat - kp e + ki e Tt.
    assert bc.integral == pytest.approx(1.0 - 5.0 + 5.0 * 0.5, abs=1e-6)
    assert none.integral == pytest.approx(100.0, rel=1e-9)


# --- bumpless --------------------------------------------------------------------------------

def test_bumpless_reset_continues_from_the_given_output():
    """After reset(output) the next output equals it, whatever the error and gains."""
    pid = _warm()
    pid.reset(0.37)
    assert pid.update(2.0, -1.0, 0.01) == pytest.approx(0.37, abs=1e-15)
    # A plain reset starts from zero state.
    pid.reset()
    assert pid.integral == 0.0 and pid.output == 0.0


def test_set_gains_keeps_the_output_continuous():
    """Changing gains mid-run re-bases the integral: no jump in the output at the change."""
    pid = _warm()
    fresh = copy.deepcopy(pid)
    last = pid.output
    pid.set_gains(PidGains(kp=5.0, ki=2.0, kd=1.0, derivative_filter=0.05))
    y_next = pid.update(1.0, 0.05 * 20, 0.01)
    assert y_next == pytest.approx(last, abs=1e-12)
    # Without the re-basing (gains replaced directly) the same step would jump.
    fresh.gains = PidGains(kp=5.0, ki=2.0, kd=1.0, derivative_filter=0.05)
    assert abs(fresh.update(1.0, 0.05 * 20, 0.01) - last) > 0.5


def test_pd_bumpless_offset_decays():
    """With ki = 0 the bumpless offset decays with the tracking time instead of persisting."""
    pid = Pid(PidGains(kp=1.0, tracking_time=0.5))
    pid.reset(1.0)
    for _ in range(500):      # 5 s = 10 tracking times
        u = pid.update(0.0, 0.0, 0.01)
    assert abs(u) < 1e-3


# --- gains validation ------------------------------------------------------------------------

@pytest.mark.parametrize('kwargs,field', [
    (dict(kp=-1.0), r'^pid\.kp'),
    (dict(ki=float('nan')), r'^pid\.ki'),
    (dict(kd=float('inf')), r'^pid\.kd'),
    (dict(derivative_filter=-0.1), r'^pid\.derivative_filter'),
    (dict(output_min=1.0, output_max=1.0), r'^pid\.output_min'),
    (dict(output_min=float('nan')), r'^pid\.output_min'),
    (dict(anti_windup='magic'), r'^pid\.anti_windup'),
])
def test_invalid_gains_are_refused(kwargs, field):
    """Invalid gains raise ConfigError (a ValueError) naming the field."""
    with pytest.raises(ConfigError, match=field):
        PidGains(**kwargs)
    assert set(ANTI_WINDUP) == {'none', 'clamp', 'back_calculation'}


def test_effective_tracking_time():
    """Tt defaults to sqrt(Ti Td), or Ti without derivative, unless set explicitly."""
    assert PidGains(kp=2.0, ki=0.5, kd=1.0).effective_tracking_time == \
        pytest.approx(math.sqrt(4.0 * 0.5))
    assert PidGains(kp=2.0, ki=0.5).effective_tracking_time == pytest.approx(4.0)
    assert PidGains(kp=2.0, ki=0.5, tracking_time=0.3).effective_tracking_time == 0.3


def test_tracking_time_never_zero_with_a_denormal_derivative_gain():
    """kd = 5e-324 makes Ti Td underflow to 0: the tracking time falls back to Ti (hypothesis
    found the ZeroDivisionError through test_safety)."""
    g = PidGains(kp=1.0, ki=2.48, kd=5e-324, name='inner_pid')
    assert g.effective_tracking_time == 1.0 / 2.48
    pid = Pid(replace(g, output_min=-0.3, output_max=0.3))
    assert math.isfinite(pid.update(10.0, 0.0, 0.02))
    tiny = PidGains(kp=5e-324, ki=2.48, name='inner_pid')   # Ti = kp / ki underflows to 0
    assert tiny.effective_tracking_time == 1.0
