"""Frequency-domain comparisons: channel selection, plots, modal damping, H2 norms."""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

import modalctl
from modalctl import examples
from modalctl.analysis import damping_table, units


@pytest.fixture(scope="module")
def six():
    b = examples.six_story()
    c_imsc = modalctl.imsc(b, 1, np.diag([57.2, 1.0]), 2.0)
    c_mimsc = modalctl.mimsc(b, 1, 1e5, 1e5, 0.1)
    systems = {"uncontrolled": modalctl.closed_loop(b),
               "IMSC": modalctl.closed_loop(b, c_imsc),
               "MIMSC": modalctl.closed_loop(b, c_mimsc)}
    return b, c_imsc, c_mimsc, systems


@pytest.fixture(scope="module")
def ucla():
    """UCLA building: unequal masses, so minimum-norm IMSC spills over."""
    b = examples.ucla_math_science(0.01)
    m1 = modalctl.modal_analysis(b).m_star[0]
    c_imsc = modalctl.imsc(b, 1, np.diag([1e5, 1e5]), examples.UCLA_R1_SI * m1)
    c_mimsc = modalctl.mimsc(b, 1, 1e5, 1e5, examples.UCLA_R1_SI)
    return b, c_imsc, c_mimsc


# --- channel selection -------------------------------------------------------

def test_select_channels_by_name_and_prefix(six):
    cl = six[3]["MIMSC"]
    sub = modalctl.select_channels(cl, ["z[5]", "drift"])
    assert list(sub.output_labels) == ["z[5]"] + [f"drift[{i}]" for i in range(6)]
    assert list(sub.input_labels) == ["ag"]
    # the selected rows are those of the full system
    full = cl(2j)
    idx = [list(cl.output_labels).index(s) for s in sub.output_labels]
    np.testing.assert_allclose(sub(2j)[:, 0], full[idx, 0], rtol=1e-12)


def test_select_channels_unknown_name_lists_prefixes(six):
    with pytest.raises(ValueError, match=r"no signal named 'roof'.*'drift'"):
        modalctl.select_channels(six[3]["MIMSC"], ["roof"])
    with pytest.raises(TypeError, match="signal names"):
        modalctl.select_channels(six[3]["MIMSC"], [5])


# --- plots ---------------------------------------------------------------------

def test_bode_comparison_overlays_every_design(six):
    systems = six[3]
    cp = modalctl.bode_comparison(systems)
    assert isinstance(cp, ct.ControlPlot)
    assert cp.axes.shape == (3, 1)
    for k, ax in enumerate(cp.axes[:, 0]):
        lines = ax.get_lines()
        labels = [ln.get_label() for ln in lines]
        assert labels == list(systems), f"axes {k}: legend labels {labels}"
    # the plotted magnitude is |G(i w)| of the roof displacement channel
    ln = cp.axes[0, 0].get_lines()[2]
    w, mag = ln.get_xdata(), ln.get_ydata()
    G = systems["MIMSC"][["z[5]"], ["ag"]]
    np.testing.assert_allclose(mag[::97], np.abs(G(1j * w[::97])).ravel(), rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_bode_comparison_grid_contains_the_resonances(six):
    """The default grid holds every damped natural frequency (1 % peaks)."""
    systems = six[3]
    cp = modalctl.bode_comparison(systems, ["z[5]"], phase=True)
    assert cp.axes.shape == (2, 1)
    w = cp.axes[0, 0].get_lines()[0].get_xdata()
    wd = np.abs(systems["uncontrolled"].poles().imag)
    assert all(np.min(np.abs(w - x)) < 1e-9 * x for x in wd)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_bode_comparison_rejects_bad_input(six):
    with pytest.raises(TypeError, match="control.StateSpace"):
        modalctl.bode_comparison({"x": "not a system"})
    with pytest.raises(ValueError, match="omega must be positive"):
        modalctl.bode_comparison(six[3], omega=[-1.0, 1.0])
    with pytest.raises(ValueError, match="at least one system"):
        modalctl.bode_comparison({})


def test_singular_values_are_the_norm_of_the_drift_vector(six):
    systems = six[3]
    w = np.logspace(0, 2, 50)
    cp = modalctl.singular_values_comparison(systems, "drift", omega=w)
    lines = cp.axes[0, 0].get_lines()
    assert [ln.get_label() for ln in lines] == list(systems)
    G = modalctl.select_channels(systems["IMSC"], "drift")
    expected = [np.linalg.norm(G(1j * x)) for x in w]
    np.testing.assert_allclose(lines[1].get_ydata(), expected, rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


def test_pole_zero_comparison_draws_the_closed_loop_poles(six):
    systems = six[3]
    cp = modalctl.pole_zero_comparison(systems)
    assert cp.axes.shape == (1, 1)
    # python-control's lines: one row per system, [poles, zeros]
    assert cp.lines.shape == (3, 2)
    poles = cp.lines[2, 0][0]   # MIMSC poles
    drawn = np.sort_complex(poles.get_xdata() + 1j * poles.get_ydata())
    np.testing.assert_allclose(drawn, np.sort_complex(systems["MIMSC"].poles()),
                               rtol=1e-9)
    import matplotlib.pyplot as plt
    plt.close(cp.figure)


# --- closed-loop modal damping ---------------------------------------------------

def test_damping_table_marks_the_controlled_mode_and_its_design(six):
    b, c_imsc, c_mimsc, systems = six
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


def test_damping_table_without_controller_is_the_structure(six):
    b = six[0]
    t = modalctl.modal_damping_table(six[3]["uncontrolled"])
    mm = modalctl.modal_analysis(b)
    assert t.mode.tolist() == [0, 1, 2, 3, 4, 5]      # zero-based, as the API
    assert not t.controlled.any()
    np.testing.assert_allclose(t.wn, mm.omega, rtol=1e-10)
    np.testing.assert_allclose(t.zeta, examples.SIX_STORY_DAMPING, rtol=1e-8)


def test_damping_table_matches_an_overdamped_controlled_mode(ucla):
    """UCLA MIMSC overdamps mode 1: two real poles, matched as one mode."""
    b, _, c = ucla
    t = modalctl.modal_damping_table(modalctl.closed_loop(b, c), c)
    assert c.closed_loop_xi[0] > 1
    assert t.controlled[0] and np.all(np.abs(t.poles[0].imag) < 1e-9)
    np.testing.assert_allclose(t.zeta[0], c.closed_loop_xi[0], rtol=1e-8)
    np.testing.assert_allclose(t.wn[0], c.closed_loop_omega[0], rtol=1e-8)


def test_damping_table_shows_an_overdamped_mode_as_its_real_poles(ucla):
    """No oscillation frequency for two real poles (control.damp: zeta = 1 each)."""
    b, _, c = ucla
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


def test_damping_table_shows_model_error_moving_uncontrolled_poles(six):
    """Designed on the nominal model, run on a 10 % stiffer one: poles move."""
    _, _, c, _ = six
    stiff = modalctl.shear_building(examples.SIX_STORY_MASS,
                                    1.1 * examples.SIX_STORY_STIFFNESS, n=6,
                                    damping=modalctl.modal_damping(
                                        examples.SIX_STORY_DAMPING))
    t = modalctl.modal_damping_table(modalctl.closed_loop(stiff, c), c)
    assert t.controlled.tolist() == [True] + [False] * 5
    # every mode is found near its own (nominal) frequency scaled by sqrt(1.1)
    np.testing.assert_allclose(t.wn[1:], np.sqrt(1.1) * t.wn_open[1:], rtol=0.02)


def test_damping_table_rejects_a_loop_of_another_size(six):
    other = modalctl.closed_loop(examples.ucla_math_science())
    with pytest.raises(ValueError, match="2n = 12 expected"):
        modalctl.modal_damping_table(other, six[2])
    with pytest.raises(TypeError, match="ModalController"):
        modalctl.modal_damping_table(six[3]["MIMSC"], "MIMSC")


def test_damping_table_repr_and_html(six):
    t = modalctl.modal_damping_table(six[3]["MIMSC"], six[2])
    assert "yes" in repr(t) and "11.379" in repr(t)
    assert t._repr_html_().startswith("<table>")
    assert len(t.rows()) == 6 and t.rows()[0]["controlled"] is True


# --- H2 norms ----------------------------------------------------------------------

def test_h2_table_rms_is_sqrt_2pi_S0_times_norm(six):
    systems = six[3]
    t = modalctl.h2_table(systems, S0=0.0159)
    assert t.designs == ("uncontrolled", "IMSC", "MIMSC")
    assert t.channels == ("z[5]", "a[5]", "drift[0]") + tuple(
        f"u[{j}]" for j in range(6)) + ("u",)
    np.testing.assert_allclose(t.rms, np.sqrt(2 * np.pi * 0.0159) * t.h2)
    # no control force without a controller
    j = t.channels.index("u")
    assert t.h2[0, j] == 0.0
    # the vector channel is the root sum of squares of its members
    members = [t.channels.index(f"u[{k}]") for k in range(6)]
    np.testing.assert_allclose(t.h2[1:, j], np.sqrt(np.sum(t.h2[1:, members] ** 2,
                                                           axis=1)), rtol=1e-9)
    assert t.units[0] == "m" and t.units[1] == "m/s^2" and t.units[j] == "N"


def test_h2_norm_equals_the_frequency_integral(six):
    """||G||_2^2 = (1/2 pi) integral |G(i w)|^2 dw, by quadrature."""
    G = six[3]["MIMSC"][["z[5]"], ["ag"]]
    peaks = sorted(np.abs(G.poles().imag))
    edges = [0.0] + peaks + [10 * peaks[-1]]

    def f(w):
        return abs(complex(G(1j * w))) ** 2
    total = sum(quad(f, a, b, limit=200, epsrel=1e-10)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    total += quad(f, edges[-1], np.inf, limit=200)[0]
    h2 = modalctl.h2_norm_checked(G)
    np.testing.assert_allclose(h2 ** 2, 2 * total / (2 * np.pi), rtol=1e-6)
    # the RMS of the roof under the paper's S0 (2.87 cm: roof of Example 2)
    t = modalctl.h2_table({"MIMSC": six[3]["MIMSC"]}, ["z[5]"], S0=0.0159)
    assert abs(100 * t.value("MIMSC", "z[5]") - 2.868) < 0.01


def test_h2_norm_checked_recovers_from_a_spurious_inf(monkeypatch):
    """python-control's scipy route returns inf for many stable loops of about
    100 states (whether it does for this one depends on round-off), so the
    spurious inf is injected here to make the test deterministic."""
    b = modalctl.shear_building(3e5, 3e8, n=45, damping=modalctl.modal_damping(0.02))
    cl = modalctl.closed_loop(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1), method="direct")
    G = cl[["z[44]"], ["ag"]]
    reference = float(ct.norm(G, 2, method="slycot")) if ct.slycot_check() else None
    monkeypatch.setattr(ct, "norm", lambda sys, p=2, **kw: math.inf)
    value = modalctl.h2_norm_checked(G)
    P = sla.solve_continuous_lyapunov(G.A, -G.B @ G.B.T)
    np.testing.assert_allclose(value, np.sqrt((G.C @ P @ G.C.T)[0, 0]), rtol=1e-10)
    if reference is not None:
        np.testing.assert_allclose(value, reference, rtol=1e-8)


def test_h2_norm_checked_is_inf_for_unstable_or_feedthrough_systems():
    assert math.isinf(modalctl.h2_norm_checked(ct.ss([[1.0]], [[1.0]], [[1.0]], 0)))
    assert math.isinf(modalctl.h2_norm_checked(ct.ss([[-1.0]], [[1.0]], [[1.0]], 1.0)))
    assert modalctl.h2_norm_checked(ct.ss([[-1.0]], [[1.0]], [[0.0]], 0)) == 0.0


def test_h2_table_rejects_bad_input(six):
    with pytest.raises(ValueError, match="S0 must be > 0"):
        modalctl.h2_table(six[3], S0=-1.0)
    with pytest.raises(ValueError, match="no signal named 'w'"):
        modalctl.h2_table(six[3], ["w"], S0=0.0159)
    t = modalctl.h2_table(six[3], ["z[5]"], S0=0.0159)
    with pytest.raises(KeyError, match="no entry"):
        t.value("LQR", "z[5]")
    with pytest.raises(ValueError, match="kind"):
        t.value("IMSC", "z[5]", kind="peak")
    assert "z[5]" in repr(t) and t._repr_html_().startswith("<table>")


@pytest.mark.parametrize("which", ["six-IMSC", "six-MIMSC", "ucla-IMSC"])
def test_h2_variances_agree_with_lyapunov_and_spillover(six, ucla, which):
    b, c = {"six-IMSC": (six[0], six[1]), "six-MIMSC": (six[0], six[2]),
            "ucla-IMSC": (ucla[0], ucla[1])}[which]
    chk = modalctl.h2_variance_check(b, c, 0.0159)
    assert len(chk.quantities) == 1 + (b.n - 1)
    assert chk.relative_difference.max() < 1e-8, repr(chk)
    assert "roof displacement" in repr(chk)


def test_h2_variance_check_reuses_a_spillover_report(ucla):
    b, c_imsc, c_mimsc = ucla
    rep = modalctl.spillover(b, c_imsc, 0.0159)
    chk = modalctl.h2_variance_check(b, c_imsc, 0.0159, spillover_report=rep)
    assert chk.relative_difference.max() < 1e-8
    with pytest.raises(ValueError, match="spillover_report is for IMSC"):
        modalctl.h2_variance_check(b, c_mimsc, 0.0159, spillover_report=rep)


# --- ModalClosedLoop (the structured large-model path) ---------------------------

N40 = 40
_RNG = np.random.default_rng(20030421)
MASSES40 = 3.456e5 * (1 + 0.4 * _RNG.random(N40))     # non-uniform: IMSC spills over
STIFF40 = 3.405e8 * (1 + 0.3 * _RNG.random(N40))
RTOL = 1e-8


@pytest.fixture(scope="module")
def forty():
    """40-DOF non-uniform building, 5 actuators: IMSC (2 modes, R = 2), MIMSC."""
    import warnings
    b = modalctl.shear_building(MASSES40, STIFF40, damping=modalctl.modal_damping(0.02),
                                actuators=[0, 9, 19, 29, 39])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", modalctl.SpilloverWarning)
        ctrl = {"IMSC": modalctl.imsc(b, 2, (57.2, 1.0), 2.0),
                "MIMSC": modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)}
    ss = {"uncontrolled": modalctl.closed_loop(b, method="direct")}
    ss.update({k: modalctl.closed_loop(b, c, method="direct") for k, c in ctrl.items()})
    mo = {"uncontrolled": modalctl.closed_loop(b, method="modal")}
    mo.update({k: modalctl.closed_loop(b, c, method="modal") for k, c in ctrl.items()})
    assert all(isinstance(s, ct.StateSpace) for s in ss.values())
    assert all(isinstance(s, modalctl.ModalClosedLoop) for s in mo.values())
    return b, ctrl, ss, mo


def _close(figure):
    import matplotlib.pyplot as plt
    plt.close(figure)


def test_forty_story_imsc_spills_over(forty):
    """The comparison below is of a loop with spillover, not a decoupled one."""
    _, ctrl, _, mo = forty
    assert mo["IMSC"].coupling == "triangular"
    assert ctrl["IMSC"].spillover_index > 1e-3, ctrl["IMSC"].spillover_index


def test_h2_table_modal_path_equals_statespace_path(forty):
    _, _, ss, mo = forty
    t_ss, t_mo = modalctl.h2_table(ss, S0=0.0159), modalctl.h2_table(mo, S0=0.0159)
    assert t_mo.designs == t_ss.designs
    assert t_mo.channels == t_ss.channels == ("z[39]", "a[39]", "drift[0]") + tuple(
        f"u[{j}]" for j in range(5)) + ("u",)
    assert t_mo.units == t_ss.units
    np.testing.assert_allclose(t_mo.h2, t_ss.h2, rtol=RTOL)
    np.testing.assert_allclose(t_mo.rms, t_ss.rms, rtol=RTOL)
    assert t_mo.h2[0, -1] == 0.0          # no force without a controller
    # both kinds in one call, and a prefix of many channels as one vector
    mixed = {"uncontrolled": ss["uncontrolled"], "IMSC": mo["IMSC"],
             "MIMSC": ss["MIMSC"]}
    t_mix = modalctl.h2_table(mixed, ["z[39]", "drift", "u"], S0=0.0159)
    t_ref = modalctl.h2_table(ss, ["z[39]", "drift", "u"], S0=0.0159)
    np.testing.assert_allclose(t_mix.h2, t_ref.h2, rtol=RTOL)


def test_modal_h2_summed_over_output_groups_is_the_joint_norm(forty, monkeypatch):
    """Groups of 3 outputs (instead of 256) give the same vector norms."""
    _, _, ss, mo = forty
    whole = modalctl.h2_table(mo, ["drift", "u"], S0=0.0159)
    with modalctl.config.override(modal_output_chunk=3):
        grouped = modalctl.h2_table(mo, ["drift", "u"], S0=0.0159)
    np.testing.assert_allclose(grouped.h2, whole.h2, rtol=1e-10)
    drift = mo["MIMSC"].h2_norm([f"drift[{i}]" for i in range(N40)])
    np.testing.assert_allclose(grouped.value("MIMSC", "drift", "h2"), drift, rtol=1e-10)


def test_h2_norm_checked_takes_a_modal_closed_loop(forty):
    _, _, ss, mo = forty
    sub_mo = modalctl.select_channels(mo["IMSC"], ["z[39]", "u[4]"])
    sub_ss = modalctl.select_channels(ss["IMSC"], ["z[39]", "u[4]"])
    np.testing.assert_allclose(modalctl.h2_norm_checked(sub_mo),
                               modalctl.h2_norm_checked(sub_ss), rtol=RTOL)
    # an undamped structure has no H2 norm: inf, as for a StateSpace
    free = modalctl.closed_loop(modalctl.shear_building(1.0, 1.0, n=3), method="modal")
    assert math.isinf(modalctl.h2_norm_checked(free))
    # the stability policy: a table of stationary quantities refuses it
    with pytest.raises(ValueError, match=r"'undamped' is not asymptotically "
                       r"stable \(pole at .* rad/s\)"):
        modalctl.h2_table({"undamped": free}, ["z[2]"], S0=0.0159)


def test_select_channels_of_a_modal_closed_loop(forty):
    _, _, _, mo = forty
    sub = modalctl.select_channels(mo["MIMSC"], ["z[39]", "drift"])
    assert isinstance(sub, modalctl.ModalClosedLoop)
    assert sub.output_labels == ["z[39]"] + [f"drift[{i}]" for i in range(N40)]
    assert mo["MIMSC"].outputs != sub.outputs     # the original is unchanged
    w = np.array([1.0, 3.0])
    np.testing.assert_allclose(
        sub.frequency_response(w).frdata,
        mo["MIMSC"].frequency_response(w, sub.outputs).frdata, rtol=1e-12)
    with pytest.raises(ValueError, match="unknown output 'roof'"):
        modalctl.select_channels(mo["MIMSC"], ["roof"])
    with pytest.raises(ValueError, match="no signal named 'u'"):
        modalctl.select_channels(mo["MIMSC"], ["z[0]"], inputs="u")


@pytest.mark.parametrize("design", ["uncontrolled", "IMSC", "MIMSC"])
def test_damping_table_modal_path_equals_statespace_path(forty, design):
    _, ctrl, ss, mo = forty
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


def test_damping_table_of_a_truncated_modal_loop_has_its_modes(forty):
    b, ctrl, ss, _ = forty
    cl = modalctl.closed_loop(b, ctrl["IMSC"], method="modal", n_modes=12)
    t = modalctl.modal_damping_table(cl, ctrl["IMSC"])
    full = modalctl.modal_damping_table(ss["IMSC"], ctrl["IMSC"])
    assert len(t.rows()) == 12
    # the first 12 modes of the triangular loop are exact in the truncation
    np.testing.assert_allclose(t.wn, full.wn[:12], rtol=RTOL)
    np.testing.assert_allclose(t.zeta, full.zeta[:12], rtol=RTOL)


def test_bode_modal_path_draws_the_same_lines(forty):
    _, _, ss, mo = forty
    w = np.logspace(0, 2, 150)
    cp_ss = modalctl.bode_comparison(ss, omega=w, phase=True)
    cp_mo = modalctl.bode_comparison(mo, omega=w, phase=True)
    assert cp_mo.axes.shape == cp_ss.axes.shape == (6, 1)
    for ax_ss, ax_mo in zip(cp_ss.axes.ravel(), cp_mo.axes.ravel()):
        l_ss, l_mo = ax_ss.get_lines(), ax_mo.get_lines()
        assert len(l_mo) == len(l_ss) == 3
        assert [x.get_label() for x in l_mo] == [x.get_label() for x in l_ss]
    for k in (0, 2, 4):     # magnitude rows: |G| of z[39], a[39], drift[0]
        for a, b in zip(cp_ss.axes[k, 0].get_lines(), cp_mo.axes[k, 0].get_lines()):
            np.testing.assert_allclose(b.get_ydata(), a.get_ydata(), rtol=RTOL)
    _close(cp_ss.figure)
    _close(cp_mo.figure)
    # default grid and defaults, both kinds in one call
    mixed = {"uncontrolled": ss["uncontrolled"], "MIMSC": mo["MIMSC"]}
    cp = modalctl.bode_comparison(mixed)
    assert cp.axes.shape == (3, 1)
    assert [ln.get_label() for ln in cp.axes[0, 0].get_lines()] == list(mixed)
    _close(cp.figure)


def test_singular_values_modal_path_equals_statespace_path(forty, monkeypatch):
    _, _, ss, mo = forty
    w = np.logspace(0, 2, 60)
    mixed = {"uncontrolled": mo["uncontrolled"], "IMSC": ss["IMSC"],
             "MIMSC": mo["MIMSC"]}
    with modalctl.config.override(modal_output_chunk=7):   # several output groups
        cp_mix = modalctl.singular_values_comparison(mixed, "drift", omega=w)
    cp_ss = modalctl.singular_values_comparison(ss, "drift", omega=w)
    l_mix, l_ss = cp_mix.axes[0, 0].get_lines(), cp_ss.axes[0, 0].get_lines()
    assert [x.get_label() for x in l_mix] == list(mixed)
    for a, b in zip(l_ss, l_mix):
        np.testing.assert_allclose(b.get_ydata(), a.get_ydata(), rtol=RTOL)
    _close(cp_mix.figure)
    _close(cp_ss.figure)


def test_pole_zero_of_a_modal_loop_has_poles_only(forty):
    _, _, ss, mo = forty
    mixed = {"uncontrolled": ss["uncontrolled"], "IMSC": mo["IMSC"],
             "MIMSC": ss["MIMSC"]}
    cp = modalctl.pole_zero_comparison(mixed)
    assert cp.lines.shape == (3, 2)
    assert cp.lines[1, 1] == [] and len(cp.lines[0, 1]) == 1     # no zeros drawn
    pts = cp.lines[1, 0][0]
    drawn = np.sort_complex(pts.get_xdata() + 1j * pts.get_ydata())
    np.testing.assert_allclose(drawn, np.sort_complex(ss["IMSC"].poles()), rtol=RTOL)
    title = cp.figure._suptitle.get_text()
    assert "poles only: IMSC" in title and "z[39]" in title
    _close(cp.figure)
    with pytest.raises(ValueError, match="got the prefix 'drift'"):
        modalctl.pole_zero_comparison(mo, output="drift")


def test_frequency_helpers_on_a_sparse_5000_dof_model():
    """method="modal" on 5000 DOFs: no StateSpace, exact static limit."""
    n, m, k = 5000, 3.456e5, 3.405e8
    b = modalctl.shear_building(m, k, n=n, damping=modalctl.modal_damping(0.02))
    assert b.m == n                                    # one actuator per floor
    c = modalctl.mimsc(b, 2, 1e5, 1e5, 0.1)
    loops = {"uncontrolled": modalctl.closed_loop(b, method="modal", n_modes=60),
             "MIMSC": modalctl.closed_loop(b, c, method="modal", n_modes=60)}
    assert loops["MIMSC"].truncated and loops["MIMSC"].static_correction
    w = np.logspace(-7, -1, 200)
    cp = modalctl.bode_comparison(loops, outputs=[f"z[{n - 1}]", "drift[0]"], omega=w)
    assert cp.axes.shape == (2, 1)
    assert all(len(ax.get_lines()) == 2 for ax in cp.axes[:, 0])
    # Far below the first mode (3.1e-4 rad/s) the uncontrolled response is
    # the static one, z = K^-1 M r a_g: roof m n (n + 1) / (2 k), first drift
    # m n / k (per m/s^2). The 4940 truncated modes carry 0.3 % of the first
    # drift there: it is right only with their static correction.
    mag_roof = cp.axes[0, 0].get_lines()[0].get_ydata()[0]
    mag_drift = cp.axes[1, 0].get_lines()[0].get_ydata()[0]
    np.testing.assert_allclose(mag_roof, m * n * (n + 1) / (2 * k), rtol=1e-5)
    np.testing.assert_allclose(mag_drift, m * n / k, rtol=1e-5)
    _close(cp.figure)
    t = modalctl.h2_table(loops, [f"z[{n - 1}]", "u"], S0=0.0159)
    assert t.h2[0, 1] == 0.0 and t.h2[1, 1] > 0
    assert t.value("MIMSC", f"z[{n - 1}]") < t.value("uncontrolled", f"z[{n - 1}]")
    assert modalctl.h2_table(loops, S0=0.0159).channels == (f"z[{n - 1}]", f"a[{n - 1}]",
                                                 "drift[0]", "u")
    d = modalctl.modal_damping_table(loops["MIMSC"], c)
    assert len(d.rows()) == 60 and d.controlled.tolist()[:3] == [True, True, False]
    np.testing.assert_allclose(d.zeta[:2], c.closed_loop_xi, rtol=RTOL)


# --- units, and figures the caller owns -------------------------------------------

def test_h2_units_follow_from_the_signal_and_ag():
    # |G| in output unit per m/s^2; ||G||_2 in that times s^-1/2
    assert [units.gain_unit(s) for s in ("z[0]", "drift[2]", "v[1]", "a[5]", "u[0]")] \
        == ["s^2", "s^2", "s", "1", "N s^2/m"]
    assert [units.h2_unit(s) for s in ("z[0]", "drift[2]", "v[1]", "a[5]", "u[0]", "u")] \
        == ["s^1.5", "s^1.5", "s^0.5", "s^-0.5", "N s^1.5/m", "N s^1.5/m"]


def test_h2_table_states_the_unit_of_each_norm(six):
    t = modalctl.h2_table(six[3], ["z[5]", "v[5]", "a[5]", "drift[0]", "u[0]", "u"], S0=0.0159)
    assert t.h2_units == ("s^1.5", "s^0.5", "s^-0.5", "s^1.5", "N s^1.5/m", "N s^1.5/m")
    assert t.rows()[0]["h2_unit"] == "s^1.5"
    assert "N s^1.5/m" in t._repr_html_()
    # a StateSpace with feed-through from ag (e.g. the absolute acceleration
    # of a truncated modal model) has an infinite H2 norm
    assert "feed-through" in modalctl.H2Table.__doc__
    assert math.isinf(modalctl.h2_norm_checked(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.5]])))


def test_frequency_plots_label_units_and_draw_on_a_given_figure(six):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    systems = six[3]
    plt.close("all")
    fig = Figure()
    cp = modalctl.bode_comparison(systems, ["z[5]", "a[5]", "u[0]"],
                                  ax=fig.subplots(3, 1, squeeze=False), title="T")
    assert cp.figure is fig and fig._suptitle.get_text() == "T"
    assert [a.get_ylabel() for a in cp.axes[:, 0]] == [
        "|z[5]/ag| (s^2)", "|a[5]/ag| (1)", "|u[0]/ag| (N s^2/m)"]
    assert cp.axes[-1, 0].get_xlabel() == "frequency (rad/s)"
    fig = Figure()
    cp = modalctl.pole_zero_comparison(systems, ax=fig.add_subplot())
    assert cp.figure is fig and "rad/s" in cp.axes[0, 0].get_xlabel()
    fig = Figure()
    cp = modalctl.singular_values_comparison(systems, ax=fig.add_subplot())
    assert cp.figure is fig and cp.axes[0, 0].get_ylabel() == "sigma(drift/ag) (s^2)"
    assert plt.get_fignums() == [], "a given figure needs no pyplot figure"
    with pytest.raises(ValueError, match="ax must provide 3 Axes"):
        modalctl.bode_comparison(systems, ["z[5]", "a[5]", "u[0]"],
                                 ax=Figure().subplots(2, 1))
    # without ax: a new pyplot figure, labelled the same way
    cp = modalctl.bode_comparison(systems, ["z[5]"], phase=True, Hz=True)
    assert cp.axes[0, 0].get_ylabel() == "|z[5]/ag| (s^2)"
    assert cp.axes[-1, 0].get_xlabel() == "frequency (Hz)"
    plt.close("all")


def test_singular_values_take_labels_that_are_not_system_names():
    """A label with '.' (not allowed in a python-control name), dense route."""
    from matplotlib.figure import Figure
    ax = Figure().subplots()
    cl = modalctl.closed_loop(examples.six_story(), method="direct")
    cp = modalctl.singular_values_comparison({"IMSC (Ex. 1)": cl}, ax=ax)
    assert [x.get_label() for x in cp.axes[0, 0].get_lines()] == ["IMSC (Ex. 1)"]
