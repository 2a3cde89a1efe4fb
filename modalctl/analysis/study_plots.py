"""Figures of studies (matplotlib): what a suite of runs says about each design.

- `plot_reduction_cdf`: the empirical distribution of the reduction of a
  response metric per design, over the runs of a `study`;
- `plot_force_cdf`: the empirical distribution of the peak (or RMS)
  control force per design;
- `plot_tradeoff`: response against force along a weight sweep, one curve
  per kind (the DataFrame of `tradeoff`);
- `plot_instability_rate`: the fraction of unstable runs against the
  coefficient of variation of the structure's uncertainty (the DataFrame
  of `instability_sweep`, or any concatenation of studies with a ``cov``
  column).

Computing and drawing are separate, as in `plots`: the functions take the
pandas DataFrame of `study`, `tradeoff` or `instability_sweep` (one row
per run, the columns those functions document) and only draw it. Each
returns a `control.ControlPlot` (``.figure``, ``.axes`` of shape (1, 1),
``.lines``, ``.legend``) and takes ``ax=`` (axes of a figure the caller
owns); only without it is `matplotlib.pyplot` imported, to make a new
figure. Responses and forces are drawn in the engineering display units
of tables by default (``_core.signals.DISPLAY_UNITS``: cm, cm/s^2, kN),
``units="SI"`` draws m, m/s^2, N; reductions are in percent.

The runs of the uncontrolled structure (rows whose ``spillover_index`` is
NaN: `study` adds them automatically, and a design given as None) are left
out unless `designs` names them.
"""

from __future__ import annotations

from typing import Any, Sequence

import control as ct
import numpy as np

from .plots import _axes, _control_plot, _scale

__all__ = ["plot_reduction_cdf", "plot_force_cdf", "plot_tradeoff",
           "plot_instability_rate"]

# Words and signal group of each metric column of a study.
_METRICS = {"peak_roof_displacement": ("peak roof displacement", "z"),
            "rms_roof_displacement": ("RMS roof displacement", "z"),
            "peak_drift": ("peak interstory drift", "drift"),
            "peak_roof_acceleration": ("peak roof acceleration", "a"),
            "peak_force": ("peak control force", "u"),
            "rms_force": ("RMS control force", "u"),
            "force": ("control force", "u")}


def _frame(df: Any, columns: Sequence[str], what: str):
    """`df` checked to be a DataFrame holding `columns`."""
    import pandas as pd
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"df must be a pandas DataFrame ({what}), got "
                        f"{type(df).__name__}")
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise KeyError(f"df has no column {missing[0]!r} ({what}); its columns "
                       f"are {list(df.columns)}")
    if len(df) == 0:
        raise ValueError(f"df has no rows ({what})")
    return df


def _metric(metric: Any, *, reduction: bool = False) -> tuple[str, str]:
    """(words, signal group) of a metric column name."""
    if not isinstance(metric, str) or metric not in _METRICS or metric == "force" \
            or (reduction and metric in ("peak_force", "rms_force")):
        names = [m for m in _METRICS if m != "force"
                 and not (reduction and m.endswith("_force"))]
        raise ValueError(f"metric must be one of {names}, got {metric!r}")
    return _METRICS[metric]


def _designs(df, designs: Any) -> list:
    """The designs to draw: those given, else every controlled one in order."""
    present = list(dict.fromkeys(df["design"]))
    if designs is not None:
        chosen = [designs] if isinstance(designs, str) else list(designs)
        unknown = [d for d in chosen if d not in present]
        if unknown:
            raise ValueError(f"design {unknown[0]!r} is not in df; its designs are "
                             f"{present}")
        return chosen
    if "spillover_index" not in df.columns:
        return present
    controlled = df.groupby("design", sort=False)["spillover_index"].apply(
        lambda s: bool(np.isfinite(s.to_numpy(dtype=float)).any()))
    chosen = [d for d in present if controlled[d]]
    if not chosen:
        raise ValueError("df holds no controlled design (every spillover_index is "
                         "NaN); name the designs to draw with designs=...")
    return chosen


def _legend(a):
    return a.legend(loc="best", fontsize="small")


def _ecdf(df, column: str, designs: Any, factor: float, ax, xlabel: str,
          title: str | None) -> ct.ControlPlot:
    """One empirical CDF of `column` per design."""
    names = _designs(df, designs)
    _, (a,) = _axes(ax, 1, height=3.6)
    for k, name in enumerate(names):
        values = df.loc[df["design"] == name, column].to_numpy(dtype=float)
        values = values[~np.isnan(values)]
        if values.size == 0:
            continue
        # drawn as steps: the empirical CDF is exact, not interpolated
        a.ecdf(factor * values, label=f"{name} ({values.size} runs)",
               color=f"C{k % 10}", linewidth=1.2)
    a.set_xlabel(xlabel)
    a.set_ylabel("fraction of runs")
    a.set_ylim(0.0, 1.02)
    a.grid(True, linewidth=0.3)
    if title is not None:
        a.set_title(title, fontsize="medium")
    return _control_plot([a], [_legend(a)])


def plot_reduction_cdf(df, metric: str = "peak_drift", *, designs: Sequence[str]
                       | None = None, ax=None, title: str | None = None
                       ) -> ct.ControlPlot:
    """Empirical CDF of the reduction of a response metric, one curve per design.

    The reduction of a run is ``reduction_<metric>`` = 1 - controlled /
    uncontrolled of the same motion and structure sample (`study`), drawn
    in percent: a curve's value at x is the fraction of runs whose
    reduction is at most x.

    Parameters
    ----------
    df : pandas.DataFrame
        The runs of `study` (one row per run), with the columns ``design``
        and ``reduction_<metric>`` (and ``spillover_index`` to tell the
        uncontrolled runs apart).
    metric : str, optional
        ``"peak_drift"`` (default), ``"peak_roof_displacement"``,
        ``"rms_roof_displacement"`` or ``"peak_roof_acceleration"``.
    designs : sequence of str, optional
        The designs to draw (values of ``design``); default every
        controlled design, in the order of the rows.
    ax : matplotlib Axes, optional
        Axes to draw in; default a new figure.
    title : str, optional
        Title of the axes.

    Returns
    -------
    control.ControlPlot
        One axes (shape (1, 1)), one line per design; NaN reductions
        (failed runs) are left out and the legend gives each design's
        number of runs. An unstable run (reduction -inf) counts, off the
        axes to the left: its design's curve starts above 0.

    Raises
    ------
    TypeError
        If `df` is not a DataFrame.
    KeyError
        If `df` lacks a column.
    ValueError
        For an unknown metric or design, no rows, or no controlled design.

    See Also
    --------
    study : the runs.
    plot_force_cdf : the forces of the same runs.

    Examples
    --------
    >>> import modalctl
    >>> import pandas as pd
    >>> from matplotlib.figure import Figure
    >>> df = pd.DataFrame({"design": ["IMSC"] * 3 + ["MIMSC"] * 3,
    ...                    "reduction_peak_drift": [0.2, 0.3, 0.25, 0.4, 0.5, 0.45]})
    >>> cp = modalctl.plot_reduction_cdf(df, ax=Figure().add_subplot())
    >>> cp.axes[0, 0].get_xlabel()
    'reduction of the peak interstory drift (%)'
    >>> [t.get_text() for t in cp.legend[0, 0].get_texts()]
    ['IMSC (3 runs)', 'MIMSC (3 runs)']
    """
    words, _ = _metric(metric, reduction=True)
    column = f"reduction_{metric}"
    _frame(df, ["design", column], "the runs of study")
    return _ecdf(df, column, designs, 100.0, ax,
                 f"reduction of the {words} (%)", title)


def plot_force_cdf(df, *, statistic: str = "peak", designs: Sequence[str]
                   | None = None, units: str = "table", ax=None,
                   title: str | None = None) -> ct.ControlPlot:
    """Empirical CDF of the control force of each run, one curve per design.

    Parameters
    ----------
    df : pandas.DataFrame
        The runs of `study`, with the columns ``design`` and
        ``peak_force`` (or ``rms_force``), in N.
    statistic : {"peak", "rms"}, optional
        ``"peak"`` (default): the largest applied force of a run over its
        actuators and time, ``peak_force``; ``"rms"``: ``rms_force``.
    designs : sequence of str, optional
        The designs to draw; default every controlled design.
    units : {"table", "SI"}, optional
        kN (default) or N.
    ax : matplotlib Axes, optional
        Axes to draw in; default a new figure.
    title : str, optional
        Title of the axes.

    Returns
    -------
    control.ControlPlot
        One axes (shape (1, 1)), one line per design; NaN forces (failed
        runs) are left out. An unstable run (force inf) counts, off the
        axes to the right: its design's curve ends below 1.

    Raises
    ------
    TypeError
        If `df` is not a DataFrame.
    KeyError
        If `df` lacks a column.
    ValueError
        For an unknown statistic, design or units, no rows, or no
        controlled design.

    See Also
    --------
    study : the runs.
    plot_reduction_cdf : the reductions of the same runs.

    Examples
    --------
    >>> import modalctl
    >>> import pandas as pd
    >>> from matplotlib.figure import Figure
    >>> df = pd.DataFrame({"design": ["IMSC"] * 2 + ["MIMSC"] * 2,
    ...                    "peak_force": [1.2e5, 1.5e5, 0.9e5, 1.1e5]})
    >>> cp = modalctl.plot_force_cdf(df, ax=Figure().add_subplot())
    >>> cp.axes[0, 0].get_xlabel()
    'peak control force (kN)'
    """
    column = _statistic(statistic)
    _frame(df, ["design", column], "the runs of study")
    factor, unit = _scale("u", units)
    return _ecdf(df, column, designs, factor, ax,
                 f"{_METRICS[column][0]} ({unit})", title)


def _statistic(statistic: Any) -> str:
    if statistic not in ("peak", "rms"):
        raise ValueError(f"statistic must be 'peak' or 'rms', got {statistic!r}")
    return f"{statistic}_force"


def plot_tradeoff(df, *, metric: str = "peak_drift", units: str = "table", ax=None,
                  title: str | None = None) -> ct.ControlPlot:
    """Response against control force along a weight sweep, one curve per kind.

    Each point is one weight of the sweep of `tradeoff`: the response
    statistic `metric` (over the runs) against the force statistic
    ``force``; the points of a kind are joined in the order of the weight,
    so the curve runs from weak control (small force, large response) to
    strong control.

    Parameters
    ----------
    df : pandas.DataFrame
        The DataFrame of `tradeoff`: the columns ``kind``, ``weight``,
        ``force`` (N) and `metric`; ``df.attrs["statistic"]`` ("peak" or
        "rms", the force statistic) and ``df.attrs["quantile"]`` (how the
        runs were summarised) name the axes when present.
    metric : str, optional
        The response column drawn against the force: ``"peak_drift"``
        (default), ``"peak_roof_displacement"``,
        ``"rms_roof_displacement"``, ``"peak_roof_acceleration"``.
    units : {"table", "SI"}, optional
        cm, cm/s^2 and kN (default) or m, m/s^2 and N.
    ax : matplotlib Axes, optional
        Axes to draw in; default a new figure.
    title : str, optional
        Title of the axes.

    Returns
    -------
    control.ControlPlot
        One axes (shape (1, 1)), one line (with markers) per kind.

    Raises
    ------
    TypeError
        If `df` is not a DataFrame.
    KeyError
        If `df` lacks a column.
    ValueError
        For an unknown metric or units, or no rows.

    See Also
    --------
    tradeoff : the sweep drawn here.
    tune : the weight of one force budget.

    Examples
    --------
    >>> import modalctl
    >>> import pandas as pd
    >>> from matplotlib.figure import Figure
    >>> df = pd.DataFrame({"kind": ["imsc"] * 3, "weight": [0.1, 1.0, 10.0],
    ...                    "force": [3e5, 1e5, 3e4],
    ...                    "peak_drift": [0.01, 0.015, 0.02]})
    >>> cp = modalctl.plot_tradeoff(df, ax=Figure().add_subplot())
    >>> cp.axes[0, 0].get_ylabel(), cp.axes[0, 0].get_xlabel()
    ('peak interstory drift (cm)', 'peak control force (kN)')
    """
    words, group = _metric(metric)
    _frame(df, ["kind", "weight", "force", metric], "the sweep of tradeoff")
    fy, uy = _scale(group, units)
    fx, ux = _scale("u", units)
    statistic = df.attrs.get("statistic", "peak")
    xwords = {"peak": "peak control force", "rms": "RMS control force"}.get(
        statistic, "control force")
    if "quantile" in df.attrs:            # tradeoff's: say how runs were summarised
        q = df.attrs["quantile"]
        over = "mean over the runs" if q is None else f"quantile {q:g} over the runs"
        xwords, words = f"{xwords}, {over}", f"{words}, {over}"
    _, (a,) = _axes(ax, 1, height=3.6)
    for k, (kind, rows) in enumerate(df.groupby("kind", sort=False)):
        rows = rows.sort_values("weight")
        a.plot(fx * rows["force"].to_numpy(dtype=float),
               fy * rows[metric].to_numpy(dtype=float), marker="o", markersize=3.5,
               linewidth=1.2, color=f"C{k % 10}", label=str(kind).upper()
               if str(kind) in ("imsc", "mimsc") else str(kind))
    a.set_xlabel(f"{xwords} ({ux})")
    a.set_ylabel(f"{words} ({uy})")
    a.grid(True, linewidth=0.3)
    if title is not None:
        a.set_title(title, fontsize="medium")
    return _control_plot([a], [_legend(a)])


def plot_instability_rate(df, *, designs: Sequence[str] | None = None, ax=None,
                          title: str | None = None) -> ct.ControlPlot:
    """Fraction of unstable runs against the uncertainty level, one curve per design.

    The rate at a level is the fraction of the runs (rows) of that
    ``cov`` whose ``stable`` is False; runs that failed (``stable``
    missing) are left out.

    Parameters
    ----------
    df : pandas.DataFrame
        Studies of several uncertainty levels concatenated, each with a
        ``cov`` column: the coefficient of variation of the perturbed
        masses or stiffnesses (e.g. 0.1 for 10 %), as
        `instability_sweep` makes it; columns ``design``, ``cov``,
        ``stable``.
    designs : sequence of str, optional
        The designs to draw; default every controlled design.
    ax : matplotlib Axes, optional
        Axes to draw in; default a new figure.
    title : str, optional
        Title of the axes.

    Returns
    -------
    control.ControlPlot
        One axes (shape (1, 1)), one line (with markers) per design: the
        coefficient of variation (%) on x, the instability rate (%) on y.

    Raises
    ------
    TypeError
        If `df` is not a DataFrame.
    KeyError
        If `df` lacks a column.
    ValueError
        For an unknown design, no rows, or no controlled design.

    See Also
    --------
    instability_sweep : the studies drawn here.
    uncertainty : the perturbed structures.

    Examples
    --------
    >>> import modalctl
    >>> import pandas as pd
    >>> from matplotlib.figure import Figure
    >>> df = pd.DataFrame({"design": ["IMSC"] * 4, "cov": [0.0, 0.0, 0.2, 0.2],
    ...                    "stable": [True, True, True, False]})
    >>> cp = modalctl.plot_instability_rate(df, ax=Figure().add_subplot())
    >>> cp.lines[0, 0][0].get_ydata().tolist()
    [0.0, 50.0]
    """
    _frame(df, ["design", "cov", "stable"], "studies with a cov column, as "
               "instability_sweep makes them")
    names = _designs(df, designs)
    _, (a,) = _axes(ax, 1, height=3.6)
    for k, name in enumerate(names):
        rows = df.loc[(df["design"] == name) & df["stable"].notna(), ["cov", "stable"]]
        if rows.empty:
            continue
        unstable = ~rows["stable"].astype(bool)
        rate = unstable.groupby(rows["cov"].astype(float)).mean().sort_index()
        a.plot(100.0 * rate.index.to_numpy(dtype=float),
               100.0 * rate.to_numpy(dtype=float), marker="o", markersize=3.5,
               linewidth=1.2, color=f"C{k % 10}", label=str(name))
    a.set_xlabel("coefficient of variation (%)")
    a.set_ylabel("unstable runs (%)")
    a.set_ylim(-2.0, 102.0)
    a.grid(True, linewidth=0.3)
    if title is not None:
        a.set_title(title, fontsize="medium")
    return _control_plot([a], [_legend(a)])
