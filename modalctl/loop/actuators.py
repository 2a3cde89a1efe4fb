"""Actuator dynamics and the common delay at the actuators, as python-control blocks.

A controller commands forces ``u_cmd[j]``; the actuators apply ``u[j]``.
`first_order_actuator` is the usual model of a servo-hydraulic or
electromagnetic actuator well below its bandwidth, tau u' + u = u_cmd;
`actuator_bank` turns it (or any stable, proper, continuous python-control
system the user supplies) into the m x m block between the controller and
the plant; `delay_bank` is the Pade approximation of one common pure delay
on every channel, for LTI analysis (time simulation of a sampled controller
treats the delay exactly).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import control as ct
import numpy as np

from .._core.exceptions import ModalctlWarning
from .._core.signals import signal_names

__all__ = ["first_order_actuator", "actuator_bank", "delay_bank", "actuated_plant",
           "check_delay", "ActuatorGainWarning",
           "DEFAULT_PADE_ORDER"]

#: Order of the Pade approximation of a delay in LTI analysis (poles, frequency
#: responses, H2 norms): 5 keeps the phase error below 1 degree up to
#: omega * delay = 4.5 rad.
DEFAULT_PADE_ORDER = 5


class ActuatorGainWarning(ModalctlWarning):
    """A user's actuator model does not have the DC gain 1 (the applied force
    at rest differs from the commanded one)."""


def _tau_values(tau: Any) -> np.ndarray:
    if tau is None or isinstance(tau, (bool, str)) or np.iscomplexobj(tau):
        raise TypeError(f"tau must be a time constant in s (a number or one per "
                        f"actuator), got {tau!r}")
    try:
        arr = np.array(tau, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"tau must be a time constant in s (a number or one per "
                        f"actuator), got {tau!r}") from None
    if arr.ndim > 1 or arr.size == 0:
        raise ValueError(f"tau must be a number or a 1-D list of time constants, got "
                         f"shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr.ravel()) | (arr.ravel() <= 0))
    if bad.size:
        raise ValueError(f"tau must be > 0 s and finite, got {arr.ravel()[bad[0]]}")
    return arr


def first_order_actuator(tau: float | Sequence[float]) -> ct.StateSpace:
    """A first-order actuator tau u' + u = u_cmd (DC gain 1).

    .. math::

        G_a(s) = \\frac{1}{\\tau s + 1}

    Parameters
    ----------
    tau : float or sequence of float
        Time constant (s), > 0: one (a SISO block, used on every channel
        by `closed_loop`) or one per actuator (a diagonal block).

    Returns
    -------
    control.StateSpace
        Input ``u_cmd``, output ``u``, state ``xa`` (SISO), or inputs
        ``u_cmd[j]``, outputs ``u[j]``, states ``xa[j]`` (diagonal), N.

    Raises
    ------
    TypeError
        If `tau` is not a number or a list of numbers.
    ValueError
        If a time constant is not positive and finite.

    See Also
    --------
    closed_loop : takes it as ``actuator=``.

    Examples
    --------
    >>> import modalctl
    >>> a = modalctl.first_order_actuator(0.01)
    >>> a.input_labels, a.output_labels, round(float(a.dcgain()), 12)
    (['u_cmd'], ['u'], 1.0)
    >>> modalctl.first_order_actuator([0.01, 0.02]).output_labels
    ['u[0]', 'u[1]']
    """
    arr = _tau_values(tau)
    if arr.ndim == 0:
        t = float(arr)
        return ct.ss([[-1.0 / t]], [[1.0 / t]], [[1.0]], [[0.0]], inputs="u_cmd",
                     outputs="u", states="xa", name="actuator")
    m = arr.size
    return ct.ss(np.diag(-1.0 / arr), np.diag(1.0 / arr), np.eye(m), np.zeros((m, m)),
                 inputs=signal_names("u_cmd", m), outputs=signal_names("u", m),
                 states=signal_names("xa", m), name="actuators")


def _check_lti(sys: Any, m: int, name: str) -> ct.StateSpace:
    if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        raise TypeError(f"{name} must be a python-control StateSpace or TransferFunction "
                        f"(e.g. modalctl.first_order_actuator(tau)), got "
                        f"{type(sys).__name__}")
    if not sys.isctime():     # dt = 0, or None (a static gain's unspecified timebase)
        raise ValueError(f"{name} must be a continuous-time system (dt = 0), got dt = "
                         f"{sys.dt}")
    if isinstance(sys, ct.TransferFunction):
        for i in range(sys.noutputs):
            for j in range(sys.ninputs):
                num, den = np.trim_zeros(sys.num[i][j], "f"), np.trim_zeros(sys.den[i][j], "f")
                if num.size > den.size:
                    raise ValueError(f"{name} must be proper (numerator degree <= "
                                     f"denominator degree), channel ({i}, {j}) is not")
        sys = ct.ss(sys)
    if (sys.ninputs, sys.noutputs) not in ((1, 1), (m, m)):
        raise ValueError(f"{name} must be SISO (used on every channel) or {m} x {m} "
                         f"(one input and output per actuator), got {sys.noutputs} x "
                         f"{sys.ninputs}")
    mats = [np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D)]
    if not all(np.all(np.isfinite(x)) for x in mats):
        raise ValueError(f"{name} has non-finite matrix entries")
    if sys.nstates:
        poles = np.linalg.eigvals(mats[0])
        worst = poles[np.argmax(poles.real)]
        if worst.real >= 0:
            raise ValueError(f"{name} must be asymptotically stable, it has a pole at "
                             f"{complex(worst):.4g} rad/s")
    return sys


def actuator_bank(actuator: Any, m: int, *, inputs: str = "u_cmd",
                  outputs: str = "u") -> ct.StateSpace:
    """The m x m actuator block ``inputs[j]`` -> ``outputs[j]`` (N -> N).

    Parameters
    ----------
    actuator : control.StateSpace or control.TransferFunction
        SISO (the same dynamics on every channel) or m x m; stable, proper
        and continuous.
    m : int
        Number of actuators.
    inputs, outputs : str, optional
        Signal prefixes (default ``u_cmd`` and ``u``).

    Returns
    -------
    control.StateSpace
        States ``xa[i]``.

    Raises
    ------
    TypeError
        If `actuator` is not a python-control LTI system.
    ValueError
        If it is discrete, improper, unstable, of the wrong size or not finite.

    Warns
    -----
    ActuatorGainWarning
        If its DC gain is not 1 (identity for an m x m block) to 1e-6.

    Examples
    --------
    >>> import modalctl
    >>> from modalctl.loop.actuators import actuator_bank
    >>> actuator_bank(modalctl.first_order_actuator(0.01), 3).nstates
    3
    """
    sys = _check_lti(actuator, m, "actuator")
    if sys.ninputs == 1 and m > 1:
        sys = ct.append(*([sys] * m))
    mats = [np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D)]
    try:
        dc = mats[3] - mats[2] @ np.linalg.solve(mats[0], mats[1]) if sys.nstates \
            else mats[3]
    except np.linalg.LinAlgError:
        dc = np.full((m, m), math.nan)
    if not np.allclose(dc, np.eye(m), rtol=0, atol=1e-6):
        warnings.warn(f"the actuator's DC gain is not 1 (largest deviation "
                      f"{np.max(np.abs(dc - np.eye(m))):.3g}): at rest the applied force "
                      f"differs from the commanded one", ActuatorGainWarning, stacklevel=3)
    return ct.ss(*mats, inputs=signal_names(inputs, m), outputs=signal_names(outputs, m),
                 states=signal_names("xa", sys.nstates), name="actuators")


def check_delay(delay: Any) -> float:
    """A delay in s, >= 0 and finite (0: none)."""
    if delay is None or isinstance(delay, (bool, str)):
        raise TypeError(f"delay must be a time in s, got {delay!r}")
    try:
        d = float(delay)
    except (TypeError, ValueError):
        raise TypeError(f"delay must be a time in s, got {delay!r}") from None
    if not (math.isfinite(d) and d >= 0):
        raise ValueError(f"delay must be >= 0 s and finite, got {d}")
    return d


def delay_bank(delay: float, m: int, *, order: int = DEFAULT_PADE_ORDER,
               inputs: str = "u_del", outputs: str = "u_cmd") -> ct.StateSpace:
    """One common delay on every channel, as m Pade approximations (`control.pade`).

    Parameters
    ----------
    delay : float
        Delay (s), > 0.
    m : int
        Number of channels.
    order : int, optional
        Pade order (default `DEFAULT_PADE_ORDER`).
    inputs, outputs : str, optional
        Signal prefixes.

    Returns
    -------
    control.StateSpace
        m x m, states ``xd[i]`` (``order`` per channel), DC gain 1.

    Raises
    ------
    ValueError
        If the delay is not positive and finite or the order is not an
        integer in 1..10.

    Examples
    --------
    >>> from modalctl.loop.actuators import delay_bank
    >>> delay_bank(0.01, 2, order=3).nstates
    6
    """
    d = check_delay(delay)
    if d == 0:
        raise ValueError("delay must be > 0 s for a Pade block")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) \
            or not 1 <= order <= 10:
        raise ValueError(f"pade_order must be an integer in 1..10, got {order!r}")
    num, den = ct.pade(d, int(order))
    siso = ct.ss(ct.tf(num, den))
    sys = ct.append(*([siso] * m)) if m > 1 else siso
    return ct.ss(sys.A, sys.B, sys.C, sys.D, inputs=signal_names(inputs, m),
                 outputs=signal_names(outputs, m), states=signal_names("xd", sys.nstates),
                 name="delay")


def actuated_plant(plant_sys: ct.StateSpace, m: int, actuator: Any = None,
                   delay: float = 0.0, *, pade_order: int = DEFAULT_PADE_ORDER,
                   commands: str = "u_cmd") -> ct.StateSpace:
    """A plant driven through the delay and the actuators: ``u_cmd[j]`` in.

    Parameters
    ----------
    plant_sys : control.StateSpace
        A plant of `plant` (inputs ``u[j]`` first, then ``ag`` and any
        ``noise[k]``).
    m : int
        Number of actuators.
    actuator : LTI system, optional
        As for `actuator_bank`; None: ideal actuators (u = delayed u_cmd).
    delay : float, optional
        Common delay (s) at the actuators, by its Pade approximation of
        `pade_order`; 0: none.
    pade_order : int, optional
    commands : str, optional
        Prefix of the command inputs (default ``u_cmd``).

    Returns
    -------
    control.StateSpace
        Inputs ``u_cmd[j]`` then the plant's other inputs; outputs the
        plant's, then the applied forces ``u[j]`` (N); states the plant's,
        then ``xd[i]`` (delay) and ``xa[i]`` (actuators).

    Examples
    --------
    >>> import modalctl
    >>> from modalctl.loop.actuators import actuated_plant
    >>> b = modalctl.examples.six_story()
    >>> P = actuated_plant(modalctl.plant(b), b.m, modalctl.first_order_actuator(0.01))
    >>> P.input_labels[0], P.output_labels[-1], P.nstates
    ('u_cmd[0]', 'u[5]', 18)
    """
    d = check_delay(delay)
    eye = np.eye(m)
    # the command path u_cmd -> u: delay, then actuators (ideal: identity),
    # composed by matrices (control.interconnect linearises numerically,
    # seconds for a plant of a few hundred DOFs)
    Af, Bf, Cf, Df = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), eye
    states: list = []
    parts = []
    if d > 0:
        parts.append(delay_bank(d, m, order=pade_order))
    if actuator is not None:
        parts.append(actuator_bank(actuator, m))
    for blk in parts:
        A2, B2, C2, D2 = (np.asarray(x, dtype=float) for x in (blk.A, blk.B, blk.C, blk.D))
        Af = np.block([[Af, np.zeros((Af.shape[0], A2.shape[0]))], [B2 @ Cf, A2]])
        Bf = np.vstack([Bf, B2 @ Df])
        Cf = np.hstack([D2 @ Cf, C2])
        Df = D2 @ Df
        states += list(blk.state_labels)
    labels = list(plant_sys.input_labels)
    ku = [labels.index(s) for s in signal_names("u", m)]
    ko = [k for k, s in enumerate(labels) if not s.startswith("u[")]
    Ap, Bp, Cp, Dp = (np.asarray(x, dtype=float) for x in
                      (plant_sys.A, plant_sys.B, plant_sys.C, plant_sys.D))
    Bu, Bo, Du, Do = Bp[:, ku], Bp[:, ko], Dp[:, ku], Dp[:, ko]
    nx, nf, no = Ap.shape[0], Af.shape[0], len(ko)
    A = np.block([[Ap, Bu @ Cf], [np.zeros((nf, nx)), Af]])
    B = np.block([[Bu @ Df, Bo], [Bf, np.zeros((nf, no))]])
    C = np.block([[Cp, Du @ Cf], [np.zeros((m, nx)), Cf]])
    D = np.block([[Du @ Df, Do], [Df, np.zeros((m, no))]])
    return ct.ss(A, B, C, D, inputs=signal_names(commands, m) + [labels[k] for k in ko],
                 outputs=list(plant_sys.output_labels) + signal_names("u", m),
                 states=list(plant_sys.state_labels) + states, name=plant_sys.name)
