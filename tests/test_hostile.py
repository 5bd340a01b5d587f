"""Hostile inputs of issue 29, each fixed at its source: every one ends in success or one line (exit 2),
without a traceback or a raw warning (``fuzzing.run_cli``: warnings recorded, crashes kept)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.trial import Trial
from gaitexport.errors import CaptureError
from gaitexport.export.osim import TEMPLATE

import walker
from fuzz_capture_cases import chain_asf
from fuzzing import run_cli
from paths import DATA, FIXTURES


def one_line(argv: list[str], seconds: float = 20.0) -> str:
    """The one error line of ``gaitexport *argv`` (exit 2, no traceback, no warning)."""
    outcome = run_cli(argv, seconds)
    assert outcome.problem() is None and outcome.code == 2, (outcome.problem(), outcome.err[-500:])
    return [line for line in outcome.err.splitlines() if line.startswith("gaitexport: error: ")][0]


def test_an_ankle_always_behind_the_pelvis_is_rejected_not_a_traceback(tmp_path):
    """Both hips extended by 40 deg more: the ankle never passes under the pelvis, its x closest to 0 at
    point 2 itself (the fit's phases were [0, 0.28, 0.28, 0.92]: ValueError)."""
    mot = walker.write_mot(tmp_path / "back.mot")
    lines = mot.read_text().splitlines()
    names = lines[6].split("\t")
    rows = [row.split("\t") for row in lines[7:]]
    for row in rows:
        for side in "rl":
            column = names.index(f"hip_flexion_{side}")
            row[column] = f"{float(row[column]) - 40:.8f}"
    mot.write_text("\n".join(lines[:7] + ["\t".join(row) for row in rows]) + "\n")
    outcome = run_cli(["db", "build", str(mot), "--osim", str(walker.write_osim(tmp_path / "walker.osim")),
                       "-o", str(tmp_path / "db.json")])
    assert outcome.problem() is None and outcome.code == 2
    assert outcome.err.count("it does not pass under the pelvis between them") == 2
    assert not (tmp_path / "db.json").exists()


@pytest.mark.parametrize("unit", ["inf", "1e308", "nan", "0", "-1", "1e-300", "2000"])
def test_a_bvh_unit_outside_a_micrometre_to_a_kilometre_is_one_line(tmp_path, unit):
    """``--bvh-unit inf`` made every joint infinite: IndexError in the treadmill's walking direction."""
    bvh = walker.write_bvh(tmp_path / "walker.bvh", walker.walk())
    line = one_line(["db", "build", str(bvh), "--bvh-unit", unit, "-o", str(tmp_path / "db.json")])
    assert line.startswith(f"gaitexport: error: --bvh-unit: {float(unit):g} metres per unit is outside 1e-06-1000")


def test_joint_centres_beyond_ten_kilometres_are_refused_naming_the_joint(tmp_path):
    """A kilometre per unit is accepted, and puts the walker's pelvis 300 km from the origin: refused."""
    bvh = walker.write_bvh(tmp_path / "walker.bvh", walker.walk())
    outcome = run_cli(["db", "build", str(bvh), "--bvh-unit", "1000", "-o", str(tmp_path / "db.json")])
    assert outcome.problem() is None and outcome.code == 2
    assert "walker.bvh: pelvis: 300000 m from the origin at frame 0, beyond the 10000 m accepted" in outcome.err


@pytest.mark.parametrize("together, message", [(0, "the pelvis and the ankles are never seen together"),
                                                (2, "an ankle is seen with the pelvis in fewer than 3 frames")])
def test_a_treadmill_trial_whose_ankles_are_not_seen_with_the_pelvis_is_one_error(together, message):
    """The pelvis seen in the first half only, the ankles from ``together`` frames before its end: no
    vertical (a raw warning: mean of an empty slice) or no walking direction (IndexError) before."""
    w = walker.walk(speed=0.0)
    joints = {name: w.pelvis_lab.copy() if name == "pelvis" else w.joint_lab(name)
              for name in ("pelvis", "hip_left", "hip_right", "knee_left", "knee_right", "ankle_left", "ankle_right")}
    half = len(w.time) // 2
    joints["pelvis"][half:] = np.nan
    for side in ("left", "right"):
        joints[f"ankle_{side}"][: half - together] = np.nan
    trial = Trial(Path("treadmill.c3d"), "walker", walker.RATE, joints)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CaptureError, match=f"treadmill.c3d: ankles: {message}"):
            extract_cycles(trial)


def test_an_osim_target_nested_100000_deep_is_one_line_and_writes_nothing(tmp_path):
    """Read whole by ElementTree, then a RecursionError while the .osim was written back."""
    model = TEMPLATE.read_text(encoding="utf-8").replace("<BodySet", "<a>" * 100_000 + "</a>" * 100_000 + "<BodySet", 1)
    (tmp_path / "deep.osim").write_text(model, encoding="utf-8")
    line = one_line([str(tmp_path / "deep.osim"), "--format", "osim,mot", "-o", str(tmp_path / "out") + "/"])
    assert line.endswith("deep.osim: a: elements nested more than 64 deep; give an OpenSim model (.osim) of a "
                         "sensible structure")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep.osim"]


def test_an_acclaim_skeleton_of_20000_bones_is_one_line_at_once(tmp_path):
    """20,000 chained bones took 30 s before (5,000: 3.2 s), quadratic in the bones: a bound of 1,000."""
    outcome = run_cli(["db", "build", str(chain_asf(tmp_path, 20_000, frames=2)), "-o", str(tmp_path / "db.json")], 10.0)
    assert outcome.problem() is None and outcome.code == 2 and outcome.seconds < 5.0
    assert "chain.asf: line 7008: more than 1000 bones; give an Acclaim skeleton of a body's bones" in outcome.err


def test_an_acclaim_skeleton_of_the_most_bones_is_read_in_linear_time_and_memory(tmp_path):
    """1,000 chained bones (less the legs' 8) over 200 frames: read in a second, and the forward kinematics
    holds about the bones' starts and the values (each 4.8 MB), not every bone's rotations (14 MB more)."""
    import time
    import tracemalloc

    from gaitexport.capture.asf import _chain, asf_positions, read_amc, read_asf

    amc = chain_asf(tmp_path, 992, frames=200)
    start = time.perf_counter()
    skeleton = read_asf(tmp_path / "chain.asf")
    chain = _chain(skeleton, ["lfoot", "rfoot"])
    values = read_amc(amc, skeleton, [skeleton.bones[k].name for k in chain if skeleton.bones[k].dof])
    assert len(skeleton.bones) == 1001 and values.shape == (200, 6 + 992 * 3 + 6 * 3)
    assert time.perf_counter() - start < 3.0
    tracemalloc.start()
    starts = asf_positions(skeleton, values, chain)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert starts.shape == (200, len(chain), 3) and peak < 2 * starts.nbytes, (peak, starts.nbytes)


def _degenerate(markers: dict[str, np.ndarray], kind: str) -> dict[str, np.ndarray]:
    """Markers all at the first one's place ("same"), all at the origin ("zero"), or the pelvis's at one place."""
    first = next(iter(markers.values()))
    return {name: first.copy() if kind == "same" or (kind == "pelvis" and name[1:] in ("ASIS", "PSIS", "ASI", "SACR"))
            else np.zeros_like(first) if kind == "zero" else values for name, values in markers.items()}


@pytest.mark.parametrize("protocol, kind", [("model", "same"), ("model", "zero"), ("anatomical", "same"),
                                            ("anatomical", "pelvis"), ("plug-in-gait", "zero"),
                                            ("plug-in-gait", "pelvis")])
def test_coincident_markers_give_unseen_joint_centres_not_a_warning(tmp_path, protocol, kind):
    """ASIS at one place, or hip centres: 'invalid value encountered in divide' (capture/joints.py) before.
    The file's own centres stand (model outputs: no cycle then); the regressed ones are never seen."""
    from gaitexport.capture.c3d import read_c3d
    from gaitexport.capture.joints import joint_centres
    from gaitexport.capture.labels import builtin_maps

    path = walker.write_c3d(tmp_path / "walk.c3d", _degenerate(walker.markers(walker.walk(), protocol), kind),
                            processing=walker.pig_processing())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if protocol == "model":
            assert np.isfinite(joint_centres(read_c3d(path), builtin_maps()).joints["knee_left"]).all()
        else:
            with pytest.raises(CaptureError, match="walk.c3d: (hip|knee|ankle)_(left|right): never seen in the trial"):
                joint_centres(read_c3d(path), builtin_maps())
    outcome = run_cli(["db", "build", str(path), "-o", str(tmp_path / "db.json")])
    assert outcome.problem() is None and outcome.code == 2
    assert ("no complete gait cycle" if protocol == "model" else "never seen in the trial") in outcome.err


@pytest.mark.parametrize("member, value, message", [
    ("joint_limits_deg", {"hip_flexion_r": [-1e308, 1e308]}, "/joint_limits_deg/hip_flexion_r/0: -1e+308 is less than -180"),
    ("joint_limits_deg", {"knee_angle_l": [-140, 181]}, "/joint_limits_deg/knee_angle_l/1: 181 is more than 180"),
    ("femur", 1e308, "femur_left: 1e+306 m is outside the 0.0001-1000 m of a segment"),
    ("tibia", 1e-300, "tibia_left: 1e-302 m is outside the 0.0001-1000 m of a segment"),
    ("hip_spacing", 200_000, "hip_spacing: 2000 m is outside the 0.0001-1000 m of a segment"),
    ("foot", 1e308, "foot_left: 1e+306 m is outside the 0.0001-1000 m of a segment")])
def test_a_descriptor_beyond_physical_bounds_is_one_line(tmp_path, member, value, message):
    """Joint limits of +/-1e308 deg reached the solver: 'RuntimeWarning' from ik.py, then NaN angles; a femur of
    1e306 m gave 'cannot convert float NaN to integer', a foot of 1e306 m a JSON encoder's ValueError."""
    document = json.loads((FIXTURES / "lucy.json").read_text(encoding="utf-8"))
    document[member] = value
    (tmp_path / "lucy.json").write_text(json.dumps(document), encoding="utf-8")
    line = one_line([str(tmp_path / "lucy.json"), "-o", str(tmp_path / "out") + "/"])
    assert message in line, line
    assert not (tmp_path / "out").exists()


RIG = DATA / "rigs" / "blender_human_metarig.usda"


@pytest.mark.skipif(not RIG.is_file(), reason=f"the rigged characters are not at {RIG.parent}")
@pytest.mark.parametrize("meters", ["1e308", "1e30", "1e-300", "2000"])
def test_a_usd_stage_of_an_absurd_unit_is_one_line(tmp_path, meters):
    """metersPerUnit 1e308: numpy's linalg overflow warning, then 'inf m'; 1e30: 25 quadrillion frames asked."""
    text = RIG.read_text(encoding="utf-8").replace("metersPerUnit = 1\n", f"metersPerUnit = {meters}\n", 1)
    (tmp_path / "rig.usda").write_text(text, encoding="utf-8")
    line = one_line([str(tmp_path / "rig.usda"), "-o", str(tmp_path / "out") + "/"])
    assert line.endswith(f"rig.usda: metersPerUnit: is {float(meters):g}, outside 1e-06-1000; give the stage's "
                         "metres per unit (0.01 for centimetres)")


def _edit(path: tuple, value) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        parent[path[-1]] = value(parent[path[-1]]) if callable(value) else value
    return edit


DATABASE_EDITS = {
    "a leg of 1e308 m": (_edit(("walks", 0, "parameters", "leg_length_m"), 1e308),
                         "/walks/0/parameters/leg_length_m: 1e+308 is more than 1000"),
    "a step of 1e308 m": (_edit(("walks", 3, "parameters", "step_m"), 1e308),
                          "/walks/3/parameters/step_m: 1e+308 is more than 1000"),
    "a fit RMS of 1e308 m": (_edit(("walks", 0, "fit_rms_m", "x"), 1e308), "/walks/0/fit_rms_m/x: 1e+308 is more than 1000"),
    "an asymmetry of 1e308": (_edit(("walks", 0, "asymmetry", "femur"), 1e308),  # db info: 'overflow' in commands.py
                              "/walks/0/asymmetry/femur: 1e+308 is more than 1000"),
    "duplicate walk ids": (lambda document: document["walks"][1].update(id=document["walks"][0]["id"]),
                           "/walks/1/id: '{walks[0][id]}' is also the id of walk 0"),
    "a 3-sample poulaine": (_edit(("walks", 2, "measured", "poulaine_m"), lambda samples: samples[:3]),
                            "/walks/2/measured/poulaine_m"),
    "phases out of order": (_edit(("walks", 4, "model", "phases"), lambda phases: [0.0, phases[2], phases[1], phases[3]]),
                            "/walks/4/model/phases: does not start at 0 and increase"),
    "times out of order": (_edit(("walks", 5, "measured", "time_s", 7), 0.0),
                           "/walks/5/measured/time_s: does not start at 0 and increase"),
}


@pytest.mark.parametrize("form", [".json", ".npz"])
@pytest.mark.parametrize("case", DATABASE_EDITS)
def test_a_database_edited_within_its_schema_with_its_hash_recomputed_is_refused_on_load(tmp_path, form, case):
    """Accepted before, each of them (the step of 1e308 m then made the Hermite loop's phases [0, 0, 0, 0]:
    ValueError); ``db info`` and the main command refuse it in one line naming the walk's member."""
    from gaitexport.database import columns
    from gaitexport.database.document import database_bytes
    from gaitexport.resources import DEFAULT_DATABASE

    edit, message = DATABASE_EDITS[case]
    document = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
    edit(document)
    message = message.format(walks=document["walks"]) if "{" in message else message
    path = tmp_path / f"edited{form}"
    path.write_bytes(database_bytes(document) if form == ".json" else columns.file_bytes(document)[0])
    for argv in (["db", "info", str(path)], [str(FIXTURES / "lucy.json"), "--db", str(path), "-o", str(tmp_path) + "/"]):
        line = one_line(argv)
        assert f"edited{form}: {message}" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_written_osim_names_only_the_meshes_written_beside_it(tmp_path):
    """A model naming /etc/passwd, a parent folder's file, a sub-folder's and a URL as meshes: copied
    into the written .osim before (never opened); now the model names only the meshes written beside it
    in its Geometry/ (those of its own found beside it: none here), and those files are there."""
    import xml.etree.ElementTree as ElementTree

    hostile = ["/etc/passwd", "../../secret.vtp", "Geometry/femur_r.vtp", "https://example.invalid/tibia_r.vtp"]
    model = TEMPLATE.read_text(encoding="utf-8")
    for name, reference in zip(["sacrum.vtp", "pelvis.vtp", "femur_r.vtp", "tibia_r.vtp"], hostile):
        model = model.replace(f"<mesh_file>{name}</mesh_file>", f"<mesh_file>{reference}</mesh_file>", 1)
    (tmp_path / "model.osim").write_text(model, encoding="utf-8")
    outcome = run_cli([str(tmp_path / "model.osim"), "--format", "osim", "-q", "-o", str(tmp_path / "out") + "/"])
    assert outcome.problem() is None and outcome.code == 0
    written = (tmp_path / "out" / "model_walk.osim").read_text(encoding="utf-8")
    names = [element.text for element in ElementTree.fromstring(written).iter("mesh_file")]
    beside = sorted(p.name for p in (tmp_path / "out" / "Geometry").iterdir()) if (tmp_path / "out" / "Geometry").is_dir() else []
    assert sorted(names) == beside
    assert not any(reference in written for reference in ["passwd", "secret", "Geometry/", "https:"])


def test_a_control_character_in_a_file_cannot_break_the_one_line(tmp_path):
    """A descriptor with a provenance key of a newline (found by tests/test_properties.py): the schema's
    message quoted it, on two lines; every error's parts now have their control characters escaped."""
    document = json.loads((FIXTURES / "lucy.json").read_text(encoding="utf-8"))
    document["provenance"] = {"\n": None, "\x1b[2J": 1}
    (tmp_path / "lucy.json").write_text(json.dumps(document), encoding="utf-8")
    line = one_line([str(tmp_path / "lucy.json"), "-o", str(tmp_path / "out") + "/"])
    assert "Additional properties are not allowed ('\\n', '\\x1b[2J' were unexpected)" in line, line


@pytest.mark.parametrize("edit, message", [
    (lambda descriptor: descriptor.pop("femur"), '/target/descriptor: "femur" is a required property'),
    (lambda descriptor: descriptor.update(femur={"right": 26.0}), "/target/descriptor/femur"),
    (lambda descriptor: descriptor.update(units=None), "/target/descriptor/units: null is not one of"),
])
def test_reproduce_refuses_a_record_whose_descriptor_is_not_a_descriptor(tmp_path, edit, message):
    """The record's schema took any object as its target's descriptor: reproduce then failed with a
    KeyError ('femur', 'left', 'units') or a TypeError; now the descriptor is checked as descriptors are."""
    assert run_cli([str(FIXTURES / "lucy.json"), "--format", "gltf", "-q", "-o", str(tmp_path / "walk")]).code == 0
    asset = json.loads((tmp_path / "walk.gltf").read_text(encoding="utf-8"))
    record = json.loads(asset["nodes"][0]["extras"]["gaitexport:record"])
    edit(record["target"]["descriptor"])
    asset["nodes"][0]["extras"]["gaitexport:record"] = json.dumps(record)
    (tmp_path / "walk.gltf").write_text(json.dumps(asset), encoding="utf-8")
    line = one_line(["reproduce", str(tmp_path / "walk.gltf"), "-o", str(tmp_path / "again") + "/"])
    assert f"walk.gltf: {message}" in line, line
    assert not (tmp_path / "again").exists()
