"""The report's figures, drawn on matplotlib Figures the report makes itself.

No pyplot and no backend switch: every figure is a `matplotlib.figure.Figure`
made by `_canvas`, handed to the plot functions as ``ax=``, and numbered
"Figure 1", "Figure 2", ... in the order the report shows them.
"""

from __future__ import annotations

import numpy as np

from .document import _Document

__all__: list[str] = []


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


def _frequency_figures(figure: _Figures, systems: dict, n: int, where: str,
                       prefix: str, roof_label: str, n_modes: int | None) -> None:
    """Bode magnitudes and poles and zeros of the closed loops `systems`.

    `n` is the number of DOFs (the roof is DOF n - 1); `n_modes` (truncated
    loops) plots the poles only.
    """
    from ..analysis.bode import bode_comparison
    from ..analysis.pole_zero import pole_zero_comparison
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


def _six_story_figures(figure: _Figures, b, motion, cmp, c_imsc, c_mimsc,
                       labels: tuple, seed: int, S0: float, f_max: float) -> None:
    """The paper's Figs. 2-8: the white-noise excitation (seed `seed`, S0,
    `f_max`), the roof time histories of `cmp` and the higher-mode
    contributions of the IMSC and MIMSC designs."""
    from ..analysis.plots import (plot_ground_motion, plot_higher_mode_contributions,
                                  plot_time_histories)
    _, ax = _canvas(1, 1, height=2.8)
    figure(plot_ground_motion(motion, ax=ax), "six_story_ground_motion",
           f"six-story building (the paper's Fig. 2): band-limited white noise, "
           f"S0 = {S0} m^2/s^3, 0-{f_max:g} Hz (seed {seed})")
    _, axes = _canvas(3, 1)
    figure(plot_time_histories(cmp, ["a[5]", "v[5]", "z[5]"], ax=axes),
           "six_story_time_histories",
           "six-story building (the paper's Figs. 3-5): roof absolute "
           "acceleration, velocity and displacement, uncontrolled and "
           f"controlled (seed {seed})")
    _, axes = _canvas(3, 1)
    uncontrolled = [k for k in range(b.n) if k not in c_imsc.modes]
    cplt = plot_higher_mode_contributions(b, [c_imsc, c_mimsc], motion,
                                          labels=labels[::-1], ax=axes)
    figure(cplt, "six_story_higher_modes",
           "six-story building (the paper's Figs. 6-8): contribution of the "
           f"uncontrolled modes {uncontrolled[0]}-{uncontrolled[-1]} (the "
           f"paper's modes {uncontrolled[0] + 1}-{uncontrolled[-1] + 1}) to the "
           "roof response (first 5 s)")


def _ucla_figures(figure: _Figures, t2: dict, substitute: bool) -> None:
    """The paper's Figs. 11-13: the UCLA excitation and roof displacements of
    Table 2 (`t2`, masses=periods)."""
    from ..analysis.plots import plot_ground_motion, plot_time_histories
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
