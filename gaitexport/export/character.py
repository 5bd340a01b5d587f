"""The walk on the user's own character: the input rig, intact, with the walk as an animation of its joints.

The character (:class:`gaitexport.targets.character.Rig`, read again from its file, whose SHA-256 must
not have changed) is written back with its meshes, skin, inverse bind matrices, names and
hierarchy untouched, plus:

* an animation ``Walk`` of its pelvis joint (translation and rotation), thighs, shins and feet
  (every other joint keeps its rest transform; the upper body rides on the pelvis);
* the poulaines, as in gaitexport's own assets (:func:`gaitexport.export.gltf.poulaine_nodes`,
  :func:`gaitexport.export.usd.poulaine_prims`), under a ``Walk`` group placed in the character's frame;
* the hypothesis record, as in gaitexport's own assets: glTF in the first node's extras,
  USD as ``gaitexport:*`` attributes of the default prim and in the layer's customLayerData;
* in glTF, the walk's provenance packet (KHR_xmp_json_ld, :func:`gaitexport.export.gltf.xmp_packet`,
  declared in ``extensionsUsed``) after the packets the character already has, which are kept with
  their references: ours is referenced from the asset, or, when the asset already names a packet
  (the character's own provenance), from the scene, else from the ``Walk`` animation.

The mapping. Each leg segment of the chain (pelvis, thigh, shank) has a frame; in the bind pose
the rig's segments have one too: z along the bone from the distal joint centre to the proximal
one (thigh: knee to hip), y the knee's hinge (the normal of the bind pose's leg plane when the
knee is bent, else the pelvis's left axis made perpendicular), x = y x z. A segment's motion is
the rigid transform taking its bind frame to the chain's frame at that instant, both in the
character's space (internal x forward, y left, z up -> the rig's forward, left, up: ``Rig.frame``);
every joint of the segment gets it: world(t) = motion(t) @ bind. So bone rolls and rest
orientations never enter: the skin moves rigidly with each segment, the rig's thigh, shin and
foot origins are the chain's hip, knee and ankle centres, and its knees bend as the chain's
(forward). Each animated joint's local transform is then its parent's world at that instant
inverted, times its world (rest scale kept). The pelvis centre moves with the walk's root;
horizontally from where the character stands, vertically so that the supporting ankle is at the
bind pose's ankle height.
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
from ..io.files import file_sha256, read_regular_bytes
from ..io.writing import atomic_write_bytes, atomic_write_text
from ..method.motion import Motion
from ..model.chain import dof_rotations
from ..model.rotations import matrix_to_quaternion, perpendicular_unit, unit_vector
from ..targets.character import SIDES, Rig
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS, quantised

__all__ = ["write_character", "segment_motions", "joint_worlds", "WALK_ANIMATION"]

WALK_ANIMATION = "Walk"
HINGE_MIN_BEND_DEG = 2.0
"""Below this bind-pose knee bend, the hinge is the pelvis's left axis, not the leg plane's normal."""
_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942


def _frame(hinge: np.ndarray, down: np.ndarray) -> np.ndarray:
    """(3, 3) columns x, y, z of a segment frame: z = -down, y = the hinge made perpendicular to z."""
    z = -unit_vector(down)
    y = perpendicular_unit(hinge, z)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _bind_frames(rig: Rig) -> dict[str, np.ndarray]:
    """Bind-pose frames (3, 3) of the pelvis, thighs and shins, the rig's axes (see the module's doc)."""
    hip = {side: rig.bind[rig.roles[f"thigh_{side}"]][:3, 3] for side in SIDES}
    up = rig.frame[:, 2]
    left = unit_vector(hip["left"] - hip["right"])
    frames = {"pelvis": np.stack([np.cross(left, perpendicular_unit(up, left)), left, perpendicular_unit(up, left)], axis=1)}
    for side in SIDES:
        knee, ankle = (rig.bind[rig.roles[f"{part}_{side}"]][:3, 3] for part in ("shin", "foot"))
        femur, tibia = knee - hip[side], ankle - knee
        normal = np.cross(femur, tibia)
        bent = np.linalg.norm(normal) > np.sin(np.radians(HINGE_MIN_BEND_DEG)) * np.linalg.norm(femur) * np.linalg.norm(tibia)
        hinge = unit_vector(normal) if bent and normal @ left > 0 else left
        frames[f"thigh_{side}"] = _frame(hinge, femur)
        frames[f"shin_{side}"] = _frame(hinge, tibia)
    return frames


def _rigid(rotation: np.ndarray, moved_from: np.ndarray, moved_to: np.ndarray) -> np.ndarray:
    """(n, 4, 4) transforms x -> moved_to + rotation (x - moved_from); ``rotation`` (n, 3, 3), points (n, 3) or (3,)."""
    transform = np.tile(np.eye(4), (len(rotation), 1, 1))
    transform[:, :3, :3] = rotation
    transform[:, :3, 3] = moved_to - np.einsum("nij,nj->ni", rotation, np.broadcast_to(moved_from, (len(rotation), 3)))
    return transform


def placement(walk: Motion, rig: Rig) -> np.ndarray:
    """(4, 4) internal frame (metres) -> the rig's space (its unit): where the walk's world lies on the character."""
    scale = rig.meters_per_unit
    up = rig.frame[:, 2]
    centre = rig.pelvis_centre()
    ankle_height = np.mean([rig.bind[rig.roles[f"foot_{side}"]][:3, 3] @ up for side in SIDES]) * scale
    matrix = np.eye(4)
    matrix[:3, :3] = rig.frame / scale
    matrix[:3, 3] = centre - up * (centre @ up) + up * (ankle_height - walk.ankle_height) / scale
    return matrix


def segment_motions(walk: Motion, rig: Rig) -> dict[str, np.ndarray]:
    """The rigid motion (n_frames, 4, 4), rig space and unit, of the pelvis, each thigh and each shin."""
    place = placement(walk, rig)
    world = rig.frame
    bind = _bind_frames(rig)
    chain = walk.chain
    angles = walk.angles

    def point(internal: np.ndarray) -> np.ndarray:
        return internal @ place[:3, :3].T + place[:3, 3]

    pelvis = dof_rotations(angles, ["pelvis_tilt", "pelvis_list", "pelvis_rotation"])
    motions = {"pelvis": _rigid(world @ pelvis @ bind["pelvis"].T, rig.pelvis_centre(), point(walk.root))}
    for side, s in (("left", "l"), ("right", "r")):
        thigh = pelvis @ dof_rotations(angles, [f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}"])
        shank = thigh @ dof_rotations(angles, [f"knee_angle_{s}"])
        hip, knee = (rig.bind[rig.roles[f"{part}_{side}"]][:3, 3] for part in ("thigh", "shin"))
        motions[f"thigh_{side}"] = _rigid(world @ thigh @ bind[f"thigh_{side}"].T, hip,
                                          point(walk.root + getattr(chain, f"hip_{side}")))
        motions[f"shin_{side}"] = _rigid(world @ shank @ bind[f"shin_{side}"].T, knee,
                                         point(walk.root + getattr(chain, f"knee_{side}")))
    return motions


def joint_worlds(walk: Motion, rig: Rig) -> dict[int, np.ndarray]:
    """Joint index -> its world transform (n_frames, 4, 4), rig space: the animated joints (pelvis,
    thighs, shins and feet: a foot moves with its shin)."""
    motions = segment_motions(walk, rig)
    segment_of = {"pelvis": "pelvis"}
    for side in SIDES:
        segment_of.update({f"thigh_{side}": f"thigh_{side}", f"shin_{side}": f"shin_{side}", f"foot_{side}": f"shin_{side}"})
    return {rig.roles[role]: motions[segment] @ rig.bind[rig.roles[role]] for role, segment in segment_of.items()}


def _rotations(matrices: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of linear parts ``matrices`` (n, 3, 3) = R diag(scale), by polar decomposition."""
    u, _, vt = np.linalg.svd(matrices / scale)
    rotation = u @ vt
    flip = np.linalg.det(rotation) < 0
    u[flip, :, -1] *= -1
    return np.where(flip[:, None, None], u @ vt, rotation)


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(n, 3, 3) -> (n, 4) [x, y, z, w], each on the side of the previous one (LINEAR keys interpolate short)."""
    quaternions = matrix_to_quaternion(rotations)
    for k in range(1, len(quaternions)):
        if quaternions[k] @ quaternions[k - 1] < 0:
            quaternions[k] = -quaternions[k]
    return quantised(quaternions, ANGLE_DECIMALS)


def _check_source(rig: Rig, path: Path) -> None:
    if file_sha256(rig.source) != rig.sha256:
        raise ExportError(path, "-", f"the character {rig.source} changed since it was read",
                          "run gaitexport again on the file as it is now")


def _trs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4 x 4 local transform's translation (3,), rotation [x, y, z, w] (4,) and scale (3,)."""
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    rotation = _rotations(matrix[None, :3, :3], scale)[0]
    return matrix[:3, 3], matrix_to_quaternion(rotation), scale


# --- glTF ---------------------------------------------------------------------------------------


def _gltf_locals(walk: Motion, rig: Rig, scene: dict) -> dict[int, np.ndarray]:
    """Node index -> local transforms (n_frames, 4, 4) of the animated joints' nodes."""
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


def _walk_side(walk: Motion, locals_: dict[int, np.ndarray], scene: dict):
    """The poulaines and the animation's accessors as a pygltflib document: (document, data, group node,
    [(target node, path, time accessor, output accessor, interpolation)], node index in the side document
    or the character's)."""
    import pygltflib as g

    from .gltf import AccessorBuffer, gltf_positions, poulaine_nodes

    side = g.GLTF2()
    buffer = AccessorBuffer(side)
    group, targets = poulaine_nodes(side, buffer, walk)
    time = buffer.add(walk.time.astype(np.float32), "SCALAR", bounds=True)
    channels = []
    for node, local in locals_.items():
        _, _, scale = _trs(scene["local"][node])
        rotation = _quaternions(_rotations(local[:, :3, :3], scale)).astype(np.float32)
        translation = quantised(local[:, :3, 3], LENGTH_DECIMALS).astype(np.float32)
        channels.append((node, "translation", time, buffer.add(translation, "VEC3"), "LINEAR", False))
        channels.append((node, "rotation", time, buffer.add(rotation, "VEC4"), "LINEAR", False))
    channels.append((group, "translation", time, buffer.add(gltf_positions(walk.root), "VEC3"), "LINEAR", True))
    for node, times, keys in targets:
        key_times = buffer.add(times, "SCALAR", bounds=True)
        channels.append((node, "translation", key_times, buffer.add(keys, "VEC3"), "LINEAR", True))
    while len(buffer.data) % 4:
        buffer.data.append(0)
    return json.loads(side.to_json()), bytes(buffer.data), group, channels


def _animated_node_trs(document: dict, node: int, local: np.ndarray) -> None:
    """An animated node given by a ``matrix`` gets its TRS instead (glTF animates TRS only)."""
    entry = document["nodes"][node]
    if "matrix" in entry:
        del entry["matrix"]
        translation, rotation, scale = _trs(local)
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


def build_character_gltf(walk: Motion, record: dict[str, Any]) -> tuple[dict, bytes]:
    """The character's glTF document with the walk, and its one buffer."""
    from ..io.gltf import read_skins
    from .gltf import TO_GLTF

    rig: Rig = walk.target.rig
    source = Path(rig.source)
    scene = read_skins(source)
    document = copy.deepcopy(scene["document"])
    data = _merged_buffer(document, scene["buffers"], source)
    locals_ = _gltf_locals(walk, rig, scene)
    for node in locals_:
        _animated_node_trs(document, node, scene["local"][node])
    side, side_data, group, channels = _walk_side(walk, locals_, scene)
    offsets = _append(document, side, data, side_data)
    place = placement(walk, rig)
    frame = {"name": "Walk", "children": [group + offsets["nodes"]], "translation": place[:3, 3].tolist(),
             "rotation": matrix_to_quaternion(rig.frame @ TO_GLTF.T).tolist()}
    document["nodes"].append(frame)
    chosen = document.get("scene", 0) if document.get("scenes") else None
    if chosen is None:
        document["scenes"], document["scene"], chosen = [{"nodes": scene["roots"]}], 0, 0
    document["scenes"][chosen].setdefault("nodes", []).append(len(document["nodes"]) - 1)
    samplers, targets = [], []
    for node, path, time, output, interpolation, walk_node in channels:
        samplers.append({"input": time + offsets["accessors"], "output": output + offsets["accessors"],
                         "interpolation": interpolation})
        targets.append({"sampler": len(samplers) - 1,
                        "target": {"node": node + offsets["nodes"] if walk_node else node, "path": path}})
    document.setdefault("animations", []).append({"name": WALK_ANIMATION, "samplers": samplers, "channels": targets})
    _add_provenance(document, record, source, chosen)
    first = document["nodes"][0]
    extras = first.get("extras", {})
    extras = dict(extras) if isinstance(extras, dict) else {"extras": extras}
    extras.update({"gaitexport:record": json.dumps(record, sort_keys=True), "gaitexport:joint_angles": walk.angles.tolist()})
    first["extras"] = extras
    data += b"\0" * (-len(data) % 4)
    document["buffers"] = [{"byteLength": len(data)}]
    return document, bytes(data)


def _glb(document: dict, data: bytes) -> bytes:
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    length = 12 + 8 + len(text) + 8 + len(data)
    return (struct.pack("<4sII", b"glTF", 2, length) + struct.pack("<II", len(text), _GLB_JSON) + text
            + struct.pack("<II", len(data), _GLB_BIN) + data)


def write_character_gltf(walk: Motion, record: dict[str, Any], path: Path) -> list[Path]:
    """Write the character with the walk as .glb or .gltf (one file: the buffer as a data URI)."""
    document, data = build_character_gltf(walk, record)
    if path.suffix.lower() == ".glb":
        return [atomic_write_bytes(path, _glb(document, data))]
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    return [atomic_write_text(path, json.dumps(document, indent=1, allow_nan=False))]


# --- USD ----------------------------------------------------------------------------------------


def usd_local_transforms(walk: Motion, rig: Rig, rest: np.ndarray) -> np.ndarray:
    """(n_frames, n_joints, 4, 4) joint-local transforms of the walk: the animated joints' from their
    worlds, the others' ``rest`` (n_joints, 4, 4)."""
    desired = joint_worlds(walk, rig)
    n = len(walk.time)
    world = np.empty((n, len(rig.names), 4, 4))
    local = np.broadcast_to(rest, (n, *rest.shape)).copy()
    for joint, parent in enumerate(rig.parents):  # UsdSkel orders parents before children
        above = np.eye(4)[None] if parent < 0 else world[:, parent]
        if joint in desired:
            world[:, joint] = desired[joint]
            local[:, joint] = np.linalg.inv(above) @ desired[joint]
        else:
            world[:, joint] = above @ rest[joint]
    return local


def _animation_path(stage, skeleton_path: str) -> str:
    name, count = f"{skeleton_path}/{WALK_ANIMATION}", 1
    while stage.GetPrimAtPath(name):
        name, count = f"{skeleton_path}/{WALK_ANIMATION}{count}", count + 1
    return name


def _usd_animation(stage, walk: Motion, rig: Rig) -> None:
    from pxr import Gf, UsdSkel, Vt

    from ..targets.character import usd_skeletons

    prim = stage.GetPrimAtPath(rig.skeleton_path)
    found = [s for s in usd_skeletons(stage) if s[0].GetPath() == prim.GetPath()]
    _, joints, _, _, rest = found[0]
    local = usd_local_transforms(walk, rig, rest)
    scale = np.linalg.norm(rest[:, :3, :3], axis=1)
    animation = UsdSkel.Animation.Define(stage, _animation_path(stage, rig.skeleton_path))
    animation.CreateJointsAttr(Vt.TokenArray(list(joints)))
    translations, rotations, scales = (animation.CreateTranslationsAttr(), animation.CreateRotationsAttr(),
                                       animation.CreateScalesAttr())
    per_joint = np.stack([_quaternions(_rotations(local[:, j, :3, :3], scale[j])) for j in range(len(joints))], axis=1)
    halves = Vt.Vec3hArray([Gf.Vec3h(*map(float, s)) for s in scale])
    for frame in range(len(walk.time)):
        translations.Set(Vt.Vec3fArray(quantised(local[frame, :, :3, 3], LENGTH_DECIMALS).tolist()), frame)
        rotations.Set(Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in per_joint[frame]]),
                      frame)
        scales.Set(halves, frame)
    UsdSkel.BindingAPI.Apply(prim).CreateAnimationSourceRel().SetTargets([animation.GetPath()])


def build_character_stage(walk: Motion, record: dict[str, Any], path: Path):
    """The character's stage (an anonymous copy of its root layer) with the walk."""
    from pxr import Sdf, Usd, UsdGeom

    from ..targets.character import open_usd_rig
    from .usd import poulaine_prims, record_attributes, usd_matrix

    rig: Rig = walk.target.rig
    _, layer = open_usd_rig(rig.source)
    copy_layer = Sdf.Layer.CreateAnonymous(".usda")
    copy_layer.TransferContent(layer)
    stage = Usd.Stage.Open(copy_layer)
    _usd_animation(stage, walk, rig)
    stage.SetTimeCodesPerSecond(walk.fps)
    stage.SetFramesPerSecond(walk.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(len(walk.time) - 1)
    if stage.GetPrimAtPath("/Walk"):
        raise ExportError(path, "/Walk", "the character already has a /Walk prim, where the poulaines go",
                          "rename that prim in the character")
    group = UsdGeom.Xform.Define(stage, "/Walk")
    skeleton_to_world = np.array(UsdGeom.Imageable(stage.GetPrimAtPath(rig.skeleton_path)).ComputeLocalToWorldTransform(
        Usd.TimeCode.Default()), float).T
    group.AddTransformOp().Set(usd_matrix(skeleton_to_world @ placement(walk, rig)))
    poulaine_prims(stage, walk)
    if not copy_layer.defaultPrim:
        copy_layer.defaultPrim = rig.skeleton_path.split("/")[1]
    record_attributes(stage.GetPrimAtPath(f"/{copy_layer.defaultPrim}"), record, walk)
    custom = dict(copy_layer.customLayerData)
    custom["gaitexport:record"] = json.dumps(record, sort_keys=True)
    copy_layer.customLayerData = custom
    return stage


def write_character_usd(walk: Motion, record: dict[str, Any], path: Path) -> list[Path]:
    """Write the character with the walk as .usda, .usdc or .usdz (by extension), atomically."""
    from .usd import write_layer

    stage = build_character_stage(walk, record, path)  # held while its layer is written
    return write_layer(stage.GetRootLayer(), path)


def write_character(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk on the target's rigged character, in the format of ``path``'s extension
    (.glb, .gltf, .usda, .usdc, .usdz); the file written.

    Raises
    ------
    ExportError
        A format that cannot hold the character (a glTF character as USD, or the reverse), or a
        character file that changed since it was read.
    """
    path = Path(path)
    rig: Rig = walk.target.rig
    suffix = path.suffix.lower()
    wanted = "gltf" if suffix in (".glb", ".gltf") else "usd" if suffix in (".usda", ".usdc", ".usdz") else None
    if wanted is None:
        raise ExportError(path, "-", f"{suffix!r} cannot hold a rigged character", "use .glb, .gltf, .usda or .usdc")
    if wanted != rig.kind:
        formats = "glb,gltf" if rig.kind == "gltf" else "usda,usdc,usdz"
        raise ExportError(path, "format", f"the character is a {rig.kind.upper()} file and is written back as one",
                          f"use --format {formats}")
    _check_source(rig, path)
    return (write_character_gltf if wanted == "gltf" else write_character_usd)(walk, record, path)
