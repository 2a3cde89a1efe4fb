"""modalctl.analysis.bode: the data of the Bode comparison and its plot."""

import control as ct
import matplotlib.pyplot as plt
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import modalctl

# modal closed forms against the dense StateSpace route
RTOL = 1e-8



@pytest.fixture(scope="module")
def loops(six):
    c = modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)
    return {"uncontrolled": modalctl.closed_loop(six, method="direct"),
            "MIMSC": modalctl.closed_loop(six, c, method="direct")}


def _axes(rows):
    # python-control's MIMO layout with phase asks the canvas for a renderer
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.subplots(rows, 1, squeeze=False)


def _lines(cp):
    return [(line.get_xdata(), line.get_ydata())
            for a in cp.figure.axes for line in a.get_lines()]


def test_the_data_are_python_controls_frequency_response(loops):
    w = np.logspace(0, 2, 40)
    outs = ["z[5]", "a[5]", "drift[0]", "u[0]"]
    data = modalctl.bode_comparison_response(loops, outs, omega=w)
    assert data.designs == ("uncontrolled", "MIMSC") and data.outputs == tuple(outs)
    assert data.units == ("s^2", "1", "s^2", "N s^2/m")
    np.testing.assert_array_equal(data.omega, w)
    assert data.response.shape == (2, 4, 40)
    for k, cl in enumerate(loops.values()):
        ref = ct.frequency_response(cl[outs, ["ag"]], w)
        np.testing.assert_allclose(data.response[k], np.asarray(ref.complex)[:, 0, :],
                                   rtol=1e-12, atol=0)
    np.testing.assert_allclose(data.magnitude, np.abs(data.response))
    assert not data.response.flags.writeable and not data.omega.flags.writeable
    assert repr(data) == ("BodeComparisonResponse(designs=['uncontrolled', 'MIMSC'], "
                          "outputs=['z[5]', 'a[5]', 'drift[0]', 'u[0]'], "
                          "40 frequencies 1..100 rad/s)")


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(0.01, 1e3), min_size=1, max_size=8, unique=True))
def test_any_grid_gives_the_transfer_function_at_its_points(omega):
    b = modalctl.shear_building(2e5, 3e8, n=2, damping=modalctl.modal_damping(0.05))
    cl = modalctl.closed_loop(b, method="direct")
    data = modalctl.bode_comparison_response([cl], ["z[1]"], omega=omega)
    np.testing.assert_array_equal(data.omega, np.unique(omega))
    expected = [complex(ct.evalfr(cl[["z[1]"], ["ag"]], 1j * w)) for w in data.omega]
    np.testing.assert_allclose(data.response[0, 0], expected, rtol=1e-9)


def test_plotting_the_data_draws_what_plotting_the_systems_draws(loops):
    data = modalctl.bode_comparison_response(loops)
    assert data.outputs == ("z[5]", "a[5]", "drift[0]")
    direct = modalctl.bode_comparison(loops, phase=True, ax=_axes(6))
    from_data = modalctl.bode_comparison(data, phase=True, ax=_axes(6))
    a, b = _lines(direct), _lines(from_data)
    assert len(a) == len(b) == 12
    for (xa, ya), (xb, yb) in zip(a, b):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(ya, yb)
    assert [x.get_ylabel() for x in direct.figure.axes] == \
        [x.get_ylabel() for x in from_data.figure.axes]
    # the magnitude drawn is the data's |G|
    np.testing.assert_allclose(b[0][1], data.magnitude[0, 0])


def test_labels_need_not_be_system_names(loops):
    label = "IMSC (Ex. 1)"          # '.' is refused in a python-control system name
    data = modalctl.bode_comparison_response({label: loops["MIMSC"]}, ["z[5]"], omega=[1.0])
    assert [f.sysname for f in data.frequency_responses()] == [label]
    cp = modalctl.bode_comparison(data, ax=Figure().subplots(1, 1, squeeze=False))
    assert [x.get_label() for x in cp.axes[0, 0].get_lines()] == [label]


def test_data_are_drawn_as_they_are(loops):
    data = modalctl.bode_comparison_response(loops, ["z[5]"], omega=[1.0, 2.0])
    with pytest.raises(TypeError, match="outputs, omega cannot be given with a "
                                        "BodeComparisonResponse"):
        modalctl.bode_comparison(data, ["z[5]"], [1.0], ax=Figure().subplots())


def test_outputs_must_be_the_same_channels_in_every_system(six):
    low = modalctl.shear_building(1e5, 1e8, n=2, damping=modalctl.modal_damping(0.02))
    loops = {"low": modalctl.closed_loop(low), "six": modalctl.closed_loop(six)}
    with pytest.raises(ValueError, match="'low' has \\['drift\\[0\\]', 'drift\\[1\\]'\\]"):
        modalctl.bode_comparison_response(loops, ["drift"])
    # explicit channels that both have are fine
    data = modalctl.bode_comparison_response(loops, ["drift[1]"], omega=[3.0])
    assert data.response.shape == (2, 1, 1)


def test_a_modal_loop_gives_the_dense_loops_numbers(six):
    c = modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)
    dense = modalctl.closed_loop(six, c, method="direct")
    modal = modalctl.closed_loop(six, c, method="modal")
    w = np.logspace(0, 2, 25)
    a = modalctl.bode_comparison_response([dense], ["z[5]", "u[0]"], omega=w)
    b = modalctl.bode_comparison_response([modal], ["z[5]", "u[0]"], omega=w)
    np.testing.assert_allclose(b.response, a.response, rtol=1e-8)


def test_bode_comparison_overlays_every_design(six_designs):
    systems = six_designs[3]
    cp = modalctl.bode_comparison(systems)
    assert isinstance(cp, ct.ControlPlot)
    assert cp.axes.shape == (3, 1)
    for k, ax in enumerate(cp.axes[:, 0]):
        lines = ax.get_lines()
        labels = [ln.get_label() for ln in lines]
        assert labels == list(systems), f"axes {k}: legend labels {labels}"
    # the plotted magnitude is |G(i w)| of the roof displacement channel
    ln = cp.axes[0, 0].get_lines()[2]
    w, mag = ln.get_xdata(), ln.get_ydata()
    G = systems["MIMSC"][["z[5]"], ["ag"]]
    np.testing.assert_allclose(mag[::97], np.abs(G(1j * w[::97])).ravel(), rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_bode_comparison_rejects_bad_input(six_designs):
    with pytest.raises(TypeError, match="control.StateSpace"):
        modalctl.bode_comparison({"x": "not a system"})
    with pytest.raises(ValueError, match="omega must be positive"):
        modalctl.bode_comparison(six_designs[3], omega=[-1.0, 1.0])
    with pytest.raises(ValueError, match="at least one system"):
        modalctl.bode_comparison({})


def test_bode_modal_path_draws_the_same_lines(forty_designs):
    _, _, ss, mo = forty_designs
    w = np.logspace(0, 2, 150)
    cp_ss = modalctl.bode_comparison(ss, omega=w, phase=True)
    cp_mo = modalctl.bode_comparison(mo, omega=w, phase=True)
    assert cp_mo.axes.shape == cp_ss.axes.shape == (6, 1)
    for ax_ss, ax_mo in zip(cp_ss.axes.ravel(), cp_mo.axes.ravel()):
        l_ss, l_mo = ax_ss.get_lines(), ax_mo.get_lines()
        assert len(l_mo) == len(l_ss) == 3
        assert [x.get_label() for x in l_mo] == [x.get_label() for x in l_ss]
    for k in (0, 2, 4):     # magnitude rows: |G| of z[39], a[39], drift[0]
        for a, b in zip(cp_ss.axes[k, 0].get_lines(), cp_mo.axes[k, 0].get_lines()):
            np.testing.assert_allclose(b.get_ydata(), a.get_ydata(), rtol=RTOL)
    plt.close(cp_ss.figure)
    plt.close(cp_mo.figure)
    # default grid and defaults, both kinds in one call
    mixed = {"uncontrolled": ss["uncontrolled"], "MIMSC": mo["MIMSC"]}
    cp = modalctl.bode_comparison(mixed)
    assert cp.axes.shape == (3, 1)
    assert [ln.get_label() for ln in cp.axes[0, 0].get_lines()] == list(mixed)
    plt.close(cp.figure)
