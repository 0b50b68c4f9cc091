"""Parameter files and schemas: loading, merging, validation messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import (
    WILDCARD,
    Param,
    ParameterSet,
    Schema,
    Sourced,
    bundled_parameter_files,
    dump_parameter_set,
    format_yaml_section,
    load_parameter_files,
    node_values,
    overlay,
    validated,
)
from riac_msgs_py.runtime_parameters import with_runtime

SCHEMA = Schema(
    'riac_controller',
    (
        Param('sample_rate', 'double', 1024.0, 'Hz', low=1.0),
        Param('plant.numerator', 'double_array', (1.0,), 'descending powers of s', min_length=1),
        Param('lqe.enabled', 'bool', True, 'use the LQE'),
        Param('compensator', 'string', 'riac', 'variant', choices=('riac', 'hinf')),
        Param('order', 'integer', 4, 'order', low=1, high=8),
    ),
)


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_nested_keys_flatten_and_later_files_override(tmp_path: Path) -> None:
    first = _write(tmp_path, 'a.yaml', 'riac_controller:\n  ros__parameters:\n    plant:\n      numerator: [2.0]\n')
    second = _write(tmp_path, 'b.yaml', '/**:\n  ros__parameters:\n    sample_rate: 2048\n')
    third = _write(tmp_path, 'c.yaml', 'riac_controller:\n  ros__parameters:\n    compensator: hinf\n')
    values = validated(load_parameter_files([first, second, third]), SCHEMA)
    assert values['plant.numerator'] == (2.0,)
    assert values['sample_rate'] == 2048.0
    assert isinstance(values['sample_rate'], float)  # an int written for a double is accepted
    assert values['compensator'] == 'hinf'
    assert values['lqe.enabled'] is True  # default


def test_unknown_key_names_file_key_and_suggests(tmp_path: Path) -> None:
    path = _write(tmp_path, 'bad.yaml', 'riac_controller:\n  ros__parameters:\n    numerator: [1.0]\n')
    with pytest.raises(ParameterError) as info:
        validated(load_parameter_files([path]), SCHEMA)
    text = str(info.value)
    assert str(path) in text
    assert 'riac_controller.numerator' in text
    assert 'unknown key' in text
    assert 'did you mean plant.numerator' in text


@pytest.mark.parametrize(
    ('line', 'key', 'expected'),
    [
        ('sample_rate: -5.0', 'sample_rate', '>= 1'),
        ('sample_rate: .nan', 'sample_rate', 'not finite'),
        ('sample_rate: "fast"', 'sample_rate', 'a number'),
        ('sample_rate: true', 'sample_rate', 'a number'),
        ('plant: {numerator: []}', 'plant.numerator', 'the list is empty'),
        ('plant: {numerator: [1.0, .inf]}', 'plant.numerator', 'not finite'),
        ('compensator: lqr', 'compensator', 'one of riac, hinf'),
        ('order: 9', 'order', 'in [1, 8]'),
        ('order: 2.5', 'order', 'a whole number'),
        ('lqe: {enabled: 1}', 'lqe.enabled', 'true or false'),
    ],
)
def test_bad_values_are_refused_with_key_value_and_expectation(
    tmp_path: Path, line: str, key: str, expected: str
) -> None:
    path = _write(tmp_path, 'bad.yaml', f'riac_controller:\n  ros__parameters:\n    {line}\n')
    with pytest.raises(ParameterError) as info:
        validated(load_parameter_files([path]), SCHEMA)
    assert info.value.key == key
    assert info.value.source == str(path)
    assert expected in str(info.value)


def test_malformed_files_are_refused(tmp_path: Path) -> None:
    no_section = _write(tmp_path, 'x.yaml', 'riac_controller:\n  sample_rate: 1.0\n')
    with pytest.raises(ParameterError, match='ros__parameters'):
        load_parameter_files([no_section])
    not_yaml = _write(tmp_path, 'y.yaml', 'riac_controller: [\n')
    with pytest.raises(ParameterError, match='valid YAML'):
        load_parameter_files([not_yaml])
    with pytest.raises(FileNotFoundError, match='no such parameter file'):
        load_parameter_files([tmp_path / 'missing' / 'z.yaml'])
    with pytest.raises(FileNotFoundError, match='not a bundled parameter file'):
        load_parameter_files(['no_such_setup'])


def test_wildcard_keys_unknown_to_a_node_are_left_to_other_nodes(tmp_path: Path) -> None:
    path = _write(tmp_path, 'w.yaml', '/**:\n  ros__parameters:\n    seed: 3\n    sample_rate: 512.0\n')
    parameter_set = load_parameter_files([path])
    assert validated(parameter_set, SCHEMA)['sample_rate'] == 512.0
    assert node_values(parameter_set, 'riac_controller')['seed'].value == 3
    with pytest.raises(ParameterError, match='unknown key'):
        validated(parameter_set, SCHEMA, strict_wildcard=True)


def test_runtime_parameters_are_added_once() -> None:
    combined = with_runtime(SCHEMA)
    assert combined['timing.mode'].default == 'lockstep'
    assert len({p.key for p in combined.params}) == len(combined.params)


def test_format_yaml_section_round_trips(tmp_path: Path) -> None:
    text = format_yaml_section('riac_controller', {'plant.numerator': (1.0e9,), 'sample_rate': 1024.0})
    assert '1024.0' in text
    path = _write(tmp_path, 'out.yaml', text)
    values = validated(load_parameter_files([path]), SCHEMA)
    assert values['plant.numerator'] == (1.0e9,)


def test_bundled_files_load_and_validate_for_every_node() -> None:
    files = bundled_parameter_files()
    assert {p.name for p in files} >= {'setup_a.yaml', 'setup_b.yaml'}
    for path in files:
        load_parameter_files([path])


def test_exponents_without_sign_are_doubles_as_in_ros(tmp_path: Path) -> None:
    # ROS 2's YAML parser reads 1.0e9 and 1e9 as doubles; PyYAML alone would read strings.
    text = 'riac_controller:\n  ros__parameters:\n    plant: {numerator: [1.0e9, 1e9, 2.5E-3]}\n'
    path = _write(tmp_path, 'e.yaml', text)
    assert validated(load_parameter_files([path]), SCHEMA)['plant.numerator'] == (1.0e9, 1.0e9, 2.5e-3)


def overlay_case(tmp_path: Path) -> ParameterSet:
    """A user's file: a wildcard, a recorder section for any namespace, and one for /rig1 only."""
    path = tmp_path / 'user.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    timing:\n      mode: lockstep\n'
        '/**/recorder:\n  ros__parameters:\n    timing:\n      mode: composed\n    bag:\n      path: mine\n'
        '/rig1/recorder:\n  ros__parameters:\n    bag:\n      path: rig1s\n'
    )
    return load_parameter_files([str(path)])


@pytest.mark.parametrize('namespace', ['/', '/rig1', '/lab/rig2'])
def test_an_overlay_wins_for_its_node_in_any_namespace_and_survives_the_dump(tmp_path: Path, namespace: str) -> None:
    """What riac run lays over the files (the bag path) wins over every section addressing the node, wherever."""
    run_set = overlay(overlay_case(tmp_path), 'recorder', {'bag.path': 'run'}, 'riac run')
    assert node_values(run_set, 'recorder', namespace)['bag.path'] == Sourced('run', 'riac run')
    dumped = tmp_path / 'dumped.yaml'
    dumped.write_text(dump_parameter_set(run_set))
    again = load_parameter_files([str(dumped)])
    for node in ('recorder', 'actuator'):
        assert {k: v.value for k, v in node_values(again, node, namespace).items()} == {
            k: v.value for k, v in node_values(run_set, node, namespace).items()
        }


def test_a_wildcard_overlay_wins_over_node_sections_and_keeps_the_rest(tmp_path: Path) -> None:
    """``--mode`` is for every node: it beats a node's own section; that section's other keys stay."""
    run_set = overlay(overlay_case(tmp_path), WILDCARD, {'timing.mode': 'realtime'}, 'command line')
    for namespace in ('/', '/rig1'):
        values = node_values(run_set, 'recorder', namespace)
        assert values['timing.mode'].value == 'realtime'
        assert values['bag.path'].value == ('rig1s' if namespace == '/rig1' else 'mine')


def test_the_dump_keeps_the_files_order_of_sections(tmp_path: Path) -> None:
    """rcl applies a file's sections in order (a later one wins): the dump must not reorder them."""
    text = dump_parameter_set(overlay_case(tmp_path))
    assert text.index('/**:') < text.index('/**/recorder:') < text.index('/rig1/recorder:')


def test_each_element_of_a_string_array_with_choices_is_checked() -> None:
    """A misspelt topic in the recorder's bag.expect is refused by name, not a KeyError at start-up."""
    expect = Param('bag.expect', 'string_array', (), 'topics', choices=('desired', 'command'), min_length=0)
    assert expect.coerce(['command'], node='recorder', source='mine.yaml') == ('command',)
    with pytest.raises(ParameterError, match=r'mine\.yaml: recorder\.bag\.expect = .*not one of them: desird'):
        expect.coerce(['desired', 'desird'], node='recorder', source='mine.yaml')


def test_a_file_read_again_is_the_same_and_a_changed_file_is_read_anew(tmp_path: Path) -> None:
    path = tmp_path / 'p.yaml'
    path.write_text('actuator:\n  ros__parameters:\n    limits: {stroke: 0.1}\n')
    first = load_parameter_files([path])
    first['actuator']['limits.stroke'] = Sourced(9.0, 'mutated')  # a caller's change stays its own
    assert load_parameter_files([path])['actuator']['limits.stroke'].value == 0.1
    path.write_text('actuator:\n  ros__parameters:\n    limits: {stroke: 0.2}\n')  # same size, new content
    assert load_parameter_files([path])['actuator']['limits.stroke'].value == 0.2
    path.write_bytes(b'actuator: \xe9\n')  # a bad file is refused each time it is read, never kept
    for _ in range(2):
        with pytest.raises(ParameterError, match='UTF-8'):
            load_parameter_files([path])


def test_a_yaml_syntax_error_is_one_line_with_its_line_and_column(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    seed: [1,\n')
    with pytest.raises(ParameterError) as caught:
        load_parameter_files([bad])
    message = str(caught.value)
    assert message.startswith(f'{bad}: line 4, column 1 (')
    assert message.endswith('expected valid YAML')
    assert '\n' not in message
    assert '-.-' not in message


def test_a_key_given_twice_is_refused_naming_both_lines(tmp_path: Path) -> None:
    twice = tmp_path / 'twice.yaml'
    twice.write_text('/**:\n  ros__parameters:\n    seed: 1\n    sample_rate: 1024.0\n    seed: 2\n')
    with pytest.raises(
        ParameterError, match=r"twice\.yaml: line 5, column 5 \(key 'seed' given twice \(first on line 3\)\)"
    ):
        load_parameter_files([twice])


@pytest.mark.parametrize('seed', [2**63, -(2**63) - 1, 10**20])
def test_an_integer_past_the_ros_int64_range_is_refused_naming_its_file(tmp_path: Path, seed: int) -> None:
    big = tmp_path / 'big.yaml'
    big.write_text(f'/**:\n  ros__parameters:\n    seed: {seed}\n')
    schema = Schema('numerical_substructure', (Param('seed', 'integer', 0, 'seed'),))
    with pytest.raises(
        ParameterError, match=rf'big\.yaml: numerical_substructure\.seed = {seed} \(past the 64-bit range'
    ):
        validated(load_parameter_files([big]), schema)
