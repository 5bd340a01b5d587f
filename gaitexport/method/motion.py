"""The generated walk (:class:`Motion`): retargeted poulaines, joint angles by inverse kinematics,
and the root's motion. :mod:`gaitexport.pipeline` makes it.

The root's motion is :mod:`gaitexport.method.root`'s. The ankle's height above the ground when
standing is the feet's (:class:`gaitexport.model.foot.Foot`: 0.079 of the leg by default, Winter's
proportions); the rest pose of the rigs is the reference stance, standing at that height.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.chain import ChainPositions, chain_rotations, forward_kinematics
from ..model.foot import ANKLE_HEIGHT_RATIO

if TYPE_CHECKING:  # the types of its parts: the stages that make them import this module, not the reverse
    from ..model.foot import Foot
    from ..targets.target import Target
    from .arms import ArmSwing
    from .contacts import ContactPlan, Placement
    from .hypotheses import Hypotheses
    from .ik import IKResult
    from .retarget import Retargeted

__all__ = ["Motion", "DEFAULT_FPS"]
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
    feet : dict of str to Foot
        The foot segments by side ("left", "right").
    plan : ContactPlan or None
        Where the feet land and how the pelvis travels (:mod:`gaitexport.method.contacts`).
    placement : Placement or None
        The plan at the walk's frames: the feet's pitch, stance, balls' heights and margins.
    ankle_angles : (n_frames, 2) float array, radians
        ankle_angle_r and ankle_angle_l: the ankle's dorsiflexion (positive lifts the toe), from
        :func:`gaitexport.method.feet.ankle_rotations`.
    ankle_rotations : (n_frames, 2, 3, 3) float array
        The ankle joints' whole rotations in the shanks' frames, columns right and left (the
        dorsiflexion, and the foot's small turn and tilt against the shank that keep it planted).
    toe_angles : (n_frames, 2) float array, radians
        Toe extension at the ball, right and left (:func:`gaitexport.method.feet.toe_angles`).
    travel : (n_frames, 3) float array, metres, or None
        For a loop (:func:`gaitexport.method.root.in_place`), the root's travel removed from :attr:`root`; None otherwise.
    arms : ArmSwing or None
        A character's arms and trunk (:mod:`gaitexport.method.arms`); None for a target without arms to
        move, or with ``--arms none``.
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
    feet: dict[str, Foot] = field(default_factory=dict)
    plan: ContactPlan | None = None
    placement: Placement | None = None
    ankle_angles: np.ndarray | None = None
    ankle_rotations: np.ndarray | None = None
    toe_angles: np.ndarray | None = None
    travel: np.ndarray | None = None
    arms: ArmSwing | None = None
    derived: dict[str, Any] = field(init=False, default_factory=dict, repr=False, compare=False)
    """What the stages after the inverse kinematics compute once (the chain, the segments' rotations,
    the feet's wanted pitch...), each kept with the angles array (and the other inputs) it came with
    (:meth:`memo`): empty in a copy made by ``dataclasses.replace``."""

    def memo(self, key: str, make: Callable[[], Any], *inputs: Any) -> Any:
        """``make()``, computed once for the current :attr:`angles` array and the other ``inputs`` it
        reads (the same objects: arrays set, not changed in place) and kept in :attr:`derived`."""
        kept = self.derived.get(key)
        if kept is None or kept[0] is not self.angles or any(a is not b for a, b in zip(kept[1], inputs)):
            kept = self.derived[key] = (self.angles, inputs, make())
        return kept[2]

    @property
    def chain(self) -> ChainPositions:
        """Joint centres relative to the pelvis centre at every frame (FK of the angles, computed once)."""
        return self.memo("chain", lambda: forward_kinematics(self.target.skeleton, self.angles, self.rotations))

    @property
    def rotations(self) -> dict[str, np.ndarray]:
        """The segments' (n_frames, 3, 3) rotations at every frame (:func:`gaitexport.model.chain.chain_rotations`
        of the angles, computed once: the chain and the feet both use them)."""
        return self.memo("chain_rotations", lambda: chain_rotations(self.angles))

    @property
    def ankle_height(self) -> float:
        """The ankle's height above the ground when standing, metres: the feet's (their mean), else
        :data:`~gaitexport.model.foot.ANKLE_HEIGHT_RATIO` of the leg."""
        if self.feet:
            return float(np.mean([foot.height for foot in self.feet.values()]))
        return ANKLE_HEIGHT_RATIO * self.target.skeleton.leg_length

    def rest_root(self) -> np.ndarray:
        """(3,) pelvis centre of the rest pose (reference stance, standing on the ground)."""
        rest = forward_kinematics(self.target.skeleton, self.target.skeleton.rest_angles())
        lowest = min(rest.ankle_left[0, 2], rest.ankle_right[0, 2])
        return np.array([0.0, 0.0, self.ankle_height - lowest])


