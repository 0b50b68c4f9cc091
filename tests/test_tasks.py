"""Study tasks on Dask: the same numbers serially and on a scheduler with two worker processes."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from riac_ros.studies.reproduce.study import quick_options, reproduce
from riac_ros.studies.tasks import Execution, run_tasks
from tests.conftest import SHARED_RECORDS

#: A Dask cluster of worker processes on this host: run alone, not beside other tests (scripts/test).
pytestmark = pytest.mark.serial

pytest.importorskip('distributed')


def _square(x: int) -> int:
    return x * x


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope='module')
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``dask scheduler`` and two ``dask worker`` processes on loopback, started as separate processes.

    They read a Dask config file that holds riac's worker config (``studies.tasks.WORKER_CONFIG``),
    as the README says to start a cluster of one's own.
    """
    config = tmp_path_factory.mktemp('dask-config')
    (config / 'riac.yaml').write_text(
        'distributed:\n  nanny:\n    pre-spawn-environ:\n      MALLOC_TRIM_THRESHOLD_: null\n'
    )
    env = {**os.environ, 'DASK_CONFIG': str(config)}
    # this interpreter's dask (a `dask` on PATH may be another venv's Python: the CI runs 3.11 and 3.12)
    dask = [sys.executable, '-m', 'dask']
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    processes = [
        subprocess.Popen(
            [*dask, 'scheduler', '--host', '127.0.0.1', '--port', str(port), '--no-dashboard'],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    ]
    time.sleep(3.0)
    for _ in range(2):
        processes.append(
            subprocess.Popen(
                [*dask, 'worker', address, '--nthreads', '1', '--no-dashboard', '--host', '127.0.0.1'],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
            )
        )
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)
    try:
        yield address
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(timeout=30)


def test_serial_tasks_keep_their_order() -> None:
    assert run_tasks(_square, [3, 1, 2], Execution(serial=True, progress=False)) == [9, 1, 4]


def test_every_task_runs_with_one_blas_thread_serially_and_on_the_workers(scheduler: str) -> None:
    # A lambda goes to the workers by value (cloudpickle); they cannot import this test module.
    libraries = lambda _task: __import__('threadpoolctl').threadpool_info()  # noqa: E731
    serial = run_tasks(libraries, [0], Execution(serial=True, progress=False))
    spread = run_tasks(libraries, [0, 1], Execution(scheduler=scheduler, progress=False))
    for found in serial + spread:
        threads = {library['num_threads'] for library in found if library['user_api'] == 'blas'}
        assert threads == {1}, found


def test_a_study_grid_is_the_same_to_the_last_digit_serially_and_on_two_workers(scheduler: str, tmp_path: Path) -> None:
    # Setup B, Kobe, drawn rigs, 12 s: long enough that a run's delay estimate differs in its last digits with
    # the number of BLAS threads (the parent has one per core, Dask's workers one) unless each task has one.
    from riac_ros.studies.grid import load_study, run_study

    path = tmp_path / 'study.yaml'
    kobe = SHARED_RECORDS / 'kobe.csv'
    path.write_text(
        f"study: {{setups: [setup_b], records: {{'{kobe}': 0.3}}, compensators: [riac, inverse_compensation], "
        "damper: 'on', duration: 12.0, monte_carlo_samples: 2, seed: 11}\n",
        encoding='utf-8',
    )
    grid = load_study(path)
    serial = run_study(grid, Execution(serial=True, progress=False))
    spread = run_study(grid, Execution(scheduler=scheduler, progress=False))
    assert len(serial) == 4
    assert repr([{k: v for k, v in r.items() if k != 'wall_s'} for r in spread]) == repr(
        [{k: v for k, v in r.items() if k != 'wall_s'} for r in serial]
    )


# about 1 min here: the quick reproduction serially, then on two workers
def test_reproduce_quick_is_the_same_serially_and_on_two_workers(scheduler: str) -> None:
    from riac_ros.studies.reproduce.study import find_records

    options = quick_options(find_records(None))
    serial = reproduce(options, execution=Execution(serial=True, progress=False))
    spread = reproduce(options, execution=Execution(scheduler=scheduler, progress=False))

    # repr: to the last digit, and NaN (no reference) equal to NaN; wall times differ.
    def exact(rows: list[dict[str, object]]) -> str:
        return repr([{k: v for k, v in r.items() if k != 'wall_s'} for r in rows])

    assert exact(spread.runs) == exact(serial.runs)
    assert exact(spread.monte_carlo) == exact(serial.monte_carlo)
    for setup, study in serial.setups.items():  # each setup's study is a task too
        on_a_worker = spread.setups[setup]
        assert repr(on_a_worker.summary) == repr(study.summary)
        assert repr(on_a_worker.identification_errors) == repr(study.identification_errors)
        for compensator, noise in study.noise.items():
            for psd in ('frequency', 'piston', 'measured'):
                assert np.array_equal(getattr(on_a_worker.noise[compensator], psd), getattr(noise, psd))


@pytest.mark.slow
def test_the_full_report_on_two_workers_takes_at_most_0_6_of_its_serial_time(scheduler: str) -> None:
    import time as clock

    from riac_ros.studies.reproduce.study import find_records, full_options

    options = full_options(find_records(None))
    started = clock.perf_counter()
    serial = reproduce(options, execution=Execution(serial=True, progress=False))
    serial_s = clock.perf_counter() - started
    started = clock.perf_counter()
    spread = reproduce(options, execution=Execution(scheduler=scheduler, progress=False))
    spread_s = clock.perf_counter() - started
    print(f'the full report: serially {serial_s:.0f} s, on two workers {spread_s:.0f} s ({spread_s / serial_s:.2f})')
    assert spread_s <= 0.6 * serial_s
    assert len(spread.monte_carlo) == len(serial.monte_carlo)


def test_a_task_whose_worker_is_lost_runs_again_elsewhere(scheduler: str, tmp_path: Path) -> None:
    def dies_once(task: tuple[str, int]) -> int:
        """x^2, after the worker of the first task 0 kills itself (SIGKILL: no clean-up, as a crashed host).

        A local function goes to the workers by value (cloudpickle); they cannot import this test module.
        """
        marker, x = task
        if x == 0 and not os.path.exists(marker):
            Path(marker).touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return x * x

    marker = str(tmp_path / 'a worker was killed')
    tasks = [(marker, x) for x in range(6)]
    assert run_tasks(dies_once, tasks, Execution(scheduler=scheduler, progress=False)) == [x * x for x in range(6)]
    assert Path(marker).exists()
    from distributed import Client

    with Client(scheduler, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)  # the killed worker's nanny started it again, for the tests after
