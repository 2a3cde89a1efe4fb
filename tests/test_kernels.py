"""Tests of the modal loop's numerical kernels (modalctl.loop.kernels).

Each kernel is checked against the textbook computation it replaces:
scipy's expm, solve_sylvester and solve_continuous_lyapunov, numpy's
roots and solve, python-control's forced_response and the plain
step-by-step recursion.
"""

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

# internal: the discretisation kernels and their cache are internals tested directly
from modalctl.loop import kernels as k


def modes(nd, seed=0, xi=(0.01, 0.3)):
    """a = omega^2, c = 2 xi omega of nd stable modes."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(1.0, 60.0, nd))
    x = rng.uniform(*xi, nd)
    return w * w, 2 * x * w


def companion(a, c):
    return np.array([[0.0, 1.0], [-a, -c]])


def block_diagonal(a, c):
    """The modes as one system, states laid out [q-parts, v-parts]."""
    nd = a.size
    return np.block([[np.zeros((nd, nd)), np.eye(nd)], [-np.diag(a), -np.diag(c)]])


def test_companion_roots():
    a, c = modes(6)
    a[-1], c[-1] = 4.0, 10.0                     # an overdamped mode: real roots
    r = k.companion_roots(a, c)
    for i in range(a.size):
        np.testing.assert_allclose(np.sort_complex(r[i]),
                                   np.sort_complex(np.roots([1.0, c[i], a[i]])),
                                   rtol=1e-12)
    assert np.all(r[-1].imag == 0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), log_scale=st.floats(-3.0, 1.0))
def test_expm_stack_equals_scipy(seed, log_scale):
    # A dt of the modal loop: entries up to ~10 (omega dt, with squaring).
    X = np.random.default_rng(seed).standard_normal((5, 4, 4)) * 10.0 ** log_scale
    got = k.expm_stack(X)
    want = np.stack([sla.expm(x) for x in X])
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)
    norm = np.abs(X).sum(axis=2).max(axis=1)[:, None, None]
    assert np.all(np.abs(got - want) <= 1e-13 * scale * np.maximum(norm, 1.0) ** 2)


def test_expm_stack_empty():
    assert k.expm_stack(np.zeros((0, 4, 4))).shape == (0, 4, 4)


def test_foh_matches_forced_response():
    """x' = A x + b u, u linear between samples: python-control's own assumption."""
    rng = np.random.default_rng(3)
    a, c = modes(3, 3)
    A = block_diagonal(a, c) + 0.1 * rng.standard_normal((6, 6))
    b, C = rng.standard_normal(6), rng.standard_normal((2, 6))
    t = np.arange(0, 4, 0.01)
    u = np.sin(3 * t) + 0.3 * rng.standard_normal(t.size)
    Ad, B0, B1 = k.foh(A, b, 0.01)
    want = ct.forced_response(ct.ss(A, b[:, None], C, 0), t, u).outputs
    got = k.propagate(k.DenseStep(Ad), B0, B1, C, u)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.abs(want).max())


def test_foh_companion_is_foh_of_each_mode():
    a, c = modes(7, 4)
    beta = np.random.default_rng(4).standard_normal((7, 2))
    Phi, G0, G1 = k.foh_companion(a, c, beta, 0.02)
    for i in range(7):
        Ad, B0, B1 = k.foh(companion(a[i], c[i]), beta[i], 0.02)
        np.testing.assert_allclose(Phi[i], Ad, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(G0[i], B0, rtol=1e-11, atol=1e-16)
        np.testing.assert_allclose(G1[i], B1, rtol=1e-11, atol=1e-16)


@pytest.mark.parametrize("n_out", [1, 40])   # the Markov route and the states' route
def test_propagate_is_the_recursion(n_out):
    a, c = modes(5, 5)
    rng = np.random.default_rng(5)
    beta = rng.standard_normal((5, 2))
    Phi, G0, G1 = k.foh_companion(a, c, beta, 0.01)
    B0, B1 = G0.T.reshape(-1), G1.T.reshape(-1)
    C = rng.standard_normal((n_out, 10))
    u = rng.standard_normal(257)
    Ad = np.zeros((10, 10))          # the same blocks as one dense matrix
    for i in range(5):
        Ad[np.ix_([i, 5 + i], [i, 5 + i])] = Phi[i]
    x, want = np.zeros(10), np.empty((n_out, u.size))
    for j in range(u.size):
        want[:, j] = C @ x
        if j + 1 < u.size:
            x = Ad @ x + B0 * u[j] + B1 * u[j + 1]
    for step in (k.CompanionStep(Phi), k.DenseStep(Ad)):
        got = k.propagate(step, B0, B1, C, u)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())


def test_step_powers():
    a, c = modes(4, 6)
    Phi, _, _ = k.foh_companion(a, c, np.ones((4, 2)), 0.05)
    p = k.CompanionStep(Phi).power(13)
    for i in range(4):
        np.testing.assert_allclose(p.Phi[i], np.linalg.matrix_power(Phi[i], 13),
                                   rtol=1e-12, atol=1e-15)
    X = np.random.default_rng(6).standard_normal((3, 8))
    step = k.CompanionStep(Phi)
    Ad = np.zeros((8, 8))
    for i in range(4):
        Ad[np.ix_([i, 4 + i], [i, 4 + i])] = Phi[i]
    np.testing.assert_allclose(step.apply(X), X @ Ad.T, rtol=1e-13)
    np.testing.assert_allclose(step.rapply(X), X @ Ad, rtol=1e-13)
    np.testing.assert_allclose(k.DenseStep(Ad).power(5).Ad, np.linalg.matrix_power(Ad, 5))


def test_companion_sylvester_equals_scipy():
    a, c = modes(6, 7)
    rng = np.random.default_rng(7)
    B = rng.standard_normal((4, 4)) - 5 * np.eye(4)
    R = rng.standard_normal((6, 2, 4))
    X = k.companion_sylvester(a, c, B, R)
    for i in range(6):
        want = sla.solve_sylvester(companion(a[i], c[i]), B, R[i])
        np.testing.assert_allclose(X[i], want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
    assert k.companion_sylvester(a[:0], c[:0], B, R[:0]).shape == (0, 2, 4)


@pytest.mark.parametrize("xi", [(0.01, 0.3), (1e-5, 1e-4)])   # separable / elementwise
def test_pair_quadratic_is_the_lyapunov_solution(xi):
    nd = 6
    a, c = modes(nd, 8, xi)
    rng = np.random.default_rng(8)
    beta = rng.standard_normal((nd, 2))
    Cq, Cv = rng.standard_normal((3, nd)), rng.standard_normal((3, nd))
    A = block_diagonal(a, c)
    b = np.concatenate([beta[:, 0], beta[:, 1]])
    X = sla.solve_continuous_lyapunov(A, -2.0 * np.outer(b, b))
    L = np.hstack([Cq, Cv])
    want = L @ X @ L.T
    got = k.pair_quadratic(a, c, beta, 2.0, Cq, Cv)
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-10 * np.abs(want).max())


def test_core_frequency():
    rng = np.random.default_rng(9)
    s = 1j * np.logspace(-1, 2, 30)
    A = rng.standard_normal((6, 6)) - 4 * np.eye(6)
    b = rng.standard_normal(6)
    want = np.stack([np.linalg.solve(x * np.eye(6) - A, b) for x in s])
    np.testing.assert_allclose(k.core_frequency(A, b, s), want, rtol=1e-10)
    # a defective A (a Jordan block): the batched-solve route
    J = np.array([[-1.0, 1.0], [0.0, -1.0]])
    want = np.stack([np.linalg.solve(x * np.eye(2) - J, [1.0, 1.0]) for x in s])
    np.testing.assert_allclose(k.core_frequency(J, np.ones(2), s), want, rtol=1e-10)
