"""The suite as a ROS 2 Jazzy user runs it: nodes by hand, ``--ros-args``, one process each (issue #11).

Namespaces, remapped node names, ``use_sim_time`` on every node, ``-p`` overrides as rcl resolves
them, and the message conventions (``header.frame_id``, the step from the stamp, ``diagnostics``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip('rclpy')

from riac_msgs_py.bag import read_run_bag
from riac_msgs_py.status import EXECUTABLES, NodeName
from tests.conftest import ROOT
from tests.test_node_processes import Output

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
PARAMS = ROOT / 'params' / 'setup_a.yaml'
RUN_S = 240.0  # s a whole run may take on a loaded machine (the nodes' start-up dominates)
FS = 1024.0  # Hz, setup_a's sample_rate


def start(name: NodeName, cwd: Path, domain: int, *ros_args: str) -> subprocess.Popen[str]:
    """Start node ``name`` as a user would: its executable, ``--ros-args --params-file setup_a.yaml ...``."""
    command = [str(BIN / EXECUTABLES[name]), '--ros-args', '--params-file', str(PARAMS), *ros_args]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def start_run(cwd: Path, domain: int, namespace: str, duration: float, pacing_args: tuple[str, ...] = ()) -> dict:
    """The five nodes of a simulated run in ``namespace``, each with ``use_sim_time`` on."""
    common = ('-r', f'__ns:={namespace}', '-p', 'use_sim_time:=true')
    return {
        NodeName.RECORDER: start(NodeName.RECORDER, cwd, domain, *common, '-p', 'bag.path:=bag'),
        NodeName.MR_DAMPER: start(NodeName.MR_DAMPER, cwd, domain, *common),
        NodeName.ACTUATOR: start(NodeName.ACTUATOR, cwd, domain, *common),
        NodeName.RIAC_CONTROLLER: start(NodeName.RIAC_CONTROLLER, cwd, domain, *common),
        # All ten nodes start at once here: the pacing node waits for its recorder to hear every topic.
        PACING: start(
            PACING,
            cwd,
            domain,
            *common,
            '-p',
            f'duration:={duration}',
            '-p',
            'start.wait_for_ready:=[recorder]',
            *pacing_args,
        ),
    }


PACING = NodeName.NUMERICAL_SUBSTRUCTURE


def interrupt(process: subprocess.Popen[str], timeout: float = 60.0) -> None:
    """Ctrl-C ``process`` and wait for it; a process that outlives ``timeout`` is killed (never left behind)."""
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        raise


def finish(processes: dict) -> dict[NodeName, tuple[int, str]]:
    """Wait for every process; (exit code, output) by node."""
    out = {}
    for name, process in processes.items():
        try:
            text, _ = process.communicate(timeout=RUN_S)
        except subprocess.TimeoutExpired:
            process.kill()
            text, _ = process.communicate()
        out[name] = (process.returncode, text)
    return out


def test_two_namespaced_runs_with_sim_time_on_one_domain_stay_apart(
    tmp_path: Path, ros_domain: Callable[[], int]
) -> None:
    # /rig1 runs 0.25 s, /rig2 0.125 s with its substructure renamed: had a node of one run heard
    # the other's diagnostics, clock or loop topics, a count or an exit code would differ.
    domain = ros_domain()
    (tmp_path / 'rig1').mkdir()
    (tmp_path / 'rig2').mkdir()
    runs = {
        'rig1': start_run(tmp_path / 'rig1', domain, '/rig1', 0.25),
        'rig2': start_run(tmp_path / 'rig2', domain, '/rig2', 0.125, ('-r', '__node:=sub_a')),
    }
    results = {namespace: finish(processes) for namespace, processes in runs.items()}
    for namespace, steps in (('rig1', 256), ('rig2', 128)):
        for name, (code, text) in results[namespace].items():
            assert code == 0, f'{namespace} {name}: {text[-3000:]}'
        run = read_run_bag(tmp_path / namespace / 'bag')
        topics = set(run.series)
        assert all(topic.startswith(f'/{namespace}/') for topic in topics), topics
        for topic, series in run.series.items():
            # closed form: duration x sample_rate steps, numbered 0.. from the stamps; on applied, the
            # simulated actuator's end-of-run ramp follows (numbered on)
            numbered = series.step.tolist()
            recorder_log = results[namespace][NodeName.RECORDER][1][-3000:]
            assert numbered[:steps] == list(range(steps)), f'{topic}: {len(numbered)} steps; recorder: {recorder_log}'
            assert numbered == list(range(len(numbered))), topic
            assert len(numbered) == steps or topic.endswith('/applied'), topic
        names = {record.node for record in run.status}
        expected = {'recorder', 'mr_damper', 'actuator', 'riac_controller'}
        expected.add('sub_a' if namespace == 'rig2' else 'numerical_substructure')
        assert names == expected
        assert {record.values.get('mode') for record in run.status} == {'lockstep'}
    # The renamed pacing node is known by its kind (hardware_id), so its 'done' ended its peers.
    assert 'sub_a' in results['rig2'][PACING][1]


def test_a_shadowed_p_is_reported_and_an_unknown_p_refused(tmp_path: Path, ros_domain: Callable[[], int]) -> None:
    domain = ros_domain()
    shadowing = tmp_path / 'status_period.yaml'
    shadowing.write_text('/**/riac_controller:\n  ros__parameters:\n    status_period: 64\n')
    unknown = start(NodeName.RIAC_CONTROLLER, tmp_path, domain, '-p', 'no_such.key:=1.0')
    text, _ = unknown.communicate(timeout=RUN_S)
    assert unknown.returncode == 2, text
    assert 'command line (-p no_such.key:=1.0): riac_controller.no_such.key = 1.0 (unknown key)' in text
    shadowed = start(
        NodeName.RIAC_CONTROLLER, tmp_path, domain, '--params-file', str(shadowing), '-p', 'status_period:=7'
    )
    output = Output(shadowed)
    try:
        assert output.wait_for('up:', RUN_S), output.text()
    finally:
        interrupt(shadowed)
    assert (
        f'-p status_period:=7 is shadowed by {shadowing}, section **/riac_controller: status_period: 64'
        in output.text()
    )


def readme_block(after: str) -> str:
    """The first ```bash block of the README after the line containing ``after``."""
    text = (ROOT / 'README.md').read_text()
    start = text.index('```bash\n', text.index(after)) + len('```bash\n')
    return text[start : text.index('```', start)]


def test_the_readmes_bridge_recipe_runs_as_written(tmp_path: Path, ros_domain: Callable[[], int]) -> None:
    """The bridge by hand in place of the actuator and the damper: nothing set but what the README sets."""
    (tmp_path / 'params').symlink_to(ROOT / 'params')
    script = readme_block('By hand, against that simulated target') + 'wait\n'
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain()), PATH=f'{BIN}:{os.environ["PATH"]}')
    done = subprocess.run(
        ['bash', '-e', '-c', script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=RUN_S, check=False
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    run = read_run_bag(tmp_path / 'bridge_run')
    for topic in ('desired', 'command', 'measured', 'force', 'response', 'applied'):
        assert run[topic].step.tolist()[:2048] == list(range(2048)), topic  # 2 s at 1024 Hz
    assert not [name for name in run.series if name.endswith('piston')]
    assert {record.node for record in run.status} >= {'bridge', 'riac_controller', 'numerical_substructure'}
    assert not [record for record in run.status if record.level >= 2], 'a fault'


def recorded_profile(bag: Path, topic: str) -> Any:
    """The QoS ``ros2 bag play`` gives ``topic``: the recorded offered profile (metadata.yaml), as rosbag2 reads it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    information = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    (metadata,) = [
        t['topic_metadata'] for t in information['topics_with_message_count'] if t['topic_metadata']['name'] == topic
    ]
    (offered,) = metadata['offered_qos_profiles']
    return QoSProfile(
        history=HistoryPolicy[offered['history'].upper()],
        depth=offered['depth'],
        reliability=ReliabilityPolicy[offered['reliability'].upper()],
        durability=DurabilityPolicy[offered['durability'].upper()],
    )


def test_a_bags_inputs_replayed_with_their_recorded_qos_drive_a_controller_to_the_recorded_commands(
    tmp_path: Path,
) -> None:
    """What ``ros2 bag play`` does with riac's metadata: desired and measured, into a controller started by hand."""
    import rclpy
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import JointState

    from riac_msgs_py.qos import loop_qos
    from riac_ros.run.domain import DomainLease

    run = subprocess.run(
        [
            str(BIN / 'riac'),
            'run',
            '--engine',
            'ros',
            '--duration',
            '0.25',
            '--no-plots',
            '--out',
            str(tmp_path / 'run'),
        ],
        capture_output=True,
        text=True,
        timeout=RUN_S,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    bag = tmp_path / 'run' / 'bag'
    recorded = read_run_bag(bag)
    with AnyReader([bag]) as reader:
        inputs = [
            (connection.topic, raw)
            for connection, _time, raw in reader.messages(
                [c for c in reader.connections if c.topic in ('/desired', '/measured')]
            )
        ]
    with DomainLease() as lease:
        controller = start(NodeName.RIAC_CONTROLLER, tmp_path, lease.domain)
        output = Output(controller)
        rclpy.init(args=[sys.argv[0]], domain_id=lease.domain)
        try:
            player = Node('player')
            publishers = {
                topic: player.create_publisher(JointState, topic, recorded_profile(bag, topic))
                for topic in ('/desired', '/measured')
            }
            commands: list[bytes] = []
            player.create_subscription(JointState, 'command', commands.append, loop_qos(), raw=True)
            assert output.wait_for('up:', RUN_S), output.text()
            deadline = time.monotonic() + RUN_S
            while any(p.get_subscription_count() == 0 for p in publishers.values()):
                assert time.monotonic() < deadline, 'the controller never matched the recorded profiles'
                rclpy.spin_once(player, timeout_sec=0.05)
            for topic, raw in inputs:  # in the recorded order, as ros2 bag play publishes
                publishers[topic].publish(raw)
            while len(commands) < recorded['command'].step.shape[0]:
                assert time.monotonic() < deadline, f'{len(commands)} commands came back'
                rclpy.spin_once(player, timeout_sec=0.05)
            player.destroy_node()
        finally:
            rclpy.try_shutdown()
            interrupt(controller)
    replayed = [deserialize_message(raw, JointState).position[0] for raw in commands]
    assert replayed == recorded['command'].position[:, 0].tolist()  # the same inputs, the same commands
