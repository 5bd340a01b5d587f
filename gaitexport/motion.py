"""The generated walk (:class:`Motion`): retargeted poulaines, joint angles by inverse kinematics,
and the root's motion. :mod:`gaitexport.pipeline` makes it.

Root motion (what the assets animate): the pelvis centre moves so that the support foot's ankle
stays where it struck the ground (:func:`root_trajectory`; both feet are planted in double
support, :func:`gaitexport.feet.planted_targets`): its speed varies within the cycle as in real
walking, its mean is the hypothesis's (:func:`gaitexport.feet.planted_timing`), and it sways
laterally over the support foot. Vertically the lower ankle keeps its standing height above the
ground: ``pelvis_z(t) = ankle_height - min(z_left(t), z_right(t))``, with the ankle's height above
the ground 0.079 of the leg (Winter's proportions: 0.039 / 0.491 of stature).
The rest pose of the rigs is the reference stance, standing at that height.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .feet import Foot, events_of, in_stance, root_heights
from .skeleton import ChainPositions, chain_rotations, forward_kinematics

if TYPE_CHECKING:  # the types of its parts: the stages that make them import this module, not the reverse
    from .descriptor import Target
    from .ik import IKResult
    from .retarget import Hypotheses, Retargeted

__all__ = ["Motion", "root_trajectory", "in_place", "ANKLE_HEIGHT_RATIO", "DEFAULT_FPS"]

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
    feet : dict of str to Foot
        The foot segments by side ("left", "right").
    ankle_angles : (n_frames, 2) float array, radians
        ankle_angle_r and ankle_angle_l (dorsiflexion positive), from :func:`gaitexport.feet.plan_feet`.
    toe_angles : (n_frames, 2) float array, radians
        Toe extension at the ball, right and left (:func:`gaitexport.feet.toe_angles`).
    foot_pitch : (PHASE_SAMPLES,) float array, radians, or None
        The feet's pitch over the cycle from the database (:func:`gaitexport.feet.donor_pitch`).
    travel : (n_frames, 3) float array, metres, or None
        For a loop (:func:`in_place`), the root's travel removed from :attr:`root`; None otherwise.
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
    ankle_angles: np.ndarray | None = None
    toe_angles: np.ndarray | None = None
    foot_pitch: np.ndarray | None = None
    travel: np.ndarray | None = None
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
        """The segments' (n_frames, 3, 3) rotations at every frame (:func:`gaitexport.skeleton.chain_rotations`
        of the angles, computed once: the chain and the feet both use them)."""
        return self.memo("chain_rotations", lambda: chain_rotations(self.angles))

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
    """(n_frames, 3) pelvis centre in the world, metres (see the module docstring).

    Horizontally, the support foot's ankle stays where it struck: the support foot is the one in
    stance that struck last, and at its first frame in stance (both feet planted, double support)
    its ankle's place in the world is taken from the root the other foot gives. Vertically, the
    lower ankle keeps its standing height above the ground. The walk starts at x = 0, and its
    lateral sway is centred on y = 0 over the first cycle."""
    chain = walk.chain
    ankles = {"left": chain.ankle_left, "right": chain.ankle_right}
    stance = dict(zip(("left", "right"), in_stance(walk.retargeted, walk.time)))
    root = np.zeros((len(walk.time), 3))
    support = _first_support(walk, stance)
    anchor = ankles[support][0, :2].copy()
    strikes = {side: stance[side] & ~np.r_[False, stance[side][:-1]] for side in stance}  # first frames in stance
    start = 0  # the support's first frame
    for frame in np.flatnonzero(strikes["left"] | strikes["right"]).tolist():
        other = "left" if support == "right" else "right"
        if strikes[other][frame]:
            root[start:frame, :2] = anchor - ankles[support][start:frame, :2]
            position = anchor - ankles[support][frame, :2]
            support, anchor, start = other, position + ankles[other][frame, :2], frame
    root[start:, :2] = anchor - ankles[support][start:, :2]
    per_cycle = int(round(walk.retargeted.duration * walk.fps))
    root[:, 1] -= root[:per_cycle, 1].mean()
    root[:, 2] = root_heights(walk)
    return root


def _first_support(walk: Motion, stance: dict[str, np.ndarray]) -> str:
    """The support foot at the first frame: of the feet in stance, the one that struck last."""
    events = events_of(walk.retargeted)
    since = {side: (walk.time[0] - events.times(side)[0]) % events.duration for side in stance if stance[side][0]}
    return min(since, key=since.get) if since else "left"


def in_place(walk: Motion) -> np.ndarray:
    """Remove the root's travel from a walk of one cycle whose last frame closes it, in place: the
    root's horizontal advance over the cycle, spread evenly in time, is taken off, so that the last
    frame equals the first (the feet then slide back under the body, as a game engine's walk cycle
    does). Returns the (n_frames, 3) travel removed, metres."""
    travel = np.zeros_like(walk.root)
    travel[:, :2] = np.outer(walk.time / walk.time[-1], walk.root[-1, :2] - walk.root[0, :2])
    walk.root = walk.root - travel
    return travel
