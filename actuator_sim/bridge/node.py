"""The bridge node: the actuator node's topics and parameters, with real hardware behind a UDP link.

Step i takes command[i], passes it through the interlocks (:mod:`actuator_sim.interlocks`), sends
it to the real-time target (:mod:`actuator_sim.bridge.link`) and publishes measured[i] from the
target's measurement of that step. With ``bridge.force_source: target`` (the default) the rig's
load cell comes through the bridge too: the bridge also publishes force[i] with effort
[F_E, F_E] (the true force is unknown), and no mr_damper node runs. With ``topic`` another node
publishes ``force`` and the bridge joins force[i-1] into step i as the actuator node does. No
``piston`` topic: the true motion of hardware is not known.

Faults: a command or force past an interlock limit set to ``fault``, NaN or inf anywhere, an
implausible measurement (:class:`actuator_sim.bridge.link.Plausibility`: outside the LVDT or
load-cell range, or faster than the rig can move; never published), no valid measurement within
``bridge.link_timeout`` (lockstep: of the step's answer; real time: of any tick of the target's
clock), more than ``bridge.lost_limit`` datagrams lost in a row, the target reporting its own
interlock (in real time also when the host stalled past the target's prediction horizon) or a
refused command, a stalled command topic (``watchdog.timeout``) or a peer's fault. On any of
them the node reports the cause on ``status``, sends the safe-stop ramp to the target (one
command per sample period, from the last safe command to the safe position), and finishes when
the ramp is done. The end of a run sends the same ramp, without a fault, as the simulated
actuator does; its last packet ends the target's serving. Every command sent, the ramp's
included, is published on ``applied`` with the target's latest measurement.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

from actuator_sim.actuator import ACTUATOR_SCHEMA
from actuator_sim.bridge.link import BRIDGE_PARAMS, BridgeLink, BridgeLinkConfig
from actuator_sim.bridge.protocol import COUNTER_NAMES, TargetStatus, key_file_exposure
from actuator_sim.interlocks import END_OF_RUN, INTERLOCK_PARAMS, Interlock, InterlockConfig
from riac_msgs_py.cdr import JointStateEncoder, JointStateValues
from riac_msgs_py.loop_bus import LoopBus
from riac_msgs_py.node_support import AppliedPublisher, SteppedNode, check_finite, run_node
from riac_msgs_py.parameters import Param, Schema
from riac_msgs_py.status import NodeName, StatusKey
from riac_msgs_py.topics import JOINT_NAMES, Topic

NODE = NodeName.BRIDGE.value


def bridge_schema(node: str = NODE) -> Schema:
    """The actuator's schema plus the interlock and ``bridge.*`` keys, for the node named ``node``."""
    params: dict[str, Param] = {}
    for param in (*ACTUATOR_SCHEMA.params, *INTERLOCK_PARAMS, *BRIDGE_PARAMS):
        params.setdefault(param.key, param)
    return Schema(node, tuple(params.values()))


BRIDGE_SCHEMA = bridge_schema()


#: The input keys of a step (topic names, looked up once).
COMMAND = Topic.COMMAND.value
FORCE = Topic.FORCE.value


def _command(message: JointStateValues) -> tuple[float, ...]:
    return (message.position[0],)


def _measured_force(message: JointStateValues) -> tuple[float, ...]:
    return (message.effort[0],)


#: The keys whose errors come after start (the bridge's own address, its key file): they name the file that set them.
SOURCED_KEYS = ('bridge.bind_host', 'bridge.bind_port', 'bridge.key_file')


class BridgeNode(SteppedNode):
    """Drive a real-time target over :class:`actuator_sim.bridge.link.BridgeLink` on the loop topics.

    Parameters
    ----------
    params_files : sequence of str
    cli_args : sequence of str, optional
    name : str
        The node name and the YAML section it reads (``actuator`` stands it in for the simulated
        actuator without changing the other nodes' settings).
    """

    def __init__(
        self,
        params_files: Sequence[str],
        cli_args: Sequence[str] | None = None,
        *,
        name: str = NODE,
        bus: LoopBus | None = None,
    ) -> None:
        super().__init__(name, bridge_schema(name), params_files, cli_args, bus)
        self.interlock = Interlock(InterlockConfig.from_values(self.values, node=name))
        self.link = BridgeLink(BridgeLinkConfig.from_values(self.sourced(SOURCED_KEYS), node=name))
        exposure = key_file_exposure(self.link.config.key_file, key='bridge.key_file')
        if exposure is not None:
            self.get_logger().warning(exposure)
        self.force_from_target = self.values['bridge.force_source'] == 'target'
        self.f_e = 0.0
        self._last_measured: tuple[int, float] | None = None
        self.ramp_steps = 0
        self._ramp: threading.Thread | None = None
        self._ramp_stop = threading.Event()
        self._finish_lock = threading.Lock()
        self._ended = False
        self.applied = AppliedPublisher(self, self.sample_rate)
        self.measured = JointStateEncoder(JOINT_NAMES[Topic.MEASURED], self.sample_rate)
        self.measured_publisher = self.create_loop_publisher(Topic.MEASURED.value)
        if self.force_from_target:
            self.force = JointStateEncoder(JOINT_NAMES[Topic.FORCE], self.sample_rate)
            self.force_publisher = self.create_loop_publisher(Topic.FORCE.value)
            self.setup_inputs((Topic.COMMAND, _command), {})
        else:
            self.setup_inputs((Topic.COMMAND, _command), {Topic.FORCE: (-1, (0.0,), _measured_force)})
        if self.realtime:
            self._link_timer = self.create_timer(max(1e-3, self.link.config.link_timeout / 4), self.link_callback)
        host, port = self.link.address
        target = self.link.config.target
        self.get_logger().info(
            f'bridge {host}:{port} -> target {target[0]}:{target[1]}, {self.values["timing.mode"]} mode, '
            f'force from {self.values["bridge.force_source"]}'
        )

    # --- the step ------------------------------------------------------------------------------
    def compute_step(self, step: int, inputs: dict[str, tuple[float, ...]]) -> None:
        """Send the interlocked x_c[i]; publish x_m[i] (and F_E[i]) from the target's answer."""
        if not self.force_from_target:
            self.f_e = inputs[FORCE][0]
        x_c = self.interlock.filter(inputs[COMMAND][0], self.f_e)
        if self.interlock.tripped is not None:
            self.raise_fault(f'{self.interlock.fault_cause()} (step {step})')
            return
        link = self.link
        answered = link.exchange(step, x_c)
        measurement = link.measurement
        x_m, f_e = measurement.x_m, measurement.f_e
        if link.last_sent_step == step:  # the target has the command, answered or not
            self.applied.publish(step, x_c, self.interlock.v_c, x_m, f_e)
        if not answered:
            self.raise_fault(f'bridge link: {link.failure}')
            return
        if not check_finite(self, 'measured', step, x_m, f_e):
            return
        implausible = link.config.plausibility.check(x_m, f_e, step, self._last_measured)
        if implausible is not None:
            self.raise_fault(f'bridge link: implausible measurement: {implausible}')
            return
        if measurement.status & TargetStatus.INTERLOCK:
            self.raise_fault(f'bridge link: the target reports its own interlock tripped at step {step}')
            return
        if measurement.status & TargetStatus.REFUSED:
            self.raise_fault(f'bridge link: the target refused a command (at step {step})')
            return
        self._last_measured = (step, x_m)
        self.measured_publisher.publish(self.measured.encode(step, (x_m,)))
        if self.force_from_target:
            self.force_publisher.publish(self.force.encode(step, (x_m, x_m), None, (f_e, f_e)))
        self.f_e = f_e

    def link_callback(self) -> None:
        """Real time: take the target's ticks between steps; fault when the link falls silent."""
        link = self.link
        if self.fault is not None or self.finished.done() or link.last_valid is None:
            return
        link.poll(0.0)
        silent = link.silent_for()
        if silent > link.config.link_timeout:
            self.raise_fault(f'bridge link: no valid measurement for {silent:.3f} s (link timeout)')
        elif link.last_status & TargetStatus.INTERLOCK:
            self.raise_fault('bridge link: the target reports its own interlock tripped (past its horizon)')

    # --- faults, the ramp and the end ----------------------------------------------------------
    def finish_when_complete(self) -> None:
        """Once every step of the run is done: the safe-stop ramp to the safe position, then finish."""
        if self.run_length is not None and self.steps_done >= self.run_length:
            self.start_ramp(END_OF_RUN)

    def on_fault(self, cause: str) -> None:
        """The safe-stop ramp (see :meth:`start_ramp`)."""
        self.start_ramp(cause)

    def start_ramp(self, cause: str) -> None:
        """Trip the interlock (once) and send the safe-stop ramp (a thread); it finishes the node when done."""
        self.interlock.trip(cause)
        if self._ramp is None:
            self._ramp = threading.Thread(
                target=self._run_ramp, args=(self.link.last_sent_step + 1,), name='riac-bridge-ramp', daemon=True
            )
            self._ramp.start()

    def _run_ramp(self, first_step: int) -> None:
        self.ramp_steps = self.link.run_ramp(self.interlock, first_step, self._ramp_stop, self._ramp_applied)
        self._ended = True
        if self.interlock.ramp_done:
            self.get_logger().info(f'safe-stop ramp done in {self.ramp_steps} steps at {self.interlock.x_c:g} m')
        else:
            self.get_logger().error('safe-stop ramp cut short: the target was asked for its own abort')
        self.finish()

    def _ramp_applied(self, step: int, x_c: float) -> None:
        """A ramp packet went out: publish it on ``applied`` with the target's latest measurement."""
        measurement = self.link.measurement
        self.applied.publish(step, x_c, self.interlock.v_c, measurement.x_m, measurement.f_e)

    def finish(self) -> None:
        """End the run: after the ramp; without one (nothing was sent) tell the target the run ended."""
        ramp = self._ramp
        if ramp is not None and ramp.is_alive() and threading.current_thread() is not ramp:
            return
        with self._finish_lock:
            if self.fault is None and not self._ended:
                self._ended = True
                self.link.end(self.link.last_sent_step + 1, self.interlock.x_c)
            super().finish()

    def close(self) -> None:
        """Let a running ramp end (bounded; then the target is asked for its own abort), close the link."""
        ramp = self._ramp
        if ramp is not None:
            ramp.join(timeout=1.0 + 1.5 * self.interlock.ramp_steps_bound() / self.sample_rate)
            if ramp.is_alive():
                self._ramp_stop.set()
                ramp.join(timeout=1.0)
        elif not self._ended:
            self._ended = True
            self.link.end(self.link.last_sent_step + 1, self.interlock.x_c)
        self.link.close()

    def counters(self) -> dict[str, object]:
        """Status: link counters, target status, interlock counters beside the base counters."""
        values = super().counters()
        link = getattr(self, 'link', None)
        if link is not None:
            values.update(link.stats.as_dict())
            values['link.sent'] = link.sent
            values['link.resent'] = link.resent
            values['link.substituted'] = link.substituted
            values['link.late_ticks'] = link.late_ticks
            counters = link.latest.counters
            values.update({f'target.{name}': getattr(counters, name) for name in COUNTER_NAMES})
            bits = [flag.name or '' for flag in TargetStatus if link.last_status & flag]
            values[StatusKey.TARGET_STATUS] = ' '.join(bits) or 'none'
        interlock = getattr(self, 'interlock', None)
        if interlock is not None:
            values.update(interlock.counters())
        return values


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run riac_ros bridge --ros-args --params-file FILE``."""
    return run_node(BridgeNode, args)
