"""Whole RTHS runs over the ROS 2 nodes, checked against the offline engine and an independent bag reader.

Each run is a ``riac run`` subprocess (as a user starts it), on this test process's DDS domain.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.bag import read_run_bag
from riac_msgs_py.parameters import load_parameter_files
from riac_msgs_py.status import SIM_RUN
from riac_msgs_py.stepping import FRAME_ID, step_from_stamp
from riac_msgs_py.topics import LOOP_TOPICS
from riac_ros.run.domain import DomainLease

pytest.importorskip('rclpy')
mcap_reader = pytest.importorskip('mcap.reader')
mcap_decoder = pytest.importorskip('mcap_ros2.decoder')


pytestmark = pytest.mark.ros

DURATION = 2.0  # s of the record: 2048 steps at the bundled 1024 Hz
FS = 1024.0  # Hz, the bundled sample_rate
STEPS = 2048
#: Keys whose value is a property of the numbers, the same for every engine and mode.
#: The ``riac`` console script of this environment.
RIAC = str(Path(sys.executable).parent / 'riac')
TRACKING_KEYS = (
    'J1',
    'J2',
    'J3',
    'delay_ms',
    'steps',
    'saturated_steps',
    'controller_limited_steps',
    'peak_floor_displacement',
)


def riac_run(out: Path, *args: str, timeout: float = 180.0) -> dict[str, Any]:
    """``riac run ... --json`` in a subprocess; its JSON summary."""
    command = [RIAC, 'run', '--duration', str(DURATION), '--no-plots', '--json']
    command += ['--out', str(out), *args]
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return dict(json.loads(done.stdout))


@pytest.fixture(scope='module')
def offline(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return riac_run(tmp_path_factory.mktemp('offline'), '--engine', 'offline')


@pytest.fixture(scope='module')
def composed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return riac_run(tmp_path_factory.mktemp('composed'))


def test_composed_lockstep_run_equals_the_offline_engine(offline: dict[str, Any], composed: dict[str, Any]) -> None:
    # Lockstep is deterministic and runs the cores in the paper's order: the same numbers to rounding.
    assert composed['engine'] == 'ros'
    assert composed['fault'] is None
    assert composed['steps'] == STEPS
    for key in TRACKING_KEYS:
        assert composed[key] == pytest.approx(offline[key], rel=1e-9, abs=1e-15), key
    assert composed['J1'] < 0.02  # and it tracks (issue 4's bar)


def test_multi_process_lockstep_run_equals_the_offline_engine(offline: dict[str, Any], tmp_path: Path) -> None:
    run = riac_run(tmp_path, '--processes')
    assert run['fault'] is None
    assert set(run['exit_codes'].values()) == {0}
    for key in TRACKING_KEYS:
        assert run[key] == pytest.approx(offline[key], rel=1e-9, abs=1e-15), key


def test_composed_run_through_dds_equals_the_direct_loop(composed: dict[str, Any], tmp_path: Path) -> None:
    # --dds-loop: the same nodes pass the loop through DDS (as separate processes do) instead of direct calls.
    run = riac_run(tmp_path, '--dds-loop')
    assert run['fault'] is None
    for key in TRACKING_KEYS:
        assert run[key] == pytest.approx(composed[key], rel=1e-12, abs=1e-15), key


#: An observer in a process of its own, as ``ros2 topic echo`` would be: step -> position of two loop topics.
OBSERVER = """
import json, sys, time
import rclpy
from sensor_msgs.msg import JointState
from riac_msgs_py.cdr import decode_joint_state
from riac_msgs_py.qos import loop_qos

sample_rate, steps = float(sys.argv[1]), int(sys.argv[2])
heard = {'/desired': {}, '/force': {}}


def hear(topic):
    def callback(data):
        message = decode_joint_state(data, sample_rate)
        heard[topic][message.step] = message.position[0]
    return callback


rclpy.init()
node = rclpy.create_node('observer')
for topic in heard:
    node.create_subscription(JointState, topic, hear(topic), loop_qos(), raw=True)
print('subscribed', flush=True)
deadline = time.monotonic() + 150.0
while time.monotonic() < deadline and not all(steps - 1 in topic for topic in heard.values()):
    rclpy.spin_once(node, timeout_sec=0.1)
print(json.dumps(heard))
"""


def test_a_composed_run_publishes_its_loop_topics_to_an_observer_in_another_process(tmp_path: Path) -> None:
    # The direct loop still publishes every loop message on DDS, for ros2 topic echo, ros2 bag record, rqt.
    lease = DomainLease()  # a domain no other run holds; riac run --domain takes it once let go
    domain = lease.domain
    lease.release()
    command = [sys.executable, '-c', OBSERVER, repr(FS), str(STEPS)]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    observer = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert observer.stdout is not None
        assert observer.stdout.readline().strip() == 'subscribed'
        run = riac_run(tmp_path / 'run', '--domain', str(domain))
        assert run['domain_id'] == domain
        out, err = observer.communicate(timeout=170)
    finally:
        observer.kill()
    assert observer.returncode == 0, err[-3000:]
    heard = json.loads(out.splitlines()[-1])
    bag = read_run_bag(Path(run['bag']))
    for topic in ('desired', 'force'):
        # An observer that falls behind a lockstep run loses what left the history (KEEP_LAST, the README's
        # Bags); what it hears is the run's, to the last step.
        steps = {int(step): value for step, value in heard['/' + topic].items()}
        assert STEPS - 1 in steps, topic
        assert len(steps) >= 256, (topic, len(steps))
        heard_steps = sorted(steps)
        np.testing.assert_array_equal([steps[step] for step in heard_steps], bag[topic].position[heard_steps, 0])


def test_the_bag_has_one_message_per_step_per_loop_topic_by_an_independent_reader(composed: dict[str, Any]) -> None:
    # mcap + mcap-ros2-support decode the MCAP file without rosbags or rclpy.
    steps: dict[str, list[int]] = defaultdict(list)
    (path,) = Path(composed['bag']).glob('*.mcap')
    with path.open('rb') as stream:
        reader = mcap_reader.make_reader(stream, decoder_factories=[mcap_decoder.DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            if hasattr(decoded, 'header') and hasattr(decoded, 'position'):
                assert decoded.header.frame_id == FRAME_ID
                stamp = decoded.header.stamp
                steps[channel.topic].append(step_from_stamp(stamp.sec, stamp.nanosec, FS))
    loop_topics = {'/' + topic.value.lstrip('/') for topic in LOOP_TOPICS}
    assert loop_topics <= set(steps), sorted(steps)
    for topic in loop_topics:
        assert steps[topic] == list(range(STEPS)), topic


def test_joint_state_effort_is_a_force_or_empty(composed: dict[str, Any]) -> None:
    # desired has no force (effort empty); response's effort is each floor's net force M (a + iota a_g),
    # checked against the equation of motion's other side, -(C v + K x + gamma f_e), from the bag alone.
    run = read_run_bag(Path(composed['bag']))
    assert run['desired'].effort.shape == (STEPS, 0)
    frame = SubstructureConfig.from_parameters(load_parameter_files(['setup_a'])).frame
    response, force = run['response'], run['force']
    assert response.step.tolist() == force.step.tolist() == list(range(STEPS))
    x, v, net = response.position, response.velocity, response.effort
    other_side = -(x @ frame.K.T + v @ frame.C.T + np.outer(force.effort[:, 0], frame.damper_direction))
    np.testing.assert_allclose(net, other_side, rtol=1e-7, atol=1e-9 * np.abs(net).max())
    assert np.abs(net).max() > 100.0  # N: the floors move (about 500 N in these 2 s)


def test_riac_report_recomputes_the_run_from_its_bag(composed: dict[str, Any], tmp_path: Path) -> None:
    command = [RIAC, 'report', composed['bag'], '--out', str(tmp_path), '--json']
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout)
    for key in ('J1', 'J2', 'J3', 'delay_ms', 'steps', 'saturated_steps'):
        assert report[key] == pytest.approx(composed[key], rel=1e-12, abs=1e-15), key
    assert all(Path(plot).is_file() for plot in report['plots'])


@pytest.mark.serial  # real time: run alone, not beside other tests (scripts/test)
def test_realtime_composed_run_reports_its_timing(tmp_path: Path) -> None:
    # Wall-clock pacing: whether steps were late depends on the machine (and its load), so only the bookkeeping
    # is checked, with the persistent-lateness fault out of reach.
    patient = tmp_path / 'patient.yaml'
    patient.write_text('/**:\n  ros__parameters:\n    timing:\n      late_fault_steps: 1000000\n')
    run = riac_run(tmp_path / 'run', '--mode', 'realtime', '--params', 'setup_a', str(patient))
    assert run['steps'] == STEPS
    assert 0 <= run['deadline_misses'] <= STEPS
    assert set(run['late_inputs']) >= set(SIM_RUN.loop)
    latency = run['step_latency_us']
    assert 0 < latency['p50_us'] <= latency['p90_us'] <= latency['p99_us'] <= latency['max_us']
    # Simulated time passes at wall speed: the record's seconds take about as many seconds of loop.
    assert run['wall_s'] >= 0.9 * DURATION
