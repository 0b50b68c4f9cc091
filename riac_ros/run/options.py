"""The options of one run, typed, and how they are laid over the parameter files.

``riac run`` parses them from its command line; the studies build them directly. Both end in
:func:`run_parameters`, so a study's run and the user's ``riac run`` with the same options read
the same parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from actuator_sim.mr_damper import VOLTAGE_MAX
from riac_msgs_py.parameters import WILDCARD, ParameterSet, overlay
from riac_msgs_py.runtime_parameters import TimingMode
from riac_msgs_py.status import PACING_NODE, NodeName

#: Where an option's value is said to come from in error messages.
COMMAND_LINE = 'command line'


class ActuatorKind(StrEnum):
    """What drives the specimen in a ROS run: the simulated actuator and damper, or the hardware bridge."""

    SIM = 'sim'
    BRIDGE = 'bridge'


class DamperMode(StrEnum):
    """``--damper``: passive on (the damper's top voltage) or passive off (0 V), as the paper's runs."""

    ON = 'on'
    OFF = 'off'

    @property
    def voltage(self) -> float:
        """The damper's command voltage in this mode, V."""
        return VOLTAGE_MAX if self is DamperMode.ON else 0.0


@dataclass(frozen=True)
class RunOptions:
    """What a run changes in its parameter files; ``None`` leaves the file's value.

    Attributes
    ----------
    record : str, optional
        Ground motion: a bundled record's name or a file (AT2 or CSV).
    scale : float, optional
        Ground-motion scale factor.
    duration : float, optional
        Seconds of the record to run.
    pad : float, optional
        Seconds of zero ground motion (free vibration) after it.
    compensator : str, optional
        The controller variant (``riac_controller.compensator``).
    damper : DamperMode, optional
    mode : TimingMode, optional
        The timing mode (``timing.mode`` of every node).
    """

    record: str | None = None
    scale: float | None = None
    duration: float | None = None
    pad: float | None = None
    compensator: str | None = None
    damper: DamperMode | None = None
    mode: TimingMode | None = None


def run_parameters(parameter_set: ParameterSet, options: RunOptions) -> ParameterSet:
    """The parameter files with the run's options laid over them."""
    parameters = parameter_set
    structure: dict[str, Any] = {
        key: value
        for key, value in (
            ('record', options.record),
            ('scale', options.scale),
            ('duration', options.duration),
            ('pad', options.pad),
        )
        if value is not None
    }
    if structure:
        parameters = overlay(parameters, PACING_NODE, structure, COMMAND_LINE)
    if options.compensator is not None:
        parameters = overlay(parameters, NodeName.RIAC_CONTROLLER, {'compensator': options.compensator}, COMMAND_LINE)
    if options.damper is not None:
        parameters = overlay(
            parameters, NodeName.MR_DAMPER, {'voltage': options.damper.voltage}, f'{COMMAND_LINE} --damper'
        )
    if options.mode is not None:
        parameters = overlay(parameters, WILDCARD, {'timing.mode': options.mode.value}, COMMAND_LINE)
    return parameters
