"""Generated inputs (Hypothesis): every reader and loader, on files drawn from valid ones by mutations
Hypothesis chooses and shrinks, ends in success or a GaitExportError whose one line is one line; no other
exception, no Python warning (warnings are errors here), within its time bound.

Readers: C3D, BVH, .mot with its .osim, an .osim target, VTK .vtp, ASF/AMC, glTF (.glb, .gltf), the
mesh files (OBJ, OFF, PLY, STL); loaders: descriptors, databases (.json, .npz), records. (No .trc
reader exists: the capture table reads .c3d, .bvh, .mot and .amc.) Each property runs a few seconds:
``BUDGET``'s examples, derandomized so that every run draws the same ones. The seeded fuzz suites
(tests/test_fuzz_*.py) stay beside them.
"""

from __future__ import annotations

import copy
import json
import os
import re
import struct
import tempfile
import warnings
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitexport.capture.asf import asf_trial
from gaitexport.capture.cycles import extract_cycles
from gaitexport.database import columns
from gaitexport.database.document import database_bytes, load_database
from gaitexport.errors import GaitExportError
from gaitexport.export import read_record
from gaitexport.export.osim import TEMPLATE
from gaitexport.io.vtp import read_vtp
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.ik import IKSettings
from gaitexport.method.record import record_hypotheses
from gaitexport.pipeline import RunSettings
from gaitexport.resources import DEFAULT_DATABASE
from gaitexport.targets import load_target
from gaitexport.targets.bones import load_bones
from gaitexport.targets.descriptor import load_descriptor, target_from_document
from gaitexport.targets.target import TargetOptions

import fuzz_capture_cases as F
import walker
from fuzz_meshes_cases import glb_parts, lucy_leg_meshes, obj_text, off_text, ply_bytes
from fuzzing import members, time_bound
from paths import FIXTURES

SECONDS = 10.0
"""The bound of one example (the properties' own budget is their examples)."""


def budget(examples: int) -> settings:
    """A property of ``examples`` examples (times ``PROPERTY_SCALE`` from the environment, for a longer
    hunt), drawn the same in every run, none longer than 5 s."""
    return settings(max_examples=examples * int(os.environ.get("PROPERTY_SCALE", "1")),
                    deadline=timedelta(seconds=5), derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


def one_line_or_success(read: Callable[[], object]) -> None:
    """The property: ``read()`` succeeds or raises a GaitExportError of one line; a warning is an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            with time_bound(SECONDS):
                read()
        except GaitExportError as error:
            assert "\n" not in error.one_line(), error.one_line()


FOLDER = Path(tempfile.mkdtemp(prefix="gaitexport-properties-"))
"""Where the examples are written (each overwrites the last)."""

HOSTILE_WORDS = ["nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "0", "-0", "-1", "1e999", "",
                 "99999999999999999999", "0x10", "1,5", "{", "}", "<", ">", "&", "\x00", "é"]
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def numbers() -> st.SearchStrategy[str]:
    """A number as a file could hold it, hostile or not."""
    return st.one_of(st.sampled_from(HOSTILE_WORDS), st.floats().map(repr), st.integers().map(str))


SOURCES: dict[str, bytes | str | dict] = {}
"""The valid inputs the examples are drawn from, by name (a strategy names its source, so that its repr
stays short)."""


@st.composite
def mutated_bytes(draw: st.DrawFn, source: str) -> bytes:
    """1 to 4 of: a bit flipped, a span overwritten, the file cut, bytes inserted, a drawn 2-, 4- or
    8-byte number written over (a count, a float)."""
    out = bytearray(SOURCES[source])
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "span", "cut", "insert", "number"]))
        at = draw(st.integers(0, max(0, len(out) - 1)))
        if kind == "flip" and out:
            out[at] ^= 1 << draw(st.integers(0, 7))
        elif kind == "span":
            span = draw(st.binary(min_size=1, max_size=64))
            out[at:at + len(span)] = span
        elif kind == "cut":
            del out[at:]
        elif kind == "insert":
            out[at:at] = draw(st.binary(max_size=64))
        else:
            form = draw(st.sampled_from(["<h", "<H", "<i", "<I", "<f", "<d", "<q"]))
            value = draw(st.floats(width=32) if form == "<f" else st.floats() if form == "<d"
                         else st.integers(*{"<h": (-2**15, 2**15 - 1), "<H": (0, 2**16 - 1), "<i": (-2**31, 2**31 - 1),
                                            "<I": (0, 2**32 - 1), "<q": (-2**63, 2**63 - 1)}[form]))
            packed = struct.pack(form, value)
            out[at:at + len(packed)] = packed
    return bytes(out)


@st.composite
def mutated_text(draw: st.DrawFn, source: str, words: tuple[str, ...] = ()) -> str:
    """1 to 4 of: a number replaced by a drawn one, a line replaced, dropped, repeated or cut, a word of
    the format inserted, the text cut."""
    lines = SOURCES[source].split("\n")
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["number", "number", "line", "drop", "repeat", "word", "cut"]))
        at = draw(st.integers(0, max(0, len(lines) - 1)))
        line = lines[at] if lines else ""
        if kind == "number" and _NUMBER.search(line):
            found = list(_NUMBER.finditer(line))
            match = found[draw(st.integers(0, len(found) - 1))]
            lines[at] = line[:match.start()] + draw(numbers()) + line[match.end():]
        elif kind == "line" and lines:
            lines[at] = draw(st.text(max_size=40))
        elif kind == "drop" and lines:
            del lines[at]
        elif kind == "repeat" and lines:
            lines[at:at] = [line] * draw(st.integers(1, 50))
        elif kind == "word":
            cut = draw(st.integers(0, len(line)))
            lines[at:at + 1] = [line[:cut] + " " + draw(st.sampled_from(words or HOSTILE_WORDS)) + " " + line[cut:]]
        else:
            lines[at:] = [line[:draw(st.integers(0, len(line)))]]
    return "\n".join(lines)


PATHS: dict[str, list[tuple]] = {}
"""Every member's path of each document of :data:`SOURCES`."""


def _document(name: str, document: dict) -> dict:
    SOURCES[name], PATHS[name] = document, [path for path in members(document) if path]
    return document


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=12),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=8)
"""Any JSON value (and NaN and the infinities, as Python's json writes them)."""


@st.composite
def mutated_document(draw: st.DrawFn, source: str) -> dict:
    """1 to 3 members of a JSON document replaced by a drawn value, removed, or one of a list's items
    repeated (the members' paths listed once, in ``PATHS``)."""
    document, paths = copy.deepcopy(SOURCES[source]), PATHS[source]
    for _ in range(draw(st.integers(1, 3))):
        path = paths[draw(st.integers(0, len(paths) - 1))]
        try:
            parent = document
            for key in path[:-1]:
                parent = parent[key]
            kind = draw(st.sampled_from(["value", "value", "remove", "repeat"]))
            if kind == "remove" and isinstance(parent, dict):
                del parent[path[-1]]
            elif kind == "repeat" and isinstance(parent, list):
                parent.insert(path[-1], copy.deepcopy(parent[path[-1]]))
            else:
                parent[path[-1]] = draw(JSON_VALUES)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed the member's parent
    return document


def _written(name: str, data: bytes | str) -> Path:
    path = FOLDER / name
    if isinstance(data, str):
        path.write_text(data, encoding="utf-8", errors="surrogatepass")
    else:
        path.write_bytes(data)
    return path


WALK = walker.walk()
C3D = walker.write_c3d(FOLDER / "walker.c3d", walker.markers(WALK, "plug-in-gait"), processing=walker.pig_processing())
BVH = walker.write_bvh(FOLDER / "walker.bvh", WALK)
MOT = walker.write_mot(FOLDER / "walker.mot")
OSIM = walker.write_osim(FOLDER / "walker.osim")
AMC = F.chain_asf(FOLDER, 3, frames=12)
SOURCES.update(c3d=C3D.read_bytes(), bvh=BVH.read_text(), mot=MOT.read_text(), osim=OSIM.read_text(),
               asf=(FOLDER / "chain.asf").read_text(), amc=AMC.read_text())


@budget(120)
@given(mutated_bytes("c3d"))
def test_c3d(data):
    one_line_or_success(lambda: F.c3d_pipeline(_written("case.c3d", data)))


@budget(200)
@given(mutated_text("bvh", ("HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS",
                                      "MOTION", "Frames:", "Frame Time:", "Xrotation", "Zposition")))
def test_bvh(text):
    one_line_or_success(lambda: F.bvh_pipeline(_written("case.bvh", text)))


@budget(200)
@given(mutated_text("mot", ("endheader", "inDegrees=no", "nRows=1000000000", "time", "version=1")))
def test_mot(text):
    one_line_or_success(lambda: F.mot_pipeline(_written("case.mot", text), OSIM))


@budget(200)
@given(mutated_text("osim", ("<a>", "</a>", "<!DOCTYPE x>", "<CustomJoint>", "&amp;", "<frames>")))
def test_osim_of_a_mot(text):
    one_line_or_success(lambda: F.osim_pipeline(_written("case.osim", text), MOT))


SOURCES["template"] = TEMPLATE.read_text(encoding="utf-8")


@budget(80)
@given(mutated_text("template", ("<a>", "</a>", "<mesh_file>/etc/passwd</mesh_file>", "<range>", "-1e308")))
def test_osim_target(text):
    one_line_or_success(lambda: load_target(_written("target.osim", text), TargetOptions()))


def _vtp(vertices: np.ndarray, faces: np.ndarray) -> str:
    return ('<?xml version="1.0"?><VTKFile type="PolyData" version="1.0"><PolyData>'
            f'<Piece NumberOfPoints="{len(vertices)}" NumberOfPolys="{len(faces)}"><Points>'
            '<DataArray type="Float32" NumberOfComponents="3" format="ascii">\n'
            + "\n".join(" ".join(f"{v:.6g}" for v in row) for row in vertices) + "\n</DataArray></Points><Polys>"
            '<DataArray type="Int32" Name="connectivity" format="ascii">\n'
            + "\n".join(" ".join(str(i) for i in row) for row in faces) + "\n</DataArray>"
            '<DataArray type="Int32" Name="offsets" format="ascii">\n'
            + " ".join(str(3 * (k + 1)) for k in range(len(faces))) + "\n</DataArray></Polys></Piece></PolyData></VTKFile>\n")


LEG = lucy_leg_meshes()
SOURCES["vtp"] = _vtp(*LEG["femur_l"])


@budget(200)
@given(mutated_text("vtp", ("<DataArray>", "</Piece>", 'format="binary"', 'NumberOfPoints="99999999"')))
def test_vtp(text):
    one_line_or_success(lambda: read_vtp(_written("femur_l.vtp", text)))


@budget(200)
@given(mutated_text("asf", (":bonedata", ":hierarchy", "begin", "end", "dof", "rx", "axis", "length", ":units")),
       mutated_text("amc", (":DEGREES", "root", "lfemur", "1000000")))
def test_asf_amc(asf, amc):
    _written("chain.asf", asf)
    one_line_or_success(lambda: extract_cycles(asf_trial(_written("chain_120.amc", amc), F.LABELS)))


SOURCES["glb"] = (FIXTURES / "lucy.glb").read_bytes()
_document("gltf", glb_parts(SOURCES["glb"])[0])
SOURCES["bin"] = glb_parts(SOURCES["glb"])[1]


@budget(150)
@given(mutated_bytes("glb"))
def test_glb_bytes(data):
    one_line_or_success(lambda: load_target(_written("scene.glb", data), TargetOptions()))


@budget(150)
@given(mutated_document("gltf"), mutated_bytes("bin"))
def test_gltf_document(document, binary):
    one_line_or_success(lambda: load_target(_written("scene.glb", _glb(document, binary)), TargetOptions()))


def _glb(document: dict, binary: bytes) -> bytes:
    """A .glb of a document that may hold NaN or the infinities (written as Python's json writes them)."""
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\x00" * (-len(binary) % 4)
    return (struct.pack("<4sII", b"glTF", 2, 28 + len(text) + len(binary)) + struct.pack("<II", len(text), 0x4E4F534A)
            + text + struct.pack("<II", len(binary), 0x004E4942) + binary)


SOURCES.update(obj=obj_text(*LEG["femur_l"]).decode(), off=off_text(*LEG["femur_l"]).decode(),
               ply=ply_bytes(*LEG["femur_l"], binary=False).decode())


@pytest.mark.parametrize("suffix", ["obj", "off", "ply"])
def test_text_meshes(suffix):
    @budget(100)
    @given(mutated_text(suffix, ("v", "f", "vn", "element vertex 999999999", "end_header", "OFF", "3")))
    def check(text):
        one_line_or_success(lambda: load_bones(_written(f"femur_l.{suffix}", text)))

    check()


def _stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    triangles = vertices[faces].astype("<f4")
    return (b"\x00" * 80 + struct.pack("<I", len(faces))
            + b"".join(b"\x00" * 12 + triangle.tobytes() + b"\x00\x00" for triangle in triangles))


SOURCES.update(stl=_stl(*LEG["femur_l"]), binary_ply=ply_bytes(*LEG["femur_l"], binary=True))


@pytest.mark.parametrize("suffix", ["ply", "stl"])
def test_binary_meshes(suffix):
    @budget(200)
    @given(mutated_bytes("binary_ply" if suffix == "ply" else "stl"))
    def check(data):
        one_line_or_success(lambda: load_bones(_written(f"femur_l.{suffix}", data)))

    check()


_document("descriptor", json.loads((FIXTURES / "lucy.json").read_text(encoding="utf-8")))


@budget(300)
@given(mutated_document("descriptor"))
def test_descriptor(document):
    path = _written("lucy.json", json.dumps(document))
    one_line_or_success(lambda: load_descriptor(path).skeleton.check_rest())


DATABASE = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
DATABASE["walks"] = DATABASE["walks"][:12]  # twelve walks: every member's kind, a tenth of the time
_document("database", DATABASE)


def _database_file(document: dict, form: str) -> bytes:
    """The file of a mutated database document, its hash recomputed (so that only its checks can refuse
    it), or as plain JSON when the canonical writer cannot write it (NaN, the infinities, other types)."""
    try:
        return database_bytes(document) if form == ".json" else columns.file_bytes(document)[0]
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
        return json.dumps(document).encode()


def _every_walk(path: Path) -> None:
    """A database loaded, and every walk built from it (its Hermite loop, its arrays)."""
    database = load_database(path)
    for walk in database.walks:
        walk.loop.evaluate(np.linspace(0.0, 1.0, 11))


@pytest.mark.parametrize("form", [".json", ".npz"])
def test_database(form):
    @budget(30)
    @given(mutated_document("database"))
    def check(document):
        path = _written(f"database{form}", _database_file(document, form))
        one_line_or_success(lambda: _every_walk(path))

    check()


def _lucy_gltf() -> Path:
    from gaitexport.cli.main import main

    assert main([str(FIXTURES / "lucy.json"), "--format", "gltf", "-q", "-o", str(FOLDER / "asset")]) == 0
    return FOLDER / "asset.gltf"


ASSET = json.loads(_lucy_gltf().read_text(encoding="utf-8"))
_document("record", json.loads(ASSET["nodes"][0]["extras"]["gaitexport:record"]))


def _rerun_parts(path: Path) -> None:
    """What reproduce reads of a record before it runs: the record, its target, solver, run settings
    and hypotheses, each checked."""
    record, _ = read_record(path)
    target = record["target"]
    target_from_document(target["descriptor"], target["source"], target["source_sha256"]).skeleton.check_rest()
    timing = record["timing"]
    RunSettings(fps=timing["fps"], cycles=timing["cycles"], solver=IKSettings.from_record(record["solver"], str(path)),
                loop=timing.get("loop", False), **record["retargeting"]).check()
    Hypotheses(**record_hypotheses(record)).check()


@budget(120)
@given(mutated_document("record"))
def test_record(record):
    asset = copy.deepcopy(ASSET)
    asset["nodes"][0]["extras"]["gaitexport:record"] = json.dumps(record)
    path = _written("walk.gltf", json.dumps(asset))
    one_line_or_success(lambda: _rerun_parts(path))
