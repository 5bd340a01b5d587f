"""The children with cerebral palsy of the default database: predictcpgait's one-stride tables (5 of 7
kept), the KU Leuven children's .mot trials of several cycles, and the stance classes measured by the
knee at mid-stance on real walks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture import ReadOptions, read_trial
from gaitexport.capture.cycles import MAX_STRIDE_GAP, extract_cycles
from gaitexport.capture.labels import builtin_maps
from gaitexport.capture.mot import mot_trial, read_osim_skeleton, subject_of
from gaitexport.database.build import MID_STANCE, STANCE_CLASSES, mid_stance_knee, stance_class
from gaitexport.database.document import load_database

from paths import DATA

GAIT2392 = DATA / "opensim-models" / "gait2392_millard2012muscle.osim"
PREDICT = DATA / "predictcpgait" / "cycles_gait2392"
SMALLL = DATA / "predsim-cp" / "smalll_cp"
REAL = pytest.mark.skipif(not PREDICT.is_dir() or not SMALLL.is_dir(), reason=f"the CP captures are not in {DATA}")


@pytest.fixture(scope="module")
def gait2392():
    return read_osim_skeleton(GAIT2392)


@REAL
def test_predictcpgait_tables_are_strides_of_their_named_side_five_of_seven_kept(gait2392):
    """Each table is one measured stride of the side its name gives, foot strike to foot strike: one cycle of
    that side, rotated to start at point 1, whose foot strike is the table's end; the other side is not cut.
    Kept when the ankle lands within MAX_STRIDE_GAP (6.5 cm: the KU Leuven children's strides' 90th
    percentile) of where the stride started: 2.7-5.2 cm for five, 11.6 and 11.7 cm for l_cycle1 and 3."""
    kept, refused = {}, {}
    for path in sorted(PREDICT.glob("*.mot")):
        trial = mot_trial(path, gait2392)
        assert not trial.periodic and trial.stride_side == ("left" if "_l_" in path.name else "right")
        cycles, rejections = extract_cycles(trial)
        assert {c.side for c in cycles} | {r.side for r in rejections} == {trial.stride_side}
        if cycles:
            (cycle,) = cycles
            end = trial.n_frames - 1
            assert cycle.foot_strike == pytest.approx((end - cycle.samples[0]) / (len(cycle.samples) - 1), abs=1e-12)
            assert cycle.samples[0] > 0.5 * end and cycle.samples[-1] == cycle.samples[0]  # point 1 in the swing
            assert np.linalg.norm(cycle.poulaine[-1] - cycle.poulaine[0]) < 1e-9  # the opening spread
            assert cycle.timing["how"] == "measured" and 0.8 < cycle.speed < 1.2
            kept[path.stem] = cycle
        else:
            (rejection,) = rejections
            assert rejection.reason.startswith("the stride does not close at foot strike: the ankle's last sample is")
            refused[path.stem] = rejection.reason
    assert sorted(refused) == ["cp_child1_l_cycle1", "cp_child1_l_cycle3"]
    assert all(f"(relative to the pelvis; at most {100 * MAX_STRIDE_GAP:.1f} cm" in r for r in refused.values())
    assert len(kept) == 5


@REAL
def test_smalll_trials_are_cut_as_trials_of_one_child(gait2392):
    """31 coordinates, 100 Hz, several cycles each: ordinary trials (point 1 to point 1, the walking
    direction from pelvis_tx), the child's subject without the trial's number, the knee never straighter
    than 26 deg in stance (SOURCE.txt)."""
    assert subject_of(Path("CP_SMALLL_IK_pre_2.mot")) == "CP_SMALLL_IK_pre"
    cycles = []
    for path in sorted(SMALLL.glob("*.mot")):
        trial, extra = read_trial(path, ReadOptions(builtin_maps(), osim=GAIT2392))
        assert not trial.periodic and trial.stride_side is None and trial.forward is None
        assert extra["model"]["source"].endswith("gait2392_millard2012muscle.osim")
        found, _ = extract_cycles(trial)
        cycles += found
    assert len(cycles) >= 13 and {c.subject for c in cycles} == {"CP_SMALLL_IK_pre"}  # 13 (the others turn)
    assert all(0.95 < c.duration < 1.35 and 0.65 < c.speed < 1.2 for c in cycles)  # 0.69-1.09 m/s
    knees = [np.degrees(c.centre_angles["knee"]) for c in cycles]
    assert min(k.min() for k in knees) > 25.0


def test_stance_class_bounds():
    """Below 20 deg at mid-stance normal (the clinical definition of crouch: more than 20 throughout
    mid-stance), from 45 bent, intermediate between; mid-stance is 0.15-0.45 of the cycle after the strike."""
    assert STANCE_CLASSES == {"normal": (-180.0, 20.0), "intermediate": (20.0, 45.0), "bent": (45.0, 180.0)}
    assert MID_STANCE == (0.15, 0.45)
    for degrees, expected in ((-5.0, "normal"), (19.99, "normal"), (20.0, "intermediate"), (44.99, "intermediate"),
                              (45.0, "bent"), (80.0, "bent")):
        assert stance_class(np.radians(degrees)) == expected
    knee = np.full(101, 0.9)
    knee[15:46] = np.linspace(0.5, 0.3, 31)
    knee[14] = knee[46] = 0.0  # outside mid-stance: not counted
    assert mid_stance_knee({"angles": {"knee_rad": knee.tolist()}}, -1.0) == pytest.approx(0.3)
    assert mid_stance_knee({}, -0.4) == pytest.approx(0.4)  # no angles: the knee at point 3, flexion positive


DEFAULT = pytest.mark.skipif(not DATA.is_dir(), reason=f"the real captures are not at {DATA}")


@DEFAULT
def test_the_classes_of_real_walks():
    """HDM05 bk's walk 004 sneaks (31 deg at mid-stance): intermediate, no longer normal; the typically
    developing children normal; the crouching children and HDM05 dg bent or intermediate; each walk's class
    is its own knee's at mid-stance."""
    database = load_database()
    classes = {}
    for walk in database.walks:
        record = walk.record
        knee = record["parameters"]["mid_stance_knee_rad"]
        assert knee == pytest.approx(mid_stance_knee(record, record["parameters"]["knee_rad"]), abs=1e-8)
        assert record["stance_class"] == stance_class(knee)
        classes.setdefault(walk.subject, []).append(record["stance_class"])
    bk = next(w for w in database.walks if w.id.startswith("HDM_bk_sneak2StepsLStart_004"))
    assert bk.record["stance_class"] == "intermediate"
    assert 28 < np.degrees(bk.record["parameters"]["mid_stance_knee_rad"]) < 34
    assert all(set(v) == {"normal"} for s, v in classes.items() if s.startswith("HC"))
    assert set(classes["HDM_dg"]) == {"bent"} and set(classes["crouch1"]) == {"bent"}
    assert set(classes["cp_child1"]) <= {"intermediate", "bent"} and set(classes["CP_SMALLL_IK_pre"]) <= {
        "intermediate", "bent"}
