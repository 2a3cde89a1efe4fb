"""modalctl.paper.sections: the report's sentences come from computed values.

`_example1_beta_hypotheses` is an internal of the report, tested directly
because docs/errata.md quotes its numbers.
"""

from pathlib import Path

import modalctl
from modalctl.paper import sections

ROOT = Path(__file__).resolve().parents[1]


def test_errata_beta_and_overdamped_mode_are_the_computed_ones():
    import numpy as np
    errata = (ROOT / "docs" / "errata.md").read_text(encoding="utf-8")
    b = modalctl.examples.six_story()
    hyp = sections._example1_beta_hypotheses(modalctl.modal_analysis(b))
    for label, (_, beta) in list(hyp["beta"].items())[:3]:
        assert f"| {label} | {beta:.4f} |" in errata, label
    assert "rounds gamma to 0.0044 before" not in errata
    assert "about 4.3)" not in errata
    u = modalctl.examples.ucla_math_science(0.01)
    c = modalctl.mimsc(u, 1, 1e5, 1e5, modalctl.examples.UCLA_R1_SI)
    t = modalctl.modal_damping_table(modalctl.closed_loop(u, c), c)
    p = np.sort(t.poles[0].real)[::-1]
    assert t.overdamped[0]
    assert f"{p[0]:.4g} and {p[1]:.4g} rad/s" in errata
    assert "Measured over seeds 0-99" in errata and "100 seeds" not in errata
