"""Tests of the structured closed loop (modalctl.modal_closed_loop) and the fast eigensolver.

The structured path is checked against python-control's generic one on the
same models: poles, time histories (control.forced_response), covariances
(scipy's Lyapunov solver on the StateSpace), H2 norms and frequency
responses, to 1e-8 relative, for IMSC and MIMSC with and without spillover.
"""

import importlib
import tracemalloc
import warnings

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sps

import modalctl as mc

# The function modalctl.modal_closed_loop shadows its module's name.
mcl_mod = importlib.import_module("modalctl.loop.modal_closed_loop")
# internal: the kernels and the one modal assembly are checked directly
from modalctl.loop import kernels, modal_assembly as assembly
# internal: reference eigensolutions of the evaluation model
from modalctl.model.eigensolvers import eigh_generalized

RTOL = 1e-8
N_DOF = 48
RNG = np.random.default_rng(20030421)
MASSES = 3.456e5 * (1 + 0.4 * RNG.random(N_DOF))      # non-uniform: IMSC spills over
STIFF = 3.405e8 * (1 + 0.3 * RNG.random(N_DOF))
T = np.arange(0, 8, 0.01)
AG = np.sin(2.7 * T) * np.exp(-0.2 * T) + 0.2 * RNG.standard_normal(T.size)
W = np.logspace(-1, 2.5, 120)
FEW = ("z[47]", "a[47]", "drift[0]", "u[0]")


def building(actuators="floors", masses=MASSES, damping=None):
    return mc.shear_building(masses, STIFF, damping=damping or mc.modal_damping(0.02),
                             actuators=actuators)


@pytest.fixture(scope="module")
def cases():
    """(structure, controller) pairs: IMSC and MIMSC, with and without spillover."""
    full = building()
    few = building(actuators=[0, 12, 24, 36, 47])
    rayleigh = building(damping=mc.rayleigh_damping(0.02))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        return {
            "IMSC D=I": (full, mc.imsc(full, 3, (57.2, 1.0), 2.0)),
            "MIMSC D=I": (full, mc.mimsc(full, 3, 1e5, 1e5, 0.1)),
            "IMSC 5 actuators": (few, mc.imsc(few, 3, (57.2, 1.0), 2.0)),
            "MIMSC 5 actuators": (few, mc.mimsc(few, 3, 1e5, 1e5, 0.1)),
            "IMSC Rayleigh, modes 1,3,5": (rayleigh, mc.imsc(rayleigh, [0, 2, 4],
                                                           (57.2, 1.0), 2.0)),
            "uncontrolled": (full, None),
        }


@pytest.fixture(scope="module")
def pairs(cases):
    """(StateSpace from method='direct', ModalClosedLoop) for every case."""
    return {key: (mc.closed_loop(s, c, method="direct"),
                  mc.closed_loop(s, c, method="modal")) for key, (s, c) in cases.items()}


def rel_err(got, want):
    """Largest error per output row, relative to the row's largest |value|."""
    got, want = np.atleast_2d(got), np.atleast_2d(want)
    scale = np.maximum(np.abs(want).max(axis=-1), 1e-300)
    return float((np.abs(got - want).max(axis=-1) / scale).max())


def freq(system, w, outputs=None):
    """Complex frequency response as an (n_outputs, n_freq) array."""
    resp = system.frequency_response(w) if outputs is None else \
        system.frequency_response(w, outputs)
    return np.asarray(resp.complex).reshape(resp.noutputs, len(w))


def lyapunov_covariance(sys, S0):
    X = sla.solve_continuous_lyapunov(sys.A, -2 * np.pi * S0 * sys.B @ sys.B.T)
    return sys.C @ X @ sys.C.T


KEYS = ["IMSC D=I", "MIMSC D=I", "IMSC 5 actuators", "MIMSC 5 actuators",
        "IMSC Rayleigh, modes 1,3,5", "uncontrolled"]


class TestAgainstStateSpace:
    @pytest.mark.parametrize("key", KEYS)
    def test_poles(self, key, pairs):
        ss, modal = pairs[key]
        want = np.sort_complex(ss.poles())
        got = np.sort_complex(modal.poles())
        assert got.shape == want.shape
        err = np.max(np.abs(got - want)) / np.max(np.abs(want))
        assert err < RTOL, f"{key}: poles differ by {err:.2g} (relative)"

    @pytest.mark.parametrize("key", KEYS)
    def test_time_history_all_outputs(self, key, pairs):
        ss, modal = pairs[key]
        want = ct.forced_response(ss, T, AG).outputs
        got, labels = modal.forced_response(T, AG)
        assert list(labels) == list(ss.output_labels)
        assert rel_err(got, want) < RTOL, f"{key}: {rel_err(got, want):.2g}"

    @pytest.mark.parametrize("key", ["IMSC 5 actuators", "MIMSC D=I"])
    def test_time_history_selected_outputs(self, key, pairs):
        # Few outputs take the Markov-parameter route rather than the states'.
        ss, modal = pairs[key]
        want = ct.forced_response(ss[list(FEW), :], T, AG).outputs
        got, labels = modal.forced_response(T, AG, outputs=FEW)
        assert labels == FEW
        assert rel_err(got, want) < RTOL
        # A time grid not starting at zero: the response starts from rest there.
        got2, _ = modal.forced_response(T + 3.0, AG, outputs=FEW)
        assert rel_err(got2, want) < RTOL
        # Few outputs also take a product route in the frequency domain.
        assert rel_err(freq(modal, W, FEW), freq(ss[list(FEW), :], W)) < RTOL

    @pytest.mark.parametrize("key", KEYS)
    def test_frequency_response(self, key, pairs):
        ss, modal = pairs[key]
        want = ss.frequency_response(W).complex[:, 0, :]
        got = modal.frequency_response(W)
        assert list(got.output_labels) == list(ss.output_labels)
        assert rel_err(got.complex[:, 0, :], want) < RTOL

    @pytest.mark.parametrize("key", KEYS)
    def test_covariance(self, key, pairs):
        ss, modal = pairs[key]
        want = lyapunov_covariance(ss, 0.0159)
        got = modal.covariance(S0=0.0159)
        sd = np.sqrt(np.diag(want))
        live = sd > 0                   # u[j] of the uncontrolled loop is zero
        assert np.all(got[~live] == 0)
        err = np.max(np.abs(got - want)[np.ix_(live, live)] / np.outer(sd[live], sd[live]))
        assert err < RTOL, f"{key}: covariance differs by {err:.2g} of sigma_i sigma_j"
        np.testing.assert_allclose(modal.rms(S0=0.0159), sd, rtol=RTOL)

    @pytest.mark.parametrize("key", KEYS)
    def test_h2(self, key, pairs):
        ss, modal = pairs[key]
        for outs in (["z[47]"], ["drift[0]", "a[47]"], list(ss.output_labels)):
            want = np.sqrt(np.trace(lyapunov_covariance(ss[outs, :], 1 / (2 * np.pi))))
            assert modal.h2_norm(outs) == pytest.approx(want, rel=RTOL)
            assert mc.h2_norm(modal, outs) == pytest.approx(want, rel=RTOL)
            assert mc.h2_norm(ss, outs) == pytest.approx(want, rel=RTOL)

    @pytest.mark.parametrize("key", ["IMSC 5 actuators", "MIMSC D=I"])
    def test_to_statespace(self, key, pairs):
        ss, modal = pairs[key]
        sys = modal.to_statespace()
        assert sys.nstates == 2 * N_DOF and list(sys.output_labels) == list(ss.output_labels)
        assert np.all(sys.D == 0)       # no feed-through with all modes kept
        want = ss.frequency_response(W).complex[:, 0, :]
        assert rel_err(sys.frequency_response(W).complex[:, 0, :], want) < RTOL

    def test_perturbed_structure_is_fully_coupled(self, cases):
        # A design evaluated on another structure reads every mode.
        nominal, c = cases["IMSC 5 actuators"]
        other = building(actuators=[0, 12, 24, 36, 47],
                         masses=MASSES * (1 + 0.05 * RNG.random(N_DOF)))
        ss = mc.closed_loop(other, c, method="direct")
        modal = mc.closed_loop(other, c, method="modal")
        assert modal.coupling == "full" and len(modal.core) == N_DOF
        assert modal.selection_residual > 1e-3
        want = ct.forced_response(ss[list(FEW), :], T, AG).outputs
        assert rel_err(modal.forced_response(T, AG, FEW)[0], want) < RTOL
        assert rel_err(modal.frequency_response(W, FEW).complex[:, 0, :],
                       ss[list(FEW), :].frequency_response(W).complex[:, 0, :]) < RTOL
        assert modal.h2_norm(FEW) == pytest.approx(mc.h2_norm(ss, list(FEW)), rel=RTOL)

    def test_core_absorption(self, cases, monkeypatch):
        # Every uncontrolled mode moved into the dense core gives the same loop.
        s, c = cases["IMSC 5 actuators"]
        ss = mc.closed_loop(s, c, method="direct")
        with mc.config.override(separation_rtol=10.0):
            modal = mc.closed_loop(s, c, method="modal")
        assert modal.coupling == "triangular" and len(modal.core) == N_DOF
        assert rel_err(modal.forced_response(T, AG, FEW)[0],
                       ct.forced_response(ss[list(FEW), :], T, AG).outputs) < RTOL
        assert modal.h2_norm(FEW) == pytest.approx(mc.h2_norm(ss, list(FEW)), rel=RTOL)

    def test_overdamped_modes(self):
        # Strong stiffness-proportional damping: the highest modes are
        # overdamped (xi > 1); the closed forms must not rely on xi < 1.
        s = building(damping=mc.rayleigh_damping(a0=0.05, a1=0.05), actuators=[0, 30])
        c = mc.imsc(s, 2, (57.2, 1.0), 2.0)
        mm = c.modal_model
        assert mm.xi.max() > 1 and mm.xi.min() < 1
        ss = mc.closed_loop(s, c, method="direct")
        modal = mc.closed_loop(s, c, method="modal")
        assert rel_err(modal.forced_response(T, AG, FEW)[0],
                       ct.forced_response(ss[list(FEW), :], T, AG).outputs) < RTOL
        assert modal.h2_norm(FEW) == pytest.approx(mc.h2_norm(ss, list(FEW)), rel=RTOL)


class TestStructure:
    def test_mimsc_with_full_actuation_is_decoupled(self, pairs, cases):
        # MIMSC with D = I: every uncontrolled mode keeps its open-loop poles
        # and the controlled ones get the designed poles (no spillover).
        s, c = cases["MIMSC D=I"]
        modal = pairs["MIMSC D=I"][1]
        mm = c.modal_model
        unc = np.setdiff1d(np.arange(N_DOF), c.modes)
        w, xi = mm.omega[unc], mm.xi[unc]
        open_loop = np.concatenate([-xi * w + 1j * w * np.sqrt(1 - xi ** 2),
                                    -xi * w - 1j * w * np.sqrt(1 - xi ** 2)])
        expected = np.sort_complex(np.concatenate([open_loop, c.closed_loop_poles]))
        np.testing.assert_allclose(np.sort_complex(modal.poles()), expected, rtol=1e-10)
        assert modal.coupling == "triangular" and modal.core == tuple(c.modes)

    def test_imsc_spillover_drives_uncontrolled_modes(self, pairs):
        # With non-uniform masses IMSC forces reach the uncontrolled modes:
        # the uncontrolled response changes although its poles do not.
        imsc = pairs["IMSC D=I"][1]
        unc = pairs["uncontrolled"][1]
        h_c = freq(imsc, [200.0], "z[0]")[0, 0]
        h_u = freq(unc, [200.0], "z[0]")[0, 0]
        assert abs(h_c - h_u) > 1e-6 * abs(h_u)

    def test_static_correction(self, cases):
        # Quasi-statically (omega -> 0) the truncated model with the static
        # correction is exact, also with control; without it it is not.
        for key in ("IMSC 5 actuators", "uncontrolled"):
            s, c = cases[key]
            full = mc.closed_loop(s, c, method="modal")
            corr = mc.closed_loop(s, c, method="modal", n_modes=6)
            raw = mc.closed_loop(s, c, method="modal", n_modes=6, static_correction=False)
            assert corr.truncated and corr.static_correction
            assert raw.truncated and not raw.static_correction
            assert not full.truncated and not full.static_correction
            outs = ["z[47]", "z[10]", "drift[0]", "drift[30]"]
            w0 = [1e-5]   # rad/s: the truncated modes' damping forces vanish
            want, got, bare = (freq(x, w0, outs)[:, 0] for x in (full, corr, raw))
            np.testing.assert_allclose(got, want, rtol=1e-7)
            assert np.max(np.abs(bare - want) / np.abs(want)) > 1e-4
            # The correction is z_trunc = (K^-1 - Phi K*^-1 Phi^T) F: here
            # checked directly for F = -M r (a_g = 1, no control force).
            if c is None:
                mm = corr.modal_model
                F = -(s.M @ s.r)
                static = np.linalg.solve(s.K, F)
                direct = static - mm.Phi @ (mm.Phi.T @ F / mm.k_star)
                # (a small difference of large terms: compared to |K^-1 F|)
                np.testing.assert_allclose(corr._parts["SG"], direct, rtol=0,
                                           atol=1e-10 * np.abs(static).max())

    def test_truncation_converges(self, cases):
        s, c = cases["IMSC D=I"]
        want, _ = mc.closed_loop(s, c, method="modal").forced_response(T, AG, FEW)
        errs = [rel_err(mc.closed_loop(s, c, method="modal", n_modes=N)
                        .forced_response(T, AG, FEW)[0], want) for N in (8, 16, 32)]
        assert errs[0] > errs[1] > errs[2]

    def test_covariance_scales_with_S0(self, pairs):
        modal = pairs["IMSC 5 actuators"][1]
        c1 = modal.covariance(FEW, S0=1.0)
        np.testing.assert_allclose(modal.covariance(FEW, S0=0.25), 0.25 * c1, rtol=1e-13)
        assert np.sqrt(np.trace(c1) / (2 * np.pi)) == pytest.approx(modal.h2_norm(FEW),
                                                                     rel=1e-12)


class TestLargeSparse:
    def test_no_n_by_n_arrays(self):
        # A 5000-DOF sparse shear building: design, evaluation model, time
        # history, H2 and frequency response without any n x n array (one
        # would take 200 MB; tracemalloc sees every numpy allocation).
        n = 5000
        tracemalloc.start()
        try:
            b = mc.shear_building(3.456e5, 3.405e8, n=n, damping=mc.modal_damping(0.02))
            assert sps.issparse(b.D) and b.m == n
            mm = mc.modal_analysis(b, 40)
            ci = mc.imsc(mm, 4, (57.2, 1.0), 2.0)
            cm = mc.mimsc(mm, 4, 1e5, 1e5, 0.1)
            for c in (ci, cm):
                cl = mc.closed_loop(b, c, n_modes=40)     # auto with n_modes: modal
                assert isinstance(cl, mc.ModalClosedLoop) and cl.n_modes == 40
                Y, labels = cl.forced_response(T, AG)
                assert Y.shape == (len(cl.outputs), T.size)
                assert np.isfinite(cl.h2_norm()) and cl.rms(f"z[{n - 1}]", S0=0.0159)[0] > 0
                cl.frequency_response(W, ["z[4999]", "drift[0]"])
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 0.2 * n * n * 8, f"peak {peak / 1e6:.0f} MB"
        assert "K" not in ci.__dict__ and "K" not in cm.__dict__  # m x 2n gain never formed
        assert cl.truncated and cl.static_correction

    def test_large_uniform_building_frequencies(self):
        # Chain eigensolver against the closed form of a uniform shear building.
        n, k, m = 20000, 3.405e8, 3.456e5
        b = mc.shear_building(m, k, n=n)
        mm = mc.modal_analysis(b, 30, normalization="mass")
        j = np.arange(1, 31)
        exact = 4 * k / m * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1))) ** 2
        np.testing.assert_allclose(mm.omega ** 2, exact, rtol=1e-9)
        np.testing.assert_allclose(mm.Phi.T @ (b.M @ mm.Phi), np.eye(30), atol=1e-10)


class TestEigensolver:
    def test_tridiagonal_against_dense(self):
        n = 400
        M = sps.diags(MASSES.repeat(10)[:n])
        kv = np.resize(STIFF, n)
        K = sps.diags([-kv[1:], kv + np.append(kv[1:], 0.0), -kv[1:]], [-1, 0, 1],
                      format="csr")
        lam, phi = eigh_generalized(M, K, 40, method="tridiagonal")
        lam_d, phi_d = sla.eigh(K.toarray(), M.toarray(), subset_by_index=[0, 39])
        np.testing.assert_allclose(lam, lam_d, rtol=1e-10)
        np.testing.assert_allclose(np.abs(np.sum(phi * (M @ phi_d), axis=0)), 1.0,
                                   atol=1e-10)

    def test_tridiagonal_not_a_chain(self):
        # Ground springs at every floor: tridiagonal but not L^T diag(k) L.
        n = 300
        kv = np.resize(STIFF, n)
        K = sps.diags([-kv[1:], kv + np.append(kv[1:], 0.0) + 1e7, -kv[1:]], [-1, 0, 1],
                      format="csr")
        M = sps.diags(np.resize(MASSES, n))
        lam, phi = eigh_generalized(M, K, 20, method="tridiagonal")
        lam_d = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True,
                         subset_by_index=[0, 19])
        np.testing.assert_allclose(lam, lam_d, rtol=1e-10)
        np.testing.assert_allclose(phi.T @ (M @ phi), np.eye(20), atol=1e-12)


class TestH2Norm:
    def test_scipy_route_of_control_norm(self):
        # 60 DOFs (120 states), stable: python-control's scipy route rejects
        # the Gramian; h2_norm gives the Lyapunov value.
        s = mc.shear_building(MASSES[:30].repeat(2), np.resize(STIFF, 60),
                              damping=mc.modal_damping(0.02))
        sys = mc.closed_loop(s, mc.imsc(s, 2, (57.2, 1.0), 2.0), method="direct")
        sys = sys[["z[59]", "drift[0]"], :]
        assert np.all(sys.poles().real < 0)
        P = sla.solve_continuous_lyapunov(sys.A, -sys.B @ sys.B.T)
        want = np.sqrt(np.trace(sys.C @ P @ sys.C.T))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scipy_value = ct.norm(sys, 2, method="scipy")
        if np.isfinite(scipy_value):
            assert scipy_value == pytest.approx(want, rel=1e-6)
        else:
            assert scipy_value == np.inf  # the bug this function works around
        assert mc.h2_norm(sys) == pytest.approx(want, rel=1e-12)
        modal = mc.closed_loop(s, mc.imsc(s, 2, (57.2, 1.0), 2.0), method="modal")
        assert modal.h2_norm(["z[59]", "drift[0]"]) == pytest.approx(want, rel=RTOL)

    def test_special_cases(self):
        assert mc.h2_norm(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0)) == pytest.approx(np.sqrt(0.5))
        assert mc.h2_norm(ct.ss([[-1.0]], [[1.0]], [[1.0]], 1.0)) == np.inf   # feed-through
        assert mc.h2_norm(ct.ss([[1.0]], [[1.0]], [[1.0]], 0)) == np.inf      # unstable
        # Discrete time: sum of squared Markov parameters, 1 + 0.25 + ... = 4/3.
        assert mc.h2_norm(ct.ss([[0.5]], [[1.0]], [[1.0]], 0, dt=1)) == \
            pytest.approx(np.sqrt(4 / 3))
        with pytest.raises(TypeError, match="StateSpace or a ModalClosedLoop"):
            mc.h2_norm(np.eye(2))
        with pytest.raises(ValueError, match="no signal named 'x'"):
            mc.h2_norm(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0, outputs=["y"]), ["x"])


class TestInterface:
    def test_closed_loop_methods(self, cases):
        s, c = cases["IMSC D=I"]
        # auto: at 48 DOFs the modal route is estimated cheaper (route_costs)
        assert isinstance(mc.closed_loop(s, c), mc.ModalClosedLoop)
        assert isinstance(mc.closed_loop(s, c, method="statespace"), ct.StateSpace)
        modal = mc.closed_loop(s, c, method="modal", n_modes=10, outputs="drift")
        assert isinstance(modal, mc.ModalClosedLoop)
        assert modal.outputs == tuple(f"drift[{i}]" for i in range(N_DOF))
        assert modal.output_index("drift[3]") == 3
        assert modal.n_modes == 10 and modal.nstates == 20
        assert modal.input_labels == ["ag"] and modal.noutputs == N_DOF
        text = repr(modal)
        assert "IMSC" in text and "10 of 48 modes" in text and "static correction" in text

    def test_errors(self, cases):
        s, c = cases["IMSC 5 actuators"]
        with pytest.raises(ValueError, match="apply to method='modal' \\(or 'auto'\\) only"):
            mc.closed_loop(s, c, method="direct", n_modes=5)
        with pytest.raises(ValueError, match="leaves out controlled mode 2"):
            mc.closed_loop(s, c, method="modal", n_modes=2)
        with pytest.raises(ValueError, match=r"n_modes must be in 1..48"):
            mc.closed_loop(s, c, method="modal", n_modes=49)
        with pytest.raises(ValueError, match="designed for n=48 DOFs and m=5"):
            mc.closed_loop(cases["IMSC D=I"][0], c, method="modal")
        modal = mc.closed_loop(s, c, method="modal")
        with pytest.raises(ValueError, match="out of range: u has indices 0..4"):
            modal.forced_response(T, AG, outputs="u[5]")
        with pytest.raises(ValueError, match="unknown output 'x\\[1\\]'"):
            modal.frequency_response(W, outputs=["x[1]"])
        with pytest.raises(ValueError, match="not an output of this closed loop"):
            mc.closed_loop(s, c, method="modal", outputs="z").output_index("v[0]")
        with pytest.raises(ValueError, match="equally spaced"):
            modal.forced_response(np.r_[0.0, 0.01, 0.03], np.zeros(3))
        with pytest.raises(ValueError, match="one value per time"):
            modal.forced_response(T, AG[:-1])
        with pytest.raises(ValueError, match="positive, finite frequencies"):
            modal.frequency_response([0.0, 1.0])
        with pytest.raises(ValueError, match="S0 must be positive"):
            modal.covariance(S0=-1.0)
        undamped = mc.shear_building(MASSES, STIFF)
        # the stability policy: covariances raise, the H2 norm is inf
        free = mc.closed_loop(undamped, None, method="modal")
        with pytest.raises(ValueError, match="not asymptotically stable"):
            free.covariance("z[0]", S0=1.0)
        assert free.h2_norm("z[0]") == np.inf

    def test_simulate_duck_typing(self, pairs):
        # modalctl.simulate calls forced_response(t, ag) on non-StateSpace systems.
        from modalctl import band_limited_white_noise
        ss, modal = pairs["MIMSC 5 actuators"]
        gm = band_limited_white_noise(0.0159, 10.0, 4.0, 0.01, seed=1)
        a = mc.simulate(ss, gm)
        b = mc.simulate(modal, gm)
        for name in ("z[47]", "drift[0]", "u[2]"):
            assert rel_err(b.outputs[name], a.outputs[name]) < RTOL


@pytest.fixture(scope="module")
def loop(six):
    return mc.modal_closed_loop(six)


class TestBadInput:
    """Bad arguments of ModalClosedLoop's methods name the argument (issue 10)."""

    def test_forced_response(self, loop):
        t = np.arange(100) * 0.01
        with pytest.raises(TypeError, match=r"^ag must be a 1-D array of real ground "
                                            r"accelerations \(m/s\^2\), one per time in t, "
                                            r"got strings$"):
            loop.forced_response(t, ["a"] * 100)
        with pytest.raises(TypeError, match=r"^t must be a 1-D array of real times \(s\), "
                                            r"got strings$"):
            loop.forced_response(["0.0"] * 100, np.zeros(100))
        with pytest.raises(TypeError, match="ag must be .* got complex numbers"):
            loop.forced_response(t, np.ones(100) * 1j)
        with pytest.raises(TypeError, match=r"ag must be .* got objects \(None\)"):
            loop.forced_response(t, None)
        with pytest.raises(TypeError, match="ag must be .* got booleans"):
            loop.forced_response(t, [True] * 100)
        with pytest.raises(ValueError, match="ag must be .* got a ragged sequence"):
            loop.forced_response(t, [[1.0, 2.0], [3.0]])
        with pytest.raises(ValueError, match="t and ag must be finite"):
            loop.forced_response(t, np.r_[np.inf, np.zeros(99)])
        Y, _ = loop.forced_response(t, list(range(100)), "z[0]")   # integers are fine
        assert Y.shape == (1, 100) and np.all(np.isfinite(Y))

    def test_other_methods(self, loop):
        with pytest.raises(TypeError, match=r"^omega must be an array of real "
                                            r"frequencies \(rad/s\), got strings$"):
            loop.frequency_response(["a", "b"])
        with pytest.raises(TypeError, match="omega must be .* got complex numbers"):
            loop.frequency_response([1j])
        with pytest.raises(TypeError, match="S0 must be a positive number, got True"):
            loop.covariance("z[0]", S0=True)
        with pytest.raises(TypeError, match=r"outputs must be .* \(str\), got b'z'"):
            loop.h2_norm(b"z")
        with pytest.raises(TypeError, match="outputs must be strings"):
            loop.rms([3], S0=0.0159)


def _singular_sparse_chain(n=8, tiny=0.0):
    """A free-free sparse chain (rigid-body mode) that is not a shear building."""
    k = np.random.default_rng(1).uniform(0.5, 2.0, n)
    k[0] = tiny
    L = sps.eye(n) - sps.eye(n, k=-1)
    return mc.Structure(sps.eye(n, format="csr") * 1e3, (L.T @ sps.diags(k) @ L).tocsr(),
                        damping=mc.modal_damping(0.02))


def test_loop_modules_never_touch_warnings_filters():
    """catch_warnings / simplefilter are not thread-safe: the loop layer avoids them."""
    import inspect
    # internal: inspects the loop modules' source
    from modalctl.loop import closed_loop as cl_mod
    from modalctl.loop import plant as plant_mod
    for module in (mcl_mod, cl_mod, plant_mod):
        source = inspect.getsource(module)
        assert "catch_warnings" not in source and "simplefilter" not in source, module


@pytest.mark.parametrize("scale", [1.0, 0.3])
def test_singular_sparse_stiffness(scale):
    """A singular sparse K is found from its factorisation (exactly singular, or
    singular to round-off: a pivot at the level of eps)."""
    s = _singular_sparse_chain()
    s = mc.Structure(s.M, s.K * scale, damping=mc.modal_damping(0.02))
    assert mcl_mod._chain_from_sparse(s.K) is None     # the sparse LU route
    before = list(warnings.filters)
    with pytest.raises(ValueError, match=r"the static correction needs a non-singular "
                                         r"K \(the structure has a rigid-body mode\)"):
        mc.modal_closed_loop(s, None, n_modes=3)
    assert warnings.filters == before
    # Without the correction the truncated loop is built.
    assert mc.modal_closed_loop(s, None, n_modes=3, static_correction=False).truncated


def test_default_modes_by_cost(monkeypatch):
    """All modes where they cost little (exact model), else config "default_modes"."""
    dm, N0 = mcl_mod.default_modes, mc.config.get("default_modes")
    sparse = lambda n: mc.shear_building(1e5, 1e8, n=n, sparse=True,
                                         damping=mc.modal_damping(0.02))
    assert dm(sparse(150), None) == 150
    # The eigensolver is dense for 200 of 799 modes anyway, Lanczos for 200 of 801.
    assert dm(sparse(799), None) == 799
    assert dm(sparse(801), None) == N0
    assert dm(mc.shear_building(1e5, 1e8, n=900), None) == 900     # dense matrices
    assert dm(sparse(3000), None) == N0
    # A controller's modal model holding every mode is reused: all modes, free.
    monkeypatch.setitem(mc.config.defaults, "default_modes", 20)
    b = sparse(100)
    few = mc.mimsc(mc.modal_analysis(b, 5), 3, 1e5, 1e5, 0.1)
    every = mc.mimsc(mc.modal_analysis(b), 3, 1e5, 1e5, 0.1)
    assert dm(b, few) == 20 and dm(b, every) == 100


# ---------------------------------------------------------------------------
# non-classical damping: one assembly with spillover, the full model kept

def _nonclassical(kind):
    """8 DOFs, dampers at every floor, with an explicit non-proportional C.

    ``"damper"``: a viscous damper at the first floor (rank one: every mode
    coupled); ``"pair"``: Phi^T C Phi couples modes 4 and 5 only, so the loop
    has a dense core and independent 2x2 blocks.
    """
    base = mc.shear_building(MASSES[:8], STIFF[:8], damping=mc.modal_damping(0.02))
    C = np.array(base.C)
    if kind == "damper":
        C[0, 0] += 3e6
    else:
        mm = mc.modal_analysis(base, normalization="mass")
        Cm = mm.Phi.T @ C @ mm.Phi
        Cm[4, 5] = Cm[5, 4] = 0.3 * np.sqrt(Cm[4, 4] * Cm[5, 5])
        Mphi = np.asarray(base.M) @ mm.Phi
        C = Mphi @ Cm @ Mphi.T
    with pytest.warns(mc.DampingCouplingWarning):
        s = mc.Structure(base.M, base.K, C=0.5 * (C + C.T), D=base.D)
        c = mc.imsc(s, 2, (57.2, 1.0), 2.0)
    return s, c


@pytest.mark.parametrize("kind", ["damper", "pair"])
def test_nonclassical_damping_equals_the_dense_model(kind):
    """The coupling is kept: the modal loop is the full model, to 1e-8."""
    s, c = _nonclassical(kind)
    ss = mc.closed_loop(s, c, method="direct")
    with pytest.warns(mc.DampingCouplingWarning, match="join its dense core"):
        modal = mc.modal_closed_loop(s, c)
    want = np.sort_complex(ss.poles())
    got = np.sort_complex(modal.poles())
    assert np.max(np.abs(got - want)) / np.max(np.abs(want)) < RTOL
    assert rel_err(freq(modal, W), freq(ss, W)) < RTOL
    few = ["z[7]", "a[7]", "drift[0]", "u[0]"]
    assert rel_err(modal.forced_response(T, AG, few)[0],
                   ct.forced_response(ss[few, :], T, AG).outputs) < RTOL
    assert modal.h2_norm(few) == pytest.approx(mc.h2_norm(ss, few), rel=RTOL)
    assert rel_err(freq(modal.to_statespace(), W), freq(ss, W)) < RTOL
    if kind == "pair":    # controlled modes 0, 1 and the coupled pair 4, 5
        assert sorted(modal.core) == [0, 1, 4, 5] and modal.driven == (2, 3, 6, 7)
    else:
        assert len(modal.core) == 8


def test_nonclassical_damping_below_the_warning_level_is_kept_silently():
    """Coupling between round-off and 1e-3: kept, no DampingCouplingWarning."""
    base = mc.shear_building(MASSES[:8], STIFF[:8], damping=mc.modal_damping(0.02))
    C = np.array(base.C)
    C[0, 0] += 1.0                      # |c_ij| / sqrt(c_ii c_jj) ~ 1e-6
    s = mc.Structure(base.M, base.K, C=C, D=base.D)
    c = mc.imsc(s, 2, (57.2, 1.0), 2.0)
    assert assembly.DAMPING_RTOL < c.modal_model.damping_coupling < 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("error", mc.DampingCouplingWarning)
        modal = mc.modal_closed_loop(s, c)
    assert len(modal.core) == 8
    ss = mc.closed_loop(s, c, method="direct")
    assert rel_err(freq(modal, W), freq(ss, W)) < RTOL


@pytest.mark.parametrize("key", ["IMSC 5 actuators", "MIMSC D=I", "IMSC Rayleigh, modes 1,3,5"])
def test_one_assembly_for_spillover_and_the_loop(key, cases):
    """spillover's matrices are the loop's StateSpace export, bit for bit."""
    # internal: spillover's own matrices, compared with the loop's
    from modalctl.analysis.spillover import modal_closed_loop_matrices
    s, c = cases[key]
    modal = mc.closed_loop(s, c, method="modal")
    A, B = modal_closed_loop_matrices(modal.modal_model, c)
    sys = modal.to_statespace()
    np.testing.assert_array_equal(np.asarray(sys.A), A)
    np.testing.assert_array_equal(np.asarray(sys.B), B)


def test_one_assembly_nonclassical():
    # internal: spillover's own matrices, compared with the loop's
    from modalctl.analysis.spillover import modal_closed_loop_matrices
    s, c = _nonclassical("pair")
    with pytest.warns(mc.DampingCouplingWarning):
        modal = mc.modal_closed_loop(s, c)
    A, B = modal_closed_loop_matrices(c.modal_model, c)
    np.testing.assert_array_equal(np.asarray(modal.to_statespace().A), A)
    ss = mc.closed_loop(s, c, method="direct")
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)),
                               np.sort_complex(ss.poles()), rtol=RTOL)


# ---------------------------------------------------------------------------
# the kernel cache: per loop and exact step

@pytest.fixture
def counted(monkeypatch):
    """Counts the calls of the two discretisation kernels."""
    calls = {"foh": 0, "foh_companion": 0}

    def spy(name, fun):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fun(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(mcl_mod, "_foh", spy("foh", kernels.foh))
    monkeypatch.setattr(mcl_mod, "_foh_companion",
                        spy("foh_companion", kernels.foh_companion))
    return calls


def test_kernel_cache_hit_is_bit_identical(cases, counted):
    s, c = cases["IMSC 5 actuators"]
    loop = mc.modal_closed_loop(s, c)
    assert loop.core and loop.driven            # both kernels are used
    first, _ = loop.forced_response(T, AG, FEW)
    second, _ = loop.forced_response(T, AG, FEW)
    assert counted == {"foh": 1, "foh_companion": 1}
    np.testing.assert_equal(first, second)
    assert np.array_equal(first, second)
    # A new loop recomputes the kernels and gets the same bits.
    fresh, _ = mc.modal_closed_loop(s, c).forced_response(T, AG, FEW)
    assert counted == {"foh": 2, "foh_companion": 2}
    assert np.array_equal(fresh, first)
    # Other outputs, same step: still no recomputation.
    loop.forced_response(T, AG, "z")
    assert counted["foh"] == 2


def test_kernel_cache_compares_dt_exactly_and_is_bounded(cases, counted, monkeypatch):
    s, c = cases["MIMSC D=I"]
    loop = mc.modal_closed_loop(s, c)
    dt = 0.01
    loop.forced_response(np.arange(100) * dt, AG[:100], "z[0]")
    loop.forced_response(np.arange(100) * np.nextafter(dt, 1.0), AG[:100], "z[0]")
    assert counted["foh"] == 2 and len(loop._kernel_cache) == 2   # one bit: a new step
    monkeypatch.setattr(mcl_mod, "KERNEL_CACHE_SIZE", 3)
    for k in range(1, 6):
        loop.forced_response(np.arange(50) * k * 1e-3, AG[:50], "z[0]")
    assert len(loop._kernel_cache) == 3
    calls = counted["foh"]
    loop.forced_response(np.arange(50) * 5e-3, AG[:50], "z[0]")   # most recent: a hit
    assert counted["foh"] == calls
    loop.forced_response(np.arange(50) * 1e-3, AG[:50], "z[0]")   # evicted: recomputed
    assert counted["foh"] == calls + 1
    # The cached arrays are read-only: no caller can corrupt them.
    Ad, _, _ = loop._steps(5e-3)["core"]
    assert not Ad.flags.writeable


def test_kernel_cache_is_thread_safe(cases, counted):
    from concurrent.futures import ThreadPoolExecutor
    s, c = cases["IMSC 5 actuators"]
    loop = mc.modal_closed_loop(s, c)
    grids = [T, np.arange(0, 8, 0.02)]
    want = [mc.modal_closed_loop(s, c).forced_response(t, AG[:t.size], FEW)[0]
            for t in grids]
    base = dict(counted)
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda k: (k % 2, loop.forced_response(
            grids[k % 2], AG[:grids[k % 2].size], FEW)[0]), range(8)))
    for which, Y in got:
        assert np.array_equal(Y, want[which])
    # each step computed exactly once, whatever the interleaving
    assert counted["foh"] - base["foh"] == 2
    assert counted["foh_companion"] - base["foh_companion"] == 2
