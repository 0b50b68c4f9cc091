"""The RIAC controller: its design (off the real-time path) and the streaming controller that runs it.

``design_controller(config)`` turns the plant G, the loop shape W and the
noise and delay figures into every block of paper Fig. 4:

1. Gc = W / G, the direct inverse (:mod:`riac_ros.control.inverse_compensation`);
2. Gd, the Glover-McFarlane robust stabilization of W (:mod:`riac_ros.control.loop_shaping`, Eq. 13-19);
3. K = -Gc Gd, minimal, in negative feedback u = K (x_d - x_m) (Gd of Eq. 19 is a
   positive-feedback controller), so that the loop is G K = -W Gd;
4. K(z): K discretized with Tustin's rule prewarped at the loop's gain crossover;
5. the Kalman filter on G(z), G discretized with a zero-order hold (:mod:`riac_ros.control.lqe`, Eq. 21-28);
6. the feed-forward K_a(z), alpha = Td fs (:mod:`riac_ros.control.feedforward`, Eq. 29-30, with its
   second-difference term).

Why Tustin, prewarped at the crossover: it maps the stable half plane onto the
unit disc, so a stable K stays stable and keeps its order; it adds no delay
(a zero-order hold of the controller adds half a sample, about 9 degrees of
phase at a 50 Hz crossover at 1024 Hz); and prewarping makes K(z) equal K(s)
exactly at the crossover, where the phase margin is decided.  The plant, whose
input really is held, is discretized with the zero-order hold, exact at the
samples.  :mod:`riac_ros.control.stability` checks the sampled loop: stable, with the
continuous design's bandwidth within 10 %.

Every variant (``compensator``) is one discrete state space from (x_d[i],
x_m[i-1]) to x_c[i]; :class:`Controller` steps it with one matrix product on
preallocated arrays, compiled (:func:`linear_step`).
With ``antiwindup.rate_limit`` set, it limits the command's rate to the
actuator's and conditions its states on the limited command
(:mod:`riac_ros.control.anti_windup`); the variants without feedback only rate-limit.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg

from riac_msgs_py.compiled import kernel, product, warm_up
from riac_msgs_py.errors import DesignError
from riac_ros.control.anti_windup import conditioning_gains
from riac_ros.control.compensators import (
    model_based_realization,
    pass_through_realization,
    polynomial_extrapolation_realization,
)
from riac_ros.control.config import Compensator, ControllerConfig
from riac_ros.control.feedforward import CHEN_RICLES_ORDER, feedforward_realization
from riac_ros.control.inverse_compensation import (
    Matrix,
    Realization,
    balanced,
    direct_inverse,
    frequency_scale,
    realization,
    relative_degree,
    scaled,
)
from riac_ros.control.loop_shaping import (
    CoprimeFactorSynthesis,
    check_realized_order,
    gain_crossover,
    ncf_synthesis,
)
from riac_ros.control.lqe import KalmanEstimator, estimator_realization, kalman_estimator

#: Variants whose blocks come from the H-infinity design.
FEEDBACK_VARIANTS = frozenset({Compensator.RIAC, Compensator.HINF, Compensator.HINF_LQE})


@dataclass(frozen=True)
class ControllerDesign:
    """Every block of a RIAC design; continuous systems in physical time (rad/s).

    Attributes
    ----------
    config : ControllerConfig
    time_scale : float
        w0 (rad/s): the synthesis ran in scaled time s' = s / w0.
    plant, loop_shape, inverse : control.StateSpace
        G(s), W(s) and Gc(s) = W / G.
    synthesis : CoprimeFactorSynthesis
        X, Z, gamma_min, gamma of Eq. 13-19 (in scaled time; gamma does not depend on it).
    robustifier : control.StateSpace
        Gd(s) of Eq. 19, a positive-feedback controller of W.
    feedback : control.StateSpace
        K(s) = -Gc Gd, minimal, negative feedback.
    crossover_frequency : float
        Gain crossover of the loop W Gd, Hz (Tustin's prewarp frequency).
    feedback_discrete, plant_discrete : control.StateSpace
        K(z) (Tustin, prewarped) and G(z) (zero-order hold) at the sample rate.
    estimator : KalmanEstimator
        The Kalman filter on G(z).
    """

    config: ControllerConfig
    time_scale: float
    plant: control.StateSpace
    loop_shape: control.StateSpace
    inverse: control.StateSpace
    synthesis: CoprimeFactorSynthesis
    robustifier: control.StateSpace
    feedback: control.StateSpace
    crossover_frequency: float
    feedback_discrete: control.StateSpace
    plant_discrete: control.StateSpace
    estimator: KalmanEstimator

    def realization(self, compensator: Compensator | str | None = None) -> Realization:
        """The steady-state discrete realization of a variant, (x_d, x_m) -> x_c."""
        return self.realizations(compensator)[-1]

    def realizations(self, compensator: Compensator | str | None = None) -> list[Realization]:
        """The realizations of a variant, step by step: those of a time-varying Kalman gain, then the steady one."""
        variant = Compensator(compensator or self.config.compensator)
        if variant not in FEEDBACK_VARIANTS:
            return [compensator_realization(self.config, variant)]
        k_d, alpha, estimators = self._feedback_blocks(variant)
        return [feedback_realization(k_d, alpha, estimator) for estimator in estimators]

    def conditioning_gains(self, compensator: Compensator | str | None = None) -> list[Matrix] | None:
        """The anti-windup gains L of a feedback variant, one per realization (:mod:`riac_ros.control.anti_windup`).

        None for the variants without feedback: they only rate-limit.
        """
        variant = Compensator(compensator or self.config.compensator)
        if variant not in FEEDBACK_VARIANTS:
            return None
        k_d, alpha, estimators = self._feedback_blocks(variant)
        return conditioning_gains(
            self.realizations(variant),
            model_input(k_d, alpha, estimators[-1]),
            self.config.antiwindup_tracking_time,
            self.config.sample_rate,
        )

    def make(self, compensator: Compensator | str | None = None) -> Controller:
        """A streaming controller of a variant (default: the configured ``compensator``), with its anti-windup."""
        variant = Compensator(compensator or self.config.compensator)
        if variant is Compensator.ATS:
            return adaptive_controller(self.config)
        increment = self.config.command_increment
        gains = self.conditioning_gains(variant) if increment > 0.0 else None
        return Controller(self.realizations(variant), variant, increment, gains)

    def _feedback_blocks(self, variant: Compensator) -> tuple[Realization, float | None, list[Realization | None]]:
        """K(z), alpha (None without the feed-forward) and the filter of each step (None without the LQE)."""
        use_lqe = variant is Compensator.HINF_LQE or (variant is Compensator.RIAC and self.config.lqe_enabled)
        alpha = self.config.alpha if variant is Compensator.RIAC and self.config.feedforward_enabled else None
        k_d = _matrices(self.feedback_discrete)
        if not use_lqe:
            return k_d, alpha, [None]
        gains = [*self.estimator.schedule, self.estimator.gain]
        return k_d, alpha, [estimator_realization(self.estimator, gain) for gain in gains]


class Controller:
    """A discrete linear controller, stepped once per sample: x_c[i] from x_d[i] and x_m[i-1].

    ``u = C s + D [x_d, x_m]``, ``s <- A s + B [x_d, x_m]``, done as one product of
    the preallocated matrix [[A, B], [C, D]] with the preallocated vector
    [s, x_d, x_m].  With a time-varying Kalman gain the matrix of step k is the
    k-th of a precomputed sequence, then the steady one.

    With a rate limit, x_c[i] = x_c[i-1] + clip(u - x_c[i-1], -increment, increment)
    and, on the steps where it acts, s <- s + L (x_c - u): the states conditioned
    on the limited command (:mod:`riac_ros.control.anti_windup`).  On the other steps x_c = u,
    computed by the same operations as without the limit.

    Parameters
    ----------
    realizations : sequence of (A, B, C, D)
        One per step from reset; the last one holds from then on.
    compensator : Compensator
        The variant, for the record.
    increment : float
        The largest change of x_c in one step, m (the rate limit times the sample period); 0 = no limit.
    gains : sequence of ndarray (n x 1), optional
        The conditioning gain L of each realization; None: the limit does not condition the states.

    Attributes
    ----------
    limited_steps : int
        Steps since :meth:`reset` on which the rate limit acted.
    """

    def __init__(
        self,
        realizations: Sequence[Realization],
        compensator: Compensator,
        increment: float = 0.0,
        gains: Sequence[Matrix] | None = None,
    ) -> None:
        self.compensator = compensator
        self.order = n = realizations[-1][0].shape[0]
        #: [[A, B], [C, D]] of each step from reset (the last one holds), and each one's conditioning gain L.
        self._schedule = np.ascontiguousarray([np.block([[a, b], [c, d]]) for a, b, c, d in realizations], dtype=float)
        self._gains = np.zeros((len(realizations), n))
        if gains is not None:
            self._gains[:] = [np.ravel(g) for g in gains]
        self._v = np.zeros(n + 2)
        self._w = np.zeros(n + 1)
        self._limit = np.zeros(LIMIT_SIZE)
        self._limit[INCREMENT] = increment
        self._limit[CONDITIONED] = 1.0 if gains is not None else 0.0
        #: What :func:`linear_step` is given before (x_d, x_m), in its order.
        self.arrays: tuple[Any, ...] = (self._schedule, self._gains, self._v, self._w, self._limit)
        warm_up(linear_step, self.arrays, 0.0, 0.0)
        self.reset()

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller's state s."""
        return self._v[: self.order].copy()

    @property
    def limited_steps(self) -> int:
        """Steps since :meth:`reset` on which the rate limit acted."""
        return int(self._limit[LIMITED_STEPS])

    def reset(self) -> None:
        """Back to rest: zero state and command, first gain of the schedule, no limited step."""
        self._v[:] = 0.0
        self._limit[LAST_COMMAND] = 0.0
        self._limit[LIMITED_STEPS] = 0.0
        self._limit[STEP] = 0.0

    def step(self, x_d: float, x_m: float) -> float:
        """x_c[i] from the desired x_d[i] and the measurement x_m[i-1]; no allocation, never raises."""
        return linear_step(self.arrays, x_d, x_m)


# Entries of Controller._limit: the last command x_c[i-1], the increment, whether the limit
# conditions the states (1.0) or not, the steps on which it acted, and the steps since reset.
LAST_COMMAND, INCREMENT, CONDITIONED, LIMITED_STEPS, STEP = range(5)
LIMIT_SIZE = 5


@kernel
def linear_step(arrays: Any, x_d: float, x_m: float) -> float:
    """One sample of :class:`Controller`: ``w = [[A, B], [C, D]] [s, x_d, x_m]``, then the rate limit.

    ``arrays`` are the controller's: schedule, gains, v, w, limit.  The matrix and gain are the step's
    of the schedule (the last one once it is over); ``v`` holds [s, x_d, x_m] and gets the next state.
    """
    schedule, gains, v, w, limit = arrays
    k = min(int(limit[STEP]), schedule.shape[0] - 1)
    limit[STEP] += 1.0
    n = v.shape[0] - 2
    v[n] = x_d
    v[n + 1] = x_m
    product(schedule[k], v, w)
    x_c = w[n]
    if limit[INCREMENT] > 0.0:
        x_c = rate_limited(limit, x_c, gains[k], w)
    v[:n] = w[:n]
    return x_c


@kernel
def rate_limited(limit: Matrix, u: float, gain: Matrix, next_state: Matrix) -> float:
    """The rate-limited command for ``u`` (``limit`` of :class:`Controller`, updated).

    Where the limit acts and conditions the states, ``next_state[:n] += L (x_c - u)``.
    """
    increment = limit[INCREMENT]
    low, high = limit[LAST_COMMAND] - increment, limit[LAST_COMMAND] + increment
    if low <= u <= high:
        limit[LAST_COMMAND] = u
        return u
    x_c = high if u > high else low
    if limit[CONDITIONED] > 0.0:
        for k in range(gain.shape[0]):
            next_state[k] += gain[k] * (x_c - u)
    limit[LIMITED_STEPS] += 1.0
    limit[LAST_COMMAND] = x_c
    return x_c


def design_controller(config: ControllerConfig) -> ControllerDesign:
    """Design every block of RIAC for ``config`` (see the module docstring).

    Raises
    ------
    DesignError
        When W / G is improper, G unstable, non-minimum phase or not strictly
        proper, the synthesis fails, or the loop crosses over above the Nyquist
        frequency; the message names the key to change, its value, the file that set it and the section.
    """
    with naming_the_file(config):
        return _design(config)


@contextlib.contextmanager
def naming_the_file(config: ControllerConfig) -> Iterator[None]:
    """Re-raise a :class:`DesignError` of one of ``config``'s keys naming its file, section and value."""
    try:
        yield
    except DesignError as exc:
        if exc.source is not None or exc.key not in config.settings():
            raise
        raise exc.located(config.source(exc.key), config.node_name, config.value(exc.key)) from None


def _design(config: ControllerConfig) -> ControllerDesign:
    """:func:`design_controller`'s work; its errors name the key only."""
    plant = (config.plant_numerator, config.plant_denominator)
    shape = (config.loop_shape_numerator, config.loop_shape_denominator)
    w0 = frequency_scale(*plant, *shape)
    inverse = direct_inverse(plant, shape, w0)
    if relative_degree(*plant) < 1:
        raise DesignError(
            'plant.numerator',
            'the plant must be strictly proper (more poles than zeros): the measurement of a step must not '
            'depend on the command of that same step',
        )
    shape_scaled = realization(*scaled(*shape, w0))
    check_realized_order(*shape, shape_scaled)
    synthesis = ncf_synthesis(*shape_scaled, config.gamma_factor)
    robustifier = control.ss(*synthesis.controller)
    feedback = control.minreal(-(control.ss(*inverse) * robustifier), verbose=False)
    feedback_scaled = balanced(feedback.A, feedback.B, feedback.C, feedback.D)
    crossover = gain_crossover(*scaled(*shape, w0), synthesis.controller) * w0
    nyquist = np.pi * config.sample_rate
    if crossover >= nyquist:
        raise DesignError(
            'loop_shape.numerator',
            f'the loop crosses over at {crossover / 2 / np.pi:.4g} Hz, above the Nyquist frequency '
            f'{config.sample_rate / 2:.4g} Hz: lower the gain of W or raise sample_rate',
        )
    scaled_period = w0 / config.sample_rate
    k_d = control.c2d(control.ss(*feedback_scaled), scaled_period, 'tustin', prewarp_frequency=crossover / w0)
    g_d = control.c2d(control.ss(*realization(*scaled(*plant, w0))), scaled_period, 'zoh')
    period = config.sample_period
    plant_discrete = control.ss(g_d.A, g_d.B, g_d.C, g_d.D, period)
    estimator = kalman_estimator(
        plant_discrete.A,
        plant_discrete.B,
        plant_discrete.C,
        config.lqe_process_noise,
        config.lqe_measurement_noise,
        time_varying=config.lqe_time_varying,
    )
    return ControllerDesign(
        config=config,
        time_scale=w0,
        plant=_physical(realization(*scaled(*plant, w0)), w0),
        loop_shape=_physical(shape_scaled, w0),
        inverse=_physical(inverse, w0),
        synthesis=synthesis,
        robustifier=_physical(synthesis.controller, w0),
        feedback=_physical(feedback_scaled, w0),
        crossover_frequency=crossover / (2.0 * np.pi),
        feedback_discrete=control.ss(k_d.A, k_d.B, k_d.C, k_d.D, period),
        plant_discrete=plant_discrete,
        estimator=estimator,
    )


def make_controller(config: ControllerConfig) -> Controller:
    """The configured variant, ready to step; the H-infinity design only when the variant uses it."""
    if config.compensator in FEEDBACK_VARIANTS:
        return _designed(config).make()
    with naming_the_file(config):
        if config.compensator is Compensator.ATS:
            return adaptive_controller(config)
        realization = compensator_realization(config, config.compensator)
    return Controller([realization], config.compensator, config.command_increment)


@functools.lru_cache(maxsize=8)
def _designed(config: ControllerConfig) -> ControllerDesign:
    """:func:`design_controller`, once per config in a process: a study runs one design on many rigs."""
    return design_controller(config)


def compensator_realization(config: ControllerConfig, compensator: Compensator) -> Realization:
    """The realization of a variant without the H-infinity design, from its own keys.

    ATS's is the one of its start coefficients, held (:func:`riac_ros.control.ats.ats_realization`);
    :func:`make_controller` gives it its online update.
    """
    fs = config.sample_rate
    if compensator is Compensator.INVERSE_COMPENSATION:
        return feedforward_realization(config.inverse_compensation_delay * fs, CHEN_RICLES_ORDER)
    if compensator is Compensator.POLYNOMIAL_EXTRAPOLATION:
        return polynomial_extrapolation_realization(
            config.polynomial_extrapolation_delay * fs, config.polynomial_extrapolation_order
        )
    if compensator is Compensator.MODEL_BASED:
        return model_based_realization(
            config.plant_numerator,
            config.plant_denominator,
            config.model_based_filter_frequency,
            config.model_based_feedback_gain,
            fs,
        )
    if compensator is Compensator.ATS:
        from riac_ros.control.ats import ats_realization  # ats builds on this module's Controller

        return ats_realization(config)
    if compensator is Compensator.NONE:
        return pass_through_realization()
    raise ValueError(f'{compensator} needs the H-infinity design: use design_controller(config).realization()')


def adaptive_controller(config: ControllerConfig) -> Controller:
    """ATS with its online coefficient update (:mod:`riac_ros.control.ats`)."""
    from riac_ros.control.ats import AdaptiveTimeSeries  # ats builds on this module's Controller

    return AdaptiveTimeSeries(config)


def feedback_realization(k_d: Realization, alpha: float | None, estimator: Realization | None) -> Realization:
    """Feed-forward, Kalman filter and K(z) as one state space from (x_d, x_m) to x_c (paper Fig. 4).

    State [p, s-, q]: p = x_d[k-1], x_d[k-2] of the feed-forward (when ``alpha`` is given,
    :func:`riac_ros.control.feedforward.feedforward_realization`), s- the filter's prediction
    (when ``estimator`` is given), q the state of K(z).  e = x_c' - y^ with x_c' the
    feed-forward's output (or x_d) and y^ the estimate (or x_m); x_c = u = C_K q + D_K e;
    the filter is fed u through :func:`model_input`.
    """
    a_k, b_k, c_k, d_k = k_d
    n_k = a_k.shape[0]
    if alpha is None:
        a_f, c_f, d_f = np.zeros((0, 0)), np.zeros((1, 0)), 1.0
    else:
        a_f, _, c_f, d_ff = feedforward_realization(alpha)
        d_f = float(d_ff[0, 0])
    n_f = c_f.shape[1]
    if estimator is None:
        a_e, b_y, c_e, d_y = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    else:
        a_e, b_e, c_e, d_e = estimator
        b_y, d_y = b_e[:, 1:], float(d_e[0, 1])
    n_e = a_e.shape[0]
    c_err = np.hstack([c_f, -c_e, np.zeros((1, n_k))])
    d_err = np.array([[d_f, -d_y]])
    c_u = d_k @ c_err + np.hstack([np.zeros((1, n_f + n_e)), c_k])
    d_u = d_k @ d_err
    a = scipy.linalg.block_diag(a_f, a_e, a_k)
    b = np.zeros((n_f + n_e + n_k, 2))
    if n_f:
        b[0, 0] = 1.0
    b[n_f : n_f + n_e, 1:] = b_y
    into_filter = model_input(k_d, alpha, estimator)
    into_feedback = np.vstack([np.zeros((n_f + n_e, 1)), b_k])
    return (
        a + into_filter @ c_u + into_feedback @ c_err,
        b + into_filter @ d_u + into_feedback @ d_err,
        c_u,
        d_u,
    )


def model_input(k_d: Realization, alpha: float | None, estimator: Realization | None) -> Matrix:
    """The column through which the Kalman filter of :func:`feedback_realization` takes the command (Eq. 23).

    Bd in the rows of the filter's state s-, zeros elsewhere (everywhere without the filter): the
    fixed part L0 of the anti-windup gain (:func:`riac_ros.control.anti_windup.conditioning_gain`).
    """
    n_f = 0 if alpha is None else feedforward_realization(alpha)[0].shape[0]
    b_u = np.zeros((0, 1)) if estimator is None else estimator[1][:, :1]
    return np.vstack([np.zeros((n_f, 1)), b_u, np.zeros((k_d[0].shape[0], 1))])


def _matrices(system: control.StateSpace) -> Realization:
    return (np.asarray(system.A), np.asarray(system.B), np.asarray(system.C), np.asarray(system.D))


def _physical(scaled_realization: Realization, w0: float) -> control.StateSpace:
    """A system of scaled time s' = s / w0 back in physical time: A, B times w0."""
    a, b, c, d = scaled_realization
    return control.ss(a * w0, b * w0, c, d)
