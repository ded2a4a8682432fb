"""Issue 17, envelope protection: a limit on the actual pitch (``pitch_guard.*``) and the dive
rate planned from the pitch the fin can hold (``reference.hold_pitch.*``,
``design.holdable_pitch``)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from auv_depth_control.design import holdable_pitch
from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import default_controller_config
from auv_depth_control.reference import ReferenceConfig, ReferenceModel
from auv_plant_sim.remus import plant_for, RemusModel, RemusPlant
from auv_plant_sim.simulator import ActuatorConfig, NoiseConfig

DT = 0.02


def _remus_step(cfg, speed, depth=10.0, duration=60.0):
    """A +10 m step of the REMUS 100 at ``speed`` with a 0.4 rad, 0.5 rad/s, 0.1 s fin and
    2 cm depth noise: (max |actual pitch|, final depth)."""
    model = RemusModel(speed=speed, step_speed=speed)
    act = ActuatorConfig(limit=0.4, rate_limit=0.5, time_constant=0.1)
    plant = plant_for(model, DT, act, noise=NoiseConfig(depth_std=0.02, seed=3))
    ctrl = DualLoopController(cfg, DT)
    peak = 0.0
    for _ in range(int(duration / DT)):
        m = plant.measure()
        plant.step(ctrl.update(depth, m.depth, m.pitch, 0.0, pitch_rate=m.pitch_rate,
                               speed=m.speed))
        peak = max(peak, abs(plant.state[2]))
    return peak, plant.state[1]


@pytest.mark.parametrize('speed', [1.0, 1.5])
def test_the_guard_keeps_the_actual_pitch_within_the_limit(speed):
    """Without the guard the inner loop overshoots the saturated pitch reference by 7-10 deg;
    with it the actual pitch stays within pitch_limit + 2 deg, and the step still arrives."""
    cfg = default_controller_config()
    assert cfg.pitch_guard_time > 0.0
    lim = math.degrees(cfg.pitch_limit) + 2.0
    on, z_on = _remus_step(cfg, speed)
    off, _ = _remus_step(replace(cfg, pitch_guard_time=0.0), speed)
    assert math.degrees(off) > lim + 3.0
    assert math.degrees(on) <= lim
    assert abs(z_on - 10.0) < 0.5


def test_the_guard_bound_is_continuous_and_acts_only_near_the_limit():
    base = default_controller_config()
    # The raw measurements and the target as given (no observer, no reference model).
    cfg = replace(base, mode='pid', pitch_guard_time=1.0, pitch_guard_gain=2.0,
                  reference=replace(base.reference, enabled=False),
                  observer=replace(base.observer, enabled=False), heave_feedforward=False)
    lim = cfg.pitch_limit

    def ref(theta, q):
        c = DualLoopController(cfg, DT)
        c.update(50.0, 0.0, theta, 0.0, pitch_rate=q, speed=1.5)   # far above: dive hard
        return c.last.pitch_reference

    # Far from the limit: the reference saturates at -pitch_limit as before.
    assert ref(0.0, 0.0) == pytest.approx(-lim)
    # Predicted pitch theta + T q beyond -lim by x: the bound moves back by gain * x.
    x = 0.05
    assert ref(-lim + 0.1, -(0.1 + x)) == pytest.approx(-lim + 2.0 * x)
    # Continuous in the state (bumpless): a small change of q moves it a little.
    a, b = ref(-lim, -0.01), ref(-lim, -0.0101)
    assert abs(a - b) < 1e-3


def test_the_guard_batched_equals_scalar():
    cfg = replace(default_controller_config(), pitch_guard_time=1.5, pitch_guard_gain=2.0)
    th = np.array([-0.5, -0.3, 0.0, 0.2, 0.6])
    q = np.array([-0.2, 0.1, 0.0, 0.3, -0.1])
    b = DualLoopController(cfg, DT, batch=len(th))
    b.update(np.full(5, 30.0), np.zeros(5), th, np.zeros(5), pitch_rate=q,
             speed=np.full(5, 1.5))
    for i in range(len(th)):
        s = DualLoopController(cfg, DT)
        s.update(30.0, 0.0, float(th[i]), 0.0, pitch_rate=float(q[i]), speed=1.5)
        assert s.last.pitch_reference == pytest.approx(b.last.pitch_reference[i], abs=1e-12)


def _slow_fin_step(cfg, speed, duration=60.0):
    """A +10 m step of the REMUS 100 with a 0.2 rad/s, 0.1 s fin and delta_rate_limit 0.2 (what
    the actuator monitor de-rates it to): (max |actual pitch|, max depth, final depth)."""
    cfg = replace(cfg, delta_rate_limit=0.2)
    model = RemusModel(speed=speed, step_speed=speed)
    act = ActuatorConfig(limit=0.4, rate_limit=0.2, time_constant=0.1)
    plant = plant_for(model, DT, act, noise=NoiseConfig(depth_std=0.02, seed=3))
    ctrl = DualLoopController(cfg, DT)
    peak = zmax = 0.0
    for _ in range(int(duration / DT)):
        m = plant.measure()
        plant.step(ctrl.update(10.0, m.depth, m.pitch, 0.0, pitch_rate=m.pitch_rate,
                               speed=m.speed))
        peak, zmax = max(peak, abs(plant.state[2])), max(zmax, plant.state[1])
    return peak, zmax, plant.state[1]


@pytest.mark.parametrize('speed', [1.0, 2.0])
def test_the_braking_guard_keeps_a_slow_fin_within_the_limit(speed):
    """issue 17: with a 0.2 rad/s fin the plain guard (pitch_guard.brake 0) lets the actual
    pitch pass pitch_limit + 2 deg (22.8 / 24.7 deg measured): the fin needs ~1 s to swing back
    through zero. With the braking time |delta_s| / delta_rate_limit added to the look-ahead
    (x2.5) the pitch stays within it, with no more overshoot than 1 %."""
    cfg = default_controller_config()
    assert cfg.pitch_guard_brake == 0.0   # off by default (docs/schedule.md)
    lim = math.degrees(cfg.pitch_limit) + 2.0
    off, _, _ = _slow_fin_step(cfg, speed)
    on, zmax, z_end = _slow_fin_step(replace(cfg, pitch_guard_brake=2.5), speed)
    assert math.degrees(off) > lim + 0.5
    assert math.degrees(on) <= lim
    assert zmax < 10.1 and abs(z_end - 10.0) < 0.1


def test_the_braking_guard_acts_only_while_the_fin_pushes_toward_the_limit():
    base = default_controller_config()
    cfg = replace(base, mode='pid', pitch_guard_time=1.0, pitch_guard_gain=2.0,
                  delta_rate_limit=0.2, reference=replace(base.reference, enabled=False),
                  observer=replace(base.observer, enabled=False), heave_feedforward=False)
    lim = cfg.pitch_limit

    def ref(brake, fin, theta=-lim + 0.2, q=-0.1):
        c = DualLoopController(replace(cfg, pitch_guard_brake=brake), DT)
        c.last.delta_s = fin   # the fin as the previous step left it
        c.update(50.0, 0.0, theta, 0.0, pitch_rate=q, speed=1.5)   # far above: dive hard
        return c.last.pitch_reference

    # The fin nose-down (delta_s > 0) while the pitch falls: T grows by brake x |delta_s| / rate
    # = 2.5 x 0.1 / 0.2 = 1.25 s, predicted -lim + 0.2 - 2.25 x 0.1, the bound back by 2 x 0.025.
    assert ref(0.0, 0.1) == pytest.approx(-lim)
    assert ref(2.5, 0.1) == pytest.approx(-lim + 2.0 * 0.025)
    # The fin already braking (nose-up) or the pitch not moving toward the limit: no change.
    assert ref(2.5, -0.1) == pytest.approx(ref(0.0, -0.1))
    assert ref(2.5, 0.1, q=0.05) == pytest.approx(ref(0.0, 0.1, q=0.05))


def test_pitch_guard_parameters_are_checked():
    cfg = default_controller_config()
    for name in ('pitch_guard_time', 'pitch_guard_gain', 'pitch_guard_brake'):
        for bad in (-1.0, math.nan, math.inf):
            with pytest.raises(ConfigError, match=name):
                replace(cfg, **{name: bad})


@pytest.mark.parametrize('speed', [0.5, 0.6, 0.8])
def test_holdable_pitch_is_the_steady_dive_of_the_plant(speed):
    """The trim analysis against the nonlinear plant simulated with the stern plane held at
    0.4 - 0.1 rad: the mean pitch of the last 100 s equals it (at 0.8 m/s the plant still
    swings a few degrees around it). At 0.8 m/s it is ~24 deg, more than pitch_limit: the fin
    does not saturate at 6-9 deg there (that is the holdable pitch near 0.5 m/s)."""
    hp = holdable_pitch((speed,), delta_limit=0.4, margin=0.1)[0]
    plant = RemusPlant(RemusModel(speed=speed, speed_time_constant=0.0), 0.05,
                       ActuatorConfig(), x0=(0.0, 50.0, 0.0))
    th = []
    for k in range(int(300 / 0.05)):
        plant.step(0.3)
        if k * 0.05 > 200.0:
            th.append(plant.state[2])
    assert -float(np.mean(th)) == pytest.approx(hp, abs=math.radians(0.1))


def test_holdable_pitch_grows_with_speed_and_the_shipped_table_is_it():
    sp = (0.5, 0.6, 0.8, 1.0, 1.5)
    hp = holdable_pitch(sp)
    assert all(b > a for a, b in zip(hp, hp[1:-1]))
    ref = default_controller_config().reference
    assert ref.hold_speeds == sp
    assert ref.hold_pitch == pytest.approx(hp, abs=1e-4)


def test_the_reference_plans_the_dive_rate_from_the_holdable_pitch():
    table = ReferenceConfig(enabled=True, max_rate=5.0, speed_margin=0.9,
                            hold_speeds=(0.5, 1.0), hold_pitch=(0.1, 0.5))
    plain = replace(table, hold_speeds=(), hold_pitch=())
    lim = 0.31
    # 0.5 m/s: the fin holds 0.1 rad < pitch_limit: the rate limit follows it.
    assert table.rate_limit(0.5, lim) == pytest.approx(0.9 * 0.5 * math.sin(0.1))
    assert plain.rate_limit(0.5, lim) == pytest.approx(0.9 * 0.5 * math.sin(lim))
    # 0.75 m/s: interpolated 0.3 rad; 1.0 m/s: 0.5 > pitch_limit: pitch_limit.
    assert table.rate_limit(0.75, lim) == pytest.approx(0.9 * 0.75 * math.sin(0.3))
    assert table.rate_limit(1.0, lim) == pytest.approx(0.9 * 1.0 * math.sin(lim))
    # The reference model's rate stays within it on a long step.
    m = ReferenceModel(table, lim)
    m.reset(0.0)
    peak = max(abs(m.step(100.0, DT, 0.0, 0.5).rate) for _ in range(5000))
    assert peak == pytest.approx(0.9 * 0.5 * math.sin(0.1), rel=1e-9)


@pytest.mark.parametrize('bad, match', [
    (dict(hold_speeds=(1.0, 0.5), hold_pitch=(0.1, 0.2)), 'hold_pitch.speeds'),
    (dict(hold_speeds=(0.5,), hold_pitch=(0.1, 0.2)), 'hold_pitch.pitch'),
    (dict(hold_speeds=(0.5,), hold_pitch=(2.0,)), 'hold_pitch.pitch'),
    (dict(hold_speeds=(math.nan,), hold_pitch=(0.1,)), 'hold_pitch.speeds'),
])
def test_hold_table_is_checked(bad, match):
    with pytest.raises(ConfigError, match=match):
        ReferenceConfig(**bad)
