"""Bone-mesh readers against malformed and hostile files: seeded fuzzing and the bugs it found.

Every case runs ``gaitexport measure`` in-process and must end in success (exit 0) or in one
line on stderr (exit 2), within 5 s, with no traceback and no warning; no case may read a file
outside the scene's folder (``../outside.bin`` is a valid copy of the scene's buffer, so that
following it would succeed and fail the test).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from fuzz_meshes_cases import (
    FIXTURES,
    HOSTILE_URIS,
    flip_bits,
    glb_parts,
    huge_word,
    lucy_gltf,
    lucy_leg_meshes,
    make_glb,
    mutate_json,
    obj_text,
    off_text,
    ply_bytes,
    replace_number,
    run_measure,
    truncate,
)

SECONDS_PER_CASE = 5.0
MESH_AXES = ["--up", "y", "--forward", "z"]
"""Lucy's leg meshes are written in the scene's axes (+Y up, +Z forward)."""


def check(outcome, label: str) -> None:
    """Success, or one error line; never a traceback, a hang or a warning."""
    assert not outcome.crash, f"{label}: crashed\n{outcome.crash}"
    assert outcome.seconds < SECONDS_PER_CASE, f"{label}: took {outcome.seconds:.1f} s"
    assert outcome.code in (0, 2), f"{label}: exit {outcome.code}"
    assert "Traceback" not in outcome.err, f"{label}: {outcome.err}"
    assert not outcome.warnings, f"{label}: warned {outcome.warnings}"
    if outcome.code == 2:
        lines = outcome.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("gaitexport: error: "), f"{label}: {outcome.err!r}"


@pytest.fixture
def case_folder(tmp_path):
    """A folder for one case, with a valid buffer outside it (../outside.bin), a link escaping to
    it and a FIFO inside it."""
    _, binary = lucy_gltf()
    (tmp_path / "outside.bin").write_bytes(binary)
    folder = tmp_path / "case"
    folder.mkdir()
    (folder / "lucy.bin").write_bytes(binary)
    (folder / "escape_link.bin").symlink_to(tmp_path / "outside.bin")
    os.mkfifo(folder / "fifo.bin")
    return folder


def gltf_with_uri(folder: Path, uri: str, byte_length: int | None = None) -> Path:
    document, binary = lucy_gltf()
    document["buffers"][0]["uri"] = uri
    if byte_length is not None:
        document["buffers"][0]["byteLength"] = byte_length
    path = folder / "lucy.gltf"
    path.write_text(json.dumps(document))
    return path


# --- seeded fuzzing ------------------------------------------------------------------------------

def test_fuzzed_meshes_end_in_success_or_one_line(case_folder):
    rng = np.random.default_rng(20240612)
    glb = (FIXTURES / "lucy.glb").read_bytes()
    document, binary = glb_parts(glb)
    gltf_document, _ = lucy_gltf()
    femur, tibia = lucy_leg_meshes().values()
    stl = (FIXTURES / "man2" / "femur_l.stl").read_bytes()
    tibia_path = case_folder / "tibia_l.obj"
    tibia_path.write_bytes(obj_text(*tibia))
    texts = {"obj": obj_text(*femur), "off": off_text(*femur), "ply": ply_bytes(*femur, binary=False)}
    binary_ply = ply_bytes(*femur, binary=True)

    def glb_case(i):
        kind = i % 4
        if kind == 0:
            return "glb", flip_bits(rng, glb)
        if kind == 1:
            return "glb", truncate(rng, glb) if i % 8 == 1 else huge_word(rng, glb, 40 + len(glb) * (i % 3 == 0))
        return "glb", make_glb(mutate_json(rng, document), binary)

    def gltf_case(i):
        mutated = mutate_json(rng, gltf_document)
        if i % 5 == 0:
            mutated["buffers"][0]["uri"] = HOSTILE_URIS[int(rng.integers(0, len(HOSTILE_URIS)))]
        return "gltf", json.dumps(mutated).encode()

    def stl_case(i):
        return "stl", [flip_bits(rng, stl, 84 if i % 2 else None), truncate(rng, stl), huge_word(rng, stl, 84)][i % 3]

    def text_case(i):
        suffix = ["obj", "off", "ply"][i % 3]
        text = texts[suffix]
        mutation = (i // 3) % 4
        if mutation == 0:
            return suffix, replace_number(rng, text, int(rng.integers(1, 4)))
        if mutation == 1:
            return suffix, truncate(rng, text)
        if mutation == 2:
            return suffix, flip_bits(rng, text, 200)
        return suffix, replace_number(rng, text[:300], 2) + text[300:]  # the header's counts

    def binary_ply_case(i):
        return "ply", [flip_bits(rng, binary_ply), truncate(rng, binary_ply),
                       huge_word(rng, binary_ply, len(binary_ply))][i % 3]

    cases = ([glb_case(i) for i in range(140)] + [gltf_case(i) for i in range(110)] + [stl_case(i) for i in range(60)]
             + [text_case(i) for i in range(120)] + [binary_ply_case(i) for i in range(45)])
    codes = []
    for number, (suffix, data) in enumerate(cases):
        if suffix in ("glb", "gltf"):
            path = case_folder / f"lucy.{suffix}"
            argv = [str(path)]
        else:
            path = case_folder / f"femur_l.{suffix}"
            units = ["--units", "mm"] if suffix == "stl" else [*MESH_AXES]
            tibia = str(FIXTURES / "man2" / "tibia_l.stl") if suffix == "stl" else str(tibia_path)
            argv = ["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={tibia}", *units]
        path.write_bytes(data)
        outcome = run_measure(argv, SECONDS_PER_CASE)
        check(outcome, f"case {number} ({suffix})")
        codes.append(outcome.code)
        path.unlink()
    assert len(cases) >= 450
    # the catalogue exercises both outcomes: the readers neither refuse everything nor accept everything
    assert 30 < codes.count(0) < len(codes) - 150, f"{codes.count(0)} of {len(codes)} cases accepted"


def test_hostile_buffer_uris_are_all_refused(case_folder):
    for uri in HOSTILE_URIS:
        outcome = run_measure([str(gltf_with_uri(case_folder, uri))], SECONDS_PER_CASE)
        check(outcome, f"uri {uri!r}")
        assert outcome.code == 2, f"uri {uri!r} accepted"


def test_json_nested_100000_deep_is_refused(case_folder):
    for data in (b"[" * 100_000 + b"]" * 100_000, b'{"a":' * 100_000 + b"1" + b"}" * 100_000):
        path = case_folder / "deep.gltf"
        path.write_bytes(data)
        outcome = run_measure([str(path)])
        check(outcome, "deep JSON")
        assert outcome.code == 2 and "nested 100000 deep" in outcome.err
    _, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    path = case_folder / "deep.glb"
    path.write_bytes(make_glb({"a": json.loads("[" * 900 + "]" * 900)}, binary))
    outcome = run_measure([str(path)])
    assert outcome.code == 2 and "nested 901 deep" in outcome.err


# --- regressions, each named after its bug -------------------------------------------------------

def test_buffer_at_etc_passwd_refused(case_folder):
    outcome = run_measure([str(gltf_with_uri(case_folder, "/etc/passwd", 1000))])
    assert outcome.code == 2 and "/buffers/0/uri" in outcome.err and "not a relative file name" in outcome.err


def test_buffer_dotdot_outside_refused(case_folder):
    outcome = run_measure([str(gltf_with_uri(case_folder, "../outside.bin"))])
    assert outcome.code == 2 and "/buffers/0/uri" in outcome.err and "outside the scene's folder" in outcome.err


def test_buffer_symlink_escaping_refused(case_folder):
    outcome = run_measure([str(gltf_with_uri(case_folder, "escape_link.bin"))])
    assert outcome.code == 2 and "outside the scene's folder" in outcome.err


def test_buffer_at_fifo_refused_without_blocking(case_folder):
    outcome = run_measure([str(gltf_with_uri(case_folder, "fifo.bin"))], seconds=3.0)
    assert not outcome.crash and outcome.seconds < 3.0
    assert outcome.code == 2 and "not a regular file" in outcome.err


def test_buffer_at_dev_zero_refused(case_folder):
    link = case_folder / "zero.bin"
    link.symlink_to("/dev/zero")  # also through a link inside the folder
    for uri in ("/dev/zero", "zero.bin"):
        outcome = run_measure([str(gltf_with_uri(case_folder, uri, 10**12))])
        check(outcome, uri)
        assert outcome.code == 2 and "/buffers/0" in outcome.err


@pytest.mark.parametrize("path", ["/dev/zero", "fifo.bin", "folder.stl"])
def test_device_fifo_or_folder_as_mesh_refused(case_folder, path):
    (case_folder / "folder.stl").mkdir()
    target = path if path.startswith("/") else str(case_folder / path)
    for argv in ([target], ["--mesh", f"femur_l={target}", "--mesh", f"tibia_l={FIXTURES / 'man2' / 'tibia_l.stl'}"]):
        outcome = run_measure(argv, seconds=3.0)
        check(outcome, path)
        assert outcome.code == 2


def test_fifo_named_as_scene_refused_without_blocking(case_folder):
    fifo = case_folder / "scene.glb"
    os.mkfifo(fifo)
    outcome = run_measure([str(fifo)], seconds=3.0)
    check(outcome, "fifo scene")
    assert outcome.code == 2 and "not a regular file" in outcome.err


def test_node_own_child_refused(case_folder):
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    document["nodes"][2]["children"] = [2]
    (case_folder / "loop.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "loop.glb")])
    assert outcome.code == 2 and "/nodes/2/children/0: node 2 is its own child" in outcome.err


def test_node_cycle_and_two_parents_refused(case_folder):
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    document["nodes"][1]["children"], document["nodes"][2]["children"] = [2], [1]
    (case_folder / "cycle.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "cycle.glb")])
    assert outcome.code == 2 and "part of a cycle" in outcome.err
    document["nodes"][1]["children"], document["nodes"][2]["children"] = [3], [3]
    (case_folder / "two.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "two.glb")])
    assert outcome.code == 2 and "node 3 has two parents (nodes 1 and 2)" in outcome.err


def test_accessor_out_of_range_refused(case_folder):
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    document["accessors"][1]["count"] = 10**9
    (case_folder / "far.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "far.glb")])
    assert outcome.code == 2 and "/accessors/1/count" in outcome.err
    document["accessors"][1]["count"], document["bufferViews"][1]["byteOffset"] = 56, len(binary)
    (case_folder / "view.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "view.glb")])
    assert outcome.code == 2 and "/bufferViews/1/byteLength" in outcome.err


def test_accessor_component_type_not_allowed_refused(case_folder):
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    document["accessors"][1]["componentType"] = 5130  # double: not glTF
    (case_folder / "double.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "double.glb")])
    assert outcome.code == 2 and "/accessors/1/componentType: is 5130" in outcome.err


def test_face_index_past_vertex_count_refused(case_folder):
    document, binary = glb_parts((FIXTURES / "lucy.glb").read_bytes())
    primitive = document["meshes"][0]["primitives"][0]
    indices, positions = document["accessors"][primitive["indices"]], primitive["attributes"]["POSITION"]
    count = document["accessors"][positions]["count"]
    start = document["bufferViews"][indices["bufferView"]].get("byteOffset", 0) + indices.get("byteOffset", 0)
    packed = struct.pack({5125: "<I", 5123: "<H"}[indices["componentType"]], count)  # one past the last vertex
    binary = binary[:start] + packed + binary[start + len(packed):]
    (case_folder / "face.glb").write_bytes(make_glb(document, binary))
    outcome = run_measure([str(case_folder / "face.glb")])
    assert outcome.code == 2, outcome
    assert (f"/accessors/{primitive['indices']}: face index {count} past the {count} vertices of "
            f"/accessors/{positions}") in outcome.err
    femur, _ = lucy_leg_meshes().values()
    vertices, faces = femur
    faces = faces.copy()
    faces[3, 1] = len(vertices)
    for suffix, data in (("obj", obj_text(vertices, faces)), ("ply", ply_bytes(vertices, faces, binary=True)),
                         ("off", off_text(vertices, faces))):
        path = case_folder / f"femur_l.{suffix}"
        path.write_bytes(data)
        outcome = run_measure(["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={path}", *MESH_AXES])
        check(outcome, suffix)
        assert outcome.code == 2, suffix


@pytest.mark.parametrize("header", [b"element vertex 4000000000", b"element face 4000000000"])
def test_ply_header_counts_beyond_the_file_refused(case_folder, header):
    femur, _ = lucy_leg_meshes().values()
    data = ply_bytes(*femur, binary=True)
    data = data.replace(b"element " + header.split()[1] + b" ", header + b"\n#", 1)
    path = case_folder / "femur_l.ply"
    path.write_bytes(data)
    outcome = run_measure(["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={path}", *MESH_AXES])
    assert outcome.code == 2 and "PLY header element counts: declares" in outcome.err


def test_binary_stl_count_beyond_the_file_refused(case_folder):
    data = bytearray((FIXTURES / "man2" / "femur_l.stl").read_bytes())
    data[80:84] = struct.pack("<I", 2**32 - 1)
    path = case_folder / "femur_l.stl"
    path.write_bytes(bytes(data))
    outcome = run_measure(["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={path}"])
    assert outcome.code == 2 and "declares 4294967295 triangles" in outcome.err


def test_off_counts_beyond_the_file_refused(case_folder):
    femur, _ = lucy_leg_meshes().values()
    text = off_text(*femur).replace(f"{len(femur[0])} {len(femur[1])} 0".encode(), b"900000000000 1 0", 1)
    path = case_folder / "femur_l.off"
    path.write_bytes(text)
    outcome = run_measure(["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={path}", *MESH_AXES])
    assert outcome.code == 2 and "OFF header counts" in outcome.err


def test_obj_mtllib_outside_is_not_read(case_folder):
    """trimesh would open a material file the OBJ names; the OBJ is parsed from memory, so it cannot."""
    femur, tibia = lucy_leg_meshes().values()
    path = case_folder / "femur_l.obj"
    path.write_bytes(b"mtllib /dev/zero\nmtllib fifo.bin\n" + obj_text(*femur))
    (case_folder / "tibia_l.obj").write_bytes(obj_text(*tibia))
    outcome = run_measure(["--mesh", f"femur_l={path}", "--mesh", f"tibia_l={case_folder / 'tibia_l.obj'}",
                           *MESH_AXES], seconds=3.0)
    check(outcome, "mtllib")
    assert outcome.code == 0


def test_valid_gltf_with_bin_beside_still_accepted(case_folder):
    outcome = run_measure([str(gltf_with_uri(case_folder, "lucy.bin")), "--json"])
    assert outcome.code == 0 and not outcome.err
    shutil.copy(case_folder / "lucy.bin", case_folder / "my bones.bin")
    outcome = run_measure([str(gltf_with_uri(case_folder, "my%20bones.bin"))])
    assert outcome.code == 0  # percent-encoded names are file names too


def test_valid_gltf_measures_like_the_glb(case_folder):
    from gaitexport.targets.bones import load_bones

    glb_bones, _ = load_bones(FIXTURES / "lucy.glb")
    gltf_bones, _ = load_bones(gltf_with_uri(case_folder, "lucy.bin"))
    assert [b.name for b in glb_bones] == [b.name for b in gltf_bones]
    for a, b in zip(glb_bones, gltf_bones):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
