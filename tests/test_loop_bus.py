"""The composed run's loop by direct calls (:mod:`riac_msgs_py.loop_bus`): order, turns, threads, failures.

The executor is a fake here: its tasks are kept and run when the test says, so what runs when is
seen exactly. A composed run over the bus is checked against the offline engine, and its topics
against a DDS observer, in ``tests/test_ros_run.py``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import pytest

from riac_msgs_py.loop_bus import TURN, LoopBus


class Tasks:
    """An executor's ``create_task``: the callables queued, run by :meth:`run_all` (any thread may queue)."""

    def __init__(self) -> None:
        self.queued: list[Callable[[], None]] = []
        self.lock = threading.Lock()

    def create_task(self, callback: Callable[[], None]) -> object:
        with self.lock:
            self.queued.append(callback)
        return None

    def run_all(self) -> int:
        """Run the queued tasks (and those they queue) in this thread; how many ran."""
        ran = 0
        while self.queued:
            with self.lock:
                task = self.queued.pop(0)
            task()
            ran += 1
        return ran


def wired_bus(*topics: str) -> tuple[LoopBus, Tasks]:
    bus = LoopBus()
    for topic in topics:
        bus.offer(topic)
    tasks = Tasks()
    bus.attach(tasks)
    return bus, tasks


def test_a_publish_is_delivered_by_the_executor_not_within_the_call() -> None:
    bus, tasks = wired_bus('/a')
    got: list[bytes] = []
    bus.subscribe('/a', got.append)
    bus.publish('/a', b'one')
    assert got == []  # the publisher's callback ends first, as over DDS
    assert tasks.run_all() == 1
    assert got == [b'one']


def test_messages_reach_every_subscriber_in_publication_order_across_a_chain() -> None:
    # desired -> controller -> command -> actuator -> measured: what a callback publishes comes after
    # what was queued before it, and the whole chain is delivered in one task.
    bus, tasks = wired_bus('/desired', '/command', '/measured')
    seen: list[tuple[str, bytes]] = []

    def controller(data: bytes) -> None:
        seen.append(('controller', data))
        bus.publish('/command', b'c' + data[1:])

    def actuator(data: bytes) -> None:
        seen.append(('actuator', data))
        bus.publish('/measured', b'm' + data[1:])

    bus.subscribe('/desired', controller)
    bus.subscribe('/desired', lambda data: seen.append(('recorder', data)))
    bus.subscribe('/command', actuator)
    bus.subscribe('/measured', lambda data: seen.append(('controller', data)))
    bus.publish('/desired', b'd0')
    bus.publish('/desired', b'd1')
    assert tasks.run_all() == 1
    assert seen == [
        ('controller', b'd0'),
        ('recorder', b'd0'),
        ('controller', b'd1'),
        ('recorder', b'd1'),
        ('actuator', b'c0'),
        ('actuator', b'c1'),
        ('controller', b'm0'),
        ('controller', b'm1'),
    ]


def test_a_long_chain_is_handed_back_to_the_executor_every_turn() -> None:
    # A lockstep run would otherwise run whole in one task: no timer, status or stop signal between steps.
    bus, tasks = wired_bus('/loop')
    count = [0]

    def step(data: bytes) -> None:
        count[0] += 1
        if count[0] < 5 * TURN:
            bus.publish('/loop', data)

    bus.subscribe('/loop', step)
    bus.publish('/loop', b'x')
    turns = 0
    while tasks.queued:
        with tasks.lock:
            task = tasks.queued.pop(0)
        before = count[0]
        task()
        assert count[0] - before <= TURN
        turns += 1
    assert count[0] == 5 * TURN
    assert turns == 5


def test_a_publish_from_another_thread_is_delivered_in_the_executors_thread() -> None:
    bus, tasks = wired_bus('/desired')
    threads: list[int] = []
    bus.subscribe('/desired', lambda _data: threads.append(threading.get_ident()))
    pacer = threading.Thread(target=lambda: [bus.publish('/desired', b'x') for _ in range(100)])
    pacer.start()
    pacer.join()
    assert threads == []
    tasks.run_all()
    assert threads == [threading.get_ident()] * 100


def test_a_topic_without_subscribers_costs_no_task() -> None:
    bus, tasks = wired_bus('/applied')
    bus.publish('/applied', b'x')
    assert tasks.queued == []


def test_a_failing_callback_raises_in_the_executor_and_the_bus_still_delivers_afterwards() -> None:
    bus, tasks = wired_bus('/force')
    got: list[bytes] = []

    def callback(data: bytes) -> None:
        if data == b'bad':
            raise ValueError('unreadable')
        got.append(data)

    bus.subscribe('/force', callback)
    bus.publish('/force', b'bad')
    bus.publish('/force', b'queued behind it')
    with pytest.raises(ValueError, match='unreadable'):
        tasks.run_all()
    bus.publish('/force', b'later')
    tasks.run_all()
    assert got == [b'queued behind it', b'later']


def test_a_publish_before_attach_is_refused_clearly() -> None:
    bus = LoopBus()
    bus.offer('/a')
    bus.subscribe('/a', lambda _data: None)
    with pytest.raises(RuntimeError, match='before attach'):
        bus.publish('/a', b'x')


def test_wire_connects_subscriptions_made_before_their_publisher() -> None:
    # The recorder is made first; its subscriptions learn at wire() which topics the bus carries.
    bus = LoopBus()
    carried: dict[str, bool] = {}
    for topic in ('/desired', '/relay/command'):
        bus.when_wired(lambda topic=topic: carried.__setitem__(topic, bus.carries(topic)))
    bus.offer('/desired')
    assert carried == {}
    bus.wire()
    assert carried == {'/desired': True, '/relay/command': False}
    bus.wire()  # once only
    assert len(carried) == 2
