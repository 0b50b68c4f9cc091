"""The RTHS benchmark setup (params/benchmark.yaml): it loads for every node, and RIAC tracks it.

The sample PI-P controller of the benchmark (Silva et al. 2020) tracks its nominal case with
J2 of about 10.4 %; RIAC must do well below it, on the nominal plant and on plants drawn from
the benchmark's uncertainty (actuator_sim.transfer_system.draw_plant).
"""

from __future__ import annotations

import numpy as np
import pytest

from actuator_sim.actuator import ACTUATOR_SCHEMA, ActuatorConfig, PlantForm
from actuator_sim.identification import IDENTIFICATION_SCHEMA, IdentificationConfig, identify, response_errors
from actuator_sim.mr_damper import MR_DAMPER_SCHEMA, MRDamperConfig, SpecimenKind
from actuator_sim.rig import SimulatedRig
from actuator_sim.transfer_system import draw_plant
from numerical_substructure.error_indices import benchmark_indices
from numerical_substructure.substructure_config import SUBSTRUCTURE_SCHEMA
from riac_msgs_py.parameters import ParameterSet, load_parameter_files, overlay, validated
from riac_msgs_py.status import PACING_NODE, NodeName
from riac_ros.control.config import CONTROLLER_SCHEMA, ControllerConfig
from riac_ros.run.engine import run_offline
from riac_ros.studies.tuning import TUNING_SCHEMA

#: Seconds of 0.4 x El Centro run (its strong motion; the full record is 40 s).
DURATION = 5.0


def benchmark() -> ParameterSet:
    return load_parameter_files(['benchmark'])


def test_benchmark_validates_for_every_node():
    parameters = benchmark()
    for schema in (
        SUBSTRUCTURE_SCHEMA,
        CONTROLLER_SCHEMA,
        ACTUATOR_SCHEMA,
        MR_DAMPER_SCHEMA,
        IDENTIFICATION_SCHEMA,
        TUNING_SCHEMA,
    ):
        validated(parameters, schema)
    actuator = ActuatorConfig.from_parameters(parameters)
    assert actuator.plant_form is PlantForm.TRANSFER_SYSTEM
    assert not actuator.csi_enabled
    assert actuator.sample_rate == 4096.0
    # the controller's model is the actuator's nominal plant (benchmark.yaml expands it)
    controller = ControllerConfig.from_parameters(parameters)
    np.testing.assert_allclose(controller.plant_numerator, actuator.command_path[0], rtol=1e-12)
    np.testing.assert_allclose(controller.plant_denominator, actuator.command_path[1], rtol=1e-12)
    assert MRDamperConfig.from_parameters(parameters).specimen is SpecimenKind.LINEAR
    # the fifth-order plant's resonance: 67 Hz, zeta about 0.02 (issue #12)
    poles = np.roots(actuator.command_path[1])
    resonance = poles[np.argmax(np.abs(poles.imag))]
    assert abs(resonance) / (2 * np.pi) == pytest.approx(67.2, abs=0.1)
    assert -resonance.real / abs(resonance) == pytest.approx(0.019, abs=0.001)


def tracking_j2(parameters: ParameterSet) -> float:
    """The benchmark's J2 (100 std(x_m - x_d) / std(x_d), %) of an offline run of DURATION seconds."""
    parameters = overlay(parameters, PACING_NODE, {'duration': DURATION}, 'test')
    history = run_offline(parameters)
    assert history.fault is None
    return benchmark_indices(history.x_d, history.x_m, history.sample_rate)['J2']


def test_riac_tracks_the_nominal_benchmark():
    assert tracking_j2(benchmark()) < 5.0


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_riac_tracks_plants_drawn_from_the_uncertainty(seed):
    # The actuator runs a drawn plant; the controller keeps its nominal model.
    parameters = benchmark()
    drawn = draw_plant(ActuatorConfig.from_parameters(parameters), seed)
    parameters = overlay(parameters, NodeName.ACTUATOR, drawn, 'test')
    plant = ActuatorConfig.from_parameters(parameters).command_path
    assert plant[1] != ControllerConfig.from_parameters(parameters).plant_denominator
    assert tracking_j2(parameters) < 5.0


def test_the_bundled_identification_finds_the_fifth_order_plant_within_the_limits():
    # benchmark.yaml's own identification section: BLWN to 100 Hz (past the 67 Hz mode), a fifth-order
    # fit, the probe's limit_fraction; judged against the transfer system the simulator runs.
    parameters = benchmark()
    config = IdentificationConfig.from_parameters(parameters)
    assert (config.bandwidth, config.denominator_order) == (100.0, 5)
    rig = SimulatedRig.from_parameters(parameters, damper=config.damper)
    result = identify(rig, config)
    assert result.saturated_steps == 0
    assert max(result.peak_fractions.values()) <= config.limit_fraction
    assert result.residual_peaks() == []
    magnitude, phase = response_errors(
        result.fit.frequency_response(result.frequency),
        rig.actuator.config.plant.frequency_response(result.frequency),
        result.frequency,
        30.0,
    )
    assert magnitude < 0.01
    assert phase < 1.0
    poles = np.roots(result.fit.denominator)
    assert abs(poles[np.argmax(np.abs(poles.imag))]) / (2 * np.pi) == pytest.approx(67.2, abs=0.5)
