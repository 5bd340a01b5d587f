"""The gait events of a walk: foot strike and foot off of each side, in seconds of the walk.

They come from the double-support phases the retargeting reports (``Retargeted.double_support``:
intervals of the left cycle's phase, the fraction of the cycle from its start, that is of the
walk's time over the cycle's duration, with both feet in support; the x walk's foot strike and
foot off, mirrored half a cycle later for the other side). Each interval begins when one foot
strikes and ends when the other comes off; the striking foot is the one in front (the larger x
relative to the pelvis) at that instant. A walk without double support (support shorter than half
a cycle) has no event that this method can place, and none is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..method.motion import Motion

__all__ = ["GaitEvent", "gait_events", "SIDES", "KINDS"]

SIDES = ("left", "right")
KINDS = ("foot_strike", "foot_off")


@dataclass(frozen=True)
class GaitEvent:
    """One gait event.

    Attributes
    ----------
    time : float
        Seconds from the walk's first frame.
    side : {"left", "right"}
    kind : {"foot_strike", "foot_off"}
    """

    time: float
    side: str
    kind: str


def _intervals(double_support: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The double-support intervals as (start, end) phases, end > start, an interval across the
    cycle's end (reported as two pieces, one ending at 1 and one starting at 0) joined."""
    pieces = sorted((float(a), float(b)) for a, b in double_support)
    if len(pieces) > 1 and pieces[0][0] <= 0.0 and pieces[-1][1] >= 1.0:
        first, last = pieces.pop(0), pieces.pop()
        pieces.append((last[0], first[1] + 1.0))
    return pieces


def gait_events(walk: Motion) -> list[GaitEvent]:
    """Every foot strike and foot off within the walk's frames, sorted by time (see the module docstring)."""
    result = walk.retargeted
    duration, end = result.duration, float(walk.time[-1])
    events = []
    for start, stop in _intervals(result.double_support):
        left, right = result.ankles_at(np.array([start * duration]))
        striking = "left" if left[0, 0] >= right[0, 0] else "right"
        other = "right" if striking == "left" else "left"
        for cycle in range(-1, walk.cycles + 1):
            for phase, side, kind in ((start, striking, "foot_strike"), (stop, other, "foot_off")):
                time = (cycle + phase) * duration
                if 0.0 <= time <= end + 1e-9:
                    events.append(GaitEvent(min(time, end), side, kind))
    return sorted(events, key=lambda e: (e.time, e.side, e.kind))
