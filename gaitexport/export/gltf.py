"""glTF 2.0 assets (.gltf, .glb) of a walk (pygltflib).

glTF is +Y up, +Z forward, metres: the internal frame (x forward, y left, z up) maps to
(X, Y, Z) = (y, z, x); positions and rotations are converted here, and quaternions written
[x, y, z, w]. Scene roots:

* ``Walk``: the joint hierarchy (Pelvis -> HipL -> KneeL -> AnkleL -> HeelL, BallL -> ToeL, ... R); its extras hold the
  hypothesis record (exact, as JSON text: pygltflib drops empty lists and nulls), a readable
  summary of it, and the joint angles in radians (Blender imports node extras as custom
  properties);
* ``Bones``: the generated bone shapes, one skinned mesh, each vertex bound to one joint
  (weight 1), a scene root as glTF requires;
* ``Ground``: the ground plane (y = 0) under the walk, two triangles;
* ``Poulaines``: follows the pelvis centre (translation only); children: the two poulaines as
  LINE_STRIP meshes, and two target nodes (``AnkleLeftTarget``, ``AnkleRightTarget``) that
  travel the Hermite loops over the whole animation, the right one half a cycle after the left,
  by LINEAR samplers (:func:`_linear_keys`) whose last key is the walk's last frame, as every
  channel's (every format ends there).

Why LINEAR and not CUBICSPLINE: CUBICSPLINE keys at the characteristic points reproduce the loops
exactly, but Blender's importer ignores their tangents and interpolates the values linearly: its
targets cut the loops' corners by up to 31 mm. LINEAR keys are read alike by every importer;
they are placed at the characteristic points and uniformly in time at the frame rate, the density
doubled until linear interpolation between them stays within :data:`LINEAR_TOLERANCE` (0.5 mm)
of the loop, measured at 16 points per key interval. Measured on lucy.glb (35 cm steps, 0.89 s
cycle, 24 fps): 24 keys per cycle leave 8.1 mm, 48 leave 3.2 mm, 96 leave 0.96 mm; the written
176 per cycle (22 doubled thrice) plus the 4 characteristic points leave 0.31 mm; with the cycle
in 0.77 s (50 cm steps), 156 keys leave 0.19 mm. So one LINEAR target per foot is within 1 mm in
every importer, and the exact CUBICSPLINE copy is not kept (two targets per foot, one of them
wrong in Blender, would mislead).

Animation: LINEAR samplers for every joint's rotation and the root's translation, at the
walk's frames. A .gltf embeds its buffer as a data URI, so that each asset is one file.

Provenance: an XMP packet (KHR_xmp_json_ld, declared in ``extensionsUsed``, referenced from
``asset``): dc:title, dc:creator (``gaitexport <version>``), dc:source (the target's input's
file name, never its folder), dc:description (the hypotheses), dc:rights and xmpRights:UsageTerms (the licences of the
database walks the walk was made from, as the record names them).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError, InputError
from ..io.files import parse_json, read_regular_bytes
from ..io.writing import atomic_write_bytes
from ..method.motion import Motion
from ..model.rotations import matrix_to_quaternion, quaternion_to_matrix
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS, quantised, quantised_transforms
from .rig import (
    JOINTS,
    ground_quad,
    joint_local_transforms,
    rest_local_transforms,
    rest_world_transforms,
    segment_shapes,
)

__all__ = ["write_gltf", "read_record", "animated_positions", "joint_positions", "read_asset", "lowest_foot_vertex",
           "AccessorBuffer", "decoded_accessor", "with_members", "Members", "gltf_positions", "ground_node", "poulaine_nodes", "xmp_packet", "XMP", "GLTF_SUFFIXES",
           "TO_GLTF"]

GLTF_SUFFIXES = (".gltf", ".glb")
TO_GLTF = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Internal (x forward, y left, z up) -> glTF (X, Y, Z) = (y, z, x)."""
_CURVE_SAMPLES = 200
LINEAR_TOLERANCE = 0.5e-3
"""Largest distance (m) between the LINEAR ankle targets, interpolated, and their Hermite loops."""
_CHECKS_PER_INTERVAL = 16
_MAX_KEYS_PER_CYCLE = 4096
XMP = "KHR_xmp_json_ld"


class AccessorBuffer:
    """Accessors packed into one binary buffer (4-byte aligned)."""

    def __init__(self, gltf) -> None:
        self.gltf = gltf
        self.data = bytearray()

    def add(self, array: np.ndarray, kind: str, target: int | None = None, bounds: bool = False,
            component: int | None = None) -> int:
        import pygltflib as g

        array = np.ascontiguousarray(array)
        component = component or (g.FLOAT if array.dtype == np.float32 else g.UNSIGNED_SHORT)
        while len(self.data) % 4:
            self.data.append(0)
        offset = len(self.data)
        self.data += array.tobytes()
        view = g.BufferView(buffer=0, byteOffset=offset, byteLength=array.nbytes, target=target)
        self.gltf.bufferViews.append(view)
        accessor = g.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=component,
                              count=len(array), type=kind)
        if bounds:
            flat = array.reshape(len(array), -1)
            accessor.min, accessor.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(..., 3, 3) internal rotations -> (..., 4) glTF quaternions [x, y, z, w], normalised, float32."""
    converted = TO_GLTF @ rotations @ TO_GLTF.T
    quaternions = matrix_to_quaternion(converted.reshape(-1, 3, 3))
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    return quantised(quaternions.reshape(*rotations.shape[:-2], 4), ANGLE_DECIMALS).astype(np.float32)


def gltf_positions(points: np.ndarray) -> np.ndarray:
    """(..., 3) internal points -> glTF axes, at :data:`~gaitexport.units.LENGTH_DECIMALS`, float32."""
    return quantised(np.asarray(points) @ TO_GLTF.T, LENGTH_DECIMALS).astype(np.float32)


def _rig_nodes(gltf, walk: Motion, record: dict[str, Any]) -> list[int]:
    import pygltflib as g

    rest = rest_local_transforms(walk)
    first = len(gltf.nodes)
    h = record["hypotheses"]
    summary = {"step_cm": h["step_cm"], "spacing_cm": h["spacing_cm"], "stance_height_cm": h["stance_height_cm"],
               "speed_m_s": h["speed_m_s"], "database_id": record["database"]["id"],
               "chosen": {axis: c["walk"] for axis, c in record["chosen"].items()}, "target": record["target"]["source"]}
    # The exact record as JSON text (pygltflib drops empty lists and nulls from extras), a readable
    # summary for DCC custom properties, and the joint angles.
    extras = {"gaitexport": summary, "gaitexport:record": json.dumps(record, sort_keys=True),
              "gaitexport:joint_angles": walk.angles.tolist()}
    gltf.nodes.append(g.Node(name="Walk", children=[first + 1], extras=extras))
    for index, joint in enumerate(JOINTS):
        node = g.Node(name=joint.rsplit("/", 1)[-1], translation=gltf_positions(rest[index, :3, 3]).tolist(),
                      rotation=_quaternions(rest[index, :3, :3]).tolist())
        gltf.nodes.append(node)
    joint_nodes = [first + 1 + k for k in range(len(JOINTS))]
    for index, joint in enumerate(JOINTS):
        children = [joint_nodes[k] for k, other in enumerate(JOINTS) if other.rsplit("/", 1)[0] == joint and "/" in other]
        if children:
            gltf.nodes[joint_nodes[index]].children = children
    return joint_nodes


def _bind_world(walk: Motion) -> np.ndarray:
    """(13, 4, 4) rest-pose world transforms of the joints in glTF axes."""
    change = np.eye(4)
    change[:3, :3] = TO_GLTF
    return change @ rest_world_transforms(walk) @ change.T


def _bones(gltf, buffer: AccessorBuffer, walk: Motion, joint_nodes: list[int]) -> int:
    import pygltflib as g

    world = _bind_world(walk)
    positions, joints, faces = [], [], []
    for _, joint, vertices, shape_faces in segment_shapes(walk):
        index = JOINTS.index(joint)
        local = vertices @ TO_GLTF.T
        placed = local @ world[index][:3, :3].T + world[index][:3, 3]
        faces.append(shape_faces + sum(len(p) for p in positions))
        positions.append(placed)
        joints.append(np.full(len(placed), index))
    positions = np.vstack(positions).astype(np.float32)
    joint_ids = np.zeros((len(positions), 4), np.uint16)
    joint_ids[:, 0] = np.concatenate(joints)
    weights = np.zeros((len(positions), 4), np.float32)
    weights[:, 0] = 1.0
    wide = len(positions) > 65535
    indices = np.vstack(faces).astype(np.uint32 if wide else np.uint16).ravel()
    attributes = g.Attributes(
        POSITION=buffer.add(positions, "VEC3", g.ARRAY_BUFFER, bounds=True),
        JOINTS_0=buffer.add(joint_ids, "VEC4", g.ARRAY_BUFFER, component=g.UNSIGNED_SHORT),
        WEIGHTS_0=buffer.add(weights, "VEC4", g.ARRAY_BUFFER),
    )
    primitive = g.Primitive(attributes=attributes, indices=buffer.add(
        indices, "SCALAR", g.ELEMENT_ARRAY_BUFFER, component=g.UNSIGNED_INT if wide else g.UNSIGNED_SHORT),
        mode=g.TRIANGLES)
    gltf.meshes.append(g.Mesh(name="Bones", primitives=[primitive]))
    inverse = quantised_transforms(np.linalg.inv(world)).astype(np.float32)
    # Column-major MAT4: numpy's row-major bytes of the transpose.
    ibm = buffer.add(np.ascontiguousarray(inverse.transpose(0, 2, 1)), "MAT4")
    gltf.skins.append(g.Skin(name="Skeleton", joints=joint_nodes, skeleton=joint_nodes[0], inverseBindMatrices=ibm))
    gltf.nodes.append(g.Node(name="Bones", mesh=len(gltf.meshes) - 1, skin=len(gltf.skins) - 1))
    return len(gltf.nodes) - 1


def ground_node(gltf, buffer: AccessorBuffer, walk: Motion) -> int:
    """A ``Ground`` node of the ground plane under the walk (:func:`gaitexport.export.rig.ground_quad`, glTF axes)."""
    import pygltflib as g

    corners = gltf_positions(ground_quad(walk))
    indices = np.array([0, 1, 2, 0, 2, 3], np.uint16)  # counter-clockwise seen from above (TO_GLTF is a rotation)
    primitive = g.Primitive(attributes=g.Attributes(POSITION=buffer.add(corners, "VEC3", g.ARRAY_BUFFER, bounds=True)),
                            indices=buffer.add(indices, "SCALAR", g.ELEMENT_ARRAY_BUFFER), mode=g.TRIANGLES)
    gltf.meshes.append(g.Mesh(name="Ground", primitives=[primitive]))
    gltf.nodes.append(g.Node(name="Ground", mesh=len(gltf.meshes) - 1))
    return len(gltf.nodes) - 1


def _sorted_distinct(values: np.ndarray) -> np.ndarray:
    """The distinct values of a 1-D array (no NaN), sorted: ``np.unique``'s result, without the
    24 ms import of ``numpy.ma`` that numpy 2's ``np.unique`` makes on its first call."""
    ordered = np.sort(values)
    return ordered[np.r_[True, ordered[1:] != ordered[:-1]]]


def _linear_keys(loop, duration: float, offset: float, span: float, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """LINEAR keys of a target travelling a Hermite loop once per ``duration`` seconds, at loop phase
    ``(t / duration + offset) mod 1``, over ``[0, span]`` seconds: keys at the characteristic points
    and uniformly in time, from the frame rate on, the density doubled until linear interpolation
    stays within :data:`LINEAR_TOLERANCE` of the loop (checked at :data:`_CHECKS_PER_INTERVAL`
    points per interval; at most :data:`_MAX_KEYS_PER_CYCLE` keys per cycle).

    Returns the key times (k,) float32 seconds and positions (k, 3) float32, glTF axes, metres.
    """
    cycles = span / duration
    corners = np.mod(loop.phases - offset, 1.0)
    corners = (corners[None, :] + np.arange(int(np.ceil(cycles)) + 1)[:, None]).ravel()
    per_cycle = max(int(np.ceil(duration * fps)), 4)
    while True:
        uniform = np.linspace(0.0, span, int(np.ceil(cycles * per_cycle)) + 1)  # the last key at span itself
        times = _sorted_distinct(np.r_[uniform, corners[corners < cycles] * duration].astype(np.float32))
        values = loop.evaluate(np.mod(times / duration + offset, 1.0))
        fraction = np.linspace(0.0, 1.0, _CHECKS_PER_INTERVAL + 1)[1:-1]
        between = (times[:-1, None] + fraction * np.diff(times)[:, None]).ravel()
        interpolated = np.stack([np.interp(between, times, values[:, axis]) for axis in range(3)], axis=1)
        drift = np.linalg.norm(interpolated - loop.evaluate(np.mod(between / duration + offset, 1.0)), axis=1).max()
        if drift <= LINEAR_TOLERANCE or per_cycle >= _MAX_KEYS_PER_CYCLE:
            return times, gltf_positions(values)
        per_cycle *= 2


def poulaine_nodes(gltf, buffer: AccessorBuffer, walk: Motion) -> tuple[int, list[tuple[int, np.ndarray, np.ndarray]]]:
    import pygltflib as g

    group = g.Node(name="Poulaines", children=[])
    gltf.nodes.append(group)
    group_index = len(gltf.nodes) - 1
    targets = []
    phase = np.linspace(0.0, 1.0, _CURVE_SAMPLES + 1)
    for side, loop in (("Left", walk.retargeted.loop_left), ("Right", walk.retargeted.loop_right)):
        points = gltf_positions(loop.evaluate(phase))
        primitive = g.Primitive(attributes=g.Attributes(POSITION=buffer.add(points, "VEC3", g.ARRAY_BUFFER, bounds=True)),
                                mode=g.LINE_STRIP)
        gltf.meshes.append(g.Mesh(name=f"Poulaine{side}", primitives=[primitive]))
        gltf.nodes.append(g.Node(name=f"Poulaine{side}", mesh=len(gltf.meshes) - 1))
        group.children.append(len(gltf.nodes) - 1)
        gltf.nodes.append(g.Node(name=f"Ankle{side}Target", translation=gltf_positions(loop.points[0]).tolist()))
        group.children.append(len(gltf.nodes) - 1)
        duration = walk.retargeted.duration
        times, keys = _linear_keys(loop, duration, 0.0 if side == "Left" else 0.5, float(walk.time[-1]), walk.fps)
        targets.append((len(gltf.nodes) - 1, times, keys))
    return group_index, targets


def _animation(gltf, buffer: AccessorBuffer, walk: Motion, joint_nodes: list[int], group: int, targets) -> None:
    import pygltflib as g

    translations, rotations = joint_local_transforms(walk)
    time = buffer.add(walk.time.astype(np.float32), "SCALAR", bounds=True)
    samplers, channels = [], []

    def channel(node: int, path: str, input_accessor: int, output: np.ndarray, kind: str, interpolation: str) -> None:
        samplers.append(g.AnimationSampler(input=input_accessor, output=buffer.add(output, kind),
                                           interpolation=interpolation))
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1,
                                           target=g.AnimationChannelTarget(node=node, path=path)))

    channel(joint_nodes[0], "translation", time, gltf_positions(translations[:, 0]), "VEC3", g.ANIM_LINEAR)
    channel(group, "translation", time, gltf_positions(walk.root), "VEC3", g.ANIM_LINEAR)
    for index, node in enumerate(joint_nodes):
        channel(node, "rotation", time, _quaternions(rotations[:, index]), "VEC4", g.ANIM_LINEAR)
    for node, times, keys in targets:
        key_times = buffer.add(times, "SCALAR", bounds=True)
        channel(node, "translation", key_times, keys, "VEC3", g.ANIM_LINEAR)
    gltf.animations.append(g.Animation(name="Walk", samplers=samplers, channels=channels))


def _language_alternative(text: str) -> dict[str, Any]:
    return {"@type": "rdf:Alt", "rdf:_1": {"@language": "x-default", "@value": text}}


def xmp_packet(record: dict[str, Any]) -> dict[str, Any]:
    """The asset's provenance as a KHR_xmp_json_ld packet (JSON-LD, Dublin Core and XMP Rights)."""
    h = record["hypotheses"]
    licences = record["database"].get("licences", {})
    rights = ("Derived from the motion captures of gaitexport's walk database " + record["database"]["id"][:12]
              + ": " + "; ".join(f"{licence} ({len(walks)} walks: {', '.join(walks)})" for licence, walks in licences.items())
              + ". The walks' notices (gaitexport/data/NOTICE) apply; CC-BY-SA-3.0 (HDM05) requires sharing alike.")
    description = (f"Walk generated for {Path(str(record['target']['source'])).name}: step {h['step_cm']:.1f} cm, "
                   f"spacing {h['spacing_cm']:.1f} cm, stance height {h['stance_height_cm']:.1f} cm, "
                   f"speed {h['speed_m_s']:.3f} m/s (Pronost et al. 2005)")
    return {
        "@context": {"dc": "http://purl.org/dc/elements/1.1/", "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
                     "xmpRights": "http://ns.adobe.com/xap/1.0/rights/"},
        "@id": "",
        "dc:title": _language_alternative(f"{Path(str(record['target']['source'])).stem} walk"),
        "dc:creator": {"@list": [f"gaitexport {record['gaitexport']}"]},
        "dc:source": str(record["target"]["source"]),
        "dc:description": _language_alternative(description),
        "dc:rights": _language_alternative(rights),
        "xmpRights:UsageTerms": _language_alternative(rights),
    }


def build_gltf(walk: Motion, record: dict[str, Any]):
    """The walk as a pygltflib document (buffer not yet attached) and its binary data."""
    import pygltflib as g

    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator=f"gaitexport {record['gaitexport']}",
                                 extensions={XMP: {"packet": 0}}),
                   extensionsUsed=[XMP], extensions={XMP: {"packets": [xmp_packet(record)]}})
    buffer = AccessorBuffer(gltf)
    joint_nodes = _rig_nodes(gltf, walk, record)
    bones = _bones(gltf, buffer, walk, joint_nodes)
    ground = ground_node(gltf, buffer, walk)
    group, targets = poulaine_nodes(gltf, buffer, walk)
    _animation(gltf, buffer, walk, joint_nodes, group, targets)
    gltf.scenes.append(g.Scene(name="Walk", nodes=[0, bones, ground, group]))
    gltf.scene = 0
    while len(buffer.data) % 4:
        buffer.data.append(0)
    return gltf, bytes(buffer.data)


def write_gltf(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk as .gltf (one file, data URI) or .glb, atomically; the file written."""
    import pygltflib as g

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise ExportError(path, "-", f"not a glTF extension {suffix!r}", "use .gltf or .glb")
    gltf, data = build_gltf(walk, record)
    if suffix == ".glb":
        gltf.buffers.append(g.Buffer(byteLength=len(data)))
        gltf.set_binary_blob(data)
        payload = b"".join(gltf.save_to_bytes())
    else:
        uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
        gltf.buffers.append(g.Buffer(byteLength=len(data), uri=uri))
        payload = gltf.gltf_to_json().encode("utf-8")
    return [atomic_write_bytes(path, payload)]


def read_record(path: Path) -> tuple[dict[str, Any], np.ndarray]:
    """The record and joint angles ((n_frames, 11), radians) in the extras of a glTF asset's node that holds
    them (gaitexport's own: the first; a character's: its skeleton's root).

    The file is read by :mod:`gaitexport.io.gltf` (its container and JSON checked; no buffer read).

    Raises
    ------
    InputError
        Not readable as glTF, or without a record.
    """
    from ..io.gltf import load_document

    document = load_document(path)
    nodes = document.get("nodes")
    nodes = nodes if isinstance(nodes, list) else []
    holder = next((k for k, node in enumerate(nodes) if isinstance(node, dict) and isinstance(node.get("extras"), dict)
                   and isinstance(node["extras"].get("gaitexport:record"), str)), None)
    if holder is None:
        raise InputError(path, "/nodes/*/extras", "no hypothesis record in the asset", "give an asset made by gaitexport")
    extras = nodes[holder]["extras"]
    angles = extras.get("gaitexport:joint_angles")
    try:
        angles = np.asarray(angles, dtype=float)
    except (TypeError, ValueError):
        raise InputError(path, f"/nodes/{holder}/extras/gaitexport:joint_angles", "not a table of numbers",
                         "give an asset made by gaitexport, unedited") from None
    return parse_json(extras["gaitexport:record"], path, "a hypothesis record", InputError), angles


def decoded_accessor(gltf: Any, blob: bytes, index: int, dtype: Any = np.float32) -> np.ndarray:
    """A tightly packed accessor of ``dtype`` components (FLOAT by default; UNSIGNED_SHORT joints...) as a
    (count, width) float array, MAT4 as 16 columns in the file's column-major order (of a document read by
    pygltflib or :func:`with_members`, and its binary chunk ``blob``)."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    data = np.frombuffer(blob, dtype, accessor.count * width, view.byteOffset + (accessor.byteOffset or 0))
    return data.reshape(accessor.count, width).astype(float)


class Members(dict):
    """A glTF JSON object read as pygltflib's dataclasses are: a member as an attribute, None when absent."""

    __getattr__ = dict.get


def with_members(value: Any) -> Any:
    """JSON data with each object a :class:`Members` (nesting bounded by the reader's check)."""
    if isinstance(value, dict):
        return Members({key: with_members(item) for key, item in value.items()})
    if isinstance(value, list):
        return [with_members(item) for item in value]
    return value


def _glb_binary(path: Path) -> bytes:
    """The BIN chunk of a .glb: the second chunk, after the 12-byte header and the JSON chunk."""
    data = read_regular_bytes(path, "a glTF asset (.glb)", InputError)
    try:
        json_length = struct.unpack_from("<I", data, 12)[0]
        binary_length = struct.unpack_from("<I", data, 20 + json_length)[0]
    except struct.error:
        raise InputError(path, "GLB chunk 1", "missing (the file is truncated)", "write the asset again") from None
    blob = data[28 + json_length:28 + json_length + binary_length]
    if len(blob) != binary_length:
        raise InputError(path, "GLB chunk 1", "truncated", "write the asset again")
    return blob


def joint_positions(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The world positions of the joints an asset written by :func:`write_gltf` animates, evaluated
    from its nodes and its animation's samplers at their key times (the walk's frames).

    The JSON is read by :mod:`gaitexport.io.gltf` (checked), not decoded by pygltflib (0.1 s).

    Returns
    -------
    times : (n,) float array, seconds
    positions : dict of str to (n, 3) float arrays
        Joint node name (``AnkleL``, ``ToeR``, ...) -> world position, metres, internal axes.
    """
    return animated_positions(*read_asset(path))


def read_asset(path: Path) -> tuple[Any, bytes]:
    """The document (JSON read by :mod:`gaitexport.io.gltf`, checked, with attributes) and the binary
    buffer of an asset written by :func:`write_gltf`."""
    from ..io.gltf import load_document

    path = Path(path)
    gltf = with_members(load_document(path))
    if path.suffix.lower() == ".glb":
        return gltf, _glb_binary(path)
    return gltf, base64.b64decode(gltf.buffers[0].uri.split(",", 1)[1])


def animated_positions(gltf: Any, blob: bytes) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """:func:`joint_positions` of a glTF document (pygltflib's, or JSON read with attributes) and its
    binary buffer, as :func:`build_gltf` makes them or a file holds them."""
    times, world = _animated_transforms(gltf, blob)
    return times, {gltf.nodes[node].name: origin @ TO_GLTF for node, (origin, _) in world.items()}


def _animated_transforms(gltf: Any, blob: bytes) -> tuple[np.ndarray, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """The key times (n,) and, per joint node, its world origin (n, 3) and orientation (n, 3, 3), glTF
    axes, evaluated from the nodes and the LINEAR samplers of the first animation."""
    animation = gltf.animations[0]
    joints = gltf.skins[0].joints
    times = None
    tracks: dict[tuple[int, str], np.ndarray] = {}
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        if sampler.interpolation != "LINEAR" or channel.target.node not in joints:
            continue
        times = decoded_accessor(gltf, blob, sampler.input)[:, 0]
        tracks[(channel.target.node, channel.target.path)] = decoded_accessor(gltf, blob, sampler.output)
    parent = {child: node for node in joints for child in (gltf.nodes[node].children or [])}
    n = len(times)
    world: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for node in joints:  # parents come before children
        entry = gltf.nodes[node]
        translation = tracks.get((node, "translation"), np.tile(entry.translation or [0.0, 0.0, 0.0], (n, 1)))
        quaternion = tracks.get((node, "rotation"), np.tile(entry.rotation or [0.0, 0.0, 0.0, 1.0], (n, 1)))
        rotation = quaternion_to_matrix(quaternion)
        if node in parent and parent[node] in world:
            origin, orientation = world[parent[node]]
            world[node] = (origin + np.einsum("nij,nj->ni", orientation, translation), orientation @ rotation)
        else:
            world[node] = (translation, rotation)
    return times, world


_FOOT_JOINTS = ("Ankle", "Heel", "Ball", "Toe")
"""The rig's joints whose meshes are the feet's (each side's, ``AnkleL``...)."""


def lowest_foot_vertex(gltf: Any, blob: bytes) -> float | None:
    """The lowest height, metres, of any vertex of the feet's meshes over the animation: the skinned
    mesh's vertices bound to the feet's joints (:data:`_FOOT_JOINTS`), placed at every key by their
    joint's world transform and inverse bind matrix (rigid binding); None when the skin binds none."""
    times, world = _animated_transforms(gltf, blob)
    skin = gltf.skins[0]
    inverse = decoded_accessor(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    lowest = None
    for mesh in gltf.meshes:
        for primitive in mesh.primitives:
            if primitive.attributes.JOINTS_0 is None:
                continue
            vertices = decoded_accessor(gltf, blob, primitive.attributes.POSITION)
            bound = decoded_accessor(gltf, blob, primitive.attributes.JOINTS_0, np.uint16)[:, 0].astype(int)
            for slot, node in enumerate(skin.joints):
                if not gltf.nodes[node].name.startswith(_FOOT_JOINTS) or not (bound == slot).any():
                    continue
                local = vertices[bound == slot] @ inverse[slot][:3, :3].T + inverse[slot][:3, 3]
                origin, orientation = world[node]
                heights = origin[:, 1, None] + np.einsum("nj,vj->nv", orientation[:, 1, :], local)  # glTF +Y up
                lowest = float(heights.min()) if lowest is None else min(lowest, float(heights.min()))
    return lowest
