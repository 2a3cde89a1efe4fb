"""Random perturbations of a structure: uncertain masses and stiffnesses.

`uncertainty` describes independent lognormal, mean-preserving factors on a
structure's masses and stiffnesses; `Uncertainty.sample` draws sample k of
the perturbed structure. A factor with coefficient of variation c is

    f = exp(mu + sigma Z),  sigma = sqrt(ln(1 + c^2)),  mu = -sigma^2 / 2,

with Z standard normal, so that E[f] = 1 and std(f) = c: the mean structure
is the nominal one, and every factor is positive.

What is perturbed:

* a shear-building chain (diagonal M, K = L^T diag(k) L as `shear_building`
  makes, dense or sparse): one factor per floor mass M[i, i] and one per
  story stiffness k_i (story i joins floor i to the one below it, story 0 to
  the ground), so K is rebuilt from the perturbed k;
* any other structure: one factor for the whole M and one for the whole K
  (`Uncertainty.describe` says which applies).

Damping is re-applied by its specification: modal damping ratios are kept
(the perturbed structure has the same ratio per mode), Rayleigh damping
keeps its coefficients a0 (1/s) and a1 (s), so C = a0 M' + a1 K' follows the
perturbed matrices and the modal ratios change with the frequencies (the
physical reading of a damping proportional to mass and stiffness); an
explicit C is kept unchanged. D, r and the names are kept.

Sample k uses the random numbers of ``numpy.random.default_rng(
SeedSequence(seed, spawn_key=(k,)))``: first the mass variates, then the
stiffness variates, both drawn whatever the coefficients, so sample k does
not depend on the number of samples, and the stiffness factors of a sample
do not change when the mass uncertainty does.
"""

from __future__ import annotations

import hashlib
import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sps

from .damping import ModalDamping, RayleighDamping
from .eigensolvers import chain_stiffnesses
from .structure import Structure

__all__ = ["Uncertainty", "uncertainty"]


def _check_cov(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real coefficient of variation, got "
                        f"{type(value).__name__} {value!r}")
    x = float(value)
    if not math.isfinite(x) or x < 0:
        raise ValueError(f"{name} must be a finite coefficient of variation "
                         f">= 0, got {x:g}")
    return x


def _check_seed(seed: Any):
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be a non-negative int or a "
                        f"numpy.random.SeedSequence, got {type(seed).__name__} "
                        f"{seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed}")
    return int(seed)


def _lognormal(cov: float, z: np.ndarray) -> np.ndarray:
    sigma = math.sqrt(math.log1p(cov * cov))
    return np.exp(sigma * z - 0.5 * sigma * sigma)


@dataclass(frozen=True)
class Uncertainty:
    """Independent lognormal, mean-preserving factors on masses and stiffnesses.

    Made by `uncertainty`; see the module description for what is perturbed.

    Attributes
    ----------
    mass : float
        Coefficient of variation of the mass factors (dimensionless, >= 0).
    stiffness : float
        Coefficient of variation of the stiffness factors (dimensionless).
    samples : int
        Number of samples, k = 0, ..., samples - 1.
    seed : int or numpy.random.SeedSequence
        Root of the samples' seed sequences.

    See Also
    --------
    uncertainty : makes one.

    Examples
    --------
    >>> import modalctl
    >>> u = modalctl.uncertainty(stiffness=0.1, samples=20, seed=1)
    >>> u.cov
    (0.0, 0.1)
    """

    mass: float
    stiffness: float
    samples: int
    seed: Any

    @property
    def cov(self) -> tuple[float, float]:
        """(mass, stiffness): the two coefficients of variation."""
        return (self.mass, self.stiffness)

    @property
    def is_nominal(self) -> bool:
        """True when nothing is perturbed (both coefficients 0)."""
        return self.mass == 0.0 and self.stiffness == 0.0

    def _sequence(self, k: int) -> np.random.SeedSequence:
        if isinstance(self.seed, np.random.SeedSequence):
            return np.random.SeedSequence(self.seed.entropy,
                                          spawn_key=tuple(self.seed.spawn_key) + (k,))
        return np.random.SeedSequence(self.seed, spawn_key=(k,))

    def _check_sample(self, structure: Any, k: Any) -> int:
        if not isinstance(structure, Structure):
            raise TypeError(f"structure must be a Structure, got "
                            f"{type(structure).__name__}")
        if isinstance(k, bool) or not isinstance(k, numbers.Integral):
            raise TypeError(f"sample index k must be an int, got "
                            f"{type(k).__name__} {k!r}")
        if not 0 <= k < self.samples:
            raise ValueError(f"sample index k must be in 0..{self.samples - 1} "
                             f"(samples = {self.samples}), got {k}")
        return int(k)

    def factors(self, structure: Structure, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The mass and stiffness factors of sample k.

        Parameters
        ----------
        structure : Structure
            The nominal structure (it decides how many factors there are).
        k : int
            Sample index, 0 <= k < `samples`.

        Returns
        -------
        mass_factors : ndarray
            One factor per floor mass (n,) for a shear-building chain, else
            one factor (1,) for the whole M (dimensionless, positive).
        stiffness_factors : ndarray
            One factor per story stiffness (n,) for a chain, else (1,) for K.

        Raises
        ------
        TypeError
            If `structure` is not a `Structure` or `k` not an int.
        ValueError
            If `k` is out of range.

        Examples
        --------
        >>> import modalctl
        >>> b = modalctl.shear_building(1.0, 100.0, n=3)
        >>> fm, fk = modalctl.uncertainty(stiffness=0.1, samples=2).factors(b, 1)
        >>> fm.tolist(), fk.shape
        ([1.0, 1.0, 1.0], (3,))
        """
        k = self._check_sample(structure, k)
        count = structure.n if _chain(structure) is not None else 1
        return self._factors(count, k)

    def _factors(self, count: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self._sequence(k))
        z_mass = rng.standard_normal(count)
        z_stiffness = rng.standard_normal(count)
        return _lognormal(self.mass, z_mass), _lognormal(self.stiffness, z_stiffness)

    def sample(self, structure: Structure, k: int) -> Structure:
        """Sample k of the perturbed structure.

        Parameters
        ----------
        structure : Structure
            The nominal structure.
        k : int
            Sample index, 0 <= k < `samples`.

        Returns
        -------
        Structure
            The perturbed structure (damping re-applied by its specification,
            D, r and names kept); `structure` itself when both coefficients
            are 0.

        Raises
        ------
        TypeError
            If `structure` is not a `Structure` or `k` not an int.
        ValueError
            If `k` is out of range.

        Examples
        --------
        >>> import modalctl
        >>> b = modalctl.shear_building(1.0, 100.0, n=3)
        >>> s = modalctl.uncertainty(mass=0.05, samples=4, seed=2).sample(b, 3)
        >>> s.n, bool(s.K[0, 0] == b.K[0, 0]), bool(s.M[0, 0] != b.M[0, 0])
        (3, True, True)
        """
        k = self._check_sample(structure, k)
        if self.is_nominal:
            return structure
        k_chain = _chain(structure)
        fm, fk = self._factors(structure.n if k_chain is not None else 1, k)
        if k_chain is not None:
            masses = np.asarray(structure.M.diagonal(), dtype=float) * fm
            stories = k_chain * fk
            main = stories + np.append(stories[1:], 0.0)
            off = -stories[1:]
            M = sps.diags(masses, 0, format="csr")
            K = sps.diags([off, main, off], [-1, 0, 1], format="csr")
            if not sps.issparse(structure.M):
                M = M.toarray()
            if not sps.issparse(structure.K):
                K = K.toarray()
        else:
            stories = None
            M = structure.M * fm[0]
            K = structure.K * fk[0]
        D = structure.D
        if sps.issparse(D):  # only the default identity is held sparse
            D = None
        return Structure(M, K, C=structure.C_given, damping=structure.damping,
                         D=D, r=structure.r, dof_names=structure.dof_names,
                         actuator_names=structure.actuator_names,
                         name=structure.name, _story_stiffnesses=stories)

    def describe(self, structure: Structure) -> str:
        """What is perturbed in `structure`, in words.

        Parameters
        ----------
        structure : Structure
            The nominal structure.

        Returns
        -------
        str
            One sentence: the factors (per floor and story, or one for M and
            one for K), their coefficients of variation, and how damping is
            re-applied.

        Raises
        ------
        TypeError
            If `structure` is not a `Structure`.

        Examples
        --------
        >>> import modalctl
        >>> b = modalctl.shear_building(1.0, 100.0, n=3)
        >>> print(modalctl.uncertainty(stiffness=0.1, samples=5).describe(b))
        5 samples of a shear building of 3 floors: independent lognormal mean-preserving factors per story stiffness (c = 0.1); masses exact; undamped
        """
        if not isinstance(structure, Structure):
            raise TypeError(f"structure must be a Structure, got "
                            f"{type(structure).__name__}")
        if self.is_nominal:
            return "no uncertainty: the nominal structure"
        chain = _chain(structure) is not None
        parts = []
        for c, per, whole in ((self.mass, "per floor mass", "the whole M"),
                              (self.stiffness, "per story stiffness", "the whole K")):
            if c > 0:
                parts.append(f"{per if chain else 'one for ' + whole} (c = {c:g})")
        factors = " and ".join(parts)
        if chain:
            what = (f"a shear building of {structure.n} floors: independent "
                    f"lognormal mean-preserving factors {factors}")
        else:
            what = (f"a structure of {structure.n} DOFs (not a shear-building "
                    f"chain): lognormal mean-preserving factors, {factors}")
        exact = [name for c, name in ((self.mass, "masses"),
                                      (self.stiffness, "stiffnesses")) if c == 0]
        if exact:
            what += f"; {exact[0]} exact"
        if structure.C_given is not None:
            damp = "the explicit damping matrix C kept unchanged"
        elif isinstance(structure.damping, ModalDamping):
            damp = "modal damping ratios kept"
        elif isinstance(structure.damping, RayleighDamping):
            damp = (f"Rayleigh coefficients kept (a0 = {structure.damping.a0:.6g} "
                    f"1/s, a1 = {structure.damping.a1:.6g} s): the modal ratios "
                    f"change with the frequencies")
        else:
            damp = "undamped"
        count = f"{self.samples} sample{'s' if self.samples != 1 else ''}"
        return f"{count} of {what}; {damp}"

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the coefficients, the number of samples and the seed.

        Returns
        -------
        str
            64 hexadecimal digits; equal for equal specifications.

        Examples
        --------
        >>> import modalctl
        >>> a = modalctl.uncertainty(mass=0.1, samples=3, seed=7).fingerprint()
        >>> a == modalctl.uncertainty(mass=0.1, samples=3, seed=7).fingerprint()
        True
        """
        if isinstance(self.seed, np.random.SeedSequence):
            seed = f"SeedSequence({self.seed.entropy!r}, {tuple(self.seed.spawn_key)!r})"
        else:
            seed = repr(self.seed)
        text = (f"modalctl.Uncertainty v1\nmass={float(self.mass).hex()}\n"
                f"stiffness={float(self.stiffness).hex()}\nsamples={self.samples}\n"
                f"seed={seed}\n")
        return hashlib.sha256(text.encode()).hexdigest()


def _chain(structure: Structure):
    """The story stiffnesses of a shear-building chain, else None."""
    return chain_stiffnesses(structure.M, structure.K,
                             structure._story_stiffnesses)


def uncertainty(*, mass: float = 0.0, stiffness: float = 0.0, samples: int = 1,
                seed: int | np.random.SeedSequence = 0) -> Uncertainty:
    """Random, mean-preserving lognormal perturbations of masses and stiffnesses.

    Parameters
    ----------
    mass : float, optional
        Coefficient of variation c of each mass factor (dimensionless, >= 0;
        0.1 is 10 %); default 0 (masses exact).
    stiffness : float, optional
        Coefficient of variation of each stiffness factor; default 0.
    samples : int, optional
        Number of perturbed structures, >= 1; default 1.
    seed : int or numpy.random.SeedSequence, optional
        Root seed; sample k is drawn from ``SeedSequence(seed,
        spawn_key=(k,))`` (for a SeedSequence, its spawn key extended by k).
        Default 0.

    Returns
    -------
    Uncertainty
        The specification; ``sample(structure, k)`` gives sample k (the
        structure itself when both coefficients are 0).

    Raises
    ------
    TypeError
        If a coefficient is not a real number, `samples` not an int or
        `seed` not an int or SeedSequence.
    ValueError
        If a coefficient is negative or not finite, `samples` < 1 or `seed`
        negative.

    See Also
    --------
    shear_building : the structures perturbed floor by floor.

    Examples
    --------
    >>> import modalctl
    >>> b = modalctl.shear_building(3.456e5, 3.405e8, n=6)
    >>> u = modalctl.uncertainty(mass=0.05, stiffness=0.1, samples=10, seed=0)
    >>> fm, fk = u.factors(b, 0)
    >>> fm.shape, bool(fk.min() > 0)
    ((6,), True)
    """
    mass = _check_cov(mass, "mass")
    stiffness = _check_cov(stiffness, "stiffness")
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral):
        raise TypeError(f"samples must be an int, got {type(samples).__name__} "
                        f"{samples!r}")
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    return Uncertainty(mass, stiffness, int(samples), _check_seed(seed))
