"""Tests of modalctl.modal_lqr: the paper's closed-form gains against control.lqr."""

import importlib
import re
import warnings

import control as ct
import numpy as np
import pytest

import modalctl as mc
from modalctl import DesignError
# internal: the per-mode LQR kernels and the Riccati residual are tested directly
from modalctl.design.modal_lqr import (_residual,
                                check_against_closed_form, imsc_mode_gains, lqr_checked,
                                mimsc_mode_gains, mode_system)

B1 = np.array([[0.0], [1.0]])


def riccati_gain(A, B, Q, R):
    """control.lqr with scipy's solver, its Riccati residual checked."""
    K, P, _ = ct.lqr(A, B, Q, R, method="scipy")
    assert _residual(A, B, Q, np.atleast_2d(R), np.asarray(P)) < 1e-10
    return np.asarray(K)


class TestIMSCClosedForm:
    def test_example_1(self, six_modal):
        """Example 1 (Q = diag(57.2, 1), R = 2): gamma = 0.004352, beta = 5.6777.

        The paper prints gamma = 0.0044, beta = 5.6881 and
        V_c1 = -0.2517 q1 - 0.8606 q1': its gains are its rounded gamma and
        its beta carried forward, 0.0044 x 57.2 = 0.2517 and
        5.6881 x 0.1513 = 0.8606, while the unrounded gamma gives
        g1 = 0.2492 (1 % lower). The paper's beta (0.18 % above the value of
        Eq. 22) is not reproduced by any rounding tried.
        """
        w, xi = six_modal.omega[0], six_modal.xi[0]
        g1, g2 = imsc_mode_gains(w, xi, np.diag([57.2, 1.0]), 2.0)
        gamma, beta = g1 / w ** 2, g2 / (2 * xi * w)
        assert gamma == pytest.approx(0.004352, abs=5e-7), f"gamma {gamma:.6g}, paper 0.0044"
        assert beta == pytest.approx(5.6777, abs=5e-5), f"beta {beta:.6g}, paper 5.6881"
        assert g1 == pytest.approx(0.249201, abs=5e-7), f"g1 {g1:.6g}, paper 0.2517"
        assert g2 == pytest.approx(0.859258, abs=5e-7), f"g2 {g2:.6g}, paper 0.8606"
        # Eq. (22) itself.
        assert gamma == pytest.approx(np.sqrt(1 + 57.2 / (w ** 4 * 2.0)) - 1, rel=1e-12)
        p2 = gamma * w ** 2 * 2.0
        assert beta == pytest.approx(
            np.sqrt(1 + (2 * p2 + 1.0) / ((2 * xi * w) ** 2 * 2.0)) - 1, rel=1e-12)
        # The paper's gains follow from its printed gamma and beta.
        assert 0.0044 * 57.2 == pytest.approx(0.2517, abs=5e-5)
        assert 5.6881 * 0.1513 == pytest.approx(0.8606, abs=5e-5)
        assert abs(beta / 5.6881 - 1) > 1e-3  # the paper's beta is off

    @pytest.mark.parametrize("w,xi,Q,R", [
        (7.567, 0.01, (57.2, 1.0), 2.0),
        (60.95, 0.035, (1e3, 10.0), 0.5),
        (0.3, 0.2, (1e-4, 1e-6), 1e-3),
        (100.0, 0.0, (1.0, 0.0), 1.0),
        (5.0, 0.05, (0.0, 1.0), 10.0)])
    def test_equals_control_lqr(self, w, xi, Q, R):
        A = mode_system(w, xi)
        g = imsc_mode_gains(w, xi, np.diag(Q), R)
        K = riccati_gain(A, B1, np.diag(Q), np.array([[R]]))
        np.testing.assert_allclose(g, K[0], rtol=1e-9, atol=1e-12 * np.abs(K).max())

    def test_zero_damping(self):
        """xi = 0, where Eq. (22)'s beta is undefined: g2 = sqrt(2 g1 + Q2 / R)."""
        g1, g2 = imsc_mode_gains(10.0, 0.0, np.diag([1e4, 4.0]), 1.0)
        assert np.isfinite(g2)
        assert g1 == pytest.approx(np.sqrt(1e4 + 1e4) - 100.0, rel=1e-14)
        assert g2 == pytest.approx(np.sqrt(2 * g1 + 4.0), rel=1e-14)

    def test_no_cancellation(self):
        """A tiny weight: g1 = Q1 / (2 R omega^2) to first order, not 0 by round-off."""
        g1, _ = imsc_mode_gains(1e3, 0.02, np.diag([1e-6, 0.0]), 1.0)
        assert g1 == pytest.approx(1e-6 / (2 * 1e6), rel=1e-10)
        naive = np.sqrt(1e12 + 1e-6) - 1e6
        assert naive == 0.0  # the unrationalised form of Eq. (19b) loses it all

    def test_no_cancellation_in_g2(self):
        """Heavy damping, tiny weights: g2 = x / (2 xi w + sqrt((2 xi w)^2 + x)),
        x = 2 g1 + Q2 / R, keeps every digit (the naive difference keeps none)."""
        w, xi, R = 1e3, 0.5, 1.0
        g1, g2 = imsc_mode_gains(w, xi, np.diag([1e-12, 1e-13]), R)
        x = 2 * g1 + 1e-13 / R
        a = 2 * xi * w
        assert g2 == pytest.approx(x / (2 * a) * (1 - x / (4 * a * a)), rel=1e-12)
        assert np.sqrt(a * a + x) - a == 0.0  # what Eq. (22)'s form would give
        s, d = mimsc_mode_gains(1.0, w ** 2, a, 1e-12, 1e-13, R)
        assert (s, d) == pytest.approx((g1, g2), rel=1e-12)

    def test_non_diagonal_Q(self):
        with pytest.raises(ValueError, match="needs a diagonal Q; use method='lqr'"):
            imsc_mode_gains(7.0, 0.01, np.array([[1.0, 0.1], [0.1, 1.0]]), 1.0)


class TestMIMSCClosedForm:
    def test_example_2(self, six_modal):
        """Q1 = Q2 = 1e5, R1 = 0.1: s1 = 8730.4 (paper 8725), d1 = 5.4299e5 (paper 5.396e5)."""
        s, d = mimsc_mode_gains(six_modal.m_star[0], six_modal.k_star[0], six_modal.c_star[0],
                                1e5, 1e5, 0.1)
        assert s == pytest.approx(8730.365, rel=1e-6)
        assert abs(s / 8725 - 1) < 7e-4, f"s1 {s:.6g}, paper 8725 (0.06 %)"
        assert d == pytest.approx(5.42987e5, rel=1e-5), f"d1 {d:.6g}, paper 5.396e5"
        assert abs(d / 5.396e5 - 1) < 7e-3, f"d1 {d:.6g}, paper 5.396e5 (0.63 %)"

    def test_eq51_corrected(self, six_modal):
        """Eq. (51) misses a factor 2; control.lqr agrees with the corrected form.

        The paper's L_j = m* Q1 / (2 k* + s) + Q2 gives d1 = 5.404e5 (and the
        paper prints 5.396e5); the Riccati solution of the mode (control.lqr)
        gives 5.430e5 = the corrected L_j = 2 m* Q1 / (2 k* + s) + Q2
        = 2 R1 s + Q2.
        """
        ms, ks, cs = six_modal.m_star[0], six_modal.k_star[0], six_modal.c_star[0]
        Q1 = Q2 = 1e5
        R1 = 0.1
        s, d = mimsc_mode_gains(ms, ks, cs, Q1, Q2, R1)
        L_paper = ms * Q1 / (2 * ks + s) + Q2
        d_paper_form = cs * (np.sqrt(1 + L_paper * ms / (R1 * cs ** 2)) - 1)
        assert d_paper_form == pytest.approx(5.404e5, rel=1e-3), \
            f"paper's Eq. 51 gives {d_paper_form:.5g}, paper prints 5.396e5"
        # The mode with input the generalised force h (N): B = [0; 1/m*], R = R1 / m*.
        K = riccati_gain(mode_system(six_modal.omega[0], six_modal.xi[0]),
                         np.array([[0.0], [1 / ms]]),
                         np.diag([Q1, Q2]), np.array([[R1 / ms]]))
        np.testing.assert_allclose(K[0], [s, d], rtol=1e-9)
        assert abs(K[0, 1] / d_paper_form - 1) > 4e-3, \
            f"control.lqr d1 = {K[0, 1]:.6g} must differ from the paper's form"
        # The corrected L_j in both of its forms.
        assert 2 * ms * Q1 / (2 * ks + s) + Q2 == pytest.approx(2 * R1 * s + Q2, rel=1e-12)

    @pytest.mark.parametrize("ms,ks,cs,Q1,Q2,R1", [
        (3.456e5, 1.9789e7, 5.23e4, 1e5, 1e5, 0.1),
        (1.0, 495.6, 0.668, 1.0, 1.0, 1.0),
        (2e4, 4e8, 0.0, 1e3, 0.0, 1e-3),
        (1e5, 1e7, 1e4, 0.0, 1e4, 10.0)])
    def test_equals_control_lqr(self, ms, ks, cs, Q1, Q2, R1):
        w, xi = np.sqrt(ks / ms), cs / (2 * np.sqrt(ks * ms))
        K = riccati_gain(mode_system(w, xi), np.array([[0.0], [1 / ms]]),
                         np.diag([Q1, Q2]), np.array([[R1 / ms]]))
        np.testing.assert_allclose(mimsc_mode_gains(ms, ks, cs, Q1, Q2, R1), K[0],
                                   rtol=1e-9, atol=1e-12 * np.abs(K).max())

    def test_zero_damping(self):
        """c* = 0: d = sqrt(L m* / R1), the limit of Eq. (50b)."""
        ms, ks, Q1, Q2, R1 = 1e5, 1e8, 1e5, 1e5, 0.1
        s, d = mimsc_mode_gains(ms, ks, 0.0, Q1, Q2, R1)
        assert np.isfinite(d) and d > 0
        assert d == pytest.approx(np.sqrt((2 * R1 * s + Q2) * ms / R1), rel=1e-14)
        s_eps, d_eps = mimsc_mode_gains(ms, ks, 1e-6, Q1, Q2, R1)
        assert d_eps == pytest.approx(d, rel=1e-10)

    def test_relation_to_imsc(self, six_modal):
        """MIMSC's mode problem is IMSC's with R = R1 m*: g = (s, d) / m*."""
        ms = six_modal.m_star[2]
        s, d = mimsc_mode_gains(ms, six_modal.k_star[2], six_modal.c_star[2], 3e4, 2e3, 0.05)
        g1, g2 = imsc_mode_gains(six_modal.omega[2], six_modal.xi[2], np.diag([3e4, 2e3]),
                                 0.05 * ms)
        np.testing.assert_allclose([g1, g2], [s / ms, d / ms], rtol=1e-12)


class TestLqrChecked:
    def test_slycot_inaccurate_case(self, six_modal):
        """The MIMSC mode 1 of Example 2 as B = [0; 1], R = R1 m*.

        slycot's Riccati solver (control.lqr's default) returns s1 = 8731.6
        here, 1.5e-4 off the exact 8730.4, with a relative Riccati residual
        near 1e-6; lqr_checked sees the residual and re-solves.
        """
        pytest.importorskip("slycot")
        ms = six_modal.m_star[0]
        A = mode_system(six_modal.omega[0], six_modal.xi[0])
        Q, R = np.diag([1e5, 1e5]), np.array([[0.1 * ms]])
        exact = np.array(mimsc_mode_gains(ms, six_modal.k_star[0], six_modal.c_star[0],
                                          1e5, 1e5, 0.1))
        K, P, _ = ct.lqr(A, B1, Q, R, method="slycot")
        plain = np.asarray(K)[0] * ms
        res = _residual(A, B1, Q, R, np.asarray(P))
        assert abs(plain[0] / exact[0] - 1) > 1e-6 and res > mc.config.get("riccati_rtol"), (
            f"slycot now solves this accurately (s1 = {plain[0]:.8g}, exact "
            f"{exact[0]:.8g}, residual {res:.2g}); update this test")
        Kc, res_c = lqr_checked(A, B1, Q, R)
        assert res_c <= mc.config.get("riccati_rtol")
        np.testing.assert_allclose(Kc[0] * ms, exact, rtol=1e-10)
        assert exact[0] == pytest.approx(8730.37, abs=0.01)

    def test_returns_accurate_gain(self):
        A = np.array([[0.0, 1.0], [-4.0, -0.4]])
        Q, R = np.diag([3.0, 1.0]), np.array([[0.5]])
        K, res = lqr_checked(A, B1, Q, R)
        np.testing.assert_allclose(K, riccati_gain(A, B1, Q, R), rtol=1e-10)
        assert res < 1e-12

    def test_multi_input_and_asymmetric_Q(self):
        """Q is symmetrised: x^T Q x only sees (Q + Q^T) / 2."""
        A = np.array([[0.0, 1.0], [-4.0, -0.4]])
        B = np.eye(2)
        Q = np.array([[3.0, 1.0], [0.0, 1.0]])
        K, _ = lqr_checked(A, B, Q, np.diag([1.0, 2.0]))
        np.testing.assert_allclose(K, riccati_gain(A, B, 0.5 * (Q + Q.T), np.diag([1.0, 2.0])),
                                   rtol=1e-10)

    def test_no_stabilising_solution(self):
        """An unstable mode that the input cannot reach: DesignError."""
        A = np.array([[1.0, 0.0], [0.0, -1.0]])
        with pytest.raises(DesignError, match="inaccurate Riccati solution"):
            lqr_checked(A, B1, np.eye(2), np.array([[1.0]]))


# ---------------------------------------------------------------------------
# method="lqr" is checked against the closed form, not only by its residual

# Issue 10's badly scaled 6-floor building (kg, N/m), undamped.
BAD_MASSES = [1.122, 0.3451, 1e7, 1.1405e5, 1.0, 5.5824e5]
BAD_STIFFNESSES = [1.0, 1.0, 1.3772e5, 1.4197e6, 3.5580e6, 1.3562e-3]
BAD_MODES, BAD_Q, BAD_R = [0, 1, 2, 4], [1.0, 1e12], 5.284e-9


def bad_building():
    return mc.shear_building(BAD_MASSES, BAD_STIFFNESSES)


def bad_design(method):
    with warnings.catch_warnings():  # modes 3 and 5: undamped, uncontrolled
        warnings.simplefilter("ignore", mc.StabilityWarning)
        warnings.simplefilter("ignore", mc.SpilloverWarning)  # index 954
        return mc.imsc(bad_building(), BAD_MODES, Q=BAD_Q, R=BAD_R, method=method)


class TestLqrAgainstClosedForm:
    def test_closed_form_exact_on_badly_scaled_weights(self):
        """g1 = (Q11/R) / (w^2 + sqrt(w^4 + Q11/R)) holds to round-off (40-digit reference)."""
        from decimal import Decimal, getcontext
        getcontext().prec = 40
        c = bad_design("closed-form")
        mm = c.modal_model
        x1, x2 = Decimal(BAD_Q[0]) / Decimal(BAD_R), Decimal(BAD_Q[1]) / Decimal(BAD_R)
        for k, j in enumerate(c.modes):
            w2 = Decimal(float(mm.omega[j])) ** 2
            g1 = (w2 * w2 + x1).sqrt() - w2
            g2 = (2 * g1 + x2).sqrt()  # xi = 0
            assert c.g1[k] == pytest.approx(float(g1), rel=1e-13), f"mode {j}"
            assert c.g2[k] == pytest.approx(float(g2), rel=1e-13), f"mode {j}"
        assert c.g1[3] == pytest.approx(237.0407, abs=1e-4)  # mode 4

    def test_badly_scaled_lqr_is_right_or_refused(self):
        """control.lqr gave g1 = -331727 for mode 4 (exact 237.04) with a passing
        residual; the result now agrees with the closed form or is refused."""
        cf = bad_design("closed-form")
        try:
            lq = bad_design("lqr")
        except DesignError as err:
            msg = str(err)
            assert re.search(r"controlled mode [0-9]", msg), msg
            assert "method='closed-form'" in msg and "closed form gives" in msg, msg
        else:  # a platform whose solvers get it right
            w2 = cf.modal_model.omega[list(cf.modes)] ** 2
            np.testing.assert_allclose(w2 + lq.g1, w2 + cf.g1, rtol=mc.config.get("closed_form_rtol"))
            np.testing.assert_allclose(lq.g2, cf.g2, rtol=mc.config.get("closed_form_rtol"))

    @staticmethod
    def _corrupt(monkeypatch, module, call, factor):
        """Make the `call`-th lqr_checked call of `module` return its gain x factor."""
        real, calls = module.lqr_checked, []

        def fake(*args, **kwargs):
            K, res = real(*args, **kwargs)
            calls.append(None)
            return (K * factor if len(calls) == call else K), res

        monkeypatch.setattr(module, "lqr_checked", fake)

    def test_imsc_disagreement_names_mode_and_values(self, monkeypatch, six):
        imsc_module = importlib.import_module("modalctl.design.imsc")
        b = six
        cf = mc.imsc(b, [0, 3], [57.2, 1.0], 2.0)
        self._corrupt(monkeypatch, imsc_module, 2, 1 + 1e-4)  # second mode: 3
        with pytest.raises(DesignError) as info:
            mc.imsc(b, [0, 3], [57.2, 1.0], 2.0, method="lqr")
        msg = str(info.value)
        assert "controlled mode 3:" in msg, msg
        assert "method='closed-form'" in msg
        w2 = cf.modal_model.omega[3] ** 2
        rel_g1 = cf.g1[1] * 1e-4 / (w2 + cf.g1[1])
        rel_g2 = cf.g2[1] * 1e-4 / (cf.modal_model.two_xi_omega[3] + cf.g2[1])
        name = "g1" if rel_g1 > rel_g2 else "g2"
        exact = getattr(cf, name)[1]
        assert f"{name} = {exact * (1 + 1e-4):.10g} where the closed form gives " \
               f"{exact:.10g}" in msg, msg

    def test_imsc_agreement_within_tolerance_passes(self, monkeypatch, six):
        imsc_module = importlib.import_module("modalctl.design.imsc")
        b = six
        self._corrupt(monkeypatch, imsc_module, 1, 1 + 1e-8)
        c = mc.imsc(b, [0, 3], [57.2, 1.0], 2.0, method="lqr")
        assert c.design["method"] == "lqr"

    def test_mimsc_disagreement_is_refused(self, monkeypatch, six):
        mimsc_module = importlib.import_module("modalctl.design.mimsc")
        b = six
        self._corrupt(monkeypatch, mimsc_module, 1, -1.0)  # a wrong sign
        with pytest.raises(DesignError, match=r"MIMSC method='lqr'.*controlled mode 0: "
                                              r"[sd] = -.* where the closed form gives "
                                              r".*method='closed-form'"):
            mc.mimsc(b, 2, 1e5, 1e5, 0.1, method="lqr")

    def test_non_diagonal_Q_gain_ignores_Q12(self, six_modal):
        """The cost of 2 Q12 q q' is the constant Q12 q(0)^2: the gain of any
        symmetric Q is the closed form of its diagonal (what lqr is checked against)."""
        w, xi = six_modal.omega[0], six_modal.xi[0]
        Q = np.array([[57.2, 3.0], [3.0, 1.0]])
        K = riccati_gain(mode_system(w, xi), B1, Q, np.array([[2.0]]))
        np.testing.assert_allclose(K[0], imsc_mode_gains(w, xi, np.diag(np.diag(Q)), 2.0),
                                   rtol=1e-10)

    def test_tiny_gain_is_judged_against_the_closed_loop_coefficient(self):
        """g1 << w^2 is known only relative to w^2 + g1 from any Riccati solver."""
        plant = np.array([[1e6, 40.0]])
        exact = np.array([[5e-7, 2.0]])
        check_against_closed_form("IMSC", [0], plant, exact * [1.001, 1.0], exact,
                                  ("g1", "g2"))
        with pytest.raises(DesignError, match="controlled mode 0: g1 = nan"):
            check_against_closed_form("IMSC", [0], plant, [[np.nan, 2.0]], exact,
                                      ("g1", "g2"))
