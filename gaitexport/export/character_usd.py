"""The walk on a user's character as UsdSkel (.usda, .usdc, .usdz): the character's own stage, or its
glTF skin made a UsdSkel character.

A UsdSkel character is written back from an anonymous copy of its root layer (nothing else is
read: :func:`gaitexport.targets.rig.open_usd_rig`), plus:

* a SkelAnimation ``Walk`` under its Skeleton, bound as its animation source, of its moving joints
  (:func:`gaitexport.export.character.local_transforms`; the others at their rest transforms);
* a ``/Walk`` Xform placed in the character's frame on its ground (the skeleton's transform to the
  world and :func:`gaitexport.export.character.placement`), holding the poulaines as in gaitexport's
  own assets (:func:`gaitexport.export.usd.poulaine_prims`) and the ground
  (:func:`gaitexport.export.usd.ground_prim`);
* the hypothesis record as ``gaitexport:*`` attributes of the default prim (the character's root) and
  in the layer's customLayerData.

A glTF character becomes a UsdSkel character: a stage with the glTF's axes (Y up, metres), a SkelRoot
``/Character`` (the default prim, holding the record) with its ``Skeleton`` (a joint per skin joint,
paths from the joints' hierarchy, names made valid, rest transforms from the scene's nodes, bind
transforms from the inverse bind matrices) and each skinned primitive as a Mesh with
``SkelBindingAPI`` (its points, triangles, normals, all its influences, its base colour as
``displayColor``); then the same animation, ``/Walk`` and record.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError
from ..method.motion import Motion
from ..targets.rig import Rig
from ..units import LENGTH_DECIMALS, quantised
from .character import WALK_ANIMATION, check_unchanged, local_transforms, placement, polar_rotations, walk_quaternions

__all__ = ["build_character_stage", "write_character_usd", "CONVERTED_ROOT"]

CONVERTED_ROOT = "/Character"
"""The SkelRoot of a glTF character written as UsdSkel."""


def _animation_path(stage, skeleton_path: str) -> str:
    name, count = f"{skeleton_path}/{WALK_ANIMATION}", 1
    while stage.GetPrimAtPath(name):
        name, count = f"{skeleton_path}/{WALK_ANIMATION}{count}", count + 1
    return name


def _animation(stage, walk: Motion, rig: Rig, skeleton, joints: list[str], rest: np.ndarray) -> None:
    """The walk as a SkelAnimation of the skeleton prim's joints, bound as its animation source."""
    from pxr import Gf, UsdSkel, Vt

    local = local_transforms(walk, rig, rest)
    scale = np.linalg.norm(rest[:, :3, :3], axis=1)
    animation = UsdSkel.Animation.Define(stage, _animation_path(stage, str(skeleton.GetPath())))
    animation.CreateJointsAttr(Vt.TokenArray(list(joints)))
    translations, rotations, scales = (animation.CreateTranslationsAttr(), animation.CreateRotationsAttr(),
                                       animation.CreateScalesAttr())
    per_joint = np.stack([walk_quaternions(polar_rotations(local[:, j, :3, :3], scale[j])) for j in range(len(joints))],
                         axis=1)
    halves = Vt.Vec3hArray([Gf.Vec3h(*map(float, s)) for s in scale])
    for frame in range(len(walk.time)):
        translations.Set(Vt.Vec3fArray(quantised(local[frame, :, :3, 3], LENGTH_DECIMALS).tolist()), frame)
        rotations.Set(Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in per_joint[frame]]),
                      frame)
        scales.Set(halves, frame)
    UsdSkel.BindingAPI.Apply(skeleton).CreateAnimationSourceRel().SetTargets([animation.GetPath()])


def _timed(stage, walk: Motion) -> None:
    stage.SetTimeCodesPerSecond(walk.fps)
    stage.SetFramesPerSecond(walk.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(len(walk.time) - 1)


def _walk_group(stage, walk: Motion, transform: np.ndarray, path: Path) -> None:
    """``/Walk``: an Xform of ``transform`` (4, 4, internal metres -> the stage's world) holding the
    poulaines and the ground."""
    from pxr import UsdGeom

    from .usd import ground_prim, poulaine_prims, usd_matrix

    if stage.GetPrimAtPath("/Walk"):
        raise ExportError(path, "/Walk", "the character already has a /Walk prim, where the poulaines go",
                          "rename that prim in the character")
    group = UsdGeom.Xform.Define(stage, "/Walk")
    group.AddTransformOp().Set(usd_matrix(transform))
    poulaine_prims(stage, walk)
    ground_prim(stage, walk)


def _record(stage, prim, record: dict[str, Any], walk: Motion) -> None:
    from .usd import record_attributes

    record_attributes(prim, record, walk)
    layer = stage.GetRootLayer()
    custom = dict(layer.customLayerData)
    custom["gaitexport:record"] = json.dumps(record, sort_keys=True)
    layer.customLayerData = custom


def _own_stage(walk: Motion, record: dict[str, Any], path: Path):
    """A UsdSkel character's stage (an anonymous copy of its root layer) with the walk."""
    from pxr import Sdf, Usd, UsdGeom

    from ..targets.rig import open_usd_rig, usd_skeletons

    rig: Rig = walk.target.rig
    _, layer = open_usd_rig(rig.source)
    copy_layer = Sdf.Layer.CreateAnonymous(".usda")
    copy_layer.TransferContent(layer)
    stage = Usd.Stage.Open(copy_layer)
    prim = stage.GetPrimAtPath(rig.skeleton_path)
    _, joints, _, _, rest = next(found for found in usd_skeletons(stage) if found[0].GetPath() == prim.GetPath())
    _animation(stage, walk, rig, prim, list(joints), rest)
    _timed(stage, walk)
    skeleton_to_world = np.array(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float).T
    _walk_group(stage, walk, skeleton_to_world @ placement(rig), path)
    if not copy_layer.defaultPrim:
        copy_layer.defaultPrim = rig.skeleton_path.split("/")[1]
    _record(stage, stage.GetPrimAtPath(f"/{copy_layer.defaultPrim}"), record, walk)
    return stage


def _joint_paths(rig: Rig) -> list[str]:
    """UsdSkel joint paths of a glTF skin's joints: each its parents' path and its name, made a valid
    prim name (``mixamorig:Hips`` -> ``mixamorig_Hips``), made unique among its siblings."""
    paths: list[str] = []
    taken: set[str] = set()
    for name, parent in zip(rig.names, rig.parents):
        stem = re.sub(r"[^A-Za-z0-9_]", "_", name) or "joint"
        stem = f"_{stem}" if stem[0].isdigit() else stem
        base = stem if parent < 0 else f"{paths[parent]}/{stem}"
        candidate, count = base, 1
        while candidate in taken:
            count += 1
            candidate = f"{base}_{count}"
        taken.add(candidate)
        paths.append(candidate)
    return paths


def _scene_rest(rig: Rig) -> np.ndarray:
    """(n_joints, 4, 4) a glTF skin's joints' rest transforms, each relative to its parent joint (the
    root joints' in the scene's space): from the scene's node transforms."""
    from ..io.gltf import node_world, read_skins

    scene = read_skins(rig.source)
    worlds = np.array([node_world(scene["local"], scene["parents"], node) for node in rig.nodes])
    return np.array([worlds[j] if p < 0 else np.linalg.inv(worlds[p]) @ worlds[j] for j, p in enumerate(rig.parents)])


def _meshes(stage, rig: Rig, skeleton) -> None:
    """The glTF character's skinned meshes as Meshes bound to the skeleton."""
    from pxr import Sdf, UsdGeom, UsdSkel, Vt

    from ..targets.skin import read_skin
    from .usd import usd_matrix

    taken: set[str] = set()
    for mesh in read_skin(rig).meshes:
        name = re.sub(r"[^A-Za-z0-9_]", "_", mesh.name) or "Mesh"
        name = f"_{name}" if name[0].isdigit() else name
        while name in taken or name in ("Skeleton", "Walk"):
            name += "_"
        taken.add(name)
        prim = UsdGeom.Mesh.Define(stage, f"{CONVERTED_ROOT}/{name}")
        points = mesh.points.astype(np.float32)
        prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
        prim.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(mesh.triangles)))
        prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.triangles.ravel().astype(np.int32)))
        prim.CreateExtentAttr(Vt.Vec3fArray([points.min(axis=0).tolist(), points.max(axis=0).tolist()]))
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if mesh.normals is not None:
            prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals.astype(np.float32)))
            prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if mesh.color is not None:
            prim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([mesh.color.tolist()]))
        binding = UsdSkel.BindingAPI.Apply(prim.GetPrim())
        binding.CreateSkeletonRel().SetTargets([Sdf.Path(str(skeleton.GetPath()))])
        size = mesh.joints.shape[1]
        binding.CreateJointIndicesPrimvar(False, size).Set(Vt.IntArray.FromNumpy(mesh.joints.ravel().astype(np.int32)))
        binding.CreateJointWeightsPrimvar(False, size).Set(Vt.FloatArray.FromNumpy(mesh.weights.ravel().astype(np.float32)))
        binding.CreateGeomBindTransformAttr(usd_matrix(np.eye(4)))


def _converted_stage(walk: Motion, record: dict[str, Any], path: Path):
    """A glTF character as a UsdSkel character with the walk (see the module's doc)."""
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    from .usd import usd_matrix

    rig: Rig = walk.target.rig
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, rig.meters_per_unit)
    _timed(stage, walk)
    root = UsdSkel.Root.Define(stage, CONVERTED_ROOT)
    stage.SetDefaultPrim(root.GetPrim())
    skeleton = UsdSkel.Skeleton.Define(stage, f"{CONVERTED_ROOT}/Skeleton")
    joints = _joint_paths(rig)
    rest = _scene_rest(rig)
    skeleton.CreateJointsAttr(Vt.TokenArray(joints))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([usd_matrix(m) for m in rest]))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([usd_matrix(m) for m in rig.bind]))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
    _meshes(stage, rig, skeleton.GetPrim())
    _animation(stage, walk, rig, skeleton.GetPrim(), joints, rest)
    _walk_group(stage, walk, placement(rig), path)
    _record(stage, root.GetPrim(), record, walk)
    return stage


def build_character_stage(walk: Motion, record: dict[str, Any], path: Path):
    """The character's stage with the walk (see the module's doc)."""
    return (_own_stage if walk.target.rig.kind == "usd" else _converted_stage)(walk, record, path)


def write_character_usd(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk on the target's character as .usda, .usdc or .usdz (by extension), atomically; the
    file written.

    Raises
    ------
    ExportError
        The character's file changed since it was read, or it already has a ``/Walk`` prim.
    """
    from .usd import write_layer

    path = Path(path)
    check_unchanged(walk.target.rig, path)
    stage = build_character_stage(walk, record, path)  # held while its layer is written
    return write_layer(stage.GetRootLayer(), path)
