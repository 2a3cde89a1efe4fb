r"""The modal route of a loop with an estimator (output feedback).

`closed_loop(structure, controller, estimator=kf, method="modal")` holds
the structure in the modal coordinates q of N evaluation modes and the
Kalman filter's states x_hat beside them (a modal filter has none: the
controller's force is then v = G F y, read from the sensors directly):

.. math::

    q'' + (\mathrm{diag}(c) + C_d) q' + \mathrm{diag}(a) q
        = -\Gamma a_g - W G_x \hat x,
    \qquad
    \dot{\hat x} = A_e \hat x + L_k (y_q q + y_v q' + y_x \hat x + d_y a_g + n),

with W = M*^-1 Phi^T D P (N x R, the modal force per unit modal control
force), v = G_x x_hat the R modal control forces the controller computes
from its estimate (u = -P v), A_e the compensator's state matrix
(`output_feedback`), L_k the Kalman gain and y = y_q q + y_v q' + y_x
x_hat + d_y a_g + n the sensors (the accelerometers' u feed-through enters
through y_x, the truncated modes' share of the ground motion through d_y).

(With a modal filter F, v = G F y directly: no x_hat, and y feeds the
modal force through the gains.) An uncontrolled mode i is coupled to the
estimator in two ways: the control spillover W_i (u drives it) and the
observation (its contribution to y drives x_hat, or v for a modal filter).
Every mode with both joins a dense core with the estimator states; the
others are 2x2 blocks:

- *upstream* modes (observed, not driven: every uncontrolled mode of an
  MIMSC design with D = I and classical damping, whose control spillover
  vanishes) feed the core and are fed by a_g alone: with w = x_core -
  sum_i Y_i x_i, A_core Y_i - Y_i A_i = -F_i (F_i the observation
  coupling), the core w is independent of them;
- *downstream* modes (driven, not observed: a sensor at a node) are fed
  by the core, as the uncontrolled modes of `ModalClosedLoop`: w_i = x_i -
  Z_i x_core, A_i Z_i - Z_i A_core = -E_i;
- modes coupled to neither are independent blocks.

Both kinds at once would leave a chain upstream -> core -> downstream;
the smaller of the two groups then joins the core. So do modes coupled to
others by non-classical damping and modes with a pole within
``separation_rtol`` of a core pole (their Sylvester equation would be
ill-conditioned). A coupling is zero when it is at most ``coupling_rtol``
(config, default 1e-8, the accuracy of the orthogonality of computed mode
shapes: the tridiagonal solver of a 20,000-DOF chain leaves spillovers of
1e-11) relative to the largest of its kind over the evaluation modes; the
dropped terms change results by about that relative amount.

*Cost.* The core is dense: its eigenvalues, Lyapunov equations and
discretisation cost O((2 nc + 2k)^3) for nc core modes and k estimated
modes. MIMSC with D = I keeps nc = R; an IMSC design read by
accelerometers couples nearly every mode both ways (nc ~ N: as dense as the
StateSpace route, with no benefit). Each of the other modes costs O(nc + k)
per time step and frequency.

After the decoupling, time histories are one exact first-order-hold
recursion of the core and one of the blocks, every input at once (the
kernels of `ModalClosedLoop`); covariances and H2 norms add over the
independent inputs (`kernels.decoupled_covariance`); frequency responses
are the core's resolvent plus closed-form 2x2 ones.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any, Sequence

import control as ct
import numpy as np

from .._core import config
from .._core.exceptions import DampingCouplingWarning, StabilityWarning
from .._core.signals import signal_names, split_signal, system_name
from .._core.validation import nonempty_list
from .arguments import check_controller_fits, check_loop_arguments
from .compensator import compensator_matrices
from .estimators import KalmanFilter, check_estimator, estimator_labels
from .interface import expand_names
from .kernels import (CompanionStep, DenseStep, companion_roots, companion_sylvester,
                      core_frequency, decoupled_covariance, foh, foh_companion,
                      propagate)
from .modal_assembly import damping_coupling_matrix, evaluation_modes
from .modal_closed_loop import (ModalClosedLoop, _check_time, _positive, _real_array,
                                _resolve_outputs, _static_correction, _summary,
                                default_modes)
from .plant import output_names
from .sensors import check_sensors

__all__ = ["ModalEstimatorLoop", "modal_estimator_loop", "couplings"]


@dataclass(frozen=True, eq=False)
class ModalEstimatorLoop(ModalClosedLoop):
    """A structure with a modal controller and its estimator, in modal form.

    What ``closed_loop(structure, controller, estimator=kf,
    method="modal")`` returns (see the module docstring for the
    decoupling). It is a `ModalClosedLoop` with the estimator's states and
    the sensor-noise inputs added: inputs ``ag`` (m/s^2) and ``noise[k]``
    (the sensors' units), outputs as `ModalClosedLoop`'s plus ``y[k]``
    (sensor k's measurement, noise included), states ``q[j]``, ``dq[j]``
    of the N evaluation modes then the estimator's ``qhat[j]``,
    ``dqhat[j]``.

    Attributes
    ----------
    structure, controller, modal_model, outputs, truncated, static_correction, name
        As for `ModalClosedLoop`.
    estimator : KalmanFilter or ModalFilter
    inputs : tuple of str
        The inputs the loop presents (all by default; `select` restricts
        them, e.g. to ``"ag"`` for the frequency tables).
    coupling : str
        ``"triangular"`` when the 2x2 blocks are coupled to the core one
        way (`block_coupling` says which), ``"none"`` when they are not
        coupled at all, ``"full"`` when every mode is in the core.
    block_coupling : str
        ``"upstream"`` (the blocks feed the estimator only), ``"downstream"``
        (the core drives them) or ``"none"``.
    core : tuple of int
        Evaluation modes in the dense core with the estimator states.
    selection_residual : float
        0 (the controller reads the sensors, not a modal filter of the
        state).

    Notes
    -----
    Truncated modes (N < n) add their quasi-static response to ``z`` and
    ``drift`` outputs and sensors, and their share of the ground motion
    to the absolute accelerations (``a`` and accelerometers), as in
    `ModalClosedLoop`; the accelerometers' feed-through of u is that of
    the kept modes. `covariance`, `rms` and `h2_norm` leave out the
    ground-motion feed-through (white noise would give it infinite
    variance); an output with a feed-through from a selected noise input
    (``y[k]``; with a modal filter also ``u[j]`` and ``a[i]``) has an
    infinite H2 norm, and its `covariance` leaves that feed-through out
    (for ``y[k]``: the variance of the noise-free channel).
    """

    estimator: Any = None
    inputs: tuple = ("ag",)
    block_coupling: str = "none"

    # ------------------------------------------------------------------
    # signals
    # ------------------------------------------------------------------
    @property
    def sensors(self):
        """The estimator's `Sensors` (``y[k]`` measures ``channels[k]``)."""
        return self.estimator.sensors

    @property
    def all_inputs(self) -> tuple:
        """``ag`` and every ``noise[k]``, whatever `inputs` selects."""
        return ("ag",) + tuple(self.estimator.sensors.noise_labels)

    @property
    def ninputs(self) -> int:
        """Number of inputs presented (`inputs`)."""
        return len(self.inputs)

    @property
    def input_labels(self) -> list:
        """The presented inputs, ``ag`` then ``noise[k]``."""
        return list(self.inputs)

    @property
    def nstates(self) -> int:
        """2N + 2k: the evaluation modes and the estimator states."""
        return 2 * self.n_modes + self.estimator.n_states

    @property
    def state_labels(self) -> list:
        """``q[j]``, ``dq[j]`` of the evaluation modes, then the estimator's."""
        N = self.n_modes
        return signal_names("q", N) + signal_names("dq", N) + \
            estimator_labels(self.estimator)

    def resolve_outputs(self, outputs: str | Sequence[str] | None = None) -> tuple:
        """Output names from names or prefixes, ``y[k]`` and ``"y"`` included.

        Raises
        ------
        TypeError
            If `outputs` is not a string or a sequence of strings.
        ValueError
            For an unknown name or an index out of range.
        """
        if outputs is None:
            return self.outputs
        return _resolve_with_sensors(outputs, self.structure.n, self.structure.m,
                                     self.estimator.sensors.p)

    def select(self, outputs: str | Sequence[str],
               inputs: str | Sequence[str] | None = None) -> "ModalEstimatorLoop":
        """The same loop from `inputs` (default the present ones) to `outputs`.

        Nothing is recomputed: ``loop.select(outputs, "ag")`` is the loop
        from the ground acceleration alone, which the frequency tables
        (Bode, H2, pole-zero) take.
        """
        ins = self.inputs if inputs is None else \
            tuple(dict.fromkeys(expand_names(inputs, list(self.inputs), "inputs")))
        return replace(self, outputs=tuple(self.resolve_outputs(outputs)),
                       inputs=tuple(s for s in self.all_inputs if s in ins))

    def _input_columns(self) -> list:
        return [self.all_inputs.index(s) for s in self.inputs]

    # ------------------------------------------------------------------
    # output rows
    # ------------------------------------------------------------------
    def _loop_rows(self, labels: Sequence[str]):
        """(Cq, Cv, Cx, dg, dn): y = Cq q + Cv q' + Cx x_hat + dg a_g + dn n."""
        p = self._parts
        sens = self.estimator.sensors
        labels = list(labels)
        phys = [sens.channels[int(s[2:-1])] if s.startswith("y[") else s for s in labels]
        Cq, Cv, Cu, dg = self._plant_rows(phys)
        dn = np.zeros((len(labels), sens.p))
        for row, s in enumerate(labels):
            if s.startswith("y["):
                dn[row, int(s[2:-1])] = 1.0
        # v = Vq q + Vv q' + Vx x_hat + Vg a_g + Vn n, the controller's force
        return (Cq - Cu @ p["Vq"], Cv - Cu @ p["Vv"], -Cu @ p["Vx"], dg - Cu @ p["Vg"],
                dn - Cu @ p["Vn"])

    def _decoupled_rows(self, labels: Sequence[str]):
        """Rows on the (decoupled) core, on the blocks' q and q', dg and dn."""
        p = self._parts
        Cq, Cv, Cx, dg, dn = self._loop_rows(labels)
        core, drv = p["core_idx"], p["drv"]
        C_core = np.hstack([Cq[:, core], Cv[:, core], Cx])
        Cbq, Cbv = Cq[:, drv], Cv[:, drv]
        dec = self._decoupling
        if dec["kind"] == "upstream":
            # x_core = w + sum_i Y_i x_i: the blocks read through the core.
            Cbq = Cbq + C_core @ dec["Y"][:, :, 0].T
            Cbv = Cbv + C_core @ dec["Y"][:, :, 1].T
        elif dec["kind"] == "downstream":
            # x_i = w_i + Z_i x_core: the core reads through the blocks.
            C_core = C_core + Cbq @ dec["Z"][:, 0, :] + Cbv @ dec["Z"][:, 1, :]
        return C_core, Cbq, Cbv, dg, dn

    # ------------------------------------------------------------------
    # decoupling
    # ------------------------------------------------------------------
    @cached_property
    def _decoupling(self) -> dict:
        """The core's input matrix and the blocks' input vectors once decoupled.

        ``B`` (2nc + 2k, 1 + p) drives the (transformed) core, ``beta``
        (nd, 2, 1 + p) the blocks; ``Y`` (upstream) or ``Z`` (downstream)
        is the transformation.
        """
        p = self._parts
        drv = p["drv"]
        nd = drv.size
        A_core, B_core = p["A_core"], p["B_core"]
        nin = B_core.shape[1]
        beta = np.zeros((nd, 2, nin))
        Wd = p["W"][drv]
        beta[:, 1, 0] = -p["gamma"][drv] - Wd @ p["Vg"]
        beta[:, 1, 1:] = -Wd @ p["Vn"]
        kind = p["block_coupling"] if nd else "none"
        out = {"kind": kind, "B": B_core, "beta": beta}
        a, c = p["a"][drv], p["c"][drv]
        if kind == "upstream":
            F = p["F"]                                     # (nd, 2nct, 2)
            # A_core Y - Y A_i = -F. With A_i^T = S A_i S^-1, S = diag(-a, 1),
            # X = S^-1 Y^T solves A_i X + X (-A_core^T) = S^-1 F^T.
            R = np.empty((nd, 2, A_core.shape[0]))
            R[:, 0, :] = -F[:, :, 0] / a[:, None]
            R[:, 1, :] = F[:, :, 1]
            X = companion_sylvester(a, c, -A_core.T, R)
            Y = np.empty((nd, A_core.shape[0], 2))
            Y[:, :, 0] = -a[:, None] * X[:, 0, :]
            Y[:, :, 1] = X[:, 1, :]
            out["Y"] = Y
            # w' = A_core w + (B_core - sum_i Y_i b_i) u
            out["B"] = B_core - np.einsum("ick,ikj->cj", Y, beta)
        elif kind == "downstream":
            E = np.zeros((nd, 2, A_core.shape[0]))
            E[:, 1, :] = p["E"]
            Z = companion_sylvester(a, c, -A_core, -E)
            out["Z"] = Z
            out["beta"] = beta - Z @ B_core
        return out

    # ------------------------------------------------------------------
    # time histories
    # ------------------------------------------------------------------
    def forced_response(self, t: Any, ag: Any,
                        outputs: str | Sequence[str] | None = None, *,
                        noise: Any = None) -> tuple:
        """Response from rest to a ground acceleration and sensor noise.

        Exact discretisation with the inputs linear between samples
        (first-order hold, as `control.forced_response`).

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        ag : (nt,) array_like
            Ground acceleration (m/s^2).
        outputs : str or sequence of str, optional
            Output names or prefixes (default `outputs`).
        noise : (p, nt) array_like, optional
            Sensor noise samples (the sensors' units), e.g.
            ``loop.sensors.noise_samples(nt, dt, seed)``; default none.

        Returns
        -------
        Y : (n_outputs, nt) ndarray
        labels : tuple of str

        Raises
        ------
        ValueError
            If `t` is not increasing and equally spaced, or `ag` or
            `noise` do not match it.
        """
        t, ag, dt = _check_time(t, ag)
        p_s = self.estimator.sensors.p
        U = np.zeros((1 + p_s, t.size))
        U[0] = ag
        if noise is not None:
            nz = _real_array(noise, "noise", "a (p, nt) array of sensor noise samples")
            if nz.shape != (p_s, t.size) or not np.all(np.isfinite(nz)):
                raise ValueError(f"noise must be finite, of shape ({p_s}, {t.size}) "
                                 f"(one row per sensor), got {nz.shape}")
            U[1:] = nz
        labels = self.resolve_outputs(outputs)
        return self._forced(U, dt, labels), labels

    def _forced(self, U: np.ndarray, dt: float, labels: tuple) -> np.ndarray:
        C_core, Cbq, Cbv, dg, dn = self._decoupled_rows(labels)
        Y = np.outer(dg, U[0]) + dn @ U[1:]
        steps = self._steps(dt)
        dec = self._decoupling
        live = np.any(U, axis=1)
        # all inputs at once: they share the Markov rows and block recursion
        core = live & np.any(dec["B"], axis=0)
        if "core" in steps and np.any(core):
            Ad, B0, B1 = steps["core"]
            Y += propagate(DenseStep(Ad), B0[:, core], B1[:, core], C_core, U[core])
        if "blocks" in steps:
            Phi_d, G0, G1, cols = steps["blocks"]
            on = live[cols]
            if np.any(on):
                # G (ni, nd, 2) -> columns [q-parts, v-parts] of each input
                B0 = G0[on].transpose(0, 2, 1).reshape(int(on.sum()), -1).T
                B1 = G1[on].transpose(0, 2, 1).reshape(int(on.sum()), -1).T
                Y += propagate(CompanionStep(Phi_d), B0, B1, np.hstack([Cbq, Cbv]),
                               U[cols[on]])
        return Y

    def _discretise(self, dt: float) -> dict:
        p = self._parts
        dec = self._decoupling
        out = {}
        if p["A_core"].shape[0]:
            out["core"] = foh(p["A_core"], dec["B"], dt)
        drv = p["drv"]
        cols = np.flatnonzero(np.any(dec["beta"], axis=(0, 1))) if drv.size else []
        if len(cols):
            parts = [foh_companion(p["a"][drv], p["c"][drv], dec["beta"][:, :, j], dt)
                     for j in cols]
            out["blocks"] = (parts[0][0], np.stack([g[1] for g in parts]),
                             np.stack([g[2] for g in parts]), np.asarray(cols))
        return out

    def time_response(self, t: Any, inputs: Any,
                      outputs: str | Sequence[str] | None = None
                      ) -> ct.TimeResponseData:
        """`forced_response` as a `control.TimeResponseData` (unsqueezed).

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        inputs : (n_inputs, nt) array_like
            One row per input of `input_labels` (``ag``, ``noise[k]``); (nt,)
            when the loop has the single input ``ag``.
        outputs : str or sequence of str, optional

        Returns
        -------
        control.TimeResponseData
        """
        t, u, full, dt = self._time_inputs(t, inputs)
        labels = self.resolve_outputs(outputs)
        Y = self._forced(full, dt, labels)
        return ct.TimeResponseData(t, Y, inputs=u, output_labels=list(labels),
                                   input_labels=self.input_labels,
                                   sysname=self.name, squeeze=False)

    def _time_inputs(self, t: Any, inputs: Any) -> tuple:
        """(t, u, full, dt) of `time_response`: the checked times and inputs,
        and the inputs on every input of `all_inputs` (the others zero)."""
        t = _real_array(t, "t", "a 1-D array of real times (s)")
        u = _real_array(inputs, "inputs", "an (n_inputs, nt) array of input samples")
        u = u.reshape(1, -1) if u.ndim == 1 else u
        if u.shape != (self.ninputs, t.size):
            raise ValueError(f"inputs must have shape ({self.ninputs}, {t.size}): one "
                             f"row per input {self.input_labels}, got {u.shape}")
        full = np.zeros((len(self.all_inputs), t.size))
        full[self._input_columns()] = u
        t, ag, dt = _check_time(t, full[0])
        if not np.all(np.isfinite(full)):
            raise ValueError("inputs must be finite")
        return t, u, full, dt

    def batch_response(self, t: Any, inputs: Any,
                       outputs: str | Sequence[str] | None = None):
        """Responses to a batch of inputs (see `batch_time_response`).

        `time_response` advanced for all runs at once
        (`modalctl.loop.batched.estimator_batch`): inputs (runs, ninputs,
        nt) in `input_labels` order; returns a `BatchResponse`.
        """
        from .batched import estimator_batch, fallback_batch
        if type(self).time_response is not ModalEstimatorLoop.time_response \
                or type(self)._forced is not ModalEstimatorLoop._forced:
            return fallback_batch(self, t, inputs, outputs)
        return estimator_batch(self, t, inputs, outputs)

    # ------------------------------------------------------------------
    # frequency responses
    # ------------------------------------------------------------------
    def frequency_response(self, omega: Any,
                           outputs: str | Sequence[str] | None = None
                           ) -> ct.FrequencyResponseData:
        """Frequency response from the presented inputs (decoupled form).

        Parameters
        ----------
        omega : array_like
            Positive circular frequencies (rad/s).
        outputs : str or sequence of str, optional

        Returns
        -------
        FrequencyResponseData
            ``.complex`` of shape (n_outputs, n_inputs, n_freq).
        """
        w = np.atleast_1d(_real_array(omega, "omega", "an array of real frequencies "
                                      "(rad/s)"))
        if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError("omega must be a non-empty 1-D array of positive, "
                             "finite frequencies (rad/s)")
        labels = self.resolve_outputs(outputs)
        H = self._frequency(w, labels)
        return ct.frd(H, w, inputs=self.input_labels, outputs=list(labels),
                      name=system_name(self.name or "modal closed loop"))

    def _frequency(self, w: np.ndarray, labels: tuple) -> np.ndarray:
        p = self._parts
        C_core, Cbq, Cbv, dg, dn = self._decoupled_rows(labels)
        dec = self._decoupling
        s = 1j * w
        cols = self._input_columns()
        H = np.zeros((len(labels), len(cols), w.size), dtype=complex)
        drv = p["drv"]
        if drv.size:
            a, c = p["a"][drv], p["c"][drv]
            h = 1.0 / (a[None, :] - (w * w)[:, None] + 1j * w[:, None] * c[None, :])
        for col, j in enumerate(cols):
            D = dg if j == 0 else dn[:, j - 1]
            Hj = np.broadcast_to(D.astype(complex), (w.size, D.size)).copy()
            b = dec["B"][:, j]
            if b.size and np.any(b):
                Hj += core_frequency(p["A_core"], b, s) @ C_core.T
            if drv.size and np.any(dec["beta"][:, :, j]):
                b0, b1 = dec["beta"][:, 0, j], dec["beta"][:, 1, j]
                # (sI - A_i)^-1 = [[s + c, 1], [-a, s]] / (s^2 + c s + a)
                hq = h * (b1 + c * b0) + s[:, None] * (h * b0)
                hv = h * (-a * b0) + s[:, None] * (h * b1)
                Hj += hq @ Cbq.T + hv @ Cbv.T
            H[:, col, :] = Hj.T
        return H

    # ------------------------------------------------------------------
    # covariances and H2 norms
    # ------------------------------------------------------------------
    def covariance(self, outputs: str | Sequence[str] | None = None, *,
                   S0: float) -> np.ndarray:
        """Stationary covariance under white ground motion and the sensor noise.

        a_g has the two-sided PSD S0 (intensity 2 pi S0), each presented
        ``noise[k]`` input the sensors' PSD S_k (intensity 2 pi S_k), all
        independent; feed-through terms are left out (see the class Notes).

        Parameters
        ----------
        outputs : str or sequence of str, optional
        S0 : float
            Two-sided PSD of a_g (m^2/s^3), > 0.

        Returns
        -------
        (n_outputs, n_outputs) ndarray

        Raises
        ------
        ValueError
            If S0 is not positive or the loop is not asymptotically stable.
        """
        S0 = _positive(S0, "S0")
        labels = self.resolve_outputs(outputs)
        noise = 2 * np.pi * np.asarray(self.estimator.sensors.noise, dtype=float)
        return self._covariance(labels, 2 * np.pi * S0, noise)

    def h2_norm(self, outputs: str | Sequence[str] | None = None) -> float:
        """H2 norm from the presented inputs to the outputs (jointly).

        inf when the loop is not asymptotically stable or an output has a
        feed-through from a presented noise input (``y[k]``), as
        `control.norm`; the ground motion's feed-through of truncated
        modes is left out (see `ModalClosedLoop.h2_norm`).
        """
        labels = self.resolve_outputs(outputs)
        noise_cols = [j - 1 for j in self._input_columns() if j > 0]
        if noise_cols and np.any(self._loop_rows(labels)[4][:, noise_cols]):
            return math.inf
        return super().h2_norm(labels)

    def _covariance(self, labels: tuple, intensity: float,
                    noise_intensity: np.ndarray | None = None) -> np.ndarray:
        p = self._parts
        self._check_stable()
        C_core, Cbq, Cbv, _, _ = self._decoupled_rows(labels)
        dec = self._decoupling
        drv = p["drv"]
        a, c = p["a"][drv], p["c"][drv]
        ps = self.estimator.sensors.p
        q = np.concatenate([[intensity], np.full(ps, intensity) if noise_intensity is None
                            else noise_intensity])
        cov = np.zeros((len(labels), len(labels)))
        for j in self._input_columns():
            if q[j] > 0:
                cov += decoupled_covariance(p["A_core"], dec["B"][:, j], C_core, a, c,
                                            dec["beta"][:, :, j], Cbq, Cbv, q[j])
        return 0.5 * (cov + cov.T)

    # ------------------------------------------------------------------
    # conversion
    # ------------------------------------------------------------------
    def to_statespace(self, outputs: str | Sequence[str] | None = None
                      ) -> ct.StateSpace:
        """The loop of the N evaluation modes and the estimator as a StateSpace.

        States ``q[j]``, ``dq[j]``, then ``qhat[j]``, ``dqhat[j]``; the
        presented inputs; the chosen outputs with their feed-through. With
        all modes kept a similarity transform of the dense loop of
        ``closed_loop(..., estimator=..., method="direct")``.

        Raises
        ------
        ValueError
            If N exceeds config ``statespace_mode_limit`` (2500) modes.
        """
        N = self.n_modes
        if N > config.get("statespace_mode_limit"):
            raise ValueError(f"a StateSpace of {N} modes would have {2 * N} "
                             f"dense states; at most "
                             f"{config.get('statespace_mode_limit')} modes")
        labels = self.resolve_outputs(outputs)
        A, B = loop_matrices(self._parts, np.arange(N))
        Cq, Cv, Cx, dg, dn = self._loop_rows(labels)
        cols = self._input_columns()
        D = np.hstack([dg[:, None], dn])[:, cols]
        return ct.ss(A, B[:, cols], np.hstack([Cq, Cv, Cx]), D, inputs=self.input_labels,
                     outputs=list(labels), states=self.state_labels,
                     name=system_name(self.name or "modal closed loop"))

    def __repr__(self) -> str:
        st, N = self.structure, self.n_modes
        est = self.estimator
        modes = (f"{N} of {st.n} modes" + (", truncated" if self.truncated else ""))
        return (f"ModalEstimatorLoop({self.controller.kind} with {est.kind} "
                f"({est.sensors.p} sensors), n={st.n} DOFs, {modes}, "
                f"{self.coupling} coupling ({self.block_coupling} blocks), dense "
                f"core {2 * len(self.core) + est.n_states} states, outputs "
                f"{_summary(self.outputs)})")


# ----------------------------------------------------------------------
# assembly
# ----------------------------------------------------------------------
def loop_matrices(parts: dict, modes) -> tuple:
    """A, B (inputs a_g, noise[k]) of the loop on `modes` and the estimator.

    States [q_S; q_S'; x_hat]. Exact when no kept term couples `modes` to
    the others (the core), or for every evaluation mode.
    """
    modes = np.asarray(modes, dtype=int)
    ns = modes.size
    nx, ps = parts["Ax"].shape[0], parts["Vn"].shape[1]
    Ws = parts["W"][modes]
    A = np.zeros((2 * ns + nx, 2 * ns + nx))
    A[:ns, ns:2 * ns] = np.eye(ns)
    A[ns:2 * ns, :ns] = -np.diag(parts["a"][modes]) - Ws @ parts["Vq"][:, modes]
    A[ns:2 * ns, ns:2 * ns] = -np.diag(parts["c"][modes]) - Ws @ parts["Vv"][:, modes]
    if parts["Cd"] is not None and ns:
        A[ns:2 * ns, ns:2 * ns] -= parts["Cd"][np.ix_(modes, modes)]
    A[ns:2 * ns, 2 * ns:] = -Ws @ parts["Vx"]
    A[2 * ns:, :ns] = parts["Oq"][:, modes]
    A[2 * ns:, ns:2 * ns] = parts["Ov"][:, modes]
    A[2 * ns:, 2 * ns:] = parts["Ax"]
    B = np.zeros((2 * ns + nx, 1 + ps))
    B[ns:2 * ns, 0] = -parts["gamma"][modes] - Ws @ parts["Vg"]
    B[ns:2 * ns, 1:] = -Ws @ parts["Vn"]
    B[2 * ns:, 0] = parts["Og"]
    B[2 * ns:, 1:] = parts["On"]
    return A, B


def couplings(parts: dict) -> tuple:
    """(driven, observed) boolean arrays over the evaluation modes.

    Mode i is driven when its control spillover ||W_i|| exceeds config
    ``coupling_rtol`` times the largest over the modes, observed when
    ||L_k y_i|| does (for q and q' separately).
    """
    rtol = config.get("coupling_rtol")

    def big(X):
        norms = np.linalg.norm(X, axis=0)
        top = norms.max(initial=0.0)
        return norms > rtol * top if top > 0 else np.zeros(norms.size, bool)

    driven = big(parts["W"].T)
    observed = big(parts["Oq"]) | big(parts["Ov"]) | big(parts["Vq"]) | big(parts["Vv"])
    return driven, observed


def _split(parts: dict) -> dict:
    """The core, the blocks and their coupling (module docstring)."""
    N = parts["a"].size
    driven, observed = couplings(parts)
    core = set(np.flatnonzero(driven & observed).tolist())
    if parts["Cd"] is not None:
        Cd = parts["Cd"]
        core |= set(np.flatnonzero(np.any(Cd != 0, axis=0) | np.any(Cd != 0, axis=1)).tolist())
    up = [j for j in np.flatnonzero(observed & ~driven) if j not in core]
    down = [j for j in np.flatnonzero(driven & ~observed) if j not in core]
    if up and down:
        # A chain upstream -> core -> downstream: the smaller group joins the core.
        core |= set(up if len(up) < len(down) else down)
        if len(up) < len(down):
            up = []
        else:
            down = []
    kind = "upstream" if up else "downstream" if down else "none"
    core_list = sorted(core)
    a, c = parts["a"], parts["c"]
    while True:
        A_core, B_core = loop_matrices(parts, core_list)
        core_poles = np.linalg.eigvals(A_core) if A_core.size else np.zeros(0)
        drv = np.setdiff1d(np.arange(N), core_list)
        if not (core_poles.size and drv.size):
            break
        mu = companion_roots(a[drv], c[drv])
        gap = np.abs(mu[:, :, None] - core_poles[None, None, :])
        scale = np.maximum(np.abs(mu)[:, :, None], np.abs(core_poles)[None, None, :])
        close = np.flatnonzero(np.any(
            gap <= config.get("separation_rtol") * np.maximum(scale, 1e-300), axis=(1, 2)))
        if not close.size:
            break
        core_list = sorted(set(core_list) | {int(j) for j in drv[close]})
    ncm = len(core_list)
    nx = parts["Ax"].shape[0]
    core_idx = np.array(core_list, dtype=int)
    out = dict(A_core=A_core, B_core=B_core, core_poles=core_poles,
               core_idx=np.array(core_list, dtype=int), drv=drv,
               driven=tuple(int(j) for j in drv),
               block_coupling=kind if drv.size else "none")
    W, Vq, Vv = parts["W"], parts["Vq"], parts["Vv"]
    if kind == "upstream" and drv.size:
        # what block i puts into the core: the controller's force on the
        # core modes, and the estimator's input
        F = np.zeros((drv.size, 2 * ncm + nx, 2))
        F[:, ncm:2 * ncm, 0] = -(W[core_idx] @ Vq[:, drv]).T
        F[:, ncm:2 * ncm, 1] = -(W[core_idx] @ Vv[:, drv]).T
        F[:, 2 * ncm:, 0] = parts["Oq"][:, drv].T
        F[:, 2 * ncm:, 1] = parts["Ov"][:, drv].T
        out["F"] = F
    elif kind == "downstream" and drv.size:
        E = np.zeros((drv.size, 2 * ncm + nx))
        E[:, :ncm] = -W[drv] @ Vq[:, core_idx]
        E[:, ncm:2 * ncm] = -W[drv] @ Vv[:, core_idx]
        E[:, 2 * ncm:] = -W[drv] @ parts["Vx"]
        out["E"] = E
    return out


def modal_estimator_loop(structure, controller, estimator, *, n_modes: int | None = None,
                         outputs: str | Sequence[str] | None = None,
                         static_correction: bool = True,
                         name: str | None = None) -> ModalEstimatorLoop:
    """The loop of a structure, a modal controller and its estimator, in modal form.

    Same as ``closed_loop(structure, controller, estimator=estimator,
    method="modal", ...)`` (see there and `ModalClosedLoop` for the
    parameters). Always checked for stability.

    Raises
    ------
    TypeError, ValueError
        As `closed_loop`.

    Warns
    -----
    StabilityWarning
        If the loop is not asymptotically stable.
    DampingCouplingWarning
        When the kept damping coupling exceeds config
        ``damping_coupling_warning``.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl.loop.modal_estimator_loop import modal_estimator_loop
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    >>> kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    >>> loop = modal_estimator_loop(b, c, kf)
    >>> loop.block_coupling, loop.core, loop.input_labels
    ('upstream', (0, 1), ['ag', 'noise[0]', 'noise[1]'])
    """
    return build_modal_estimator_loop(structure, controller, estimator, n_modes=n_modes,
                                      outputs=outputs, static_correction=static_correction,
                                      name=name, stacklevel=3)


def build_modal_estimator_loop(structure, controller, estimator, *, n_modes, outputs,
                               static_correction, name, stacklevel: int,
                               assemble: bool = True):
    """`modal_estimator_loop`, warning `stacklevel` frames up.

    With ``assemble=False`` the loop is returned after the checks and the
    modal model, without its estimator terms, core and blocks (for loops
    that build their own, `modal_implemented`).
    """
    check_loop_arguments(structure, controller, name)
    if controller is None:
        raise ValueError("an estimator needs a controller (got controller=None)")
    check_controller_fits(structure, controller)
    check_estimator(controller, estimator)
    check_sensors(estimator.sensors, structure.n)
    if not isinstance(static_correction, (bool, np.bool_)):
        raise TypeError(f"static_correction must be True or False, got "
                        f"{static_correction!r}")
    n, m = structure.n, structure.m
    sens = estimator.sensors
    top = max(estimator.modes) + 1
    if n_modes is None:
        N = max(default_modes(structure, controller), min(n, top))
    else:
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
            raise TypeError(f"n_modes must be an integer, got {n_modes!r}")
        N = int(n_modes)
        if not 1 <= N <= n:
            raise ValueError(f"n_modes must be in 1..{n} (the number of DOFs), got {N}")
        if N < max(controller.modes) + 1:
            raise ValueError(f"n_modes = {N} leaves out controlled mode "
                             f"{max(controller.modes)}: the evaluation model needs at "
                             f"least {max(controller.modes) + 1} modes")
    if outputs is None:
        labels = tuple(output_names(n, m)) if n <= config.get("all_modes_limit") else \
            (f"z[{n - 1}]", f"v[{n - 1}]", f"a[{n - 1}]", "drift[0]", "u[0]")
        labels = labels + tuple(sens.labels)
    else:
        labels = _resolve_with_sensors(outputs, n, m, sens.p)
    mm = evaluation_modes(structure, controller, N)
    truncated = N < n
    parts = _terms(structure, controller, estimator, mm)
    if truncated and static_correction:
        parts.update(_static_correction(structure, controller, mm))
    loop = ModalEstimatorLoop(structure, controller, mm, labels, truncated,
                              bool(static_correction) and truncated, "none", (), 0.0,
                              name or f"{controller.kind} closed loop with {estimator.kind}",
                              parts, estimator, ("ag",) + tuple(sens.noise_labels))
    if not assemble:
        return loop
    # The sensor rows need the loop's own output rows (static correction).
    parts.update(_controller_terms(parts, estimator,
                                   *loop._plant_rows(list(sens.channels))))
    parts.update(_split(parts))
    if parts["damping_measure"] > config.get("damping_coupling_warning"):
        warnings.warn(f"damping is non-classical (|c_ij| / sqrt(c_ii c_jj) up to "
                      f"{parts['damping_measure']:.3g}): the modal loop keeps the "
                      f"coupling, the coupled modes join its dense core "
                      f"({parts['A_core'].shape[0]} states)", DampingCouplingWarning,
                      stacklevel=stacklevel)
    core = tuple(int(j) for j in parts["core_idx"])
    kind = parts["block_coupling"]
    coupling = "full" if not parts["drv"].size else \
        "none" if kind == "none" else "triangular"
    object.__setattr__(loop, "core", core)
    object.__setattr__(loop, "coupling", coupling)
    object.__setattr__(loop, "block_coupling", kind)
    pole = loop.unstable_pole()
    if pole is not None:
        warnings.warn(estimator_unstable_message(controller, estimator, pole),
                      StabilityWarning, stacklevel=stacklevel)
    return loop


def estimator_unstable_message(controller, estimator, pole: complex) -> str:
    """The warning of a loop with an estimator that is not asymptotically stable."""
    return (f"the {controller.kind} closed loop with the {estimator.kind} is not "
            f"asymptotically stable: pole at {pole:.4g} rad/s (observation and "
            f"control spillover, see spillover)")


def _terms(structure, controller, estimator, mm) -> dict:
    """The modal terms of the loop (module docstring), without the sensor rows."""
    P = np.asarray(controller.P)
    DP = np.asarray(structure.D @ P)
    W = (mm.Phi.T @ DP) / mm.m_star[:, None]              # N x R
    Cd, measure = damping_coupling_matrix(mm)
    return dict(a=np.asarray(mm.omega, dtype=float) ** 2,
                c=np.asarray(mm.two_xi_omega, dtype=float),
                gamma=np.asarray(mm.participation, dtype=float), Cd=Cd,
                damping_measure=measure, W=W, P=P, g1=np.asarray(controller.g1),
                g2=np.asarray(controller.g2), T=None)


def _controller_terms(parts: dict, estimator, Cq, Cv, Cu, dg) -> dict:
    """How the controller's modal force v and the estimator read the loop.

    With the sensor rows y = Cq q + Cv q' - Cu v + dg a_g + n:
    v = Vq q + Vv q' + Vx x_hat + Vg a_g + Vn n and x_hat' = Oq q + Ov q' +
    Ax x_hat + Og a_g + On n. A Kalman filter: v = G x_hat (the gains of the
    estimated controlled modes), x_hat' = A_e x_hat + L_k y. A modal filter
    (static): v = G F y, solved for v where the sensors read u (the static
    correction of truncated modes): v = (I + G F Cu)^-1 G F (...).
    """
    controller = estimator.controller
    R, N, p = controller.n_controlled, Cq.shape[1], Cq.shape[0]
    g1, g2 = np.asarray(controller.g1), np.asarray(controller.g2)
    if isinstance(estimator, KalmanFilter):
        k = len(estimator.modes)
        Gx = np.zeros((R, 2 * k))                          # v = Gx x_hat
        Gx[np.arange(R), np.arange(R)] = g1
        Gx[np.arange(R), k + np.arange(R)] = g2
        Ae, Lk, _, _ = (np.asarray(x) for x in compensator_matrices(controller, estimator))
        return dict(Vq=np.zeros((R, N)), Vv=np.zeros((R, N)), Vx=Gx, Vg=np.zeros(R),
                    Vn=np.zeros((R, p)), Oq=Lk @ Cq, Ov=Lk @ Cv, Ax=Ae - Lk @ Cu @ Gx,
                    Og=Lk @ dg, On=Lk)
    F = np.asarray(estimator.F)
    GF = g1[:, None] * F[:R] + g2[:, None] * F[R:]        # v = GF y
    EG = np.linalg.solve(np.eye(R) + GF @ Cu, GF)
    return dict(Vq=EG @ Cq, Vv=EG @ Cv, Vx=np.zeros((R, 0)), Vg=EG @ dg, Vn=EG,
                Oq=np.zeros((0, N)), Ov=np.zeros((0, N)), Ax=np.zeros((0, 0)),
                Og=np.zeros(0), On=np.zeros((0, p)))


def extra_group(item, prefix: str, count: int, what: str) -> list | None:
    """Names of `item` if it is ``prefix`` or ``prefix[k]`` (0 <= k < count), else None.

    Parsed by `split_signal`, the one parser of the naming convention; an
    index out of range (or not an index) is a ValueError naming `what`.
    """
    if not isinstance(item, str):
        return None
    s = item.strip()
    group, index = split_signal(s)
    if group != prefix and not s.startswith(prefix + "["):
        return None
    if s == prefix:
        return signal_names(prefix, count)
    if group != prefix or index is None or not 0 <= index < count:
        raise ValueError(f"output {item!r} is not {what}: {prefix} has indices "
                         f"0..{count - 1}")
    return [f"{prefix}[{index}]"]


def _resolve_with_sensors(outputs, n: int, m: int, p: int, commands: int = 0) -> tuple:
    """`_resolve_outputs` with the sensor outputs ``y[k]`` (and ``"y"``) added,
    and with `commands` > 0 the commands ``u_cmd[j]`` (j < commands)."""
    if isinstance(outputs, (bytes, bytearray)):
        raise TypeError(f"outputs must be a name, a prefix or a sequence of "
                        f"them (str), got {outputs!r}")
    items = [outputs] if isinstance(outputs, str) else nonempty_list(
        outputs, f"outputs must be a name, a prefix or a sequence of them, got "
                 f"{outputs!r}", "outputs must name at least one output")
    labels: list = []
    for item in items:
        group = extra_group(item, "y", p, "a sensor output")
        if group is None and commands:
            group = extra_group(item, "u_cmd", commands, "a command output")
        labels.extend(group if group is not None else _resolve_outputs([item], n, m))
    return tuple(labels)
