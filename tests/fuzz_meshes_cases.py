"""Malformed and hostile bone-mesh files for tests/test_fuzz_meshes.py, made from real ones.

Every generator takes a ``numpy.random.Generator`` (seeded by the test) and returns bytes, so
the catalogue is the same on every run. ``run_measure`` runs ``gaitexport measure`` in-process
under a wall-clock alarm, so that a hang fails the case instead of the suite.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np

from gaitexport.io.gltf import scene_meshes

from fuzzing import Outcome, run_cli

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
HOSTILE_VALUES = [-1, 0, 1, 3, 2**31 - 1, 2**32, 10**30, 1e308, 1.5, -0.0, "0", "", None, True, [], {}, [0, 0, 0],
                  float("nan"), float("inf"), [[[[]]]]]
"""Values put in place of a glTF field (json.dumps writes nan and inf as the NaN/Infinity tokens)."""
HOSTILE_NUMBERS = [b"nan", b"inf", b"-inf", b"1e999", b"99999999999999999999", b"-5", b"0", b"x", b"\xff\xfe"]
HOSTILE_URIS = ["/etc/passwd", "file:///etc/passwd", "../outside.bin", "..%2Foutside.bin", "%2E%2E/outside.bin",
                "/dev/zero", "sub/../../outside.bin", "escape_link.bin", "fifo.bin", ".", "", "http://localhost/x.bin",
                "C:\\outside.bin", "lucy.bin\x00.txt", "data:application/octet-stream;base64,AAAA",
                "data:application/octet-stream;base64," + "A" * 64, "data:text/plain,not base64"]
"""Buffer URIs no reader may follow (the case folder holds a FIFO and a link escaping to ../outside.bin)."""


def run_measure(argv: list[str], seconds: float = 5.0) -> Outcome:
    """``gaitexport measure *argv`` in-process, stopped after ``seconds`` (:func:`fuzzing.run_cli`)."""
    return run_cli(["measure", *argv], seconds)


# --- the real files the cases start from --------------------------------------------------------------

def glb_parts(data: bytes) -> tuple[dict, bytes]:
    """The JSON document and the BIN chunk of a .glb file."""
    json_length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20:20 + json_length])
    bin_length = struct.unpack_from("<I", data, 20 + json_length)[0]
    return document, data[28 + json_length:28 + json_length + bin_length]


def make_glb(document: dict, binary: bytes) -> bytes:
    """A .glb file of a JSON document and a BIN chunk (each padded to 4 bytes)."""
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\x00" * (-len(binary) % 4)
    length = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, length) + struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(binary), 0x004E4942) + binary)


def lucy_gltf() -> tuple[dict, bytes]:
    """fixtures/lucy.glb as a .gltf document whose buffer is ``lucy.bin``, and that .bin's bytes."""
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    document["buffers"][0]["uri"] = "lucy.bin"
    return document, binary


def lucy_leg_meshes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Lucy's left femur and tibia: role -> (vertices (n, 3) metres, triangles (m, 3))."""
    meshes = {node: (vertices, faces) for node, _, vertices, faces in scene_meshes(FIXTURES / "lucy.glb")}
    return {role: meshes[role] for role in ("femur_l", "tibia_l")}


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return ("\n".join(lines) + "\n").encode()


def off_text(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"] + [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    return ("\n".join(lines + [f"3 {a} {b} {c}" for a, b, c in faces]) + "\n").encode()


def ply_bytes(vertices: np.ndarray, faces: np.ndarray, binary: bool) -> bytes:
    header = ("ply\nformat {} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n"
              "element face {}\nproperty list uchar int vertex_indices\nend_header\n").format(
        "binary_little_endian" if binary else "ascii", len(vertices), len(faces)).encode()
    if not binary:
        rows = [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices] + [f"3 {a} {b} {c}" for a, b, c in faces]
        return header + ("\n".join(rows) + "\n").encode()
    face_rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    face_rows["n"], face_rows["i"] = 3, faces
    return header + vertices.astype("<f4").tobytes() + face_rows.tobytes()


# --- mutations ---------------------------------------------------------------------------------------

def flip_bits(rng: np.random.Generator, data: bytes, region: int | None = None) -> bytes:
    """1 to 16 random bits flipped (within the first ``region`` bytes when given)."""
    array = bytearray(data)
    for position in rng.integers(0, min(region or len(data), len(data)), size=int(rng.integers(1, 17))):
        array[position] ^= 1 << int(rng.integers(0, 8))
    return bytes(array)


def truncate(rng: np.random.Generator, data: bytes) -> bytes:
    return data[:int(rng.integers(0, len(data)))]


def huge_word(rng: np.random.Generator, data: bytes, region: int) -> bytes:
    """A little-endian 32-bit word set to 0xFFFFFFFF or 2**31 somewhere in the first ``region`` bytes."""
    position = int(rng.integers(0, max(1, min(region, len(data) - 4))))
    value = [0xFFFFFFFF, 0x80000000, 0x7FFFFFFF][int(rng.integers(0, 3))]
    return data[:position] + struct.pack("<I", value) + data[position + 4:]


def replace_number(rng: np.random.Generator, text: bytes, numbers: int = 1) -> bytes:
    """A few numeric tokens of a text file replaced by NaN, inf, huge, negative or non-numeric ones."""
    spans = [m.span() for m in re.finditer(rb"-?\d+(?:\.\d+)?(?:e-?\d+)?", text)]
    for _ in range(numbers):
        start, end = spans[int(rng.integers(0, len(spans)))]
        token = HOSTILE_NUMBERS[int(rng.integers(0, len(HOSTILE_NUMBERS)))]
        text = text[:start] + token.ljust(end - start) + text[end:] if len(token) <= end - start else \
            text[:start] + token + text[end:]
        spans = [m.span() for m in re.finditer(rb"-?\d+(?:\.\d+)?(?:e-?\d+)?", text)]
    return text


def _paths(value, prefix=()):
    """Every member's path in a JSON tree (keys and indices)."""
    yield prefix
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    for key, child in items:
        yield from _paths(child, (*prefix, key))


def mutate_json(rng: np.random.Generator, document: dict) -> dict:
    """A copy of a glTF document with one member replaced by a hostile value, removed, or the node
    graph broken (a node its own child, a cycle, a node with two parents)."""
    document = json.loads(json.dumps(document))
    choice = rng.integers(0, 10)
    if choice == 0:
        nodes = document["nodes"]
        a, b = (int(i) for i in rng.integers(0, len(nodes), size=2))
        nodes[a].setdefault("children", []).append(b)
        if rng.integers(0, 2):
            nodes[b].setdefault("children", []).append(a)
        return document
    paths = [p for p in _paths(document) if p]
    path = paths[int(rng.integers(0, len(paths)))]
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    if choice == 1 and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = HOSTILE_VALUES[int(rng.integers(0, len(HOSTILE_VALUES)))]
    return document
