"""The compiled offline loop gives, bit for bit, what stepping the cores' objects one by one gives.

:func:`riac_ros.run.engine.run_offline` runs :func:`riac_ros.run.offline_kernel.closed_loop`; here
the same parameters drive the objects themselves: the integrator's ``trial``/``commit`` around
:class:`~riac_ros.run.actuator_loop.ActuatorLoop`'s ``step`` (controller, interlock, rig), the
order the ROS nodes keep across topics.  Every history must agree to the last digit, for each
controller kind, both specimens, sub-steps and a transport delay, and a run an interlock stops.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from actuator_sim.interlocks import interlock_from_parameters
from actuator_sim.rig import SimulatedRig
from numerical_substructure.integrators import make_integrator
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.parameters import ParameterSet, load_parameter_files, overlay
from riac_ros.control.config import ControllerConfig
from riac_ros.control.controller import make_controller
from riac_ros.run.actuator_loop import ActuatorLoop
from riac_ros.run.engine import run_offline
from riac_ros.run.summary import RunHistory

FIELDS = ('x_d', 'x_c', 'x_m', 'x_piston', 'v_piston', 'f_e', 'f_true', 'floors', 'saturated')


def stepped(parameter_set: ParameterSet) -> tuple[dict[str, np.ndarray], str]:
    """The run's histories from the objects' own step methods, and its fault ('' without)."""
    structure = SubstructureConfig.from_parameters(parameter_set)
    rig = SimulatedRig.from_parameters(parameter_set)
    loop = ActuatorLoop(
        make_controller(ControllerConfig.from_parameters(parameter_set)), interlock_from_parameters(parameter_set), rig
    )
    integrator = make_integrator(structure)
    integrator.reset()
    rows: dict[str, list[Any]] = {name: [] for name in FIELDS}
    fault = ''
    for i, a_g in enumerate(structure.ground_motion().acceleration.tolist()):
        desired = integrator.trial(a_g)
        measured, force = loop.step(desired)
        if loop.tripped is not None:
            fault = f'{loop.fault_cause()} (step {i})'
            break
        integrator.commit(force)
        actuator = rig.actuator
        for name, value in zip(
            FIELDS,
            (desired, loop.x_c, measured, actuator.x_piston, actuator.v_piston, force, rig.last_force_true,
             integrator.x, actuator.saturated),
            strict=True,
        ):  # fmt: skip
            rows[name].append(value)
    return {name: np.array(values) for name, values in rows.items()}, fault


def parameters(files: list[str], seconds: float, **sections: dict[str, Any]) -> ParameterSet:
    parameter_set = overlay(load_parameter_files(files), 'numerical_substructure', {'duration': seconds}, 'test')
    for node, values in sections.items():
        parameter_set = overlay(parameter_set, node, values, 'test')
    return parameter_set


CASES = {
    'setup_a riac': (['setup_a'], {}),
    'setup_a riac, time-varying Kalman gain': (['setup_a'], {'riac_controller': {'lqe.time_varying': True}}),
    'setup_b ats': (['setup_b'], {'riac_controller': {'compensator': 'ats'}}),
    'setup_b model_based': (['setup_b'], {'riac_controller': {'compensator': 'model_based'}}),
    'setup_b inverse_compensation': (['setup_b'], {'riac_controller': {'compensator': 'inverse_compensation'}}),
    'benchmark, linear specimen': (['benchmark'], {}),
    'sub-steps and a transport delay': (
        ['setup_b'],
        {'actuator': {'substeps': 3, 'transport_delay_steps': 2}, 'mr_damper': {'substeps': 2}},
    ),
    'an interlock stops the run': (
        ['setup_a'],
        {'actuator': {'interlock.velocity.limit': 0.004, 'interlock.velocity.action': 'fault',
                      'interlock.safe.rate': 0.002}},
    ),
}  # fmt: skip


@pytest.mark.parametrize('case', sorted(CASES))
def test_the_compiled_loop_equals_the_objects_stepped_one_by_one(case: str) -> None:
    files, sections = CASES[case]
    parameter_set = parameters(files, 6.0, **sections)
    history: RunHistory = run_offline(parameter_set)
    expected, fault = stepped(parameter_set)
    assert (history.fault or '') == fault
    assert history.steps == len(expected['x_d']) > 0
    for name in FIELDS:
        assert np.array_equal(getattr(history, name), expected[name]), name
    if case == 'an interlock stops the run':
        assert 'velocity' in fault


def test_every_kernel_keeps_the_gil() -> None:
    # Releasing it for a microsecond's call hands it to any waiting thread (a bag writer, the pacer)
    # at every step: see riac_msgs_py.compiled.
    import importlib

    from numba.core.registry import CPUDispatcher

    modules = [
        'riac_msgs_py.compiled',
        'actuator_sim.actuator',
        'actuator_sim.mr_damper',
        'actuator_sim.noise',
        'actuator_sim.interlocks',
        'actuator_sim.rig',
        'riac_ros.control.controller',
        'riac_ros.control.ats',
        'numerical_substructure.integrators',
        'riac_ros.run.offline_kernel',
    ]
    kernels = {
        f'{name}.{attribute}': value
        for name in modules
        for attribute, value in vars(importlib.import_module(name)).items()
        if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name
    }
    assert len(kernels) >= 10
    assert [name for name, kernel in kernels.items() if kernel.targetoptions.get('nogil')] == []
