"""A rigged character's skinned meshes in its bind pose, and what is measured on them: its feet.

The meshes are read as the character's format binds them: glTF's triangle primitives of the nodes
bound to the character's skin (:func:`gaitexport.io.gltf.skinned_primitives`, positions in the
skin's bind space), UsdSkel's meshes bound to its Skeleton (UsdSkel's own skinning query: the
influences mapped to the skeleton's joint order, the points through ``geomBindTransform`` into the
skeleton's space). Either way a vertex in the bind pose lies where the rig's bind transforms put its
joints (``bind`` of :class:`gaitexport.targets.rig.Rig`).

The feet (:func:`character_feet`), per side, in the character's frame (forward, left, up):

* the ankle is the foot joint's origin, the ball the toe joint's (where the toes bend);
* the sole is the lowest of the vertices that follow the foot or the toes most (their largest weight
  on the foot joint, the toe joint or a joint below them), the heel the rearmost of them, the toe tip
  the foremost;
* the ankle's height is its height above that sole, the ball's too; the heel and the toe tip are
  measured along the forward axis.

A character without a skinned mesh under a foot, or without a toe joint, gets the default
proportions for what it lacks, and the notes say so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import SkeletonError
from ..model.foot import ANKLE_HEIGHT_RATIO, BALL_FRACTION, FOOT_LENGTH_RATIO, HEEL_FRACTION, Foot

if TYPE_CHECKING:
    from .rig import Rig

__all__ = ["SkinnedMesh", "Skin", "read_skin", "character_feet", "SIDES"]

SIDES = ("left", "right")
MIN_FOOT_VERTICES = 4
"""The fewest vertices under a foot from which its sole, heel and toe tip are measured."""


@dataclass(frozen=True)
class SkinnedMesh:
    """One mesh of the character bound to its skeleton, in the bind pose.

    Attributes
    ----------
    name : str
        The mesh's node name (glTF) or prim path (USD).
    points : (n, 3) float array
        Bind-pose positions, the rig's space and unit.
    triangles : (m, 3) int64 array
    normals : (n, 3) float array or None
    joints : (n, k) int64 array
        Influences: indices into the rig's joints.
    weights : (n, k) float array
        Their weights, each row summing to 1 (or 0 for an unbound vertex).
    color : (3,) float array or None
        The mesh's base colour (linear RGB), when its material gives one.
    """

    name: str
    points: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None
    joints: np.ndarray
    weights: np.ndarray
    color: np.ndarray | None = None

    def owners(self) -> np.ndarray:
        """(n,) each vertex's joint of largest weight (-1 for an unbound vertex)."""
        best = np.argmax(self.weights, axis=1)
        owner = np.take_along_axis(self.joints, best[:, None], axis=1)[:, 0]
        return np.where(self.weights.max(axis=1, initial=0.0) > 0.0, owner, -1)


@dataclass(frozen=True)
class Skin:
    """A character's skinned meshes (:class:`SkinnedMesh`), in the order the file gives them."""

    meshes: tuple[SkinnedMesh, ...]

    def points(self) -> np.ndarray:
        """(n, 3) every skinned vertex, the rig's space and unit."""
        return np.vstack([m.points for m in self.meshes]) if self.meshes else np.zeros((0, 3))

    def owners(self) -> np.ndarray:
        """(n,) each skinned vertex's joint of largest weight (-1 unbound), in :meth:`points`' order."""
        return np.concatenate([m.owners() for m in self.meshes]) if self.meshes else np.zeros(0, np.int64)


def _gltf_color(document: dict, material: int | None) -> np.ndarray | None:
    """A glTF material's pbrMetallicRoughness.baseColorFactor (RGB), when it is a valid one."""
    materials = document.get("materials")
    if material is None or not isinstance(materials, list) or not 0 <= material < len(materials):
        return None
    entry = materials[material] if isinstance(materials[material], dict) else {}
    factor = entry.get("pbrMetallicRoughness", {}).get("baseColorFactor") if isinstance(entry.get("pbrMetallicRoughness"), dict) else None
    if not isinstance(factor, list) or len(factor) != 4 or not all(isinstance(v, (int, float)) for v in factor):
        return None
    color = np.clip(np.array(factor[:3], float), 0.0, 1.0)
    return color if np.isfinite(color).all() else None


def _gltf_skin(rig: Rig) -> Skin:
    from ..io.gltf import load_document, skinned_primitives

    document = load_document(rig.source)
    meshes = []
    for primitive in skinned_primitives(rig.source, rig.skin):
        meshes.append(SkinnedMesh(primitive.name if primitive.primitive == 0 else f"{primitive.name}.{primitive.primitive}",
                                  primitive.points, primitive.triangles, primitive.normals, primitive.joints,
                                  primitive.weights, _gltf_color(document, primitive.material)))
    return Skin(tuple(meshes))


def _triangles(counts: np.ndarray, indices: np.ndarray, source: str, path: str) -> np.ndarray:
    """(m, 3) a USD mesh's faces (faceVertexCounts, faceVertexIndices) as triangle fans."""
    if counts.min(initial=3) < 3 or counts.sum() != len(indices):
        raise SkeletonError(source, f"{path}.faceVertexCounts", "does not match faceVertexIndices",
                            "export the character again")
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    fans = [np.column_stack([np.full(c - 2, indices[s]), indices[s + 1:s + c - 1], indices[s + 2:s + c]])
            for s, c in zip(starts, counts)]
    return np.vstack(fans).astype(np.int64) if fans else np.zeros((0, 3), np.int64)


def _usd_mesh(query: Any, joint_index: dict[str, int], source: str) -> SkinnedMesh | None:
    """A UsdSkel skinning target as a :class:`SkinnedMesh` in the skeleton's space; None when it is not
    a mesh with points and faces."""
    from pxr import Usd, UsdGeom

    prim = query.GetPrim()
    if not prim.IsA(UsdGeom.Mesh):
        return None
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get(Usd.TimeCode.Default()) or [], float).reshape(-1, 3)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], np.int64)
    if not len(points) or not len(counts) or not np.isfinite(points).all():
        return None
    path = str(prim.GetPath())
    if indices.min(initial=0) < 0 or indices.max(initial=0) >= len(points):
        raise SkeletonError(source, f"{path}.faceVertexIndices", "names a point the mesh has not", "export the character again")
    triangles = _triangles(counts, indices, source, path)
    geom_bind = np.array(query.GetGeomBindTransform(), float)  # row-vector convention
    points = points @ geom_bind[:3, :3] + geom_bind[3, :3]
    influences = query.ComputeJointInfluences()
    if not influences:
        return None
    size = query.GetNumInfluencesPerComponent()
    joints = np.array(influences[0], np.int64).reshape(-1, size)
    weights = np.array(influences[1], float).reshape(-1, size)
    if query.IsRigidlyDeformed():
        joints, weights = np.repeat(joints, len(points), axis=0), np.repeat(weights, len(points), axis=0)
    order = query.GetJointOrder()
    if order:
        mapped = np.array([joint_index.get(str(name).rsplit("/", 1)[-1], -1) for name in order], np.int64)
        joints = mapped[np.clip(joints, 0, len(mapped) - 1)]
        weights = np.where(joints >= 0, weights, 0.0)
        joints = np.maximum(joints, 0)
    if len(joints) != len(points) or not np.isfinite(weights).all():
        raise SkeletonError(source, f"{path}.primvars:skel:jointWeights", "does not give one influence set per point",
                            "export the character again")
    total = weights.sum(axis=1, keepdims=True)
    weights = np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)
    return SkinnedMesh(path, points, triangles, None, joints, weights)


def _usd_skin(rig: Rig) -> Skin:
    from pxr import Usd, UsdSkel

    from .rig import open_usd_rig

    stage, _ = open_usd_rig(rig.source)
    skeleton = stage.GetPrimAtPath(rig.skeleton_path)
    root = UsdSkel.Root.Find(skeleton)
    if not root:
        return Skin(())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    joint_index = {name: k for k, name in reversed(list(enumerate(rig.names)))}
    meshes = []
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        if binding.GetSkeleton().GetPrim().GetPath() != skeleton.GetPath():
            continue
        for query in binding.GetSkinningTargets():
            mesh = _usd_mesh(query, joint_index, rig.source)
            if mesh is not None:
                meshes.append(mesh)
    return Skin(tuple(sorted(meshes, key=lambda m: m.name)))


def read_skin(rig: Rig) -> Skin:
    """The character's skinned meshes in its bind pose (see the module's doc).

    Raises
    ------
    SkeletonError
        A mesh whose faces or influences do not fit its points.
    """
    return _gltf_skin(rig) if rig.kind == "gltf" else _usd_skin(rig)


def _below(rig: Rig, joint: int) -> set[int]:
    """The joint and every joint below it."""
    below = {joint}
    for index, parent in enumerate(rig.parents):  # parents come before children in both formats' joint lists
        if parent in below:
            below.add(index)
    if len(below) == 1:  # a list not in that order: the slow way
        changed = True
        while changed:
            grown = {j for j, p in enumerate(rig.parents) if p in below} - below
            changed = bool(grown)
            below |= grown
    return below


def _foot_of_side(rig: Rig, side: str, points: np.ndarray, owners: np.ndarray, leg: float,
                  mean_leg: float) -> tuple[Foot, list[str]]:
    """A side's foot (see the module's doc) and what was not measured on the rig."""
    scale = rig.meters_per_unit
    ankle = rig.frame.T @ rig.position(f"foot_{side}")
    toe_role = f"toe_{side}"
    ball = rig.frame.T @ rig.position(toe_role) if toe_role in rig.roles else None
    under = _below(rig, rig.roles[f"foot_{side}"])
    mine = np.isin(owners, list(under)) if len(owners) else np.zeros(0, bool)
    lacking = []
    if np.count_nonzero(mine) >= MIN_FOOT_VERTICES:
        local = (points[mine] * scale) @ rig.frame
        sole, heel, tip = float(local[:, 2].min()), float(local[:, 0].min()), float(local[:, 0].max())
    else:
        length = FOOT_LENGTH_RATIO * leg
        sole, heel, tip = ankle[2] - ANKLE_HEIGHT_RATIO * mean_leg, ankle[0] - HEEL_FRACTION * length, \
            ankle[0] + (1.0 - HEEL_FRACTION) * length
        lacking.append("no skinned vertices under the foot: its sole, heel and toe tip of the default proportions")
    height = float(ankle[2] - sole)
    length = tip - heel
    if ball is None or not heel < ball[0] < tip:
        ball_forward, ball_height = heel + BALL_FRACTION * length, 0.0
        lacking.append("no toe joint ahead of the heel: the ball at the default proportion, on the sole")
    else:
        ball_forward, ball_height = float(ball[0]), float(max(ball[2] - sole, 0.0))
    if not (height > 0.0 and length > 0.0 and heel < ankle[0]):
        raise SkeletonError(rig.source, f"foot_{side}", "the foot's vertices do not lie below and around its joint "
                            f"(ankle {height / 1e-2:.1f} cm above the sole, foot {length / 1e-2:.1f} cm long)",
                            "check the foot joints (--joints FILE)")
    return Foot(length, height, (ankle[0] - heel) / length, (ball_forward - heel) / length, ball_height), lacking


def character_feet(rig: Rig, skin: Skin, legs: dict[str, float]) -> tuple[dict[str, Foot], dict[str, float], list[str]]:
    """The character's feet measured on its rig and skin (see the module's doc).

    Parameters
    ----------
    rig : Rig
    skin : Skin
    legs : dict of str to float
        Each side's leg length (femur + tibia), metres: the default proportions' scale.

    Returns
    -------
    feet : dict of str to Foot
    soles : dict of str to float
        Each sole's height above the ground (the rig's ground level) in the bind pose, metres.
    notes : list of str
        What was not measured on the rig, per side.
    """
    points, owners = skin.points(), skin.owners()
    mean_leg = 0.5 * (legs["left"] + legs["right"])
    feet, soles, notes = {}, {}, []
    for side in SIDES:
        foot, lacking = _foot_of_side(rig, side, points, owners, legs[side], mean_leg)
        feet[side] = foot
        ankle_height = rig.position(f"foot_{side}") @ rig.frame[:, 2] - rig.ground * rig.meters_per_unit
        soles[side] = float(ankle_height - foot.height)
        notes += [f"{side} foot: {text}" for text in lacking]
    return feet, soles, notes

