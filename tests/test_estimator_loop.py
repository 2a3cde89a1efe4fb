"""The modal route of closed loops with an estimator (loop/modal_estimator_loop.py).

Every modal loop with all modes kept is checked against the dense loop of
``closed_loop(..., method="direct")`` and against one built by hand with
`control.interconnect` (independent of modalctl's assembly): poles, time
responses with sensor noise, frequency responses, covariances and H2 norms.
The cases cover the three couplings of the modal route: MIMSC with D = I
(every uncontrolled mode upstream of the estimator, block triangular),
IMSC on non-uniform floor masses (every mode in the dense core) and an
unobserved, driven mode (downstream).
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
import scipy.linalg as sla
from matplotlib.figure import Figure
from scipy.optimize import linear_sum_assignment

import modalctl as mc
from modalctl.loop.closed_loop import route_costs  # internal: the route's cost model

S0 = 0.0159
MASSES = 3e5 * (1 + 0.5 * np.sin(np.arange(8)))


def _case(kind: str):
    if kind == "mimsc":
        b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(b, ["a[2]", "a[5]", "a[7]"], 1e-5)
    elif kind == "modal filter":
        b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(b, ["z[3]", "z[7]", "drift[0]", "v[3]", "v[7]"], 1e-8)
        return b, c, S, mc.modal_filter(c, S)
    elif kind == "imsc":
        b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mc.SpilloverWarning)
            c = mc.imsc(b, 2, (100.0, 1.0), 1.0)
        S = mc.sensors(b, ["a[2]", "a[5]", "a[7]"], 1e-5)
    else:   # a sensor at the node of mode 1 and one actuator: mode 1 driven, unseen
        b = mc.shear_building(3e5, 3.4e8, n=4, damping=mc.modal_damping(0.02),
                              actuators=[3])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mc.SpilloverWarning)
            c = mc.imsc(b, 1, (100.0, 1.0), 1.0)
        S = mc.sensors(b, ["z[2]", "v[2]"], 1e-8)
    kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    return b, c, S, kf


@pytest.fixture(scope="module", params=["mimsc", "imsc", "downstream", "modal filter"])
def case(request):
    b, c, S, kf = _case(request.param)
    dense = mc.closed_loop(b, c, estimator=kf, method="direct")
    modal = mc.closed_loop(b, c, estimator=kf, method="modal")
    return request.param, b, c, S, kf, dense, modal


def match_poles(got, want):
    """Pole errors after an optimal matching, and tolerances scaled by separation.

    A pole at a distance delta from its nearest neighbour is sensitive to
    round-off as 1/delta: the tolerance is 1e-8 |p|max plus a backward error
    of 1e-13 |p|max^2 / delta.
    """
    got, want = np.asarray(got), np.asarray(want)
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - want[None, :]))
    err = np.abs(got[rows] - want[cols])
    scale = np.abs(want).max()
    gap = np.abs(want[:, None] - want[None, :]) + np.diag(np.full(want.size, np.inf))
    sep = np.maximum(gap.min(axis=1), 1e-300)[cols]
    return err, 1e-8 * scale + 1e-13 * scale ** 2 / sep


def interconnected(b, c, kf):
    """The loop built by hand with python-control (no modalctl assembly)."""
    S = kf.sensors
    P = mc.plant(b, sensors=S)
    K = mc.output_feedback(c, kf)
    outs = list(P.output_labels[:4 * b.n]) + [f"u[{j}]" for j in range(b.m)] + S.labels
    return ct.interconnect([P, K], inputs=["ag"] + S.noise_labels, outputs=outs,
                           check_unused=False)


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def test_couplings(case):
    kind, b, c, S, kf, dense, modal = case
    assert isinstance(modal, mc.ModalClosedLoop)
    if kind in ("mimsc", "modal filter"):
        # MIMSC with D = I: no control spillover (checked first, relative),
        # so the loop is block triangular with the controlled modes in the core.
        W = (modal.modal_model.Phi.T @ (b.D @ c.P)) / modal.modal_model.m_star[:, None]
        unc = [j for j in range(b.n) if j not in c.modes]
        assert np.linalg.norm(W[unc]) <= 1e-12 * np.linalg.norm(W[list(c.modes)])
        assert (modal.coupling, modal.block_coupling) == ("triangular", "upstream")
        assert modal.core == tuple(c.modes)
    elif kind == "modal filter":
        b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
        S = mc.sensors(b, ["z[3]", "z[7]", "drift[0]", "v[3]", "v[7]"], 1e-8)
        return b, c, S, mc.modal_filter(c, S)
    elif kind == "imsc":
        assert modal.coupling == "full" and modal.core == tuple(range(b.n))
    else:
        assert (modal.block_coupling, modal.driven) == ("downstream", (1,))
    assert modal.nstates == dense.nstates == 2 * b.n + kf.n_states
    assert modal.input_labels == dense.input_labels == ["ag"] + S.noise_labels
    assert list(modal.outputs) == list(dense.output_labels)


def test_poles(case):
    kind, b, c, S, kf, dense, modal = case
    want = np.linalg.eigvals(interconnected(b, c, kf).A)
    for got in (modal.poles(), modal.to_statespace().poles(), dense.poles()):
        err, tol = match_poles(got, want)
        assert np.all(err <= tol)
    assert modal.unstable_pole() is None


def test_time_response_with_noise(case):
    kind, b, c, S, kf, dense, modal = case
    t = np.arange(0, 4, 0.01)
    ag = np.sin(3 * t) * np.exp(-0.2 * t)
    noise = S.noise_samples(t.size, 0.01, seed=4)
    U = np.vstack([ag, noise])
    want = ct.forced_response(interconnected(b, c, kf), t, U).y
    Y, labels = modal.forced_response(t, ag, noise=noise)
    assert labels == modal.outputs
    assert rel(Y, want) < 1e-8
    resp = modal.time_response(t, U)
    assert resp.y.shape == want.shape and rel(resp.y, want) < 1e-8
    # the rows of each output group separately (forces dwarf displacements)
    for group in ("z", "a", "y"):
        rows = [k for k, s in enumerate(labels) if s.startswith(group + "[")]
        assert rel(Y[rows], want[rows]) < 1e-8


def test_frequency_response(case):
    kind, b, c, S, kf, dense, modal = case
    w = np.logspace(0, 2.5, 40)
    want = dense.frequency_response(w).complex
    got = modal.frequency_response(w, list(dense.output_labels)).complex
    assert got.shape == want.shape == (dense.noutputs, dense.ninputs, w.size)
    for group in ("z", "a", "u", "y"):
        rows = [k for k, s in enumerate(dense.output_labels) if s.startswith(group + "[")]
        assert rel(got[rows], want[rows]) < 1e-8


def test_covariance_and_h2(case):
    kind, b, c, S, kf, dense, modal = case
    outs = [f"z[{b.n - 1}]", f"a[{b.n - 1}]", "drift[0]", "u[0]"]
    sub = dense[outs, :]
    intensity = np.diag(np.concatenate([[2 * np.pi * S0], 2 * np.pi * S.noise]))
    X = sla.solve_continuous_lyapunov(sub.A, -sub.B @ intensity @ sub.B.T)
    want = sub.C @ X @ sub.C.T
    got = modal.covariance(outs, S0=S0)
    d = np.sqrt(np.diag(want))
    assert np.max(np.abs(got - want) / np.outer(d, d)) < 1e-8
    assert np.allclose(modal.rms(outs, S0=S0), d, rtol=1e-8)
    for o in outs:
        assert modal.h2_norm([o]) == pytest.approx(dense.h2_norm([o]), rel=1e-8)
    assert modal.select(outs, "ag").h2_norm() == pytest.approx(
        dense.select(outs, "ag").h2_norm(), rel=1e-8)
    # a measurement has the noise as feed-through: no H2 norm, as control.norm
    assert modal.h2_norm(["y[0]"]) == dense.h2_norm(["y[0]"]) == np.inf
    assert np.isfinite(modal.select(["y[0]"], "ag").h2_norm())


def test_to_statespace_equals_dense(case):
    kind, b, c, S, kf, dense, modal = case
    ss = modal.to_statespace(["z", "y"])
    sub = dense.select(["z", "y"])
    assert ss.input_labels == sub.input_labels and ss.output_labels == sub.output_labels
    assert ss.state_labels[2 * b.n:] == (kf.state_labels if kf.n_states else [])
    w = np.logspace(0, 2, 20)
    assert rel(ct.frequency_response(ss, w).complex,
               ct.frequency_response(sub, w).complex) < 1e-8
    assert np.allclose(ss.D, sub.D, atol=1e-12)


def test_select_inputs(case):
    kind, b, c, S, kf, dense, modal = case
    part = modal.select(["z[0]", "y[1]"], inputs=["noise[1]", "ag"])
    assert part.input_labels == ["ag", "noise[1]"] and part.outputs == ("z[0]", "y[1]")
    w = np.array([3.0, 30.0])
    want = dense.select(["z[0]", "y[1]"], ["ag", "noise[1]"]).frequency_response(w).complex
    assert rel(part.frequency_response(w).complex, want) < 1e-8
    with pytest.raises(ValueError, match="no signal named 'noise\\[7\\]'"):
        modal.select("z[0]", "noise[7]")


def test_truncated_modes():
    b = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    kf = mc.kalman_filter(c, mc.sensors(b, ["a[7]", "z[7]"], 1e-6), S0=S0,
                          process_noise=1e-3)
    # a modal filter from displacement sensors that read the truncated modes'
    # static response to u: the loop solves v = G F y for v (its u also reads
    # the truncated modes' velocities, which have no static correction: the
    # displacement outputs are compared)
    mf = mc.modal_filter(c, mc.sensors(b, ["z[3]", "z[7]", "v[3]", "v[7]"], 1e-8))
    w = np.logspace(-1, 0.5, 10)              # well below the truncated modes
    for est, outs in ((kf, ["z[7]", "drift[0]", "y[1]"]), (mf, ["z[7]", "drift[0]", "y[0]"])):
        full = mc.closed_loop(b, c, estimator=est, method="modal")
        H = full.select(outs, "ag").frequency_response(w).complex
        errors = []
        for corr in (True, False):
            cut = mc.closed_loop(b, c, estimator=est, method="modal", n_modes=4,
                                 static_correction=corr)
            assert cut.truncated and cut.n_modes == 4 and cut.nstates == 8 + est.n_states
            errors.append(rel(cut.select(outs, "ag").frequency_response(w).complex, H))
        assert errors[0] < 1e-3 and errors[0] < errors[1] / 10


def test_route_choice():
    b, c, S, kf = _case("mimsc")
    assert isinstance(mc.closed_loop(b, c, estimator=kf), mc.StateSpaceLoop)
    assert isinstance(mc.closed_loop(b, c, estimator=kf, outputs="z"), mc.ModalClosedLoop)
    big = mc.shear_building(3.456e5, 3.405e8, n=200, damping=mc.modal_damping(0.02))
    cb = mc.mimsc(big, 10, 1e5, 1e5, 0.1)
    kb = mc.kalman_filter(cb, mc.sensors(big, ["a[99]", "a[199]"], 1e-6), S0=S0,
                          process_noise=1e-3)
    cost = route_costs(big, cb, estimator=kb)
    assert cost["dense"][0] > 10 * cost["modal"][0]
    loop = mc.closed_loop(big, cb, estimator=kb)
    assert isinstance(loop, mc.ModalClosedLoop) and not loop.truncated
    small = route_costs(b, c, estimator=kf)
    assert small["dense"][0] < small["modal"][0]


def test_modal_filter_feeds_the_noise_through(six):
    # A static estimator: u (and the accelerations) read the sensor noise
    # directly, so their H2 norm from the noise is infinite on both routes.
    c = mc.mimsc(six, 1, 1e5, 1e5, 0.1)
    mf = mc.modal_filter(c, mc.sensors(six, ["z[5]", "v[5]"], 1e-8))
    dense = mc.closed_loop(six, c, estimator=mf)
    assert isinstance(dense, mc.StateSpaceLoop)          # small: the dense route
    modal = mc.closed_loop(six, c, estimator=mf, method="modal")
    assert modal.nstates == dense.nstates == 12
    assert modal.h2_norm("u[0]") == dense.h2_norm("u[0]") == np.inf
    assert modal.select("u[0]", "ag").h2_norm() == pytest.approx(
        dense.select("u[0]", "ag").h2_norm(), rel=1e-8)
    D = modal.to_statespace("u[0]").D
    assert np.allclose(D, dense.select("u[0]").D, rtol=1e-10, atol=0) and np.any(D[:, 1:])


def test_unstable_loop_warns():
    # IMSC with strong gains, accelerometers on non-uniform floors: control
    # and observation spillover destabilise it (both routes say so).
    b = mc.shear_building(3e5 * (1 + 0.5 * np.sin(np.arange(10))), 3.4e8,
                          damping=mc.modal_damping(0.02))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.SpilloverWarning)
        c = mc.imsc(b, 3, (1e3, 1.0), 2.0)
    kf = mc.kalman_filter(c, mc.sensors(b, ["a[2]", "a[5]", "a[9]"], 1e-5), S0=S0,
                          process_noise=1e-3)
    with pytest.warns(mc.StabilityWarning, match="with the Kalman filter is not") as rec:
        loop = mc.closed_loop(b, c, estimator=kf, method="modal")
    assert rec[0].filename == __file__
    assert loop.unstable_pole().real > 0
    assert loop.h2_norm("z[9]") == np.inf
    with pytest.raises(ValueError, match="not asymptotically stable"):
        loop.covariance("z[9]", S0=S0)


def test_errors():
    b, c, S, kf = _case("mimsc")
    loop = mc.closed_loop(b, c, estimator=kf, method="modal")
    t = np.arange(0, 1, 0.01)
    with pytest.raises(ValueError, match=r"noise must be finite, of shape \(3, 100\)"):
        loop.forced_response(t, np.zeros(t.size), noise=np.zeros((2, t.size)))
    with pytest.raises(ValueError, match="y has indices 0..2"):
        loop.resolve_outputs("y[3]")
    with pytest.raises(ValueError, match=r"inputs must have shape \(4, 100\)"):
        loop.time_response(t, np.zeros(t.size))
    assert loop.resolve_outputs(["y", "u[1]"]) == ("y[0]", "y[1]", "y[2]", "u[1]")


# ----------------------------------------------------------------------
# simulate with sensor noise
# ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def six_loops(six):
    c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    kf = mc.kalman_filter(c, S, S0=S0, process_noise=1e-3)
    gm = mc.band_limited_white_noise(S0, 10.0, 4.0, 0.01, seed=0)
    return (c, S, gm, mc.closed_loop(six, c, estimator=kf, method="direct"),
            mc.closed_loop(six, c, estimator=kf, method="modal"))


def test_simulate_noise_is_seeded(six_loops):
    c, S, gm, dense, modal = six_loops
    r1, r2 = mc.simulate(dense, gm), mc.simulate(modal, gm)
    assert r1.labels[-2:] == ("y[0]", "y[1]")
    assert r1.input_labels == ["ag", "noise[0]", "noise[1]"]
    noise = S.noise_samples(gm.time.size, 0.01, seed=0)
    assert np.array_equal(r1.inputs["noise[1]"], noise[1])
    assert np.array_equal(r2.inputs["noise[0]"], noise[0])
    assert rel(r2.y, r1.y) < 1e-8
    again = mc.simulate(modal, gm, noise_seed=0)
    assert np.array_equal(again.y, r2.y)
    other = mc.simulate(modal, gm, noise_seed=1)
    assert not np.allclose(other.signals["y[0]"], r2.signals["y[0]"])


def test_simulate_without_noise(six_loops, six):
    c, S, gm, dense, modal = six_loops
    quiet = mc.simulate(modal, gm, noise_seed=None)
    assert not np.any(quiet.inputs["noise[0]"])
    # without noise the measurement is the channel it measures
    assert np.allclose(quiet.signals["y[1]"], quiet.signals["a[5]"], rtol=0, atol=1e-12)
    assert rel(mc.simulate(dense, gm, noise_seed=None).y, quiet.y) < 1e-8
    # a selection keeps the sensors (dense) and the chosen noise inputs
    part = dense.select(["z[5]", "y[1]"], ["ag", "noise[1]"])
    r = mc.simulate(part, gm)
    assert r.input_labels == ["ag", "noise[1]"]
    assert np.array_equal(r.inputs["noise[1]"],
                          S.noise_samples(gm.time.size, 0.01, seed=0)[1])
    # python-control's own copy has no sensors to draw noise from
    bare = ct.ss(dense)
    with pytest.raises(ValueError, match="no sensors to draw the noise from"):
        mc.simulate(bare, gm)
    assert mc.simulate(bare, gm, noise_seed=None).n_samples == gm.time.size


# ----------------------------------------------------------------------
# the frequency-domain tables take the estimator loops
# ----------------------------------------------------------------------
def test_frequency_tables(six_loops):
    c, S, gm, dense, modal = six_loops
    outs = ["z[5]", "a[5]", "drift[0]", "u[0]", "y[0]"]
    loops = {"dense": dense.select(outs, "ag"), "modal": modal.select(outs, "ag")}
    table = mc.h2_table(loops, outs, S0=S0)
    assert table.value("dense", "z[5]") == pytest.approx(table.value("modal", "z[5]"),
                                                         rel=1e-8)
    assert table.value("modal", "y[0]") == pytest.approx(table.value("dense", "y[0]"),
                                                         rel=1e-8)
    cp = mc.bode_comparison(loops, ["z[5]", "y[0]"], ax=Figure().subplots(2, 1, squeeze=False))
    assert len(cp.lines[0, 0]) == 2
    cp = mc.pole_zero_comparison({"dense": dense, "modal": modal}, "z[5]",
                                 ax=Figure().subplots())
    assert cp.axes.shape == (1, 1)
    cp = mc.singular_values_comparison(loops, "z", ax=Figure().subplots())
    assert cp.axes.shape == (1, 1)
    # the loops themselves: the comparisons take them from ag alone
    raw = mc.h2_table({"dense": dense, "modal": modal}, outs, S0=S0)
    assert np.allclose(raw.h2, table.h2, rtol=1e-10)
    cp = mc.bode_comparison({"dense": dense, "modal": modal}, ["z[5]", "y[0]"],
                            ax=Figure().subplots(2, 1, squeeze=False))
    assert np.asarray(cp.axes).shape == (2, 1)
    for loop in (dense, modal):
        damping = mc.modal_damping_table(loop, c)
        assert np.allclose(damping.wn[:2], c.closed_loop_omega, rtol=1e-8)
        assert np.allclose(damping.zeta[:2], c.closed_loop_xi, rtol=1e-8)
    assert mc.h2_norm_checked(modal.select("z[5]", "ag")) == pytest.approx(
        mc.h2_norm_checked(dense.select("z[5]", "ag")), rel=1e-8)


def test_nonclassical_damping_and_model_error():
    """Coupled damping joins the core; a design on a nominal model still matches."""
    nominal = mc.shear_building(MASSES, 3.4e8, damping=mc.modal_damping(0.02))
    M, K = np.asarray(nominal.M), np.asarray(nominal.K)
    C = 0.05 * M + 2e-4 * K
    C[0, 0] += 2e6                               # a damper at the first floor
    real = mc.shear_building(MASSES * 1.05, 3.4e8, damping=C)
    c = mc.mimsc(nominal, 2, 1e5, 1e5, 0.1)
    kf = mc.kalman_filter(c, mc.sensors(nominal, ["a[3]", "a[7]"], 1e-5), S0=S0,
                          process_noise=1e-3)
    with pytest.warns(mc.DampingCouplingWarning):
        modal = mc.closed_loop(real, c, estimator=kf, method="modal")
    dense = mc.closed_loop(real, c, estimator=kf, method="direct")
    assert len(modal.core) > 2
    err, tol = match_poles(modal.poles(), dense.poles())
    assert np.all(err <= tol)
    t = np.arange(0, 3, 0.01)
    ag = np.sin(5 * t)
    noise = kf.sensors.noise_samples(t.size, 0.01, seed=2)
    want = ct.forced_response(dense, t, np.vstack([ag, noise])).y
    Y, _ = modal.forced_response(t, ag, list(dense.output_labels), noise=noise)
    rows = [k for k, s in enumerate(dense.output_labels) if s[0] in "zay"]
    assert rel(Y[rows], want[rows]) < 1e-8


def test_mixed_chain_joins_the_core():
    # internal: the split of the modes, on synthetic terms (one mode upstream,
    # one downstream, a third in the core): the smaller group joins the core.
    from modalctl.loop.modal_estimator_loop import _split  # internal: split rule
    k = 2
    parts = dict(a=np.array([4.0, 9.0, 16.0]), c=np.array([0.1, 0.2, 0.3]),
                 gamma=np.ones(3), Cd=None, W=np.array([[1.0], [0.0], [0.5]]),
                 Vq=np.zeros((1, 3)), Vv=np.zeros((1, 3)), Vx=np.array([[1.0, 0.5]]),
                 Vg=np.zeros(1), Vn=np.zeros((1, 1)),
                 Oq=np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]), Ov=np.zeros((k, 3)),
                 Ax=-np.eye(k), Og=np.zeros(k), On=np.ones((k, 1)))
    out = _split(parts)
    # mode 0 both ways (core), mode 1 upstream, mode 2 downstream: a tie,
    # the downstream one joins
    assert list(out["core_idx"]) == [0, 2] and out["block_coupling"] == "upstream"
    assert out["F"].shape == (1, 2 * 2 + k, 2)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(n=st.integers(3, 7), R=st.integers(1, 2), seed=st.integers(0, 2 ** 16))
def test_mimsc_loops_match_dense_on_random_buildings(n, R, seed):
    """MIMSC, D = I, classical damping: block triangular and equal to the dense loop."""
    rng = np.random.default_rng(seed)
    b = mc.shear_building(rng.uniform(1e5, 5e5, n), rng.uniform(1e8, 5e8, n),
                          damping=mc.modal_damping(0.02))
    c = mc.mimsc(b, R, 1e5, 1e5, 0.1)
    floors = sorted(rng.choice(n, size=min(n, R + 1), replace=False))
    kf = mc.kalman_filter(c, mc.sensors(b, [f"a[{i}]" for i in floors], 1e-5), S0=S0,
                          process_noise=1e-3)
    modal = mc.closed_loop(b, c, estimator=kf, method="modal")
    dense = mc.closed_loop(b, c, estimator=kf, method="direct")
    assert modal.core == tuple(c.modes) and modal.block_coupling in ("upstream", "none")
    err, tol = match_poles(modal.poles(), dense.poles())
    assert np.all(err <= tol)
    w = np.array([0.5, 5.0, 50.0])
    outs = [f"z[{n - 1}]", "u[0]", "y[0]"]
    assert rel(modal.frequency_response(w, outs).complex,
               dense.select(outs).frequency_response(w).complex) < 1e-8
