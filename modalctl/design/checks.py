"""Checks shared by the designers (`imsc`, `mimsc`) and the saved-design reader.

The stability of the designed and of the uncontrolled modes and the
spillover threshold: the same rules for every design, so they live here
rather than in one designer imported by another. (The type check of
weights, `check_real`, is one of the package's argument checks in
`_core.validation`.)
"""

from __future__ import annotations

import warnings

import numpy as np

from .._core import config
from .._core.exceptions import DesignError, StabilityWarning
from ..model.modal_analysis import ModalModel

__all__ = ["METHODS", "check_stable", "warn_uncontrolled", "spillover_exceeds_threshold"]

METHODS = ("closed-form", "lqr")


def check_stable(mm: ModalModel, idx: tuple, g1: np.ndarray, g2: np.ndarray,
                 kind: str) -> None:
    """Raise DesignError unless every controlled mode is asymptotically stable.

    A mode's closed loop q'' + (2 xi omega + g2) q' + (omega^2 + g1) q = 0
    is stable iff both coefficients are positive; a zero weight on a rigid
    or undamped mode leaves it marginally stable.
    """
    bad = np.flatnonzero(~(np.isfinite(g1) & np.isfinite(g2)))
    if bad.size:
        raise DesignError(f"{kind} gains of controlled mode {idx[int(bad[0])]} "
                          f"overflow (g1 = {g1[bad[0]]}, g2 = {g2[bad[0]]}): the "
                          f"state weights are too large for the control "
                          f"weight; rescale the weights")
    damp = mm.two_xi_omega[list(idx)] + g2
    stiff = mm.omega[list(idx)] ** 2 + g1
    bad = np.flatnonzero((damp <= 0) | (stiff <= 0))
    if bad.size:
        j = idx[int(bad[0])]
        raise DesignError(f"{kind} design leaves controlled mode {j} unstable or "
                          f"marginally stable (closed-loop damping "
                          f"{damp[bad[0]]:.3g} 1/s, stiffness {stiff[bad[0]]:.3g} "
                          f"1/s^2): give it a positive weight in Q")


def warn_uncontrolled(mm: ModalModel, idx: tuple, kind: str) -> None:
    """Warn when an uncontrolled mode keeps the closed loop from being stable.

    For classical damping the nominal closed loop has the designed poles of
    the controlled modes and the open-loop poles of the others (L_c P = I
    makes it block triangular), so an undamped or rigid-body uncontrolled
    mode leaves it only marginally stable. The modes not computed are
    undamped exactly when the structure has no damping at all.
    """
    s = mm.structure
    unc = np.setdiff1d(np.arange(mm.n_modes), idx)
    w, cw = mm.omega[unc], mm.two_xi_omega[unc]
    scale = max(float(mm.omega.max()), 1e-300)
    bad = unc[(cw <= 0) | (w <= 1e-8 * scale)]
    undamped = s.C_given is None and s.damping is None
    if bad.size:
        j = int(bad[0])
        what = ("a rigid-body mode" if mm.omega[j] <= 1e-8 * scale
                else f"undamped (omega = {mm.omega[j]:.6g} rad/s, xi = 0)")
        more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
    elif undamped and not mm.is_complete:
        j, what, more = mm.n_modes, "undamped (the structure has no damping)", \
            " and every higher mode"
    else:
        return
    warnings.warn(f"the {kind} closed loop is not asymptotically stable: "
                  f"uncontrolled mode {j}{more} is {what} and the controller "
                  f"does not act on it; control that mode or give the "
                  f"structure damping", StabilityWarning, stacklevel=3)


def spillover_exceeds_threshold(index: float) -> tuple[bool, float]:
    """(warn?, threshold): the index against config "spillover_warning_index"."""
    threshold = config.get("spillover_warning_index")
    return index > config.get("spillover_exact_index") and index > threshold, threshold
