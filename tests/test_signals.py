"""The one signal-name parser and unit table (modalctl._core.signals).

Reached through the public modules that re-export them (simulate,
units); the strict output parser through ModalClosedLoop's outputs.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

import modalctl as mc
from modalctl.analysis import simulate, units

GROUPS = ("z", "v", "a", "drift", "u")


def test_one_unit_table():
    assert simulate.SIGNAL_UNITS is units.UNITS
    assert dict(simulate.SIGNAL_UNITS) == {"z": "m", "v": "m/s", "a": "m/s^2",
                                           "drift": "m", "u": "N", "q": "m",
                                           "dq": "m/s"}
    with pytest.raises(TypeError):
        units.UNITS["z"] = "cm"   # read-only: no process-wide changes
    assert units.gain_unit("z[5]") == "s^2"
    assert units.h2_unit("u[0]") == "N s^1.5/m"


@given(st.sampled_from(GROUPS + ("q", "dq", "my signal")), st.integers(-5, 10 ** 6))
def test_split_signal_round_trip(group, index):
    assert simulate.split_signal(f"{group}[{index}]") == (group, index)
    assert simulate.split_signal(group) == (group, None)


@pytest.mark.parametrize("label, expected", [
    ("ag", ("ag", None)), ("a[b][3]", ("a[b]", 3)), ("z[x]", ("z[x]", None)),
    ("", ("", None)), ("[3]", ("[3]", None)), ("z[05]", ("z", 5))])
def test_split_signal_odd_names(label, expected):
    assert simulate.split_signal(label) == expected


def test_modal_loop_outputs_use_the_strict_parser(six, example1):
    loop = mc.closed_loop(six, example1, method="modal")
    m = six.m
    assert loop.resolve_outputs([" drift[1] ", "u"]) == ("drift[1]",) + tuple(
        f"u[{j}]" for j in range(m))
    for bad in ("z[-1]", "q[0]", "ag", "z [1]", "Z[1]"):
        with pytest.raises(ValueError, match="unknown output"):
            loop.resolve_outputs([bad])
    with pytest.raises(ValueError, match="out of range"):
        loop.resolve_outputs(["z[6]"])


def test_comparison_takes_its_units_generically(six, example2):
    """compare(units=...) sets the table's units; the default is TABLE_UNITS (cm, kN)."""
    from modalctl import band_limited_white_noise
    c = example2
    gm = band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)
    si = {g: (1.0, u, g) for g, u in simulate.SIGNAL_UNITS.items()}
    cmp_si = mc.compare(six, c, gm, units=si)
    cmp_cm = mc.compare(six, c, gm)
    assert cmp_cm.units is simulate.TABLE_UNITS
    assert mc.paper.tables.PAPER_TABLE_UNITS is simulate.TABLE_UNITS
    # one table of display units, in the base layer (the plots read it there,
    # not from the paper subpackage)
    # internal: the base layer's table is what is tested
    from modalctl._core.signals import DISPLAY_UNITS
    assert simulate.TABLE_UNITS is DISPLAY_UNITS
    assert cmp_si.columns()[0] == "max z (m)" and cmp_cm.columns()[0] == "max disp (cm)"
    assert cmp_si.columns()[-1] == "max u[5] (N)" and cmp_cm.columns()[-1] == "max u[5] (kN)"
    row_si, row_cm = cmp_si.table()[1], cmp_cm.table()[1]
    assert row_cm["max disp (cm)"] == pytest.approx(100 * row_si["max z (m)"], rel=1e-12)
    assert row_cm["max u[5] (kN)"] == pytest.approx(1e-3 * row_si["max u[5] (N)"], rel=1e-12)
