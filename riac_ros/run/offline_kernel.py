"""The offline engine's loop, compiled: the four cores' kernels closed over a range of steps.

:func:`closed_loop` runs steps ``start .. stop - 1`` of :mod:`riac_ros.run.engine`'s loop (its module
docstring gives the order) on the arrays of the cores, each step calling the very kernels that
the cores' own ``step`` methods call (:mod:`riac_msgs_py.compiled`), in the order of
:class:`~riac_ros.run.actuator_loop.ActuatorLoop`; so it gives, bit for bit, what stepping the
objects one by one gives (``tests/test_offline_kernel.py`` checks that), without Python between the kernels.

It stops at the step whose command trips the interlock, before the rig moves, and says which trip
and why: the caller trips the interlock object (:data:`actuator_sim.interlocks.TRIP_CODES`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from actuator_sim.actuator import PISTON_V, PISTON_X, SATURATED
from actuator_sim.interlocks import interlock_filter
from actuator_sim.rig import rig_step
from numerical_substructure.integrators import STEPS, X_D, integrator_commit
from riac_msgs_py.compiled import kernel, product
from riac_ros.control.ats import AdaptiveTimeSeries, ats_step
from riac_ros.control.controller import Controller, linear_step

FloatArray = NDArray[np.float64]

#: :func:`closed_loop`'s numbers of the controller kinds.
LINEAR, ATS = 0, 1


def _unused(*dimensions: int) -> tuple[FloatArray, ...]:
    """Arrays of these numbers of dimensions: numba types arrays by dtype and dimensions alone."""
    return tuple(np.zeros((1,) * ndim) for ndim in dimensions)


#: Arrays of the types of each kind's ``arrays``, given for the kind a run does not use (never read).
_UNUSED_LINEAR = _unused(3, 2, 1, 1, 1)
_UNUSED_ATS = _unused(1, 1, 1, 2, 1, 1, 2, 1, 1)


def controller_arguments(controller: Controller) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
    """(kind, the linear kernel's arrays, ATS's arrays) of ``controller`` for :func:`closed_loop`.

    Raises
    ------
    TypeError
        For a controller whose step has no kernel.
    """
    if type(controller) is AdaptiveTimeSeries:
        return ATS, _UNUSED_LINEAR, controller.arrays
    if type(controller) is Controller:
        return LINEAR, controller.arrays, _UNUSED_ATS
    raise TypeError(f'{type(controller).__name__}: no compiled step; expected a Controller or AdaptiveTimeSeries')


@kernel
def closed_loop(
    start: int,
    stop: int,
    a_g: FloatArray,
    integrator: Any,
    floor_maps: tuple[FloatArray, FloatArray],
    controller_kind: int,
    linear: Any,
    ats: Any,
    interlock: Any,
    actuator: Any,
    specimen: Any,
    voltage: float,
    load_cell: FloatArray,
    force: FloatArray,
    noise: tuple[FloatArray, FloatArray],
    feedback: FloatArray,
    records: Any,
) -> tuple[int, int, float]:
    """Steps ``start .. stop - 1``; (the step reached, the trip code (0: none), the trip's value).

    ``integrator``, ``linear`` or ``ats``, ``interlock`` and ``actuator`` are the cores' ``arrays``;
    ``floor_maps`` the integrator's maps to the floors' displacements (of step 0, then of the rest);
    ``specimen`` the rig's kind and arrays, ``force`` its last true force, ``noise`` the LVDT's and
    the load cell's samples of every step, ``feedback`` the last (x_m, f_e).  ``records`` are the
    histories x_d, x_c, x_m, x_piston, v_piston, f_e, f_true, floors and saturated, written at each step.
    """
    x_d_record, x_c_record, x_m_record, x_piston, v_piston, f_e_record, f_true, floors, saturated = records
    s = integrator[2]
    previous = integrator[3]
    at_a_g = s.shape[0] - 2
    motion = actuator[5]
    for i in range(start, stop):
        s[at_a_g] = a_g[i]
        desired = integrator[5][X_D]
        if controller_kind == LINEAR:
            requested = linear_step(linear, desired, feedback[0])
        else:
            requested = ats_step(ats, desired, feedback[0])
        x_c, trip, value = interlock_filter(interlock, requested, feedback[1])
        if trip:
            return i, trip, value
        x_m, f_e = rig_step(actuator, specimen, voltage, load_cell, force, x_c, noise[0][i], noise[1][i])
        feedback[0] = x_m
        feedback[1] = f_e
        integrator_commit(integrator, f_e)
        x_d_record[i] = desired
        x_c_record[i] = x_c
        x_m_record[i] = x_m
        x_piston[i] = motion[PISTON_X]
        v_piston[i] = motion[PISTON_V]
        f_e_record[i] = f_e
        f_true[i] = force[0]
        product(floor_maps[0] if integrator[5][STEPS] == 1.0 else floor_maps[1], previous, floors[i])
        saturated[i] = motion[SATURATED] != 0.0
    return stop, 0, 0.0
