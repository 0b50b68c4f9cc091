"""``riac report`` and the bag reading under it on bags a run can leave, and on damaged ones.

The house rule checked here: bad input is one line on stderr naming the file and what was expected
(exit 2), never a traceback; the numbers of a run are printed even when its plots cannot be written.
The bags are written with the recorder's own writer (:class:`riac_msgs_py.bag.BagWriter`).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import serialize_message

from riac_msgs_py.bag import BagWriter, bag_message_counts, log_times, read_run_bag
from riac_msgs_py.messages import LoopPublisherMessage, status_message
from riac_msgs_py.status import FAULT_PREFIX
from riac_msgs_py.stepping import step_nanoseconds
from riac_msgs_py.topics import LOOP_TOPICS, MESSAGE_TYPES, Topic
from riac_ros.cli import main
from riac_ros.run.bag_history import history_from_bag
from riac_ros.run.plots import plot_run
from riac_ros.run.summary import RunHistory

FS = 1024.0
STEPS = 64
#: The actuator's status when its stroke interlock tripped, as a run's bag holds it.
STROKE_FAULT = f'{FAULT_PREFIX}interlock: stroke -0.00204703 m past the limit 0.002 m at command 40 (step 40)'


def write_run_bag(path: Path, steps: int, fault: str | None = None) -> Path:
    """A run bag of ``steps`` steps of every loop topic (a 1 mm/s ramp), and the actuator's last status."""
    topics = {f'/{t.value}': MESSAGE_TYPES[t] for t in LOOP_TOPICS}
    topics['/status'] = MESSAGE_TYPES[Topic.STATUS]
    with BagWriter(path, topics, {'riac.sample_rate': str(FS)}) as writer:
        for topic in LOOP_TOPICS:
            builder = LoopPublisherMessage(topic, FS)
            width = len(builder.message.name)
            for step in range(steps):
                position = [1e-3 * step / FS] * width
                message = builder.fill(step, position, [1e-3] * width, [10.0 * step] * width)
                writer.write(f'/{topic.value}', step_nanoseconds(step, FS), serialize_message(message))
        level, text = ('error', fault) if fault else ('ok', 'done')
        status = status_message('actuator', level, text, {'steps': steps})
        writer.write('/status', step_nanoseconds(steps, FS), serialize_message(status))
    return path


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory with the bag ``run`` of :data:`STEPS` steps, ``empty_run`` of none, ``faulted`` that tripped."""
    root = tmp_path_factory.mktemp('bags')
    write_run_bag(root / 'run', STEPS)
    write_run_bag(root / 'empty_run', 0, fault=f'{FAULT_PREFIX}stopped by SIGTERM')
    write_run_bag(root / 'faulted', STEPS, fault=STROKE_FAULT)
    return root


def damaged_copy(bags: Path, tmp_path: Path) -> Path:
    """A copy of the good bag to damage."""
    return Path(shutil.copytree(bags / 'run', tmp_path / 'bag'))


def mcap_of(bag: Path) -> Path:
    """The bag's MCAP file (the writer names it after the directory)."""
    (mcap,) = bag.glob('*.mcap')
    return mcap


def report(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    """``riac report ARGS`` in this process: exit code, stdout, stderr."""
    code = main(['report', *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(err: str, *names: str | Path) -> None:
    """``err`` is one ``riac report: error:`` line that names each of ``names``."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('riac report: error: '), err
    for name in names:
        assert str(name) in lines[0], (name, err)


# --- 1: a run with too few steps to plot -------------------------------------------------------------------------


def test_a_run_stopped_before_its_first_step_is_reported_without_plots(
    bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = report(capsys, bags / 'empty_run', '--out', tmp_path / 'plots')
    assert code == 1, err  # it was stopped by a signal: a fault, as riac run's exit says
    assert f'{bags / "empty_run"}: 0 steps at 1024 Hz' in out
    assert 'plots: none (no steps recorded)' in out
    assert not (tmp_path / 'plots').exists()  # no empty plot directory either


def test_a_bag_cut_to_100_bytes_is_reported_as_recovered_with_no_steps(
    bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = damaged_copy(bags, tmp_path)
    mcap = mcap_of(bag)
    mcap.write_bytes(mcap.read_bytes()[:100])
    code, out, err = report(capsys, bag, '--json', '--out', tmp_path / 'plots')
    assert code == 0, err
    summary = json.loads(out)
    assert (summary['steps'], summary['bag_recovered'], summary['plots']) == (0, True, [])
    assert summary['plots_skipped'] == 'no steps recorded'
    # every message its metadata counts (written after the data, at the last flush) is gone: flagged
    assert summary['bag_missing_messages'] == sum(bag_message_counts(bag).values()) > 0
    code, out, err = report(capsys, bag, '--out', tmp_path / 'plots')
    assert f'{summary["bag_missing_messages"]} messages its metadata.yaml counts are no longer in it' in out
    code, out, err = report(capsys, bags / 'run', '--json', '--out', tmp_path / 'intact_plots')
    assert (json.loads(out)['bag_recovered'], json.loads(out)['bag_missing_messages']) == (False, 0)


@pytest.mark.parametrize('steps', [0, 1])
def test_plot_run_skips_the_plots_of_a_run_too_short_for_them_and_says_why(steps: int, tmp_path: Path) -> None:
    # What riac run calls after a run stopped before (or at) its first step: no ValueError from np.gradient.
    empty = np.zeros(steps)
    history = RunHistory(sample_rate=FS, x_d=empty, x_c=empty, x_m=empty, f_e=empty, floors=np.zeros((steps, 3)))
    notes: list[str] = []
    assert plot_run(history, None, tmp_path / 'plots', note=notes.append) == []
    assert notes == [
        'no plots: no steps recorded' if steps == 0 else 'no plots: 1 step recorded, the plots need at least 2'
    ]
    assert not (tmp_path / 'plots').exists()


def test_two_steps_are_enough_for_every_plot(tmp_path: Path) -> None:
    two = np.array([0.0, 1e-3])
    history = RunHistory(sample_rate=FS, x_d=two, x_c=two, x_m=two, f_e=two, floors=np.zeros((2, 3)))
    paths = plot_run(history, None, tmp_path, note=pytest.fail)
    assert [p.name for p in paths] == ['tracking.png', 'floors.png', 'hysteresis.png']


# --- 2: a damaged bag is one line, exit 2 ------------------------------------------------------------------------


def _empty_mcap(bag: Path) -> Path:
    mcap_of(bag).write_bytes(b'')
    return mcap_of(bag)


def _corrupt_metadata(bag: Path) -> Path:
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [\n  {version: 9\n')
    return bag / 'metadata.yaml'


def _metadata_not_a_mapping(bag: Path) -> Path:
    (bag / 'metadata.yaml').write_text('- just\n- a list\n')
    return bag / 'metadata.yaml'


def _metadata_not_utf8(bag: Path) -> Path:
    (bag / 'metadata.yaml').write_bytes(b'\xff\xfe\x00garbage')
    return bag / 'metadata.yaml'


def _no_mcap(bag: Path) -> Path:
    mcap_of(bag).unlink()
    return bag


def _sample_rate_not_a_number(bag: Path) -> Path:
    metadata = bag / 'metadata.yaml'
    metadata.write_text(metadata.read_text().replace("riac.sample_rate: '1024.0'", 'riac.sample_rate: fast'))
    assert 'fast' in metadata.read_text()
    return metadata


@pytest.mark.parametrize(
    ('damage', 'expected'),
    [
        (_empty_mcap, 'not an MCAP file'),
        (_corrupt_metadata, 'not YAML'),
        (_metadata_not_a_mapping, 'expected the rosbag2 metadata'),
        (_metadata_not_utf8, 'not UTF-8'),
        (_no_mcap, 'no .mcap file'),
        (_sample_rate_not_a_number, 'expected a positive number'),
    ],
)
def test_a_damaged_bag_is_one_line_naming_the_file_and_exit_2(
    damage: object, expected: str, bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = damaged_copy(bags, tmp_path)
    assert callable(damage)
    named = damage(bag)
    code, out, err = report(capsys, bag, '--out', tmp_path / 'plots')
    assert code == 2
    assert out == ''
    assert_one_line_error(err, named, expected)


def test_a_file_other_than_the_mcap_is_refused_asking_for_the_directory(
    bags: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _out, err = report(capsys, bags / 'run' / 'metadata.yaml')
    assert code == 2
    assert_one_line_error(err, bags / 'run' / 'metadata.yaml', 'give the bag directory')


def test_the_mcap_file_stands_for_its_bag_directory(
    bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = damaged_copy(bags, tmp_path)  # a copy: the default plot directory goes beside it
    code, out, err = report(capsys, mcap_of(bag), '--json')
    assert code == 0, err
    summary = json.loads(out)
    assert (summary['bag'], summary['steps']) == (str(bag), STEPS)
    assert {Path(p).parent for p in summary['plots']} == {tmp_path / 'bag_report'}  # beside the bag, not in it


# --- 3: the fault is printed ---------------------------------------------------------------------------------------


def test_the_report_prints_the_runs_fault_as_riac_run_does(bags: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = report(capsys, bags / 'faulted', '--out', bags / 'faulted_plots')
    assert code == 1, err  # as riac run exits for the same run
    assert f'FAULT: actuator: {STROKE_FAULT}' in out.splitlines()
    code, out, err = report(capsys, bags / 'run', '--out', bags / 'run_plots')
    assert code == 0, err
    assert 'FAULT' not in out


# --- 4: str and os.PathLike paths ---------------------------------------------------------------------------------


class _Location:
    """An os.PathLike that is not a Path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __fspath__(self) -> str:
        return str(self.path)


@pytest.mark.parametrize('kind', [str, _Location])
def test_the_reading_functions_take_str_and_path_like(kind: type, bags: Path) -> None:
    where = kind(bags / 'run')
    run = read_run_bag(where)
    assert run.path == bags / 'run'
    np.testing.assert_array_equal(run['desired'].step, np.arange(STEPS))
    assert log_times(where, 'desired').shape == (STEPS,)
    history, _status = history_from_bag(where)
    assert history.steps == STEPS


# --- 5: a full disk while plotting --------------------------------------------------------------------------------


def _savefig_on_a_full_disk(self: matplotlib.figure.Figure, fname: object, **_kwargs: object) -> None:
    """Write a few bytes of the figure, then fail as a full file system does."""
    assert isinstance(fname, Path)
    fname.write_bytes(b'\x89PNG')
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))


@pytest.mark.parametrize('json_output', [False, True])
def test_a_full_disk_while_plotting_is_one_line_and_the_numbers_are_printed(
    json_output: bool, bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(matplotlib.figure.Figure, 'savefig', _savefig_on_a_full_disk)
    plots = tmp_path / 'plots'
    code, out, err = report(capsys, bags / 'run', '--out', plots, *(['--json'] if json_output else []))
    assert code == 2
    assert_one_line_error(err, plots, 'tracking.png', 'the disk is full')
    assert list(plots.iterdir()) == []  # the figure cut short is removed
    if json_output:
        summary = json.loads(out)
        assert summary['steps'] == STEPS
        assert 'the disk is full' in summary['plots_error']
        assert summary['plots'] == []
    else:
        assert f'{bags / "run"}: {STEPS} steps at 1024 Hz' in out
        assert out.splitlines()[1].startswith('J1 ')


def test_a_full_tmpfs_while_plotting_keeps_the_figures_written_before(
    bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    small = tmp_path / 'small'
    small.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=100k', 'tmpfs', str(small)], check=False).returncode:
        pytest.skip('cannot mount a tmpfs here (needs root)')
    try:
        code, out, err = report(capsys, bags / 'run', '--json', '--out', small / 'plots')
        assert code == 2
        assert_one_line_error(err, small / 'plots', 'the disk is full')
        summary = json.loads(out)
        assert summary['steps'] == STEPS
        kept = sorted(p.name for p in (small / 'plots').iterdir())
        assert kept == sorted(Path(p).name for p in summary['plots'])  # only complete figures, each listed
    finally:
        subprocess.run(['umount', '-l', str(small)], check=False)
