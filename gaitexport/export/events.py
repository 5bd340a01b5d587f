"""The gait events of a walk: foot strike and foot off of each side, in seconds of the walk, read
from its motion as the assets write it.

A foot strikes where its lowest point (heel, ball or toe tip, the rig's joints in the world) comes
within :data:`~gaitexport.method.feet.CONTACT_HEIGHT` of the ground and leaves where it rises above
it: between the two frames where it crosses it, at the instant the walk's plan (the same motion
between the frames) does (:func:`gaitexport.method.feet.contact_events`):
every file that carries events (.sto, .c3d, the CSV's contact columns, the browser view, the record)
has the same ones, where the feet are.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..method.feet import contact_events, foot_points, toe_angles
from ..method.motion import Motion
from ..units import TIME_DECIMALS, quantised
from .rig import JOINTS, walk_world_transforms

__all__ = ["GaitEvent", "gait_events", "double_support", "SIDES", "KINDS"]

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


def gait_events(walk: Motion) -> list[GaitEvent]:
    """Every foot strike and foot off within the walk's frames, sorted by time (see the module docstring);
    found once per walk (the record and each writer of events ask for them)."""
    found = walk.memo("gait_events", lambda: tuple(_found_events(walk)), walk.root, walk.ankle_rotations,
                      walk.toe_angles, walk.plan, walk.time)
    return list(found)


def _found_events(walk: Motion) -> list[GaitEvent]:
    """:func:`gait_events`, found from the written rig's heel, ball and toe points."""
    positions = walk_world_transforms(walk)[0]
    points = {side: tuple(positions[:, JOINTS.index(next(j for j in JOINTS if j.endswith(f"/{part}{side[0].upper()}")))]
                          for part in ("Heel", "Ball", "Toe")) for side in SIDES}
    def planned(time):  # the feet between two frames, where the plan puts them (the rig's within the IK's tolerance)
        placement = walk.plan.at(time)
        return foot_points(placement, toe_angles(placement, walk.plan), walk.feet)

    return [GaitEvent(float(quantised(time, TIME_DECIMALS)), side, kind)
            for time, side, kind in contact_events(walk.time, points, planned)]


def double_support(events: list[GaitEvent], duration: float) -> list[tuple[float, float]]:
    """The intervals of the cycle (fractions of its ``duration`` from its start) with both feet on the
    ground: from each foot strike to the other foot's next foot off, those of the first cycle of
    ``events`` (one that crosses the cycle's end in two pieces)."""
    intervals = []
    for k, event in enumerate(events):
        if event.kind != "foot_strike" or event.time >= duration:
            continue
        off = next((later for later in events[k + 1:] if later.side != event.side and later.kind == "foot_off"), None)
        if off is None:
            continue
        start, end = (event.time / duration) % 1.0, (off.time / duration) % 1.0
        intervals += [(start, end)] if start <= end else [(start, 1.0), (0.0, end)]
    return sorted(intervals)
