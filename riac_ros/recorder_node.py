"""The recorder node: every loop topic and ``status`` into a rosbag2 MCAP bag, and a summary.

It subscribes to the serialized messages (``raw=True``) and writes those bytes unchanged, so the
bag holds exactly what went over the wire; beside the loop topics it records ``applied`` (each
command the actuator or bridge applied, the safe-stop ramp included). Once the pacing node has
reported the run done and every loop topic has reached that many messages, or once the run has
faulted, it closes the bag when every node of ``bag.wait_for`` has sent its final status (so a
safe-stop ramp and the final counters are recorded) or when nothing has arrived for
``bag.drain_timeout`` s (a dead node never says); or on SIGINT/SIGTERM: in every case the bag is
readable and holds everything received until then.

The recorder is a participant of the run: a write error (a full file system, ENOSPC) is its fault,
reported on ``status`` like any other, so that every node ramps down; it never escapes a callback
(a composed run's process lives on). The bag is crash-safe (:class:`riac_msgs_py.bag.BagWriter`,
which writes in a process of its own, so that neither a slow disk nor the MCAP encoding holds a
composed run's executor or its GIL): its metadata is kept current and its data flushed every
:data:`riac_msgs_py.bag.FLUSH_PERIOD` s; a killed recorder's writing process finishes the bag with
everything it was sent (all but the last :data:`riac_msgs_py.bag.BATCH_PERIOD` s).
Each topic's offered QoS is stored as rosbag2 stores it, so ``ros2 bag play`` replays with riac's.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.qos import LivelinessPolicy, QoSProfile
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from riac_msgs_py.bag import FLUSH_PERIOD, SAMPLE_RATE_KEY, BagWriter
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.messages import status_values
from riac_msgs_py.node_support import ACK_TIMEOUT, RiacNode, run_node
from riac_msgs_py.parameters import Param, Schema, Sourced
from riac_msgs_py.qos import loop_qos, status_qos
from riac_msgs_py.status import COUNT_PREFIX, TRUE, NodeName, StatusKey, StatusText, run_of
from riac_msgs_py.topics import LOOP_TOPICS, MESSAGE_TYPES, Topic

#: Seconds without a message, once every awaited node has ended, after which a faulted run's bag is closed.
SETTLE = 0.2
#: Seconds between two ticks of the drain timer.
DRAIN_TICK = 0.05
#: A tick this late means the recorder itself was not running (a loaded machine): the time it was
#: away is not silence of the others, whose messages may be waiting, unread, in its queues.
STARVED = 10 * DRAIN_TICK

#: The duration rmw reports for "no limit" (RMW_DURATION_INFINITE), as rosbag2 stores it.
INFINITE = QosTime(9223372036, 854775807)


def _qos_time(duration: Duration) -> QosTime:
    """A QoS duration as rosbag2 stores it; rclpy's 0 (the rmw default: no limit) is stored as infinite."""
    nanoseconds = duration.nanoseconds
    return INFINITE if nanoseconds == 0 else QosTime(*divmod(nanoseconds, 1_000_000_000))


def bag_qos(profile: QoSProfile) -> Qos:
    """``profile`` as an offered QoS profile of a rosbag2 bag (what ``ros2 bag play`` offers on replay).

    The rmw defaults are stored as DDS resolves them (infinite durations, automatic liveliness),
    as rosbag2's recorder stores what it reads from the publishers' endpoint info.
    """
    liveliness = profile.liveliness
    return Qos(
        history=QosHistory[profile.history.name],
        depth=profile.depth,
        reliability=QosReliability[profile.reliability.name],
        durability=QosDurability[profile.durability.name],
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness.AUTOMATIC
        if liveliness is LivelinessPolicy.SYSTEM_DEFAULT
        else QosLiveliness[liveliness.name],
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


RECORDER_SCHEMA = Schema(
    NodeName.RECORDER.value,
    (
        Param('sample_rate', 'double', 1024.0, 'step rate of the run, Hz', low=1.0),
        Param('bag.path', 'string', 'riac_bag', 'directory of the new bag (must not exist)'),
        Param(
            'bag.drain_timeout',
            'double',
            2.0,
            'at the end or after a fault: seconds without any message after which the bag is closed',
            low=0.0,
        ),
        Param(
            'bag.expect',
            'string_array',
            (),
            'topics that must have a matched publisher before the recorder reports ready on status (a pacing node '
            'with recorder in start.wait_for_ready waits for it, so no publisher can come and go unheard); empty: '
            "the loop topics of the run up in this namespace, the bridge's (no piston) or the simulated actuator's",
            choices=tuple(topic.value for topic in (*LOOP_TOPICS, Topic.APPLIED)),
            min_length=0,
        ),
        Param(
            'bag.wait_for',
            'string_array',
            (),
            'at the end or after a fault: nodes of this namespace whose final status closes the bag (riac run sets '
            "the run's nodes); empty: every node heard on status, under whatever name it runs",
            min_length=0,
        ),
    ),
)


class RecorderNode(RiacNode):
    """Record a run; see the module docstring."""

    def __init__(
        self, params_files: Sequence[str], cli_args: Sequence[str] | None = None, *, bus: LoopBus | None = None
    ) -> None:
        super().__init__(NodeName.RECORDER, RECORDER_SCHEMA, params_files, cli_args, bus)
        self.path = Path(self.values['bag.path'])
        self.loop_names = {topic: self.resolve_topic_name(topic.value) for topic in LOOP_TOPICS}
        self.status_name = self.resolve_topic_name(Topic.STATUS.value)
        self.applied_name = self.resolve_topic_name(Topic.APPLIED.value)
        topics = {name: MESSAGE_TYPES[topic] for topic, name in self.loop_names.items()}
        topics[self.applied_name] = MESSAGE_TYPES[Topic.APPLIED]
        topics[self.status_name] = MESSAGE_TYPES[Topic.STATUS]
        qos = loop_qos()
        offered = {name: [bag_qos(qos)] for name in topics}
        offered[self.status_name] = [bag_qos(status_qos())]
        try:
            self.writer = BagWriter(self.path, topics, {SAMPLE_RATE_KEY: repr(self.sample_rate)}, qos=offered)
        except OSError as exc:  # before any message: a bag that cannot be made is a bad bag.path
            path = self.sourced(['bag.path'])['bag.path']
            raise ParameterError(
                path.source if isinstance(path, Sourced) else 'the command line or the default',
                self.get_name(),
                'bag.path',
                str(self.path),
                'a new directory that can be made',
                exc.strerror or str(exc),
            ) from None
        self.faults: list[str] = []
        self.write_error: OSError | None = None
        self._closing = False
        self._last_message = self._last_tick = time.monotonic()
        self._ended: set[str] = set()
        self._by_name = {
            name: self.create_loop_subscription(name, self._writer_callback(name))
            for name in (*self.loop_names.values(), self.applied_name)
        }
        self._status_recording = self.create_subscription(
            DiagnosticArray, self.status_name, self._writer_callback(self.status_name), status_qos(), raw=True
        )
        self._heard: set[str] = set()
        self._expected_names = self.expected_topics()
        self._ready = False
        self._drain_timer = self.create_timer(DRAIN_TICK, self.drain_tick)
        self._ready_timer = self.create_timer(0.02, self.ready_callback)
        self._writer_check_timer = self.create_timer(FLUSH_PERIOD, self.writer_check_callback)
        self.get_logger().info(f'recording to {self.path}')

    def expected_topics(self) -> frozenset[str]:
        """The topics of ``bag.expect``, or (empty) the loop topics of the kind of run up in this namespace."""
        topics = self.values['bag.expect']
        if not topics:
            topics = [topic.value for topic in run_of(self.nodes_up()).topics]
        return frozenset(self.resolve_topic_name(topic) for topic in topics)

    def ready_callback(self) -> None:
        """Report ``ready`` once every expected topic (:meth:`expected_topics`) has a matched publisher."""
        if self._ready:
            return
        self._expected_names = self.expected_topics()
        if all(self._by_name[name].get_publisher_count() > 0 for name in self._expected_names):
            self._ready = True
            self._ready_timer.cancel()
            self.publish_status('ok', StatusText.READY)

    def _writer_callback(self, name: str) -> Any:
        writer = self.writer

        def callback(data: bytes) -> None:
            if self.write_error is not None:
                return
            try:
                writer.write(name, time.time_ns(), data)
            except OSError as exc:
                self.bag_failed(exc)
                return
            self._last_message = time.monotonic()
            if self.run_length is not None:
                self.finish_when_complete()

        return callback

    def writer_check_callback(self) -> None:
        """Fault as soon as the bag's writing process has failed, even if no message comes to tell."""
        error = self.writer.error
        if error is not None and self.write_error is None:
            self.bag_failed(error)

    def bag_failed(self, exc: OSError) -> None:
        """A write to the bag failed: stop writing, and fault the run (every node ramps down)."""
        self.write_error = exc
        self.raise_fault(f'bag write failed: {exc}')

    def status_callback(self, message: DiagnosticArray) -> None:
        """Beside the base's handling: note which nodes have ended (after a fault, the bag closes when all have)."""
        super().status_callback(message)
        self._heard.add(message.status[0].name)
        if status_values(message).get(StatusKey.ENDED) == TRUE:
            self._ended.add(message.status[0].name)
            self.drain_callback()

    def finish_when_complete(self) -> None:
        """Close once every loop topic that has a publisher (or carried messages) has the whole run.

        A publisher in another process may be matched late: its first messages then come from its
        transient-local history after the pacing node has said the run is done. The bag is then
        closed as after a fault (:meth:`drain_callback`), so that the nodes' final status is in it.
        """
        if self.run_length is None or self._closing:
            return
        names = self.loop_names.values()
        expected = [
            name
            for name in names
            if name in self._expected_names or self.writer.counts[name] or self.count_publishers(name)
        ]
        if all(self.writer.counts[name] >= self.run_length for name in expected):
            self._closing = True
            self.drain_callback()

    def short_topics(self) -> dict[str, int]:
        """The loop topics recorded so far with fewer messages than the run's steps (name: count)."""
        counts = self.writer.counts
        return {name: counts[name] for name in self.loop_names.values() if counts[name] < (self.run_length or 0)}

    def on_fault(self, cause: str) -> None:
        """Keep recording until the nodes have ended (a safe-stop ramp is recorded to its end)."""
        self.faults.append(cause)
        self._closing = True
        self.drain_callback()

    def drain_tick(self) -> None:
        """The drain timer: :meth:`drain_callback`; time this process was not running is not silence."""
        now = time.monotonic()
        if now - self._last_tick > STARVED:
            self._last_message = now
        self._last_tick = now
        self.drain_callback()

    def drain_callback(self) -> None:
        """Once closing: finish when nothing came for the drain time, or for a moment once all awaited nodes ended.

        The moment (:data:`SETTLE` s, at most the drain time) lets the messages still queued to this
        subscriber (it may lag the loop by hundreds of steps) reach the bag.
        """
        if not self._closing and self.run_length is None:
            return
        silent = time.monotonic() - self._last_message
        drain = self.values['bag.drain_timeout']
        if not self._closing:
            # Done, and a topic short of the run: matched after its first messages had left the
            # publisher's history, or a message lost on the way that its writer has not resent yet
            # (it does while it lives, for up to ACK_TIMEOUT s after the run). Once nothing comes for
            # the drain time, and for ACK_TIMEOUT more while a short topic's writer is still there,
            # nothing more will.
            short = self.short_topics()
            writers_left = any(self.count_publishers(name) for name in short)
            if silent >= drain + (ACK_TIMEOUT if writers_left else 0.0):
                self.get_logger().warning(f'closing a bag short of the {self.run_length} steps: {short}')
                self.finish()
            return
        awaited = set(self.values['bag.wait_for']) or self._heard - {self.get_name()}
        all_ended = awaited <= self._ended
        if silent >= drain or (all_ended and silent >= min(SETTLE, drain)):
            self.finish()

    def counters(self) -> dict[str, object]:
        """Status: the messages recorded per topic."""
        values = super().counters()
        values.update({COUNT_PREFIX + name: count for name, count in self.writer.counts.items()})
        return values

    def close(self) -> None:
        """Close the bag and write ``summary.json`` beside its data (a bag that failed is left as it is)."""
        try:
            self.writer.close()
        except OSError as exc:
            self.get_logger().error(f'{self.path}: could not finish the bag ({exc}); riac report recovers it')
            return
        loop_counts = [self.writer.counts[name] for name in self.loop_names.values() if self.writer.counts[name]]
        summary = {
            'bag': str(self.path),
            'counts': self.writer.counts,
            'run_length': self.run_length,
            'faults': self.faults,
            'complete': self.run_length is not None and all(count >= self.run_length for count in loop_counts),
        }
        try:
            (self.path / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
        except OSError as exc:
            self.get_logger().error(f'{self.path}: could not write summary.json ({exc})')


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros recorder --ros-args --params-file FILE``."""
    return run_node(RecorderNode, args)
