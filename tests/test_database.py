"""Building, writing, loading and checking walk databases; the db commands."""

from __future__ import annotations

import hashlib
import io
import json
import re

import numpy as np
import pytest

from gaitexport.cli.main import main
from gaitexport.database.build import build_database
from gaitexport.database.canonical import database_id
from gaitexport.database.document import database_bytes, load_database, write_database
from gaitexport.errors import DatabaseError, InputError

import walker
from paths import FIXTURES


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """A folder of walker captures in three formats, with a licence file, plus a broken file."""
    root = tmp_path_factory.mktemp("captures")
    lab = root / "lab"
    lab.mkdir()
    (lab / "LICENSE").write_text("MIT License\n\nPermission is hereby granted, free of charge, to any person\n")
    w = walker.walk()
    walker.write_c3d(lab / "anatomical.c3d", walker.markers(w, "anatomical"), subject="S1")
    walker.write_c3d(lab / "pig.c3d", walker.markers(w, "plug-in-gait"), processing=walker.pig_processing(),
                     subject="S2")
    walker.write_bvh(root / "walker.bvh", w)
    walker.write_osim(root / "walker.osim")
    walker.write_mot(root / "walker.mot")
    (root / "broken.c3d").write_bytes(b"not a c3d")
    return root


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    code = main(argv, out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def test_build_gives_every_walk_with_provenance(captures):
    document, reports = build_database([captures], name="walker")
    by_source = {r.source: r for r in reports}
    assert by_source["lab/anatomical.c3d"].walks >= 4 and by_source["lab/anatomical.c3d"].licence == "MIT"
    assert by_source["walker.mot"].walks == 2 and by_source["walker.bvh"].walks >= 4
    assert by_source["broken.c3d"].walks == 0 and "not a readable C3D" in by_source["broken.c3d"].error
    walk = next(w for w in document["walks"] if w["provenance"]["source"] == "lab/pig.c3d")
    assert walk["subject"] == "S2" and len(walk["provenance"]["sha256"]) == 64
    assert walk["parameters"]["leg_length_stated_m"] == pytest.approx(0.870 if walk["side"] == "left" else 0.880)
    leg = walk["parameters"]["leg_length_m"]
    side = walk["side"]
    assert leg == pytest.approx(getattr(walker.SKELETON, f"leg_{side}"), abs=1e-3)
    # The model is stored normalised by the leg length; the measured poulaine in metres.
    points = np.array(walk["model"]["points"]) * leg
    measured = np.array(walk["measured"]["poulaine_m"])
    np.testing.assert_allclose(points[1], measured[np.argmax(measured[1:-2, 0]) + 1], atol=0.02)
    assert walk["fit_rms_m"]["mean"] < 0.008
    mot_walk = next(w for w in document["walks"] if w["provenance"]["source"] == "walker.mot")
    assert mot_walk["provenance"]["model"]["source"] == "walker.osim"
    assert any(r["source"] == "broken.c3d" for r in document["rejected"])


def test_written_database_validates_and_reloads(captures, tmp_path):
    document, _ = build_database([captures], name="walker")
    path = write_database(document, tmp_path / "db.json")
    database = load_database(path)
    assert database.id == document["id"] and len(database.walks) == len(document["walks"])
    walk = database.walks[0]
    np.testing.assert_allclose(walk.loop.evaluate(walk.loop.phases) * walk.leg_length,
                               np.array(walk.record["model"]["points"]) * walk.leg_length, atol=1e-12)
    assert database.speed_profile.distance(np.array([1.0]))[0] == pytest.approx(1.0)


def test_building_twice_gives_the_same_id(captures):
    first, _ = build_database([captures], name="walker")
    second, _ = build_database([captures], name="walker")
    assert first["id"] == second["id"] and first == second


def test_corrupt_edited_or_foreign_databases_are_refused(captures, tmp_path):
    document, _ = build_database([captures], name="walker")
    path = write_database(document, tmp_path / "db.json")
    edited = json.loads(path.read_text())
    edited["walks"][0]["parameters"]["step_m"] += 0.01
    (tmp_path / "edited.json").write_text(json.dumps(edited))
    with pytest.raises(DatabaseError, match="id: the content does not match its hash"):
        load_database(tmp_path / "edited.json")
    edited["version"] = 5
    (tmp_path / "v5.json").write_text(json.dumps(edited))
    with pytest.raises(DatabaseError, match="version: version 5, this gaitexport reads 4"):
        load_database(tmp_path / "v5.json")
    (tmp_path / "cut.json").write_text(path.read_text()[:1000])
    with pytest.raises(DatabaseError, match="not valid JSON"):
        load_database(tmp_path / "cut.json")
    broken = json.loads(path.read_text())
    broken["walks"][0]["parameters"]["femur_m"] = -3
    (tmp_path / "schema.json").write_text(json.dumps(broken))
    with pytest.raises(DatabaseError, match=r"/walks/0/parameters/femur_m: -3 is less than 0.0001"):
        load_database(tmp_path / "schema.json")


def test_edited_database_with_a_recomputed_hash_is_checked_against_its_schema(captures, tmp_path):
    document, _ = build_database([captures], name="walker")
    del document["walks"][0]["model"]
    document["walks"][1]["measured"]["poulaine_m"] = [[0.0, 0.0]]
    (tmp_path / "forged.json").write_bytes(database_bytes(document))  # the id matches the edited content
    with pytest.raises(DatabaseError, match=r"forged.json: /walks/0: \"model\" is a required property"):
        load_database(tmp_path / "forged.json")


def _perturbed(value, rng, relative=1e-9):
    """``value`` with every float multiplied by 1 +/- ``relative`` (random signs); also the count."""
    if isinstance(value, float):
        return value * (1.0 + rng.choice([-relative, relative])), 1
    if isinstance(value, dict | list):
        items = [(key, _perturbed(item, rng, relative)) for key, item in
                 (value.items() if isinstance(value, dict) else enumerate(value))]
        count = sum(c for _, (_, c) in items)
        if isinstance(value, dict):
            return {key: v for key, (v, _) in items}, count
        return [v for _, (v, _) in items], count
    return value, 0


def test_database_id_ignores_differences_below_the_stated_resolutions(captures):
    """Floats that differ by 1e-9 relative (more than kernels differ between processors) give the same id."""
    document, _ = build_database([captures], name="walker")
    perturbed, floats = _perturbed(document, np.random.default_rng(0))
    assert floats > 5_000
    assert perturbed != document and database_id(perturbed) == document["id"]
    assert database_bytes(perturbed) == database_bytes(document)
    document["walks"][0]["parameters"]["step_m"] += 1e-6  # ten times the resolution of lengths
    assert database_id(document) != perturbed["id"]


def test_default_database_id_ignores_differences_below_the_stated_resolutions():
    document = load_database().document
    perturbed, floats = _perturbed(document, np.random.default_rng(1))
    assert floats > 30_000
    assert database_id(perturbed) == document["id"]


def test_database_file_is_its_canonical_content_after_id_and_generator(captures, tmp_path):
    document, _ = build_database([captures], name="walker")
    data = write_database(document, tmp_path / "db.json").read_bytes()
    head = b'{"id":"' + document["id"].encode() + b'","generator":"' + document["generator"].encode() + b'",'
    assert data.startswith(head) and data.endswith(b"}\n")
    content = b"{" + data[len(head):-1]
    assert hashlib.sha256(content).hexdigest() == document["id"]
    assert json.loads(data) == json.loads(content) | {"id": document["id"], "generator": document["generator"]}


def test_db_build_and_info_commands(captures, tmp_path):
    output = tmp_path / "walker_db.json"
    code, out, err = run(["db", "build", str(captures), "-o", str(output)])
    assert code == 0, err
    assert "broken.c3d" in err and "lab/anatomical.c3d" in out and "walks from" in out
    code, out, err = run(["db", "info", str(output), "--json"])
    summary = json.loads(out)
    assert code == 0 and summary["id"] == json.loads(output.read_text())["id"]
    row = summary["walks"][0]
    assert set(row) >= {"id", "subject", "side", "stance_class", "leg_length_cm", "step_cm", "spacing_cm",
                        "stance_height_cm", "hip_deg", "knee_deg", "speed_m_s", "fit_rms_cm", "source"}
    assert set(row["fit_rms_cm"]) == {"x", "y", "z", "mean"} and summary["asp_error_pct"] > 0
    assert {"source", "reason"} <= set(summary["rejected"][0])
    code, out, _ = run(["db", "info", str(output)])
    assert code == 0 and "fit RMS (cm)" in out and "paper: < 1.36 %" in out


def test_db_build_writes_the_columns_form_that_every_command_reads(captures, tmp_path):
    """``-o x.npz``: the same walks as ``-o x.json`` (db info's figures), its own id printed, and the
    main job and the validation run on it as on the JSON form."""
    for suffix in ("json", "npz"):
        code, out, err = run(["db", "build", str(captures), "-o", str(tmp_path / f"walker.{suffix}"), "-q"])
        assert code == 0, err
    infos = [json.loads(run(["db", "info", str(tmp_path / f"walker.{suffix}"), "--json"])[1]) for suffix in ("json", "npz")]
    assert infos[0]["walks"] == infos[1]["walks"] and infos[0]["rejected"] == infos[1]["rejected"]
    assert infos[1]["id"] == load_database(tmp_path / "walker.npz").id != infos[0]["id"]
    reports = []
    for suffix in ("json", "npz"):
        code, out, err = run([str(FIXTURES / "man1.json"), "--db", str(tmp_path / f"walker.{suffix}"), "--json", "-q",
                              "-o", str(tmp_path / f"walk_{suffix}"), "--format", "csv"])
        assert code == 0, err
        reports.append(json.loads(out))
    assert reports[0]["chosen"] == reports[1]["chosen"] and reports[0]["ik_max_error_mm"] == reports[1]["ik_max_error_mm"]
    assert (tmp_path / "walk_json.csv").read_bytes() == (tmp_path / "walk_npz.csv").read_bytes()
    tables = [json.loads(run(["validate", "--loso", "--json", "--db", str(tmp_path / f"walker.{suffix}")])[1])
              for suffix in ("json", "npz")]
    assert tables[0]["per_walk"] == tables[1]["per_walk"]


def test_db_build_with_nothing_usable_writes_nothing(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "bad.c3d").write_bytes(b"junk")
    output = tmp_path / "db.json"
    code, out, err = run(["db", "build", str(tmp_path / "in"), "-o", str(output)])
    assert code == 2 and not output.exists()
    assert err.strip().splitlines()[-1].startswith("gaitexport: error: ")
    assert "no walk could be built" in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["db", "build", "/no/such/folder", "-o", "x.json"], "error: /no/such/folder: no such file or folder"),
        (["db", "info", "/no/such/db.json"], "error: /no/such/db.json: no such file"),
        (["db", "frobnicate"], "invalid choice"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(argv, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(argv)
    lines = [line for line in err.splitlines() if line.startswith("gaitexport: error:")]
    assert code == 2 and len(lines) == 1 and message in lines[0]
    assert not (tmp_path / "x.json").exists()


def test_unwritable_output_folder(captures, tmp_path):
    code, _, err = run(["db", "build", str(captures), "-o", str(tmp_path / "missing" / "db.json")])
    assert code == 2 and "cannot write in" in err and "choose a folder that exists" in err


def test_capture_files_rejects_missing_paths(tmp_path):
    from gaitexport.database.build import capture_files

    with pytest.raises(InputError):
        capture_files([tmp_path / "nothing"])


def test_segment_lengths_are_per_subject_across_trials(tmp_path):
    """Two trials of one subject whose markers differ in scale by 4 %: both trials' walks get the
    median (here the mean) of the two measured legs."""
    w = walker.walk()
    marks = walker.markers(w, "model")
    walker.write_c3d(tmp_path / "a.c3d", marks, subject="S9")
    walker.write_c3d(tmp_path / "b.c3d", {k: v * 1.04 for k, v in marks.items()}, subject="S9")
    document, _ = build_database([tmp_path], name="s9")
    for side in ("left", "right"):
        legs = {w["parameters"]["leg_length_m"] for w in document["walks"] if w["side"] == side}
        assert len(legs) == 1
        assert legs.pop() == pytest.approx(1.02 * getattr(walker.SKELETON, f"leg_{side}"), abs=1e-4)


def test_db_build_keeps_the_good_files_and_strict_refuses_the_bad_one(captures, tmp_path):
    output = tmp_path / "db.json"
    code, _, err = run(["db", "build", str(captures), "-o", str(output), "-q"])
    document = json.loads(output.read_text())
    assert code == 0 and len(document["walks"]) >= 4
    broken = [r for r in document["rejected"] if r["source"] == "broken.c3d"]
    assert len(broken) == 1 and broken[0]["side"] is None and "not a readable C3D" in broken[0]["reason"]
    strict = tmp_path / "strict.json"
    code, _, err = run(["db", "build", str(captures), "-o", str(strict), "--strict"])
    lines = [line for line in err.splitlines() if line.startswith("gaitexport: error: ")]
    assert code == 2 and not strict.exists() and len(lines) == 1
    assert "broken.c3d" in lines[0] and "--strict: 1 file(s) failed, nothing written" in lines[0]


def test_a_database_with_an_overflowing_number_is_refused_by_its_schema(captures, tmp_path):
    document, _ = build_database([captures], name="walker")
    data = re.sub(rb'"step_m":[-0-9.e]+', b'"step_m":1e999', database_bytes(document), count=1)
    (tmp_path / "inf.json").write_bytes(data)
    with pytest.raises(DatabaseError, match=r"inf.json: /walks/0/parameters/step_m: "):
        load_database(tmp_path / "inf.json")


def test_an_angle_curve_beyond_its_bound_is_refused_naming_its_sample():
    """The angle curves' samples are bounded by whole numbers of radians (±4: a fractional bound costs a
    validator some 70 times more per sample, and a walk holds over 600 of them); a sample past it is
    refused with its JSON pointer."""
    import copy

    from gaitexport.errors import InputError
    from gaitexport.io.schema import check_document
    from gaitexport.resources import DEFAULT_DATABASE

    document = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
    check_document(document, "database", "default_database.json")
    edited = copy.deepcopy(document)
    edited["walks"][3]["angles"]["knee_rad"][50] = 4.5
    with pytest.raises(InputError, match=r"/walks/3/angles/knee_rad/50: 4\.5 is more than 4"):
        check_document(edited, "database", "default_database.json")


def test_the_shipped_default_is_known_by_its_id_and_only_its_load_skips_the_schema_check(tmp_path):
    """The embedded default's content passes the schema here, and its id (the hash of that content,
    recomputed) is the one pinned in the code; a process that loads it never imports the validator
    (its library and compiled schema hold about 11 MB), while the same file with one angle sample
    past its bound and its hash recomputed is still checked whole, and refused naming the sample."""
    import subprocess
    import sys

    from gaitexport.io.schema import check_document
    from gaitexport.resources import DEFAULT_DATABASE, DEFAULT_DATABASE_ID

    document = json.loads(DEFAULT_DATABASE.read_text(encoding="utf-8"))
    check_document(document, "database", "default_database.json")
    assert database_id(document) == document["id"] == DEFAULT_DATABASE_ID
    document["walks"][3]["angles"]["knee_rad"][50] = 4.5
    edited = tmp_path / "edited.json"
    edited.write_bytes(database_bytes(document))
    script = ("import sys\nfrom gaitexport.database.document import load_database\nfrom gaitexport.errors import DatabaseError\n"
              "load_database()\nprint('jsonschema_rs' in sys.modules)\n"
              f"try:\n    load_database({str(edited)!r})\nexcept DatabaseError as error:\n    print(error)\n")
    lines = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.splitlines()
    assert lines[0] == "False"
    assert "edited.json: /walks/3/angles/knee_rad/50: 4.5 is more than 4" in lines[1], lines
