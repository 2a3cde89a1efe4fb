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
- the modalctl version, the format version, the library versions it was
  written with, and a SHA-256 checksum over all the arrays.

Nothing is pickled: files are written from numeric and text arrays only and
read with ``allow_pickle=False``, so loading a file cannot run code.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import tempfile
import warnings
import zipfile
from importlib.metadata import PackageNotFoundError, version as _dist_version
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sps

from ._validation import readonly as _readonly
from .controller import ModalController
from .damping import ModalDamping, RayleighDamping
from .exceptions import SavedDesignError
from .modal_analysis import NORMALIZATIONS, ModalModel
from .structure import Structure

__all__ = ["save_controller", "load_controller", "versions", "FORMAT_NAME",
           "FORMAT_VERSION"]

#: Value of the ``format`` entry that marks a modalctl design archive.
FORMAT_NAME = "modalctl saved design"
#: Layout version of the archive; files of a newer layout are refused.
FORMAT_VERSION = 1

# A release number such as 0.1.0, 1.2, 2.0.0rc1 or 0.2.dev3+g1234 (PEP 440).
_VERSION_RE = re.compile(r"\d+(\.\d+)+((a|b|rc)\d+)?(\.post\d+)?(\.dev\d+)?"
                         r"(\+[A-Za-z0-9.]+)?")

# Relative agreement required of a recomputed design (load with verify=True).
VERIFY_RTOL = 1e-10

_MODAL_ARRAYS = ("omega", "xi", "Phi", "m_star", "k_star", "c_star", "C_modal",
                 "participation", "effective_mass")
_CONTROLLER_ARRAYS = ("g1", "g2", "P", "Q", "R")


def versions() -> dict[str, str]:
    """Versions of modalctl, Python and the libraries that compute its results.

    Returns
    -------
    dict of str to str
        Keys ``"modalctl"``, ``"python"``, ``"python-control"``,
        ``"slycot"`` (``"not installed"`` when absent; `control.lqr` then
        uses scipy), ``"numpy"`` and ``"scipy"``. Printed beside results so
        that they can be reproduced.

    Examples
    --------
    >>> import modalctl
    >>> sorted(modalctl.versions())
    ['modalctl', 'numpy', 'python', 'python-control', 'scipy', 'slycot']
    """
    import control
    import scipy

    from . import __version__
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


def _write_archive(path: Path, arrays: dict) -> None:
    """Write `arrays` plus their checksum to `path`, atomically."""
    arrays = dict(arrays)
    arrays["checksum"] = np.array(_checksum(arrays))
    # Written beside the target and renamed, so that an interrupted save
    # never leaves a truncated file under the final name.
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp",
                               dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _check_path(path: Any) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got "
                        f"{type(path).__name__}")
    return Path(path)


def save_controller(controller: ModalController, path: str | os.PathLike) -> Path:
    """Save a design, with its structure and modal model, to an ``.npz`` file.

    Parameters
    ----------
    controller : ModalController
        The design (from `imsc` or `mimsc`).
    path : str or os.PathLike
        File to write (overwritten if it exists); no suffix is added.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    TypeError
        If `controller` is not a ModalController, `path` is not a path, or
        the design dict holds a value that cannot be stored as JSON.
    OSError
        If the file cannot be written.

    See Also
    --------
    load_controller, ModalController.save

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> p = modalctl.save_controller(c, "design.npz")        # doctest: +SKIP
    >>> c2 = modalctl.load_controller(p)                    # doctest: +SKIP
    """
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or "
                        f"mimsc), got {type(controller).__name__}")
    path = _check_path(path)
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
    # allow_nan=False: every stored number is finite by construction, and
    # NaN is not JSON.
    text = json.dumps(meta, default=_json_default, allow_nan=False, indent=1)
    from . import __version__
    arrays.update({"format": np.array(FORMAT_NAME),
                   "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
                   "modalctl_version": np.array(__version__),
                   "meta": np.array(text)})
    _write_archive(path, arrays)
    return path


# ---------------------------------------------------------------------------
# reading

class _Reader:
    """Typed access to the arrays of an archive, with errors naming the file."""

    def __init__(self, path: Path, arrays: dict):
        self.path, self.arrays = path, arrays

    def error(self, text: str) -> SavedDesignError:
        return SavedDesignError(f"{self.path}: {text}")

    def require(self, key: str) -> np.ndarray:
        if key not in self.arrays:
            raise self.error(f"missing entry {key!r}; the file is not a "
                             f"complete modalctl design")
        return self.arrays[key]

    def text(self, key: str) -> str:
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


def _read_archive(path: Path) -> dict:
    """All arrays of an .npz file, or SavedDesignError if it cannot be read."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such design file")
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic == b"\x93NUMPY":
        raise SavedDesignError(f"{path}: not a modalctl design file (a single "
                               f".npy array, not an .npz archive)")
    if not zipfile.is_zipfile(path):
        raise SavedDesignError(f"{path}: not a readable modalctl design file "
                               f"(not a complete .npz archive: the file is "
                               f"truncated or was not written by "
                               f"save_controller)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except Exception as exc:  # zip, npy and pickle refusals all mean: unreadable
        raise SavedDesignError(f"{path}: not a readable modalctl design file "
                               f"(corrupted .npz archive: "
                               f"{type(exc).__name__}: {exc})") from None


def load_controller(path: str | os.PathLike, *, verify: bool = False) -> ModalController:
    """Load a design saved by `save_controller` (or `ModalController.save`).

    The structure, the modal model and the controller are rebuilt from the
    stored arrays without recomputing anything, so the gains are bit for bit
    those that were saved.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    verify : bool, optional
        Also recompute the design from the stored inputs and check that it
        agrees to a relative 1e-10: that the stored modes are eigenpairs of
        the stored (M, K) with the stored normalisation and the lowest
        frequencies, and that `imsc` / `mimsc` on the stored modal model
        reproduce g1, g2, P (and s, d) and the spillover index.

    Returns
    -------
    ModalController

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    SavedDesignError
        (a ValueError) if the file is not a readable .npz archive (e.g.
        truncated), is not a modalctl design, was written by a newer format
        version, has a malformed version, lacks an entry, fails its SHA-256
        checksum, holds arrays of the wrong shape, dtype or non-finite
        values, or (with ``verify=True``) does not reproduce. The message
        names the file and the problem.
    TypeError
        If `path` is not a path.

    Examples
    --------
    >>> import modalctl
    >>> c = modalctl.load_controller("design.npz")           # doctest: +SKIP
    >>> c.g1                                                # doctest: +SKIP
    """
    path = _check_path(path)
    if not isinstance(verify, (bool, np.bool_)):
        raise TypeError(f"verify must be True or False, got {verify!r}")
    rd = _Reader(path, _read_archive(path))
    if "format" not in rd.arrays:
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
                       f"modalctl reads version {FORMAT_VERSION}); {why}")
    written = rd.text("modalctl_version")
    if not _VERSION_RE.fullmatch(written):
        raise rd.error(f"modalctl_version {written!r} is not a version number "
                       f"such as '0.1.0'")
    try:
        meta = json.loads(rd.text("meta"))
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except ValueError as exc:
        raise rd.error(f"entry 'meta' is not valid JSON: {exc}") from None
    for key in _required_keys(rd, meta):
        rd.require(key)
    stored = rd.text("checksum")
    if stored != _checksum(rd.arrays):
        raise rd.error("checksum mismatch: the arrays differ from those the "
                       "SHA-256 checksum was computed over when the file was "
                       "written (corrupted or edited file)")
    controller = _rebuild(rd, meta)
    if verify:
        _verify(rd, controller)
    return controller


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


def _verify(rd: _Reader, c: ModalController) -> None:
    """Recompute the modes' checks and the design; raise if they disagree."""
    from ._eigen import eigh_generalized
    from .imsc import imsc
    from .mimsc import mimsc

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
    if np.max(backward) > VERIFY_RTOL:
        j = int(np.argmax(backward))
        raise rd.error(f"verification failed: stored mode {j} is not an "
                       f"eigenvector of the stored M, K (backward error "
                       f"{backward[j]:.3g} > {VERIFY_RTOL:g})")
    fresh, _ = eigh_generalized(M, K, mm.n_modes)
    # Eigenvalues are accurate to round-off relative to the largest one
    # of the problem, which for a few modes of a large model is ~||K||/||M||.
    tol = VERIFY_RTOL * max(float(np.max(np.abs(fresh))), 1e-300) \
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

    design = c.design
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if c.kind == "IMSC":
                again = imsc(mm, list(c.modes), design["Q"], design["R"],
                             allocation=design["allocation"],
                             weight=design.get("weight"),
                             method=design["method"])
            else:
                again = mimsc(mm, list(c.modes), design["Q1"], design["Q2"],
                              design["R1"], method=design["method"])
    except KeyError as exc:
        raise rd.error(f"verification failed: design input {exc} is missing") \
            from None
    except (TypeError, ValueError) as exc:
        raise rd.error(f"verification failed: the stored inputs do not give "
                       f"a design: {exc}") from None
    for name in ("g1", "g2", "P", "Q", "R", "s", "d"):
        if getattr(c, name) is not None:
            checks[name] = (getattr(c, name), getattr(again, name))
    # The spillover index is itself relative (0 when exact): compared
    # absolutely below 1.
    checks["spillover_index"] = (c.spillover_index, again.spillover_index)
    for name, (a, b) in checks.items():
        diff = _rel_diff(a, b, 1.0 if name == "spillover_index" else 1e-300)
        if not diff <= VERIFY_RTOL:
            raise rd.error(f"verification failed: {name} differs from its "
                           f"recomputation by {diff:.3g} (relative) > "
                           f"{VERIFY_RTOL:g}")
