"""modalctl.analysis.h2: H2 norms, white-noise RMS tables and the Lyapunov check."""

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

import modalctl

# modal closed forms against the dense StateSpace route
RTOL = 1e-8

N40 = 40           # floors of the forty_designs fixture (conftest)


def test_h2_table_rms_is_sqrt_2pi_S0_times_norm(six_designs):
    systems = six_designs[3]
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


def test_h2_norm_equals_the_frequency_integral(six_designs):
    """||G||_2^2 = (1/2 pi) integral |G(i w)|^2 dw, by quadrature."""
    G = six_designs[3]["MIMSC"][["z[5]"], ["ag"]]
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
    t = modalctl.h2_table({"MIMSC": six_designs[3]["MIMSC"]}, ["z[5]"], S0=0.0159)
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


def test_h2_table_rejects_bad_input(six_designs):
    with pytest.raises(ValueError, match="S0 must be > 0"):
        modalctl.h2_table(six_designs[3], S0=-1.0)
    with pytest.raises(ValueError, match="no signal named 'w'"):
        modalctl.h2_table(six_designs[3], ["w"], S0=0.0159)
    t = modalctl.h2_table(six_designs[3], ["z[5]"], S0=0.0159)
    with pytest.raises(KeyError, match="no entry"):
        t.value("LQR", "z[5]")
    with pytest.raises(ValueError, match="kind"):
        t.value("IMSC", "z[5]", kind="peak")
    assert "z[5]" in repr(t) and t._repr_html_().startswith("<table>")


@pytest.mark.parametrize("which", ["six_designs-IMSC", "six_designs-MIMSC", "ucla_designs-IMSC"])
def test_h2_variances_agree_with_lyapunov_and_spillover(six_designs, ucla_designs, which):
    b, c = {"six_designs-IMSC": (six_designs[0], six_designs[1]), "six_designs-MIMSC": (six_designs[0], six_designs[2]),
            "ucla_designs-IMSC": (ucla_designs[0], ucla_designs[1])}[which]
    chk = modalctl.h2_variance_check(b, c, 0.0159)
    assert len(chk.quantities) == 1 + (b.n - 1)
    assert chk.relative_difference.max() < 1e-8, repr(chk)
    assert "roof displacement" in repr(chk)


def test_h2_variance_check_reuses_a_spillover_report(ucla_designs):
    b, c_imsc, c_mimsc = ucla_designs
    rep = modalctl.spillover(b, c_imsc, 0.0159)
    chk = modalctl.h2_variance_check(b, c_imsc, 0.0159, spillover_report=rep)
    assert chk.relative_difference.max() < 1e-8
    with pytest.raises(ValueError, match="spillover_report is for IMSC"):
        modalctl.h2_variance_check(b, c_mimsc, 0.0159, spillover_report=rep)


def test_h2_table_modal_path_equals_statespace_path(forty_designs):
    _, _, ss, mo = forty_designs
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


def test_h2_norm_checked_takes_a_modal_closed_loop(forty_designs):
    _, _, ss, mo = forty_designs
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


def test_h2_table_states_the_unit_of_each_norm(six_designs):
    t = modalctl.h2_table(six_designs[3], ["z[5]", "v[5]", "a[5]", "drift[0]", "u[0]", "u"], S0=0.0159)
    assert t.h2_units == ("s^1.5", "s^0.5", "s^-0.5", "s^1.5", "N s^1.5/m", "N s^1.5/m")
    assert t.rows()[0]["h2_unit"] == "s^1.5"
    assert "N s^1.5/m" in t._repr_html_()
    # a StateSpace with feed-through from ag (e.g. the absolute acceleration
    # of a truncated modal model) has an infinite H2 norm
    assert "feed-through" in modalctl.H2Table.__doc__
    assert math.isinf(modalctl.h2_norm_checked(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.5]])))


def test_modal_h2_summed_over_output_groups_is_the_joint_norm(forty_designs, monkeypatch):
    """Groups of 3 outputs (instead of 256) give the same vector norms."""
    _, _, ss, mo = forty_designs
    whole = modalctl.h2_table(mo, ["drift", "u"], S0=0.0159)
    with modalctl.config.override(modal_output_chunk=3):
        grouped = modalctl.h2_table(mo, ["drift", "u"], S0=0.0159)
    np.testing.assert_allclose(grouped.h2, whole.h2, rtol=1e-10)
    drift = mo["MIMSC"].h2_norm([f"drift[{i}]" for i in range(N40)])
    np.testing.assert_allclose(grouped.value("MIMSC", "drift", "h2"), drift, rtol=1e-10)
