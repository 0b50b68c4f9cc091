"""The actuator node: ``command`` in, ``measured`` (the LVDT) and ``piston`` (the true motion) out.

Step i takes command[i] and the force of step i-1 (from ``force``: the load cell's reading for
the force interlock, the specimen's true force acting back on the piston, i.e. the
control-structure interaction), passes the command through the interlocks, advances the
simulated servo-hydraulic actuator one sample and publishes measured[i] and piston[i].

It starts in equilibrium with the force the specimen exerts at rest, as ``SimulatedRig.reset``
does offline: the rest force of the MR damper that the ``mr_damper`` section of the same
parameter files describes (``csi.rest_force_from_damper``), the damper node's own.
Every command it applies is published on ``applied`` (after the interlocks). On a fault (its own
interlock, a silent input, a non-finite value, a peer's fault) the command ramps to the safe
position at the interlock's rate, one ramp step per sample period of wall-clock time, each
published on ``applied`` only (not on ``measured`` or ``piston``: a ramp must not drive the loop
on); the node finishes when the ramp is done. The end of the run ramps the same way (the
interlock tripped as ``end of run``), so the actuator is never left holding its last command: a
stop signal (Ctrl-C, SIGTERM) is a fault like any other. A hardware bridge node (``bridge``) has
the same topics and parameters.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.timer import Timer

from actuator_sim.actuator import ActuatorConfig, ServoHydraulicActuator
from actuator_sim.interlocks import ACTUATOR_LOOP_SCHEMA, END_OF_RUN, Interlock, InterlockConfig
from actuator_sim.mr_damper import MRDamperConfig
from riac_msgs_py.cdr import JointStateEncoder, JointStateValues
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.node_support import AppliedPublisher, SteppedNode, check_finite, run_node
from riac_msgs_py.parameters import Param, Schema, load_parameter_files
from riac_msgs_py.status import SATURATED_PREFIX, NodeName, StatusKey
from riac_msgs_py.topics import JOINT_NAMES, Topic

NODE_SCHEMA = Schema(
    ACTUATOR_LOOP_SCHEMA.node,
    (
        *ACTUATOR_LOOP_SCHEMA.params,
        Param(
            'csi.rest_force_from_damper',
            'bool',
            True,
            'start in equilibrium with the rest force of the mr_damper section of the same parameter files '
            '(false: at zero force)',
        ),
    ),
)


#: The input keys of a step (topic names, looked up once).
COMMAND = Topic.COMMAND.value
FORCE = Topic.FORCE.value


def _command(message: JointStateValues) -> tuple[float, ...]:
    return (message.position[0],)


def _forces(message: JointStateValues) -> tuple[float, ...]:
    return (message.effort[0], message.effort[1])


class ActuatorNode(SteppedNode):
    """Wrap :class:`actuator_sim.actuator.ServoHydraulicActuator` on the loop topics."""

    def __init__(
        self, params_files: Sequence[str], cli_args: Sequence[str] | None = None, *, bus: LoopBus | None = None
    ) -> None:
        super().__init__(NodeName.ACTUATOR, NODE_SCHEMA, params_files, cli_args, bus)
        self.actuator = ServoHydraulicActuator(ActuatorConfig.from_values(self.values))
        rest_force = specimen_rest_force(params_files) if self.values['csi.rest_force_from_damper'] else 0.0
        self.actuator.reset(rest_force)
        self.interlock = Interlock(InterlockConfig.from_values(self.values).within(self.actuator.config))
        self.measured = JointStateEncoder(JOINT_NAMES[Topic.MEASURED], self.sample_rate)
        self.piston = JointStateEncoder(JOINT_NAMES[Topic.PISTON], self.sample_rate)
        self.measured_publisher = self.create_loop_publisher(Topic.MEASURED.value)
        self.piston_publisher = self.create_loop_publisher(Topic.PISTON.value)
        self.applied = AppliedPublisher(self, self.sample_rate)
        self.setup_inputs((Topic.COMMAND, _command), {Topic.FORCE: (-1, (0.0, rest_force), _forces)})
        self.next_step = 0
        self.f_e = 0.0
        self.f_true = 0.0
        self._ramp_timer: Timer | None = None

    def compute_step(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        """x_m[i] and the piston state from x_c[i] and the forces of step i-1."""
        self.f_e, self.f_true = inputs[FORCE]
        x_c = self.interlock.filter(inputs[COMMAND][0], self.f_e)
        if self.interlock.tripped:
            # x_c is the ramp's first step (from the last safe command): apply it, then fault.
            self.apply(step, x_c)
            self.raise_fault(f'{self.interlock.fault_cause()} (step {step})')
            return
        x_m = self.apply(step, x_c)
        actuator = self.actuator
        if not check_finite(self, 'measured', step, x_m, actuator.x_piston, actuator.v_piston):
            return
        self.measured_publisher.publish(self.measured.encode(step, (x_m,)))
        self.piston_publisher.publish(self.piston.encode(step, (actuator.x_piston,), (actuator.v_piston,)))

    def apply(self, step: int, x_c: float) -> float:
        """Advance the actuator one sample with the interlocked x_c (m); publish it on ``applied``; x_m."""
        x_m = self.actuator.step(x_c, self.f_true)
        self.applied.publish(step, x_c, self.interlock.v_c, x_m, self.f_e)
        self.next_step = step + 1
        return x_m

    # --- the safe-stop ramp -------------------------------------------------------------------
    def finish_when_complete(self) -> None:
        """Once every step of the run is done: ramp to the safe position, then finish."""
        if self.run_length is not None and self.steps_done >= self.run_length:
            self.start_ramp(END_OF_RUN)

    def on_fault(self, cause: str) -> None:
        """Ramp to the safe position (see :meth:`start_ramp`)."""
        self.start_ramp(cause)

    def start_ramp(self, cause: str) -> None:
        """Trip the interlock (once) and ramp to the safe position, one step per sample period; finish when done."""
        self.interlock.trip(cause)
        if self._ramp_timer is None:
            self._ramp_left = self.interlock.ramp_steps_bound()
            self._ramp_timer = self.create_timer(1.0 / self.sample_rate, self.ramp_callback)

    def ramp_callback(self) -> None:
        """One step of the safe-stop ramp (a timer tick dropped only slows the ramp down)."""
        interlock = self.interlock
        if interlock.ramp_done or self._ramp_left <= 0:
            assert self._ramp_timer is not None
            self._ramp_timer.cancel()
            self.get_logger().info(f'safe-stop ramp done in {interlock.ramp_steps} steps at {interlock.x_c:g} m')
            self.finish()
            return
        self._ramp_left -= 1
        self.apply(self.next_step, interlock.ramp_step())

    def counters(self) -> dict[str, object]:
        """Status: saturation and interlock counts beside the base counters."""
        values = super().counters()
        values[StatusKey.SATURATED_STEPS] = self.actuator.saturated_steps
        values.update({SATURATED_PREFIX + name: count for name, count in self.actuator.saturation_counts.items()})
        values.update(self.interlock.counters())
        values[StatusKey.X_PISTON] = self.actuator.x_piston
        return values


def specimen_rest_force(params_files: Sequence[str]) -> float:
    """The force the specimen of ``params_files`` exerts at rest (its ``mr_damper`` section and ``/**``), N."""
    return MRDamperConfig.from_parameters(load_parameter_files(params_files)).rest_force


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros actuator --ros-args --params-file FILE``."""
    return run_node(ActuatorNode, args)
