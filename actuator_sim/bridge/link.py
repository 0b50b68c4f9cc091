"""The host side of the bridge link: a UDP socket to the real-time target (no rclpy).

:class:`BridgeLink` sends the command packets of :mod:`actuator_sim.bridge.protocol` and takes the
target's measurement packets, dropping and counting every invalid one. It is what the ``bridge``
node drives each step, and what runs the safe-stop ramp after a fault:

- :meth:`BridgeLink.exchange`: send command i, then wait up to ``bridge.link_timeout`` for the
  measurement of step i (lockstep: the target's answer, the command resent every
  ``link_timeout / (lost_limit + 1)`` s while none comes, at most ``bridge.lost_limit`` times;
  real time: the measurement of the target's tick of step i, which may have come already when
  the host runs behind the target's clock; when it was lost the first later one stands in, and
  more than ``bridge.lost_limit`` measurements lost in a row is a link fault). None within the
  timeout is a link fault.
- :meth:`BridgeLink.poll`: take what has arrived (real time: the ticks between two steps, which
  keep the link watchdog fed).
- :meth:`BridgeLink.run_ramp`: send the interlock's safe-stop ramp, one command per sample period
  of wall-clock time, never two within one period (a late send delays the rest of the ramp, so it
  only ever slows it down), then a last packet flagged ``END``.

Every measurement a step uses passes :class:`Plausibility` first (the bridge node's check): x_m
within the LVDT's range, f_e within the load cell's, and x_m moving no faster than the rig can.
The run's key comes from the file ``bridge.key_file`` names; it is never logged or recorded.
"""

from __future__ import annotations

import errno
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import ClassVar

from actuator_sim.bridge.protocol import (
    COMMAND_SIZE,
    MAX_DATAGRAM,
    SEQUENCE_MODULUS,
    Address,
    CommandFlag,
    DropReason,
    Key,
    MeasurementFilter,
    MeasurementPacket,
    TargetStatus,
    load_key,
    pack_command_into,
    sequence_newer,
)
from actuator_sim.interlocks import Interlock
from riac_msgs_py.config import SampleRateSetting, setting
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.runtime_parameters import TimingModeSetting


class ForceSource(StrEnum):
    """Where the specimen force comes from when the bridge runs (``bridge.force_source``)."""

    TARGET = 'target'
    TOPIC = 'topic'


#: Real time: measurements kept by step for a host running behind the target's clock.
RING_SIZE = 4096

#: Seconds of a wait spent spinning rather than in select (select overshoots by ~100 us here).
SPIN = 2e-4


def poll_until(deadline: float, poll: Callable[[float], object]) -> None:
    """Call ``poll(timeout)`` until ``time.perf_counter()`` reaches ``deadline``: waits, then a short spin."""
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0.0:
            return
        poll(remaining - SPIN if remaining > 1.5 * SPIN else 0.0)


@dataclass(frozen=True)
class Plausibility:
    """What a measurement from the rig can be: ranges and the largest rate of x_m.

    Attributes
    ----------
    displacement : float
        The LVDT range, m: a larger ``|x_m|`` is implausible.
    force : float
        The load-cell range, N.
    rate : float
        m/s: ``|x_m[i] - x_m[j]| fs / (i - j)`` between two measurements used above it is implausible.
    sample_rate : float
        Hz.
    """

    displacement: float
    force: float
    rate: float
    sample_rate: float

    def check(self, x_m: float, f_e: float, step: int, last: tuple[int, float] | None) -> str | None:
        """Why ``x_m``, ``f_e`` of ``step`` are implausible after ``last`` (step, x_m), else None (NaN included)."""
        if not abs(x_m) <= self.displacement:
            return f'x_m {x_m!r} m of step {step} is outside the LVDT range +/- {self.displacement:g} m'
        if not abs(f_e) <= self.force:
            return f'f_e {f_e!r} N of step {step} is outside the load-cell range +/- {self.force:g} N'
        if last is not None and step > last[0]:
            rate = abs(x_m - last[1]) * self.sample_rate / (step - last[0])
            if rate > self.rate:
                return (
                    f'x_m moved {x_m - last[1]:+.6g} m from step {last[0]} to step {step} ({rate:.3g} m/s), '
                    f'faster than the rig can ({self.rate:g} m/s)'
                )
        return None


@dataclass(frozen=True)
class BridgeLinkConfig(SampleRateSetting, TimingModeSetting):
    """Validated link settings: the ``bridge.*`` keys (``sample_rate`` paces the safe-stop ramp).

    In real time (``timing.mode``) the target is the clock master. :attr:`target` and :attr:`bind`
    are the numeric addresses the host names resolve to.
    """

    NODE: ClassVar[str] = 'bridge'
    OWNS_SECTION: ClassVar[bool] = False

    target_host: str = setting('bridge.target_host', '127.0.0.1', 'address of the real-time target (IPv4 or host name)')
    target_port: int = setting('bridge.target_port', 25000, 'UDP port of the real-time target', low=1, high=65535)
    bind_host: str = setting(
        'bridge.bind_host', '127.0.0.1', "the bridge's own address, on the interface to the target"
    )
    bind_port: int = setting('bridge.bind_port', 0, "the bridge's own UDP port; 0: any free port", low=0, high=65535)
    link_timeout: float = setting(
        'bridge.link_timeout',
        0.5,
        'seconds without a valid measurement from the target before the link is a fault',
        low=1e-4,
    )
    force_source: ForceSource = setting(
        'bridge.force_source',
        ForceSource.TARGET,
        "target: the rig's load cell comes through the bridge, which publishes force (no mr_damper node); "
        'topic: another node publishes force',
        choices=ForceSource,
    )
    key_file: str = setting(
        'bridge.key_file',
        '',
        "file of the run's key, 32 to 128 hexadecimal digits (riac run writes one per run); required",
    )
    lost_limit: int = setting(
        'bridge.lost_limit',
        8,
        'datagrams lost in a row that the link tolerates (lockstep: resends of one command; real time: '
        'measurements missing) before it is a link fault',
        low=0,
        high=1024,
    )
    plausible_displacement: float = setting(
        'bridge.plausible.displacement', 0.125, 'LVDT range: the largest |x_m| believed, m', low=1e-9
    )
    plausible_force: float = setting(
        'bridge.plausible.force', 1.0e4, 'load-cell range: the largest |f_e| believed, N', low=1e-9
    )
    plausible_rate: float = setting(
        'bridge.plausible.rate',
        0.5,
        'the largest |dx_m/dt| the rig can show, m/s (its flow limit, plus LVDT noise times the sample rate)',
        low=1e-9,
    )

    @cached_property
    def target(self) -> Address:
        """The target's numeric address."""
        return (self._resolved('bridge.target_host'), self.target_port)

    @cached_property
    def bind(self) -> Address:
        """The bridge's own numeric address."""
        return (self._resolved('bridge.bind_host'), self.bind_port)

    @cached_property
    def key(self) -> Key:
        """The run's key, read from ``bridge.key_file`` (never shown: not in any message or repr).

        Raises
        ------
        ParameterError
            Naming ``bridge.key_file`` when it names no file or the file holds no key.
        """
        if not self.key_file:
            raise self.error('bridge.key_file', "a file holding the run's key (protocol v2)")
        try:
            return load_key(self.key_file, key='bridge.key_file')
        except ValueError as exc:
            raise self.error('bridge.key_file', '32 to 128 hexadecimal digits', str(exc)) from None

    @cached_property
    def plausibility(self) -> Plausibility:
        """What a measurement from the rig can be (``bridge.plausible.*``)."""
        return Plausibility(self.plausible_displacement, self.plausible_force, self.plausible_rate, self.sample_rate)

    def check(self) -> None:
        """Both host names resolve (the key is read, and refused, when the link is built)."""
        self.target  # noqa: B018 (resolve now, so that a bad name is refused at start)
        self.bind  # noqa: B018

    def _resolved(self, key: str) -> str:
        """The numeric IPv4 address of the host of ``key`` (``recvfrom`` gives numeric addresses).

        Raises
        ------
        ParameterError
            Naming ``key`` when the name does not resolve.
        """
        try:
            return socket.gethostbyname(self.value(key))
        except OSError as exc:
            raise self.error(key, 'an IPv4 address or a host name that resolves', str(exc)) from exc


def bind_error(config: BridgeLinkConfig, exc: OSError) -> ParameterError:
    """Why the bridge's own address cannot be bound, naming the address and the key that sets it.

    An address not of this machine (``EADDRNOTAVAIL``) is ``bridge.bind_host``'s; a port in use or
    not allowed (``EADDRINUSE``, ``EACCES``) and anything else is ``bridge.bind_port``'s.
    """
    host, port = config.bind
    reason = f'cannot bind {host}:{port}: {exc.strerror or exc}'
    if exc.errno == errno.EADDRNOTAVAIL:
        return config.error('bridge.bind_host', 'an address of this machine, on the interface to the target', reason)
    return config.error(
        'bridge.bind_port', f'a UDP port free on {host} (bridge.bind_host), or 0 for any free port', reason
    )


#: The ``bridge.*`` parameters, for the bridge node's schema.
BRIDGE_PARAMS = BridgeLinkConfig.declared_params()


class BridgeLink:
    """The bridge's socket and receiver; see the module docstring.

    Parameters
    ----------
    config : BridgeLinkConfig

    Raises
    ------
    ParameterError
        When the key file cannot be read, or the bridge's own address cannot be bound
        (:func:`bind_error`: naming the address and ``bridge.bind_port`` or ``bridge.bind_host``).

    Attributes
    ----------
    measurement : MeasurementPacket
        The measurement of the last :meth:`exchange` (overwritten in place).
    latest : MeasurementPacket
        The last valid measurement received, with the target's counters.
    stats : LinkStats
        Measurement packets accepted, lost, and dropped by reason.
    gap : int
        The most measurements lost in a row since the last :meth:`exchange`.
    sent, resent, substituted : int
        Command packets sent; of them, resent (lockstep); measurements of a step lost and stood in
        for by a later one (real time).
    late_ticks : int
        Measurements the target flagged ``COMMAND_LATE`` (real time: predicted or held).
    last_status : int
        :class:`TargetStatus` bits of the last valid measurement.
    last_step, last_sent_step : int
        The last step whose measurement came (by :meth:`exchange`), the last step sent.
    failure : str
        Why the last :meth:`exchange` failed.
    """

    def __init__(self, config: BridgeLinkConfig) -> None:
        self.config = config
        # The key first: a bad key file is refused before the port is taken (nothing is left bound).
        self.receiver = MeasurementFilter(config.target, config.key)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind(config.bind)
        except OSError as exc:
            self._socket.close()
            raise bind_error(config, exc) from exc
        self._socket.setblocking(False)
        self.stats = self.receiver.stats
        self.latest = self.receiver.packet
        self.measurement = MeasurementPacket()
        self._ring: dict[int, tuple[float, float, int]] = {}  # real time: step -> (x_m, f_e, status)
        self._send = bytearray(COMMAND_SIZE)
        self._receive = bytearray(MAX_DATAGRAM)
        self._view = memoryview(self._receive)
        self._sequence = 0
        self._lock = threading.Lock()
        self.sent = 0
        self.resent = 0
        self.substituted = 0
        self.late_ticks = 0
        self.last_status = 0
        self.last_valid: float | None = None
        self.last_step = -1
        self.last_sent_step = -1
        self.failure = ''
        self.gap = 0
        self.closed = False

    @property
    def address(self) -> Address:
        """The bridge's bound (host, port)."""
        host, port = self._socket.getsockname()[:2]
        return str(host), int(port)

    def close(self) -> None:
        """Close the socket (idempotent)."""
        with self._lock:
            if not self.closed:
                self.closed = True
                self._socket.close()

    # --- sending and receiving -----------------------------------------------------------------
    def send(self, step: int, x_c: float, flags: int = 0) -> bool:
        """Send one command packet; False if the socket refused it (or is closed)."""
        with self._lock:
            if self.closed:
                return False
            pack_command_into(self._send, self.config.key, self._sequence, step % SEQUENCE_MODULUS, x_c, flags)
            self._sequence = (self._sequence + 1) % SEQUENCE_MODULUS
            try:
                self._socket.sendto(self._send, self.config.target)
            except OSError:
                return False
            self.sent += 1
            self.last_sent_step = step
            return True

    def _drain(self, wanted: int | None) -> bool:
        """Read every waiting datagram; True if the measurement of wire step ``wanted`` came (lockstep)."""
        found = False
        realtime = self.config.realtime
        while True:
            try:
                count, address = self._socket.recvfrom_into(self._receive)
            except (BlockingIOError, InterruptedError):
                return found
            except OSError:  # ICMP port unreachable (no target yet) or a closed socket
                if self.closed:
                    return found
                continue
            if not self.receiver.accept(self._view[:count], address):
                continue
            packet = self.latest
            self.last_valid = time.perf_counter()
            self.last_status = packet.status
            if packet.status & TargetStatus.COMMAND_LATE:
                self.late_ticks += 1
            self.gap = max(self.gap, self.receiver.last_gap)
            if realtime:
                ring = self._ring
                ring[packet.step] = (packet.x_m, packet.f_e, packet.status)
                if len(ring) > RING_SIZE:
                    del ring[next(iter(ring))]
            elif (packet.step == wanted and not found) or (wanted is None and self._answers_newer(packet.step)):
                self._store(packet.x_m, packet.f_e, packet.status, packet.step)
                found = True
            else:  # lockstep: valid on the wire, but stale (a resent command's second answer) or never commanded
                self.stats.accepted -= 1
                self.stats.drop(DropReason.STEP)

    def _answers_newer(self, step: int) -> bool:
        """Outside an exchange (the ramp's packets): is wire step ``step`` after the measurement held, and sent?"""
        newest = self.last_sent_step % SEQUENCE_MODULUS
        held = self.measurement.step
        return sequence_newer(step, held) and (step == newest or sequence_newer(newest, step))

    def _store(self, x_m: float, f_e: float, status: int, step: int) -> None:
        measurement = self.measurement
        measurement.x_m, measurement.f_e, measurement.status, measurement.step = x_m, f_e, status, step
        measurement.sequence = self.latest.sequence
        measurement.counters = self.latest.counters

    def _from_ring(self, wanted: int) -> bool:
        """Real time: the measurement of ``wanted``, or of the first later step when it was lost."""
        ring = self._ring
        if not ring:
            return False
        entry = ring.get(wanted)
        step = wanted
        if entry is None:
            later = [s for s in ring if sequence_newer(s, wanted)]
            if not later:
                return False
            step = min(later, key=lambda s: (s - wanted) % SEQUENCE_MODULUS)
            entry = ring[step]
            self.substituted += 1
        for old in [s for s in ring if not sequence_newer(s, step)]:
            del ring[old]
        self._store(*entry, step)
        return True

    def poll(self, timeout: float = 0.0) -> None:
        """Wait up to ``timeout`` s for datagrams and take every one that has arrived."""
        if self.closed:
            return
        try:
            readable, _, _ = select.select([self._socket], [], [], max(0.0, timeout))
        except (OSError, ValueError):  # closed meanwhile
            return
        if readable:
            self._drain(None)

    def exchange(self, step: int, x_c: float, flags: int = 0) -> bool:
        """Send command ``step`` and wait for its measurement (in :attr:`measurement`); False on a link fault."""
        target = self.config.target
        if not self.send(step, x_c, flags):
            self.failure = f'command of step {step} could not be sent to {target[0]}:{target[1]}'
            return False
        wanted = step % SEQUENCE_MODULUS
        config = self.config
        timeout = config.link_timeout
        started = time.perf_counter()
        deadline = started + timeout
        retry = timeout / (config.lost_limit + 1)
        resend_at = started + retry
        while True:
            if self._drain(wanted) or (config.realtime and self._from_ring(wanted)):
                gap, self.gap = self.gap, 0
                if gap > config.lost_limit:
                    self.failure = (
                        f'{gap} measurements lost in a row before step {step} (bridge.lost_limit {config.lost_limit})'
                    )
                    return False
                self.last_step = step
                return True
            now = time.perf_counter()
            if now >= deadline or self.closed:
                self.failure = f'no valid measurement of step {step} within {timeout:g} s (link timeout)'
                return False
            if not config.realtime and now >= resend_at:  # lockstep: the command or its answer was lost
                self.send(step, x_c, flags)
                self.resent += 1
                resend_at = now + retry
            wait_until = deadline if config.realtime else min(deadline, resend_at)
            try:
                select.select([self._socket], [], [], wait_until - now)
            except (OSError, ValueError):  # closed meanwhile
                continue

    def silent_for(self) -> float:
        """Seconds since the last valid measurement (0 before the first)."""
        return 0.0 if self.last_valid is None else time.perf_counter() - self.last_valid

    # --- the safe-stop ramp ------------------------------------------------------------------
    def run_ramp(
        self,
        interlock: Interlock,
        first_step: int,
        stop: threading.Event | None = None,
        on_step: Callable[[int, float], None] | None = None,
    ) -> int:
        """Send the safe-stop ramp of a tripped ``interlock`` from step ``first_step`` on; the steps sent.

        The first packet repeats the interlock's current command (the last one the target may
        have), each next one is a ramp step, one per sample period at most, until the ramp is
        done (bounded by :meth:`Interlock.ramp_steps_bound`); the last is flagged ``END``. When
        ``stop`` is set before, the last packet asks the target for its own abort instead.
        ``on_step(step, x_c)`` is called after each ramp packet is sent.
        """
        if interlock.tripped is None:
            interlock.trip('safe-stop ramp')
        period = 1.0 / self.config.sample_rate
        x_c = interlock.x_c
        sent = 0
        for _ in range(interlock.ramp_steps_bound()):
            self.send(first_step + sent, x_c, CommandFlag.RAMP)
            sent_at = time.perf_counter()
            if on_step is not None:
                on_step(first_step + sent, x_c)
            sent += 1
            if interlock.ramp_done or (stop is not None and stop.is_set()) or self.closed:
                break
            x_c = interlock.ramp_step()
            poll_until(sent_at + period, self.poll)
        aborted = not interlock.ramp_done
        flags = CommandFlag.RAMP | CommandFlag.END | (CommandFlag.ABORT if aborted else 0)
        self.send(first_step + sent, interlock.x_c, flags)
        self.poll(0.0)
        return sent

    def end(self, step: int, x_c: float) -> None:
        """Tell the target the run ended normally (it holds ``x_c``)."""
        self.send(step, x_c, CommandFlag.END)
