"""The 11-DOF chain: geometry, conventions and forward kinematics."""

import math

import numpy as np
import pytest

from gaitexport.errors import SkeletonError
from gaitexport.skeleton import DOF_NAMES, N_DOF, Skeleton, forward_kinematics, sagittal_angles

LUCY = Skeleton.symmetric(femur=0.2650, tibia=0.2729, hip_spacing=0.20)


def test_exactly_eleven_dofs_in_opensim_order():
    assert N_DOF == 11
    assert DOF_NAMES[:3] == ("pelvis_tilt", "pelvis_list", "pelvis_rotation")
    assert DOF_NAMES[3:7] == ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r")


def test_zero_pose_hangs_straight_down():
    chain = forward_kinematics(LUCY, np.zeros(N_DOF))
    np.testing.assert_allclose(chain.hip_left[0], [0, 0.10, 0], atol=1e-15)
    np.testing.assert_allclose(chain.hip_right[0], [0, -0.10, 0], atol=1e-15)
    np.testing.assert_allclose(chain.ankle_left[0], [0, 0.10, -(0.2650 + 0.2729)], atol=1e-15)


def test_paper_angle_conventions_hip_flexion_positive_knee_flexion_negative():
    angles = LUCY.rest_angles()
    chain = forward_kinematics(LUCY, angles)
    # Flexed hip: knee forward of the hip. Flexed knee (negative): ankle behind the femur line.
    assert chain.knee_right[0, 0] > 0
    hip, knee = sagittal_angles(chain.hip_right, chain.knee_right, chain.ankle_right)
    assert hip[0] == pytest.approx(LUCY.rest_hip, abs=1e-12)
    assert knee[0] == pytest.approx(LUCY.rest_knee, abs=1e-12)


def test_adduction_moves_each_knee_toward_the_midline():
    angles = np.zeros((1, N_DOF))
    angles[0, DOF_NAMES.index("hip_adduction_r")] = 0.2
    angles[0, DOF_NAMES.index("hip_adduction_l")] = 0.2
    chain = forward_kinematics(LUCY, angles)
    assert chain.knee_right[0, 1] > -0.10 and chain.knee_left[0, 1] < 0.10


def test_segment_lengths_preserved_for_random_poses():
    rng = np.random.default_rng(0)
    angles = rng.uniform(-1.0, 1.0, size=(500, N_DOF))
    chain = forward_kinematics(LUCY, angles)
    np.testing.assert_allclose(np.linalg.norm(chain.knee_left - chain.hip_left, axis=1), 0.2650, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(chain.ankle_right - chain.knee_right, axis=1), 0.2729, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(chain.hip_left - chain.hip_right, axis=1), 0.20, atol=1e-12)


def test_knee_distance_follows_law_of_cosines():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.0, 1.0, size=(200, N_DOF))
    angles[:, DOF_NAMES.index("knee_angle_l")] = -rng.uniform(0, 2.0, 200)
    chain = forward_kinematics(LUCY, angles)
    distance = np.linalg.norm(chain.ankle_left - chain.hip_left, axis=1)
    knee = angles[:, DOF_NAMES.index("knee_angle_l")]
    expected = np.sqrt(0.2650**2 + 0.2729**2 + 2 * 0.2650 * 0.2729 * np.cos(knee))
    np.testing.assert_allclose(distance, expected, atol=1e-12)


def test_negative_length_is_a_skeleton_error():
    with pytest.raises(SkeletonError, match="femur_left"):
        Skeleton(-0.03, 0.3, 0.3, 0.3, 0.2)


def test_limits_must_be_increasing():
    limits = np.zeros((N_DOF, 2))
    with pytest.raises(SkeletonError, match="limits"):
        Skeleton.symmetric(0.3, 0.3, 0.2, limits=limits)


def test_leg_length_is_femur_plus_tibia():
    assert LUCY.leg_length == pytest.approx(0.5379, abs=1e-12)
    assert math.isclose(LUCY.leg_left, LUCY.leg_right)
