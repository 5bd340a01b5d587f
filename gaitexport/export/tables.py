"""Joint-angle tables: OpenSim .mot and .csv.

``.mot``: OpenSim's header (name, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes``,
``endheader``), then tab-separated ``time``, the 11 coordinates under OpenSim's names in degrees,
``ankle_angle_r`` and ``ankle_angle_l`` (degrees, dorsiflexion positive), and the pelvis
translations ``pelvis_tx``/``ty``/``tz`` in metres in OpenSim's axes (X forward, Y up, Z right)
of Gait2392's pelvis origin, which lies :data:`GAIT2392_PELVIS_ORIGIN` (a proportion of the leg)
from the hip centres' mid-point in the pelvis's frame. ``.csv``: time (s), the 11 angles and the
two ankle angles (deg), the root (m), both ankles relative to the pelvis centre (m), and the heels,
balls and toe tips in the world (m), internal axes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..motion import Motion
from ..skeleton import DOF_NAMES
from ..writing import atomic_write_text
from .rig import JOINTS, joint_local_transforms, world_positions

__all__ = ["write_mot", "write_csv", "write_cycle_csv", "CYCLE_POINTS", "GAIT2392_PELVIS_ORIGIN", "pelvis_origin"]

GAIT2392_PELVIS_ORIGIN = np.array([0.0707, 0.0, 0.0661]) / 0.8259
"""Gait2392's pelvis origin from the mid-point of its hip centres, in the pelvis's frame (internal
axes: x forward, z up), per metre of leg (femur + tibia): the hips sit at (-0.0707, -0.0661,
+/-0.0835) m in its pelvis (gait2392_millard2012muscle.osim, ``hip_r``/``hip_l`` parent frames),
on legs of 0.3959 + 0.43 m."""


def _number(value: float) -> str:
    """8 decimals, trailing zeros dropped; a value that rounds to zero is "0" (never "-0": its sign is
    round-off, which another processor's kernels may give the other way)."""
    value = round(value, 8) + 0.0
    return f"{value:.8f}".rstrip("0").rstrip(".") if value != 0 else "0"


def pelvis_origin(walk: Motion) -> np.ndarray:
    """(n_frames, 3) world position of Gait2392's pelvis origin for the walk (scaled to its leg), metres,
    internal axes."""
    pelvis = joint_local_transforms(walk)[1][:, 0]
    return walk.root + pelvis @ (GAIT2392_PELVIS_ORIGIN * walk.target.skeleton.leg_length)


def write_mot(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write the joint angles as an OpenSim .mot file, atomically; the file written."""
    path = Path(path)
    origin = pelvis_origin(walk)
    translations = np.stack([origin[:, 0], origin[:, 2], -origin[:, 1]], axis=1)
    table = np.column_stack([walk.time, np.degrees(walk.angles), np.degrees(walk.ankle_angles), translations])
    names = ["time", *DOF_NAMES, "ankle_angle_r", "ankle_angle_l", "pelvis_tx", "pelvis_ty", "pelvis_tz"]
    out = io.StringIO()
    out.write(f"{path.stem}\nversion=1\nnRows={len(table)}\nnColumns={len(names)}\ninDegrees=yes\nendheader\n")
    out.write("\t".join(names) + "\n")
    for row in table:
        out.write("\t".join(_number(v) for v in row) + "\n")
    from .osim import write_osim  # the model the motion animates, and the gait events beside it

    return [atomic_write_text(path, out.getvalue()), *write_osim(walk, record, path.with_suffix(".osim"))]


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


def write_csv(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write time, angles (the chain's signs, and the knee's in clinical signs), foot contacts, root, ankles,
    heels and toes as CSV (units and sign conventions in the headers), atomically; the file written."""
    chain = walk.chain
    columns = {"time_s": walk.time}
    for index, name in enumerate(DOF_NAMES):
        columns[f"{name}_deg"] = np.degrees(walk.angles[:, index])
    for index, name in enumerate(("ankle_angle_r", "ankle_angle_l")):
        columns[f"{name}_deg"] = np.degrees(walk.ankle_angles[:, index])
    for side in ("r", "l"):  # clinical (ISB) signs: knee flexion positive, as gait reports plot it
        columns[f"knee_flexion_{side}_clinical_deg"] = -np.degrees(walk.angles[:, DOF_NAMES.index(f"knee_angle_{side}")])
    columns.update(_contacts(walk))
    for axis, name in enumerate("xyz"):
        columns[f"root_{name}_m"] = walk.root[:, axis]
    for side in ("left", "right"):
        ankle = getattr(chain, f"ankle_{side}")
        for axis, name in enumerate("xyz"):
            columns[f"ankle_{side}_{name}_m"] = ankle[:, axis]
    positions = world_positions(*joint_local_transforms(walk))
    for side, letter in (("left", "L"), ("right", "R")):
        for point in ("heel", "ball", "toe"):
            index = next(k for k, joint in enumerate(JOINTS) if joint.endswith(f"/{point.title()}{letter}"))
            for axis, name in enumerate("xyz"):
                columns[f"{point}_{side}_{name}_m"] = positions[:, index, axis]
    lines = [",".join(columns)]
    lines += [",".join(_number(columns[key][k]) for key in columns) for k in range(len(walk.time))]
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
    lines += [",".join(_number(columns[key][k]) for key in columns) for k in range(len(curves.percent))]
    path = Path(path)
    return [atomic_write_text(path.with_name(f"{path.stem}_cycle.csv"), "\n".join(lines) + "\n")]
