"""OpenSim joint-angle cycles (.mot) driven through the chain with a model's geometry (.osim).

A ``.mot`` file (header ``name``, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes|no``,
``endheader``, then a tab-separated table with a ``time`` column) holding the chain's 11
coordinates gives, through :func:`gaitexport.model.chain.forward_kinematics`, the ankle
trajectories of the walk. The segment lengths come from the model: hip centres from the
``hip_r``/``hip_l`` joints' parent offsets in the pelvis, femur length from the knee joint's
position in the femur at zero knee angle (Gait2392's knee translates along splines of the knee
angle: they are evaluated at 0 by linear interpolation of their knots), tibia length from the
``ankle`` joints' parent offsets in the tibia.

Timing: a table with the pelvis's recorded translation (``pelvis_tx``, ``pelvis_tz``) moves the
pelvis over the ground, so that its speed is measured (distance travelled over the cycle's
duration); a table without it (the OpenSim tutorial cycles, time-normalised to 1.000 s) keeps the
pelvis in place, and its timing is nominal (:mod:`gaitexport.capture.cycles`).

What a table holds, from its columns and its motion:

* a table without ``pelvis_tx`` is one time-normalised gait cycle that wraps around (the OpenSim
  tutorial's cycles): ``periodic``;
* a table with it whose ankles swing at most once each is one measured stride of one side, from its
  foot strike to its next (the predictcpgait tables): ``stride_side``, the side the stem names
  (``_l_cycle1``, ``_r_cycle2``), else the side whose ankle is the farther ahead of the pelvis at the
  first row (the striking foot); its table need not close (:mod:`gaitexport.capture.cycles`);
* a table with it and two swings of an ankle or more is an ordinary trial (OpenSim's inverse
  kinematics of an overground walk, the KU Leuven children's): its cycles run from point 1 to point
  1 as a marker trial's, its walking direction found from its travel.

The sagittal angles the table gives are kept as the trial's signals (:mod:`gaitexport.capture.angles`):
hip ``pelvis_tilt + hip_flexion_<s>``, knee ``-knee_angle_<s>``, ankle ``ankle_angle_<s>``; the
arms' ``arm_flex_<s>`` and ``elbow_flex_<s>`` unless they are constant (a locked coordinate, as in
the 31-coordinate tables of the KU Leuven children, is not a measurement).

Subject: a file's stem without a trailing ``_<side>_cycle<N>`` or ``_cycle<N>`` (the predictcpgait
files ``cp_child1_l_cycle1.mot`` ... are the cycles of one child, ``cp_child1``) and without a
trailing trial number ``_<N>`` (``CP_SMALLL_IK_pre_1.mot`` and ``_2`` are one child's trials,
``CP_SMALLL_IK_pre``).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CaptureError, InputError, SkeletonError
from ..io.files import read_regular_text
from ..io.osim import read_osim_joints, spatial_transform
from ..model.chain import DOF_NAMES, Skeleton, forward_kinematics
from .trial import MAX_RATE, MAX_TEXT_BYTES, MIN_RATE, Trial

if TYPE_CHECKING:
    from . import ReadOptions

__all__ = ["read_trial", "read_mot", "read_osim_skeleton", "mot_trial"]

_MAX_SAMPLES = 1_000_000
"""Most samples of a resampled .mot cycle (2.8 hours at 100 Hz)."""
_CYCLE_SUFFIX = re.compile(r"(_(l|r|left|right))?_cycle\d+$|_\d+$", re.IGNORECASE)
"""The part of a table's stem that numbers the cycle or the trial, not the person."""
_SIDE_IN_STEM = re.compile(r"_(l|r|left|right)_cycle\d+$", re.IGNORECASE)
_LOCKED = 1e-9
"""Range (radians) under which a coordinate is constant: locked in the model, not measured."""


def _table(path: Path, lines: list[str], first: int, names: list[str]) -> np.ndarray:
    """(n_rows, n_columns) floats of the non-blank lines from index ``first``; errors name line and column."""
    rows = [(number, line.split()) for number, line in enumerate(lines[first:], first + 1) if line.strip()]
    table = np.empty((len(rows), len(names)))
    for k, (number, words) in enumerate(rows):
        if len(words) != len(names):
            raise CaptureError(path, f"line {number}", f"{len(words)} values for {len(names)} columns",
                               "re-export the table")
        for column, word in enumerate(words):
            try:
                table[k, column] = float(word)
            except ValueError:
                raise CaptureError(path, f"line {number}, column {names[column][:40]}",
                                   f"{word[:40]!r} is not a number", "fix or re-export the table") from None
    return table


def read_mot(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """Read an OpenSim .mot/.sto table.

    ``nRows`` is not trusted (OpenSim's own crouch files declare 120 rows and hold 101); a
    ``nColumns`` other than the number of column names is refused.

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
        Not a regular UTF-8 file, no ``endheader``, no ``time`` column, a wrong ``nColumns``,
        ragged rows or non-numeric values (the line and column are named).
    """
    path = Path(path)
    lines = read_regular_text(path, "an OpenSim .mot file", CaptureError, MAX_TEXT_BYTES).splitlines()
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
    if end is None:
        raise CaptureError(path, "endheader", "missing", "give an OpenSim .mot file with its header")
    header = {k.strip().lower(): v.strip() for k, _, v in (ln.partition("=") for ln in lines[:end]) if v}
    names = lines[end + 1].split() if end + 1 < len(lines) else []
    if "time" not in names:
        raise CaptureError(path, "time", "no time column", "export the table with its time column")
    declared = header.get("ncolumns", str(len(names)))
    if declared != str(len(names)):
        raise CaptureError(path, "nColumns", f"{declared[:40]!r} declared, {len(names)} column names",
                           "fix the header or re-export the table")
    table = _table(path, lines, end + 2, names)
    if len(table) < 4:
        raise CaptureError(path, "data", f"{len(table)} rows, fewer than 4", "re-export the table")
    in_degrees = header.get("indegrees", "no").lower() == "yes"
    columns = {name: table[:, i] for i, name in enumerate(names)}
    if in_degrees:
        columns = {n: (np.radians(v) if n != "time" and not n.endswith(("_tx", "_ty", "_tz")) else v)
                   for n, v in columns.items()}
    return columns["time"], columns, lines[0].strip()


def _translation_at_zero(source: str, joint: ElementTree.Element) -> np.ndarray:
    """(3,) translation of a joint's child frame in its parent frame at zero coordinates, metres (splines
    interpolated linearly between their knots)."""
    return spatial_transform(source, joint, {}, CaptureError, linear_splines=True)[:3, 3]


def read_osim_skeleton(path: str | Path) -> Skeleton:
    """The chain's geometry from an OpenSim model (Gait2392-like joint names).

    Raises
    ------
    CaptureError
        Not a regular UTF-8 XML file, a document type declaration, not an OpenSim model
        (``OpenSimDocument/Model``), without the hip, knee and ankle joints of both sides, or
        values of the joints that are missing, not numbers, not finite or not bounded (the element
        is named).
    """
    path = Path(path)
    model = read_osim_joints(path, CaptureError)
    needed = [f"{j}_{s}" for j in ("hip", "knee", "ankle") for s in ("r", "l")]
    missing = [name for name in needed if name not in model.joints]
    if missing:
        raise CaptureError(path, "JointSet", f"no joint {', '.join(missing)}", "use a Gait2392-like model")
    joints = model.joints
    hips = {s: joints[f"hip_{s}"].parent_offset[:3, 3] for s in ("r", "l")}
    femur = {s: float(np.linalg.norm(_translation_at_zero(model.source, joints[f"knee_{s}"].element)
                                     + joints[f"knee_{s}"].parent_offset[:3, 3]))
             for s in ("r", "l")}
    tibia = {s: float(np.linalg.norm(joints[f"ankle_{s}"].parent_offset[:3, 3])) for s in ("r", "l")}
    try:
        return Skeleton(
            femur_left=femur["l"],
            femur_right=femur["r"],
            tibia_left=tibia["l"],
            tibia_right=tibia["r"],
            hip_spacing=float(np.linalg.norm(hips["r"] - hips["l"])),
            name=model.name,
        )
    except SkeletonError as exc:
        raise CaptureError(path, f"JointSet ({exc.field})", exc.problem, "fix the model's joint offsets") from None


def _time_steps(path: Path, time: np.ndarray) -> tuple[np.ndarray, float]:
    """The steps of a finite, strictly increasing time column and its rate, with a bounded resampling.

    Raises
    ------
    CaptureError
        A time that is not finite or not strictly increasing, a rate outside [MIN_RATE, MAX_RATE],
        or a span that resampling at the median step would turn into more than _MAX_SAMPLES samples.
    """
    if not np.all(np.isfinite(time)):
        raise CaptureError(path, "time", "a time is not finite", "fix the time column")
    with np.errstate(all="ignore"):
        steps = np.diff(time)
    if not np.all(np.isfinite(steps)) or np.any(steps <= 0):
        raise CaptureError(path, "time", "not strictly increasing", "fix the time column")
    step = float(np.median(steps))
    span = float(time[-1] - time[0])
    if not 1.0 / MAX_RATE <= step <= 1.0 / MIN_RATE:
        raise CaptureError(path, "time", f"a median step of {step:g} s",
                           f"give steps between {1 / MAX_RATE:g} and {1 / MIN_RATE:g} s")
    if span / step > _MAX_SAMPLES:
        raise CaptureError(path, "time", f"{span:g} s at steps of {step:g} s would be {span / step:.3g} samples",
                           f"give at most {_MAX_SAMPLES} samples")
    return steps, 1.0 / step


def subject_of(path: Path) -> str:
    """The subject of a table: its stem without the cycle's or the trial's number (``cp_child1_l_cycle1``
    -> ``cp_child1``, ``CP_SMALLL_IK_pre_2`` -> ``CP_SMALLL_IK_pre``)."""
    return _CYCLE_SUFFIX.sub("", path.stem) or path.stem


def _signals(columns: dict[str, np.ndarray], side: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The sagittal angles a table gives for one side (:mod:`gaitexport.capture.angles`' signs) and
    where they come from."""
    s = side[0]
    signals, sources = {}, {}
    if f"hip_flexion_{s}" in columns and "pelvis_tilt" in columns:
        signals[f"hip_{side}"] = columns["pelvis_tilt"] + columns[f"hip_flexion_{s}"]
    if f"knee_angle_{s}" in columns:
        signals[f"knee_{side}"] = -columns[f"knee_angle_{s}"]
    if f"ankle_angle_{s}" in columns:
        signals[f"ankle_{side}"] = columns[f"ankle_angle_{s}"]
    sources[f"angles_{side}"] = (f"the .mot's coordinates (pelvis_tilt + hip_flexion_{s}, -knee_angle_{s}, "
                                 f"ankle_angle_{s}; Gait2392's signs)")
    arms = {f"shoulder_{side}": f"arm_flex_{s}", f"elbow_{side}": f"elbow_flex_{s}"}
    if all(name in columns and np.ptp(columns[name]) > _LOCKED for name in arms.values()):
        signals.update((key, columns[name]) for key, name in arms.items())
        sources[f"arms_{side}"] = f"the .mot's coordinates (arm_flex_{s}, elbow_flex_{s})"
    return signals, sources


def _holds_strides(joints: dict[str, np.ndarray], rate: float) -> bool:
    """Whether an ankle swings twice or more relative to the pelvis (a trial, not one stride)."""
    from .cycles import swing_peaks

    for side in ("left", "right"):
        relative = joints[f"ankle_{side}"] - joints["pelvis"]
        if len(swing_peaks(relative[:, 0], relative[:, 2], rate)) >= 2:
            return True
    return False


def _stride_side(path: Path, joints: dict[str, np.ndarray]) -> str:
    """The side a one-stride table is the stride of: named by the stem, else the ankle ahead at the first row."""
    named = _SIDE_IN_STEM.search(path.stem)
    if named:
        return "left" if named.group(1).lower().startswith("l") else "right"
    ahead = {side: (joints[f"ankle_{side}"][0] - joints["pelvis"][0])[0] for side in ("left", "right")}
    return max(ahead, key=ahead.get)


def _root_travel(columns: dict[str, np.ndarray], n_rows: int) -> np.ndarray:
    """The pelvis's recorded horizontal translation from the first row, internal axes: (n_rows, 3), metres.

    Zero without ``pelvis_tx`` (a time-normalised table whose pelvis stays in place); OpenSim's z
    (right) is the internal -y.
    """
    travel = np.zeros((n_rows, 3))
    if "pelvis_tx" in columns:
        travel[:, 0] = columns["pelvis_tx"] - columns["pelvis_tx"][0]
        if "pelvis_tz" in columns:
            travel[:, 1] = -(columns["pelvis_tz"] - columns["pelvis_tz"][0])
    return travel


def mot_trial(mot_path: str | Path, skeleton: Skeleton, subject: str | None = None) -> Trial:
    """Joint centres of an OpenSim joint-angle cycle, by forward kinematics through the chain.

    Parameters
    ----------
    mot_path : str or Path
    skeleton : Skeleton
        The model's geometry (:func:`read_osim_skeleton`).
    subject : str, optional
        Defaults to :func:`subject_of` the file.

    Returns
    -------
    Trial
        In the internal axes (x forward, y left, z up), the pelvis centre at the origin at the first
        sample and moved by the table's ``pelvis_tx`` (forward) and ``pelvis_tz`` (right in OpenSim's
        axes) when it has them; periodic, one stride of a side, or a trial (the module's docstring).
    """
    mot_path = Path(mot_path)
    time, columns, _ = read_mot(mot_path)
    missing = [name for name in DOF_NAMES if name not in columns]
    if missing:
        raise CaptureError(mot_path, "columns", f"no {', '.join(missing)}", "export all 11 chain coordinates")
    angles = np.stack([columns[name] for name in DOF_NAMES], axis=1)
    if not np.all(np.isfinite(angles)):
        bad = next(name for k, name in enumerate(DOF_NAMES) if not np.isfinite(angles[:, k]).all())
        raise CaptureError(mot_path, bad, "a value is not finite", "fix or re-export the table")
    steps, rate = _time_steps(mot_path, time)
    travel = _root_travel(columns, len(time))
    if not np.all(np.isfinite(travel)):
        raise CaptureError(mot_path, "pelvis_tx", "a value is not finite", "fix or re-export the table")
    if not np.allclose(steps, 1.0 / rate, rtol=1e-3):
        uniform = np.arange(time[0], time[-1] + 0.5 / rate, 1.0 / rate)
        angles = np.stack([np.interp(uniform, time, a) for a in angles.T], axis=1)
        travel = np.stack([np.interp(uniform, time, t) for t in travel.T], axis=1)
        columns = {name: np.interp(uniform, time, values) for name, values in columns.items()
                   if np.isfinite(values).all()}
    chain = forward_kinematics(skeleton, angles)
    joints = {"pelvis": travel.copy()}
    for side in ("left", "right"):
        for joint in ("hip", "knee", "ankle"):
            joints[f"{joint}_{side}"] = getattr(chain, f"{joint}_{side}") + travel
    method = f"forward kinematics of the .mot angles through the chain ({skeleton.name} geometry)"
    signals, sources = {}, {}
    for side in ("left", "right"):
        side_signals, side_sources = _signals(columns, side)
        signals.update(side_signals)
        sources.update(side_sources)
    periodic = "pelvis_tx" not in columns
    trial_like = not periodic and _holds_strides(joints, rate)
    return Trial(
        source=mot_path,
        subject=subject or subject_of(mot_path),
        rate=rate,
        joints=joints,
        methods={name: method for name in joints},
        up=np.array([0.0, 0.0, 1.0]),
        forward=None if trial_like else np.array([1.0, 0.0, 0.0]),
        periodic=periodic,
        stride_side=None if periodic or trial_like else _stride_side(mot_path, joints),
        signals=signals,
        signal_sources=sources,
    )


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The joint centres of a ``.mot`` cycle through its OpenSim model: ``options.osim``, else the
    ``.osim`` beside the file (the reader of the capture table, :mod:`gaitexport.capture`).

    Raises
    ------
    InputError
        No model given and none beside the file.
    """
    model = options.osim or next(iter(sorted(path.parent.glob("*.osim"))), None)
    if model is None:
        raise InputError(path, "model", "no OpenSim model (.osim) beside the .mot file",
                         "put the model in the same folder or pass --osim FILE")
    return mot_trial(path, read_osim_skeleton(model)), {"model": options.describe(model)}
