"""The step join (lockstep and real time) and the latency statistics of riac_msgs_py.step_join, without rclpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riac_msgs_py.step_join import LatencyStats, StepInputs, Values

STEPS = 40
#: The controller's join (DESIGN.md "Timing modes"): step i uses desired[i] and measured[i - 1].
OFFSETS = {'measured': -1}
INITIAL: dict[str, Values] = {'measured': (0.25,)}


def desired(step: int) -> Values:
    return (float(step), 10.0 * step)


def measured(step: int) -> Values:
    return (-float(step),)


def controller_inputs() -> StepInputs:
    return StepInputs('desired', OFFSETS, INITIAL)


def expected_step(step: int) -> dict[str, Values]:
    return {'desired': desired(step), 'measured': INITIAL['measured'] if step == 0 else measured(step - 1)}


def run_lockstep(inputs: StepInputs, arrivals: list[tuple[str, int]]) -> list[tuple[int, dict[str, Values]]]:
    """Put the arrivals one by one and take every step that is ready after each (as SteppedNode does)."""
    values = {'desired': desired, 'measured': measured}
    taken = []
    for name, step in arrivals:
        inputs.put(name, step, values[name](step))
        while inputs.lockstep_ready():
            step_taken = inputs.next_step
            taken.append((step_taken, inputs.take_lockstep()))
    return taken


def arrival_orders() -> dict[str, list[tuple[str, int]]]:
    desired_topic = [('desired', step) for step in range(STEPS)]
    measured_topic = [('measured', step) for step in range(STEPS)]
    interleaved = [arrival for pair in zip(desired_topic, measured_topic, strict=True) for arrival in pair]
    shuffled = [interleaved[i] for i in np.random.default_rng(7).permutation(len(interleaved))]
    return {
        'desired first': desired_topic + measured_topic,
        'measured first': measured_topic + desired_topic,
        'interleaved': interleaved,
        'measured one step ahead': [('measured', 0), *interleaved[:-1]],
        'shuffled': shuffled,
        'each topic reversed': desired_topic[::-1] + measured_topic[::-1],
    }


@pytest.mark.parametrize('order', sorted(arrival_orders()))
def test_lockstep_join_is_independent_of_the_arrival_order(order: str) -> None:
    inputs = controller_inputs()
    taken = run_lockstep(inputs, arrival_orders()[order])
    # measured[STEPS - 1] is the input of step STEPS, which never triggers.
    assert taken == [(step, expected_step(step)) for step in range(STEPS)]
    assert inputs.next_step == STEPS
    assert inputs.late_inputs == 0


def test_lockstep_waits_for_every_input_of_the_step() -> None:
    inputs = controller_inputs()
    assert not inputs.lockstep_ready()  # desired[0] missing; measured[-1] is the initial value
    inputs.put('desired', 0, desired(0))
    assert inputs.lockstep_ready()
    assert inputs.take_lockstep() == expected_step(0)
    inputs.put('desired', 1, desired(1))
    assert not inputs.lockstep_ready()  # measured[0] missing
    inputs.put('measured', 0, measured(0))
    assert inputs.lockstep_ready()


def test_offsets_and_initial_values() -> None:
    # Two steps back: steps 0 and 1 take the initial value, step n >= 2 takes force[n - 2].
    inputs = StepInputs('trigger', {'force': -2}, {'force': (1.0,)})
    assert inputs.offsets == {'force': -2, 'trigger': 0}
    taken = run_join(inputs, steps=5)
    assert [value['force'] for value in taken] == [(1.0,), (1.0,), (100.0,), (101.0,), (102.0,)]
    assert [value['trigger'] for value in taken] == [(0.0,), (1.0,), (2.0,), (3.0,), (4.0,)]


def run_join(inputs: StepInputs, steps: int) -> list[dict[str, Values]]:
    taken = []
    for step in range(steps):
        inputs.put('force', step, (100.0 + step,))
        inputs.put('trigger', step, (float(step),))
        while inputs.lockstep_ready():
            taken.append(inputs.take_lockstep())
    return taken


def test_realtime_take_counts_late_inputs_and_holds_the_last_value() -> None:
    inputs = controller_inputs()
    inputs.put('desired', 0, desired(0))
    assert inputs.take_realtime(0) == expected_step(0)
    inputs.put('measured', 0, measured(0))
    inputs.put('desired', 1, desired(1))
    assert inputs.take_realtime(1) == expected_step(1)
    assert inputs.late_inputs == 0
    inputs.put('desired', 2, desired(2))  # measured[1] is late
    assert inputs.take_realtime(2) == {'desired': desired(2), 'measured': measured(0)}
    assert inputs.late_inputs == 1
    inputs.put('desired', 3, desired(3))  # still late
    assert inputs.take_realtime(3)['measured'] == measured(0)
    assert inputs.late_inputs == 2
    for step in (1, 2, 3):
        inputs.put('measured', step, measured(step))
    inputs.put('desired', 4, desired(4))
    assert inputs.take_realtime(4) == expected_step(4)
    assert (inputs.late_inputs, inputs.next_step) == (2, 5)


def test_realtime_holds_the_newest_value_received() -> None:
    inputs = controller_inputs()
    inputs.put('measured', 5, measured(5))
    inputs.put('measured', 3, measured(3))  # an older one, after
    inputs.put('desired', 3, desired(3))
    # measured[2] is missing: the newest received (step 5) is held.
    assert inputs.take_realtime(3)['measured'] == measured(5)
    assert inputs.late_inputs == 1


def test_realtime_take_drops_the_values_of_its_step_and_before() -> None:
    inputs = controller_inputs()
    for step in range(6):
        inputs.put('measured', step, measured(step))
        inputs.put('desired', step, desired(step))
    inputs.take_realtime(3)  # desired[3], measured[2]
    assert (inputs.pending('desired'), inputs.pending('measured')) == (2, 3)  # desired[4, 5], measured[3, 4, 5]
    inputs.take_realtime(5)
    assert (inputs.pending('desired'), inputs.pending('measured')) == (0, 1)  # measured[5]: the input of step 6


def test_lockstep_take_leaves_nothing_pending() -> None:
    inputs = controller_inputs()
    run_lockstep(inputs, arrival_orders()['interleaved'])
    assert (inputs.pending('desired'), inputs.pending('measured')) == (0, 1)  # measured[STEPS - 1]


# --- latency statistics -------------------------------------------------------------------------


def nearest_rank_us(samples: np.ndarray) -> dict[str, float]:
    """The reference: numpy's nearest-rank percentiles, in microseconds."""
    p50, p90, p99 = np.percentile(samples, [50.0, 90.0, 99.0], method='nearest')
    return {'p50_us': 1e6 * p50, 'p90_us': 1e6 * p90, 'p99_us': 1e6 * p99, 'max_us': 1e6 * samples.max()}


def latencies(count: int) -> np.ndarray:
    return np.random.default_rng(3).lognormal(mean=math.log(40e-6), sigma=0.5, size=count)


def test_percentiles_are_numpys_nearest_rank() -> None:
    # 1001 samples: q (n - 1) is a whole number for q = 0.5, 0.9, 0.99, so no rounding convention enters.
    samples = latencies(1001)
    stats = LatencyStats()
    for seconds in samples:
        stats.add(float(seconds))
    assert stats.percentiles_us() == pytest.approx(nearest_rank_us(samples), rel=1e-15)


def test_ring_buffer_keeps_the_newest_samples() -> None:
    capacity = 65
    samples = latencies(4 * capacity + 7)
    stats = LatencyStats(capacity)
    for seconds in samples:
        stats.add(float(seconds))
    assert stats.percentiles_us() == pytest.approx(nearest_rank_us(samples[-capacity:]), rel=1e-15)


@pytest.mark.parametrize('count', [11, 65, 67, 131, 4 * 65 + 7])
@pytest.mark.parametrize('last', [1, 11, 33, 65])
def test_percentiles_of_the_newest_samples(count: int, last: int) -> None:
    # a status period's window, whether or not the ring buffer (65) has wrapped round; odd windows, so that
    # q (n - 1) is never an exact half and numpy's rounding convention does not enter
    samples = latencies(count)
    stats = LatencyStats(65)
    for seconds in samples:
        stats.add(float(seconds))
    assert stats.percentiles_us(last) == pytest.approx(nearest_rank_us(samples[-min(last, count) :]), rel=1e-15)


def test_percentiles_of_few_samples() -> None:
    stats = LatencyStats()
    assert all(math.isnan(value) for value in stats.percentiles_us().values())
    stats.add(2e-6)
    assert stats.percentiles_us() == pytest.approx({'p50_us': 2.0, 'p90_us': 2.0, 'p99_us': 2.0, 'max_us': 2.0})
    stats.add(4e-6)
    # closed form, n = 2: index int(q + 0.5) -> 1 for p50 (rounding up at the half), p90 and p99.
    assert stats.percentiles_us() == pytest.approx({'p50_us': 4.0, 'p90_us': 4.0, 'p99_us': 4.0, 'max_us': 4.0})
