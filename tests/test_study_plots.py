"""The study figures: empirical CDFs, trade-off curves and instability rates,
drawn from DataFrames with study's / tradeoff's columns built by hand."""

import sys

import control as ct
import matplotlib
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import modalctl


def runs():
    """Two controlled designs and the uncontrolled rows, as study gives them."""
    return pd.DataFrame({
        "design": ["uncontrolled"] * 3 + ["IMSC"] * 3 + ["MIMSC"] * 3,
        "motion": ["a", "b", "c"] * 3,
        "spillover_index": [np.nan] * 3 + [0.3] * 3 + [0.0] * 3,
        "peak_force": [0.0] * 3 + [1.0e5, 3.0e5, 2.0e5] + [0.5e5, 1.5e5, np.nan],
        "rms_force": [0.0] * 3 + [4e4, 5e4, 6e4] + [2e4, 3e4, np.nan],
        "reduction_peak_drift": [0.0] * 3 + [0.1, 0.3, 0.2] + [0.4, 0.6, np.nan],
        "reduction_peak_roof_acceleration": [0.0] * 3 + [0.05, 0.1, 0.2] + [0.3] * 3,
    })


def axes():
    return Figure().add_subplot()


def test_reduction_cdf_draws_the_empirical_cdf_of_each_controlled_design():
    cp = modalctl.plot_reduction_cdf(runs(), ax=axes())
    assert isinstance(cp, ct.ControlPlot) and cp.axes.shape == (1, 1)
    lines = cp.lines[0, 0]
    assert [ln.get_label() for ln in lines] == ["IMSC (3 runs)", "MIMSC (2 runs)"]
    # the steps of IMSC: at each sorted reduction (%) the CDF jumps by 1/3
    x, y = np.asarray(lines[0].get_xdata()), np.asarray(lines[0].get_ydata())
    assert set(np.round(x[np.isfinite(x)], 9)) == {10.0, 20.0, 30.0}
    assert np.isclose(np.max(y), 1.0) and np.isclose(np.min(y), 0.0)
    assert cp.axes[0, 0].get_ylabel() == "fraction of runs"


def test_reduction_cdf_of_another_metric_and_chosen_designs():
    cp = modalctl.plot_reduction_cdf(runs(), "peak_roof_acceleration",
                                     designs=["MIMSC"], ax=axes(), title="t")
    assert [ln.get_label() for ln in cp.lines[0, 0]] == ["MIMSC (3 runs)"]
    assert cp.axes[0, 0].get_xlabel() == "reduction of the peak roof acceleration (%)"
    assert cp.axes[0, 0].get_title() == "t"


def test_unstable_runs_count_in_the_cdfs_off_the_axes():
    df = pd.DataFrame({"design": ["A"] * 4,
                       "reduction_peak_drift": [0.2, -np.inf, 0.4, 0.3],
                       "peak_force": [1e5, np.inf, 2e5, 3e5]})
    line = modalctl.plot_reduction_cdf(df, ax=axes()).lines[0, 0][0]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert y[np.isfinite(x)].min() == 0.5          # at 20 %: two runs of four
    line = modalctl.plot_force_cdf(df, ax=axes()).lines[0, 0][0]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert y[np.isfinite(x)].max() == 0.75         # one force unbounded


def test_force_cdf_in_table_and_si_units():
    cp = modalctl.plot_force_cdf(runs(), ax=axes())
    x = np.asarray(cp.lines[0, 0][0].get_xdata())
    assert set(np.round(x[np.isfinite(x)], 9)) == {100.0, 200.0, 300.0}     # kN
    cp = modalctl.plot_force_cdf(runs(), statistic="rms", units="SI", ax=axes())
    assert cp.axes[0, 0].get_xlabel() == "RMS control force (N)"
    x = np.asarray(cp.lines[0, 0][1].get_xdata())
    assert set(x[np.isfinite(x)]) == {2e4, 3e4}


def test_without_spillover_index_every_design_is_drawn():
    df = runs().drop(columns="spillover_index")
    cp = modalctl.plot_force_cdf(df, ax=axes())
    assert len(cp.lines[0, 0]) == 3


def test_tradeoff_curves_one_per_kind_in_weight_order():
    df = pd.DataFrame({"kind": ["imsc", "imsc", "mimsc", "mimsc"],
                       "weight": [10.0, 1.0, 0.1, 1.0],
                       "force": [1e4, 5e4, 8e4, 2e4],
                       "peak_drift": [0.02, 0.01, 0.005, 0.012]})
    df.attrs["statistic"] = "rms"
    cp = modalctl.plot_tradeoff(df, ax=axes())
    imsc_line, mimsc_line = cp.lines[0, 0]
    assert imsc_line.get_label() == "IMSC" and mimsc_line.get_label() == "MIMSC"
    assert list(imsc_line.get_xdata()) == [50.0, 10.0]            # kN, R = 1 then 10
    assert list(imsc_line.get_ydata()) == [1.0, 2.0]              # cm
    assert cp.axes[0, 0].get_xlabel() == "RMS control force (kN)"
    df.attrs["quantile"] = None                      # as tradeoff gives it
    cp = modalctl.plot_tradeoff(df, ax=axes())
    assert cp.axes[0, 0].get_xlabel() == "RMS control force, mean over the runs (kN)"
    assert cp.axes[0, 0].get_ylabel() == "peak interstory drift, mean over the runs (cm)"
    df.attrs.clear()
    cp = modalctl.plot_tradeoff(df.assign(peak_roof_acceleration=1.0),
                                metric="peak_roof_acceleration", units="SI", ax=axes())
    assert cp.axes[0, 0].get_ylabel() == "peak roof acceleration (m/s^2)"


def test_instability_rate_against_the_coefficient_of_variation():
    df = pd.DataFrame({"design": ["uncontrolled"] * 2 + ["IMSC"] * 6,
                       "spillover_index": [np.nan] * 2 + [0.3] * 6,
                       "cov": [0.0, 0.2] + [0.2, 0.2, 0.0, 0.0, 0.1, 0.1],
                       "stable": [True, True, False, False, True, True, True, None]})
    cp = modalctl.plot_instability_rate(df, ax=axes())
    (line,) = cp.lines[0, 0]
    assert list(line.get_xdata()) == [0.0, 10.0, 20.0]
    assert list(line.get_ydata()) == [0.0, 0.0, 100.0]       # the failed run is left out
    assert cp.axes[0, 0].get_xlabel() == "coefficient of variation (%)"


@pytest.mark.parametrize("call, error, match", [
    (lambda: modalctl.plot_reduction_cdf([1, 2]), TypeError, "pandas DataFrame"),
    (lambda: modalctl.plot_reduction_cdf(runs(), "drift"), ValueError, "metric must be"),
    (lambda: modalctl.plot_reduction_cdf(runs(), "peak_force"), ValueError, "metric must be"),
    (lambda: modalctl.plot_reduction_cdf(runs(), "peak_roof_displacement"), KeyError,
     "reduction_peak_roof_displacement"),
    (lambda: modalctl.plot_force_cdf(runs(), designs=["LQG"]), ValueError, "'LQG' is not"),
    (lambda: modalctl.plot_force_cdf(runs(), statistic="max"), ValueError, "'peak' or 'rms'"),
    (lambda: modalctl.plot_force_cdf(runs(), units="cm"), ValueError, "units must be"),
    (lambda: modalctl.plot_force_cdf(runs().iloc[:0]), ValueError, "no rows"),
    (lambda: modalctl.plot_force_cdf(runs().iloc[:3]), ValueError, "no controlled design"),
    (lambda: modalctl.plot_tradeoff(runs()), KeyError, "'kind'"),
    (lambda: modalctl.plot_instability_rate(runs()), KeyError, "'cov'"),
])
def test_bad_input_is_refused_up_front(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_without_ax_a_pyplot_figure_is_made_and_rcparams_are_left_alone():
    before = dict(matplotlib.rcParams)
    cp = modalctl.plot_force_cdf(runs())
    try:
        assert "matplotlib.pyplot" in sys.modules
        assert cp.figure is cp.axes[0, 0].figure
        assert dict(matplotlib.rcParams) == before
    finally:
        import matplotlib.pyplot as plt
        plt.close(cp.figure)
