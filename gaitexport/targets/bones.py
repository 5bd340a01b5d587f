"""Target skeletons measured from bone meshes (trimesh).

Input: a glTF scene (.glb/.gltf, metres, +Y up, +Z forward) or mesh files (.obj/.stl/.ply, one
bone per file, in the unit given; +Z up and -Y forward by default, Blender's convention; OpenSim's
.vtp: +Y up, +X forward), with
the bones found by node, mesh or file name (``gaitexport/data/bones.json``: ``femur_l``,
``LeftThigh``, ``tibia.R``, ``L_fibula``, ``talus_r``...). One side may be given alone: it is mirrored.

Landmarks are the joint centres, measured on the surface in each bone's own frame (oriented
proximally: toward the pelvis or the femur when the scene has them, else upward), by
:mod:`gaitexport.targets.landmarks`: the femoral head's centre (a RANSAC ball), the knee centre on the
posterior condyles' flexion axis (one point, the femur's lower end and the tibia's upper end), the
ankle centre between the malleoli's tips (the lateral one on the fibula, a bone of its own or in the
tibia's mesh), else the talus's centroid when the talus is given, else estimated; the target's
notes say which.

Femur length: hip centre to knee centre; tibia length: knee centre to ankle centre. Hip spacing:
the distance between the two femoral heads in an assembled scene; with one femur and the pelvis,
twice the head's distance to the pelvis's mid-sagittal plane; else the descriptor's default
proportion. The rest stance, when the scene is assembled (each tibia under its femur's knee):
hip angle = femur against the vertical, knee angle = tibia against the prolongation of the
femur, in the sagittal plane of the scene's up and forward axes (paper Fig. 5). OpenSim models
(.osim) are read by :mod:`gaitexport.targets.osim`, .vtp meshes by :mod:`gaitexport.io.vtp`; which
input goes where is :mod:`gaitexport.targets`.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError, SkeletonError
from ..io.files import file_sha256, read_json, read_regular_bytes
from ..io.gltf import scene_meshes
from ..model.chain import Skeleton, sagittal_angles
from ..resources import DATA_DIR
from ..units import CM, MM, unit_scale
from .landmarks import Frame, femur_landmarks, fit_sphere, principal_frame, robust_sphere, tibia_landmarks
from .target import DEFAULT_REST_DEG, HIP_SPACING_RATIO, SOURCES_SEPARATOR, STANCE_DEFAULT_NOTE, Target, TargetOptions

__all__ = ["Bone", "load_bones", "measure", "fit_sphere", "robust_sphere", "SCENE_SUFFIXES", "MESH_SUFFIXES"]

SCENE_SUFFIXES = (".glb", ".gltf")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".vtp")
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1), "-x": (-1, 0, 0), "-y": (0, -1, 0), "-z": (0, 0, -1)}
MAX_COORDINATE = 1e6
"""Largest vertex coordinate read, in the file's unit (a kilometre in millimetres): beyond, no bone."""
FEMUR_RANGE_M = (0.05, 0.80)
"""Plausible femur lengths, metres: outside, the mesh's unit is probably wrong (a warning)."""


@dataclass
class Bone:
    """One bone of the input.

    Attributes
    ----------
    name : str
        Node, mesh or file name.
    kind : {"pelvis", "femur", "tibia", "fibula", "talus"}
    side : {"left", "right"} or None
    vertices : (n, 3) float array, metres, scene axes
    faces : (m, 3) int array
    source : str
        The file it came from.
    """

    name: str
    kind: str
    side: str | None
    vertices: np.ndarray
    faces: np.ndarray
    source: str = "-"


def _tokens(name: str) -> list[str]:
    spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    return [t for t in re.split(r"[^A-Za-z0-9]+", spaced.lower()) if t]


@lru_cache(maxsize=1)
def _bone_words() -> dict:
    return read_json(DATA_DIR / "bones.json", "the bone name map")


def identify(name: str) -> tuple[str | None, str | None]:
    """The bone kind and side a name designates, or None for what it does not say."""
    words = _bone_words()
    tokens = _tokens(name)
    joined = "".join(tokens)
    kind = next((k for k, options in words["bones"].items()
                 if any(t.startswith(o) for t in tokens for o in options) or any(len(o) >= 5 and o in joined for o in options)),
                None)
    side = next((s for s, options in words["sides"].items() if any(t in options for t in tokens)), None)
    if side is None:
        side = next((s for s, options in words["sides"].items()
                     if any(t.startswith(o) and len(o) > 1 for t in tokens for o in options)), None)
    return kind, side


def _check_vertices(source: str, name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Refuse an empty mesh, non-finite or far-away coordinates, and faces that are not triangles of its vertices.

    ``vertices`` (n, 3) float, ``faces`` (m, 3) int.
    """
    if len(vertices) == 0 or len(faces) == 0:
        raise SkeletonError(source, name, "the file holds no vertices or faces (not a mesh, or an empty one)",
                            "export the bone's surface as .glb, .obj, .stl or .ply")
    if not np.isfinite(vertices).all():
        raise SkeletonError(source, name, "the mesh has non-finite vertex coordinates", "repair the mesh")
    if np.abs(vertices).max() > MAX_COORDINATE:
        raise SkeletonError(source, name, f"a vertex lies {np.abs(vertices).max():.3g} units from the origin, beyond the "
                            f"{MAX_COORDINATE:g} a bone's mesh can", "check the mesh's unit and placement")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise SkeletonError(source, name, f"the faces are not triangles (array of shape {faces.shape})", "repair the mesh")
    outside = faces[(faces < 0) | (faces >= len(vertices))]
    if outside.size:
        raise SkeletonError(source, name, f"face index {int(outside[0])} outside the {len(vertices)} vertices",
                            "repair the mesh")


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}
_PLY_HEADER_BYTES = 65536
"""Longest PLY header read, bytes."""


def _too_short(path: Path, field: str, declared: str, needed: int, held: int) -> SkeletonError:
    return SkeletonError(path, field, f"declares {declared}, which need at least {needed} bytes; the file holds {held}",
                         "the file is truncated or its header corrupt: export the bone again")


def _check_stl(path: Path, data: bytes) -> None:
    """A binary STL's triangle count against its size (84-byte header, 50 bytes a triangle)."""
    if data.lstrip()[:5].lower() == b"solid":
        return  # ASCII: trimesh parses the text
    count = int.from_bytes(data[80:84], "little") if len(data) >= 84 else 0
    if 84 + 50 * count != len(data):
        raise SkeletonError(path, "STL header triangle count",
                            f"the file holds no vertices or faces: not ASCII (no 'solid'), and not binary (it declares "
                            f"{count} triangles, {84 + 50 * count} bytes, for {len(data)} bytes)",
                            "the file is truncated or not an STL: export the bone again")


def _ply_row_bytes(path: Path, line: str, binary: bool) -> int:
    """The fewest bytes one row of an element takes for one PLY property line."""
    words = line.split()
    types = words[2:4] if len(words) == 5 and words[1] == "list" else words[1:2]
    if len(words) not in (3, 5) or any(t not in _PLY_SIZES for t in types):
        raise SkeletonError(path, "PLY header", f"unreadable property line {line[:60]!r}", "export the bone again")
    return _PLY_SIZES[types[0]] if binary else 2  # a list's count, or one value; ASCII: a digit and a space


def _check_ply(path: Path, data: bytes) -> None:
    """A PLY header's element counts against the bytes after it."""
    end = data.find(b"end_header", 0, _PLY_HEADER_BYTES)
    if not data.startswith(b"ply") or end < 0:
        raise SkeletonError(path, "PLY header", f"no 'ply' ... 'end_header' header in the first {_PLY_HEADER_BYTES} bytes",
                            "export the bone again")
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    binary = any(line.split()[:2] in (["format", "binary_little_endian"], ["format", "binary_big_endian"])
                 for line in lines if line.strip())
    needed, declared, count = 0, [], 0
    for line in lines:
        words = line.split()
        if words[:1] == ["element"]:
            if len(words) != 3 or not words[2].isdigit():
                raise SkeletonError(path, "PLY header", f"unreadable element line {line[:60]!r}", "export the bone again")
            count = int(words[2])
            declared.append(f"{count} {words[1]}")
        elif words[:1] == ["property"]:
            needed += count * _ply_row_bytes(path, line, binary)
    held = len(data) - end - len(b"end_header")
    if needed > held + 1:
        raise _too_short(path, "PLY header element counts", " and ".join(declared), needed, held)


def _check_off(path: Path, data: bytes) -> None:
    """An OFF header's vertex and face counts against the file's size."""
    text = re.sub(rb"#[^\n]*", b"", data)
    header = re.match(rb"\s*[A-Z]*OFF\s+(\d+)\s+(\d+)", text)
    if header is None:
        raise SkeletonError(path, "OFF header", "no 'OFF' line followed by the vertex and face counts",
                            "export the bone again")
    vertices, faces = int(header.group(1)), int(header.group(2))
    needed = 6 * vertices + 8 * faces  # "x y z" and "3 i j k" lines, one digit each at the least
    if needed > len(text):
        raise _too_short(path, "OFF header counts", f"{vertices} vertices and {faces} faces", needed, len(text))


def _check_text(path: Path, data: bytes) -> None:
    """A text mesh format is UTF-8 (trimesh would guess the encoding with a package it may not have)."""
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SkeletonError(path, "-", f"not UTF-8 text (byte {exc.start})", "save the mesh as UTF-8 text") from None


def _check_off_text(path: Path, data: bytes) -> None:
    _check_text(path, data)
    _check_off(path, data)


_HEADER_CHECKS = {".stl": _check_stl, ".ply": _check_ply, ".off": _check_off_text, ".obj": _check_text}


def _load(path: Path):
    """One bone mesh file with trimesh (raw data: faces with NaN vertices are kept, to be reported).

    The file is read here, checked to be a regular file and its declared counts checked against
    its size; trimesh parses the bytes in memory (so that it opens no other file: no .mtl, no texture).
    """
    import io

    import trimesh  # deferred: heavy, and only measuring needs it

    data = read_regular_bytes(path, "a bone mesh file", SkeletonError)
    if not data:
        raise SkeletonError(path, "-", "the file is empty", "export the bones again")
    suffix = path.suffix.lower()
    _HEADER_CHECKS.get(suffix, lambda *_: None)(path, data)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise SkeletonError(path, "-", f"not a readable mesh ({type(exc).__name__}: {str(exc)[:80]})",
                            "give a .glb/.gltf scene or .obj/.stl/.ply bones") from None


def _scene_bones(path: Path) -> list[Bone]:
    """The bones among a glTF scene's mesh nodes, found by node name, else by mesh name."""
    bones, seen = [], []
    for node, mesh_name, vertices, faces in scene_meshes(path):
        seen.append(node)
        kind, side = identify(node)
        if kind is None:
            kind, side = identify(mesh_name)
        if kind is None:
            continue
        _check_vertices(str(path), node, vertices, faces)
        bones.append(Bone(node, kind, side, vertices, faces, str(path)))
    if not bones:
        names = ", ".join(seen) or "none"
        raise SkeletonError(path, "nodes", f"no pelvis, femur or tibia among the nodes ({names})",
                            "name the nodes femur_l, tibia_r, pelvis... or pass --mesh femur_l=PATH")
    return bones


def load_bones(scene: str | Path | None = None, meshes: dict[str, str | Path] | None = None,
               units: str = "m") -> tuple[list[Bone], str]:
    """The bones of a scene file and/or of single-bone mesh files.

    Parameters
    ----------
    scene : str or Path, optional
        A .glb/.gltf scene (metres), or one mesh file named after its bone.
    meshes : dict, optional
        Role (``femur_l``, ``tibia_r``, ``pelvis``...) -> mesh file.
    units : {"m", "cm", "mm"}
        Unit of the mesh files (a glTF scene is always metres).

    Returns
    -------
    bones : list of Bone
    source : str
        The input, as the provenance names it.
    """
    scale = _mesh_unit(units)
    bones: list[Bone] = []
    sources = []
    roles = dict(meshes or {})
    if scene is not None:
        scene = Path(scene)
        sources.append(str(scene))
        if scene.suffix.lower() in SCENE_SUFFIXES:
            bones.extend(_scene_bones(scene))
        elif scene.suffix.lower() in MESH_SUFFIXES:
            roles[scene.stem] = scene
        else:
            raise InputError(scene, "-", f"unknown mesh format {scene.suffix!r}",
                             "give .glb/.gltf, .obj, .stl or .ply files")
    for role, mesh_path in roles.items():
        mesh_path = Path(mesh_path)
        kind, side = identify(role)
        if kind is None:
            raise InputError(mesh_path, role, "does not name a pelvis, femur, tibia, fibula or talus",
                             "use femur_l=PATH, tibia_r=PATH, fibula_l=PATH, talus_r=PATH...")
        mesh = _load(mesh_path)
        vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float)
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
        _check_vertices(str(mesh_path), role, vertices, faces)
        bones.append(Bone(role, kind, side, vertices * scale, faces, str(mesh_path)))
        if str(mesh_path) not in sources:
            sources.append(str(mesh_path))
    return bones, SOURCES_SEPARATOR.join(sources)


def _by_kind(bones: list[Bone]) -> dict[tuple[str, str | None], Bone]:
    found: dict[tuple[str, str | None], Bone] = {}
    for bone in bones:
        key = (bone.kind, None if bone.kind == "pelvis" else bone.side)
        if key in found and bone.kind == "pelvis":  # hip bones and sacrum: one pelvis
            other = found[key]
            faces = np.vstack([other.faces, bone.faces + len(other.vertices)])
            found[key] = Bone("pelvis", "pelvis", None, np.vstack([other.vertices, bone.vertices]), faces, other.source)
        elif key in found:
            raise SkeletonError(bone.source, bone.name, f"a second {bone.kind} {bone.side or ''} (also {found[key].name})",
                                "give one bone per side, named with its side")
        else:
            found[key] = bone
    return found


def _to_internal(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """3x3 rotation from the scene's axes to the internal ones (rows: x forward, y left, z up)."""
    return np.stack([forward, np.cross(up, forward), up])


def _leg(femur_bone: Bone, tibia_bone: Bone, pelvis: Bone | None, up: np.ndarray, forward: np.ndarray,
         lateral: np.ndarray, fibula: Bone | None = None,
         talus: Bone | None = None) -> tuple[dict[str, np.ndarray], bool, list[str], str]:
    """One leg's landmarks (scene axes), whether its tibia stands under its femur, the warnings, and
    what the ankle centre was measured on."""
    hint = pelvis.vertices.mean(axis=0) if pelvis is not None else femur_bone.vertices.mean(axis=0) + up
    femur_frame = principal_frame(femur_bone.vertices, femur_bone.faces, hint, femur_bone.source, femur_bone.name)
    femur, notes = femur_landmarks(femur_bone.vertices, femur_frame, forward, lateral, femur_bone.name)
    tibia_frame = principal_frame(tibia_bone.vertices, tibia_bone.faces, femur["knee"], tibia_bone.source,
                                  tibia_bone.name)
    assembled = _under(tibia_bone, tibia_frame, femur["knee"]) and tibia_frame.axis @ (femur["hip"] - femur["knee"]) > 0
    if not assembled:  # a loose tibia: its proximal end is the upper one
        tibia_frame = principal_frame(tibia_bone.vertices, tibia_bone.faces, tibia_bone.vertices.mean(axis=0) + up,
                                      tibia_bone.source, tibia_bone.name)
    tibia, tibia_notes, ankle_from = tibia_landmarks(
        tibia_bone.vertices, tibia_frame, lateral, femur["knee"] if assembled else None, tibia_bone.name,
        None if fibula is None else fibula.vertices, None if talus is None else (talus.vertices, talus.faces))
    return {**femur, **{k: v for k, v in tibia.items() if k != "knee"}, "tibia_knee": tibia["knee"]}, assembled, \
        notes + tibia_notes, ankle_from


def _under(tibia: Bone, frame: Frame, knee: np.ndarray) -> bool:
    """Whether the femur's knee centre sits on the tibia's proximal end (within 15 % of its length)."""
    top = tibia.vertices[frame.along >= frame.along.max() - 0.04 * frame.length].mean(axis=0)
    return bool(np.linalg.norm(knee - top) < 0.15 * frame.length)


def measure(bones: list[Bone], source: str, up: np.ndarray, forward: np.ndarray, name: str = "",
            sha256: str | None = None) -> tuple[Target, list[str]]:
    """Measure a target skeleton from its bones (the landmarks: :mod:`gaitexport.targets.landmarks`).

    Parameters
    ----------
    bones : list of Bone
    source : str
    up, forward : (3,) float arrays
        The scene's vertical and walking direction.
    name : str
        The skeleton's name (default: the source's stem).

    Returns
    -------
    target : Target
        Femur: hip centre to knee centre; tibia: knee centre to ankle centre (the tibia's knee
        centre is the femur's when the bones are assembled).
    warnings : list of str
        Implausible lengths (probably a wrong unit); landmarks that could not be measured and what
        was assumed instead.

    Raises
    ------
    SkeletonError
        No femur or no tibia, or a bone the landmarks cannot be found on.
    """
    found = _by_kind(bones)
    sides = [s for s in ("left", "right") if ("femur", s) in found and ("tibia", s) in found]
    if not sides:
        seen = ", ".join(f"{b.kind} {b.side or '(no side)'} ({b.name})" for b in bones)
        raise SkeletonError(source, "bones", f"needs a femur and a tibia of one side with its side in the name; found {seen}",
                            "name them femur_l / tibia_l (or _r), or pass --mesh femur_l=PATH --mesh tibia_l=PATH")
    pelvis = found.get(("pelvis", None))
    to_internal = _to_internal(up, forward)
    left = np.cross(up, forward)
    landmarks: dict[str, np.ndarray] = {}
    lengths: dict[str, tuple[float, float]] = {}
    stance: list[tuple[float, float]] = []
    assumed: list[str] = []
    ankles: list[str] = []
    for side in sides:
        leg, assembled, notes, ankle_from = _leg(found[("femur", side)], found[("tibia", side)], pelvis, up, forward,
                                                 left if side == "left" else -left, found.get(("fibula", side)),
                                                 found.get(("talus", side)))
        assumed += notes
        ankles.append(f"the {side} ankle centre from {ankle_from}")
        landmarks.update({f"{key}_{side}": point for key, point in leg.items()})
        lengths[side] = (float(np.linalg.norm(leg["hip"] - leg["knee"])),
                         float(np.linalg.norm(leg["tibia_knee"] - leg["ankle"])))
        if assembled:
            angles = sagittal_angles(to_internal @ leg["hip"], to_internal @ leg["knee"], to_internal @ leg["ankle"])
            stance.append(tuple(float(a) for a in angles))
    for side in ("left", "right"):
        lengths.setdefault(side, lengths[sides[0]])
    notes = []
    messages = [f"{source}: femur_{s}: measures {lengths[s][0] / CM:.1f} cm, outside 5-80 cm; check the mesh's "
                f"unit (--units)" for s in sides if not FEMUR_RANGE_M[0] <= lengths[s][0] <= FEMUR_RANGE_M[1]]
    messages += [f"{source}: {note}" for note in assumed]
    defaults = list(assumed)
    if len(sides) == 1:
        notes.append(f"the {sides[0]} side was measured and mirrored")
    hip_spacing = _hip_spacing(landmarks, sides, pelvis)
    if hip_spacing is None:
        leg_length = np.mean([sum(lengths[s]) for s in ("left", "right")])
        hip_spacing = HIP_SPACING_RATIO * leg_length
        defaults.append(f"hip_spacing = {HIP_SPACING_RATIO} x leg length (no pelvis or second femur)")
    if stance:
        rest_hip, rest_knee = np.mean(stance, axis=0)
    else:
        rest_hip, rest_knee = (math.radians(a) for a in DEFAULT_REST_DEG)
        defaults.append(f"{STANCE_DEFAULT_NOTE} (bones not assembled)")
    skeleton = Skeleton(lengths["left"][0], lengths["right"][0], lengths["left"][1], lengths["right"][1],
                        hip_spacing, float(rest_hip), float(rest_knee), name=name or Path(source.split(SOURCES_SEPARATOR)[0]).stem)
    notes.append("measured by gaitexport measure from bone meshes")
    notes += ankles
    meshes = bone_meshes(found, landmarks, sides, up, forward)
    return Target(skeleton, source, sha256, defaults, landmarks, "; ".join(notes), meshes), messages


def _frame(origin: np.ndarray, along: np.ndarray, lateral: np.ndarray, left: np.ndarray) -> np.ndarray:
    """4x4 bone frame: z along ``along``, y the part of ``lateral`` across it, pointing left."""
    z = along / np.linalg.norm(along)
    y = lateral - (lateral @ z) * z
    y /= np.linalg.norm(y)
    if y @ left < 0:
        y = -y
    frame = np.eye(4)
    frame[:3, :3] = np.stack([np.cross(y, z), y, z], axis=1)
    frame[:3, 3] = origin
    return frame


def bone_meshes(found: dict, landmarks: dict[str, np.ndarray], sides: list[str], up: np.ndarray,
                 forward: np.ndarray) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """The measured bones in their joints' frames (the assets' rest pose), internal axes.

    Femur: origin at the femoral head centre, z from the knee centre to it, y along the condyles'
    axis; tibia: origin at the knee centre, z from the ankle centre to it, y the femur's;
    pelvis: centred between the hip centres, the scene's axes. A side measured alone is mirrored."""
    to_internal = _to_internal(up, forward)
    left = np.array([0.0, 1.0, 0.0])
    point = {k: to_internal @ v for k, v in landmarks.items()}
    meshes: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
    for side in sides:
        s = side[0].upper()
        femur = _frame(point[f"hip_{side}"], point[f"hip_{side}"] - point[f"knee_{side}"],
                       point[f"condyle_b_{side}"] - point[f"condyle_a_{side}"], left)
        tibia = _frame(point[f"tibia_knee_{side}"], point[f"tibia_knee_{side}"] - point[f"ankle_{side}"], femur[:3, 1],
                       left)
        for name, joint, bone, frame in ((f"Femur{s}", f"Pelvis/Hip{s}", found[("femur", side)], femur),
                                         (f"Tibia{s}", f"Pelvis/Hip{s}/Knee{s}", _with_fibula(found, side), tibia)):
            vertices = (bone.vertices @ to_internal.T - frame[:3, 3]) @ frame[:3, :3]
            meshes[name] = (joint, vertices, bone.faces)
    if len(sides) == 1:
        s, o = sides[0][0].upper(), "R" if sides[0] == "left" else "L"
        for kind in ("Femur", "Tibia"):
            joint, vertices, faces = meshes[f"{kind}{s}"]
            mirrored_joint = joint.replace(f"Hip{s}", f"Hip{o}").replace(f"Knee{s}", f"Knee{o}")
            meshes[f"{kind}{o}"] = (mirrored_joint, vertices * [1.0, -1.0, 1.0], faces[:, ::-1].copy())
    pelvis = found.get(("pelvis", None))
    if pelvis is not None:
        hips = [point[f"hip_{side}"] for side in sides]
        centre = np.mean(hips, axis=0) if len(hips) == 2 else None
        if centre is not None:
            meshes["Pelvis"] = ("Pelvis", pelvis.vertices @ to_internal.T - centre, pelvis.faces)
    return meshes


def _with_fibula(found: dict, side: str) -> Bone:
    """The tibia of a side, with its fibula's mesh when the fibula is a bone of its own (it moves with the tibia)."""
    tibia, fibula = found[("tibia", side)], found.get(("fibula", side))
    if fibula is None:
        return tibia
    return Bone(tibia.name, "tibia", side, np.vstack([tibia.vertices, fibula.vertices]),
                np.vstack([tibia.faces, fibula.faces + len(tibia.vertices)]), tibia.source)


def _hip_spacing(landmarks: dict[str, np.ndarray], sides: list[str], pelvis: Bone | None) -> float | None:
    if len(sides) == 2:
        return float(np.linalg.norm(landmarks["hip_left"] - landmarks["hip_right"]))
    if pelvis is None:
        return None
    head = landmarks[f"hip_{sides[0]}"]
    centre = pelvis.vertices.mean(axis=0)
    axes = np.linalg.eigh(np.cov((pelvis.vertices - centre).T))[1]
    lateral = axes[:, int(np.argmax(np.abs(axes.T @ (head - centre))))]
    return float(2.0 * abs((head - centre) @ lateral))


def _mesh_unit(units: str) -> float:
    """Metres per unit of mesh files: ``m``, ``cm`` or ``mm``.

    Raises
    ------
    InputError
        Another unit.
    """
    scale = unit_scale(units)
    if scale not in (1.0, CM, MM):
        raise InputError("-", "units", f"{units!r} is not a length unit gaitexport reads", "use m, cm or mm")
    return scale


def _vtp_bones(roles: dict[str, str | Path], units: str) -> list[Bone]:
    """Bones of OpenSim .vtp mesh files (read by :func:`gaitexport.io.vtp.read_vtp`), one per role."""
    from ..io.vtp import read_vtp

    scale = _mesh_unit(units)
    bones = []
    for role, mesh_path in roles.items():
        kind, side = identify(role)
        if kind is None:
            raise InputError(mesh_path, role, "does not name a pelvis, femur, tibia, fibula or talus",
                             "use femur_l=PATH, tibia_r=PATH, fibula_l=PATH, talus_r=PATH...")
        vertices, faces = read_vtp(mesh_path)
        _check_vertices(str(mesh_path), role, vertices, faces)
        bones.append(Bone(role, kind, side, vertices * scale, faces, str(mesh_path)))
    return bones


def measure_files(scene: str | Path | None, meshes: dict[str, str | Path] | None = None, units: str = "m",
                  up: str | None = None, forward: str | None = None, name: str = "") -> tuple[Target, list[str]]:
    """Load and measure (the ``gaitexport measure`` job): see :func:`load_bones` and :func:`measure`.

    ``up``/``forward`` name axes (``"y"``, ``"-z"``...); the defaults are glTF's (+Y, +Z) for a glTF
    scene, OpenSim's (+Y, +X) for .vtp files only, and +Z, -Y for other mesh files.
    """
    roles = dict(meshes or {})
    if scene is not None and Path(scene).suffix.lower() == ".vtp":
        roles[Path(scene).stem] = scene
    vtp = {role: path for role, path in roles.items() if Path(path).suffix.lower() == ".vtp"}
    others = {role: path for role, path in roles.items() if role not in vtp}
    rest_scene = None if scene is not None and Path(scene).suffix.lower() == ".vtp" else scene
    bones, source = load_bones(rest_scene, others, units) if rest_scene is not None or others else ([], "")
    bones += _vtp_bones(vtp, units)
    source = SOURCES_SEPARATOR.join([source] * bool(source) + [str(p) for p in vtp.values()])
    gltf = scene is not None and Path(scene).suffix.lower() in SCENE_SUFFIXES
    opensim = bool(vtp) and not others and rest_scene is None
    up_name = up or ("y" if gltf or opensim else "z")
    forward_name = forward or ("z" if gltf else "x" if opensim else "-y")
    for field, value in (("up", up_name), ("forward", forward_name)):
        if value not in AXES:
            raise InputError("-", field, f"{value!r} is not an axis", f"use one of {', '.join(AXES)}")
    up_axis, forward_axis = np.array(AXES[up_name], float), np.array(AXES[forward_name], float)
    if abs(up_axis @ forward_axis) > 0:
        raise InputError("-", "forward", f"{forward_name!r} is not perpendicular to the up axis {up_name}",
                         "give a horizontal axis")
    sha = file_sha256(scene) if scene is not None and Path(scene).is_file() else None
    return measure(bones, source, up_axis, forward_axis, name, sha)


def read_target(path: Path | None, options: TargetOptions) -> tuple[Target, list[str]]:
    """The target measured from a bone scene or mesh files (``path`` None: the meshes of ``options``
    alone; :data:`gaitexport.targets.TARGET_READERS`'s reader)."""
    if options.joints is not None:
        raise InputError("-", "joints", "a joint map applies to a rigged character only",
                         "give a .glb/.gltf with a skin or a UsdSkel .usda/.usdc")
    return measure_files(path, options.meshes, options.units, options.up, options.forward, options.name)
