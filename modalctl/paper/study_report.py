"""The report of a study: summary tables and figures, written with its data.

`study_report` writes, through `modalctl.io.output` (lock, manifest, atomic
publish, never over a file modalctl did not write), into one folder:
``study.parquet`` and ``study.csv`` (the study's DataFrame, one row per
run), ``report.md`` and ``report.html`` (self-contained) and
``figures/<name>-<hash>.png``: the empirical CDFs of the drift reduction and
of the peak force per design, the trade-off curve of a weight sweep and the
instability rate against the uncertainty level when the study has them, and
per design the statistics of the reductions, the peak force, the
instability rate, the time saturated and the failed runs.

The figures are drawn on `matplotlib.figure.Figure` objects the report
makes (`modalctl.paper.figures._canvas`), never through pyplot; the tables
and the rendering are `modalctl.paper.document`'s.
"""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .document import ReportTable, _Document, _fmt
from .figures import _canvas, _Figures

__all__ = ["study_report", "study_summary_table", "study_output_dir"]
#: Quantiles of the summary tables.
QUANTILES = (0.1, 0.5, 0.9)


def _design_groups(df):
    """(design name, rows) in the order the designs first appear."""
    names = list(dict.fromkeys(df["design"].tolist()))
    return [(name, df[df["design"] == name]) for name in names]


def _finite(values) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    return a[np.isfinite(a)]


def _stats(values) -> list[str]:
    """median, mean and the outer quantiles of the finite values, as text."""
    a = _finite(values)
    if not a.size:
        return ["–"] * (2 + len(QUANTILES) - 1)
    q = np.quantile(a, QUANTILES)
    return [_fmt(float(q[1])), _fmt(float(a.mean())), _fmt(float(q[0])),
            _fmt(float(q[2]))]


def _ok(rows):
    """The rows of runs that did not fail."""
    return rows[rows["error"].astype(str) == ""]


def study_summary_table(df, metric: str = "peak_drift") -> ReportTable:
    """Per design: the reduction of `metric`, the peak force, instability, failures.

    Parameters
    ----------
    df : pandas.DataFrame
        A study's result (`modalctl.study`).
    metric : str, optional
        The response metric whose reduction (``reduction_<metric>``, 1 -
        controlled / uncontrolled of the same motion and sample) is shown;
        default the peak interstory drift.

    Returns
    -------
    ReportTable
        One row per design: runs, the median, mean and 10 % / 90 %
        quantiles of the reduction (%), the median and largest peak force
        (kN), the instability rate (%), the mean and largest time saturated
        (s) and the number of failed runs. Quantiles are over the finite
        values of the runs that did not fail (an unstable run's metrics are
        not finite).
    """
    reduction = f"reduction_{metric}"
    rows = []
    for name, g in _design_groups(df):
        ok = _ok(g)
        red = ["–"] * 4
        if reduction in g and _finite(ok[reduction]).size:
            red = _stats(100 * np.asarray(ok[reduction], dtype=float))
        force = _finite(ok["peak_force"]) / 1e3 if "peak_force" in g else np.zeros(0)
        stable = np.asarray(ok["stable"], dtype=bool) if "stable" in g else np.ones(0, bool)
        sat = _finite(ok["time_saturated"]) if "time_saturated" in g else np.zeros(0)
        rows.append((str(name), str(len(g)), *red,
                     _fmt(float(np.median(force))) if force.size else "–",
                     _fmt(float(force.max())) if force.size else "–",
                     f"{100 * (1 - stable.mean()):.1f}" if stable.size else "–",
                     _fmt(float(sat.mean())) if sat.size else "–",
                     _fmt(float(sat.max())) if sat.size else "–",
                     str(int((g["error"].astype(str) != "").sum()))))
    header = ("design", "runs", f"{metric} reduction median (%)", "mean (%)",
              "10 % quantile (%)", "90 % quantile (%)", "peak force median (kN)",
              "peak force max (kN)", "unstable (%)", "time saturated mean (s)",
              "time saturated max (s)", "errors")
    return ReportTable(f"summary_{metric}", f"Per design: reduction of {metric}, "
                       f"force, stability and failures", header, tuple(rows),
                       "Reduction = 1 - controlled / uncontrolled of the same motion "
                       "and structure sample; quantiles over the finite values of "
                       "the runs that did not fail.")


def _reductions_table(df) -> ReportTable | None:
    """Median reduction of every response metric, per design."""
    cols = [c for c in df.columns if c.startswith("reduction_")]
    if not cols:
        return None
    rows = []
    for name, g in _design_groups(df):
        ok = _ok(g)
        cells = []
        for c in cols:
            a = _finite(ok[c])
            cells.append(_fmt(100 * float(np.median(a))) if a.size else "–")
        rows.append((str(name), *cells))
    return ReportTable("reductions", "Median reduction of each response metric (%)",
                       ("design", *(c[len("reduction_"):] for c in cols)),
                       tuple(rows))


def _errors_table(df) -> ReportTable | None:
    """The distinct errors of failed runs and how many runs each stopped."""
    failed = df[df["error"].astype(str) != ""]
    if not len(failed):
        return None
    counts = failed.groupby(["design", "error"], sort=False).size()
    rows = tuple((str(d), str(e)[:300], str(int(k))) for (d, e), k in counts.items())
    return ReportTable("errors", "Failed runs (their other rows are kept)",
                       ("design", "error", "runs"), rows)


def _instability_table(df, cov: str) -> ReportTable:
    rows = []
    for (name, level), g in df.groupby(["design", cov], sort=False):
        ok = _ok(g)
        stable = np.asarray(ok["stable"], dtype=bool)
        rows.append((str(name), _fmt(100 * float(level)), str(len(g)),
                     f"{100 * (1 - stable.mean()):.1f}" if stable.size else "–"))
    return ReportTable("instability", "Instability rate against the uncertainty level",
                       ("design", "coefficient of variation (%)", "runs",
                        "unstable (%)"), tuple(rows))


def _describe(study, df, suite) -> list[str]:
    """Paragraphs: what the study ran."""
    st = study.structure
    lines = [f"Study file `{study.path.name}`; {st!r}."]
    designs = []
    for name, spec in study.designs.items():
        if spec["method"] == "uncontrolled":
            designs.append(f"`{name}`: uncontrolled")
            continue
        w = ", ".join(f"{k} = {_show_value(v)}" for k, v in spec["weights"].items())
        designs.append(f"`{name}`: {spec['method'].upper()} of modes "
                       f"{list(spec['modes'])} ({w})"
                       + (", re-designed on each structure sample"
                          if spec["redesign"] else ""))
    lines.append("Designs: " + "; ".join(designs) + ".")
    m = study.motions
    if "records" in m:
        scale = "" if m["scale"] is None else f", scaled to {_show_value(m['scale'])}"
        count = df["motion_index"].nunique() if suite is None else len(suite)
        lines.append(f"Motions: {count} records from `{m['records'].name}`{scale}.")
        skipped = getattr(suite, "skipped", ())
        if skipped:
            lines.append("Skipped files: " + "; ".join(
                f"`{f}` ({why})" for f, why in skipped) + ".")
    else:
        lines.append(f"Motions: {m['count']} synthetic {m['synthetic']} motions, seed "
                     f"{m['seed']}, {m['duration']:g} s at dt = {m['dt']:g} s.")
    u = study.uncertainty
    if u is not None:
        lines.append(f"Uncertainty: lognormal, mean-preserving factors, coefficient of "
                     f"variation {_levels(u['mass'])} on the masses and "
                     f"{_levels(u['stiffness'])} on the stiffnesses, {u['samples']} "
                     f"structure samples (seed {u['seed']}).")
    opts = ", ".join(f"{k} = {_show_value(v)}" for k, v in study.options.items())
    lines.append(f"Options: {opts or 'none (full-state feedback, an ideal loop)'}; "
                 f"scheduler `{study.scheduler}`.")
    errors = int((df["error"].astype(str) != "").sum())
    fingerprint = df.attrs.get("fingerprint", "")
    lines.append(f"{len(df)} runs, {errors} failed"
                 + (f"; fingerprint `{str(fingerprint)[:16]}`" if fingerprint else "")
                 + ".")
    return lines


def _levels(values) -> str:
    return ", ".join(f"{100 * v:g} %" for v in values)


def _show_value(v: Any) -> str:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_show_value(x) for x in v) + ")"
    return str(v)


def _drawable(df, study, column: str) -> list:
    """The file's controlled designs with a finite value of `column` in some run."""
    names = [n for n, spec in study.designs.items() if spec["method"] != "uncontrolled"]
    if column not in df.columns:
        return []
    return [n for n in names if _finite(df.loc[df["design"] == n, column]).size]


def _figures(doc, figure: _Figures, df, study, tradeoff_df, cov: str | None) -> None:
    """The study's figures, each on a Figure of the report's own.

    A figure whose data no controlled design has (every run failed or was
    unstable) is left out, and the report says so.
    """
    from ..analysis.study_plots import (plot_force_cdf, plot_instability_rate,
                                        plot_reduction_cdf, plot_tradeoff)
    missing = []
    designs = _drawable(df, study, "reduction_peak_drift")
    if designs:
        _, ax = _canvas(1, 1, height=3.2)
        figure(plot_reduction_cdf(df, "peak_drift", designs=designs, ax=ax),
               "reduction_cdf", "empirical CDF of the peak interstory drift reduction "
               "per design (1 - controlled / uncontrolled)")
    else:
        missing.append("the CDF of the drift reduction")
    designs = _drawable(df, study, "peak_force")
    if designs:
        _, ax = _canvas(1, 1, height=3.2)
        figure(plot_force_cdf(df, designs=designs, ax=ax), "force_cdf",
               "empirical CDF of the peak actuator force per design")
    else:
        missing.append("the CDF of the peak force")
    if tradeoff_df is not None and len(tradeoff_df):
        _, ax = _canvas(1, 1, height=3.2)
        figure(plot_tradeoff(tradeoff_df, ax=ax), "tradeoff",
               "trade-off: response against force over the weight sweep")
    if cov is not None:
        designs = _drawable(df, study, "stable")
        if designs:
            _, ax = _canvas(1, 1, height=3.2)
            figure(plot_instability_rate(df, designs=designs, ax=ax), "instability_rate",
                   "instability rate against the coefficient of variation")
        else:
            missing.append("the instability rate")
    if missing:
        doc.para(f"No figure of {' or '.join(missing)}: no controlled design has a run "
                 f"with a finite value (see the failed runs).")


def study_output_dir(out: str | Path, force: bool = False):
    """The locked, checked output folder of a study (`modalctl.io.output.OutputDir`).

    Its reserved paths are the report's and the data's (``study.parquet``,
    ``study.csv``): a foreign file at one of them stops the run before its
    work starts (unless `force`).
    """
    from ..io.output import OutputDir
    from ..io.study_output import STUDY_FILES
    from .document import _generator
    from .report import _REPORT_FILES, _adopt_report
    return OutputDir(Path(out), force=force, reserved=_REPORT_FILES + STUDY_FILES,
                     adopt=_adopt_report, generator=_generator())


def study_report(study, df, out: str | Path, *, suite=None, tradeoff=None,
                 force: bool = False,
                 progress: bool | Callable[[str], None] = True,
                 extra: Mapping[str, bytes] | None = None, dest=None):
    """Write a study's data and its Markdown and HTML report into `out`.

    Parameters
    ----------
    study : StudyFile
        The study file (`modalctl.io.study_file.load_study_file`): what the
        report says was run.
    df : pandas.DataFrame
        The study's result (`modalctl.study`); with a sweep of the
        uncertainty level, a ``cov`` column.
    out : str or Path
        Output folder, written safely as by `modalctl.reproduce` (lock,
        manifest, atomic replace; never over a file modalctl did not write).
    suite : RecordSuite, optional
        The motions, for the files a records folder skipped.
    tradeoff : pandas.DataFrame, optional
        The result of `modalctl.tradeoff` for ``[tradeoff]``: its figure
        and table are added.
    force : bool, optional
        Overwrite a foreign file at one of the folder's own paths.
    progress : bool or callable, optional
        One line per step on stderr (True), to a callback, or none.
    extra : mapping of str to bytes, optional
        More files to publish with the report in the same atomic commit.
    dest : OutputDir, optional
        The folder `out` already entered (locked) by the caller, e.g.
        `study_output_dir` held for the whole study; default: entered here.

    Returns
    -------
    Report
        Its `markdown`, `html`, `figures` and `tables`.
    """
    from ..io.study_output import study_files
    from .report import Report, _Progress, _versions
    from .sections import _section_versions
    t0 = time.perf_counter()
    out = Path(out)
    step = _Progress(progress, 3, "modalctl study")
    doc = _Document(f"modalctl study report: {study.name}", out)
    if study.description:
        doc.para(study.description)
    with contextlib.nullcontext(dest) if dest is not None \
            else study_output_dir(out, force) as dest:
        step("summary tables")
        for line in _describe(study, df, suite):
            doc.para(line)
        doc.heading(2, "Summary")
        doc.table(study_summary_table(df))
        red = _reductions_table(df)
        if red is not None:
            doc.table(red)
        cov = "cov" if "cov" in df.columns and df["cov"].nunique() > 1 else None
        if cov is not None:
            doc.table(_instability_table(df, cov))
        errors = _errors_table(df)
        if errors is not None:
            doc.heading(2, "Failed runs")
            doc.table(errors)
        step("figures")
        doc.heading(2, "Figures")
        _figures(doc, _Figures(doc), df, study, tradeoff, cov)
        if tradeoff is not None and len(tradeoff):
            doc.heading(2, "Trade-off")
            doc.table(_frame_table("tradeoff", "Weight sweep (modalctl.tradeoff)",
                                   tradeoff))
        vers = _versions()
        _section_versions(doc, vers)
        files = study_files(df)
        if extra:
            files.update(extra)
        elapsed = time.perf_counter() - t0
        md, htm = doc.write(dest, extra=files)
    step(f"wrote {out / 'study.parquet'}, {md} and {htm}")
    return Report(out, md, htm, tuple(doc.figures), tuple(doc.tables), elapsed, vers)


def _frame_table(key: str, title: str, frame, limit: int = 200) -> ReportTable:
    """A DataFrame as a report table (numbers to 4 significant digits)."""
    def cell(v):
        if isinstance(v, (float, np.floating)):
            return _fmt(float(v)) if not math.isnan(v) else "–"
        return str(v)
    rows = tuple(tuple(cell(v) for v in r) for r in frame.head(limit).itertuples(index=False))
    return ReportTable(key, title, tuple(str(c) for c in frame.columns), rows)
