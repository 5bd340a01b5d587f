"""The inverse kinematics solver: accuracy, limits, secondary tasks, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.errors import SolveError
from gaitexport.method.ik import IKSettings, solve
from gaitexport.model.chain import DOF_NAMES, N_DOF, Skeleton, forward_kinematics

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
    from gaitexport.method.ik import _weighted_pinv_solve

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
    from gaitexport.method.ik import _Chain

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
    from gaitexport.method.ik import WINTER, _Chain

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


def test_joint_tables_follow_the_dof_names():
    """Every index the solver uses is the column of the DOF it names."""
    from gaitexport.method import ik

    index = DOF_NAMES.index
    assert ik._PELVIS == tuple(index(n) for n in ("pelvis_tilt", "pelvis_list", "pelvis_rotation"))
    for side, s in (("left", "l"), ("right", "r")):
        assert ik._LEGS[side] == tuple(index(f"{n}_{s}") for n in ("hip_flexion", "hip_adduction", "hip_rotation",
                                                                  "knee_angle"))
        assert ik._KNEES[side] == index(f"knee_angle_{s}") and ik._THIGHS[side] == index(f"hip_rotation_{s}")
    assert sorted(DOF_NAMES[j] for j in ik._STANCE_DOFS) == sorted(n for n in DOF_NAMES if not n.startswith("knee"))
    parents = {DOF_NAMES[j]: DOF_NAMES[p] if p >= 0 else None for j, p in ik._LINKS}
    assert parents == {"pelvis_tilt": None, "pelvis_list": "pelvis_tilt", "pelvis_rotation": "pelvis_list",
                       **{f"hip_flexion_{s}": "pelvis_rotation" for s in "lr"},
                       **{f"hip_adduction_{s}": f"hip_flexion_{s}" for s in "lr"},
                       **{f"hip_rotation_{s}": f"hip_adduction_{s}" for s in "lr"},
                       **{f"knee_angle_{s}": f"hip_rotation_{s}" for s in "lr"}}
    done = set()
    for j, parent in ik._LINKS:  # each frame after the one it turns from
        assert parent < 0 or parent in done
        done.add(j)
    pivots = {DOF_NAMES[j]: ik._CENTRES[c] for j, c in enumerate(ik._PIVOT)}
    assert all(pivots[n] == ("pelvis" if n.startswith("pelvis") else
                             f"{n.split('_')[0]}_{'left' if n.endswith('_l') else 'right'}") for n in DOF_NAMES)
    assert [(row, ik._CENTRES[c], {DOF_NAMES[j] for j in dofs}) for row, c, dofs in ik._MOVES] == [
        (0, "ankle_left", {n for n in DOF_NAMES if not n.endswith("_r")}),
        (3, "ankle_right", {n for n in DOF_NAMES if not n.endswith("_l")})]
    assert [DOF_NAMES[j] for j in ik._LONG_AXES] == ["hip_rotation_l", "hip_rotation_r", "knee_angle_l", "knee_angle_r"]
    first_long = N_DOF + len(ik._CENTRES)
    assert ik._direction_rows().tolist() == [index("pelvis_rotation"), first_long, first_long + 1,
                                             first_long + 2, first_long + 3, first_long + 2, first_long + 3]


_PERMUTED_SOLVE = """
import sys
import numpy as np
from gaitexport.model import chain as skeleton
skeleton.DOF_NAMES = tuple(skeleton.DOF_NAMES[j] for j in {order})
from gaitexport.method.ik import solve
targets = np.load(sys.argv[1])
result = solve(skeleton.Skeleton(0.41, 0.43, 0.39, 0.40, 0.19), targets[:, :3], targets[:, 3:])
np.save(sys.argv[1], result.angles)
"""


def test_a_chain_with_its_dofs_reordered_solves_the_same_motion(tmp_path):
    """The solver run (in a fresh interpreter) with DOF_NAMES permuted: the same angles, permuted,
    within 1e-9 rad (only the order of sums in the matrix products differs)."""
    import subprocess
    import sys
    from pathlib import Path

    skeleton = Skeleton(0.41, 0.43, 0.39, 0.40, 0.19)
    chain = forward_kinematics(skeleton, random_motion(40, 13))
    reference = solve(skeleton, chain.ankle_left, chain.ankle_right)
    order = np.random.default_rng(13).permutation(N_DOF)
    path = tmp_path / "targets.npy"
    np.save(path, np.concatenate([chain.ankle_left, chain.ankle_right], axis=1))
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", _PERMUTED_SOLVE.format(order=order.tolist()), str(path)], check=True,
                   cwd=root, env={"PYTHONPATH": str(root)}, timeout=120)
    permuted = np.load(path)
    np.testing.assert_allclose(permuted, reference.angles[:, order], rtol=0, atol=1e-9)


def test_settings_record_round_trips_and_matches_the_schema_bounds():
    import json
    from dataclasses import fields
    from pathlib import Path

    from gaitexport.method.ik import SETTING_BOUNDS, UNREACHABLE_CHOICES

    settings = IKSettings(tolerance=2e-5, inertia_every=3, on_unreachable="closest")
    assert IKSettings.from_record(settings.to_record()) == settings
    schema = json.loads((Path(__file__).resolve().parents[1] / "schemas/hypothesis.schema.json").read_text())
    section = schema["properties"]["solver"]
    assert sorted(section["required"]) == sorted(f.name for f in fields(IKSettings)) == sorted(settings.to_record())
    for name, (lowest, highest, excluded) in SETTING_BOUNDS.items():
        bounds = section["properties"][name]
        assert bounds.get("exclusiveMinimum" if excluded else "minimum") == lowest and bounds["maximum"] == highest
        assert bounds["type"] == ("integer" if isinstance(getattr(settings, name), int) else "number")
    assert tuple(section["properties"]["on_unreachable"]["enum"]) == UNREACHABLE_CHOICES
    assert set(SETTING_BOUNDS) | {"on_unreachable"} == set(section["properties"])


@pytest.mark.parametrize("change, field, words", [
    ({"colour": 1}, "/solver/colour", "is not a solver setting"),
    ({"tolerance": None}, "/solver/tolerance", "None is not a number"),
    ({"tolerance": 0.0}, "/solver/tolerance", "0.0 is outside [1e-09, 0.01]"),
    ({"max_task_step": 0}, "/solver/max_task_step", "0 is outside (0, 1]"),
    ({"max_joint_step": 3.2}, "/solver/max_joint_step", "3.2 is outside (0, 3.15]"),
    ({"weight_energy": float("nan")}, "/solver/weight_energy", "nan is not a number"),
    ({"inertia_every": 2.0}, "/solver/inertia_every", "2.0 is not an integer"),
    ({"max_iterations": True}, "/solver/max_iterations", "True is not an integer"),
    ({"max_iterations": 1001}, "/solver/max_iterations", "1001 is outside [1, 1000]"),
    ({"null_gain": 10**5000}, "/solver/null_gain", "an integer of 16610 bits is outside [0, 10]"),  # past float's range
    ({"on_unreachable": "x" * 10**6}, "/solver/on_unreachable", "'xxxxxxxxxxxx...xxxxxxxxxxxxx' is not one of"),
    ({"on_unreachable": "nearest"}, "/solver/on_unreachable", "'nearest' is not one of error, closest"),
])
def test_settings_record_refused_naming_the_field(change, field, words):
    from gaitexport.errors import InputError

    with pytest.raises(InputError) as error:
        IKSettings.from_record({**IKSettings().to_record(), **change}, "walk.usda")
    assert error.value.source == "walk.usda" and error.value.field == field and words in error.value.problem


def test_settings_record_missing_a_field_or_not_an_object_refused():
    from gaitexport.errors import InputError

    record = IKSettings().to_record()
    del record["null_gain"]
    with pytest.raises(InputError, match="/solver/null_gain: is missing"):
        IKSettings.from_record(record)
    with pytest.raises(InputError, match="/solver: is a list, not an object"):
        IKSettings.from_record([])
