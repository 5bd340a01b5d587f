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
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CaptureError
from ..io.files import read_regular_text
from ..io.numbers import parse_numbers
from ..model.rotations import named_axis_rotations
from . import check_bvh_unit
from .labels import LabelMap, resolve
from .trial import MAX_RATE, MAX_TEXT_BYTES, MIN_RATE, Trial, skeleton_joints

if TYPE_CHECKING:
    from . import ReadOptions

__all__ = ["read_trial", "BvhJoint", "read_bvh", "bvh_trial", "CMU_UNIT"]

CMU_UNIT = 0.056444
"""Metres per unit of the CMU motion capture database's BVH conversion."""
_CANDIDATE_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "CMU": CMU_UNIT}
_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
_CHANNELS = {f"{axis}{kind}" for axis in "xyz" for kind in ("position", "rotation")}
_MAX_JOINTS = 10_000
_MAX_VALUES = 10_000_000
"""Most frame values, and most (frame, joint) samples, read from one file (about 1 GB of work arrays)."""
_REEXPORT = "re-export the BVH file"


@dataclass
class BvhJoint:
    """One joint of a BVH hierarchy."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)


def _hierarchy_tokens(lines: list[str]) -> list[tuple[int, str]]:
    """(1-based line number, word) of every word before the ``MOTION`` line."""
    return [(number, word) for number, line in enumerate(lines, 1) for word in line.split()]


def _parse_hierarchy(path: Path, tokens: list[tuple[int, str]]) -> list[BvhJoint]:
    """Joints, End Sites included (with an empty name), parents before children.

    Iterative (no recursion, so any nesting depth); every brace, OFFSET and CHANNELS is checked
    against the joint it belongs to.
    """
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pending: int | None = None  # a joint named but whose "{" is still to come
    i = 1

    def fail(problem: str) -> CaptureError:
        line = tokens[min(i, len(tokens) - 1)][0]
        return CaptureError(path, f"line {line}", problem, _REEXPORT)

    while i < len(tokens):
        line, word = tokens[i]
        if word in ("ROOT", "JOINT", "End"):
            if pending is not None or i + 1 >= len(tokens) or (word == "ROOT") != (not stack):
                raise fail(f"{word} out of place")
            name = "" if word == "End" else tokens[i + 1][1]
            joints.append(BvhJoint(name, stack[-1] if stack else -1, np.zeros(3)))
            if len(joints) > _MAX_JOINTS:
                raise fail(f"more than {_MAX_JOINTS} joints")
            pending, i = len(joints) - 1, i + 2
        elif word == "{":
            if pending is None:
                raise fail("'{' without a joint")
            stack.append(pending)
            pending, i = None, i + 1
        elif word == "}":
            if not stack or pending is not None:
                raise fail("unbalanced '}'")
            stack.pop()
            i += 1
        elif word == "OFFSET" and stack and pending is None:
            words = [w for _, w in tokens[i + 1 : i + 4]]
            if len(words) != 3:
                raise fail("OFFSET needs 3 values")
            joints[stack[-1]].offset = parse_numbers(words, path, f"line {line}", CaptureError, _REEXPORT)
            i += 4
        elif word == "CHANNELS" and stack and pending is None:
            joints[stack[-1]].channels = _channels(path, line, [w for _, w in tokens[i + 1 : i + 8]])
            i += 2 + len(joints[stack[-1]].channels)
        else:
            raise fail(f"unexpected {word[:40]!r}")
    if stack or pending is not None or not joints:
        raise fail("the hierarchy ends before its last '}' (truncated or unbalanced braces)")
    return joints


def _channels(path: Path, line: int, words: list[str]) -> list[str]:
    """The channel names following ``CHANNELS``: a count (0 to 6), then that many known names."""
    count = words[0] if words else ""
    if not count.isdigit() or int(count) > 6 or len(words) < 1 + int(count):
        raise CaptureError(path, f"line {line}", f"CHANNELS count {count[:20]!r} (0 to 6 expected)",
                           _REEXPORT)
    names = words[1 : 1 + int(count)]
    unknown = [n for n in names if n.lower() not in _CHANNELS]
    if unknown:
        raise CaptureError(path, f"line {line}", f"unknown channel {unknown[0][:40]!r}",
                           "use Xposition..Zposition and Xrotation..Zrotation")
    return names


def _header_value(path: Path, rows: list[tuple[int, str]], index: int, key: str) -> str:
    """The text after ``key`` on the ``index``-th non-blank line after ``MOTION``."""
    if index >= len(rows) or not rows[index][1].startswith(key):
        line = rows[index][0] if index < len(rows) else "end"
        raise CaptureError(path, f"line {line}", f"{key!r} missing after MOTION", _REEXPORT)
    return rows[index][1][len(key) :].strip()


def _parse_motion(path: Path, lines: list[str], start: int, n_channels: int) -> tuple[np.ndarray, float]:
    """(n_frames, n_channels) values and the frame time of the lines after ``MOTION`` (index ``start``)."""
    rows = [(number, line.strip()) for number, line in enumerate(lines[start + 1 :], start + 2) if line.strip()]
    frames_text = _header_value(path, rows, 0, "Frames:")
    time_text = _header_value(path, rows, 1, "Frame Time:")
    if not frames_text.isdigit():
        raise CaptureError(path, f"line {rows[0][0]}", f"Frames: {frames_text[:40]!r} is not a count",
                           _REEXPORT)
    try:
        frame_time = float(time_text)
    except ValueError:
        frame_time = float("nan")
    if not 1.0 / MAX_RATE <= frame_time <= 1.0 / MIN_RATE:
        raise CaptureError(path, f"line {rows[1][0]}", f"Frame Time: {time_text[:40]!r} s",
                           f"give a frame time between {1 / MAX_RATE:g} and {1 / MIN_RATE:g} s")
    n_frames, rows = int(frames_text), rows[2:]
    if n_frames != len(rows):
        raise CaptureError(path, "Frames:", f"{n_frames} declared but {len(rows)} frame lines follow",
                           "re-export the BVH file (truncated?)")
    if n_channels == 0 or n_frames * n_channels > _MAX_VALUES:
        raise CaptureError(path, "MOTION", f"{n_frames} frames of {n_channels} channels",
                           f"give 1 to {_MAX_VALUES} values")
    motion = np.empty((n_frames, n_channels))
    for k, (number, line) in enumerate(rows):
        words = line.split()
        if len(words) != n_channels:
            raise CaptureError(path, f"line {number}", f"{len(words)} values, the hierarchy has {n_channels} channels",
                               _REEXPORT)
        motion[k] = parse_numbers(words, path, f"line {number}", CaptureError, _REEXPORT)
    return motion, frame_time


def read_bvh(path: str | Path) -> tuple[list[BvhJoint], np.ndarray, float]:
    """Parse a BVH file.

    Returns
    -------
    joints : list of BvhJoint
        Parents before children; End Sites are left out.
    motion : (n_frames, n_channels) float array
        The channel values, file units and degrees (all finite).
    frame_time : float
        Seconds per frame, between ``1 / MAX_RATE`` and ``1 / MIN_RATE``.

    Raises
    ------
    CaptureError
        Not a regular UTF-8 BVH file, or a hierarchy or motion section that does not parse (the
        message gives the line): unknown channels, unbalanced braces, a frame count other than the
        number of frame lines, lines of the wrong length, values that are not finite numbers.
    """
    path = Path(path)
    lines = read_regular_text(path, "a BVH file", CaptureError, MAX_TEXT_BYTES).splitlines()
    motion_line = next((k for k, line in enumerate(lines) if line.strip() == "MOTION"), len(lines))
    tokens = _hierarchy_tokens(lines[:motion_line])
    if not tokens or tokens[0][1] != "HIERARCHY":
        raise CaptureError(path, "HIERARCHY", "missing: not a BVH file", "give a BVH file")
    joints = _parse_hierarchy(path, tokens)
    if motion_line == len(lines):
        raise CaptureError(path, "MOTION", "missing (truncated file)", _REEXPORT)
    n_channels = sum(len(j.channels) for j in joints)
    motion, frame_time = _parse_motion(path, lines, motion_line, n_channels)
    if len(motion) * len(joints) > _MAX_VALUES:
        raise CaptureError(path, "MOTION", f"{len(motion)} frames of {len(joints)} joints",
                           f"give at most {_MAX_VALUES} joint samples")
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
                local_r = local_r @ named_axis_rotations(channel[0].upper(), np.radians(values))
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
    check_bvh_unit(unit)
    path = Path(path)
    joints, motion, frame_time = read_bvh(path)
    if len(motion) < 4:
        raise CaptureError(path, "MOTION", f"{len(motion)} frames, fewer than 4", "export the walk")
    found = resolve([j.name for j in joints], label_map)
    needed = [f"{j}_centre_{s}" for s in ("left", "right") for j in ("hip", "knee", "ankle")]
    missing = [key for key in needed if key not in found]
    if missing:
        names = ", ".join(j.name for j in joints)
        raise CaptureError(path, "HIERARCHY", f"no joint for {', '.join(missing)}; joints seen: {names}",
                           "add a label map with --labels FILE naming this rig's joints")
    with np.errstate(all="ignore"):
        positions = bvh_positions(joints, motion)
        by_name = {j.name: k for k, j in enumerate(joints)}
        centres = {key: positions[:, by_name[found[key]]] for key in needed}
        leg = float(np.median(np.linalg.norm(centres["hip_centre_left"] - centres["ankle_centre_left"], axis=1)))
    if not all(np.isfinite(c).all() for c in centres.values()):
        raise CaptureError(path, "MOTION", "the joint positions overflow (offsets or positions too large)",
                           _REEXPORT)
    if unit is None:
        if not leg > 0:
            raise CaptureError(path, "HIERARCHY", "the hip and ankle coincide: the unit cannot be inferred",
                               "give the unit (metres per file unit)")
        unit = min(_CANDIDATE_UNITS.values(), key=lambda u: abs(np.log(leg * u / 0.85)))
    joints, methods = skeleton_joints(
        {f"{j}_{s}": centres[f"{j}_centre_{s}"] * unit for s in ("left", "right") for j in ("hip", "knee", "ankle")},
        lambda key: f"BVH joint {found[key.replace('_', '_centre_')]}")
    return Trial(
        source=path,
        subject=path.stem,
        rate=1.0 / frame_time,
        joints=joints,
        methods=methods,
        anthropometrics={"bvh_unit": unit},
    )


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The joint centres of a BVH file (the reader of the capture table, :mod:`gaitexport.capture`)."""
    return bvh_trial(path, options.label_map, options.bvh_unit), {}
