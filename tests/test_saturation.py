"""The fixed-step scheme of saturated loops (loop/saturation.py)."""

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import modalctl as mc
# internal: the active-set solve and the batch type, tested on their own
from modalctl.loop.batched import BatchResponse
from modalctl.loop.saturation import (bounded_states, deficit, default_substeps, fixed_step,
                                      integrate)

GM = mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)


def _same(a, b, rtol=1e-10):
    """Rows equal to rtol of each row's peak."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.maximum(np.abs(b).max(axis=-1, keepdims=True), 1e-300)
    assert np.all(np.abs(a - b) <= rtol * scale)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 5), st.integers(1, 4), st.integers(0, 2 ** 31 - 1))
def test_deficit_solves_the_clipped_equation(m, runs, seed):
    rng = np.random.default_rng(seed)
    c = rng.normal(scale=3.0, size=(m, runs))
    J = 0.3 * rng.normal(size=(m, m)) / m
    # ||J|| < 1/2 makes u = (I + J)^-1 (c + J clip(u)) a contraction: one
    # solution (a short step keeps J small; with J <= -1 a scalar channel
    # has two, and a guess may pick the other)
    J *= min(1.0, 0.45 / np.linalg.norm(J, 2))
    lim = rng.uniform(0.5, 2.0, size=m)
    d = deficit(c, J, lim)
    u = c + J @ d
    np.testing.assert_allclose(d, np.clip(u, -lim[:, None], lim[:, None]) - u,
                               atol=1e-10)
    # a wrong first guess (the previous step's set) ends at the same solution
    guess = rng.normal(size=(m, runs)) * (rng.random((m, runs)) < 0.5)
    np.testing.assert_allclose(deficit(c, J, lim, guess), d, atol=1e-10)


def test_deficit_from_a_guess_that_cycles():
    # J = -0.54: from the wrong set (saturated) the iteration alternates
    # between the two signs; the solve restarts from the sets of c alone
    c, J, lim = np.array([[0.0145, -3.7578]]), np.array([[-0.5405]]), np.array([1.7303])
    d = deficit(c, J, lim, np.array([[-0.125, 0.931]]))
    u = c + J @ d
    np.testing.assert_allclose(d, np.clip(u, -lim[:, None], lim[:, None]) - u, atol=1e-12)
    assert d[0, 0] == 0.0


def test_default_substeps():
    assert default_substeps(0.01, 0.0) == 1
    assert default_substeps(0.01, 100.0) == 4
    assert default_substeps(0.01, 25.0) == 1


def test_bounded_states_are_the_first_order_lags_of_one_channel():
    # internal: the states the projection bounds (x' = -a x + b s_j only)
    A = np.array([[-100.0, 0, 0, 0], [0, -50.0, 3.0, 0], [1.0, 0, -2.0, 0],
                  [0, 0, 0, -10.0]])
    Bs = np.array([[-200.0, 0], [0, 1.0], [0, 0], [1.0, 1.0]])
    idx, ch, gain = bounded_states(A, Bs)
    assert idx.tolist() == [0] and ch.tolist() == [0]
    np.testing.assert_allclose(gain, [2.0])
    # another input in the row: not a lag of the clipped signal alone
    assert bounded_states(A, Bs, np.array([[1.0], [0], [0], [0]]))[0].size == 0


def _sdof_with_a_lag(tau=0.05):
    """A clipped SDOF loop: states z, v and a first-order actuator's force."""
    w, zeta, kp, kd = 2 * np.pi, 0.02, 60.0, 15.0
    A = np.array([[0, 1, 0], [-w ** 2, -2 * zeta * w, 1.0], [0, 0, -1 / tau]])
    Bs, Bw = np.array([[0], [0], [1 / tau]]), np.array([[0], [1.0], [0]])
    Cc, Dc = np.array([[-kp, -kd, 0.0]]), np.zeros((1, 1))
    return A, Bs, Bw, Cc, Dc


def test_projection_bounds_the_lag_and_is_coordinate_free():
    # internal: the projection of `integrate`, in the loop's coordinates and
    # in transformed ones (x = T X, the lag's state x_a = X_a + r X, the
    # `bounded` tuple's R as in the modal route's upstream decoupling)
    A, Bs, Bw, Cc, Dc = _sdof_with_a_lag()
    t = np.arange(0, 4.0, 0.01)
    W = (3.0 * np.sin(2 * np.pi * t) * np.exp(-0.3 * t))[None, None]
    lim = np.array([1.0])
    h = 0.01
    plain = fixed_step(A + Bs @ Cc, Bw, Bs, Cc, Dc, h)
    X0, U0 = integrate(plain, lim, W)
    bounded = bounded_states(A, Bs, Bw)
    assert bounded[0].tolist() == [2]
    X1, U1 = integrate(fixed_step(A + Bs @ Cc, Bw, Bs, Cc, Dc, h, bounded), lim, W)
    assert np.abs(X0[:, 2]).max() > 1 + 1e-3            # the linear hold overshoots
    assert np.abs(X1[:, 2]).max() <= 1 + 1e-12          # the projection does not
    T = np.eye(3)
    T[2, :2] = [0.7, -0.02]
    Ti = np.linalg.inv(T)
    At, Bst, Bwt, Cct = Ti @ A @ T, Ti @ Bs, Ti @ Bw, Cc @ T
    R = T[bounded[0]]
    step = fixed_step(At + Bst @ Cct, Bwt, Bst, Cct, Dc, h, bounded + (R,))
    X2, U2 = integrate(step, lim, W)
    np.testing.assert_allclose(np.einsum("ij,tjr->tir", T, X2), X1, rtol=0,
                               atol=1e-10 * np.abs(X1).max())
    np.testing.assert_allclose(U2, U1, rtol=0, atol=1e-10 * np.abs(U1).max())


@pytest.fixture(scope="module")
def loop(six):
    c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    kf = mc.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    return mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01),
                          force_limit=3e4, method="direct")


def test_batch_runs_equal_single_runs(loop):
    rng = np.random.default_rng(0)
    t = GM.time
    W = np.zeros((3, 3, t.size))
    for r in range(3):
        W[r, 0] = (1 + 0.5 * r) * GM.acceleration
        W[r, 1:] = 1e-3 * rng.normal(size=(2, t.size))
    batch = loop.batch_response(t, W, outputs=["z[5]", "u"])
    assert isinstance(batch, BatchResponse)
    assert batch.outputs.shape == (3, 7, t.size) and batch.time_saturated.shape == (3, 6)
    assert batch.output_labels == ("z[5]",) + tuple(f"u[{j}]" for j in range(6))
    for r in range(3):
        one = loop.time_response(t, W[r], outputs=["z[5]", "u"])
        y = np.asarray(one.y)
        _same(batch.outputs[r], y)
        np.testing.assert_allclose(batch.time_saturated[r], one.time_saturated,
                                   atol=1e-12)
    assert batch.time_saturated[2].sum() > batch.time_saturated[0].sum()


def test_batch_of_a_selected_loop(loop):
    sub = loop.select(["z[5]"], "ag")
    W = np.stack([GM.acceleration[None], 2 * GM.acceleration[None]])
    batch = sub.batch_response(GM.time, W)
    assert batch.output_labels == ("z[5]",)
    one = sub.time_response(GM.time, 2 * GM.acceleration)
    np.testing.assert_allclose(batch.outputs[1, 0], np.asarray(one.y)[0], rtol=0,
                               atol=1e-10 * np.abs(one.y).max())


def test_batch_inputs_are_checked(loop):
    with pytest.raises(ValueError, match=r"inputs must have shape \(runs, 3, "):
        loop.batch_response(GM.time, np.zeros((2, 1, GM.time.size)))


def test_simulate_equals_the_single_run(loop):
    r = mc.simulate(loop, GM)
    b = loop.batch_response(GM.time, np.asarray(r.u)[None])
    _same(b.outputs[0], r.y)


def test_against_input_output_response(six):
    # independent check: the clipped loop as a control.nlsys, Radau at rtol 1e-6
    c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
    limit = 2.5e4
    loop = mc.closed_loop(six, c, actuator=mc.first_order_actuator(0.01),
                          force_limit=limit, method="direct")
    P = mc.plant(six)
    A, B, K = np.asarray(P.A), np.asarray(P.B), np.asarray(c.K)

    def upd(t, x, w, params):
        s = np.clip(-K @ x[:12], -limit, limit)
        return np.r_[A @ x[:12] + B[:, :6] @ x[12:] + B[:, 6] * w[0], (s - x[12:]) / 0.01]

    sys = ct.nlsys(upd, lambda t, x, w, params: x[:6], inputs=1, outputs=6, states=18)
    ref = ct.input_output_response(sys, GM.time, GM.acceleration,
                                   solve_ivp_method="Radau",
                                   solve_ivp_kwargs=dict(rtol=1e-6, atol=1e-12,
                                                         max_step=0.002))
    r = mc.simulate(loop, GM)
    assert r.time_saturated.max() > 0.1
    np.testing.assert_allclose(r.peak_of("z"), np.abs(ref.outputs).max(axis=1),
                               rtol=1e-4)


def test_batch_of_a_delayed_saturated_loop(six):
    # the exact delay (method of steps) runs one record at a time, same results
    c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
    loop = mc.closed_loop(six, c, actuator=mc.first_order_actuator(0.01), delay=0.005,
                          force_limit=2e4, method="direct")
    W = np.stack([GM.acceleration[None], 0.5 * GM.acceleration[None]])
    batch = loop.batch_response(GM.time, W, outputs="u")
    assert batch.outputs.shape == (2, 6, GM.time.size)
    for r in range(2):
        one = loop.time_response(GM.time, W[r], outputs="u")
        _same(batch.outputs[r], np.asarray(one.y))
        np.testing.assert_allclose(batch.time_saturated[r], one.time_saturated)
