"""Continuous-time implementation effects: actuator dynamics, a delay, force limits.

`closed_loop` hands a loop with ``actuator=``, ``delay=`` or ``force_limit=``
to `implemented_loop`. The controller (full-state feedback, or its
output-feedback compensator with an estimator) commands ``u_cmd[j]``; the
command passes the common delay, is clipped to the force limits and drives
the actuators, whose outputs ``u[j]`` are the forces applied to the
structure (and fed to the estimator). Clipping is memoryless and the delay
pure, so clipping before or after the delay is the same.

Everything is built from one open system H, the loop cut at the actuator
inputs: inputs ``[s; w]`` (s the signal entering the actuators, w = ag and
any sensor noise), state ``[structure; actuators; compensator]``, outputs
``[o; u_cmd]``. Closing s = u_cmd gives the linear loop, s = Pade(u_cmd) the
LTI analysis model of a delay, s = clip(u_cmd(t - delay)) the simulated one.

Time simulation (from rest, the ground motion linear between its samples):

- linear, no delay: `control.forced_response` of the loop (exact);
- a delay (linear or force-limited): the delay differential equation by the
  method of steps on the record's grid, sub-divided so that the step h is at
  most the delay: on each step the delayed command is the linear
  interpolant of the computed commands (clipped at the nodes), the step is
  split at the delay fraction and each part integrated exactly. The
  interpolation is the only approximation: global error O(h^2);
- force limits, no delay: the fixed-step scheme of modalctl/loop/saturation.py
  shared by every saturated loop: the unsaturated loop's exact
  first-order-hold propagator (one matrix exponential per step length,
  cached) driven by the clipping deficit d = clip(u_cmd) - u_cmd through
  the actuators' input columns, d held linear over each step with its end
  value implicit. Exact while no channel saturates (a limit above the peak
  force gives the linear response to round-off), global error O(h^2) in
  the step h = record step / ``substeps`` (local O(h^2) at entries into and
  exits from the limits); the states of first-order actuators projected
  onto their exact bound after every step, so their forces stay within the
  limits. `SaturatedLoop.batch_response` runs many records at once on the
  same code.

Both schemes cost O(N^2) per step for the N states of the dense loop (a
matrix-vector product; one matrix exponential per step length up front).

The modal route of full-state feedback and of a modal filter (both static:
`modal_fullstate_saturated`, `modal_filter_loop`) builds the same H on the
N evaluation modes instead of the n DOFs (states q, q' and the actuators'),
so these loops are the same classes with the same schemes: the exact delay
and the fixed-step clipping for free. (A Kalman filter's modal route is
`modal_implemented_loop`.)
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from functools import partial
from types import SimpleNamespace
from typing import Any, Sequence

import control as ct
import numpy as np
import scipy.linalg as sla

from .._core import config
from .._core.exceptions import SaturationWarning, StabilityWarning
from .._core.signals import signal_names
from .actuators import (DEFAULT_PADE_ORDER, actuated_plant, actuator_bank, check_delay,
                        delay_bank)
from .compensator import compensator_matrices, output_feedback
from .estimators import KalmanFilter, check_estimator, estimator_labels
from .interface import StateSpaceLoop, expand_names, statespace_h2_norm, unstable_message
from .kernels import delay_grid, internal_inputs, method_of_steps
from .plant import output_names, plant
from .saturation import (batch_inputs as _batch_inputs, bounded_states, default_substeps,
                         fixed_step, grid as _grid, integrate, record_inputs as _inputs,
                         time_saturated)
from .sensors import check_sensors

__all__ = ["implemented_loop", "SaturatedLoop", "DelayedLoop", "check_force_limit",
           "saturated_step", "modal_fullstate_saturated", "modal_filter_loop"]


def check_force_limit(force_limit: Any, m: int) -> np.ndarray:
    """Force limits (N) as an (m,) array: one value for every actuator or one each.

    Raises
    ------
    TypeError
        If the limits are not numbers.
    ValueError
        If a limit is not > 0 (inf is allowed: no limit) or their number is
        neither 1 nor m.
    """
    if force_limit is None or isinstance(force_limit, (bool, str)) \
            or np.iscomplexobj(force_limit):
        raise TypeError(f"force_limit must be a force in N (one value or one per "
                        f"actuator), got {force_limit!r}")
    try:
        arr = np.array(force_limit, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"force_limit must be a force in N (one value or one per "
                        f"actuator), got {force_limit!r}") from None
    if arr.ndim > 1 or arr.size not in (1, m):
        raise ValueError(f"force_limit must be one value or one per actuator ({m}), "
                         f"got shape {arr.shape}")
    bad = np.flatnonzero(np.isnan(arr.ravel()) | (arr.ravel() <= 0))
    if bad.size:
        raise ValueError(f"force_limit must be > 0 N, got {arr.ravel()[bad[0]]}")
    return np.broadcast_to(arr.ravel(), (m,)).astype(float)


# ----------------------------------------------------------------------
# the loop cut at the actuator inputs
# ----------------------------------------------------------------------
class _OpenLoop:
    """H: inputs [s (m); w (nw)], state X, outputs [o; u_cmd (m)] (matrices)."""

    def __init__(self, A, B, C, D, m, o_labels, w_labels, state_labels):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.m, self.o_labels, self.w_labels = m, o_labels, w_labels
        self.state_labels = state_labels

    @property
    def no(self) -> int:
        return len(self.o_labels)

    def split(self):
        m, no = self.m, self.no
        return (self.B[:, :m], self.B[:, m:], self.C[:no], self.C[no:],
                self.D[:no, :m], self.D[:no, m:], self.D[no:, :m], self.D[no:, m:])


def _open_loop(structure, controller, estimator, actuator) -> _OpenLoop:
    """H of the structure, actuators and controller (or compensator), cut at s.

    The plant driven through the actuators (`actuated_plant`, command inputs
    s) feeds the controller's measurements (z, v; or y and the applied u);
    H's outputs are the plant's, then the controller's command u_cmd.
    """
    n, m = structure.n, structure.m
    sens = estimator.sensors if estimator is not None else None
    G = actuated_plant(plant(structure, sensors=sens), m, actuator, 0.0,
                       commands="u_act")
    Ag, Bg, Cg, Dg = (np.asarray(x, dtype=float) for x in (G.A, G.B, G.C, G.D))
    if estimator is None:
        K = controller.feedback_block(outputs="u_cmd")
        meas = np.arange(2 * n)                       # z, v
    else:
        K = output_feedback(controller, estimator, outputs="u_cmd", applied="u")
        p = len(sens.labels)
        no = G.noutputs
        meas = np.arange(no - m - p, no)              # y then u (the last rows)
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in (K.A, K.B, K.C, K.D))
    Cm, Dm = Cg[meas], Dg[meas]
    ng, nc = Ag.shape[0], Ac.shape[0]
    A = np.block([[Ag, np.zeros((ng, nc))], [Bc @ Cm, Ac]])
    B = np.vstack([Bg, Bc @ Dm])
    C = np.block([[Cg, np.zeros((Cg.shape[0], nc))], [Dc @ Cm, Cc]])
    D = np.vstack([Dg, Dc @ Dm])
    states = list(G.state_labels) + (estimator_labels(estimator) if estimator is not None
                                     else [])
    return _OpenLoop(A, B, C, D, m, list(G.output_labels), list(G.input_labels[m:]),
                     states)


def _close(H: _OpenLoop, Af, Bf, Cf, Df):
    """(A, B, C, D) of H with s = F(u_cmd), F = (Af, Bf, Cf, Df); outputs [o; u_cmd].

    s = Cf xf + Df u_cmd with u_cmd = Cu X + Dus s + Duw w is solved for s
    (I - Df Dus must be invertible).
    """
    Bs, Bw, Co, Cu, Dos, Dow, Dus, Duw = H.split()
    m = H.m
    E = np.eye(m) - Df @ Dus
    Sx = np.linalg.solve(E, Df @ Cu)
    Sf = np.linalg.solve(E, Cf)
    Sw = np.linalg.solve(E, Df @ Duw)
    # u_cmd = Ux X + Uf xf + Uw w
    Ux, Uf, Uw = Cu + Dus @ Sx, Dus @ Sf, Duw + Dus @ Sw
    A = np.block([[H.A + Bs @ Sx, Bs @ Sf], [Bf @ Ux, Af + Bf @ Uf]])
    B = np.vstack([Bw + Bs @ Sw, Bf @ Uw])
    C = np.vstack([np.hstack([Co + Dos @ Sx, Dos @ Sf]), np.hstack([Ux, Uf])])
    D = np.vstack([Dow + Dos @ Sw, Uw])
    return A, B, C, D


def _loop_outputs(H: _OpenLoop):
    """Row order of the loop's outputs within [o; u_cmd] and their names.

    o is z, v, a, drift, (y), u; the loop gives z, v, a, drift, u, u_cmd, (y).
    """
    o = H.o_labels
    m = H.m
    base = [k for k, s in enumerate(o) if not s.startswith(("y[", "u["))]
    y = [k for k, s in enumerate(o) if s.startswith("y[")]
    u = [k for k, s in enumerate(o) if s.startswith("u[")]
    order = base + u + list(range(len(o), len(o) + m)) + y
    names = [o[k] for k in base + u] + signal_names("u_cmd", m) + [o[k] for k in y]
    return np.array(order, dtype=int), names


# ----------------------------------------------------------------------
# time integration
# ----------------------------------------------------------------------
def _foh(A, B, h):
    """Phi, G0, G1 with x(h) = Phi x0 + G0 u0 + G1 u1 for u linear over [0, h]."""
    nx, nu = A.shape[0], B.shape[1]
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx] = A * h
    M[:nx, nx:nx + nu] = B * h
    M[nx:nx + nu, nx + nu:] = np.eye(nu)
    E = sla.expm(M)
    Phi, G1, G2 = E[:nx, :nx], E[:nx, nx:nx + nu], E[:nx, nx + nu:]
    return Phi, G1 - G2, G2


def _simulate_delay(H: _OpenLoop, delay: float, limits, t, W, substeps: int | None):
    """The delay differential equation by the method of steps (see the module).

    Returns the outputs [o; u_cmd] at the times t and the applied-side
    signal s (the delayed, clipped command).
    """
    t, h = _grid(t)
    nt, m, nx = t.size, H.m, H.A.shape[0]
    Bs, Bw, Co, Cu, Dos, Dow, Dus, Duw = H.split()
    if h == 0:
        return np.vstack([Dow @ W, Duw @ W]), np.zeros((m, 1))
    p, hi, N, f = delay_grid(h, delay, substeps)
    B = np.hstack([Bs, Bw])
    parts = [(_foh(H.A, B, f * hi) if f > 0 else None), _foh(H.A, B, (1 - f) * hi)]
    state = {"X": np.zeros((nx, 1))}
    Xrec = np.zeros((nx, nt))
    Srec = np.zeros((m, nt))

    def advance(part, s0, w0, s1, w1):
        Phi, G0, G1 = parts[part]
        state["X"] = Phi @ state["X"] + G0 @ np.vstack([s0, w0]) + G1 @ np.vstack([s1, w1])

    def command(k, s, w):
        return Cu @ state["X"] + Dus @ s + Duw @ w

    def record(j, s):
        Xrec[:, j], Srec[:, j] = state["X"][:, 0], s[:, 0]

    method_of_steps(advance, command, internal_inputs(W[None], p), N, f, limits, m, p,
                    record)
    Y = np.vstack([Co @ Xrec + Dos @ Srec + Dow @ W, Cu @ Xrec + Dus @ Srec + Duw @ W])
    return Y, Srec


def saturated_step(H: _OpenLoop, h: float):
    """The fixed step (`saturation.fixed_step`) of H closed with s = u_cmd + d.

    The unsaturated loop (s = u_cmd) driven by w and the clipping deficit d
    through the actuators' input columns Bs. Where the command reads s at
    the same instant (Dus != 0: a modal loop's static correction with an
    actuator that has feed-through, or none) u_cmd = E^-1 (Cu X + Duw w +
    Dus d), E = I - Dus, so s = E^-1 (Cu X + Duw w) + E^-1 d and the
    deficit reaches the command directly (`FixedStep.Dd` = E^-1 Dus); the
    dense loops have Dus = 0 (see `implemented_loop`).
    """
    Bs, Bw, Co, Cu, Dos, Dow, Dus, Duw = H.split()
    bounded = bounded_states(H.A, Bs, Bw)
    if not np.any(Dus):
        return fixed_step(H.A + Bs @ Cu, Bw + Bs @ Duw, Bs, Cu, Duw, h, bounded)
    Ei = np.linalg.inv(np.eye(H.m) - Dus)
    Cc, Dc, Bd = Ei @ Cu, Ei @ Duw, Bs @ Ei
    return fixed_step(H.A + Bs @ Cc, Bw + Bs @ Dc, Bd, Cc, Dc, h, bounded, Ei @ Dus)


# ----------------------------------------------------------------------
# the loops
# ----------------------------------------------------------------------
class DelayedLoop(StateSpaceLoop):
    """A linear loop with a delay at the actuators: LTI by Pade, simulated exactly.

    A `StateSpaceLoop` whose matrices hold the Pade approximation of order
    `pade_order` of the delay (states ``xd[i]``), so that `poles`, frequency
    responses, H2 norms and every python-control function see that rational
    model; `time_response` (hence `simulate`) integrates the delay
    differential equation with the exact delay (method of steps on the
    record's grid, global error O(h^2), see modalctl/loop/implemented.py).
    Indexing (and `select`, `to_statespace` with outputs) returns a plain
    `StateSpaceLoop` of the Pade model; `time_response` takes `outputs`
    itself and keeps the exact delay.

    Parameters
    ----------
    *args, **kwargs
        As for `StateSpaceLoop`; `closed_loop` builds it (with ``delay=``)
        and sets the attributes below.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1), delay=0.01)
    >>> cl.delay_approximation, cl.nstates
    ('Pade order 5', 42)

    Attributes
    ----------
    delay : float
        The delay (s).
    pade_order : int
    delay_approximation : str
        How the LTI model represents the delay, e.g. ``"Pade order 5"``.
    """

    def poles(self) -> np.ndarray:
        """Poles (rad/s) of the Pade approximation of the delayed loop."""
        return super().poles()

    def __str__(self) -> str:
        return (super().__str__() + f"\nDelay: {self.delay:g} s at the actuators, "
                f"{self.delay_approximation} in these matrices and the poles (exact "
                f"in time_response)")

    def time_response(self, t, inputs, outputs=None, *, substeps: int | None = None,
                      exact_delay: bool = True) -> ct.TimeResponseData:
        """Response from rest with the exact delay (or the Pade model).

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        inputs : array_like
            (ninputs, nt), or (nt,) for one input.
        outputs : str or sequence of str, optional
        substeps : int, optional
            Internal steps per record step (default: the fewest that make
            the internal step at most the delay).
        exact_delay : bool, optional
            False: `control.forced_response` of the Pade model.
        """
        if not exact_delay:
            return super().time_response(t, inputs, outputs)
        H = self._open
        t = np.asarray(t, dtype=float)
        W = _inputs(inputs, len(self.input_labels), t.size)
        Y, _ = _simulate_delay(H, self.delay, None, t, W, substeps)
        return _response(self.output_labels, self.input_labels, self.name, t, W,
                         Y[self._order], outputs)


def _response(names, inputs, name, t, W, Y, outputs, **extra) -> ct.TimeResponseData:
    """A TimeResponseData of the outputs `outputs` (default all) of Y (rows `names`)."""
    names = list(names)
    if outputs is not None:
        chosen = expand_names(outputs, names, "outputs")
        idx = [names.index(s) for s in chosen]
        Y, names = Y[idx], chosen
    response = ct.TimeResponseData(t, Y, inputs=W, output_labels=names,
                                   input_labels=list(inputs),
                                   sysname=str(name or ""), squeeze=False)
    for key, value in extra.items():
        setattr(response, key, value)
    return response


class LimitedLoopLabels:
    """What the force-limited loops (`SaturatedLoop`, the sampled
    `SampledSaturatedLoop`) share: their labels default to those of the
    unsaturated loop `linear`, and the analyses of that loop warn."""

    #: How `_warn` names the loop ("the sampled loop" for a sampled one).
    _noun = "the loop"

    @property
    def input_labels(self) -> list:
        return list(self._inputs) if self._inputs is not None \
            else list(self.linear.input_labels)

    @property
    def output_labels(self) -> list:
        return list(self._outputs) if self._outputs is not None \
            else list(self.linear.output_labels)

    def _warn(self, what: str) -> None:
        warnings.warn(f"{what} of {self._noun} without its force limits (clipping is "
                      f"nonlinear and not part of it); simulate shows the effect of "
                      f"the limits", SaturationWarning, stacklevel=3)


class SaturatedLoop(LimitedLoopLabels):
    """A loop with force limits: the command is clipped before the actuators.

    Nonlinear (`is_linear` is False). `time_response` (and `simulate`) and
    `batch_response` integrate the clipped loop: without a delay by the
    fixed-step scheme of modalctl/loop/saturation.py (the unsaturated
    loop's exact propagator driven by the clipping deficit: exact while no
    channel saturates, global error O(h^2), h the record step /
    `substeps`); with a delay by the method of steps (global error
    O(h^2)). The response has ``time_saturated``, the time (s) each
    command spent beyond its limit. `poles`, `frequency_response`,
    `h2_norm` and `to_statespace` are those of the unsaturated loop
    `linear` and warn `SaturationWarning`.

    The signal entering the actuators is the clipped command at every
    step's end (between the ends it may leave the limits by the scheme's
    O(h^2) error); the state of a first-order actuator
    (`first_order_actuator`, or any first-order lag of one channel) is
    projected onto its exact bound after every step, so its applied force
    stays within the limits at every sample to round-off (without a delay;
    with one the method of steps interpolates clipped values, within the
    limits). A user's LTI actuator of higher order may overshoot them.

    Parameters
    ----------
    linear : StateSpaceLoop
        The loop without the limits.
    open_loop : _OpenLoop
        The loop cut at the actuator inputs (built by `closed_loop`).
    order : ndarray of int
        Row order of the outputs.
    limits : (m,) array_like
        Force limits (N).
    delay : float
        The delay (s), 0 for none.
    name : str, optional
    substeps : int, optional
        Integration steps per record step.
    outputs, inputs : sequence of str, optional
        The outputs computed and the inputs driven (the others held at
        zero), see `select`.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> loop = modalctl.closed_loop(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1),
    ...                             actuator=modalctl.first_order_actuator(0.01),
    ...                             force_limit=2e4)
    >>> gm = modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)
    >>> r = modalctl.simulate(loop, gm)
    >>> loop.is_linear, bool(abs(r.group("u")).max() <= 2e4 * (1 + 1e-9))
    (False, True)
    >>> r.time_saturated.shape
    (6,)

    Attributes
    ----------
    linear : StateSpaceLoop
        The loop without the limits (a `DelayedLoop` with a delay).
    force_limit : (m,) ndarray
        The limits (N).
    substeps : int or None
        Internal steps per record step (None: without a delay
        `saturation.default_substeps` of `command_rate`, with one the
        fewest that make the step at most the delay).
    command_rate : float
        omega_c (rad/s), the fastest pole of the actuators and the
        compensator: the default internal step is at most
        ``saturation.STEP_RATE / command_rate``.
    """

    is_linear = False
    modal_model = None
    dt = 0
    command_rate = 0.0

    def __init__(self, linear: StateSpaceLoop, open_loop: _OpenLoop, order, limits,
                 delay: float, *, name: str = "", substeps: int | None = None,
                 outputs: Sequence[str] | None = None,
                 inputs: Sequence[str] | None = None):
        self.linear = linear
        self._open = open_loop
        self._order = order
        self.force_limit = np.asarray(limits, dtype=float)
        self.force_limit.flags.writeable = False
        self.delay = float(delay)
        self.name = name
        self.substeps = substeps
        self._outputs = list(outputs) if outputs is not None else None
        self._inputs = list(inputs) if inputs is not None else None
        if getattr(linear, "sensors", None) is not None:
            self.sensors = linear.sensors

    def __repr__(self) -> str:
        return (f"SaturatedLoop({self.name!r}: {len(self.output_labels)} outputs, "
                f"force limits {np.array2string(self.force_limit, precision=4)} N"
                + (f", delay {self.delay:g} s" if self.delay else "") + ")")

    def poles(self) -> np.ndarray:
        """Poles (rad/s) of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the poles are those")
        return self.linear.poles()

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The unsaturated loop's (no warning: the stability check of `simulate`)."""
        if max_states is not None and self.linear.nstates > max_states:
            return None
        if self._pole is None:
            self._pole = (self.linear.unstable_pole(),)
        return self._pole[0]

    def resolve_outputs(self, outputs=None) -> tuple:
        if outputs is None:
            return tuple(self.output_labels)
        return tuple(expand_names(outputs, self.output_labels, "outputs"))

    def select(self, outputs, inputs=None) -> "SaturatedLoop":
        """The loop with the chosen outputs, driven by the chosen inputs only.

        The loop is nonlinear: the inputs left out are held at zero (it is
        not a part of a superposition).
        """
        ins = None if inputs is None else expand_names(inputs, self.input_labels,
                                                       "inputs")
        sub = SaturatedLoop(self.linear, self._open, self._order, self.force_limit,
                            self.delay, name=self.name, substeps=self.substeps,
                            outputs=list(self.resolve_outputs(outputs)), inputs=ins)
        sub._pole = self._pole
        sub.command_rate = self.command_rate
        return sub

    def to_statespace(self, outputs=None) -> ct.StateSpace:
        """The unsaturated loop (warns `SaturationWarning`)."""
        self._warn("this is the state-space model")
        return self._linear_part(outputs)

    def _linear_part(self, outputs) -> ct.StateSpace:
        return self.linear.select(list(self.resolve_outputs(outputs)), self.input_labels)

    def frequency_response(self, omega, *args, outputs=None):
        """Of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the frequency response is that")
        return ct.frequency_response(self._linear_part(outputs), omega, *args)

    def h2_norm(self, outputs=None) -> float:
        """Of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the H2 norm is that")
        return statespace_h2_norm(self._linear_part(outputs))

    def _full_inputs(self, W: np.ndarray) -> np.ndarray:
        """(..., ninputs, nt) on the selected inputs -> all inputs (others zero)."""
        if self._inputs is None:
            return W
        full = list(self.linear.input_labels)
        out = np.zeros(W.shape[:-2] + (len(full), W.shape[-1]))
        out[..., [full.index(s) for s in self._inputs], :] = W
        return out

    def _step(self, h: float):
        """The cached fixed step of the internal grid (h the internal step)."""
        cache = self.__dict__.setdefault("_steps", {})
        if h not in cache:
            cache.clear()                              # one step length at a time
            cache[h] = saturated_step(self._open, h)
        return cache[h]

    def _run(self, t, W: np.ndarray):
        """Outputs (runs, nall, nt) in the loop's row order and the commands."""
        t, h = _grid(t)
        H = self._open
        Bs, Bw, Co, Cu, Dos, Dow, Dus, Duw = H.split()
        runs, nt, m = W.shape[0], t.size, H.m
        if self.delay > 0:
            Y = np.stack([_simulate_delay(H, self.delay, self.force_limit, t, W[r],
                                          self.substeps)[0] for r in range(runs)])
            return Y[:, self._order], Y[:, -m:], h
        if h == 0:
            Uc = np.einsum("ij,rjt->rit", Duw, W)
            X = np.zeros((nt, H.A.shape[0], runs))
        else:
            p = default_substeps(h, self.command_rate) if self.substeps is None \
                else int(self.substeps)
            X, Uc = integrate(self._step(h / p), self.force_limit, W, p)
        S = np.clip(Uc, -self.force_limit[:, None], self.force_limit[:, None])
        Yo = np.einsum("ij,tjr->rit", Co, X) + np.einsum("ij,rjt->rit", Dos, S) \
            + np.einsum("ij,rjt->rit", Dow, W)
        Y = np.concatenate([Yo, Uc], axis=1)
        return Y[:, self._order], Uc, h

    def time_response(self, t, inputs, outputs=None) -> ct.TimeResponseData:
        """Response of the clipped loop from rest at the equally spaced times `t` (s).

        The run of `batch_response` with one record (the same code).

        Returns
        -------
        control.TimeResponseData
            ``.y`` of shape (n_outputs, nt), and ``.time_saturated``, an
            (m,) array: the time (s) each command ``u_cmd[j]`` exceeded its
            limit (the commands linear between samples).
        """
        t, h = _grid(t)
        given = _inputs(inputs, len(self.input_labels), t.size)
        Y, Uc, h = self._run(t, self._full_inputs(given)[None])
        ts = time_saturated(Uc[0], self.force_limit, h)
        chosen = outputs if outputs is not None else self._outputs
        return _response(self.linear.output_labels, self.input_labels, self.name, t,
                         given, Y[0], chosen, time_saturated=ts)

    def batch_response(self, t, inputs, outputs=None):
        """Responses of the clipped loop to a batch of input histories at once.

        Parameters
        ----------
        t : (nt,) array_like
            Equally spaced times (s).
        inputs : (runs, ninputs, nt) array_like
            One history per run, rows in `input_labels` order.
        outputs : str or sequence of str, optional
            Default the loop's outputs.

        Returns
        -------
        modalctl.loop.batched.BatchResponse
            Run r equals ``time_response(t, inputs[r])`` to round-off;
            ``time_saturated`` has shape (runs, m).

        Raises
        ------
        ValueError
            If `t` is not an equally spaced grid or `inputs` has the wrong
            shape.
        """
        from .batched import BatchResponse
        t, h = _grid(t)
        W = _batch_inputs(inputs, len(self.input_labels), t.size)
        Y, Uc, h = self._run(t, self._full_inputs(W))
        names = list(self.linear.output_labels)
        chosen = outputs if outputs is not None else self._outputs
        labels = names if chosen is None else expand_names(chosen, names, "outputs")
        Y = Y[:, [names.index(s) for s in labels]]
        return BatchResponse(t, Y, tuple(labels), time_saturated(Uc, self.force_limit, h))


# ----------------------------------------------------------------------
# the constructor
# ----------------------------------------------------------------------
def implemented_loop(structure, controller, *, estimator=None, actuator=None,
                     delay=None, pade_order: int = DEFAULT_PADE_ORDER,
                     force_limit=None, method: str = "auto", name: str | None = None,
                     modal_options: bool = False, n_modes=None, outputs=None,
                     static_correction=True):
    """The loop with actuators, a delay and force limits (see `closed_loop`).

    Dense here; on the modal route (`modal_implemented.wants_modal`)
    `modal_implemented_loop` (with force limits a `ModalSaturatedLoop`)
    for a Kalman filter, and for full-state feedback or a modal filter the
    dense loop on the evaluation modes (`modal_fullstate_saturated`,
    `modal_filter_loop`).
    """
    n, m = structure.n, structure.m
    d = 0.0 if delay is None else check_delay(delay)
    limits = None if force_limit is None else check_force_limit(force_limit, m)
    from .modal_implemented import modal_route, wants_modal
    if controller is not None and not isinstance(estimator, KalmanFilter) and \
            wants_modal(structure, controller, estimator, method, modal_options, limits):
        build = modal_fullstate_saturated if estimator is None else \
            partial(modal_filter_loop, estimator=estimator)
        return build(structure, controller, actuator=actuator, delay=d,
                     pade_order=pade_order, limits=limits, n_modes=n_modes,
                     outputs=outputs, static_correction=static_correction, name=name,
                     stacklevel=4)
    loop = modal_route(structure, controller, estimator, method=method,
                       modal_options=modal_options, limits=limits, actuator=actuator,
                       delay=d, pade_order=pade_order, n_modes=n_modes, outputs=outputs,
                       static_correction=static_correction, name=name)
    if loop is not None:
        return loop
    if method == "modal" or modal_options:
        raise NotImplementedError("the modal route of a loop with actuator, delay or "
                                  "force_limit is not available yet: use "
                                  "method='direct'")
    if n > config.get("dense_plant_limit"):
        raise NotImplementedError(
            f"a loop with actuator, delay or force_limit is built on the dense route "
            f"only, which stops at {config.get('dense_plant_limit')} DOFs (this "
            f"structure has {n})")
    if estimator is not None:
        if controller is None:
            raise ValueError("an estimator needs a controller (got controller=None)")
        check_estimator(controller, estimator)
        check_sensors(estimator.sensors, n)
    if d > 0:
        delay_bank(d, 1, order=pade_order)            # check the order up front
    if controller is None:
        return _uncontrolled(structure, actuator, m, name)
    H = _open_loop(structure, controller, estimator, actuator)
    order, names = _loop_outputs(H)
    kind = controller.kind + (f" with {estimator.kind}" if estimator is not None else "")
    label = name or f"{kind} closed loop with implementation effects"
    sys = _linear_loop(H, order, names, d, pade_order, label)
    if estimator is not None:
        sys.sensors = estimator.sensors
    # No algebraic loop through the clipping: the command never depends on the
    # applied force at the same instant (full-state feedback and a modal filter
    # read z and v, a Kalman filter has no feed-through), Dus = 0.
    return _finish(sys, H, order, limits, d, label, kind, actuator,
                   (controller, estimator, m), stacklevel=4)


def _linear_loop(H: _OpenLoop, order, names, delay: float, pade_order: int,
                 label: str) -> StateSpaceLoop:
    """H closed with s = u_cmd, or through the Pade delay: then a `DelayedLoop`
    (exact delay in time), its open loop H kept for the method of steps."""
    m = H.m
    if delay > 0:
        F = delay_bank(delay, m, order=pade_order, inputs="u_cmd", outputs="u_act")
        Af, Bf, Cf, Df = (np.asarray(x, dtype=float) for x in (F.A, F.B, F.C, F.D))
        fstates = list(F.state_labels)
    else:
        Af, Bf, Cf, Df = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), np.eye(m)
        fstates = []
    A, B, C, D = _close(H, Af, Bf, Cf, Df)
    sys = StateSpaceLoop(A, B, C[order], D[order], inputs=H.w_labels, outputs=names,
                         states=H.state_labels + fstates, name=label)
    if delay > 0:
        sys.__class__ = DelayedLoop
        sys._open, sys._order = H, order
        sys.delay, sys.pade_order = delay, int(pade_order)
        sys.delay_approximation = f"Pade order {int(pade_order)}"
    return sys


def _finish(sys: StateSpaceLoop, H: _OpenLoop, order, limits, delay: float, label: str,
            kind: str, actuator, rate_of: tuple, *, route: str = "", stacklevel: int,
            modal=None):
    """Check the linear loop's stability (always: never assumed stable) and
    add the force limits (a `SaturatedLoop`, its omega_c the `command_rate`
    of `rate_of` = (controller, estimator, m)), if any.

    `route` (e.g. ``"modal"``) goes into the warning; `modal`, a
    (`ModalModel`, truncated, N) triple, is set on a `SaturatedLoop`
    (``modal_model``) or the linear loop (``evaluation_model``) so that
    `simulate` checks the excitation band.
    """
    pole = sys.unstable_pole()
    if pole is not None:
        parts = (["actuators"] if actuator is not None else []) \
            + (["delay (Pade)"] if delay > 0 else [])
        what = f"the {kind} closed loop" + (f" with its {' and '.join(parts)}" if parts
                                             else "")
        notes = ([route] if route else []) \
            + (["without its force limits"] if limits is not None else [])
        if notes:
            what += f" ({', '.join(notes)})"
        warnings.warn(unstable_message(pole, what), StabilityWarning,
                      stacklevel=stacklevel)
    if modal is not None:
        sys.evaluation_model, sys.truncated, sys.n_modes = modal
    if limits is None:
        return sys
    loop = SaturatedLoop(sys, H, order, limits, delay, name=label)
    loop._pole = (pole,)
    from .modal_implemented import command_rate
    controller, estimator, m = rate_of
    loop.command_rate = command_rate(controller, estimator, actuator, m)
    if modal is not None:
        loop.modal_model, loop.truncated, loop.n_modes = modal
    return loop


def _uncontrolled(structure, actuator, m: int, name):
    """No controller: the structure with u = u_cmd = 0 (actuators at rest)."""
    if actuator is not None:
        actuator_bank(actuator, m)                 # the same checks as with a controller
    P = plant(structure)
    k = list(P.input_labels).index("ag")
    A, B, C, D = (np.asarray(x, dtype=float) for x in (P.A, P.B[:, [k]], P.C, P.D[:, [k]]))
    C = np.vstack([C, np.zeros((2 * m, C.shape[1]))])          # u and u_cmd: zero
    D = np.vstack([D, np.zeros((2 * m, 1))])
    return StateSpaceLoop(A, B, C, D, inputs=["ag"],
                          outputs=output_names(structure.n, m) + signal_names("u_cmd", m),
                          states=list(P.state_labels), name=name or "uncontrolled")


# ----------------------------------------------------------------------
# the modal route of full-state feedback and of a modal filter
# ----------------------------------------------------------------------
class _ModalPlant:
    """The structure on the N evaluation modes of a modal loop, driven through
    the actuators by the signal s entering them (the loop cut at s, without
    the controller).

    States x = [q; q'; x_a]: q'' + (diag(c) + C_d) q' + diag(a) q = W u -
    Gamma a_g with W = M*^-1 Phi^T D (N x m, the modal force per applied
    force), u = C_a x_a + D_a s, x_a' = A_a x_a + B_a s; so x' = A x + Bs s
    + Bg a_g. The static correction of the truncated modes is recomputed
    for the m forces (P = I).
    """

    def __init__(self, structure, base, actuator):
        from .modal_closed_loop import _static_correction
        m = structure.m
        mm = base.modal_model
        N = base.n_modes
        p = dict(base._parts)
        W = np.asarray(mm.Phi.T @ (structure.D @ np.eye(m))) / mm.m_star[:, None]
        p["W"], p["P"] = W, np.eye(m)
        p.pop("RU", None)
        if base.truncated and base.static_correction:
            p.update(_static_correction(structure, SimpleNamespace(P=p["P"]), mm))
        self._per_force = replace(base, _parts=p)
        if actuator is not None:
            G = actuator_bank(actuator, m, inputs="s", outputs="u")
            Aa, Ba, Ca, Da = (np.asarray(x, dtype=float) for x in (G.A, G.B, G.C, G.D))
        else:
            Aa, Ba, Ca, Da = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), \
                np.eye(m)
        na = Aa.shape[0]
        nx = 2 * N + na
        A = np.zeros((nx, nx))
        A[:N, N:2 * N] = np.eye(N)
        A[N:2 * N, :N] = -np.diag(p["a"])
        A[N:2 * N, N:2 * N] = -np.diag(p["c"])
        if p["Cd"] is not None:
            A[N:2 * N, N:2 * N] -= p["Cd"]
        A[N:2 * N, 2 * N:] = W @ Ca
        A[2 * N:, 2 * N:] = Aa
        Bs = np.zeros((nx, m))
        Bs[N:2 * N] = W @ Da
        Bs[2 * N:] = Ba
        Bg = np.zeros(nx)
        Bg[N:2 * N] = -p["gamma"]
        self.A, self.Bs, self.Bg, self.Ca, self.Da = A, Bs, Bg, Ca, Da
        self.N, self.parts = N, p
        self.states = signal_names("q", N) + signal_names("dq", N) + signal_names("xa", na)

    def rows(self, labels) -> tuple:
        """(C, Ds, dg): the plant outputs `labels` = C x + Ds s + dg a_g."""
        Cq, Cv, Cu, dg = self._per_force._plant_rows(list(labels))  # - Cu v, u = -v
        return np.hstack([Cq, Cv, Cu @ self.Ca]), Cu @ self.Da, dg


def modal_fullstate_saturated(structure, controller, *, actuator, delay: float,
                              pade_order: int, limits, n_modes, outputs,
                              static_correction, name, stacklevel: int = 2):
    """The modal route of a loop with full-state feedback (no estimator) and
    actuators, a delay or force limits.

    The loop cut at the actuator inputs, held on the N evaluation modes of
    `modal_closed_loop` (`_ModalPlant`: states q, q' and the actuators'
    x_a; the static correction of the others), the structure driven by the
    m applied forces (W = M*^-1 Phi^T D) and the command u_cmd = -P (g1 T q
    + g2 T q') read from the modes (T the controller's modal filter on
    them): a dense `SaturatedLoop` of 2N + n_a states, so the same
    fixed-step scheme and, with a delay, the exact delay (`DelayedLoop`'s
    method of steps); its `linear` loop has the Pade model. `modal_model`
    and `truncated` are set, so `simulate` checks the excitation band.
    Without force limits the loop is that linear loop itself: a
    `StateSpaceLoop` on the modal states (a `DelayedLoop` with a delay, its
    time response the exact delay).
    """
    from .modal_closed_loop import modal_closed_loop
    if delay > 0:
        delay_bank(delay, 1, order=pade_order)        # check the order up front
    base = modal_closed_loop(structure, controller, n_modes=n_modes, outputs=outputs,
                             static_correction=static_correction, name=name)
    m = structure.m
    G = _ModalPlant(structure, base, actuator)
    N = G.N
    labels = list(base.outputs)
    Co, Dos, dg = G.rows(labels)
    T = G.parts["T"]
    if T is None:
        T = np.zeros((controller.n_controlled, N))
        T[np.arange(controller.n_controlled), list(controller.modes)] = 1.0
    Pc = np.asarray(controller.P)
    g1, g2 = np.asarray(controller.g1), np.asarray(controller.g2)
    Cmd = np.zeros((m, G.A.shape[0]))               # u_cmd = -P (g1 T q + g2 T q')
    Cmd[:, :N] = -Pc @ (g1[:, None] * T)
    Cmd[:, N:2 * N] = -Pc @ (g2[:, None] * T)
    H = _OpenLoop(G.A, np.column_stack([G.Bs, G.Bg]), np.vstack([Co, Cmd]),
                  np.vstack([np.column_stack([Dos, dg]), np.zeros((m, m + 1))]), m,
                  labels, ["ag"], G.states)
    order, names = _loop_outputs(H)
    label = name or f"{controller.kind} closed loop with implementation effects (modal)"
    sys = _linear_loop(H, order, names, delay, pade_order, label)
    return _finish(sys, H, order, limits, delay, label, controller.kind, actuator,
                   (controller, None, m), route="modal", stacklevel=stacklevel + 1,
                   modal=(base.modal_model, base.truncated, N))


def modal_filter_loop(structure, controller, *, estimator, actuator, delay: float,
                      pade_order: int, limits, n_modes, outputs, static_correction,
                      name, stacklevel: int = 2):
    """The modal route of a loop with a modal filter and actuators, a delay or
    force limits.

    A modal filter is static: u_cmd = K y, K = -P [G1, G2] F (m x p), y
    the sensors (displacements, drifts, velocities) with their noise n. So
    the loop is `modal_fullstate_saturated`'s with the command read through
    the sensors: the structure on the N evaluation modes driven through the
    actuators (`_ModalPlant`), y = C_y x + D_y s + d_y a_g + n (D_y, d_y:
    the static correction of truncated modes, zero with every mode kept)
    and u_cmd = K y, inputs ``ag`` and ``noise[k]``, a dense
    `StateSpaceLoop` (`DelayedLoop`, `SaturatedLoop`) of 2N + n_a states
    (+ the Pade states). The command reads the applied force only through
    D_y: with a first-order actuator (no feed-through) never; otherwise the
    algebraic loop s -> u_cmd is solved exactly (`_close`, and the
    deficit's feed-through `FixedStep.Dd` with force limits). Outputs as
    `modal_implemented_loop`'s (``u_cmd[j]``, ``y[k]``).
    """
    from .modal_estimator_loop import build_modal_estimator_loop
    from .modal_implemented import implemented_outputs
    if delay > 0:
        delay_bank(delay, 1, order=pade_order)        # check the order up front
    # the estimator loop checks every argument and picks N; its modal model
    # and terms are all that is used
    base = build_modal_estimator_loop(structure, controller, estimator, n_modes=n_modes,
                                      outputs=None, static_correction=static_correction,
                                      name=name, stacklevel=stacklevel + 1,
                                      assemble=False)
    n, m = structure.n, structure.m
    sens = estimator.sensors
    p = sens.p
    labels = list(dict.fromkeys(implemented_outputs(outputs, n, m, p)))   # once each
    G = _ModalPlant(structure, base, actuator)
    K = np.asarray(compensator_matrices(controller, estimator)[3], dtype=float)
    Cy, Dys, dgy = G.rows(sens.channels)
    # H's outputs o: the plant's and sensors' rows asked for (u_cmd follows)
    olabels = [s for s in labels if not s.startswith("u_cmd[")]
    phys = [sens.channels[int(s[2:-1])] if s.startswith("y[") else s for s in olabels]
    Co, Dos, dgo = G.rows(phys)
    Don = np.zeros((len(olabels), p))
    for row, s in enumerate(olabels):
        if s.startswith("y["):
            Don[row, int(s[2:-1])] = 1.0
    nx = G.A.shape[0]
    B = np.column_stack([G.Bs, G.Bg, np.zeros((nx, p))])
    C = np.vstack([Co, K @ Cy])
    D = np.vstack([np.column_stack([Dos, dgo, Don]),
                   np.column_stack([K @ Dys, K @ dgy, K])])
    H = _OpenLoop(G.A, B, C, D, m, olabels, ["ag"] + list(sens.noise_labels), G.states)
    no = len(olabels)
    order = np.array([no + int(s[6:-1]) if s.startswith("u_cmd[") else olabels.index(s)
                      for s in labels], dtype=int)
    kind = f"{controller.kind} with {estimator.kind}"
    label = name or f"{kind} closed loop with implementation effects (modal)"
    sys = _linear_loop(H, order, labels, delay, pade_order, label)
    sys.sensors = sens
    return _finish(sys, H, order, limits, delay, label, kind, actuator,
                   (controller, estimator, m), route="modal", stacklevel=stacklevel + 1,
                   modal=(base.modal_model, base.truncated, base.n_modes))
