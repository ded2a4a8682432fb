"""Tests of the Ziegler-Nichols tuning (auv_depth_control.tuning) and the zn_tune command.

Families: inner loop (no finite ultimate gain; the reaction-curve tangent equals the analytic
one of the second-order pitch response), outer loop (Ku and Pu confirmed by simulating the
closed depth loop at 0.95, 1 and 1.05 Ku), formulas (the Z-N rules), command (YAML output in
the ROS parameter-file layout, accepted by the controller schema).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
import yaml

from auv_depth_control import tuning
from auv_depth_control.model import model_from_preset, PRESETS
from auv_depth_control.parameters import controller as config
from auv_depth_control.parameters.files import find_config
from auv_depth_control.parameters.schema import load_yaml_params


@pytest.fixture(scope='module')
def table1():
    return model_from_preset('table1'), tuning.tune('table1')


def _peak(t, e, t0, t1):
    m = (t >= t0) & (t < t1)
    return float(np.max(np.abs(e[m])))


# --- inner loop ------------------------------------------------------------------------------

def test_inner_loop_has_no_finite_ultimate_gain(table1):
    """Under P control the pitch loop's phase never reaches -180 deg: no Ku, reaction curve."""
    model, res = table1
    num, den = model.pitch_tf()
    assert tuning.ultimate_gain(-num, den) == (None, None)
    assert 'no finite ultimate gain' in res.inner_method


def test_reaction_curve_matches_the_analytic_tangent(table1):
    """K, L and T equal the inflection-point tangent of the analytic second-order step response.

    For K wn^2 / (s^2 + 2 zeta wn s + wn^2), y' = K (wn^2 / wd) exp(-sigma t) sin(wd t) and the
    inflection is at atan2(wd, sigma) / wd. The module differentiates a sampled response (grid
    1 ms); L is stationary at the inflection, so the errors are far below 1e-4 relative.
    """
    model, res = table1
    num, den = model.pitch_tf()
    k = abs(num[0] / den[2])
    wn = math.sqrt(den[2])
    sigma = den[1] / 2.0
    wd = math.sqrt(wn ** 2 - sigma ** 2)
    ti = math.atan2(wd, sigma) / wd
    y = k * (1.0 - math.exp(-sigma * ti) * (math.cos(wd * ti) + sigma / wd * math.sin(wd * ti)))
    slope = k * wn ** 2 / wd * math.exp(-sigma * ti) * math.sin(wd * ti)
    assert res.inner_k == pytest.approx(k, rel=1e-9)
    assert res.inner_l == pytest.approx(ti - y / slope, rel=1e-4)
    assert res.inner_t == pytest.approx(k / slope, rel=1e-4)


# --- outer loop ------------------------------------------------------------------------------

@pytest.mark.parametrize('factor,grows', [(0.95, False), (1.05, True)])
def test_ultimate_gain_confirmed_by_simulation(table1, factor, grows):
    """At 0.95 Ku the depth error's envelope decays, at 1.05 Ku it grows (last 10 s of 60 s
    against the first 10 s after a 10 s transient)."""
    model, res = table1
    t, e = tuning.simulate_outer_p(model, res.inner, factor * res.ku, duration=60.0)
    early, late = _peak(t, e, 10.0, 20.0), _peak(t, e, 50.0, 60.0)
    if grows:
        assert late > 1.3 * early
    else:
        assert late < 0.8 * early


def test_at_ultimate_gain_the_loop_oscillates_with_period_pu(table1):
    """At Ku the oscillation neither grows nor decays (1 %) and its period is Pu (1 %)."""
    model, res = table1
    t, e = tuning.simulate_outer_p(model, res.inner, res.ku, duration=60.0)
    assert _peak(t, e, 50.0, 60.0) == pytest.approx(_peak(t, e, 10.0, 20.0), rel=0.01)
    m = t > 20.0
    crossings = t[m][np.nonzero(np.diff(np.sign(e[m])))[0]]
    assert 2.0 * np.mean(np.diff(crossings)) == pytest.approx(res.pu, rel=0.01)


# --- formulas --------------------------------------------------------------------------------

def test_ziegler_nichols_formulas(table1):
    """Outer: Kp = 0.6 Ku, Ti = Pu / 2, Td = Pu / 8; inner: Kp = 1.2 T / (K L), Ti = 2 L,
    Td = L / 2; both with a derivative filter Td / 10."""
    _, r = table1
    kp = 0.6 * r.ku
    assert_allclose([r.outer.kp, r.outer.kp / r.outer.ki, r.outer.kd / r.outer.kp,
                     r.outer.derivative_filter],
                    [kp, r.pu / 2.0, r.pu / 8.0, r.pu / 80.0], rtol=1e-12)
    kp = 1.2 * r.inner_t / (r.inner_k * r.inner_l)
    assert_allclose([r.inner.kp, r.inner.kp / r.inner.ki, r.inner.kd / r.inner.kp,
                     r.inner.derivative_filter],
                    [kp, 2.0 * r.inner_l, r.inner_l / 2.0, r.inner_l / 20.0], rtol=1e-12)


def test_paper_gains_are_the_table1_tuning(table1):
    """The paper configuration's PID gains (config/paper.yaml) are zn_tune's table1 output to
    4 digits."""
    _, r = table1
    p = load_yaml_params([find_config('paper.yaml')], 'depth_controller',
                         config.CONTROLLER_PARAMS)
    for loop, g in (('inner_pid', r.inner), ('outer_pid', r.outer)):
        for attr in ('kp', 'ki', 'kd', 'derivative_filter'):
            assert p[f'{loop}.{attr}'] == pytest.approx(getattr(g, attr), rel=5e-4), attr


@pytest.mark.parametrize('preset', sorted(PRESETS))
def test_every_preset_can_be_tuned(preset):
    """Each preset yields positive finite gains and a finite ultimate cycle."""
    r = tuning.tune(preset)
    for g in (r.inner, r.outer):
        assert all(math.isfinite(v) and v > 0.0 for v in (g.kp, g.ki, g.kd))
    assert math.isfinite(r.ku) and r.ku > 0.0 and math.isfinite(r.pu) and r.pu > 0.0


# --- command ---------------------------------------------------------------------------------

def test_main_writes_ros_parameter_yaml(tmp_path, table1):
    """zn_tune --preset table1 -o FILE writes depth_controller: ros__parameters: gains that
    yaml.safe_load reads back, under names the controller schema declares."""
    _, r = table1
    path = tmp_path / 'gains.yaml'
    assert tuning.main(['--preset', 'table1', '-o', str(path)]) == 0
    doc = yaml.safe_load(path.read_text())
    assert list(doc) == ['/**/depth_controller']
    params = doc['/**/depth_controller']['ros__parameters']
    declared = {s.name for s in config.CONTROLLER_PARAMS}
    assert set(params) <= declared
    for loop, g in (('inner_pid', r.inner), ('outer_pid', r.outer)):
        for attr in ('kp', 'ki', 'kd', 'derivative_filter'):
            assert params[f'{loop}.{attr}'] == pytest.approx(getattr(g, attr), rel=1e-5)


def test_main_prints_to_stdout_without_output(capsys):
    """Without -o the YAML goes to stdout and the summary to stderr."""
    assert tuning.main(['--preset', 'paper_eq8_9']) == 0
    out, err = capsys.readouterr()
    assert 'ros__parameters' in yaml.safe_load(out)['/**/depth_controller']
    assert 'Ku' in err
