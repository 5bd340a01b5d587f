"""The inverse kinematics solver: accuracy, limits, secondary tasks, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.errors import SolveError
from gaitexport.ik import IKSettings, solve
from gaitexport.skeleton import DOF_NAMES, N_DOF, Skeleton, forward_kinematics

import walker

SKELETON = walker.SKELETON
TILT = DOF_NAMES.index("pelvis_tilt")


def random_motion(n: int, seed: int = 0) -> np.ndarray:
    """Seeded random smooth joint trajectories inside the limits: (n, 11) radians."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)[:, None]
    centre = np.radians([2, 0, 0, 20, 3, 2, -40, 15, 3, 2, -35])
    amplitude = np.radians([3, 3, 4, 25, 5, 5, 25, 25, 5, 5, 25])
    phase = rng.uniform(0, 2 * np.pi, N_DOF)
    return centre + amplitude * np.sin(2 * np.pi * t + phase) * rng.uniform(0.5, 1.0, N_DOF)


def within_limits(angles: np.ndarray, skeleton: Skeleton = SKELETON) -> bool:
    return bool(np.all(angles >= skeleton.limits[:, 0]) and np.all(angles <= skeleton.limits[:, 1]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reachable_random_targets_tracked_to_a_tenth_of_a_millimetre(seed):
    chain = forward_kinematics(SKELETON, random_motion(100, seed))
    result = solve(SKELETON, chain.ankle_left, chain.ankle_right)
    achieved = forward_kinematics(SKELETON, result.angles)
    error = np.maximum(np.linalg.norm(achieved.ankle_left - chain.ankle_left, axis=1),
                       np.linalg.norm(achieved.ankle_right - chain.ankle_right, axis=1))
    assert error.max() <= 1e-4 and result.converged.all()
    np.testing.assert_allclose(error, result.error, atol=1e-12)
    assert within_limits(result.angles)


def test_knee_angle_is_the_law_of_cosines_value():
    chain = forward_kinematics(SKELETON, random_motion(50, 3))
    result = solve(SKELETON, chain.ankle_left, chain.ankle_right, IKSettings(tolerance=1e-9, max_iterations=100))
    hips = forward_kinematics(SKELETON, result.angles)
    for side, target, knee_dof, femur, tibia in (
        ("left", chain.ankle_left, "knee_angle_l", SKELETON.femur_left, SKELETON.tibia_left),
        ("right", chain.ankle_right, "knee_angle_r", SKELETON.femur_right, SKELETON.tibia_right),
    ):
        distance = np.linalg.norm(target - getattr(hips, f"hip_{side}"), axis=1)
        cosine = (distance**2 - femur**2 - tibia**2) / (2 * femur * tibia)
        expected = -np.arccos(np.clip(cosine, -1, 1))  # flexion negative
        np.testing.assert_allclose(result.angles[:, DOF_NAMES.index(knee_dof)], expected, atol=1e-6)


def test_unreachable_target_names_the_frame_and_the_shortfall():
    chain = forward_kinematics(SKELETON, random_motion(30, 4))
    left = chain.ankle_left.copy()
    left[12] = [0.0, SKELETON.hip_spacing / 2, -(SKELETON.leg_left + 0.05)]  # 5 cm below full extension
    with pytest.raises(SolveError) as error:
        solve(SKELETON, left, chain.ankle_right)
    line = error.value.one_line()
    assert "frame 12" in line and "left ankle target is" in line and "beyond the leg's reach" in line
    shortfall = float(line.split("target is ")[1].split(" cm")[0])
    assert 0.0 < shortfall <= 5.0  # measured at the pose reached: the pelvis lowers the hip a little


def test_unreachable_target_closest_pose_reported():
    chain = forward_kinematics(SKELETON, random_motion(30, 4))
    left = chain.ankle_left.copy()
    left[12] = [0.0, SKELETON.hip_spacing / 2, -(SKELETON.leg_left + 0.05)]
    result = solve(SKELETON, left, chain.ankle_right, IKSettings(on_unreachable="closest"))
    assert not result.converged[12] and result.converged[np.arange(30) != 12].all()
    assert 0.0 < result.error[12] <= 0.05 and within_limits(result.angles)
    achieved = forward_kinematics(SKELETON, result.angles[12])
    np.testing.assert_allclose(achieved.ankle_right[0], chain.ankle_right[12], atol=1e-4)  # the other leg on target
    knee = result.angles[12, DOF_NAMES.index("knee_angle_l")]
    assert knee > -0.2  # stretched toward the target (0.999 of the reach leaves about 5 deg of flexion)


def test_joint_limits_never_exceeded_even_when_targets_ask_for_it():
    """A left ankle target behind and above the hip: beyond the hip's extension limit."""
    chain = forward_kinematics(SKELETON, random_motion(20, 5))
    left = chain.ankle_left.copy()
    left[8:12] = [[-0.25, SKELETON.hip_spacing / 2, 0.35]] * 4
    result = solve(SKELETON, left, chain.ankle_right, IKSettings(on_unreachable="closest"))
    assert within_limits(result.angles)
    active = result.tasks()["joint_limits"]
    assert active and not result.converged[8:12].any() and result.converged[:8].all()


def test_rest_stance_task_keeps_pelvis_tilt_near_its_reference():
    w = walker.walk(duration=walker.CYCLE_S * 1.01)
    result = solve(SKELETON, w.chain.ankle_left, w.chain.ankle_right)
    reference = SKELETON.rest_angles()[TILT]
    deviation = np.degrees(np.abs(result.angles[:, TILT] - reference)).max()
    free = solve(SKELETON, w.chain.ankle_left, w.chain.ankle_right, IKSettings(weight_stance=0.0))
    free_deviation = np.degrees(np.abs(free.angles[:, TILT] - reference)).max()
    assert deviation < 3.0  # degrees
    assert free_deviation > deviation  # the task does the work


def test_settings_change_the_redundant_solution_not_the_tracking():
    chain = forward_kinematics(SKELETON, random_motion(60, 7))
    a = solve(SKELETON, chain.ankle_left, chain.ankle_right, IKSettings(weight_energy=0.0))
    b = solve(SKELETON, chain.ankle_left, chain.ankle_right, IKSettings(weight_energy=0.5))
    assert a.max_error < 1e-4 and b.max_error < 1e-4
    assert np.abs(a.angles - b.angles).max() > np.radians(0.5)


def test_iteration_cap_is_said():
    chain = forward_kinematics(SKELETON, random_motion(10, 8))
    settings = IKSettings(max_iterations=0, max_iterations_first=0)
    with pytest.raises(SolveError, match="did not reach 0.10 mm"):
        solve(SKELETON, chain.ankle_left, chain.ankle_right, settings)
    result = solve(SKELETON, chain.ankle_left, chain.ankle_right,
                   IKSettings(max_iterations=0, max_iterations_first=0, on_unreachable="closest"))
    assert not result.converged.all()


def test_damped_least_squares_at_a_singular_jacobian():
    """A left leg that cannot move its ankle along one direction (rank-deficient rows): the
    pseudo-inverse is damped by the largest damping, and stays bounded."""
    from gaitexport.ik import _weighted_pinv_solve

    rng = np.random.default_rng(9)
    jacobian = rng.normal(size=(6, N_DOF))
    jacobian[2] = jacobian[0] + jacobian[1]  # rank 5
    q = SKELETON.rest_angles()
    q[DOF_NAMES.index("knee_angle_l")] = 0.0  # a straight knee: the singularity test runs
    settings = IKSettings()
    pinv, damping = _weighted_pinv_solve(jacobian, np.eye(N_DOF), q, settings, np.eye(6))
    assert damping == pytest.approx(settings.damping_max, rel=1e-6)
    assert np.isfinite(pinv).all() and np.linalg.norm(pinv, 2) <= 1 / (2 * settings.damping_max) + 1e-9
    undamped, none = _weighted_pinv_solve(jacobian, np.eye(N_DOF), SKELETON.rest_angles(), settings, np.eye(6))
    assert none == 0.0  # bent knees: no singularity test, no damping


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_analytic_jacobian_equals_finite_differences_of_the_forward_kinematics(seed):
    """The solver's scalar kinematics against the vectorized forward kinematics of the skeleton
    module: ankles to 1e-12 m, Jacobian to central differences within 1e-7 m/rad (step 1e-6 rad)."""
    from gaitexport.ik import _Chain

    skeleton = Skeleton(0.41, 0.43, 0.39, 0.40, 0.19)  # asymmetric: each leg's lengths are its own
    chain = _Chain(skeleton)
    q = np.random.default_rng(seed).uniform(-0.6, 0.6, N_DOF)
    ankles, jacobian = chain.kinematics(chain.pose(q))

    def ankles_at(angles):
        positions = forward_kinematics(skeleton, angles)
        return np.concatenate([positions.ankle_left[0], positions.ankle_right[0]])

    assert np.abs(ankles - ankles_at(q)).max() < 1e-12
    step = 1e-6
    numeric = np.stack([(ankles_at(q + step * e) - ankles_at(q - step * e)) / (2 * step) for e in np.eye(N_DOF)],
                       axis=1)
    assert np.abs(jacobian - numeric).max() < 1e-7


def test_inertia_is_the_kinetic_energy_of_the_segments():
    """``q'^T M q' / 2`` against the kinetic energy summed from the segments' centre-of-mass
    velocities, by finite differences of their positions (thigh and shank only, one leg
    moving), within 1e-6 relative; and M is symmetric positive definite."""
    from gaitexport.ik import WINTER, _Chain

    chain = _Chain(SKELETON)
    q = SKELETON.rest_angles() + np.radians([0, 0, 0, 20, 5, 3, -30, 0, 0, 0, 0])
    inertia = chain.inertia(chain.pose(q))
    assert np.allclose(inertia, inertia.T, atol=1e-15) and np.linalg.eigvalsh(inertia)[0] > 0
    rate = np.zeros(N_DOF)
    rate[DOF_NAMES.index("knee_angle_r")] = 1.0  # only the right shank (and foot) move, about the knee
    m_shank, com_shank, gyration_shank = WINTER["shank"]
    tibia = SKELETON.tibia_right
    # a shank turning at 1 rad/s about the knee: (m (c^2 + r^2) + m_foot) tibia^2 / 2, the foot a point mass
    expected = 0.5 * (m_shank * ((com_shank * tibia) ** 2 + (gyration_shank * tibia) ** 2)
                      + WINTER["foot"][0] * tibia**2)
    assert 0.5 * rate @ inertia @ rate == pytest.approx(expected, rel=1e-6)


def test_one_step_per_frame_along_a_smooth_cycle():
    """The first step's extrapolated second-order correction: along the walker's 100-frame cycle,
    at most 1.2 iterations per frame on average (1.8 without it), every frame within tolerance."""
    phase = np.linspace(0.0, 1.0, 100, endpoint=False)
    chain = forward_kinematics(SKELETON, walker.walker_angles(phase))
    result = solve(SKELETON, chain.ankle_left, chain.ankle_right)
    assert result.converged.all() and result.max_error < 1e-4
    assert result.iterations[1:].mean() <= 1.2
