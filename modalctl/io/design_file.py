"""A user's structure and modal-control design in a small TOML file.

The format is documented, with a complete example, in ``docs/design-file.md``
(example file ``docs/six_story.toml``). In short::

    format_version = 2     # indices below count from 0
    name = "six-story building"

    [structure]            # SI units: kg, N/m
    masses = 3.456e5       # or M = "M.npy" / [[...], ...]
    stiffnesses = 3.405e8  # or K = "K.csv" / [[...], ...]
    floors = 6             # needed when masses and stiffnesses are scalars

    [damping]
    type = "modal"         # "modal" | "rayleigh" | "matrix" | "none"
    ratios = [0.01, 0.015, 0.02, 0.025, 0.03, 0.035]

    [actuators]
    layout = "floors"      # "floors" | "interstory" | "matrix"

    [design]
    method = "both"        # "imsc" | "mimsc" | "both"
    modes = 1              # a count R, or a list of mode indices (from 0)
    Q = [57.2, 1.0]        # IMSC weights on (q, dq), R on the modal force
    R = 2.0
    Q1 = 1e5               # MIMSC weights, R = R1 M^-1
    Q2 = 1e5
    R1 = 0.1

    [sensors]              # optional: output feedback from a few sensors
    channels = ["a[2]", "a[5]"]   # plant outputs, zero-based
    noise = 1e-5           # two-sided PSD per rad/s (or noise_asd, datasheet)

    [estimator]
    kind = "kalman"        # "kalman" | "modal-filter"
    process_noise = 1e-3

    [implementation]       # optional: the loop as implemented
    actuator_tau = 0.01    # s, first-order actuators (or one per actuator)
    delay = 0.005          # s; pade_order = 5 in the poles
    force_limit = 5e5      # N (or one per actuator); sample_time = 0.001 samples it

Floors, stories and modes are zero-based indices in the file, as in the
Python API (mode 0 is the paper's "mode 1", floor 0 the bottom floor);
version-1 files, which counted from 1, are refused when they list indices.
Every problem is reported as a `DesignFileError` naming the file (as given),
the table and the key, e.g. ``MODEL.toml: [design] R1 must be > 0, got -1``.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sps

import tomllib

from .._core.files import NotRegularFileError, open_regular, read_capped
from ..design.controller import ModalController
from ..loop.sensors import Sensors, psd_from_datasheet, sensors as make_sensors
from ..model.damping import modal_damping, rayleigh_damping
from ..model.structure import (Structure, floor_actuators, interstory_actuators,
                        shear_building)

__all__ = ["DesignFileError", "DesignFile", "load_design_file"]


class DesignFileError(ValueError):
    """A design file is missing, malformed or describes an invalid design."""


#: Format version of design files read and written by this modalctl
#: (version 2: zero-based indices; version 1, the default when the key is
#: absent, counted modes, floors and stories from 1).
FORMAT_VERSION = 2
#: Largest number of DOFs (floors, or the size of M and K) a design file may
#: describe: every mode of the model is computed and reported.
MAX_DOFS = 2000
#: Above this many DOFs the structure is built with sparse matrices.
SPARSE_ABOVE = 1000
#: Largest design file or matrix file read, in bytes.
MAX_FILE_BYTES = 128 * 2 ** 20
#: Modes the spillover report, the closed-loop mode tables and the H2 table
#: cover by default (``[evaluation] modes``): all of them up to this many
#: DOFs, else the first this many (a modal closed loop with the static
#: correction of the others).
DEFAULT_EVALUATION_MODES = 200
#: Most modes ``[evaluation] modes`` may ask for; on a larger model every
#: controlled mode and an uncontrolled one must lie within them.
MAX_EVALUATION_MODES = 500

#: Most sensors ``[sensors] channels`` may list.
MAX_SENSORS = 1000
#: Most modes a Kalman filter of a design file may estimate (the controlled
#: modes plus ``[estimator] extra_modes``): its Riccati equation has twice
#: as many states.
MAX_ESTIMATED_MODES = 200
#: Estimators ``[estimator] kind`` may name.
ESTIMATOR_KINDS = ("kalman", "modal-filter")

#: Keys allowed in each table of the file (anything else is a typo).
KNOWN_KEYS = {
    "": {"format_version", "name", "description", "structure", "damping",
         "actuators", "design", "analysis", "evaluation", "sensors",
         "estimator", "implementation"},
    "structure": {"masses", "stiffnesses", "floors", "M", "K", "r"},
    "damping": {"type", "ratios", "modes", "a0", "a1", "C"},
    "actuators": {"layout", "locations", "D", "names"},
    "design": {"method", "modes", "normalization", "Q", "R", "allocation",
               "Q1", "Q2", "R1", "solver"},
    "analysis": {"S0", "f_max"},
    "evaluation": {"modes"},
    "sensors": {"channels", "noise", "noise_asd"},
    "estimator": {"kind", "process_noise", "extra_modes"},
    "implementation": {"actuator_tau", "delay", "pade_order", "sample_time",
                       "computation_delay", "force_limit"},
}
#: Most DOFs of a design file with ``[implementation]``: the loop with
#: implementation effects is dense (2n states plus the actuators', the
#: delay's and the estimator's), and its poles are computed.
MAX_IMPLEMENTATION_DOFS = 500
#: Bounds of the ``[implementation]`` times (s): anything outside is a typo
#: (a time in ms written as s), not a building's actuator or controller.
MAX_IMPLEMENTATION_TIME = 10.0

METHODS = {"imsc": ("IMSC",), "mimsc": ("MIMSC",), "both": ("IMSC", "MIMSC")}
MATRIX_SUFFIXES = (".npy", ".csv", ".txt")


@dataclass(frozen=True, eq=False)
class DesignFile:
    """A parsed design file: the structure and the design inputs.

    Attributes
    ----------
    path : Path
        The file, as given to `load_design_file`.
    name : str
        Name of the model (``name`` key, default the file name).
    description : str
        Free text (``description`` key).
    structure : Structure
        The structure (SI units).
    methods : tuple of str
        ``("IMSC",)``, ``("MIMSC",)`` or both.
    modes : tuple of int
        Zero-based indices of the controlled modes.
    normalization : str
        Mode-shape normalisation of the design.
    imsc_options, mimsc_options : dict
        Keyword arguments for `imsc` (Q, R, allocation) and `mimsc` (Q1,
        Q2, R1); empty for a method that is not used.
    solver : str
        ``"closed-form"`` or ``"lqr"`` (passed as ``method=``).
    S0 : float
        Two-sided PSD of white-noise ground acceleration for the spillover
        and H2 analysis (m^2/s^3 per rad/s).
    f_max : float
        Band limit (Hz) of the spillover acceleration variances.
    evaluation_modes : int
        Number N of modes the analysis of the designs covers (spillover
        report, closed-loop mode and H2 tables): ``[evaluation] modes``,
        default all up to `DEFAULT_EVALUATION_MODES` DOFs, else the first
        `DEFAULT_EVALUATION_MODES`; at most `MAX_EVALUATION_MODES`.
    sensors : Sensors or None
        The measured channels and their noise (``[sensors]``), or None: the
        designs are full-state feedback only.
    estimator : dict or None
        The estimator specification (``[estimator]``, defaults filled in)
        when `sensors` is given: ``kind`` (``"kalman"`` or
        ``"modal-filter"``), ``process_noise`` (None, a float or an
        array, PSD per rad/s) and ``extra_modes`` (tuple of zero-based mode
        indices); the Kalman filter's ground-motion intensity is `S0`.
        `estimators` builds them.
    implementation : dict or None
        The implementation effects of ``[implementation]``, or None (an
        ideal loop): ``actuator_tau`` (None, a float or an (m,) array, s),
        ``delay`` (s, or None), ``pade_order`` (int), ``sample_time`` (s,
        or None), ``computation_delay`` (bool) and ``force_limit`` (None,
        a float or an (m,) array, N). `closed_loop_options` turns it into
        keyword arguments of `closed_loop`.

    See Also
    --------
    load_design_file : reads one.
    """

    path: Path
    name: str
    description: str
    structure: Structure
    methods: tuple
    modes: tuple
    normalization: str
    imsc_options: dict = field(repr=False)
    mimsc_options: dict = field(repr=False)
    solver: str = "closed-form"
    S0: float = 0.0159
    f_max: float = 10.0
    evaluation_modes: int | None = None
    sensors: Sensors | None = None
    estimator: dict | None = field(default=None, repr=False)
    implementation: dict | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.evaluation_modes is None:
            object.__setattr__(self, "evaluation_modes", _default_evaluation_modes(
                self.structure.n, self.modes))

    def design(self) -> dict[str, ModalController]:
        """The controllers, ``{"IMSC": ..., "MIMSC": ...}`` as the file asks.

        Raises
        ------
        DesignFileError
            If a design is infeasible (e.g. fewer actuators than controlled
            modes); the message names the file and the method.
        """
        from ..design.imsc import imsc
        from ..design.mimsc import mimsc
        out = {}
        for kind in self.methods:
            try:
                if kind == "IMSC":
                    out[kind] = imsc(self.structure, list(self.modes),
                                     normalization=self.normalization,
                                     method=self.solver, **self.imsc_options)
                else:
                    out[kind] = mimsc(self.structure, list(self.modes),
                                      normalization=self.normalization,
                                      method=self.solver, **self.mimsc_options)
            except (ValueError, TypeError) as exc:
                raise DesignFileError(f"{self.path}: [design] the {kind} "
                                      f"design failed: {exc}") from exc
        return out

    def estimators(self, controllers: dict[str, ModalController] | None = None
                   ) -> dict:
        """The estimator of each design, as ``[estimator]`` asks.

        Parameters
        ----------
        controllers : dict of str to ModalController, optional
            The designs (default ``self.design()``).

        Returns
        -------
        dict of str to KalmanFilter or ModalFilter
            One per design, ``{"IMSC": ..., "MIMSC": ...}``; empty when the
            file has no ``[sensors]``.

        Raises
        ------
        DesignFileError
            If an estimator cannot be built for a design (e.g. every
            sensor sits at a node of an estimated mode); the message names
            the file, ``[estimator]`` and the method.
        """
        from ..loop.estimators import kalman_filter, modal_filter
        if self.sensors is None:
            return {}
        if controllers is None:
            controllers = self.design()
        spec = self.estimator
        out = {}
        for kind, c in controllers.items():
            try:
                if spec["kind"] == "kalman":
                    out[kind] = kalman_filter(
                        c, self.sensors, S0=self.S0,
                        process_noise=spec["process_noise"],
                        extra_modes=list(spec["extra_modes"]) or None)
                else:
                    out[kind] = modal_filter(c, self.sensors)
            except (ValueError, TypeError) as exc:
                raise DesignFileError(f"{self.path}: [estimator] the "
                                      f"{spec['kind']} estimator of the {kind} "
                                      f"design failed: {exc}") from exc
        return out


    def closed_loop_options(self) -> dict:
        """Keyword arguments of `closed_loop` for ``[implementation]``.

        Returns
        -------
        dict
            ``actuator`` (`first_order_actuator` of ``actuator_tau``),
            ``delay`` and ``pade_order``, ``sample_time`` and
            ``computation_delay``, ``force_limit``: only the options the
            file gives; empty without ``[implementation]``. Pass them with
            the design (and its estimator, if any):
            ``closed_loop(d.structure, c, estimator=..., **d.closed_loop_options())``.

        Examples
        --------
        >>> import modalctl
        >>> d = modalctl.load_design_file("MODEL.toml")        # doctest: +SKIP
        >>> sorted(d.closed_loop_options())                    # doctest: +SKIP
        ['actuator', 'delay', 'force_limit', 'pade_order']
        """
        return implementation_options(self.implementation)


def implementation_options(spec: dict | None) -> dict:
    """`closed_loop` keyword arguments of an implementation specification.

    `spec` is the dict of `DesignFile.implementation` (or of
    `load_implementation`); None gives ``{}``. Only the options it sets
    are returned: ``actuator`` (a `first_order_actuator`), ``delay`` with
    ``pade_order``, ``sample_time`` with ``computation_delay``,
    ``force_limit``.
    """
    from ..loop.actuators import first_order_actuator
    if not spec:
        return {}
    out: dict = {}
    tau = spec.get("actuator_tau")
    if tau is not None:
        out["actuator"] = first_order_actuator(
            tau if np.ndim(tau) == 0 else list(np.asarray(tau, dtype=float)))
    if spec.get("delay") is not None:
        out["delay"] = float(spec["delay"])
        out["pade_order"] = int(spec.get("pade_order", 5))
    if spec.get("sample_time") is not None:
        out["sample_time"] = float(spec["sample_time"])
        out["computation_delay"] = bool(spec.get("computation_delay", False))
    if spec.get("force_limit") is not None:
        fl = spec["force_limit"]
        out["force_limit"] = float(fl) if np.ndim(fl) == 0 else np.asarray(fl, float)
    return out


class _Reader:
    """Typed access to one table of the file, raising DesignFileError."""

    def __init__(self, path: Path, section: str, table: dict,
                 known: set | None = None):
        # `known`: the keys of a table of another file format (study files)
        self.path, self.section, self.table = path, section, table
        known = KNOWN_KEYS[section] if known is None else known
        unknown = sorted(set(table) - known)
        if unknown:
            where = "" if section else " at the top level"
            raise self.error(f"unknown key {unknown[0]!r}{where} (known keys: "
                             f"{', '.join(sorted(known))})",
                             key=None)

    def error(self, message: str, key: str | None) -> DesignFileError:
        prefix = f"[{self.section}] " if self.section else ""
        subject = f"{prefix}{key} " if key is not None else prefix
        return DesignFileError(f"{self.path}: {subject}{message}")

    def has(self, key: str) -> bool:
        return key in self.table

    def get(self, key: str, default: Any = None) -> Any:
        return self.table.get(key, default)

    def require(self, key: str, why: str = "") -> Any:
        if key not in self.table:
            raise self.error(f"is required{why}", key)
        return self.table[key]

    def string(self, key: str, choices=None, default: str | None = None) -> str | None:
        if key not in self.table:
            return default
        value = self.table[key]
        if not isinstance(value, str):
            raise self.error(f"must be a string, got {_show(value)}", key)
        if choices is not None and value.lower() not in choices:
            raise self.error(f"must be one of {', '.join(repr(c) for c in choices)}"
                             f", got {value!r}", key)
        return value.lower() if choices is not None else value

    def number(self, key: str, *, positive: bool = False, nonneg: bool = False,
               default: float | None = None, value: Any = None) -> float | None:
        if value is None:
            if key not in self.table:
                return default
            value = self.table[key]
        return self._checked(key, value, positive, nonneg)

    def _checked(self, key: str, value: Any, positive: bool, nonneg: bool,
                 entry: int | None = None) -> float:
        """`value` (entry `entry` of the list at `key`, if given) as a checked float."""
        where = "" if entry is None else f"entry {entry} "
        got = ", got " if entry is None else f": entry {entry} is "
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "a number" if entry is None else "a list of numbers"
            raise self.error(f"must be {kind}{got}{_show(value)}", key)
        x = float(value)
        if not math.isfinite(x):
            raise self.error(f"{where}must be finite, got {value}", key)
        if positive and not x > 0:
            raise self.error(f"must be > 0{got}{_num(value)}", key)
        if nonneg and x < 0:
            raise self.error(f"must be >= 0{got}{_num(value)}", key)
        return x

    def numbers(self, key: str, *, positive: bool = False, nonneg: bool = False,
                scalar_ok: bool = True) -> float | np.ndarray:
        """A number or a list of numbers, each checked."""
        value = self.table[key]
        if isinstance(value, list):
            if not value:
                raise self.error("must not be an empty list", key)
            return np.array([self._checked(key, v, positive, nonneg, i)
                             for i, v in enumerate(value)])
        if not scalar_ok:
            raise self.error(f"must be a list of numbers, got {_show(value)}", key)
        return self.number(key, positive=positive, nonneg=nonneg)

    def integers(self, key: str, *, high: int, what: str) -> list[int]:
        """A list (or single) of zero-based indices in 0..high."""
        value = self.table[key]
        items = value if isinstance(value, list) else [value]
        if not items:
            raise self.error("must not be an empty list", key)
        out = []
        for v in items:
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.error(f"must be {what} indices (integers from 0), got "
                                 f"{_show(v)}", key)
            if not 0 <= v <= high:
                raise self.error(f"must be {what} indices in 0..{high}, got {v}",
                                 key)
            out.append(v)
        if len(set(out)) != len(out):
            raise self.error(f"must not repeat a {what}: got {out}", key)
        return out

    def matrix(self, key: str, shape: tuple[int, int | None] | None = None,
               what: str = "") -> np.ndarray:
        """A matrix inline (list of rows) or from a .npy / .csv / .txt file."""
        value = self.table[key]
        if isinstance(value, str):
            arr = self._load_matrix(key, value)
        elif isinstance(value, list):
            try:
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise self.error("must be a list of rows of numbers of equal "
                                 "length, or a file name", key) from None
            if arr.ndim == 1 and shape is not None and shape[1] == 1:
                arr = arr[:, None]
        else:
            raise self.error(f"must be a file name (.npy, .csv, .txt) or a list "
                             f"of rows, got {_show(value)}", key)
        if arr.ndim != 2:
            raise self.error(f"must be a 2-D matrix, got {arr.ndim}-D with shape "
                             f"{arr.shape}", key)
        if max(arr.shape) > MAX_DOFS:
            raise self.error(f"is {arr.shape[0]} x {arr.shape[1]}; a design file "
                             f"may describe at most {MAX_DOFS} DOFs and "
                             f"actuators", key)
        if not np.all(np.isfinite(arr)):
            raise self.error("must contain only finite numbers", key)
        if shape is not None:
            rows, cols = shape
            if arr.shape[0] != rows or (cols is not None and arr.shape[1] != cols):
                want = f"be {rows} x {cols}" if cols is not None else f"have {rows} rows"
                raise self.error(f"must {want}{what}, got "
                                 f"{arr.shape[0]} x {arr.shape[1]}", key)
        return arr

    def _load_matrix(self, key: str, name: str) -> np.ndarray:
        # Relative names are relative to the design file, not to the
        # current directory. The file's contents never appear in a message:
        # the name could point at any readable file.
        file = Path(name)
        if not file.is_absolute():
            file = self.path.parent / file
        suffix = file.suffix.lower()
        if suffix not in MATRIX_SUFFIXES:
            raise self.error(f"file {name!r} must end in .npy, .csv or .txt", key)
        try:
            data = _read_regular(file)
        except FileNotFoundError:
            raise self.error(f"file {name!r} not found (looked for {file})",
                             key) from None
        except _NotRegular as exc:
            raise self.error(f"file {name!r} is {exc} (looked for {file})",
                             key) from None
        except OSError as exc:
            why = exc.strerror or type(exc).__name__
            raise self.error(f"file {name!r} cannot be read ({why})",
                             key) from None
        if suffix == ".npy":
            return self._npy(key, name, data)
        return self._text_matrix(key, name, data, "," if suffix == ".csv" else None)

    def _npy(self, key: str, name: str, data: bytes) -> np.ndarray:
        import io
        try:
            arr = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, OSError, EOFError, SyntaxError, TypeError):
            raise self.error(f"file {name!r} is not a valid .npy array file",
                             key) from None
        if arr.dtype.kind == "c":
            raise self.error(f"file {name!r} holds complex values; a matrix "
                             f"must be real", key)
        if arr.dtype.kind not in "fiu":
            raise self.error(f"file {name!r} holds {arr.dtype} values, not real "
                             f"numbers", key)
        return np.asarray(arr, dtype=float)

    def _text_matrix(self, key: str, name: str, data: bytes,
                     delim: str | None) -> np.ndarray:
        """Rows of numbers, one row per line; '#' starts a comment."""
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise self.error(f"file {name!r} is not UTF-8 text", key) from None
        rows = []
        for lineno, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            tokens = [t.strip() for t in line.split(delim)]
            row = []
            for col, token in enumerate(tokens):
                x = _real(token)
                if x is None:
                    what = "a complex number" if _COMPLEX.fullmatch(token) \
                        else "not a real number"
                    raise self.error(f"file {name!r} line {lineno}, column "
                                     f"{col}: {what}", key)
                row.append(x)
            if rows and len(row) != len(rows[0]):
                raise self.error(f"file {name!r} line {lineno} has {len(row)} "
                                 f"numbers, the first row {len(rows[0])}", key)
            rows.append(row)
        if not rows:
            raise self.error(f"file {name!r} holds no numbers", key)
        return np.array(rows, dtype=float)


# A token such as 1+2j, (1-2.5e3j) or 3j: named as complex, never echoed.
_COMPLEX = re.compile(r"\(?[-+]?[0-9.eE+-]*[-+]?[0-9.eE]*[jJ]\)?")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _real(token: str) -> float | None:
    """The value of a decimal number token, or None."""
    if not _NUMBER.fullmatch(token):
        return None
    return float(token)


class _NotRegular(OSError):
    """A path that names a directory, FIFO, device or socket."""


def _read_regular(file: Path, limit: int | None = None) -> bytes:
    """The bytes of a regular file of at most `limit` bytes (opened and
    checked by `modalctl._core.files.open_regular`: a FIFO does not block,
    a device such as /dev/zero is refused)."""
    limit = MAX_FILE_BYTES if limit is None else limit
    try:
        fd, st = open_regular(file)
    except NotRegularFileError as exc:
        raise _NotRegular("a directory, not a file" if exc.kind == "a directory"
                          else "not a regular file") from None
    try:
        if st.st_size > limit:
            raise _NotRegular(f"{st.st_size} bytes, more than the "
                              f"{_bytes(limit)} a design file or matrix file "
                              f"may have")
        data = read_capped(fd, limit)
    finally:
        os.close(fd)
    if len(data) > limit:  # grew while being read
        raise _NotRegular(f"more than the {_bytes(limit)} a design file or "
                          f"matrix file may have")
    return data


def _bytes(n: int) -> str:
    return f"{n // 2 ** 20} MiB" if n % 2 ** 20 == 0 else f"{n} bytes"


def _show(value: Any) -> str:
    kind = {bool: "a boolean", str: "a string", list: "a list", dict: "a table",
            int: "an integer", float: "a number"}.get(type(value), type(value).__name__)
    text = repr(value)
    return f"{kind} {text if len(text) < 40 else text[:37] + '...'}"


def _num(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _table(path: Path, data: dict, name: str, required: bool) -> _Reader:
    if name not in data:
        if required:
            raise DesignFileError(f"{path}: [{name}] table is required")
        return _Reader(path, name, {})
    value = data[name]
    if not isinstance(value, dict):
        raise DesignFileError(f"{path}: {name} must be a table [{name}], "
                              f"got {_show(value)}")
    return _Reader(path, name, value)


def load_design_file(path: str | os.PathLike) -> DesignFile:
    """Read and check a design file (format: ``docs/design-file.md``).

    Parameters
    ----------
    path : str or path-like
        The TOML file (UTF-8, a leading byte-order mark is ignored): a
        regular file of at most `MAX_FILE_BYTES`. Matrix files it names are
        found relative to its folder, and must be regular files of at most
        that size too.

    Returns
    -------
    DesignFile
        The structure (SI units) and design inputs; ``.design()`` computes
        the controllers.

    Raises
    ------
    DesignFileError
        (a ValueError) if the file is missing, not a regular file, too
        large, not valid TOML, of an unknown format_version, a version-1
        file that lists indices (counted from 1; the message says how to
        convert it), has an unknown key, a missing or ill-typed value,
        describes more than `MAX_DOFS` DOFs or an invalid structure, asks
        for an analysis of more than `MAX_EVALUATION_MODES` modes
        (``[evaluation] modes``, or controlled modes it cannot cover), or
        names a matrix file that is missing, not regular, too large, complex
        or not numbers. The message names the file (the path as given), the
        table and the key, and never quotes a matrix file's contents.

    See Also
    --------
    DesignFile : the result.
    design_report : a report from the file.

    Examples
    --------
    >>> from pathlib import Path
    >>> import modalctl
    >>> f = Path(modalctl.__file__).parents[1] / "docs" / "six_story.toml"
    >>> d = modalctl.load_design_file(f)                  # doctest: +SKIP
    >>> d.structure.n, d.methods                          # doctest: +SKIP
    (6, ('IMSC', 'MIMSC'))
    """
    path, data = _read_toml(path)
    top = _Reader(path, "", data)
    version = _format_version(top)
    if version == 1:
        _refuse_v1_indices(path, data)
    name = top.string("name", default=path.stem)
    description = top.string("description", default="")

    structure = _structure(path, data)
    n = structure.n

    des = _table(path, data, "design", required=True)
    method = des.string("method", choices=tuple(METHODS), default="both")
    methods = METHODS[method]
    modes = _modes(des, n)
    normalization = des.string("normalization", choices=("unit", "mass", "max"),
                               default="unit")
    solver = des.string("solver", choices=("closed-form", "lqr"),
                        default="closed-form")
    imsc_opts: dict = {}
    mimsc_opts: dict = {}
    if "IMSC" in methods:
        why = f" for method {method!r} (IMSC weights)"
        des.require("Q", why)
        des.require("R", why)
        imsc_opts["Q"] = _imsc_Q(des, len(modes))
        imsc_opts["R"] = des.numbers("R", positive=True)
        imsc_opts["allocation"] = des.string("allocation", choices=("pinv", "mass"),
                                             default="pinv")
    elif des.has("Q") or des.has("R") or des.has("allocation"):
        raise des.error(f"IMSC weights Q, R and allocation are not used by "
                        f"method {method!r}; remove them or use method 'both'",
                        key=None)
    if "MIMSC" in methods:
        why = f" for method {method!r} (MIMSC weights)"
        for key in ("Q1", "Q2", "R1"):
            des.require(key, why)
        mimsc_opts["Q1"] = des.numbers("Q1", nonneg=True)
        mimsc_opts["Q2"] = des.numbers("Q2", nonneg=True)
        mimsc_opts["R1"] = des.number("R1", positive=True)
    elif des.has("Q1") or des.has("Q2") or des.has("R1"):
        raise des.error(f"MIMSC weights Q1, Q2, R1 are not used by method "
                        f"{method!r}; remove them or use method 'both'", key=None)
    for key, opts in (("Q1", mimsc_opts), ("Q2", mimsc_opts), ("R", imsc_opts)):
        val = opts.get(key)
        if isinstance(val, np.ndarray) and val.size != len(modes):
            raise des.error(f"must be one number or one per controlled mode "
                            f"({len(modes)}), got {val.size}", key)

    ana = _table(path, data, "analysis", required=False)
    S0 = ana.number("S0", positive=True, default=0.0159)
    f_max = ana.number("f_max", positive=True, default=10.0)
    evaluation = _evaluation_modes(_table(path, data, "evaluation", required=False),
                                   n, modes)
    sens, spec = _sensors_and_estimator(path, data, structure, modes)
    impl = _implementation(path, data, structure)
    return DesignFile(path, name, description, structure, methods, tuple(modes),
                      normalization, imsc_opts, mimsc_opts, solver, S0, f_max,
                      evaluation, sens, spec, impl)


def _read_toml(path, what: str = "design file") -> tuple[Path, dict]:
    """(path as a Path, the parsed TOML) of a design file (or the `what` of
    another TOML format, for the messages), or DesignFileError."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    path = Path(path)
    try:
        raw = _read_regular(path)
    except FileNotFoundError:
        raise DesignFileError(f"{path}: {what} not found") from None
    except _NotRegular as exc:
        raise DesignFileError(f"{path}: not a {what}: {exc}") from None
    except OSError as exc:
        raise DesignFileError(f"{path}: cannot be read "
                              f"({exc.strerror or type(exc).__name__})") from None
    try:
        # utf-8-sig: a byte-order mark, as some editors write, is dropped
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise DesignFileError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise DesignFileError(f"{path}: not valid TOML (not UTF-8 text): "
                              f"{exc.reason} at byte {exc.start}") from None
    except RecursionError:
        raise DesignFileError(f"{path}: not valid TOML: nested too deeply") \
            from None
    return path, data


def _format_version(top: _Reader) -> int:
    if not top.has("format_version"):
        return 1
    value = top.get("format_version")
    if isinstance(value, bool) or not isinstance(value, int) \
            or value not in (1, FORMAT_VERSION):
        raise top.error(f"must be 1 or {FORMAT_VERSION} (this modalctl reads "
                        f"versions 1 and {FORMAT_VERSION}), got {_show(value)}",
                        "format_version")
    return value


# Keys that hold indices of modes, floors or stories: (table, key, what).
_INDEX_KEYS = (("design", "modes", "mode"), ("damping", "modes", "mode"),
               ("actuators", "locations", "floor or story"))


def _refuse_v1_indices(path: Path, data: dict) -> None:
    """Version 1 numbered from 1: refuse the index lists it holds, unread.

    A version-1 file without index lists means the same in both versions
    and is read (a count ``modes = 2`` is a count in both). Sensors and
    estimators came after version 1: a file with them must say version 2.
    """
    for table in ("sensors", "estimator"):
        if table in data:
            raise DesignFileError(
                f"{path}: [{table}] needs format_version = 2 (zero-based "
                f"indices) at the top of the file; a file without "
                f"format_version is read as version 1, which counted from 1")
    for table, key, what in _INDEX_KEYS:
        value = data.get(table)
        value = value.get(key) if isinstance(value, dict) else None
        if isinstance(value, list) or (table == "actuators" and value is not None):
            raise DesignFileError(
                f"{path}: [{table}] {key} lists {what} numbers of a version-1 "
                f"design file, which counted from 1; indices now count from 0 "
                f"(mode 0 is the fundamental mode, floor 0 the bottom floor). "
                f"To convert the file, subtract 1 from each index in "
                f"[design] modes, [damping] modes and [actuators] locations "
                f"and add format_version = 2 at the top of the file")


def _sensors_and_estimator(path: Path, data: dict, structure: Structure,
                           modes: list[int]) -> tuple[Sensors | None, dict | None]:
    """``[sensors]`` and ``[estimator]``: the Sensors and the estimator spec."""
    se = _table(path, data, "sensors", required=False)
    es = _table(path, data, "estimator", required=False)
    if "sensors" not in data:
        if "estimator" in data:
            raise es.error("needs a [sensors] table (the channels it "
                           "estimates from)", key=None)
        return None, None
    kind = es.string("kind", choices=ESTIMATOR_KINDS, default="kalman")
    channels = _channels(se, structure)
    noise = _sensor_noise(se, len(channels))
    if kind == "kalman":
        zero = np.flatnonzero(np.atleast_1d(noise) <= 0)
        if zero.size:
            k = int(zero[0]) if np.ndim(noise) else 0
            key = "noise" if se.has("noise") else "noise_asd"
            raise se.error(f"must be > 0 for a Kalman filter ([estimator] kind "
                           f"'kalman'): the measurement noise covariance must be "
                           f"positive definite, got 0 for sensor {k} "
                           f"({channels[k]})", key)
    sens = make_sensors(structure, channels, noise)
    spec = {"kind": kind, "process_noise": None, "extra_modes": ()}
    if kind == "modal-filter":
        extra = sorted(set(es.table) & {"process_noise", "extra_modes"})
        if extra:
            raise es.error("is not used by kind 'modal-filter' (a static "
                           "filter of the controlled modes)", extra[0])
        _modal_filter_sensors(se, sens, len(modes))
        return sens, spec
    if es.has("extra_modes"):
        extra = es.integers("extra_modes", high=structure.n - 1, what="mode")
        both = sorted(set(extra) & set(modes))
        if both:
            raise es.error(f"must list uncontrolled modes; mode {both[0]} is "
                           f"controlled already ([design] modes {modes})",
                           "extra_modes")
        spec["extra_modes"] = tuple(extra)
    k = len(modes) + len(spec["extra_modes"])
    if k > MAX_ESTIMATED_MODES:
        raise es.error(f"a Kalman filter of a design file estimates at most "
                       f"{MAX_ESTIMATED_MODES} modes (controlled plus "
                       f"extra_modes), got {k}", key=None)
    if es.has("process_noise"):
        pn = es.numbers("process_noise", nonneg=True)
        if isinstance(pn, np.ndarray) and pn.size != k:
            raise es.error(f"must be one number or one per estimated mode ({k}: "
                           f"the controlled modes, then extra_modes), got "
                           f"{pn.size}", "process_noise")
        spec["process_noise"] = pn
    return sens, spec


def _implementation(path: Path, data: dict, structure: Structure) -> dict | None:
    """``[implementation]``: actuator lag, delay, sampling, force limits."""
    im = _table(path, data, "implementation", required=False)
    if "implementation" not in data:
        return None
    n, m = structure.n, structure.m
    if n > MAX_IMPLEMENTATION_DOFS:
        raise im.error(f"is available up to {MAX_IMPLEMENTATION_DOFS} DOFs (the "
                       f"loop with implementation effects is dense), this model "
                       f"has {n}", key=None)
    spec: dict = {"actuator_tau": None, "delay": None, "pade_order": 5,
                  "sample_time": None, "computation_delay": False,
                  "force_limit": None}

    def per_actuator(key: str):
        value = im.numbers(key, positive=True)
        if isinstance(value, np.ndarray) and value.size != m:
            raise im.error(f"must be one number or one per actuator ({m}), got "
                           f"{value.size}", key)
        return value

    def time(key: str, value):
        top = float(np.max(value))
        if top > MAX_IMPLEMENTATION_TIME:
            raise im.error(f"must be at most {MAX_IMPLEMENTATION_TIME:g} s (a time "
                           f"in s, not ms), got {_num(top)}", key)
        return value

    if im.has("actuator_tau"):
        spec["actuator_tau"] = time("actuator_tau", per_actuator("actuator_tau"))
    if im.has("delay"):
        spec["delay"] = time("delay", im.number("delay", nonneg=True))
    if im.has("sample_time"):
        spec["sample_time"] = time("sample_time",
                                   im.number("sample_time", positive=True))
    _implementation_flags(im, spec)
    if im.has("force_limit"):
        spec["force_limit"] = per_actuator("force_limit")
    return spec


def _implementation_flags(im: _Reader, spec: dict) -> None:
    """``pade_order`` and ``computation_delay``, each needing its option."""
    if im.has("pade_order"):
        order = im.get("pade_order")
        if isinstance(order, bool) or not isinstance(order, int) \
                or not 1 <= order <= 10:
            raise im.error(f"must be an integer in 1..10, got {_show(order)}",
                           "pade_order")
        if spec["delay"] is None:
            raise im.error("needs delay (the order of the delay's Pade "
                           "approximation)", "pade_order")
        spec["pade_order"] = order
    if im.has("computation_delay"):
        cd = im.get("computation_delay")
        if not isinstance(cd, bool):
            raise im.error(f"must be true or false, got {_show(cd)}",
                           "computation_delay")
        if spec["sample_time"] is None:
            raise im.error("needs sample_time (one sample of computation delay "
                           "of a sampled controller)", "computation_delay")
        spec["computation_delay"] = cd


def _channels(se: _Reader, structure: Structure) -> list[str]:
    """``[sensors] channels``: plant output names, each checked."""
    value = se.require("channels")
    if not isinstance(value, list) or not value:
        raise se.error(f"must be a non-empty list of plant outputs such as "
                       f"\"a[2]\", got {_show(value)}", "channels")
    if len(value) > MAX_SENSORS:
        raise se.error(f"lists {len(value)} sensors; a design file may have at "
                       f"most {MAX_SENSORS}", "channels")
    for i, c in enumerate(value):
        if not isinstance(c, str):
            raise se.error(f"entry {i} must be a plant output name such as "
                           f"\"a[2]\", got {_show(c)}", "channels")
        try:
            make_sensors(structure, [c], 0.0)
        except ValueError as exc:
            raise se.error(f"entry {i}: {exc}", "channels") from None
    return list(value)


def _sensor_noise(se: _Reader, p: int) -> float | np.ndarray:
    """``noise`` (two-sided PSD per rad/s) or ``noise_asd`` (datasheet)."""
    if se.has("noise") and se.has("noise_asd"):
        raise se.error("give either noise (two-sided PSD per rad/s) or "
                       "noise_asd (datasheet density per sqrt(Hz)), not both",
                       key=None)
    if not (se.has("noise") or se.has("noise_asd")):
        raise se.error("noise (two-sided PSD per rad/s) or noise_asd (one-sided "
                       "datasheet density per sqrt(Hz)) is required", key=None)
    key = "noise" if se.has("noise") else "noise_asd"
    value = se.numbers(key, nonneg=True)
    if isinstance(value, np.ndarray) and value.size != p:
        raise se.error(f"must be one number or one per sensor ({p}), got "
                       f"{value.size}", key)
    if key == "noise_asd":
        value = psd_from_datasheet(value, density="asd")
    return value


def _modal_filter_sensors(se: _Reader, sens: Sensors, R: int) -> None:
    """What `modal_filter` needs of the sensors, checked up front."""
    acc = [c for c, g in zip(sens.channels, sens.groups) if g == "a"]
    if acc:
        raise se.error(f"must be displacement, drift and velocity sensors for "
                       f"[estimator] kind 'modal-filter', got accelerometer "
                       f"{acc[0]!r}; use kind 'kalman' for accelerometers",
                       "channels")
    for groups, what in ((("z", "drift"), "displacement (or drift)"),
                         (("v",), "velocity")):
        count = sum(g in groups for g in sens.groups)
        if count < R:
            raise se.error(f"must hold at least {R} {what} sensor"
                           f"{'s' if R > 1 else ''} for a modal filter of {R} "
                           f"controlled mode{'s' if R > 1 else ''} ([estimator] "
                           f"kind 'modal-filter'), got {count}", "channels")


def _modes(des: _Reader, n: int) -> list[int]:
    if not des.has("modes"):
        return [0]
    value = des.get("modes")
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= n:
            raise des.error(f"as a count must be in 1..{n}, got {value}", "modes")
        return list(range(value))
    if not isinstance(value, list):
        raise des.error(f"must be a count or a list of mode indices (from 0), "
                        f"got {_show(value)}", "modes")
    return des.integers("modes", high=n - 1, what="mode")


def _fewest_evaluation_modes(n: int, modes) -> int:
    """Every controlled mode, and an uncontrolled one unless none lies above them."""
    top = max(modes) + 1
    return top if top == n or len(modes) < top else top + 1


def _default_evaluation_modes(n: int, modes) -> int:
    if n <= DEFAULT_EVALUATION_MODES:
        return n
    return max(DEFAULT_EVALUATION_MODES, _fewest_evaluation_modes(n, modes))


def _evaluation_modes(ev: _Reader, n: int, modes) -> int:
    """``[evaluation] modes``: the modes the analysis covers, bounded."""
    low = _fewest_evaluation_modes(n, modes)
    high = min(n, MAX_EVALUATION_MODES)
    if low > high:
        # only on a model of more than MAX_EVALUATION_MODES DOFs
        raise DesignFileError(
            f"{ev.path}: [design] modes: the analysis covers at most "
            f"{MAX_EVALUATION_MODES} modes, so on this {n}-DOF model every "
            f"controlled mode and an uncontrolled one must lie among modes "
            f"0..{MAX_EVALUATION_MODES - 1}, got controlled modes up to "
            f"{max(modes)} (needing {low})")
    if not ev.has("modes"):
        return _default_evaluation_modes(n, modes)
    value = ev.get("modes")
    if isinstance(value, bool) or not isinstance(value, int):
        raise ev.error(f"must be an integer (a number of modes), got {_show(value)}",
                       "modes")
    if not low <= value <= high:
        why = (f"at most {MAX_EVALUATION_MODES}, the largest analysis a design file "
               f"may ask for" if value > MAX_EVALUATION_MODES and n > MAX_EVALUATION_MODES
               else f"at most the {n} modes of the model" if value > n
               else "at least every controlled mode and an uncontrolled one")
        raise ev.error(f"must be in {low}..{high} ({why}), got {value}", "modes")
    return value


def _imsc_Q(des: _Reader, R: int) -> np.ndarray:
    value = des.get("Q")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.dtype == object or isinstance(value, (bool, str)):
        raise des.error(f"must be a pair [Q_q, Q_dq], a 2x2 matrix, or one of "
                        f"those per controlled mode, got {_show(value)}", "Q")
    if arr.shape not in ((2,), (2, 2), (R, 2), (R, 2, 2)):
        raise des.error(f"must be a pair [Q_q, Q_dq], a 2x2 matrix, or one per "
                        f"controlled mode ({R}), got shape {arr.shape}", "Q")
    if not np.all(np.isfinite(arr)):
        raise des.error("must contain only finite numbers", "Q")
    if arr.ndim == 1 and np.any(arr < 0):
        raise des.error(f"entries must be >= 0 (weights), got {arr.tolist()}", "Q")
    return arr


def _check_structure_keys(st: _Reader) -> None:
    """Masses as M or masses, stiffnesses as K or stiffnesses: one of each."""
    if st.has("M") and st.has("masses"):
        raise st.error("give either masses or M, not both", key=None)
    if st.has("K") and st.has("stiffnesses"):
        raise st.error("give either stiffnesses or K, not both", key=None)
    if not (st.has("M") or st.has("masses")):
        raise st.error("masses (or a mass matrix M) is required", key=None)
    if not (st.has("K") or st.has("stiffnesses")):
        raise st.error("stiffnesses (or a stiffness matrix K) is required", key=None)


def _floors(st: _Reader) -> int | None:
    """The optional floor count of [structure], or None."""
    if not st.has("floors"):
        return None
    floors = st.get("floors")
    if isinstance(floors, bool) or not isinstance(floors, int) or floors < 1:
        raise st.error(f"must be a positive integer, got {_show(floors)}",
                       "floors")
    if floors > MAX_DOFS:
        raise st.error(f"must be at most {MAX_DOFS} (the largest model a "
                       f"design file may describe), got {floors}", "floors")
    return floors


def _structure(path: Path, data: dict) -> Structure:
    st = _table(path, data, "structure", required=True)
    _check_structure_keys(st)
    n = _floors(st)
    M = K = None
    masses = stiffnesses = None
    if st.has("M"):
        M = st.matrix("M")
        if M.shape[0] != M.shape[1]:
            raise st.error(f"must be square, got {M.shape[0]} x {M.shape[1]}", "M")
        n = _agree(st, n, M.shape[0], "M")
    else:
        masses = st.numbers("masses", positive=True)
        if isinstance(masses, np.ndarray):
            n = _agree(st, n, masses.size, "masses")
    if st.has("K"):
        K = st.matrix("K", (n, n) if n is not None else None,
                      " to match the masses" if n is not None else "")
        if K.shape[0] != K.shape[1]:
            raise st.error(f"must be square, got {K.shape[0]} x {K.shape[1]}", "K")
        n = K.shape[0]
    else:
        stiffnesses = st.numbers("stiffnesses", positive=True)
        if isinstance(stiffnesses, np.ndarray):
            n = _agree(st, n, stiffnesses.size, "stiffnesses")
    if n is None:
        raise st.error("floors is required when masses and stiffnesses are "
                       "single numbers", key=None)
    # Large shear buildings are built sparse: a dense 1e3 x 1e3 pair is
    # already 16 MB, and their modes come from the tridiagonal solver.
    sparse = n > SPARSE_ABOVE
    if M is None:
        diag = np.broadcast_to(masses, (n,)).astype(float)
        M = sps.diags(diag, format="csr") if sparse else np.diag(diag)
    if K is None:
        k = np.broadcast_to(stiffnesses, (n,)).astype(float)
        with np.errstate(over="ignore"):
            overflow = not np.all(np.isfinite(k[:-1] + k[1:]))
        if overflow:
            raise st.error(f"are too large: adjacent stories add up to more "
                           f"than the largest float ({np.finfo(float).max:.4g} "
                           f"N/m); give them in N/m", "stiffnesses")
        K = shear_building(1.0, k, sparse=sparse).K
        K = K.tocsr() if sparse else np.asarray(K)
    r = None
    if st.has("r"):
        r = st.numbers("r", scalar_ok=False)
        if r.size != n:
            raise st.error(f"must have {n} entries (one per DOF), got {r.size}", "r")

    damping, C = _damping(path, data, n)
    D, act_names = _actuators(path, data, n)
    try:
        return Structure(M, K, C=C, damping=damping, D=D, r=r,
                         dof_names=[f"floor {i}" for i in range(n)],
                         actuator_names=act_names,
                         name=str(data.get("name", path.stem)))
    except (ValueError, TypeError) as exc:
        raise DesignFileError(f"{path}: [structure] invalid structure: "
                              f"{exc}") from None


def _agree(st: _Reader, n: int | None, size: int, key: str) -> int:
    if n is not None and size != n:
        raise st.error(f"has {size} entries but the structure has {n} floors",
                       key)
    if size > MAX_DOFS:
        raise st.error(f"has {size} entries; a design file may describe at "
                       f"most {MAX_DOFS} floors", key)
    return size


def _damping(path: Path, data: dict, n: int):
    dm = _table(path, data, "damping", required=False)
    if not dm.table:
        return None, None
    kind = dm.string("type", choices=("modal", "rayleigh", "matrix", "none"),
                     default="modal" if dm.has("ratios") else None)
    if kind is None:
        raise dm.error("is required (modal, rayleigh, matrix or none)", "type")
    allowed = {"modal": {"type", "ratios"},
               "rayleigh": {"type", "ratios", "modes", "a0", "a1"},
               "matrix": {"type", "C"}, "none": {"type"}}[kind]
    extra = sorted(set(dm.table) - allowed)
    if extra:
        raise dm.error(f"is not used by damping type {kind!r}", extra[0])
    if kind == "none":
        return None, None
    if kind == "matrix":
        dm.require("C", " for damping type 'matrix'")
        return None, dm.matrix("C", (n, n), " to match the structure")
    if kind == "modal":
        return _damping_modal(dm, n), None
    return _damping_rayleigh(dm, n), None


def _damping_modal(dm: _Reader, n: int):
    """[damping] type 'modal': one ratio, or one per mode."""
    dm.require("ratios", " for damping type 'modal'")
    ratios = dm.numbers("ratios", nonneg=True)
    arr = np.atleast_1d(ratios)
    if np.any(arr >= 1):
        raise dm.error(f"must be damping ratios in [0, 1) (1 % = 0.01), got "
                       f"{arr.max():g}", "ratios")
    if arr.size not in (1, n):
        raise dm.error(f"must be one ratio or one per mode ({n}), got "
                       f"{arr.size}", "ratios")
    return modal_damping(ratios)


def _damping_rayleigh(dm: _Reader, n: int):
    """[damping] type 'rayleigh': ratios at two modes, or a0 and a1."""
    if dm.has("ratios"):
        if dm.has("a0") or dm.has("a1"):
            raise dm.error("give either ratios (and modes) or a0 and a1, not "
                           "both", key=None)
        ratios = np.atleast_1d(dm.numbers("ratios", nonneg=True))
        if ratios.size not in (1, 2):
            raise dm.error(f"must be one ratio or two (at the two modes), got "
                           f"{ratios.size}", "ratios")
        if np.any(ratios >= 1):
            raise dm.error(f"must be damping ratios in [0, 1) (1 % = 0.01), got "
                           f"{ratios.max():g}", "ratios")
        modes = [0, 1]
        if dm.has("modes"):
            modes = dm.integers("modes", high=n - 1, what="mode")
            if len(modes) != 2:
                raise dm.error(f"must name two modes, got {modes}", "modes")
        elif n < 2:
            raise dm.error("Rayleigh damping from ratios needs two modes; give "
                           "a0 and a1 for a one-DOF structure", key=None)
        return rayleigh_damping(ratios.tolist(), tuple(modes))
    if not (dm.has("a0") or dm.has("a1")):
        raise dm.error("needs ratios (with modes) or coefficients a0 (1/s) and "
                       "a1 (s) for damping type 'rayleigh'", key=None)
    a0 = dm.number("a0", nonneg=True, default=0.0)
    a1 = dm.number("a1", nonneg=True, default=0.0)
    return rayleigh_damping(a0=a0, a1=a1)


def _actuators(path: Path, data: dict, n: int):
    ac = _table(path, data, "actuators", required=False)
    layout = ac.string("layout", choices=("floors", "interstory", "matrix"),
                       default="matrix" if ac.has("D") else "floors")
    if layout == "matrix":
        if ac.has("locations"):
            raise ac.error("is not used with layout 'matrix' (give D)", "locations")
        ac.require("D", " for layout 'matrix'")
        D = ac.matrix("D", (n, None), " (one per DOF)")
    else:
        if ac.has("D"):
            raise ac.error(f"is not used with layout {layout!r}", "D")
        what = "floor" if layout == "floors" else "story"
        locs = None
        if ac.has("locations"):
            locs = ac.integers("locations", high=n - 1, what=what)
        D = floor_actuators(n, locs) if layout == "floors" \
            else interstory_actuators(n, locs)
    names = None
    if ac.has("names"):
        value = ac.get("names")
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise ac.error(f"must be a list of strings, got {_show(value)}", "names")
        if len(value) != D.shape[1]:
            raise ac.error(f"must have one name per actuator ({D.shape[1]}), got "
                           f"{len(value)}", "names")
        names = value
    return D, names


def _no_stationary_variance(controller: ModalController) -> str | None:
    """Why white-noise variances of a design cannot be computed, or None.

    An uncontrolled mode without damping (xi omega = 0: an undamped
    structure, or a rigid-body mode) is left marginally stable by modal
    control, so its response to stationary white noise grows without bound
    and no stationary variance (spillover report, Lyapunov check) exists.
    """
    mm = controller.modal_model
    free = [j for j in range(mm.n_modes) if j not in set(controller.modes)
            and not mm.xi[j] * mm.omega[j] > 0]
    if not free:
        return None
    listed = ", ".join(str(j) for j in free[:5]) + (", ..." if len(free) > 5 else "")
    return (f"uncontrolled mode{'s' if len(free) > 1 else ''} {listed} "
            f"{'have' if len(free) > 1 else 'has'} no damping: the {controller.kind} "
            f"closed loop is only marginally stable, its response to white noise "
            f"never becomes stationary, so the variances (and the spillover they "
            f"would show) cannot be computed; give the structure damping "
            f"([damping] in the design file)")


@dataclass(frozen=True, eq=False)
class OutputFeedbackCheck:
    """The output-feedback verdict of one design (`output_feedback_check`).

    Attributes
    ----------
    kind : str
        The design, ``"IMSC"`` or ``"MIMSC"``.
    estimator : KalmanFilter or ModalFilter
    loop : str
        Which loop was checked: the full structure (dense, exact) or its
        first N modes.
    n_states : int
        States of that loop.
    poles : ndarray
        Its poles (rad/s).
    unstable_pole : complex or None
        The pole of largest real part if it is >= 0, else None (stable).
    observation_spillover : float
        ||L C_u||_2 of a Kalman filter (what the modes it does not estimate
        put into the estimate's derivative, 1/s and 1/s^2 mixed) or
        ||F C_u||_2 of a modal filter (dimensionless).
    """

    kind: str
    estimator: Any
    loop: str
    n_states: int
    poles: np.ndarray = field(repr=False)
    unstable_pole: complex | None
    observation_spillover: float

    @property
    def stable(self) -> bool:
        """True if every pole of the checked loop has a negative real part."""
        return self.unstable_pole is None

    def __str__(self) -> str:
        est = self.estimator
        sens = est.sensors
        lines = [f"output feedback ({self.kind} with a {est.kind} of modes "
                 f"{list(est.modes)} from {sens.p} sensors "
                 f"{', '.join(sens.channels)}):"]
        if est.n_states:
            wn = np.abs(est.error_poles)
            zeta = -est.error_poles.real / np.where(wn > 0, wn, 1.0)
            keep = [i for i in np.argsort(wn, kind="stable")
                    if est.error_poles[i].imag >= 0]
            lines.append("  estimator error poles: " + ", ".join(
                f"{est.error_poles[i]:.4g} ({wn[i]:.4g} rad/s, "
                f"{100 * zeta[i]:.2f} %)" for i in keep))
            lines.append(f"  observation spillover ||L C_u|| = "
                         f"{self.observation_spillover:.4g} (Kalman gain times "
                         f"what the modes not estimated put into the sensors)")
        else:
            lines.append(f"  estimator: static (no error poles), condition "
                         f"number {est.condition_number:.4g}")
            lines.append(f"  observation spillover ||F C_u|| = "
                         f"{self.observation_spillover:.4g} (estimated controlled "
                         f"coordinates per unit of the uncontrolled ones)")
        worst = self.poles[np.argmax(self.poles.real)] if self.poles.size else None
        if self.unstable_pole is not None:
            lines.append(f"  closed loop on {self.loop} ({self.n_states} states): "
                         f"UNSTABLE, pole at {self.unstable_pole:.4g} rad/s "
                         f"(control and observation spillover)")
        else:
            margin = "" if worst is None else \
                f", largest real part {worst.real:.4g} 1/s"
            lines.append(f"  closed loop on {self.loop} ({self.n_states} states): "
                         f"stable{margin}")
        return "\n".join(lines)


def output_feedback_check(structure: Structure, controller: ModalController,
                          estimator, n_modes: int | None = None) -> OutputFeedbackCheck:
    """Stability and observation spillover of a design with its estimator.

    With ``n_modes`` None (or the structure's n) the loop checked is
    ``closed_loop(structure, controller, estimator=..., method="direct")``:
    the full structure, exact. With fewer modes (large models, the
    ``[evaluation] modes`` of the file) the loop is the first `n_modes`
    modes of the controller's modal model with the compensator: the
    truncated modes and any modal damping coupling are neglected, which
    the verdict's `loop` says.
    """
    from ..loop.closed_loop import closed_loop
    from ..loop.compensator import compensator_matrices
    from ..loop.estimators import KalmanFilter, design_model
    mm = controller.modal_model
    n = structure.n
    if n_modes is None or n_modes >= n or n_modes >= mm.n_modes:
        cl = closed_loop(structure, controller, estimator=estimator, method="direct")
        A = np.asarray(cl.A)
        loop = f"the full {n}-DOF structure"
    else:
        dm = design_model(controller, list(range(n_modes)), estimator.sensors)
        Ac, Bc, Cc, Dc = compensator_matrices(controller, estimator)
        Ap, Bp, Cy, Dy = dm["A"], dm["B"], dm["C"], dm["D"]
        # u = Kx x + Kc xc solves u = Cc xc + Dc (Cy x + Dy u); with
        # (I - Dc Dy)^-1 Dc = Dc (I - Dy Dc)^-1 the solve is p x p, not m x m
        W = np.linalg.solve(np.eye(Dy.shape[0]) - Dy @ Dc, np.hstack([Cy, Dy @ Cc]))
        Kx = Dc @ W[:, :Cy.shape[1]]
        Kc = Cc + Dc @ W[:, Cy.shape[1]:]
        A = np.block([[Ap + Bp @ Kx, Bp @ Kc],
                      [Bc @ (Cy + Dy @ Kx), Ac + Bc @ Dy @ Kc]])
        loop = (f"the first {n_modes} of {n} modes (modal model; the other modes "
                f"and modal damping coupling neglected)")
    poles = np.linalg.eigvals(A) if A.size else np.zeros(0, complex)
    worst = poles[np.argmax(poles.real)] if poles.size else None
    unstable = complex(worst) if worst is not None and worst.real >= 0 else None
    if isinstance(estimator, KalmanFilter):
        O = estimator.observation_spillover
        spill = float(np.linalg.norm(O, 2)) if O.size else 0.0
    else:
        spill = estimator.observation_spillover_norm
    return OutputFeedbackCheck(controller.kind, estimator, loop, A.shape[0], poles,
                               unstable, spill)


def _describe_implementation(spec: dict) -> str:
    """The implementation effects of a specification, in words with units."""
    def show(value) -> str:
        v = np.atleast_1d(np.asarray(value, dtype=float))
        return f"{v[0]:g}" if v.size == 1 else "[" + ", ".join(f"{x:g}" for x in v) + "]"
    parts = []
    if spec.get("actuator_tau") is not None:
        parts.append(f"first-order actuators tau = {show(spec['actuator_tau'])} s")
    if spec.get("delay") is not None:
        parts.append(f"delay {show(spec['delay'])} s")
    if spec.get("sample_time") is not None:
        parts.append(f"sampled every {show(spec['sample_time'])} s"
                     + (" with one sample of computation delay"
                        if spec.get("computation_delay") else ""))
    if spec.get("force_limit") is not None:
        parts.append(f"force limits {show(spec['force_limit'])} N")
    return ", ".join(parts) or "none (an ideal loop)"


@dataclass(frozen=True, eq=False)
class ImplementationCheck:
    """The stability of one design with its implementation effects.

    Made by `implementation_check`; its ``str`` is what ``modalctl design``
    prints.

    Attributes
    ----------
    kind : str
        The design, ``"IMSC"`` or ``"MIMSC"``.
    effects : str
        The ``[implementation]`` effects in words.
    estimator_kind : str or None
        The estimator in the loop (``"Kalman filter"``, ``"modal filter"``)
        or None (full-state feedback).
    loop : ClosedLoop
        ``closed_loop(structure, controller, estimator=..., **options)``.
    poles : ndarray
        Its poles (rad/s; of the Pade approximation of a delay, of the
        unsaturated loop with force limits, s = ln(z) / h when sampled).
    unstable_pole : complex or None
        ``loop.unstable_pole()``: None when the loop is stable.
    """

    kind: str
    effects: str
    estimator_kind: str | None
    loop: Any = field(repr=False)
    poles: np.ndarray = field(repr=False)
    unstable_pole: complex | None

    @property
    def stable(self) -> bool:
        """True if the loop with the implementation effects is stable."""
        return self.unstable_pole is None

    def __str__(self) -> str:
        with_est = f" with its {self.estimator_kind}" if self.estimator_kind else ""
        notes = []
        linear = getattr(self.loop, "linear", self.loop)
        if getattr(linear, "delay_approximation", None) and \
                getattr(self.loop, "dt", 0) == 0:
            notes.append(f"delay by {linear.delay_approximation}")
        if hasattr(self.loop, "linear"):
            notes.append("without the force limits: the linear loop")
        if getattr(self.loop, "dt", 0):
            notes.append("poles s = ln(z) / h of the discrete equivalent")
        note = f" ({'; '.join(notes)})" if notes else ""
        head = (f"implementation ({self.kind}{with_est}; {self.effects}), "
                f"{self.poles.size} poles{note}:")
        if self.unstable_pole is not None:
            return f"{head}\n  UNSTABLE, pole at {self.unstable_pole:.4g} rad/s"
        if not self.poles.size:
            return f"{head}\n  stable"
        return (f"{head}\n  stable, largest real part "
                f"{float(np.max(self.poles.real)):.4g} 1/s")


def implementation_check(design: DesignFile, kind: str, controller: ModalController,
                         estimator=None) -> ImplementationCheck:
    """The loop of one design with the file's ``[implementation]`` effects.

    Parameters
    ----------
    design : DesignFile
        The file (its structure and `closed_loop_options`).
    kind : str
        The design's name, ``"IMSC"`` or ``"MIMSC"`` (for messages).
    controller : ModalController
    estimator : KalmanFilter or ModalFilter, optional
        The design's estimator (`DesignFile.estimators`); None: full-state
        feedback.

    Returns
    -------
    ImplementationCheck
        Its ``unstable_pole`` is ``closed_loop(..., **options).unstable_pole()``.

    Raises
    ------
    DesignFileError
        If the loop cannot be built (e.g. a sample time of at least
        pi / omega_max of the controller); the message names the file,
        ``[implementation]`` and the design.
    """
    from ..loop.closed_loop import closed_loop
    from ..loop.implemented import SaturatedLoop
    opts = design.closed_loop_options()
    try:
        loop = closed_loop(design.structure, controller, estimator=estimator,
                           method="direct", **opts)
    except (ValueError, TypeError, NotImplementedError) as exc:
        raise DesignFileError(f"{design.path}: [implementation] the {kind} loop "
                              f"cannot be built: {exc}") from exc
    linear = loop.linear if isinstance(loop, SaturatedLoop) else loop
    poles = np.asarray(linear.poles())
    return ImplementationCheck(kind, _describe_implementation(design.implementation or {}),
                               None if estimator is None else estimator.kind, loop,
                               poles, loop.unstable_pole())
