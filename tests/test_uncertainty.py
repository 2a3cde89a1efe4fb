"""Uncertain structures: mean-preserving lognormal factors, reproducible samples."""

import math

import numpy as np
import pytest
import scipy.sparse as sps
from hypothesis import given, settings, strategies as st

import modalctl as mc


def story_stiffnesses(K):
    """k_0 = K[0, 0] + K[0, 1], k_i = -K[i-1, i] of a chain (dense or sparse)."""
    K = K.toarray() if sps.issparse(K) else np.asarray(K)
    k = np.empty(K.shape[0])
    k[1:] = -np.diag(K, 1)
    k[0] = K[0, 0] - k[1] if K.shape[0] > 1 else K[0, 0]
    return k


@pytest.fixture(scope="module")
def building():
    return mc.shear_building([2.0, 1.5, 1.0, 1.0], [400.0, 300.0, 200.0, 100.0],
                             damping=mc.modal_damping([0.02, 0.03, 0.04, 0.05]))


def test_nominal_is_the_structure_itself(building):
    u = mc.uncertainty(samples=3)
    assert u.sample(building, 2) is building
    assert u.describe(building) == "no uncertainty: the nominal structure"
    fm, fk = u.factors(building, 0)
    np.testing.assert_array_equal(fm, 1.0)
    np.testing.assert_array_equal(fk, 1.0)


@settings(max_examples=20, deadline=None)
@given(cm=st.floats(0.0, 0.5), ck=st.floats(0.0, 0.5), k=st.integers(0, 4),
       seed=st.integers(0, 2 ** 31))
def test_factors_reconstruct_the_sample(building, cm, ck, k, seed):
    u = mc.uncertainty(mass=cm, stiffness=ck, samples=5, seed=seed)
    fm, fk = u.factors(building, k)
    assert np.all(fm > 0) and np.all(fk > 0)
    s = u.sample(building, k)
    if cm == ck == 0:
        assert s is building
        return
    np.testing.assert_allclose(np.diag(s.M), np.diag(building.M) * fm, rtol=1e-15)
    # story i's factor multiplies story i's stiffness: K rebuilt from k * fk
    k_nominal = story_stiffnesses(building.K)
    np.testing.assert_allclose(story_stiffnesses(s.K), k_nominal * fk, rtol=1e-13)
    kp = k_nominal * fk
    K = np.diag(kp + np.append(kp[1:], 0.0)) - np.diag(kp[1:], 1) - np.diag(kp[1:], -1)
    np.testing.assert_allclose(s.K, K, rtol=1e-15, atol=0)
    assert s.dof_names == building.dof_names and s.name == building.name
    np.testing.assert_array_equal(s.D, building.D)
    np.testing.assert_array_equal(s.r, building.r)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2 ** 31), k=st.integers(0, 4))
def test_sample_k_does_not_depend_on_samples(building, seed, k):
    few = mc.uncertainty(mass=0.1, stiffness=0.2, samples=5, seed=seed)
    many = mc.uncertainty(mass=0.1, stiffness=0.2, samples=50, seed=seed)
    for a, b in zip(few.factors(building, k), many.factors(building, k)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(few.sample(building, k).K, many.sample(building, k).K)


def test_stiffness_factors_do_not_depend_on_the_mass_cov(building):
    a = mc.uncertainty(mass=0.0, stiffness=0.1, samples=3, seed=4).factors(building, 1)[1]
    b = mc.uncertainty(mass=0.3, stiffness=0.1, samples=3, seed=4).factors(building, 1)[1]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("c", [0.05, 0.3])
def test_means_preserved_and_cov(building, c):
    # 2000 samples x 4 factors: the sample mean of a factor (std c) is within
    # 5 standard errors c / sqrt(8000) of 1, its std within 5 % of c (about 3.5
    # standard errors of a sample std at c = 0.3)
    u = mc.uncertainty(mass=c, stiffness=c, samples=2000, seed=11)
    fm, fk = map(np.concatenate, zip(*(u.factors(building, k) for k in range(u.samples))))
    for f in (fm, fk):
        assert abs(f.mean() - 1.0) < 5 * c / math.sqrt(f.size)
        assert f.std() == pytest.approx(c, rel=0.05)
        # lognormal: ln f ~ N(mu, sigma^2), mu = -sigma^2 / 2
        sigma = math.sqrt(math.log1p(c * c))
        assert np.log(f).mean() == pytest.approx(-sigma ** 2 / 2, abs=5 * sigma / math.sqrt(f.size))
    assert abs(np.corrcoef(fm, fk)[0, 1]) < 0.05            # independent


def test_sparse_chain(building):
    big = mc.shear_building(1.0, 100.0, n=1500, damping=mc.modal_damping(0.02))
    assert big.is_sparse
    u = mc.uncertainty(stiffness=0.1, samples=2, seed=1)
    s = u.sample(big, 1)
    assert s.is_sparse and s.D.shape == (1500, 1500)
    np.testing.assert_allclose(story_stiffnesses(s.K), 100.0 * u.factors(big, 1)[1],
                               rtol=1e-13)
    assert "shear building of 1500 floors" in u.describe(big)


def test_general_structure_gets_one_factor_each():
    M = np.array([[2.0, 0.1], [0.1, 1.0]])
    K = np.array([[600.0, -200.0], [-200.0, 200.0]])
    s = mc.Structure(M, K, C=np.diag([1.0, 2.0]))
    u = mc.uncertainty(mass=0.1, stiffness=0.2, samples=3, seed=2)
    fm, fk = u.factors(s, 2)
    assert fm.shape == fk.shape == (1,)
    p = u.sample(s, 2)
    np.testing.assert_allclose(p.M, fm[0] * M, rtol=1e-15)
    np.testing.assert_allclose(p.K, fk[0] * K, rtol=1e-15)
    np.testing.assert_array_equal(p.C, s.C)                  # an explicit C is kept
    text = u.describe(s)
    assert "not a shear-building chain" in text and "one for the whole K (c = 0.2)" in text
    assert "one for the whole M (c = 0.1)" in text and "exact" not in text
    assert "explicit damping matrix C kept unchanged" in text


def test_damping_reapplied_by_specification(building):
    u = mc.uncertainty(stiffness=0.2, samples=2, seed=3)
    modal = u.sample(building, 0)
    assert modal.damping is building.damping
    # the C of the perturbed structure, formed from its own modes, has the ratios
    explicit = mc.Structure(modal.M, modal.K, C=modal.C)
    np.testing.assert_allclose(mc.modal_analysis(explicit).xi, [0.02, 0.03, 0.04, 0.05],
                               rtol=1e-9)
    ray = mc.shear_building(1.0, 100.0, n=4, damping=mc.rayleigh_damping(0.02))
    p = u.sample(ray, 0)
    assert (p.damping.a0, p.damping.a1) == (ray.damping.a0, ray.damping.a1)
    np.testing.assert_allclose(p.C, ray.damping.a0 * p.M + ray.damping.a1 * p.K)
    assert "Rayleigh coefficients kept" in u.describe(ray)
    assert "modal damping ratios kept" in u.describe(building)


def test_seed_sequence_and_fingerprint(building):
    root = np.random.SeedSequence(5)
    u = mc.uncertainty(mass=0.1, samples=2, seed=root)
    v = mc.uncertainty(mass=0.1, samples=2, seed=5)
    # SeedSequence(5) spawned by k: SeedSequence(5, spawn_key=(k,)), as for the int 5
    np.testing.assert_array_equal(u.factors(building, 1)[0], v.factors(building, 1)[0])
    assert u.fingerprint() != v.fingerprint()          # the spec differs in type
    assert v.fingerprint() == mc.uncertainty(mass=0.1, samples=2, seed=5).fingerprint()
    assert v.fingerprint() != mc.uncertainty(mass=0.1, samples=3, seed=5).fingerprint()
    assert v.cov == (0.1, 0.0) and v.samples == 2


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(mass=-0.1), ValueError, "mass must be a finite coefficient of variation >= 0, got -0.1"),
    (dict(stiffness=math.inf), ValueError, "stiffness must be a finite coefficient"),
    (dict(mass="10%"), TypeError, "mass must be a real coefficient of variation"),
    (dict(samples=0), ValueError, "samples must be at least 1, got 0"),
    (dict(samples=2.0), TypeError, "samples must be an int"),
    (dict(seed=-3), ValueError, "seed must be a non-negative int, got -3"),
    (dict(seed="a"), TypeError, "seed must be a non-negative int or a numpy.random.SeedSequence"),
])
def test_bad_specification(kwargs, error, match):
    with pytest.raises(error, match=match):
        mc.uncertainty(**kwargs)


def test_bad_sample_index(building):
    u = mc.uncertainty(mass=0.1, samples=3)
    with pytest.raises(ValueError, match=r"sample index k must be in 0\.\.2 \(samples = 3\), got 3"):
        u.sample(building, 3)
    with pytest.raises(TypeError, match="sample index k must be an int"):
        u.factors(building, 1.0)
    with pytest.raises(TypeError, match="structure must be a Structure, got ndarray"):
        u.sample(np.eye(2), 0)
