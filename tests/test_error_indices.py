"""Error indices against closed forms: delayed and scaled sines, integer and fractional delays."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from numerical_substructure.error_indices import (
    benchmark_indices,
    delay_by_cross_correlation,
    equivalent_frequency,
    frequency_evaluation_index,
    paper_indices,
    rounded_as_the_benchmark,
    tracking_error,
)

FS = 1024.0
T = np.arange(40960) / FS  # 40 s, a whole number of periods of every test frequency below


def _sine(f: float, delay: float = 0.0, amplitude: float = 1.0) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * f * (T - delay))


def _fractionally_delayed(x: np.ndarray, delay: float) -> np.ndarray:
    # Exact band-limited delay by an FFT phase ramp (periodic signal).
    f = np.fft.rfftfreq(x.size, 1 / FS)
    return np.fft.irfft(np.fft.rfft(x) * np.exp(-2j * np.pi * f * delay), x.size)


@pytest.mark.parametrize(('f', 'delay'), [(2.0, 1.5e-3), (2.9, 4e-3), (8.7, 0.7e-3), (1.0, -2.2e-3)])
def test_paper_indices_of_a_delayed_sine(f: float, delay: float) -> None:
    # Closed form, x_d = a sin(w t), x_m = a sin(w (t - D)): |e| = 2 a |sin(w D / 2)|, so
    # J1 = 2 |sin(w D/2)|, J2 = sqrt(2) |sin(w D/2)|, J3 = sqrt(2) a |sin(w D/2)| (Eq. 40-42).
    a = 0.004
    s = abs(np.sin(np.pi * f * delay))
    J = paper_indices(_sine(f, amplitude=a), _sine(f, delay, a))
    assert pytest.approx(2 * s, rel=1e-4) == J['J1']
    assert pytest.approx(np.sqrt(2) * s, rel=1e-3) == J['J2']
    assert pytest.approx(np.sqrt(2) * a * s, rel=1e-4) == J['J3']


def test_perfect_tracking() -> None:
    x = _sine(2.0)
    assert paper_indices(x, x) == {'J1': 0.0, 'J2': 0.0, 'J3': 0.0}
    assert delay_by_cross_correlation(x, x, FS) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(tracking_error(x, x + 1.0), 1.0, rtol=1e-15)


@pytest.mark.parametrize(('f', 'delay'), [(2.0, 1.5e-3), (2.89, 1.5e-3), (5.0, 4e-3), (1.0, -2.2e-3), (3.0, 0.0)])
def test_delay_of_a_sine_to_a_fraction_of_a_sample(f: float, delay: float) -> None:
    assert delay_by_cross_correlation(_sine(f), _sine(f, delay, 0.9), FS) == pytest.approx(delay, abs=1e-6)


def test_delay_of_band_limited_noise() -> None:
    # Seeded white noise low-passed at 20 Hz, delayed by 1.536 samples (NUMBERS.md: alpha = Td fs for setup A).
    rng = np.random.default_rng(11)
    b, a = scipy.signal.butter(4, 20 / (FS / 2))
    x_d = scipy.signal.lfilter(b, a, rng.standard_normal(T.size))
    x_m = _fractionally_delayed(x_d, 1.536 / FS)
    assert delay_by_cross_correlation(x_d[100:-100], x_m[100:-100], FS) * FS == pytest.approx(1.536, abs=0.01)


def test_delay_limited_to_max_delay() -> None:
    # A delay beyond the search window gives the window's edge.
    assert delay_by_cross_correlation(_sine(0.5), _sine(0.5, 0.2), FS, max_delay=0.05) == pytest.approx(51 / FS)


def test_benchmark_indices_of_an_integer_delay() -> None:
    # Closed forms: J1 = 3 samples = 2.9297 ms; J2 = 100 * 2 |sin(w D / 2)| (std of a zero-mean sine);
    # J3 = 100 * max|e| / max|x_d| = 200 |sin(w D / 2)| (to the sampling of the peak).
    f, delay = 2.0, 3 / FS
    s = abs(np.sin(np.pi * f * delay))
    J = benchmark_indices(_sine(f), _sine(f, delay), FS)
    assert set(J) == {'J1', 'J2', 'J3'}
    assert J['J1'] == pytest.approx(3000 / FS)
    assert J['J2'] == pytest.approx(200 * s, rel=1e-4)
    assert J['J3'] == pytest.approx(200 * s, rel=1e-3)


def test_benchmark_floor_indices() -> None:
    reference = np.column_stack([_sine(2.89, amplitude=a) for a in (0.01, 0.02, 0.025)])
    floors = reference * [1.0, 1.1, 0.95]
    x_m = reference[:, 0] * 1.02
    J = benchmark_indices(reference[:, 0], x_m, FS, floors=floors, reference=reference)
    assert J['J4'] == pytest.approx(2.0, rel=1e-9)  # 100 std(0.02 x) / std(x)
    assert J['J5'] == pytest.approx(2.0, rel=1e-9)
    assert J['J6'] == pytest.approx(10.0, rel=1e-9)
    assert J['J7'] == pytest.approx(5.0, rel=1e-9)
    assert J['J8'] == pytest.approx(10.0, rel=1e-9)
    assert J['J9'] == pytest.approx(5.0, rel=1e-9)
    only_reference = benchmark_indices(reference[:, 0], x_m, FS, reference=reference)
    assert 'J5' in only_reference
    assert 'J6' not in only_reference


@pytest.mark.parametrize(('f', 'delay', 'amplitude'), [(2.0, 1.5e-3, 0.9), (5.0, 4e-3, 1.05), (8.0, -1e-3, 1.0)])
def test_fei_of_a_delayed_scaled_sine(f: float, delay: float, amplitude: float) -> None:
    # On an FFT bin, X_m / X_d = A exp(-j 2 pi f D) exactly: FEI gives (A, D) (Guo et al. 2014).
    for power in (1.0, 2.0, 4.0):
        fei = frequency_evaluation_index(_sine(f), _sine(f, delay, amplitude), FS, weight_power=power)
        assert fei.amplitude == pytest.approx(amplitude, rel=1e-9)
        assert fei.delay == pytest.approx(delay, rel=1e-6)
    assert equivalent_frequency(_sine(f), FS) == pytest.approx(f, rel=1e-9)


def test_fei_weights_and_band() -> None:
    # Two sines, the second 10 times weaker and delayed differently; |X_d|^l weights favour the first.
    x_d = _sine(2.0) + 0.1 * _sine(20.0)
    x_m = _sine(2.0, 1e-3) + 0.1 * _sine(20.0, 5e-3)
    strong = frequency_evaluation_index(x_d, x_m, FS, weight_power=8.0)
    assert strong.delay == pytest.approx(1e-3, rel=1e-4)
    band = frequency_evaluation_index(x_d, x_m, FS, f_max=10.0)
    assert band.delay == pytest.approx(1e-3, rel=1e-9)
    # l = 2: f_eq = (1 * 2 + 0.01 * 20) / 1.01 Hz (closed form of the weighted mean).
    assert equivalent_frequency(x_d, FS) == pytest.approx(2.2 / 1.01, rel=1e-9)
    amplitude, delay = band
    assert (amplitude, delay) == (band.amplitude, band.delay)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match='x_m has 4'):
        paper_indices(np.ones(5), np.ones(4))
    with pytest.raises(ValueError, match='at least 3'):
        paper_indices(np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match='not finite'):
        paper_indices(np.array([1.0, np.inf, 0.0]), np.zeros(3))
    with pytest.raises(ValueError, match='all zeros'):
        paper_indices(np.zeros(10), np.ones(10))
    with pytest.raises(ValueError, match='constant'):
        benchmark_indices(np.zeros(10), np.ones(10), FS)
    with pytest.raises(ValueError, match='no spectral content'):
        frequency_evaluation_index(np.zeros(64), np.ones(64), FS)
    with pytest.raises(ValueError, match='positive power'):
        frequency_evaluation_index(_sine(2.0), _sine(2.0), FS, weight_power=0.0)
    with pytest.raises(ValueError, match=r'\(N, 3\)'):
        benchmark_indices(_sine(2.0), _sine(2.0), FS, reference=np.zeros((T.size, 2)))


def test_rounded_as_the_benchmark_rounds_halves_away_from_zero_as_matlab_does() -> None:
    # F4_evaluation.m: J1 = round(10000 delay) / 10 (ms), Jn = round(10000 ratio) / 100 (%)
    exact = {'J1': 0.732421875, 'J2': 0.125, 'J3': 10.4049, 'J9': 0.005}
    rounded = rounded_as_the_benchmark(exact)
    assert rounded['J1'] == 0.7  # 3 steps at 4096 Hz
    assert rounded['J2'] == 0.13  # Python's round(12.5) is 12: MATLAB's is 13
    assert rounded['J3'] == 10.4
    assert rounded['J9'] == 0.01  # round(0.5): MATLAB 1, Python 0
    assert set(rounded) == set(exact)
