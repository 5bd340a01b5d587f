"""The walk: retargeted poulaines, joint angles by inverse kinematics, and the root's motion.

Root motion (what the assets animate): the pelvis centre moves forward at the walking speed,
and vertically so that the lower ankle (the one in support) keeps its standing height above
the ground: ``pelvis_z(t) = ankle_height - min(z_left(t), z_right(t))``, with the ankle's
height above the ground 0.079 of the leg (Winter's proportions: 0.039 / 0.491 of stature).
The rest pose of the rigs is the reference stance, standing at that height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .database import Database
from .descriptor import Target
from .errors import HypothesisError, SolveError
from .ik import IKResult, IKSettings, solve
from .retarget import DEFAULT_BLEND, Hypotheses, Retargeted, retarget
from .skeleton import ChainPositions, forward_kinematics

__all__ = ["Motion", "generate", "ANKLE_HEIGHT_RATIO", "DEFAULT_FPS"]

ANKLE_HEIGHT_RATIO = 0.079
"""Ankle height above the ground / leg length (Winter 2009, Fig. 4.1: 0.039 / 0.491 of stature)."""
DEFAULT_FPS = 24.0
"""Frames per second of the assets: what DCC tools play by default (Blender ignores a USD
stage's own rate)."""
FPS_RANGE = (1.0, 1000.0)
"""Frame rates accepted, frames per second."""
CYCLES_RANGE = (1, 100)
"""Gait cycles accepted in one walk."""
MIN_FRAMES_PER_CYCLE = 16
"""The fewest frames that sample a cycle: at 16, a frame falls every 6 % of the cycle, about a
third of the double-support phases and the knee's swing peak."""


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


def _check_sampling(fps: float, cycles: int) -> None:
    """Raise HypothesisError for a frame rate or a cycle count outside :data:`FPS_RANGE`, :data:`CYCLES_RANGE`."""
    if not (math.isfinite(fps) and FPS_RANGE[0] <= fps <= FPS_RANGE[1]):
        raise HypothesisError("-", "fps", f"{fps:g} frames per second is outside {FPS_RANGE[0]:g}-{FPS_RANGE[1]:g}",
                              "give a frame rate within it (DCC tools play 24)")
    if not (isinstance(cycles, int) and CYCLES_RANGE[0] <= cycles <= CYCLES_RANGE[1]):
        raise HypothesisError("-", "cycles", f"{cycles} cycles is outside {CYCLES_RANGE[0]}-{CYCLES_RANGE[1]}",
                              "give a number of cycles within it")


def generate(database: Database, target: Target, hypotheses: Hypotheses, fps: float = DEFAULT_FPS,
             cycles: int = 1, settings: IKSettings | None = None, blend: int = DEFAULT_BLEND,
             placement: str = "segments") -> Motion:
    """Retarget, time, solve and place a walk.

    Parameters
    ----------
    database : Database
    target : Target
    hypotheses : Hypotheses
    fps : float
        Frames per second.
    cycles : int
        Gait cycles to generate (the motion repeats, the root advances).
    settings : IKSettings, optional
    blend : int
        Walks blended per axis (1: the paper's nearest walk; default :data:`~gaitexport.retarget.DEFAULT_BLEND`).
    placement : {"segments", "cycle"}
        How the average speed profile places the ankle along the curve.

    Raises
    ------
    HypothesisError, SolveError
    """
    _check_sampling(fps, cycles)
    result = retarget(database, target.skeleton, hypotheses, blend=blend, placement=placement)
    frames_per_cycle = int(round(result.duration * fps))
    if frames_per_cycle < MIN_FRAMES_PER_CYCLE:
        raise HypothesisError("-", "fps", f"at {fps:g} fps the {result.duration:.3f} s cycle has {frames_per_cycle} "
                              f"frames, fewer than the {MIN_FRAMES_PER_CYCLE} that sample it",
                              f"give at least {math.ceil(MIN_FRAMES_PER_CYCLE / result.duration)} fps")
    time = np.arange(frames_per_cycle * cycles + 1) / fps  # the last frame closes the last cycle
    left, right = result.ankles_at(time)
    ik = solve(target.skeleton, left, right, settings)
    if not np.isfinite(ik.angles).all():
        raise SolveError("-", "angles", "the inverse kinematics gave angles that are not finite",
                         "check the hypotheses; this is a bug if they are plausible")
    walk = Motion(target, result.hypotheses, result, fps, cycles, time, ik.angles, np.zeros((len(time), 3)), ik)
    chain = walk.chain
    lowest = np.minimum(chain.ankle_left[:, 2], chain.ankle_right[:, 2])
    walk.root = np.stack([result.speed * time, np.zeros_like(time), walk.ankle_height - lowest], axis=1)
    return walk
