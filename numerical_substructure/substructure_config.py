"""Parameters of the node ``numerical_substructure``: the frame, its integrator and the ground motion.

The frame is given as ROS 2 parameters, matrices as flat row-major double
arrays whose size gives the number of floors n::

    numerical_substructure:
      ros__parameters:
        mass: [419.0, 364.0, 319.0]          # n values: the diagonal; n*n: the full matrix (kg)
        stiffness:
          form: shear                        # shear: storey stiffnesses; matrix: the full matrix
          storeys: [4.9e5, 7.32e5, 1.0e6]    # N/m, storey 1 (ground to floor 1) first
        damping:
          form: modal                        # modal, rayleigh or matrix
          ratios: [0.002]                    # one for all modes, or one per mode (rayleigh: at two frequencies)
        damper:
          direction: [1.0, 0.0, 0.0]         # Gamma: x_d = Gamma . x (ground to floor 1)

The frame is checked when the configuration is made: M, C, K symmetric, M and
K positive definite, every mode under-damped, and, when ``check.frequencies``
lists them, the lowest natural frequencies within ``check.tolerance``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from numerical_substructure.ground_motion import (
    PLAUSIBLE_PGA,
    RESAMPLING_METHODS,
    STANDARD_GRAVITY,
    UNIT_CHOICES,
    GroundMotion,
    RecordError,
    bundled_records,
    load_record,
    record_exists,
)
from numerical_substructure.integrators import IntegratorKind
from numerical_substructure.structure import (
    STAND_IN_DAMPING_RATIO,
    STAND_IN_MASSES,
    STAND_IN_STOREY_STIFFNESSES,
    Frame,
    FrameError,
    modal_damping,
    rayleigh_damping,
    shear_stiffness,
)
from riac_msgs_py.config import DEFAULT_SOURCE, SampleRateSetting, setting
from riac_msgs_py.errors import ParameterError
from riac_msgs_py.status import NodeName

NODE = NodeName.NUMERICAL_SUBSTRUCTURE.value

#: The most steps a run may have (4.5 h at 1024 Hz): a longer one is a typo in duration, pad or sample_rate.
MAX_STEPS = 1 << 24


class StiffnessForm(StrEnum):
    """How the stiffness is given (``stiffness.form``)."""

    SHEAR = 'shear'
    MATRIX = 'matrix'


class DampingForm(StrEnum):
    """How the damping is given (``damping.form``)."""

    MODAL = 'modal'
    RAYLEIGH = 'rayleigh'
    MATRIX = 'matrix'


@dataclass(frozen=True)
class SubstructureConfig(SampleRateSetting):
    """Validated parameters of the numerical substructure; :attr:`frame` is the frame they describe."""

    NODE: ClassVar[str] = NODE

    mass: tuple[float, ...] = setting(
        'mass', STAND_IN_MASSES, 'floor masses (n values) or full mass matrix (n*n), kg', min_length=1
    )
    stiffness_form: StiffnessForm = setting(
        'stiffness.form', StiffnessForm.SHEAR, 'how stiffness is given', choices=StiffnessForm
    )
    stiffness_storeys: tuple[float, ...] = setting(
        'stiffness.storeys',
        STAND_IN_STOREY_STIFFNESSES,
        'storey stiffnesses of a shear building, storey 1 (ground to floor 1) first, N/m',
        low=0.0,
    )
    stiffness_matrix: tuple[float, ...] = setting(
        'stiffness.matrix', (), 'full stiffness matrix, row-major n*n, N/m', kind='double_array'
    )
    damping_form: DampingForm = setting('damping.form', DampingForm.MODAL, 'how damping is given', choices=DampingForm)
    damping_ratios: tuple[float, ...] = setting(
        'damping.ratios',
        (STAND_IN_DAMPING_RATIO,),
        'modal: one ratio for all modes or one per mode; rayleigh: one or two ratios',
        low=0.0,
        high=0.99,
    )
    damping_rayleigh_frequencies: tuple[float, ...] = setting(
        'damping.rayleigh_frequencies',
        (),
        'the two frequencies of the Rayleigh ratios, Hz (empty: lowest and highest mode)',
        kind='double_array',
        low=0.0,
    )
    damping_matrix: tuple[float, ...] = setting(
        'damping.matrix', (), 'full damping matrix, row-major n*n, N s/m', kind='double_array'
    )
    damper_direction: tuple[float, ...] = setting(
        'damper.direction',
        (1.0, 0.0, 0.0),
        'Gamma: specimen displacement x_d = Gamma . x; its force acts as -Gamma f_e (Eq. 1)',
    )
    influence: tuple[float, ...] = setting('influence', (1.0, 1.0, 1.0), 'ground-motion influence vector iota (Eq. 1)')
    check_frequencies: tuple[float, ...] = setting(
        'check.frequencies',
        (),
        'expected lowest natural frequencies, Hz (empty: no check)',
        kind='double_array',
        low=0.0,
    )
    check_tolerance: float = setting('check.tolerance', 0.01, 'relative tolerance of check.frequencies', low=0.0)
    integrator: IntegratorKind = setting('integrator', IntegratorKind.CR, 'integration scheme', choices=IntegratorKind)
    record: str = setting(
        'record',
        'elcentro',
        f'bundled record ({", ".join(bundled_records())}) or path of a PEER .AT2 or two-column text file',
    )
    record_units: str = setting(
        'record_units',
        'auto',
        "acceleration units of the record (auto: g in an AT2; in text, the header's bracketed unit, else m/s^2)",
        choices=UNIT_CHOICES,
    )
    resampling: str = setting(
        'resampling', 'linear', 'how the record is brought to sample_rate', choices=RESAMPLING_METHODS
    )
    scale: float = setting('scale', 0.5, 'factor on the record, > 0 (0.5 x El Centro in the paper)', low=1e-9)
    duration: float = setting(
        'duration', 0.0, "seconds of the record to run (0: the whole record; at most the record's length)", low=0.0
    )
    pad: float = setting('pad', 0.0, 'seconds of zero ground motion (free vibration) after the record', low=0.0)

    @cached_property
    def frame(self) -> Frame:
        """The frame of the mass, stiffness, damping, damper and influence keys (checked, Eq. 1).

        Raises
        ------
        ParameterError
            Naming the key that makes the frame invalid.
        """
        return _frame(self.values(), self.sources)

    def check(self) -> None:
        """The frame valid, its lowest modes where ``check.frequencies`` expects them, the record there."""
        _check_frequencies(self.frame, self.values(), self.sources)
        if not record_exists(self.record):
            raise self.error(
                'record',
                f'a bundled record ({", ".join(bundled_records())}) or an existing .AT2 or two-column text file',
                'no such record',
            )

    @property
    def dofs(self) -> int:
        """Number of floors of the frame."""
        return self.frame.n_dof

    @property
    def dt(self) -> float:
        """Integration step, s."""
        return 1.0 / self.sample_rate

    @cached_property
    def record_motion(self) -> GroundMotion:
        """The record as read (checked: finite, plausible), before resampling, scaling and trimming.

        Raises
        ------
        ParameterError
            Naming ``record`` when the file cannot be read or is not a plausible record.
        """
        try:
            return load_record(self.record, units=self.record_units)
        except (RecordError, FileNotFoundError) as exc:
            raise self.error('record', 'a readable ground-motion record', str(exc)) from exc

    def run_steps(self) -> int:
        """The run's number of steps, ``(duration or the record's length) + pad`` times ``sample_rate``.

        Computed from the record as read, before anything of the run's length is allocated.

        Raises
        ------
        ParameterError
            Naming ``duration``, ``pad``, ``record`` or ``sample_rate`` when the run would be longer
            than :data:`MAX_STEPS`.
        """
        seconds = self.duration if self.duration > 0.0 else self.record_motion.duration
        steps = (seconds + self.pad) * self.sample_rate
        if steps <= MAX_STEPS:
            return round(steps)
        if (seconds + self.pad) * 1024.0 <= MAX_STEPS:
            key = 'sample_rate'
        elif self.pad > seconds:
            key = 'pad'
        else:
            key = 'duration' if self.duration > 0.0 else 'record'
        raise self.error(
            key,
            f'a run of at most {MAX_STEPS} steps',
            f'(duration {seconds:g} s + pad {self.pad:g} s) x sample_rate {self.sample_rate:g} Hz = {steps:.3g} steps',
        )

    def _check_duration_within_record(self) -> None:
        """A ``duration`` past the record's end is refused: zero ground motion after it is ``pad``, said so."""
        record = self.record_motion
        if self.duration > 0.0 and round(self.duration * self.sample_rate) > round(record.duration * self.sample_rate):
            raise self.error(
                'duration',
                f"at most the record's length, {record.duration:g} s ({len(record)} samples at dt {record.dt:g} s); "
                'for free vibration after the record set numerical_substructure.pad (seconds of zero ground motion '
                'after it) in a parameter file',
                f'past the end of the record {record.source or record.name}',
            )

    def ground_motion(self) -> GroundMotion:
        """The record at ``sample_rate``, scaled, trimmed to ``duration`` (when > 0) and padded by ``pad``.

        Raises
        ------
        ParameterError
            Naming ``record`` when the file cannot be read; ``scale`` when the scaled peak ground
            acceleration is above :data:`~numerical_substructure.ground_motion.PLAUSIBLE_PGA`; the key
            that makes the run longer than :data:`MAX_STEPS` (:meth:`run_steps`); ``duration`` when it
            runs past the record's end (zero ground motion after the record is ``pad``, asked for by name).
        """
        record = self.record_motion
        self.run_steps()  # raises before anything of the run's length is allocated
        self._check_duration_within_record()
        peak = record.pga * self.scale
        if peak > PLAUSIBLE_PGA:
            raise self.error(
                'scale',
                f'at most {PLAUSIBLE_PGA / record.pga:.3g}: a peak ground acceleration of at most '
                f'{PLAUSIBLE_PGA / STANDARD_GRAVITY:g} g',
                f'{record.pga / STANDARD_GRAVITY:.3g} g x {self.scale:g} = {peak / STANDARD_GRAVITY:.3g} g',
            )
        try:
            motion = record.resampled(self.sample_rate, self.resampling).scaled(self.scale)
        except RecordError as exc:
            raise self.error('record', 'a readable ground-motion record', str(exc)) from exc
        if self.duration > 0.0:
            motion = motion.trimmed(self.duration)
        return motion.padded(self.pad)


SUBSTRUCTURE_SCHEMA = SubstructureConfig.schema()


def _frame(values: Mapping[str, Any], sources: Mapping[str, str]) -> Frame:
    stiffness_key = 'stiffness.storeys' if values['stiffness.form'] == 'shear' else 'stiffness.matrix'
    damping_key = 'damping.matrix' if values['damping.form'] == 'matrix' else 'damping.ratios'
    if values['stiffness.form'] == 'shear':
        storeys = values['stiffness.storeys']
        if not storeys:
            raise _error(values, sources, stiffness_key, 'one storey stiffness (N/m) per floor', 'the list is empty')
        n = len(storeys)
        K = shear_stiffness(storeys)
    else:
        n = _square_size(values, sources, 'stiffness.matrix')
        K = np.reshape(values['stiffness.matrix'], (n, n))
    M = _mass(values, sources, n)
    keys = {
        'mass': 'mass',
        'stiffness': stiffness_key,
        'damping': damping_key,
        'damper_direction': 'damper.direction',
        'influence': 'influence',
    }
    gamma, iota = np.asarray(values['damper.direction']), np.asarray(values['influence'])
    try:
        Frame(M, np.zeros((n, n)), K, gamma, iota)  # M, K, Gamma and iota first: damping is built from M and K
        return Frame(M, _damping(values, sources, M, K, n), K, gamma, iota)
    except FrameError as exc:
        key = keys[exc.quantity]
        raise _error(values, sources, key, _expected(key, n), exc.message) from None
    except np.linalg.LinAlgError as exc:
        raise _error(values, sources, 'mass', 'a positive-definite mass matrix', str(exc)) from None


def _mass(values: Mapping[str, Any], sources: Mapping[str, str], n: int) -> np.ndarray:
    mass = values['mass']
    if len(mass) == n:
        return np.diag(mass)
    if len(mass) == n * n:
        return np.reshape(mass, (n, n))
    raise _error(values, sources, 'mass', _expected('mass', n), f'{len(mass)} values for {n} floors')


def _damping(values: Mapping[str, Any], sources: Mapping[str, str], M: np.ndarray, K: np.ndarray, n: int) -> np.ndarray:
    form = values['damping.form']
    if form == 'matrix':
        if len(values['damping.matrix']) != n * n:
            raise _error(
                values,
                sources,
                'damping.matrix',
                _expected('damping.matrix', n),
                f'{len(values["damping.matrix"])} values for {n} floors',
            )
        return np.reshape(values['damping.matrix'], (n, n))
    ratios = values['damping.ratios']
    allowed = (1, n) if form == 'modal' else (1, 2)
    if len(ratios) not in allowed:
        raise _error(values, sources, 'damping.ratios', _expected(f'damping.ratios.{form}', n), f'{len(ratios)} ratios')
    if form == 'modal':
        return modal_damping(M, K, ratios)
    frequencies = values['damping.rayleigh_frequencies']
    if len(frequencies) not in (0, 2) or any(f <= 0.0 for f in frequencies):
        raise _error(
            values,
            sources,
            'damping.rayleigh_frequencies',
            'two positive frequencies (Hz) or none',
            f'{len(frequencies)} values',
        )
    return rayleigh_damping(M, K, ratios, frequencies or None)


def _check_frequencies(frame: Frame, values: Mapping[str, Any], sources: Mapping[str, str]) -> None:
    expected = values['check.frequencies']
    if not expected:
        return
    if len(expected) > frame.n_dof:
        raise _error(
            values, sources, 'check.frequencies', f'at most {frame.n_dof} frequencies (Hz)', f'{len(expected)} given'
        )
    actual = frame.modes().frequencies[: len(expected)]
    tolerance = values['check.tolerance']
    for mode, (want, got) in enumerate(zip(expected, actual, strict=True), start=1):
        if not math.isclose(got, want, rel_tol=tolerance):
            raise _error(
                values,
                sources,
                'check.frequencies',
                f'frequencies the frame has (Hz): {np.round(actual, 4).tolist()}',
                f'mode {mode} of the frame is {got:.4g} Hz, not {want:g} Hz within {100 * tolerance:g} %; fix the '
                'mass/stiffness values or the expected frequencies',
            )


def _square_size(values: Mapping[str, Any], sources: Mapping[str, str], key: str) -> int:
    size = len(values[key])
    n = math.isqrt(size)
    if size == 0 or n * n != size:
        raise _error(values, sources, key, 'n*n values of a square matrix, row-major', f'{size} values')
    return n


def _expected(key: str, n: int) -> str:
    return {
        'mass': f'{n} floor masses or a {n}x{n} symmetric positive-definite matrix (kg)',
        'stiffness.storeys': f'{n} positive storey stiffnesses (N/m)',
        'stiffness.matrix': f'a {n}x{n} symmetric positive-definite matrix, row-major (N/m)',
        'damping.matrix': f'a {n}x{n} symmetric positive semi-definite matrix, row-major (N s/m)',
        'damping.ratios': f'1 or {n} modal ratios in [0, 0.99]',
        'damping.ratios.modal': f'1 or {n} modal ratios in [0, 0.99]',
        'damping.ratios.rayleigh': '1 or 2 ratios in [0, 0.99]',
        'damper.direction': f'{n} values, not all zero, e.g. [1.0, 0.0, 0.0] for ground to floor 1',
        'influence': f'{n} values (ones for a horizontal shear frame)',
    }[key]


def _error(
    values: Mapping[str, Any], sources: Mapping[str, str], key: str, expected: str, reason: str
) -> ParameterError:
    value = values[key]
    shown = list(value) if isinstance(value, tuple) else value
    return ParameterError(sources.get(key, DEFAULT_SOURCE), NODE, key, shown, expected, reason)
