"""The real-time pacer of a run: absolute step deadlines, held late forces, persistent lateness (pure).

The pacing node (:mod:`numerical_substructure.node`) begins step i at the absolute deadline
t0 + i / sample_rate (never "one period after the last step", so that lateness does not
accumulate), and at that deadline commits step i - 1 with force[i - 1] if it has come, else with
the last force that has (the force is held). :class:`DeadlinePacer` is that schedule as a
generator of actions, with the clock injected: :class:`WallClock` in a run, a fake one in tests.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

#: Seconds between starting the pacer and the deadline of step 0.
LEAD_IN = 0.05


class PacingClock(Protocol):
    """The clock a pacer runs on (seconds, monotonic)."""

    def now(self) -> float:
        """The time now."""
        ...

    def sleep_until(self, deadline: float) -> None:
        """Return at ``deadline`` (or as soon after as the host allows)."""
        ...


class WallClock:
    """``time.perf_counter``, with a sleep that spins its last :attr:`SPIN` seconds without holding the GIL.

    The pacer is a thread beside the executor's: a spin in Python would hold the GIL (for
    CPython's switch interval at a time) while the executor's callbacks wait to run the very step
    whose deadline it spins for. Each turn of the spin is a ``time.sleep(0)``, which lets them.
    """

    #: Seconds spun rather than slept before a deadline (``time.sleep`` overshoots).
    SPIN = 2e-4
    #: The shortest sleep worth making (s); a shorter wait is all spun.
    SHORTEST_SLEEP = 1e-4

    def now(self) -> float:
        """``time.perf_counter()``."""
        return time.perf_counter()

    def sleep_until(self, deadline: float) -> None:
        """Sleep most of the way, then spin the last :attr:`SPIN` seconds (yielding the GIL at each turn)."""
        remaining = deadline - time.perf_counter()
        if remaining - self.SPIN > self.SHORTEST_SLEEP:
            time.sleep(remaining - self.SPIN)
        while time.perf_counter() < deadline:
            time.sleep(0)


@dataclass(frozen=True, slots=True)
class Begin:
    """Trial step ``step`` and publish desired[step]."""

    step: int


@dataclass(frozen=True, slots=True)
class Commit:
    """Commit step ``step`` with the force ``f_e`` (N); ``held``: force[step] had not come, ``f_e`` is older."""

    step: int
    f_e: float
    held: bool


@dataclass(frozen=True, slots=True)
class Fault:
    """Stop the run: ``cause`` says why."""

    cause: str


#: What the pacer asks of the node at a deadline.
Action = Begin | Commit | Fault


class DeadlinePacer:
    """Pace ``steps`` steps at ``sample_rate`` Hz against absolute deadlines.

    Parameters
    ----------
    sample_rate : float
        Steps per second (Hz).
    steps : int
        Steps in the run.
    late_fault_steps : int
        This many consecutive steps committed with a held force are a fault (persistent lateness).
    clock : PacingClock, optional
        The clock; default :class:`WallClock`.

    Notes
    -----
    At the deadline of step i (i >= 1) the pacer commits step i - 1, then begins step i; after
    the deadline of step ``steps`` it commits the last step. A step whose deadline passed by more
    than a period before the pacer got to it is a deadline miss. A commit whose force had not
    come (the latest force is of an earlier step) is a late step, and ``late_fault_steps`` of them
    in a row end the run with a :class:`Fault` instead of the commit; the last step's commit,
    after which the run ends anyway, is neither counted nor faulted. Forces come from another
    thread through :meth:`force_arrived`.
    """

    def __init__(self, sample_rate: float, steps: int, late_fault_steps: int, clock: PacingClock | None = None) -> None:
        self.period = 1.0 / sample_rate
        self.steps = steps
        self.late_fault_steps = late_fault_steps
        self.clock: PacingClock = WallClock() if clock is None else clock
        self.deadline_misses = 0
        self.late_steps = 0
        self._consecutive_late = 0
        self._latest_force = (-1, 0.0)
        self._lock = threading.Lock()

    def force_arrived(self, step: int, f_e: float) -> None:
        """force[step] = ``f_e`` (N) came (any thread); an older force than the latest is ignored."""
        with self._lock:
            if step > self._latest_force[0]:
                self._latest_force = (step, f_e)

    def latest_force(self) -> tuple[int, float]:
        """(step, f_e) of the latest force that came; (-1, 0.0) before the first."""
        with self._lock:
            return self._latest_force

    def actions(self) -> Iterator[Action]:
        """Sleep to each deadline and say what to do there; see the class Notes.

        The caller stops iterating on a fault of its own; after a :class:`Fault` the iteration ends.
        """
        clock = self.clock
        period = self.period
        start = clock.now() + LEAD_IN
        for step in range(self.steps):
            deadline = start + step * period
            clock.sleep_until(deadline)
            if clock.now() - deadline > period:
                self.deadline_misses += 1
            if step > 0:
                force_step, f_e = self.latest_force()
                held = force_step < step - 1
                if held:
                    self.late_steps += 1
                    self._consecutive_late += 1
                    if self._consecutive_late >= self.late_fault_steps:
                        yield Fault(
                            f'persistent lateness: no force for {self._consecutive_late} steps up to step {step - 1}'
                        )
                        return
                else:
                    self._consecutive_late = 0
                yield Commit(step - 1, f_e, held)
            yield Begin(step)
        clock.sleep_until(start + self.steps * period)
        force_step, f_e = self.latest_force()
        yield Commit(self.steps - 1, f_e, force_step < self.steps - 1)
