"""Measurement noise and quantization of the LVDT and the load cell (paper section 2.3, Table II).

The LVDT noise the paper measured with zero input (Figure 11b) is white with a line-frequency peak
(50 Hz in setup A) and a second peak near 120 Hz; setup B's is flat ("well grounded").  Here a
noise sample is the sum of

- white Gaussian noise of a given standard deviation;
- sinusoids at the line frequencies, each with its amplitude and a random (seeded) phase;
- optionally, noise shaped to a measured one-sided PSD read from a two-column file
  (frequency in Hz, PSD in unit^2/Hz), made by an FIR filter on white noise;

and a converter rounds the noisy value to its bits over its range.  Noise is made in blocks with
numpy, outside the per-sample path, from a numpy Generator seeded by ``(seed, stream)``: a run
repeats exactly, and ``reset()`` starts the same sequence again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from riac_msgs_py.compiled import kernel

#: Samples made at a time.
BLOCK = 4096

#: FIR length of the PSD-shaping filter.
PSD_TAPS = 1025


@dataclass(frozen=True)
class NoiseSpec:
    """What one noise stream contains.

    Attributes
    ----------
    white_std : float
        Standard deviation of the white part (unit of the signal).
    line_frequencies, line_amplitudes : tuple of float
        Sinusoids (Hz, amplitude in the unit of the signal); equal lengths.
    psd_frequency, psd : tuple of float
        A measured one-sided PSD (Hz, unit^2/Hz) to shape extra noise to; empty for none.
    """

    white_std: float = 0.0
    line_frequencies: tuple[float, ...] = ()
    line_amplitudes: tuple[float, ...] = ()
    psd_frequency: tuple[float, ...] = ()
    psd: tuple[float, ...] = ()


def read_psd_file(path: str | Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read a two-column (frequency Hz, one-sided PSD unit^2/Hz) text or CSV file.

    Lines starting with ``#`` and a non-numeric header line are skipped.

    Raises
    ------
    ValueError
        When the file has fewer than two rows, negative values or frequencies not increasing.
    OSError
        When the file cannot be read.
    """
    text = Path(path).read_text(encoding='utf-8')
    rows: list[tuple[float, float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.replace(',', ' ').split()
        if not fields or fields[0].startswith('#'):
            continue
        try:
            frequency, value = float(fields[0]), float(fields[1])
        except (ValueError, IndexError):
            if not rows:
                continue
            raise ValueError(f'{path}:{number}: expected two numbers (frequency, PSD)') from None
        rows.append((frequency, value))
    if len(rows) < 2:
        raise ValueError(f'{path}: needs at least two rows of frequency, PSD')
    data = np.array(rows)
    if np.any(data < 0.0) or np.any(np.diff(data[:, 0]) <= 0.0):
        raise ValueError(f'{path}: frequencies must increase and PSD values be >= 0')
    return tuple(data[:, 0].tolist()), tuple(data[:, 1].tolist())


def psd_shaping_filter(spec: NoiseSpec, sample_rate: float) -> NDArray[np.float64]:
    """FIR taps that turn unit-variance white noise into noise of one-sided PSD ``spec.psd``.

    Unit white noise at ``fs`` has the one-sided PSD ``2 / fs``, so the gain is
    ``sqrt(PSD fs / 2)``; the PSD is interpolated linearly and held beyond its last frequency.
    """
    nyquist = sample_rate / 2.0
    grid = np.linspace(0.0, nyquist, 513)
    psd = np.interp(grid, spec.psd_frequency, spec.psd)
    gain = np.sqrt(psd * sample_rate / 2.0)
    from scipy import signal  # here, not at import: scipy.signal takes 2 s to import, and a node needs it rarely

    return np.asarray(signal.firwin2(PSD_TAPS, grid, gain, fs=sample_rate, window='hann'))


class NoiseStream:
    """A seeded, resettable noise sequence, handed out one sample at a time.

    Parameters
    ----------
    spec : NoiseSpec
    sample_rate : float
        Hz.
    seed, stream : int
        The Generator is ``numpy.random.default_rng((seed, stream))``: different streams of one seed
        are independent.
    """

    def __init__(self, spec: NoiseSpec, sample_rate: float, seed: int, stream: int) -> None:
        self.spec = spec
        self.sample_rate = sample_rate
        self.seed = seed
        self.stream = stream
        self._taps = psd_shaping_filter(spec, sample_rate) if any(spec.psd) else None
        self.reset()

    def reset(self) -> None:
        """Start the same sequence again."""
        self._rng = np.random.default_rng((self.seed, self.stream))
        self._phases = self._rng.uniform(0.0, 2.0 * math.pi, len(self.spec.line_frequencies))
        self._zi = np.zeros(len(self._taps) - 1) if self._taps is not None else None
        self._start = 0
        self._samples = np.zeros(0)  # the current block, and the same as a list for next()
        self._block: list[float] = []
        self._index = 0

    def next(self) -> float:
        """The next sample."""
        i = self._index
        if i == len(self._block):
            self._new_block()
            i = 0
        self._index = i + 1
        return self._block[i]

    def take(self, count: int) -> NDArray[np.float64]:
        """The next ``count`` samples at once: what ``count`` calls of :meth:`next` give, leaving the same state."""
        out = np.empty(count)
        filled = 0
        while filled < count:
            if self._index == len(self._block):
                self._new_block()
            chunk = self._samples[self._index : self._index + count - filled]
            out[filled : filled + chunk.size] = chunk
            filled += chunk.size
            self._index += chunk.size
        return out

    def _new_block(self) -> None:
        self._samples = self._make(BLOCK)
        self._block = self._samples.tolist()
        self._index = 0

    def _make(self, count: int) -> NDArray[np.float64]:
        spec = self.spec
        out = self._rng.standard_normal(count) * spec.white_std
        if spec.line_frequencies:
            t = (self._start + np.arange(count)) / self.sample_rate
            for frequency, amplitude, phase in zip(
                spec.line_frequencies, spec.line_amplitudes, self._phases, strict=True
            ):
                out += amplitude * np.sin(2.0 * math.pi * frequency * t + phase)
        if self._taps is not None and self._zi is not None:
            from scipy import signal

            shaped, self._zi = signal.lfilter(self._taps, 1.0, self._rng.standard_normal(count), zi=self._zi)
            out += shaped
        self._start += count
        return out


@dataclass(frozen=True)
class Quantizer:
    """An ideal converter of ``bits`` over ``[-full_scale, full_scale)``: rounds and clips.

    Attributes
    ----------
    bits : int
    full_scale : float
        Half the range, in the unit of the signal.
    """

    bits: int
    full_scale: float

    @property
    def step(self) -> float:
        """One count: ``2 full_scale / 2^bits``."""
        return 2.0 * self.full_scale / 2.0**self.bits

    @property
    def top(self) -> float:
        """Half the counts, ``2^(bits - 1)``: the readings are ``-top .. top - 1`` steps."""
        return float(2 ** (self.bits - 1))

    def __call__(self, value: float) -> float:
        """The converter's reading of ``value``."""
        return converter_reading(value, self.step, self.top)


@kernel
def converter_reading(value: float, step: float, top: float) -> float:
    """An ideal converter's reading of ``value``: rounded to a whole number of ``step``, clipped to -top .. top - 1."""
    count = math.floor(value / step + 0.5)
    return (top - 1.0 if count >= top else -top if count < -top else count) * step
