"""Tests of modalctl.paper: Tables 1 and 2 recomputed."""

import numpy as np
import pytest

import modalctl
from modalctl import (Table1Statistics, Table2Result, examples, read_record,
                      table1_statistics, table2)
# internal: the paper's printed tables and Table 1's designs are not in the facade
from modalctl.paper.tables import PAPER_TABLE1, PAPER_TABLE2, table1_designs


@pytest.fixture(scope="module")
def stats():
    # a handful of short realisations keeps the test fast; the report uses more
    return table1_statistics(n_seeds=3, seed=0, duration=8.0)


def test_table1_statistics_structure(stats):
    assert isinstance(stats, Table1Statistics)
    assert stats.seeds == (0, 1, 2) and stats.duration == 8.0 and stats.dt == 0.01
    assert stats.designs == ("MIMSC", "IMSC (Ex. 1 weights)", "IMSC (MIMSC weights)")
    rows = {r["quantity"]: r for r in stats.table()}
    assert len(rows) == 6 + 6 + 6
    assert rows["max disp (cm)"]["paper uncontrolled"] == 8.88
    assert rows["rms acc (cm/s^2)"]["paper MIMSC"] == 161.0
    assert rows["max u[5] (kN)"]["paper MIMSC"] == 141.59
    assert rows["reduction max disp (%)"]["paper MIMSC"] == pytest.approx(62.2, abs=0.05)
    assert rows["reduction max acc (%)"]["paper MIMSC"] == pytest.approx(51.0, abs=0.1)
    x = stats.samples["MIMSC"]["rms disp (cm)"]
    assert x.shape == (3,)
    assert rows["rms disp (cm)"]["MIMSC mean"] == pytest.approx(np.mean(x))
    assert rows["rms disp (cm)"]["MIMSC sd"] == pytest.approx(np.std(x, ddof=1))
    assert rows["max u[0] (kN)"]["uncontrolled mean"] is None


def test_table1_reductions_are_per_realisation(stats):
    unc = stats.samples["uncontrolled"]["max vel (cm/s)"]
    ctl = stats.samples["MIMSC"]["max vel (cm/s)"]
    np.testing.assert_allclose(stats.samples["MIMSC"]["reduction max vel (%)"],
                               100 * (unc - ctl) / unc)
    assert stats.mean("MIMSC", "reduction rms disp (%)") > 20.0


def test_table1_reduction_rows_are_labelled_as_percentages(stats):
    reductions = [r["quantity"] for r in stats.table()
                  if r["quantity"].startswith("reduction")]
    assert reductions == ["reduction max disp (%)", "reduction max vel (%)",
                          "reduction max acc (%)", "reduction rms disp (%)",
                          "reduction rms vel (%)", "reduction rms acc (%)"]
    assert not any(k.startswith("reduction") and not k.endswith("(%)")
                   for k in stats.samples["MIMSC"])
    assert "| reduction max disp (%) |" in stats.to_markdown()


def _plain(value):
    """Only Python numbers, str, None (and containers of them) in a table."""
    if isinstance(value, dict) or hasattr(value, "items"):
        return all(_plain(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or type(value) in (float, int, str, bool)


def test_tables_hold_plain_numbers(stats):
    rows = stats.table()
    assert _plain(rows) and "np.float64" not in repr(rows)
    t2 = table2(xi1=0.01)
    assert _plain(t2.table()) and "np.float64" not in repr(t2.table())
    assert "np.float64" not in repr(t2.rows)


def test_table1_same_seeds_same_numbers(stats):
    again = table1_statistics(n_seeds=1, seed=2, duration=8.0)
    assert again.samples["MIMSC"]["max disp (cm)"][0] == \
        stats.samples["MIMSC"]["max disp (cm)"][2]


def test_imsc_with_mimsc_weights_equals_mimsc_on_six_story(stats):
    # Uniform masses and D = I: the minimum-norm IMSC allocation is M phi_1,
    # MIMSC's, and R = R1 m1* gives the same modal gains: same responses.
    for col in ("max disp (cm)", "rms acc (cm/s^2)", "max u[5] (kN)"):
        np.testing.assert_allclose(stats.samples["IMSC (MIMSC weights)"][col],
                                   stats.samples["MIMSC"][col], rtol=1e-7)
    d = table1_designs()
    np.testing.assert_allclose(d["IMSC (MIMSC weights)"].K, d["MIMSC"].K,
                               rtol=1e-9, atol=1e-9 * np.abs(d["MIMSC"].K).max())


def test_table1_display(stats):
    md = stats.to_markdown()
    assert "| max disp (cm) | 8.88 |" in md and "±" in md
    assert "8 s" in md and "3 realisations" in md
    assert repr(stats).startswith("Table1Statistics(")
    assert "<table>" in stats._repr_html_()


def test_table1_argument_checks():
    with pytest.raises(ValueError, match="n_seeds"):
        table1_statistics(n_seeds=0)
    with pytest.raises(TypeError, match="n_seeds"):
        table1_statistics(n_seeds=2.5)


def test_table2_default_is_a_labelled_substitute():
    t2 = table2()
    assert isinstance(t2, Table2Result) and t2.substitute
    assert "substitute" in t2.record.name
    assert "SUBSTITUTE" in t2.to_markdown() and "SUBSTITUTE" in repr(t2)
    assert [r["xi1"] for r in t2.rows] == [0.01, 0.02]
    row = t2.rows[0]
    assert row["paper uncontrolled (cm)"] == 23.39 and row["paper force at roof (kN)"] == 139.6
    assert row["reduction (%)"] == pytest.approx(
        100 * (row["uncontrolled (cm)"] - row["controlled (cm)"]) / row["uncontrolled (cm)"])
    cmp = t2.comparisons[0]
    assert row["uncontrolled (cm)"] == pytest.approx(100 * cmp.uncontrolled.peak["z[4]"])
    assert row["force at roof (kN)"] == pytest.approx(cmp.controlled[0].peak["u[4]"] / 1e3)
    assert row["controlled (cm)"] < row["uncontrolled (cm)"]


def test_table2_checks():
    with pytest.raises(TypeError, match="record"):
        table2(np.zeros(10))
    with pytest.raises(ValueError, match="xi1"):
        table2(xi1=1.5)
    assert table2(xi1=0.05).rows[0]["paper controlled (cm)"] is None


@pytest.fixture(scope="module")
def rinaldi_table2(records_dir):
    path = records_dir / "RRS228.AT2"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    record = read_record(path).scaled_to_pga(0.58, units="g").truncated(15.0)
    return table2(record)


def test_table2_rinaldi_uncontrolled_is_of_the_papers_order(rinaldi_table2):
    # The 228-degree component scaled to 0.58 g, identified masses: not the
    # paper's exact record or model, so agreement within a factor 2.
    assert not rinaldi_table2.substitute
    for row in rinaldi_table2.rows:
        computed, paper = row["uncontrolled (cm)"], row["paper uncontrolled (cm)"]
        assert 0.5 * paper < computed < 2 * paper, (
            f"xi1={row['xi1']}: uncontrolled peak roof displacement {computed:.2f} cm, "
            f"paper {paper} cm")


def test_table2_rinaldi_design_of_eq54_overdamps_mode_1(rinaldi_table2):
    # What the paper's stated design does: s1, d1 of Eq. (54) (reproduced
    # to 1-2 %) give mode 1 a closed-loop damping ratio of about 4, far
    # beyond critical, and cut the roof displacement by over 80 %.
    b = examples.ucla_math_science(0.01)
    c = modalctl.mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
    assert c.s[0] == pytest.approx(4.718e6, rel=0.02), (c.s[0], "paper 4.718e6 N/m")
    assert c.d[0] == pytest.approx(1.053e7, rel=0.05), (c.d[0], "paper 1.053e7 N s/m")
    assert c.closed_loop_xi[0] > 2.0
    for row in rinaldi_table2.rows:
        assert row["reduction (%)"] > 80.0, (
            f"xi1={row['xi1']}: reduction {row['reduction (%)']:.1f} %, "
            f"paper {row['paper reduction (%)']} %")


@pytest.mark.xfail(strict=True, reason=(
    "paper's Table 2 (12.28 cm, 47.5 %, 139.6 kN) is inconsistent with its "
    "Eq. (54) gains, which overdamp mode 0 (the paper's mode 1): computed ~1.4 cm, ~94 %, ~830 kN"))
def test_table2_rinaldi_controlled_matches_paper(rinaldi_table2):
    for row in rinaldi_table2.rows:
        computed, paper = row["controlled (cm)"], row["paper controlled (cm)"]
        assert 0.5 * paper < computed < 2 * paper, (
            f"xi1={row['xi1']}: controlled {computed:.2f} cm, paper {paper} cm")
        assert 30.0 <= row["reduction (%)"] <= 70.0, (
            f"reduction {row['reduction (%)']:.1f} %, paper {row['paper reduction (%)']} %")


def test_paper_tables_are_consistent():
    # the text's reductions 62.2, 63.6, 51 % follow from Table 1's values
    red = PAPER_TABLE1["reduction (%)"]
    assert [round(red[c], 1) for c in ("max disp (cm)", "max vel (cm/s)")] == [62.2, 63.6]
    assert round(red["max acc (cm/s^2)"]) == 51
    for unc, ctl, red2, _ in PAPER_TABLE2.values():
        assert 100 * (unc - ctl) / unc == pytest.approx(red2, abs=0.05)
