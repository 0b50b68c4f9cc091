"""The rclpy floor of a lockstep run (issue 13): riac's loop with nodes that only forward bytes.

The same node names, topics, QoS (:func:`riac_msgs_py.qos.loop_qos`), message type
(sensor_msgs/JointState, published serialized, subscribed ``raw=True``), message sizes and
executor (one ``EventsExecutor`` in this process) as a composed lockstep run, in the same order
each step:

- ``numerical_substructure``: force[i-1] in; desired[i], response[i] and ``/clock`` out;
- ``riac_controller``: desired[i] and measured[i-1] in; command[i] out;
- ``actuator``: command[i] and force[i-1] in; measured[i], piston[i] and applied[i] out;
- ``mr_damper``: piston[i] in; force[i] out;
- ``recorder``: every recorded topic in, nothing written.

A node counts what it has received and, once step i's inputs are all there, publishes the bytes
of messages encoded once: no decoding, no cores, no status, no bag. The rate of this chain is
what rclpy itself allows on this machine; riac's composed lockstep rate over it says how much of
a step is riac's own work.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence

import rclpy
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from riac_msgs_py.cdr import JointStateEncoder, encode_clock
from riac_msgs_py.qos import clock_qos, loop_qos
from riac_msgs_py.status import PACING_NODE, NodeName
from riac_msgs_py.topics import JOINT_NAMES, RECORDED_TOPICS, Topic, carries_effort, floor_names
from riac_ros.run.domain import DomainLease

#: Node -> (input topic -> lag: 0 = the step's own message, -1 = the previous step's), output topics.
TOPOLOGY: dict[str, tuple[dict[Topic, int], tuple[Topic, ...]]] = {
    PACING_NODE.value: ({Topic.FORCE: -1}, (Topic.DESIRED, Topic.RESPONSE)),
    NodeName.RIAC_CONTROLLER.value: ({Topic.DESIRED: 0, Topic.MEASURED: -1}, (Topic.COMMAND,)),
    NodeName.ACTUATOR.value: ({Topic.COMMAND: 0, Topic.FORCE: -1}, (Topic.MEASURED, Topic.PISTON, Topic.APPLIED)),
    NodeName.MR_DAMPER.value: ({Topic.PISTON: 0}, (Topic.FORCE,)),
    NodeName.RECORDER.value: (dict.fromkeys(RECORDED_TOPICS, 0), ()),
}


class ForwardingNode(Node):
    """A node of :data:`TOPOLOGY` that publishes step i's outputs once step i's inputs have come."""

    def __init__(
        self,
        name: str,
        inputs: Mapping[Topic, int],
        outputs: Sequence[Topic],
        steps: int,
        sample_rate: float,
        context: rclpy.Context,
        floors: int = 1,
    ) -> None:
        super().__init__(name, context=context)
        self.steps = steps
        self.next_step = 0
        self.received = dict.fromkeys(inputs, 0)
        self.finished = Future()
        self._lags = dict(inputs)
        qos = loop_qos()
        self._outputs = [
            (self.create_publisher(JointState, topic.value, qos), _message(topic, sample_rate, floors))
            for topic in outputs
        ]
        if name == PACING_NODE.value:  # it publishes the sim time each step (clock.publish, on by default)
            self._outputs.append(
                (self.create_publisher(Clock, Topic.CLOCK.value, clock_qos()), encode_clock(0, sample_rate))
            )
        for topic in inputs:
            self.create_subscription(JointState, topic.value, self._callback(topic), qos, raw=True)

    def _callback(self, topic: Topic) -> Callable[[bytes], None]:
        def callback(_message: bytes) -> None:
            self.received[topic] += 1
            self.advance()
            if self.done and not self.finished.done():
                self.finished.set_result(True)

        return callback

    def advance(self) -> None:
        """Publish every step whose inputs have all come."""
        while self.next_step < self.steps and all(
            count >= self.next_step + 1 + self._lags[topic] for topic, count in self.received.items()
        ):
            for publisher, data in self._outputs:
                publisher.publish(data)
            self.next_step += 1

    @property
    def done(self) -> bool:
        """Every input has come for every step (for the pacing node: the last step's force too)."""
        return all(count >= self.steps for count in self.received.values())


def _message(topic: Topic, sample_rate: float, floors: int) -> bytes:
    """A message of ``topic`` as riac's nodes publish it: ``response`` has one joint per floor."""
    names = floor_names(floors) if topic is Topic.RESPONSE else JOINT_NAMES[topic]
    return JointStateEncoder(names, sample_rate, effort=carries_effort(topic)).encode(0, (0.0,) * len(names))


def rclpy_floor_steps_per_second(steps: int, sample_rate: float, timeout: float = 60.0, floors: int = 1) -> float:
    """Steps per second of :data:`TOPOLOGY` over ``steps`` steps, composed, on a DDS domain of its own.

    ``floors``: the frame's, whose ``response`` message has a joint for each.

    Timed from the first desired to the last force the substructure hears (subscriptions and
    discovery settled before: every node is up and matched first).

    Raises
    ------
    RuntimeError
        If the chain did not finish within ``timeout`` s.
    """
    with DomainLease() as lease:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=lease.domain, signal_handler_options=SignalHandlerOptions.NO)
        executor = EventsExecutor(context=context)
        nodes: list[ForwardingNode] = []
        try:
            for name, (inputs, outputs) in TOPOLOGY.items():
                nodes.append(ForwardingNode(name, inputs, outputs, steps, sample_rate, context, floors))
                executor.add_node(nodes[-1])
            _wait_matched(executor, nodes, timeout)
            pacing = nodes[0]
            started = time.perf_counter()
            pacing.advance()  # desired[0]: its input is the previous step's force
            executor.spin_until_future_complete(pacing.finished, timeout_sec=timeout)
            if not pacing.finished.done():
                raise RuntimeError(f'the rclpy floor did not finish {steps} steps in {timeout:g} s')
            return steps / (time.perf_counter() - started)
        finally:
            executor.shutdown(timeout_sec=1.0)
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown(context=context)


def _wait_matched(executor: Executor, nodes: Sequence[ForwardingNode], timeout: float) -> None:
    """Spin until every publisher has all its subscribers (TOPOLOGY's consumers of its topic)."""
    consumers = [inputs for inputs, _ in TOPOLOGY.values()]
    wanted = {
        topic: sum(topic in inputs for inputs in consumers) for _, outputs in TOPOLOGY.values() for topic in outputs
    }
    deadline = time.perf_counter() + timeout
    while time.perf_counter() < deadline:
        if all(nodes[0].count_subscribers(topic.value) >= count for topic, count in wanted.items()):
            return
        executor.spin_once(timeout_sec=0.05)
    raise RuntimeError(f'the rclpy floor did not connect within {timeout:g} s')
