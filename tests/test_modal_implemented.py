"""The modal route of loops with an estimator, actuators and a delay (loop/modal_implemented.py).

Independent check: the dense `closed_loop(..., method="direct")` of the same
loop, with every mode kept: its Pade model (``exact_delay=False``) for the
LTI model, its exact delay (the method of steps on the dense 2n-state loop)
for the time responses; and the second-order convergence of the exact delay
as the step is refined.
"""

import numpy as np
import pytest
import scipy.linalg as sla

import modalctl as mc

TAUS = [0.01, 0.02, 0.01, 0.03, 0.01, 0.02]


@pytest.fixture(scope="module")
def design(six):
    c = mc.mimsc(six, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return c, mc.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)


def _pair(six, design, actuator, delay):
    c, kf = design
    kw = dict(estimator=kf, actuator=actuator, delay=delay)
    return (mc.closed_loop(six, c, method="direct", **kw),
            mc.closed_loop(six, c, method="modal", **kw))


def _match(dense_poles, modal_poles):
    """Largest relative distance of each modal pole to its own dense pole; the rest."""
    rest = list(dense_poles)
    err = 0.0
    for z in modal_poles:
        k = int(np.argmin(np.abs(np.array(rest) - z)))
        err = max(err, abs(rest[k] - z) / max(1.0, abs(z)))
        rest.pop(k)
    return err, np.array(rest)


def _inputs(loop, t):
    W = np.zeros((len(loop.input_labels), t.size))
    W[0] = np.sin(7.0 * t) * np.exp(-t)
    W[1:] = 1e-3 * np.random.default_rng(0).standard_normal((W.shape[0] - 1, t.size))
    return W


def _balanced_h2(A, B, C):
    # the dense realization mixes m, m/s and N states: balance before the
    # Lyapunov solve, else its round-off (1e-6 relative here) hides the agreement
    _, (sc, _) = sla.matrix_balance(A, separate=True, permute=False)
    A, B, C = A * (1 / sc)[:, None] * sc[None, :], B / sc[:, None], C * sc[None, :]
    X = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(np.trace(C @ X @ C.T)))


@pytest.mark.parametrize("delay", [None, 0.005])
def test_same_actuator_everywhere_equals_dense(six, design, delay):
    dense, modal = _pair(six, design, mc.first_order_actuator(0.01), delay)
    assert type(modal).__name__ == "ModalImplementedLoop"
    # the bank acts on the R modal commands: MIMSC stays block-triangular
    assert modal.block_coupling == "upstream" and modal.core == (0, 1)
    err, rest = _match(dense.poles(), modal.poles())
    assert err < 1e-8
    # the m - R channels outside range(P) are never excited: their actuator
    # (and Pade) poles are the dense loop's extra, uncontrollable poles
    bank = mc.first_order_actuator(0.01).poles()
    if delay:
        bank = np.concatenate([bank, mc.loop.actuators.delay_bank(delay, 1).poles()])
    assert rest.size == (6 - 2) * bank.size
    assert all(np.min(np.abs(bank - z)) < 1e-6 * abs(z) for z in rest)
    t = np.arange(0, 3, 0.01)
    W = _inputs(dense, t)
    outs = list(dense.output_labels)
    kw = dict(exact_delay=False) if delay else {}
    yd = dense.time_response(t, W, **kw).y
    ym = modal.time_response(t, W, outputs=outs, **kw).y
    scale = np.abs(yd).max(axis=1, keepdims=True)
    assert np.max(np.abs(yd - ym) / scale) < 1e-8
    hs = dense.select(["z", "drift", "u", "u_cmd"], "ag")
    h2 = _balanced_h2(hs.A, hs.B, hs.C)
    assert modal.select(["z", "drift", "u", "u_cmd"], "ag").h2_norm() == \
        pytest.approx(h2, rel=1e-8)


def test_per_actuator_lags_equal_dense(six, design):
    dense, modal = _pair(six, design, mc.first_order_actuator(TAUS), 0.004)
    assert modal.nstates == dense.nstates
    err, rest = _match(dense.poles(), modal.poles())
    assert err < 1e-8 and rest.size == 0
    t = np.arange(0, 2, 0.01)
    W = _inputs(dense, t)
    outs = ["z[5]", "drift[0]", "u[3]", "u_cmd[3]", "y[1]"]
    yd = dense.time_response(t, W, outputs=outs, exact_delay=False).y
    ym = modal.time_response(t, W, outputs=outs, exact_delay=False).y
    assert np.max(np.abs(yd - ym) / np.abs(yd).max(axis=1, keepdims=True)) < 1e-8


def _max_rel(ya, yb):
    """Largest error of a row relative to that row's peak."""
    ya, yb = np.asarray(ya), np.asarray(yb)
    return float(np.max(np.abs(ya - yb) / np.abs(yb).max(axis=1, keepdims=True)))


@pytest.mark.parametrize("taus", [0.01, TAUS])
@pytest.mark.parametrize("delay, substeps", [(0.005, None), (0.0123, None), (0.0123, 3)])
def test_exact_delay_equals_the_dense_delayed_loop(six, design, taus, delay, substeps):
    # 0.005 s: two internal steps per record step, no split; 0.0123 s: the
    # step split at the delay fraction 0.23 (0.69 with three substeps)
    dense, modal = _pair(six, design, mc.first_order_actuator(taus), delay)
    assert type(dense).__name__ == "DelayedLoop"
    t = np.arange(0, 2, 0.01)
    W = _inputs(dense, t)
    outs = list(dense.output_labels)
    yd = dense.time_response(t, W, substeps=substeps).y
    ym = modal.time_response(t, W, outputs=outs, substeps=substeps).y
    assert _max_rel(ym, yd) < 1e-9
    # the exact delay, not the Pade model (which both routes keep for the poles)
    pade = modal.time_response(t, W, outputs=outs, exact_delay=False).y
    assert _max_rel(pade, yd) > 1e-5
    assert modal.delay_approximation == "Pade order 5"
    # simulate takes the exact delay
    gm = mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=0)
    rd = mc.simulate(dense, gm, noise_seed=4)
    rm = mc.simulate(modal, gm, noise_seed=4)
    assert _max_rel(rm.y, rd.y[[outs.index(s) for s in rm.labels]]) < 1e-9


def test_exact_delay_converges_at_second_order(six, design):
    # the delayed command is held linear between the internal nodes: the
    # error falls 4x per halving of the internal step
    c, kf = design
    loop = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01),
                          delay=0.031, method="modal")
    t = np.arange(0, 1.5, 0.02)
    W = np.zeros((3, t.size))
    W[0] = 3.0 * np.sin(7.0 * t) * np.exp(-t)
    outs = ["z[5]", "drift[0]", "u[0]", "u_cmd[1]"]
    y = {p: loop.time_response(t, W, outputs=outs, substeps=p).y for p in (1, 2, 4, 32)}
    err = [_max_rel(y[p], y[32]) for p in (1, 2, 4)]
    assert 3.0 < err[0] / err[1] < 5.5 and 3.0 < err[1] / err[2] < 5.5
    with pytest.raises(ValueError, match="substeps must make the step at most the delay"):
        mc.closed_loop(six, c, estimator=kf, delay=0.005, method="modal").time_response(
            t, W, substeps=1)


def test_batch_and_study_rows_equal_simulate(six, design):
    pytest.importorskip("pandas")
    c, kf = design
    loop = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01),
                          delay=0.0123, method="modal")
    t = np.arange(0, 2, 0.01)
    U = np.random.default_rng(2).standard_normal((3, 3, t.size)) * np.array(
        [[1.0], [1e-3], [1e-3]])
    outs = ["z[5]", "drift", "u", "u_cmd[0]", "y"]
    batch = mc.batch_time_response(loop, t, U, outs)
    for r in range(U.shape[0]):
        one = loop.time_response(t, U[r], outs)
        assert tuple(one.output_labels) == batch.output_labels
        assert _max_rel(batch.outputs[r], one.y) < 1e-12
    opts = mc.StudyOptions(sensors=["a[2]", "a[5]"], sensor_noise=1e-5, S0=0.0159,
                           process_noise=1e-3, actuator=0.01, delay=0.0123,
                           method="modal")
    gms = [mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=k) for k in range(2)]
    df = mc.study(six, {"MIMSC": c}, gms, options=opts, noise_seed=3)
    rows = df[df.design == "MIMSC"]
    assert len(rows) == 2
    for row in rows.itertuples():
        built = opts.loop(six, c)
        assert type(built).__name__ == "ModalImplementedLoop"
        res = mc.simulate(built, gms[row.motion_index], noise_seed=mc.analysis.study.
                          run_noise_seed(3, row.motion_index, row.sample))
        for key, value in (("peak_drift", np.max(res.peak_of("drift"))),
                           ("peak_force", np.max(np.abs(res.control_forces)))):
            assert getattr(row, key) == pytest.approx(value, rel=1e-10), key


def test_outputs_and_states(six, design):
    _, modal = _pair(six, design, mc.first_order_actuator(0.01), 0.005)
    assert modal.output_labels[-8:-2] == [f"u_cmd[{j}]" for j in range(6)]
    assert modal.resolve_outputs("u_cmd") == tuple(f"u_cmd[{j}]" for j in range(6))
    with pytest.raises(ValueError, match="u_cmd has indices 0..5"):
        modal.resolve_outputs("u_cmd[6]")
    assert modal.delay_approximation == "Pade order 5"
    assert len(modal.state_labels) == modal.nstates
    assert modal.state_labels[-1] == f"xa[{2 - 1}]"
    # simulate drives it as any loop
    gm = mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=0)
    r = mc.simulate(modal, gm)
    assert np.all(np.isfinite(r.group("u")))


def test_auto_picks_modal_above_the_dense_limit(six, design):
    c, kf = design
    with mc.config.override(interconnect_limit=5):
        loop = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01))
    assert type(loop).__name__ == "ModalImplementedLoop"
    # small n: the dense route stays the default
    loop = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01))
    assert type(loop).__name__ != "ModalImplementedLoop"


def test_truncated_modes_with_static_correction(six, design):
    c, kf = design
    full = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01),
                          method="modal")
    cut = mc.closed_loop(six, c, estimator=kf, actuator=mc.first_order_actuator(0.01),
                         n_modes=4)
    assert cut.n_modes == 4 and cut.truncated
    h_full = full.select(["drift"], "ag").h2_norm()
    h_cut = cut.select(["drift"], "ag").h2_norm()
    assert h_cut == pytest.approx(h_full, rel=0.05)
