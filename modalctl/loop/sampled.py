"""A modal controller run by a digital computer: the sampled closed loop.

``closed_loop(structure, controller, sample_time=h)`` keeps the modal
gains and samples the controller: every h seconds it reads its inputs,
computes a command and holds it (zero-order hold) until the next sample.

- Full-state feedback samples the state, u_k = -K x(t_k).
- A Kalman filter becomes the discrete Kalman filter of the zero-order-hold
  equivalent of its design model (`discrete_kalman_filter`), in current
  form (the estimate uses y_k) or, with ``computation_delay=True``, in
  predictor form (u_k computed from y_{k-1}: one sample of computation
  delay).
- A modal filter is static: u_k = -K F y_k (or y_{k-1}).

The loop (`SampledLoop`) is hybrid: the structure stays continuous. Its
time response steps the continuous plant exactly between the events (the
record instants, the samples and the switching instants of a delayed
command) with the ground acceleration held linear between record instants
(first-order hold) and the command constant (zero-order hold); a common
delay at the actuators is exact there. Its frequency-domain members
(`SampledLoop.poles`, `frequency_response`, `h2_norm`, `to_statespace`)
describe the discrete equivalent at the sample instants: what happens
between samples (the inter-sample ripple) is not shown.

Conventions of the sampler (stated once here, used throughout):

- the sensors are read just before the new command is applied (y(t_k^-),
  which contains the force applied just before t_k); the outputs of the
  loop at a sample instant are those just after (the new command applied);
- no anti-aliasing filter is modelled: a sensor is sampled at the instant
  (the sensor noise input at t_k is what the controller reads);
- continuous white noise of intensity R sampled at h has the covariance
  R / h (the mean over the sample interval, the usual convention of
  discrete Kalman filter design), the ground acceleration's process noise
  over a sample the covariance Q_d = int_0^h e^{As} G W G^T e^{A^T s} ds.
"""

from __future__ import annotations

import copy
import math
import warnings
from typing import Any

import control as ct
import numpy as np
import scipy.linalg as sla

from .._core import config
from .._core.exceptions import ModalctlWarning, StabilityWarning
from .._core.pycontrol import dare
from .._core.signals import signal_names
from ..design.controller import ModalController
from .actuators import actuated_plant, check_delay
from .arguments import check_controller_fits, check_loop_arguments
from .compensator import compensator_matrices
from .estimators import KalmanFilter, ModalFilter, check_estimator, gain_matrix
from .implemented import LimitedLoopLabels, check_force_limit
from .interface import ClosedLoop, expand_names
from .plant import plant
from .sensors import check_sensors

__all__ = ["SampledLoop", "SampledSaturatedLoop", "sampled_loop", "DiscreteKalmanFilter", "discrete_kalman_filter",
           "zoh", "SamplingWarning", "AliasingWarning", "check_sample_time",
           "MIN_SAMPLES_PER_PERIOD", "COMMENSURATE_RTOL"]

#: Fewer samples than this per period of the fastest controlled or
#: estimated mode (or designed pole) warn (`SamplingWarning`).
MIN_SAMPLES_PER_PERIOD = 10

#: The sample time and the record step must be integer multiples of each
#: other to this relative tolerance.
COMMENSURATE_RTOL = 1e-9


class SamplingWarning(ModalctlWarning):
    """The sample time is long for the controller: fewer than
    `MIN_SAMPLES_PER_PERIOD` samples per period of its fastest mode."""


class AliasingWarning(SamplingWarning):
    """Uncontrolled modes lie above the Nyquist frequency pi / h: the
    sampled readings alias them (no anti-aliasing filter is modelled)."""


# ----------------------------------------------------------------------
# arguments
# ----------------------------------------------------------------------
def check_sample_time(sample_time: Any) -> float:
    """A sample time in s, > 0 and finite.

    Raises
    ------
    TypeError
        If it is not a real number.
    ValueError
        If it is not positive and finite.
    """
    if sample_time is None or isinstance(sample_time, (bool, str)) \
            or np.iscomplexobj(sample_time):
        raise TypeError(f"sample_time must be a time in s, got {sample_time!r}")
    try:
        h = float(sample_time)
    except (TypeError, ValueError):
        raise TypeError(f"sample_time must be a time in s, got {sample_time!r}") from None
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"sample_time must be > 0 s and finite, got {h}")
    return h


def _ratio(a: float, b: float) -> int | None:
    """The integer a / b if it is one to `COMMENSURATE_RTOL`, else None."""
    k = round(a / b)
    if k >= 1 and abs(a - k * b) <= COMMENSURATE_RTOL * max(a, b):
        return int(k)
    return None


# ----------------------------------------------------------------------
# zero-order hold and sampled noise
# ----------------------------------------------------------------------
def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold equivalent (Phi, Gamma) = (e^{Ah}, int_0^h e^{As} ds B).

    The same matrices as ``control.c2d(sys, h, method="zoh")``; one matrix
    exponential of the block matrix [[A, B], [0, 0]] h.

    Examples
    --------
    >>> import numpy as np
    >>> from modalctl.loop.sampled import zoh
    >>> Phi, Gam = zoh(np.array([[-1.0]]), np.array([[1.0]]), 0.1)
    >>> round(float(Phi[0, 0]), 6), round(float(Gam[0, 0]), 6)
    (0.904837, 0.095163)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A * h, B * h
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:]


def _foh(A: np.ndarray, B: np.ndarray, tau: float) -> tuple:
    """(Phi, Gamma_start, Gamma_end) of a step of length tau with the input
    linear over it: x(tau) = Phi x(0) + Gamma_start w(0) + Gamma_end w(tau)."""
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + 2 * k, n + 2 * k))
    M[:n, :n], M[:n, n:n + k] = A * tau, B * tau
    M[n:n + k, n + k:] = np.eye(k)
    E = sla.expm(M)
    G1, G2 = E[:n, n:n + k], E[:n, n + k:]
    return E[:n, :n], G1 - G2, G2


def sampled_noise(A: np.ndarray, Q: np.ndarray, h: float) -> np.ndarray:
    """Q_d = int_0^h e^{As} Q e^{A^T s} ds (Van Loan), symmetrised.

    The covariance over one sample of the state driven by white noise of
    intensity matrix Q (entering as x' = A x + w).
    """
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A * h, Q * h, A.T * h
    E = sla.expm(M)
    Qd = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


def _discrete_gramian(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """X = sum_k A^k Q A^kT, the solution of X = A X A^T + Q, by doubling.

    scipy's solver maps the equation to a continuous one (bilinear
    transform), which perturbs it when the loop has poles at z = 0 (the
    dead-beat delay line of held commands); the doubling iteration X <-
    X + A_k X A_k^T, A_k <- A_k^2 needs only rho(A) < 1 (about 25 steps for
    |z| = 1 - 1e-6).
    """
    X = np.array(Q, dtype=float)
    Ak = np.array(A, dtype=float)
    for _ in range(64):
        X = X + Ak @ X @ Ak.T
        Ak = Ak @ Ak
        if not np.any(Ak) or np.max(np.abs(Ak)) < 1e-18:
            break
    return 0.5 * (X + X.T)


# ----------------------------------------------------------------------
# the discrete Kalman filter
# ----------------------------------------------------------------------
class DiscreteKalmanFilter:
    """The discrete Kalman filter of a `KalmanFilter`'s design model (see
    `discrete_kalman_filter`).

    Attributes
    ----------
    continuous : KalmanFilter
        The filter it samples (its design model, noises, sensors).
    sample_time : float
        h (s).
    Ad, Bd : ndarray
        Zero-order-hold equivalent of (A, B).
    Qd, Rd, Sd : ndarray
        Sampled process noise covariance, measurement noise covariance and
        their cross covariance E[w_k v_k^T].
    P : (2k, 2k) ndarray
        A-priori (prediction) error covariance, the solution of the
        discrete Riccati equation.
    M : (2k, p) ndarray
        Measurement-update gain P C^T (C P C^T + Rd)^-1 (current form).
    Lp : (2k, p) ndarray
        Predictor gain (Ad P C^T + Sd)(C P C^T + Rd)^-1.
    error_poles : ndarray
        Eigenvalues of Ad - Lp C (z-plane, inside the unit circle).
    """

    def __init__(self, continuous, h, Ad, Bd, Qd, Rd, Sd, P, M, Lp):
        self.continuous, self.sample_time = continuous, h
        self.Ad, self.Bd, self.Qd, self.Rd, self.Sd = Ad, Bd, Qd, Rd, Sd
        self.P, self.M, self.Lp = P, M, Lp
        self.error_poles = np.linalg.eigvals(Ad - Lp @ continuous.C)

    def __repr__(self) -> str:
        return (f"DiscreteKalmanFilter(modes {list(self.continuous.modes)}, h="
                f"{self.sample_time:g} s, largest error pole |z| = "
                f"{np.max(np.abs(self.error_poles)):.4g})")


def discrete_kalman_filter(estimator: KalmanFilter, sample_time: float) -> DiscreteKalmanFilter:
    """The discrete Kalman filter on the ZOH equivalent of `estimator`'s model.

    With the design model x' = A x + B u + G~ w, y = C x + D u + H~ w + n
    (w = [a_g; fictitious modal forces] of intensity QN, n of intensity RN,
    see `KalmanFilter`) sampled at h:

    .. math::

        x_{k+1} = A_d x_k + B_d u_k + w_k, \\qquad y_k = C x_k + D u + v_k,

    A_d = e^{Ah}, B_d = int_0^h e^{As} ds B (`control.c2d`'s ZOH),
    Q_d = int_0^h e^{As} G~ QN G~^T e^{A^T s} ds, R_d = (H~ QN H~^T + RN) / h
    (white noise of intensity R read as its mean over a sample) and, with
    accelerometers, the cross covariance S_d = E[w_k v_k^T] =
    int_0^h e^{As} ds NN / h. The Riccati equation

    .. math::

        P = A_d P A_d^T - (A_d P C^T + S_d)(C P C^T + R_d)^{-1}
            (A_d P C^T + S_d)^T + Q_d

    is solved with `control.dare` on the dual (its ``S`` argument takes the
    cross term, which `control.dlqe` does not); without accelerometers
    S_d = 0 and the gain is `control.dlqe`'s.

    Parameters
    ----------
    estimator : KalmanFilter
    sample_time : float
        h (s), > 0.

    Returns
    -------
    DiscreteKalmanFilter

    Raises
    ------
    TypeError
        If `estimator` is not a KalmanFilter.
    ValueError
        If the sample time is not positive and finite, or the Riccati
        equation has no stabilising solution.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> from modalctl.loop.sampled import discrete_kalman_filter
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> kf = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5),
    ...                             S0=0.0159, process_noise=1e-3)
    >>> dkf = discrete_kalman_filter(kf, 0.005)
    >>> dkf.Lp.shape, bool(np.all(np.abs(dkf.error_poles) < 1))
    ((4, 2), True)
    """
    if not isinstance(estimator, KalmanFilter):
        raise TypeError(f"estimator must be a KalmanFilter, got {type(estimator).__name__}")
    h = check_sample_time(sample_time)
    A, B, C = (np.asarray(x, dtype=float) for x in (estimator.A, estimator.B, estimator.C))
    k2 = A.shape[0]
    k = k2 // 2
    Gt = np.hstack([np.asarray(estimator.G, dtype=float)[:, None],
                    np.vstack([np.zeros((k, k)), np.eye(k)])])
    Ht = np.hstack([np.asarray(estimator.H, dtype=float)[:, None],
                    np.zeros((C.shape[0], k))])
    QN, RN, NN = (np.asarray(x, dtype=float) for x in (estimator.QN, estimator.RN,
                                                        estimator.NN))
    Ad, Bd = zoh(A, B, h)
    _, Gam = zoh(A, np.eye(k2), h)
    Qd = sampled_noise(A, Gt @ QN @ Gt.T, h)
    Rd = (Ht @ QN @ Ht.T + RN) / h
    Rd = 0.5 * (Rd + Rd.T)
    Sd = Gam @ NN / h
    # Balance as the continuous filter does: states per mode by omega,
    # measurements by their noise (the solution is the same).
    mm = estimator.controller.modal_model
    omega = mm.omega[list(estimator.modes)]
    t = np.concatenate([1.0 / np.where(omega > 0, omega, 1.0), np.ones(k)])
    w = 1.0 / np.sqrt(np.diag(Rd))
    As = Ad * (t[None, :] / t[:, None])
    Cs = (w[:, None] * C) * t[None, :]
    Qs = Qd / np.outer(t, t)
    Ss = Sd * (w[None, :] / t[:, None])
    Rs = Rd * np.outer(w, w)
    try:
        Xs, _, _ = dare(As.T, Cs.T, 0.5 * (Qs + Qs.T), 0.5 * (Rs + Rs.T), Ss,
                        method="scipy")
    except Exception as exc:    # python-control's ControlArgument, LinAlgError
        raise ValueError(f"the discrete Kalman filter Riccati equation has no "
                         f"stabilising solution at h = {h:g} s: {exc}") from None
    P = np.asarray(Xs) * np.outer(t, t)
    P = 0.5 * (P + P.T)
    Re = C @ P @ C.T + Rd
    M = np.linalg.solve(Re, C @ P).T
    Lp = np.linalg.solve(Re, (Ad @ P @ C.T + Sd).T).T
    return DiscreteKalmanFilter(estimator, h, Ad, Bd, Qd, Rd, Sd, P, M, Lp)


def discrete_compensator(controller: ModalController, estimator, h: float,
                         computation_delay: bool) -> tuple:
    """(Ac, Bc, Cc, Dc, kind) of the sampled controller.

    Its inputs are the readings r_k at t_k^-: [z; v] for full-state
    feedback, [y; u_a] (the sensors and the applied force, whose
    accelerometer feed-through the filter removes) with an estimator;
    xi_{k+1} = Ac xi_k + Bc r_k, u_k = Cc xi_k + Dc r_k.
    """
    m = controller.structure.m
    if estimator is None:
        K = np.asarray(controller.K)
        rin = K.shape[1]
        if not computation_delay:
            return np.zeros((0, 0)), np.zeros((0, rin)), np.zeros((m, 0)), -K, None
        return np.zeros((m, m)), -K, np.eye(m), np.zeros((m, rin)), None
    if isinstance(estimator, ModalFilter):
        _, _, _, D = compensator_matrices(controller, estimator, applied=True)
        rin = D.shape[1]
        if not computation_delay:
            return np.zeros((0, 0)), np.zeros((0, rin)), np.zeros((m, 0)), D, None
        return np.zeros((m, m)), D, np.eye(m), np.zeros((m, rin)), None
    dkf = discrete_kalman_filter(estimator, h)
    Km = gain_matrix(controller, len(estimator.modes))
    C, D = np.asarray(estimator.C), np.asarray(estimator.D)
    k2, p = C.shape[1], C.shape[0]
    if computation_delay:
        Cc, Dcy, Dcu = -Km, np.zeros((m, p)), np.zeros((m, m))
    else:
        # u_k = -Km (xi + M (y - C xi - D u_a))
        Cc = -Km @ (np.eye(k2) - dkf.M @ C)
        Dcy, Dcu = -Km @ dkf.M, Km @ dkf.M @ D
    Ac = dkf.Ad - dkf.Lp @ C + dkf.Bd @ Cc
    Bc = np.hstack([dkf.Lp + dkf.Bd @ Dcy, -dkf.Lp @ D + dkf.Bd @ Dcu])
    return Ac, Bc, Cc, np.hstack([Dcy, Dcu]), dkf


# ----------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------
class SampledLoop(ClosedLoop):
    """A structure under a sampled (digital) modal controller (see `closed_loop`).

    A hybrid loop: the structure (and its actuators) continuous, the
    controller discrete with sample time `dt` (s). It implements
    `ClosedLoop`:

    - `time_response`: the continuous plant stepped exactly between
      events, ``ag`` (and sensor noise) held linear between record
      instants, the command held constant between samples, a common delay
      at the actuators exact. The record step and the sample time must be
      integer multiples of one another (to `COMMENSURATE_RTOL`); the first
      record instant is the first sample.
    - `poles`, `frequency_response`, `h2_norm`, `to_statespace`: the
      discrete equivalent at the sample instants (states: the structure's
      and the actuators', the controller's, the commands still held in the
      delay line), ``ag`` held constant over a sample in
      `to_statespace` and `frequency_response`. `poles` gives them as
      s = ln(z) / h in rad/s (the `ClosedLoop` convention, which the
      damping and pole-zero tables read), `z_poles` in the z-plane
      (python-control's convention for the discrete `to_statespace`:
      stable inside the unit circle). The inter-sample ripple is not shown
      by any of them.

    Outputs: ``z[i]``, ``v[i]``, ``a[i]``, ``drift[i]``, ``u[j]`` (the
    applied force), ``u_cmd[j]`` (the held command, with actuators or a
    delay) and ``y[k]`` (with an estimator); at a sample instant the values
    just after the new command is applied. Inputs ``ag`` (and
    ``noise[k]`` with an estimator).

    Parameters
    ----------
    name : str
    h : float
        Sample time (s).
    Ap, Bp, Cp, Dp : ndarray
        The continuous plant (with its actuators): inputs [u (m); ag;
        noise], outputs `plant_outputs`.
    plant_outputs, inputs : list of str
        Names of the plant's outputs and of the loop's inputs.
    n_u : int
        Number of actuators m.
    read_rows : list of int
        The plant outputs the controller reads at each sample.
    comp : tuple
        (Ac, Bc, Cc, Dc, filter) of `discrete_compensator`.
    delay : float
        Common delay at the actuators (s).
    computation_delay, cmd_outputs : bool
        The predictor form; whether the loop has ``u_cmd[j]`` outputs.
    dkf : DiscreteKalmanFilter or None
    states : list of str
        Names of the plant's and the controller's states.
    sensors : Sensors, optional
        The estimator's sensors (`simulate` draws the seeded noise of the
        ``noise[k]`` inputs from them).

    Built by `closed_loop` (``sample_time=``) or `sampled_loop`; not
    meant to be called directly.

    Attributes
    ----------
    dt : float
        The sample time h (s).
    hybrid : bool
        True: the time response is that of the continuous structure.
    computation_delay : bool
    delay : float
        Common delay at the actuators (s).
    discrete_filter : DiscreteKalmanFilter or None
    sensors : Sensors or None
        The estimator's sensors. Their noise is read at the sample
        instants: noise of variance 2 pi S / dt at a record step dt (as
        `Sensors.noise_samples` draws it) is what the discrete filter
        assumes (2 pi S / h) when dt = h.

    See Also
    --------
    closed_loop : builds it with ``sample_time=``.
    ClosedLoop : the interface it implements.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> loop = modalctl.closed_loop(b, c, sample_time=0.005)
    >>> loop.dt, bool(np.all(np.abs(loop.z_poles()) < 1))
    (0.005, True)
    >>> t = np.arange(201) * 0.005
    >>> loop.time_response(t, np.sin(7.5 * t), "z[5]").y.shape
    (1, 201)
    >>> round(loop.h2_norm("z[5]") / modalctl.closed_loop(b, c).h2_norm("z[5]"), 2)
    1.0
    """

    is_linear = True
    modal_model = None
    #: The structure stays continuous: `time_response` is the continuous
    #: response at the record instants (`simulate` accepts the loop
    #: although its `dt` is the sample time).
    hybrid = True

    def __init__(self, *, name, h, Ap, Bp, Cp, Dp, plant_outputs, inputs, n_u,
                 read_rows, comp, delay, computation_delay, cmd_outputs, dkf,
                 states, sensors=None):
        self.name = name
        self.dt = h
        self.delay = delay
        self.computation_delay = computation_delay
        self.discrete_filter = dkf
        self.sensors = sensors
        self._Ap, self._Bp, self._Cp, self._Dp = Ap, Bp, Cp, Dp
        self._m = n_u
        self._read = read_rows
        self._comp = comp
        self._cmd = cmd_outputs
        self._states = states
        self._all_outputs = list(plant_outputs) + (signal_names("u_cmd", n_u)
                                                   if cmd_outputs else [])
        self._all_inputs = list(inputs)
        self._out_idx = list(range(len(self._all_outputs)))
        self._in_idx = list(range(len(self._all_inputs)))
        # the delay in samples: d = q h + r
        q = int(math.floor(delay / h + COMMENSURATE_RTOL))
        r = delay - q * h
        if r < COMMENSURATE_RTOL * h:
            r = 0.0
        self._q, self._r = q, r
        self._discrete = None

    # -- labels ---------------------------------------------------------
    @property
    def input_labels(self) -> list:
        """``ag`` (m/s^2), then ``noise[k]`` with an estimator."""
        return [self._all_inputs[i] for i in self._in_idx]

    @property
    def output_labels(self) -> list:
        """The default outputs (see the class docstring)."""
        return [self._all_outputs[i] for i in self._out_idx]

    @property
    def sample_time(self) -> float:
        """h (s), the same as `dt`."""
        return self.dt

    def resolve_outputs(self, outputs=None) -> tuple:
        """Output names from names or bare prefixes (None: `output_labels`)."""
        if outputs is None:
            return tuple(self.output_labels)
        return tuple(expand_names(outputs, self._all_outputs, "outputs"))

    def select(self, outputs, inputs=None) -> "SampledLoop":
        """The loop from `inputs` (default all; the others held at zero) to `outputs`."""
        new = copy.copy(self)
        new._out_idx = [self._all_outputs.index(s) for s in self.resolve_outputs(outputs)]
        if inputs is not None:
            new._in_idx = [self._all_inputs.index(s) for s in
                           expand_names(inputs, self.input_labels, "inputs")]
        return new

    # -- the discrete equivalent ----------------------------------------
    def _depth(self) -> int:
        """How many past commands the discrete state holds."""
        feed = bool(np.any(self._Dp[self._read][:, :self._m]))
        return self._q + 1 if (self._r > 0 or feed) else self._q

    def _lifted(self) -> dict:
        """Matrices of the discrete equivalent over Z = [x; xi; U; w]."""
        if self._discrete is not None:
            return self._discrete
        h, m, q, r = self.dt, self._m, self._q, self._r
        Ap, Bp, Cp, Dp = self._Ap, self._Bp, self._Cp, self._Dp
        Ac, Bc, Cc, Dc = self._comp[:4]
        nx, nc, depth = Ap.shape[0], Ac.shape[0], self._depth()
        nw = Bp.shape[1] - m
        nz = nx + nc + depth * m
        Z = nz + nw
        ix, ic, iw = slice(0, nx), slice(nx, nx + nc), slice(nz, Z)

        def past(i: int) -> np.ndarray:        # u_{k-i}, i >= 1, as rows over Z
            out = np.zeros((m, Z))
            out[:, nx + nc + (i - 1) * m:nx + nc + i * m] = np.eye(m)
            return out
        Cr, Dr = Cp[self._read], Dp[self._read]
        read = np.zeros((Cr.shape[0], Z))
        read[:, ix] = Cr
        read[:, iw] = Dr[:, m:]
        if np.any(Dr[:, :m]):
            read += Dr[:, :m] @ past(q + 1)
        u_now = Dc @ read
        u_now[:, ic] += Cc

        def command(i: int) -> np.ndarray:
            return u_now if i == 0 else past(i)
        Phi, Gu = zoh(Ap, Bp[:, :m], h)
        _, Gw = zoh(Ap, Bp[:, m:], h)
        x_next = np.zeros((nx, Z))
        x_next[:, ix] = Phi
        x_next[:, iw] = Gw
        if r > 0:
            Phi2, G2 = zoh(Ap, Bp[:, :m], h - r)
            _, G1 = zoh(Ap, Bp[:, :m], r)
            x_next += (Phi2 @ G1) @ command(q + 1) + G2 @ command(q)
        else:
            x_next += Gu @ command(q)
        xi_next = Bc @ read
        xi_next[:, ic] += Ac
        U_next = np.vstack([u_now] + [past(i) for i in range(1, depth)])[:depth * m]
        rows = np.vstack([x_next, xi_next, U_next])
        applied = command(q if r == 0 else q + 1)
        out = np.zeros((Cp.shape[0], Z))
        out[:, ix] = Cp
        out[:, iw] = Dp[:, m:]
        out += Dp[:, :m] @ applied
        if self._cmd:
            out = np.vstack([out, u_now])
        A, B = rows[:, :nz], rows[:, nz:]
        # the part of B that is the process noise of the interval (ag into
        # the structure), for the H2 norm; the rest is sampled feed-through
        Bproc = np.zeros_like(B)
        Bproc[:nx] = Gw
        self._discrete = dict(A=A, B=B, C=out[:, :nz], D=out[:, nz:], Bproc=Bproc,
                              nx=nx, nc=nc)
        return self._discrete

    def _state_labels(self) -> list:
        depth = self._depth()
        past = [f"u_prev{i + 1}[{j}]" for i in range(depth) for j in range(self._m)]
        return list(self._states) + past

    def to_statespace(self, outputs=None) -> ct.StateSpace:
        """The discrete equivalent at the sample instants (dt = h).

        ``ag`` (and noise) enter held constant over a sample (zero-order
        hold); the outputs are the values just after each sample. The
        inter-sample ripple is not shown.
        """
        d = self._lifted()
        out_names = list(self.resolve_outputs(outputs))
        oi = [self._all_outputs.index(s) for s in out_names]
        return ct.ss(d["A"], d["B"][:, self._in_idx], d["C"][oi],
                     d["D"][np.ix_(oi, self._in_idx)], self.dt,
                     inputs=self.input_labels, outputs=out_names,
                     states=self._state_labels(), name=self.name)

    def z_poles(self) -> np.ndarray:
        """Poles of the discrete equivalent in the z-plane (stable: |z| < 1),
        python-control's convention: those of `to_statespace`."""
        d = self._lifted()
        return np.linalg.eigvals(d["A"]) if d["A"].size else np.zeros(0, complex)

    def poles(self) -> np.ndarray:
        """The poles as s = ln(z) / h (rad/s), so that every table reads them alike.

        The `ClosedLoop` convention (rad/s; stable: Re s < 0, i.e. |z| < 1);
        `z_poles` gives the z-plane poles. Poles at z = 0 (|z| < 1e-6:
        dead-beat states such as the delay line of held commands) have no
        finite s and are left out. Frequencies above the Nyquist frequency
        pi / h fold back (aliasing).
        """
        z = self.z_poles()
        z = z[np.abs(z) >= 1e-6]
        return np.log(z.astype(complex)) / self.dt

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The pole of largest |z| if |z| >= 1, as s = ln(z) / h (rad/s), else None.

        Given in rad/s (Re s >= 0 exactly when |z| >= 1) so that the
        stability messages of modalctl read the same for every loop.
        """
        z = self.z_poles()
        if max_states is not None and z.size > max_states:
            return None
        if not z.size:
            return None
        worst = z[np.argmax(np.abs(z))]
        if abs(worst) < 1:
            return None
        return complex(np.log(complex(worst)) / self.dt)

    def frequency_response(self, omega, *args, outputs=None) -> ct.FrequencyResponseData:
        """Response of the discrete equivalent at z = e^{j omega h} (omega in rad/s).

        Above the Nyquist frequency pi / h the response repeats (aliasing);
        it is evaluated there all the same. Inter-sample ripple not shown.
        """
        sys = self.to_statespace(outputs)
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        resp = sys.horner(np.exp(1j * w * self.dt), warn_infinite=False)
        return ct.FrequencyResponseData(resp, w, inputs=sys.input_labels,
                                        outputs=sys.output_labels, name=self.name)

    def h2_norm(self, outputs=None) -> float:
        """Root of the summed output variances at the sample instants per unit
        input intensity.

        From the discrete Lyapunov equation X = A X A^T + Q with the
        sampled noise covariance: ``ag`` white of unit intensity drives
        the structure over each sample with int_0^h e^{As} B_g B_g^T
        e^{A^T s} ds, a sensor noise of unit intensity is read with the
        variance 1 / h. Times 2 pi S0 the square is the variance at the
        sample instants for a ground acceleration of PSD S0, as the
        continuous H2 norm; inter-sample peaks are not included. inf if
        the loop is not asymptotically stable (|z| >= 1).
        """
        if self.unstable_pole() is not None:
            return math.inf
        d = self._lifted()
        oi = [self._all_outputs.index(s) for s in self.resolve_outputs(outputs)]
        A, B, C, D = d["A"], d["B"][:, self._in_idx], d["C"][oi], \
            d["D"][np.ix_(oi, self._in_idx)]
        Bproc = d["Bproc"][:, self._in_idx]
        nx, h = d["nx"], self.dt
        Bfeed = B - Bproc
        Q = Bfeed @ Bfeed.T / h
        if "ag" in self.input_labels:
            j = self.input_labels.index("ag")
            if np.any(Bproc[:, j]):
                # w enters the plant states only: its exact sampled covariance
                Ap = self._Ap
                bg = self._Bp[:, self._m + self._all_inputs.index("ag")]
                Q[:nx, :nx] += sampled_noise(Ap, np.outer(bg, bg), h)
        X = _discrete_gramian(A, 0.5 * (Q + Q.T))
        value = np.trace(C @ X @ C.T) + np.trace(D @ D.T) / h
        return float(np.sqrt(max(float(np.real(value)), 0.0)))

    # -- time response --------------------------------------------------
    def time_response(self, t, inputs, outputs=None) -> ct.TimeResponseData:
        """Exact response from rest at the record instants `t` (s).

        Parameters
        ----------
        t : (nt,) array_like
            Uniform record instants (s); their step and the sample time
            must be integer multiples of one another; t[0] is the first
            sample.
        inputs : array_like
            (nt,) for one input, else (n_inputs, nt): the inputs in
            `input_labels` order, held linear between record instants.
        outputs : str or sequence of str, optional

        Returns
        -------
        control.TimeResponseData
            ``.y`` of shape (n_outputs, nt).

        Raises
        ------
        ValueError
            If the record step and the sample time are not commensurate,
            `t` is not uniform, or `inputs` has the wrong shape.
        """
        t = np.asarray(t, dtype=float).ravel()
        nt = t.size
        U = np.asarray(inputs, dtype=float)
        nin = len(self._in_idx)
        if U.ndim == 1:
            U = U[None, :]
        if U.shape != (nin, nt):
            raise ValueError(f"inputs must have shape ({nin}, {nt}) (one row per "
                             f"input {self.input_labels}), got {U.shape}")
        out_names = list(self.resolve_outputs(outputs))
        oi = [self._all_outputs.index(s) for s in out_names]
        W = np.zeros((len(self._all_inputs), nt))
        W[self._in_idx] = U
        Y = self._simulate(t, W)[oi]
        return ct.TimeResponseData(t, Y, None, U, output_labels=out_names,
                                   input_labels=self.input_labels, sysname=self.name,
                                   squeeze=False)

    def _grid(self, t: np.ndarray) -> tuple[float, int, int]:
        h = self.dt
        if t.size < 2:
            return h, 1, 1
        steps = np.diff(t)
        dt = float(steps.mean())
        if not (dt > 0 and np.all(np.abs(steps - dt) <= 1e-6 * dt)):
            raise ValueError("the record instants t must be uniformly spaced and "
                             "increasing")
        if _ratio(h, dt) is not None:
            return dt, _ratio(h, dt), 1
        if _ratio(dt, h) is not None:
            return h, 1, _ratio(dt, h)
        raise ValueError(f"the sample time {h:g} s and the record step {dt:g} s are not "
                         f"commensurate (one must be an integer multiple of the other "
                         f"to {COMMENSURATE_RTOL:g} relative); resample the record or "
                         f"choose another sample time")

    def _simulate(self, t: np.ndarray, W: np.ndarray, limits: np.ndarray | None = None,
                  feedback: np.ndarray | None = None, commands: bool = False):
        """Every output at the record instants, for all inputs W (n_w, nt).

        With `limits` (m,) the command computed at each sample is clipped
        to +-limits before it is held (the ``u_cmd[j]`` outputs stay the
        computed commands); `feedback` (nc, m) then feeds the clipping's
        correction (clipped - computed) back to the controller's state (the
        Kalman filter predicts with the command actually applied). With
        `commands` also the computed commands, (K, m), one row per sample
        from t[0] to t[-1].
        """
        delta, Ns, Nr = self._grid(t)
        m, nt = self._m, t.size
        Ap, Bp, Cp, Dp = self._Ap, self._Bp, self._Cp, self._Dp
        Ac, Bc, Cc, Dc = self._comp[:4]
        nx = Ap.shape[0]
        n_fine = (nt - 1) * Nr
        # inputs on the fine grid (linear between record instants)
        if Nr > 1:
            tf = t[0] + delta * np.arange(n_fine + 1)
            Wf = np.vstack([np.interp(tf, t, w) for w in W]) if W.size else \
                np.zeros((0, n_fine + 1))
        else:
            Wf = W
        # the delay in fine steps: qf delta + rf
        qf = int(math.floor(self.delay / delta + COMMENSURATE_RTOL))
        rf = self.delay - qf * delta
        if rf < COMMENSURATE_RTOL * delta:
            rf = 0.0
        if rf > 0:
            pieces = [_foh(Ap, Bp, rf), _foh(Ap, Bp, delta - rf)]
        else:
            pieces = [_foh(Ap, Bp, delta)]
        ncmd = n_fine // Ns + 2
        cmds = np.zeros((ncmd, m))
        raw = cmds if limits is None else np.zeros((ncmd, m))

        def held(i: int) -> np.ndarray:        # the command on fine interval i
            return cmds[i // Ns] if i >= 0 else np.zeros(m)
        x = np.zeros(nx)
        xi = np.zeros(Ac.shape[0])
        Cr, Dr = Cp[self._read], Dp[self._read]
        n_out = Cp.shape[0] + (m if self._cmd else 0)
        Y = np.zeros((n_out, nt))
        for j in range(n_fine + 1):
            w = Wf[:, j]
            if j % Ns == 0:
                k = j // Ns
                r = Cr @ x + Dr[:, :m] @ held(j - 1 - qf) + Dr[:, m:] @ w
                raw[k] = Cc @ xi + Dc @ r
                xi = Ac @ xi + Bc @ r
                if limits is not None:
                    cmds[k] = np.clip(raw[k], -limits, limits)
                    if feedback is not None:
                        xi = xi + feedback @ (cmds[k] - raw[k])
            uc_plus = held(j - qf - 1) if rf > 0 else held(j - qf)
            if j % Nr == 0:
                i = j // Nr
                Y[:Cp.shape[0], i] = Cp @ x + Dp[:, :m] @ uc_plus + Dp[:, m:] @ w
                if self._cmd:
                    Y[Cp.shape[0]:, i] = raw[j // Ns]
            if j == n_fine:
                break
            w1 = Wf[:, j + 1]
            if rf > 0:
                frac = rf / delta
                wm = w + (w1 - w) * frac
                (P1, S1, E1), (P2, S2, E2) = pieces
                ua, ub = held(j - qf - 1), held(j - qf)
                x = P1 @ x + S1 @ np.concatenate([ua, w]) + E1 @ np.concatenate([ua, wm])
                x = P2 @ x + S2 @ np.concatenate([ub, wm]) + E2 @ np.concatenate([ub, w1])
            else:
                P1, S1, E1 = pieces[0]
                u0 = held(j - qf)
                x = P1 @ x + S1 @ np.concatenate([u0, w]) + E1 @ np.concatenate([u0, w1])
        if commands:
            return Y, raw[:n_fine // Ns + 1]
        return Y

    def __repr__(self) -> str:
        extra = ", predictor form (one-sample computation delay)" \
            if self.computation_delay else ""
        if self.delay:
            extra += f", delay {self.delay:g} s"
        return (f"SampledLoop({self.name!r}, h={self.dt:g} s{extra}; "
                f"{len(self._all_inputs)} inputs, {len(self._all_outputs)} outputs)")


class SampledSaturatedLoop(LimitedLoopLabels, ClosedLoop):
    """A sampled controller with force limits: each command clipped before it is held.

    ``closed_loop(structure, controller, sample_time=h, force_limit=F)``.
    At every sample t_k the controller computes u_cmd,k (the ``u_cmd[j]``
    outputs) and the actuators receive clip(u_cmd,k, -F, F), held
    constant (zero-order hold) until the next sample, after the common
    delay when given. Between samples the structure and its actuators are
    linear with a constant input, so `time_response` (and `simulate`)
    stays exact as for `SampledLoop` (``ag`` linear between record
    instants): the loop is nonlinear only at the sample instants. A
    Kalman filter predicts with the clipped command (the force it knows to
    be applied: its model has no actuators and no delay); a modal filter
    and full-state feedback have no memory of the command (with
    ``computation_delay`` the computed command waits one sample, then is
    clipped).

    The response has ``time_saturated``, an (m,) array: the time (s) over
    [t[0], t[-1]] during which each held command ``u_cmd[j]`` exceeded its
    limit (exact: the commands are constant between samples). `poles`,
    `z_poles`, `frequency_response`, `h2_norm` and `to_statespace` are
    those of the unsaturated sampled loop `linear` and warn
    `SaturationWarning`.

    With a first-order actuator (or any with a non-negative impulse
    response and DC gain 1) the applied force stays within the limits; a
    user's LTI actuator may overshoot them.

    Parameters
    ----------
    linear : SampledLoop
        The loop without the limits (with ``u_cmd[j]`` outputs).
    limits : (m,) array_like
        Force limits (N).
    outputs, inputs : sequence of str, optional
        The outputs computed and the inputs driven (the others held at
        zero), see `select`.

    Built by `closed_loop` (``sample_time=`` and ``force_limit=``); not
    meant to be called directly.

    Attributes
    ----------
    linear : SampledLoop
    force_limit : (m,) ndarray
        The limits (N).
    dt : float
        The sample time h (s).
    hybrid : bool
        True (as `SampledLoop`).

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> loop = modalctl.closed_loop(b, c, sample_time=0.005, force_limit=2e4,
    ...                             actuator=modalctl.first_order_actuator(0.01))
    >>> gm = modalctl.band_limited_white_noise(0.0159, 10.0, 2.0, 0.005, seed=0)
    >>> r = modalctl.simulate(loop, gm)
    >>> loop.is_linear, bool(abs(r.group("u")).max() <= 2e4 * (1 + 1e-12))
    (False, True)
    >>> r.time_saturated.shape
    (6,)
    """

    is_linear = False
    modal_model = None
    hybrid = True
    _noun = "the sampled loop"

    def __init__(self, linear: SampledLoop, limits, *, outputs=None, inputs=None):
        self.linear = linear
        self.force_limit = np.array(limits, dtype=float)
        self.force_limit.flags.writeable = False
        self.name = linear.name
        self.dt = linear.dt
        self.delay = linear.delay
        self.computation_delay = linear.computation_delay
        self.discrete_filter = linear.discrete_filter
        self.sensors = linear.sensors
        self._outputs = list(outputs) if outputs is not None else None
        self._inputs = list(inputs) if inputs is not None else None
        Ac, Bc, Cc, Dc, dkf = linear._comp
        # the Kalman filter's prediction x+ = Ad x + Bd u + ...: Bd times the
        # clipping's correction makes it predict with the applied command
        self._feedback = None if dkf is None else np.asarray(dkf.Bd, dtype=float)

    def __repr__(self) -> str:
        return (f"SampledSaturatedLoop({self.name!r}, h={self.dt:g} s: "
                f"{len(self.output_labels)} outputs, force limits "
                f"{np.array2string(self.force_limit, precision=4)} N"
                + (f", delay {self.delay:g} s" if self.delay else "") + ")")

    @property
    def sample_time(self) -> float:
        """h (s), the same as `dt`."""
        return self.dt

    def _linear_part(self, outputs=None) -> SampledLoop:
        return self.linear.select(list(self.resolve_outputs(outputs)), self.input_labels)

    def poles(self) -> np.ndarray:
        """Poles s = ln(z) / h (rad/s) of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the poles are those")
        return self.linear.poles()

    def z_poles(self) -> np.ndarray:
        """z-plane poles of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the poles are those")
        return self.linear.z_poles()

    def unstable_pole(self, max_states: int | None = None) -> complex | None:
        """The unsaturated loop's (no warning: the stability check of `simulate`)."""
        return self.linear.unstable_pole(max_states)

    def resolve_outputs(self, outputs=None) -> tuple:
        """Output names from names or bare prefixes (None: `output_labels`)."""
        if outputs is None:
            return tuple(self.output_labels)
        return tuple(expand_names(outputs, self.output_labels, "outputs"))

    def select(self, outputs, inputs=None) -> "SampledSaturatedLoop":
        """The loop with the chosen outputs, driven by the chosen inputs only.

        The loop is nonlinear: the inputs left out are held at zero (it is
        not a part of a superposition).
        """
        ins = None if inputs is None else expand_names(inputs, self.input_labels,
                                                       "inputs")
        return SampledSaturatedLoop(self.linear, self.force_limit,
                                    outputs=list(self.resolve_outputs(outputs)),
                                    inputs=ins)

    def to_statespace(self, outputs=None) -> ct.StateSpace:
        """The unsaturated discrete equivalent (warns `SaturationWarning`)."""
        self._warn("this is the state-space model")
        return self._linear_part(outputs).to_statespace()

    def frequency_response(self, omega, *args, outputs=None) -> ct.FrequencyResponseData:
        """Of the unsaturated loop at z = e^{j omega h} (warns `SaturationWarning`)."""
        self._warn("the frequency response is that")
        return self._linear_part(outputs).frequency_response(omega, *args)

    def h2_norm(self, outputs=None) -> float:
        """Of the unsaturated loop (warns `SaturationWarning`)."""
        self._warn("the H2 norm is that")
        return self._linear_part(outputs).h2_norm()

    def time_response(self, t, inputs, outputs=None) -> ct.TimeResponseData:
        """Exact response of the clipped loop from rest at the record instants `t` (s).

        Parameters
        ----------
        t : (nt,) array_like
            Uniform record instants (s), commensurate with the sample time
            (as for `SampledLoop.time_response`).
        inputs : array_like
            (nt,) for one input, else (n_inputs, nt), in `input_labels`
            order, held linear between record instants.
        outputs : str or sequence of str, optional

        Returns
        -------
        control.TimeResponseData
            ``.y`` of shape (n_outputs, nt), and ``.time_saturated``, an
            (m,) array: the time (s) each held command ``u_cmd[j]``
            exceeded its limit over [t[0], t[-1]].

        Raises
        ------
        ValueError
            As `SampledLoop.time_response`.
        """
        lin = self.linear
        t = np.asarray(t, dtype=float).ravel()
        nt = t.size
        U = np.asarray(inputs, dtype=float)
        given = self.input_labels
        if U.ndim == 1:
            U = U[None, :]
        if U.shape != (len(given), nt):
            raise ValueError(f"inputs must have shape ({len(given)}, {nt}) (one row "
                             f"per input {given}), got {U.shape}")
        chosen = outputs if outputs is not None else self._outputs
        out_names = list(expand_names(chosen, lin._all_outputs, "outputs")) \
            if chosen is not None else list(lin.output_labels)
        oi = [lin._all_outputs.index(s) for s in out_names]
        W = np.zeros((len(lin._all_inputs), nt))
        W[[lin._all_inputs.index(s) for s in given]] = U
        Y, raw = lin._simulate(t, W, limits=self.force_limit, feedback=self._feedback,
                               commands=True)
        # command k is held over [t0 + k h, t0 + (k + 1) h), cut at t[-1]
        span = float(t[-1] - t[0]) if nt > 1 else 0.0
        held = np.clip(span - self.dt * np.arange(raw.shape[0]), 0.0, self.dt)
        over = np.abs(raw) > self.force_limit[None, :]
        ts = held @ over
        resp = ct.TimeResponseData(t, Y[oi], None, U, output_labels=out_names,
                                   input_labels=given, sysname=self.name,
                                   squeeze=False)
        resp.time_saturated = ts
        return resp


# ----------------------------------------------------------------------
# the constructor
# ----------------------------------------------------------------------
def _fastest(controller: ModalController, estimator, comp_poles) -> float:
    """omega_max (rad/s): the controlled and estimated modes, the designed
    poles, the estimator's error poles and the continuous compensator's poles."""
    mm = controller.modal_model
    modes = list(controller.modes)
    if estimator is not None:
        modes = sorted(set(modes) | set(estimator.modes))
    values = [mm.omega[modes], np.abs(controller.closed_loop_poles)]
    if isinstance(estimator, KalmanFilter):
        values += [np.abs(estimator.error_poles), np.abs(comp_poles)]
    return float(max(np.max(v) for v in values if np.size(v)))


def _alias_check(structure, controller, estimator, h: float) -> None:
    """AliasingWarning when a mode that is neither controlled nor estimated
    lies above the Nyquist frequency pi / h."""
    mm = controller.modal_model
    if mm.structure is structure:
        omega = np.asarray(mm.omega)
        known = set(controller.modes) | set(estimator.modes if estimator is not None
                                            else ())
        idx = [j for j in range(omega.size) if j not in known]
    else:
        from ..model.modal_analysis import modal_analysis
        omega = np.asarray(modal_analysis(structure).omega)
        idx = list(range(len(controller.modes), omega.size))
    fast = [j for j in idx if omega[j] > math.pi / h]
    if fast:
        warnings.warn(f"{len(fast)} uncontrolled mode(s) (from mode {fast[0]}, "
                      f"{omega[fast[0]]:.4g} rad/s) lie above the Nyquist frequency "
                      f"pi / h = {math.pi / h:.4g} rad/s: the sampled readings alias "
                      f"them (no anti-aliasing filter is modelled)", AliasingWarning,
                      stacklevel=4)


def check_sampling(structure, controller, estimator, h: float, *, stacklevel: int = 3) -> None:
    """The checks of a controller sampled every `h` s (`closed_loop`, `spillover`).

    ValueError when h >= pi / omega_max of the controlled or estimated
    modes and the compensator's poles; `SamplingWarning` below
    `MIN_SAMPLES_PER_PERIOD` samples per period of the fastest of them;
    `AliasingWarning` when uncontrolled modes lie above pi / h.
    """
    comp_poles = np.zeros(0)
    if isinstance(estimator, KalmanFilter):
        A, _, _, _ = compensator_matrices(controller, estimator)
        comp_poles = np.linalg.eigvals(A)
    w_max = _fastest(controller, estimator, comp_poles)
    if h >= math.pi / w_max:
        raise ValueError(f"sample_time {h:g} s is at least pi / omega_max = "
                         f"{math.pi / w_max:.4g} s (omega_max = {w_max:.4g} rad/s, the "
                         f"fastest controlled or estimated mode or pole of the "
                         f"controller): the controller cannot be sampled")
    per_period = 2 * math.pi / (w_max * h)
    if per_period < MIN_SAMPLES_PER_PERIOD:
        warnings.warn(f"sample_time {h:g} s gives {per_period:.3g} samples per period "
                      f"of the fastest controlled or estimated mode or pole "
                      f"({w_max:.4g} rad/s), fewer than {MIN_SAMPLES_PER_PERIOD}: the "
                      f"sampled loop may differ much from the continuous design",
                      SamplingWarning, stacklevel=stacklevel)
    _alias_check(structure, controller, estimator, h)


def sampled_loop(structure, controller: ModalController, *, sample_time: float,
                 computation_delay: bool = False, estimator=None, actuator=None,
                 delay: float | None = None, force_limit=None, name: str | None = None,
                 method: str = "auto", modal_options: bool = False
                 ) -> SampledLoop | SampledSaturatedLoop:
    """The structure under the sampled controller: ``closed_loop(..., sample_time=h)``.

    Parameters
    ----------
    structure : Structure
    controller : ModalController
    sample_time : float
        h (s), > 0.
    computation_delay : bool, optional
        One sample of computation delay: u_k from the readings at t_{k-1}
        (the Kalman filter in predictor form). Default False (current
        form: u_k from y_k, computed instantly).
    estimator : KalmanFilter or ModalFilter, optional
        Sampled as described in the module docstring.
    actuator : LTI system, optional
        Actuator dynamics between the held command and the structure (see
        `loop.actuators.actuator_bank`).
    delay : float, optional
        Common delay at the actuators (s), exact in time response and in
        the discrete equivalent (no Pade approximation). The Kalman
        filter's model knows neither the delay nor the actuators: it
        removes the accelerometer feed-through of the sampled applied
        force but predicts with its own command (a model error, condition
        4 of docs/output-feedback.md).
    force_limit : float or sequence of float, optional
        Force limits (N, > 0; one for every actuator or one each): each
        command is clipped at its sample, before the actuators (a
        `SampledSaturatedLoop`; the Kalman filter predicts with the
        clipped command).
    name : str, optional
    method : str, optional
        Only the dense representation exists: "auto", "direct",
        "statespace" or "interconnect" (all the same here).
    modal_options : bool, optional
        True if the caller asked for the modal route's options.

    Returns
    -------
    SampledLoop or SampledSaturatedLoop
        The latter with `force_limit`.

    Raises
    ------
    TypeError
        If the sample time is not a number or computation_delay not a bool,
        or a force limit is not a number.
    ValueError
        If a force limit is not > 0 or their number is neither 1 nor m; if
        the sample time is not positive and finite, or at least
        pi / omega_max (omega_max the fastest controlled or estimated
        mode, designed pole, estimator error pole or compensator pole:
        the controller cannot be sampled), or no controller is given.
    NotImplementedError
        For the modal route.

    Warns
    -----
    SamplingWarning
        Below `MIN_SAMPLES_PER_PERIOD` samples per period 2 pi / omega_max.
    AliasingWarning
        If uncontrolled modes lie above pi / h.
    StabilityWarning
        If the sampled loop is not asymptotically stable (always checked).

    Examples
    --------
    >>> import modalctl
    >>> from modalctl.loop.sampled import sampled_loop
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> loop = sampled_loop(b, c, sample_time=0.005, delay=0.002,
    ...                     actuator=modalctl.first_order_actuator(0.01))
    >>> loop.output_labels[-6:-4], loop.delay
    (['u_cmd[0]', 'u_cmd[1]'], 0.002)
    """
    h = check_sample_time(sample_time)
    if not isinstance(computation_delay, (bool, np.bool_)):
        raise TypeError(f"computation_delay must be True or False, got "
                        f"{computation_delay!r}")
    check_loop_arguments(structure, controller, name)
    if controller is None:
        raise ValueError("sample_time needs a controller (got controller=None)")
    check_controller_fits(structure, controller)
    if method == "modal" or modal_options:
        raise NotImplementedError("the modal route of a sampled loop is not available "
                                  "yet: use method='direct'")
    n, m = structure.n, structure.m
    if n > config.get("dense_plant_limit"):
        raise ValueError(f"a dense closed loop of {n} DOFs would have {2 * n} "
                         f"states; above {config.get('dense_plant_limit')} DOFs the "
                         f"sampled loop is not available")
    d = 0.0 if delay is None else check_delay(delay)
    limits = None
    if force_limit is not None:
        limits = check_force_limit(force_limit, m)
    sens = None
    if estimator is not None:
        check_estimator(controller, estimator)
        check_sensors(estimator.sensors, n)
        sens = estimator.sensors
    check_sampling(structure, controller, estimator, h, stacklevel=4)
    P0 = plant(structure, sensors=sens)
    if actuator is not None:
        Pc = actuated_plant(P0, m, actuator, 0.0)
        labels = list(Pc.output_labels)
    else:
        Pc = P0
        labels = list(P0.output_labels) + signal_names("u", m)
    Ap, Bp, Cp, Dp = (np.asarray(x, dtype=float) for x in (Pc.A, Pc.B, Pc.C, Pc.D))
    if actuator is None:
        nw = Bp.shape[1] - m
        Cp = np.vstack([Cp, np.zeros((m, Ap.shape[0]))])
        Dp = np.vstack([Dp, np.hstack([np.eye(m), np.zeros((m, nw))])])
    # outputs z, v, a, drift, u, then y
    p = sens.p if sens is not None else 0
    order = list(range(4 * n)) + [labels.index(s) for s in signal_names("u", m)] + \
        [labels.index(s) for s in (sens.labels if sens is not None else [])]
    Cp, Dp = Cp[order], Dp[order]
    labels = [labels[i] for i in order]
    if estimator is None:
        read = list(range(2 * n))                     # z, v: the state
    else:
        read = list(range(4 * n + m, 4 * n + m + p)) + list(range(4 * n, 4 * n + m))
    comp = discrete_compensator(controller, estimator, h, bool(computation_delay))
    inputs = ["ag"] + (list(sens.noise_labels) if sens is not None else [])
    states = list(Pc.state_labels)
    if comp[0].shape[0]:
        if comp[4] is not None:
            states += list(estimator.state_labels)
        else:
            states += signal_names("u_next", m)
    kind = f"{controller.kind} sampled loop" + (f" with {estimator.kind}"
                                                if estimator is not None else "")
    loop = SampledLoop(name=name or kind, h=h, Ap=Ap, Bp=Bp, Cp=Cp, Dp=Dp,
                       plant_outputs=labels, inputs=inputs, n_u=m, read_rows=read,
                       comp=comp, delay=d, computation_delay=bool(computation_delay),
                       cmd_outputs=actuator is not None or d > 0 or limits is not None,
                       dkf=comp[4],
                       states=states, sensors=sens)
    pole = loop.unstable_pole()
    if pole is not None:
        z = loop.z_poles()
        worst = z[np.argmax(np.abs(z))]
        what = f"the {kind} (h = {h:g} s)" + (" without its force limits"
                                              if limits is not None else "")
        warnings.warn(f"{what} is not asymptotically stable: pole "
                      f"z = {complex(worst):.4g} (|z| = {abs(worst):.4g}; s = ln(z) / h "
                      f"= {pole:.4g} rad/s)", StabilityWarning, stacklevel=3)
    if limits is not None:
        return SampledSaturatedLoop(loop, limits)
    return loop
