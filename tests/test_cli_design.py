"""``riac design``: JSON summary, plots, the check on a measured FRF, and refusals that name the key or file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from controller_cases import SETUP_B

from riac_msgs_py.frf import MeasuredFrf, write_frf
from riac_msgs_py.parameters import format_yaml_section
from riac_ros.cli import main

KEYS = {'gamma_min', 'gamma', 'closed_loop_stable', 'max_pole_radius', 'bandwidth_hz', 'delay_ms'}


def _params(tmp_path: Path, values: dict[str, Any]) -> Path:
    text = '/**:\n  ros__parameters:\n    sample_rate: 1024.0\n    seed: 1\n'
    text += format_yaml_section('riac_controller', values) if values else ''
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict[str, Any]:
    assert main(argv) == 0
    out = capsys.readouterr().out
    result: dict[str, Any] = json.loads(out)
    return result


def test_json_summary_of_setup_b(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    summary = _json(capsys, ['design', '--params', str(_params(tmp_path, SETUP_B)), '--json'])
    assert summary.keys() >= KEYS | {'robustness_margin', 'gain_margin_db', 'phase_margin_deg'}
    assert summary['closed_loop_stable'] is True
    assert summary['max_pole_radius'] < 1.0
    assert summary['gamma'] == pytest.approx(1.1 * summary['gamma_min'])


def test_plots_and_summary_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'design'
    assert main(['design', '--params', str(_params(tmp_path, {})), '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'gamma_min' in text
    assert 'delay at 5 Hz' in text
    for name in ('loop_shape.png', 'closed_loop.png', 'poles.png', 'noise.png'):
        assert (out / name).stat().st_size > 1000
    assert json.loads((out / 'design_summary.json').read_text()).keys() >= KEYS


@pytest.mark.parametrize(
    ('values', 'key'),
    [
        ({'plant.numerator': [float('nan')]}, 'riac_controller.plant.numerator'),
        (  # a design error: the file, section, key and value as a parameter error names them
            {'loop_shape.numerator': [1.0e8], 'loop_shape.denominator': [1.0, 250.0, 1.8e5, 0.0]},
            'params.yaml: riac_controller.loop_shape.denominator = [1.0, 250.0, 180000.0, 0.0]: ',
        ),
        ({'lqe.measurement_noise': -1.0}, 'riac_controller.lqe.measurement_noise'),
    ],
)
def test_bad_parameters_exit_2_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], values: dict[str, Any], key: str
) -> None:
    assert main(['design', '--params', str(_params(tmp_path, values)), '--json']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert key in captured.err


def _exact_eq33_frf(tmp_path: Path) -> Path:
    """frf.csv of setup A's plant itself (Eq. 33): the design's own fit, so the data agree with it."""
    frequency = np.arange(0.25, 100.0, 0.25)
    s = 2j * np.pi * frequency
    response = 1.0e9 / np.polyval([1.0, 281.79, 6.0e5, 6.0e7, 1.0e9], s)
    return write_frf(tmp_path / 'frf.csv', MeasuredFrf(frequency, response, np.ones_like(frequency)))


def test_frf_check_on_data_that_agree(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    frf = _exact_eq33_frf(tmp_path)
    summary = _json(capsys, ['design', '--params', str(_params(tmp_path, {})), '--frf', str(frf), '--json'])
    check = summary['frf_check']
    assert check.keys() >= {'stable', 'nu_gap', 'robustness_margin', 'unstable_poles'}
    assert check['stable'] is True
    assert check['nu_gap'] < 1e-9
    assert check['robustness_margin'] == pytest.approx(summary['robustness_margin'])
    assert summary['closed_loop_stable'] is True


def test_a_bad_frf_file_exits_2_naming_file_row_and_value(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    frf = _exact_eq33_frf(tmp_path)
    lines = frf.read_text(encoding='utf-8').splitlines()
    lines[3] = '0.75,nan,0.0,1.0'
    frf.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    assert main(['design', '--params', str(_params(tmp_path, {})), '--frf', str(frf), '--json']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert f"{frf}: row 4, real = 'nan': expected a finite number" in captured.err


def test_frf_check_exits_1_when_the_data_say_unstable(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Setup A's design on data with a lightly damped resonance at 60 Hz (zeta 0.02, a peak of 25) that the
    # fit Eq. 33 does not have. Reference: the loops closed around the exact plant (Eq. 33 times the resonance,
    # control.c2d zoh) have largest poles 1.071 (hinf, a pair outside), 0.986 (hinf_lqe and riac): the Kalman
    # filter keeps RIAC stable, the H-infinity loop alone is not, and the design is reported unstable.
    frequency = np.arange(0.25, 200.0, 0.25)
    s = 2j * np.pi * frequency
    w_r = 2.0 * np.pi * 60.0
    response = 1.0e9 / np.polyval([1.0, 281.79, 6.0e5, 6.0e7, 1.0e9], s) * w_r**2 / (s**2 + 0.04 * w_r * s + w_r**2)
    frf = write_frf(tmp_path / 'frf.csv', MeasuredFrf(frequency, response, np.ones_like(frequency)))
    assert main(['design', '--params', str(_params(tmp_path, {})), '--frf', str(frf), '--json']) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary['frf_check']['stable'] is False
    assert summary['frf_check']['unstable_poles'] == {'hinf': 2, 'hinf_lqe': 0, 'riac': 0}
    assert summary['closed_loop_stable'] is False
    assert summary['frf_check']['nu_gap'] > summary['frf_check']['robustness_margin']
