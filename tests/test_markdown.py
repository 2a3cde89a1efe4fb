"""modalctl.paper.markdown: the Markdown subset of the reports, escaped.

The converter is an internal of the report (not in ``modalctl.__all__``);
it is tested directly because every report's HTML goes through it.
"""

import pytest

from modalctl.paper import markdown


def test_markdown_to_html_subset():
    text = ("# Title\n\nSome `code` and **bold**,\ncontinued.\n\n"
            "| a | b |\n| --- | --- |\n| 1 | x \\| y |\n\n- one\n  more\n- two\n\n"
            "```\nx < 1\n```\n")
    out = markdown.markdown_to_html(text)
    assert "<h1>Title</h1>" in out
    assert "<p>Some <code>code</code> and <strong>bold</strong>, continued.</p>" in out
    assert "<tr><th>a</th><th>b</th></tr><tr><td>1</td><td>x | y</td></tr>" in out
    assert "<ul><li>one more</li><li>two</li></ul>" in out
    assert "<pre><code>x &lt; 1</code></pre>" in out


@pytest.mark.parametrize("text, html", [
    ("<b>x</b> & y", "<p>&lt;b&gt;x&lt;/b&gt; &amp; y</p>"),
    ('say "hi"', "<p>say &quot;hi&quot;</p>"),
    ("[a](https://x.org/p?q=1&r=2)", '<p><a href="https://x.org/p?q=1&amp;r=2">a</a></p>'),
    ("[a](#sec)", '<p><a href="#sec">a</a></p>'),
    ("**[a](http://x.org)**", '<p><strong><a href="http://x.org">a</a></strong></p>'),
    ("[a](JavaScript:alert(1))", "<p>[a](JavaScript:alert(1))</p>"),
    ("[a](vbscript:x)", "<p>[a](vbscript:x)</p>"),
    ("[a](file:///etc/passwd)", "<p>[a](file:///etc/passwd)</p>"),
    ('[a](http://x"onclick="y)', '<p><a href="http://x&quot;onclick=&quot;y">a</a></p>'),
    ("[a](\x01javascript:x)", "<p>[a](\x01javascript:x)</p>"),
    ("[a](/\\evil.org)", "<p>[a](/\\evil.org)</p>"),
    ("[`<i>`](x.md)", "<p>[<code>&lt;i&gt;</code>](x.md)</p>"),
    ("# <h1 onload=x>", "<h1>&lt;h1 onload=x&gt;</h1>"),
])
def test_markdown_to_html_escapes_everything(text, html):
    assert markdown.markdown_to_html(text) == html


def test_markdown_to_html_heading_ids_are_unique():
    toc = [(2, "errata", "Errata")]
    out = markdown.markdown_to_html("## Errata\n\n### A *b* `c`\n\n### A b c", toc=toc)
    assert out == ('<h2 id="errata-2">Errata</h2>\n<h3 id="a-b-c">A <em>b</em> '
                   '<code>c</code></h3>\n<h3 id="a-b-c-2">A b c</h3>')
    assert toc[1:] == [(2, "errata-2", "Errata"), (3, "a-b-c", "A b c"),
                       (3, "a-b-c-2", "A b c")]

