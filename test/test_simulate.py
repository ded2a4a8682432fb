"""``simulate`` does what the lockstep run of the three nodes does, step for step.

Family "equal to the nodes": plant_sim, setpoint and depth_controller in one process on one
executor with a private Context (as in test_lockstep.py), in simulation-time lockstep, from the
same parameter files as ``simulate``; every stamp's state (depth, pitch: the plant's
measurement with noise), setpoint and command must be equal. Tolerance: none beyond 1e-12 (the
same objects compute the same float64 operations in the same order, and the messages carry
float64); in practice the series are bit-identical.

Family "tool": the console script's CSV and JSON, and a bad parameter -> one line, exit 2.
"""

import csv
import json

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import AUTOPILOT_YAML, CONFIG, LOCKSTEP_YAML, params_args, wait_for

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import stamp_to_sec
from auv_depth_control.setpoint_node import SetpointNode
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode
from auv_plant_sim.studies import simulate as sim

# 20 s: the step's transient, the REMUS speed step at 15 s and every stern-plane saturation
# are inside it; the non-trivial-run checks keep their margins at 20 s (simulate, every case:
# ptp(delta_s) >= 0.38 rad for > 0.05, max true depth >= 7.5 m for > 5 m, noise std 0.020 m
# for > 0.01 m). 30 s cost a third more for the same checks.
DURATION = 20.0
PAPER_YAML = f'{CONFIG}/paper.yaml'

# The realistic stern plane and 2 cm depth noise (issue 9), pitch sensor noise too.
VEHICLE_OVERLAY = """\
/**/plant_sim:
  ros__parameters:
    actuator.limit: 0.4
    actuator.rate_limit: 0.5
    actuator.time_constant: 0.1
    noise.depth_std: 0.02
    noise.pitch_std: 0.002
    noise.pitch_rate_std: 0.004
    noise.seed: 7
"""


class Probe(Node):
    """Records state, setpoint, command and controller state by stamp (ns)."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.state, self.sp, self.cmd, self.cs = {}, {}, {}, {}
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(DepthPlaneState, 'state', self._on_state, qos)
        self.create_subscription(DepthSetpoint, 'depth_setpoint', self._on_sp, qos)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self._on_cmd, qos)
        self.create_subscription(ControllerState, 'controller_state', self._on_cs, qos)

    @staticmethod
    def _key(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    def _on_state(self, m):
        self.state[self._key(m)] = (stamp_to_sec(m.header.stamp), m.depth, m.pitch, m.speed)

    def _on_sp(self, m):
        self.sp[self._key(m)] = (m.depth, m.depth_rate)

    def _on_cmd(self, m):
        self.cmd.setdefault(self._key(m), m.delta_s)

    def _on_cs(self, m):
        self.cs.setdefault(self._key(m), m.pitch_reference)


def lockstep_run(ros_context, executor, files, overrides):
    args = params_args(*files, overrides=overrides)
    probe = Probe(ros_context)
    nodes = [SetpointNode(context=ros_context, cli_args=args),
             DepthControllerNode(context=ros_context, cli_args=args),
             PlantSimNode(context=ros_context, cli_args=args)]
    for n in [probe] + nodes:
        executor.add_node(n)
    assert wait_for(lambda: nodes[2].done, 90.0, executor), 'lockstep run did not finish'
    # The plant publishes the last state (t = duration) as it finishes: wait for its answer.
    end = int(round(DURATION * 1e9))
    wait_for(lambda: all(end in d for d in (probe.state, probe.sp, probe.cmd, probe.cs)), 5.0,
             executor)
    assert nodes[1].autopilot.rejected_state == 0
    # Every step had the fin reading of its stamp when the plant publishes one (lockstep).
    assert nodes[1].fin_missing == 0
    keys = sorted(set(probe.state) & set(probe.cmd) & set(probe.sp) & set(probe.cs))
    return probe, keys


CASES = {
    # The vehicle configuration (schema defaults, mode pid) on a realistic vehicle.
    'vehicle_pid': ([AUTOPILOT_YAML, LOCKSTEP_YAML, 'VEHICLE'], []),
    'vehicle_fuzzy': ([AUTOPILOT_YAML, LOCKSTEP_YAML, 'VEHICLE'],
                      ['depth_controller:mode:=fuzzy']),
    # The frozen paper configuration (fuzzy_lead, ideal actuator and sensor).
    'paper': ([PAPER_YAML, LOCKSTEP_YAML], []),
    # The nonlinear REMUS 100 at 2 m/s with a speed step, realistic stern plane and noise.
    'remus100': ([AUTOPILOT_YAML, LOCKSTEP_YAML, 'VEHICLE'],
                 ['plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=2.0',
                  'plant_sim:remus.speed_step_time:=15.0',
                  'plant_sim:remus.speed_step_value:=2.5']),
    # The plant options of issue 17 on the REMUS: a command delay of 2.5 steps, a delayed and
    # quantised depth sensor, a regular heave wave.
    'plant_options': ([AUTOPILOT_YAML, LOCKSTEP_YAML, 'VEHICLE'],
                      ['plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5',
                       'plant_sim:actuator.delay:=0.05', 'plant_sim:noise.depth_delay:=0.03',
                       'plant_sim:noise.depth_resolution:=0.01',
                       'plant_sim:disturbance.wave_amplitude:=0.1',
                       'plant_sim:disturbance.wave_period:=8.0']),
}


@pytest.mark.parametrize('case', list(CASES))
def test_simulate_equals_the_lockstep_nodes(ros_context, executor, tmp_path, case):
    """Every stamp of a lockstep run of the three nodes equals ``simulate`` on the same files:
    measured depth and pitch, setpoint, delta_s (to 1e-12) and the pitch reference."""
    overlay = tmp_path / 'vehicle.yaml'
    overlay.write_text(VEHICLE_OVERLAY)
    files, extra = CASES[case]
    files = [str(overlay) if f == 'VEHICLE' else f for f in files]
    over = [f'plant_sim:sim.duration:={DURATION}', 'plant_sim:sim.wait_for_subscribers:=2'] \
        + extra
    probe, keys = lockstep_run(ros_context, executor, files, over)
    s, info = sim.simulate(sim.load_parameters(files, over))
    n = len(s['t'])
    assert n == int(DURATION * 50) + 1
    assert len(keys) == n, (f'{len(keys)} lockstep samples, {n} simulated; by topic: '
                            + ', '.join(f'{k} {len(getattr(probe, k))} {max(getattr(probe, k))}'
                                        for k in ('state', 'sp', 'cmd', 'cs')))
    st = np.array([probe.state[k] for k in keys])
    np.testing.assert_array_equal(st[:, 0], [sim._stamp(t)[1] for t in s['t']])
    np.testing.assert_array_equal(st[:, 1], s['depth'])
    np.testing.assert_allclose(st[:, 2], s['pitch'], rtol=0, atol=1e-12)
    np.testing.assert_allclose(st[:, 3], s['speed_measured'], rtol=0, atol=1e-12)
    np.testing.assert_allclose([probe.sp[k][0] for k in keys], s['depth_setpoint'], atol=1e-12)
    np.testing.assert_array_equal([probe.cmd[k] for k in keys], s['delta_s'])   # bit-identical
    np.testing.assert_allclose([probe.cs[k] for k in keys], s['pitch_reference'], atol=1e-12)
    # Not a trivial run: the loop moved the stern plane and the vehicle dived.
    assert np.ptp(s['delta_s']) > 0.05 and np.max(s['depth_true']) > 5.0
    if case != 'paper':
        assert np.std(s['depth'] - s['depth_true']) > 0.01   # the sensor noise is on


def test_console_script_writes_csv_and_json(tmp_path, capsys):
    """``simulate --params-file ... --out run.csv`` writes the columns at full precision and
    prints the metrics as JSON; the CSV equals the in-process series."""
    out = tmp_path / 'run.csv'
    files = [AUTOPILOT_YAML, LOCKSTEP_YAML]
    argv = [a for f in files for a in ('--params-file', f)] + [
        '-p', 'plant_sim:actuator.rate_limit:=0.5', '--out', str(out), '--duration', '10.0']
    assert sim.main(argv) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['samples'] == 501 and metrics['max_abs_delta_s_rate'] <= 0.5 + 1e-9
    with open(out) as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == sim.COLUMNS
    for col in ('t', 'depth_setpoint', 'depth', 'depth_true', 'pitch', 'delta_s',
                'delta_s_actual', 'reference_depth', 'depth_estimate', 'speed'):
        assert col in rows[0]
    s, _ = sim.simulate(sim.load_parameters(files, ['plant_sim:actuator.rate_limit:=0.5']),
                        10.0)
    got = np.array(rows[1:], float)
    np.testing.assert_array_equal(got[:, sim.COLUMNS.index('delta_s')], s['delta_s'])


@pytest.mark.parametrize('bad, where', [
    ('-p plant_sim:actuator.limit:=-1.0', 'actuator.limit'),
    ('-p plant_sim:sim.duration:=10', 'sim.duration'),          # an integer is not a double
    ('-p depth_controller:mode:=bang_bang', 'mode'),
    ('-p setpoint:step_depths:=[1.0, 2.0]', 'step_depths'),     # two depths, one step time
    ('FILE', 'pitch_limit'),
])
def test_bad_parameter_is_one_line_and_exit_2(tmp_path, capsys, bad, where):
    """A bad value in a file or an override: exit 2, one line naming it (and the file)."""
    bad_file = tmp_path / 'bad.yaml'
    bad_file.write_text('depth_controller:\n  ros__parameters:\n    pitch_limit: 7.0\n')
    argv = ['--params-file', AUTOPILOT_YAML, '--duration', '1.0']
    argv += ['--params-file', str(bad_file)] if bad == 'FILE' else bad.split(' ', 1)
    assert sim.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and where in err, err
    if bad == 'FILE':
        assert str(bad_file) in err
