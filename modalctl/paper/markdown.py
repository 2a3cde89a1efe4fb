"""Markdown to HTML for the reports: the small subset the report and docs use.

Written here because no Markdown package is a dependency. Every character
of the input is escaped and only http(s) and relative links become live
links, so a hostile design-file description or errata text cannot inject
HTML into ``report.html``.
"""

from __future__ import annotations

import html
import re

__all__ = ["markdown_to_html"]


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

    See Also
    --------
    modalctl.paper.document.ReportTable.to_html : a report table as HTML.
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
