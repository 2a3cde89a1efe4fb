"""The modal route of saturated loops (ModalSaturatedLoop, loop/modal_implemented.py).

Independent check: the dense `SaturatedLoop` of the same loop (every mode
kept), without a delay by the same fixed-step scheme, with one by the
dense method of steps (the command clipped, then delayed exactly).
"""

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

import modalctl as mc

GM = mc.band_limited_white_noise(0.0159, 10.0, 3.0, 0.01, seed=0)
ACT = mc.first_order_actuator(0.01)


@pytest.fixture(scope="module")
def design(six):
    return mc.mimsc(six, 2, 1e5, 1e5, 0.1)


@pytest.fixture(scope="module")
def kf(six, design):
    S = mc.sensors(six, ["a[2]", "a[5]"], 1e-5)
    return mc.kalman_filter(design, S, S0=0.0159, process_noise=1e-3)


def _max_rel(a, b):
    """Largest error of a row relative to that row's peak (rows named alike)."""
    la, lb = list(a.labels), list(b.labels)
    Ya, Yb = np.asarray(a.y), np.asarray(b.y)
    return max(np.abs(Ya[la.index(s)] - Yb[lb.index(s)]).max()
               / max(np.abs(Yb[lb.index(s)]).max(), 1e-300) for s in la if s in lb)


@pytest.mark.parametrize("actuator", [ACT, None])
def test_modal_equals_dense(six, design, kf, actuator):
    kw = dict(estimator=kf, force_limit=3e4)
    if actuator is not None:
        kw["actuator"] = actuator
    dense = mc.closed_loop(six, design, method="direct", **kw)
    modal = mc.closed_loop(six, design, method="modal", **kw)
    assert isinstance(modal, mc.ModalSaturatedLoop) and not modal.is_linear
    rd, rm = mc.simulate(dense, GM), mc.simulate(modal, GM)
    assert rm.time_saturated.max() > 0.5
    assert _max_rel(rm, rd) < 1e-9
    np.testing.assert_allclose(rm.time_saturated, rd.time_saturated, atol=1e-9)


@pytest.mark.parametrize("actuator", [ACT, None])
@pytest.mark.parametrize("delay", [0.005, 0.0123])
def test_delay_equals_the_dense_saturated_loop(six, design, kf, actuator, delay):
    kw = dict(estimator=kf, force_limit=3e4, delay=delay)
    if actuator is not None:
        kw["actuator"] = actuator
    dense = mc.closed_loop(six, design, method="direct", **kw)
    modal = mc.closed_loop(six, design, method="modal", **kw)
    assert isinstance(modal, mc.ModalSaturatedLoop) and dense.delay == modal.delay
    rd, rm = mc.simulate(dense, GM, noise_seed=2), mc.simulate(modal, GM, noise_seed=2)
    assert rm.time_saturated.max() > 0.5
    assert _max_rel(rm, rd) < 1e-9                 # the exact delay on both
    np.testing.assert_allclose(rm.time_saturated, rd.time_saturated, atol=1e-9)
    if actuator is not None:                       # a first-order lag of clipped values
        assert np.abs(rm.group("u")).max() <= 3e4 * (1 + 1e-9)


def test_delay_with_a_high_limit_equals_the_linear_modal_loop(six, design, kf):
    lin = mc.closed_loop(six, design, estimator=kf, actuator=ACT, delay=0.005,
                         method="modal")
    sat = mc.closed_loop(six, design, estimator=kf, actuator=ACT, delay=0.005,
                         force_limit=1e9, method="modal")
    assert sat.linear.delay_approximation == "Pade order 5"      # in the poles
    assert _max_rel(mc.simulate(sat, GM), mc.simulate(lin, GM)) < 1e-9
    low = mc.closed_loop(six, design, estimator=kf, actuator=ACT, delay=0.005,
                         force_limit=3e4, method="modal")
    r = mc.simulate(low, GM)
    assert r.time_saturated.max() > 0.5
    assert np.abs(r.group("u")).max() <= 3e4 * (1 + 1e-9)        # the lags projected


@pytest.mark.parametrize("delay", [None, 0.005])
def test_batch_equals_single_runs(six, design, kf, delay):
    loop = mc.closed_loop(six, design, estimator=kf, actuator=ACT, force_limit=3e4,
                          delay=delay, method="modal")
    rng = np.random.default_rng(1)
    W = np.zeros((2, 3, GM.time.size))
    W[:, 0] = GM.acceleration * np.array([[1.0], [1.7]])
    W[:, 1:] = 1e-3 * rng.normal(size=(2, 2, GM.time.size))
    batch = loop.batch_response(GM.time, W, outputs=["z[5]", "u_cmd", "y"])
    assert batch.outputs.shape == (2, 9, GM.time.size)
    assert batch.time_saturated.shape == (2, 6)
    for r in range(2):
        one = loop.time_response(GM.time, W[r], outputs=["z[5]", "u_cmd", "y"])
        y = np.asarray(one.y)
        scale = np.abs(y).max(axis=1, keepdims=True)
        assert np.all(np.abs(batch.outputs[r] - y) <= 1e-10 * scale)
        np.testing.assert_allclose(batch.time_saturated[r], one.time_saturated)


def test_interface_of_the_unsaturated_loop(six, design, kf):
    loop = mc.closed_loop(six, design, estimator=kf, actuator=ACT, force_limit=3e4,
                          method="modal")
    assert isinstance(loop, mc.ClosedLoop)
    for call in (loop.poles, lambda: loop.select("z[5]", "ag").h2_norm(),
                 lambda: loop.frequency_response([1.0, 2.0], outputs="z[5]"),
                 loop.to_statespace):
        with pytest.warns(mc.SaturationWarning, match="without its force limits"):
            call()
    assert loop.unstable_pole() is None
    sub = loop.select(["z[5]"], "ag")
    assert sub.input_labels == ["ag"] and sub.output_labels == ["z[5]"]
    full = loop.time_response(GM.time, np.vstack([GM.acceleration,
                                                  np.zeros((2, GM.time.size))]))
    part = sub.time_response(GM.time, GM.acceleration)
    np.testing.assert_allclose(np.asarray(part.y)[0],
                               np.asarray(full.y)[full.output_labels.index("z[5]")],
                               rtol=0, atol=1e-12 * np.abs(part.y).max())
    with pytest.warns(mc.SaturationWarning):
        assert mc.h2_norm(sub) == pytest.approx(sub.linear.h2_norm(), rel=1e-12)


def test_auto_takes_the_modal_route_for_large_models():
    b = mc.shear_building(3.456e5, 3.4e8, n=120, damping=mc.modal_damping(0.02))
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(b, ["a[59]", "a[119]"], 1e-6)
    kf = mc.kalman_filter(c, S, S0=0.0159, process_noise=1e-3)
    loop = mc.closed_loop(b, c, estimator=kf, actuator=ACT, force_limit=1e5)
    assert isinstance(loop, mc.ModalSaturatedLoop)
    assert loop.n_modes == 120 and loop.modal_model is not None


@pytest.mark.parametrize("kw", [dict(actuator=ACT), dict(actuator=ACT, delay=0.005), {}])
def test_full_state_feedback_on_the_modal_route_equals_dense(six, design, kw):
    dense = mc.closed_loop(six, design, method="direct", force_limit=3e4, **kw)
    modal = mc.closed_loop(six, design, method="modal", force_limit=3e4, **kw)
    assert isinstance(modal, mc.SaturatedLoop) and modal.modal_model is not None
    assert modal.n_modes == 6 and not modal.truncated
    rd, rm = mc.simulate(dense, GM), mc.simulate(modal, GM)
    assert rm.time_saturated.max() > 0.5 and list(rm.labels) == list(rd.labels)
    assert _max_rel(rm, rd) < 1e-9                 # the exact delay on both
    with pytest.warns(mc.SaturationWarning):
        np.testing.assert_allclose(np.sort_complex(modal.poles()),
                                   np.sort_complex(dense.linear.poles()), rtol=1e-8)


def test_truncated_full_state_modal_loop():
    b = mc.shear_building(3.456e5, 3.4e8, n=120, damping=mc.modal_damping(0.02))
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    loop = mc.closed_loop(b, c, actuator=ACT, force_limit=1e5, n_modes=30,
                          outputs=["z[119]", "u[0]"])
    assert loop.truncated and loop.n_modes == 30
    assert loop.output_labels == ["z[119]", "u[0]"] + [f"u_cmd[{j}]" for j in range(120)]
    with pytest.warns(mc.ModeTruncationWarning):       # 30 modes reach 3.7 Hz only
        r = mc.simulate(loop, GM)
    assert r.time_saturated.shape == (120,) and np.all(np.isfinite(r.y))


@pytest.mark.parametrize("delay", [None, 0.005])
def test_full_state_with_actuators_on_the_modal_route_is_the_dense_loop(six, design, delay):
    # no estimator, no force limit: the linear loop on the modal states
    modal = mc.closed_loop(six, design, actuator=ACT, delay=delay, method="modal")
    dense = mc.closed_loop(six, design, actuator=ACT, delay=delay, method="direct")
    assert type(modal) is type(dense)
    np.testing.assert_allclose(np.sort_complex(modal.poles()),
                               np.sort_complex(dense.poles()), rtol=1e-8)
    rm, rd = mc.simulate(modal, GM), mc.simulate(dense, GM)
    for s in ("z[5]", "drift[0]", "a[5]", "u[0]", "u_cmd[0]"):
        peak = np.max(np.abs(rd.outputs[s]))
        np.testing.assert_allclose(rm.outputs[s], rd.outputs[s], atol=1e-9 * peak)


def test_full_state_with_actuators_takes_the_modal_route_above_the_limit():
    b = mc.shear_building(3.456e5, 3.4e8, n=120, damping=mc.modal_damping(0.02))
    c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    loop = mc.closed_loop(b, c, actuator=ACT, outputs=["z[119]", "u[0]"])
    assert loop.nstates == 2 * 120 + 120     # the modal states and the actuators
    assert loop.state_labels[:2] == ["q[0]", "q[1]"]       # (the dense loop's: z[i])
    r = mc.simulate(loop, GM)
    assert np.all(np.isfinite(r.y))


def test_highest_mode_below_the_excitation_band_warns():
    b = mc.shear_building(1e5, 4e8, n=40, damping=mc.modal_damping(0.02))
    gm = mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)
    few = mc.closed_loop(b, method="modal", n_modes=5)
    top = few.modal_model.omega.max()
    with pytest.warns(mc.ModeTruncationWarning, match=r"\(5 modes\) is at "
                      + f"{top:.4g}" + r" rad/s .*keep more modes"):
        mc.simulate(few, gm)
    # the band: 99 % of the record's energy lies below about 10 Hz
    from modalctl.analysis.simulate import excitation_band
    assert 0.9 * 2 * np.pi * 10 < excitation_band(gm) <= 2 * np.pi * 10.5
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", mc.ModeTruncationWarning)
        mc.simulate(mc.closed_loop(b, method="modal"), gm)           # all modes
        enough = mc.closed_loop(b, method="modal", n_modes=35)       # above the band
        assert enough.modal_model.omega.max() > excitation_band(gm)
        mc.simulate(enough, gm)
        slow = mc.band_limited_white_noise(0.0159, 0.2, 20.0, 0.01, seed=0)
        if few.modal_model.omega.max() > excitation_band(slow):
            mc.simulate(few, slow)


# ----------------------------------------------------------------------
# a modal filter on the modal route (implemented.modal_filter_loop)
# ----------------------------------------------------------------------
# a user's actuator with feed-through (D = 2): the command reads the applied
# force at once only through a truncated model's static correction
LEAD = ct.tf([0.02, 1.0], [0.01, 1.0])
SENSOR_SETS = {"z, v": ["z[2]", "z[5]", "v[2]", "v[5]"],
               "drift, z, v": ["drift[0]", "drift[3]", "z[5]", "v[1]", "v[5]"]}


@pytest.fixture(scope="module", params=list(SENSOR_SETS))
def mf(request, six, design):
    return mc.modal_filter(design, mc.sensors(six, SENSOR_SETS[request.param], 1e-8))


def _same_poles(got, want, rtol=1e-8):
    """Each pole of `got` within rtol of its own pole of `want` (repeated
    Pade poles of the m channels make a sorted comparison unreliable)."""
    rest = list(np.asarray(want, dtype=complex))
    assert len(got) == len(rest)
    for z in np.asarray(got, dtype=complex):
        k = int(np.argmin(np.abs(np.array(rest) - z)))
        assert abs(rest.pop(k) - z) <= rtol * max(1.0, abs(z)), z


@pytest.mark.parametrize("actuator, delay, limit", [
    (ACT, None, None), (ACT, 0.005, None), (ACT, None, 3e4), (ACT, 0.005, 3e4),
    (None, 0.005, None), (None, None, 3e4), (None, 0.005, 3e4),
    (LEAD, None, None), (LEAD, 0.005, 3e4)])
def test_modal_filter_on_the_modal_route_equals_dense(six, design, mf, actuator, delay,
                                                      limit):
    kw = dict(estimator=mf, actuator=actuator, delay=delay, force_limit=limit)
    dense = mc.closed_loop(six, design, method="direct", **kw)
    modal = mc.closed_loop(six, design, method="modal", **kw)
    assert type(modal) is type(dense) and modal.input_labels == dense.input_labels
    if limit is not None:
        assert modal.modal_model is not None and modal.n_modes == 6
        assert not modal.truncated
    lin_m = modal.linear if limit is not None else modal
    lin_d = dense.linear if limit is not None else dense
    assert lin_m.state_labels[:2] == ["q[0]", "q[1]"]
    _same_poles(lin_m.poles(), lin_d.poles())
    rd, rm = mc.simulate(dense, GM, noise_seed=4), mc.simulate(modal, GM, noise_seed=4)
    assert list(rm.labels) == list(rd.labels)
    assert _max_rel(rm, rd) < 1e-9            # the exact delay and clipping on both
    if limit is not None:
        assert rm.time_saturated.max() > 0.5
        np.testing.assert_allclose(rm.time_saturated, rd.time_saturated, atol=1e-9)


def _balanced(sys):
    """(A, B, C, D) balanced: the loops mix m, m/s, N and Pade states (cond(A)
    ~ 1e14), and python-control's own resolvent then keeps ~5 digits only."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    _, (sc, _) = sla.matrix_balance(A, separate=True, permute=False)
    return A / sc[:, None] * sc[None, :], B / sc[:, None], C * sc[None, :], D


def test_modal_filter_frequency_response_and_h2_equal_dense(six, design, mf):
    kw = dict(estimator=mf, actuator=ACT, delay=0.005)
    dense = mc.closed_loop(six, design, method="direct", **kw)
    modal = mc.closed_loop(six, design, method="modal", **kw)
    out = ["z[5]", "drift[0]", "u[1]", "u_cmd[1]", "y[0]"]
    resp = []
    for loop in (dense, modal):
        A, B, C, D = _balanced(loop.to_statespace(out))
        resp.append(np.stack([C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
                              for w in (0.5, 7.0, 30.0, 200.0)]))
    # each output relative to its largest gain (frequencies x inputs)
    err = np.abs(resp[1] - resp[0]).max(axis=(0, 2)) / np.abs(resp[0]).max(axis=(0, 2))
    assert err.max() < 1e-9
    # python-control's response, by its own (less accurate) resolvent
    fm = modal.frequency_response([7.0], outputs=out).complex[..., 0]
    np.testing.assert_allclose(fm, resp[0][1], rtol=1e-3, atol=1e-3 * np.abs(fm).max())
    h2 = []
    for loop in (dense, modal):
        A, B, C, _ = _balanced(loop.select(["z[5]", "u[0]"], "ag"))
        X = sla.solve_continuous_lyapunov(A, -B @ B.T)
        h2.append(np.sqrt(np.trace(C @ X @ C.T)))
    assert h2[1] == pytest.approx(h2[0], rel=1e-9)


def test_modal_filter_outputs_on_the_modal_route(six, design, mf):
    out = ["z[5]", "u_cmd[1]", "y[0]", "u"]
    for kw in (dict(actuator=ACT), dict(delay=0.005), dict(actuator=ACT, force_limit=3e4)):
        loop = mc.closed_loop(six, design, estimator=mf, method="modal", outputs=out, **kw)
        labels = ["z[5]", "u_cmd[1]", "y[0]"] + [f"u[{j}]" for j in range(6)]
        assert loop.output_labels == labels
        full = mc.closed_loop(six, design, estimator=mf, method="modal", **kw)
        W = np.vstack([GM.acceleration, 1e-4 * np.sin(np.outer(np.arange(1, mf.sensors.p
                                                                       + 1), GM.time))])
        r, ref = loop.time_response(GM.time, W), full.time_response(GM.time, W)
        for k, s in enumerate(labels):
            row = np.asarray(ref.y)[ref.output_labels.index(s)]
            np.testing.assert_allclose(np.asarray(r.y)[k], row, rtol=0,
                                       atol=1e-12 * np.abs(row).max())
    with pytest.raises(ValueError, match="u_cmd has indices 0..5"):
        mc.closed_loop(six, design, estimator=mf, method="modal", outputs="u_cmd[6]",
                       actuator=ACT)
    with pytest.raises(TypeError, match="outputs must be a name, a prefix"):
        mc.closed_loop(six, design, estimator=mf, method="modal", outputs=5, actuator=ACT)
    with pytest.raises(ValueError, match="y has indices"):
        mc.closed_loop(six, design, estimator=mf, method="modal", delay=0.005,
                       outputs=["z[5]", f"y[{mf.sensors.p}]"])


@pytest.fixture(scope="module")
def chain():
    # three actuators (few channels keep the clipped steps cheap)
    b = mc.shear_building(3.456e5, 3.4e8, n=120, damping=mc.modal_damping(0.02),
                          actuators=[0, 59, 119])
    with pytest.warns(mc.SpilloverWarning):          # m < n: MIMSC leaves spillover
        c = mc.mimsc(b, 2, 1e5, 1e5, 0.1)
    S = mc.sensors(b, ["z[59]", "z[119]", "v[59]", "v[119]"], 1e-10)
    return b, c, mc.modal_filter(c, S)


def test_auto_takes_the_modal_route_for_a_modal_filter_above_the_limit(chain):
    b, c, mf = chain
    loop = mc.closed_loop(b, c, estimator=mf, actuator=ACT, force_limit=1e5)
    assert isinstance(loop, mc.SaturatedLoop) and loop.modal_model is not None
    assert loop.linear.state_labels[:2] == ["q[0]", "q[1]"]
    lin = mc.closed_loop(b, c, estimator=mf, actuator=ACT, outputs=["z[119]", "u[0]"])
    assert lin.nstates == 2 * 120 + 3 and lin.state_labels[:2] == ["q[0]", "q[1]"]
    assert lin.input_labels == ["ag"] + [f"noise[{k}]" for k in range(4)]
    small = mc.examples.six_story()                   # below it: the dense loop
    c6 = mc.mimsc(small, 2, 1e5, 1e5, 0.1)
    mf6 = mc.modal_filter(c6, mc.sensors(small, SENSOR_SETS["z, v"], 1e-8))
    assert mc.closed_loop(small, c6, estimator=mf6, actuator=ACT).state_labels[0] == "z[0]"


def test_truncated_modal_filter_loop_solves_the_static_correction_loop(chain):
    # With a truncated model the static correction makes the displacement
    # sensors read the applied force at once: without an actuator the command
    # u_cmd = K y depends on clip(u_cmd) itself (solved by FixedStep.Dd).
    b, c, mf = chain
    N = 30
    K = mc.output_feedback(c, mf).D
    plain = mc.closed_loop(b, c, estimator=mf, method="modal", n_modes=N)
    high = mc.closed_loop(b, c, estimator=mf, force_limit=1e12, n_modes=N)
    low = mc.closed_loop(b, c, estimator=mf, force_limit=2e6, n_modes=N)
    # internal: the open loop's Dus (the command's feed-through of the force)
    assert high.truncated and np.abs(high._open.D[-3:, :3]).max() > 1e-2
    with pytest.warns(mc.ModeTruncationWarning):
        rp, rh, rl = (mc.simulate(x, GM, noise_seed=2) for x in (plain, high, low))
    # a limit never reached: the modal estimator loop (its own solve of v)
    out = ["z[119]", "drift[0]", "u[0]", "u[2]", "y[1]"]
    for s in out:
        peak = np.abs(rp.outputs[s]).max()
        np.testing.assert_allclose(rh.outputs[s], rp.outputs[s], rtol=0, atol=1e-9 * peak)
    # clipped: at every sample the command is K y of what the clipped force does
    assert rl.time_saturated.max() > 0.5
    U, Y = rl.group("u_cmd"), rl.group("y")
    np.testing.assert_allclose(U, K @ Y, rtol=0, atol=1e-11 * np.abs(U).max())
    np.testing.assert_allclose(rl.group("u"), np.clip(U, -2e6, 2e6), rtol=0,
                               atol=1e-9 * 2e6)


def test_modal_filter_study_rows_equal_simulate(six, design):
    opts = mc.StudyOptions(sensors=SENSOR_SETS["z, v"], sensor_noise=1e-8,
                           estimator="modal", actuator=0.01, force_limit=3e4,
                           method="modal")
    loop = opts.loop(six, design)
    assert isinstance(loop, mc.SaturatedLoop) and loop.modal_model is not None
    gms = [mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=k) for k in range(2)]
    df = mc.study(six, {"MIMSC": design}, gms, options=opts, noise_seed=3)
    from modalctl.analysis.study import run_noise_seed
    rows = df[df.design == "MIMSC"]
    assert len(rows) == 2 and (rows["time_saturated"] > 0).all()
    for row in rows.itertuples():
        r = mc.simulate(loop, gms[row.motion_index],
                        noise_seed=run_noise_seed(3, row.motion_index, row.sample))
        assert row.peak_roof_displacement == pytest.approx(r.peak["z[5]"], rel=1e-10)
        assert row.peak_force == pytest.approx(np.abs(r.control_forces).max(), rel=1e-10)


def test_unstable_modal_filter_loop_on_the_modal_route_warns_at_the_caller(six):
    strong = mc.mimsc(six, 3, 1e7, 1e7, 1e-4)
    mf = mc.modal_filter(strong, mc.sensors(six, ["z[1]", "z[3]", "z[5]", "v[1]", "v[3]",
                                                  "v[5]"], 0.0))
    slow = ct.tf([2500.0], [1.0, 20.0, 2500.0])     # 50 rad/s, 20 % damping
    for limit in (None, 1e6):
        with pytest.warns(mc.StabilityWarning) as rec:
            loop = mc.closed_loop(six, strong, estimator=mf, actuator=slow,
                                  force_limit=limit, method="modal")
        text = str(rec[0].message)
        assert "with its actuators (modal" in text and rec[0].filename == __file__
        assert ("without its force limits" in text) == (limit is not None)
        assert loop.unstable_pole() is not None
    with pytest.warns(mc.StabilityWarning):
        dense = mc.closed_loop(six, strong, estimator=mf, actuator=slow, method="direct")
    _same_poles(loop.linear.poles(), dense.poles())     # the unsaturated loop's


def test_truncated_linear_loops_on_the_modal_route_check_the_band(chain):
    # without force limits the loop is a StateSpaceLoop on the evaluation
    # modes: its evaluation_model makes simulate check the excitation band
    b, c, mf = chain
    for kw in (dict(estimator=mf, actuator=ACT), dict(estimator=mf, delay=0.005),
               dict(actuator=ACT)):
        few = mc.closed_loop(b, c, method="modal", n_modes=30, outputs=["z[119]"], **kw)
        assert isinstance(few, mc.StateSpaceLoop) and few.modal_model is None
        assert few.truncated and few.n_modes == 30
        assert few.evaluation_model.omega.size == 30
        with pytest.warns(mc.ModeTruncationWarning, match=r"\(30 modes\)"):
            mc.simulate(few, GM)
    every = mc.closed_loop(b, c, estimator=mf, actuator=ACT, method="modal",
                           outputs=["z[119]"])
    assert not every.truncated and every.evaluation_model is not None
