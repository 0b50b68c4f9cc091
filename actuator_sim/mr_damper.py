"""MR damper specimen (modified Bouc-Wen, Spencer et al. 1997) and its load cell.

The model (Spencer, Dyke, Sain and Carlson, J. Eng. Mech. 1997, 123(3):230-238; NUMBERS.md)::

    F   = c1 y' + k1 (x - x0)
    y'  = (alpha z + c0 x' + k0 (x - y)) / (c0 + c1)
    z'  = -gamma |x' - y'| z |z|^(n-1) - beta (x' - y') |z|^n + A (x' - y'),     n = 2
    alpha, c0, c1 = (alpha_a, c0a, c1a) + (alpha_b, c0b, c1b) u,     u' = -eta (u - v)

with v the command voltage (0 V passive off; Spencer's model was identified up to 2.25 V).  The
parameters are written as published (N, cm, s); they are converted to SI here.

Integration: the ODE is stiff (the pre-yield relaxation ``A alpha / (c0 + c1)`` is ~1600 1/s at
2.25 V and the z-equation's own rate ``2 (gamma + beta) |z| |x' - y'|`` reaches 2e4 1/s at 24 cm/s,
against 1024 samples/s), so explicit RK4 needs 8 sub-steps at that speed and blows up with fewer.
Instead, with n = 2, z is known in closed form as a function of the internal relative
displacement ``w = x - y`` along each branch (``dz/dw = A - q z^2``: tanh when loading, linear
when unloading with gamma = beta, tan/tanh otherwise), so the fast hysteresis is integrated
exactly; the one remaining equation, ``(c0 + c1) w' = c1 x' - alpha z(w) - k0 w``, is integrated over
the step by the trapezoidal rule (A-stable, second order), a scalar monotone equation in the
increment of w solved by safeguarded Newton (1-2 iterations); within a (sub-)step the relative
motion is taken to keep one direction.  The voltage filter is integrated exactly.
``tests/test_mr_damper.py`` shows second-order convergence against scipy's Radau at tight
tolerances, and < 0.05 % RMS force error with one step per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from actuator_sim.noise import NoiseSpec, NoiseStream, Quantizer, converter_reading
from riac_msgs_py.compiled import kernel, warm_up
from riac_msgs_py.config import SampleRateSetting, SeedSetting, setting
from riac_msgs_py.status import NodeName

FloatArray = NDArray[np.float64]

NODE = NodeName.MR_DAMPER.value

#: Noise stream number of the load cell.
LOAD_CELL_STREAM = 2

#: Highest voltage of the model's identification (Spencer et al. 1997).
VOLTAGE_MAX = 2.25

_CM = 0.01


class SpecimenKind(StrEnum):
    """Which specimen the ``mr_damper`` node simulates (its ``specimen`` parameter)."""

    BOUC_WEN = 'bouc_wen'
    LINEAR = 'linear'


@dataclass(frozen=True)
class BoucWen:
    """The modified Bouc-Wen parameters in SI units.

    Attributes
    ----------
    c0a, c0b, k0, c1a, c1b, k1, x0, alpha_a, alpha_b, gamma, beta, A, eta : float
        N s/m, N s/(m V), N/m, N s/m, N s/(m V), N/m, m, N/m, N/(m V), m^-2, m^-2, -, 1/s.
    """

    c0a: float
    c0b: float
    k0: float
    c1a: float
    c1b: float
    k1: float
    x0: float
    alpha_a: float
    alpha_b: float
    gamma: float
    beta: float
    A: float
    eta: float


@dataclass(frozen=True)
class MRDamperConfig(SampleRateSetting, SeedSetting):
    """Validated MR damper and load cell settings; the Bouc-Wen keys in the published units (N, cm, s).

    :attr:`bouc_wen` gives them in SI units (m, N, s, V).
    """

    NODE: ClassVar[str] = NODE

    voltage: float = setting(
        'voltage', 0.0, 'command voltage: 0 passive off, 2.25 passive on', low=0.0, high=VOLTAGE_MAX
    )
    substeps: int = setting('substeps', 1, 'integration sub-steps per sample', low=1)
    specimen: SpecimenKind = setting(
        'specimen',
        SpecimenKind.BOUC_WEN,
        'the specimen: the Bouc-Wen MR damper or a linear spring-mass-damper',
        choices=SpecimenKind,
    )
    linear_stiffness: float = setting('linear.stiffness', 0.0, 'linear specimen: k_e, N/m')
    linear_damping: float = setting('linear.damping', 0.0, 'linear specimen: c_e, N s/m')
    linear_mass: float = setting('linear.mass', 0.0, 'linear specimen: m_e, kg')
    c0a: float = setting('bouc_wen.c0a', 21.0, 'c0a, N s/cm', low=0.0)
    c0b: float = setting('bouc_wen.c0b', 3.50, 'c0b, N s/(cm V)', low=0.0)
    k0: float = setting('bouc_wen.k0', 46.9, 'k0, N/cm', low=0.0)
    c1a: float = setting('bouc_wen.c1a', 283.0, 'c1a, N s/cm', low=1e-9)
    c1b: float = setting('bouc_wen.c1b', 2.95, 'c1b, N s/(cm V)', low=0.0)
    k1: float = setting('bouc_wen.k1', 5.00, 'k1 (accumulator stiffness), N/cm', low=0.0)
    x0: float = setting('bouc_wen.x0', 14.3, 'x0 (accumulator initial displacement), cm')
    alpha_a: float = setting('bouc_wen.alpha_a', 140.0, 'alpha_a, N/cm', low=0.0)
    alpha_b: float = setting('bouc_wen.alpha_b', 695.0, 'alpha_b, N/(cm V)', low=0.0)
    gamma: float = setting('bouc_wen.gamma', 363.0, 'gamma, cm^-2', low=0.0)
    beta: float = setting('bouc_wen.beta', 363.0, 'beta, cm^-2', low=0.0)
    A: float = setting('bouc_wen.A', 301.0, 'A, dimensionless', low=1e-9)
    eta: float = setting('bouc_wen.eta', 190.0, 'eta, voltage filter rate, 1/s', low=0.0)
    load_cell_gain: float = setting('load_cell.gain', 1.0, 'load cell gain (reading per newton)')
    load_cell_offset: float = setting('load_cell.offset', 0.0, 'load cell offset, N')
    load_cell_tare: bool = setting('load_cell.tare', True, 'zero the load cell on the damper at rest (removes -k1 x0)')
    load_cell_noise_std: float = setting('load_cell.noise_std', 2.0, 'load cell noise, standard deviation, N', low=0.0)
    load_cell_bits: int = setting('load_cell.bits', 12, 'load cell converter bits', low=1, high=52)
    load_cell_range: float = setting('load_cell.range', 1.0e4, 'load cell full scale, +/- N', low=1e-12)

    @cached_property
    def bouc_wen(self) -> BoucWen:
        """The Bouc-Wen parameters converted to SI (N/cm -> N/m, cm -> m, cm^-2 -> m^-2)."""
        per_m = 1.0 / _CM
        return BoucWen(
            c0a=self.c0a * per_m,
            c0b=self.c0b * per_m,
            k0=self.k0 * per_m,
            c1a=self.c1a * per_m,
            c1b=self.c1b * per_m,
            k1=self.k1 * per_m,
            x0=self.x0 * _CM,
            alpha_a=self.alpha_a * per_m,
            alpha_b=self.alpha_b * per_m,
            gamma=self.gamma * per_m**2,
            beta=self.beta * per_m**2,
            A=self.A,
            eta=self.eta,
        )

    @property
    def load_cell_noise(self) -> NoiseSpec:
        """The load cell's noise, N."""
        return NoiseSpec(self.load_cell_noise_std)

    @property
    def load_cell(self) -> Quantizer:
        """The load cell's converter."""
        return Quantizer(self.load_cell_bits, self.load_cell_range)

    @property
    def rest_force(self) -> float:
        """The specimen's force at rest at x = 0, N: the accumulator's ``-k1 x0``, or 0 for the linear one."""
        if self.specimen is SpecimenKind.LINEAR:
            return 0.0
        return -self.bouc_wen.k1 * self.bouc_wen.x0

    def check(self) -> None:
        """gamma + beta > 0, so that z stays bounded; the linear specimen's k, c, m not negative."""
        if self.gamma + self.beta <= 0.0:
            raise self.error('bouc_wen.gamma', 'gamma + beta > 0 (bounded z)')
        for key in ('linear.stiffness', 'linear.damping', 'linear.mass'):
            if self.value(key) < 0.0:
                raise self.error(key, 'a value >= 0 (a passive specimen)')


MR_DAMPER_SCHEMA = MRDamperConfig.schema()


class MRDamper:
    """The modified Bouc-Wen MR damper, one sample per :meth:`step` (module docstring).

    Parameters
    ----------
    config : MRDamperConfig

    Attributes
    ----------
    voltage : float
        The command voltage v; may be changed between steps (semi-active use).
    z, w, u : float
        Evolutionary variable (m), internal displacement x - y (m), filtered voltage (V).
    """

    def __init__(self, config: MRDamperConfig) -> None:
        self.config = config
        bw = config.bouc_wen
        h = 1.0 / (config.sample_rate * config.substeps)
        q = bw.gamma + bw.beta
        constants = [0.0] * _CONSTANTS_SIZE
        for index, value in (
            (_C0A, bw.c0a),
            (_C0B, bw.c0b),
            (_K0, bw.k0),
            (_C1A, bw.c1a),
            (_C1B, bw.c1b),
            (_K1, bw.k1),
            (_X0, bw.x0),
            (_ALPHA_A, bw.alpha_a),
            (_ALPHA_B, bw.alpha_b),
            (_DECAY, math.exp(-bw.eta * h)),
            (_R, math.sqrt(bw.A / q)),  # z saturation
            (_K, math.sqrt(bw.A * q)),
            (_Q, q),
            (_Q_UNLOAD, bw.beta - bw.gamma),
            (_A, bw.A),
            (_HALF, 0.5 * h),
            (_H, h),
            (_SUBSTEPS, float(config.substeps)),
        ):
            constants[index] = value
        self._constants = np.array(constants)
        self._state = np.zeros(_STATE_SIZE)
        #: What :func:`specimen_force` is given after the kind: the parameters and the state.
        self.arrays = (self._constants, self._state)
        warm_up(bouc_wen_step, *self.arrays, 0.0, 0.0, 0.0)
        self.voltage = config.voltage
        self.reset()

    @property
    def rest_force(self) -> float:
        """The force at rest at x = 0: the accumulator's ``-k1 x0``, N."""
        return -self.config.bouc_wen.k1 * self.config.bouc_wen.x0

    @property
    def z(self) -> float:
        """Evolutionary variable, m."""
        return float(self._state[_Z])

    @property
    def w(self) -> float:
        """Internal displacement x - y, m."""
        return float(self._state[_W])

    @property
    def u(self) -> float:
        """Filtered voltage, V."""
        return float(self._state[_U])

    def reset(self, x: float = 0.0) -> None:
        """At rest at piston displacement ``x`` (m): z = 0, y = x, the filtered voltage at the command."""
        self._state[:] = 0.0
        self._state[_U] = self.voltage
        self._state[_XP] = x

    def step(self, x: float, v: float) -> float:
        """Advance to piston displacement ``x`` (m) and velocity ``v`` (m/s); the true force (N).

        The force is what the specimen exerts resisting the motion: positive for x' > 0 in the
        viscous range.
        """
        return bouc_wen_step(self._constants, self._state, x, v, self.voltage)


# Entries of MRDamper._constants (the Bouc-Wen parameters in SI units, then the solver's) and ._state.
(
    _C0A, _C0B, _K0, _C1A, _C1B, _K1, _X0, _ALPHA_A, _ALPHA_B,
    _DECAY, _R, _K, _Q, _Q_UNLOAD, _A, _HALF, _H, _SUBSTEPS,
) = range(18)  # fmt: skip
_CONSTANTS_SIZE = 18
_Z, _W, _U, _XP, _VP = range(5)  # z, w, u, and the piston's displacement and velocity of the last step
_STATE_SIZE = 5


@kernel
def bouc_wen_step(p: FloatArray, state: FloatArray, x: float, v: float, voltage: float) -> float:
    """One sample of :class:`MRDamper` to piston displacement ``x`` and velocity ``v``; the true force (N).

    With sub-steps, the piston path between the samples is the cubic Hermite through both ends'
    displacement and velocity.
    """
    n = int(p[_SUBSTEPS])
    if n == 1:
        _advance(p, state, x - state[_XP], voltage)
    else:
        xa, va, h = state[_XP], state[_VP], p[_H] * n
        previous = xa
        for i in range(1, n + 1):
            s = i / n
            # cubic Hermite between (xa, va) and (x, v); float powers, as CPython computes s**3
            xs = (
                (2 * s**3.0 - 3 * s**2.0 + 1) * xa
                + (s**3.0 - 2 * s**2.0 + s) * h * va
                + (3 * s**2.0 - 2 * s**3.0) * x
                + (s**3.0 - s**2.0) * h * v
            )
            _advance(p, state, xs - previous, voltage)
            previous = xs
    state[_XP] = x
    state[_VP] = v
    u = state[_U]
    c0 = p[_C0A] + p[_C0B] * u
    c1 = p[_C1A] + p[_C1B] * u
    return c1 / (c0 + c1) * (c0 * v + (p[_ALPHA_A] + p[_ALPHA_B] * u) * state[_Z] + p[_K0] * state[_W]) + p[_K1] * (
        x - p[_X0]
    )


@kernel
def _advance(p: FloatArray, state: FloatArray, dx: float, voltage: float) -> None:
    """One trapezoidal step of the internal state over a piston increment ``dx``."""
    k0, c1a, c1b, alpha_a, alpha_b = p[_K0], p[_C1A], p[_C1B], p[_ALPHA_A], p[_ALPHA_B]
    half = p[_HALF]
    ua = state[_U]
    ub = voltage + (ua - voltage) * p[_DECAY]
    u_mean = 0.5 * (ua + ub)
    c1 = c1a + c1b * u_mean
    alpha_end = alpha_a + alpha_b * ub
    za, wa = state[_Z], state[_W]
    # phi(dw) = (c0 + c1) dw - c1 dx + h/2 (alpha(ua) za + k0 wa + alpha(ub) Z(dw) + k0 (wa + dw)):
    # increasing in dw, and Z in [-r, r] brackets the root.
    slope = p[_C0A] + p[_C0B] * u_mean + c1 + half * k0
    const = half * ((alpha_a + alpha_b * ua) * za + 2.0 * k0 * wa) - c1 * dx
    gain = half * alpha_end
    spread = gain * p[_R]
    lo = (-const - spread) / slope
    hi = (-const + spread) / slope
    dw = -(const + gain * za) / (slope + gain * p[_A])
    converged = False
    zb = za
    for _ in range(30):
        zb, g = _branch(p, za, dw)
        phi = slope * dw + const + gain * zb
        if phi > 0.0:
            hi = dw
        elif phi < 0.0:
            lo = dw
        else:
            converged = True
            break
        trial = dw - phi / (slope + gain * g)
        if abs(trial - dw) <= 1e-12 * abs(dw) + 1e-16:
            zb += g * (trial - dw)
            dw = trial
            converged = True
            break
        dw = trial if lo <= trial <= hi else 0.5 * (lo + hi)
    if not converged:
        zb, _ = _branch(p, za, dw)
    state[_Z] = zb
    state[_W] = wa + dw
    state[_U] = ub


@kernel
def _branch(p: FloatArray, za: float, dw: float) -> tuple[float, float]:
    """z after the internal displacement ``dw`` from ``za`` along the Bouc-Wen branch, and dz/dw."""
    A = p[_A]
    sign = 1.0 if dw >= 0.0 else -1.0
    zz = sign * za
    d = sign * dw
    if zz < 0.0:  # unloading: dz/dw = A - q_u z^2 until z crosses zero
        qu = p[_Q_UNLOAD]
        if qu == 0.0:
            to_zero = -zz / A
            if d < to_zero:
                return sign * (zz + A * d), A
        elif qu > 0.0:
            r, k = math.sqrt(A / qu), math.sqrt(A * qu)
            start = math.atanh(max(zz / r, -0.999999999999))
            if d < -start / k:
                z = r * math.tanh(k * d + start)
                return sign * z, A - qu * z * z
            to_zero = -start / k
        else:
            r, k = math.sqrt(-A / qu), math.sqrt(-A * qu)
            start = math.atan(zz / r)
            if d < -start / k:
                z = r * math.tan(k * d + start)
                return sign * z, A - qu * z * z
            to_zero = -start / k
        d -= to_zero
        zz = 0.0
    r = p[_R]
    ratio = zz / r
    if ratio > 0.999999999999:
        ratio = 0.999999999999
    z = r * math.tanh(p[_K] * d + math.atanh(ratio))
    return sign * z, A - p[_Q] * z * z


class LinearSpecimen:
    """A linear spring-mass-damper specimen, ``F = m_e x'' + c_e x' + k_e x`` (the RTHS benchmark's).

    The acceleration is the backward difference of the piston velocity over the sample, so the
    force of a step uses only that step's (x, v), as the damper node receives them.

    Parameters
    ----------
    config : MRDamperConfig
        Its ``linear.*`` fields.

    Attributes
    ----------
    voltage : float
        Unused (kept so that the node's status reads the same for either specimen).
    """

    def __init__(self, config: MRDamperConfig) -> None:
        self.config = config
        self.arrays = (
            np.array([config.linear_stiffness, config.linear_damping, config.linear_mass, config.sample_rate]),
            np.zeros(1),  # the velocity of the last step
        )
        warm_up(linear_specimen_step, *self.arrays, 0.0, 0.0)
        self.voltage = 0.0
        self.reset()

    @property
    def rest_force(self) -> float:
        """0 N: the spring is unloaded at x = 0."""
        return 0.0

    def reset(self, x: float = 0.0) -> None:
        """At rest at ``x`` (m)."""
        del x
        self.arrays[1][0] = 0.0

    def step(self, x: float, v: float) -> float:
        """The force (N) at displacement ``x`` (m) and velocity ``v`` (m/s), resisting the motion."""
        return linear_specimen_step(*self.arrays, x, v)


@kernel
def linear_specimen_step(constants: FloatArray, state: FloatArray, x: float, v: float) -> float:
    """One sample of :class:`LinearSpecimen`: ``m (v - v_prev) fs + c v + k x``; ``state`` keeps v."""
    k, c, m, rate = constants[0], constants[1], constants[2], constants[3]
    acceleration = (v - state[0]) * rate
    state[0] = v
    return m * acceleration + c * v + k * x


#: :func:`specimen_force`'s number for each specimen.
SPECIMEN_KINDS = {kind: number for number, kind in enumerate(SpecimenKind)}
_BOUC_WEN = SPECIMEN_KINDS[SpecimenKind.BOUC_WEN]


@kernel
def specimen_force(kind: int, constants: FloatArray, state: FloatArray, x: float, v: float, voltage: float) -> float:
    """The step of the specimen of kind ``kind`` (:data:`SPECIMEN_KINDS`), given its ``arrays``."""
    if kind == _BOUC_WEN:
        return bouc_wen_step(constants, state, x, v, voltage)
    return linear_specimen_step(constants, state, x, v)


def make_specimen(config: MRDamperConfig) -> MRDamper | LinearSpecimen:
    """The specimen the config's ``specimen`` names."""
    if config.specimen is SpecimenKind.LINEAR:
        return LinearSpecimen(config)
    return MRDamper(config)


class LoadCell:
    """Force sensor: ``quantize(gain (f - zero) + offset + noise)``.

    Parameters
    ----------
    config : MRDamperConfig
        Its ``load_cell_*`` fields; the noise is seeded by ``(seed, LOAD_CELL_STREAM)``.

    Attributes
    ----------
    zero : float
        The force that reads as zero, N: with ``load_cell.tare`` the specimen's rest force
        (the damper's ``-k1 x0``) (the load cell zeroed with the damper mounted), else 0; :meth:`tare` changes it.
    """

    def __init__(self, config: MRDamperConfig) -> None:
        self.config = config
        self.noise = NoiseStream(config.load_cell_noise, config.sample_rate, config.seed, LOAD_CELL_STREAM)
        converter = config.load_cell
        #: What :func:`load_cell_reading` is given: gain, zero, offset, the converter's step and half range.
        self.constants = np.array([config.load_cell_gain, 0.0, config.load_cell_offset, converter.step, converter.top])
        self.zero = config.rest_force if config.load_cell_tare else 0.0
        warm_up(load_cell_reading, self.constants, 0.0, 0.0)

    @property
    def zero(self) -> float:
        """The force that reads as zero, N."""
        return float(self.constants[1])

    @zero.setter
    def zero(self, force: float) -> None:
        self.constants[1] = force

    def tare(self, force: float) -> None:
        """Make ``force`` read as zero (the lab zeroes the load cell with the specimen mounted)."""
        self.zero = force

    def reset(self) -> None:
        """The noise sequence from its start."""
        self.noise.reset()

    def measure(self, f: float) -> float:
        """The reading of the true force ``f`` (N)."""
        return load_cell_reading(self.constants, f, self.noise.next())


@kernel
def load_cell_reading(constants: FloatArray, f: float, noise: float) -> float:
    """The converter's reading of ``gain (f - zero) + offset + noise`` (:class:`LoadCell`'s ``constants``)."""
    return converter_reading(constants[0] * (f - constants[1]) + constants[2] + noise, constants[3], constants[4])
