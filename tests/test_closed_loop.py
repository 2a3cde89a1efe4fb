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
