"""Supervision, injected for real: signals to ``riac run``, a killed recorder, a full file system, runs at once.

Every test checks the three things a fault must leave: the actuator ramped to its safe position
(its log says so), a readable bag, and a message that names what happened.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip('rclpy')

from riac_msgs_py.bag import read_run_bag
from riac_msgs_py.errors import RiacError
from riac_msgs_py.parameters import overlay
from riac_msgs_py.status import PACING_NODE, NodeName
from riac_ros.run.domain import DomainLease
from riac_ros.run.ros_run import RunControl, RunHooks, run_ros
from riac_ros.studies.fault_campaign import Scenario, campaign_parameters, hooks_for

pytestmark = pytest.mark.ros

RIAC = str(Path(sys.executable).parent / 'riac')
RAMP_DONE = 'safe-stop ramp done'
#: Seconds a run may take to get going, or to end, on a loaded machine.
START_S, END_S = 240.0, 90.0


def start_run(out: Path, *args: str, duration: float = 30.0, **popen: Any) -> subprocess.Popen[str]:
    """``riac run --json`` as a user starts it, in the background."""
    command = [RIAC, 'run', '--engine', 'ros', '--duration', str(duration), '--no-plots', '--json', '--out', str(out)]
    return subprocess.Popen(
        [*popen.pop('prefix', ()), *command, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def recorded(bag: Path) -> int:
    """Messages the (crash-safe, kept current) metadata of ``bag`` counts so far."""
    try:
        text = (bag / 'metadata.yaml').read_text()
    except FileNotFoundError:
        return 0
    return int((yaml.safe_load(text) or {}).get('rosbag2_bagfile_information', {}).get('message_count', 0))


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.1)


def children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rpartition(')')[2].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()[0]
    except OSError:
        return False
    return state != 'Z'


@pytest.mark.parametrize(
    'signum', [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=['SIGTERM', 'SIGINT', 'SIGKILL']
)
def test_signal_to_the_processes_parent_leaves_no_node_and_ramps_down(signum: int, tmp_path: Path) -> None:
    out = tmp_path / 'run'
    run = start_run(out, '--processes')
    try:
        wait_until(lambda: recorded(out / 'bag') > 500, START_S, 'the run to record')
        nodes = children(run.pid)
        assert len(nodes) == 5, nodes
        run.send_signal(signum)
        wait_until(lambda: not any(alive(pid) for pid in nodes), END_S, f'every node to end after {signum}')
        stdout, stderr = run.communicate(timeout=END_S)
    finally:
        if run.poll() is None:
            run.kill()
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert RAMP_DONE in (out / 'actuator.log').read_text()
    assert read_run_bag(out / 'bag')['desired'].step.shape[0] > 0
    if signum != signal.SIGKILL:  # the nodes name the signal the user sent (Ctrl-C: SIGINT)
        assert run.returncode == 1, stderr[-3000:]
        assert f'stopped by {signal.Signals(signum).name}' in json.loads(stdout)['fault']


def test_background_run_ignores_sigint_as_its_shell_says_and_stops_on_sigterm(tmp_path: Path) -> None:
    out = tmp_path / 'run'
    # What `nohup riac run ... &` in a script does: SIGINT ignored (by the shell), SIGHUP ignored (by nohup).
    run = start_run(out, prefix=('nohup',), preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        wait_until(lambda: recorded(out / 'bag') > 500, START_S, 'the run to record')
        run.send_signal(signal.SIGINT)
        time.sleep(1.0)
        assert run.poll() is None, 'SIGINT, ignored in a background job, stopped the run'
        run.send_signal(signal.SIGTERM)
        stdout, stderr = run.communicate(timeout=END_S)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 1, stderr[-3000:]
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert RAMP_DONE in stderr
    summary = json.loads(stdout)
    assert 'stopped by SIGTERM' in summary['fault']
    assert summary['steps'] > 0


def test_ctrl_c_in_the_first_second_ends_without_a_traceback(tmp_path: Path) -> None:
    run = start_run(tmp_path / 'run')
    time.sleep(0.8)
    run.send_signal(signal.SIGINT)
    _stdout, stderr = run.communicate(timeout=END_S)
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert run.returncode != 0


def test_killed_recorder_is_a_fault_named_after_it_and_its_bag_is_closed_by_its_writing_process(tmp_path: Path) -> None:
    parameters = campaign_parameters(('setup_a',), 2.0)
    at = 1000
    scenario = Scenario(
        'recorder_killed',
        'recorder killed mid-run',
        'SIGKILL to the recorder process on force[{at}]',
        None,
        processes=True,
        signal_node=NodeName.RECORDER,
        signum=signal.SIGKILL,
    )
    result = run_ros(
        parameters,
        bag=tmp_path / 'bag',
        processes=True,
        timeout=120.0,
        workdir=tmp_path,
        hooks=hooks_for(scenario, at, 0.1, 1024.0),
    )
    summary = result.summary()
    assert summary['fault'].startswith('recorder: process ended by SIGKILL'), summary['fault']
    assert result.exit_codes[NodeName.RECORDER] == -signal.SIGKILL
    assert all(code in (0, 1) for node, code in result.exit_codes.items() if node != NodeName.RECORDER)
    assert RAMP_DONE in (tmp_path / 'actuator.log').read_text()
    # The writing process outlives its recorder and finishes the bag with every step it was sent:
    # all up to the kill but the last batch's (riac_msgs_py.bag.BATCH_PERIOD, 10 ms: about 10 steps).
    assert not result.history.bag_recovered
    assert at - 32 <= result.history.steps <= at + 64, result.history.steps
    report = subprocess.run([RIAC, 'report', str(tmp_path / 'bag')], capture_output=True, text=True, check=False)
    assert report.returncode == 0, report.stderr[-3000:]
    assert f'{result.history.steps} steps at 1024 Hz\n' in report.stdout


def _ballast(directory: Path, at: int) -> Callable[[RunControl], Sequence[Any]]:
    """An extra node that fills ``directory``'s file system once desired[at] is seen."""

    def extra_nodes(_control: RunControl) -> Sequence[Any]:
        from rclpy.node import Node
        from sensor_msgs.msg import JointState

        from riac_msgs_py.messages import message_step
        from riac_msgs_py.qos import loop_qos

        class Filler(Node):
            def __init__(self) -> None:
                super().__init__('filler')
                self.filled = False
                self.create_subscription(JointState, 'desired', self.desired_callback, loop_qos())

            def desired_callback(self, message: JointState) -> None:
                if not self.filled and message_step(message, 1024.0) >= at:
                    self.filled = True
                    try:  # until the file system is full (the close's flush raises it too)
                        with (directory / 'ballast').open('wb') as sink:
                            while True:
                                sink.write(b'\0' * 65536)
                                sink.flush()
                    except OSError:
                        pass

        return [Filler()]

    return extra_nodes


@pytest.fixture
def small_filesystem(tmp_path: Path) -> Any:
    mount = tmp_path / 'small'
    mount.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=8m', 'tmpfs', str(mount)], check=False).returncode:
        pytest.skip('cannot mount a tmpfs here (needs root)')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_full_file_system_mid_run_faults_the_run_and_the_process_lives(
    small_filesystem: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    parameters = campaign_parameters(('setup_a',), 2.0)
    bag = small_filesystem / 'bag'
    result = run_ros(
        parameters,
        bag=bag,
        timeout=120.0,
        workdir=tmp_path,
        hooks=RunHooks(extra_nodes=_ballast(small_filesystem, 1000)),
    )
    logs = capfd.readouterr().err
    assert 'recorder: bag write failed: [Errno 28] No space left on device' in result.summary()['fault']
    assert RAMP_DONE in logs
    assert 'Traceback' not in logs
    (small_filesystem / 'ballast').unlink()
    run = read_run_bag(bag)
    assert run.recovered
    assert 0 < run['desired'].step.shape[0] <= 1000 + 64


def test_a_bag_that_would_not_fit_is_refused_before_the_run(small_filesystem: Path, tmp_path: Path) -> None:
    # the whole 40 s record and 20 s of free vibration: 61440 steps, about 14 MiB of bag for an 8 MiB file system
    parameters = overlay(campaign_parameters(('setup_a',), 40.0), PACING_NODE, {'pad': 20.0}, 'test')
    with pytest.raises(RiacError, match=r'bag of 61440 steps needs about .* MiB, and its file system .* MiB free'):
        run_ros(parameters, bag=small_filesystem / 'bag', workdir=tmp_path)
    assert not (small_filesystem / 'bag').exists()


def test_two_runs_at_once_each_on_a_domain_of_its_own_equal_the_offline_engine(tmp_path: Path) -> None:
    keys = ('J1', 'J2', 'J3', 'steps', 'peak_floor_displacement')
    runs = [
        start_run(tmp_path / 'composed', duration=1.0),
        start_run(tmp_path / 'processes', '--processes', duration=1.0),
    ]
    try:
        offline = subprocess.run(
            [RIAC, 'run', '--duration', '1.0', '--no-plots', '--json', '--out', str(tmp_path / 'offline')],
            capture_output=True,
            text=True,
            check=False,
        )
        assert offline.returncode == 0, offline.stderr[-3000:]
        reference = json.loads(offline.stdout)
        domains = set()
        for run in runs:
            stdout, stderr = run.communicate(timeout=START_S + END_S)
            assert run.returncode == 0, stderr[-3000:]
            summary = json.loads(stdout)
            assert {key: summary[key] for key in keys} == {key: reference[key] for key in keys}
            domains.add(summary['domain_id'])
        assert len(domains) == 2
    finally:
        for run in runs:  # a failure must not leave a run on the machine for the next test to hear
            if run.poll() is None:
                run.terminate()
                run.communicate(timeout=END_S)


def test_a_node_started_by_hand_faults_on_a_second_publisher_before_applying_anything(tmp_path: Path) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from actuator_sim.actuator_node import ActuatorNode
    from riac_msgs_py.cdr import JointStateEncoder
    from riac_msgs_py.qos import loop_qos
    from riac_msgs_py.topics import JOINT_NAMES, Topic
    from tests.conftest import ROOT

    params = str(ROOT / 'params' / 'setup_a.yaml')
    with DomainLease() as lease:
        rclpy.init(args=[sys.argv[0]], domain_id=lease.domain)
        try:
            actuator = ActuatorNode([params], ['--ros-args', '--params-file', params])
            runs = [Node(f'controller_of_run_{k}') for k in (1, 2)]
            publishers = [node.create_publisher(JointState, 'command', loop_qos()) for node in runs]
            applied: list[bytes] = []
            runs[0].create_subscription(JointState, 'applied', applied.append, loop_qos(), raw=True)
            executor = EventsExecutor()
            for node in (actuator, *runs):
                executor.add_node(node)
            spin_until(executor, lambda: actuator.count_publishers('command') == 2, 30.0)
            step_0 = JointStateEncoder(JOINT_NAMES[Topic.COMMAND], actuator.sample_rate).encode(0, (1e-3,))
            publishers[0].publish(deserialize_message(step_0, JointState))
            spin_until(executor, lambda: actuator.finished.done(), 10.0)
            spin_until(executor, lambda: False, 0.5)
            assert actuator.fault is not None
            assert actuator.fault.startswith('2 publishers on /command: another run on this DDS domain')
            assert actuator.steps_done == 0
            assert applied == []
            for node in (actuator, *runs):
                node.destroy_node()
        finally:
            rclpy.try_shutdown()


def spin_until(executor: Any, condition: Callable[[], bool], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
