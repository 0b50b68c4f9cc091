"""The adaptive time-series compensator ATS (Chae, Kazemibidokhti and Ricles 2013).

ATS commands the actuator with a polynomial in the derivatives of the desired displacement,

    x_c[k] = a0 x_d[k] + a1 Dx_d[k] + a2 D^2 x_d[k],                         (ATS, Eq. 5)

and keeps the coefficients a = (a0, a1, a2) up to date online: they are the least-squares fit
of the commands already sent to the measured response that followed them,

    x_c[j] ~ a0 x_m[j] + a1 Dx_m[j] + a2 D^2 x_m[j],     j <= k - 1,         (ATS, Eq. 7-9)

the same relation read the other way: an actuator with amplitude ratio A and delay tau,
x_m(t) = A x_c(t - tau), has x_c(t) = x_m(t + tau) / A ~ (x_m + tau Dx_m + tau^2 D^2 x_m / 2) / A,
so a0 = 1 / A is the amplitude correction and a1 / a0 = tau the delay (:func:`ats_delay`).

Here D is the backward difference in time, D x[k] = (x[k] - x[k-1]) fs, so a1 is in s and a2 in
s^2; Newton's backward formula gives a1 = d / (A fs) and a2 = d (d + 1) / (2 A fs^2) for a delay of
d samples (:func:`start_coefficients`).  Two choices of this implementation, each said
in its key: the window is exponentially weighted (time constant ``ats.window``) rather than
rectangular, and x_c and x_m are both passed through the same second-order Butterworth low-pass
(``ats.filter_frequency``) before the fit, which leaves the linear relation between them intact
and keeps the LVDT noise (amplified by D^2) out of the regressors.  The fit is a ridge regression
toward the start coefficients (weight ``ats.excitation``^2 per sample of the window), so that
without excitation (the records' leading zeros) the coefficients stay where tuning put them.

References
----------
Y. Chae, K. Kazemibidokhti, J. M. Ricles, Adaptive time series compensator for delay
compensation of servo-hydraulic actuator systems for real-time hybrid simulation, Earthquake
Engineering and Structural Dynamics 42(11), 2013, 1697-1715.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from riac_msgs_py.compiled import kernel, warm_up
from riac_ros.control.compensators import pass_through_realization
from riac_ros.control.config import Compensator, ControllerConfig
from riac_ros.control.controller import INCREMENT, Controller, rate_limited
from riac_ros.control.inverse_compensation import Realization

#: Number of ATS coefficients (a0, a1, a2).
ORDER = 3

Vector = NDArray[np.float64]


def start_coefficients(delay: float, amplitude: float, sample_rate: float) -> NDArray[np.float64]:
    """(a0, a1, a2) of an actuator of amplitude ratio A and delay tau: (1, d / fs, d (d + 1) / (2 fs^2)) / A.

    d = tau fs, the delay in samples (Newton's backward formula, module docstring).
    """
    d = delay * sample_rate
    return np.array([1.0, d / sample_rate, d * (d + 1.0) / (2.0 * sample_rate**2)]) / amplitude


def ats_delay(coefficients: NDArray[np.float64], sample_rate: float) -> float:
    """The delay the coefficients compensate, a1 / a0, s."""
    return float(coefficients[1] / coefficients[0])


def ats_realization(config: ControllerConfig) -> Realization:
    """ATS with its start coefficients held (no update): (x_d, x_m) -> x_c, the state x_d[k-1], x_d[k-2]."""
    fs = config.sample_rate
    a0, a1, a2 = start_coefficients(config.ats_delay, config.ats_amplitude, fs) * np.array([1.0, fs, fs * fs])
    # per-sample coefficients: x_c = (a0 + a1 + a2) x_d[k] - (a1 + 2 a2) x_d[k-1] + a2 x_d[k-2]
    a = np.eye(2, k=-1)
    b = np.zeros((2, 2))
    b[0, 0] = 1.0
    return a, b, np.array([[-(a1 + 2.0 * a2), a2]]), np.array([[a0 + a1 + a2, 0.0]])


class AdaptiveTimeSeries(Controller):
    """ATS, stepped once per sample, with the rate limit of every variant.

    Parameters
    ----------
    config : ControllerConfig
        The ``ats.*`` keys, ``sample_rate`` and ``antiwindup.rate_limit``.

    Attributes
    ----------
    coefficients : ndarray
        The current (a0, a1, a2): 1, s, s^2 (see the module docstring).
    """

    def __init__(self, config: ControllerConfig) -> None:
        fs = config.sample_rate
        self._start = start_coefficients(config.ats_delay, config.ats_amplitude, fs)
        forgetting = float(np.exp(-1.0 / (config.ats_window * fs)))
        weight = config.ats_excitation**2 / (1.0 - forgetting)
        b, a = scipy.signal.butter(2, config.ats_filter_frequency, fs=fs)
        self._constants = np.array([fs, fs * fs, forgetting, weight, *b, *a])
        self._ridge_target = weight * self._start
        self.coefficients = self._start.copy()
        self._gram = np.zeros((ORDER, ORDER))
        self._moment = np.zeros(ORDER)
        self._history = np.zeros(_HISTORY_SIZE)
        self._scratch = np.zeros((ORDER, ORDER + 1))
        super().__init__([pass_through_realization()], Compensator.ATS, config.command_increment)
        #: What :func:`ats_step` is given before (x_d, x_m), in its order.
        self.arrays = (
            self._constants,
            self._ridge_target,
            self._history,
            self._gram,
            self._moment,
            self.coefficients,
            self._scratch,
            self._limit,
            self._gains[0],
        )
        warm_up(ats_step, self.arrays, 0.0, 0.0)

    def reset(self) -> None:
        """Back to rest and to the start coefficients, the fit emptied."""
        super().reset()
        self.coefficients[:] = self._start
        self._gram[:] = 0.0
        self._moment[:] = 0.0
        self._history[:] = 0.0

    def step(self, x_d: float, x_m: float) -> float:
        """x_c[k] from x_d[k], after the fit takes in (x_c[k-1], x_m[k-1]); never raises."""
        return ats_step(self.arrays, x_d, x_m)


# Entries of AdaptiveTimeSeries._constants (fs, fs^2, the forgetting factor, the ridge weight, then the
# low-pass's b0 b1 b2 a0 a1 a2) and ._history (x_d[k-1], x_d[k-2], the low-passed x_m[k-1], x_m[k-2],
# each filter's x[k-1], x[k-2], y[k-1], y[k-2], and the last command).
_FS, _FS2, _FORGETTING, _WEIGHT, _B0 = range(5)
_A1, _A2 = _B0 + 4, _B0 + 5
_DESIRED, _MEASURED, _FILTER_M, _FILTER_C, _LAST = 0, 2, 4, 8, 12
_HISTORY_SIZE = 13


@kernel
def ats_step(arrays: Any, x_d: float, x_m: float) -> float:
    """One sample of :class:`AdaptiveTimeSeries`: the fit's update (Eq. 7-9), then the command (Eq. 5).

    ``arrays`` are its ``arrays``: constants, ridge target, history, Gram matrix, moment, coefficients,
    scratch, the rate limit's state and (unused) gain.
    """
    constants, ridge_target, history, gram, moment, coefficients, scratch, limit, gain = arrays
    fs, fs2 = constants[_FS], constants[_FS2]
    c = _biquad(constants, history, _FILTER_C, history[_LAST])
    m = _biquad(constants, history, _FILTER_M, x_m)
    m1, m2 = history[_MEASURED], history[_MEASURED + 1]
    history[_MEASURED], history[_MEASURED + 1] = m, m1
    phi = (m, (m - m1) * fs, (m - 2.0 * m1 + m2) * fs2)
    lam, weight = constants[_FORGETTING], constants[_WEIGHT]
    for i in range(ORDER):
        for j in range(ORDER):
            gram[i, j] = gram[i, j] * lam + phi[i] * phi[j]
            scratch[i, j] = gram[i, j] + (weight if i == j else 0.0)
        moment[i] = moment[i] * lam + c * phi[i]
        scratch[i, ORDER] = moment[i] + ridge_target[i]
    _solve(scratch, coefficients)
    d1, d2 = history[_DESIRED], history[_DESIRED + 1]
    a0, a1, a2 = coefficients[0], coefficients[1], coefficients[2]
    u = a0 * x_d + a1 * fs * (x_d - d1) + a2 * fs2 * (x_d - 2.0 * d1 + d2)
    history[_DESIRED], history[_DESIRED + 1] = x_d, d1
    x_c = rate_limited(limit, u, gain, gain) if limit[INCREMENT] > 0.0 else u
    history[_LAST] = x_c
    return x_c


@kernel
def _biquad(constants: Vector, history: Vector, at: int, x: float) -> float:
    """One sample of the second-order low-pass; ``history[at:at + 4]`` holds x[k-1], x[k-2], y[k-1], y[k-2]."""
    x1, x2, y1, y2 = history[at], history[at + 1], history[at + 2], history[at + 3]
    b0, b1, b2 = constants[_B0], constants[_B0 + 1], constants[_B0 + 2]
    y = b0 * x + b1 * x1 + b2 * x2 - constants[_A1] * y1 - constants[_A2] * y2
    history[at], history[at + 1], history[at + 2], history[at + 3] = x, x1, y, y1
    return y


@kernel
def _solve(augmented: Vector, out: Vector) -> None:
    """``out`` = the solution of the square system ``augmented = [M | r]`` (Gaussian elimination, partial pivoting).

    ``augmented`` is overwritten.
    """
    n = augmented.shape[0]
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(augmented[i, k]) > abs(augmented[pivot, k]):
                pivot = i
        if pivot != k:
            for j in range(k, n + 1):
                augmented[k, j], augmented[pivot, j] = augmented[pivot, j], augmented[k, j]
        for i in range(k + 1, n):
            factor = augmented[i, k] / augmented[k, k]
            for j in range(k, n + 1):
                augmented[i, j] -= factor * augmented[k, j]
    for i in range(n - 1, -1, -1):
        total = augmented[i, n]
        for j in range(i + 1, n):
            total -= augmented[i, j] * out[j]
        out[i] = total / augmented[i, i]
