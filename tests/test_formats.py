"""BVH and OpenSim .mot readers, on files the tests write from the synthetic walker."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.capture.bvh import CMU_UNIT, bvh_trial, read_bvh
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.labels import builtin_maps
from gaitexport.capture.mot import mot_trial, read_mot, read_osim_skeleton
from gaitexport.errors import CaptureError

import walker

MM = 1e-3


@pytest.mark.parametrize("unit, given", [(0.01, None), (CMU_UNIT, CMU_UNIT), (CMU_UNIT, None), (1.0, None)])
def test_bvh_walker_poulaine_by_forward_kinematics(tmp_path, unit, given):
    w = walker.walk()
    path = walker.write_bvh(tmp_path / "walker.bvh", w, unit=unit)
    trial = bvh_trial(path, builtin_maps(), unit=given)
    assert trial.anthropometrics["bvh_unit"] == pytest.approx(unit)
    cycles, rejected = extract_cycles(trial)
    assert not rejected and len(cycles) >= 4
    for cycle in cycles:
        truth = walker.truth_cycle(w, cycle.side, cycle.frames[0], cycle.frames[1])
        np.testing.assert_allclose(cycle.poulaine, truth, atol=0.01 * MM)
        assert cycle.femur == pytest.approx(getattr(walker.SKELETON, f"femur_{cycle.side}"), abs=1e-6)


def test_bvh_channel_order_is_honoured(tmp_path):
    """One joint, channels X then Z: R = Rx @ Rz applied to the child's offset."""
    path = tmp_path / "order.bvh"
    path.write_text("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
                    " JOINT B\n {\n  OFFSET 0 0 0\n  CHANNELS 2 Xrotation Zrotation\n"
                    "  JOINT C\n  {\n   OFFSET 1 0 0\n   CHANNELS 0\n  }\n }\n}\n"
                    "MOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0 90 90\n")
    from gaitexport.capture.bvh import bvh_positions

    joints, motion, _ = read_bvh(path)
    c = bvh_positions(joints, motion)[0, 2]
    # Rz(90) (1,0,0) = (0,1,0); then Rx(90) (0,1,0) = (0,0,1).
    np.testing.assert_allclose(c, [0, 0, 1], atol=1e-12)


def test_bvh_without_leg_joints_lists_the_joints_seen(tmp_path):
    path = tmp_path / "arm.bvh"
    path.write_text("HIERARCHY\nROOT Chest\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
                    " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 4\nFrame Time: 0.01\n"
                    + "0 0 0\n" * 4)
    with pytest.raises(CaptureError, match="joints seen: Chest"):
        bvh_trial(path, builtin_maps())


def test_not_a_bvh_file(tmp_path):
    path = tmp_path / "x.bvh"
    path.write_text("MOTION\n")
    with pytest.raises(CaptureError, match="HIERARCHY: missing: not a BVH file"):
        read_bvh(path)


def test_mot_walker_cycle_through_the_chain(tmp_path):
    skeleton = read_osim_skeleton(walker.write_osim(tmp_path / "walker.osim"))
    assert skeleton.femur_left == pytest.approx(walker.SKELETON.femur_left, abs=1e-12)
    assert skeleton.tibia_right == pytest.approx(walker.SKELETON.tibia_right, abs=1e-12)
    assert skeleton.hip_spacing == pytest.approx(walker.SKELETON.hip_spacing, abs=1e-12)
    cycles, rejected = extract_cycles(mot_trial(walker.write_mot(tmp_path / "walker.mot"), skeleton))
    assert not rejected and sorted(c.side for c in cycles) == ["left", "right"]
    phase = np.linspace(0, 1, 51)[:-1]
    from gaitexport.model.chain import forward_kinematics

    chain = forward_kinematics(walker.SKELETON, walker.walker_angles(phase))
    for cycle in cycles:
        ankle = getattr(chain, f"ankle_{cycle.side}")
        start = int(np.argmin(np.linalg.norm(ankle - cycle.poulaine[0], axis=1)))
        expected = np.roll(ankle, -start, axis=0)
        np.testing.assert_allclose(cycle.poulaine[:-1], expected, atol=1e-9)
        np.testing.assert_allclose(cycle.poulaine[-1], cycle.poulaine[0], atol=1e-9)  # one period
        assert cycle.duration == pytest.approx(walker.CYCLE_S, abs=1e-6)
        # The table's 51 rows are 50 samples of the period and a repeat of the first: a cycle ends
        # on the row it started from (rows after the first tile counted modulo 50, not 51).
        assert cycle.frames[0] == start and cycle.frames[1] == start


def test_mot_degrees_converted_and_header_checked(tmp_path):
    path = walker.write_mot(tmp_path / "walker.mot")
    time, columns, name = read_mot(path)
    assert name == "walker" and time[-1] == pytest.approx(walker.CYCLE_S)
    np.testing.assert_allclose(columns["knee_angle_r"], walker.walker_angles(np.linspace(0, 1, 51))[:, 6], atol=1e-8)
    broken = tmp_path / "broken.mot"
    broken.write_text("name\nversion=1\ntime\tknee_angle_r\n0\t1\n")
    with pytest.raises(CaptureError, match="endheader: missing"):
        read_mot(broken)


def test_mot_without_chain_coordinates(tmp_path):
    path = tmp_path / "ankle.mot"
    path.write_text("ankle\nversion=1\ninDegrees=yes\nendheader\ntime\tankle_angle_r\n"
                    + "".join(f"{t / 10}\t{t}\n" for t in range(6)))
    skeleton = read_osim_skeleton(walker.write_osim(tmp_path / "walker.osim"))
    with pytest.raises(CaptureError, match="columns: no pelvis_tilt"):
        mot_trial(path, skeleton)
