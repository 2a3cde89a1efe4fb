"""State-space plants of a structure as python-control `StateSpace` objects.

Signals (zero-based indices as python-control names vector signals; index 0
is the first DOF, the bottom floor (floor 0) of a building):

- inputs ``u[j]``: actuator forces (N); ``ag``: ground acceleration (m/s^2);
- states ``z[i]``, ``v[i]``: displacements (m) and velocities (m/s) relative
  to the ground;
- outputs ``z[i]``, ``v[i]``; ``a[i]``: absolute accelerations (m/s^2),
  z'' + r a_g; ``drift[i]``: interstory drifts z[i] - z[i-1] (m), with
  z[-1] = 0 (the ground), for DOFs numbered floor by floor.
"""

from __future__ import annotations

from typing import Sequence

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from .._core.signals import signal_names, system_name
from ..model.modal_analysis import ModalModel
from ..model.structure import Structure
from .._core import config
from .sensors import Sensors, check_sensors, modal_sensor_matrices, plant_rows

__all__ = ["plant", "modal_plant", "drift_matrix"]


def drift_matrix(n: int) -> np.ndarray:
    """(n, n) matrix T with drift = T z, drift[i] = z[i] - z[i-1], z[-1] = 0."""
    return np.eye(n) - np.eye(n, k=-1)


def _dense(mat) -> np.ndarray:
    return mat.toarray() if sps.issparse(mat) else np.asarray(mat, dtype=float)


def mass_solver(M):
    """(X, out=None) -> M^-1 X as a dense array, for the SPD mass matrix M.

    A lumped (diagonal) M, the usual case, is a row scaling: O(n^2) for an
    n x n right-hand side instead of a Cholesky factorisation and two
    triangular solves, O(n^3); with `out` it is written there directly.
    """
    if sps.issparse(M):
        Mc = sps.coo_matrix(M)
        diagonal = bool(np.all(Mc.row == Mc.col))
        d = np.asarray(M.diagonal(), dtype=float)
        if not diagonal:
            M = M.toarray()
    else:
        M = np.asarray(M, dtype=float)
        d = np.diag(M).copy()
        diagonal = np.count_nonzero(M) == np.count_nonzero(d)
    if diagonal:
        def solve(X, out=None):
            return np.divide(_dense(X), d[:, None], out=out)
        return solve
    fac = sla.cho_factor(M)

    def solve(X, out=None):
        Y = sla.cho_solve(fac, _dense(X))
        if out is None:
            return Y
        out[...] = Y
        return out
    return solve


def output_names(n: int, m: int | None = None) -> list[str]:
    """Output names of the plant and closed loops: z, v, a, drift (, u)."""
    names = signal_names("z", n) + signal_names("v", n) + signal_names("a", n) \
        + signal_names("drift", n)
    return names + (signal_names("u", m) if m else [])


def plant(structure: Structure, *, sensors: Sensors | None = None,
          name: str | None = None) -> ct.StateSpace:
    """The structure as a python-control `StateSpace` with named signals.

    With x = [z; v] (relative displacement, m; relative velocity, m/s):

        x' = [[0, I], [-M^-1 K, -M^-1 C]] x + [[0, 0], [M^-1 D, -r]] [u; a_g]

    Outputs are z, v, the absolute accelerations a = M^-1 (D u - K z - C v)
    (m/s^2; no direct feed-through from a_g) and the drifts. With
    `sensors`, inputs ``noise[k]`` follow ``ag`` and outputs ``y[k]``
    follow the drifts: y_k = (channel k) + noise_k, in the order given.

    Parameters
    ----------
    structure : Structure
    sensors : Sensors, optional
        Measured channels (see `sensors`).
    name : str, optional
        System name (default the structure's name or ``"plant"``).

    Returns
    -------
    StateSpace
        2n states, m + 1 (+ p) inputs (``u[0]`` ... ``u[m-1]``, ``ag``,
        ``noise[k]``), 4n (+ p) outputs.

    Raises
    ------
    TypeError
        If `structure` is not a `Structure` or `sensors` not a `Sensors`.
    ValueError
        If n exceeds 5000 DOFs (the dense 2n x 2n matrix would not be
        sensible; use the modal representation) or the sensors were made
        for a structure of another size.

    See Also
    --------
    modal_plant : the same plant in modal coordinates.
    closed_loop : the plant with a controller in the loop.

    Examples
    --------
    >>> import modalctl
    >>> P = modalctl.plant(modalctl.shear_building(1e5, 1e8, n=3))
    >>> P.ninputs, P.noutputs, P.nstates
    (4, 12, 6)
    >>> S = modalctl.sensors(modalctl.shear_building(1e5, 1e8, n=3), ["a[2]"], 1e-4)
    >>> P = modalctl.plant(modalctl.shear_building(1e5, 1e8, n=3), sensors=S)
    >>> P.input_labels[-2:], P.output_labels[-1]
    (['ag', 'noise[0]'], 'y[0]')
    """
    if not isinstance(structure, Structure):
        raise TypeError(f"structure must be a modalctl.Structure, got "
                        f"{type(structure).__name__}")
    n, m = structure.n, structure.m
    if sensors is not None:
        check_sensors(sensors, n)
    if n > config.get("dense_plant_limit"):
        raise ValueError(f"a dense state-space plant of {n} DOFs would have "
                         f"{2 * n} states; above {config.get('dense_plant_limit')} DOFs use the "
                         f"modal representation (modal_analysis, closed_loop "
                         f"with method='modal')")
    solve = mass_solver(structure.M)
    MiK, MiC, MiD = solve(structure.K), solve(structure.C), solve(structure.D)
    Z, I = np.zeros((n, n)), np.eye(n)
    A = np.block([[Z, I], [-MiK, -MiC]])
    B = np.block([[np.zeros((n, m)), np.zeros((n, 1))],
                  [MiD, -structure.r[:, None]]])
    C = np.block([[I, Z], [Z, I], [-MiK, -MiC], [drift_matrix(n), Z]])
    Dm = np.block([[np.zeros((2 * n, m + 1))],
                   [MiD, np.zeros((n, 1))],
                   [np.zeros((n, m + 1))]])
    inputs, outputs = signal_names("u", m) + ["ag"], output_names(n)
    if sensors is not None:
        B, C, Dm = _with_sensors(B, C, Dm, C[plant_rows(sensors)],
                                 Dm[plant_rows(sensors)], sensors.p)
        inputs, outputs = inputs + sensors.noise_labels, outputs + sensors.labels
    return ct.ss(A, B, C, Dm, inputs=inputs, outputs=outputs,
                 states=signal_names("z", n) + signal_names("v", n),
                 name=system_name(name or structure.name or "plant"))


def _with_sensors(B, C, D, Cy, Dy, p: int):
    """Append noise inputs and y = Cy x + Dy [u; ag] + noise outputs."""
    B = np.hstack([B, np.zeros((B.shape[0], p))])
    C = np.vstack([C, Cy])
    D = np.block([[D, np.zeros((D.shape[0], p))], [Dy, np.eye(p)]])
    return B, C, D


def modal_plant(modal_model: ModalModel, modes: int | Sequence[int] | None = None,
                *, sensors: Sensors | None = None,
                name: str | None = None) -> ct.StateSpace:
    """The structure in modal coordinates, keeping the chosen modes.

    States q[k], dq[k] of the kept modes obey (Eq. 2)

        q_j'' + 2 xi_j omega_j q_j' + omega_j^2 q_j = L_j u - Gamma_j a_g,

    with L = M*^-1 Phi^T D (Eq. 3d) and Gamma the participation factors.
    Outputs are the modal coordinates, then the physical z, v, a, drift
    rebuilt from the kept modes (z = Phi_k q). Off-diagonal modal damping
    (non-classical C) is neglected, as modal space control does. With all
    modes of a classically damped structure the outputs z, v, a, drift equal
    those of `plant` exactly.

    Parameters
    ----------
    modal_model : ModalModel
    modes : int or sequence of int, optional
        A count R (the first R modes) or zero-based mode indices; default all
        modes of `modal_model`.
    sensors : Sensors, optional
        Adds inputs ``noise[k]`` and outputs ``y[k]`` as in `plant`; on a
        truncated model an accelerometer also has a feed-through from
        ``ag`` (the part of r a_g the kept modes do not carry): this is
        the design model of `kalman_filter`.
    name : str, optional

    Returns
    -------
    StateSpace
        Inputs ``u[j]``, ``ag`` (, ``noise[k]``); states and first outputs
        ``q[k]``, ``dq[k]`` (k indexes the kept modes in order), then
        ``z``, ``v``, ``a``, ``drift`` (m, m/s, m/s^2, m) (, ``y[k]``).

    Raises
    ------
    TypeError
        If `modal_model` is not a `ModalModel` or `sensors` not a `Sensors`.
    ValueError
        If a mode index is out of range or repeated, or the sensors were
        made for a structure of another size.

    See Also
    --------
    plant : the plant in physical coordinates.
    modal_analysis

    Examples
    --------
    >>> import modalctl
    >>> mm = modalctl.modal_analysis(modalctl.shear_building(1e5, 1e8, n=3))
    >>> modalctl.modal_plant(mm, 1).nstates
    2
    """
    from ..design.controller import resolve_modes  # shared mode-list check
    if not isinstance(modal_model, ModalModel):
        raise TypeError(f"modal_model must be a ModalModel (see modal_analysis), "
                        f"got {type(modal_model).__name__}")
    idx = list(resolve_modes(modes if modes is not None else modal_model.n_modes,
                             modal_model.n_modes))
    s = modal_model.structure
    n, m, k = s.n, s.m, len(idx)
    phi = modal_model.Phi[:, idx]
    w2 = modal_model.omega[idx] ** 2
    cw = modal_model.two_xi_omega[idx]
    L = (phi.T @ s.D) / modal_model.m_star[idx][:, None]
    gamma = modal_model.participation[idx]
    Zk, Ik = np.zeros((k, k)), np.eye(k)
    A = np.block([[Zk, Ik], [-np.diag(w2), -np.diag(cw)]])
    B = np.block([[np.zeros((k, m + 1))], [L, -gamma[:, None]]])
    Zn = np.zeros((n, k))
    C = np.block([[Ik, Zk], [Zk, Ik],
                  [phi, Zn], [Zn, phi],
                  [-phi * w2, -phi * cw],
                  [drift_matrix(n) @ phi, Zn]])
    Dm = np.zeros((C.shape[0], m + 1))
    # Absolute acceleration: Phi (q'' ) + r a_g; the kept modes carry
    # Phi L u - Phi Gamma a_g, the truncated ones leave (r - Phi Gamma) a_g.
    Dm[2 * k + 2 * n:2 * k + 3 * n, :m] = phi @ L
    Dm[2 * k + 2 * n:2 * k + 3 * n, m] = s.r - phi @ gamma
    inputs = signal_names("u", m) + ["ag"]
    outputs = signal_names("q", k) + signal_names("dq", k) + output_names(n)
    if sensors is not None:
        check_sensors(sensors, n)
        Cy, Du, Dg = modal_sensor_matrices(phi, w2, cw, L, gamma, s.r, sensors)
        B, C, Dm = _with_sensors(B, C, Dm, Cy, np.hstack([Du, Dg[:, None]]), sensors.p)
        inputs, outputs = inputs + sensors.noise_labels, outputs + sensors.labels
    return ct.ss(A, B, C, Dm, inputs=inputs,
                 outputs=outputs,
                 states=signal_names("q", k) + signal_names("dq", k),
                 name=system_name(name or f"{s.name or 'structure'} (modal)"))
