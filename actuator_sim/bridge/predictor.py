"""The real-time target's tick: apply, predict, hold, fault, and correct without a jump (pure).

The target keeps its own clock at the sample rate fs. Tick t of that clock stands for loop step
s = s_0 + t, where s_0 is the step of the first command accepted (so the host's step i is due at
tick i - s_0, at time (i - s_0) / fs after the first command). Each tick the target asks
:meth:`CommandPredictor.tick` for the command of step s; with n the newest step accepted so far
and h = s - n its horizon:

- FRESH (h <= 0 and the command of step s has come): that command.
- PREDICTED (1 <= h <= ``predict_ticks``, or the command of step s lost between two that came):
  the polynomial of degree ``order`` through the last k = ``order`` + 1 accepted commands
  (Lagrange form, in the step index), evaluated at s; with ``order`` 1 (the default) it is
  x_n + h (x_n - x_{n-1}), with ``order`` 2 and h = 1 x_{n+1} = 3 x_n - 3 x_{n-1} + x_{n-2}.
- HELD (``predict_ticks`` < h <= ``predict_ticks`` + ``hold_ticks``): that polynomial's value
  at n + ``predict_ticks`` (the last prediction), held.
- FAULT (h > ``predict_ticks`` + ``hold_ticks``): the host is gone or stalled; the target trips
  its own interlock and ramps to its safe position by itself.

Correction (Schellenberg, Mahin & Fenves 2009; Mosqueda, Stojadinovic & Mahin 2007): after a
PREDICTED or HELD tick, the first tick whose accepted commands have changed does not jump to the
new trajectory c (the commands, or the polynomial through them). With y the value the old
commands would have given at this tick, the offset e = y - c is blended away linearly over
``correct_ticks`` ticks: the output of the j-th tick after the correction is c + e (M - j) / M,
with M = ``correct_ticks`` and j = 1..M (CORRECTING while j < M). A PREDICTED or HELD output
moves at most ``max_step`` from the previous output (an extrapolation never outruns the
actuator); a CORRECTING one at most ``max_step`` plus the step of the commands it is blended onto
(|x_s - x_{s-1}|, when both came), so that it keeps the commands' pace while it closes the gap.
Bounded by ``max_step`` alone, a correction onto commands faster than the bound would fall behind
them for as long as corrections follow one another (a host late at every few ticks), and the
controller, seeing the actuator lag, would wind up. Commands for a step not newer than the
newest accepted one are stale and ignored.

A host's safe-stop ramp is never extrapolated (:meth:`CommandPredictor.stop_extrapolating`, called
for the first command flagged RAMP or END): from then on the polynomial is of degree 0 through the
newest command, so a ramp packet that comes late is held, never run past (an extrapolated ramp
overshoots its safe position); the horizons stay as they are. Nor is the ramp blended onto: the
host ramps from its last command, while the target stands where its prediction took it, and a
blend of that gap over ``correct_ticks`` would add its speed to the ramp's. Instead each output
slews onto the command by at most the larger of the ramp's own speed (the change per step between
its newest two commands) and ``settle_step``, the target's own safe-stop rate / fs (the only bound
until two ramp commands came): the gap adds no speed to the host's ramp, and closes as it ends.

References
----------
.. [1] A. Schellenberg, S. Mahin, G. Fenves, "Advanced implementation of hybrid simulation",
   PEER report 2009/104 (OpenFresco's xPC predictor-corrector).
.. [2] G. Mosqueda, B. Stojadinovic, S. Mahin, "Real-time error monitoring for hybrid
   simulation. Part I", J. Struct. Eng. 133(8), 2007.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum


class TickKind(Enum):
    """What a tick of the target's clock applied."""

    FRESH = 'fresh'
    PREDICTED = 'predicted'
    HELD = 'held'
    FAULT = 'fault'


@dataclass(frozen=True)
class PredictorConfig:
    """The target's prediction settings (ticks of its clock).

    Attributes
    ----------
    order : int
        Degree of the extrapolating polynomial (0 to 3); it passes through order + 1 commands.
    predict_ticks : int
        Largest horizon h predicted; past it the prediction is held.
    hold_ticks : int
        Ticks held after the prediction horizon; past them the target faults.
    correct_ticks : int
        Ticks over which a correction blends the prediction onto the commands (1: at once).
    max_step : float
        The most a predicted, held or correcting output moves from the previous output in one
        tick, m (the reference target: its actuator's velocity limit / fs).
    """

    order: int = 1
    predict_ticks: int = 16
    hold_ticks: int = 240
    correct_ticks: int = 8
    max_step: float = math.inf

    def __post_init__(self) -> None:
        checks = (
            ('order', self.order, 0, 3),
            ('predict_ticks', self.predict_ticks, 1, 1 << 20),
            ('hold_ticks', self.hold_ticks, 0, 1 << 20),
            ('correct_ticks', self.correct_ticks, 1, 1 << 20),
        )
        for name, value, low, high in checks:
            if not low <= value <= high:
                raise ValueError(f'predictor {name}: {value} is not an integer in {low}-{high}')
        if not self.max_step > 0.0:
            raise ValueError(f'predictor max_step: {self.max_step!r} is not a distance > 0 m')

    @property
    def horizon(self) -> int:
        """The largest horizon h that does not fault."""
        return self.predict_ticks + self.hold_ticks


def lagrange(points: tuple[tuple[int, float], ...], step: int) -> float:
    """The polynomial through ``points`` ((step, x) with distinct steps), evaluated at ``step``."""
    total = 0.0
    for i, (s_i, x_i) in enumerate(points):
        weight = 1.0
        for j, (s_j, _x_j) in enumerate(points):
            if j != i:
                weight *= (step - s_j) / (s_i - s_j)
        total += weight * x_i
    return total


def _command_step(points: tuple[tuple[int, float], ...], step: int) -> float:
    """|x_s - x_{s-1}| (m) when the commands of ``step`` and the step before it are both in ``points``, else 0."""
    values = dict(points)
    if step in values and step - 1 in values:
        return abs(values[step] - values[step - 1])
    return 0.0


class CommandPredictor:
    """The target's command at each tick; see the module docstring.

    Parameters
    ----------
    config : PredictorConfig

    Attributes
    ----------
    counts : dict of TickKind to int
        Ticks of each kind so far.
    correcting : bool
        The last tick was inside a correction blend (or, on a safe-stop ramp, short of the command).
    extrapolating : bool
        False from :meth:`stop_extrapolating` on.
    """

    def __init__(self, config: PredictorConfig) -> None:
        self.config = config
        self._history: deque[tuple[int, float]] = deque(maxlen=config.order + 1)
        self._previous: tuple[int, float] | None = None  # the ramp's command before the newest
        self._ramp_pushed = False  # a ramp command came (stop_extrapolating, then push)
        self._basis: tuple[tuple[int, float], ...] = ()
        self._last_kind = TickKind.FRESH
        self._offset = 0.0
        self._remaining = 0
        self._output: float | None = None
        self.counts = dict.fromkeys(TickKind, 0)
        self.correcting = False
        self.extrapolating = True
        self._settle_step = math.inf

    def stop_extrapolating(self, settle_step: float) -> None:
        """From now on hold the newest command (degree 0) and slew onto it (see the module docstring).

        ``settle_step`` (m, > 0) is the target's own safe-stop rate / fs: the least each tick may
        move toward the host's ramp when the ramp itself moves slower.
        """
        if not settle_step > 0.0:
            raise ValueError(f'settle_step: {settle_step!r} is not a distance > 0 m')
        self.extrapolating = False
        self._settle_step = settle_step

    @property
    def newest(self) -> int | None:
        """The newest step accepted (None before the first)."""
        return self._history[-1][0] if self._history else None

    def push(self, step: int, x_c: float) -> bool:
        """Accept the command of ``step``; False (ignored) when it is not newer than the newest."""
        newest = self.newest
        if newest is not None and step <= newest:
            return False
        if not self.extrapolating:
            self._previous = self._history[-1] if self._ramp_pushed else None
            self._ramp_pushed = True
        self._history.append((step, x_c))
        return True

    def _trajectory(self, points: tuple[tuple[int, float], ...], step: int) -> tuple[float, TickKind]:
        """The value at ``step`` of the commands ``points`` (fresh, or their polynomial) and its kind."""
        newest = points[-1][0]
        horizon = step - newest
        for s_i, x_i in reversed(points):
            if s_i == step:
                return x_i, TickKind.FRESH
        config = self.config
        kind = TickKind.PREDICTED
        if horizon > config.predict_ticks:
            step = newest + config.predict_ticks
            kind = TickKind.HELD if horizon <= config.horizon else TickKind.FAULT
        return lagrange(points, step), kind

    def tick(self, step: int) -> tuple[float, TickKind]:
        """The command to apply at the tick standing for ``step``, and its kind.

        Raises
        ------
        RuntimeError
            Before any command was accepted.
        """
        if not self._history:
            raise RuntimeError('no command accepted yet')
        if not self.extrapolating:
            return self._slew(step)
        points = tuple(self._history)
        c, kind = self._trajectory(points, step)
        if points != self._basis and self._last_kind in (TickKind.PREDICTED, TickKind.HELD):
            would, _ = self._trajectory(self._basis, step)
            if self._remaining > 0:
                would += self._offset * (self._remaining - 1) / self.config.correct_ticks
            self._offset = would - c
            self._remaining = self.config.correct_ticks
        self._basis = points
        self._last_kind = kind
        if self._remaining > 0:
            self._remaining -= 1
            c += self._offset * self._remaining / self.config.correct_ticks
        self.correcting = self._remaining > 0
        last = self._output
        if last is not None and (kind is not TickKind.FRESH or self.correcting):
            bound = self.config.max_step
            if kind is TickKind.FRESH:  # blended onto commands that came: their own pace, plus max_step
                bound += _command_step(points, step)
            c = min(max(c, last - bound), last + bound)
        return self._emit(c, kind)

    def _slew(self, step: int) -> tuple[float, TickKind]:
        """A safe-stop ramp's tick: its command (or the newest, held), slewed onto (module docstring)."""
        newest = self._history[-1]
        fresh = [x_i for s_i, x_i in self._history if s_i == step]
        aim, kind = (fresh[0], TickKind.FRESH) if fresh else self._trajectory((newest,), step)
        bound = self._settle_step
        if self._previous is not None:
            (s_0, x_0), (s_1, x_1) = self._previous, newest
            bound = max(bound, abs(x_1 - x_0) / (s_1 - s_0))
        bound = min(bound, self.config.max_step)
        last = self._output
        c = aim if last is None else min(max(aim, last - bound), last + bound)
        self.correcting = c != aim
        return self._emit(c, kind)

    def _emit(self, c: float, kind: TickKind) -> tuple[float, TickKind]:
        self._output = c
        self.counts[kind] += 1
        return c, kind
