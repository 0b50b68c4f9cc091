"""The loop of a composed run by direct calls: one thread, publication order, topics for observers (issue 13).

In a composed run (``riac run`` without ``--processes``) every node of the loop is in one process.
Passing each step's messages through DDS there costs more than the cores' own work (a publish, a
delivery and an executor turn per hop). As ros2_control runs its controllers, the nodes of a
composed run instead hand their loop messages to one another through a :class:`LoopBus`: a
publish on a loop topic queues the serialized bytes, and the bus calls each in-process
subscriber's callback with them, in publication order, in the executor's thread. The same bytes
still go out on the DDS topic, for the observers outside the loop (``ros2 topic echo``,
``ros2 bag record``, a node in another process), and a subscriber whose topic no node of the bus
publishes (a relay of the fault campaign, a node in another process) gets it from DDS.

The nodes are the same nodes, whose callbacks take the same bytes: a run gives the same numbers
over the bus as over DDS (``tests/test_ros_run.py``).

The bus keeps the executor in charge. A message is delivered by a task of the executor (in its
thread, whichever thread published: the real-time pacer, the bridge's safe-stop ramp), never
within the publish, so a node's callback ends before another's begins and no callback runs in two
threads at once. One task delivers the messages queued, those its callbacks publish included, up
to :data:`TURN` of them, then hands the rest to a new task, so that timers (watchdogs, the
stop-signal poll, the recorder's flushes) and ``status`` are served between steps as they are
between DDS deliveries.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Protocol

#: Deliveries the bus makes in one turn of the executor (a lockstep step of the loop is about ten).
TURN = 64

#: A loop topic's subscriber callback: the serialized message.
Callback = Callable[[bytes], None]


class TaskRunner(Protocol):
    """What the bus needs of the executor: run a callable in its thread (``Executor.create_task``)."""

    def create_task(self, callback: Callable[[], None]) -> object:
        """Queue ``callback`` to run in the executor's thread."""
        ...


class LoopBus:
    """Deliver the loop topics of the nodes of one process by direct calls; see the module docstring.

    Nodes :meth:`offer` the topics they publish and :meth:`subscribe` to topics; :meth:`carries`
    tells a subscriber whether to take a topic from the bus (some node offers it) or from DDS.
    :meth:`attach` names the executor before the run spins.
    """

    def __init__(self) -> None:
        self._offered: set[str] = set()
        self._wiring: list[Callable[[], None]] = []
        self._callbacks: dict[str, list[Callback]] = {}
        self._queue: deque[tuple[list[Callback], bytes]] = deque()
        self._lock = threading.Lock()
        self._busy = False
        self._executor: TaskRunner | None = None

    def offer(self, topic: str) -> None:
        """A node of the bus publishes ``topic`` (a resolved name)."""
        self._offered.add(topic)

    def carries(self, topic: str) -> bool:
        """True if a node of the bus publishes ``topic``."""
        return topic in self._offered

    def subscribe(self, topic: str, callback: Callback) -> None:
        """Call ``callback`` with each message published on ``topic`` through the bus."""
        self._callbacks.setdefault(topic, []).append(callback)

    def when_wired(self, connect: Callable[[], None]) -> None:
        """Call ``connect`` in :meth:`wire`, once every node has offered its topics."""
        self._wiring.append(connect)

    def wire(self) -> None:
        """Every node is made: connect the subscriptions waiting for it (to the bus or to DDS)."""
        wiring, self._wiring = self._wiring, []
        for connect in wiring:
            connect()

    def attach(self, executor: TaskRunner) -> None:
        """Deliver in the thread that spins ``executor``, as its tasks."""
        self._executor = executor

    def publish(self, topic: str, data: bytes) -> None:
        """Queue ``data`` for ``topic``'s subscribers (any thread); the executor's thread delivers it.

        Never delivered within the call: the publishing node's callback ends before any other
        node's begins, as over DDS.
        """
        callbacks = self._callbacks.get(topic)
        if not callbacks:
            return
        with self._lock:
            self._queue.append((callbacks, data))
            if self._busy:  # a delivery under way (or handed to the executor) takes it
                return
            self._busy = True
        self._hand_over()

    def _hand_over(self) -> None:
        executor = self._executor
        if executor is None:
            with self._lock:
                self._busy = False
            raise RuntimeError('LoopBus.publish before attach(): no executor to deliver in')
        executor.create_task(self._deliver)

    def _deliver(self) -> None:
        """Deliver up to :data:`TURN` queued messages (those queued meanwhile included); hand the rest over."""
        queue = self._queue
        lock = self._lock
        left = TURN
        try:
            while True:
                with lock:
                    if not queue:
                        self._busy = False
                        return
                    if not left:
                        break
                    callbacks, data = queue.popleft()
                for callback in callbacks:
                    callback(data)
                left -= 1
        except BaseException:
            with lock:
                self._busy = False
            raise
        self._hand_over()
