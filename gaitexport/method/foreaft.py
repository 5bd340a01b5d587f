"""The loop's fore-aft place and its point 2's phase from the walking speed (step 3 of the retargeting).

The x axis's kernel blend (walks nearest in step) fixes the loop's shape; where it sits fore and aft of
the pelvis (how much of the step is ahead of the hip) and when the foot reaches its front (point 2)
vary from person to person, and the walks nearest in step do not predict them for a person the
database has never seen (by leave-one-subject-out on the default database, the blend's x mid-point
and phase of point 2 have R^2 -0.19 and -0.18 against the walks' own). Of the hypotheses only the
speed does, a little: a faster walker reaches further behind the hip (the mid-point of the x extent
falls as sqrt(Froude) rises, r = -0.44 over the default database's walks) and later in the cycle (the
phase of point 2, r = +0.60).

:func:`fit_fore_aft` fits, over a pool's walks with measured timing, a ridge regression of both on
``sqrt(v^2 / (g leg))`` (standardised); its strength is chosen among :data:`RIDGE_STRENGTHS` by
leave-one-subject-out within the pool (so that in the validation's folds, which rebuild a subject
from a pool without it, the subject informs neither the fit nor its strength). The retargeting then
sets point 2's phase (the speed and the phase kept within the range of the pool's) and shifts the loop in x, after the step's
scaling, so that its extent's mid-point is the predicted fraction of the step: the x extent (the
step), the spacing and the stance height (y and z at point 3) stay exact, and the reach check is made
on the loop so placed.

It is not the default (``retarget(..., fore_aft=True)``, ``gaitexport validate --fore-aft``): by
leave-one-subject-out it lowers the mean RMS of the default database's 125 walks from 2.906 to 2.829 cm
(x 5.16 to 4.92; normal 1.739 to 1.695, intermediate 4.239 to 4.134, bent 4.113 to 3.974), but for a
target off the database's range it costs what the main command can make: Lucy (legs of 53.8 cm, a bent
stance), whose long steps are fast (Froude number 0.40-0.49 from 56 to 62 cm), gets her loop 1.9-3.2 cm
further back and point 2 later, so that her largest feasible step falls from 62.9 to 58.9 cm and the
main command, which solved 53, 58 and 62 cm steps, refuses them (beyond reach, or both feet off the
ground at times).

Other hypotheses were tried as regressors (stance height, step and spacing over the leg, alone and
with the speed; kernels in stance and Froude number; the x donors chosen jointly in step and Froude
number): none did better by leave-one-subject-out (``docs/validation.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.poulaine import HermiteLoop
from ..units import GRAVITY

if TYPE_CHECKING:
    from ..database.walks import WalkPool

__all__ = ["ForeAftModel", "fit_fore_aft", "fore_aft_model", "walk_targets", "froude_root", "RIDGE_STRENGTHS",
           "MIN_SUBJECTS", "PHASE_GAP"]

RIDGE_STRENGTHS = (0.01, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 1000.0)
"""The ridge penalties tried (on the standardised regressor, in units of walks: 0.01 is nearly least
squares, 1000 nearly the pool's mean), the one of least leave-one-subject-out squared error kept."""
MIN_SUBJECTS = 3
"""Subjects with measured timing a pool needs for a model (fewer: the loop is left as blended)."""
PHASE_GAP = 0.02
"""The least distance, a fraction of the cycle, kept between point 2's phase and points 1 and 3's."""


@dataclass(frozen=True)
class ForeAftModel:
    """A fitted ridge regression of a walk's fore-aft place and point 2's phase on sqrt(Froude).

    Attributes
    ----------
    feature_mean, feature_scale : float
        Mean and standard deviation of sqrt(Froude) over the fitted walks (dimensionless).
    feature_range : (2,) float array
        The least and the largest sqrt(Froude) of the fitted walks: a walk's is taken within (the model
        does not extrapolate).
    intercept : (2,) float array
        The fitted walks' mean x mid-point over the step (dimensionless) and phase of point 2 (fraction
        of the cycle).
    slope : (2,) float array
        Their change per standard deviation of sqrt(Froude).
    strength : float
        The ridge penalty chosen (:data:`RIDGE_STRENGTHS`).
    phase_range : (2,) float array
        The least and the largest phase of point 2 among the fitted walks: a prediction is kept within.
    walks, subjects : int
        How many were fitted.
    """

    feature_mean: float
    feature_scale: float
    feature_range: np.ndarray
    intercept: np.ndarray
    slope: np.ndarray
    strength: float
    phase_range: np.ndarray
    walks: int
    subjects: int

    def predict(self, froude: float) -> tuple[float, float]:
        """The x mid-point over the step (dimensionless, negative: behind the pelvis centre) and the phase
        of point 2 (fraction of the cycle from point 1) of a walk of Froude number ``froude``."""
        root = min(max(math.sqrt(froude), float(self.feature_range[0])), float(self.feature_range[1]))
        z = (root - self.feature_mean) / self.feature_scale
        middle, phase = (self.intercept + self.slope * z).tolist()
        return middle, min(max(phase, float(self.phase_range[0])), float(self.phase_range[1]))


def froude_root(walks: WalkPool) -> np.ndarray:
    """(n,) sqrt(v^2 / (g leg)) of a pool's walks (dimensionless; meaningful for walks of measured timing)."""
    return np.sqrt(walks.speed**2 / (GRAVITY * walks.leg_length))


def walk_targets(walks: WalkPool) -> np.ndarray:
    """(n, 2) each walk's own x mid-point over its step (the centre of its model's exact x extent over the
    extent; dimensionless) and the phase of its point 2 (fraction of the cycle): found once per database
    (read-only), the pool's rows taken from it."""
    def every_walk() -> np.ndarray:
        points, tangents, phases = walks.all_models()
        table = np.empty((len(points), 2))
        for k in range(len(points)):
            low, high = HermiteLoop(points[k], tangents[k], phases[k]).extent(0)
            table[k] = 0.5 * (low + high) / (high - low), phases[k, 1]
        return table

    return walks.database_wide("fore_aft_targets", every_walk)[walks.index]


def _ridge(features: np.ndarray, targets: np.ndarray, strength: float) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Ridge regression of (n, 2) targets on (n,) features, standardised: their mean and standard deviation,
    the (2,) intercept (the targets' mean) and the (2,) slope per standard deviation."""
    mean, scale = float(features.mean()), float(features.std())
    scale = scale if scale > 0 else 1.0
    z = (features - mean) / scale
    intercept = targets.mean(axis=0)
    slope = z @ (targets - intercept) / (z @ z + strength)
    return mean, scale, intercept, slope


def _strength(features: np.ndarray, targets: np.ndarray, subjects: np.ndarray) -> float:
    """The penalty of :data:`RIDGE_STRENGTHS` of least squared error (both targets, each over its variance)
    when each subject's walks are predicted from the others' (the first of equal ones)."""
    weight = 1.0 / np.maximum(targets.var(axis=0), 1e-12)
    best, chosen = math.inf, RIDGE_STRENGTHS[0]
    for strength in RIDGE_STRENGTHS:
        error = 0.0
        for subject in np.unique(subjects):
            out = subjects == subject
            mean, scale, intercept, slope = _ridge(features[~out], targets[~out], strength)
            predicted = intercept + np.outer((features[out] - mean) / scale, slope)
            error += float(np.sum((predicted - targets[out]) ** 2 @ weight))
        if error < best:
            best, chosen = error, strength
    return chosen


def fit_fore_aft(walks: WalkPool) -> ForeAftModel | None:
    """The model (:class:`ForeAftModel`) fitted over a pool's walks with measured timing, from those walks
    only (a leave-one-subject-out fold's pool: the subject left out plays no part); None with fewer than
    :data:`MIN_SUBJECTS` subjects of them."""
    timed = np.flatnonzero(walks.measured)
    labels = walks.labels(timed)
    subjects = np.array([label[1] for label in labels], dtype=str)
    if len(np.unique(subjects)) < MIN_SUBJECTS:
        return None
    features = froude_root(walks)[timed]
    targets = walk_targets(walks)[timed]
    strength = _strength(features, targets, subjects)
    mean, scale, intercept, slope = _ridge(features, targets, strength)
    for array in (intercept, slope):
        array.setflags(write=False)
    feature_range = np.array([features.min(), features.max()])
    phase_range = np.array([targets[:, 1].min(), targets[:, 1].max()])
    for array in (feature_range, phase_range):
        array.setflags(write=False)
    return ForeAftModel(mean, scale, feature_range, intercept, slope, strength, phase_range, len(timed),
                        len(np.unique(subjects)))


def fore_aft_model(walks: WalkPool) -> ForeAftModel | None:
    """:func:`fit_fore_aft` of a pool, fitted once per pool (kept by it)."""
    return walks.remembered("fore_aft", None, lambda: fit_fore_aft(walks))
