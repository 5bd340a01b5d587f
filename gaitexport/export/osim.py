"""The target as an OpenSim model (.osim) that plays the walk's .mot, and the walk's gait events (.sto).

The model is OpenSim's Gait2392 without its muscles (``data/opensim/gait2392_skeleton.osim``,
CC BY 3.0; see the NOTICE there), scaled to the target, OpenSim axes (X forward, Y up, Z right):

* each body's frames, bone meshes, mass centre, mass and inertia scaled by its segment's factor:
  femur and tibia by the target's own lengths over Gait2392's (0.396 m hip to knee at a straight
  knee, 0.430 m knee to ankle), the pelvis by the leg (femur + tibia, over 0.826 m) forward and up
  and by the hip spacing (over 0.167 m) across, the feet and the torso by the leg; mass by the
  product of the factors, inertia by mass times the mean factor squared;
* the knee a hinge of fixed length (Gait2392's knee translates along splines of the knee angle,
  up to 27 mm: the chain's knee does not): the tibia hangs at exactly the femur's length below
  the hip, straight down at zero angles, as in :func:`gaitexport.model.chain.forward_kinematics`;
* the pelvis joint's child frame where the .mot puts the pelvis: ``pelvis_tx/ty/tz`` of the .mot
  are Gait2392's pelvis origin (:func:`pelvis_origin`), in proportion to the leg;
* the ankle turning as the walk's does (:func:`gaitexport.method.feet.ankle_rotations`): its
  dorsiflexion about the chain's lateral axis (OpenSim's Z; Gait2392's axes are oblique), then the
  foot's turn and tilt against the shank (:data:`ANKLE_TURNS`, coordinates ``ankle_adduction_r``,
  ``ankle_inversion_r``...); the toes' joint (``mtp``) a hinge about Z at the ball of the walk's foot
  (:class:`gaitexport.model.foot.Foot`);
* the default pose the rest stance, the feet flat (the ankles dorsiflexed by the shank's lean) and
  standing on the ground (OpenSim's floor, Y = 0);
* the bones: the meshes the model names are written beside it, in ``Geometry/`` (ASCII VTK PolyData,
  ``<stem>_<bone>.vtp``, in the frame of the body they are attached to, scaled): the target's own
  where it was measured from bones, else gaitexport's generated shapes, the same as the USD and glTF
  assets carry (:func:`gaitexport.export.rig.segment_shapes`); the torso, which those have not, has
  none.

The chain's DOFs are Gait2392's coordinates with the same axes and signs (see
:mod:`gaitexport.model.chain`), so that the .mot's columns drive the model unchanged: its knee and
ankle centres, heels and toes are the walk's at every frame. The subtalar joint and the lumbar
joint's three coordinates stay at 0 (the walk has neither).

When the target was read from an OpenSim model (:attr:`~gaitexport.targets.target.Target.model`; not
a target remade from an asset's record, which names its file, never its path), that model is written
instead, unchanged but for its pelvis joint's child frame, moved to the centre between its hips
(the chain's root) — so the .mot plays on the user's own model as far as its joints follow
Gait2392's conventions — and its meshes: those found beside it (in its folder or its
``Geometry/``, .vtp) are written again in ``Geometry/``, the references to every other file removed
(OpenSim 4's ``Mesh`` and OpenSim 3's ``DisplayGeometry`` alike: :func:`_mesh_references`), so that no
file a user's model names (``/etc/passwd``, ``../../secret.vtp``, a URL) is referenced by the asset;
XInclude elements are refused when the model is read.

The events (.sto, beside the model, ``<stem>_events.sto``): OpenSim's table header, then one row
per event (time, s) and four columns ``left_foot_strike``, ``left_foot_off``, ``right_foot_strike``,
``right_foot_off``, 1 in the column of the event and 0 in the others (see
:mod:`gaitexport.export.events`).
"""

from __future__ import annotations

import copy
import io
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import ExportError, GaitExportError, SkeletonError
from ..io.files import file_sha256, read_xml
from ..io.osim import MAX_OSIM_BYTES
from ..io.vtp import read_vtp, vtp_text
from ..io.writing import atomic_write_bytes, atomic_write_text
from ..method.motion import Motion
from ..model.rotations import body_xyz_rotation
from ..resources import DATA_DIR
from ..targets.osim import mesh_path, read_osim_model
from ..units import LENGTH_DECIMALS, quantised
from .events import KINDS, SIDES, gait_events
from .rig import joint_local_transforms, segment_shapes

__all__ = ["write_osim", "write_events", "model_document", "TEMPLATE", "GAIT2392_FEMUR", "GAIT2392_TIBIA",
           "GAIT2392_HIP_SPACING", "GAIT2392_PELVIS_ORIGIN", "EVENT_COLUMNS", "GEOMETRY", "TO_OPENSIM",
           "pelvis_origin", "ANKLE_TURNS", "ankle_coordinates"]

TEMPLATE = DATA_DIR / "opensim" / "gait2392_skeleton.osim"
GAIT2392_FEMUR = 0.396
"""Gait2392's hip-to-knee distance at a straight knee (knee_r's translation2 at 0), metres."""
GAIT2392_TIBIA = 0.43
"""Gait2392's knee-to-ankle distance (ankle_r's frame in the tibia), metres."""
GAIT2392_HIP_SPACING = 0.167
"""Distance between Gait2392's hip centres (hip_r and hip_l at z = +/-0.0835 in the pelvis), metres."""
GAIT2392_PELVIS_ORIGIN = np.array([0.0707, 0.0, 0.0661]) / 0.8259
"""Gait2392's pelvis origin from the mid-point of its hip centres, in the pelvis's frame (internal
axes: x forward, z up), per metre of leg (femur + tibia): the hips sit at (-0.0707, -0.0661,
+/-0.0835) m in its pelvis (gait2392_millard2012muscle.osim, ``hip_r``/``hip_l`` parent frames),
on legs of 0.3959 + 0.43 m."""
EVENT_COLUMNS = tuple(f"{side}_{kind}" for side in SIDES for kind in KINDS)
"""The event columns of the .sto, after ``time``."""
GEOMETRY = "Geometry"
"""The folder beside the model that holds its meshes (where OpenSim looks for them)."""
TO_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Internal axes (x forward, y left, z up) -> OpenSim's (X forward, Y up, Z right)."""
_BODIES = {"Pelvis": "pelvis", "Hip": "femur", "Knee": "tibia", "Ankle": "calcn", "Ball": "toes"}
"""A rig joint (:data:`gaitexport.export.rig.JOINTS`, its side letter off) -> the body its bones go on
(the foot's on the calcaneus, which the subtalar joint, at 0, holds to the talus)."""
_CENTRES = {"Hip": "hip", "Knee": "knee", "Ankle": "ankle", "Ball": "mtp"}
"""A rig joint -> the model's joint at its centre (the pelvis's: between the hips)."""
_REMEDY = "give the model the walk was made from, unchanged, or a target of another kind"


def _numbers(values: np.ndarray) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _vector(element: ElementTree.Element, tag: str) -> np.ndarray:
    return np.array(element.findtext(tag, "0 0 0").split(), dtype=float)


def _body_scales(walk: Motion) -> dict[str, np.ndarray]:
    """Scale factors (X, Y, Z) per body of the template."""
    skeleton = walk.target.skeleton
    leg = skeleton.leg_length / (GAIT2392_FEMUR + GAIT2392_TIBIA)
    scales = {"pelvis": np.array([leg, leg, skeleton.hip_spacing / GAIT2392_HIP_SPACING]),
              "torso": np.full(3, leg)}
    for side, femur, tibia in (("r", skeleton.femur_right, skeleton.tibia_right),
                               ("l", skeleton.femur_left, skeleton.tibia_left)):
        scales[f"femur_{side}"] = np.full(3, femur / GAIT2392_FEMUR)
        scales[f"tibia_{side}"] = np.full(3, tibia / GAIT2392_TIBIA)
        side_leg = (femur + tibia) / (GAIT2392_FEMUR + GAIT2392_TIBIA)
        for body in ("talus", "calcn", "toes"):
            scales[f"{body}_{side}"] = np.full(3, side_leg)
    return scales


def _scale_bodies(model: ElementTree.Element, scales: dict[str, np.ndarray]) -> None:
    for body in model.iterfind("BodySet/objects/Body"):
        scale = scales[body.get("name")]
        body.find("mass_center").text = _numbers(_vector(body, "mass_center") * scale)
        mass = float(body.findtext("mass"))
        ratio = float(np.prod(scale))
        body.find("mass").text = f"{mass * ratio:.10g}"
        body.find("inertia").text = _numbers(_vector(body, "inertia") * ratio * float(np.mean(scale)) ** 2)


def _scale_frames(model: ElementTree.Element, scales: dict[str, np.ndarray]) -> None:
    for frame in model.iter("PhysicalOffsetFrame"):
        body = frame.findtext("socket_parent", "").rsplit("/", 1)[-1]
        if body in scales:
            frame.find("translation").text = _numbers(_vector(frame, "translation") * scales[body])


def _frame(joint: ElementTree.Element, socket: str) -> ElementTree.Element:
    name = joint.findtext(socket)
    return next(f for f in joint.iterfind("frames/PhysicalOffsetFrame") if f.get("name") == name)


def _hinge_knees(joints: dict[str, ElementTree.Element], walk: Motion) -> None:
    """Each knee a hinge: the femur's frame of the knee at (0, -femur, 0), no translation along the angle."""
    skeleton = walk.target.skeleton
    for side, femur in (("r", skeleton.femur_right), ("l", skeleton.femur_left)):
        knee = joints[f"knee_{side}"]
        _frame(knee, "socket_parent_frame").find("translation").text = _numbers([0.0, -femur, 0.0])
        for axis in knee.iterfind("SpatialTransform/TransformAxis"):
            if axis.get("name").startswith("translation"):
                for function in [child for child in axis if child.get("name") == "function"]:
                    axis.remove(function)
                constant = ElementTree.SubElement(axis, "Constant", name="function")
                ElementTree.SubElement(constant, "value").text = "0"
                axis.find("coordinates").text = ""


ANKLE_TURNS = ("adduction", "inversion")
"""The ankle's coordinates besides its dorsiflexion (``ankle_<turn>_r``/``_l``): the foot's turn about
the shank's long axis (toes in positive) and its tilt about the forward axis (sole inward positive),
what the walk's ankle holds besides its dorsiflexion to keep a planted foot along the walk while the
shank turns over it (:func:`gaitexport.method.feet.ankle_rotations`)."""


def ankle_coordinates(rotations: np.ndarray, side: str) -> np.ndarray:
    """(n, 3) the ankle joint's coordinates of this model, radians: dorsiflexion, adduction and
    inversion, of (n, 3, 3) ankle rotations in the shank's frame (internal axes) of a side ("r"/"l"):
    OpenSim's intrinsic Z-Y-X angles of the rotation (the ankle's axes Z, then Y and X, both mirrored
    on the left so that each sign means the same on both feet)."""
    from scipy.spatial.transform import Rotation

    turned = TO_OPENSIM @ rotations @ TO_OPENSIM.T
    angles = Rotation.from_matrix(turned).as_euler("ZYX")
    return angles * (np.array([1.0, 1.0, 1.0]) if side == "r" else np.array([1.0, -1.0, -1.0]))


def _coordinate(joint: ElementTree.Element, name: str) -> None:
    """A free coordinate ``name`` added to a joint (a copy of its first, at 0)."""
    listed = joint.find("coordinates")
    added = copy.deepcopy(listed.find("Coordinate"))
    added.set("name", name)
    added.find("default_value").text = "0"
    listed.append(added)


def _hinge_feet(joints: dict[str, ElementTree.Element]) -> None:
    """The ankles' rotations about OpenSim's Z (the chain's -y: dorsiflexion positive, as
    :func:`gaitexport.method.contacts.pitch_rotation` turns the walk's feet), then Y and X (:data:`ANKLE_TURNS`,
    mirrored on the left); the toes' joints hinges about Z (their extension positive)."""
    for side, sign in (("r", "1"), ("l", "-1")):
        ankle = {axis.get("name"): axis for axis in joints[f"ankle_{side}"].iterfind("SpatialTransform/TransformAxis")}
        ankle["rotation1"].find("axis").text = "0 0 1"
        ankle["rotation2"].find("axis").text = f"0 {sign} 0"
        ankle["rotation3"].find("axis").text = f"{sign} 0 0"
        for turn, axis in zip(ANKLE_TURNS, ("rotation2", "rotation3")):
            name = f"ankle_{turn}_{side}"
            _coordinate(joints[f"ankle_{side}"], name)
            ankle[axis].find("coordinates").text = name
            ankle[axis].remove(ankle[axis].find("Constant"))
            linear = ElementTree.SubElement(ankle[axis], "LinearFunction", name="function")
            ElementTree.SubElement(linear, "coefficients").text = " 1 0"
        toes = {axis.get("name"): axis for axis in joints[f"mtp_{side}"].iterfind("SpatialTransform/TransformAxis")}
        toes["rotation1"].find("axis").text = "0 0 1"
        toes["rotation2"].find("axis").text = "0 1 0"
        toes["rotation3"].find("axis").text = "1 0 0"


def _offset(frame: ElementTree.Element) -> np.ndarray:
    """(4, 4) a PhysicalOffsetFrame in its body (OpenSim's body-fixed X-Y-Z orientation)."""
    matrix = np.eye(4)
    matrix[:3, :3] = body_xyz_rotation(_vector(frame, "orientation"))
    matrix[:3, 3] = _vector(frame, "translation")
    return matrix


def _frame_body(frame: ElementTree.Element) -> str:
    return frame.findtext("socket_parent", "").rsplit("/", 1)[-1]


def _zero_poses(joints: dict[str, ElementTree.Element]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Every body's (4, 4) pose in the ground and every joint's (3,) centre there, metres, with all the
    coordinates at 0 (where each joint of this model is the identity: all its functions vanish there)."""
    poses, centres, pending = {"ground": np.eye(4)}, {}, list(joints.values())
    while pending:
        ready = [j for j in pending if _frame_body(_frame(j, "socket_parent_frame")) in poses]
        if not ready:  # a body no joint reaches from the ground: none in the template
            break
        for joint in ready:
            parent, child = _frame(joint, "socket_parent_frame"), _frame(joint, "socket_child_frame")
            placed = poses[_frame_body(parent)] @ _offset(parent)
            poses[_frame_body(child)] = placed @ np.linalg.inv(_offset(child))
            centres[joint.get("name")] = placed[:3, 3]
            pending.remove(joint)
    return poses, centres


def _ball_joints(joints: dict[str, ElementTree.Element], walk: Motion) -> None:
    """Each toes' joint at the ball of the walk's foot: its frame in the calcaneus where the ball is
    at zero coordinates (the ankle's centre plus the ball's offset in the foot)."""
    poses, centres = _zero_poses(joints)
    for side, s in (("right", "r"), ("left", "l")):
        ball = centres[f"ankle_{s}"] + TO_OPENSIM @ walk.feet[side].ball
        calcn = poses[f"calcn_{s}"]
        in_calcn = quantised(calcn[:3, :3].T @ (ball - calcn[:3, 3]), LENGTH_DECIMALS)  # out of a matrix kernel
        _frame(joints[f"mtp_{s}"], "socket_parent_frame").find("translation").text = _numbers(in_calcn)


def _flat_ankle(walk: Motion) -> float:
    """The ankle angle (radians, dorsiflexion positive) that sets a foot flat in the rest stance: the
    shank's lean (hip flexion + knee angle, both about the chain's -y) taken back."""
    return -(walk.target.skeleton.rest_hip + walk.target.skeleton.rest_knee)


def _centre_pelvis(joints: dict[str, ElementTree.Element], leg: float) -> None:
    """The pelvis joint's child frame where the .mot puts the pelvis (:func:`gaitexport.export.osim.pelvis_origin`):
    Gait2392's pelvis origin from the centre between the hips, in proportion to the leg, so that the
    same .mot drives this model and a Gait2392 of the target's size alike."""
    hips = [_vector(_frame(joints[f"hip_{side}"], "socket_parent_frame"), "translation") for side in ("r", "l")]
    origin = GAIT2392_PELVIS_ORIGIN * leg  # internal axes (x forward, y left, z up) -> OpenSim's (x, y up, z right)
    child = 0.5 * (hips[0] + hips[1]) + np.array([origin[0], origin[2], -origin[1]])
    _frame(joints["ground_pelvis"], "socket_child_frame").find("translation").text = _numbers(child)


def _set_defaults(joints: dict[str, ElementTree.Element], walk: Motion) -> None:
    """The default pose: the rest stance, the feet flat (:func:`_flat_ankle`), the pelvis where
    the .mot would put it for the rest pose standing on the ground (:meth:`Motion.rest_root`, the
    ankle at its standing height; OpenSim's Y up)."""
    skeleton = walk.target.skeleton
    origin = walk.rest_root() + GAIT2392_PELVIS_ORIGIN * skeleton.leg_length  # the pelvis does not turn at rest
    values = {"pelvis_tx": origin[0], "pelvis_ty": origin[2], "pelvis_tz": -origin[1]}
    for side in ("r", "l"):
        values[f"hip_flexion_{side}"], values[f"knee_angle_{side}"] = skeleton.rest_hip, skeleton.rest_knee
        values[f"ankle_angle_{side}"] = _flat_ankle(walk)
    for joint in joints.values():
        for coordinate in joint.iterfind("coordinates/Coordinate"):
            if coordinate.get("name") in values:
                coordinate.find("default_value").text = f"{values[coordinate.get('name')]:.10g}"


def _credit(model: ElementTree.Element, walk: Motion) -> None:
    credits = model.find("credits")
    measured = sorted(walk.target.bone_meshes)
    bones = (f"{', '.join(measured)} the target's own, measured from {Path(walk.target.source).name}; the others "
             if measured else "") + "gaitexport's generated shapes"
    credits.text = (f"Scaled by gaitexport {__version__} to {walk.target.skeleton.name} (femur, tibia, hip spacing), "
                    "the knee made a hinge of fixed length, the ankle and toe joints hinges about the walk's lateral "
                    "axis, the toes' joint at the ball of its foot, the pelvis joint where the .mot puts it, the "
                    f"muscles removed; the bones in {GEOMETRY}/ (not Gait2392's): {bones}. Gait2392: "
                    + (credits.text or ""))


def _bones(joints: dict[str, ElementTree.Element], walk: Motion, stem: str) -> dict[str, list[tuple[str, str]]]:
    """The walk's bone shapes (:func:`gaitexport.export.rig.segment_shapes`) in the frames of the model's
    bodies: body -> [(file name, .vtp text)]. A shape's vertices, in its rig joint's frame (internal
    axes), sit at that joint's centre in the model at zero coordinates, where the rig's joints and the
    model's bodies are all unturned."""
    poses, centres = _zero_poses(joints)
    bones: dict[str, list[tuple[str, str]]] = {}
    for name, joint, vertices, faces in segment_shapes(walk):
        kind, side = joint.rsplit("/", 1)[-1], ""
        if kind != "Pelvis":
            kind, side = kind[:-1], f"_{kind[-1].lower()}"
        centre = (0.5 * (centres["hip_r"] + centres["hip_l"]) if kind == "Pelvis" else centres[_CENTRES[kind] + side])
        body = _BODIES[kind] + side
        pose = poses[body]
        in_body = (centre + vertices @ TO_OPENSIM.T - pose[:3, 3]) @ pose[:3, :3]
        bones.setdefault(body, []).append((f"{stem}_{name}.vtp", vtp_text(in_body, faces)))
    return bones


def _mesh_references(model: ElementTree.Element, meshes: dict[str, list[tuple[str, np.ndarray]]]) -> None:
    """The model's meshes made exactly ``meshes[body]`` (file name, (3,) scale factors) on each body: the
    files written beside the model in :data:`GEOMETRY`, and no other (every other ``Mesh``, wherever
    it is attached, the ground's and frames' too, is removed, and OpenSim 3's ``DisplayGeometry``,
    which names its file in ``geometry_file``). Geometry that is not a mesh file (a sphere, a brick) is
    kept."""
    for parent in [element for element in model.iter() if element.find("Mesh") is not None
                   or element.find("DisplayGeometry") is not None]:
        for mesh in parent.findall("Mesh") + parent.findall("DisplayGeometry"):
            parent.remove(mesh)
    for body in model.iterfind("BodySet/objects/Body"):
        attached = body.find("attached_geometry")
        if attached is None:
            attached = ElementTree.SubElement(body, "attached_geometry")
        for index, (file_name, scale) in enumerate(meshes.get(body.get("name"), [])):
            mesh = ElementTree.SubElement(attached, "Mesh", name=f"{body.get('name')}_geom_{index + 1}")
            ElementTree.SubElement(mesh, "socket_frame").text = ".."
            ElementTree.SubElement(mesh, "scale_factors").text = _numbers(scale)
            appearance = ElementTree.SubElement(mesh, "Appearance")
            ElementTree.SubElement(appearance, "opacity").text = "1"
            ElementTree.SubElement(appearance, "color").text = "1 1 1"
            ElementTree.SubElement(mesh, "mesh_file").text = file_name


def _document(root: ElementTree.Element) -> bytes:
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def model_document(walk: Motion, stem: str) -> tuple[bytes, dict[str, str]]:
    """The scaled Gait2392 model of the walk's target (see the module docstring).

    Parameters
    ----------
    walk : Motion
    stem : str
        The model file's stem: its meshes are ``<stem>_<bone>.vtp``.

    Returns
    -------
    document : bytes
        The .osim file.
    meshes : dict of str to str
        The .vtp files it names (file name -> text), to be written in :data:`GEOMETRY` beside it.
    """
    root = ElementTree.fromstring(TEMPLATE.read_bytes())  # the package's own file
    model = root.find("Model")
    scales = _body_scales(walk)
    _scale_bodies(model, scales)
    _scale_frames(model, scales)
    joints = {joint.get("name"): joint for joint in model.iterfind("JointSet/objects/*")}
    _hinge_knees(joints, walk)
    _hinge_feet(joints)
    _ball_joints(joints, walk)
    _centre_pelvis(joints, walk.target.skeleton.leg_length)
    _set_defaults(joints, walk)
    bones = _bones(joints, walk, stem)
    _mesh_references(model, {body: [(name, np.ones(3)) for name, _ in files] for body, files in bones.items()})
    _credit(model, walk)
    model.set("name", re.sub(r"[\\*+\s/]+", "_", walk.target.skeleton.name).strip("_") or "target")
    ElementTree.indent(root, space="\t")
    return _document(root), {name: text for files in bones.values() for name, text in files}


def _input_model(walk: Motion, stem: str) -> tuple[bytes, dict[str, str]]:
    """The target's own .osim, its pelvis joint's child frame moved to where the .mot puts the pelvis
    (from the centre between its hips, see :func:`_centre_pelvis`), and the meshes it names that are
    found beside it (:func:`_own_meshes`), as :func:`model_document` returns them.

    Raises
    ------
    ExportError
        The model is gone, changed since the walk was made, or has no pelvis joint with an offset frame.
    """
    source = walk.target.model
    try:
        if file_sha256(source) != walk.target.source_sha256:
            raise ExportError(source, "-", "changed since the walk was made (another SHA-256)", _REMEDY)
        posed = read_osim_model(source)
        root = read_xml(source, "an OpenSim model (.osim)", ExportError, MAX_OSIM_BYTES)
        references, meshes = _own_meshes(posed, stem)
    except GaitExportError as error:
        raise ExportError(source, error.field, error.problem, _REMEDY) from None
    from ..targets.osim import leg_joints

    hips = [leg_joints(posed, side)[0] for side in ("left", "right")]
    pelvis = hips[0].parent
    centre = 0.5 * (posed.joint_centre(hips[0].name) + posed.joint_centre(hips[1].name))
    in_pelvis = (np.linalg.inv(posed.body_poses[pelvis]) @ np.r_[centre, 1.0])[:3]
    ground = next((j for j in posed.joints.values() if j.parent == "ground" and j.child == pelvis), None)
    element = next((e for e in root.iterfind("Model/JointSet/objects/*") if ground and e.get("name") == ground.name), None)
    frame = element.find(f"frames/PhysicalOffsetFrame[@name='{element.findtext('socket_child_frame')}']") \
        if element is not None else None
    if frame is None or frame.find("translation") is None:
        raise ExportError(source, "JointSet", f"no joint from the ground to the pelvis ({pelvis}) with a child "
                          "offset frame", "give an OpenSim 4 model whose pelvis joint has a PhysicalOffsetFrame")
    origin = GAIT2392_PELVIS_ORIGIN * walk.target.skeleton.leg_length  # as _centre_pelvis: where the .mot puts it
    frame.find("translation").text = _numbers(in_pelvis + np.array([origin[0], origin[2], -origin[1]]))
    _mesh_references(root.find("Model"), references)
    return _document(root), meshes


def _own_meshes(posed, stem: str) -> tuple[dict[str, list[tuple[str, np.ndarray]]], dict[str, str]]:
    """The meshes a user's model names that are found beside it (.vtp, in its folder or its Geometry/:
    :func:`gaitexport.targets.osim.mesh_path`), read and written again as ``<stem>_<name>.vtp``:
    body -> [(file name, scale factors)], and file name -> text. The others (missing, of another
    format, unreadable) are left out."""
    folder, references, meshes = Path(posed.source).parent, {}, {}
    for body, files in posed.meshes.items():
        for mesh_file, scale in files:
            found = mesh_path(folder, mesh_file)
            name = f"{stem}_{found.stem}.vtp" if found is not None and found.suffix.lower() == ".vtp" else None
            if name is not None and name not in meshes:
                try:
                    meshes[name] = vtp_text(*read_vtp(found))
                except SkeletonError:
                    name = None
            if name is not None:
                references.setdefault(body, []).append((name, scale))
    return references, meshes


def _events_table(walk: Motion, name: str) -> str:
    events = gait_events(walk)
    out = io.StringIO()
    out.write(f"{name}\nversion=1\nnRows={len(events)}\nnColumns={1 + len(EVENT_COLUMNS)}\ninDegrees=no\nendheader\n")
    out.write("\t".join(["time", *EVENT_COLUMNS]) + "\n")
    for event in events:
        flags = ["1" if column == f"{event.side}_{event.kind}" else "0" for column in EVENT_COLUMNS]
        out.write("\t".join([f"{event.time:.8f}", *flags]) + "\n")
    return out.getvalue()


def write_events(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk's gait events as an OpenSim table (.sto), atomically; the file written."""
    path = Path(path)
    return [atomic_write_text(path, _events_table(walk, path.stem))]


def _chain_signs(source: Path) -> bool:
    """Whether an input model's knees flex negative, as the chain's and the .mot's do (Gait2392's range
    reaches -120 deg; Rajagopal 2016's knee flexes positive, 0 to 120 deg): only then does the .mot
    animate the model itself; otherwise the scaled Gait2392 is written in its place."""
    try:
        root = read_xml(source, "an OpenSim model (.osim)", ExportError, MAX_OSIM_BYTES)
    except GaitExportError:
        return False
    coordinate = next((c for c in root.iter("Coordinate") if c.get("name") == "knee_angle_r"), None)
    try:
        low, high = (float(v) for v in (coordinate.findtext("range") or "").split()[:2])
    except (AttributeError, ValueError):
        return False
    return low < -0.5 and high < 0.5


def write_osim(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the target's OpenSim model (``path``, .osim), the meshes it names (in :data:`GEOMETRY`
    beside it) and the gait events (``<stem>_events.sto`` beside it), each atomically; the files
    written: the model, the events, the meshes."""
    path = Path(path)
    from_model = walk.target.model is not None and _chain_signs(walk.target.model)
    document, meshes = _input_model(walk, path.stem) if from_model else model_document(walk, path.stem)
    written = [atomic_write_bytes(path, document), *write_events(walk, record, path.with_name(f"{path.stem}_events.sto"))]
    if meshes:
        (path.parent / GEOMETRY).mkdir(exist_ok=True)
    return written + [atomic_write_text(path.parent / GEOMETRY / name, text) for name, text in sorted(meshes.items())]


def pelvis_origin(walk: Motion) -> np.ndarray:
    """(n_frames, 3) world position of Gait2392's pelvis origin for the walk (scaled to its leg), metres,
    internal axes."""
    pelvis = joint_local_transforms(walk)[1][:, 0]
    return walk.root + pelvis @ (GAIT2392_PELVIS_ORIGIN * walk.target.skeleton.leg_length)
