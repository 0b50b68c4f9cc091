"""The offline RTHS engine: the four cores closed in one plain Python loop, no ROS.

The loop is the paper's section 2.1, step by step (``t_i = i / sample_rate``):

1. the numerical substructure computes the displacement x_d[i] the specimen must see
   (explicitly, from the state committed with the force of step i-1);
2. the controller turns x_d[i] and the last measurement x_m[i-1] into the command x_c[i],
   which passes the actuator's interlocks (stroke, velocity, acceleration, force);
3. the actuator moves the piston (the specimen's force of step i-1 acting back on it); the
   LVDT reads x_m[i], the damper resists with F[i] and the load cell reads F_E[i];
4. the substructure commits step i with F_E[i].

Steps 2 and 3 are one :class:`~riac_ros.run.actuator_loop.ActuatorLoop` step, the step order that
tuning and the studies run too.  The loop itself is compiled (:mod:`riac_ros.run.offline_kernel`):
it calls the kernels that the objects' own ``step`` methods call, in that order, without Python
between them, and gives what stepping the objects gives, bit for bit (``tests/test_offline_kernel.py``).

The ROS nodes wrap the very same objects and call them in the same order, so a lockstep ROS run
of the same parameters gives the same numbers.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from actuator_sim.interlocks import TRIP_CODES, interlock_from_parameters
from actuator_sim.mr_damper import MRDamperConfig, make_specimen
from actuator_sim.rig import SimulatedRig
from numerical_substructure.complete_reference import complete_reference
from numerical_substructure.integrators import Response, make_integrator
from numerical_substructure.substructure_config import SubstructureConfig
from riac_msgs_py.parameters import ParameterSet
from riac_ros.control.config import ControllerConfig
from riac_ros.control.controller import make_controller
from riac_ros.run.actuator_loop import ActuatorLoop
from riac_ros.run.offline_kernel import closed_loop, controller_arguments
from riac_ros.run.summary import RunHistory

FloatArray = NDArray[np.float64]


def run_offline(
    parameter_set: ParameterSet,
    *,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 8192,
) -> RunHistory:
    """One RTHS with the cores alone.

    Parameters
    ----------
    parameter_set : ParameterSet
        The merged parameter files (and command-line overlays).
    progress : callable, optional
        Called as ``progress(step, steps)`` every ``progress_every`` steps.
    """
    structure_config = SubstructureConfig.from_parameters(parameter_set)
    rig = SimulatedRig.from_parameters(parameter_set)
    loop = ActuatorLoop(
        make_controller(ControllerConfig.from_parameters(parameter_set)), interlock_from_parameters(parameter_set), rig
    )
    integrator = make_integrator(structure_config)
    a_g = structure_config.ground_motion().acceleration
    steps = a_g.shape[0]
    dofs = structure_config.dofs

    x_d = np.empty(steps)
    x_c = np.empty(steps)
    x_m = np.empty(steps)
    x_piston = np.empty(steps)
    v_piston = np.empty(steps)
    f_e = np.empty(steps)
    f_true = np.empty(steps)
    floors = np.empty((steps, dofs))
    saturated = np.empty(steps, dtype=bool)

    integrator.reset()
    kind, linear, ats = controller_arguments(loop.controller)
    actuator_arrays, specimen, load_cell, force = rig.arrays
    voltage = rig.damper.voltage if rig.damper is not None else 0.0
    noise = (rig.actuator.noise.take(steps), rig.load_cell.noise.take(steps))
    feedback = np.zeros(2)  # x_m[i-1], f_e[i-1]: zero before the first step
    records = (x_d, x_c, x_m, x_piston, v_piston, f_e, f_true, floors, saturated)
    fault = ''
    started = time.perf_counter()
    for start in range(0, steps, progress_every):
        reached, trip, value = closed_loop(
            start,
            min(start + progress_every, steps),
            a_g,
            integrator.arrays,
            integrator.floor_maps,
            kind,
            linear,
            ats,
            loop.interlock.arrays,
            actuator_arrays,
            specimen,
            voltage,
            load_cell,
            force,
            noise,
            feedback,
            records,
        )
        if trip:
            loop.interlock.trip_on(TRIP_CODES[trip], value)
            fault = f'{loop.fault_cause()} (step {reached})'
            steps = reached
            break
        if progress is not None and reached % progress_every == 0:
            progress(reached, steps)
    wall = time.perf_counter() - started
    return RunHistory(
        sample_rate=structure_config.sample_rate,
        ground_acceleration=np.asarray(a_g[:steps], dtype=float),
        x_d=x_d[:steps],
        x_c=x_c[:steps],
        x_m=x_m[:steps],
        x_piston=x_piston[:steps],
        v_piston=v_piston[:steps],
        f_e=f_e[:steps],
        f_true=f_true[:steps],
        floors=floors[:steps],
        saturated=saturated[:steps],
        saturation_counts=loop.saturation_counts,
        interlock=loop.interlock.counters(),
        fault=fault or None,
        controller_limited_steps=loop.controller_limited_steps,
        timing={'wall_s': wall, 'real_time_factor': steps / structure_config.sample_rate / wall if wall else 0.0},
    )


def complete_reference_response(parameter_set: ParameterSet) -> Response:
    """The all-numerical "complete" twin of the run, whole: floors, specimen motion and force.

    The same frame, record and integrator, with the run's specimen model (``mr_damper.specimen``:
    the MR damper or the linear one) inside the numerical model and an ideal actuator (the specimen
    sees x_d exactly, without delay, noise or limits), and its force taken relative to its rest force,
    as the tared load cell reports it. The
    difference from the hybrid run is what the actuator loop gets wrong.

    Parameters
    ----------
    parameter_set : ParameterSet
        The run's parameters.
    """
    structure_config = SubstructureConfig.from_parameters(parameter_set)
    damper = make_specimen(MRDamperConfig.from_parameters(parameter_set))
    damper.reset()
    rest_force = damper.rest_force

    def specimen(x: float, v: float) -> float:
        return damper.step(x, v) - rest_force

    return complete_reference(
        structure_config.frame,
        structure_config.ground_motion().acceleration,
        structure_config.sample_rate,
        specimen,
        kind=structure_config.integrator,
    )


def run_complete_reference(parameter_set: ParameterSet, steps: int | None = None) -> FloatArray:
    """Floor displacements of the complete twin of the run (:func:`complete_reference_response`).

    Parameters
    ----------
    parameter_set : ParameterSet
        The run's parameters.
    steps : int, optional
        Keep the first ``steps`` rows (a run that stopped early).
    """
    return np.asarray(complete_reference_response(parameter_set).x[:steps])
