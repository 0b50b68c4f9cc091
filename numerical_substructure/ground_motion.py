"""Ground motions: read PEER NGA .AT2 and two-column text records, scale, resample, trim and pad.

A record is a uniformly sampled ground acceleration in m/s^2, its first sample
at t = 0 and zero outside the record.  ``load_record('elcentro')`` gives the
bundled 1940 El Centro record (``numerical_substructure/data/elcentro.AT2``, see
``SOURCE.md`` there); any other string is a path to an ``.AT2`` file or to a
two-column text file (time s, acceleration; ``#`` comments, commas, semicolons or
blanks; the acceleration's unit read from a header such as ``time (s), accel (g)``, else m/s^2).

Resampling to the step rate is linear interpolation by default, as the RTHS
benchmark problem (Silva et al. 2020) does with its records; ``'bandlimited'``
uses a polyphase anti-aliasing filter (``scipy.signal.resample_poly``) instead.
"""

from __future__ import annotations

import functools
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

#: Acceleration units a record may be in -> factor to m/s^2; 'auto' reads the file's header
#: (AT2: its units line, g when it says nothing; text: a unit in brackets, m/s^2 when none).
UNITS = {'g': STANDARD_GRAVITY, 'm/s^2': 1.0, 'cm/s^2': 0.01, 'mm/s^2': 0.001}
UNIT_CHOICES = ('auto', *UNITS)

#: How a two-column header may write each unit (lower case, blanks removed; ``sec`` is read as ``s``).
HEADER_UNITS = {
    'g': 'g',
    'm/s^2': 'm/s^2',
    'm/s2': 'm/s^2',
    'm/s/s': 'm/s^2',
    'm/s²': 'm/s^2',
    'cm/s^2': 'cm/s^2',
    'cm/s2': 'cm/s^2',
    'cm/s/s': 'cm/s^2',
    'cm/s²': 'cm/s^2',
    'gal': 'cm/s^2',
    'mm/s^2': 'mm/s^2',
    'mm/s2': 'mm/s^2',
    'mm/s/s': 'mm/s^2',
    'mm/s²': 'mm/s^2',
}

#: How a two-column header may write the time column's unit (lower case, blanks removed).
HEADER_TIME_UNITS = ('s', 'sec', 'secs', 'second', 'seconds')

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
_DECIMAL = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[Ee][-+]?\d+)?')  # a two-column field: a point, no D
_DECIMAL_COMMA = re.compile(r'[-+]?\d*,\d+(?:[Ee][-+]?\d+)?')
_NOT_A_NUMBER = re.compile(r'[-+]?(?:nan|inf|infinity)', re.IGNORECASE)
_BRACKETED = re.compile(r'[(\[]([^()\[\]]*)[)\]]')
_UNIT_WORDS = re.compile(r'[A-Za-z0-9/^²]+')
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
            motion = _read_file(path, units)
        return GroundMotion(key, motion.dt, motion.acceleration, f'bundled {BUNDLED_RECORDS[key]}')
    path = Path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(
            f'{path}: no such record file; bundled records: {", ".join(BUNDLED_RECORDS)}, '
            'or give the path of a PEER .AT2 or two-column text file'
        )
    return _read_file(path, units)


def _read_file(path: Path, units: str) -> GroundMotion:
    """The record file ``path``, read again only when it changed: a study reads each record for every run."""
    stat = path.stat()
    return _read_unchanged(path.resolve(), stat.st_mtime_ns, stat.st_size, units)


@functools.lru_cache(maxsize=16)
def _read_unchanged(path: Path, mtime_ns: int, size: int, units: str) -> GroundMotion:
    return read_at2(path, units=units) if path.suffix.lower() == '.at2' else read_two_column(path, units=units)


def read_at2(path: str | Path, *, units: str = 'auto') -> GroundMotion:
    """Read a PEER strong-motion ``.AT2`` file (old PEER and NGA-West2 headers).

    The header line with the sample count and step is found in either form,
    ``NPTS=  4000, DT= .01000 SEC`` (with any spacing and order) or the older
    ``4000   0.0100   NPTS, DT``; every number after it is a sample, exactly NPTS
    of them (numbers may touch at a sign, as Fortran writes them; anything else
    that is not a number, ``NaN`` or ``Inf`` included, is refused naming its line).
    With ``units='auto'`` the header's units line is read (``G`` or ``CM/S``);
    PEER records are in g when it says nothing.
    """
    path = Path(path)
    _check_size(path)
    lines = path.read_text(encoding='utf-8', errors='replace').splitlines()
    header_at, npts, dt = _at2_header(lines, path)
    if npts < 1:
        raise RecordError(f'{path}: NPTS = {npts} in the header, expected at least 1 sample')
    values = [
        float(v.replace('D', 'E').replace('d', 'e'))
        for number, line in enumerate(lines[header_at + 1 :], start=header_at + 2)
        for v in _at2_numbers(line, number, path)
    ]
    if len(values) != npts:
        raise RecordError(f'{path}: NPTS = {npts} in the header, but {len(values)} samples follow')
    unit = _at2_units(lines[:header_at]) if units == 'auto' else _check_units(units, path)
    return GroundMotion(path.stem, dt, checked_acceleration(values, UNITS[unit], dt, path, unit), str(path))


def read_two_column(path: str | Path, *, units: str = 'auto') -> GroundMotion:
    """Read a two-column text record: time (s), acceleration.

    ``#`` comments, blank lines and header lines of words before the data are
    skipped; columns are split by commas, semicolons or blanks, numbers have a
    decimal point (a decimal comma is refused naming its line), and every data
    line has exactly two.  With ``units='auto'`` the acceleration's unit is read
    from the header line just before the data, in brackets or parentheses
    (``time (s), accel (g)``; ``g``, ``m/s^2``, ``m/s2``, ``cm/s^2``, ``gal``,
    ``mm/s^2``, any case); a unit it cannot read is refused naming the header;
    without one the record is in m/s^2.  A given ``units`` must agree with a unit
    the header states.  The time step must be uniform (within 1 %); the first
    sample is taken as t = 0.
    """
    path = Path(path)
    if units != 'auto':
        _check_units(units, path)
    _check_size(path)
    rows: list[tuple[float, float]] = []
    header: list[tuple[int, str, bool]] = []  # the lines before the data: number, text, whether a comment
    for number, raw in enumerate(path.read_text(encoding='utf-8', errors='replace').splitlines(), start=1):
        line, _, comment = raw.partition('#')
        line = line.strip()
        if not line:
            if not rows and comment.strip():
                header.append((number, comment.strip(), True))
            continue
        fields = _fields(line)
        if not rows and _is_header(fields, line):
            header.append((number, line, False))
            continue
        rows.append(_two_numbers(fields, line, number, path))
    if len(rows) < 2:
        raise RecordError(f'{path}: fewer than two samples (time, acceleration) found')
    unit = _header_units(header, path, units)
    data = np.asarray(rows)
    steps = np.diff(data[:, 0])
    dt = float(data[-1, 0] - data[0, 0]) / (len(data) - 1)
    if dt <= 0.0 or np.max(np.abs(steps - dt)) > _JITTER * dt:
        raise RecordError(f'{path}: the time column is not uniformly increasing (mean step {dt:g} s)')
    _check_dt(dt, f'{dt:g} (the mean time step)', path)
    return GroundMotion(path.stem, dt, checked_acceleration(data[:, 1], UNITS[unit], dt, path, unit), str(path))


def _fields(line: str) -> list[str]:
    """A text line's columns: split at semicolons if it has any, else at commas, else at blanks.

    A line of blank-separated numbers with decimal commas (``0,01 0,002``) is split at the blanks,
    so that its fields are refused as decimal commas rather than read as four columns.
    """
    if ';' in line:
        fields = [field.strip() for field in line.split(';')]
    elif ',' in line:
        blanks = line.split()
        if len(blanks) > 1 and all(_DECIMAL_COMMA.fullmatch(field) for field in blanks):
            return blanks
        fields = [field.strip() for field in line.split(',')]
    else:
        return line.split()
    return fields[:-1] if len(fields) > 1 and fields[-1] == '' else fields  # a trailing separator


def _is_header(fields: list[str], line: str) -> bool:
    """Whether a line before the data is a header: words, not numbers (``nan`` and ``inf`` are numbers here)."""
    if not (re.match(r'[-+.\d]', fields[0]) or _NOT_A_NUMBER.fullmatch(fields[0])):
        return True
    return any(not _NOT_A_NUMBER.fullmatch(word) for word in re.findall(r'[A-Za-z]{2,}', line))


def _two_numbers(fields: list[str], line: str, number: int, path: Path) -> tuple[float, float]:
    """The time and acceleration of a data line; refused naming the line and column unless two decimals."""
    for column, field in enumerate(fields[:2], start=1):
        if _DECIMAL_COMMA.fullmatch(field):
            raise RecordError(
                f'{path}:{number}: column {column} is {field!r}, which cannot be read as a decimal number '
                f'with a point (a decimal comma?), in {line!r}: expected numbers such as 0.01, columns split '
                'by commas, semicolons or blanks'
            )
        if not (_DECIMAL.fullmatch(field) and math.isfinite(float(field))):  # 1e999 is a decimal, not finite
            raise RecordError(
                f'{path}:{number}: column {column} is {field!r}, expected a finite decimal number '
                f'(time s, acceleration), in {line!r}'
            )
    if len(fields) != 2:
        columns = f'{len(fields)} column{"s" if len(fields) > 1 else ""}'
        more = '; a record of more components needs one file per component' if len(fields) > 2 else ''
        raise RecordError(
            f'{path}:{number}: expected two numbers (time s, acceleration), got {columns} in {line!r}{more}'
        )
    return float(fields[0]), float(fields[1])


def _header_units(header: list[tuple[int, str, bool]], path: Path, units: str) -> str:
    """The acceleration unit the column names before the data state in brackets, checked against ``units``.

    The column names are the header lines of words (not comments) and the comment just before the
    data (``numpy.savetxt``'s header); a title or a note in an earlier comment is not read.  A
    bracketed word there that is no unit riac reads is refused, and so is a unit outside brackets
    (``# time_s accel_g`` too: read as m/s^2 it would be 9.81 x too small).  Without a stated unit
    the record is in ``units``, m/s^2 for ``'auto'``.
    """
    stated: dict[str, str] = {}  # unit -> where it was stated
    for index, (number, text, comment) in enumerate(header):
        where = f'{path}:{number}: the header {text!r}'
        if comment and index < len(header) - 1:
            continue  # a title or a note, not the column names
        found = False
        for group in _BRACKETED.findall(text):
            word = group.strip().lower().replace(' ', '')
            if word in HEADER_TIME_UNITS:
                continue
            word = word.replace('/sec', '/s')  # m/sec^2
            if word in HEADER_UNITS:
                stated.setdefault(HEADER_UNITS[word], where)
                found = True
            elif re.search(r'[a-z]', word) and len(group.split()) == 1:
                raise RecordError(
                    f'{where} gives the unit {group.strip()!r}, which riac does not read: expected s for the '
                    'time and one of g, m/s^2, m/s2, cm/s^2, gal, mm/s^2 (in brackets) for the acceleration, '
                    'or no unit and the record units given (record_units)'
                )
        if units == 'auto' and not found:  # the column names, as a header line or as the comment before the data
            outside = _BRACKETED.sub(' ', text).replace('_', ' ')
            named = [word for word in _UNIT_WORDS.findall(outside) if word.lower() in HEADER_UNITS]
            if named:
                raise RecordError(
                    f'{where} names {named[0]!r} outside brackets: write the unit in brackets, '
                    f'e.g. "time (s), accel ({named[0]})", or give the record units (record_units)'
                )
    if len(stated) > 1:
        raise RecordError(
            f'{list(stated.values())[-1]} states the units {" and ".join(stated)}, expected one acceleration unit'
        )
    if units == 'auto':
        return next(iter(stated), 'm/s^2')
    if stated and units not in stated:
        unit, where = next(iter(stated.items()))
        raise RecordError(f'{where} states {unit}, but the record units are given as {units} (record_units)')
    return units


def _at2_numbers(line: str, number: int, path: Path) -> list[str]:
    """The numbers of an AT2 data line; they may touch at a sign (``.1E+02-.2E+02``), nothing else may."""
    found: list[str] = []
    pos, end = 0, len(line.rstrip())
    while pos < end:
        if line[pos].isspace():
            pos += 1
            continue
        match = _NUMBER.match(line, pos)
        after = match.end() if match else pos
        if match is None or (after < end and not line[after].isspace() and line[after] not in '+-'):
            token = line[pos:].split()[0]
            raise RecordError(
                f'{path}:{number}: {token!r} is not a number (token {len(found) + 1} of the line '
                f'{line.strip()!r}): expected samples only, such as .1234E-01'
            )
        found.append(match.group())
        pos = after
    return found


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
