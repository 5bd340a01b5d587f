"""The walk on a user's character as glTF (.glb, .gltf): the character's own glTF, or its UsdSkel
skeleton and skinned meshes made a glTF skin.

A glTF character is written back with its meshes, skin, inverse bind matrices, names, hierarchy,
materials and images untouched (its buffers and images merged into one buffer), plus:

* an animation ``Walk`` of its moving joints (:func:`gaitexport.export.character.segment_motions`;
  every other joint keeps its rest transform);
* a ``Walk`` node placed in the character's frame on its ground, holding the poulaines as in
  gaitexport's own assets (:func:`gaitexport.export.gltf.poulaine_nodes`) and the ground
  (:func:`gaitexport.export.gltf.ground_node`);
* the hypothesis record in the extras of the skeleton's root node (the topmost node above its
  joints: the armature's node of a Blender export), and the walk's provenance packet
  (KHR_xmp_json_ld, :func:`gaitexport.export.gltf.xmp_packet`) after the packets the character
  already has, which are kept with their references: ours is referenced from the asset, or, when the
  asset already names a packet (the character's own provenance), from the scene, else from the
  ``Walk`` animation.

A UsdSkel character becomes a glTF skin: a ``Character`` root node turning its skeleton's space
into glTF's (the stage's up axis, its metres per unit, the skeleton's own transform), a node per
joint with its rest transform, the skin (inverse bind matrices from its bind transforms), and each
skinned mesh as a primitive of its points, triangles (its faces as fans) and its four largest
influences, renormalised; then the same animation, ``Walk`` node and record.
"""

from __future__ import annotations

import base64
import copy
import json
import mimetypes
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError
from ..io.files import read_regular_bytes
from ..io.writing import atomic_write_bytes, atomic_write_text
from ..method.motion import Motion
from ..targets.rig import Rig
from ..units import LENGTH_DECIMALS, quantised
from .character import (
    WALK_ANIMATION,
    check_unchanged,
    joint_worlds,
    local_transforms,
    placement,
    polar_rotations,
    trs,
    walk_quaternions,
)

__all__ = ["build_character_gltf", "write_character_gltf", "skeleton_root", "glb_bytes", "INFLUENCES"]

_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942
INFLUENCES = 4
"""Influences per vertex of a converted skin (glTF's JOINTS_0/WEIGHTS_0)."""
_Z_UP_TO_GLTF = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
"""A Z-up stage's axes -> glTF's (Y up): x -> x, y -> -z, z -> y."""


def _gltf_locals(walk: Motion, rig: Rig, scene: dict) -> dict[int, np.ndarray]:
    """Node index -> local transforms (n_frames, 4, 4) of the moving joints' nodes."""
    local, parents = scene["local"], scene["parents"]
    desired = {rig.nodes[joint]: world for joint, world in joint_worlds(walk, rig).items()}
    cache: dict[int, np.ndarray] = {}

    def world_of(node: int) -> np.ndarray:
        if node not in cache:
            parent = parents[node]
            above = np.eye(4)[None] if parent < 0 else world_of(parent)
            cache[node] = desired[node] if node in desired else above @ local[node]
        return cache[node]

    return {node: np.linalg.inv(np.eye(4)[None] if parents[node] < 0 else world_of(parents[node])) @ world_of(node)
            for node in desired}


def _merged_buffer(document: dict, buffers: list[bytes], source: Path) -> bytearray:
    """One buffer of all the document's buffers and external images; bufferViews and images re-pointed."""
    from ..io.gltf import relative_file

    data, starts = bytearray(), []
    for content in buffers:
        data += b"\0" * (-len(data) % 4)
        starts.append(len(data))
        data += content
    for view in document.get("bufferViews", []):
        view["byteOffset"] = starts[view["buffer"]] + view.get("byteOffset", 0)
        view["buffer"] = 0
    for position, image in enumerate(document.get("images", [])):
        uri = image.get("uri")
        if uri is None or uri.startswith("data:"):
            continue
        file = relative_file(source, uri, f"/images/{position}/uri")
        mime = mimetypes.guess_type(file.name)[0]
        if mime not in ("image/png", "image/jpeg", "image/webp"):
            raise ExportError(source, f"/images/{position}/uri", f"{uri[:60]!r} is not a PNG, JPEG or WebP image",
                              "embed the character's images (export it as .glb)")
        content = read_regular_bytes(file, "an image of the character", ExportError, source=source,
                                     field=f"/images/{position}/uri")
        data += b"\0" * (-len(data) % 4)
        document.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(data), "byteLength": len(content)})
        data += content
        del image["uri"]
        image.update(bufferView=len(document["bufferViews"]) - 1, mimeType=mime)
    return data


def _append(document: dict, side: dict, data: bytearray, side_data: bytes) -> dict[str, int]:
    """Append a pygltflib document's nodes, meshes, accessors and bufferViews (its buffer 0 into ``data``);
    the index offsets of each array."""
    data += b"\0" * (-len(data) % 4)
    start = len(data)
    data += side_data
    offsets = {name: len(document.get(name, [])) for name in ("nodes", "meshes", "accessors", "bufferViews")}
    for view in side.get("bufferViews", []):
        view.update(buffer=0, byteOffset=start + view.get("byteOffset", 0))
    for accessor in side.get("accessors", []):
        accessor["bufferView"] += offsets["bufferViews"]
    for mesh in side.get("meshes", []):
        for primitive in mesh["primitives"]:
            primitive["attributes"] = {k: v + offsets["accessors"] for k, v in primitive["attributes"].items()}
            if "indices" in primitive:
                primitive["indices"] += offsets["accessors"]
    for node in side.get("nodes", []):
        if "children" in node:
            node["children"] = [c + offsets["nodes"] for c in node["children"]]
        if "mesh" in node:
            node["mesh"] += offsets["meshes"]
    for name in offsets:
        document.setdefault(name, []).extend(side.get(name, []))
    return offsets


def _walk_parts(gltf, buffer, walk: Motion, locals_: dict[int, np.ndarray], rest_scales: dict[int, np.ndarray],
                frame: np.ndarray) -> tuple[int, list[tuple[int, str, int, int]]]:
    """The walk's parts appended to a pygltflib document: a ``Walk`` node of transform ``frame`` (4, 4,
    internal metres -> the document's space) holding the poulaines and the ground, and the animation's
    accessors of the moving joints' nodes (their (n, 4, 4) ``locals_``; ``rest_scales`` (3,) kept).
    Returns the ``Walk`` node and the channels (node, path, time accessor, output accessor)."""
    import pygltflib as g

    from .gltf import TO_GLTF, gltf_positions, ground_node, poulaine_nodes

    group, targets = poulaine_nodes(gltf, buffer, walk)
    ground = ground_node(gltf, buffer, walk)
    to_gltf = np.eye(4)
    to_gltf[:3, :3] = TO_GLTF
    translation, rotation, scale = trs(frame @ np.linalg.inv(to_gltf))
    gltf.nodes.append(g.Node(name=WALK_ANIMATION, children=[group, ground], translation=translation.tolist(),
                             rotation=rotation.tolist(), scale=scale.tolist()))
    time = buffer.add(walk.time.astype(np.float32), "SCALAR", bounds=True)
    channels = []
    for node, local in locals_.items():
        rotations = walk_quaternions(polar_rotations(local[:, :3, :3], rest_scales[node])).astype(np.float32)
        translations = quantised(local[:, :3, 3], LENGTH_DECIMALS).astype(np.float32)
        channels += [(node, "translation", time, buffer.add(translations, "VEC3")),
                     (node, "rotation", time, buffer.add(rotations, "VEC4"))]
    channels.append((group, "translation", time, buffer.add(gltf_positions(walk.root), "VEC3")))
    for node, times, keys in targets:
        channels.append((node, "translation", buffer.add(times, "SCALAR", bounds=True), buffer.add(keys, "VEC3")))
    return len(gltf.nodes) - 1, channels


def _animation(channels: list[tuple[int, str, int, int]]) -> dict[str, Any]:
    """The ``Walk`` animation of channels (node, path, time accessor, output accessor), LINEAR."""
    samplers = [{"input": time, "output": output, "interpolation": "LINEAR"} for _, _, time, output in channels]
    return {"name": WALK_ANIMATION, "samplers": samplers,
            "channels": [{"sampler": k, "target": {"node": node, "path": path}}
                         for k, (node, path, _, _) in enumerate(channels)]}


def _animated_node_trs(document: dict, node: int, local: np.ndarray) -> None:
    """An animated node given by a ``matrix`` gets its TRS instead (glTF animates TRS only)."""
    entry = document["nodes"][node]
    if "matrix" in entry:
        del entry["matrix"]
        translation, rotation, scale = trs(local)
        entry.update(translation=translation.tolist(), rotation=rotation.tolist(), scale=scale.tolist())


def _add_provenance(document: dict, record: dict[str, Any], source: Path, scene: int) -> None:
    """The walk's XMP packet appended to the document's KHR_xmp_json_ld packets (theirs keep their
    indices, so their references stay right) and referenced from the asset, else the scene, else
    the ``Walk`` animation (the last one); the extension declared in ``extensionsUsed``. ``scene``:
    the index of the scene the walk was added to.

    Raises
    ------
    ExportError
        The character's ``extensions`` or its KHR_xmp_json_ld packets not of glTF's form.
    """
    from .gltf import XMP, xmp_packet

    extensions = document.setdefault("extensions", {})
    owned = extensions.setdefault(XMP, {}) if isinstance(extensions, dict) else None
    packets = owned.setdefault("packets", []) if isinstance(owned, dict) else None
    if not isinstance(packets, list):
        raise ExportError(source, f"/extensions/{XMP}", "is not an object with a list of packets",
                          "repair or remove the character's XMP extension")
    packets.append(xmp_packet(record))
    for holder in (document.setdefault("asset", {}), document["scenes"][scene], document["animations"][-1]):
        holder_extensions = holder.setdefault("extensions", {}) if isinstance(holder, dict) else None
        if isinstance(holder_extensions, dict) and XMP not in holder_extensions:
            holder_extensions[XMP] = {"packet": len(packets) - 1}
            break
    used = document.setdefault("extensionsUsed", [])
    if not isinstance(used, list):
        raise ExportError(source, "/extensionsUsed", "is not a list", "repair the character's glTF")
    if XMP not in used:
        used.append(XMP)


def skeleton_root(parents: list[int], joint_nodes: tuple[int, ...]) -> int:
    """The topmost node above a skin's first joint (the armature's node of a Blender export; the root
    joint itself when nothing is above it): where the record goes."""
    node = joint_nodes[0]
    while parents[node] >= 0:
        node = parents[node]
    return node


def _put_record(node: dict, record: dict[str, Any], walk: Motion) -> None:
    """The record and the joint angles in a node's extras (kept beside what they already hold)."""
    extras = node.get("extras", {})
    extras = dict(extras) if isinstance(extras, dict) else {"extras": extras}
    extras.update({"gaitexport:record": json.dumps(record, sort_keys=True), "gaitexport:joint_angles": walk.angles.tolist()})
    node["extras"] = extras


def _own_gltf(walk: Motion, record: dict[str, Any]) -> tuple[dict, bytes]:
    """A glTF character's document with the walk, and its one buffer."""
    import pygltflib as g

    from ..io.gltf import read_skins
    from .gltf import AccessorBuffer

    rig: Rig = walk.target.rig
    source = Path(rig.source)
    scene = read_skins(source)
    document = copy.deepcopy(scene["document"])
    data = _merged_buffer(document, scene["buffers"], source)
    locals_ = _gltf_locals(walk, rig, scene)
    for node in locals_:
        _animated_node_trs(document, node, scene["local"][node])
    side = g.GLTF2()
    buffer = AccessorBuffer(side)
    offset = len(document.get("nodes", []))
    shifted = {node - offset: local for node, local in locals_.items()}  # side indices: shifted back below
    rest_scales = {node - offset: trs(scene["local"][node])[2] for node in locals_}
    walk_node, channels = _walk_parts(side, buffer, walk, shifted, rest_scales, placement(rig))
    while len(buffer.data) % 4:
        buffer.data.append(0)
    offsets = _append(document, json.loads(side.to_json()), data, bytes(buffer.data))
    channels = [(node + offsets["nodes"], path, time + offsets["accessors"], output + offsets["accessors"])
                for node, path, time, output in channels]
    chosen = document.get("scene", 0) if document.get("scenes") else None
    if chosen is None:
        document["scenes"], document["scene"], chosen = [{"nodes": scene["roots"]}], 0, 0
    document["scenes"][chosen].setdefault("nodes", []).append(walk_node + offsets["nodes"])
    document.setdefault("animations", []).append(_animation(channels))
    _add_provenance(document, record, source, chosen)
    _put_record(document["nodes"][skeleton_root(scene["parents"], rig.nodes)], record, walk)
    data += b"\0" * (-len(data) % 4)
    document["buffers"] = [{"byteLength": len(data)}]
    return document, bytes(data)


def _usd_to_gltf(rig: Rig) -> np.ndarray:
    """(4, 4) a UsdSkel character's skeleton space -> glTF's (Y up, metres)."""
    from pxr import Usd, UsdGeom

    from ..targets.rig import open_usd_rig

    stage, _ = open_usd_rig(rig.source)
    to_world = np.array(UsdGeom.Imageable(stage.GetPrimAtPath(rig.skeleton_path)).ComputeLocalToWorldTransform(
        Usd.TimeCode.Default()), float).T
    axes = _Z_UP_TO_GLTF if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.eye(4)
    scale = np.diag([rig.meters_per_unit] * 3 + [1.0])
    return axes @ scale @ to_world


def _top_influences(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4) the four largest influences of each vertex (joint indices uint16, weights float32, summing to 1)."""
    if joints.shape[1] < INFLUENCES:
        pad = INFLUENCES - joints.shape[1]
        joints, weights = np.pad(joints, ((0, 0), (0, pad))), np.pad(weights, ((0, 0), (0, pad)))
    order = np.argsort(-weights, axis=1, kind="stable")[:, :INFLUENCES]
    top_joints, top_weights = np.take_along_axis(joints, order, 1), np.take_along_axis(weights, order, 1)
    total = top_weights.sum(axis=1, keepdims=True)
    top_weights = np.divide(top_weights, total, out=np.zeros_like(top_weights), where=total > 0)
    return top_joints.astype(np.uint16), top_weights.astype(np.float32)


def _skin_meshes(gltf, buffer, rig: Rig, skin: int) -> list[int]:
    """The character's skinned meshes (:func:`gaitexport.targets.skin.read_skin`) as skinned mesh nodes."""
    import pygltflib as g

    from ..targets.skin import read_skin

    nodes = []
    for mesh in read_skin(rig).meshes:
        joints, weights = _top_influences(mesh.joints, mesh.weights)
        attributes = g.Attributes(POSITION=buffer.add(mesh.points.astype(np.float32), "VEC3", g.ARRAY_BUFFER, bounds=True),
                                  JOINTS_0=buffer.add(joints, "VEC4", g.ARRAY_BUFFER, component=g.UNSIGNED_SHORT),
                                  WEIGHTS_0=buffer.add(weights, "VEC4", g.ARRAY_BUFFER))
        if mesh.normals is not None:
            attributes.NORMAL = buffer.add(mesh.normals.astype(np.float32), "VEC3", g.ARRAY_BUFFER)
        indices = buffer.add(mesh.triangles.ravel().astype(np.uint32), "SCALAR", g.ELEMENT_ARRAY_BUFFER,
                             component=g.UNSIGNED_INT)
        gltf.meshes.append(g.Mesh(name=mesh.name.rsplit("/", 1)[-1], primitives=[
            g.Primitive(attributes=attributes, indices=indices, mode=g.TRIANGLES)]))
        gltf.nodes.append(g.Node(name=mesh.name.rsplit("/", 1)[-1], mesh=len(gltf.meshes) - 1, skin=skin))
        nodes.append(len(gltf.nodes) - 1)
    return nodes


def _converted_gltf(walk: Motion, record: dict[str, Any]) -> tuple[dict, bytes]:
    """A UsdSkel character as a glTF skin with the walk (see the module's doc), and its buffer."""
    import pygltflib as g

    from ..targets.rig import open_usd_rig, usd_skeletons
    from .gltf import AccessorBuffer

    rig: Rig = walk.target.rig
    stage, _ = open_usd_rig(rig.source)
    rest = next(found[4] for found in usd_skeletons(stage) if str(found[0].GetPath()) == rig.skeleton_path)
    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="gaitexport"))
    buffer = AccessorBuffer(gltf)
    to_gltf = _usd_to_gltf(rig)
    gltf.nodes.append(g.Node(name="Character", matrix=quantised(to_gltf.T, 12).ravel().tolist(), children=[]))
    for name, local in zip(rig.names, rest):
        translation, rotation, scale = trs(local)
        gltf.nodes.append(g.Node(name=name, translation=quantised(translation, LENGTH_DECIMALS).tolist(),
                                 rotation=rotation.tolist(), scale=scale.tolist(), children=[]))
    for joint, parent in enumerate(rig.parents):
        (gltf.nodes[0] if parent < 0 else gltf.nodes[parent + 1]).children.append(joint + 1)
    inverse_bind = np.linalg.inv(rig.bind).transpose(0, 2, 1).astype(np.float32)  # column-major
    gltf.skins.append(g.Skin(name=Path(rig.skeleton_path).name, joints=list(range(1, len(rig.names) + 1)),
                             inverseBindMatrices=buffer.add(inverse_bind.reshape(-1, 16), "MAT4")))
    meshes = _skin_meshes(gltf, buffer, rig, 0)
    locals_ = local_transforms(walk, rig, rest)
    moving = sorted(joint_worlds(walk, rig))
    rest_scales = {joint + 1: np.linalg.norm(rest[joint][:3, :3], axis=0) for joint in moving}
    walk_node, channels = _walk_parts(gltf, buffer, walk, {joint + 1: locals_[:, joint] for joint in moving},
                                      rest_scales, to_gltf @ placement(rig))
    gltf.scenes.append(g.Scene(nodes=[0, *meshes, walk_node]))
    gltf.scene = 0
    while len(buffer.data) % 4:
        buffer.data.append(0)
    document = json.loads(gltf.to_json())
    document["animations"] = [_animation(channels)]
    _add_provenance(document, record, Path(rig.source), 0)
    _put_record(document["nodes"][0], record, walk)
    document["buffers"] = [{"byteLength": len(buffer.data)}]
    return document, bytes(buffer.data)


def build_character_gltf(walk: Motion, record: dict[str, Any]) -> tuple[dict, bytes]:
    """The character's glTF document with the walk (see the module's doc), and its one buffer."""
    return (_own_gltf if walk.target.rig.kind == "gltf" else _converted_gltf)(walk, record)


def glb_bytes(document: dict, data: bytes) -> bytes:
    """A glTF document and its buffer packed as a .glb."""
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    length = 12 + 8 + len(text) + 8 + len(data)
    return (struct.pack("<4sII", b"glTF", 2, length) + struct.pack("<II", len(text), _GLB_JSON) + text
            + struct.pack("<II", len(data), _GLB_BIN) + data)


def write_character_gltf(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk on the target's character as .glb or .gltf (one file: the buffer as a data URI),
    atomically; the file written.

    Raises
    ------
    ExportError
        The character's file changed since it was read, or its glTF cannot be written back.
    """
    path = Path(path)
    check_unchanged(walk.target.rig, path)
    document, data = build_character_gltf(walk, record)
    if path.suffix.lower() == ".glb":
        return [atomic_write_bytes(path, glb_bytes(document, data))]
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    return [atomic_write_text(path, json.dumps(document, indent=1, allow_nan=False))]
