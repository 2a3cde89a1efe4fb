"""The benchmark report sections are formatted from their results (no timing here)."""

import benchmarks


def _result():
    Row = benchmarks.Row
    rows = [Row(200, "build", 0.5, 2.0, 120.0, 480.0),
            Row(200, "simulate (2000 steps)", 2.5, 4.9, 39.0, 218.0, agreement=2.4e-7),
            Row(200, "build + simulate", 1.0, 6.0, 160.0, 480.0, agreement=2.4e-7)]
    return dict(n=200, R=10, core=40, sensors=("a[39]", "a[199]"), outputs=["z[199]", "y[0]"],
                rows=rows, coupling="triangular (upstream)", generic_states=1620,
                pade_order=5, same_noise=True)


def test_loop_sections_are_markdown_with_their_table_and_targets():
    machine = {"date": "2026-12-15T00:00:00", "load average (start)": "0 0 0"}
    for fun, title, targets in ((benchmarks.output_feedback_markdown, benchmarks.OF_SECTION,
                                 benchmarks.OF_TARGETS),
                                (benchmarks.implemented_markdown, benchmarks.IMPL_SECTION,
                                 benchmarks.IMPL_TARGETS)):
        text = fun(_result(), machine)
        assert isinstance(text, str) and text.startswith(title)
        assert "| 200 | build + simulate | " in text and "| 160x | 2.4e-07 |" in text
        met = "met" if 2.4e-7 <= targets["agreement"] else "NOT met"
        assert f"agreement 2.4e-07 (needs <= {targets['agreement']:g}: {met})." in text
