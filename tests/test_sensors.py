"""Tests of modalctl.sensors: measured channels, their noise and the datasheet helper."""

import math

import numpy as np
import pytest

import modalctl as mc


@pytest.fixture(scope="module")
def building():
    return mc.shear_building(1e5, 1e8, n=4)


class TestSensors:
    def test_fields_and_labels(self, building):
        S = mc.sensors(building, ["a[1]", "z[3]", "v[0]", "drift[2]"],
                       [1e-4, 1e-8, 1e-6, 2e-8])
        assert S.channels == ("a[1]", "z[3]", "v[0]", "drift[2]")
        assert S.groups == ("a", "z", "v", "drift")
        assert S.indices == (1, 3, 0, 2)
        assert (S.p, S.n) == (4, 4)
        assert S.labels == ["y[0]", "y[1]", "y[2]", "y[3]"]
        assert S.noise_labels == ["noise[0]", "noise[1]", "noise[2]", "noise[3]"]
        assert S.units == ("m/s^2", "m", "m/s", "m")
        assert S.has_acceleration
        np.testing.assert_array_equal(S.noise, [1e-4, 1e-8, 1e-6, 2e-8])
        assert not S.noise.flags.writeable

    def test_shared_noise_and_single_channel(self, building):
        S = mc.sensors(building, "z[2]", 1e-8)
        assert S.channels == ("z[2]",) and not S.has_acceleration
        np.testing.assert_array_equal(S.noise, [1e-8])
        S = mc.sensors(building, ["a[0]", "a[3]"], 2e-4)
        np.testing.assert_array_equal(S.noise, [2e-4, 2e-4])

    def test_noise_covariance_is_two_pi_S(self, building):
        S = mc.sensors(building, ["a[0]", "v[1]"], [1e-4, 3e-6])
        np.testing.assert_allclose(S.noise_covariance,
                                   np.diag([2 * math.pi * 1e-4, 2 * math.pi * 3e-6]),
                                   rtol=1e-15)

    def test_a_channel_may_be_measured_twice(self, building):
        S = mc.sensors(building, ["a[3]", "a[3]"], [1e-4, 2e-4])
        assert S.p == 2 and S.indices == (3, 3)

    def test_zero_noise_is_allowed(self, building):
        assert mc.sensors(building, ["z[0]"], 0.0).noise[0] == 0.0

    def test_repr_and_html_name_every_channel(self, building):
        S = mc.sensors(building, ["a[1]", "z[3]"], [1e-4, 1e-8])
        text = repr(S)
        assert "a[1] (0.0001 (m/s^2)^2 s)" in text and "z[3] (1e-08 m^2 s)" in text
        assert "4-DOF" in text
        html = S._repr_html_()
        assert html.count("<tr>") == 3 and "acceleration" in html and "y[1]" in html

    @pytest.mark.parametrize("channel", ["u[0]", "a", "drift", "q[0]", "ag", "a[-1]",
                                         "a[1.5]", " a[0]", "y[0]"])
    def test_not_a_plant_output(self, building, channel):
        with pytest.raises(ValueError, match=r"is not a plant output: use 'z\[i\]'"):
            mc.sensors(building, [channel], 1e-4)

    @pytest.mark.parametrize("channel", ["a[4]", "z[40]", "drift[4]"])
    def test_index_out_of_range(self, building, channel):
        with pytest.raises(ValueError, match=r"out of range 0\.\.3 for a 4-DOF"):
            mc.sensors(building, [channel], 1e-4)

    @pytest.mark.parametrize("noise, message", [
        (-1e-4, r"noise of sensor 0 \(a\[0\]\) must be a finite PSD >= 0, got -0\.0001"),
        ([1e-4, np.nan], r"noise of sensor 1 \(z\[1\]\) must be a finite PSD >= 0, got nan"),
        ([1e-4, np.inf], r"noise of sensor 1 .* got inf"),
        ([1e-4, 1e-4, 1e-4], r"one value or one per sensor \(2\), got shape \(3,\)"),
        ([[1e-4, 1e-4]], r"one value or one per sensor \(2\), got shape \(1, 2\)"),
    ])
    def test_bad_noise(self, building, noise, message):
        with pytest.raises(ValueError, match=message):
            mc.sensors(building, ["a[0]", "z[1]"], noise)

    @pytest.mark.parametrize("noise", ["1e-4", True, 1e-4 + 1j, [1e-4, "x"], None])
    def test_noise_not_numbers(self, building, noise):
        with pytest.raises(TypeError, match="noise must be"):
            mc.sensors(building, ["a[0]", "z[1]"], noise)

    def test_bad_arguments(self, building):
        with pytest.raises(TypeError, match="structure must be a modalctl.Structure"):
            mc.sensors(np.eye(3), ["a[0]"], 1e-4)
        with pytest.raises(TypeError, match=r"channels must be plant output names \(str\)"):
            mc.sensors(building, [0], 1e-4)
        with pytest.raises(TypeError, match="channels must be plant output names"):
            mc.sensors(building, 3, 1e-4)
        with pytest.raises(ValueError, match="at least one plant output"):
            mc.sensors(building, [], 1e-4)


class TestNoiseSamples:
    def test_same_seed_same_numbers(self, building):
        S = mc.sensors(building, ["a[0]", "z[1]"], [1e-4, 1e-8])
        a, b = S.noise_samples(100, 0.01, seed=7), S.noise_samples(100, 0.01, seed=7)
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, S.noise_samples(100, 0.01, seed=8))
        assert a.shape == (2, 100)
        # the default seed is fixed too
        np.testing.assert_array_equal(S.noise_samples(5, 0.01), S.noise_samples(5, 0.01))

    def test_variance_two_pi_S_over_dt(self, building):
        S = mc.sensors(building, ["a[0]", "z[1]", "v[2]"], [1e-4, 1e-8, 0.0])
        dt, n = 0.005, 200_000
        x = S.noise_samples(n, dt, seed=3)
        expected = 2 * math.pi * S.noise / dt
        # the sample variance of n Gaussians has a relative standard error
        # sqrt(2 / n) = 0.3 %: 5 of them
        np.testing.assert_allclose(x[:2].var(axis=1), expected[:2], rtol=5 * math.sqrt(2 / n))
        assert np.all(x[2] == 0.0)
        # zero mean within 5 standard errors; independent channels
        assert np.all(np.abs(x[:2].mean(axis=1)) < 5 * np.sqrt(expected[:2] / n))
        r = np.corrcoef(x[:2])[0, 1]
        assert abs(r) < 5 / math.sqrt(n)

    def test_white_spectrum_is_S(self, building):
        """The periodogram's mean two-sided PSD per rad/s is S up to pi / dt."""
        S = mc.sensors(building, ["a[0]"], 2e-4)
        dt, nt, segments = 0.01, 256, 400
        x = S.noise_samples(nt * segments, dt, seed=11)[0].reshape(segments, nt)
        # two-sided PSD per rad/s of a sampled signal: dt |X|^2 / (2 pi nt)
        psd = (dt / (2 * math.pi * nt)) * np.abs(np.fft.fft(x, axis=1)) ** 2
        assert abs(psd.mean() / 2e-4 - 1) < 5 / math.sqrt(segments * nt)

    @pytest.mark.parametrize("n_samples", [-1, 2.0, True, "3"])
    def test_bad_sample_count(self, building, n_samples):
        S = mc.sensors(building, ["a[0]"], 1e-4)
        with pytest.raises(ValueError, match="n_samples must be a non-negative integer"):
            S.noise_samples(n_samples, 0.01)

    def test_zero_samples(self, building):
        assert mc.sensors(building, ["a[0]"], 1e-4).noise_samples(0, 0.01).shape == (1, 0)

    @pytest.mark.parametrize("dt", [0.0, -0.01, np.inf, np.nan])
    def test_bad_time_step(self, building, dt):
        S = mc.sensors(building, ["a[0]"], 1e-4)
        with pytest.raises(ValueError, match="dt must be a finite time step > 0 s"):
            S.noise_samples(10, dt)
        with pytest.raises(TypeError, match="dt must be a time step in s, got 'x'"):
            S.noise_samples(10, "x")


class TestPsdFromDatasheet:
    def test_psd_and_asd(self):
        assert mc.psd_from_datasheet(4 * math.pi) == pytest.approx(1.0, rel=1e-15)
        assert mc.psd_from_datasheet(2.0, density="asd") == pytest.approx(
            4.0 / (4 * math.pi), rel=1e-15)
        S = mc.psd_from_datasheet([1e-8, 4e-8], density="psd")
        np.testing.assert_allclose(S, np.array([1e-8, 4e-8]) / (4 * math.pi), rtol=1e-15)
        assert isinstance(mc.psd_from_datasheet(1.0), float)

    def test_equal_variance(self):
        """One-sided G per Hz over [0, B] Hz and two-sided S per rad/s over
        [-2 pi B, 2 pi B] rad/s hold the same variance."""
        G, B = 3e-7, 50.0
        S = mc.psd_from_datasheet(G)
        assert G * B == pytest.approx(S * 2 * (2 * math.pi * B), rel=1e-14)

    def test_matches_sampled_noise(self, building):
        """A datasheet density of 1e-3 (m/s^2)/sqrt(Hz) sampled at 1 kHz has
        the standard deviation 1e-3 sqrt(f_Nyquist) = 1e-3 sqrt(500)."""
        S = mc.sensors(building, ["a[0]"], mc.psd_from_datasheet(1e-3, density="asd"))
        x = S.noise_samples(100_000, 1e-3, seed=5)
        assert x.std() == pytest.approx(1e-3 * math.sqrt(500), rel=0.01)

    def test_errors(self):
        with pytest.raises(ValueError, match=r"density must be 'psd' \(unit\^2/Hz\) or 'asd'"):
            mc.psd_from_datasheet(1.0, density="one-sided")
        with pytest.raises(ValueError, match="finite PSDs >= 0"):
            mc.psd_from_datasheet(-1.0)
        with pytest.raises(ValueError, match="finite PSDs >= 0"):
            mc.psd_from_datasheet([1.0, np.nan])
        for bad in ("1.0", True, 1j, ["a"], None):
            with pytest.raises(TypeError, match="value must be (real PSD values|a number)"):
                mc.psd_from_datasheet(bad)


class TestInternals:
    """check_sensors and plant_rows are used by plant, estimators and closed_loop."""

    def test_check_sensors(self, building):
        from modalctl.loop.sensors import check_sensors
        S = mc.sensors(building, ["a[0]"], 1e-4)
        assert check_sensors(S, 4) is S
        with pytest.raises(ValueError, match="made for a 4-DOF structure, this one has 6"):
            check_sensors(S, 6)
        with pytest.raises(TypeError, match="sensors must be a modalctl.Sensors"):
            check_sensors(["a[0]"], 4)

    def test_plant_rows_select_the_plant_outputs(self, building):
        from modalctl.loop.sensors import plant_rows
        S = mc.sensors(building, ["z[1]", "v[2]", "a[3]", "drift[0]"], 0.0)
        labels = mc.plant(building).output_labels
        assert [labels[i] for i in plant_rows(S)] == list(S.channels)
