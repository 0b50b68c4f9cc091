"""The fault campaign: short ROS runs with one injected fault each, and what each must leave behind.

Every scenario is a lockstep ROS run of setup A (the first 2 s of 0.5 x El Centro, 1.75 s with
``quick``) with one fault injected at step ``at`` from outside the production nodes:

- a *relay* (the injector node, in this process) stands between a topic's publisher and chosen
  subscribers, which are remapped to ``fault_injection/<topic>``; it forwards every message but
  drops, or overwrites one value of, those of a window of steps. The recorder keeps the true
  topic; the consumers see the fault;
- a *signal* to a node's process (``processes`` runs): SIGKILL kills it, SIGSTOP stalls it (it is
  resumed with SIGCONT once a fault has been reported, so that it can say so too);
- the reference target's own ``--fault`` options (bridge runs): malformed, spoofed or no answers;
- a stop signal to the run itself (SIGTERM to this process, as ``kill`` or a supervisor sends it).

Each run is then judged from its bag and status alone (:func:`check`): the outcome (the first
fault's cause, or none), every command the actuator applied (``applied``) within the stroke
interlock, the safe-stop ramp within ``interlock.safe.rate`` and ending at the safe position (a
run without fault ends with the actuator's or the bridge's end-of-run ramp, judged the same way),
every loop topic gap-free from step 0 up to the injection, every live node's fault on
``status``, and the substructure no further than the loop could carry it past the injection.
For bridge runs the target's own log (what the rig was given) is checked as well.
"""

from __future__ import annotations

import math
import os
import re
import signal
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from actuator_sim.bridge.protocol import CommandFlag
from actuator_sim.interlocks import InterlockConfig, SafeMode
from numerical_substructure.error_indices import paper_indices
from riac_msgs_py.bag import RunBag, read_run_bag
from riac_msgs_py.parameters import WILDCARD, ParameterSet, load_parameter_files, overlay
from riac_msgs_py.runtime_parameters import TimingMode
from riac_msgs_py.status import (
    LINK_DROP_PREFIX,
    PACING_NODE,
    NodeName,
    StatusKey,
    fault_cause,
    is_fault,
    is_reported,
)
from riac_msgs_py.topics import Topic
from riac_ros.run.options import ActuatorKind
from riac_ros.run.ros_run import RUN_NODES, RosRunResult, RunControl, RunHooks, run_ros

#: The relay's output topics are ``fault_injection/<topic>``.
RELAY_NAMESPACE = 'fault_injection'

#: Relative tolerance on the ramp rate: each ramp step is x + v / fs with |v| <= rate, so its
#: backward difference times fs is v to a few ulps of x fs (~1e-14 m/s); 1e-9 is far above that.
RATE_TOLERANCE = 1e-9

#: Steps the loop may run on after a signal is sent to a process (``processes`` runs, lockstep):
#: the kill or stop lands within ~10 ms, at most ~1700 steps/s (DESIGN.md), so within 16 steps.
SIGNAL_LATENCY_STEPS = 16

#: Steps a composed lockstep run may go on after a stop signal: it is looked at every 50 ms
#: (riac_msgs_py.node_support.STOP_POLL), at up to ~11,000 steps/s (DESIGN.md's composed figure).
STOP_LATENCY_STEPS = 600

#: Run settings of every scenario (laid over the parameter files): short watchdog and drain.
CAMPAIGN_SETTINGS: dict[str, dict[str, Any]] = {
    WILDCARD: {'watchdog.timeout': 0.5, 'timing.mode': TimingMode.LOCKSTEP.value},
    NodeName.RECORDER.value: {'bag.drain_timeout': 1.0},
}


@dataclass(frozen=True)
class Relay:
    """Forward ``topic`` to ``consumers`` (remapped), corrupting steps ``at`` .. ``at + count - 1``.

    ``value`` None drops those messages; else ``field``[``index``] is set to it (times the stroke
    interlock's limit with ``per_stroke``).
    """

    topic: Topic
    consumers: tuple[NodeName, ...]
    count: int = 1
    field: str = 'position'
    index: int = 0
    value: float | None = None
    per_stroke: bool = False


@dataclass(frozen=True)
class Scenario:
    """One fault tried: how it is injected and what must come of it.

    Attributes
    ----------
    name, fault, injected : str
        Key, what is tried, how it is injected (the table's words).
    expect : str or None
        Regular expression the first fault's cause must match; None: the run must complete.
    actuator : ActuatorKind
    processes : bool
        One process per node (needed to signal a node).
    relay : Relay, optional
    signal_node, signum : optional
        The node whose process gets ``signum`` when force[at] is seen.
    signal_run : bool
        ``signum`` goes to the run itself (this process) instead.
    target_faults : tuple of str
        ``riac-reference-target --fault`` kinds, each from ``at`` for ``count`` steps (None: to the end).
    count : int or None
    dead : tuple of str
        Nodes that cannot report (killed).
    carried : int
        Most steps the substructure may commit from step ``at`` on (the loop's reach; see the checks).
    drops : mapping of str to int
        Bridge link drop counters (``link.drop.<reason>``) the run must end with, per step of ``count``.
    same_j1_as : str, optional
        A scenario whose J1 this one must equal exactly (the faults had no effect on the test).
    lead : int
        Steps before ``at`` the injection starts (a burst that must end inside the run).
    """

    name: str
    fault: str
    injected: str
    expect: str | None
    actuator: ActuatorKind = ActuatorKind.SIM
    processes: bool = False
    relay: Relay | None = None
    signal_node: NodeName | None = None
    signum: int = 0
    signal_run: bool = False
    target_faults: tuple[str, ...] = ()
    count: int | None = None
    dead: tuple[NodeName, ...] = ()
    carried: int = 0
    drops: Mapping[str, int] = field(default_factory=dict)
    same_j1_as: str | None = None
    lead: int = 0


MALFORMED = {'garbage': 'magic', 'corrupt': 'tag', 'short': 'short', 'long': 'long'}
SPOOFED = {'spoof': 'address', 'replay': 'out_of_order', 'duplicate': 'duplicate', 'future_step': 'step'}
BURST = 64

SCENARIOS: tuple[Scenario, ...] = (
    Scenario('clean_sim', 'none (simulated actuator)', 'nothing', None),
    Scenario(
        'clean_bridge',
        'none (bridge to the reference target)',
        'nothing',
        None,
        ActuatorKind.BRIDGE,
        same_j1_as='clean_sim',
    ),
    Scenario(
        'damper_killed',
        'damper node killed mid-run',
        'SIGKILL to the mr_damper process on force[{at}]',
        r'^watchdog: no ',
        processes=True,
        signal_node=NodeName.MR_DAMPER,
        signum=signal.SIGKILL,
        dead=(NodeName.MR_DAMPER,),
        carried=SIGNAL_LATENCY_STEPS,
    ),
    Scenario(
        'controller_stalled',
        'controller stalled',
        'SIGSTOP to the riac_controller process on force[{at}] (SIGCONT after the fault)',
        r'^watchdog: no ',
        processes=True,
        signal_node=NodeName.RIAC_CONTROLLER,
        signum=signal.SIGSTOP,
        carried=SIGNAL_LATENCY_STEPS,
    ),
    Scenario(
        'run_stopped',
        'run stopped by SIGTERM',
        'SIGTERM to the riac process on force[{at}] (what kill, systemd or a nohup job gets)',
        r'^stopped by SIGTERM$',
        signum=signal.SIGTERM,
        signal_run=True,
        carried=STOP_LATENCY_STEPS,
        lead=512,
    ),
    Scenario(
        'dropped_burst',
        f'burst of {BURST} dropped messages',
        'relay drops force[{at} .. {last}] on the way to the actuator',
        r'^watchdog: no ',
        relay=Relay(Topic.FORCE, (NodeName.ACTUATOR,), BURST),
        carried=1,
    ),
    Scenario(
        'nan_force',
        'NaN in the force',
        'relay sets F_E of force[{at}] to NaN on the way to the substructure and the actuator',
        r'^non-finite force at step {at}',
        relay=Relay(Topic.FORCE, (PACING_NODE, NodeName.ACTUATOR), 1, 'effort', 0, math.nan),
    ),
    Scenario(
        'stroke_step',
        'command step past the stroke',
        'relay sets command[{at}] to twice the stroke limit on the way to the actuator',
        r'^interlock: stroke \S+ m past the limit',
        relay=Relay(Topic.COMMAND, (NodeName.ACTUATOR,), 1, 'position', 0, 2.0, per_stroke=True),
    ),
    Scenario(
        'bridge_malformed',
        'malformed packets on the bridge',
        f'target adds {", ".join(MALFORMED)} datagrams beside each answer of steps {{at}} .. {{last}}',
        None,
        ActuatorKind.BRIDGE,
        target_faults=tuple(MALFORMED),
        count=BURST,
        drops=dict.fromkeys(MALFORMED.values(), 1),
        same_j1_as='clean_sim',
        lead=2 * BURST,
    ),
    Scenario(
        'bridge_spoofed',
        'spoofed, replayed, duplicated packets on the bridge',
        f'target adds {", ".join(SPOOFED)} datagrams beside each answer of steps {{at}} .. {{last}}',
        None,
        ActuatorKind.BRIDGE,
        target_faults=tuple(SPOOFED),
        count=BURST,
        drops=dict.fromkeys(SPOOFED.values(), 1),
        same_j1_as='clean_sim',
        lead=2 * BURST,
    ),
    Scenario(
        'target_silent',
        'target going silent',
        'target sends no answer from step {at} on',
        r'^bridge link: no valid measurement of step {at}',
        ActuatorKind.BRIDGE,
        target_faults=('silent',),
    ),
)


@dataclass
class Outcome:
    """One scenario's run, judged: the table's row and every failed check."""

    scenario: Scenario
    at: int
    fault: str | None = None
    max_x_c: float = math.nan
    stroke_limit: float = math.nan
    max_ramp_rate: float = math.nan
    safe_rate: float = math.nan
    ramp_steps: int = 0
    complete_to: int = 0
    committed: int = 0
    reporters: list[str] = field(default_factory=list)
    J1: float = math.nan
    failures: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        """Every check held."""
        return not self.failures

    def row(self) -> dict[str, Any]:
        """The table's row as plain values (``riac faults --json``)."""
        scenario = self.scenario
        return {
            'scenario': scenario.name,
            'fault': scenario.fault,
            'injected': scenario.injected.format(at=self.at, last=self.at + BURST - 1),
            'expected': scenario.expect.format(at=self.at) if scenario.expect else 'run completes',
            'outcome': self.fault or 'completed',
            'max_abs_x_c_m': self.max_x_c,
            'stroke_limit_m': self.stroke_limit,
            'max_ramp_rate_m_s': self.max_ramp_rate,
            'safe_rate_m_s': self.safe_rate,
            'ramp_steps': self.ramp_steps,
            'bag_complete_to_step': self.complete_to - 1,
            'committed_steps': self.committed,
            'reported_by': self.reporters,
            'J1': self.J1,
            'passed': self.passed,
            'failures': self.failures,
            'wall_s': self.wall_s,
        }


# --- injection ---------------------------------------------------------------------------------
def hooks_for(scenario: Scenario, at: int, stroke_limit: float, sample_rate: float) -> RunHooks:
    """The hooks that inject ``scenario``'s fault at step ``at`` (``stroke_limit`` m, ``sample_rate`` Hz)."""
    relay = scenario.relay
    arguments: dict[str, list[str]] = {}
    if relay is not None:
        for consumer in relay.consumers:
            arguments[consumer] = ['-r', f'{relay.topic.value}:={RELAY_NAMESPACE}/{relay.topic.value}']
    span = '' if scenario.count is None else f':{scenario.count}'
    target = [item for kind in scenario.target_faults for item in ('--fault', f'{kind}:{at}{span}')]
    needs_node = relay is not None or scenario.signal_node is not None or scenario.signal_run

    def extra_nodes(control: RunControl) -> Sequence[Any]:
        return [make_injector(scenario, at, stroke_limit, sample_rate, control)]

    return RunHooks(arguments, target, extra_nodes if needs_node else None)


def make_injector(scenario: Scenario, at: int, stroke_limit: float, sample_rate: float, control: RunControl) -> Any:
    """The injector node of ``scenario`` (imports rclpy): the relay, or the signal at force[at]."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from riac_msgs_py.messages import message_step
    from riac_msgs_py.qos import loop_qos, status_qos

    class FaultInjector(Node):
        """Relay a topic with a corrupted window, or signal a node's process at force[at]."""

        def __init__(self) -> None:
            super().__init__('fault_injector')
            self.signalled = False
            self.resumed = False
            relay = scenario.relay
            if relay is not None:
                out = f'{RELAY_NAMESPACE}/{relay.topic.value}'
                self.relay_publisher = self.create_publisher(JointState, out, loop_qos())
                self.create_subscription(JointState, relay.topic.value, self.relay_callback, loop_qos())
            if scenario.signal_node is not None or scenario.signal_run:
                self.create_subscription(JointState, Topic.FORCE.value, self.force_callback, loop_qos())
                self.create_subscription(DiagnosticArray, Topic.STATUS.value, self.status_callback, status_qos())

        def relay_callback(self, message: JointState) -> None:
            relay = scenario.relay
            assert relay is not None
            step = message_step(message, sample_rate)
            if at <= step < at + relay.count:
                if relay.value is None:
                    return
                values = list(getattr(message, relay.field))
                values[relay.index] = relay.value * (stroke_limit if relay.per_stroke else 1.0)
                setattr(message, relay.field, values)
            self.relay_publisher.publish(message)

        def force_callback(self, message: JointState) -> None:
            if not self.signalled and message_step(message, sample_rate) >= at:
                self.signalled = True
                if scenario.signal_run:
                    os.kill(os.getpid(), scenario.signum)
                    return
                assert scenario.signal_node is not None
                control.signal(scenario.signal_node, scenario.signum)

        def status_callback(self, message: DiagnosticArray) -> None:
            stalled = self.signalled and scenario.signum == signal.SIGSTOP and not self.resumed
            if stalled and is_fault(message.status[0].message):
                self.resumed = True
                assert scenario.signal_node is not None
                control.signal(scenario.signal_node, signal.SIGCONT)

    return FaultInjector()


# --- running and judging -----------------------------------------------------------------------
def campaign_parameters(files: Sequence[str], duration: float) -> ParameterSet:
    """The parameter files with the campaign's settings and the run's duration laid over them."""
    parameters = load_parameter_files(files)
    for node, values in CAMPAIGN_SETTINGS.items():
        parameters = overlay(parameters, node, values, 'riac faults')
    return overlay(parameters, PACING_NODE.value, {'duration': duration}, 'riac faults')


def run_scenario(
    scenario: Scenario, parameters: ParameterSet, workdir: Path, at: int, timeout: float = 120.0
) -> tuple[RosRunResult, Outcome]:
    """Run one scenario in ``workdir`` and judge it."""
    interlock = interlock_settings(parameters, actuator_node(scenario))
    workdir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    result = run_ros(
        parameters,
        bag=workdir / 'bag',
        processes=scenario.processes,
        timeout=timeout,
        workdir=workdir,
        actuator=scenario.actuator,
        hooks=hooks_for(scenario, at, interlock.stroke, interlock.sample_rate),
    )
    outcome = check(scenario, interlock, result, at)
    outcome.wall_s = time.perf_counter() - started
    if outcome.failures:
        outcome.failures.extend(log_tails(workdir))
    return result, outcome


def log_tails(workdir: Path, lines: int = 4) -> list[str]:
    """The last lines of each node's log of a failed run (``processes`` runs write one per node), to say why."""
    tails = []
    for log in sorted(workdir.glob('*.log')):
        text = log.read_text(errors='replace').splitlines()[-lines:]
        tails.append(f'{log.name} ends: ' + ' | '.join(text))
    return tails


def actuator_node(scenario: Scenario) -> NodeName:
    """The node that applies the commands in ``scenario``'s run."""
    return NodeName.ACTUATOR if scenario.actuator is ActuatorKind.SIM else NodeName.BRIDGE


def interlock_settings(parameters: ParameterSet, node: str) -> InterlockConfig:
    """The interlocks ``node`` runs with (its section over ``/**``, defaults for the rest)."""
    return InterlockConfig.from_parameters(parameters, node=node)


def first_fault(run: RunBag) -> str | None:
    """``node: cause`` of the first fault on ``status`` that is not a peer's report of another."""
    for record in sorted(run.status, key=lambda r: r.stamp_ns):
        cause = fault_cause(record.message)
        if cause is not None and not is_reported(cause):
            return f'{record.node}: {cause}'
    return None


def gap_free_length(steps: np.ndarray) -> int:
    """How many steps 0, 1, ... a topic holds with no gap or repeat (-1: it has a gap or a repeat)."""
    ordered = np.sort(steps)
    return int(ordered.shape[0]) if np.array_equal(ordered, np.arange(ordered.shape[0])) else -1


def check(scenario: Scenario, interlock: InterlockConfig, result: RosRunResult, at: int) -> Outcome:
    """Judge one run from its bag and status (and the target's log); see the module docstring."""
    outcome = Outcome(scenario, at, stroke_limit=interlock.stroke, safe_rate=interlock.safe_rate)
    fail = outcome.failures.append
    run = read_run_bag(result.bag)
    fs = interlock.sample_rate
    nodes = RUN_NODES[scenario.actuator].nodes
    outcome.fault = first_fault(run)
    outcome.reporters = sorted({r.node for r in run.status if is_fault(r.message)})
    if result.history.steps >= 3:
        outcome.J1 = float(paper_indices(result.history.x_d, result.history.x_m)['J1'])
    run_length = int(result.status.get(PACING_NODE, {}).get(StatusKey.RUN_LENGTH, '0'))
    if scenario.expect is None:
        if outcome.fault is not None or outcome.reporters:
            fail(f'expected no fault, got {outcome.fault or outcome.reporters}')
    else:
        cause = (outcome.fault or '').partition(': ')[2]
        if not re.search(scenario.expect.format(at=at), cause):
            fail(f'first fault {outcome.fault!r} does not match {scenario.expect.format(at=at)!r}')
        missing = sorted(set(nodes) - set(scenario.dead) - set(outcome.reporters))
        if missing:
            fail(f'no fault on status from {", ".join(missing)}')
    # every loop topic gap-free from step 0: the whole run, or up to the injection
    loop = [Topic.DESIRED, Topic.COMMAND, Topic.MEASURED, Topic.FORCE, Topic.RESPONSE]
    loop += [Topic.PISTON] if scenario.actuator is ActuatorKind.SIM else []
    lengths = {topic.value: gap_free_length(run[topic.value].step) for topic in loop}
    outcome.complete_to = min(lengths.values())
    needed = run_length if scenario.expect is None else at
    if outcome.complete_to < needed:
        fail(f'bag not gap-free from step 0 to {needed - 1}: {lengths}')
    # the substructure stopped integrating
    outcome.committed = int(run[Topic.RESPONSE.value].step.shape[0])
    if scenario.expect is not None and outcome.committed > at + scenario.carried:
        fail(f'substructure committed {outcome.committed} steps, past {at} + {scenario.carried}')
    # what the actuator was given: within the stroke; the ramp within its rate, to the safe position
    applied = run['applied']
    order = np.argsort(applied.step, kind='stable')
    x_c = applied.position[order, 0]
    if gap_free_length(applied.step) != x_c.shape[0]:
        fail('applied has gaps or repeats')
    outcome.max_x_c = float(np.max(np.abs(x_c))) if x_c.size else 0.0
    if outcome.max_x_c > interlock.stroke:
        fail(f'applied |x_c| {outcome.max_x_c:g} m past the stroke limit {interlock.stroke:g} m')
    rate = np.abs(np.diff(x_c)) * fs
    if rate.size and rate.max() > interlock.velocity * (1 + RATE_TOLERANCE):
        fail(f'applied command velocity {rate.max():g} m/s past the limit {interlock.velocity:g} m/s')
    # The ramp: the interlock's last ramp_steps commands, with the one before (the step into it). The
    # actuator, simulated or bridged, ramps at the end of a run without fault too.
    final = result.status.get(actuator_node(scenario), {})
    outcome.ramp_steps = int(final.get(StatusKey.INTERLOCK_RAMP_STEPS, '0'))
    ramp = x_c[max(0, x_c.shape[0] - outcome.ramp_steps - 1) :]
    outcome.max_ramp_rate = float(np.max(np.abs(np.diff(ramp)), initial=0.0) * fs)
    if outcome.max_ramp_rate > interlock.safe_rate * (1 + RATE_TOLERANCE):
        fail(f'ramp rate {outcome.max_ramp_rate:g} m/s past interlock.safe.rate {interlock.safe_rate:g} m/s')
    safe = safe_position(interlock, float(ramp[0]) if ramp.size else 0.0)
    if final.get(StatusKey.INTERLOCK_TRIPPED, 'no') == 'no' or not ramp.size or ramp[-1] != safe:
        fail(f'no safe-stop ramp to {safe:g} m on applied (final status {final.get("message", "none")!r})')
    # the bridge's ramp opens by sending the last command again (the target may not have it)
    opening = 1 if scenario.actuator is ActuatorKind.BRIDGE else 0
    if scenario.expect is None and x_c.shape[0] != run_length + opening + outcome.ramp_steps:
        fail(f'{x_c.shape[0]} commands applied in a run of {run_length} steps and a ramp of {outcome.ramp_steps}')
    if result.target_log is not None:
        check_target_log(outcome, interlock, result.target_log)
        check_drops(outcome, result.status.get(NodeName.BRIDGE, {}))
    return outcome


def safe_position(interlock: InterlockConfig, held: float) -> float:
    """Where a safe-stop ramp must end: zero, or (``interlock.safe.mode`` hold) ``held``, where it started."""
    return 0.0 if SafeMode(interlock.safe_mode) is SafeMode.ZERO else held


def check_target_log(outcome: Outcome, interlock: InterlockConfig, log: Path) -> None:
    """What the reference target applied: within the stroke; its ramp within the rate."""
    rows = np.loadtxt(log, delimiter=',', skiprows=1, ndmin=2)
    if not rows.size:
        outcome.failures.append(f'{log}: the target applied nothing')
        return
    x_c, flags = rows[:, 2], rows[:, 3].astype(int)
    if np.max(np.abs(x_c)) > interlock.stroke:
        outcome.failures.append(f'the target applied |x_c| {np.max(np.abs(x_c)):g} m past the stroke')
    ramping = np.flatnonzero(flags & CommandFlag.RAMP)
    if not ramping.size:
        outcome.failures.append('the target received no safe-stop ramp')
        return
    window = x_c[max(0, ramping[0] - 1) :]
    target_rate = float(np.max(np.abs(np.diff(window)), initial=0.0) * interlock.sample_rate)
    if target_rate > interlock.safe_rate * (1 + RATE_TOLERANCE):
        outcome.failures.append(f'the target ramped at {target_rate:g} m/s')
    if window[-1] != safe_position(interlock, float(window[0])):
        outcome.failures.append(f'the target ended its ramp at {window[-1]:g} m, not at the safe position')


def check_drops(outcome: Outcome, bridge_status: Mapping[str, str]) -> None:
    """The bridge's drop counters: what the scenario's target faults must have caused, nothing else."""
    scenario = outcome.scenario
    for key, value in bridge_status.items():
        if key.startswith(LINK_DROP_PREFIX):
            reason = key[len(LINK_DROP_PREFIX) :]
            expected = scenario.drops.get(reason, 0) * (scenario.count or 0)
            if int(value) != expected:
                outcome.failures.append(f'bridge {key} = {value}, expected {expected}')


def run_campaign(
    files: Sequence[str] = ('setup_a',),
    *,
    quick: bool = False,
    out: Path | None = None,
    names: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome]:
    """Run the scenarios (all, or those ``names``) and judge each; the runs go in ``out`` (default: a scratch dir).

    The fault comes where the record has moved the actuator by a millimetre or two (0.5 x El
    Centro, setup A), so that the safe-stop ramp has a way to go: with ``quick`` the runs are 1.75 s
    of the record with the fault at step 1780, else 2 s and step 1792.
    """
    duration, at = (1.75, 1780) if quick else (2.0, 1792)
    parameters = campaign_parameters(files, duration)
    chosen = [s for s in SCENARIOS if names is None or s.name in names]
    outcomes: dict[str, Outcome] = {}
    with tempfile.TemporaryDirectory(prefix='riac-faults-') as scratch:
        root = out if out is not None else Path(scratch)
        for scenario in chosen:
            if progress is not None:
                progress(f'fault campaign: {scenario.name}')
            _result, outcome = run_scenario(scenario, parameters, root / scenario.name, at - scenario.lead)
            reference = outcomes.get(scenario.same_j1_as or '')
            if reference is not None and outcome.J1 != reference.J1:
                outcome.failures.append(f'J1 {outcome.J1!r} differs from {reference.scenario.name} {reference.J1!r}')
            outcomes[scenario.name] = outcome
    return list(outcomes.values())
