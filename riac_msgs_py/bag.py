"""rosbag2 bags of a run, written and read with rosbags (no rclpy needed).

Bags are MCAP, rosbag2 format version 9 (Jazzy's). The recorder hands in the serialized CDR
bytes that rclpy received, so what is stored is exactly what went over the wire.
"""

from __future__ import annotations

import itertools
import math
import os
import pickle
import select
import struct
import subprocess
import sys
import threading
import weakref
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from numpy.typing import NDArray
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, ReaderError

from riac_msgs_py.bag_file import FRAME, METADATA, TYPESTORE, BagSpec, Frame, reply_error
from riac_msgs_py.cdr import JointStateEncoder, decode_joint_state
from riac_msgs_py.errors import RiacError, yaml_error_parts
from riac_msgs_py.mcap_stream import StreamedMessage, stream_messages
from riac_msgs_py.stop_signals import process_ending
from riac_msgs_py.topics import JOINT_NAMES, RECORDED_TOPICS, Topic, carries_effort, floor_names

#: header.stamp (sec int32, nanosec uint32) right after the 4-byte CDR encapsulation.
_STAMP = struct.Struct('<iI')

#: custom_data key of a run bag that holds the run's sample rate (Hz).
SAMPLE_RATE_KEY = 'riac.sample_rate'

#: A bag's location as the reading functions take it: its directory (or its MCAP file), as a str or a path.
BagPath = str | os.PathLike[str]

#: Seconds of log time after which the writer flushes its pending chunk and the metadata.
FLUSH_PERIOD = 0.25

#: Bytes of MCAP per message beside its data: the message record's header (31) and its index entry (16).
MESSAGE_OVERHEAD = 47

#: Factor and bytes added to the messages' size in :func:`estimated_bag_size`.
SIZE_MARGIN, FIXED_SIZE = 1.25, 1 << 20


#: The recording side sends what it has queued this often (s): one write to the pipe per batch of
#: messages, a wake-up of its sender thread (and a GIL hand-over) per batch, not per message.
BATCH_PERIOD = 0.01

#: Seconds the writing process has to start and open the bag (interpreter, rosbags, the first metadata).
START_TIMEOUT = 60.0


class BagWriter:
    """Write serialized messages to a new MCAP bag, in a process of its own; the bag stays readable if either dies.

    The writing (MCAP encoding, file I/O) is done by :mod:`riac_msgs_py.bag_file` in a child
    process: :meth:`write` only queues a frame, and a sender thread passes the queue down a pipe
    every :data:`BATCH_PERIOD` s, so that neither a slow disk nor the encoding holds the caller (a
    composed run's executor) or its GIL. ``metadata.yaml`` is written at open and rewritten at
    every flush, with each topic's offered QoS profiles as rosbag2 writes them for Jazzy (so
    ``ros2 bag play`` replays with riac's QoS). The pending MCAP chunk is flushed to the operating
    system once a message's log time is ``flush_period`` s past the last flush, and after
    ``flush_period`` s without a message. If this process dies (even by SIGKILL), the writing
    process closes the bag with every message it had received; if that process is killed, the bag
    is as of its last flush, and :func:`read_run_bag` recovers it. An error of the writing process
    (ENOSPC) is raised by the next :meth:`write`, :meth:`flush` or :meth:`close`.

    Parameters
    ----------
    path : Path
        The bag directory; it must not exist yet.
    topics : mapping of str to str
        Resolved topic name (``/desired``) -> message type (``sensor_msgs/msg/JointState``).
    custom_data : mapping of str to str
        Stored in the bag's metadata (e.g. ``riac.sample_rate``).
    qos : mapping of str to sequence of Qos, optional
        Topic name -> the QoS profiles its publishers offer.
    flush_period : float
        Longest log-time span (s) of messages held in memory only.

    Raises
    ------
    FileExistsError
        If ``path`` exists.
    OSError
        When the bag cannot be written (e.g. ENOSPC), here or on any later write or flush.
    """

    def __init__(
        self,
        path: Path,
        topics: Mapping[str, str],
        custom_data: Mapping[str, str] | None = None,
        *,
        qos: Mapping[str, Sequence[Qos]] | None = None,
        flush_period: float = FLUSH_PERIOD,
    ) -> None:
        if path.exists():
            raise FileExistsError(f'{path} exists already, not overwriting.')
        self.path = path
        self.custom_data = dict(custom_data or {})
        self.flush_period = flush_period
        self.counts = dict.fromkeys(topics, 0)
        self.error: OSError | None = None
        self._index = {topic: number for number, topic in enumerate(topics)}
        self._frames: deque[bytes] = deque()
        self._wake = threading.Event()
        self._flushed = threading.Condition()
        self._flush_count = 0
        self._closed = False
        profiles = {topic: tuple(offered) for topic, offered in (qos or {}).items()}
        spec = BagSpec(path, dict(topics), self.custom_data, profiles, flush_period)
        # the package as this process imports it, wherever it is installed (a checkout, a colcon install)
        search = (str(Path(__file__).resolve().parent.parent), os.environ.get('PYTHONPATH'))
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, search)))
        self._process = subprocess.Popen(
            [sys.executable, '-m', 'riac_msgs_py.bag_file'], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env
        )
        pipe, replies = self._process.stdin, self._process.stdout
        assert pipe is not None
        assert replies is not None
        self._pipe, self._replies = pipe, replies
        opening = pickle.dumps(spec)
        _send(self._pipe, FRAME.pack(Frame.OPEN, 0, 0, len(opening)) + opening)
        ready, _, _ = select.select([self._replies], [], [], START_TIMEOUT)
        answer = self._replies.readline().decode(errors='replace').strip() if ready else 'no answer'
        if answer != 'ok':
            self._pipe.close()
            if not ready:
                self._process.kill()
            self._process.wait(timeout=START_TIMEOUT)
            raise reply_error(answer) or OSError(f'{path}: the bag writing process ended ({answer!r})')
        # The threads hold the writer weakly: one dropped unclosed is collected, and its writing process
        # then finishes the bag (as when this process dies).
        owner = weakref.ref(self)
        self._sender = threading.Thread(
            target=_send_batches, args=(owner, self._frames, self._wake, self._pipe), name=f'bag sender of {path}'
        )
        self._listener = threading.Thread(
            target=_listen, args=(owner, self._replies, self._flushed), name=f'bag replies of {path}'
        )
        self._sender.daemon = self._listener.daemon = True
        self._sender.start()
        self._listener.start()

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Queue one serialized message of ``topic`` received at ``timestamp_ns`` for the writing process.

        Raises
        ------
        OSError
            The writing process's error (e.g. ENOSPC), once it has had one; nothing is written after it.
        """
        if self.error is not None:
            raise self.error
        self._frames.append(FRAME.pack(Frame.MESSAGE, self._index[topic], timestamp_ns, len(data)) + data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Send everything queued; wait until the writing process has written it and the metadata out.

        Raises
        ------
        OSError
            The writing process's error, if it had one.
        """
        with self._flushed:
            wanted = self._flush_count + 1
            self._frames.append(FRAME.pack(Frame.FLUSH, 0, 0, 0))
            self._wake.set()
            while self._flush_count < wanted and self.error is None and self._listener.is_alive():
                self._flushed.wait(timeout=1.0)
        if self.error is not None:
            raise self.error

    def close(self) -> None:
        """Send what is queued, then have the bag finished (MCAP summary and footer, final metadata); safe twice.

        Raises
        ------
        OSError
            The writing process's error (the bag is then left as it is: it recovers).
        """
        if self._closed:
            return
        self._closed = True
        self._frames.append(FRAME.pack(Frame.CLOSE, 0, 0, 0))
        self._wake.set()
        self._sender.join()
        self._pipe.close()
        self._listener.join()
        code = self._process.wait()
        if code and self.error is None:
            how = process_ending(code)
            self.error = OSError(f'{self.path}: the bag writing process ended {how} (it recovers to its last flush)')
        if self.error is not None:
            raise self.error

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _send(pipe: IO[bytes], data: bytes) -> None:
    try:
        pipe.write(data)
        pipe.flush()
    except (BrokenPipeError, ValueError):  # the writing process ended (its reply says why)
        pass


def _send_batches(owner: weakref.ref[BagWriter], frames: deque[bytes], wake: threading.Event, pipe: IO[bytes]) -> None:
    """A writer's sender thread: every :data:`BATCH_PERIOD` s (or when woken), pass the queued frames on.

    It ends once it has sent a close: the writer's, or its own once the writer is gone unclosed.
    """
    while True:
        wake.wait(BATCH_PERIOD)
        wake.clear()
        gone = owner() is None
        if gone:
            frames.append(FRAME.pack(Frame.CLOSE, 0, 0, 0))
        batch = []
        while frames:
            batch.append(frames.popleft())
        if batch:
            _send(pipe, b''.join(batch))
            if batch[-1][0] == Frame.CLOSE:  # a frame's first byte is its kind
                if gone:
                    pipe.close()
                return


def _listen(owner: weakref.ref[BagWriter], replies: IO[bytes], flushed: threading.Condition) -> None:
    """A writer's reply thread: note the writing process's errors and flushes until it ends."""
    for raw in replies:
        line = raw.decode(errors='replace').strip()
        error = reply_error(line)
        writer = owner()
        if writer is not None:
            with flushed:
                if error is not None:
                    writer.error = writer.error or error
                elif line == 'flushed':
                    writer._flush_count += 1
                flushed.notify_all()
        del writer  # not held while waiting
    writer = owner()
    if writer is not None:
        with flushed:
            if writer.error is None and not writer._closed:
                writer.error = OSError(f'{writer.path}: the bag writing process ended during the run (it recovers)')
            flushed.notify_all()


@dataclass(frozen=True)
class TopicSeries:
    """The JointState messages of one loop topic, as arrays in message order."""

    topic: str
    step: NDArray[np.int64]
    stamp_ns: NDArray[np.int64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]


@dataclass(frozen=True)
class StatusRecord:
    """One ``status`` message: the node, level, text and key/values."""

    stamp_ns: int
    node: str
    level: int
    message: str
    values: dict[str, str]


@dataclass(frozen=True)
class RunBag:
    """A run read back from its bag; ``recovered`` when the bag was truncated and read front to back.

    ``missing``: per topic, how many messages fewer a recovered bag holds than its ``metadata.yaml``
    counts (written at each flush, after the data): messages lost after they were on disk (the MCAP
    file damaged or cut below a flush), empty for an intact bag.
    """

    path: Path
    series: dict[str, TopicSeries]
    status: list[StatusRecord]
    custom_data: dict[str, str]
    recovered: bool = False
    missing: dict[str, int] = field(default_factory=dict)

    def __getitem__(self, topic: str) -> TopicSeries:
        key = topic if topic.startswith('/') else f'/{topic}'
        matches = [name for name in self.series if name == key or name.endswith(key)]
        if not matches:
            raise KeyError(f'{self.path}: no topic {topic}; topics: {", ".join(sorted(self.series))}')
        return self.series[matches[0]]


class BagError(RiacError, ValueError):
    """A bag that cannot be read as a run's record: damaged, not a riac run bag, or not a complete record."""


def bag_directory(path: BagPath) -> Path:
    """The bag directory ``path`` names: itself, or the directory of the MCAP file it names.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist, is a file other than an ``.mcap``, or a directory without ``metadata.yaml``
        and without an MCAP file.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix == '.mcap':
            return path.parent
        raise FileNotFoundError(
            f'{path}: a file, not a rosbag2 bag: give the bag directory (the one holding {METADATA} and the .mcap)'
        )
    if not path.exists():
        raise FileNotFoundError(f'{path}: no such bag directory')
    if not (path / METADATA).is_file() and not _mcap_files(path):
        raise FileNotFoundError(f'{path}: not a rosbag2 bag (no {METADATA} and no .mcap file)')
    return path


def bag_is_complete(path: BagPath) -> bool:
    """True if the bag at ``path`` was closed (rosbags reads its index), False if it was cut short.

    Raises
    ------
    FileNotFoundError
        If ``path`` holds neither ``metadata.yaml`` nor an MCAP file (:func:`bag_directory`).
    """
    path = bag_directory(path)
    if not (path / METADATA).is_file():
        return False
    try:
        with Reader(path):
            return True
    except ReaderError:
        return False


def _mcap_files(path: Path) -> list[Path]:
    return sorted(path.glob('*.mcap')) if path.is_dir() else []


#: What reading a damaged bag's messages raises: a cut or corrupt record, a message that does not decode.
_DAMAGE = (ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError, ReaderError)


def _messages(path: Path, topics: Iterable[str] | None, complete: bool) -> Iterator[StreamedMessage]:
    """The messages of ``topics`` (all by default), through rosbags' index or, if cut short, front to back.

    Raises
    ------
    BagError
        If the MCAP file is not MCAP, or a record in it is corrupt.
    """
    wanted = set(topics) if topics is not None else None
    try:
        if complete:
            with Reader(path) as reader:
                connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
                for connection, timestamp, raw in reader.messages(connections):
                    yield StreamedMessage(connection.topic, connection.msgtype, timestamp, raw)
            return
        for mcap in _mcap_files(path):
            for message in stream_messages(mcap):
                if wanted is None or message.topic in wanted:
                    yield message
    except _DAMAGE as exc:
        # stream_messages names the MCAP file itself; rosbags' and struct's errors do not.
        problem = str(exc) if str(exc).startswith(str(path)) else f'{path}: a damaged MCAP file ({exc})'
        raise BagError(problem) from exc


def bag_message_counts(path: BagPath) -> dict[str, int]:
    """Per topic, the message count of the bag's ``metadata.yaml``; empty without one (or without counts).

    Raises
    ------
    BagError
        As :func:`bag_custom_data`.
    """
    information = _bag_information(bag_directory(path))
    counts: dict[str, int] = {}
    for entry in (information or {}).get('topics_with_message_count') or ():
        try:
            counts[str(entry['topic_metadata']['name'])] = int(entry['message_count'])
        except (KeyError, TypeError, ValueError):
            continue
    return counts


def bag_custom_data(path: BagPath) -> dict[str, str] | None:
    """The ``custom_data`` of the bag's ``metadata.yaml``; None when it has none (a recorder killed before it).

    rosbags writes custom_data but does not expose it on its Reader, so it is read from the file (written at
    open, so a truncated bag has it too).

    Raises
    ------
    BagError
        If ``metadata.yaml`` is not UTF-8 YAML holding a ``rosbag2_bagfile_information`` mapping.
    """
    information = _bag_information(bag_directory(path))
    if information is None:
        return None
    custom = information.get('custom_data')
    if not isinstance(custom, dict | None):
        raise BagError(f'{bag_directory(path) / METADATA}: {_EXPECTED_METADATA}, with custom_data a mapping')
    return {str(key): str(value) for key, value in (custom or {}).items()}


#: What a bag's metadata.yaml must hold.
_EXPECTED_METADATA = 'expected the rosbag2 metadata a recorder writes (a rosbag2_bagfile_information mapping)'


def _bag_information(path: Path) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` mapping of the bag directory ``path``; None without metadata.

    Raises
    ------
    BagError
        As :func:`bag_custom_data`.
    """
    metadata = path / METADATA
    if not metadata.is_file():
        return None
    expected = _EXPECTED_METADATA
    try:
        document = yaml.safe_load(metadata.read_text(encoding='utf-8'))
    except UnicodeDecodeError as exc:
        raise BagError(f'{metadata}: not UTF-8 text (byte {exc.start}): {expected}') from exc
    except yaml.YAMLError as exc:
        where, problem = yaml_error_parts(exc)
        raise BagError(f'{metadata}: not YAML ({where}: {problem}): {expected}') from exc
    information = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
    if not isinstance(information, dict):
        raise BagError(f'{metadata}: {expected}, with custom_data a mapping')
    return information


def _sample_rate(path: Path, value: str) -> float:
    """The sample rate (Hz) that ``metadata.yaml`` names.

    Raises
    ------
    BagError
        If it is not a positive, finite number.
    """
    try:
        rate = float(value)
    except ValueError:
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise BagError(f'{path / METADATA}: custom_data {SAMPLE_RATE_KEY} = {value!r}: expected a positive number (Hz)')
    return rate


def read_run_bag(path: BagPath, topics: Iterable[str] | None = None) -> RunBag:
    """Read the JointState topics and the status of a run bag, recovering a truncated one.

    A bag whose recorder was killed (no MCAP summary, perhaps no ``metadata.yaml``) is read front
    to back (:func:`riac_msgs_py.mcap_stream.stream_messages`): every message of the chunks written
    before the cut is recovered, and the result says ``recovered``, and ``missing`` what its
    ``metadata.yaml`` counts beyond that.

    Parameters
    ----------
    path : str or os.PathLike
        The bag directory, or its MCAP file.
    topics : iterable of str, optional
        The topics to read (``/desired``); all by default.

    Raises
    ------
    FileNotFoundError
        If ``path`` holds no bag (:func:`bag_directory`).
    BagError
        If the bag is damaged (its ``metadata.yaml`` unreadable, its MCAP file missing or corrupt, a
        message that does not decode) or is no riac run bag (it does not tell its sample rate).
    """
    path = bag_directory(path)
    topics = None if topics is None else tuple(topics)
    custom_data = bag_custom_data(path)
    if not _mcap_files(path):
        raise BagError(f'{path}: {METADATA} but no .mcap file: the bag has lost its messages')
    complete = bag_is_complete(path)
    messages: Iterable[tuple[str, str, int, bytes]] = _messages(path, topics, complete)
    if custom_data is None:
        # A recorder killed before metadata.yaml was written: the sample rate from the stamps themselves.
        messages = list(messages)
        sample_rate = _sample_rate_from_stamps(path, messages)
    elif SAMPLE_RATE_KEY in custom_data:
        sample_rate = _sample_rate(path, custom_data[SAMPLE_RATE_KEY])
    else:
        raise BagError(f'{path}: not a riac run bag (no {SAMPLE_RATE_KEY} in the custom_data of {METADATA})')
    rows: dict[str, list[tuple[int, int, Sequence[float], Sequence[float], Sequence[float]]]] = {}
    status: list[StatusRecord] = []
    read: dict[str, int] = {}
    for topic, msgtype, timestamp, raw in messages:
        read[topic] = read.get(topic, 0) + 1
        try:
            if msgtype == 'sensor_msgs/msg/JointState':
                # The loop messages decode with riac's own CDR reader (several times faster than rosbags').
                values = decode_joint_state(raw, sample_rate)
                rows.setdefault(topic, []).append(
                    (values.step, _stamp_ns(raw), values.position, values.velocity, values.effort)
                )
            elif msgtype == 'diagnostic_msgs/msg/DiagnosticArray':
                status.extend(_status_records(timestamp, TYPESTORE.deserialize_cdr(raw, msgtype)))
        except _DAMAGE as exc:
            raise BagError(f'{path}: a {topic} message logged at {timestamp} ns does not decode ({exc})') from exc
    series = {topic: _series(topic, items) for topic, items in rows.items()}
    missing = {}
    if not complete:
        wanted = None if topics is None else set(topics)
        for topic, count in bag_message_counts(path).items():
            if (wanted is None or topic in wanted) and read.get(topic, 0) < count:
                missing[topic] = count - read.get(topic, 0)
    return RunBag(path, series, status, custom_data or {}, recovered=not complete, missing=missing)


def _stamp_ns(raw: bytes) -> int:
    """A loop message's header.stamp, ns."""
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def _status_records(timestamp: int, message: Any) -> list[StatusRecord]:
    """The records of one ``status`` message (a DiagnosticArray)."""
    return [
        StatusRecord(timestamp, item.name, int(item.level), item.message, {kv.key: kv.value for kv in item.values})
        for item in message.status
    ]


def _sample_rate_from_stamps(path: Path, messages: Sequence[tuple[str, str, int, bytes]]) -> float:
    """The step rate, Hz, of a bag without its metadata: one over the smallest stamp step of a loop topic.

    Every loop message is stamped with its step's time, step / sample_rate (:mod:`riac_msgs_py.stepping`),
    so consecutive steps of one topic differ by the sample period (to the nanosecond of the stamp).

    Raises
    ------
    BagError
        If no loop topic has two messages of different stamps.
    """
    stamps: dict[str, list[int]] = {}
    for topic, msgtype, timestamp, raw in messages:
        if msgtype == 'sensor_msgs/msg/JointState':
            try:
                stamps.setdefault(topic, []).append(_stamp_ns(raw))
            except struct.error as exc:
                raise BagError(f'{path}: a {topic} message logged at {timestamp} ns does not decode ({exc})') from exc
    steps = [[b - a for a, b in itertools.pairwise(s) if b > a] for s in stamps.values()]
    periods = [min(d) for d in steps if d]
    if not periods:
        raise BagError(f'{path}: no {METADATA} and too few loop messages to tell the sample rate')
    return float(round(1e9 / min(periods)))


def log_times(path: BagPath, topic: str) -> NDArray[np.int64]:
    """The log times (ns) at which the recorder received each message of ``topic``, in bag order.

    The recorder stamps each message with ``time.time_ns()`` on arrival, so the span of these times
    is the wall time of the run's loop itself, without process start-up and discovery. The
    messages are not deserialized.

    Raises
    ------
    FileNotFoundError
        If ``path`` holds no bag.
    KeyError
        If the bag has no message of topic ``topic`` (``/desired`` or ``desired``).
    """
    path = bag_directory(path)
    key = topic if topic.startswith('/') else f'/{topic}'
    times = np.fromiter((message.log_time for message in _messages(path, {key}, bag_is_complete(path))), dtype=np.int64)
    if times.shape[0] == 0:
        raise KeyError(f'{path}: no messages of topic {topic}')
    return times


def estimated_bag_size(steps: int, sample_rate: float, floors: int = 3) -> int:
    """Bytes a run bag of ``steps`` steps takes, with a margin: for the free-space check before a run.

    Each step puts one message on every recorded topic (:data:`riac_msgs_py.topics.RECORDED_TOPICS`);
    each costs its CDR bytes (the largest step number's) plus :data:`MESSAGE_OVERHEAD` bytes of
    MCAP record and index. :data:`SIZE_MARGIN` covers ``status``, the safe-stop ramp and the
    chunks' own records; :data:`FIXED_SIZE` the schemas, the summary and the metadata.
    """
    last = max(steps - 1, 0)
    per_step = 0
    for topic in RECORDED_TOPICS:
        names = floor_names(floors) if topic is Topic.RESPONSE else JOINT_NAMES[topic]
        message = JointStateEncoder(names, sample_rate, effort=carries_effort(topic)).encode(last, (0.0,) * len(names))
        per_step += len(message) + MESSAGE_OVERHEAD
    return int(steps * per_step * SIZE_MARGIN) + FIXED_SIZE


def _series(topic: str, items: list[tuple[int, int, Sequence[float], Sequence[float], Sequence[float]]]) -> TopicSeries:
    return TopicSeries(
        topic=topic,
        step=np.array([i[0] for i in items], dtype=np.int64),
        stamp_ns=np.array([i[1] for i in items], dtype=np.int64),
        position=np.array([i[2] for i in items], dtype=np.float64),
        velocity=np.array([i[3] for i in items], dtype=np.float64),
        effort=np.array([i[4] for i in items], dtype=np.float64),
    )
