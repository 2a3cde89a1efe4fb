"""modalctl.analysis.pole_zero: the data of the pole-zero comparison and its plot."""

import control as ct
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import modalctl

# modal closed forms against the dense StateSpace route
RTOL = 1e-8



@pytest.fixture(scope="module")
def loops(six):
    c = modalctl.mimsc(six, 1, 1e5, 1e5, 0.1)
    return {"uncontrolled": modalctl.closed_loop(six, method="direct"),
            "MIMSC": modalctl.closed_loop(six, c, method="direct")}


def test_the_data_are_python_controls_poles_and_zeros(loops):
    data = modalctl.pole_zero_comparison_response(loops, "drift[0]")
    assert data.designs == ("uncontrolled", "MIMSC") and data.output == "drift[0]"
    assert data.poles_only == ()
    for k, cl in enumerate(loops.values()):
        np.testing.assert_allclose(np.sort_complex(data.poles[k]),
                                   np.sort_complex(ct.poles(cl)), rtol=1e-12)
        np.testing.assert_allclose(np.sort_complex(data.zeros[k]),
                                   np.sort_complex(ct.zeros(cl[["drift[0]"], ["ag"]])),
                                   rtol=1e-9)
        assert not data.poles[k].flags.writeable
    assert repr(data).startswith("PoleZeroComparisonResponse(ag to drift[0]; uncontrolled: "
                                 "12 poles")


def test_plotting_the_data_draws_what_plotting_the_systems_draws(loops, six):
    loops = dict(loops, modal=modalctl.closed_loop(six, method="modal"))
    data = modalctl.pole_zero_comparison_response(loops)
    assert data.poles_only == ("modal",) and data.zeros[2].size == 0
    direct = modalctl.pole_zero_comparison(loops, ax=Figure().subplots())
    from_data = modalctl.pole_zero_comparison(data, ax=Figure().subplots())
    a, b = direct.axes[0, 0], from_data.axes[0, 0]
    assert direct.figure.get_suptitle() == from_data.figure.get_suptitle() \
        == "Poles and zeros, ag to z[5] (poles only: modal)"
    assert len(a.get_lines()) == len(b.get_lines()) > 0
    for la, lb in zip(a.get_lines(), b.get_lines()):
        np.testing.assert_array_equal(la.get_xydata(), lb.get_xydata())
    with pytest.raises(TypeError, match="output cannot be given"):
        modalctl.pole_zero_comparison(data, "z[5]")


def test_pole_zero_comparison_draws_the_closed_loop_poles(six_designs):
    systems = six_designs[3]
    cp = modalctl.pole_zero_comparison(systems)
    assert cp.axes.shape == (1, 1)
    # python-control's lines: one row per system, [poles, zeros]
    assert cp.lines.shape == (3, 2)
    poles = cp.lines[2, 0][0]   # MIMSC poles
    drawn = np.sort_complex(poles.get_xdata() + 1j * poles.get_ydata())
    np.testing.assert_allclose(drawn, np.sort_complex(systems["MIMSC"].poles()),
                               rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_pole_zero_of_a_modal_loop_has_poles_only(forty_designs):
    _, _, ss, mo = forty_designs
    mixed = {"uncontrolled": ss["uncontrolled"], "IMSC": mo["IMSC"],
             "MIMSC": ss["MIMSC"]}
    cp = modalctl.pole_zero_comparison(mixed)
    assert cp.lines.shape == (3, 2)
    assert cp.lines[1, 1] == [] and len(cp.lines[0, 1]) == 1     # no zeros drawn
    pts = cp.lines[1, 0][0]
    drawn = np.sort_complex(pts.get_xdata() + 1j * pts.get_ydata())
    np.testing.assert_allclose(drawn, np.sort_complex(ss["IMSC"].poles()), rtol=RTOL)
    title = cp.figure._suptitle.get_text()
    assert "poles only: IMSC" in title and "z[39]" in title
    plt.close(cp.figure)
    with pytest.raises(ValueError, match="got the prefix 'drift'"):
        modalctl.pole_zero_comparison(mo, output="drift")
