"""Joining a node's inputs by step index, and step-latency statistics (pure: no rclpy).

:class:`StepInputs` is the lockstep join behind "the ROS run equals the offline run bit for
bit" (DESIGN.md "Timing modes"): a step runs on the inputs of exactly the steps it needs,
whatever order the topics arrive in across processes. In real-time mode it hands out what has
come, counts what has not, and holds the last value. :class:`LatencyStats` keeps step latencies
in a preallocated ring buffer for the ``status`` percentiles.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from riac_msgs_py.status import LATENCY_KEYS

#: Values of one input of one step (positions, velocities, efforts as the node extracts them).
Values = tuple[float, ...]


class LatencyStats:
    """Step latencies (s), kept in a preallocated ring buffer; percentiles in microseconds.

    Parameters
    ----------
    capacity : int, optional
        How many latencies are kept; past it, the oldest are overwritten.
    """

    def __init__(self, capacity: int = 1 << 17) -> None:
        self._samples = [0.0] * capacity
        self._count = 0

    def add(self, seconds: float) -> None:
        """Record one latency (the oldest are overwritten past the capacity)."""
        self._samples[self._count % len(self._samples)] = seconds
        self._count += 1

    def percentiles_us(self, last: int | None = None) -> dict[str, float]:
        """p50, p90, p99 and max of the kept latencies, in microseconds (NaN without samples).

        Parameters
        ----------
        last : int, optional
            Only the newest ``last`` latencies (a status period's: sorting them all, up to the
            capacity, every period would stall the node's executor for milliseconds).

        Notes
        -----
        Nearest rank: percentile q of n sorted samples is the one at index
        ``int(q (n - 1) + 0.5)`` (``numpy.percentile(..., method='nearest')`` except at exact
        halves, which this rounds up).
        """
        capacity = len(self._samples)
        n = min(self._count, capacity, capacity if last is None else last)
        if n == 0:
            return {key.value: math.nan for key in LATENCY_KEYS}
        end = self._count % capacity  # the next write's index: the newest n end there (wrapping round)
        ordered = sorted(self._samples[max(0, end - n) : end] + self._samples[capacity - max(0, n - end) : capacity])

        def at(q: float) -> float:
            return 1e6 * ordered[min(n - 1, int(q * (n - 1) + 0.5))]

        values = (at(0.5), at(0.9), at(0.99), 1e6 * ordered[-1])
        return {key.value: value for key, value in zip(LATENCY_KEYS, values, strict=True)}


class StepInputs:
    """Join the inputs of a node's steps by step index.

    Step ``n`` of the node needs input ``name`` of step ``n + offsets[name]``; an input of a step
    before 0 takes its ``initial`` value. In lockstep mode a step runs when all its inputs are
    there; in real-time mode the trigger input runs the step and the other inputs are the
    latest received (a missing one is counted as late and its last value held).

    Parameters
    ----------
    trigger : str
        The input whose arrival runs a step (offset 0 unless ``offsets`` says otherwise).
    offsets : mapping of str to int
        Per input, the offset of the step it comes from (e.g. ``measured: -1``: step n uses
        measured[n - 1]).
    initial : mapping of str to tuple of float
        Per input with a negative offset, its value before step 0.
    """

    def __init__(self, trigger: str, offsets: Mapping[str, int], initial: Mapping[str, Values]) -> None:
        self.trigger = trigger
        self.offsets = dict(offsets)
        self.offsets.setdefault(trigger, 0)
        self._initial = dict(initial)
        self._pending: dict[str, dict[int, Values]] = {name: {} for name in self.offsets}
        # (name, offset, pending) of every input, looked up once rather than at every step.
        self._joins = [(name, offset, self._pending[name]) for name, offset in self.offsets.items()]
        self._latest: dict[str, tuple[int, Values]] = {name: (-1, self._initial.get(name, ())) for name in self.offsets}
        self.next_step = 0
        self.late_inputs = 0

    def put(self, name: str, step: int, value: Values) -> None:
        """Input ``name`` of ``step`` arrived."""
        self._pending[name][step] = value
        if step > self._latest[name][0]:
            self._latest[name] = (step, value)

    def pending(self, name: str) -> int:
        """How many values of input ``name`` are kept, waiting for their step."""
        return len(self._pending[name])

    def lockstep_ready(self) -> bool:
        """Are all inputs of the next step there?"""
        step = self.next_step
        for _name, offset, pending in self._joins:
            wanted = step + offset
            if wanted >= 0 and wanted not in pending:
                return False
        return True

    def take_lockstep(self) -> dict[str, Values]:
        """The inputs of the next step (call when :meth:`lockstep_ready`); advances the step."""
        step = self.next_step
        out: dict[str, Values] = {}
        for name, offset, pending in self._joins:
            wanted = step + offset
            out[name] = self._initial[name] if wanted < 0 else pending.pop(wanted)
        self.next_step = step + 1
        return out

    def take_realtime(self, step: int) -> dict[str, Values]:
        """Inputs for ``step`` as they stand: the trigger's own, the latest of the others.

        A missing input counts in :attr:`late_inputs` and its latest value is held; values of
        its step and earlier are dropped.
        """
        out: dict[str, Values] = {}
        for name, offset, pending in self._joins:
            wanted = step + offset
            if wanted < 0:
                out[name] = self._initial[name]
            elif wanted in pending:
                out[name] = pending[wanted]
            else:
                self.late_inputs += 1
                out[name] = self._latest[name][1]
            for old in [s for s in pending if s <= wanted]:
                del pending[old]
        self.next_step = step + 1
        return out
