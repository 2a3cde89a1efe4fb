"""Structured closed loops for large models: the modal fast path.

python-control's generic route treats a closed loop as a dense 2n-state
system: O(n^3) for an LQR design, a covariance or a frequency response and
O(n^2) per time step, which stops being usable at about 1000 DOFs. A modal
space controller does not need it. In the modal coordinates of the
structure the closed loop is

    q_j'' + (c_j + g2_j) q_j' + (a_j + g1_j) q_j = -Gamma_j a_g    (controlled)
    q_i'' + c_i q_i' + a_i q_i = -Gamma_i a_g - W_i (g1 q_c + g2 q_c')
                                                              (uncontrolled)

with a = omega^2, c = 2 xi omega and W = L P the modal force each mode
receives per unit modal control force (W_c = L_c P = I). MIMSC (W_r = 0
when every controlled M phi_j lies in the range of D) is decoupled mode by
mode; IMSC is block triangular: the controlled modes drive the
uncontrolled ones through the spillover W_r, never the other way. Every
result here is computed from that structure, exactly:

- time histories by exact discretisation of each block with the input
  linear between samples (first-order hold, as `control.forced_response`);
- stationary covariances and H2 norms from closed-form 2x2 Lyapunov and
  Sylvester solutions, cross-modal terms included (not SRSS);
- frequency responses by modal superposition, vectorised over frequency
  and mode.

The controlled modes (with any uncontrolled mode whose poles nearly
coincide with theirs, and any mode coupled to another by non-classical
damping) form a small dense core; every other mode is a 2x2 block driven
by the core. The exact change of variables w_i = x_i -
Y_i x_core, Y_i from a Sylvester equation solved for all modes at once,
leaves each w_i driven by a_g alone, so that time histories and
covariances need no coupled recursion. The controller enters only through
its factored gains (P, g1, g2 and the R x n modal filter): no n x n or
m x 2n matrix is formed.

The assembly (shared with `spillover`) is `modal_assembly`'s, the
numerical kernels are `kernels`'.

`ModalClosedLoop` is what `closed_loop(..., method="modal")` returns, and
what ``method="auto"`` returns where `closed_loop.route_costs` estimates
it cheaper than the dense StateSpace.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Sequence

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .._core.signals import signal_names, system_name
from .arguments import check_controller_fits, check_loop_arguments, warn_if_unstable as _warn_if_unstable
from .interface import ClosedLoop, as_closed_loop, expand_names
from ..design.controller import ModalController
from ..model.modal_analysis import ModalModel
from .kernels import (CompanionStep as _CompanionStep, DenseStep as _DenseStep,
                      companion_roots as _companion_roots,
                      companion_sylvester as _companion_sylvester,
                      core_frequency as _core_frequency,
                      decoupled_covariance as _decoupled_covariance, foh as _foh,
                      foh_companion as _foh_companion,
                      propagate as _simulate)
from .modal_assembly import evaluation_modes as _evaluation_modes
from .modal_assembly import modal_loop_matrices, modal_loop_terms, split_core
from .plant import output_names
from ..model.structure import Structure
from .._core import config
from .._core.signals import parse_output, split_signal
from .._core.validation import nonempty_list

__all__ = ["ModalClosedLoop", "modal_closed_loop", "h2_norm", "default_modes"]

# The tolerances of the assembly (same_model_rtol, separation_rtol in
# modalctl.config) are read by modal_assembly, the one assembly shared with
# spillover.

# At most this many time steps dt keep their discretisation per loop (LRU).
KERNEL_CACHE_SIZE = 8

@dataclass(frozen=True, eq=False)
class ModalClosedLoop(ClosedLoop):
    """A structure with a modal controller in feedback, in modal form.

    Build it with ``closed_loop(structure, controller, method="modal",
    n_modes=N)`` (or `modal_closed_loop`). The evaluation model is the
    first N modes of `structure` (all of them by default where that costs
    little, see `default_modes`; the model is then exact) with a static
    correction for the truncated
    ones; the controller is evaluated on it through its own modal filter
    and gains, so a controller designed on another (nominal) structure of
    the same size may be evaluated too (the loop is then fully coupled).

    Attributes
    ----------
    structure : Structure
        The structure the controller acts on.
    controller : ModalController or None
        The controller (None: the uncontrolled structure).
    modal_model : ModalModel
        The N evaluation modes (the controller's normalisation).
    outputs : tuple of str
        Default output names, as `closed_loop`'s: ``z[i]`` (m), ``v[i]``
        (m/s), ``a[i]`` (absolute, m/s^2), ``drift[i]`` (m), ``u[j]`` (N).
        All of them up to 2000 DOFs; above, those of the last DOF (the roof
        of a shear building), the first-story drift and ``u[0]``.
    truncated : bool
        True when N < n.
    static_correction : bool
        True when the quasi-static response of the truncated modes is added
        to the displacement and drift outputs (see Notes).
    coupling : str
        ``"triangular"`` (the controlled modes drive the uncontrolled ones
        only), ``"full"`` (a controller designed on another structure reads
        every mode: one dense block of 2N states) or ``"none"`` (no
        controller).
    core : tuple of int
        Evaluation modes in the dense block: the controlled ones (and any
        uncontrolled mode with a pole within 1e-3 of theirs or coupled to
        another by non-classical damping, or all modes for ``"full"``);
        every other mode is a 2x2 block.
    selection_residual : float
        max |F Phi - S| of the controller's modal filter F on the evaluation
        modes against the selection S of the controlled modes (relative to
        1); terms below 1e-8 are dropped.
    name : str

    See Also
    --------
    modal_closed_loop, closed_loop : build one.
    StateSpaceLoop : the dense route's loop.

    Notes
    -----
    *Static correction.* For truncated modes k > N, which respond
    quasi-statically in the band of interest, q_k = phi_k^T F / k_k* with
    F = D u - M r a_g, and their sum is

        z_trunc = (K^-1 - Phi_N K*_N^-1 Phi_N^T) F,

    computed with one sparse factorisation of K (or, for a shear-building
    chain, its explicit flexibility) applied to the R + 1 columns D P and
    M r; K^-1 is never formed. It is added to ``z`` and ``drift`` in time
    and frequency responses. Absolute accelerations carry the truncated
    modes' share of the ground motion, (r - Phi_N Gamma_N) a_g, as
    `modal_plant` does. Both are feed-through terms, under which white
    noise would have infinite variance: `covariance`, `rms` and `h2_norm`
    use the N-mode dynamics alone (with all modes kept there is no such
    term and every result is exact).

    *Non-classical damping.* Off-diagonal modal damping (Phi^T C Phi) is
    kept, not neglected (the full model judges a design): the coupled
    modes join the dense `core`, so that with all modes kept the loop
    equals ``closed_loop(method="direct")`` to round-off. A C coupling
    every mode makes the core 2N dense states (O(N^3) to build). See
    `modalctl.loop.modal_assembly`, the assembly shared with `spillover`
    and `to_statespace`; `modal_closed_loop` warns
    (`DampingCouplingWarning`) above a coupling of 1e-3.

    *Kernel cache.* The exact discretisations of the core and the 2x2
    blocks (`modalctl.loop.kernels.foh`, `foh_companion`) depend only on
    the loop and the time step, so each loop keeps them for its last
    `KERNEL_CACHE_SIZE` (8) steps, least recently used first out: a second
    `forced_response` with the same step recomputes nothing. Steps are
    compared exactly (float equality: a grid whose mean step differs in
    the last bit is another step), so a hit returns the very arrays a
    recomputation would give (bit-identical results). The cache is guarded
    by a lock: threads may share a loop; a step is computed once, under
    the lock. It is not part of the loop's value (not compared, not
    copied by `dataclasses.replace`).
    """

    structure: Structure
    controller: ModalController | None
    modal_model: ModalModel
    outputs: tuple
    truncated: bool
    static_correction: bool
    coupling: str
    core: tuple
    selection_residual: float
    name: str = ""
    _parts: dict = field(default_factory=dict, repr=False)
    _kernel_cache: "_KernelCache" = field(default_factory=lambda: _KernelCache(),
                                          init=False, repr=False, compare=False)

    # ------------------------------------------------------------------
    # basic properties
    # ------------------------------------------------------------------
    @property
    def n_modes(self) -> int:
        """N, the number of evaluation modes."""
        return self.modal_model.n_modes

    @property
    def driven(self) -> tuple:
        """Evaluation modes held as independent 2x2 blocks (not in `core`)."""
        return self._parts["driven"]

    @property
    def ninputs(self) -> int:
        """1: the ground acceleration ``ag`` (m/s^2)."""
        return 1

    @property
    def input_labels(self) -> list:
        """``["ag"]``."""
        return ["ag"]

    @property
    def output_labels(self) -> list:
        """The default output names (a list, as python-control's)."""
        return list(self.outputs)

    @property
    def noutputs(self) -> int:
        """Number of default outputs."""
        return len(self.outputs)

    @property
    def nstates(self) -> int:
        """2N: the states of the evaluation model."""
        return 2 * self.n_modes

    def output_index(self, name: str) -> int:
        """Row of output `name` in the default outputs (`forced_response`'s Y).

        Raises
        ------
        ValueError
            If `name` is not one of `outputs`.
        """
        try:
            return self.outputs.index(name)
        except ValueError:
            raise ValueError(f"{name!r} is not an output of this closed loop; "
                             f"its outputs are {_summary(self.outputs)} (pass "
                             f"outputs= to select others)") from None

    def resolve_outputs(self, outputs: str | Sequence[str] | None = None) -> tuple:
        """Output names from names or bare prefixes (``"z"`` = every ``z[i]``).

        Raises
        ------
        TypeError
            If `outputs` is not a string or a sequence of strings.
        ValueError
            For an unknown name or an index out of range.
        """
        if outputs is None:
            return self.outputs
        return _resolve_outputs(outputs, self.structure.n, self.structure.m)

    def poles(self) -> np.ndarray:
        """Closed-loop poles (rad/s): the dense core's, then two per 2x2 mode."""
        p = self._parts
        roots = _companion_roots(p["a"][p["drv"]], p["c"][p["drv"]])
        return np.concatenate([p["core_poles"], roots.reshape(-1)])

    # ------------------------------------------------------------------
    # the ClosedLoop interface (see loop/interface.py)
    # ------------------------------------------------------------------
    def select(self, outputs: str | Sequence[str],
               inputs: str | Sequence[str] | None = None) -> "ModalClosedLoop":
        """The same loop with `outputs` (names or prefixes) as its default outputs.

        Nothing is recomputed; `inputs` may only name ``ag``.
        """
        if inputs is not None:
            expand_names(inputs, list(self.input_labels), "inputs")
        return replace(self, outputs=tuple(self.resolve_outputs(outputs)))

    @property
    def dt(self) -> int:
        """0: continuous time."""
        return 0

    @property
    def is_linear(self) -> bool:
        """True."""
        return True

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The first pole (rad/s) with real part >= 0, or None when stable.

        Read from the modal blocks (no eigenvalue solve of the whole loop),
        so `max_states` (for the dense loop's cost) is ignored.
        """
        p = self._parts
        drv = p["drv"]
        bad_core = np.flatnonzero(p["core_poles"].real >= 0)
        if bad_core.size:
            return complex(p["core_poles"][bad_core[0]])
        bad = np.flatnonzero((p["a"][drv] <= 0) | (p["c"][drv] <= 0))
        if bad.size:
            k = bad[0]
            roots = _companion_roots(p["a"][drv][k:k + 1], p["c"][drv][k:k + 1])
            roots = np.ravel(roots)
            return complex(roots[np.argmax(roots.real)])
        return None

    def time_response(self, t: Any, inputs: Any,
                      outputs: str | Sequence[str] | None = None
                      ) -> ct.TimeResponseData:
        """`forced_response` as a `control.TimeResponseData` (unsqueezed).

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        inputs : (nt,) array_like
            Ground acceleration a_g at those times (m/s^2).
        outputs : str or sequence of str, optional
            Output names or prefixes (default `outputs`).

        Returns
        -------
        control.TimeResponseData
            ``.y`` of shape (n_outputs, nt), ``.output_labels`` their names.
        """
        Y, labels = self.forced_response(t, inputs, outputs)
        t = np.asarray(t, dtype=float)
        return ct.TimeResponseData(
            t, Y, inputs=np.asarray(inputs, dtype=float)[None],
            output_labels=list(labels), input_labels=["ag"],
            sysname=self.name, squeeze=False)

    def batch_response(self, t: Any, inputs: Any,
                       outputs: str | Sequence[str] | None = None):
        """Responses to a batch of ground motions (see `batch_time_response`).

        `forced_response` advanced for all runs at once
        (`modalctl.loop.batched.modal_batch`): inputs (runs, 1, nt) or
        (runs, nt), a_g in m/s^2; returns a `BatchResponse`.
        """
        from .batched import fallback_batch, modal_batch
        if type(self).time_response is not ModalClosedLoop.time_response:
            return fallback_batch(self, t, inputs, outputs)
        return modal_batch(self, t, inputs, outputs)

    # ------------------------------------------------------------------
    # output matrices in modal coordinates
    # ------------------------------------------------------------------
    def _rows(self, labels: tuple):
        """(Cq, Cv, dg): y = Cq q + Cv q' + dg a_g for the N-mode model."""
        p = self._parts
        Cq, Cv, Cu, dg = self._plant_rows(labels)
        if p["T"] is not None:            # v = g1 T q + g2 T q', the modal filter
            Cq -= (Cu * p["g1"]) @ p["T"]
            Cv -= (Cu * p["g2"]) @ p["T"]
        return Cq, Cv, dg

    def _plant_rows(self, labels):
        """(Cq, Cv, Cu, dg): y = Cq q + Cv q' - Cu v + dg a_g, v the modal control force.

        The R modal control forces v (u = -P v) are left as inputs of the
        rows, so that every loop reads them through its own controller
        (the modal filter of the state here, an estimator elsewhere).
        """
        p = self._parts
        st = self.structure
        N = self.n_modes
        Phi = self.modal_model.Phi
        a, c = p["a"], p["c"]
        k = len(labels)
        R = 0 if p["W"] is None else p["W"].shape[1]
        Cq, Cv, Cu, dg = np.zeros((k, N)), np.zeros((k, N)), np.zeros((k, R)), np.zeros(k)
        if not k:
            return Cq, Cv, Cu, dg
        kind = np.array([split_signal(s)[0] for s in labels])
        idx = np.array([split_signal(s)[1] for s in labels], dtype=int)
        ru, sg = p.get("RU"), p.get("SG")

        def z_rows(rows: np.ndarray):
            cq = Phi[rows].copy()
            cu = np.zeros((rows.size, R))
            d = np.zeros(rows.size)
            if sg is not None:
                d += sg[rows]
                if ru is not None:
                    cu += ru[rows]
            return cq, cu, d

        sel = np.flatnonzero(kind == "z")
        if sel.size:
            Cq[sel], Cu[sel], dg[sel] = z_rows(idx[sel])
        sel = np.flatnonzero(kind == "drift")
        if sel.size:
            cq, cu, d = z_rows(idx[sel])
            below = np.flatnonzero(idx[sel] > 0)
            if below.size:
                cq2, cu2, d2 = z_rows(idx[sel][below] - 1)
                cq[below] -= cq2
                cu[below] -= cu2
                d[below] -= d2
            Cq[sel], Cu[sel], dg[sel] = cq, cu, d
        sel = np.flatnonzero(kind == "v")
        if sel.size:
            Cv[sel] = Phi[idx[sel]]
        sel = np.flatnonzero(kind == "a")
        if sel.size:
            ph = Phi[idx[sel]]
            Cq[sel] = -ph * a
            Cv[sel] = -ph * c
            if p["Cd"] is not None:       # kept non-classical damping
                Cv[sel] -= ph @ p["Cd"]
            if R:
                Cu[sel] = ph @ p["W"]     # the kept modes' share of M^-1 D u
            if self.truncated:
                dg[sel] = st.r[idx[sel]] - ph @ p["gamma"]
        sel = np.flatnonzero(kind == "u")
        if sel.size and R:
            Cu[sel] = p["P"][idx[sel]]
        return Cq, Cv, Cu, dg

    def _split_rows(self, labels: tuple):
        """Rows on the core states, on the 2x2 blocks' q and q', and dg."""
        p = self._parts
        Cq, Cv, dg = self._rows(labels)
        core, drv = p["core_idx"], p["drv"]
        C_core = np.hstack([Cq[:, core], Cv[:, core]])
        return C_core, Cq[:, drv], Cv[:, drv], dg

    # ------------------------------------------------------------------
    # decoupling of the 2x2 blocks from the core (for time and covariance)
    # ------------------------------------------------------------------
    @cached_property
    def _decoupling(self):
        """Y with w_i = x_i - Y_i x_core independent of the core, and beta.

        x_i' = A_i x_i + E_i x_core + b_i a_g becomes w_i' = A_i w_i +
        beta_i a_g with A_i Y_i - Y_i A_core = -E_i, beta_i = b_i - Y_i b_core:
        each mode is then a 2-state system driven by a_g alone.
        """
        p = self._parts
        drv = p["drv"]
        nd, nc2 = drv.size, p["A_core"].shape[0]
        b_d = np.zeros((nd, 2))
        b_d[:, 1] = -p["gamma"][drv]
        if nd == 0 or nc2 == 0:
            return np.zeros((nd, 2, nc2)), b_d
        E = np.zeros((nd, 2, nc2))
        E[:, 1, :] = p["Ed"]
        Y = _companion_sylvester(p["a"][drv], p["c"][drv], -p["A_core"], -E)
        beta = b_d - Y @ p["b_core"]
        return Y, beta

    # ------------------------------------------------------------------
    # time histories
    # ------------------------------------------------------------------
    def forced_response(self, t: Any, ag: Any,
                        outputs: str | Sequence[str] | None = None) -> tuple:
        """Response from rest to a ground acceleration, by exact discretisation.

        Each block is discretised exactly with a_g linear between samples
        (first-order hold), the assumption of `control.forced_response`, so
        the two agree to round-off on the same model.

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        ag : (nt,) array_like
            Ground acceleration at those times (m/s^2).
        outputs : str or sequence of str, optional
            Output names or prefixes (default `outputs`). Choose few for a
            large model: Y holds len(outputs) x nt values.

        Returns
        -------
        Y : (n_outputs, nt) ndarray
            The outputs (SI units of each, see `outputs`).
        labels : tuple of str
            Their names, in the order of the rows of Y.

        Raises
        ------
        ValueError
            If `t` is not increasing and equally spaced, or `ag` does not
            match it or is not finite.

        Examples
        --------
        >>> import numpy as np, modalctl
        >>> b = modalctl.examples.six_story()
        >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1),
        ...                           method="modal")
        >>> t = np.arange(0, 5, 0.01)
        >>> Y, labels = cl.forced_response(t, np.sin(2 * t), outputs="z[5]")
        >>> Y.shape, labels
        ((1, 500), ('z[5]',))
        """
        t, ag, dt = _check_time(t, ag)
        labels = self.resolve_outputs(outputs)
        C_core, Cdq, Cdv, dg = self._split_rows(labels)
        p = self._parts
        Y = np.outer(dg, ag)
        Yd, beta = self._decoupling
        nd = beta.shape[0]
        if nd:
            Phi_d, G0, G1 = self._steps(dt)["driven"]
            C_core = C_core + Cdq @ Yd[:, 0, :] + Cdv @ Yd[:, 1, :]
            Y += _simulate(_CompanionStep(Phi_d), G0.T.reshape(-1),
                           G1.T.reshape(-1), np.hstack([Cdq, Cdv]), ag)
        if p["A_core"].shape[0]:
            Ad, B0, B1 = self._steps(dt)["core"]
            Y += _simulate(_DenseStep(Ad), B0, B1, C_core, ag)
        return Y, labels

    def _steps(self, dt: float) -> dict:
        """The exact FOH discretisation of the core and the 2x2 blocks for `dt`.

        Cached per loop and step (see the class Notes): computed once per
        exact float `dt`, read-only arrays.
        """
        return self._kernel_cache.get(dt, self._discretise)

    def _discretise(self, dt: float) -> dict:
        p = self._parts
        out = {}
        _, beta = self._decoupling
        if beta.shape[0]:
            drv = p["drv"]
            out["driven"] = _foh_companion(p["a"][drv], p["c"][drv], beta, dt)
        if p["A_core"].shape[0]:
            # The dense core: one augmented exponential, as python-control.
            out["core"] = _foh(p["A_core"], p["b_core"], dt)
        return out

    # ------------------------------------------------------------------
    # frequency responses
    # ------------------------------------------------------------------
    def frequency_response(self, omega: Any,
                           outputs: str | Sequence[str] | None = None
                           ) -> ct.FrequencyResponseData:
        """Frequency response from ``ag`` by modal superposition.

        Parameters
        ----------
        omega : array_like
            Circular frequencies (rad/s), positive.
        outputs : str or sequence of str, optional
            Output names or prefixes (default `outputs`).

        Returns
        -------
        FrequencyResponseData
            Input ``ag``, the chosen outputs; ``.complex`` has shape
            (n_outputs, 1, n_freq) (output unit per m/s^2), squeezed to
            (n_freq,) for a single output as python-control does.

        Raises
        ------
        ValueError
            If `omega` is empty or holds non-positive or non-finite values.

        Examples
        --------
        >>> import numpy as np, modalctl
        >>> b = modalctl.examples.six_story()
        >>> cl = modalctl.closed_loop(b, modalctl.imsc(b, 1, (57.2, 1), 2.0),
        ...                           method="modal")
        >>> w = np.logspace(0, 2, 50)
        >>> cl.frequency_response(w, ["z[5]", "drift[0]"]).complex.shape
        (2, 1, 50)
        """
        w = np.atleast_1d(_real_array(omega, "omega", "an array of real frequencies "
                                      "(rad/s)"))
        if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) \
                or np.any(w <= 0):
            raise ValueError("omega must be a non-empty 1-D array of positive, "
                             "finite frequencies (rad/s)")
        H, labels = self._frequency(w, self.resolve_outputs(outputs))
        return ct.frd(H[:, None, :], w, inputs=["ag"], outputs=list(labels),
                      name=system_name(self.name or "modal closed loop"))

    def _frequency(self, w: np.ndarray, labels: tuple):
        p = self._parts
        C_core, Cdq, Cdv, dg = self._split_rows(labels)
        s = 1j * w
        H = np.broadcast_to(dg.astype(complex), (w.size, dg.size)).copy()
        A_core, b_core = p["A_core"], p["b_core"]
        nc2 = A_core.shape[0]
        Xc = _core_frequency(A_core, b_core, s) if nc2 else np.zeros((w.size, 0))
        if nc2:
            H += Xc @ C_core.T
        drv = p["drv"]
        if drv.size:
            # x_i = (sI - A_i)^-1 (b_i + E_i x_core): q_i = h_i f_i with
            # h_i = 1 / (a_i - w^2 + i c_i w), f_i = -Gamma_i + Ed_i x_core.
            h = np.empty((w.size, drv.size), dtype=complex)
            np.subtract(p["a"][drv][None, :], (w * w)[:, None], out=h.real)
            np.multiply(w[:, None], p["c"][drv][None, :], out=h.imag)
            np.reciprocal(h, out=h)
            g = -p["gamma"][drv][:, None]
            # Spillover forcing Ed x_core = -W_d v with v = Gmap x_core, the
            # R modal control forces (Ed has rank R, not 2 nc).
            if nc2 and p["W"] is not None and np.any(p["Ed"]):
                Wd, v = p["W"][drv], -(Xc @ p["Gmap"].T)
            else:
                Wd, v = np.zeros((drv.size, 0)), np.zeros((w.size, 0))
            k, ne = Cdq.shape[0], Wd.shape[1]
            if 2 * k * (1 + ne) <= drv.size:
                # Few outputs: y = sum_i (Cq_i + s Cv_i) h_i f_i is one product
                # of h with a right-hand matrix; s factors out of the Cv part.
                cols = [Cdq.T * g, Cdv.T * g]
                for j in range(ne):
                    cols += [Cdq.T * Wd[:, j:j + 1], Cdv.T * Wd[:, j:j + 1]]
                Z = h @ np.hstack(cols)
                sc = s[:, None]
                H += Z[:, :k] + sc * Z[:, k:2 * k]
                for j in range(ne):
                    lo = 2 * k * (j + 1)
                    H += v[:, j:j + 1] * (Z[:, lo:lo + k] + sc * Z[:, lo + k:lo + 2 * k])
            else:
                h *= (v @ Wd.T + g.T) if ne else g.T
                H += h @ Cdq.T
                h *= s[:, None]
                H += h @ Cdv.T
        return H.T, labels

    # ------------------------------------------------------------------
    # stationary covariances and H2 norms
    # ------------------------------------------------------------------
    def covariance(self, outputs: str | Sequence[str] | None = None, *,
                   S0: float) -> np.ndarray:
        """Stationary covariance of outputs under white-noise ground acceleration.

        a_g has the two-sided PSD S0 on -inf < omega < inf, i.e.
        E[a_g(t) a_g(t + tau)] = 2 pi S0 delta(tau) (as in `spillover`).
        Exact for the N-mode model, cross-modal terms included: Lyapunov
        equation of the dense core, batched Sylvester equations between it
        and the 2x2 blocks, and closed-form 2x2 solutions between blocks.

        Parameters
        ----------
        outputs : str or sequence of str, optional
            Output names or prefixes (default `outputs`).
        S0 : float
            Two-sided PSD of a_g (m^2/s^3), required (keyword); the paper's
            Example 1 uses ``modalctl.paper.PAPER_S0`` = 0.0159.

        Returns
        -------
        (n_outputs, n_outputs) ndarray
            Covariance (products of the outputs' SI units), rows in the order
            of ``resolve_outputs(outputs)``.

        Raises
        ------
        ValueError
            If S0 is not positive or the loop is not asymptotically stable.

        Notes
        -----
        With truncated modes the feed-through terms (static correction,
        truncated share of the absolute acceleration) are left out: white
        noise would give them infinite variance.
        """
        S0 = _positive(S0, "S0")
        labels = self.resolve_outputs(outputs)
        return self._covariance(labels, 2 * np.pi * S0)

    def rms(self, outputs: str | Sequence[str] | None = None, *,
            S0: float) -> np.ndarray:
        """Stationary RMS values (SI units) under white noise of two-sided PSD S0.

        See `covariance`.
        """
        return np.sqrt(np.maximum(np.diag(self.covariance(outputs, S0=S0)), 0.0))

    def h2_norm(self, outputs: str | Sequence[str] | None = None) -> float:
        """H2 norm from ``ag`` to the outputs (jointly: root sum of squares).

        ||G||_2^2 = trace(C X C^T) with A X + X A^T + B B^T = 0, as
        `control.norm(sys, 2)`; computed from the modal closed forms, summed
        over groups of 256 outputs (each group's covariance is k x k). With
        truncated modes the feed-through terms are left out (see
        `covariance`).

        Returns
        -------
        float
            ||G||_2 (output unit per m/s^2, times s^-1/2); inf when the loop
            is not asymptotically stable (as `control.norm`).
        """
        labels = self.resolve_outputs(outputs)
        if self.unstable_pole() is not None:
            return math.inf
        chunk = config.get("modal_output_chunk")    # read at call time
        if len(labels) <= chunk:
            return self._h2(labels)
        total = 0.0
        for lo in range(0, len(labels), chunk):
            total += self._h2(labels[lo:lo + chunk]) ** 2
        return math.sqrt(total)

    def _h2(self, labels: tuple) -> float:
        return float(np.sqrt(max(np.trace(self._covariance(labels, 1.0)), 0.0)))

    def _covariance(self, labels: tuple, intensity: float) -> np.ndarray:
        p = self._parts
        self._check_stable()
        C_core, Cdq, Cdv, _ = self._split_rows(labels)
        A_core, b_core = p["A_core"], p["b_core"]
        nc2 = A_core.shape[0]
        Yd, beta = self._decoupling
        nd = beta.shape[0]
        drv = p["drv"]
        a_d, c_d = p["a"][drv], p["c"][drv]
        Ct = C_core + Cdq @ Yd[:, 0, :] + Cdv @ Yd[:, 1, :] if nd and nc2 else C_core
        cov = _decoupled_covariance(A_core, b_core, Ct, a_d, c_d, beta, Cdq, Cdv,
                                    intensity)
        return 0.5 * (cov + cov.T)

    def _check_stable(self) -> None:
        p = self._parts
        drv = p["drv"]
        bad_core = p["core_poles"].real >= 0
        bad = np.flatnonzero((p["a"][drv] <= 0) | (p["c"][drv] <= 0))
        if np.any(bad_core) or bad.size:
            where = (f"mode {int(drv[bad[0]])} (omega^2 = {p['a'][drv][bad[0]]:.4g}, "
                     f"2 xi omega = {p['c'][drv][bad[0]]:.4g})" if bad.size else
                     f"pole {p['core_poles'][bad_core][0]:.4g} rad/s")
            raise ValueError(f"the closed loop is not asymptotically stable "
                             f"({where}): no stationary covariance or H2 norm "
                             f"exists")

    # ------------------------------------------------------------------
    # conversion
    # ------------------------------------------------------------------
    def to_statespace(self, outputs: str | Sequence[str] | None = None
                      ) -> ct.StateSpace:
        """The N-mode evaluation model as a `control.StateSpace`.

        States ``q[k]``, ``dq[k]`` (modal coordinates of the evaluation
        modes), input ``ag``, the chosen outputs with their feed-through
        terms. With all modes kept it is a similarity transform of
        ``closed_loop(method="direct")``: same poles and responses to
        round-off.

        Raises
        ------
        ValueError
            If N exceeds 2500 modes (the dense 2N x 2N matrix is not sensible).
        """
        N = self.n_modes
        if N > config.get("statespace_mode_limit"):
            raise ValueError(f"a StateSpace of {N} modes would have {2 * N} "
                             f"dense states; at most {config.get('statespace_mode_limit')} modes")
        p = self._parts
        labels = self.resolve_outputs(outputs)
        Cq, Cv, dg = self._rows(labels)
        A, b = modal_loop_matrices(p)         # the one assembly (modal_assembly)
        return ct.ss(A, b[:, None], np.hstack([Cq, Cv]), dg[:, None], inputs=["ag"],
                     outputs=list(labels),
                     states=signal_names("q", N) + signal_names("dq", N),
                     name=system_name(self.name or "modal closed loop"))

    def __repr__(self) -> str:
        st, N = self.structure, self.n_modes
        kind = self.controller.kind if self.controller is not None else "uncontrolled"
        modes = (f"{N} of {st.n} modes" + (", truncated" if self.truncated else "")
                 + (" with static correction" if self.truncated and
                    self.static_correction else ""))
        ctrl = (f", {self.controller.n_controlled} controlled modes"
                if self.controller is not None else "")
        return (f"ModalClosedLoop({kind}, n={st.n} DOFs, m={st.m} actuators, "
                f"{modes}{ctrl}, {self.coupling} coupling, dense core "
                f"{2 * len(self.core)} states, outputs {_summary(self.outputs)})")


class _KernelCache:
    """A small thread-safe LRU map from an exact time step to its kernels."""

    def __init__(self, size: int | None = None):
        self._size = size
        self._entries: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, dt: float, compute):
        """compute(dt), cached under the exact float `dt` (read-only arrays)."""
        key = float(dt)
        with self._lock:
            hit = self._entries.get(key)
            if hit is not None:
                self._entries.move_to_end(key)
                return hit
            value = compute(key)
            for arrays in value.values():
                for arr in arrays:
                    arr.flags.writeable = False
            self._entries[key] = value
            size = KERNEL_CACHE_SIZE if self._size is None else self._size
            while len(self._entries) > max(size, 0):
                self._entries.popitem(last=False)
            return value

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def __getstate__(self):            # a lock cannot be pickled: start empty
        return {"_size": self._size}

    def __setstate__(self, state):
        self.__init__(state["_size"])


# ----------------------------------------------------------------------
# construction
# ----------------------------------------------------------------------
def modal_closed_loop(structure: Structure, controller: ModalController | None = None,
                      *, n_modes: int | None = None,
                      outputs: str | Sequence[str] | None = None,
                      static_correction: bool = True,
                      name: str | None = None) -> ModalClosedLoop:
    """The closed loop of a structure and a modal controller, in modal form.

    Same as ``closed_loop(structure, controller, method="modal", ...)``.

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (dense or scipy.sparse M, K).
    controller : ModalController, optional
        From `imsc` or `mimsc`, designed on this structure or another one of
        the same size; None for the uncontrolled structure.
    n_modes : int, optional
        Number N of evaluation modes, default `default_modes`: all n up to
        200 DOFs, when the controller's modal model holds all n, or up to
        2000 DOFs when the eigensolver is dense anyway; else 200 (at least
        one more than the highest controlled mode). Choose N well above the
        controlled modes and the excitation band.
    outputs : str or sequence of str, optional
        Default outputs (see `ModalClosedLoop.outputs`).
    static_correction : bool, optional
        Add the quasi-static response of the truncated modes to ``z`` and
        ``drift`` (default True; no effect with all modes kept).
    name : str, optional

    Returns
    -------
    ModalClosedLoop

    Raises
    ------
    TypeError
        For arguments of the wrong types.
    ValueError
        If the controller does not fit the structure, `n_modes` is not in
        1..n or does not include every controlled mode, or the static
        correction is asked for with a singular K.

    See Also
    --------
    closed_loop : chooses this route or a dense one.
    ModalClosedLoop : the result.
    h2_norm

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.shear_building(3.456e5, 3.405e8, n=5000,
    ...                             damping=modalctl.modal_damping(0.02))
    >>> c = modalctl.mimsc(b, 3, 1e5, 1e5, 0.1)
    >>> cl = modalctl.closed_loop(b, c, method="modal", n_modes=100)
    >>> cl.truncated, cl.coupling, cl.outputs[:2]
    (True, 'triangular', ('z[4999]', 'v[4999]'))
    """
    check_loop_arguments(structure, controller, name)
    if not isinstance(static_correction, (bool, np.bool_)):
        raise TypeError(f"static_correction must be True or False, got "
                        f"{static_correction!r}")
    check_controller_fits(structure, controller)
    n, m = structure.n, structure.m
    top = max(controller.modes) + 1 if controller is not None else 1
    if n_modes is None:
        N = default_modes(structure, controller)
    else:
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
            raise TypeError(f"n_modes must be an integer, got {n_modes!r}")
        N = int(n_modes)
        if not 1 <= N <= n:
            raise ValueError(f"n_modes must be in 1..{n} (the number of DOFs), "
                             f"got {N}")
        if N < top:
            raise ValueError(f"n_modes = {N} leaves out controlled mode "
                             f"{top - 1}: the evaluation model needs at least "
                             f"{top} modes")
    if outputs is None:
        labels = tuple(output_names(n, m)) if n <= config.get("all_modes_limit") else \
            (f"z[{n - 1}]", f"v[{n - 1}]", f"a[{n - 1}]", "drift[0]", "u[0]")
    else:
        labels = _resolve_outputs(outputs, n, m)
    mm = _evaluation_modes(structure, controller, N)
    label = name or (f"{controller.kind} closed loop" if controller is not None
                     else "uncontrolled")
    parts, coupling, core, resid = _assemble(structure, controller, mm)
    truncated = N < n
    if truncated and static_correction:
        parts.update(_static_correction(structure, controller, mm))
    loop = ModalClosedLoop(structure, controller, mm, labels, truncated,
                           bool(static_correction) and truncated, coupling, core,
                           resid, label, parts)
    _warn_if_unstable(loop, structure, controller)      # the stability policy
    return loop


def default_modes(structure: Structure, controller: ModalController | None) -> int:
    """Default number N of evaluation modes, chosen by what they cost.

    All n modes (the model is then exact) up to ``default_modes`` DOFs, when
    the controller's modal model of this structure already holds them all,
    or, up to ``all_modes_limit`` DOFs, when the eigensolver would solve the dense
    problem for ``default_modes`` modes anyway; else ``default_modes`` (never
    fewer than the highest controlled mode plus one) with the static
    correction. (Both are keys of `modalctl.config`, read at each call:
    defaults 200 modes and 2000 DOFs.)
    """
    n, n_default = structure.n, config.get("default_modes")
    if n <= n_default:
        return n
    if controller is not None:
        mm = controller.modal_model
        if mm.structure is structure and mm.n_modes == n:
            return n
    sparse = structure.is_sparse
    # The rule of _eigen.eigh_generalized(method="auto") for n_default modes.
    if n <= config.get("all_modes_limit") and (
            not sparse or n <= config.get("dense_eigen_limit") and n_default > n // 4):
        return n
    top = max(controller.modes) + 1 if controller is not None else 1
    return min(n, max(n_default, top))


def _assemble(structure: Structure, controller, mm: ModalModel):
    """The modal closed loop split into a dense core and 2x2 blocks.

    One assembly with spillover and `to_statespace`: see `modal_assembly`.
    """
    terms = modal_loop_terms(structure, controller, mm)
    parts, core = split_core(terms, stacklevel=3)
    return parts, terms["coupling"], core, terms["residual"]


def _static_correction(structure: Structure, controller, mm: ModalModel) -> dict:
    """RU = Kres D P (n x R) and SG = -Kres M r (n), Kres = K^-1 - Phi K*^-1 Phi^T."""
    cols = [np.asarray(structure.M @ structure.r, dtype=float)[:, None]]
    if controller is not None:
        cols.insert(0, np.asarray(structure.D @ np.asarray(controller.P)))
    X = np.hstack(cols)
    KiX = _stiffness_solve(structure.K, X)
    res = KiX - mm.Phi @ ((mm.Phi.T @ X) / mm.k_star[:, None])
    out = {"SG": -res[:, -1].copy()}
    if controller is not None:
        out["RU"] = res[:, :-1].copy()
    return out


def _stiffness_solve(K, X: np.ndarray) -> np.ndarray:
    """K^-1 X without forming K^-1 (flexibility of a chain, sparse LU or Cholesky)."""
    if sps.issparse(K):
        k = _chain_from_sparse(K)
        if k is not None:
            # K = L^T diag(k) L: story shears are reverse cumulative sums of
            # the forces, drifts shear / k, displacements their running sum.
            shear = np.cumsum(X[::-1], axis=0)[::-1]
            return np.cumsum(shear / k[:, None], axis=0)
        # splu raises on an exactly singular K; a K singular to round-off
        # (a rigid-body mode) shows as a pivot at the level of round-off.
        message = ("the static correction needs a non-singular K (the structure "
                   "has a rigid-body mode): pass static_correction=False")
        try:
            lu = spla.splu(sps.csc_matrix(K))
        except RuntimeError:
            raise ValueError(message) from None
        piv = np.abs(lu.U.diagonal())
        if not (np.all(np.isfinite(piv))
                and piv.min() > np.finfo(float).eps * K.shape[0] * piv.max()):
            raise ValueError(message)
        out = lu.solve(np.asarray(X, dtype=float))
        if not np.all(np.isfinite(out)):
            raise ValueError(message)
        return out
    try:
        return sla.cho_solve(sla.cho_factor(np.asarray(K)), X)
    except np.linalg.LinAlgError:
        raise ValueError("the static correction needs a positive definite K "
                         "(the structure has a rigid-body mode): pass "
                         "static_correction=False") from None


def _chain_from_sparse(K):
    """Story stiffnesses of a shear-building chain K, else None."""
    from ..model.eigensolvers import _chain_stiffnesses
    Kc = K.tocsr()
    coo = Kc.tocoo()
    if coo.nnz and np.max(np.abs(coo.row - coo.col)) > 1:
        return None
    return _chain_stiffnesses(np.asarray(Kc.diagonal(), dtype=float),
                              np.asarray(Kc.diagonal(1), dtype=float))


# ----------------------------------------------------------------------
# argument helpers
# ----------------------------------------------------------------------
def _resolve_outputs(outputs, n: int, m: int) -> tuple:
    if isinstance(outputs, (bytes, bytearray)):
        raise TypeError(f"outputs must be a name, a prefix or a sequence of "
                        f"them (str), got {outputs!r}")
    if isinstance(outputs, str):
        outputs = [outputs]
    items = nonempty_list(outputs, f"outputs must be a name, a prefix or a sequence of "
                                   f"them, got {outputs!r}",
                          "outputs must name at least one output")
    labels = []
    for item in items:
        if not isinstance(item, str):
            raise TypeError(f"outputs must be strings such as 'z[3]' or 'drift', "
                            f"got {item!r}")
        mt = parse_output(item.strip())
        if mt is None:
            raise ValueError(f"unknown output {item!r}: use z[i], v[i], a[i], "
                             f"drift[i] (i < {n}) or u[j] (j < {m}), or a prefix")
        kind, index = mt
        size = m if kind == "u" else n
        if index is None:
            labels.extend(signal_names(kind, size))
        else:
            if int(index) >= size:
                raise ValueError(f"output {item!r} is out of range: {kind} has "
                                 f"indices 0..{size - 1}")
            labels.append(f"{kind}[{int(index)}]")
    return tuple(labels)


_KINDS = {"U": "strings", "S": "bytes", "c": "complex numbers", "b": "booleans",
          "O": "objects", "M": "dates", "m": "time deltas", "V": "records"}


def _real_array(value, name: str, what: str) -> np.ndarray:
    """value as a float array, or a TypeError/ValueError naming the argument.

    Strings, complex numbers, booleans and objects are refused before numpy
    would (with an error about some string it cannot convert).
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):     # ragged nested sequences
        raise ValueError(f"{name} must be {what}, got a ragged sequence") from None
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be {what}, got "
                        f"{_KINDS.get(arr.dtype.kind, str(arr.dtype))}"
                        + (f" ({value!r})" if arr.ndim == 0 else ""))
    return arr.astype(float, copy=False)


def _check_time(t, ag):
    t = _real_array(t, "t", "a 1-D array of real times (s)")
    ag = _real_array(ag, "ag", "a 1-D array of real ground accelerations (m/s^2), "
                     "one per time in t")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least two times (s), got "
                         f"shape {t.shape}")
    if ag.shape != t.shape:
        raise ValueError(f"ag must have one value per time: shape {t.shape}, got "
                         f"{ag.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(ag))):
        raise ValueError("t and ag must be finite")
    steps = np.diff(t)
    dt = float(steps.mean())
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-9 * max(abs(dt), abs(t).max()):
        raise ValueError("t must be increasing and equally spaced (the exact "
                         "discretisation holds a_g linear between samples)")
    return t, ag, dt


def _positive(value, name: str) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a positive number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x


def _summary(labels) -> str:
    labels = list(labels)
    return ", ".join(labels) if len(labels) <= 6 else \
        f"{', '.join(labels[:3])}, ... ({len(labels)} outputs)"




# ----------------------------------------------------------------------
# H2 norm of a StateSpace or a ModalClosedLoop
# ----------------------------------------------------------------------
def h2_norm(system: Any, outputs: str | Sequence[str] | None = None) -> float:
    """H2 norm of any closed loop or python-control system, to `outputs`.

    ``as_closed_loop(system).h2_norm(outputs)``: the one H2 norm of the
    package. A StateSpace (continuous or discrete time) goes through
    `control.norm`, recomputed from the Gramian where python-control's
    scipy route returns a spurious inf (a stable system of about 100 states
    and more, whose Gramian round-off leaves slightly negative eigenvalues);
    a `ModalClosedLoop` uses its closed forms (see `ModalClosedLoop.h2_norm`).

    Parameters
    ----------
    system : ClosedLoop, control.StateSpace or control.TransferFunction
    outputs : str or sequence of str, optional
        Output names or bare prefixes (``"drift"``). Default all outputs
        (a ModalClosedLoop's default `outputs`).

    Returns
    -------
    float
        ||G||_2 (output unit per input unit, times s^-1/2); inf for a
        system that is not asymptotically stable or, in continuous time,
        one with feed-through D != 0.

    Raises
    ------
    TypeError
        If `system` is not a system (see `as_closed_loop`).
    ValueError
        For an unknown output name.

    See Also
    --------
    h2_norm_checked, h2_table, as_closed_loop

    Examples
    --------
    >>> import control as ct, modalctl
    >>> round(modalctl.h2_norm(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0)), 6)
    0.707107
    """
    return as_closed_loop(system, name="system").h2_norm(outputs)
