"""setpoint: publishes the depth reference ``depth_setpoint`` (auv_interfaces/DepthSetpoint).

Step sequences or a sinusoid, rate-limited, clamped to [min_depth, max_depth]
(``SetpointGenerator``). Time is the node's clock from its start (``use_sim_time`` follows
/clock). ``trigger: timer`` publishes at ``publish_rate_hz``; ``trigger: clock`` publishes
once per /clock message, stamped with it, so that the controller's lockstep gets the setpoint
of every instant (composed with the plant in one process: called by the plant with each
instant instead, ``trigger_in_process``, the same values without the /clock round trip).
"""

from rclpy.node import Node
from rclpy.qos import qos_profile_system_default
from rosgraph_msgs.msg import Clock

from auv_depth_control.cdr_encode import fast_publish
from auv_depth_control.parameters.ros import ParameterSet
from auv_depth_control.parameters.setpoint import NODE_PARAMS, setpoint_from_params
from auv_depth_control.runtime import run_node, SETPOINT_QOS, stamp_to_sec
from auv_depth_control.setpoint import SetpointGenerator
from auv_interfaces.msg import DepthSetpoint


class SetpointNode(Node):
    PARAMS = NODE_PARAMS   # run_node checks the parameter files against these first
    BUILD = staticmethod(setpoint_from_params)

    def __init__(self, **kwargs):
        super().__init__('setpoint', **kwargs)
        self.params = ParameterSet(self, NODE_PARAMS, setpoint_from_params, self._apply)
        p = self.params.values
        self.generator = SetpointGenerator(self.params.built)
        self.t0 = p['time_origin'] if p['time_origin'] >= 0.0 else None
        self.pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', SETPOINT_QOS)   # latched
        self._send = fast_publish(self.pub)   # as CDR bytes (cdr_encode)
        self.clamped = 0
        self._msg = DepthSetpoint()   # one message, refilled: publish() serializes it at once
        self._clock_sub = None
        if p['trigger'] == 'clock':
            self._clock_sub = self.create_subscription(Clock, '/clock', self._on_clock,
                                                       qos_profile_system_default)
        else:
            self.create_timer(1.0 / p['publish_rate_hz'], self._on_timer)

    def _apply(self, config):
        self.generator = SetpointGenerator(config)

    def _on_timer(self):
        now = self.get_clock().now()
        self._publish(now.nanoseconds * 1e-9, now.to_msg())

    def _on_clock(self, msg):
        self._publish(stamp_to_sec(msg.clock), msg.clock)

    def trigger_in_process(self):
        """``trigger: clock`` in one process with the plant (compose): no /clock round trip;
        returns the callback the plant calls with each instant's stamp (what /clock would
        have delivered), or None in ``trigger: timer``."""
        if self._clock_sub is None:
            return None
        self.destroy_subscription(self._clock_sub)
        self._clock_sub = None
        return lambda stamp: self._publish(stamp_to_sec(stamp), stamp)

    def _publish(self, t, stamp):
        if self.t0 is None:
            self.t0 = t
        depth, rate, clamped = self.generator.sample(t - self.t0)
        self.clamped += clamped
        m = self._msg
        m.header.stamp = stamp
        m.depth = depth
        m.has_depth_rate = bool(self.params.values['publish_depth_rate'])
        m.depth_rate = rate if m.has_depth_rate else 0.0
        self._send(m)


def main(args=None):
    run_node(SetpointNode, 'setpoint', args)


if __name__ == '__main__':
    main()
