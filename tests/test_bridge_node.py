"""The bridge node against the reference target over loopback UDP, in short ROS runs.

A driver node stands in for the controller (publishes command[i+1] on measured[i]) and for the
pacing node (its 'done' status ends the run). Every socket is on 127.0.0.1; every run is bounded.
"""

from __future__ import annotations

import math
import re
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytest.importorskip('rclpy')

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from actuator_sim.bridge.node import BRIDGE_SCHEMA, BridgeNode, bridge_schema
from actuator_sim.bridge.predictor import PredictorConfig
from actuator_sim.bridge.protocol import CommandFlag, free_port, generate_key, parse_address, write_key
from actuator_sim.bridge.target import Fault, ReferenceTarget
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.messages import LoopPublisherMessage, message_step, status_message, status_values
from riac_msgs_py.node_support import spin_until_finished
from riac_msgs_py.parameters import load_parameter_files
from riac_msgs_py.qos import loop_qos, status_qos
from riac_msgs_py.status import PACING_NODE, NodeName, StatusKey, StatusText, fault_text
from riac_msgs_py.topics import Topic

#: Real time over UDP: run alone, not beside other tests (scripts/test).
pytestmark = [pytest.mark.ros, pytest.mark.serial]

LOOPBACK = '127.0.0.1'
FS = 1024.0
STROKE = 0.1  # interlock.stroke.limit default, m
SAFE_RATE = 0.02  # m/s, set below
KEY = generate_key()


#: The bridge's own port in every test (each test's target is pinned to it).
BRIDGE_PORT = free_port()


@pytest.fixture(autouse=True)
def ros() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


def make_rig() -> SimulatedRig:
    return SimulatedRig.from_parameters(load_parameter_files(['setup_a']))


class Driver(Node):
    """Publishes command[i + 1] (and force[i], when asked) on measured[i]; 'done' after the last."""

    def __init__(
        self, commands: Sequence[float], forces: Sequence[float] | None = None, stall_after: int | None = None
    ) -> None:
        super().__init__('bridge_test_driver')
        self.commands = list(commands)
        self.stall_after = stall_after
        self.forces = forces
        self.measured: dict[int, float] = {}
        self.force_effort: dict[int, tuple[float, ...]] = {}
        self.statuses: list[tuple[str, str, dict[str, str]]] = []
        qos = loop_qos()
        self.command = LoopPublisherMessage(Topic.COMMAND, FS)
        self.command_publisher = self.create_publisher(JointState, Topic.COMMAND.value, qos)
        self.force = LoopPublisherMessage(Topic.FORCE, FS)
        self.force_publisher = self.create_publisher(JointState, Topic.FORCE.value, qos)
        self.status_publisher = self.create_publisher(DiagnosticArray, Topic.STATUS.value, status_qos())
        self.create_subscription(JointState, Topic.MEASURED.value, self.measured_callback, qos)
        self.create_subscription(DiagnosticArray, Topic.STATUS.value, self.status_callback, status_qos())
        if forces is None:
            self.create_subscription(JointState, Topic.FORCE.value, self.force_callback, qos)

    def start(self) -> None:
        self.command_publisher.publish(self.command.fill(0, [self.commands[0]]))

    def measured_callback(self, message: JointState) -> None:
        step = message_step(message, FS)
        self.measured[step] = message.position[0]
        if self.forces is not None:
            self.force_publisher.publish(self.force.fill(step, [0.0, 0.0], None, [self.forces[step], 0.0]))
        if self.stall_after is not None and step + 1 >= self.stall_after:
            return  # the controller stalls: no command, no 'done'
        if step + 1 < len(self.commands):
            self.command_publisher.publish(self.command.fill(step + 1, [self.commands[step + 1]]))
        else:
            done = status_message(PACING_NODE, 'ok', StatusText.DONE, {StatusKey.STEPS: len(self.commands)})
            self.status_publisher.publish(done)

    def force_callback(self, message: JointState) -> None:
        self.force_effort[message_step(message, FS)] = tuple(message.effort)

    def status_callback(self, message: DiagnosticArray) -> None:
        item = message.status[0]
        self.statuses.append((item.name, item.message, status_values(message)))

    def final_status(self, node: str) -> tuple[str, dict[str, str]]:
        own = [(text, values) for name, text, values in self.statuses if name == node]
        return own[-1]


def write_params(tmp_path: Path, port: int, shared: dict[str, Any] | None = None, **bridge: Any) -> str:
    """The run's parameter file: ``bridge`` keys as ``group__name=value``, ``shared`` laid over ``/**``."""
    key_file = tmp_path / 'run.key'
    if not key_file.exists():
        write_key(key_file, KEY)
    section: dict[str, Any] = {
        'bridge': {
            'target_port': port,
            'bind_port': BRIDGE_PORT,
            'link_timeout': 0.5,
            'force_source': 'target',
            'key_file': str(key_file),
        },
        'interlock': {'safe': {'rate': SAFE_RATE}},
    }
    for key, value in bridge.items():
        group, name = key.split('__')
        section.setdefault(group, {})[name] = value  # (bridge__plausible__rate: not used)
    common: dict[str, Any] = {'sample_rate': FS, 'seed': 1, 'timing': {'mode': 'lockstep'}}
    common.update(shared or {})
    document = {
        '/**': {'ros__parameters': common},
        'bridge': {'ros__parameters': section},
    }
    path = tmp_path / 'bridge.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def run(bridge: BridgeNode, driver: Driver, timeout: float = 30.0) -> str:
    executor = EventsExecutor()
    executor.add_node(bridge)
    executor.add_node(driver)
    try:
        driver.start()
        assert spin_until_finished(executor, [bridge], timeout=timeout), 'the bridge did not finish in time'
        for _ in range(20):  # let the last status messages arrive
            executor.spin_once(timeout_sec=0.01)
    finally:
        bridge.close()
        executor.shutdown(timeout_sec=1.0)
        bridge.destroy_node()
        driver.destroy_node()
    return str(bridge.finished.result())


class ThreadTarget:
    def __init__(self, **options: Any) -> None:
        self.target = ReferenceTarget(
            make_rig(), key=KEY, peer=(LOOPBACK, BRIDGE_PORT), idle_timeout=5.0, record=True, **options
        )
        self.thread = threading.Thread(target=self.target.serve, daemon=True)
        self.thread.start()

    @property
    def port(self) -> int:
        return self.target.address[1]

    def close(self) -> None:
        self.target.stop()
        self.thread.join(timeout=10.0)
        self.target.close()

    def applied(self) -> np.ndarray:
        return np.array([row[2] for row in self.target.log])


@pytest.fixture
def target_factory() -> Iterator[Any]:
    made: list[ThreadTarget] = []

    def factory(**options: Any) -> ThreadTarget:
        made.append(ThreadTarget(**options))
        return made[-1]

    yield factory
    for target in made:
        target.close()


def sine(steps: int, amplitude: float = 0.002) -> list[float]:
    return (amplitude * np.sin(2 * np.pi * 2.0 * np.arange(steps) / FS)).tolist()


def assert_ramp_safe(applied: np.ndarray, start: int) -> None:
    """Commands from ``start`` on (the ramp, and the step into it) within the rate; all within the stroke."""
    ramp = applied[start - 1 :]
    assert np.max(np.abs(applied)) <= STROKE
    assert np.max(np.abs(np.diff(ramp))) * FS <= SAFE_RATE * (1 + 1e-9)
    assert ramp[-1] == 0.0


def test_schema_is_the_actuators_plus_interlock_and_bridge_keys() -> None:
    keys = {p.key for p in BRIDGE_SCHEMA.params}
    assert {'plant.denominator', 'limits.stroke', 'noise.white_std'} <= keys  # an actuator section fits
    assert {'interlock.stroke.limit', 'bridge.target_port', 'bridge.link_timeout'} <= keys
    assert bridge_schema('actuator').node == 'actuator'


def test_bad_bridge_parameter_is_refused_naming_the_key(tmp_path: Path) -> None:
    params = write_params(tmp_path, 25000, bridge__force_source='wireless')
    with pytest.raises(ParameterError, match=r'bridge\.force_source'):
        BridgeNode([params])


def test_lockstep_run_matches_the_rig_bit_for_bit(tmp_path: Path, target_factory: Any) -> None:
    target = target_factory()
    commands = sine(300)
    bridge = BridgeNode([write_params(tmp_path, target.port)])
    driver = Driver(commands)
    assert run(bridge, driver) == StatusText.DONE
    rig = make_rig()
    expected = [rig.step(x) for x in commands]
    assert [driver.measured[i] for i in range(300)] == [x_m for x_m, _ in expected]
    assert [driver.force_effort[i] for i in range(300)] == [(f_e, f_e) for _, f_e in expected]
    text, values = driver.final_status(NodeName.BRIDGE)
    assert text == StatusText.DONE
    assert values['link.dropped'] == '0'
    target.thread.join(timeout=5.0)
    assert target.target.summary.exit_reason == 'end of run'  # the bridge told the target
    # ... after the safe-stop ramp from the last command to zero, within the safe rate, without a fault
    applied = target.applied()
    assert applied[:300].tolist() == commands
    assert abs(commands[-1]) > 1e-3
    assert bridge.ramp_steps > 0.5 * abs(commands[-1]) / SAFE_RATE * FS
    assert_ramp_safe(applied, 300)
    assert target.target.log[-1][3] & CommandFlag.END
    assert 300 < int(values['link.accepted']) <= 300 + bridge.ramp_steps + 1  # the ramp's answers taken, not dropped


def test_malformed_and_spoofed_packets_are_dropped_and_counted(tmp_path: Path, target_factory: Any) -> None:
    kinds = ('garbage', 'corrupt', 'short', 'long', 'duplicate', 'replay', 'future_step', 'spoof', 'forged')
    target = target_factory(faults=[Fault(kind, 10, 20) for kind in kinds])
    commands = sine(100)
    bridge = BridgeNode([write_params(tmp_path, target.port)])
    driver = Driver(commands)
    assert run(bridge, driver) == StatusText.DONE
    rig = make_rig()
    assert [driver.measured[i] for i in range(100)] == [rig.step(x)[0] for x in commands]
    _text, values = driver.final_status(NodeName.BRIDGE)
    for reason in ('magic', 'short', 'long', 'duplicate', 'out_of_order', 'step', 'address'):
        assert values[f'link.drop.{reason}'] == '20', reason
    assert values['link.drop.tag'] == '40'  # corrupt and forged


def test_target_going_silent_faults_and_ramps_to_zero(tmp_path: Path, target_factory: Any) -> None:
    target = target_factory(faults=[Fault('silent', 100)])
    commands = np.linspace(0.0, 0.004, 300).tolist()
    bridge = BridgeNode([write_params(tmp_path, target.port, bridge__link_timeout=0.3)])
    driver = Driver(commands)
    result = run(bridge, driver)
    assert result.startswith('bridge link: no valid measurement of step 100')
    assert max(driver.measured) == 99
    assert any(
        name == NodeName.BRIDGE and text.startswith(fault_text('bridge link')) for name, text, _ in driver.statuses
    )
    target.thread.join(timeout=5.0)
    assert target.target.log[-1][3] & CommandFlag.END
    assert_ramp_safe(target.applied(), 100)


def test_command_past_the_stroke_faults_and_never_reaches_the_target(tmp_path: Path, target_factory: Any) -> None:
    target = target_factory()
    commands = sine(200, 0.003)
    commands[150] = 0.2  # a command step past the 0.1 m stroke
    bridge = BridgeNode([write_params(tmp_path, target.port)])
    driver = Driver(commands)
    result = run(bridge, driver)
    assert result.startswith('interlock: stroke 0.2 m past the limit 0.1 m')
    assert max(driver.measured) == 149
    target.thread.join(timeout=5.0)
    applied = target.applied()
    assert 0.2 not in applied
    assert_ramp_safe(applied, 150)


def test_nan_in_the_force_faults(tmp_path: Path, target_factory: Any) -> None:
    target = target_factory()
    forces = [0.0] * 120
    forces[50] = math.nan
    bridge = BridgeNode([write_params(tmp_path, target.port, bridge__force_source='topic')])
    driver = Driver(sine(120), forces)
    result = run(bridge, driver)
    assert result.startswith('non-finite force at step 50')
    assert max(driver.measured) == 50
    target.thread.join(timeout=5.0)
    assert_ramp_safe(target.applied(), 51)


def test_stalled_controller_trips_the_watchdog_and_ramps(tmp_path: Path, target_factory: Any) -> None:
    target = target_factory()
    bridge = BridgeNode([write_params(tmp_path, target.port, {'watchdog': {'timeout': 0.3}})])
    assert bridge.values['watchdog.timeout'] == 0.3
    driver = Driver(np.linspace(0.0, 0.003, 400).tolist(), stall_after=200)
    result = run(bridge, driver)
    assert result.startswith('watchdog: no command')
    target.thread.join(timeout=5.0)
    assert_ramp_safe(target.applied(), 200)


def test_realtime_run_with_the_target_as_clock_master(tmp_path: Path) -> None:
    command = [sys.executable, '-m', 'riac_ros.cli.reference_target', '--params', 'setup_a']
    command += ['--bind', f'{LOOPBACK}:0', '--mode', 'realtime', '--idle-timeout', '5', '--hold-ticks', '100000']
    command += ['--peer', f'{LOOPBACK}:{BRIDGE_PORT}', '--key-file', str(write_key(tmp_path / 'rt.key', KEY))]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        _host, port = parse_address(process.stdout.readline().split('listening on ')[1].split()[0])
        # 256 late steps, as the bundled files allow on this VM (its stalls reach 150 ms)
        timing = {'mode': 'realtime', 'late_fault_steps': 256}
        params = write_params(tmp_path, port, {'timing': timing}, bridge__link_timeout=2.0)
        bridge = BridgeNode([params])
        assert bridge.realtime
        driver = Driver(sine(300))
        result = run(bridge, driver)
        if result != StatusText.DONE:
            process.kill()
            raise AssertionError(f'{result}: {process.communicate(timeout=5)[0]}')
        assert len(driver.measured) == 300
        _text, values = driver.final_status(NodeName.BRIDGE)
        assert 'CLOCK_MASTER' in values['target.status']
        assert values['link.dropped'] == '0'
        ticks = sum(int(values[f'target.{kind}']) for kind in ('fresh', 'predicted', 'held'))
        assert ticks >= 300
        out, _err = process.communicate(timeout=20)
        assert 'end of run' in out
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate(timeout=5)


@pytest.mark.parametrize(
    ('fault', 'cause'),
    [
        ('absurd', r'implausible measurement: x_m 1000000\.0 m of step 120 is outside the LVDT range'),
        ('jump', r'implausible measurement: x_m moved \+0\.05\d* m from step 119 to step 120'),
    ],
)
def test_forged_measurement_never_reaches_the_loop(tmp_path: Path, target_factory: Any, fault: str, cause: str) -> None:
    target = target_factory(faults=[Fault(fault, 120, 1)])
    bridge = BridgeNode([write_params(tmp_path, target.port)])
    driver = Driver(sine(300))
    result = run(bridge, driver)
    assert re.search(cause, result), result
    assert max(driver.measured) == 119  # measured[120] was never published
    assert all(abs(x) < 0.01 for x in driver.measured.values())
    target.thread.join(timeout=5.0)
    assert_ramp_safe(target.applied(), 121)


def test_key_file_is_required_and_never_shown(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r'bridge\.key_file'):
        BridgeNode([write_params(tmp_path, 25000, bridge__key_file='')])
    secret = tmp_path / 'bad.key'
    secret.write_text('hunter2-is-not-hex')
    params = write_params(tmp_path, 25000, bridge__key_file=str(secret))
    with pytest.raises(ParameterError, match=r'bridge\.key_file') as caught:
        BridgeNode([params])
    assert 'hunter2' not in str(caught.value)
    assert str(caught.value).startswith(params), str(caught.value)  # the file that set it, not '<values>'
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((LOOPBACK, BRIDGE_PORT))  # a refused bridge left its port free


def test_realtime_host_stall_past_the_horizon_is_the_targets_safe_fault(tmp_path: Path) -> None:
    """The controller stops at step 200: the target predicts, holds, faults at its horizon and ramps."""
    target = ThreadTarget(mode='realtime', predictor=PredictorConfig(predict_ticks=16, hold_ticks=48))
    try:
        # the host's own watchdog out of reach (in real time it waits timing.late_fault_steps periods)
        shared = {'timing': {'mode': 'realtime', 'late_fault_steps': 1 << 20}, 'watchdog': {'timeout': 30.0}}
        bridge = BridgeNode([write_params(tmp_path, target.port, shared, bridge__link_timeout=2.0)])
        driver = Driver(np.linspace(0.0, 0.003, 400).tolist(), stall_after=200)
        result = run(bridge, driver)
        assert result.startswith('bridge link: the target reports its own interlock tripped'), result
        target.thread.join(timeout=10.0)
        assert 'no command for 65 ticks' in target.target.interlock.fault_cause()
        applied = target.applied()
        ramp = applied[np.argmax(applied) :]
        assert np.max(np.abs(np.diff(ramp))) * FS <= 0.01 * (1 + 1e-9)  # the target's own safe rate
        assert ramp[-1] == 0.0
    finally:
        target.close()


def test_realtime_host_stall_within_the_targets_horizon_is_named_by_the_hosts_watchdog(tmp_path: Path) -> None:
    """The controller stops at step 200: the bridge's watchdog (64 sample periods) faults before the target's
    horizon (256 ticks), names the silent command, and ramps the rig down itself."""
    target = ThreadTarget(mode='realtime', predictor=PredictorConfig(predict_ticks=16, hold_ticks=240))
    try:
        shared = {'timing': {'mode': 'realtime', 'late_fault_steps': 64}}
        bridge = BridgeNode([write_params(tmp_path, target.port, shared, bridge__link_timeout=2.0)])
        assert bridge.input_timeout == 64 / FS
        driver = Driver(np.linspace(0.0, 0.003, 400).tolist(), stall_after=200)
        result = run(bridge, driver)
        silent = re.match(r'watchdog: no command for (\d+\.\d+) s after step 199', result)
        assert silent is not None, result
        assert float(silent[1]) >= round(64 / FS, 2)
        target.thread.join(timeout=10.0)
        assert not target.target.interlock.tripped, target.target.interlock.fault_cause()
        applied = target.applied()
        ramp = applied[np.argmax(applied) :]
        assert np.max(np.abs(np.diff(ramp))) * FS <= SAFE_RATE * (1 + 1e-9)
        assert ramp[-1] == 0.0
    finally:
        target.close()
