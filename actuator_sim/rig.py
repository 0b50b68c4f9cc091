"""The rig: what ``riac tune``, ``riac identify`` and the engine drive, simulated or (later) real.

One :meth:`Rig.step` is step 3 of the paper's section 2.1 loop: the command x_c[i] goes in, the
actuator advances one sample, and the LVDT reading x_m[i] and the load-cell reading f_e[i] come out.

In :class:`SimulatedRig` the specimen's true force closes the control-structure interaction loop:
the force computed at step i - 1 acts on the piston during step i (a one-sample explicit
coupling, like the force the substructure commits; with the step 1/1024 s it is stable for the
setups' moving masses, ``tests/test_rig.py``).  The run starts at rest: the actuator in
equilibrium with the damper's rest force (the accumulator's -k1 x0), the load cell tared on it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from actuator_sim.actuator import PISTON_V, PISTON_X, ActuatorConfig, ServoHydraulicActuator, servo_step
from actuator_sim.mr_damper import (
    SPECIMEN_KINDS,
    LinearSpecimen,
    LoadCell,
    MRDamper,
    MRDamperConfig,
    load_cell_reading,
    make_specimen,
    specimen_force,
)
from riac_msgs_py.compiled import kernel, warm_up
from riac_msgs_py.parameters import ParameterSet

FloatArray = NDArray[np.float64]


class Rig(Protocol):
    """An actuator with its specimen and sensors, one sample per step."""

    sample_rate: float

    def reset(self) -> None:
        """Back to rest, sensors and noise from their start."""

    def step(self, x_c: float) -> tuple[float, float]:
        """Send the command x_c (m); the measured (x_m in m, f_e in N)."""
        ...


class SimulatedRig:
    """Actuator, MR damper (or none) and load cell.

    Parameters
    ----------
    actuator : ServoHydraulicActuator
    damper : MRDamper, LinearSpecimen or None
        The specimen; None: no specimen; the load cell reads zero force (its noise only).
    load_cell : LoadCell
        Tared on the damper at rest when its config says so; on zero without a damper.
    """

    def __init__(
        self, actuator: ServoHydraulicActuator, damper: MRDamper | LinearSpecimen | None, load_cell: LoadCell
    ) -> None:
        self.actuator = actuator
        self.damper = damper
        self.load_cell = load_cell
        self.sample_rate = actuator.config.sample_rate
        if damper is None:
            load_cell.tare(0.0)
        if damper is not None and not isinstance(damper, MRDamper | LinearSpecimen):
            raise TypeError(f'{type(damper).__name__}: the specimen must be an MRDamper or a LinearSpecimen')
        self._force = np.zeros(1)  # the specimen's true force of the last step
        self._specimen: tuple[Any, ...] = (
            (-1, np.zeros(0), np.zeros(0))
            if damper is None
            else (SPECIMEN_KINDS[damper.config.specimen], *damper.arrays)
        )
        #: What :func:`rig_step` is given, but for the voltage: the actuator's, the specimen's (kind and
        #: arrays), the load cell's constants and the last true force.
        self.arrays = (actuator.arrays, self._specimen, load_cell.constants, self._force)
        warm_up(rig_step, *self.arrays[:2], 0.0, *self.arrays[2:], 0.0, 0.0, 0.0)
        self.reset()

    @classmethod
    def from_parameters(cls, parameter_set: ParameterSet, *, damper: bool = True) -> SimulatedRig:
        """The rig of a parameter set: ``actuator`` and ``mr_damper`` sections.

        Both read the one ``sample_rate`` of the ``/**`` section.

        Raises
        ------
        ParameterError
            From either section (``sample_rate`` set in one of them among the rest).
        """
        actuator_config = ActuatorConfig.from_parameters(parameter_set)
        damper_config = MRDamperConfig.from_parameters(parameter_set)
        return cls(
            ServoHydraulicActuator(actuator_config),
            make_specimen(damper_config) if damper else None,
            LoadCell(damper_config),
        )

    @property
    def last_force_true(self) -> float:
        """The specimen's true force of the last step, N."""
        return float(self._force[0])

    def reset(self) -> None:
        """Actuator, damper and load cell back to rest (the actuator in equilibrium with the damper's rest force)."""
        self._force[0] = self.damper.rest_force if self.damper is not None else 0.0
        self.actuator.reset(self.last_force_true)
        if self.damper is not None:
            # At rest at zero: the piston's equilibrium offset under the rest force is a fraction of a
            # micrometre (about 1e-3 N of damper force), and the damper node of a ROS run, which does not
            # know the actuator's offset, starts the same way, so the two runs agree bit for bit.
            self.damper.reset()
        self.load_cell.reset()

    def step(self, x_c: float) -> tuple[float, float]:
        """Step 3 of the loop: (x_m, f_e) after the command x_c."""
        damper = self.damper
        return rig_step(
            self.actuator.arrays,
            self._specimen,
            damper.voltage if damper is not None else 0.0,
            self.load_cell.constants,
            self._force,
            x_c,
            self.actuator.noise.next(),
            self.load_cell.noise.next(),
        )


@kernel
def rig_step(
    actuator: Any,
    specimen: Any,
    voltage: float,
    load_cell: FloatArray,
    force: FloatArray,
    x_c: float,
    lvdt_noise: float,
    load_cell_noise: float,
) -> tuple[float, float]:
    """One :meth:`SimulatedRig.step`: the actuator under the last force, the specimen, the load cell.

    The actuator's arrays are :attr:`ServoHydraulicActuator.arrays`, the specimen's its kind
    (-1: none, zero force) and ``arrays``, the load cell's its ``constants``.
    """
    x_m = servo_step(actuator, x_c, force[0], lvdt_noise)
    motion = actuator[5]
    specimen_kind, specimen_constants, specimen_state = specimen
    if specimen_kind >= 0:
        force[0] = specimen_force(
            specimen_kind, specimen_constants, specimen_state, motion[PISTON_X], motion[PISTON_V], voltage
        )
    else:
        force[0] = 0.0
    return x_m, load_cell_reading(load_cell, force[0], load_cell_noise)


def run_sequence(
    rig: Rig, x_c: Sequence[float] | NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Drive ``rig`` from rest with a whole command sequence.

    Returns
    -------
    x_m, f_e : ndarray
        The measured displacement (m) and force (N), one per command.
    """
    rig.reset()
    step = rig.step
    measured = [step(value) for value in np.asarray(x_c, dtype=float).tolist()]
    if not measured:
        return np.zeros(0), np.zeros(0)
    out = np.array(measured)
    return out[:, 0].copy(), out[:, 1].copy()
