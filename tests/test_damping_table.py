"""modalctl.analysis.damping_table: closed-loop frequencies and damping per mode."""

import math

import control as ct
import numpy as np
import pytest

import modalctl
from modalctl import examples
from modalctl.analysis import damping_table

# modal closed forms against the dense StateSpace route
RTOL = 1e-8

N40 = 40           # floors of the forty_designs fixture (conftest)


def test_damping_table_marks_the_controlled_mode_and_its_design(six_designs):
    b, c_imsc, c_mimsc, systems = six_designs
    for c, label in ((c_imsc, "IMSC"), (c_mimsc, "MIMSC")):
        t = modalctl.modal_damping_table(systems[label], c)
        assert t.controlled.tolist() == [True] + [False] * 5
        np.testing.assert_allclose(t.wn[0], c.closed_loop_omega[0], rtol=1e-9)
        np.testing.assert_allclose(t.zeta[0], c.closed_loop_xi[0], rtol=1e-9)
        mm = c.modal_model
        # exact modal filter: the uncontrolled poles stay where they were
        np.testing.assert_allclose(t.wn[1:], mm.omega[1:], rtol=1e-9)
        np.testing.assert_allclose(t.zeta[1:], mm.xi[1:], rtol=1e-7)
        np.testing.assert_allclose(t.f, t.wn / (2 * np.pi))
        assert np.isnan(t.wn_design[1:]).all()


def test_damping_table_without_controller_is_the_structure(six_designs):
    b = six_designs[0]
    t = modalctl.modal_damping_table(six_designs[3]["uncontrolled"])
    mm = modalctl.modal_analysis(b)
    assert t.mode.tolist() == [0, 1, 2, 3, 4, 5]      # zero-based, as the API
    assert not t.controlled.any()
    np.testing.assert_allclose(t.wn, mm.omega, rtol=1e-10)
    np.testing.assert_allclose(t.zeta, examples.SIX_STORY_DAMPING, rtol=1e-8)


def test_damping_table_matches_an_overdamped_controlled_mode(ucla_designs):
    """UCLA MIMSC overdamps mode 1: two real poles, matched as one mode."""
    b, _, c = ucla_designs
    t = modalctl.modal_damping_table(modalctl.closed_loop(b, c), c)
    assert c.closed_loop_xi[0] > 1
    assert t.controlled[0] and np.all(np.abs(t.poles[0].imag) < 1e-9)
    np.testing.assert_allclose(t.zeta[0], c.closed_loop_xi[0], rtol=1e-8)
    np.testing.assert_allclose(t.wn[0], c.closed_loop_omega[0], rtol=1e-8)


def test_damping_table_shows_an_overdamped_mode_as_its_real_poles(ucla_designs):
    """No oscillation frequency for two real poles (control.damp: zeta = 1 each)."""
    b, _, c = ucla_designs
    cl = modalctl.closed_loop(b, c)
    t = modalctl.modal_damping_table(cl, c)
    assert t.overdamped.tolist() == [True, False, False, False, False]
    assert np.isnan(t.f[0]) and np.isfinite(t.f[1:]).all()
    wn, zeta, _ = ct.damp(cl, doprint=False)
    real = np.sort(wn[np.isclose(zeta, 1.0)])
    np.testing.assert_allclose(np.sort(-t.poles[0].real), real, rtol=1e-9)
    np.testing.assert_allclose(real, [1.336, 96.66], rtol=5e-4)
    r = t.rows()[0]
    assert r["mode"] == 0 and r["overdamped"] and math.isnan(r["f"])
    text = repr(t)
    assert "overdamped: real poles -1.336, -96.66 rad/s" in text
    assert "431" not in text and "1.809" not in text      # no fictitious f, zeta
    assert "overdamped" in t._repr_html_() and "1.809" not in t._repr_html_()
    assert damping_table.format_poles(t.poles[1]).startswith("-0.2859 ± 28.58")


def test_damping_table_shows_model_error_moving_uncontrolled_poles(six_designs):
    """Designed on the nominal model, run on a 10 % stiffer one: poles move."""
    _, _, c, _ = six_designs
    stiff = modalctl.shear_building(examples.SIX_STORY_MASS,
                                    1.1 * examples.SIX_STORY_STIFFNESS, n=6,
                                    damping=modalctl.modal_damping(
                                        examples.SIX_STORY_DAMPING))
    t = modalctl.modal_damping_table(modalctl.closed_loop(stiff, c), c)
    assert t.controlled.tolist() == [True] + [False] * 5
    # every mode is found near its own (nominal) frequency scaled by sqrt(1.1)
    np.testing.assert_allclose(t.wn[1:], np.sqrt(1.1) * t.wn_open[1:], rtol=0.02)


def test_damping_table_rejects_a_loop_of_another_size(six_designs):
    other = modalctl.closed_loop(examples.ucla_math_science())
    with pytest.raises(ValueError, match="2n = 12 expected"):
        modalctl.modal_damping_table(other, six_designs[2])
    with pytest.raises(TypeError, match="ModalController"):
        modalctl.modal_damping_table(six_designs[3]["MIMSC"], "MIMSC")


def test_damping_table_repr_and_html(six_designs):
    t = modalctl.modal_damping_table(six_designs[3]["MIMSC"], six_designs[2])
    assert "yes" in repr(t) and "11.379" in repr(t)
    assert t._repr_html_().startswith("<table>")
    assert len(t.rows()) == 6 and t.rows()[0]["controlled"] is True


@pytest.mark.parametrize("design", ["uncontrolled", "IMSC", "MIMSC"])
def test_damping_table_modal_path_equals_statespace_path(forty_designs, design):
    _, ctrl, ss, mo = forty_designs
    c = ctrl.get(design)
    t_ss = modalctl.modal_damping_table(ss[design], c)
    t_mo = modalctl.modal_damping_table(mo[design], c)
    assert t_mo.mode.tolist() == t_ss.mode.tolist() == list(range(N40))
    assert t_mo.controlled.tolist() == t_ss.controlled.tolist()
    assert int(t_mo.controlled.sum()) == (0 if c is None else 2)
    np.testing.assert_allclose(t_mo.wn, t_ss.wn, rtol=RTOL)
    np.testing.assert_allclose(t_mo.zeta, t_ss.zeta, rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(t_mo.wn_open, t_ss.wn_open, rtol=RTOL)
    if c is not None:
        np.testing.assert_allclose(t_mo.wn[:2], c.closed_loop_omega, rtol=RTOL)


def test_damping_table_of_a_truncated_modal_loop_has_its_modes(forty_designs):
    b, ctrl, ss, _ = forty_designs
    cl = modalctl.closed_loop(b, ctrl["IMSC"], method="modal", n_modes=12)
    t = modalctl.modal_damping_table(cl, ctrl["IMSC"])
    full = modalctl.modal_damping_table(ss["IMSC"], ctrl["IMSC"])
    assert len(t.rows()) == 12
    # the first 12 modes of the triangular loop are exact in the truncation
    np.testing.assert_allclose(t.wn, full.wn[:12], rtol=RTOL)
    np.testing.assert_allclose(t.zeta, full.zeta[:12], rtol=RTOL)
