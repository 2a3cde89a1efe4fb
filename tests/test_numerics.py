"""Numerical edge cases: ill-scaled models, zero damping, repeated frequencies,
large sparse models, a single DOF and R = n.

In every case a design must be correct: the paper's closed forms agree with
`control.lqr` (method="lqr"), the closed loop of the full structure has the
designed poles, and it is asymptotically stable (or, where an uncontrolled
mode is undamped, modalctl says it is not). Invariants over random models
(actuator order, common scaling of M and K, ...) are property tests in
tests/test_properties.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sps

import modalctl as mc
# internal: spillover's closed-loop matrices, checked for accuracy
from modalctl.analysis.spillover import modal_closed_loop_matrices

# Relative accuracy of closed-loop poles and of closed form against lqr.
POLE_RTOL = 1e-9
GAIN_RTOL = 1e-9


@pytest.fixture(autouse=True)
def _strict_warnings():
    """Any RuntimeWarning (a division by zero, an overflow) is a failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield


def natural_weights(mm, modes, a=1.0, b=1.0, R=1.0):
    """IMSC weights in each mode's own units: Q1 = a R w^4, Q2 = b R w^2.

    These double-ish the modal stiffness and add damping of the order of the
    frequency whatever the units, so designs on models whose frequencies
    span many decades stay in the well-conditioned range of the Riccati
    equation.
    """
    w = mm.omega[list(modes)]
    return np.stack([np.diag([a * R * x ** 4, b * R * x ** 2]) for x in w]), R


def mimsc_weights(mm, modes, a=1.0, b=1.0, R1=0.1):
    """MIMSC weights with Q1 m* / (R1 k*^2) = a and Q2 / (R1 m* w^2) = b."""
    idx = list(modes)
    ms, w = mm.m_star[idx], mm.omega[idx]
    return a * R1 * ms * w ** 4, b * R1 * ms * w ** 2, R1


def physical_poles(structure, controller) -> np.ndarray:
    A = np.asarray(mc.closed_loop(structure, controller, method="direct").A)
    return np.linalg.eigvals(A)


def assert_poles_designed(controller, poles, rtol=POLE_RTOL):
    """Every designed pole is a closed-loop pole (relative to its own size)."""
    for p in controller.closed_loop_poles:
        err = np.min(np.abs(poles - p)) / abs(p)
        assert err <= rtol, (f"designed pole {p:.10g} missing from the closed "
                             f"loop (nearest relative distance {err:.2g})")


def assert_same_design(cf, lq, rtol=GAIN_RTOL):
    """Closed form == lqr, compared as the closed-loop modal coefficients.

    A gain that is a tiny correction to the plant (g1 << w^2) is known only
    to round-off relative to w^2 from any Riccati solver, so g1 is compared
    through w^2 + g1 and g2 through 2 xi w + g2 (both are what the closed
    loop sees), as well as directly where it is not tiny.
    """
    mm, idx = cf.modal_model, list(cf.modes)
    w2, cw = mm.omega[idx] ** 2, mm.two_xi_omega[idx]
    np.testing.assert_allclose(w2 + lq.g1, w2 + cf.g1, rtol=rtol)
    np.testing.assert_allclose(cw + lq.g2, cw + cf.g2, rtol=rtol)
    big = cf.g1 > 1e-6 * w2
    np.testing.assert_allclose(lq.g1[big], cf.g1[big], rtol=1e-7)
    np.testing.assert_allclose(lq.P, cf.P, rtol=0, atol=1e-12 * np.abs(cf.P).max())
    if cf.s is not None:
        np.testing.assert_allclose(lq.s[big], cf.s[big], rtol=1e-7)
        np.testing.assert_allclose(lq.d, cf.d, rtol=1e-7)


def check_designs(structure, modes, *, a=1.0, b=1.0, stable=True):
    """IMSC and MIMSC both ways; return the closed-form designs."""
    mm = mc.modal_analysis(structure)
    idx = list(range(modes)) if isinstance(modes, int) else list(modes)
    out = []
    for kind in ("IMSC", "MIMSC"):
        if kind == "IMSC":
            design = lambda method: mc.imsc(mm, idx, *natural_weights(mm, idx, a, b),
                                            method=method)
        else:
            design = lambda method: mc.mimsc(mm, idx, *mimsc_weights(mm, idx, a, b),
                                             method=method)
        cf, lq = design("closed-form"), design("lqr")
        assert np.all(np.isfinite(cf.g1)) and np.all(np.isfinite(cf.g2))
        assert_same_design(cf, lq)
        poles = physical_poles(structure, cf)
        assert_poles_designed(cf, poles)
        if stable:
            scale = np.abs(poles).min()
            assert poles.real.max() < -1e-9 * scale, \
                f"{kind} closed loop not asymptotically stable: {poles.real.max():.3g}"
        out.append(cf)
    return out


# ---------------------------------------------------------------------------
# ill-scaled models: SI values from 1e-3 to 1e10

ILL_MASSES = [1e-3, 1e1, 1e3, 1e-1]          # kg
ILL_STIFFNESSES = [1e10, 1e2, 1e6, 1e4]      # N/m


def ill_scaled(actuators="floors"):
    return mc.shear_building(ILL_MASSES, ILL_STIFFNESSES, actuators=actuators,
                             damping=mc.modal_damping(0.02))


def test_ill_scaled_modes_are_accurate():
    s = ill_scaled()
    mm = mc.modal_analysis(s)
    assert mm.omega[-1] / mm.omega[0] > 1e6  # the frequencies span 7 decades
    M, K = np.asarray(s.M), np.asarray(s.K)
    for j in range(s.n):
        phi = mm.Phi[:, j]
        res = K @ phi - mm.omega[j] ** 2 * (M @ phi)
        backward = np.linalg.norm(res) / ((np.linalg.norm(K) + mm.omega[j] ** 2
                                           * np.linalg.norm(M)) * np.linalg.norm(phi))
        assert backward < 1e-14, f"mode {j}: backward error {backward:.2g}"
    Ms = mm.Phi.T @ M @ mm.Phi
    off = Ms - np.diag(np.diag(Ms))
    assert np.max(np.abs(off) / np.sqrt(np.outer(np.diag(Ms), np.diag(Ms)))) < 1e-10


@pytest.mark.parametrize("modes", [4, [0, 2], [3]])
def test_ill_scaled_designs(modes):
    check_designs(ill_scaled(), modes)


def test_ill_scaled_with_fewer_actuators():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        imsc, mimsc = check_designs(ill_scaled(actuators=[0, 2, 3]), [1, 3])
    # the controlled modes are still exactly as designed: L_c P = I
    for c in (imsc, mimsc):
        mm, idx = c.modal_model, list(c.modes)
        Lc = (mm.Phi[:, idx].T @ c.structure.D) / mm.m_star[idx][:, None]
        np.testing.assert_allclose(Lc @ c.P, np.eye(2), atol=1e-10)


def test_ill_scaled_shared_weights():
    """One Q for modes 0.3 rad/s to 3e6 rad/s: the closed form stays exact;
    control.lqr may not reach the Riccati accuracy, and must then say so."""
    s = ill_scaled()
    cf = mc.imsc(s, 4, [1.0, 1.0], 1.0)
    assert_poles_designed(cf, physical_poles(s, cf))
    # the closed form is cancellation-free where g1 << w^2: g1 ~ Q1 / (2 R w^2)
    w2 = cf.modal_model.omega[-1] ** 2
    assert cf.g1[-1] == pytest.approx(1.0 / (2.0 * w2), rel=1e-12)
    try:
        lq = mc.imsc(s, 4, [1.0, 1.0], 1.0, method="lqr")
    except mc.DesignError as err:
        assert "inaccurate Riccati solution" in str(err)
    else:
        assert_same_design(cf, lq)


# ---------------------------------------------------------------------------
# zero damping: the closed forms take their limits


def test_zero_damping_closed_forms_take_their_limit():
    b = mc.examples.six_story(damping=0.0)
    mm = mc.modal_analysis(b)
    assert np.all(mm.xi == 0.0)
    c = mc.mimsc(b, 6, 1e5, 1e5, 0.1)
    # c* = 0: d_j = sqrt(L_j m_j* / R1) with L_j = 2 R1 s_j + Q2
    expected_d = np.sqrt((2 * 0.1 * c.s + 1e5) * mm.m_star / 0.1)
    np.testing.assert_allclose(c.d, expected_d, rtol=1e-14)
    x = 1e5 * mm.m_star / 0.1  # s = sqrt(k*^2 + x) - k*, without cancellation
    expected_s = x / (np.sqrt(mm.k_star ** 2 + x) + mm.k_star)
    np.testing.assert_allclose(c.s, expected_s, rtol=1e-12)
    ci = mc.imsc(b, 6, [57.2, 1.0], 2.0)
    # xi = 0: g2 = sqrt(2 g1 + Q2 / R)
    np.testing.assert_allclose(ci.g2, np.sqrt(2 * ci.g1 + 1.0 / 2.0), rtol=1e-14)


def test_zero_damping_all_modes_controlled():
    check_designs(mc.examples.six_story(damping=0.0), 6)


def test_zero_damping_some_modes_controlled_says_not_stable():
    b = mc.examples.six_story(damping=0.0)
    mm = mc.modal_analysis(b)
    for design in (lambda: mc.imsc(mm, 2, *natural_weights(mm, [0, 1])),
                   lambda: mc.mimsc(mm, 2, *mimsc_weights(mm, [0, 1]))):
        with pytest.warns(mc.StabilityWarning, match="uncontrolled mode 2"):
            c = design()
        poles = physical_poles(b, c)
        assert_poles_designed(c, poles)
        # the uncontrolled modes keep their undamped poles: marginal, as said
        assert np.max(poles.real) == pytest.approx(0.0, abs=1e-9 * np.abs(poles).max())


def test_undamped_controlled_mode_without_weight_is_refused():
    b = mc.examples.six_story(damping=0.0)
    for method in ("closed-form", "lqr"):
        with pytest.raises(mc.DesignError, match="marginally stable"):
            mc.imsc(b, 6, [0.0, 0.0], 1.0, method=method)


def test_small_damping_tends_to_zero_damping():
    b0 = mc.examples.six_story(damping=0.0)
    b1 = mc.examples.six_story(damping=1e-12)
    c0, c1 = mc.mimsc(b0, 6, 1e5, 1e5, 0.1), mc.mimsc(b1, 6, 1e5, 1e5, 0.1)
    np.testing.assert_allclose(c1.d, c0.d, rtol=1e-9)


# ---------------------------------------------------------------------------
# repeated and closely spaced frequencies


def twin_tower(split=0.0):
    """Two identical 3-DOF shear towers (x and y): every frequency twice.

    With `split` > 0 the second tower is stiffer by that relative amount.
    """
    Kx = 1e8 * np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    K = np.block([[Kx, np.zeros((3, 3))], [np.zeros((3, 3)), (1 + split) * Kx]])
    return mc.Structure(1e5 * np.eye(6), K, damping=mc.modal_damping(0.02))


@pytest.mark.parametrize("modes", [1, 2, 6, [1, 3]])
def test_exactly_repeated_frequencies(modes):
    s = twin_tower()
    with pytest.warns(mc.RepeatedFrequencyWarning):
        mm = mc.modal_analysis(s)
    assert mm.omega[0] == pytest.approx(mm.omega[1], rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        check_designs(s, modes)


@pytest.mark.parametrize("split", [1e-9, 1e-6, 1e-3])
def test_closely_spaced_frequencies(split):
    s = twin_tower(split)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.RepeatedFrequencyWarning)
        mm = mc.modal_analysis(s)
        assert 0 < mm.omega[1] / mm.omega[0] - 1 < 2 * split
        imsc, mimsc = check_designs(s, 2)
    # D = I with uniform mass: both designs are free of spillover
    assert imsc.spillover_index < 1e-12 and mimsc.spillover_index < 1e-12


# ---------------------------------------------------------------------------
# a large sparse model, few modes


def test_large_sparse_shear_building():
    n = 5000
    floors = np.linspace(n // 10, n - 1, 10).astype(int)
    s = mc.shear_building(1e5, 1e8, n=n, damping=mc.modal_damping(0.02),
                          actuators=floors)
    assert s.is_sparse and sps.issparse(s.K)
    mm = mc.modal_analysis(s, 8)
    # a uniform chain: omega_j = 2 sqrt(k/m) sin((2j+1) pi / (2 (2n+1)))
    j = np.arange(8)
    exact = 2 * np.sqrt(1e8 / 1e5) * np.sin((2 * j + 1) * np.pi / (2 * (2 * n + 1)))
    np.testing.assert_allclose(mm.omega, exact, rtol=1e-9)
    modes = [0, 1, 2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        for kind in ("IMSC", "MIMSC"):
            if kind == "IMSC":
                design = lambda method: mc.imsc(mm, modes, *natural_weights(mm, modes),
                                                method=method)
            else:
                design = lambda method: mc.mimsc(mm, modes, *mimsc_weights(mm, modes),
                                                 method=method)
            cf, lq = design("closed-form"), design("lqr")
            assert_same_design(cf, lq)
            Lc = (mm.Phi[:, modes].T @ s.D) / mm.m_star[modes][:, None]
            np.testing.assert_allclose(Lc @ cf.P, np.eye(3), atol=1e-9)
            # the closed loop over the 8 computed modes: block triangular for
            # classical damping, so the designed poles and the open-loop poles
            # of modes 3..7
            A, _ = modal_closed_loop_matrices(mm, cf)
            poles = np.linalg.eigvals(A)
            assert_poles_designed(cf, poles, rtol=1e-8)
            assert poles.real.max() < 0
    # designing from the Structure computes only the modes needed, and the
    # same gains
    c = mc.imsc(s, modes, *natural_weights(mm, modes))
    assert c.modal_model.n_modes == 3
    np.testing.assert_allclose(c.g1, mc.imsc(mm, modes, *natural_weights(mm, modes)).g1,
                               rtol=1e-9)


# ---------------------------------------------------------------------------
# a single DOF, and R = n


@pytest.mark.parametrize("xi", [0.0, 0.05])
def test_single_dof(xi):
    s = mc.Structure(2.0e3, 5.0e6, damping=mc.modal_damping(xi))
    assert (s.n, s.m) == (1, 1)
    imsc, mimsc = check_designs(s, 1)
    # one mode, one actuator at the only DOF: no spillover possible
    assert imsc.spillover_index == 0.0 and mimsc.spillover_index == 0.0
    w = np.sqrt(5.0e6 / 2.0e3)
    # Q1 = R w^4: g1 = (sqrt(2) - 1) w^2, so omega_cl = 2^(1/4) omega
    assert imsc.closed_loop_omega[0] == pytest.approx(2 ** 0.25 * w, rel=1e-12)


def test_all_modes_controlled(six):
    b = six
    imsc, mimsc = check_designs(b, 6)
    for c in (imsc, mimsc):
        poles = physical_poles(b, c)
        # R = n: the closed loop has exactly the 2n designed poles
        assert poles.size == c.closed_loop_poles.size == 12
        assert_poles_designed(c, poles)


def test_all_modes_controlled_paper_weights(six):
    """Example 2's weights on all six modes: closed form == lqr and stable."""
    b = six
    cf = mc.mimsc(b, 6, 1e5, 1e5, 0.1)
    lq = mc.mimsc(b, 6, 1e5, 1e5, 0.1, method="lqr")
    assert_same_design(cf, lq)
    poles = physical_poles(b, cf)
    assert_poles_designed(cf, poles)
    assert poles.real.max() < 0
    assert cf.s[0] == pytest.approx(8730.37, rel=1e-6), \
        f"s1 = {cf.s[0]:.6g}, lead's value 8730.37 (paper 8.725e3)"
