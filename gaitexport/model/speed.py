"""Speed profiles and the average speed profile (ASP, Pronost et al. 2005 §3.2, Fig. 7).

Each walk's profile is the ankle's speed along its poulaine, normalised by the cycle's duration and
path length (:func:`gaitexport.model.poulaine.speed_profile`), on the uniform phase grid, the cycles
synchronised at point 1. The ASP is their mean, represented with 21 coefficients in one of two
numerically stable bases:

* ``chebyshev``: the paper's order-20 polynomial, in the Chebyshev basis on [0, 1];
* ``fourier``: a trigonometric polynomial of degree 10 (21 coefficients: the constant, then
  cosine and sine of each harmonic). The profile is periodic (the cycle closes at point 1), and
  the sharp dip at foot strike rings less in a periodic basis.

Both are fitted by least squares; the database keeps both with their errors and uses the one with
the smaller error for timing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.polynomial import Chebyshev

__all__ = ["AverageSpeedProfile", "average_speed_profile", "fit_profile", "distances", "BASES", "N_COEFFICIENTS"]

N_COEFFICIENTS = 21
"""Coefficients of either representation (order 20, as in the paper)."""
BASES = ("chebyshev", "fourier")


def _fourier_design(phase: np.ndarray, n_coefficients: int) -> np.ndarray:
    columns = [np.ones_like(phase)]
    for harmonic in range(1, (n_coefficients - 1) // 2 + 1):
        angle = 2.0 * np.pi * harmonic * phase
        columns += [np.cos(angle), np.sin(angle)]
    return np.stack(columns, axis=1)


@dataclass(frozen=True)
class AverageSpeedProfile:
    """The average normalised speed of the ankle along the poulaine over a cycle.

    Parameters
    ----------
    basis : {"chebyshev", "fourier"}
    coefficients : (N_COEFFICIENTS,) float array
    samples : (n_samples,) float array
        The mean of the walks' profiles on ``linspace(0, 1, n_samples)``.
    """

    basis: str
    coefficients: np.ndarray
    samples: np.ndarray

    def __call__(self, phase: np.ndarray) -> np.ndarray:
        """Normalised speed at the given phases: (n,) -> (n,)."""
        phase = np.asarray(phase, dtype=float)
        if self.basis == "chebyshev":
            return Chebyshev(self.coefficients, domain=[0.0, 1.0])(phase)
        return _fourier_design(np.atleast_1d(phase), len(self.coefficients)) @ self.coefficients

    @property
    def error_pct(self) -> float:
        """Mean absolute difference between the fit and the mean profile, % of its mean."""
        phase = np.linspace(0.0, 1.0, len(self.samples))
        return float(np.mean(np.abs(self(phase) - self.samples)) / np.mean(self.samples) * 100.0)

    def distance(self, phase: np.ndarray) -> np.ndarray:
        """Fraction of the path covered at each phase: the normalised integral of the fit.

        Parameters
        ----------
        phase : (n,) float array in [0, 1]

        Returns
        -------
        (n,) float array, 0 at phase 0 and 1 at phase 1.
        """
        phase = np.asarray(phase, dtype=float)
        if self.basis == "chebyshev":
            integral, total = self._integral
            return integral(phase) / total
        return _fourier_distance(phase, *self._fourier_integral)

    @cached_property
    def _integral(self) -> tuple[Chebyshev, float]:
        """The Chebyshev fit's integral from phase 0, and its value at phase 1 (computed once)."""
        integral = Chebyshev(self.coefficients, domain=[0.0, 1.0]).integ(lbnd=0.0)
        return integral, integral(1.0)

    @cached_property
    def _fourier_integral(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """The Fourier fit's integral from phase 0, ``c0 phase + sin(w phase) . s + (1 - cos(w phase)) . k``,
        as (c0, (H,) angular frequencies w = 2 pi h in radians per cycle, (H,) s, (H,) k), computed once."""
        c = self.coefficients
        frequencies = 2.0 * np.pi * np.arange(1, (len(c) - 1) // 2 + 1)
        return c[0], frequencies, c[1::2] / frequencies, c[2::2] / frequencies


def _fourier_distance(phase: np.ndarray, c0, frequencies: np.ndarray, sine, cosine) -> np.ndarray:
    """(n,) :meth:`AverageSpeedProfile.distance` of a Fourier fit at (n,) phases from its integral's
    terms (:attr:`AverageSpeedProfile._fourier_integral`): ``c0`` and the (H,) ``sine`` and ``cosine``
    terms one profile's, or each phase's own ((n,) and (H, n)).

    The harmonics come from the first by the angle-sum recurrence, summed phase by phase: one sine and
    one cosine per phase (not one per harmonic), and no matrix product, whose sums BLAS orders by the
    processor and by how many phases are asked at once (many walks' are: :mod:`gaitexport.method.contacts`)."""
    cos_1, sin_1 = np.cos(frequencies[0] * phase), np.sin(frequencies[0] * phase)
    cos_k, sin_k = cos_1, sin_1
    total = sine[0] * sin_1 + cosine[0] * (1 - cos_1)
    for s_k, k_k in zip(sine[1:], cosine[1:]):
        cos_k, sin_k = cos_k * cos_1 - sin_k * sin_1, sin_k * cos_1 + cos_k * sin_1
        total += s_k * sin_k + k_k * (1 - cos_k)
    return (c0 * phase + total) / c0


def distances(profiles: Sequence[AverageSpeedProfile], owner: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(n,) each of (n,) phases' :meth:`AverageSpeedProfile.distance` by its own profile, ``profiles[owner]``
    ((n,) ints), all at once: the same values (the Fourier fits' terms read per phase, the Chebyshev fits
    one by one)."""
    if len(profiles) == 1:
        return profiles[0].distance(phase)
    covered = np.empty(len(phase))
    fourier = np.array([profile.basis == "fourier" for profile in profiles])
    mine = fourier[owner]
    if mine.any():
        fitted = [profile._fourier_integral for profile in profiles if profile.basis == "fourier"]
        frequencies = fitted[0][1]
        if any(len(term[1]) != len(frequencies) for term in fitted):
            raise ValueError("the Fourier fits asked together must have as many harmonics")
        rows = (np.cumsum(fourier) - 1)[owner[mine]]  # each phase's profile's row among the Fourier fits
        c0 = np.array([term[0] for term in fitted])[rows]
        # (H, n), each harmonic's row contiguous: the recurrence reads them harmonic by harmonic
        sine, cosine = (np.stack([term[k] for term in fitted], axis=1)[:, rows] for k in (2, 3))
        covered[mine] = _fourier_distance(phase[mine], c0, frequencies, sine, cosine)
    for k in np.flatnonzero(~fourier):
        yours = owner == k
        covered[yours] = profiles[k].distance(phase[yours])
    return covered


def fit_profile(samples: np.ndarray, basis: str, n_coefficients: int = N_COEFFICIENTS) -> AverageSpeedProfile:
    """Least-squares fit of a mean profile in one basis.

    Parameters
    ----------
    samples : (n_samples,) float array on the uniform phase grid
    basis : {"chebyshev", "fourier"}
    """
    samples = np.asarray(samples, dtype=float)
    phase = np.linspace(0.0, 1.0, len(samples))
    if basis == "chebyshev":
        coefficients = Chebyshev.fit(phase, samples, n_coefficients - 1, domain=[0.0, 1.0]).coef
    elif basis == "fourier":
        coefficients, *_ = np.linalg.lstsq(_fourier_design(phase, n_coefficients), samples, rcond=None)
    else:
        raise ValueError(f"basis must be one of {BASES}, got {basis!r}")
    return AverageSpeedProfile(basis, np.asarray(coefficients), samples)


def average_speed_profile(profiles: np.ndarray) -> dict[str, AverageSpeedProfile]:
    """The ASP of a set of walks, fitted in every basis.

    Parameters
    ----------
    profiles : (n_walks, n_samples) float array
        Normalised speed profiles on the uniform phase grid.

    Returns
    -------
    dict of basis name to AverageSpeedProfile
    """
    samples = np.mean(np.asarray(profiles, dtype=float), axis=0)
    return {basis: fit_profile(samples, basis) for basis in BASES}
