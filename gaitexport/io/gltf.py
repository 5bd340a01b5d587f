"""Mesh nodes of a glTF 2.0 scene (.glb/.gltf): world vertices and triangles, read defensively.

The file is untrusted. Nothing is opened but the file itself and the buffers it names, and a
buffer only when its URI is relative and resolves, symbolic links followed, to a regular file
inside the scene's own folder; every file is checked to be a regular file before it is opened
(non-blocking, so that a FIFO cannot hang the reader) and read no further than it needs. The
JSON is parsed here, not by pygltflib (whose loader opens the URIs it is given), with a bounded
nesting depth; every index, count, offset and stride is checked against what it points into
before any array is allocated. Every problem is a one-line :class:`~gaitexport.errors.SkeletonError`
naming the file and the field as a JSON pointer (``/accessors/3/count``).
"""

from __future__ import annotations

import binascii
import json
import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import SkeletonError
from ..model.rotations import unit_quaternion_matrix
from .files import MAX_FILE_BYTES, read_regular_bytes
from .numbers import finite_array

__all__ = ["scene_meshes", "load_document", "read_skins", "node_world", "SkinnedPrimitive", "skinned_primitives"]

MAX_JSON_DEPTH = 64
"""Deepest JSON nesting accepted (a glTF document needs about 6 levels)."""

_FLOAT, _INDEX_TYPES = 5126, {5121: np.uint8, 5123: np.uint16, 5125: np.uint32}
_JOINT_TYPES = {5121: np.uint8, 5123: np.uint16}
_WEIGHT_TYPES = {_FLOAT: np.float32, 5121: np.uint8, 5123: np.uint16}
_GLB_MAGIC, _GLB_JSON, _GLB_BIN = b"glTF", 0x4E4F534A, 0x004E4942
_REMEDY = "export the scene again as glTF 2.0 (.glb), or give the bones as .obj/.stl/.ply files"
_ESCAPE = re.compile(rb"\\.", re.DOTALL)
"""A backslash escape: removed before the quotes are counted (an escaped quote does not end a string)."""


def _fail(source: Path, pointer: str, problem: str) -> SkeletonError:
    return SkeletonError(source, pointer or "/", problem, _REMEDY)


def _unreadable(source: Path, field: str, problem: str) -> SkeletonError:
    """A file that is not glTF at all (its container or its JSON)."""
    return _fail(source, field, f"not a readable mesh: {problem}")


_NOT_MARKS = bytes(sorted(set(range(256)) - set(b'"[]{}')))
"""Every byte but a quote and the brackets: deleted from a block before its marks are counted."""
_BLOCK = 1 << 24
"""Bytes of a JSON text scanned at once for its depth (16 MiB): the scan's memory whatever the file's size."""


def _json_depth(text: bytes) -> int:
    """The deepest nesting of arrays and objects in a JSON text, brackets inside strings not counted.

    Scanned in blocks of :data:`_BLOCK` bytes (never cut just after a backslash, so that each escape is
    whole in its block), the quotes' parity and the depth carried from block to block.
    """
    deepest, depth, quotes, start = 0, 0, 0, 0
    while start < len(text):
        stop = min(len(text), start + _BLOCK)
        while stop < len(text) and text[stop - 1] == 0x5C:  # a backslash: its escaped byte in this block
            stop += 1
        marks = np.frombuffer(_ESCAPE.sub(b"", text[start:stop]).translate(None, _NOT_MARKS), dtype=np.uint8)
        outside = (quotes + np.cumsum(marks == ord('"'))) % 2 == 0
        levels = depth + np.cumsum((((marks == ord("[")) | (marks == ord("{"))) & outside).astype(np.int64)
                                   - (((marks == ord("]")) | (marks == ord("}"))) & outside))
        if levels.size:
            deepest, depth = max(deepest, int(levels.max())), int(levels[-1])
        quotes += int(np.count_nonzero(marks == ord('"')))
        start = stop
    return deepest


def _parse_json(source: Path, text: bytes, field: str) -> dict:
    """The glTF JSON document, its nesting depth bounded before it is parsed."""
    deepest = _json_depth(text)
    if deepest > MAX_JSON_DEPTH:
        raise _unreadable(source, field, f"the JSON is nested {deepest} deep, more than the {MAX_JSON_DEPTH} allowed")

    def refuse_constant(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    try:
        document = json.loads(text.decode("utf-8"), parse_constant=refuse_constant)
    except UnicodeDecodeError as exc:
        raise _unreadable(source, field, f"the JSON is not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise _unreadable(source, field, f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except (ValueError, RecursionError) as exc:  # NaN/Infinity constants, integers of thousands of digits
        raise _unreadable(source, field, f"not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(document, dict):
        raise _unreadable(source, field, "the JSON document is not an object")
    return document


def _glb_chunks(source: Path, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the BIN chunk (or None) of a binary glTF file."""
    if len(data) < 20:
        raise _unreadable(source, "GLB header", f"the file is {len(data)} bytes, shorter than a GLB header")
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise _unreadable(source, "GLB header version", f"version {version}, not glTF 2")
    if length != len(data):
        raise _unreadable(source, "GLB header length", f"declares {length} bytes, the file holds {len(data)}")
    chunks, offset = [], 12
    while offset < len(data):
        if offset + 8 > len(data):
            raise _unreadable(source, f"GLB chunk {len(chunks)}", "truncated chunk header")
        size, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + size > len(data):
            raise _unreadable(source, f"GLB chunk {len(chunks)} length",
                        f"declares {size} bytes, past the end of the file ({len(data) - offset - 8} left)")
        chunks.append((kind, data[offset + 8:offset + 8 + size]))
        offset += 8 + size
    if not chunks or chunks[0][0] != _GLB_JSON:
        raise _unreadable(source, "GLB chunk 0", "the first chunk is not the JSON chunk")
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _GLB_BIN else None
    return chunks[0][1], binary


def _member(source: Path, parent: dict, key: str, pointer: str, kind: type | tuple, default=None):
    """``parent[key]`` if it has the JSON type ``kind``; ``default`` when absent."""
    value = parent.get(key, default)
    if value is default:
        return value
    if not isinstance(value, kind) or (isinstance(value, bool) and kind in (int, (int, float))):
        raise _fail(source, f"{pointer}/{key}", f"is {type(value).__name__} {str(value)[:40]!r}, not "
                    f"{getattr(kind, '__name__', 'a number')}")
    return value


def _count(source: Path, parent: dict, key: str, pointer: str, low: int, default: int | None = None) -> int:
    """An integer member, at least ``low``; required unless ``default`` is given."""
    value = _member(source, parent, key, pointer, int)
    if value is None:
        if default is None:
            raise _fail(source, f"{pointer}/{key}", "is missing")
        return default
    if value < low:
        raise _fail(source, f"{pointer}/{key}", f"is {value}, less than {low}")
    return value


def _index(source: Path, parent: dict, key: str, pointer: str, array: list, array_name: str) -> int | None:
    """An index into the top-level ``array`` (None when absent)."""
    value = _member(source, parent, key, pointer, int)
    if value is not None and not 0 <= value < len(array):
        raise _fail(source, f"{pointer}/{key}", f"index {value} out of range (the file has {len(array)} {array_name})")
    return value


def _objects(source: Path, document: dict, name: str) -> list[dict]:
    """A top-level array of objects (empty when absent)."""
    items = _member(source, document, name, "", list, [])
    for position, item in enumerate(items):
        if not isinstance(item, dict):
            raise _fail(source, f"/{name}/{position}", f"is {type(item).__name__}, not an object")
    return items


def _number_list(source: Path, node: dict, key: str, pointer: str, length: int) -> list[float] | None:
    """A list of ``length`` finite numbers (None when absent)."""
    values = _member(source, node, key, pointer, list)
    if values is None:
        return None
    if len(values) != length or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise _fail(source, f"{pointer}/{key}", f"is not a list of {length} numbers")
    return finite_array(values, source, f"{pointer}/{key}", SkeletonError, _REMEDY).tolist()


def relative_file(source: Path, uri: str, pointer: str) -> Path:
    """The file a URI names, refused unless it is relative and stays inside the scene's folder."""
    name = unquote(uri)
    if (re.match(r"^[A-Za-z][A-Za-z0-9+.\-]*:", name) or name.startswith(("/", "\\")) or "\x00" in name
            or not name.strip()):
        raise _fail(source, pointer, f"URI {uri[:60]!r} is not a relative file name (absolute paths and "
                    "schemes are refused)")
    folder = Path(os.path.abspath(source)).parent.resolve()
    target = (folder / name).resolve()
    if not target.is_relative_to(folder):
        raise _fail(source, pointer, f"URI {uri[:60]!r} points outside the scene's folder")
    return target


_BASE64_BLOCK = 1 << 22
"""Characters of a data: URI decoded at once (4 Mi, a multiple of 4)."""


def _data_uri(source: Path, uri: str, pointer: str, length: int, file_size: int) -> bytes:
    """The first ``length`` bytes a base64 data: URI holds, all of it checked.

    Decoded in blocks of :data:`_BASE64_BLOCK` characters into ``length`` bytes: the URI is never
    copied whole (its payload, then its bytes, then the decoded bytes and their first ``length`` made
    four copies of 300 MB of a 400 MB file), the memory is what is decoded.
    """
    comma = uri.find(",")
    if comma < 0 or not uri[:comma].endswith(";base64"):
        raise _fail(source, pointer, "a data: URI that is not base64")
    if length > file_size or (len(uri) - comma - 1) * 3 // 4 < length:
        raise _fail(source, pointer, f"the data: URI holds fewer than the {length} bytes its byteLength declares")
    decoded, filled = bytearray(length), 0
    try:
        for start in range(comma + 1, len(uri), _BASE64_BLOCK):
            block = binascii.a2b_base64(uri[start : start + _BASE64_BLOCK], strict_mode=True)
            kept = block[: length - filled]
            decoded[filled : filled + len(kept)] = kept
            filled += len(kept)
    except (binascii.Error, ValueError):
        raise _fail(source, pointer, "the data: URI is not valid base64") from None
    return bytes(decoded[:filled]) if filled < length else bytes(decoded)


def _buffers(source: Path, document: dict, binary: bytes | None, file_size: int) -> list[bytes]:
    """The bytes of every buffer, each exactly its byteLength long."""
    data = []
    for position, buffer in enumerate(_objects(source, document, "buffers")):
        pointer = f"/buffers/{position}"
        length = _count(source, buffer, "byteLength", pointer, 1)
        uri = _member(source, buffer, "uri", pointer, str)
        if uri is None:
            if binary is None or position != 0:
                raise _fail(source, f"{pointer}/uri", "is missing (only the first buffer of a .glb may omit it)")
            content = binary
        elif uri.startswith("data:"):
            content = _data_uri(source, uri, f"{pointer}/uri", length, file_size)
        else:
            if length > MAX_FILE_BYTES:
                raise _fail(source, f"{pointer}/byteLength", f"declares {length} bytes, more than the {MAX_FILE_BYTES} read")
            content = read_regular_bytes(relative_file(source, uri, f"{pointer}/uri"), "a glTF buffer",
                                         SkeletonError, length, source, f"{pointer}/uri", longer_ok=True)
        if len(content) < length:
            raise _fail(source, f"{pointer}/byteLength", f"declares {length} bytes, the data holds {len(content)}")
        data.append(content[:length])
    return data


def _check_images(source: Path, document: dict) -> None:
    """Image URIs obey the buffer rules (they are never opened: only the meshes are read)."""
    for position, image in enumerate(_objects(source, document, "images")):
        uri = _member(source, image, "uri", f"/images/{position}", str)
        if uri is not None and not uri.startswith("data:"):
            relative_file(source, uri, f"/images/{position}/uri")


class _Scene:
    """A checked glTF document and its buffers."""

    def __init__(self, source: Path, document: dict, buffers: list[bytes]) -> None:
        self.source = source
        self.buffers = buffers
        self.views = _objects(source, document, "bufferViews")
        self.accessors = _objects(source, document, "accessors")
        self.meshes = _objects(source, document, "meshes")
        self.nodes = _objects(source, document, "nodes")
        self.scenes = _objects(source, document, "scenes")
        self.document = document

    def view_bytes(self, index: int) -> bytes:
        pointer = f"/bufferViews/{index}"
        view = self.views[index]
        buffer = _index(self.source, view, "buffer", pointer, self.buffers, "buffers")
        if buffer is None:
            raise _fail(self.source, f"{pointer}/buffer", "is missing")
        offset = _count(self.source, view, "byteOffset", pointer, 0, 0)
        length = _count(self.source, view, "byteLength", pointer, 1)
        if offset + length > len(self.buffers[buffer]):
            raise _fail(self.source, f"{pointer}/byteLength", f"bytes {offset}-{offset + length} run past the "
                        f"{len(self.buffers[buffer])} bytes of buffer {buffer}")
        return self.buffers[buffer][offset:offset + length]

    def accessor(self, index: int, allowed: dict, kind: str, pointer_to: str) -> np.ndarray:
        """Accessor ``index`` as a (count, width) array, checked against its buffer view.

        ``allowed`` maps the componentTypes accepted to numpy types; ``kind`` is the glTF type.
        """
        pointer = f"/accessors/{index}"
        accessor = self.accessors[index]
        component = _member(self.source, accessor, "componentType", pointer, int)
        if component not in allowed:
            raise _fail(self.source, f"{pointer}/componentType", f"is {component}, not one of {sorted(allowed)} "
                        f"({pointer_to} needs them)")
        if accessor.get("type") != kind:
            raise _fail(self.source, f"{pointer}/type", f"is {str(accessor.get('type'))[:20]!r}, not {kind!r} "
                        f"({pointer_to} needs it)")
        if "sparse" in accessor:
            raise _fail(self.source, f"{pointer}/sparse", "sparse accessors are not read")
        view_index = _index(self.source, accessor, "bufferView", pointer, self.views, "bufferViews")
        if view_index is None:
            raise _fail(self.source, f"{pointer}/bufferView", "is missing (zero-filled accessors are not read)")
        count = _count(self.source, accessor, "count", pointer, 1)
        offset = _count(self.source, accessor, "byteOffset", pointer, 0, 0)
        dtype = np.dtype(allowed[component]).newbyteorder("<")
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
        element = dtype.itemsize * width
        view = self.view_bytes(view_index)
        stride = _count(self.source, self.views[view_index], "byteStride", f"/bufferViews/{view_index}", 4, element)
        if stride < element:
            raise _fail(self.source, f"/bufferViews/{view_index}/byteStride",
                        f"is {stride}, less than the {element} bytes of an element")
        end = offset + stride * (count - 1) + element
        if end > len(view):
            raise _fail(self.source, f"{pointer}/count", f"{count} elements from byte {offset} need {end} bytes, "
                        f"bufferView {view_index} holds {len(view)}")
        raw = np.frombuffer(view, dtype=np.uint8, count=end - offset, offset=offset)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, element), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)


def _node_matrix(scene: _Scene, index: int) -> np.ndarray:
    """The local transform (4, 4) of node ``index``."""
    node, pointer = scene.nodes[index], f"/nodes/{index}"
    matrix_values = _number_list(scene.source, node, "matrix", pointer, 16)
    if matrix_values:
        return np.array(matrix_values, float).reshape(4, 4).T  # column-major
    matrix = np.eye(4)
    rotation = _number_list(scene.source, node, "rotation", pointer, 4)
    scale = _number_list(scene.source, node, "scale", pointer, 3)
    translation = _number_list(scene.source, node, "translation", pointer, 3)
    if rotation:
        matrix[:3, :3] = unit_quaternion_matrix(rotation)
    if scale:
        matrix[:3, :3] = matrix[:3, :3] * np.array(scale, float)
    if translation:
        matrix[:3, 3] = translation
    return matrix


def _children(scene: _Scene) -> list[list[int]]:
    """Each node's children, checked to form a forest: in range, one parent each, no cycle."""
    children, parent = [], {}
    for index, node in enumerate(scene.nodes):
        pointer = f"/nodes/{index}/children"
        kids = _member(scene.source, node, "children", f"/nodes/{index}", list, [])
        for position, child in enumerate(kids):
            if not isinstance(child, int) or isinstance(child, bool) or not 0 <= child < len(scene.nodes):
                raise _fail(scene.source, f"{pointer}/{position}",
                            f"{str(child)[:20]!r} is not a node index (the file has {len(scene.nodes)} nodes)")
            if child == index:
                raise _fail(scene.source, f"{pointer}/{position}", f"node {index} is its own child")
            if child in parent:
                raise _fail(scene.source, f"{pointer}/{position}",
                            f"node {child} has two parents (nodes {parent[child]} and {index})")
            parent[child] = index
        children.append(kids)
    reached = [i for i in range(len(scene.nodes)) if i not in parent]
    for index in reached:  # grows while it is walked: every node below a root
        reached.extend(children[index])
    if len(reached) < len(scene.nodes):
        looped = min(set(range(len(scene.nodes))) - set(reached))
        raise _fail(scene.source, f"/nodes/{looped}/children", f"node {looped} is part of a cycle of nodes")
    return children


def _roots(scene: _Scene, children: list[list[int]]) -> list[int]:
    """The root nodes of the default scene (every parentless node when there is no scene)."""
    has_parent = {child for kids in children for child in kids}
    if not scene.scenes:
        return [i for i in range(len(scene.nodes)) if i not in has_parent]
    chosen = _index(scene.source, scene.document, "scene", "", scene.scenes, "scenes") or 0
    pointer = f"/scenes/{chosen}/nodes"
    roots = _member(scene.source, scene.scenes[chosen], "nodes", f"/scenes/{chosen}", list, [])
    for position, root in enumerate(roots):
        if not isinstance(root, int) or isinstance(root, bool) or not 0 <= root < len(scene.nodes):
            raise _fail(scene.source, f"{pointer}/{position}",
                        f"{str(root)[:20]!r} is not a node index (the file has {len(scene.nodes)} nodes)")
        if root in has_parent or root in roots[:position]:
            raise _fail(scene.source, f"{pointer}/{position}", f"node {root} is listed twice or is not a root node")
    return roots


def _primitive(scene: _Scene, mesh_index: int, position: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Points (n, 3) and triangles (m, 3) of a triangle primitive (None for other primitives)."""
    pointer = f"/meshes/{mesh_index}/primitives/{position}"
    primitive = scene.meshes[mesh_index]["primitives"][position]
    if not isinstance(primitive, dict):
        raise _fail(scene.source, pointer, "is not an object")
    attributes = _member(scene.source, primitive, "attributes", pointer, dict, {})
    position_index = _index(scene.source, attributes, "POSITION", f"{pointer}/attributes", scene.accessors,
                            "accessors")
    if primitive.get("mode") not in (None, 4) or position_index is None:
        return None
    points = scene.accessor(position_index, {_FLOAT: np.float32}, "VEC3", f"{pointer}/attributes/POSITION")
    indices = _index(scene.source, primitive, "indices", pointer, scene.accessors, "accessors")
    if indices is None:
        triangles, counted = np.arange(len(points)), f"{pointer}/attributes/POSITION"
    else:
        triangles, counted = scene.accessor(indices, _INDEX_TYPES, "SCALAR", f"{pointer}/indices")[:, 0], \
            f"/accessors/{indices}/count"
        if triangles.max() >= len(points):
            raise _fail(scene.source, f"/accessors/{indices}", f"face index {int(triangles.max())} past the "
                        f"{len(points)} vertices of /accessors/{position_index}")
    if len(triangles) % 3:
        raise _fail(scene.source, counted, f"{len(triangles)} vertex indices do not make whole triangles")
    return points.astype(float), triangles.reshape(-1, 3).astype(np.int64)


def _mesh(scene: _Scene, mesh_index: int, world: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """World vertices (n, 3) and triangles (m, 3) of all the triangle primitives of a mesh."""
    primitives = _member(scene.source, scene.meshes[mesh_index], "primitives", f"/meshes/{mesh_index}", list, [])
    vertices, faces = [], []
    for position in range(len(primitives)):
        read = _primitive(scene, mesh_index, position)
        if read is None:
            continue
        points, triangles = read
        faces.append(triangles + sum(len(v) for v in vertices))
        vertices.append(points @ world[:3, :3].T + world[:3, 3])
    return (np.vstack(vertices), np.vstack(faces)) if vertices else None


def _load_document(path: Path) -> tuple[dict, bytes | None, int]:
    """The JSON document, the GLB binary chunk (or None) and the file's size."""
    data = read_regular_bytes(path, "a glTF scene (.glb/.gltf)", SkeletonError, MAX_FILE_BYTES)
    if not data:
        raise _fail(path, "-", "the file is empty")
    if data[:4] == _GLB_MAGIC:
        text, binary = _glb_chunks(path, data)
        return _parse_json(path, text, "GLB chunk 0"), binary, len(data)
    return _parse_json(path, data, "-"), None, len(data)


def scene_meshes(path: str | Path) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """The mesh nodes of a glTF scene, sorted by node name.

    Parameters
    ----------
    path : str or Path
        A .glb or .gltf file (glTF 2.0; the format is told by the GLB magic number).

    Returns
    -------
    list of (node name, mesh name, vertices, triangles)
        ``vertices`` (n, 3) float, metres, scene axes (the node's world transform applied);
        ``triangles`` (m, 3) int64 indices into ``vertices``.

    Raises
    ------
    SkeletonError
        Anything unreadable, out of range or outside the scene's folder, naming the JSON field.
    """
    path = Path(path)
    scene, children, roots = _checked_scene(path)
    meshes = []
    stack = [(index, np.eye(4)) for index in roots]
    with np.errstate(all="ignore"):
        while stack:
            index, parent = stack.pop()
            node = scene.nodes[index]
            world = parent @ _node_matrix(scene, index)
            stack.extend((child, world) for child in children[index])
            mesh_index = _index(path, node, "mesh", f"/nodes/{index}", scene.meshes, "meshes")
            if mesh_index is None:
                continue
            read = _mesh(scene, mesh_index, world)
            if read is not None:
                name = _member(path, node, "name", f"/nodes/{index}", str) or f"node{index}"
                mesh_name = _member(path, scene.meshes[mesh_index], "name", f"/meshes/{mesh_index}", str) or ""
                meshes.append((name, mesh_name, *read))
    return sorted(meshes, key=lambda m: m[0])


def _checked_scene(path: Path) -> tuple[_Scene, list[list[int]], list[int]]:
    """A glTF file's scene with its node graph checked (children, roots) and its buffers read."""
    document, binary, size = _load_document(path)
    _check_images(path, document)
    scene = _Scene(path, document, [])
    children = _children(scene)
    roots = _roots(scene, children)
    scene.buffers = _buffers(path, document, binary, size)
    return scene, children, roots


def load_document(path: str | Path) -> dict:
    """The JSON document of a glTF file (.gltf, or the JSON chunk of a .glb), its container and
    nesting checked; no buffer or image is read.

    Raises
    ------
    SkeletonError
        Not a regular file, too big, not glTF, or JSON that is not valid or nested too deep.
    """
    return _load_document(Path(path))[0]


def _matrices(scene: _Scene, index: int, pointer_to: str) -> np.ndarray:
    """Float MAT4 accessor ``index`` as (count, 4, 4) matrices (column-vector convention), finite.

    A MAT4 of floats is 16 tightly packed floats per element (glTF forbids a byteStride outside
    vertex attributes), so it is read as a SCALAR float accessor of 16 x count values.
    """
    pointer = f"/accessors/{index}"
    accessor = scene.accessors[index]
    if accessor.get("type") != "MAT4":
        raise _fail(scene.source, f"{pointer}/type", f"is {str(accessor.get('type'))[:20]!r}, not 'MAT4' "
                    f"({pointer_to} needs it)")
    count = _count(scene.source, accessor, "count", pointer, 1)
    view_index = _index(scene.source, accessor, "bufferView", pointer, scene.views, "bufferViews")
    if view_index is not None and "byteStride" in scene.views[view_index]:
        raise _fail(scene.source, f"/bufferViews/{view_index}/byteStride", f"is set on the matrices of {pointer_to}")
    flat = dict(accessor, type="SCALAR", count=16 * count)
    scene.accessors[index] = flat
    try:
        values = scene.accessor(index, {_FLOAT: np.float32}, "SCALAR", pointer_to)
    finally:
        scene.accessors[index] = accessor
    matrices = values.astype(float).reshape(count, 4, 4).transpose(0, 2, 1)  # column-major
    if not np.isfinite(matrices).all():
        raise _fail(scene.source, pointer, f"holds a non-finite number ({pointer_to})")
    return matrices


def _skin_joints(scene: _Scene, position: int) -> list[int]:
    """The joint node indices of skin ``position``: in range and distinct."""
    pointer = f"/skins/{position}"
    joints = _member(scene.source, scene.document["skins"][position], "joints", pointer, list, [])
    if not joints:
        raise _fail(scene.source, f"{pointer}/joints", "is missing or empty")
    for k, joint in enumerate(joints):
        if not isinstance(joint, int) or isinstance(joint, bool) or not 0 <= joint < len(scene.nodes):
            raise _fail(scene.source, f"{pointer}/joints/{k}",
                        f"{str(joint)[:20]!r} is not a node index (the file has {len(scene.nodes)} nodes)")
    if len(set(joints)) < len(joints):
        raise _fail(scene.source, f"{pointer}/joints", "names a node twice")
    return joints


def node_world(local: np.ndarray, parents: list[int], node: int) -> np.ndarray:
    """(4, 4) a node's transform in the scene's space: its local transform composed with its ancestors'
    (``local`` and ``parents`` as :func:`read_skins` gives them)."""
    matrix = local[node]
    while parents[node] >= 0:
        node = parents[node]
        matrix = local[node] @ matrix
    return matrix


def read_skins(path: str | Path) -> dict:
    """The skins of a glTF scene, with what a writer needs to re-emit the scene, read defensively
    (the rules of :func:`scene_meshes`).

    Returns
    -------
    dict
        ``document``: the JSON document; ``buffers``: list of bytes (each its byteLength);
        ``local``: (n_nodes, 4, 4) float, each node's local transform; ``parents``: list of int
        (-1 for a root); ``roots``: the default scene's root nodes; ``skins``: list of
        ``(joint node indices, inverse bind matrices (n_joints, 4, 4) float or None)``.

    Raises
    ------
    SkeletonError
        Anything unreadable or out of range, naming the JSON field.
    """
    path = Path(path)
    scene, children, roots = _checked_scene(path)
    with np.errstate(all="ignore"):
        local = np.array([_node_matrix(scene, index) for index in range(len(scene.nodes))]).reshape(-1, 4, 4)
    parents = [-1] * len(scene.nodes)
    for index, kids in enumerate(children):
        for child in kids:
            parents[child] = index
    skins = []
    for position, skin in enumerate(_objects(path, scene.document, "skins")):
        joints = _skin_joints(scene, position)
        ibm_index = _index(path, skin, "inverseBindMatrices", f"/skins/{position}", scene.accessors, "accessors")
        ibm = None
        if ibm_index is not None:
            ibm = _matrices(scene, ibm_index, f"/skins/{position}/inverseBindMatrices")
            if len(ibm) < len(joints):
                raise _fail(path, f"/accessors/{ibm_index}/count", f"{len(ibm)} matrices for {len(joints)} joints")
            ibm = ibm[:len(joints)]
        skins.append((joints, ibm))
    return {"document": scene.document, "buffers": scene.buffers, "local": local, "parents": parents, "roots": roots,
            "skins": skins}


@dataclass(frozen=True)
class SkinnedPrimitive:
    """A triangle primitive of a mesh bound to a skin, as a writer needs it again.

    Attributes
    ----------
    node : int
        The mesh node's index.
    name : str
        The mesh node's name (``node<index>`` when it has none).
    mesh, primitive : int
        The mesh's index and the primitive's within it.
    material : int or None
    points : (n, 3) float array
        Vertex positions in the skin's bind space (the space of its inverse bind matrices), the
        scene's unit.
    triangles : (m, 3) int64 array
    normals : (n, 3) float array or None
    uv : (n, 2) float array or None
        TEXCOORD_0.
    joints : (n, k) int64 array
        Each vertex's influences: indices into the skin's joints (k = 4 or 8).
    weights : (n, k) float array
        Their weights, each row summing to 1 (a row of zeros stays zero: an unbound vertex).
    """

    node: int
    name: str
    mesh: int
    primitive: int
    material: int | None
    points: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None
    uv: np.ndarray | None
    joints: np.ndarray
    weights: np.ndarray


def _influences(scene: _Scene, attributes: dict, pointer: str, count: int, joint_count: int
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """(n, k) joint indices and weights of a primitive's JOINTS_0/WEIGHTS_0 (and _1), checked; None without them."""
    joints, weights = [], []
    for set_index in (0, 1):
        names = (f"JOINTS_{set_index}", f"WEIGHTS_{set_index}")
        found = [_index(scene.source, attributes, name, f"{pointer}/attributes", scene.accessors, "accessors") for name in names]
        if found[0] is None or found[1] is None:
            break
        joint_values = scene.accessor(found[0], _JOINT_TYPES, "VEC4", f"{pointer}/attributes/{names[0]}")
        weight_values = scene.accessor(found[1], _WEIGHT_TYPES, "VEC4", f"{pointer}/attributes/{names[1]}").astype(float)
        if len(joint_values) != count or len(weight_values) != count:
            raise _fail(scene.source, f"{pointer}/attributes/{names[0]}", f"holds {len(joint_values)} and "
                        f"{len(weight_values)} elements for {count} vertices")
        component = scene.accessors[found[1]].get("componentType")
        if component != _FLOAT:  # normalized unsigned integers
            weight_values /= float(np.iinfo(_WEIGHT_TYPES[component]).max)
        if joint_values.max(initial=0) >= joint_count:
            raise _fail(scene.source, f"/accessors/{found[0]}", f"joint index {int(joint_values.max())} past the "
                        f"{joint_count} joints of the skin")
        joints.append(joint_values.astype(np.int64))
        weights.append(weight_values)
    if not joints:
        return None
    joint_array, weight_array = np.hstack(joints), np.hstack(weights)
    if not np.isfinite(weight_array).all() or weight_array.min() < 0.0:
        raise _fail(scene.source, f"{pointer}/attributes/WEIGHTS_0", "holds a negative or non-finite weight")
    total = weight_array.sum(axis=1, keepdims=True)
    return joint_array, np.divide(weight_array, total, out=np.zeros_like(weight_array), where=total > 0)


def _optional(scene: _Scene, attributes: dict, name: str, kind: str, pointer: str, count: int) -> np.ndarray | None:
    """A float vertex attribute (NORMAL, TEXCOORD_0) of ``count`` elements, or None when absent or of another form."""
    index = _index(scene.source, attributes, name, f"{pointer}/attributes", scene.accessors, "accessors")
    if index is None or scene.accessors[index].get("componentType") != _FLOAT:
        return None
    values = scene.accessor(index, {_FLOAT: np.float32}, kind, f"{pointer}/attributes/{name}").astype(float)
    return values if len(values) == count and np.isfinite(values).all() else None


def skinned_primitives(path: str | Path, skin: int) -> list[SkinnedPrimitive]:
    """The triangle primitives of the meshes bound to skin ``skin`` (nodes with that ``skin``), with their
    influences (the rules of :func:`scene_meshes`): the primitives without JOINTS_0 and WEIGHTS_0 are left out.

    Raises
    ------
    SkeletonError
        Anything unreadable or out of range, naming the JSON field.
    """
    path = Path(path)
    scene, _, _ = _checked_scene(path)
    joint_count = len(_skin_joints(scene, skin))
    found = []
    for index, node in enumerate(scene.nodes):
        mesh_index = _index(path, node, "mesh", f"/nodes/{index}", scene.meshes, "meshes")
        if mesh_index is None or node.get("skin") != skin:
            continue
        name = _member(path, node, "name", f"/nodes/{index}", str) or f"node{index}"
        primitives = _member(path, scene.meshes[mesh_index], "primitives", f"/meshes/{mesh_index}", list, [])
        for position in range(len(primitives)):
            read = _primitive(scene, mesh_index, position)
            if read is None:
                continue
            pointer = f"/meshes/{mesh_index}/primitives/{position}"
            attributes = primitives[position]["attributes"]
            influences = _influences(scene, attributes, pointer, len(read[0]), joint_count)
            if influences is None:
                continue
            material = primitives[position].get("material")
            found.append(SkinnedPrimitive(
                index, name, mesh_index, position, material if isinstance(material, int) else None, *read,
                _optional(scene, attributes, "NORMAL", "VEC3", pointer, len(read[0])),
                _optional(scene, attributes, "TEXCOORD_0", "VEC2", pointer, len(read[0])), *influences))
    return found
