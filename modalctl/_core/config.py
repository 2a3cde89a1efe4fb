"""modalctl's configuration: a few documented keys, read at call time.

``defaults`` maps each key to its process-wide value (python-control's
``control.config.defaults`` style; modalctl never changes
``control.config``). ``override(**keys)`` changes keys for the code run
inside a ``with`` block only; it is based on `contextvars`, so other
threads and asyncio tasks do not see the change (a new thread starts from
``defaults``). Functions read the value in force when they are called.

Keys
----
Every tunable threshold of modalctl is one of these keys (defaults are the
values the paper reproduction and the test suite were made with).

======================== ========= ======= =====================================
key                      default   unit    meaning
======================== ========= ======= =====================================
spillover_warning_index  0.1       1       `imsc`/`mimsc` warn above this index
spillover_exact_index    1e-8      1       spillover index counted as round-off
damping_coupling_warning 1e-3      1       modal damping coupling that warns
same_model_rtol          1e-8      1       T = F Phi counts as a mode selection
separation_rtol          1e-3      1       modal pole distance joining the core
coupling_rtol            1e-8      1       mode-estimator coupling counted as zero
riccati_rtol             1e-9      1       Riccati residual trusted at most
closed_form_rtol         1e-6      1       LQR vs. closed form agreement
symmetry_rtol            1e-8      1       asymmetry accepted in M, K, C, Q
verify_rtol              1e-10     1       saved-design verification tolerance
all_modes_limit          2000      DOFs    up to here every mode is kept
default_modes            200       modes   modes kept above `all_modes_limit`
dense_eigen_limit        2000      DOFs    dense eigensolver for > n/4 modes
dense_eigen_small        200       DOFs    dense eigensolver always
dense_damping_limit      5000      DOFs    largest dense modal-damping C
dense_influence_limit    2000      DOFs    largest dense default D = I
dense_plant_limit        5000      DOFs    largest dense plant / closed loop
interconnect_limit       100       DOFs    `ct.interconnect` route up to here
stability_check_limit    500       DOFs    closed-loop poles checked up to here
statespace_mode_limit    2500      modes   largest `ModalClosedLoop` export
dense_preference         1.25      1       modal route speed-up that picks it
frequency_points         800       1       default frequency grid points
force_channels           10        1       u[j] tabulated up to this m
modal_output_chunk       256       1       outputs per modal evaluation block
======================== ========= ======= =====================================

spillover_warning_index : float, default 0.1
    `imsc` and `mimsc` warn (`SpilloverWarning`) when the design's
    spillover index ||D P - M Phi_c||_M^-1 / ||M Phi_c||_M^-1 exceeds this
    value: with the default, when the forces the actuators put into the
    uncontrolled modes exceed 10 % of those they put into the controlled
    ones. Indices up to `spillover_exact_index` are round-off and never
    warn; 0 warns whenever spillover is not eliminated, ``math.inf`` never.
    One threshold for both designs: with m = R actuators their allocations
    coincide, and so do their warnings. (``mimsc(..., strict=True)``
    refuses any index above `spillover_exact_index` whatever this key says.)
spillover_exact_index : float, default 1e-8
    Spillover index up to which spillover counts as eliminated (round-off).
damping_coupling_warning : float, default 1e-3
    Largest off-diagonal modal damping |c_ij| / sqrt(c_ii c_jj) above which
    `modal_analysis` warns (`DampingCouplingWarning`): the damping is then
    non-classical.
same_model_rtol : float, default 1e-8
    The controller's modal filter read on the evaluation modes, T = F Phi,
    counts as a selection of the controlled modes (the same model: the
    loop decouples, the closed form of Eq. (27) holds) when it differs from
    one by at most this, entry by entry; one tolerance for the modal loop
    and `spillover`.
separation_rtol : float, default 1e-3
    An uncontrolled mode whose poles lie within this relative distance of
    a pole of the modal loop's dense core joins the core (its decoupling
    Sylvester equation would be ill-conditioned).
coupling_rtol : float, default 1e-8
    In the modal loop with an estimator, an evaluation mode's control
    spillover ||W_i|| (the modal force it gets per unit modal control
    force) or observation ||L_k y_i|| (what it puts into the estimator)
    at most this, relative to the largest of its kind over the evaluation
    modes, is round-off of an exact zero (MIMSC with D = I and classical
    damping): the mode is then upstream or downstream of the estimator
    (a 2x2 block), not in its dense core. The level of `same_model_rtol`:
    computed mode shapes are orthogonal to about 1e-11 (iterative and
    tridiagonal eigensolvers of large models).
riccati_rtol : float, default 1e-9
    Relative residual of a per-mode `control.lqr` Riccati solution above
    which it is not trusted (`DesignError`; ``method="closed-form"`` never
    solves a Riccati equation).
closed_form_rtol : float, default 1e-6
    Relative tolerance of `check_against_closed_form`.
symmetry_rtol : float, default 1e-8
    Relative asymmetry accepted in a matrix that must be symmetric.
verify_rtol : float, default 1e-10
    Relative tolerance with which `load_design` re-verifies a saved design.
all_modes_limit : int, default 2000
    Up to this many DOFs a controller's modal model holds every mode,
    `spillover` covers every mode, the modal loop may keep all modes and
    offers every output, and ``closed_loop(method="auto")`` keeps the dense
    (exact) route for an explicit C not known to be classical.
default_modes : int, default 200
    Modes kept by the modal loop and `spillover` when not all are.
dense_eigen_limit : int, default 2000
    Up to this many DOFs the eigensolver's "auto" rule solves a sparse
    problem densely when more than n/4 modes are wanted.
dense_eigen_small : int, default 200
    Up to this many DOFs the "auto" rule always solves densely.
dense_damping_limit : int, default 5000
    Largest model whose modal damping forms the dense n x n C.
dense_influence_limit : int, default 2000
    Above this many DOFs the default influence matrix D = I is sparse.
dense_plant_limit : int, default 5000
    Largest model of which `plant` and the dense `closed_loop` routes build
    a `StateSpace` (2n states).
interconnect_limit : int, default 100
    ``closed_loop(method="statespace")`` uses `control.interconnect` up to
    this many DOFs, the direct assembly above.
stability_check_limit : int, default 500
    Largest model whose closed-loop poles are checked (an eigenvalue solve
    of 2n states) when a controller acts on another structure than its own.
statespace_mode_limit : int, default 2500
    Most modes of which `ModalClosedLoop.to_statespace` forms dense
    matrices.
dense_preference : float, default 1.25
    ``closed_loop(method="auto")`` takes the modal route once it is
    estimated this many times faster than the dense one.
frequency_points : int, default 800
    Points of the default logarithmic frequency grid (the damped natural
    frequencies of all poles are added to it, so lightly damped peaks are
    never cut off between grid points).
force_channels : int, default 10
    Frequency tables list every actuator force u[j] up to this many
    actuators (above, the force vector u only).
modal_output_chunk : int, default 256
    Outputs a modal loop evaluates at once in frequency tables (memory).

Integer keys take integers >= 0 (`default_modes`, `frequency_points` and
`modal_output_chunk` >= 1); real keys take reals >= 0 (`dense_preference`
> 0), ``math.inf`` where "never" makes sense.

Examples
--------
>>> import modalctl
>>> modalctl.config.defaults["spillover_warning_index"]
0.1
>>> with modalctl.config.override(spillover_warning_index=1.0):
...     modalctl.config.get("spillover_warning_index")
1.0
"""

from __future__ import annotations

import math
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager
from contextvars import ContextVar
from numbers import Integral, Real
from types import MappingProxyType
from typing import Any

__all__ = ["defaults", "override", "get"]


def _check_index(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"configuration key {key!r} must be a real number, got "
                        f"{value!r}")
    value = float(value)
    if math.isnan(value) or value < 0:
        raise ValueError(f"configuration key {key!r} must be >= 0 (math.inf "
                         f"to never warn), got {value!r}")
    return value


def _check_count(key: str, value: Any, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"configuration key {key!r} must be an integer, got "
                        f"{value!r}")
    if value < low:
        raise ValueError(f"configuration key {key!r} must be >= {low}, got "
                         f"{value!r}")
    return int(value)


def _check_positive_count(key: str, value: Any) -> int:
    return _check_count(key, value, 1)


def _check_positive(key: str, value: Any) -> float:
    value = _check_index(key, value)
    if value == 0:
        raise ValueError(f"configuration key {key!r} must be > 0, got {value!r}")
    return value


# key -> (default value, validator returning the value to store)
_KEYS = {
    "spillover_warning_index": (0.1, _check_index),
    "spillover_exact_index": (1e-8, _check_index),
    "damping_coupling_warning": (1e-3, _check_index),
    "same_model_rtol": (1e-8, _check_index),
    "separation_rtol": (1e-3, _check_index),
    "coupling_rtol": (1e-8, _check_index),
    "riccati_rtol": (1e-9, _check_index),
    "closed_form_rtol": (1e-6, _check_index),
    "symmetry_rtol": (1e-8, _check_index),
    "verify_rtol": (1e-10, _check_index),
    "all_modes_limit": (2000, _check_count),
    "default_modes": (200, _check_positive_count),
    "dense_eigen_limit": (2000, _check_count),
    "dense_eigen_small": (200, _check_count),
    "dense_damping_limit": (5000, _check_count),
    "dense_influence_limit": (2000, _check_count),
    "dense_plant_limit": (5000, _check_count),
    "interconnect_limit": (100, _check_count),
    "stability_check_limit": (500, _check_count),
    "statespace_mode_limit": (2500, _check_count),
    "dense_preference": (1.25, _check_positive),
    "frequency_points": (800, _check_positive_count),
    "force_channels": (10, _check_count),
    "modal_output_chunk": (256, _check_positive_count),
}


def _checked(key: str, value: Any) -> Any:
    if key not in _KEYS:
        raise KeyError(f"unknown modalctl configuration key {key!r}; the keys "
                       f"are {sorted(_KEYS)}")
    return _KEYS[key][1](key, value)


class _Defaults(MutableMapping):
    """The process-wide values: known keys only, each value checked when set."""

    def __init__(self):
        self._values = {k: v for k, (v, _) in _KEYS.items()}

    def __getitem__(self, key: str) -> Any:
        if key not in self._values:
            _checked(key, None)  # raises the KeyError naming the known keys
        return self._values[key]

    def __setitem__(self, key: str, value: Any) -> None:
        self._values[key] = _checked(key, value)

    def __delitem__(self, key: str) -> None:
        raise TypeError(f"modalctl configuration keys cannot be deleted; set "
                        f"{key!r} back to its documented default instead")

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"modalctl.config.defaults({self._values!r})"


#: Process-wide values of the configuration keys (see the module docstring).
defaults = _Defaults()

_OVERRIDES: ContextVar = ContextVar("modalctl_config_overrides",
                                    default=MappingProxyType({}))


@contextmanager
def override(**keys: Any) -> Iterator[None]:
    """Change configuration keys inside a ``with`` block, for this context only.

    Parameters
    ----------
    **keys
        Key = value pairs (see the module docstring for the keys).

    Raises
    ------
    TypeError
        For an unknown key or a value of the wrong type.
    ValueError
        For a value out of range.

    Examples
    --------
    >>> import math, modalctl
    >>> with modalctl.config.override(spillover_warning_index=math.inf):
    ...     pass  # designs made here never warn about spillover
    """
    new = dict(_OVERRIDES.get())
    for key, value in keys.items():
        try:
            new[key] = _checked(key, value)
        except KeyError as exc:
            raise TypeError(exc.args[0]) from None
    token = _OVERRIDES.set(MappingProxyType(new))
    try:
        yield
    finally:
        _OVERRIDES.reset(token)


def get(key: str) -> Any:
    """The value of `key` in force here: an active `override`, else `defaults`.

    Raises
    ------
    KeyError
        For an unknown key.
    """
    over = _OVERRIDES.get()
    return over[key] if key in over else defaults[key]
