"""modalctl.analysis.pole_zero: the data of the pole-zero comparison and its plot."""

import control as ct
import numpy as np
import pytest
from matplotlib.figure import Figure

import modalctl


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
