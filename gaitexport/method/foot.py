"""The foot segment of the generated walks: a rigid sole from the heel to the ball below the ankle,
and the toes beyond the ball; its proportions and the ankle joint's rotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.chain import chain_rotations
from ..model.rotations import axis_rotation

if TYPE_CHECKING:
    from ..targets.target import Target

__all__ = ["Foot", "feet_of", "ankle_rotation", "shank_rotations", "FOOT_LENGTH_RATIO", "HEEL_FRACTION",
           "BALL_FRACTION"]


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


@dataclass(frozen=True)
class Foot:
    """A foot segment: a rigid heel-to-toe line on the sole, below and around the ankle.

    Attributes
    ----------
    length : float
        Heel to toe tip, metres.
    height : float
        The ankle's height above the sole, metres.
    """

    length: float
    height: float

    @property
    def heel(self) -> np.ndarray:
        """(3,) the heel's sole point in the foot's frame (at the ankle; x forward, z up at ankle angle 0), metres."""
        return np.array([-HEEL_FRACTION * self.length, 0.0, -self.height])

    @property
    def ball(self) -> np.ndarray:
        """(3,) the ball's sole point in the foot's frame (where the toes bend), metres."""
        return np.array([(BALL_FRACTION - HEEL_FRACTION) * self.length, 0.0, -self.height])

    @property
    def toes(self) -> np.ndarray:
        """(3,) the toe tip from the ball, in the toes' frame (at toe angle 0: the sole's line), metres."""
        return np.array([(1.0 - BALL_FRACTION) * self.length, 0.0, 0.0])


def ankle_rotation(angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of the ankle joint (plantar/dorsiflexion about the shank's -y axis;
    positive lifts the toe: dorsiflexion, OpenSim's sign), for (n,) angles in radians."""
    return axis_rotation(np.array([0.0, -1.0, 0.0]), angles)


def shank_rotations(angles: np.ndarray, side: str) -> np.ndarray:
    """(n, 3, 3) world rotations of a side's shank (pelvis, hip and knee rotations) for (n, 11) angles."""
    return chain_rotations(angles)[f"shank_{side}"]


def feet_of(target: Target, ankle_height: float) -> dict[str, Foot]:
    """The target's feet by side: its foot lengths when given, else :data:`FOOT_LENGTH_RATIO` of its
    leg, with the ankle ``ankle_height`` (metres) above the sole."""
    skeleton = target.skeleton
    given = dict(zip(("left", "right"), target.foot)) if target.foot else {}
    legs = {"left": skeleton.leg_left, "right": skeleton.leg_right}
    return {side: Foot(given.get(side, FOOT_LENGTH_RATIO * legs[side]), ankle_height) for side in ("left", "right")}
