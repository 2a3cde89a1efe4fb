"""`ModalController`: the result of an IMSC or MIMSC design.

Both designs share one structure (paper Eqs. 5-8 and 34-40): modal gains
V_j = -g1_j q_j - g2_j q_j' on the R controlled modes, mapped to the m
actuators by an allocation matrix P (m x R) with L_c P = I, so that
u = -G1 q_c - G2 q_c' with G1 = P diag(g1), G2 = P diag(g2). The modal
coordinates come from the modal filter q_c = M_c*^-1 Phi_c^T M z, which
gives the physical state feedback u = -K [z; v].

Gains are held in this factored form (m x R and R x n); the m x 2n gain K
is formed only when asked for.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .._core.validation import readonly as _readonly
from .._core.exceptions import DesignError
from .._core.signals import signal_names
from ..model.modal_analysis import ModalModel, modal_analysis
from ..model.structure import Structure
from .._core import config

__all__ = ["ModalController", "resolve_modes", "check_prefix"]

_PREFIX = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: Signal groups of the plants (other than the forces u): a controller output
#: of one of these names would be connected to the wrong signals, or to its
#: own inputs, by `control.interconnect`.
RESERVED_PREFIXES = ("z", "v", "a", "drift", "y", "ag", "noise", "q", "dq")


def check_prefix(prefix: Any, name: str = "outputs") -> str:
    """A signal-name prefix such as ``"u"`` or ``"u_cmd"`` (an identifier)."""
    if not isinstance(prefix, str) or not _PREFIX.match(prefix):
        raise ValueError(f"{name} must be a signal-name prefix such as 'u' or "
                         f"'u_cmd' (letters, digits, '_'), got {prefix!r}")
    if prefix in RESERVED_PREFIXES:
        raise ValueError(f"{name}: {prefix!r} names signals of the plant "
                         f"({', '.join(RESERVED_PREFIXES)}); choose another prefix "
                         f"such as 'u' or 'u_cmd'")
    return prefix


def resolve_modes(modes, n_available: int, *, name: str = "modes") -> tuple[int, ...]:
    """Mode indices from a count R or a sequence of zero-based indices."""
    if isinstance(modes, bool):
        raise TypeError(f"{name} must be a count or a sequence of mode indices")
    if isinstance(modes, (int, np.integer)):
        if not 1 <= modes <= n_available:
            raise ValueError(f"{name}: the number of controlled modes must be in "
                             f"1..{n_available}, got {modes}")
        return tuple(range(int(modes)))
    try:
        given = list(modes)
        idx = [int(k) for k in given]
        # [True] would silently mean mode 1, 0.5 mode 0
        if any(isinstance(k, (bool, np.bool_)) or int(k) != k for k in given):
            raise TypeError
    except (TypeError, ValueError, OverflowError):  # OverflowError: [np.inf]
        raise TypeError(f"{name} must be a count or a sequence of integer mode "
                        f"indices, got {modes!r}") from None
    if not idx:
        raise ValueError(f"{name} must name at least one mode")
    # an integral float is shown as given (1e+300, not its 301 digits)
    bad = [k if isinstance(g, (int, np.integer)) else float(g)
           for k, g in zip(idx, given) if not 0 <= k < n_available]
    if bad:
        raise ValueError(f"{name}: mode index {bad[0]} is out of range 0.."
                         f"{n_available - 1}")
    if len(set(idx)) != len(idx):
        raise ValueError(f"{name} must not repeat a mode: got {idx}")
    return tuple(idx)


def modal_model_for(structure, modes, normalization: str) -> tuple[ModalModel, tuple]:
    """The modal model a design works on, and the resolved mode indices."""
    if isinstance(structure, ModalModel):
        mm = structure
        if normalization is not None and normalization != mm.normalization:
            raise ValueError(f"normalization {normalization!r} differs from the "
                             f"given ModalModel's {mm.normalization!r}")
        return mm, resolve_modes(modes, mm.n_modes)
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure or ModalModel, "
                        f"got {type(structure).__name__}")
    idx = resolve_modes(modes, structure.n)
    n_modes = structure.n if structure.n <= config.get("all_modes_limit") else max(idx) + 1
    return modal_analysis(structure, n_modes, normalization or "unit"), idx


class _MassSolver:
    """Solves M x = b for dense or sparse M, factorising once."""

    def __init__(self, M):
        self.sparse = sps.issparse(M)
        self.inv_diag = None
        if self.sparse:
            diag = M.diagonal()
            if (M - sps.diags(diag)).count_nonzero() == 0:
                self.inv_diag = 1.0 / diag
                self.lu = None
            else:
                self.lu = spla.splu(sps.csc_matrix(M))
        else:
            M = np.asarray(M)
            diag = np.diag(M)
            if np.count_nonzero(M) == np.count_nonzero(diag):
                # Lumped (diagonal) mass: no O(n^3) Cholesky factorisation.
                self.inv_diag = 1.0 / diag
            else:
                self.fac = sla.cho_factor(M)

    def solve(self, b: np.ndarray) -> np.ndarray:
        if not self.sparse and self.inv_diag is None:
            return sla.cho_solve(self.fac, b)
        if self.inv_diag is not None:
            return b * (self.inv_diag[:, None] if b.ndim == 2 else self.inv_diag)
        return self.lu.solve(b)


def allocation_matrix(mm: ModalModel, idx: tuple, allocation: str,
                      weight: Any = None) -> np.ndarray:
    """Allocation P (m x R) with L_c P = I (Eq. 6 with a valid inverse).

    ``"pinv"``: Moore-Penrose right inverse L_c^T (L_c L_c^T)^-1, the
    minimum-norm forces (the valid form of Eq. 7). ``"weighted"``: minimises
    u^T W u, P = W^-1 L_c^T (L_c W^-1 L_c^T)^-1. ``"mass"``: W = D^T M^-1 D,
    the MIMSC weighting, which minimises the spillover in the M^-1 norm
    (and removes it when every M phi_j lies in the range of D).
    """
    s = mm.structure
    phi = mm.Phi[:, list(idx)]
    mstar = mm.m_star[list(idx)]
    Hc = phi.T @ s.D                       # R x m, Eq. (33a)
    R = len(idx)
    if s.m < R:
        raise DesignError(f"{s.m} actuators cannot control {R} modes: modal "
                          f"space control needs m >= R (paper Appendix B)")
    sv = np.linalg.svd(Hc, compute_uv=False)
    # Also test H_c with unit mode shapes and unit actuator patterns (entries
    # are cosines): the relative test alone cannot see a single controlled
    # mode (R = 1) with its only actuators at a node.
    Hn = Hc / np.linalg.norm(phi, axis=0)[:, None] \
        / (spla.norm(s.D, axis=0) if sps.issparse(s.D)
           else np.linalg.norm(s.D, axis=0))[None, :]
    sv_n = np.linalg.svd(Hn, compute_uv=False)
    if sv[-1] <= 1e-10 * sv[0] or sv_n[-1] <= 1e-10:
        rank = int(np.sum((sv > 1e-10 * sv[0]) & (sv_n > 1e-10)))
        raise DesignError(f"the actuators cannot excite the controlled modes "
                          f"independently: H_c = Phi_c^T D has rank "
                          f"{rank} < R = {R} (an actuator sits at a node of a "
                          f"controlled mode?)")
    Lc = Hc / mstar[:, None]
    if allocation == "pinv":
        return np.linalg.pinv(Lc)
    if allocation == "weighted":
        W = weight
        WiLt = np.linalg.solve(W, Lc.T)
        return WiLt @ np.linalg.inv(Lc @ WiLt)
    if allocation == "mass":
        solver = _MassSolver(s.M)
        if _is_identity(s.D):
            # W^-1 = M: P = M Phi_c (Phi_c^T M Phi_c)^-1 M_c* = M Phi_c.
            return np.asarray(s.M @ phi)
        Dd = s.D.toarray() if sps.issparse(s.D) else s.D
        W = Dd.T @ solver.solve(Dd)        # D^T M^-1 D, m x m
        WiLt = np.linalg.solve(W, Lc.T)
        return WiLt @ np.linalg.inv(Lc @ WiLt)
    raise ValueError(f"allocation must be 'pinv', 'weighted' or 'mass', got "
                     f"{allocation!r}")


def _is_identity(D) -> bool:
    if D.shape[0] != D.shape[1]:
        return False
    if sps.issparse(D):  # the sparse identity of a large Structure
        return (D - sps.identity(D.shape[0])).count_nonzero() == 0
    return np.array_equal(D, np.eye(D.shape[0]))


def spillover_index(mm: ModalModel, idx: tuple, P: np.ndarray) -> float:
    """Normalisation-free size of the spillover of an allocation P.

    ||D P - M Phi_c||_{M^-1} / ||M Phi_c||_{M^-1} (Frobenius over the
    columns). The controlled modal components of D P - M Phi_c vanish
    (L_c P = I), so the numerator is sqrt(sum over *all* uncontrolled
    modes of (phi_k^T D P)^2 / m_k*): the spillover into every uncontrolled
    mode, including modes not computed, without needing them.
    """
    s = mm.structure
    if len(idx) == s.n:  # every mode controlled: no mode to spill into
        return 0.0
    phi = mm.Phi[:, list(idx)]
    target = np.asarray(s.M @ phi)
    err = s.D @ P - target
    solver = _MassSolver(s.M)
    num = float(np.sum(err * solver.solve(err)))
    den = float(np.sum(mm.m_star[list(idx)]))
    return float(np.sqrt(max(num, 0.0) / den)) if den > 0 else 0.0


@dataclass(frozen=True, eq=False)
class ModalController:
    """A modal space controller: u = -G1 q_c - G2 q_c' (Eqs. 8, 34).

    Attributes
    ----------
    kind : str
        ``"IMSC"`` or ``"MIMSC"``.
    modal_model : ModalModel
        The modal model the design used (its structure is the nominal plant).
    modes : tuple of int
        Zero-based indices of the R controlled modes.
    g1, g2 : (R,) ndarray
        Modal gains: V_j = -g1_j q_j - g2_j q_j' (1/s^2 and 1/s for
        dimensionless Phi), Eq. (21): g1 = gamma omega^2, g2 = 2 beta xi omega.
    P : (m, R) ndarray
        Allocation of modal forces to actuators (kg for dimensionless Phi),
        L_c P = I.
    G1, G2 : (m, R) ndarray
        Physical gains u = -G1 q_c - G2 q_c' (N/m and N s/m for dimensionless
        Phi), Eq. (40) for MIMSC.
    s, d : (R,) ndarray or None
        MIMSC modal gains s_j (N/m) and d_j (N s/m) of Eqs. (36), (50); None
        for IMSC.
    Q : (R, 2, 2) ndarray
        State weight of each controlled mode on (q_j, q_j').
    R : (R,) ndarray
        Weight of each mode's modal force V_j (for MIMSC, R1 m_j*).
    design : dict
        Every design input (method, weights as given, allocation, ...).
    spillover_index : float
        ||D P - M Phi_c||_{M^-1} / ||M Phi_c||_{M^-1}: 0 when the controller
        puts no force into any uncontrolled mode (see `spillover`).
    riccati_residual : float
        Largest relative Riccati residual of the per-mode solutions (0 for
        the closed form).

    See Also
    --------
    modalctl.save_controller, modalctl.load_controller : save a design to a file
        and reload it (bit for bit).
    """

    kind: str
    modal_model: ModalModel
    modes: tuple
    g1: np.ndarray
    g2: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    design: dict = field(repr=False)
    spillover_index: float = 0.0
    riccati_residual: float = 0.0
    s: np.ndarray | None = None
    d: np.ndarray | None = None

    def __post_init__(self):
        for name in ("g1", "g2", "P", "Q", "R", "s", "d"):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.array(arr, dtype=float)
                arr.flags.writeable = False
                object.__setattr__(self, name, arr)

    @property
    def structure(self) -> Structure:
        """The nominal structure of the design."""
        return self.modal_model.structure

    @property
    def n_controlled(self) -> int:
        """R, the number of controlled modes."""
        return len(self.modes)

    @cached_property
    def G1(self) -> np.ndarray:
        """Displacement gains (m x R), u = -G1 q_c - G2 q_c'."""
        return _readonly(self.P * self.g1)

    @cached_property
    def G2(self) -> np.ndarray:
        """Velocity gains (m x R)."""
        return _readonly(self.P * self.g2)

    @cached_property
    def modal_filter(self) -> np.ndarray:
        """F = M_c*^-1 Phi_c^T M (R x n): q_c = F z, q_c' = F v."""
        mm = self.modal_model
        idx = list(self.modes)
        phi = mm.Phi[:, idx]
        F = np.asarray((self.structure.M @ phi).T) / mm.m_star[idx][:, None]
        return _readonly(F)

    @cached_property
    def K(self) -> np.ndarray:
        """Physical state-feedback gain (m x 2n): u = -K [z; v] (N/m, N s/m).

        Formed on demand; for large models use the factored form
        G1 @ modal_filter, G2 @ modal_filter.
        """
        F = self.modal_filter
        return _readonly(np.hstack([self.G1 @ F, self.G2 @ F]))

    @property
    def closed_loop_omega(self) -> np.ndarray:
        """Designed closed-loop frequencies of the controlled modes (rad/s).

        From q'' + (2 xi omega + g2) q' + (omega^2 + g1) q = 0 (Eq. 20):
        omega_cl = sqrt(omega^2 + g1).
        """
        w = self.modal_model.omega[list(self.modes)]
        return np.sqrt(w ** 2 + self.g1)

    @property
    def closed_loop_xi(self) -> np.ndarray:
        """Designed closed-loop damping ratios of the controlled modes."""
        mm = self.modal_model
        c = mm.two_xi_omega[list(self.modes)] + self.g2
        return c / (2 * self.closed_loop_omega)

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Designed poles of the controlled modes (rad/s), two per mode."""
        wn, z = self.closed_loop_omega, self.closed_loop_xi
        disc = np.sqrt((z ** 2 - 1).astype(complex))
        return np.concatenate([wn * (-z + disc), wn * (-z - disc)])

    @property
    def statespace(self) -> ct.StateSpace:
        """The control law as a static python-control block u = -K [z; v].

        Inputs ``z[i]``, ``v[i]`` (m, m/s); outputs ``u[j]`` (N). The minus
        sign is inside the block: connect it with `control.interconnect`
        (or as positive feedback).
        """
        return self.feedback_block()

    def feedback_block(self, *, outputs: str = "u") -> ct.StateSpace:
        """The static full-state block u = -K [z; v] with outputs named by `outputs`.

        Parameters
        ----------
        outputs : str, optional
            Prefix of the output names (default ``"u"``); e.g. ``"u_cmd"``
            when an actuator or a saturation sits between the controller
            and the plant's inputs ``u[j]``.

        Returns
        -------
        control.StateSpace
            Inputs ``z[i]``, ``v[i]`` (m, m/s); outputs ``<outputs>[j]``
            (N); no states.

        Raises
        ------
        ValueError
            If `outputs` is not a valid signal prefix or names signals of
            the plant (``z``, ``v``, ``a``, ``drift``, ``y``, ``ag``,
            ``noise``, ``q``, ``dq``).

        See Also
        --------
        modalctl.output_feedback : the block from sensor outputs ``y[k]``.

        Examples
        --------
        >>> import modalctl
        >>> b = modalctl.examples.six_story()
        >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
        >>> c.feedback_block(outputs="u_cmd").output_labels[:2]
        ['u_cmd[0]', 'u_cmd[1]']
        """
        prefix = check_prefix(outputs)
        n, m = self.structure.n, self.structure.m
        return ct.ss(np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros((m, 0)),
                     -self.K, inputs=signal_names("z", n) + signal_names("v", n),
                     outputs=signal_names(prefix, m),
                     name=f"{self.kind} controller")

    def table(self) -> list[dict]:
        """One dict per controlled mode: mode, omega, xi open / closed loop, gains.

        ``mode`` is the zero-based index the API takes (mode 0 is the
        paper's "mode 1"); the values are plain Python floats.
        """
        mm = self.modal_model
        rows = []
        for k, j in enumerate(self.modes):
            row = dict(mode=int(j), omega=float(mm.omega[j]), xi=float(mm.xi[j]),
                       omega_cl=float(self.closed_loop_omega[k]),
                       xi_cl=float(self.closed_loop_xi[k]), g1=float(self.g1[k]),
                       g2=float(self.g2[k]))
            if self.s is not None:
                row.update(s=float(self.s[k]), d=float(self.d[k]))
            rows.append(row)
        return rows

    def __repr__(self) -> str:
        st = self.structure
        head = (f"ModalController({self.kind}, modes {[int(j) for j in self.modes]} "
                f"of {st.n}, m={st.m} actuators, "
                f"{self.design.get('method', '')}, normalization="
                f"{self.modal_model.normalization!r}, spillover index "
                f"{self.spillover_index:.3g})")
        lines = [head, " mode  omega (rad/s)  xi (%)  omega_cl  xi_cl (%)"
                       "          g1          g2" + ("           s           d"
                                                     if self.s is not None else "")]
        for r in self.table():
            line = (f" {r['mode']:4d} {r['omega']:14.5g} {100 * r['xi']:7.3f}"
                    f" {r['omega_cl']:9.5g} {100 * r['xi_cl']:10.3f}"
                    f" {r['g1']:11.5g} {r['g2']:11.5g}")
            if self.s is not None:
                line += f" {r['s']:11.5g} {r['d']:11.5g}"
            lines.append(line)
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        has_s = self.s is not None
        head = ("<tr><th>mode</th><th>&omega; (rad/s)</th><th>&xi; (%)</th>"
                "<th>&omega;<sub>cl</sub> (rad/s)</th><th>&xi;<sub>cl</sub> (%)</th>"
                "<th>g1 (1/s&sup2;)</th><th>g2 (1/s)</th>"
                + ("<th>s (N/m)</th><th>d (N s/m)</th>" if has_s else "") + "</tr>")
        body = "".join(
            f"<tr><td>{r['mode']}</td><td>{r['omega']:.5g}</td>"
            f"<td>{100 * r['xi']:.3f}</td><td>{r['omega_cl']:.5g}</td>"
            f"<td>{100 * r['xi_cl']:.3f}</td><td>{r['g1']:.5g}</td>"
            f"<td>{r['g2']:.5g}</td>"
            + (f"<td>{r['s']:.5g}</td><td>{r['d']:.5g}</td>" if has_s else "")
            + "</tr>" for r in self.table())
        return (f"<table><caption>{self.kind} controller, spillover index "
                f"{self.spillover_index:.3g}</caption>{head}{body}</table>")


