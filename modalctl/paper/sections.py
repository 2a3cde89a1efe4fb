"""The sections of the reports, their tables and sentences generated from the
paper's printed values (`PAPER_VALUES`) and the computed results.

Each ``_section_*`` function adds headings, paragraphs, tables and figures
to a `_Document`; `_summary` writes the report's key numbers from the
report's own tables. The reproduction report (`reproduce`) and the design
report (`design_report`) put them together.
"""

from __future__ import annotations

import math
import re
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .._core.signals import signal_group
from ..excitation.ground_motion import G
from .document import (ReportTable, _comparison_table, _diff, _Document, _fmt, _paper,
                       _pm, _seed_range, _slug)
from .examples import PAPER_S0, SIX_STORY_DAMPING, SIX_STORY_MASS, SIX_STORY_STIFFNESS
from .figures import _Figures, _frequency_figures

__all__ = ["PAPER_VALUES"]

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
    doc.para(f"Floor mass {_fmt(SIX_STORY_MASS)} kg, story stiffness "
             f"{_fmt(SIX_STORY_STIFFNESS)} N/m, modal damping "
             f"{100 * SIX_STORY_DAMPING[0]:g}-{100 * SIX_STORY_DAMPING[-1]:g} %, mode "
             "shapes of unit length (the paper's normalisation).")
    doc.table(_comparison_table(
        "appendix_a", "Appendix A: omega^2, k*, 2 xi omega, m*", items,
        "Appendix A was computed with k = 3.404e5 kN/m (Yang et al.), not the "
        f"stated {_fmt(SIX_STORY_STIFFNESS / 1e3)}, hence the +0.03 % (omega_1^2 is "
        f"printed to 3 digits); its 2 xi_6 omega_6 = {P['two_xi_omega'][5]} is a "
        "misprint (see the errata)."))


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
    from ..analysis.damping_table import format_poles, modal_damping_table
    from ..analysis.h2 import h2_table, h2_variance_check
    figure = _Figures(doc) if figure is None else figure
    where = where or (b.name or "structure")
    n = b.n
    loop_opts = {} if n_modes is None else {"n_modes": n_modes}
    systems = {"uncontrolled": closed_loop(b, **loop_opts)}
    systems.update({k: closed_loop(b, c, **loop_opts) for k, c in designs.items()})
    _frequency_figures(figure, systems, n, where, prefix, roof_label, n_modes)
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
        f"{RINALDI_PGA_G:g} g, {RINALDI_DURATION:g} s), which cannot be shipped; pass it with "
        "`modalctl reproduce --record FILE`. A different record gives different "
        "peaks: only the reduction is comparable in kind."))
    return results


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


def _section_ucla_forces(doc: _Document, b, c, cmp, substitute: bool) -> dict:
    """Peak control forces of the UCLA MIMSC design beside the building's weight.

    Also returns the design's closed-loop modal damping table (``damping``).
    """
    from ..loop.closed_loop import closed_loop
    from ..analysis.damping_table import modal_damping_table
    from .tables import PAPER_TABLE2
    res = cmp.controlled[0]
    u = np.asarray(res.control_forces)              # (floors, samples), N
    peaks = np.max(np.abs(u), axis=1)
    total = float(np.max(np.abs(u.sum(axis=0))))
    weight = float(np.sum(np.diag(np.asarray(b.M)))) * G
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
        f"Forces of this size are far beyond the paper's {PAPER_TABLE2[0.01][3]:g} kN "
        "roof force: "
        "the Eq. (54) design overdamps mode 0."))
    return {"peaks": peaks, "total": total, "weight": weight,
            "damping": modal_damping_table(closed_loop(b, c), c)}


def _summary(doc: _Document, st, freq, t2, substitute: bool,
             forces: dict) -> list[str]:
    """Key numbers, from the report's own tables and results."""
    from ..analysis.damping_table import format_poles
    from .tables import PAPER_TABLE1, reduction_key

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
        f"paper, one realisation: "
        f"{PAPER_TABLE1['reduction (%)']['max disp (cm)']:.1f} %).",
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
        f"paper {t2r['paper uncontrolled (cm)']:.2f} -> "
        f"{t2r['paper controlled (cm)']:.2f} cm, {t2r['paper reduction (%)']:.1f} %). "
        f"{mode0}",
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


def _modes_table(mm, normalization: str) -> ReportTable:
    """The modes of a design report: frequencies, damping, modal masses."""
    return ReportTable(
        "modes", f"Modes ({normalization} normalisation)",
        ("mode", "omega (rad/s)", "f (Hz)", "T (s)", "xi (%)", "m* (kg)",
         "k* (N/m)", "effective mass (%)"),
        tuple((str(r["mode"]), _fmt(r["omega"]), _fmt(r["f_hz"]),
               _fmt(r["period"]), f"{100 * r['xi']:.3f}", _fmt(r["m_star"]),
               _fmt(r["k_star"]), f"{r['eff_mass_pct']:.2f}")
              for r in mm.table()))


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


def _errata_text() -> str | None:
    """docs/errata.md of the source tree, headings moved one level down."""
    path = Path(__file__).resolve().parents[2] / "docs" / "errata.md"
    if not path.is_file():
        return None
    text = path.read_text(encoding="utf-8")
    return re.sub(r"^(#{1,5}) ", r"#\1 ", text, flags=re.M)


def _section_errata(doc: _Document) -> None:
    """The errata (docs/errata.md), or a pointer to them."""
    errata = _errata_text()
    if errata is None:
        doc.heading(2, "Errata")
        doc.para("docs/errata.md of the source tree is not available here; "
                 "see the project's documentation.")
    else:
        doc.markdown(errata)


def _section_versions(doc: _Document, versions: dict) -> None:
    """The Software table: the versions the report was computed with."""
    doc.heading(2, "Versions")
    doc.table(ReportTable("versions", "Software", ("package", "version"),
                          tuple(versions.items())))
