"""Independent modal space control (IMSC), paper Sections 2-3 (Eqs. 4-22)."""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np

from .._core import config, validation as val
from .checks import METHODS, check_stable, spillover_exceeds_threshold, warn_uncontrolled
from .._core.validation import check_real
from .controller import (ModalController, allocation_matrix, modal_model_for,
                         spillover_index)
from .._core.exceptions import SpilloverWarning
from ..model.modal_analysis import ModalModel
from .modal_lqr import (_imsc_gains, check_against_closed_form, imsc_mode_gains,
                        lqr_checked, mode_system)
from ..model.structure import Structure

__all__ = ["imsc"]


def mode_weights(Q: Any, R: Any, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-mode (R, 2, 2) state weights and (R,) control weights.

    Q may be a 2x2 matrix or a pair (the diagonal) shared by all modes, or
    one of those per mode; R a scalar or one value per mode.
    """
    check_real(Q, "Q", "a 2x2 matrix, a pair (its diagonal) or one of those per "
                       "mode, of real numbers")
    check_real(R, "R", "a real number or one per controlled mode")
    try:
        Qa = np.array(Q, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"Q must be a 2x2 matrix, a pair (its diagonal) or one "
                        f"of those per mode, got {Q!r}") from None
    if n_modes == 2 and Qa.shape == (2, 2) and np.all(np.isfinite(Qa)) \
            and abs(Qa[0, 1] - Qa[1, 0]) > config.get("symmetry_rtol") * np.abs(Qa).max():
        # ambiguous: one 2x2 matrix for both modes, or one pair per mode?
        raise ValueError(f"Q of shape (2, 2) with 2 controlled modes is read "
                         f"as one 2x2 matrix for both modes, which must be "
                         f"symmetric: Q[0, 1] = {Qa[0, 1]:.6g} but Q[1, 0] = "
                         f"{Qa[1, 0]:.6g}; for one diagonal pair per mode give "
                         f"Q = [np.diag(pair_0), np.diag(pair_1)], shape "
                         f"(2, 2, 2)")
    if Qa.shape == (2,) or Qa.shape == (2, 2):
        Qa = np.broadcast_to(Qa, (n_modes,) + Qa.shape)
    if Qa.shape == (n_modes, 2):
        Qa = np.stack([np.diag(q) for q in Qa])
    if Qa.shape != (n_modes, 2, 2):
        raise ValueError(f"Q must be 2x2, a pair, or one per controlled mode "
                         f"({n_modes}), got shape {Qa.shape}")
    Qs = np.stack([val.check_weight(q, f"Q of controlled mode {k}", 2,
                                    definite=False) for k, q in enumerate(Qa)])
    Ra = val.as_vector(R, "R", length=n_modes)
    bad = np.flatnonzero(Ra <= 0)
    if bad.size:
        raise ValueError(f"R must be positive: R = {Ra[bad[0]]:g} for controlled "
                         f"mode {int(bad[0])}")
    return Qs, Ra


def modal_gains(mm: ModalModel, idx: tuple, Q: np.ndarray, R: np.ndarray,
                method: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(g1, g2, residual) for every controlled mode, by closed form or lqr."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    g1, g2 = np.empty(len(idx)), np.empty(len(idx))
    worst = 0.0
    for k, j in enumerate(idx):
        w, xi = mm.omega[j], mm.xi[j]
        if method == "closed-form":
            g1[k], g2[k] = imsc_mode_gains(w, xi, Q[k], R[k])
        else:
            gain, res = lqr_checked(mode_system(w, xi), np.array([[0.0], [1.0]]),
                                    Q[k], np.array([[R[k]]]))
            g1[k], g2[k] = gain[0]
            worst = max(worst, res)
    if method == "lqr":
        w, cw = mm.omega[list(idx)], mm.two_xi_omega[list(idx)]
        exact = [_imsc_gains(w[k], mm.xi[j], Q[k], R[k]) for k, j in enumerate(idx)]
        check_against_closed_form("IMSC", idx, np.column_stack([w ** 2, cw]),
                                  np.column_stack([g1, g2]), exact, ("g1", "g2"))
    return g1, g2, worst


def imsc(structure: Structure | ModalModel, modes: int | Sequence[int], Q: Any,
         R: Any, *, allocation: str = "pinv", weight: Any = None,
         normalization: str | None = None,
         method: str = "closed-form") -> ModalController:
    r"""Design an independent modal space controller (IMSC), Eqs. (13)-(22).

    Each controlled mode j gets the LQR law V_j = -g1_j q_j - g2_j q_j'
    minimising the integral of Y_j^T Q_j Y_j + R_j V_j^2 (Eq. 15), with
    Y_j = (q_j, q_j') and V_j the modal control force (m/s^2 per unit
    modal coordinate). The modal forces are mapped to the actuators by
    u = P V_c, where P is a right inverse of L_c = M_c*^-1 Phi_c^T D (Eq. 6).
    The paper's Eq. (7), (L_c^T L_c)^-1 L_c^T, does not exist when m > R
    (L_c^T L_c is singular); the valid minimum-norm inverse is used instead.
    The forces that P V_c puts into the uncontrolled modes are the
    spillover (Eq. 11), measured by `spillover`.

    Parameters
    ----------
    structure : Structure or ModalModel
        The structure, or its modal model (whose normalisation is then used).
    modes : int or sequence of int
        The number R of controlled modes (the first R), or their zero-based
        indices.
    Q : array_like
        State weight: a 2x2 matrix, a pair (its diagonal), or one of those
        per controlled mode. Positive semi-definite.
    R : float or array_like
        Weight on the modal force (> 0), shared or one per controlled mode.
    allocation : {"pinv", "weighted", "mass"}, optional
        ``"pinv"`` (default): Moore-Penrose right inverse
        L_c^T (L_c L_c^T)^-1 (minimum-norm actuator forces). ``"weighted"``:
        minimises u^T W u with ``weight`` = W (m x m, positive definite).
        ``"mass"``: W = D^T M^-1 D (the MIMSC weighting).
    weight : (m, m) array_like, optional
        W for ``allocation="weighted"``.
    normalization : {"unit", "mass", "max"}, optional
        Mode-shape normalisation (default ``"unit"``, the paper's). The
        IMSC gains u = -K [z; v] do not depend on it: q_j and the modal force
        V_j scale alike, so Q and R weigh the same physical quantities (the
        MIMSC design, whose R acts on u, does depend on it).
    method : {"closed-form", "lqr"}, optional
        ``"closed-form"``: the paper's Eqs. (19)-(22) (diagonal Q only);
        ``"lqr"``: `control.lqr` on each mode's 2x2 system with a checked
        Riccati residual, and each gain checked against the closed form
        (to 1e-6 of the closed-loop coefficient omega^2 + g1, 2 xi omega +
        g2; a general symmetric Q has the closed form of its diagonal,
        since Q12 does not change the gain).

    Returns
    -------
    ModalController

    Raises
    ------
    TypeError
        For weights that are not real numbers (complex, boolean or string
        entries), non-integer mode indices.
    ValueError
        For malformed weights (shape, symmetry, definiteness, R <= 0), mode
        indices out of range or repeated, an unknown method or allocation.
    DesignError
        If m < R (Appendix B), the actuators cannot excite the controlled
        modes independently, a controlled mode stays unstable, or
        ``method="lqr"`` returns a gain that differs from the closed form.

    Warns
    -----
    SpilloverWarning
        When the spillover index exceeds the configuration key
        ``spillover_warning_index`` (default 0.1, see `modalctl.config`;
        the same threshold as `mimsc`'s).
    StabilityWarning
        When an undamped or rigid-body uncontrolled mode keeps the closed
        loop from being asymptotically stable.

    See Also
    --------
    mimsc : the mass-weighted design that removes the spillover.
    spillover : how much of the modal force reaches the uncontrolled modes.
    closed_loop : the structure with the controller in the loop.

    Notes
    -----
    For a diagonal :math:`Q_j = \mathrm{diag}(Q_{1j}, Q_{2j})` the Riccati
    equation of each mode has the closed form of Eqs. (19)-(22) [1]_:

    .. math::

        g_{1j} = \gamma_j \omega_j^2 = \sqrt{\omega_j^4 + Q_{1j}/R_j} - \omega_j^2,
        \qquad
        g_{2j} = 2 \beta_j \xi_j \omega_j
               = \sqrt{(2 \xi_j \omega_j)^2 + 2 g_{1j} + Q_{2j}/R_j} - 2 \xi_j \omega_j,

    evaluated without cancellation, and ``method="lqr"`` is checked
    against it mode by mode. The actuator forces are
    :math:`u = P V_c` with :math:`P = L_c^+` (Eq. 6, the minimum-norm
    right inverse that replaces the paper's Eq. 7).

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.imsc(b, 1, Q=[[57.2, 0], [0, 1]], R=2.0)
    >>> [round(float(g), 4) for g in (c.g1[0], c.g2[0])]
    [0.2492, 0.8593]
    """
    mm, idx = modal_model_for(structure, modes, normalization)
    Qs, Rs = mode_weights(Q, R, len(idx))
    W = None
    if allocation == "weighted":
        if weight is None:
            raise ValueError("allocation='weighted' needs weight= (an m x m "
                             "positive definite matrix)")
        check_real(weight, "weight")
        W = val.check_weight(weight, "weight", mm.structure.m, definite=True)
    elif weight is not None:
        raise ValueError(f"weight is used only with allocation='weighted', not "
                         f"{allocation!r}")
    g1, g2, res = modal_gains(mm, idx, Qs, Rs, method)
    check_stable(mm, idx, g1, g2, "IMSC")
    P = allocation_matrix(mm, idx, allocation, W)
    design = dict(method=method, Q=np.array(Q, dtype=float).tolist(),
                  R=np.array(R, dtype=float).tolist(), allocation=allocation,
                  weight=None if W is None else W.tolist(),
                  normalization=mm.normalization, modes=list(idx))
    index = spillover_index(mm, idx, P)
    warn, threshold = spillover_exceeds_threshold(index)
    if warn:
        hint = "" if allocation == "mass" else "allocation='mass' minimises it, "
        warnings.warn(f"the IMSC allocation {allocation!r} puts force into the "
                      f"uncontrolled modes: spillover index {index:.3g} (> "
                      f"spillover_warning_index = {threshold:g}; ||D P - M "
                      f"Phi_c||_M^-1 / ||M Phi_c||_M^-1); {hint}actuators "
                      f"whose range holds every controlled M phi_j remove it",
                      SpilloverWarning, stacklevel=2)
    warn_uncontrolled(mm, idx, "IMSC")
    return ModalController("IMSC", mm, idx, g1, g2, P, Qs, Rs, design, index, res)
