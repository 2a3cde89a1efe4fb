"""modalctl.analysis.singular_values: the data of the singular-value comparison and its plot."""

import control as ct
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import modalctl
from modalctl import examples

# modal closed forms against the dense StateSpace route
RTOL = 1e-8



@pytest.fixture(scope="module")
def loops(six):
    c = modalctl.imsc(six, 1, np.diag([57.2, 1.0]), 2.0)
    return {"uncontrolled": modalctl.closed_loop(six, method="direct"),
            "IMSC": modalctl.closed_loop(six, c, method="direct")}


def test_the_data_are_python_controls_singular_values(loops):
    w = np.logspace(0, 2, 30)
    data = modalctl.singular_values_comparison_response(loops, omega=w)
    drifts = tuple(f"drift[{i}]" for i in range(6))
    assert data.outputs == (drifts, drifts) and data.unit == "s^2"
    assert data.sigma.shape == (2, 30) and not data.sigma.flags.writeable
    for k, cl in enumerate(loops.values()):
        ref = ct.singular_values_response(cl[list(drifts), ["ag"]], omega=w)
        np.testing.assert_allclose(data.sigma[k], np.asarray(ref.frdata)[0, 0].real,
                                   rtol=1e-10)
    assert repr(data) == ("SingularValuesComparisonResponse(designs=['uncontrolled', "
                          "'IMSC'], outputs per design: 6, 6, unit='s^2', "
                          "30 frequencies 1..100 rad/s)")


def test_plotting_the_data_draws_what_plotting_the_systems_draws(loops):
    data = modalctl.singular_values_comparison_response(loops)
    direct = modalctl.singular_values_comparison(loops, ax=Figure().subplots())
    from_data = modalctl.singular_values_comparison(data, ax=Figure().subplots())
    a, b = direct.axes[0, 0], from_data.axes[0, 0]
    assert len(a.get_lines()) == len(b.get_lines()) == 2
    for la, lb in zip(a.get_lines(), b.get_lines()):
        np.testing.assert_array_equal(la.get_xdata(), lb.get_xdata())
        np.testing.assert_array_equal(la.get_ydata(), lb.get_ydata())
    assert a.get_ylabel() == b.get_ylabel() == "sigma(drift/ag) (s^2)"
    np.testing.assert_allclose(b.get_lines()[1].get_ydata(), data.sigma[1])
    with pytest.raises(TypeError, match="outputs cannot be given"):
        modalctl.singular_values_comparison(data, "drift")


def test_structures_of_different_height_keep_their_own_outputs(six):
    low = modalctl.shear_building(1e5, 1e8, n=2, damping=modalctl.modal_damping(0.02))
    data = modalctl.singular_values_comparison_response(
        {"low": modalctl.closed_loop(low), "six": modalctl.closed_loop(six)}, omega=[5.0])
    assert [len(o) for o in data.outputs] == [2, 6]


def test_singular_values_are_the_norm_of_the_drift_vector(six_designs):
    systems = six_designs[3]
    w = np.logspace(0, 2, 50)
    cp = modalctl.singular_values_comparison(systems, "drift", omega=w)
    lines = cp.axes[0, 0].get_lines()
    assert [ln.get_label() for ln in lines] == list(systems)
    G = modalctl.select_channels(systems["IMSC"], "drift")
    expected = [np.linalg.norm(G(1j * x)) for x in w]
    np.testing.assert_allclose(lines[1].get_ydata(), expected, rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_singular_values_modal_path_equals_statespace_path(forty_designs, monkeypatch):
    _, _, ss, mo = forty_designs
    w = np.logspace(0, 2, 60)
    mixed = {"uncontrolled": mo["uncontrolled"], "IMSC": ss["IMSC"],
             "MIMSC": mo["MIMSC"]}
    with modalctl.config.override(modal_output_chunk=7):   # several output groups
        cp_mix = modalctl.singular_values_comparison(mixed, "drift", omega=w)
    cp_ss = modalctl.singular_values_comparison(ss, "drift", omega=w)
    l_mix, l_ss = cp_mix.axes[0, 0].get_lines(), cp_ss.axes[0, 0].get_lines()
    assert [x.get_label() for x in l_mix] == list(mixed)
    for a, b in zip(l_ss, l_mix):
        np.testing.assert_allclose(b.get_ydata(), a.get_ydata(), rtol=RTOL)
    plt.close(cp_mix.figure)
    plt.close(cp_ss.figure)


def test_singular_values_take_labels_that_are_not_system_names():
    """A label with '.' (not allowed in a python-control name), dense route."""
    from matplotlib.figure import Figure
    ax = Figure().subplots()
    cl = modalctl.closed_loop(examples.six_story(), method="direct")
    cp = modalctl.singular_values_comparison({"IMSC (Ex. 1)": cl}, ax=ax)
    assert [x.get_label() for x in cp.axes[0, 0].get_lines()] == ["IMSC (Ex. 1)"]
