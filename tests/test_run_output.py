"""``riac run``'s output folders: an existing one is refused with a clear error, the default one never collides."""

from __future__ import annotations

from pathlib import Path

import pytest

from riac_msgs_py.errors import RiacError
from riac_ros.cli import main
from riac_ros.cli.run import fresh_directory, make_bag_parent, new_directory


def test_a_non_empty_out_directory_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'summary.json').write_text('{}')
    code = main(['run', '--engine', 'offline', '--duration', '0.1', '--no-plots', '--out', str(out)])
    assert code == 2
    assert f'--out {out} exists already, not overwriting' in capsys.readouterr().err
    assert (out / 'summary.json').read_text() == '{}'


def test_an_existing_bag_directory_is_refused(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('')
    with pytest.raises(RiacError, match=r'--bag .* exists already'):
        new_directory(bag, '--bag', create=False)
    assert new_directory(tmp_path / 'new', '--bag', create=False) == tmp_path / 'new'
    assert not (tmp_path / 'new').exists()


def test_an_empty_out_directory_is_used(tmp_path: Path) -> None:
    assert new_directory(tmp_path, '--out') == tmp_path


def test_the_default_directory_gets_a_fresh_name(tmp_path: Path) -> None:
    first = fresh_directory(tmp_path / 'run-x')
    second = fresh_directory(tmp_path / 'run-x')
    third = fresh_directory(tmp_path / 'run-x')
    assert (first.name, second.name, third.name) == ('run-x', 'run-x-2', 'run-x-3')
    assert all(p.is_dir() for p in (first, second, third))


def test_bag_and_out_the_same_directory_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / 'out'
    code = main(['run', '--duration', '0.1', '--no-plots', '--out', str(out), '--bag', str(out)])
    assert code == 2
    assert 'give the bag a directory of its own' in capsys.readouterr().err
    assert not out.exists()


def test_an_empty_bag_directory_is_taken_over_and_one_that_cannot_be_made_is_refused(tmp_path: Path) -> None:
    empty = tmp_path / 'empty'
    empty.mkdir()
    make_bag_parent(empty)
    assert not empty.exists()  # the recorder makes the bag there
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    with pytest.raises(RiacError, match=r'--bag .*a_file/bag/x: cannot make its directory: Not a directory'):
        make_bag_parent(blocker / 'bag' / 'x')


def test_a_bag_too_big_for_its_disk_leaves_nothing_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip('rclpy')
    import shutil

    monkeypatch.setattr(shutil, 'disk_usage', lambda _path: shutil._ntuple_diskusage(10**9, 10**9 - 4096, 4096))  # type: ignore[attr-defined]
    out = tmp_path / 'out'
    code = main(['run', '--duration', '1', '--no-plots', '--out', str(out)])
    assert code == 2
    assert 'MiB free' in capsys.readouterr().err
    assert not out.exists()  # a second try, with space, is not refused as an existing --out


def test_a_full_disk_while_plotting_still_prints_the_runs_numbers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno
    import os

    import matplotlib.figure

    def full(_figure: object, fname: object, **_kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))

    monkeypatch.setattr(matplotlib.figure.Figure, 'savefig', full)
    out = tmp_path / 'out'
    code = main(['run', '--engine', 'offline', '--duration', '0.5', '--out', str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert 'the disk is full' in captured.err
    assert 'Traceback' not in captured.err
    assert captured.out.splitlines()[1].startswith('J1 ')
    assert (out / 'summary.json').is_file()
