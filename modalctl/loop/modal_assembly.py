r"""The one assembly of the modal closed loop (spillover, the modal loop, its StateSpace).

In the modal coordinates q of the first N modes of a structure (Phi,
m*, a = omega^2, c = 2 xi omega, Gamma), with a modal controller that
reads q_c = F z through its modal filter F and applies u = -P (g1 q_c +
g2 q_c'), the closed loop is

.. math::

    q'' + (\mathrm{diag}(c) + C_d) q' + \mathrm{diag}(a) q
        = -\Gamma a_g - W (g_1 \circ T q + g_2 \circ T q'),

with T = F Phi (R x N: the selection of the controlled modes on the
design model, a full coupling on any other structure), W = M*^-1 Phi^T D P
(N x R, the modal force per unit modal control force) and C_d the
off-diagonal part of M*^-1 Phi^T C Phi (zero for classical damping).

Every consumer builds on `modal_loop_terms` (the terms above) and
`modal_loop_matrices` (the dense A, b over any subset of modes):
`spillover` and `modal_closed_loop_matrices` (all modes, dense), and
`ModalClosedLoop` (a dense core and independent 2x2 blocks, see
`split_core`) with its `to_statespace`.

Two tolerances decide what counts as round-off, one each for the filter
and the damping, both relative: config key ``same_model_rtol`` (T against the selection
of the controlled modes) and `DAMPING_RTOL` (the coupling measure of
`ModalModel.damping_coupling`, |c_ij| / sqrt(c_ii c_jj)).

*Non-classical damping* is kept, not neglected (the full model judges a
design): every mode with a retained off-diagonal term of Phi^T C Phi joins
the dense core of `ModalClosedLoop`, which is then exact for the N modes.
Cost: the core's eigenvalues, Lyapunov equation and discretisation are
O((2 nc)^3) for nc core modes, and a C that couples every mode (a damper
at one floor, a rank-one C) makes nc = N: 2N dense states, as the
StateSpace route. Coupling to truncated modes (k >= N) is neglected (they
respond quasi-statically). `modal_closed_loop` warns
(`DampingCouplingWarning`) when the coupling measure exceeds
the config key ``damping_coupling_warning`` (default 1e-3), the level at which
`modal_analysis` calls the damping non-classical.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Any

import numpy as np

from .._core import config
from .._core.exceptions import DampingCouplingWarning
from .._core.validation import readonly as _readonly
from ..model.modal_analysis import ModalModel, modal_analysis
from .kernels import companion_roots

__all__ = ["DAMPING_RTOL", "evaluation_modes", "filter_coupling",
           "damping_coupling_matrix", "modal_loop_terms", "modal_loop_matrices",
           "split_core"]

# The controller's modal filter read on the evaluation modes, T = F Phi, is a
# selection of the controlled modes (to round-off) when both come from the
# same structure: off-selection entries below config "same_model_rtol"
# (relative) are dropped; larger ones mean a perturbed structure and a fully
# coupled loop. The one "same model" tolerance of spillover and the modal loop.

# Off-diagonal modal damping below this (relative to sqrt(c_ii c_jj), the
# measure of ModalModel.damping_coupling) is the round-off of a classical C
# given as a matrix and is dropped; anything above is kept.
DAMPING_RTOL = 1e-8

# An uncontrolled mode whose poles lie within config "separation_rtol"
# (relative) of a pole of the dense core (the controlled modes) is moved into
# the core: the Sylvester solution that decouples it would otherwise be
# ill-conditioned.


def evaluation_modes(structure, controller, N: int) -> ModalModel:
    """The first N modes of `structure`, reusing the controller's modal model.

    The controller's own `ModalModel` when it is of this structure and
    holds N modes, its first N when it holds more (no new eigensolution),
    else a modal analysis in the controller's normalisation (``"unit"``
    without a controller). The evaluation model of `ModalClosedLoop` and
    `spillover`.
    """
    if controller is not None:
        mm = controller.modal_model
        if mm.structure is structure and mm.n_modes >= N:
            return mm if mm.n_modes == N else _first_modes(mm, N)
        return modal_analysis(structure, N, mm.normalization)
    return modal_analysis(structure, N, "unit")


def _first_modes(mm: ModalModel, N: int) -> ModalModel:
    """`mm` restricted to its first N modes (read-only arrays)."""
    arrays = {}
    for name in ("omega", "xi", "m_star", "k_star", "c_star", "participation",
                 "effective_mass"):
        arrays[name] = _readonly(getattr(mm, name)[:N])
    arrays["Phi"] = _readonly(mm.Phi[:, :N])
    arrays["C_modal"] = _readonly(mm.C_modal[:N, :N])
    return replace(mm, **arrays)


def filter_coupling(mm: ModalModel, controller) -> np.ndarray:
    """T = F Phi (R x N): the controller's modal coordinates in those of `mm`."""
    return np.asarray(controller.modal_filter @ mm.Phi)


def damping_coupling_matrix(mm: ModalModel):
    """C_d, the kept off-diagonal modal damping per unit modal mass, or None.

    C_d[i, j] = (Phi^T C Phi)[i, j] / m*_i for i != j where |c_ij| /
    sqrt(c_ii c_jj) > `DAMPING_RTOL` (the measure of
    `ModalModel.damping_coupling`), else 0; None when no term is kept
    (classical damping: no N x N array is formed).

    Returns
    -------
    Cd : (N, N) ndarray or None
        1/s.
    measure : float
        The largest kept |c_ij| / sqrt(c_ii c_jj) (0 when None).
    """
    if not mm.damping_coupling > DAMPING_RTOL:
        return None, 0.0
    Cm = np.asarray(mm.C_modal, dtype=float)
    d = np.diag(Cm)
    scale = np.sqrt(np.abs(np.outer(d, d)))
    off = Cm - np.diag(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(scale > 0, np.abs(off) / np.where(scale > 0, scale, 1), 0.0)
    keep = rel > DAMPING_RTOL
    if not np.any(keep):
        return None, 0.0
    return np.where(keep, off, 0.0) / mm.m_star[:, None], float(rel[keep].max())


def modal_loop_terms(structure, controller, mm: ModalModel) -> dict[str, Any]:
    """The terms of the modal closed loop on the modes of `mm` (module docstring).

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (`mm` holds its modes).
    controller : ModalController or None
    mm : ModalModel

    Returns
    -------
    dict
        ``a``, ``c``, ``gamma`` (N,); ``Cd`` (N x N or None, see
        `damping_coupling_matrix`) and ``damping_measure``; for a controller
        ``T`` (R x N, snapped to the selection when within
        config ``same_model_rtol``), ``W`` (N x R), ``P``, ``g1``, ``g2`` (else None);
        ``coupling`` (``"triangular"``, ``"full"`` or ``"none"``),
        ``picked`` (the modes T selects, or None) and ``residual``
        (max |T - S|).
    """
    terms: dict[str, Any] = dict(
        a=np.asarray(mm.omega, dtype=float) ** 2,
        c=np.asarray(mm.two_xi_omega, dtype=float),
        gamma=np.asarray(mm.participation, dtype=float),
        T=None, W=None, P=None, g1=None, g2=None, coupling="none", picked=None,
        residual=0.0)
    terms["Cd"], terms["damping_measure"] = damping_coupling_matrix(mm)
    if controller is None:
        return terms
    P = np.asarray(controller.P)
    T = filter_coupling(mm, controller)                       # R x N
    DP = np.asarray(structure.D @ P)                          # n x R
    W = (mm.Phi.T @ DP) / mm.m_star[:, None]                  # N x R = L P
    picked = np.argmax(np.abs(T), axis=1)
    S = np.zeros_like(T)
    S[np.arange(T.shape[0]), picked] = 1.0
    resid = float(np.max(np.abs(T - S)))
    if resid <= config.get("same_model_rtol") and np.unique(picked).size == picked.size:
        T, coupling = S, "triangular"
    else:
        coupling, picked = "full", None
    terms.update(T=T, W=W, P=P, g1=np.asarray(controller.g1),
                 g2=np.asarray(controller.g2), coupling=coupling, picked=picked,
                 residual=resid)
    return terms


def modal_loop_matrices(terms: dict, modes=None):
    """A (2k x 2k) and b (2k) of the loop restricted to `modes`, states [q; q'].

    The rows of the other modes are left out: exact when no kept term
    couples `modes` to them (the dense core of `split_core`), or for
    ``modes=None`` (all N modes: the full modal closed loop).

    Parameters
    ----------
    terms : dict
        From `modal_loop_terms` (possibly with rows of W or gamma zeroed,
        as `spillover` does for its cases).
    modes : sequence of int, optional
        Mode indices (default all).

    Returns
    -------
    A : (2k, 2k) ndarray
    b : (2k,) ndarray
    """
    if modes is None:
        modes = list(range(terms["a"].size))
    nc = len(modes)
    a, c, gamma = terms["a"][modes], terms["c"][modes], terms["gamma"][modes]
    lower_q, lower_v = -np.diag(a), -np.diag(c)
    if terms["T"] is not None and nc:
        Tk, Wk = terms["T"][:, modes], terms["W"][modes]
        lower_q = lower_q - (Wk * terms["g1"]) @ Tk
        lower_v = lower_v - (Wk * terms["g2"]) @ Tk
    if terms["Cd"] is not None and nc:
        lower_v = lower_v - terms["Cd"][np.ix_(modes, modes)]
    A = np.block([[np.zeros((nc, nc)), np.eye(nc)], [lower_q, lower_v]])
    b = np.concatenate([np.zeros(nc), -gamma])
    return A, b


def split_core(terms: dict, *, stacklevel: int = 2) -> tuple[dict, tuple]:
    """Split the loop into a dense core and independent 2x2 blocks.

    The core holds the modes the controller reads (the controlled ones for
    ``"triangular"`` coupling, every mode for ``"full"``), every mode with
    kept off-diagonal damping, and any other mode with a pole within
    config ``separation_rtol`` of a core pole. Every other mode is a 2x2 block
    driven by the core only (through the control forces).

    Warns
    -----
    DampingCouplingWarning
        When the kept damping coupling exceeds config ``damping_coupling_warning``.

    Returns
    -------
    parts : dict
        `terms` with ``A_core``, ``b_core``, ``core_poles``, ``core_idx``,
        ``drv``, ``driven``, ``Gmap`` and ``Ed`` added.
    core : tuple of int
    """
    parts = dict(terms)
    N = parts["a"].size
    a, c = parts["a"], parts["c"]
    if parts["coupling"] == "triangular":
        core = [int(j) for j in parts["picked"]]
    elif parts["coupling"] == "full":
        core = list(range(N))
    else:
        core = []
    if parts["Cd"] is not None:
        coupled = np.flatnonzero(np.any(parts["Cd"] != 0, axis=0)
                                 | np.any(parts["Cd"] != 0, axis=1))
        added = [int(j) for j in coupled if int(j) not in core]
        if parts["damping_measure"] > config.get("damping_coupling_warning"):
            nc = len(core) + len(added)
            warnings.warn(f"damping is non-classical (|c_ij| / sqrt(c_ii c_jj) up to "
                          f"{parts['damping_measure']:.3g}): the modal loop keeps "
                          f"the coupling, {len(coupled)} coupled modes join its "
                          f"dense core ({2 * nc} states)", DampingCouplingWarning,
                          stacklevel=stacklevel + 1)
        core = core + added
    # Move uncontrolled modes whose poles nearly coincide with a core pole
    # into the core (their decoupling Sylvester equation is ill-conditioned).
    while True:
        A_core, b_core = modal_loop_matrices(parts, core)
        core_poles = np.linalg.eigvals(A_core) if A_core.size else np.zeros(0)
        drv = np.setdiff1d(np.arange(N), core)
        if not (core_poles.size and drv.size):
            break
        mu = companion_roots(a[drv], c[drv])                    # nd x 2
        gap = np.abs(mu[:, :, None] - core_poles[None, None, :])
        scale = np.maximum(np.abs(mu)[:, :, None], np.abs(core_poles)[None, None, :])
        close = np.flatnonzero(np.any(gap <= config.get("separation_rtol") * np.maximum(scale, 1e-300),
                                      axis=(1, 2)))
        if not close.size:
            break
        core = core + [int(j) for j in drv[close]]
    parts.update(A_core=A_core, b_core=b_core, core_poles=core_poles,
                 core_idx=np.array(core, dtype=int), drv=drv,
                 driven=tuple(int(j) for j in drv))
    if parts["T"] is not None and core:
        # The R modal control forces read from the core: v = Gmap x_core, and
        # the spillover force on driven mode i is -W_i v (Ed = -W_d Gmap).
        Tk = parts["T"][:, core]
        parts["Gmap"] = np.hstack([parts["g1"][:, None] * Tk, parts["g2"][:, None] * Tk])
        parts["Ed"] = -parts["W"][drv] @ parts["Gmap"]
    else:
        parts["Gmap"] = np.zeros((0, 2 * len(core)))
        parts["Ed"] = np.zeros((drv.size, 2 * len(core)))
    return parts, tuple(core)
