"""One interface for closed loops, and the one adapter onto it.

Every closed loop modalctl builds implements `ClosedLoop`: the dense route
of `closed_loop` returns a `StateSpaceLoop` (a `control.StateSpace`
subclass, so python-control's functions, indexing and ``isinstance(loop,
control.StateSpace)`` keep working), the modal route a `ModalClosedLoop`.
The analysis layer (simulation, frequency responses, H2 tables) calls only
these members, never asks which kind of loop it has: a new kind of loop
(an output-feedback loop with an estimator, a sampled or force-limited
one) is usable everywhere once it implements them.

`ClosedLoop` is a `typing.Protocol` (runtime checkable) rather than an
abstract base class: python-control's classes and user-written loops
conform by their members, and `StateSpaceLoop` and `ModalClosedLoop` also
derive from it nominally, so that type checkers verify them and
``isinstance`` is a cheap class check for them.

`as_closed_loop` wraps what a user brings (a plain `control.StateSpace`, a
`control.TransferFunction`, an object of the older ``forced_response(t,
ag)`` convention) into the interface; it is the only place that dispatches
on the type of a system.

Stability policy (see docs/errors.md): loop constructors and `simulate`
warn (`StabilityWarning`) and never raise; stationary quantities of a loop
that is not asymptotically stable are ``inf`` in results (`h2_norm`);
functions that exist only to return them (spillover variances, H2 tables,
covariances) raise ValueError naming the unstable pole; designers raise
`DesignError`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Protocol, Sequence, runtime_checkable

import control as ct
import numpy as np
import scipy.linalg as sla

from .._core.exceptions import StabilityWarning

__all__ = ["ClosedLoop", "StateSpaceLoop", "as_closed_loop", "is_system",
           "statespace_h2_norm", "expand_names", "warn_if_unstable",
           "unstable_message", "POLE_CHECK_STATES"]

#: `simulate` checks the poles of a dense loop up to this many states (one
#: dense eigenvalue solve); a modal loop's poles are always checked (cheap).
POLE_CHECK_STATES = 1000


@runtime_checkable
class ClosedLoop(Protocol):
    """What every closed loop of modalctl offers (a structural protocol).

    Attributes
    ----------
    name : str
    input_labels : list of str
        ``["ag"]`` (ground acceleration, m/s^2) for the loops of
        `closed_loop`.
    output_labels : list of str
        The default outputs, e.g. ``z[i]`` (m), ``v[i]`` (m/s), ``a[i]``
        (m/s^2), ``drift[i]`` (m), ``u[j]`` (N).
    dt : float
        0 for continuous time (every loop of `closed_loop`).
    is_linear : bool
        True for the loops of this package (the time and frequency
        responses superpose).
    modal_model : ModalModel or None
        The evaluation modes of a loop held in modal form; None for a
        dense one.

    See Also
    --------
    as_closed_loop : adapts a python-control system to it.
    StateSpaceLoop, ModalClosedLoop : the loops that implement it.

    Notes
    -----
    `frequency_response` takes `outputs` by keyword: the dense loop keeps
    python-control's ``frequency_response(omega, squeeze)`` signature.
    """

    name: str
    input_labels: list
    output_labels: list
    dt: Any
    is_linear: bool
    modal_model: Any

    def poles(self) -> np.ndarray:
        """Closed-loop poles (rad/s)."""

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The pole of largest real part if it is >= 0, else None.

        None also when finding it would cost a dense eigenvalue solve of
        more than `max_states` states.
        """

    def resolve_outputs(self, outputs: str | Sequence[str] | None = None) -> tuple:
        """Output names from names or bare prefixes (None: `output_labels`)."""

    def select(self, outputs: str | Sequence[str],
               inputs: str | Sequence[str] | None = None) -> "ClosedLoop":
        """The loop from `inputs` (default all) to `outputs` (names or prefixes)."""

    def time_response(self, t: Any, inputs: Any,
                      outputs: str | Sequence[str] | None = None
                      ) -> ct.TimeResponseData:
        """Response from rest to `inputs` at the times `t` (s)."""

    def frequency_response(self, omega: Any, *args: Any,
                           outputs: str | Sequence[str] | None = None
                           ) -> ct.FrequencyResponseData:
        """Frequency response at `omega` (rad/s) to the chosen outputs."""

    def h2_norm(self, outputs: str | Sequence[str] | None = None) -> float:
        """Joint H2 norm from the inputs to `outputs` (output unit per input
        unit, times s^-1/2); inf when it does not exist."""

    def to_statespace(self, outputs: str | Sequence[str] | None = None
                      ) -> ct.StateSpace:
        """The loop (restricted to `outputs`) as a `control.StateSpace`."""


# ----------------------------------------------------------------------
# signal names
# ----------------------------------------------------------------------
def expand_names(names, available: Sequence[str], what: str) -> list[str]:
    """Signal names from exact names or bare prefixes ("drift" -> drift[0..]).

    Raises
    ------
    TypeError
        If a name is not a str.
    ValueError
        If a name matches no signal (the message lists the prefixes), or
        none is given.
    """
    if isinstance(names, str):
        names = [names]
    out: list[str] = []
    for name in names:
        if not isinstance(name, str):
            raise TypeError(f"{what} must be signal names (str), got {name!r}")
        if name in available:
            out.append(name)
            continue
        group = [s for s in available if s.startswith(name + "[")]
        if not group:
            known = sorted({s.split("[")[0] for s in available})
            raise ValueError(f"{what}: no signal named {name!r}; the system has "
                             f"{len(available)} signals with prefixes {known} "
                             f"(e.g. {available[0]!r})")
        out.extend(group)
    if not out:
        raise ValueError(f"{what} must name at least one signal")
    return out


# ----------------------------------------------------------------------
# the H2 norm of a StateSpace
# ----------------------------------------------------------------------
def _lyapunov_h2(A, B, C, D, continuous: bool) -> float:
    """trace(C P C^T) (+ D D^T in discrete time) from the Gramian equation.

    python-control's scipy route of ``control.norm(sys, 2)`` tests the
    eigenvalues of the Gramian and returns inf when round-off leaves one
    slightly negative, which happens for many stable models of about 100
    states and more; only the trace is needed, which is accurate. With
    fewer outputs than inputs the observability equation is the smaller.
    """
    if continuous:
        if C.shape[0] < B.shape[1]:
            Wo = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
            value = np.trace(B.T @ Wo @ B)
        else:
            P = sla.solve_continuous_lyapunov(A, -B @ B.T)
            value = np.trace(C @ P @ C.T)
    else:
        P = sla.solve_discrete_lyapunov(A, B @ B.T)
        value = np.trace(C @ P @ C.T + D @ D.T)
    return float(np.sqrt(max(float(np.real(value)), 0.0)))


def statespace_h2_norm(sys: ct.StateSpace) -> float:
    """H2 norm of a StateSpace: `control.norm`, with a Lyapunov fallback.

    `control.norm` (slycot's AB13BD when installed) gives the value; when it
    returns inf for a system whose norm exists (asymptotically stable, no
    continuous-time feed-through: python-control's spurious inf, see
    `_lyapunov_h2`) the trace of the Gramian is formed directly.

    Returns
    -------
    float
        ||G||_2; inf if not asymptotically stable or, in continuous time,
        with feed-through D != 0.
    """
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    continuous = sys.isctime()
    if A.shape[0] == 0 or not np.any(C):
        if continuous:
            return 0.0 if not np.any(D) else math.inf
        return float(np.sqrt(np.sum(D * D)))
    value = float(ct.norm(sys, 2, print_warning=False))
    if math.isfinite(value):
        return value
    poles = np.linalg.eigvals(A)
    if continuous and (np.any(D) or np.max(poles.real) >= 0):
        return math.inf
    if not continuous and np.max(np.abs(poles)) >= 1:
        return math.inf
    return _lyapunov_h2(A, B, C, D, continuous)


def unstable_message(pole: complex, what: str = "the closed loop") -> str:
    """``"<what> is not asymptotically stable (pole at ... rad/s)"``."""
    return f"{what} is not asymptotically stable (pole at {pole:.4g} rad/s)"


# ----------------------------------------------------------------------
# the dense loop
# ----------------------------------------------------------------------
class StateSpaceLoop(ct.StateSpace, ClosedLoop):
    """A dense closed loop: a `control.StateSpace` with the `ClosedLoop` members.

    What ``closed_loop(..., method="direct")`` (and the other dense
    routes) returns. It is a StateSpace in every respect
    (``control.damp(loop)``, ``loop[["z[5]"], ["ag"]]``,
    ``control.feedback``, ``control.interconnect``); indexing returns a
    StateSpaceLoop again, python-control's operations (feedback, products,
    `control.c2d`) plain StateSpace objects, which `as_closed_loop` accepts.

    Parameters
    ----------
    *args, **kwargs
        As for `control.StateSpace`: the matrices ``A, B, C, D`` (SI units
        of the signals), optionally ``dt`` (s), and the keywords ``inputs``,
        ``outputs``, ``states`` and ``name``.

    See Also
    --------
    closed_loop : builds one from a structure and a controller.
    as_closed_loop : wraps a user's python-control system.
    ClosedLoop : the interface it implements.
    ModalClosedLoop : the modal route's loop.

    Examples
    --------
    >>> import control as ct, modalctl
    >>> cl = modalctl.closed_loop(modalctl.examples.six_story(), method="direct")
    >>> isinstance(cl, ct.StateSpace), isinstance(cl, modalctl.ClosedLoop)
    (True, True)
    >>> round(cl.h2_norm("z[5]"), 6) > 0
    True
    """

    @property
    def is_linear(self) -> bool:
        """True."""
        return True

    @property
    def modal_model(self) -> None:
        """None: the loop is held in physical coordinates."""
        return None

    #: The estimator's `Sensors` of a loop with ``noise[k]`` inputs (set by
    #: `closed_loop`; `simulate` draws the seeded noise from them), else None.
    sensors = None

    #: The `ModalModel` of the N evaluation modes when the states are modal
    #: coordinates ``q[j]``, ``dq[j]`` (the modal route's loop of full-state
    #: feedback or a modal filter with actuators or a delay; `closed_loop`
    #: sets it with `truncated` and ``n_modes``), else None; `simulate` then
    #: checks the excitation band (`ModeTruncationWarning`). `modal_model`
    #: stays None: the loop is a dense StateSpace all the same.
    evaluation_model = None
    truncated = False

    def __getitem__(self, key):
        sub = super().__getitem__(key)
        if type(sub) is ct.StateSpace:
            # A fresh object of python-control's: give it the interface
            # (no data of its own is added, so no copy is needed).
            sub.__class__ = StateSpaceLoop
        if self.sensors is not None and isinstance(sub, StateSpaceLoop):
            sub.sensors = self.sensors
        return sub

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The pole of largest real part (rad/s) if it is >= 0, else None.

        None also when the loop has more than `max_states` states (the
        dense eigenvalue solve costs O(n^3)). Discrete time: the pole of
        largest modulus if it is >= 1.
        """
        if self.nstates == 0 or (max_states is not None and self.nstates > max_states):
            return None
        poles = np.linalg.eigvals(np.asarray(self.A))
        if self.isctime():
            worst = poles[np.argmax(poles.real)]
            return complex(worst) if worst.real >= 0 else None
        worst = poles[np.argmax(np.abs(poles))]
        return complex(worst) if abs(worst) >= 1 else None

    def resolve_outputs(self, outputs: str | Sequence[str] | None = None) -> tuple:
        """Output names from names or bare prefixes (None: every output)."""
        if outputs is None:
            return tuple(self.output_labels)
        return tuple(expand_names(outputs, list(self.output_labels), "outputs"))

    def select(self, outputs: str | Sequence[str],
               inputs: str | Sequence[str] | None = None) -> "StateSpaceLoop":
        """The subsystem from `inputs` (default all) to `outputs`, by name or prefix."""
        outs = expand_names(outputs, list(self.output_labels), "outputs")
        ins = list(self.input_labels) if inputs is None else \
            expand_names(inputs, list(self.input_labels), "inputs")
        return self[outs, ins]

    def to_statespace(self, outputs: str | Sequence[str] | None = None
                      ) -> ct.StateSpace:
        """The loop itself, or its subsystem from every input to `outputs`."""
        if outputs is None:
            return self
        return self[list(self.resolve_outputs(outputs)), list(self.input_labels)]

    def time_response(self, t: Any, inputs: Any,
                      outputs: str | Sequence[str] | None = None
                      ) -> ct.TimeResponseData:
        """`control.forced_response` from rest (first-order hold), unsqueezed.

        Parameters
        ----------
        t : (nt,) array_like
            Times (s).
        inputs : array_like
            The inputs at those times, (nt,) for one input.
        outputs : str or sequence of str, optional
            Output names or prefixes (default every output).

        Returns
        -------
        control.TimeResponseData
            ``.y`` of shape (n_outputs, nt).
        """
        return ct.forced_response(self.to_statespace(outputs), t, inputs,
                                  initial_state=0.0, squeeze=False)

    def batch_response(self, t: Any, inputs: Any,
                       outputs: str | Sequence[str] | None = None):
        """Responses from rest to a batch of inputs (see `batch_time_response`).

        The first-order hold of `time_response`, advanced for all runs at
        once (`modalctl.loop.batched.statespace_batch`); a subclass with its
        own `time_response` (the exact delay of `DelayedLoop`) or a
        discrete-time loop runs one `time_response` per run.

        Parameters
        ----------
        t : (nt,) array_like
            Uniform times (s).
        inputs : (runs, ninputs, nt) array_like
        outputs : str or sequence of str, optional

        Returns
        -------
        BatchResponse
        """
        from .batched import BatchResponse, check_batch, fallback_batch, statespace_batch
        if type(self).time_response is not StateSpaceLoop.time_response \
                or not self.isctime():
            return fallback_batch(self, t, inputs, outputs)
        t, U = check_batch(self, t, inputs)
        sys = self.to_statespace(outputs)
        Y = statespace_batch(sys.A, sys.B, sys.C, sys.D, t, U)
        return BatchResponse(t, Y, tuple(sys.output_labels))

    def frequency_response(self, omega=None, squeeze=None, *,
                           outputs: str | Sequence[str] | None = None):
        """python-control's frequency response, optionally of some outputs.

        Without `outputs` exactly `control.StateSpace.frequency_response`;
        with them `control.frequency_response` of the subsystem to them.
        """
        if outputs is None:
            return super().frequency_response(omega, squeeze=squeeze)
        return ct.frequency_response(self.to_statespace(outputs), omega,
                                     squeeze=squeeze)

    def h2_norm(self, outputs: str | Sequence[str] | None = None) -> float:
        """Joint H2 norm to `outputs` (default all), see `statespace_h2_norm`."""
        return statespace_h2_norm(self.to_statespace(outputs))


# ----------------------------------------------------------------------
# the older forced_response(t, ag) convention
# ----------------------------------------------------------------------
class _ForcedResponseLoop:
    """A user object with ``forced_response(t, ag) -> (Y, labels)`` (simulation only)."""

    is_linear = True
    modal_model = None
    dt = 0
    input_labels = ["ag"]

    def __init__(self, system: Any):
        self.system = system
        self.name = str(getattr(system, "name", "") or "")

    @property
    def output_labels(self) -> list:
        return list(getattr(self.system, "output_labels", []))

    def unstable_pole(self, max_states: int | None = None) -> None:
        return None            # nothing to check it on

    def time_response(self, t, inputs, outputs=None) -> ct.TimeResponseData:
        if outputs is not None:
            raise TypeError("this system's forced_response(t, ag) gives all "
                            "its outputs: outputs= cannot be chosen")
        t = np.asarray(t, dtype=float)
        Y, labels = self.system.forced_response(t, np.array(inputs))
        Y, labels = np.asarray(Y, dtype=float), list(labels)
        if Y.shape != (len(labels), t.size):
            raise ValueError(f"system.forced_response must return outputs of "
                             f"shape (n_outputs, n_samples) = ({len(labels)}, "
                             f"{t.size}), got {Y.shape}")
        return ct.TimeResponseData(t, Y, inputs=np.asarray(inputs, dtype=float)[None],
                                   output_labels=labels, input_labels=["ag"],
                                   sysname=self.name, squeeze=False)


# ----------------------------------------------------------------------
# the adapter
# ----------------------------------------------------------------------
def is_system(obj: Any) -> bool:
    """True for a single system that `as_closed_loop` accepts (not a collection)."""
    return isinstance(obj, (ClosedLoop, ct.StateSpace, ct.TransferFunction))


def as_closed_loop(system: Any, *, name: str = "system",
                   legacy: bool = False) -> ClosedLoop:
    """`system` as a `ClosedLoop`: the one place that dispatches on its type.

    Parameters
    ----------
    system : ClosedLoop, control.StateSpace or control.TransferFunction
        A loop of `closed_loop` is returned as it is; a plain StateSpace
        (from the user's own code, or python-control's operations on a
        loop) becomes a `StateSpaceLoop` (a copy of its matrices, same
        names); a TransferFunction its state-space realisation
        (`control.ss`).
    name : str, optional
        How the argument is named in the error message.
    legacy : bool, optional
        Also accept an object with ``forced_response(t, ag) -> (Y,
        labels)`` (the convention `simulate` accepted before this
        interface): it can only be simulated.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    TypeError
        For anything else.

    See Also
    --------
    ClosedLoop : the interface it gives.
    closed_loop : builds a loop from a structure and a controller.

    Examples
    --------
    >>> import control as ct, modalctl
    >>> loop = modalctl.as_closed_loop(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0))
    >>> round(loop.h2_norm(), 6), loop.is_linear
    (0.707107, True)
    """
    if isinstance(system, ClosedLoop) and not isinstance(system, type):
        return system
    if isinstance(system, ct.TransferFunction):
        system = ct.ss(system)
    if isinstance(system, ct.StateSpace):
        return StateSpaceLoop(system)
    if legacy:
        if callable(getattr(system, "forced_response", None)):
            return _ForcedResponseLoop(system)
        raise TypeError(f"{name} must be a control.StateSpace (e.g. from "
                        f"closed_loop) or have a forced_response(t, ag) method, "
                        f"got {type(system).__name__}")
    raise TypeError(f"{name} must be a control.StateSpace or a ModalClosedLoop "
                    f"(from closed_loop), got {type(system).__name__}")


def warn_if_unstable(loop: ClosedLoop, what: str = "the closed loop", *,
                     max_states: int | None = POLE_CHECK_STATES,
                     stacklevel: int = 3) -> None:
    """Warn (`StabilityWarning`) if `loop` is not asymptotically stable."""
    pole = loop.unstable_pole(max_states)
    if pole is not None:
        warnings.warn(unstable_message(pole, what), StabilityWarning,
                      stacklevel=stacklevel)
