r"""The modal route of a loop with an estimator, actuator dynamics and a delay.

``closed_loop(structure, controller, estimator=kf, actuator=..., delay=...,
method="modal")`` (or ``"auto"`` for large n) extends `ModalEstimatorLoop`:
the dense "estimator" states x become the Kalman filter's states x_c, the
Pade states of the common delay x_d and the actuator states x_a,

.. math::

    \dot x_c = A_c x_c + B_y y + B_u u, \quad u_{cmd} = C_c x_c, \quad
    \dot x_d = A_d x_d + B_d u_{cmd}, \quad s = C_d x_d + D_d u_{cmd},

    \dot x_a = A_a x_a + B_a s, \quad u = C_a x_a + D_a s,

and the structure is driven by the m applied forces u (the modal force
W u, W = M*^-1 Phi^T D, N x m) instead of the R modal control forces. The
compensator of a Kalman filter has no feed-through, so u is a function of
x alone (no algebraic loop). Everything else is `ModalEstimatorLoop`'s
machinery unchanged (its parts with P = I_m and v = -u): the modes coupled
both ways join x in the dense core, the modes only observed (upstream) or
only driven (downstream) stay 2x2 blocks decoupled exactly by Sylvester
equations.

With the same SISO actuator on every channel (and R <= m) the delay and
actuator banks act on the R modal commands b (u_cmd = -P b, u = -P v): a
diagonal, identical bank commutes with P, so this is the same loop from
rest, with R instead of m copies of the bank, and MIMSC keeps its
block-triangular coupling. `poles` then omits the (m - R) copies of the
actuator and Pade poles that the commands never excite (uncontrollable
from the loop's inputs). Per-actuator dynamics act on the m forces
(P = I).

The LTI model holds the delay's Pade approximation of order
``pade_order`` (the states x_d above): `poles`, frequency responses, H2
norms and `to_statespace` see it (`delay_approximation`). Time responses
(`time_response`, hence `simulate`, and `batch_response`, hence `study`)
integrate the exact delay, as the dense `DelayedLoop` does. The loop cut
at the actuators' input (no x_d; the delayed command sigma(t) = c(t -
delay), c = -b, an input) has no feedback path: actuators -> modes ->
sensors -> Kalman filter -> c is a cascade, decoupled into a dense core
and 2x2 blocks by the same machinery. The method of steps shared with the
dense route (`kernels.method_of_steps`) steps the core and the blocks
sigma drives exactly with sigma linear between the internal nodes
(internal step at most the delay, each step split at the delay fraction)
and reads c at every node; the blocks driven by the inputs alone (the
upstream modes of MIMSC) are propagated for the whole record at once.
Only the interpolation of sigma is approximate: global error O(h^2) in
the internal step h. ``time_response(..., exact_delay=False)`` gives the
Pade model's response (as ``DelayedLoop.time_response(...,
exact_delay=False)``). (A modal filter, static, has a loop of its own on
the modal route: `implemented.modal_filter_loop`, the dense loop on the
evaluation modes, as for full-state feedback.)

With ``force_limit=`` the loop is a `ModalSaturatedLoop`: the banks act on
the m forces (clipping does not commute with P) and the command is
clipped. Without a delay its time responses run the fixed-step scheme of
modalctl/loop/saturation.py on the decoupled core and blocks, the
clipping deficit an extra input through the actuators' input
(`_implemented_terms`' ``Xd``, ``Vd``); with a delay the clipped command
is delayed exactly by the same method of steps (clipped at the nodes, as
the dense `SaturatedLoop` with a delay).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from functools import cached_property
from types import SimpleNamespace
from typing import Sequence

import control as ct
import numpy as np

from .._core import config
from .._core.exceptions import SaturationWarning, StabilityWarning
from .._core.signals import signal_names
from .actuators import actuator_bank, delay_bank
from .compensator import compensator_matrices
from .estimators import KalmanFilter, estimator_labels
from .modal_closed_loop import _static_correction, _summary
from .modal_estimator_loop import (ModalEstimatorLoop, _resolve_with_sensors, _split,
                                   _terms, build_modal_estimator_loop)
from .batched import BatchResponse, check_batch, estimator_batch, propagate_batch
from .kernels import (CompanionStep, delay_grid, foh, foh_companion, internal_inputs,
                      method_of_steps)
from .plant import output_names
from .saturation import (FixedStep, batch_inputs as _batch_inputs, bounded_states,
                         default_substeps, fastest_rate, grid as _grid, integrate,
                         record_inputs as _inputs, time_saturated)

__all__ = ["ModalImplementedLoop", "ModalSaturatedLoop", "modal_implemented_loop",
           "modal_route", "wants_modal", "command_rate"]


@dataclass(frozen=True, eq=False)
class ModalImplementedLoop(ModalEstimatorLoop):
    """A `ModalEstimatorLoop` with actuator dynamics and a delay: LTI by Pade,
    simulated exactly.

    Outputs as `ModalEstimatorLoop`'s plus ``u_cmd[j]`` (the commanded
    force, N); ``u[j]`` is the force applied. States ``q[j]``, ``dq[j]``
    of the evaluation modes, then the estimator's, the Pade states
    ``xd[i]`` and the actuator states ``xa[i]``: the LTI model of
    `poles`, frequency responses, H2 norms and `to_statespace`, with the
    delay's Pade approximation. `time_response` (hence `simulate`) and
    `batch_response` integrate the exact delay (method of steps on the
    modal loop cut at the actuators' input, global error O(h^2), see the
    module docstring); ``exact_delay=False`` gives the Pade model's.

    Attributes
    ----------
    delay : float
        The delay (s), 0 for none.
    pade_order : int
    delay_approximation : str
        How the LTI model represents the delay, ``"Pade order k"``, or
        ``"none"`` (time responses have the exact delay).
    """

    delay: float = 0.0
    pade_order: int = 0

    @property
    def delay_approximation(self) -> str:
        return f"Pade order {self.pade_order}" if self.delay > 0 else "none"

    @property
    def nstates(self) -> int:
        """2N + the estimator's, Pade and actuator states."""
        return 2 * self.n_modes + self._parts["Ax"].shape[0]

    @property
    def state_labels(self) -> list:
        N = self.n_modes
        p = self._parts
        return signal_names("q", N) + signal_names("dq", N) + \
            estimator_labels(self.estimator) + signal_names("xd", p["nxd"]) + \
            signal_names("xa", p["nxa"])

    def resolve_outputs(self, outputs: str | Sequence[str] | None = None) -> tuple:
        """Output names from names or prefixes, ``u_cmd[j]`` and ``y[k]`` included.

        Raises
        ------
        TypeError, ValueError
            As `ModalEstimatorLoop.resolve_outputs`.
        """
        if outputs is None:
            return self.outputs
        return implemented_outputs(outputs, self.structure.n, self.structure.m,
                                   self.estimator.sensors.p)

    def _loop_rows(self, labels: Sequence[str]):
        labels = list(labels)
        cmd = [k for k, s in enumerate(labels) if s.startswith("u_cmd[")]
        if not cmd:
            return super()._loop_rows(labels)
        rest = [k for k, s in enumerate(labels) if not s.startswith("u_cmd[")]
        p = self._parts
        N, nx, ps = self.n_modes, p["Ax"].shape[0], self.estimator.sensors.p
        k = len(labels)
        Cq, Cv, Cx = np.zeros((k, N)), np.zeros((k, N)), np.zeros((k, nx))
        dg, dn = np.zeros(k), np.zeros((k, ps))
        if rest:
            rows = super()._loop_rows([labels[i] for i in rest])
            for target, part in zip((Cq, Cv, Cx, dg, dn), rows):
                target[rest] = part
        Cx[cmd] = p["Ucmd"][[int(labels[i][6:-1]) for i in cmd]]
        return Cq, Cv, Cx, dg, dn

    # ------------------------------------------------------------------
    # time responses: the exact delay
    # ------------------------------------------------------------------
    @cached_property
    def _cut(self) -> "ModalImplementedLoop":
        """The loop cut at the actuators' input (`_exact_delay`), decoupled
        as this one is (its parts: `_implemented_terms` with ``cut=True``)."""
        parts = dict(self._parts["cut"])
        parts.update(_split(parts))
        return replace(self, _parts=parts)

    @cached_property
    def _extra_input(self) -> dict:
        """`_input_parts`: the columns and rows of the actuators' extra input."""
        return _input_parts(self)

    def time_response(self, t, inputs, outputs=None, *, substeps: int | None = None,
                      exact_delay: bool = True) -> ct.TimeResponseData:
        """Response from rest with the exact delay (or the Pade model).

        The delay differential equation by the method of steps on the
        modal loop cut at the actuators' input (`_exact_delay`): exact
        for everything but the delayed command, held linear between the
        internal nodes, global error O(h^2) in the internal step h; as
        `DelayedLoop.time_response` of the dense route. Without a delay
        (or with ``exact_delay=False``) the exact first-order-hold
        response of this loop's state space (the Pade model).

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        inputs : (n_inputs, nt) array_like
            One row per input of `input_labels` (``ag``, ``noise[k]``).
        outputs : str or sequence of str, optional
        substeps : int, optional
            Internal steps per record step (default: the fewest that make
            the internal step at most the delay).
        exact_delay : bool, optional
            False: the response of the Pade model.

        Returns
        -------
        control.TimeResponseData

        Raises
        ------
        ValueError
            If `t` is not equally spaced, `inputs` does not match it, or
            `substeps` makes the internal step longer than the delay.
        """
        if not (exact_delay and self.delay > 0):
            return super().time_response(t, inputs, outputs)
        t, given, full, _ = self._time_inputs(t, inputs)
        labels = self.resolve_outputs(outputs)
        Y, _, _ = _exact_delay(self, t, full[None], labels, None, substeps)
        return ct.TimeResponseData(t, Y[0], inputs=given, output_labels=list(labels),
                                   input_labels=self.input_labels,
                                   sysname=self.name, squeeze=False)

    def batch_response(self, t, inputs, outputs=None):
        """Responses to a batch of inputs (runs, ninputs, nt) at once.

        With a delay the exact delay of `time_response`, all runs stepped
        together (run r equals ``time_response(t, inputs[r])`` to
        round-off); without, `modalctl.loop.batched.estimator_batch`.
        """
        if not self.delay > 0:
            return estimator_batch(self, t, inputs, outputs)
        t, U = check_batch(self, t, inputs)
        labels = self.resolve_outputs(outputs)
        full = np.zeros((U.shape[0], len(self.all_inputs), t.size))
        full[:, self._input_columns()] = U
        Y, _, _ = _exact_delay(self, t, full, labels)
        return BatchResponse(t, Y, tuple(labels))

    def __repr__(self) -> str:
        st, N = self.structure, self.n_modes
        est = self.estimator
        return (f"ModalImplementedLoop({self.controller.kind} with {est.kind} "
                f"({est.sensors.p} sensors), actuators, delay {self.delay:g} s "
                f"({self.delay_approximation} in the poles, exact in time responses), "
                f"n={st.n} DOFs, {N} of {st.n} modes, "
                f"{self.coupling} coupling ({self.block_coupling} blocks), dense core "
                f"{self._parts['A_core'].shape[0]} states, outputs "
                f"{_summary(self.outputs)})")


def implemented_outputs(outputs, n: int, m: int, p: int) -> tuple:
    """The outputs of a modal loop with an estimator and implementation effects.

    None: every plant output up to config ``all_modes_limit`` DOFs (else
    those of the last DOF, ``drift[0]`` and ``u[0]``), then ``u_cmd[j]``
    and ``y[k]``; else names or prefixes, ``u_cmd[j]`` and ``y[k]``
    included.
    """
    if outputs is None:
        labels = tuple(output_names(n, m)) if n <= config.get("all_modes_limit") else \
            (f"z[{n - 1}]", f"v[{n - 1}]", f"a[{n - 1}]", "drift[0]", "u[0]")
        return labels + tuple(signal_names("u_cmd", m)) + tuple(signal_names("y", p))
    return _resolve_with_sensors(outputs, n, m, p, commands=m)


def modal_implemented_loop(structure, controller, estimator, *, actuator=None,
                           delay: float = 0.0, pade_order: int = 5,
                           n_modes: int | None = None,
                           outputs: str | Sequence[str] | None = None,
                           static_correction: bool = True, name: str | None = None,
                           stacklevel: int = 2,
                           per_actuator: bool = False) -> ModalImplementedLoop:
    """The modal route of `closed_loop` with an estimator, actuators and a delay.

    Raises
    ------
    NotImplementedError
        For a modal filter (`closed_loop` builds
        `implemented.modal_filter_loop` for it).

    Warns
    -----
    StabilityWarning
        If the loop (with the Pade delay) is not asymptotically stable.
    """
    if not isinstance(estimator, KalmanFilter):
        raise NotImplementedError("modal_implemented_loop takes a Kalman filter (a "
                                  "modal filter's loop is implemented.modal_filter_loop)")
    # The estimator loop checks every argument and picks N and the outputs;
    # its parts are then rebuilt with the applied forces as the coupling.
    base = build_modal_estimator_loop(structure, controller, estimator, n_modes=n_modes,
                                      outputs=None, static_correction=static_correction,
                                      name=name, stacklevel=stacklevel + 1,
                                      assemble=False)
    n, m = structure.n, structure.m
    sens = estimator.sensors
    mm = base.modal_model
    labels = implemented_outputs(None, n, m, sens.p) if outputs is None else None
    siso = actuator is None or getattr(actuator, "ninputs", 1) == 1
    # clipping acts on each actuator's force: no modal-space bank then
    modal_space = siso and controller.n_controlled <= m and not per_actuator
    parts = base._parts                   # the modal terms (base is not used further)
    if not modal_space:
        # per-actuator dynamics: the m applied forces couple the modes (v = -u)
        parts = _terms(structure, controller, estimator, mm)
        Phi = mm.Phi
        parts["W"] = np.asarray(Phi.T @ (structure.D @ np.eye(m))) / mm.m_star[:, None]
        parts["P"] = np.eye(m)
        if base.truncated and static_correction:
            parts.update(_static_correction(structure, SimpleNamespace(P=parts["P"]),
                                            mm))
    kind = controller.kind + f" with {estimator.kind}"
    loop = ModalImplementedLoop(structure, controller, mm, labels or ("u[0]",),
                                base.truncated, base.static_correction, "none", (), 0.0,
                                name or f"{kind} closed loop with implementation "
                                        f"effects (modal)",
                                parts, estimator, ("ag",) + tuple(sens.noise_labels),
                                "none", float(delay), int(pade_order) if delay else 0)
    if labels is None:
        object.__setattr__(loop, "outputs", loop.resolve_outputs(outputs))
    rows = loop._plant_rows(list(sens.channels))
    modal_terms = dict(parts)
    parts.update(_implemented_terms(estimator, controller, parts["P"], modal_space,
                                    actuator, delay, pade_order, *rows))
    if delay > 0:
        # the open loop of the exact delay's time response (`_exact_delay`)
        cut = dict(modal_terms)
        cut.update(_implemented_terms(estimator, controller, parts["P"], modal_space,
                                      actuator, 0.0, 0, *rows, cut=True))
        parts["cut"] = cut                 # split into core and blocks when used
    parts.update(_split(parts))
    object.__setattr__(loop, "core", tuple(int(j) for j in parts["core_idx"]))
    bk = parts["block_coupling"]
    object.__setattr__(loop, "coupling", "full" if not parts["drv"].size else
                       "none" if bk == "none" else "triangular")
    object.__setattr__(loop, "block_coupling", bk)
    pole = loop.unstable_pole()
    if pole is not None:
        warnings.warn(f"the {kind} closed loop with its actuators"
                      + (" and delay (Pade)" if delay else "")
                      + f" is not asymptotically stable: pole at {pole:.4g} rad/s",
                      StabilityWarning, stacklevel=stacklevel)
    return loop


def _implemented_terms(estimator, controller, P, modal_space: bool, actuator,
                       delay: float, pade_order: int, Cq, Cv, Cu, dg,
                       cut: bool = False) -> dict:
    """The parts of the dense states x = [x_c; x_d; x_a] (module docstring).

    The delay and actuator bank acts on b, the command in the loop's force
    coordinates v (u = -P v): with the same SISO actuator on every channel
    and R <= m, on the R modal commands b = G x_c (u_cmd = -P b; the bank
    is diagonal and identical, so it commutes with P, and the
    block-triangular coupling of MIMSC survives), else on b = -u_cmd with
    P = I. The bank's output is v. The sensor rows are y = Cq q + Cv q' -
    Cu v + dg a_g + n (`_plant_rows`).

    With ``cut=True`` (and no delay) the loop is cut at the actuators'
    input: nothing of x reaches it, and the actuators are driven by the
    extra input alone (the deficit's columns ``Xd``, ``Vd``: input sigma
    makes the actuators' input -sigma), while ``Sc`` (= -b) is the signal
    to delay (u_cmd for P = I): the open loop of the exact delay,
    sigma(t) = clip(Sc x)(t - delay).
    """
    Ac, Bc, Cc, _ = (np.asarray(x, dtype=float)
                     for x in compensator_matrices(controller, estimator, applied=True))
    p = Cq.shape[0]
    r = P.shape[1]
    By, Bu = Bc[:, :p], Bc[:, p:]
    if modal_space:
        k = len(estimator.modes)
        R = controller.n_controlled
        Gb = np.zeros((R, 2 * k))                          # b = Gb x_c
        Gb[np.arange(R), np.arange(R)] = np.asarray(controller.g1)
        Gb[np.arange(R), k + np.arange(R)] = np.asarray(controller.g2)
        if not np.allclose(-P @ Gb, Cc, rtol=1e-10, atol=1e-12 * np.abs(Cc).max()):
            raise AssertionError("modal commands do not reproduce the compensator")
    else:
        Gb = -Cc
    if delay > 0:
        F = delay_bank(delay, r, order=pade_order, inputs="b", outputs="s")
        Ad, Bd, Cd, Dd = (np.asarray(x, dtype=float) for x in (F.A, F.B, F.C, F.D))
    else:
        Ad, Bd, Cd, Dd = np.zeros((0, 0)), np.zeros((0, r)), np.zeros((r, 0)), np.eye(r)
    if actuator is not None:
        G = actuator_bank(actuator, r, inputs="s", outputs="v")
        Aa, Ba, Ca, Da = (np.asarray(x, dtype=float) for x in (G.A, G.B, G.C, G.D))
    else:
        Aa, Ba, Ca, Da = np.zeros((0, 0)), np.zeros((0, r)), np.zeros((r, 0)), np.eye(r)
    nc, nd, na = Ac.shape[0], Ad.shape[0], Aa.shape[0]
    nx = nc + nd + na
    c_, d_ = slice(0, nc), slice(nc, nc + nd)
    a_ = slice(nc + nd, nx)
    Bx = np.zeros((r, nx))
    Bx[:, c_] = Gb                                      # b = Bx x
    S = Dd @ Bx                                         # s = S x
    S[:, d_] += Cd
    Sf = np.zeros_like(S) if cut else S                 # what x feeds the actuators
    V = Da @ Sf                                         # v = V x, u = -P v
    V[:, a_] += Ca
    Ax = np.zeros((nx, nx))
    Ax[c_, c_] = Ac
    Ax[c_] -= (By @ Cu + Bu @ P) @ V
    Ax[d_, d_] = Ad
    Ax[d_] += Bd @ Bx
    Ax[a_, a_] = Aa
    Ax[a_] += Ba @ Sf
    N = Cq.shape[1]
    Oq, Ov = np.zeros((nx, N)), np.zeros((nx, N))
    Oq[c_], Ov[c_] = By @ Cq, By @ Cv
    Og, On = np.zeros(nx), np.zeros((nx, p))
    Og[c_], On[c_] = By @ dg, By
    # The clipping deficit d (in the forces u, P = I) enters after the delay,
    # at the actuators' input s - d: x_a' gets -Ba d, v gets -Da d (and the
    # estimator, fed the applied forces, -(By Cu + Bu P) (-Da d)).
    Vd = -Da
    Xd = np.zeros((nx, r))
    Xd[c_] = -(By @ Cu + Bu @ P) @ Vd
    Xd[a_] = -Ba
    return dict(Vq=np.zeros((r, N)), Vv=np.zeros((r, N)), Vx=V, Vg=np.zeros(r),
                Vn=np.zeros((r, p)), Oq=Oq, Ov=Ov, Ax=Ax, Og=Og, On=On,
                Ucmd=-P @ Bx, nxd=nd, nxa=na, Vd=Vd, Xd=Xd, Sc=-S)


def wants_modal(structure, controller, estimator, method: str, modal_options: bool,
                limits) -> bool:
    """Whether `closed_loop` takes the modal route for these implementation effects.

    ``"modal"`` or a modal option asks for it; ``"auto"`` picks it for
    every controller (full-state feedback, a Kalman filter or a modal
    filter; with or without force limits) above config
    ``interconnect_limit`` DOFs (100): the dense loop has 2n + 2k + m
    (actuator + Pade order) states (at 100 DOFs with an actuator at every
    floor the modal route already builds 65 times faster, see
    benchmarks/RESULTS.md). Where it is taken, `implemented_loop` builds
    full-state feedback and a modal filter itself
    (`implemented.modal_fullstate_saturated`,
    `implemented.modal_filter_loop`: dense on the N evaluation modes, as
    many states as the dense loop while every mode is kept, fewer above
    config ``all_modes_limit`` or with ``n_modes``, and beyond
    ``dense_plant_limit``) and `modal_route` a Kalman filter's.
    """
    if method == "modal" or modal_options:
        return True
    if method != "auto":
        return False
    return structure.n > config.get("interconnect_limit")


def modal_route(structure, controller, estimator, *, method, modal_options, limits,
                actuator, delay, pade_order, n_modes, outputs, static_correction, name):
    """`modal_implemented_loop` (a `ModalSaturatedLoop` with force limits)
    where `wants_modal`, else None (the dense route).

    (Without an estimator or with a modal filter `implemented_loop` builds
    `implemented.modal_fullstate_saturated` or
    `implemented.modal_filter_loop` instead.)
    """
    if controller is None or not wants_modal(structure, controller, estimator, method,
                                             modal_options, limits):
        return None
    if delay > 0:
        delay_bank(delay, 1, order=pade_order)        # check the order up front
    loop = modal_implemented_loop(structure, controller, estimator, actuator=actuator,
                                  delay=delay, pade_order=pade_order, n_modes=n_modes,
                                  outputs=outputs, static_correction=static_correction,
                                  name=name, stacklevel=5,
                                  per_actuator=limits is not None)
    if limits is None:
        return loop
    return ModalSaturatedLoop(loop, limits,
                              command_rate=command_rate(controller, estimator, actuator,
                                                        structure.m))


def command_rate(controller, estimator, actuator, m: int) -> float:
    """omega_c (rad/s): the fastest pole of the actuators and the compensator.

    The rate at which the command reacts to the clipping, for
    `saturation.default_substeps` without a delay (a delay sets the
    internal step itself, at most the delay).
    """
    mats = []
    if actuator is not None:
        siso = getattr(actuator, "ninputs", 1) == 1
        mats.append(np.asarray(actuator_bank(actuator, 1 if siso else m).A, dtype=float))
    if estimator is not None:
        mats.append(np.asarray(compensator_matrices(controller, estimator,
                                                    applied=True)[0], dtype=float))
    return fastest_rate(*mats)


# ----------------------------------------------------------------------
# force limits on the modal route
# ----------------------------------------------------------------------
class ModalSaturatedLoop:
    """A `ModalImplementedLoop` with force limits: the modal route of a saturated loop.

    The command is clipped to the limits before the actuators; the loop is
    nonlinear (`is_linear` False). Without a delay its time responses run
    the fixed-step scheme of modalctl/loop/saturation.py on the modal
    loop's small state (the dense core and the 2x2 blocks of the N
    evaluation modes, decoupled as in `ModalEstimatorLoop`), the clipping
    deficit entering through the actuators' input: exact while no channel
    saturates, global error O(h^2) in the step h (the record step /
    `substeps`); the states of first-order actuators are projected onto
    their exact bound after every step (`saturation.bounded_states`), so
    their forces stay within the limits at every sample. With a delay the
    clipped command is delayed exactly: the method of steps of
    `ModalImplementedLoop.time_response` (the commands clipped at the
    internal nodes, linear between them, so within the limits: a
    first-order actuator's force stays within them to round-off; global
    error O(h^2) in the internal step, the record step / `substeps`, by
    default the fewest that make it at most the delay), as the dense
    `SaturatedLoop` with a delay. The actuator banks act on the m forces
    (clipping does not commute with the modal-space bank). `poles`,
    `frequency_response`, `h2_norm` and `to_statespace` are the
    unsaturated loop's (`linear`, the delay by Pade) and warn
    `SaturationWarning`. ``time_saturated`` (s) counts the time each
    command ``u_cmd[j]`` spent beyond its limit (without a delay: the
    signal entering the actuators).

    Parameters
    ----------
    linear : ModalImplementedLoop
        The loop without the limits (built per actuator).
    limits : (m,) array_like
        Force limits (N).
    command_rate : float
        omega_c (rad/s) of `saturation.default_substeps`.
    substeps : int, optional
        Internal steps per record step (default from `command_rate`; with
        a delay the fewest that make the internal step at most the delay).

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> kf = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5),
    ...                             S0=0.0159, process_noise=1e-3)
    >>> loop = modalctl.closed_loop(b, c, estimator=kf, method="modal",
    ...                             actuator=modalctl.first_order_actuator(0.01),
    ...                             force_limit=2e4)
    >>> type(loop).__name__, loop.is_linear
    ('ModalSaturatedLoop', False)
    """

    is_linear = False
    dt = 0

    def __init__(self, linear: ModalImplementedLoop, limits, *, command_rate: float = 0.0,
                 substeps: int | None = None):
        self.linear = linear
        self.force_limit = np.asarray(limits, dtype=float)
        self.force_limit.flags.writeable = False
        self.command_rate = float(command_rate)
        self.substeps = substeps
        self._cache: dict = {}

    # --- signals ------------------------------------------------------
    @property
    def name(self) -> str:
        return self.linear.name

    @property
    def modal_model(self):
        return self.linear.modal_model

    @property
    def structure(self):
        return self.linear.structure

    @property
    def n_modes(self) -> int:
        return self.linear.n_modes

    @property
    def truncated(self) -> bool:
        return self.linear.truncated

    @property
    def sensors(self):
        return self.linear.sensors

    @property
    def delay(self) -> float:
        return self.linear.delay

    @property
    def input_labels(self) -> list:
        return self.linear.input_labels

    @property
    def output_labels(self) -> list:
        return list(self.linear.outputs)

    @property
    def outputs(self) -> tuple:
        return self.linear.outputs

    def __repr__(self) -> str:
        return (f"ModalSaturatedLoop({self.linear!r}, force limits "
                f"{np.array2string(self.force_limit, precision=4)} N)")

    def resolve_outputs(self, outputs=None) -> tuple:
        return self.linear.resolve_outputs(outputs)

    def select(self, outputs, inputs=None) -> "ModalSaturatedLoop":
        """The loop with the chosen outputs, driven by the chosen inputs only.

        Nonlinear: the inputs left out are held at zero.
        """
        sub = ModalSaturatedLoop(self.linear.select(outputs, inputs), self.force_limit,
                                 command_rate=self.command_rate, substeps=self.substeps)
        sub._cache = self._cache                  # same loop, same steps
        return sub

    # --- the unsaturated loop -------------------------------------------
    def _warn(self, what: str) -> None:
        warnings.warn(f"{what} of the loop without its force limits (clipping is "
                      f"nonlinear and not part of it); simulate shows the effect of "
                      f"the limits", SaturationWarning, stacklevel=3)

    def poles(self) -> np.ndarray:
        """Poles (rad/s) of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the poles are those")
        return self.linear.poles()

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The unsaturated loop's (no warning: the stability check of `simulate`)."""
        return self.linear.unstable_pole(max_states)

    def frequency_response(self, omega, *args, outputs=None):
        """Of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the frequency response is that")
        return self.linear.frequency_response(omega, outputs)

    def h2_norm(self, outputs=None) -> float:
        """Of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the H2 norm is that")
        return self.linear.h2_norm(outputs)

    def to_statespace(self, outputs=None):
        """The unsaturated loop (warns `SaturationWarning`)."""
        self._warn("this is the state-space model")
        return self.linear.to_statespace(outputs)

    # --- time responses -------------------------------------------------
    def _deficit_parts(self) -> dict:
        """The deficit's input columns and the clipped signal's rows, decoupled."""
        if "parts" not in self._cache:
            self._cache["parts"] = _input_parts(self.linear)
        return self._cache["parts"]

    def _bounded(self) -> tuple:
        """`FixedStep.bounded` of the first-order actuators on the decoupled state.

        The actuators' block (the last rows of the core's x): its own
        matrix Ax[a, a] = A_a and its input from the clipped signal
        -Xd[a] = B_a. Upstream blocks read through the core (x_core = w +
        sum_i Y_i x_i), so the actuator state is a row R of the decoupled
        state there.
        """
        p = self.linear._parts
        dec = self.linear._decoupling
        nx, na = p["Ax"].shape[0], p["nxa"]
        ncm, nd = p["core_idx"].size, p["drv"].size
        a_ = slice(nx - na, nx)
        k, ch, gain = bounded_states(p["Ax"][a_, a_], -p["Xd"][a_])
        idx = 2 * ncm + nx - na + k
        if dec["kind"] != "upstream" or not nd or not k.size:
            return (idx, ch, gain)
        nc = 2 * ncm + nx
        R = np.zeros((k.size, nc + 2 * nd))
        R[np.arange(k.size), idx] = 1.0
        Y = dec["Y"]                                   # (nd, nc, 2)
        R[:, nc:nc + nd] = Y[:, idx, 0].T
        R[:, nc + nd:] = Y[:, idx, 1].T
        return (idx, ch, gain, R)

    def _step(self, h: float) -> FixedStep:
        key = ("step", h)
        if key not in self._cache:
            dp = self._deficit_parts()
            Ad, Phi, G0, G1 = _decoupled_step(self.linear, dp, h)
            nw = self.linear._decoupling["B"].shape[1]
            self._cache[key] = FixedStep(h, _transition(Ad, Phi), G0, G1, dp["Cc"],
                                         np.zeros((dp["m"], nw)), self._bounded())
        return self._cache[key]

    def _run(self, t, W: np.ndarray, labels) -> tuple:
        """Outputs (runs, k, nt) and the unclipped signals (runs, m, nt)."""
        t, h = _grid(t)
        lin = self.linear
        runs, nt = W.shape[0], t.size
        full = np.zeros((runs, len(lin.all_inputs), nt))
        full[:, lin._input_columns()] = W
        lim = self.force_limit
        if self.delay > 0:
            # the command clipped, then delayed exactly (the method of steps)
            return _exact_delay(lin, t, full, labels, lim, self.substeps)
        C, Dw, Dd = _output_rows(lin, labels)
        if h == 0:
            Uc = np.zeros((runs, lim.size, nt))
            X = np.zeros((nt, C.shape[1], runs))
        else:
            p = default_substeps(h, self.command_rate) if self.substeps is None \
                else int(self.substeps)
            X, Uc = integrate(self._step(h / p), lim, full, p)
        D = np.clip(Uc, -lim[:, None], lim[:, None]) - Uc
        Y = np.einsum("ij,tjr->rit", C, X) + np.einsum("ij,rjt->rit", Dw, full) \
            + np.einsum("ij,rjt->rit", Dd, D)
        return Y, Uc, h

    def time_response(self, t, inputs, outputs=None) -> ct.TimeResponseData:
        """Response of the clipped loop from rest (one run of `batch_response`).

        Returns
        -------
        control.TimeResponseData
            ``.y`` (n_outputs, nt) and ``.time_saturated`` (m,), s.
        """
        t, _ = _grid(t)
        given = _inputs(inputs, len(self.input_labels), t.size)
        labels = self.resolve_outputs(outputs)
        Y, Uc, h = self._run(t, given[None], labels)
        response = ct.TimeResponseData(t, Y[0], inputs=given, output_labels=list(labels),
                                       input_labels=self.input_labels,
                                       sysname=str(self.name or ""), squeeze=False)
        response.time_saturated = time_saturated(Uc[0], self.force_limit, h)
        return response

    def batch_response(self, t, inputs, outputs=None):
        """Responses to a batch of input histories (runs, ninputs, nt) at once.

        Returns
        -------
        modalctl.loop.batched.BatchResponse
            Run r equals ``time_response(t, inputs[r])`` to round-off;
            ``time_saturated`` (runs, m).
        """
        t, _ = _grid(t)
        W = _batch_inputs(inputs, len(self.input_labels), t.size)
        labels = self.resolve_outputs(outputs)
        Y, Uc, h = self._run(t, W, labels)
        return BatchResponse(t, Y, tuple(labels), time_saturated(Uc, self.force_limit, h))



# ----------------------------------------------------------------------
# the decoupled loop driven by one more input, and the exact delay
# ----------------------------------------------------------------------
def _input_parts(lin) -> dict:
    """The extra input's columns and the signal s = Cc x, on the decoupled state.

    The extra input enters at the actuators' input through
    `_implemented_terms`' ``Xd`` and ``Vd``: the clipping deficit of
    `ModalSaturatedLoop` (Cc the clipped signal), or the delayed command
    of the loop cut at the actuators (Cc the command to delay). Returns
    ``Bd`` (core), ``beta`` (nd, 2, m) (blocks), ``Cc`` (m, nc + 2 nd) and
    ``m``.
    """
    p = lin._parts
    dec = lin._decoupling
    core, drv = p["core_idx"], p["drv"]
    W, Vd, Xd = p["W"], p["Vd"], p["Xd"]
    ncm = core.size
    m = Vd.shape[1]
    # q'' = ... - W v and v gets Vd d
    Bd = np.vstack([np.zeros((ncm, m)), -W[core] @ Vd, Xd])
    beta = np.zeros((drv.size, 2, m))
    beta[:, 1, :] = -W[drv] @ Vd
    Cc = np.hstack([np.zeros((m, 2 * ncm)), p["Sc"]])
    Cbq, Cbv = np.zeros((m, drv.size)), np.zeros((m, drv.size))
    if dec["kind"] == "upstream":
        Y = dec["Y"]
        Bd = Bd - np.einsum("ick,ikj->cj", Y, beta)
        Cbq, Cbv = Cc @ Y[:, :, 0].T, Cc @ Y[:, :, 1].T
    elif dec["kind"] == "downstream":
        beta = beta - dec["Z"] @ Bd
    return dict(Bd=Bd, beta=beta, Cc=np.hstack([Cc, Cbq, Cbv]), m=m)


def _output_rows(lin, labels) -> tuple:
    """(C (k, nx), Dw (k, 1 + p), Dd (k, m)) of the outputs on the decoupled state.

    Dd: the outputs' feed-through of the extra input (`_input_parts`).
    """
    C_core, Cbq, Cbv, dg, dn = lin._decoupled_rows(labels)
    sens = lin.estimator.sensors
    Dd = np.zeros((len(labels), lin._parts["Vd"].shape[1]))
    rest = [k for k, s in enumerate(labels) if not s.startswith("u_cmd[")]
    if rest:
        phys = [sens.channels[int(labels[k][2:-1])] if labels[k].startswith("y[")
                else labels[k] for k in rest]
        Cu = lin._plant_rows(phys)[2]
        Dd[rest] = -Cu @ lin._parts["Vd"]       # the outputs read v = ... + Vd d
    return np.hstack([C_core, Cbq, Cbv]), np.hstack([dg[:, None], dn]), Dd


def _decoupled_step(lin, dp: dict, h: float, blocks=None) -> tuple:
    """(Ad, Phi, G0, G1): one step h of the decoupled core and 2x2 blocks.

    The state [core; q-parts; v-parts] of the blocks `blocks` (indices
    into the blocks, default all), x_1 = (Ad, Phi) x_0 + G0 u_0 + G1 u_1
    with u = [w; the extra input] linear over the step (`kernels.foh` for
    the core, `kernels.foh_companion` for every block at once).
    """
    p = lin._parts
    dec = lin._decoupling
    drv = p["drv"] if blocks is None else p["drv"][blocks]
    sel = slice(None) if blocks is None else blocks
    Bcore = np.hstack([dec["B"], dp["Bd"]])
    nc, ni = Bcore.shape
    if nc:
        Ad, B0, B1 = foh(p["A_core"], Bcore, h)
    else:
        Ad, B0, B1 = np.zeros((0, 0)), np.zeros((0, ni)), np.zeros((0, ni))
    beta = np.concatenate([dec["beta"][sel], dp["beta"][sel]], axis=2)
    nd = drv.size
    G0b, G1b = np.zeros((2 * nd, ni)), np.zeros((2 * nd, ni))
    Phi = np.zeros((nd, 2, 2))
    if nd:
        for j in range(ni):
            Phi, g0, g1 = foh_companion(p["a"][drv], p["c"][drv], beta[:, :, j], h)
            G0b[:nd, j], G0b[nd:, j] = g0[:, 0], g0[:, 1]
            G1b[:nd, j], G1b[nd:, j] = g1[:, 0], g1[:, 1]
    return Ad, Phi, np.vstack([B0, G0b]), np.vstack([B1, G1b])


def _transition(Ad: np.ndarray, Phi: np.ndarray):
    """x -> (Ad, Phi) x on [core; q-parts; v-parts], columns the runs."""
    nc, nd = Ad.shape[0], Phi.shape[0]
    if not nd:
        return lambda X: Ad @ X
    P00, P01 = Phi[:, 0, 0, None], Phi[:, 0, 1, None]
    P10, P11 = Phi[:, 1, 0, None], Phi[:, 1, 1, None]

    def step(X):
        xc, xq, xv = X[:nc], X[nc:nc + nd], X[nc + nd:]
        return np.concatenate([Ad @ xc, P00 * xq + P01 * xv, P10 * xq + P11 * xv])
    return step


def _delay_kernels(cut, dp: dict, hi: float, f: float, active, passive) -> dict:
    """The exact delay's discretisation for the internal step hi (s).

    ``part0``/``part1``: `_decoupled_step` of the core and the blocks
    driven by the delayed command (`active`) over f hi and (1 - f) hi;
    ``passive``: the other blocks (driven by w alone) over hi, per live
    input column (``cols``).
    """
    out = {"part1": _decoupled_step(cut, dp, (1 - f) * hi, active)}
    if f > 0:
        out["part0"] = _decoupled_step(cut, dp, f * hi, active)
    p = cut._parts
    beta = cut._decoupling["beta"][passive]
    cols = np.flatnonzero(np.any(beta, axis=(0, 1)))
    if passive.size and cols.size:
        drv = p["drv"][passive]
        steps = [foh_companion(p["a"][drv], p["c"][drv], beta[:, :, j], hi) for j in cols]
        G0 = np.stack([g[1] for g in steps]).transpose(0, 2, 1).reshape(cols.size, -1).T
        G1 = np.stack([g[2] for g in steps]).transpose(0, 2, 1).reshape(cols.size, -1).T
        out["passive"] = (steps[0][0], G0, G1, cols)
    return out


def _exact_delay(lin, t, full: np.ndarray, labels, limits=None,
                 substeps: int | None = None) -> tuple:
    """The loop with the exact delay, from rest, for a batch of runs.

    The loop cut at the actuators' input is an LTI cascade (actuators ->
    modes -> sensors -> Kalman filter -> command c) driven by the inputs w
    and the delayed signal sigma(t) = clip(c)(t - delay): decoupled as the
    loop is (a dense core, 2x2 blocks), it is stepped exactly with sigma
    linear between the internal nodes, each step split at the delay
    fraction (`kernels.method_of_steps`, shared with the dense
    `DelayedLoop`). Only the core and the blocks sigma drives are stepped
    node by node; the blocks driven by w alone (the upstream modes of
    MIMSC) are propagated for the whole record at once
    (`batched.propagate_batch`). Global error O(h^2) in the internal
    step h (the interpolation of sigma).

    Parameters
    ----------
    lin : ModalImplementedLoop
        With a delay (> 0).
    t : (nt,) ndarray
        Equally spaced times (s).
    full : (runs, 1 + p, nt) ndarray
        Every input (``ag``, ``noise[k]``).
    labels : sequence of str
        Resolved output names.
    limits : (m,) ndarray, optional
        Force limits (N) of the command (P = I).
    substeps : int, optional
        Internal steps per record step (default the fewest that make the
        internal step at most the delay).

    Returns
    -------
    Y : (runs, k, nt) ndarray
    Uc : (runs, r, nt) ndarray
        The command c before clipping (u_cmd for P = I) at the samples.
    h : float
        The record step (s).
    """
    t, h = _grid(t)
    cut = lin._cut
    runs, nt = full.shape[0], t.size
    C, Dw, Dd = _output_rows(cut, labels)
    dp = cut._extra_input
    r = dp["m"]
    Yw = np.einsum("ij,rjt->rit", Dw, full)
    if h == 0:
        return Yw, np.zeros((runs, r, nt)), h
    p, hi, N, f = delay_grid(h, lin.delay, substeps)
    pc = cut._parts
    nc, nd = pc["A_core"].shape[0], pc["drv"].size
    driven = np.any(dp["beta"], axis=(1, 2))
    active, passive = np.flatnonzero(driven), np.flatnonzero(~driven)
    kern = cut._kernel_cache.get(hi, lambda x: _delay_kernels(cut, dp, x, f, active,
                                                              passive))
    act = np.r_[np.arange(nc), nc + active, nc + nd + active]
    pas = np.r_[nc + passive, nc + nd + passive]
    Wi = internal_inputs(full, p)                       # (nti, 1 + p, runs)
    nti = Wi.shape[0]
    Cc = dp["Cc"][:, act]
    c_pas = np.zeros((nti, r, 1))
    Y = Yw
    if "passive" in kern:
        Phi, G0, G1, cols = kern["passive"]
        rows = np.vstack([dp["Cc"][:, pas], C[:, pas]])
        out = propagate_batch(CompanionStep(Phi), G0, G1, rows,
                              np.ascontiguousarray(Wi[:, cols].transpose(2, 1, 0)))
        c_pas = np.ascontiguousarray(out[:, :r].transpose(2, 1, 0))
        Y = Y + out[:, r:, ::p]
    steps = [kern.get("part0"), kern["part1"]]
    # x_1 = step(x_0) + [G0, G1] [w_0; s_0; w_1; s_1]: one product per part
    moves = [None if k is None else (_transition(k[0], k[1]), np.hstack([k[2], k[3]]))
             for k in steps]
    X = [np.zeros((act.size, runs))]
    Xrec = np.zeros((nt, act.size, runs))
    Srec = np.zeros((nt, r, runs))

    def advance(part, s0, w0, s1, w1):
        step, G = moves[part]
        X[0] = step(X[0]) + G @ np.concatenate([w0, s0, w1, s1])

    def command(k, s, w):
        return Cc @ X[0] + c_pas[k]

    def record(j, s):
        Xrec[j], Srec[j] = X[0], s

    ucmd = method_of_steps(advance, command, Wi, N, f, limits, r, p, record)
    Y = Y + np.einsum("ij,tjr->rit", C[:, act], Xrec) \
        + np.einsum("ij,tjr->rit", Dd, Srec)
    return Y, ucmd[::p].transpose(2, 1, 0), h
