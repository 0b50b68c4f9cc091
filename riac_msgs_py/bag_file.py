"""The process that writes a bag: messages in on stdin, an MCAP bag and its ``metadata.yaml`` out.

:class:`riac_msgs_py.bag.BagWriter` starts it (``python -m riac_msgs_py.bag_file``), so that the
MCAP encoding (rosbags' writer is Python, a few microseconds a message) and the file I/O hold no
GIL of the recording process: a composed run's executor and its real-time pacer run on, and on a
multi-core host the writing takes a core of its own.

The protocol, on this process's stdin:

- one :data:`FRAME` (kind :attr:`Frame.OPEN`, the length of what follows) and a pickled
  :class:`BagSpec` (the recording process and this one are the same installed code);
- then frames of kind :attr:`Frame.MESSAGE` (a topic's index in the spec, the log time in ns,
  the length of the serialized message that follows), :attr:`Frame.FLUSH` and :attr:`Frame.CLOSE`.

It answers on stdout, a line each: ``ok`` once the bag is open (``metadata.yaml`` written),
``flushed`` after each flush, ``closed`` at the end, or ``error`` and the error's errno, strerror
and file name as a JSON object (then it writes no more, and ends when its stdin does). The end of
stdin without :attr:`Frame.CLOSE` (the recording process died, even by SIGKILL) closes the bag as
:attr:`Frame.CLOSE` does, with every message that reached this process. SIGINT and SIGTERM are
ignored: Ctrl-C reaches the whole process group, and the recording process decides when the bag
ends. Killed itself (SIGKILL), it leaves the bag as of its last flush, which
:func:`riac_msgs_py.bag.read_run_bag` recovers.
"""

from __future__ import annotations

import json
import os
import pickle
import select
import signal
import struct
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import BinaryIO, Literal

import yaml
from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_typestore

#: rosbag2 format version of Jazzy; rosbags requires it to be named.
BAG_VERSION: Literal[9] = 9

#: The ``ros_distro`` a bag's metadata names (rosbags writes its own name there).
ROS_DISTRO = 'jazzy'

#: The metadata file of a rosbag2 bag.
METADATA = 'metadata.yaml'

#: The message types of the ROS 2 Jazzy distribution.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: A frame's header: kind, topic index, log time (ns), length of the bytes that follow.
FRAME = struct.Struct('<BHqI')

#: libyaml's safe dumper where PyYAML has it (every wheel and Debian's): the metadata is written at
#: every flush, and the pure-Python dumper took half of the writing's time.
SAFE_DUMPER: type[yaml.SafeDumper] = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)

#: Bytes read from stdin at a time.
READ_SIZE = 1 << 16


class Frame(IntEnum):
    """The kinds of frame on this process's stdin."""

    OPEN = 0
    MESSAGE = 1
    FLUSH = 2
    CLOSE = 3


@dataclass(frozen=True)
class BagSpec:
    """What a new bag holds: see :class:`riac_msgs_py.bag.BagWriter`'s parameters."""

    path: Path
    topics: Mapping[str, str]
    custom_data: Mapping[str, str] = field(default_factory=dict)
    qos: Mapping[str, Sequence[Qos]] = field(default_factory=dict)
    flush_period: float = 0.25


class BagFile:
    """An open MCAP bag: write messages, flush the pending chunk and the metadata, close.

    The pending chunk is written out and flushed to the operating system once a message's log time
    is ``flush_period`` s past the last flush (and by :meth:`flush`), with ``metadata.yaml``
    rewritten (atomically) for the messages written so far.

    Raises
    ------
    OSError
        When the bag cannot be written (e.g. ENOSPC), here or on any later call.
    """

    def __init__(self, spec: BagSpec) -> None:
        self.spec = spec
        self.path = spec.path
        self._writer = Writer(spec.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in spec.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        storage = self._writer.storage
        if not isinstance(storage, McapWriter):
            raise TypeError(f'{spec.path}: rosbags opened a {type(storage).__name__}, expected its McapWriter')
        self._storage: McapWriter = storage
        self.connections = [
            self._writer.add_connection(
                topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=tuple(spec.qos.get(topic, ()))
            )
            for topic, msgtype in spec.topics.items()
        ]
        # what metadata.yaml says of each topic beside its count: the same at every flush
        self._topic_metadata = [
            {
                'name': connection.topic,
                'type': connection.msgtype,
                'serialization_format': 'cdr',
                'offered_qos_profiles': dump_qos_v9(list(_offered(connection))),
                'type_description_hash': connection.digest,
            }
            for connection in self.connections
        ]
        self.written = [0] * len(self.connections)
        self._first_ns: int | None = None
        self._last_ns = 0
        self._flushed_ns = 0
        self.flush()

    def write(self, index: int, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Write one message of topic number ``index``; flush once its log time is a flush period on."""
        self._writer.write(self.connections[index], timestamp_ns, data)
        self.written[index] += 1
        if self._first_ns is None:
            self._first_ns = self._flushed_ns = timestamp_ns
        self._last_ns = max(self._last_ns, timestamp_ns)
        if timestamp_ns - self._flushed_ns >= self.spec.flush_period * 1e9:
            self.flush()

    def flush(self) -> None:
        """Write the pending chunk out to the operating system, then ``metadata.yaml``."""
        storage = self._storage
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        self._flushed_ns = self._last_ns
        self._write_metadata()

    def close(self) -> None:
        """Finish the bag: MCAP summary and footer, final metadata."""
        self._writer.close()
        self._write_metadata()

    def _write_metadata(self) -> None:
        """``metadata.yaml`` (rosbag2 version 9, Jazzy's) for the messages written so far, replaced atomically."""
        start = self._first_ns or 0
        duration = self._last_ns - start if self._first_ns is not None else 0
        total = sum(self.written)
        mcap_name = f'{self.path.name}.mcap'
        information = {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'relative_file_paths': [mcap_name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': total,
            'topics_with_message_count': [
                {'topic_metadata': metadata, 'message_count': count}
                for metadata, count in zip(self._topic_metadata, self.written, strict=True)
            ],
            'compression_format': '',
            'compression_mode': '',
            'files': [
                {
                    'path': mcap_name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': total,
                }
            ],
            'custom_data': dict(self.spec.custom_data) or None,
            'ros_distro': ROS_DISTRO,
        }
        target = self.path / METADATA
        scratch = target.with_suffix('.yaml.tmp')
        document = {'rosbag2_bagfile_information': information}
        scratch.write_text(yaml.dump(document, Dumper=SAFE_DUMPER, sort_keys=False), 'utf-8')
        scratch.replace(target)


def _offered(connection: Connection) -> Sequence[Qos]:
    ext = connection.ext
    return ext.offered_qos_profiles if isinstance(ext, ConnectionExtRosbag2) else ()


class FrameReader:
    """The frames of a stream, from its bytes as they come (a frame may span reads)."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, int, int, bytes]]:
        """The whole frames that ``data`` completes: (kind, index, timestamp_ns, payload) each."""
        buffer = self._buffer
        buffer += data
        frames = []
        offset = 0
        size = FRAME.size
        while len(buffer) - offset >= size:
            kind, index, timestamp, length = FRAME.unpack_from(buffer, offset)
            end = offset + size + length
            if len(buffer) < end:
                break
            frames.append((kind, index, timestamp, bytes(buffer[offset + size : end])))
            offset = end
        del buffer[:offset]
        return frames


def serve(source: BinaryIO, replies: BinaryIO) -> int:
    """Write the bag the frames of ``source`` describe, answering on ``replies``; the exit code."""
    fd = source.fileno()
    reader = FrameReader()
    bag: BagFile | None = None
    failed = False
    idle_flush = 0.25

    def reply(line: str) -> None:
        try:
            replies.write(line.encode() + b'\n')
            replies.flush()
        except (BrokenPipeError, ValueError):  # the recording process is gone: the bag still closes
            pass

    while True:
        ready, _, _ = select.select([fd], [], [], idle_flush)
        if not ready:  # idle: what is pending goes to disk
            if bag is not None and not failed:
                try:
                    bag.flush()
                except OSError as exc:
                    failed = True
                    reply(_error_line(exc))
            continue
        data = os.read(fd, READ_SIZE)
        frames = reader.feed(data) if data else [(Frame.CLOSE, 0, 0, b'')]
        for kind, index, timestamp, payload in frames:
            if failed and kind != Frame.CLOSE:
                continue
            try:
                if kind == Frame.OPEN:
                    spec = pickle.loads(payload)  # from the recording process: the same installed code
                    idle_flush = spec.flush_period
                    bag = BagFile(spec)
                    reply('ok')
                elif kind == Frame.MESSAGE and bag is not None:
                    bag.write(index, timestamp, payload)
                elif kind == Frame.FLUSH and bag is not None:
                    bag.flush()
                    reply('flushed')
                elif kind == Frame.CLOSE:
                    if bag is not None and not failed:
                        bag.close()
                    reply('closed')
                    return 0
            except OSError as exc:
                failed = True
                reply(_error_line(exc))


def _error_line(exc: OSError) -> str:
    """``error {"errno": ..., "strerror": ..., "filename": ...}`` on one line (see :func:`reply_error`)."""
    filename = exc.filename if isinstance(exc.filename, str) else None
    fields = {'errno': exc.errno, 'strerror': exc.strerror or str(exc), 'filename': filename}
    return f'error {json.dumps(fields)}'


def reply_error(line: str) -> OSError | None:
    """The OSError an ``error`` reply stands for (errno, strerror, file name as raised here); None if not one."""
    if not line.startswith('error '):
        return None
    try:
        fields = json.loads(line.removeprefix('error '))
        return OSError(int(fields['errno'] or 0), str(fields['strerror']), fields['filename'])
    except (ValueError, KeyError, TypeError):
        return OSError(0, line)


def main() -> int:
    """``python -m riac_msgs_py.bag_file``: serve stdin to stdout (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return serve(sys.stdin.buffer, sys.stdout.buffer)


if __name__ == '__main__':
    sys.exit(main())
