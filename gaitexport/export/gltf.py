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
  LINE_STRIP meshes, and two target nodes that travel the exact Hermite loops by CUBICSPLINE
  animation, the right one half a cycle after the left (keys at the characteristic points and
  the cycle's ends, tangents scaled by the key interval).

Animation: LINEAR samplers for every joint's rotation and the root's translation, at the
walk's frames. A .gltf embeds its buffer as a data URI, so that each asset is one file.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ExportError, InputError
from ..files import parse_json
from ..motion import Motion
from ..writing import atomic_write_bytes
from .rig import (
    JOINTS,
    ground_quad,
    joint_local_transforms,
    rest_local_transforms,
    rest_world_transforms,
    segment_shapes,
)

__all__ = ["write_gltf", "read_record", "joint_positions", "GLTF_SUFFIXES", "TO_GLTF"]

GLTF_SUFFIXES = (".gltf", ".glb")
TO_GLTF = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Internal (x forward, y left, z up) -> glTF (X, Y, Z) = (y, z, x)."""
_CURVE_SAMPLES = 200


class _Buffer:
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
    quaternions = Rotation.from_matrix(converted.reshape(-1, 3, 3)).as_quat()
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    return quaternions.reshape(*rotations.shape[:-2], 4).astype(np.float32)


def _positions(points: np.ndarray) -> np.ndarray:
    return (np.asarray(points) @ TO_GLTF.T).astype(np.float32)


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
        node = g.Node(name=joint.rsplit("/", 1)[-1], translation=_positions(rest[index, :3, 3]).tolist(),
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


def _bones(gltf, buffer: _Buffer, walk: Motion, joint_nodes: list[int]) -> int:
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
    inverse = np.linalg.inv(world).astype(np.float32)
    # Column-major MAT4: numpy's row-major bytes of the transpose.
    ibm = buffer.add(np.ascontiguousarray(inverse.transpose(0, 2, 1)), "MAT4")
    gltf.skins.append(g.Skin(name="Skeleton", joints=joint_nodes, skeleton=joint_nodes[0], inverseBindMatrices=ibm))
    gltf.nodes.append(g.Node(name="Bones", mesh=len(gltf.meshes) - 1, skin=len(gltf.skins) - 1))
    return len(gltf.nodes) - 1


def _ground(gltf, buffer: _Buffer, walk: Motion) -> int:
    import pygltflib as g

    corners = _positions(ground_quad(walk))
    indices = np.array([0, 1, 2, 0, 2, 3], np.uint16)  # counter-clockwise seen from above (TO_GLTF is a rotation)
    primitive = g.Primitive(attributes=g.Attributes(POSITION=buffer.add(corners, "VEC3", g.ARRAY_BUFFER, bounds=True)),
                            indices=buffer.add(indices, "SCALAR", g.ELEMENT_ARRAY_BUFFER), mode=g.TRIANGLES)
    gltf.meshes.append(g.Mesh(name="Ground", primitives=[primitive]))
    gltf.nodes.append(g.Node(name="Ground", mesh=len(gltf.meshes) - 1))
    return len(gltf.nodes) - 1


def _spline_keys(loop, duration: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """CUBICSPLINE keys of a target travelling a Hermite loop in ``duration``, at loop phase
    ``(t / duration + offset) mod 1``: keys at the characteristic points, and at the cycle's ends
    (where the loop is split exactly, by its value and derivative there). Returns the key times
    (k,) and the [in-tangent, value, out-tangent] triples (3 k, 3), glTF axes, dC/dt."""
    phases = np.unique(np.r_[np.mod(loop.phases - offset, 1.0), 0.0])
    times = np.r_[phases, 1.0] * duration
    loop_phases = np.mod(np.r_[phases, 1.0] + offset, 1.0)
    values = loop.evaluate(loop_phases)
    tangents = loop.derivative(loop_phases) / duration
    keys = np.stack([_positions(tangents), _positions(values), _positions(tangents)], axis=1)
    return times.astype(np.float32), keys.reshape(-1, 3)


def _poulaines(gltf, buffer: _Buffer, walk: Motion) -> tuple[int, list[tuple[int, np.ndarray, np.ndarray]]]:
    import pygltflib as g

    group = g.Node(name="Poulaines", children=[])
    gltf.nodes.append(group)
    group_index = len(gltf.nodes) - 1
    targets = []
    phase = np.linspace(0.0, 1.0, _CURVE_SAMPLES + 1)
    for side, loop in (("Left", walk.retargeted.loop_left), ("Right", walk.retargeted.loop_right)):
        points = _positions(loop.evaluate(phase))
        primitive = g.Primitive(attributes=g.Attributes(POSITION=buffer.add(points, "VEC3", g.ARRAY_BUFFER, bounds=True)),
                                mode=g.LINE_STRIP)
        gltf.meshes.append(g.Mesh(name=f"Poulaine{side}", primitives=[primitive]))
        gltf.nodes.append(g.Node(name=f"Poulaine{side}", mesh=len(gltf.meshes) - 1))
        group.children.append(len(gltf.nodes) - 1)
        gltf.nodes.append(g.Node(name=f"Ankle{side}Target", translation=_positions(loop.points[0]).tolist()))
        group.children.append(len(gltf.nodes) - 1)
        times, keys = _spline_keys(loop, walk.retargeted.duration, offset=0.0 if side == "Left" else 0.5)
        targets.append((len(gltf.nodes) - 1, times, keys))
    return group_index, targets


def _animation(gltf, buffer: _Buffer, walk: Motion, joint_nodes: list[int], group: int, targets) -> None:
    import pygltflib as g

    translations, rotations = joint_local_transforms(walk)
    time = buffer.add(walk.time.astype(np.float32), "SCALAR", bounds=True)
    samplers, channels = [], []

    def channel(node: int, path: str, input_accessor: int, output: np.ndarray, kind: str, interpolation: str) -> None:
        samplers.append(g.AnimationSampler(input=input_accessor, output=buffer.add(output, kind),
                                           interpolation=interpolation))
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1,
                                           target=g.AnimationChannelTarget(node=node, path=path)))

    channel(joint_nodes[0], "translation", time, _positions(translations[:, 0]), "VEC3", g.ANIM_LINEAR)
    channel(group, "translation", time, _positions(walk.root), "VEC3", g.ANIM_LINEAR)
    for index, node in enumerate(joint_nodes):
        channel(node, "rotation", time, _quaternions(rotations[:, index]), "VEC4", g.ANIM_LINEAR)
    for node, times, keys in targets:
        key_times = buffer.add(times, "SCALAR", bounds=True)
        channel(node, "translation", key_times, keys.astype(np.float32), "VEC3", g.ANIM_CUBICSPLINE)
    gltf.animations.append(g.Animation(name="Walk", samplers=samplers, channels=channels))


def build_gltf(walk: Motion, record: dict[str, Any]):
    """The walk as a pygltflib document (buffer not yet attached) and its binary data."""
    import pygltflib as g

    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator=f"gaitexport {record['gaitexport']}"))
    buffer = _Buffer(gltf)
    joint_nodes = _rig_nodes(gltf, walk, record)
    bones = _bones(gltf, buffer, walk, joint_nodes)
    ground = _ground(gltf, buffer, walk)
    group, targets = _poulaines(gltf, buffer, walk)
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
    """The record and joint angles ((n_frames, 11), radians) in the extras of a glTF asset's first node.

    The file is read by :mod:`gaitexport.gltf_read` (its container and JSON checked; no buffer read).

    Raises
    ------
    InputError
        Not readable as glTF, or without a record.
    """
    from ..gltf_read import load_document

    document = load_document(path)
    nodes = document.get("nodes")
    extras = nodes[0].get("extras") if isinstance(nodes, list) and nodes and isinstance(nodes[0], dict) else None
    if not isinstance(extras, dict) or not isinstance(extras.get("gaitexport:record"), str):
        raise InputError(path, "/nodes/0/extras", "no hypothesis record in the asset", "give an asset made by gaitexport")
    angles = extras.get("gaitexport:joint_angles")
    try:
        angles = np.asarray(angles, dtype=float)
    except (TypeError, ValueError):
        raise InputError(path, "/nodes/0/extras/gaitexport:joint_angles", "not a table of numbers",
                         "give an asset made by gaitexport, unedited") from None
    return parse_json(extras["gaitexport:record"], path, "a hypothesis record", InputError), angles


def _decoded(gltf, blob: bytes, index: int) -> np.ndarray:
    """An accessor of FLOAT components as an (count, width) float array."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[accessor.type]
    data = np.frombuffer(blob, np.float32, accessor.count * width, view.byteOffset + (accessor.byteOffset or 0))
    return data.reshape(accessor.count, width).astype(float)


def joint_positions(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The world positions of the joints an asset written by :func:`write_gltf` animates, evaluated
    from its nodes and its animation's samplers at their key times (the walk's frames).

    Returns
    -------
    times : (n,) float array, seconds
    positions : dict of str to (n, 3) float arrays
        Joint node name (``AnkleL``, ``ToeR``, ...) -> world position, metres, internal axes.
    """
    import pygltflib as g

    path = Path(path)
    gltf = g.GLTF2().load(str(path))
    if path.suffix.lower() == ".glb":
        blob = gltf.binary_blob()
    else:
        blob = base64.b64decode(gltf.buffers[0].uri.split(",", 1)[1])
    animation = gltf.animations[0]
    times = None
    tracks: dict[tuple[int, str], np.ndarray] = {}
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        if sampler.interpolation != g.ANIM_LINEAR:
            continue
        times = _decoded(gltf, blob, sampler.input)[:, 0]
        tracks[(channel.target.node, channel.target.path)] = _decoded(gltf, blob, sampler.output)
    joints = gltf.skins[0].joints
    parent = {child: node for node in joints for child in (gltf.nodes[node].children or [])}
    n = len(times)
    world: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for node in joints:  # parents come before children
        entry = gltf.nodes[node]
        translation = tracks.get((node, "translation"), np.tile(entry.translation or [0.0, 0.0, 0.0], (n, 1)))
        quaternion = tracks.get((node, "rotation"), np.tile(entry.rotation or [0.0, 0.0, 0.0, 1.0], (n, 1)))
        rotation = Rotation.from_quat(quaternion).as_matrix()
        if node in parent and parent[node] in world:
            origin, orientation = world[parent[node]]
            world[node] = (origin + np.einsum("nij,nj->ni", orientation, translation), orientation @ rotation)
        else:
            world[node] = (translation, rotation)
    return times, {gltf.nodes[node].name: world[node][0] @ TO_GLTF for node in joints}
