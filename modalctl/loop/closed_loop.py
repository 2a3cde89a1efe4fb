"""Closed loops of the full n-DOF structure with a modal controller.

The plant used to judge a design is always the full structure, never the
R controlled modes alone, so that spillover into the uncontrolled modes is
part of every response computed from these systems.
"""

from __future__ import annotations


import warnings

import control as ct
import numpy as np
import scipy.sparse as sps

from .._core.exceptions import StabilityWarning
from .compensator import output_feedback
from .estimators import check_estimator, estimator_labels
from .modal_estimator_loop import build_modal_estimator_loop, estimator_unstable_message
from .sensors import check_sensors

from ..design.controller import ModalController
from ..model.damping import ModalDamping
from .._core.signals import signal_names
from .arguments import check_controller_fits, check_loop_arguments, warn_if_unstable as _warn_if_unstable
from .interface import StateSpaceLoop
from .plant import mass_solver, output_names, plant
from ..model.structure import Structure
from .._core import config

__all__ = ["closed_loop", "route_costs", "METHODS"]

METHODS = ("auto", "statespace", "interconnect", "direct", "modal")


def closed_loop(structure: Structure, controller: ModalController | None = None,
                *, estimator=None, method: str = "auto", name: str | None = None,
                n_modes: int | None = None, outputs=None,
                static_correction: bool = True, actuator=None, delay=None,
                pade_order: int = 5, force_limit=None, sample_time: float | None = None,
                computation_delay: bool = False):
    """The structure with the controller in feedback.

    With u = -K [z; v] the loop is x' = (A - B_u K) x + B_g a_g. The
    controller may have been designed on another (nominal) model of the
    same size: this evaluates a design on a perturbed structure.

    The default route is chosen by cost (`route_costs`): a `StateSpace` of
    all 2n states, assembled directly, while it is estimated cheaper, else
    a `ModalClosedLoop`: the same loop in the structure's modal
    coordinates, which an MIMSC design decouples mode by mode and an IMSC
    design makes block triangular, on N modes (all of them where that
    costs little, see `modal_closed_loop`) with a static correction for
    the others; it never forms an n x n or m x 2n matrix. The dense route
    needs O(n^2) memory and, with modal damping, an O(n^3) eigensolution
    for C; the modal route reuses the controller's modal model. For the
    uniform shear buildings of the benchmarks (an actuator at every floor)
    the switch lies at about 60 DOFs for a controlled loop. An explicit
    damping matrix not known to be classical keeps the dense (exact) route
    up to 2000 DOFs (configuration key ``all_modes_limit``): the modal route neglects the coupling.

    Parameters
    ----------
    structure : Structure
        The structure the controller acts on (n DOFs, m actuators).
    controller : ModalController, optional
        The controller; None gives the uncontrolled structure with the same
        signals (``u[j]`` identically zero) so the two compare directly.
    estimator : KalmanFilter or ModalFilter, optional
        Output feedback: the controller acts on the estimate of
        `output_feedback` from the estimator's sensors instead of the
        exact full state. The loop then has the inputs ``ag`` and
        ``noise[k]`` (the sensors' noise, in their units) and the outputs
        ``y[k]`` after ``u[j]``, states ``z``, ``v`` and the estimator's
        ``qhat[j]``, ``dqhat[j]``; it is always checked for stability.
        ``method="modal"`` (or ``"auto"`` where `route_costs` finds it
        cheaper) gives a `ModalEstimatorLoop`
        (`modalctl.loop.modal_estimator_loop`): the same loop in modal
        coordinates, block triangular for MIMSC with D = I.
    method : {"auto", "statespace", "interconnect", "direct", "modal"}, optional
        ``"interconnect"``: `control.interconnect` of `plant` and
        ``controller.statespace`` by signal name; ``"direct"``: the same
        matrices assembled directly (fast for large models);
        ``"statespace"``: interconnect up to 100 DOFs, direct above;
        ``"modal"``: a `ModalClosedLoop`; ``"auto"`` (default): ``"direct"``
        or ``"modal"``, whichever `route_costs` estimates cheaper.
    name : str, optional
    n_modes : int, optional
        ``"modal"`` or ``"auto"`` only (giving it, `outputs` or
        `static_correction` makes ``"auto"`` take the modal route): number N
        of evaluation modes (default `default_modes`).
    outputs : str or sequence of str, optional
        ``"modal"`` or ``"auto"`` only: its default outputs
        (names such as ``"z[9]"`` or prefixes such as ``"drift"``); default
        all up to 2000 DOFs, else those of the last DOF, ``drift[0]`` and
        ``u[0]``.
    static_correction : bool, optional
        ``"modal"`` or ``"auto"`` only: add the quasi-static response of
        the truncated modes to displacements and drifts (default True).
    actuator : control.StateSpace or control.TransferFunction, optional
        Actuator dynamics between the command ``u_cmd[j]`` and the applied
        force ``u[j]``: `first_order_actuator` or any stable, proper,
        continuous system, SISO (used on every channel) or m x m
        (`ActuatorGainWarning` if its DC gain is not 1). Implementation
        effects (`actuator`, `delay`, `force_limit`) take the dense route
        (``method="direct"``), or with a Kalman filter the modal route
        (``method="modal"``, or ``"auto"`` for large n: a
        `ModalImplementedLoop`, modalctl/loop/modal_implemented.py, whose
        delay is its Pade model in the poles and the exact delay in time
        responses, as a `DelayedLoop`'s; with force limits a
        `ModalSaturatedLoop`), or with full-state feedback or a modal
        filter the modal route's dense loop on the evaluation modes (a
        `StateSpaceLoop`, `DelayedLoop` or `SaturatedLoop` of the states
        ``q[j]``, ``dq[j]`` and the actuators', the delay exact in time);
        the loop gains the
        outputs ``u_cmd[j]`` (N)
        after ``u[j]``, the actuators' states ``xa[i]``, and is always
        checked for stability. Without a controller the loop is the
        uncontrolled structure (``u`` and ``u_cmd`` identically zero, no
        actuator states).
    delay : float, optional
        One common pure delay (s, >= 0) of the commands, at the actuators.
        The loop is then a `DelayedLoop` (on the modal route a
        `ModalImplementedLoop`): its matrices, `poles`, frequency
        responses and H2 norms are those of the Pade approximation of order
        `pade_order` (states ``xd[i]``), its time response (`simulate`)
        has the exact delay (method of steps, error O(h^2) in the step).
    pade_order : int, optional
        Order of the delay's Pade approximation in LTI analysis (default 5).
    force_limit : float or sequence of float, optional
        Force limits (N, > 0; one for every actuator or one each): the
        command is clipped before the actuators. The loop is then a
        `SaturatedLoop` (nonlinear; a `ModalSaturatedLoop` on the modal
        route): `simulate` integrates it (the fixed-step scheme of
        modalctl/loop/saturation.py, global error O(h^2)) and reports
        ``time_saturated``; its frequency-domain quantities are those of
        the unsaturated loop (`SaturationWarning`).
    sample_time : float, optional
        A digital controller sampled every `sample_time` s (zero-order
        hold): a `SampledLoop` (loop/sampled.py; dense routes only). The
        modal gains are unchanged; a Kalman filter becomes the discrete
        Kalman filter of its design model's ZOH equivalent. Its
        frequency-domain members describe the discrete equivalent at the
        sample instants (z-plane poles); its time response is exact
        between samples. With `force_limit` each command is clipped at its
        sample: a `SampledSaturatedLoop` (exact in time too; frequency
        quantities of the unsaturated loop, `SaturationWarning`).
    computation_delay : bool, optional
        With `sample_time`: u_k is computed from the readings at t_{k-1}
        (one sample of computation delay; the Kalman filter in predictor
        form). Default False: u_k from y_k (current form).

    Returns
    -------
    StateSpaceLoop, ModalClosedLoop, ModalEstimatorLoop or SampledLoop
        All implement `ClosedLoop` (loop/interface.py); a `StateSpaceLoop`
        is a `control.StateSpace`. Input ``ag`` (m/s^2); outputs ``z[i]`` (m), ``v[i]`` (m/s), ``a[i]``
        (absolute, m/s^2), ``drift[i]`` (m), ``u[j]`` (N); for a StateSpace
        states ``z[i]``, ``v[i]``.

    Raises
    ------
    TypeError
        If the arguments are not a Structure and a ModalController, or
        sample_time or computation_delay are of the wrong type.
    ValueError
        If the controller's n or m differ from the structure's, the method
        is unknown, a dense route is asked for above 5000 DOFs, or an
        estimator is given without a controller or was built for another
        controller; a delay < 0, a force limit <= 0 or of the wrong count, an
        actuator of the wrong size, unstable, improper or discrete; a
        sample time that is not positive and finite, at least pi / omega_max
        of the controller (`sampled_loop`), given without a controller, or
        computation_delay without a sample time.
    NotImplementedError
        For actuator, delay or force_limit on the modal route without a
        controller, or on the dense route above 5000 DOFs; for a sampled
        loop on the modal route.

    Warns
    -----
    StabilityWarning
        If the controller makes a structure other than its design model
        unstable, or a loop with an estimator is not asymptotically stable
        (the stability policy: constructors warn, never raise); a sampled
        loop is always checked (|z| < 1).
    SamplingWarning
        Fewer than 10 samples per period of the controller's fastest mode.
    AliasingWarning
        Uncontrolled modes above the Nyquist frequency pi / sample_time.

    See Also
    --------
    imsc, mimsc : the controllers it closes the loop with.
    modal_closed_loop : the modal route directly.
    as_closed_loop : the same interface for a user's system.
    simulate : its time response to a ground motion.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1))
    >>> cl.ninputs, cl.noutputs
    (1, 30)

    First-order actuators and a 5 ms delay (Pade in the poles, exact in
    `simulate`):

    >>> cl = modalctl.closed_loop(b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1),
    ...                           actuator=modalctl.first_order_actuator(0.01),
    ...                           delay=0.005)
    >>> type(cl).__name__, cl.output_labels[-1], cl.delay_approximation
    ('DelayedLoop', 'u_cmd[5]', 'Pade order 5')
    """
    check_loop_arguments(structure, controller, name)
    if method not in METHODS:
        raise ValueError(f"method must be one of 'auto', 'statespace', "
                         f"'interconnect', 'direct' or 'modal', got {method!r}")
    check_controller_fits(structure, controller)
    n, m = structure.n, structure.m
    if sample_time is not None or computation_delay is not False:
        # a digital controller: loop/sampled.py
        from .sampled import sampled_loop
        if sample_time is None:
            raise ValueError("computation_delay needs a sample_time (a sampled "
                             "controller)")
        return sampled_loop(structure, controller, sample_time=sample_time,
                            computation_delay=computation_delay, estimator=estimator,
                            actuator=actuator, delay=delay, force_limit=force_limit,
                            name=name, method=method,
                            modal_options=n_modes is not None or outputs is not None
                            or static_correction is not True)
    if actuator is not None or delay is not None or force_limit is not None:
        from .implemented import implemented_loop     # implementation effects
        return implemented_loop(
            structure, controller, estimator=estimator, actuator=actuator, delay=delay,
            pade_order=pade_order, force_limit=force_limit, method=method, name=name,
            modal_options=n_modes is not None or outputs is not None
            or static_correction is not True, n_modes=n_modes, outputs=outputs,
            static_correction=static_correction)
    if estimator is not None:
        if controller is None:
            raise ValueError("an estimator needs a controller (got controller=None)")
        return _estimator_loop(structure, controller, estimator, method, name,
                               n_modes, outputs, static_correction)
    from .modal_closed_loop import modal_closed_loop
    modal_options = n_modes is not None or outputs is not None \
        or static_correction is not True
    if method == "auto":
        # Options of the modal route ask for it; else the cheaper route.
        method = "modal" if modal_options else _auto_route(structure, controller, n_modes)
    if method == "modal":
        return modal_closed_loop(structure, controller, n_modes=n_modes,
                                 outputs=outputs,
                                 static_correction=static_correction, name=name)
    if modal_options:
        raise ValueError("n_modes, outputs and static_correction apply to "
                         "method='modal' (or 'auto') only")
    if n > config.get("dense_plant_limit"):
        raise ValueError(f"a dense closed loop of {n} DOFs would have {2 * n} "
                         f"states; above {config.get('dense_plant_limit')} DOFs use "
                         f"method='modal' (or 'auto')")
    label = name or (f"{controller.kind} closed loop" if controller is not None
                     else "uncontrolled")
    outputs = output_names(n, m)
    if method == "statespace":
        method = "interconnect" if n <= config.get("interconnect_limit") else "direct"
    if controller is not None and method == "interconnect":
        sys = StateSpaceLoop(ct.interconnect(
            [plant(structure), controller.statespace], inplist=["ag"],
            outlist=outputs, inputs=["ag"], outputs=outputs,
            states=signal_names("z", n) + signal_names("v", n), name=label))
        _warn_if_unstable(sys, structure, controller)
        return sys
    # python-control copies the matrices it is given: give it zero-strided
    # placeholders and fill its own copies of A and C in place, so that the
    # loop is held once (2n x 2n and (4n + m) x 2n), not twice.
    B = np.zeros((2 * n, 1))
    B[n:, 0] = -np.asarray(structure.r, dtype=float)
    zA, zC = _zeros(2 * n, 2 * n), _zeros(4 * n + m, 2 * n)
    sys = StateSpaceLoop(zA, B, zC, np.zeros((4 * n + m, 1)), inputs=["ag"],
                         outputs=outputs, states=signal_names("z", n) + signal_names("v", n),
                         name=label)
    A, C = sys.A, sys.C
    if not (A.flags.writeable and C.flags.writeable and not np.may_share_memory(A, zA)
            and not np.may_share_memory(C, zC)):   # a python-control keeping views
        A, C = np.zeros(A.shape), np.zeros(C.shape)
        _fill_direct(structure, controller, A, C)
        sys = StateSpaceLoop(A, B, C, np.zeros((4 * n + m, 1)), inputs=["ag"],
                             outputs=outputs,
                             states=signal_names("z", n) + signal_names("v", n),
                             name=label)
    else:
        _fill_direct(structure, controller, A, C)
    _warn_if_unstable(sys, structure, controller)
    return sys


def _estimator_loop(structure, controller, estimator, method, name, n_modes, outputs,
                    static_correction):
    """The dense loop of the structure with an output-feedback compensator."""
    check_estimator(controller, estimator)
    check_sensors(estimator.sensors, structure.n)
    modal_options = n_modes is not None or outputs is not None \
        or static_correction is not True
    if method == "auto":
        # Options of the modal route ask for it; else the cheaper route.
        cost = route_costs(structure, controller, n_modes, estimator=estimator)
        faster = cost["dense"][0] > config.get("dense_preference") * cost["modal"][0]
        method = "modal" if modal_options or faster else "direct"
    if method == "modal":
        return build_modal_estimator_loop(structure, controller, estimator,
                                          n_modes=n_modes, outputs=outputs,
                                          static_correction=static_correction,
                                          name=name, stacklevel=4)
    if modal_options:
        raise ValueError("n_modes, outputs and static_correction apply to "
                         "method='modal' (or 'auto') only")
    n, m = structure.n, structure.m
    if n > config.get("dense_plant_limit"):
        raise ValueError(f"a dense closed loop of {n} DOFs would have {2 * n} "
                         f"states; above {config.get('dense_plant_limit')} DOFs use "
                         f"method='modal' (or 'auto')")
    label = name or f"{controller.kind} closed loop with {estimator.kind}"
    P = plant(structure, sensors=estimator.sensors)
    K = output_feedback(controller, estimator)
    outputs = output_names(n, m) + estimator.sensors.labels
    inputs = ["ag"] + estimator.sensors.noise_labels
    states = signal_names("z", n) + signal_names("v", n) + estimator_labels(estimator)
    if method == "interconnect" or (method == "statespace"
                                    and n <= config.get("interconnect_limit")):
        sys = StateSpaceLoop(ct.interconnect([P, K], inputs=inputs, outputs=outputs,
                                             states=states, name=label,
                                             check_unused=False))
    else:
        A, B, C, D = close_output_feedback(P, K, m)
        sys = StateSpaceLoop(A, B, C, D, inputs=inputs, outputs=outputs,
                             states=states, name=label)
    # The separation principle holds on the design model only: always check.
    pole = sys.unstable_pole()
    if pole is not None:
        warnings.warn(estimator_unstable_message(controller, estimator, pole),
                      StabilityWarning, stacklevel=3)
    sys.sensors = estimator.sensors         # for simulate's seeded noise
    return sys


def close_output_feedback(P: ct.StateSpace, K: ct.StateSpace, m: int) -> tuple:
    """(A, B, C, D) of plant P (inputs [u; w], outputs [o; y]) with u = K(y).

    The last ``K.ninputs`` outputs of P are the measurements y, its first m
    inputs the forces u; the closed loop keeps the inputs w and has the
    outputs [o; u; y]. u = Cc xc + Dc y with y = Cy x + Dyu u + Dyw w is
    solved for u (I - Dc Dyu must be invertible; it is I when either the
    compensator or the sensors have no feed-through).
    """
    p = K.ninputs
    Ap, Bp, Cp, Dp = (np.asarray(x, dtype=float) for x in (P.A, P.B, P.C, P.D))
    Ac, Bc, Cc, Dc = (np.asarray(x, dtype=float) for x in (K.A, K.B, K.C, K.D))
    Bu, Bw = Bp[:, :m], Bp[:, m:]
    Cy, Dyu, Dyw = Cp[-p:], Dp[-p:, :m], Dp[-p:, m:]
    E = np.eye(m) - Dc @ Dyu
    # u = Kx x + Kc xc + Kw w
    Kx = np.linalg.solve(E, Dc @ Cy)
    Kc = np.linalg.solve(E, Cc)
    Kw = np.linalg.solve(E, Dc @ Dyw)
    A = np.block([[Ap + Bu @ Kx, Bu @ Kc],
                  [Bc @ (Cy + Dyu @ Kx), Ac + Bc @ Dyu @ Kc]])
    B = np.vstack([Bw + Bu @ Kw, Bc @ (Dyw + Dyu @ Kw)])
    Cpl = np.hstack([Cp + Dp[:, :m] @ Kx, Dp[:, :m] @ Kc])
    Dpl = Dp[:, m:] + Dp[:, :m] @ Kw
    no = Cp.shape[0] - p
    C = np.vstack([Cpl[:no], np.hstack([Kx, Kc]), Cpl[no:]])
    D = np.vstack([Dpl[:no], Kw, Dpl[no:]])
    return A, B, C, D


def _zeros(rows: int, cols: int) -> np.ndarray:
    """A read-only (rows, cols) array of zeros that takes no memory."""
    return np.broadcast_to(np.zeros(1), (rows, cols))


def _fill_direct(structure: Structure, controller: ModalController | None,
                 A: np.ndarray, C: np.ndarray) -> None:
    """Write the closed loop's A and C (zeros on entry) from the factored gains.

    With K = P [g1 F, g2 F] (F the R x n modal filter) the feedback term
    B_u K = (M^-1 D P) [g1 F, g2 F] costs O(n^2 R), never the O(n^2 m) of
    forming K and multiplying (m = n for an actuator at every floor); the
    absolute-acceleration rows of C are the lower block rows of A.
    """
    n = structure.n
    solve = mass_solver(structure.M)
    np.fill_diagonal(A[:n, n:], 1.0)
    lower = A[n:]
    solve(structure.K, out=lower[:, :n])
    solve(structure.C, out=lower[:, n:])
    np.negative(lower, out=lower)
    if controller is not None:
        F = np.asarray(controller.modal_filter)
        GF = np.hstack([controller.g1[:, None] * F, controller.g2[:, None] * F])
        P = np.asarray(controller.P)
        lower -= solve(structure.D @ P) @ GF
        np.negative(P @ GF, out=C[4 * n:])
    np.fill_diagonal(C[:n, :n], 1.0)
    np.fill_diagonal(C[n:2 * n, n:], 1.0)
    C[2 * n:3 * n] = lower
    drift = C[3 * n:4 * n, :n]
    np.fill_diagonal(drift, 1.0)
    np.fill_diagonal(drift[1:], -1.0)


# ----------------------------------------------------------------------
# route choice by cost
# ----------------------------------------------------------------------
# Unit costs of the cost model, on one core (only their ratios and the fixed
# terms matter for the choice). The dense route writes every entry of its
# 2n x 2n A and (4n + m) x 2n C twice (assembly, then python-control's copy)
# and python-control checks every signal name; the modal route works on
# n x N and N x R arrays.
_FLOP = 1.0 / 6e9        # s per floating-point operation (BLAS 3, one thread)
_BYTE = 1.0 / 2e9        # s per byte allocated and written
_NAME = 1e-6             # s per signal name of a StateSpace
_DENSE_FIXED = 1.5e-4    # s: set-up of a StateSpace
_MODAL_FIXED = 3e-4      # s: the modal route's many small array operations
_CORE_MODE = 1e-5        # s per mode of the modal route's dense core
_EIGH_FIXED = 5e-5       # s: set-up of one dense eigensolution
_EIGH_FLOPS = 1.5        # x n^3: modal_analysis, dense solver, every mode
_EIGH_BYTES = 400.0      # x n^2: its work arrays, normalisation and checks
_C_FLOPS = 16.0          # x n^3: forming a modal-damping C (eigh, M Phi, products)
# (fitted on the benchmark building, one BLAS thread, tracemalloc off; see
# benchmarks/RESULTS.md, "Route switch")
_EIG_FLOPS = 25.0        # x n^3: dense non-symmetric eigvals (Hessenberg QR)
_LABEL_BYTES = 80        # bytes of one output name held by a ModalClosedLoop


def _nnz(mat) -> int:
    return int(mat.nnz) if sps.issparse(mat) else int(np.prod(np.shape(mat)))


def route_costs(structure: Structure, controller: ModalController | None = None,
                n_modes: int | None = None, *, estimator=None) -> dict:
    """Estimated time (s) and peak memory (bytes) of the dense and modal routes.

    The model `closed_loop(method="auto")` chooses by: it counts the
    floating-point operations and the bytes each route allocates (the
    dense route's O(n^2) matrices, a dense eigensolution where one is
    needed, the stability check on a foreign structure; the modal route's
    modal analysis unless the controller's modal model is reused, its
    n x N and N x R products and its dense core). The unit costs are
    nominal (5 GFLOP/s, 2 GB/s); only their ratios matter for the choice.

    Parameters
    ----------
    structure : Structure
    controller : ModalController, optional
    n_modes : int, optional
        Evaluation modes of the modal route (its default otherwise).
    estimator : KalmanFilter, optional
        A loop with an estimator: the dense route builds the plant with
        its sensors and the compensator (2n + 2k states, every product
        with the m actuator columns) and always checks the poles; the
        modal route's core holds the estimator's 2k states beside the
        controlled modes (an MIMSC design with an actuator at every DOF)
        or beside every evaluation mode (any other design, whose control
        spillover couples them).

    Returns
    -------
    dict
        ``{"dense": (seconds, bytes), "modal": (seconds, bytes)}``.
    """
    from .modal_closed_loop import default_modes
    n, m = structure.n, structure.m
    R = controller.n_controlled if controller is not None else 0
    same = controller is not None and controller.structure is structure
    classical_given = structure.C_given is None
    # --- dense: A (2n x 2n) and C ((4n + m) x 2n), held once.
    result = 8.0 * (4 * n * n + 2 * n * (4 * n + m))
    peak = result + (8.0 * n * n if sps.issparse(structure.K) else 0.0)   # K.toarray()
    flops, fixed = 4.0 * n * n * R + 4.0 * m * n * R, _DENSE_FIXED
    if "C" not in structure.__dict__ and classical_given and \
            isinstance(structure.damping, ModalDamping):
        flops += _C_FLOPS * n ** 3               # forming C needs every mode
        fixed += _EIGH_FIXED
        peak = max(peak, result + 8.0 * 5 * n * n)
    if not _diagonal(structure.M):
        flops += n ** 3 / 3 + 4.0 * n ** 3       # Cholesky, M^-1 K and M^-1 C
    if controller is not None and n <= config.get("stability_check_limit") and not (
            same and controller.modal_model.damping_coupling == 0):
        flops += _EIG_FLOPS * (2 * n) ** 3
        peak = max(peak, result + 8.0 * 2 * (2 * n) ** 2)
    names = 2 * n + 4 * n + m + 1
    dense = (fixed + flops * _FLOP + 2 * result * _BYTE + names * _NAME, peak)
    # --- modal: N modes, a dense core of 2 nc states.
    N = default_modes(structure, controller) if n_modes is None else int(n_modes)
    mm = controller.modal_model if controller is not None else None
    reuse = same and mm.n_modes >= N
    nc = 0 if controller is None else R if same else N
    flops, peak, work = 0.0, 0.0, 0.0
    fixed = _MODAL_FIXED + _CORE_MODE * nc
    if not reuse:
        sparse = sps.issparse(structure.M) or sps.issparse(structure.K)
        if not sparse or n <= config.get("dense_eigen_limit") and N > n // 4 \
                or n <= config.get("dense_eigen_small"):
            flops += _EIGH_FLOPS * n ** 3
            work += _EIGH_BYTES * n * n
            fixed += _EIGH_FIXED
            peak += 8.0 * 11 * n * n              # eigh's copies and work arrays
        else:   # Lanczos or the tridiagonal solver: a few n x N blocks
            flops += 40.0 * n * N * N
            peak += 8.0 * 4 * n * N
    flops += 4.0 * n * N * R + 2.0 * _nnz(structure.D) * R + _EIG_FLOPS * (2 * nc) ** 3
    peak += 8.0 * (3 * n * R + 4 * N * R + 3 * (2 * nc) ** 2 + 6 * N) \
        + _LABEL_BYTES * (4 * n + m) + 5e4       # default output names, small arrays
    if N < n:   # static correction: one solve with K for R + 1 columns
        flops += 50.0 * n * (R + 1)
        peak += 8.0 * 3 * n * (R + 1)
    modal = (fixed + flops * _FLOP + (peak + work) * _BYTE, peak)
    if estimator is not None:
        dense, modal = _estimator_costs(structure, controller, estimator, N, dense, modal)
    return {"dense": dense, "modal": modal}


def _estimator_costs(structure, controller, estimator, N: int, dense, modal) -> tuple:
    """`route_costs` of a loop with an estimator (see there)."""
    n, m = structure.n, structure.m
    k2, p = estimator.n_states, estimator.sensors.p
    ns = 2 * n + k2
    # dense: the plant with sensors (A, B, C, D), the closed loop (A, B, C,
    # D) from products with the m force columns, and the pole check.
    plant_bytes = 8.0 * (4 * n * n + 2 * n * (m + 1 + p) + (4 * n + p) * (2 * n + m + 1 + p))
    loop_bytes = 8.0 * (ns * ns + ns * (1 + p) + (4 * n + m + p) * (ns + 1 + p))
    flops = 24.0 * n * n * m + _EIG_FLOPS * ns ** 3
    names = ns + 4 * n + m + 2 * p + 1
    dense = (dense[0] + flops * _FLOP + 2 * (plant_bytes + loop_bytes) * _BYTE
             + names * _NAME, max(dense[1], plant_bytes + 2 * loop_bytes))
    # modal: the observation rows (p x N), the core's eigenvalues and the
    # blocks' Sylvester solutions.
    R = controller.n_controlled
    decoupled = controller.kind == "MIMSC" and m == n
    nc = 2 * (R if decoupled else N) + k2
    flops = _EIG_FLOPS * nc ** 3 + 8.0 * N * nc * nc + 4.0 * n * N * p
    peak = 8.0 * (N * nc * 4 + 3 * nc * nc)
    modal = (modal[0] + _MODAL_FIXED + flops * _FLOP + peak * _BYTE, modal[1] + peak)
    return dense, modal


def _diagonal(M) -> bool:
    if sps.issparse(M):
        c = sps.coo_matrix(M)
        return bool(np.all(c.row == c.col))
    M = np.asarray(M)
    return np.count_nonzero(M) == np.count_nonzero(np.diag(M))



def _auto_route(structure: Structure, controller, n_modes) -> str:
    """'direct' or 'modal': the modal route once `route_costs` estimates it
    ``config.get("dense_preference")`` (1.25) times faster than the dense one.

    The modal route neglects non-classical damping: with an explicit C that
    is not known to be classical the dense (exact) route is kept up to
    ``all_modes_limit`` DOFs (see `modalctl.config`).
    """
    if structure.C_given is not None and structure.n <= config.get("all_modes_limit"):
        mm = controller.modal_model if controller is not None else None
        if mm is None or mm.structure is not structure or mm.damping_coupling > 0:
            return "direct"
    cost = route_costs(structure, controller, n_modes)
    (td, _), (tm, _) = cost["dense"], cost["modal"]
    return "modal" if td > config.get("dense_preference") * tm else "direct"
