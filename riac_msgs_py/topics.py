"""Topic names and the standard message type each carries (names are the paper's).

| topic | from -> to | message | content |
|---|---|---|---|
| ``desired`` | substructure -> controller | JointState | x_d: position, velocity (effort empty) |
| ``command`` | controller -> actuator | JointState | position x_c |
| ``measured`` | actuator -> controller, substructure | JointState | position x_m (the LVDT, noisy) |
| ``piston`` | actuator -> damper (simulation only) | JointState | true piston displacement, velocity |
| ``force`` | damper (or bridge) -> substructure, actuator | JointState | effort: F_E (load cell), true F |
| ``response`` | substructure -> recorder | JointState | floors' committed x, v; effort: net force M (a + iota a_g) |
| ``applied`` | actuator (or bridge) -> recorder | JointState | each command applied, the safe-stop ramp included |
| ``diagnostics`` | every node | DiagnosticArray | mode, faults, counters, deadline misses |
| ``clock`` | the pacing node | Clock | sim time |

``diagnostics`` and ``clock`` are relative names, like every other: in the root namespace they
are ``/diagnostics`` (where rqt_robot_monitor and diagnostic_aggregator look) and ``/clock``
(which ``use_sim_time`` follows); a run in the namespace ``/rig1`` keeps them in
``/rig1/diagnostics`` and ``/rig1/clock``, apart from any other run on the domain.

Every loop message carries the step index it belongs to and the step's sim time; see
:mod:`riac_msgs_py.stepping`. SI units throughout (m, m/s, m/s^2, N, s).
"""

from __future__ import annotations

from enum import StrEnum


class Topic(StrEnum):
    """The topics of an RTHS run (relative names, so a namespace can hold a whole run)."""

    DESIRED = 'desired'
    COMMAND = 'command'
    MEASURED = 'measured'
    PISTON = 'piston'
    FORCE = 'force'
    RESPONSE = 'response'
    APPLIED = 'applied'
    STATUS = 'diagnostics'
    CLOCK = 'clock'


#: The topics that carry one message per step.
LOOP_TOPICS: tuple[Topic, ...] = (
    Topic.DESIRED,
    Topic.COMMAND,
    Topic.MEASURED,
    Topic.PISTON,
    Topic.FORCE,
    Topic.RESPONSE,
)

#: ``applied``: each command the actuator (or bridge) node applied, after the interlocks and including every step
#: of the safe-stop ramp, with the displacement measured in that step. Nothing in the loop consumes it (a ramp after
#: a fault must not drive the loop on); the recorder keeps it as the record of what the actuator was told to do.
#: Joints ``x_c`` and ``x_m``: position [x_c, x_m] (m), velocity [v_c, the backward difference of x_m] (m/s),
#: effort [f_e, f_e] (N, the force the interlock saw). Its count may exceed the run's steps (the ramp).
#: The topics the recorder keeps beside ``status``: the loop topics and ``applied``.
RECORDED_TOPICS: tuple[Topic, ...] = (*LOOP_TOPICS, Topic.APPLIED)

#: Topic -> ROS 2 message type name (as rosbags and ``ros2 topic`` spell it).
MESSAGE_TYPES: dict[Topic, str] = {
    Topic.DESIRED: 'sensor_msgs/msg/JointState',
    Topic.COMMAND: 'sensor_msgs/msg/JointState',
    Topic.MEASURED: 'sensor_msgs/msg/JointState',
    Topic.PISTON: 'sensor_msgs/msg/JointState',
    Topic.FORCE: 'sensor_msgs/msg/JointState',
    Topic.RESPONSE: 'sensor_msgs/msg/JointState',
    Topic.APPLIED: 'sensor_msgs/msg/JointState',
    Topic.STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    Topic.CLOCK: 'rosgraph_msgs/msg/Clock',
}

#: The joint names in each loop message: what the numbers are of. ``response`` has one per floor
#: (:func:`floor_names`); the entry here is for a one-storey frame.
JOINT_NAMES: dict[Topic, tuple[str, ...]] = {
    Topic.DESIRED: ('x_d',),
    Topic.COMMAND: ('x_c',),
    Topic.MEASURED: ('x_m',),
    Topic.PISTON: ('piston',),
    Topic.FORCE: ('f_e', 'f_true'),
    Topic.RESPONSE: ('floor_1',),
    Topic.APPLIED: ('x_c', 'x_m'),
}


#: The loop topics whose JointState leaves ``effort`` empty: nothing in them is a force.
EFFORTLESS: frozenset[Topic] = frozenset({Topic.DESIRED})


def carries_effort(topic: Topic) -> bool:
    """Whether ``topic``'s messages fill ``effort`` (with forces, N; or zeros where none acts)."""
    return topic not in EFFORTLESS


def floor_names(floors: int) -> tuple[str, ...]:
    """Joint names of a ``response`` message: ``floor_1`` ... ``floor_n``."""
    return tuple(f'floor_{k + 1}' for k in range(floors))
