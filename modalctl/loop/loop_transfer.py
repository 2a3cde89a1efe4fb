"""The loop broken at the actuator inputs: the loop transfer L of the margins.

`loop_transfer` cuts the loop where the commands enter the actuators. The
cut's input ``u_in[j]`` drives the plant (through the common delay and the
actuators when given) and the controller, fed the plant's states or, with
an estimator, its sensors and the force actually applied, computes the
command ``u_cmd[j]``; the cut's output is ``u_out[j] = -u_cmd[j]``. So L
is defined for negative feedback, the loop closes with u_in = -u_out, and
for full-state feedback with ideal actuators L(s) = K (sI - A)^-1 B_u.
"""

from __future__ import annotations

import math
from typing import Any

import control as ct
import numpy as np
import scipy.linalg as sla

from .._core import config
from .._core.signals import signal_names, system_name
from ..design.controller import ModalController
from ..model.structure import Structure
from .actuators import (DEFAULT_PADE_ORDER, actuated_plant, actuator_bank, check_delay,
                        delay_bank)
from .arguments import check_controller_fits, check_structure_and_controller
from .compensator import output_feedback
from .estimators import check_estimator
from .plant import plant
from .sensors import check_sensors

__all__ = ["loop_transfer"]


def _check_sample_time(sample_time: Any) -> float:
    if isinstance(sample_time, (bool, str)):
        raise TypeError(f"sample_time must be a time in s, got {sample_time!r}")
    try:
        T = float(sample_time)
    except (TypeError, ValueError):
        raise TypeError(f"sample_time must be a time in s, got {sample_time!r}") from None
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"sample_time must be > 0 s and finite, got {T}")
    return T


def loop_transfer(structure: Structure, controller: ModalController, *,
                  estimator=None, actuator=None, delay: float | None = None,
                  pade_order: int = DEFAULT_PADE_ORDER,
                  sample_time: float | None = None, computation_delay: bool = False,
                  name: str | None = None) -> ct.StateSpace:
    """The loop transfer L at the actuator inputs (negative feedback convention).

    The loop is broken where the commands enter the actuators: ``u_in[j]``
    (N) is the command the actuators receive, ``u_out[j]`` (N) minus the
    command the controller computes from the response to ``u_in``, so the
    loop closes with u_in = -u_out and ``control.feedback(L, I)`` has the
    poles of `closed_loop` with the same options. For full-state feedback
    with ideal actuators

    .. math::

        L(s) = K (sI - A)^{-1} B_u .

    With an estimator the controller is `output_feedback` fed the
    sensors' outputs and the force actually applied (``applied="u"``);
    with `actuator` and `delay` the plant is `actuated_plant` (the delay by
    its Pade approximation of `pade_order`, the only approximation here;
    `delay_margin` handles a delay exactly).

    Parameters
    ----------
    structure : Structure
        The structure (n DOFs, m actuators).
    controller : ModalController
        The controller (designed for the same n and m).
    estimator : KalmanFilter or ModalFilter, optional
        Output feedback (built for `controller`); default full state.
    actuator : LTI system, optional
        As for `closed_loop` (e.g. `first_order_actuator`); default ideal.
    delay : float, optional
        One common delay (s) at the actuators; default none.
    pade_order : int, optional
        Order of the delay's Pade approximation (continuous L only).
    sample_time : float, optional
        Sampling period T (s): L is then the discrete loop at the sample
        instants (dt = T) of the controller of ``closed_loop(...,
        sample_time=T)``, the plant (with actuators) by its
        zero-order-hold equivalent, the delay exact (a buffer of past
        commands and a fractional-delay split of the hold), the gains
        unchanged. With an estimator the controller is the sampled one of
        `closed_loop` (the discrete Kalman filter, or the static modal
        filter), reading the sensors and the applied force just before
        each sample; the Kalman filter predicts with its own command (on
        the controller's side of the cut, as in the sampled loop).
    computation_delay : bool, optional
        With `sample_time`: the command computed at a sample is applied at
        the next one (full-state feedback: one more sample of delay; a
        Kalman filter: its predictor form, as in `closed_loop`). Default
        False.
    name : str, optional

    Returns
    -------
    control.StateSpace
        Inputs ``u_in[j]``, outputs ``u_out[j]`` (N); states the plant's
        ``z[i]``, ``v[i]``, then the delay's ``xd``, the actuators' ``xa``
        and the estimator's states (continuous), or the plant's (with the
        actuators'), the command buffer ``ub[i]`` and the sampled
        controller's states (sampled, dt = T).

    Raises
    ------
    TypeError
        If the arguments are not a Structure and a ModalController, or a
        sample time is not a number.
    ValueError
        If the controller does not fit the structure, the estimator was
        built for another controller, a delay or sample time is negative,
        the structure is too large for a dense loop, or
        `computation_delay` is given without `sample_time`; with
        `sample_time` and an estimator, the checks of `closed_loop`'s
        sampled controller (a sample time of at least pi / omega_max).

    See Also
    --------
    disk_margins, delay_margin : the margins of this loop.
    closed_loop : the loop closed.

    Examples
    --------
    >>> import control as ct, numpy as np, modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> L = modalctl.loop_transfer(b, c)
    >>> L.input_labels[0], L.output_labels[0], L.nstates
    ('u_in[0]', 'u_out[0]', 12)
    >>> cl = ct.feedback(L, np.eye(b.m))
    >>> bool(np.allclose(np.sort_complex(cl.poles()),
    ...                  np.sort_complex(modalctl.closed_loop(b, c).poles())))
    True
    """
    check_structure_and_controller(structure, controller)
    check_controller_fits(structure, controller)
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    n, m = structure.n, structure.m
    d = 0.0 if delay is None else check_delay(delay)
    if n > config.get("dense_plant_limit"):
        raise ValueError(f"a dense loop transfer of {n} DOFs would have {2 * n} "
                         f"states; above {config.get('dense_plant_limit')} DOFs it is "
                         f"not available (there is no modal route for it yet)")
    if not isinstance(computation_delay, (bool, np.bool_)):
        raise TypeError(f"computation_delay must be True or False, got "
                        f"{computation_delay!r}")
    if computation_delay and sample_time is None:
        raise ValueError("computation_delay needs a sample_time (it is a one-sample "
                         "delay of a sampled controller)")
    sensors = None
    if estimator is not None:
        check_estimator(controller, estimator)
        check_sensors(estimator.sensors, n)
        sensors = estimator.sensors
    label = system_name(name or f"{controller.kind} loop transfer")
    inputs, outputs = signal_names("u_in", m), signal_names("u_out", m)
    if sample_time is not None:
        T = _check_sample_time(sample_time)
        if estimator is not None:
            return _sampled_output_feedback(structure, controller, estimator, actuator,
                                            d, T, bool(computation_delay), inputs,
                                            outputs, label)
        return _sampled(structure, controller, actuator, d + (T if computation_delay
                                                              else 0.0), T,
                        inputs, outputs, label)
    P = plant(structure, sensors=sensors)
    pre, pre_states = _actuator_chain(m, actuator, d, pade_order)
    if estimator is None:
        K = controller.feedback_block(outputs="u_cmd")
    else:
        K = output_feedback(controller, estimator, outputs="u_cmd", applied="u")
    A, B, C, D = _assemble(P, pre, K, m, estimator is not None)
    states = list(P.state_labels) + pre_states + list(K.state_labels)
    return ct.ss(A, B, C, D, inputs=inputs, outputs=outputs, states=states, name=label)


def _actuator_chain(m: int, actuator, d: float, pade_order: int) -> tuple:
    """(A, B, C, D) of u_in -> u (delay, then actuators) and its state names.

    The same blocks as `actuated_plant` (`delay_bank`, `actuator_bank`),
    put in series with matrices: `control.interconnect` would cost seconds
    for a plant of a few hundred DOFs.
    """
    blocks = []
    if d > 0:
        blocks.append(delay_bank(d, m, order=pade_order))
    if actuator is not None:
        blocks.append(actuator_bank(actuator, m))
    A, B = np.zeros((0, 0)), np.zeros((0, m))
    C, D = np.zeros((m, 0)), np.eye(m)
    names: list[str] = []
    for blk in blocks:
        A2, B2, C2, D2 = (np.asarray(x, dtype=float) for x in (blk.A, blk.B, blk.C, blk.D))
        A = np.block([[A, np.zeros((A.shape[0], A2.shape[0]))], [B2 @ C, A2]])
        B = np.vstack([B, B2 @ D])
        C = np.hstack([D2 @ C, C2])
        D = D2 @ D
        names += list(blk.state_labels)
    return (A, B, C, D), names


def _assemble(P: ct.StateSpace, pre: tuple, K: ct.StateSpace, m: int,
              output_feedback_block: bool) -> tuple:
    """(A, B, C, D) of u_in -> [pre] -> u -> plant -> controller -> u_out = -u_cmd.

    States [plant; pre; controller]. The full-state block reads z, v (the
    plant's states); the compensator reads [y; u], the sensors' outputs
    (the plant's last outputs) and the applied force u.
    """
    Ap, Bp, Cp, Dp = (np.asarray(x, dtype=float) for x in (P.A, P.B, P.C, P.D))
    Aa, Ba, Ca, Da = pre
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in (K.A, K.B, K.C, K.D))
    Bu = Bp[:, :m]
    npl, na, nc = Ap.shape[0], Aa.shape[0], Ac.shape[0]
    # the applied force u = Ca xa + Da u_in, on states [x; xa] and input u_in
    u_x = np.hstack([np.zeros((m, npl)), Ca])
    if output_feedback_block:
        p = Bc.shape[1] - m
        Cy, Dyu = Cp[-p:], Dp[-p:, :m]
        # compensator input [y; u] on states [x; xa] and on u_in
        w_x = np.vstack([np.hstack([Cy, Dyu @ Ca]), u_x])
        w_u = np.vstack([Dyu @ Da, Da])
    else:
        # z, v are the plant's states
        w_x = np.hstack([np.eye(npl), np.zeros((npl, na))])
        w_u = np.zeros((npl, m))
    A = np.zeros((npl + na + nc, npl + na + nc))
    A[:npl, :npl] = Ap
    A[:npl, npl:npl + na] = Bu @ Ca
    A[npl:npl + na, npl:npl + na] = Aa
    A[npl + na:, :npl + na] = Bc @ w_x
    A[npl + na:, npl + na:] = Ac
    B = np.vstack([Bu @ Da, Ba, Bc @ w_u])
    C = -np.hstack([Dc @ w_x, Cc])
    D = -Dc @ w_u
    return A, B, C, D


def _hold_integrals(A: np.ndarray, B: np.ndarray, t: float) -> tuple:
    """(e^{At}, int_0^t e^{A s} ds B) by one matrix exponential."""
    ns, m = B.shape
    big = np.zeros((ns + m, ns + m))
    big[:ns, :ns], big[:ns, ns:] = A * t, B * t
    E = sla.expm(big)
    return E[:ns, :ns], E[:ns, ns:]


def _delayed_hold(A: np.ndarray, B: np.ndarray, T: float, d: float) -> tuple:
    """(l, f, Phi, Gamma_0, Gamma_1) of a command held over T and delayed d = l T + f.

    0 <= f < T (f below 1e-12 T counts as 0); see `_sampled` for the
    recursion these make.
    """
    l = int(math.floor(d / T + 1e-12))
    f = d - l * T
    if f < 1e-12 * T:
        f = 0.0
    Phi, G0 = _hold_integrals(A, B, T - f)
    if f > 0:
        Ef, Gf = _hold_integrals(A, B, f)
        return l, f, Phi @ Ef, G0, Phi @ Gf
    return l, f, Phi, G0, np.zeros_like(G0)


def _sampled(structure, controller, actuator, d, T, inputs, outputs, label):
    """The discrete loop transfer of a full-state controller sampled at T.

    Between samples the command is held; with the delay d = l T + f
    (0 <= f < T) the plant sees over one period first the command of
    sample k - l - 1 (for f), then that of sample k - l, so
    x_{k+1} = Phi x_k + Gamma_0 u_{k-l} + Gamma_1 u_{k-l-1} with
    Gamma_0 = int_0^{T-f} e^{As} ds B, Gamma_1 = e^{A(T-f)} int_0^f e^{As} ds B:
    the exact zero-order-hold equivalent with a delay.
    """
    n, m = structure.n, structure.m
    P = actuated_plant(plant(structure), m, actuator, 0.0, commands="u_in")
    rows = [P.output_labels.index(x) for x in signal_names("z", n) + signal_names("v", n)]
    A = np.asarray(P.A, dtype=float)
    B = np.asarray(P.B, dtype=float)[:, :m]
    Cx = np.asarray(P.C, dtype=float)[rows]
    # the outputs z, v read states without feed-through from u_in
    l, f, Phi, G0, G1 = _delayed_hold(A, B, T, d)
    nb = l + 1 if f > 0 else l          # past commands kept: u_{k-1} .. u_{k-nb}
    ns = A.shape[0]
    N = ns + nb * m
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, m))
    Ad[:ns, :ns] = Phi
    for lag, G in ((l, G0), (l + 1, G1)):
        if lag == 0:
            Bd[:ns] += G
        elif lag <= nb:
            Ad[:ns, ns + (lag - 1) * m:ns + lag * m] += G
    if nb:
        Bd[ns:ns + m] = np.eye(m)
        for i in range(1, nb):
            Ad[ns + i * m:ns + (i + 1) * m, ns + (i - 1) * m:ns + i * m] = np.eye(m)
    K = np.asarray(controller.K, dtype=float)
    Cd = np.hstack([K @ Cx, np.zeros((m, nb * m))])   # u_out = -u_cmd = K x
    states = list(P.state_labels) + signal_names("ub", nb * m)
    return ct.ss(Ad, Bd, Cd, np.zeros((m, m)), T, inputs=inputs, outputs=outputs,
                 states=states, name=label)


def _sampled_output_feedback(structure, controller, estimator, actuator, d, T,
                             computation_delay, inputs, outputs, label):
    """The discrete loop transfer of the sampled output-feedback controller.

    The controller of `SampledLoop` (`discrete_compensator`): at t_k it
    reads r_k = [y(t_k^-); u_a(t_k^-)] (the sensors and the applied force,
    which holds the command u_{k-l-1} just before t_k for a delay
    d = l T + f), computes u_k = Cc xi_k + Dc r_k and updates
    xi_{k+1} = Ac xi_k + Bc r_k. Its Kalman filter predicts with its own
    command (Ac holds Bd Cc, Bc holds Bd Dc: the controller's side of the
    cut, as in the sampled loop, whose filter knows neither the delay nor
    the actuators), so a delay inserted at the cut is the physical delay at
    the actuators (`delay_margin`); the plant, the delay and the actuators
    and the applied-force reading are on the other side.
    """
    from .sampled import check_sampling, discrete_compensator
    m = structure.m
    check_sampling(structure, controller, estimator, T, stacklevel=5)
    sens = estimator.sensors
    P = actuated_plant(plant(structure, sensors=sens), m, actuator, 0.0, commands="u_in")
    labels = list(P.output_labels)
    rows = [labels.index(x) for x in list(sens.labels) + signal_names("u", m)]
    A = np.asarray(P.A, dtype=float)
    B = np.asarray(P.B, dtype=float)[:, :m]
    Cr = np.asarray(P.C, dtype=float)[rows]
    Dr = np.asarray(P.D, dtype=float)[rows][:, :m]
    Ac, Bc, Cc, Dc, dkf = discrete_compensator(controller, estimator, T, computation_delay)
    l, f, Phi, G0, G1 = _delayed_hold(A, B, T, d)
    feed = bool(np.any(Dr))
    # past commands kept: u_{k-1} .. u_{k-nb} (the reading needs u_{k-l-1})
    nb = max(l + 1 if (f > 0 or feed) else l, 0)
    ns, nc = A.shape[0], Ac.shape[0]
    N = ns + nb * m + nc
    ib, ic = ns, ns + nb * m

    def command(lag: int) -> tuple:
        """(rows over the state, rows over u_in) of u_{k-lag}."""
        Sx, Su = np.zeros((m, N)), np.zeros((m, m))
        if lag == 0:
            Su[:] = np.eye(m)
        else:
            Sx[:, ib + (lag - 1) * m:ib + lag * m] = np.eye(m)
        return Sx, Su
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, m))
    Ad[:ns, :ns] = Phi
    for lag, G in ((l, G0), (l + 1, G1)):
        if lag <= nb and np.any(G):
            Sx, Su = command(lag)
            Ad[:ns] += G @ Sx
            Bd[:ns] += G @ Su
    if nb:
        Bd[ib:ib + m] = np.eye(m)
        for i in range(1, nb):
            Ad[ib + i * m:ib + (i + 1) * m, ib + (i - 1) * m:ib + i * m] = np.eye(m)
    # the reading r_k over the state (no dependence on u_in,k: lag l + 1 >= 1)
    R = np.zeros((Cr.shape[0], N))
    R[:, :ns] = Cr
    if feed:
        R += Dr @ command(l + 1)[0]
    Ad[ic:] += Bc @ R
    Ad[ic:, ic:] += Ac
    Cd = -(Dc @ R)                                    # u_out = -u_k
    Cd[:, ic:] -= Cc
    states = list(P.state_labels) + signal_names("ub", nb * m) + (
        list(estimator.state_labels) if dkf is not None else signal_names("u_next", nc))
    return ct.ss(Ad, Bd, Cd, np.zeros((m, m)), T, inputs=inputs, outputs=outputs,
                 states=states, name=label)
