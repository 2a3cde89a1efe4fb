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

The delay is its Pade approximation of order ``pade_order`` everywhere on
this route, the time response included (the dense `DelayedLoop` integrates
the exact delay): compare with ``DelayedLoop.time_response(...,
exact_delay=False)``. (A modal filter, static, has a loop of its own on
the modal route: `implemented.modal_filter_loop`, the dense loop on the
evaluation modes, as for full-state feedback.)

With ``force_limit=`` the loop is a `ModalSaturatedLoop`: the banks act on
the m forces (clipping does not commute with P), the signal entering the
actuators (after the Pade delay) is clipped, and time responses run the
fixed-step scheme of modalctl/loop/saturation.py on the decoupled core and
blocks, the clipping deficit an extra input through the actuators' input
(`_implemented_terms`' ``Xd``, ``Vd``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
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
from .kernels import foh, foh_companion
from .plant import output_names
from .saturation import (FixedStep, batch_inputs as _batch_inputs, bounded_states,
                         default_substeps, fastest_rate, grid as _grid, integrate,
                         record_inputs as _inputs, time_saturated)

__all__ = ["ModalImplementedLoop", "ModalSaturatedLoop", "modal_implemented_loop",
           "modal_route", "wants_modal", "command_rate"]


@dataclass(frozen=True, eq=False)
class ModalImplementedLoop(ModalEstimatorLoop):
    """A `ModalEstimatorLoop` with actuator dynamics and a Pade delay in its core.

    Outputs as `ModalEstimatorLoop`'s plus ``u_cmd[j]`` (the commanded
    force, N); ``u[j]`` is the force applied. States ``q[j]``, ``dq[j]``
    of the evaluation modes, then the estimator's, the Pade states
    ``xd[i]`` and the actuator states ``xa[i]``.

    Attributes
    ----------
    delay : float
        The delay (s), 0 for none.
    pade_order : int
    delay_approximation : str
        ``"Pade order k"`` (time responses included), or ``"none"``.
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

    def __repr__(self) -> str:
        st, N = self.structure, self.n_modes
        est = self.estimator
        return (f"ModalImplementedLoop({self.controller.kind} with {est.kind} "
                f"({est.sensors.p} sensors), actuators, delay {self.delay:g} s "
                f"({self.delay_approximation}), n={st.n} DOFs, {N} of {st.n} modes, "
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
    parts.update(_implemented_terms(estimator, controller, parts["P"], modal_space,
                                    actuator, delay, pade_order,
                                    *loop._plant_rows(list(sens.channels))))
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
                       delay: float, pade_order: int, Cq, Cv, Cu, dg) -> dict:
    """The parts of the dense states x = [x_c; x_d; x_a] (module docstring).

    The delay and actuator bank acts on b, the command in the loop's force
    coordinates v (u = -P v): with the same SISO actuator on every channel
    and R <= m, on the R modal commands b = G x_c (u_cmd = -P b; the bank
    is diagonal and identical, so it commutes with P, and the
    block-triangular coupling of MIMSC survives), else on b = -u_cmd with
    P = I. The bank's output is v. The sensor rows are y = Cq q + Cv q' -
    Cu v + dg a_g + n (`_plant_rows`).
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
    V = Da @ S                                          # v = V x, u = -P v
    V[:, a_] += Ca
    Ax = np.zeros((nx, nx))
    Ax[c_, c_] = Ac
    Ax[c_] -= (By @ Cu + Bu @ P) @ V
    Ax[d_, d_] = Ad
    Ax[d_] += Bd @ Bx
    Ax[a_, a_] = Aa
    Ax[a_] += Ba @ S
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
    `saturation.default_substeps` (a Pade delay's poles are left out: the
    deficit enters after the delay).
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

    The signal entering each actuator (the command after the Pade delay) is
    clipped to the limits; the loop is nonlinear (`is_linear` False). Its
    time responses run the fixed-step scheme of modalctl/loop/saturation.py
    on the modal loop's small state (the dense core and the 2x2 blocks of
    the N evaluation modes, decoupled as in `ModalEstimatorLoop`), the
    clipping deficit entering through the actuators' input: exact while no
    channel saturates, global error O(h^2) in the step h (the record step /
    `substeps`); the states of first-order actuators are projected onto
    their exact bound after every step (`saturation.bounded_states`), so
    their forces stay within the limits at every sample. The actuator
    banks act on the m forces (clipping does not commute with the
    modal-space bank). `poles`, `frequency_response`,
    `h2_norm` and `to_statespace` are the unsaturated loop's (`linear`) and
    warn `SaturationWarning`. ``time_saturated`` (s) counts the time each
    clipped signal (the delayed command) spent beyond its limit.

    Parameters
    ----------
    linear : ModalImplementedLoop
        The loop without the limits (built per actuator).
    limits : (m,) array_like
        Force limits (N).
    command_rate : float
        omega_c (rad/s) of `saturation.default_substeps`.
    substeps : int, optional
        Internal steps per record step (default from `command_rate`).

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
        if "parts" in self._cache:
            return self._cache["parts"]
        lin = self.linear
        p = lin._parts
        dec = lin._decoupling
        core, drv = p["core_idx"], p["drv"]
        W, Vd, Xd = p["W"], p["Vd"], p["Xd"]
        ncm = core.size
        nx = p["Ax"].shape[0]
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
        out = dict(Bd=Bd, beta=beta, Cc=np.hstack([Cc, Cbq, Cbv]), nx=nx, m=m)
        self._cache["parts"] = out
        return out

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
            lin = self.linear
            p = lin._parts
            dec = lin._decoupling
            dp = self._deficit_parts()
            drv = p["drv"]
            nw = dec["B"].shape[1]
            Bcore = np.hstack([dec["B"], dp["Bd"]])
            nc = Bcore.shape[0]
            if nc:
                Ad, B0, B1 = foh(p["A_core"], Bcore, h)
            else:
                Ad, B0, B1 = np.zeros((0, 0)), np.zeros((0, Bcore.shape[1])), \
                    np.zeros((0, Bcore.shape[1]))
            beta = np.concatenate([dec["beta"], dp["beta"]], axis=2)
            nd, ni = drv.size, beta.shape[2]
            G0b, G1b = np.zeros((2 * nd, ni)), np.zeros((2 * nd, ni))
            P00 = P01 = P10 = P11 = np.zeros((nd, 1))
            if nd:
                for j in range(ni):
                    Phi, g0, g1 = foh_companion(p["a"][drv], p["c"][drv], beta[:, :, j],
                                                h)
                    G0b[:nd, j], G0b[nd:, j] = g0[:, 0], g0[:, 1]
                    G1b[:nd, j], G1b[nd:, j] = g1[:, 0], g1[:, 1]
                P00, P01 = Phi[:, 0, 0, None], Phi[:, 0, 1, None]
                P10, P11 = Phi[:, 1, 0, None], Phi[:, 1, 1, None]

            def step(X):
                xc, xq, xv = X[:nc], X[nc:nc + nd], X[nc + nd:]
                return np.concatenate([Ad @ xc, P00 * xq + P01 * xv, P10 * xq + P11 * xv])

            self._cache[key] = FixedStep(h, step, np.vstack([B0, G0b]),
                                         np.vstack([B1, G1b]), dp["Cc"],
                                         np.zeros((dp["m"], nw)), self._bounded())
        return self._cache[key]

    def _output_rows(self, labels) -> tuple:
        """(C (k, nx), Dw (k, 1 + p), Dd (k, m)) of the outputs on the decoupled state."""
        lin = self.linear
        C_core, Cbq, Cbv, dg, dn = lin._decoupled_rows(labels)
        sens = lin.estimator.sensors
        m = self._deficit_parts()["m"]
        Dd = np.zeros((len(labels), m))
        rest = [k for k, s in enumerate(labels) if not s.startswith("u_cmd[")]
        if rest:
            phys = [sens.channels[int(labels[k][2:-1])] if labels[k].startswith("y[")
                    else labels[k] for k in rest]
            Cu = lin._plant_rows(phys)[2]
            Dd[rest] = -Cu @ lin._parts["Vd"]       # the outputs read v = ... + Vd d
        return np.hstack([C_core, Cbq, Cbv]), np.hstack([dg[:, None], dn]), Dd

    def _run(self, t, W: np.ndarray, labels) -> tuple:
        """Outputs (runs, k, nt) and the unclipped signals (runs, m, nt)."""
        t, h = _grid(t)
        lin = self.linear
        runs, nt = W.shape[0], t.size
        full = np.zeros((runs, len(lin.all_inputs), nt))
        full[:, lin._input_columns()] = W
        C, Dw, Dd = self._output_rows(labels)
        lim = self.force_limit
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
        from .batched import BatchResponse
        t, _ = _grid(t)
        W = _batch_inputs(inputs, len(self.input_labels), t.size)
        labels = self.resolve_outputs(outputs)
        Y, Uc, h = self._run(t, W, labels)
        return BatchResponse(t, Y, tuple(labels), time_saturated(Uc, self.force_limit, h))

