"""``riac bench``: every speed measure of the suite, measured in one run on this machine.

Medians over repeats, side by side, each with its spread (min-max over the repeats), the
issue's goal and the ratio median / goal (a floor is met at ratio >= 1, a ceiling at <= 1).
``--quick`` runs tiny sizes that show every measure works; they are not for judging speed.

JSON (``--json``), stable keys:

- ``machine``: ``nproc`` (CPUs this process may use), ``cpu_count``, ``cpu_model``, ``python``,
  ``platform``, ``rmw`` (``RMW_IMPLEMENTATION`` or the default);
- ``sizes``: the :class:`riac_ros.studies.bench.measures.BenchSizes` used (``quick`` true or false beside them);
- ``measures``: key -> ``label``, ``unit``, ``median``, ``min``, ``max``, ``samples``, ``goal``,
  ``goal_kind`` (``at_least``, ``at_most`` or null), ``goal_ratio`` (median / goal or null),
  ``meets_goal`` (true, false or null). The keys:

  - ``design_s``; ``controller_step_us.<variant>`` for every compensator variant and
    ``riac_time_varying``; ``actuator_step_us``, ``mr_damper_step_us``, ``load_cell_measure_us``,
    ``rig_step_us``; ``integrator_step_us.<kind>`` (cr, newmark, zoh); ``interlock_step_us``;
  - ``offline_real_time_factor`` (goal at least 50), ``offline_wall_s``, ``offline_step_us``;
  - ``deadline_loop_miss_rate`` (bare Python loop at 1024 Hz), ``udp_round_trip_us``;
  - ``lockstep_composed_steps_per_s`` (goal at least 5000), ``rclpy_floor_steps_per_s`` (the same
    topology forwarding bytes only, :mod:`riac_ros.studies.bench.rclpy_floor`),
    ``lockstep_composed_floor_ratio`` (goal at least 0.7), ``lockstep_composed_wall_s``,
    ``lockstep_processes_steps_per_s`` (goal at least 1024), ``lockstep_processes_wall_s``;
  - ``realtime_deadline_miss_rate`` and ``realtime_late_rate`` (goal at most 0.001),
    ``realtime_faulted``;
  - real time through the bridge to ``riac-reference-target``, for ``<kind>`` ``composed`` and
    ``processes``: ``bridge_realtime_<kind>_j1_ratio`` (J1 over ``bridge_lockstep_j1``, the lockstep
    J1 of the same case; goal at most 1.25 composed, 2 multi-process), ``bridge_realtime_<kind>_j1``,
    ``bridge_realtime_<kind>_{fresh,predicted,held}_fraction`` (of the target's ticks),
    ``bridge_realtime_<kind>_latency_{p50,p90,p99,max}_us`` (the loop's step) and
    ``bridge_realtime_<kind>_faulted``;
- ``failures``: one line per ROS run that broke (fault in lockstep, hang, incomplete bag) and
  was left out of the samples (the command fails when every run of one kind broke);
- ``out``: the directory of the runs' bags and ``bench.json`` (null without ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

from riac_ros.cli.common import (
    add_json_argument,
    add_out_argument,
    add_params_argument,
    emit,
    parameter_set,
    progress,
    to_jsonable,
)

HELP = 'measure design time, step costs, offline real-time factor, ROS steps/s, real-time misses, UDP floor'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``riac bench``."""
    add_params_argument(parser)
    parser.add_argument('--quick', action='store_true', help='tiny sizes: check that every measure runs')
    add_out_argument(parser)
    add_json_argument(parser)


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    cpu_model = 'unknown'
    cpuinfo = Path('/proc/cpuinfo')
    if cpuinfo.is_file():
        for line in cpuinfo.read_text(encoding='utf-8').splitlines():
            if line.startswith('model name'):
                cpu_model = line.split(':', 1)[1].strip()
                break
    return {
        'nproc': len(os.sched_getaffinity(0)),
        'cpu_count': os.cpu_count(),
        'cpu_model': cpu_model,
        'python': platform.python_version(),
        'platform': platform.platform(),
        'rmw': os.environ.get('RMW_IMPLEMENTATION', 'default'),
    }


def run(args: argparse.Namespace) -> int:
    """Measure everything, print the table (or JSON), write ``bench.json`` with ``--out``."""
    from riac_ros.studies.bench.measures import FULL, QUICK, run_bench

    parameters = parameter_set(args)
    sizes = QUICK if args.quick else FULL
    with tempfile.TemporaryDirectory(prefix='riac-bench-') as scratch:
        workdir = args.out if args.out is not None else Path(scratch)
        workdir.mkdir(parents=True, exist_ok=True)
        result = run_bench(parameters, sizes, workdir / 'runs', progress)
    summary = {
        'machine': machine(),
        'sizes': {**asdict(sizes), 'quick': bool(args.quick)},
        'measures': {key: m.as_dict() for key, m in result.measures.items()},
        'failures': result.failures,
        'out': None if args.out is None else str(args.out),
    }
    if args.out is not None:
        (args.out / 'bench.json').write_text(json.dumps(to_jsonable(summary), indent=2, sort_keys=True) + '\n')
    emit(args, summary, _text(summary))
    return 0


def _number(value: float | None) -> str:
    if value is None:
        return '-'
    return f'{value:.4g}'


def _text(summary: dict[str, Any]) -> str:
    m = summary['machine']
    lines = [
        f'riac bench{" --quick" if summary["sizes"]["quick"] else ""}: {m["nproc"]} CPUs ({m["cpu_model"]}), '
        f'Python {m["python"]}, {m["platform"]}, rmw {m["rmw"]}',
        f'{"measure":<46} {"unit":<9} {"median":>10} {"min - max":>21} {"goal":>10} {"ratio":>7}',
    ]
    for item in summary['measures'].values():
        goal = (
            '-'
            if item['goal'] is None
            else ('>= ' if item['goal_kind'] == 'at_least' else '< ') + _number(item['goal'])
        )
        spread = f'{_number(item["min"])} - {_number(item["max"])}'
        mark = {True: ' ok', False: ' MISS', None: ''}[item['meets_goal']]
        lines.append(
            f'{item["label"]:<46} {item["unit"]:<9} {_number(item["median"]):>10} {spread:>21} {goal:>10} '
            f'{_number(item["goal_ratio"]):>7}{mark}'
        )
    lines += [f'broken run (left out): {failure}' for failure in summary['failures']]
    if summary['out']:
        lines.append(f'output: {summary["out"]}')
    return '\n'.join(lines)
