"""The measurements of ``riac bench``: each a function that returns samples, one per repeat.

Speed on this shared, noisy machine is judged by medians over repeats, side by side in one run
(DESIGN.md "Facts about this environment"). Every measurement here returns one sample per
repeat; :class:`Measure` holds the samples of one quantity with its goal (issues 2-5):

- design time and the cost of one step of each core (controller variants, actuator, MR damper,
  load cell, rig, integrators, interlock), from the cores' own ``bench_*`` functions;
- the offline engine's real-time factor (simulated / wall time; goal 50) and where its step time
  goes per component;
- ROS lockstep steps per second, composed in one process (goal 5000) and one process per node
  (goal 1024), taken from the bag's log times of the first and last ``desired`` messages, so
  process start-up and discovery are left out;
- the real-time 1024 Hz composed run's deadline-miss rate and late-force rate (goal < 0.1 %),
  beside the floor of a bare Python absolute-deadline loop with the same sleep-then-spin wait;
- real time through the bridge to ``riac-reference-target`` (the target keeping the clock),
  composed and one process per node (issue 13): the fractions of the target's ticks that applied a
  fresh, a predicted and a held command, the step latency percentiles, and J1 beside the lockstep
  J1 of the same case (the offline engine, which lockstep ROS runs equal to the last digit);
- the loopback UDP round trip of a bridge-protocol command packet to an echo in another
  process: the floor that one networked exchange per step cannot beat.
"""

from __future__ import annotations

import math
import multiprocessing
import socket
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from actuator_sim.bridge.link import poll_until
from actuator_sim.bridge.protocol import COMMAND_SIZE, encode_command, generate_key
from actuator_sim.interlocks import interlock_from_parameters
from numerical_substructure.error_indices import paper_indices
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.bag import log_times
from riac_msgs_py.errors import RiacError
from riac_msgs_py.parameters import WILDCARD, ParameterSet, overlay
from riac_msgs_py.runtime_parameters import TimingMode
from riac_msgs_py.status import LATENCY_KEYS, PACING_NODE, NodeName, StatusKey
from riac_msgs_py.topics import Topic
from riac_ros.control.config import ControllerConfig
from riac_ros.run.engine import run_offline
from riac_ros.run.options import ActuatorKind
from riac_ros.studies.bench.controller import measure_controller_costs
from riac_ros.studies.bench.rig import bench_rig
from riac_ros.studies.bench.substructure import measure_step_costs
from riac_ros.studies.bench.timing import seconds_per_call

if TYPE_CHECKING:
    from riac_ros.run.ros_run import RosRunResult

#: The real-time step rate the goals are stated at (the paper's 1024 Hz).
GOAL_RATE = 1024.0
#: Issue 13: riac's composed lockstep rate at least this fraction of the rclpy floor's.
FLOOR_RATIO_GOAL = 0.7
#: Issue 13: J1 in real time through the bridge at most this many times the lockstep J1, composed and
#: one process per node.
BRIDGE_J1_GOALS = {False: 1.25, True: 2.0}

#: The target's tick kinds counted on the bridge's status (``target.<kind>``), reported as fractions.
TICK_KINDS = ('fresh', 'predicted', 'held')

#: A ROS run of the bench gives up after this many seconds plus ``RUN_TIMEOUT_PER_S`` per second of record
#: (start-up takes ~10 s with one process per node here; the loop runs well above real time).
RUN_TIMEOUT_BASE = 40.0
RUN_TIMEOUT_PER_S = 5.0


class GoalKind(StrEnum):
    """Whether a goal is a floor (``at_least``) or a ceiling (``at_most``) of the median."""

    AT_LEAST = 'at_least'
    AT_MOST = 'at_most'


@dataclass(frozen=True)
class Measure:
    """The samples of one measured quantity (one per repeat) and its goal.

    Parameters
    ----------
    key : str
        Stable name (the JSON key).
    label : str
        What it is, for the table.
    unit : str
        Unit of the samples.
    samples : tuple of float
        One value per repeat.
    goal : float, optional
        The issue's goal for the median.
    goal_kind : GoalKind
        Whether the median should be at least or at most ``goal``.
    """

    key: str
    label: str
    unit: str
    samples: tuple[float, ...]
    goal: float | None = None
    goal_kind: GoalKind = GoalKind.AT_LEAST

    @property
    def median(self) -> float:
        """Median of the samples."""
        return statistics.median(self.samples)

    @property
    def goal_ratio(self) -> float | None:
        """median / goal (a floor is met at >= 1, a ceiling at <= 1); None without a goal."""
        return None if self.goal is None else self.median / self.goal

    @property
    def meets_goal(self) -> bool | None:
        """Whether the median meets the goal; None without a goal."""
        if self.goal is None:
            return None
        return self.median >= self.goal if self.goal_kind is GoalKind.AT_LEAST else self.median < self.goal

    def as_dict(self) -> dict[str, Any]:
        """The JSON form (keys documented in :mod:`riac_ros.cli.bench`)."""
        return {
            'label': self.label,
            'unit': self.unit,
            'median': self.median,
            'min': min(self.samples),
            'max': max(self.samples),
            'samples': list(self.samples),
            'goal': self.goal,
            'goal_kind': self.goal_kind.value if self.goal is not None else None,
            'goal_ratio': self.goal_ratio,
            'meets_goal': self.meets_goal,
        }


@dataclass(frozen=True)
class BenchSizes:
    """How long each measurement runs (record durations in s of sim time)."""

    repeats: int
    ros_repeats: int
    component_steps: int
    offline_duration: float
    lockstep_duration: float
    processes_duration: float
    realtime_duration: float
    bridge_duration: float
    deadline_loop_steps: int
    round_trips: int


#: ``riac bench``: 40 s offline records, 10 s ROS and real-time runs, 40 s real time through the bridge
#: (issue 13's case), 5 repeats (3 of the ROS runs).
FULL = BenchSizes(
    repeats=5,
    ros_repeats=3,
    component_steps=40960,
    offline_duration=40.0,
    lockstep_duration=10.0,
    processes_duration=4.0,
    realtime_duration=10.0,
    bridge_duration=40.0,
    deadline_loop_steps=4096,
    round_trips=5000,
)

#: ``riac bench --quick``: tiny sizes that show every measure works (not for judging speed).
QUICK = BenchSizes(
    repeats=2,
    ros_repeats=1,
    component_steps=1024,
    offline_duration=0.5,
    lockstep_duration=0.25,
    processes_duration=1.0,
    realtime_duration=0.25,
    bridge_duration=0.5,
    deadline_loop_steps=256,
    round_trips=200,
)


# --- repeats --------------------------------------------------------------------------------------
def sampled(measure: Callable[[], Mapping[str, float]], repeats: int) -> dict[str, tuple[float, ...]]:
    """Call ``measure`` (one timed repeat) ``repeats`` times after one untimed warm-up call.

    Returns
    -------
    dict
        Each key of ``measure``'s result -> its values, one per repeat.
    """
    measure()
    runs = [measure() for _ in range(repeats)]
    return {key: tuple(float(run[key]) for run in runs) for key in runs[0]}


def with_duration(parameter_set: ParameterSet, duration: float) -> ParameterSet:
    """``parameter_set`` with the first ``duration`` s of the record."""
    return overlay(parameter_set, PACING_NODE.value, {'duration': float(duration)}, 'riac bench')


# --- the cores -----------------------------------------------------------------------------------
def component_measures(parameter_set: ParameterSet, sizes: BenchSizes) -> list[Measure]:
    """Design time and the cost of one step of each core (issues 2 and 3), microseconds.

    The controller is the configured design (all its compensator variants), the rig parts are
    driven by ``riac_ros.studies.bench.rig``'s sine, the integrators by random ``a_g`` and ``f_e``.
    """
    config = ControllerConfig.from_parameters(parameter_set)
    structure = SubstructureConfig.from_parameters(parameter_set)
    steps = sizes.component_steps

    def controller_run() -> dict[str, float]:
        costs = measure_controller_costs(config, steps=steps, repeats=1)
        return {'design_s': costs['design_s'], **{k: 1e6 * v for k, v in costs['step_s'].items()}}

    def integrator_run() -> dict[str, float]:
        costs = measure_step_costs(structure.frame, sample_rate=structure.sample_rate, steps=steps, repeats=1)
        return {k: 1e6 * v for k, v in costs.items()}

    controller = sampled(controller_run, sizes.repeats)
    rig = sampled(lambda: bench_rig(parameter_set, steps=steps, repeats=1), sizes.repeats)
    integrator = sampled(integrator_run, sizes.repeats)
    measures = [Measure('design_s', 'controller design (Eq. 10-28)', 's', controller.pop('design_s'))]
    measures += [
        Measure(f'controller_step_us.{name}', f'controller step, {name}', 'us', values)
        for name, values in controller.items()
    ]
    measures += [
        Measure(key, key.removesuffix('_us').replace('_', ' '), 'us', rig[key])
        for key in ('actuator_step_us', 'mr_damper_step_us', 'load_cell_measure_us', 'rig_step_us')
    ]
    measures += [
        Measure(f'integrator_step_us.{kind}', f'integrator trial + commit, {kind}', 'us', values)
        for kind, values in integrator.items()
    ]
    measures.append(Measure('interlock_step_us', 'interlock filter', 'us', interlock_step_us(parameter_set, sizes)))
    return measures


def interlock_step_us(parameter_set: ParameterSet, sizes: BenchSizes) -> tuple[float, ...]:
    """Cost of one ``Interlock.filter`` (us) on a 2 Hz, 5 mm command well inside every limit."""
    interlock = interlock_from_parameters(parameter_set)
    fs = SubstructureConfig.from_parameters(parameter_set).sample_rate
    steps = sizes.component_steps
    omega = 2.0 * math.pi * 2.0
    x_c = [0.005 * math.sin(omega * i / fs) for i in range(steps)]

    def run() -> None:
        step = interlock.filter
        for value in x_c:
            step(value, 100.0)

    run()
    return tuple(1e6 * s for s in seconds_per_call(run, steps, sizes.repeats, interlock.reset))


# --- the offline engine --------------------------------------------------------------------------
def offline_measures(parameter_set: ParameterSet, sizes: BenchSizes) -> list[Measure]:
    """Real-time factor, wall time and step time of the offline engine (issue 4)."""
    run_set = with_duration(parameter_set, sizes.offline_duration)

    def one_run() -> dict[str, float]:
        history = run_offline(run_set)
        if history.fault:
            raise RiacError(f'offline run faulted: {history.fault}')
        return {**history.timing, 'step_us': 1e6 * history.timing['wall_s'] / history.steps}

    runs = sampled(one_run, sizes.repeats)
    return [
        Measure(
            'offline_real_time_factor', 'offline real-time factor (sim / wall)', 'x', runs['real_time_factor'], 50.0
        ),
        Measure('offline_wall_s', f'offline wall time, {sizes.offline_duration:g} s record', 's', runs['wall_s']),
        Measure('offline_step_us', 'offline engine step', 'us', runs['step_us']),
    ]


# --- floors: a bare deadline loop, a UDP round trip ----------------------------------------------
def deadline_loop_miss_rate(steps: int, rate: float = GOAL_RATE) -> float:
    """Fraction of steps of a bare Python loop paced against absolute deadlines that miss by a period.

    The wait is the bridge's and the pacing node's: sleep, then spin the last 200 us
    (:func:`actuator_sim.bridge.link.poll_until` with ``time.sleep``). A step misses when it
    begins more than one period after its deadline t0 + i / rate.
    """
    period = 1.0 / rate
    start = time.perf_counter()
    misses = 0
    for step in range(steps):
        deadline = start + step * period
        poll_until(deadline, time.sleep)
        if time.perf_counter() - deadline > period:
            misses += 1
    return misses / steps


def _udp_echo(connection: Connection) -> None:
    """Child process: echo every datagram on a loopback socket until an empty one arrives."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        connection.send(sock.getsockname()[1])
        while True:
            data, address = sock.recvfrom(2048)
            if not data:
                return
            sock.sendto(data, address)


def udp_round_trips_us(round_trips: int, repeats: int) -> tuple[float, ...]:
    """Median loopback UDP round trip (us) of a command packet, per repeat of ``round_trips``.

    The echo runs in a process of its own (spawned, so it shares no interpreter state), as the
    lab's target would; each trip sends one :data:`~actuator_sim.bridge.protocol.COMMAND_SIZE`
    byte packet and waits for it to come back.
    """
    context = multiprocessing.get_context('spawn')
    parent, child = context.Pipe()
    echo = context.Process(target=_udp_echo, args=(child,), daemon=True)
    echo.start()
    samples = []
    try:
        if not parent.poll(30.0):
            raise RiacError('the UDP echo process did not start within 30 s')
        address = ('127.0.0.1', parent.recv())
        packet = encode_command(generate_key(), 0, 0, 0.0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(1.0)
            sock.connect(address)
            for _ in range(repeats + 1):
                trips = []
                for _ in range(round_trips):
                    started = time.perf_counter()
                    sock.send(packet)
                    sock.recv(2 * COMMAND_SIZE)
                    trips.append(time.perf_counter() - started)
                samples.append(1e6 * statistics.median(trips))
            sock.send(b'')
    finally:
        echo.join(timeout=5.0)
        if echo.is_alive():
            echo.terminate()
            echo.join()
    return tuple(samples[1:])


# --- the ROS runs ---------------------------------------------------------------------------------
def loop_steps_per_second(bag: Path) -> float:
    """Steps per second of the run's loop: ``desired`` messages over the span of their log times."""
    stamps = log_times(bag, Topic.DESIRED.value)
    if stamps.shape[0] < 2:
        raise RiacError(f'{bag}: fewer than two desired messages, no loop rate')
    return float((stamps.shape[0] - 1) / ((stamps[-1] - stamps[0]) / 1e9))


def ros_run(
    parameter_set: ParameterSet,
    workdir: Path,
    *,
    processes: bool = False,
    actuator: ActuatorKind = ActuatorKind.SIM,
    direct_loop: bool = True,
) -> RosRunResult:
    """One ROS run in the new directory ``workdir`` (its bag, parameter file and logs there); composed:
    the loop by direct calls, or (not ``direct_loop``) through DDS.

    Raises
    ------
    RiacError
        If the run left a bag that is not a whole record (a peer was not heard from, a gap).
    """
    from riac_ros.run.ros_run import run_ros

    workdir.mkdir(parents=True)
    duration = SubstructureConfig.from_parameters(parameter_set).ground_motion().duration
    timeout = RUN_TIMEOUT_BASE + RUN_TIMEOUT_PER_S * duration
    try:
        return run_ros(
            parameter_set,
            bag=workdir / 'bag',
            processes=processes,
            timeout=timeout,
            workdir=workdir,
            actuator=actuator,
            direct_loop=direct_loop,
        )
    except (KeyError, ValueError, FileNotFoundError) as exc:
        raise RiacError(f'ROS run in {workdir} left no complete bag (timeout {timeout:g} s): {exc}') from exc


def rclpy_floor_run(steps: int, sample_rate: float, floors: int = 1) -> float:
    """Steps/s of the rclpy floor (:mod:`riac_ros.studies.bench.rclpy_floor`) over ``steps`` steps.

    Raises
    ------
    RiacError
        If the chain did not connect or finish in time.
    """
    from riac_ros.studies.bench.rclpy_floor import rclpy_floor_steps_per_second

    try:
        return rclpy_floor_steps_per_second(
            steps, sample_rate, RUN_TIMEOUT_BASE + RUN_TIMEOUT_PER_S * steps / sample_rate, floors
        )
    except RuntimeError as exc:
        raise RiacError(str(exc)) from exc


def ros_lockstep_run(
    parameter_set: ParameterSet, workdir: Path, *, processes: bool, direct_loop: bool = True
) -> dict[str, float]:
    """One lockstep ROS run: loop steps/s (from the bag) and wall time including start-up (see :func:`ros_run`).

    Raises
    ------
    RiacError
        If the run faulted or did not complete (a broken run measures nothing).
    """
    result = ros_run(parameter_set, workdir, processes=processes, direct_loop=direct_loop)
    fault = result.summary()['fault']
    expected = SubstructureConfig.from_parameters(parameter_set).ground_motion().acceleration.shape[0]
    if fault or result.history.steps != expected:
        raise RiacError(f'lockstep run in {workdir} broke: {fault or f"{result.history.steps} of {expected} steps"}')
    return {'steps_per_s': loop_steps_per_second(result.bag), 'wall_s': result.wall_s}


def in_real_time(parameter_set: ParameterSet) -> ParameterSet:
    """``parameter_set`` with every node in real time."""
    return overlay(parameter_set, WILDCARD, {'timing.mode': TimingMode.REALTIME.value}, 'riac bench')


def realtime_run(parameter_set: ParameterSet, workdir: Path) -> dict[str, float]:
    """One composed real-time run: deadline-miss and late-force rates of the pacing node.

    A run that faulted on persistent lateness still counts, over the steps it paced.
    """
    result = ros_run(in_real_time(parameter_set), workdir)
    pacing = result.status.get(PACING_NODE, {})
    steps = int(pacing.get(StatusKey.STEPS, '0'))
    fault = result.summary()['fault']
    if steps == 0:
        raise RiacError(f'real-time run in {workdir} paced no step: {fault}')
    return {
        'deadline_miss_rate': int(pacing[StatusKey.DEADLINE_MISSES]) / steps,
        'late_rate': int(pacing[StatusKey.LATE_INPUTS]) / steps,
        'faulted': 1.0 if fault else 0.0,
    }


def bridge_realtime_run(parameter_set: ParameterSet, workdir: Path, *, processes: bool) -> dict[str, float]:
    """One real-time run through the bridge to the reference target: its ticks, latency and J1.

    The target keeps the clock; the fractions are of its ticks (``target.fresh``, ``predicted``,
    ``held`` on the bridge's final status), the latency percentiles the pacing node's (the whole
    loop's step, us), J1 the run's (paper Eq. 40), ``faulted`` 1 for a run that faulted.

    Raises
    ------
    RiacError
        If the run stepped too little for J1.
    """
    result = ros_run(in_real_time(parameter_set), workdir, processes=processes, actuator=ActuatorKind.BRIDGE)
    fault = result.summary()['fault']
    if result.history.steps < 3:
        raise RiacError(f'real-time bridge run in {workdir} stepped {result.history.steps} steps: {fault}')
    bridge = result.status.get(NodeName.BRIDGE.value, {})
    ticks = {kind: float(bridge.get(f'target.{kind}', 'nan')) for kind in TICK_KINDS}
    total = sum(ticks.values())
    pacing = result.status.get(PACING_NODE, {})
    return {
        **{f'{kind}_fraction': count / total for kind, count in ticks.items()},
        **{key.value: float(pacing.get(key, 'nan')) for key in LATENCY_KEYS},
        'J1': float(paper_indices(result.history.x_d, result.history.x_m)['J1']),
        'faulted': 1.0 if fault else 0.0,
    }


def lockstep_j1(parameter_set: ParameterSet) -> float:
    """J1 (paper Eq. 40) of ``parameter_set``'s case in lockstep: the offline engine's."""
    history = run_offline(parameter_set)
    return float(paper_indices(history.x_d, history.x_m)['J1'])


def bridge_measures(name: str, runs: list[dict[str, float]], lockstep: float, goal: float) -> list[Measure]:
    """The measures of the real-time bridge runs ``runs`` (composed or processes): ``bridge_realtime_<name>_*``."""
    key = f'bridge_realtime_{name}'
    label = f'real time through the bridge, {name}'

    def column(item: str) -> tuple[float, ...]:
        return tuple(run[item] for run in runs)

    measures = [
        Measure(
            f'{key}_j1_ratio',
            f'{label}: J1 / lockstep J1',
            'ratio',
            tuple(r['J1'] / lockstep for r in runs),
            goal,
            GoalKind.AT_MOST,
        ),
        Measure(f'{key}_j1', '  J1 (real time)', '', column('J1')),
    ]
    measures += [
        Measure(f'{key}_{kind}_fraction', f'  target ticks {kind}', 'fraction', column(f'{kind}_fraction'))
        for kind in TICK_KINDS
    ]
    measures += [
        Measure(f'{key}_latency_{k.value}', f'  step latency {k.value.removesuffix("_us")}', 'us', column(k.value))
        for k in LATENCY_KEYS
    ]
    measures.append(Measure(f'{key}_faulted', '  runs that faulted', 'fraction', column('faulted')))
    return measures


def ros_measures(
    parameter_set: ParameterSet,
    sizes: BenchSizes,
    workdir: Path,
    failures: list[str],
    progress: Callable[[str], None] = lambda _message: None,
) -> list[Measure]:
    """Lockstep steps/s composed and multi-process, real-time miss rates (issue 5); runs in ``workdir``.

    A run that breaks (a fault in lockstep, a hang, an incomplete bag) is left out of the
    samples and its cause appended to ``failures``.

    Raises
    ------
    RiacError
        If every run of one kind broke.
    """
    lockstep_set = with_duration(parameter_set, sizes.lockstep_duration)
    processes_set = with_duration(parameter_set, sizes.processes_duration)
    realtime_set = with_duration(parameter_set, sizes.realtime_duration)
    bridge_set = with_duration(parameter_set, sizes.bridge_duration)
    lockstep_config = SubstructureConfig.from_parameters(lockstep_set)
    floor_steps, sample_rate = lockstep_config.run_steps(), lockstep_config.sample_rate
    kinds: dict[str, tuple[str, Callable[[Path], dict[str, float]]]] = {
        # beside its own floor and the same run through DDS, so that each ratio pairs measurements of one repeat
        'composed': (
            'ROS lockstep composed (direct loop, then through DDS) and its rclpy floor',
            lambda d: {
                **ros_lockstep_run(lockstep_set, d, processes=False),
                'dds_steps_per_s': ros_lockstep_run(lockstep_set, d / 'dds', processes=False, direct_loop=False)[
                    'steps_per_s'
                ],
                'floor_steps_per_s': rclpy_floor_run(floor_steps, sample_rate, lockstep_config.dofs),
            },
        ),
        'processes': ('ROS lockstep multi-process', lambda d: ros_lockstep_run(processes_set, d, processes=True)),
        'rt': ('ROS real time composed', lambda d: realtime_run(realtime_set, d)),
        'bridge_composed': (
            'real time through the bridge, composed',
            lambda d: bridge_realtime_run(bridge_set, d, processes=False),
        ),
        'bridge_processes': (
            'real time through the bridge, multi-process',
            lambda d: bridge_realtime_run(bridge_set, d, processes=True),
        ),
    }
    runs: dict[str, list[dict[str, float]]] = {kind: [] for kind in kinds}
    for repeat in range(sizes.ros_repeats):
        for kind, (label, one_run) in kinds.items():
            progress(f'{label}, run {repeat + 1} of {sizes.ros_repeats}')
            try:
                runs[kind].append(one_run(workdir / f'{kind}-{repeat}'))
            except RiacError as exc:
                failures.append(f'{label}, run {repeat + 1}: {exc}')
                progress(f'  failed: {exc}')
    for kind, (label, _run) in kinds.items():
        if not runs[kind]:
            raise RiacError(f'every {label} run failed: ' + '; '.join(failures))
    composed, multi, realtime = runs['composed'], runs['processes'], runs['rt']

    def column(runs: list[dict[str, float]], key: str) -> tuple[float, ...]:
        return tuple(run[key] for run in runs)

    at_most = GoalKind.AT_MOST
    lockstep = lockstep_j1(bridge_set)
    bridge = [
        *bridge_measures('composed', runs['bridge_composed'], lockstep, BRIDGE_J1_GOALS[False]),
        *bridge_measures('processes', runs['bridge_processes'], lockstep, BRIDGE_J1_GOALS[True]),
        Measure('bridge_lockstep_j1', f'  lockstep J1 of the same {sizes.bridge_duration:g} s case', '', (lockstep,)),
    ]
    return [
        Measure(
            'lockstep_composed_steps_per_s',
            'ROS lockstep, composed (the loop by direct calls, topics published)',
            'steps/s',
            column(composed, 'steps_per_s'),
            5000.0,
        ),
        Measure(
            'lockstep_composed_dds_steps_per_s',
            '  the same, the loop through DDS (--dds-loop)',
            'steps/s',
            column(composed, 'dds_steps_per_s'),
        ),
        Measure(
            'rclpy_floor_steps_per_s',
            '  rclpy floor: the same nodes, topics, QoS and messages, forwarding only',
            'steps/s',
            column(composed, 'floor_steps_per_s'),
        ),
        Measure(
            'lockstep_composed_floor_ratio',
            '  composed lockstep / rclpy floor (repeat by repeat)',
            'ratio',
            tuple(run['steps_per_s'] / run['floor_steps_per_s'] for run in composed),
            FLOOR_RATIO_GOAL,
        ),
        Measure(
            'lockstep_composed_dds_floor_ratio',
            '  composed lockstep through DDS / rclpy floor',
            'ratio',
            tuple(run['dds_steps_per_s'] / run['floor_steps_per_s'] for run in composed),
        ),
        Measure(
            'lockstep_composed_wall_s',
            f'  wall incl. start-up, {sizes.lockstep_duration:g} s',
            's',
            column(composed, 'wall_s'),
        ),
        Measure(
            'lockstep_processes_steps_per_s',
            'ROS lockstep, multi-process',
            'steps/s',
            column(multi, 'steps_per_s'),
            GOAL_RATE,
        ),
        Measure(
            'lockstep_processes_wall_s',
            f'  wall incl. start-up, {sizes.processes_duration:g} s',
            's',
            column(multi, 'wall_s'),
        ),
        Measure(
            'realtime_deadline_miss_rate',
            'real time 1024 Hz composed, deadline misses',
            'fraction',
            column(realtime, 'deadline_miss_rate'),
            1e-3,
            at_most,
        ),
        Measure(
            'realtime_late_rate', '  steps with late force', 'fraction', column(realtime, 'late_rate'), 1e-3, at_most
        ),
        Measure('realtime_faulted', '  runs that faulted (lateness)', 'fraction', column(realtime, 'faulted')),
        *bridge,
    ]


def floor_measures(sizes: BenchSizes) -> list[Measure]:
    """The floors to compare against: the bare deadline loop's miss rate and the UDP round trip."""
    loop = tuple(deadline_loop_miss_rate(sizes.deadline_loop_steps) for _ in range(sizes.repeats))
    return [
        Measure('deadline_loop_miss_rate', 'bare Python deadline loop, 1024 Hz, misses', 'fraction', loop),
        Measure(
            'udp_round_trip_us', 'loopback UDP round trip', 'us', udp_round_trips_us(sizes.round_trips, sizes.repeats)
        ),
    ]


@dataclass(frozen=True)
class BenchResult:
    """What ``riac bench`` measured: the measures by key, and the broken runs."""

    measures: dict[str, Measure]
    failures: list[str]


def run_bench(
    parameter_set: ParameterSet,
    sizes: BenchSizes,
    workdir: Path,
    progress: Callable[[str], None] = lambda _message: None,
) -> BenchResult:
    """Every measure of ``riac bench`` in one run.

    The cores and the floors are measured first, before rclpy is loaded into this process.
    """
    progress('components')
    measures = component_measures(parameter_set, sizes)
    progress('offline engine')
    measures += offline_measures(parameter_set, sizes)
    progress('floors: deadline loop, UDP round trip')
    measures += floor_measures(sizes)
    failures: list[str] = []
    measures += ros_measures(parameter_set, sizes, workdir, failures, progress)
    by_key = {m.key: m for m in measures}
    return BenchResult(by_key, failures)
