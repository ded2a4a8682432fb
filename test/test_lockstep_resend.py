"""A re-sent state repeats its measurement (simulation-time lockstep, real DDS).

In sim-time mode the plant re-sends /clock, the fin reading and the state when no command
for t_k arrives within ``sim.lockstep_timeout`` (and offers t_0 again every 0.1 s until the
first answer). A loaded machine makes that happen at any step. The re-sent state must be the
same sample, and the noise sequence of every later state must be the one of a run without a
re-send (what ``simulate`` computes): measuring again would draw new sensor noise, and the
lockstep run of the nodes would drift from ``simulate`` from that step on (the difference
that kept the actuator monitor off by default in issue 17).

The test plays the controller: it answers each state with a command, but leaves t_0 and a
few later stamps unanswered until the plant has re-sent them.
"""

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, wait_for
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand
from auv_plant_sim.params import plant_from_params
from auv_plant_sim.plant_sim_node import PlantSimNode
from auv_plant_sim.remus import plant_for
from auv_plant_sim.studies.simulate import load_parameters

STEPS = 40
LATE = {0, 5, 17, 30}   # steps answered only once the plant has re-sent their state
OVERRIDES = ('plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5',
             'plant_sim:noise.depth_std:=0.02', 'plant_sim:noise.pitch_std:=0.002',
             'plant_sim:noise.pitch_rate_std:=0.004', 'plant_sim:noise.seed:=11',
             'plant_sim:fin_feedback.noise_std:=0.002', 'plant_sim:sim.lockstep_timeout:=0.05',
             f'plant_sim:sim.duration:={STEPS * 0.02}', 'plant_sim:sim.wait_for_subscribers:=1')


def _ns(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


class SlowController(Node):
    """Answers the state of step k with a command of its own; the LATE steps only after the
    second copy of their state."""

    def __init__(self, context):
        super().__init__('slow_controller', context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.states, self.joints, self.commands = {}, {}, {}
        self.order = []
        self.pub = self.create_publisher(SternPlaneCommand, 'delta_s_cmd', qos)
        self.create_subscription(DepthPlaneState, 'state', self._on_state, qos)
        self.create_subscription(JointState, 'joint_states', self._on_joint, qos)
        self.create_subscription(Clock, '/clock', lambda m: None, 10)   # the plant wants one

    def _on_joint(self, m):
        self.joints.setdefault(_ns(m), []).append(m.position[0])

    def _on_state(self, m):
        ns = _ns(m)
        copies = self.states.setdefault(ns, [])
        copies.append((m.depth, m.depth_rate, m.pitch, m.pitch_rate, m.speed))
        if ns not in self.order:
            self.order.append(ns)
        k = self.order.index(ns)
        if k in LATE and len(copies) < 2:
            return   # let the plant time out and re-send it
        cmd = SternPlaneCommand()
        cmd.header.stamp = m.header.stamp
        cmd.delta_s = 0.05 * np.sin(0.3 * k)   # any deterministic command sequence
        self.commands.setdefault(ns, cmd.delta_s)
        self.pub.publish(cmd)


def test_resent_state_repeats_its_sample_and_keeps_the_noise_sequence(ros_context, executor):
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=OVERRIDES)
    ctl = SlowController(ros_context)
    plant = PlantSimNode(context=ros_context, cli_args=args)
    for n in (ctl, plant):
        executor.add_node(n)
    assert wait_for(lambda: plant.done or plant.finished, 60.0, executor), 'run did not finish'
    wait_for(lambda: len(ctl.order) > STEPS, 2.0, executor)
    order = ctl.order[:STEPS]
    assert len(order) == STEPS
    resent = [k for k, ns in enumerate(order) if len(ctl.states[ns]) > 1]
    assert set(LATE) <= set(resent), resent
    for ns in order:   # every copy of a state (and of its fin reading) is the same sample
        assert len(set(ctl.states[ns])) == 1, (ns, ctl.states[ns])
        assert len(set(ctl.joints[ns])) == 1, (ns, ctl.joints[ns])
    # The samples are those of the same plant stepped once per state with the same commands,
    # measured once per instant (simulate's loop).
    values = load_parameters([AUTOPILOT_YAML, LOCKSTEP_YAML], OVERRIDES)['plant_sim']
    model, actuator, disturbance, noise, x0 = plant_from_params(values)
    ref = plant_for(model, 1.0 / values['sim.publish_rate_hz'], actuator, disturbance, noise,
                    x0)
    for k, ns in enumerate(order):
        m = ref.measure()
        got = ctl.states[ns][0]
        np.testing.assert_array_equal(got[:4], [m.depth, m.depth_rate, m.pitch, m.pitch_rate],
                                      err_msg=f'step {k}')
        ref.step(ctl.commands[ns])
