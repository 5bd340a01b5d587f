"""The root's motion in the assets: the pelvis centre where the planted feet put it
(:mod:`gaitexport.method.contacts`), the walk started at x = 0 and its lateral sway centred; and a
loop's travel taken out.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .motion import Motion

__all__ = ["started", "in_place"]


def started(root: np.ndarray, frames_per_cycle: int) -> np.ndarray:
    """(n_frames, 3) a planned pelvis path (metres) moved to start at x = 0, its lateral sway centred on
    y = 0 over the first cycle (its first ``frames_per_cycle`` frames); heights unchanged."""
    moved = root.copy()
    moved[:, 0] -= root[0, 0]
    moved[:, 1] -= root[:frames_per_cycle, 1].mean()
    return moved


def in_place(walk: Motion) -> np.ndarray:
    """Remove the root's travel from a walk of one cycle whose last frame closes it, in place: the
    root's horizontal advance over the cycle, spread evenly in time, is taken off, so that the last
    frame equals the first (the feet then slide back under the body, as a game engine's walk cycle
    does). Returns the (n_frames, 3) travel removed, metres."""
    travel = np.zeros_like(walk.root)
    travel[:, :2] = np.outer(walk.time / walk.time[-1], walk.root[-1, :2] - walk.root[0, :2])
    walk.root = walk.root - travel
    return travel
