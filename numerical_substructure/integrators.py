"""Integrators of the numerical substructure (paper Eq. 1) with the trial/commit split RTHS needs.

At step i (paper section 2.1) the integrator first gives, explicitly, the
displacement the specimen must see, ``x_d[i] = trial(a_g[i])``; the actuator
imposes it, the load cell measures ``f_e[i]``, and ``commit(f_e[i])`` completes
step i with that force.  Three schemes, chosen by one parameter:

``cr``
    Chen and Ricles (2008), explicit and unconditionally stable for linear
    systems: ``x[i+1] = x[i] + dt v[i] + dt^2 alpha a[i]``,
    ``v[i+1] = v[i] + dt alpha a[i]``, ``alpha = 4 (4M + 2 dt C + dt^2 K)^-1 M``,
    and ``a[i]`` from Eq. 1 with ``a_g[i]`` and ``f_e[i]``.  The default.  Its
    displacements follow the two-step recurrence of the average-acceleration
    method (same poles, second order); its velocity is the backward difference
    ``(x[i] - x[i-1]) / dt`` (first order as the velocity at t_i), and a start
    with non-zero acceleration adds a first-order error (``x[1]`` misses
    ``dt^2 a[0] / 2``); RTHS starts from rest, where neither matters much.
``newmark``
    Newmark average acceleration (gamma = 1/2, beta = 1/4) in the
    operator-splitting form of Nakashima et al. (1990), as RTHS and
    pseudo-dynamic labs run it: the explicit predictor
    ``x~ = x + dt v + dt^2 (1/2 - beta) a``, ``v~ = v + dt (1 - gamma) a`` is
    imposed (``x_d = Gamma . x~``); with the measured ``f_e`` the frame part is
    solved implicitly, ``(M + gamma dt C + beta dt^2 K) a = -M iota a_g - Gamma f_e
    - C v~ - K x~``, and corrected, ``x = x~ + beta dt^2 a``, ``v = v~ + gamma dt a``.
    The specimen force enters explicitly (its stiffness is not in the implicit
    matrix); the numerical frame is integrated unconditionally stably.
``zoh``
    Exact discretization of Eq. 1 with ``a_g`` and ``f_e`` held over each step
    (``scipy.linalg.expm``): ``s[i+1] = Phi s[i] + Gamma_d [a_g[i], f_e[i]]``.
    Exact for held inputs (first order for smooth ones: the hold lags by dt/2).

For a linear frame each scheme is one affine map from ``(x~[i], v~[i], a_g[i],
f_e[i])`` to ``(x~[i+1], v~[i+1])`` (the amplification matrix of the scheme);
it is built once from the equations above and then every step is one 8 x 8
matrix-vector product for three floors, with no allocation (about 1 us).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from numerical_substructure.structure import Frame
from riac_msgs_py.compiled import kernel, product, warm_up

FloatArray = NDArray[np.float64]

#: Newmark average-acceleration constants.
NEWMARK_GAMMA = 0.5
NEWMARK_BETA = 0.25


class IntegratorKind(StrEnum):
    """The integration schemes, by their parameter value."""

    CR = 'cr'
    NEWMARK = 'newmark'
    ZOH = 'zoh'


#: The values the ``integrator`` parameter accepts.
INTEGRATOR_KINDS = tuple(kind.value for kind in IntegratorKind)


@dataclass(frozen=True, eq=False)
class StepMaps:
    """One integrator as linear maps on ``s = [x~, v~, a_g, f_e]`` (length 2n + 2).

    Attributes
    ----------
    advance : ndarray, shape (2n + 2, 2n + 2)
        ``s[i] -> [x~[i+1], v~[i+1], x_d[i+1], v_d[i+1]]``.
    committed : ndarray, shape (3n, 2n + 2)
        ``s[i] -> [x[i], v[i], a[i]]``, the accepted floor state of step i.
    advance_first, committed_first : ndarray
        The same for step 0, which starts from the exact initial conditions.
    """

    advance: NDArray[np.float64]
    committed: NDArray[np.float64]
    advance_first: NDArray[np.float64]
    committed_first: NDArray[np.float64]


@dataclass(frozen=True)
class Response:
    """Histories of a run, one row per step (t_i = i dt).

    ``x``, ``v``, ``a`` (N, n) are the committed floor responses; ``x_d``, ``v_d``
    (N,) what was imposed on the specimen at each step; ``a_g``, ``f_e`` the inputs.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    v: NDArray[np.float64]
    a: NDArray[np.float64]
    x_d: NDArray[np.float64]
    v_d: NDArray[np.float64]
    a_g: NDArray[np.float64]
    f_e: NDArray[np.float64]


class IntegratorSettings(Protocol):
    """What :func:`make_integrator` reads from a configuration (``SubstructureConfig``)."""

    @property
    def frame(self) -> Frame: ...
    @property
    def sample_rate(self) -> float: ...
    @property
    def integrator(self) -> str: ...


def _equilibrium(frame: Frame, effective: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows giving ``a`` from ``s``: ``effective^-1 (-K x - C v - M iota a_g - Gamma f_e)`` (Eq. 1)."""
    rhs = np.hstack([-frame.K, -frame.C, -(frame.M @ frame.influence)[:, None], -frame.damper_direction[:, None]])
    return np.asarray(np.linalg.solve(effective, rhs))


def _identity_rows(n: int) -> NDArray[np.float64]:
    return np.hstack([np.eye(2 * n), np.zeros((2 * n, 2))])


def _with_specimen_rows(frame: Frame, next_state: NDArray[np.float64]) -> NDArray[np.float64]:
    n = frame.n_dof
    gamma = frame.damper_direction
    return np.vstack([next_state, gamma @ next_state[:n], gamma @ next_state[n:]])


def _predictor_maps(
    frame: Frame, predictor: NDArray[np.float64], committed: NDArray[np.float64], committed_first: NDArray[np.float64]
) -> StepMaps:
    return StepMaps(
        _with_specimen_rows(frame, predictor @ committed),
        committed,
        _with_specimen_rows(frame, predictor @ committed_first),
        committed_first,
    )


def cr_maps(frame: Frame, dt: float) -> StepMaps:
    """The CR algorithm (Chen and Ricles 2008, J. Eng. Mech. 134(8):676-683)."""
    n = frame.n_dof
    I = np.eye(n)
    alpha = 4.0 * np.linalg.solve(4.0 * frame.M + 2.0 * dt * frame.C + dt**2 * frame.K, frame.M)
    committed = np.vstack([_identity_rows(n), _equilibrium(frame, frame.M)])
    predictor = np.block([[I, dt * I, dt**2 * alpha], [np.zeros((n, n)), I, dt * alpha]])
    return _predictor_maps(frame, predictor, committed, committed)


def newmark_maps(frame: Frame, dt: float) -> StepMaps:
    """Newmark average acceleration, operator-splitting form (Nakashima, Ishii and Suzuki 1990)."""
    n = frame.n_dof
    I = np.eye(n)
    beta, gamma = NEWMARK_BETA, NEWMARK_GAMMA
    accel = _equilibrium(frame, frame.M + gamma * dt * frame.C + beta * dt**2 * frame.K)
    corrected = _identity_rows(n) + np.vstack([beta * dt**2 * accel, gamma * dt * accel])
    committed = np.vstack([corrected, accel])
    committed_first = np.vstack([_identity_rows(n), _equilibrium(frame, frame.M)])
    predictor = np.block([[I, dt * I, dt**2 * (0.5 - beta) * I], [np.zeros((n, n)), I, dt * (1.0 - gamma) * I]])
    return _predictor_maps(frame, predictor, committed, committed_first)


def zoh_maps(frame: Frame, dt: float) -> StepMaps:
    """Exact zero-order-hold discretization of Eq. 1 (inputs a_g, f_e held over the step)."""
    n = frame.n_dof
    A, B = frame.state_space()
    augmented = np.zeros((2 * n + 2, 2 * n + 2))
    augmented[: 2 * n, : 2 * n] = A
    augmented[: 2 * n, 2 * n :] = B
    transition = scipy.linalg.expm(augmented * dt)[: 2 * n]
    committed = np.vstack([_identity_rows(n), _equilibrium(frame, frame.M)])
    advance = _with_specimen_rows(frame, transition)
    return StepMaps(advance, committed, advance, committed)


#: Integrator kind -> builder of its step maps.
STEP_MAPS: Mapping[IntegratorKind, Callable[[Frame, float], StepMaps]] = {
    IntegratorKind.CR: cr_maps,
    IntegratorKind.NEWMARK: newmark_maps,
    IntegratorKind.ZOH: zoh_maps,
}


class Integrator:
    """A streaming integrator of Eq. 1: ``reset()``, then per step ``trial(a_g)`` and ``commit(f_e)``.

    Parameters
    ----------
    frame : Frame
        The numerical substructure.
    dt : float
        Step, s (1 / sample_rate).
    kind : IntegratorKind or str
        ``'cr'`` (default), ``'newmark'`` or ``'zoh'``.

    ``x_d`` and ``v_d`` are what the specimen is imposed at the current step: after
    ``trial(a_g[i])``, step i's.
    """

    def __init__(self, frame: Frame, dt: float, kind: IntegratorKind | str = IntegratorKind.CR) -> None:
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt = {dt!r}: expected a positive step in seconds')
        self.frame = frame
        self.dt = float(dt)
        self.kind = IntegratorKind(kind)
        self.maps = STEP_MAPS[self.kind](frame, self.dt)
        n = frame.n_dof
        self._n = n
        self._i_ag = 2 * n
        self._s = np.zeros(2 * n + 2)
        self._previous = np.zeros(2 * n + 2)
        self._x0 = np.zeros(n)
        self._v0 = np.zeros(n)
        self._specimen = np.zeros(_SPECIMEN_SIZE)
        self._committed_rows = np.ascontiguousarray(self.maps.committed)
        self._committed_first = np.ascontiguousarray(self.maps.committed_first)
        self._state = np.zeros(3 * n)
        #: The maps from the committed s to the floors' displacements: of step 0, and of the steps after it.
        self.floor_maps = (self._committed_first[:n], self._committed_rows[:n])
        #: What :func:`integrator_commit` is given before the force: the maps and the state, in its order.
        self.arrays = (
            np.ascontiguousarray(self.maps.advance_first),
            np.ascontiguousarray(self.maps.advance),
            self._s,
            self._previous,
            np.zeros(2 * n + 2),
            self._specimen,
        )
        warm_up(integrator_commit, self.arrays, 0.0)
        warm_up(product, self._committed_rows, self._previous, self._state)
        self.reset()

    @property
    def x_d(self) -> float:
        """Displacement imposed on the specimen at the current step, m."""
        return float(self._specimen[X_D])

    @property
    def v_d(self) -> float:
        """Velocity imposed on the specimen at the current step, m/s."""
        return float(self._specimen[V_D])

    @property
    def steps(self) -> int:
        """Committed steps since the last reset."""
        return int(self._specimen[STEPS])

    def reset(self, x0: ArrayLike | None = None, v0: ArrayLike | None = None) -> None:
        """Start again at t = 0 from rest, or from floor displacements x0 (m) and velocities v0 (m/s)."""
        n = self._n
        self._x0 = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(n)
        self._v0 = np.zeros(n) if v0 is None else np.array(v0, dtype=float).reshape(n)
        self._s[:] = 0.0
        self._s[:n] = self._x0
        self._s[n : 2 * n] = self._v0
        self._previous[:] = 0.0
        gamma = self.frame.damper_direction
        self._specimen[X_D] = float(gamma @ self._x0)
        self._specimen[V_D] = float(gamma @ self._v0)
        self._specimen[STEPS] = 0.0

    def trial(self, a_g: float) -> float:
        """Step i's displacement of the specimen DOF, x_d[i] (m), explicit; a_g[i] in m/s^2."""
        self._s[self._i_ag] = a_g
        return float(self._specimen[X_D])

    def commit(self, f_e: float) -> None:
        """Accept step i with the specimen's measured restoring force f_e[i] (N)."""
        integrator_commit(self.arrays, f_e)

    def committed_state(self) -> NDArray[np.float64]:
        """[x, v, a] of the last committed step in one array of 3n, by one product (the node's step).

        The array is the integrator's own, overwritten at the next call: copy what is kept.
        """
        steps = self.steps
        out = self._state
        if steps == 0:
            n = self._n
            out[:n], out[n : 2 * n], out[2 * n :] = self._x0, self._v0, 0.0
        else:
            product(self._committed_first if steps == 1 else self._committed_rows, self._previous, out)
        return out

    def _committed(self, part: int) -> NDArray[np.float64]:
        """Part 0, 1, 2 (x, v, a) of the last committed step (a copy)."""
        n = self._n
        return self.committed_state()[part * n : (part + 1) * n].copy()

    @property
    def x(self) -> NDArray[np.float64]:
        """Floor displacements (m) of the last committed step (the initial ones before any)."""
        return self._committed(0)

    @property
    def v(self) -> NDArray[np.float64]:
        """Floor velocities (m/s) of the last committed step."""
        return self._committed(1)

    @property
    def a(self) -> NDArray[np.float64]:
        """Floor accelerations relative to the ground (m/s^2) of the last committed step (zeros before any)."""
        return self._committed(2)

    def response(
        self, a_g: ArrayLike, f_e: ArrayLike, x0: ArrayLike | None = None, v0: ArrayLike | None = None
    ) -> Response:
        """Replay a whole run from its inputs: the histories ``trial``/``commit`` would give.

        Off the real-time path: give the engine's recorded ``a_g[i]`` and the
        committed ``f_e[i]`` and get every floor's x, v, a.  Resets the integrator.
        """
        a_g_arr = np.asarray(a_g, dtype=float).reshape(-1)
        f_e_arr = np.asarray(f_e, dtype=float).reshape(-1)
        if a_g_arr.shape != f_e_arr.shape:
            raise ValueError(f'a_g has {a_g_arr.size} samples but f_e has {f_e_arr.size}')
        n, N = self._n, a_g_arr.size
        self.reset(x0, v0)
        states = np.empty((N, 2 * n + 2))
        x_d = np.empty(N)
        v_d = np.empty(N)
        for i in range(N):
            x_d[i] = self.trial(a_g_arr[i])
            v_d[i] = self.v_d
            self.commit(f_e_arr[i])
            states[i] = self._previous  # step i's [x~, v~, a_g, f_e]
        committed = states @ self.maps.committed.T
        if N:
            committed[0] = self.maps.committed_first @ states[0]
        self.reset(x0, v0)
        return Response(
            np.arange(N, dtype=float) * self.dt,
            committed[:, :n],
            committed[:, n : 2 * n],
            committed[:, 2 * n :],
            x_d,
            v_d,
            a_g_arr.copy(),
            f_e_arr.copy(),
        )


# Entries of Integrator._specimen: x_d and v_d of the current step, and the committed steps.
X_D, V_D, STEPS = range(3)
_SPECIMEN_SIZE = 3


@kernel
def integrator_commit(arrays: Any, f_e: float) -> None:
    """:meth:`Integrator.commit` on its ``arrays`` (advance_first, advance, s, previous, scratch, specimen):
    ``s <- advance s`` with f_e in its last entry (``advance_first`` at step 0).

    ``previous`` keeps the committed step's s, from which its floors are read; ``specimen`` gets the
    next x_d and v_d (the last two entries of the advanced s) and the step count.
    """
    advance_first, advance, s, previous, scratch, specimen = arrays
    size = s.shape[0]
    s[size - 1] = f_e
    product(advance_first if specimen[STEPS] == 0.0 else advance, s, scratch)
    previous[:] = s
    s[:] = scratch
    specimen[X_D] = scratch[size - 2]
    specimen[V_D] = scratch[size - 1]
    specimen[STEPS] += 1.0


def make_integrator(
    source: IntegratorSettings | Frame, dt: float | None = None, kind: IntegratorKind | str | None = None
) -> Integrator:
    """An integrator for a configuration (``SubstructureConfig``) or for a frame.

    With a configuration, ``dt`` defaults to ``1 / sample_rate`` and ``kind`` to
    its ``integrator``; with a bare :class:`Frame`, ``dt`` is required and
    ``kind`` defaults to ``'cr'``.
    """
    if isinstance(source, Frame):
        if dt is None:
            raise ValueError('make_integrator(frame, dt): give dt (s) with a bare frame')
        return Integrator(source, dt, IntegratorKind.CR if kind is None else kind)
    return Integrator(
        source.frame,
        1.0 / source.sample_rate if dt is None else dt,
        source.integrator if kind is None else kind,
    )
