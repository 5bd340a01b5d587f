"""The user's own character written back as glTF carries the walk's provenance (KHR_xmp_json_ld), as
gaitexport's own glTF does, after the packets the character already had (kept, with their references).

On the Blender meta-rig of ../shared/data/rigs (see tests/test_character.py), and on a copy of it
given an XMP packet of its own here; the Khronos glTF-Validator checks the written files.
"""

from __future__ import annotations

import json
import shutil
import struct
from functools import lru_cache
from pathlib import Path

import pytest
from test_character import FEMUR, TIBIA, _validate, _validator_dir

from gaitexport.export.gltf import XMP, xmp_packet

from paths import DATA

BLENDER_GLB = DATA / "rigs" / "blender_human_metarig.glb"
pytestmark = pytest.mark.skipif(not BLENDER_GLB.is_file(), reason=f"the rigged character is not at {BLENDER_GLB}")
THEIR_PACKET = {"@context": {"dc": "http://purl.org/dc/elements/1.1/"}, "@id": "",
                "dc:creator": {"@list": ["The character's artist"]}}
"""The character's own provenance, put in a copy of the meta-rig."""


@lru_cache(maxsize=None)
def _walk(path: str):
    from gaitexport.database.document import load_database
    from gaitexport.method.hypotheses import Hypotheses
    from gaitexport.pipeline import generate, record_of
    from gaitexport.targets.character import rig_target

    database = load_database()
    target, _ = rig_target(path)
    scale = target.skeleton.leg_length / (FEMUR + TIBIA)
    walk = generate(database, target, Hypotheses(step=0.60 * scale, spacing=0.10 * scale))
    return walk, record_of(walk, database)


def _written(character: Path, output: Path) -> tuple[dict, dict]:
    """The character with the walk written to ``output``: (its JSON document, the record)."""
    from gaitexport.export import FORMATS

    walk, record = _walk(str(character))
    FORMATS[output.suffix[1:]].write(walk, record, output)
    return _json_of(output), record


def _json_of(path: Path) -> dict:
    data = path.read_bytes()
    if path.suffix == ".gltf":
        return json.loads(data)
    length, = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + length])


def _with_their_packet(folder: Path) -> Path:
    """A copy of the meta-rig whose asset references an XMP packet of its own (a .glb: JSON chunk replaced)."""
    data = BLENDER_GLB.read_bytes()
    length, = struct.unpack_from("<I", data, 12)
    document = json.loads(data[20:20 + length])
    assert XMP not in json.dumps(document), "the meta-rig already has a packet: pick another input"
    document.setdefault("extensions", {})[XMP] = {"packets": [THEIR_PACKET]}
    document["asset"].setdefault("extensions", {})[XMP] = {"packet": 0}
    document.setdefault("extensionsUsed", []).append(XMP)
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    path = folder / "their_character.glb"
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 20 + len(text) + len(rest))
                     + struct.pack("<I4s", len(text), b"JSON") + text + rest)
    return path


def _needs_validator() -> None:
    if _validator_dir() is None or shutil.which("node") is None:
        pytest.skip("the Khronos glTF-Validator (npm gltf-validator) is not installed: bash .ci/run installs it")


@pytest.mark.parametrize("suffix", ["glb", "gltf"])
def test_the_character_carries_the_walks_provenance_packet(tmp_path, suffix):
    document, record = _written(BLENDER_GLB, tmp_path / f"walk.{suffix}")
    assert XMP in document["extensionsUsed"] and XMP not in document.get("extensionsRequired", [])
    packets = document["extensions"][XMP]["packets"]
    assert len(packets) == 1 and document["asset"]["extensions"][XMP] == {"packet": 0}
    packet = packets[0]
    assert packet == json.loads(json.dumps(xmp_packet(record)))  # the same packet as gaitexport's own glTF
    assert packet["dc:creator"] == {"@list": [f"gaitexport {record['gaitexport']}"]}
    assert packet["dc:source"] == BLENDER_GLB.name  # its file name, not its path
    rights = packet["dc:rights"]["rdf:_1"]["@value"]
    licences = record["database"]["licences"]
    assert licences and all(f"{licence} ({len(walks)} walks" in rights for licence, walks in licences.items())
    assert "CC-BY-SA-3.0" in rights


def test_the_characters_own_packet_is_kept_and_ours_referenced_from_the_scene(tmp_path):
    document, record = _written(_with_their_packet(tmp_path), tmp_path / "walk.glb")
    packets = document["extensions"][XMP]["packets"]
    assert packets[0] == THEIR_PACKET and document["asset"]["extensions"][XMP] == {"packet": 0}
    scene = document["scenes"][document.get("scene", 0)]
    assert scene["extensions"][XMP] == {"packet": 1}
    assert packets[1]["dc:creator"] == {"@list": [f"gaitexport {record['gaitexport']}"]}
    assert document["extensionsUsed"].count(XMP) == 1


@pytest.mark.parametrize("their_packet", [False, True])
def test_khronos_validator_reports_no_error(tmp_path, their_packet):
    _needs_validator()
    character = _with_their_packet(tmp_path) if their_packet else BLENDER_GLB
    _written(character, tmp_path / "walk.glb")
    report = _validate(tmp_path / "walk.glb")
    assert report["numErrors"] == 0, report["messages"]
    extension_messages = [(m["code"], m["severity"]) for m in report["messages"] if "EXTENSION" in m["code"]]
    # as for gaitexport's own glTF: an info that the validator has no schema of KHR_xmp_json_ld
    assert extension_messages == [("UNSUPPORTED_EXTENSION", 2)], extension_messages
    before = _validate(BLENDER_GLB)
    warnings = sorted(m["code"] for m in report["messages"] if m["severity"] == 1)
    assert warnings == sorted(m["code"] for m in before["messages"] if m["severity"] == 1)
