"""The main command end to end (`gaitexport lucy.glb --step 35 --spacing 4`), inspect, reproduce,
and every kind of bad input: one line, exit 2, nothing written."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from gaitexport.cli.main import main
from gaitexport.export import read_record
from gaitexport.model.chain import DOF_NAMES
from gaitexport.targets.target import STANCE_DEFAULT_NOTE

from paths import FIXTURES


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    return main(argv, out=out, err=err), out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def lucy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lucy")
    code, out, err = run([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "-o", str(folder / "lucy_walk"),
                          "--format", "usda,glb,mot,png", "--json"])
    assert code == 0, err
    return folder, json.loads(out)


def test_lucy_end_to_end_report(lucy):
    folder, report = lucy
    bones = {f"Geometry/lucy_walk_{bone}{side}.vtp" for bone in ("Femur", "Tibia", "Foot", "Toes") for side in "LR"}
    assert {Path(p).relative_to(folder).as_posix() for p in report["outputs"]} == {
        "lucy_walk.usda", "lucy_walk.glb", "lucy_walk.mot", "lucy_walk.osim", "lucy_walk_events.sto",  # with the .mot
        "lucy_walk_angles.png", "lucy_walk_poulaines.png", *bones, "Geometry/lucy_walk_Pelvis.vtp"}
    assert all(Path(p).is_file() for p in report["outputs"])
    assert report["ik_max_error_mm"] <= 0.1 and report["reach_margin_cm"] > 0
    assert set(report["chosen"]) == {"x", "y", "z"} and report["database"]["walks"] >= 40
    assert report["target"]["femur_cm"]["left"] == pytest.approx(26.50, abs=0.3)
    assert report["hypotheses"]["step_cm"] == 35.0 and report["hypotheses"]["spacing_cm"] == 4.0


def test_lucy_walk_is_plausible(lucy):
    """As in the paper: hip flexion-extension and knee flexion dominate; the pelvis inclination is
    constant within a few degrees of the reference."""
    folder, _ = lucy
    _, angles = read_record(folder / "lucy_walk.usda")
    ranges = np.degrees(np.ptp(angles, axis=0))
    by_name = dict(zip(DOF_NAMES, ranges))
    dominant = min(by_name["hip_flexion_r"], by_name["hip_flexion_l"], by_name["knee_angle_r"], by_name["knee_angle_l"])
    others = max(v for k, v in by_name.items() if not k.startswith(("hip_flexion", "knee_angle")))
    assert dominant > 2 * others
    assert by_name["pelvis_tilt"] < 8.0


def test_human_readable_report(tmp_path):
    code, out, err = run([str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "-o", str(tmp_path / "w")])
    assert code == 0, err
    for start in ("target   Lucy (A.L. 288-1)", "database default", "chosen   x:", "chosen   y:", "chosen   z:",
                  "corrected step", "solved   IK max error", "wrote    "):
        assert start in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.glb", "w.usda"]


def test_defaults_from_the_database_are_said(tmp_path):
    code, out, _ = run([str(FIXTURES / "lucy.json"), "-o", str(tmp_path / "w"), "--format", "mot"])
    assert code == 0 and "default step spacing from the database's mean per leg length" in out


def test_quiet_prints_nothing(tmp_path):
    code, out, err = run([str(FIXTURES / "child.json"), "--step", "25", "--spacing", "5", "-q", "-o", str(tmp_path / "c")])
    assert code == 0 and out == "" and err == ""


def test_stance_option_and_cycles(tmp_path):
    code, out, err = run([str(FIXTURES / "man2.json"), "--step", "70", "--spacing", "10", "--stance", "25/-45",
                          "--cycles", "2", "--fps", "30", "--json", "-o", str(tmp_path / "m"), "--format", "usda"])
    assert code == 0, err
    report = json.loads(out)
    assert report["hypotheses"]["rest_stance_deg"] == {"hip": pytest.approx(25.0), "knee": pytest.approx(-45.0)}
    assert report["timing"]["cycles"] == 2 and report["timing"]["fps"] == 30


def test_inspect_prints_the_record(lucy):
    folder, report = lucy
    code, out, _ = run(["inspect", str(folder / "lucy_walk.glb")])
    record = json.loads(out)
    assert code == 0 and record["hypotheses"]["step_cm"] == 35.0 and record["database"]["id"] == report["database"]["id"]


def test_reproduce_checks_the_angles(lucy, tmp_path):
    folder, _ = lucy
    code, out, err = run(["reproduce", str(folder / "lucy_walk.usda"), "-o", str(tmp_path / "again")])
    assert code == 0, err
    assert "joint angles equal to the archived ones" in out
    assert (tmp_path / "again.usda").is_file()


def test_reproduce_with_another_database_is_refused(lucy, tmp_path):
    folder, _ = lucy
    other = tmp_path / "other.json"
    document = json.loads((Path(__file__).resolve().parents[1] / "gaitexport/data/default_database.json").read_text())
    document["walks"] = document["walks"][:10]
    from gaitexport.database.canonical import database_id
    from gaitexport.database.document import write_database

    document["id"] = database_id(document)
    write_database(document, other)
    code, _, err = run(["reproduce", str(folder / "lucy_walk.usda"), "-o", str(tmp_path / "x"), "--db", str(other)])
    assert code == 2 and "the asset cites" in err and not (tmp_path / "x.usda").exists()


def bad_cases(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a scene at all" * 20)
    import trimesh

    cube = tmp_path / "cube.glb"
    cube.write_bytes(trimesh.Scene({"Cube": trimesh.creation.box()}).export(file_type="glb"))
    invalid = tmp_path / "bad.json"
    invalid.write_text(json.dumps({"name": "x", "units": "cm", "femur": -3, "tibia": 27}))
    corrupt = tmp_path / "corrupt_db.json"
    corrupt.write_text("{\"format\": \"gaitexport-walk-database\", \"version\": 1, ")
    foreign = tmp_path / "v5_db.json"
    document = json.loads((Path(__file__).resolve().parents[1] / "gaitexport/data/default_database.json").read_text())
    document["version"] = 5
    foreign.write_text(json.dumps(document))
    lucy = str(FIXTURES / "lucy.json")
    out = str(tmp_path / "out" / "walk")
    return {
        "missing file": ([str(tmp_path / "absent.glb"), "--step", "35", "--spacing", "4", "-o", out], "no such file"),
        "unreadable mesh": ([str(junk), "--step", "35", "--spacing", "4", "-o", out], "not a readable mesh"),
        "no bones": ([str(cube), "--step", "35", "--spacing", "4", "-o", out], "no pelvis, femur or tibia"),
        "invalid descriptor": ([str(invalid), "--step", "35", "--spacing", "4", "-o", out], "/femur: -3 is not greater than 0"),
        "zero step": ([lucy, "--step", "0", "--spacing", "4", "-o", out], "--step: 0 cm is not a positive value"),
        "negative spacing": ([lucy, "--step", "35", "--spacing", "-4", "-o", out], "--spacing: -4 cm is not a positive"),
        "unreachable step": ([lucy, "--step", "95", "--spacing", "4", "-o", out], "the largest feasible step"),
        "stance too deep": ([lucy, "--step", "35", "--spacing", "4", "--stance-height", "70", "-o", out],
                            "--stance-height: 70.0 cm leaves the ankle beyond the leg's reach"),
        "unwritable folder": ([lucy, "--step", "35", "--spacing", "4", "-o", str(junk / "walk")],
                              "the output folder cannot be created or written"),
        "unknown format": ([lucy, "--step", "35", "--spacing", "4", "--format", "fbx", "-o", out], "--format: unknown format fbx"),
        "corrupt database": ([lucy, "--step", "35", "--spacing", "4", "--db", str(corrupt), "-o", out], "not valid JSON"),
        "database of another version": ([lucy, "--step", "35", "--spacing", "4", "--db", str(foreign), "-o", out],
                                        "version 5, this gaitexport reads 4"),
        "bad stance": ([lucy, "--stance", "upright", "-o", out], "--stance: upright: is not HIP/KNEE in degrees"),
        "bad number": ([lucy, "--step", "far"], "argument --step: invalid float value"),
        "fps too low for the cycle": ([lucy, "--fps", "1", "-o", out], "--fps: at 1 fps the 0."),
        "fps out of range": ([lucy, "--fps", "1e7", "-o", out], "--fps: 1e+07 frames per second is outside 1-1000"),
        "fps not a number": ([lucy, "--fps", "nan", "-o", out], "--fps: nan frames per second is outside 1-1000"),
        "too many cycles": ([lucy, "--cycles", "1000", "-o", out], "--cycles: 1000 cycles is outside 1-100"),
        "speed beyond walking": ([lucy, "--speed", "5", "-o", out], "--speed: 5.00 m/s on a 53.8 cm leg is a Froude "
                                 "number of 4.74, beyond walking"),
        "speed too slow": ([lucy, "--speed", "1e-9", "-o", out], "--speed: 1e-09 m/s is outside 0.01-10"),
        "speed too fast": ([lucy, "--speed", "1e9", "-o", out], "--speed: 1e+09 m/s is outside 0.01-10"),
        "too many frames": ([lucy, "--speed", "0.01", "--cycles", "100", "--fps", "1000", "-o", out],
                            "frames: 100 cycle(s) of "),
        "knee bent backwards": ([lucy, "--stance", "10/40", "-o", out], "--stance: the knee angle 40 deg is outside"),
        "stance not finite": ([lucy, "--stance", "nan/nan", "-o", out], "--stance: nan/nan: is not HIP/KNEE in degrees"),
        "hip beyond its limit": ([lucy, "--stance", "130/-140", "-o", out], "--stance: the hip angle 130 deg is outside"),
        "step too short": ([lucy, "--step", "1", "--spacing", "4", "-o", out], "--step: 1.00 cm is shorter than 5% of"),
    }


CASES = ["missing file", "unreadable mesh", "no bones", "invalid descriptor", "zero step", "negative spacing",
         "unreachable step", "stance too deep", "unwritable folder", "unknown format", "corrupt database",
         "database of another version", "bad stance", "bad number", "fps too low for the cycle", "fps out of range",
         "fps not a number", "too many cycles", "speed beyond walking", "speed too slow", "speed too fast",
         "too many frames", "knee bent backwards", "stance not finite",
         "hip beyond its limit", "step too short"]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, case):
    (tmp_path / "out").mkdir()
    argv, message = bad_cases(tmp_path)[case]
    code, out, err = run(argv)
    lines = [line for line in err.splitlines() if line.startswith("gaitexport: error: ")]
    assert code == 2 and len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err
    assert list((tmp_path / "out").iterdir()) == []


def test_sweep_grid_csv_and_plot(tmp_path):
    code, out, err = run(["sweep", str(FIXTURES / "lucy.glb"), "--step", "30:90:30", "--spacing", "2,8",
                          "-o", str(tmp_path / "lucy_sweep"), "--jobs", "2"])
    assert code == 0, err
    import csv

    rows = list(csv.DictReader((tmp_path / "lucy_sweep.csv").open()))
    assert [(float(r["step_cm"]), float(r["spacing_cm"])) for r in rows] == [(30, 2), (30, 8), (60, 2), (60, 8), (90, 2), (90, 8)]
    feasible = {float(r["step_cm"]): r["feasible"] == "True" for r in rows}
    assert feasible[30] and not feasible[90]
    infeasible = next(r for r in rows if r["feasible"] == "False")
    assert "beyond the leg's reach" in infeasible["reason"] and "largest feasible step" in infeasible["reason"]
    ok = next(r for r in rows if r["feasible"] == "True")
    assert float(ok["ik_max_error_mm"]) <= 0.1 and ok["chosen_x"] and float(ok["range_knee_angle_r_deg"]) > 10
    assert (tmp_path / "lucy_sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert "6 hypotheses for lucy" in out


@pytest.mark.parametrize("argv, message", [
    (["--step", "30:20:5", "--spacing", "4"], "--step: 30:20:5 is not START:STOP:INCREMENT"),
    (["--step", "30", "--spacing", "x"], "--spacing: x is not START:STOP:INCREMENT"),
    (["--step", "30:40:1e-300", "--spacing", "4"], "--step: 30:40:1e-300 holds 1e+301 values, more than 1000000"),
    (["--step", "nan:40:1", "--spacing", "4"], "--step: nan:40:1 is not START:STOP:INCREMENT (finite"),
    (["--step", "30", "--spacing", "inf"], "--spacing: inf is not START:STOP:INCREMENT (finite"),
    (["--step", "30:40:0", "--spacing", "4"], "--step: 30:40:0 is not START:STOP:INCREMENT"),
    (["--step", "30", "--spacing", "4", "--jobs", "0"], "--jobs: 0 is not positive"),
])
def test_sweep_bad_options(tmp_path, argv, message):
    code, _, err = run(["sweep", str(FIXTURES / "lucy.json"), *argv, "-o", str(tmp_path / "s")])
    assert code == 2 and message in err and not list(tmp_path.iterdir())


def test_reproduce_a_blended_walk_from_its_record(tmp_path):
    """The retargeting settings travel in the record: a walk blended from 3 walks per axis reruns
    to the same angles."""
    code, _, err = run([str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "--blend", "3",
                        "-o", str(tmp_path / "blended"), "--format", "glb"])
    assert code == 0, err
    record, _ = read_record(tmp_path / "blended.glb")
    assert record["retargeting"] == {"blend": 3, "placement": "segments"}
    assert len(record["chosen"]["x"]["blend"]) == 3
    code, out, err = run(["reproduce", str(tmp_path / "blended.glb"), "-o", str(tmp_path / "again"), "--format", "glb"])
    assert code == 0 and "joint angles equal to the archived ones" in out, err


def test_implausible_walks_are_warned_of_with_their_figures(tmp_path):
    out = str(tmp_path / "walk")
    lucy = str(FIXTURES / "lucy.json")
    code, _, err = run([lucy, "--step", "35", "--spacing", "4", "--speed", "1.5", "--fps", "60", "-o", out])
    warnings = [line for line in err.splitlines() if line.startswith("gaitexport: warning: ")]
    assert code == 0
    assert any("cycle is" in w and "shorter than any measured walk of the database" in w for w in warnings), err
    assert any("the USD is written at 60 fps; Blender plays a USD at its scene's 24 fps" in w for w in warnings), err
    code, stdout, err = run([lucy, "--step", "35", "--spacing", "4", "--speed", "1.5", "--fps", "60", "-o", out,
                             "--json"])
    report = json.loads(stdout)
    assert code == 0 and len(report["warnings"]) == len(warnings) and not err.strip()
    assert sorted(report["replaced"]) == sorted(report["outputs"])  # the second run replaced the first's


def test_verbose_prints_the_time_of_each_stage(tmp_path):
    code, out, err = run([str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "-v",
                          "-o", str(tmp_path / "walk")])
    stages = [line.split(": ")[1] for line in err.splitlines() if line.endswith(" s") and line.startswith("gaitexport: ")]
    assert code == 0 and stages == ["target", "database", "walk and assets"]
    assert "wrote    " in out and "replaced" not in out


def test_the_report_names_the_models_meshes_in_one_line_and_what_was_replaced(tmp_path):
    """The .osim's 9 meshes in Geometry/: one line of the report (each in --json), and, written again,
    reported replaced with the model."""
    argv = [str(FIXTURES / "man1.json"), "--format", "osim", "-o", str(tmp_path / "m")]
    code, out, _ = run(argv)
    lines = [line for line in out.splitlines() if line.startswith(("wrote", "replaced"))]
    assert code == 0 and lines == [f"wrote    {tmp_path / 'm.osim'}", f"wrote    {tmp_path / 'm_events.sto'}",
                                   f"wrote    {tmp_path / 'Geometry'}/ (9 meshes of the OpenSim model)"]
    code, out, _ = run([*argv, "--json"])
    report = json.loads(out)
    assert code == 0 and len(report["outputs"]) == 11 and sorted(report["replaced"]) == sorted(report["outputs"])


def test_a_stance_given_is_recorded_and_reported_as_given_not_as_the_default(tmp_path):
    """man1.json gives no rest stance (the database's normal one is its default): with --stance 30/-60 the report
    and the record of both assets say the stance was given, 30 / -60 deg, and no longer call it the default."""
    code, out, _ = run([str(FIXTURES / "man1.json"), "--stance", "30/-60", "--step", "50", "--format", "usda,glb",
                        "-o", str(tmp_path / "bent")])
    assert code == 0
    assert "         given:   rest_stance = 30 / -60 deg (--stance)" in out.splitlines()
    assert STANCE_DEFAULT_NOTE not in out and "9.2 / -18.5" not in out
    for asset in ("bent.usda", "bent.glb"):
        record, _ = read_record(tmp_path / asset)
        assert record["target"]["given"] == ["rest_stance = 30 / -60 deg (--stance)"], asset
        assert not [d for d in record["target"]["defaults"] if d.startswith("rest_stance")], asset
        assert record["hypotheses"]["rest_stance_deg"] == {"hip": 30.0, "knee": -60.0}
        assert record["target"]["descriptor"]["rest_stance"] == {"hip_deg": 30.0, "knee_deg": -60.0}
    code, out, _ = run([str(FIXTURES / "man1.json"), "--step", "50", "--format", "usda", "-o", str(tmp_path / "rest")])
    assert code == 0 and f"default: {STANCE_DEFAULT_NOTE}" in out  # without it, as before
    assert read_record(tmp_path / "rest.usda")[0]["target"]["given"] == []
