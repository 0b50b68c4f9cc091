"""What a run is judged by: error indices and counts, from its time histories alone.

The same function serves the offline engine, the ROS run and ``riac report BAG``, so the three
print the same keys computed the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from numerical_substructure.error_indices import (
    benchmark_indices,
    delay_by_cross_correlation,
    frequency_evaluation_index,
    paper_indices,
    rounded_as_the_benchmark,
)

FloatArray = NDArray[np.float64]

#: The summary's error indices, NaN where a run is too short (or still) for them to be defined.
INDEX_KEYS = ('J1', 'J2', 'J3', 'delay_ms', 'fei_amplitude', 'fei_delay_ms')


@dataclass
class RunHistory:
    """The time histories of one run, one row per step (SI units).

    ``floors`` holds each floor's displacement relative to the ground; ``saturated`` whether the
    actuator hit a limit in that step (unknown -> all False, with ``saturated_steps`` from the
    actuator's own count). ``controller_limited_steps`` counts the steps in which the controller's
    anti-windup limited its command's rate (None where the run did not report it).
    ``bag_recovered`` says that a ROS run's histories were recovered from a truncated bag, and
    ``bag_missing`` how many messages its metadata counts that were no longer in it.
    """

    sample_rate: float
    x_d: FloatArray
    x_c: FloatArray
    x_m: FloatArray
    f_e: FloatArray
    floors: FloatArray
    ground_acceleration: FloatArray | None = None
    x_piston: FloatArray | None = None
    v_piston: FloatArray | None = None
    f_true: FloatArray | None = None
    saturated: NDArray[np.bool_] | None = None
    saturation_counts: dict[str, int] = field(default_factory=dict)
    interlock: dict[str, object] = field(default_factory=dict)
    fault: str | None = None
    timing: dict[str, float] = field(default_factory=dict)
    controller_limited_steps: int | None = None
    bag_recovered: bool = False
    bag_missing: int = 0

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.x_d.shape[0])

    @property
    def time(self) -> FloatArray:
        """t_i = i / sample_rate."""
        return np.arange(self.steps) / self.sample_rate

    @property
    def saturated_steps(self) -> int:
        """Steps in which any actuator limit was active."""
        if self.saturated is not None:
            return int(np.count_nonzero(self.saturated))
        return int(self.saturation_counts.get('any', 0))


def summarize(history: RunHistory, reference_floors: FloatArray | None = None) -> dict[str, Any]:
    """The run's summary: paper J1-J3 (Eq. 40-42), delay, counts, peaks; benchmark J's with a reference.

    The error indices are NaN, and ``indices_undefined`` says why, for a run too short for them
    (a fault in its first steps) or whose x_d is all zeros.

    Parameters
    ----------
    history : RunHistory
        The run.
    reference_floors : array, optional
        Floor displacements of the all-numerical complete reference, same steps, for the
        benchmark's J4-J9 and the peak comparison.
    """
    summary: dict[str, Any] = dict.fromkeys(INDEX_KEYS, math.nan)
    try:
        indices = paper_indices(history.x_d, history.x_m)
        amplitude, fei_delay = frequency_evaluation_index(history.x_d, history.x_m, history.sample_rate)
        delay = delay_by_cross_correlation(history.x_d, history.x_m, history.sample_rate)
    except ValueError as exc:
        # A run that faulted in its first steps: its indices are undefined, the rest of the summary is not.
        summary['indices_undefined'] = str(exc)
    else:
        summary.update({'J1': indices['J1'], 'J2': indices['J2'], 'J3': indices['J3'], 'delay_ms': 1e3 * delay})
        summary.update({'fei_amplitude': amplitude, 'fei_delay_ms': 1e3 * fei_delay})
    summary.update(
        {
            'steps': history.steps,
            'duration_s': history.steps / history.sample_rate,
            'saturated_steps': history.saturated_steps,
            'saturation_counts': dict(history.saturation_counts),
            'interlock': dict(history.interlock),
            'controller_limited_steps': history.controller_limited_steps,
            'fault': history.fault,
            'peak_floor_displacement': np.max(np.abs(history.floors), axis=0, initial=0.0).tolist(),
            'peak_desired_displacement': float(np.max(np.abs(history.x_d), initial=0.0)),
            'peak_force': float(np.max(np.abs(history.f_e), initial=0.0)),
        }
    )
    if reference_floors is not None and 'indices_undefined' not in summary:
        try:
            summary.update(_against_the_reference(history, reference_floors))
        except ValueError as exc:  # a motionless reference (a record of zeros): J4-J9 are undefined
            summary['benchmark_undefined'] = str(exc)
    summary.update(history.timing)
    return summary


def _against_the_reference(history: RunHistory, reference_floors: FloatArray) -> dict[str, Any]:
    """The benchmark's J1-J9 and the peak floor errors against the complete reference (ValueError if it is still)."""
    benchmark = benchmark_indices(
        history.x_d, history.x_m, history.sample_rate, floors=history.floors, reference=reference_floors
    )
    reference_peaks = np.max(np.abs(reference_floors), axis=0)
    return {
        'benchmark': benchmark,
        'benchmark_rounded': rounded_as_the_benchmark(benchmark),
        'reference_peak_floor_displacement': reference_peaks.tolist(),
        'peak_floor_error': ((np.max(np.abs(history.floors), axis=0) - reference_peaks) / reference_peaks).tolist(),
    }
