"""Tests of ``riac identify`` (riac_ros/cli/identify.py)."""

from __future__ import annotations

import json
import re

import pytest
import yaml
from actuator_setups import setup_files

from riac_msgs_py.frf import read_frf
from riac_msgs_py.parameters import load_parameter_files
from riac_ros.cli import main


def test_identify_json_and_plots(tmp_path, capsys):
    files = setup_files('setup_b')
    assert main(['identify', '--params', *files, '--json', '--out', str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {'numerator', 'denominator', 'fit_error', 'bandwidth_hz'} <= set(summary)
    assert summary['denominator'][0] == 1.0
    assert len(summary['denominator']) == 5
    assert summary['bandwidth_hz'] == 50.0
    assert summary['max_magnitude_error_vs_true_plant'] < 0.05  # the issue: 5 % and 5 degrees to 30 Hz
    assert summary['max_phase_error_deg_vs_true_plant'] < 5.0
    assert summary['saturated_steps'] == 0
    for name in ('identify_frf.png', 'identify_noise_psd.png', 'identified_plant.yaml'):
        assert (tmp_path / name).is_file()
    section = load_parameter_files([tmp_path / 'identified_plant.yaml'])['riac_controller']
    assert list(section['plant.denominator'].value) == summary['denominator']


def test_identify_prints_controller_yaml(capsys):
    assert main(['identify', '--params', *setup_files('setup_a')]) == 0
    out = capsys.readouterr().out
    document = yaml.safe_load(out)
    plant = document['riac_controller']['ros__parameters']['plant']
    assert plant['denominator'][0] == 1.0
    assert plant['numerator'][0] == pytest.approx(1.0e9, rel=0.05)  # paper Eq. 33
    assert out.startswith('# riac identify: fit error')


def test_a_loud_test_is_lowered_to_stay_within_the_limits_and_writes_its_frf(tmp_path, capsys):
    # 20 mm RMS of BLWN asks setup A's actuator for far more than 90 mm/s: the probe lowers it.
    override = tmp_path / 'loud.yaml'
    override.write_text(
        'identification:\n  ros__parameters:\n    amplitude: 0.02\n    duration: 8.0\n', encoding='utf-8'
    )
    out = tmp_path / 'out'
    assert main(['identify', '--params', *setup_files('setup_a'), str(override), '--json', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary['saturated_steps'] == 0
    assert summary['requested_amplitude_m'] == 0.02
    assert summary['amplitude_m'] < 0.002
    assert max(summary['peak_fraction_of_limits'].values()) <= 0.5
    assert 'ran at' in captured.err
    frf = read_frf(out / 'frf.csv')  # what riac design --frf reads
    assert frf.frequency[-1] == summary['bandwidth_hz']
    assert len(frf.frequency) > 100


def test_a_test_that_no_amplitude_keeps_within_the_limits_is_refused(tmp_path, capsys):
    # at rest the untared load cell reads the damper's accumulator force, 71.5 N: more than half the limit
    override = tmp_path / 'weak.yaml'
    override.write_text(
        'identification:\n  ros__parameters:\n    damper: true\n    duration: 8.0\n'
        'actuator:\n  ros__parameters:\n    limits: {force: 100.0}\n'
        'mr_damper:\n  ros__parameters:\n    load_cell: {tare: false}\n',
        encoding='utf-8',
    )
    assert main(['identify', '--params', *setup_files('setup_a'), str(override)]) == 1
    err = capsys.readouterr().err
    assert 'identification.limit_fraction 0.5: at rest the force is already -7' in err


def test_a_limit_met_in_the_test_all_the_same_is_a_fault_not_a_warning(tmp_path, capsys):
    # the load cell is tared, so the probe does not see the 71.5 N preload that the actuator carries
    override = tmp_path / 'tared.yaml'
    override.write_text(
        'identification:\n  ros__parameters:\n    damper: true\n    duration: 8.0\n'
        'actuator:\n  ros__parameters:\n    limits: {force: 100.0}\n',
        encoding='utf-8',
    )
    assert main(['identify', '--params', *setup_files('setup_a'), str(override), '--json']) == 1
    captured = capsys.readouterr()
    assert captured.out == ''
    assert 'an actuator limit acted during the test' in captured.err


def test_identify_bad_parameter_names_the_key(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('identification:\n  ros__parameters:\n    bandwidth: 900.0\n', encoding='utf-8')
    assert main(['identify', '--params', *setup_files('setup_a'), str(bad)]) == 2
    assert 'identification.bandwidth' in capsys.readouterr().err


@pytest.mark.parametrize(
    ('section', 'named'),
    [
        ('    interlock:\n      stroke:\n        limit: .inf\n', r'interlock\.stroke\.limit = inf'),
        ('    interlock:\n      safe:\n        rate: fast\n', r"interlock\.safe\.rate = 'fast'"),
        ('    interlock:\n      safe:\n        rate: .nan\n', r'interlock\.safe\.rate = nan'),
    ],
)
def test_interlock_settings_riac_run_refuses_are_refused_before_the_rig_moves(tmp_path, capsys, section, named):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n' + section, encoding='utf-8')
    assert main(['identify', '--params', *setup_files('setup_a'), str(bad), '--out', str(tmp_path / 'out')]) == 2
    error = capsys.readouterr().err
    assert re.search(named, error), error
    assert str(bad) in error
    assert not (tmp_path / 'out').exists()
