"""``gaitexport validate``: another database's walks rebuilt from the reference (``--test``), the reach
check's refusals, the duration the contact plan gives at a walk's measured speed, and the rebuilt walks'
angles against their own."""

from __future__ import annotations

import functools
import io
import json

import numpy as np
import pytest

from gaitexport.capture.angles import ANGLE_SAMPLES
from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.database.walks import Database, WalkList
from gaitexport.method.contacts import planned_leg_angles
from gaitexport.studies.validate import JOINTS, validate

from paths import DATA

DATABASE = load_database()
real_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"the real captures are not at {DATA}")


def _json(*argv: str) -> dict:
    out, err = io.StringIO(), io.StringIO()
    assert main(["validate", *argv, "--json"], out=out, err=err) == 0, err.getvalue()
    return json.loads(out.getvalue())


@functools.cache
def _loso() -> dict:
    return _json("--loso")


def _built(tmp_path_factory, name: str, *paths: str):
    """A database built by ``db build`` from captures under ../shared/data, written once per session."""
    path = tmp_path_factory.getbasetemp() / f"{name}.json"
    if not path.exists():
        err = io.StringIO()
        assert main(["db", "build", *(str(DATA / p) for p in paths), "-q", "-o", str(path)], out=io.StringIO(),
                    err=err) == 0, err.getvalue()
    return path


@real_data
def test_a_subject_built_again_from_its_own_file_is_rebuilt_as_leave_one_subject_out_rebuilds_it(tmp_path_factory):
    """``--test`` leaves out the reference's walks of a subject of the same name: a database made again
    from HC002D's own file gives, walk by walk, the figures ``--loso`` gives that subject's walks."""
    test = _json("--test", str(_built(tmp_path_factory, "hc002d", "biomechzoo/HC002D/Straight")))
    loso = {w["walk"]: w for w in _loso()["per_walk"]}
    assert test["mode"] == "test" and test["reference_walks_left_out"] == 3 and test["walks"] == 3
    for walk in test["per_walk"]:
        assert walk == loso[walk["walk"]]


HELD_OUT = ("biomechzoo/HC030A/Straight", "biomechzoo/HC030A/Turn", "biomechzoo/HC036A/Turn", "predsim-cp/bcn_cp2")
"""The captures of ../shared/data the default database never held, kept as its test set: HC030A (a child
whose only straight cycle turns 7.9 deg and was rejected), biomechZoo's turn trials (their straight cycles
before the turn), and bcn_cp2, the borderline child with cerebral palsy left out of the default database."""


@real_data
def test_captures_the_default_database_never_held_rebuilt_from_it(tmp_path_factory):
    """The test set (:data:`HELD_OUT`: 10 walks of 2 people, all normal by the knee at mid-stance) rebuilt
    from the default database: 3.51 cm (x 5.42, y 3.25, z 1.87), against the issue's 1.5; all within reach
    at their own hypotheses, the speed by default 0.94 of the measured (SD 0.13), the duration at the
    measured speed 1.03."""
    report = _json("--test", str(_built(tmp_path_factory, "held_out", *HELD_OUT)))
    assert report["walks"] == 10 and report["reference_walks_left_out"] == 0 and report["refused"] == 0
    assert {"mean_cm", "per_axis_cm", "by_class", "per_walk", "angles_deg", "speed", "duration"} <= report.keys()
    assert report["mean_cm"] == pytest.approx(3.51, abs=0.02)
    assert report["per_axis_cm"] == pytest.approx({"x": 5.42, "y": 3.25, "z": 1.87}, abs=0.02)
    assert set(report["by_class"]) == {"normal"} and report["by_class"]["normal"]["walks"] == 10
    assert report["speed"]["walks"] == 10 and report["speed"]["mean_ratio"] == pytest.approx(0.94, abs=0.01)
    assert report["speed"]["ratio_sd"] == pytest.approx(0.13, abs=0.01)
    assert report["duration"]["mean_ratio"] == pytest.approx(1.03, abs=0.01)


def test_leave_one_subject_out_refuses_no_walk_at_its_own_hypotheses():
    """Before the pelvis could drop, the reach check refused 13 of the 79 walks of database version 3
    (validation never saw it: it rebuilt them without the check); now none of the 125, 10 lowered, the
    deepest drop 1.00 cm (HC036A10-L127)."""
    report = _loso()
    assert report["refused"] == 0 and not any(w["refused"] for w in report["per_walk"])
    assert report["largest_pelvis_drop_cm"] == pytest.approx(1.00, abs=0.02)
    dropped = [w for w in report["per_walk"] if w["pelvis_drop_cm"] > 0]
    assert len(dropped) == 10 and max(dropped, key=lambda w: w["pelvis_drop_cm"])["walk"] == "HC036A10-L127"


def test_the_duration_the_planted_feet_give_at_the_measured_speed():
    """The contact plan's stride over each timed walk's measured speed, over its measured duration, the
    walk rebuilt from the other subjects: 1.013 on average over the 118 timed walks (SD 0.113; the issue's
    target: within 0.05 of 1), every one planned."""
    report = _loso()
    assert report["duration"]["walks"] == 118
    assert report["duration"]["mean_ratio"] == pytest.approx(1.013, abs=0.005) and abs(report["duration"]["mean_ratio"] - 1) <= 0.05
    assert report["duration"]["ratio_sd"] == pytest.approx(0.113, abs=0.01)
    ratios = [w["duration_ratio"] for w in report["per_walk"] if w["speed_measured_m_s"] is not None]
    assert np.mean(ratios) == pytest.approx(report["duration"]["mean_ratio"], abs=1e-12)
    assert all(w["duration_ratio"] is None for w in report["per_walk"] if w["speed_measured_m_s"] is None)
    assert report["unplanned"] == 0


def test_the_speed_by_default_against_the_measured_one():
    """Generated (dynamic similarity, donors nearest in stance and step) over measured, over the 118 timed
    walks rebuilt by subject: 1.020 on average, SD 0.278 (on the 72 of database version 3: 1.040, SD
    0.296; the stance-matched duration and the x axis's stride per step gave 1.095, SD 0.304). The SD
    stays above the issue's 0.15: the sneaking adults of HDM05 walk at half the speed of walkers of their
    stance and step (their 7 ratios 1.45-2.30; the other 111 walks 0.96, SD 0.15)."""
    report = _loso()
    speed = report["speed"]
    assert speed["walks"] == 118
    assert speed["mean_ratio"] == pytest.approx(1.020, abs=0.005) and abs(speed["mean_ratio"] - 1) <= 0.05
    assert speed["ratio_sd"] == pytest.approx(0.278, abs=0.01)
    ratios = {w["walk"]: w["speed_generated_m_s"] / w["speed_measured_m_s"] for w in report["per_walk"]
              if w["speed_measured_m_s"] is not None}
    sneaking = [r for walk, r in ratios.items() if walk.startswith("HDM")]
    others = [r for walk, r in ratios.items() if not walk.startswith("HDM")]
    assert len(sneaking) == 7 and min(sneaking) == pytest.approx(1.45, abs=0.01) and max(sneaking) == pytest.approx(2.30, abs=0.01)
    assert np.mean(others) == pytest.approx(0.96, abs=0.01) and np.std(others) == pytest.approx(0.15, abs=0.01)


def test_validate_text_names_the_speed_duration_and_reach_figures():
    out = io.StringIO()
    assert main(["validate", "--loso"], out=out, err=io.StringIO()) == 0
    text = out.getvalue()
    assert "generated / measured 1.020, SD 0.278" in text
    assert "cycle duration at the measured speed over the measured one, over 118 walks: 1.013, SD 0.113" in text
    assert "reach check: 0 of 125 walks refused at their own hypotheses" in text
    header = next(line for line in text.splitlines() if line.startswith("walk "))
    assert header.split()[-4:] == ["ratio", "hip", "knee", "ankle"]


# The angles: a copy of the default database with each walk's own sagittal angles read from its file.


def _c3d_angles(record: dict) -> dict | None:
    """A walk's own Plug-in Gait angles (hip, knee, ankle: the x component of its side's ``HipAngles``,
    ``KneeAngles``, ``AnkleAngles``; clinical signs), radians, at :data:`ANGLE_SAMPLES` points from its
    recorded foot strike over one cycle; None when the file has none or the cycle runs past its end."""
    import ezc3d

    provenance = record["provenance"]
    c3d = ezc3d.c3d(str(DATA / provenance["source"]))
    labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
    letter = "L" if record["side"] == "left" else "R"
    names = {joint: f"{letter}{joint.capitalize()}Angles" for joint in JOINTS}
    if not set(names.values()) <= set(labels):
        return None
    first = c3d["header"]["points"]["first_frame"] + 1  # the walks' frames are the file's frame numbers
    start, stop = provenance["frames"][0] - first, provenance["frames"][1] - first
    strike = start + record["parameters"]["foot_strike_phase"] * (stop - start)
    where = strike + np.linspace(0.0, 1.0, ANGLE_SAMPLES) * (stop - start)
    points = c3d["data"]["points"]
    if where[-1] > points.shape[2] - 1:
        return None
    angles = {f"{joint}_rad": np.radians(np.interp(where, np.arange(points.shape[2]),
                                                   points[0, labels.index(name)])).tolist()
              for joint, name in names.items()}
    return {**angles, "source": f"{provenance['source']}: {', '.join(names.values())}"}


@functools.cache
def _with_angles() -> Database:
    """The default database, in memory, with ``angles`` for its walks whose files record their foot
    strikes and carry Plug-in Gait's angles (biomechZoo's and gaitalytics' C3D: 39 walks, all normal)."""
    records = [json.loads(json.dumps(record, default=lambda a: a.tolist())) for record in DATABASE.walks.records]
    for record in records:
        record.pop("angles", None)  # the database's own, from the joint centres: compared in their own test
        if record["parameters"]["events_from_file"] and record["provenance"]["source"].endswith(".c3d"):
            angles = _c3d_angles(record)
            if angles is not None:
                record["angles"] = angles
    return Database(DATABASE.path, {**DATABASE.document, "walks": records}, WalkList(records), DATABASE.speed_profile)


@real_data
def test_the_rebuilt_walks_angles_against_their_own():
    """Leave-one-subject-out on the 38 walks whose files carry Plug-in Gait's own angles (children and
    adults, 36 normal, 2 of SI02's treadmill cycles intermediate; all planned): RMS hip 7.2, knee 9.7,
    ankle 7.5 deg (the issue's aim: 5 on normal walks; normal 7.3, 9.8, 7.5). Rebuilt with themselves in
    the database (self-coherent) they are off by 6.4, 9.2 and 5.7 deg: the comparison is as much one of
    timing (the generated strike against the recorded one) as of shape."""
    database = _with_angles()
    assert sum("angles" in record for record in database.walks.records) == 38  # of 43 with recorded events
    loso = validate(database, leave_one_subject_out=True).table()
    assert loso["angle_walks"] == 38 and loso["by_class"]["normal"]["angle_walks"] == 36
    assert loso["angles_deg"] == pytest.approx({"hip": 7.2, "knee": 9.7, "ankle": 7.5}, abs=0.2)
    assert loso["by_class"]["normal"]["angles_deg"] == pytest.approx({"hip": 7.3, "knee": 9.8, "ankle": 7.5}, abs=0.2)
    assert loso["by_class"]["bent"]["angles_deg"] == dict.fromkeys(JOINTS)  # no walk of theirs has them
    self_coherent = validate(database).table()
    assert self_coherent["angles_deg"] == pytest.approx({"hip": 6.4, "knee": 9.2, "ankle": 5.7}, abs=0.2)


def test_the_rebuilt_walks_angles_against_the_database_s_own():
    """The default database's own angles (database version 4: every walk's, from its file's model outputs
    or coordinates where it has them, else its joint centres), leave-one-subject-out over all 125 walks:
    hip 8.3, knee 11.6, ankle 10.8 deg; normal 6.6, 10.9, 8.0; intermediate 10.1, 13.2, 12.6; bent 10.0,
    9.0, 19.0 (the issue's aim: 5 on normal walks, 8 on the others)."""
    loso = _loso()
    assert sum(w["angles_deg"] is not None for w in loso["per_walk"]) == 125 == loso["angle_walks"]
    expected = {"all": (8.3, 11.6, 10.8), "normal": (6.6, 10.9, 8.0), "intermediate": (10.1, 13.2, 12.6),
                "bent": (10.0, 9.0, 19.0)}
    for name, figures in expected.items():
        measured = loso["angles_deg"] if name == "all" else loso["by_class"][name]["angles_deg"]
        assert measured == pytest.approx(dict(zip(JOINTS, figures)), abs=0.2), name


@real_data
def test_the_angles_compared_are_the_same_curves(monkeypatch):
    """The comparison lines the two curves up: on the walks rebuilt with themselves, each walk's generated
    hip correlates with its own over the cycle (r at least 0.9) and its knee (at least 0.8, median
    0.92)."""
    from gaitexport.studies import validate as validation

    database = _with_angles()
    seen = []

    def kept(plans, walks):
        for plan, walk in zip(plans, walks):
            generated, measured = planned_leg_angles(plan, walk.side, ANGLE_SAMPLES), walk.record["angles"]
            seen.append([np.corrcoef(generated[k], measured[f"{joint}_rad"])[0, 1] for k, joint in enumerate(JOINTS[:2])])
        return original(plans, walks)

    original = validation._angle_errors
    monkeypatch.setattr(validation, "_angle_errors", kept)
    validate(database)
    correlation = np.array(seen)
    assert len(correlation) == 38 and correlation[:, 0].min() >= 0.9
    assert correlation[:, 1].min() >= 0.8 and np.median(correlation[:, 1]) == pytest.approx(0.92, abs=0.01)


def test_a_test_database_that_is_not_one_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "lab.json").write_text("{}", encoding="utf-8")
    for path, problem in ((tmp_path / "lab.json", "format: not a gaitexport walk database"),
                          (tmp_path / "none.json", "no such file")):
        err = io.StringIO()
        assert main(["validate", "--test", str(path)], out=io.StringIO(), err=err) == 2
        assert err.getvalue().count("\n") == 1 and f"{path}: {problem}" in err.getvalue()


def test_without_the_plan_the_same_curves_speeds_and_reach_and_no_duration():
    planned, plain = _loso(), _json("--loso", "--no-plan")
    assert plain["duration"] == {"walks": 0} and all(w["duration_ratio"] is None for w in plain["per_walk"])
    for key in ("mean_cm", "per_axis_cm", "speed", "refused", "largest_pelvis_drop_cm"):
        assert plain[key] == planned[key], key
