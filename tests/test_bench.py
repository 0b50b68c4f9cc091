"""``riac bench``: the quick run has every documented key with sane values; the pieces it is made of.

No assertion here compares a speed with a goal: the quick sizes are too small to judge speed,
and the machine is shared.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import serialize_message

from riac_msgs_py.bag import BagWriter
from riac_msgs_py.messages import LoopPublisherMessage
from riac_msgs_py.topics import MESSAGE_TYPES, Topic
from riac_ros.studies.bench.measures import GoalKind, Measure, loop_steps_per_second

#: It measures speed: run alone, not beside other tests (scripts/test).
pytestmark = [pytest.mark.ros, pytest.mark.serial]

#: The measures documented in riac_ros/cli/bench.py (a contract: scripts read these keys).
MEASURE_KEYS = {
    'design_s',
    *(
        f'controller_step_us.{name}'
        for name in (
            'riac',
            'hinf',
            'hinf_lqe',
            'inverse_compensation',
            'polynomial_extrapolation',
            'ats',
            'model_based',
            'none',
            'riac_time_varying',
        )
    ),
    'actuator_step_us',
    'mr_damper_step_us',
    'load_cell_measure_us',
    'rig_step_us',
    *(f'integrator_step_us.{kind}' for kind in ('cr', 'newmark', 'zoh')),
    'interlock_step_us',
    'offline_real_time_factor',
    'offline_wall_s',
    'offline_step_us',
    'deadline_loop_miss_rate',
    'udp_round_trip_us',
    'lockstep_composed_steps_per_s',
    'rclpy_floor_steps_per_s',
    'lockstep_composed_floor_ratio',
    'lockstep_composed_wall_s',
    'lockstep_composed_dds_steps_per_s',
    'lockstep_composed_dds_floor_ratio',
    'lockstep_processes_steps_per_s',
    'lockstep_processes_wall_s',
    'realtime_deadline_miss_rate',
    'realtime_late_rate',
    'realtime_faulted',
    'bridge_lockstep_j1',
    *(
        f'bridge_realtime_{kind}_{measure}'
        for kind in ('composed', 'processes')
        for measure in (
            'j1_ratio',
            'j1',
            'fresh_fraction',
            'predicted_fraction',
            'held_fraction',
            'latency_p50_us',
            'latency_p90_us',
            'latency_p99_us',
            'latency_max_us',
            'faulted',
        )
    ),
}
BRIDGE_FRACTIONS = {
    f'bridge_realtime_{kind}_{measure}'
    for kind in ('composed', 'processes')
    for measure in ('fresh_fraction', 'predicted_fraction', 'held_fraction', 'faulted')
}
FRACTIONS = {
    'deadline_loop_miss_rate',
    'realtime_deadline_miss_rate',
    'realtime_late_rate',
    'realtime_faulted',
    *BRIDGE_FRACTIONS,
}
MEASURE_FIELDS = {'label', 'unit', 'median', 'min', 'max', 'samples', 'goal', 'goal_kind', 'goal_ratio', 'meets_goal'}


@pytest.fixture(scope='module')
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """One ``riac bench --quick --json --out DIR`` in a process of its own (stdout JSON, DIR)."""
    out = tmp_path_factory.mktemp('bench')
    done = subprocess.run(
        [str(Path(sys.executable).parent / 'riac'), 'bench', '--quick', '--json', '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout), out


def test_quick_bench_has_every_key(quick: tuple[dict[str, Any], Path]) -> None:
    summary, out = quick
    assert set(summary) == {'machine', 'sizes', 'measures', 'failures', 'out'}
    assert set(summary['measures']) == MEASURE_KEYS
    for key, item in summary['measures'].items():
        assert set(item) == MEASURE_FIELDS, key
    assert summary['machine']['nproc'] >= 1
    assert summary['machine']['python'] == '.'.join(map(str, sys.version_info[:3]))
    assert summary['sizes']['quick'] is True
    assert json.loads((out / 'bench.json').read_text(encoding='utf-8')) == summary


def test_quick_bench_values_are_sane(quick: tuple[dict[str, Any], Path]) -> None:
    measures = quick[0]['measures']
    for key, item in measures.items():
        assert item['min'] <= item['median'] <= item['max'], key
        assert len(item['samples']) >= 1, key
        if key in FRACTIONS:
            assert all(0.0 <= s <= 1.0 for s in item['samples']), key
        else:
            assert all(s > 0.0 for s in item['samples']), key
        if item['goal'] is not None:
            assert item['goal_ratio'] == pytest.approx(item['median'] / item['goal']), key
            assert isinstance(item['meets_goal'], bool), key
    # The loop's own rate leaves start-up out: 256 steps cannot take longer than the whole run.
    composed_steps = 0.25 * 1024
    assert (
        measures['lockstep_composed_steps_per_s']['median']
        > composed_steps / measures['lockstep_composed_wall_s']['median']
    )
    # Real-time factor and wall time describe the same runs: rtf = record seconds / wall.
    rtf = measures['offline_real_time_factor']['samples']
    wall = measures['offline_wall_s']['samples']
    assert rtf == pytest.approx([0.5 / w for w in wall], rel=1e-9)


@pytest.mark.parametrize('kind', ['composed', 'processes'])
def test_quick_bench_bridge_real_time_accounts_for_every_tick_and_pairs_j1(
    quick: tuple[dict[str, Any], Path], kind: str
) -> None:
    measures = quick[0]['measures']
    key = f'bridge_realtime_{kind}'
    # every tick of the target was fresh, predicted or held, run by run
    ticks = zip(
        *(measures[f'{key}_{tick}_fraction']['samples'] for tick in ('fresh', 'predicted', 'held')), strict=True
    )
    assert [sum(run) for run in ticks] == pytest.approx([1.0] * len(measures[f'{key}_j1']['samples']))
    # the ratio is each run's J1 over the lockstep J1 of the same case
    lockstep = measures['bridge_lockstep_j1']['samples'][0]
    assert measures[f'{key}_j1_ratio']['samples'] == pytest.approx(
        [j / lockstep for j in measures[f'{key}_j1']['samples']]
    )
    latency = [measures[f'{key}_latency_{p}_us']['median'] for p in ('p50', 'p90', 'p99', 'max')]
    assert latency == sorted(latency)


def test_quick_bench_kept_the_runs_bags(quick: tuple[dict[str, Any], Path]) -> None:
    runs = quick[1] / 'runs'
    assert sorted(p.name for p in runs.iterdir()) == [
        'bridge_composed-0',
        'bridge_processes-0',
        'composed-0',
        'processes-0',
        'rt-0',
    ]
    assert all((p / 'bag' / 'metadata.yaml').is_file() for p in runs.iterdir())


def test_loop_rate_from_log_times(tmp_path: Path) -> None:
    # 101 desired messages logged 1 ms apart: 100 intervals in 0.1 s is 1000 steps/s (closed form).
    builder = LoopPublisherMessage(Topic.DESIRED, 1024.0)
    with BagWriter(tmp_path / 'bag', {'/desired': MESSAGE_TYPES[Topic.DESIRED]}) as writer:
        for step in range(101):
            writer.write('/desired', 5_000_000_000 + step * 1_000_000, serialize_message(builder.fill(step, [0.0])))
    assert loop_steps_per_second(tmp_path / 'bag') == pytest.approx(1000.0, rel=1e-12)


@pytest.mark.parametrize(
    ('samples', 'goal', 'kind', 'ratio', 'meets'),
    [
        ((3.0, 1.0, 2.0), 4.0, GoalKind.AT_LEAST, 0.5, False),
        ((3.0, 9.0, 5.0, 6.0), 5.0, GoalKind.AT_LEAST, 1.1, True),
        ((0.0, 0.002, 0.0), 1e-3, GoalKind.AT_MOST, 0.0, True),
        ((0.004, 0.002, 0.003), 1e-3, GoalKind.AT_MOST, 3.0, False),
    ],
)
def test_measure_median_ratio_and_goal(
    samples: tuple[float, ...], goal: float, kind: GoalKind, ratio: float, meets: bool
) -> None:
    measure = Measure('x', 'x', 'u', samples, goal, kind)
    assert measure.goal_ratio == pytest.approx(ratio)
    assert measure.meets_goal is meets
    item = measure.as_dict()
    assert (item['min'], item['max']) == (min(samples), max(samples))
    assert item['goal_kind'] == kind.value


def test_measure_without_goal() -> None:
    item = Measure('x', 'x', 'u', (2.0,)).as_dict()
    assert (item['goal'], item['goal_kind'], item['goal_ratio'], item['meets_goal']) == (None, None, None, None)


def test_the_floor_ratio_is_the_composed_rate_over_the_floors_repeat_by_repeat(
    quick: tuple[dict[str, Any], Path],
) -> None:
    measures = quick[0]['measures']
    composed = measures['lockstep_composed_steps_per_s']['samples']
    floor = measures['rclpy_floor_steps_per_s']['samples']
    ratios = [c / f for c, f in zip(composed, floor, strict=True)]
    assert measures['lockstep_composed_floor_ratio']['samples'] == pytest.approx(ratios, rel=1e-12)
    assert measures['lockstep_composed_floor_ratio']['goal'] == 0.7
    through_dds = measures['lockstep_composed_dds_steps_per_s']['samples']
    assert measures['lockstep_composed_dds_floor_ratio']['samples'] == pytest.approx(
        [c / f for c, f in zip(through_dds, floor, strict=True)], rel=1e-12
    )


def test_the_floor_has_the_runs_nodes_and_topics_and_every_message_arrives() -> None:
    from riac_msgs_py.status import NodeName
    from riac_msgs_py.topics import RECORDED_TOPICS
    from riac_ros.studies.bench.rclpy_floor import TOPOLOGY, rclpy_floor_steps_per_second

    assert set(TOPOLOGY) == {name.value for name in NodeName} - {NodeName.BRIDGE.value}
    published = [topic for _, outputs in TOPOLOGY.values() for topic in outputs]
    assert sorted(published) == sorted(RECORDED_TOPICS)  # each recorded topic has one publisher, as in a run
    assert rclpy_floor_steps_per_second(300, 1024.0, timeout=60.0) > 0.0  # it finishes: every input came
