"""The status vocabulary: node names, status keys and texts that the nodes and the tools share (pure).

A node's status is a ``diagnostic_msgs/DiagnosticStatus`` named after the node (:class:`NodeName`),
whose ``values`` carry counters by key (:class:`StatusKey`) and whose ``message`` carries a text
with a meaning to the other nodes (:class:`StatusText`, or a fault: :func:`fault_text`). The
pacing node's ``done`` ends a run; a fault anywhere faults every node.

The nodes of a run are listed here once (:data:`SIM_RUN`, :data:`BRIDGE_RUN`): which nodes run,
in which order they start, and which topics the recorder expects a publisher of.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from enum import StrEnum

from riac_msgs_py.topics import RECORDED_TOPICS, Topic


class NodeName(StrEnum):
    """The riac nodes: each one's ROS node name, the YAML section it reads, and its ``ros2 run`` executable."""

    NUMERICAL_SUBSTRUCTURE = 'numerical_substructure'
    RIAC_CONTROLLER = 'riac_controller'
    ACTUATOR = 'actuator'
    MR_DAMPER = 'mr_damper'
    RECORDER = 'recorder'
    BRIDGE = 'bridge'


class StudyName(StrEnum):
    """The offline studies with a section of their own in the parameter files (``riac identify``, ``riac tune``)."""

    IDENTIFICATION = 'identification'
    TUNING = 'tuning'


#: The sections a riac parameter file may have beside ``/**``: one per node and per study.
PARAMETER_SECTIONS: tuple[str, ...] = (*NodeName, *StudyName)


#: The node whose status ends a run: it paces the steps and says ``done`` (with the run's length).
PACING_NODE = NodeName.NUMERICAL_SUBSTRUCTURE

#: Each node's console script (``pyproject.toml``); ``ros2 run riac_ros <node name>`` runs the same.
EXECUTABLES: Mapping[NodeName, str] = {
    NodeName.NUMERICAL_SUBSTRUCTURE: 'riac-numerical-substructure',
    NodeName.RIAC_CONTROLLER: 'riac-controller',
    NodeName.ACTUATOR: 'riac-actuator',
    NodeName.MR_DAMPER: 'riac-mr-damper',
    NodeName.RECORDER: 'riac-recorder',
    NodeName.BRIDGE: 'riac-bridge',
}


class StatusText(StrEnum):
    """Status messages with a meaning to the other nodes (beside a fault's, :func:`fault_text`)."""

    #: Ready for step 0 (the recorder: it hears a publisher of every topic it expects).
    READY = 'ready'
    #: Stepping (the periodic status).
    RUNNING = 'running'
    #: This node's part of the run is over without a fault (the pacing node's ends the run).
    DONE = 'done'


class StatusKey(StrEnum):
    """Keys of a node's status values that another node or a tool reads."""

    #: The node's timing mode (``timing.mode``).
    MODE = 'mode'
    #: Steps done; in the pacing node's ``done``: the run's length.
    STEPS = 'steps'
    #: ``true`` in a node's final status (:func:`flag_text`).
    ENDED = 'ended'
    #: Inputs that were not there when their step ran (real time: the last value was held).
    LATE_INPUTS = 'late_inputs'
    #: The pacing node: steps of the record.
    RUN_LENGTH = 'run_length'
    #: The pacing node: steps begun more than a sample period after their deadline.
    DEADLINE_MISSES = 'deadline_misses'
    #: The controller: steps in which its anti-windup limited the command.
    LIMITED_STEPS = 'limited_steps'
    #: The actuator: steps in which any of its limits was active.
    SATURATED_STEPS = 'saturated_steps'
    #: The actuator: the true piston displacement, m.
    X_PISTON = 'x_piston'
    #: The damper: its command voltage, V.
    VOLTAGE = 'voltage'
    #: The actuator or bridge: whether its interlock tripped (``no`` or the trip).
    INTERLOCK_TRIPPED = 'interlock.tripped'
    #: The actuator or bridge: steps of the safe-stop ramp.
    INTERLOCK_RAMP_STEPS = 'interlock.ramp_steps'
    #: The bridge: the target's status bits.
    TARGET_STATUS = 'target.status'
    #: Step latency percentiles, microseconds (the pacing node's: the whole loop's): of the last status
    #: period's steps while running, of the whole run in the final status.
    P50_US = 'p50_us'
    P90_US = 'p90_us'
    P99_US = 'p99_us'
    MAX_US = 'max_us'


#: The step latency keys, in the order they are reported.
LATENCY_KEYS: tuple[StatusKey, ...] = (StatusKey.P50_US, StatusKey.P90_US, StatusKey.P99_US, StatusKey.MAX_US)

#: Prefix of the actuator's per-limit saturation counts (``saturated.<limit>``).
SATURATED_PREFIX = 'saturated.'
#: Prefix of the bridge's dropped-datagram counts (``link.drop.<reason>``).
LINK_DROP_PREFIX = 'link.drop.'
#: Prefix of the recorder's per-topic message counts (``count<topic name>``).
COUNT_PREFIX = 'count'

#: A status value that is true or false is written as one of these.
TRUE, FALSE = 'true', 'false'


def flag_text(value: bool) -> str:
    """A boolean as a status value."""
    return TRUE if value else FALSE


#: The status text of a fault begins with this; the cause follows.
FAULT_PREFIX = 'fault: '
#: A node that faults because a peer did says ``<peer> reported <the peer's cause>``.
REPORTED = ' reported '


def fault_text(cause: str) -> str:
    """The status text of a fault with ``cause``."""
    return FAULT_PREFIX + cause


def fault_cause(text: str) -> str | None:
    """The cause in a fault's status text; None if ``text`` is not a fault's."""
    return text[len(FAULT_PREFIX) :] if text.startswith(FAULT_PREFIX) else None


def is_fault(text: str) -> bool:
    """Is ``text`` a fault's status text?"""
    return text.startswith(FAULT_PREFIX)


def reported_cause(peer: str, cause: str) -> str:
    """The cause of a node's fault when ``peer`` faulted with ``cause``."""
    return f'{peer}{REPORTED}{cause}'


def is_reported(cause: str) -> bool:
    """Is ``cause`` a report of a peer's fault (rather than the first fault)?"""
    return REPORTED in cause


@dataclass(frozen=True)
class RunNodes:
    """The nodes of one kind of run and the topics they carry.

    Attributes
    ----------
    loop : tuple of NodeName
        The nodes of the loop in start order, the pacing node last.
    topics : tuple of Topic
        The topics the recorder expects a publisher of before it says ready.
    """

    loop: tuple[NodeName, ...]
    topics: tuple[Topic, ...]

    @property
    def nodes(self) -> tuple[NodeName, ...]:
        """Every node of the run in start order: the recorder first, the pacing node last."""
        return (NodeName.RECORDER, *self.loop)

    @property
    def peers(self) -> tuple[NodeName, ...]:
        """The loop's nodes the pacing node waits for before step 0."""
        return tuple(name for name in self.loop if name is not PACING_NODE)


#: A simulated run: the actuator and the MR damper nodes (the specimen's true motion on ``piston``).
SIM_RUN = RunNodes(
    (NodeName.MR_DAMPER, NodeName.ACTUATOR, NodeName.RIAC_CONTROLLER, PACING_NODE),
    RECORDED_TOPICS,
)

#: A run with the hardware bridge in place of the actuator and the damper (no ``piston``: the rig's is not known).
BRIDGE_RUN = RunNodes(
    (NodeName.BRIDGE, NodeName.RIAC_CONTROLLER, PACING_NODE),
    tuple(topic for topic in RECORDED_TOPICS if topic is not Topic.PISTON),
)


def run_of(nodes_up: Collection[str]) -> RunNodes:
    """The kind of run of the nodes up (by name): :data:`BRIDGE_RUN` if the bridge is up, else :data:`SIM_RUN`."""
    return BRIDGE_RUN if NodeName.BRIDGE in nodes_up else SIM_RUN
