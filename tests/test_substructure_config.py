"""The numerical_substructure schema: defaults, YAML forms of the frame, the record, and every refusal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from numerical_substructure.ground_motion import load_record
from numerical_substructure.structure import Frame, shear_stiffness
from numerical_substructure.substructure_config import SUBSTRUCTURE_SCHEMA, SubstructureConfig
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import WILDCARD, bundled_parameter_file, load_parameter_files, section_matches

STAND_IN_K = shear_stiffness([49.0e4, 73.2e4, 100e4])


def _refused(values: dict[str, Any], key: str) -> ParameterError:
    with pytest.raises(ParameterError) as info:
        SubstructureConfig.from_values(values)
    assert info.value.key == key
    assert f'numerical_substructure.{key}' in str(info.value)
    return info.value


def test_defaults_are_the_stand_in() -> None:
    config = SubstructureConfig.from_values({})
    assert SUBSTRUCTURE_SCHEMA.node == 'numerical_substructure'
    assert (config.sample_rate, config.integrator, config.record, config.scale) == (1024.0, 'cr', 'elcentro', 0.5)
    assert (config.duration, config.pad, config.dofs, config.dt) == (0.0, 0.0, 3, 1 / 1024)
    np.testing.assert_array_equal(config.frame.M, np.diag([419.0, 364.0, 319.0]))
    np.testing.assert_array_equal(config.frame.K, STAND_IN_K)
    np.testing.assert_array_equal(config.frame.damper_direction, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(config.frame.modes().damping_ratios, 0.002)


def test_yaml_file_with_shared_sample_rate(tmp_path: Path) -> None:
    path = tmp_path / 'lab.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    sample_rate: 2048.0\n    seed: 3\n'
        'numerical_substructure:\n  ros__parameters:\n    integrator: newmark\n    check:\n'
        '      frequencies: [2.89, 8.69]\n      tolerance: 0.005\n'
    )
    config = SubstructureConfig.from_parameters(load_parameter_files([path]))
    assert (config.sample_rate, config.integrator) == (2048.0, 'newmark')
    assert config.check_frequencies == (2.89, 8.69)


@pytest.mark.parametrize('setup', ['setup_a', 'setup_b'])
def test_bundled_setups_have_the_frame(setup: str) -> None:
    # Setup A and B use the same frame (NUMBERS.md): modes 1 and 2 at 2.89 and 8.69 Hz.
    parameter_set = load_parameter_files([bundled_parameter_file(setup)])
    assert any(section != WILDCARD and section_matches(section, '/numerical_substructure') for section in parameter_set)
    config = SubstructureConfig.from_parameters(parameter_set)
    np.testing.assert_allclose(config.frame.modes().frequencies[:2], [2.89, 8.69], rtol=5e-3)


def test_full_matrix_forms_equal_the_shear_form() -> None:
    M = np.diag([419.0, 364.0, 319.0])
    shear = SubstructureConfig.from_values({'damping.form': 'rayleigh', 'damping.ratios': [0.02, 0.03]}).frame
    full = SubstructureConfig.from_values(
        {
            'mass': M.ravel().tolist(),
            'stiffness.form': 'matrix',
            'stiffness.matrix': STAND_IN_K.ravel().tolist(),
            'damping.form': 'matrix',
            'damping.matrix': shear.C.ravel().tolist(),
        }
    ).frame
    for name in ('M', 'C', 'K'):
        np.testing.assert_allclose(getattr(full, name), getattr(shear, name), rtol=1e-12)
    ratios = shear.modes().damping_ratios
    assert ratios[0] == pytest.approx(0.02)
    assert ratios[2] == pytest.approx(0.03)


def test_per_mode_ratios_and_rayleigh_frequencies() -> None:
    modal = SubstructureConfig.from_values({'damping.ratios': [0.01, 0.02, 0.05]}).frame
    np.testing.assert_allclose(modal.modes().damping_ratios, [0.01, 0.02, 0.05], rtol=1e-9)
    rayleigh = SubstructureConfig.from_values(
        {'damping.form': 'rayleigh', 'damping.ratios': [0.05], 'damping.rayleigh_frequencies': [2.89, 8.69]}
    ).frame
    np.testing.assert_allclose(rayleigh.modes().damping_ratios[:2], 0.05, rtol=1e-3)


def test_ground_motion_of_the_config() -> None:
    config = SubstructureConfig.from_values({'duration': 10.0, 'pad': 2.0, 'scale': 0.3})
    motion = config.ground_motion()
    assert len(motion) == 12 * 1024
    np.testing.assert_array_equal(motion.acceleration[10 * 1024 :], 0.0)
    whole = load_record('elcentro').resampled(1024.0)
    np.testing.assert_allclose(motion.acceleration[:10240], 0.3 * whole.acceleration[:10240])
    assert len(SubstructureConfig.from_values({}).ground_motion()) == 40960  # 40 s at 1024 Hz


def test_record_from_a_file(tmp_path: Path) -> None:
    path = tmp_path / 'quake.csv'
    path.write_text('0.0,0.0\n0.5,1.0\n1.0,0.0\n')
    motion = SubstructureConfig.from_values({'record': str(path), 'scale': 1.0, 'sample_rate': 4.0}).ground_motion()
    np.testing.assert_allclose(motion.acceleration, [0.0, 0.5, 1.0, 0.5, 0.0, 0.0])


def test_unreadable_record_names_the_key(tmp_path: Path) -> None:
    path = tmp_path / 'broken.AT2'
    path.write_text('not a record\n')
    config = SubstructureConfig.from_values({'record': str(path)})
    with pytest.raises(ParameterError, match=r'numerical_substructure\.record') as info:
        config.ground_motion()
    assert 'NPTS' in str(info.value)


def test_foreign_keys_are_left_out() -> None:
    # A node's own extra parameters (validated by the node) pass through from_values.
    assert SubstructureConfig.from_values({'clock.publish': True}).integrator == 'cr'


@pytest.mark.parametrize(
    ('values', 'key', 'text'),
    [
        ({'mass': [419.0, 364.0]}, 'mass', '2 values for 3 floors'),
        ({'mass': [419.0, -1.0, 319.0]}, 'mass', 'positive definite'),
        ({'stiffness.storeys': []}, 'stiffness.storeys', 'empty'),
        ({'stiffness.storeys': [0.0, 73.2e4, 100e4]}, 'stiffness.storeys', 'positive definite'),
        ({'stiffness.form': 'matrix', 'stiffness.matrix': [1.0] * 5}, 'stiffness.matrix', 'n*n'),
        (
            {
                'stiffness.form': 'matrix',
                'stiffness.matrix': [2.0, 1.0, 0.0, 2.0],
                'mass': [1.0, 1.0],
                'damper.direction': [1.0, 0.0],
                'influence': [1.0, 1.0],
            },
            'stiffness.matrix',
            'not symmetric',
        ),
        ({'stiffness.form': 'matrix', 'stiffness.matrix': []}, 'stiffness.matrix', 'n*n'),
        ({'damping.form': 'matrix', 'damping.matrix': [1.0] * 4}, 'damping.matrix', '4 values for 3 floors'),
        ({'damping.form': 'matrix', 'damping.matrix': [0, 1, 0, 0, 0, 0, 0, 0, 0]}, 'damping.matrix', 'symmetric'),
        ({'damping.form': 'matrix', 'damping.matrix': [1e6, 0, 0, 0, 0, 0, 0, 0, 0]}, 'damping.matrix', 'over-damps'),
        ({'damping.ratios': [0.01, 0.02]}, 'damping.ratios', '2 ratios'),
        ({'damping.ratios': [1.5]}, 'damping.ratios', '0.99'),
        ({'damping.form': 'rayleigh', 'damping.ratios': [0.1, 0.2, 0.3]}, 'damping.ratios', '1 or 2'),
        ({'damping.form': 'rayleigh', 'damping.rayleigh_frequencies': [3.0]}, 'damping.rayleigh_frequencies', 'two'),
        ({'damper.direction': [1.0, 0.0]}, 'damper.direction', '3 values'),
        ({'damper.direction': [0.0, 0.0, 0.0]}, 'damper.direction', 'all zeros'),
        ({'influence': [1.0]}, 'influence', '3 values'),
        ({'check.frequencies': [3.0]}, 'check.frequencies', 'mode 1 of the frame is 2.89 Hz'),
        ({'check.frequencies': [1.0, 2.0, 3.0, 4.0]}, 'check.frequencies', 'at most 3'),
        ({'integrator': 'euler'}, 'integrator', 'cr, newmark, zoh'),
        ({'record': 'northridge'}, 'record', 'no such record'),
        ({'scale': 0.0}, 'scale', '>= 1e-09'),
        ({'sample_rate': 0.0}, 'sample_rate', '>= 1'),
    ],
)
def test_refusals_name_the_key(values: dict[str, Any], key: str, text: str) -> None:
    assert text in str(_refused(values, key))


def test_refusal_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text('numerical_substructure:\n  ros__parameters:\n    mass: [419.0, 364.0]\n')
    with pytest.raises(ParameterError) as info:
        SubstructureConfig.from_parameters(load_parameter_files([path]))
    assert info.value.source == str(path)
    assert str(info.value).startswith(f'{path}: numerical_substructure.mass')


def test_config_frame_is_a_frame() -> None:
    assert isinstance(SubstructureConfig.from_values({}).frame, Frame)
