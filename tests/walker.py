"""A synthetic walker with known angles, lengths and poulaines, written to C3D, .trc, BVH and .mot.

The walker's joint angles are smooth periodic functions of the gait phase driven through the
chain (:func:`gaitexport.model.chain.forward_kinematics`), so that its poulaine is known exactly.
Its markers are placed so that each published method gaitexport uses recovers the joint centres
exactly: Harrington's regression from ASIS/PSIS, the mid-point of epicondyles and malleoli, and
the lateral marker moved medially by half the width plus the marker radius.

Lab frame: Z up, walking along -Y (so that axis and sign detection are exercised).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import c3d
import numpy as np
from scipy.spatial.transform import Rotation

from gaitexport.model.chain import DOF_AXES, DOF_NAMES, Skeleton, forward_kinematics
from gaitexport.model.rotations import axis_rotation

RATE = 100.0
CYCLE_S = 1.1
SPEED = 1.2
PELVIS_WIDTH = 0.24  # inter-ASIS distance, m
PELVIS_DEPTH = 0.15  # mid-ASIS to mid-PSIS, m
HIP_SPACING = 2 * (0.33 * PELVIS_WIDTH + 0.0073)  # what Harrington's regression gives for that width
SKELETON = Skeleton(femur_left=0.42, femur_right=0.43, tibia_left=0.40, tibia_right=0.41, hip_spacing=HIP_SPACING,
                    name="walker")
KNEE_WIDTH = 0.10
ANKLE_WIDTH = 0.07
MARKER_DIAMETER = 0.014
FORWARD = np.array([0.0, -1.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])
LEFT = np.cross(UP, FORWARD)
INTERNAL_TO_LAB = np.stack([FORWARD, LEFT, UP], axis=1)  # columns: the internal axes in the lab


def _bump(phase: np.ndarray, centre: float, width: float) -> np.ndarray:
    wrapped = (phase - centre + 0.5) % 1.0 - 0.5
    return np.exp(-((wrapped / width) ** 2))


def walker_angles(phase: np.ndarray) -> np.ndarray:
    """(n, 11) angles, radians, at the given phases of the right leg's cycle (left: half a cycle later)."""
    angles = np.zeros((len(phase), len(DOF_NAMES)))
    column = {name: i for i, name in enumerate(DOF_NAMES)}
    angles[:, column["pelvis_tilt"]] = 0.05 + 0.02 * np.sin(4 * np.pi * phase)
    angles[:, column["pelvis_list"]] = 0.05 * np.sin(2 * np.pi * phase)
    angles[:, column["pelvis_rotation"]] = 0.08 * np.sin(2 * np.pi * phase)
    for side, offset in (("r", 0.0), ("l", 0.5)):
        p = phase + offset
        angles[:, column[f"hip_flexion_{side}"]] = 0.12 + 0.38 * np.sin(2 * np.pi * p)
        angles[:, column[f"hip_adduction_{side}"]] = 0.04 + 0.03 * np.sin(2 * np.pi * p)
        angles[:, column[f"hip_rotation_{side}"]] = 0.05 * np.sin(2 * np.pi * p)
        angles[:, column[f"knee_angle_{side}"]] = -0.08 - 0.95 * _bump(p, 0.0, 0.12) - 0.15 * _bump(p, 0.45, 0.1)
    return angles


@dataclass
class Walk:
    """The walker's samples: time, angles, joint centres (internal and lab), pelvis rotation."""

    time: np.ndarray
    phase: np.ndarray
    angles: np.ndarray
    chain: object
    pelvis_lab: np.ndarray
    pelvis_rotation: np.ndarray

    def lab(self, relative: np.ndarray) -> np.ndarray:
        """Internal pelvis-centred coordinates -> lab coordinates, (n, 3) m."""
        return self.pelvis_lab + relative @ INTERNAL_TO_LAB.T

    def joint_lab(self, name: str) -> np.ndarray:
        return self.lab(getattr(self.chain, name))


def walk(duration: float = 3.6, phase0: float = 0.3, speed: float = SPEED, turn_rate: float = 0.0,
         pelvis_turn: float = 0.0) -> Walk:
    """Sample the walker.

    Parameters
    ----------
    duration : float, seconds
    phase0 : float, the right leg's phase at t = 0
    speed : float, m/s along -Y (0: a treadmill)
    turn_rate : float, rad/s of heading change (0: straight)
    pelvis_turn : float, rad added to the pelvis rotation throughout (0: the pelvis faces the way)
    """
    time = np.arange(int(round(duration * RATE))) / RATE
    phase = (phase0 + time / CYCLE_S) % 1.0
    angles = walker_angles(phase)
    angles[:, DOF_NAMES.index("pelvis_rotation")] += pelvis_turn
    chain = forward_kinematics(SKELETON, angles)
    sway = 0.015 * np.sin(2 * np.pi * phase)[:, None] * LEFT + 0.02 * np.sin(4 * np.pi * phase)[:, None] * UP
    pelvis = np.array([0.5, 3.0, 0.95]) + speed * time[:, None] * FORWARD + sway
    rotation = (
        axis_rotation(DOF_AXES["pelvis_tilt"], angles[:, 0])
        @ axis_rotation(DOF_AXES["pelvis_list"], angles[:, 1])
        @ axis_rotation(DOF_AXES["pelvis_rotation"], angles[:, 2])
    )
    result = Walk(time, phase, angles, chain, pelvis, rotation)
    if turn_rate:
        result = _turning(result, turn_rate, speed)
    return result


def _turning(w: Walk, turn_rate: float, speed: float) -> Walk:
    heading = turn_rate * w.time
    turns = axis_rotation(np.array([0.0, 0.0, 1.0]), heading)  # about internal z (up)
    chain = type(w.chain)(*[np.einsum("nij,nj->ni", turns, getattr(w.chain, f)) for f in w.chain._fields])
    direction = np.einsum("nij,j->ni", turns, np.array([1.0, 0, 0])) @ INTERNAL_TO_LAB.T
    pelvis = np.array([0.5, 3.0, 0.95]) + np.cumsum(speed * direction / RATE, axis=0)
    return Walk(w.time, w.phase, w.angles, chain, pelvis, turns @ w.pelvis_rotation)


def truth_cycle(w: Walk, side: str, start: int, stop: int) -> np.ndarray:
    """The true poulaine of one side over samples start..stop inclusive, (n, 3) m."""
    return getattr(w.chain, f"ankle_{side}")[start : stop + 1]


def truth_events(w: Walk, side: str) -> list[tuple[str, str, float]]:
    """Foot strike at point 2, foot off at point 4 of the true poulaine: (side, label, time) triples."""
    x = getattr(w.chain, f"ankle_{side}")[:, 0]
    events = []
    for k in range(1, len(x) - 1):
        if x[k] > x[k - 1] and x[k] >= x[k + 1]:
            events.append((side.title(), "Foot Strike", w.time[k]))
        if x[k] < x[k - 1] and x[k] <= x[k + 1]:
            events.append((side.title(), "Foot Off", w.time[k]))
    return events


def markers(w: Walk, protocol: str) -> dict[str, np.ndarray]:
    """Marker trajectories in the lab, metres, for a protocol.

    ``"model"``: the joint centres as Plug-in Gait model outputs (LHJC, LKJC, LAJC);
    ``"anatomical"``: ASIS/PSIS, epicondyles, malleoli (gaitalytics names);
    ``"plug-in-gait"``: ASIS, SACR, LKNE and LANK with PROCESSING widths, and the model's pelvis
    origin ``PELO`` at the mid-point of the ASIS (where Plug-in Gait puts it, in front of and
    above the hips: the pelvis centre must not be taken from it).
    """
    out: dict[str, np.ndarray] = {}
    sides = {"L": "left", "R": "right"}
    if protocol == "model":
        for s, side in sides.items():
            out[f"{s}HJC"] = w.joint_lab(f"hip_{side}")
            out[f"{s}KJC"] = w.joint_lab(f"knee_{side}")
            out[f"{s}AJC"] = w.joint_lab(f"ankle_{side}")
        return out
    mid_asis = np.array([0.24 * PELVIS_DEPTH + 0.0099, 0.0, 0.30 * PELVIS_WIDTH + 0.0109])
    local = {
        "ASI_L": mid_asis + [0, PELVIS_WIDTH / 2, 0],
        "ASI_R": mid_asis - [0, PELVIS_WIDTH / 2, 0],
        "PSI_L": mid_asis - [PELVIS_DEPTH, -0.045, 0],
        "PSI_R": mid_asis - [PELVIS_DEPTH, 0.045, 0],
    }
    pelvis_marker = {k: w.lab(np.einsum("nij,j->ni", w.pelvis_rotation, v)) for k, v in local.items()}
    lateral = {"left": LEFT, "right": -LEFT}
    hip_line = w.joint_lab("hip_left") - w.joint_lab("hip_right")
    hip_line /= np.linalg.norm(hip_line, axis=1, keepdims=True)
    for s, side in sides.items():
        knee, ankle = w.joint_lab(f"knee_{side}"), w.joint_lab(f"ankle_{side}")
        if protocol == "anatomical":
            out[f"{s}ASIS"], out[f"{s}PSIS"] = pelvis_marker[f"ASI_{s}"], pelvis_marker[f"PSI_{s}"]
            out[f"{s}LEK"], out[f"{s}MEK"] = knee + 0.05 * lateral[side], knee - 0.05 * lateral[side]
            out[f"{s}LM"], out[f"{s}MM"] = ankle + 0.035 * lateral[side], ankle - 0.035 * lateral[side]
        else:
            out[f"{s}ASI"] = pelvis_marker[f"ASI_{s}"]
            outward = hip_line if side == "left" else -hip_line
            out[f"{s}KNE"] = knee + (KNEE_WIDTH + MARKER_DIAMETER) / 2 * outward
            out[f"{s}ANK"] = ankle + (ANKLE_WIDTH + MARKER_DIAMETER) / 2 * outward
        out[f"{s}HEE"] = ankle - 0.05 * np.array(FORWARD) - 0.04 * UP
    if protocol == "plug-in-gait":
        out["SACR"] = 0.5 * (pelvis_marker["PSI_L"] + pelvis_marker["PSI_R"])
        out["PELO"] = 0.5 * (pelvis_marker["ASI_L"] + pelvis_marker["ASI_R"])
    return out


def _strings(group, name: str, items: list[str]) -> None:
    width = max(len(s) for s in items)
    group.add_str(name, "", "".join(s.ljust(width) for s in items), width, len(items))


def write_c3d(
    path: Path,
    marker_data: dict[str, np.ndarray],
    units: str = "mm",
    first_frame: int = 101,
    events: list[tuple[str, str, float]] | None = None,
    processing: dict[str, float] | None = None,
    subject: str = "WALKER",
    rate: float = RATE,
    event_contexts: bool = True,
) -> Path:
    """Write markers (metres, NaN = unseen) to a C3D file; event times are relative to the first frame
    and written as absolute times, as Vicon and biomechZoo do (``event_contexts=False``: no
    EVENT:CONTEXTS parameter, the side only in the labels)."""
    scale = {"mm": 1000.0, "cm": 100.0, "m": 1.0}.get(units, 1000.0)
    labels = list(marker_data)
    data = np.stack([marker_data[k] for k in labels], axis=1)
    writer = c3d.Writer(point_rate=rate, point_units=units.ljust(4))
    frames = []
    for frame in data:
        points = np.zeros((len(labels), 5), np.float32)
        seen = np.isfinite(frame).all(axis=1)
        points[seen, :3] = frame[seen] * scale
        points[~seen, 3] = -1.0
        frames.append((points, np.zeros((0, 0), np.float32)))
    writer.add_frames(frames)
    writer.set_point_labels(labels)
    writer.set_start_frame(first_frame)
    if events:
        group = writer.add_group(20, "EVENT", "events")
        group.add("USED", "", 2, "<H", len(events))
        if event_contexts:
            _strings(group, "CONTEXTS", [e[0] for e in events])
        _strings(group, "LABELS", [e[1] for e in events])
        start = (first_frame - 1) / rate
        group.add_array("TIMES", "", np.array([[0.0, start + e[2]] for e in events], np.float32))
    if processing:
        group = writer.add_group(21, "PROCESSING", "anthropometrics")
        for key, value in processing.items():
            group.add(key, "", 4, "<f", np.float32(value))
    _strings(writer.add_group(22, "SUBJECTS", "subjects"), "NAMES", [subject])
    with open(path, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # c3d warns about files without analog data
        writer.write(handle)
    return path


def write_trc(path: Path, marker_data: dict[str, np.ndarray], units: str = "mm", rate: float = RATE,
              y_up: bool = True, empty_gaps: bool = False) -> Path:
    """Write markers (metres, lab frame Z up, NaN = unseen) as an OpenSim .trc file, tab-separated.

    ``y_up``: the lab's (x, y, z) written as (x, z, -y), Y up as OpenSim's own files are;
    ``empty_gaps``: unseen markers written as empty fields instead of ``NaN``.
    """
    scale = {"mm": 1000.0, "cm": 100.0, "m": 1.0}[units]
    labels = list(marker_data)
    data = np.stack([marker_data[k] for k in labels], axis=1) * scale
    if y_up:
        data = np.stack([data[..., 0], data[..., 2], -data[..., 1]], axis=-1)
    n = len(data)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate:f}\t{rate:f}\t{n}\t{len(labels)}\t{units}\t{rate:f}\t1\t{n}",
             "Frame#\tTime\t" + "".join(f"{label}\t\t\t" for label in labels),
             "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, len(labels) + 1)), ""]
    gap = "" if empty_gaps else "NaN"
    for frame in range(n):
        values = [gap if not np.isfinite(v) else f"{v:.5f}" for v in data[frame].ravel()]
        lines.append(f"{frame + 1}\t{frame / rate:g}\t" + "\t".join(values))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def pig_processing() -> dict[str, float]:
    """PROCESSING values (mm, kg) for the plug-in-gait protocol."""
    return {
        "LKNEEWIDTH": KNEE_WIDTH * 1000, "RKNEEWIDTH": KNEE_WIDTH * 1000,
        "LANKLEWIDTH": ANKLE_WIDTH * 1000, "RANKLEWIDTH": ANKLE_WIDTH * 1000,
        "MARKERDIAMETER": MARKER_DIAMETER * 1000, "LLEGLENGTH": 870.0, "RLEGLENGTH": 880.0,
        "HEIGHT": 1750.0, "BODYMASS": 70.0,
    }


def write_bvh(path: Path, w: Walk, unit: float = 0.01) -> Path:
    """Write the walker as BVH (Y up, Z forward; channels Zrotation Xrotation Yrotation), ``unit`` m/unit."""
    to_bvh = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # internal (x,y,z) -> (X=y, Y=z, Z=x)

    def euler(matrices: np.ndarray) -> np.ndarray:
        return Rotation.from_matrix(to_bvh @ matrices @ to_bvh.T).as_euler("ZXY", degrees=True)

    column = {name: i for i, name in enumerate(DOF_NAMES)}
    a = w.angles
    rows = [w.pelvis_lab @ np.linalg.inv(INTERNAL_TO_LAB).T @ to_bvh.T / unit, euler(w.pelvis_rotation)]
    hierarchy = ["HIERARCHY", "ROOT Hips", "{", "  OFFSET 0 0 0",
                 "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for name, s, sign, femur, tibia in (("Left", "l", 1, SKELETON.femur_left, SKELETON.tibia_left),
                                        ("Right", "r", -1, SKELETON.femur_right, SKELETON.tibia_right)):
        thigh = (axis_rotation(DOF_AXES[f"hip_flexion_{s}"], a[:, column[f"hip_flexion_{s}"]])
                 @ axis_rotation(DOF_AXES[f"hip_adduction_{s}"], a[:, column[f"hip_adduction_{s}"]])
                 @ axis_rotation(DOF_AXES[f"hip_rotation_{s}"], a[:, column[f"hip_rotation_{s}"]]))
        shank = axis_rotation(DOF_AXES[f"knee_angle_{s}"], a[:, column[f"knee_angle_{s}"]])
        rows += [euler(thigh), euler(shank), np.zeros((len(a), 3))]
        hierarchy += [
            f"  JOINT {name}UpLeg", "  {", f"    OFFSET {sign * SKELETON.hip_spacing / 2 / unit:.6f} 0 0",
            "    CHANNELS 3 Zrotation Xrotation Yrotation",
            f"    JOINT {name}Leg", "    {", f"      OFFSET 0 {-femur / unit:.6f} 0",
            "      CHANNELS 3 Zrotation Xrotation Yrotation",
            f"      JOINT {name}Foot", "      {", f"        OFFSET 0 {-tibia / unit:.6f} 0",
            "        CHANNELS 3 Zrotation Xrotation Yrotation",
            "        End Site", "        {", "          OFFSET 0 -2 5", "        }", "      }", "    }", "  }",
        ]
    hierarchy.append("}")
    motion = np.concatenate(rows, axis=1)
    lines = hierarchy + ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {1 / RATE:.6f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_mot(path: Path, samples: int = 51) -> Path:
    """One walker cycle (foot strike to foot strike inclusive) as an OpenSim .mot, degrees."""
    phase = np.linspace(0.0, 1.0, samples)
    angles = np.degrees(walker_angles(phase))
    names = ["time", *DOF_NAMES]
    header = [path.stem, "version=1", f"nRows={samples}", f"nColumns={len(names)}", "inDegrees=yes", "endheader"]
    rows = ["\t".join(names)] + [
        "\t".join(f"{v:.8f}" for v in (t * CYCLE_S, *row)) for t, row in zip(phase, angles)
    ]
    path.write_text("\n".join(header + rows) + "\n", encoding="utf-8")
    return path


def write_osim(path: Path) -> Path:
    """A minimal OpenSim model with the walker's geometry (Gait2392's frames: X forward, Y up, Z right)."""
    def joint(name: str, parent_frame: str, translation: tuple[float, float, float]) -> str:
        x, y, z = translation
        return (f'<CustomJoint name="{name}"><socket_parent_frame>{parent_frame}</socket_parent_frame><frames>'
                f'<PhysicalOffsetFrame name="{parent_frame}"><translation>{x} {y} {z}</translation>'
                f'<orientation>0 0 0</orientation></PhysicalOffsetFrame></frames></CustomJoint>')

    s = SKELETON
    joints = "".join([
        joint("hip_r", "pelvis_offset", (0.0, -0.07, s.hip_spacing / 2)),
        joint("hip_l", "pelvis_offset", (0.0, -0.07, -s.hip_spacing / 2)),
        joint("knee_r", "femur_r_offset", (0.0, -s.femur_right, 0.0)),
        joint("knee_l", "femur_l_offset", (0.0, -s.femur_left, 0.0)),
        joint("ankle_r", "tibia_r_offset", (0.0, -s.tibia_right, 0.0)),
        joint("ankle_l", "tibia_l_offset", (0.0, -s.tibia_left, 0.0)),
    ])
    path.write_text(f'<?xml version="1.0"?><OpenSimDocument Version="40000"><Model name="walker">'
                    f"<JointSet><objects>{joints}</objects></JointSet></Model></OpenSimDocument>\n",
                    encoding="utf-8")
    return path
