"""The reference target: the simulated rig behind the bridge protocol (version 2) on a UDP socket.

``riac-reference-target`` stands in for the lab's real-time target (Speedgoat, dSpace, LabVIEW)
so that the bridge node is tested over a real network path. It runs
:class:`actuator_sim.rig.SimulatedRig` (actuator, MR damper, load cell) from the parameter files
and speaks :mod:`actuator_sim.bridge.protocol`, accepting authentic commands from its configured
peer only:

- ``lockstep``: every new command steps the rig once and is answered at once with the
  measurement of that step; a command repeating the step last answered (the host resends when an
  answer is lost) is answered again with the same measurement, without stepping the rig.
- ``realtime``: the target is the clock master. From the first command on, it ticks at its sample
  rate against absolute deadlines (``time.perf_counter``, sleep then a short spin); each tick
  applies the command that :class:`actuator_sim.bridge.predictor.CommandPredictor` gives for the
  tick's step (fresh, predicted, held; corrected without a jump) and sends a measurement. Past
  the prediction and hold horizons it trips its own interlock and ramps to zero by itself
  (``INTERLOCK`` and ``RAMPING`` set).

Every command is validated before use: a non-finite x_c, one past the actuator's stroke, or one
implying a rate above ``command_rate`` from the previous accepted command is refused (counted;
``REFUSED`` set in the next measurement) and never applied. A command with the ``ABORT`` flag
makes the target ramp to zero by itself; one with ``END`` ends the serving. The serving also ends
after ``max_steps`` steps, ``idle_timeout`` s without a valid command, or :meth:`ReferenceTarget.stop`:
it always stops by itself.

``--fault KIND:AFTER[:COUNT]`` injects faults for tests from step AFTER on (COUNT steps, default
all): ``silent`` (no answers), ``nan`` (x_m is NaN), ``absurd`` (x_m is 1e6 m), ``jump`` (x_m
50 mm off), all with valid tags, or, beside each true answer, an extra datagram that the host
must drop: ``garbage`` (random bytes), ``corrupt`` (one byte flipped), ``short``, ``long``,
``duplicate`` (the answer twice), ``replay`` (the answer of two steps before), ``future_step``
(a valid packet for a step never commanded), ``spoof`` (a valid packet from another port),
``forged`` (a packet tagged with another key).
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from actuator_sim.bridge.link import poll_until
from actuator_sim.bridge.predictor import CommandPredictor, PredictorConfig, TickKind
from actuator_sim.bridge.protocol import (
    MAX_DATAGRAM,
    MEASUREMENT_SIZE,
    SEQUENCE_MODULUS,
    Address,
    CommandFilter,
    CommandFlag,
    Key,
    TargetStatus,
    TickCounters,
    pack_measurement_into,
)
from actuator_sim.interlocks import Interlock, InterlockAction, InterlockConfig, SafeMode
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.collector import garbage_collection_paused
from riac_msgs_py.runtime_parameters import TimingMode

#: The timing modes by name (``riac-reference-target --mode``).
MODES = tuple(mode.value for mode in TimingMode)

#: Fault kinds that replace the answer, and those that add a datagram beside it.
REPLACING_FAULTS = ('silent', 'nan', 'absurd', 'jump')
EXTRA_FAULTS = ('garbage', 'corrupt', 'short', 'long', 'duplicate', 'replay', 'future_step', 'spoof', 'forged')
FAULT_KINDS = REPLACING_FAULTS + EXTRA_FAULTS

#: Steps that ``future_step`` adds to the echoed step.
FUTURE_STEP_OFFSET = 1000
#: x_m of ``absurd`` and the offset of ``jump``, m.
ABSURD_X_M = 1.0e6
JUMP_X_M = 0.05

#: The status bit of each tick kind (FAULT: the interlock's bits).
KIND_STATUS = {
    TickKind.FRESH: TargetStatus.FRESH,
    TickKind.PREDICTED: TargetStatus.PREDICTED | TargetStatus.COMMAND_LATE,
    TickKind.HELD: TargetStatus.HELD | TargetStatus.COMMAND_LATE,
    TickKind.FAULT: TargetStatus.HELD | TargetStatus.COMMAND_LATE,
}

#: One row of the target's log: sequence, step, x_c, flags, x_m, f_e, status.
LogRow = tuple[int, int, float, int, float, float, int]
LOG_HEADER = 'sequence,step,x_c,flags,x_m,f_e,status'
#: A row of the log: each value as ``repr`` writes it.
LOG_ROW = ','.join(['%r'] * len(LOG_HEADER.split(','))) + '\n'
#: Seconds the log file may lag behind the steps: a target killed by SIGKILL loses at most these.
LOG_FLUSH_INTERVAL = 0.25


class TargetLog:
    """The applied steps as :data:`LogRow`: kept in :attr:`rows`, and written as CSV as they come.

    The file (:data:`LOG_HEADER`, then a row a step) is flushed at least every
    :data:`LOG_FLUSH_INTERVAL` s while steps come and whenever the target waits, so a target
    killed by SIGKILL leaves a readable log of every step but the last fraction of a second.

    Parameters
    ----------
    path : str or None
        The CSV file (created or truncated at once); None: no file.
    keep : bool
        Also keep every row in :attr:`rows` (tests, short runs).
    """

    def __init__(self, path: str | None = None, *, keep: bool = False) -> None:
        self.rows: list[LogRow] = []
        self._keep = keep
        self._out = open(path, 'w', encoding='utf-8') if path is not None else None  # noqa: SIM115  (closed by close)
        self._flushed = time.perf_counter()
        if self._out is not None:
            self._out.write(LOG_HEADER + '\n')
            self._out.flush()

    @property
    def active(self) -> bool:
        """Whether rows are kept or written (else the target need not make them)."""
        return self._keep or self._out is not None

    def append(self, row: LogRow) -> None:
        """One applied step."""
        if self._keep:
            self.rows.append(row)
        if self._out is not None:
            self._out.write(LOG_ROW % row)
            self.flush_due()

    def flush_due(self) -> None:
        """Flush the file when :data:`LOG_FLUSH_INTERVAL` has passed since the last flush."""
        now = time.perf_counter()
        if self._out is not None and now - self._flushed >= LOG_FLUSH_INTERVAL:
            self._out.flush()
            self._flushed = now

    def close(self) -> None:
        """Write what is left and close the file."""
        if self._out is not None:
            self._out.close()
            self._out = None


@dataclass(frozen=True)
class Fault:
    """An injected fault: ``kind`` from step ``after`` on, for ``count`` steps (None: to the end)."""

    kind: str
    after: int
    count: int | None = None

    @classmethod
    def parse(cls, text: str) -> Fault:
        """``KIND:AFTER[:COUNT]``.

        Raises
        ------
        ValueError
            Naming ``--fault`` when the text is not of that form.
        """
        parts = text.split(':')
        if len(parts) not in (2, 3) or parts[0] not in FAULT_KINDS or not all(p.isdigit() for p in parts[1:]):
            raise ValueError(f'--fault: {text!r} is not KIND:AFTER[:COUNT] with KIND one of {", ".join(FAULT_KINDS)}')
        return cls(parts[0], int(parts[1]), int(parts[2]) if len(parts) == 3 else None)

    def active(self, step: int) -> bool:
        """Does the fault act at ``step`` (the target's count of steps)?"""
        return step >= self.after and (self.count is None or step < self.after + self.count)


@dataclass
class TargetSummary:
    """What a serving did."""

    steps: int = 0
    commands: int = 0
    refused: int = 0
    resent: int = 0
    deadline_misses: int = 0
    ticks: dict[str, int] = field(default_factory=dict)
    exit_reason: str = ''
    tripped: str = ''
    drops: dict[str, int] = field(default_factory=dict)
    lost: int = 0

    def line(self) -> str:
        """One line for the console."""
        drops = ', '.join(f'{k} {v}' for k, v in self.drops.items() if v) or 'none'
        ticks = ', '.join(f'{k} {v}' for k, v in self.ticks.items()) or 'none'
        trip = f', {self.tripped}' if self.tripped else ''
        return (
            f'{self.steps} steps, {self.commands} commands ({self.refused} refused, {self.lost} lost, '
            f'{self.resent} answers resent), ticks: {ticks}, {self.deadline_misses} deadline misses, '
            f'drops: {drops}{trip}; ended: {self.exit_reason}'
        )


def target_interlock(rig: SimulatedRig, safe_rate: float) -> Interlock:
    """The target's own safe stop: ramps to zero within the actuator's stroke and velocity limits."""
    config = rig.actuator.config
    return Interlock(
        InterlockConfig(
            sample_rate=config.sample_rate,
            stroke=config.stroke_limit,
            velocity=config.velocity_limit,
            acceleration=1.0e6,
            force=config.force_limit,
            stroke_action=InterlockAction.CLAMP,
            velocity_action=InterlockAction.CLAMP,
            acceleration_action=InterlockAction.CLAMP,
            force_action=InterlockAction.CLAMP,
            safe_mode=SafeMode.ZERO,
            safe_rate=min(safe_rate, config.velocity_limit),
        )
    )


class ReferenceTarget:
    """The simulated rig served over UDP; see the module docstring.

    Parameters
    ----------
    rig : SimulatedRig
    key : Key
        The run's key.
    peer : (host, port)
        The host's numeric address: datagrams from elsewhere are dropped.
    bind : (host, port)
        Where to listen (port 0: any free port; see :attr:`address`).
    mode : TimingMode or str
        ``lockstep`` or ``realtime``.
    predictor : PredictorConfig
        Real time: prediction, hold and correction horizons (its ``max_step`` is set to the
        actuator's velocity limit / fs).
    faults : sequence of Fault
    max_steps : int
        Rig steps after which the serving ends.
    idle_timeout : float
        Seconds without a valid command after which the serving ends.
    safe_rate : float
        The target's own safe-stop rate, m/s.
    command_rate : float
        The largest command rate accepted, m/s (between two accepted commands).
    record : bool
        Keep every step's :data:`LogRow` in :attr:`log`.
    log_path : str or None
        Write every step's :data:`LogRow` to this CSV file as it is applied (:class:`TargetLog`).
    seed : int
        Of the ``garbage`` bytes and the ``forged`` key.
    """

    def __init__(
        self,
        rig: SimulatedRig,
        *,
        key: Key,
        peer: Address,
        bind: Address = ('127.0.0.1', 0),
        mode: TimingMode | str = TimingMode.LOCKSTEP,
        predictor: PredictorConfig | None = None,
        faults: Sequence[Fault] = (),
        max_steps: int = 1_000_000,
        idle_timeout: float = 10.0,
        safe_rate: float = 0.01,
        command_rate: float = 1.0,
        record: bool = False,
        log_path: str | None = None,
        seed: int = 0,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f'--mode: {mode!r} is not one of {", ".join(MODES)}')
        if not command_rate > 0.0:
            raise ValueError(f'--command-rate: {command_rate!r} is not a rate > 0 m/s')
        self.rig = rig
        self.key = key
        self.mode = TimingMode(mode)
        self.faults = tuple(faults)
        self.max_steps = max_steps
        self.idle_timeout = idle_timeout
        self.command_rate = command_rate
        self.interlock = target_interlock(rig, safe_rate)
        bound = rig.actuator.config.velocity_limit / rig.sample_rate
        self.predictor = CommandPredictor(replace(predictor or PredictorConfig(), max_step=bound))
        self.receiver = CommandFilter(peer, key)
        self.summary = TargetSummary()
        self._peer = peer
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind(bind)
        except OSError:
            self._socket.close()
            raise
        self._socket.setblocking(False)
        try:
            self._log = TargetLog(log_path, keep=record)
        except OSError:
            self._socket.close()
            raise
        self._spoofer: socket.socket | None = None
        self._forger = Key(np.random.default_rng(seed + 1).bytes(32))
        self._receive = bytearray(MAX_DATAGRAM)
        self._view = memoryview(self._receive)
        self._send = bytearray(MEASUREMENT_SIZE)
        self._history = [bytes(MEASUREMENT_SIZE), bytes(MEASUREMENT_SIZE)]
        self._rng = np.random.default_rng(seed)
        self._stop = threading.Event()
        self._sequence = 0
        self._accepted: tuple[int, float] | None = None  # step, x_c of the newest accepted command
        self._queue: list[tuple[int, float, int]] = []  # lockstep: commands to serve, in order
        self._flags = 0
        self._refused_since = False
        self._answered: tuple[int, float, float, int] | None = None  # lockstep: step, x_m, f_e, status
        self._last_command_time = time.perf_counter()
        self.counters = TickCounters()

    @property
    def log(self) -> list[LogRow]:
        """Every applied step's row (with ``record``; else empty)."""
        return self._log.rows

    @property
    def address(self) -> Address:
        """The bound (host, port)."""
        host, port = self._socket.getsockname()[:2]
        return str(host), int(port)

    def stop(self) -> None:
        """Ask :meth:`serve` to end (from another thread, or a signal handler)."""
        self._stop.set()

    def close(self) -> None:
        """Close the sockets and the log file."""
        self._log.close()
        self._socket.close()
        if self._spoofer is not None:
            self._spoofer.close()

    # --- receiving -----------------------------------------------------------------------------
    def _poll(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for datagrams; drain them all, taking every valid command. True if one came."""
        got = False
        try:
            readable, _, _ = select.select([self._socket], [], [], max(0.0, timeout))
        except InterruptedError:
            return False
        while readable:
            try:
                count, address = self._socket.recvfrom_into(self._receive)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable from an earlier send on some systems
                continue
            if self.receiver.accept(self._view[:count], address):
                self._take(self.receiver.packet.step, self.receiver.packet.x_c, self.receiver.packet.flags)
                got = True
        return got

    def _refusal(self, step: int, x_c: float) -> bool:
        """Is the command refused: non-finite, past the stroke, or too fast since the last accepted one?"""
        if not math.isfinite(x_c) or abs(x_c) > self.rig.actuator.config.stroke_limit:
            return True
        if self._accepted is None:
            return False
        last_step, last_x = self._accepted
        steps = (step - last_step) % SEQUENCE_MODULUS or 1
        return abs(x_c - last_x) * self.rig.sample_rate / steps > self.command_rate

    def _take(self, step: int, x_c: float, flags: int) -> None:
        """One authentic command: validate, then keep it for its step."""
        self.summary.commands += 1
        self._last_command_time = time.perf_counter()
        self.counters.lost = self.receiver.stats.lost
        if flags & CommandFlag.ABORT and self.interlock.tripped is None:
            self.interlock.trip('host requested abort')
        self._flags = flags
        if self._refusal(step, x_c):
            self.counters.refused += 1
            self._refused_since = True
            if self.mode is TimingMode.LOCKSTEP:
                self._queue.append((step, math.nan, flags))
            return
        self._accepted = (step, x_c)
        if self.mode is TimingMode.LOCKSTEP:
            self._queue.append((step, x_c, flags))
        else:
            if flags & (CommandFlag.RAMP | CommandFlag.END):
                self.predictor.stop_extrapolating(self.interlock.config.safe_rate / self.rig.sample_rate)
            self.predictor.push(step, x_c)

    # --- one step ------------------------------------------------------------------------------
    def _apply(self, step: int, x_c: float, status: int) -> tuple[float, float, int]:
        """Step the rig with ``x_c`` (or the safe stop); (x_m, f_e, status) of the step, answered."""
        interlock = self.interlock
        if interlock.tripped is not None:
            x_c = interlock.ramp_step()
        else:
            interlock.follow(x_c)
        x_m, f_e = self.rig.step(x_c)
        status |= TargetStatus.RUNNING
        if self.rig.actuator.saturated:
            status |= TargetStatus.SATURATED
        if interlock.tripped is not None:
            status |= TargetStatus.INTERLOCK | TargetStatus.RAMPING
        if self._refused_since:
            status |= TargetStatus.REFUSED
            self._refused_since = False
        if self._log.active:
            self._log.append((self._sequence, step, x_c, self._flags, x_m, f_e, int(status)))
        self.summary.steps += 1
        self._answer(self.summary.steps - 1, step, x_m, f_e, int(status))
        return x_m, f_e, int(status)

    def _answer(self, count: int, echo: int, x_m: float, f_e: float, status: int) -> None:
        active = [f.kind for f in self.faults if f.active(count)]
        if 'silent' in active:
            return
        if 'nan' in active:
            x_m = math.nan
        if 'absurd' in active:
            x_m = ABSURD_X_M
        if 'jump' in active:
            x_m += JUMP_X_M
        for kind in active:
            if kind in EXTRA_FAULTS:
                self._extra(kind, echo, x_m, f_e, status)
        good = self._pack(echo, x_m, f_e, status)
        self._sendto(good)
        if 'duplicate' in active:
            self._sendto(good)
        self._history = [self._history[1], good]

    def _pack(
        self, echo: int, x_m: float, f_e: float, status: int, *, consume: bool = True, key: Key | None = None
    ) -> bytes:
        """A measurement packet with the next sequence number (used up unless ``consume`` is false)."""
        counters = self.counters
        counts = self.predictor.counts
        counters.fresh = counts[TickKind.FRESH]
        counters.predicted = counts[TickKind.PREDICTED]
        counters.held = counts[TickKind.HELD] + counts[TickKind.FAULT]
        pack_measurement_into(self._send, key or self.key, self._sequence, echo, x_m, f_e, status, counters)
        if consume:
            self._sequence = (self._sequence + 1) % SEQUENCE_MODULUS
        return bytes(self._send)

    def _extra(self, kind: str, echo: int, x_m: float, f_e: float, status: int) -> None:
        """The extra datagram of fault ``kind``, sent before the true answer."""
        upcoming = self._pack(echo, x_m, f_e, status, consume=False)
        if kind == 'garbage':
            self._sendto(self._rng.bytes(MEASUREMENT_SIZE))
        elif kind == 'corrupt':
            flipped = bytearray(upcoming)
            flipped[16] ^= 0x01
            self._sendto(bytes(flipped))
        elif kind == 'short':
            self._sendto(upcoming[:-1])
        elif kind == 'long':
            self._sendto(upcoming + b'\x00')
        elif kind == 'replay':
            self._sendto(self._history[0])
        elif kind == 'future_step':
            self._sendto(self._pack((echo + FUTURE_STEP_OFFSET) % SEQUENCE_MODULUS, x_m, f_e, status))
        elif kind == 'forged':
            self._sendto(self._pack(echo, ABSURD_X_M, f_e, status, consume=False, key=self._forger))
        elif kind == 'spoof':
            if self._spoofer is None:
                self._spoofer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._spoofer.bind((self.address[0], 0))
            self._spoofer.sendto(upcoming, self._peer)

    def _sendto(self, data: bytes) -> None:
        with contextlib.suppress(OSError):  # the host is gone: its silence ends the serving
            self._socket.sendto(data, self._peer)

    # --- serving -------------------------------------------------------------------------------
    def serve(self) -> TargetSummary:
        """Serve until END, ``max_steps``, ``idle_timeout`` or :meth:`stop`; the summary."""
        try:
            if self.mode is TimingMode.LOCKSTEP:
                self._serve_lockstep()
            else:
                with garbage_collection_paused():
                    self._serve_realtime()
        finally:
            summary = self.summary
            summary.drops = {reason.value: count for reason, count in self.receiver.stats.drops.items()}
            summary.lost = self.receiver.stats.lost
            summary.refused = self.counters.refused
            if self.mode is TimingMode.REALTIME:
                summary.ticks = {kind.value: count for kind, count in self.predictor.counts.items()}
            summary.tripped = self.interlock.fault_cause()
        return self.summary

    def _idle(self) -> str | None:
        """Why to stop waiting for a command (stopped, idle), else None; the log flushed when due."""
        self._log.flush_due()
        if self._stop.is_set():
            return 'stopped'
        if time.perf_counter() - self._last_command_time >= self.idle_timeout:
            return f'idle for {self.idle_timeout:g} s'
        return None

    def _serve_lockstep(self) -> None:
        summary = self.summary
        while summary.steps < self.max_steps:
            while not self._queue:
                self._poll(0.05)
                reason = self._idle()
                if reason is not None and not self._queue:
                    summary.exit_reason = reason
                    return
            step, x_c, flags = self._queue.pop(0)
            answered = self._answered
            if answered is not None and answered[0] == step:  # the host lost our answer: the same again
                summary.resent += 1
                self._answer(summary.steps - 1, step, answered[1], answered[2], answered[3])
            elif math.isnan(x_c):  # refused: answered, flagged, never applied
                x_m, f_e, status = answered[1:] if answered is not None else (0.0, 0.0, 0)
                self._sendto(self._pack(step, x_m, f_e, int(status) | TargetStatus.REFUSED | TargetStatus.RUNNING))
                self._refused_since = False
            else:
                self._answered = (step, *self._apply(step, x_c, TargetStatus.FRESH))
            if flags & CommandFlag.END:
                summary.exit_reason = 'end of run'
                return
        summary.exit_reason = f'{self.max_steps} steps'

    def _end_reached(self, x_c: float, ticks_past_end: int) -> bool:
        """Real time, after the END command: whether the rig is where it says (or the target stops anyway).

        The END command's position is reached once the correction onto it has run out; a target
        ramping by itself, or held for the predictor's whole horizon past END, stops too.
        """
        assert self._accepted is not None
        return (
            x_c == self._accepted[1]
            or self.interlock.tripped is not None
            or ticks_past_end > self.predictor.config.horizon
        )

    def _serve_realtime(self) -> None:
        summary = self.summary
        while self.predictor.newest is None:
            self._poll(0.05)
            reason = self._idle()
            if reason is not None and self.predictor.newest is None:
                summary.exit_reason = reason
                return
        first = self.predictor.newest
        period = 1.0 / self.rig.sample_rate
        horizon = self.predictor.config.horizon
        past_end = 0  # ticks since the first one after the END command came
        start = time.perf_counter()
        for tick in range(self.max_steps):
            deadline = start + tick * period
            poll_until(deadline, self._poll)
            self._poll(0.0)  # a tick behind its deadline still takes what has come
            if time.perf_counter() - deadline > period:
                summary.deadline_misses += 1
            step = (first + tick) % SEQUENCE_MODULUS
            x_c, kind = self.predictor.tick(first + tick)
            if kind is TickKind.FAULT and self.interlock.tripped is None:
                self.interlock.trip(f'no command for {horizon + 1} ticks (prediction and hold horizon {horizon})')
            status = TargetStatus.CLOCK_MASTER | KIND_STATUS[kind]
            if self.predictor.correcting:
                status |= TargetStatus.CORRECTING
            self._apply(step, x_c, status)
            if self._flags & CommandFlag.END:
                if self._end_reached(x_c, past_end):
                    summary.exit_reason = 'end of run'
                    return
                past_end += 1
            else:
                past_end = 0
            reason = self._idle()
            if reason is not None:
                summary.exit_reason = reason
                return
        summary.exit_reason = f'{self.max_steps} steps'
