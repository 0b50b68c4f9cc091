"""Tests of actuator_sim.rig: the simulated rig and its control-structure interaction."""

from __future__ import annotations

import numpy as np
import pytest
from actuator_setups import setup_parameters

from actuator_sim.actuator import ACTUATOR_SCHEMA, ActuatorConfig, ServoHydraulicActuator
from actuator_sim.identification import band_limited_white_noise, frf_h1, response_errors, sampling_correction
from actuator_sim.mr_damper import MR_DAMPER_SCHEMA, LinearSpecimen, LoadCell, MRDamperConfig
from actuator_sim.rig import Rig, SimulatedRig, run_sequence
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import Sourced, node_values

FS = 1024.0


def command(seconds: float = 4.0) -> np.ndarray:
    t = np.arange(round(seconds * FS)) / FS
    return 0.004 * np.sin(2 * np.pi * 1.5 * t) * np.minimum(t, 1.0) + 0.001 * np.sin(2 * np.pi * 9.0 * t)


def test_rig_satisfies_protocol_and_repeats():
    rig: Rig = SimulatedRig.from_parameters(setup_parameters('setup_a'))
    x_m, f_e = run_sequence(rig, command())
    again = run_sequence(rig, command())
    np.testing.assert_array_equal(x_m, again[0])
    np.testing.assert_array_equal(f_e, again[1])
    assert len(x_m) == len(command())
    assert 0.003 < np.max(np.abs(x_m)) < 0.0055  # 4 mm at 1.5 Hz (|G| ~0.9) + 1 mm at 9 Hz (|G| ~0.3), Eq. 33


def test_damper_off_reads_load_cell_noise_only():
    parameters = setup_parameters('setup_a')
    rig = SimulatedRig.from_parameters(parameters, damper=False)
    _, f_e = run_sequence(rig, command(1.0))
    assert rig.damper is None
    assert np.max(np.abs(f_e)) < 20.0  # 2 N noise, 4.9 N counts (setup A load cell)
    alone = ServoHydraulicActuator(ActuatorConfig.from_parameters(parameters))
    x_alone = [alone.step(c, 0.0) for c in command(1.0)]
    np.testing.assert_array_equal(run_sequence(rig, command(1.0))[0], x_alone)


def test_damper_force_is_measured_and_tared():
    rig = SimulatedRig.from_parameters(setup_parameters('setup_b'))
    _, f_e = run_sequence(rig, command())
    assert rig.load_cell.zero == pytest.approx(-71.5)  # -k1 x0, NUMBERS.md
    assert abs(f_e[0]) < 10.0
    assert np.max(np.abs(f_e)) > 100.0
    assert rig.last_force_true != 0.0


def test_run_starts_at_rest_under_the_preload():
    # The accumulator's -71.5 N acts from the start: the actuator starts in equilibrium with it.
    # The damper starts at rest at zero, 0.4 um from the piston's equilibrium offset: the start
    # lets the piston settle by under one count of setup B's 18-bit LVDT over +-0.05 m (0.38 um).
    rig = SimulatedRig.from_parameters(setup_parameters('setup_b'))
    rig.reset()
    start = rig.actuator.x_piston
    for _ in range(2048):
        rig.step(0.0)
        assert abs(rig.actuator.x_piston - start) < 0.38e-6  # (10 um of ringing when started at x = 0)
    assert abs(start) < 1e-6


def test_csi_changes_the_response_setup_b():
    # Setup B: the damper's force on the small actuator changes its motion (paper section 4.2).
    parameters = setup_parameters('setup_b')
    off = SimulatedRig.from_parameters(parameters, damper=False)
    on = SimulatedRig.from_parameters(parameters, damper=True)
    assert on.damper is not None
    on.damper.voltage = 2.25
    x_off, _ = run_sequence(off, command())
    x_on, _ = run_sequence(on, command())
    assert np.max(np.abs(x_on - x_off)) > 0.02 * np.max(np.abs(x_off))
    assert np.all(np.isfinite(x_on))


@pytest.mark.parametrize('damping', [5.0e3, 2.0e4])
def test_csi_matches_linear_specimen_closed_form(damping):
    # Setup B's piston (37.6 kg) with a linear dashpot: the rig's FRF equals N / (D + N_f c s) of
    # PlantModel.with_linear_specimen (Dyke et al. 1995) within the one-sample coupling lag.
    values = ACTUATOR_SCHEMA.defaults()
    parameters = setup_parameters('setup_b')
    values.update({key: sourced.value for key, sourced in node_values(parameters, 'actuator').items() if key in values})
    values = ACTUATOR_SCHEMA.validate({k: Sourced(v, 'test') for k, v in values.items()})
    values.update({'noise.white_std': 0.0, 'lvdt.bits': 52, 'limits.velocity': 10.0})
    actuator_config = ActuatorConfig.from_values(values)
    damper_values = MR_DAMPER_SCHEMA.defaults()
    damper_values.update({'specimen': 'linear', 'linear.damping': damping})  # a dashpot, f = c x'
    damper_config = MRDamperConfig.from_values(damper_values)
    rig = SimulatedRig(ServoHydraulicActuator(actuator_config), LinearSpecimen(damper_config), LoadCell(damper_config))
    x_c = band_limited_white_noise(65536, FS, 60.0, 1e-3, np.random.default_rng(0))
    x_m, _ = run_sequence(rig, x_c)
    f, response, _ = frf_h1(x_c, x_m, FS, 4096)
    numerator, denominator = actuator_config.plant.with_linear_specimen(0.0, damping, 0.0)
    s = 2j * np.pi * f
    magnitude, phase = response_errors(
        response * sampling_correction(f, FS), np.polyval(numerator, s) / np.polyval(denominator, s), f, 30.0
    )
    assert magnitude < 0.04
    assert phase < 1.5


def test_passive_on_coupling_is_stable():
    # The stiff pre-yield damper (alpha A = 5e7 N/m at 2.25 V) on setup B's light piston, fast motion.
    rig = SimulatedRig.from_parameters(setup_parameters('setup_b'))
    assert rig.damper is not None
    rig.damper.voltage = 2.25
    t = np.arange(8192) / FS
    x_m, f_e = run_sequence(rig, 0.01 * np.sin(2 * np.pi * 4.0 * t) * np.minimum(t, 1.0))
    assert np.all(np.isfinite(x_m))
    assert np.max(np.abs(x_m)) < 0.012
    assert np.max(np.abs(f_e)) < 3.0e3


def test_sample_rate_mismatch_names_the_key():
    parameters = setup_parameters('setup_a')
    parameters = {
        **parameters,
        'mr_damper': {**parameters.get('mr_damper', {}), 'sample_rate': Sourced(2048.0, 'x.yaml')},
    }
    with pytest.raises(ParameterError) as error:
        SimulatedRig.from_parameters(parameters)
    assert error.value.key == 'sample_rate'
