"""The cores import without ROS: every module but the node wrappers loads with rclpy and the message packages absent.

The check runs in a fresh interpreter in which importing rclpy, rosidl or any ROS message package
fails, as on a machine with numpy/scipy/control alone (STYLE.md: "a test imports every core with
rclpy absent from the path").
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import pytest

import actuator_sim
import numerical_substructure
import riac_msgs_py
import riac_ros

#: The ROS side: modules that are rclpy wrappers by design (nodes, QoS, ROS parameters, messages).
ROS_MODULES = {
    'actuator_sim.actuator_node',
    'actuator_sim.bridge.node',
    'actuator_sim.mr_damper_node',
    'numerical_substructure.node',
    'riac_msgs_py.loop_endpoints',
    'riac_msgs_py.messages',
    'riac_msgs_py.node_support',
    'riac_msgs_py.qos',
    'riac_msgs_py.ros_parameters',
    'riac_ros.controller_node',
    'riac_ros.recorder_node',
    'riac_ros.studies.bench.rclpy_floor',
}
#: Top-level packages that only a ROS installation has.
ROS_PACKAGES = (
    'rclpy',
    'rosidl_runtime_py',
    'rpyutils',
    'sensor_msgs',
    'diagnostic_msgs',
    'rosgraph_msgs',
    'std_msgs',
    'builtin_interfaces',
)

BLOCKER = """
import importlib.abc, json, sys
BLOCKED = set({blocked!r})
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            raise ModuleNotFoundError(f'{{name}} is blocked: cores must not import ROS')
        return None
sys.meta_path.insert(0, Blocker())
failed = {{}}
for module in {modules!r}:
    try:
        __import__(module)
    except Exception as exc:
        failed[module] = f'{{type(exc).__name__}}: {{exc}}'
print(json.dumps(failed))
"""


def core_modules() -> list[str]:
    names = []
    for package in (riac_ros, riac_msgs_py, numerical_substructure, actuator_sim):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):
            if info.name not in ROS_MODULES:
                names.append(info.name)
    return sorted(names)


def test_every_core_module_imports_without_ros() -> None:
    modules = core_modules()
    assert 'riac_ros.control.controller' in modules
    assert 'riac_ros.cli.run' in modules  # the CLI loads ROS only when a ROS run starts
    code = BLOCKER.format(blocked=ROS_PACKAGES, modules=modules)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=True)
    assert json.loads(done.stdout) == {}


def test_the_blocker_would_catch_a_node_module() -> None:
    # The check can fail: a node wrapper does not import under it.
    code = BLOCKER.format(blocked=ROS_PACKAGES, modules=['riac_ros.controller_node'])
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=True)
    assert 'riac_ros.controller_node' in json.loads(done.stdout)


#: Node modules whose start-up needs no scipy.signal (2 s of import on these machines, most of a node's
#: start): the default noise, plant and record paths import it only where they use it.
LEAN_NODES = ('actuator_sim.actuator_node', 'actuator_sim.mr_damper_node', 'numerical_substructure.node')


@pytest.mark.ros
def test_the_simulated_rig_and_substructure_nodes_start_without_scipy_signal() -> None:
    script = (
        'import json, sys\n'
        f'for module in {LEAN_NODES!r}:\n'
        '    __import__(module)\n'
        'from riac_msgs_py.parameters import load_parameter_files\n'
        'from actuator_sim.rig import SimulatedRig\n'
        'from numerical_substructure.substructure_config import SubstructureConfig\n'
        "parameters = load_parameter_files(['setup_a'])\n"
        'SimulatedRig.from_parameters(parameters)\n'
        'SubstructureConfig.from_parameters(parameters).ground_motion()\n'
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('scipy.signal', 'scipy.stats')))))\n"
    )
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []
