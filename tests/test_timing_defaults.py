"""Real-time tolerances in sample periods: the watchdog and the lateness scale with the sample rate."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from actuator_sim.bridge.predictor import PredictorConfig
from riac_msgs_py.parameters import bundled_parameter_files, load_parameter_files, validated
from riac_msgs_py.runtime_parameters import LATE_FAULT_STEPS, TimingMode, input_timeout, with_runtime
from riac_ros.control.config import ControllerConfig


def values(mode: TimingMode, sample_rate: float, late_fault_steps: int, timeout: float = 5.0) -> dict[str, Any]:
    return {
        'timing.mode': mode.value,
        'sample_rate': sample_rate,
        'timing.late_fault_steps': late_fault_steps,
        'watchdog.timeout': timeout,
    }


def test_lockstep_waits_the_watchdog_timeout_whatever_the_rate() -> None:
    assert input_timeout(values(TimingMode.LOCKSTEP, 1024.0, 16)) == 5.0
    assert input_timeout(values(TimingMode.LOCKSTEP, 4096.0, 16)) == 5.0


@pytest.mark.parametrize('sample_rate', [512.0, 1024.0, 4096.0])
def test_real_time_waits_late_fault_steps_sample_periods(sample_rate: float) -> None:
    assert input_timeout(values(TimingMode.REALTIME, sample_rate, 64)) == 64 / sample_rate
    # twice the rate, half the time: the tolerance is a number of steps
    assert input_timeout(values(TimingMode.REALTIME, 2 * sample_rate, 64)) == pytest.approx(32 / sample_rate)
    # a shorter watchdog.timeout still wins
    assert input_timeout(values(TimingMode.REALTIME, sample_rate, 64, timeout=1e-3)) == 1e-3


def test_the_default_lateness_is_the_reference_targets_prediction_horizon() -> None:
    # A host late for more steps in a row than the target predicts has the target holding: a fault.
    assert PredictorConfig().predict_ticks == LATE_FAULT_STEPS


@pytest.mark.parametrize('path', bundled_parameter_files(), ids=lambda p: p.stem)
def test_a_bundled_files_real_time_watchdog_fires_within_the_targets_horizon(path: Path) -> None:
    # In real time a stalled host is noticed by the host no later than the reference target gives up on it
    # (N_p + N_h ticks), and a stall of half a second (issue 13) is always a fault.
    settings = validated(load_parameter_files([path]), with_runtime(ControllerConfig.schema()))
    settings['timing.mode'] = TimingMode.REALTIME.value
    timeout = input_timeout(settings)
    assert timeout <= PredictorConfig().horizon / settings['sample_rate']
    assert timeout < 0.5
