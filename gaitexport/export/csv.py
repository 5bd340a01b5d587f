"""Tables of a walk (.csv): every frame, and one cycle time-normalised.

``.csv``: time (s), the 11 angles and the two ankle angles (deg), the knee in clinical signs, the
feet's contacts, and the positions (m) in one frame, the world's (x forward, y left, z up, ground at
z = 0; named ``_world`` in every position column): the root (the pelvis centre), both ankles, and
the heels, balls and toe tips. ``_cycle.csv``: one cycle from the right foot's strike at
:data:`CYCLE_POINTS` points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.numbers import format_number
from ..io.writing import atomic_write_text
from ..method.motion import Motion
from ..model.chain import DOF_NAMES
from .rig import JOINTS, walk_world_transforms

__all__ = ["write_csv", "write_cycle_csv", "CYCLE_POINTS"]


def _contacts(walk: Motion) -> dict[str, np.ndarray]:
    """``left_contact``, ``right_contact``: (n_frames,) 1 from a foot's strike to its foot off, 0 in swing
    (from :func:`gaitexport.export.events.gait_events`; the exact times are in the .sto and the C3D)."""
    from .events import gait_events

    events = gait_events(walk)
    columns = {}
    for side in ("left", "right"):
        own = [event for event in events if event.side == side]
        state = np.full(len(walk.time), 0.0 if own and own[0].kind == "foot_strike" else 1.0)
        for event in own:
            state[walk.time >= event.time] = 1.0 if event.kind == "foot_strike" else 0.0
        columns[f"{side}_contact"] = state
    return columns


def _world_positions(walk: Motion) -> dict[str, np.ndarray]:
    """``<point>_world_<axis>_m``: (n_frames,) the root (the pelvis centre), the ankles, heels, balls and
    toe tips in the world, metres (the rig's joints, :func:`gaitexport.export.rig.world_positions`)."""
    positions = walk_world_transforms(walk)[0]
    points = {"root": "Pelvis", **{f"{point}_{side}": f"{point.title()}{side[0].upper()}" for side in ("left", "right")
                                  for point in ("ankle", "heel", "ball", "toe")}}
    columns = {}
    for name, joint in points.items():
        index = next(k for k, path in enumerate(JOINTS) if path.rsplit("/", 1)[-1] == joint)
        for axis, letter in enumerate("xyz"):
            columns[f"{name}_world_{letter}_m"] = positions[:, index, axis]
    return columns


def write_csv(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write time, angles (the chain's signs, and the knee's in clinical signs), foot contacts, and the root,
    ankles, heels, balls and toes in the world as CSV (units, frames and sign conventions in the headers),
    atomically; the file written."""
    columns = {"time_s": walk.time}
    for index, name in enumerate(DOF_NAMES):
        columns[f"{name}_deg"] = np.degrees(walk.angles[:, index])
    for index, name in enumerate(("ankle_angle_r", "ankle_angle_l")):
        columns[f"{name}_deg"] = np.degrees(walk.ankle_angles[:, index])
    for side in ("r", "l"):  # clinical (ISB) signs: knee flexion positive, as gait reports plot it
        columns[f"knee_flexion_{side}_clinical_deg"] = -np.degrees(walk.angles[:, DOF_NAMES.index(f"knee_angle_{side}")])
    columns.update(_contacts(walk))
    columns.update(_world_positions(walk))
    lines = [",".join(columns)]
    lines += [",".join(format_number(columns[key][k]) for key in columns) for k in range(len(walk.time))]
    return [atomic_write_text(path, "\n".join(lines) + "\n")]


CYCLE_POINTS = 101
"""Points of a time-normalised cycle, as gait laboratories report it (0 to 100 % by 1 %)."""


def write_cycle_csv(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write one gait cycle time-normalised to :data:`CYCLE_POINTS` points from the right foot's strike
    (``<stem>.csv`` of the ``cycle`` format: ``<stem>_cycle.csv``), solved at those phases (not
    interpolated between frames), angles in the chain's and in clinical signs; the file written."""
    from .plots import sample_cycle

    curves = sample_cycle(walk, CYCLE_POINTS)
    columns = {"cycle_pct": curves.percent, "time_s": curves.time}
    for name in DOF_NAMES:
        columns[f"{name}_deg"] = curves.column(name)
    for side in ("r", "l"):
        columns[f"knee_flexion_{side}_clinical_deg"] = curves.column(f"knee_flexion_{side}")
        columns[f"ankle_angle_{side}_deg"] = curves.column(f"ankle_angle_{side}")
    events = ", ".join(f"{side} {kind.replace('_', ' ')} {pct:.1f} %" for (side, kind), pct in sorted(curves.events.items()))
    lines = [f"# one cycle from the right foot strike, {CYCLE_POINTS} points; events: {events}", ",".join(columns)]
    lines += [",".join(format_number(columns[key][k]) for key in columns) for k in range(len(curves.percent))]
    path = Path(path)
    return [atomic_write_text(path.with_name(f"{path.stem}_cycle.csv"), "\n".join(lines) + "\n")]
