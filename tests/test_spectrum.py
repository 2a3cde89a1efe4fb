"""Response spectra: the exact piecewise-linear recurrence against independent solutions."""

import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import given, settings, strategies as st

import modalctl as mc


def lsim_peak(motion, T, xi):
    """max |u| of the SDOF by scipy.signal.lsim (first-order hold through expm),
    an independent computation of the same piecewise-linear input."""
    w = 2 * np.pi / T
    sdof = sig.StateSpace([[0.0, 1.0], [-w * w, -2 * xi * w]], [[0.0], [-1.0]],
                          [[1.0, 0.0]], [[0.0]])
    _, u, _ = sig.lsim(sdof, motion.acceleration, motion.time, interp=True)
    return np.max(np.abs(u))


@pytest.fixture(scope="module")
def nf():
    return mc.near_fault_substitute(duration=10.0)


@pytest.mark.parametrize("xi", [0.0, 0.02, 0.05, 0.3])
def test_agrees_with_lsim(nf, xi):
    periods = [0.03, 0.1, 0.3, 1.0, 3.0, 10.0]
    rs = mc.response_spectrum(nf, periods, damping=xi)
    ref = np.array([lsim_peak(nf, T, xi) for T in periods])
    np.testing.assert_allclose(rs.sd, ref, rtol=1e-10)
    w = 2 * np.pi / np.asarray(periods)
    np.testing.assert_allclose(rs.sv, w * rs.sd, rtol=1e-15)
    np.testing.assert_allclose(rs.sa, w ** 2 * rs.sd, rtol=1e-15)


def test_agrees_with_lsim_on_a_record(records_dir):
    gm = mc.read_record(records_dir / "RRS228.AT2")
    rs = mc.response_spectrum(gm, [0.2, 1.0])
    np.testing.assert_allclose(rs.sd, [lsim_peak(gm, 0.2, 0.05), lsim_peak(gm, 1.0, 0.05)],
                               rtol=1e-10)


@pytest.mark.parametrize("xi", [0.0, 0.05, 0.7])
def test_step_closed_form(xi):
    # a constant a_g is linear between samples: the recurrence is exact, so the
    # samples of the closed-form step response are reproduced to round-off
    a0, T, dt = 2.0, 0.8, 0.01
    gm = mc.GroundMotion(dt, np.full(401, a0))
    w = 2 * np.pi / T
    wd = w * np.sqrt(1 - xi ** 2)
    t = gm.time
    u = -(a0 / w ** 2) * (1 - np.exp(-xi * w * t) * (np.cos(wd * t)
                                                     + xi / np.sqrt(1 - xi ** 2) * np.sin(wd * t)))
    rs = mc.response_spectrum(gm, T, damping=xi)
    assert rs.sd[0] == pytest.approx(np.max(np.abs(u)), rel=1e-12)
    if xi == 0.0:
        assert rs.sd[0] == pytest.approx(2 * a0 / w ** 2, rel=1e-12)   # peak 2 a0 / w^2


def test_ramp_closed_form():
    # a_g = b t (linear, so exact): undamped u = -(b / w^2) (t - sin(w t) / w)
    b, T, dt = 0.5, 1.3, 0.02
    gm = mc.GroundMotion(dt, b * np.arange(301) * dt)
    w = 2 * np.pi / T
    t = gm.time
    u = -(b / w ** 2) * (t - np.sin(w * t) / w)
    assert mc.response_spectrum(gm, T, damping=0.0).sd[0] == \
        pytest.approx(np.max(np.abs(u)), rel=1e-12)


def test_harmonic_resonance_converges():
    # steady resonance of a lightly damped SDOF: peak -> a / (2 xi w^2); the
    # sampled sine is not piecewise linear, so only to O(dt^2) and transients
    T, xi, a = 0.5, 0.05, 1.0
    w = 2 * np.pi / T
    gm = mc.GroundMotion(0.002, a * np.sin(w * np.arange(30001) * 0.002))
    assert mc.response_spectrum(gm, T, damping=xi).sd[0] == \
        pytest.approx(a / (2 * xi * w ** 2), rel=2e-3)


def test_period_zero_is_the_pga(nf):
    rs = mc.response_spectrum(nf, [0.0, 0.5])
    assert rs.sa[0] == nf.pga and rs.sd[0] == 0.0 and rs.sv[0] == 0.0
    assert rs.sa[1] > 0


def test_short_period_tends_to_pga(nf):
    # a stiff oscillator follows the ground: Sa -> PGA as T -> 0
    rs = mc.response_spectrum(nf, [0.005, 0.002])
    np.testing.assert_allclose(rs.sa, nf.pga, rtol=0.02)


@settings(max_examples=25, deadline=None)
@given(factor=st.floats(0.01, 100.0), T=st.floats(0.05, 5.0), xi=st.floats(0.0, 0.9))
def test_linear_in_the_motion(factor, T, xi):
    gm = mc.GroundMotion(0.02, np.sin(np.arange(200) * 0.37) * np.arange(200) * 0.01)
    one = mc.response_spectrum(gm, T, damping=xi)
    scaled = mc.response_spectrum(gm.scaled(factor), T, damping=xi)
    assert scaled.sa[0] == pytest.approx(factor * one.sa[0], rel=1e-12)


def test_result_is_frozen_and_readable(nf):
    rs = mc.response_spectrum(nf, [0.1, 0.5, 2.0])
    assert rs.damping == 0.05 and rs.periods.tolist() == [0.1, 0.5, 2.0]
    with pytest.raises(ValueError):
        rs.sa[0] = 1.0
    with pytest.raises(AttributeError):
        rs.damping = 0.1
    text = repr(rs)
    assert text.startswith("ResponseSpectrum('substitute for Rinaldi") and "5 % damping" in text
    assert "3 periods 0.1-2 s" in text and "m/s^2" in text


@pytest.mark.parametrize("periods, damping, error, match", [
    ([-0.1, 1.0], 0.05, ValueError, r"periods must be finite and >= 0 s.*periods\[0\] = -0.1"),
    ([np.nan], 0.05, ValueError, r"periods\[0\] = nan"),
    ([], 0.05, ValueError, "non-empty 1-D"),
    ([[1.0]], 0.05, ValueError, "non-empty 1-D"),
    ("x", 0.05, TypeError, "periods must be a number"),
    (1.0, 1.0, ValueError, r"damping must be a ratio in \[0, 1\), got 1"),
    (1.0, -0.1, ValueError, r"damping must be a ratio in \[0, 1\)"),
    (1.0, "5%", TypeError, "damping must be a real number"),
])
def test_bad_input(nf, periods, damping, error, match):
    with pytest.raises(error, match=match):
        mc.response_spectrum(nf, periods, damping=damping)


def test_not_a_ground_motion():
    with pytest.raises(TypeError, match="motion must be a GroundMotion, got ndarray"):
        mc.response_spectrum(np.zeros(10), 1.0)
