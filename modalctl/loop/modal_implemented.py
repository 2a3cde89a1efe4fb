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
exact_delay=False)``. Force limits and modal filters are not on this route
yet (NotImplementedError).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from .._core import config
from .._core.exceptions import StabilityWarning
from .._core.signals import signal_names
from .actuators import actuator_bank, delay_bank
from .compensator import compensator_matrices
from .estimators import KalmanFilter, estimator_labels
from .modal_closed_loop import _static_correction, _summary
from .modal_estimator_loop import (ModalEstimatorLoop, _resolve_with_sensors, _split,
                                   _terms, build_modal_estimator_loop, extra_group)
from .plant import output_names

__all__ = ["ModalImplementedLoop", "modal_implemented_loop", "modal_route"]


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
        items = [outputs] if isinstance(outputs, str) else list(outputs)
        m = self.structure.m
        labels: list = []
        for item in items:
            group = extra_group(item, "u_cmd", m, "a command output")
            labels.extend(group if group is not None else _resolve_with_sensors(
                [item], self.structure.n, m, self.estimator.sensors.p))
        return tuple(labels)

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


def modal_implemented_loop(structure, controller, estimator, *, actuator=None,
                           delay: float = 0.0, pade_order: int = 5,
                           n_modes: int | None = None,
                           outputs: str | Sequence[str] | None = None,
                           static_correction: bool = True, name: str | None = None,
                           stacklevel: int = 2) -> ModalImplementedLoop:
    """The modal route of `closed_loop` with an estimator, actuators and a delay.

    Raises
    ------
    NotImplementedError
        For a modal filter (only a Kalman filter is on this route).

    Warns
    -----
    StabilityWarning
        If the loop (with the Pade delay) is not asymptotically stable.
    """
    if not isinstance(estimator, KalmanFilter):
        raise NotImplementedError("the modal route of a loop with actuator or delay "
                                  "takes a Kalman filter only: use method='direct'")
    # The estimator loop checks every argument and picks N and the outputs;
    # its parts are then rebuilt with the applied forces as the coupling.
    base = build_modal_estimator_loop(structure, controller, estimator, n_modes=n_modes,
                                      outputs=None, static_correction=static_correction,
                                      name=name, stacklevel=stacklevel + 1,
                                      assemble=False)
    n, m = structure.n, structure.m
    sens = estimator.sensors
    mm = base.modal_model
    if outputs is None:
        labels = tuple(output_names(n, m)) if n <= config.get("all_modes_limit") else \
            (f"z[{n - 1}]", f"v[{n - 1}]", f"a[{n - 1}]", "drift[0]", "u[0]")
        labels = labels + tuple(signal_names("u_cmd", m)) + tuple(sens.labels)
    else:
        labels = None
    siso = actuator is None or getattr(actuator, "ninputs", 1) == 1
    modal_space = siso and controller.n_controlled <= m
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
    return dict(Vq=np.zeros((r, N)), Vv=np.zeros((r, N)), Vx=V, Vg=np.zeros(r),
                Vn=np.zeros((r, p)), Oq=Oq, Ov=Ov, Ax=Ax, Og=Og, On=On,
                Ucmd=-P @ Bx, nxd=nd, nxa=na)


def wants_modal(structure, controller, estimator, method: str, modal_options: bool,
                limits) -> bool:
    """Whether `closed_loop` takes the modal route for these implementation effects.

    ``"modal"`` or a modal option asks for it; ``"auto"`` picks it for a
    Kalman filter without force limits above config ``interconnect_limit``
    DOFs (100): the dense loop has 2n + 2k + m (actuator + Pade order)
    states (at 100 DOFs with an actuator at every floor the modal route
    already builds 65 times faster, see benchmarks/RESULTS.md).
    """
    if method == "modal" or modal_options:
        return True
    if method != "auto" or estimator is None or limits is not None \
            or not isinstance(estimator, KalmanFilter):
        return False
    return structure.n > config.get("interconnect_limit")


def modal_route(structure, controller, estimator, *, method, modal_options, limits,
                actuator, delay, pade_order, n_modes, outputs, static_correction, name):
    """`modal_implemented_loop` where `wants_modal`, else None (the dense route).

    Raises
    ------
    NotImplementedError
        When the modal route is asked for without an estimator or with
        force limits.
    """
    if controller is None or not wants_modal(structure, controller, estimator, method,
                                             modal_options, limits):
        return None
    if estimator is None or limits is not None:
        raise NotImplementedError(
            "the modal route of a loop with actuator, delay or force_limit takes "
            "an estimator (Kalman filter) and no force_limit: use method='direct'")
    if delay > 0:
        delay_bank(delay, 1, order=pade_order)        # check the order up front
    return modal_implemented_loop(structure, controller, estimator, actuator=actuator,
                                  delay=delay, pade_order=pade_order, n_modes=n_modes,
                                  outputs=outputs, static_correction=static_correction,
                                  name=name, stacklevel=5)
