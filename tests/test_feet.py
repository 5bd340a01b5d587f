"""Feet on the ground: the stance ankle planted in the world, the mean speed the hypothesis's, the
walk continuous over cycles."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.database.document import load_database
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import default_step_spacing
from gaitexport.method.stance import in_stance
from gaitexport.pipeline import RunSettings, generate
from gaitexport.targets import load_target
from gaitexport.targets.target import TargetOptions

from paths import FIXTURES

TARGETS = ["lucy.glb", *sorted(p.name for p in FIXTURES.glob("*.json"))]
DRIFT_MM = 5.0


def _walk(database, name: str, cycles: int = 2):
    target, _ = load_target(FIXTURES / name, TargetOptions())
    step, spacing = (0.35, 0.04) if name.startswith("lucy") else default_step_spacing(database, target.skeleton)
    return generate(database, target, Hypotheses(step=step, spacing=spacing), RunSettings(fps=60, cycles=cycles))


def _stance_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2]))


@pytest.mark.parametrize("name", TARGETS)
def test_stance_ankle_stays_planted(database, name):
    walk = _walk(database, name)
    chain = walk.chain
    for side, mask in zip(("left", "right"), in_stance(walk.retargeted, walk.time)):
        world = walk.root + getattr(chain, f"ankle_{side}")
        runs = _stance_runs(mask)
        assert len(runs) >= 2
        for start, stop in runs:
            drift = np.ptp(world[start:stop, :2], axis=0).max() / 1e-3
            assert drift <= DRIFT_MM, f"{name} {side} frames {start}-{stop}: {drift:.2f} mm"


@pytest.mark.parametrize("name", ["lucy.json", "man1.json", "child.json"])
def test_mean_speed_is_the_hypothesis(database, name):
    walk = _walk(database, name)
    frames = int(round(walk.retargeted.duration * walk.fps))
    speed = (walk.root[2 * frames, 0] - walk.root[0, 0]) / walk.time[2 * frames]
    assert speed == pytest.approx(walk.hypotheses.speed, rel=0.005)


def test_cycles_continue_without_a_jump(database):
    walk = _walk(database, "man1.json", cycles=3)
    steps = np.linalg.norm(np.diff(walk.root, axis=0), axis=1)
    frames = int(round(walk.retargeted.duration * walk.fps))
    at_seams = steps[[frames - 1, frames, 2 * frames - 1, 2 * frames]]
    assert at_seams.max() <= 1.5 * np.median(steps), "the root jumps between cycles"


def _foot_points(walk, side: str):
    from gaitexport.method.foot import ankle_rotation, shank_rotations

    column = 0 if side == "right" else 1
    rotation = shank_rotations(walk.angles, side) @ ankle_rotation(walk.ankle_angles[:, column])
    ankle = walk.root + getattr(walk.chain, f"ankle_{side}")
    foot = walk.feet[side]
    ball = ankle + rotation @ foot.ball
    tip = ball + rotation @ ankle_rotation(walk.toe_angles[:, column]) @ foot.toes
    return ankle + rotation @ foot.heel, ball, tip


@pytest.mark.parametrize("name", TARGETS)
def test_the_foot_honours_the_ground(database, name):
    """No part of the foot below the ground; in single support its lowest point touches it (within
    5 mm), in double support within 25 mm (the heel lands within the first 5 % of stance: the trailing
    foot, on its ball, holds the pelvis up until then); the ankle within Gait2392's range."""
    walk = _walk(database, name)
    assert np.degrees(walk.ankle_angles).min() >= -40.0 - 1e-9 and np.degrees(walk.ankle_angles).max() <= 30.0 + 1e-9
    stances = dict(zip(("left", "right"), in_stance(walk.retargeted, walk.time)))
    for side, other in (("left", "right"), ("right", "left")):
        heel, ball, tip = _foot_points(walk, side)
        lowest = np.minimum(heel[:, 2], ball[:, 2])
        alone = stances[side] & ~stances[other]
        assert min(lowest.min(), tip[:, 2].min()) >= -5e-3, f"{name} {side}: below the ground"
        assert lowest[alone].max() <= 5e-3, f"{name} {side}: the support foot {lowest[alone].max() / 1e-3:.1f} mm above"
        assert lowest[stances[side]].max() <= 25e-3, f"{name} {side}: {lowest[stances[side]].max() / 1e-3:.1f} mm above"
        assert tip[~stances[side], 2].max() > 0.01  # the swing lifts the toe


def _main(argv):
    import io
    import json

    from gaitexport.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    code = main(argv, out=out, err=err)
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue()) if "--json" in argv else out.getvalue()


@pytest.mark.parametrize("name", TARGETS)
def test_main_command_reports_the_feet_of_the_written_animation(tmp_path, name):
    """The Done-when figures, from the glTF written: drift <= 5 mm, sole gap <= 5 mm, nothing more
    than 5 mm below the ground, toe clearance in mid-swing between 0.5 and 2 cm."""
    hypotheses = ["--step", "35", "--spacing", "4"] if name.startswith("lucy") else []
    report = _main([str(FIXTURES / name), *hypotheses, "--fps", "30", "-o", str(tmp_path / "w"), "--format", "glb", "--json"])
    feet = report["feet"]
    assert feet["max_penetration_mm"] <= 5.0
    for side in ("left", "right"):
        assert feet[side]["stance_drift_mm"] <= DRIFT_MM
        assert feet[side]["sole_gap_mm"] <= 5.0
        assert 0.5 <= feet[side]["toe_clearance_cm"] <= 2.0


def test_main_command_prints_the_feet(tmp_path):
    out = _main([str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "-o", str(tmp_path / "w"), "--format", "usda"])
    assert "feet     left: stance drift " in out and "feet     deepest below the ground " in out


def test_feet_metrics_see_a_sliding_foot():
    """The metrics are not blind: a stance ankle moved by 1 cm, and a toe 8 mm under the ground, are reported."""
    from gaitexport.method.feet import feet_metrics

    database = load_database(None)
    walk = _walk(database, "lucy.json")
    points = {side: (walk.root + getattr(walk.chain, f"ankle_{side}"), *_foot_points(walk, side))
              for side in ("left", "right")}
    clean = feet_metrics(walk.retargeted, walk.time, points)
    ankle, heel, ball, tip = points["left"]
    moved = ankle + np.linspace(0.0, 0.01, len(ankle))[:, None] * [1.0, 0.0, 0.0] * len(ankle) / 20
    sunk = tip - [0.0, 0.0, 0.008]
    spoiled = feet_metrics(walk.retargeted, walk.time, {**points, "left": (moved, heel, ball, sunk)})
    assert clean["left"]["stance_drift_mm"] < 0.5 and spoiled["left"]["stance_drift_mm"] > 5.0
    assert clean["max_penetration_mm"] < 0.5 and spoiled["max_penetration_mm"] == pytest.approx(8.0, abs=0.5)


def test_loop_is_one_cycle_in_place_whose_last_frame_is_its_first(tmp_path):
    """--loop: the glTF's last frame equals its first (joints and root), the root stays within a
    fraction of the stride, and the feet, the travel put back, still keep to the ground."""
    from gaitexport.export.gltf import joint_positions

    report = _main([str(FIXTURES / "man1.json"), "--loop", "-o", str(tmp_path / "loop"), "--format", "glb,usda", "--json"])
    times, positions = joint_positions(tmp_path / "loop.glb")
    assert times[-1] == pytest.approx(report["timing"]["duration_s"], abs=1e-5) and report["timing"]["loop"] is True
    for name, track in positions.items():
        np.testing.assert_allclose(track[-1], track[0], atol=2e-4, err_msg=name)  # metres
    stride = report["hypotheses"]["speed_m_s"] * report["timing"]["duration_s"]
    assert np.ptp(positions["Pelvis"][:, 0]) < 0.2 * stride
    assert report["feet"]["left"]["stance_drift_mm"] <= DRIFT_MM and report["feet"]["max_penetration_mm"] <= 5.0


def test_loop_refuses_cycles(tmp_path):
    import io

    from gaitexport.cli.main import main

    err = io.StringIO()
    assert main([str(FIXTURES / "man1.json"), "--loop", "--cycles", "2", "-o", str(tmp_path / "w")], out=io.StringIO(), err=err) == 2
    assert err.getvalue().count("\n") == 1 and "--cycles" in err.getvalue()


def test_database_walks_carry_their_foot_pitch(database):
    """Every walk's foot pitch (heel and toe markers, or a .mot's angles): a normal walk's toe up about the
    strike, toe down past 25 deg about the toe off."""
    with_foot = [w for w in database.walks if "foot" in w.record]
    markers_or_angles = [w for w in database.walks if not w.source.lower().endswith(".amc")]  # Acclaim: no foot yet
    assert len(with_foot) == len(markers_or_angles) >= 60
    at_strike = []
    for walk in with_foot:
        pitch = np.degrees(walk.record["foot"]["pitch_rad"])
        strike = int(round(100 * walk.record["parameters"]["foot_strike_phase"]))
        off = int(round(100 * walk.record["parameters"]["foot_off_phase"]))
        assert np.abs(pitch).max() < 90.0, walk.id  # never past vertical (one child reaches 85.5 deg in swing)
        if walk.record["stance_class"] != "normal":
            continue  # crouch gaits strike flat-footed or on the toes (cp_child1: -1.6 deg at its strike)
        at_strike.append(pitch[strike - 5:strike + 3].max())  # about the strike, toe up
        assert at_strike[-1] > 0.0 and pitch[off - 3:off + 3].min() < -25.0 and pitch.max() < 40.0, walk.id
    assert np.median(at_strike) > 15.0


def test_the_feet_follow_the_donors_pitch(database):
    """The retargeted pitch keeps the donors' shape (toe up at the strike, toe down at the toe off), and
    the generated ankle stays within a human walk's range in stance (-25 to +20 deg)."""
    walk = _walk(database, "man1.json")
    phases = np.linspace(0.0, 1.0, len(walk.foot_pitch))
    strike, off = walk.retargeted.loop_left.phases[[1, 3]]
    assert np.degrees(np.interp(strike - 0.02, phases, walk.foot_pitch)) > 3.0
    assert np.degrees(np.interp(off, phases, walk.foot_pitch)) < -25.0
    stance = np.concatenate(in_stance(walk.retargeted, walk.time)[::-1])
    angles = np.degrees(np.concatenate([walk.ankle_angles[:, 0], walk.ankle_angles[:, 1]]))
    assert -25.0 <= angles[stance].min() and angles[stance].max() <= 20.0


def test_without_foot_data_the_ground_still_decides(database, tmp_path):
    """A database whose walks have no foot member: the feet still keep to the ground (contact only)."""
    from gaitexport.database.document import load_database, whole_document, write_database

    document = whole_document(database)
    for record in document["walks"]:
        record.pop("foot", None)
    bare = load_database(write_database(document, tmp_path / "bare.json"))
    walk = _walk(bare, "man1.json")
    assert walk.foot_pitch is None
    for side in ("left", "right"):
        heel, ball, tip = _foot_points(walk, side)
        assert min(heel[:, 2].min(), ball[:, 2].min(), tip[:, 2].min()) >= -5e-3


def test_descriptor_foot_length_is_used_and_recorded(tmp_path, database):
    """A descriptor's foot (cm, per side) sets the feet; the record's descriptor carries it; without it,
    0.31 of the leg."""
    import json

    from gaitexport.method.foot import FOOT_LENGTH_RATIO, feet_of
    from gaitexport.targets.descriptor import descriptor_from_target, load_descriptor

    document = json.loads((FIXTURES / "man1.json").read_text()) | {"foot": {"left": 26.0, "right": 25.5}}
    path = tmp_path / "man_feet.json"
    path.write_text(json.dumps(document))
    target = load_descriptor(path)
    feet = feet_of(target, 0.065)
    assert feet["left"].length == pytest.approx(0.26) and feet["right"].length == pytest.approx(0.255)
    assert descriptor_from_target(target)["foot"] == {"left": 26.0, "right": 25.5}
    plain = load_descriptor(FIXTURES / "man1.json")
    assert feet_of(plain, 0.065)["left"].length == pytest.approx(FOOT_LENGTH_RATIO * plain.skeleton.leg_left)


def test_usd_loop_closes(tmp_path):
    """--loop in USD: the joints' skeleton-space transforms at the last time code equal the first's."""
    from pxr import Usd, UsdSkel

    _main([str(FIXTURES / "woman1.json"), "--loop", "-o", str(tmp_path / "loop"), "--format", "usdc", "--json"])
    stage = Usd.Stage.Open(str(tmp_path / "loop.usdc"))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Skeleton")))
    first, last = (np.array([np.array(m) for m in query.ComputeJointSkelTransforms(t)])
                   for t in (stage.GetStartTimeCode(), stage.GetEndTimeCode()))
    np.testing.assert_allclose(last, first, atol=2e-4)


def test_blender_imports_the_walk_with_the_feet_moving(tmp_path):
    """Blender's own importers (bpy): the glb and the usda each give an armature whose feet move
    over the cycle and whose stance heel stays near the ground."""
    bpy = pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    _main([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "glb,usda", "-o", str(tmp_path / "lucy")])
    for path, importer in ((tmp_path / "lucy.glb", bpy.ops.import_scene.gltf),
                           (tmp_path / "lucy.usda", bpy.ops.wm.usd_import)):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        importer(filepath=str(path))
        armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
        names = [b.name for b in armature.pose.bones]
        heel = next(n for n in names if "HeelL" in n)
        positions = []
        for frame in range(0, 22, 3):
            bpy.context.scene.frame_set(frame)
            positions.append(np.array(armature.matrix_world @ armature.pose.bones[heel].head))
        positions = np.array(positions)
        assert np.ptp(positions, axis=0).max() > 0.05, path  # the foot moves (a walk of 35 cm steps)
        assert positions[:, 2].min() < 0.03, path  # the heel comes down to the ground (Blender: Z up; within 3 cm)


def test_feet_of_the_in_memory_animation_equal_those_of_the_written_glb(tmp_path):
    """Without a glTF output the feet are judged on the glTF the writer builds in memory: the same figures."""
    argv = [str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "--json", "-o"]
    without = _main([*argv, str(tmp_path / "a"), "--format", "usda"])["feet"]
    written = _main([*argv, str(tmp_path / "b"), "--format", "glb"])["feet"]
    assert without == written


@pytest.mark.parametrize("step", [0.25, 0.35, 0.4])
def test_the_support_foot_touches_the_ground_whatever_the_rounding(database, step):
    """The root's height puts the support foot on the ground exactly, which rounding then misses by
    ~1e-16 m of either sign: the foot must touch (gap 0 within 1e-3 mm, the animation's float32
    rounding, not the 0.1-0.15 mm of the next ankle angle), and angles moved by 1e-13 rad must give
    the same feet."""
    from dataclasses import replace

    from gaitexport.method.feet import plan_feet, toe_angles
    from gaitexport.method.foot import feet_of
    from gaitexport.method.root import root_trajectory
    from gaitexport.pipeline import run
    from gaitexport.units import ANGLE_DECIMALS, quantised

    target, _ = load_target(FIXTURES / "lucy.glb", TargetOptions())
    made = run(database, target, Hypotheses(step=step, spacing=0.04))
    for side in ("left", "right"):
        assert made.feet[side]["sole_gap_mm"] == pytest.approx(0.0, abs=1e-3)
    walk = made.walk
    nudged = replace(walk, angles=walk.angles + 1e-13 * np.random.default_rng(7).standard_normal(walk.angles.shape))
    nudged.feet, nudged.foot_pitch = feet_of(target, walk.ankle_height), walk.foot_pitch
    nudged.root = root_trajectory(nudged)
    nudged.ankle_angles = quantised(plan_feet(nudged), ANGLE_DECIMALS)  # as the pipeline keeps them
    assert np.array_equal(nudged.ankle_angles, walk.ankle_angles)
    assert np.array_equal(quantised(toe_angles(nudged), ANGLE_DECIMALS), walk.toe_angles)


def test_blender_sees_the_toes_where_the_toe_clearance_is_measured(tmp_path, database):
    """The toe tips' heights over the walk as Blender's own glTF importer evaluates the written glb
    equal those the toe clearance (the sweep's score, feet.toe_clearance) is taken from, within
    0.5 mm at every frame, and their lowest in mid-swing is that score within 0.05 cm."""
    bpy = pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    from gaitexport.method.feet import MID_SWING, _swing_fraction, toe_clearance

    target, _ = load_target(FIXTURES / "lucy.glb", TargetOptions())
    walk = generate(database, target, Hypotheses(step=0.35, spacing=0.04), RunSettings())
    _main([str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "--format", "glb", "-o", str(tmp_path / "lucy")])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(tmp_path / "lucy.glb"))
    armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    names = {side: next(b.name for b in armature.pose.bones if b.name.endswith(f"Toe{side[0].upper()}"))
             for side in ("left", "right")}
    seen = {side: [] for side in names}
    for t in walk.time:
        frame = t * fps
        scene.frame_set(int(np.floor(frame)), subframe=float(frame - np.floor(frame)))
        for side, name in names.items():
            seen[side].append((armature.matrix_world @ armature.pose.bones[name].head)[2])
    lowest = []
    for side in names:
        ours = _foot_points(walk, side)[2][:, 2]
        assert np.abs(np.array(seen[side]) - ours).max() < 5e-4, side
        swing = _swing_fraction(walk.retargeted, walk.time, side)
        lowest.append(min(h for h, s in zip(seen[side], swing) if MID_SWING[0] <= s <= MID_SWING[1]))
    assert min(lowest) == pytest.approx(toe_clearance(walk), abs=5e-4)


def _whole_grid_contact_range(lowest: np.ndarray, pitch: np.ndarray):
    """_contact_range as it was written first: a cumulative count of the infeasible angles."""
    from gaitexport.method.feet import GROUND_ROUNDING

    feasible = lowest >= -GROUND_ROUNDING
    best = np.argmax(np.where(feasible, -np.abs(pitch), -np.inf), axis=1)
    none = ~feasible.any(axis=1)
    best[none] = np.argmax(lowest[none], axis=1)
    run = np.cumsum(~feasible, axis=1)
    around = feasible & (run == run[np.arange(len(best)), best][:, None])
    low = np.where(none, best, np.argmax(around, axis=1))
    high = np.where(none, best, around.shape[1] - 1 - np.argmax(around[:, ::-1], axis=1))
    return best, low, high


def test_contact_range_from_the_infeasible_cells_is_the_cumulative_counts():
    """The feasible range around the flattest angle, found from the positions of the infeasible cells,
    is the one a cumulative count over the whole grid gives, index for index: rows without a feasible
    angle, with one, with several runs, with ties of pitch, all feasible, at the grid's ends."""
    from gaitexport.method.feet import _contact_range

    rng = np.random.default_rng(11)
    for trial in range(400):
        n, k = int(rng.integers(1, 30)), int(rng.integers(1, 60))
        lowest = rng.normal(0.0, 1e-2, (n, k))
        lowest[rng.random(n) < 0.2] = -1.0  # no feasible angle
        lowest[rng.random(n) < 0.2] = 1.0  # every angle feasible
        if trial % 4 == 0:
            lowest[:, [0, -1]] = 1.0
        pitch = rng.uniform(-np.pi / 2, np.pi / 2, (n, k))
        pitch[rng.random((n, k)) < 0.2] = 0.25  # ties
        for mine, theirs in zip(_contact_range(lowest, pitch), _whole_grid_contact_range(lowest, pitch)):
            np.testing.assert_array_equal(mine, theirs)


def test_first_clear_toe_angle_is_the_whole_grids():
    """The coarse-then-fine search of the toe angles gives the whole grid's first clear angle (or its
    last), index for index, for tips that rise over the grid, that peak and fall below the ground,
    that peak between two coarse angles and that never clear."""
    from gaitexport.method.feet import _TOE_COS, _TOE_GRID, _TOE_SIN, GROUND_ROUNDING, _first_clear, _toe_tip_heights

    rng = np.random.default_rng(12)
    m = 4000
    pitch = rng.uniform(-1.2, 1.2, m)  # the foot's pitch in the world, toe up positive
    forward, up = np.sin(pitch), np.cos(pitch)
    length = rng.uniform(0.02, 0.08, m)
    lowest_needed = length * rng.uniform(0.0, 1.1, m)
    ball = -lowest_needed
    # tips whose height peaks within the grid, just above the ground or below it, between coarse angles
    peak = rng.uniform(np.radians(5.0), np.radians(80.0), 400)
    forward[:400], up[:400] = np.cos(peak), np.sin(peak)  # the tip's height: ball + length cos(angle - peak)
    ball[:400] = -length[:400] + rng.choice([-2e-9, -1e-9, 0.0, 2e-9, 1e-7], 400)
    tip = _toe_tip_heights(ball, forward, up, length, _TOE_COS, _TOE_SIN)
    below = tip[:, 0] < -GROUND_ROUNDING
    every = tip[below] >= -GROUND_ROUNDING
    expected = np.where(every.any(axis=1), np.argmax(every, axis=1), _TOE_GRID.size - 1)
    peaked = expected[:np.count_nonzero(below[:400])]
    assert below.sum() > m // 2 and 0 < (expected == _TOE_GRID.size - 1).sum() < below.sum()
    assert 20 < ((peaked % 10 != 0) & (peaked < _TOE_GRID.size - 1)).sum()  # found between two coarse angles
    np.testing.assert_array_equal(_first_clear(ball[below], forward[below], up[below], length[below]), expected)


def test_kept_foot_rotations_follow_new_ankle_angles(database):
    """The foot's rotations kept for the toe angles and the toe clearance (Motion.memo with the ankle
    angles as an input) are made again for a new ankle angles array: the clearance then is a fresh
    copy's, and differs from the first."""
    from dataclasses import replace

    from gaitexport.method.feet import toe_clearance

    walk = _walk(database, "lucy.glb", cycles=1)
    first = toe_clearance(walk)
    walk.ankle_angles = walk.ankle_angles + np.radians(5.0)
    moved = toe_clearance(walk)
    assert moved == toe_clearance(replace(walk)) and abs(moved - first) > 1e-3
