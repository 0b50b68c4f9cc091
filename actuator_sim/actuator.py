"""The simulated servo-hydraulic actuator: plant, transport delay, limits, LVDT (paper section 2.2).

The plant of :mod:`actuator_sim.plant_models` (command and specimen-force paths over one
denominator, Eq. 2-9), of any order n >= 1, strictly proper and stable, given by its coefficients,
its physical parameters, a state space or the RTHS benchmark's transfer system
(:mod:`actuator_sim.transfer_system`) (each converted to its transfer function), is realized around
its inner loop so that the valve flow, hence the piston velocity, can saturate the way a real one
does::

    D(s) = s D3(s) + N(s) + eps,        eps = D(0) - N(0)  (0 for unit DC gain)
    D3(s) v = N(s) (x_c - x) - eps x - N_f(s) f,        x' = v

D3 is the valve, oil column and piston (an open loop of order n - 1) and ``x' = v`` closes the inner
position loop; unsaturated, ``X = (N/D) X_c - (N_f/D) F`` exactly.  Every strictly proper D, N has
this reading (D3 is D - N - eps divided by s, monic), so the velocity and stroke limits below act
on the piston's own velocity and displacement whatever the order; for a transfer function that is
not a physical model (a fit, a state space) D3 is a fictitious open loop, and the velocity limit is
then a limit on ``x'`` with the internal states running on as an ideal flow limiter would.
The linear part is discretized
exactly (zero-order hold on x_c and f, matrix exponential) at ``sample_rate * substeps``.

Limits, checked at the end of every sub-step, each counted by name in ``saturation_counts``:

- ``velocity``: the valve's flow limit; the displacement increment is held to ``v_max h`` and the
  velocity to ``v_max`` (the valve and oil states keep the demanded flow: an ideal flow limiter);
- ``force``: when the specimen's force reaches the actuator's capacity and the piston moves against
  it, the piston stalls for that sub-step (with ``csi.enabled: false`` too: the plant already holds
  the specimen's interaction, so its force does not act on the piston again, but the capacity still
  binds);
- ``stroke``: the end stop, the piston stops there.

The LVDT reads the true displacement plus noise (:class:`actuator_sim.noise.NoiseStream`), rounded
by its converter.  A pure transport delay of whole samples sits on the command.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy import linalg

from actuator_sim.noise import NoiseSpec, NoiseStream, Quantizer, converter_reading, read_psd_file
from actuator_sim.plant_models import PhysicalParameters, PlantModel, is_hurwitz, plant_from_coefficients
from actuator_sim.transfer_system import TRANSFER_SYSTEM_KEYS, TransferSystemSetting
from riac_msgs_py.compiled import kernel, warm_up
from riac_msgs_py.config import SampleRateSetting, SeedSetting, setting
from riac_msgs_py.paper import EQ33_SETUP_A, NOISE_LINES
from riac_msgs_py.parameters import DEFAULT_SOURCE, VALUES_SOURCE, Schema
from riac_msgs_py.status import NodeName

NODE = NodeName.ACTUATOR.value

#: Noise stream number of the LVDT (see :class:`actuator_sim.noise.NoiseStream`).
LVDT_STREAM = 1

#: Saturation counter names.
LIMITS = ('stroke', 'velocity', 'force')


class PlantForm(StrEnum):
    """How the true plant is given (the ``plant.form`` parameter)."""

    COEFFICIENTS = 'coefficients'
    PHYSICAL = 'physical'
    STATE_SPACE = 'state_space'
    TRANSFER_SYSTEM = 'transfer_system'


#: The keys that give the command path with ``plant.form: coefficients``.
COEFFICIENT_KEYS = ('plant.numerator', 'plant.denominator')

#: The keys that give the command path with ``plant.form: state_space``.
STATE_SPACE_KEYS = ('plant.order', 'plant.a', 'plant.b', 'plant.c', 'plant.d')

#: The keys of the coefficient-form force path (refused with ``physical``, which has its own).
FORCE_PATH_KEYS = ('csi.mass', 'csi.valve_time_constant', 'csi.leakage_pole')

#: The keys each form refuses when a file sets them.
FOREIGN_KEYS: dict[PlantForm, tuple[str, ...]] = {
    PlantForm.COEFFICIENTS: STATE_SPACE_KEYS + TRANSFER_SYSTEM_KEYS,
    PlantForm.STATE_SPACE: COEFFICIENT_KEYS + TRANSFER_SYSTEM_KEYS,
    PlantForm.PHYSICAL: COEFFICIENT_KEYS + STATE_SPACE_KEYS + FORCE_PATH_KEYS + TRANSFER_SYSTEM_KEYS,
    PlantForm.TRANSFER_SYSTEM: COEFFICIENT_KEYS + STATE_SPACE_KEYS,
}


@dataclass(frozen=True)
class ActuatorConfig(SampleRateSetting, SeedSetting, TransferSystemSetting):
    """Validated settings of the simulated actuator (the ``actuator`` section; SI units).

    The physical defaults are the physical reading of Eq. 33 with m = 170.7 kg, A = 0.0119 m^2,
    beta_e = 0.7 GPa. :attr:`plant`, :attr:`lvdt` and :attr:`noise` are built from the keys.
    """

    NODE: ClassVar[str] = NODE

    @classmethod
    def section_schema(cls, node: str) -> Schema:
        """The actuator's keys and the interlocks' (``interlock.*``), which its section may hold as well."""
        from actuator_sim.interlocks import INTERLOCK_PARAMS  # that module builds on this one

        return Schema(node, cls.schema(node).params + INTERLOCK_PARAMS)

    plant_form: PlantForm = setting(
        'plant.form', PlantForm.COEFFICIENTS, 'how the true plant is given', choices=PlantForm
    )
    plant_numerator: tuple[float, ...] = setting(
        'plant.numerator', EQ33_SETUP_A.numerator, 'true plant numerator, descending powers of s', min_length=1
    )
    plant_denominator: tuple[float, ...] = setting(
        'plant.denominator',
        EQ33_SETUP_A.denominator,
        'true plant denominator, descending powers of s, any order (paper Eq. 2, 33: fourth)',
        min_length=2,
    )
    plant_order: int = setting('plant.order', 0, 'state_space: the number of states n', low=0)
    plant_a: tuple[float, ...] = setting('plant.a', (), 'state_space: A (n x n), row-major', kind='double_array')
    plant_b: tuple[float, ...] = setting(
        'plant.b', (), 'state_space: B (n x 1), the command input', kind='double_array'
    )
    plant_c: tuple[float, ...] = setting('plant.c', (), 'state_space: C (1 x n), the displacement', kind='double_array')
    plant_d: tuple[float, ...] = setting('plant.d', (0.0,), 'state_space: D (1 x 1), must be 0 (strictly proper)')
    csi_enabled: bool = setting(
        'csi.enabled',
        True,
        "the specimen's force acts on the piston through the force path; false: the plant given already "
        "includes the specimen's interaction",
    )
    csi_mass: float = setting('csi.mass', 170.70, 'effective moving mass the specimen force acts on, kg', low=1e-6)
    csi_valve_time_constant: float = setting(
        'csi.valve_time_constant', 0.0096929, 'servo-valve time constant tau, s', low=0.0
    )
    csi_leakage_pole: float = setting('csi.leakage_pole', 5.0, 'C_l / K_a = 4 beta_e C_l / V_t, 1/s', low=0.0)
    valve_flow_gain: float = setting(
        'physical.valve_flow_gain', 0.19863, 'K_v: valve flow gain, m^3/s per unit opening', low=1e-30
    )
    valve_pressure_gain: float = setting(
        'physical.valve_pressure_gain', 1.0, 'K_c: main-stage gain, per unit pilot flow', low=1e-30
    )
    pilot_gain: float = setting('physical.pilot_gain', 1.0, 'K_vp: pilot-stage flow gain', low=1e-30)
    inner_loop_gain: float = setting(
        'physical.inner_loop_gain', 1.0, 'K_p: inner-loop proportional gain, 1/m', low=1e-30
    )
    valve_time_constant: float = setting(
        'physical.valve_time_constant', 0.0096929, 'tau: servo-valve time constant, s', low=1e-30
    )
    leakage: float = setting('physical.leakage', 7.1429e-12, 'C_l: piston leakage coefficient, m^3/(s Pa)', low=0.0)
    piston_area: float = setting('physical.piston_area', 0.0119, 'A: piston area, m^2', low=1e-30)
    fluid_volume: float = setting('physical.fluid_volume', 0.004, 'V_t: total fluid volume, m^3', low=1e-30)
    bulk_modulus: float = setting('physical.bulk_modulus', 7.0e8, 'beta_e: effective bulk modulus, Pa', low=1e-30)
    mass: float = setting('physical.mass', 170.70, 'm: piston and attached mass, kg', low=1e-30)
    damping: float = setting('physical.damping', 29637.0, 'c: system and actuator damping, N s/m', low=0.0)
    stiffness: float = setting('physical.stiffness', 0.0, 'k: system and actuator stiffness, N/m', low=0.0)
    valve_natural_frequency: float = setting(
        'physical.valve_natural_frequency',
        0.0,
        'second-order servo-valve natural frequency, Hz; 0: the first-order valve of valve_time_constant',
        low=0.0,
    )
    valve_damping: float = setting('physical.valve_damping', 0.7, 'second-order servo-valve damping ratio', low=1e-6)
    input_gain: float = setting(
        'physical.input_gain', 1.0, 'K_in: gain on the command before the inner loop', low=1e-30
    )
    substeps: int = setting('substeps', 1, 'sub-steps of the plant per sample (limits are checked at each)', low=1)
    transport_delay_steps: int = setting(
        'transport_delay_steps', 0, 'pure transport delay on the command, samples', low=0
    )
    stroke_limit: float = setting('limits.stroke', 0.125, 'stroke limit (end stop), +/- m', low=1e-9)
    velocity_limit: float = setting('limits.velocity', 0.09, 'velocity (valve flow) limit, m/s', low=1e-9)
    force_limit: float = setting('limits.force', 2.5e5, 'force capacity, N', low=1e-9)
    lvdt_bits: int = setting('lvdt.bits', 16, 'LVDT converter bits', low=1, high=52)
    lvdt_range: float = setting('lvdt.range', 0.125, 'LVDT full scale, +/- m', low=1e-12)
    noise_white_std: float = setting('noise.white_std', 3.0e-6, 'white LVDT noise, standard deviation, m', low=0.0)
    noise_line_frequencies: tuple[float, ...] = setting(
        'noise.line_frequencies', NOISE_LINES, 'line-frequency peaks, Hz', low=0.0
    )
    noise_line_amplitudes: tuple[float, ...] = setting(
        'noise.line_amplitudes', (5.0e-6, 2.0e-6), 'line-frequency peak amplitudes, m', low=0.0
    )
    noise_psd_file: str = setting(
        'noise.psd_file',
        '',
        'two-column file (Hz, m^2/Hz) of extra noise, relative to the parameter file; empty: none',
        relative_path=True,
    )

    @cached_property
    def plant(self) -> PlantModel:
        """The true plant with its force path (Eq. 2-9), from the physical or the coefficient keys."""
        if self.plant_form is PlantForm.PHYSICAL:
            return self.physical.plant()
        numerator, denominator = self.command_path
        return plant_from_coefficients(
            numerator,
            denominator,
            mass=self.csi_mass,
            valve_time_constant=self.csi_valve_time_constant,
            leakage_pole=self.csi_leakage_pole,
        )

    @cached_property
    def command_path(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``(numerator, denominator)`` of the command path, descending powers of s (any form)."""
        if self.plant_form is PlantForm.PHYSICAL:
            plant = self.physical.plant()
            return plant.numerator, plant.denominator
        if self.plant_form is PlantForm.STATE_SPACE:
            a, b, c = self.state_space
            from scipy import signal  # here, not at import: scipy.signal takes 2 s to import

            numerator, denominator = signal.ss2tf(a, b, c, np.zeros((1, 1)))
            trimmed = np.trim_zeros(np.asarray(numerator[0], dtype=float), 'f')
            return tuple(float(v) for v in trimmed) or (0.0,), tuple(float(v) for v in denominator)
        if self.plant_form is PlantForm.TRANSFER_SYSTEM:
            return self.transfer_system.transfer_function()
        return self.plant_numerator, self.plant_denominator

    @property
    def state_space(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(A, B, C)`` of ``plant.form: state_space`` as matrices."""
        n = self.plant_order
        return (
            np.asarray(self.plant_a, dtype=float).reshape(n, n),
            np.asarray(self.plant_b, dtype=float).reshape(n, 1),
            np.asarray(self.plant_c, dtype=float).reshape(1, n),
        )

    @property
    def physical(self) -> PhysicalParameters:
        """The ``physical.*`` keys (the paper's Table I)."""
        return PhysicalParameters(
            **{key.split('.', 1)[1]: self.value(key) for key in self.settings() if key.startswith('physical.')}
        )

    @property
    def lvdt(self) -> Quantizer:
        """The LVDT's converter."""
        return Quantizer(self.lvdt_bits, self.lvdt_range)

    @cached_property
    def noise(self) -> NoiseSpec:
        """The LVDT noise, m (the PSD file read)."""
        psd_frequency: tuple[float, ...] = ()
        psd: tuple[float, ...] = ()
        if self.noise_psd_file:
            psd_frequency, psd = read_psd_file(self.noise_psd_file)
        return NoiseSpec(
            self.noise_white_std, self.noise_line_frequencies, self.noise_line_amplitudes, psd_frequency, psd
        )

    def check(self) -> None:
        """The plant stable and of the form it is given in; one amplitude per noise line, below Nyquist.

        Raises
        ------
        ParameterError
            Naming the file, key and what to change.
        """
        for key in FOREIGN_KEYS[self.plant_form]:
            if self.source(key) not in (DEFAULT_SOURCE, VALUES_SOURCE):  # a file set it
                raise self.error(
                    key,
                    f'no value: with plant.form = {self.plant_form.value} it does not apply; '
                    'remove it or change plant.form',
                )
        if self.plant_form is PlantForm.STATE_SPACE:
            self._check_state_space()
        elif self.plant_form is PlantForm.COEFFICIENTS:
            self._check_coefficients()
        if not is_hurwitz(self.command_path[1]):
            key = {
                PlantForm.PHYSICAL: 'physical.inner_loop_gain',
                PlantForm.COEFFICIENTS: 'plant.denominator',
                PlantForm.STATE_SPACE: 'plant.a',
                PlantForm.TRANSFER_SYSTEM: 'transfer_system.b2',
            }[self.plant_form]
            raise self.error(
                key, 'a stable plant: every pole with negative real part (lower the gain, or fix the model)'
            )
        plant = self.plant
        if self.csi_enabled and len(plant.force_numerator) >= len(plant.denominator):
            raise self.error(
                'plant.denominator' if self.plant_form is PlantForm.COEFFICIENTS else 'plant.order',
                f'a plant of higher order than its force path (order {len(plant.force_numerator) - 1}): '
                'set csi.valve_time_constant to 0, or csi.enabled: false when the plant already holds the specimen',
            )
        frequencies = self.noise_line_frequencies
        if len(frequencies) != len(self.noise_line_amplitudes):
            raise self.error(
                'noise.line_amplitudes', f'{len(frequencies)} amplitude(s), one per noise.line_frequencies'
            )
        nyquist = self.sample_rate / 2.0
        if any(f >= nyquist for f in frequencies):
            raise self.error('noise.line_frequencies', f'frequencies below the Nyquist frequency {nyquist:g} Hz')
        try:
            self.noise  # noqa: B018 (read the PSD file now, so that a bad one is refused at start)
        except (OSError, ValueError) as exc:
            raise self.error(
                'noise.psd_file', 'a readable two-column file of frequency (Hz) and PSD (m^2/Hz)', str(exc)
            ) from exc

    def _check_coefficients(self) -> None:
        numerator, denominator = self.plant_numerator, self.plant_denominator
        if denominator[0] == 0.0:
            raise self.error('plant.denominator', 'a nonzero leading coefficient (its length gives the order)')
        if len(np.trim_zeros(np.asarray(numerator), 'f')) >= len(denominator):
            raise self.error(
                'plant.numerator',
                f'fewer than {len(denominator)} coefficients: a strictly proper plant (the piston cannot jump)',
            )
        if not any(numerator):
            raise self.error('plant.numerator', 'a nonzero polynomial')

    def _check_state_space(self) -> None:
        n = self.plant_order
        form = f'plant.form = state_space in {self.source("plant.form")}'  # names the file when a key is unset
        if n < 1:
            raise self.error('plant.order', 'the number of states, at least 1', form)
        for key, size in (('plant.a', n * n), ('plant.b', n), ('plant.c', n)):
            if len(self.value(key)) != size:
                raise self.error(key, f'{size} values (row-major, plant.order = {n})', form)
        if len(self.plant_d) != 1 or self.plant_d[0] != 0.0:
            raise self.error('plant.d', '[0.0]: a strictly proper plant (the piston cannot jump)')
        if not any(self.command_path[0]):
            raise self.error('plant.c', 'a displacement output that the command reaches (C (sI - A)^-1 B is zero)')


ACTUATOR_SCHEMA = ActuatorConfig.schema()


def inner_loop_realization(plant: PlantModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous state space ``(A, B)`` of the plant around its inner loop (module docstring).

    The state is ``[xi_1 .. xi_{n-1}, x]`` with xi the observable canonical states of D3 (so that
    ``v = xi_1 + d_c x_c + d_x x``; for n = 1 there is no xi and ``v = d_c x_c + d_x x``); the inputs
    are ``[x_c, f]``.
    """
    den = np.asarray(plant.denominator)
    order = len(den) - 1
    num = np.concatenate([np.zeros(order - len(plant.numerator)), plant.numerator])
    force = np.concatenate([np.zeros(order - len(plant.force_numerator)), plant.force_numerator])
    eps = den[-1] - num[-1]
    d3 = (den - np.concatenate([[0.0], num]))[:-1]  # s D3 = D - N - eps, monic of order n - 1
    inputs = (num, -(num + np.concatenate([np.zeros(order - 1), [eps]])), -force)  # x_c, x, f over D3
    r = order - 1
    a3 = np.zeros((r, r))
    a3[:, 0] = -d3[1:]
    a3[: r - 1, 1:] = np.eye(r - 1)
    columns, through = [], []
    for beta in inputs:
        columns.append(beta[1:] - beta[0] * d3[1:])
        through.append(beta[0])
    a = np.zeros((order, order))
    b = np.zeros((order, 2))
    a[:r, :r] = a3
    a[:r, r] = columns[1]
    if r:
        a[r, 0] = 1.0
    a[r, r] = through[1]
    b[:r, 0], b[:r, 1] = columns[0], columns[2]
    b[r, 0], b[r, 1] = through[0], through[2]
    return a, b


def zero_order_hold(
    a: NDArray[np.float64], b: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ZOH discretization ``(Phi, Gamma)``, with power-of-two balancing for accuracy."""
    _, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    ab = a / scale[:, None] * scale[None, :]
    bb = b / scale[:, None]
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = ab * dt, bb * dt
    exp = linalg.expm(block)
    phi = exp[:n, :n] * scale[:, None] / scale[None, :]
    gamma = exp[:n, n:] * scale[:, None]
    return phi, gamma


class ServoHydraulicActuator:
    """The actuator as the rig's specimen sees it, one sample per :meth:`step`.

    Parameters
    ----------
    config : ActuatorConfig

    Attributes
    ----------
    x_piston, v_piston : float
        True piston displacement (m) and velocity (m/s) after the last step.
    saturated : bool
        Whether a limit acted during the last step.
    saturated_steps : int
        Steps with a limit acting since :meth:`reset`.
    saturation_counts : dict of str to int
        Sub-steps on each limit (``stroke``, ``velocity``, ``force``) since :meth:`reset`.
    """

    def __init__(self, config: ActuatorConfig) -> None:
        self.config = config
        a, b = inner_loop_realization(config.plant)
        if not config.csi_enabled:
            b[:, 1] = 0.0  # the plant already holds the specimen's interaction
        self._h = 1.0 / (config.sample_rate * config.substeps)
        phi, gamma = zero_order_hold(a, b, self._h)
        self._rest_per_newton = tuple(float(v) for v in -np.linalg.solve(a, b[:, 1]))
        n = len(phi)
        # [Phi | Gamma] of one sub-step, and the constants of the limits and the converter (see servo_step).
        self._model = np.ascontiguousarray(np.hstack([phi, gamma]), dtype=float)
        self._constants = np.array(
            [
                float(b[-1, 0]),  # v = xi_1 + d_c x_c + d_x x
                float(a[-1, -1]),
                1.0 if n > 1 else 0.0,
                config.velocity_limit,
                config.velocity_limit * self._h,
                config.force_limit,
                config.stroke_limit,
                float(config.substeps),
                config.lvdt.step,
                config.lvdt.top,
            ]
        )
        self._state = np.zeros(n)
        self._spare = np.zeros(n)
        self._delay = np.zeros(config.transport_delay_steps)
        self._motion = np.zeros(_MOTION_SIZE)
        self._counts = np.zeros(_COUNTS_SIZE, dtype=np.int64)
        self.noise = NoiseStream(config.noise, config.sample_rate, config.seed, LVDT_STREAM)
        #: What :func:`servo_step` is given before the command: the model and the state, in its order.
        self.arrays = (self._model, self._constants, self._state, self._spare, self._delay, self._motion, self._counts)
        warm_up(servo_step, self.arrays, 0.0, 0.0, 0.0)
        self.reset()

    def reset(self, f_e: float = 0.0) -> None:
        """Back to rest under a constant specimen force ``f_e`` (N), counters zero, noise from its start.

        At rest the piston sits at its static deflection ``-G_f(0) f_e`` under the command x_c = 0
        (zero without leakage, and with ``csi.enabled: false``); pass the specimen's rest force
        (:attr:`MRDamper.rest_force`) so that the run starts without a transient.
        """
        self._state[:] = [r * f_e for r in self._rest_per_newton]
        self._delay[:] = 0.0
        self.noise.reset()
        self._motion[:] = 0.0
        self._motion[PISTON_X] = self._state[-1]
        self._counts[:] = 0

    @property
    def x_piston(self) -> float:
        """True piston displacement after the last step, m."""
        return float(self._motion[PISTON_X])

    @property
    def v_piston(self) -> float:
        """True piston velocity after the last step, m/s."""
        return float(self._motion[PISTON_V])

    @property
    def saturated(self) -> bool:
        """Whether a limit acted during the last step."""
        return bool(self._motion[SATURATED])

    @property
    def saturated_steps(self) -> int:
        """Steps with a limit acting since :meth:`reset`."""
        return int(self._counts[_SATURATED_STEPS])

    @property
    def saturation_counts(self) -> dict[str, int]:
        """Sub-steps on each limit since :meth:`reset`, by name (a copy)."""
        return {name: int(self._counts[k]) for k, name in enumerate(LIMITS)}

    def step(self, x_c: float, f_e: float) -> float:
        """Advance one sample with command ``x_c`` (m) and specimen force ``f_e`` (N, resisting).

        Returns
        -------
        float
            The LVDT reading x_m (m): noisy, quantized.
        """
        return servo_step(self.arrays, x_c, f_e, self.noise.next())


# Entries of ServoHydraulicActuator._motion and ._counts, written by servo_step.
PISTON_X, PISTON_V, SATURATED, _DELAY_INDEX = range(4)
_MOTION_SIZE = 4
_STROKE, _VELOCITY, _FORCE = (LIMITS.index(name) for name in ('stroke', 'velocity', 'force'))
_SATURATED_STEPS = len(LIMITS)  # after the counts of LIMITS
_COUNTS_SIZE = len(LIMITS) + 1


@kernel
def servo_step(arrays: Any, x_c: float, f_e: float, noise: float) -> float:
    """One sample of :class:`ServoHydraulicActuator` (its module docstring); the LVDT reading x_m (m).

    ``arrays`` are the actuator's: model, constants, state, spare, delay, motion, counts.

    ``model`` is [Phi | Gamma] of one sub-step; ``constants`` holds d_c, d_x, whether there is a valve
    state, v_max, v_max h, f_max, the stroke, the sub-steps, the LVDT's step and half range.
    ``state`` is advanced in place (``spare`` is the scratch of a sub-step), the command passes the
    delay line ``delay``, and ``motion`` and ``counts`` get the piston's motion and the limits' counts.
    """
    model, constants, state, spare, delay, motion, counts = arrays
    if delay.shape[0] > 0:
        k = int(motion[_DELAY_INDEX])
        delayed = delay[k]
        delay[k] = x_c
        x_c = delayed
        motion[_DELAY_INDEX] = k + 1 if k + 1 < delay.shape[0] else 0
    d_c, d_x, has_valve_state = constants[0], constants[1], constants[2]
    v_max, dx_max, f_max, stroke = constants[3], constants[4], constants[5], constants[6]
    n = state.shape[0]
    saturated = False
    v = motion[PISTON_V]
    for _ in range(int(constants[7])):
        for row in range(n):
            total = 0.0
            for column in range(n):
                total += model[row, column] * state[column]
            spare[row] = total + model[row, n] * x_c + model[row, n + 1] * f_e
        x = spare[n - 1]
        v = (spare[0] if has_valve_state else 0.0) + d_c * x_c + d_x * x
        x_old = state[n - 1]
        dx = x - x_old
        if dx > dx_max or dx < -dx_max or v > v_max or v < -v_max:
            saturated = True
            counts[_VELOCITY] += 1
            x = x_old + min(max(dx, -dx_max), dx_max)
            v = min(max(v, -v_max), v_max)
        if (f_e >= f_max and v > 0.0) or (f_e <= -f_max and v < 0.0):
            saturated = True
            counts[_FORCE] += 1
            x, v = x_old, 0.0
        if x > stroke or x < -stroke:
            saturated = True
            counts[_STROKE] += 1
            x = stroke if x > 0.0 else -stroke
            v = 0.0
        spare[n - 1] = x
        state[:] = spare
    x = state[n - 1]
    motion[PISTON_X] = x
    motion[PISTON_V] = v
    motion[SATURATED] = 1.0 if saturated else 0.0
    if saturated:
        counts[_SATURATED_STEPS] += 1
    return converter_reading(x + noise, constants[8], constants[9])
