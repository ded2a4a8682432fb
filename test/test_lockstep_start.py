"""The lockstep start sends t_0 once to every reader (simulation-time lockstep, real DDS).

Under load the first answer can take longer than any short re-offer period (the first
callbacks of a process are slow). The plant used to offer t_0 again every 0.1 s until it
came, so every reader matched before the start recorded two or three samples of t_0 (a bag of
1003 states for 1001 instants, test_replay under load). Now the plant starts once every state
and /clock subscription in the graph is matched and offers t_0 again before the first answer
only to a reader that matched after it was sent (or after the lockstep timeout, as at every
instant). The probe controller here answers t_0 only after 0.6 s, deterministically.
"""

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, wait_for
from rosgraph_msgs.msg import Clock

from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode

STEPS = 10
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
OVERRIDES = (f'plant_sim:sim.duration:={STEPS * 0.02}', 'plant_sim:sim.lockstep_timeout:=5.0',
             'plant_sim:sim.wait_for_subscribers:=2')


def _ns(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


class Reader(Node):
    """Counts the copies of each state stamp (what a recorder would store)."""

    def __init__(self, context, name):
        super().__init__(name, context=context)
        self.copies = {}
        self.create_subscription(DepthPlaneState, 'state', self._on_state, QOS)

    def _on_state(self, m):
        self.copies[_ns(m)] = self.copies.get(_ns(m), 0) + 1


class SlowFirstController(Reader):
    """Answers every state at once, except t_0: only once ``ready()`` holds (checked every
    0.1 s, from 0.6 s after t_0 arrived): the slow first answer of a loaded machine."""

    def __init__(self, context, ready=lambda: True):
        super().__init__(context, 'slow_first_controller')
        self.ready, self.first_at, self.answered_first = ready, None, False
        self.pub = self.create_publisher(SternPlaneCommand, 'delta_s_cmd', QOS)
        self.create_subscription(Clock, '/clock', lambda m: None, QOS)
        self.t0 = None

    def _on_state(self, m):
        super()._on_state(m)
        if _ns(m) == 0:
            if self.t0 is None:
                self.t0 = m.header.stamp
                self.create_timer(0.6, self._answer_first)
            return
        self._answer(m.header.stamp)

    def _answer_first(self):
        if not self.answered_first and self.ready():
            self.answered_first = True
            self._answer(self.t0)

    def _answer(self, stamp):
        cmd = SternPlaneCommand()
        cmd.header.stamp = stamp
        self.pub.publish(cmd)


def _run(ros_context, executor, ctl, readers, plant_done_within=60.0):
    plant = PlantSimNode(context=ros_context,
                         cli_args=params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=OVERRIDES))
    executor.add_node(plant)
    assert wait_for(lambda: plant.done or plant.finished, plant_done_within, executor), \
        f'run did not finish: t = {plant.plant.t}'
    wait_for(lambda: all(len(r.copies) > STEPS for r in readers), 5.0, executor)
    return plant


def test_a_slow_first_answer_gets_t0_once(ros_context, executor):
    ctl = SlowFirstController(ros_context)
    rec = Reader(ros_context, 'probe_recorder')
    for n in (ctl, rec):
        executor.add_node(n)
    _run(ros_context, executor, ctl, (ctl, rec))
    assert ctl.answered_first
    for r in (ctl, rec):   # one sample per instant, t_0 included
        assert len(r.copies) == STEPS + 1, r.copies
        assert set(r.copies.values()) == {1}, (r.get_name(), r.copies)


def test_a_reader_matched_after_the_start_is_offered_t0(ros_context, executor):
    late = []
    ctl = SlowFirstController(ros_context, ready=lambda: bool(late) and 0 in late[0].copies)
    rec = Reader(ros_context, 'probe_recorder')
    for n in (ctl, rec):
        executor.add_node(n)
    plant = PlantSimNode(context=ros_context,
                         cli_args=params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=OVERRIDES))
    executor.add_node(plant)
    assert wait_for(lambda: ctl.t0 is not None, 30.0, executor), 'no t_0'
    late.append(Reader(ros_context, 'late_reader'))   # joins after t_0 was sent
    executor.add_node(late[0])
    assert wait_for(lambda: plant.done or plant.finished, 60.0, executor), \
        f'run did not finish: t = {plant.plant.t}'
    wait_for(lambda: len(late[0].copies) > STEPS, 5.0, executor)
    # The late reader got t_0 (offered again for it) and every later instant once; the
    # readers matched before the start have t_0 twice: the one case a re-send is needed.
    assert late[0].copies.get(0) == 1 and len(late[0].copies) == STEPS + 1, late[0].copies
    assert set(late[0].copies.values()) == {1}, late[0].copies
    assert rec.copies[0] == 2 and all(rec.copies[k] == 1 for k in rec.copies if k), rec.copies
