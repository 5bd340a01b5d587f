"""The foot segment of the generated walks: a rigid sole from the heel to the ball below the ankle,
and the toes beyond the ball; its proportions.

::

          ankle *                          z (up)
               /|\\                          |
              / | \\   ball (the toes' joint) |__ x (forward)
             /  |  o------ toe tip
      heel  *___|__|______*                  sole (z = -height)
            <-->   <------>
        heel_fraction  1 - ball_fraction      (of the length, heel to toe tip)

The ball is where the toes bend: on the sole for gaitexport's own rig (``ball_height`` 0), the toe
bone's head above it for a user's character (the foot pivots about it, the toes flat on the ground).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Foot", "default_foot", "FOOT_LENGTH_RATIO", "HEEL_FRACTION", "BALL_FRACTION", "ANKLE_HEIGHT_RATIO"]

FOOT_LENGTH_RATIO = 0.31
"""Foot length (heel to toe tip) / leg length (femur + tibia): Winter 2009, Fig. 4.1, 0.152 / 0.491
of stature."""
HEEL_FRACTION = 0.2
"""The part of the foot's length behind the ankle (Winter 2009, Fig. 4.1: the ankle 0.039 of stature
above the ground and about 0.03 ahead of the heel's back, of a 0.152 foot)."""
BALL_FRACTION = 0.72
"""Heel to the ball of the foot (the metatarsal heads, where the toes bend) / foot length: the rigid
foot runs from the heel to the ball, the toes beyond it bend up at the ground (Gait2392: its mtp
joint 0.18 m ahead of the calcaneus's back on a foot of about 0.25 m)."""
ANKLE_HEIGHT_RATIO = 0.079
"""Ankle height above the ground / leg length (Winter 2009, Fig. 4.1: 0.039 / 0.491 of stature)."""


@dataclass(frozen=True)
class Foot:
    """A foot segment: a rigid heel-to-ball sole below and around the ankle, and the toes beyond the
    ball. Its points are in the foot's frame: at the ankle, x forward, z up, when the sole is flat.

    Attributes
    ----------
    length : float
        Heel to toe tip, metres.
    height : float
        The ankle's height above the sole, metres.
    heel_fraction : float
        The part of the length behind the ankle.
    ball_fraction : float
        Heel to the ball (the toes' joint) / length.
    ball_height : float
        The toes' joint above the sole, metres (0: on it).
    """

    length: float
    height: float
    heel_fraction: float = HEEL_FRACTION
    ball_fraction: float = BALL_FRACTION
    ball_height: float = 0.0

    @property
    def heel(self) -> np.ndarray:
        """(3,) the heel's sole point in the foot's frame, metres."""
        return np.array([-self.heel_fraction * self.length, 0.0, -self.height])

    @property
    def ball(self) -> np.ndarray:
        """(3,) the ball in the foot's frame: the toes' joint, about which the foot turns once its heel
        is up, metres."""
        return np.array([(self.ball_fraction - self.heel_fraction) * self.length, 0.0, -self.height + self.ball_height])

    @property
    def sole_ball(self) -> np.ndarray:
        """(3,) the sole's point under the ball in the foot's frame, metres."""
        return np.array([(self.ball_fraction - self.heel_fraction) * self.length, 0.0, -self.height])

    @property
    def toes(self) -> np.ndarray:
        """(3,) the toe tip from the ball in the toes' frame (at toe angle 0: the tip on the sole's
        plane), metres."""
        return np.array([(1.0 - self.ball_fraction) * self.length, 0.0, -self.ball_height])

    def is_default_shape(self) -> bool:
        """Whether the foot has the default proportions (only its length and height its own)."""
        return (self.heel_fraction, self.ball_fraction, self.ball_height) == (HEEL_FRACTION, BALL_FRACTION, 0.0)


def default_foot(leg: float, mean_leg: float, length: float | None = None) -> Foot:
    """A foot of the default proportions on a leg of ``leg`` metres (femur + tibia): ``length`` (metres)
    or :data:`FOOT_LENGTH_RATIO` of the leg, the ankle :data:`ANKLE_HEIGHT_RATIO` of ``mean_leg`` (the
    mean of both legs: both ankles stand at one height) above the sole."""
    return Foot(FOOT_LENGTH_RATIO * leg if length is None else length, ANKLE_HEIGHT_RATIO * mean_leg)
