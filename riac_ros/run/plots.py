"""Plots of one run: tracking, tracking error, floors against the complete reference, hysteresis."""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from riac_msgs_py.errors import RiacError
from riac_ros.run.summary import RunHistory

#: Fewest steps the figures are drawn from: a line needs two points, and so does the velocity from x_m.
MIN_PLOT_STEPS = 2

#: The errors of a disk that is full: no space, or the user's quota used up.
_DISK_FULL = (errno.ENOSPC, errno.EDQUOT)


class PlotError(RiacError):
    """Figures that could not be written (a full disk): the file and why, and the figures written before.

    Parameters
    ----------
    message : str
        The one line that says where and why.
    written : list of Path
        The figures written before the error (they are complete and kept).
    """

    def __init__(self, message: str, written: list[Path]) -> None:
        super().__init__(message)
        self.written = written


def plots_skipped(history: RunHistory) -> str | None:
    """Why the run has no figures (fewer than :data:`MIN_PLOT_STEPS` steps), or None when it has them."""
    if history.steps == 0:
        return 'no steps recorded'
    if history.steps < MIN_PLOT_STEPS:
        return f'{history.steps} step recorded, the plots need at least {MIN_PLOT_STEPS}'
    return None


def _to_stderr(message: str) -> None:
    print(message, file=sys.stderr)


def plot_run(
    history: RunHistory,
    reference_floors: NDArray[np.float64] | None,
    out: Path,
    *,
    note: Callable[[str], None] = _to_stderr,
) -> list[Path]:
    """Write the run's figures as PNG into ``out``; return their paths.

    A run too short to draw (:func:`plots_skipped`) has none: nothing is written, not even ``out``,
    and ``note`` is told why (by default on stderr).

    Raises
    ------
    PlotError
        If ``out`` or a figure in it cannot be written (a full disk); a figure cut short is removed,
        the ones before it are kept.
    """
    skipped = plots_skipped(history)
    if skipped is not None:
        note(f'no plots: {skipped}')
        return []
    paths: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f'{out}: cannot make the plot directory: {_reason(exc)}', paths) from exc
    t = history.time

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    top.plot(t, 1e3 * history.x_d, label='desired $x_d$')
    top.plot(t, 1e3 * history.x_m, '--', label='measured $x_m$')
    top.set_ylabel('displacement (mm)')
    top.legend(loc='upper right')
    top.set_title('Actuator tracking')
    bottom.plot(t, 1e3 * (history.x_m - history.x_d), color='C3')
    bottom.set_ylabel('error $x_m - x_d$ (mm)')
    bottom.set_xlabel('time (s)')
    paths.append(_save(fig, out / 'tracking.png', paths))

    floors = history.floors.shape[1]
    if floors:
        fig, axes = plt.subplots(floors, 1, figsize=(9, 2.2 * floors + 1), sharex=True, squeeze=False)
        for floor in range(floors):
            ax = axes[floor, 0]
            ax.plot(t, 1e3 * history.floors[:, floor], label='RTHS')
            if reference_floors is not None:
                ax.plot(t, 1e3 * reference_floors[: history.steps, floor], '--', label='complete reference')
            ax.set_ylabel(f'floor {floor + 1} (mm)')
            ax.legend(loc='upper right')
        axes[0, 0].set_title('Floor displacements relative to the ground')
        axes[-1, 0].set_xlabel('time (s)')
        paths.append(_save(fig, out / 'floors.png', paths))

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    x = history.x_piston if history.x_piston is not None else history.x_m
    left.plot(1e3 * x, 1e-3 * history.f_e, lw=0.6)
    left.set_xlabel('piston displacement (mm)')
    left.set_ylabel('measured force $F_E$ (kN)')
    if history.v_piston is not None:
        right.plot(1e3 * history.v_piston, 1e-3 * history.f_e, lw=0.6)
        right.set_xlabel('piston velocity (mm/s)')
    else:
        right.plot(1e3 * np.gradient(history.x_m, 1 / history.sample_rate), 1e-3 * history.f_e, lw=0.6)
        right.set_xlabel('velocity from $x_m$ (mm/s)')
    fig.suptitle('MR damper hysteresis')
    paths.append(_save(fig, out / 'hysteresis.png', paths))
    return paths


def plot_into_summary(
    summary: dict[str, Any],
    history: RunHistory,
    reference_floors: NDArray[np.float64] | None,
    out: Path,
    *,
    note: Callable[[str], None] = _to_stderr,
) -> PlotError | None:
    """:func:`plot_run`, its figures' paths put in ``summary['plots']``; a :class:`PlotError` is returned, not raised.

    With an error (a full disk) the figures written before it are listed and ``summary['plots_error']``
    says why, so that a command prints the run's numbers before it reports the error.
    """
    error = None
    try:
        plots = plot_run(history, reference_floors, out, note=note)
    except PlotError as exc:
        error, plots = exc, exc.written
        summary['plots_error'] = str(exc)
    summary['plots'] = [str(p) for p in plots]
    return error


def _save(fig: plt.Figure, path: Path, written: list[Path]) -> Path:
    """Write ``fig`` to ``path`` and close it; on an error remove what was written of it.

    Raises
    ------
    PlotError
        If ``path`` cannot be written; ``written`` are the figures before it.
    """
    try:
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    except OSError as exc:
        with contextlib.suppress(OSError):
            path.unlink(missing_ok=True)
        raise PlotError(f'{path.parent}: cannot write the plot {path.name}: {_reason(exc)}', list(written)) from exc
    finally:
        plt.close(fig)
    return path


def _reason(exc: OSError) -> str:
    """Why ``exc`` happened, in words: a full disk said so."""
    if exc.errno in _DISK_FULL:
        return f'the disk is full ({os.strerror(exc.errno)})'
    return exc.strerror or str(exc)
