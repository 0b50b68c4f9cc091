"""A run's time histories and its nodes' final status, read back from its bag alone."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from riac_msgs_py.bag import SAMPLE_RATE_KEY, BagError, BagPath, RunBag, TopicSeries, read_run_bag
from riac_msgs_py.status import LATENCY_KEYS, PACING_NODE, SATURATED_PREFIX, NodeName, StatusKey, is_fault
from riac_msgs_py.topics import JOINT_NAMES, Topic
from riac_ros.run.summary import RunHistory

#: The keys :func:`last_status` adds to a node's values: its status level and its message.
LEVEL, MESSAGE = 'level', 'message'


def sample_rate_of(run: RunBag) -> float:
    """The run's sample rate: from the bag's metadata, else from the stamps of ``desired``."""
    if SAMPLE_RATE_KEY in run.custom_data:
        return float(run.custom_data[SAMPLE_RATE_KEY])
    desired = _series(run, Topic.DESIRED)
    if desired.step.shape[0] < 2:
        raise BagError(f'{run.path}: too few desired messages to tell the sample rate')
    span_s = (desired.stamp_ns[-1] - desired.stamp_ns[0]) / 1e9
    return float(round((desired.step[-1] - desired.step[0]) / span_s, 6))


def _ordered(series: TopicSeries) -> TopicSeries:
    order = np.argsort(series.step, kind='stable')
    return TopicSeries(
        series.topic,
        series.step[order],
        series.stamp_ns[order],
        series.position[order],
        series.velocity[order],
        series.effort[order],
    )


def _series(run: RunBag, topic: Topic) -> TopicSeries:
    """``topic``'s messages; none (empty arrays) when a faulted run never carried it."""
    try:
        return run[topic.value]
    except KeyError:
        width = len(JOINT_NAMES[topic])
        empty = np.zeros((0, width))
        return TopicSeries(topic.value, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), empty, empty, empty)


def history_from_bag(path: BagPath) -> tuple[RunHistory, dict[str, dict[str, str]]]:
    """The histories of every step that all loop topics hold, and each node's last status.

    A topic a faulted run never carried counts as holding no step. A truncated bag (its recorder
    killed) is recovered (:func:`riac_msgs_py.bag.read_run_bag`), and the history says so.

    Raises
    ------
    FileNotFoundError
        If ``path`` holds no bag.
    BagError
        If the bag is damaged (:func:`riac_msgs_py.bag.read_run_bag`), or a loop topic has a gap or a
        repeated step (the bag is then not a complete record).
    """
    run = read_run_bag(path)
    path = run.path
    rate = sample_rate_of(run)
    topics = {
        topic: _ordered(_series(run, topic))
        for topic in (Topic.DESIRED, Topic.COMMAND, Topic.MEASURED, Topic.FORCE, Topic.RESPONSE)
    }
    if Topic.PISTON.value in run.series:
        topics[Topic.PISTON] = _ordered(run[Topic.PISTON.value])
    for topic, series in topics.items():
        if series.step.shape[0] and not np.array_equal(series.step, np.arange(series.step.shape[0])):
            missing = np.setdiff1d(np.arange(series.step[-1] + 1), series.step)
            raise BagError(
                f'{path}: topic {topic.value} has gaps or repeats ({missing.shape[0]} steps missing, the first '
                f'{missing[:5].tolist()}; {series.step.shape[0]} messages): the recorder lost messages'
            )
    steps = min(series.step.shape[0] for series in topics.values())
    desired, command, measured, force = (topics[t] for t in (Topic.DESIRED, Topic.COMMAND, Topic.MEASURED, Topic.FORCE))
    piston = topics.get(Topic.PISTON)
    status = last_status(run)
    saturation = _saturation_counts(status.get(NodeName.ACTUATOR, {}))
    history = RunHistory(
        sample_rate=rate,
        x_d=desired.position[:steps, 0].copy(),
        x_c=command.position[:steps, 0].copy(),
        x_m=measured.position[:steps, 0].copy(),
        f_e=force.effort[:steps, 0].copy(),
        floors=topics[Topic.RESPONSE].position[:steps].copy(),
        x_piston=None if piston is None else piston.position[:steps, 0].copy(),
        v_piston=None if piston is None else piston.velocity[:steps, 0].copy(),
        f_true=force.effort[:steps, 1].copy() if force.effort.shape[1] > 1 else None,
        saturation_counts=saturation,
        controller_limited_steps=_int_or_none(status.get(NodeName.RIAC_CONTROLLER, {}).get(StatusKey.LIMITED_STEPS)),
        bag_recovered=run.recovered,
        bag_missing=sum(run.missing.values()),
    )
    return history, status


def _int_or_none(value: str | None) -> int | None:
    return None if value is None else int(value)


def last_status(run: RunBag) -> dict[str, dict[str, str]]:
    """Each node's last status: its key/values plus :data:`LEVEL` and :data:`MESSAGE`."""
    out: dict[str, dict[str, str]] = {}
    for record in run.status:
        values = dict(record.values)
        values[LEVEL] = str(record.level)
        values[MESSAGE] = record.message
        out[record.node] = values
    return out


def _saturation_counts(actuator_status: dict[str, str]) -> dict[str, int]:
    prefix = SATURATED_PREFIX
    counts = {k[len(prefix) :]: int(v) for k, v in actuator_status.items() if k.startswith(prefix)}
    if StatusKey.SATURATED_STEPS in actuator_status:
        counts['any'] = int(actuator_status[StatusKey.SATURATED_STEPS])
    return counts


def status_summary(status: dict[str, dict[str, str]]) -> dict[str, Any]:
    """Run-summary keys from the final status: deadline misses, late inputs, latencies, faults."""
    pacing = status.get(PACING_NODE, {})

    def number(values: dict[str, str], key: str) -> float:
        try:
            return float(values[key])
        except (KeyError, ValueError):
            return math.nan

    faults = {node: values[MESSAGE] for node, values in status.items() if is_fault(values.get(MESSAGE, ''))}
    misses, late = StatusKey.DEADLINE_MISSES, StatusKey.LATE_INPUTS
    return {
        'deadline_misses': int(number(pacing, misses)) if misses in pacing else 0,
        'late_inputs': {node: int(number(v, late)) for node, v in status.items() if late in v},
        'step_latency_us': {key.value: number(pacing, key) for key in LATENCY_KEYS},
        'node_step_cost_us': {node: number(v, StatusKey.P50_US) for node, v in status.items() if node != PACING_NODE},
        'fault': '; '.join(f'{node}: {text}' for node, text in faults.items()) or None,
    }


def fault_line(summary: dict[str, Any]) -> str | None:
    """The line that tells a run's fault (``FAULT: node: cause; ...``), as ``riac run`` prints it; None without one."""
    fault = summary.get('fault')
    return f'FAULT: {fault}' if fault else None
