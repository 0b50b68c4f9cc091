"""Record input that must not mislead: units stated in a header, tokens that are not numbers, extra
columns, decimal commas, and a duration past the record's end.

Each case was a silent misreading (or a misleading message) before: a header's ``(g)`` read as m/s^2,
an AT2 ``NaN`` skipped so that the samples shifted, a third column dropped, ``0,01;0,002`` called
"not uniformly increasing", and ``--duration`` past the end padded with zeros without a word.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from numerical_substructure.ground_motion import STANDARD_GRAVITY, RecordError, load_record, read_at2, read_two_column
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.errors import ParameterError
from riac_ros.cli import main

#: A 1 s record at 100 Hz: a 2 Hz sine of amplitude 0.1 (in whatever unit the header states).
TIMES = np.arange(100) * 0.01
VALUES = 0.1 * np.sin(2 * np.pi * 2.0 * TIMES)
PEAK = float(np.max(np.abs(np.round(VALUES, 6))))


def _record(tmp_path: Path, header: str, name: str = 'quake.csv', separator: str = ',') -> Path:
    path = tmp_path / name
    rows = ''.join(f'{t:.2f}{separator}{a:.6f}\n' for t, a in zip(TIMES, VALUES, strict=True))
    path.write_text(f'{header}\n{rows}' if header else rows)
    return path


def _peak(path: Path, units: str = 'auto') -> float:
    return load_record(path, units=units).pga


# --- defect 1: the units a two-column header states -------------------------------------


@pytest.mark.parametrize(
    ('header', 'factor'),
    [
        ('time (s),accel (g)', STANDARD_GRAVITY),
        ('Time (S), Acceleration (G)', STANDARD_GRAVITY),
        ('time [s]; accel [g]', STANDARD_GRAVITY),
        ('# time (s) accel (g)', STANDARD_GRAVITY),  # numpy.savetxt's header
        ('time (s),accel (m/s^2)', 1.0),
        ('time (sec),accel [M/S2]', 1.0),
        ('time (seconds),accel (m/sec^2)', 1.0),
        ('t (s), a (cm/s^2)', 0.01),
        ('t (s), a (Gal)', 0.01),
        ('t (s), a (cm/s2)', 0.01),
        ('t (s), a (mm/s^2)', 0.001),
        ('time_s,accel', 1.0),  # no unit stated: m/s^2, as documented
        ('', 1.0),
    ],
)
def test_a_header_unit_is_read_and_converted(tmp_path: Path, header: str, factor: float) -> None:
    separator = ';' if ';' in header else ','
    path = _record(tmp_path, header, separator=separator)
    assert _peak(path) == pytest.approx(PEAK * factor, rel=1e-12)


def test_a_g_header_gives_the_same_motion_as_record_units_g(tmp_path: Path) -> None:
    # The tester's case: J1 0.167 instead of 0.017, as the acceleration was 9.81 x too small.
    stated = _record(tmp_path, 'time (s),accel (g)', 'stated.csv')
    bare = _record(tmp_path, '', 'bare.csv')
    np.testing.assert_array_equal(load_record(stated).acceleration, load_record(bare, units='g').acceleration)
    assert load_record(stated, units='g').pga == pytest.approx(PEAK * STANDARD_GRAVITY, rel=1e-12)


@pytest.mark.parametrize(
    ('header', 'words'),
    [
        ('time (s),accel (ft/s^2)', ["'ft/s^2'", 'does not read', 'g, m/s^2']),
        ('time (ms),accel (g)', ["'ms'", 'expected s for the time']),
        ('time_s,accel_g', ["names 'g' outside brackets", 'accel (g)']),
        ('time (s),accel (g),accel (cm/s^2)', ['g and cm/s^2', 'one acceleration unit']),
    ],
)
def test_a_header_unit_that_cannot_be_read_is_refused_naming_the_header(
    tmp_path: Path, header: str, words: list[str]
) -> None:
    path = _record(tmp_path, header)
    with pytest.raises(RecordError) as raised:
        load_record(path)
    message = str(raised.value)
    assert message.startswith(f'{path}:1: the header {header!r}')
    for word in words:
        assert word in message


def test_a_unit_outside_brackets_in_the_comment_before_the_data_is_refused(tmp_path: Path) -> None:
    # numpy.savetxt writes its header as a comment: "# time_s accel_g" would otherwise be read as m/s^2.
    path = tmp_path / 'saved.txt'
    path.write_text('# time_s accel_g\n0 0.1\n0.01 0.2\n')
    with pytest.raises(RecordError, match=r"saved\.txt:1: the header 'time_s accel_g' names 'g' outside brackets"):
        load_record(path)
    assert read_two_column(path, units='g').pga == pytest.approx(0.2 * STANDARD_GRAVITY)


def test_record_units_that_contradict_the_header_are_refused(tmp_path: Path) -> None:
    path = _record(tmp_path, 'time (s),accel (g)')
    with pytest.raises(
        RecordError, match=r'quake\.csv:1: the header .* states g, but the record units are given as cm/s\^2'
    ):
        read_two_column(path, units='cm/s^2')


def test_a_title_with_brackets_is_no_unit(tmp_path: Path) -> None:
    path = tmp_path / 'titled.csv'
    path.write_text('# El Centro (1940), NS component (S00E)\ntime (s),accel (g)\n0 0.1\n0.01 0.2\n')
    assert load_record(path).pga == pytest.approx(0.2 * STANDARD_GRAVITY)
    # A note in an earlier comment is not the column names: only the line just before the data is.
    path.write_text('# converted from (cm/s^2)\n# time (s) accel (g)\n0 0.1\n0.01 0.2\n')
    assert load_record(path).pga == pytest.approx(0.2 * STANDARD_GRAVITY)


# --- defect 2: an AT2 token that is not a number ------------------------------------------


@pytest.mark.parametrize(
    ('samples', 'token'),
    [
        ('.1E-01 NaN .2E-01\n .3E-01', 'NaN'),
        ('.1E-01 .2E-01 inf', 'inf'),
        ('.1E-01 .2E-01x .3E-01', '.2E-01x'),
        ('.1E-01 1.2.3', '1.2.3'),
        ('.1E-01 .2E-01 -- .3E-01', '--'),
    ],
)
def test_an_at2_token_that_is_not_a_number_is_refused_naming_the_line(tmp_path: Path, samples: str, token: str) -> None:
    # NPTS = 3 is the count without the bad token: it was accepted with the samples shifted.
    path = tmp_path / 'record.AT2'
    path.write_text(f'PEER RECORD\nstation\nACCELERATION IN UNITS OF G\nNPTS=  3, DT= .01 SEC\n{samples}\n')
    with pytest.raises(RecordError) as raised:
        read_at2(path)
    message = str(raised.value)
    assert message.startswith(f'{path}:5: {token!r}')
    assert 'is not a number' in message


def test_at2_numbers_that_touch_at_a_sign_are_still_read(tmp_path: Path) -> None:
    path = tmp_path / 'record.AT2'
    path.write_text('PEER\nx\nUNITS OF G\nNPTS= 4, DT= .01 SEC\n .1000E-01-.2000E-01+.3000E-01 .4D-01\n')
    np.testing.assert_allclose(read_at2(path).acceleration / STANDARD_GRAVITY, [0.01, -0.02, 0.03, 0.04])


# --- defect 4: a third column -------------------------------------------------------------


@pytest.mark.parametrize('line', ['0.01,0.002,0.5', '0.01 0.002 0.5', '0.01;0.002;0.5'])
def test_three_columns_are_refused(tmp_path: Path, line: str) -> None:
    path = tmp_path / 'three.csv'
    path.write_text(f'time,accel_x,accel_y\n0.00,0.001,0.4\n{line}\n')
    with pytest.raises(
        RecordError,
        match=r'three\.csv:2: expected two numbers \(time s, acceleration\), got 3 columns in .*one file per component',
    ):
        read_two_column(path)


def test_a_trailing_separator_is_no_column(tmp_path: Path) -> None:
    path = tmp_path / 'trailing.csv'
    path.write_text('0.00,0.1,\n0.01,0.2,\n')
    np.testing.assert_allclose(read_two_column(path).acceleration, [0.1, 0.2])


# --- defect 5: decimal commas, nan, garbage in a text record ------------------------------


@pytest.mark.parametrize(
    ('text', 'number', 'field'),
    [
        ('0,00;0,001\n0,01;0,002\n', 1, '0,00'),
        ('time;accel\n0,00;0,001\n0,01;0,002\n', 2, '0,00'),
        ('0,00 0,001\n0,01 0,002\n', 1, '0,00'),
        ('0.00;0.001\n0.01;0,002\n', 2, '0,002'),
    ],
)
def test_a_decimal_comma_is_refused_as_such(tmp_path: Path, text: str, number: int, field: str) -> None:
    path = tmp_path / 'comma.csv'
    path.write_text(text)
    with pytest.raises(RecordError) as raised:
        read_two_column(path)
    message = str(raised.value)
    assert message.startswith(f'{path}:{number}: column')
    assert f'{field!r}, which cannot be read as a decimal number with a point (a decimal comma?)' in message
    assert 'uniformly' not in message


@pytest.mark.parametrize(
    ('line', 'field'), [('0.01,nan', 'nan'), ('inf 0.1', 'inf'), ('0.01,0.1x', '0.1x'), ('0.01,1e999', '1e999')]
)
def test_a_text_field_that_is_not_a_number_is_refused_naming_line_and_column(
    tmp_path: Path, line: str, field: str
) -> None:
    path = tmp_path / 'bad.csv'
    path.write_text(f'0.00,0.1\n{line}\n0.02,0.3\n')
    with pytest.raises(RecordError, match=rf'bad\.csv:2: column \d is {field!r}, expected a finite decimal number'):
        read_two_column(path)


# --- defect 3: a duration past the record's end -------------------------------------------


def test_a_duration_past_the_record_is_refused_pointing_at_pad(tmp_path: Path) -> None:
    path = _record(tmp_path, 'time (s),accel (m/s^2)')
    config = SubstructureConfig.from_values({'record': str(path), 'duration': 3.0})
    with pytest.raises(ParameterError) as raised:
        config.ground_motion()
    message = str(raised.value)
    assert 'numerical_substructure.duration = 3.0' in message
    assert f'past the end of the record {path}' in message
    assert "at most the record's length, 1 s (100 samples at dt 0.01 s)" in message
    assert 'set numerical_substructure.pad' in message
    # Up to the end, and free vibration asked for by name, are runs.
    assert len(SubstructureConfig.from_values({'record': str(path), 'duration': 1.0}).ground_motion()) == 1024
    padded = SubstructureConfig.from_values({'record': str(path), 'duration': 0.5, 'pad': 2.5})
    assert len(padded.ground_motion()) == padded.run_steps() == 3 * 1024
    assert not np.any(padded.ground_motion().acceleration[1024:])


def test_riac_run_refuses_a_duration_past_the_record_before_anything_moves(tmp_path: Path) -> None:
    path = _record(tmp_path, '')
    out = tmp_path / 'out'
    argv = ['run', '--engine', 'offline', '--record', str(path), '--duration', '3', '--no-plots', '--out', str(out)]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    assert code == 2, stderr.getvalue()
    assert 'numerical_substructure.duration = 3.0' in stderr.getvalue()
    assert "the record's length, 1 s" in stderr.getvalue()
    assert stdout.getvalue() == ''
    assert not out.exists() or not any(out.iterdir())
