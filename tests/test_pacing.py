"""The real-time pacer (numerical_substructure.pacing) on a fake clock, without rclpy."""

from __future__ import annotations

from collections.abc import Container, Mapping

import pytest

from numerical_substructure.pacing import (
    LEAD_IN,
    Action,
    Begin,
    Commit,
    DeadlinePacer,
    Fault,
    WallClock,
)

RATE = 1024.0
PERIOD = 1.0 / RATE
T0 = 100.0


class FakeClock:
    """A clock that jumps to each deadline, late by ``overshoot[n]`` s on the n-th sleep."""

    def __init__(self, overshoot: Mapping[int, float] | None = None) -> None:
        self.time = T0
        self.overshoot = dict(overshoot or {})
        self.deadlines: list[float] = []

    def now(self) -> float:
        return self.time

    def sleep_until(self, deadline: float) -> None:
        self.time = max(self.time, deadline) + self.overshoot.get(len(self.deadlines), 0.0)
        self.deadlines.append(deadline)


def f_e(step: int) -> float:
    """The force of step ``step`` (N)."""
    return 1000.0 + step


def run(pacer: DeadlinePacer, late: Container[int] = ()) -> list[Action]:
    """Take the pacer's actions; the force of each begun step comes before the next deadline unless it is late."""
    actions: list[Action] = []
    for action in pacer.actions():
        actions.append(action)
        if isinstance(action, Begin) and action.step not in late:
            pacer.force_arrived(action.step, f_e(action.step))
    return actions


def on_time(steps: int) -> list[Action]:
    """Begin 0, then at every deadline commit the last step with its own force and begin the next."""
    actions: list[Action] = []
    for step in range(steps):
        actions.append(Begin(step))
        actions.append(Commit(step, f_e(step), held=False))
    return actions


def pacer(steps: int = 10, late_fault_steps: int = 3, clock: FakeClock | None = None) -> DeadlinePacer:
    return DeadlinePacer(RATE, steps, late_fault_steps, FakeClock() if clock is None else clock)


def test_on_time_no_misses_and_the_commit_order() -> None:
    clock = FakeClock()
    paced = pacer(clock=clock)
    assert run(paced) == on_time(10)
    assert (paced.deadline_misses, paced.late_steps) == (0, 0)


def test_deadlines_are_absolute() -> None:
    # Late wake-ups (under a period) do not shift the later deadlines: t0 + lead-in + i / fs.
    clock = FakeClock({2: 0.9 * PERIOD, 5: 0.5 * PERIOD})
    paced = pacer(clock=clock)
    run(paced)
    assert clock.deadlines == [T0 + LEAD_IN + i * PERIOD for i in range(11)]
    assert paced.deadline_misses == 0


@pytest.mark.parametrize(('overshoot', 'misses'), [(0.5 * PERIOD, 0), (1.5 * PERIOD, 1), (2.5 * PERIOD, 2)])
def test_a_deadline_missed_by_more_than_a_period_is_counted(overshoot: float, misses: int) -> None:
    # A stall of 2.5 periods at step 4 makes step 4 late by 2.5 periods and step 5 by 1.5: two misses.
    paced = pacer(clock=FakeClock({4: overshoot}))
    assert run(paced) == on_time(10)
    assert paced.deadline_misses == misses


def test_a_late_step_is_counted_and_its_force_held() -> None:
    paced = pacer()
    actions = run(paced, late={3})
    expected = on_time(10)
    expected[expected.index(Commit(3, f_e(3), held=False))] = Commit(3, f_e(2), held=True)
    assert actions == expected
    assert (paced.late_steps, paced.deadline_misses) == (1, 0)


def test_a_late_force_that_comes_is_used_from_the_next_commit() -> None:
    paced = pacer()
    actions: list[Action] = []
    for action in paced.actions():
        actions.append(action)
        if action == Begin(3):
            continue  # force[3] comes only after the deadline of step 4
        if isinstance(action, Begin):
            paced.force_arrived(action.step, f_e(action.step))
        if action == Commit(3, f_e(2), held=True):
            paced.force_arrived(3, f_e(3))
    assert Commit(4, f_e(4), held=False) in actions
    assert paced.late_steps == 1


@pytest.mark.parametrize('late_fault_steps', [1, 3, 5])
def test_consecutive_late_steps_fault_with_the_cause(late_fault_steps: int) -> None:
    # No force after step 4: steps 5, 6, ... are committed with force[4] until the fault.
    paced = pacer(steps=20, late_fault_steps=late_fault_steps)
    actions = run(paced, late=range(5, 20))
    last_late = 4 + late_fault_steps
    cause = f'persistent lateness: no force for {late_fault_steps} steps up to step {last_late}'
    held = [Commit(step, f_e(4), held=True) for step in range(5, last_late)]
    assert actions == [*on_time(5), Begin(5), *[a for c in held for a in (c, Begin(c.step + 1))], Fault(cause)]
    assert paced.late_steps == late_fault_steps


def test_late_steps_that_are_not_consecutive_do_not_fault() -> None:
    paced = pacer(steps=20, late_fault_steps=2)
    actions = run(paced, late=range(1, 20, 2))
    assert not any(isinstance(action, Fault) for action in actions)
    assert paced.late_steps == 9  # steps 1, 3, ..., 17; the last step's commit is not counted


def test_the_last_commit_holds_without_counting_or_faulting() -> None:
    paced = pacer(steps=4, late_fault_steps=1)
    actions = run(paced, late={3})
    assert actions == [*on_time(3), Begin(3), Commit(3, f_e(2), held=True)]
    assert paced.late_steps == 0


def test_an_older_force_does_not_replace_a_newer_one() -> None:
    paced = pacer()
    assert paced.latest_force() == (-1, 0.0)
    paced.force_arrived(5, f_e(5))
    paced.force_arrived(3, f_e(3))
    assert paced.latest_force() == (5, f_e(5))


def test_the_caller_may_stop_at_any_action() -> None:
    # The node stops iterating on a fault of its own (e.g. a non-finite desired): nothing further happens.
    paced = pacer()
    taken: list[Action] = []
    for action in paced.actions():
        taken.append(action)
        if action == Begin(2):
            break
        if isinstance(action, Begin):
            paced.force_arrived(action.step, f_e(action.step))
    assert taken == [*on_time(2), Begin(2)]


def test_wall_clock_returns_at_or_after_the_deadline() -> None:
    clock = WallClock()
    for wait in (0.0, 1e-4, 2e-3):
        deadline = clock.now() + wait
        clock.sleep_until(deadline)
        assert clock.now() >= deadline
