"""``riac run --actuator bridge``: the bridge node and riac-reference-target in place of the simulated actuator."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from riac_msgs_py.parameters import load_parameter_files, node_values, overlay
from riac_msgs_py.status import PACING_NODE, NodeName, StatusKey
from riac_ros.cli import build_parser
from riac_ros.run.options import ActuatorKind
from riac_ros.run.ros_run import RUN_NODES, TARGET, run_parameter_set, run_ros

#: Real time over UDP: run alone, not beside other tests (scripts/test).
pytestmark = [pytest.mark.ros, pytest.mark.serial]


def test_actuator_option() -> None:
    parser = build_parser(['run'])
    assert parser.parse_args(['run']).actuator == ActuatorKind.SIM
    assert parser.parse_args(['run', '--actuator', 'bridge']).actuator == ActuatorKind.BRIDGE
    with pytest.raises(SystemExit):
        parser.parse_args(['run', '--actuator', 'wireless'])


def test_bridge_in_processes_gives_the_sim_actuators_history(tmp_path: Path) -> None:
    parameters = overlay(load_parameter_files(['setup_a']), PACING_NODE.value, {'duration': 0.5}, 'test')
    sim = run_ros(parameters, bag=tmp_path / 'sim' / 'bag', workdir=_mkdir(tmp_path / 'sim'), timeout=120.0)
    bridge = run_ros(
        parameters,
        bag=tmp_path / 'bridge' / 'bag',
        workdir=_mkdir(tmp_path / 'bridge'),
        processes=True,
        actuator=ActuatorKind.BRIDGE,
        timeout=120.0,
    )
    assert bridge.history.steps == sim.history.steps == 512
    # the same rig behind the UDP protocol: the same measurements, bit for bit
    assert bridge.history.x_m.tolist() == sim.history.x_m.tolist()
    assert bridge.history.f_e.tolist() == sim.history.f_e.tolist()
    assert bridge.exit_codes == dict.fromkeys([*RUN_NODES[ActuatorKind.BRIDGE].nodes, TARGET], 0)
    assert 'CLOCK_MASTER' not in bridge.status[NodeName.BRIDGE][StatusKey.TARGET_STATUS]  # lockstep
    # the run's key: in its 0600 file only, never in the parameter dump, the logs or the bag
    key_file = tmp_path / 'bridge' / 'bridge.key'
    assert key_file.stat().st_mode & 0o777 == 0o600
    secret = key_file.read_text().strip().encode()
    for path in (tmp_path / 'bridge').rglob('*'):
        if path.is_file() and path != key_file:
            assert secret not in path.read_bytes(), path
    # the target was pinned to the bridge's address
    target_log = (tmp_path / 'bridge' / 'reference_target.log').read_text()
    assert 'drops: none' in target_log


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True)
    return path


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_the_nodes_a_realtime_target_clocks_pause_garbage_collection(tmp_path: Path, mode: str) -> None:
    bridge_run = RUN_NODES[ActuatorKind.BRIDGE]
    parameters = overlay(load_parameter_files(['setup_a']), '/**', {'timing.mode': mode}, 'test')
    run_set = run_parameter_set(parameters, tmp_path / 'bag', bridge_run, ('127.0.0.1', 25000))
    clocked = mode == 'realtime'
    for name in bridge_run.nodes:
        values = {key: sourced.value for key, sourced in node_values(run_set, name).items()}
        if name is NodeName.BRIDGE:
            assert values['timing.mode'] == mode
        else:  # stepped by the target's ticks through the bridge, in the real-time loop
            assert values['timing.mode'] == 'lockstep'
            assert values.get('timing.pause_gc', False) is clocked
