"""Feet on the ground, as an outside reader sees them: the written UsdSkel walk read back with USD's own
skeleton query (tests/walk_figures.py) at 120 frames per second; the contact points still while on the
ground, the joints' speeds and accelerations, the pelvis's forward speed, the knee in swing and in
mid-stance, the events where the feet are; the mean speed the hypothesis's, the walk continuous over
cycles, loops; the feet's figures the report prints; Blender's importers."""

from __future__ import annotations

import numpy as np
import pytest
import walk_figures

from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import default_step_spacing
from gaitexport.pipeline import RunSettings, generate
from gaitexport.targets import load_target
from gaitexport.targets.target import TargetOptions

from paths import FIXTURES, ROOT

TARGETS = ["lucy.glb", *sorted(p.name for p in FIXTURES.glob("*.json"))]
DRIFT_MM = 5.0
WALKS = {"lucy": ["lucy.glb", "--step", "35", "--spacing", "4"],
         "adult": ["man1.json", "--step", "70", "--spacing", "10"],
         "bent": ["lucy.glb", "--stance", "30/-60", "--step", "50"]}
"""The walks of issue 1 of round 3: Lucy, an adult at a long step, a bent stance."""


def _walk(database, name: str, cycles: int = 2):
    target, _ = load_target(FIXTURES / name, TargetOptions())
    step, spacing = (0.35, 0.04) if name.startswith("lucy") else default_step_spacing(database, target.skeleton)
    return generate(database, target, Hypotheses(step=step, spacing=spacing), RunSettings(fps=60, cycles=cycles))


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Each of :data:`WALKS` written at 120 fps (usda, with its .sto, .c3d and .csv), its report, and its
    figures read back by USD's API."""
    folder = tmp_path_factory.mktemp("walks")
    made = {}
    for name, argv in WALKS.items():
        report = _main([str(FIXTURES / argv[0]), *argv[1:], "--fps", "120", "--format", "usda,mot,c3d,csv", "--json",
                        "-o", str(folder / name)])
        made[name] = (report, walk_figures.read(folder / f"{name}.usda"), folder / name)
    return made


@pytest.mark.parametrize("name", list(WALKS))
def test_the_contact_points_stay_where_they_touch_the_ground(written, name):
    """Heel, ball and toe tip: each moves at most 5 mm horizontally while within 3 mm of the ground
    (the walk's foot rolls over them: heel rocker, flat foot, forefoot rocker); no joint below -1 mm."""
    _, figures, _ = written[name]
    for side in ("left", "right"):
        for part in ("Heel", "Ball", "Toe"):
            assert figures.drift(part, side) <= DRIFT_MM * 1e-3, f"{name} {side} {part}: {figures.drift(part, side):.4f} m"
    assert figures.lowest() >= -1e-3


@pytest.mark.parametrize("name", ["lucy", "adult", pytest.param("bent", marks=pytest.mark.xfail(
    strict=True, reason="known (docs/method.md): the bent walk's heel comes down within 4 mm of the ground still "
                        "moving forward at 2.2 m/s and travels 23 mm within 5 mm of it"))])
def test_the_heel_comes_to_rest_before_it_reaches_the_ground(written, name):
    """Within 5 mm of the ground (a looser rule than the drift's 3 mm: a heel that hovers just above
    3 mm while it slides, or comes down fast, is seen), the heel travels at most 2 mm."""
    _, figures, _ = written[name]
    for side in ("left", "right"):
        assert figures.drift("Heel", side, height=0.005) <= 2e-3, f"{side}: {figures.drift('Heel', side, 0.005):.4f} m"


@pytest.mark.parametrize("name", list(WALKS))
def test_no_joint_snaps(written, name):
    """Ankle and knee angle speeds at most 600 and 700 deg/s (a person's ankle stays within a few hundred),
    no joint accelerating faster than 250 m/s^2, the pelvis's forward speed within 0.4 of its mean."""
    _, figures, _ = written[name]
    for side in ("left", "right"):
        assert figures.peak_speed(figures.ankle(side)) <= 600.0
        assert figures.peak_speed(figures.knee(side)) <= 700.0
    assert figures.peak_acceleration() <= 250.0
    assert figures.pelvis_speed_range() <= 0.4


@pytest.mark.parametrize("name", ["lucy", "adult"])
def test_the_knee_peaks_in_swing_and_the_adult_stands_upright(written, name):
    """The knee's peak flexion 0.06-0.20 of the cycle after that side's toe-up (a person's: about 0.1); the
    adult's knee at most 15 deg at some instant of mid-stance (a person's: near 5-10; crouch gait: above 20)."""
    _, figures, _ = written[name]
    for side in ("left", "right"):
        assert 0.06 <= figures.knee_peak_after_toe_off(side) <= 0.20, side
        if name == "adult":
            assert figures.knee_mid_stance(side) <= 15.0, side


@pytest.mark.parametrize("name", list(WALKS))
def test_the_events_of_every_file_are_where_the_feet_are(written, name):
    """The .sto's and the .c3d's events (read by OpenSim's table rows and by ezc3d) within 2 frames at
    120 fps of the heel-down and toe-up the USD reader sees, four per cycle, and the CSV's contacts the
    same."""
    import ezc3d

    report, figures, prefix = written[name]
    seen = {(side, kind): times for side in ("left", "right")
            for kind, times in (("foot_strike", figures.strikes(side)), ("foot_off", figures.offs(side)))}
    sto = np.loadtxt(f"{prefix}_events.sto", skiprows=next(k for k, line in enumerate(open(f"{prefix}_events.sto"))
                                                            if line.startswith("endheader")) + 2)
    columns = ["left_foot_strike", "left_foot_off", "right_foot_strike", "right_foot_off"]
    from_sto = {(c.rsplit("_", 2)[0], "foot_" + c.rsplit("_", 1)[1]): list(sto[sto[:, 1 + k] == 1, 0])
                for k, c in enumerate(columns)}
    c3d = ezc3d.c3d(f"{prefix}.c3d")["parameters"]["EVENT"]
    contexts, labels = c3d["CONTEXTS"]["value"], c3d["LABELS"]["value"]
    times = np.array(c3d["TIMES"]["value"])[1]
    from_c3d = {}
    for context, label, time in zip(contexts, labels, times):
        from_c3d.setdefault((context.lower(), "foot_strike" if label == "Foot Strike" else "foot_off"), []).append(time)
    for key, found in seen.items():
        assert len(found) >= 1, key
        for source in (from_sto, from_c3d):
            written_times = source.get(key, [])
            for t in found:
                assert min(abs(np.array(written_times) - t)) <= 2.0 / 120.0, (name, key, t, written_times)
    cycles = figures.frames / figures.fps / report["timing"]["duration_s"]
    assert sum(len(v) for v in from_sto.values()) >= 4 * int(cycles)


WALK_CHECK = ROOT.parent / "shared" / "tools" / "walk_check.py"
"""The project's outside reader of a written walk (USD's API, not ours nor tests/walk_figures.py)."""


@pytest.mark.skipif(not WALK_CHECK.is_file(), reason=f"the outside reader {WALK_CHECK} is not beside the repository")
@pytest.mark.parametrize("name", list(WALKS))
def test_the_outside_reader_sees_the_same_walk(written, name):
    """``../shared/tools/walk_check.py`` on each written .usda: the issue's limits on its own figures, and
    our reader's figures (above) the same to the digits it prints (0.01 mm, 0.1 deg/s and m/s^2, 0.001 of
    the mean speed and of the cycle, 0.1 ms)."""
    import json
    import subprocess
    import sys

    _, figures, prefix = written[name]
    run = subprocess.run([sys.executable, str(WALK_CHECK), f"{prefix}.usda"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    seen = json.loads(run.stdout.strip().splitlines()[-1])
    assert seen["min_height_mm"] >= -1.0 and seen["peak_joint_acceleration_m_s2"] <= 250.0
    assert seen["pelvis_speed_range_over_mean"] <= 0.4
    assert seen["min_height_mm"] == pytest.approx(figures.lowest() * 1e3, abs=0.006)
    assert seen["pelvis_speed_range_over_mean"] == pytest.approx(figures.pelvis_speed_range(), abs=6e-4)
    assert seen["peak_joint_acceleration_m_s2"] == pytest.approx(figures.peak_acceleration(), abs=0.06)
    for side, letter in (("left", "L"), ("right", "R")):
        theirs = seen[letter]
        for part, drift_mm in theirs["contact_drift_mm"].items():
            assert drift_mm <= DRIFT_MM and drift_mm == pytest.approx(figures.drift(part.title(), side) * 1e3, abs=0.006)
        assert theirs["ankle_peak_speed_deg_s"] <= 600.0 and theirs["knee_peak_speed_deg_s"] <= 700.0
        assert theirs["ankle_peak_speed_deg_s"] == pytest.approx(figures.peak_speed(figures.ankle(side)), abs=0.06)
        assert theirs["knee_peak_speed_deg_s"] == pytest.approx(figures.peak_speed(figures.knee(side)), abs=0.06)
        assert theirs["knee_peak_after_toe_off"] == pytest.approx(figures.knee_peak_after_toe_off(side), abs=6e-4)
        if name != "bent":
            assert 0.06 <= theirs["knee_peak_after_toe_off"] <= 0.20
        if name == "adult":
            assert theirs["knee_midstance_min_deg"] <= 15.0
        np.testing.assert_allclose(theirs["strike_times_s"], figures.strikes(side), atol=6e-5)
        np.testing.assert_allclose(theirs["off_times_s"], figures.offs(side), atol=6e-5)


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
    """The report's feet figures, from the glTF written: every contact point's drift on the ground at most
    5 mm, nothing below -1 mm (the joints and the feet's meshes), the toe clearance in mid-swing 0.5-3 cm."""
    hypotheses = ["--step", "35", "--spacing", "4"] if name.startswith("lucy") else []
    report = _main([str(FIXTURES / name), *hypotheses, "--fps", "30", "-o", str(tmp_path / "w"), "--format", "glb", "--json"])
    feet = report["feet"]
    assert feet["max_penetration_mm"] <= 1.0 and feet["lowest_vertex_mm"] >= -1.0
    for side in ("left", "right"):
        for point in ("heel", "ball", "toe"):
            assert feet[side][f"{point}_drift_mm"] <= DRIFT_MM, (side, point)
        assert 0.5 <= feet[side]["toe_clearance_cm"] <= 3.0


def test_the_reported_drift_is_what_usd_shows(written):
    """The report's drift of each contact point (measured on the glTF the writer builds) is the USD
    reader's, within 0.05 mm (float32 and the two formats' rounding)."""
    report, figures, _ = written["adult"]
    for side in ("left", "right"):
        for point, part in (("heel", "Heel"), ("ball", "Ball"), ("toe", "Toe")):
            assert report["feet"][side][f"{point}_drift_mm"] == pytest.approx(figures.drift(part, side) / 1e-3, abs=0.05)


def test_main_command_prints_the_feet(tmp_path):
    out = _main([str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "-o", str(tmp_path / "w"), "--format", "usda"])
    assert "feet     left: on the ground the heel moves " in out and "lowest vertex of the feet's meshes" in out


def test_feet_metrics_see_a_sliding_foot():
    """The metrics are not blind: a heel that slides 1 cm while on the ground, and a toe 8 mm under the
    ground, are reported."""
    from gaitexport.method.feet import feet_metrics

    time = np.linspace(0.0, 1.0, 101)
    still = np.zeros((101, 3))
    on_then_off = np.c_[np.zeros((101, 2)), np.where(time < 0.6, 0.0, 0.05)]
    swing = {side: np.where(time < 0.6, np.nan, (time - 0.6) / 0.4) for side in ("left", "right")}
    clean = feet_metrics(time, swing, {side: (on_then_off, on_then_off, on_then_off) for side in swing}, None)
    sliding = on_then_off + np.c_[0.01 * np.minimum(time, 0.5) / 0.5, np.zeros(101), np.zeros(101)]
    sunk = still - [0.0, 0.0, 0.008]
    spoiled = feet_metrics(time, swing, {"left": (sliding, on_then_off, sunk), "right": (on_then_off,) * 3}, -0.009)
    assert clean["left"]["heel_drift_mm"] == 0.0 and spoiled["left"]["heel_drift_mm"] == pytest.approx(10.0, abs=1e-6)
    assert clean["max_penetration_mm"] == 0.0 and spoiled["max_penetration_mm"] == pytest.approx(8.0, abs=1e-9)
    assert spoiled["lowest_vertex_mm"] == pytest.approx(-9.0)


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
    assert report["feet"]["left"]["heel_drift_mm"] <= DRIFT_MM and report["feet"]["max_penetration_mm"] <= 1.0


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


def test_the_feet_follow_the_donors_pitch_and_push_off(database):
    """The planned feet keep the donors' pitch (toe up at the strike, toe down past 25 deg at the foot off);
    the ankle plantarflexes at the push-off (the ankle angle's least, about the foot off, below -5 deg, as
    the donors' feet do) and dorsiflexes in late stance (above +5 deg), within Gait2392's range."""
    from gaitexport.method.stance import events_of

    walk = _walk(database, "man1.json")
    pitch = np.degrees(walk.placement.pitch[:, 0])
    events = events_of(walk.retargeted)
    strike, off = (int(round(t * walk.fps)) for t in (events.strike_time, events.off_time))
    assert pitch[strike] > 3.0 and pitch[off] < -25.0
    ankle = np.degrees(walk.ankle_angles[:, 1])  # the left's
    assert ankle[off - 3:off + 6].min() < -5.0 and ankle[strike:off].max() > 5.0
    assert -40.0 <= np.degrees(walk.ankle_angles).min() and np.degrees(walk.ankle_angles).max() <= 30.0


def test_without_foot_data_the_feet_take_a_textbook_pitch(database, tmp_path):
    """A database whose walks have no foot member: the feet take the textbook's pitch, and still roll over
    the ground with their contact points still (written and read back by USD's API)."""
    from gaitexport.database.document import whole_document, write_database

    document = whole_document(database)
    for record in document["walks"]:
        record.pop("foot", None)
    bare = write_database(document, tmp_path / "bare.json")
    _main([str(FIXTURES / "man1.json"), "--db", str(bare), "--fps", "120", "--format", "usda", "-o", str(tmp_path / "w")])
    figures = walk_figures.read(tmp_path / "w.usda")
    for side in ("left", "right"):
        assert max(figures.drift(part, side) for part in ("Heel", "Ball", "Toe")) <= DRIFT_MM * 1e-3
    assert figures.lowest() >= -1e-3


def test_descriptor_foot_length_is_used_and_recorded(tmp_path, database):
    """A descriptor's foot (cm, per side) sets the feet; the record's descriptor carries it; without it,
    0.31 of the leg. A foot_shape sets where the heel and the ball lie about the ankle, and comes back
    the same from the record's descriptor."""
    import json

    from gaitexport.errors import SkeletonError
    from gaitexport.method.feet import feet_of
    from gaitexport.model.foot import ANKLE_HEIGHT_RATIO, FOOT_LENGTH_RATIO
    from gaitexport.targets.descriptor import descriptor_from_target, load_descriptor, target_from_document

    document = json.loads((FIXTURES / "man1.json").read_text()) | {"foot": {"left": 26.0, "right": 25.5}}
    path = tmp_path / "man_feet.json"
    path.write_text(json.dumps(document))
    target = load_descriptor(path)
    feet = feet_of(target)
    assert feet["left"].length == pytest.approx(0.26) and feet["right"].length == pytest.approx(0.255)
    assert feet["left"].height == pytest.approx(ANKLE_HEIGHT_RATIO * target.skeleton.leg_length)
    assert descriptor_from_target(target)["foot"] == {"left": 26.0, "right": 25.5}
    assert "foot_shape" not in descriptor_from_target(target)
    plain = load_descriptor(FIXTURES / "man1.json")
    assert feet_of(plain)["left"].length == pytest.approx(FOOT_LENGTH_RATIO * plain.skeleton.leg_left)
    shape = {"ankle_height": 7.0, "heel": 5.0, "ball": 14.0, "ball_height": 2.0}
    path.write_text(json.dumps(document | {"foot_shape": {"left": shape, "right": shape}}))
    shaped = feet_of(load_descriptor(path))["left"]
    assert shaped.heel == pytest.approx([-0.05, 0.0, -0.07]) and shaped.ball == pytest.approx([0.14, 0.0, -0.05])
    assert shaped.toes == pytest.approx([0.07, 0.0, -0.02]) and shaped.sole_ball == pytest.approx([0.14, 0.0, -0.07])
    again = target_from_document(descriptor_from_target(load_descriptor(path)), "again")
    for side in ("left", "right"):
        for point in ("heel", "ball", "toes"):
            np.testing.assert_allclose(getattr(again.feet[side], point), getattr(feet_of(load_descriptor(path))[side], point),
                                       atol=1e-9)
    path.write_text(json.dumps(document | {"foot_shape": {"left": shape | {"ball": 22.0}, "right": shape}}))
    with pytest.raises(SkeletonError, match="/foot_shape/left/ball"):
        load_descriptor(path)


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
def test_the_planned_feet_do_not_follow_the_kernels_last_bits(database, step):
    """Angles moved by 1e-13 rad (another processor's kernels) give the same ankle and toe angles at the
    resolution the pipeline keeps them: the feet are planned, not searched."""
    from gaitexport.method.contacts import SIDES
    from gaitexport.method.feet import ankle_rotations
    from gaitexport.model.chain import chain_rotations
    from gaitexport.units import ANGLE_DECIMALS, quantised

    target, _ = load_target(FIXTURES / "lucy.glb", TargetOptions())
    walk = generate(database, target, Hypotheses(step=step, spacing=0.04))
    nudged = walk.angles + 1e-13 * np.random.default_rng(7).standard_normal(walk.angles.shape)
    shanks = chain_rotations(nudged)
    again = np.stack([ankle_rotations(shanks[f"shank_{side}"], walk.placement.pitch[:, SIDES.index(side)])[1]
                      for side in ("right", "left")], axis=1)
    assert np.array_equal(quantised(again, ANGLE_DECIMALS), walk.ankle_angles)


def test_blender_sees_the_toes_where_the_toe_clearance_is_measured(tmp_path, database):
    """The toe tips' heights over the walk as Blender's own glTF importer evaluates the written glb
    equal those the plan puts them at (the sweep's toe clearance is taken from them), within 0.5 mm at
    every frame, and their lowest in mid-swing is that score within 0.05 cm."""
    bpy = pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    from gaitexport.method.feet import MID_SWING, foot_points, toe_clearance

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
    planned = foot_points(walk.placement, walk.toe_angles, walk.feet)
    lowest = []
    for k, side in enumerate(names):
        assert np.abs(np.array(seen[side]) - planned[side][2][:, 2]).max() < 5e-4, side
        swing = walk.placement.swing[:, k]
        lowest.append(min(h for h, s in zip(seen[side], swing) if MID_SWING[0] <= s <= MID_SWING[1]))
    assert min(lowest) == pytest.approx(toe_clearance(walk.placement, walk.toe_angles, walk.feet), abs=5e-4)


def test_settling_the_events_leaves_a_double_support(database):
    """Lucy at a 30 cm step, 6 cm spacing and a 46 cm stance height takes donors whose double supports
    settling the events used to close to 0.00003 of the cycle: the pelvis then jumped between the feet,
    the swing's lift came out at 8.5 m and the inverse kinematics missed by 488 mm. The settled events now
    keep at least MIN_DOUBLE_SUPPORT of it, and the walk solves to 0.1 mm with its feet planted."""
    from gaitexport.method.contacts import MIN_DOUBLE_SUPPORT
    from gaitexport.method.stance import events_of

    target, _ = load_target(FIXTURES / "lucy.glb", TargetOptions())
    walk = generate(database, target, Hypotheses(step=0.30, spacing=0.06, stance_height=0.46), RunSettings(fps=60))
    double = events_of(walk.retargeted).stance / walk.retargeted.duration - 0.5
    assert double >= MIN_DOUBLE_SUPPORT - 1e-9 and walk.ik.max_error <= 1e-4
    assert max(walk.plan.lift.values()) < 0.05
