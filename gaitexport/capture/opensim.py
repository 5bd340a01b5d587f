"""OpenSim joint-angle cycles (.mot) driven through the chain with a model's geometry (.osim).

A ``.mot`` file (header ``name``, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes|no``,
``endheader``, then a tab-separated table with a ``time`` column) holding the chain's 11
coordinates gives, through :func:`gaitexport.skeleton.forward_kinematics`, the ankle
trajectories of the walk. The segment lengths come from the model: hip centres from the
``hip_r``/``hip_l`` joints' parent offsets in the pelvis, femur length from the knee joint's
position in the femur at zero knee angle (Gait2392's knee translates along splines of the knee
angle: they are evaluated at 0 by linear interpolation of their knots), tibia length from the
``ankle`` joints' parent offsets in the tibia.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from ..errors import CaptureError
from ..skeleton import DOF_NAMES, Skeleton, forward_kinematics
from .trial import Trial

__all__ = ["read_mot", "read_osim_skeleton", "mot_trial"]


def read_mot(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """Read an OpenSim .mot/.sto table.

    Returns
    -------
    time : (n_rows,) float array, seconds
    columns : dict of str to (n_rows,) float arrays
        Coordinates in radians when the header says ``inDegrees=yes`` (converted), else as stored.
    name : str
        The header's first line.

    Raises
    ------
    CaptureError
        No ``endheader``, no ``time`` column, ragged rows or non-numeric values.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except FileNotFoundError:
        raise CaptureError(path, "-", "no such file", "check the path") from None
    except UnicodeDecodeError:
        raise CaptureError(path, "-", "not a text file", "give an OpenSim .mot file") from None
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise CaptureError(path, "endheader", "missing", "give an OpenSim .mot file with its header") from None
    header = {k.strip().lower(): v.strip() for k, _, v in (ln.partition("=") for ln in lines[:end]) if v}
    names = lines[end + 1].split()
    if "time" not in names:
        raise CaptureError(path, "time", "no time column", "export the table with its time column")
    try:
        table = np.array([[float(v) for v in line.split()] for line in lines[end + 2 :] if line.strip()])
    except ValueError as exc:
        raise CaptureError(path, "data", f"non-numeric value ({exc})", "fix or re-export the table") from None
    if table.ndim != 2 or table.shape[1] != len(names) or len(table) < 4:
        raise CaptureError(path, "data", "rows of unequal length or fewer than 4 rows", "re-export the table")
    in_degrees = header.get("indegrees", "no").lower() == "yes"
    columns = {name: table[:, i] for i, name in enumerate(names)}
    if in_degrees:
        columns = {n: (np.radians(v) if n != "time" and not n.endswith(("_tx", "_ty", "_tz")) else v)
                   for n, v in columns.items()}
    return columns["time"], columns, lines[0].strip()


def _offset_translation(joint: ElementTree.Element, frame_socket: str) -> np.ndarray:
    frame_name = joint.findtext(frame_socket, default="").strip()
    for frame in joint.iter("PhysicalOffsetFrame"):
        if frame.get("name") == frame_name:
            return np.array([float(v) for v in frame.findtext("translation", "0 0 0").split()])
    return np.zeros(3)


def _knee_translation_at_zero(joint: ElementTree.Element) -> np.ndarray:
    """Translation of a CustomJoint's child at zero coordinates (splines evaluated at 0)."""
    translation = np.zeros(3)
    for axis in joint.iter("TransformAxis"):
        if not axis.get("name", "").startswith("translation"):
            continue
        direction = np.array([float(v) for v in axis.findtext("axis", "0 0 0").split()])
        spline = axis.find(".//SimmSpline")
        constant = axis.find(".//Constant")
        if spline is not None:
            knots = np.array(spline.findtext("x").split(), dtype=float)
            values = np.array(spline.findtext("y").split(), dtype=float)
            translation += direction * float(np.interp(0.0, knots, values))
        elif constant is not None:
            translation += direction * float(constant.findtext("value", "0"))
    return translation


def read_osim_skeleton(path: str | Path) -> Skeleton:
    """The chain's geometry from an OpenSim model (Gait2392-like joint names).

    Raises
    ------
    CaptureError
        Not XML, or without the hip, knee and ankle joints of both sides.
    """
    path = Path(path)
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, FileNotFoundError, OSError) as exc:
        raise CaptureError(path, "-", f"not a readable OpenSim model ({exc})", "give the .osim file") from None
    joints = {j.get("name"): j for j in root.iter() if j.get("name") and j.find("socket_parent_frame") is not None}
    needed = [f"{j}_{s}" for j in ("hip", "knee", "ankle") for s in ("r", "l")]
    missing = [name for name in needed if name not in joints]
    if missing:
        raise CaptureError(path, "JointSet", f"no joint {', '.join(missing)}", "use a Gait2392-like model")
    hips = {s: _offset_translation(joints[f"hip_{s}"], "socket_parent_frame") for s in ("r", "l")}
    femur = {s: float(np.linalg.norm(_knee_translation_at_zero(joints[f"knee_{s}"])
                                     + _offset_translation(joints[f"knee_{s}"], "socket_parent_frame")))
             for s in ("r", "l")}
    tibia = {s: float(np.linalg.norm(_offset_translation(joints[f"ankle_{s}"], "socket_parent_frame")))
             for s in ("r", "l")}
    return Skeleton(
        femur_left=femur["l"],
        femur_right=femur["r"],
        tibia_left=tibia["l"],
        tibia_right=tibia["r"],
        hip_spacing=float(np.linalg.norm(hips["r"] - hips["l"])),
        name=root.find("Model").get("name", path.stem) if root.find("Model") is not None else path.stem,
    )


def mot_trial(mot_path: str | Path, skeleton: Skeleton, subject: str | None = None) -> Trial:
    """Joint centres of an OpenSim joint-angle cycle, by forward kinematics through the chain.

    Parameters
    ----------
    mot_path : str or Path
    skeleton : Skeleton
        The model's geometry (:func:`read_osim_skeleton`).
    subject : str, optional
        Defaults to the file's stem.

    Returns
    -------
    Trial
        Periodic (one cycle), in the internal axes (x forward, z up), pelvis centre at the origin.
    """
    mot_path = Path(mot_path)
    time, columns, _ = read_mot(mot_path)
    missing = [name for name in DOF_NAMES if name not in columns]
    if missing:
        raise CaptureError(mot_path, "columns", f"no {', '.join(missing)}", "export all 11 chain coordinates")
    angles = np.stack([columns[name] for name in DOF_NAMES], axis=1)
    steps = np.diff(time)
    if np.any(steps <= 0):
        raise CaptureError(mot_path, "time", "not strictly increasing", "fix the time column")
    rate = 1.0 / float(np.median(steps))
    if not np.allclose(steps, 1.0 / rate, rtol=1e-3):
        uniform = np.arange(time[0], time[-1] + 0.5 / rate, 1.0 / rate)
        angles = np.stack([np.interp(uniform, time, a) for a in angles.T], axis=1)
    chain = forward_kinematics(skeleton, angles)
    joints = {"pelvis": np.zeros_like(chain.hip_left)}
    for side in ("left", "right"):
        for joint in ("hip", "knee", "ankle"):
            joints[f"{joint}_{side}"] = getattr(chain, f"{joint}_{side}")
    method = f"forward kinematics of the .mot angles through the chain ({skeleton.name} geometry)"
    return Trial(
        source=mot_path,
        subject=subject or mot_path.stem,
        rate=rate,
        joints=joints,
        methods={name: method for name in joints},
        up=np.array([0.0, 0.0, 1.0]),
        forward=np.array([1.0, 0.0, 0.0]),
        periodic=True,
    )

