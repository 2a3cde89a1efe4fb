"""Tests of modalctl.spillover: control spillover into the uncontrolled modes."""

import warnings

import numpy as np
import pytest

import modalctl as mc
from modalctl import DesignError, SpilloverWarning, examples

S0 = 0.0159  # m^2/s^3, the paper's Example 1

# Most layouts here spill over on purpose; pytest.warns still sees the warnings.
pytestmark = pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning")



@pytest.fixture(scope="module")
def nonuniform():
    """The six-story building with floor masses 3.0e5 ... 4.0e5 kg."""
    return mc.shear_building(np.linspace(3e5, 4e5, 6), 3.405e8,
                             damping=mc.modal_damping(examples.SIX_STORY_DAMPING))


@pytest.fixture(scope="module")
def report_mimsc(six, example2):
    return mc.spillover(six, example2, S0)


@pytest.fixture(scope="module")
def report_ex1(six):
    return mc.spillover(six, mc.imsc(six, 1, Q=[[57.2, 0], [0, 1]], R=2.0), S0)


@pytest.fixture(scope="module")
def report_nonuniform(nonuniform):
    return mc.spillover(nonuniform, mc.imsc(nonuniform, 1, Q=[[57.2, 0], [0, 1]], R=2.0), S0)


class TestNoSpillover:
    def test_mimsc_identity_D(self, report_mimsc):
        r = report_mimsc
        assert r.kind == "MIMSC" and r.controlled == (0,) and r.uncontrolled == (1, 2, 3, 4, 5)
        scale1, scale2 = np.abs(r.HcG1).max(), np.abs(r.HcG2).max()
        assert np.abs(r.HrG1).max() < 1e-12 * scale1
        assert np.abs(r.HrG2).max() < 1e-12 * scale2
        assert r.relative_G1 < 1e-12 and r.relative_G2 < 1e-12
        np.testing.assert_allclose(r.HcG1, [[8730.365]], rtol=1e-6)  # s1
        for key in ("q", "dq", "ddq"):
            np.testing.assert_allclose(r.change_pct[key], 0.0, atol=1e-8)

    def test_imsc_example_1(self, report_ex1):
        """IMSC (valid pseudo-inverse, D = I, uniform masses) has no spillover at all.

        The minimum-norm allocation is then P = M phi_1, and
        L_r P = M_r*^-1 Phi_r^T M phi_1 = 0 by orthogonality: the control force
        does not reach modes 2-6. The paper's Example 1 reports the mode-2
        variances rising by 17.84 % (q), 11.86 % (q') and 4.22 % (q''): they
        rest on Eq. (7), (L_c^T L_c)^-1 L_c^T, which does not exist for m > R
        (L_c^T L_c is singular), and on lambda_i of Eq. (26a) with the
        singular (phi_1 phi_1^T)^-1. Read as (phi_1^T phi_1)^-1, lambda_i =
        phi_i^T phi_1 = 0. The printed 'without control' variance
        2.8227e-6 is not the base-excitation value (8.07e-5) either.
        """
        r = report_ex1
        np.testing.assert_allclose(r.lam, 0.0, atol=1e-14)
        assert r.relative_G1 < 1e-12 and r.spillover_index < 1e-12
        for key, paper in (("q", 17.84), ("dq", 11.86), ("ddq", 4.22)):
            got = r.change_pct[key][0]
            assert abs(got) < 1e-8, f"mode-2 {key} variance change {got:.3g} %, paper {paper} %"
        assert r.var_q["without"][0] == pytest.approx(8.0722e-5, rel=1e-4), \
            f"var q2 {r.var_q['without'][0]:.5g}, paper 2.8227e-6"

    def test_uncontrolled_variance_closed_form(self, report_ex1, six):
        """An uncontrolled mode under white a_g: sigma_q^2 = pi S0 Gamma^2 / (2 xi w^3)."""
        mm = mc.modal_analysis(six)
        i = np.array(report_ex1.uncontrolled)
        g2, xi, w = mm.participation[i] ** 2, mm.xi[i], mm.omega[i]
        np.testing.assert_allclose(report_ex1.var_q["without"],
                                   np.pi * S0 * g2 / (2 * xi * w ** 3), rtol=1e-10)
        np.testing.assert_allclose(report_ex1.var_dq["without"],
                                   np.pi * S0 * g2 / (2 * xi * w), rtol=1e-10)


class TestSpillover:
    def test_nonuniform_masses(self, report_nonuniform):
        r = report_nonuniform
        assert r.spillover_index > 1e-2 and r.relative_G1 > 1e-2
        assert np.abs(r.lam).max() > 1e-2
        assert np.abs(r.change_pct["q"]).max() > 1e-2
        np.testing.assert_allclose(r.relative_G1, r.relative_G2, rtol=1e-12)

    def test_fewer_actuators(self):
        b = examples.six_story(actuators=[0, 2, 5])
        r = mc.spillover(b, mc.imsc(b, 2, Q=[[57.2, 0], [0, 1]], R=2.0), S0)
        assert r.relative_G1 > 0.5
        assert r.change_pct["q"][-1] > 10.0  # mode 6 displacement variance +25 %
        assert r.lam.shape == (4, 2)
        assert len(r.rows()) == 4 and r.rows()[0]["mode"] == 2  # zero-based

    def test_lambda_definition(self, report_nonuniform, nonuniform):
        """Lambda = L_r P: V_r = Lambda V_c (Eq. 11)."""
        c = mc.imsc(nonuniform, 1, Q=[[57.2, 0], [0, 1]], R=2.0)
        mm = c.modal_model
        Lr = mm.Phi[:, 1:].T @ nonuniform.D / mm.m_star[1:, None]
        np.testing.assert_allclose(report_nonuniform.lam, Lr @ c.P, rtol=1e-12)
        np.testing.assert_allclose(report_nonuniform.HrG1,
                                   mm.Phi[:, 1:].T @ nonuniform.D @ c.G1, rtol=1e-12)

    @pytest.mark.parametrize("fixture", ["report_nonuniform", "report_ex1"])
    def test_lyapunov_equals_psd_integration(self, fixture, request):
        r = request.getfixturevalue(fixture)
        for key in ("with", "without"):
            np.testing.assert_allclose(r.psd_var_q[key], r.var_q[key], rtol=1e-7)
            np.testing.assert_allclose(r.psd_var_dq[key], r.var_dq[key], rtol=1e-7)
        # The control-only part may vanish: compare on the scale of the total.
        np.testing.assert_allclose(r.psd_var_q["control_only"], r.var_q["control_only"],
                                   rtol=1e-7, atol=1e-7 * r.var_q["with"].max())
        assert np.all(r.var_ddq["with"] > 0)

    def test_band_limit_and_intensity(self, six, report_ex1):
        """Variances scale with S0; only the acceleration's depends on the band."""
        c = mc.imsc(six, 1, Q=[[57.2, 0], [0, 1]], R=2.0)
        other = mc.spillover(six, c, 2 * S0, f_max=5.0)
        assert other.omega_u == pytest.approx(2 * np.pi * 5.0)
        np.testing.assert_allclose(other.var_q["without"], 2 * report_ex1.var_q["without"],
                                   rtol=1e-12)
        np.testing.assert_allclose(other.var_dq["with"], 2 * report_ex1.var_dq["with"],
                                   rtol=1e-12)
        # Modes 2-6 (3.5-9.7 Hz) lose most of their acceleration above 5 Hz.
        assert np.all(other.var_ddq["without"] / 2 < report_ex1.var_ddq["without"])

    def test_mimsc_fewer_actuators_warns(self):
        b = examples.six_story(actuators=mc.floor_actuators(6, [0, 2, 5]))
        with pytest.warns(SpilloverWarning, match=r"leaves a spillover index of 0\.97"):
            c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        with pytest.raises(DesignError, match="cannot eliminate spillover"):
            mc.mimsc(b, 2, 1e5, 1e5, 0.1, strict=True)
        r = mc.spillover(b, c, 0.0159)
        assert r.spillover_index == pytest.approx(c.spillover_index)
        assert r.relative_G1 > 0.1

    def test_repr(self, report_nonuniform):
        text = repr(report_nonuniform)
        assert text.startswith("SpilloverReport(IMSC") and "S0 = 0.0159" in text
        assert "<table>" in report_nonuniform._repr_html_()

    def test_zero_based_indices_and_plain_floats(self, report_nonuniform):
        """Reprs and rows print the indices the API takes (controlled mode 0)."""
        r = report_nonuniform
        assert r.controlled == (0,) and r.uncontrolled == (1, 2, 3, 4, 5)
        text = repr(r)
        assert "controlled modes [0]," in text, text
        assert [line.split()[0] for line in text.splitlines()[2:]] == \
            ["1", "2", "3", "4", "5"]
        assert [row["mode"] for row in r.rows()] == [1, 2, 3, 4, 5]
        html = r._repr_html_()
        assert "<tr><td>1</td>" in html and "<tr><td>6</td>" not in html
        for row in r.rows():
            assert type(row["mode"]) is int
            assert all(type(v) is float for k, v in row.items() if k not in ("mode", "lam"))
        assert "np.float64" not in str(r.rows())


class TestEveryModeControlled:
    """R = n: no uncontrolled mode, an empty report with spillover 0."""

    @pytest.mark.parametrize("design", [
        lambda b: mc.imsc(b, b.n, [57.2, 1.0], 2.0),
        lambda b: mc.mimsc(b, b.n, 1e5, 1e5, 0.1)], ids=["IMSC", "MIMSC"])
    @pytest.mark.parametrize("structure", [
        lambda: mc.Structure([[2e5]], [[3e8]], damping=mc.modal_damping(0.02)),
        lambda: examples.six_story(),
        lambda: mc.shear_building(np.linspace(3e5, 4e5, 6), 3.405e8,
                                  damping=mc.modal_damping(0.02))],
        ids=["1-DOF", "six-story", "nonuniform"])
    def test_empty_report(self, structure, design):
        b = structure()
        c = design(b)
        r = mc.spillover(b, c, S0)
        assert r.uncontrolled == () and r.controlled == tuple(range(b.n))
        assert r.spillover_index == 0.0 and c.spillover_index == 0.0
        assert r.relative_G1 == 0.0 and r.relative_G2 == 0.0
        assert r.HrG1.shape == (0, b.n) and r.lam.shape == (0, b.n)
        assert r.rows() == []
        for d in (r.var_q, r.var_dq, r.var_ddq, r.psd_var_q, r.psd_var_dq):
            assert set(d) == {"with", "without", "control_only"}
            assert all(v.shape == (0,) for v in d.values())
        assert "every mode is controlled" in repr(r)
        assert "<table>" in r._repr_html_()

    def test_uncontrolled_mode_below_the_highest_controlled(self):
        """Modes 0 and 2 of 3 controlled: mode 1 is reported (n_modes = 3 = n)."""
        b = mc.shear_building([1.0, 2.0, 3.0], 100.0, damping=mc.modal_damping(0.02))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SpilloverWarning)
            c = mc.imsc(b, [0, 2], [1.0, 1.0], 1.0)
        r = mc.spillover(b, c, 0.0159)
        assert r.uncontrolled == (1,) and r.relative_G1 > 0.1
        np.testing.assert_allclose(r.psd_var_q["with"], r.var_q["with"], rtol=1e-7)
        with pytest.raises(ValueError, match=r"n_modes must be in 3\.\.3 \(the controlled "
                                             r"modes, up to mode 2, and an uncontrolled "
                                             r"one\), got 2"):
            mc.spillover(b, c, 0.0159, n_modes=2)


class TestIMSCEqualsMIMSC:
    def test_square_allocation(self):
        """m = R: both allocations are the unique inverse of L_c.

        MIMSC weighs mode j's force with R_j = R1 m_j*, so
        imsc(Q = diag(Q1, Q2), R = R1 m_j*) is the same design.
        """
        b = mc.shear_building(np.linspace(3e5, 4e5, 6), 3.405e8,
                              damping=mc.modal_damping(0.02), actuators=[1, 4])
        with pytest.warns(SpilloverWarning):
            cm = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        mstar = cm.modal_model.m_star[:2]
        ci = mc.imsc(b, 2, Q=np.diag([1e5, 1e5]), R=0.1 * mstar)
        for a, x in ((ci.G1, cm.G1), (ci.G2, cm.G2), (ci.P, cm.P)):
            np.testing.assert_allclose(a, x, rtol=1e-10, atol=1e-10 * np.abs(x).max())
        assert ci.spillover_index == pytest.approx(cm.spillover_index, rel=1e-10)
        ri, rm = mc.spillover(b, ci, 0.0159), mc.spillover(b, cm, 0.0159)
        np.testing.assert_allclose(ri.var_q["with"], rm.var_q["with"], rtol=1e-9)


class TestErrors:
    def test_arguments(self, six, example2):
        c = example2
        with pytest.raises(ValueError, match=r"designed for n=6, m=6; the structure has "
                                             r"n=5, m=5"):
            mc.spillover(mc.shear_building(1e5, 1e8, n=5), c, 0.0159)
        with pytest.raises(ValueError, match=r"the structure has n=6, m=1"):
            mc.spillover(examples.six_story(actuators=[0]), c, 0.0159)
        with pytest.raises(TypeError, match="controller must be a ModalController"):
            mc.spillover(six, c.K, 0.0159)
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure"):
            mc.spillover(c.modal_model, c, 0.0159)
        with pytest.raises(ValueError, match="S0 must be > 0"):
            mc.spillover(six, c, 0.0)
        with pytest.raises(ValueError, match="f_max must be > 0"):
            mc.spillover(six, c, 0.0159, f_max=-1.0)
        with pytest.raises(ValueError, match="S0 must be finite"):
            mc.spillover(six, c, np.nan)


def test_large_sparse_model_covers_the_first_n_modes():
    """Above 2000 DOFs the report covers N modes and agrees with a complete one.

    The uncontrolled modes' variances depend only on their own modes and the
    controlled ones, so they must equal those of a report over all modes of
    the same structure at a size where both are affordable.
    """
    masses = np.linspace(4e5, 2e5, 20)
    small = mc.shear_building(masses, 3e8, damping=mc.modal_damping(0.02))
    ctrl = mc.imsc(small, 2, Q=[1e5, 1e5], R=1.0)
    full = mc.spillover(small, ctrl, 0.0159)
    part = mc.spillover(small, ctrl, 0.0159, n_modes=8)
    assert part.uncontrolled == tuple(range(2, 8))
    np.testing.assert_allclose(part.var_q["with"], full.var_q["with"][:6], rtol=1e-9)
    np.testing.assert_allclose(part.HrG1, full.HrG1[:6], rtol=1e-9, atol=1e-12)
    big = mc.shear_building(np.linspace(4e5, 2e5, 3000), 3e8,
                            damping=mc.modal_damping(0.02))
    rep = mc.spillover(big, mc.imsc(big, 2, Q=[1e5, 1e5], R=1.0), 0.0159, n_modes=6)
    assert rep.lam.shape == (4, 2) and np.all(np.isfinite(rep.var_q["with"]))
    with pytest.raises(ValueError, match="n_modes must be in 3..20"):
        mc.spillover(small, ctrl, 0.0159, n_modes=2)


def _modal_variances_of_true_loop(structure, ctrl, S0, modes):
    """Independent reference: Lyapunov on the physical closed loop, then q = Phi^-1 z."""
    import scipy.linalg as sla
    cl = mc.closed_loop(structure, ctrl, method="direct")
    A, B = np.asarray(cl.A), np.asarray(cl.B)
    X = sla.solve_continuous_lyapunov(A, -2 * np.pi * S0 * B @ B.T)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.DampingCouplingWarning)
        mm = mc.modal_analysis(structure, normalization=ctrl.modal_model.normalization)
    n = structure.n
    Fi = np.linalg.solve(mm.Phi.T @ structure.M @ mm.Phi, mm.Phi.T @ structure.M)
    return np.diag(Fi @ X[:n, :n] @ Fi.T)[list(modes)]


def test_perturbed_structure_uses_the_nominal_modal_filter():
    """On a structure other than its design model the controller still reads its
    nominal modal filter: observation spillover and any flipped mode-shape sign
    must be in the report (a perfect-filter model gets mode 1 wrong by 5 %)."""
    masses = np.array([4.0, 3.5, 3.0, 3.0, 2.5, 2.0]) * 1e5
    ks = np.array([4.0, 3.6, 3.2, 2.8, 2.4, 2.0]) * 1e8
    nominal = mc.shear_building(masses, ks, damping=mc.modal_damping(0.02),
                                actuators=[0, 3, 5])
    perturbed = mc.shear_building(masses, ks * [1.1, 0.9, 1.1, 0.9, 0.9, 1.1],
                                  damping=mc.modal_damping(0.02), actuators=[0, 3, 5])
    for R in (2.0, 0.05):
        ctrl = mc.imsc(nominal, [1, 2], Q=[[1000, 0], [0, 10]], R=R)
        rep = mc.spillover(perturbed, ctrl, 0.0159)
        ref = _modal_variances_of_true_loop(perturbed, ctrl, rep.S0, rep.uncontrolled)
        np.testing.assert_allclose(rep.var_q["with"], ref, rtol=1e-8)
        np.testing.assert_allclose(rep.psd_var_q["with"], rep.var_q["with"], rtol=1e-6)


def test_non_classical_damping_psd_and_lyapunov_agree():
    """With off-diagonal modal damping both variance paths use the same (full) model."""
    base = mc.shear_building(np.array([4.0, 3.5, 3.0, 3.0, 2.5, 2.0]) * 1e5,
                             3e8, damping=mc.rayleigh_damping(0.02), actuators=[0, 3, 5])
    C = np.array(base.C)
    C[0, 0] += 2e6
    with pytest.warns(mc.DampingCouplingWarning):
        st = mc.Structure(base.M, base.K, C=C, D=base.D)
        ctrl = mc.imsc(st, 2, Q=[1e5, 1e5], R=0.05)
        rep = mc.spillover(st, ctrl, 0.0159)
    np.testing.assert_allclose(rep.psd_var_q["with"], rep.var_q["with"], rtol=1e-6)
    np.testing.assert_allclose(rep.psd_var_dq["without"], rep.var_dq["without"],
                               rtol=1e-6)
    ref = _modal_variances_of_true_loop(st, ctrl, rep.S0, rep.uncontrolled)
    np.testing.assert_allclose(rep.var_q["with"], ref, rtol=1e-8)


def _reference_psd_variances(mm, controller, unc, S0, omega_u, *, spill, direct):
    """Straightforward per-mode scalar quadrature of |T_i|^2 (Eq. 27 for R modes)."""
    from scipy.integrate import quad
    ctrl = list(controller.modes)
    w, cw, gam = mm.omega, mm.two_xi_omega, mm.participation
    lam = ((mm.Phi[:, list(unc)].T @ mm.structure.D / mm.m_star[list(unc)][:, None])
           @ controller.P) if spill else np.zeros((len(unc), len(ctrl)))
    g1, g2 = controller.g1, controller.g2
    wc2, cc = w[ctrl] ** 2 + g1, mm.two_xi_omega[ctrl] + g2
    peaks = np.sort(np.concatenate([w[list(unc)], np.sqrt(wc2)]))
    out = np.empty((3, len(unc)))
    for k, i in enumerate(unc):
        def mag2(om, k=k, i=i):
            hcl = 1.0 / (wc2 - om * om + 1j * om * cc)
            force = (-gam[i] if direct else 0.0) + np.sum(
                lam[k] * (g1 + 1j * om * g2) * gam[ctrl] * hcl)
            return abs(force / (w[i] ** 2 - om * om + 1j * om * cw[i])) ** 2
        for row, (p, upper) in enumerate(((0, np.inf), (2, np.inf), (4, omega_u))):
            top = 20 * peaks[-1]
            edges = [0.0] + [x for x in peaks if x < upper] + [min(upper, top)]
            pieces = list(zip(edges[:-1], edges[1:])) + \
                ([(top, np.inf)] if upper == np.inf else [])
            out[row, k] = 2 * S0 * sum(
                quad(lambda om: om ** p * mag2(om), a, b, limit=400, epsabs=0.0,
                     epsrel=1e-12)[0] for a, b in pieces)
    return out


def _nonuniform_12():
    """A 12-floor building with irregular masses and stiffnesses."""
    m = 3e5 * (1 + 0.4 * np.sin(np.arange(12) * 1.7) ** 2)
    k = 4e8 * (1 + 0.5 * np.cos(np.arange(12) * 0.9) ** 2)
    return mc.shear_building(m, k, damping=mc.modal_damping([0.02] * 12),
                             actuators=mc.floor_actuators(12, [0, 3, 7, 11]))


@pytest.mark.parametrize("case", ["twelve_floors_imsc", "example_1"])
def test_vector_psd_quadrature_matches_per_mode_quad(case, six):
    """Every component of the vectorised quadrature agrees with a scalar per-mode quad."""
    # internal: the vectorised quadrature, against a scalar quad
    from modalctl.analysis.spillover import _psd_variances
    if case == "example_1":
        b = six
        c = mc.imsc(b, 1, Q=[[57.2, 0], [0, 1]], R=2.0)
    else:
        b = _nonuniform_12()
        c = mc.imsc(b, 3, Q=[1e4, 10.0], R=1e-2)
    mm = c.modal_model
    unc = tuple(int(i) for i in np.setdiff1d(np.arange(mm.n_modes), c.modes))
    omega_u = 2 * np.pi * 10.0
    for opts in (dict(spill=True, direct=True), dict(spill=False, direct=True),
                 dict(spill=True, direct=False)):
        got = np.array(_psd_variances(mm, c, unc, S0, omega_u, **opts))
        ref = _reference_psd_variances(mm, c, unc, S0, omega_u, **opts)
        if opts["direct"] is False:  # the control-only part is truly nonzero here
            assert np.all(ref > 0)
        np.testing.assert_allclose(got, ref, rtol=1e-8, atol=0, err_msg=str(opts))
    # the values span many decades: each is checked relative to itself
    assert ref.max() / ref.min() > 1e6


def test_psd_quadrature_work_does_not_grow_with_the_modes(monkeypatch):
    """Three vector quadratures per case, however many uncontrolled modes (was 3 N scalar)."""
    import importlib
    sp = importlib.import_module("modalctl.analysis.spillover")
    calls = []
    real = sp.quad_vec

    def counting(f, a, b, **kw):
        calls.append((a, b))
        return real(f, a, b, **kw)
    monkeypatch.setattr(sp, "quad_vec", counting)
    b = _nonuniform_12()
    c = mc.imsc(b, 3, Q=[1e4, 10.0], R=1e-2)
    unc = tuple(range(3, 12))
    q, dq, ddq = sp._psd_variances(c.modal_model, c, unc, S0, 20 * np.pi,
                                   spill=True, direct=True)
    assert q.shape == dq.shape == ddq.shape == (9,)
    assert len(calls) == 3


def test_report_modes_come_from_the_loops_assembly(monkeypatch):
    """The report's first N modes are the controller's own (no new eigensolution),
    as the modal loop's evaluation model: one assembly for both."""
    # internal: the one modal assembly, shared with the loop
    from modalctl.loop import modal_assembly
    masses = np.linspace(4e5, 2e5, 20)
    small = mc.shear_building(masses, 3e8, damping=mc.modal_damping(0.02))
    ctrl = mc.imsc(mc.modal_analysis(small), 2, Q=[1e5, 1e5], R=1.0)
    full = mc.spillover(small, ctrl, S0)

    def refuse(*args, **kwargs):
        raise AssertionError("the controller's modal model holds these modes")

    monkeypatch.setattr(modal_assembly, "modal_analysis", refuse)
    part = mc.spillover(small, ctrl, S0, n_modes=8)
    np.testing.assert_allclose(part.var_q["with"], full.var_q["with"][:6], rtol=1e-9)
    loop = mc.modal_closed_loop(small, ctrl, n_modes=8, static_correction=False)
    np.testing.assert_array_equal(loop.modal_model.Phi, ctrl.modal_model.Phi[:, :8])


def test_S0_is_a_required_argument(six, example2):
    """Library functions take S0 explicitly; only the paper subpackage defaults it."""
    c = example2
    loop = mc.closed_loop(six, c, method="modal")
    for call in (lambda: mc.spillover(six, c),
                 lambda: mc.h2_variance_check(six, c),
                 lambda: mc.h2_table({"MIMSC": loop}, ["z[5]"]),
                 lambda: loop.covariance(["z[5]"]),
                 lambda: loop.rms(["z[5]"])):
        with pytest.raises(TypeError, match="S0"):
            call()
    assert mc.paper.PAPER_S0 == 0.0159
    assert mc.spillover(six, c, mc.paper.PAPER_S0).S0 == 0.0159
    assert mc.paper.tables.table1_statistics.__kwdefaults__["S0"] == mc.paper.PAPER_S0
