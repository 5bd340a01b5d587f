"""What Blender sees of a rigged file: its named bones and its skinned meshes, frame by frame.

A helper for the tests (no tests here). :func:`figures` needs Blender's Python module (bpy 5.0.1):
the caller makes sure it is importable (``pytest.importorskip("bpy", ...)``); importing this module
does not import bpy.

Bone names are looked up as the importers give them: glTF keeps the node names (``mixamorig:LeftUpLeg``,
``thigh_l``, ``thigh.L``); Blender's USD exporter writes USD-illegal characters as ``_``
(``mixamorig_LeftUpLeg``, ``thigh_L``), which its importer keeps. A name is matched exactly first,
then with every run of characters other than letters and digits read as ``_`` (case counts).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["figures", "GLTF_SUFFIXES", "USD_SUFFIXES"]

GLTF_SUFFIXES = (".glb", ".gltf")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def _key(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z]+", "_", name)


def _find(wanted: str, available: list[str], what: str) -> str:
    """The one name of ``available`` that is ``wanted`` as an importer gives it (see the module's notes)."""
    if wanted in available:
        return wanted
    found = [a for a in available if _key(a) == _key(wanted)]
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise KeyError(f"{what} {wanted!r} is ambiguous in the imported file: {sorted(found)}")
    near = sorted(a for a in available if _key(wanted).lower()[:4] in _key(a).lower())[:10]
    raise KeyError(f"no {what} {wanted!r} in the imported file (similar: {near})")


def _import(path: Path) -> None:
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    suffix = path.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        bpy.ops.import_scene.gltf(filepath=str(path))
    elif suffix in USD_SUFFIXES:
        bpy.ops.wm.usd_import(filepath=str(path))
    else:
        raise ValueError(f"{path}: expected one of {GLTF_SUFFIXES + USD_SUFFIXES}, got {suffix!r}")


def _skinned(obj) -> bool:
    return obj.type == "MESH" and any(m.type == "ARMATURE" and m.object is not None for m in obj.modifiers)


def figures(path, bones, frames=None, groups=()) -> dict:
    """Import a file into a fresh Blender scene and read its bones and skinned meshes at each frame.

    Parameters
    ----------
    path : str or Path
        A .glb/.gltf (``bpy.ops.import_scene.gltf``) or .usd/.usda/.usdc/.usdz (``bpy.ops.wm.usd_import``).
    bones : iterable of str
        Pose bones to follow, by their names in the file (see the module's notes on matching).
    frames : iterable of int, optional
        The frames to evaluate; default: every frame of the scene's range after import (Blender's
        glTF importer leaves it at 1-250 when there is no animation; its USD importer sets the stage's,
        0-0 for a stage without time codes).
    groups : iterable of str, optional
        Bones whose vertices to return: those of the skinned meshes whose largest weight is that bone's.

    Returns
    -------
    dict with
        ``frame_start``, ``frame_end`` : int, the scene's range; ``fps`` : float (``render.fps / fps_base``);
        ``frames`` : (n_frames,) int array, the frames evaluated;
        ``names``, ``group_names`` : dicts, each asked bone (group) -> the name Blender gave it (the vertex group's);
        ``heads``, ``tails`` : dict, bone -> (n_frames, 3) float array, world positions, metres, Z up
        (``armature.matrix_world @ pose_bone.head`` / ``.tail``, the depsgraph's evaluated pose);
        ``lowest_z``, ``highest_z`` : (n_frames,) float arrays, the lowest and highest world z of the
        evaluated (deformed) vertices over all skinned meshes;
        ``groups`` : dict, group bone -> list (one per frame) of (n_vertices, 3) float arrays, world, deformed.
    """
    import bpy

    path = Path(path)
    _import(path)
    scene = bpy.context.scene
    armatures = sorted((o for o in scene.objects if o.type == "ARMATURE"), key=lambda o: o.name)
    meshes = sorted((o for o in scene.objects if _skinned(o)), key=lambda o: o.name)
    if not armatures or not meshes:
        raise ValueError(f"{path}: Blender imported {len(armatures)} armatures and {len(meshes)} skinned meshes")
    owner = {b.name: arm for arm in armatures for b in arm.pose.bones}
    names = {name: _find(name, sorted(owner), "bone") for name in bones}
    group_names = sorted({g.name for mesh in meshes for g in mesh.vertex_groups})
    in_groups = {name: _find(name, group_names, "vertex group") for name in groups}

    # each skinned vertex's strongest group, once (the armature modifier keeps the vertices and their order)
    members = {}
    for mesh in meshes:
        index_of = {g.index: g.name for g in mesh.vertex_groups}
        strongest = [index_of[max(v.groups, key=lambda g: g.weight).group] if len(v.groups) else None
                     for v in mesh.data.vertices]
        members[mesh.name] = {name: np.array([i for i, s in enumerate(strongest) if s == in_groups[name]], dtype=int)
                              for name in groups}

    if frames is None:
        frames = range(scene.frame_start, scene.frame_end + 1)
    frames = np.array(list(frames), dtype=int)
    heads = {name: np.zeros((len(frames), 3)) for name in bones}
    tails = {name: np.zeros((len(frames), 3)) for name in bones}
    lowest, highest = np.zeros(len(frames)), np.zeros(len(frames))
    points = {name: [] for name in groups}
    for k, frame in enumerate(frames):
        scene.frame_set(int(frame))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for name in bones:
            arm = owner[names[name]].evaluated_get(depsgraph)
            pose_bone = arm.pose.bones[names[name]]
            heads[name][k] = np.array(arm.matrix_world @ pose_bone.head)
            tails[name][k] = np.array(arm.matrix_world @ pose_bone.tail)
        low, high = np.inf, -np.inf
        found = {name: [] for name in groups}
        for mesh in meshes:
            evaluated = mesh.evaluated_get(depsgraph)
            data = evaluated.to_mesh()
            co = np.zeros(3 * len(data.vertices))
            data.vertices.foreach_get("co", co)
            matrix = np.array(evaluated.matrix_world)
            world = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
            evaluated.to_mesh_clear()
            if len(world):
                low, high = min(low, world[:, 2].min()), max(high, world[:, 2].max())
            for name in groups:
                found[name].append(world[members[mesh.name][name]])
        lowest[k], highest[k] = low, high
        for name in groups:
            points[name].append(np.concatenate(found[name]) if found[name] else np.zeros((0, 3)))
    return {
        "frame_start": scene.frame_start, "frame_end": scene.frame_end,
        "fps": scene.render.fps / scene.render.fps_base, "frames": frames, "names": names,
        "group_names": in_groups,
        "heads": heads, "tails": tails, "lowest_z": lowest, "highest_z": highest, "groups": points,
    }
