"""Closed loops of the full n-DOF structure with a modal controller.

The plant used to judge a design is always the full structure, never the
R controlled modes alone, so that spillover into the uncontrolled modes is
part of every response computed from these systems.
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np

from .controller import ModalController
from .exceptions import StabilityWarning
from .plant import output_names, plant, signal_names
from .structure import Structure

__all__ = ["closed_loop", "INTERCONNECT_LIMIT", "METHODS"]

METHODS = ("auto", "statespace", "interconnect", "direct", "modal")

# control.interconnect builds the loop symbolically from the named signals;
# it takes seconds at ~1000 states, so above this many DOFs the same
# matrices are assembled directly (the tests check both routes agree).
INTERCONNECT_LIMIT = 100


def check_loop_arguments(structure, controller, name) -> None:
    """Type checks shared by `closed_loop` and `modal_closed_loop`."""
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    if controller is not None and not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or "
                        f"mimsc) or None, got {type(controller).__name__}")
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")


def closed_loop(structure: Structure, controller: ModalController | None = None,
                *, method: str = "auto", name: str | None = None,
                n_modes: int | None = None, outputs=None,
                static_correction: bool = True):
    """The structure with the controller in feedback.

    With u = -K [z; v] the loop is x' = (A - B_u K) x + B_g a_g. The
    controller may have been designed on another (nominal) model of the
    same size: this evaluates a design on a perturbed structure.

    Up to 2000 DOFs the default is a `StateSpace` of all 2n states. Above,
    it is a `ModalClosedLoop`: the same loop in the structure's modal
    coordinates, which an MIMSC design decouples mode by mode and an IMSC
    design makes block triangular, evaluated on N modes with a static
    correction for the others; it never forms an n x n or m x 2n matrix.

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (n DOFs, m actuators).
    controller : ModalController, optional
        The controller; None gives the uncontrolled structure with the same
        signals (``u[j]`` identically zero) so the two compare directly.
    method : {"auto", "statespace", "interconnect", "direct", "modal"}, optional
        ``"interconnect"``: `control.interconnect` of `plant` and
        ``controller.statespace`` by signal name; ``"direct"``: the same
        matrices assembled directly (fast for large models);
        ``"statespace"``: interconnect up to 100 DOFs, direct above;
        ``"modal"``: a `ModalClosedLoop`; ``"auto"`` (default):
        ``"statespace"`` up to 2000 DOFs (`MODAL_LIMIT`), ``"modal"`` above.
    name : str, optional
    n_modes : int, optional
        ``"modal"`` only: number N of evaluation modes (default all up to
        2000 DOFs, else 200).
    outputs : str or sequence of str, optional
        ``"modal"`` only: its default outputs (names such as ``"z[9]"`` or
        prefixes such as ``"drift"``); default all up to 2000 DOFs, else
        those of the last DOF, ``drift[0]`` and ``u[0]``.
    static_correction : bool, optional
        ``"modal"`` only: add the quasi-static response of the truncated
        modes to displacements and drifts (default True).

    Returns
    -------
    StateSpace or ModalClosedLoop
        Input ``ag`` (m/s^2); outputs ``z[i]`` (m), ``v[i]`` (m/s), ``a[i]``
        (absolute, m/s^2), ``drift[i]`` (m), ``u[j]`` (N); for a StateSpace
        states ``z[i]``, ``v[i]``.

    Raises
    ------
    TypeError
        If the arguments are not a Structure and a ModalController.
    ValueError
        If the controller's n or m differ from the structure's, or the method
        is unknown.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> cl.ninputs, cl.noutputs
    (1, 30)
    """
    check_loop_arguments(structure, controller, name)
    if method not in METHODS:
        raise ValueError(f"method must be one of 'auto', 'statespace', "
                         f"'interconnect', 'direct' or 'modal', got {method!r}")
    n, m = structure.n, structure.m
    from .modal_closed_loop import MODAL_LIMIT, modal_closed_loop
    if method == "auto":
        method = "modal" if n > MODAL_LIMIT else "statespace"
    if method == "modal":
        return modal_closed_loop(structure, controller, n_modes=n_modes,
                                 outputs=outputs,
                                 static_correction=static_correction, name=name)
    if n_modes is not None or outputs is not None or static_correction is not True:
        raise ValueError("n_modes, outputs and static_correction apply to "
                         "method='modal' only")
    if controller is not None:
        cs = controller.structure
        if (cs.n, cs.m) != (n, m):
            raise ValueError(f"the controller was designed for n={cs.n} DOFs and "
                             f"m={cs.m} actuators, the structure has n={n}, m={m}")
    label = name or (f"{controller.kind} closed loop" if controller is not None
                     else "uncontrolled")
    P = plant(structure)
    outputs = output_names(n, m)
    if method == "statespace":
        method = "interconnect" if n <= INTERCONNECT_LIMIT else "direct"
    if controller is not None and method == "interconnect":
        sys = ct.interconnect([P, controller.statespace], inplist=["ag"],
                              outlist=outputs, inputs=["ag"], outputs=outputs,
                              states=signal_names("z", n) + signal_names("v", n),
                              name=label)
        _warn_if_unstable(sys, structure, controller)
        return sys
    A, B, C, D = (np.asarray(x) for x in (P.A, P.B, P.C, P.D))
    K = controller.K if controller is not None else np.zeros((m, 2 * n))
    Bu, Bg = B[:, :m], B[:, m:]
    Du, Dg = D[:, :m], D[:, m:]
    Acl = A - Bu @ K
    Ccl = np.vstack([C - Du @ K, -K])
    Dcl = np.vstack([Dg, np.zeros((m, 1))])
    sys = ct.ss(Acl, Bg, Ccl, Dcl, inputs=["ag"], outputs=outputs,
                states=signal_names("z", n) + signal_names("v", n), name=label)
    _warn_if_unstable(sys, structure, controller)
    return sys


# Largest model whose closed-loop poles are checked when a controller acts on
# a structure other than its design model (an eigenvalue solve of 2n states).
STABILITY_CHECK_LIMIT = 500


def _warn_if_unstable(sys: ct.StateSpace, structure: Structure,
                      controller: ModalController | None) -> None:
    """Warn when a controller makes a structure other than its own unstable.

    On its design model a modal controller keeps the loop stable by
    construction (the controlled modes are checked at design time, the
    uncontrolled ones keep their own damping). On another structure (model
    error, non-classical damping) observation and control spillover can
    destabilise it, which must not pass silently.
    """
    if controller is None or structure.n > STABILITY_CHECK_LIMIT:
        return
    same = controller.structure is structure \
        and controller.modal_model.damping_coupling == 0
    if same:
        return
    poles = np.linalg.eigvals(np.asarray(sys.A))
    worst = poles[np.argmax(poles.real)]
    if worst.real >= 0:
        warnings.warn(f"the {controller.kind} closed loop is not asymptotically "
                      f"stable on this structure: pole at {worst:.4g} rad/s "
                      f"(the controller was designed on another model)",
                      StabilityWarning, stacklevel=3)
