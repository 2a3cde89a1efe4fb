"""Tests of modalctl.ground_motion: the record class and the generators."""

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from modalctl import (GroundMotion, ModalctlWarning, band_limited_white_noise, kanai_tajimi,
                      kanai_tajimi_psd, near_fault_substitute)
# internal: g and the Jennings envelope are module-level helpers the facade does not export
from modalctl.excitation.ground_motion import G, jennings_envelope


def sine_record(freq=1.0, dt=0.01, duration=10.0, name="sine"):
    t = np.arange(round(duration / dt) + 1) * dt
    return GroundMotion(dt, np.sin(2 * np.pi * freq * t), name=name,
                        source="test")


def two_sided_welch(records, nperseg):
    """Seed-averaged Welch PSD, two-sided per rad/s: S(omega) = P(f) / 4 pi."""
    psds = []
    for gm in records:
        f, p = welch(gm.acceleration, fs=1.0 / gm.dt, nperseg=nperseg)
        psds.append(p)
    return f, np.mean(psds, axis=0) / (4 * np.pi)


# ---------------------------------------------------------------------------
# GroundMotion

class TestGroundMotion:
    def test_properties(self):
        acc = np.array([0.0, 1.0, -3.0, 2.0])
        gm = GroundMotion(0.02, acc, name="x", source="here")
        assert gm.n_samples == 4
        assert gm.duration == pytest.approx(0.06)
        np.testing.assert_allclose(gm.time, [0.0, 0.02, 0.04, 0.06])
        assert gm.pga == 3.0
        assert gm.pga_g == pytest.approx(3.0 / 9.80665)
        t, a = gm.to_array()
        np.testing.assert_array_equal(a, acc)
        a[0] = 5.0  # a writable copy
        assert gm.acceleration[0] == 0.0

    def test_read_only_private_copy(self):
        acc = np.array([0.0, 1.0, 2.0])
        gm = GroundMotion(0.01, acc)
        acc[0] = 99.0
        assert gm.acceleration[0] == 0.0
        with pytest.raises(ValueError):
            gm.acceleration[0] = 1.0
        with pytest.raises(AttributeError):
            gm.dt = 0.02

    def test_repr(self):
        acc = np.zeros(1991)
        acc[274] = 0.825 * G
        gm = GroundMotion(0.01, acc, name="RRS228")
        assert repr(gm) == ("GroundMotion(name='RRS228', dt=0.01 s, n=1991, "
                            "duration=19.90 s, PGA=8.09 m/s^2 (0.825 g))")

    def test_equality(self):
        a = GroundMotion(0.01, [1.0, 2.0], name="a")
        assert a == GroundMotion(0.01, [1.0, 2.0], name="a")
        assert a != GroundMotion(0.01, [1.0, 2.5], name="a")
        assert a != GroundMotion(0.02, [1.0, 2.0], name="a")

    @pytest.mark.parametrize("dt, exc, match", [
        (0.0, ValueError, "dt must be positive"),
        (-0.01, ValueError, "dt must be positive"),
        (math.nan, ValueError, "dt must be finite"),
        (math.inf, ValueError, "dt must be finite"),
        ("0.01", TypeError, "dt must be a real number"),
        (True, TypeError, "dt must be a real number"),
    ])
    def test_bad_dt(self, dt, exc, match):
        with pytest.raises(exc, match=match):
            GroundMotion(dt, [0.0, 1.0])

    @pytest.mark.parametrize("acc, exc, match", [
        (np.zeros((3, 2)), ValueError, "1-D"),
        ([1.0], ValueError, "at least 2 samples"),
        ([], ValueError, "at least 2 samples"),
        ([0.0, math.nan, 1.0], ValueError, "sample 1 is nan"),
        ([0.0, 1.0, -math.inf], ValueError, "sample 2 is -inf"),
        (np.array([1j, 2j]), TypeError, "real"),
        (["a", "b"], TypeError, "real numbers"),
    ])
    def test_bad_acceleration(self, acc, exc, match):
        with pytest.raises(exc, match=match):
            GroundMotion(0.01, acc)

    def test_bad_name_source(self):
        with pytest.raises(TypeError, match="name"):
            GroundMotion(0.01, [0.0, 1.0], name=1)
        with pytest.raises(TypeError, match="source"):
            GroundMotion(0.01, [0.0, 1.0], source=None)

    def test_scaled(self):
        gm = sine_record()
        half = gm.scaled(-0.5)
        np.testing.assert_allclose(half.acceleration, -0.5 * gm.acceleration)
        assert "scaled by -0.5" in half.source
        with pytest.raises(ValueError, match="factor must be finite"):
            gm.scaled(math.nan)

    def test_scaled_to_pga(self):
        gm = sine_record()
        assert gm.scaled_to_pga(2.5).pga == pytest.approx(2.5, rel=1e-14)
        scaled = gm.scaled_to_pga(0.58, units="g")
        assert scaled.pga_g == pytest.approx(0.58, rel=1e-14)
        assert "0.58 g" in scaled.name and "0.58 g" in scaled.source
        with pytest.raises(ValueError, match="units must be"):
            gm.scaled_to_pga(1.0, units="cm/s2")
        with pytest.raises(ValueError, match="pga must be positive"):
            gm.scaled_to_pga(0.0)
        with pytest.raises(ValueError, match="all-zero"):
            GroundMotion(0.01, np.zeros(5)).scaled_to_pga(1.0)

    def test_truncated(self):
        gm = sine_record(duration=20.0)
        cut = gm.truncated(15.0)
        assert cut.n_samples == 1501
        assert cut.duration == pytest.approx(15.0)
        np.testing.assert_array_equal(cut.acceleration,
                                      gm.acceleration[:1501])
        window = gm.truncated(2.0, start=5.0)
        assert window.n_samples == 201
        np.testing.assert_array_equal(window.acceleration,
                                      gm.acceleration[500:701])
        assert gm.truncated(start=19.0).n_samples == 101
        assert gm.truncated(20.0).n_samples == gm.n_samples
        assert "truncated to 5-7 s" in window.source

    @pytest.mark.parametrize("kwargs, match", [
        (dict(duration=20.5), "past the end"),
        (dict(duration=5.0, start=16.0), "past the end"),
        (dict(start=21.0), "after the end"),
        (dict(start=-1.0), "start must be non-negative"),
        (dict(duration=0.0), "duration must be positive"),
        (dict(duration=0.001), "fewer than 2 samples"),
    ])
    def test_truncated_errors(self, kwargs, match):
        with pytest.raises(ValueError, match=match):
            sine_record(duration=20.0).truncated(**kwargs)

    @pytest.mark.parametrize("dt_new", [0.005, 0.02, 0.0125, 0.01 / 3])
    def test_resampled_preserves_sine(self, dt_new):
        gm = sine_record(freq=1.0, dt=0.01, duration=10.0)
        res = gm.resampled(dt_new)
        assert res.dt == dt_new
        assert res.duration <= gm.duration + 1e-9
        assert res.duration > gm.duration - dt_new
        assert "polyphase" in res.source
        t = res.time
        inner = (t > 1.0) & (t < 9.0)  # the FIR filter sees zeros past ends
        np.testing.assert_allclose(res.acceleration[inner],
                                   np.sin(2 * np.pi * t[inner]), atol=2e-3)

    def test_resampled_linear_fallback(self):
        gm = sine_record(freq=1.0, dt=0.01, duration=10.0)
        res = gm.resampled(0.01 / math.pi)  # ratio pi: not a simple fraction
        assert "linear interpolation" in res.source
        np.testing.assert_allclose(res.acceleration,
                                   np.sin(2 * np.pi * res.time), atol=1e-3)
        with pytest.warns(ModalctlWarning, match="anti-alias"):
            gm.resampled(0.01 * math.pi)

    def test_resampled_removes_content_above_new_nyquist(self):
        # 40 Hz aliases to 10 Hz at dt = 0.02 s unless it is filtered out
        t = np.arange(2001) * 0.005
        gm = GroundMotion(0.005, np.sin(2 * np.pi * 40 * t))
        res = gm.resampled(0.02)
        assert np.max(np.abs(res.acceleration[50:-50])) < 0.01

    def test_resampled_errors(self):
        with pytest.raises(ValueError, match="dt must be positive"):
            sine_record().resampled(-0.01)
        with pytest.raises(ValueError, match="fewer than 2 samples"):
            sine_record(duration=1.0).resampled(5.0)


# ---------------------------------------------------------------------------
# band-limited white noise

class TestBandLimitedWhiteNoise:
    def test_reproducible(self):
        a = band_limited_white_noise(0.01, 10.0, 10.0, 0.01, seed=7)
        b = band_limited_white_noise(0.01, 10.0, 10.0, 0.01, seed=7)
        c = band_limited_white_noise(0.01, 10.0, 10.0, 0.01, seed=8)
        np.testing.assert_array_equal(a.acceleration, b.acceleration)
        assert not np.allclose(a.acceleration, c.acceleration)
        assert a.n_samples == 1001 and a.dt == 0.01

    def test_name_and_source(self):
        gm = band_limited_white_noise(0.0159, 10.0, 5.0, 0.01, seed=1)
        assert gm.name == ("band-limited white noise S0=0.0159 m^2/s^3, "
                           "0-10 Hz, seed=1")
        assert gm.source.startswith("synthetic:")
        assert "N=1024" in gm.source

    def test_matches_spectral_representation_formula(self):
        # Shinozuka Eq. 30 evaluated directly, with the documented draw order
        S0, f_min, f_max, n_freq, seed = 0.02, 1.0, 8.0, 64, 3
        gm = band_limited_white_noise(S0, f_max, 4.0, 0.01, f_min=f_min,
                                      n_frequencies=n_freq, seed=seed,
                                      taper=None)
        rng = np.random.default_rng(seed)
        d_omega = 2 * np.pi * (f_max - f_min) / n_freq
        omega = 2 * np.pi * f_min + (np.arange(n_freq) + 0.5) * d_omega
        phi = rng.uniform(0.0, 2 * np.pi, n_freq)
        a = np.sqrt(4 * S0 * d_omega) * rng.standard_normal(n_freq)
        expected = np.cos(np.outer(gm.time, omega) + phi) @ a
        np.testing.assert_allclose(gm.acceleration, expected, atol=1e-12)

    def test_psd_and_variance(self):
        S0, f_max = 0.01, 10.0
        records = [band_limited_white_noise(S0, f_max, 100.0, 0.01, seed=s)
                   for s in range(20)]
        f, psd = two_sided_welch(records, nperseg=256)
        band = (f > 1.0) & (f < 9.0)
        np.testing.assert_allclose(psd[band], S0, rtol=0.10)
        assert np.all(psd[f > 11.0] < 1e-3 * S0)
        variance = np.mean([gm.acceleration.var() for gm in records])
        assert variance == pytest.approx(2 * S0 * 2 * np.pi * f_max, rel=0.03)

    def test_band_with_f_min(self):
        S0 = 0.01
        records = [band_limited_white_noise(S0, 10.0, 50.0, 0.01, f_min=4.0,
                                            seed=s) for s in range(10)]
        f, psd = two_sided_welch(records, nperseg=256)
        assert np.all(psd[(f > 0.5) & (f < 3.0)] < 1e-2 * S0)
        np.testing.assert_allclose(psd[(f > 5.0) & (f < 9.0)], S0, rtol=0.2)
        variance = np.mean([gm.acceleration.var() for gm in records])
        assert variance == pytest.approx(2 * S0 * 2 * np.pi * 6.0, rel=0.05)

    def test_default_n_frequencies_long_record(self):
        gm = band_limited_white_noise(0.01, 20.0, 60.0, 0.01, seed=0)
        assert "N=2400" in gm.source  # 2 * 60 s * 20 Hz

    def test_short_period_warns(self):
        with pytest.warns(ModalctlWarning, match="periodic"):
            band_limited_white_noise(0.01, 10.0, 20.0, 0.01, n_frequencies=50)

    @pytest.mark.parametrize("args, kwargs, exc, match", [
        ((0.01, 50.0, 10.0, 0.01), {}, ValueError, "Nyquist"),
        ((0.01, 60.0, 10.0, 0.01), {}, ValueError, "Nyquist"),
        ((0.0, 10.0, 10.0, 0.01), {}, ValueError, "S0 must be positive"),
        ((0.01, 10.0, 10.0, 0.0), {}, ValueError, "dt must be positive"),
        ((0.01, 10.0, -1.0, 0.01), {}, ValueError, "duration must be"),
        ((0.01, 10.0, 0.001, 0.01), {}, ValueError, "must not exceed"),
        ((0.01, 10.0, 10.0, 0.01), dict(f_min=10.0), ValueError,
         "f_min = 10 Hz must be below"),
        ((0.01, 10.0, 10.0, 0.01), dict(n_frequencies=0), ValueError,
         "n_frequencies must be at least 1"),
        ((0.01, 10.0, 10.0, 0.01), dict(n_frequencies=10.5), TypeError,
         "n_frequencies must be an int"),
        (("a", 10.0, 10.0, 0.01), {}, TypeError, "S0 must be a real number"),
    ])
    def test_argument_errors(self, args, kwargs, exc, match):
        with pytest.raises(exc, match=match):
            band_limited_white_noise(*args, **kwargs)


# ---------------------------------------------------------------------------
# tapers: synthetic records start and end at rest

def raised_cosine(t, ramp, duration):
    w = np.ones_like(t)
    w = np.where(t < ramp, 0.5 * (1 - np.cos(np.pi * t / ramp)), w)
    end = duration - t
    return np.where(end < ramp, 0.5 * (1 - np.cos(np.pi * end / ramp)), w)


class TestTaper:
    def test_white_noise_starts_from_rest(self):
        # untapered, seed 0 of the paper's noise jumps to -1.21 m/s^2 at t = 0
        raw = band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=0,
                                       taper=None)
        assert raw.acceleration[0] == pytest.approx(-1.2114, abs=1e-4)
        gm = band_limited_white_noise(0.0159, 10.0, 20.0, 0.01, seed=0)
        assert gm.acceleration[0] == 0.0 and gm.acceleration[-1] == 0.0
        assert not np.signbit(gm.acceleration[0])
        np.testing.assert_allclose(
            gm.acceleration,
            raw.acceleration * raised_cosine(gm.time, 1.0, 20.0), atol=1e-15)
        # only the first and last second change
        inner = (gm.time >= 1.0) & (gm.time <= 19.0)
        np.testing.assert_array_equal(gm.acceleration[inner],
                                      raw.acceleration[inner])
        assert "raised-cosine taper 1 s at each end" in gm.source
        assert "no taper" in raw.source

    def test_taper_length_and_off(self):
        raw = band_limited_white_noise(0.01, 10.0, 10.0, 0.01, seed=3, taper=0)
        np.testing.assert_array_equal(
            raw.acceleration, band_limited_white_noise(
                0.01, 10.0, 10.0, 0.01, seed=3, taper=None).acceleration)
        long = band_limited_white_noise(0.01, 10.0, 10.0, 0.01, seed=3,
                                        taper=2.5)
        np.testing.assert_allclose(
            long.acceleration, raw.acceleration * raised_cosine(
                raw.time, 2.5, 10.0), atol=1e-15)
        # a ramp longer than half the record is shortened to half of it
        short = band_limited_white_noise(0.01, 10.0, 1.0, 0.01, seed=3)
        raw1 = band_limited_white_noise(0.01, 10.0, 1.0, 0.01, seed=3, taper=None)
        np.testing.assert_allclose(
            short.acceleration, raw1.acceleration * raised_cosine(
                raw1.time, 0.5, 1.0), atol=1e-15)
        assert "taper 0.5 s at each end" in short.source

    @pytest.mark.parametrize("taper, exc, match", [
        (-1.0, ValueError, r"taper must be non-negative, got -1 s"),
        (np.nan, ValueError, r"taper must be finite"),
        (np.inf, ValueError, r"taper must be finite"),
        ("1 s", TypeError, r"taper must be a real number"),
        (True, TypeError, r"taper must be a real number"),
    ])
    def test_bad_taper(self, taper, exc, match):
        with pytest.raises(exc, match=match):
            band_limited_white_noise(0.01, 10.0, 5.0, 0.01, seed=0, taper=taper)
        if not isinstance(taper, str):
            with pytest.raises(exc, match=match):
                kanai_tajimi(0.01, 5.0, 0.01, seed=0, taper=taper)

    def test_kanai_tajimi_tapered_unless_enveloped(self):
        raw = kanai_tajimi(0.01, 10.0, 0.01, seed=2, taper=None)
        gm = kanai_tajimi(0.01, 10.0, 0.01, seed=2)
        np.testing.assert_allclose(
            gm.acceleration, raw.acceleration * raised_cosine(raw.time, 1.0, 10.0),
            atol=1e-15)
        env = (2.0, 5.0, 0.5)
        enveloped = kanai_tajimi(0.01, 10.0, 0.01, seed=2, envelope=env)
        np.testing.assert_allclose(
            enveloped.acceleration,
            raw.acceleration * jennings_envelope(raw.time, *env))
        both = kanai_tajimi(0.01, 10.0, 0.01, seed=2, envelope=env, taper=1.0)
        np.testing.assert_allclose(
            both.acceleration,
            enveloped.acceleration * raised_cosine(raw.time, 1.0, 10.0),
            atol=1e-15)
        with pytest.raises(ValueError, match="taper must be a length in s, None "
                                             "or 'auto', got 'yes'"):
            kanai_tajimi(0.01, 10.0, 0.01, taper="yes")

    def test_near_fault_substitute_starts_at_rest(self):
        gm = near_fault_substitute()
        assert gm.acceleration[0] == 0.0


# ---------------------------------------------------------------------------
# absurd time steps

@pytest.mark.parametrize("make, match", [
    (lambda: GroundMotion(1e-320, [0.0, 1.0]),
     r"dt = \S+ s is too small: the sampling rate 1/dt overflows"),
    (lambda: GroundMotion(np.nan, [0.0, 1.0]), r"dt must be finite"),
    (lambda: GroundMotion(np.inf, [0.0, 1.0]), r"dt must be finite"),
    (lambda: GroundMotion(1e308, [0.0, 1.0, 2.0]), r"duration .* overflows"),
    (lambda: band_limited_white_noise(0.01, 10.0, 20.0, 1e-9),
     r"duration = 20 s at dt = 1e-09 s gives more than MAX_SAMPLES = 1e\+08"),
    (lambda: band_limited_white_noise(0.01, 10.0, 20.0, 1e-320),
     r"gives more than MAX_SAMPLES"),
    (lambda: band_limited_white_noise(0.01, 10.0, 1e300, 0.01),
     r"gives more than MAX_SAMPLES"),
    (lambda: band_limited_white_noise(0.01, 10.0, 20.0, np.nan),
     r"dt must be finite"),
    (lambda: band_limited_white_noise(0.01, 0.1, 1.0, 2.0),
     r"dt = 2 s must not exceed duration = 1 s"),
    (lambda: kanai_tajimi(0.01, 20.0, 1e-9), r"gives more than MAX_SAMPLES"),
    (lambda: kanai_tajimi(0.01, 20.0, -0.01), r"dt must be positive"),
    (lambda: kanai_tajimi(0.01, 20.0, 21.0), r"must not exceed duration"),
    (lambda: near_fault_substitute(dt=1e-9), r"gives more than MAX_SAMPLES"),
    (lambda: near_fault_substitute(dt=np.inf), r"dt must be finite"),
    (lambda: near_fault_substitute(dt=0.0), r"dt must be positive"),
    (lambda: near_fault_substitute(dt=16.0), r"must not exceed duration"),
    (lambda: sine_record().resampled(1e-12),
     r"resampling to dt = 1e-12 s gives more than MAX_SAMPLES"),
    (lambda: sine_record().resampled(1e-320), r"gives more than MAX_SAMPLES"),
    (lambda: sine_record().resampled(20.0), r"leaves fewer than 2 samples"),
    (lambda: sine_record().resampled(-0.01), r"dt must be positive"),
    (lambda: sine_record().resampled(np.nan), r"dt must be finite"),
])
def test_absurd_time_steps(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# ---------------------------------------------------------------------------
# Kanai-Tajimi

class TestKanaiTajimi:
    def test_psd_function(self):
        S0, wg, xi = 0.01, 15.6, 0.6
        assert kanai_tajimi_psd(0.0, S0, wg, xi) == pytest.approx(S0)
        w = np.array([-30.0, 30.0])
        np.testing.assert_allclose(kanai_tajimi_psd(w, S0, wg, xi)[0],
                                   kanai_tajimi_psd(w, S0, wg, xi)[1])
        # at omega_g: S0 (1 + 4 xi^2) / (4 xi^2)
        assert kanai_tajimi_psd(wg, S0, wg, xi) == pytest.approx(
            S0 * (1 + 4 * xi ** 2) / (4 * xi ** 2))
        assert kanai_tajimi_psd(1e4, S0, wg, xi) < 1e-3 * S0
        with pytest.raises(ValueError, match="xi_g must be positive"):
            kanai_tajimi_psd(1.0, S0, wg, 0.0)

    def test_psd_and_variance_of_records(self):
        S0, wg, xi = 0.01, 15.6, 0.6
        records = [kanai_tajimi(S0, 100.0, 0.01, seed=s) for s in range(20)]
        f, psd = two_sided_welch(records, nperseg=256)
        band = (f > 0.5) & (f < 20.0)
        np.testing.assert_allclose(
            psd[band], kanai_tajimi_psd(2 * np.pi * f[band], S0, wg, xi),
            rtol=0.15)
        expected = 2 * quad(kanai_tajimi_psd, 0.0, 2 * np.pi * 25.0,
                            args=(S0, wg, xi))[0]
        variance = np.mean([gm.acceleration.var() for gm in records])
        assert variance == pytest.approx(expected, rel=0.05)

    def test_reproducible_and_f_max(self):
        a = kanai_tajimi(0.01, 10.0, 0.01, seed=2)
        b = kanai_tajimi(0.01, 10.0, 0.01, seed=2)
        np.testing.assert_array_equal(a.acceleration, b.acceleration)
        assert "0-25 Hz" in a.source
        assert "0-9 Hz" in kanai_tajimi(0.01, 10.0, 0.05, seed=2).source
        with pytest.raises(ValueError, match="Nyquist"):
            kanai_tajimi(0.01, 10.0, 0.05, f_max=10.0)

    def test_envelopes(self):
        stationary = kanai_tajimi(0.01, 20.0, 0.01, seed=4, taper=None)
        env = (2.0, 5.0, 0.5)
        modulated = kanai_tajimi(0.01, 20.0, 0.01, seed=4, envelope=env)
        np.testing.assert_allclose(
            modulated.acceleration,
            stationary.acceleration * jennings_envelope(stationary.time, *env))
        assert "Jennings envelope" in modulated.source
        ramp = kanai_tajimi(0.01, 20.0, 0.01, seed=4,
                            envelope=lambda t: t / 20.0)
        np.testing.assert_allclose(ramp.acceleration,
                                   stationary.acceleration * ramp.time / 20.0)

    @pytest.mark.parametrize("envelope, exc, match", [
        ((1.0, 2.0), ValueError, "tuple"),
        ("jennings", TypeError, "envelope must be"),
        (lambda t: t[:-1], ValueError, "shape"),
        (lambda t: t / 0.0, ValueError, "finite"),
        ((-1.0, 2.0, 0.5), ValueError, "t_rise must be non-negative"),
    ])
    def test_bad_envelope(self, envelope, exc, match):
        with pytest.raises(exc, match=match), \
                np.errstate(divide="ignore", invalid="ignore"):
            kanai_tajimi(0.01, 5.0, 0.01, envelope=envelope)


def test_jennings_envelope():
    t = np.array([-1.0, 0.0, 1.0, 2.0, 4.0, 5.0, 7.0])
    e = jennings_envelope(t, 2.0, 3.0, 0.5)
    np.testing.assert_allclose(e, [0.0, 0.0, 0.25, 1.0, 1.0, 1.0,
                                   math.exp(-1.0)])
    # no rise: starts at the plateau
    np.testing.assert_allclose(jennings_envelope([0.0, 1.0], 0.0, 1.0, 1.0),
                               [1.0, 1.0])
    with pytest.raises(ValueError, match="decay"):
        jennings_envelope(t, 1.0, 1.0, -0.1)


# ---------------------------------------------------------------------------
# near-fault substitute

class TestNearFaultSubstitute:
    def test_pga_duration_name(self):
        gm = near_fault_substitute()
        assert gm.pga == pytest.approx(0.58 * G, rel=1e-12)
        assert gm.pga_g == pytest.approx(0.58, rel=1e-12)
        assert gm.duration == pytest.approx(15.0)
        assert gm.n_samples == 1501 and gm.dt == 0.01
        assert gm.name == ("substitute for Rinaldi (synthetic near-fault "
                           "record, not the recorded motion)")
        assert "not the recorded" in gm.source
        assert "Tp=1 s" in gm.source and "seed=0" in gm.source

    def test_deterministic(self):
        a, b = near_fault_substitute(), near_fault_substitute()
        np.testing.assert_array_equal(a.acceleration, b.acceleration)
        c = near_fault_substitute(seed=1)
        assert not np.allclose(a.acceleration, c.acceleration)
        assert c.pga_g == pytest.approx(0.58, rel=1e-12)

    def test_pulse_dominates_early_strong_motion(self):
        gm = near_fault_substitute()
        t_peak = gm.time[np.argmax(np.abs(gm.acceleration))]
        assert 2.0 <= t_peak <= 4.0  # inside the velocity pulse

    def test_options_and_errors(self):
        gm = near_fault_substitute(pga=3.0, duration=10.0, dt=0.005, seed=5)
        assert gm.pga == pytest.approx(3.0, rel=1e-12)
        assert gm.n_samples == 2001
        with pytest.raises(ValueError, match="pga must be positive"):
            near_fault_substitute(pga=-1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            near_fault_substitute(duration=1.0)  # pulse outside: still fine
