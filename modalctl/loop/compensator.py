"""A modal controller with its estimator as one python-control block.

`output_feedback` turns a controller and an estimator into the
compensator a building runs: inputs the sensor outputs ``y[k]``, outputs
the actuator forces ``u[j]`` (or another prefix), so that
``control.interconnect([plant(s, sensors=S), K], inputs="ag", ...)``
closes the loop by signal names alone.
"""

from __future__ import annotations

import numpy as np

import control as ct

from .._core.signals import signal_names, system_name
from ..design.controller import ModalController, check_prefix
from .estimators import KalmanFilter, ModalFilter, check_estimator, gain_matrix

__all__ = ["output_feedback", "compensator_matrices"]


def compensator_matrices(controller: ModalController,
                         estimator: KalmanFilter | ModalFilter, *,
                         applied: bool = False) -> tuple:
    """(A, B, C, D) of the compensator y -> u (see `output_feedback`).

    With `applied` the inputs are [y; u_a], the force actually applied,
    which the estimator is fed instead of its own command.
    """
    m = controller.structure.m
    if isinstance(estimator, ModalFilter):
        Kc = np.hstack([controller.G1, controller.G2])      # u = -[G1 G2] F y
        D = -Kc @ estimator.F
        p = D.shape[1]
        if applied:
            D = np.hstack([D, np.zeros((m, m))])
        return np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((m, 0)), D
    k = len(estimator.modes)
    K = gain_matrix(controller, k)
    L = np.asarray(estimator.L)
    p = L.shape[1]
    if applied:
        A = estimator.A - L @ estimator.C
        B = np.hstack([L, estimator.B - L @ estimator.D])
        return A, B, -K, np.zeros((m, p + m))
    A = estimator.A - estimator.B @ K - L @ (estimator.C - estimator.D @ K)
    return A, L.copy(), -K, np.zeros((m, p))


def output_feedback(controller: ModalController, estimator: KalmanFilter | ModalFilter,
                    *, outputs: str = "u", applied: str | None = None,
                    name: str | None = None) -> ct.StateSpace:
    """The controller with its estimator as a dynamic output-feedback block.

    With a Kalman filter the compensator is

    .. math::

        \\dot{\\hat x} = (A - B K_m - L (C - D K_m)) \\hat x + L y,
        \\qquad u = -K_m \\hat x,

    K_m = [G1, 0, G2, 0] on the estimated [q; q'] (the controlled modes'
    gains of Eq. 8, zero on extra modes): the estimator is fed the force
    it commands, which is the force applied when the actuators are ideal.
    With a modal filter it is static, u = -[G1, G2] F y.

    Parameters
    ----------
    controller : ModalController
    estimator : KalmanFilter or ModalFilter
        Built for this controller (`kalman_filter`, `modal_filter`).
    outputs : str, optional
        Prefix of the output names (default ``"u"``: ``u[j]``, N).
    applied : str, optional
        Prefix of extra inputs carrying the force actually applied (e.g.
        ``"u"`` with ``outputs="u_cmd"`` when actuators lag or saturate):
        the estimator is then fed those, x' = (A - L C) x + (B - L D) u_a
        + L y, instead of its own command. Default None (no such inputs).
    name : str, optional

    Returns
    -------
    control.StateSpace
        Inputs ``y[k]`` (the sensors' units), outputs ``u[j]`` (N), states
        ``qhat[j]``, ``dqhat[j]`` (j the zero-based mode index; none for a
        modal filter).

    Raises
    ------
    TypeError
        If the arguments are of the wrong type.
    ValueError
        If the estimator was built for another controller or `outputs` is
        not a valid signal prefix or names signals of the plant (such as
        ``y``, the compensator's own inputs).

    See Also
    --------
    ModalController.feedback_block : the static full-state block.
    closed_loop : the structure with this compensator in the loop.

    Examples
    --------
    >>> import control as ct, modalctl
    >>> b = modalctl.examples.six_story()
    >>> c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    >>> S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    >>> K = modalctl.output_feedback(c, modalctl.kalman_filter(c, S, S0=0.0159))
    >>> K.input_labels, K.noutputs, K.nstates
    (['y[0]', 'y[1]'], 6, 4)
    >>> cl = ct.interconnect([modalctl.plant(b, sensors=S), K], inputs="ag",
    ...                      outputs=["z[5]", "u[0]"], check_unused=False)
    >>> cl.nstates
    16
    """
    if not isinstance(controller, ModalController):
        raise TypeError(f"controller must be a ModalController (from imsc or mimsc), "
                        f"got {type(controller).__name__}")
    check_estimator(controller, estimator)
    prefix = check_prefix(outputs)
    m = controller.structure.m
    inputs = list(estimator.sensors.labels)
    if applied is not None:
        if check_prefix(applied, "applied") == prefix:
            raise ValueError(f"applied must differ from outputs, both are {prefix!r}")
        inputs += signal_names(applied, m)
    A, B, C, D = compensator_matrices(controller, estimator, applied=applied is not None)
    states = list(estimator.state_labels) if estimator.n_states else None
    return ct.ss(A, B, C, D, inputs=inputs,
                 outputs=signal_names(prefix, m), states=states,
                 name=system_name(name or f"{controller.kind} with {estimator.kind}"))
