"""Parameters every node has beside its core's: timing mode, watchdog, status period (pure).

They usually sit in the shared ``/**`` section, so that all nodes of a run agree; a node's own
section may set them too. ``use_sim_time`` (declared by rclpy itself) is among them, so that a file
or ``-p use_sim_time:=true`` may set it on any node. The offline engine validates with the same
combined schema, so a file that a node accepts, the engine accepts.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from riac_msgs_py.config import Config, setting
from riac_msgs_py.parameters import Param, Schema


class TimingMode(StrEnum):
    """How a run's steps are timed (DESIGN.md "Timing modes")."""

    LOCKSTEP = 'lockstep'
    REALTIME = 'realtime'


@dataclass(frozen=True)
class TimingModeSetting(Config):
    """The timing mode of a node (``timing.mode``), for the blocks that pace themselves by it."""

    timing_mode: TimingMode = setting(
        'timing.mode',
        TimingMode.LOCKSTEP,
        'lockstep: each step waits for its inputs; realtime: wall clock',
        choices=TimingMode,
    )

    @property
    def realtime(self) -> bool:
        """Whether the steps follow the wall clock."""
        return self.timing_mode is TimingMode.REALTIME


#: The default of ``timing.late_fault_steps``: the reference target's prediction horizon N_p
#: (:class:`actuator_sim.bridge.predictor.PredictorConfig`). A host late for more steps in a row has the
#: target holding its command instead of predicting it: the test is no longer the one planned.
LATE_FAULT_STEPS = 16


def input_timeout(values: Mapping[str, Any]) -> float:
    """Seconds an input may be silent mid-run before a node's watchdog faults, from its parameter values.

    Lockstep: ``watchdog.timeout`` (a stalled peer; the steps do not follow the wall clock). Real time:
    at most ``timing.late_fault_steps`` sample periods too, so that the watchdog scales with the sample
    rate and a stalled peer faults within the lateness the run allows (1024 Hz, 16 steps: 15.6 ms).
    """
    timeout = float(values['watchdog.timeout'])
    if TimingMode(values['timing.mode']) is TimingMode.REALTIME:
        return min(timeout, values['timing.late_fault_steps'] / values['sample_rate'])
    return timeout


@dataclass(frozen=True)
class RuntimeConfig(TimingModeSetting):
    """The runtime settings of a node."""

    late_fault_steps: int = setting(
        'timing.late_fault_steps',
        LATE_FAULT_STEPS,
        'realtime: this many consecutive late steps are a fault (persistent lateness), and an input silent for '
        'this many sample periods (see input_timeout)',
        low=1,
    )
    start_timeout: float = setting(
        'timing.start_timeout', 30.0, 'seconds to wait for the other nodes of the run at start', low=0.1
    )
    watchdog_timeout: float = setting(
        'watchdog.timeout',
        5.0,
        'seconds without an expected input before the node declares a fault (lockstep: a stalled peer; '
        'realtime: at most timing.late_fault_steps sample periods, see input_timeout)',
        low=0.001,
    )
    status_period: int = setting('status_period', 1024, 'steps between two status messages', low=1)
    pause_gc: bool = setting(
        'timing.pause_gc',
        False,
        "pause Python's cyclic garbage collector while the node runs (always in realtime mode); for the "
        'lockstep nodes that a real-time target clocks through the bridge (riac run sets it on them)',
    )


#: The parameters that rclpy declares on every node itself: a file or ``-p`` may set them, and riac checks them.
ROS_PARAMS: tuple[Param, ...] = (
    Param(
        'use_sim_time',
        'bool',
        False,
        "the node's ROS clock follows /clock (its logs and stamps); riac's own timers run on the steady clock",
        read_only=False,
    ),
    Param('start_type_description_service', 'bool', True, 'offer the type description service (rclpy)'),
)

#: The keys of :data:`ROS_PARAMS`.
ROS_DECLARED = frozenset(param.key for param in ROS_PARAMS)

RUNTIME_PARAMS: tuple[Param, ...] = RuntimeConfig.schema().params + ROS_PARAMS


def with_runtime(schema: Schema) -> Schema:
    """``schema`` plus the runtime parameters (those it does not declare itself)."""
    own = {p.key for p in schema.params}
    return Schema(schema.node, schema.params + tuple(p for p in RUNTIME_PARAMS if p.key not in own))
