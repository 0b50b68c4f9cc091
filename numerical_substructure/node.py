"""The numerical substructure node: the integrator, the pacing of the run, and ``/clock``.

It starts the run when the other nodes are up, then for every step i publishes desired[i]
(the trial displacement x_d[i]) and commits step i with force[i]. In lockstep mode step i+1
begins when force[i] arrives; in real-time mode a pacing thread begins each step at its
absolute wall-clock deadline t0 + i / sample_rate, holds the last force when force[i-1] is
late, counts the late and missed steps, and faults on persistent lateness (the schedule is
:class:`numerical_substructure.pacing.DeadlinePacer`). In either mode a watchdog faults the run
when no ``force`` has come for ``watchdog.timeout`` s (in real time at most
``timing.late_fault_steps`` sample periods: :func:`riac_msgs_py.runtime_parameters.input_timeout`;
before the first force: for ``timing.start_timeout`` s after step 0 began).
On any fault (its own or a peer's) no further step is trialled or committed. Its status ``done``
(with the number of steps) ends the run for every node.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from numerical_substructure.integrators import make_integrator
from numerical_substructure.pacing import Begin, Commit, DeadlinePacer, Fault
from numerical_substructure.substructure_config import SUBSTRUCTURE_SCHEMA, SubstructureConfig
from riac_msgs_py.cdr import JointStateDecoder, JointStateEncoder, encode_clock
from riac_msgs_py.collector import garbage_collection_paused
from riac_msgs_py.compiled import product, warm_up
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.node_support import RiacNode, check_finite, run_node, watchdog_period
from riac_msgs_py.parameters import Param, Schema
from riac_msgs_py.qos import clock_qos
from riac_msgs_py.status import PACING_NODE, NodeName, StatusKey, StatusText, run_of
from riac_msgs_py.topics import JOINT_NAMES, Topic, carries_effort, floor_names

#: Node parameters beside the substructure's core schema.
PACING_PARAMS = (
    Param(
        'start.wait_for',
        'string_array',
        (),
        'nodes of this namespace that must be up before step 0 (empty: the controller and either the actuator '
        'and the damper, or the bridge)',
        min_length=0,
    ),
    Param(
        'start.wait_for_ready',
        'string_array',
        (),
        "nodes of this namespace (by name or kind) whose 'ready' status must have come before step 0 (the "
        'recorder says ready once it hears every publisher); empty: the recorder, if one is up by then',
        min_length=0,
    ),
    Param('clock.publish', 'bool', True, 'publish /clock (sim time) every step'),
)

NODE_SCHEMA = Schema(SUBSTRUCTURE_SCHEMA.node, SUBSTRUCTURE_SCHEMA.params + PACING_PARAMS)


class SubstructureNode(RiacNode):
    """Integrate the frame and pace the run; see the module docstring."""

    def __init__(
        self, params_files: Sequence[str], cli_args: Sequence[str] | None = None, *, bus: LoopBus | None = None
    ) -> None:
        super().__init__(PACING_NODE, NODE_SCHEMA, params_files, cli_args, bus)
        config = SubstructureConfig.from_values(self.values)
        self.integrator = make_integrator(config)
        self.integrator.reset()
        self.acceleration = config.ground_motion().acceleration
        self.record_steps = int(self.acceleration.shape[0])
        self.run_length = self.record_steps
        self.desired = JointStateEncoder(
            JOINT_NAMES[Topic.DESIRED], self.sample_rate, effort=carries_effort(Topic.DESIRED)
        )
        self.desired_publisher = self.create_loop_publisher(Topic.DESIRED.value)
        self.response = JointStateEncoder(floor_names(config.dofs), self.sample_rate)
        frame = self.integrator.frame
        self._dofs = frame.n_dof
        self._mass = np.ascontiguousarray(frame.M)
        self._ground_inertia: list[float] = (frame.M @ frame.influence).tolist()
        self._mass_times_a = np.zeros(frame.n_dof)
        warm_up(product, self._mass, self._mass_times_a, self._mass_times_a)  # M is read-only: a call of its own
        self.response_publisher = self.create_loop_publisher(Topic.RESPONSE.value)
        self.publish_clock: bool = self.values['clock.publish']
        self.clock_publisher = self.create_publisher(Clock, Topic.CLOCK.value, clock_qos())
        self.force = JointStateDecoder(JOINT_NAMES[Topic.FORCE], self.sample_rate)
        self.force_subscription = self.create_loop_subscription(Topic.FORCE.value, self.force_callback)
        self.next_commit = 0
        self.published_at = [0.0] * self.record_steps
        self.pacer = DeadlinePacer(self.sample_rate, self.record_steps, self.values['timing.late_fault_steps'])
        self._pacing_thread: threading.Thread | None = None
        self._started = False
        self._ready_peers: set[str] = set()
        self._start_timer = self.create_timer(0.02, self.start_callback)
        self._last_force: float | None = None
        self._forces_seen = False
        self._watchdog = self.create_timer(watchdog_period(self.input_timeout), self.watchdog_callback)
        self._start_deadline = time.monotonic() + self.values['timing.start_timeout']
        self.get_logger().info(
            f'{config.integrator} integrator, {self.record_steps} steps at {self.sample_rate:g} Hz, '
            f'{self.values["timing.mode"]} mode'
        )

    # --- start --------------------------------------------------------------------------------
    def start_callback(self) -> None:
        """Begin step 0 once every node of start.wait_for is up and every one of start.wait_for_ready is ready.

        Both name nodes of this node's namespace. An empty start.wait_for (the default) waits for the
        controller and the actuator's side of the run, whichever it is: the simulated actuator and
        damper, or the bridge (:func:`riac_msgs_py.status.run_of`).
        """
        if self._started:
            return
        namespace = self.get_namespace()
        up = self.nodes_up()
        wait_for = self.values['start.wait_for'] or run_of(up).peers
        missing = sorted(set(wait_for) - up)
        # A recorder up in this namespace is waited for as well: a step published before it hears
        # the publishers could leave the history (depth LOOP_DEPTH) before it is recorded.
        wait_for_ready = set(self.values['start.wait_for_ready']) or ({NodeName.RECORDER.value} & up)
        unready = sorted(wait_for_ready - self._ready_peers)
        if missing or unready:
            if time.monotonic() > self._start_deadline:
                waiting = []
                if missing:
                    waiting.append(f'nodes not up in {namespace}: ' + ', '.join(missing))
                if unready:
                    waiting.append(f'nodes not ready in {namespace}: ' + ', '.join(unready))
                self.raise_fault(f'start: after {self.values["timing.start_timeout"]:g} s, ' + '; '.join(waiting))
            return
        self._started = True
        self._start_timer.cancel()
        self._last_force = time.monotonic()
        self.publish_status('ok', StatusText.RUNNING)
        if self.realtime:
            # The pacing thread and the executor share the GIL: hand it over within 0.1 ms, not
            # CPython's default 5 ms, so that neither waits a whole interval for the other.
            sys.setswitchinterval(1e-4)
            self._pacing_thread = threading.Thread(target=self.pace_realtime, name='riac-pacer', daemon=True)
            self._pacing_thread.start()
        else:
            self.begin_step(0)

    # --- the step -----------------------------------------------------------------------------
    def begin_step(self, step: int) -> None:
        """Trial step ``step`` and publish desired[step] (and /clock)."""
        x_d = self.integrator.trial(float(self.acceleration[step]))
        if not check_finite(self, 'desired', step, x_d):
            return
        self.published_at[step] = time.perf_counter()
        self.desired_publisher.publish(self.desired.encode(step, (x_d,), (self.integrator.v_d,)))
        if self.publish_clock:
            self.clock_publisher.publish(encode_clock(step, self.sample_rate))

    def commit_step(self, step: int, f_e: float) -> None:
        """Accept step ``step`` with its measured force; publish the committed floor response.

        Its effort is the net force on each floor, M (a + iota a_g) (N): the floors' absolute
        accelerations times their masses, which by the equation of motion is -(C v + K x + gamma f_e).
        """
        integrator = self.integrator
        integrator.commit(f_e)
        state = integrator.committed_state()
        n = self._dofs
        product(self._mass, state[2 * n :], self._mass_times_a)
        a_g = float(self.acceleration[step])
        values = state.tolist()
        net_force = [f + m * a_g for f, m in zip(self._mass_times_a.tolist(), self._ground_inertia, strict=True)]
        self.response_publisher.publish(self.response.encode(step, values[:n], values[n : 2 * n], net_force))
        self.next_commit = step + 1
        self.step_finished()

    def force_callback(self, data: bytes) -> None:
        """force[i] (serialized): commit step i (lockstep: and begin step i+1)."""
        if self.ended or self.fault is not None:
            return
        self._last_force = time.monotonic()
        self._forces_seen = True
        try:
            message = self.force.decode(data)
        except ValueError as exc:
            self.raise_fault(f'unreadable force message: {exc}')
            return
        step = message.step
        f_e = message.effort[0]
        if not check_finite(self, 'force', step, f_e):
            return
        if step < self.record_steps:
            self.latency.add(time.perf_counter() - self.published_at[step])
        if self.realtime:
            self.pacer.force_arrived(step, f_e)
            return
        if step != self.next_commit:
            self.raise_fault(f'force of step {step} arrived while step {self.next_commit} was expected')
            return
        self.commit_step(step, f_e)
        if self.next_commit < self.record_steps:
            self.begin_step(self.next_commit)
        else:
            self.finish()

    def watchdog_callback(self) -> None:
        """Fault when ``force`` stopped arriving mid-run (before the first: after ``timing.start_timeout``)."""
        if self._last_force is None or self.fault is not None or self.finished.done():
            return
        silent = time.monotonic() - self._last_force
        allowed = self.input_timeout if self._forces_seen else self.values['timing.start_timeout']
        if silent > allowed:
            self.raise_fault(f'watchdog: no force for {silent:.2f} s after step {self.next_commit - 1}')

    # --- real time ----------------------------------------------------------------------------
    def pace_realtime(self) -> None:
        """Do what the pacer says at each deadline, with the cyclic garbage collector paused (pacing thread).

        No action is taken once the node has faulted (its own fault or a peer's).
        """
        with garbage_collection_paused():
            for action in self.pacer.actions():
                if self.fault is not None:
                    return
                match action:
                    case Begin(step=step):
                        self.begin_step(step)
                    case Commit(step=step, f_e=f_e):
                        self.commit_step(step, f_e)
                    case Fault(cause=cause):
                        self.raise_fault(cause)
                        return
            self.finish()

    def counters(self) -> dict[str, object]:
        """Status: run length, deadline misses, late steps beside the base counters."""
        values = super().counters()
        values.update(
            {
                StatusKey.RUN_LENGTH: self.record_steps,
                StatusKey.DEADLINE_MISSES: self.pacer.deadline_misses,
                StatusKey.LATE_INPUTS: self.pacer.late_steps,
            }
        )
        return values

    def status_callback(self, message: DiagnosticArray) -> None:
        """Beside the base's handling: note the peers (name, kind) that said they are ready (start.wait_for_ready)."""
        item = message.status[0]
        if item.message == StatusText.READY:
            self._ready_peers.update((item.name, item.hardware_id))
        super().status_callback(message)

    def on_fault(self, cause: str) -> None:
        """Stop integrating: no further step begins; report and end."""
        self.finish()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros numerical_substructure --ros-args --params-file FILE``."""
    return run_node(SubstructureNode, args)
