"""``riac report BAG``: the error indices and plots of a run, from its bag alone."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from riac_ros.cli.common import add_json_argument, add_out_argument, emit

HELP = 'recompute the error indices and plots of a run from its bag alone'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``riac report``."""
    parser.add_argument(
        'bag', type=Path, metavar='BAG', help='a bag directory written by riac run (or the .mcap file in it)'
    )
    add_out_argument(parser)
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Read, summarize, plot; exit 1 for a run that faulted, as ``riac run`` does.

    The summary is printed also when the plots cannot be written (then exit 2).
    """
    from riac_msgs_py.bag import bag_directory
    from riac_ros.run.bag_history import history_from_bag, status_summary
    from riac_ros.run.plots import plot_into_summary, plots_skipped
    from riac_ros.run.summary import summarize

    bag = bag_directory(args.bag)
    history, status = history_from_bag(bag)
    summary = summarize(history)
    summary.update(status_summary(status))
    summary['bag'] = str(bag)
    summary['bag_recovered'] = history.bag_recovered
    summary['bag_missing_messages'] = history.bag_missing
    summary['sample_rate'] = history.sample_rate
    out = args.out or bag.parent / f'{bag.name}_report'
    summary['plots_skipped'] = plots_skipped(history)
    plot_error = plot_into_summary(summary, history, None, out, note=lambda _why: None)  # the text and JSON say why
    emit(args, summary, _text(summary, out))
    if plot_error is not None:
        print(f'riac {args.command}: error: {plot_error}', file=sys.stderr)
        return 2
    return 1 if summary.get('fault') else 0


def _text(summary: dict[str, Any], out: Path) -> str:
    """The report as ``riac report`` prints it without ``--json``."""
    from riac_ros.run.bag_history import fault_line

    recovered = ' (recovered from a truncated bag: its recorder did not close it)' if summary['bag_recovered'] else ''
    missing = summary['bag_missing_messages']
    if missing:
        recovered += f'; {missing} messages its metadata.yaml counts are no longer in it (the MCAP file was damaged)'
    lines = [
        f'{summary["bag"]}: {summary["steps"]} steps at {summary["sample_rate"]:g} Hz{recovered}',
        f'J1 {summary["J1"]:.4f}  J2 {summary["J2"]:.4f}  J3 {1e3 * summary["J3"]:.4f} mm  '
        f'delay {summary["delay_ms"]:.2f} ms  saturated steps {summary["saturated_steps"]}',
    ]
    fault = fault_line(summary)
    if fault is not None:
        lines.append(fault)
    if summary['plots_skipped']:
        lines.append(f'plots: none ({summary["plots_skipped"]})')
    elif 'plots_error' in summary:
        lines.append(f'plots: {len(summary["plots"])} written to {out} before an error (below)')
    else:
        lines.append(f'plots: {out}')
    return '\n'.join(lines)
