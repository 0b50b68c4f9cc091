"""A node's loop publishers and subscriptions, over DDS or through a composed run's :class:`LoopBus` (imports rclpy).

The loop topics carry ``sensor_msgs/JointState`` serialized with :func:`riac_msgs_py.qos.loop_qos`.
A :class:`LoopPublisher` always publishes on DDS (for observers and other processes) and, in a
composed run, on the bus too. A :class:`LoopSubscription` takes its topic from the bus when a node
of the bus publishes it, else from DDS; which is decided by :meth:`LoopBus.wire` once every node
of the run is made (a subscriber may be made before its publisher).
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from riac_msgs_py.loop_bus import Callback, LoopBus
from riac_msgs_py.qos import loop_qos


class LoopPublisher:
    """Publish serialized loop messages on ``topic`` (DDS, and the bus if there is one)."""

    def __init__(self, node: Node, topic: str, bus: LoopBus | None) -> None:
        self.publisher = node.create_publisher(JointState, topic, loop_qos())
        #: The resolved topic name.
        self.topic_name: str = self.publisher.topic_name
        self._bus = bus
        if bus is not None:
            bus.offer(self.topic_name)

    def publish(self, data: bytes) -> None:
        """Publish ``data`` (a serialized JointState) on DDS, then hand it to the bus's subscribers."""
        self.publisher.publish(data)
        if self._bus is not None:
            self._bus.publish(self.topic_name, data)


class LoopSubscription:
    """Call ``callback`` with each serialized message of ``topic``, from the bus or from DDS (module docstring)."""

    def __init__(self, node: Node, topic: str, callback: Callback, bus: LoopBus | None) -> None:
        self._node = node
        #: The resolved topic name.
        self.topic_name: str = node.resolve_topic_name(topic)
        self._callback = callback
        self._subscription: Subscription | None = None
        if bus is None:
            self._subscribe_dds()
        else:
            bus.when_wired(lambda: self._connect(bus))

    def _connect(self, bus: LoopBus) -> None:
        if bus.carries(self.topic_name):
            bus.subscribe(self.topic_name, self._callback)
        else:
            self._subscribe_dds()

    def _subscribe_dds(self) -> None:
        self._subscription = self._node.create_subscription(
            JointState, self.topic_name, self._callback, loop_qos(), raw=True
        )

    def get_publisher_count(self) -> int:
        """The publishers of the topic: matched over DDS, or (from the bus) on the ROS graph."""
        if self._subscription is not None:
            return self._subscription.get_publisher_count()
        return self._node.count_publishers(self.topic_name)
