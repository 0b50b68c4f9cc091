"""Bad input at a node's start, as a user gives it: one line naming the file or the address, exit code 2.

Every node executable is started as a user starts it (``--ros-args --params-file F``) with a file
that does not exist and with one that is not YAML (rcl refused both with a traceback from
``rclpy.init``); the bridge and the reference target with their port already taken.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import yaml

from actuator_sim.bridge.link import BridgeLink, BridgeLinkConfig
from actuator_sim.bridge.protocol import generate_key, write_key
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.status import EXECUTABLES
from tests.conftest import ROOT

BIN = Path(sys.executable).parent
PARAMS = ROOT / 'params' / 'setup_a.yaml'
LOOPBACK = '127.0.0.1'
#: s a refused start may take (the imports, on a loaded machine).
REFUSED_S = 60.0
#: Not YAML: a flow mapping left open at line 3, so the parser stops at line 4.
BAD_YAML = 'recorder:\n  ros__parameters:\n    bag: {path: x\n  other: 1\n'


def run(command: list[str], cwd: Path, domain: int | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=REFUSED_S)


def node(executable: str, *ros_args: str, cwd: Path, domain: int | None = None) -> subprocess.CompletedProcess[str]:
    """Start a node executable with ``--ros-args ros_args``; wait for it to end."""
    pytest.importorskip('rclpy')
    return run([str(BIN / executable), '--ros-args', *ros_args], cwd, domain)


def assert_refused(done: subprocess.CompletedProcess[str], program: str, *named: str) -> str:
    """Exit code 2, no traceback, and one ``PROGRAM: error:`` line naming every one of ``named``; that line."""
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-3000:]
    assert 'Traceback' not in output, output[-3000:]
    errors = [line for line in done.stderr.splitlines() if line.startswith(f'{program}: error: ')]
    assert len(errors) == 1, output[-3000:]
    for text in named:
        assert text in errors[0], errors[0]
    return errors[0]


@pytest.fixture
def busy_port() -> Iterator[int]:
    """A UDP port on the loopback bound by this test, so that nothing else can bind it."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind((LOOPBACK, 0))
        yield held.getsockname()[1]


def key_file(directory: Path) -> Path:
    return write_key(directory / 'run.key', generate_key())


# --- every node: a params file that rcl cannot read ------------------------------------------
@pytest.mark.parametrize('executable', sorted(EXECUTABLES.values()))
def test_a_missing_params_file_is_named(executable: str, tmp_path: Path) -> None:
    missing = tmp_path / 'nonexist.yaml'
    done = node(executable, '--params-file', str(PARAMS), '--params-file', str(missing), cwd=tmp_path)
    line = assert_refused(done, executable, str(missing), 'no such file')
    assert str(PARAMS) not in line


@pytest.mark.parametrize('executable', sorted(EXECUTABLES.values()))
def test_a_params_file_that_is_not_yaml_is_named_with_its_line(executable: str, tmp_path: Path) -> None:
    bad = tmp_path / 'bad_syntax.yaml'
    bad.write_text(BAD_YAML)
    done = node(executable, '--params-file', str(bad), cwd=tmp_path)
    assert_refused(done, executable, str(bad), 'line 4, column', 'expected valid YAML')


def test_a_directory_as_params_file_is_named(tmp_path: Path) -> None:
    done = node('riac-controller', '--params-file', str(tmp_path), cwd=tmp_path)
    assert_refused(done, 'riac-controller', str(tmp_path), 'not a file')


def test_a_params_file_of_an_unknown_section_is_named_before_rcl_reads_it(tmp_path: Path) -> None:
    typo = tmp_path / 'typo.yaml'
    typo.write_text('recordr:\n  ros__parameters:\n    bag:\n      path: x\n')
    done = node('riac-recorder', '--params-file', str(typo), cwd=tmp_path)
    assert_refused(done, 'riac-recorder', str(typo), 'recordr', 'did you mean recorder')


def test_a_parameter_rule_without_its_value_is_refused_in_one_line(tmp_path: Path) -> None:
    done = node('riac-mr-damper', '--params-file', str(PARAMS), '-p', 'voltage', cwd=tmp_path)
    assert_refused(done, 'riac-mr-damper', 'voltage', 'key:=value')


def test_what_rcl_alone_refuses_is_reported_in_one_line(tmp_path: Path) -> None:
    # A trailing --remap: rcl's own argument parser refuses it; riac does not read remap rules.
    done = node('riac-actuator', '--params-file', str(PARAMS), '--remap', cwd=tmp_path)
    assert_refused(done, 'riac-actuator', 'failed to initialize rcl', '--remap')


# --- the bridge's own address ----------------------------------------------------------------
def link_values(directory: Path, **bridge: object) -> dict[str, object]:
    return {'bridge.key_file': str(key_file(directory)), **{f'bridge.{k}': v for k, v in bridge.items()}}


def test_a_link_on_a_port_in_use_names_the_address_and_bind_port(tmp_path: Path, busy_port: int) -> None:
    config = BridgeLinkConfig.from_values(link_values(tmp_path, bind_host=LOOPBACK, bind_port=busy_port))
    with pytest.raises(ParameterError) as refused:
        BridgeLink(config)
    assert refused.value.key == 'bridge.bind_port'
    assert f'{LOOPBACK}:{busy_port}' in str(refused.value)


def test_a_link_on_an_address_not_of_this_machine_names_bind_host(tmp_path: Path) -> None:
    config = BridgeLinkConfig.from_values(link_values(tmp_path, bind_host='192.0.2.1', bind_port=0))  # TEST-NET-1
    with pytest.raises(ParameterError) as refused:
        BridgeLink(config)
    assert refused.value.key == 'bridge.bind_host'
    assert '192.0.2.1:0' in str(refused.value)


@pytest.mark.ros
def test_the_bridge_on_a_port_in_use_names_the_address_the_key_and_the_file(
    tmp_path: Path, busy_port: int, ros_domain: Callable[[], int]
) -> None:
    overlay = tmp_path / 'bridge.yaml'
    settings = {'key_file': str(key_file(tmp_path)), 'bind_host': LOOPBACK, 'bind_port': busy_port}
    overlay.write_text(yaml.safe_dump({'bridge': {'ros__parameters': {'bridge': settings}}}))
    done = node(
        'riac-bridge', '--params-file', str(PARAMS), '--params-file', str(overlay), cwd=tmp_path, domain=ros_domain()
    )
    assert_refused(done, 'riac-bridge', f'{LOOPBACK}:{busy_port}', 'bridge.bind_port', str(overlay))


# --- the reference target ----------------------------------------------------------------------
def test_the_reference_target_on_a_port_in_use_names_the_address(tmp_path: Path, busy_port: int) -> None:
    command = [sys.executable, '-m', 'riac_ros.cli.reference_target', '--params', str(PARAMS)]
    command += ['--bind', f'{LOOPBACK}:{busy_port}', '--peer', f'{LOOPBACK}:1', '--key-file', str(key_file(tmp_path))]
    done = run(command, tmp_path)
    assert_refused(done, 'riac-reference-target', f'--bind {LOOPBACK}:{busy_port}', 'cannot bind')


def test_the_reference_target_names_a_log_it_cannot_open(tmp_path: Path) -> None:
    log = tmp_path / 'missing' / 'target.csv'
    command = [sys.executable, '-m', 'riac_ros.cli.reference_target', '--params', str(PARAMS)]
    command += ['--bind', f'{LOOPBACK}:0', '--peer', f'{LOOPBACK}:1', '--key-file', str(key_file(tmp_path))]
    command += ['--log', str(log)]
    done = run(command, tmp_path)
    assert_refused(done, 'riac-reference-target', '--log', str(log))


def test_a_bag_path_that_cannot_be_made_is_named_with_its_file(tmp_path: Path) -> None:
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    params = tmp_path / 'recorder.yaml'
    params.write_text(f'recorder:\n  ros__parameters:\n    bag:\n      path: {blocker}/bag\n')
    done = node('riac-recorder', '--params-file', str(params), cwd=tmp_path)
    assert_refused(done, 'riac-recorder', str(params), 'recorder.bag.path', 'expected a new directory that can be made')
