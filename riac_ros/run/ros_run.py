"""A whole RTHS over the ROS 2 nodes: composed in one process, or one process per node.

The merged parameters are written to one parameter file that every node is started with (the
same file a user would pass to ``ros2 run``), with the run's own settings laid over it: the
bag path for the recorder, the nodes the pacing node waits for at the start and the recorder
after a fault. Composed, all nodes share one EventsExecutor in this process, and the loop's
messages pass between them by direct calls (a :class:`riac_msgs_py.loop_bus.LoopBus`; the topics
are published on DDS as well) unless ``direct_loop`` is off; with
``processes``, each node is its console script in a process of its own, talking DDS on this
host. Either way the run ends when the pacing node says so, and the histories are read back
from the bag.

The actuator is swapped by one argument (``riac run --actuator``): ``sim`` runs the simulated
``actuator`` and ``mr_damper`` nodes; ``bridge`` starts ``riac-reference-target`` (the simulated
rig of the same parameter file behind the bridge's UDP protocol, in a process of its own, on
loopback) and runs the ``bridge`` node in place of both, the rig's load cell coming through it.

Each run is isolated on a DDS domain of its own (:class:`riac_ros.run.domain.DomainLease`), so
two runs at once never mix. Before anything starts, the bag's estimated size is checked against
the free space of its file system. The run is supervised: a node process started here dies with
this one (``PR_SET_PDEATHSIG``: SIGTERM, on which it ramps down), SIGTERM and SIGINT here stop
the run safely (:class:`riac_msgs_py.stop_signals.StopSignals`: every node faults and the
actuator ramps to its safe position), and a node process that ends before its time (the
recorder killed, say) is a fault named after it: the others are stopped the same way if they do
not end by themselves within :data:`FAILURE_GRACE` s. Processes are stopped with SIGTERM (which
works where SIGINT is ignored, under ``nohup ... &``), then SIGKILLed after :data:`STOP_GRACE` s;
the reference target's log, written as it goes, survives that too.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from actuator_sim.bridge.link import BRIDGE_PARAMS
from actuator_sim.bridge.protocol import free_port, generate_key, write_key
from actuator_sim.interlocks import INTERLOCK_PARAMS
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.bag import estimated_bag_size
from riac_msgs_py.errors import ParameterError, RiacError
from riac_msgs_py.parameters import (
    WILDCARD,
    ParameterSet,
    Schema,
    dump_parameter_set,
    node_values,
    overlay,
    validated,
)
from riac_msgs_py.runtime_parameters import RUNTIME_PARAMS, TimingMode, with_runtime
from riac_msgs_py.status import BRIDGE_RUN, EXECUTABLES, PACING_NODE, SIM_RUN, NodeName, RunNodes, is_reported
from riac_msgs_py.stop_signals import StopSignals, process_ending
from riac_ros.run.bag_history import history_from_bag, status_summary
from riac_ros.run.domain import DomainLease
from riac_ros.run.options import ActuatorKind
from riac_ros.run.summary import RunHistory

if TYPE_CHECKING:
    from rclpy.node import Node

#: The nodes of a run with each actuator (``riac run --actuator``).
RUN_NODES: Mapping[ActuatorKind, RunNodes] = {ActuatorKind.SIM: SIM_RUN, ActuatorKind.BRIDGE: BRIDGE_RUN}

#: Where the run's own settings are said to come from in error messages.
RUN_SOURCE = 'riac run'

#: The reference target's console script, and its process's name in exit codes.
TARGET_SCRIPT = 'riac-reference-target'
TARGET = 'reference_target'

#: The bridge's settings that the reference target shares (from its section, else their declared defaults).
TARGET_SETTINGS = (*RUNTIME_PARAMS, *BRIDGE_PARAMS, *INTERLOCK_PARAMS)

#: Seconds to wait for the reference target to say where it listens.
TARGET_START_TIMEOUT = 20.0

#: Seconds the other nodes have to end by themselves (their watchdogs) after a node process failed.
FAILURE_GRACE = 2.0

#: Seconds a node process has to end after SIGTERM (its safe-stop ramp) before it is SIGKILLed.
STOP_GRACE = 30.0

#: prctl(2) option: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1

#: Exit codes of a node that ended as planned: a clean run, a fault (a stop signal included).
NODE_EXITS = (0, 1)


class RunControl:
    """What an extra node of a run may do to the run's processes (``processes`` runs only).

    Parameters
    ----------
    processes : mapping of str to Popen
        Node name -> its process (empty in a composed run).
    """

    def __init__(self, processes: Mapping[str, subprocess.Popen[bytes]]) -> None:
        self.processes = processes

    def signal(self, node: str, signum: int) -> None:
        """Send ``signum`` to ``node``'s process (SIGKILL kills it, SIGSTOP stalls it, SIGCONT resumes it).

        Raises
        ------
        KeyError
            When ``node`` has no process of its own (a composed run, or no such node).
        """
        process = self.processes[node]
        if process.poll() is None:
            os.kill(process.pid, signum)


@dataclass(frozen=True)
class RunHooks:
    """Additions to a run for fault injection (none by default).

    Attributes
    ----------
    node_arguments : mapping of str to sequence of str
        Node name -> extra ROS arguments after ``--ros-args`` (e.g. ``-r force:=relay/force``).
    target_arguments : sequence of str
        Extra options of ``riac-reference-target`` (e.g. ``--fault silent:500``).
    extra_nodes : callable, optional
        Makes rclpy nodes spun in this process beside the run's, given the :class:`RunControl`.
    """

    node_arguments: Mapping[str, Sequence[str]] = field(default_factory=dict)
    target_arguments: Sequence[str] = ()
    extra_nodes: Callable[[RunControl], Sequence[Node]] | None = None


@dataclass
class RosRunResult:
    """What a ROS run left: the bag, the histories read from it, the nodes' final status.

    ``failures`` names what failed that the bag may not hold: a node process that ended before its
    time, or (composed) a node's own fault, such as the recorder's write error.
    """

    bag: Path
    history: RunHistory
    status: dict[str, dict[str, str]]
    wall_s: float
    exit_codes: dict[str, int] = field(default_factory=dict)
    actuator: ActuatorKind = ActuatorKind.SIM
    target_log: Path | None = None
    domain: int | None = None
    failures: dict[str, str] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The ROS-specific keys of the run summary; a failed process comes first in ``fault``."""
        out = status_summary(self.status)
        recorded = out['fault'] or ''
        failed = [f'{node}: {text}' for node, text in self.failures.items() if text not in recorded]
        if failed:
            out['fault'] = '; '.join([*failed, *([out['fault']] if out['fault'] else [])])
        out.update({'bag': str(self.bag), 'wall_s': self.wall_s, 'actuator': self.actuator.value})
        if self.history.bag_recovered:
            out['bag_recovered'] = True
        if self.history.bag_missing:
            out['bag_missing_messages'] = self.history.bag_missing
        if self.domain is not None:
            out['domain_id'] = self.domain
        if self.exit_codes:
            out['exit_codes'] = dict(self.exit_codes)
        if self.target_log is not None:
            out['target_log'] = str(self.target_log)
        return out


def run_parameter_set(
    parameters: ParameterSet,
    bag: Path,
    run: RunNodes,
    target: tuple[str, int] | None = None,
    bridge_link: Mapping[str, Any] | None = None,
) -> ParameterSet:
    """The parameters of ``run``'s nodes: the user's, with the bag path, the start and drain sets, the target's
    host and port and the bridge's side of the link (:func:`_bridge_link`)."""
    recorder = {
        'bag.path': str(bag),
        'bag.wait_for': [name.value for name in run.loop],
        'bag.expect': [topic.value for topic in run.topics],
    }
    run_set = overlay(parameters, NodeName.RECORDER.value, recorder, RUN_SOURCE)
    pacing = {
        'start.wait_for': [name.value for name in run.nodes if name is not PACING_NODE],
        'start.wait_for_ready': [NodeName.RECORDER.value],
    }
    run_set = overlay(run_set, PACING_NODE.value, pacing, RUN_SOURCE)
    if bridge_link:
        run_set = overlay(run_set, NodeName.BRIDGE.value, bridge_link, RUN_SOURCE)
    if target is not None:
        bridge = {'bridge.target_host': target[0], 'bridge.target_port': target[1]}
        run_set = overlay(run_set, NodeName.BRIDGE.value, bridge, RUN_SOURCE)
        if _bridge_settings(run_set)['timing.mode'] is TimingMode.REALTIME:
            # The target is the clock master: the bridge and the target run in real time, and the
            # other nodes step as the bridge's answers come (one per tick of the target's clock),
            # in the real-time loop all the same: no garbage collection stalls them.
            lockstep = {'timing.mode': TimingMode.LOCKSTEP.value, 'timing.pause_gc': True}
            for name in run.nodes:
                if name is not NodeName.BRIDGE:
                    run_set = overlay(run_set, name.value, lockstep, f'{RUN_SOURCE} (target clock master)')
    return run_set


def run_parameter_file(
    parameters: ParameterSet,
    bag: Path,
    workdir: Path,
    run: RunNodes,
    target: tuple[str, int] | None = None,
    bridge_link: Mapping[str, Any] | None = None,
) -> Path:
    """Write :func:`run_parameter_set` as the nodes' one parameter file, ``workdir/ros_params.yaml``; its path."""
    path = workdir / 'ros_params.yaml'
    path.write_text(dump_parameter_set(run_parameter_set(parameters, bag, run, target, bridge_link)))
    return path


def check_node_parameters(run_set: ParameterSet, run: RunNodes) -> None:
    """Validate every node's section of ``run_set`` as the node will (its schema and the runtime parameters).

    Run in the parent before any node starts, with the sources of the user's files, so that a
    node never sees a value the parent did not accept and every message names the user's file.

    Raises
    ------
    ParameterError
        Naming the user's file, the node, the key and the value.
    """
    schemas = _node_schemas()
    for name in run.nodes:
        validated(run_set, with_runtime(schemas[name]))


def node_schemas_importable() -> bool:
    """Whether the node modules, and so their schemas, can be imported here (they import rclpy)."""
    return importlib.util.find_spec('rclpy') is not None


def check_wildcard_keys(parameter_set: ParameterSet) -> None:
    """Refuse a ``/**`` key that no node declares: a misspelt ``sample_rate`` would otherwise be left at its default.

    rcl hands every node the ``/**`` section and each takes the keys it declares, so a key that
    none of riac's nodes declares (their schemas and the runtime parameters) reaches nothing. The
    node schemas are those of the node modules, which import rclpy: where it is not installed (an
    offline-only environment) the check is left out.

    Raises
    ------
    ParameterError
        Naming the key's file, the key, its value and the closest known key.
    """
    if not node_schemas_importable():
        return
    known = sorted({param.key for schema in _node_schemas().values() for param in with_runtime(schema).params})
    for key, sourced in parameter_set.get(WILDCARD, {}).items():
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f'; did you mean {close[0]}?' if close else ''
            raise ParameterError(
                sourced.source,
                WILDCARD,
                key,
                sourced.value,
                f'a key that one of the nodes declares{hint}',
                'unknown key',
            )


def _node_schemas() -> dict[NodeName, Schema]:
    """Node name -> the schema the node declares (beside the runtime parameters)."""
    from actuator_sim.actuator_node import NODE_SCHEMA as ACTUATOR_NODE_SCHEMA
    from actuator_sim.bridge.node import BRIDGE_SCHEMA
    from actuator_sim.mr_damper import MR_DAMPER_SCHEMA
    from numerical_substructure.node import NODE_SCHEMA as SUBSTRUCTURE_NODE_SCHEMA
    from riac_ros.control.config import CONTROLLER_SCHEMA
    from riac_ros.recorder_node import RECORDER_SCHEMA

    return {
        NodeName.NUMERICAL_SUBSTRUCTURE: SUBSTRUCTURE_NODE_SCHEMA,
        NodeName.RIAC_CONTROLLER: CONTROLLER_SCHEMA,
        NodeName.ACTUATOR: ACTUATOR_NODE_SCHEMA,
        NodeName.MR_DAMPER: MR_DAMPER_SCHEMA,
        NodeName.RECORDER: RECORDER_SCHEMA,
        NodeName.BRIDGE: BRIDGE_SCHEMA,
    }


def run_ros(
    parameters: ParameterSet,
    *,
    bag: Path,
    processes: bool = False,
    timeout: float = 600.0,
    workdir: Path,
    actuator: ActuatorKind | str = ActuatorKind.SIM,
    hooks: RunHooks | None = None,
    domain: int | None = None,
    direct_loop: bool = True,
) -> RosRunResult:
    """Run the nodes until the pacing node ends the run (or ``timeout`` s), then read the bag.

    Parameters
    ----------
    parameters : ParameterSet
        The merged parameter files (and command-line overlays).
    bag : Path
        The new bag's directory.
    processes : bool
        One process per node, else all composed in this process.
    timeout : float
        Seconds after which the run is faulted and stopped.
    workdir : Path
        Where the run's parameter file and logs go.
    actuator : ActuatorKind or str
        ``sim`` or ``bridge`` (:data:`RUN_NODES`).
    hooks : RunHooks, optional
        Fault injection.
    domain : int, optional
        The DDS domain id; default: one no other run of this host holds (:class:`DomainLease`).
    direct_loop : bool
        Composed: the nodes hand the loop's messages to one another by direct calls
        (:mod:`riac_msgs_py.loop_bus`; the topics are still published), else through DDS.

    Raises
    ------
    ValueError
        For an unknown ``actuator``.
    ParameterError
        For a value a node would refuse (:func:`check_node_parameters`), before any node starts.
    RiacError
        When the bag would not fit on its file system, or no domain is free.
    """
    if actuator not in set(ActuatorKind):
        raise ValueError(f'actuator {actuator!r} is not one of {", ".join(ActuatorKind)}')
    kind = ActuatorKind(actuator)
    run = RUN_NODES[kind]
    hooks = hooks or RunHooks()
    check_free_space(parameters, bag)
    started = time.perf_counter()
    target: subprocess.Popen[bytes] | None = None
    target_log = None
    bridge_link: dict[str, Any] | None = None
    exit_codes: dict[str, int] = {}
    bridge_link = _bridge_link(workdir) if kind is ActuatorKind.BRIDGE else None
    check_node_parameters(run_parameter_set(parameters, bag, run, bridge_link=bridge_link), run)
    failures: dict[str, str] = {}
    with StopSignals() as stop, DomainLease(domain) as lease:
        try:
            address = None
            if kind is ActuatorKind.BRIDGE:
                target_log = workdir / 'target.csv'
                assert bridge_link is not None
                target, port = _start_target(parameters, workdir, target_log, hooks.target_arguments, bridge_link)
                address = ('127.0.0.1', port)
            params_file = run_parameter_file(parameters, bag, workdir, run, address, bridge_link)
            if processes:
                exit_codes, failures = _run_processes(run, params_file, timeout, workdir, hooks, lease.domain, stop)
            else:
                failures = _run_composed(run, params_file, timeout, hooks, lease.domain, stop, direct_loop)
        finally:
            if target is not None:
                exit_codes[TARGET] = _stop(target, 5.0)
    wall = time.perf_counter() - started
    history, status = history_from_bag(bag)
    return RosRunResult(bag, history, status, wall, exit_codes, kind, target_log, lease.domain, failures)


def check_free_space(parameters: ParameterSet, bag: Path) -> None:
    """Refuse a run whose bag (:func:`riac_msgs_py.bag.estimated_bag_size`) would not fit where it goes.

    Raises
    ------
    RiacError
        Naming the bag, its estimated size and the free space of its file system.
    """
    config = SubstructureConfig.from_parameters(parameters)
    steps = config.ground_motion().acceleration.shape[0]
    needed = estimated_bag_size(steps, config.sample_rate, config.dofs)
    existing = next(parent for parent in (bag, *bag.parents) if parent.exists())
    free = shutil.disk_usage(existing).free
    if needed > free:
        raise RiacError(
            f'{bag}: the bag of {steps} steps needs about {needed / 2**20:.1f} MiB, and its file system '
            f'({existing}) has {free / 2**20:.1f} MiB free: free some space or give --bag elsewhere'
        )


def _script(name: str) -> str:
    """A console script of this environment (beside this Python), else by name on PATH."""
    executable = Path(sys.executable).parent / name
    return str(executable) if executable.exists() else name


def _bridge_link(workdir: Path) -> dict[str, Any]:
    """The bridge's side of this run's link: a free loopback port for it, and a new key in a 0600 file."""
    port = free_port('127.0.0.1')
    key_file = write_key(workdir / 'bridge.key', generate_key())
    return {'bridge.bind_host': '127.0.0.1', 'bridge.bind_port': port, 'bridge.key_file': str(key_file)}


def _start_target(
    parameters: ParameterSet, workdir: Path, log: Path, extra: Sequence[str], bridge_link: dict[str, Any]
) -> tuple[subprocess.Popen[bytes], int]:
    """Start ``riac-reference-target`` on a free port, pinned to the bridge's address and key; (process, port)."""
    settings = _bridge_settings(parameters)
    params = workdir / 'target_params.yaml'
    params.write_text(dump_parameter_set(parameters))
    output = workdir / f'{TARGET}.log'
    command = [
        _script(TARGET_SCRIPT),
        '--params',
        str(params),
        '--bind',
        '127.0.0.1:0',
        '--mode',
        settings['timing.mode'].value,
        '--idle-timeout',
        repr(float(settings['timing.start_timeout']) + 10.0),
        '--peer',
        f'{bridge_link["bridge.bind_host"]}:{bridge_link["bridge.bind_port"]}',
        '--key-file',
        bridge_link['bridge.key_file'],
        '--safe-rate',
        repr(float(settings['interlock.safe.rate'])),
        '--log',
        str(log),
        *extra,
    ]
    with output.open('wb') as sink:
        process = subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
    deadline = time.monotonic() + TARGET_START_TIMEOUT
    while time.monotonic() < deadline:
        text = output.read_text(errors='replace')
        if 'listening on ' in text:
            address = text.split('listening on ', 1)[1].split()[0]
            return process, int(address.rpartition(':')[2])
        if process.poll() is not None:
            break
        time.sleep(0.02)
    _stop(process, 1.0)
    raise RuntimeError(f'{TARGET_SCRIPT} did not start: {output.read_text(errors="replace").strip()}')


def _bridge_settings(parameters: ParameterSet) -> dict[str, Any]:
    """The bridge's :data:`TARGET_SETTINGS`: its section over ``/**``, the declared default where neither sets one."""
    given = node_values(parameters, NodeName.BRIDGE)
    settings = {param.key: given[param.key].value if param.key in given else param.default for param in TARGET_SETTINGS}
    settings['timing.mode'] = TimingMode(settings['timing.mode'])
    return settings


def _stop(process: subprocess.Popen[bytes], grace: float) -> int:
    """Wait ``grace`` s for ``process`` to end by itself, then SIGTERM (its safe stop); its exit code.

    A stalled process (SIGSTOP) is resumed first. After SIGTERM it has :data:`STOP_GRACE` s, then SIGKILL.
    """
    try:
        return int(process.wait(timeout=grace))
    except subprocess.TimeoutExpired:
        pass
    if process.poll() is None:
        process.send_signal(signal.SIGCONT)
        process.send_signal(signal.SIGTERM)
    try:
        return int(process.wait(timeout=STOP_GRACE))
    except subprocess.TimeoutExpired:
        process.kill()
        return int(process.wait())


def _die_with_parent() -> None:
    """In a child before exec: get SIGTERM when this process dies (Linux prctl), so no node outlives ``riac run``."""
    parent = os.getppid()
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def _run_composed(
    run: RunNodes,
    params_file: Path,
    timeout: float,
    hooks: RunHooks,
    domain: int,
    stop: StopSignals,
    direct_loop: bool,
) -> dict[str, str]:
    """Run every node in this process (the loop on a :class:`LoopBus` if ``direct_loop``); their own faults, by node."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from riac_msgs_py.collector import garbage_collection_paused
    from riac_msgs_py.loop_bus import LoopBus
    from riac_msgs_py.node_support import RiacNode, spin_until_finished

    files = [str(params_file)]
    context_args = [sys.argv[0]]
    rclpy.init(args=context_args, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[RiacNode] = []
    extra: list[Node] = []
    executor = None
    bus = LoopBus() if direct_loop else None
    try:
        for name, factory in _node_classes(run).items():
            cli_args = ['--ros-args', '--params-file', str(params_file), *hooks.node_arguments.get(name, ())]
            nodes.append(factory(files, cli_args, bus=bus))
        if hooks.extra_nodes is not None:
            extra.extend(hooks.extra_nodes(RunControl({})))
        executor = EventsExecutor()
        if bus is not None:
            bus.wire()
            bus.attach(executor)
        for node in (*nodes, *extra):
            executor.add_node(node)
        with garbage_collection_paused(any(node.pauses_gc for node in nodes)):
            if not spin_until_finished(executor, nodes, timeout, stop):
                nodes[-1].raise_fault(f'run timed out after {timeout:g} s')
                spin_until_finished(executor, nodes, 5.0, stop)
        return {node.get_name(): node.fault for node in nodes if node.fault and not is_reported(node.fault)}
    finally:
        # Every node goes, whatever one's close raises: a node left alive in this process would be
        # heard by the next run on this domain (its history is transient local).
        with contextlib.ExitStack() as teardown:
            teardown.callback(rclpy.try_shutdown)
            if executor is not None:
                teardown.callback(executor.shutdown)
            for other in extra:
                teardown.callback(other.destroy_node)
            for node in nodes:
                teardown.callback(node.destroy_node)
                teardown.callback(node.close)
                teardown.callback(node.wait_for_acks)


def _node_classes(run: RunNodes) -> dict[NodeName, Callable[..., Any]]:
    """Node name -> class, in ``run``'s start order."""
    from actuator_sim.actuator_node import ActuatorNode
    from actuator_sim.bridge.node import BridgeNode
    from actuator_sim.mr_damper_node import MRDamperNode
    from numerical_substructure.node import SubstructureNode
    from riac_ros.controller_node import ControllerNode
    from riac_ros.recorder_node import RecorderNode

    classes: dict[NodeName, Callable[..., Any]] = {
        NodeName.RECORDER: RecorderNode,
        NodeName.MR_DAMPER: MRDamperNode,
        NodeName.ACTUATOR: ActuatorNode,
        NodeName.BRIDGE: BridgeNode,
        NodeName.RIAC_CONTROLLER: ControllerNode,
        NodeName.NUMERICAL_SUBSTRUCTURE: SubstructureNode,
    }
    return {name: classes[name] for name in run.nodes}


def _run_processes(
    run: RunNodes, params_file: Path, timeout: float, workdir: Path, hooks: RunHooks, domain: int, stop: StopSignals
) -> tuple[dict[str, int], dict[str, str]]:
    """Run each node in a process of its own; (exit codes, failed processes -> what happened)."""
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs = {}
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    spin: Callable[[float], None] = time.sleep
    shutdown: Callable[[], None] = lambda: None  # noqa: E731
    supervisor = _Supervisor(procs)
    # Until every process has started, a failure stops those already up at once (the deadline has passed).
    deadline = time.monotonic()
    try:
        for name in run.nodes:
            command = [_script(EXECUTABLES[name]), '--ros-args', '--params-file', str(params_file)]
            command += hooks.node_arguments.get(name, ())
            logs[name] = (workdir / f'{name}.log').open('wb')
            procs[name] = subprocess.Popen(
                command, stdout=logs[name], stderr=subprocess.STDOUT, env=env, preexec_fn=_die_with_parent
            )
        if hooks.extra_nodes is not None:
            spin, shutdown = _spin_extra_nodes(hooks.extra_nodes(_init_rclpy(RunControl(procs), domain)))
        deadline = time.monotonic() + timeout
        while any(proc.poll() is None for proc in procs.values()) and time.monotonic() < deadline:
            supervisor.watch(stop)
            spin(0.05)
    finally:
        shutdown()
        supervisor.stop_all()
        codes = {name: _stop(proc, 0.0 if time.monotonic() >= deadline else 10.0) for name, proc in procs.items()}
        for log in logs.values():
            log.close()
    return codes, supervisor.failures


class _Supervisor:
    """Watch a run's node processes: a stop signal or a failed process stops the others safely (SIGTERM)."""

    def __init__(self, processes: Mapping[str, subprocess.Popen[bytes]]) -> None:
        self.processes = processes
        self.failures: dict[str, str] = {}
        self._failed_at: float | None = None
        self._stopped = False

    def watch(self, stop: StopSignals) -> None:
        """Look once: note failed processes; stop the rest on a signal or once a failure's grace is over."""
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None and code not in NODE_EXITS and name not in self.failures:
                self.failures[name] = f'process ended {process_ending(code)} during the run'
                self._failed_at = self._failed_at or time.monotonic()
        overdue = self._failed_at is not None and time.monotonic() - self._failed_at > FAILURE_GRACE
        if stop.received is not None:
            self.stop_all(stop.received)  # the nodes then report the signal the user sent
        elif overdue:
            self.stop_all()

    def stop_all(self, signum: signal.Signals = signal.SIGTERM) -> None:
        """``signum`` (after SIGCONT) to every node process still running, once: each faults and ramps down.

        A stop signal that reached ``riac run`` goes on as it came (SIGINT from Ctrl-C as SIGINT):
        each node's fault then names it. The nodes handle SIGINT unless ``riac run`` ignores it,
        and then it never receives one to pass on.
        """
        if self._stopped:
            return
        self._stopped = True
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGCONT)
                process.send_signal(signum)


def _init_rclpy(control: RunControl, domain: int) -> RunControl:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[sys.argv[0]], domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    return control


def _spin_extra_nodes(nodes: Sequence[Node]) -> tuple[Callable[[float], None], Callable[[], None]]:
    """(spin for up to t s, shut down) for extra nodes spun in this process during a ``processes`` run."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)

    def spin(seconds: float) -> None:
        executor.spin_once(timeout_sec=seconds)

    def shutdown() -> None:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()

    return spin, shutdown
