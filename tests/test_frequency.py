"""Frequency-domain comparisons: channel selection, plots, modal damping, H2 norms."""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

import modalctl
from modalctl import examples, frequency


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
    assert t.mode.tolist() == [1, 2, 3, 4, 5, 6]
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
    t = modalctl.h2_table({"MIMSC": six[3]["MIMSC"]}, ["z[5]"])
    assert abs(100 * t.value("MIMSC", "z[5]") - 2.868) < 0.01


def test_h2_norm_checked_recovers_from_a_spurious_inf(monkeypatch):
    """python-control's scipy route returns inf for this stable 90-state loop."""
    b = modalctl.shear_building(3e5, 3e8, n=45, damping=modalctl.modal_damping(0.02))
    cl = modalctl.closed_loop(b, modalctl.mimsc(b, 2, 1e5, 1e5, 0.1), method="direct")
    G = cl[["z[44]"], ["ag"]]
    reference = float(ct.norm(G, 2, method="slycot")) if ct.slycot_check() else None
    original = ct.norm
    monkeypatch.setattr(frequency, "_shared_h2_norm", lambda: None)
    monkeypatch.setattr(frequency.ct, "norm",
                        lambda sys, p=2, **kw: original(sys, p, method="scipy", **kw))
    assert math.isinf(original(G, 2, method="scipy", print_warning=False))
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
        modalctl.h2_table(six[3], ["w"])
    t = modalctl.h2_table(six[3], ["z[5]"])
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
