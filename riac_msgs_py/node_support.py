"""What every riac node shares: parameters, status, step joining, statistics, main() (imports rclpy).

The pure parts (the step join, the latency statistics) are in :mod:`riac_msgs_py.step_join`.

A riac node is a thin wrapper of a core. It declares the core's schema plus the runtime
parameters, publishes ``status`` (start, every ``status_period`` steps, on a fault, at the end),
counts late inputs and step latency, and ends when the pacing node (``numerical_substructure``)
says the run is done or has faulted.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.timer import Timer

from riac_msgs_py.cdr import JointStateDecoder, JointStateEncoder, JointStateValues
from riac_msgs_py.collector import garbage_collection_paused
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.loop_bus import Callback, LoopBus
from riac_msgs_py.loop_endpoints import LoopPublisher, LoopSubscription
from riac_msgs_py.messages import status_message, status_values
from riac_msgs_py.parameters import Schema, Sourced, load_parameter_files, node_values
from riac_msgs_py.qos import status_qos
from riac_msgs_py.ros_parameters import (
    declare_schema,
    param_overrides_from_args,
    params_files_from_args,
    ros_arguments,
)
from riac_msgs_py.runtime_parameters import TimingMode, input_timeout, with_runtime
from riac_msgs_py.status import (
    PACING_NODE,
    NodeName,
    StatusKey,
    StatusText,
    fault_cause,
    fault_text,
    flag_text,
    reported_cause,
)
from riac_msgs_py.step_join import LatencyStats, StepInputs
from riac_msgs_py.stepping import step_stamp
from riac_msgs_py.stop_signals import StopSignals
from riac_msgs_py.topics import JOINT_NAMES, Topic, carries_effort

#: Seconds between two looks at a stop request while spinning.
STOP_POLL = 0.05
#: Seconds a node that ends a run without fault waits for its subscribers (the recorder) to acknowledge
#: every message it published: a reliable message lost on the way is resent only while its writer lives.
ACK_TIMEOUT = 5.0


class RiacNode(Node):
    """Base of the riac nodes: validated parameters, status, end of run.

    Parameters
    ----------
    name : str
        The node name (the YAML section it reads).
    schema : Schema
        Its core's schema; the runtime parameters are added.
    params_files : sequence of str
        The parameter files it was started with (for validation messages).
    cli_args : sequence of str, optional
        ROS arguments for this node alone (composed runs); default: the process's.
    bus : LoopBus, optional
        The loop of a composed run (:mod:`riac_msgs_py.loop_bus`); default: the loop topics over DDS only.
    """

    def __init__(
        self,
        name: str,
        schema: Schema,
        params_files: Sequence[str],
        cli_args: Sequence[str] | None = None,
        bus: LoopBus | None = None,
    ) -> None:
        super().__init__(
            name,
            cli_args=list(cli_args) if cli_args is not None else None,
            use_global_arguments=cli_args is None,
        )
        self.kind = NodeName(name)
        self.bus = bus
        self.params_files = tuple(params_files)
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        args = list(cli_args) if cli_args is not None else ['--ros-args', *_params_file_args(params_files)]
        self.values: dict[str, Any] = declare_schema(self, with_runtime(schema), args)
        self.sample_rate: float = self.values['sample_rate']
        self.realtime = TimingMode(self.values['timing.mode']) is TimingMode.REALTIME
        #: Whether the process's garbage collector is paused while the node spins (riac_msgs_py.collector).
        self.pauses_gc: bool = self.realtime or self.values['timing.pause_gc']
        #: Seconds an input may be silent mid-run (``watchdog.timeout``; in real time in sample periods).
        self.input_timeout = input_timeout(self.values)
        self.status_period: int = self.values['status_period']
        self.steps_done = 0
        self.run_length: int | None = None
        self.fault: str | None = None
        self.ended = False
        self.finished: Future = Future()
        self.latency = LatencyStats()
        self._status_publisher = self.create_publisher(DiagnosticArray, Topic.STATUS.value, status_qos())
        self._status_subscription = self.create_subscription(
            DiagnosticArray, Topic.STATUS.value, self.status_callback, status_qos()
        )

    def create_loop_publisher(self, topic: str) -> LoopPublisher:
        """A publisher of the loop topic ``topic`` (serialized JointState; on the bus too in a composed run)."""
        return LoopPublisher(self, topic, self.bus)

    def create_loop_subscription(self, topic: str, callback: Callback) -> LoopSubscription:
        """A subscription to the loop topic ``topic``: ``callback`` gets each serialized message (bus or DDS)."""
        return LoopSubscription(self, topic, callback, self.bus)

    def sourced(self, keys: Sequence[str]) -> dict[str, Any]:
        """:attr:`values` with ``keys`` as :class:`Sourced` from the parameter file that set them, where one did.

        The node's values are plain; an error found later (a port in use, a bag that cannot be
        made) then names the file of the value at fault.
        """
        entries = node_values(load_parameter_files(self.params_files), self.get_name(), self.get_namespace())
        out = dict(self.values)
        for key in keys:
            entry = entries.get(key)
            if entry is not None and entry.value == self.values[key]:
                out[key] = Sourced(self.values[key], entry.source)
        return out

    def create_timer(
        self,
        timer_period_sec: float,
        callback: Callable[[], None],
        callback_group: CallbackGroup | None = None,
        clock: Clock | None = None,
        autostart: bool = True,
    ) -> Timer:
        """A timer on the steady clock unless ``clock`` is given.

        The node's ROS clock follows ``/clock`` when ``use_sim_time`` is set, and ``/clock`` only
        advances once the run steps: a timer on it would never fire, the start handshake included.
        """
        return super().create_timer(
            timer_period_sec, callback, callback_group, self._steady_clock if clock is None else clock, autostart
        )

    def nodes_up(self) -> set[str]:
        """The names of the nodes up in this node's namespace (this one included), as DDS discovery has them."""
        namespace = self.get_namespace()
        return {name for name, ns in self.get_node_names_and_namespaces() if ns == namespace}

    # --- status -------------------------------------------------------------------------
    def counters(self) -> dict[str, object]:
        """Key/values for ``status``; nodes add their own."""
        values: dict[str, object] = {
            StatusKey.MODE: self.values['timing.mode'],
            StatusKey.STEPS: self.steps_done,
            StatusKey.ENDED: flag_text(self.ended),
        }
        # the whole run's once it has ended (or faulted), else the last status period's
        window = None if self.ended or self.fault is not None else self.status_period
        values.update(self.latency.percentiles_us(window))
        return values

    def publish_status(self, level: str, text: str) -> None:
        """Publish ``status`` now."""
        stamp = step_stamp(self.steps_done, self.sample_rate)
        message = status_message(self.get_name(), level, text, self.counters(), stamp, self.kind.value)
        self._status_publisher.publish(message)

    def step_finished(self) -> None:
        """Count a step; publish status every ``status_period`` steps."""
        self.steps_done += 1
        if self.steps_done % self.status_period == 0:
            self.publish_status('ok', StatusText.RUNNING)

    def raise_fault(self, cause: str) -> None:
        """Enter the fault state: report it once on ``status`` and on the log."""
        if self.fault is None:
            self.fault = cause
            self.get_logger().error(fault_text(cause))
            self.publish_status('error', fault_text(cause))
            self.on_fault(cause)

    def on_fault(self, cause: str) -> None:
        """What the node does on a fault (its own or a peer's); default: end the run."""
        self.finish()

    def finish(self) -> None:
        """End this node's part of the run: final status (``ended: true``), then spinning stops."""
        if not self.finished.done():
            self.ended = True
            text = fault_text(self.fault) if self.fault else StatusText.DONE
            self.publish_status('error' if self.fault else 'ok', text)
            self.finished.set_result(self.fault or StatusText.DONE)

    def status_callback(self, message: DiagnosticArray) -> None:
        """A peer's status: a peer's fault faults this node; the pacing node's 'done' ends it.

        The pacing node is known by its status's ``hardware_id`` (its kind), which a remapped
        node name (``-r __node:=sub_a``) does not change.
        """
        item = message.status[0]
        if item.name == self.get_name():
            return
        cause = fault_cause(item.message)
        if cause is not None and self.fault is None:
            self.raise_fault(reported_cause(item.name, cause))
        elif item.hardware_id == PACING_NODE and item.message == StatusText.DONE:
            self.peer_done(int(status_values(message).get(StatusKey.STEPS, '0')))

    def peer_done(self, steps: int) -> None:
        """The pacing node finished ``steps`` steps; default: finish once this node has too."""
        self.run_length = steps
        self.finish_when_complete()

    def finish_when_complete(self) -> None:
        """Finish if the run's length is known and this node has done every step of it."""
        if self.run_length is not None and self.steps_done >= self.run_length:
            self.finish()

    def wait_for_acks(self, timeout: float = ACK_TIMEOUT) -> None:
        """After a run without fault: wait (at most ``timeout`` s in all) until every subscriber has every message.

        After a fault nothing is awaited: a subscriber may be the node that failed, and the bag needs
        the run only up to the fault.
        """
        if self.fault is not None:
            return
        deadline = time.monotonic() + timeout
        for publisher in self.publishers:
            left = deadline - time.monotonic()
            if left <= 0.0:
                return
            publisher.wait_for_all_acked(Duration(seconds=left))

    def close(self) -> None:
        """Flush outputs before the node is destroyed (the recorder closes its bag)."""


def spin_until_finished(
    executor: Executor, nodes: Sequence[RiacNode], timeout: float | None = None, stop: StopSignals | None = None
) -> bool:
    """Spin until every node has finished (or ``timeout`` s passed); True if all finished.

    With ``stop``, a timer of the first node looks at it every :data:`STOP_POLL` s: a stop signal
    faults every node (each ramps down and finishes as after any fault), and the timeout then no
    longer applies, so that a safe-stop ramp is never cut short.
    """
    deadline = [None if timeout is None else time.monotonic() + timeout]
    watch = None
    if stop is not None and nodes:

        def stop_callback() -> None:
            if stop.received is not None and deadline[0] != math.inf:
                deadline[0] = math.inf
                for node in nodes:
                    node.raise_fault(stop.cause)

        watch = nodes[0].create_timer(STOP_POLL, stop_callback)
    try:
        for node in nodes:
            while not node.finished.done():
                limit = deadline[0]
                if limit is not None and time.monotonic() > limit:
                    return False
                executor.spin_until_future_complete(node.finished, timeout_sec=0.5)
    finally:
        if watch is not None:
            nodes[0].destroy_timer(watch)
    return True


def run_node(
    factory: Callable[[Sequence[str], Sequence[str]], RiacNode],
    args: Sequence[str] | None = None,
    program: str | None = None,
) -> int:
    """``main()`` of a node started alone (``ros2 run riac_ros <node> --ros-args --params-file F``).

    SIGTERM and SIGINT fault the node (:class:`riac_msgs_py.stop_signals.StopSignals`), so an
    actuator ramps to its safe position before the process ends. Returns the exit code: 0 after a
    clean run or a stop by signal, 1 after a fault, 2 for bad parameters or arguments, reported as
    one line ``PROGRAM: error: ...`` on stderr (``program``, default: the name the process was
    started by) that names the file, the key or the address.

    The ``--params-file`` files and ``-p`` rules are checked (:func:`start_error`) before rcl reads
    them: rcl refuses a missing file or bad YAML with an exception that names neither line nor cause.
    """
    argv = list(sys.argv if args is None else args)
    prog = program or _program_name(argv)
    refused = start_error(argv)
    if refused is not None:
        print(f'{prog}: error: {refused}', file=sys.stderr)
        return 2
    stop = StopSignals().install()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:  # what rcl refuses beyond start_error's checks (a --ros-args rule, ROS_DOMAIN_ID)
        stop.restore()
        print(f'{prog}: error: {_one_line(str(exc))}', file=sys.stderr)
        return 2
    node: RiacNode | None = None
    try:
        node = factory(params_files_from_args(argv), ros_arguments(argv))
        node.get_logger().info(f'up: {node.values["timing.mode"]} mode, {node.sample_rate:g} Hz; Ctrl-C stops')
        executor = EventsExecutor()
        executor.add_node(node)
        with garbage_collection_paused(node.pauses_gc):
            spin_until_finished(executor, [node], stop=stop)
    except ParameterError as exc:
        print(f'{prog}: error: {_one_line(str(exc))}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.wait_for_acks()
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if node is not None and node.fault and node.fault != stop.cause else 0


def start_error(argv: Sequence[str]) -> str | None:
    """Why rcl would refuse the ``--ros-args`` of ``argv``, as one line naming the file; None if it would not.

    Every ``--params-file`` must be a readable file (rcl takes the path as given: no bundled name)
    that :func:`riac_msgs_py.parameters.load_parameter_files` reads (the YAML, its layout and its
    sections, as ``riac run`` checks them), and every ``-p`` rule of the form ``key:=value``.
    """
    files = params_files_from_args(argv)
    for name in files:
        path = Path(name)
        if not path.exists():
            return f'{name}: no such file (--params-file)'
        if not path.is_file():
            return f'{name}: not a file (--params-file expects a parameter YAML file)'
        try:
            with path.open('rb'):
                pass
        except OSError as exc:
            return f'{name}: cannot be read: {exc.strerror or exc}'
    try:
        load_parameter_files(files)
        param_overrides_from_args(argv)
    except ParameterError as exc:
        return _one_line(str(exc))
    return None


def _program_name(argv: Sequence[str]) -> str:
    """The name the process was started by (``riac-recorder``, ``recorder``); ``riac node`` when there is none."""
    name = Path(argv[0]).name if argv else ''
    return name if name and not name.startswith('-') else 'riac node'


def _one_line(text: str) -> str:
    """``text`` on one line (a message quoting YAML spans several)."""
    return ' '.join(line.strip() for line in text.splitlines() if line.strip())


#: The values a node takes from a loop message (its decoded step and arrays).
Extractor = Callable[[JointStateValues], tuple[float, ...]]


class SteppedNode(RiacNode):
    """A node that runs one core step per message of its trigger topic.

    Subclasses call :meth:`setup_inputs` and implement :meth:`compute_step`. The inputs are
    subscribed serialized (``raw=True``) and read by a :class:`riac_msgs_py.cdr.JointStateDecoder`;
    they are joined by :class:`StepInputs`; a non-finite or unreadable input is a fault; a watchdog
    faults the node when any of its input topics has been silent for ``watchdog.timeout`` seconds
    (in real time at most ``timing.late_fault_steps`` sample periods; see :meth:`watchdog_callback`)
    before the run is complete, naming the silent input; a second
    publisher on an input topic is a fault (:meth:`check_single_publishers`).
    """

    def setup_inputs(
        self,
        trigger: tuple[Topic, Extractor],
        others: Mapping[Topic, tuple[int, tuple[float, ...], Extractor]],
    ) -> None:
        """Subscribe to the trigger topic and to the other inputs (offset, initial value, extractor)."""
        trigger_topic, trigger_extract = trigger
        self.inputs = StepInputs(
            trigger_topic.value,
            {topic.value: offset for topic, (offset, _initial, _extract) in others.items()},
            {topic.value: initial for topic, (_offset, initial, _extract) in others.items()},
        )
        self._last_arrival: dict[str, float | None] = dict.fromkeys(self.inputs.offsets)
        self._input_subscriptions = [
            self.create_loop_subscription(
                trigger_topic.value, self._input_callback(trigger_topic, trigger_extract, True)
            )
        ]
        for topic, (_offset, _initial, extract) in others.items():
            self._input_subscriptions.append(
                self.create_loop_subscription(topic.value, self._input_callback(topic, extract, False))
            )
        self._first_step_at: float | None = None
        self._publishers_checked = False
        self._watchdog = self.create_timer(watchdog_period(self.input_timeout), self.watchdog_callback)

    def _input_callback(self, topic: Topic, extract: Extractor, is_trigger: bool) -> Callable[[bytes], None]:
        name = topic.value
        last_arrival = self._last_arrival
        put = self.inputs.put
        decode = JointStateDecoder(JOINT_NAMES[topic], self.sample_rate, effort=carries_effort(topic)).decode

        def callback(data: bytes) -> None:
            if self.ended or self.fault is not None:
                return
            last_arrival[name] = time.monotonic()
            try:
                message = decode(data)
            except ValueError as exc:
                self.raise_fault(f'unreadable {name} message: {exc}')
                return
            step = message.step
            value = extract(message)
            if not all_finite(value):
                self.raise_fault(f'non-finite {name} at step {step}: {value}')
                return
            put(name, step, value)
            if self.realtime:
                if is_trigger:
                    self._run(step, self.inputs.take_realtime(step))
            else:
                self.run_ready_steps()

        return callback

    def run_ready_steps(self) -> None:
        """Lockstep: run every step whose inputs are all there."""
        while self.fault is None and self.inputs.lockstep_ready():
            self._run(self.inputs.next_step, self.inputs.take_lockstep())

    def _run(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        if not self._publishers_checked:
            self._publishers_checked = True
            if not self.check_single_publishers():
                return
        started = time.perf_counter()
        self.compute_step(step, inputs)
        if self.fault is not None:
            return
        self.latency.add(time.perf_counter() - started)
        if self._first_step_at is None:
            self._first_step_at = time.monotonic()
        self.step_finished()
        self.finish_when_complete()

    def compute_step(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        """Run the core for ``step`` and publish its outputs."""
        raise NotImplementedError

    def check_single_publishers(self) -> bool:
        """True if every input topic has at most one publisher; else fault, naming the topic (runs mixing).

        Two runs on one DDS domain put two publishers on each loop topic; this is looked at before
        the first step is computed (so nothing of the other run is applied) and by the watchdog.
        """
        for subscription in self._input_subscriptions:
            count = self.count_publishers(subscription.topic_name)
            if count > 1:
                self.raise_fault(
                    f'{count} publishers on {subscription.topic_name}: another run on this DDS domain '
                    '(give each run a ROS_DOMAIN_ID of its own)'
                )
                return False
        return True

    def watchdog_callback(self) -> None:
        """Fault when an input topic stopped arriving mid-run (the longest silent one is named).

        The inputs are watched once the loop has gone round once (this node's step 1 done: every
        peer's messages have reached it); until then, peers in other processes may still be being
        matched, and only ``timing.start_timeout`` s after the node's first step is a fault.
        """
        started = self._first_step_at
        if started is None or self.fault is not None or self.finished.done():
            return
        if not self.check_single_publishers():
            return
        if self.run_length is not None and self.steps_done >= self.run_length:
            return
        now = time.monotonic()
        if self.steps_done < 2:
            if now - started > self.values['timing.start_timeout']:
                self.raise_fault(f'watchdog: no step 1 within {now - started:.2f} s of step 0')
            return
        name, arrived = min(((n, started if t is None else t) for n, t in self._last_arrival.items()), key=_second)
        silent = now - arrived
        if silent > self.input_timeout:
            self.raise_fault(f'watchdog: no {name} for {silent:.2f} s after step {self.steps_done - 1}')

    def counters(self) -> dict[str, object]:
        """Status: late inputs beside the base counters."""
        values = super().counters()
        inputs = getattr(self, 'inputs', None)
        values[StatusKey.LATE_INPUTS] = inputs.late_inputs if inputs is not None else 0
        return values


class AppliedPublisher:
    """Publish ``applied`` (see :mod:`riac_msgs_py.topics`) for a node that drives an actuator, CDR-encoded."""

    def __init__(self, node: RiacNode, sample_rate: float) -> None:
        self.sample_rate = sample_rate
        self.publisher = node.create_loop_publisher(Topic.APPLIED.value)
        self.encoder = JointStateEncoder(JOINT_NAMES[Topic.APPLIED], sample_rate)
        self._x_m = 0.0

    def publish(self, step: int, x_c: float, v_c: float, x_m: float, f_e: float) -> None:
        """The command x_c (m) with its velocity v_c (m/s) applied at ``step``, the x_m (m) and f_e (N) of that step."""
        velocity = (v_c, (x_m - self._x_m) * self.sample_rate)
        self._x_m = x_m
        self.publisher.publish(self.encoder.encode(step, (x_c, x_m), velocity, (f_e, f_e)))


def watchdog_period(timeout: float) -> float:
    """The period of a watchdog timer for an input ``timeout`` s: a quarter of it, at least 10 ms."""
    return max(0.01, timeout / 4)


def _params_file_args(params_files: Sequence[str]) -> list[str]:
    return [arg for path in params_files for arg in ('--params-file', path)]


def _second(item: tuple[str, float]) -> float:
    return item[1]


def all_finite(values: Sequence[float]) -> bool:
    """True if no value is NaN or infinite (``map``: half the cost of a generator for a step's few values)."""
    return all(map(math.isfinite, values))


def check_finite(node: RiacNode, name: str, step: int, *values: float) -> bool:
    """True if every value is finite; else fault ``node`` naming the output and step."""
    if all_finite(values):
        return True
    node.raise_fault(f'non-finite {name} at step {step}: {values}')
    return False
