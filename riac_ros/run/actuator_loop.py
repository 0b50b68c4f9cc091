"""The actuator loop: the one step order controller -> interlock -> rig, for every offline run.

Step i of the paper's section 2.1 loop, from the actuator's side (steps 2 and 3)::

    x_c[i] = interlock(controller(x_d[i], x_m[i-1]), f_e[i-1])
    x_m[i], f_e[i] = rig(x_c[i])

The controller sees the last measurement x_m[i-1] (Eq. 21-28: the LQE is fed the command and the
LVDT), the interlock sees the last measured specimen force f_e[i-1], and the rig (simulated or,
through the bridge, real) returns the LVDT and load-cell readings of step i.  The offline engine,
the tuning's tracking tests and the studies all step this object; the ROS nodes run the same
three blocks in the same order across topics.

Like a ros2_control controller, :class:`ActuatorLoop` is built once, off the hot path; then
:meth:`ActuatorLoop.step` runs each sample without raising and without allocating beyond what its
blocks do, and faults come back as state: once the interlock trips, the rig is no longer stepped,
:attr:`ActuatorLoop.tripped` says why and :meth:`ActuatorLoop.fault_cause` says it in words.
"""

from __future__ import annotations

from typing import Protocol

from actuator_sim.interlocks import Interlock, Trip
from actuator_sim.rig import Rig, SimulatedRig
from riac_ros.control.controller import Controller


class ActuatorState(Protocol):
    """What a simulated actuator tells of itself after each step, as ``ServoHydraulicActuator`` does."""

    @property
    def x_piston(self) -> float:
        """The true piston displacement, m: what the specimen feels."""

    @property
    def v_piston(self) -> float:
        """The true piston velocity, m/s."""

    @property
    def saturated(self) -> bool:
        """Whether a limit of the actuator acted on the last step."""

    @property
    def saturated_steps(self) -> int:
        """Steps on which a limit acted since the reset."""

    @property
    def saturation_counts(self) -> dict[str, int]:
        """Sub-steps on which each limit acted, by name."""


def simulated_actuator(rig: Rig) -> ActuatorState | None:
    """The simulated actuator behind ``rig``; None for a rig that does not expose one (hardware)."""
    return rig.actuator if isinstance(rig, SimulatedRig) else None


class ActuatorLoop:
    """Controller, interlock and rig stepped in the one order of the module docstring.

    Parameters
    ----------
    controller : Controller
        Any variant; step i is given x_d[i] and x_m[i-1].
    interlock : Interlock
        The command interlocks and the safe-stop ramp.
    rig : Rig
        The actuator with its specimen and sensors.

    Attributes
    ----------
    actuator : ActuatorState or None
        The simulated actuator's state (None with a rig that does not expose one).
    steps : int
        Samples completed since :meth:`reset` (the rig stepped).
    x_c : float
        The last command given to the rig, or the first ramp command refused to it (m).
    x_m, f_e : float
        The last measured displacement (m) and specimen force (N): the feedback of the next step.
    """

    def __init__(self, controller: Controller, interlock: Interlock, rig: Rig) -> None:
        self.controller = controller
        self.interlock = interlock
        self.rig = rig
        self.actuator = simulated_actuator(rig)
        self._control, self._filter, self._drive = controller.step, interlock.filter, rig.step
        self.reset()

    def reset(self) -> None:
        """Controller, rig and interlock back to rest; zero feedback, no step taken."""
        self.controller.reset()
        self.rig.reset()
        self.interlock.reset()
        self.steps = 0
        self.x_c = 0.0
        self.x_m = 0.0
        self.f_e = 0.0
        self._measured = (0.0, 0.0)

    def step(self, x_d: float) -> tuple[float, float]:
        """One sample: (x_m[i], f_e[i]) for the desired x_d[i]; never raises.

        When the interlock trips on this command (or has tripped before) the rig is not stepped
        and the last measurement comes back unchanged: the run stops there, and
        :attr:`tripped` says why.
        """
        x_c = self.x_c = self._filter(self._control(x_d, self.x_m), self.f_e)
        if self.interlock.tripped is not None:
            return self._measured
        measured = self._measured = self._drive(x_c)
        self.x_m, self.f_e = measured
        self.steps += 1
        return measured

    @property
    def tripped(self) -> Trip | None:
        """Why the interlock tripped (None while running)."""
        return self.interlock.tripped

    def fault_cause(self) -> str:
        """The interlock's trip in words (empty while running)."""
        return self.interlock.fault_cause()

    @property
    def interlock_clamps(self) -> int:
        """Commands an interlock limit clamped since :meth:`reset`."""
        return sum(self.interlock.clamp_counts.values())

    @property
    def controller_limited_steps(self) -> int:
        """Steps on which the controller's anti-windup limited the command since :meth:`reset`."""
        return self.controller.limited_steps

    @property
    def saturated_steps(self) -> int:
        """Steps on which a limit of the actuator acted since :meth:`reset` (-1: the rig does not say)."""
        return self.actuator.saturated_steps if self.actuator is not None else -1

    @property
    def saturation_counts(self) -> dict[str, int]:
        """A copy of the actuator's counts by limit (empty: the rig does not say)."""
        return dict(self.actuator.saturation_counts) if self.actuator is not None else {}
