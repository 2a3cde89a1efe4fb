"""Estimators of a modal controller's states from a few sensors.

A modal controller needs the modal coordinates q_c and velocities q_c' of
its R modes; a building measures a few channels (`sensors`). Two
estimators give them:

- `kalman_filter`: the steady-state Kalman-Bucy filter on the truncated
  modal design model of the controlled modes (plus any `extra_modes`),
  with the ground acceleration as process noise. With accelerometers the
  measurement carries the ground acceleration too, so process and
  measurement noise are correlated; the Riccati equation then has a cross
  term, which `control.lqe` does not take: it is solved with
  `control.care`'s ``S`` argument.
- `modal_filter`: the static least-squares modal filter from displacement
  (or drift) and velocity sensors, q_c = F_z y_z, q_c' = F_v y_v.

Both record the observation spillover, what the uncontrolled modes put
into the estimate, which with the control spillover of an IMSC design can
destabilise the loop (Balas 1978); see `spillover`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .._core.pycontrol import care
from .._core.validation import check_positive_scalar, readonly
from ..design.controller import ModalController, resolve_modes
from .sensors import Sensors, check_sensors, modal_sensor_matrices

__all__ = ["KalmanFilter", "kalman_filter", "ModalFilter", "modal_filter",
           "design_model", "check_estimator"]

#: A mode counts as unobservable when every sensor reads at most this
#: fraction of the mode shape's largest value (a node at every sensor).
NODE_TOLERANCE = 1e-9


def _check_controller(controller: Any) -> ModalController:
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or "
                        f"mimsc), got {type(controller).__name__}")
    return controller


def design_model(controller: ModalController, modes: Sequence[int], sens: Sensors) -> dict:
    """The truncated modal design model of `modes`, with the sensors' rows.

    States x = [q; q'] of the modes in order (the controller's modal units),
    x' = A x + B u + G a_g, y = C x + D u + H a_g + noise.
    """
    mm = controller.modal_model
    s = mm.structure
    idx = list(modes)
    k = len(idx)
    phi = mm.Phi[:, idx]
    w2 = mm.omega[idx] ** 2
    cw = mm.two_xi_omega[idx]
    L = np.asarray(phi.T @ s.D) / mm.m_star[idx][:, None]
    gamma = mm.participation[idx]
    A = np.block([[np.zeros((k, k)), np.eye(k)], [-np.diag(w2), -np.diag(cw)]])
    B = np.vstack([np.zeros((k, s.m)), L])
    G = np.concatenate([np.zeros(k), -gamma])
    C, D, H = modal_sensor_matrices(phi, w2, cw, L, gamma, np.asarray(s.r, dtype=float), sens)
    return dict(A=A, B=B, G=G, C=C, D=D, H=H, phi=phi)


def gain_matrix(controller: ModalController, k: int) -> np.ndarray:
    """K_m (m x 2k) with u = -K_m [q; q'] on k estimated modes, the R
    controlled ones first (Eq. 8: u = -G1 q_c - G2 q_c')."""
    R = controller.n_controlled
    K = np.zeros((controller.structure.m, 2 * k))
    K[:, :R] = controller.G1
    K[:, k:k + R] = controller.G2
    return K


def _node_check(phi: np.ndarray, sens: Sensors, modes: Sequence[int]) -> None:
    """ValueError if every sensor sits at a node of one of the modes."""
    drift = phi - np.vstack([np.zeros((1, phi.shape[1])), phi[:-1]])
    for col, j in enumerate(modes):
        shape, dshape = np.abs(phi[:, col]), np.abs(drift[:, col])
        seen = [(dshape[i] / max(dshape.max(), 1e-300)) if g == "drift"
                else shape[i] / max(shape.max(), 1e-300)
                for g, i in zip(sens.groups, sens.indices)]
        if max(seen) <= NODE_TOLERANCE:
            raise ValueError(f"mode {j} cannot be estimated: every sensor "
                             f"({', '.join(sens.channels)}) is at a node of it, so "
                             f"(A, C) is not detectable for that mode; move or add "
                             f"a sensor, or estimate other modes")


@dataclass(frozen=True, eq=False)
class KalmanFilter:
    """Steady-state Kalman-Bucy estimator of modal states (see `kalman_filter`).

    On the design model x' = A x + B u + G a_g + w_f, y = C x + D u + H a_g
    + n with x = [q; q'] of the estimated `modes` (q in the controller's
    modal units, m for dimensionless mode shapes), the estimate obeys

    .. math::

        \\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x - D u).

    Attributes
    ----------
    controller : ModalController
    sensors : Sensors
    modes : tuple of int
        Zero-based indices of the estimated modes: the controller's, then
        the extra ones.
    L : (2k, p) ndarray
        Kalman gain (modal state per sensor unit).
    P : (2k, 2k) ndarray
        Steady-state error covariance of [q; q'] (m^2, m^2/s, m^2/s^2 for
        dimensionless mode shapes).
    error_poles : (2k,) ndarray
        Eigenvalues of A - L C (rad/s).
    A, B, G, C, D, H : ndarray
        The design model (B for u, G and H for a_g).
    QN, RN, NN : ndarray
        Process-noise (a_g, then fictitious modal forces), measurement-noise
        and cross covariance intensities, python-control's meaning.
    S0 : float
        Ground-acceleration PSD ((m/s^2)^2 s), W = 2 pi S0.
    process_noise : (k,) ndarray
        Fictitious modal-force PSDs ((m/s^2)^2 s per mode).
    """

    controller: ModalController
    sensors: Sensors
    modes: tuple
    L: np.ndarray
    P: np.ndarray
    error_poles: np.ndarray
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    G: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    H: np.ndarray = field(repr=False)
    QN: np.ndarray = field(repr=False)
    RN: np.ndarray = field(repr=False)
    NN: np.ndarray = field(repr=False)
    S0: float = 0.0
    process_noise: np.ndarray = field(default=None, repr=False)

    kind = "Kalman filter"

    @property
    def n_states(self) -> int:
        """2k, the estimator's states."""
        return 2 * len(self.modes)

    @property
    def state_labels(self) -> list[str]:
        """``qhat[j]``, ``dqhat[j]`` named by the zero-based mode index j."""
        return [f"qhat[{j}]" for j in self.modes] + [f"dqhat[{j}]" for j in self.modes]

    @property
    def observation_spillover(self) -> np.ndarray:
        """L C_u (2k x 2(N - k)): what the modes not estimated put into
        the estimate's derivative, per unit of their [q; q'] (1/s, 1/s^2).

        On the modes of the controller's modal model that are not estimated
        (accelerometer feed-through from u aside, see `spillover`).
        """
        mm = self.controller.modal_model
        other = [j for j in range(mm.n_modes) if j not in self.modes]
        if not other:
            return np.zeros((self.n_states, 0))
        Cu = design_model(self.controller, other, self.sensors)["C"]
        return self.L @ Cu

    def __repr__(self) -> str:
        wn = np.abs(self.error_poles)
        zeta = -self.error_poles.real / np.where(wn > 0, wn, 1.0)
        order = np.argsort(wn)
        poles = ", ".join(f"{wn[i]:.4g} rad/s ({100 * zeta[i]:.2f} %)"
                          for i in order[::2]) if self.n_states else ""
        return (f"KalmanFilter(modes {list(self.modes)} of the "
                f"{self.controller.kind} design, {self.sensors.p} sensors "
                f"{list(self.sensors.channels)}, S0={self.S0:.4g}; error poles "
                f"{poles})")


def kalman_filter(controller: ModalController, sensors: Sensors, *, S0: float,
                  process_noise: float | Sequence[float] | None = None,
                  extra_modes: int | Sequence[int] | None = None) -> KalmanFilter:
    """Steady-state Kalman-Bucy filter of a controller's modal states.

    The design model is the truncated modal plant of the controller's
    modes (and `extra_modes`): x' = A x + B u + G a_g, y = C x + D u + H a_g
    + n, with the ground acceleration white of intensity W = 2 pi S0 and
    the sensor noise of intensity RN = 2 pi diag(S). An accelerometer reads
    the ground acceleration through H, so the noises w = G a_g and
    v = H a_g + n are correlated, with NN = G W H^T. The error covariance P
    solves the filter Riccati equation with that cross term,

    .. math::

        A P + P A^T - (P C^T + N) R^{-1} (C P + N^T) + G W G^T = 0,
        \\quad R = H W H^T + R_N, \\quad L = (P C^T + N) R^{-1},

    solved by `control.care` on the dual (A^T, C^T) with its ``S``
    argument; without accelerometers N = 0 and this is `control.lqe`.

    Parameters
    ----------
    controller : ModalController
        The design whose modal states are estimated.
    sensors : Sensors
        The measured channels and their noise (every noise > 0).
    S0 : float
        Two-sided PSD of the ground acceleration per rad/s ((m/s^2)^2 s),
        >= 0.
    process_noise : float or sequence of float, optional
        Fictitious modal-force PSDs added to each estimated mode's
        acceleration equation ((m/s^2)^2 s for dimensionless mode shapes;
        one value or one per estimated mode). The ground acceleration alone
        is rank one, so modes it hardly excites get little gain; a small
        value makes the filter robust to the forces it does not model.
    extra_modes : int or sequence of int, optional
        Uncontrolled modes to estimate as well (zero-based), e.g. to
        account for a mode that would otherwise spill into the estimate.

    Returns
    -------
    KalmanFilter

    Raises
    ------
    TypeError
        If the controller or sensors are of the wrong type.
    ValueError
        If the sensors were made for another size of structure, a sensor
        has zero noise (the measurement covariance is then not positive
        definite), every sensor sits at a node of an estimated mode (the
        pair is not detectable), an extra mode is controlled already or
        outside the modal model, S0 or a process noise is negative, or
        there is no process noise at all.

    See Also
    --------
    modal_filter : the static estimator from displacement and velocity sensors.
    output_feedback : the controller with this estimator as a compensator.
    closed_loop, spillover : the loop and its spillover with the estimator.

    References
    ----------
    .. [1] M. J. Balas, "Active control of flexible systems", J. Optim.
       Theory Appl. 25 (1978) 415-436.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    >>> kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    >>> kf.L.shape, bool(all(kf.error_poles.real < 0))
    ((4, 2), True)
    """
    controller = _check_controller(controller)
    check_sensors(sensors, controller.structure.n)
    S0 = check_positive_scalar(S0, "S0", allow_zero=True)
    mm = controller.modal_model
    modes = list(controller.modes)
    if extra_modes is not None:
        extra = resolve_modes(extra_modes, mm.n_modes, name="extra_modes")
        both = sorted(set(extra) & set(modes))
        if both:
            raise ValueError(f"extra_modes: mode {both[0]} is controlled already "
                             f"(the controller's modes are {modes})")
        modes += list(extra)
    k = len(modes)
    if process_noise is None:
        Wf = np.zeros(k)
    else:
        Wf = _psd_vector(process_noise, k, "process_noise")
    zero = np.flatnonzero(sensors.noise <= 0)
    if zero.size:
        j = int(zero[0])
        raise ValueError(f"the measurement noise covariance RN = 2 pi diag(S) is "
                         f"not positive definite: sensor {j} ({sensors.channels[j]}) "
                         f"has zero noise; a Kalman filter needs every sensor noisy")
    if S0 == 0 and not np.any(Wf > 0):
        raise ValueError("no process noise: with S0 = 0 and no process_noise the "
                         "Kalman gain is zero; give S0 > 0 or process_noise")
    dm = design_model(controller, modes, sensors)
    _node_check(dm["phi"], sensors, modes)
    A, C, G, H = dm["A"], dm["C"], dm["G"], dm["H"]
    Gt = np.hstack([G[:, None], np.vstack([np.zeros((k, k)), np.eye(k)])])
    Ht = np.hstack([H[:, None], np.zeros((sensors.p, k))])
    QN = 2.0 * math.pi * np.diag(np.concatenate([[S0], Wf]))
    RN = sensors.noise_covariance
    Rt = Ht @ QN @ Ht.T + RN
    NN = Gt @ QN @ Ht.T
    Q = Gt @ QN @ Gt.T
    # care refuses a Q or R whose round-off asymmetry exceeds its absolute
    # tolerance (large participation factors of a tall building).
    Q, Rt = 0.5 * (Q + Q.T), 0.5 * (Rt + Rt.T)
    try:
        P, poles, Lt = care(A.T, C.T, Q, Rt, NN)
    except Exception as exc:    # python-control's ControlArgument, slycot errors
        raise ValueError(f"the Kalman filter Riccati equation has no stabilising "
                         f"solution (is (A, C) detectable from the sensors "
                         f"{list(sensors.channels)}?): {exc}") from None
    L = np.asarray(Lt).T
    poles = np.linalg.eigvals(A - L @ C)
    return KalmanFilter(controller, sensors, tuple(int(j) for j in modes), readonly(L),
                        readonly(0.5 * (P + P.T)), readonly(poles), readonly(A),
                        readonly(dm["B"]), readonly(G), readonly(C), readonly(dm["D"]),
                        readonly(H), readonly(QN), readonly(RN), readonly(NN), S0,
                        readonly(Wf))


def _psd_vector(value: Any, k: int, name: str) -> np.ndarray:
    if isinstance(value, (bool, str)):
        raise TypeError(f"{name} must be PSD values, got {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or one per estimated mode, got "
                        f"{value!r}") from None
    if arr.ndim == 0:
        arr = np.full(k, float(arr))
    if arr.shape != (k,):
        raise ValueError(f"{name} must be one value or one per estimated mode ({k}), "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite PSDs >= 0, got {value!r}")
    return arr


@dataclass(frozen=True, eq=False)
class ModalFilter:
    """Static least-squares modal filter (see `modal_filter`).

    [q_c; q_c'] = F y, from displacement (or drift) and velocity sensors.

    Attributes
    ----------
    controller : ModalController
    sensors : Sensors
    modes : tuple of int
        The controller's modes (zero-based).
    F : (2R, p) ndarray
        The filter (modal coordinate per sensor unit).
    condition_number : float
        Largest 2-norm condition number of the displacement and velocity
        sensor matrices C_z Phi_c and C_v Phi_c (large: the estimate
        amplifies noise).
    uncontrolled_modes : tuple of int
        Modes of the controller's modal model not controlled.
    observation_spillover : (2R, 2(N - R)) ndarray
        F C_u: the estimated [q_c; q_c'] per unit of the uncontrolled modes'
        [q; q'] (dimensionless); zero when the sensors cannot see them.
    """

    controller: ModalController
    sensors: Sensors
    modes: tuple
    F: np.ndarray
    condition_number: float
    uncontrolled_modes: tuple
    observation_spillover: np.ndarray = field(repr=False)

    kind = "modal filter"
    n_states = 0

    @property
    def observation_spillover_norm(self) -> float:
        """||F C_u||_2 (dimensionless; 0 without observation spillover)."""
        O = self.observation_spillover
        return float(np.linalg.norm(O, 2)) if O.size else 0.0

    def __repr__(self) -> str:
        return (f"ModalFilter(modes {list(self.modes)} of the {self.controller.kind} "
                f"design from {self.sensors.p} sensors {list(self.sensors.channels)}, "
                f"condition number {self.condition_number:.3g}, observation "
                f"spillover {self.observation_spillover_norm:.3g})")


def modal_filter(controller: ModalController, sensors: Sensors) -> ModalFilter:
    """The static modal filter: least squares from displacement and velocity sensors.

    With the sensors split into displacement-type (``z``, ``drift``; rows
    C_z) and velocity (``v``; rows C_v) channels,

    .. math::

        \\hat q_c = (C_z \\Phi_c)^+ y_z, \\qquad
        \\hat{\\dot q}_c = (C_v \\Phi_c)^+ y_v,

    exact when the uncontrolled modes are not seen by the sensors; what
    they put into the estimate is `ModalFilter.observation_spillover`.
    (`ModalController.modal_filter` is the exact R x n filter from the
    full state.)

    Parameters
    ----------
    controller : ModalController
    sensors : Sensors
        At least R displacement (or drift) and R velocity sensors, none an
        accelerometer.

    Returns
    -------
    ModalFilter

    Raises
    ------
    TypeError
        If the arguments are of the wrong type.
    ValueError
        If a sensor is an accelerometer, there are fewer than R
        displacement or velocity sensors, or they cannot separate the R
        controlled modes (rank-deficient C Phi_c).

    See Also
    --------
    kalman_filter : the dynamic estimator, which also takes accelerometers.
    output_feedback : the controller with this filter as a static block.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    >>> mf = modalctl.modal_filter(c, modalctl.sensors(b, ["z[5]", "v[5]"], 0.0))
    >>> mf.F.shape
    (2, 2)
    """
    controller = _check_controller(controller)
    check_sensors(sensors, controller.structure.n)
    if sensors.has_acceleration:
        bad = [c for c, g in zip(sensors.channels, sensors.groups) if g == "a"]
        raise ValueError(f"a modal filter uses displacement and velocity sensors "
                         f"only, got accelerometer(s) {bad}; use kalman_filter "
                         f"for acceleration sensors")
    R = controller.n_controlled
    disp = [k for k, g in enumerate(sensors.groups) if g in ("z", "drift")]
    vel = [k for k, g in enumerate(sensors.groups) if g == "v"]
    for rows, what in ((disp, "displacement (or drift)"), (vel, "velocity")):
        if len(rows) < R:
            raise ValueError(f"a modal filter of R = {R} controlled modes needs at "
                             f"least {R} {what} sensors, got {len(rows)}")
    modes = list(controller.modes)
    C = design_model(controller, modes, sensors)["C"]
    Cz, Cv = C[disp, :R], C[vel, R:]
    F = np.zeros((2 * R, sensors.p))
    conds = []
    for rows, block, out in ((disp, Cz, slice(0, R)), (vel, Cv, slice(R, 2 * R))):
        sv = np.linalg.svd(block, compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
        if not cond < 1e12:
            raise ValueError(f"the sensors {[sensors.channels[k] for k in rows]} "
                             f"cannot separate the controlled modes {modes} "
                             f"(condition number {cond:.3g})")
        conds.append(cond)
        F[out, rows] = np.linalg.pinv(block)
    mm = controller.modal_model
    unc = [j for j in range(mm.n_modes) if j not in modes]
    if unc:
        Cu = design_model(controller, unc, sensors)["C"]
        spill = F @ Cu
    else:
        spill = np.zeros((2 * R, 0))
    return ModalFilter(controller, sensors, tuple(modes), readonly(F), float(max(conds)),
                       tuple(unc), readonly(spill))


def check_estimator(controller: ModalController, estimator: Any) -> None:
    """TypeError / ValueError unless `estimator` was built for `controller`."""
    if not isinstance(estimator, (KalmanFilter, ModalFilter)):
        raise TypeError(f"estimator must be a KalmanFilter or ModalFilter (from "
                        f"kalman_filter or modal_filter), got {type(estimator).__name__}")
    other = estimator.controller
    if other is controller:
        return
    same = (other.kind == controller.kind and other.modes == controller.modes
            and other.P.shape == controller.P.shape
            and np.array_equal(other.g1, controller.g1)
            and np.array_equal(other.g2, controller.g2)
            and np.array_equal(other.P, controller.P))
    if not same:
        raise ValueError(f"the estimator was built for another controller "
                         f"({other.kind}, modes {list(other.modes)}) than this "
                         f"{controller.kind} design (modes {list(controller.modes)}); "
                         f"build it with this controller")


def estimator_labels(estimator) -> list[str]:
    """State names of the estimator's compensator (none for a modal filter)."""
    return list(estimator.state_labels) if estimator.n_states else []

