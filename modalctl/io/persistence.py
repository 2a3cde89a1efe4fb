"""Saving and loading designs, and the versions that produced a result.

A `ModalController` is saved as an uncompressed NumPy ``.npz`` archive
(a zip of ``.npy`` arrays, readable by any NumPy and by other tools) that
holds every design input and every result:

- the structure: M, K (dense, or CSR parts for sparse matrices), the
  explicit damping matrix C or the damping specification, D, r and the
  names;
- the modal model: omega, xi, Phi, m*, k*, c*, Phi^T C Phi, participation
  factors and effective masses, so that loading does not recompute the
  eigen-decomposition and the controller is rebuilt bit for bit;
- the controller: g1, g2, P, Q, R, s, d and the design inputs (kind,
  modes, weights, allocation, normalisation, method, strict);
- optionally the implementation effects (``save_controller(...,
  implementation=dict(actuator=..., delay=..., ...))``: the `closed_loop`
  keyword arguments, the actuator as its state-space matrices), read back
  by `load_implementation`;
- optionally its estimator (``save_controller(..., estimator=...)``): the
  sensors (channels and noise), the estimator's specification (Kalman
  filter: S0, process noise, extra modes) and its result (the Kalman gain L
  and error covariance P, or the modal filter F), read back by
  `load_estimator`;
- the modalctl version, the format version, the library versions it was
  written with, and a SHA-256 checksum over all the arrays.

Nothing is pickled: files are written from numeric and text arrays only and
read without unpickling, so loading a file cannot run code. Loading treats
the file as untrusted: every zip entry's name, storage and size and every
``.npy`` header's dtype and shape are checked against what the design needs
before any array is read, members must be stored uncompressed (no entry can
inflate), and each read stops at the bytes its header declares, so a load
never needs more memory than about the size of the file.

The checksum detects corruption (a truncated copy, a flipped bit, an array
edited without updating it). It is not a signature: anyone who edits a file
can recompute it. ``load_controller(path, verify=True)`` recomputes every
derived quantity from the stored design inputs and refuses a file whose
results do not follow from them; a file with edited *inputs* (a different M
or Q) is a different, consistent design, and only the file's origin can
vouch for it.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import math
import re
import secrets
import stat
import zipfile
from importlib.metadata import PackageNotFoundError, version as _dist_version
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sps

from .._core.validation import readonly as _readonly
from ..design.controller import ModalController
from ..model.damping import ModalDamping, RayleighDamping
from .._core.exceptions import SavedDesignError
from .._core.files import NotRegularFileError, open_regular
from ..model.modal_analysis import NORMALIZATIONS, ModalModel
from ..model.structure import Structure
from .._core import config

__all__ = ["save_controller", "load_controller", "load_estimator",
           "load_implementation", "versions", "FORMAT_NAME", "FORMAT_VERSION",
           "ESTIMATOR_RTOL", "IMPLEMENTATION_KEYS"]

#: Value of the ``format`` entry that marks a modalctl design archive.
FORMAT_NAME = "modalctl saved design"
#: Newest layout version of the archive; files of a newer layout are
#: refused. Version 2 adds the estimator (sensors, L, P or F), version 3 the
#: implementation options (actuator, delay, sampling, force limits); a file
#: is written with the oldest version that holds what it stores (a design
#: alone: version 1, which older modalctl reads).
FORMAT_VERSION = 3
#: The `closed_loop` keyword arguments ``save_controller(...,
#: implementation=...)`` stores and `load_implementation` returns.
IMPLEMENTATION_KEYS = ("actuator", "delay", "pade_order", "sample_time",
                       "computation_delay", "force_limit")
#: Most states of a stored actuator (a user's LTI system).
MAX_ACTUATOR_STATES = 10000
#: `load_estimator` rebuilds the estimator from the stored sensors and
#: specification and refuses the file when the stored gain (L and P, or F)
#: differs from the recomputed one by more than this, relative to its
#: largest entry (a Riccati solution of another machine's LAPACK differs
#: by far less; an edited gain by far more).
ESTIMATOR_RTOL = 1e-8

# A release number such as 0.1.0, 1.2, 2.0.0rc1 or 0.2.dev3+g1234 (PEP 440).
_VERSION_RE = re.compile(r"\d+(\.\d+)+((a|b|rc)\d+)?(\.post\d+)?(\.dev\d+)?"
                         r"(\+[A-Za-z0-9.]+)?")

_MODAL_ARRAYS = ("omega", "xi", "Phi", "m_star", "k_star", "c_star", "C_modal",
                 "participation", "effective_mass")
_CONTROLLER_ARRAYS = ("g1", "g2", "P", "Q", "R")
# The estimator's arrays: the sensors' noise, then per kind.
_ESTIMATOR_ARRAYS = {"Kalman filter": ("estimator.L", "estimator.P",
                                       "estimator.process_noise"),
                     "modal filter": ("estimator.F",)}


def versions() -> dict[str, str]:
    """Versions of modalctl, Python and the libraries that compute its results.

    Returns
    -------
    dict of str to str
        Keys ``"modalctl"``, ``"python"``, ``"python-control"``,
        ``"slycot"`` (``"not installed"`` when absent; `control.lqr` then
        uses scipy), ``"numpy"`` and ``"scipy"``. Printed beside results so
        that they can be reproduced.

    See Also
    --------
    save_controller, load_controller

    Examples
    --------
    >>> import modalctl
    >>> sorted(modalctl.versions())
    ['modalctl', 'numpy', 'python', 'python-control', 'scipy', 'slycot']
    """
    import control
    import scipy

    from .._core.version import __version__
    try:
        slycot = _dist_version("slycot")
    except PackageNotFoundError:
        slycot = "not installed"
    return {"modalctl": __version__, "python": platform.python_version(),
            "python-control": control.__version__, "slycot": slycot,
            "numpy": np.__version__, "scipy": scipy.__version__}


# ---------------------------------------------------------------------------
# writing

def _put_matrix(arrays: dict, key: str, mat) -> str:
    """Store a dense or sparse matrix under `key`; return its storage kind."""
    if sps.issparse(mat):
        csr = sps.csr_matrix(mat)
        arrays[key + ".data"] = np.asarray(csr.data, dtype=float)
        arrays[key + ".indices"] = np.asarray(csr.indices, dtype=np.int64)
        arrays[key + ".indptr"] = np.asarray(csr.indptr, dtype=np.int64)
        arrays[key + ".shape"] = np.asarray(csr.shape, dtype=np.int64)
        return "csr"
    arrays[key] = np.asarray(mat, dtype=float)
    return "dense"


def _json_default(obj: Any):
    """JSON form of the numpy values a design dict may hold."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"design input of type {type(obj).__name__} cannot be "
                    f"saved")


def _checksum(arrays: dict) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of the arrays."""
    h = hashlib.sha256()
    for key in sorted(arrays):
        if key == "checksum":
            continue
        arr = np.ascontiguousarray(arrays[key])
        h.update(key.encode() + b"\0" + arr.dtype.str.encode() + b"\0"
                 + repr(arr.shape).encode() + b"\0")
        h.update(arr.tobytes())
    return h.hexdigest()


def _target(path: Path) -> Path:
    """The file a save writes: `path`, or the file a symbolic link points to.

    Raises FileNotFoundError (missing folder), IsADirectoryError and
    PermissionError (a file whose mode bits make it read-only), each naming
    `path`, before anything is written.
    """
    # A link is written through (its target is replaced, the link kept), as
    # open(path, "w") would; replacing the link itself by a regular file
    # would silently cut it.
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    via = f" (the target of the symbolic link {path})" if target != path else ""
    if not target.parent.is_dir():
        raise FileNotFoundError(f"cannot save the design to {target}{via}: the "
                                f"folder {target.parent} does not exist")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(f"cannot save the design to {target}{via}: it "
                                f"is a directory")
    # The mode bits, not os.access: root may write anything, and a file made
    # read-only is a request not to overwrite it.
    if not st.st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH):
        raise PermissionError(f"cannot save the design to {target}{via}: the "
                              f"file is read-only (mode "
                              f"{stat.S_IMODE(st.st_mode):03o}); make it "
                              f"writable or save to another file")
    if not stat.S_ISREG(st.st_mode):
        raise PermissionError(f"cannot save the design to {target}{via}: it is "
                              f"not a regular file")
    return target


def _write_archive(path: Path, arrays: dict) -> Path:
    """Write `arrays` plus their checksum to `path`, atomically; return the file."""
    target = _target(Path(path))
    arrays = dict(arrays)
    arrays["checksum"] = np.array(_checksum(arrays))
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = None
    # Written beside the target and renamed, so that an interrupted save
    # never leaves a truncated file under the final name. Mode 0o666 lets
    # the kernel apply the umask, as for any new file; a replaced file keeps
    # its own mode.
    for _ in range(100):
        tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
            break
        except FileExistsError:
            continue
    else:  # pragma: no cover - 100 collisions of 48 random bits
        raise FileExistsError(f"cannot save the design to {target}: no free "
                              f"temporary name in {target.parent}")
    try:
        with os.fdopen(fd, "wb") as fh:
            if mode is not None and hasattr(os, "fchmod"):  # not on Windows
                os.fchmod(fh.fileno(), mode)
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def _check_path(path: Any) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    return Path(path)


def save_controller(controller: ModalController, path: str | os.PathLike, *,
                    estimator=None, implementation: dict | None = None) -> Path:
    """Save a design, with its structure and modal model, to an ``.npz`` file.

    Parameters
    ----------
    controller : ModalController
        The design (from `imsc` or `mimsc`).
    path : str or os.PathLike
        File to write; no suffix is added. An existing file is replaced
        atomically (written to a temporary file beside it, then renamed) and
        keeps its permission bits; a new file gets mode 0o666 minus the
        process umask, like any file the process creates. A symbolic link is
        written through: the file it points to is replaced, the link stays.
    estimator : KalmanFilter or ModalFilter, optional
        The design's estimator (`kalman_filter`, `modal_filter`), saved with
        its sensors (channels, noise), its specification (S0, process
        noise, extra modes) and its gain (L and P, or F); `load_estimator`
        reads it back. The file is then of format version 2 (without an
        estimator, version 1: older modalctl read it).
    implementation : dict, optional
        Implementation effects of the design, as `closed_loop` keyword
        arguments (`IMPLEMENTATION_KEYS`): ``actuator`` (a
        `first_order_actuator` or any stable, proper, continuous LTI
        system, SISO or m x m: stored as its state-space matrices),
        ``delay`` (s), ``pade_order``, ``sample_time`` (s),
        ``computation_delay`` (bool), ``force_limit`` (N, one or one per
        actuator). Each is checked as `closed_loop` checks it;
        `load_implementation` returns the dict. The file is then of format
        version 3.

    Returns
    -------
    Path
        `path` as given.

    Raises
    ------
    TypeError
        If `controller` is not a ModalController, `path` is not a path,
        `estimator` is not a KalmanFilter or ModalFilter, or the design dict
        holds a value that cannot be stored as JSON, or `implementation` is
        not a dict or one of its values is of the wrong type.
    ValueError
        If `estimator` was built for another controller, or `implementation`
        has an unknown key or an invalid value (a delay < 0, a force limit
        <= 0, an actuator of the wrong size, unstable or improper, ...).
    FileNotFoundError
        If the folder of `path` (or of a link's target) does not exist; the
        message names the file to be written.
    PermissionError
        If `path` exists and its mode bits make it read-only (checked on the
        bits, so a read-only file is not replaced even by root), or it is
        not a regular file.
    IsADirectoryError
        If `path` is a directory.
    OSError
        If the file cannot be written otherwise (the previous file is then
        untouched).

    Notes
    -----
    The SHA-256 checksum stored in the file detects corruption, not
    tampering: whoever edits the file can recompute it. Load untrusted
    files with ``verify=True`` (see `load_controller`).

    See Also
    --------
    load_controller, load_estimator, load_implementation

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> p = modalctl.save_controller(c, "design.npz")        # doctest: +SKIP
    >>> c2 = modalctl.load_controller(p)                    # doctest: +SKIP
    >>> kf = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[5]"], 1e-5),
    ...                             S0=0.0159)
    >>> p = modalctl.save_controller(c, "design.npz", estimator=kf)  # doctest: +SKIP
    >>> modalctl.load_estimator(p).L.shape                  # doctest: +SKIP
    (2, 1)
    >>> act = modalctl.first_order_actuator(0.01)
    >>> p = modalctl.save_controller(c, "design.npz",          # doctest: +SKIP
    ...                              implementation=dict(actuator=act, delay=0.005))
    >>> sorted(modalctl.load_implementation(p))             # doctest: +SKIP
    ['actuator', 'delay']
    """
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or "
                        f"mimsc), got {type(controller).__name__}")
    path = _check_path(path)
    if estimator is not None:
        from ..loop.estimators import check_estimator
        from ..loop.sensors import check_sensors
        check_estimator(controller, estimator)
        check_sensors(estimator.sensors, controller.structure.n,
                      "the estimator's sensors")
    impl = None if implementation is None else \
        _check_implementation(implementation, controller.structure.m)
    mm = controller.modal_model
    s = mm.structure
    arrays: dict[str, np.ndarray] = {}
    kinds = {name: _put_matrix(arrays, f"structure.{name}", mat)
             for name, mat in (("M", s.M), ("K", s.K))}
    if s.C_given is not None:
        kinds["C"] = _put_matrix(arrays, "structure.C", s.C_given)
    # D is dense in a Structure but mostly zeros (D = I for a force at every
    # DOF): stored in CSR form then, unless it holds a -0.0 that CSR would
    # turn into +0.0.
    D = s.D if sps.issparse(s.D) else np.asarray(s.D, dtype=float)
    zeros = None if sps.issparse(D) else D == 0
    if sps.issparse(D):  # the sparse identity of a large Structure
        kinds["D"] = _put_matrix(arrays, "structure.D", sps.csr_matrix(D))
    elif np.count_nonzero(~zeros) <= 0.1 * D.size and not np.any(np.signbit(D[zeros])):
        kinds["D"] = _put_matrix(arrays, "structure.D", sps.csr_matrix(D))
    else:
        kinds["D"] = _put_matrix(arrays, "structure.D", D)
    arrays["structure.r"] = np.asarray(s.r, dtype=float)
    if isinstance(s.damping, ModalDamping):
        damping = {"type": "modal"}
        arrays["structure.damping_ratios"] = np.asarray(s.damping.ratios)
    elif isinstance(s.damping, RayleighDamping):
        damping = {"type": "rayleigh", "a0": s.damping.a0, "a1": s.damping.a1,
                   "anchors": s.damping.anchors}
    else:
        damping = None
    for name in _MODAL_ARRAYS:
        arrays[f"modal.{name}"] = np.asarray(getattr(mm, name), dtype=float)
    for name in _CONTROLLER_ARRAYS + ("s", "d"):
        value = getattr(controller, name)
        if value is not None:
            arrays[f"controller.{name}"] = np.asarray(value, dtype=float)
    meta = {
        "kind": controller.kind,
        "modes": [int(k) for k in controller.modes],
        "design": controller.design,
        "spillover_index": float(controller.spillover_index),
        "riccati_residual": float(controller.riccati_residual),
        "structure": {"name": s.name, "dof_names": list(s.dof_names),
                      "actuator_names": list(s.actuator_names),
                      "storage": kinds, "damping": damping},
        "modal": {"normalization": mm.normalization,
                  "damping_coupling": float(mm.damping_coupling)},
        "written_with": versions(),
    }
    if estimator is not None:
        meta["estimator"] = _put_estimator(arrays, estimator)
    if impl is not None:
        meta["implementation"] = _put_implementation(arrays, impl)
    # allow_nan=False: every stored number is finite by construction, and
    # NaN is not JSON.
    text = json.dumps(meta, default=_json_default, allow_nan=False, indent=1)
    from .._core.version import __version__
    arrays.update({"format": np.array(FORMAT_NAME),
                   "format_version": np.array(
                       3 if impl is not None else 1 if estimator is None else 2,
                       dtype=np.int64),
                   "modalctl_version": np.array(__version__),
                   "meta": np.array(text)})
    _write_archive(path, arrays)
    return path


def _put_estimator(arrays: dict, estimator) -> dict:
    """Store the estimator's arrays; return its metadata."""
    sens = estimator.sensors
    arrays["sensors.noise"] = np.asarray(sens.noise, dtype=float)
    R = estimator.controller.n_controlled
    meta = {"kind": estimator.kind, "channels": list(sens.channels),
            "extra_modes": [int(j) for j in estimator.modes[R:]]}
    if estimator.kind == "Kalman filter":
        meta["S0"] = float(estimator.S0)
        arrays["estimator.L"] = np.asarray(estimator.L, dtype=float)
        arrays["estimator.P"] = np.asarray(estimator.P, dtype=float)
        arrays["estimator.process_noise"] = np.asarray(estimator.process_noise,
                                                       dtype=float)
    else:
        arrays["estimator.F"] = np.asarray(estimator.F, dtype=float)
    return meta


# ---------------------------------------------------------------------------
# implementation effects (format version 3)

_ACTUATOR_ARRAYS = tuple(f"implementation.actuator.{x}" for x in "ABCD")


def _check_implementation(implementation: Any, m: int) -> dict:
    """The implementation options, each checked as `closed_loop` checks it.

    Returns the dict to store: the actuator as a `control.StateSpace`
    (its bank is checked: continuous, proper, stable, SISO or m x m), the
    force limits as given (a float or an (m,) array).
    """
    import control as ct

    from ..loop.actuators import actuator_bank, check_delay
    from ..loop.implemented import check_force_limit
    from ..loop.sampled import check_sample_time
    if not isinstance(implementation, dict):
        raise TypeError(f"implementation must be a dict of closed_loop keyword "
                        f"arguments ({', '.join(IMPLEMENTATION_KEYS)}), got "
                        f"{type(implementation).__name__}")
    unknown = sorted(set(implementation) - set(IMPLEMENTATION_KEYS), key=str)
    if unknown:
        raise ValueError(f"implementation has an unknown key {unknown[0]!r} (known: "
                         f"{', '.join(IMPLEMENTATION_KEYS)})")
    out: dict = {}
    for key, value in implementation.items():
        if value is None:
            continue                                    # closed_loop's default
        if key == "actuator":
            actuator_bank(value, m)                     # raises on a bad actuator
            sys = ct.ss(value)
            if sys.nstates > MAX_ACTUATOR_STATES:
                raise ValueError(f"implementation actuator has {sys.nstates} states, "
                                 f"more than {MAX_ACTUATOR_STATES}")
            out[key] = sys
        elif key == "delay":
            out[key] = check_delay(value)
        elif key == "pade_order":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or not 1 <= value <= 10:
                raise ValueError(f"implementation pade_order must be an integer in "
                                 f"1..10, got {value!r}")
            out[key] = int(value)
        elif key == "sample_time":
            out[key] = check_sample_time(value)
        elif key == "computation_delay":
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"implementation computation_delay must be True or "
                                f"False, got {value!r}")
            out[key] = bool(value)
        else:
            check_force_limit(value, m)
            out[key] = float(value) if np.ndim(value) == 0 else \
                np.array(value, dtype=float)
    return out


def _put_implementation(arrays: dict, impl: dict) -> dict:
    """Store the implementation options; return their metadata."""
    meta = {k: v for k, v in impl.items() if k not in ("actuator", "force_limit")}
    if "actuator" in impl:
        sys = impl["actuator"]
        for key, mat in zip(_ACTUATOR_ARRAYS, (sys.A, sys.B, sys.C, sys.D)):
            arrays[key] = np.asarray(mat, dtype=float)
        meta["actuator"] = {"inputs": list(sys.input_labels),
                            "outputs": list(sys.output_labels)}
    if "force_limit" in impl:
        # an array (inf, no limit, is valid and not JSON)
        arrays["implementation.force_limit"] = np.atleast_1d(
            np.asarray(impl["force_limit"], dtype=float))
        meta["force_limit"] = "scalar" if np.ndim(impl["force_limit"]) == 0 \
            else "per actuator"
    return meta


def _check_implementation_meta(rd: "_Reader", meta: dict, version: int) -> None:
    """The implementation's metadata and only its entries, or SavedDesignError."""
    spec = meta.get("implementation")
    allowed: set = set()
    if spec is not None:
        if version < 3:
            raise rd.error(f"holds implementation options but is of format version "
                           f"{version} (they came with version 3)")
        if not isinstance(spec, dict):
            raise rd.error(f"metadata entry 'implementation' has the wrong type "
                           f"({type(spec).__name__})")
        unknown = sorted(set(spec) - set(IMPLEMENTATION_KEYS))
        if unknown:
            raise rd.error(f"metadata entry 'implementation' has an unknown key "
                           f"{_short(repr(unknown[0]))}")
        if "actuator" in spec:
            act = spec["actuator"]
            if not isinstance(act, dict) or set(act) != {"inputs", "outputs"} or \
                    not all(isinstance(v, list) and all(isinstance(x, str) for x in v)
                            for v in act.values()):
                raise rd.error("metadata entry 'implementation.actuator' must hold "
                               "the lists 'inputs' and 'outputs' of signal names")
            allowed |= set(_ACTUATOR_ARRAYS)
        if "force_limit" in spec:
            if spec["force_limit"] not in ("scalar", "per actuator"):
                raise rd.error("metadata entry 'implementation.force_limit' must be "
                               "'scalar' or 'per actuator'")
            allowed.add("implementation.force_limit")
    for key in (*_ACTUATOR_ARRAYS, "implementation.force_limit"):
        if rd.has(key) and key not in allowed:
            raise rd.error(f"entry {key!r} is not part of this design's "
                           f"implementation options")
    for key in allowed:
        if not rd.has(key):
            rd.require(key)                                  # raises: missing entry


def _rebuild_implementation(rd: "_Reader", spec: dict, m: int) -> dict:
    """The stored implementation options, rebuilt and checked again."""
    import control as ct
    out = {k: v for k, v in spec.items() if k not in ("actuator", "force_limit")}
    if "actuator" in spec:
        shapes = [rd.archive.shape(k) for k in _ACTUATOR_ARRAYS]
        if not all(s is not None and len(s) == 2 for s in shapes):
            raise rd.error("the stored actuator's matrices must be 2-D")
        (na, na2), (nb, ni), (no, nc), (nd, nd2) = shapes
        names = spec["actuator"]
        if not (na == na2 == nb == nc and ni == no == nd == nd2 == len(names["inputs"])
                == len(names["outputs"])) or na > MAX_ACTUATOR_STATES:
            raise rd.error(f"the stored actuator's matrices have inconsistent shapes "
                           f"{shapes} (or more than {MAX_ACTUATOR_STATES} states)")
        A, B, C, D = (rd.real(k, s) for k, s in zip(_ACTUATOR_ARRAYS, shapes))
        try:
            out["actuator"] = ct.ss(A, B, C, D, inputs=names["inputs"],
                                    outputs=names["outputs"])
        except (TypeError, ValueError) as exc:
            raise rd.error(f"the stored actuator is invalid: {exc}") from None
    if "force_limit" in spec:
        key = "implementation.force_limit"
        want = (1,) if spec["force_limit"] == "scalar" else (m,)
        arr = rd.require(key)
        if arr.dtype != np.float64 or arr.shape != want:
            raise rd.error(f"entry {key!r} must hold float64 values of shape {want}, "
                           f"got {arr.dtype} {arr.shape}")
        out["force_limit"] = float(arr[0]) if spec["force_limit"] == "scalar" \
            else arr.copy()
    try:
        return _check_implementation(out, m)
    except (TypeError, ValueError) as exc:
        raise rd.error(f"the stored implementation options are invalid: {exc}") \
            from None


def load_implementation(path: str | os.PathLike, *, verify: bool = False) -> dict | None:
    """The implementation options saved with a design, as `closed_loop` arguments.

    Reads what ``save_controller(..., implementation=...)`` stored: the
    file and its controller are checked as by `load_controller`, and every
    option is checked again as `closed_loop` checks it.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    verify : bool, optional
        Also verify the controller, as ``load_controller(path, verify=True)``.

    Returns
    -------
    dict or None
        The keyword arguments (`IMPLEMENTATION_KEYS` that were saved):
        ``actuator`` a `control.StateSpace` (the saved system's matrices
        and signal names), ``delay`` (s), ``pade_order``, ``sample_time``
        (s), ``computation_delay``, ``force_limit`` (N, a float or an (m,)
        array); None if the file holds none (every file of format version 1
        or 2).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    SavedDesignError
        For every problem `load_controller` reports, and if the stored
        options are malformed or invalid.
    TypeError
        If `path` is not a path or `verify` not a bool.

    See Also
    --------
    save_controller, load_controller, closed_loop

    Examples
    --------
    >>> import modalctl
    >>> c = modalctl.load_controller("design.npz")            # doctest: +SKIP
    >>> opts = modalctl.load_implementation("design.npz")    # doctest: +SKIP
    >>> loop = modalctl.closed_loop(c.structure, c, **(opts or {}))  # doctest: +SKIP
    """
    rd, meta, controller = _load(path, verify)
    spec = meta.get("implementation")
    if spec is None:
        return None
    return _rebuild_implementation(rd, spec, controller.structure.m)


# ---------------------------------------------------------------------------
# reading

# Every member a design archive can hold (anything else is refused unread).
_MEMBERS = frozenset(
    {"format", "format_version", "modalctl_version", "meta", "checksum",
     "structure.r", "structure.damping_ratios"}
    | {f"structure.{name}{part}" for name in "MKCD"
       for part in ("", ".data", ".indices", ".indptr", ".shape")}
    | {f"modal.{name}" for name in _MODAL_ARRAYS}
    | {f"controller.{name}" for name in _CONTROLLER_ARRAYS + ("s", "d")}
    | {"sensors.noise"} | {k for keys in _ESTIMATOR_ARRAYS.values() for k in keys}
    | set(_ACTUATOR_ARRAYS) | {"implementation.force_limit"})
# dtype kind each member must have: float64 unless listed here.
_KINDS = {"format": "U", "modalctl_version": "U", "meta": "U", "checksum": "U",
          "format_version": "i",
          **{f"structure.{name}{part}": "i" for name in "MKCD"
             for part in (".indices", ".indptr", ".shape")}}
_KIND_NAMES = {"f": "float64", "i": "int64", "U": "text"}
# Largest .npy header read (numpy's own default limit).
_MAX_HEADER = 10000
# Longest text of the short text entries, in characters.
_TEXT_MAX = {"format": 100, "modalctl_version": 100, "checksum": 100}


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _Reader:
    """Typed access to the arrays of an archive, with errors naming the file.

    Arrays are read from the archive on first use, after their headers have
    been checked (see `_Archive`).
    """

    def __init__(self, path: Path, archive: "_Archive"):
        self.path, self.archive, self.arrays = path, archive, {}

    def error(self, text: str) -> SavedDesignError:
        return SavedDesignError(f"{self.path}: {text}")

    def has(self, key: str) -> bool:
        return key in self.archive.headers

    def require(self, key: str) -> np.ndarray:
        if key not in self.arrays:
            if key not in self.archive.headers:
                raise self.error(f"missing entry {key!r}; the file is not a "
                                 f"complete modalctl design")
            self.arrays[key] = self.archive.read(key)
        return self.arrays[key]

    def read_all(self) -> dict:
        for key in self.archive.headers:
            self.require(key)
        return self.arrays

    def text(self, key: str) -> str:
        shape = self.archive.shape(key)
        if shape is not None and shape != ():
            raise self.error(f"entry {key!r} must be a text scalar, got shape "
                             f"{shape}")
        if key in _TEXT_MAX and key in self.archive.headers \
                and self.archive.headers[key][0].itemsize > 4 * _TEXT_MAX[key]:
            raise self.error(f"entry {key!r} is longer than "
                             f"{_TEXT_MAX[key]} characters")
        arr = self.require(key)
        if arr.dtype.kind != "U" or arr.shape != ():
            raise self.error(f"entry {key!r} must be a text scalar, got dtype "
                             f"{arr.dtype} and shape {arr.shape}")
        return str(arr)

    def real(self, key: str, shape: tuple) -> np.ndarray:
        arr = self.require(key)
        if arr.dtype != np.float64:
            raise self.error(f"entry {key!r} must hold float64 values, got "
                             f"{arr.dtype}")
        if arr.shape != shape:
            raise self.error(f"entry {key!r} has shape {arr.shape}, expected "
                             f"{shape}")
        if not np.all(np.isfinite(arr)):
            raise self.error(f"entry {key!r} contains NaN or inf")
        return arr

    def matrix(self, key: str, kind: str, shape: tuple | None):
        """A dense or CSR matrix stored by `_put_matrix`."""
        if kind == "dense":
            arr = self.require(key)
            if shape is None:
                shape = arr.shape
                if arr.ndim != 2:
                    raise self.error(f"entry {key!r} has shape {arr.shape}, "
                                     f"expected a matrix")
            return self.real(key, shape)
        if kind != "csr":
            raise self.error(f"unknown storage {kind!r} of {key!r}")
        dims = self.require(key + ".shape")
        if dims.dtype.kind != "i" or dims.shape != (2,):
            raise self.error(f"entry {key + '.shape'!r} must be two integers")
        dims = tuple(int(x) for x in dims)
        if shape is not None and dims != shape:
            raise self.error(f"matrix {key!r} has shape {dims}, expected {shape}")
        data = self.require(key + ".data")
        indices = self.require(key + ".indices")
        indptr = self.require(key + ".indptr")
        if data.dtype != np.float64 or indices.dtype.kind != "i" \
                or indptr.dtype.kind != "i":
            raise self.error(f"sparse matrix {key!r} has parts of the wrong "
                             f"dtype")
        try:
            mat = sps.csr_matrix((data, indices, indptr), shape=dims)
            mat.check_format(full_check=True)
        except ValueError as exc:
            raise self.error(f"sparse matrix {key!r} is malformed: {exc}") \
                from None
        return mat


class _Archive:
    """The members of a saved design, read with bounds checked beforehand.

    Opening checks every zip entry (name, storage, sizes) and every ``.npy``
    header (dtype, shape) without reading any array data; `read` then reads
    one member with a hard cap of exactly the bytes its header declares.
    Members must be stored uncompressed (as `save_controller` writes them),
    so no member can hold more bytes than the file itself: the memory a
    load needs is bounded by the file's size, whatever the zip headers say.
    """

    def __init__(self, path: Path, fh, size: int):
        self.path, self.size = path, size
        try:
            self.zf = zipfile.ZipFile(fh)
        except (zipfile.BadZipFile, OSError, ValueError):
            raise SavedDesignError(f"{path}: not a readable modalctl design file "
                                   f"(not a complete .npz archive: the file is "
                                   f"truncated or was not written by "
                                   f"save_controller)") from None
        self.headers: dict[str, tuple] = {}
        self.infos: dict[str, zipfile.ZipInfo] = {}
        infos = self.zf.infolist()
        if "format.npy" not in {info.filename for info in infos}:
            raise self.error("not a modalctl design file (no 'format' entry)")
        if len(infos) > len(_MEMBERS):
            raise self.error(f"{len(infos)} entries, more than a modalctl design "
                             f"has ({len(_MEMBERS)} at most)")
        total = 0
        for info in infos:
            key = info.filename[:-4] if info.filename.endswith(".npy") else None
            if key not in _MEMBERS:
                raise self.error(f"unexpected entry {_short(info.filename)!r} "
                                 f"(not part of a modalctl design)")
            if key in self.infos:
                raise self.error(f"entry {key!r} appears twice")
            if info.flag_bits & 0x1:
                raise self.error(f"entry {key!r} is encrypted")
            if info.compress_type != zipfile.ZIP_STORED:
                raise self.error(f"entry {key!r} is compressed; save_controller "
                                 f"writes uncompressed archives, whose arrays "
                                 f"cannot inflate beyond the file's size")
            total += info.compress_size
            if info.file_size != info.compress_size \
                    or info.header_offset + info.compress_size > size \
                    or total > size:
                raise self.error(f"entry {key!r} declares {info.file_size} "
                                 f"bytes, more than the file holds (forged or "
                                 f"corrupted zip sizes)")
            self.infos[key] = info
        for key, info in self.infos.items():
            self.headers[key] = self._header(key, info)

    def error(self, text: str) -> SavedDesignError:
        return SavedDesignError(f"{self.path}: {text}")

    def _open(self, key: str):
        try:
            return self.zf.open(self.infos[key])
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            raise self._corrupted(exc) from None

    def _corrupted(self, exc: BaseException) -> SavedDesignError:
        return SavedDesignError(f"{self.path}: not a readable modalctl design "
                                f"file (corrupted .npz archive: "
                                f"{type(exc).__name__}: {exc})")

    def _header(self, key: str, info: zipfile.ZipInfo) -> tuple:
        """(dtype, shape, fortran_order, header length) of one member."""
        fmt = np.lib.format
        with self._open(key) as stream:
            try:
                major, _ = fmt.read_magic(stream)
                reader = {1: fmt.read_array_header_1_0,
                          2: fmt.read_array_header_2_0}.get(major)
                if reader is None:
                    raise ValueError(f".npy format version {major}")
                shape, fortran, dtype = reader(stream, max_header_size=_MAX_HEADER)
                offset = stream.tell()
            except (zipfile.BadZipFile, OSError, EOFError) as exc:
                raise self._corrupted(exc) from None
            except (ValueError, SyntaxError, TypeError) as exc:
                raise self.error(f"entry {key!r} is not a valid .npy array "
                                 f"({type(exc).__name__}: {exc})") from None
        kind = _KINDS.get(key, "f")
        if dtype.hasobject or dtype.kind != kind \
                or (kind != "U" and dtype.itemsize != 8):
            raise self.error(f"entry {key!r} has dtype {dtype}, expected "
                             f"{_KIND_NAMES[kind]}")
        count = math.prod(shape)
        if offset + count * dtype.itemsize != info.file_size:
            raise self.error(f"entry {key!r} declares shape {shape} of {dtype} "
                             f"({count * dtype.itemsize} bytes) but holds "
                             f"{info.file_size - offset} bytes")
        return dtype, tuple(shape), fortran, offset

    def shape(self, key: str) -> tuple | None:
        return self.headers[key][1] if key in self.headers else None

    def read(self, key: str) -> np.ndarray:
        """One member, reading no more than the bytes its header declares."""
        dtype, shape, fortran, offset = self.headers[key]
        nbytes = math.prod(shape) * dtype.itemsize
        with self._open(key) as stream:
            try:
                stream.read(offset)
                data = stream.read(nbytes)
                # reading past the end makes zipfile check the CRC-32
                extra = stream.read(1)
            except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
                raise self._corrupted(exc) from None
        if len(data) != nbytes or extra:
            raise self.error(f"entry {key!r} does not hold the {nbytes} bytes "
                             f"its header declares")
        arr = np.frombuffer(bytearray(data), dtype=dtype)
        return arr.reshape(shape, order="F" if fortran else "C")


def load_controller(path: str | os.PathLike, *, verify: bool = False) -> ModalController:
    """Load a design saved by `save_controller`.

    The structure, the modal model and the controller are rebuilt from the
    stored arrays without recomputing anything, so the gains are bit for bit
    those that were saved.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    verify : bool, optional
        Also recompute every stored derived quantity from the stored design
        inputs and check that it agrees to a relative 1e-10: that the stored
        modes are eigenpairs of the stored (M, K) with the stored
        normalisation and the lowest frequencies; that m*, k*, the damping
        ratios xi, c*, Phi^T C Phi, the damping coupling, the participation
        factors and effective masses follow from Phi, M, K, r and the
        damping (ratios, Rayleigh coefficients or explicit C); and that the
        IMSC / MIMSC design steps on the stored modal model reproduce g1,
        g2, P, Q, R (and s, d) and the spillover index. The checksum alone
        only detects corruption (it can be recomputed by whoever edits the
        file); verification detects results that do not follow from the
        inputs.

    Returns
    -------
    ModalController

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    SavedDesignError
        (a ValueError) if the file is not a regular file or not a readable
        .npz archive (e.g. truncated), is not a modalctl design, holds an
        entry a design does not have, a compressed entry, zip or .npy sizes
        that disagree with its contents or with the design's dimensions,
        was written by a newer format version, has a malformed version,
        lacks an entry, fails its SHA-256 checksum, holds arrays of the
        wrong shape, dtype or non-finite values, metadata that is not JSON,
        nested too deeply or not finite, or (with ``verify=True``) does not
        reproduce. The message names the file and the problem; nothing is
        read beyond the sizes the design needs.
    TypeError
        If `path` is not a path.

    See Also
    --------
    save_controller
    versions : the library versions a file records.

    Examples
    --------
    >>> import modalctl
    >>> c = modalctl.load_controller("design.npz")           # doctest: +SKIP
    >>> c.g1                                                # doctest: +SKIP
    """
    return _load(path, verify)[2]


def _load(path: Any, verify: Any) -> tuple:
    """(reader, metadata, controller) of a saved design, checked."""
    path = _check_path(path)
    if not isinstance(verify, (bool, np.bool_)):
        raise TypeError(f"verify must be True or False, got {verify!r}")
    with _open_archive(path) as archive:
        rd = _Reader(path, archive)
        if not rd.has("format"):
            raise rd.error("not a modalctl design file (no 'format' entry)")
        if rd.text("format") != FORMAT_NAME:
            raise rd.error(f"not a modalctl design file (format "
                           f"{rd.text('format')!r})")
        fver = rd.require("format_version")
        if fver.dtype.kind != "i" or fver.shape != ():
            raise rd.error(f"format_version must be an integer, got {fver!r}")
        if int(fver) > FORMAT_VERSION or int(fver) < 1:
            why = ("the file was written by a newer modalctl"
                   if int(fver) > FORMAT_VERSION else "no such version exists")
            raise rd.error(f"format version {int(fver)} is not supported (this "
                           f"modalctl reads versions 1 to {FORMAT_VERSION}); "
                           f"{why}")
        written = rd.text("modalctl_version")
        if not _VERSION_RE.fullmatch(written):
            raise rd.error(f"modalctl_version {_short(written)!r} is not a "
                           f"version number such as '0.1.0'")
        meta = _parse_meta(rd)
        _check_estimator_meta(rd, meta, int(fver))
        _check_implementation_meta(rd, meta, int(fver))
        for key in _required_keys(rd, meta):
            if not rd.has(key):
                rd.require(key)  # raises: missing entry
        _check_shapes(rd, meta)
        stored = rd.text("checksum")
        if stored != _checksum(rd.read_all()):
            raise rd.error("checksum mismatch: the arrays differ from those the "
                           "SHA-256 checksum was computed over when the file "
                           "was written (corrupted or edited file)")
    controller = _rebuild(rd, meta)
    if "estimator" in meta:
        # dtypes, shapes and finiteness, also when only the controller is loaded
        _estimator_arrays(rd, meta["estimator"], controller.n_controlled)
    if "implementation" in meta:
        _rebuild_implementation(rd, meta["implementation"], controller.structure.m)
    if verify:
        _verify(rd, controller)
    return rd, meta, controller


def load_estimator(path: str | os.PathLike, *, verify: bool = False):
    """Load the estimator saved with a design (``save_controller(..., estimator=)``).

    The controller is loaded as by `load_controller`; the estimator is
    rebuilt from the stored sensors (channels and noise) and specification
    (Kalman filter: S0, process noise, extra modes) with that controller
    (`kalman_filter` / `modal_filter`), and the stored gain is compared with
    the recomputed one: L and P (or F) must agree to `ESTIMATOR_RTOL`
    (1e-8) relative to their largest entry. The estimator returned holds
    the stored L and P (or F) bit for bit, the error poles computed from
    them.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    verify : bool, optional
        Also verify the controller, as ``load_controller(path, verify=True)``.

    Returns
    -------
    KalmanFilter, ModalFilter or None
        None if the file holds no estimator (every version-1 file). Its
        ``controller`` is the loaded design: `closed_loop` and
        `output_feedback` accept it with ``load_controller(path)``.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    SavedDesignError
        For every problem `load_controller` reports, and if the stored
        estimator's metadata or arrays are malformed (unknown kind, a
        channel that names no plant output, arrays of the wrong shape), it
        cannot be rebuilt from its stored specification, or the stored gain
        differs from the recomputed one by more than `ESTIMATOR_RTOL`.
    TypeError
        If `path` is not a path or `verify` not a bool.

    See Also
    --------
    save_controller, load_controller, kalman_filter, modal_filter

    Examples
    --------
    >>> import modalctl
    >>> kf = modalctl.load_estimator("design.npz")           # doctest: +SKIP
    >>> kf.L                                                # doctest: +SKIP
    """
    rd, meta, controller = _load(path, verify)
    spec = meta.get("estimator")
    if spec is None:
        return None
    return _rebuild_estimator(rd, spec, controller)


def _estimator_shapes(spec: dict, R: int) -> dict:
    """Shape of each estimator array: p sensors, k = R + extra estimated modes."""
    p = len(spec["channels"])
    k = R + len(spec["extra_modes"])
    return {"sensors.noise": (p,), "estimator.L": (2 * k, p),
            "estimator.P": (2 * k, 2 * k), "estimator.process_noise": (k,),
            "estimator.F": (2 * R, p)}


def _estimator_arrays(rd: _Reader, spec: dict, R: int) -> dict:
    """The stored estimator's arrays, each of its checked shape and finite."""
    shapes = _estimator_shapes(spec, R)
    return {key: rd.real(key, shapes[key])
            for key in ("sensors.noise", *_ESTIMATOR_ARRAYS[spec["kind"]])}


def _rebuild_estimator(rd: _Reader, spec: dict, controller: ModalController):
    """The stored estimator, rebuilt and compared with its stored gain."""
    import dataclasses

    from ..loop.estimators import design_model, kalman_filter, modal_filter
    from ..loop.sensors import sensors
    R = controller.n_controlled
    stored = _estimator_arrays(rd, spec, R)
    try:
        sens = sensors(controller.structure, spec["channels"], stored["sensors.noise"])
    except (TypeError, ValueError) as exc:
        raise rd.error(f"the stored sensors are invalid: {exc}") from None
    extra = spec["extra_modes"]
    try:
        if spec["kind"] == "Kalman filter":
            fresh = kalman_filter(controller, sens, S0=spec["S0"],
                                  process_noise=stored["estimator.process_noise"],
                                  extra_modes=extra or None)
        else:
            fresh = modal_filter(controller, sens)
    except (TypeError, ValueError) as exc:
        raise rd.error(f"the stored {spec['kind']} cannot be rebuilt from its "
                       f"stored sensors and specification: {exc}") from None
    if spec["kind"] == "Kalman filter":
        L, P = stored["estimator.L"], stored["estimator.P"]
        _same_gain(rd, "L", L, fresh.L)
        _same_gain(rd, "P", P, fresh.P)
        poles = np.linalg.eigvals(fresh.A - L @ fresh.C)
        return dataclasses.replace(fresh, L=_readonly(L), P=_readonly(P),
                                   error_poles=_readonly(poles))
    F = stored["estimator.F"]
    _same_gain(rd, "F", F, fresh.F)
    spill = fresh.observation_spillover
    if fresh.uncontrolled_modes:
        spill = F @ design_model(controller, list(fresh.uncontrolled_modes), sens)["C"]
    return dataclasses.replace(fresh, F=_readonly(F), observation_spillover=_readonly(spill))


def _same_gain(rd: _Reader, name: str, stored: np.ndarray, fresh: np.ndarray) -> None:
    diff = _rel_diff(fresh, stored)
    if not diff <= ESTIMATOR_RTOL:
        raise rd.error(f"the stored estimator's {name} differs from the one "
                       f"recomputed from its sensors and specification by "
                       f"{diff:.3g} (relative) > {ESTIMATOR_RTOL:g}")


class _open_archive:
    """Context manager: an `_Archive` of `path` and the file it reads."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> _Archive:
        path = self.path
        try:
            fd, st = open_regular(path)
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: no such design file") from None
        except NotRegularFileError as exc:
            what = "a directory" if exc.kind == "a directory" else "not a regular file"
            raise SavedDesignError(f"{path}: not a modalctl design file "
                                   f"({what})") from None
        fh = os.fdopen(fd, "rb")
        try:
            if fh.read(6) == b"\x93NUMPY":
                raise SavedDesignError(f"{path}: not a modalctl design file (a "
                                       f"single .npy array, not an .npz "
                                       f"archive)")
            fh.seek(0)
            self.fh = fh
            return _Archive(path, fh, st.st_size)
        except BaseException:
            fh.close()
            raise

    def __exit__(self, *exc) -> None:
        self.fh.close()


def _finite_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def _parse_meta(rd: _Reader) -> dict:
    """The JSON metadata, refusing non-finite numbers and deep nesting."""
    try:
        meta = json.loads(rd.text("meta"), parse_constant=_finite_constant)
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except RecursionError:
        raise rd.error("entry 'meta' is not valid JSON: nested too deeply") \
            from None
    except ValueError as exc:
        raise rd.error(f"entry 'meta' is not valid JSON: {exc}") from None
    # Numbers too large for a float (1e999) parse as inf without a constant.
    stack = [meta]
    while stack:
        value = stack.pop()
        if isinstance(value, dict):
            stack.extend(value.values())
        elif isinstance(value, list):
            stack.extend(value)
        elif isinstance(value, float) and not math.isfinite(value):
            raise rd.error("entry 'meta' holds a number that is not finite")
    return meta


def _check_shapes(rd: _Reader, meta: dict) -> None:
    """Check the headers' shapes against the design's sizes, reading no data.

    n comes from M, m from D, N from omega and R from the metadata's modes;
    only the CSR shape entries (two integers each) are read for this.
    """
    archive = rd.archive
    storage = _meta(rd, meta, "structure", "storage", kind=dict)

    def dims(name: str):
        base = f"structure.{name}"
        if storage.get(name) == "dense":
            return archive.shape(base)
        if storage.get(name) == "csr" and archive.shape(base + ".shape") == (2,):
            return tuple(int(x) for x in rd.require(base + ".shape"))
        return None

    M = dims("M")
    if M is None or len(M) != 2 or M[0] != M[1]:
        return  # reported by _rebuild with the full reason
    n = M[0]
    D = dims("D")
    m = D[1] if D is not None and len(D) == 2 else None
    omega = archive.shape("modal.omega")
    N = omega[0] if omega is not None and len(omega) == 1 else None
    modes = meta.get("modes")
    R = len(modes) if isinstance(modes, list) else None
    want = {"structure.r": (n,), "modal.Phi": (n, N), "modal.C_modal": (N, N),
            "controller.P": (m, R), "controller.Q": (R, 2, 2)}
    want.update({f"modal.{k}": (N,) for k in _MODAL_ARRAYS
                 if k not in ("Phi", "C_modal")})
    want.update({f"controller.{k}": (R,) for k in ("g1", "g2", "R", "s", "d")})
    spec = meta.get("estimator")
    if spec is not None and R is not None:
        want.update(_estimator_shapes(spec, R))
    for name in "MKCD":
        base = f"structure.{name}"
        if storage.get(name) == "csr":
            nnz = archive.shape(base + ".data")
            rows = n if name != "D" else (D[0] if D is not None else None)
            want[base + ".indices"] = nnz
            want[base + ".indptr"] = (rows + 1,) if rows is not None else None
        elif name in "KC":
            want[base] = (n, n)
    for key, shape in want.items():
        got = archive.shape(key)
        if got is not None and shape is not None and None not in shape \
                and got != shape:
            raise rd.error(f"entry {key!r} has shape {got}, expected {shape}")
    ratios = archive.shape("structure.damping_ratios")
    if ratios is not None and (len(ratios) != 1 or not 1 <= ratios[0] <= n):
        raise rd.error(f"entry 'structure.damping_ratios' has shape {ratios}, "
                       f"expected (k,) with 1 <= k <= {n}")


def _meta(rd: _Reader, meta: dict, *keys, kind=None):
    """meta[k0][k1]..., or SavedDesignError naming the missing entry."""
    value = meta
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            raise rd.error(f"missing entry {'.'.join(keys)!r} in the metadata")
        value = value[key]
    if kind is not None and not isinstance(value, kind):
        raise rd.error(f"metadata entry {'.'.join(keys)!r} has the wrong type "
                       f"({type(value).__name__})")
    return value


def _check_estimator_meta(rd: _Reader, meta: dict, version: int) -> None:
    """The estimator's metadata, and only its entries, or SavedDesignError."""
    spec = meta.get("estimator")
    allowed: set = set()
    if spec is not None:
        if version < 2:
            raise rd.error("holds an estimator but is of format version 1 "
                           "(estimators came with version 2)")
        if not isinstance(spec, dict):
            raise rd.error(f"metadata entry 'estimator' has the wrong type "
                           f"({type(spec).__name__})")
        kind = spec.get("kind")
        if kind not in _ESTIMATOR_ARRAYS:
            raise rd.error(f"unknown estimator kind {_short(repr(kind))} (known: "
                           f"{', '.join(map(repr, _ESTIMATOR_ARRAYS))})")
        channels = _meta(rd, meta, "estimator", "channels", kind=list)
        if not channels or not all(isinstance(c, str) for c in channels):
            raise rd.error("metadata entry 'estimator.channels' must be a "
                           "non-empty list of plant output names")
        extra = _meta(rd, meta, "estimator", "extra_modes", kind=list)
        if not all(isinstance(j, int) and not isinstance(j, bool) and j >= 0
                   for j in extra) or len(set(extra)) != len(extra):
            raise rd.error(f"metadata entry 'estimator.extra_modes' must be "
                           f"distinct mode indices, got {_short(repr(extra))}")
        if kind == "Kalman filter":
            S0 = _meta(rd, meta, "estimator", "S0", kind=(int, float))
            if isinstance(S0, bool) or S0 < 0:
                raise rd.error(f"metadata entry 'estimator.S0' must be a PSD "
                               f">= 0, got {S0!r}")
        elif extra:
            raise rd.error("a modal filter estimates no extra modes, but "
                           "'estimator.extra_modes' lists some")
        allowed = {"sensors.noise", *_ESTIMATOR_ARRAYS[kind]}
    for key in sorted({"sensors.noise"}.union(*_ESTIMATOR_ARRAYS.values())):
        if rd.has(key) and key not in allowed:
            what = "no estimator" if spec is None else f"a {spec['kind']}"
            raise rd.error(f"entry {key!r} is not part of a design with {what}")


def _required_keys(rd: _Reader, meta: dict) -> list[str]:
    keys = ["checksum", "structure.r"]
    storage = _meta(rd, meta, "structure", "storage", kind=dict)
    for name in ("M", "K", "D") + (("C",) if "C" in storage else ()):
        kind = storage.get(name)
        base = f"structure.{name}"
        keys += [base] if kind == "dense" else \
            [base + p for p in (".data", ".indices", ".indptr", ".shape")]
    damping = _meta(rd, meta, "structure", "damping")
    if isinstance(damping, dict) and damping.get("type") == "modal":
        keys.append("structure.damping_ratios")
    keys += [f"modal.{name}" for name in _MODAL_ARRAYS]
    keys += [f"controller.{name}" for name in _CONTROLLER_ARRAYS]
    if _meta(rd, meta, "kind") == "MIMSC":
        keys += ["controller.s", "controller.d"]
    spec = meta.get("estimator")
    if spec is not None:
        keys += ["sensors.noise", *_ESTIMATOR_ARRAYS[spec["kind"]]]
    return keys


def _rebuild(rd: _Reader, meta: dict) -> ModalController:
    """Structure, ModalModel and ModalController from the stored arrays."""
    storage = _meta(rd, meta, "structure", "storage", kind=dict)
    M = rd.matrix("structure.M", storage.get("M"), None)
    if M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise rd.error(f"entry 'structure.M' has shape {M.shape}, expected a "
                       f"non-empty square matrix")
    n = M.shape[0]
    K = rd.matrix("structure.K", storage.get("K"), (n, n))
    C = rd.matrix("structure.C", storage["C"], (n, n)) if "C" in storage else None
    D = rd.matrix("structure.D", storage.get("D"), None)
    if D.shape[0] != n or D.shape[1] == 0:
        raise rd.error(f"entry 'structure.D' has shape {D.shape}, expected "
                       f"({n}, m)")
    m = D.shape[1]
    if sps.issparse(D):
        # D = I is rebuilt as the default (which also skips a costly rank
        # test of an identity for large models); np.eye is bit-identical.
        is_eye = D.shape == (n, n) and D.nnz == n and np.array_equal(
            D.indices, np.arange(n)) and np.all(D.data == 1.0)
        D = None if is_eye else D.toarray()
    r = rd.real("structure.r", (n,))
    spec = _meta(rd, meta, "structure", "damping")
    damping = None
    if spec is not None:
        kind = _meta(rd, meta, "structure", "damping", "type")
        if kind == "modal":
            ratios = rd.require("structure.damping_ratios")
            damping = ModalDamping(rd.real("structure.damping_ratios",
                                           (ratios.size,)))
        elif kind == "rayleigh":
            anchors = spec.get("anchors")
            damping = RayleighDamping(
                _meta(rd, meta, "structure", "damping", "a0", kind=(int, float)),
                _meta(rd, meta, "structure", "damping", "a1", kind=(int, float)),
                None if anchors is None else tuple(tuple(a) for a in anchors))
        else:
            raise rd.error(f"unknown damping type {kind!r}")
    try:
        structure = Structure(
            M, K, C=C, damping=damping, D=D, r=r,
            dof_names=_meta(rd, meta, "structure", "dof_names", kind=list),
            actuator_names=_meta(rd, meta, "structure", "actuator_names",
                                 kind=list),
            name=_meta(rd, meta, "structure", "name", kind=str))
    except (TypeError, ValueError) as exc:
        raise rd.error(f"the stored structure is invalid: {exc}") from None

    normalization = _meta(rd, meta, "modal", "normalization")
    if normalization not in NORMALIZATIONS:
        raise rd.error(f"unknown mode normalization {normalization!r}")
    omega = rd.require("modal.omega")
    if omega.ndim != 1 or not 1 <= omega.size <= n:
        raise rd.error(f"entry 'modal.omega' has shape {omega.shape}, expected "
                       f"(N,) with 1 <= N <= {n}")
    N = omega.size
    shapes = {"Phi": (n, N), "C_modal": (N, N)}
    modal = {name: _readonly(rd.real(f"modal.{name}", shapes.get(name, (N,))))
             for name in _MODAL_ARRAYS}
    mm = ModalModel(structure, modal["omega"], modal["xi"], modal["Phi"],
                    modal["m_star"], modal["k_star"], modal["c_star"],
                    modal["C_modal"],
                    float(_meta(rd, meta, "modal", "damping_coupling",
                                kind=(int, float))),
                    modal["participation"], modal["effective_mass"],
                    normalization)

    kind = _meta(rd, meta, "kind")
    if kind not in ("IMSC", "MIMSC"):
        raise rd.error(f"unknown controller kind {kind!r}")
    modes = _meta(rd, meta, "modes", kind=list)
    if not modes or not all(isinstance(k, int) and not isinstance(k, bool)
                            and 0 <= k < N for k in modes) \
            or len(set(modes)) != len(modes):
        raise rd.error(f"controlled modes {modes!r} must be distinct indices "
                       f"in 0..{N - 1}")
    R = len(modes)
    shapes = {"g1": (R,), "g2": (R,), "P": (m, R), "Q": (R, 2, 2), "R": (R,),
              "s": (R,), "d": (R,)}
    ctrl = {name: rd.real(f"controller.{name}", shapes[name])
            for name in _CONTROLLER_ARRAYS}
    sd = {name: rd.real(f"controller.{name}", shapes[name])
          if kind == "MIMSC" else None for name in ("s", "d")}
    design = _meta(rd, meta, "design", kind=dict)
    return ModalController(
        kind, mm, tuple(modes), ctrl["g1"], ctrl["g2"], ctrl["P"], ctrl["Q"],
        ctrl["R"], design,
        float(_meta(rd, meta, "spillover_index", kind=(int, float))),
        float(_meta(rd, meta, "riccati_residual", kind=(int, float))),
        s=sd["s"], d=sd["d"])




# ---------------------------------------------------------------------------
# verification

def _rel_diff(a, b, floor: float = 1e-300) -> float:
    """max |a - b| relative to max(max |a|, floor)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return np.inf
    if not a.size:
        return 0.0
    scale = max(float(np.max(np.abs(a))), floor)
    return float(np.max(np.abs(a - b))) / scale


def _norm(mat) -> float:
    if sps.issparse(mat):
        return float(np.sqrt((mat.multiply(mat)).sum()))
    return float(np.linalg.norm(mat))


def _coupling(C_modal: np.ndarray) -> float:
    """max |c_ij| / sqrt(c_ii c_jj), i != j (ModalModel.damping_coupling)."""
    diag = np.sqrt(np.abs(np.outer(np.diag(C_modal), np.diag(C_modal))))
    off = np.abs(C_modal - np.diag(np.diag(C_modal)))
    rel = np.divide(off, diag, out=np.zeros_like(off), where=diag > 0)
    return float(rel.max()) if rel.size else 0.0


def _redesign(c: ModalController) -> dict:
    """g1, g2, P, Q, R (s, d) and the spillover index from the stored inputs.

    The design steps of `imsc` / `mimsc` on the loaded modal model, without
    the warnings the original design already gave.
    """
    from .._core import validation as val
    from ..design.controller import allocation_matrix, spillover_index
    from ..design.checks import METHODS
    from ..design.imsc import modal_gains, mode_weights
    from ..design.modal_lqr import lqr_checked, mimsc_mode_gains, mode_system

    mm, idx, design = c.modal_model, tuple(c.modes), c.design
    method = design["method"]
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    out: dict = {}
    if c.kind == "IMSC":
        Qs, Rs = mode_weights(design["Q"], design["R"], len(idx))
        g1, g2, _ = modal_gains(mm, idx, Qs, Rs, method)
        weight = design.get("weight")
        W = None if weight is None else val.check_weight(
            weight, "weight", mm.structure.m, definite=True)
        out.update(g1=g1, g2=g2, Q=Qs, R=Rs,
                   P=allocation_matrix(mm, idx, design["allocation"], W))
    else:
        q1 = val.as_vector(design["Q1"], "Q1", length=len(idx))
        q2 = val.as_vector(design["Q2"], "Q2", length=len(idx))
        R1 = val.check_positive_scalar(design["R1"], "R1")
        sv, dv = np.empty(len(idx)), np.empty(len(idx))
        for k, j in enumerate(idx):
            ms = mm.m_star[j]
            if method == "closed-form":
                sv[k], dv[k] = mimsc_mode_gains(ms, mm.k_star[j], mm.c_star[j],
                                                q1[k], q2[k], R1)
            else:
                gain, _ = lqr_checked(mode_system(mm.omega[j], mm.xi[j]),
                                      np.array([[0.0], [1.0 / ms]]),
                                      np.diag([q1[k], q2[k]]),
                                      np.array([[R1 / ms]]))
                sv[k], dv[k] = gain[0]
        mstar = mm.m_star[list(idx)]
        out.update(g1=sv / mstar, g2=dv / mstar, s=sv, d=dv, R=R1 * mstar,
                   Q=np.stack([np.diag([a, b]) for a, b in zip(q1, q2)]),
                   P=allocation_matrix(mm, idx, "mass"))
    out["spillover_index"] = spillover_index(mm, idx, out["P"])
    return out


def _verify(rd: _Reader, c: ModalController) -> None:
    """Recompute the modes' checks and the design; raise if they disagree."""
    from ..model.eigensolvers import eigh_generalized
    from ..model.modal_analysis import _modal_damping

    mm = c.modal_model
    s = mm.structure
    M, K, Phi = s.M, s.K, mm.Phi
    lam = mm.omega ** 2
    # Normwise backward error of each stored eigenpair: independent of the
    # basis chosen inside a repeated eigenspace.
    res = np.asarray(K @ Phi) - np.asarray(M @ Phi) * lam
    nK, nM = _norm(K), _norm(M)
    backward = np.linalg.norm(res, axis=0) / (
        (nK + lam * nM) * np.linalg.norm(Phi, axis=0))
    rtol = config.get("verify_rtol")
    if np.max(backward) > rtol:
        j = int(np.argmax(backward))
        raise rd.error(f"verification failed: stored mode {j} is not an "
                       f"eigenvector of the stored M, K (backward error "
                       f"{backward[j]:.3g} > {rtol:g})")
    fresh, _ = eigh_generalized(M, K, mm.n_modes)
    # Eigenvalues are accurate to round-off relative to the largest one
    # of the problem, which for a few modes of a large model is ~||K||/||M||.
    tol = rtol * max(float(np.max(np.abs(fresh))), 1e-300) \
        + 1e3 * np.finfo(float).eps * nK / nM
    bad = np.flatnonzero(np.abs(fresh - lam) > tol)
    if bad.size:
        j = int(bad[0])
        raise rd.error(f"verification failed: omega^2 of mode {j} is "
                       f"{lam[j]:.12g} in the file but {fresh[j]:.12g} "
                       f"recomputed")
    mstar = np.einsum("ij,ij->j", Phi, np.asarray(M @ Phi))
    checks = {"m_star": (mm.m_star, mstar), "k_star": (mm.k_star, mm.m_star * lam)}
    if mm.normalization == "unit":
        checks["unit normalization"] = (np.ones(mm.n_modes),
                                        np.linalg.norm(Phi, axis=0))
    elif mm.normalization == "mass":
        checks["mass normalization"] = (np.ones(mm.n_modes), mstar)
    else:
        checks["max normalization"] = (np.ones(mm.n_modes),
                                       np.max(np.abs(Phi), axis=0))

    # Everything else the modal model stores follows from the stored Phi,
    # omega and the structure's damping and r: recomputed as modal_analysis
    # computes it.
    C_modal, xi = _modal_damping(s, Phi, mm.omega, mstar, lam)
    Mr = Phi.T @ np.asarray(s.M @ s.r)
    checks.update({"xi": (mm.xi, xi), "C_modal": (mm.C_modal, C_modal),
                   "c_star": (mm.c_star, np.diag(C_modal)),
                   "participation": (mm.participation, Mr / mstar),
                   "effective_mass": (mm.effective_mass, Mr ** 2 / mstar),
                   "damping_coupling": (mm.damping_coupling,
                                        _coupling(C_modal))})
    try:
        again = _redesign(c)
    except KeyError as exc:
        raise rd.error(f"verification failed: design input {exc} is missing") \
            from None
    except (TypeError, ValueError) as exc:
        raise rd.error(f"verification failed: the stored inputs do not give "
                       f"a design: {exc}") from None
    for name in ("g1", "g2", "P", "Q", "R", "s", "d"):
        if getattr(c, name) is not None:
            checks[name] = (getattr(c, name), again[name])
    # The spillover index and the damping coupling are themselves relative
    # (0 when exact): compared absolutely below 1.
    checks["spillover_index"] = (c.spillover_index, again["spillover_index"])
    for name, (a, b) in checks.items():
        diff = _rel_diff(a, b, 1.0 if name in ("spillover_index",
                                               "damping_coupling") else 1e-300)
        if not diff <= config.get("verify_rtol"):
            raise rd.error(f"verification failed: {name} differs from its "
                           f"recomputation by {diff:.3g} (relative) > "
                           f"{config.get('verify_rtol'):g}")
