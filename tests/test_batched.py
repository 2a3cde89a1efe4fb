"""The batched kernel: run r of a batch equals the loop's own time response."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import modalctl
from modalctl.loop.batched import batch_statistics

T = np.arange(300) * 0.01
OUTS = ["z[-1]", "drift", "u"]


def _check(loop, U, outputs=None, tol=1e-10):
    r = modalctl.batch_time_response(loop, T, U, outputs)
    assert isinstance(r, modalctl.BatchResponse)
    assert r.outputs.shape[0] == U.shape[0] and r.outputs.shape[2] == T.size
    for k in range(U.shape[0]):
        u = U[k, 0] if U.shape[1] == 1 else U[k]
        ref = loop.time_response(T, u, outputs)
        y = np.asarray(ref.y).reshape(len(ref.output_labels), T.size)
        assert tuple(ref.output_labels) == r.output_labels
        scale = max(np.max(np.abs(y)), 1e-300)
        assert np.max(np.abs(r.outputs[k] - y)) <= tol * scale
    return r


def _inputs(loop, runs, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((runs, len(loop.input_labels), T.size))


@pytest.fixture(scope="module")
def six():
    b = modalctl.examples.six_story()
    return b, modalctl.mimsc(b, 1, 1e5, 1e5, 0.1), modalctl.imsc(b, 2, np.eye(2), 1e-2)


@pytest.mark.parametrize("method", ["direct", "modal"])
@pytest.mark.parametrize("design", [0, 1, 2])
def test_state_feedback_loops_match_their_time_response(six, method, design):
    b, c1, c2 = six
    c = (None, c1, c2)[design]
    loop = modalctl.closed_loop(b, c, method=method)
    _check(loop, _inputs(loop, 4), ["z[5]", "drift", "a[5]", "u"])


def test_all_outputs_and_two_dimensional_inputs(six):
    b, c, _ = six
    loop = modalctl.closed_loop(b, c)
    U = _inputs(loop, 3)
    r = modalctl.batch_time_response(loop, T, U[:, 0, :])
    assert r.output_labels == tuple(loop.output_labels)
    _check(loop, U)


@pytest.mark.parametrize("method", ["direct", "modal"])
def test_output_feedback_loops_with_noise_inputs(six, method):
    b, _, _ = six
    c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    loop = modalctl.closed_loop(b, c, estimator=kf, method=method)
    assert len(loop.input_labels) == 3
    _check(loop, _inputs(loop, 3), ["z[5]", "u", "y"])


def test_modal_implemented_loop(six):
    b, _, _ = six
    c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    S = modalctl.sensors(b, ["a[2]", "a[5]"], 1e-5)
    kf = modalctl.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    loop = modalctl.closed_loop(b, c, estimator=kf, method="modal",
                                actuator=modalctl.first_order_actuator(0.01))
    assert type(loop).__name__ == "ModalImplementedLoop"
    _check(loop, _inputs(loop, 2), ["z[5]", "u", "u_cmd"])


def test_delayed_and_sampled_loops_use_their_own_time_response(six):
    b, c, _ = six
    delayed = modalctl.closed_loop(b, c, delay=0.01)
    _check(delayed, _inputs(delayed, 2), ["z[5]", "u"], tol=1e-12)
    sampled = modalctl.closed_loop(b, c, sample_time=0.01)
    _check(sampled, _inputs(sampled, 2), ["z[5]", "u"], tol=1e-12)


def test_bad_inputs_are_refused(six):
    b, c, _ = six
    loop = modalctl.closed_loop(b, c)
    with pytest.raises(ValueError, match="inputs must have shape"):
        modalctl.batch_time_response(loop, T, np.zeros((2, 2, T.size)))
    with pytest.raises(ValueError, match="finite"):
        modalctl.batch_time_response(loop, T, np.full((1, 1, T.size), np.nan))


@settings(max_examples=12, deadline=None)
@given(n=st.integers(2, 5), m_frac=st.floats(0.3, 1.0), R=st.integers(1, 2),
       seed=st.integers(0, 10_000), method=st.sampled_from(["direct", "modal"]),
       kind=st.sampled_from(["imsc", "mimsc"]))
def test_random_shear_buildings(n, m_frac, R, seed, method, kind):
    rng = np.random.default_rng(seed)
    mass = rng.uniform(0.5e5, 2e5, n)
    stiff = rng.uniform(0.5e8, 2e8, n)
    b = modalctl.shear_building(mass, stiff, damping=modalctl.modal_damping(0.02))
    R = min(R, n)
    c = (modalctl.mimsc(b, R, 1e5, 1e5, 0.1) if kind == "mimsc"
         else modalctl.imsc(b, R, np.eye(2), 1e-2, allocation="mass"))
    loop = modalctl.closed_loop(b, c, method=method)
    _check(loop, _inputs(loop, 3, seed), ["z", "drift", "a", "u"])


def test_feedthrough_and_static_systems():
    import control as ct
    sys = modalctl.as_closed_loop(ct.ss([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.0, 1.0]],
                                        [[1.0, 1.0]], [[0.5, -2.0]],
                                        inputs=["ag", "w"]))
    _check(sys, _inputs(sys, 3))
    static = modalctl.as_closed_loop(ct.ss(np.zeros((0, 0)), np.zeros((0, 1)),
                                           np.zeros((2, 0)), [[2.0], [-1.0]]))
    _check(static, _inputs(static, 2))


def test_a_loop_without_batch_response_runs_one_response_per_run(six):
    b, c, _ = six
    cl = modalctl.closed_loop(b, c)

    class Plain:            # only the loop interface's time_response
        input_labels = ["ag"]

        def time_response(self, t, inputs, outputs=None):
            return cl.time_response(t, inputs, outputs)

    U = _inputs(cl, 2)
    r = modalctl.batch_time_response(Plain(), T, U, ["z[5]"])
    ref = modalctl.batch_time_response(cl, T, U, ["z[5]"])
    assert r.output_labels == ("z[5]",) and r.time_saturated is None
    np.testing.assert_allclose(r.outputs, ref.outputs, rtol=0, atol=1e-10 * np.abs(
        ref.outputs).max())


# batch_statistics: the reduced kernel of the studies (the StateSpaceLoop path) and
# the reduction of batch_time_response (every other loop) give the same numbers.

def _check_statistics(loop, U, outputs=None, t=T, tol=1e-10):
    s = batch_statistics(loop, t, U, outputs)
    for k in range(U.shape[0]):
        u = U[k, 0] if U.shape[1] == 1 else U[k]
        ref = loop.time_response(t, u, outputs)
        y = np.asarray(ref.y).reshape(len(ref.output_labels), t.size)
        assert tuple(ref.output_labels) == s.output_labels
        peak = np.max(np.abs(y), axis=1)
        ms = np.mean(y * y, axis=1)
        assert np.all(np.abs(s.peak[k] - peak) <= tol * max(peak.max(), 1e-300))
        assert np.all(np.abs(s.mean_square[k] - ms) <= tol * max(ms.max(), 1e-300))
    return s


@pytest.mark.parametrize("method", ["direct", "modal"])
@pytest.mark.parametrize("nt", [2, 7, 8, 9, 300])
def test_batch_statistics_match_the_time_responses(six, method, nt):
    b, c, _ = six
    loop = modalctl.closed_loop(b, c, method=method)
    t = np.arange(nt) * 0.01
    U = np.random.default_rng(nt).standard_normal((5, 1, nt))
    s = _check_statistics(loop, U, ["z[5]", "drift", "a[5]", "u"], t)
    assert s.peak.shape == (5, 14) and s.time_saturated is None


def test_batch_statistics_of_feedthrough_static_and_plain_loops(six):
    import control as ct
    sys = modalctl.as_closed_loop(ct.ss([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.0, 1.0]],
                                        [[1.0, 1.0]], [[0.5, -2.0]],
                                        inputs=["ag", "w"]))
    _check_statistics(sys, _inputs(sys, 3))
    static = modalctl.as_closed_loop(ct.ss(np.zeros((0, 0)), np.zeros((0, 1)),
                                           np.zeros((2, 0)), [[2.0], [-1.0]]))
    _check_statistics(static, _inputs(static, 2))
    b, c, _ = six
    cl = modalctl.closed_loop(b, c)

    class Plain:            # only the loop interface's time_response (the fallback)
        input_labels = ["ag"]

        def time_response(self, t, inputs, outputs=None):
            return cl.time_response(t, inputs, outputs)

    _check_statistics(Plain(), _inputs(cl, 3), ["z[5]", "u"])
    empty = batch_statistics(cl, T, np.zeros((0, 1, T.size)), ["z[5]"])
    assert empty.peak.shape == (0, 1) and empty.mean_square.shape == (0, 1)


@settings(max_examples=15, deadline=None)
@given(nt=st.integers(2, 60), block=st.integers(1, 12), runs=st.integers(1, 6),
       ni=st.integers(1, 2), seed=st.integers(0, 1000))
def test_propagate_batch_statistics_reduce_propagate_batch(nt, block, runs, ni, seed):
    # internal on purpose: the block size and the chunking are free parameters
    from modalctl.loop.batched import propagate_batch, propagate_batch_statistics
    from modalctl.loop.kernels import DenseStep
    rng = np.random.default_rng(seed)
    nx, k = 4, 3
    Ad = 0.3 * rng.standard_normal((nx, nx))
    B0, B1 = rng.standard_normal((nx, ni)), rng.standard_normal((nx, ni))
    C, D = rng.standard_normal((k, nx)), rng.standard_normal((k, ni))
    U = rng.standard_normal((runs, ni, nt))
    Y = propagate_batch(DenseStep(Ad), B0, B1, C, U, D=D)
    peak, ms = propagate_batch_statistics(DenseStep(Ad), B0, B1, C, U, block=block, D=D)
    scale = np.abs(Y).max()
    np.testing.assert_allclose(peak, np.abs(Y).max(axis=2), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(ms, np.mean(Y * Y, axis=2), rtol=0, atol=1e-12 * scale ** 2)


def test_batch_statistics_of_a_statespace_loop_use_the_reduced_kernel(six, monkeypatch):
    # internal on purpose: the study's speed rests on this dispatch
    from modalctl.loop import batched
    b, c, _ = six
    calls = []
    real = batched.statespace_batch_statistics
    monkeypatch.setattr(batched, "statespace_batch_statistics",
                        lambda *a: calls.append(1) or real(*a))
    batch_statistics(modalctl.closed_loop(b, c, method="direct"), T, _inputs_n(2))
    assert calls == [1]
    batch_statistics(modalctl.closed_loop(b, c, method="modal"), T, _inputs_n(2))
    assert calls == [1]


def _inputs_n(runs):
    return np.random.default_rng(1).standard_normal((runs, 1, T.size))


@pytest.fixture(scope="module")
def truncated():
    # 120 sparse DOFs, 40 evaluation modes with the static correction; the
    # controller designed on the nominal chain acts on a perturbed sample
    # (every mode coupled: one dense core) and on the nominal one (triangular)
    b = modalctl.shear_building(3.456e5, 3.405e8, n=120, sparse=True,
                                damping=modalctl.rayleigh_damping(0.02))
    c = modalctl.mimsc(b, 3, 1e5, 1e5, 0.1)
    sample = modalctl.uncertainty(stiffness=0.05, samples=1, seed=0).sample(b, 0)
    return b, c, sample


@pytest.mark.filterwarnings("ignore::modalctl.OverdampedModeWarning")
@pytest.mark.parametrize("which", ["nominal", "sample", "uncontrolled"])
def test_modal_statistics_in_output_chunks_match_the_time_responses(truncated, which,
                                                                    monkeypatch):
    # internal on purpose: chunks of 7 outputs x 1 run, so that groups of
    # outputs (drifts, forces, velocities, accelerations) split across chunks
    from modalctl.loop import batched
    b, c, sample = truncated
    structure = sample if which == "sample" else b
    loop = modalctl.closed_loop(structure, None if which == "uncontrolled" else c,
                                method="modal", n_modes=40)
    assert loop.truncated and batched.statistics_in_output_chunks(loop)
    assert loop.coupling == {"nominal": "triangular", "sample": "full",
                             "uncontrolled": "none"}[which]
    monkeypatch.setattr(batched, "_MODAL_CHUNK_BYTES", 7 * 8 * T.size)
    outputs = ["z[119]", "drift", "v[3]", "a[119]", "a[0]", "u"]
    U = _inputs_n(3)
    s = batch_statistics(loop, T, U, outputs)
    assert s.output_labels == loop.resolve_outputs(outputs)
    kind = np.array([name.split("[")[0] for name in s.output_labels])
    for k in range(U.shape[0]):
        ref = loop.time_response(T, U[k, 0], outputs)
        y = np.asarray(ref.y).reshape(len(s.output_labels), T.size)
        peak, ms = np.max(np.abs(y), axis=1), np.mean(y * y, axis=1)
        for name in set(kind):     # each signal kind to 1e-10 of its own scale
            on = kind == name
            np.testing.assert_allclose(s.peak[k, on], peak[on], rtol=0,
                                       atol=1e-10 * max(peak[on].max(), 1e-300))
            np.testing.assert_allclose(s.mean_square[k, on], ms[on], rtol=0,
                                       atol=1e-10 * max(ms[on].max(), 1e-300))
    assert (s.peak[:, kind == "drift"] > 0).all()
    forces = s.peak[:, kind == "u"]
    assert (forces == 0).all() and not np.signbit(forces).any() if which == "uncontrolled" \
        else (forces > 0).all()


def test_only_linear_state_feedback_modal_loops_take_the_chunked_statistics(six):
    from modalctl.loop.batched import statistics_in_output_chunks
    b, c, _ = six
    assert statistics_in_output_chunks(modalctl.closed_loop(b, c, method="modal"))
    assert not statistics_in_output_chunks(modalctl.closed_loop(b, c, method="direct"))
    est = modalctl.kalman_filter(c, modalctl.sensors(b, ["a[5]"], 1e-6), S0=0.0159)
    assert not statistics_in_output_chunks(
        modalctl.closed_loop(b, c, estimator=est, method="modal"))
    assert not statistics_in_output_chunks(
        modalctl.closed_loop(b, c, method="modal", force_limit=1e4))


def test_zero_and_proportional_output_rows_are_simulated_once():
    from modalctl.loop.batched import propagate_batch, propagate_batch_statistics
    # internal: which rows the reduced kernel simulates is its own business
    from modalctl.loop.batched import _output_sources
    from modalctl.loop.kernels import DenseStep
    rng = np.random.default_rng(4)
    nx, ni, nt = 5, 1, 90
    Ad = 0.3 * rng.standard_normal((nx, nx))
    B0, B1 = rng.standard_normal((nx, ni)), rng.standard_normal((nx, ni))
    g = rng.standard_normal(nx)
    # rows: a, 0, -3 g, b, 2.5 g (u = -K x of one mode), a + tiny (not a multiple)
    a, bb = rng.standard_normal(nx), rng.standard_normal(nx)
    C = np.vstack([a, np.zeros(nx), -3 * g, bb, 2.5 * g, a + 1e-9 * bb])
    D = np.zeros((6, ni))
    D[0] = 0.5
    D[5] = 0.5
    keep, source, factor = _output_sources(C, D)
    np.testing.assert_array_equal(keep, [0, 2, 3, 5])
    assert factor[1] == 0.0 and keep[source[4]] == 2
    np.testing.assert_allclose(factor[4], -2.5 / 3, rtol=1e-15)
    U = rng.standard_normal((3, ni, nt))
    Y = propagate_batch(DenseStep(Ad), B0, B1, C, U, D=D)
    peak, ms = propagate_batch_statistics(DenseStep(Ad), B0, B1, C, U, D=D)
    scale = np.abs(Y).max()
    np.testing.assert_allclose(peak, np.abs(Y).max(axis=2), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(ms, np.mean(Y * Y, axis=2), rtol=0, atol=1e-12 * scale ** 2)
    assert np.all(peak[:, 1] == 0) and not np.signbit(peak[:, 1]).any()
    zero = propagate_batch_statistics(DenseStep(Ad), B0, B1, np.zeros((2, nx)), U)
    assert all(np.all(z == 0) and z.shape == (3, 2) for z in zero)


def test_reduced_kernel_runs_do_not_depend_on_their_batch(six):
    # the study's rows must not depend on its batch partition (bit for bit)
    from modalctl.loop.batched import statespace_batch_statistics
    b, c, _ = six
    ss = modalctl.closed_loop(b, c, method="direct").to_statespace(["z[5]", "drift", "u"])
    U = np.random.default_rng(5).standard_normal((37, 1, T.size))
    whole = statespace_batch_statistics(ss.A, ss.B, ss.C, ss.D, T, U)
    for part in (slice(0, 1), slice(5, 6), slice(3, 20), slice(16, 33), slice(36, 37)):
        peak, ms = statespace_batch_statistics(ss.A, ss.B, ss.C, ss.D, T, U[part])
        np.testing.assert_array_equal(peak, whole[0][part])
        np.testing.assert_array_equal(ms, whole[1][part])
