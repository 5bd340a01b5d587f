"""BVH motion files (the animators' format): hierarchy, channels, forward kinematics.

Each joint has an ``OFFSET`` from its parent (in the file's unit) and ``CHANNELS`` applied in the
order declared: position channels translate, and rotation channels compose as
``R = R_c1 @ R_c2 @ R_c3`` (``CHANNELS 3 Zrotation Xrotation Yrotation`` is Rz Rx Ry), in degrees.
A joint's origin is its centre: the thigh joint's origin is the hip, the shin's the knee, the
foot's the ankle (the effector). Joints are found by name through the ``bvh`` label map.

The file does not state its unit. ``unit`` gives it (metres per file unit; the CMU database's
BVH files use 0.056444); without it the unit is inferred from the leg's length: the one among
metres, centimetres, millimetres, inches and the CMU unit that makes hip-to-ankle closest to
0.85 m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CaptureError
from .labels import LabelMap, resolve
from .trial import JOINTS, Trial

__all__ = ["BvhJoint", "read_bvh", "bvh_trial", "CMU_UNIT"]

CMU_UNIT = 0.056444
"""Metres per unit of the CMU motion capture database's BVH conversion."""
_CANDIDATE_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "CMU": CMU_UNIT}
_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


@dataclass
class BvhJoint:
    """One joint of a BVH hierarchy."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)


def _rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    angle = np.radians(degrees)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((len(angle), 3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    out[:, k, k] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


def read_bvh(path: str | Path) -> tuple[list[BvhJoint], np.ndarray, float]:
    """Parse a BVH file.

    Returns
    -------
    joints : list of BvhJoint
        Parents before children; End Sites are left out.
    motion : (n_frames, n_channels) float array
        The channel values, file units and degrees.
    frame_time : float
        Seconds per frame.

    Raises
    ------
    CaptureError
        Not a BVH file, or a hierarchy or motion section that does not parse.
    """
    path = Path(path)
    try:
        tokens = path.read_text(encoding="utf-8").split()
    except FileNotFoundError:
        raise CaptureError(path, "-", "no such file", "check the path") from None
    except UnicodeDecodeError:
        raise CaptureError(path, "-", "not a text file", "give a BVH file") from None
    if not tokens or tokens[0] != "HIERARCHY":
        raise CaptureError(path, "HIERARCHY", "missing: not a BVH file", "give a BVH file")
    joints: list[BvhJoint] = []
    stack: list[int] = []
    i = 1
    try:
        while tokens[i] != "MOTION":
            word = tokens[i]
            if word in ("ROOT", "JOINT"):
                joints.append(BvhJoint(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3)))
                i += 2
            elif word == "End":
                joints.append(BvhJoint("", stack[-1], np.zeros(3)))
                i += 2
            elif word == "{":
                stack.append(len(joints) - 1)
                i += 1
            elif word == "}":
                stack.pop()
                i += 1
            elif word == "OFFSET":
                joints[stack[-1]].offset = np.array([float(v) for v in tokens[i + 1 : i + 4]])
                i += 4
            elif word == "CHANNELS":
                count = int(tokens[i + 1])
                joints[stack[-1]].channels = tokens[i + 2 : i + 2 + count]
                i += 2 + count
            else:
                raise ValueError(f"unexpected {word!r}")
        n_frames = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        n_channels = sum(len(j.channels) for j in joints)
        values = np.array(tokens[i + 6 :], dtype=float)
        motion = values[: n_frames * n_channels].reshape(n_frames, n_channels)
    except (IndexError, ValueError) as exc:
        raise CaptureError(path, "HIERARCHY/MOTION", f"does not parse ({exc})", "re-export the BVH file") from None
    # Drop End Sites, remapping parents.
    keep = [k for k, j in enumerate(joints) if j.name]
    index = {old: new for new, old in enumerate(keep)}
    kept = [BvhJoint(joints[k].name, index.get(joints[k].parent, -1), joints[k].offset, joints[k].channels) for k in keep]
    return kept, motion, frame_time


def bvh_positions(joints: list[BvhJoint], motion: np.ndarray) -> np.ndarray:
    """Global joint positions by forward kinematics.

    Returns
    -------
    (n_frames, n_joints, 3) float array, file units.
    """
    n_frames = len(motion)
    positions = np.zeros((n_frames, len(joints), 3))
    rotations = np.zeros((n_frames, len(joints), 3, 3))
    column = 0
    for k, joint in enumerate(joints):
        local_t = np.tile(joint.offset, (n_frames, 1))
        local_r = np.tile(np.eye(3), (n_frames, 1, 1))
        for channel in joint.channels:
            values = motion[:, column]
            column += 1
            if channel.endswith("position"):
                local_t = local_t + values[:, None] * _AXES[channel[0].upper()]
            else:
                local_r = local_r @ _rotation(channel[0].upper(), values)
        if joint.parent < 0:
            positions[:, k], rotations[:, k] = local_t, local_r
        else:
            parent_r = rotations[:, joint.parent]
            positions[:, k] = positions[:, joint.parent] + np.einsum("nij,nj->ni", parent_r, local_t)
            rotations[:, k] = parent_r @ local_r
    return positions


def bvh_trial(path: str | Path, label_map: LabelMap, unit: float | None = None) -> Trial:
    """Joint centres of a BVH walk.

    Parameters
    ----------
    path : str or Path
    label_map : LabelMap
        Names of the hip, knee and ankle joints (the built-in ``bvh`` map covers CMU and Mixamo).
    unit : float, optional
        Metres per file unit; inferred from the leg length when None.

    Returns
    -------
    Trial
        In the file's axes (the vertical is detected, usually +Y), metres.
    """
    path = Path(path)
    joints, motion, frame_time = read_bvh(path)
    if frame_time <= 0 or len(motion) < 4:
        raise CaptureError(path, "MOTION", "fewer than 4 frames or a non-positive frame time", "export the walk")
    found = resolve([j.name for j in joints], label_map)
    needed = [f"{j}_centre_{s}" for s in ("left", "right") for j in ("hip", "knee", "ankle")]
    missing = [key for key in needed if key not in found]
    if missing:
        names = ", ".join(j.name for j in joints)
        raise CaptureError(path, "HIERARCHY", f"no joint for {', '.join(missing)}; joints seen: {names}",
                           "add a label map with --labels FILE naming this rig's joints")
    positions = bvh_positions(joints, motion)
    by_name = {j.name: k for k, j in enumerate(joints)}
    centres = {key: positions[:, by_name[found[key]]] for key in needed}
    if unit is None:
        leg = np.median(np.linalg.norm(centres["hip_centre_left"] - centres["ankle_centre_left"], axis=1))
        unit = min(_CANDIDATE_UNITS.values(), key=lambda u: abs(np.log(leg * u / 0.85)))
    result = {}
    for side in ("left", "right"):
        for joint in ("hip", "knee", "ankle"):
            result[f"{joint}_{side}"] = centres[f"{joint}_centre_{side}"] * unit
    result["pelvis"] = 0.5 * (result["hip_left"] + result["hip_right"])
    methods = {key: f"BVH joint {found[key.replace('_', '_centre_')]}" for key in result if key != "pelvis"}
    methods["pelvis"] = "mid-point of the hip joints"
    return Trial(
        source=path,
        subject=path.stem,
        rate=1.0 / frame_time,
        joints={key: result[key] for key in JOINTS},
        methods=methods,
        anthropometrics={"bvh_unit": unit},
    )
