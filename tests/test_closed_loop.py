"""Tests of modalctl.closed_loop: the full structure with a modal controller."""

import control as ct
import numpy as np
import pytest

import modalctl as mc
from modalctl import examples
# internal: pins the closed loop's outputs to the plant's one naming function
from modalctl.loop.plant import output_names

W = np.logspace(0, 2.3, 30)  # rad/s



@pytest.fixture(scope="module")
def irregular():
    """conftest's five-story building, with damping 1-5 % rising by mode."""
    return mc.shear_building([3e5, 2.5e5, 2e5, 1.8e5, 1.5e5], [5e8, 4e8, 3e8, 2e8, 1e8],
                             damping=mc.modal_damping([0.01, 0.02, 0.03, 0.04, 0.05]))


@pytest.fixture(scope="module")
def designs(six, irregular):
    return {"IMSC": mc.imsc(six, 2, Q=[57.2, 1.0], R=2.0),
            "MIMSC": mc.mimsc(six, 2, 1e5, 1e5, 0.1),
            "IMSC irregular": mc.imsc(irregular, 2, Q=[1e3, 1.0], R=0.1)}


def open_loop_poles(mm, modes):
    w, xi = mm.omega[modes], mm.xi[modes]
    return np.concatenate([-xi * w + 1j * w * np.sqrt(1 - xi ** 2),
                           -xi * w - 1j * w * np.sqrt(1 - xi ** 2)])


def assert_poles_included(expected, poles, what):
    for p in expected:
        gap = np.min(np.abs(poles - p))
        assert gap < 1e-9 * abs(p), f"{what}: pole {p:.8g} missing (nearest {gap:.2g} away)"


def modal_response(sys, mm, modes):
    """Frequency response from a_g to the modal coordinates q_j = phi_j^T M z / m_j*."""
    z = sys[[f"z[{i}]" for i in range(mm.structure.n)], "ag"]
    hz = z.frequency_response(W).complex[:, 0, :]
    F = (mm.structure.M @ mm.Phi[:, modes]).T / mm.m_star[modes][:, None]
    return F @ hz


class TestClosedLoop:
    @pytest.mark.parametrize("key", ["IMSC", "MIMSC", "IMSC irregular"])
    def test_interconnect_equals_direct(self, key, designs):
        c = designs[key]
        s = c.structure
        a = mc.closed_loop(s, c, method="interconnect")
        b = mc.closed_loop(s, c, method="direct")
        assert a.state_labels == b.state_labels and a.output_labels == b.output_labels
        for x, y in ((a.A, b.A), (a.B, b.B), (a.C, b.C), (a.D, b.D)):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(y).max())
        assert mc.closed_loop(s, c).name == f"{c.kind} closed loop"

    def test_signals(self, designs, six):
        cl = mc.closed_loop(six, designs["MIMSC"])
        assert cl.input_labels == ["ag"]
        assert cl.output_labels == output_names(6, 6)
        assert cl.output_labels[-6:] == [f"u[{j}]" for j in range(6)]
        assert cl.state_labels[:2] == ["z[0]", "z[1]"]
        assert (cl.nstates, cl.noutputs) == (12, 30)

    def test_control_force_output(self, designs, six):
        """Outputs u = -K [z; v]; the loop's A is A - B_u K."""
        c = designs["MIMSC"]
        cl = mc.closed_loop(six, c)
        np.testing.assert_allclose(cl.C[-6:], -c.K, rtol=1e-14)
        P = mc.plant(six)
        np.testing.assert_allclose(cl.A, P.A - P.B[:, :6] @ c.K, rtol=1e-12,
                                   atol=1e-12 * np.abs(P.A).max())

    @pytest.mark.parametrize("key", ["IMSC", "MIMSC", "IMSC irregular"])
    def test_designed_poles_present(self, key, designs):
        """control.poles of the loop include the designed poles of the controlled
        modes and the open-loop poles of the others (L_c P = I and a modal
        filter make the loop block triangular in modal coordinates)."""
        c = designs[key]
        poles = ct.poles(mc.closed_loop(c.structure, c))
        assert_poles_included(c.closed_loop_poles, poles, f"{key} designed")
        mm = c.modal_model
        assert_poles_included(open_loop_poles(mm, [2, 3, 4]), poles, f"{key} uncontrolled")
        assert np.all(poles.real < 0)

    def test_mimsc_leaves_uncontrolled_modes_alone(self, designs, six):
        """MIMSC with D = I: the uncontrolled modes' response to a_g is the open-loop one."""
        c = designs["MIMSC"]
        mm = c.modal_model
        unc = [2, 3, 4, 5]
        with_ctrl = modal_response(mc.closed_loop(six, c), mm, unc)
        without = modal_response(mc.closed_loop(six), mm, unc)
        np.testing.assert_allclose(with_ctrl, without, rtol=1e-9,
                                   atol=1e-9 * np.abs(without).max())
        assert_poles_included(open_loop_poles(mm, unc), ct.poles(mc.closed_loop(six, c)),
                              "MIMSC uncontrolled")
        # The controlled modes do change.
        ctrl = modal_response(mc.closed_loop(six, c), mm, [0])
        assert np.abs(ctrl).max() < 0.5 * np.abs(modal_response(mc.closed_loop(six),
                                                                mm, [0])).max()

    def test_imsc_spillover_changes_uncontrolled_response(self, designs, irregular):
        c = designs["IMSC irregular"]
        mm = c.modal_model
        with_ctrl = modal_response(mc.closed_loop(irregular, c), mm, [2, 3, 4])
        without = modal_response(mc.closed_loop(irregular), mm, [2, 3, 4])
        rel = np.abs(with_ctrl - without).max() / np.abs(without).max()
        assert rel > 1e-4, f"expected visible spillover, got relative change {rel:.2g}"

    def test_uncontrolled(self, six):
        cl = mc.closed_loop(six)
        assert cl.output_labels == output_names(6, 6) and cl.name == "uncontrolled"
        np.testing.assert_array_equal(cl.C[-6:], 0.0)
        np.testing.assert_array_equal(cl.D[-6:], 0.0)
        P = mc.plant(six)
        np.testing.assert_array_equal(cl.A, P.A)
        np.testing.assert_array_equal(cl.B[:, 0], P.B[:, -1])
        np.testing.assert_array_equal(cl.C[:-6], P.C)
        wn, zeta, poles = ct.damp(cl, doprint=False)
        mm = mc.modal_analysis(six)
        np.testing.assert_allclose(np.unique(np.round(wn, 8)), np.round(mm.omega, 8))
        np.testing.assert_allclose(np.sort(np.unique(np.round(zeta, 10))),
                                   np.sort(np.round(mm.xi, 10)))
        assert mc.closed_loop(six, method="interconnect").A.shape == (12, 12)

    def test_damp_on_controlled_loop(self, designs, six):
        c = designs["MIMSC"]
        wn, zeta, _ = ct.damp(mc.closed_loop(six, c), doprint=False)
        for w_cl, z_cl in zip(c.closed_loop_omega, c.closed_loop_xi):
            k = np.argmin(np.abs(wn - w_cl))
            assert wn[k] == pytest.approx(w_cl, rel=1e-9)
            assert zeta[k] == pytest.approx(z_cl, rel=1e-8)

    def test_perturbed_structure(self, designs):
        """A design evaluated on a 10 % stiffer structure uses that structure's plant."""
        c = designs["MIMSC"]
        stiff = mc.shear_building(3.456e5, 1.1 * 3.405e8, n=6,
                                  damping=mc.modal_damping(examples.SIX_STORY_DAMPING))
        cl = mc.closed_loop(stiff, c)
        P = mc.plant(stiff)
        np.testing.assert_allclose(cl.A, P.A - P.B[:, :6] @ c.K, rtol=1e-12,
                                   atol=1e-12 * np.abs(P.A).max())
        assert np.all(ct.poles(cl).real < 0)

    def test_auto_route_by_cost(self, six):
        """auto takes the route route_costs estimates cheaper; both agree."""
        # internal: the route chooser's cost model is what this test checks
        from modalctl.loop.closed_loop import route_costs
        for n, kind in ((12, ct.StateSpace), (120, mc.ModalClosedLoop)):
            b = mc.shear_building(1e5, 1e8, n=n, damping=mc.modal_damping(0.02))
            c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
            cost = route_costs(b, c)
            faster = cost["dense"][0] > mc.config.get("dense_preference") * cost["modal"][0]
            assert faster == (kind is mc.ModalClosedLoop)
            auto = mc.closed_loop(b, c)
            assert isinstance(auto, kind)
            direct = mc.closed_loop(b, c, method="direct")
            outs = [f"z[{n - 1}]", "drift[0]", "u[0]"]
            H = mc.closed_loop(b, c, method="modal").frequency_response(W, outs).complex
            np.testing.assert_allclose(H, direct[outs, "ag"].frequency_response(W).complex,
                                       rtol=1e-8, atol=1e-10 * np.abs(H).max())
        # The dense route costs O(n^2) memory, the modal one O(n N).
        b = mc.shear_building(1e5, 1e8, n=400, damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        cost = route_costs(b, c)
        assert cost["dense"][1] > 50 * cost["modal"][1]
        assert isinstance(mc.closed_loop(b, c), mc.ModalClosedLoop)
        # The paper's buildings keep python-control's StateSpace.
        for s in (six, examples.ucla_math_science()):
            for c in (None, mc.imsc(s, 2, (57.2, 1.0), 2.0), mc.mimsc(s, s.n, 1e5, 1e5, 0.1)):
                assert isinstance(mc.closed_loop(s, c), ct.StateSpace)

    def test_direct_holds_the_loop_once(self):
        """The dense route's peak memory is its A and C, not copies or m x 2n products."""
        import tracemalloc
        b = mc.shear_building(1e5, 1e8, n=150, damping=mc.rayleigh_damping(0.02, (0, 2)))
        c = mc.mimsc(b, 3, 1e5, 1e5, 0.1)
        c.modal_filter, b.C       # cached inputs, formed before measuring
        tracemalloc.start()
        try:
            cl = mc.closed_loop(b, c, method="direct")
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        held = cl.A.nbytes + cl.C.nbytes
        assert peak < 1.2 * held + 5e5, (peak, held)

    def test_dense_route_refused_above_the_plant_limit(self):
        big = mc.shear_building(1e5, 1e8, n=5001, damping=mc.modal_damping(0.02))
        for method in ("direct", "statespace"):
            with pytest.raises(ValueError, match="a dense closed loop of 5001 DOFs"):
                mc.closed_loop(big, None, method=method)

    def test_auto_with_modal_options_takes_the_modal_route(self, six):
        cl = mc.closed_loop(six, None, n_modes=3)
        assert isinstance(cl, mc.ModalClosedLoop) and cl.n_modes == 3 and cl.truncated
        with pytest.raises(ValueError, match=r"apply to method='modal' \(or 'auto'\) only"):
            mc.closed_loop(six, None, method="statespace", outputs="z")

    def test_auto_keeps_dense_for_explicit_damping(self):
        """The modal route neglects non-classical C: auto keeps the exact route."""
        b = mc.shear_building(1e5, 1e8, n=120, damping=mc.modal_damping(0.02))
        C = np.asarray(b.C).copy()
        C[0, 0] *= 3.0                     # a damper at the first floor: non-classical
        s = mc.Structure(b.M, b.K, C=C)
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        assert isinstance(mc.closed_loop(s, None), ct.StateSpace)
        assert isinstance(mc.closed_loop(s, c), ct.StateSpace)

    def test_direct_with_consistent_mass(self, three_story):
        """A non-diagonal M takes the Cholesky route; same loop as A - B_u K."""
        M = np.array([[2.0, 0.5, 0.0], [0.5, 2.0, 0.5], [0.0, 0.5, 1.5]]) * 1e5
        base = three_story
        s = mc.Structure(M, base.K, C=1e-3 * np.asarray(base.K))   # classical
        c = mc.mimsc(s, 1, 1e5, 1e5, 0.1)
        cl = mc.closed_loop(s, c, method="direct")
        P = mc.plant(s)
        Minv = np.linalg.inv(M)
        np.testing.assert_allclose(P.A[3:, :3], -Minv @ np.asarray(base.K), rtol=1e-12)
        np.testing.assert_allclose(cl.A, P.A - P.B[:, :3] @ c.K, rtol=1e-12,
                                   atol=1e-12 * np.abs(P.A).max())
        np.testing.assert_allclose(cl.C[-3:], -c.K, rtol=1e-12)
        ref = mc.closed_loop(s, c, method="interconnect")
        np.testing.assert_allclose(cl.C, ref.C, rtol=1e-12, atol=1e-12 * np.abs(ref.C).max())

    def test_errors(self, designs, six):
        c = designs["MIMSC"]
        with pytest.raises(ValueError, match=r"designed for n=6 DOFs and m=6 actuators, "
                                             r"the structure has n=5, m=5"):
            mc.closed_loop(mc.shear_building(1e5, 1e8, n=5), c)
        with pytest.raises(ValueError, match=r"the structure has n=6, m=2"):
            mc.closed_loop(examples.six_story(actuators=[0, 5]), c)
        with pytest.raises(TypeError, match="controller must be a ModalController"):
            mc.closed_loop(six, c.K)
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure"):
            mc.closed_loop(c, c)
        with pytest.raises(ValueError, match="method must be one of"):
            mc.closed_loop(six, c, method="lyapunov")


def test_unstable_loop_on_another_structure_warns(six):
    """A design applied to a model where it destabilises the loop must say so."""
    import warnings as _w
    from modalctl import StabilityWarning
    nominal = six
    ctrl = mc.mimsc(nominal, 1, 1e5, 1e5, 0.1)
    # The same building with every actuator wired the wrong way round.
    reversed_ = mc.Structure(nominal.M, nominal.K, C=nominal.C, D=-np.eye(6))
    with pytest.warns(StabilityWarning, match="not asymptotically stable"):
        cl = mc.closed_loop(reversed_, ctrl)
    assert np.max(cl.poles().real) > 0
    # On its own design model there is no warning.
    with _w.catch_warnings():
        _w.simplefilter("error", StabilityWarning)
        mc.closed_loop(nominal, ctrl)


def test_dense_routes_return_a_statespace_with_the_loop_interface(six, example2):
    b, c = six, example2
    for method in ("direct", "interconnect", "statespace"):
        cl = mc.closed_loop(b, c, method=method)
        assert isinstance(cl, mc.StateSpaceLoop) and isinstance(cl, mc.ClosedLoop)
        assert isinstance(cl, ct.StateSpace) and cl.modal_model is None
        assert isinstance(cl[["z[5]"], ["ag"]], mc.StateSpaceLoop)
        assert cl.h2_norm("z[5]") == mc.h2_norm_checked(cl[["z[5]"], ["ag"]])


# ---------------------------------------------------------------------------
# output feedback: closed_loop(..., estimator=...)

S0 = 0.0159


def by_hand(structure, controller, estimator):
    """The loop built by hand with control.interconnect, its states named
    P_z[i], P_v[i] (plant) and K_qhat[j], K_dqhat[j] (compensator)."""
    S = estimator.sensors
    n, m = structure.n, structure.m
    outputs = output_names(n, m) + S.labels
    return ct.interconnect([mc.plant(structure, sensors=S, name="P"),
                            mc.output_feedback(controller, estimator, name="K")],
                           inputs=["ag"] + S.noise_labels, outputs=outputs,
                           check_unused=False)


def assert_same_loop(cl, hand):
    """A, B, C, D equal after ordering the hand-built loop's states like cl's."""
    assert cl.input_labels == hand.input_labels and cl.output_labels == hand.output_labels
    names = [label.split("_", 1)[1] for label in hand.state_labels]
    order = [names.index(label) for label in cl.state_labels]
    A = np.asarray(hand.A)[np.ix_(order, order)]
    B, C = np.asarray(hand.B)[order], np.asarray(hand.C)[:, order]
    for x, y, what in ((cl.A, A, "A"), (cl.B, B, "B"), (cl.C, C, "C"), (cl.D, hand.D, "D")):
        y = np.asarray(y)
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-10 * max(np.abs(y).max(), 1e-300),
                                   err_msg=what)


def assert_same_poles(poles, reference, rtol=1e-8):
    """Each reference pole matched one to one, within rtol of the spectral
    radius scaled by 1 / separation for near-repeated poles (a pole at
    distance d from its neighbour is only determined to about eps |A| / d)."""
    poles, reference = np.asarray(poles), np.asarray(reference)
    assert poles.size == reference.size
    radius = np.abs(reference).max()
    unused = list(range(poles.size))
    for i, p in enumerate(reference):
        others = np.delete(reference, i)
        sep = np.min(np.abs(others - p)) if others.size else radius
        tol = rtol * radius * max(1.0, radius * 1e-4 / max(sep, 1e-300))
        k = min(unused, key=lambda j: abs(poles[j] - p))
        assert abs(poles[k] - p) <= tol, f"pole {p} missing (nearest {poles[k]})"
        unused.remove(k)


@pytest.fixture(scope="module")
def estimators(six, irregular, designs):
    c = designs["MIMSC"]
    ci = designs["IMSC irregular"]
    return {
        "MIMSC Kalman a": (six, c, mc.kalman_filter(
            c, mc.sensors(six, ["a[2]", "a[5]"], 1e-5), S0=S0, process_noise=1e-3)),
        "MIMSC Kalman mixed": (six, c, mc.kalman_filter(
            c, mc.sensors(six, ["z[5]", "v[3]", "a[0]"], [1e-8, 1e-7, 1e-5]), S0=S0,
            process_noise=1e-3, extra_modes=[2])),
        "MIMSC modal filter": (six, c, mc.modal_filter(
            c, mc.sensors(six, ["z[5]", "z[2]", "v[5]", "v[2]"], 1e-8))),
        "IMSC Kalman": (irregular, ci, mc.kalman_filter(
            ci, mc.sensors(irregular, ["a[1]", "a[3]", "a[4]"], 1e-5), S0=S0,
            process_noise=1e-3)),
    }


class TestClosedLoopWithEstimator:
    @pytest.mark.parametrize("key", ["MIMSC Kalman a", "MIMSC Kalman mixed",
                                     "MIMSC modal filter", "IMSC Kalman"])
    def test_equals_the_loop_built_by_hand(self, key, estimators):
        s, c, est = estimators[key]
        hand = by_hand(s, c, est)
        for method in ("direct", "interconnect", "statespace", "auto"):
            cl = mc.closed_loop(s, c, estimator=est, method=method)
            assert isinstance(cl, mc.StateSpaceLoop)
            assert_same_loop(cl, hand)
        assert_same_poles(np.linalg.eigvals(np.asarray(cl.A)),
                          np.linalg.eigvals(np.asarray(hand.A)))

    def test_signals(self, estimators):
        s, c, kf = estimators["MIMSC Kalman mixed"]
        cl = mc.closed_loop(s, c, estimator=kf, method="direct")
        assert cl.input_labels == ["ag", "noise[0]", "noise[1]", "noise[2]"]
        assert cl.output_labels == output_names(6, 6) + ["y[0]", "y[1]", "y[2]"]
        assert cl.state_labels == ([f"z[{i}]" for i in range(6)] + [f"v[{i}]" for i in range(6)]
                                   + ["qhat[0]", "qhat[1]", "qhat[2]", "dqhat[0]",
                                      "dqhat[1]", "dqhat[2]"])
        assert cl.name == "MIMSC closed loop with Kalman filter"
        assert mc.closed_loop(s, c, estimator=kf, name="x").name == "x"
        s, c, mf = estimators["MIMSC modal filter"]
        cl = mc.closed_loop(s, c, estimator=mf)
        assert cl.nstates == 12 and cl.input_labels[1:] == ["noise[0]", "noise[1]",
                                                            "noise[2]", "noise[3]"]

    def test_mimsc_loop_is_block_triangular(self, estimators, six):
        """MIMSC (no control spillover), classical damping, the estimator fed the
        applied force: the poles are the designed ones, the error poles and
        the uncontrolled modes' open-loop poles."""
        _, c, kf = estimators["MIMSC Kalman a"]
        cl = mc.closed_loop(six, c, estimator=kf, method="direct")
        mm = c.modal_model
        designed = []
        for j in range(2):
            a = np.array([[0.0, 1.0], [-mm.omega[j] ** 2 - c.g1[j], -mm.two_xi_omega[j] - c.g2[j]]])
            designed += list(np.linalg.eigvals(a))
        expected = np.concatenate([designed, kf.error_poles, open_loop_poles(mm, [2, 3, 4, 5])])
        assert_same_poles(np.linalg.eigvals(np.asarray(cl.A)), expected)

    def test_y_outputs_are_the_sensors(self, estimators):
        s, c, kf = estimators["MIMSC Kalman mixed"]
        cl = mc.closed_loop(s, c, estimator=kf, method="direct")
        for k, channel in enumerate(kf.sensors.channels):
            np.testing.assert_allclose(cl[f"y[{k}]", "ag"].C, cl[channel, "ag"].C, rtol=1e-14)
            np.testing.assert_array_equal(np.ravel(cl[f"y[{k}]", kf.sensors.noise_labels].D)
                                          - np.ravel(cl[channel, kf.sensors.noise_labels].D),
                                          np.eye(3)[k])

    def test_the_loop_implements_the_interface(self, estimators):
        s, c, kf = estimators["MIMSC Kalman a"]
        cl = mc.closed_loop(s, c, estimator=kf)
        assert isinstance(cl, mc.ClosedLoop) and mc.as_closed_loop(cl) is cl
        assert cl.unstable_pole() is None
        sub = cl.select("z[5]", inputs="ag")
        assert sub.input_labels == ["ag"] and sub.output_labels == ["z[5]"]
        assert np.isfinite(cl.h2_norm("z[5]"))

    def test_perturbed_structure(self, six, estimators):
        """The design evaluated on another building of the same size."""
        _, c, kf = estimators["MIMSC Kalman a"]
        stiffer = mc.Structure(six.M, 1.2 * np.asarray(six.K), damping=six.damping, D=six.D)
        cl = mc.closed_loop(stiffer, c, estimator=kf, method="direct")
        assert_same_loop(cl, by_hand(stiffer, c, kf))

    def test_unstable_loop_warns(self, six, estimators):
        _, c, kf = estimators["MIMSC Kalman a"]
        reversed_ = mc.Structure(six.M, six.K, C=six.C, D=-np.eye(6))
        with pytest.warns(mc.StabilityWarning, match=r"the MIMSC closed loop with the Kalman "
                                                     r"filter is not asymptotically stable: "
                                                     r"pole at .* rad/s"):
            cl = mc.closed_loop(reversed_, c, estimator=kf, method="direct")
        assert np.max(np.linalg.eigvals(np.asarray(cl.A)).real) > 0

    def test_errors(self, six, designs, estimators):
        _, c, kf = estimators["MIMSC Kalman a"]
        with pytest.raises(ValueError, match=r"an estimator needs a controller "
                                             r"\(got controller=None\)"):
            mc.closed_loop(six, None, estimator=kf)
        with pytest.raises(ValueError, match="the estimator was built for another controller"):
            mc.closed_loop(six, designs["IMSC"], estimator=kf)
        with pytest.raises(TypeError, match="estimator must be a KalmanFilter or ModalFilter"):
            mc.closed_loop(six, c, estimator=kf.L)
