"""Strict input and the pre-flight check (issue 14): each bad input injected through ``riac run`` as a user runs it.

Every refusal must end with exit code 2 and one line on stderr that names the file, the key and
the value, without a traceback, and without writing into an existing output folder.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from numerical_substructure.ground_motion import PLAUSIBLE_PGA, STANDARD_GRAVITY
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import MAX_DEPTH, MAX_FILE_BYTES, bundled_parameter_file, load_parameter_files
from riac_ros.cli import main
from riac_ros.run.options import RunOptions, run_parameters
from riac_ros.run.preflight import PreflightError, estimated_memory, preflight

ENGINES = ('offline', 'ros')

#: The riac console script of this environment.
RIAC = str(Path(sys.executable).parent / 'riac')

#: A YAML alias bomb ("billion laughs"): nine levels of nine references, 9^9 strings once expanded.
ALIAS_BOMB = '\n'.join(
    [
        '/**:',
        '  ros__parameters:',
        '    a0: &a0 ["lol"]',
        *(f'    a{i}: &a{i} [{", ".join([f"*a{i - 1}"] * 9)}]' for i in range(1, 10)),
    ]
)


def _riac_run(
    tmp_path: Path, *args: str, timeout: float = 120.0, process: bool = False
) -> subprocess.CompletedProcess[str]:
    """``riac run ARGS --out OUT --json`` with OUT an existing folder holding one file.

    In a new process with ``process`` (as a user runs it: the exit code, nothing but the message on
    stderr); else through the same entry point in this process (:func:`riac_ros.cli.main`), which
    spares each refusal the interpreter's start-up and the imports.
    """
    out = tmp_path / 'out'
    out.mkdir(exist_ok=True)
    (out / 'keep.txt').write_text('an earlier run\n')
    argv = ['run', *args, '--out', str(out), '--json', '--no-plots']
    if process:
        return subprocess.run([RIAC, *argv], capture_output=True, text=True, timeout=timeout, check=False)
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's refusals
            code = int(exc.code or 0)
    return subprocess.CompletedProcess(argv, code, stdout.getvalue(), stderr.getvalue())


def _refused(tmp_path: Path, result: subprocess.CompletedProcess[str], *words: str) -> str:
    """Assert a clean refusal naming ``words``; return its message."""
    message = result.stderr.strip()
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    assert '\n' not in message, message
    assert message.startswith('riac run: error: ')
    for word in words:
        assert word in message, f'{word!r} not in {message!r}'
    assert result.stdout == ''
    assert sorted(p.name for p in (tmp_path / 'out').iterdir()) == ['keep.txt']
    return message


def _at2(tmp_path: Path, header: str, samples: str) -> Path:
    path = tmp_path / 'quake.AT2'
    head = 'PEER NGA STRONG MOTION DATABASE RECORD\nTEST\nACCELERATION TIME SERIES IN UNITS OF G\n'
    path.write_text(f'{head}{header}\n{samples}\n')
    return path


def _params(tmp_path: Path, text: str, name: str = 'mine.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the parameter files ------------------------------------------------------------------


def test_a_misspelt_section_is_refused_naming_the_file_and_the_known_nodes(tmp_path: Path) -> None:
    path = _params(tmp_path, 'actuatr:\n  ros__parameters:\n    limits:\n      stroke: 0.01\n')
    message = _refused(
        tmp_path, _riac_run(tmp_path, '--params', 'setup_a', str(path), process=True), str(path), 'section actuatr'
    )
    assert 'did you mean actuator?' in message
    assert 'riac_controller' in message  # the known node names are listed


@pytest.mark.parametrize('section', ['/**', '/rig1/actuator', 'actuator', '/rig1/*', '/**/mr_damper', 'tuning'])
def test_wildcards_namespaces_and_studies_are_sections(tmp_path: Path, section: str) -> None:
    path = _params(tmp_path, f'{section}:\n  ros__parameters:\n    seed: 2\n')
    assert load_parameter_files([path])[section.lstrip('/') if section != '/**' else '/**']['seed'].value == 2


def test_an_alias_bomb_is_refused_quickly(tmp_path: Path) -> None:
    path = _params(tmp_path, ALIAS_BOMB)
    started = time.monotonic()
    with pytest.raises(ParameterError, match='alias bomb'):
        load_parameter_files([path])
    assert time.monotonic() - started < 1.0
    _refused(tmp_path, _riac_run(tmp_path, '--params', str(path), '--engine', 'offline'), str(path), 'alias bomb')


def test_a_recursive_alias_and_deep_nesting_are_refused(tmp_path: Path) -> None:
    recursive = _params(tmp_path, '/**:\n  ros__parameters:\n    a: &a [*a]\n', 'recursive.yaml')
    with pytest.raises(ParameterError, match='no recursive alias'):
        load_parameter_files([recursive])
    deep = _params(tmp_path, '/**:\n  ros__parameters:\n    a: ' + '[' * 5000 + ']' * 5000 + '\n', 'deep.yaml')
    with pytest.raises(ParameterError, match=f'at most {MAX_DEPTH} levels of nesting'):
        load_parameter_files([deep])


def test_a_huge_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = _params(tmp_path, '#' * (MAX_FILE_BYTES + 1))
    with pytest.raises(ParameterError, match=f'{MAX_FILE_BYTES + 1} bytes'):
        load_parameter_files([path])


@pytest.mark.parametrize('engine', ENGINES)
def test_a_latin1_file_is_refused_naming_the_byte(tmp_path: Path, engine: str) -> None:
    text = '# Réglages du vérin\n/**:\n  ros__parameters:\n    seed: 2\n'
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(text.encode('latin-1'))
    offset = text.encode('latin-1').index('é'.encode('latin-1'))
    result = _riac_run(tmp_path, '--params', str(path), '--engine', engine)
    _refused(tmp_path, result, str(path), f'byte {offset} = 0xe9')


@pytest.mark.ros  # the node schemas are read from the node modules, which import rclpy
def test_the_ros_engine_names_the_users_file_for_a_node_only_key(tmp_path: Path) -> None:
    # recorder.bag.drain_timeout is read by the recorder node alone; the parent checks it before any node starts.
    path = _params(tmp_path, 'recorder:\n  ros__parameters:\n    bag:\n      drain_timeout: -1.0\n')
    message = _refused(
        tmp_path, _riac_run(tmp_path, '--params', 'setup_a', str(path)), str(path), 'recorder.bag.drain_timeout', '-1.0'
    )
    assert 'ros_params.yaml' not in message


# --- the records --------------------------------------------------------------------------


@pytest.mark.parametrize('engine', ENGINES)
@pytest.mark.parametrize(
    ('header', 'samples', 'words'),
    [
        ('NPTS=    0, DT=   .0100 SEC', '', ['NPTS = 0', 'at least 1 sample']),
        ('NPTS=    5, DT=   .0100 SEC', '0.01 0.02 0.03', ['NPTS = 5', '3 samples follow']),
        ('NPTS=    3, DT=   .0100 SEC', '0.01 1.0E+300 0.03', ['sample 1', '1e+300', 'at most 5 g']),
        ('NPTS=    3, DT=   .0100 SEC', '0.01 1.0E+999 0.03', ['sample 1', 'inf', 'finite']),
        ('NPTS=    3, DT=   5.000 SEC', '0.01 0.02 0.03', ['DT = 5.000', 'at most 1 s']),
        ('NPTS=    3, DT=   .0000 SEC', '0.01 0.02 0.03', ['DT = .0000']),
    ],
    ids=['npts0', 'npts-mismatch', '1e300', 'inf', 'dt-large', 'dt-zero'],
)
def test_a_bad_record_is_refused_naming_the_file_and_field(
    tmp_path: Path, engine: str, header: str, samples: str, words: list[str]
) -> None:
    record = _at2(tmp_path, header, samples)
    # --duration must not turn a bad record into zero ground motion.
    result = _riac_run(tmp_path, '--record', str(record), '--duration', '5', '--engine', engine)
    _refused(tmp_path, result, str(record), 'numerical_substructure.record', *words)


@pytest.mark.parametrize('engine', ENGINES)
def test_an_implausible_scale_is_refused(tmp_path: Path, engine: str) -> None:
    result = _riac_run(tmp_path, '--scale', '1e6', '--engine', engine)
    message = _refused(tmp_path, result, 'command line', 'numerical_substructure.scale', '1000000.0')
    assert f'{PLAUSIBLE_PGA / STANDARD_GRAVITY:g} g' in message


# --- the run's resources ------------------------------------------------------------------


@pytest.mark.parametrize('engine', ENGINES)
@pytest.mark.parametrize(
    ('args', 'yaml_text', 'key'),
    [
        (['--duration', '1e9'], '', 'numerical_substructure.duration = 1000000000.0'),
        ([], 'numerical_substructure:\n  ros__parameters:\n    pad: 1.0e+9\n', 'numerical_substructure.pad'),
        (['--pad', '1e9'], '', 'numerical_substructure.pad = 1000000000.0'),
        ([], '/**:\n  ros__parameters:\n    sample_rate: 1.0e+12\n', 'numerical_substructure.sample_rate'),
    ],
    ids=['duration', 'pad', 'pad-option', 'sample_rate'],
)
def test_a_huge_run_is_refused_before_anything_is_allocated(
    tmp_path: Path, engine: str, args: list[str], yaml_text: str, key: str
) -> None:
    files = ['setup_a']
    if yaml_text:
        files.append(str(_params(tmp_path, yaml_text)))
    started = time.monotonic()
    result = _riac_run(tmp_path, '--params', *files, *args, '--engine', engine)
    _refused(tmp_path, result, key, 'steps')
    assert time.monotonic() - started < 60.0


def test_pad_adds_free_vibration_after_the_record_and_a_negative_one_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = ['run', '--engine', 'offline', '--duration', '2', '--json']
    assert main([*common, '--out', str(tmp_path / 'plain')]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*common, '--pad', '1.5', '--out', str(tmp_path / 'padded')]) == 0
    padded = json.loads(capsys.readouterr().out)
    assert (plain['steps'], padded['steps']) == (2 * 1024, 3.5 * 1024)
    assert main([*common, '--pad', '-1', '--out', str(tmp_path / 'negative')]) == 2
    assert 'numerical_substructure.pad = -1.0: expected a number >= 0' in capsys.readouterr().err
    assert not (tmp_path / 'negative').exists()


def test_the_memory_estimate_refuses_a_run_that_does_not_fit() -> None:
    parameters = run_parameters(load_parameter_files(['setup_a']), RunOptions(duration=600.0))
    steps = 600 * 1024
    with pytest.raises(PreflightError, match=f'a run of {steps} steps needs about'):
        preflight(parameters, memory=estimated_memory(steps, 3))  # only half of the memory is offered
    assert estimated_memory(steps, 3) == steps * 8 * (12 + 4 * 3) * 2


# --- the pre-flight check -----------------------------------------------------------------


@pytest.mark.parametrize('engine', ENGINES)
def test_a_scale_of_5_is_refused_by_the_preflight_check(tmp_path: Path, engine: str) -> None:
    # --scale 5, a typo for 0.5: 10 x the paper's El Centro asks the specimen for 10 x its velocity.
    message = _refused(tmp_path, _riac_run(tmp_path, '--scale', '5', '--engine', engine), 'complete reference')
    assert f'actuator.limits.velocity = 0.09 m/s ({bundled_parameter_file("setup_a")})' in message
    assert '--allow-saturation' in message


def test_allow_saturation_runs_and_reports_the_exceeded_limits(tmp_path: Path) -> None:
    # A run that goes ahead writes into a new folder (an existing non-empty --out is refused).
    args = ['--scale', '5', '--duration', '4.0', '--engine', 'offline', '--allow-saturation']
    command = [RIAC, 'run', *args, '--out', str(tmp_path / 'new'), '--json', '--no-plots']
    result = subprocess.run(command, capture_output=True, text=True, timeout=120.0, check=False)
    assert result.returncode in (0, 1), result.stderr
    summary = json.loads(result.stdout)
    assert any('limits.velocity' in text for text in summary['preflight_exceeded'])


@pytest.mark.parametrize('setup', ['setup_a', 'setup_b'])
def test_the_bundled_default_runs_pass_the_preflight_check(setup: str) -> None:
    checked = preflight(run_parameters(load_parameter_files([setup]), RunOptions()))
    assert checked.exceeded == ()
    assert checked.steps == 40 * 1024  # the whole El Centro record (40 s) at 1024 Hz


def offline_run(extra: Path, out: Path, *options: str) -> int:
    """``riac run`` of 0.1 s, offline, on setup A with ``extra`` laid over it; its exit code."""
    return main(
        [
            'run',
            '--engine',
            'offline',
            '--params',
            'setup_a',
            str(extra),
            '--duration',
            '0.1',
            '--out',
            str(out),
            *options,
        ]
    )


@pytest.mark.parametrize('section', ['/rig1/actuator', 'rig1/actuator', '/rig1/*'])
def test_riac_run_refuses_a_section_that_addresses_no_node_of_its_root_namespace(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], section: str
) -> None:
    # riac run starts its nodes in /: a namespaced section would apply to none of them (rcl only warns).
    extra = tmp_path / 'namespaced.yaml'
    extra.write_text(f'{section}:\n  ros__parameters:\n    interlock:\n      stroke:\n        limit: 0.0001\n')
    out = tmp_path / 'out'
    code = main(
        ['run', '--engine', 'offline', '--params', 'setup_a', str(extra), '--duration', '0.1', '--out', str(out)]
    )
    assert code == 2
    error = capsys.readouterr().err
    assert f'{extra}: section {section.lstrip("/")} (addresses no node of this run)' in error
    assert not out.exists()


def test_riac_run_takes_a_section_of_any_namespace_that_reaches_its_node(tmp_path: Path) -> None:
    extra = tmp_path / 'wildcards.yaml'
    extra.write_text('/**/actuator:\n  ros__parameters:\n    lvdt:\n      bits: 16\n')
    out = tmp_path / 'out'
    assert offline_run(extra, out, '--no-plots') == 0


@pytest.mark.parametrize('engine', ['offline', 'ros'])
def test_a_wildcard_key_no_node_declares_is_refused_with_the_closest_known_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], engine: str
) -> None:
    pytest.importorskip('rclpy')  # the node schemas it is checked against import rclpy
    extra = tmp_path / 'typo.yaml'
    extra.write_text('/**:\n  ros__parameters:\n    sampel_rate: 2048.0\n    timing:\n      mode: lockstep\n')
    out = tmp_path / 'out'
    code = main(['run', '--engine', engine, '--params', 'setup_a', str(extra), '--duration', '0.1', '--out', str(out)])
    assert code == 2
    error = capsys.readouterr().err
    assert f'{extra}: /**.sampel_rate = 2048.0 (unknown key)' in error
    assert 'did you mean sample_rate?' in error
    assert not out.exists()


@pytest.mark.parametrize('setup', ['setup_a', 'setup_b', 'benchmark'])
def test_every_wildcard_key_of_the_bundled_files_is_declared_by_a_node(setup: str) -> None:
    pytest.importorskip('rclpy')
    from riac_ros.run.ros_run import check_wildcard_keys

    parameters = load_parameter_files([setup])
    assert parameters['/**']
    check_wildcard_keys(parameters)


def test_the_offline_engine_refuses_the_runtime_values_a_node_would(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip('rclpy')  # the nodes' schemas
    extra = tmp_path / 'turbo.yaml'
    extra.write_text('/**:\n  ros__parameters:\n    timing:\n      mode: turbo\n')
    code = offline_run(extra, tmp_path / 'o')
    assert code == 2
    assert "timing.mode = 'turbo': expected a string, one of lockstep, realtime" in capsys.readouterr().err
