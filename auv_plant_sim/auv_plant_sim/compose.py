"""compose: any set of the nodes in ONE process on ONE executor.

    compose --nodes plant controller setpoint [recorder] [--record-args RECORDER_ARGS ...]
            --ros-args --params-file F [--params-file G] [-p NODE:NAME:=VALUE] [-r __ns:=/auv1]

The nodes are the packages' node classes with the names ``ros2 run`` gives them (plant_sim,
depth_controller, setpoint, recorder); every node gets the same ``--ros-args`` (as the
``--ros-args`` given to each executable: parameter files, ``-p [NODE:]NAME:=VALUE``, remaps),
so a parameter file works unchanged. ``--record-args`` takes the recorder's own options
(``-o BAG --use-sim-time ...``, see ``recorder -h``); it must come after ``--nodes``.

One executor, made as the nodes' own ``main`` makes it (``auv_depth_control.runtime
.make_executor``: the EventsExecutor, ``AUV_EXECUTOR=single`` for the SingleThreadedExecutor),
spun with ``spin_until_future_complete``. Inside the process the nodes still talk over the
middleware (one DDS participant; rclpy has no intra-process transport), so the lockstep is the
same computation as with separate processes, only without the inter-process hops. Two
deliveries that carry nothing the process does not already hold are done in process: the
simulation time (one time source for the process: the plant sets the sim-time clocks of the
other nodes, ``runtime.SharedSimTime``, instead of a /clock subscription per node) and the
setpoint's ``trigger: clock`` (the plant calls it with each instant's stamp). /clock is still
published, for the recorder and any other reader.

The recorder on the EventsExecutor: rclpy 7.1.6's EventsExecutor raises ``SystemError: null
argument to internal routine`` for a subscription whose callback takes the MessageInfo, and the
recorder's default bag time (``--stamp receive``, wall clock) is only in the MessageInfo. So
composed, the recorder's subscriptions take the data only, which needs a bag time that does
not come from the MessageInfo: ``--use-sim-time`` (the ROS clock, as the main job records) or
``--stamp header``. Receive-time stamps are refused on the EventsExecutor (they work with
``AUV_EXECUTOR=single``, where the subscriptions keep the MessageInfo). The plant is added to
the executor only once the recorder's subscriptions have matched every publisher in the
graph, so that the first samples of a lockstep run are in the bag, and the plant waits for
the recorder as a lockstep participant (as if it were named in ``sim.recorders``).

Ends cleanly on SIGINT/SIGTERM (own handlers, as the recorder's: the loop stops, the recorder
takes what the middleware already delivered and closes its bag) and when the plant's
``sim.duration`` is done. Exit status 0; 1 when the plant stopped the run (a participant
stalled it too long); 2 for a bad option or parameter.
"""

import argparse
import os
import signal
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from auv_depth_control import cli
from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.exceptions import BagError, ConfigError, StartupError
from auv_depth_control.parameters.ros import check_params_files
from auv_depth_control.runtime import make_executor, SharedSimTime, split_ros_args
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.plant_sim_node import PlantSimNode

__all__ = ['ComposedRecorder', 'Composition', 'main', 'NODE_NAMES']   # noqa: F822 (lazy)

# --nodes word -> node name (as `ros2 run` names it)
NODE_NAMES = {'setpoint': 'setpoint', 'controller': 'depth_controller',
              'recorder': 'recorder', 'plant': 'plant_sim'}
_CLASSES = {'setpoint': SetpointNode, 'controller': DepthControllerNode, 'plant': PlantSimNode}
# Construction order: the plant last (its lockstep starts once the others are there).
_ORDER = ('setpoint', 'controller', 'recorder', 'plant')


def _recorder_mod():
    """The recorder module, imported when a recorder is composed (rosbags and the bag code
    are a tenth of a composed start-up's CPU: the nodes without a recorder do not pay it)."""
    from auv_depth_control.bag import recorder
    return recorder


def _composed_recorder_class():
    global _ComposedRecorder
    if _ComposedRecorder is not None:
        return _ComposedRecorder
    recorder_mod = _recorder_mod()

    class ComposedRecorder(recorder_mod.BagRecorder):
        """The recorder with data-only subscription callbacks (``data_only=True``), which the
        EventsExecutor of rclpy 7.1.6 can run; the bag time then must not need the
        MessageInfo. MCAP bags are written by the recorder's writer thread
        (``writer_thread=True``, unless ``AUV_BAG_WRITER_THREAD=0``): the callbacks on the
        executor's thread only queue the bytes."""

        def __init__(self, *args, data_only=True, writer_thread=None, **kwargs):
            self._data_only = data_only
            if writer_thread is None:   # AUV_BAG_WRITER_THREAD=0: written in the callbacks
                writer_thread = os.environ.get('AUV_BAG_WRITER_THREAD', '1') != '0'
            super().__init__(*args, writer_thread=writer_thread, **kwargs)
            if data_only and self.stamp == 'receive' and not self._sim_time():
                self.destroy_node()   # closes the bag
                raise ValueError('composed on the EventsExecutor the recorder needs '
                                 '--use-sim-time or --stamp header (the receive time is only '
                                 "in the MessageInfo, which rclpy 7.1.6's EventsExecutor "
                                 'cannot pass; AUV_EXECUTOR=single can)')

        def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
            if self._data_only and isinstance(callback, recorder_mod._Channel):
                channel = callback
                write = channel.recorder._write

                def callback(data):   # one parameter: no MessageInfo
                    write(channel, data, None)
            return super().create_subscription(msg_type, topic, callback, qos_profile,
                                               **kwargs)

        def matched(self):
            """Whether every recorded topic's subscription matches all its publishers."""
            for topic, ch in self.channels.items():
                if ch.subscription.get_publisher_count() < self.count_publishers(topic):
                    return False
            return True

    _ComposedRecorder = ComposedRecorder
    return ComposedRecorder


_ComposedRecorder = None


def __getattr__(name):   # compose.ComposedRecorder, imported on first use
    if name == 'ComposedRecorder':
        return _composed_recorder_class()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


class Composition:
    """The chosen nodes on one executor in ``context``; ``run()`` spins until ``stop()``, the
    plant's ``sim.duration`` or the context's shutdown."""

    def __init__(self, names, ros_args, record_args=(), context=None, ready_timeout=10.0):
        unknown = set(names) - set(NODE_NAMES)
        if unknown or not names:
            raise ValueError(f'--nodes: choose from {list(NODE_NAMES)}, not {sorted(unknown)}')
        self.context = context
        self.executor = make_executor(context)
        self.nodes = {}
        self._stop = []
        self._done = Future()   # completed by the plant at the end of a lockstep run
        single = isinstance(self.executor, SingleThreadedExecutor)
        try:
            for key in _ORDER:
                if key not in names:
                    continue
                if key == 'recorder':
                    self.nodes[key] = self._make_recorder(ros_args, record_args, not single)
                else:
                    self.nodes[key] = _CLASSES[key](context=context, cli_args=ros_args,
                                                    use_global_arguments=False)
                if key != 'plant':
                    self.executor.add_node(self.nodes[key])
            self._wait_recorder(ready_timeout)
            if 'plant' in self.nodes and 'recorder' in self.nodes and \
                    self.nodes['plant'].sim_mode:   # the plant waits for its recorder
                self.nodes['plant'].add_participant(
                    self.nodes['recorder'].get_fully_qualified_name())
            if 'plant' in self.nodes and self.nodes['plant'].sim_mode:
                self._in_process_time(self.nodes['plant'])
            if 'plant' in self.nodes:
                self.executor.add_node(self.nodes['plant'])
        except BaseException:
            self.destroy()
            raise

    def _in_process_time(self, plant):
        """One time source for the process: the plant sets the sim-time clocks of the nodes
        here and triggers a ``trigger: clock`` setpoint with each instant it publishes,
        instead of one /clock delivery per node (the values are those /clock carries)."""
        self.shared_time = SharedSimTime(n for k, n in self.nodes.items() if k != 'plant')
        plant.time_hooks.append(self.shared_time.set)
        setpoint = self.nodes.get('setpoint')
        trigger = setpoint.trigger_in_process() if setpoint is not None else None
        if trigger is not None:   # after the state, as /clock made it: the controller sees
            plant.after_state_hooks.append(trigger)   # the same order of inputs
            plant.clock_readers = 0   # the setpoint no longer reads /clock
        plant.done_future = self._done

    def _make_recorder(self, ros_args, record_args, data_only):
        opts = _recorder_mod()._parser().parse_args(list(record_args))
        output = opts.output or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        overrides = ([Parameter('use_sim_time', Parameter.Type.BOOL, True)]
                     if opts.use_sim_time else [])
        # The recorder's own default: header stamps with --use-sim-time, receive time otherwise.
        stamp = opts.stamp or ('header' if opts.use_sim_time else 'receive')
        return _composed_recorder_class()(output, topics=opts.topics, storage=opts.storage,
                                stamp=stamp, flush_period=opts.flush_period,
                                discovery_period=opts.discovery_period,
                                queue_depth=opts.queue_depth, parameter_overrides=overrides,
                                context=self.context, cli_args=ros_args,
                                use_global_arguments=False, data_only=data_only)

    def _wait_recorder(self, timeout):
        """Before the plant spins: the recorder has subscribed every wanted topic the graph
        shows and each subscription matches all the topic's publishers (the plant's too)."""
        rec = self.nodes.get('recorder')
        if rec is None:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self._stop:
            rec.discover()
            if rec.started and rec.matched:
                return
            self.executor.spin_once(timeout_sec=0.02)
        rec.get_logger().warn(f'not every recorded topic matched within {timeout} s')

    @property
    def done(self):
        plant = self.nodes.get('plant')
        return plant is not None and plant.done

    def stop(self, signum=None, _frame=None):
        self._stop.append(signum)

    def ok(self):
        return rclpy.ok(context=self.context)

    def run(self):
        """Spin until stopped, the plant is done or shutdown; then let the recorder drain."""
        try:
            # spin_once in a loop, not spin(): EventsExecutor.spin() of rclpy 7.1.6 keeps a
            # core busy even when idle (see runtime.run_node).
            # spin_until_future_complete: the events run in C++ without a Python loop per
            # event; it returns when the plant completes ``_done``, or every 0.1 s for a signal.
            while not self._stop and not self.done and self.ok():
                self.executor.spin_until_future_complete(self._done, timeout_sec=0.1)
            if 'recorder' in self.nodes and self.ok():
                self.nodes['recorder'].drain(self.executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            if self.ok():   # a callback that raced a shutdown by a signal is not an error
                raise

    def destroy(self):
        for node in reversed(list(self.nodes.values())):
            if node in self.executor.get_nodes():
                self.executor.remove_node(node)
            node.destroy_node()   # the recorder closes its bag here
        self.nodes = {}
        self.executor.shutdown()


def _parser():
    p = cli.ArgumentParser(prog='compose', description=__doc__.split('\n\n')[0])
    p.add_argument('--nodes', nargs='+', required=True, choices=list(NODE_NAMES),
                   help='the nodes to run in this process')
    p.add_argument('--record-args', nargs=argparse.REMAINDER, default=[],
                   help="the recorder's own options (last)")
    return p


def main(args=None):
    argv = sys.argv if args is None else args
    own, ros_args = split_ros_args(argv)
    opts = _parser().parse_args(own)
    if opts.record_args and 'recorder' not in opts.nodes:
        return cli.error('compose', '--record-args without the recorder in --nodes')
    errors = (ValueError, OSError, BagError)
    if 'recorder' in opts.nodes:   # the recorder's options, checked before any node exists
        recorder_mod = _recorder_mod()
        errors += (recorder_mod.WriterError,)
        rp = recorder_mod._parser()
        rp.prog = 'compose --record-args'
        rp.parse_args(list(opts.record_args))
    for word in opts.nodes:   # the parameter files, as each node's own executable checks them
        cls = _CLASSES.get(word)
        if cls is not None and getattr(cls, 'PARAMS', None) is not None:
            try:
                check_params_files(NODE_NAMES[word], cls.PARAMS, getattr(cls, 'BUILD', None),
                                   ros_args)
            except ConfigError as e:
                print(f'[compose] bad parameter: {e}', file=sys.stderr)
                return 2
    context = Context()
    rclpy.init(args=ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    comp = None
    # Own SIGINT/SIGTERM handlers, not rclpy's (which shut the context down at once): the loop
    # stops, the recorder drains, then every node is destroyed and the bag closed.
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    stop = []

    def on_signal(signum, _frame):
        stop.append(signum)
        if comp is not None:
            comp.stop(signum)

    for s in handlers:
        signal.signal(s, on_signal)
    try:
        comp = Composition(opts.nodes, ros_args[1:], opts.record_args, context=context)
        if stop:
            comp.stop(stop[0])
        comp.run()
        plant = comp.nodes.get('plant')
        if plant is not None and getattr(plant, 'aborted', None):
            return 1   # the plant stopped the run (its ERROR line says why)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as e:
        print(f'[compose] bad parameter: {e}', file=sys.stderr)
        return 2
    except errors as e:
        print(f'compose: {e}', file=sys.stderr)
        return 2
    finally:
        for s in handlers:   # a further signal must not interrupt closing the bag
            signal.signal(s, signal.SIG_IGN)
        if comp is not None:
            comp.destroy()
        rclpy.try_shutdown(context=context)
        for s, h in handlers.items():
            signal.signal(s, h)
    return 0


if __name__ == '__main__':
    sys.exit(main())
