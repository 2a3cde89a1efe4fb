"""The closed-loop interface (loop/interface.py): one set of members for the
dense and the modal route, one adapter for python-control systems, one H2
norm and one stability policy."""

import ast
import math
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import modalctl
from modalctl import band_limited_white_noise

MEMBERS = ("name", "input_labels", "output_labels", "dt", "is_linear", "modal_model",
           "poles", "unstable_pole", "resolve_outputs", "select", "time_response",
           "frequency_response", "h2_norm", "to_statespace")


@pytest.fixture(scope="module")
def loops(six, example2):
    c = example2
    return (modalctl.closed_loop(six, c, method="direct"),
            modalctl.closed_loop(six, c, method="modal"))


@pytest.fixture(scope="module")
def noise():
    return band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=0)


def test_both_routes_implement_the_interface(loops):
    for loop in loops:
        assert isinstance(loop, modalctl.ClosedLoop)
        for member in MEMBERS:
            assert hasattr(loop, member), member
        assert loop.dt == 0 and loop.is_linear and loop.input_labels == ["ag"]
        assert modalctl.as_closed_loop(loop) is loop
    dense, modal = loops
    assert dense.modal_model is None and modal.modal_model is not None
    assert dense.output_labels == modal.output_labels


def test_the_dense_loop_is_a_statespace(loops):
    dense, _ = loops
    assert isinstance(dense, ct.StateSpace) and isinstance(dense, modalctl.StateSpaceLoop)
    wn, _, poles = ct.damp(dense, doprint=False)
    assert poles.size == 12 and np.all(wn > 0)
    sub = dense[["z[5]"], ["ag"]]
    assert isinstance(sub, modalctl.StateSpaceLoop) and sub.output_labels == ["z[5]"]
    # python-control's operations give plain StateSpace objects, which the
    # adapter takes
    for other in (ct.feedback(sub, 1.0), 2.0 * sub, ct.c2d(sub, 0.01)):
        assert isinstance(other, ct.StateSpace)
        assert isinstance(modalctl.as_closed_loop(other), modalctl.ClosedLoop)
    w = np.logspace(0, 2, 20)
    np.testing.assert_array_equal(ct.frequency_response(dense, w).complex,
                                  ct.frequency_response(ct.ss(dense), w).complex)


def test_routes_agree_through_the_interface(loops, noise):
    dense, modal = loops
    np.testing.assert_allclose(np.sort_complex(dense.poles()),
                               np.sort_complex(modal.poles()), rtol=1e-8)
    w = np.logspace(-1, 2, 50)
    out = ["z[5]", "drift[0]", "u[0]"]
    np.testing.assert_allclose(modal.frequency_response(w, outputs=out).complex,
                               dense.frequency_response(w, outputs=out).complex,
                               rtol=1e-8, atol=1e-14)
    rd = dense.time_response(noise.time, noise.acceleration, outputs=out)
    rm = modal.time_response(noise.time, noise.acceleration, outputs=out)
    assert isinstance(rd, ct.TimeResponseData) and isinstance(rm, ct.TimeResponseData)
    assert list(rd.output_labels) == list(rm.output_labels) == out
    assert rd.y.shape == rm.y.shape == (3, noise.time.size)
    np.testing.assert_allclose(rm.y, rd.y, rtol=1e-7, atol=1e-9 * np.abs(rd.y).max())
    for o in (out, "drift"):
        assert modal.h2_norm(o) == pytest.approx(dense.h2_norm(o), rel=1e-8)
    assert dense.select("drift").output_labels == modal.select("drift").output_labels


def test_dense_members_are_python_controls_results(loops, noise):
    dense, _ = loops
    w = np.logspace(0, 2, 30)
    sub = ct.ss(dense)[["z[5]"], ["ag"]]
    np.testing.assert_array_equal(dense.frequency_response(w, outputs=["z[5]"]).complex,
                                  ct.frequency_response(sub, w).complex)
    want = ct.forced_response(ct.ss(dense), noise.time, noise.acceleration,
                              initial_state=0.0, squeeze=False)
    got = dense.time_response(noise.time, noise.acceleration)
    np.testing.assert_array_equal(got.y, want.y)
    assert dense.h2_norm(["z[5]"]) == float(ct.norm(sub, 2))


def test_adapter_wraps_user_systems():
    user = ct.ss([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]],
                 0, inputs=["ag"], outputs=["y[0]", "y[1]"], name="mine")
    loop = modalctl.as_closed_loop(user)
    assert isinstance(loop, modalctl.StateSpaceLoop) and loop is not user
    assert type(user) is ct.StateSpace           # the user's object is untouched
    assert loop.name == "mine" and loop.resolve_outputs("y") == ("y[0]", "y[1]")
    np.testing.assert_array_equal(loop.A, user.A)
    tf = modalctl.as_closed_loop(ct.tf([1.0], [1.0, 1.0]))
    assert tf.h2_norm() == pytest.approx(math.sqrt(0.5))
    with pytest.raises(TypeError, match="got str"):
        modalctl.as_closed_loop("loop")

    class Legacy:
        def forced_response(self, t, ag):
            return np.asarray(ag)[None], ["z[0]"]
    with pytest.raises(TypeError):
        modalctl.as_closed_loop(Legacy())
    resp = modalctl.as_closed_loop(Legacy(), legacy=True).time_response([0.0, 1.0], [2.0, 3.0])
    np.testing.assert_array_equal(resp.y, [[2.0, 3.0]])


def test_one_h2_norm(loops, six):
    dense, modal = loops
    for loop in loops:
        assert modalctl.h2_norm_checked(loop) == loop.h2_norm()
        assert modalctl.h2_norm(loop, "drift") == loop.h2_norm("drift")
        t = modalctl.h2_table({"x": loop}, ["z[5]", "drift", "u"], S0=1.0)
        for j, c in enumerate(t.channels):
            assert t.h2[0, j] == loop.h2_norm(c)
    sub = ct.ss(dense)[["z[5]"], ["ag"]]
    assert modalctl.h2_norm_checked(sub) == modalctl.h2_norm(sub) == dense.h2_norm("z[5]")


def test_h2_norm_falls_back_to_the_gramian(loops, monkeypatch):
    dense, _ = loops
    G = dense[["z[5]"], ["ag"]]
    monkeypatch.setattr(ct, "norm", lambda sys, p=2, **kw: math.inf)   # spurious inf
    P = sla.solve_continuous_lyapunov(G.A, -G.B @ G.B.T)
    np.testing.assert_allclose(G.h2_norm(), np.sqrt((G.C @ P @ G.C.T)[0, 0]), rtol=1e-10)
    assert math.isinf(modalctl.h2_norm(ct.ss([[1.0]], [[1.0]], [[1.0]], 0)))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.1, 10.0), st.floats(-2.0, 2.0),
                          st.floats(-2.0, 2.0)), min_size=1, max_size=4))
def test_h2_norm_of_a_diagonal_system_is_its_closed_form(poles):
    """||G||_2^2 = sum_ij b_i b_j c_i c_j / (a_i + a_j) for x' = -diag(a) x + b u."""
    a = np.array([p[0] for p in poles])
    b = np.array([p[1] for p in poles])
    c = np.array([p[2] for p in poles])
    want = math.sqrt(max(float(np.sum(np.outer(b * c, b * c) / np.add.outer(a, a))), 0.0))
    got = modalctl.as_closed_loop(ct.ss(-np.diag(a), b[:, None], c[None, :], 0)).h2_norm()
    assert got == pytest.approx(want, rel=1e-8, abs=1e-12)


def test_stability_policy(noise):
    unstable = ct.ss([[0.1]], [[1.0]], [[1.0]], 0, inputs=["ag"], outputs=["z[0]"])
    # simulate warns and runs
    with pytest.warns(modalctl.StabilityWarning, match=r"pole at 0\.1"):
        r = modalctl.simulate(unstable, noise)
    assert np.all(np.isfinite(r.signals["z[0]"]))
    # stationary quantities are inf in results ...
    assert math.isinf(modalctl.h2_norm(unstable))
    assert math.isinf(modalctl.h2_norm_checked(unstable))
    free = modalctl.closed_loop(modalctl.shear_building(1.0, 1.0, n=3), method="modal")
    assert math.isinf(free.h2_norm())
    # ... and the functions that exist only to return them raise, naming the pole
    with pytest.raises(ValueError, match=r"'u' is not asymptotically stable \(pole at 0\.1"):
        modalctl.h2_table({"u": unstable}, ["z[0]"], S0=1.0)
    with pytest.raises(ValueError, match="not asymptotically stable"):
        free.covariance(S0=1.0)
    # a stable loop does not warn
    with warnings.catch_warnings():
        warnings.simplefilter("error", modalctl.StabilityWarning)
        modalctl.simulate(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0, inputs=["ag"]), noise)


def test_modal_constructor_warns_on_an_unstable_foreign_structure(six, example2):
    c = example2
    bad = modalctl.Structure(np.diag(np.full(6, 3.456e5)), six.K, D=-np.eye(6))
    for method in ("direct", "modal"):
        with pytest.warns(modalctl.StabilityWarning, match="on this structure: pole at"):
            loop = modalctl.closed_loop(bad, c, method=method)
        assert loop.unstable_pole() is not None


def test_no_type_dispatch_in_the_analysis_layer():
    """The frequency-domain modules and simulate.py use the interface, never the loop's type."""
    root = Path(modalctl.__file__).parent / "analysis"
    for name in ("frequency.py", "bode.py", "singular_values.py", "pole_zero.py",
                 "damping_table.py", "h2.py", "simulate.py"):
        tree = ast.parse((root / name).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") in \
                    ("isinstance", "hasattr") and len(node.args) == 2:
                text = ast.unparse(node.args[1])
                assert not any(k in text for k in ("ModalClosedLoop", "StateSpace",
                                                   "forced_response")), \
                    f"{name}: {ast.unparse(node)}"
