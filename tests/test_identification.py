"""Tests of actuator_sim.identification and actuator_sim.curve_fit (the paper's design stage 1)."""

from __future__ import annotations

import numpy as np
import pytest
from actuator_setups import assert_refused, setup_parameters
from scipy import signal

from actuator_sim.curve_fit import fit_transfer_function
from actuator_sim.identification import (
    IDENTIFICATION_SCHEMA,
    IdentificationConfig,
    band_limited_white_noise,
    frf_h1,
    identify,
    response_errors,
    sampling_correction,
)
from actuator_sim.plant_models import is_hurwitz
from actuator_sim.rig import SimulatedRig
from riac_msgs_py.errors import DesignError, ParameterError
from riac_msgs_py.parameters import ParameterSet, Sourced
from riac_ros.studies.lab_plots import plot_frf, plot_noise_psd

FS = 1024.0
BAND = 30.0  # the acceptance band, Hz
EQ33 = ((1.0e9,), (1.0, 281.79, 6.0e5, 6.0e7, 1.0e9))
EQ35 = ((3.5e9,), (1.0, 175.47, 3.8e5, 5.5e7, 3.5e9))
EQ36 = ((4.7e9,), (1.0, 639.5, 3.05e5, 7.1e7, 4.5e9))


def response(plant, f):
    s = 2j * np.pi * np.asarray(f)
    return np.polyval(plant[0], s) / np.polyval(plant[1], s)


def with_actuator(parameters: ParameterSet, **values) -> ParameterSet:
    own = dict(parameters.get('actuator', {}))
    own.update({key: Sourced(value, 'test') for key, value in values.items()})
    return {**parameters, 'actuator': own}


def test_blwn_is_band_limited_and_seeded():
    x = band_limited_white_noise(8192, FS, 50.0, 1e-3, np.random.default_rng(1))
    assert np.std(x) == pytest.approx(1e-3, rel=1e-12)
    spectrum = np.abs(np.fft.rfft(x))
    f = np.fft.rfftfreq(8192, 1 / FS)
    assert np.max(spectrum[f > 50.0]) < 1e-12 * np.max(spectrum)
    np.testing.assert_array_equal(x, band_limited_white_noise(8192, FS, 50.0, 1e-3, np.random.default_rng(1)))


def test_h1_and_sampling_correction_give_the_continuous_plant():
    # Eq. 33 discretized by ZOH (scipy) and run with the rig's timing (x_m[k] after x_c[k]): the
    # sampled response z G_zoh(z), corrected, is the continuous plant; so is the H1 estimate of it.
    b, a, _ = signal.cont2discrete(EQ33, 1 / FS, method='zoh')
    f = np.linspace(0.25, 100.0, 400)
    z = np.exp(2j * np.pi * f / FS)
    sampled = z * np.polyval(b.ravel(), z) / np.polyval(a, z)
    magnitude, phase = response_errors(sampled * sampling_correction(f, FS), response(EQ33, f), f, 100.0)
    assert magnitude < 1e-5
    assert phase < 1e-3
    assert response_errors(sampled, response(EQ33, f), f, 100.0)[1] > 15.0  # uncorrected: +w h / 2, 17.6 deg at 100 Hz
    x = band_limited_white_noise(65536, FS, 100.0, 1.0, np.random.default_rng(2))
    y = signal.lfilter(b.ravel(), a, x)
    y = np.append(y[1:], 0.0)  # x_m[k] is the sample after x_c[k] is applied
    f, h, coherence = frf_h1(x, y, FS, 4096)
    inside = (f > 0.0) & (f <= 50.0)
    magnitude, phase = response_errors(
        h[inside] * sampling_correction(f[inside], FS), response(EQ33, f[inside]), f[inside], 50.0
    )
    assert magnitude < 0.015  # Welch's leakage bias (Hann, 0.25 Hz bins), noise-free
    assert phase < 1.5
    assert np.min(coherence[inside]) > 0.99


@pytest.mark.parametrize('plant', [EQ33, EQ35, ((2.0e3, 1.0e9), (1.0, 300.0, 5.0e5, 4.0e7, 1.0e9))])
def test_fit_recovers_exact_data(plant):
    f = np.linspace(0.25, 50.0, 200)
    fit = fit_transfer_function(f, response(plant, f), numerator_order=len(plant[0]) - 1, denominator_order=4)
    np.testing.assert_allclose(fit.denominator, plant[1], rtol=1e-6)
    np.testing.assert_allclose(fit.numerator, plant[0], rtol=1e-6)
    assert fit.fit_error < 1e-8


def test_fit_is_stable_and_weighted():
    # Noisy data with a spurious resonance at 45 Hz that only low-weight points show.
    f = np.linspace(0.25, 50.0, 200)
    rng = np.random.default_rng(3)
    h = response(EQ35, f) * (1.0 + 0.01 * (rng.standard_normal(200) + 1j * rng.standard_normal(200)))
    spoiled = f > 40.0
    h[spoiled] *= 3.0
    weight = np.where(spoiled, 1e-6, 1.0)
    fit = fit_transfer_function(f, h, weight, numerator_order=0, denominator_order=4)
    assert is_hurwitz(fit.denominator)
    magnitude, phase = response_errors(fit.frequency_response(f), response(EQ35, f), f, BAND)
    assert magnitude < 0.01
    assert phase < 1.0


def test_fit_refusals():
    with pytest.raises(ValueError, match='orders'):
        fit_transfer_function([1.0, 2.0], [1.0, 1.0], numerator_order=3, denominator_order=2)
    with pytest.raises(ValueError, match='weighted points'):
        fit_transfer_function([1.0, 2.0], [1.0, 1.0], numerator_order=0, denominator_order=4)


@pytest.mark.parametrize(('setup', 'plant'), [('setup_a', EQ33), ('setup_b', EQ35)])
def test_identify_setups_with_noise(setup, plant, tmp_path):
    # The issue: magnitude within 5 % and phase within 5 degrees up to 30 Hz, noise on.
    parameters = setup_parameters(setup)
    config = IdentificationConfig.from_parameters(parameters)
    rig = SimulatedRig.from_parameters(parameters, damper=config.damper)
    result = identify(rig, config)
    f = result.frequency
    magnitude, phase = response_errors(result.fit.frequency_response(f), response(plant, f), f, BAND)
    assert magnitude < 0.05
    assert phase < 5.0
    assert result.saturated_steps == 0
    assert result.fit.denominator[0] == 1.0
    summary = result.summary()
    assert {'numerator', 'denominator', 'fit_error', 'bandwidth_hz'} <= set(summary)
    assert summary['bandwidth_hz'] == config.bandwidth
    assert plot_frf(result, tmp_path / 'frf.png').stat().st_size > 10_000
    assert plot_noise_psd(result, tmp_path / 'psd.png').stat().st_size > 5_000


def test_noise_psd_shows_setup_a_line_peaks():
    parameters = setup_parameters('setup_a')
    values = {key: sourced.value for key, sourced in parameters.get('identification', {}).items()}
    values.update({'duration': 4.0, 'noise_duration': 16.0})
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), **values})
    result = identify(SimulatedRig.from_parameters(parameters, damper=False), config)
    f, psd = result.noise_frequency, result.noise_psd
    floor = np.median(psd[f > 5.0])
    for line in (50.0, 120.0):
        assert psd[np.argmin(np.abs(f - line))] > 30.0 * floor


def random_plant(rng: np.random.Generator, zero: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A stable fourth-order plant with unit DC gain: a slow and a fast pole pair, maybe a LHP zero."""
    slow = 2 * np.pi * rng.uniform(3.0, 20.0)
    fast = 2 * np.pi * rng.uniform(40.0, 150.0)
    denominator = np.polymul(
        [1.0, 2 * rng.uniform(0.3, 0.9) * slow, slow**2], [1.0, 2 * rng.uniform(0.05, 0.5) * fast, fast**2]
    )
    numerator = [denominator[-1]]
    if zero:
        z = 2 * np.pi * rng.uniform(20.0, 80.0)
        numerator = [denominator[-1] / z, denominator[-1]]
    return tuple(float(v) for v in numerator), tuple(float(v) for v in denominator)


@pytest.mark.parametrize('index', range(5))
def test_identify_plants_it_was_never_tuned_to(index):
    # Random stable plants on setup A's rig (its LVDT, noise with 50/120 Hz peaks, load cell), the
    # velocity limit raised so that the fast ones do not saturate; the last has a zero.
    rng = np.random.default_rng(100 + index)
    plant = random_plant(rng, zero=index == 4)
    parameters = with_actuator(
        setup_parameters('setup_a'),
        **{'plant.numerator': plant[0], 'plant.denominator': plant[1], 'limits.velocity': 1.0},
    )
    identification = {key: sourced.value for key, sourced in parameters.get('identification', {}).items()}
    identification.update({'fit.numerator_order': len(plant[0]) - 1, 'noise_duration': 0.0})
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), **identification})
    result = identify(SimulatedRig.from_parameters(parameters, damper=False), config)
    f = result.frequency
    magnitude, phase = response_errors(result.fit.frequency_response(f), response(plant, f), f, BAND)
    assert magnitude < 0.05, plant
    assert phase < 5.0, plant


def test_damper_on_setup_b_moves_toward_eq36():
    # Control-structure interaction: identified with the damper at 2.25 V (passive on), setup B's
    # plant moves from Eq. 35 toward Eq. 36's SEED coefficients 7.1e7 (s) and 4.7e9 (numerator)...
    parameters = setup_parameters('setup_b')
    values = {key: sourced.value for key, sourced in parameters.get('identification', {}).items()}
    values.update({'damper': True, 'noise_duration': 0.0})
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), **values})
    rig = SimulatedRig.from_parameters(parameters, damper=True)
    assert rig.damper is not None
    rig.damper.voltage = 2.25
    result = identify(rig, config)
    numerator, denominator = result.fit.numerator, result.fit.denominator
    assert denominator[1] > 2.5 * EQ35[1][1]  # the hydraulic resonance is damped (s^3: 175 -> ~750; Eq. 36: 639.5)
    assert denominator[3] == pytest.approx(EQ36[1][3], rel=0.25)
    assert numerator[0] == pytest.approx(EQ36[0][0], rel=0.25)
    # ...but a passive load slows the Eq. 2-9 actuator, while Eq. 36 is faster than Eq. 35 in 0-30 Hz.
    f = result.frequency
    eq35_vs_eq36 = response_errors(response(EQ35, f), response(EQ36, f), f, BAND)
    on_vs_eq36 = response_errors(result.fit.frequency_response(f), response(EQ36, f), f, BAND)
    assert eq35_vs_eq36[1] < on_vs_eq36[1] < 40.0


def test_identify_refuses_sample_rate_mismatch():
    parameters = setup_parameters('setup_a')
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), 'sample_rate': 2048.0})
    with pytest.raises(ParameterError, match='2048') as error:
        identify(SimulatedRig.from_parameters(parameters), config)
    assert error.value.key == 'sample_rate'


def test_identify_refuses_incoherent_data():
    # 1 nm RMS of command is lost in setup A's 3 um LVDT noise: nothing to fit.
    parameters = setup_parameters('setup_a')
    values = {**IDENTIFICATION_SCHEMA.defaults(), 'amplitude': 1e-9, 'noise_duration': 0.0}
    with pytest.raises(DesignError) as error:
        identify(SimulatedRig.from_parameters(parameters), IdentificationConfig.from_values(values))
    assert error.value.key == 'fit.min_coherence'
    assert 'identification.amplitude' in str(error.value)


@pytest.mark.parametrize(
    ('text', 'key'),
    [
        ('    bandwidth: 600.0\n', 'bandwidth'),
        ('    duration: 1.0\n    segment_length: 4096\n', 'segment_length'),
        ('    fit:\n      numerator_order: 5\n', 'fit.numerator_order'),
        ('    amplitude: -1.0\n', 'amplitude'),
        ('    fit:\n      min_coherence: 1.5\n', 'fit.min_coherence'),
    ],
)
def test_refusals_name_the_key(text, key, tmp_path):
    assert_refused(tmp_path, 'identification', text, key, IdentificationConfig.from_parameters)


def two_section_plant(f1: float, f2: float, zeta: float = 0.7) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Two second-order sections at ``f1`` and ``f2`` Hz, unit DC gain."""
    w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
    denominator = np.polymul([1.0, 2 * zeta * w1, w1**2], [1.0, 2 * zeta * w2, w2**2])
    return (float(denominator[-1]),), tuple(float(v) for v in denominator)


def test_a_fast_plant_is_identified_within_the_limits_with_the_default_settings() -> None:
    # The issue: a 22 / 85 Hz plant under 1 mm RMS to 50 Hz met the 90 mm/s limit on 23860 steps and
    # was fitted 44 % off; the probe now lowers the amplitude first.
    plant = two_section_plant(22.0, 85.0)
    parameters = with_actuator(
        setup_parameters('setup_a'), **{'plant.numerator': plant[0], 'plant.denominator': plant[1]}
    )
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), 'noise_duration': 0.0})
    assert (config.amplitude, config.bandwidth) == (1e-3, 50.0)
    result = identify(SimulatedRig.from_parameters(parameters, damper=False), config)
    assert result.saturated_steps == 0
    assert result.amplitude < 0.5 * config.amplitude  # the probe had to lower it
    assert result.peak_fractions['velocity'] <= config.limit_fraction
    magnitude, phase = response_errors(
        result.fit.frequency_response(result.frequency), response(plant, result.frequency), result.frequency, BAND
    )
    assert magnitude < 0.05
    assert phase < 5.0


def test_a_mode_the_fit_misses_is_reported_as_a_residual_peak() -> None:
    # setup A's Eq. 33 with a lightly damped 67 Hz mode (zeta 0.02, as the RTHS benchmark's transfer
    # system has), measured to 100 Hz: a fourth-order fit cannot follow it all.
    w = 2 * np.pi * 67.0
    mode = ([w**2], [1.0, 2 * 0.02 * w, w**2])
    plant = (tuple(np.polymul(EQ33[0], mode[0])), tuple(np.polymul(EQ33[1], mode[1])))
    parameters = with_actuator(
        setup_parameters('setup_a'), **{'plant.numerator': plant[0], 'plant.denominator': plant[1]}
    )
    values = {**IDENTIFICATION_SCHEMA.defaults(), 'bandwidth': 100.0, 'noise_duration': 0.0, 'duration': 32.0}
    result = identify(SimulatedRig.from_parameters(parameters, damper=False), IdentificationConfig.from_values(values))
    peaks = result.residual_peaks()
    assert peaks, 'no residual peak reported'
    for peak in peaks:  # each one real: the true plant departs from the fit there as the measurement says
        f = peak['frequency_hz']
        assert 60.0 <= f <= 100.0
        assert abs(20 * np.log10(peak['ratio'])) > 3.0
        true_ratio = abs(response(plant, [f])[0] / result.fit.frequency_response(np.array([f]))[0])
        assert true_ratio == pytest.approx(peak['ratio'], rel=0.2)
    assert result.summary()['residual_peaks'] == peaks


def test_eq33_has_no_residual_peak() -> None:
    parameters = setup_parameters('setup_a')
    config = IdentificationConfig.from_values({**IDENTIFICATION_SCHEMA.defaults(), 'noise_duration': 0.0})
    assert identify(SimulatedRig.from_parameters(parameters, damper=False), config).residual_peaks() == []
