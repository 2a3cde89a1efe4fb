"""Per-mode LQR gains: the paper's closed forms and control.lqr, side by side.

Each controlled mode j is the 2-state system Y' = A_j Y + B_j v with
Y = (q_j, q_j') and A_j = [[0, 1], [-omega_j^2, -2 xi_j omega_j]] (Eq. 14).
Its optimal gain has a closed form (Eqs. 19-22 for IMSC, Eqs. 50-51 for
MIMSC); `lqr_checked` computes the same gain with `control.lqr` and checks
the Riccati residual, so every design can be computed both ways. A small
residual does not prove the gain right, so `check_against_closed_form`
compares the two per mode. control.lqr is called through
`modalctl._core.pycontrol` (one lock: its solvers change the process-wide
warning filters).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._core import pycontrol as _pycontrol
from .._core.exceptions import DesignError
from .._core import config

__all__ = ["imsc_mode_gains", "mimsc_mode_gains", "lqr_checked",
           "mode_system", "check_against_closed_form"]

# Residual at which a solution is accurate to round-off (no other solver tried).
ROUNDOFF_RTOL = 1e-13


def mode_system(omega: float, xi: float) -> np.ndarray:
    """A_j of Eq. (14) (1/s^2, 1/s)."""
    return np.array([[0.0, 1.0], [-omega ** 2, -2.0 * xi * omega]])


def _sqrt_minus(a: float, x: float) -> float:
    """sqrt(a^2 + x) - a for a >= 0, written to avoid cancellation.

    This is the form every closed-form gain takes; the rationalised version
    x / (sqrt(a^2 + x) + a) also has the right limit for zero damping
    (a = 0), where the paper's beta of Eq. (22) is undefined.
    """
    denom = np.sqrt(a * a + x) + a
    return 0.0 if denom == 0 else x / denom


def imsc_mode_gains(omega: float, xi: float, Q: np.ndarray, R: float) -> tuple[float, float]:
    r"""Closed-form IMSC gains (g1, g2) of one mode, Eqs. (19)-(22).

    V_j = -g1 q_j - g2 q_j' minimises the integral of Y^T Q Y + R V^2 for a
    diagonal Q = diag(Q1, Q2). In the paper's terms [1]_ g1 = gamma omega^2 =
    p2 / R and g2 = 2 beta xi omega = p3 / R (Eqs. 19-22):

    .. math::

        g_1 = \sqrt{\omega^4 + Q_1/R} - \omega^2, \qquad
        g_2 = \sqrt{(2 \xi \omega)^2 + 2 g_1 + Q_2/R} - 2 \xi \omega,

    each evaluated as :math:`x / (\sqrt{a^2 + x} + a)` (no cancellation).

    Parameters
    ----------
    omega : float
        Natural circular frequency (rad/s).
    xi : float
        Damping ratio.
    Q : (2, 2) ndarray
        Diagonal state weight.
    R : float
        Control weight (> 0) on the modal force V_j (m/s^2 per unit q).

    Returns
    -------
    g1 : float
        Stiffness gain (1/s^2).
    g2 : float
        Damping gain (1/s).

    Raises
    ------
    ValueError
        If Q is not diagonal (the closed form holds only then; use
        ``method="lqr"``).

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
    """
    if Q[0, 1] != 0 or Q[1, 0] != 0:
        raise ValueError("the closed form of Eqs. (19)-(22) needs a diagonal Q; "
                         "use method='lqr' for a general Q")
    return _imsc_gains(omega, xi, Q, R)


def _imsc_gains(omega: float, xi: float, Q: np.ndarray, R: float) -> tuple[float, float]:
    """(g1, g2) of Eqs. (19)-(22) for any symmetric Q; its Q12 plays no part.

    The (1,1) and (2,2) entries of the mode's Riccati equation do not
    contain Q12 (the cost of 2 Q12 q q' is Q12 q(0)^2, a constant), so
    this is also the exact gain for a non-diagonal Q: the reference that
    method="lqr" is checked against.
    """
    g1 = _sqrt_minus(omega ** 2, Q[0, 0] / R)
    g2 = _sqrt_minus(2.0 * xi * omega, 2.0 * g1 + Q[1, 1] / R)
    return g1, g2


def mimsc_mode_gains(m_star: float, k_star: float, c_star: float, Q1: float,
                     Q2: float, R1: float) -> tuple[float, float]:
    r"""Closed-form MIMSC gains (s_j, d_j) of one mode, Eqs. (50) with Eq. (51) corrected.

    .. math::

        s_j = k_j^* \left(\sqrt{1 + \frac{Q_{1j} m_j^*}{R_1 k_j^{*2}}} - 1\right),
        \qquad
        d_j = c_j^* \left(\sqrt{1 + \frac{L_j m_j^*}{R_1 c_j^{*2}}} - 1\right),

        L_j = \frac{2 m_j^* Q_{1j}}{2 k_j^* + s_j} + Q_{2j} = 2 R_1 s_j + Q_{2j}

    (Eqs. 50a, 50b and 51 of [1]_).

    The paper's Eq. (51) lacks the factor 2 in the first term of L_j; the
    value here solves the mode's Riccati equation (checked against
    `control.lqr` in the tests). d_j is evaluated in the cancellation-free
    form sqrt(c*^2 + L m*/R1) - c*, which also holds for zero damping.

    Parameters
    ----------
    m_star, k_star, c_star : float
        Modal mass (kg), stiffness (N/m) and damping (N s/m).
    Q1, Q2 : float
        Weights on q_j and q_j'.
    R1 : float
        Scale of the control weight R = R1 M^-1 (Eq. 48).

    Returns
    -------
    s : float
        Modal stiffness gain (N/m per unit q).
    d : float
        Modal damping gain (N s/m per unit q).

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
    """
    s = _sqrt_minus(k_star, Q1 * m_star / R1)
    L = 2.0 * R1 * s + Q2
    d = _sqrt_minus(c_star, L * m_star / R1)
    return s, d


def check_against_closed_form(kind: str, modes, plant: np.ndarray,
                              lqr_gains: np.ndarray, exact: np.ndarray,
                              names: tuple[str, str], *,
                              rtol: float | None = None) -> None:
    """Raise DesignError where a control.lqr gain differs from the closed form.

    A small Riccati residual does not make the gain right: on badly scaled
    weights slycot and scipy can return a solution whose residual passes
    and whose gain is wrong, even in sign. Each gain is compared with the
    cancellation-free closed form relative to the closed-loop coefficient
    it adds to: g1 against omega^2 + g1 and g2 against 2 xi omega + g2 (for
    MIMSC s against k* + s, d against c* + d), the quantities that set the
    closed-loop poles and that any Riccati solver can deliver to round-off
    (a gain far smaller than the plant's own coefficient is known only
    relative to that coefficient).

    Parameters
    ----------
    kind : str
        ``"IMSC"`` or ``"MIMSC"``, for the message.
    modes : sequence of int
        Zero-based indices of the controlled modes.
    plant : (R, 2) ndarray
        Each mode's open-loop coefficients the gains add to
        (omega^2, 2 xi omega in 1/s^2, 1/s, or k*, c* in N/m, N s/m).
    lqr_gains, exact : (R, 2) ndarray
        control.lqr's gains and the closed form's, in the units of `plant`.
    names : (str, str)
        The gains' names (``("g1", "g2")`` or ``("s", "d")``).
    rtol : float, optional
        Relative tolerance (default: the configuration key
        ``closed_form_rtol``, 1e-6).

    Raises
    ------
    DesignError
        Naming the mode with the largest disagreement, both values and
        ``method="closed-form"``.
    """
    if rtol is None:
        rtol = config.get("closed_form_rtol")
    lqr_gains, exact = np.asarray(lqr_gains, float), np.asarray(exact, float)
    scale = np.abs(np.asarray(plant, float) + exact)
    diff = np.abs(lqr_gains - exact)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(diff == 0, 0.0, diff / scale)
    rel = np.where(np.isnan(rel), np.inf, rel)
    # an overflowing closed form is reported by the stability check instead
    rel[~np.isfinite(exact)] = 0.0
    if not np.any(rel > rtol):
        return
    k, i = np.unravel_index(int(np.argmax(rel)), rel.shape)
    others = int(np.count_nonzero(np.any(rel > rtol, axis=1))) - 1
    more = f" (and {others} more mode{'s' if others > 1 else ''})" if others else ""
    raise DesignError(
        f"{kind} method='lqr': control.lqr returned an inaccurate Riccati "
        f"solution for controlled mode {int(modes[k])}{more}: {names[i]} = "
        f"{lqr_gains[k, i]:.10g} where the closed form gives {exact[k, i]:.10g} "
        f"(difference {rel[k, i]:.2g} of {_COEFFICIENT[names[i]]}, tolerance "
        f"{rtol:g}); the weights are too badly scaled for the Riccati solver, "
        f"use method='closed-form'")


# The closed-loop coefficient each gain adds to, for messages.
_COEFFICIENT = {"g1": "omega^2 + g1", "g2": "2 xi omega + g2", "s": "k* + s",
                "d": "c* + d"}


def lqr_checked(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                *, rtol: float | None = None) -> tuple[np.ndarray, float]:
    """control.lqr with a symmetrised Q and a checked Riccati residual.

    slycot's solver can return an inaccurate solution for badly scaled
    systems (physical units put omega^2 ~ 1e3 beside weights ~ 1e-7), so the
    residual of A^T P + P A - P B R^-1 B^T P + Q = 0 is checked and, if it
    is too large, the problem is solved again after a diagonal balancing of
    the states.

    Returns
    -------
    K : ndarray
        Optimal gain, u = -K x.
    residual : float
        Relative Riccati residual of the accepted solution.

    Notes
    -----
    `rtol` defaults to the configuration key ``riccati_rtol`` (1e-9), the
    relative residual above which a solution is not trusted.

    Raises
    ------
    DesignError
        If no accurate stabilising solution is found.
    """
    if rtol is None:
        rtol = config.get("riccati_rtol")
    Q = 0.5 * (Q + Q.T)
    R = np.atleast_2d(0.5 * (R + np.transpose(R)))
    # Inputs scaled so that B has unit columns (u = Su w); the solution P is
    # unchanged by that scaling. Then, unless slycot's answer is accurate to
    # round-off, scipy's solver, then scipy's on a balanced state basis, and
    # the best is kept: a residual of 1e-11 (which passes rtol) can still
    # leave the gain wrong in its 8th digit.
    norms = np.linalg.norm(B, axis=0)
    su = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    Bw, Rw = B * su, R * np.outer(su, su)
    best_P, best_res = None, np.inf
    for method, balance in ((None, False), ("scipy", False), ("scipy", True)):
        try:
            P = _care(A, Bw, Q, Rw, method, balance)
        except Exception:  # a solver that fails is simply not used
            continue
        res = _residual(A, B, Q, R, P)
        if res < best_res:
            best_P, best_res = P, res
        if res <= ROUNDOFF_RTOL:
            break
    if best_res > rtol:
        raise DesignError(f"control.lqr returned an inaccurate Riccati solution "
                          f"(relative residual {best_res:.2g} > {rtol:g}); rescale "
                          f"the weights or use method='closed-form'")
    K = np.linalg.solve(R, B.T @ best_P)
    return K, best_res


def _care(A, B, Q, R, method, balance):
    """The stabilising Riccati solution P from control.lqr."""
    if balance:
        # x = T y: A_y = T^-1 A T, B_y = T^-1 B, Q_y = T Q T, P = T^-T P_y T^-1.
        _, T = sla.matrix_balance(A, permute=False, separate=False)
        Ti = np.linalg.inv(T)
        Py = _care(Ti @ A @ T, Ti @ B, T @ Q @ T, R, method, False)
        return Ti.T @ Py @ Ti
    _, P, _ = _pycontrol.lqr(A, B, Q, R, method=method)
    P = np.asarray(P)
    return 0.5 * (P + P.T)


def _residual(A, B, Q, R, P) -> float:
    BRB = B @ np.linalg.solve(R, B.T)
    terms = [A.T @ P, P @ A, P @ BRB @ P, Q]
    res = terms[0] + terms[1] - terms[2] + terms[3]
    scale = sum(np.linalg.norm(t) for t in terms)
    return float(np.linalg.norm(res) / scale) if scale > 0 else 0.0
