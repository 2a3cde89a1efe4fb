"""Tests of modalctl.identify: lumped masses from K and periods."""

import numpy as np
import pytest

import modalctl as mc
from modalctl import examples, identify_masses


def periods_of(K, masses):
    return mc.modal_analysis(mc.Structure(np.diag(masses), K)).periods


class TestIdentifyMasses:
    def test_ucla_periods(self):
        """The paper's five UCLA periods (Section 7) reproduced to 1e-8."""
        masses = identify_masses(examples.UCLA_K, examples.UCLA_PERIODS)
        got = periods_of(examples.UCLA_K, masses)
        for j, (g, p) in enumerate(zip(got, examples.UCLA_PERIODS)):
            assert abs(g / p - 1) < 1e-8, f"T_{j + 1}: computed {g:.10g} s, paper {p} s"
        assert np.all((masses > 0.97e5) & (masses < 1.17e5)), masses

    def test_docstring_example(self):
        K = np.array([[2e8, -1e8], [-1e8, 1e8]])
        m = identify_masses(K, [0.5, 0.2])
        np.testing.assert_allclose(periods_of(K, m), [0.5, 0.2], rtol=1e-10)

    def test_recovers_periods_of_a_known_building(self):
        b = mc.shear_building([2e5, 1.6e5, 1.3e5, 1e5], [4e8, 3e8, 2.5e8, 1.5e8])
        T = mc.modal_analysis(b).periods
        m = identify_masses(b.K, T[::-1])  # any order
        np.testing.assert_allclose(periods_of(b.K, m), T, rtol=1e-10)

    def test_initial_guess(self):
        K = examples.UCLA_K
        m0 = identify_masses(K, examples.UCLA_PERIODS)
        m1 = identify_masses(K, examples.UCLA_PERIODS, initial=1.05 * m0)
        np.testing.assert_allclose(periods_of(K, m1), examples.UCLA_PERIODS, rtol=1e-9)

    def test_infeasible_periods(self):
        """A 2-DOF chain needs T1 / T2 >= 1 + sqrt(2): no masses give 0.5 s, 0.3 s."""
        K = np.array([[2e8, -1e8], [-1e8, 1e8]])
        with pytest.raises(ValueError, match="no positive lumped masses reproducing the "
                                             "periods were found"):
            identify_masses(K, [0.5, 0.3])

    def test_errors(self):
        K = examples.UCLA_K
        with pytest.raises(ValueError, match="periods must have 5 entries, got 2"):
            identify_masses(K, [1.0, 0.5])
        with pytest.raises(ValueError, match="periods must be positive"):
            identify_masses(K, [0.6, 0.2, 0.1, 0.08, -0.07])
        with pytest.raises(ValueError, match="periods must be distinct"):
            identify_masses(K, [0.6, 0.2, 0.2, 0.08, 0.07])
        with pytest.raises(ValueError, match="K must be positive definite"):
            identify_masses([[1.0, -1.0], [-1.0, 1.0]], [1.0, 0.5])
        with pytest.raises(ValueError, match="K must be symmetric"):
            identify_masses([[2.0, -1.0], [-0.5, 1.0]], [1.0, 0.5])
        with pytest.raises(ValueError, match="initial masses must be positive"):
            identify_masses(K, examples.UCLA_PERIODS, initial=[1e5, 1e5, -1e5, 1e5, 1e5])
        with pytest.raises(ValueError, match="periods must contain only finite values"):
            identify_masses(K, [0.6, np.nan, 0.1, 0.08, 0.07])
