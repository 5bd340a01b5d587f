"""Mesh nodes of a glTF 2.0 scene (.glb/.gltf) with pygltflib: world vertices and triangles."""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np

__all__ = ["scene_meshes"]

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _node_matrix(node) -> np.ndarray:
    if node.matrix:
        return np.array(node.matrix, float).reshape(4, 4).T  # column-major
    matrix = np.eye(4)
    if node.rotation:
        x, y, z, w = node.rotation
        matrix[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    if node.scale:
        matrix[:3, :3] = matrix[:3, :3] * np.array(node.scale, float)
    if node.translation:
        matrix[:3, 3] = node.translation
    return matrix


def _buffers(gltf, path: Path) -> list[bytes]:
    data = []
    for buffer in gltf.buffers:
        if buffer.uri is None:
            data.append(gltf.binary_blob() or b"")
        elif buffer.uri.startswith("data:"):
            data.append(base64.b64decode(buffer.uri.split(",", 1)[1]))
        else:
            data.append((path.parent / buffer.uri).read_bytes())
    return data


def _accessor(gltf, buffers: list[bytes], index: int) -> np.ndarray:
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = np.dtype(_COMPONENTS[accessor.componentType])
    width = _WIDTHS[accessor.type]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    stride = view.byteStride or dtype.itemsize * width
    raw = np.frombuffer(buffers[view.buffer], dtype=np.uint8, count=stride * (accessor.count - 1) + dtype.itemsize * width,
                        offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(accessor.count, dtype.itemsize * width), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(accessor.count, width)


def scene_meshes(path: str | Path) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(node name, mesh name, world vertices (n, 3) float, triangles (m, 3) int) per mesh node."""
    import warnings

    import pygltflib

    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pygltflib warns on damaged files before failing on them
        gltf = pygltflib.GLTF2().load(str(path))
    if gltf is None:
        raise ValueError("not a glTF file")
    buffers = _buffers(gltf, path)
    scene = gltf.scenes[gltf.scene or 0] if gltf.scenes else None
    roots = scene.nodes if scene else list(range(len(gltf.nodes)))
    meshes = []
    stack = [(index, np.eye(4)) for index in roots]
    while stack:
        index, parent = stack.pop()
        node = gltf.nodes[index]
        world = parent @ _node_matrix(node)
        stack.extend((child, world) for child in (node.children or []))
        if node.mesh is None:
            continue
        mesh = gltf.meshes[node.mesh]
        vertices, faces = [], []
        for primitive in mesh.primitives:
            if primitive.mode not in (None, 4) or primitive.attributes.POSITION is None:
                continue
            points = _accessor(gltf, buffers, primitive.attributes.POSITION).astype(float)
            triangles = (_accessor(gltf, buffers, primitive.indices).reshape(-1, 3).astype(np.int64)
                         if primitive.indices is not None else np.arange(len(points)).reshape(-1, 3))
            faces.append(triangles + sum(len(v) for v in vertices))
            vertices.append(points @ world[:3, :3].T + world[:3, 3])
        if vertices:
            meshes.append((node.name or f"node{index}", mesh.name or "", np.vstack(vertices), np.vstack(faces)))
    return sorted(meshes, key=lambda m: m[0])
