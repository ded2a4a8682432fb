"""The actuator monitor's core (auv_depth_control/actuator_monitor.py), without ROS.

Families:
- fin feedback: a synthetic stern plane (rate limit, first-order lag, limit, stuck, encoder
  noise and resolution, transport delay) driven by commands that move at the configured
  0.5 rad/s: each fault is found, named, estimated and answered with the right de-rating;
  a healthy fin with noise is never reported.
- hysteresis: a fin that recovers is de-rated back step by step only after the recovery
  wait, with few reconfigurations (no chattering); a relapse doubles the wait.
- limit cycle: a sustained oscillation with the command at its limits is found after the
  configured cycles; a decaying one, or one without saturation (a wave the loop follows),
  is not.
- de-rating: never above the parameters, whatever the finding.
"""

import math

import numpy as np
import pytest

from auv_depth_control.actuator_monitor import (
    Derating,
    FinFeedbackMonitor,
    LimitCycleDetector,
    MonitorConfig,
)
from auv_depth_control.autopilot import ERROR, OK, WARN
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import default_controller_config

DT = 0.02


def commands(duration, rate=0.5, seed=1, amp=0.35):
    """A controller-like command: ramps at ``rate`` to random targets, held 0.5-3 s."""
    rng = np.random.default_rng(seed)
    out, c, target, hold = [], 0.0, 0.0, 0.0
    for _ in range(int(duration / DT)):
        if abs(target - c) < 1e-12:
            hold -= DT
            if hold <= 0.0:
                target, hold = float(rng.uniform(-amp, amp)), float(rng.uniform(0.5, 3.0))
        c += min(max(target - c, -rate * DT), rate * DT)
        out.append(c)
    return np.array(out)


def fin(cmds, rate=0.5, tau=0.1, limit=0.4, stuck_after=None, delay=0.0, noise=0.0,
        resolution=0.0, seed=2):
    """The measured angle at each step (the plant's actuator model: limits, then lag)."""
    rng = np.random.default_rng(seed)
    n = int(round(delay / DT))
    queue = [0.0] * n
    a = math.exp(-DT / tau) if tau > 0.0 else 0.0
    cl = d = 0.0
    out = []
    for k, c in enumerate(cmds):
        queue.append(c)
        c = queue.pop(0)
        if stuck_after is not None and k * DT >= stuck_after:
            cl = d
        else:
            c = min(max(c, -limit), limit)
            cl = min(max(c, cl - rate * DT), cl + rate * DT)
        d = a * d + (1.0 - a) * cl
        m = d + noise * rng.standard_normal()
        if resolution > 0.0:
            m = resolution * round(m / resolution)
        out.append(m)
    return np.array(out)


def run_monitor(cmds, meas, config=MonitorConfig(), rate_limit=0.5, delta_limit=0.4):
    """Feed the monitor as the supervisor does: at t_k the angle measured at t_k (after the
    command of t_{k-1} was held) and the command sent at t_k. Returns the monitor and the
    (t, level, kind) of every change of finding."""
    mon = FinFeedbackMonitor(config, rate_limit, delta_limit, DT)
    changes, last = [], (OK, '')
    for k in range(len(cmds)):
        f = mon.observe(k * DT, cmds[k], meas[k - 1] if k else 0.0)
        if (f.level, f.kind) != last:
            changes.append((k * DT, f.level, f.kind))
            last = (f.level, f.kind)
    return mon, changes


# --- fin feedback --------------------------------------------------------------------------

@pytest.mark.parametrize('noise,resolution', [(0.0, 0.0), (0.002, 0.0), (0.002, 0.001),
                                              (0.005, 0.002)])
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_healthy_fin_with_noise_is_never_reported(noise, resolution, seed):
    """A fin as configured (0.5 rad/s, 0.1 s, 0.4 rad), encoder noise up to 5 mrad: OK."""
    c = commands(120.0, seed=seed)
    mon, changes = run_monitor(c, fin(c, noise=noise, resolution=resolution, seed=seed + 7))
    assert changes == [], changes
    assert not mon.derating.active


@pytest.mark.parametrize('real', [0.1, 0.2, 0.3])
def test_slower_fin_is_found_estimated_and_derated(real):
    """A fin rate-limited below the configured 0.5 rad/s: 'rate', the
    estimate within 10 %, delta_rate_limit and outer gains de-rated. (Found in the first
    10 s of these random commands; in the REMUS loop the first 10 m step shows it in 1.3-1.6
    s: actuator_study.)"""
    c = commands(30.0)
    mon, changes = run_monitor(c, fin(c, rate=real, noise=0.002))
    assert changes and changes[0][2] == 'rate', changes
    assert changes[0][0] < 10.0
    f = mon.finding
    assert f.estimate == pytest.approx(real, rel=0.1)
    assert mon.derating.rate_limit == pytest.approx(real, rel=0.1)
    assert mon.derating.outer_scale == pytest.approx((f.estimate / 0.5) ** 0.75, rel=1e-9)
    assert f.level == (ERROR if real < 0.3 * 0.5 else WARN)


@pytest.mark.parametrize('tau,delay', [(0.4, 0.0), (0.8, 0.0), (0.1, 0.16)])
def test_laggier_fin_is_found_as_lag(tau, delay):
    """A longer lag, or a transport delay: 'lag' with an effective lag above the configured,
    answered by lower inner gains."""
    c = commands(40.0)
    mon, changes = run_monitor(c, fin(c, tau=tau, delay=delay, noise=0.002))
    kinds = [k for _, _, k in changes]
    assert 'lag' in kinds, changes
    assert mon.finding.kind == 'lag'
    assert mon.finding.estimate > 1.5 * 0.1
    assert mon.derating.inner_scale < 1.0 and math.isinf(mon.derating.rate_limit)


@pytest.mark.parametrize('floor', [0.5, 0.2, 0.0])
def test_the_inner_derating_of_a_long_lag_stops_at_its_floor(floor):
    """A 0.8 s lag asks for inner gains x (0.1 + 0.1) / (tau + 0.1), about x0.2: the answer
    stops at ``actuator_monitor.min_inner_scale`` (with the REMUS schedule: 0.5, below about
    half its designed gains the inner loop loses the heave-pitch mode and cycles by metres:
    docs/schedule.md); 0 = no floor."""
    c = commands(40.0)
    mon, _ = run_monitor(c, fin(c, tau=0.8, noise=0.002), MonitorConfig(min_inner_scale=floor))
    assert mon.finding.kind == 'lag'
    raw = 0.2 / (mon.finding.estimate + 0.1)
    assert raw < 0.5   # the case needs the floor
    assert mon.derating.inner_scale == pytest.approx(max(raw, floor), rel=1e-9)


def test_a_floor_out_of_range_is_refused_by_name():
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ConfigError, match=r'actuator_monitor\.min_inner_scale'):
            MonitorConfig(min_inner_scale=bad)


@pytest.mark.parametrize('real,delay', [(0.2, 0.08), (0.2, 0.04), (0.3, 0.08)])
def test_slower_fin_behind_a_delay_is_found_as_rate_at_once(real, delay):
    """A slow fin behind a servo delay up to 80 ms (the issue-17 case: 0.2 rad/s, 80 ms): the
    rate limit is found within 10 % (a lag alone, which the separate fits found first, does
    not stop the loop's limit cycle). Known limit: behind a 0.16 s delay the lag explains
    the samples and the rate is not found (docs/actuator.md)."""
    c = commands(30.0)
    mon, changes = run_monitor(c, fin(c, rate=real, delay=delay, noise=0.002))
    assert changes, changes
    t0 = changes[0][0]
    assert t0 < 10.0
    assert mon.derating.rate_limit == pytest.approx(real, rel=0.1)
    assert mon.derating.outer_scale < 1.0
    assert mon.finding.kind == 'rate' and mon.derating.inner_scale == 1.0


def test_slower_fin_alone_gets_no_lag_derating():
    """A fin only rate-limited: the rate, and no inner de-rating (on the REMUS at 2 m/s a
    lag de-rating of a 0.2 rad/s fin made the loop limit-cycle by 7 m)."""
    c = commands(60.0)
    mon, _ = run_monitor(c, fin(c, rate=0.2, noise=0.002))
    assert mon.derating.rate_limit == pytest.approx(0.2, rel=0.1)
    assert mon.derating.inner_scale == 1.0


def test_more_limited_fin_is_found_with_its_limit():
    """A fin that stops at 0.25 rad while the command goes to 0.35: 'limit' ~0.25 rad."""
    c = commands(60.0, amp=0.38)
    mon, changes = run_monitor(c, fin(c, limit=0.25, noise=0.002))
    assert 'limit' in [k for _, _, k in changes], changes
    assert mon.derating.delta_limit == pytest.approx(0.25, abs=0.01)


def test_stuck_fin_is_an_error():
    """A fin stuck from 5 s on: ERROR 'stuck' within stuck_time + 3 s."""
    c = commands(20.0)
    mon, changes = run_monitor(c, fin(c, stuck_after=5.0, noise=0.002))
    errors = [(t, k) for t, lv, k in changes if lv == ERROR]
    assert errors and errors[0][1] == 'stuck', changes
    assert errors[0][0] < 5.0 + 2.0 + 3.0


# --- hysteresis ----------------------------------------------------------------------------

def test_recovered_fin_is_rerated_step_by_step_without_chattering():
    """Slow (0.2) for 20 s, then as configured: the de-rating is undone in x1.25 steps,
    each after >= recover_time of the fin keeping up at the de-rated rate; a handful of
    changes in all, back to none at the end."""
    cfg = MonitorConfig(recover_time=10.0)
    c1 = commands(20.0)
    c = np.concatenate([c1, commands(400.0, seed=5)])
    m = np.concatenate([fin(c1, rate=0.2), fin(c, noise=0.002)[len(c1):]])
    mon = FinFeedbackMonitor(cfg, 0.5, 0.4, DT)
    rates, prev = [], None
    sent = 0.0
    for k in range(len(c)):
        # The commands obey the de-rated rate, as the controller's would.
        r = min(mon.derating.rate_limit, 0.5)
        sent += min(max(c[k] - sent, -r * DT), r * DT)
        mon.observe(k * DT, sent, m[k - 1] if k else 0.0)
        if mon.derating.rate_limit != prev:
            rates.append((k * DT, mon.derating.rate_limit))
            prev = mon.derating.rate_limit
    assert rates[1][1] == pytest.approx(0.2, rel=0.1)
    ups = [r for r in rates[2:]]
    assert all(b[1] > a[1] for a, b in zip(rates[1:], ups)), rates   # monotone back up
    assert all(b[0] - a[0] >= 10.0 for a, b in zip(rates[1:], ups)), rates
    assert len(rates) <= 8 and math.isinf(rates[-1][1]), rates
    assert mon.finding.level == OK


def test_relapse_doubles_the_recovery_wait():
    """A fin whose rate stays 0.2: each try to raise the rate fails, and the wait before the
    next try doubles, so the tries thin out (no chattering)."""
    cfg = MonitorConfig(recover_time=5.0)
    c = commands(300.0)
    mon = FinFeedbackMonitor(cfg, 0.5, 0.4, DT)
    sent, d, cl, changes, prev = 0.0, 0.0, 0.0, [], None
    a = math.exp(-DT / 0.1)
    for k in range(len(c)):
        r = min(mon.derating.rate_limit, 0.5)
        m = d
        sent += min(max(c[k] - sent, -r * DT), r * DT)
        mon.observe(k * DT, sent, m)
        cl += min(max(sent - cl, -0.2 * DT), 0.2 * DT)
        d = a * d + (1 - a) * cl
        if mon.derating.rate_limit != prev:
            changes.append(k * DT)
            prev = mon.derating.rate_limit
    gaps = np.diff(changes)
    assert len(changes) <= 12, changes
    assert mon._recovery.wait >= 20.0
    assert mon.derating.rate_limit <= 0.26
    assert len(gaps) < 3 or gaps[-1] >= gaps[0], changes


# --- limit cycle ---------------------------------------------------------------------------

def _lc_run(amplitude, period, saturated, decay=0.0, duration=300.0, config=None):
    cfg = config or MonitorConfig(lc_derate=True)
    det = LimitCycleDetector(cfg, 0.5)
    rng = np.random.default_rng(0)
    found = []
    for k in range(int(duration / DT)):
        t = k * DT
        e = amplitude * math.exp(-decay * t) * math.sin(2 * math.pi * t / period) \
            + 0.01 * rng.standard_normal()
        sat = saturated and abs(math.cos(2 * math.pi * t / period)) > 0.8
        f = det.observe(t, e, sat)
        if f.level != OK and (not found or found[-1][1:] != (det.level, f.level)):
            found.append((t, det.level, f.level))
    return det, found


def test_sustained_cycle_with_saturation_is_found_after_the_cycles():
    """2 m, 20 s period, the command at its rate limit near the reversals: WARN after about
    3 cycles, de-rated one level (rate limit and outer gains x0.7)."""
    det, found = _lc_run(2.0, 20.0, True, duration=75.0)
    assert found and found[0][2] == WARN, found
    assert 55.0 <= found[0][0] <= 75.0
    assert det.derating.rate_limit == pytest.approx(0.35)
    assert det.derating.outer_scale == pytest.approx(0.7)


def test_cycle_that_persists_ends_in_error():
    det, found = _lc_run(2.0, 20.0, True, duration=400.0,
                         config=MonitorConfig(lc_derate=True, lc_max_level=2))
    assert found[-1][2] == ERROR, found


@pytest.mark.parametrize('kind', ['decaying', 'wave', 'small'])
def test_no_cycle_no_finding(kind):
    """A decaying overshoot (amplitude / 2.7 per cycle), a wave followed without
    saturation, a 2 cm peak-to-peak motion in 1 cm noise: OK."""
    args = {'decaying': (2.0, 20.0, True, 0.05), 'wave': (0.3, 8.0, False, 0.0),
            'small': (0.01, 20.0, True, 0.0)}[kind]
    det, found = _lc_run(*args)
    assert found == [] and det.level == 0


def test_report_only_by_default():
    """limit_cycle.derate false (the default): reported, the loop left as it is."""
    det, found = _lc_run(2.0, 20.0, True, duration=75.0, config=MonitorConfig())
    assert found and not det.derating.active


# --- de-rating -----------------------------------------------------------------------------

@pytest.mark.parametrize('d', [Derating(rate_limit=5.0, delta_limit=3.0, outer_scale=2.0,
                                        inner_scale=3.0),
                               Derating(rate_limit=0.2, delta_limit=0.25, outer_scale=0.5,
                                        inner_scale=0.7),
                               Derating(rate_limit=0.0, delta_limit=0.0)])
def test_derating_never_above_the_parameters(d):
    base = default_controller_config()
    got = d.apply(base)
    assert got.delta_rate_limit <= base.delta_rate_limit
    assert got.delta_limit <= base.delta_limit
    for loop in ('outer_pid', 'inner_pid'):
        for g in ('kp', 'ki', 'kd'):
            assert getattr(getattr(got, loop), g) <= getattr(getattr(base, loop), g)
    assert abs(got.u_gain) <= abs(base.u_gain)
    assert Derating().apply(base) is base


def test_bad_monitor_parameters_are_refused_naming_them():
    with pytest.raises(ConfigError, match='^limit_cycle.max_period'):
        MonitorConfig(lc_min_period=10.0, lc_max_period=5.0)
    with pytest.raises(ConfigError, match='^actuator_monitor.gap_band'):
        MonitorConfig(gap_band=0.0)


def test_supervisor_warns_when_fin_feedback_is_lost():
    """Fin feedback that stops after it was present: WARN 'fin feedback lost'; back: OK."""
    from auv_depth_control.actuator_monitor import ActuatorSupervisor
    from auv_depth_control.autopilot import Autopilot
    from auv_depth_control.parameters.controller import controller_from_params, NODE_PARAMS
    from auv_depth_control.parameters.schema import defaults
    cfg, settings = controller_from_params(defaults(NODE_PARAMS))
    ap = Autopilot(cfg, settings, DT)
    sup = ActuatorSupervisor(MonitorConfig(), ap)
    levels = []
    for k in range(300):
        t = k * DT
        ap.on_setpoint(0.0, None, t)
        ap.on_state(t, 0.0, 0.0, 0.0, 0.0, t, None, 1.5)
        fin = None if 100 <= k < 200 else ap.ctrl.last.delta_s
        r = ap.step(t, delta_bounds=sup.bounds(fin))
        levels.append((sup.after_step(t, r, fin).level, sup.status.kind))
    assert levels[99] == (OK, '') and levels[150] == (WARN, 'feedback_lost')
    assert levels[299] == (OK, '')
