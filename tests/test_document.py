"""modalctl.paper.document: report tables, number formatting, rendering.

These are internals of the report (private names): tested directly because
the report's every number and figure goes through them.
"""

import base64
import hashlib
import re
import sys

import pytest

from modalctl.paper import document

PNG = b"\x89PNG\r\n\x1a\n"


def test_report_table_objects():
    t = document._comparison_table("x", "title", [
        ("s_1 (N/m)", "8.725e3", 8730.37), ("gamma", "0.0044", 0.004352),
        ("reduction (%)", "47.50", 93.57)])
    assert t.row("s_1 (N/m)") == ("s_1 (N/m)", "8725", "8730", "+0.06 %")
    assert t.row("gamma")[1:] == ("0.0044", "0.004352", "-1.09 %")
    assert t.row("reduction (%)")[2:] == ("93.57", "+46.07 points")
    with pytest.raises(KeyError, match="no row 'beta'"):
        t.row("beta")
    assert "| s_1 (N/m) | 8725 | 8730 | +0.06 % |" in t.to_markdown()
    assert t.to_html().startswith("<table><caption>title</caption>")


@pytest.mark.parametrize("x, sig, text", [
    (8730.37, 4, "8730"), (5.42987e5, 4, "5.430e5"), (57.2587, 4, "57.26"),
    (0.004352, 4, "0.004352"), (1.3e-12, 3, "1.30e-12"), (0.0, 4, "0"),
    (float("inf"), 4, "inf"), (float("nan"), 4, "–"), (71610.0, 5, "71610")])
def test_number_format(x, sig, text):
    assert document._fmt(x, sig) == text


@pytest.mark.parametrize("printed, digits", [
    ("8.725e3", 4), ("0.0044", 2), ("71610", 5), ("57.2", 3), ("-1.0675", 5)])
def test_significant_digits(printed, digits):
    assert document._sig_digits(printed) == digits


def test_figures_are_saved_without_pyplot_and_embedded_from_memory(tmp_path,
                                                                    monkeypatch):
    from matplotlib.figure import Figure
    from modalctl.io.output import OutputDir
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)   # import fails
    doc = document._Document("t", tmp_path)
    fig = Figure(figsize=(2, 1))
    fig.add_subplot().plot([0, 1], [1, 0])
    path = doc.figure(fig, "line", "a line")
    assert path.parent == tmp_path / "figures" and path.name.startswith("line-")
    assert not path.exists()                 # nothing written before `write`
    path.parent.mkdir()
    path.write_bytes(b"another run's figure")    # the HTML must not read it
    html = doc.to_html()
    data = base64.b64decode(re.search(r"base64,([A-Za-z0-9+/=]+)", html).group(1))
    assert data[:8] == PNG
    assert hashlib.sha256(data).hexdigest()[:12] == path.stem[-12:]
    path.unlink()
    with OutputDir(tmp_path) as dest:
        doc.write(dest)
    assert path.read_bytes() == data
