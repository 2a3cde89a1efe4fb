"""Tests of modalctl.spillover with an estimator (output feedback).

Independent references: the dense loop of ``closed_loop(..., method="direct")``
(its poles, and its stationary covariance from `control.lyap` and its H2
norm), the modal analysis for the sensor rows, and the Kalman filter's own
observation spillover.
"""

import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

import modalctl as mc

S0 = 0.0159          # m^2/s^3
NOISE = 1e-6         # (m/s^2)^2 s, accelerometer noise PSD

pytestmark = pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning")

# The 10-story building of the IMSC instability example (docs/output-feedback.md,
# notebooks/05_output_feedback.ipynb): 300 t floors, a 900 t plant floor (floor
# 4) and a 750 t roof, uniform stories, 2 % modal damping, a force at every floor.
MASSES = 3e5 * np.array([1, 1, 1, 1, 3, 1, 1, 1, 1, 2.5])
CHANNELS = ["a[2]", "a[5]", "a[9]"]


def match_poles(expected, actual, rtol=1e-8):
    """Assert the two pole sets are equal (one-to-one), to `rtol` scaled by
    |pole| and, for near-repeated poles, by the inverse relative separation
    (an eigenvalue within delta of another moves by ~eps / delta)."""
    expected, actual = np.asarray(expected), np.asarray(actual)
    assert expected.shape == actual.shape
    cost = np.abs(expected[:, None] - actual[None, :])
    rows, cols = linear_sum_assignment(cost)
    scale = max(1.0, float(np.abs(expected).max()))
    for i, j in zip(rows, cols):
        others = np.delete(expected, i)
        gap = np.min(np.abs(others - expected[i])) / scale if others.size else 1.0
        tol = rtol * scale * max(1.0, 1e-4 / max(gap, 1e-12))
        assert cost[i, j] <= tol, (expected[i], actual[j], cost[i, j], tol)


@pytest.fixture(scope="module")
def ten_story():
    return mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))


def designs(b, Q1):
    """IMSC and MIMSC of modes 0, 1 with the same weights: MIMSC's R = R1 M^-1
    with R1 = 1 is the modal-force weight R_j = R1 m*_j for IMSC, so both have
    the same modal gains and designed poles and differ only in the allocation."""
    cm = mc.mimsc(b, 2, Q1, Q1 * 1e-2, 1.0)
    ci = mc.imsc(b, 2, [[Q1, 0], [0, Q1 * 1e-2]], cm.modal_model.m_star[:2])
    return ci, cm


def kalman(c, b):
    return mc.kalman_filter(c, mc.sensors(b, CHANNELS, NOISE), S0=S0, process_noise=1e-3)


@pytest.fixture(scope="module")
def high(ten_story):
    """Weights high enough for IMSC to go unstable: (controllers, filters, reports)."""
    ci, cm = designs(ten_story, 1e8)
    ki, km = kalman(ci, ten_story), kalman(cm, ten_story)
    return dict(imsc=ci, mimsc=cm, kf_imsc=ki, kf_mimsc=km,
                rep_imsc=mc.spillover(ten_story, ci, S0, estimator=ki),
                rep_mimsc=mc.spillover(ten_story, cm, S0, estimator=km))


def dense_loop(b, c, est):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.StabilityWarning)
        return mc.closed_loop(b, c, estimator=est, method="direct")


# ----------------------------------------------------------------------
# the IMSC instability example
# ----------------------------------------------------------------------

def test_same_weights_give_the_same_modal_design_and_filter(high):
    ci, cm = high["imsc"], high["mimsc"]
    np.testing.assert_allclose(ci.g1, cm.g1, rtol=1e-10)
    np.testing.assert_allclose(ci.g2, cm.g2, rtol=1e-10)
    np.testing.assert_allclose(high["kf_imsc"].L, high["kf_mimsc"].L, rtol=1e-10)
    # the allocations differ: IMSC spills over, MIMSC does not
    assert high["rep_imsc"].relative_G1 > 0.1
    assert high["rep_mimsc"].relative_G1 < 1e-12


def test_imsc_goes_unstable_and_the_verdict_names_the_mode(ten_story, high):
    rep = high["rep_imsc"]
    assert rep.stable is False
    assert rep.worst_pole.real > 0.5
    assert rep.worst_mode == 7            # a high uncontrolled mode
    assert rep.verdict == "unstable: pole 1.236 + 57.39j of mode 7"   # as in the docs
    assert np.all(np.isinf(rep.of_var_q["total"]))
    # the dense loop agrees and its constructor warns
    with pytest.warns(mc.StabilityWarning, match="not asymptotically stable"):
        cl = mc.closed_loop(ten_story, high["imsc"], estimator=high["kf_imsc"],
                            method="direct")
    pole = cl.unstable_pole()
    assert pole is not None and abs(pole - rep.worst_pole) < 1e-6 * abs(pole)
    # Balas: control spillover alone (full state, exact modal filter) cannot do it
    full_state = mc.closed_loop(ten_story, high["imsc"], method="direct")
    assert full_state.unstable_pole() is None


def test_mimsc_stays_stable_and_block_triangular(ten_story, high):
    rep, c, kf = high["rep_mimsc"], high["mimsc"], high["kf_mimsc"]
    assert rep.stable is True and rep.verdict.startswith("stable")
    mm = c.modal_model
    unc = [j for j in range(10) if j not in c.modes]
    open_loop = np.concatenate([np.roots([1.0, mm.two_xi_omega[j], mm.omega[j] ** 2])
                                for j in unc])
    union = np.concatenate([c.closed_loop_poles, kf.error_poles, open_loop])
    match_poles(union, ct.poles(dense_loop(ten_story, c, kf)))
    match_poles(union, rep.poles)
    # every pole is labelled with its own block, wholly
    for p in kf.error_poles:
        assert rep.pole_modes[int(np.argmin(np.abs(rep.poles - p)))] == "estimator"
    for j in unc:
        for p in np.roots([1.0, mm.two_xi_omega[j], mm.omega[j] ** 2]):
            k = int(np.argmin(np.abs(rep.poles - p)))
            assert rep.pole_modes[k] == j and rep.pole_shares[k, j] > 1 - 1e-6
    assert rep.pole_modes.count("estimator") == kf.n_states
    assert sorted(j for j in rep.pole_modes if j != "estimator") == \
        sorted(2 * list(range(10)))


def test_mimsc_with_a_modal_filter_keeps_designed_and_open_loop_poles(ten_story, high):
    """The theorem's static case: u = -K F y with F C_c = I."""
    c = high["mimsc"]
    mf = mc.modal_filter(c, mc.sensors(ten_story, ["z[4]", "z[9]", "v[4]", "v[9]"], 1e-10))
    mm = c.modal_model
    open_loop = np.concatenate([np.roots([1.0, mm.two_xi_omega[j], mm.omega[j] ** 2])
                                for j in range(2, 10)])
    union = np.concatenate([c.closed_loop_poles, open_loop])
    match_poles(union, ct.poles(dense_loop(ten_story, c, mf)))
    match_poles(union, mc.spillover(ten_story, c, S0, estimator=mf).poles)


def test_lower_weights_keep_both_stable(ten_story):
    ci, cm = designs(ten_story, 1e6)
    for c in (ci, cm):
        rep = mc.spillover(ten_story, c, S0, estimator=kalman(c, ten_story))
        assert rep.stable is True


# ----------------------------------------------------------------------
# the report against independent references
# ----------------------------------------------------------------------

def test_estimator_none_leaves_the_report_unchanged(ten_story, high):
    c = high["imsc"]
    plain, full = mc.spillover(ten_story, c, S0), high["rep_imsc"]
    for name in ("HrG1", "HrG2", "lam", "relative_G1", "spillover_index"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(full, name))
    for key in ("with", "without", "control_only"):
        np.testing.assert_array_equal(plain.var_q[key], full.var_q[key])
        np.testing.assert_array_equal(plain.var_ddq[key], full.var_ddq[key])
    assert plain.estimator_kind is None and plain.stable is None
    assert plain.verdict is None and plain.pole_rows() == []
    assert "Output feedback" not in repr(plain)
    assert repr(full).startswith(repr(plain))


@pytest.mark.parametrize("kind", ["imsc", "mimsc"])
def test_poles_equal_the_dense_loop(ten_story, high, kind):
    c, kf = high[kind], high[f"kf_{kind}"]
    match_poles(ct.poles(dense_loop(ten_story, c, kf)), high[f"rep_{kind}"].poles)


def test_variances_with_noise_equal_the_dense_covariance():
    """Stable case: q, q' from the dense loop's Lyapunov solution (q = M*^-1
    Phi^T M z), u from its H2 norm, the ag and noise parts separately."""
    b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
    ci, _ = designs(b, 1e6)
    S = mc.sensors(b, ["a[2]", "z[5]", "v[9]"], [NOISE, 1e-9, 1e-8])
    kf = mc.kalman_filter(ci, S, S0=S0, process_noise=1e-3)
    rep = mc.spillover(b, ci, S0, estimator=kf)
    cl = dense_loop(b, ci, kf)
    mm = ci.modal_model
    Tq = (mm.Phi.T @ b.M) / mm.m_star[:, None]
    A, B = np.asarray(cl.A), np.asarray(cl.B)
    n = b.n
    for key, cols, psd in (("ag", [0], [S0]), ("noise", [1, 2, 3], S.noise)):
        Bk = B[:, cols] * np.sqrt(2 * np.pi * np.asarray(psd))
        X = ct.lyap(A, Bk @ Bk.T)
        for mine, block in ((rep.of_var_q[key], X[:n, :n]),
                            (rep.of_var_dq[key], X[n:2 * n, n:2 * n])):
            ref = np.diag(Tq @ block @ Tq.T)
            np.testing.assert_allclose(mine, ref, rtol=1e-7, atol=1e-10 * ref.max())
        inputs = ["ag"] if key == "ag" else S.noise_labels
        for j in (0, 4, 9):
            h2 = [cl.select(f"u[{j}]", name).h2_norm() for name in inputs]
            ref = sum(2 * np.pi * s * h * h for s, h in zip(psd, h2))
            assert rep.of_var_u[key][j] == pytest.approx(ref, rel=1e-6)
    total = rep.of_var_q["ag"] + rep.of_var_q["noise"]
    np.testing.assert_array_equal(rep.of_var_q["total"], total)
    assert np.all(rep.of_var_q["noise"][:2] > 0)


def test_observation_spillover_against_the_modal_model(ten_story, high):
    c, kf, rep = high["imsc"], high["kf_imsc"], high["rep_imsc"]
    mm = mc.modal_analysis(ten_story)
    unc = list(rep.unestimated)
    assert unc == list(range(2, 10)) and rep.estimated == (0, 1)
    rows = [2, 5, 9]
    # an accelerometer reads -phi omega^2 q - phi 2 xi omega q' of each mode
    Phi = np.asarray(c.modal_model.Phi)
    expected = np.hstack([-Phi[rows][:, unc] * mm.omega[unc] ** 2,
                          -Phi[rows][:, unc] * mm.two_xi_omega[unc]])
    np.testing.assert_allclose(rep.sensor_spillover, expected, rtol=1e-10,
                               atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(rep.estimate_spillover, kf.observation_spillover,
                               rtol=1e-10, atol=1e-12 * np.abs(rep.estimate_spillover).max())
    # the u -> acceleration feed-through of the uncontrolled modes: Phi_u H_u P / m*
    W = (Phi[:, unc].T @ np.asarray(c.P)) / c.modal_model.m_star[unc][:, None]
    np.testing.assert_allclose(rep.feedthrough_spillover, Phi[rows][:, unc] @ W,
                               rtol=1e-10)
    assert np.abs(rep.feedthrough_spillover).max() > 1e-3
    np.testing.assert_allclose(rep.estimate_feedthrough, kf.L @ rep.feedthrough_spillover)
    # MIMSC puts no force into the uncontrolled modes: no feed-through either
    m_rep = high["rep_mimsc"]
    assert np.abs(m_rep.feedthrough_spillover).max() < 1e-12 * np.abs(
        rep.feedthrough_spillover).max()
    assert rep.relative_observation == pytest.approx(m_rep.relative_observation)
    assert rep.relative_observation > 1


def test_modal_filter_loop(ten_story):
    ci, _ = designs(ten_story, 1e6)
    channels = ["z[4]", "z[9]", "v[4]", "v[9]"]
    for noise in (0.0, 1e-10):
        mf = mc.modal_filter(ci, mc.sensors(ten_story, channels, noise))
        rep = mc.spillover(ten_story, ci, S0, estimator=mf)
        assert rep.estimator_kind == "modal filter" and "estimator" not in rep.pole_modes
        assert rep.poles.size == 20
        match_poles(ct.poles(dense_loop(ten_story, ci, mf)), rep.poles)
        np.testing.assert_allclose(rep.estimate_spillover, mf.observation_spillover,
                                   atol=1e-12)
        if rep.stable:
            # the forces carry the white sensor noise through the static filter
            assert np.all(np.isinf(rep.of_var_u["noise"])) == (noise > 0)
            assert np.all(np.isfinite(rep.of_var_q["total"]))


def test_perturbed_non_classical_structure_poles_equal_the_dense_loop():
    """A design on the nominal model run on a structure with a damper at floor 3
    (non-classical damping, the accelerometers read its force) and 5 % stiffer
    stories."""
    nominal = mc.shear_building(MASSES[:6], 3.4e8, damping=mc.modal_damping(0.02))
    C = np.asarray(nominal.C).copy()
    C[3, 3] += 2e6
    C[2, 2] += 2e6
    C[2, 3] -= 2e6
    C[3, 2] -= 2e6
    true = mc.Structure(nominal.M, 1.05 * np.asarray(nominal.K), C=C)
    c = mc.imsc(nominal, 2, [[1e6, 0], [0, 1e4]], 3e5)
    kf = mc.kalman_filter(c, mc.sensors(nominal, ["a[1]", "a[5]"], NOISE), S0=S0,
                          process_noise=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.DampingCouplingWarning)
        rep = mc.spillover(true, c, S0, estimator=kf)
    match_poles(ct.poles(dense_loop(true, c, kf)), rep.poles)


def test_extra_modes_are_estimated_and_labelled(ten_story):
    ci, _ = designs(ten_story, 1e6)
    kf = mc.kalman_filter(ci, mc.sensors(ten_story, CHANNELS, NOISE), S0=S0,
                          process_noise=1e-3, extra_modes=[2])
    rep = mc.spillover(ten_story, ci, S0, estimator=kf)
    assert rep.estimated == (0, 1, 2) and 2 not in rep.unestimated
    assert rep.estimate_spillover.shape == (6, 14)
    assert rep.pole_modes.count("estimator") == 6
    match_poles(ct.poles(dense_loop(ten_story, ci, kf)), rep.poles)
    kf3 = mc.kalman_filter(ci, mc.sensors(ten_story, CHANNELS, NOISE), S0=S0,
                           process_noise=1e-3, extra_modes=[3])
    with pytest.raises(ValueError, match=r"the estimator models mode 3, but the report "
                                         r"covers modes 0\.\.2: give n_modes > 3"):
        mc.spillover(ten_story, ci, S0, estimator=kf3, n_modes=3)


def test_pole_shares_and_rows(high):
    rep = high["rep_imsc"]
    np.testing.assert_allclose(rep.pole_shares.sum(axis=1), 1.0)
    np.testing.assert_allclose(rep.pole_energy.sum(axis=1), 1.0)
    assert rep.pole_shares.shape == (24, 11)
    rows = rep.pole_rows()
    assert len(rows) == 12 and all(r["pole"].imag >= 0 for r in rows)
    assert rows[0]["mode"] == 7 and rows[0]["pole"] == rep.worst_pole
    assert all(0.5 < r["share"] <= 1.0 + 1e-12 for r in rows)
    text, page = repr(rep), rep._repr_html_()
    assert "Output feedback, Kalman filter of modes [0, 1]" in text
    assert "unstable: pole" in text and "estimator" in text
    assert "<b>unstable: pole" in page and page.count("<table>") == 2
    assert not rep.poles.flags.writeable and not rep.of_var_q["total"].flags.writeable


def test_bad_estimators(ten_story, high):
    with pytest.raises(TypeError, match="estimator must be a KalmanFilter or ModalFilter"):
        mc.spillover(ten_story, high["imsc"], S0, estimator="kalman")
    with pytest.raises(ValueError, match="the estimator was built for another controller"):
        mc.spillover(ten_story, high["imsc"], S0, estimator=kalman(
            mc.imsc(ten_story, 3, [[1e6, 0], [0, 1e4]], 3e5), ten_story))


# ----------------------------------------------------------------------
# the block-triangular theorem (docs/output-feedback.md)
# ----------------------------------------------------------------------

@st.composite
def mimsc_output_feedback(draw):
    """A random shear building (n = 3..8, D = I, classical modal damping), an
    MIMSC design of random modes and weights, random accelerometers and
    displacement sensors and the Kalman filter of the controlled modes."""
    n = draw(st.integers(3, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    s = mc.shear_building(1e4 * 10 ** rng.uniform(0, 2, n), 1e7 * 10 ** rng.uniform(0, 2, n),
                          damping=mc.modal_damping(rng.uniform(0.005, 0.1, n)))
    R = draw(st.integers(1, n - 1))
    modes = sorted(rng.choice(n, size=R, replace=False).tolist())
    c = mc.mimsc(s, modes, 10 ** rng.uniform(2, 8, R), 10 ** rng.uniform(0, 5, R),
                 10 ** rng.uniform(-3, 0))
    p = draw(st.integers(1, n))
    floors = rng.choice(n, size=p, replace=False)
    kinds = rng.choice(["a", "z"], size=p)
    noise = np.where(kinds == "a", 10 ** rng.uniform(-8, -4, p), 10 ** rng.uniform(-12, -8, p))
    S = mc.sensors(s, [f"{g}[{i}]" for g, i in zip(kinds, floors)], noise)
    try:
        kf = mc.kalman_filter(c, S, S0=S0, process_noise=10 ** rng.uniform(-5, -1))
    except ValueError:      # a sensor layout that cannot see a controlled mode
        assume(False)
    return s, c, kf


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mimsc_output_feedback())
def test_mimsc_output_feedback_loop_is_block_triangular(case):
    s, c, kf = case
    mm = c.modal_model
    unc = [j for j in range(s.n) if j not in c.modes]
    # first: MIMSC with D = I puts no force into the uncontrolled modes
    H = mm.Phi.T @ np.asarray(s.D)
    for G in (c.G1, c.G2):
        assert np.linalg.norm(H[unc] @ G) <= 1e-12 * np.linalg.norm(H[list(c.modes)] @ G)
    open_loop = np.concatenate([np.roots([1.0, mm.two_xi_omega[j], mm.omega[j] ** 2])
                                for j in unc])
    union = np.concatenate([c.closed_loop_poles, kf.error_poles, open_loop])
    match_poles(union, ct.poles(dense_loop(s, c, kf)))
