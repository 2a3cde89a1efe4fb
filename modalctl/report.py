"""The main job: a report that reproduces the paper, and reports of user designs.

`reproduce` runs the paper's numerical examples 1 and 2 and the UCLA
Math-Science building end to end and writes ``report.md`` and
``report.html`` (figures embedded as base64 PNG) plus ``figures/*.png``:
every table of the paper beside the computed values and their relative
difference, the frequency-domain comparison of the designs (Bode, poles
and zeros, closed-loop modal damping, H2 norms and control effort), the
errata and the versions of the software used. (Singular-value plots of the
drift vector: `singular_values_comparison` and notebook 02.)

`design_report` writes the same kind of report for a user's design file
(`load_design_file`).

Paper values are kept as printed (strings), so the report shows them with
the paper's own digits; computed values are SI internally and converted to
the paper's units only for display.
"""

from __future__ import annotations

import base64
import html
import math
import re
import sys
import time
import warnings
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ._validation import markdown_table

__all__ = ["reproduce", "design_report", "Report", "ReportTable", "PAPER_VALUES"]

#: The paper's printed values (strings, as printed; units in the keys).
PAPER_VALUES = {
    "omega2": ("57.2", "495.4", "1271.4", "2207.4", "3088.9", "3714.2"),
    "k_star_1e9": ("0.0198", "0.1712", "0.4394", "0.7629", "1.0675", "1.2836"),
    "two_xi_omega": ("0.1513", "0.6677", "1.4263", "2.3491", "3.3347", "4.2261"),
    "m_star": "3.456e5",
    "ex1": {"gamma": "0.0044", "beta": "5.6881", "g1": "0.2517", "g2": "0.8606"},
    "ex1_var": {"q": ("2.8227e-6", "3.3262e-6", "17.84"),
                "dq": ("9.8334e-4", "0.0011", "11.86"),
                "ddq": ("0.5448", "0.5687", "4.22")},
    "ex2": {"s1": "8.725e3", "d1": "5.396e5",
            "G1": ("1158", "2249", "3209", "3983", "4525", "4805"),
            "G2": ("71610", "13912", "19848", "24634", "27991", "29717")},
    "imsc_excess": {"a": "16.3", "v": "13.2", "z": "12.1"},
    "ucla_periods": ("0.6828", "0.2198", "0.1248", "0.0870", "0.0712"),
    "ucla": {0.01: {"s1": "4.718e3", "d1": "1.053e4",
                    "G1": ("422.4", "1328.4", "2108.0", "2707.4", "2927.3"),
                    "G2": ("943.0", "2965.7", "4706.4", "6044.4", "6535.4")},
             0.02: {"s1": "4.718e3", "d1": "1.051e4",
                    "G1": ("422.4", "1328.4", "2108.0", "2707.4", "2927.3"),
                    "G2": ("942.1", "2960.0", "4697.3", "6032.8", "6522.8")}},
}

#: The paper's excitation of Examples 1 and 2 and its Rinaldi record.
S0_PAPER = 0.0159
F_MAX_PAPER = 10.0
RINALDI_PGA_G = 0.58
RINALDI_DURATION = 15.0

# Default number of white-noise realisations for Table 1 (a few seconds).
DEFAULT_SEEDS = 20


# ---------------------------------------------------------------------------
# Number formatting
# ---------------------------------------------------------------------------

def _sig_digits(printed: str) -> int:
    """Significant digits of a number as printed ("8.725e3" -> 4, "0.0044" -> 2)."""
    mant = re.split(r"[eE]", printed.strip().lstrip("+-"))[0].replace(".", "")
    mant = mant.lstrip("0")
    return max(len(mant), 1)


def _fmt(x: float, sig: int = 4) -> str:
    """x to `sig` significant digits: fixed for 1e-3 <= |x| < 1e5, else m.mmmeN."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    x = float(x)
    if not math.isfinite(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e5:
        decimals = max(sig - 1 - int(math.floor(math.log10(abs(x)))), 0)
        return f"{round(x, decimals):.{decimals}f}"
    mant, exp = f"{x:.{sig - 1}e}".split("e")
    return f"{mant}e{int(exp)}"


def _diff(computed: float, paper: float) -> str:
    """Relative difference (computed - paper) / |paper| in %."""
    if paper == 0 or not math.isfinite(computed):
        return "–"
    return f"{100 * (computed - paper) / abs(paper):+.2f} %"


def _paper(value: float | None) -> str:
    """A paper value given as a number (shortest form); '' for None."""
    return "" if value is None else f"{value:g}"


def _pm(mean: float, sd: float) -> str:
    return f"{_fmt(mean)} ± {_fmt(sd, 2)}" if math.isfinite(sd) else _fmt(mean)


# ---------------------------------------------------------------------------
# Tables and documents
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ReportTable:
    """A table of the report: a title, a header and rows of text cells.

    Attributes
    ----------
    key : str
        Short identifier (``"example2"``, ``"table1"``, ...).
    title : str
        Caption.
    header : tuple of str
    rows : tuple of tuple of str
    note : str
        Text printed under the table.
    """

    key: str
    title: str
    header: tuple
    rows: tuple
    note: str = ""

    def row(self, first_cell: str) -> tuple:
        """The row whose first cell is `first_cell` (KeyError if none)."""
        for r in self.rows:
            if r[0] == first_cell:
                return r
        raise KeyError(f"no row {first_cell!r} in table {self.key!r}; rows: "
                       f"{[r[0] for r in self.rows]}")

    def column(self, name: str) -> int:
        """Index of the column called `name`."""
        return self.header.index(name)

    def to_markdown(self) -> str:
        """GitHub markdown: bold caption, pipe table, note."""
        esc = [[c.replace("|", "\\|") for c in r] for r in (self.header,) + self.rows]
        # a '*' (k*, m*) inside the bold caption would end the emphasis
        title = self.title.replace("*", "\\*")
        lines = [f"**{title}**", ""] + markdown_table(esc[0], esc[1:])
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines)

    def to_html(self) -> str:
        """An HTML table with caption and note."""
        head = "".join(f"<th>{_inline(c)}</th>" for c in self.header)
        body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r)
                       + "</tr>" for r in self.rows)
        note = f"<p class='note'>{_inline(self.note)}</p>" if self.note else ""
        return (f"<table><caption>{_inline(self.title)}</caption><tr>{head}</tr>"
                f"{body}</table>{note}")

    _repr_html_ = to_html

    def __repr__(self) -> str:
        widths = [max(len(r[k]) for r in (self.header,) + self.rows)
                  for k in range(len(self.header))]
        lines = [f"ReportTable({self.key!r}: {self.title})"]
        lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths))
                  for r in (self.header,) + self.rows]
        return "\n".join(lines)


def _comparison_table(key: str, title: str, items, note: str = "",
                      computed_header: Sequence[str] = ("computed",)) -> ReportTable:
    """Rows (quantity, paper as printed, computed..., rel. diff...) from items.

    Each item is (quantity, paper string, computed value(s)); computed values
    are shown to the paper's significant digits (at least 4).
    """
    header = ["quantity", "paper"]
    for h in computed_header:
        header += [h, "difference" if len(computed_header) == 1
                   else f"difference ({h.split('(')[-1].rstrip(')')})"]
    rows = []
    for quantity, printed, computed in items:
        values = computed if isinstance(computed, (list, tuple)) else [computed]
        paper = float(printed)
        sig = max(_sig_digits(printed), 4)
        row = [quantity, _fmt(paper, _sig_digits(printed))]
        for v in values:
            if quantity.endswith("(%)"):
                # a percentage: compare in percentage points
                row += [f"{v:.2f}", f"{v - paper:+.2f} points"]
            else:
                row += [_fmt(v, sig), _diff(v, paper)]
        rows.append(tuple(row))
    return ReportTable(key, title, tuple(header), tuple(rows), note)


_INLINE_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")
_ITALIC = re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def _inline(text: str) -> str:
    """Escape text for HTML and render `code`, **bold**, *italic*, [links](url)."""
    parts = _INLINE_CODE.split(text)
    out = []
    for k, part in enumerate(parts):
        if k % 2:
            out.append(f"<code>{html.escape(part)}</code>")
            continue
        s = html.escape(part, quote=False)
        s = _BOLD.sub(r"<strong>\1</strong>", s)
        s = _ITALIC.sub(r"<em>\1</em>", s)
        s = _LINK.sub(r'<a href="\2">\1</a>', s)
        out.append(s)
    return "".join(out)


def markdown_to_html(text: str) -> str:
    """HTML for the small Markdown subset of the docs (headings, lists, tables).

    Written here because no Markdown package is a dependency; it handles
    ATX headings, paragraphs, bullet and numbered lists with continuation
    lines, pipe tables, fenced code blocks and inline code/bold/italic/links.
    """
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        if line.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            out.append("<pre><code>" + html.escape("\n".join(lines[i + 1:j]))
                       + "</code></pre>")
            i = j + 1
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", line)
        if m:
            level = len(m.group(1))
            out.append(f"<h{level}>{_inline(m.group(2))}</h{level}>")
            i += 1
            continue
        if line.lstrip().startswith("|"):
            j = i
            rows = []
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                cells = [c.strip() for c in
                         re.split(r"(?<!\\)\|", lines[j].strip().strip("|"))]
                if not all(re.fullmatch(r":?-+:?", c) for c in cells if c):
                    rows.append([c.replace("\\|", "|") for c in cells])
                j += 1
            if rows:
                head = "".join(f"<th>{_inline(c)}</th>" for c in rows[0])
                body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r)
                               + "</tr>" for r in rows[1:])
                out.append(f"<table><tr>{head}</tr>{body}</table>")
            i = j
            continue
        m = re.match(r"^\s*([-*]|\d+\.)\s+", line)
        if m:
            ordered = m.group(1)[0].isdigit()
            items: list[str] = []
            j = i
            while j < len(lines) and lines[j].strip():
                mm = re.match(r"^\s*([-*]|\d+\.)\s+(.*)$", lines[j])
                if mm:
                    items.append(mm.group(2))
                else:
                    items[-1] += " " + lines[j].strip()
                j += 1
            tag = "ol" if ordered else "ul"
            out.append(f"<{tag}>" + "".join(f"<li>{_inline(t)}</li>" for t in items)
                       + f"</{tag}>")
            i = j
            continue
        j = i
        para = []
        while j < len(lines) and lines[j].strip() and not re.match(
                r"^(#{1,6}\s|```|\s*\||\s*([-*]|\d+\.)\s)", lines[j]):
            para.append(lines[j].strip())
            j += 1
        out.append(f"<p>{_inline(' '.join(para))}</p>")
        i = j
    return "\n".join(out)


class _Document:
    """Blocks of a report, rendered to Markdown and to self-contained HTML."""

    def __init__(self, title: str, out: Path):
        self.title = title
        self.out = out
        self.figdir = out / "figures"
        self.blocks: list[tuple] = []
        self.tables: list[ReportTable] = []
        self.figures: list[Path] = []

    def heading(self, level: int, text: str) -> None:
        self.blocks.append(("h", level, text))

    def para(self, text: str) -> None:
        self.blocks.append(("md", text))

    def markdown(self, text: str) -> None:
        self.blocks.append(("md", text))

    def table(self, table: ReportTable) -> ReportTable:
        self.tables.append(table)
        self.blocks.append(("table", table))
        return table

    def figure(self, fig, name: str, caption: str) -> Path:
        """Save a matplotlib Figure (or python-control ControlPlot) as PNG."""
        import matplotlib.pyplot as plt
        fig = getattr(fig, "figure", fig)
        self.figdir.mkdir(parents=True, exist_ok=True)
        path = self.figdir / f"{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        self.figures.append(path)
        self.blocks.append(("figure", path, caption))
        return path

    def to_markdown(self) -> str:
        parts = [f"# {self.title}"]
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                parts.append("#" * block[1] + " " + block[2])
            elif kind == "md":
                parts.append(block[1])
            elif kind == "table":
                parts.append(block[1].to_markdown())
            elif kind == "figure":
                rel = block[1].relative_to(self.out).as_posix()
                parts.append(f"![{block[2]}]({rel})\n\n*{block[2]}*")
        return "\n\n".join(parts) + "\n"

    def to_html(self) -> str:
        body = [f"<h1>{html.escape(self.title)}</h1>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                body.append(f"<h{block[1]}>{_inline(block[2])}</h{block[1]}>")
            elif kind == "md":
                body.append(markdown_to_html(block[1]))
            elif kind == "table":
                body.append(block[1].to_html())
            elif kind == "figure":
                data = base64.b64encode(block[1].read_bytes()).decode("ascii")
                body.append(f"<figure><img alt='{html.escape(block[2], quote=True)}' "
                            f"src='data:image/png;base64,{data}'/><figcaption>"
                            f"{_inline(block[2])}</figcaption></figure>")
        style = ("body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em;"
                 "line-height:1.4}table{border-collapse:collapse;margin:1em 0}"
                 "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
                 "td:first-child,th:first-child{text-align:left}caption{font-weight:"
                 "bold;text-align:left;padding:4px 0}img{max-width:100%}"
                 "figcaption{font-style:italic}p.note{font-size:90%;color:#444}"
                 "code{background:#f3f3f3}")
        return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>"
                f"{html.escape(self.title)}</title><style>{style}</style></head>"
                f"<body>\n" + "\n".join(body) + "\n</body></html>\n")

    def write(self) -> tuple[Path, Path]:
        self.out.mkdir(parents=True, exist_ok=True)
        md, htm = self.out / "report.md", self.out / "report.html"
        md.write_text(self.to_markdown(), encoding="utf-8")
        htm.write_text(self.to_html(), encoding="utf-8")
        # A figure left from an earlier run into the same folder would sit
        # beside this report without belonging to it.
        if self.figdir.is_dir():
            for old in set(self.figdir.glob("*.png")) - set(self.figures):
                old.unlink()
        return md, htm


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

    from .persistence import versions
    out = dict(versions())
    out["matplotlib"] = matplotlib.__version__
    return out


class _SpilloverCache:
    """`spillover` reports computed once per controller (each integrates PSDs)."""

    def __init__(self):
        self._reports: dict = {}

    def __call__(self, structure, controller, S0: float, f_max: float = F_MAX_PAPER):
        from .spillover import spillover
        key = (id(structure), id(controller), S0, f_max)
        if key not in self._reports:
            self._reports[key] = (spillover(structure, controller, S0, f_max=f_max),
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


def _errata_text() -> str | None:
    """docs/errata.md of the source tree, headings moved one level down."""
    path = Path(__file__).resolve().parents[1] / "docs" / "errata.md"
    if not path.is_file():
        return None
    text = path.read_text(encoding="utf-8")
    return re.sub(r"^(#{1,5}) ", r"#\1 ", text, flags=re.M)


# ---------------------------------------------------------------------------
# The sections of the reproduction report
# ---------------------------------------------------------------------------

def _section_appendix_a(doc: _Document, mm) -> None:
    P = PAPER_VALUES
    items = [(f"omega_{j + 1}^2 (rad^2/s^2)", P["omega2"][j], mm.omega[j] ** 2)
             for j in range(6)]
    items += [(f"k_{j + 1}* (1e9 N/m)", P["k_star_1e9"][j], mm.k_star[j] / 1e9)
              for j in range(6)]
    items += [(f"2 xi_{j + 1} omega_{j + 1} (1/s)", P["two_xi_omega"][j],
               mm.two_xi_omega[j]) for j in range(6)]
    items.append(("m_j* (kg), every mode", P["m_star"], float(mm.m_star[0])))
    doc.heading(2, "Appendix A: modal properties of the six-story building")
    doc.para("Floor mass 3.456e5 kg, story stiffness 3.405e8 N/m, modal damping "
             "1-3.5 %, mode shapes of unit length (the paper's normalisation).")
    doc.table(_comparison_table(
        "appendix_a", "Appendix A: omega^2, k*, 2 xi omega, m*", items,
        "Appendix A was computed with k = 3.404e5 kN/m (Yang et al.), not the "
        "stated 3.405e5, hence the +0.03 % (omega_1^2 is printed to 3 digits); "
        "its 2 xi_6 omega_6 = 4.2261 is a misprint (see the errata)."))


def _section_example1(doc: _Document, b, c_imsc, mm, S0: float, spill) -> Any:
    P = PAPER_VALUES["ex1"]
    gamma = float(c_imsc.g1[0] / mm.omega[0] ** 2)
    beta = float(c_imsc.g2[0] / mm.two_xi_omega[0])
    doc.heading(2, "Example 1: IMSC of the first mode")
    doc.para("Q = diag(57.2, 1), R = 2 (Eqs. 13-22), V_c1 = -g1 q1 - g2 dq1 "
             "with g1 = gamma omega_1^2 and g2 = 2 beta xi_1 omega_1.")
    doc.table(_comparison_table(
        "example1", "Example 1: IMSC gains (Eq. 22)",
        [("gamma", P["gamma"], gamma), ("beta", P["beta"], beta),
         ("g1 (1/s^2)", P["g1"], float(c_imsc.g1[0])),
         ("g2 (1/s)", P["g2"], float(c_imsc.g2[0]))],
        "The paper rounds gamma to 0.0044 before computing beta and the gains."))
    rep = spill(b, c_imsc, S0)
    k = 0  # mode 2 is the first uncontrolled mode
    V = PAPER_VALUES["ex1_var"]
    items = []
    for key, var, unit in (("q", rep.var_q, "m^2"), ("dq", rep.var_dq, "m^2/s^2"),
                           ("ddq", rep.var_ddq, "m^2/s^4")):
        items.append((f"var {key}_2 without control force ({unit})", V[key][0],
                      float(var["without"][k])))
        items.append((f"var {key}_2 with control force ({unit})", V[key][1],
                      float(var["with"][k])))
        items.append((f"increase of var {key}_2 (%)", V[key][2],
                      float(rep.change_pct[key][k])))
    doc.table(_comparison_table(
        "example1_spillover",
        f"Example 1: variances of mode 2 under white noise S0 = {S0:g} m^2/s^3 "
        f"(two-sided; acceleration band 0-{F_MAX_PAPER:g} Hz)", items,
        "Not reproducible: with the valid (Moore-Penrose) allocation, D = I and "
        "equal floor masses IMSC puts no force into mode 2, so 'with' equals "
        "'without' (spillover index "
        f"{c_imsc.spillover_index:.2g}); the paper's variances also do not follow "
        "from its Eqs. (29d-f). See the errata."))
    return rep


def _section_example2(doc: _Document, c_mimsc) -> None:
    P = PAPER_VALUES["ex2"]
    items = [("s_1 (N/m)", P["s1"], float(c_mimsc.s[0])),
             ("d_1 (N s/m)", P["d1"], float(c_mimsc.d[0]))]
    items += [(f"G1[{i + 1}] (N/m)", P["G1"][i], float(c_mimsc.G1[i, 0]))
              for i in range(6)]
    items += [(f"G2[{i + 1}] (N s/m)", P["G2"][i], float(c_mimsc.G2[i, 0]))
              for i in range(6)]
    doc.heading(2, "Example 2: MIMSC of the first mode")
    doc.para("Q1 = Q2 = 1e5, R = 0.1 M^-1 (Eq. 52); gains from the Riccati "
             "solution (Eq. 51 with its missing factor 2 restored).")
    doc.table(_comparison_table(
        "example2", "Example 2: MIMSC gains s1, d1 (Eq. 50) and G1, G2 (Eq. 40)",
        items, "The paper's G2[2..6] lost a digit (x10: 13912 for 1.3997e5, ...); "
               "its d1 and G2[1] are 0.6 % low because its Eq. (51) lacks a factor "
               "2 (see the errata)."))


def _section_table1(doc: _Document, st) -> tuple[ReportTable, ReportTable]:
    designs = st.designs
    header = ["quantity", "paper uncontrolled", "uncontrolled (mean ± sd)",
              "difference", "paper MIMSC", f"{designs[0]} (mean ± sd)",
              "difference"] + [f"{d} (mean ± sd)" for d in designs[1:]]
    rows = []
    for r in st.table():
        q = r["quantity"]
        red = q.startswith("reduction")

        def diff(mean, paper):
            if paper is None or mean is None:
                return ""
            if red:
                return f"{mean - paper:+.1f} points"
            return _diff(mean, paper)
        unc = "" if r["uncontrolled mean"] is None else _pm(r["uncontrolled mean"],
                                                             r["uncontrolled sd"])
        row = [q, _paper(r["paper uncontrolled"]),
               unc, diff(r["uncontrolled mean"], r["paper uncontrolled"]),
               _paper(r["paper MIMSC"]),
               _pm(r[f"{designs[0]} mean"], r[f"{designs[0]} sd"]),
               diff(r[f"{designs[0]} mean"], r["paper MIMSC"])]
        row += [_pm(r[f"{d} mean"], r[f"{d} sd"]) for d in designs[1:]]
        rows.append(tuple(row))
    t1 = doc.table(ReportTable(
        "table1",
        f"Table 1: roof of the six-story building, mean ± sd over {st.n_seeds} "
        f"realisations of band-limited white noise (S0 = {st.S0:g} m^2/s^3, "
        f"0-{st.f_max:g} Hz, {st.duration:g} s, dt = {st.dt:g} s, seeds "
        f"{st.seeds[0]}..{st.seeds[-1]}); the paper shows one realisation",
        tuple(header), tuple(rows),
        "The excitation is random: only statistics are reproducible. The paper "
        "does not give its record length; 20 s from rest is assumed. Reductions "
        "are per realisation; their differences are in percentage points."))
    # IMSC against MIMSC: the paper's 16.3 %, 13.2 %, 12.1 % (acc, vel, disp).
    excess_rows = []
    for g, col in (("a", "max acc (cm/s^2)"), ("v", "max vel (cm/s)"),
                   ("z", "max disp (cm)")):
        m = st.mean(designs[0], col)
        cells = [f"{col.replace('max ', 'peak roof ')}: IMSC above MIMSC (%)",
                 PAPER_VALUES["imsc_excess"][g]]
        for d in designs[1:]:
            cells.append(f"{100 * (st.mean(d, col) - m) / m:+.1f}")
        excess_rows.append(tuple(cells))
    t1b = doc.table(ReportTable(
        "imsc_vs_mimsc", "Section 6: how much larger the IMSC responses are than "
                         "MIMSC's (mean peaks)",
        ("quantity", "paper") + tuple(designs[1:]), tuple(excess_rows),
        "With the same modal weights (R = R1 m_1*) IMSC and MIMSC are the same "
        "controller here (D = I, equal masses): no spillover, no difference. "
        "With Example 1's weights IMSC is a weaker controller, not a "
        "spillover-prone one."))
    return t1, t1b


def _section_frequency(doc: _Document, b, designs: dict, S0: float,
                       prefix: str, roof_label: str, spill, f_max: float) -> dict:
    """Bode, poles and zeros, closed-loop damping and H2 tables."""
    from .closed_loop import closed_loop
    from .frequency import (bode_comparison, h2_table, h2_variance_check,
                            modal_damping_table, pole_zero_comparison)
    n = b.n
    systems = {"uncontrolled": closed_loop(b)}
    systems.update({k: closed_loop(b, c) for k, c in designs.items()})
    doc.figure(bode_comparison(systems, [f"z[{n - 1}]", f"a[{n - 1}]", "drift[0]"]),
               f"{prefix}_bode",
               f"Bode magnitude from a_g to {roof_label} displacement (m per m/s^2), "
               f"absolute acceleration and first-story drift")
    # Real-axis range of every pole and zero of the plotted channel: the
    # default equal scaling squeezes lightly damped poles onto the axis.
    re_parts = np.concatenate([np.concatenate([s.poles().real, s[[f"z[{n - 1}]"],
                                               ["ag"]].zeros().real])
                               for s in systems.values()])
    lo, hi = min(re_parts.min(), 0.0), max(re_parts.max(), 0.0)
    pad = 0.1 * (hi - lo)
    doc.figure(pole_zero_comparison(systems, f"z[{n - 1}]",
                                    xlim=(lo - pad, hi + pad), scaling="auto"),
               f"{prefix}_pole_zero",
               f"Closed-loop poles (x) and zeros (o) of a_g to {roof_label} "
               f"displacement")
    tables = {}
    for label, c in designs.items():
        dt = modal_damping_table(systems[label], c)
        rows = tuple((str(r["mode"]), "yes" if r["controlled"] else "no",
                      _fmt(r["wn"]), _fmt(r["f"]), f"{100 * r['zeta']:.3f}",
                      _fmt(r["wn_open"]), f"{100 * r['zeta_open']:.3f}",
                      _fmt(r["wn_design"]) if r["controlled"] else "–",
                      f"{100 * r['zeta_design']:.3f}" if r["controlled"] else "–")
                     for r in dt.rows())
        tables[label] = doc.table(ReportTable(
            f"{prefix}_damping_{_slug(label)}",
            f"Closed-loop modes with {label} (control.damp, matched to the "
            f"structure's modes)",
            ("mode", "controlled", "wn (rad/s)", "f (Hz)", "zeta (%)",
             "open-loop wn", "open-loop zeta (%)", "designed wn", "designed zeta (%)"),
            rows, "With full-state feedback through the exact modal filter the "
                  "closed loop is block-triangular in modal coordinates, so control "
                  "spillover does not move the uncontrolled poles (it shows in the "
                  "responses and zeros instead); they move when the controller acts "
                  "on a structure other than its design model."))
    outputs = [f"z[{n - 1}]", f"a[{n - 1}]", "drift[0]", f"u[{b.m - 1}]", "u"]
    ht = h2_table(systems, outputs, S0)
    units = {"z": ("cm", 100), "a": ("cm/s^2", 100), "drift": ("cm", 100),
             "u": ("kN", 1e-3)}
    rows = []
    for j, ch in enumerate(ht.channels):
        unit, f = units[ch.split("[")[0]]
        name = "all forces (vector)" if ch == "u" else ch
        rows.append((f"{name} RMS ({unit})",) + tuple(
            _fmt(f * ht.rms[i, j]) for i in range(len(ht.designs))))
    for j, ch in enumerate(ht.channels):
        rows.append((f"{'u (vector)' if ch == 'u' else ch}: H2 norm "
                     f"({ht.units[j]} s^1.5)",) + tuple(
            _fmt(ht.h2[i, j]) for i in range(len(ht.designs))))
    tables["h2"] = doc.table(ReportTable(
        f"{prefix}_h2", f"H2 norms from a_g and stationary RMS under white noise "
                        f"S0 = {S0:g} m^2/s^3 (two-sided): RMS = sqrt(2 pi S0) "
                        f"||G||_2", ("channel",) + ht.designs, tuple(rows),
        "Whole-line white noise: the RMS of band-limited (0-10 Hz) noise is "
        "lower for channels with content above 10 Hz, chiefly acceleration. The "
        "u rows are the price of each design."))
    check_rows = []
    for label, c in designs.items():
        rep = spill(b, c, S0, f_max) if len(c.modes) < b.n else None
        if rep is None:
            continue
        chk = h2_variance_check(b, c, S0, spillover_report=rep)
        for r in chk.rows()[:3]:
            check_rows.append((f"{label}: {r['quantity']} ({r['unit']})",
                               f"{r['h2']:.6g}", f"{r['lyapunov']:.6g}",
                               f"{r['rel_diff']:.1e}"))
    tables["check"] = doc.table(ReportTable(
        f"{prefix}_h2_check", "sigma^2 = 2 pi S0 ||G||_2^2 (control.norm) against "
                              "Lyapunov solutions (physical closed loop; modal "
                              "variances of the spillover report)",
        ("quantity", "from H2 norm", "from Lyapunov", "relative difference"),
        tuple(check_rows)))
    return {"systems": systems, "h2": ht, "tables": tables}


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _section_ucla_design(doc: _Document) -> dict:
    from . import examples
    from .mimsc import mimsc
    from .modal_analysis import modal_analysis
    P = PAPER_VALUES
    models = {}
    for masses in ("gains", "periods"):
        for xi in (0.01, 0.02):
            b = examples.ucla_math_science(xi, masses=masses)
            c = mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
            models[masses, xi] = (b, modal_analysis(b), c)
    doc.heading(2, "Section 7: the UCLA Math-Science building")
    doc.para("K is Eq. (53). The paper's printed masses are a copy of its periods, "
             "so two mass models are used: masses identified from K and the "
             "periods (`masses=\"periods\"`, the default model) and the masses "
             "implied by the paper's gains G1 (`masses=\"gains\"`, which reproduce "
             "the paper's design). Rayleigh damping with xi1 at modes 1 and 2; "
             "MIMSC with Q1 = Q2 = 1e5 and R1 = 1e-4 in SI (the paper's R1 = 0.1 "
             "in kN, t, s units); five control forces.")
    items = [(f"T_{j + 1} (s)", P["ucla_periods"][j],
              [float(models["periods", 0.01][1].periods[j]),
               float(models["gains", 0.01][1].periods[j])]) for j in range(5)]
    doc.table(_comparison_table(
        "ucla_periods", "UCLA building: natural periods", items,
        "The gains-implied masses reproduce T_1 but not the higher periods.",
        computed_header=("computed (masses=periods)", "computed (masses=gains)")))
    for xi in (0.01, 0.02):
        pv = P["ucla"][xi]
        cg, cp = models["gains", xi][2], models["periods", xi][2]
        items = [("s_1 (kN/m)", pv["s1"], [cg.s[0] / 1e3, cp.s[0] / 1e3]),
                 ("d_1 (kN s/m)", pv["d1"], [cg.d[0] / 1e3, cp.d[0] / 1e3])]
        items += [(f"G1[{i + 1}] (kN/m)", pv["G1"][i],
                   [cg.G1[i, 0] / 1e3, cp.G1[i, 0] / 1e3]) for i in range(5)]
        items += [(f"G2[{i + 1}] (kN s/m)", pv["G2"][i],
                   [cg.G2[i, 0] / 1e3, cp.G2[i, 0] / 1e3]) for i in range(5)]
        doc.table(_comparison_table(
            f"ucla_gains_xi{round(100 * xi)}",
            f"UCLA building, xi1 = {100 * xi:g} %: MIMSC gains (Eqs. 54, 55)",
            items, computed_header=("computed (masses=gains)",
                                    "computed (masses=periods)")))
    return models


def _section_table2(doc: _Document, record, substitute: bool, models) -> dict:
    from .paper import table2
    results = {m: table2(record, masses=m) for m in ("periods", "gains")}
    rows = []
    cols = ("uncontrolled (cm)", "controlled (cm)", "reduction (%)",
            "force at roof (kN)")
    for k, xi in enumerate((0.01, 0.02)):
        rp, rg = results["periods"].rows[k], results["gains"].rows[k]
        for c in cols:
            paper = rp[f"paper {c}"]
            if c.endswith("(%)"):
                def d(v):
                    return f"{v - paper:+.2f} points"
            else:
                d = partial(_diff, paper=paper)
            rows.append((f"xi1 = {100 * xi:g} %: {c}", _paper(paper),
                         _fmt(rp[c]), d(rp[c]), _fmt(rg[c]), d(rg[c])))
    rec = results["periods"].record
    what = ("a SUBSTITUTE for the Rinaldi record (synthetic near-fault motion, "
            "not the recorded one)" if substitute else f"the record {rec.name!r}")
    doc.table(ReportTable(
        "table2", f"Table 2: peak roof displacement of the UCLA building under "
                  f"{what}, PGA {rec.pga_g:.3g} g, {rec.duration:g} s",
        ("quantity", "paper", "computed (masses=periods)", "difference",
         "computed (masses=gains)", "difference"), tuple(rows),
        "The paper's record is the Northridge 1994 Rinaldi accelerogram (PGA "
        "0.58 g, 15 s), which cannot be shipped; pass it with "
        "`modalctl reproduce --record FILE`. A different record gives different "
        "peaks: only the reduction is comparable in kind."))
    return results


# ---------------------------------------------------------------------------
# reproduce
# ---------------------------------------------------------------------------

def reproduce(out: str | Path = "report", *, record: Any = None,
              scale_record: bool = True, seeds: int = DEFAULT_SEEDS,
              progress: bool | Callable[[str], None] = True) -> Report:
    """Reproduce the paper's examples and write the report.

    Runs Appendix A, Examples 1 and 2, Table 1 (statistically over `seeds`
    white-noise realisations), the frequency-domain comparison of
    uncontrolled, IMSC and MIMSC, the UCLA building's periods and gains for
    xi1 = 1 % and 2 % and Table 2, and writes ``report.md``,
    ``report.html`` (self-contained, figures as base64 PNG) and
    ``figures/*.png`` into `out`.

    Parameters
    ----------
    out : str or Path, optional
        Output folder (created; existing report files are overwritten).
    record : GroundMotion, str or Path, optional
        Ground motion for the UCLA case (Table 2), or a record file read
        with `read_record`. Default: the synthetic `near_fault_substitute`,
        named as such in the report.
    scale_record : bool, optional
        Scale a given record to the paper's PGA 0.58 g and keep its first
        15 s, as the paper's Rinaldi record (default True).
    seeds : int, optional
        Number of realisations for Table 1 (default 20; each takes ~0.3 s).
    progress : bool or callable, optional
        Print one line per step to stderr (default), or pass each line to a
        callable; False for silence.

    Returns
    -------
    Report
        Paths, tables, run time and versions.

    Raises
    ------
    TypeError, ValueError
        For a bad `seeds` or `record`.

    Examples
    --------
    >>> import modalctl, tempfile
    >>> rep = modalctl.reproduce(tempfile.mkdtemp(), seeds=2,
    ...                          progress=False)        # doctest: +SKIP
    >>> rep.table("example2").row("s_1 (N/m)")[:3]       # doctest: +SKIP
    ('s_1 (N/m)', '8725', '8730')
    """
    import matplotlib

    from . import examples
    from .ground_motion import GroundMotion, band_limited_white_noise
    from .imsc import imsc
    from .mimsc import mimsc
    from .modal_analysis import modal_analysis
    from .paper import table1_statistics
    from .plots import (plot_ground_motion, plot_higher_mode_contributions,
                        plot_time_histories)
    from .records import read_record
    from .simulate import compare

    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)):
        raise TypeError(f"seeds must be an int, got {type(seeds).__name__}")
    if seeds < 1:
        raise ValueError(f"seeds must be at least 1, got {seeds}")
    t0 = time.perf_counter()
    out = Path(out)
    step = _Progress(progress, 12, "modalctl reproduce")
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

    with warnings.catch_warnings(), matplotlib.rc_context({"figure.max_open_warning": 0}):
        warnings.simplefilter("ignore", category=FutureWarning)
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
        cmp = compare(b, [c_mimsc, c_imsc], motion, labels=labels)
        doc.figure(plot_ground_motion(motion), "six_story_ground_motion",
                   f"Fig. 2: band-limited white noise, S0 = {S0_PAPER} m^2/s^3, "
                   f"0-{F_MAX_PAPER:g} Hz (seed {st.seeds[0]})")
        doc.figure(plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]"]),
                   "six_story_time_histories",
                   "Figs. 3-5: roof absolute acceleration, velocity and "
                   "displacement, uncontrolled and controlled (seed "
                   f"{st.seeds[0]})")
        doc.figure(plot_higher_mode_contributions(b, [c_imsc, c_mimsc], motion,
                                                  labels=labels[::-1]),
                   "six_story_higher_modes",
                   "Figs. 6-8: contribution of the uncontrolled modes 2-6 to "
                   "the roof response (first 5 s)")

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
                                  F_MAX_PAPER)
        _section_effort(doc, st, freq["h2"], {"IMSC (Ex. 1)": st.designs[1],
                                              "MIMSC (Ex. 2)": st.designs[0]})

        step("UCLA building: periods and MIMSC gains (xi1 = 1 %, 2 %)")
        models = _section_ucla_design(doc)

        step("UCLA building: Table 2 under the "
             + ("substitute record" if substitute else "given record"))
        t2 = _section_table2(doc, record, substitute, models)
        rec = t2["periods"].record
        doc.figure(plot_ground_motion(rec, units="g"), "ucla_ground_motion",
                   "Fig. 11: UCLA excitation" + (
                       " (SUBSTITUTE, not the Rinaldi record)" if substitute
                       else ""))
        for k, xi in enumerate((0.01, 0.02)):
            doc.figure(plot_time_histories(t2["periods"].comparisons[k], "z[4]"),
                       f"ucla_roof_xi{round(100 * xi)}",
                       f"Fig. {12 + k}: UCLA roof displacement, xi1 = "
                       f"{100 * xi:g} % (masses=periods)")
        doc.figure(_damping_ratio_figure(), "ucla_damping_ratios",
                   "Fig. 10: Rayleigh damping ratios of the UCLA modes")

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
                           S0_PAPER, "ucla", "roof", spill, F_MAX_PAPER)
        _section_spillover(doc, b_u, {"IMSC": c_ui, "MIMSC": c_u}, spill)

        step("errata and versions")
        errata = _errata_text()
        if errata is None:
            doc.heading(2, "Errata")
            doc.para("docs/errata.md of the source tree is not available here; "
                     "see the project's documentation.")
        else:
            doc.markdown(errata)
        vers = _versions()
        doc.heading(2, "Versions")
        doc.table(ReportTable("versions", "Software", ("package", "version"),
                              tuple(vers.items())))

    summary = _summary(doc, st, freq, t2, substitute)
    doc.blocks.insert(summary_at, ("md", "\n".join(f"- {s}" for s in summary)))
    doc.blocks.insert(summary_at, ("h", 2, "Summary"))
    elapsed = time.perf_counter() - t0
    doc.para(f"Run time {elapsed:.1f} s.")
    md, htm = doc.write()
    step("wrote " + str(md) + " and " + str(htm))
    step.done(f"done: {len(doc.tables)} tables, {len(doc.figures)} figures")
    return Report(out, md, htm, tuple(doc.figures), tuple(doc.tables), elapsed,
                  vers, tuple(summary))


def _section_effort(doc: _Document, st, ht, names: dict) -> None:
    """Peak forces from Table 1 beside the stationary RMS forces from H2."""
    rows = []
    roof = [c for c in ht.channels if c.startswith("u[")][-1]
    for label, design in names.items():
        cols = [c for c in st.samples[design] if c.startswith("max u[")]
        peaks = [st.mean(design, c) for c in cols]
        rows.append((label, _fmt(max(peaks)), _fmt(st.mean(design, cols[-1])),
                     _fmt(1e-3 * ht.value(label, roof)),
                     _fmt(1e-3 * ht.value(label, "u")),
                     _fmt(ht.value(label, "u", "h2"))))
    doc.table(ReportTable(
        "effort", "Control effort on the same footing",
        ("design", "largest peak force (kN, Table 1 mean)",
         "peak roof force (kN, Table 1 mean)",
         f"stationary RMS roof force {roof} (kN)",
         "stationary RMS force vector (kN)", "H2 norm a_g to u (N s^1.5/m)"),
        tuple(rows), "Peaks from the simulations of Table 1; RMS from the H2 "
                     "norms (whole-line white noise of the same S0)."))


def _section_spillover(doc: _Document, b, designs: dict, spill) -> None:
    rows = []
    for label, c in designs.items():
        rep = spill(b, c, S0_PAPER)
        for r in rep.rows():
            rows.append((label, str(r["mode"]), f"{r['var_q_without']:.4g}",
                         f"{r['var_q_with']:.4g}", f"{r['change_q']:+.2f}",
                         f"{r['change_ddq']:+.2f}"))
        rows.append((label, "index", f"{c.spillover_index:.3g}", "", "", ""))
    doc.table(ReportTable(
        "ucla_spillover", "UCLA building (xi1 = 1 %): variances of the uncontrolled "
                          f"modes without and with the control forces (S0 = "
                          f"{S0_PAPER:g} m^2/s^3)",
        ("design", "mode", "var q without (m^2)", "var q with (m^2)",
         "change of var q (%)", "change of var ddq (%)"), tuple(rows),
        "'index' rows: the controller's spillover index ||D P - M Phi_c||_{M^-1} "
        "/ ||M Phi_c||_{M^-1} (0 = no force on any uncontrolled mode)."))


def _damping_ratio_figure():
    """Fig. 10: Rayleigh damping ratio of each UCLA mode for xi1 = 1, 2, 5 %."""
    import matplotlib.pyplot as plt

    from . import examples
    from .modal_analysis import modal_analysis
    fig, ax = plt.subplots(figsize=(6.0, 3.2))
    for xi in (0.01, 0.02, 0.05):
        mm = modal_analysis(examples.ucla_math_science(xi))
        ax.plot(np.arange(1, 6), 100 * mm.xi, "o-", label=f"xi1 = {100 * xi:g} %")
    ax.set_xlabel("mode")
    ax.set_ylabel("damping ratio (%)")
    ax.set_xticks(range(1, 6))
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def _summary(doc: _Document, st, freq, t2, substitute: bool) -> list[str]:
    """Key numbers, from the report's own tables."""
    def tab(key):
        return next(t for t in doc.tables if t.key == key)
    ex2 = tab("example2")
    s1, d1 = ex2.row("s_1 (N/m)"), ex2.row("d_1 (N s/m)")
    ex1 = tab("example1")
    g1, g2 = ex1.row("g1 (1/s^2)"), ex1.row("g2 (1/s)")
    ua = tab("ucla_gains_xi1").row("s_1 (kN/m)")
    mimsc = st.designs[0]
    red = st.mean(mimsc, "reduction max disp (cm)")
    ht = freq["h2"]
    z = [c for c in ht.channels if c.startswith("z[")][0]
    r0, r1, r2 = (100 * ht.value(d, z) for d in ht.designs)
    t2r = t2["periods"].rows[0]
    zeta_u = tab("ucla_damping_mimsc").row("1")[4]
    out = [
        f"Example 1 (IMSC): g1 = {g1[2]}, g2 = {g2[2]} (paper {g1[1]}, {g2[1]}; "
        f"the paper carries rounded gamma, beta forward).",
        f"Example 2 (MIMSC): s1 = {s1[2]} N/m, d1 = {d1[2]} N s/m (paper {s1[1]}, "
        f"{d1[1]}: Eq. 51 misses a factor 2).",
        f"Table 1: MIMSC reduces the peak roof displacement by {red:.1f} % on "
        f"average over {st.n_seeds} realisations (paper, one realisation: 62.2 %).",
        f"Stationary RMS roof displacement under white noise S0 = {S0_PAPER} "
        f"m^2/s^3: {r0:.2f} cm uncontrolled, {r1:.2f} cm {ht.designs[1]}, "
        f"{r2:.2f} cm {ht.designs[2]} (H2 norms, checked against Lyapunov).",
        "With D = I and equal floor masses IMSC (Moore-Penrose allocation) has no "
        "spillover: the paper's Example 1 spillover cannot be reproduced; with "
        "the UCLA building's unequal masses it appears (see its spillover table).",
        f"UCLA building (xi1 = 1 %, masses from the gains): s1 = {ua[2]} kN/m "
        f"(paper {ua[1]}).",
        f"Table 2 (xi1 = 1 %, {'SUBSTITUTE record' if substitute else 'given record'}"
        f"): peak roof displacement {t2r['uncontrolled (cm)']:.2f} -> "
        f"{t2r['controlled (cm)']:.2f} cm ({t2r['reduction (%)']:.1f} % reduction; "
        f"paper 23.39 -> 12.28 cm, 47.5 %). The design overdamps the first mode "
        f"(closed-loop damping ratio {zeta_u} %), as the paper's own gains do.",
    ]
    return out


# ---------------------------------------------------------------------------
# design_report (modalctl design --out)
# ---------------------------------------------------------------------------

def design_report(design, out: str | Path, *,
                  progress: bool | Callable[[str], None] = True) -> Report:
    """Report of a user's design file: modes, gains, spillover, frequency domain.

    Parameters
    ----------
    design : DesignFile, str or Path
        A design file (`load_design_file`) or its path.
    out : str or Path
        Output folder for ``report.md``, ``report.html`` and ``figures``.
    progress : bool or callable, optional
        As for `reproduce`.

    Returns
    -------
    Report

    Raises
    ------
    DesignFileError
        If the file is invalid or a design is infeasible.
    """
    from .design_file import DesignFile, load_design_file
    from .modal_analysis import modal_analysis
    if not isinstance(design, DesignFile):
        design = load_design_file(design)
    t0 = time.perf_counter()
    out = Path(out)
    step = _Progress(progress, 5, "modalctl design")
    spill = _SpilloverCache()
    doc = _Document(f"modalctl design report: {design.name}", out)
    if design.description:
        doc.para(design.description)
    doc.para(f"Design file `{design.path.name}`; {design.structure!r}.")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=FutureWarning)
        step("modal analysis")
        mm = modal_analysis(design.structure, normalization=design.normalization)
        doc.heading(2, "Modes")
        doc.table(ReportTable(
            "modes", f"Modes ({design.normalization} normalisation)",
            ("mode", "omega (rad/s)", "f (Hz)", "T (s)", "xi (%)", "m* (kg)",
             "k* (N/m)", "effective mass (%)"),
            tuple((str(r["mode"]), _fmt(r["omega"]), _fmt(r["f_hz"]),
                   _fmt(r["period"]), f"{100 * r['xi']:.3f}", _fmt(r["m_star"]),
                   _fmt(r["k_star"]), f"{r['eff_mass_pct']:.2f}")
                  for r in mm.table())))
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
                           "design", "top DOF", _stationary_only(spill), design.f_max)
        doc.heading(2, "Versions")
        vers = _versions()
        doc.table(ReportTable("versions", "Software", ("package", "version"),
                              tuple(vers.items())))
    elapsed = time.perf_counter() - t0
    md, htm = doc.write()
    step("wrote " + str(md) + " and " + str(htm))
    return Report(out, md, htm, tuple(doc.figures), tuple(doc.tables), elapsed,
                  vers)


def _gains_table(kind: str, c) -> ReportTable:
    """Modal gains and the physical gain matrices G1, G2 of one controller."""
    rows = []
    for r in c.table():
        rows.append((f"mode {r['mode']}", _fmt(r["omega"]), f"{100 * r['xi']:.3f}",
                     _fmt(r["omega_cl"]), f"{100 * r['xi_cl']:.3f}", _fmt(r["g1"]),
                     _fmt(r["g2"]), _fmt(r["s"]) if "s" in r else "–",
                     _fmt(r["d"]) if "d" in r else "–"))
    note = "G1 (N/m), one column per controlled mode, rows = actuators: " + "; ".join(
        "[" + ", ".join(_fmt(x) for x in row) + "]" for row in c.G1) + \
        ". G2 (N s/m): " + "; ".join(
        "[" + ", ".join(_fmt(x) for x in row) + "]" for row in c.G2) + \
        f". Spillover index {c.spillover_index:.3g}."
    return ReportTable(
        f"gains_{kind.lower()}", f"{kind} modal gains",
        ("mode", "omega (rad/s)", "xi (%)", "omega_cl (rad/s)", "xi_cl (%)",
         "g1 (1/s^2)", "g2 (1/s)", "s (N/m)", "d (N s/m)"), tuple(rows), note)


def _stationary_only(spill):
    """`spill` that gives None (no report) where no stationary variance exists."""
    from .design_file import _no_stationary_variance

    def call(structure, controller, S0, f_max=F_MAX_PAPER):
        if _no_stationary_variance(controller) is not None:
            return None
        return spill(structure, controller, S0, f_max)
    return call


def _section_spillover_generic(doc: _Document, design, controllers, spill) -> None:
    from .design_file import _no_stationary_variance
    rows = []
    notes = []
    for kind, c in controllers.items():
        if len(c.modes) == design.structure.n:
            rows.append((kind, "–", "every mode is controlled", "", "", ""))
            continue
        why = _no_stationary_variance(c)
        if why is not None:
            # spillover() would refuse (no stationary variance): say why
            rows.append((kind, "–", "cannot be computed", "", "", ""))
            notes.append(f"{kind}: {why}.")
            continue
        rep = spill(design.structure, c, design.S0, design.f_max)
        for r in rep.rows():
            rows.append((kind, str(r["mode"]), f"{r['var_q_without']:.4g}",
                         f"{r['var_q_with']:.4g}", f"{r['change_q']:+.2f}",
                         f"{r['change_ddq']:+.2f}"))
        rows.append((kind, "index", f"{c.spillover_index:.3g}", "", "", ""))
    doc.table(ReportTable(
        "spillover", f"Variances of the uncontrolled modes without and with the "
                     f"control forces (S0 = {design.S0:g} m^2/s^3, acceleration "
                     f"band 0-{design.f_max:g} Hz)",
        ("design", "mode", "var q without", "var q with", "change of var q (%)",
         "change of var ddq (%)"), tuple(rows), " ".join(notes)))
