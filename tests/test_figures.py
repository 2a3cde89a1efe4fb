"""modalctl.paper.figures: the report draws only on figures it owns.

The figure helpers are internals of the report (private names), tested
directly to check that no pyplot figure is ever made.
"""

import pytest

import modalctl
from modalctl.paper import figures, report, sections


class _RecordingDoc:
    """Collects what a report section adds (tables, figures)."""

    def __init__(self):
        self.tables, self.figures = [], []

    def table(self, t):
        self.tables.append(t)
        return t

    def figure(self, fig, name, caption):
        self.figures.append((getattr(fig, "figure", fig), name, caption))


@pytest.mark.filterwarnings("error::FutureWarning")
def test_report_figures_are_drawn_without_pyplot():
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    before = plt.get_fignums()
    fig = figures._damping_ratio_figure()
    assert isinstance(fig, Figure) and fig.canvas.manager is None
    b = modalctl.examples.six_story()
    c = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    doc = _RecordingDoc()
    sections._section_frequency(doc, b, {"MIMSC": c}, 0.0159, "t", "roof",
                                report._SpilloverCache(), 10.0, None, "test building")
    assert [name for _, name, _ in doc.figures] == ["t_bode", "t_pole_zero"]
    for fig, _, caption in doc.figures:
        assert isinstance(fig, Figure) and fig.canvas.manager is None
        assert caption.startswith("Figure ") and "test building" in caption
    assert plt.get_fignums() == before, "no pyplot figure was made"
