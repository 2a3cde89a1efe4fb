"""Tests of modalctl.plots (Agg backend, see conftest.py)."""

import control as ct
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import modalctl
from modalctl import examples
from modalctl.excitation.ground_motion import G, band_limited_white_noise, near_fault_substitute
from modalctl.analysis.plots import (plot_ground_motion, plot_higher_mode_contributions,
                            plot_time_histories)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def setup():
    b = examples.six_story()
    designs = [modalctl.imsc(b, 1, np.diag([57.2, 1.0]), 2.0),
               modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)]
    gm = band_limited_white_noise(0.0159, 10.0, 8.0, 0.01, seed=0)
    return b, designs, gm, modalctl.compare(b, designs, gm)


def test_time_histories_of_a_comparison(setup):
    *_, cmp = setup
    cp = plot_time_histories(cmp, "z[5]")
    assert isinstance(cp, ct.ControlPlot) and isinstance(cp.figure, Figure)
    assert cp.axes.shape == cp.lines.shape == (1, 1) and len(cp.figure.axes) == 1
    ax = cp.axes[0, 0]
    assert cp.lines[0, 0] == ax.get_lines() and cp.legend[0, 0] is ax.get_legend()
    assert len(ax.get_lines()) == 3                  # uncontrolled, IMSC, MIMSC
    assert ax.get_xlabel() == "time (s)"
    assert ax.get_ylabel() == "displacement z[5] (cm)"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "uncontrolled", "IMSC", "MIMSC"]
    np.testing.assert_allclose(ax.get_lines()[2].get_ydata(),
                               100 * cmp.controlled[1].outputs["z[5]"])


def test_time_histories_stacked_and_si(setup):
    *_, cmp = setup
    cp = plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]", "u[5]"], units="SI",
                             t_max=2.0, title="roof")
    fig = cp.figure
    assert len(fig.axes) == 4 and cp.axes.shape == (4, 1)
    assert list(cp.axes[:, 0]) == fig.axes
    assert [a.get_ylabel() for a in fig.axes] == [
        "absolute acceleration a[5] (m/s^2)", "velocity v[5] (m/s)",
        "displacement z[5] (m)", "control force u[5] (N)"]
    assert all(len(a.get_lines()) == 3 for a in fig.axes)
    assert max(fig.axes[0].get_lines()[0].get_xdata()) <= 2.0
    assert fig.axes[0].get_title() == "roof"


def test_time_histories_of_results(setup):
    *_, cmp = setup
    cp = plot_time_histories([cmp.uncontrolled, cmp.controlled[1]], "v[-1]",
                             labels=["without", "with"])
    ax = cp.axes[0, 0]
    assert len(ax.get_lines()) == 2 and ax.get_ylabel() == "velocity v[-1] (cm/s)"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["without", "with"]
    cp = plot_time_histories({"MIMSC": cmp.controlled[1]}, "u[0]")
    assert cp.axes[0, 0].get_ylabel() == "control force u[0] (kN)"


def test_time_histories_checks(setup):
    *_, cmp = setup
    with pytest.raises(ValueError, match="units"):
        plot_time_histories(cmp, "z[5]", units="imperial")
    with pytest.raises(KeyError):
        plot_time_histories(cmp, "z[9]")
    with pytest.raises(TypeError, match="Comparison"):
        plot_time_histories(3.0, "z[5]")
    with pytest.raises(ValueError, match="labels"):
        plot_time_histories(cmp, "z[5]", labels=["one"])


def test_higher_mode_contributions(setup):
    b, designs, gm, _ = setup
    cp = plot_higher_mode_contributions(b, designs, gm)
    assert isinstance(cp, ct.ControlPlot) and cp.axes.shape == (3, 1)
    fig = cp.figure
    assert len(fig.axes) == 3
    for ax, unit in zip(fig.axes, ("cm/s^2", "cm/s", "cm")):
        assert len(ax.get_lines()) == 3              # uncontrolled, IMSC, MIMSC
        assert ax.get_ylabel().endswith(f"({unit})")
        assert max(ax.get_lines()[0].get_xdata()) <= 5.0   # first 5 s
    assert fig.axes[-1].get_xlabel() == "time (s)"
    assert "modes 1, 2, 3, 4, 5" in fig.axes[0].get_title()   # zero-based
    # uniform masses: neither design changes the higher modes
    unc, imsc_line, mimsc_line = (l.get_ydata() for l in fig.axes[2].get_lines())
    np.testing.assert_allclose(mimsc_line, unc, atol=1e-9 * np.abs(unc).max())


def test_higher_mode_contributions_without_uncontrolled(setup):
    b, designs, gm, _ = setup
    cp = plot_higher_mode_contributions(b, designs, gm, signals="z[5]",
                                        include_uncontrolled=False, t_max=None)
    lines = cp.lines[0, 0]
    assert len(lines) == 2 and lines[0].get_color() != lines[1].get_color()
    # the legend returned is the one redrawn with the new colours
    assert cp.legend[0, 0] is cp.axes[0, 0].get_legend()
    assert max(lines[0].get_xdata()) == pytest.approx(gm.duration)


def test_ground_motion():
    gm = near_fault_substitute()
    cp = plot_ground_motion(gm, units="g")
    assert isinstance(cp, ct.ControlPlot) and cp.axes.shape == (1, 1)
    ax = cp.axes[0, 0]
    assert len(ax.get_lines()) == 1
    assert ax.get_xlabel() == "time (s)" and ax.get_ylabel() == "ground acceleration (g)"
    assert np.max(np.abs(ax.get_lines()[0].get_ydata())) == pytest.approx(0.58)
    assert "0.58 g" in ax.get_title()
    assert "substitute" in ax.get_legend().get_texts()[0].get_text()
    cp = plot_ground_motion(gm)
    assert cp.axes[0, 0].get_ylabel() == "ground acceleration (m/s^2)"
    assert np.max(np.abs(cp.lines[0, 0][0].get_ydata())) == pytest.approx(0.58 * G)
    with pytest.raises(ValueError, match="units"):
        plot_ground_motion(gm, units="ft/s2")
    with pytest.raises(TypeError, match="GroundMotion"):
        plot_ground_motion(gm.acceleration)


def test_plot_into_given_axes(setup):
    *_, cmp = setup
    fig, axes = plt.subplots(1, 2)
    out = plot_time_histories(cmp, ["z[5]", "v[5]"], ax=axes)
    assert out.figure is fig and len(axes[1].get_lines()) == 3
    assert list(out.axes[:, 0]) == list(axes)
    with pytest.raises(ValueError, match="one Axes per signal"):
        plot_time_histories(cmp, ["z[5]", "v[5]"], ax=axes[0])


def test_plots_draw_on_a_figure_without_pyplot(setup):
    b, designs, gm, cmp = setup
    plt.close("all")
    fig = Figure()
    axes = fig.subplots(3, 1, sharex=True)
    cp = plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]"], ax=axes)
    assert isinstance(cp, ct.ControlPlot) and cp.figure is fig
    assert list(cp.axes[:, 0]) == list(axes)
    assert all(len(a.get_lines()) == 3 for a in axes)
    fig2 = Figure()
    ax2 = fig2.add_subplot()
    cp = plot_ground_motion(gm, ax=ax2)
    assert isinstance(cp, ct.ControlPlot) and cp.figure is fig2
    assert cp.axes[0, 0] is ax2 and len(ax2.get_lines()) == 1
    fig3 = Figure()
    axes3 = fig3.subplots(3, 1)
    out = plot_higher_mode_contributions(b, designs, gm, ax=axes3)
    assert isinstance(out, ct.ControlPlot) and out.figure is fig3
    assert list(out.axes[:, 0]) == list(axes3)
    # zero-based mode indices, as the API takes them
    assert axes3[0].get_title() == "contribution of modes 1, 2, 3, 4, 5"
    assert plt.get_fignums() == [], "no pyplot figure was made"


def test_higher_mode_contributions_response_holds_each_designs_result(setup):
    b, designs, gm, _ = setup
    data = modalctl.higher_mode_contributions_response(b, designs, gm, modes=[1, 2])
    assert data.modes == (1, 2) and data.include_uncontrolled
    assert list(data.results) == ["uncontrolled", "IMSC", "MIMSC"]
    ref = modalctl.higher_mode_response(b, designs[0], gm, modes=[1, 2])
    np.testing.assert_array_equal(data.results["IMSC"].outputs["z[5]"], ref.outputs["z[5]"])
    with pytest.raises(TypeError):
        data.results["x"] = ref                     # read-only
    assert repr(data) == ("HigherModeContributionsResponse(modes=[1, 2], "
                          "results=['uncontrolled', 'IMSC', 'MIMSC'])")


@pytest.mark.parametrize("include_uncontrolled", [True, False])
def test_higher_mode_contributions_from_data_draw_the_same(setup, include_uncontrolled):
    b, designs, gm, _ = setup
    direct = plot_higher_mode_contributions(b, designs, gm, signals=["z[5]", "a[5]"],
                                            include_uncontrolled=include_uncontrolled,
                                            ax=Figure().subplots(2, 1))
    data = modalctl.higher_mode_contributions_response(
        b, designs, gm, include_uncontrolled=include_uncontrolled)
    from_data = plot_higher_mode_contributions(data, signals=["z[5]", "a[5]"],
                                               ax=Figure().subplots(2, 1))
    assert isinstance(from_data, ct.ControlPlot) and from_data.axes.shape == (2, 1)
    for a, c in zip(direct.axes[:, 0], from_data.axes[:, 0]):
        assert a.get_title() == c.get_title() and a.get_ylabel() == c.get_ylabel()
        assert len(a.get_lines()) == len(c.get_lines()) == 2 + include_uncontrolled
        for la, lc in zip(a.get_lines(), c.get_lines()):
            np.testing.assert_array_equal(la.get_xydata(), lc.get_xydata())
            assert la.get_color() == lc.get_color()
    with pytest.raises(TypeError, match="labels cannot be given"):
        plot_higher_mode_contributions(data, labels=["a", "b"])
    with pytest.raises(TypeError, match="controllers and motion are required"):
        plot_higher_mode_contributions(b, designs)
