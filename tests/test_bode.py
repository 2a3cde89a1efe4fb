"""modalctl.analysis.bode: the data of the Bode comparison and its plot."""

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import modalctl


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
