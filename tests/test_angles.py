"""A walk's measured sagittal angles (``angles``: hip, knee, ankle) and arms (``arms``: shoulder, elbow),
101 points from the side's foot strike, against outside references: the walker's own angles, a .mot's
columns read by OpenSim's API, the C3D's model outputs read by ezc3d, the KU Leuven children's own
inverse kinematics, the AMC's rotations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture import ReadOptions, read_trial
from gaitexport.capture.angles import ANGLE_SAMPLES, at_samples
from gaitexport.capture.asf import read_amc, read_asf, skeleton_of
from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps
from gaitexport.capture.members import angles_members
from gaitexport.capture.mot import read_mot
from gaitexport.model.chain import DOF_NAMES

import walker
from paths import DATA

LABELS = builtin_maps()
GAIT2392 = DATA / "opensim-models" / "gait2392_millard2012muscle.osim"
REAL = pytest.mark.skipif(not DATA.is_dir(), reason=f"the real captures are not at {DATA}")


def members(path: Path, osim: Path | None = None) -> list[tuple[object, object, dict]]:
    """(trial, cycle, members) of every cycle of a capture file."""
    trial, _ = read_trial(path, ReadOptions(LABELS, osim=osim))
    cycles, _ = extract_cycles(trial)
    return [(trial, cycle, angles_members(cycle, trial)) for cycle in cycles]


def rms_deg(a, b) -> float:
    return float(np.degrees(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2))))


def test_from_the_walkers_joint_centres_and_from_its_foot_strike(tmp_path):
    """The walker's hip (pelvis_tilt + hip_flexion) and knee (-knee_angle), measured from its joint centres in
    the sagittal plane: within 1.5 deg RMS (its hip adduction, rotation and pelvis list and rotation tilt the
    thigh out of that plane); the curves start at the foot strike (the file's events)."""
    w = walker.walk()
    events = [e for side in ("left", "right") for e in walker.truth_events(w, side)]
    path = walker.write_c3d(tmp_path / "walker.c3d", walker.markers(w, "model"), events=events)
    trial = joint_centres(read_c3d(path), LABELS)
    cycles, _ = extract_cycles(trial)
    assert cycles and all(c.events_from_file for c in cycles)
    column = {name: k for k, name in enumerate(DOF_NAMES)}
    for cycle in cycles:
        found = angles_members(cycle, trial)["angles"]
        assert set(found) == {"hip_rad", "knee_rad", "source"}  # no foot markers, no ankle
        assert found["source"].startswith("hip, knee: joint centres (file LHJC/RHJC")
        s = cycle.side[0]
        phases = np.mod(cycle.foot_strike + np.linspace(0.0, 1.0, ANGLE_SAMPLES), 1.0)
        frames = cycle.samples[0] + phases * (len(cycle.samples) - 1)
        truth = np.array([np.interp(frames, np.arange(len(w.time)), w.angles[:, column[name]])
                          for name in ("pelvis_tilt", f"hip_flexion_{s}", f"knee_angle_{s}")])
        assert rms_deg(found["hip_rad"], truth[0] + truth[1]) < 1.5
        assert rms_deg(found["knee_rad"], -truth[2]) < 1.5
        assert found["knee_rad"][0] == found["knee_rad"][-1]  # 0 and 100 % of the cycle: the same instant


def test_at_samples_takes_whole_samples_and_interpolates_bridged_ones():
    values = np.array([0.0, 1.0, np.nan, 3.0, 4.0])
    got = at_samples(values, np.array([0.0, 1.0, 3.0, 3.5, np.nan, 9.0]))
    np.testing.assert_array_equal(got[:4], [0.0, 1.0, 3.0, 3.5])
    assert np.isnan(got[4:]).all()  # a bridged sample, a sample outside the trial


@REAL
def test_mot_angles_are_the_tables_columns_read_by_opensim():
    """The smalll child's 31-coordinate trial (several cycles, its arms locked at 0) and the tutorial's
    normal cycle: each walk's hip, knee and ankle are the columns OpenSim's own table reader gives, at the
    cycle's rows (1e-9 rad), signs converted (pelvis_tilt + hip_flexion, -knee_angle, ankle_angle)."""
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    for path in (DATA / "predsim-cp/smalll_cp/CP_SMALLL_IK_pre_1.mot", DATA / "opensim-models/normal.mot"):
        table = opensim.TimeSeriesTable(str(path))
        labels = list(table.getColumnLabels())
        column = {name: np.radians(table.getDependentColumn(name).to_numpy()) for name in labels}
        found = members(path, GAIT2392)
        assert found
        for _trial, cycle, member in found:
            assert "arms" not in member  # arm_flex and elbow_flex are locked (0 throughout) or absent
            s = cycle.side[0]
            rows = cycle.samples
            phases = np.mod(cycle.foot_strike + np.linspace(0.0, 1.0, ANGLE_SAMPLES), 1.0)
            grid = np.linspace(0.0, 1.0, len(rows))
            for name, reference in (("hip_rad", column["pelvis_tilt"] + column[f"hip_flexion_{s}"]),
                                    ("knee_rad", -column[f"knee_angle_{s}"]),
                                    ("ankle_rad", column[f"ankle_angle_{s}"])):
                expected = np.interp(phases, grid, reference[rows.astype(int)])
                np.testing.assert_allclose(member["angles"][name], expected, atol=1e-9)
            assert member["angles"]["source"].startswith("hip, knee, ankle: the .mot's coordinates")


@REAL
def test_c3d_angles_are_the_files_model_outputs_read_by_ezc3d_and_agree_with_the_joint_centres():
    """biomechZoo and gaitalytics files: hip = HipAngles - PelvisAngles, knee, ankle (the first components,
    as ezc3d reads them) at the cycle's frames (1e-6 rad: float32 degrees); and measured without them,
    from the file's joint centres in the sagittal plane: hip and knee within 2 deg RMS of them (1.9
    measured on HC040A14's knee), the ankle's shape (its mean removed: the zeros differ) within 2.5."""
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d (pip ezc3d) is not installed")
    for relative in ("gaitalytics/test_small.c3d", "biomechzoo/HC040A/Straight/HC040A14.c3d"):
        document = ezc3d.c3d(str(DATA / relative))
        labels = [label.strip() for label in document["parameters"]["POINT"]["LABELS"]["value"]]
        points = document["data"]["points"]

        def first(label, points=points, labels=labels):
            return np.radians(points[0, labels.index(label), :])

        for trial, cycle, member in members(DATA / relative):
            s = cycle.side[0].upper()
            frames = cycle.samples.astype(int)
            phases = np.mod(cycle.foot_strike + np.linspace(0.0, 1.0, ANGLE_SAMPLES), 1.0)
            grid = np.linspace(0.0, 1.0, len(frames))
            for name, reference in (("hip_rad", first(f"{s}HipAngles") - first(f"{s}PelvisAngles")),
                                    ("knee_rad", first(f"{s}KneeAngles")), ("ankle_rad", first(f"{s}AnkleAngles"))):
                np.testing.assert_allclose(member["angles"][name], np.interp(phases, grid, reference[frames]), atol=1e-6)
            signals, trial.signals = trial.signals, {}
            centres = angles_members(cycle, trial)["angles"]
            trial.signals = signals
            assert centres["source"].startswith("hip, knee, ankle: joint centres")
            assert rms_deg(centres["hip_rad"], member["angles"]["hip_rad"]) < 2.0
            assert rms_deg(centres["knee_rad"], member["angles"]["knee_rad"]) < 2.0
            difference = np.asarray(centres["ankle_rad"]) - member["angles"]["ankle_rad"]
            assert np.degrees(np.std(difference)) < 2.5


@REAL
def test_trc_angles_against_the_childrens_own_inverse_kinematics():
    """The KU Leuven children's trials 10 and 11 against the workshop's own 2D inverse kinematics of one
    cycle per side (its .mot beside them): bcn_cp2, whose medial knee markers are seen, within 2 deg RMS at
    the knee (0.8-1.5 measured) and 3 at the hip (1.7-2.2); bcn_cp1, whose knee centre is its lateral
    marker moved by an estimated width, within 8 at the knee (3.6-7.3 measured) and 9 at the hip (2.6-7.8)."""
    bounds = {"bcn_cp1": (9.0, 8.0), "bcn_cp2": (3.0, 2.0)}
    for person, trial_name in (("bcn_cp1", "CP4_T0_10"), ("bcn_cp2", "CP16_T0_11")):
        found = members(DATA / "predsim-cp" / person / f"{trial_name}_gapFilled.trc")
        compared = 0
        for s in ("L", "R"):
            time, columns, _ = read_mot(DATA / "predsim-cp" / person / f"{trial_name}_{s}_IK.mot")
            rows = np.round(time * 100).astype(int)  # the .trc's frame (from 0) at each time
            reference = {"hip": columns["pelvis_tilt"] + columns[f"hip_flexion_{s.lower()}"],
                         "knee": -columns[f"knee_angle_{s.lower()}"]}
            for _trial, cycle, _ in found:
                if cycle.side[0].upper() != s:
                    continue
                common, ours, theirs = np.intersect1d(cycle.samples.astype(int), rows, return_indices=True)
                if len(common) < 30:
                    continue
                compared += 1
                for joint, bound in zip(("hip", "knee"), bounds[person]):
                    assert rms_deg(cycle.centre_angles[joint][ours], reference[joint][theirs]) < bound, (person, s)
        assert compared >= 3


@REAL
def test_hdm05_arms_and_knees_are_the_amc_rotations():
    """The ASF skeleton's elbow (the radius's one rotation, rx) and knee (the tibia's rx): the elbow measured
    from the bones' positions is the AMC's rx to 0.001 deg (the radius's rest direction is 0.24 deg off the
    humerus's); the knee in the sagittal plane within 1.5 deg RMS
    of it (0.9-1.1 measured). Every HDM05 walk has arms; its ankle is 0 at the skeleton's rest pose."""
    for amc in sorted((DATA / "hdm05-sneak").glob("HDM_bk_*")):
        skeleton = read_asf(skeleton_of(amc))
        values = read_amc(amc, skeleton, ["lradius", "ltibia", "rradius", "rtibia"])
        for _trial, cycle, member in members(amc):
            s = cycle.side[0]
            known = np.isfinite(cycle.samples)
            frames = cycle.samples[known].astype(int)
            radius, tibia = (values[frames, ["lradius", "ltibia", "rradius", "rtibia"].index(f"{s}{bone}")]
                             for bone in ("radius", "tibia"))
            np.testing.assert_allclose(np.degrees(cycle.centre_angles["elbow"][known]), radius, atol=1e-3)
            assert rms_deg(cycle.centre_angles["knee"][known], np.radians(tibia)) < 1.5
            assert set(member) == {"angles", "arms"} and "ankle_rad" in member["angles"]
            assert member["arms"]["source"].startswith("shoulder, elbow: the trunk's top, shoulder, elbow and wrist")


@REAL
def test_full_body_c3d_arms_from_the_model_outputs_agree_with_the_markers():
    """gaitalytics' test_small.c3d (Plug-in Gait full body): the arms are the file's ShoulderAngles and
    ElbowAngles; from the markers (C7, SHO, ELB, WRA) their shapes agree within 2.5 deg (0.6-1.8 measured),
    their means within 5 (the model's joint centres sit inside the markers)."""
    found = members(DATA / "gaitalytics/test_small.c3d")
    assert len(found) == 5
    for trial, cycle, member in found:
        arms = member["arms"]
        assert arms["source"].startswith("shoulder, elbow: the file's model outputs")
        signals, trial.signals = trial.signals, {}
        from_markers = angles_members(cycle, trial)["arms"]
        trial.signals = signals
        for name in ("shoulder_rad", "elbow_rad"):
            difference = np.degrees(np.asarray(from_markers[name]) - arms[name])
            assert np.std(difference) < 2.5 and abs(np.mean(difference)) < 5.0


@REAL
def test_which_captures_carry_arms():
    """Arms where the capture has them: HDM05 (humerus, radius), the Plug-in Gait full-body C3D files
    (biomechZoo, test_small); not the lower-body or OpenSim captures, the .trc (shoulders but no elbows),
    nor the 31-coordinate .mot whose arm coordinates are locked."""
    with_arms = {"hdm05-sneak/HDM_dg_sneak2StepsLStart_009_120.amc", "gaitalytics/test_small.c3d",
                 "biomechzoo/HC002D/Straight/HC002D06.c3d"}
    without = {"gaitalytics/treadmill_events.c3d", "opensim-core/walking5.c3d",
               "predsim-cp/bcn_cp1/CP4_T0_10_gapFilled.trc", "predsim-cp/smalll_cp/CP_SMALLL_IK_pre_2.mot"}
    for relative in with_arms | without:
        found = members(DATA / relative, GAIT2392)
        assert found and all(("arms" in m) == (relative in with_arms) for _, _, m in found), relative
