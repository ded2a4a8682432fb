"""What each PID mechanism must achieve (auv_depth_control.pid), beyond "nothing jumps".

Families: integral action (on a loaded first-order lag, a plant that NEEDS the integral, every
anti-windup strategy reaches the setpoint, and anti-windup beats none), clamp (the integral
freezes exactly when the output is saturated and the error pushes further into the limit),
back-calculation (the pull is the stated fraction of the excess, never more than all of it),
tracking time (the fallbacks, positive, kp = 0 included), bumpless state (reset and set_gains
leave the documented state and the new gains act), limits (per-step limits only narrow),
derivative (switching the derivative off leaves no residue).
"""

import dataclasses

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.pid import ANTI_WINDUP, Pid, PidGains

# --- integral action -------------------------------------------------------------------------

TAU, LOAD, SETPOINT = 2.0, 0.5, 0.4     # y' = (u - load - y) / tau; holding 0.4 needs u = 0.9
Y0 = -1.0                               # start 1.4 below the setpoint: u saturates for ~20 s


def _loaded_lag(anti_windup, duration=80.0, dt=0.01, ki=0.8):
    """PI control of a first-order lag with a constant load on the input, |u| <= 1."""
    pid = Pid(PidGains(kp=3.0, ki=ki, output_min=-1.0, output_max=1.0,
                       anti_windup=anti_windup))
    a = np.exp(-dt / TAU)
    y, ys, us = Y0, [], []
    for _ in range(int(round(duration / dt))):
        u = pid.update(SETPOINT, y, dt)
        y = a * y + (1.0 - a) * (u - LOAD)      # exact ZOH step of the lag
        ys.append(y)
        us.append(u)
    return np.array(ys), np.array(us), pid


@pytest.mark.parametrize('anti_windup', ANTI_WINDUP)
def test_integral_action_removes_the_offset_of_a_constant_load(anti_windup):
    """On a loaded lag every strategy ends at the setpoint with u = setpoint + load, the
    integral carrying the whole load (proportional action alone would leave an offset)."""
    ys, us, pid = _loaded_lag(anti_windup)
    assert ys[-1] == pytest.approx(SETPOINT, abs=1e-6)
    assert us[-1] == pytest.approx(SETPOINT + LOAD, abs=1e-6)
    assert pid.integral == pytest.approx(SETPOINT + LOAD, abs=1e-5)
    assert not pid.saturated
    # Reference: P only settles where 3 (0.4 - y) - 0.5 = y, i.e. y = 0.175.
    p_only, _, _ = _loaded_lag(anti_windup, ki=0.0)
    assert p_only[-1] == pytest.approx((3.0 * SETPOINT - LOAD) / 4.0, abs=1e-6)


def test_anti_windup_overshoots_less_than_none_on_a_loaded_lag():
    """The output saturates at first; clamp and back-calculation overshoot less than none."""
    peaks = {aw: _loaded_lag(aw)[0].max() - SETPOINT for aw in ANTI_WINDUP}
    assert peaks['none'] > 0.05          # the wound-up integral overshoots by ~0.1
    assert peaks['clamp'] < 0.5 * peaks['none']
    assert peaks['back_calculation'] < 0.5 * peaks['none']
    _, us, _ = _loaded_lag('none')
    assert us[0] == 1.0       # the test has teeth: the output starts saturated


# --- clamp -----------------------------------------------------------------------------------

def _clamp(**kw):
    return Pid(PidGains(kp=1.0, ki=1.0, output_min=-1.0, output_max=1.0, anti_windup='clamp',
                        **kw))


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_clamp_freezes_while_a_small_error_pushes_into_the_limit(sign):
    """Saturated with an error of 0.5 pushing further (e < 1 too): the integral stays put."""
    pid = _clamp()
    pid.reset(sign * 3.0)           # bumpless: the integral is rebased so u = 3 (saturated)
    pid.update(sign * 0.5, 0.0, 0.01)
    i0 = pid.integral
    assert pid.saturated and i0 == pytest.approx(sign * 2.5)
    pid.update(sign * 0.5, 0.0, 0.01)
    assert pid.integral == i0


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_clamp_integrates_an_error_that_pulls_out_of_saturation(sign):
    """Saturated high with a negative error (or low with a positive one): integrate normally."""
    pid = _clamp()
    pid.reset(sign * 3.0)
    pid.update(-sign * 0.5, 0.0, 0.01)     # u = 3 sign, still saturated, error pulls back
    assert pid.saturated
    assert pid.integral == pytest.approx(sign * 3.5 - sign * 0.5 * 0.01, abs=1e-15)


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_clamp_integrates_at_exactly_the_limit(sign):
    """An output exactly at the limit is not saturated: the integral still integrates."""
    pid = _clamp()
    assert pid.update(sign * 1.0, 0.0, 0.01) == sign * 1.0   # u = kp e = limit exactly
    assert not pid.saturated
    assert pid.integral == pytest.approx(sign * 0.01, abs=1e-15)


# --- back-calculation ------------------------------------------------------------------------

def test_back_calculation_takes_the_stated_fraction_of_the_excess():
    """While saturated, I += ki e dt + (u_sat - u) dt / Tt, exactly."""
    pid = Pid(PidGains(kp=2.0, ki=0.5, output_min=-1.0, output_max=1.0, tracking_time=0.4))
    pid.update(1.0, 0.0, 0.01)               # u = 2, u_sat = 1
    assert pid.integral == pytest.approx(0.5 * 0.01 + (1.0 - 2.0) * 0.01 / 0.4, abs=1e-15)


def test_back_calculation_never_removes_more_than_the_excess():
    """A tracking time below dt removes the whole excess in one step, and no more."""
    pid = Pid(PidGains(kp=2.0, ki=0.5, output_min=-1.0, output_max=1.0, tracking_time=0.001))
    pid.update(1.0, 0.0, 0.01)
    assert pid.integral == pytest.approx(0.5 * 0.01 - 1.0, abs=1e-15)


# --- tracking time ---------------------------------------------------------------------------

@pytest.mark.parametrize('kw,expected', [
    (dict(kp=0.5, ki=0.25), 2.0),                       # Ti = kp / ki, kp < 1
    (dict(kp=0.5, ki=0.25, kd=0.5), 2.0 ** 0.5),        # sqrt(Ti Td) = sqrt(2 * 1)
    (dict(kp=0.0, ki=1.0), 1.0),                        # no Ti without kp: 1 s
    (dict(kp=0.0, ki=1.0, kd=0.5), 1.0),                # ... and no division by kp = 0
    (dict(kp=2.0), 1.0),                                # no integral: 1 s
    (dict(), 1.0),
])
def test_effective_tracking_time_fallbacks(kw, expected):
    """Tt is tracking_time if set, else sqrt(Ti Td), else Ti, else 1 s: always > 0."""
    assert PidGains(**kw).effective_tracking_time == pytest.approx(expected, rel=1e-15)


def test_kp_zero_with_integral_runs():
    """kp = 0 with an integral (and derivative) is a valid controller: pure I plus D."""
    pid = Pid(PidGains(kp=0.0, ki=2.0, kd=0.5, output_min=-1.0, output_max=1.0))
    out = [pid.update(1.0, 0.0, 0.1) for _ in range(3)]
    assert_allclose(out, [0.0, 0.2, 0.4], rtol=0, atol=1e-15)


def test_pd_offset_decays_at_the_default_tracking_time():
    """With ki = 0 and no tracking_time, the bumpless offset decays by (1 - dt / 1 s) a step."""
    pid = Pid(PidGains(kp=1.0))
    pid.reset(1.0)
    out = [pid.update(0.0, 0.0, 0.01) for _ in range(50)]
    assert_allclose(out, 0.99 ** np.arange(50), rtol=1e-12)


def test_pd_offset_is_removed_in_one_step_with_a_tracking_time_below_dt():
    """A tracking time below dt clears the bumpless offset in one step, exactly (no overshoot)."""
    pid = Pid(PidGains(kp=1.0, tracking_time=0.001))
    pid.reset(1.0)
    assert pid.update(0.0, 0.0, 0.01) == 1.0       # continues from the reset output
    assert pid.integral == 0.0
    assert pid.update(0.0, 0.0, 0.01) == 0.0


# --- bumpless state --------------------------------------------------------------------------

def test_reset_sets_the_documented_state():
    """reset(output) sets output and unsaturated to it and clears the saturation flag."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=1.0))
    pid.update(1.0, 0.0, 0.01)
    assert pid.saturated and pid.unsaturated == pytest.approx(10.0)
    pid.reset(0.25)
    assert (pid.output, pid.unsaturated, pid.saturated) == (0.25, 0.25, False)
    pid.reset()
    assert (pid.output, pid.unsaturated, pid.saturated, pid.integral) == (0.0, 0.0, False, 0.0)


def test_output_is_the_last_returned_value():
    """After each update, ``output`` equals the value update returned."""
    pid = Pid(PidGains(kp=3.0, ki=1.0, output_min=-1.0, output_max=1.0))
    for sp in (0.1, 0.2, 1.0, -0.5):
        u = pid.update(sp, 0.0, 0.01)
        assert pid.output == u


def test_set_gains_applies_the_new_gains():
    """After set_gains the output moves with the new kp (and continues from the old output)."""
    pid = Pid(PidGains(kp=1.0))
    pid.update(1.0, 0.0, 0.01)
    pid.set_gains(PidGains(kp=5.0, tracking_time=1e6))
    assert pid.gains.kp == 5.0
    u0 = pid.update(1.0, 0.0, 0.01)
    u1 = pid.update(1.0, 0.1, 0.01)
    assert u0 == pytest.approx(1.0, abs=1e-12)
    assert u0 - u1 == pytest.approx(5.0 * 0.1, rel=1e-4)


def test_gains_are_immutable():
    """PidGains is frozen: a change goes through set_gains, never by mutation."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        PidGains().kp = 1.0


# --- limits ----------------------------------------------------------------------------------

def test_per_step_limits_never_widen_the_range():
    """limits wider than [output_min, output_max] leave the configured range in force."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=1.0))
    assert pid.update(1.0, 0.0, 0.01, limits=(-5.0, 5.0)) == 1.0
    assert pid.update(-1.0, 0.0, 0.01, limits=(-5.0, 5.0)) == -1.0


def test_per_step_limits_act_on_both_sides():
    """The per-step lower limit bounds a negative demand, the upper one a positive demand."""
    pid = Pid(PidGains(kp=10.0, output_min=-1.0, output_max=1.0))
    assert pid.update(-1.0, 0.0, 0.01, limits=(-0.2, 0.3)) == -0.2
    assert pid.update(1.0, 0.0, 0.01, limits=(-0.2, 0.3)) == 0.3


# --- derivative ------------------------------------------------------------------------------

def test_switching_the_derivative_off_leaves_no_residue():
    """After set_gains to kd = 0 (filter kept), no derivative term remains: the output
    continues from the old output, and as the bumpless offset decays it tends to kp e alone."""
    pid = Pid(PidGains(kp=1.0, kd=2.0, derivative_filter=0.1))
    for k in range(20):
        pid.update(0.0, 0.05 * k, 0.01)     # a ramp: a large filtered derivative
    last = pid.output
    pid.set_gains(PidGains(kp=1.0, derivative_filter=0.1, tracking_time=0.5))
    y = 0.05 * 19
    assert pid.update(0.0, y, 0.01) == pytest.approx(last, abs=1e-12)
    assert abs(last + y) > 0.5             # the offset to remove is large
    for _ in range(1000):                  # 10 s = 20 tracking times
        u = pid.update(0.0, y, 0.01)
    assert u == pytest.approx(-y, abs=1e-6)
