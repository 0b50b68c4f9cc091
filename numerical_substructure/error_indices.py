"""How well the actuator tracked: the paper's J1-J3, the RTHS benchmark's J1-J9, delay and the FEI.

All take the desired displacement ``x_d`` and the measured one ``x_m`` as
equally long histories sampled at ``fs``; the tracking error is
``e = x_m - x_d``.  Delays are positive when ``x_m`` lags ``x_d``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray


class FrequencyEvaluation(NamedTuple):
    """The frequency evaluation index as an amplitude ratio and an equivalent delay (s)."""

    amplitude: float
    delay: float


def tracking_error(x_d: ArrayLike, x_m: ArrayLike) -> NDArray[np.float64]:
    """``e = x_m - x_d`` (m), after checking the two histories."""
    d, m = _pair(x_d, x_m)
    return m - d


def paper_indices(x_d: ArrayLike, x_m: ArrayLike) -> dict[str, float]:
    """The paper's error indices, Eq. 40-42.

    ``J1 = RMS(e) / RMS(x_d)`` (Eq. 40), ``J2 = RMS(e) / max|x_d|`` (Eq. 41),
    ``J3 = RMS(e)`` in m (Eq. 42), with ``e = x_m - x_d``.
    """
    d, m = _pair(x_d, x_m)
    rms_e = _rms(m - d)
    rms_d = _rms(d)
    if rms_d == 0.0:
        raise ValueError('x_d is all zeros: J1 and J2 (normalized by x_d) are undefined')
    return {'J1': rms_e / rms_d, 'J2': rms_e / float(np.max(np.abs(d))), 'J3': rms_e}


def delay_by_cross_correlation(x_d: ArrayLike, x_m: ArrayLike, fs: float, *, max_delay: float = 0.1) -> float:
    """Delay of x_m behind x_d (s) at the peak of their cross-correlation, to a fraction of a sample.

    The integer lag comes from the cross-correlation (FFT, normalized by the
    overlap) within ``+-max_delay``; the Pearson correlation of the overlapping
    parts at that lag and its neighbours is then fitted with a parabola, whose
    vertex gives the sub-sample delay.
    """
    import scipy.signal  # here, not at import: scipy.signal takes 2 s to import, and a node never needs it

    d, m = _pair(x_d, x_m)
    n = d.size
    max_lag = max(1, min(round(max_delay * fs), n - 3))
    full = scipy.signal.correlate(m - m.mean(), d - d.mean(), mode='full', method='fft')
    lags = np.arange(-max_lag, max_lag + 1)
    unbiased = full[lags + n - 1] / (n - np.abs(lags))
    rough = int(lags[np.argmax(unbiased)])
    near = [k for k in range(rough - 2, rough + 3) if abs(k) <= max_lag]
    pearson = [_lagged_pearson(d, m, k) for k in near]
    best = near[int(np.argmax(pearson))]
    if abs(best) == max_lag:
        return best / fs
    r_minus, r_zero, r_plus = (_lagged_pearson(d, m, k) for k in (best - 1, best, best + 1))
    curvature = r_minus - 2.0 * r_zero + r_plus
    offset = 0.5 * (r_minus - r_plus) / curvature if curvature < 0.0 else 0.0
    return (best + offset) / fs


def benchmark_indices(
    x_d: ArrayLike,
    x_m: ArrayLike,
    fs: float,
    *,
    floors: ArrayLike | None = None,
    reference: ArrayLike | None = None,
    max_lag: int = 50,
) -> dict[str, float]:
    """The evaluation criteria of the RTHS benchmark problem (Silva et al. 2020, ``F4_evaluation.m``).

    J1: delay (ms) at the largest Pearson correlation of ``x_m[k:]`` and
    ``x_d[:N-k]`` over the integer lags ``k = 0 .. max_lag - 1``;
    J2 = 100 std(x_m - x_d)/std(x_d); J3 = 100 max|x_m - x_d|/max|x_d| (%).
    With ``reference`` (N, 3), the all-numerical floor displacements: J4 and
    J5, NRMS (std-based) and peak error (%) of x_m against reference floor 1.
    With ``floors`` (N, 3) too, the hybrid run's floor displacements: J6, J7 the
    NRMS errors of floors 2 and 3, J8, J9 their peak errors (%).  Unlike the
    benchmark's script, nothing is rounded (:func:`rounded_as_the_benchmark` rounds as it does).
    """
    d, m = _pair(x_d, x_m)
    if np.std(d) == 0.0:
        raise ValueError('x_d is constant: the normalized indices are undefined')
    correlations = [_lagged_pearson(d, m, k) for k in range(min(max_lag, d.size - 2))]
    out = {
        'J1': 1000.0 * int(np.argmax(correlations)) / fs,
        'J2': _nrms(m - d, d),
        'J3': _peak(m - d, d),
    }
    if reference is not None:
        ref = _floors(reference, d.size, 'reference')
        out['J4'] = _nrms(m - ref[:, 0], ref[:, 0])
        out['J5'] = _peak(m - ref[:, 0], ref[:, 0])
        if floors is not None:
            hyb = _floors(floors, d.size, 'floors')
            out['J6'] = _nrms(hyb[:, 1] - ref[:, 1], ref[:, 1])
            out['J7'] = _nrms(hyb[:, 2] - ref[:, 2], ref[:, 2])
            out['J8'] = _peak(hyb[:, 1] - ref[:, 1], ref[:, 1])
            out['J9'] = _peak(hyb[:, 2] - ref[:, 2], ref[:, 2])
    return out


def rounded_as_the_benchmark(indices: dict[str, float]) -> dict[str, float]:
    """``indices`` of :func:`benchmark_indices` rounded as ``F4_evaluation.m`` does.

    ``J1 = round(10000 delay_s) / 10`` (ms, to 0.1 ms) and ``Jn = round(10000 ratio) / 100``
    (%, to 0.01 %), with MATLAB's ``round``: halves away from zero (Python's ``round`` takes
    halves to even).
    """

    def matlab_round(value: float) -> float:
        return math.copysign(math.floor(abs(value) + 0.5), value)

    return {
        key: matlab_round(10.0 * value) / 10.0 if key == 'J1' else matlab_round(100.0 * value) / 100.0
        for key, value in indices.items()
    }


def frequency_evaluation_index(
    x_d: ArrayLike, x_m: ArrayLike, fs: float, *, weight_power: float = 2.0, f_max: float | None = None
) -> FrequencyEvaluation:
    """The frequency evaluation index (FEI) of Guo, Chen, Xu and Sanchez (Smart Mater. Struct. 2014, 23:045042).

    The FRF ``X_m(f_j) / X_d(f_j)`` (FFT ratio) averaged over the bins
    ``0 < f_j <= f_max`` with weights ``|X_d(f_j)|^l`` (``l = weight_power``),
    ``FEI = sum(X_m/X_d |X_d|^l) / sum(|X_d|^l)``; the equivalent frequency
    ``f_eq = sum(|X_d|^l f_j) / sum(|X_d|^l)``.  Returns the amplitude ``|FEI|``
    and the equivalent delay ``-angle(FEI) / (2 pi f_eq)``, s.  With ``l = 2``
    FEI is the least-squares gain ``sum(X_m conj(X_d)) / sum(|X_d|^2)``; a large
    ``l`` tends to the ratio at the dominant frequency.  The form as stated in
    the HSCAM toolbox (Riascos Gonzalez, Ou and Dyke 2014); valid for delays
    under half a period of ``f_eq`` (the phase wraps beyond).
    """
    d, m = _pair(x_d, x_m)
    X_d, X_m, f, weights = _weighted_spectrum(d, m, fs, weight_power, f_max)
    mask = weights > 0.0
    fei = complex(np.sum(X_m[mask] / X_d[mask] * weights[mask]) / np.sum(weights))
    f_eq = float(np.sum(weights * f) / np.sum(weights))
    return FrequencyEvaluation(abs(fei), -float(np.angle(fei)) / (2.0 * np.pi * f_eq))


def equivalent_frequency(x_d: ArrayLike, fs: float, *, weight_power: float = 2.0, f_max: float | None = None) -> float:
    """``f_eq`` of :func:`frequency_evaluation_index`, Hz: the |X_d|^l-weighted mean frequency."""
    d = np.asarray(x_d, dtype=float).reshape(-1)
    _, _, f, weights = _weighted_spectrum(d, d, fs, weight_power, f_max)
    return float(np.sum(weights * f) / np.sum(weights))


def _weighted_spectrum(
    d: NDArray[np.float64], m: NDArray[np.float64], fs: float, weight_power: float, f_max: float | None
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
    if not weight_power > 0.0:
        raise ValueError(f'weight_power = {weight_power!r}: expected a positive power')
    f = np.asarray(np.fft.rfftfreq(d.size, 1.0 / fs), dtype=np.float64)
    band = (f > 0.0) & (f <= (fs / 2.0 if f_max is None else f_max))
    X_d, X_m = np.fft.rfft(d)[band], np.fft.rfft(m)[band]
    weights = np.abs(X_d) ** weight_power
    if not np.sum(weights) > 0.0:
        raise ValueError('x_d has no spectral content in the band: the FEI is undefined')
    return X_d, X_m, f[band], weights


def _pair(x_d: ArrayLike, x_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    d = np.asarray(x_d, dtype=float).reshape(-1)
    m = np.asarray(x_m, dtype=float).reshape(-1)
    if d.shape != m.shape:
        raise ValueError(f'x_d has {d.size} samples but x_m has {m.size}')
    if d.size < 3:
        raise ValueError(f'{d.size} samples: need at least 3')
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(m))):
        raise ValueError('x_d or x_m has a value that is not finite')
    return d, m


def _floors(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] < 3:
        raise ValueError(f'{name} must be (N, 3) floor displacements with N = {n}, got shape {arr.shape}')
    return arr


def _lagged_pearson(d: NDArray[np.float64], m: NDArray[np.float64], k: int) -> float:
    n = d.size
    a, b = (m[k:], d[: n - k]) if k >= 0 else (m[: n + k], d[-k:])
    a, b = a - a.mean(), b - b.mean()
    denominator = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    return float(np.dot(a, b)) / denominator if denominator > 0.0 else 0.0


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _nrms(error: NDArray[np.float64], signal: NDArray[np.float64]) -> float:
    return 100.0 * float(np.std(error)) / _nonzero(float(np.std(signal)), 'standard deviation')


def _peak(error: NDArray[np.float64], signal: NDArray[np.float64]) -> float:
    return 100.0 * float(np.max(np.abs(error))) / _nonzero(float(np.max(np.abs(signal))), 'peak')


def _nonzero(norm: float, what: str) -> float:
    """``norm`` of the signal an index is normalized by; ValueError when it is zero (a motionless reference)."""
    if norm == 0.0:
        raise ValueError(f'the reference signal has zero {what}: the benchmark index normalized by it is undefined')
    return norm
