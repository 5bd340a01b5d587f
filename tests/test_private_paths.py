"""No private path in an asset: the record, the USD's ``gaitexport:target_source``, the glTF's provenance
and a written descriptor keep the input's file name and SHA-256, never its folder (a user's home travels
with every shared asset otherwise). Each run in a new process whose home is the input's folder's parent."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gaitexport.export import FORMATS
from gaitexport.export.osim import TEMPLATE

from paths import FIXTURES, ROOT

EVERY_FORMAT = ",".join(FORMATS)
"""usda,usdc,usdz,glb,gltf,mot,csv,cycle,png,svg,pdf,osim,c3d,html"""


def _gaitexport(home: Path, *arguments: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitexport", *arguments], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "HOME": str(home), "PYTHONPATH": str(ROOT)})


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    """A user's home, ``.../home/gaitexport-user-7f3a``, its inputs in ``private/``."""
    home = tmp_path_factory.mktemp("home") / "gaitexport-user-7f3a"
    (home / "private" / "bones").mkdir(parents=True)
    shutil.copy(FIXTURES / "lucy.glb", home / "private")
    shutil.copy(TEMPLATE, home / "private" / "model.osim")
    for name in ("pelvis", "femur_l", "femur_r", "tibia_l", "tibia_r"):
        shutil.copy(FIXTURES / "man2" / f"{name}.stl", home / "private" / "bones")
    return home


def _leaks(folder: Path, home: Path) -> dict[str, list[str]]:
    """Every written file of ``folder`` -> the private strings its bytes hold (the home, the inputs' folder)."""
    private = [str(home).encode(), str(home / "private").encode(), home.name.encode()]
    found = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):  # the model's meshes in Geometry/ too
        data = path.read_bytes()
        held = [text.decode() for text in private if text in data]
        if held:
            found[path.name] = held
    return found


@pytest.mark.parametrize("inputs", [["lucy.glb"], ["model.osim"],
                                    [f"bones/{name}.stl" for name in ("pelvis", "femur_l", "femur_r", "tibia_l", "tibia_r")]])
def test_no_written_file_of_any_format_holds_the_inputs_folder(home, tmp_path, inputs):
    paths = [str(home / "private" / name) for name in inputs]
    units = ["--units", "mm"] if inputs[0].endswith(".stl") else []
    done = _gaitexport(home, *paths, *units, "--format", EVERY_FORMAT, "-q", "-o", str(tmp_path / "out") + "/")
    assert done.returncode == 0, done.stderr
    written = sorted(p.name for p in (tmp_path / "out").iterdir() if p.is_file())
    assert len(written) == 18, written  # 14 formats: png, svg, pdf two figures each; mot its .osim and .sto
    assert _leaks(tmp_path / "out", home) == {}
    usda = (tmp_path / "out" / next(name for name in written if name.endswith(".usda"))).read_text(encoding="utf-8")
    names = ", ".join(Path(name).name for name in inputs)
    assert f'gaitexport:target_source = "{names}"' in usda


def test_the_record_keeps_the_file_name_and_its_sha256(home, tmp_path):
    source = home / "private" / "lucy.glb"
    assert _gaitexport(home, str(source), "-q", "-o", str(tmp_path) + "/").returncode == 0
    done = _gaitexport(home, "inspect", str(tmp_path / "lucy_walk.glb"))
    target = json.loads(done.stdout)["target"]
    sha256 = hashlib.sha256(source.read_bytes()).hexdigest()
    assert (target["source"], target["source_sha256"]) == ("lucy.glb", sha256)
    assert target["descriptor"]["provenance"] == {"source": "lucy.glb", "source_sha256": sha256,
                                                  "notes": target["descriptor"]["provenance"]["notes"]}


def test_a_descriptor_written_by_measure_names_its_file_only(home, tmp_path):
    done = _gaitexport(home, "measure", str(home / "private" / "lucy.glb"), "-o", str(tmp_path / "lucy.json"))
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "lucy.json").read_text())["provenance"]["source"] == "lucy.glb"
    assert _leaks(tmp_path, home) == {}


def test_reproduce_reads_no_file_of_the_records_name(home, tmp_path):
    """The record names model.osim, not where it was: another model.osim where reproduce runs is not opened
    (taken for the target's, 'changed since the walk was made' would end the run); the scaled Gait2392 is
    written, as for any target remade from a record."""
    assert _gaitexport(home, str(home / "private" / "model.osim"), "--format", "glb,osim", "-q",
                       "-o", str(tmp_path / "asset") + "/").returncode == 0
    assert "<OpenSimDocument" in (tmp_path / "asset" / "model_walk.osim").read_text(encoding="utf-8")
    (tmp_path / "model.osim").write_text(TEMPLATE.read_text(encoding="utf-8") + "<!-- another -->\n", encoding="utf-8")
    done = _gaitexport(home, "reproduce", str(tmp_path / "asset" / "model_walk.glb"), "--format", "osim",
                       "-o", str(tmp_path / "again") + "/", cwd=tmp_path)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    written = (tmp_path / "again" / "model_walk.osim").read_text(encoding="utf-8")
    assert "Scaled by gaitexport" in written and _leaks(tmp_path / "again", home) == {}
