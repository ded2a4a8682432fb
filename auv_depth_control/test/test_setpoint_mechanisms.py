"""What the depth reference generator must achieve (auv_depth_control.setpoint).

Families: first sample (a step at t = 0, or before the first sample, ramps from initial_depth
at max_rate: issue 9), rate limit off (max_rate = 0 gives the raw profile bit for bit), rate
limit on (a profile slower than the limit is untouched, value and rate; a repeated sample time
makes no progress; the ramp respects the depth limits), configuration (documented defaults,
immutable, every non-finite or inconsistent field refused).
"""

import dataclasses
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.setpoint import SetpointConfig, SetpointGenerator


def _run(cfg, times):
    gen = SetpointGenerator(cfg)
    return np.array([gen.sample(t) for t in times], dtype=float).T   # depth, rate, clamped


# --- first sample ----------------------------------------------------------------------------

@pytest.mark.parametrize('z0,target', [(0.0, 10.0), (20.0, 12.0)])
def test_step_at_t0_respects_max_rate(z0, target):
    """A step at t = 0 starts at initial_depth and ramps at max_rate, in either direction."""
    cfg = SetpointConfig(initial_depth=z0, step_times=(0.0,), step_depths=(target,),
                         max_rate=0.5)
    t = np.arange(0.0, 40.0, 0.1)
    z, rate, clamped = _run(cfg, t)
    sign = math.copysign(1.0, target - z0)
    ramp = z0 + sign * np.minimum(0.5 * t, abs(target - z0))
    assert_allclose(z, ramp, rtol=0, atol=1e-9)
    assert z[0] == z0
    assert np.max(np.abs(np.diff(z))) <= 0.5 * 0.1 * (1.0 + 1e-9)
    moving = (t > 0.0) & (np.abs(ramp - target) > 1e-9)
    assert_allclose(rate[moving], sign * 0.5, rtol=0, atol=0)
    assert rate[0] == 0.0 and not clamped.any()


def test_step_before_the_first_sample_ramps_too():
    """Sampling starts at t = 5 after steps at 0 and 2: the reference still starts at
    initial_depth and ramps to the current step's depth."""
    cfg = SetpointConfig(initial_depth=1.0, step_times=(0.0, 2.0), step_depths=(4.0, 6.0),
                         max_rate=1.0)
    z, rate, _ = _run(cfg, [5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0])
    assert_allclose(z, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 6.0], rtol=0, atol=1e-12)
    # The rate is max_rate while ramping; the sample that lands on the target has the raw
    # profile's rate again (0 for steps), as for any later step.
    assert_allclose(rate, [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0], rtol=0, atol=0)


def test_first_sample_without_a_step_is_the_initial_depth():
    """With max_rate and the first step later, the first samples are initial_depth exactly."""
    cfg = SetpointConfig(initial_depth=3.0, step_times=(10.0,), step_depths=(5.0,),
                         max_rate=0.2)
    z, rate, _ = _run(cfg, [0.0, 5.0, 9.99])
    assert z.tolist() == [3.0, 3.0, 3.0] and not rate.any()


# --- rate limit off --------------------------------------------------------------------------

STEPS = SetpointConfig(initial_depth=2.0, step_times=(0.0, 3.0, 7.5), step_depths=(12.0, 1.0,
                                                                                   40.0))
SINE = SetpointConfig(profile='sinusoid', sine_offset=8.0, sine_amplitude=3.0, sine_period=7.0)


@pytest.mark.parametrize('cfg', [STEPS, SINE], ids=['steps', 'sinusoid'])
def test_no_rate_limit_gives_the_raw_profile_bit_for_bit(cfg):
    """max_rate = 0: every sample is exactly raw(t) (the step at t = 0 included)."""
    times = [0.0, 0.0, 0.1, 2.999, 3.0, 3.0, 5.0, 7.5, 9.25, 20.0]
    gen = SetpointGenerator(cfg)
    for t in times:
        z, rate = gen.raw(t)
        assert gen.sample(t) == (z, rate, False)
    assert SetpointGenerator(STEPS).sample(0.0) == (12.0, 0.0, False)


# --- rate limit on ---------------------------------------------------------------------------

def test_a_profile_slower_than_the_limit_is_untouched():
    """A sinusoid whose peak rate (A w = 0.52 m/s) is under max_rate = 1 keeps its exact value
    and rate: the limit only acts when it must."""
    cfg = dataclasses.replace(SINE, sine_amplitude=5.0, sine_period=60.0, max_rate=1.0)
    free = dataclasses.replace(cfg, max_rate=0.0)
    t = np.arange(0.0, 120.0, 0.05)
    assert_allclose(_run(cfg, t), _run(free, t), rtol=0, atol=0)


def test_a_repeated_sample_time_makes_no_progress():
    """Sampling the same time twice while ramping gives the same depth and zero rate."""
    cfg = SetpointConfig(initial_depth=0.0, step_times=(1.0,), step_depths=(10.0,),
                         max_rate=1.0)
    gen = SetpointGenerator(cfg)
    gen.sample(0.0)
    gen.sample(1.0)
    z1, r1, _ = gen.sample(2.0)
    z2, r2, _ = gen.sample(2.0)
    assert (z1, r1) == (2.0, 1.0)
    assert (z2, r2) == (2.0, 0.0)
    assert gen.sample(3.0)[:2] == (3.0, 1.0)


def test_ramp_to_a_target_beyond_the_depth_limit():
    """A step beyond max_depth ramps at max_rate, is clamped (flagged, zero rate) once the
    ramp reaches max_depth, and holds there."""
    cfg = SetpointConfig(initial_depth=97.0, step_times=(0.0,), step_depths=(150.0,),
                         max_rate=1.0, max_depth=100.0)
    z, rate, clamped = _run(cfg, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    assert_allclose(z, [97.0, 98.0, 99.0, 100.0, 100.0, 100.0], rtol=0, atol=1e-12)
    assert_allclose(rate, [0.0, 1.0, 1.0, 1.0, 0.0, 0.0], rtol=0, atol=0)
    assert clamped.tolist() == [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]


def test_reported_rate_is_bounded_even_where_the_ramp_ends():
    """Where the ramp meets a fast raw profile again, the reported rate is still <= max_rate."""
    cfg = SetpointConfig(profile='sinusoid', sine_offset=10.0, sine_amplitude=5.0,
                         sine_period=10.0, max_rate=1.0)
    t = np.arange(0.0, 30.0, 0.01)
    _, rate, _ = _run(cfg, t)
    assert np.max(np.abs(rate)) <= 1.0
    assert np.min(rate) == -1.0 and np.max(rate) == 1.0


# --- configuration ---------------------------------------------------------------------------

def test_documented_defaults():
    """Defaults: a step from 0 to 10 m at t = 0, sinusoid 10 + 5 sin(2 pi t / 60), no rate
    limit, depth limits [0, 100] m."""
    c = SetpointConfig()
    assert (c.profile, c.initial_depth, c.step_times, c.step_depths) == \
        ('steps', 0.0, (0.0,), (10.0,))
    assert (c.sine_offset, c.sine_amplitude, c.sine_period) == (10.0, 5.0, 60.0)
    assert (c.max_rate, c.min_depth, c.max_depth) == (0.0, 0.0, 100.0)
    assert SetpointGenerator(c).sample(0.0) == (10.0, 0.0, False)


def test_configuration_is_immutable():
    """SetpointConfig is frozen."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        SetpointConfig().max_rate = 1.0


@pytest.mark.parametrize('name', ['initial_depth', 'sine_offset', 'sine_amplitude',
                                  'sine_period', 'max_rate', 'min_depth', 'max_depth'])
@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_every_non_finite_field_is_refused(name, bad):
    """Each scalar field must be finite: ConfigError naming it."""
    with pytest.raises(ConfigError, match=rf'^setpoint\.{name}: must be finite'):
        SetpointConfig(**{name: bad})


@pytest.mark.parametrize('kwargs,field', [
    (dict(step_times=(0.0,), step_depths=(float('inf'),)), 'step_times'),
    (dict(step_times=(0.0, 1.0), step_depths=(1.0, float('nan'))), 'step_times'),
    (dict(sine_period=-1.0), 'sine_period'),
    (dict(min_depth=10.0, max_depth=5.0), 'max_depth'),
    (dict(step_times=(0.0, 1.0, 1.0), step_depths=(1.0, 2.0, 3.0)), 'step_times'),
])
def test_inconsistent_configuration_is_refused(kwargs, field):
    """Non-finite step depths, a negative period, inverted depth limits, repeated times."""
    with pytest.raises(ConfigError, match=rf'^setpoint\.{field}'):
        SetpointConfig(**kwargs)


@pytest.mark.parametrize('kwargs', [
    dict(max_rate=0.0), dict(min_depth=-5.0, max_depth=-4.0), dict(step_times=(), step_depths=()),
    dict(step_times=(0.0, 1.0), step_depths=(1.0, 2.0)), dict(sine_period=1e-3),
])
def test_valid_edge_configurations_are_accepted(kwargs):
    """The boundaries of the valid ranges are accepted (zero rate limit, no steps, ...)."""
    SetpointConfig(**kwargs)
