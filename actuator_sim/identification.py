"""System identification of the actuator, the paper's design stage 1 (Fig. 8, 10, 11).

The rig is driven from rest with band-limited white noise (BLWN); the frequency response from
command to LVDT is estimated by Welch's H1 with its coherence; a transfer function is fitted by
:func:`actuator_sim.curve_fit.fit_transfer_function`, weighted by the coherence; and the LVDT
noise PSD is measured with zero command (Fig. 11b).

Safe by construction: before the test, a probe (the start of the same BLWN at ``probe.fraction`` of
its amplitude) measures the peak stroke, velocity (of x_m, low-passed at twice the bandwidth) and
force it causes. Below the limits the rig is linear in the command, so these peaks scale with the
amplitude; the test's amplitude is lowered, where needed, until the predicted peaks stay below
``limit_fraction`` of the actuator's limits (:class:`RigLimits`). A probe that itself meets a limit
is repeated ten times lower; a test in which a limit acts all the same is a fault
(:class:`IdentificationLimitError`), not a warning after the fact.

Timing: at step k the rig holds x_c[k] for one sample and returns x_m[k] at its end (the loop of
section 2.1).  The sampled response is then ``z G_zoh(z)``, about ``G(j w) e^{+j w h / 2}``; the
estimate is multiplied by ``e^{-j w h} j w h / (1 - e^{-j w h})`` so that the fit is the
continuous plant whose ZOH discretization the controller uses.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from actuator_sim.curve_fit import TransferFit, fit_transfer_function
from actuator_sim.rig import Rig, SimulatedRig, run_sequence
from riac_msgs_py.config import SampleRateSetting, SeedSetting, setting
from riac_msgs_py.errors import DesignError, ParameterError, RiacError
from riac_msgs_py.status import StudyName

NODE = StudyName.IDENTIFICATION.value

#: The band over which an identified plant is judged by default, Hz (the project's acceptance band,
#: CHOSEN: the band the tracking tests reach in simulation, NUMBERS.md).
IDENTIFICATION_BAND = 30.0

#: Random stream number of the BLWN command.
BLWN_STREAM = 3

#: Coherent frequency points needed per fitted coefficient.
MIN_POINTS_PER_UNKNOWN = 4

#: A probe that meets a limit is repeated at 1 / PROBE_BACKOFF of its amplitude, at most PROBE_TRIES times.
PROBE_BACKOFF = 10.0
PROBE_TRIES = 3

#: The measured FRF departs from the fit by more than this, dB: a residual peak (a mode the fit misses).
RESIDUAL_PEAK_DB = 3.0


class IdentificationLimitError(RiacError, RuntimeError):
    """The identification cannot stay within the rig's limits (or a limit acted during its test)."""


@dataclass(frozen=True)
class RigLimits:
    """The limits an identification must keep clear of: stroke (m), velocity (m/s), force (N), each +/-."""

    stroke: float
    velocity: float
    force: float

    def values(self) -> dict[str, float]:
        """By name: stroke, velocity, force."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class IdentificationConfig(SampleRateSetting, SeedSetting):
    """Validated identification settings (the ``identification`` section; SI units)."""

    NODE: ClassVar[str] = NODE

    amplitude: float = setting('amplitude', 1.0e-3, 'RMS of the BLWN command, m', low=1e-12)
    bandwidth: float = setting('bandwidth', 50.0, 'BLWN bandwidth, the top of the fitted band, Hz', low=1e-3)
    duration: float = setting('duration', 64.0, 'length of the BLWN record after settling, s', low=0.1)
    settle_time: float = setting('settle_time', 2.0, 'fade-in and transient discarded at the start, s', low=0.0)
    segment_length: int = setting('segment_length', 4096, 'Welch segment, samples (resolution fs / segment)', low=16)
    damper: bool = setting('damper', False, 'identify with the MR damper attached (at mr_damper.voltage)')
    limit_fraction: float = setting(
        'limit_fraction',
        0.5,
        'the test keeps its predicted peak stroke, velocity and force below this fraction of the limits',
        low=1e-6,
        high=1.0,
    )
    probe_fraction: float = setting(
        'probe.fraction', 0.1, 'amplitude of the probe before the test, as a fraction of amplitude', low=1e-6, high=1.0
    )
    probe_duration: float = setting(
        'probe.duration',
        8.0,
        'length of the probe after settling (at most duration), s: the start of the test signal',
        low=0.1,
    )
    noise_duration: float = setting('noise_duration', 16.0, 'zero-command record for the noise PSD, s', low=0.0)
    numerator_order: int = setting('fit.numerator_order', 0, 'order of the fitted numerator', low=0)
    denominator_order: int = setting('fit.denominator_order', 4, 'order of the fitted denominator (Eq. 2: 4)', low=1)
    iterations: int = setting('fit.iterations', 30, 'Sanathanan-Koerner iterations', low=0)
    min_coherence: float = setting(
        'fit.min_coherence', 0.5, 'points of lower coherence get no weight', low=0.0, high=1.0
    )

    def check(self) -> None:
        """The band below Nyquist, a segment within the record, a proper fit."""
        nyquist = self.sample_rate / 2.0
        if self.bandwidth >= nyquist:
            raise self.error('bandwidth', f'a bandwidth below the Nyquist frequency {nyquist:g} Hz')
        if self.segment_length > self.duration * self.sample_rate:
            raise self.error('segment_length', f'at most duration * sample_rate = {self.duration * self.sample_rate:g}')
        if self.numerator_order > self.denominator_order:
            raise self.error('fit.numerator_order', f'at most fit.denominator_order = {self.denominator_order}')


IDENTIFICATION_SCHEMA = IdentificationConfig.schema()


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` measured and fitted.

    Attributes
    ----------
    fit : TransferFit
    frequency, response, coherence : ndarray
        The H1 estimate (timing-corrected) and its coherence, 0 < f <= bandwidth.
    noise_frequency, noise_psd : ndarray
        One-sided PSD of the LVDT with zero command, m^2/Hz (empty if not measured).
    saturated_steps : int
        Steps of the BLWN run on which an actuator limit acted (-1 if the rig cannot tell).
    bandwidth : float
        Hz.
    amplitude, requested_amplitude : float
        RMS of the test's command as run and as configured, m (lower when the probe said so).
    peak_fractions : dict
        The test's measured peak stroke, velocity and force, each as a fraction of its limit.
    min_coherence : float
        Points of lower coherence were not fitted, and are not judged against the fit.
    """

    fit: TransferFit
    frequency: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64]
    noise_frequency: NDArray[np.float64]
    noise_psd: NDArray[np.float64]
    saturated_steps: int
    bandwidth: float
    amplitude: float
    requested_amplitude: float
    peak_fractions: dict[str, float]
    min_coherence: float

    def residual_peaks(self, threshold_db: float = RESIDUAL_PEAK_DB) -> list[dict[str, float]]:
        """Where the measurement departs from the fit by more than ``threshold_db`` (points fitted only).

        One entry per run of such points: the frequency of its largest departure and the
        measured / fit magnitude ratio there.
        """
        fitted = self.fit.frequency_response(self.frequency)
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = np.abs(self.response) / np.abs(fitted)
        departure = np.abs(20.0 * np.log10(ratio))
        outside = np.isfinite(departure) & (departure > threshold_db) & (self.coherence >= self.min_coherence)
        peaks = []
        for run in np.split(np.flatnonzero(outside), np.flatnonzero(np.diff(np.flatnonzero(outside)) > 1) + 1):
            if run.size:
                worst = int(run[np.argmax(departure[run])])
                peaks.append({'frequency_hz': float(self.frequency[worst]), 'ratio': float(ratio[worst])})
        return peaks

    def summary(self, band: float = IDENTIFICATION_BAND) -> dict[str, Any]:
        """Numbers for ``--json``: the fit, and its largest errors against the measurement to ``band`` Hz."""
        magnitude, phase = response_errors(
            self.fit.frequency_response(self.frequency), self.response, self.frequency, band
        )
        return {
            'numerator': list(self.fit.numerator),
            'denominator': list(self.fit.denominator),
            'fit_error': self.fit.fit_error,
            'bandwidth_hz': self.bandwidth,
            'poles': [[float(p.real), float(p.imag)] for p in np.roots(self.fit.denominator)],
            'dc_gain': self.fit.numerator[-1] / self.fit.denominator[-1],
            'max_magnitude_error_vs_measured': magnitude,
            'max_phase_error_deg_vs_measured': phase,
            'error_band_hz': band,
            'min_coherence_in_band': float(np.min(self.coherence[self.frequency <= band])),
            'noise_rms': float(np.sqrt(np.trapezoid(self.noise_psd, self.noise_frequency)))
            if len(self.noise_psd)
            else None,
            'saturated_steps': self.saturated_steps,
            'amplitude_m': self.amplitude,
            'requested_amplitude_m': self.requested_amplitude,
            'peak_fraction_of_limits': dict(self.peak_fractions),
            'residual_peaks': self.residual_peaks(),
        }


def band_limited_white_noise(
    count: int, sample_rate: float, bandwidth: float, rms: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Gaussian white noise with every component above ``bandwidth`` (and the mean) removed.

    The spectrum is cut in one FFT of the whole record (an ideal low-pass) and the result scaled
    to the given RMS.
    """
    white = rng.standard_normal(count)
    spectrum = np.fft.rfft(white)
    spectrum[np.fft.rfftfreq(count, 1.0 / sample_rate) > bandwidth] = 0.0
    spectrum[0] = 0.0
    noise = np.fft.irfft(spectrum, count)
    return np.asarray(noise * (rms / np.std(noise)))


def faded_in(signal: NDArray[np.float64], settle: int) -> NDArray[np.float64]:
    """``signal`` with its first ``settle`` samples faded in by a half-cosine (in place; returned)."""
    if settle:
        signal[:settle] *= 0.5 - 0.5 * np.cos(np.pi * np.arange(settle) / settle)
    return signal


def frf_h1(
    x: ArrayLike, y: ArrayLike, sample_rate: float, segment_length: int
) -> tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.float64]]:
    """Welch H1 estimate ``S_xy / S_xx`` and coherence ``|S_xy|^2 / (S_xx S_yy)`` (Hann, 50 % overlap)."""
    kwargs: dict[str, Any] = {'fs': sample_rate, 'nperseg': segment_length, 'window': 'hann'}
    frequency, s_xy = signal.csd(x, y, **kwargs)
    _, s_xx = signal.welch(x, **kwargs)
    _, s_yy = signal.welch(y, **kwargs)
    with np.errstate(divide='ignore', invalid='ignore'):
        response = s_xy / s_xx
        coherence = np.abs(s_xy) ** 2 / (s_xx * s_yy)
    return frequency, response, np.nan_to_num(coherence.real)


def sampling_correction(frequency: ArrayLike, sample_rate: float) -> NDArray[np.complex128]:
    """Factor from the sampled response of the step loop to the continuous plant (module docstring)."""
    wh = 2.0 * np.pi * np.asarray(frequency, dtype=float) / sample_rate
    with np.errstate(divide='ignore', invalid='ignore'):
        hold = np.where(wh == 0.0, 1.0, 1j * wh / (1.0 - np.exp(-1j * wh)))
    return np.asarray(np.exp(-1j * wh) * hold)


def coherence_weight(coherence: ArrayLike, min_coherence: float) -> NDArray[np.float64]:
    """``gamma^2 / (1 - gamma^2)`` (capped at 1e4), zero below ``min_coherence``."""
    c = np.clip(np.asarray(coherence, dtype=float), 0.0, 0.9999)
    return np.asarray(np.where(c >= min_coherence, c / (1.0 - c), 0.0))


def response_errors(fitted: ArrayLike, reference: ArrayLike, frequency: ArrayLike, band: float) -> tuple[float, float]:
    """Largest relative magnitude error and phase error (degrees) of ``fitted`` against ``reference``, f <= band."""
    f = np.asarray(frequency, dtype=float)
    inside = (f > 0.0) & (f <= band)
    ratio = np.asarray(fitted)[inside] / np.asarray(reference)[inside]
    return float(np.max(np.abs(np.abs(ratio) - 1.0))), float(np.max(np.abs(np.degrees(np.angle(ratio)))))


def identify(rig: Rig, config: IdentificationConfig, limits: RigLimits | None = None) -> IdentificationResult:
    """Probe, run the BLWN test and the zero-command noise record on ``rig``, and fit the plant.

    ``limits`` default to the simulated actuator's (``actuator.limits.*``); a rig that is not
    simulated must be given them.

    Raises
    ------
    ParameterError
        When the rig's sample rate differs from the configuration's.
    IdentificationLimitError
        When no amplitude keeps the test within ``limit_fraction`` of the limits, or a limit acted.
    DesignError
        When too few points are coherent enough to fit.
    """
    fs = config.sample_rate
    if not math.isclose(rig.sample_rate, fs):
        raise ParameterError('rig', NODE, 'sample_rate', fs, f"the rig's sample rate, {rig.sample_rate:g} Hz")
    limits = limits if limits is not None else simulated_limits(rig)
    settle = round(config.settle_time * fs)
    count = round(config.duration * fs)
    rng = np.random.default_rng((config.seed, BLWN_STREAM))
    x_c = faded_in(band_limited_white_noise(settle + count, fs, config.bandwidth, config.amplitude, rng), settle)
    amplitude = safe_amplitude(
        rig, x_c[: settle + round(min(config.probe_duration, config.duration) * fs)], config, limits, settle
    )
    if amplitude < config.amplitude:
        x_c *= amplitude / config.amplitude
    x_m, f_e = run_sequence(rig, x_c)
    saturated = rig.actuator.saturated_steps if isinstance(rig, SimulatedRig) else -1
    limit = limits.values()
    fractions = {
        name: float(np.max(np.abs(values))) / limit[name] for name, values in limit_signals(x_m, f_e, config).items()
    }
    if saturated > 0 or max(fractions.values()) >= 1.0:
        worst = max(fractions, key=lambda name: fractions[name])
        raise IdentificationLimitError(
            f'identification.amplitude {amplitude:.4g} m: an actuator limit acted during the test '
            f'({saturated} steps; peak {worst} {100 * fractions[worst]:.0f} % of its limit) although the probe '
            f"predicted at most {100 * config.limit_fraction:g} %: the rig departs from the probe's linear "
            'prediction (a nonlinear specimen, or a preload that the tared load cell does not read); '
            'lower identification.limit_fraction'
        )
    frequency, response, coherence = frf_h1(x_c[settle:], x_m[settle:], fs, config.segment_length)
    band = (frequency > 0.0) & (frequency <= config.bandwidth)
    frequency, coherence = frequency[band], coherence[band]
    response = response[band] * sampling_correction(frequency, fs)
    weight = coherence_weight(coherence, config.min_coherence)
    try:
        unknowns = config.numerator_order + config.denominator_order + 1
        if np.sum(weight > 0.0) < MIN_POINTS_PER_UNKNOWN * unknowns:
            raise ValueError(f'fewer than {MIN_POINTS_PER_UNKNOWN * unknowns} points for {unknowns} coefficients')
        fit = fit_transfer_function(
            frequency,
            response,
            weight,
            numerator_order=config.numerator_order,
            denominator_order=config.denominator_order,
            iterations=config.iterations,
        )
    except ValueError as exc:
        raise DesignError(
            'fit.min_coherence',
            f'{exc}: {int(np.sum(weight > 0))} of {len(weight)} points reach coherence {config.min_coherence:g}; '
            'raise identification.amplitude or lower fit.min_coherence',
        ) from exc
    noise_count = round(config.noise_duration * fs)
    if noise_count >= config.segment_length:
        quiet, _ = run_sequence(rig, np.zeros(noise_count))
        noise_frequency, noise_psd = signal.welch(quiet, fs=fs, nperseg=config.segment_length)
    else:
        noise_frequency, noise_psd = np.zeros(0), np.zeros(0)
    return IdentificationResult(
        fit,
        frequency,
        response,
        coherence,
        noise_frequency,
        noise_psd,
        saturated,
        config.bandwidth,
        amplitude,
        config.amplitude,
        fractions,
        config.min_coherence,
    )


def simulated_limits(rig: Rig) -> RigLimits:
    """The simulated actuator's stroke, velocity and force limits (``actuator.limits.*``)."""
    if not isinstance(rig, SimulatedRig):
        raise ValueError('a rig that is not simulated: give identify() its limits (RigLimits)')
    config = rig.actuator.config
    return RigLimits(config.stroke_limit, config.velocity_limit, config.force_limit)


def limit_signals(
    x_m: NDArray[np.float64], f_e: NDArray[np.float64], config: IdentificationConfig
) -> dict[str, NDArray[np.float64]]:
    """What each of :class:`RigLimits` is judged on: the stroke x_m (m), its velocity (m/s), the force (N).

    The velocity is the derivative of x_m low-passed at twice the bandwidth (the command has
    nothing above the bandwidth; the LVDT's noise has).
    """
    fs = config.sample_rate
    velocity = np.gradient(x_m) * fs
    b, a = signal.butter(2, min(2.0 * config.bandwidth, 0.4 * fs), fs=fs)
    if x_m.size > 3 * len(a):
        velocity = signal.filtfilt(b, a, velocity)
    return {'stroke': x_m, 'velocity': velocity, 'force': f_e}


def safe_amplitude(
    rig: Rig, probe: NDArray[np.float64], config: IdentificationConfig, limits: RigLimits, settle: int
) -> float:
    """The test's amplitude: the configured one, or lower so that the predicted peaks stay within the limits.

    ``probe`` is the start of the test's command at the configured amplitude; it is run at
    ``probe.fraction`` of it (:data:`PROBE_BACKOFF` times lower again while a limit acts). Each
    signal is split into its value at rest y0 (the first samples, before the fade-in has moved
    the rig; zero for the velocity) and the part that scales with the amplitude, so that at m
    times the configured amplitude its peak is at most ``|y0| + max|y - y0| m / probe scale``.
    """
    scale = config.probe_fraction
    for _ in range(PROBE_TRIES):
        x_m, f_e = run_sequence(rig, probe * scale)
        if not isinstance(rig, SimulatedRig) or rig.actuator.saturated_steps == 0:
            break
        scale /= PROBE_BACKOFF
    else:
        raise IdentificationLimitError(
            f'identification.amplitude {config.amplitude:g} m: a limit acted even on a probe at '
            f'{config.amplitude * scale * PROBE_BACKOFF:.3g} m RMS; lower identification.amplitude'
        )
    rest = max(1, min(settle // 4, round(0.05 * config.sample_rate)))
    multipliers = [1.0]
    by_name = limits.values()
    for name, values in limit_signals(x_m, f_e, config).items():
        limit = by_name[name]
        at_rest = 0.0 if name == 'velocity' else float(np.median(values[:rest]))
        room = config.limit_fraction * limit - abs(at_rest)
        if room <= 0.0:
            raise IdentificationLimitError(
                f'identification.limit_fraction {config.limit_fraction:g}: at rest the {name} is already '
                f'{at_rest:.4g}, at or above that fraction of its limit {limit:g}'
            )
        dynamic = float(np.max(np.abs(values - at_rest)))
        if dynamic > 0.0:
            multipliers.append(scale * room / dynamic)
    return config.amplitude * min(multipliers)
