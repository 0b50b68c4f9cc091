"""Bags: write with BagWriter, read back with rosbags and with the independent mcap reader."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import serialize_message

from riac_msgs_py.bag import BagWriter, read_run_bag
from riac_msgs_py.messages import LoopPublisherMessage, status_message
from riac_msgs_py.stepping import FRAME_ID, step_from_stamp, step_nanoseconds
from riac_msgs_py.topics import LOOP_TOPICS, MESSAGE_TYPES, Topic


def _write_bag(path: Path, steps: int, frame_ids: bool = False) -> None:
    topics = {f'/{t.value}': MESSAGE_TYPES[t] for t in LOOP_TOPICS}
    topics['/status'] = MESSAGE_TYPES[Topic.STATUS]
    with BagWriter(path, topics, {'riac.sample_rate': '1024.0'}) as writer:
        for topic in LOOP_TOPICS:
            builder = LoopPublisherMessage(topic, 1024.0)
            width = len(builder.message.name)
            for step in range(steps):
                message = builder.fill(step, [step * 1e-3] * width, [1.0] * width, [-float(step)] * width)
                message.header.frame_id = str(step) if frame_ids else FRAME_ID
                writer.write(f'/{topic.value}', step_nanoseconds(step, 1024.0), serialize_message(message))
        writer.write('/status', 0, serialize_message(status_message('recorder', 'ok', 'done', {'steps': steps})))


def test_bag_round_trip_with_rosbags(tmp_path: Path) -> None:
    _write_bag(tmp_path / 'run', 50)
    run = read_run_bag(tmp_path / 'run')
    for topic in LOOP_TOPICS:
        series = run[topic.value]
        np.testing.assert_array_equal(series.step, np.arange(50))
        np.testing.assert_allclose(series.position[:, 0], np.arange(50) * 1e-3)
        np.testing.assert_allclose(series.effort[:, 0], -np.arange(50))
    assert run.status[0].node == 'recorder'
    assert run.status[0].values == {'steps': '50'}
    assert run.custom_data == {'riac.sample_rate': '1024.0'}


def test_older_bag_with_the_step_in_frame_id_reads_the_same(tmp_path: Path) -> None:
    _write_bag(tmp_path / 'old', 30, frame_ids=True)
    _write_bag(tmp_path / 'new', 30)
    old, new = read_run_bag(tmp_path / 'old'), read_run_bag(tmp_path / 'new')
    for topic in LOOP_TOPICS:
        np.testing.assert_array_equal(old[topic.value].step, np.arange(30))
        np.testing.assert_array_equal(old[topic.value].position, new[topic.value].position)


def test_bag_read_by_independent_mcap_reader(tmp_path: Path) -> None:
    mcap_reader = pytest.importorskip('mcap.reader')
    decoder = pytest.importorskip('mcap_ros2.decoder')
    _write_bag(tmp_path / 'run', 20)
    (mcap_file,) = (tmp_path / 'run').glob('*.mcap')
    steps: dict[str, list[int]] = {}
    with mcap_file.open('rb') as stream:
        reader = mcap_reader.make_reader(stream, decoder_factories=[decoder.DecoderFactory()])
        for _schema, channel, _message, ros_message in reader.iter_decoded_messages():
            if channel.topic != '/status':
                stamp = ros_message.header.stamp
                steps.setdefault(channel.topic, []).append(step_from_stamp(stamp.sec, stamp.nanosec, 1024.0))
    assert set(steps) == {f'/{t.value}' for t in LOOP_TOPICS}
    for topic_steps in steps.values():
        assert topic_steps == list(range(20))


def test_a_writer_dropped_unclosed_leaves_no_process_and_a_whole_bag(tmp_path: Path) -> None:
    import gc

    builder = LoopPublisherMessage(Topic.DESIRED, 1000.0)
    writer = BagWriter(tmp_path / 'run', {'/desired': MESSAGE_TYPES[Topic.DESIRED]}, {'riac.sample_rate': '1000.0'})
    process = writer._process
    for step in range(50):
        writer.write('/desired', step * 10**6, serialize_message(builder.fill(step, [0.0])))
    del writer
    gc.collect()  # its threads hold it weakly: nothing keeps it
    assert process.wait(timeout=30.0) == 0
    run = read_run_bag(tmp_path / 'run')
    assert not run.recovered
    np.testing.assert_array_equal(run['desired'].step, np.arange(50))


def test_existing_bag_is_not_overwritten(tmp_path: Path) -> None:
    (tmp_path / 'run').mkdir()
    with pytest.raises(FileExistsError, match='exists already'):
        BagWriter(tmp_path / 'run', {'/desired': MESSAGE_TYPES[Topic.DESIRED]})


def test_reading_a_directory_without_bag_says_so(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match='not a rosbag2 bag'):
        read_run_bag(tmp_path)


# --- crash safety ------------------------------------------------------------------------------
#: 1000 desired messages logged 1 ms apart (flushes every 0.25 s of log time), then SIGKILL to
#: argv[2]: ``self`` (the recording process) or ``writer`` (its bag's writing process, then a close).
_KILLED_WRITER = """
import os, signal, sys, time
from pathlib import Path
from rclpy.serialization import serialize_message
from riac_msgs_py.bag import BagWriter
from riac_msgs_py.messages import LoopPublisherMessage
from riac_msgs_py.topics import MESSAGE_TYPES, Topic
builder = LoopPublisherMessage(Topic.DESIRED, 1000.0)
writer = BagWriter(Path(sys.argv[1]), {'/desired': MESSAGE_TYPES[Topic.DESIRED]}, {'riac.sample_rate': '1000.0'})
print(writer._process.pid, flush=True)
for step in range(1000):
    writer.write('/desired', 10**9 + step * 10**6, serialize_message(builder.fill(step, [step * 1e-3])))
if sys.argv[2] == 'self':
    writer.flush()  # every message is with the writing process
    os.kill(os.getpid(), signal.SIGKILL)
time.sleep(0.1)  # the last batch has gone down the pipe
os.kill(writer._process.pid, signal.SIGKILL)
try:
    writer.close()
except OSError as exc:
    print(exc)
"""


def _killed(tmp_path: Path, victim: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    bag = tmp_path / 'run'
    process = subprocess.run(
        [sys.executable, '-c', _KILLED_WRITER, str(bag), victim], capture_output=True, text=True, check=False
    )
    writing = int(process.stdout.split()[0])
    deadline = time.monotonic() + 30.0
    while Path(f'/proc/{writing}').exists() and time.monotonic() < deadline:  # (reaped by init once it ends)
        time.sleep(0.05)
    return process, bag


def test_a_killed_recorder_leaves_a_bag_its_writing_process_closes_with_every_message(tmp_path: Path) -> None:
    process, bag = _killed(tmp_path, 'self')
    assert process.returncode == -9
    run = read_run_bag(bag)
    assert not run.recovered  # a whole bag: summary and footer written after its recorder died
    np.testing.assert_array_equal(run['desired'].step, np.arange(1000))
    assert run.custom_data == {'riac.sample_rate': '1000.0'}


def test_a_killed_writing_process_leaves_a_bag_that_is_recovered(tmp_path: Path) -> None:
    process, bag = _killed(tmp_path, 'writer')
    assert process.returncode == 0, process.stderr
    assert 'the bag writing process ended by SIGKILL' in process.stdout
    assert (bag / 'metadata.yaml').is_file()
    run = read_run_bag(bag)
    assert run.recovered
    assert run.missing == {}  # what its metadata counts (as of the last flush) is all there
    steps = run['desired'].step
    # Flushes at log times 0.25, 0.5, 0.75 s past the first message: steps 0..750 are on disk (closed form);
    # the 249 after the last flush were held in memory when the process was killed (unless the writing
    # process, idle for 0.25 s, flushed them before the kill).
    assert steps.shape[0] in (751, 1000)
    np.testing.assert_array_equal(steps, np.arange(steps.shape[0]))
    assert run.custom_data == {'riac.sample_rate': '1000.0'}


def test_bag_without_metadata_is_recovered_from_its_mcap(tmp_path: Path) -> None:
    _write_bag(tmp_path / 'run', 30)
    (tmp_path / 'run' / 'metadata.yaml').unlink()
    run = read_run_bag(tmp_path / 'run')
    assert run.recovered
    np.testing.assert_array_equal(run['desired'].step, np.arange(30))


def test_metadata_is_written_at_open_with_jazzy_qos(tmp_path: Path) -> None:
    import yaml
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import Reader

    never = QosTime(9223372036, 854775807)
    qos = Qos(
        QosHistory.KEEP_LAST,
        1000,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL,
        never,
        never,
        QosLiveliness.AUTOMATIC,
        never,
        False,
    )
    writer = BagWriter(tmp_path / 'run', {'/desired': MESSAGE_TYPES[Topic.DESIRED]}, qos={'/desired': [qos]})
    information = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert information['ros_distro'] == 'jazzy'
    assert information['version'] == 9
    (topic,) = information['topics_with_message_count']
    # The keys and spelling of rosbag2's Jazzy metadata (rosbag2_storage/yaml.hpp, version 9).
    assert topic['topic_metadata']['offered_qos_profiles'] == [
        {
            'history': 'keep_last',
            'depth': 1000,
            'reliability': 'reliable',
            'durability': 'transient_local',
            'deadline': {'sec': 9223372036, 'nsec': 854775807},
            'lifespan': {'sec': 9223372036, 'nsec': 854775807},
            'liveliness': 'automatic',
            'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
            'avoid_ros_namespace_conventions': False,
        }
    ]
    writer.close()
    with Reader(tmp_path / 'run') as reader:
        assert reader.connections[0].ext.offered_qos_profiles == [qos]
    closed = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert closed['ros_distro'] == 'jazzy'


def _fill(path: Path) -> None:
    """Write desired messages 1 ms apart until the file system is full."""
    builder = LoopPublisherMessage(Topic.DESIRED, 1000.0)
    writer = BagWriter(path, {'/desired': MESSAGE_TYPES[Topic.DESIRED]}, {'riac.sample_rate': '1000.0'})
    for step in range(200_000):
        writer.write('/desired', step * 10**6, serialize_message(builder.fill(step, [0.0])))


def test_full_filesystem_is_an_os_error_and_the_bag_stays_readable(tmp_path: Path) -> None:
    import errno
    import subprocess

    mount = tmp_path / 'small'
    mount.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mount)], check=False).returncode:
        pytest.skip('cannot mount a tmpfs here (needs root)')
    try:
        with pytest.raises(OSError, match='No space left') as caught:
            _fill(mount / 'run')
        assert caught.value.errno == errno.ENOSPC
        run = read_run_bag(mount / 'run')
        assert run.recovered
        assert run['desired'].step.shape[0] > 1000
        np.testing.assert_array_equal(run['desired'].step, np.arange(run['desired'].step.shape[0]))
    finally:
        subprocess.run(['umount', '-l', str(mount)], check=False)
