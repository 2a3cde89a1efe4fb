"""Property tests (hypothesis) of the modal analysis, plants and designers.

Structures are random shear buildings and random symmetric positive definite
M, K with n = 2..30 DOFs, masses and stiffnesses spread over two orders of
magnitude and modal damping ratios in [0.005, 0.1]. The random matrices come
from a numpy generator seeded by hypothesis, so failures shrink to a seed.
Properties that compare mode shapes use basis-independent forms, so nearly
repeated frequencies cannot make them fail spuriously.
"""

import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import modalctl as mc
# internal: properties of the per-mode LQR kernels
from modalctl.design.modal_lqr import imsc_mode_gains, lqr_checked, mimsc_mode_gains, mode_system

SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
B1 = np.array([[0.0], [1.0]])


def _spread(rng, n, base):
    """n values base x 10^U(0, 2): two orders of magnitude."""
    return base * 10 ** rng.uniform(0.0, 2.0, n)


def _spd(rng, n, diag):
    """A random SPD matrix with the given diagonal scale (condition <= ~1e3)."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = (Q * 10 ** rng.uniform(0.0, 1.0, n)) @ Q.T
    d = np.sqrt(diag / np.diag(A))
    S = d[:, None] * A * d[None, :]
    return 0.5 * (S + S.T)


@st.composite
def structures(draw, kind=None, n_min=2, n_max=30):
    """(Structure, numpy generator) for a random shear building or random SPD M, K."""
    kind = kind or draw(st.sampled_from(["shear", "spd"]))
    n = draw(st.integers(n_min, n_max))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    xi = rng.uniform(0.005, 0.1, n)
    if kind == "shear":
        s = mc.shear_building(_spread(rng, n, 1e4), _spread(rng, n, 1e7),
                              damping=mc.modal_damping(xi))
    else:
        s = mc.Structure(_spd(rng, n, _spread(rng, n, 1e4)),
                         _spd(rng, n, _spread(rng, n, 1e7)), damping=mc.modal_damping(xi))
    return s, rng


def _with_D(s, D):
    return mc.Structure(s.M, s.K, damping=s.damping, D=D)


def _weights(rng, nR):
    return 10 ** rng.uniform(2, 6, nR), 10 ** rng.uniform(0, 5, nR), 10 ** rng.uniform(-3, 0)


def _poles_match(expected, poles, rtol):
    scale = np.abs(poles).max()
    for p in expected:
        assert np.min(np.abs(poles - p)) <= rtol * scale, f"pole {p} missing"


@pytest.fixture(autouse=True)
def _ignore_expected_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        yield


@SETTINGS
@given(structures())
def test_modes_are_M_orthogonal_eigenvectors(case):
    s, _ = case
    for norm in ("unit", "mass"):
        mm = mc.modal_analysis(s, normalization=norm)
        Mstar = mm.Phi.T @ s.M @ mm.Phi
        scale = mm.m_star.max()
        np.testing.assert_allclose(Mstar, np.diag(mm.m_star), atol=1e-10 * scale)
        # K = M Phi Omega^2 Phi^-1 for the complete model.
        Krec = s.M @ mm.Phi @ np.diag(mm.omega ** 2) @ np.linalg.inv(mm.Phi)
        np.testing.assert_allclose(Krec, s.K, atol=1e-9 * np.abs(s.K).max())
    np.testing.assert_allclose(mm.effective_mass.sum(), s.total_mass, rtol=1e-9)


@SETTINGS
@given(structures())
def test_plant_poles_are_modal_poles(case):
    s, _ = case
    mm = mc.modal_analysis(s)
    w, xi = mm.omega, mm.xi
    expected = np.concatenate([-xi * w + 1j * w * np.sqrt(1 - xi ** 2),
                               -xi * w - 1j * w * np.sqrt(1 - xi ** 2)])
    _poles_match(expected, ct.poles(mc.plant(s)), 1e-9)


@SETTINGS
@given(st.integers(2, 30), st.floats(1e3, 1e6), st.floats(1e6, 1e9))
def test_uniform_shear_building_closed_form(n, m, k):
    mm = mc.modal_analysis(mc.shear_building(m, k, n=n))
    j = np.arange(1, n + 1)
    exact = 4 * k / m * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1))) ** 2
    np.testing.assert_allclose(mm.omega ** 2, exact, rtol=1e-10)


@SETTINGS
@given(structures(), st.floats(-3.0, 3.0))
def test_common_scaling_keeps_frequencies(case, log_factor):
    s, _ = case
    f = 10 ** log_factor
    scaled = mc.Structure(f * s.M, f * s.K, damping=s.damping)
    np.testing.assert_allclose(mc.modal_analysis(scaled).omega, mc.modal_analysis(s).omega,
                               rtol=1e-9)


@SETTINGS
@given(st.floats(0.1, 300.0), st.floats(0.0, 0.1), st.floats(-2.0, 2.0),
       st.floats(-2.0, 2.0), st.floats(-4.0, 2.0))
def test_closed_forms_equal_control_lqr(w, xi, lq1, lq2, lr):
    """Weights with Q1 / (R w^4), Q2 / (R w^2) in [1e-2, 1e2].

    The Riccati gain is ill-conditioned outside that range: when the gain
    is a small correction to the plant (g1 / w^2 ~ Q1 / (2 R w^4)) or
    Q2 >> Q1, control.lqr's gains carry relative errors up to ~1e-6 at
    1e-4 even with a Riccati residual of 1e-14 (the residual is dominated
    by the large entries of P); the cancellation-free closed forms stay
    exact there.
    """
    R = 10 ** lr
    Q = np.diag([R * w ** 4 * 10 ** lq1, R * w ** 2 * 10 ** lq2])
    K, _ = lqr_checked(mode_system(w, xi), B1, Q, np.array([[R]]))
    np.testing.assert_allclose(imsc_mode_gains(w, xi, Q, R), K[0], rtol=1e-9,
                               atol=1e-12 * np.abs(K).max())
    # The same mode as MIMSC sees it, m* = 1e5 kg: input h = m* V, so
    # B = [0; 1/m*] and R1 / m* = R / m*^2 (R_j = R1 m_j*).
    ms = 1e5
    R1 = R / ms
    Km, _ = lqr_checked(mode_system(w, xi), np.array([[0.0], [1 / ms]]), Q,
                        np.array([[R1 / ms]]))
    sd = mimsc_mode_gains(ms, ms * w ** 2, 2 * xi * w * ms, Q[0, 0], Q[1, 1], R1)
    np.testing.assert_allclose(sd, Km[0], rtol=1e-9, atol=1e-12 * np.abs(Km).max())
    np.testing.assert_allclose(np.array(sd) / ms, K[0], rtol=1e-9,
                               atol=1e-12 * np.abs(K).max())


@SETTINGS
@given(structures(n_max=20), st.data())
def test_mimsc_invertible_D_has_no_spillover(case, data):
    s, rng = case
    n = s.n
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    D = Q * rng.uniform(0.5, 2.0, n)  # condition number <= 4
    nR = data.draw(st.integers(1, min(n, 4)))
    q1, q2, r1 = _weights(rng, nR)
    c = mc.mimsc(_with_D(s, D), nR, q1, q2, r1, strict=True)
    assert c.spillover_index < 1e-9


@SETTINGS
@given(structures(n_max=20), st.data())
def test_imsc_equals_mimsc_when_m_equals_R(case, data):
    s, rng = case
    nR = data.draw(st.integers(1, min(s.n, 4)))
    D = rng.normal(size=(s.n, nR))
    sd = _with_D(s, D)
    mm = mc.modal_analysis(sd)
    assume(np.linalg.cond(mm.Phi[:, :nR].T @ D) < 1e4)
    q1, q2, r1 = _weights(rng, nR)
    cm = mc.mimsc(mm, nR, q1, q2, r1)
    Q = np.stack([np.diag([a, b]) for a, b in zip(q1, q2)])
    ci = mc.imsc(mm, nR, Q=Q, R=r1 * mm.m_star[:nR])
    for a, b in ((ci.G1, cm.G1), (ci.G2, cm.G2)):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-8 * np.abs(b).max())


@SETTINGS
@given(structures(n_max=20), st.data())
def test_closed_loop_stable_with_designed_poles(case, data):
    s, rng = case
    n = s.n
    kind = data.draw(st.sampled_from(["IMSC", "MIMSC"]))
    m = data.draw(st.integers(1, n))
    floors = np.sort(rng.choice(n, size=m, replace=False))
    sd = _with_D(s, mc.floor_actuators(n, floors))
    mm = mc.modal_analysis(sd)
    modes = sorted(data.draw(st.lists(st.integers(0, n - 1), min_size=1,
                                      max_size=min(m, 3), unique=True)))
    Hc = mm.Phi[:, modes].T @ sd.D
    assume(np.linalg.svd(Hc, compute_uv=False)[-1] > 1e-3)
    q1, q2, r1 = _weights(rng, len(modes))
    if kind == "IMSC":
        w4 = mm.omega[modes] ** 4
        # One diagonal 2x2 weight per mode, Q1 / (R w^4) and Q2 / (R w^2) in [1e-2, 1e2]
        Q = np.stack([np.diag([a, b]) for a, b in zip(q1 / 1e4 * w4, q2 / 1e2 * w4 ** 0.5)])
        c = mc.imsc(mm, modes, Q=Q, R=1.0)
    else:
        c = mc.mimsc(mm, modes, q1, q2, r1)
    poles = ct.poles(mc.closed_loop(sd, c, method="direct"))
    assert np.all(poles.real < 0), "closed loop not asymptotically stable"
    _poles_match(c.closed_loop_poles, poles, 1e-8)


@SETTINGS
@given(structures(n_max=20), st.data())
def test_actuator_order_does_not_matter(case, data):
    s, rng = case
    n = s.n
    m = data.draw(st.integers(2, n))
    floors = rng.choice(n, size=m, replace=False)
    perm = rng.permutation(m)
    D = mc.floor_actuators(n, floors)
    a, b = _with_D(s, D), _with_D(s, D[:, perm])
    nR = data.draw(st.integers(1, min(m, 3)))
    assume(np.linalg.svd(mc.modal_analysis(a).Phi[:, :nR].T @ D,
                         compute_uv=False)[-1] > 1e-3)
    q1, q2, r1 = _weights(rng, nR)
    for design in (lambda x: mc.imsc(x, nR, Q=[1e2, 1.0], R=1e-3),
                   lambda x: mc.mimsc(x, nR, q1, q2, r1)):
        ca, cb = design(a), design(b)
        scale = np.abs(ca.G1).max()
        np.testing.assert_allclose(cb.G1, ca.G1[perm], rtol=1e-9, atol=1e-10 * scale)
        np.testing.assert_allclose(cb.G2, ca.G2[perm], rtol=1e-9,
                                   atol=1e-10 * np.abs(ca.G2).max())
        assert cb.spillover_index == pytest.approx(ca.spillover_index, rel=1e-7, abs=1e-12)
