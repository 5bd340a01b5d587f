"""The stance axis and the timing on the default database: stance classes from measured angles,
timing measured or nominal per walk, the z axis of bent hypotheses from walks that are not normal,
dynamic similarity for Lucy, and the machine-readable outputs."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from test_target import FIXTURES

from gaitexport.cli.main import main
from gaitexport.database.build import stance_class
from gaitexport.database.document import load_database
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import retarget
from gaitexport.model.poulaine import loop_swing_lift
from gaitexport.studies.validate import MIN_NON_NORMAL_Z_WEIGHT, STANCE_CHECKS_DEG, non_normal_z_weight
from gaitexport.targets.descriptor import load_descriptor

DATABASE = load_database()
WALKS = {w.id: w for w in DATABASE.walks}
MAN = load_descriptor(FIXTURES / "man1.json").skeleton


def test_non_normal_walks_from_nine_subjects():
    """At least 20 walks that are not normal, from at least 9 subjects (the tutorial's crouch cycles each
    their own, as the database counts them) and at least 6 persons without them (the KU Leuven children,
    HDM05's actors, predictcpgait's child)."""
    bent = [w for w in DATABASE.walks if w.record["stance_class"] != "normal"]
    assert len(bent) >= 20
    assert len({w.subject for w in bent}) >= 9
    assert len({w.subject for w in bent if not w.source.startswith("opensim-models/")}) >= 6
    assert {w.subject for w in DATABASE.walks if w.source.startswith("predictcpgait/")} == {"cp_child1"}
    for walk in DATABASE.walks:  # the class is the measured knee's, never the source's name
        assert walk.record["stance_class"] == stance_class(walk.record["parameters"]["mid_stance_knee_rad"])


def test_timing_measured_or_nominal():
    nominal = {w.id for w in DATABASE.walks if w.timing == "nominal"}
    assert nominal == {w.id for w in DATABASE.walks if w.source.startswith("opensim-models/")}
    for walk in DATABASE.walks:
        assert walk.record["timing"]["speed_from"]
    for walk in DATABASE.walks:  # nominal tables are exactly 1.000 s
        if walk.timing == "nominal":
            assert walk.duration == pytest.approx(1.0, abs=0.011)
    cp = [w for w in DATABASE.walks if w.subject == "cp_child1"]
    # The recorded root translation: 0.93-1.12 m per cycle over 0.99-1.05 s (pelvis_tx of the tables).
    assert cp and all(w.timing == "measured" and 0.85 < w.speed < 1.15 for w in cp)
    sneaks = [w for w in DATABASE.walks if "/HDM_" in w.source]
    assert sneaks and all(w.timing == "measured" and 0.3 < w.speed < 1.0 for w in sneaks)


@pytest.mark.parametrize(("hip", "knee"), STANCE_CHECKS_DEG)
def test_bent_hypotheses_take_their_z_axis_from_bent_walks(hip, knee):
    skeleton = MAN.with_rest(np.radians(hip), np.radians(knee))
    assert non_normal_z_weight(DATABASE, skeleton) >= MIN_NON_NORMAL_Z_WEIGHT
    leg = skeleton.leg_length
    result = retarget(DATABASE, skeleton, Hypotheses(step=0.6 * leg, spacing=0.1 * leg), check_reach=False)
    donors = result.chosen["z"]["donors"]
    assert sum(d["weight"] for d in donors) == pytest.approx(1.0, abs=1e-12)
    assert result.chosen["z"]["effective_donors"] == pytest.approx(1 / sum(d["weight"] ** 2 for d in donors))
    lifts = [loop_swing_lift(WALKS[d["walk"]].loop) * leg / WALKS[d["walk"]].leg_length
             for d in donors if d["stance_class"] != "normal"]
    assert min(lifts) <= loop_swing_lift(result.loop_left) <= max(lifts)


def test_normal_stance_takes_normal_walks():
    skeleton = MAN.with_rest(np.radians(10.0), np.radians(-22.0))
    assert non_normal_z_weight(DATABASE, skeleton) < 0.05


def test_nearest_walk_stays_available():
    result = retarget(DATABASE, MAN, Hypotheses(step=0.5, spacing=0.08), blend=1, check_reach=False)
    for axis in "xyz":
        assert result.chosen[axis]["effective_donors"] == 1.0 and len(result.chosen[axis]["donors"]) == 1


def test_lucy_default_speed_and_donors_in_the_report(tmp_path):
    """Lucy (A.L. 288-1): 0.6-1.3 m/s (Sellers et al. 2005)."""
    out = io.StringIO()
    assert main([str(FIXTURES / "lucy.glb"), "--json", "-o", str(tmp_path / "lucy"), "--format", "csv"],
                out=out, err=io.StringIO()) == 0
    report = json.loads(out.getvalue())
    assert 0.6 <= report["hypotheses"]["speed_m_s"] <= 1.3
    timed = {w.id for w in DATABASE.pool.timed}
    assert report["hypotheses"]["speed_from"] and set(report["hypotheses"]["speed_from"]) <= timed
    assert report["hypotheses"]["speed_from"][0] in report["timing"]["how"]
    for axis in "xyz":
        chosen = report["chosen"][axis]
        assert {"walk", "subject", "stance_class", "distance_m", "donors", "effective_donors"} <= set(chosen)
        assert sum(d["weight"] for d in chosen["donors"]) == pytest.approx(1.0, abs=1e-9)
        assert 1.0 <= chosen["effective_donors"] <= len(chosen["donors"]) + 1e-9


def test_db_info_json_timing_and_classes():
    out = io.StringIO()
    assert main(["db", "info", "--json"], out=out, err=io.StringIO()) == 0
    info = json.loads(out.getvalue())
    assert {w["timing"] for w in info["walks"]} == {"measured", "nominal"}
    assert sum(info["stance_classes"].values()) == len(info["walks"]) and info["stance_classes"]["intermediate"] >= 15
    text = io.StringIO()
    assert main(["db", "info"], out=text, err=io.StringIO()) == 0
    assert "stance classes (the knee's least flexion through mid-stance): normal" in text.getvalue()


@pytest.mark.parametrize("mode", [[], ["--lowo"], ["--loso"]])
def test_validate_json_by_class(mode):
    out = io.StringIO()
    assert main(["validate", *mode, "--json"], out=out, err=io.StringIO()) == 0
    summary = json.loads(out.getvalue())
    assert {"mode", "database", "walks", "mean_cm", "per_axis_cm", "sd_cm", "sd_per_axis_cm", "example"} <= set(summary)
    assert set(summary["by_class"]) <= {"normal", "intermediate", "bent"} and "intermediate" in summary["by_class"]
    for entry in summary["by_class"].values():
        assert {"mean_cm", "sd_cm", "walks", "worst_cm", "worst_walk"} <= set(entry)
        assert entry["worst_cm"] >= entry["mean_cm"] > 0
    assert sum(e["walks"] for e in summary["by_class"].values()) == summary["walks"]
    measured = [w for w in summary["per_walk"] if w["speed_measured_m_s"] is not None]
    assert len(measured) == len(DATABASE.pool.timed)
