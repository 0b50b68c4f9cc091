"""The serialized form (CDR) of the loop topics' JointState and of ``/clock``, without rclpy message objects.

A node publishes the bytes of :class:`JointStateEncoder` and subscribes with ``raw=True``, handing
the bytes to :func:`decode_joint_state`: building and reading rclpy message objects (a JointState
with its Header and Time) costs several times more than the struct packing here.

The layout is plain CDR (XCDR1), little endian, as Fast DDS and rosbags write it: a 4-byte
encapsulation header ``00 01 00 00``, then the fields in order, each aligned to its own size
(relative to the end of the header): ``header.stamp`` (int32 sec, uint32 nanosec),
``header.frame_id`` (uint32 length with the terminating NUL, the bytes, NUL), ``name`` (uint32
count, then each string as ``frame_id``), then ``position``, ``velocity`` and ``effort`` (each a
uint32 count, then the float64 values aligned to 8; an empty array has no alignment padding).
Padding bytes are zeros (rclpy leaves them uninitialized), so the bytes equal rosbags'
``serialize_cdr`` of the same message. The step convention is :mod:`riac_msgs_py.stepping`'s.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

from riac_msgs_py.stepping import FRAME_ID, step_from_stamp, step_stamp

#: The encapsulation header of little-endian plain CDR.
ENCAPSULATION = b'\x00\x01\x00\x00'

_HEADER = len(ENCAPSULATION)
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_CLOCK = struct.Struct('<4siI')
#: float64 array structs by length, made once (a format string per array costs more than the unpacking).
_DOUBLES: dict[int, struct.Struct] = {}


class JointStateValues(NamedTuple):
    """What a loop message says: its step index and its arrays."""

    step: int
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def _padding(offset: int, alignment: int) -> int:
    return -offset % alignment


def _array_fields(offset: int, counts: Sequence[int]) -> str:
    """The struct fields of float64 arrays of ``counts`` values from ``offset`` on (past the header).

    Each is its uint32 count, 4-aligned, then its values, 8-aligned (an empty one has no padding).
    """
    fields = ''
    for count in counts:
        pad = _padding(offset, 4)
        offset += pad + 4
        fields += f'{pad}xI'
        if count:
            pad = _padding(offset, 8)
            offset += pad + 8 * count
            fields += f'{pad}x{count}d'
    return fields


def _string(text: str, offset: int) -> bytes:
    """A CDR string at ``offset`` (4-aligned): length with the NUL, bytes, NUL."""
    data = text.encode() + b'\0'
    return bytes(_padding(offset, 4)) + _U32.pack(len(data)) + data


class JointStateEncoder:
    """The serialized JointState of one publisher: fixed joint names, one step's stamp and values.

    Parameters
    ----------
    names : sequence of str
        The joint names of every message (``riac_msgs_py.topics.JOINT_NAMES``).
    sample_rate : float
        Step rate, Hz (the stamp of step i is i / sample_rate).
    effort : bool
        Whether the messages carry an effort (a force, N) for each joint; without, the effort
        array is empty, JointState's way of saying that a field is not available.
    """

    def __init__(self, names: Sequence[str], sample_rate: float, *, effort: bool = True) -> None:
        self.names = tuple(names)
        self.sample_rate = sample_rate
        self.effort = effort
        self._zeros = (0.0,) * len(self.names)
        # The name sequence starts 4-aligned, so its bytes are the same whatever precedes it.
        block = _U32.pack(len(self.names))
        for name in self.names:
            block += _string(name, len(block))
        self._names = block
        self._frame_id = FRAME_ID.encode()
        self._layout = self._make_layout(len(self._frame_id))

    def _make_layout(self, frame_id_length: int) -> struct.Struct:
        """The struct of a message whose ``frame_id`` has ``frame_id_length`` bytes (without the NUL)."""
        n = len(self.names)
        offset = 12 + frame_id_length + 1
        pad = _padding(offset, 4)
        offset += pad + len(self._names)
        fields = f'<4siII{frame_id_length + 1}s{pad}x{len(self._names)}s'
        return struct.Struct(fields + _array_fields(offset, (n, n, n if self.effort else 0)))

    def encode(
        self,
        step: int,
        position: Sequence[float],
        velocity: Sequence[float] | None = None,
        effort: Sequence[float] | None = None,
    ) -> bytes:
        """The CDR bytes of step ``step``'s message.

        Parameters
        ----------
        step : int
            The step index (the stamp is its sim time; ``header.frame_id`` is :data:`FRAME_ID`).
        position, velocity, effort : sequence of float
            As many values as joint names each; velocity and effort default to zeros. Without
            effort (the encoder's ``effort`` False) none may be given.

        Raises
        ------
        struct.error
            If an array has not as many values as there are joint names, or an effort is given
            to an encoder without.
        """
        frame = self._frame_id
        sec, nanosec = step_stamp(step, self.sample_rate)
        n = len(self._zeros)
        if velocity is None:
            velocity = self._zeros
        if not self.effort:
            if effort:
                raise struct.error("this encoder's messages carry no effort")
            effort = ()
        elif effort is None:
            effort = self._zeros
        return self._layout.pack(
            ENCAPSULATION,
            sec,
            nanosec,
            len(frame) + 1,
            frame,
            self._names,
            n,
            *position,
            n,
            *velocity,
            len(effort),
            *effort,
        )


class JointStateDecoder:
    """Read the messages of one loop topic: those in the layout of its :class:`JointStateEncoder` in one unpacking.

    A message of another layout (other joint names or counts, another ``frame_id``, such as the
    step index of bags written before :data:`riac_msgs_py.stepping.FRAME_ID`) is read by
    :func:`decode_joint_state`, with the same result. Padding bytes, which rclpy leaves
    uninitialized, and the bytes Fast DDS adds after the message are not looked at.

    Parameters
    ----------
    names, sample_rate, effort
        As the topic's :class:`JointStateEncoder`'s.
    """

    def __init__(self, names: Sequence[str], sample_rate: float, *, effort: bool = True) -> None:
        self.sample_rate = sample_rate
        n = len(names)
        m = n if effort else 0
        frame = FRAME_ID.encode() + b'\0'
        # the header skipped, then: sec, nanosec, frame_id (length, bytes), the name count, each name
        fields = f'<{_HEADER}xiII{len(frame)}s'
        fixed: list[object] = [len(frame), frame]
        offset = 12 + len(frame)  # past the header, as CDR aligns
        for text in (None, *(name.encode() + b'\0' for name in names)):
            pad = _padding(offset, 4)
            fields += f'{pad}xI'
            offset += pad + 4
            if text is None:
                fixed.append(n)
            else:
                fields += f'{len(text)}s'
                offset += len(text)
                fixed += [len(text), text]
        self._layout = struct.Struct(fields + _array_fields(offset, (n, n, m)))
        self._fixed = tuple(fixed)
        first = 2 + len(fixed)  # the position count's index in the unpacked values
        self._spans = (first, first + 1 + n, first + 2 + 2 * n)  # each array's count
        self._counts = (n, n, m)

    def decode(self, raw: bytes) -> JointStateValues:
        """The step index and arrays of ``raw``, as :func:`decode_joint_state` gives them.

        Raises
        ------
        ValueError
            As :func:`decode_joint_state`.
        """
        layout = self._layout
        if len(raw) >= layout.size and raw[:2] == ENCAPSULATION[:2]:
            values = layout.unpack_from(raw)
            p, v, e = self._spans
            if values[2:p] == self._fixed and (values[p], values[v], values[e]) == self._counts:
                return JointStateValues(
                    step_from_stamp(values[0], values[1], self.sample_rate),
                    values[p + 1 : v],
                    values[v + 1 : e],
                    values[e + 1 :],
                )
        return decode_joint_state(raw, self.sample_rate)


def decode_joint_state(raw: bytes, sample_rate: float) -> JointStateValues:
    """The step index and arrays of a serialized JointState (little-endian CDR).

    Parameters
    ----------
    raw : bytes
        The serialized message.
    sample_rate : float
        Step rate of the run, Hz: the step is round(stamp x sample_rate) (:mod:`riac_msgs_py.stepping`).

    Raises
    ------
    ValueError
        If ``raw`` is not little-endian CDR or is too short.
    """
    if raw[:2] != ENCAPSULATION[:2]:
        raise ValueError(f'not little-endian CDR (encapsulation {bytes(raw[:4]).hex()})')
    try:
        sec, nanosec = _STAMP.unpack_from(raw, _HEADER)
        step = step_from_stamp(sec, nanosec, sample_rate)
        (length,) = _U32.unpack_from(raw, _HEADER + 8)
        offset = 12 + length
        offset += _padding(offset, 4)
        (count,) = _U32.unpack_from(raw, _HEADER + offset)
        offset += 4
        for _name in range(count):
            offset += _padding(offset, 4)
            (length,) = _U32.unpack_from(raw, _HEADER + offset)
            offset += 4 + length
        arrays = []
        for _array in range(3):
            offset += _padding(offset, 4)
            (count,) = _U32.unpack_from(raw, _HEADER + offset)
            offset += 4
            if count:
                offset += _padding(offset, 8)
            doubles = _DOUBLES.get(count) or _DOUBLES.setdefault(count, struct.Struct(f'<{count}d'))
            arrays.append(doubles.unpack_from(raw, _HEADER + offset))
            offset += 8 * count
    except struct.error as exc:
        raise ValueError(f'truncated JointState ({len(raw)} bytes): {exc}') from exc
    return JointStateValues(step, arrays[0], arrays[1], arrays[2])


def encode_clock(step: int, sample_rate: float) -> bytes:
    """The CDR bytes of the ``/clock`` message (rosgraph_msgs/Clock) of step ``step``."""
    sec, nanosec = step_stamp(step, sample_rate)
    return _CLOCK.pack(ENCAPSULATION, sec, nanosec)
