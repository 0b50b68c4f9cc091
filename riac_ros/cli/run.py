"""``riac run``: one whole RTHS, offline (the cores in one loop) or over the ROS 2 nodes."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from riac_msgs_py.errors import RiacError
from riac_msgs_py.parameters import check_root_namespace, dump_parameter_set
from riac_msgs_py.runtime_parameters import TimingMode
from riac_ros.cli.common import (
    add_json_argument,
    add_out_argument,
    add_params_argument,
    emit,
    parameter_set,
    progress,
    to_jsonable,
)
from riac_ros.run.bag_history import fault_line
from riac_ros.run.options import ActuatorKind, DamperMode, RunOptions, run_parameters
from riac_ros.run.ros_run import (
    RUN_NODES,
    check_free_space,
    check_node_parameters,
    check_wildcard_keys,
    node_schemas_importable,
    run_parameter_set,
)

HELP = 'run one real-time hybrid simulation (default: setup A, 0.5 x El Centro, damper on, RIAC, ROS lockstep)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``riac run``."""
    add_params_argument(parser)
    parser.add_argument('--engine', choices=('ros', 'offline'), default='ros', help='ROS 2 nodes, or the cores alone')
    parser.add_argument('--mode', choices=[m.value for m in TimingMode], default=None, help='timing mode (ROS engine)')
    parser.add_argument('--processes', action='store_true', help='one process per node (ROS engine)')
    parser.add_argument(
        '--dds-loop',
        action='store_true',
        help='composed: the nodes pass the loop through DDS as separate processes do (default: direct calls, '
        'topics still published for observers)',
    )
    parser.add_argument(
        '--actuator',
        choices=[kind.value for kind in ActuatorKind],
        default=ActuatorKind.SIM.value,
        help='ROS engine: sim (actuator and mr_damper nodes) or bridge (the bridge node to riac-reference-target)',
    )
    parser.add_argument('--bag', type=Path, default=None, metavar='DIR', help='bag directory (default: OUT/bag)')
    parser.add_argument('--record', default=None, metavar='NAME|PATH', help='ground motion: elcentro, or an AT2/CSV')
    parser.add_argument('--scale', type=float, default=None, metavar='X', help='ground-motion scale factor')
    parser.add_argument('--duration', type=float, default=None, metavar='S', help='seconds of the record to run')
    parser.add_argument(
        '--pad', type=float, default=None, metavar='S', help='seconds of zero ground motion (free vibration) after it'
    )
    parser.add_argument(
        '--damper', choices=[m.value for m in DamperMode], default=None, help='MR damper passive on or off'
    )
    parser.add_argument('--compensator', default=None, metavar='NAME', help='riac, hinf, hinf_lqe, ...')
    parser.add_argument(
        '--allow-saturation',
        action='store_true',
        help='run even when the complete reference exceeds a stroke, velocity or force limit (the pre-flight check)',
    )
    parser.add_argument('--no-reference', action='store_true', help='leave the complete reference out of the summary')
    parser.add_argument('--no-plots', action='store_true', help='write no plots')
    parser.add_argument('--timeout', type=float, default=600.0, metavar='S', help='ROS engine: give up after S s')
    parser.add_argument(
        '--domain',
        type=int,
        default=None,
        metavar='ID',
        help='ROS engine: the DDS domain (ROS_DOMAIN_ID) to run on, e.g. to watch it with ros2 topic echo '
        '(default: one no other riac run of this host holds)',
    )
    add_out_argument(parser)
    add_json_argument(parser)


def run_options(args: argparse.Namespace) -> RunOptions:
    """The typed run options of the command line."""
    return RunOptions(
        record=args.record,
        scale=args.scale,
        duration=args.duration,
        pad=args.pad,
        compensator=args.compensator,
        damper=None if args.damper is None else DamperMode(args.damper),
        mode=None if args.mode is None else TimingMode(args.mode),
    )


def run(args: argparse.Namespace) -> int:
    """Run, summarize, plot."""
    from riac_ros.run.engine import run_offline
    from riac_ros.run.preflight import preflight
    from riac_ros.run.summary import summarize

    parameters = run_parameters(parameter_set(args), run_options(args))
    check_root_namespace(parameters)
    check_wildcard_keys(parameters)
    actuator = ActuatorKind(args.actuator)
    checked = preflight(parameters, actuator=actuator, allow_saturation=args.allow_saturation)
    planned_out = args.out or Path('runs') / time.strftime('run-%Y%m%d-%H%M%S')
    if args.bag is not None:
        new_directory(args.bag, '--bag', create=False)
        if args.out is not None and args.bag.resolve() == args.out.resolve():
            raise RiacError(f'--bag {args.bag} is --out: give the bag a directory of its own (default: OUT/bag)')
    planned_bag = args.bag or planned_out / 'bag'
    if args.engine == 'ros' or node_schemas_importable():  # offline too: a file one engine takes, both take
        check_node_parameters(run_parameter_set(parameters, planned_bag, RUN_NODES[actuator]), RUN_NODES[actuator])
    if args.engine == 'ros':
        check_free_space(parameters, planned_bag)
    out = new_directory(args.out, '--out') if args.out else fresh_directory(planned_out)
    bag = args.bag or out / 'bag'
    if args.engine == 'ros':
        make_bag_parent(bag)
    (out / 'params.yaml').write_text(dump_parameter_set(parameters))
    extra: dict[str, Any] = {'engine': args.engine, 'out': str(out)}
    if checked.exceeded:
        extra['preflight_exceeded'] = [str(e) for e in checked.exceeded]
    if args.engine == 'offline':
        history = run_offline(parameters, progress=lambda i, n: progress(f'step {i} of {n}'))
    else:
        from riac_ros.run.ros_run import run_ros

        result = run_ros(
            parameters,
            bag=bag,
            processes=args.processes,
            timeout=args.timeout,
            workdir=out,
            actuator=actuator,
            direct_loop=not args.dds_loop,
            domain=args.domain,
        )
        history = result.history
        extra.update(result.summary())
    reference = None if args.no_reference else checked.reference.x[: history.steps]
    summary = summarize(history, reference)
    summary.update(extra)
    (out / 'summary.json').write_text(json.dumps(to_jsonable(summary), indent=2, sort_keys=True) + '\n')
    plot_error = None
    if not args.no_plots:
        from riac_ros.run.plots import plot_into_summary

        # a full disk: the numbers are printed all the same (summary.json holds them)
        plot_error = plot_into_summary(summary, history, reference, out)
    emit(args, summary, _text(summary))
    if plot_error is not None:
        print(f'riac run: error: {plot_error}', file=sys.stderr)
        return 2
    return 1 if summary.get('fault') else 0


def new_directory(path: Path, option: str, *, create: bool = True) -> Path:
    """``path``, made (with ``create``) when it does not exist or is an empty directory.

    Raises
    ------
    RiacError
        When ``path`` is a file or a directory with something in it: a run never writes over another's outputs.
    """
    if path.is_file() or (path.is_dir() and any(path.iterdir())):
        raise RiacError(f'{option} {path} exists already, not overwriting: give a new directory or remove it')
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path


def make_bag_parent(bag: Path) -> None:
    """Make the directory the bag goes in (the recorder makes the bag's own); an empty ``bag`` is taken over.

    Raises
    ------
    RiacError
        When that directory cannot be made (``--bag`` under a file, a read-only or virtual file system).
    """
    try:
        if bag.is_dir():
            bag.rmdir()  # empty (new_directory): the recorder writes a new bag there
        bag.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RiacError(f'--bag {bag}: cannot make its directory: {exc.strerror or exc}') from exc


def fresh_directory(path: Path) -> Path:
    """A new directory ``path``, or ``path-2``, ``path-3``, ... when that one exists (two runs in one second)."""
    candidate, number = path, 1
    while True:
        try:
            candidate.mkdir(parents=True)
        except FileExistsError:
            number += 1
            candidate = path.with_name(f'{path.name}-{number}')
            continue
        return candidate


def _text(summary: dict[str, Any]) -> str:
    peaks = ', '.join(f'{1e3 * p:.2f}' for p in summary['peak_floor_displacement'])
    lines = [
        f'{summary["steps"]} steps ({summary["duration_s"]:.2f} s), engine {summary["engine"]}'
        + (f', actuator {summary["actuator"]}' if 'actuator' in summary else ''),
        f'J1 {summary["J1"]:.4f}  J2 {summary["J2"]:.4f}  J3 {1e3 * summary["J3"]:.4f} mm  '
        f'delay {summary["delay_ms"]:.2f} ms',
        f'peak floor displacement (mm): {peaks}',
        f'saturated steps: {summary["saturated_steps"]}',
    ]
    if 'peak_floor_error' in summary:
        lines.append(
            'peak floor error vs complete reference: '
            + ', '.join(f'{100 * e:+.2f} %' for e in summary['peak_floor_error'])
        )
    if 'bag' in summary:
        lines.append(f'bag: {summary["bag"]}')
    for exceeded in summary.get('preflight_exceeded', ()):
        lines.append(f'allowed saturation: {exceeded}')
    fault = fault_line(summary)
    if fault is not None:
        lines.append(fault)
    lines.append(f'output: {summary["out"]}')
    return '\n'.join(lines)
