"""Pid.set_gains before the first update (auv_depth_control.pid): nothing to be bumpless to.

A gain change before any update (a parameter set before the first state arrives) used to
pin the first output to 0 and load the integral with -(P + D): the PID then started from a
wound-up integral instead of its own first output.
"""

import pytest

from auv_depth_control.pid import Pid, PidGains


def _gains(kp):
    return PidGains(kp=kp, ki=1.0, kd=0.0, derivative_filter=0.0, output_min=-10.0,
                    output_max=10.0, anti_windup='back_calculation', tracking_time=0.0,
                    name='pid')


def test_set_gains_before_the_first_update_is_a_fresh_start():
    a = Pid(_gains(1.0))
    a.set_gains(_gains(2.0))
    b = Pid(_gains(2.0))
    assert a.update(1.0, 0.0, 0.1) == b.update(1.0, 0.0, 0.1) == pytest.approx(2.0 + 0.0)
    assert a.integral == b.integral


def test_set_gains_after_a_bumpless_reset_keeps_the_reset_output():
    p = Pid(_gains(1.0))
    p.reset(0.7)
    p.set_gains(_gains(2.0))
    assert p.update(1.0, 0.0, 0.1) == pytest.approx(0.7)


def test_set_gains_while_running_is_still_bumpless():
    p = Pid(_gains(1.0))
    p.update(1.0, 0.0, 0.1)
    y = p.update(1.0, 0.0, 0.1)
    p.set_gains(_gains(5.0))
    assert p.update(1.0, 0.0, 0.1) == pytest.approx(y)
