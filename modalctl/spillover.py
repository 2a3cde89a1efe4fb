"""Spillover of modal control forces into the uncontrolled modes (Eqs. 9-12, 23-29, 35b).

For white-noise base excitation of two-sided intensity S0 (m^2/s^3 per
rad/s, so that E[a_g(t) a_g(t + tau)] = 2 pi S0 delta(tau) and the PSD is
S0 on -inf < omega < inf) the stationary variances of every uncontrolled
mode are computed with and without the control forces acting on it, two
ways: exactly from the Lyapunov equation of the modal closed loop, and by
integrating the PSD of Eq. (27), generalised to R controlled modes, over
frequency. The modal acceleration variance is band-limited to |omega| <
omega_u (it is infinite for ideal white noise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.integrate import quad

from . import _validation as val
from .controller import ModalController
from .modal_analysis import ModalModel, modal_analysis
from .structure import Structure

__all__ = ["SpilloverReport", "spillover", "modal_closed_loop_matrices"]


@dataclass(frozen=True, eq=False)
class SpilloverReport:
    """Spillover of a modal controller into the uncontrolled modes.

    Attributes
    ----------
    kind : str
        ``"IMSC"`` or ``"MIMSC"``.
    controlled, uncontrolled : tuple of int
        Zero-based mode indices.
    HcG1, HcG2 : (R, R) ndarray
        H_c G1, H_c G2 (N/m, N s/m; diagonal s, d for MIMSC, Eq. 36).
    HrG1, HrG2 : (N - R, R) ndarray
        The spillover matrices H_r G1, H_r G2 of Eq. (35b).
    relative_G1, relative_G2 : float
        ||H_r G|| / ||H_c G|| (Frobenius).
    lam : (N - R, R) ndarray
        Modal spillover coefficients Lambda = L_r P: the modal force on each
        uncontrolled mode per unit modal control force V_c (V_r = Lambda V_c,
        Eq. 11). For R = 1 this is lambda_i of Eq. (26) (with the paper's
        invalid (phi_1 phi_1^T)^-1 read as (phi_1^T phi_1)^-1 and the sign of
        Eq. 25 folded in).
    spillover_index : float
        The controller's normalisation-free spillover index.
    S0 : float
        Two-sided white-noise intensity of a_g (m^2/s^3).
    omega_u : float
        Upper band limit (rad/s) of the acceleration variances.
    var_q, var_dq, var_ddq : dict of str to (N - R,) ndarray
        Variances of modal displacement (m^2 for dimensionless Phi), velocity
        (m^2/s^2) and band-limited acceleration (m^2/s^4) of the uncontrolled
        modes under keys ``"without"`` (no control force on the mode),
        ``"with"`` (the full closed loop) and ``"control_only"`` (the part
        driven by the control forces alone, the paper's Eq. 29a-c).
        q and dq from the Lyapunov equation, ddq from the PSD integral.
    psd_var_q, psd_var_dq : dict
        The same displacement and velocity variances by PSD integration.
    """

    kind: str
    controlled: tuple
    uncontrolled: tuple
    HcG1: np.ndarray
    HcG2: np.ndarray
    HrG1: np.ndarray
    HrG2: np.ndarray
    relative_G1: float
    relative_G2: float
    lam: np.ndarray
    spillover_index: float
    S0: float
    omega_u: float
    var_q: dict = field(repr=False)
    var_dq: dict = field(repr=False)
    var_ddq: dict = field(repr=False)
    psd_var_q: dict = field(repr=False)
    psd_var_dq: dict = field(repr=False)

    @property
    def change_pct(self) -> dict:
        """Percentage change of each variance caused by the control forces."""
        out = {}
        for key, var in (("q", self.var_q), ("dq", self.var_dq),
                         ("ddq", self.var_ddq)):
            with np.errstate(divide="ignore", invalid="ignore"):
                out[key] = 100 * (var["with"] - var["without"]) / var["without"]
        return out

    def rows(self) -> list[dict]:
        """One dict per uncontrolled mode (1-based ``mode``)."""
        ch = self.change_pct
        return [dict(mode=i + 1, lam=self.lam[k].tolist(),
                     var_q_without=self.var_q["without"][k],
                     var_q_with=self.var_q["with"][k], change_q=ch["q"][k],
                     var_dq_without=self.var_dq["without"][k],
                     var_dq_with=self.var_dq["with"][k], change_dq=ch["dq"][k],
                     var_ddq_without=self.var_ddq["without"][k],
                     var_ddq_with=self.var_ddq["with"][k], change_ddq=ch["ddq"][k])
                for k, i in enumerate(self.uncontrolled)]

    def __repr__(self) -> str:
        lines = [f"SpilloverReport({self.kind}, controlled modes "
                 f"{[j + 1 for j in self.controlled]}, ||HrG1||/||HcG1|| = "
                 f"{self.relative_G1:.3g}, ||HrG2||/||HcG2|| = "
                 f"{self.relative_G2:.3g}, index {self.spillover_index:.3g}, "
                 f"S0 = {self.S0:g} m^2/s^3)",
                 " mode   var q without     var q with   change %  "
                 " var dq change %  var ddq change %"]
        for r in self.rows():
            lines.append(f" {r['mode']:4d} {r['var_q_without']:15.6g} "
                         f"{r['var_q_with']:14.6g} {r['change_q']:10.4g} "
                         f"{r['change_dq']:17.4g} {r['change_ddq']:17.4g}")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head = ("<tr><th>mode</th><th>&sigma;&sup2;<sub>q</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q</sub> with</th><th>change (%)</th>"
                "<th>&sigma;&sup2;<sub>q&#775;</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q&#775;</sub> with</th><th>change (%)</th>"
                "<th>&sigma;&sup2;<sub>q&#776;</sub> without</th>"
                "<th>&sigma;&sup2;<sub>q&#776;</sub> with</th><th>change (%)</th></tr>")
        body = "".join(
            f"<tr><td>{r['mode']}</td><td>{r['var_q_without']:.5g}</td>"
            f"<td>{r['var_q_with']:.5g}</td><td>{r['change_q']:.3g}</td>"
            f"<td>{r['var_dq_without']:.5g}</td><td>{r['var_dq_with']:.5g}</td>"
            f"<td>{r['change_dq']:.3g}</td><td>{r['var_ddq_without']:.5g}</td>"
            f"<td>{r['var_ddq_with']:.5g}</td><td>{r['change_ddq']:.3g}</td></tr>"
            for r in self.rows())
        return (f"<table><caption>{self.kind} spillover: ||H<sub>r</sub>G<sub>1</sub>"
                f"||/||H<sub>c</sub>G<sub>1</sub>|| = {self.relative_G1:.3g}, "
                f"index {self.spillover_index:.3g}, S<sub>0</sub> = {self.S0:g} "
                f"m&sup2;/s&sup3;, acceleration band {self.omega_u:.4g} rad/s"
                f"</caption>{head}{body}</table>")


def _full_modal_model(structure: Structure, controller: ModalController) -> ModalModel:
    mm = controller.modal_model
    if mm.structure is structure and mm.is_complete:
        return mm
    return modal_analysis(structure, structure.n, mm.normalization)


def modal_closed_loop_matrices(mm: ModalModel, controller: ModalController, *,
                               spill: bool = True, direct: bool = True):
    """(A, B) of the modal closed loop over all modes of `mm`, input a_g.

    States [q; q'] of every mode. ``spill=False`` removes the control
    forces from the uncontrolled modes; ``direct=False`` removes the ground
    excitation of the uncontrolled modes (leaving what the control forces
    alone drive in them).
    """
    s = mm.structure
    N = mm.n_modes
    ctrl = list(controller.modes)
    L = (mm.Phi.T @ s.D) / mm.m_star[:, None]          # N x m, Eq. (3d)
    LG1, LG2 = L @ controller.G1, L @ controller.G2    # N x R
    unc = np.setdiff1d(np.arange(N), ctrl)
    if not spill:
        LG1[unc], LG2[unc] = 0.0, 0.0
    Cm = mm.C_modal / mm.m_star[:, None]
    A = np.zeros((2 * N, 2 * N))
    A[:N, N:] = np.eye(N)
    A[N:, :N] = -np.diag(mm.omega ** 2)
    A[N:, N:] = -Cm
    A[N:, :N][:, ctrl] -= LG1
    A[N:, N:][:, ctrl] -= LG2
    B = np.zeros((2 * N, 1))
    B[N:, 0] = -mm.participation
    if not direct:
        B[N + unc, 0] = 0.0
    return A, B


def spillover(structure: Structure, controller: ModalController, S0: float = 0.0159,
              *, f_max: float = 10.0) -> SpilloverReport:
    """Spillover matrices and uncontrolled-mode variances of a design.

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (its modes are recomputed with
        the controller's normalisation if it is not the design model). For
        a structure other than the design model the controller is taken to
        feed back that structure's own modal coordinates (a perfect modal
        filter): the error of the nominal filter (observation spillover) is
        not included; `closed_loop` gives the exact response.
    controller : ModalController
    S0 : float, optional
        Two-sided PSD of the white-noise ground acceleration (m^2/s^3 per
        rad/s); default 0.0159, the paper's Example 1.
    f_max : float, optional
        Band limit (Hz) of the modal acceleration variances (default 10 Hz,
        the paper's band).

    Returns
    -------
    SpilloverReport

    Raises
    ------
    TypeError
        If the arguments are of the wrong types.
    ValueError
        If S0 or f_max is not positive, the controller does not fit the
        structure, or the closed loop is unstable (no stationary variance).

    Notes
    -----
    Variances are stationary values of the modal coordinates q_i (Phi in
    the controller's normalisation): sigma^2 = integral of S_q(omega) over
    the whole real line (two-sided), computed both from A X + X A^T +
    2 pi S0 B B^T = 0 and by quadrature of |T_i(omega)|^2 S0 with

        T_i = H_i [-Gamma_i + sum_j Lambda_ij (g1_j + i omega g2_j)
                   Gamma_j H_j^cl]

    (Eq. 27 for R modes; H_j^cl the controlled mode's closed-loop receptance).
    The paper's Eqs. (28b)-(29) use S_w = phi^T phi S0 / m*^2, which
    describes uncorrelated forces at every DOF, not base excitation, and
    add the parts due to control force and excitation as if uncorrelated;
    here the modal excitation is -Gamma_i a_g and the parts are added
    coherently (see docs/errata.md).

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> rep = modalctl.spillover(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> float(abs(rep.HrG1).max()) < 1e-6
    True
    """
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController, got "
                        f"{type(controller).__name__}")
    S0 = val.check_positive_scalar(S0, "S0")
    f_max = val.check_positive_scalar(f_max, "f_max")
    cs = controller.structure
    if (cs.n, cs.m) != (structure.n, structure.m):
        raise ValueError(f"the controller was designed for n={cs.n}, m={cs.m}; "
                         f"the structure has n={structure.n}, m={structure.m}")
    mm = _full_modal_model(structure, controller)
    ctrl = tuple(controller.modes)
    unc = tuple(int(i) for i in np.setdiff1d(np.arange(mm.n_modes), ctrl))
    H = mm.Phi.T @ structure.D
    Hc, Hr = H[list(ctrl)], H[list(unc)]
    HcG1, HcG2 = Hc @ controller.G1, Hc @ controller.G2
    HrG1, HrG2 = Hr @ controller.G1, Hr @ controller.G2
    rel1 = _ratio(HrG1, HcG1)
    rel2 = _ratio(HrG2, HcG2)
    lam = (Hr / mm.m_star[list(unc)][:, None]) @ controller.P
    omega_u = 2 * np.pi * f_max

    var_q, var_dq, psd_q, psd_dq, var_ddq = {}, {}, {}, {}, {}
    cases = {"with": dict(spill=True, direct=True),
             "without": dict(spill=False, direct=True),
             "control_only": dict(spill=True, direct=False)}
    N = mm.n_modes
    for key, opts in cases.items():
        A, B = modal_closed_loop_matrices(mm, controller, **opts)
        eig = np.linalg.eigvals(A)
        if np.max(eig.real) >= 0:
            raise ValueError(f"the {controller.kind} closed loop is not "
                             f"asymptotically stable (pole at {eig[np.argmax(eig.real)]:.4g}"
                             f" rad/s): no stationary variance exists")
        X = sla.solve_continuous_lyapunov(A, -2 * np.pi * S0 * (B @ B.T))
        var_q[key] = np.diag(X)[:N][list(unc)].copy()
        var_dq[key] = np.diag(X)[N:][list(unc)].copy()
        q, dq, ddq = _psd_variances(mm, controller, unc, S0, omega_u, **opts)
        psd_q[key], psd_dq[key], var_ddq[key] = q, dq, ddq
    for d in (var_q, var_dq, var_ddq, psd_q, psd_dq):
        for arr in d.values():
            arr.flags.writeable = False
    return SpilloverReport(controller.kind, ctrl, unc, HcG1, HcG2, HrG1, HrG2,
                           rel1, rel2, lam, controller.spillover_index, S0,
                           omega_u, var_q, var_dq, var_ddq, psd_q, psd_dq)


def _ratio(a: np.ndarray, b: np.ndarray) -> float:
    nb = np.linalg.norm(b)
    return float(np.linalg.norm(a) / nb) if nb > 0 else 0.0


def _psd_variances(mm: ModalModel, controller: ModalController, unc, S0: float,
                   omega_u: float, *, spill: bool, direct: bool):
    """Variances of q, q' (whole line) and q'' (|omega| < omega_u) by quadrature."""
    ctrl = list(controller.modes)
    w, cw, gam = mm.omega, mm.two_xi_omega, mm.participation
    lam = (mm.Phi[:, list(unc)].T @ mm.structure.D
           / mm.m_star[list(unc)][:, None]) @ controller.P if spill \
        else np.zeros((len(unc), len(ctrl)))
    g1, g2 = controller.g1, controller.g2
    wc2 = w[ctrl] ** 2 + g1
    cc = cw[ctrl] + g2
    peaks = np.sort(np.concatenate([w[list(unc)], np.sqrt(wc2)]))
    top = 20 * peaks[-1]

    def transfer(om: float, k: int) -> complex:
        i = unc[k]
        hcl = 1.0 / (wc2 - om * om + 1j * om * cc)
        force = (-gam[i] if direct else 0.0) \
            + np.sum(lam[k] * (g1 + 1j * om * g2) * gam[ctrl] * hcl)
        return force / (w[i] ** 2 - om * om + 1j * om * cw[i])

    def integrate(fun, upper):
        pts = [p for p in peaks if p < upper]
        edges = [0.0] + pts + [upper] if np.isfinite(upper) else [0.0] + pts + [top]
        total = 0.0
        for a, b in zip(edges[:-1], edges[1:]):
            total += quad(fun, a, b, limit=400, epsabs=0.0, epsrel=1e-11)[0]
        if not np.isfinite(upper):
            total += quad(fun, top, np.inf, limit=400, epsabs=0.0, epsrel=1e-11)[0]
        return 2.0 * S0 * total  # even integrand: twice the half line

    out_q, out_dq, out_ddq = (np.empty(len(unc)) for _ in range(3))
    for k in range(len(unc)):
        def mag2(om, k=k):
            return abs(transfer(om, k)) ** 2
        out_q[k] = integrate(mag2, np.inf)
        out_dq[k] = integrate(lambda om: om ** 2 * mag2(om), np.inf)
        out_ddq[k] = integrate(lambda om: om ** 4 * mag2(om), omega_u)
    return out_q, out_dq, out_ddq
