"""Modified independent modal space control (MIMSC), paper Section 5 (Eqs. 31-51).

This is the method of Fang, Li & Jeary (J. Sound Vib. 261 (2003) 421-441),
not the "modified IMSC" of Baz & Poh (J. Sound Vib. 126 (1988) 327-343),
which addresses fewer actuators than modes by time-sharing the actuators.
"""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np

from .._core import validation as val
from .controller import (ModalController, allocation_matrix, modal_model_for,
                         spillover_index)
from .._core.exceptions import DesignError, SpilloverWarning
from .checks import (METHODS, check_stable,
                     spillover_exceeds_threshold, warn_uncontrolled)
from .._core.validation import check_real
from ..model.modal_analysis import ModalModel
from .modal_lqr import (check_against_closed_form, lqr_checked, mimsc_mode_gains,
                        mode_system)
from ..model.structure import Structure
from .._core import config

__all__ = ["mimsc"]


def mimsc(structure: Structure | ModalModel, modes: int | Sequence[int], Q1: Any,
          Q2: Any, R1: float, *, normalization: str | None = None,
          method: str = "closed-form", strict: bool = False) -> ModalController:
    r"""Design a modified independent modal space controller (MIMSC), Eqs. (31)-(51).

    With the control weight R = R1 M^-1 (Eq. 48) the Riccati equation of
    the controlled modes decouples mode by mode, and the gains

        D G1 = M Phi_c M_c*^-1 s,   D G2 = M Phi_c M_c*^-1 d   (Eqs. 38, 40)

    put no force into the uncontrolled modes (H_r G = 0, Eq. 39). The modal
    gains s_j, d_j come from Eqs. (50) with Eq. (51) corrected (the paper
    drops a factor 2: L_j = 2 R1 s_j + Q2j).

    For D = I (or any D whose range holds every controlled M phi_j) the
    design is exact. Otherwise (e.g. fewer actuators than DOFs) no G meets
    Eq. (38); the design then keeps the controlled modes exactly as designed
    (H_c G = s, d) and minimises the spillover in the M^-1 norm, the
    allocation W = D^T M^-1 D, and warns with the residual spillover index.

    Parameters
    ----------
    structure : Structure or ModalModel
    modes : int or sequence of int
        Number R of controlled modes, or their zero-based indices.
    Q1, Q2 : float or array_like
        Weights (>= 0) on q_j and q_j', shared or one per controlled mode
        (the diagonal blocks of Q, Eq. 42).
    R1 : float
        Scale (> 0) of the control weight R = R1 M^-1 (Eq. 48).
    normalization : {"unit", "mass", "max"}, optional
        Mode-shape normalisation (default ``"unit"``, the paper's). The
        design depends on it: Q1, Q2 weigh the modal coordinates, R1 the
        physical forces.
    method : {"closed-form", "lqr"}, optional
        ``"closed-form"``: Eqs. (50)-(51); ``"lqr"``: `control.lqr` on each
        mode's 2x2 system q'' + 2 xi omega q' + omega^2 q = h / m* with
        input the generalised force h_j (N) and weights diag(Q1j, Q2j),
        R1 / m_j*; each gain is checked against the closed form (to 1e-6 of
        k* + s, c* + d).
    strict : bool, optional
        Raise when spillover cannot be eliminated exactly (spillover index
        above 1e-8), whatever ``spillover_warning_index`` says.

    Returns
    -------
    ModalController
        With ``s``, ``d`` (N/m, N s/m) set and G1, G2 of Eq. (40).

    Raises
    ------
    TypeError
        For weights that are not real numbers (complex, boolean or string),
        a `strict` that is not a bool, non-integer mode indices.
    ValueError
        For malformed weights, mode indices, method.
    DesignError
        If m < R (Appendix B), the actuators cannot excite the controlled
        modes independently, a controlled mode stays unstable,
        ``method="lqr"`` returns a gain that differs from the closed form,
        or (with ``strict=True``) spillover cannot be eliminated.

    Warns
    -----
    SpilloverWarning
        When the actuator layout leaves a spillover index above the
        configuration key ``spillover_warning_index`` (default 0.1, see
        `modalctl.config`; the same threshold as `imsc`'s).

    See Also
    --------
    imsc : the minimum-norm allocation, which spills over.
    spillover : the spillover report (zero for an exact MIMSC design).
    closed_loop : the structure with the controller in the loop.

    Notes
    -----
    With :math:`R = R_1 M^{-1}` (Eq. 48) the gains of Eq. (40) [1]_ are

    .. math::

        D G_1 = M \Phi_c M_c^{*-1} \mathrm{diag}(s_j), \qquad
        D G_2 = M \Phi_c M_c^{*-1} \mathrm{diag}(d_j),

    so that :math:`H_r G = 0` (Eq. 39), with the modal gains of Eqs.
    (50)-(51), Eq. (51) corrected (see `modalctl.design.modal_lqr`):

    .. math::

        s_j = \sqrt{k_j^{*2} + Q_{1j} m_j^* / R_1} - k_j^*, \qquad
        d_j = \sqrt{c_j^{*2} + L_j m_j^* / R_1} - c_j^*, \qquad
        L_j = 2 R_1 s_j + Q_{2j}.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, Q1=1e5, Q2=1e5, R1=0.1)
    >>> round(float(c.s[0]), 1), round(float(c.d[0]), -1)
    (8730.4, 542990.0)
    """
    if not isinstance(strict, (bool, np.bool_)):
        raise TypeError(f"strict must be True or False, got {strict!r}")
    check_real(Q1, "Q1", "a real number or one per controlled mode")
    check_real(Q2, "Q2", "a real number or one per controlled mode")
    check_real(R1, "R1", "a real number")
    mm, idx = modal_model_for(structure, modes, normalization)
    nR = len(idx)
    q1 = val.as_vector(Q1, "Q1", length=nR)
    q2 = val.as_vector(Q2, "Q2", length=nR)
    for arr, name in ((q1, "Q1"), (q2, "Q2")):
        bad = np.flatnonzero(arr < 0)
        if bad.size:
            raise ValueError(f"{name} must be >= 0 (a weight): {name} = "
                             f"{arr[bad[0]]:g} for controlled mode {int(bad[0])}")
    R1 = val.check_positive_scalar(R1, "R1")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    sv, dv = np.empty(nR), np.empty(nR)
    worst = 0.0
    for k, j in enumerate(idx):
        ms, ks, cs = mm.m_star[j], mm.k_star[j], mm.c_star[j]
        if method == "closed-form":
            sv[k], dv[k] = mimsc_mode_gains(ms, ks, cs, q1[k], q2[k], R1)
        else:
            gain, res = lqr_checked(mode_system(mm.omega[j], mm.xi[j]),
                                    np.array([[0.0], [1.0 / ms]]),
                                    np.diag([q1[k], q2[k]]), np.array([[R1 / ms]]))
            sv[k], dv[k] = gain[0]
            worst = max(worst, res)
    if method == "lqr":
        sel = list(idx)
        exact = [mimsc_mode_gains(mm.m_star[j], mm.k_star[j], mm.c_star[j], q1[k],
                                  q2[k], R1) for k, j in enumerate(idx)]
        check_against_closed_form("MIMSC", idx, np.column_stack(
            [mm.k_star[sel], mm.c_star[sel]]), np.column_stack([sv, dv]), exact,
            ("s", "d"))
    mstar = mm.m_star[list(idx)]
    g1, g2 = sv / mstar, dv / mstar
    check_stable(mm, idx, g1, g2, "MIMSC")
    P = allocation_matrix(mm, idx, "mass")
    index = spillover_index(mm, idx, P)
    msg = (f"MIMSC cannot eliminate spillover with this actuator layout "
           f"(every controlled M phi_j must lie in the range of D); the "
           f"least-squares design leaves a spillover index of {index:.3g} "
           f"(||D P - M Phi_c||_M^-1 / ||M Phi_c||_M^-1)")
    warn, threshold = spillover_exceeds_threshold(index)
    if strict and index > config.get("spillover_exact_index"):
        raise DesignError(msg)
    if warn:
        warnings.warn(f"{msg}, above spillover_warning_index = {threshold:g}",
                      SpilloverWarning, stacklevel=2)
    Qs = np.stack([np.diag([a, b]) for a, b in zip(q1, q2)])
    design = dict(method=method, Q1=q1.tolist(), Q2=q2.tolist(), R1=R1,
                  allocation="mass", normalization=mm.normalization,
                  modes=list(idx), strict=bool(strict))
    warn_uncontrolled(mm, idx, "MIMSC")
    return ModalController("MIMSC", mm, idx, g1, g2, P, Qs, R1 * mstar, design,
                           index, worst, s=sv, d=dv)
