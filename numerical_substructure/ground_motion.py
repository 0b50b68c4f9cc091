"""Ground motions: read PEER NGA .AT2 and two-column text records, scale, resample, trim and pad.

A record is a uniformly sampled ground acceleration in m/s^2, its first sample
at t = 0 and zero outside the record.  ``load_record('elcentro')`` gives the
bundled 1940 El Centro record (``numerical_substructure/data/elcentro.AT2``, see
``SOURCE.md`` there); any other string is a path to an ``.AT2`` file or to a
two-column text file (time s, acceleration; ``#`` comments, commas or blanks).

Resampling to the step rate is linear interpolation by default, as the RTHS
benchmark problem (Silva et al. 2020) does with its records; ``'bandlimited'``
uses a polyphase anti-aliasing filter (``scipy.signal.resample_poly``) instead.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from riac_msgs_py.errors import RiacError

#: Standard gravity, m/s^2 (the g of PEER records).
STANDARD_GRAVITY = 9.80665

#: Acceleration units a record may be in -> factor to m/s^2; 'auto' reads the AT2 header (text: m/s^2).
UNITS = {'g': STANDARD_GRAVITY, 'm/s^2': 1.0, 'cm/s^2': 0.01}
UNIT_CHOICES = ('auto', *UNITS)

#: The largest plausible peak ground acceleration, m/s^2: 5 g, above the largest recorded (about 4.4 g).
PLAUSIBLE_PGA = 5.0 * STANDARD_GRAVITY

#: The largest sample interval of a record, s (strong-motion records are sampled at 50 Hz or faster).
MAX_RECORD_DT = 1.0

#: The largest record file read, bytes (a 1000 s record at 200 Hz in AT2 form is about 3 MB).
MAX_RECORD_BYTES = 64 << 20

#: Resampling methods.
RESAMPLING_METHODS = ('linear', 'bandlimited')

#: Bundled record name -> file in the package numerical_substructure.data.
BUNDLED_RECORDS = {'elcentro': 'elcentro.AT2'}

_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?')
_NPTS = re.compile(r'NPTS\s*=\s*(\d+)', re.IGNORECASE)
_DT = re.compile(r'DT\s*=\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[Ee][-+]?\d+)?)', re.IGNORECASE)
_OLD_HEADER = re.compile(r'^\s*(\d+)\s+([-+]?(?:\d+\.?\d*|\.\d+)(?:[Ee][-+]?\d+)?)\s+NPTS\s*,\s*DT', re.IGNORECASE)
_JITTER = 0.01  # largest time-step deviation of a two-column file, as a fraction of dt


class RecordError(RiacError, ValueError):
    """A ground-motion record that cannot be read or used."""


@dataclass(frozen=True, eq=False)
class GroundMotion:
    """A uniformly sampled ground acceleration.

    Parameters
    ----------
    name : str
        What the record is (file stem or bundled name).
    dt : float
        Sample interval, s.
    acceleration : ndarray
        Ground acceleration, m/s^2; sample k at t = k dt.
    source : str
        Where it was read from.
    """

    name: str
    dt: float
    acceleration: NDArray[np.float64]
    source: str = ''

    def __post_init__(self) -> None:
        acc = np.array(self.acceleration, dtype=float).reshape(-1)
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise RecordError(f'{self.name}: dt = {self.dt!r}, expected a positive interval in seconds')
        if not np.all(np.isfinite(acc)):
            raise RecordError(f'{self.name}: the acceleration has a value that is not finite')
        acc.setflags(write=False)
        object.__setattr__(self, 'acceleration', acc)
        object.__setattr__(self, 'dt', float(self.dt))

    def __len__(self) -> int:
        return int(self.acceleration.size)

    @property
    def sample_rate(self) -> float:
        """Samples per second, Hz."""
        return 1.0 / self.dt

    @property
    def duration(self) -> float:
        """Length, s (number of samples times dt)."""
        return len(self) * self.dt

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times, s."""
        return np.arange(len(self), dtype=float) * self.dt

    @property
    def pga(self) -> float:
        """Peak ground acceleration, m/s^2."""
        return float(np.max(np.abs(self.acceleration))) if len(self) else 0.0

    def _with(self, acceleration: ArrayLike, dt: float | None = None) -> GroundMotion:
        return GroundMotion(self.name, self.dt if dt is None else dt, np.asarray(acceleration), self.source)

    def scaled(self, factor: float) -> GroundMotion:
        """The record times ``factor`` (e.g. 0.5 for the paper's 0.5 x El Centro)."""
        return self._with(self.acceleration * float(factor))

    def resampled(self, sample_rate: float, method: str = 'linear') -> GroundMotion:
        """The record at ``sample_rate`` (Hz), same duration (``round(duration * sample_rate)`` samples).

        ``'linear'`` interpolates between samples (and to zero after the last);
        ``'bandlimited'`` filters polyphase (``scipy.signal.resample_poly``) and
        needs a rate ratio that is a fraction with a denominator up to 10000.
        """
        if not (np.isfinite(sample_rate) and sample_rate > 0.0):
            raise RecordError(f'{self.name}: sample rate {sample_rate!r}, expected a positive rate in Hz')
        n_out = round(self.duration * sample_rate)
        if method == 'linear':
            t_in = np.arange(len(self) + 1) * self.dt
            acc_in = np.append(self.acceleration, 0.0)
            acc = np.interp(np.arange(n_out) / sample_rate, t_in, acc_in, right=0.0)
        elif method == 'bandlimited':
            ratio = Fraction(sample_rate * self.dt).limit_denominator(10000)
            if abs(float(ratio) - sample_rate * self.dt) > 1e-12 * sample_rate * self.dt:
                raise RecordError(
                    f'{self.name}: {sample_rate:g} Hz / {self.sample_rate:g} Hz is no simple fraction; '
                    "use method 'linear'"
                )
            import scipy.signal  # here, not at import: scipy.signal takes 2 s to import

            acc = scipy.signal.resample_poly(self.acceleration, ratio.numerator, ratio.denominator)
            acc = np.pad(acc, (0, max(0, n_out - acc.size)))[:n_out]
        else:
            raise RecordError(f'{self.name}: resampling method {method!r}, expected one of {RESAMPLING_METHODS}')
        return self._with(acc, 1.0 / sample_rate)

    def trimmed(self, duration: float) -> GroundMotion:
        """Exactly ``round(duration / dt)`` samples: cut, or padded with zeros when longer."""
        n = round(float(duration) / self.dt)
        if n < 0:
            raise RecordError(f'{self.name}: duration {duration!r}, expected >= 0 s')
        return self._with(np.pad(self.acceleration[:n], (0, max(0, n - len(self)))))

    def padded(self, seconds: float) -> GroundMotion:
        """The record followed by ``seconds`` of zeros (free vibration at the end)."""
        n = round(float(seconds) / self.dt)
        if n < 0:
            raise RecordError(f'{self.name}: padding {seconds!r}, expected >= 0 s')
        return self._with(np.pad(self.acceleration, (0, n)))


def bundled_records() -> tuple[str, ...]:
    """Names :func:`load_record` knows without a path."""
    return tuple(BUNDLED_RECORDS)


def record_exists(name_or_path: str) -> bool:
    """Whether ``name_or_path`` is a bundled record or an existing file."""
    return name_or_path in BUNDLED_RECORDS or Path(name_or_path).is_file()


def load_record(name_or_path: str | Path, *, units: str = 'auto') -> GroundMotion:
    """A bundled record by name (``'elcentro'``) or a file: ``.AT2`` (PEER) or two-column text.

    Raises
    ------
    FileNotFoundError
        Neither a bundled name nor a file.
    RecordError
        A file that cannot be read as a record.
    """
    key = str(name_or_path)
    if key in BUNDLED_RECORDS:
        with resources.as_file(resources.files('numerical_substructure.data') / BUNDLED_RECORDS[key]) as path:
            motion = read_at2(path, units=units)
        return GroundMotion(key, motion.dt, motion.acceleration, f'bundled {BUNDLED_RECORDS[key]}')
    path = Path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(
            f'{path}: no such record file; bundled records: {", ".join(BUNDLED_RECORDS)}, '
            'or give the path of a PEER .AT2 or two-column text file'
        )
    if path.suffix.lower() == '.at2':
        return read_at2(path, units=units)
    return read_two_column(path, units='m/s^2' if units == 'auto' else units)


def read_at2(path: str | Path, *, units: str = 'auto') -> GroundMotion:
    """Read a PEER strong-motion ``.AT2`` file (old PEER and NGA-West2 headers).

    The header line with the sample count and step is found in either form,
    ``NPTS=  4000, DT= .01000 SEC`` (with any spacing and order) or the older
    ``4000   0.0100   NPTS, DT``; every number after it is a sample.  With
    ``units='auto'`` the header's units line is read (``G`` or ``CM/S``);
    PEER records are in g when it says nothing.
    """
    path = Path(path)
    _check_size(path)
    lines = path.read_text(encoding='utf-8', errors='replace').splitlines()
    header_at, npts, dt = _at2_header(lines, path)
    if npts < 1:
        raise RecordError(f'{path}: NPTS = {npts} in the header, expected at least 1 sample')
    values = [
        float(v.replace('D', 'E').replace('d', 'e')) for line in lines[header_at + 1 :] for v in _NUMBER.findall(line)
    ]
    if len(values) != npts:
        raise RecordError(f'{path}: NPTS = {npts} in the header, but {len(values)} samples follow')
    unit = _at2_units(lines[:header_at]) if units == 'auto' else _check_units(units, path)
    return GroundMotion(path.stem, dt, checked_acceleration(values, UNITS[unit], dt, path, unit), str(path))


def read_two_column(path: str | Path, *, units: str = 'm/s^2') -> GroundMotion:
    """Read a two-column text record: time (s), acceleration (``units``, default m/s^2).

    ``#`` comments, blank lines and header lines of words before the data are
    skipped; columns are split by commas, semicolons or blanks.  The time step must be
    uniform (within 1 %); the first sample is taken as t = 0.
    """
    path = Path(path)
    factor = UNITS[_check_units(units, path)]
    _check_size(path)
    rows: list[tuple[float, float]] = []
    for number, raw in enumerate(path.read_text(encoding='utf-8', errors='replace').splitlines(), start=1):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        fields = line.replace(',', ' ').replace(';', ' ').split()
        try:
            rows.append((float(fields[0]), float(fields[1])))
        except (ValueError, IndexError):
            if rows:
                raise RecordError(f'{path}:{number}: expected two numbers (time, acceleration), got {raw!r}') from None
    if len(rows) < 2:
        raise RecordError(f'{path}: fewer than two samples (time, acceleration) found')
    data = np.asarray(rows)
    steps = np.diff(data[:, 0])
    dt = float(data[-1, 0] - data[0, 0]) / (len(data) - 1)
    if not np.all(np.isfinite(data[:, 0])) or dt <= 0.0 or np.max(np.abs(steps - dt)) > _JITTER * dt:
        raise RecordError(f'{path}: the time column is not uniformly increasing (mean step {dt:g} s)')
    _check_dt(dt, f'{dt:g} (the mean time step)', path)
    return GroundMotion(path.stem, dt, checked_acceleration(data[:, 1], factor, dt, path, units), str(path))


def _at2_header(lines: list[str], path: Path) -> tuple[int, int, float]:
    for index, line in enumerate(lines[:40]):
        npts, dt = _NPTS.search(line), _DT.search(line)
        if npts and dt:
            return index, int(npts.group(1)), _positive_dt(dt.group(1), path)
        old = _OLD_HEADER.match(line)
        if old:
            return index, int(old.group(1)), _positive_dt(old.group(2), path)
    raise RecordError(f'{path}: no "NPTS=..., DT=..." line in the first 40 lines; is it a PEER .AT2 file?')


def _positive_dt(text: str, path: Path) -> float:
    dt = float(text)
    _check_dt(dt, text, path)
    return dt


def _check_dt(dt: float, text: str, path: Path) -> None:
    if not (math.isfinite(dt) and 0.0 < dt <= MAX_RECORD_DT):
        raise RecordError(f'{path}: DT = {text}, expected a positive step in seconds, at most {MAX_RECORD_DT:g} s')


def _check_size(path: Path) -> None:
    size = path.stat().st_size
    if size > MAX_RECORD_BYTES:
        raise RecordError(f'{path}: {size} bytes, expected a record file of at most {MAX_RECORD_BYTES} bytes')


def checked_acceleration(
    values: ArrayLike, factor: float, dt: float, path: str | Path, units: str
) -> NDArray[np.float64]:
    """``values`` (in ``units``) times ``factor`` (to m/s^2), each finite and within :data:`PLAUSIBLE_PGA`.

    Raises
    ------
    RecordError
        Naming the file, the first bad sample, its value and time.
    """
    raw = np.asarray(values, dtype=float)
    bad = np.flatnonzero(~np.isfinite(raw))
    if bad.size:
        k = int(bad[0])
        raise RecordError(f'{path}: sample {k} (t = {k * dt:g} s) = {float(raw[k])!r}, expected a finite acceleration')
    with np.errstate(over='ignore'):
        acc = raw * factor
    peak = int(np.argmax(np.abs(acc)))
    if not abs(acc[peak]) <= PLAUSIBLE_PGA:
        raise RecordError(
            f'{path}: sample {peak} (t = {peak * dt:g} s) = {float(raw[peak])!r} {units}, '
            'a peak ground acceleration of '
            f'{abs(acc[peak]) / STANDARD_GRAVITY:.3g} g: expected at most {PLAUSIBLE_PGA / STANDARD_GRAVITY:g} g '
            '(are the units right?)'
        )
    return acc


def _at2_units(header: list[str]) -> str:
    text = ' '.join(header).upper()
    if re.search(r'CM/S', text):
        return 'cm/s^2'
    if re.search(r'M/S', text):
        return 'm/s^2'
    return 'g'


def _check_units(units: str, path: Path) -> str:
    if units not in UNITS:
        raise RecordError(f'{path}: units {units!r}, expected one of {", ".join(UNITS)}')
    return units
