"""The 11-DOF chain: geometry, conventions and forward kinematics."""

import math

import numpy as np
import pytest

from gaitexport.errors import SkeletonError
from gaitexport.model.chain import DOF_NAMES, N_DOF, Skeleton, forward_kinematics, sagittal_angles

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


def _rodrigues(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    kx, ky, kz = axis
    skew = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    return np.eye(3) + np.sin(angles)[:, None, None] * skew + (1.0 - np.cos(angles))[:, None, None] * (skew @ skew)


def test_coordinate_axis_rotations_have_rodrigues_bits():
    """About the six signed coordinate axes the matrices are filled directly: bit for bit (signed
    zeros included) what Rodrigues' formula gives, and NaN wherever it gives NaN."""
    from gaitexport.model.rotations import axis_rotation

    rng = np.random.default_rng(7)
    angles = np.r_[rng.uniform(-4.0, 4.0, 200), 0.0, -0.0, np.pi, -np.pi, 1e-300]
    for axis in np.vstack([np.eye(3), -np.eye(3)]):
        assert np.array_equal(axis_rotation(axis, angles).view(np.int64), _rodrigues(axis, angles).view(np.int64))
        with np.errstate(invalid="ignore"):
            odd = np.array([np.nan, np.inf, 0.5])
            assert np.array_equal(axis_rotation(axis, odd), _rodrigues(axis, odd), equal_nan=True)
    tilted = np.array([0.6, 0.0, 0.8])
    assert np.array_equal(axis_rotation(tilted, angles), _rodrigues(tilted, angles))


def test_chain_rotations_are_the_dofs_products_in_order():
    """The segments' rotations are the DOFs' rotations multiplied from the left in chain order, bit
    for bit, and the chain built on them is forward_kinematics' own."""
    from gaitexport.model.chain import DOF_AXES, DOF_NAMES, chain_rotations

    rng = np.random.default_rng(8)
    angles = rng.uniform(-1.5, 1.5, (30, 11))

    def product(names: list[str]) -> np.ndarray:
        result = _rodrigues(DOF_AXES[names[0]], angles[:, DOF_NAMES.index(names[0])])
        for name in names[1:]:
            result = result @ _rodrigues(DOF_AXES[name], angles[:, DOF_NAMES.index(name)])
        return result

    rotations = chain_rotations(angles)
    pelvis = ["pelvis_tilt", "pelvis_list", "pelvis_rotation"]
    assert np.array_equal(rotations["pelvis"], product(pelvis))
    for side, s in (("right", "r"), ("left", "l")):
        thigh = pelvis + [f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}"]
        assert np.array_equal(rotations[f"thigh_{side}"], product(thigh))
        assert np.array_equal(rotations[f"shank_{side}"], product(thigh + [f"knee_angle_{s}"]))
    skeleton = Skeleton.symmetric(0.42, 0.40, 0.2)
    for mine, theirs in zip(forward_kinematics(skeleton, angles, rotations), forward_kinematics(skeleton, angles)):
        assert np.array_equal(mine, theirs)
    knee = product(pelvis + ["hip_flexion_l", "hip_adduction_l", "hip_rotation_l"]) @ np.array([0.0, 0.0, -0.42])
    assert np.abs(forward_kinematics(skeleton, angles).knee_left - (rotations["pelvis"] @ [0.0, 0.1, 0.0] + knee)).max() < 1e-15
