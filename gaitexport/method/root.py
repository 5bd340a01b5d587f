"""The root's motion: where the pelvis centre is in the world at every frame of a walk, from its
planted feet, and a loop's travel taken out.

The pelvis centre moves so that the support foot's ankle stays where it struck the ground
(:func:`root_trajectory`; both feet are planted in double support,
:func:`gaitexport.method.stance.planted_targets`): its speed varies within the cycle as in real
walking, its mean is the hypothesis's (:func:`gaitexport.method.stance.planted_timing`), and it
sways laterally over the support foot. Vertically the pelvis is as low as keeps the feet on and
above the ground (:func:`gaitexport.method.feet.root_heights`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .feet import root_heights
from .stance import events_of, in_stance

if TYPE_CHECKING:
    from .motion import Motion

__all__ = ["root_trajectory", "in_place"]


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
