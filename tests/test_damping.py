"""Tests of modalctl.damping: modal and Rayleigh damping specifications."""

import numpy as np
import pytest

import modalctl as mc
from modalctl import ModalDamping, RayleighDamping, modal_damping, rayleigh_damping


class TestModalDamping:
    def test_single_ratio_applies_to_every_mode(self):
        d = modal_damping(0.02)
        np.testing.assert_array_equal(d.ratio(4), [0.02] * 4)
        assert repr(d) == "ModalDamping(2 %)"

    def test_one_ratio_per_mode(self):
        d = modal_damping([0.01, 0.015, 0.02])
        np.testing.assert_array_equal(d.ratio(2), [0.01, 0.015])
        assert repr(d) == "ModalDamping(1 %, 1.5 %, 2 %)"
        with pytest.raises(ValueError, match="modal damping gives 3 ratios but 4 modes "
                                             "need one each"):
            d.ratio(4)

    def test_ratios_read_only(self):
        d = modal_damping([0.01, 0.02])
        with pytest.raises(ValueError, match="read-only"):
            d.ratios[0] = 0.5

    def test_zero_damping_allowed(self):
        np.testing.assert_array_equal(modal_damping(0.0).ratio(2), [0.0, 0.0])

    @pytest.mark.parametrize("bad,index", [(-0.01, 0), (1.0, 0), ([0.02, 1.5], 1),
                                           ([0.02, -1e-9], 1)])
    def test_ratio_outside_unit_interval(self, bad, index):
        with pytest.raises(ValueError, match=rf"damping ratios must lie in \[0, 1\): "
                                             rf"damping ratios\[{index}\]"):
            modal_damping(bad)

    def test_bad_input(self):
        with pytest.raises(ValueError, match="damping ratios must not be empty"):
            modal_damping([])
        with pytest.raises(ValueError, match="damping ratios must contain only finite"):
            modal_damping([0.01, np.nan])
        with pytest.raises(ValueError, match="damping ratios must be a scalar or a 1-D"):
            modal_damping([[0.01]])
        with pytest.raises(TypeError, match="damping ratios must be a number"):
            modal_damping("abc")

    def test_too_few_ratios_reported_by_modal_analysis(self):
        s = mc.Structure(np.eye(3), np.diag([1.0, 2.0, 3.0]),
                         damping=modal_damping([0.01, 0.02]))
        with pytest.raises(ValueError, match="2 ratios but 3 modes"):
            mc.modal_analysis(s)
        np.testing.assert_array_equal(mc.modal_analysis(s, 2).xi, [0.01, 0.02])


class TestRayleighDamping:
    def test_coefficients(self):
        d = rayleigh_damping(a0=0.1, a1=0.001)
        assert d.resolved and (d.a0, d.a1) == (0.1, 0.001)
        assert repr(d) == "RayleighDamping(a0=0.1 1/s, a1=0.001 s)"
        np.testing.assert_allclose(d.ratio(np.array([10.0])), [0.1 / 20 + 0.005])
        assert rayleigh_damping(a1=0.002).a0 == 0.0

    def test_resolve_reproduces_anchor_ratios(self):
        d = rayleigh_damping([0.02, 0.05], modes=(0, 2))
        assert not d.resolved
        assert repr(d) == "RayleighDamping(xi=2 % at mode 0, 5 % at mode 2)"
        omega = np.array([3.0, 10.0, 30.0])
        r = d.resolve(omega)
        np.testing.assert_allclose(r.ratio(omega)[[0, 2]], [0.02, 0.05], rtol=1e-13)
        assert r.resolve(omega) is r
        with pytest.raises(ValueError, match="not resolved"):
            d.ratio(omega)

    def test_structure_resolves_against_its_modes(self):
        b = mc.shear_building(1e5, 1e8, n=5, damping=rayleigh_damping(0.02, modes=(0, 3)))
        xi = mc.modal_analysis(b).xi
        np.testing.assert_allclose(xi[[0, 3]], [0.02, 0.02], rtol=1e-12)
        # Rayleigh damping lies below the anchor ratio between the anchors.
        assert np.all(xi[1:3] < 0.02)

    def test_rigid_body_anchor(self):
        d = rayleigh_damping(0.02)
        with pytest.raises(ValueError, match="needs positive frequencies"):
            d.resolve(np.array([0.0, 1.0]))
        with pytest.raises(ValueError, match="anchors modes 0 and 1 but the structure "
                                             "has 1 modes"):
            d.resolve(np.array([1.0]))

    def test_errors(self):
        with pytest.raises(ValueError, match="either ratios or the coefficients"):
            rayleigh_damping(0.02, a0=0.1)
        with pytest.raises(ValueError, match="needs ratios or a0 and a1"):
            rayleigh_damping()
        with pytest.raises(ValueError, match="Rayleigh coefficients must be >= 0"):
            rayleigh_damping(a0=-0.1)
        with pytest.raises(ValueError, match=r"ratios must lie in \[0, 1\)"):
            rayleigh_damping([0.02, 1.0])
        with pytest.raises(ValueError, match="ratios must be one value or two, got 3"):
            rayleigh_damping([0.01, 0.02, 0.03])
        with pytest.raises(ValueError, match="modes must be two different"):
            rayleigh_damping(0.02, modes=(1, 1))
        with pytest.raises(ValueError, match="modes must be two different"):
            rayleigh_damping(0.02, modes=(-1, 1))
        with pytest.raises(TypeError, match="modes must be a pair of mode indices"):
            rayleigh_damping(0.02, modes=3)

    def test_types(self):
        assert isinstance(rayleigh_damping(0.02), RayleighDamping)
        assert isinstance(modal_damping(0.02), ModalDamping)


class TestSilentAcceptances:
    """Inputs that were accepted (or failed deep inside) and are now refused."""

    @pytest.mark.parametrize("modes", [(0, 2.5), (True, 1), (0, "1"), (0, 1, 2)])
    def test_rayleigh_modes_must_be_integer_indices(self, modes):
        with pytest.raises(TypeError, match=r"modes must be a pair of (integer )?mode "
                                            r"indices"):
            rayleigh_damping(0.02, modes=modes)

    def test_rayleigh_integral_float_modes_accepted(self):
        assert rayleigh_damping(0.02, modes=(0.0, 2.0)).anchors == ((0, 0.02), (2, 0.02))

    @pytest.mark.parametrize("kwargs,missing", [({}, "a0 and a1"), (dict(a0=1.0), "a1"),
                                                (dict(a1=1.0), "a0")])
    def test_rayleigh_class_needs_both_coefficients(self, kwargs, missing):
        with pytest.raises(TypeError, match=rf"RayleighDamping needs both coefficients "
                                            rf"a0 \(1/s\) and a1 \(s\), or anchors; "
                                            rf"{missing} missing"):
            RayleighDamping(**kwargs)

    @pytest.mark.parametrize("bad", ["x", True, [1.0]])
    def test_rayleigh_class_coefficient_type(self, bad):
        with pytest.raises(TypeError, match=r"Rayleigh coefficient a0 must be a real "
                                            r"number, got"):
            RayleighDamping(a0=bad, a1=0.0)

    def test_rayleigh_class_anchors_checked(self):
        with pytest.raises(TypeError, match=r"anchors must be a pair of integer mode "
                                            r"indices"):
            RayleighDamping(anchors=((0, 0.02), (1.5, 0.02)))
        with pytest.raises(TypeError, match=r"anchors must be \(\(mode_i, xi_i\)"):
            RayleighDamping(anchors=(0, 1))
        assert RayleighDamping(0.1, 0.001) == rayleigh_damping(a0=0.1, a1=0.001)

    def test_more_modal_ratios_than_modes(self):
        with pytest.raises(ValueError, match=r"damping: modal damping gives 3 ratios "
                                             r"but the structure has only 2 modes"):
            mc.Structure(np.eye(2), np.diag([1.0, 2.0]),
                         damping=modal_damping([0.01, 0.02, 0.03]))
        # as many ratios as modes, or one, is fine; fewer is fine until a mode
        # without a ratio is analysed
        mc.Structure(np.eye(2), np.diag([1.0, 2.0]), damping=modal_damping([0.01, 0.02]))
        mc.Structure(np.eye(3), np.diag([1.0, 2.0, 3.0]),
                     damping=modal_damping([0.01, 0.02]))

    def test_overdamped_rayleigh_warns_naming_modes(self):
        b = mc.examples.six_story(damping=rayleigh_damping(a0=0.05, a1=0.05))
        with pytest.warns(mc.OverdampedModeWarning, match=r"3 mode\(s\) critically "
                                                          r"damped or overdamped.*"
                                                          r"mode 3: xi = 1\.17"):
            mm = mc.modal_analysis(b)
        np.testing.assert_array_equal(np.flatnonzero(mm.xi >= 1), [3, 4, 5])
