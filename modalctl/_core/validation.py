"""Argument checks shared by the public functions.

Each check raises a `ValueError` or `TypeError` whose message names the
argument and the problem in the user's terms, so that bad input never
surfaces as a numpy traceback from deep inside a computation.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
import scipy.sparse as sps

from . import config

__all__: list[str] = []


def as_matrix(value: Any, name: str, *, allow_sparse: bool = True):
    """Return `value` as a float 2-D ndarray or a CSR sparse matrix."""
    if value is None:
        raise TypeError(f"{name} must be a 2-D array, got None")
    if sps.issparse(value):
        if not allow_sparse:
            raise TypeError(f"{name} must be a dense array, got a sparse matrix")
        if np.iscomplexobj(value.data):
            raise TypeError(f"{name} must be real, got complex values")
        mat = sps.csr_matrix(value, dtype=float)
        if not np.all(np.isfinite(mat.data)):
            raise ValueError(f"{name} must contain only finite values "
                             f"(found NaN or inf)")
        return mat
    try:
        # numpy would silently drop an imaginary part (with a warning only)
        if np.iscomplexobj(value):
            raise TypeError("got complex values")
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a 2-D array of real numbers: {exc}") \
            from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array, got {arr.ndim}-D with "
                         f"shape {arr.shape}")
    check_finite(arr, name)
    return arr


def as_vector(value: Any, name: str, *, length: int | None = None) -> np.ndarray:
    """Return `value` as a finite float 1-D ndarray (scalars are broadcast)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number or a 1-D array of numbers: "
                        f"{exc}") from None
    if arr.ndim == 0:
        if length is None:
            arr = arr.reshape(1)
        else:
            arr = np.full(length, float(arr))
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape "
                         f"{arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name} must have {length} entries, got {arr.shape[0]}")
    check_finite(arr, name)
    return arr


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise ValueError naming the first non-finite entry of `arr`."""
    bad = ~np.isfinite(arr)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{name} must contain only finite values: "
                         f"{name}[{_fmt_index(where)}] = {arr[idx]}")


def _fmt_index(idx) -> str:
    return ", ".join(str(i) for i in idx) if isinstance(idx, tuple) else str(idx)


def check_square(mat, name: str, n: int | None = None) -> int:
    """Check that `mat` is square (and n x n if `n` is given); return its size."""
    rows, cols = mat.shape
    if rows != cols:
        raise ValueError(f"{name} must be square, got shape {mat.shape}")
    if n is not None and rows != n:
        raise ValueError(f"{name} must be {n} x {n} to match M, got shape "
                         f"{mat.shape}")
    if rows == 0:
        raise ValueError(f"{name} must have at least one row and column")
    return rows


def check_symmetric(mat, name: str, rtol: float | None = None) -> None:
    """Check symmetry to a relative tolerance, naming the worst pair.

    Matrices assembled in floating point (finite elements, identified
    models) are symmetric only to round-off: `rtol` defaults to the
    configuration key ``symmetry_rtol`` (1e-8).
    """
    if rtol is None:
        rtol = config.get("symmetry_rtol")
    diff = mat - mat.T
    scale = abs(mat).max() if mat.shape[0] else 0.0
    if sps.issparse(diff):
        diff = diff.tocoo()
        if diff.nnz == 0:
            return
        k = int(np.argmax(np.abs(diff.data)))
        worst, i, j = abs(diff.data[k]), int(diff.row[k]), int(diff.col[k])
    else:
        i, j = np.unravel_index(int(np.argmax(np.abs(diff))), diff.shape)
        worst = abs(diff[i, j])
    if worst > rtol * scale:
        a_ij = mat[i, j]
        a_ji = mat[j, i]
        raise ValueError(f"{name} must be symmetric: {name}[{i}, {j}] = "
                         f"{float(a_ij):.6g} but {name}[{j}, {i}] = "
                         f"{float(a_ji):.6g}")


def min_eigenvalue(mat) -> tuple[float, float]:
    """Smallest eigenvalue and largest |eigenvalue| of a symmetric matrix.

    For sparse matrices only a definiteness test is affordable; there the
    smallest pivot of a symmetric LU factorisation stands in (its sign equals
    that of the smallest eigenvalue by Sylvester's law of inertia).
    """
    if sps.issparse(mat):
        import scipy.sparse.linalg as spla
        scale = float(abs(mat).max())
        if _is_diagonal(mat):
            d = mat.diagonal()
            return float(d.min()), scale
        try:
            lu = spla.splu(sps.csc_matrix(mat), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular
            return 0.0, scale
        piv = lu.U.diagonal()
        return float(piv.min()), scale
    w = np.linalg.eigvalsh(mat)
    return float(w[0]), float(np.abs(w).max())


def _is_diagonal(mat) -> bool:
    if sps.issparse(mat):
        coo = mat.tocoo()
        return bool(np.all(coo.row[coo.data != 0] == coo.col[coo.data != 0]))
    return bool(np.count_nonzero(mat - np.diag(np.diag(mat))) == 0)


is_diagonal = _is_diagonal


def check_positive_definite(mat, name: str) -> None:
    """Raise ValueError unless the symmetric matrix `mat` is positive definite."""
    lam, scale = min_eigenvalue(mat)
    if not lam > 1e-13 * scale or scale == 0:
        # For sparse input min_eigenvalue returns a pivot, not an eigenvalue.
        what = "pivot (LDL^T)" if sps.issparse(mat) and not _is_diagonal(mat) \
            else "eigenvalue"
        raise ValueError(f"{name} must be positive definite: its smallest "
                         f"{what} is {lam:.6g}")


def check_positive_semidefinite(mat, name: str, rtol: float = 1e-10) -> None:
    """Raise ValueError unless `mat` is positive semi-definite (to `rtol`)."""
    if sps.issparse(mat):
        # Shift by a tiny multiple of the scale so that a singular PSD matrix
        # (a free-floating structure) factorises; a truly indefinite one still
        # shows a negative pivot.
        scale = float(abs(mat).max())
        shifted = mat + rtol * scale * sps.identity(mat.shape[0], format="csr")
        lam, _ = min_eigenvalue(shifted)
        if lam < 0:
            raise ValueError(f"{name} must be positive semi-definite: a "
                             f"negative pivot {lam:.6g} shows a negative "
                             f"eigenvalue")
        return
    lam, scale = min_eigenvalue(mat)
    if lam < -rtol * scale:
        raise ValueError(f"{name} must be positive semi-definite: its smallest "
                         f"eigenvalue is {lam:.6g}")


def check_weight(value: Any, name: str, size: int, *, definite: bool) -> np.ndarray:
    """A symmetric weight matrix from a scalar, a vector (diagonal) or a matrix.

    Non-symmetric input is an error (rather than being silently
    symmetrised), since it usually means the user passed the wrong matrix.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number or an array: {exc}") from None
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        if arr.shape[0] != size:
            raise ValueError(f"{name} given as a vector must have {size} "
                             f"entries (the diagonal), got {arr.shape[0]}")
        arr = np.diag(arr)
    elif arr.shape != (size, size):
        raise ValueError(f"{name} must be a scalar, a vector of {size} or a "
                         f"{size} x {size} matrix, got shape {arr.shape}")
    check_finite(arr, name)
    check_symmetric(arr, name)
    arr = 0.5 * (arr + arr.T)
    if definite:
        check_positive_definite(arr, name)
    else:
        check_positive_semidefinite(arr, name)
    return arr


def check_real(value: Any, name: str, expect: str = "real numbers") -> None:
    """TypeError for a bool, string or complex value (or entry of one).

    numpy would read True as 1, "2" as 2 and drop an imaginary part with at
    most a ComplexWarning, so these are refused before any conversion. For
    weights and other array-like arguments; `expect` says what is wanted
    ("a real number or one per controlled mode").
    """
    stack = [value]
    while stack:
        x = stack.pop()
        if isinstance(x, (list, tuple)):
            stack.extend(x)
            continue
        if isinstance(x, np.ndarray):
            kind = x.dtype.kind
            if kind == "O":
                stack.extend(x.ravel().tolist())
                continue
            what = {"b": "booleans", "U": "strings", "S": "strings",
                    "c": "complex values"}.get(kind)
        elif isinstance(x, (bool, np.bool_)):
            what = "a boolean"
        elif isinstance(x, (str, bytes)):
            what = "a string"
        elif isinstance(x, (complex, np.complexfloating)):
            what = "a complex value"
        else:
            what = None
        if what:
            try:
                small = np.size(value) <= 6
            except ValueError:  # a ragged nesting
                small = False
            shown = repr(value) if small else f"a {type(value).__name__}"
            raise TypeError(f"{name} must be {expect}, got {what} in {shown}")


#: The bounds `check_scalar` knows, in the two wordings of the package's
#: messages (both pinned in docs/errors.md): symbols (designers, analysis)
#: and words (ground motions); the value: whether 0 is allowed.
_BOUNDS = {"> 0": False, ">= 0": True, "positive": False, "non-negative": True}


def check_scalar(value: Any, name: str, unit: str = "", *, bound: str | None = None,
                 strict: bool = False) -> float:
    """A finite real scalar as a float, optionally bounded below by 0.

    Parameters
    ----------
    value : Any
        The argument.
    name : str
        Its name, for the messages.
    unit : str, optional
        Appended to the value in a worded bound's message (``" s"``).
    bound : {None, "> 0", ">= 0", "positive", "non-negative"}, optional
        The bound and its wording: ``"S0 must be > 0, got -1.0"`` or
        ``"dt must be positive, got -0.01 s"``.
    strict : bool, optional
        Accept only a `numbers.Real` that is not a bool (TypeError naming
        the type otherwise); default: anything `float` takes.

    Raises
    ------
    TypeError
        If `value` is not a real number.
    ValueError
        If it is NaN or infinite, or outside `bound`.
    """
    if strict:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TypeError(f"{name} must be a real number, got "
                            f"{type(value).__name__} {value!r}")
        x = float(value)
    else:
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    if bound is not None and (x < 0 or (x == 0 and not _BOUNDS[bound])):
        got = f"{x:g}{unit}" if bound[0].isalpha() else f"{x}{unit}"
        raise ValueError(f"{name} must be {bound}, got {got}")
    return x


def check_positive_scalar(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """A finite real scalar > 0 (or >= 0): `check_scalar` with a symbolic bound."""
    return check_scalar(value, name, bound=">= 0" if allow_zero else "> 0")


def nonempty_list(value: Any, type_message: str, empty_message: str) -> list:
    """`value` as a list: TypeError(`type_message`) if it is not iterable,
    ValueError(`empty_message`) if it is empty."""
    try:
        items = list(value)
    except TypeError:
        raise TypeError(type_message) from None
    if not items:
        raise ValueError(empty_message)
    return items


def readonly(values, dtype=None) -> np.ndarray:
    """A read-only copy of `values`, so frozen results cannot be mutated."""
    arr = np.array(values, dtype=dtype)
    arr.flags.writeable = False
    return arr


def markdown_table(header, rows) -> list[str]:
    """Lines of a GitHub pipe table from a header and rows of strings."""
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]
