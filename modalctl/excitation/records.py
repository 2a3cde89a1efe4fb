"""Reading and writing recorded ground-motion files.

`read_record` reads an accelerogram into a `GroundMotion` (acceleration in
m/s^2, time in s) from one of three text formats:

``"peer"``
    PEER NGA ``.AT2`` files: three text lines (title, event/station, and
    ``ACCELERATION TIME HISTORY IN UNITS OF G``), a fourth line with the
    number of points and the time step, either ``4096    0.0100    NPTS, DT``
    or ``NPTS=  4096, DT=   .0100 SEC``, then the values, several per line.
``"smc"``
    USGS SMC corrected accelerograms (data type 2, values in cm/s^2): 11
    text header lines (line 1 ``2 CORRECTED ACCELEROGRAM``), 6 lines of 48
    integers (8I10), 10 lines of 50 reals (5E15.7), as many comment lines as
    integer header entry 16 says, then the values in 8F10 fixed-width
    fields. Integer header entry 17 is the number of samples and real header
    entry 2 the sampling rate (samples/s); -32768 and 1.7e38 mark unset
    entries (all positions 1-based).
``"text"``
    Plain text with one column (acceleration; needs `dt`) or two columns
    (time in s, acceleration), separated by blanks or commas; lines starting
    with ``#`` are comments. The units must be given.

Files are checked strictly: a header that is missing or malformed, a count of
values that differs from the header's, or a value that is not a finite number
raises `RecordFormatError` (a `ValueError`) naming the file and the line.
Records are never silently truncated or padded.

A file cut inside its last number (a partial download, a full disk) still
holds the announced number of values, the last one wrong: ``0.115999E-02``
cut by two bytes reads ``0.115999E-0``, a hundred times too large. PEER and
SMC files are written by Fortran with one edit descriptor, so every value of
the data has one shape: the number of digits after the decimal point and the
exponent's width (and in SMC files the 10-column field). Each value must have
the shape of the first value of the data, each data line as many values as
the first one (the last line may hold fewer, each of full shape); otherwise
`RecordFormatError` names the file and the line. Free-format ``"text"``
records (values written as ``%g``, or by hand) have no such shape and
cannot be checked this way: a text file cut inside its last number is read
with a wrong last sample.

Only regular files are read (a directory, FIFO or device is refused before
anything is read, so ``/dev/zero`` or a pipe cannot exhaust memory or hang),
and at most `MAX_RECORD_BYTES` (256 MiB) of them. Title and comment lines
may hold bytes that are not UTF-8 (e.g. a Latin-1 station name): they are
read with U+FFFD in their place. Lines holding numbers must be ASCII/UTF-8.

A record whose PGA exceeds `PLAUSIBLE_PGA_G` (10 g) after conversion to
m/s^2 is returned with an `ImplausibleRecordWarning`: it is most likely in
other units than were given (cm/s^2 read as m/s^2 is a factor of 100).
"""

from __future__ import annotations

import math
import numbers
import os
import re
import warnings
from pathlib import Path
import numpy as np

from .._core.exceptions import ImplausibleRecordWarning, RecordFormatError
from .._core.files import NotRegularFileError, open_regular, read_capped
from .ground_motion import G, GroundMotion

__all__ = ["read_record", "write_text_record", "RecordFormatError",
           "ImplausibleRecordWarning", "MAX_RECORD_BYTES", "PLAUSIBLE_PGA_G"]

#: Largest record file (bytes) that `read_record` reads: 256 MiB, far more
#: than any accelerogram (a 41200-sample SMC file is 0.4 MB).
MAX_RECORD_BYTES = 256 * 2 ** 20

#: A record with a larger PGA (in g) is read with an ImplausibleRecordWarning.
#: The largest recorded peaks are about 4 g; 10 g leaves a wide margin and
#: still catches a units mistake (cm/s^2 read as m/s^2 is x100).
PLAUSIBLE_PGA_G = 10.0

# conversion factors to m/s^2 of the accepted `units`
_UNIT_FACTORS = {"m/s2": 1.0, "g": G, "cm/s2": 0.01, "mm/s2": 0.001}
_FORMATS = ("peer", "smc", "text")

# Relative tolerance on a time step: a dt argument must agree with the file's
# header, and the time column of a text file must be this uniform.
_DT_RTOL = 1e-6

# USGS SMC layout (line counts, field widths, 1-based header positions)
_SMC_TEXT_LINES = 11
_SMC_INT_LINES, _SMC_INTS_PER_LINE, _SMC_INT_WIDTH = 6, 8, 10
_SMC_REAL_LINES, _SMC_REALS_PER_LINE, _SMC_REAL_WIDTH = 10, 5, 15
_SMC_DATA_WIDTH = 10
_SMC_INT_N_COMMENTS = 16
_SMC_INT_N_SAMPLES = 17
_SMC_REAL_SAMPLE_RATE = 2
_SMC_INT_NULL = -32768
_SMC_REAL_NULL = 1.0e38  # unset reals are 1.7e38; anything this big is unset
_SMC_CORRECTED_ACC = "2"

# Numbers as Fortran writes them: ASCII digits only (Python's float() also
# takes "1_000", "nan" and non-ASCII digits), D or E exponent.
_NUMBER = re.compile(
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eEdD][+-]?[0-9]+)?")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_INTEGER = re.compile(r"[+-]?[0-9]+")


def _where(path: Path, lineno: int | None = None) -> str:
    return f"{path}" if lineno is None else f"{path}, line {lineno}"


def _parse_float(token: str, path: Path, lineno: int,
                 what: str = "value") -> float:
    """Return `token` as a finite float or raise RecordFormatError."""
    if _NUMBER.fullmatch(token):
        value = float(token.replace("d", "e").replace("D", "E"))
        if not math.isfinite(value):
            raise RecordFormatError(f"{_where(path, lineno)}: {what} "
                                    f"{token!r} overflows to infinity")
        return value
    if _NON_FINITE.fullmatch(token):
        raise RecordFormatError(f"{_where(path, lineno)}: non-finite {what} "
                                f"{token!r}")
    raise RecordFormatError(f"{_where(path, lineno)}: {what} {token!r} is not "
                            f"a number")


def _read_regular_file(path: Path) -> bytes:
    """Return the bytes of `path`, a regular file of at most MAX_RECORD_BYTES
    (opened and checked by `modalctl._core.files.open_regular`)."""
    try:
        fd, info = open_regular(path)
    except NotRegularFileError as exc:
        raise RecordFormatError(f"{path}: not a regular file ({exc.kind}); "
                                f"read_record reads regular files only") from None
    try:
        too_big = (f"{path}: larger than {MAX_RECORD_BYTES} bytes "
                   f"(MAX_RECORD_BYTES), the limit for a record file")
        if info.st_size > MAX_RECORD_BYTES:
            raise RecordFormatError(too_big)
        data = read_capped(fd, MAX_RECORD_BYTES)
        if len(data) > MAX_RECORD_BYTES:
            raise RecordFormatError(too_big)
        return data
    finally:
        os.close(fd)


class _Lines(list):
    """The lines of a record file; `bad` maps 1-based line numbers of lines
    that are not valid UTF-8 to the offset of the first bad byte."""

    bad: dict[int, int]


def _decode(data: bytes, path: Path) -> _Lines:
    """Return the lines of a text file given as bytes.

    Each line is decoded separately, leniently (U+FFFD for bytes that are
    not UTF-8): a title or comment line may be in Latin-1. Lines that hold
    numbers are checked with `_require_text`.
    """
    nul = data.find(b"\x00")
    if nul >= 0:
        raise RecordFormatError(f"{path}: not a text file (NUL byte at "
                                f"offset {nul})")
    if data.startswith(b"\xef\xbb\xbf"):  # UTF-8 byte-order mark
        data = data[3:]
    # split only on real line ends so that line numbers match editors (CR
    # and LF never occur inside a UTF-8 multi-byte sequence)
    raw = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").split(b"\n")
    if raw and raw[-1] == b"":
        raw.pop()
    lines = _Lines()
    lines.bad = {}
    for lineno, line in enumerate(raw, start=1):
        try:
            lines.append(line.decode("utf-8"))
        except UnicodeDecodeError as exc:
            lines.bad[lineno] = exc.start
            lines.append(line.decode("utf-8", errors="replace"))
    return lines


def _require_text(lines: _Lines, path: Path, lineno: int) -> None:
    """Refuse a line holding numbers that is not valid UTF-8 / ASCII."""
    if lineno in lines.bad:
        raise RecordFormatError(
            f"{_where(path, lineno)}: not text (byte {lines.bad[lineno] + 1} "
            f"of the line is not valid UTF-8 or ASCII); only title and "
            f"comment lines may hold such bytes")


def _require_lines(lines: list[str], path: Path, needed: int, inside: str) -> None:
    """Refuse a file shorter than `needed` lines: it ends inside `inside`."""
    if len(lines) < needed:
        raise RecordFormatError(
            f"{_where(path, len(lines))}: file ends inside {inside}")


def _detect_format(lines: list[str]) -> str:
    first = lines[0].strip().upper()
    if first.startswith("PEER"):
        return "peer"
    # SMC line 1: a one-digit data type then its description
    if re.match(r"[0-9]\s+[A-Z]", first):
        return "smc"
    return "text"


# The shape of a number as Fortran writes it with one edit descriptor: the
# digits after the point and the exponent (letter, sign, number of digits).
_SHAPE = re.compile(r"[+-]?[0-9]*(\.[0-9]*)?(?:([eEdD])([+-]?)([0-9]+))?")


def _shape(token: str) -> tuple:
    point, letter, sign, exponent = _SHAPE.fullmatch(token).groups()
    return (None if point is None else len(point) - 1,
            None if letter is None else (letter.upper(), bool(sign),
                                         len(exponent)))


def _describe_shape(shape: tuple) -> str:
    digits, exponent = shape
    text = ("no decimal point" if digits is None
            else f"{digits} digit{'s' if digits != 1 else ''} after the point")
    if exponent is None:
        return text + ", no exponent"
    letter, signed, width = exponent
    return (text + f", a {width}-digit exponent after {letter}"
            + (" and a sign" if signed else ""))


class _ValueCollector:
    """Collects data values, refusing more than the header announced.

    With ``shaped=True`` (PEER and SMC data, written by Fortran) every value
    must have the shape of the first one and every data line as many values
    as the first, except the last line, which may hold fewer: a file cut
    inside its last number is refused instead of read with a wrong value.
    """

    def __init__(self, path: Path, expected: int, header: str,
                 shaped: bool = False):
        self.path, self.expected, self.header = path, expected, header
        self.shaped = shaped
        self.values: list[float] = []
        self._ref: tuple | None = None  # (shape, token, lineno)
        self._per_line: tuple[int, int] | None = None  # (count, lineno)
        self._short_line: tuple[int, int] | None = None  # (count, lineno)

    def add(self, token: str, lineno: int) -> None:
        if len(self.values) == self.expected:
            raise RecordFormatError(
                f"{_where(self.path, lineno)}: more values than the "
                f"{self.expected} announced by {self.header}")
        self.values.append(_parse_float(token, self.path, lineno))
        if not self.shaped:
            return
        shape = _shape(token)
        if self._ref is None:
            self._ref = (shape, token, lineno)
        elif shape != self._ref[0]:
            ref_shape, ref_token, ref_line = self._ref
            raise RecordFormatError(
                f"{_where(self.path, lineno)}: value {token!r} does not have "
                f"the shape of the data ({_describe_shape(ref_shape)}, like "
                f"{ref_token!r} on line {ref_line}); the file is cut off or "
                f"corrupted")

    def add_line(self, tokens: list[str], lineno: int) -> None:
        """Add the values of one data line (a blank line adds none)."""
        if not tokens:
            return
        if self.shaped:
            if self._short_line is not None:
                count, short = self._short_line
                raise RecordFormatError(
                    f"{_where(self.path, short)}: {count} values, but line "
                    f"{self._per_line[1]} holds {self._per_line[0]}; only the "
                    f"last data line may hold fewer")
            if self._per_line is None:
                self._per_line = (len(tokens), lineno)
            elif len(tokens) > self._per_line[0]:
                raise RecordFormatError(
                    f"{_where(self.path, lineno)}: {len(tokens)} values, but "
                    f"line {self._per_line[1]} holds {self._per_line[0]}")
            elif len(tokens) < self._per_line[0]:
                self._short_line = (len(tokens), lineno)
        for token in tokens:
            self.add(token, lineno)

    def result(self, last_lineno: int) -> np.ndarray:
        if len(self.values) < self.expected:
            raise RecordFormatError(
                f"{_where(self.path, last_lineno)}: file ends after "
                f"{len(self.values)} values, but {self.header} announces "
                f"{self.expected}")
        return np.array(self.values)


# ---------------------------------------------------------------------------
# PEER NGA .AT2

_PEER_NEW_HEADER = re.compile(
    r"\s*NPTS\s*=\s*([^\s,]+)\s*,?\s*DT\s*=\s*([^\s,]+)\s*(?:SEC|S)?\s*,?\s*",
    re.IGNORECASE)
_PEER_OLD_HEADER = re.compile(
    r"\s*([^\s,]+)[\s,]+([^\s,]+)\s+NPTS\s*,\s*DT\b.*", re.IGNORECASE)
_PEER_UNITS = {"G": "g", "CM/S/S": "cm/s2", "CM/S2": "cm/s2", "GAL": "cm/s2",
               "M/S/S": "m/s2", "M/S2": "m/s2", "MM/S/S": "mm/s2",
               "MM/S2": "mm/s2"}


def _parse_peer(lines: list[str], path: Path):
    if len(lines) < 4:
        raise RecordFormatError(
            f"{_where(path, len(lines))}: file ends before line 4; a PEER "
            f"record has 3 text lines and then the 'NPTS, DT' line")
    line3 = lines[2].strip()
    match = re.search(r"UNITS\s+OF\s+(\S+)", line3, re.IGNORECASE)
    if "ACCELERATION" not in line3.upper() or match is None:
        raise RecordFormatError(
            f"{_where(path, 3)}: expected 'ACCELERATION TIME HISTORY IN UNITS "
            f"OF G', got {line3!r}")
    unit_text = match.group(1).upper().replace("SEC", "S").replace("^", "")
    if unit_text not in _PEER_UNITS:
        raise RecordFormatError(f"{_where(path, 3)}: unknown acceleration "
                                f"units {match.group(1)!r}")
    units = _PEER_UNITS[unit_text]

    _require_text(lines, path, 4)
    header = lines[3]
    match = (_PEER_NEW_HEADER.fullmatch(header)
             or _PEER_OLD_HEADER.fullmatch(header))
    if match is None:
        raise RecordFormatError(
            f"{_where(path, 4)}: malformed NPTS/DT header {header.strip()!r}; "
            f"expected '4096 0.0100 NPTS, DT' or 'NPTS= 4096, DT= .0100 SEC'")
    npts_text, dt_text = match.groups()
    if not _INTEGER.fullmatch(npts_text):
        raise RecordFormatError(f"{_where(path, 4)}: NPTS {npts_text!r} is "
                                f"not an integer")
    if len(npts_text.lstrip("+-")) > 18:  # int() refuses very long strings
        raise RecordFormatError(f"{_where(path, 4)}: NPTS {npts_text!r} is "
                                f"implausibly large")
    npts = int(npts_text)
    if npts <= 0:
        raise RecordFormatError(f"{_where(path, 4)}: NPTS must be positive, "
                                f"got {npts}")
    dt = _parse_float(dt_text, path, 4, "DT")
    if dt <= 0:
        raise RecordFormatError(f"{_where(path, 4)}: DT must be positive, got "
                                f"{dt_text!r}")
    collector = _ValueCollector(path, npts, f"NPTS={npts} (line 4)",
                                shaped=True)
    for lineno in range(5, len(lines) + 1):
        _require_text(lines, path, lineno)
        collector.add_line(lines[lineno - 1].split(), lineno)
    values = collector.result(len(lines))
    source = f"{path} (PEER NGA AT2: {lines[1].strip()})"
    return dt, values, units, source


# ---------------------------------------------------------------------------
# USGS SMC

def _fixed_fields(line: str, width: int, count: int | None, path: Path,
                  lineno: int, what: str) -> list[str]:
    """Split a fixed-width Fortran line into its (stripped) fields."""
    text = line.rstrip()
    fields = [text[i:i + width].strip() for i in range(0, len(text), width)]
    if count is not None and len(fields) != count:
        raise RecordFormatError(f"{_where(path, lineno)}: expected {count} "
                                f"{what} fields of width {width}, found "
                                f"{len(fields)}")
    for k, field in enumerate(fields):
        if not field:
            raise RecordFormatError(f"{_where(path, lineno)}: {what} field "
                                    f"{k + 1} (columns {k * width + 1}-"
                                    f"{(k + 1) * width}) is blank")
    return fields


def _smc_header_numbers(lines: list[str], path: Path, first_int: int, first_real: int,
                        first_comment: int) -> tuple[list[int], list[float]]:
    """The integer and real header entries of an SMC file (1-based line numbers)."""
    ints: list[int] = []
    for lineno in range(first_int, first_comment):
        _require_text(lines, path, lineno)
    for lineno in range(first_int, first_real):
        for field in _fixed_fields(lines[lineno - 1], _SMC_INT_WIDTH,
                                   _SMC_INTS_PER_LINE, path, lineno,
                                   "integer header"):
            if not _INTEGER.fullmatch(field):
                raise RecordFormatError(f"{_where(path, lineno)}: integer "
                                        f"header entry {field!r} is not an "
                                        f"integer")
            ints.append(int(field))
    reals: list[float] = []
    for lineno in range(first_real, first_comment):
        for field in _fixed_fields(lines[lineno - 1], _SMC_REAL_WIDTH,
                                   _SMC_REALS_PER_LINE, path, lineno,
                                   "real header"):
            reals.append(_parse_float(field, path, lineno,
                                      "real header entry"))
    return ints, reals


def _parse_smc(lines: list[str], path: Path):
    match = re.fullmatch(r"\s*([0-9])\s+(.*?)\s*", lines[0])
    if match is None:
        raise RecordFormatError(f"{_where(path, 1)}: expected the SMC data "
                                f"type line, e.g. '2 CORRECTED ACCELEROGRAM', "
                                f"got {lines[0].strip()!r}")
    if match.group(1) != _SMC_CORRECTED_ACC:
        raise RecordFormatError(
            f"{_where(path, 1)}: SMC data type {match.group(1)} "
            f"({match.group(2)!r}) is not a corrected accelerogram (type 2)")

    first_int = _SMC_TEXT_LINES + 1
    first_real = first_int + _SMC_INT_LINES
    first_comment = first_real + _SMC_REAL_LINES
    _require_lines(lines, path, first_comment - 1,
                   f"the SMC header (needs {first_comment - 1} lines: "
                   f"{_SMC_TEXT_LINES} text, {_SMC_INT_LINES} integer, "
                   f"{_SMC_REAL_LINES} real)")
    ints, reals = _smc_header_numbers(lines, path, first_int, first_real, first_comment)

    def int_line(index: int) -> int:
        return first_int + (index - 1) // _SMC_INTS_PER_LINE

    n_comments = ints[_SMC_INT_N_COMMENTS - 1]
    if n_comments < 0:  # includes the unset value -32768
        raise RecordFormatError(
            f"{_where(path, int_line(_SMC_INT_N_COMMENTS))}: number of comment"
            f" lines (integer header entry {_SMC_INT_N_COMMENTS}) is "
            f"{n_comments}, must be >= 0")
    n_samples = ints[_SMC_INT_N_SAMPLES - 1]
    if n_samples <= 0:
        raise RecordFormatError(
            f"{_where(path, int_line(_SMC_INT_N_SAMPLES))}: number of samples "
            f"(integer header entry {_SMC_INT_N_SAMPLES}) must be positive, "
            f"got {n_samples}")
    rate = reals[_SMC_REAL_SAMPLE_RATE - 1]
    rate_line = first_real + (_SMC_REAL_SAMPLE_RATE - 1) // _SMC_REALS_PER_LINE
    if not 0 < rate < _SMC_REAL_NULL:
        raise RecordFormatError(
            f"{_where(path, rate_line)}: sampling rate (real header entry "
            f"{_SMC_REAL_SAMPLE_RATE}) must be a positive number of samples/s,"
            f" got {rate:g}")
    dt = 1.0 / rate
    if not math.isfinite(dt):
        raise RecordFormatError(f"{_where(path, rate_line)}: sampling rate "
                                f"{rate:g} samples/s gives an infinite DT")

    first_data = first_comment + n_comments
    _require_lines(lines, path, first_data - 1,
                   f"the {n_comments} comment lines announced by integer "
                   f"header entry {_SMC_INT_N_COMMENTS}")
    collector = _ValueCollector(
        path, n_samples, f"integer header entry {_SMC_INT_N_SAMPLES} "
                         f"(line {int_line(_SMC_INT_N_SAMPLES)})", shaped=True)
    for lineno in range(first_data, len(lines) + 1):
        _require_text(lines, path, lineno)
        line = lines[lineno - 1].rstrip()
        if len(line) % _SMC_DATA_WIDTH:
            # fields are right-aligned: a short last field is a cut line
            k = len(line) // _SMC_DATA_WIDTH
            raise RecordFormatError(
                f"{_where(path, lineno)}: data field {k + 1} (columns "
                f"{k * _SMC_DATA_WIDTH + 1}-{(k + 1) * _SMC_DATA_WIDTH}) is "
                f"only {len(line) % _SMC_DATA_WIDTH} characters wide; the "
                f"line is cut off")
        collector.add_line(_fixed_fields(line, _SMC_DATA_WIDTH, None, path,
                                         lineno, "data"), lineno)
    values = collector.result(len(lines))
    text = [" ".join(line.split()) for line in lines[1:_SMC_TEXT_LINES]]
    info = "; ".join(t for t in text if t and t != "*")
    source = f"{path} (USGS SMC corrected accelerogram: {info})"
    return dt, values, "cm/s2", source


# ---------------------------------------------------------------------------
# plain text

def _parse_text(lines: list[str], path: Path, dt: float | None):
    rows: list[list[float]] = []
    row_lines: list[int] = []
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        _require_text(lines, path, lineno)
        tokens = re.split(r"[\s,]+", text)
        if rows and len(tokens) != len(rows[0]):
            raise RecordFormatError(
                f"{_where(path, lineno)}: {len(tokens)} columns, but line "
                f"{row_lines[0]} has {len(rows[0])}")
        if not rows and len(tokens) > 2:
            raise RecordFormatError(
                f"{_where(path, lineno)}: {len(tokens)} columns; a text record"
                f" has 1 (acceleration) or 2 (time, acceleration)")
        rows.append([_parse_float(tok, path, lineno) for tok in tokens])
        row_lines.append(lineno)
    if not rows:
        raise RecordFormatError(f"{path}: no data (only comments or blank "
                                f"lines)")
    if len(rows) < 2:
        raise RecordFormatError(f"{_where(path, row_lines[0])}: a record needs"
                                f" at least 2 samples, found 1")
    table = np.array(rows)
    if table.shape[1] == 1:
        if dt is None:
            raise RecordFormatError(f"{path}: one-column text record; give its"
                                    f" sampling interval as dt=... (s)")
        return dt, table[:, 0], f"{path} (text, one column)"
    t = table[:, 0]
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.diff(t)
        dt_file = (t[-1] - t[0]) / (t.size - 1)
    if not (math.isfinite(dt_file) and dt_file > 0):
        raise RecordFormatError(f"{path}: the time column (s) does not "
                                f"increase by a finite step")
    bad = np.flatnonzero(np.abs(steps - dt_file) > _DT_RTOL * dt_file)
    if bad.size:
        i = bad[0]
        raise RecordFormatError(
            f"{_where(path, row_lines[i + 1])}: time step {steps[i]:.9g} s "
            f"differs from the mean step {dt_file:.9g} s; the time column must"
            f" be uniformly spaced (resample the record first)")
    source = f"{path} (text, time and acceleration columns"
    if t[0] != 0:
        source += f"; time origin moved from t={t[0]:g} s to 0"
    return dt_file, table[:, 1], source + ")"


def _check_read_arguments(path, format, dt, units, name) -> tuple[Path, float | None]:
    """The argument checks of `read_record`: (path as a Path, dt as a float or None)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    path = Path(path)
    if format is not None and format not in _FORMATS:
        raise ValueError(f"format must be None, 'peer', 'smc' or 'text', got "
                         f"{format!r}")
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
            raise TypeError(f"dt must be a real number (s), got "
                            f"{type(dt).__name__}")
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite positive number of "
                             f"seconds, got {dt}")
    if units is not None and units not in _UNIT_FACTORS:
        raise ValueError(f"units must be one of {', '.join(_UNIT_FACTORS)}, "
                         f"got {units!r}")
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    if format == "text" and units is None:
        raise ValueError("units is required for a text record: one of "
                         + ", ".join(_UNIT_FACTORS))
    return path, dt


# ---------------------------------------------------------------------------
# public functions

def read_record(path: str | os.PathLike, *, format: str | None = None,
                dt: float | None = None, units: str | None = None,
                name: str | None = None) -> GroundMotion:
    """Read a ground-acceleration record file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to read: a regular file (or a symbolic link to one) of at
        most `MAX_RECORD_BYTES` (256 MiB), text in UTF-8 or ASCII; title and
        comment lines may hold other bytes (read as U+FFFD).
    format : {None, "peer", "smc", "text"}, optional
        File format (see the module description). None (default) detects it:
        a first line starting with ``PEER`` is a PEER NGA AT2 file, a first
        line with a one-digit data type and a description (e.g. ``2
        CORRECTED ACCELEROGRAM``) is a USGS SMC file, anything else text.
    dt : float, optional
        Sampling interval (s), finite and positive. Required for a
        one-column text file; for other files it may be given as a check
        and must then agree with the file to a relative 1e-6.
    units : {"m/s2", "g", "cm/s2", "mm/s2"}, optional
        Units of the acceleration values in the file. Required for text
        files; PEER and SMC files state their own units, and `units` must
        then be None or agree.
    name : str, optional
        Name of the record; default the file name without its extension.

    Returns
    -------
    GroundMotion
        The record with acceleration in m/s^2 and time step in s; its
        `source` names the file, the format and the header text.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    RecordFormatError
        If the path is not a regular file (a directory, FIFO or device) or
        is larger than `MAX_RECORD_BYTES`; if the file is not text (a NUL
        byte, or a line holding numbers that is not UTF-8), is empty, has a
        missing or malformed header (e.g. NPTS/DT), a non-positive NPTS or
        DT, fewer or more values than its header announces, or a value that
        is not a finite number; or, in PEER and SMC files, a value whose
        shape (digits after the point, exponent width, SMC field width)
        differs from the data's first value, or a data line other than the
        last with fewer values than the first: the signs of a file cut off
        inside its last number. Free-format text records cannot be checked
        for such a cut. The message names the file and the line.
    TypeError
        If an argument has the wrong type.
    ValueError
        If `format` or `units` is unknown, `dt` is not positive, `units` is
        missing for ``format="text"``, or `dt` / `units` disagree with the
        file's header.

    Warns
    -----
    ImplausibleRecordWarning
        If the record's PGA exceeds `PLAUSIBLE_PGA_G` (10 g): the values are
        most likely in other units than assumed.

    See Also
    --------
    write_text_record : the reverse, as text.
    GroundMotion : the result.

    Examples
    --------
    >>> gm = read_record("RRS228.AT2")                      # doctest: +SKIP
    >>> gm                                                  # doctest: +SKIP
    GroundMotion(name='RRS228', dt=0.01 s, n=1991, duration=19.90 s, PGA=8.09 m/s^2 (0.825 g))
    >>> read_record("motion.txt", units="g")                # doctest: +SKIP
    """
    path, dt = _check_read_arguments(path, format, dt, units, name)
    lines = _decode(_read_regular_file(path), path)
    if not any(line.strip() for line in lines):
        raise RecordFormatError(f"{path}: file is empty")
    fmt = format if format is not None else _detect_format(lines)

    if fmt == "text":
        if units is None:
            raise RecordFormatError(
                f"{path}: not a PEER or SMC record (line 1 is "
                f"{lines[0].strip()[:60]!r}); to read it as plain text give "
                f"units=... and, for one column, dt=...")
        dt_file, values, source = _parse_text(lines, path, dt)
        file_units = units
    else:
        parser = _parse_peer if fmt == "peer" else _parse_smc
        dt_file, values, file_units, source = parser(lines, path)
        if units is not None and units != file_units:
            raise ValueError(f"units={units!r} disagrees with {path}, which "
                             f"is in {file_units}; leave units=None")
    if dt is not None and abs(dt - dt_file) > _DT_RTOL * dt_file:
        raise ValueError(f"dt={dt:g} s disagrees with the sampling interval "
                         f"{dt_file:g} s of {path}")

    with np.errstate(over="ignore"):
        acceleration = values * _UNIT_FACTORS[file_units]
    if not np.all(np.isfinite(acceleration)):
        raise RecordFormatError(f"{path}: a value overflows when converted "
                                f"from {file_units} to m/s^2")
    try:
        motion = GroundMotion(dt_file, acceleration,
                              name=path.stem if name is None else name,
                              source=source)
    except ValueError as exc:  # e.g. a record of a single sample
        raise RecordFormatError(f"{path}: {exc}") from None
    if motion.pga_g > PLAUSIBLE_PGA_G:
        warnings.warn(
            f"{path}: PGA = {motion.pga_g:.3g} g ({motion.pga:.4g} m/s^2) "
            f"exceeds {PLAUSIBLE_PGA_G:g} g, implausible for a ground motion;"
            f" are the values in {file_units}"
            + (" (given as units=...)?" if fmt == "text" else
               " (as the file's header says)?"),
            ImplausibleRecordWarning, stacklevel=2)
    return motion


def write_text_record(motion: GroundMotion, path: str | os.PathLike) -> Path:
    """Write a record as two-column text (time in s, acceleration in m/s^2).

    The file starts with ``#`` comment lines giving the name, source, time
    step and units, and the values are written with 17 significant digits,
    so that ``read_record(path, units="m/s2")`` returns the same samples.

    Parameters
    ----------
    motion : GroundMotion
        The record to write.
    path : str or os.PathLike
        The file to create or overwrite (UTF-8 text).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    TypeError
        If `motion` is not a `GroundMotion` or `path` is not a path.

    See Also
    --------
    read_record : reads the file back.

    Examples
    --------
    >>> from modalctl import near_fault_substitute
    >>> write_text_record(near_fault_substitute(), "nf.txt")  # doctest: +SKIP
    PosixPath('nf.txt')
    """
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got "
                        f"{type(motion).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    path = Path(path)

    def one_line(text: str) -> str:
        return " ".join(text.split())

    t, a = motion.to_array()
    with open(path, "w", encoding="utf-8", newline="\n") as file:
        file.write(f"# name: {one_line(motion.name)}\n")
        file.write(f"# source: {one_line(motion.source)}\n")
        file.write(f"# dt = {motion.dt!r} s, {motion.n_samples} samples\n")
        file.write("# columns: time (s), acceleration (m/s^2)\n")
        for ti, ai in zip(t.tolist(), a.tolist()):
            file.write(f"{ti:.17g} {ai:.17g}\n")
    return path
