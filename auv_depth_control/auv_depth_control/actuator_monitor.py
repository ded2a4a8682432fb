"""Actuator awareness: is the stern plane the one the controller was configured for?

Two detectors, each with a health level (OK / WARN / ERROR), a reason and a de-rating:

- ``FinFeedbackMonitor`` (fin feedback: the measured stern-plane angle, sensor_msgs/JointState
  from the servo). It predicts the angle a fin as configured would reach (the commands sent,
  the configured first-order lag ``time_constant``) over a horizon of ``HORIZON`` s from each
  measured angle, and looks at the samples where the real fin fell behind that prediction by
  more than ``gap_band``. From them, over the last ``WINDOW`` s:
  - a fin that stays put while the command asks it to move for ``stuck_time`` s: stuck when it
    is asked to move back toward (or past) neutral, more limited than configured when it is
    asked to go further out (the limit estimate is where it stays; a fin stuck away from
    neutral looks like a limit until the command asks it back);
  - a fin that moves, but slower than predicted, for ``evidence_time`` s of such samples:
    rate-limited (its speed does not grow with the distance to go; the estimate is the 90th
    percentile of its speed) or laggier (its speed is a fixed fraction of the distance to go;
    the effective lag, lag plus transport delay, is fitted on a grid; a lag that fits better
    is still taken for a rate limit when a rate limit with a lag fits three times better
    than the lag alone: a rate-limited fin, or a slow one behind a servo delay).
  De-rating: the controller's ``delta_rate_limit`` := the observed rate and the outer loop's
  gains x (observed / configured rate) ** ``outer_gain_exponent``; the inner loop's gains x
  (tau_0 + T) / (tau + T) for an effective lag tau (T = ``lag_reference_time``);
  ``delta_limit`` := the observed limit. A stuck fin is an ERROR (no de-rating can help);
  so is a rate or limit below ``error_ratio`` x the configured one.
- ``LimitCycleDetector`` (no fin feedback needed): a sustained oscillation of the loop's
  depth error, counted with hysteresis (crossings of +-``min_amplitude``): ``cycles`` full
  cycles with half-periods within [min_period, max_period] / 2 and within a factor 2 of each
  other, the peaks not decaying (the last >= 0.6 x the one a cycle earlier), while the command
  was at its rate or amplitude limit for at least ``saturation_fraction`` of the time (a
  limit cycle of the actuator, not a wave the loop follows). Each detection de-rates one
  level: ``delta_rate_limit`` and the outer gains x ``step``; after ``max_level`` levels a
  cycle that goes on is an ERROR.

Hysteresis: a de-rating is undone one step at a time only after ``recover_time`` s without
the finding (fin feedback: with the fin keeping up while the command used the de-rated
rate; limit cycle: without a cycle), and each relapse doubles that time, so a fault on the
edge does not make the loop chatter between two configurations. A de-rating never raises a
limit or a gain above what the parameters say (``Derating.apply`` takes the minimum).

``ActuatorSupervisor`` runs both around the ``Autopilot`` exactly as the controller node
does (``simulate`` calls the same object): the anti-windup window from the measured angle
before the step (``bounds``), the observation and the reconfiguration after it
(``after_step``). Pure Python and numpy, no ROS.
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from auv_depth_control.autopilot import ERROR, OK, WARN
from auv_depth_control.exceptions import ConfigError

__all__ = ['MonitorConfig', 'Derating', 'Finding', 'FinFeedbackMonitor', 'LimitCycleDetector',
           'ActuatorSupervisor', 'LEVEL_NAMES', 'HORIZON', 'WINDOW']

LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
HORIZON = 0.2      # s, prediction horizon of the configured fin
WINDOW = 10.0      # s, the samples a fin-feedback judgement looks at
EVAL_PERIOD = 0.25  # s between two judgements
_LAG_GRID = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0)   # x tau_0 (or + HORIZON / 4 steps)
_RATE_GRID = (1.0, 0.85, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)   # x the configured rate
_RATE_ABS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.12, 0.08, 0.05)   # rad/s, none configured


@dataclass(frozen=True)
class MonitorConfig:
    """Parameters ``actuator_monitor.*`` and ``limit_cycle.*`` of the controller schema."""

    enabled: bool = True
    feedback: bool = True            # use the fin feedback when present
    time_constant: float = 0.1       # s, the fin's lag as configured
    tracking_band: float = 0.05      # rad, anti-windup window beyond the configured lag
    gap_band: float = 0.03           # rad, behind the configured fin by more: behind
    evidence_time: float = 1.0       # s of behind-but-moving samples before a finding
    stuck_time: float = 2.0          # s not moving while asked to
    tolerance: float = 0.15          # rate / limit below (1 - tol) x configured: a finding
    lag_tolerance: float = 0.5       # effective lag above (1 + tol) x configured: a finding
    error_ratio: float = 0.3         # rate / limit below this x configured: ERROR
    recover_time: float = 120.0      # s
    outer_gain_exponent: float = 0.75
    lag_reference_time: float = 0.1  # s
    min_inner_scale: float = 0.0     # the inner de-rating never below this x the gains
    lc_enabled: bool = True
    lc_derate: bool = False          # answer a cycle by de-rating (else report only)
    lc_min_amplitude: float = 0.05   # m
    lc_min_period: float = 3.0       # s
    lc_max_period: float = 200.0     # s
    lc_cycles: int = 3
    lc_saturation_fraction: float = 0.05
    lc_step: float = 0.7
    lc_max_level: int = 4
    lc_recover_time: float = 600.0   # s

    def __post_init__(self):
        for name, lo, hi in (('time_constant', 0.0, 10.0), ('tracking_band', 0.0, 1.6),
                             ('gap_band', 1e-6, 1.6), ('evidence_time', 0.02, 1e4),
                             ('stuck_time', 0.02, 1e4), ('tolerance', 0.0, 0.99),
                             ('lag_tolerance', 0.0, 100.0), ('error_ratio', 0.0, 1.0),
                             ('recover_time', 0.0, math.inf), ('outer_gain_exponent', 0.0, 4.0),
                             ('lag_reference_time', 0.0, 100.0),
                             ('min_inner_scale', 0.0, 1.0),
                             ('lc_min_amplitude', 1e-6, math.inf),
                             ('lc_min_period', 0.02, math.inf), ('lc_max_period', 0.02, math.inf),
                             ('lc_saturation_fraction', 0.0, 1.0), ('lc_step', 0.05, 0.99),
                             ('lc_recover_time', 0.0, math.inf)):
            v = float(getattr(self, name))
            if not (lo <= v <= hi) or math.isnan(v):
                raise ConfigError(f'{_param(name)}: must be in [{lo}, {hi}], got {v}')
        if self.lc_max_period <= self.lc_min_period:
            raise ConfigError('limit_cycle.max_period: must be > limit_cycle.min_period')
        if not 1 <= int(self.lc_cycles) <= 100:
            raise ConfigError(f'limit_cycle.cycles: must be in [1, 100], got {self.lc_cycles}')
        if not 1 <= int(self.lc_max_level) <= 20:
            raise ConfigError(f'limit_cycle.max_level: must be in [1, 20], got '
                              f'{self.lc_max_level}')


def _param(field):
    return f'limit_cycle.{field[3:]}' if field.startswith('lc_') else f'actuator_monitor.{field}'


@dataclass(frozen=True)
class Derating:
    """What the loop is told: factors and limits, applied on the configuration of the
    parameters (``apply``); the identity is ``Derating()``."""

    rate_limit: float = math.inf    # rad/s, cap on delta_rate_limit
    delta_limit: float = math.inf   # rad, cap on delta_limit
    outer_scale: float = 1.0        # x the outer loop's gains
    inner_scale: float = 1.0        # x the inner PID's gains

    @property
    def active(self):
        return self != Derating()

    def combine(self, other):
        """The tighter of the two in every field."""
        return Derating(min(self.rate_limit, other.rate_limit),
                        min(self.delta_limit, other.delta_limit),
                        min(self.outer_scale, other.outer_scale),
                        min(self.inner_scale, other.inner_scale))

    def apply(self, cfg):
        """``cfg`` (the parameters' DualLoopConfig) de-rated; never above ``cfg``."""
        if not self.active:
            return cfg
        ch = {}
        if math.isfinite(self.rate_limit):
            r = max(self.rate_limit, 1e-3)
            ch['delta_rate_limit'] = r if cfg.delta_rate_limit <= 0.0 else \
                min(cfg.delta_rate_limit, r)
        if math.isfinite(self.delta_limit):
            ch['delta_limit'] = min(cfg.delta_limit, max(self.delta_limit, 0.01))
        k = min(1.0, self.outer_scale)
        if k < 1.0:
            o = cfg.outer_pid
            ch['outer_pid'] = replace(o, kp=o.kp * k, ki=o.ki * k, kd=o.kd * k)
            ch['u_gain'] = cfg.u_gain * k
            ch['fuzzy_integral_gain'] = cfg.fuzzy_integral_gain * k
        k = min(1.0, self.inner_scale)
        if k < 1.0:
            i = cfg.inner_pid
            ch['inner_pid'] = replace(i, kp=i.kp * k, ki=i.ki * k, kd=i.kd * k)
            if cfg.inner_schedule.enabled:
                # A scheduled inner PID takes its gains from the table: de-rate the table.
                ch['inner_schedule'] = cfg.inner_schedule.scaled(k)
        return cfg.with_changes(**ch)

    def describe(self):
        parts = []
        if math.isfinite(self.rate_limit):
            parts.append(f'delta_rate_limit {self.rate_limit:.3g} rad/s')
        if math.isfinite(self.delta_limit):
            parts.append(f'delta_limit {self.delta_limit:.3g} rad')
        if self.outer_scale < 1.0:
            parts.append(f'outer gains x{self.outer_scale:.2f}')
        if self.inner_scale < 1.0:
            parts.append(f'inner gains x{self.inner_scale:.2f}')
        return ', '.join(parts) or 'none'


@dataclass(frozen=True)
class Finding:
    level: int = OK
    reason: str = 'ok'
    derating: Derating = Derating()
    kind: str = ''              # '', 'rate', 'lag', 'limit', 'stuck', 'limit_cycle', ...
    since: float = math.nan     # s, when it was first reported
    estimate: float = math.nan  # the estimated rate (rad/s), lag (s) or limit (rad)


class _Recovery:
    """Undo a de-rating one step after ``base`` s of good evidence; each relapse (a new
    finding within twice the wait after an undo) doubles the wait."""

    def __init__(self, base):
        self.base = base
        self.wait = base
        self.good = 0.0
        self.last_undo = -math.inf

    def bad(self, t):
        if t - self.last_undo < 2.0 * self.wait:
            self.wait *= 2.0
        self.good = 0.0

    def credit(self, dt):
        self.good += dt
        return self.good >= self.wait

    def undone(self, t):
        self.good = 0.0
        self.last_undo = t


class FinFeedbackMonitor:
    """Compares the commands with the measured stern-plane angle (see the module doc)."""

    def __init__(self, config: MonitorConfig, rate_limit, delta_limit, dt):
        self.config = config
        self.rate_limit = float(rate_limit)    # configured (parameters), 0 = none
        self.delta_limit = float(delta_limit)
        self.dt = float(dt)
        n = int(round(WINDOW / self.dt)) + 1
        self._t = np.full(n, np.nan)
        self._c = np.zeros(n)
        self._m = np.zeros(n)
        self._i = 0           # samples written
        self._prev_cmd = None
        self._next_eval = -math.inf
        self.finding = Finding()
        self.derating = Derating()
        self._entries = {}     # kind -> its de-rating
        self._entry_t = {}     # kind -> when it was first found
        self._recovery = _Recovery(config.recover_time)
        self._behind_now = False   # the last judgement saw the fin behind
        self._prev_sent = None
        self._last_t = None

    def configure(self, rate_limit, delta_limit):
        self.rate_limit, self.delta_limit = float(rate_limit), float(delta_limit)

    def reset(self):
        self._t[:] = np.nan
        self._i = 0
        self._prev_cmd = None
        self._next_eval = -math.inf
        self._last_t = None

    def observe(self, t, command, position):
        """One control step at ``t``: the angle measured at ``t`` and the command just sent
        (held until the next step). Returns the current ``Finding``."""
        if self._last_t is not None and t <= self._last_t:
            if t < self._last_t - 1.0:
                self.reset()   # time went back (a restarted simulation)
            else:
                return self.finding
        if self._prev_cmd is not None:
            k = self._i % len(self._t)
            self._t[k], self._c[k], self._m[k] = t, self._prev_cmd, position
            self._i += 1
        self._prev_cmd = float(command)
        step = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        if t >= self._next_eval:
            self._next_eval = t + EVAL_PERIOD
            self._judge(t)
        self._recover(t, step, command)
        return self.finding

    def _series(self):
        n = len(self._t)
        if self._i < n:
            sl = slice(0, self._i)
            return self._t[sl], self._c[sl], self._m[sl]
        k = self._i % n
        idx = np.r_[k:n, 0:k]
        return self._t[idx], self._c[idx], self._m[idx]

    @staticmethod
    def _predict(t, c, m, n, tau, rate=0.0):
        """n-step prediction of a fin from m[j - n] driven by c: p[j]; first-order lag tau,
        its motion limited to ``rate`` (rad/s, 0 = none)."""
        p = m[:-n].copy()
        for i in range(n):
            j = slice(i + 1, len(m) - n + i + 1)
            h = t[j] - t[slice(i, len(m) - n + i)]
            a = np.exp(-h / tau) if tau > 0.0 else np.zeros_like(h)
            move = (1.0 - a) * (c[j] - p)
            if rate > 0.0:
                move = np.clip(move, -rate * h, rate * h)
            p = p + move
        return p

    def _judge(self, t):
        cfg = self.config
        tt, c, m = self._series()
        n = max(1, int(round(HORIZON / self.dt)))
        if len(tt) < n + 2:
            return
        tau0 = cfg.time_constant
        p = self._predict(tt, c, m, n, tau0)
        m0, m1, tj = m[:-n], m[n:], tt[n:]
        horizon = tj - tt[:-n]
        want, got = p - m0, m1 - m0        # where the configured fin would go, where it went
        sign = np.sign(want)
        behind = sign * (want - got) > cfg.gap_band
        self._behind_now = bool(behind[tj > t - EVAL_PERIOD - 1e-9].any())
        if not behind.any():
            return
        speed = sign * got / horizon       # in the direction asked
        moving = behind & (speed > 0.5 * cfg.gap_band / HORIZON)
        still = behind & ~moving
        # Stuck or limited: the last stuck_time s all behind and not moving.
        recent = tj >= t - cfg.stuck_time + 1e-9
        span = tj[recent]
        if span.size and span[0] <= t - cfg.stuck_time + 2 * self.dt and still[recent].all():
            pos = m1[recent]
            outward = (sign[recent] * np.sign(pos) > 0.0) & (np.abs(pos) > cfg.gap_band)
            if outward.all():
                est = float(np.max(np.abs(pos)))
                self._report(t, 'limit', est)
            else:
                self._report(t, 'stuck', float(pos[-1]))
            return
        if moving.sum() * self.dt < cfg.evidence_time:
            return
        # Three explanations of the same samples, fitted on a grid of (lag, rate) whose first
        # point is the configured fin: a fin rate-limited below the configuration (lag as
        # configured), a laggier fin (lag plus transport delay; rate as configured), or both
        # (a slow fin behind a servo delay). Fitted apart only, that case showed the lag
        # first and the rate seconds later, once the loop had started to limit-cycle.
        R0 = self.rate_limit
        rates = [R0 * f for f in _RATE_GRID] if R0 > 0.0 else list(_RATE_ABS)
        taus = [f * tau0 if tau0 > 0.0 else (f - 1.0) * HORIZON / 4.0 for f in _LAG_GRID]
        cost = np.array([[float(np.mean((self._predict(tt, c, m, n, tau, rate=r) - m1)[behind]
                                        ** 2)) for r in rates] for tau in taus])
        jr = int(np.argmin(cost[0]))          # rate only
        il = int(np.argmin(cost[:, 0]))       # lag only
        cost_rate, best_rate = cost[0, jr], rates[jr]
        cost_lag, best_tau = cost[il, 0], taus[il]
        ib, jb = np.unravel_index(int(np.argmin(cost)), cost.shape)
        # Hysteresis between the two: a rate limit in force is kept unless the lag fits at
        # least twice as well; a lag in force gives way as soon as the rate fits better; a
        # first lag finding needs a clearly better fit (1 / 0.7).
        held = 'rate' if 'rate' in self._entries else 'lag' if 'lag' in self._entries else ''
        if held == 'lag':
            # Easy back to the rate (the lag's answer is the harmful one on a slow fin).
            rate_wins = cost_rate < cost_lag
        elif held == 'rate':
            rate_wins = not cost_lag < 0.5 * cost_rate
        else:
            rate_wins = not cost_lag < 0.7 * cost_rate
        # A lag that wins is a rate limit after all when a rate limit with a lag fits at least
        # three times better than the lag alone: on a rate-limited fin the lag alone often
        # fits better (the prediction rate-limits the lagged angle, the servo its input), and
        # the lag's answer (lower inner gains) makes that loop limit-cycle (REMUS at 2 m/s,
        # 0.2 rad/s fin: 7 m). The rate's answer alone also holds a slow fin behind a delay.
        if not rate_wins and jb > 0 and cost[ib, jb] < cost_lag / 3.0:
            rate_wins = True
        if rate_wins:
            s = speed[moving]
            # The speed it holds while behind: the upper quartile (encoder noise lifts the top).
            est = float(np.percentile(s, 75)) if s.size else best_rate
            self._report(t, 'rate', min(est, R0) if R0 > 0.0 else est)
        else:
            self._report(t, 'lag', best_tau)

    def _report(self, t, kind, est):
        cfg = self.config
        R0, L0, tau0 = self.rate_limit, self.delta_limit, cfg.time_constant
        old = self._entries.get(kind, Derating())
        if kind == 'rate':
            if R0 > 0.0 and est >= (1.0 - cfg.tolerance) * min(R0, old.rate_limit):
                return
            d = replace(old, rate_limit=min(old.rate_limit, est),
                        outer_scale=min(old.outer_scale, (est / R0) ** cfg.outer_gain_exponent
                                        if R0 > 0.0 else old.outer_scale))
            bad = R0 > 0.0 and est < cfg.error_ratio * R0
            reason = (f'stern plane slower than configured: {est:.3g} rad/s observed, '
                      f'delta_rate_limit {R0:.3g}')
        elif kind == 'lag':
            if est <= (1.0 + cfg.lag_tolerance) * tau0 + 1e-9:
                return
            T = cfg.lag_reference_time
            # Floored (with a scheduled inner PID: 0.5 on the REMUS): below about half its
            # designed gains the REMUS's inner loop no longer holds the heave-pitch mode (open-
            # loop unstable) and the hold cycles slowly by metres (docs/schedule.md).
            k = max((tau0 + T) / (est + T), cfg.min_inner_scale)
            d = replace(old, inner_scale=min(old.inner_scale, k))
            bad = False
            reason = (f'stern plane laggier than configured: effective lag {est:.3g} s '
                      f'(lag + delay) observed, {tau0:.3g} s configured')
        elif kind == 'limit':
            if est >= (1.0 - cfg.tolerance) * min(L0, old.delta_limit):
                return
            d = replace(old, delta_limit=min(old.delta_limit, est))
            bad = est < cfg.error_ratio * L0
            reason = (f'stern plane more limited than configured: stays at {est:.3g} rad, '
                      f'delta_limit {L0:.3g}')
        else:
            d = old
            bad = True
            reason = (f'stern plane stuck at {est:.3g} rad: it does not follow the command '
                      f'for {cfg.stuck_time:.3g} s')
        self._recovery.bad(t)
        since = self.finding.since if self.finding.kind == kind else t
        if kind == 'stuck':
            # A fin that sticks looks slow or laggy first: those findings were this one.
            recent = t - (cfg.stuck_time + cfg.evidence_time + HORIZON)
            for k in ('rate', 'lag'):
                if self._entry_t.get(k, -math.inf) >= recent:
                    self._entries.pop(k, None)
        self._entries[kind] = d
        self._entry_t.setdefault(kind, t)
        # A rate limit and a lag are two explanations of the same samples: the newer wins.
        self._entries.pop({'rate': 'lag', 'lag': 'rate'}.get(kind, ''), None)
        self._set(Finding(ERROR if bad else WARN, reason, d, kind, since, est))

    def _set(self, finding):
        total = Derating()
        for d in self._entries.values():
            total = total.combine(d)
        self.derating = total
        self.finding = replace(finding, derating=total)

    def _recover(self, t, step, command):
        """Credit good evidence (no fin behind while the command exercised what was
        de-rated) and undo one step of the de-rating after the recovery wait."""
        prev, self._prev_sent = self._prev_sent, float(command)
        f = self.finding
        if f.level == OK or step <= 0.0 or prev is None or self._behind_now:
            return
        d, rate = self.derating, abs(command - prev) / step
        if f.kind == 'rate':
            used = rate >= 0.9 * d.rate_limit
        elif f.kind == 'limit':
            used = abs(command) >= 0.9 * d.delta_limit
        else:   # lag, stuck: the command moved and the fin kept up
            used = rate >= 0.05
        if used and self._recovery.credit(step):
            if f.kind == 'stuck':
                self._clear(t)
            else:
                self._relax(t)

    def _relax(self, t):
        f = self.finding
        d = self._entries.get(f.kind, Derating())
        R0, L0 = self.rate_limit, self.delta_limit
        if f.kind == 'rate':
            r = d.rate_limit * 1.25
            if R0 > 0.0 and r >= R0:
                self._clear(t)
                return
            d = replace(d, rate_limit=r, outer_scale=min(1.0, d.outer_scale * 1.25
                                                          ** self.config.outer_gain_exponent))
        elif f.kind == 'limit':
            lim = d.delta_limit * 1.25
            if lim >= L0:
                self._clear(t)
                return
            d = replace(d, delta_limit=lim)
        elif f.kind == 'lag':
            k = d.inner_scale * 1.25
            if k >= 1.0:
                self._clear(t)
                return
            d = replace(d, inner_scale=k)
        self._recovery.undone(t)
        self._entries[f.kind] = d
        self._set(f)

    def _clear(self, t):
        self._recovery.undone(t)
        self._entries.pop(self.finding.kind, None)
        self._entry_t.pop(self.finding.kind, None)
        self._set(Finding() if not self._entries else replace(
            self.finding, level=WARN, reason='de-rated: ' + ', '.join(sorted(self._entries)),
            kind=sorted(self._entries)[0]))


class LimitCycleDetector:
    """A sustained oscillation of the depth error with the command at its limits (see the
    module doc); each detection de-rates one more level."""

    def __init__(self, config: MonitorConfig, rate_limit):
        self.config = config
        self.rate_limit = float(rate_limit)
        self.level = 0
        self.finding = Finding()
        self.derating = Derating()
        self._recovery = _Recovery(config.lc_recover_time)
        self._last_t = None
        self.reset()

    def configure(self, rate_limit):
        self.rate_limit = float(rate_limit)
        self.derating = self._derating(self.level)

    def reset(self):
        self._side = 0          # +1 / -1: the error last crossed +h / -h
        self._t_cross = None
        self._peak = 0.0
        self._n = self._sat = 0
        self._halves = []       # (duration, peak, saturated fraction) of each half-cycle

    def _derating(self, level):
        if level == 0 or not self.config.lc_derate:
            return Derating()
        k = self.config.lc_step ** level
        return Derating(rate_limit=self.rate_limit * k if self.rate_limit > 0.0 else math.inf,
                        outer_scale=k)

    def observe(self, t, depth_error, saturated):
        """One control step: the loop's depth error (m) and whether the command was at its
        rate or amplitude limit. Returns the current ``Finding``."""
        cfg = self.config
        step = 0.0 if self._last_t is None else t - self._last_t
        if step < 0.0:
            self.reset()
            step = 0.0
        self._last_t = t
        h = cfg.lc_min_amplitude
        e = float(depth_error)
        self._peak = max(self._peak, abs(e))
        self._n += 1
        self._sat += bool(saturated)
        side = 1 if e > h else -1 if e < -h else 0
        if side and side != self._side:
            if self._t_cross is not None and self._side != 0:
                self._halves.append((t - self._t_cross, self._peak, self._sat / self._n))
                del self._halves[:-2 * cfg.lc_cycles]
            self._side, self._t_cross = side, t
            self._peak, self._n, self._sat = abs(e), 0, 0
            if self._cycling():
                self._detected(t)
                return self.finding
        if self._t_cross is not None and t - self._t_cross > cfg.lc_max_period / 2.0:
            self._halves.clear()   # no crossing for half the longest period: no cycle
        if self.level > 0 and not self._halves and self._recovery.credit(step):
            self._recovery.undone(t)
            self.level -= 1
            self.derating = self._derating(self.level)
            self.finding = Finding() if self.level == 0 else replace(
                self.finding, level=WARN, derating=self.derating,
                reason=f'limit cycle gone: de-rating eased to level {self.level}')
        return self.finding

    def _cycling(self):
        cfg = self.config
        hv = self._halves
        if len(hv) < 2 * cfg.lc_cycles:
            return False
        d = [x[0] for x in hv]
        if min(d) < cfg.lc_min_period / 2.0 or max(d) > cfg.lc_max_period / 2.0 or \
                max(d) > 2.0 * min(d):
            return False
        if hv[-1][1] < 0.6 * hv[-3][1]:
            return False   # decaying: a transient, not a cycle
        sat = sum(x[2] * x[0] for x in hv) / sum(d)
        return sat >= cfg.lc_saturation_fraction

    def _detected(self, t):
        cfg = self.config
        hv = self._halves
        period = 2.0 * sum(x[0] for x in hv) / len(hv)
        amp = sum(x[1] for x in hv[-2:]) / 2.0
        self._recovery.bad(t)
        self._halves = []
        since = self.finding.since if self.finding.kind == 'limit_cycle' else t
        if self.level >= cfg.lc_max_level:
            self.finding = Finding(ERROR, f'limit cycle persists at the maximum de-rating '
                                   f'(period {period:.3g} s, depth error amplitude {amp:.3g} '
                                   'm)', self.derating, 'limit_cycle', since, period)
            return
        self.level += 1
        self.derating = self._derating(self.level)
        self.finding = Finding(WARN, f'limit cycle: period {period:.3g} s, depth error '
                               f'amplitude {amp:.3g} m with the command at its limits; '
                               f'de-rated to level {self.level}', self.derating,
                               'limit_cycle', since, period)


class ActuatorSupervisor:
    """Both detectors around an ``Autopilot``, as the controller node runs them:

        bounds = sup.bounds(fin_position)            # None without fin feedback
        r = autopilot.step(now, delta_bounds=bounds)
        status = sup.after_step(t, r, fin_position)  # may reconfigure autopilot.ctrl

    ``bounds``: anti-windup on the real angle: the command may lead the measured angle by at
    most what the configured fin's lag explains at the rate limit in force (rate x (tau +
    dt)) plus ``tracking_band``; the inner PID gets it as its output limits, so its integral
    does not wind up behind a fin that does not follow. ``set_base`` takes a new parameter
    configuration (runtime change) and applies the de-rating in force on it.
    """

    def __init__(self, config: MonitorConfig, autopilot):
        self.config = config
        self.autopilot = autopilot
        self.base = autopilot.ctrl.config
        dt = autopilot.ctrl.dt
        self.fin = FinFeedbackMonitor(config, self.base.delta_rate_limit, self.base.delta_limit,
                                      dt)
        self.lc = LimitCycleDetector(config, self.base.delta_rate_limit)
        self.applied = Derating()
        self.reconfigurations = 0
        self.feedback_samples = 0
        self.status = Finding()
        self.detections = []   # (t, kind, level, reason) of each new finding
        self._key = None       # the findings last combined (by identity)
        self._lost = None      # the 'fin feedback lost' finding while it lasts

    @property
    def enabled(self):
        return self.config.enabled

    def set_base(self, cfg, config=None):
        """New parameters: the controller's configuration ``cfg`` and, when given, the
        monitor's ``config``; the de-rating in force is applied on ``cfg``."""
        if config is not None and config != self.config:
            self.config = self.fin.config = self.lc.config = config
            self.fin._recovery.base = config.recover_time
            self.lc._recovery.base = config.lc_recover_time
        self.base = cfg
        self.fin.configure(cfg.delta_rate_limit, cfg.delta_limit)
        self.lc.configure(cfg.delta_rate_limit)
        self.applied = self.fin.derating.combine(self.lc.derating)
        self.autopilot.ctrl.reconfigure(self.applied.apply(cfg))

    def bounds(self, position):
        c = self.config
        if not (c.enabled and c.feedback) or position is None:
            return None
        cfg = self.autopilot.ctrl.config
        if cfg.delta_rate_limit <= 0.0:
            return None
        w = cfg.delta_rate_limit * (c.time_constant + self.autopilot.ctrl.dt) + c.tracking_band
        return (position - w, position + w)

    def after_step(self, t, result, position):
        c = self.config
        if not c.enabled:
            return self.status
        findings = []
        if c.feedback and position is not None:
            self.feedback_samples += 1
            self._lost = None
            findings.append(self.fin.observe(t, result.delta_s, position))
        else:
            if self.fin.finding.level != OK:
                findings.append(self.fin.finding)   # held: no new evidence either way
            if c.feedback and self.feedback_samples:
                if self._lost is None:
                    self._lost = Finding(WARN, 'fin feedback lost: the limit-cycle detector '
                                         'only', kind='feedback_lost', since=t)
                findings.append(self._lost)
        if c.lc_enabled and result.status != ERROR:
            lo = result.loop
            findings.append(self.lc.observe(t, lo.depth_error, lo.delta_s_rate_limited
                                            or lo.delta_s_saturated))
        elif self.lc.finding.level != OK:
            findings.append(self.lc.finding)
        old = self._key   # the objects themselves: an id is reused once an object is freed
        if old is not None and len(old) == len(findings) and all(
                a is b for a, b in zip(old, findings)):
            return self.status   # nothing new (the common case: kept cheap)
        self._key = tuple(findings)
        worst = max(findings, key=lambda f: f.level, default=Finding())
        if worst.level != OK and (self.status.level != worst.level
                                  or self.status.kind != worst.kind):
            self.detections.append((t, worst.kind, worst.level, worst.reason))
        reasons = '; '.join(f.reason for f in findings if f.level != OK)
        self.status = replace(worst, reason=reasons or 'ok')
        d = self.fin.derating.combine(self.lc.derating)
        if d != self.applied:
            self.applied = d
            self.reconfigurations += 1
            self.autopilot.ctrl.reconfigure(d.apply(self.base))
        return self.status
