"""The JointState and Clock codec against rclpy's serialize/deserialize_message and rosbags' typestore."""

from __future__ import annotations

import struct

import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from riac_msgs_py import cdr
from riac_msgs_py.bag import TYPESTORE
from riac_msgs_py.cdr import JointStateDecoder, JointStateEncoder, decode_joint_state, encode_clock
from riac_msgs_py.messages import LoopPublisherMessage
from riac_msgs_py.stepping import FRAME_ID, step_stamp
from riac_msgs_py.topics import JOINT_NAMES, MESSAGE_TYPES, RECORDED_TOPICS, Topic, carries_effort, floor_names

FS = 1024.0
JOINT_STATE = 'sensor_msgs/msg/JointState'

#: Steps from 0 to 2e9 (about 22.6 days at 1024 Hz): stamps of every size of whole seconds.
STEPS = (0, 7, 42, 999, 1024, 40959, 123456, 9999999, 12345678, 987654321, 2_000_000_000)

#: Every topic the nodes publish, with a one-storey and a many-storey response.
NAMES = [(topic, JOINT_NAMES[topic]) for topic in RECORDED_TOPICS] + [
    (Topic.RESPONSE, floor_names(floors)) for floors in (2, 3, 7, 12)
]


def arrays(width: int, step: int) -> tuple[list[float], list[float], list[float]]:
    """Seeded values of all magnitudes (and signs) for one message."""
    rng = np.random.default_rng(step)
    values = rng.standard_normal((3, width)) * 10.0 ** rng.integers(-9, 9, (3, width))
    return values[0].tolist(), values[1].tolist(), values[2].tolist()


def rosbags_bytes(
    step: int, names: tuple[str, ...], position: list[float], velocity: list[float], effort: list[float]
) -> bytes:
    """rosbags' serialization of the same message (zero padding), an independent reference."""
    types = TYPESTORE.types
    sec, nanosec = step_stamp(step, FS)
    message = types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=FRAME_ID
        ),
        name=list(names),
        position=np.array(position, dtype=np.float64),
        velocity=np.array(velocity, dtype=np.float64),
        effort=np.array(effort, dtype=np.float64),
    )
    return bytes(TYPESTORE.serialize_cdr(message, JOINT_STATE))


@pytest.mark.parametrize(('topic', 'names'), NAMES, ids=[f'{t}-{len(n)}' for t, n in NAMES])
def test_encoder_equals_rosbags_and_rclpy_for_every_loop_topic(topic: Topic, names: tuple[str, ...]) -> None:
    encoder = JointStateEncoder(names, FS)
    builder = LoopPublisherMessage(topic, FS, names)
    for step in STEPS:
        position, velocity, effort = arrays(len(names), step)
        raw = encoder.encode(step, position, velocity, effort)
        assert raw == rosbags_bytes(step, names, position, velocity, effort)
        reference = builder.fill(step, position, velocity, effort)
        assert len(raw) == len(serialize_message(reference))
        assert deserialize_message(raw, JointState) == reference
        decoded = TYPESTORE.deserialize_cdr(raw, MESSAGE_TYPES[topic])
        assert decoded.header.frame_id == FRAME_ID
        assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == step_stamp(step, FS)
        assert list(decoded.name) == list(names)
        assert decoded.effort.tolist() == effort


@pytest.mark.parametrize(('topic', 'names'), NAMES, ids=[f'{t}-{len(n)}' for t, n in NAMES])
def test_decoder_reads_rclpy_and_rosbags_bytes(topic: Topic, names: tuple[str, ...]) -> None:
    builder = LoopPublisherMessage(topic, FS, names)
    for step in STEPS:
        position, velocity, effort = arrays(len(names), step)
        for raw in (
            serialize_message(builder.fill(step, position, velocity, effort)),
            rosbags_bytes(step, names, position, velocity, effort),
        ):
            values = decode_joint_state(raw, FS)
            assert values.step == step
            assert values.position == tuple(position)
            assert values.velocity == tuple(velocity)
            assert values.effort == tuple(effort)


@pytest.mark.parametrize(('topic', 'names'), NAMES, ids=[f'{t}-{len(n)}' for t, n in NAMES])
def test_a_topic_decoder_reads_its_layout_in_one_unpacking_as_the_general_reader_does(
    topic: Topic, names: tuple[str, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    effort = carries_effort(topic)
    decoder = JointStateDecoder(names, FS, effort=effort)
    builder = LoopPublisherMessage(topic, FS, names)
    messages = []
    for step in STEPS:
        position, velocity, values = arrays(len(names), step)
        if not effort:
            values = []
        messages += [
            serialize_message(builder.fill(step, position, velocity, values)),  # rclpy: padding not zeroed
            rosbags_bytes(step, names, position, velocity, values),
        ]
    expected = [decode_joint_state(raw, FS) for raw in messages]
    # the fast path alone: the general reader is not called for the topic's own layout
    monkeypatch.setattr(cdr, 'decode_joint_state', lambda raw, rate: pytest.fail('general reader called'))
    assert [decoder.decode(raw) for raw in messages] == expected


def _joint_state(frame_id: str, names: list[str], position: list[float], effort: list[float]) -> bytes:
    message = JointState(name=names, position=position, velocity=[0.5] * len(position), effort=effort)
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = step_stamp(4321, FS)
    return bytes(serialize_message(message))


@pytest.mark.parametrize(
    'raw',
    [
        _joint_state('4321', ['f_e', 'f_true'], [1.0, 2.0], [3.0, 4.0]),  # an older bag's: the step in frame_id
        _joint_state(FRAME_ID, ['f_x', 'f_true'], [1.0, 2.0], [3.0, 4.0]),  # other names of the same length
        _joint_state(FRAME_ID, ['f_e', 'f_true'], [1.0, 2.0], []),  # no effort
        _joint_state(FRAME_ID, ['f_e'], [1.0], [3.0]),  # one joint
        _joint_state(FRAME_ID, ['f_e', 'f_true', 'x'], [1.0, 2.0, 5.0], [3.0, 4.0, 6.0]),
    ],
    ids=['step-in-frame-id', 'other-names', 'no-effort', 'fewer-joints', 'more-joints'],
)
def test_a_topic_decoder_reads_other_layouts_as_the_general_reader_does(raw: bytes) -> None:
    assert JointStateDecoder(JOINT_NAMES[Topic.FORCE], FS).decode(raw) == decode_joint_state(raw, FS)


@pytest.mark.parametrize(('topic', 'names'), NAMES, ids=[f'{t}-{len(n)}' for t, n in NAMES])
def test_an_encoder_without_effort_leaves_it_empty_as_rosbags_and_rclpy_do(
    topic: Topic, names: tuple[str, ...]
) -> None:
    encoder = JointStateEncoder(names, FS, effort=False)
    builder = LoopPublisherMessage(topic, FS, names)
    for step in STEPS:
        position, velocity, _effort = arrays(len(names), step)
        raw = encoder.encode(step, position, velocity)
        assert raw == rosbags_bytes(step, names, position, velocity, [])
        assert deserialize_message(raw, JointState) == builder.fill(step, position, velocity, [])
        assert decode_joint_state(raw, FS) == (step, tuple(position), tuple(velocity), ())
    if names:
        with pytest.raises(struct.error, match='no effort'):
            encoder.encode(0, position, velocity, [1.0] * len(names))


def test_only_desired_leaves_effort_empty() -> None:
    assert [topic for topic in RECORDED_TOPICS if not carries_effort(topic)] == [Topic.DESIRED]


def test_default_velocity_and_effort_are_zeros_like_the_message_builder() -> None:
    names = JOINT_NAMES[Topic.FORCE]
    raw = JointStateEncoder(names, FS).encode(5, [1.5, -2.5])
    assert deserialize_message(raw, JointState) == LoopPublisherMessage(Topic.FORCE, FS).fill(5, [1.5, -2.5])
    assert decode_joint_state(raw, FS)[1:] == ((1.5, -2.5), (0.0, 0.0), (0.0, 0.0))


def test_no_joints_gives_empty_arrays() -> None:
    raw = JointStateEncoder((), FS).encode(1234, [])
    assert raw == rosbags_bytes(1234, (), [], [], [])
    message = deserialize_message(raw, JointState)
    assert (message.header.frame_id, list(message.name), list(message.position)) == (FRAME_ID, [], [])
    assert decode_joint_state(raw, FS) == (1234, (), (), ())


@pytest.mark.parametrize('frame_id', ['1', '12', '123', '1234', FRAME_ID])
@pytest.mark.parametrize('empty', ['position', 'velocity', 'effort'])
def test_decoder_reads_an_empty_array_between_filled_ones(frame_id: str, empty: str) -> None:
    # An empty float64 array has no alignment padding (Fast DDS and rosbags agree); every offset mod 8.
    # The frame ids of every length mod 4 (older bags carried the step there) move the arrays' offsets.
    message = JointState(name=['a', 'bc'], position=[1.0, 2.0], velocity=[3.0, 4.0], effort=[5.0, 6.0])
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = step_stamp(1234, FS)
    setattr(message, empty, [])
    values = decode_joint_state(serialize_message(message), FS)
    assert values.step == 1234
    assert [list(values.position), list(values.velocity), list(values.effort)] == [
        list(message.position),
        list(message.velocity),
        list(message.effort),
    ]


def test_step_comes_from_the_stamp_not_the_frame_id() -> None:
    # An older bag's message: the step index in frame_id, the same step's sim time in the stamp.
    message = JointState(name=['x_d'], position=[1.0], velocity=[0.0], effort=[0.0])
    message.header.frame_id = '7'
    message.header.stamp.sec, message.header.stamp.nanosec = step_stamp(7, FS)
    assert decode_joint_state(serialize_message(message), FS).step == 7
    # closed form: round(1.5 s x 1024 Hz) = 1536, whatever frame_id says
    message.header.frame_id = 'ground'
    message.header.stamp.sec, message.header.stamp.nanosec = 1, 500_000_000
    assert decode_joint_state(serialize_message(message), 1024.0).step == 1536


def test_wrong_array_length_is_refused() -> None:
    with pytest.raises(struct.error):
        JointStateEncoder(('x_d',), FS).encode(3, [1.0, 2.0])


@pytest.mark.parametrize(
    ('raw', 'match'),
    [
        (b'\x00\x00\x00\x00' + bytes(40), 'little-endian'),
        (JointStateEncoder(('x_d',), FS).encode(77, [1.0])[:40], 'truncated'),
    ],
    ids=['big-endian', 'truncated'],
)
def test_bad_bytes_are_refused(raw: bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        decode_joint_state(raw, FS)
    with pytest.raises(ValueError, match=match):
        JointStateDecoder(('x_d',), FS).decode(raw)
    big_endian = b'\x00\x00' + JointStateEncoder(('x_d',), FS).encode(77, [1.0])[2:]  # of the layout's size
    with pytest.raises(ValueError, match='little-endian'):
        JointStateDecoder(('x_d',), FS).decode(big_endian)


@pytest.mark.parametrize('step', STEPS)
def test_clock_equals_rclpy_and_rosbags(step: int) -> None:
    raw = encode_clock(step, FS)
    reference = Clock()
    reference.clock.sec, reference.clock.nanosec = step_stamp(step, FS)
    assert raw == serialize_message(reference)
    decoded = TYPESTORE.deserialize_cdr(raw, MESSAGE_TYPES[Topic.CLOCK])
    assert (decoded.clock.sec, decoded.clock.nanosec) == step_stamp(step, FS)


def test_clock_stamp_closed_form() -> None:
    # step 1025 at 1024 Hz: 1 + 1/1024 s = 1 s + 976562.5 ns, rounded half to even
    assert encode_clock(1025, FS)[4:] == struct.pack('<iI', 1, 976562)
