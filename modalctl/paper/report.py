"""The main job: a report that reproduces the paper, and reports of user designs.

`reproduce` runs the paper's numerical examples 1 and 2 and the UCLA
Math-Science building end to end and writes ``report.md`` and
``report.html`` (figures embedded as base64 PNG) plus
``figures/<name>-<hash>.png``:
every table of the paper beside the computed values and their relative
difference, the frequency-domain comparison of the designs (Bode, poles
and zeros, closed-loop modal damping, H2 norms and control effort), the
errata and the versions of the software used. (Singular-value plots of the
drift vector: `singular_values_comparison` and notebook 02.)

`design_report` writes the same kind of report for a user's design file
(`load_design_file`).

Both write their folder through `modalctl.io.output`: locked, staged and
moved into place atomically, with a manifest of what they wrote; they never
delete or overwrite a file modalctl did not write (``docs/errors.md``,
"Command line and report folders").

This module puts the reports together; the parts live beside it:
`modalctl.paper.sections` (the sections, their tables and sentences, made
from the paper's printed values `PAPER_VALUES` and the computed results),
`modalctl.paper.figures` (the figures, drawn on figures the report owns),
`modalctl.paper.document` (report tables, number formatting, rendering to
Markdown and HTML) and `modalctl.paper.markdown` (Markdown to HTML).
"""

from __future__ import annotations

import base64
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..io.output import OutputConflictError, OutputLockedError
from .beyond import _section_beyond
from .document import ReportTable, _Document, _generator, _HTML_MARKER, _MD_MARKER
from .figures import _damping_ratio_figure, _Figures, _six_story_figures, _ucla_figures
from .sections import (F_MAX_PAPER, PAPER_VALUES, RINALDI_DURATION, RINALDI_PGA_G,
                       S0_PAPER, _gains_table, _modes_table, _section_appendix_a,
                       _section_effort, _section_errata, _section_example1,
                       _section_example2, _section_frequency, _section_spillover,
                       _section_spillover_generic, _section_table1, _section_table2,
                       _section_ucla_design, _section_ucla_forces, _section_versions,
                       _summary)

__all__ = ["reproduce", "design_report", "Report", "ReportTable", "PAPER_VALUES",
           "OutputConflictError", "OutputLockedError"]

# Default number of white-noise realisations for Table 1: seeds 0..99, the
# seeds of every Table 1 statistic in the report, the errata and the
# notebooks (about 0.07 s each).
DEFAULT_SEEDS = 100

# What reports written before the markers (and the manifest) began with.
_LEGACY_MD_TITLES = ("# modalctl: reproduction of Fang, Li & Jeary (2003)\n",
                     "# modalctl design report: ")
_LEGACY_HTML_START = ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'>"
                      "<title>modalctl")
_REPORT_FILES = ("report.md", "report.html")
_ADOPT_MAX_BYTES = 256 * 2**20


def _is_own_markdown(data: bytes) -> bool:
    """report.md carries modalctl's marker (or is a pre-marker modalctl report)."""
    text = data.decode("utf-8", errors="replace")
    if text.startswith(_MD_MARKER):
        return True
    return (text.startswith(_LEGACY_MD_TITLES) and "\n**Software**\n" in text
            and "\n| modalctl | " in text)


def _is_own_html(data: bytes) -> bool:
    """report.html carries modalctl's generator meta (or is a pre-marker one)."""
    text = data.decode("utf-8", errors="replace")
    head = text[:2000]
    if head.startswith("<!DOCTYPE html>") and _HTML_MARKER in head:
        return True
    return text.startswith(_LEGACY_HTML_START) and "<caption>Software</caption>" in text


def _adopt_report(folder: Path) -> dict:
    """The files of a report written before manifests existed: {path: sha256}.

    Called for a folder without a manifest. report.md and report.html are
    adopted when they carry modalctl's generator marker (or are the reports
    earlier versions wrote: the title line and the Software table). A
    ``figures/*.png`` file is adopted only if the adopted report.md links it
    and the adopted report.html embeds exactly its bytes. Nothing else is
    adopted.
    """
    from ..io.output import sha256, sha256_file
    adopted: dict = {}
    texts = {}
    for rel, check in zip(_REPORT_FILES, (_is_own_markdown, _is_own_html)):
        path = folder / rel
        try:
            st = path.lstat()
            if not path.is_file() or path.is_symlink() or st.st_size > _ADOPT_MAX_BYTES:
                continue
            data = path.read_bytes()
        except OSError:
            continue
        if check(data):
            adopted[rel] = sha256(data)
            texts[rel] = data.decode("utf-8", errors="replace")
    if len(texts) == 2:
        embedded = {sha256(base64.b64decode(m)) for m in re.findall(
            r"data:image/png;base64,([A-Za-z0-9+/=]+)", texts["report.html"])}
        for rel in set(re.findall(r"\]\((figures/[^)\s/]+\.png)\)", texts["report.md"])):
            digest = sha256_file(folder / rel)
            if digest is not None and digest in embedded:
                adopted[rel] = digest
    return adopted


def _output_dir(out: Path, force: bool):
    """The locked, checked output folder of a report run."""
    from ..io.output import OutputDir
    return OutputDir(out, force=force, reserved=_REPORT_FILES, adopt=_adopt_report,
                     generator=_generator())


@dataclass(frozen=True, eq=False)
class Report:
    """What a report run wrote and measured.

    Attributes
    ----------
    out : Path
        Output folder.
    markdown, html : Path
        ``report.md`` and ``report.html`` (figures embedded).
    figures : tuple of Path
        The PNG files in ``out/figures``.
    tables : tuple of ReportTable
        Every table of the report.
    elapsed : float
        Run time (s).
    versions : dict
        Versions of Python, modalctl, python-control, numpy, scipy,
        slycot, matplotlib.
    summary : tuple of str
        The key numbers, one sentence each (also at the top of the report).
    """

    out: Path
    markdown: Path
    html: Path
    figures: tuple = field(repr=False)
    tables: tuple = field(repr=False)
    elapsed: float = 0.0
    versions: dict = field(default_factory=dict, repr=False)
    summary: tuple = field(default=(), repr=False)

    def table(self, key: str) -> ReportTable:
        """The table with this key (``"appendix_a"``, ``"example2"``, ...)."""
        for t in self.tables:
            if t.key == key:
                return t
        raise KeyError(f"no table {key!r}; tables: {[t.key for t in self.tables]}")


def _versions() -> dict:
    """`modalctl.versions` (the computing libraries) plus matplotlib."""
    import matplotlib

    from ..io.persistence import versions
    out = dict(versions())
    out["matplotlib"] = matplotlib.__version__
    return out


class _SpilloverCache:
    """`spillover` reports computed once per controller (each integrates PSDs)."""

    def __init__(self, n_modes: int | None = None):
        self._reports: dict = {}
        self.n_modes = n_modes  # the modes each report covers (None: spillover's default)

    def __call__(self, structure, controller, S0: float, f_max: float = F_MAX_PAPER):
        from ..analysis.spillover import spillover
        key = (id(structure), id(controller), S0, f_max)
        if key not in self._reports:
            self._reports[key] = (spillover(structure, controller, S0, f_max=f_max,
                                            n_modes=self.n_modes),
                                  structure, controller)  # keep ids alive
        return self._reports[key][0]


class _Progress:
    """One line per step on stderr (or a user callback)."""

    def __init__(self, progress, total: int, prefix: str):
        if progress is True:
            self.emit = lambda s: print(s, file=sys.stderr, flush=True)
        elif callable(progress):
            self.emit = progress
        else:
            self.emit = None
        self.total, self.k, self.prefix = total, 0, prefix
        self.t0 = time.perf_counter()

    def __call__(self, text: str) -> None:
        self.k += 1
        if self.emit is not None:
            self.emit(f"{self.prefix} [{self.k:2d}/{self.total}] {text} "
                      f"({time.perf_counter() - self.t0:.1f} s)")

    def done(self, text: str) -> None:
        if self.emit is not None:
            self.emit(f"{self.prefix} {text} in {time.perf_counter() - self.t0:.1f} s")


# ---------------------------------------------------------------------------
# reproduce
# ---------------------------------------------------------------------------

def reproduce(out: str | Path = "report", *, record: Any = None,
              scale_record: bool = True, seeds: int = DEFAULT_SEEDS,
              progress: bool | Callable[[str], None] = True,
              force: bool = False) -> Report:
    """Reproduce the paper's examples and write the report.

    Runs Appendix A, Examples 1 and 2, Table 1 (statistically over `seeds`
    white-noise realisations), the frequency-domain comparison of
    uncontrolled, IMSC and MIMSC, the UCLA building's periods and gains for
    xi1 = 1 % and 2 % and Table 2, a section beyond the paper (output
    feedback with a Kalman filter, actuators, sampling, force limits and
    margins: `modalctl.paper.beyond.output_feedback_study`), and writes ``report.md``,
    ``report.html`` (self-contained, figures as base64 PNG) and
    ``figures/<name>-<hash>.png`` into `out`.

    The folder is written safely (`modalctl.io.output`): it is locked for the
    run (``out/.modalctl.lock``), every file is staged and moved into place
    atomically, ``out/.modalctl-manifest.json`` records what the run wrote
    with each file's SHA-256, and a rerun deletes or overwrites only files
    the manifest vouches for. Files of the user's in `out` are never
    touched.

    Parameters
    ----------
    out : str or Path, optional
        Output folder (created if missing).
    record : GroundMotion, str or Path, optional
        Ground motion for the UCLA case (Table 2), or a record file read
        with `read_record`. Default: the synthetic `near_fault_substitute`,
        named as such in the report.
    scale_record : bool, optional
        Scale a given record to the paper's PGA 0.58 g and keep its first
        15 s, as the paper's Rinaldi record (default True).
    seeds : int, optional
        Number of realisations for Table 1, seeds 0..seeds-1 (default 100:
        seeds 0-99, as in the errata and the notebooks; about 0.07 s each).
    progress : bool or callable, optional
        Print one line per step to stderr (default), or pass each line to a
        callable; False for silence.
    force : bool, optional
        Overwrite a file at one of the report's own paths (``report.md``,
        ``report.html``, its figures) that modalctl did not write (default
        False: refuse). Never deletes any other file.

    Returns
    -------
    Report
        Paths, tables, run time and versions.

    Raises
    ------
    TypeError, ValueError
        For a bad `seeds` or `record`.
    OutputConflictError
        (a `FileExistsError`) If a file at one of the report's paths was not
        written by modalctl and `force` is False; nothing is written.
    OutputLockedError
        (a `FileExistsError`) If another run holds the folder's lock.
    OSError
        If writing fails; the previous report in `out` is left intact.

    See Also
    --------
    design_report : the same kind of report for a user's design file.
    modalctl.paper.tables.table1_statistics, modalctl.paper.tables.table2
        The paper's Tables 1 and 2, which the report shows.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       every table and example this report reproduces.

    Examples
    --------
    >>> import modalctl, tempfile
    >>> rep = modalctl.reproduce(tempfile.mkdtemp(), seeds=2,
    ...                          progress=False)        # doctest: +SKIP
    >>> rep.table("example2").row("s_1 (N/m)")[:3]       # doctest: +SKIP
    ('s_1 (N/m)', '8725', '8730')
    """
    from . import examples
    from ..excitation.ground_motion import GroundMotion, band_limited_white_noise
    from ..design.imsc import imsc
    from ..design.mimsc import mimsc
    from ..model.modal_analysis import modal_analysis
    from .tables import PAPER_TABLE_UNITS, table1_statistics
    from ..excitation.records import read_record
    from ..analysis.simulate import compare

    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)):
        raise TypeError(f"seeds must be an int, got {type(seeds).__name__}")
    if seeds < 1:
        raise ValueError(f"seeds must be at least 1, got {seeds}")
    t0 = time.perf_counter()
    out = Path(out)
    step = _Progress(progress, 13, "modalctl reproduce")
    spill = _SpilloverCache()
    substitute = record is None
    if record is not None and not isinstance(record, GroundMotion):
        step("reading the record " + str(record))
        record = read_record(record)
    else:
        step("UCLA excitation: " + ("synthetic substitute for Rinaldi" if substitute
                                    else f"record {record.name!r}"))
    if record is not None and scale_record:
        record = record.scaled_to_pga(RINALDI_PGA_G, units="g")
        if record.duration > RINALDI_DURATION:
            record = record.truncated(RINALDI_DURATION)
    doc = _Document("modalctl: reproduction of Fang, Li & Jeary (2003)", out)
    doc.para("J.Q. Fang, Q.S. Li, A.P. Jeary, \"Modified independent modal space "
             "control of m.d.o.f. systems\", *Journal of Sound and Vibration* 261 "
             "(2003) 421-441. Every table of the paper beside the values "
             "modalctl computes, with the relative difference (computed - paper) "
             "/ |paper|. SI units unless a column says otherwise. Generated by "
             "`modalctl reproduce`.")
    summary_at = len(doc.blocks)

    # The folder is locked and checked for foreign report files before the
    # work starts; everything is written at the end, atomically.
    with _output_dir(out, force) as dest:
        step("Appendix A: modal analysis of the six-story building")
        b = examples.six_story()
        mm = modal_analysis(b)
        _section_appendix_a(doc, mm)

        step("Example 1: IMSC design and spillover variances")
        c_imsc = imsc(b, 1, np.diag([57.2, 1.0]), 2.0)
        _section_example1(doc, b, c_imsc, mm, S0_PAPER, spill)

        step("Example 2: MIMSC design")
        c_mimsc = mimsc(b, 1, 1e5, 1e5, 0.1)
        _section_example2(doc, c_mimsc)

        step(f"Table 1: {seeds} white-noise realisations")
        st = table1_statistics(n_seeds=seeds, S0=S0_PAPER, f_max=F_MAX_PAPER)
        doc.heading(2, "Example 2 results: Table 1")
        _section_table1(doc, st)

        step("time histories and higher-mode contributions (Figs. 2-8)")
        motion = band_limited_white_noise(S0_PAPER, F_MAX_PAPER, st.duration,
                                          st.dt, seed=st.seeds[0])
        labels = ("MIMSC (Ex. 2)", "IMSC (Ex. 1)")
        cmp = compare(b, [c_mimsc, c_imsc], motion, labels=labels,
                      units=PAPER_TABLE_UNITS)
        figure = _Figures(doc)
        _six_story_figures(figure, b, motion, cmp, c_imsc, c_mimsc, labels,
                           st.seeds[0], S0_PAPER, F_MAX_PAPER)

        step("frequency domain: Bode, poles, damping, H2 (six-story)")
        doc.heading(2, "Frequency domain: uncontrolled, IMSC and MIMSC "
                       "(six-story building)")
        doc.para("Closed loops of the full 6-DOF structure (python-control "
                 "StateSpace, input a_g). Channels are selected by signal "
                 "name; H2 norms by `control.norm`, checked against "
                 "Lyapunov solutions.")
        freq = _section_frequency(doc, b, {"IMSC (Ex. 1)": c_imsc,
                                           "MIMSC (Ex. 2)": c_mimsc},
                                  S0_PAPER, "six_story", "roof", spill,
                                  F_MAX_PAPER, figure, "six-story building")
        _section_effort(doc, st, freq["h2"], {"IMSC (Ex. 1)": st.designs[1],
                                              "MIMSC (Ex. 2)": st.designs[0]})

        step("UCLA building: periods and MIMSC gains (xi1 = 1 %, 2 %)")
        models = _section_ucla_design(doc)
        figure(_damping_ratio_figure(), "ucla_damping_ratios",
               "UCLA building (the paper's Fig. 10): Rayleigh damping ratios of "
               "its modes 0-4 (the paper's modes 1-5)")

        step("UCLA building: Table 2 under the "
             + ("substitute record" if substitute else "given record"))
        t2 = _section_table2(doc, record, substitute, models)
        _ucla_figures(figure, t2, substitute)
        forces = _section_ucla_forces(doc, models["periods", 0.01][0],
                                      models["periods", 0.01][2],
                                      t2["periods"].comparisons[0], substitute)

        step("UCLA building: frequency domain and IMSC spillover")
        b_u, _, c_u = models["periods", 0.01]
        doc.heading(3, "UCLA building: frequency domain, and where IMSC spills over")
        m1 = modal_analysis(b_u).m_star[0]
        c_ui = imsc(b_u, 1, np.diag([1e5, 1e5]), examples.UCLA_R1_SI * m1)
        doc.para("Unequal floor masses make the minimum-norm IMSC allocation "
                 "push force into the uncontrolled modes; MIMSC's mass-weighted "
                 "allocation does not. IMSC uses the modal weights MIMSC's "
                 "R = R1 M^-1 amounts to (Q = diag(1e5, 1e5), R = R1 m_1*), so "
                 "the two differ only in the allocation.")
        _section_frequency(doc, b_u, {"IMSC": c_ui, "MIMSC": c_u},
                           S0_PAPER, "ucla", "roof", spill, F_MAX_PAPER, figure,
                           "UCLA building")
        _section_spillover(doc, b_u, {"IMSC": c_ui, "MIMSC": c_u}, spill)

        step("beyond the paper: output feedback and implementation (10-story)")
        _section_beyond(doc, figure, t2["periods"].record)

        step("errata and versions")
        _section_errata(doc)
        vers = _versions()
        _section_versions(doc, vers)

        summary = _summary(doc, st, freq, t2, substitute, forces)
        doc.blocks.insert(summary_at, ("md", "\n".join(f"- {s}" for s in summary)))
        doc.blocks.insert(summary_at, ("h", 2, "Summary"))
        elapsed = time.perf_counter() - t0
        doc.para(f"Run time {elapsed:.1f} s.")
        md, htm = doc.write(dest)
    step("wrote " + str(md) + " and " + str(htm))
    step.done(f"done: {len(doc.tables)} tables, {len(doc.figures)} figures")
    return Report(out, md, htm, tuple(doc.figures), tuple(doc.tables), elapsed,
                  vers, tuple(summary))


# ---------------------------------------------------------------------------
# design_report (modalctl design --out)
# ---------------------------------------------------------------------------

def design_report(design, out: str | Path, *,
                  progress: bool | Callable[[str], None] = True,
                  force: bool = False) -> Report:
    """Report of a user's design file: modes, gains, spillover, frequency domain.

    The modes table, the spillover report, the closed-loop mode tables and
    the H2 table cover the file's evaluation modes
    (`DesignFile.evaluation_modes`, ``[evaluation] modes``: all of them up
    to 200 DOFs, else the first 200, at most 500), which bounds the work a
    file can ask for.

    Parameters
    ----------
    design : DesignFile, str or Path
        A design file (`load_design_file`) or its path.
    out : str or Path
        Output folder for ``report.md``, ``report.html`` and ``figures``,
        written safely as by `reproduce` (lock, manifest, atomic replace).
    progress : bool or callable, optional
        As for `reproduce`.
    force : bool, optional
        As for `reproduce`.

    Returns
    -------
    Report

    Raises
    ------
    DesignFileError
        If the file is invalid or a design is infeasible.
    OutputConflictError, OutputLockedError, OSError
        As for `reproduce`.

    See Also
    --------
    reproduce : the report that reproduces the paper.
    modalctl.load_design_file : reads the design file.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       IMSC and MIMSC, the designs the report evaluates.
    """
    from ..io.design_file import DesignFile, load_design_file
    from ..model.modal_analysis import modal_analysis
    if not isinstance(design, DesignFile):
        design = load_design_file(design)
    t0 = time.perf_counter()
    out = Path(out)
    step = _Progress(progress, 5, "modalctl design")
    # the analysis covers design.evaluation_modes modes ([evaluation] modes)
    N = design.evaluation_modes
    few = N < design.structure.n
    spill = _SpilloverCache(N)
    doc = _Document(f"modalctl design report: {design.name}", out)
    if design.description:
        doc.para(design.description)
    doc.para(f"Design file `{design.path.name}`; {design.structure!r}.")
    with _output_dir(out, force) as dest:
        step("modal analysis")
        mm = modal_analysis(design.structure, N if few else None,
                            normalization=design.normalization)
        doc.heading(2, "Modes")
        if few:
            doc.para(f"The analysis covers the first {N} of the {design.structure.n} "
                     f"modes (`[evaluation] modes`); the closed loops add the static "
                     f"correction of the others.")
        doc.table(_modes_table(mm, design.normalization))
        step("designs: " + ", ".join(design.methods))
        controllers = design.design()
        doc.heading(2, "Gains")
        for kind, c in controllers.items():
            doc.table(_gains_table(kind, c))
        step("spillover")
        doc.heading(2, "Spillover")
        _section_spillover_generic(doc, design, controllers, spill)
        step("frequency domain")
        doc.heading(2, "Frequency domain")
        _section_frequency(doc, design.structure, controllers, design.S0,
                           "design", "top DOF", _stationary_only(spill), design.f_max,
                           None, design.name, n_modes=N if few else None)
        vers = _versions()
        _section_versions(doc, vers)
        elapsed = time.perf_counter() - t0
        md, htm = doc.write(dest)
    step("wrote " + str(md) + " and " + str(htm))
    return Report(out, md, htm, tuple(doc.figures), tuple(doc.tables), elapsed,
                  vers)


def _stationary_only(spill):
    """`spill` that gives None (no report) where no stationary variance exists."""
    from ..io.design_file import _no_stationary_variance

    def call(structure, controller, S0, f_max=F_MAX_PAPER):
        if _no_stationary_variance(controller) is not None:
            return None
        return spill(structure, controller, S0, f_max)
    return call
