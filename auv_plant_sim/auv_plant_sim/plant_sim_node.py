"""plant_sim: the depth-plane simulator as a ROS 2 node.

Subscribes ``delta_s_cmd`` (auv_interfaces/SternPlaneCommand, last value held) and publishes
``state`` (auv_interfaces/DepthPlaneState).

- ``sim.clock_mode: wall``: a timer integrates at ``sim.rate_hz`` in real time and publishes
  the state at ``sim.publish_rate_hz``.
- ``sim.clock_mode: sim``: the node owns simulation time. It publishes ``/clock`` and the state
  at t_k, waits for the command stamped t_k, then integrates one publish period and repeats,
  as fast as the loop allows: a run does not depend on machine load. If no command for t_k
  arrives within ``sim.lockstep_timeout`` (wall s) it re-sends /clock and the state, up to
  three times (for ever before the first answer), then steps with the last command held (a
  dead controller does not stop the world). It starts once ``sim.wait_for_subscribers``
  subscribers take the state, a controller publishes delta_s_cmd and someone takes /clock.
"""

import time

from rclpy.node import Node
from rclpy.qos import qos_profile_system_default
from rosgraph_msgs.msg import Clock

from auv_depth_control.parameters.ros import ParameterSet
from auv_depth_control.runtime import CONTROL_QOS, run_node, sec_to_stamp, stamp_to_sec
from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.remus import plant_for


class PlantSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__('plant_sim', **kwargs)
        self.params = ParameterSet(self, PLANT_PARAMS, self._build, lambda built: None)
        p = self.params.values
        self.sim_mode = p['sim.clock_mode'] == 'sim'
        self.period = 1.0 / p['sim.publish_rate_hz']
        rate = p['sim.publish_rate_hz'] if self.sim_mode else p['sim.rate_hz']
        self.substeps = max(1, int(round(rate / p['sim.publish_rate_hz'])))
        model, actuator, disturbance, noise, x0 = self.params.built
        self.plant = plant_for(model, self.period / self.substeps, actuator, disturbance,
                                     noise, x0)
        self.duration = p['sim.duration']
        self.lockstep_timeout = p['sim.lockstep_timeout']
        self.command = 0.0
        self.commands_received = 0
        self.command_timeout = p['actuator.command_timeout']
        self.failsafe_command = p['actuator.failsafe_command']
        self._last_command_wall = time.monotonic()
        self._timed_out = False
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self._on_command,
                                 CONTROL_QOS)
        self.done = False
        if self.sim_mode:
            self.clock_pub = self.create_publisher(Clock, '/clock', qos_profile_system_default)
            self._sent_wall = time.monotonic()
            self._resends = 0
            self._wait_for = p['sim.wait_for_subscribers']
            self.started = False
            self.create_timer(0.01, self._lockstep_watch)
        else:
            self._step_count = 0
            self.create_timer(self.period / self.substeps, self._wall_step)
        self.get_logger().info(
            f'plant {model.name} ({p["sim.clock_mode"]} clock), state every {self.period} s')

    @staticmethod
    def _build(values):
        return plant_from_params(values)

    def _now_stamp(self):
        if self.sim_mode:
            return sec_to_stamp(self.plant.t)
        return self.get_clock().now().to_msg()

    def _publish(self):
        m = self.plant.measure()
        stamp = self._now_stamp()
        if self.sim_mode:
            self.clock_pub.publish(Clock(clock=stamp))
        msg = DepthPlaneState()
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        msg.depth, msg.depth_rate = m.depth, m.depth_rate
        msg.pitch, msg.pitch_rate = m.pitch, m.pitch_rate
        msg.has_speed, msg.speed = True, float(m.speed)
        self.state_pub.publish(msg)

    def _advance(self):
        for _ in range(self.substeps):
            self.plant.step(self.command)
        if self.duration > 0.0 and self.plant.t >= self.duration - 1e-9:
            self.done = True
            wall = time.monotonic() - self._start_wall
            self.get_logger().info(f'{self.plant.t:.2f} s simulated in {wall:.2f} s wall '
                                   f'({self.plant.t / wall:.1f}x real time)')
        self._publish()
        self._sent_wall = time.monotonic()
        self._resends = 0

    def _on_command(self, msg):
        self.command = msg.delta_s
        self.commands_received += 1
        self._last_command_wall = time.monotonic()
        if self._timed_out:
            self._timed_out = False
            self.get_logger().info('commands back')
        if self.sim_mode and self.started and not self.done:
            # Only the command for the state just published advances the lockstep.
            if abs(stamp_to_sec(msg.header.stamp) - self.plant.t) < 0.5 * self.plant.dt:
                self._advance()

    def _lockstep_watch(self):
        if not self.started:
            if self._wait_for == 0 or (
                    self.state_pub.get_subscription_count() >= self._wait_for
                    and self.count_publishers('delta_s_cmd') >= 1
                    and self.clock_pub.get_subscription_count() >= 1):
                self.started = True
                self._start_wall = time.monotonic()
                self._publish()
                self._sent_wall = time.monotonic()
            return
        # Before the first answer, offer t_0 again every 0.1 s (a setpoint or /clock subscriber
        # may still be matching); after it, wait the full lockstep timeout.
        wait = self.lockstep_timeout if self.commands_received else min(0.1, self.lockstep_timeout)
        if self.done or time.monotonic() - self._sent_wall < wait:
            return
        if self._resends < 3 or self.commands_received == 0:
            # Before the first answer the loop is not up: keep offering t_0, never step.
            self._resends += 1
            self._sent_wall = time.monotonic()
            self._publish()   # a subscriber may not have been matched yet
        else:
            self.get_logger().warn(f'no command for t={self.plant.t:.3f} s: stepping with '
                                   f'delta_s={self.command:.4f} held', throttle_duration_sec=5.0)
            self._advance()

    def _wall_step(self):
        if (self.command_timeout > 0.0 and not self._timed_out
                and time.monotonic() - self._last_command_wall > self.command_timeout):
            self._timed_out = True
            self.command = self.failsafe_command
            self.get_logger().error(f'no command for {self.command_timeout} s: applying '
                                    f'delta_s = {self.failsafe_command} rad')
        self.plant.step(self.command)
        self._step_count += 1
        if self._step_count % self.substeps == 0:
            self._publish()


def main(args=None):
    run_node(PlantSimNode, 'plant_sim', args, done=lambda n: n.done)


if __name__ == '__main__':
    main()
