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
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..io.output import OutputConflictError, OutputLockedError
from .._core.validation import markdown_table
from .._core.signals import signal_group
from .examples import PAPER_S0

__all__ = ["reproduce", "design_report", "Report", "ReportTable", "PAPER_VALUES",
           "OutputConflictError", "OutputLockedError"]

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
S0_PAPER = PAPER_S0
F_MAX_PAPER = 10.0
RINALDI_PGA_G = 0.58
RINALDI_DURATION = 15.0

# Default number of white-noise realisations for Table 1: seeds 0..99, the
# seeds of every Table 1 statistic in the report, the errata and the
# notebooks (about 0.07 s each).
DEFAULT_SEEDS = 100

# Standard gravity (m/s^2), for the UCLA building's weight.
_G = 9.80665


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
_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*):")
_PLACEHOLDER = re.compile("\x00(\\d+)\x00")


def _safe_url(url: str) -> bool:
    """Whether a link target may become a live link: http(s) or relative.

    Any other scheme (``javascript:``, ``data:``, ``file:``, ...) and any
    control character or backslash (which browsers strip or reinterpret)
    makes the link plain text.
    """
    if any(ord(c) < 0x20 or ord(c) == 0x7f for c in url) or "\\" in url:
        return False
    m = _SCHEME.match(url)
    return m is None or m.group(1).lower() in ("http", "https")


def _emphasis(text: str) -> str:
    """Escape everything (quotes included), then render **bold** and *italic*."""
    s = html.escape(text, quote=True)
    s = _BOLD.sub(r"<strong>\1</strong>", s)
    return _ITALIC.sub(r"<em>\1</em>", s)


def _inline(text: str) -> str:
    """Escape text for HTML and render `code`, **bold**, *italic*, [links](url).

    Every character of `text` is escaped (``<``, ``>``, ``&``, ``"``, ``'``);
    only http(s) and relative links become ``<a href>``, other links are
    shown as their Markdown text.
    """
    parts = _INLINE_CODE.split(text.replace("\x00", ""))
    out = []
    for k, part in enumerate(parts):
        if k % 2:
            out.append(f"<code>{html.escape(part)}</code>")
            continue
        links: list[str] = []

        def hold(m, links=links):
            label, url = m.groups()
            if _safe_url(url):
                links.append(f'<a href="{html.escape(url, quote=True)}">'
                             f'{_emphasis(label)}</a>')
            else:
                links.append(html.escape(m.group(0), quote=True))
            return f"\x00{len(links) - 1}\x00"
        # Links are cut out first so that emphasis may surround them.
        s = _emphasis(_LINK.sub(hold, part))
        out.append(_PLACEHOLDER.sub(lambda m: links[int(m.group(1))], s))
    return "".join(out)


def _plain(text: str) -> str:
    """Heading text without Markdown markup (for ids and the contents)."""
    text = _LINK.sub(r"\1", text)
    return re.sub(r"[`*]", "", text).strip()


def _heading_html(level: int, text: str, toc: list | None) -> str:
    """An ``<hN>``; with `toc`, it gets a unique id and an entry in `toc`."""
    if toc is None:
        return f"<h{level}>{_inline(text)}</h{level}>"
    plain = _plain(text)
    base = re.sub(r"[^a-z0-9]+", "-", plain.lower()).strip("-") or "section"
    used = {entry[1] for entry in toc}
    ident, k = base, 2
    while ident in used:
        ident, k = f"{base}-{k}", k + 1
    toc.append((level, ident, plain))
    return f'<h{level} id="{ident}">{_inline(text)}</h{level}>'


def markdown_to_html(text: str, *, toc: list | None = None) -> str:
    """HTML for the small Markdown subset of the docs (headings, lists, tables).

    Written here because no Markdown package is a dependency; it handles
    ATX headings, paragraphs, bullet and numbered lists with continuation
    lines, pipe tables, fenced code blocks and inline code/bold/italic/links.
    Raw HTML in `text` is not passed through: every character is escaped,
    and only http(s) and relative links are live (others are shown as text).

    Parameters
    ----------
    text : str
        Markdown.
    toc : list, optional
        If given, headings get unique ``id`` attributes (unique also against
        the entries already in `toc`) and ``(level, id, plain text)`` is
        appended to `toc` for each.

    Returns
    -------
    str
        HTML fragment.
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
            out.append(_heading_html(len(m.group(1)), m.group(2), toc))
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


#: First line of every report.md and the generator <meta> of every report.html:
#: modalctl's generator marker (see `_adopt_report`).
_MD_MARKER = "<!-- generated by modalctl"
_HTML_MARKER = '<meta name="generator" content="modalctl'
# What reports written before the markers (and the manifest) began with.
_LEGACY_MD_TITLES = ("# modalctl: reproduction of Fang, Li & Jeary (2003)\n",
                     "# modalctl design report: ")
_LEGACY_HTML_START = ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'>"
                      "<title>modalctl")
_REPORT_FILES = ("report.md", "report.html")
_ADOPT_MAX_BYTES = 256 * 2**20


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

    def write(self, dest) -> tuple[Path, Path]:
        """Write the figures, report.md and report.html through `dest`.

        `dest` is the `_output.OutputDir` of `out`, entered (locked); the
        files are staged and moved into place atomically.
        """
        files = dict(self._figure_data)
        files["report.md"] = self.to_markdown().encode("utf-8")
        files["report.html"] = self.to_html().encode("utf-8")
        dest.commit(files)
        return self.out / "report.md", self.out / "report.html"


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


def _errata_text() -> str | None:
    """docs/errata.md of the source tree, headings moved one level down."""
    path = Path(__file__).resolve().parents[2] / "docs" / "errata.md"
    if not path.is_file():
        return None
    text = path.read_text(encoding="utf-8")
    return re.sub(r"^(#{1,5}) ", r"#\1 ", text, flags=re.M)


# ---------------------------------------------------------------------------
# Figures: drawn on matplotlib Figures the report makes itself (no pyplot,
# no backend switch), numbered in the order they appear
# ---------------------------------------------------------------------------

def _canvas(rows: int = 1, cols: int = 1, *, height: float = 2.6,
            width: float = 7.0, squeeze: bool = True, sharex: bool = True):
    """A `matplotlib.figure.Figure` made without pyplot, and its axes."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, 0.8 + height * rows), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=squeeze, sharex=sharex)


class _Figures:
    """Adds figures to a document as "Figure 1", "Figure 2", ... in order."""

    def __init__(self, doc: _Document):
        self.doc = doc
        self.count = 0

    def __call__(self, fig, name: str, caption: str):
        self.count += 1
        return self.doc.figure(fig, name, f"Figure {self.count}: {caption}")


def _seed_range(seeds: Sequence[int]) -> str:
    """'seeds 0-99' (or 'seed 0')."""
    seeds = list(seeds)
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(str(k) for k in seeds)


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
    hyp = _example1_beta_hypotheses(mm)
    doc.table(_comparison_table(
        "example1", "Example 1: IMSC gains (Eq. 22)",
        [("gamma", P["gamma"], gamma), ("beta", P["beta"], beta),
         ("g1 (1/s^2)", P["g1"], float(c_imsc.g1[0])),
         ("g2 (1/s)", P["g2"], float(c_imsc.g2[0]))],
        f"The paper's g1 = {P['g1']} is its rounded gamma = {P['gamma']} times "
        f"its omega_1^2 = {PAPER_VALUES['omega2'][0]} "
        f"({_fmt(hyp['g1 from rounded gamma'], 4)}), and its g2 = {P['g2']} is "
        f"its printed beta times its 2 xi_1 omega_1 = "
        f"{PAPER_VALUES['two_xi_omega'][0]} ({_fmt(hyp['g2 from printed beta'], 4)}); "
        f"the printed beta = {P['beta']} itself is not explained (next table)."))
    doc.table(ReportTable(
        "example1_beta", "Example 1: which beta each hypothesis gives (Eq. 22)",
        ("hypothesis", "gamma", "beta", "beta - paper's 5.6881"),
        tuple((h, _fmt(g, 4), _fmt(bt, 5), f"{bt - float(P['beta']):+.4f}")
              for h, (g, bt) in hyp["beta"].items()),
        "beta = sqrt(1 + (2 gamma omega_1^2 + Q22/R) / (2 xi_1 omega_1)^2) - 1. "
        "None of these gives the printed " + P["beta"] + " (closest: "
        + min(hyp["beta"], key=lambda h: abs(hyp["beta"][h][1] - float(P["beta"])))
        + ", " + _fmt(min((abs(v[1] - float(P["beta"])) for v in
                           hyp["beta"].values())), 2)
        + " away), so rounding gamma to 0.0044 before computing beta does not "
        "explain it; the paper's g2 follows from its printed beta."))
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


def _example1_beta_hypotheses(mm) -> dict:
    """beta of Eq. (22) under each reading of how the paper computed it.

    Returns ``{"beta": {hypothesis: (gamma, beta)}, "g1 from rounded
    gamma": ..., "g2 from printed beta": ...}`` for Q = diag(57.2, 1), R = 2.
    """
    P = PAPER_VALUES
    Q1, Q2, R = 57.2, 1.0, 2.0

    def gamma_of(w2):
        return math.sqrt(1.0 + Q1 / (R * w2 ** 2)) - 1.0

    def beta_of(gamma, w2, two_xi_omega):
        return math.sqrt(1.0 + (2.0 * gamma * w2 + Q2 / R) / two_xi_omega ** 2) - 1.0

    w2, txo = float(mm.omega[0] ** 2), float(mm.two_xi_omega[0])
    w2_p, txo_p = float(P["omega2"][0]), float(P["two_xi_omega"][0])
    g_round = float(P["ex1"]["gamma"])
    out = {
        f"unrounded, computed omega_1^2 = {_fmt(w2, 4)}":
            (gamma_of(w2), beta_of(gamma_of(w2), w2, txo)),
        f"gamma rounded to {P['ex1']['gamma']} first":
            (g_round, beta_of(g_round, w2, txo)),
        f"unrounded, the paper's omega_1^2 = {P['omega2'][0]} and 2 xi_1 omega_1 = "
        f"{P['two_xi_omega'][0]}": (gamma_of(w2_p), beta_of(gamma_of(w2_p), w2_p, txo_p)),
        "gamma rounded, the paper's omega_1^2 and 2 xi_1 omega_1":
            (g_round, beta_of(g_round, w2_p, txo_p)),
    }
    return {"beta": out, "g1 from rounded gamma": g_round * w2_p,
            "g2 from printed beta": float(P["ex1"]["beta"]) * txo_p}


def _section_example2(doc: _Document, c_mimsc) -> None:
    P = PAPER_VALUES["ex2"]
    items = [("s_1 (N/m)", P["s1"], float(c_mimsc.s[0])),
             ("d_1 (N s/m)", P["d1"], float(c_mimsc.d[0]))]
    # G1[i]: actuator (floor) index i, zero-based as in c.G1[i, 0]
    items += [(f"G1[{i}] (N/m)", P["G1"][i], float(c_mimsc.G1[i, 0]))
              for i in range(6)]
    items += [(f"G2[{i}] (N s/m)", P["G2"][i], float(c_mimsc.G2[i, 0]))
              for i in range(6)]
    doc.heading(2, "Example 2: MIMSC of the first mode")
    doc.para("Q1 = Q2 = 1e5, R = 0.1 M^-1 (Eq. 52); gains from the Riccati "
             "solution (Eq. 51 with its missing factor 2 restored).")
    doc.table(_comparison_table(
        "example2", "Example 2: MIMSC gains s1, d1 (Eq. 50) and G1, G2 (Eq. 40)",
        items, "G1[i], G2[i]: floor i, zero-based (G1[0] is the paper's first "
               "entry); s_1, d_1 are the paper's symbols for mode 0. The paper's "
               "G2[1..5] lost a digit (x10: 13912 for 1.3997e5, ...); its d1 and "
               "G2[0] are 0.6 % low because its Eq. (51) lacks a factor 2 (see the "
               "errata)."))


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
               (f"{r['paper MIMSC']:.1f}" if red and r["paper MIMSC"] is not None
                else _paper(r["paper MIMSC"])),
               _pm(r[f"{designs[0]} mean"], r[f"{designs[0]} sd"]),
               diff(r[f"{designs[0]} mean"], r["paper MIMSC"])]
        row += [_pm(r[f"{d} mean"], r[f"{d} sd"]) for d in designs[1:]]
        rows.append(tuple(row))
    t1 = doc.table(ReportTable(
        "table1",
        f"Table 1: roof of the six-story building, mean ± sd over "
        f"{_seed_range(st.seeds)} ({st.n_seeds} realisations of band-limited "
        f"white noise, S0 = {st.S0:g} m^2/s^3, 0-{st.f_max:g} Hz, "
        f"{st.duration:g} s, dt = {st.dt:g} s); the paper shows one realisation",
        tuple(header), tuple(rows),
        "The excitation is random: only statistics are reproducible. The paper "
        "does not give its record length; 20 s from rest is assumed. Reductions "
        "are per realisation, in per cent of the uncontrolled response; their "
        "differences from the paper are in percentage points."))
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
                         f"MIMSC's (mean peaks over {_seed_range(st.seeds)})",
        ("quantity", "paper") + tuple(designs[1:]), tuple(excess_rows),
        "With the same modal weights (R = R1 m_1*) IMSC and MIMSC are the same "
        "controller here (D = I, equal masses): no spillover, no difference. "
        "With Example 1's weights IMSC is a weaker controller, not a "
        "spillover-prone one."))
    return t1, t1b


def _section_frequency(doc: _Document, b, designs: dict, S0: float,
                       prefix: str, roof_label: str, spill, f_max: float,
                       figure=None, where: str = "", n_modes: int | None = None) -> dict:
    """Bode, poles and zeros, closed-loop damping and H2 tables.

    `figure` adds a figure (a `_Figures`); `where` names the structure in
    the captions so that the figures of two structures are told apart;
    `n_modes` truncates the closed loops to that many modes (modal route
    with static correction) and skips the check against the full loop.
    """
    from ..loop.closed_loop import closed_loop
    from ..analysis.bode import bode_comparison
    from ..analysis.damping_table import format_poles, modal_damping_table
    from ..analysis.h2 import h2_table, h2_variance_check
    from ..analysis.pole_zero import pole_zero_comparison
    figure = _Figures(doc) if figure is None else figure
    where = where or (b.name or "structure")
    n = b.n
    loop_opts = {} if n_modes is None else {"n_modes": n_modes}
    systems = {"uncontrolled": closed_loop(b, **loop_opts)}
    systems.update({k: closed_loop(b, c, **loop_opts) for k, c in designs.items()})
    channels = [f"z[{n - 1}]", f"a[{n - 1}]", "drift[0]"]
    _, axes = _canvas(3, 1, height=2.2, squeeze=False)
    cplt = bode_comparison(systems, channels, ax=axes,
                           title=f"{where}: ground acceleration to response")
    figure(cplt, f"{prefix}_bode",
           # no [ ] in a caption: it is also the image's Markdown alt text
           f"{where}: Bode magnitude from the ground acceleration a_g (m/s^2) to "
           f"the {roof_label} displacement (|G| in m per m/s^2 = s^2), the "
           f"{roof_label} absolute acceleration (dimensionless) and the "
           f"first-story drift (s^2), against frequency in rad/s; "
           f"{', '.join(systems)}")
    # Real-axis range of every pole and zero of the plotted channel: the
    # default equal scaling squeezes lightly damped poles onto the axis.
    # (a truncated ModalClosedLoop plots its poles only, as pole_zero_comparison)
    re_parts = np.concatenate([np.concatenate([s.poles().real, s[[f"z[{n - 1}]"],
                                               ["ag"]].zeros().real]
                                              if n_modes is None else [s.poles().real])
                               for s in systems.values()])
    lo, hi = min(re_parts.min(), 0.0), max(re_parts.max(), 0.0)
    pad = 0.1 * (hi - lo)
    _, ax = _canvas(1, 1, height=4.2)
    cplt = pole_zero_comparison(systems, f"z[{n - 1}]", ax=ax,
                                title=f"{where}: poles and zeros, a_g to z[{n - 1}]",
                                xlim=(lo - pad, hi + pad), scaling="auto")
    figure(cplt, f"{prefix}_pole_zero",
           f"{where}: closed-loop poles (x) and zeros (o) of a_g to the "
           f"{roof_label} displacement (rad/s); {', '.join(systems)}")
    tables = {}
    for label, c in designs.items():
        dt = modal_damping_table(systems[label], c)
        rows = []
        for r in dt.rows():
            if r["overdamped"]:
                closed = ("overdamped", "–", "–")
            else:
                closed = (_fmt(r["wn"]), _fmt(r["f"]), f"{100 * r['zeta']:.3f}")
            if not r["controlled"]:
                design = ("–", "–")
            elif r["zeta_design"] > 1:
                design = ("overdamped", "–")
            else:
                design = (_fmt(r["wn_design"]), f"{100 * r['zeta_design']:.3f}")
            rows.append((str(r["mode"]), "yes" if r["controlled"] else "no",
                         format_poles(r["poles"])) + closed
                        + (_fmt(r["wn_open"]), f"{100 * r['zeta_open']:.3f}") + design)
        over = [r["mode"] for r in dt.rows() if r["overdamped"]]
        note = ("Mode indices are zero-based (mode 0 is the paper's mode 1). With "
                "full-state feedback through the exact modal filter the closed loop "
                "is block-triangular in modal coordinates, so control spillover "
                "does not move the uncontrolled poles (it shows in the responses "
                "and zeros instead); they move when the controller acts on a "
                "structure other than its design model.")
        if over:
            note = (f"Mode{'s' if len(over) > 1 else ''} "
                    f"{', '.join(map(str, over))} {'are' if len(over) > 1 else 'is'} "
                    "overdamped: two real poles, a decay without oscillation, so no "
                    "natural frequency or damping ratio is shown (control.damp lists "
                    "each real pole with zeta = 1). " + note)
        tables[label] = doc.table(ReportTable(
            f"{prefix}_damping_{_slug(label)}",
            f"{where}: closed-loop modes with {label} (control.damp, matched to "
            f"the structure's modes)",
            ("mode", "controlled", "closed-loop poles (rad/s)", "wn (rad/s)",
             "f (Hz)", "zeta (%)", "open-loop wn (rad/s)", "open-loop zeta (%)",
             "designed wn (rad/s)", "designed zeta (%)"),
            tuple(rows), note))
    outputs = [f"z[{n - 1}]", f"a[{n - 1}]", "drift[0]", f"u[{b.m - 1}]", "u"]
    try:
        ht = h2_table(systems, outputs, S0=S0)
    except ValueError as exc:      # the stability policy: no stationary variance
        tables["h2"] = doc.table(ReportTable(
            f"{prefix}_h2", f"{where}: H2 norms from a_g and stationary RMS under "
                            f"white noise", ("channel", "value"),
            (("H2 norms and RMS", "cannot be computed"),), f"{exc}."))
        return {"systems": systems, "h2": None, "tables": tables}
    units = {"z": ("cm", 100), "a": ("cm/s^2", 100), "drift": ("cm", 100),
             "u": ("kN", 1e-3)}
    rows = []
    for j, ch in enumerate(ht.channels):
        unit, f = units[signal_group(ch)]
        name = "all forces (vector)" if ch == "u" else ch
        rows.append((f"{name} RMS ({unit})",) + tuple(
            _fmt(f * ht.rms[i, j]) for i in range(len(ht.designs))))
    for j, ch in enumerate(ht.channels):
        rows.append((f"{'u (vector)' if ch == 'u' else ch}: H2 norm "
                     f"({ht.h2_units[j]})",) + tuple(
            _fmt(ht.h2[i, j]) for i in range(len(ht.designs))))
    tables["h2"] = doc.table(ReportTable(
        f"{prefix}_h2", f"{where}: H2 norms from a_g and stationary RMS under white "
                        f"noise S0 = {S0:g} m^2/s^3 (two-sided): RMS = sqrt(2 pi S0) "
                        f"||G||_2", ("channel",) + ht.designs, tuple(rows),
        "Units of ||G||_2: the channel's unit per m/s^2 of a_g, times s^-1/2 "
        "(s^1.5 for displacement and drift, s^-0.5 for absolute acceleration, "
        "N s^1.5/m for a force). Whole-line white noise: the RMS of band-limited "
        f"(0-{f_max:g} Hz) noise is lower for channels with content above "
        f"{f_max:g} Hz, chiefly acceleration. " + (
            "The absolute acceleration is finite here because every mode is kept; a "
            "truncated modal model has a feed-through from a_g to it (the truncated "
            "modes' share of the ground motion), so its H2 norm is infinite."
            if n_modes is None else
            f"Only the first {n_modes} of the {n} modes are evaluated: the norms leave "
            "out the feed-through terms of the truncated modes (the static correction "
            "and their share of the absolute acceleration, under which the "
            "acceleration's H2 norm would be infinite).") +
        " The u rows are the price of each design."))
    check_rows = []
    for label, c in designs.items():
        # the check solves the full 2n-state loop: not on a truncated analysis
        rep = spill(b, c, S0, f_max) if len(c.modes) < b.n and n_modes is None \
            else None
        if rep is None:
            continue
        chk = h2_variance_check(b, c, S0, spillover_report=rep)
        for r in chk.rows()[:3]:
            check_rows.append((f"{label}: {r['quantity']} ({r['unit']})",
                               f"{r['h2']:.6g}", f"{r['lyapunov']:.6g}",
                               f"{r['rel_diff']:.1e}"))
    tables["check"] = doc.table(ReportTable(
        f"{prefix}_h2_check", f"{where}: sigma^2 = 2 pi S0 ||G||_2^2 (control.norm) "
                              "against Lyapunov solutions (physical closed loop; "
                              "modal variances of the spillover report)",
        ("quantity", "from H2 norm", "from Lyapunov", "relative difference"),
        tuple(check_rows),
        "" if n_modes is None else
        f"Not computed: the check solves the full {2 * n}-state loop, and this "
        f"analysis covers the first {n_modes} of the {n} modes."))
    return {"systems": systems, "h2": ht, "tables": tables}


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _section_ucla_design(doc: _Document) -> dict:
    from . import examples
    from ..design.mimsc import mimsc
    from ..model.modal_analysis import modal_analysis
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
        items += [(f"G1[{i}] (kN/m)", pv["G1"][i],
                   [cg.G1[i, 0] / 1e3, cp.G1[i, 0] / 1e3]) for i in range(5)]
        items += [(f"G2[{i}] (kN s/m)", pv["G2"][i],
                   [cg.G2[i, 0] / 1e3, cp.G2[i, 0] / 1e3]) for i in range(5)]
        doc.table(_comparison_table(
            f"ucla_gains_xi{round(100 * xi)}",
            f"UCLA building, xi1 = {100 * xi:g} %: MIMSC gains (Eqs. 54, 55)",
            items, "G1[i], G2[i]: floor i, zero-based (floor 0 is the first floor).",
            computed_header=("computed (masses=gains)", "computed (masses=periods)")))
    return models


def _section_table2(doc: _Document, record, substitute: bool, models) -> dict:
    from .tables import table2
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
              progress: bool | Callable[[str], None] = True,
              force: bool = False) -> Report:
    """Reproduce the paper's examples and write the report.

    Runs Appendix A, Examples 1 and 2, Table 1 (statistically over `seeds`
    white-noise realisations), the frequency-domain comparison of
    uncontrolled, IMSC and MIMSC, the UCLA building's periods and gains for
    xi1 = 1 % and 2 % and Table 2, and writes ``report.md``,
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
    from ..analysis.plots import (plot_ground_motion, plot_higher_mode_contributions,
                        plot_time_histories)
    from ..excitation.records import read_record
    from ..analysis.simulate import compare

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
        _, ax = _canvas(1, 1, height=2.8)
        figure(plot_ground_motion(motion, ax=ax), "six_story_ground_motion",
               f"six-story building (the paper's Fig. 2): band-limited white noise, "
               f"S0 = {S0_PAPER} m^2/s^3, 0-{F_MAX_PAPER:g} Hz (seed {st.seeds[0]})")
        _, axes = _canvas(3, 1)
        figure(plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]"], ax=axes),
               "six_story_time_histories",
               "six-story building (the paper's Figs. 3-5): roof absolute "
               "acceleration, velocity and displacement, uncontrolled and "
               f"controlled (seed {st.seeds[0]})")
        _, axes = _canvas(3, 1)
        uncontrolled = [k for k in range(b.n) if k not in c_imsc.modes]
        cplt = plot_higher_mode_contributions(b, [c_imsc, c_mimsc], motion,
                                              labels=labels[::-1], ax=axes)
        figure(cplt, "six_story_higher_modes",
               "six-story building (the paper's Figs. 6-8): contribution of the "
               f"uncontrolled modes {uncontrolled[0]}-{uncontrolled[-1]} (the "
               f"paper's modes {uncontrolled[0] + 1}-{uncontrolled[-1] + 1}) to the "
               "roof response (first 5 s)")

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
        rec = t2["periods"].record
        _, ax = _canvas(1, 1, height=2.8)
        figure(plot_ground_motion(rec, units="g", ax=ax), "ucla_ground_motion",
               "UCLA building (the paper's Fig. 11): excitation" + (
                   " (SUBSTITUTE, not the Rinaldi record)" if substitute else ""))
        for k, xi in enumerate((0.01, 0.02)):
            _, ax = _canvas(1, 1)
            figure(plot_time_histories(t2["periods"].comparisons[k], "z[4]", ax=ax),
                   f"ucla_roof_xi{round(100 * xi)}",
                   f"UCLA building (the paper's Fig. {12 + k}): roof displacement, "
                   f"xi1 = {100 * xi:g} % (masses=periods)")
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


def _spillover_rows(label: str, rep, controller) -> list[tuple]:
    """The rows of a spillover table for one design: its modes, then its index."""
    rows = [(label, str(r["mode"]), f"{r['var_q_without']:.4g}",
             f"{r['var_q_with']:.4g}", f"{r['change_q']:+.2f}",
             f"{r['change_ddq']:+.2f}") for r in rep.rows()]
    rows.append((label, "index", f"{controller.spillover_index:.3g}", "", "", ""))
    return rows


def _section_spillover(doc: _Document, b, designs: dict, spill) -> None:
    rows = []
    for label, c in designs.items():
        rows += _spillover_rows(label, spill(b, c, S0_PAPER), c)
    doc.table(ReportTable(
        "ucla_spillover", "UCLA building (xi1 = 1 %): variances of the uncontrolled "
                          f"modes without and with the control forces (S0 = "
                          f"{S0_PAPER:g} m^2/s^3)",
        ("design", "mode", "var q without (m^2)", "var q with (m^2)",
         "change of var q (%)", "change of var ddq (%)"), tuple(rows),
        "'index' rows: the controller's spillover index ||D P - M Phi_c||_{M^-1} "
        "/ ||M Phi_c||_{M^-1} (0 = no force on any uncontrolled mode)."))


def _damping_ratio_figure():
    """Fig. 10: Rayleigh damping ratio of each UCLA mode for xi1 = 1, 2, 5 %.

    Drawn on a `matplotlib.figure.Figure` made here, without pyplot.
    """
    from . import examples
    from ..model.modal_analysis import modal_analysis
    fig, ax = _canvas(1, 1, width=6.0, height=2.4)
    for xi in (0.01, 0.02, 0.05):
        mm = modal_analysis(examples.ucla_math_science(xi))
        ax.plot(np.arange(mm.n_modes), 100 * mm.xi, "o-", label=f"xi1 = {100 * xi:g} %")
    ax.set_xlabel("mode (zero-based index)")
    ax.set_ylabel("damping ratio (%)")
    ax.set_xticks(range(5))
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize="small")
    return fig


def _section_ucla_forces(doc: _Document, b, c, cmp, substitute: bool) -> dict:
    """Peak control forces of the UCLA MIMSC design beside the building's weight.

    Also returns the design's closed-loop modal damping table (``damping``).
    """
    from ..loop.closed_loop import closed_loop
    from ..analysis.damping_table import modal_damping_table
    res = cmp.controlled[0]
    u = np.asarray(res.control_forces)              # (floors, samples), N
    peaks = np.max(np.abs(u), axis=1)
    total = float(np.max(np.abs(u.sum(axis=0))))
    weight = float(np.sum(np.diag(np.asarray(b.M)))) * _G
    record = ("the SUBSTITUTE record" if substitute
              else f"the record {cmp.motion.name!r}")
    rows = [(f"u[{j}]", _fmt(1e-3 * p)) for j, p in enumerate(peaks)]
    rows.append(("total (sum over floors, peak in time)", _fmt(1e-3 * total)))
    rows.append(("building weight (sum of floor masses x g)", _fmt(1e-3 * weight)))
    doc.table(ReportTable(
        "ucla_forces", f"UCLA building, MIMSC (xi1 = 1 %, masses=periods): peak "
                       f"control forces under {record}", ("force", "peak (kN)"),
        tuple(rows),
        f"The design needs {_fmt(1e-3 * peaks.min(), 3)}-"
        f"{_fmt(1e-3 * peaks.max(), 3)} kN per floor and a peak total of "
        f"{_fmt(1e-6 * total, 3)} MN, {100 * total / weight:.0f} % of the "
        f"building's weight ({_fmt(1e-6 * weight, 3)} MN). The weight uses the "
        "masses identified from the periods: the paper prints no masses and "
        "they are not unique (see the errata), so the percentage is indicative. "
        "Forces of this size are far beyond the paper's 139.6 kN roof force: "
        "the Eq. (54) design overdamps mode 0."))
    return {"peaks": peaks, "total": total, "weight": weight,
            "damping": modal_damping_table(closed_loop(b, c), c)}


def _summary(doc: _Document, st, freq, t2, substitute: bool,
             forces: dict) -> list[str]:
    """Key numbers, from the report's own tables and results."""
    from ..analysis.damping_table import format_poles
    from .tables import reduction_key

    def tab(key):
        return next(t for t in doc.tables if t.key == key)
    ex2 = tab("example2")
    s1, d1 = ex2.row("s_1 (N/m)"), ex2.row("d_1 (N s/m)")
    ex1 = tab("example1")
    g1, g2 = ex1.row("g1 (1/s^2)"), ex1.row("g2 (1/s)")
    ua = tab("ucla_gains_xi1").row("s_1 (kN/m)")
    mimsc = st.designs[0]
    red = st.mean(mimsc, reduction_key("max disp (cm)"))
    ht = freq["h2"]
    z = [c for c in ht.channels if c.startswith("z[")][0]
    r0, r1, r2 = (100 * ht.value(d, z) for d in ht.designs)
    t2r = t2["periods"].rows[0]
    cmp = t2["periods"].comparisons[0]
    dt = forces["damping"]
    if dt.overdamped[0]:
        mode0 = (f"The design overdamps mode 0 (the paper's mode 1): two real "
                 f"closed-loop poles, {format_poles(dt.poles[0])} rad/s, a decay "
                 f"without oscillation, as the paper's own gains do.")
    else:
        mode0 = (f"Closed-loop damping ratio of mode 0 (the paper's mode 1): "
                 f"{100 * dt.zeta[0]:.1f} %.")
    out = [
        f"Example 1 (IMSC): g1 = {g1[2]}, g2 = {g2[2]} (paper {g1[1]}, {g2[1]}; "
        f"its g1 follows from its rounded gamma, its g2 from its printed beta, "
        f"which no hypothesis tried reproduces).",
        f"Example 2 (MIMSC): s1 = {s1[2]} N/m, d1 = {d1[2]} N s/m (paper {s1[1]}, "
        f"{d1[1]}: Eq. 51 misses a factor 2).",
        f"Table 1: MIMSC reduces the peak roof displacement by {red:.1f} % on "
        f"average over {_seed_range(st.seeds)} ({st.n_seeds} realisations; "
        f"paper, one realisation: 62.2 %).",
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
        f"paper 23.39 -> 12.28 cm, 47.5 %). {mode0}",
    ]
    p = forces["peaks"]
    out.append(
        f"UCLA MIMSC control forces under the "
        f"{'substitute' if substitute else 'given'} record "
        f"({cmp.motion.pga_g:.3g} g): {_fmt(1e-3 * p.min(), 3)}-"
        f"{_fmt(1e-3 * p.max(), 3)} kN per floor, a peak total of "
        f"{_fmt(1e-6 * forces['total'], 3)} MN, "
        f"{100 * forces['total'] / forces['weight']:.0f} % of the building's "
        f"weight (reconstructed, non-unique masses).")
    return out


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
                           "design", "top DOF", _stationary_only(spill), design.f_max,
                           None, design.name, n_modes=N if few else None)
        doc.heading(2, "Versions")
        vers = _versions()
        doc.table(ReportTable("versions", "Software", ("package", "version"),
                              tuple(vers.items())))
        elapsed = time.perf_counter() - t0
        md, htm = doc.write(dest)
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
    from ..io.design_file import _no_stationary_variance

    def call(structure, controller, S0, f_max=F_MAX_PAPER):
        if _no_stationary_variance(controller) is not None:
            return None
        return spill(structure, controller, S0, f_max)
    return call


def _section_spillover_generic(doc: _Document, design, controllers, spill) -> None:
    from ..io.design_file import _no_stationary_variance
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
        rows += _spillover_rows(kind, spill(design.structure, c, design.S0, design.f_max), c)
    doc.table(ReportTable(
        "spillover", f"Variances of the uncontrolled modes without and with the "
                     f"control forces (S0 = {design.S0:g} m^2/s^3, acceleration "
                     f"band 0-{design.f_max:g} Hz)",
        ("design", "mode", "var q without", "var q with", "change of var q (%)",
         "change of var ddq (%)"), tuple(rows), " ".join(notes)))
