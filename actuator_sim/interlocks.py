"""Command interlocks and the safe-stop ramp: what keeps the actuator inside its limits (pure).

Every command x_c[i] on its way to the actuator (simulated or through the bridge) passes
:meth:`Interlock.filter`, which checks, in this order, each limit with its own action:

1. non-finite command or force (NaN, inf): always a fault;
2. ``stroke``: ``|x_c| <= interlock.stroke.limit``;
3. ``velocity``: ``|x_c[i] - x_c[i-1]| fs <= interlock.velocity.limit``;
4. ``acceleration``: the change of that velocity, times fs, ``<= interlock.acceleration.limit``;
5. ``force``: the measured force ``|f_e| <= interlock.force.limit`` (with ``clamp`` the command may
   not move further in the direction that loads the specimen: f_e is the force the specimen
   exerts resisting the motion, positive when the piston moves towards +x).

With action ``clamp`` a stage limits what the earlier stages left; with ``fault`` it trips the
interlock when what the earlier stages left breaks the limit. Whatever the actions, the output
never leaves the stroke: its velocity is kept where the acceleration limit can still stop it
before the end of the stroke, and a final clip holds it inside.

Once tripped (by a limit, or by :meth:`Interlock.trip` for a fault seen elsewhere: a watchdog, the
bridge link, a peer's fault), the interlock ignores further commands and returns the *safe-stop
ramp*: from the last safe command to the safe position (``interlock.safe.mode``: ``zero``, or
``hold``: the last safe command), never faster than ``interlock.safe.rate``, decelerating within
the acceleration limit where the ramp rate allows it, and never outside the stroke.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import NDArray

from actuator_sim.actuator import ACTUATOR_SCHEMA, NODE, ActuatorConfig
from riac_msgs_py.compiled import kernel, warm_up
from riac_msgs_py.config import SampleRateSetting, setting
from riac_msgs_py.parameters import ParameterSet, Schema
from riac_msgs_py.status import StatusKey

FloatArray = NDArray[np.float64]


class InterlockAction(StrEnum):
    """What an interlock does with a command past its limit."""

    CLAMP = 'clamp'
    FAULT = 'fault'


class SafeMode(StrEnum):
    """Where the safe-stop ramp goes: to zero, or holding the last position."""

    ZERO = 'zero'
    HOLD = 'hold'


class Trip(StrEnum):
    """Why an interlock tripped."""

    NON_FINITE = 'non_finite'
    STROKE = 'stroke'
    VELOCITY = 'velocity'
    ACCELERATION = 'acceleration'
    FORCE = 'force'
    EXTERNAL = 'external'


#: The limits with an action, in the order they are checked.
LIMIT_NAMES = ('stroke', 'velocity', 'acceleration', 'force')

#: What the interlock's trip says when the safe-stop ramp is the end of a run without fault.
END_OF_RUN = 'end of run'


@dataclass(frozen=True)
class InterlockConfig(SampleRateSetting):
    """Validated interlock settings (SI units): the ``interlock.*`` keys of the node that applies the commands.

    They share that node's section (``actuator`` or ``bridge``) with its other blocks, and usually
    sit in ``/**`` so that one set of limits reaches either.
    """

    NODE: ClassVar[str] = NODE
    OWNS_SECTION: ClassVar[bool] = False

    stroke: float = setting('interlock.stroke.limit', 0.1, 'command stroke limit, +/- m', low=1e-9)
    stroke_action: InterlockAction = setting(
        'interlock.stroke.action', InterlockAction.FAULT, 'command past the stroke limit', choices=InterlockAction
    )
    velocity: float = setting('interlock.velocity.limit', 0.09, 'command velocity limit, m/s', low=1e-9)
    velocity_action: InterlockAction = setting(
        'interlock.velocity.action', InterlockAction.CLAMP, 'command faster than the limit', choices=InterlockAction
    )
    acceleration: float = setting('interlock.acceleration.limit', 200.0, 'command acceleration limit, m/s^2', low=1e-9)
    acceleration_action: InterlockAction = setting(
        'interlock.acceleration.action',
        InterlockAction.CLAMP,
        'command accelerating past the limit',
        choices=InterlockAction,
    )
    force: float = setting('interlock.force.limit', 5.0e3, 'measured specimen force limit, +/- N', low=1e-9)
    force_action: InterlockAction = setting(
        'interlock.force.action', InterlockAction.FAULT, 'measured force past the limit', choices=InterlockAction
    )
    safe_mode: SafeMode = setting(
        'interlock.safe.mode', SafeMode.ZERO, 'safe-stop ramp target: zero or hold', choices=SafeMode
    )
    safe_rate: float = setting('interlock.safe.rate', 0.01, 'safe-stop ramp rate, m/s', low=1e-9)

    @property
    def actions(self) -> dict[str, InterlockAction]:
        """Limit name -> its action, in :data:`LIMIT_NAMES` order."""
        return {name: self.value(f'interlock.{name}.action') for name in LIMIT_NAMES}

    def check(self) -> None:
        """The safe-stop ramp within the velocity limit.

        Raises
        ------
        ParameterError
            When ``interlock.safe.rate`` is above ``interlock.velocity.limit``.
        """
        if self.safe_rate > self.velocity:
            raise self.error(
                'interlock.safe.rate',
                f'at most interlock.velocity.limit = {self.velocity:g} m/s',
                'the safe-stop ramp must respect the velocity limit',
            )

    def within(self, actuator: ActuatorConfig) -> Self:
        """These settings, checked to lie within the simulated ``actuator``'s own limits.

        The stroke and force interlocks must lie within the actuator's ``limits.stroke`` and
        ``limits.force``. The velocity interlock may lie above the valve's flow limit: a command may
        ask for more speed than the valve gives (the controller's lead does, briefly), and the
        valve's saturation is then recorded as the paper's passive-off runs report it; clamping the
        command at the flow limit would instead distort every such peak.

        Raises
        ------
        ParameterError
            Naming the interlock's file when a limit lies past the actuator's.
        """
        for name, own in (('stroke', actuator.stroke_limit), ('force', actuator.force_limit)):
            key = f'interlock.{name}.limit'
            if self.value(key) > own:
                raise self.error(key, f"at most the actuator's limits.{name} = {own:g}", 'past the hardware')
        return self


@kernel
def braking_speed(distance: float, dv: float, dt: float) -> float:
    """Highest speed (m/s) from which steps slowing by ``dv`` each still stop within ``distance`` (m).

    Notes
    -----
    Speeds ``n dv, (n - 1) dv, ..., dv`` cover ``dt dv n (n + 1) / 2``: the largest whole n that
    fits is ``floor(sqrt(1/4 + 2 D / dv) - 1/2)`` with ``D = distance / dt``, and the remainder
    ``R = D - dv n (n + 1) / 2`` spread over the n + 1 steps gives the speed ``n dv + R / (n + 1)``.
    """
    if distance <= 0.0:
        return 0.0
    span = distance / dt
    n = math.floor(math.sqrt(0.25 + 2.0 * span / dv) - 0.5)
    return n * dv + (span - dv * n * (n + 1) / 2.0) / (n + 1)


@kernel
def free_distance(v_bound: float, dv: float, dt: float) -> float:
    """A distance (m) from which :func:`braking_speed` exceeds ``v_bound`` (m/s): the stroke's braking cannot bind.

    Notes
    -----
    With ``D = distance / dt = dv N (N + 1) / 2`` for a real N, braking_speed's n is floor(N) > N - 1
    and its speed is at least n dv. N = v_bound / dv + 2 gives n dv > v_bound + dv, a margin of a
    whole dv over the rounding of the square root and of the remainder.
    """
    n = v_bound / dv + 2.0
    return dt * dv * n * (n + 1.0) / 2.0


class Interlock:
    """Streaming command filter with the safe-stop ramp; see the module docstring.

    Parameters
    ----------
    config : InterlockConfig

    Attributes
    ----------
    tripped : Trip or None
        Why it tripped (None while the commands are safe).
    trip_value : float
        The offending value (m, m/s, m/s^2 or N; NaN for external trips).
    trip_step : int
        The command index (since :meth:`reset`) at which it tripped.
    clamp_counts : dict of str to int
        Commands each limit clamped since :meth:`reset`.
    x_c, v_c : float
        The last command given out (m) and its velocity (m/s).
    """

    def __init__(self, config: InterlockConfig) -> None:
        self.config = config
        self._dt = 1.0 / config.sample_rate
        self._dv = config.acceleration * self._dt
        constants = [0.0] * _CONSTANTS_SIZE
        for index, value in (
            (_FS, config.sample_rate),
            (_DT, self._dt),
            (_DV, self._dv),
            (_STROKE, config.stroke),
            (_VELOCITY, config.velocity),
            (_FORCE, config.force),
            (FREE_VELOCITY, free_distance(config.velocity, self._dv, self._dt)),
            (FREE_RAMP, free_distance(config.safe_rate, self._dv, self._dt)),
        ):
            constants[index] = value
        for k, action in enumerate(config.actions.values()):
            constants[_FAULT + k] = 1.0 if action is InterlockAction.FAULT else 0.0
        self._constants = np.array(constants)
        self._motion = np.zeros(2)  # x_c, v_c
        self._counts = np.zeros(len(LIMIT_NAMES) + 1, dtype=np.int64)  # clamps by limit, then the steps
        #: What :func:`interlock_filter` is given before (x_c, f_e).
        self.arrays = (self._constants, self._motion, self._counts)
        warm_up(interlock_filter, self.arrays, 0.0, 0.0)
        warm_up(interlock_move, self._constants, self._motion, 0.0, 0.0, 0.0, 1.0, 0.0, math.nan)  # the ramp's
        self.reset()

    def reset(self, x_c: float = 0.0) -> None:
        """Start again from rest at ``x_c`` (m), untripped, counters zero."""
        self._motion[:] = (x_c, 0.0)
        self._counts[:] = 0
        self.tripped: Trip | None = None
        self.trip_value = math.nan
        self.trip_step = -1
        self.trip_detail = ''
        self.safe_position = 0.0
        self.ramp_steps = 0

    @property
    def x_c(self) -> float:
        """The last command given out, m."""
        return float(self._motion[0])

    @property
    def v_c(self) -> float:
        """The last command's velocity, m/s."""
        return float(self._motion[1])

    @property
    def steps(self) -> int:
        """Commands filtered (or followed) since :meth:`reset`."""
        return int(self._counts[_STEPS])

    @property
    def clamp_counts(self) -> dict[str, int]:
        """Commands each limit clamped since :meth:`reset`, by name (a copy)."""
        return {name: int(self._counts[k]) for k, name in enumerate(LIMIT_NAMES)}

    # --- the normal path ---------------------------------------------------------------------
    def filter(self, x_c: float, f_e: float = 0.0) -> float:
        """The safe command for the requested ``x_c`` (m), given the latest measured force ``f_e`` (N).

        After a trip, returns the next step of the safe-stop ramp whatever is asked.
        """
        if self.tripped is not None:
            return self.ramp_step()
        safe, trip, value = interlock_filter(self.arrays, x_c, f_e)
        if trip:
            return self.trip_on(TRIP_CODES[trip], value)
        return safe

    def follow(self, x_c: float) -> None:
        """Track a command applied elsewhere, unlimited (so that a later trip ramps from it)."""
        self._motion[:] = (x_c, (x_c - self.x_c) * self.config.sample_rate)
        self._counts[_STEPS] += 1

    # --- faults and the ramp -----------------------------------------------------------------
    def trip(self, detail: str = '') -> None:
        """Trip for a fault found elsewhere (watchdog, link, peer); the ramp starts at the next step."""
        if self.tripped is None:
            self._start_ramp(Trip.EXTERNAL, math.nan)
            self.trip_detail = detail

    def trip_on(self, reason: Trip, value: float) -> float:
        """Trip for ``reason`` on the offending ``value``; the first command of the safe-stop ramp."""
        self._start_ramp(reason, value)
        return self.ramp_step()

    def _start_ramp(self, reason: Trip, value: float) -> None:
        self.tripped = reason
        self.trip_value = value
        self.trip_step = self.steps
        self.safe_position = 0.0 if self.config.safe_mode is SafeMode.ZERO else self.x_c
        self.ramp_steps = 0

    @property
    def ramp_done(self) -> bool:
        """Tripped, and at rest at the safe position."""
        return self.tripped is not None and self.x_c == self.safe_position and self.v_c == 0.0

    def ramp_step(self) -> float:
        """The next command of the safe-stop ramp (m); trips externally if not tripped yet."""
        if self.tripped is None:
            self.trip('ramp requested')
        config = self.config
        rate, dt, dv = config.safe_rate, self._dt, self._dv
        x, v = self.x_c, self.v_c
        distance = self.safe_position - x
        self.ramp_steps += 1
        if abs(distance) <= rate * dt and abs(distance * config.sample_rate - v) <= dv:
            self._motion[:] = (self.safe_position, distance * config.sample_rate)
            return self.x_c
        brake = braking_speed(abs(distance), dv, dt)
        wanted = min(brake, rate) if distance > 0.0 else -min(brake, rate)
        return interlock_move(
            self._constants,
            self._motion,
            x,
            v,
            min(max(wanted, v - dv), v + dv),
            rate,
            self._constants[FREE_RAMP],
            math.nan,
        )

    def ramp_steps_bound(self) -> int:
        """Most steps the ramp can take from anywhere in the stroke (to bound a loop that runs it)."""
        config = self.config
        travel = 2.0 * config.stroke / (config.safe_rate * self._dt)
        return int(travel + 2.0 * config.safe_rate / self._dv) + 8

    def fault_cause(self) -> str:
        """The trip in words, for ``status`` (empty while untripped)."""
        reason = self.tripped
        if reason is None:
            return ''
        config = self.config
        at = f'at command {self.trip_step}'
        if reason is Trip.EXTERNAL:
            return f'interlock: {self.trip_detail or "external fault"} {at}'
        if reason is Trip.NON_FINITE:
            return f'interlock: non-finite command or force ({self.trip_value!r}) {at}'
        limit, unit = {
            Trip.STROKE: (config.stroke, 'm'),
            Trip.VELOCITY: (config.velocity, 'm/s'),
            Trip.ACCELERATION: (config.acceleration, 'm/s^2'),
            Trip.FORCE: (config.force, 'N'),
        }[reason]
        return f'interlock: {reason.value} {self.trip_value:.6g} {unit} past the limit {limit:g} {unit} {at}'

    def counters(self) -> dict[str, object]:
        """Key/values for ``status``."""
        values: dict[str, object] = {f'interlock.clamped.{name}': count for name, count in self.clamp_counts.items()}
        values[StatusKey.INTERLOCK_TRIPPED] = self.tripped.value if self.tripped is not None else 'no'
        values[StatusKey.INTERLOCK_RAMP_STEPS] = self.ramp_steps
        return values


#: The trip of each code :func:`interlock_filter` returns (0: none; the kernel's codes are these numbers).
TRIP_CODES: dict[int, Trip] = dict(
    enumerate((Trip.NON_FINITE, Trip.STROKE, Trip.VELOCITY, Trip.ACCELERATION, Trip.FORCE), start=1)
)

# Entries of Interlock._constants (the fault flags in LIMIT_NAMES order from _FAULT on) and of its counts.
_FS, _DT, _DV, _STROKE, _VELOCITY, _FORCE, FREE_VELOCITY, FREE_RAMP, _FAULT = range(9)
_CONSTANTS_SIZE = _FAULT + len(LIMIT_NAMES)
_STEPS = len(LIMIT_NAMES)


@kernel
def interlock_filter(arrays: Any, x_c: float, f_e: float) -> tuple[float, int, float]:
    """:meth:`Interlock.filter` before a trip: (the safe command, 0, 0.0), or (NaN, trip code, the value) to trip.

    ``arrays`` are the interlock's: constants, motion (x_c, v_c), counts.

    A command that trips changes nothing here: the caller starts the ramp.
    """
    constants, motion, counts = arrays
    if not (math.isfinite(x_c) and math.isfinite(f_e)):
        return math.nan, 1, x_c if not math.isfinite(x_c) else f_e
    fs, dv = constants[_FS], constants[_DV]
    velocity, stroke = constants[_VELOCITY], constants[_STROKE]
    x_prev, v_prev = motion[0], motion[1]
    if x_c > stroke or x_c < -stroke:
        if constants[_FAULT]:
            return math.nan, 2, x_c
        counts[0] += 1
        x_c = stroke if x_c > 0.0 else -stroke
    v = v_raw = (x_c - x_prev) * fs
    if v > velocity or v < -velocity:
        if constants[_FAULT + 1]:
            return math.nan, 3, v
        counts[1] += 1
        v = velocity if v > 0.0 else -velocity
    if v > v_prev + dv or v < v_prev - dv:
        if constants[_FAULT + 2]:
            return math.nan, 4, (v - v_prev) * fs
        counts[2] += 1
        v = v_prev + dv if v > v_prev else v_prev - dv
    force = constants[_FORCE]
    if f_e > force or f_e < -force:
        if constants[_FAULT + 3]:
            return math.nan, 5, f_e
        limited = min(v, max(0.0, v_prev - dv)) if f_e > 0.0 else max(v, min(0.0, v_prev + dv))
        if limited != v:
            counts[3] += 1
            v = limited
    counts[_STEPS] += 1
    exact = x_c if v == v_raw else math.nan
    return interlock_move(constants, motion, x_prev, v_prev, v, velocity, constants[FREE_VELOCITY], exact), 0, 0.0


@kernel
def interlock_move(
    constants: FloatArray,
    motion: FloatArray,
    x_prev: float,
    v_prev: float,
    v: float,
    v_bound: float,
    free: float,
    exact: float,
) -> float:
    """Take velocity ``v`` for one step: stoppable within the stroke, within +/- ``v_bound``, inside the stroke.

    ``motion`` gets the command and its velocity; the command is returned.  ``free`` is
    :func:`free_distance` for ``v_bound``: farther from both ends, braking cannot bind.  ``exact`` is
    the position that ``v`` was computed from (NaN: none): it is given out bit for bit when nothing
    here changes ``v``.
    """
    stroke, dt, dv = constants[_STROKE], constants[_DT], constants[_DV]
    if stroke - abs(x_prev) >= free:
        up = down = v_bound  # both braking speeds exceed v_bound: the same outcome, without them
    else:
        up = braking_speed(stroke - x_prev, dv, dt)
        down = braking_speed(stroke + x_prev, dv, dt)
    if -down <= v <= up and -v_bound <= v <= v_bound and -stroke <= exact <= stroke:
        motion[0] = exact
        motion[1] = v
        return exact
    if v > up:
        v = max(up, v_prev - dv)
    elif v < -down:
        v = min(-down, v_prev + dv)
    if v > v_bound:
        v = v_bound
    elif v < -v_bound:
        v = -v_bound
    x = x_prev + v * dt
    if x > stroke:
        x = stroke
    elif x < -stroke:
        x = -stroke
    motion[0] = x
    motion[1] = (x - x_prev) * constants[_FS]
    return x


#: The ``interlock.*`` parameters (not the shared ``sample_rate``), for the schemas of the nodes that apply commands.
INTERLOCK_PARAMS = InterlockConfig.declared_params()

#: The simulated actuator's schema with the interlocks: what the ``actuator`` node and the offline
#: engine validate, so that a file one accepts, the other accepts.
ACTUATOR_LOOP_SCHEMA = Schema(ACTUATOR_SCHEMA.node, ACTUATOR_SCHEMA.params + INTERLOCK_PARAMS)


def interlock_from_parameters(parameter_set: ParameterSet) -> Interlock:
    """The simulated actuator's interlocks from a parameter set, within its limits (the offline engine's way)."""
    return Interlock(
        InterlockConfig.from_parameters(parameter_set).within(ActuatorConfig.from_parameters(parameter_set))
    )
