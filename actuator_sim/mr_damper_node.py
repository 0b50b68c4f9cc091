"""The MR damper node: the specimen and its load cell, ``piston`` in, ``force`` out.

Step i takes the true piston displacement and velocity of step i, computes the specimen's
restoring force F[i] (``specimen``: the modified Bouc-Wen MR damper, or a linear one) and the
load cell's reading F_E[i], and publishes
force[i] with effort [F_E, F] (the true force feeds the actuator's control-structure
interaction in simulation). With hardware, the rig's load cell comes through the bridge and
this node does not run.
"""

from __future__ import annotations

from collections.abc import Sequence

from actuator_sim.mr_damper import MR_DAMPER_SCHEMA, LoadCell, MRDamperConfig, make_specimen
from riac_msgs_py.cdr import JointStateEncoder, JointStateValues
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.node_support import SteppedNode, check_finite, run_node
from riac_msgs_py.status import NodeName, StatusKey
from riac_msgs_py.topics import JOINT_NAMES, Topic

#: The input key of a step (the topic name, looked up once).
PISTON = Topic.PISTON.value


def _piston(message: JointStateValues) -> tuple[float, ...]:
    return (message.position[0], message.velocity[0])


class MRDamperNode(SteppedNode):
    """Wrap the specimen of :func:`actuator_sim.mr_damper.make_specimen` and its load cell on the loop topics."""

    def __init__(
        self, params_files: Sequence[str], cli_args: Sequence[str] | None = None, *, bus: LoopBus | None = None
    ) -> None:
        super().__init__(NodeName.MR_DAMPER, MR_DAMPER_SCHEMA, params_files, cli_args, bus)
        config = MRDamperConfig.from_values(self.values)
        self.damper = make_specimen(config)
        self.load_cell = LoadCell(config)
        self.damper.reset()
        self.load_cell.reset()
        self.force = JointStateEncoder(JOINT_NAMES[Topic.FORCE], self.sample_rate)
        self.force_publisher = self.create_loop_publisher(Topic.FORCE.value)
        self.setup_inputs((Topic.PISTON, _piston), {})

    def compute_step(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        """F[i] and F_E[i] from the piston's x[i], v[i]."""
        x, v = inputs[PISTON]
        force = self.damper.step(x, v)
        f_e = self.load_cell.measure(force)
        if check_finite(self, 'force', step, f_e, force):
            self.force_publisher.publish(self.force.encode(step, (x, x), (v, v), (f_e, force)))

    def counters(self) -> dict[str, object]:
        """Status: the command voltage beside the base counters."""
        values = super().counters()
        values[StatusKey.VOLTAGE] = self.damper.voltage
        return values


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros mr_damper --ros-args --params-file FILE``."""
    return run_node(MRDamperNode, args)
