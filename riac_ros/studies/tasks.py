"""Independent runs of a study, as Dask tasks or serially, with a progress bar on stderr.

:func:`run_tasks` maps a function over task descriptions and returns the results in the tasks'
order.  Each task carries everything it needs, its seed included, and the function is pure: so
the results are the same, to the last digit, serially (``serial=True``), on a local cluster or on
any number of remote workers.  That needs one more thing: every task runs with one BLAS thread
(:func:`one_blas_thread`).  OpenBLAS splits a product differently over 2 threads than over 1, which
changes the last digits of a long run's sums (measured: every Table III case's ``delay_ms`` differed
between the parent and a process started with ``OMP_NUM_THREADS=1``, as Dask's nanny starts its workers).

Without a scheduler address a ``distributed.LocalCluster`` starts with one single-threaded worker
process per core; with one (``tcp://host:8786``) the tasks go to that cluster.  Every task is
retried :data:`RETRIES` times, so a lost worker's task runs again elsewhere.

The local cluster's workers start without the ``MALLOC_TRIM_THRESHOLD_=65536`` that Dask's nanny
sets by default (:data:`WORKER_CONFIG`): with it, glibc hands freed memory back to the system at
every turn, and a Monte Carlo task of ``riac reproduce`` took 1.28 x as long (measured on this 2-core
VM, in a process pool with and without the variable).  A cluster of one's own is started the same
way by a Dask config file holding :data:`WORKER_CONFIG` (README: studies on a cluster).
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TextIO, TypeVar

Task = TypeVar('Task')
Result = TypeVar('Result')

#: Times a task is run again after its worker was lost (or it raised).
RETRIES = 2

#: Width of the progress bar, characters.
BAR_WIDTH = 30

#: Dask config for the workers: the nanny sets no malloc trim threshold (module docstring).
WORKER_CONFIG = {'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_': None}


@dataclass(frozen=True)
class Execution:
    """Where the tasks run.

    Attributes
    ----------
    serial : bool
        In this process, one after the other, without Dask.
    scheduler : str or None
        Address of an existing Dask scheduler; None: a local cluster.
    workers : int or None
        Workers of the local cluster (None: one per core).
    progress : bool
        Draw the progress bar on stderr.
    """

    serial: bool = False
    scheduler: str | None = None
    workers: int | None = None
    progress: bool = True


class ProgressBar:
    """``label [#####     ] 12/40`` redrawn in place on a terminal stream."""

    def __init__(self, label: str, total: int, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.label, self.total, self.done = label, total, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self._draw()

    def advance(self) -> None:
        """One more task done."""
        self.done += 1
        self._draw()
        if self.done == self.total and self.enabled:
            self.stream.write('\n')
            self.stream.flush()

    def _draw(self) -> None:
        if not self.enabled:
            return
        filled = BAR_WIDTH * self.done // max(self.total, 1)
        self.stream.write(f'\r{self.label} [{"#" * filled}{" " * (BAR_WIDTH - filled)}] {self.done}/{self.total}')
        self.stream.flush()


def one_blas_thread(function: Callable[[Task], Result], task: Task) -> Result:
    """``function(task)`` with every BLAS library of the process limited to one thread (threadpoolctl).

    The numeric libraries are imported first, so that each BLAS a task may load is loaded, and limited, before it runs.
    """
    import control  # noqa: F401  (loads slycot's and scipy's BLAS)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return function(task)


def run_tasks(
    function: Callable[[Task], Result], tasks: Sequence[Task], execution: Execution, label: str = 'tasks'
) -> list[Result]:
    """``[function(task) for task in tasks]``, on Dask unless ``execution.serial``; in the tasks' order.

    Each call runs with one BLAS thread (:func:`one_blas_thread`), serially and on every worker.
    """
    bar = ProgressBar(label, len(tasks), enabled=execution.progress)
    single = functools.partial(one_blas_thread, function)
    if execution.serial or not tasks:
        results = []
        for task in tasks:
            results.append(single(task))
            bar.advance()
        return results
    import dask
    from distributed import Client, LocalCluster, as_completed

    cluster: Any = None
    if execution.scheduler is None:
        with dask.config.set(WORKER_CONFIG):
            cluster = LocalCluster(
                n_workers=execution.workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
    client = Client(cluster if cluster is not None else execution.scheduler)
    try:
        futures = client.map(single, list(tasks), retries=RETRIES, pure=False)
        for _ in as_completed(futures):
            bar.advance()
        return list(client.gather(futures))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
