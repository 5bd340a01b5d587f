"""The generated walk (:class:`Motion`): retargeted poulaines, joint angles by inverse kinematics,
and the root's motion. :mod:`gaitexport.pipeline` makes it.

Root motion (what the assets animate): the pelvis centre moves forward at the walking speed,
and vertically so that the lower ankle (the one in support) keeps its standing height above
the ground: ``pelvis_z(t) = ankle_height - min(z_left(t), z_right(t))``, with the ankle's
height above the ground 0.079 of the leg (Winter's proportions: 0.039 / 0.491 of stature).
The rest pose of the rigs is the reference stance, standing at that height.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .skeleton import ChainPositions, forward_kinematics

if TYPE_CHECKING:  # the types of its parts: the stages that make them import this module, not the reverse
    from .descriptor import Target
    from .ik import IKResult
    from .retarget import Hypotheses, Retargeted

__all__ = ["Motion", "root_trajectory", "ANKLE_HEIGHT_RATIO", "DEFAULT_FPS"]

ANKLE_HEIGHT_RATIO = 0.079
"""Ankle height above the ground / leg length (Winter 2009, Fig. 4.1: 0.039 / 0.491 of stature)."""
DEFAULT_FPS = 24.0
"""Frames per second of the assets: what DCC tools play by default (Blender ignores a USD
stage's own rate)."""


@dataclass
class Motion:
    """A generated walk: the motion of the target skeleton.

    Attributes
    ----------
    target : Target
    hypotheses : Hypotheses
        As applied (stance height and speed resolved).
    retargeted : Retargeted
    fps : float
    cycles : int
    time : (n_frames,) float array, seconds
    angles : (n_frames, 11) float array, radians
    root : (n_frames, 3) float array, metres
        Pelvis centre in the world (x forward, y left, z up; ground at z = 0).
    ik : IKResult
    """

    target: Target
    hypotheses: Hypotheses
    retargeted: Retargeted
    fps: float
    cycles: int
    time: np.ndarray
    angles: np.ndarray
    root: np.ndarray
    ik: IKResult

    @property
    def chain(self) -> ChainPositions:
        """Joint centres relative to the pelvis centre at every frame (FK of the angles)."""
        return forward_kinematics(self.target.skeleton, self.angles)

    @property
    def ankle_height(self) -> float:
        """The ankle's height above the ground when standing, metres."""
        return ANKLE_HEIGHT_RATIO * self.target.skeleton.leg_length

    def rest_root(self) -> np.ndarray:
        """(3,) pelvis centre of the rest pose (reference stance, standing on the ground)."""
        rest = forward_kinematics(self.target.skeleton, self.target.skeleton.rest_angles())
        lowest = min(rest.ankle_left[0, 2], rest.ankle_right[0, 2])
        return np.array([0.0, 0.0, self.ankle_height - lowest])


def root_trajectory(walk: Motion) -> np.ndarray:
    """(n_frames, 3) pelvis centre in the world, metres: forward at the walking speed, and vertically
    so that the lower ankle keeps its standing height above the ground (see the module docstring)."""
    chain = walk.chain
    lowest = np.minimum(chain.ankle_left[:, 2], chain.ankle_right[:, 2])
    time = walk.time
    return np.stack([walk.retargeted.speed * time, np.zeros_like(time), walk.ankle_height - lowest], axis=1)
