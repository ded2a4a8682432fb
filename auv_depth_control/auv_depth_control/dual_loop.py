"""Dual-loop depth autopilot: outer depth loop -> pitch reference, inner pitch loop -> delta_s.

Sign conventions (depth positive down, pitch positive nose up, delta_s positive pitches the nose
down): the depth kinematics z_dot = -U theta and the pitch response theta/delta_s < 0 both invert
the sign, so

    e = z_ref - z             (positive: the vehicle is above the target and must dive)
    theta_ref = -v + theta_ff  (v: outer-loop output, positive asks for a dive)
    delta_s = -u               (u: inner PID on theta_ref - theta, positive asks for nose up)

Modes: ``fuzzy_lead`` (v = lead(u_gain F(e_gain e, de_gain de))), ``fuzzy`` (no lead) and
``pid`` (v = PID(e)). Optional extras: depth-rate feed-forward theta_ff = -z_ref_rate / U and an
integral term on e added to the fuzzy output. Mode switches and reconfiguration are bumpless:
the jump in theta_ref is captured as an offset that decays with ``bumpless_time``, and the inner
PID re-bases its integral on a gain change; the delta_s rate limit bounds what is left.

Vehicle-grade extras, each off by default (the defaults are the paper's controller, unchanged
to the bit):

- ``reference`` (ReferenceModel): the depth target is shaped into a reference depth, rate and
  acceleration within rate and acceleration limits, started from the vehicle's depth; the loops
  and the feed-forward use the shaped reference.
- ``observer`` (DepthObserver): the outer loop uses the filtered depth and the estimated depth
  rate: the change of error is z_ref_rate - z_dot_hat (no difference of noisy samples; in
  mode pid the derivative term is kd times it, the PID's own derivative filter is not used);
  the inner loop uses the filtered pitch. With ``heave_feedforward`` the pitch that cancels
  the estimated heave, w_hat / U, is added to the feed-forward (the observer's integral
  action, which cannot wind up: w_hat does not depend on the loop's saturation).
- outer integral (fuzzy: ``fuzzy_integral_gain``; pid with the observer: ``outer_pid.ki``):
  conditional integration (held while the pitch reference is saturated in the direction it
  pushes) and, with ``integral_band`` > 0, separation: it integrates only while
  |e| < integral_band.
- ``speed_scheduling``: ``update(..., speed=U)`` with the measured forward speed (floored at
  ``min_speed``; None: ``feedforward_speed``, the fallback): the feed-forward -z_ref_rate / U,
  the heave feed-forward w_hat / U, the observer's kinematics and the reference's rate limit
  use U, and the outer loop's output is scaled by feedforward_speed / U (the outer loop gain is
  proportional to U; feedforward_speed is the design speed).
- ``feedforward_lead_time`` T (with the reference model): theta_ff = -(z_r_dot + T z_r_ddot)
  / U, anticipating the inner loop's lag.
- ``lead_max_hf_gain`` > 0 refuses a lead whose high-frequency gain |K| / alpha exceeds it.
- ``inner_schedule`` (``inner_pid.schedule.*``, with ``speed_scheduling``): the inner PID's
  kp, ki, kd interpolated linearly in the table over the measured speed U, clamped at its
  ends (the fin's moment grows with U^2: one set of gains cannot hold the whole envelope).
  The gains follow U every step: the integral term is the PID's state, so a change of ki
  moves nothing and a change of kp or kd moves the command by dK times the error only;
  switching the table on or off, or changing it, is bumpless (the PID re-bases its
  integral). An empty table: the fixed ``inner_pid`` gains.

One law, one path: the paper's configuration is this update with the extras off (the same
operations in the same order as before they existed: its numbers are bit-identical). In mode
pid the outer loop is the ``Pid`` class in every configuration (its anti-windup, derivative
filter and tracking time act), with the observer's error rate as its derivative input when
the observer is on; its output range is the one that keeps the pitch reference (with the
feed-forward) within ``pitch_limit``, so anti-windup sees the real saturation. In the fuzzy
modes ``de_filter`` filters the error rate, from the observer or from differences.

Backend: ``DualLoopController(config, dt, batch=None)`` runs on floats (the node);
``batch=N`` runs N cases at once on numpy arrays of shape (N,) (the robustness study), the same
code (``auv_depth_control.backend``).
"""

from dataclasses import dataclass, field, replace
import math
from typing import Any

from auv_depth_control.backend import ops_for
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.fuzzy import controller_from_dict, MamdaniController
from auv_depth_control.lead import LeadCompensator, LeadConfig
from auv_depth_control.observer import DepthObserver, ObserverConfig
from auv_depth_control.pid import Pid, PidGains
from auv_depth_control.reference import ReferenceConfig, ReferenceModel

__all__ = ['MODES', 'DualLoopConfig', 'DualLoopController', 'GainSchedule', 'LoopOutput']

MODES = ('fuzzy_lead', 'fuzzy', 'pid')


def _pos(name, v, allow_zero=False):
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise ConfigError(f'{name}: must be finite and {">=" if allow_zero else ">"} 0, got {v}')


@dataclass(frozen=True)
class GainSchedule:
    """PID gains tabulated over forward speed: linear interpolation, clamped at the ends.
    ``speeds`` empty = no schedule."""

    speeds: tuple = ()
    kp: tuple = ()
    ki: tuple = ()
    kd: tuple = ()
    name: str = 'inner_pid.schedule'

    def __post_init__(self):
        n = self.name
        for attr in ('speeds', 'kp', 'ki', 'kd'):
            vals = tuple(float(v) for v in getattr(self, attr))
            object.__setattr__(self, attr, vals)
            for v in vals:
                if not math.isfinite(v) or v < 0.0:
                    raise ConfigError(f'{n}.{attr}: values must be finite and >= 0, got {v}')
            if attr != 'speeds' and len(vals) != len(self.speeds):
                raise ConfigError(f'{n}.{attr}: {len(vals)} values for {len(self.speeds)} '
                                  f'speeds (one per speed)')
        sp = self.speeds
        if any(v <= 0.0 for v in sp):
            raise ConfigError(f'{n}.speeds: must be > 0 m/s, got {list(sp)}')
        if any(b <= a for a, b in zip(sp, sp[1:])):
            raise ConfigError(f'{n}.speeds: must be strictly increasing, got {list(sp)}')
        for attr in ('ki', 'kd'):
            vals = getattr(self, attr)
            if vals and 0.0 in vals and any(v > 0.0 for v in vals):
                raise ConfigError(f'{n}.{attr}: either every value is 0 (no '
                                  f'{"integral" if attr == "ki" else "derivative"} action) '
                                  f'or none, got {list(vals)}')
        if any(v == 0.0 for v in self.kp):
            raise ConfigError(f'{n}.kp: must be > 0, got {list(self.kp)}')

    @property
    def enabled(self):
        return len(self.speeds) > 0

    def gains_at(self, u, ops):
        """(kp, ki, kd) at speed ``u`` (float, or array with the ARRAY backend)."""
        sp = self.speeds
        if ops.array:
            import numpy as np
            return tuple(np.interp(u, sp, vals) for vals in (self.kp, self.ki, self.kd))
        if u <= sp[0]:
            return self.kp[0], self.ki[0], self.kd[0]
        if u >= sp[-1]:
            return self.kp[-1], self.ki[-1], self.kd[-1]
        j = 0
        while sp[j + 1] < u:
            j += 1
        # np.interp's arithmetic: slope (f1 - f0) / (x1 - x0) times (u - x0), plus f0.
        dx = u - sp[j]
        w = sp[j + 1] - sp[j]
        return tuple((vals[j + 1] - vals[j]) / w * dx + vals[j]
                     for vals in (self.kp, self.ki, self.kd))

    def base_gains(self, gains: PidGains) -> PidGains:
        """``gains`` with the table's first entry: the gains' structure (integral and
        derivative action on or off) for the PID's validation."""
        return replace(gains, kp=self.kp[0], ki=self.ki[0], kd=self.kd[0])

    def scaled(self, k: float) -> 'GainSchedule':
        """Every gain of the table x ``k`` (> 0): the actuator monitor's inner de-rating of a
        scheduled inner PID."""
        return replace(self, kp=tuple(v * k for v in self.kp),
                       ki=tuple(v * k for v in self.ki), kd=tuple(v * k for v in self.kd))


@dataclass(frozen=True)
class DualLoopConfig:
    """The controller's configuration. No defaults: every value comes from the node schema
    (``auv_depth_control.parameters.controller``: ``default_controller_config()`` is the vehicle
    configuration, ``paper_controller_config()`` the paper's), so there is one definition of
    each. The extras after the paper's fields are off in the paper configuration."""

    mode: str
    # Fuzzy outer loop: tables in the PAPER_FUZZY layout, plus scaling gains.
    fuzzy: dict
    e_gain: float  # 1/m: e in the fuzzy universe = e_gain * e
    de_gain: float  # s/m
    u_gain: float  # rad per unit of fuzzy output
    de_filter: float  # s, first-order filter on the change of error (0 = none)
    fuzzy_integral_gain: float  # rad/(m s), 0 = off (the paper has none)
    fuzzy_integral_limit: float  # rad
    lead: LeadConfig
    outer_pid: PidGains
    inner_pid: PidGains
    feedforward: bool
    feedforward_speed: float  # m/s, U in theta_ff = -z_ref_rate / U
    pitch_limit: float  # rad
    delta_limit: float  # rad
    delta_rate_limit: float  # rad/s, 0 = off
    bumpless_time: float  # s
    default_output: float  # fuzzy output when no rule fires
    # -- vehicle-grade extras (off in the paper's configuration) --
    reference: ReferenceConfig
    observer: ObserverConfig
    heave_feedforward: bool  # add w_hat / U to the pitch feed-forward (observer)
    speed_scheduling: bool  # use the measured speed given to update()
    min_speed: float  # m/s, floor of the measured speed
    integral_band: float  # m, outer integral only while |e| < band (0 = always)
    lead_max_hf_gain: float  # bound on |K| / alpha of the lead (0 = no bound)
    feedforward_lead_time: float  # s, theta_ff = -(z_r_dot + T z_r_ddot) / U (reference)
    inner_schedule: GainSchedule = field(default_factory=GainSchedule)  # over U (scheduling)
    # Pitch envelope (issue 17): a limit on the actual pitch, not only on the reference.
    pitch_guard_time: float = 0.0   # s, look-ahead T of the predicted pitch (0 = off)
    pitch_guard_gain: float = 1.0   # rad of reference per rad of predicted excess
    pitch_guard_brake: float = 0.0  # x the fin's braking time added to T (0 = off)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f'mode: must be one of {MODES}, got {self.mode!r}')
        for name in ('e_gain', 'de_gain', 'u_gain', 'fuzzy_integral_gain',
                     'fuzzy_integral_limit', 'feedforward_speed', 'pitch_limit', 'delta_limit',
                     'delta_rate_limit', 'bumpless_time', 'de_filter', 'min_speed',
                     'integral_band', 'lead_max_hf_gain', 'feedforward_lead_time',
                     'pitch_guard_time', 'pitch_guard_gain', 'pitch_guard_brake'):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ConfigError(f'{name}: must be finite, got {v}')
        for name in ('e_gain', 'de_gain', 'feedforward_speed', 'pitch_limit', 'delta_limit',
                     'bumpless_time'):
            _pos(name, getattr(self, name))
        _pos('min_speed', self.min_speed)
        for name in ('fuzzy_integral_gain', 'fuzzy_integral_limit', 'delta_rate_limit',
                     'de_filter', 'integral_band', 'lead_max_hf_gain',
                     'feedforward_lead_time', 'pitch_guard_time', 'pitch_guard_gain',
                     'pitch_guard_brake'):
            _pos(name, getattr(self, name), allow_zero=True)
        if self.lead_max_hf_gain > 0.0:
            hf = abs(self.lead.gain) / self.lead.alpha
            if hf > self.lead_max_hf_gain:
                raise ConfigError(f'lead.alpha: high-frequency gain |K| / alpha = {hf:.6g} '
                                  f'exceeds lead_max_hf_gain {self.lead_max_hf_gain}')
        if self.heave_feedforward and not self.observer.enabled:
            raise ConfigError('heave_feedforward: needs the observer (observer.enabled)')
        # Build once to validate the fuzzy tables (raises ConfigError naming the field).
        object.__setattr__(self, '_fuzzy_engine',
                           controller_from_dict(self.fuzzy, self.default_output))

    @property
    def fuzzy_engine(self) -> MamdaniController:
        return self._fuzzy_engine  # type: ignore[attr-defined]  # set in __post_init__

    @property
    def inner_scheduled(self) -> bool:
        """Whether the inner gains follow the table (a table and speed scheduling on)."""
        return self.speed_scheduling and self.inner_schedule.enabled

    def with_changes(self, **changes) -> 'DualLoopConfig':
        return replace(self, **changes)


@dataclass
class LoopOutput:
    """One control step's command and the internal signals (for ControllerState). With a
    batch (``DualLoopController(..., batch=N)``) each field is an array over the cases."""

    delta_s: float = 0.0
    delta_s_unlimited: float = 0.0
    pitch_reference: float = 0.0
    pitch_error: float = 0.0
    depth_error: float = 0.0
    depth_error_rate: float = 0.0
    fuzzy_output: float = 0.0
    lead_output: float = 0.0
    feedforward_pitch: float = 0.0
    pitch_reference_saturated: bool = False
    delta_s_saturated: bool = False
    delta_s_rate_limited: bool = False
    reference_depth: float = math.nan     # m, shaped reference (reference model on)
    reference_rate: float = math.nan      # m/s
    reference_accel: float = math.nan     # m/s^2
    depth_estimate: float = math.nan      # m (observer on)
    depth_rate_estimate: float = math.nan  # m/s
    heave_estimate: float = math.nan      # m/s
    speed: float = math.nan               # m/s, the U the loops used


class DualLoopController:
    """The autopilot core: ``update`` once per control period with the latest measurements.

    ``batch`` None: floats (the node). ``batch=N``: the inputs (and the speed) are arrays of
    shape (N,), one element per case, stepped together by the same code.
    """

    def __init__(self, config: DualLoopConfig, dt: float, batch: int | None = None):
        _pos('dt', dt)
        self.dt = float(dt)
        self.batch = batch
        self.ops = ops_for(batch)
        self._apply(config, first=True)
        self.reset()

    def _apply(self, config, first=False):
        c = config
        o = self.ops
        old = None if first else self.config
        self.config = c
        self._fuzzy = c.fuzzy_engine
        self._fuzzy_eval = c.fuzzy_engine.many if o.array else c.fuzzy_engine
        inner = replace(c.inner_pid, output_min=-c.delta_limit, output_max=c.delta_limit)
        if c.inner_scheduled:
            inner = c.inner_schedule.base_gains(inner)
        # The outer PID's output range is set per step from the pitch limit (see update).
        outer = replace(c.outer_pid, output_min=-math.inf, output_max=math.inf)
        if first:
            self._inner = Pid(inner, o)
            self._outer = Pid(outer, o)
            self._lead = LeadCompensator(c.lead, self.dt, o)
        else:
            if inner != self._inner.gains or c.inner_scheduled != old.inner_scheduled or \
                    (c.inner_scheduled and c.inner_schedule != old.inner_schedule):
                self._inner.set_gains(inner)
            else:
                self._inner.gains = inner
            self._outer.set_gains(outer)
            if c.lead != self._lead.config:
                y = self._lead.output
                u_prev = self._lead._u
                self._lead = LeadCompensator(c.lead, self.dt, o)
                self._lead.reset(u_prev, y=y)
        self._decay = math.exp(-self.dt / c.bumpless_time)
        self._de_alpha = self.dt / (c.de_filter + self.dt)
        if first or c.observer != self._observer.config:
            self._observer = DepthObserver(c.observer, o)
        if first or c.reference != self._reference.config or \
                c.pitch_limit != self._reference.pitch_limit:
            self._reference = ReferenceModel(c.reference, c.pitch_limit, o)
        self._vehicle = c.observer.enabled or c.reference.enabled or c.speed_scheduling
        self._inner_sched = c.inner_scheduled

    def reset(self) -> None:
        self._inner.reset()
        self._outer.reset()
        self._lead.reset()
        self._e_prev: Any = None   # last depth error (float, or an array in a batch)
        self._de = 0.0
        self._integral = 0.0
        self._offset = 0.0
        self._arm = False
        self._started = False
        self._lead_fresh = False
        self._observer.reset()
        self._reference.reset()
        self.last = LoopOutput()

    @property
    def mode(self) -> str:
        return self.config.mode

    def set_mode(self, mode: str) -> None:
        """Switch the outer loop without a bump in the pitch reference."""
        self.reconfigure(replace(self.config, mode=mode))

    def reconfigure(self, config: DualLoopConfig) -> None:
        """Adopt a new (already validated) configuration without a bump."""
        old_mode = self.config.mode
        self._apply(config)
        if config.mode != old_mode:
            self._outer.reset()
            self._lead_fresh = True   # start the lead from the first fuzzy output it sees
            self._integral = 0.0
        if self._started:
            self._arm = True

    def hold(self, delta_s: float) -> None:
        """Reset the loops while an external command ``delta_s`` is applied (failsafe); control
        resumes from it, within the rate limit, with no stale integral or derivative state."""
        self.reset()
        self._inner.reset(output=-delta_s)   # bumpless: the next output continues from it
        self.last = LoopOutput(delta_s=delta_s, delta_s_unlimited=delta_s)

    def update(self, z_ref: float, z: float, theta: float, z_ref_rate: float = 0.0,
               pitch_override: float | None = None, pitch_rate: float | None = None,
               speed: float | None = None, depth_rate: float | None = None,
               delta_bounds: tuple | None = None) -> float:
        """One control step: returns delta_s (rad); details in ``self.last``.

        ``delta_bounds`` (lo, hi), rad: further bounds on delta_s for this step (the actuator
        monitor's window around the measured fin angle: anti-windup on the real angle), given
        to the inner PID with the amplitude and rate limits.

        ``pitch_override`` replaces the outer loop's pitch reference (depth-envelope failsafe).
        ``pitch_rate`` (rad/s; None: 0) feeds the observer, ``depth_rate`` (m/s, None: not
        measured) too when ``observer.use_depth_rate``; ``speed`` (m/s, None: the fallback
        ``feedforward_speed``) is used with ``speed_scheduling``. Without the vehicle-grade
        extras these three are ignored. Inputs must be finite (the node checks them); a
        non-finite input raises ValueError before any state changes.
        """
        o = self.ops
        if not o.all_finite(z_ref, z, theta, z_ref_rate):
            raise ValueError(f'non-finite input: z_ref={z_ref}, z={z}, theta={theta}, '
                             f'z_ref_rate={z_ref_rate}')
        # Every input is checked here, once: the parts below step without their own checks.
        for name, v in (('pitch_rate', pitch_rate), ('speed', speed),
                        ('depth_rate', depth_rate), ('pitch_override', pitch_override)):
            if v is not None and not o.all_finite(v):
                raise ValueError(f'non-finite input: {name}={v}')
        c, dt = self.config, self.dt
        sched = c.speed_scheduling and speed is not None
        if sched:
            u = o.maximum(speed, c.min_speed)
            scale = c.feedforward_speed / u
        else:
            u, scale = c.feedforward_speed, 1.0
        out = LoopOutput(speed=u) if self._vehicle else LoopOutput()
        # Everything the observer and the reference refuse (non-finite input, dt <= 0) has
        # been refused above, before any state changed: they step in place.
        obs = c.observer.enabled
        if obs:
            est = self._observer.step(dt, z, theta, 0.0 if pitch_rate is None else pitch_rate,
                                      u, depth_rate)
            z, theta = est.depth, est.pitch
            out.depth_estimate, out.depth_rate_estimate = est.depth, est.depth_rate
            out.heave_estimate = est.heave
        if c.reference.enabled:
            ref = self._reference
            if not ref.started:
                ref.reset(z)
            r = ref.advance(z_ref, dt, z_ref_rate, u if sched else None)
            z_ref, z_ref_rate = r.depth, r.rate
            out.reference_depth, out.reference_rate, out.reference_accel = \
                r.depth, r.rate, r.accel
        e = z_ref - z
        if obs:
            # The error rate from the estimates: no difference of noisy samples (mode pid: the
            # PID's derivative input, filtered by its own derivative filter; the fuzzy modes
            # filter it with de_filter).
            de = de_rate = z_ref_rate - est.depth_rate
            if c.de_filter > 0.0 and c.mode != 'pid':
                self._de = self._de + self._de_alpha * (de - self._de)
                de = self._de
        else:
            de_raw = 0.0 if self._e_prev is None else (e - self._e_prev) / dt
            self._de = self._de + self._de_alpha * (de_raw - self._de)
            de = self._de
        self._e_prev = e
        out.depth_error, out.depth_error_rate = e, de
        ff = -z_ref_rate / u if c.feedforward else 0.0
        if c.feedforward and c.reference.enabled and c.feedforward_lead_time > 0.0:
            # Anticipate the inner loop's lag with the reference's acceleration.
            ff = ff - c.feedforward_lead_time * r.accel / u
        if c.heave_feedforward:
            ff = ff + est.heave / u
        if obs and c.observer.wave_feedforward > 0.0:
            # Part g of the estimated wave heave rate: with the wave model's phase (a model of
            # the wave, not a lagging estimate) it takes 1 - g of the wave motion out
            # (observer.wave_feedforward; docs/waves.md).
            ff = ff + c.observer.wave_feedforward * est.wave_ff_rate / u
        out.feedforward_pitch = ff
        lim = c.pitch_limit
        g_lo, g_hi = -lim, lim
        if c.pitch_guard_time > 0.0:
            # Pitch envelope: the pitch predicted T ahead, theta + T q, beyond the limit pulls
            # the reference's bound back by gain times the excess, so the inner loop brakes
            # before the actual pitch passes the limit (continuous in the state: bumpless).
            q = 0.0 if pitch_rate is None else pitch_rate
            tp_hi = tp_lo = theta + c.pitch_guard_time * q
            k = c.pitch_guard_gain
            if c.pitch_guard_brake > 0.0 and c.delta_rate_limit > 0.0:
                # A slow fin: the time it needs to swing back through zero at its rate (the
                # monitor's estimate once it has de-rated delta_rate_limit) lengthens the
                # look-ahead on the side the fin is pushing the pitch (delta_s < 0: nose up).
                prev = self.last.delta_s
                tb = c.pitch_guard_brake / c.delta_rate_limit
                tp_hi = tp_hi + tb * o.maximum(-prev, 0.0) * o.maximum(q, 0.0)
                tp_lo = tp_lo + tb * o.maximum(prev, 0.0) * o.minimum(q, 0.0)
            g_hi = o.maximum(lim - k * o.maximum(tp_hi - lim, 0.0), -lim)
            g_lo = o.minimum(-lim + k * o.maximum(-lim - tp_lo, 0.0), lim)
        band_ok = True if c.integral_band <= 0.0 else o.abs(e) < c.integral_band
        # With the braking guard the outer PID's anti-windup sees the guard's bounds too.
        # (Bounds that cross, a fast pitch toward one limit from beyond the other: the midpoint.)
        if c.pitch_guard_brake > 0.0:
            mid = 0.5 * (g_lo + g_hi)
            cross = g_lo > g_hi
            g_lo, g_hi = o.where(cross, mid, g_lo), o.where(cross, mid, g_hi)
            b_lo, b_hi = g_lo, g_hi
        else:
            b_lo, b_hi = -lim, lim
        if c.mode == 'pid':
            # The output range that keeps the nominal theta_ref = -scale p + ff within the
            # limit (the bumpless offset is a transient on top: not part of the PID's range).
            p = self._outer.step(z_ref, z, dt,
                                   limits=((ff - b_hi) / scale, (ff - b_lo) / scale),
                                   rate=de_rate if obs else None, integrate=band_ok)
            out.pitch_reference_saturated = self._outer.saturated
            v = scale * p
        else:
            v = scale * (self._fuzzy_outer(e, de, out) + self._integral)
        # -- pitch reference: feed-forward, bumpless offset, limit
        theta_nom = -v + ff
        if self._arm:
            self._offset = self.last.pitch_reference - theta_nom
            self._arm = False
        theta_ref = theta_nom + self._offset
        self._offset = self._offset * self._decay
        if pitch_override is not None:
            theta_ref = pitch_override
            self._arm = True   # leave the override without a bump
        # (& | ^ on comparisons: bools on floats, element-wise on arrays, no call)
        sat = (theta_ref > lim) | (theta_ref < -lim)
        theta_ref = o.clip(theta_ref, -lim, lim)
        if c.pitch_guard_time > 0.0:
            sat = sat | (theta_ref > g_hi) | (theta_ref < g_lo)
            theta_ref = o.clip(theta_ref, g_lo, g_hi)
        out.pitch_reference_saturated = out.pitch_reference_saturated | sat
        if c.mode != 'pid' and c.fuzzy_integral_gain > 0.0:
            # Conditional integration: hold while the pitch reference is saturated by it;
            # with integral_band, only while |e| < band.
            grow = c.fuzzy_integral_gain * e * dt
            hold = out.pitch_reference_saturated & ((grow > 0.0) == (theta_nom < 0.0))
            il = c.fuzzy_integral_limit
            new = o.clamp(self._integral + grow, -il, il)
            self._integral = o.where(band_ok & (hold ^ True), new, self._integral)
        out.pitch_reference = theta_ref
        out.pitch_error = theta - theta_ref
        # -- inner loop: u = PID(theta_ref - theta), delta_s = -u, within the amplitude and
        # rate limits (given to the PID as output limits so that its anti-windup sees them).
        dl = c.delta_limit
        prev = self.last.delta_s
        if c.delta_rate_limit > 0.0:
            step = c.delta_rate_limit * dt
            lo, hi = o.maximum(-dl, prev - step), o.minimum(dl, prev + step)
            if o.array or lo > hi:
                # The previous command lies beyond a delta_limit just lowered: toward it
                # within the rate limit.
                cross = lo > hi
                pick = o.where(prev > 0.0, lo, hi)
                lo, hi = o.where(cross, pick, lo), o.where(cross, pick, hi)
        else:
            lo, hi = -dl, dl
        if delta_bounds is not None:
            # The monitor's window; a window out of reach this step: its nearest point.
            blo, bhi = o.maximum(lo, delta_bounds[0]), o.minimum(hi, delta_bounds[1])
            ok = blo <= bhi
            alt = o.where(delta_bounds[0] > hi, hi, lo)
            lo, hi = o.where(ok, blo, alt), o.where(ok, bhi, alt)
        gains = c.inner_schedule.gains_at(u, o) if sched and self._inner_sched else None
        delta = -self._inner.step(theta_ref, theta, dt, (-hi, -lo), None, True, gains)
        if not o.all_finite(delta):
            if o.array:
                raise FloatingPointError('non-finite command in a batched controller')
            # Numerically broken gains (overflow): never command it, hold within the limits.
            delta = min(max(prev, lo), hi)
            self.reset()
        out.delta_s = delta
        out.delta_s_unlimited = -self._inner.unsaturated
        big = o.abs(delta) >= dl
        out.delta_s_saturated = self._inner.saturated & big
        out.delta_s_rate_limited = self._inner.saturated & (big ^ True)
        self.last = out
        self._started = True
        return delta

    def _fuzzy_outer(self, e, de, out):
        c = self.config
        f = c.u_gain * self._fuzzy_eval(c.e_gain * e, c.de_gain * de)
        out.fuzzy_output = f
        if c.mode == 'fuzzy_lead':
            if self._lead_fresh:
                self._lead.reset(f)
                self._lead_fresh = False
            f = self._lead(f)
            out.lead_output = f
        return f
