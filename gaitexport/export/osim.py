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
* the pelvis joint's child frame at the centre between the hips: ``pelvis_tx/ty/tz`` of the .mot
  are the chain's root, the pelvis centre, and its rotations turn about it;
* the default pose the rest stance standing on the ground (the rigs' rest pose).

The chain's DOFs are Gait2392's coordinates with the same axes and signs (see
:mod:`gaitexport.model.chain`), so that the .mot's columns drive the model unchanged: its knee and
ankle centres are the walk's at every frame. The ankle, subtalar and toe joints stay at 0 (the
walk has no foot yet), as do the lumbar joint's.

When the target was read from an OpenSim model (:attr:`~gaitexport.targets.target.Target.model`; not
a target remade from an asset's record, which names its file, never its path), that model is written
instead, unchanged but for its pelvis joint's child frame, moved to the centre between its hips
(the chain's root) — so the .mot plays on the user's own model as far as its joints follow
Gait2392's conventions — and for its mesh references: only plain file names of the meshes written
beside the model are kept (:func:`_written_mesh_references`; XInclude elements are refused when the
model is read).

The events (.sto, beside the model, ``<stem>_events.sto``): OpenSim's table header, then one row
per event (time, s) and four columns ``left_foot_strike``, ``left_foot_off``, ``right_foot_strike``,
``right_foot_off``, 1 in the column of the event and 0 in the others (see
:mod:`gaitexport.export.events`).
"""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import ExportError, GaitExportError
from ..io.files import file_sha256, read_xml
from ..io.osim import MAX_OSIM_BYTES
from ..io.writing import atomic_write_bytes, atomic_write_text
from ..method.motion import Motion
from ..resources import DATA_DIR
from ..targets.osim import read_osim_model
from .events import KINDS, SIDES, gait_events
from .rig import joint_local_transforms

__all__ = ["write_osim", "write_events", "model_document", "TEMPLATE", "GAIT2392_FEMUR", "GAIT2392_TIBIA",
           "GAIT2392_HIP_SPACING", "GAIT2392_PELVIS_ORIGIN", "EVENT_COLUMNS", "pelvis_origin"]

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
        for mesh in body.iterfind("attached_geometry/Mesh"):
            mesh.find("scale_factors").text = _numbers(scale)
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


def _centre_pelvis(joints: dict[str, ElementTree.Element], leg: float) -> None:
    """The pelvis joint's child frame where the .mot puts the pelvis (:func:`gaitexport.export.osim.pelvis_origin`):
    Gait2392's pelvis origin from the centre between the hips, in proportion to the leg, so that the
    same .mot drives this model and a Gait2392 of the target's size alike."""
    hips = [_vector(_frame(joints[f"hip_{side}"], "socket_parent_frame"), "translation") for side in ("r", "l")]
    origin = GAIT2392_PELVIS_ORIGIN * leg  # internal axes (x forward, y left, z up) -> OpenSim's (x, y up, z right)
    child = 0.5 * (hips[0] + hips[1]) + np.array([origin[0], origin[2], -origin[1]])
    _frame(joints["ground_pelvis"], "socket_child_frame").find("translation").text = _numbers(child)


def _set_defaults(joints: dict[str, ElementTree.Element], walk: Motion) -> None:
    """The default pose: the rest stance, the pelvis centre at its rest height (OpenSim's Y up)."""
    skeleton = walk.target.skeleton
    values = {"pelvis_ty": walk.rest_root()[2], "pelvis_tx": 0.0, "pelvis_tz": 0.0}
    for side in ("r", "l"):
        values[f"hip_flexion_{side}"], values[f"knee_angle_{side}"] = skeleton.rest_hip, skeleton.rest_knee
    for joint in joints.values():
        for coordinate in joint.iterfind("coordinates/Coordinate"):
            if coordinate.get("name") in values:
                coordinate.find("default_value").text = f"{values[coordinate.get('name')]:.10g}"


def _credit(model: ElementTree.Element, walk: Motion) -> None:
    credits = model.find("credits")
    credits.text = (f"Scaled by gaitexport {__version__} to {walk.target.skeleton.name} (femur, tibia, hip spacing), "
                    "the knee made a hinge of fixed length, the pelvis joint where the .mot puts it, the muscles "
                    "removed. Gait2392: " + (credits.text or ""))


def model_document(walk: Motion) -> bytes:
    """The scaled Gait2392 model of the walk's target, as .osim bytes (see the module docstring)."""
    root = ElementTree.fromstring(TEMPLATE.read_bytes())  # the package's own file
    model = root.find("Model")
    scales = _body_scales(walk)
    _scale_bodies(model, scales)
    _scale_frames(model, scales)
    joints = {joint.get("name"): joint for joint in model.iterfind("JointSet/objects/*")}
    _hinge_knees(joints, walk)
    _centre_pelvis(joints, walk.target.skeleton.leg_length)
    _set_defaults(joints, walk)
    _credit(model, walk)
    model.set("name", re.sub(r"[\\*+\s/]+", "_", walk.target.skeleton.name).strip("_") or "target")
    ElementTree.indent(root, space="\t")
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


MESH_TAGS = ("mesh_file", "geometry_file")
"""The elements that name a bone mesh's file: OpenSim 4's ``Mesh/mesh_file``, OpenSim 3's
``DisplayGeometry/geometry_file``."""


def _template_meshes() -> frozenset[str]:
    """The file names of the bone meshes the scaled Gait2392 names (``sacrum.vtp`` ... ``hat_ribs.vtp``,
    19): the meshes written beside the model (OpenSim finds them in its Geometry folder meanwhile)."""
    root = ElementTree.fromstring(TEMPLATE.read_bytes())  # the package's own file
    return frozenset(element.text.strip() for tag in MESH_TAGS for element in root.iter(tag) if element.text)


def _written_mesh_references(root: ElementTree.Element, written: frozenset[str]) -> None:
    """Remove from a model to be written every mesh (the element holding a :data:`MESH_TAGS` element)
    whose file is not one of ``written``: plain file names of the meshes written beside it. A user's
    model may name any file (``/etc/passwd``, ``../../secret.vtp``, a URL): none of it is copied into an
    asset, for whoever opens the asset to follow."""
    parents = {child: parent for parent in root.iter() for child in parent}
    for element in [e for tag in MESH_TAGS for e in root.iter(tag)]:
        mesh = parents[element]
        if (element.text or "").strip() not in written and mesh in parents:
            parents[mesh].remove(mesh)


def _input_model(walk: Motion) -> bytes:
    """The target's own .osim, its pelvis joint's child frame moved to where the .mot puts the pelvis
    (from the centre between its hips, see :func:`_centre_pelvis`).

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
    _written_mesh_references(root, _template_meshes())
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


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
    """Write the target's OpenSim model (``path``, .osim) and the gait events (``<stem>_events.sto``
    beside it), atomically; the files written."""
    path = Path(path)
    from_model = walk.target.model is not None and _chain_signs(walk.target.model)
    document = _input_model(walk) if from_model else model_document(walk)
    return [atomic_write_bytes(path, document), *write_events(walk, record, path.with_name(f"{path.stem}_events.sto"))]



def pelvis_origin(walk: Motion) -> np.ndarray:
    """(n_frames, 3) world position of Gait2392's pelvis origin for the walk (scaled to its leg), metres,
    internal axes."""
    pelvis = joint_local_transforms(walk)[1][:, 0]
    return walk.root + pelvis @ (GAIT2392_PELVIS_ORIGIN * walk.target.skeleton.leg_length)
