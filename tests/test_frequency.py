"""Frequency-domain comparisons: what they share (channel selection, the frequency grid,
large and modal loops, labels and axes); each comparison has its own test file."""


import matplotlib.pyplot as plt
import numpy as np
import pytest

import modalctl

N40 = 40           # floors of the forty_designs fixture (conftest)
RTOL = 1e-8        # modal closed forms against the dense StateSpace route


def test_select_channels_by_name_and_prefix(six_designs):
    cl = six_designs[3]["MIMSC"]
    sub = modalctl.select_channels(cl, ["z[5]", "drift"])
    assert list(sub.output_labels) == ["z[5]"] + [f"drift[{i}]" for i in range(6)]
    assert list(sub.input_labels) == ["ag"]
    # the selected rows are those of the full system
    full = cl(2j)
    idx = [list(cl.output_labels).index(s) for s in sub.output_labels]
    np.testing.assert_allclose(sub(2j)[:, 0], full[idx, 0], rtol=1e-12)


def test_select_channels_unknown_name_lists_prefixes(six_designs):
    with pytest.raises(ValueError, match=r"no signal named 'roof'.*'drift'"):
        modalctl.select_channels(six_designs[3]["MIMSC"], ["roof"])
    with pytest.raises(TypeError, match="signal names"):
        modalctl.select_channels(six_designs[3]["MIMSC"], [5])


def test_bode_comparison_grid_contains_the_resonances(six_designs):
    """The default grid holds every damped natural frequency (1 % peaks)."""
    systems = six_designs[3]
    cp = modalctl.bode_comparison(systems, ["z[5]"], phase=True)
    assert cp.axes.shape == (2, 1)
    w = cp.axes[0, 0].get_lines()[0].get_xdata()
    wd = np.abs(systems["uncontrolled"].poles().imag)
    assert all(np.min(np.abs(w - x)) < 1e-9 * x for x in wd)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_forty_story_imsc_spills_over(forty_designs):
    """The comparison below is of a loop with spillover, not a decoupled one."""
    _, ctrl, _, mo = forty_designs
    assert mo["IMSC"].coupling == "triangular"
    assert ctrl["IMSC"].spillover_index > 1e-3, ctrl["IMSC"].spillover_index


def test_select_channels_of_a_modal_closed_loop(forty_designs):
    _, _, _, mo = forty_designs
    sub = modalctl.select_channels(mo["MIMSC"], ["z[39]", "drift"])
    assert isinstance(sub, modalctl.ModalClosedLoop)
    assert sub.output_labels == ["z[39]"] + [f"drift[{i}]" for i in range(N40)]
    assert mo["MIMSC"].outputs != sub.outputs     # the original is unchanged
    w = np.array([1.0, 3.0])
    np.testing.assert_allclose(
        sub.frequency_response(w).frdata,
        mo["MIMSC"].frequency_response(w, sub.outputs).frdata, rtol=1e-12)
    with pytest.raises(ValueError, match="unknown output 'roof'"):
        modalctl.select_channels(mo["MIMSC"], ["roof"])
    with pytest.raises(ValueError, match="no signal named 'u'"):
        modalctl.select_channels(mo["MIMSC"], ["z[0]"], inputs="u")


def test_frequency_helpers_on_a_sparse_5000_dof_model():
    """method="modal" on 5000 DOFs: no StateSpace, exact static limit."""
    n, m, k = 5000, 3.456e5, 3.405e8
    b = modalctl.shear_building(m, k, n=n, damping=modalctl.modal_damping(0.02))
    assert b.m == n                                    # one actuator per floor
    c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    loops = {"uncontrolled": modalctl.closed_loop(b, method="modal", n_modes=60),
             "MIMSC": modalctl.closed_loop(b, c, method="modal", n_modes=60)}
    assert loops["MIMSC"].truncated and loops["MIMSC"].static_correction
    w = np.logspace(-7, -1, 200)
    cp = modalctl.bode_comparison(loops, outputs=[f"z[{n - 1}]", "drift[0]"], omega=w)
    assert cp.axes.shape == (2, 1)
    assert all(len(ax.get_lines()) == 2 for ax in cp.axes[:, 0])
    # Far below the first mode (3.1e-4 rad/s) the uncontrolled response is
    # the static one, z = K^-1 M r a_g: roof m n (n + 1) / (2 k), first drift
    # m n / k (per m/s^2). The 4940 truncated modes carry 0.3 % of the first
    # drift there: it is right only with their static correction.
    mag_roof = cp.axes[0, 0].get_lines()[0].get_ydata()[0]
    mag_drift = cp.axes[1, 0].get_lines()[0].get_ydata()[0]
    np.testing.assert_allclose(mag_roof, m * n * (n + 1) / (2 * k), rtol=1e-5)
    np.testing.assert_allclose(mag_drift, m * n / k, rtol=1e-5)
    plt.close(cp.figure)
    t = modalctl.h2_table(loops, [f"z[{n - 1}]", "u"], S0=0.0159)
    assert t.h2[0, 1] == 0.0 and t.h2[1, 1] > 0
    assert t.value("MIMSC", f"z[{n - 1}]") < t.value("uncontrolled", f"z[{n - 1}]")
    assert modalctl.h2_table(loops, S0=0.0159).channels == (f"z[{n - 1}]", f"a[{n - 1}]",
                                                 "drift[0]", "u")
    d = modalctl.modal_damping_table(loops["MIMSC"], c)
    assert len(d.rows()) == 60 and d.controlled.tolist()[:3] == [True, True, False]
    np.testing.assert_allclose(d.zeta[:2], c.closed_loop_xi, rtol=RTOL)


def test_frequency_plots_label_units_and_draw_on_a_given_figure(six_designs):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    systems = six_designs[3]
    plt.close("all")
    fig = Figure()
    cp = modalctl.bode_comparison(systems, ["z[5]", "a[5]", "u[0]"],
                                  ax=fig.subplots(3, 1, squeeze=False), title="T")
    assert cp.figure is fig and fig._suptitle.get_text() == "T"
    assert [a.get_ylabel() for a in cp.axes[:, 0]] == [
        "|z[5]/ag| (s^2)", "|a[5]/ag| (1)", "|u[0]/ag| (N s^2/m)"]
    assert cp.axes[-1, 0].get_xlabel() == "frequency (rad/s)"
    fig = Figure()
    cp = modalctl.pole_zero_comparison(systems, ax=fig.add_subplot())
    assert cp.figure is fig and "rad/s" in cp.axes[0, 0].get_xlabel()
    fig = Figure()
    cp = modalctl.singular_values_comparison(systems, ax=fig.add_subplot())
    assert cp.figure is fig and cp.axes[0, 0].get_ylabel() == "sigma(drift/ag) (s^2)"
    assert plt.get_fignums() == [], "a given figure needs no pyplot figure"
    with pytest.raises(ValueError, match="ax must provide 3 Axes"):
        modalctl.bode_comparison(systems, ["z[5]", "a[5]", "u[0]"],
                                 ax=Figure().subplots(2, 1))
    # without ax: a new pyplot figure, labelled the same way
    cp = modalctl.bode_comparison(systems, ["z[5]"], phase=True, Hz=True)
    assert cp.axes[0, 0].get_ylabel() == "|z[5]/ag| (s^2)"
    assert cp.axes[-1, 0].get_xlabel() == "frequency (Hz)"
    plt.close("all")
