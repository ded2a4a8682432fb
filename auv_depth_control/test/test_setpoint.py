"""Tests of the depth reference generator (auv_depth_control.setpoint).

Families: profiles (step sequences and the sinusoid's value and rate), rate limit (max_rate
turns steps into ramps and bounds the sinusoid), clamping (min/max depth), validation.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.setpoint import SetpointConfig, SetpointGenerator


def _run(cfg, times):
    gen = SetpointGenerator(cfg)
    return np.array([gen.sample(t) for t in times], dtype=float).T   # depth, rate, clamped


# --- profiles --------------------------------------------------------------------------------

def test_step_sequence():
    """The reference is initial_depth before the first step and each depth from its time on."""
    cfg = SetpointConfig(initial_depth=2.0, step_times=(5.0, 10.0, 20.0),
                         step_depths=(5.0, 15.0, 8.0))
    times = [0.0, 4.999, 5.0, 9.999, 10.0, 19.0, 20.0, 100.0]
    z, rate, clamped = _run(cfg, times)
    assert_allclose(z, [2.0, 2.0, 5.0, 5.0, 15.0, 15.0, 8.0, 8.0], rtol=0, atol=0)
    assert not rate.any() and not clamped.any()


def test_sinusoid_value_and_rate():
    """The sinusoid is offset + A sin(2 pi t / P) and its rate is A (2 pi / P) cos(2 pi t / P)."""
    cfg = SetpointConfig(profile='sinusoid', sine_offset=10.0, sine_amplitude=5.0,
                         sine_period=60.0)
    t = np.linspace(0.0, 120.0, 241)
    z, rate, clamped = _run(cfg, t)
    w = 2.0 * math.pi / 60.0
    assert_allclose(z, 10.0 + 5.0 * np.sin(w * t), rtol=0, atol=1e-12)
    assert_allclose(rate, 5.0 * w * np.cos(w * t), rtol=0, atol=1e-12)
    assert not clamped.any()
    # The rate is the derivative of the value (central differences, error ~ A w^3 h^2 / 6).
    assert_allclose(np.gradient(z, t)[1:-1], rate[1:-1], atol=1e-3)


# --- rate limit ------------------------------------------------------------------------------

def test_max_rate_turns_a_step_into_a_ramp():
    """With max_rate, a step becomes a ramp of that slope, reported as the rate while ramping."""
    cfg = SetpointConfig(initial_depth=0.0, step_times=(1.0,), step_depths=(10.0,),
                         max_rate=0.5)
    t = np.arange(0.0, 30.0, 0.1)
    z, rate, _ = _run(cfg, t)
    ramp = np.clip(0.5 * (t - 0.9), 0.0, 10.0)   # the first limited sample is at t = 1.0
    assert_allclose(z, ramp, rtol=0, atol=1e-9)
    ramping = (t >= 1.0) & (ramp < 10.0 - 1e-9)
    assert_allclose(rate[ramping], 0.5, rtol=0, atol=0)
    assert_allclose(rate[~ramping], 0.0, rtol=0, atol=0)
    assert np.max(np.abs(np.diff(z)) / 0.1) <= 0.5 * (1 + 1e-9)


def test_max_rate_on_a_downward_step():
    """The limit acts both ways: a step up the water column ramps at -max_rate."""
    cfg = SetpointConfig(initial_depth=20.0, step_times=(1.0,), step_depths=(10.0,),
                         max_rate=1.0)
    z, rate, _ = _run(cfg, [0.0, 1.0, 2.0, 3.0])
    assert_allclose(z, [20.0, 19.0, 18.0, 17.0], atol=1e-12, rtol=0)
    assert_allclose(rate[1:], -1.0, rtol=0, atol=0)


def test_max_rate_bounds_a_fast_sinusoid():
    """A sinusoid faster than max_rate is slowed to it: neither the slope of the reference nor
    its reported rate (first sample included) exceeds the limit."""
    cfg = SetpointConfig(profile='sinusoid', sine_offset=10.0, sine_amplitude=5.0,
                         sine_period=10.0, max_rate=1.0)   # A w = 3.1 m/s > 1 m/s
    t = np.arange(0.0, 40.0, 0.05)
    z, rate, _ = _run(cfg, t)
    assert np.max(np.abs(np.diff(z)) / 0.05) <= 1.0 * (1 + 1e-9)
    assert np.max(np.abs(rate)) == pytest.approx(1.0, abs=1e-12)
    assert abs(rate[0]) <= 1.0       # no previous sample to limit against, still bounded


# --- clamping --------------------------------------------------------------------------------

def test_clamping_to_min_and_max_depth():
    """References beyond [min_depth, max_depth] are clamped, flagged, and have zero rate."""
    cfg = SetpointConfig(initial_depth=-5.0, step_times=(1.0, 2.0), step_depths=(150.0, 50.0),
                         min_depth=0.0, max_depth=100.0)
    z, rate, clamped = _run(cfg, [0.0, 1.0, 2.0])
    assert_allclose(z, [0.0, 100.0, 50.0], rtol=0, atol=0)
    assert clamped.tolist() == [1.0, 1.0, 0.0]
    assert not rate.any()


def test_clamped_sinusoid_has_zero_rate():
    """Where a sinusoid is clamped, its rate is reported as 0 (the reference is flat)."""
    cfg = SetpointConfig(profile='sinusoid', sine_offset=2.0, sine_amplitude=5.0,
                         sine_period=60.0, min_depth=0.0)
    z, rate, clamped = _run(cfg, [45.0])             # sin = -1: raw depth -3 m
    assert (z[0], rate[0], clamped[0]) == (0.0, 0.0, 1.0)


# --- validation ------------------------------------------------------------------------------

@pytest.mark.parametrize('kwargs,field', [
    (dict(profile='square'), 'profile'),
    (dict(step_times=(0.0, 1.0), step_depths=(5.0,)), 'step_depths'),
    (dict(step_times=(2.0, 1.0), step_depths=(5.0, 6.0)), 'step_times'),
    (dict(step_times=(1.0, 1.0), step_depths=(5.0, 6.0)), 'step_times'),
    (dict(step_times=(float('nan'),), step_depths=(5.0,)), 'step_times'),
    (dict(sine_period=0.0), 'sine_period'),
    (dict(max_rate=-1.0), 'max_rate'),
    (dict(min_depth=10.0, max_depth=10.0), 'max_depth'),
    (dict(initial_depth=float('inf')), 'initial_depth'),
])
def test_invalid_configuration_is_refused(kwargs, field):
    """Each invalid setting raises ConfigError naming setpoint.<field>."""
    with pytest.raises(ConfigError, match=rf'^setpoint\.{field}'):
        SetpointConfig(**kwargs)
