"""The installed distribution: an ament_python package ``riac_ros`` that ``ros2 run`` can find and start.

A copy of the tracked sources is installed (not editable) into a fresh prefix, the way a ROS 2
workspace's install space holds it; then ament_index_python, with AMENT_PREFIX_PATH = that prefix,
is asked what ``ros2 run riac_ros <node>`` asks it, and the executables are started from outside
the checkout, importing the installed copy.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from riac_msgs_py.status import EXECUTABLES as NODE_EXECUTABLES
from tests.conftest import ROOT
from tests.installed import installed_env, pip_prefix

#: ``ros2 run riac_ros <executable>`` names (lib/riac_ros/) -> the console script each one runs.
EXECUTABLES = {node.value: script for node, script in NODE_EXECUTABLES.items()}

#: Every executable of lib/riac_ros: the nodes and the bridge's reference target.
ALL_EXECUTABLES = {**EXECUTABLES, 'reference_target': 'riac-reference-target'}


@pytest.fixture(scope='module')
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tracked sources, pip-installed into a new prefix."""
    return pip_prefix(tmp_path_factory)


def test_every_ros_executable_starts_a_declared_console_script() -> None:
    # One list of entry points: pyproject.toml's; setup.py only maps ros2 run names onto them.
    scripts = tomllib.loads((ROOT / 'pyproject.toml').read_text())['project']['scripts']
    assert set(ALL_EXECUTABLES.values()) <= set(scripts)
    assert scripts['riac-reference-target'] == 'riac_ros.cli.reference_target:main'
    assert not (ROOT / 'setup.cfg').read_text().count('console_scripts')


def test_package_xml_names_every_dependency_by_its_rosdep_key() -> None:
    # The keys of ros/rosdistro rosdep/base.yaml and rosdep/python.yaml (control and slycot: pip keys only).
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.findtext('name') == 'riac_ros'
    assert root.findtext('export/build_type') == 'ament_python'
    depends = {e.text for e in root.iter('exec_depend')}
    expected = {
        'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'rcl_interfaces',
        'builtin_interfaces', 'ament_index_python', 'launch', 'launch_ros', 'python3-numpy', 'python3-scipy',
        'python3-yaml', 'python3-matplotlib', 'python3-numba', 'python-control-pip', 'python-slycot-pip',
        'python3-rosbags-pip',
    }  # fmt: skip
    assert depends == expected


def test_ament_index_finds_the_package_and_every_executable(prefix: Path) -> None:
    packages = pytest.importorskip('ament_index_python.packages', reason='ament_index_python comes with ROS 2')
    get_package_prefix, get_package_share_directory = packages.get_package_prefix, packages.get_package_share_directory

    os.environ['AMENT_PREFIX_PATH'] = str(prefix)
    try:
        assert Path(get_package_prefix('riac_ros')) == prefix
        share = Path(get_package_share_directory('riac_ros'))
        assert '<name>riac_ros</name>' in (share / 'package.xml').read_text()
        assert (share / 'launch' / 'rths.launch.py').is_file()
        assert {'setup_a.yaml', 'setup_b.yaml'} <= {p.name for p in (share / 'params').iterdir()}
    finally:
        os.environ.pop('AMENT_PREFIX_PATH')
    for executable, script in ALL_EXECUTABLES.items():
        path = prefix / 'lib' / 'riac_ros' / executable
        assert path.is_file(), executable
        assert os.access(path, os.X_OK), executable
        assert (prefix / 'bin' / script).is_file(), script


@pytest.mark.ros
@pytest.mark.parametrize('executable', sorted(EXECUTABLES))
def test_ros2_run_starts_the_installed_executable(executable: str, prefix: Path, tmp_path: Path) -> None:
    # A parameter the node refuses makes it start, validate and stop at once (exit 2, naming the key):
    # enough to show that lib/riac_ros/<executable> runs the installed node.
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    sample_rate: -1.0\n')
    command = [str(prefix / 'lib' / 'riac_ros' / executable), '--ros-args', '--params-file', str(bad)]
    done = subprocess.run(
        command, cwd=tmp_path, env=installed_env(prefix), capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 2, done.stdout[-2000:] + done.stderr[-2000:]
    assert 'sample_rate' in done.stderr
    assert str(bad) in done.stderr


def test_the_installed_copy_carries_its_parameter_files_and_record(prefix: Path, tmp_path: Path) -> None:
    # From outside the checkout, the bundled setups and El Centro come from the installed package data.
    env = installed_env(prefix)
    probe = (
        'import json, riac_ros, riac_params, numerical_substructure.data as data; '
        'from importlib.resources import files; '
        'print(json.dumps([riac_ros.__file__, sorted(p.name for p in files(riac_params).iterdir()), '
        'sorted(p.name for p in files(data).iterdir())]))'
    )
    done = subprocess.run(
        [sys.executable, '-c', probe], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60, check=True
    )
    module, params, records = json.loads(done.stdout)
    assert Path(module).is_relative_to(prefix)
    assert {'setup_a.yaml', 'setup_b.yaml'} <= set(params)
    assert 'elcentro.AT2' in records
    design = subprocess.run(
        [str(prefix / 'bin' / 'riac'), 'design', '--params', 'setup_b', '--json'],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert design.returncode == 0, design.stderr[-2000:]
    assert json.loads(design.stdout)['closed_loop_stable'] is True
