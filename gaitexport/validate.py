"""Validation of the method (paper §3.5).

* Self-coherent: every walk of the database, with its own skeleton (femur, tibia) and its own
  parameters (step, spacing, stance height, cycle duration as a cadence), goes through the method; the reconstructed
  poulaine is compared frame by frame with the measured one, at the measured times (RMS per
  axis, the paper's equation 2, and their mean).
* Leave-one-subject-out (harder, not in the paper): each subject's walks are rebuilt from the
  database without that subject (its walks and its speed profiles), so the method must
  interpolate from other people.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .database import Database, Walk
from .descriptor import HIP_SPACING_RATIO
from .retarget import DEFAULT_BLEND, Hypotheses, check_blend, retarget
from .skeleton import Skeleton
from .speed import average_speed_profile

__all__ = ["WalkError", "Validation", "validate", "PAPER"]

PAPER = {
    "example_cm": {"x": 3.65, "y": 0.70, "z": 1.48, "mean": 1.94},
    "mean_cm": {"x": 2.74, "y": 1.22, "z": 1.24, "mean": 1.73},
    "sd_cm": {"x": 1.18, "y": 1.12, "z": 0.76, "mean": 0.82},
}
"""The paper's self-coherent validation tables (§3.5), centimetres."""


@dataclass(frozen=True)
class WalkError:
    """Reconstruction error of one walk.

    Attributes
    ----------
    walk : str
    subject : str
    stance_class : str
    rms : (3,) float array, metres: x, y, z
    chosen : dict
        The walks chosen per axis.
    """

    walk: str
    subject: str
    stance_class: str
    rms: np.ndarray
    chosen: dict[str, Any]

    @property
    def mean(self) -> float:
        """Mean of the three axes' RMS, metres."""
        return float(self.rms.mean())


@dataclass(frozen=True)
class Validation:
    """The validation of a database."""

    mode: str
    walks: list[WalkError]

    def table(self) -> dict[str, Any]:
        """Mean and SD over the walks, per axis and of the per-walk mean, centimetres."""
        rms = np.array([w.rms for w in self.walks]) * 100.0
        means = rms.mean(axis=1)
        return {
            "mean_cm": {"x": rms[:, 0].mean(), "y": rms[:, 1].mean(), "z": rms[:, 2].mean(), "mean": means.mean()},
            "sd_cm": {"x": rms[:, 0].std(), "y": rms[:, 1].std(), "z": rms[:, 2].std(), "mean": means.std()},
        }

    def example(self) -> WalkError:
        """The paper's example is an intermediate-stance walk: the first of that class, else the first."""
        return next((w for w in self.walks if w.stance_class == "intermediate"), self.walks[0])


def _skeleton_of(walk: Walk) -> Skeleton:
    parameters = walk.record["parameters"]
    femur, tibia = parameters["femur_m"], parameters["tibia_m"]
    return Skeleton.symmetric(femur, tibia, HIP_SPACING_RATIO * (femur + tibia), rest_hip=walk.hip,
                              rest_knee=walk.knee, name=walk.id)


def _error(database: Database, walk: Walk, pool: list[Walk] | None, profile, placement: str, blend: int) -> WalkError:
    hypotheses = Hypotheses(step=walk.step, spacing=walk.spacing, stance_height=walk.stance_height,
                            cadence=120.0 / walk.duration)
    # The reach check is a property of a target skeleton; a subject's is known only roughly here
    # (hip spacing by the default proportion, skin-marker joint centres): curves are compared.
    result = retarget(database, _skeleton_of(walk), hypotheses, walks=pool, speed_profile=profile,
                      placement=placement, check_reach=False, blend=blend)
    # Each measured cycle starts at its own point 1: compare it with its side's loop from point 1.
    loop = result.loop_left if walk.side == "left" else result.loop_right
    reconstructed = loop.evaluate(np.mod(result.phases_at(walk.time), 1.0))
    rms = np.sqrt(np.mean((reconstructed - walk.poulaine) ** 2, axis=0))
    return WalkError(walk.id, walk.subject, walk.record["stance_class"], rms, result.chosen)


def validate(database: Database, leave_one_subject_out: bool = False, placement: str = "segments",
             blend: int = DEFAULT_BLEND) -> Validation:
    """Reconstruct every walk of the database and measure the error.

    Parameters
    ----------
    database : Database
    leave_one_subject_out : bool
        Rebuild each subject's walks from the other subjects only.
    placement : {"segments", "cycle"}
        How the average speed profile places the ankle (:meth:`Retargeted.phases_at`).
    blend : int
        Walks blended per axis (1: the paper's nearest walk; default
        :data:`~gaitexport.retarget.DEFAULT_BLEND`).
    """
    check_blend(blend)
    errors = []
    if not leave_one_subject_out:
        for walk in database.walks:
            errors.append(_error(database, walk, None, None, placement, blend))
        return Validation("self-coherent", errors)
    for subject in sorted({w.subject for w in database.walks}):
        pool = [w for w in database.walks if w.subject != subject]
        profile = average_speed_profile(np.array([w.record["speed_profile"] for w in pool]))[database.speed_profile.basis]
        for walk in (w for w in database.walks if w.subject == subject):
            errors.append(_error(database, walk, pool, profile, placement, blend))
    return Validation("leave-one-subject-out", errors)
