"""The target's tick: fresh, predicted (polynomial extrapolation), held, fault, and the blended correction."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from actuator_sim.bridge.predictor import CommandPredictor, PredictorConfig, TickKind, lagrange


def test_lagrange_is_exact_on_polynomials_of_its_degree() -> None:
    # closed form: a quadratic through three points is itself; one step ahead 3 x_n - 3 x_{n-1} + x_{n-2}
    points = tuple((s, 2.0 - 0.5 * s + 0.25 * s * s) for s in (4, 5, 6))
    assert lagrange(points, 9) == pytest.approx(2.0 - 4.5 + 0.25 * 81)
    assert lagrange(points, 7) == pytest.approx(3 * points[2][1] - 3 * points[1][1] + points[0][1])


def test_every_tick_fresh_when_the_commands_come_in_time() -> None:
    predictor = CommandPredictor(PredictorConfig())
    commands = 0.002 * np.sin(np.arange(100) / 10)
    for step, x_c in enumerate(commands):
        predictor.push(step, float(x_c))
        assert predictor.tick(step) == (float(x_c), TickKind.FRESH)
    assert predictor.counts[TickKind.FRESH] == 100
    assert not predictor.correcting


def test_predict_then_hold_then_fault_at_the_stated_horizons() -> None:
    config = PredictorConfig(order=1, predict_ticks=3, hold_ticks=2, correct_ticks=4)
    predictor = CommandPredictor(config)
    for step in range(5):
        predictor.push(step, 0.001 * step)
        predictor.tick(step)
    kinds = [predictor.tick(step) for step in range(5, 12)]
    # linear extrapolation (order 1) of x = 0.001 s for h = 1..3, then held at h = 3's value, then fault
    assert [k for _, k in kinds] == [TickKind.PREDICTED] * 3 + [TickKind.HELD] * 2 + [TickKind.FAULT] * 2
    assert [x for x, _ in kinds[:5]] == pytest.approx([0.005, 0.006, 0.007, 0.007, 0.007])
    assert config.horizon == 5


def test_a_late_command_is_blended_in_without_a_jump() -> None:
    config = PredictorConfig(order=0, predict_ticks=10, hold_ticks=10, correct_ticks=4, max_step=0.01)
    predictor = CommandPredictor(config)
    predictor.push(0, 0.0)
    assert predictor.tick(0) == (0.0, TickKind.FRESH)
    assert predictor.tick(1) == (0.0, TickKind.PREDICTED)  # order 0: the last command
    predictor.push(1, 0.004)  # late: the tick of step 1 has passed
    predictor.push(2, 0.004)
    out = [predictor.tick(step)[0] for step in range(2, 7)]
    # offset e = 0 - 0.004 blended away over 4 ticks: 0.004 + e (4 - j) / 4, j = 1..4
    assert out == pytest.approx([0.001, 0.002, 0.003, 0.004, 0.004])
    assert not predictor.correcting


def test_stale_commands_are_ignored_and_a_lost_one_is_interpolated() -> None:
    predictor = CommandPredictor(PredictorConfig(order=1))
    assert predictor.push(0, 0.0)
    assert predictor.push(2, 0.002)
    assert not predictor.push(1, 0.5)  # older than the newest: stale
    predictor.tick(0)
    x, kind = predictor.tick(1)  # lost between two that came
    assert (x, kind) == (pytest.approx(0.001), TickKind.PREDICTED)


@pytest.mark.parametrize(('field', 'value'), [('order', 4), ('predict_ticks', 0), ('correct_ticks', 0)])
def test_bad_config_is_refused_naming_the_field(field: str, value: int) -> None:
    with pytest.raises(ValueError, match=field):
        PredictorConfig(**{field: value})


def test_no_tick_before_a_command() -> None:
    with pytest.raises(RuntimeError):
        CommandPredictor(PredictorConfig()).tick(0)


def test_a_prediction_never_moves_faster_than_max_step() -> None:
    # a quadratic through a sharp turn extrapolates far (closed form: 3 * 0.001 - 3 * 0 + 0 = 0.003 at h = 1)
    predictor = CommandPredictor(PredictorConfig(order=2, max_step=0.0005))
    for step, x_c in enumerate((0.0, 0.0, 0.001)):
        predictor.push(step, x_c)
        predictor.tick(step)
    out = [predictor.tick(step)[0] for step in range(3, 8)]
    assert out == pytest.approx([0.0015, 0.002, 0.0025, 0.003, 0.0035])


def test_a_late_safe_stop_ramp_is_held_never_run_past_its_safe_position() -> None:
    # The host's ramp x = 0.004 - 0.001 s toward 0 comes two ticks late, packet by packet. Extrapolated
    # (order 1) the target would pass 0; from the first ramp command on it holds the newest one instead.
    def run(stop: bool) -> list[float]:
        predictor = CommandPredictor(PredictorConfig(order=1, predict_ticks=16, hold_ticks=16, correct_ticks=1))
        outputs = []
        for step in range(5):
            if stop and step == 1:
                predictor.stop_extrapolating(math.inf)
            predictor.push(step, 0.004 - 0.001 * step)
            outputs += [predictor.tick(2 * step + k)[0] for k in (0, 1)]  # the host at half the target's rate
        outputs += [predictor.tick(10 + k)[0] for k in range(5)]  # the END command (0.0) came last
        return outputs

    extrapolated, held = run(stop=False), run(stop=True)
    assert min(extrapolated) < -0.001  # the ramp run past zero
    assert min(held) == 0.0
    assert held[-1] == 0.0
    assert all(b <= a for a, b in itertools.pairwise(held))  # monotone onto the safe position


def test_a_safe_stop_ramp_closes_the_predictions_gap_no_faster_than_the_ramp_moves() -> None:
    # The host stalls after x = 0.001 s (steps 0-3); the target predicts on to 0.007 at tick 7. The
    # host then ramps from its own last command, 0.003, down 0.0005 a step to 0, one packet a tick.
    # A blend over 8 ticks would add 0.0045 / 8 a tick to the ramp's 0.0005; the slew moves at most
    # the settle step (0.0002) on the first ramp tick, then the ramp's own step (0.0005), so it
    # ends at 0, 0.0045 m late: 0.007 - 0.0002 - 13.6 * 0.0005 = 0 on the 15th tick.
    predictor = CommandPredictor(PredictorConfig(order=1, predict_ticks=16, hold_ticks=16, correct_ticks=8))
    for step in range(4):
        predictor.push(step, 0.001 * step)
        predictor.tick(step)
    stalled = [predictor.tick(step)[0] for step in range(4, 8)]
    assert stalled == pytest.approx([0.004, 0.005, 0.006, 0.007])
    predictor.stop_extrapolating(0.0002)
    outputs = [stalled[-1]]
    for k, step in enumerate(range(4, 40)):
        if step <= 9:
            predictor.push(step, 0.003 - 0.0005 * (step - 3))
        outputs.append(predictor.tick(8 + k)[0])
    moves = np.diff(outputs)
    assert np.max(np.abs(moves)) <= 0.0005 * (1 + 1e-9)
    assert np.all(moves <= 0.0)
    assert outputs[-1] == 0.0
    assert np.argmax(np.array(outputs) == 0.0) == 15
    assert not predictor.correcting


def test_a_slow_safe_stop_ramp_is_closed_at_the_targets_settle_step() -> None:
    # The host's ramp moves 0.00001 a step, slower than the target's settle step of 0.0001: the
    # prediction's 0.001 gap closes at the settle step, and the output then follows the ramp.
    predictor = CommandPredictor(PredictorConfig(order=0, predict_ticks=4, hold_ticks=64))
    predictor.push(0, 0.002)
    predictor.tick(0)
    predictor.stop_extrapolating(0.0001)
    outputs = [0.002]
    for step in range(1, 40):
        predictor.push(step, 0.001 - 0.00001 * step)
        outputs.append(predictor.tick(step)[0])
    moves = -np.diff(outputs)
    assert np.max(moves) == pytest.approx(0.0001)
    gap_closed = int(np.argmax(np.isclose(outputs, 0.001 - 0.00001 * np.arange(40))))
    assert 9 <= gap_closed <= 12  # (0.002 - 0.001) / (0.0001 - 0.00001) ticks, to the tick
    assert outputs[gap_closed:] == pytest.approx((0.001 - 0.00001 * np.arange(40))[gap_closed:])


def test_a_correction_keeps_the_pace_of_commands_faster_than_the_prediction_bound() -> None:
    # Commands move 0.002 a step; the bound on extrapolation is 0.001 a tick. A host late at every
    # third tick restarts the blend each time: a correction bounded by 0.001 alone would lose 0.001 a
    # tick on the commands for as long as that goes on. Bounded by 0.001 plus the commands' own step,
    # the output catches up with them and stays within a prediction's error.
    predictor = CommandPredictor(PredictorConfig(order=1, correct_ticks=4, max_step=0.001))
    outputs, commands = [], []
    for step in range(60):
        x_c = 0.002 * step
        commands.append(x_c)
        if step % 3 != 1:  # the command of every third step comes after its tick
            predictor.push(step, x_c)
        outputs.append(predictor.tick(step)[0])
        if step % 3 == 1:
            predictor.push(step, x_c)
    gap = np.abs(np.array(outputs) - np.array(commands))
    assert predictor.correcting  # corrections still follow one another at the end
    assert gap[-30:].max() <= 0.001 + 1e-12  # a predicted tick's error, no lag growing by 0.001 a tick
