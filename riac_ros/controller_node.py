"""The RIAC controller node: ``desired`` and ``measured`` in, ``command`` out.

Step i uses desired[i] and the latest measurement, measured[i-1] (zero before the first), and
publishes command[i]; the compensator variant is the ``compensator`` parameter.
"""

from __future__ import annotations

from collections.abc import Sequence

from riac_msgs_py.cdr import JointStateEncoder, JointStateValues
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.node_support import SteppedNode, check_finite, run_node
from riac_msgs_py.status import NodeName, StatusKey
from riac_msgs_py.topics import JOINT_NAMES, Topic
from riac_ros.control.config import CONTROLLER_SCHEMA, ControllerConfig
from riac_ros.control.controller import make_controller

#: The input keys of a step (topic names, looked up once).
DESIRED = Topic.DESIRED.value
MEASURED = Topic.MEASURED.value


def _position(message: JointStateValues) -> tuple[float, ...]:
    return (message.position[0],)


class ControllerNode(SteppedNode):
    """Wrap :func:`riac_ros.control.controller.make_controller` on the loop topics."""

    def __init__(
        self, params_files: Sequence[str], cli_args: Sequence[str] | None = None, *, bus: LoopBus | None = None
    ) -> None:
        super().__init__(NodeName.RIAC_CONTROLLER, CONTROLLER_SCHEMA, params_files, cli_args, bus)
        config = ControllerConfig.from_values(self.values)
        self.controller = make_controller(config)
        self.controller.reset()
        self.command = JointStateEncoder(JOINT_NAMES[Topic.COMMAND], self.sample_rate)
        self.command_publisher = self.create_loop_publisher(Topic.COMMAND.value)
        self.setup_inputs((Topic.DESIRED, _position), {Topic.MEASURED: (-1, (0.0,), _position)})
        self.get_logger().info(f'compensator {config.compensator}, {self.sample_rate:g} Hz')

    def compute_step(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        """x_c[i] from x_d[i] and x_m[i-1]."""
        x_c = self.controller.step(inputs[DESIRED][0], inputs[MEASURED][0])
        if check_finite(self, 'command', step, x_c):
            self.command_publisher.publish(self.command.encode(step, (x_c,)))

    def counters(self) -> dict[str, object]:
        """Status: the steps in which the anti-windup limited the command, beside the base counters."""
        values = super().counters()
        values[StatusKey.LIMITED_STEPS] = self.controller.limited_steps
        return values


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros riac_controller --ros-args --params-file FILE``."""
    return run_node(ControllerNode, args)
