"""The time-history results of the paper, recomputed (Tables 1 and 2).

`table1_statistics` reproduces Example 2's Table 1 statistically: the
excitation is random, so one realisation cannot be matched, but the mean
and spread over many seeded realisations can be set beside the paper's
single run. `table2` recomputes Table 2 (UCLA Math-Science building) on a
user-supplied record or on a clearly labelled synthetic substitute for the
Rinaldi record, which cannot be shipped.

All inputs are SI; the tables use the paper's units (cm, cm/s, cm/s^2, kN).
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from . import examples
from .._core.validation import markdown_table, readonly
from ..loop.closed_loop import closed_loop
from ..excitation.ground_motion import GroundMotion, band_limited_white_noise, near_fault_substitute
from ..design.imsc import imsc
from ..design.mimsc import mimsc
from ..model.modal_analysis import modal_analysis
from .._core.signals import DISPLAY_UNITS
from ..analysis.simulate import Comparison, _fmt, compare, simulate

__all__ = ["table1_statistics", "Table1Statistics", "table2", "Table2Result",
           "reduction_key", "PAPER_TABLE1", "PAPER_TABLE2", "TABLE1_DURATION"]

#: Record length (s) assumed for Example 2. The paper does not state it; it
#: shows "only 5 s" of its responses in Figs. 6-8 "for clarity", so the runs
#: were longer. 20 s is assumed (see `table1_statistics`).
TABLE1_DURATION = 20.0

#: The units of the paper's Tables 1 and 2 (cm, cm/s, cm/s^2, kN), per signal
#: group: (factor from SI, unit, short column name), given to `Comparison`.
#: They are the library's engineering display units (`_core.signals`), not a
#: paper-specific table: the paper happens to print in cm and kN.
PAPER_TABLE_UNITS = DISPLAY_UNITS

_RESPONSE_COLUMNS = ("max disp (cm)", "max vel (cm/s)", "max acc (cm/s^2)",
                     "rms disp (cm)", "rms vel (cm/s)", "rms acc (cm/s^2)")

_T1_UNC = (8.88, 67.60, 613.0, 5.20, 38.54, 314.0)
_T1_CTL = (3.36, 24.62, 300.0, 1.97, 14.28, 161.0)
_T1_FORCES = (34.12, 66.28, 94.57, 117.74, 133.36, 141.59)

#: The paper's Table 1 (roof of the six-story building, MIMSC, one
#: realisation). Reductions are computed from the printed values; for the
#: peaks they equal the text's 62.2 %, 63.6 % and 51 %.
PAPER_TABLE1 = MappingProxyType({
    "uncontrolled": MappingProxyType(dict(zip(_RESPONSE_COLUMNS, _T1_UNC))),
    "controlled": MappingProxyType(dict(zip(_RESPONSE_COLUMNS, _T1_CTL))),
    "reduction (%)": MappingProxyType({c: 100.0 * (u - k) / u for c, u, k in
                                       zip(_RESPONSE_COLUMNS, _T1_UNC, _T1_CTL)}),
    "forces (kN)": _T1_FORCES,
})

#: The paper's Table 2: xi1 -> (uncontrolled peak roof displacement (cm),
#: controlled (cm), reduction (%), peak roof force (kN)).
PAPER_TABLE2 = MappingProxyType({0.01: (23.39, 12.28, 47.50, 139.6),
                                 0.02: (22.07, 12.05, 45.40, 136.7)})


def reduction_key(column: str) -> str:
    """Name of the reduction (%) of a response column.

    ``"max disp (cm)"`` -> ``"reduction max disp (%)"``: a reduction is a
    percentage whatever the unit of the response.

    See Also
    --------
    table1_statistics : the statistics whose reductions it names.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Table 1: the reductions it names.
    """
    return "reduction " + column.rsplit(" (", 1)[0] + " (%)"


def _check_count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    return int(value)


def _mean_sd(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    sd = float(np.std(x, ddof=1)) if x.size > 1 else math.nan
    return float(np.mean(x)), sd


# ---------------------------------------------------------------------------
# Table 1

class _PaperTable:
    """The text, markdown and HTML forms shared by the paper's tables.

    A subclass provides ``_cells()`` (header row, body rows of str) and
    ``_caption()``; ``_FIRST_COLUMN_LEFT`` left-aligns the first column of
    the text form (the others are right-aligned).
    """

    _FIRST_COLUMN_LEFT = False

    def to_markdown(self) -> str:
        """The table as GitHub markdown, the paper's values beside."""
        head, body = self._cells()
        return "\n".join([self._caption(), ""] + markdown_table(head, body))

    def __repr__(self) -> str:
        head, body = self._cells()
        widths = [max(len(r[k]) for r in [head] + body) for k in range(len(head))]
        left = self._FIRST_COLUMN_LEFT
        lines = [f"{type(self).__name__}({self._caption()})"]
        for r in [head] + body:
            lines.append("  ".join(c.ljust(w) if left and not k else c.rjust(w)
                                   for k, (c, w) in enumerate(zip(r, widths))))
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        head, body = self._cells()
        h = "<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in head) + "</tr>"
        b = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r)
                    + "</tr>" for r in body)
        return f"<table><caption>{html.escape(self._caption())}</caption>{h}{b}</table>"


@dataclass(frozen=True, eq=False, repr=False)
class Table1Statistics(_PaperTable):
    """Statistics of Example 2's roof responses over seeded realisations.

    Attributes
    ----------
    designs : tuple of str
        Names of the controlled designs (the first is MIMSC, the paper's
        "controlled").
    seeds : tuple of int
        The seeds of `band_limited_white_noise`, one realisation each.
    duration, dt : float
        Record length and time step (s).
    S0 : float
        Two-sided PSD of the ground acceleration (m^2/s^3 per rad/s).
    f_max : float
        Band limit (Hz).
    samples : mapping
        ``samples[case][column]`` is an array over the seeds, with `case`
        ``"uncontrolled"`` or a design and `column` a column of
        `Comparison.table` (e.g. ``"max disp (cm)"``, ``"max u[5] (kN)"``)
        or, for the designs, its reduction in per cent, ``"reduction max
        disp (%)"`` (`reduction_key`).
    """

    designs: tuple
    seeds: tuple
    duration: float
    dt: float
    S0: float
    f_max: float
    samples: Mapping[str, Mapping[str, np.ndarray]]

    @property
    def n_seeds(self) -> int:
        """Number of realisations."""
        return len(self.seeds)

    def mean(self, case: str, column: str) -> float:
        """Mean over the seeds of one quantity (table units)."""
        return _mean_sd(self.samples[case][column])[0]

    def std(self, case: str, column: str) -> float:
        """Sample standard deviation (ddof=1) over the seeds (NaN for one seed)."""
        return _mean_sd(self.samples[case][column])[1]

    def _force_columns(self) -> list[str]:
        first = self.samples[self.designs[0]]
        return [c for c in first if c.startswith("max u[")]

    def table(self) -> list[dict]:
        """One row per quantity, the paper's values beside mean and sd.

        Returns
        -------
        list of dict
            Keys ``quantity``, ``paper uncontrolled``, ``uncontrolled mean``,
            ``uncontrolled sd``, ``paper MIMSC``, then ``<design> mean`` and
            ``<design> sd`` for each design (None where not applicable).
            Quantities: the six roof responses (peaks and RMS, cm, cm/s,
            cm/s^2), their reductions ``"reduction max disp (%)"`` ... (%)
            and the peak actuator forces ``"max u[j] (kN)"``. Numbers are
            Python floats.
        """
        rows = []
        forces = self._force_columns()
        reductions = {reduction_key(c): c for c in _RESPONSE_COLUMNS}
        quantities = list(_RESPONSE_COLUMNS) + list(reductions) + forces
        for q in quantities:
            row: dict[str, Any] = {"quantity": q}
            if q in _RESPONSE_COLUMNS:
                row["paper uncontrolled"] = PAPER_TABLE1["uncontrolled"][q]
                row["uncontrolled mean"], row["uncontrolled sd"] = \
                    _mean_sd(self.samples["uncontrolled"][q])
                row["paper MIMSC"] = PAPER_TABLE1["controlled"][q]
            else:
                row["paper uncontrolled"] = None
                row["uncontrolled mean"] = row["uncontrolled sd"] = None
                if q in reductions:
                    row["paper MIMSC"] = float(PAPER_TABLE1["reduction (%)"][reductions[q]])
                else:
                    j = forces.index(q)
                    row["paper MIMSC"] = (PAPER_TABLE1["forces (kN)"][j]
                                          if j < len(_T1_FORCES) else None)
            for d in self.designs:
                row[f"{d} mean"], row[f"{d} sd"] = _mean_sd(self.samples[d][q])
            rows.append(row)
        return rows

    def _cells(self) -> tuple[list[str], list[list[str]]]:
        head = (["quantity", "paper uncontrolled", "uncontrolled", "paper MIMSC"]
                + list(self.designs))
        body = []
        for row in self.table():
            def pm(prefix):
                m, s = row[f"{prefix} mean"], row[f"{prefix} sd"]
                if m is None:
                    return ""
                return f"{m:.4g} ± {s:.2g}" if math.isfinite(s) else f"{m:.4g}"
            body.append([row["quantity"], _fmt(row["paper uncontrolled"], 4),
                         pm("uncontrolled"), _fmt(row["paper MIMSC"], 4)]
                        + [pm(d) for d in self.designs])
        return head, body

    def _caption(self) -> str:
        return (f"Table 1 (roof, six-story building): mean ± sd over "
                f"{self.n_seeds} realisations (seeds {self.seeds[0]}.."
                f"{self.seeds[-1]}) of band-limited white noise S0={self.S0:g} "
                f"m^2/s^3, 0-{self.f_max:g} Hz, {self.duration:g} s at dt="
                f"{self.dt:g} s, from rest; paper: one realisation")

    # to_markdown, __repr__ and _repr_html_ come from _PaperTable
    _FIRST_COLUMN_LEFT = True


def table1_designs(structure=None) -> dict:
    """The designs of Table 1 on the six-story building, by name.

    ``"MIMSC"``: Q1 = Q2 = 1e5, R1 = 0.1 (Example 2); ``"IMSC (Ex. 1
    weights)"``: Q = diag(57.2, 1), R = 2 (Example 1); ``"IMSC (MIMSC
    weights)"``: Q = diag(1e5, 1e5), R = R1 m_1* (the modal weight MIMSC's
    R = R1 M^-1 amounts to), minimum-norm allocation. All control mode 0
    (the paper's mode 1) with unit-length mode shapes (the paper's
    normalisation).

    See Also
    --------
    table1_statistics : Table 1 over seeded realisations of these designs.
    modalctl.imsc, modalctl.mimsc : the designers.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Examples 1 and 2 (Eqs. 22, 50-52): the weights of the designs.
    """
    b = examples.six_story() if structure is None else structure
    m1 = modal_analysis(b).m_star[0]
    return {"MIMSC": mimsc(b, 1, 1e5, 1e5, 0.1),
            "IMSC (Ex. 1 weights)": imsc(b, 1, np.diag([57.2, 1.0]), 2.0),
            "IMSC (MIMSC weights)": imsc(b, 1, np.diag([1e5, 1e5]), 0.1 * m1)}


def table1_statistics(n_seeds: int = 100, seed: int = 0,
                      duration: float = TABLE1_DURATION, dt: float = 0.01, *,
                      S0: float = examples.PAPER_S0, f_max: float = 10.0) -> Table1Statistics:
    """Example 2's Table 1 reproduced statistically over seeded realisations.

    For seeds k = seed, ..., seed + n_seeds - 1 the six-story building is
    excited from rest by ``band_limited_white_noise(S0, f_max, duration,
    dt, seed=k)`` (with its default 1 s raised-cosine taper at each end,
    so a_g starts and ends at 0) and the roof's peak and RMS displacement,
    velocity and absolute acceleration and the peak actuator forces are
    recorded, for the uncontrolled structure and the designs of
    `table1_designs` (MIMSC, the paper's "controlled"; IMSC with Example 1's
    weights; IMSC with the MIMSC weights). Reductions are taken per
    realisation.

    The paper does not state its record length: Figs. 6-8 show "only 5 s"
    of longer runs. `duration` defaults to 20 s (`TABLE1_DURATION`). It
    matters for the uncontrolled structure: its 1 %-damped first mode needs
    about 1 / (xi_1 omega_1) = 13 s to approach stationarity, so its
    statistics grow with the duration (mean roof RMS displacement over
    seeds 0-99: 4.30, 5.64, 7.05 cm for 5, 10, 20 s from rest with the
    records' default 1 s tapers, 4.93, 6.00, 7.24 cm without them;
    stationary 9.56 cm; paper 5.20 cm). The controlled structure is
    near-stationary within a few seconds, so its statistics hardly depend
    on the duration.

    Parameters
    ----------
    n_seeds : int, optional
        Number of realisations (default 100: seeds 0-99, the seeds of every
        Table 1 statistic in the report, the errata and the notebooks;
        about 10-40 s).
    seed : int, optional
        First seed (default 0).
    duration : float, optional
        Record length (s), default 20.
    dt : float, optional
        Time step (s), default 0.01.
    S0 : float, optional
        Two-sided PSD (m^2/s^3 per rad/s), default the paper's
        `PAPER_S0` = 0.0159.
    f_max : float, optional
        Band limit (Hz), default the paper's 10.

    Returns
    -------
    Table1Statistics

    Raises
    ------
    TypeError, ValueError
        If `n_seeds` is not a positive int, or the noise parameters are
        invalid (see `band_limited_white_noise`).

    See Also
    --------
    modalctl.paper.tables.table1_designs : the designs compared.
    table2 : the paper's Table 2 (UCLA building).
    modalctl.band_limited_white_noise : the excitation of each realisation.
    modalctl.compare : one realisation, uncontrolled and controlled.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Example 2: Table 1 and Figs. 2-8.

    Examples
    --------
    >>> st = table1_statistics(n_seeds=2, duration=5.0)
    >>> st.n_seeds, st.designs[0]
    (2, 'MIMSC')
    """
    n_seeds = _check_count(n_seeds, "n_seeds")
    seed = _check_count(seed, "seed")
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be at least 1, got {n_seeds}")
    b = examples.six_story()
    designs = table1_designs(b)
    names = tuple(designs)
    # Closed loops are built once and reused for every realisation.
    loop0 = closed_loop(b)
    loops = [closed_loop(b, c) for c in designs.values()]
    seeds = tuple(range(seed, seed + n_seeds))
    collected: dict[str, dict[str, list]] = {}
    for k in seeds:
        motion = band_limited_white_noise(S0, f_max, duration, dt, seed=k)
        cmp = Comparison(simulate(loop0, motion, name="uncontrolled"),
                         tuple(simulate(cl, motion, name=nm)
                               for cl, nm in zip(loops, names)),
                         names, ("z", "v", "a"), b.n - 1, motion, b.name,
                         PAPER_TABLE_UNITS)
        for row in cmp.table():
            if row["case"] == "uncontrolled":
                if row["design"] != names[0]:
                    continue
                case, prefix = "uncontrolled", ""
            elif row["case"] == "controlled":
                case, prefix = row["design"], ""
            else:
                case, prefix = row["design"], "reduction "
            bucket = collected.setdefault(case, {})
            for col, value in row.items():
                if col in ("design", "case") or value is None:
                    continue
                key = reduction_key(col) if prefix else col
                bucket.setdefault(key, []).append(value)
    samples = MappingProxyType({
        case: MappingProxyType({col: readonly(v, float) for col, v in cols.items()})
        for case, cols in collected.items()})
    return Table1Statistics(names, seeds, float(duration), float(dt), float(S0),
                            float(f_max), samples)




# ---------------------------------------------------------------------------
# Table 2

@dataclass(frozen=True, eq=False, repr=False)
class Table2Result(_PaperTable):
    """Table 2 recomputed: UCLA roof displacement with and without MIMSC.

    Attributes
    ----------
    rows : tuple of dict
        One per damping ratio: ``xi1``, ``uncontrolled (cm)``, ``controlled
        (cm)``, ``reduction (%)``, ``force at roof (kN)`` and the paper's
        values ``paper ...`` (None for a damping ratio the paper lacks).
    comparisons : tuple of Comparison
        The simulations behind each row (for `plot_time_histories`, Figs.
        12-13).
    record : GroundMotion
        The excitation.
    substitute : bool
        True when the record is the synthetic `near_fault_substitute`, not
        the Rinaldi recording.
    """

    rows: tuple
    comparisons: tuple
    record: GroundMotion
    substitute: bool

    def table(self) -> list[dict]:
        """The rows as a list of dicts (copies; numbers are Python floats)."""
        return [dict(r) for r in self.rows]

    def _caption(self) -> str:
        what = ("SUBSTITUTE record (synthetic near-fault motion, not the Rinaldi "
                "recording)" if self.substitute else "record")
        return (f"Table 2 (UCLA Math-Science building, MIMSC): peak roof "
                f"displacement, {what} {self.record.name!r}, PGA "
                f"{self.record.pga_g:.3g} g, {self.record.duration:g} s")

    _COLUMNS = ("uncontrolled (cm)", "controlled (cm)", "reduction (%)",
                "force at roof (kN)")

    def _cells(self) -> tuple[list[str], list[list[str]]]:
        head = ["xi1 (%)"]
        for c in self._COLUMNS:
            head += [c, f"paper {c}"]
        body = []
        for r in self.rows:
            cells = [f"{100 * r['xi1']:g}"]
            for c in self._COLUMNS:
                cells += [_fmt(r[c], 4), _fmt(r[f"paper {c}"], 4)]
            body.append(cells)
        return head, body

    # to_markdown, __repr__ and _repr_html_ come from _PaperTable


def table2(record: GroundMotion | None = None, xi1=(0.01, 0.02), *,
           Q1: float = 1e5, Q2: float = 1e5, R1: float = examples.UCLA_R1_SI,
           masses="periods") -> Table2Result:
    """Table 2 recomputed: peak roof displacement of the UCLA building.

    For each first-mode damping ratio the building
    ``examples.ucla_math_science(xi1, masses=masses)`` is simulated without
    control and with MIMSC of its first mode (Q1 = Q2 = 1e5, R1 =
    `examples.UCLA_R1_SI` = 1e-4 in SI, the paper's R1 = 0.1 in kN, t, s
    units; D = I, five forces) under `record`.

    Parameters
    ----------
    record : GroundMotion, optional
        The excitation (m/s^2). The paper uses the Northridge 1994 Rinaldi
        record at PGA 0.58 g, 15 s; with the PEER file ``RRS228.AT2``:
        ``read_record(path).scaled_to_pga(0.58, units="g").truncated(15.0)``.
        Default: `near_fault_substitute`, a synthetic substitute, flagged
        as such in the result.
    xi1 : float or sequence of float, optional
        First-mode damping ratio(s), the paper's xi_1, one row each (default
        the paper's 1 % and 2 %); Rayleigh damping gives modes 0 and 1 (the
        paper's modes 1 and 2) this ratio.
    Q1, Q2 : float, optional
        MIMSC weights on mode 0's q and q' (the paper's q_1, q_1'; default
        1e5).
    R1 : float, optional
        MIMSC control weight scale, SI (default 1e-4).
    masses : optional
        Passed to `examples.ucla_math_science`.

    Returns
    -------
    Table2Result
        Uncontrolled and controlled peak roof displacement (cm), reduction
        (%), peak roof force (kN), beside the paper's values.

    Raises
    ------
    TypeError
        If `record` is not a GroundMotion.
    ValueError
        If a damping ratio is not in (0, 1).

    See Also
    --------
    table1_statistics : the paper's Table 1 (six-story building).
    modalctl.paper.examples.ucla_math_science : the building.
    modalctl.near_fault_substitute : the default excitation.
    modalctl.read_record : the Rinaldi record from a file.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Section 7: Table 2 under the Rinaldi record (Figs. 11-13).

    Examples
    --------
    >>> t2 = table2(xi1=0.01)
    >>> t2.substitute, t2.rows[0]["paper uncontrolled (cm)"]
    (True, 23.39)
    """
    substitute = record is None
    if substitute:
        record = near_fault_substitute()
    elif not isinstance(record, GroundMotion):
        raise TypeError(f"record must be a GroundMotion or None, got "
                        f"{type(record).__name__}")
    ratios = [xi1] if np.ndim(xi1) == 0 else list(xi1)
    if not ratios:
        raise ValueError("xi1 must give at least one damping ratio")
    rows, comparisons = [], []
    for xi in ratios:
        xi = float(xi)
        if not 0 < xi < 1:
            raise ValueError(f"xi1 must be damping ratios in (0, 1), got {xi}")
        b = examples.ucla_math_science(xi, masses=masses)
        cmp = compare(b, mimsc(b, 1, Q1, Q2, R1), record, labels="MIMSC",
                      outputs=("z",), units=PAPER_TABLE_UNITS)
        unc, ctl, red = cmp.table()
        paper = PAPER_TABLE2.get(round(xi, 6), (None,) * 4)
        row = {"xi1": xi, "uncontrolled (cm)": float(unc["max disp (cm)"]),
               "controlled (cm)": float(ctl["max disp (cm)"]),
               "reduction (%)": float(red["max disp (cm)"]),
               # D = I: the last actuator acts at the roof
               "force at roof (kN)": 1e-3 * float(cmp.controlled[0].peak_of("u")[-1])}
        row.update({f"paper {c}": None if p is None else float(p)
                    for c, p in zip(Table2Result._COLUMNS, paper)})
        rows.append(MappingProxyType(row))
        comparisons.append(cmp)
    return Table2Result(tuple(rows), tuple(comparisons), record, substitute)
