"""How a written character's feet keep to the ground, read back from its file.

The character's file (or, when none of glTF or USD was asked, its glTF made in memory) is evaluated
as a reader of the format does it, not from the walk's plan:

* UsdSkel (.usda, .usdc): USD's own skeleton query and skinning (``UsdSkel.Cache``,
  ``SkelQuery.ComputeJointSkelTransforms``, ``SkinningQuery.ComputeSkinnedPoints``) at every time code;
* glTF (.glb, .gltf): the nodes' transforms and the ``Walk`` animation's LINEAR samplers composed at
  its key times (:func:`animated_node_worlds`), each skinned vertex placed by its joints' matrices and
  weights (glTF's linear blend skinning).

Each foot's points follow its joints rigidly from their bind pose: the heel (the sole's rear point
of :class:`gaitexport.model.foot.Foot`) the foot joint, the ball the toe joint's origin brought down
to the sole's plane (its horizontal motion is the toe joint's), the toe tip the toe joint. All are
given in the walk's frame (x forward, z up, the ground at z = 0), with the lowest skinned vertex
(None without a skinned mesh).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..method.motion import Motion
from ..model.rotations import quaternion_to_matrix
from ..targets.rig import SIDES, Rig
from .character import placement
from .gltf import decoded_accessor

__all__ = ["character_feet_figures", "animated_node_worlds"]


def _local(node: Any) -> np.ndarray:
    """(4, 4) a glTF node's rest transform."""
    if node.matrix:
        return np.array(node.matrix, float).reshape(4, 4).T
    matrix = np.eye(4)
    matrix[:3, :3] = quaternion_to_matrix(np.array([node.rotation or [0.0, 0.0, 0.0, 1.0]], float))[0] * \
        np.array(node.scale or [1.0, 1.0, 1.0], float)
    matrix[:3, 3] = node.translation or [0.0, 0.0, 0.0]
    return matrix


def animated_node_worlds(gltf: Any, blob: bytes, animation: int, joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The key times (n,) of an animation's channels of the given joint nodes, and every node's world
    transform (n, n_nodes, 4, 4) at them: each node's rest transform, its channels' LINEAR values in place
    of the parts they animate, composed from the scene's roots."""
    channels = gltf.animations[animation].channels
    samplers = gltf.animations[animation].samplers
    timed = next(c for c in channels if c.target.node in joints)
    times = decoded_accessor(gltf, blob, samplers[timed.sampler].input)[:, 0]
    n, count = len(times), len(gltf.nodes)
    parts = {k: [np.tile(node.translation or [0.0, 0.0, 0.0], (n, 1)), np.tile(node.rotation or [0.0, 0.0, 0.0, 1.0], (n, 1)),
                 np.tile(node.scale or [1.0, 1.0, 1.0], (n, 1))] for k, node in enumerate(gltf.nodes)}
    animated = set()
    for channel in channels:
        sampler = samplers[channel.sampler]
        if sampler.interpolation != "LINEAR" or channel.target.path not in ("translation", "rotation", "scale"):
            continue
        keys, values = decoded_accessor(gltf, blob, sampler.input)[:, 0], decoded_accessor(gltf, blob, sampler.output)
        at = np.stack([np.interp(times, keys, values[:, k]) for k in range(values.shape[1])], axis=1)
        parts[channel.target.node][("translation", "rotation", "scale").index(channel.target.path)] = at
        animated.add(channel.target.node)
    local = np.empty((n, count, 4, 4))
    for k, node in enumerate(gltf.nodes):
        if k not in animated:
            local[:, k] = _local(node)
            continue
        translation, rotation, scale = parts[k]
        rotation = rotation / np.linalg.norm(rotation, axis=1, keepdims=True)
        local[:, k] = np.eye(4)
        local[:, k, :3, :3] = quaternion_to_matrix(rotation) * scale[:, None, :]
        local[:, k, :3, 3] = translation
    parents = {child: k for k, node in enumerate(gltf.nodes) for child in (node.children or [])}
    world = np.empty_like(local)
    done: set[int] = set()

    def place(k: int) -> None:
        if k in done:
            return
        if k in parents:
            place(parents[k])
            world[:, k] = world[:, parents[k]] @ local[:, k]
        else:
            world[:, k] = local[:, k]
        done.add(k)

    for k in range(count):
        place(k)
    return times, world


def _gltf_figures(gltf: Any, blob: bytes, rig: Rig) -> tuple[np.ndarray, np.ndarray, float]:
    """Key times (n,), the rig's joints' skinning matrices (n, n_joints, 4, 4: world x inverse bind), and
    the lowest height of a skinned vertex along the rig's up axis over them (rig units)."""
    skin = gltf.skins[0]
    animation = next(k for k, a in enumerate(gltf.animations) if a.name == "Walk")
    times, world = animated_node_worlds(gltf, blob, animation, list(skin.joints))
    inverse = decoded_accessor(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    skinning = world[:, list(skin.joints)] @ inverse[None]
    if rig.kind == "usd":  # a UsdSkel character made a glTF skin: its root node turns its skeleton's space into glTF's
        skinning = np.linalg.inv(world[:, 0])[:, None] @ skinning
    lowest = np.inf
    up = rig.frame[:, 2]
    for node in gltf.nodes:
        if node.mesh is None or node.skin != 0:
            continue
        for primitive in gltf.meshes[node.mesh].primitives:
            attributes = primitive.attributes
            if attributes.JOINTS_0 is None:
                continue
            points = decoded_accessor(gltf, blob, attributes.POSITION)
            joint_type = {5121: np.uint8, 5123: np.uint16}[gltf.accessors[attributes.JOINTS_0].componentType]
            joints = decoded_accessor(gltf, blob, attributes.JOINTS_0, joint_type).astype(int)
            weights = decoded_accessor(gltf, blob, attributes.WEIGHTS_0)
            blended = np.einsum("vk,nvkij->nvij", weights, skinning[:, joints])
            placed = np.einsum("nvij,vj->nvi", blended[:, :, :3, :3], points) + blended[:, :, :3, 3]
            lowest = min(lowest, float((placed @ up).min()))
    return times, skinning, lowest


def _usd_figures(path: Path, rig: Rig) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`_gltf_figures` of a UsdSkel file, by USD's own skeleton query and skinning (the
    skeleton's space)."""
    from pxr import Usd, UsdSkel

    from .character_usd import CONVERTED_ROOT

    stage = Usd.Stage.Open(str(path))
    skeleton_path = rig.skeleton_path if rig.kind == "usd" else f"{CONVERTED_ROOT}/Skeleton"
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton_path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root.Find(skeleton.GetPrim())
    cache.Populate(root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(skeleton)
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    skinning = np.array([[np.array(m).T for m in query.ComputeSkinningTransforms(Usd.TimeCode(k))] for k in frames])
    targets = [t for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
               if b.GetSkeleton().GetPrim() == skeleton.GetPrim() for t in b.GetSkinningTargets()]
    lowest, up = np.inf, rig.frame[:, 2]
    for target in targets:
        rest_points = target.GetPrim().GetAttribute("points").Get()
        if not rest_points:
            continue
        for k in frames:
            points = type(rest_points)(rest_points)
            target.ComputeSkinnedPoints(query.ComputeSkinningTransforms(Usd.TimeCode(k)), points, Usd.TimeCode(k))
            lowest = min(lowest, float((np.array(points, float) @ up).min()))
    times = np.array(list(frames), float) / stage.GetTimeCodesPerSecond()
    return times, skinning, lowest


def character_feet_figures(walk: Motion, record: dict[str, Any], outputs: list[Path]
                           ) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, ...]], float | None]:
    """The written character's feet (see the module's doc): times (n,), seconds; per side the (n, 3)
    heel, ball and toe tip, metres, the walk's frame; the lowest skinned vertex over the clip, metres
    above the ground."""
    from .character_gltf import build_character_gltf

    rig: Rig = walk.target.rig
    usd = next((p for p in outputs if p.suffix.lower() in (".usda", ".usdc")), None)
    gltf = next((p for p in outputs if p.suffix.lower() in (".glb", ".gltf")), None)
    if usd is not None:
        times, skinning, lowest = _usd_figures(usd, rig)
    else:
        if gltf is not None:
            from .gltf import read_asset

            document, blob = read_asset(gltf)
        else:
            from .gltf import with_members

            made, blob = build_character_gltf(walk, record)
            document = with_members(made)
        times, skinning, lowest = _gltf_figures(document, blob, rig)
    to_walk = np.linalg.inv(placement(rig))
    scale = rig.meters_per_unit
    points = {}
    for side in SIDES:
        foot, ankle = walk.feet[side], rig.roles[f"foot_{side}"]
        toe = rig.roles.get(f"toe_{side}", ankle)
        ball = rig.bind[toe][:3, 3] if toe != ankle else rig.bind[ankle][:3, 3] + rig.frame @ foot.ball / scale
        bound = {"heel": (ankle, rig.bind[ankle][:3, 3] + rig.frame @ foot.heel / scale), "ball": (toe, ball),
                 "toe": (toe, ball + rig.frame @ foot.toes / scale)}
        placed = {}
        for name, (joint, at) in bound.items():
            world = skinning[:, joint, :3, :3] @ at + skinning[:, joint, :3, 3]
            placed[name] = world @ to_walk[:3, :3].T + to_walk[:3, 3]
        placed["ball"] = placed["ball"] - [0.0, 0.0, foot.ball_height]
        points[side] = (placed["heel"], placed["ball"], placed["toe"])
    return times, points, (lowest - rig.ground) * scale if np.isfinite(lowest) else None
