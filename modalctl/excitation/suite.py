"""Suites of ground motions: a folder of records, or synthetic motions.

A `RecordSuite` is a frozen sequence of `GroundMotion` with a unique label
per motion, the scale factor each was multiplied by, where each came from
and, for a folder, the files that were not read and why. Two functions make
one:

* `record_suite` reads a folder (or a list) of record files with
  `read_record`, strictly: recognised by extension, no recursion, symbolic
  links not followed, a bounded number and size of files, every other file
  skipped and listed; a corrupt record fails the call, naming the file.
* `synthetic_suite` draws ``count`` motions from one of the stochastic
  generators of `modalctl.excitation.ground_motion`, motion k from
  ``numpy.random.SeedSequence(seed, spawn_key=(k,))``, so motion k does not
  depend on how many motions there are.

Both scale their motions on request (``scale=("pga", m/s^2)`` or
``scale=("sa", T, m/s^2[, damping])``) and warn (`ScaleFactorWarning`) when a
factor lies outside [0.25, 4]. All quantities are SI (s, m/s^2).
"""

from __future__ import annotations

import hashlib
import html
import inspect
import math
import numbers
import os
import stat
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .._core.exceptions import ScaleFactorWarning
from .._core.files import file_kind
from .ground_motion import (GroundMotion, band_limited_white_noise,
                            kanai_tajimi, near_fault_substitute)
from .records import read_record
from .spectrum import response_spectrum

__all__ = ["RecordSuite", "record_suite", "synthetic_suite", "RECORD_EXTENSIONS",
           "MAX_SUITE_FILES", "MAX_SUITE_BYTES", "SCALE_FACTOR_RANGE"]

#: File extensions (lower case; matched case-insensitively) that
#: `record_suite` reads, and the `read_record` format of each. Text records
#: (.txt, .dat, .csv) are read only when ``units=`` is given (a one-column
#: file also needs ``dt=``); without ``units`` they are skipped and listed.
RECORD_EXTENSIONS = {".at2": "peer", ".smc": "smc", ".txt": "text",
                     ".dat": "text", ".csv": "text"}

#: Most entries a suite folder may hold (files, folders and links alike), and
#: most motions a suite may have: a mistyped folder (a home directory) fails
#: at once instead of after reading thousands of files.
MAX_SUITE_FILES = 10_000

#: Largest total size (bytes) of the record files of one suite: 4 GiB (each
#: file is also bounded by `records.MAX_RECORD_BYTES`).
MAX_SUITE_BYTES = 4 * 2 ** 30

#: Scale factors outside this range give a `ScaleFactorWarning`.
SCALE_FACTOR_RANGE = (0.25, 4.0)

_KINDS = {"white_noise": band_limited_white_noise, "kanai_tajimi": kanai_tajimi,
          "near_fault": near_fault_substitute}


# ---------------------------------------------------------------------------
# the suite

class RecordSuite(Sequence):
    """A frozen sequence of ground motions with unique labels.

    Usually made by `record_suite` or `synthetic_suite`; any sequence of
    `GroundMotion` can be wrapped directly.

    Parameters
    ----------
    motions : sequence of GroundMotion
        The motions (already scaled), at least one.
    labels : sequence of str, optional
        A unique label per motion; default each motion's name, made unique
        as `record_suite` does (see `unique_labels`).
    scale_factors : sequence of float, optional
        The factor each motion was multiplied by (dimensionless); default 1.
    skipped : sequence of (str, str), optional
        (file, reason) of the files of a folder that were not read.
    sources : sequence of str, optional
        Where each motion came from (a file path, or the generator); default
        each motion's `source`.
    scale : tuple or None, optional
        The scaling asked for (``("pga", value)``, ...), for the record.

    Attributes
    ----------
    motions : tuple of GroundMotion
    labels : tuple of str
    scale_factors : (len,) ndarray
        Read-only, 1.0 for unscaled motions.
    skipped : tuple of (str, str)
    sources : tuple of str
    scale : tuple or None

    Raises
    ------
    TypeError
        If a motion is not a `GroundMotion` or a label is not a str.
    ValueError
        If there are no motions, the lengths disagree, labels repeat, or a
        scale factor is not finite.

    See Also
    --------
    record_suite, synthetic_suite : make one.

    Examples
    --------
    >>> import modalctl
    >>> suite = modalctl.RecordSuite([modalctl.near_fault_substitute()],
    ...                              labels=["nf"])
    >>> len(suite), suite.labels, suite[0].duration
    (1, ('nf',), 15.0)
    """

    __slots__ = ("motions", "labels", "scale_factors", "skipped", "sources",
                 "scale")

    def __init__(self, motions: Iterable[GroundMotion], *,
                 labels: Iterable[str] | None = None,
                 scale_factors: Iterable[float] | None = None,
                 skipped: Iterable[tuple[str, str]] = (),
                 sources: Iterable[str] | None = None,
                 scale: tuple | None = None):
        motions = tuple(motions)
        if not motions:
            raise ValueError("a suite needs at least one ground motion")
        for i, m in enumerate(motions):
            if not isinstance(m, GroundMotion):
                raise TypeError(f"motions[{i}] must be a GroundMotion, got "
                                f"{type(m).__name__}")
        n = len(motions)
        labels = unique_labels([m.name or f"motion {i}"
                                for i, m in enumerate(motions)]) \
            if labels is None else tuple(labels)
        for i, label in enumerate(labels):
            if not isinstance(label, str):
                raise TypeError(f"labels[{i}] must be a str, got "
                                f"{type(label).__name__}")
        seen: dict[str, int] = {}
        for i, label in enumerate(labels):
            if label in seen:
                raise ValueError(f"labels must be unique: labels[{seen[label]}] "
                                 f"and labels[{i}] are both {label!r}")
            seen[label] = i
        factors = np.ones(n) if scale_factors is None else \
            np.array(scale_factors, dtype=float)
        sources = tuple(m.source for m in motions) if sources is None \
            else tuple(str(s) for s in sources)
        for what, size in (("labels", len(labels)), ("scale_factors", factors.size),
                           ("sources", len(sources))):
            if size != n:
                raise ValueError(f"{what} must have one entry per motion ({n}), "
                                 f"got {size}")
        if not np.all(np.isfinite(factors)):
            raise ValueError("scale_factors must be finite")
        factors.flags.writeable = False
        skipped = tuple((str(f), str(r)) for f, r in skipped)
        set_ = object.__setattr__
        for name, value in (("motions", motions), ("labels", labels),
                            ("scale_factors", factors), ("skipped", skipped),
                            ("sources", sources), ("scale", scale)):
            set_(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError(f"RecordSuite is frozen: cannot set {name!r}")

    def __reduce__(self):
        # frozen slots cannot be restored by pickle's setattr: rebuild (studies
        # ship suites to worker processes)
        return (_rebuild_suite, (self.motions, self.labels, self.scale_factors,
                                 self.skipped, self.sources, self.scale))

    def __delattr__(self, name):
        raise AttributeError(f"RecordSuite is frozen: cannot delete {name!r}")

    # -- the sequence ------------------------------------------------------

    def __len__(self) -> int:
        return len(self.motions)

    def __getitem__(self, index):
        if isinstance(index, slice):
            picked = range(len(self))[index]
            return RecordSuite([self.motions[i] for i in picked],
                               labels=[self.labels[i] for i in picked],
                               scale_factors=self.scale_factors[index],
                               skipped=self.skipped,
                               sources=[self.sources[i] for i in picked],
                               scale=self.scale)
        return self.motions[index]

    def __iter__(self):
        return iter(self.motions)

    # -- identity ----------------------------------------------------------

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the motions' samples and time steps, labels and factors.

        Two suites with the same fingerprint hold the same scaled samples
        under the same labels (names, sources and skipped files aside).

        Returns
        -------
        str
            64 hexadecimal digits.

        Examples
        --------
        >>> import modalctl
        >>> s = modalctl.synthetic_suite("near_fault", 2, seed=0, duration=5.0, dt=0.01)
        >>> s.fingerprint() == modalctl.synthetic_suite(
        ...     "near_fault", 2, seed=0, duration=5.0, dt=0.01).fingerprint()
        True
        """
        h = hashlib.sha256(b"modalctl.RecordSuite v1\n")
        for label, motion, factor in zip(self.labels, self.motions,
                                         self.scale_factors):
            h.update(label.encode("utf-8") + b"\0")
            h.update(float(motion.dt).hex().encode() + b"\0")
            h.update(float(factor).hex().encode() + b"\0")
            h.update(np.ascontiguousarray(motion.acceleration,
                                          dtype="<f8").tobytes())
        return h.hexdigest()

    # -- display -----------------------------------------------------------

    def _rows(self):
        for i, (label, m, f) in enumerate(zip(self.labels, self.motions,
                                              self.scale_factors)):
            yield (str(i), label, f"{m.dt:g}", str(m.n_samples),
                   f"{m.duration:.2f}", f"{m.pga:.4g}", f"{f:.4g}")

    def __repr__(self) -> str:
        shown = ", ".join(repr(label) for label in self.labels[:5])
        more = f", ... ({len(self) - 5} more)" if len(self) > 5 else ""
        scale = "" if self.scale is None else f"; scaled to {_describe_scale(self.scale)}"
        skipped = f"; {len(self.skipped)} file(s) skipped" if self.skipped else ""
        return f"RecordSuite({len(self)} motions: {shown}{more}{scale}{skipped})"

    def _repr_html_(self) -> str:
        head = ("#", "label", "dt (s)", "samples", "duration (s)",
                "PGA (m/s^2)", "scale factor")
        esc = html.escape
        lines = [f"<p>RecordSuite: {len(self)} motions"
                 + ("" if self.scale is None
                    else f", scaled to {esc(_describe_scale(self.scale))}")
                 + "</p>", "<table>",
                 "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in head) + "</tr>"]
        for row in self._rows():
            lines.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row)
                         + "</tr>")
        lines.append("</table>")
        if self.skipped:
            lines.append("<p>Skipped:</p><ul>")
            lines.extend(f"<li>{esc(f)}: {esc(r)}</li>" for f, r in self.skipped)
            lines.append("</ul>")
        return "\n".join(lines)


def _rebuild_suite(motions, labels, scale_factors, skipped, sources, scale):
    return RecordSuite(motions, labels=labels, scale_factors=scale_factors,
                       skipped=skipped, sources=sources, scale=scale)


def unique_labels(names: Sequence[str], alternatives: Sequence[str] | None = None
                  ) -> tuple[str, ...]:
    """Unique labels, deterministically: a name, else its alternative, else a number.

    A name that occurs once is kept; each repeated name is replaced by its
    alternative (e.g. the file name with its extension, where the name is the
    stem); a label still repeated gets ``#2``, ``#3``, ... in order of
    occurrence (the first keeps its label).
    """
    names = list(names)
    alt = names if alternatives is None else list(alternatives)
    counts: dict[str, int] = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    labels = [alt[i] if counts[name] > 1 else name for i, name in enumerate(names)]
    taken = set(labels)
    seen: set[str] = set()
    out = []
    for label in labels:
        if label in seen:
            k = 2
            while f"{label}#{k}" in taken:
                k += 1
            label = f"{label}#{k}"
            taken.add(label)
        seen.add(label)
        out.append(label)
    return tuple(out)


# ---------------------------------------------------------------------------
# scaling

def _describe_scale(scale: tuple) -> str:
    if scale[0] == "pga":
        return f"PGA {scale[1]:g} m/s^2"
    return (f"Sa({scale[1]:g} s, {100 * scale[3]:g} %) = {scale[2]:g} m/s^2")


def _check_scale(scale: Any) -> tuple | None:
    """The scaling spec as ("pga", value) or ("sa", T, value, damping)."""
    if scale is None:
        return None
    usage = ("scale must be None, ('pga', m/s^2), ('sa', period_s, m/s^2) or "
             "('sa', period_s, m/s^2, damping)")
    if not isinstance(scale, (tuple, list)) or not scale \
            or scale[0] not in ("pga", "sa"):
        raise ValueError(f"{usage}, got {scale!r}")
    kind = scale[0]
    if kind == "pga":
        if len(scale) != 2:
            raise ValueError(f"{usage}, got {scale!r}")
        return ("pga", _positive(scale[1], "the target PGA", " m/s^2"))
    if len(scale) not in (3, 4):
        raise ValueError(f"{usage}, got {scale!r}")
    period = _positive(scale[1], "the scaling period", " s", allow_zero=True)
    value = _positive(scale[2], "the target Sa", " m/s^2")
    damping = 0.05 if len(scale) == 3 else scale[3]
    if isinstance(damping, bool) or not isinstance(damping, numbers.Real) \
            or not 0.0 <= float(damping) < 1.0:
        raise ValueError(f"the damping of scale=('sa', ...) must be a ratio in "
                         f"[0, 1), got {damping!r}")
    return ("sa", period, value, float(damping))


def _positive(value: Any, what: str, unit: str, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{what} must be a real number{unit}, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{what} must be finite and {bound}{unit}, got {x:g}")
    return x


def _scale_motions(motions: list[GroundMotion], labels: Sequence[str],
                   scale: tuple | None, stacklevel: int):
    if scale is None:
        return motions, np.ones(len(motions))
    factors = np.empty(len(motions))
    for i, m in enumerate(motions):
        if scale[0] == "pga":
            current, what = m.pga, "PGA"
        else:
            _, period, _, damping = scale
            current = float(response_spectrum(m, period, damping=damping).sa[0])
            what = f"Sa({period:g} s)"
        if current == 0.0:
            raise ValueError(f"{labels[i]}: cannot scale a motion whose {what} "
                             f"is 0")
        factors[i] = (scale[1] if scale[0] == "pga" else scale[2]) / current
    lo, hi = SCALE_FACTOR_RANGE
    far = [i for i, f in enumerate(factors) if not lo <= f <= hi]
    if far:
        listed = ", ".join(f"{labels[i]} ({factors[i]:.3g})" for i in far[:10])
        more = f" and {len(far) - 10} more" if len(far) > 10 else ""
        warnings.warn(f"scale factors outside [{lo:g}, {hi:g}] scaling to "
                      f"{_describe_scale(scale)}: {listed}{more}",
                      ScaleFactorWarning, stacklevel=stacklevel + 1)
    return [m.scaled(float(f)) for m, f in zip(motions, factors)], factors


# ---------------------------------------------------------------------------
# record folders

def _scan_folder(folder: Path, units: str | None):
    """(record files, skipped) of a folder: no recursion, no links followed."""
    try:
        with os.scandir(folder) as it:
            entries = []
            for entry in it:
                entries.append(entry)
                if len(entries) > MAX_SUITE_FILES:
                    raise ValueError(
                        f"{folder}: more than MAX_SUITE_FILES = "
                        f"{MAX_SUITE_FILES} entries; a suite folder holds the "
                        f"record files of one suite")
    except NotADirectoryError:
        raise ValueError(f"{folder}: not a folder") from None
    files, skipped = [], []
    for entry in sorted(entries, key=lambda e: e.name):
        path = folder / entry.name
        info = entry.stat(follow_symlinks=False)
        if stat.S_ISLNK(info.st_mode):
            skipped.append((str(path), "a symbolic link (not followed)"))
        elif entry.name.startswith("."):
            # e.g. macOS "._RRS228.AT2" metadata files, which are not records
            skipped.append((str(path), "a hidden file"))
        elif stat.S_ISDIR(info.st_mode):
            skipped.append((str(path), "a folder (subfolders are not read)"))
        elif not stat.S_ISREG(info.st_mode):
            skipped.append((str(path), f"{file_kind(info.st_mode)}, not a "
                                       f"regular file"))
        else:
            fmt = RECORD_EXTENSIONS.get(path.suffix.lower())
            if fmt is None:
                skipped.append((str(path), f"not a record file (extension "
                                           f"{path.suffix or 'none'!r} is not "
                                           f"one of {_extensions()})"))
            elif fmt == "text" and units is None:
                skipped.append((str(path), "a text file: give units= (and dt= "
                                           "for one column) to read text "
                                           "records"))
            else:
                files.append((path, fmt, info.st_size))
    return files, skipped


def _extensions() -> str:
    return ", ".join(RECORD_EXTENSIONS)


def _check_listed(paths: Iterable[Any], units: str | None):
    files = []
    for item in paths:
        if not isinstance(item, (str, os.PathLike)):
            raise TypeError(f"record_suite: each path must be a str or "
                            f"os.PathLike, got {type(item).__name__}")
        path = Path(item)
        info = os.lstat(path)  # FileNotFoundError names the path
        if stat.S_ISLNK(info.st_mode):
            raise ValueError(f"{path}: a symbolic link; record_suite does not "
                             f"follow links (give the file it points to)")
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"{path}: {file_kind(info.st_mode)}, not a regular "
                             f"file")
        fmt = RECORD_EXTENSIONS.get(path.suffix.lower())
        if fmt is None:
            raise ValueError(f"{path}: not a record file: the extension "
                             f"{path.suffix or 'none'!r} is not one of "
                             f"{_extensions()}")
        if fmt == "text" and units is None:
            raise ValueError(f"{path}: a text record needs units= (and dt= "
                             f"for one column)")
        files.append((path, fmt, info.st_size))
        if len(files) > MAX_SUITE_FILES:
            raise ValueError(f"more than MAX_SUITE_FILES = {MAX_SUITE_FILES} "
                             f"record files")
    return files


def record_suite(folder_or_paths: str | os.PathLike | Iterable[str | os.PathLike],
                 *, scale: tuple | None = None, units: str | None = None,
                 dt: float | None = None) -> RecordSuite:
    """Read a suite of ground motions from a folder (or a list) of record files.

    A folder is read strictly: only its regular files whose extension (any
    case) is one of `RECORD_EXTENSIONS` (``.at2`` PEER NGA, ``.smc`` USGS SMC,
    ``.txt`` / ``.dat`` / ``.csv`` text records, the latter only when `units`
    is given) are read, in order of file name; subfolders (no recursion),
    symbolic links (not followed), hidden files (names starting with ``.``,
    such as macOS ``._*`` metadata), other files (a README) and text files
    without `units` are skipped and listed in ``skipped``. A list of paths is
    read in its order, and each must be a regular file (not a link) of a
    recognised extension.

    Parameters
    ----------
    folder_or_paths : str, os.PathLike or iterable of them
        A folder of at most `MAX_SUITE_FILES` entries, a single record file,
        or a list of record files.
    scale : tuple, optional
        ``("pga", value)``: each motion scaled to a PGA of `value` m/s^2;
        ``("sa", T, value)`` or ``("sa", T, value, damping)``: scaled to a
        pseudo-spectral acceleration `value` m/s^2 at the period T (s) and
        damping ratio (default 0.05), from `response_spectrum`. Default:
        unscaled (factors 1).
    units : {"m/s2", "g", "cm/s2", "mm/s2"}, optional
        Units of the text records (see `read_record`); PEER and SMC files
        state their own.
    dt : float, optional
        Sampling interval (s) of one-column text records.

    Returns
    -------
    RecordSuite
        The motions labelled by file stem (by file name where two stems
        coincide), their scale factors, sources (the file paths) and the
        skipped files with the reason.

    Raises
    ------
    FileNotFoundError
        If the folder or a listed file does not exist.
    RecordFormatError
        If a record file is malformed (the message names the file and line).
    ValueError
        If the folder holds more than `MAX_SUITE_FILES` entries or no record
        file, the record files exceed `MAX_SUITE_BYTES` in total, a listed
        path is a link, not a regular file or not of a recognised extension,
        `scale` is malformed, or a motion cannot be scaled (all zero).
    TypeError
        If an argument has the wrong type.

    Warns
    -----
    ScaleFactorWarning
        If a scale factor lies outside `SCALE_FACTOR_RANGE` [0.25, 4]; the
        message names the motions.

    See Also
    --------
    synthetic_suite : a suite of synthetic motions.
    read_record : reads one file.
    response_spectrum : the Sa of ``scale=("sa", ...)``.

    Examples
    --------
    >>> import modalctl
    >>> suite = modalctl.record_suite("records/", scale=("pga", 3.0))  # doctest: +SKIP
    >>> suite.labels, suite.skipped                                    # doctest: +SKIP
    (('2516b_a', 'NIS090', 'RRS228'), (('records/README.md', "not a record file ..."),))
    """
    scale = _check_scale(scale)
    if isinstance(folder_or_paths, (str, os.PathLike)):
        path = Path(folder_or_paths)
        if path.is_dir():
            files, skipped = _scan_folder(path, units)
            if not files:
                raise ValueError(f"{path}: no record files (extensions "
                                 f"{_extensions()}"
                                 + (", text records need units=" if units is None
                                    else "") + f"); {len(skipped)} entries skipped")
        else:
            files, skipped = _check_listed([path], units), []
    elif isinstance(folder_or_paths, Iterable):
        files, skipped = _check_listed(folder_or_paths, units), []
        if not files:
            raise ValueError("record_suite: the list of record files is empty")
    else:
        raise TypeError(f"record_suite needs a folder, a file or a list of "
                        f"files, got {type(folder_or_paths).__name__}")
    total = sum(size for _, _, size in files)
    if total > MAX_SUITE_BYTES:
        raise ValueError(f"the record files hold {total} bytes, more than "
                         f"MAX_SUITE_BYTES = {MAX_SUITE_BYTES}")
    motions = []
    for path, fmt, _ in files:
        if fmt == "text":
            motions.append(read_record(path, format=fmt, units=units, dt=dt))
        else:
            motions.append(read_record(path, format=fmt))
    labels = unique_labels([p.stem for p, _, _ in files],
                           [p.name for p, _, _ in files])
    motions, factors = _scale_motions(motions, labels, scale, stacklevel=2)
    return RecordSuite(motions, labels=labels, scale_factors=factors,
                       skipped=skipped, sources=[str(p) for p, _, _ in files],
                       scale=scale)


# ---------------------------------------------------------------------------
# synthetic suites

def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be a non-negative int, got "
                        f"{type(seed).__name__} {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed}")
    return int(seed)


def synthetic_suite(kind: str, count: int, *, seed: int, duration: float,
                    dt: float, scale: tuple | None = None,
                    **params: Any) -> RecordSuite:
    """A suite of synthetic ground motions from one stochastic generator.

    Motion k (k = 0, ..., count - 1) is generated with the seed
    ``numpy.random.SeedSequence(seed, spawn_key=(k,))``, so that motion k is
    the same in a suite of 5 motions and in one of 500, and is labelled
    ``f"{kind}-seed{seed}-k{k}"`` (its name too).

    Parameters
    ----------
    kind : {"white_noise", "kanai_tajimi", "near_fault"}
        The generator: `band_limited_white_noise` (needs ``S0`` and
        ``f_max``), `kanai_tajimi` (needs ``S0``) or `near_fault_substitute`.
    count : int
        Number of motions, 1 to `MAX_SUITE_FILES`.
    seed : int
        Non-negative entropy of the seed sequence.
    duration : float
        Length of each motion (s).
    dt : float
        Sampling interval (s).
    scale : tuple, optional
        Scaling as in `record_suite`.
    **params
        The generator's other keyword arguments (e.g. ``S0`` in m^2/s^3 per
        rad/s, ``f_max`` in Hz, ``omega_g``, ``xi_g``, ``envelope``, ``pga``
        in m/s^2).

    Returns
    -------
    RecordSuite
        The motions; ``sources`` holds each generator's description.

    Raises
    ------
    TypeError
        If `kind` is not a str, `count` or `seed` not an int, or a parameter
        is unknown to the generator or missing.
    ValueError
        If `kind` is unknown, `count` out of range, `seed` negative, or the
        generator refuses a parameter.

    Warns
    -----
    ScaleFactorWarning
        As `record_suite`.

    See Also
    --------
    record_suite : a suite of recorded motions.
    band_limited_white_noise, kanai_tajimi, near_fault_substitute : the generators.

    Examples
    --------
    >>> import modalctl
    >>> s = modalctl.synthetic_suite("kanai_tajimi", 3, seed=3, duration=10.0,
    ...                              dt=0.01, S0=0.01)
    >>> s.labels
    ('kanai_tajimi-seed3-k0', 'kanai_tajimi-seed3-k1', 'kanai_tajimi-seed3-k2')
    """
    if not isinstance(kind, str):
        raise TypeError(f"kind must be a str, got {type(kind).__name__}")
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {', '.join(map(repr, _KINDS))}, "
                         f"got {kind!r}")
    if isinstance(count, bool) or not isinstance(count, numbers.Integral):
        raise TypeError(f"count must be an int, got {type(count).__name__}")
    if not 1 <= count <= MAX_SUITE_FILES:
        raise ValueError(f"count must be in 1..{MAX_SUITE_FILES} "
                         f"(MAX_SUITE_FILES), got {count}")
    seed = _check_seed(seed)
    scale = _check_scale(scale)
    generator = _KINDS[kind]
    accepted = [p for p in inspect.signature(generator).parameters
                if p not in ("duration", "dt", "seed")]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise TypeError(f"synthetic_suite({kind!r}): unknown parameter "
                        f"{unknown[0]!r}; {generator.__name__} takes "
                        f"{', '.join(accepted)}")
    required = [name for name, p in inspect.signature(generator).parameters.items()
                if p.default is inspect.Parameter.empty
                and name not in ("duration", "dt") and name not in params]
    if required:
        raise TypeError(f"synthetic_suite({kind!r}) needs "
                        f"{' and '.join(required)} (see {generator.__name__})")
    motions, labels = [], []
    for k in range(int(count)):
        seq = np.random.SeedSequence(seed, spawn_key=(k,))
        m = generator(duration=duration, dt=dt, seed=seq, **params)
        label = f"{kind}-seed{seed}-k{k}"
        # the generators print the seed with repr(), several lines for a
        # SeedSequence: name the motion by its label, its seed in one line
        source = m.source.replace(f"seed={seq}",
                                  f"seed=SeedSequence({seed}, spawn_key=({k},))")
        motions.append(GroundMotion(m.dt, m.acceleration, name=label,
                                    source=source))
        labels.append(label)
    sources = [m.source for m in motions]
    motions, factors = _scale_motions(motions, labels, scale, stacklevel=2)
    return RecordSuite(motions, labels=labels, scale_factors=factors,
                       sources=sources, scale=scale)
