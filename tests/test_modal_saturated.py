"""The modal route of saturated loops (ModalSaturatedLoop, loop/modal_implemented.py).

Independent check: the dense `SaturatedLoop` of the same loop (every mode
kept), without a delay by the same fixed-step scheme, with one by the
dense method of steps (the command clipped, then delayed exactly).
"""

import numpy as np
import pytest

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
