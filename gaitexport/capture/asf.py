"""Acclaim skeletons (``.asf``) and motions (``.amc``): the format of the CMU and HDM05 databases.

The ASF declares its ``:units``: ``length L`` means that a length of the file divided by ``L`` is in
inches (the CMU/Vicon convention, ``length 0.45``: the femur 7.34 is 41.4 cm); ``angle deg`` or
``rad``. Each bone of ``:bonedata`` has a ``direction`` (unit vector, in the skeleton's global axes
at the rest pose), a ``length``, an ``axis ax ay az ORDER`` (the bone's local frame, angles
applied in ``ORDER``) and, when it moves, a ``dof`` list (``rx ry rz`` in the order the AMC gives
them). ``:root`` gives the root's ``order`` (of the AMC root line: ``TX TY TZ RX RY RZ``), ``axis``,
``position`` and ``orientation``; ``:hierarchy`` gives each parent's children.

The AMC gives, frame after frame (a frame number line, then one ``bone v1 v2 ...`` line per bone
with degrees of freedom), the dof values in the ASF's order. With column vectors, a bone's rotation
relative to its parent is ``L = C M C^-1``, where ``C`` is the rotation of its ``axis`` angles
composed in the axis order (``XYZ``: ``C = Rz Ry Rx``) and ``M`` the motion's rotation composed in
the dof order (``rx ry rz``: ``M = Rz Ry Rx``); the spec writes the same with row vectors,
``v C^-1 M C``. A bone's global rotation is its parent's times ``L``; it starts at its parent's end
and ends ``length`` along its global rotation applied to its ``direction``. The root starts and
ends at ``position`` plus the AMC translation.

Joint centres are bone starts: the femur starts at the hip (the end of ``lhipjoint``), the tibia at
the knee, the foot at the ankle; the bones are found by name through the label map (the built-in
``bvh`` map names ``lfemur``, ``ltibia``, ``lfoot``).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CaptureError
from ..io.files import read_regular_bytes
from ..model.rotations import composed_rotations
from ..units import FILE_UNIT_RANGE
from .angles import included_angle
from .labels import LabelMap, resolve
from .trial import Trial, skeleton_joints

if TYPE_CHECKING:
    from . import ReadOptions

__all__ = ["read_trial", "AsfBone", "AsfSkeleton", "read_asf", "read_amc", "asf_positions", "asf_trial", "skeleton_of",
           "AMC_RATE", "MAX_FILE_BYTES", "MAX_BONES"]

INCH = 0.0254
"""Metres per inch."""
AMC_RATE = 120.0
"""Frames per second of the AMC files when the file name does not say (HDM05 names end in ``_120``)."""
MAX_FILE_BYTES = 256 * 1024 * 1024
"""Largest ASF or AMC file read (the memory the reader may use is a small multiple of it)."""
MAX_BONES = 1000
"""The most bones an ASF skeleton may have (the CMU and HDM05 skeletons have 30, a full body with fingers
about 100); the skeleton is read in time proportional to its bones."""
_AXES = "XYZ"


@dataclass
class AsfBone:
    """One bone of an ASF skeleton, in metres and radians.

    Attributes
    ----------
    name : str
    parent : int
        Index of the parent bone; -1 for the root.
    direction : (3,) float array
        Unit vector, global axes at the rest pose.
    length : float
        Metres.
    axis : (3, 3) float array
        ``C``: rotation of the bone's local frame.
    dof : list of str
        ``rx``/``ry``/``rz`` (and for the root ``tx``/``ty``/``tz``) in the AMC's order.
    """

    name: str
    parent: int
    direction: np.ndarray
    length: float
    axis: np.ndarray
    dof: list[str] = field(default_factory=list)


@dataclass
class AsfSkeleton:
    """An ASF file: bones (root first, parents before children), the root's rest position (metres),
    whether angles are in degrees and the metres per file length unit (of the AMC root translation)."""

    source: Path
    bones: list[AsfBone]
    root_position: np.ndarray
    degrees: bool
    length_unit: float

    def index(self, name: str) -> int:
        """Index of a bone by name (the root is ``root``)."""
        return self._positions[name]

    @cached_property
    def _positions(self) -> dict[str, int]:
        return {bone.name: k for k, bone in enumerate(self.bones)}


def _read_lines(path: Path, what: str) -> list[str]:
    """The lines of an ASF or AMC file (Latin-1: the files' comments name Windows folders), read as every
    input is (:func:`~gaitexport.io.files.read_regular_bytes`: a regular file, never blocking)."""
    return read_regular_bytes(path, what, CaptureError, MAX_FILE_BYTES).decode("latin-1").splitlines()


def _floats(path: Path, number: int, words: list[str], count: int) -> list[float]:
    try:
        values = [float(w) for w in words]
    except ValueError:
        raise CaptureError(path, f"line {number}", f"non-numeric value in {' '.join(words)!r}",
                           "fix or re-export the file") from None
    if len(values) != count or not all(map(math.isfinite, values)):
        raise CaptureError(path, f"line {number}", f"{len(values)} finite values where {count} are expected",
                           "fix or re-export the file")
    return values


def _order(path: Path, number: int, word: str) -> str:
    order = word.upper()
    if sorted(order) != sorted(_AXES):
        raise CaptureError(path, f"line {number}", f"axis order {word!r} is not a permutation of XYZ",
                           "fix the ASF file")
    return order


@dataclass
class _Parsed:
    """What the ASF's sections state, before the bones are ordered."""

    length_unit: float = INCH
    degrees: bool = True
    root_order: list[str] = field(default_factory=list)
    root_axis: str = "XYZ"
    root_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    root_orientation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    bones: dict[str, dict] = field(default_factory=dict)
    children: dict[str, list[str]] = field(default_factory=dict)


def _parse_units(parsed: _Parsed, path: Path, number: int, words: list[str]) -> None:
    if words[0] == "length":
        value = _floats(path, number, words[1:], 1)[0]
        if value <= 0:
            raise CaptureError(path, f"line {number}", "non-positive length unit", "fix the ASF :units")
        low, high = FILE_UNIT_RANGE
        if not low <= INCH / value <= high:
            raise CaptureError(path, f"line {number}", f"length {value:g} is {INCH / value:g} m per unit, outside "
                               f"{low:g}-{high:g}", "fix the ASF :units (CMU and HDM05 say length 0.45)")
        parsed.length_unit = INCH / value
    elif words[0] == "angle":
        if words[1:] not in (["deg"], ["rad"]):
            raise CaptureError(path, f"line {number}", f"angle unit {' '.join(words[1:])!r}", "use deg or rad")
        parsed.degrees = words[1] == "deg"


def _parse_root(parsed: _Parsed, path: Path, number: int, words: list[str]) -> None:
    if words[0] == "order":
        parsed.root_order = [w.lower() for w in words[1:]]
    elif words[0] == "axis" and len(words) == 2:
        parsed.root_axis = _order(path, number, words[1])
    elif words[0] == "position":
        parsed.root_position = _floats(path, number, words[1:], 3)
    elif words[0] == "orientation":
        parsed.root_orientation = _floats(path, number, words[1:], 3)


def _parse_bone_line(bone: dict, path: Path, number: int, words: list[str]) -> None:
    key = words[0]
    if key == "name" and len(words) == 2:
        bone["name"] = words[1]
    elif key == "direction":
        bone["direction"] = _floats(path, number, words[1:], 3)
    elif key == "length":
        bone["length"] = _floats(path, number, words[1:], 1)[0]
    elif key == "axis" and len(words) == 5:
        bone["axis"] = (_floats(path, number, words[1:4], 3), _order(path, number, words[4]))
    elif key == "dof":
        bone["dof"] = [w.lower() for w in words[1:]]


def _parse_asf(path: Path, lines: list[str]) -> _Parsed:
    parsed = _Parsed()
    section, bone = "", None
    for number, line in enumerate(lines, start=1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if words[0].startswith(":"):
            section = words[0]
            continue
        if section == ":units":
            _parse_units(parsed, path, number, words)
        elif section == ":root":
            _parse_root(parsed, path, number, words)
        elif section == ":bonedata" and words[0] == "begin":
            bone = {"line": number}
        elif section == ":bonedata" and words[0] == "end" and bone is not None:
            if "name" not in bone or bone["name"] in parsed.bones or bone["name"] == "root":
                raise CaptureError(path, f"line {bone['line']}", "bone without a name or named twice",
                                   "fix the ASF :bonedata")
            if len(parsed.bones) == MAX_BONES:
                raise CaptureError(path, f"line {bone['line']}", f"more than {MAX_BONES} bones",
                                   "give an Acclaim skeleton of a body's bones")
            parsed.bones[bone.pop("name")] = bone
            bone = None
        elif section == ":bonedata" and bone is not None:
            _parse_bone_line(bone, path, number, words)
        elif section == ":hierarchy" and words[0] not in ("begin", "end"):
            parsed.children.setdefault(words[0], []).extend(words[1:])
    return parsed


def _bone(path: Path, name: str, fields: dict, parent: int, length_unit: float, degrees: bool) -> AsfBone:
    missing = [key for key in ("direction", "length", "axis") if key not in fields]
    if missing:
        raise CaptureError(path, f"line {fields['line']}", f"bone {name} has no {', '.join(missing)}",
                           "fix the ASF :bonedata")
    direction = np.array(fields["direction"])
    largest = float(np.abs(direction).max())
    direction = direction / largest if largest > 0 else direction  # so that its square cannot overflow
    norm = np.linalg.norm(direction)
    length = fields["length"] * length_unit
    if (norm == 0 and length != 0) or length < 0:
        raise CaptureError(path, f"line {fields['line']}", f"bone {name} has a zero direction or a negative length",
                           "fix the ASF :bonedata")
    angles, order = fields["axis"]
    radians = np.radians(angles) if degrees else np.array(angles)
    dof = fields.get("dof", [])
    if any(d not in ("rx", "ry", "rz") for d in dof) or len(set(dof)) != len(dof):
        raise CaptureError(path, f"line {fields['line']}", f"bone {name} has dof {' '.join(dof)}",
                           "give rotations rx, ry, rz, each at most once")
    return AsfBone(name, parent, direction / (norm or 1.0), length, composed_rotations(order, radians[None])[0], dof)


def read_asf(path: str | Path) -> AsfSkeleton:
    """Parse an ASF skeleton.

    Returns
    -------
    AsfSkeleton
        The root first (named ``root``, dof from its ``order``), then the bones that the
        ``:hierarchy`` connects to it, parents before children; lengths in metres.

    Raises
    ------
    CaptureError
        A missing file, a value that does not parse, a bone without direction, length or axis, a
        hierarchy naming an unknown bone or a bone twice.
    """
    path = Path(path)
    parsed = _parse_asf(path, _read_lines(path, "an Acclaim .asf skeleton"))
    if not parsed.bones or set(parsed.root_order) - {"tx", "ty", "tz", "rx", "ry", "rz"}:
        raise CaptureError(path, ":root/:bonedata", "no bones, or a root order other than TX TY TZ RX RY RZ",
                           "give an Acclaim .asf skeleton")
    scale = np.radians(parsed.root_orientation) if parsed.degrees else np.array(parsed.root_orientation)
    root = AsfBone("root", -1, np.zeros(3), 0.0, composed_rotations(parsed.root_axis, scale[None])[0], parsed.root_order)
    bones = [root]
    placed = {"root": 0}  # name -> index in bones: each lookup once, whatever the number of bones
    queue = deque(["root"])
    while queue:
        name = queue.popleft()
        for child in parsed.children.get(name, []):
            if child not in parsed.bones or child in placed:
                raise CaptureError(path, ":hierarchy", f"unknown or repeated bone {child!r}", "fix the ASF :hierarchy")
            placed[child] = len(bones)
            bones.append(_bone(path, child, parsed.bones[child], placed[name], parsed.length_unit, parsed.degrees))
            queue.append(child)
    position = np.array(parsed.root_position) * parsed.length_unit
    return AsfSkeleton(path, bones, position, parsed.degrees, parsed.length_unit)


def read_amc(path: str | Path, skeleton: AsfSkeleton, bones: list[str]) -> np.ndarray:
    """The dof values of some bones over the frames of an AMC motion.

    Parameters
    ----------
    path : str or Path
    skeleton : AsfSkeleton
        Gives each bone's number of dof values (the root's from its ``order``).
    bones : list of str
        The bones to read (others are skipped); each must have a line in every frame.

    Returns
    -------
    (n_frames, n_values) float array
        Per frame, the values of ``bones`` one after the other, as stored (file units, degrees
        when the ASF says so).

    Raises
    ------
    CaptureError
        A line that does not parse, a frame without one of ``bones``, frames out of order, no frame.
    """
    path = Path(path)
    lines = _read_lines(path, "an Acclaim .amc motion")
    counts = {name: len(skeleton.bones[skeleton.index(name)].dof) for name in bones}
    offsets = dict(zip(bones, np.cumsum([0] + [counts[b] for b in bones])[:-1].tolist()))
    width = sum(counts.values())
    rows: list[np.ndarray] = []
    row: np.ndarray | None = None
    seen: set[str] = set()
    previous = 0
    for number, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0].startswith(("#", ":")):
            continue
        if len(words) == 1 and words[0].isdigit():
            _close_frame(path, number, row, seen, bones, rows)
            if rows and int(words[0]) != previous + 1:
                raise CaptureError(path, f"line {number}", f"frame {words[0]} after frame {previous}",
                                   "give the frames in order")
            previous = int(words[0])
            row, seen = np.full(width, np.nan), set()
            continue
        if row is None:
            raise CaptureError(path, f"line {number}", "bone values before the first frame number",
                               "give an Acclaim .amc motion")
        if words[0] in counts:
            start = offsets[words[0]]
            row[start : start + counts[words[0]]] = _floats(path, number, words[1:], counts[words[0]])
            seen.add(words[0])
    _close_frame(path, len(lines), row, seen, bones, rows)
    if not rows:
        raise CaptureError(path, "-", "no frame", "give an Acclaim .amc motion")
    return np.stack(rows)


def _close_frame(path: Path, number: int, row: np.ndarray | None, seen: set[str], bones: list[str],
                 rows: list[np.ndarray]) -> None:
    if row is None:
        return
    missing = [b for b in bones if b not in seen]
    if missing:
        raise CaptureError(path, f"line {number}", f"frame {len(rows) + 1} has no {', '.join(missing)}",
                           "give every bone of the legs in every frame")
    rows.append(row)


def _chain(skeleton: AsfSkeleton, names: list[str]) -> list[int]:
    """Indices of the named bones and all their ancestors, parents before children."""
    keep: set[int] = set()
    for name in names:
        k = skeleton.index(name)
        while k >= 0 and k not in keep:
            keep.add(k)
            k = skeleton.bones[k].parent
    return sorted(keep)


def asf_positions(skeleton: AsfSkeleton, values: np.ndarray, chain: list[int]) -> np.ndarray:
    """Bone starts by forward kinematics.

    Parameters
    ----------
    skeleton : AsfSkeleton
    values : (n_frames, n_values) float array
        The dof values of the bones of ``chain`` with dof, in that order (as :func:`read_amc`).
    chain : list of int
        Bone indices, parents before children, the root first.

    Returns
    -------
    (n_frames, len(chain), 3) float array
        Where each bone of ``chain`` starts, metres, the skeleton's global axes.

    A bone's global rotation and end are kept until its last child in ``chain`` is placed, then
    dropped: a chain of 20,000 bones holds two at a time, not 20,000 (n_frames, 3, 3) arrays.
    """
    n_frames = len(values)
    starts = np.zeros((n_frames, len(chain), 3))
    ends: dict[int, np.ndarray] = {}
    rotations: dict[int, np.ndarray] = {}
    children = Counter(skeleton.bones[k].parent for k in chain)
    column = 0
    for slot, k in enumerate(chain):
        bone = skeleton.bones[k]
        own = values[:, column : column + len(bone.dof)]
        column += len(bone.dof)
        rotation_dof = [d for d in bone.dof if d.startswith("r")]
        angles = own[:, [bone.dof.index(d) for d in rotation_dof]]
        angles = np.radians(angles) if skeleton.degrees else angles
        motion = composed_rotations("".join(d[1].upper() for d in rotation_dof), angles)
        local = bone.axis @ motion @ bone.axis.T
        if bone.parent < 0:
            translation = np.zeros((n_frames, 3))
            for d in ("tx", "ty", "tz"):
                if d in bone.dof:
                    translation[:, "xyz".index(d[1])] = own[:, bone.dof.index(d)] * skeleton.length_unit
            rotations[k] = local
            starts[:, slot] = ends[k] = skeleton.root_position + translation
            continue
        rotations[k] = rotations[bone.parent] @ local
        starts[:, slot] = ends[bone.parent]
        ends[k] = ends[bone.parent] + bone.length * rotations[k] @ bone.direction
        children[bone.parent] -= 1
        if not children[bone.parent]:
            del rotations[bone.parent], ends[bone.parent]
    return starts


def skeleton_of(amc: Path) -> Path:
    """The ASF of an AMC motion: in the same folder, the ``.asf`` whose name (without suffix) begins the
    AMC's name (``HDM_bd.asf`` for ``HDM_bd_sneak2StepsLStart_001_120.amc``), the longest such; else
    the folder's only ``.asf``.

    Raises
    ------
    CaptureError
        No such skeleton, or several candidates of the same length.
    """
    candidates = sorted(p for p in amc.parent.iterdir() if p.suffix.lower() == ".asf" and p.is_file()) \
        if amc.parent.is_dir() else []
    prefixed = [p for p in candidates if amc.stem.lower().startswith(p.stem.lower())]
    pool = prefixed or (candidates if len(candidates) == 1 else [])
    if not pool:
        raise CaptureError(amc, "skeleton", "no Acclaim .asf skeleton beside the motion whose name begins its name",
                           "put the actor's .asf beside the .amc (HDM_bd.asf for HDM_bd_*.amc)")
    best = max(len(p.stem) for p in pool)
    chosen = [p for p in pool if len(p.stem) == best]
    if len(chosen) > 1:
        raise CaptureError(amc, "skeleton", f"several skeletons fit: {', '.join(p.name for p in chosen)}",
                           "keep one .asf per actor")
    return chosen[0]


def _rate_of(amc: Path) -> float:
    """Frames per second: the number ending the file name (``..._120.amc``) if it is one, else :data:`AMC_RATE`."""
    tail = amc.stem.rsplit("_", 1)[-1]
    return float(tail) if tail.isdigit() and 10 <= int(tail) <= 2000 else AMC_RATE


def asf_trial(path: str | Path, label_map: LabelMap, skeleton: str | Path | None = None) -> Trial:
    """Joint centres of an Acclaim motion.

    Parameters
    ----------
    path : str or Path
        The ``.amc`` (or ``.AMC``) file.
    label_map : LabelMap
        Names of the bones that start at the hip, knee and ankle (the built-in ``bvh`` map names
        ``lfemur``, ``ltibia``, ``lfoot``).
    skeleton : str or Path, optional
        The ``.asf``; found beside the motion by :func:`skeleton_of` when None.

    Returns
    -------
    Trial
        Metres, the skeleton's axes (+Y up in CMU and HDM05 files); the subject is the skeleton's
        name (one per actor); rate from the file name's last number (HDM05: ``_120``), else 120 Hz.
    """
    path = Path(path)
    asf = Path(skeleton) if skeleton is not None else skeleton_of(path)
    bones = read_asf(asf)
    found = resolve([b.name for b in bones.bones], label_map)
    needed = [f"{j}_centre_{s}" for s in ("left", "right") for j in ("hip", "knee", "ankle")]
    missing = [key for key in needed if key not in found]
    if missing:
        raise CaptureError(asf, ":bonedata", f"no bone for {', '.join(missing)}; bones: "
                           f"{', '.join(b.name for b in bones.bones)}",
                           "add a label map with --labels FILE naming this skeleton's bones")
    chain = _chain(bones, [found[key] for key in needed])
    moving = [bones.bones[k].name for k in chain if bones.bones[k].dof]
    values = read_amc(path, bones, moving)
    if len(values) < 4:
        raise CaptureError(path, "-", f"{len(values)} frames, fewer than 4", "export the whole walk")
    starts = asf_positions(bones, values, chain)
    slot = {bones.bones[k].name: i for i, k in enumerate(chain)}
    joints, methods = skeleton_joints(
        {f"{j}_{s}": starts[:, slot[found[f"{j}_centre_{s}"]]] for s in ("left", "right") for j in ("hip", "knee", "ankle")},
        lambda key: f"ASF bone {found[key.replace('_', '_centre_')]} (its start)")
    points, labels = _other_points(path, bones, found, len(values))
    signals, sources = _ankle_signals(bones, found, points, joints)
    return Trial(
        source=path,
        subject=asf.stem,
        rate=_rate_of(path),
        joints=joints,
        methods=methods,
        anthropometrics={"asf_length_unit": bones.length_unit},
        points=points,
        point_labels=labels,
        signals=signals,
        signal_sources=sources,
    )


_POINT_BONES = ("toe", "shoulder", "elbow", "wrist")
"""The sided landmarks whose bones' starts are a skeleton's other points (with ``trunk_top``)."""


def _other_points(path: Path, bones: AsfSkeleton, found: dict[str, str], n_frames: int
                  ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The starts of the bones that give the foot's end, the arms and the trunk's top, by forward
    kinematics of their own chain; none when the motion does not move them in every frame."""
    keys = [f"{name}_{side}" for name in _POINT_BONES for side in ("left", "right")] + ["trunk_top"]
    present = [key for key in keys if key in found]
    if not present:
        return {}, {}
    chain = _chain(bones, [found[key] for key in present])
    try:
        values = read_amc(path, bones, [bones.bones[k].name for k in chain if bones.bones[k].dof])
    except CaptureError:
        return {}, {}
    if len(values) != n_frames:
        return {}, {}
    starts = asf_positions(bones, values, chain)
    slot = {bones.bones[k].name: i for i, k in enumerate(chain)}
    return ({key: starts[:, slot[found[key]]] for key in present},
            {key: f"ASF bone {found[key]} (its start)" for key in present})


def _ankle_signals(bones: AsfSkeleton, found: dict[str, str], points: dict[str, np.ndarray],
                   joints: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The ankle's dorsiflexion from the tibia and foot bones: the angle between the shank (knee to ankle)
    and the foot (ankle to the toes' start) at the skeleton's rest pose less the same over the motion
    (0 at the rest pose, the neutral standing foot; positive toe up)."""
    signals, sources = {}, {}
    for side in ("left", "right"):
        if f"toe_{side}" not in points:
            continue
        knee, ankle = bones.index(found[f"knee_centre_{side}"]), bones.index(found[f"ankle_centre_{side}"])
        shank_rest = bones.bones[knee].direction
        foot_rest = bones.bones[ankle].direction
        rest = included_angle(shank_rest[None], foot_rest[None])[0]
        shank = joints[f"ankle_{side}"] - joints[f"knee_{side}"]
        foot = points[f"toe_{side}"] - joints[f"ankle_{side}"]
        signals[f"ankle_{side}"] = rest - included_angle(shank, foot)
        sources[f"angles_{side}"] = (f"the ASF bones {bones.bones[knee].name} and {bones.bones[ankle].name} "
                                     f"(forward kinematics of the AMC rotations; 0 at the skeleton's rest pose)")
    return signals, sources


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The joint centres of an Acclaim ``.amc`` motion with the ``.asf`` skeleton beside it (the
    reader of the capture table, :mod:`gaitexport.capture`)."""
    skeleton = skeleton_of(path)
    return asf_trial(path, options.label_map, skeleton), {"skeleton": options.describe(skeleton)}
