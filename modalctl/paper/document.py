"""The report as a document: tables of text cells, number formatting, and the
blocks of a report rendered to Markdown and to self-contained HTML.

Paper values are kept as printed (strings), so the report shows them with
the paper's own digits; computed values are SI internally and converted to
the paper's units only for display.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .._core.validation import markdown_table
from .markdown import _heading_html, _inline, markdown_to_html

__all__ = ["ReportTable"]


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


def _seed_range(seeds: Sequence[int]) -> str:
    """'seeds 0-99' (or 'seed 0')."""
    seeds = list(seeds)
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(str(k) for k in seeds)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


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


#: First line of every report.md and the generator <meta> of every report.html:
#: modalctl's generator marker (see `_adopt_report`).
_MD_MARKER = "<!-- generated by modalctl"
_HTML_MARKER = '<meta name="generator" content="modalctl'


def _generator() -> str:
    from .._core.version import __version__
    return f"modalctl {__version__}"


def _close_figure(fig) -> None:
    """Release a figure that pyplot manages (figures made with
    `matplotlib.figure.Figure` need nothing); never imports pyplot."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None and getattr(fig.canvas, "manager", None) is not None:
        plt.close(fig)


class _Document:
    """Blocks of a report, rendered to Markdown and to self-contained HTML.

    Figures are rendered to PNG bytes when added and kept in memory: the
    HTML embeds exactly these bytes, and `write` stores them under
    content-hashed names, so a report never shows another run's figure.
    """

    def __init__(self, title: str, out: Path):
        self.title = title
        self.out = out
        self.figdir = out / "figures"
        self.blocks: list[tuple] = []
        self.tables: list[ReportTable] = []
        self.figures: list[Path] = []
        self._figure_data: dict[str, bytes] = {}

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
        """Render a matplotlib Figure (or python-control ControlPlot) to PNG.

        The PNG is kept in memory (written by `write`) under the name
        ``figures/<name>-<12 hex digits of its SHA-256>.png``; the returned
        path is where it will be. Works on a bare `matplotlib.figure.Figure`
        (no pyplot, no backend); a pyplot figure is closed.
        """
        from ..io.output import sha256
        fig = getattr(fig, "figure", fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        _close_figure(fig)
        data = buf.getvalue()
        rel = f"figures/{name}-{sha256(data)[:12]}.png"
        self._figure_data[rel] = data
        path = self.out / rel
        self.figures.append(path)
        self.blocks.append(("figure", rel, caption))
        return path

    def to_markdown(self) -> str:
        parts = [f"{_MD_MARKER} {_generator().split()[-1]}; rerunning modalctl "
                 f"into this folder replaces this file -->\n# {self.title}"]
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                parts.append("#" * block[1] + " " + block[2])
            elif kind == "md":
                parts.append(block[1])
            elif kind == "table":
                parts.append(block[1].to_markdown())
            elif kind == "figure":
                parts.append(f"![{block[2]}]({block[1]})\n\n*{block[2]}*")
        return "\n\n".join(parts) + "\n"

    def to_html(self) -> str:
        toc: list = []
        body = []
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                body.append(_heading_html(block[1], block[2], toc))
            elif kind == "md":
                body.append(markdown_to_html(block[1], toc=toc))
            elif kind == "table":
                body.append(block[1].to_html())
            elif kind == "figure":
                data = base64.b64encode(self._figure_data[block[1]]).decode("ascii")
                body.append(f"<figure><img alt='{html.escape(block[2], quote=True)}' "
                            f"src='data:image/png;base64,{data}'/><figcaption>"
                            f"{_inline(block[2])}</figcaption></figure>")
        contents = "".join(
            f"<li class='toc{level}'><a href='#{ident}'>{html.escape(text)}</a></li>"
            for level, ident, text in toc if level in (2, 3))
        nav = (f"<nav class='toc'><h2>Contents</h2><ul>{contents}</ul></nav>"
               if contents else "")
        style = ("body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em;"
                 "line-height:1.4}table{border-collapse:collapse;margin:1em 0}"
                 "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
                 "td:first-child,th:first-child{text-align:left}caption{font-weight:"
                 "bold;text-align:left;padding:4px 0}img{max-width:100%}"
                 "figcaption{font-style:italic}p.note{font-size:90%;color:#444}"
                 "code{background:#f3f3f3}nav.toc ul{list-style:none;padding-left:0}"
                 "li.toc3{margin-left:1.5em}"
                 "@media (max-width:40em){body{padding:0.3em}table{display:block;"
                 "overflow-x:auto}}")
        return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
                f"<meta name=\"viewport\" content=\"width=device-width, "
                f"initial-scale=1\">"
                f"<meta name=\"generator\" content=\"{html.escape(_generator())}\">"
                f"<title>{html.escape(self.title)}</title><style>{style}</style>"
                f"</head><body>\n<h1>{html.escape(self.title)}</h1>\n{nav}\n"
                + "\n".join(body) + "\n</body></html>\n")

    def write(self, dest, extra=None) -> tuple[Path, Path]:
        """Write the figures, report.md and report.html through `dest`.

        `dest` is the `_output.OutputDir` of `out`, entered (locked); the
        files are staged and moved into place atomically, with the files of
        `extra` ({relative path: bytes}, e.g. a study's data) in the same
        commit.
        """
        files = dict(extra or {})
        files.update(self._figure_data)
        files["report.md"] = self.to_markdown().encode("utf-8")
        files["report.html"] = self.to_html().encode("utf-8")
        dest.commit(files)
        return self.out / "report.md", self.out / "report.html"
