"""The bridge's UDP protocol, version 2: authenticated command and measurement packets (pure).

The bridge node (the host) sends one *command* packet per step to the real-time target
(Speedgoat, dSpace, LabVIEW RT, or ``riac-reference-target``); the target answers with
*measurement* packets: in lockstep mode one per command, in real-time mode one per tick of its
own clock (the target is the clock master; what it does each tick is :mod:`actuator_sim.bridge.predictor`).
Every field is little-endian, with no padding; a packet is one UDP datagram of exactly the size below.

Command packet, host -> target (40 bytes)

======  ====  =======  ==========  ==========================================================
offset  size  type     field       meaning
======  ====  =======  ==========  ==========================================================
0       4     char[4]  magic       ``RIAC`` (0x52 0x49 0x41 0x43)
4       1     uint8    version     protocol version, 2
5       1     uint8    kind        1 = command
6       2     uint16   flags       bit 0 RAMP: a safe-stop ramp step (the host has faulted);
                                   bit 1 ABORT: the host asks the target for its own reference
                                   abort now; bit 2 END: the run ended normally (last packet)
8       4     uint32   sequence    +1 per packet sent (wraps at 2^32)
12      4     uint32   step        the loop step index i this command belongs to
16      8     float64  x_c         command displacement, m
24      16    uint8    tag         HMAC-SHA256 of bytes 0-23 under the run's key, first 16 bytes
======  ====  =======  ==========  ==========================================================

Measurement packet, target -> host (68 bytes)

======  ====  =======  ==========  ==========================================================
offset  size  type     field       meaning
======  ====  =======  ==========  ==========================================================
0       4     char[4]  magic       ``RIAC``
4       1     uint8    version     2
5       1     uint8    kind        2 = measurement
6       2     uint16   status      :class:`TargetStatus` bits: 0 RUNNING; 1 INTERLOCK (the
                                   target's own interlock tripped); 2 SATURATED (an actuator
                                   limit acted this tick); 3 RAMPING (the target ramps to its
                                   safe position); 4 COMMAND_LATE (this tick's command had not
                                   come: PREDICTED or HELD); 5 CLOCK_MASTER (real-time mode);
                                   6 FRESH (this tick applied the command of its step);
                                   7 PREDICTED (extrapolated); 8 HELD (past the prediction
                                   horizon: the last value held); 9 CORRECTING (blending a
                                   prediction back onto the commands); 10 REFUSED (a command
                                   was refused since the last measurement)
8       4     uint32   sequence    +1 per packet sent
12      4     uint32   step        the step this measurement belongs to (lockstep: of the command
                                   answered; real time: the step of this tick of the clock)
16      8     float64  x_m         measured displacement (LVDT), m
24      8     float64  f_e         measured force (load cell), N
32      4     uint32   fresh       ticks so far that applied their own step's command
36      4     uint32   predicted   ticks so far with a predicted command
40      4     uint32   held        ticks so far with a held command
44      4     uint32   refused     commands refused so far (non-finite, past the stroke or rate)
48      4     uint32   lost        command packets missing so far (gaps in their sequence)
52      16    uint8    tag         HMAC-SHA256 of bytes 0-51 under the run's key, first 16 bytes
======  ====  =======  ==========  ==========================================================

The tag is HMAC-SHA256 (RFC 2104, FIPS 180-4) keyed with the run's key (16 to 64 bytes, from a
file of hexadecimal digits, :func:`load_key`), truncated to its first 16 bytes (RFC 2104 section
5; 128 bits): ``hmac.digest(key, packet[:-16], 'sha256')[:16]``. Simulink (Speedgoat), dSpace,
LabVIEW and C (OpenSSL, mbedTLS) have HMAC-SHA256. It replaces version 1's CRC-32: a tag that
checks catches every corruption a CRC catches, so no CRC remains.

A receiver drops, and counts by reason (:class:`DropReason`), every datagram that is from an
address other than its peer's, shorter or longer than its kind's size, with another magic,
version or kind, with a tag that does not check, or whose sequence number is not newer than the
last accepted one (a replay or duplicate, or out of order; serial-number arithmetic, so the
sequence may wrap). A dropped packet is never applied. A gap in the accepted sequence numbers
counts the packets lost in between.

Changes from version 1: the CRC-32 is replaced by the 16-byte HMAC tag (command 28 -> 40 bytes,
measurement 36 -> 68 bytes); the measurement carries the status bits FRESH, PREDICTED, HELD,
CORRECTING and REFUSED and the target's five counters; in real time its ``step`` is the step of
the tick (the target's clock), no longer the step of the latest command; the peer is configured
on both sides, never latched from the first sender.
"""

from __future__ import annotations

import hmac
import os
import random
import secrets
import socket
import struct
from enum import IntEnum, IntFlag, StrEnum
from pathlib import Path
from typing import Generic, TypeVar

#: The first four bytes of every packet.
MAGIC = b'RIAC'

#: The protocol version this module speaks.
VERSION = 2

#: Bytes of the HMAC-SHA256 tag kept (its first 16 of 32).
TAG_SIZE = 16

#: Bytes of a key: at least, at most, and of the key :func:`generate_key` makes.
KEY_MIN, KEY_MAX, KEY_SIZE = 16, 64, 32

_HEADER = struct.Struct('<4sBBHII')
_COMMAND = struct.Struct('<4sBBHIId')
_MEASUREMENT = struct.Struct('<4sBBHIIddIIIII')

#: Bytes of a command packet.
COMMAND_SIZE = _COMMAND.size + TAG_SIZE
#: Bytes of a measurement packet.
MEASUREMENT_SIZE = _MEASUREMENT.size + TAG_SIZE

#: Sequence and step numbers (and the counters) are uint32.
SEQUENCE_MODULUS = 1 << 32

#: A receive buffer large enough for any datagram (longer ones are truncated, and counted as long).
MAX_DATAGRAM = 2048

Address = tuple[str, int]


class Kind(IntEnum):
    """The packet kinds (byte 5)."""

    COMMAND = 1
    MEASUREMENT = 2


class CommandFlag(IntFlag):
    """Bits of a command packet's ``flags``."""

    RAMP = 1
    ABORT = 2
    END = 4


class TargetStatus(IntFlag):
    """Bits of a measurement packet's ``status``."""

    RUNNING = 1
    INTERLOCK = 2
    SATURATED = 4
    RAMPING = 8
    COMMAND_LATE = 16
    CLOCK_MASTER = 32
    FRESH = 64
    PREDICTED = 128
    HELD = 256
    CORRECTING = 512
    REFUSED = 1024


class DropReason(StrEnum):
    """Why a received datagram was dropped (the counter names of :class:`LinkStats`)."""

    ADDRESS = 'address'
    SHORT = 'short'
    LONG = 'long'
    MAGIC = 'magic'
    VERSION = 'version'
    KIND = 'kind'
    TAG = 'tag'
    DUPLICATE = 'duplicate'
    OUT_OF_ORDER = 'out_of_order'
    STEP = 'step'
    """Valid on the wire, but for a step the receiver never sent or no longer waits for."""


class PacketError(ValueError):
    """A datagram that is not a valid packet of the expected kind."""

    def __init__(self, reason: DropReason, detail: str) -> None:
        self.reason = reason
        super().__init__(f'{reason.value}: {detail}')


# --- the key ---------------------------------------------------------------------------------------
class Key:
    """The run's secret key; its ``repr`` and ``str`` never show it (so no log or dump holds it).

    Parameters
    ----------
    secret : bytes
        :data:`KEY_MIN` to :data:`KEY_MAX` bytes.

    Raises
    ------
    ValueError
        When the key is shorter or longer.
    """

    __slots__ = ('_secret',)

    def __init__(self, secret: bytes) -> None:
        if not KEY_MIN <= len(secret) <= KEY_MAX:
            raise ValueError(f'a key has {KEY_MIN} to {KEY_MAX} bytes, not {len(secret)}')
        self._secret = bytes(secret)

    def tag(self, data: bytes | bytearray | memoryview) -> bytes:
        """The truncated HMAC-SHA256 of ``data``."""
        return hmac.digest(self._secret, data, 'sha256')[:TAG_SIZE]

    def hex(self) -> str:
        """The key as hexadecimal digits (what a key file holds)."""
        return self._secret.hex()

    def __repr__(self) -> str:
        return f'Key(<{len(self._secret)} bytes>)'

    __str__ = __repr__


def generate_key() -> Key:
    """A new random key of :data:`KEY_SIZE` bytes (``secrets``), for one run."""
    return Key(secrets.token_bytes(KEY_SIZE))


def load_key(path: str | Path, *, key: str = '--key-file') -> Key:
    """The key in the file ``path``: hexadecimal digits (whitespace ignored), 16 to 64 bytes.

    Raises
    ------
    ValueError
        Naming ``key`` and the file when it cannot be read or does not hold such a key (the
        message never contains the file's content).
    """
    try:
        text = Path(path).read_text(encoding='ascii')
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'{key}: {str(path)!r} cannot be read as a key file ({type(exc).__name__})') from None
    digits = ''.join(text.split())
    try:
        secret = bytes.fromhex(digits)
    except ValueError:
        secret = b''
    if not KEY_MIN <= len(secret) <= KEY_MAX or len(digits) != 2 * len(secret):
        raise ValueError(
            f'{key}: {str(path)!r} does not hold a key: expected {2 * KEY_MIN} to {2 * KEY_MAX} hexadecimal digits'
        )
    return Key(secret)


def key_file_exposure(path: str | Path, *, key: str = '--key-file') -> str | None:
    """A warning when the key file ``path`` can be read or written by others than its owner; None if not.

    As ssh says of a private key: anyone who can read the key can command the rig. The file is
    still used (a lab's shared account may need it so); the warning names the file, its mode and the fix.
    """
    try:
        mode = Path(path).stat().st_mode & 0o777
    except OSError:
        return None
    if not mode & 0o077:
        return None
    return f'{key}: {str(path)!r} is open to others than its owner (mode {mode:04o}): chmod 600 {path}'


def write_key(path: str | Path, key: Key) -> Path:
    """Write ``key`` to a new file ``path`` readable by its owner only (mode 0600); the path."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, 'w', encoding='ascii') as out:
        out.write(key.hex() + '\n')
    return Path(path)


# --- packets ---------------------------------------------------------------------------------------
class CommandPacket:
    """The fields of a command packet (mutable, reused by a receiver)."""

    __slots__ = ('flags', 'sequence', 'step', 'x_c')

    def __init__(self, sequence: int = 0, step: int = 0, x_c: float = 0.0, flags: int = 0) -> None:
        self.sequence = sequence
        self.step = step
        self.x_c = x_c
        self.flags = flags

    def __repr__(self) -> str:
        return f'CommandPacket(sequence={self.sequence}, step={self.step}, x_c={self.x_c!r}, flags={self.flags})'


class TickCounters:
    """The target's counters a measurement carries (ticks fresh, predicted, held; commands refused, lost)."""

    __slots__ = ('fresh', 'held', 'lost', 'predicted', 'refused')

    def __init__(self, fresh: int = 0, predicted: int = 0, held: int = 0, refused: int = 0, lost: int = 0) -> None:
        self.fresh = fresh
        self.predicted = predicted
        self.held = held
        self.refused = refused
        self.lost = lost

    def as_tuple(self) -> tuple[int, int, int, int, int]:
        """(fresh, predicted, held, refused, lost), each modulo 2^32 as on the wire."""
        m = SEQUENCE_MODULUS
        return (self.fresh % m, self.predicted % m, self.held % m, self.refused % m, self.lost % m)

    def __repr__(self) -> str:
        return 'TickCounters({})'.format(', '.join(f'{name}={getattr(self, name)}' for name in COUNTER_NAMES))


#: The counters' names, in their order on the wire.
COUNTER_NAMES = ('fresh', 'predicted', 'held', 'refused', 'lost')


class MeasurementPacket:
    """The fields of a measurement packet (mutable, reused by a receiver)."""

    __slots__ = ('counters', 'f_e', 'sequence', 'status', 'step', 'x_m')

    def __init__(
        self,
        sequence: int = 0,
        step: int = 0,
        x_m: float = 0.0,
        f_e: float = 0.0,
        status: int = 0,
        counters: TickCounters | None = None,
    ) -> None:
        self.sequence = sequence
        self.step = step
        self.x_m = x_m
        self.f_e = f_e
        self.status = status
        self.counters = counters if counters is not None else TickCounters()

    def __repr__(self) -> str:
        return (
            f'MeasurementPacket(sequence={self.sequence}, step={self.step}, x_m={self.x_m!r}, '
            f'f_e={self.f_e!r}, status={self.status}, counters={self.counters!r})'
        )


# --- encoding --------------------------------------------------------------------------------------
def pack_command_into(buffer: bytearray, key: Key, sequence: int, step: int, x_c: float, flags: int = 0) -> None:
    """Write a command packet into ``buffer`` (at least :data:`COMMAND_SIZE` bytes), tag included."""
    _COMMAND.pack_into(buffer, 0, MAGIC, VERSION, Kind.COMMAND, flags, sequence, step, x_c)
    buffer[_COMMAND.size : COMMAND_SIZE] = key.tag(memoryview(buffer)[: _COMMAND.size])


def pack_measurement_into(
    buffer: bytearray,
    key: Key,
    sequence: int,
    step: int,
    x_m: float,
    f_e: float,
    status: int = 0,
    counters: TickCounters | None = None,
) -> None:
    """Write a measurement packet into ``buffer`` (at least :data:`MEASUREMENT_SIZE` bytes), tag included."""
    counts = counters.as_tuple() if counters is not None else (0, 0, 0, 0, 0)
    _MEASUREMENT.pack_into(buffer, 0, MAGIC, VERSION, Kind.MEASUREMENT, status, sequence, step, x_m, f_e, *counts)
    buffer[_MEASUREMENT.size : MEASUREMENT_SIZE] = key.tag(memoryview(buffer)[: _MEASUREMENT.size])


def encode_command(key: Key, sequence: int, step: int, x_c: float, flags: int = 0) -> bytes:
    """A command packet as bytes."""
    buffer = bytearray(COMMAND_SIZE)
    pack_command_into(buffer, key, sequence, step, x_c, flags)
    return bytes(buffer)


def encode_measurement(
    key: Key, sequence: int, step: int, x_m: float, f_e: float, status: int = 0, counters: TickCounters | None = None
) -> bytes:
    """A measurement packet as bytes."""
    buffer = bytearray(MEASUREMENT_SIZE)
    pack_measurement_into(buffer, key, sequence, step, x_m, f_e, status, counters)
    return bytes(buffer)


# --- decoding --------------------------------------------------------------------------------------
_SIZES = {Kind.COMMAND: COMMAND_SIZE, Kind.MEASUREMENT: MEASUREMENT_SIZE}


def check_datagram(data: bytes | bytearray | memoryview, kind: Kind, key: Key) -> DropReason | None:
    """Why ``data`` is not a well-formed, authentic packet of ``kind`` (None if it is); sequence not checked."""
    size = _SIZES[kind]
    length = len(data)
    if length < size:
        return DropReason.SHORT
    if length > size:
        return DropReason.LONG
    magic, version, packet_kind, _bits, _sequence, _step = _HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        return DropReason.MAGIC
    if version != VERSION:
        return DropReason.VERSION
    if packet_kind != kind:
        return DropReason.KIND
    view = memoryview(data)
    if not hmac.compare_digest(key.tag(view[: size - TAG_SIZE]), view[size - TAG_SIZE : size]):
        return DropReason.TAG
    return None


def _unpack_command(data: bytes | bytearray | memoryview, out: CommandPacket) -> None:
    _magic, _version, _kind, out.flags, out.sequence, out.step, out.x_c = _COMMAND.unpack_from(data, 0)


def _unpack_measurement(data: bytes | bytearray | memoryview, out: MeasurementPacket) -> None:
    counters = out.counters
    (
        _magic,
        _version,
        _kind,
        out.status,
        out.sequence,
        out.step,
        out.x_m,
        out.f_e,
        counters.fresh,
        counters.predicted,
        counters.held,
        counters.refused,
        counters.lost,
    ) = _MEASUREMENT.unpack_from(data, 0)


def _check_or_raise(data: bytes | bytearray | memoryview, kind: Kind, key: Key) -> None:
    reason = check_datagram(data, kind, key)
    if reason is not None:
        raise PacketError(reason, f'not a {kind.name.lower()} packet ({len(data)} bytes)')


def decode_command(data: bytes | bytearray | memoryview, key: Key) -> CommandPacket:
    """The command packet in ``data``; raises :class:`PacketError` with the reason it would be dropped for."""
    _check_or_raise(data, Kind.COMMAND, key)
    out = CommandPacket()
    _unpack_command(data, out)
    return out


def decode_measurement(data: bytes | bytearray | memoryview, key: Key) -> MeasurementPacket:
    """The measurement packet in ``data``; raises :class:`PacketError` with the reason it would be dropped for."""
    _check_or_raise(data, Kind.MEASUREMENT, key)
    out = MeasurementPacket()
    _unpack_measurement(data, out)
    return out


def sequence_newer(sequence: int, last: int) -> bool:
    """Is ``sequence`` after ``last`` (serial-number arithmetic on uint32, RFC 1982)?"""
    difference = (sequence - last) % SEQUENCE_MODULUS
    return 0 < difference < SEQUENCE_MODULUS // 2


# --- receiving -------------------------------------------------------------------------------------
class LinkStats:
    """Counters of one direction of the link: packets accepted, lost (sequence gaps), dropped by reason."""

    def __init__(self) -> None:
        self.drops: dict[DropReason, int] = dict.fromkeys(DropReason, 0)
        self.accepted = 0
        self.lost = 0

    def reset(self) -> None:
        """All counters to zero."""
        for reason in self.drops:
            self.drops[reason] = 0
        self.accepted = 0
        self.lost = 0

    def drop(self, reason: DropReason) -> None:
        """Count one dropped datagram."""
        self.drops[reason] += 1

    @property
    def dropped(self) -> int:
        """Datagrams dropped, for every reason."""
        return sum(self.drops.values())

    def as_dict(self, prefix: str = 'link.') -> dict[str, int]:
        """``{prefix}accepted``, ``lost``, ``dropped`` and one ``{prefix}drop.<reason>`` per reason (for ``status``)."""
        out = {f'{prefix}accepted': self.accepted, f'{prefix}lost': self.lost, f'{prefix}dropped': self.dropped}
        out.update({f'{prefix}drop.{reason.value}': count for reason, count in self.drops.items()})
        return out


PacketT = TypeVar('PacketT', CommandPacket, MeasurementPacket)


class PacketFilter(Generic[PacketT]):
    """Accept the authentic, new packets of one kind from one peer; count and drop the rest.

    Parameters
    ----------
    kind : Kind
        What this receiver expects.
    peer : (host, port)
        The only address packets are accepted from (a numeric address, as ``recvfrom`` gives it).
    key : Key
        The run's key (every packet's tag must check).
    stats : LinkStats, optional
        Where to count (a new one by default).

    Attributes
    ----------
    packet : CommandPacket or MeasurementPacket
        The last accepted packet (overwritten in place by :meth:`accept`).
    last_gap : int
        Packets lost just before the last accepted one (a gap in the sequence numbers).
    """

    packet: PacketT

    def __init__(self, kind: Kind, peer: Address, key: Key, stats: LinkStats | None = None) -> None:
        self.kind = kind
        self.peer = peer
        self.key = key
        self.stats = stats if stats is not None else LinkStats()
        self.last_sequence: int | None = None
        self.last_gap = 0

    def accept(self, data: bytes | bytearray | memoryview, address: Address) -> bool:
        """Validate one datagram; on True its fields are in :attr:`packet`."""
        stats = self.stats
        peer = self.peer
        if address[0] != peer[0] or address[1] != peer[1]:
            stats.drop(DropReason.ADDRESS)
            return False
        reason = check_datagram(data, self.kind, self.key)
        if reason is not None:
            stats.drop(reason)
            return False
        sequence = _HEADER.unpack_from(data, 0)[4]
        last = self.last_sequence
        if last is not None and not sequence_newer(sequence, last):
            stats.drop(DropReason.DUPLICATE if sequence == last else DropReason.OUT_OF_ORDER)
            return False
        self._unpack(data)
        self.last_gap = 0 if last is None else (sequence - last - 1) % SEQUENCE_MODULUS
        stats.lost += self.last_gap
        self.last_sequence = sequence
        stats.accepted += 1
        return True

    def _unpack(self, data: bytes | bytearray | memoryview) -> None:
        raise NotImplementedError


class CommandFilter(PacketFilter[CommandPacket]):
    """The target's receiver: command packets."""

    def __init__(self, peer: Address, key: Key, stats: LinkStats | None = None) -> None:
        self.packet = CommandPacket()
        super().__init__(Kind.COMMAND, peer, key, stats)

    def _unpack(self, data: bytes | bytearray | memoryview) -> None:
        _unpack_command(data, self.packet)


class MeasurementFilter(PacketFilter[MeasurementPacket]):
    """The host's (bridge's) receiver: measurement packets."""

    def __init__(self, peer: Address, key: Key, stats: LinkStats | None = None) -> None:
        self.packet = MeasurementPacket()
        super().__init__(Kind.MEASUREMENT, peer, key, stats)

    def _unpack(self, data: bytes | bytearray | memoryview) -> None:
        _unpack_measurement(data, self.packet)


def parse_address(text: str, *, key: str = 'address') -> Address:
    """``'HOST:PORT'`` as ``(host, port)``.

    Raises
    ------
    ValueError
        Naming ``key`` when the text is not of that form or the port is not in 0-65535.
    """
    host, sep, port = text.rpartition(':')
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f'{key}: {text!r} is not HOST:PORT with a port in 0-65535')
    return host, int(port)


#: Where :func:`free_port` looks: below Linux's default ephemeral range (32768-60999), so no socket bound
#: to port 0 meanwhile (a target's, a test's) can be handed the port between choosing it and binding it.
FIXED_PORTS = range(20000, 32768)
#: RTPS (DDS) uses ports 7400 + 250 * domain + [0, 2 * participants + 11]; offsets past this stay clear of it.
_RTPS_BASE, _RTPS_DOMAIN_GAIN, _RTPS_CLEAR = 7400, 250, 150


def free_port(host: str = '127.0.0.1', *, seed: int | None = None) -> int:
    """A UDP port on ``host`` that is free now, outside the ephemeral range and every DDS domain's ports.

    The port is chosen at random (``seed`` for a repeatable choice) among :data:`FIXED_PORTS`; raises
    :class:`OSError` when none of a few hundred tries is free.
    """
    chooser = random.Random(seed)
    candidates = [p for p in FIXED_PORTS if (p - _RTPS_BASE) % _RTPS_DOMAIN_GAIN >= _RTPS_CLEAR]
    for port in chooser.sample(candidates, 400):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind((host, port))
            except OSError:
                continue
            return port
    raise OSError(f'no free UDP port on {host} among {FIXED_PORTS.start}-{FIXED_PORTS.stop - 1}')
