"""An OpenSim model (.osim, 4.x format) as the target skeleton: joint centres from its joints.

The model is posed at its default coordinate values by forward kinematics of its joint frames
(each joint: parent body -> parent offset frame -> the joint's own transform at the default
coordinates -> child offset frame^-1 -> child body). The joint centres are the origins of the
joints' child frames at that pose:

* hip: the joint whose child is a femur (``hip_r``), its centre in the pelvis;
* knee: the joint whose child is a tibia (``knee_r``, ``walker_knee_r``): a CustomJoint whose
  translations are splines of the knee angle is evaluated at the knee coordinate's default value
  (the model's rest angle), so the centre is the one point the femur ends on and the tibia starts
  from;
* ankle: the joint whose parent is the tibia and whose child is the talus (``ankle_r``).

A model written by OpenSim's Scale tool holds scaled frame translations and
``MultiplierFunction`` wrappers around the knee's splines: both are read as written. Euler angles
of the offset frames are body-fixed X-Y-Z (OpenSim's convention); CustomJoint rotations are
applied in their order, each about its axis in the frame the previous one left.

Bone meshes listed in the model (``<Mesh><mesh_file>``, ``.vtp``) are looked up in the model's
folder and its ``Geometry/`` folder only, scaled by their ``scale_factors``, and placed at the
default pose; the ones found are carried into the assets.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SkeletonError
from ..io.files import file_sha256
from ..io.osim import OsimJoint, read_osim_joints, spatial_transform, transform, vector
from ..model.rotations import rotation_about
from .target import DEFAULT_REST_DEG, STANCE_DEFAULT_NOTE, Target, TargetOptions, check_alone

__all__ = ["OsimModel", "read_osim_model", "leg_joints", "target_from_osim", "mesh_path"]

_REMEDY = "give an OpenSim 4 model (.osim) with pelvis, femur and tibia bodies joined by hip, knee and ankle joints"


@dataclass
class OsimModel:
    """An OpenSim model posed at its default coordinates.

    Attributes
    ----------
    name : str
    source : str
    sha256 : str
    joints : dict of str to OsimJoint
    body_poses : dict of str to (4, 4) float array
        Each body's frame in the ground frame at the default pose (metres, OpenSim axes: +Y up,
        +X forward).
    meshes : dict of str to list of (str, (3,) float array)
        Body name -> its mesh files and scale factors.
    """

    name: str
    source: str
    sha256: str
    joints: dict[str, OsimJoint]
    body_poses: dict[str, np.ndarray] = field(default_factory=dict)
    meshes: dict[str, list[tuple[str, np.ndarray]]] = field(default_factory=dict)

    def joint_centre(self, joint: str) -> np.ndarray:
        """(3,) ground position of a joint's centre (its child frame's origin), metres."""
        entry = self.joints[joint]
        return (self.body_poses[entry.child] @ entry.child_offset)[:3, 3]

    def child_joint(self, body: str) -> OsimJoint | None:
        """The joint that moves a body."""
        return next((j for j in self.joints.values() if j.child == body), None)


def _defaults(source: str, joint: ElementTree.Element) -> dict[str, float]:
    values = {}
    for coordinate in joint.iter("Coordinate"):
        try:
            values[coordinate.get("name", "")] = float(coordinate.findtext("default_value", "0"))
        except ValueError:
            raise SkeletonError(source, f"{coordinate.get('name')}/default_value", "is not a number", _REMEDY) from None
    return values


def _custom_transform(source: str, joint: ElementTree.Element, coordinates: dict[str, float]) -> np.ndarray:
    """A CustomJoint's child frame in its parent frame at ``coordinates`` (radians, metres), (4, 4)."""
    try:
        return spatial_transform(source, joint, coordinates, SkeletonError)
    except SkeletonError as exc:  # a function that cannot be evaluated: said as a model that cannot be posed
        raise SkeletonError(source, exc.field, f"cannot be posed: {exc.problem}", exc.remedy) from None


def _joint_transform(source: str, joint: OsimJoint) -> np.ndarray:
    """The joint's child frame in its parent frame at the default coordinates, (4, 4)."""
    coordinates = _defaults(source, joint.element)
    if joint.kind == "CustomJoint":
        return _custom_transform(source, joint.element, coordinates)
    values = list(coordinates.values())
    if joint.kind == "PinJoint":
        return transform(rotation_about(np.array([0.0, 0.0, 1.0]), values[0] if values else 0.0), np.zeros(3))
    if any(abs(v) > 0 for v in values):
        raise SkeletonError(source, joint.name, f"a {joint.kind} with non-zero default coordinates is not posed",
                            "set its coordinates' default values to 0")
    return np.eye(4)


def read_osim_model(path: str | Path) -> OsimModel:
    """Read an OpenSim model and pose it at its default coordinates.

    Raises
    ------
    SkeletonError
        Unreadable, not an OpenSim 4 model, a joint chain that does not reach the ground, or
        functions and joint types that cannot be evaluated.
    """
    path = Path(path)
    parsed = read_osim_joints(path, SkeletonError)
    source, joints = parsed.source, parsed.joints
    meshes = {body.get("name", ""): [(mesh.findtext("mesh_file", "").strip(),
                                      vector(source, mesh, "scale_factors", f"{body.get('name')}/Mesh", SkeletonError,
                                             "1 1 1"))
                                     for mesh in body.iter("Mesh")]
              for body in parsed.model.iterfind("BodySet/objects/Body")}
    result = OsimModel(parsed.name, source, file_sha256(path), joints, meshes=meshes)
    try:
        result.body_poses = _poses(source, joints)
    except (ValueError, IndexError, ZeroDivisionError, np.linalg.LinAlgError) as exc:  # malformed numbers
        raise SkeletonError(source, "JointSet", f"cannot be posed ({type(exc).__name__}: {str(exc)[:80]})",
                            _REMEDY) from None
    if not all(np.isfinite(pose).all() for pose in result.body_poses.values()):
        raise SkeletonError(source, "JointSet", "a non-finite value in the joint frames", _REMEDY)
    return result


def _poses(source: str, joints: dict[str, OsimJoint]) -> dict[str, np.ndarray]:
    poses = {"ground": np.eye(4)}
    pending = list(joints.values())
    while pending:
        ready = [j for j in pending if j.parent in poses]
        if not ready:
            names = ", ".join(j.name for j in pending[:4])
            raise SkeletonError(source, "JointSet", f"joints not connected to the ground ({names})", _REMEDY)
        for joint in ready:
            poses[joint.child] = (poses[joint.parent] @ joint.parent_offset @ _joint_transform(source, joint)
                                  @ np.linalg.inv(joint.child_offset))
            pending.remove(joint)
    return poses


def leg_joints(model: OsimModel, side: str) -> tuple[OsimJoint, OsimJoint, OsimJoint]:
    """The hip, knee and ankle joints of one side (found by the bodies they join, not by name)."""
    from .bones import identify

    bodies = {identify(name): name for name in model.body_poses if name != "ground"}
    femur, tibia = bodies.get(("femur", side)), bodies.get(("tibia", side))
    hip, knee = model.child_joint(femur) if femur else None, model.child_joint(tibia) if tibia else None
    below = [j for j in model.joints.values() if tibia and j.parent == tibia and "patella" not in j.child.lower()]
    ankle = next((j for j in below if "talus" in j.child.lower()), below[0] if below else None)
    missing = [what for what, joint in (("hip", hip), ("knee", knee), ("ankle", ankle)) if joint is None]
    if missing:
        raise SkeletonError(model.source, "JointSet", f"no {', '.join(missing)} joint on the {side} side "
                            f"(femur body {femur}, tibia body {tibia})", _REMEDY)
    return hip, knee, ankle


def mesh_path(folder: Path, mesh_file: str) -> Path | None:
    """A mesh file the model names, in its folder or its Geometry/ folder (nowhere else: only its
    name is used, and a link that leads out of the model's folder is not followed)."""
    name = Path(mesh_file.replace("\\", "/")).name
    inside = folder.resolve()
    return next((p for p in (folder / "Geometry" / name, folder / name)
                 if name and p.is_file() and p.resolve().is_relative_to(inside)), None)


def _placed_bones(model: OsimModel, bodies: dict[tuple[str, str | None], str]) -> tuple[list, list[str]]:
    """The model's bone meshes (.vtp) at the default pose, ground axes; and what was not found."""
    from ..io.vtp import read_vtp
    from .bones import Bone

    folder, bones, absent = Path(model.source).parent, [], []
    for (kind, side), body in bodies.items():
        pose = model.body_poses[body]
        for mesh_file, scale in model.meshes.get(body, []):
            path = mesh_path(folder, mesh_file)
            if path is None or path.suffix.lower() != ".vtp":
                absent.append(mesh_file)
                continue
            vertices, faces = read_vtp(path)
            vertices = (vertices * scale) @ pose[:3, :3].T + pose[:3, 3]
            bones.append(Bone(body, kind, side, vertices, faces, str(path)))
    return bones, absent


def _merged(bones: list) -> dict:
    """Kind and side -> one Bone (a tibia with its fibula, a pelvis of several meshes)."""
    from .bones import Bone

    found = {}
    for bone in bones:
        key = (bone.kind, bone.side)
        if key in found:
            other = found[key]
            bone = Bone(other.name, other.kind, other.side, np.vstack([other.vertices, bone.vertices]),
                        np.vstack([other.faces, bone.faces + len(other.vertices)]), other.source)
        found[key] = bone
    return found


def target_from_osim(path: str | Path, name: str = "") -> tuple[Target, list[str]]:
    """The target skeleton of an OpenSim model: joint centres at the default pose.

    Returns
    -------
    target : Target
        Lengths between the model's joint centres; rest stance: :data:`gaitexport.targets.target.DEFAULT_REST_DEG` (a
        default: a model's default pose is not a standing posture); bone meshes when the model's
        .vtp files are beside it.
    warnings : list of str
    """
    from ..model.chain import Skeleton
    from .bones import bone_meshes

    model = read_osim_model(path)
    landmarks, lengths, bodies = {}, {}, {}
    for side in ("left", "right"):
        hip, knee, ankle = leg_joints(model, side)
        centres = [model.joint_centre(j.name) for j in (hip, knee, ankle)]
        lateral = np.array([0.0, 0.0, 1.0 if side == "right" else -1.0])
        landmarks.update({f"hip_{side}": centres[0], f"knee_{side}": centres[1], f"tibia_knee_{side}": centres[1],
                          f"ankle_{side}": centres[2], f"condyle_a_{side}": centres[1] - 0.04 * lateral,
                          f"condyle_b_{side}": centres[1] + 0.04 * lateral})
        lengths[side] = (float(np.linalg.norm(centres[0] - centres[1])), float(np.linalg.norm(centres[1] - centres[2])))
        bodies.update({("femur", side): knee.parent, ("tibia", side): knee.child, ("pelvis", None): hip.parent})
    skeleton = Skeleton(lengths["left"][0], lengths["right"][0], lengths["left"][1], lengths["right"][1],
                        float(np.linalg.norm(landmarks["hip_left"] - landmarks["hip_right"])),
                        *(math.radians(a) for a in DEFAULT_REST_DEG), name=name or model.name)
    bones, absent = _placed_bones(model, bodies)
    warnings = [f"{path}: bone meshes not found beside the model (in its folder or Geometry/): "
                f"{', '.join(sorted(set(absent)))}; the assets carry the bones found"] if absent else []
    found = _merged(bones)
    sides = [s for s in ("left", "right") if ("femur", s) in found and ("tibia", s) in found]
    up, forward = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    meshes = bone_meshes(found, landmarks, sides, up, forward) if sides else {}
    defaults = [f"{STANCE_DEFAULT_NOTE} (an OpenSim model's default pose is not a standing posture)"]
    notes = (f"joint centres of the OpenSim model {model.name} at its default pose (hip in the pelvis, knee at its "
             "default angle, ankle in the tibia)")
    return Target(skeleton, str(path), model.sha256, defaults, landmarks, notes, meshes, model=Path(path)), warnings


def read_target(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    """The target of an OpenSim model (:data:`gaitexport.targets.TARGET_READERS`'s reader)."""
    check_alone(options, "an OpenSim model")
    return target_from_osim(path, options.name)
