"""Tests of the vehicle-grade extras of the dual loop and of the paper configuration's golden
runs.

Families: defaults (every extra is off in DualLoopConfig; the paper's run_scenario outputs are
bit-identical to the saved golden file when it exists), speed scheduling (feed-forward and
outer output follow the measured speed, None falls back), input checks (non-finite new inputs
refused before any state changes), reference (a step at the first sample is shaped).
"""

import math
import os

import numpy as np
import pytest

from auv_depth_control.dual_loop import DualLoopController, MODES
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import (
    default_controller_config,
    paper_controller_config,
)
from auv_plant_sim.studies.scenarios import PAPER_SCENARIOS, run_scenario, SERIES

DT = 0.02
# Series of the paper runs saved before the vehicle-grade work (not in the repository: 12 runs x
# 13 series); point AUV_VEHICLE_GOLDEN at such a file to compare byte for byte. The repository's
# own check is test/test_paper_golden.py (the golden metrics).
GOLDEN = os.environ.get('AUV_VEHICLE_GOLDEN', '')


def test_extras_are_off_in_the_paper_configuration():
    """config/paper.yaml turns every vehicle-grade extra off."""
    c = paper_controller_config()
    assert not (c.reference.enabled or c.observer.enabled or c.heave_feedforward
                or c.speed_scheduling)
    assert c.integral_band == 0.0 and c.lead_max_hf_gain == 0.0
    assert c.feedforward_lead_time == 0.0


@pytest.mark.skipif(not GOLDEN or not os.path.exists(GOLDEN), reason='no golden file given')
def test_paper_configuration_is_bit_identical_to_the_golden_runs():
    """Every mode x paper scenario on table1, every series, byte for byte."""
    ref = np.load(GOLDEN)
    model = model_from_preset('table1')
    for mode in MODES:
        cfg = paper_controller_config(mode=mode)
        for name, sc in PAPER_SCENARIOS.items():
            s = run_scenario(sc, cfg, model)
            for k in SERIES:
                assert s[k].tobytes() == ref[f'{mode}__{name}__{k}'].tobytes(), (mode, name, k)


def test_speed_scheduling_of_the_feedforward():
    """Reference rate 0.3 m/s (cruising, state in place): the pitch feed-forward is -0.3 / U
    with the measured U, -0.3 / 3 (fallback) with speed None, -0.3 / min_speed below it."""
    cfg = default_controller_config(mode='pid', **{'feedforward.lead_time': 0.0,
                                        'heave_feedforward': False,
                                        'reference.enabled': False})
    for speed, u in ((2.0, 2.0), (None, 3.0), (0.1, cfg.min_speed)):
        ctrl = DualLoopController(cfg, DT)
        ctrl.update(10.0, 10.0, 0.0, 0.3, speed=speed)
        assert math.isclose(ctrl.last.feedforward_pitch, -0.3 / u, rel_tol=1e-12)
        assert ctrl.last.speed == u


def test_non_finite_new_inputs_are_refused_and_change_nothing():
    ctrl = DualLoopController(default_controller_config(mode='fuzzy'), DT)
    for k in range(10):
        ctrl.update(10.0, 0.01 * k, 0.0, pitch_rate=0.0, speed=3.0)
    def snapshot():
        return (ctrl._observer.estimate(), ctrl._observer.covariance, ctrl._reference.state,
                repr(ctrl.last), ctrl._inner.integral, ctrl._integral, ctrl._e_prev)

    before = snapshot()
    for bad in (dict(pitch_rate=math.nan), dict(speed=math.inf), dict(depth_rate=math.nan)):
        with pytest.raises(ValueError):
            ctrl.update(10.0, 0.1, 0.0, **bad)
        assert snapshot() == before


def test_step_at_the_first_sample_is_shaped():
    """A 10 m target on the very first update: the reference starts at the vehicle's depth
    and moves by at most max_accel dt^2 / 2 in the first period."""
    cfg = default_controller_config(mode='pid')
    ctrl = DualLoopController(cfg, DT)
    ctrl.update(10.0, 0.0, 0.0, speed=3.0)
    assert 0.0 <= ctrl.last.reference_depth <= 0.5 * cfg.reference.max_accel * DT ** 2 + 1e-15
    assert abs(ctrl.last.delta_s) < 0.05
