"""The HDM05 sneaking walks (Acclaim ASF + AMC): the reader, its outside check and its robustness."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture.asf import asf_trial, read_asf, skeleton_of
from gaitexport.capture.labels import builtin_maps
from gaitexport.errors import CaptureError

from paths import DATA

SNEAK = DATA / "hdm05-sneak"
real_data = pytest.mark.skipif(not SNEAK.is_dir(), reason=f"the HDM05 sneaking walks are not at {SNEAK}")
CLIPS = sorted(p for p in SNEAK.glob("*") if p.suffix.lower() == ".amc") if SNEAK.is_dir() else []


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rows of two (n, 3) arrays, degrees (atan2 of cross and dot)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1)))


@real_data
def test_thirteen_clips_of_four_actors_one_in_capitals() -> None:
    assert len(CLIPS) == 13
    assert any(p.suffix == ".AMC" for p in CLIPS)
    assert sorted({skeleton_of(p).name for p in CLIPS}) == ["HDM_bd.asf", "HDM_bk.asf", "HDM_dg.asf", "HDM_mm.asf"]


@real_data
def test_units_give_the_femur_in_centimetres() -> None:
    skeleton = read_asf(SNEAK / "HDM_bd.asf")
    femur = skeleton.bones[skeleton.index("lfemur")]
    assert femur.length == pytest.approx(7.34031 / 0.45 * 0.0254, abs=1e-9)  # 41.43 cm
    trial = asf_trial(CLIPS[0], builtin_maps())
    lengths = np.linalg.norm(trial.joints["hip_left"] - trial.joints["knee_left"], axis=1)
    np.testing.assert_allclose(lengths, 0.41433, atol=5e-5)
    assert trial.rate == 120.0 and trial.subject == "HDM_bd" and trial.n_frames == 232
    # Y up: the pelvis stands 0.80-0.95 m above the ankles' lowest point.
    height = np.median(trial.joints["pelvis"][:, 1]) - trial.joints["ankle_left"][:, 1].min()
    assert 0.70 < height < 0.85


def _stance(ankle: np.ndarray, rate: float) -> np.ndarray:
    """Frames where the ankle moves at under 0.25 m/s over the ground (X-Z plane)."""
    return np.linalg.norm(np.gradient(ankle[:, [0, 2]], axis=0), axis=1) * rate < 0.25


@real_data
@pytest.mark.parametrize("clip", CLIPS, ids=[p.stem[:24] for p in CLIPS])
def test_knee_flexion_in_stance_is_the_published_one(clip: Path) -> None:
    """DESIGN.md §7's outside check: median knee flexion in stance 35-63 deg per clip, never under 19."""
    joints = asf_trial(clip, builtin_maps()).joints
    flexion = []
    for side in ("left", "right"):
        knee = _angle(joints[f"knee_{side}"] - joints[f"hip_{side}"], joints[f"ankle_{side}"] - joints[f"knee_{side}"])
        flexion.append(knee[_stance(joints[f"ankle_{side}"], 120.0)])
    flexion = np.concatenate(flexion)
    assert len(flexion) > 100
    assert 34.0 <= np.median(flexion) <= 64.0
    assert flexion.min() >= 18.5


def _copy_pair(tmp_path: Path, asf_text: str, amc_text: str) -> Path:
    (tmp_path / "HDM_xx.asf").write_text(asf_text, encoding="latin-1")
    amc = tmp_path / "HDM_xx_walk_120.amc"
    amc.write_text(amc_text, encoding="latin-1")
    return amc


@real_data
@pytest.mark.parametrize(
    ("break_asf", "break_amc", "says"),
    [
        (lambda s: s, lambda s: s.replace("ltibia 75.1288", "ltibia 75.1288 3"), "line"),
        (lambda s: s, lambda s: s.replace("ltibia 75.1288", "ltibia abc"), "non-numeric"),
        (lambda s: s, lambda s: s.replace("lfemur -24.5309 1.87449 -6.55342\n", "", 1), "has no lfemur"),
        (lambda s: s, lambda s: s.replace("\n2\n", "\n5\n", 1), "frame 5 after frame 1"),
        (lambda s: s, lambda s: s.split("\n1\n")[0], "no frame"),
        (lambda s: s.replace("lfemur ltibia", "lfemur lshin"), lambda s: s, "unknown or repeated bone"),
        (lambda s: s.replace("length 0.45", "length -1"), lambda s: s, "non-positive length unit"),
        (lambda s: s.replace("axis 0 0 20  XYZ", "axis 0 0 20  XYW"), lambda s: s, "permutation"),
        (lambda s: s.replace("name ltibia", "name lfemur"), lambda s: s, "named twice"),
        (lambda s: s.replace("name ltibia", "name ltib"), lambda s: s, "unknown or repeated"),
    ],
)
def test_a_broken_pair_ends_in_one_line_naming_the_file(
    tmp_path: Path, break_asf, break_amc, says: str
) -> None:
    asf = (SNEAK / "HDM_bd.asf").read_text(encoding="latin-1")
    amc = CLIPS[0].read_text(encoding="latin-1")
    path = _copy_pair(tmp_path, break_asf(asf), break_amc(amc))
    with pytest.raises(CaptureError) as error:
        asf_trial(path, builtin_maps())
    message = str(error.value)
    assert "\n" not in message and says in message and "HDM_xx" in message


def test_a_motion_without_its_skeleton_says_where_to_put_it(tmp_path: Path) -> None:
    amc = tmp_path / "walk.amc"
    amc.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\n", encoding="ascii")
    with pytest.raises(CaptureError, match="no Acclaim .asf skeleton"):
        asf_trial(amc, builtin_maps())


@real_data
def test_fuzzed_pairs_end_in_a_trial_or_one_line(tmp_path: Path) -> None:
    """Seeded: 60 mutations (a byte changed, a line dropped or cut, a token doubled) of the ASF or the
    first 40 frames of an AMC; each reads or raises a CaptureError."""
    rng = np.random.default_rng(20250615)
    asf = (SNEAK / "HDM_bd.asf").read_bytes()
    amc = b"\n".join(CLIPS[0].read_bytes().split(b"\n")[: 3 + 40 * 30])
    outcomes = {"read": 0, "error": 0}
    for _ in range(60):
        texts = [asf, amc]
        target = int(rng.integers(2))
        lines = texts[target].split(b"\n")
        k = int(rng.integers(len(lines)))
        kind = int(rng.integers(4))
        if kind == 0:
            line = bytearray(lines[k] or b" ")
            line[int(rng.integers(len(line)))] = int(rng.integers(256))
            lines[k] = bytes(line)
        elif kind == 1:
            del lines[k]
        elif kind == 2:
            lines[k] = lines[k][: int(rng.integers(len(lines[k]) + 1))]
        else:
            lines[k] = lines[k] + b" " + lines[k].split(b" ")[-1]
        texts[target] = b"\n".join(lines)
        (tmp_path / "HDM_xx.asf").write_bytes(texts[0])
        (tmp_path / "HDM_xx_walk_120.amc").write_bytes(texts[1])
        try:
            trial = asf_trial(tmp_path / "HDM_xx_walk_120.amc", builtin_maps())
        except CaptureError as error:
            assert "\n" not in str(error)
            outcomes["error"] += 1
        else:
            assert trial.n_frames >= 4
            outcomes["read"] += 1
    assert outcomes["read"] > 10 and outcomes["error"] > 5


def _sneak_cycles():
    from gaitexport.capture.cycles import extract_cycles

    found, rejected = [], []
    for clip in CLIPS:
        cycles, rejections = extract_cycles(asf_trial(clip, builtin_maps()))
        found.extend(cycles)
        rejected.extend(rejections)
    return found, rejected


@real_data
def test_two_step_clips_give_rotated_ankle_loops() -> None:
    """One swing per foot per clip (bk 004 and 005: none of the left, whose swing peak is cut by the clip
    edge, so 24 loops in all): a cycle is the ankle's one full loop, begun at point 1, kept when the
    part missing is bridged (at most 50 ms) or its opening spread (at most 3.5 cm), and its pelvis
    path turns by at most 7 deg (12 loops turn 7.3-16.4 deg, actor bd's all of them)."""
    from gaitexport.capture.cycles import MAX_BRIDGE_S, MAX_HEADING_CHANGE_DEG, MAX_LOOP_GAP

    found, rejected = _sneak_cycles()
    assert len(found) == 7
    assert sorted({c.subject for c in found}) == ["HDM_bk", "HDM_dg", "HDM_mm"]
    assert len({c.source for c in found}) == 5
    opened = [r for r in rejected if "is open by" in r.reason]
    turning = [r for r in rejected if r.reason.startswith("turning")]
    assert len(opened) == 5 and len(turning) == 12 and len(found) + len(rejected) == 24
    assert all("(at most 7 deg for straight walking)" in r.reason for r in turning) and MAX_HEADING_CHANGE_DEG == 7
    for cycle in found:
        # The poulaine ends where it starts (the opening spread over the joined part) and has no jump.
        assert np.linalg.norm(cycle.poulaine[-1] - cycle.poulaine[0]) < 1e-9
        assert np.abs(np.diff(cycle.poulaine, axis=0)).max() < 0.02
        assert cycle.points[0] == 0 and not cycle.events_from_file
        assert 1.7 < cycle.duration < 2.6 and 0.4 < cycle.speed < 1.0
        hip, knee = np.degrees(cycle.stance_angles)
        # Bent stance at point 3 (paper's conventions: hip flexed, knee negative).
        assert 15 < hip < 40 and -70 < knee < -30
        assert np.degrees(cycle.heading_change) < 7
    assert MAX_LOOP_GAP == 0.035 and MAX_BRIDGE_S == 0.05
    assert sum(c.filled_gaps > 0 for c in found) == 6  # bridged; one (bk 004 right) spread
    assert all(type(r.frames[0]) is int for r in rejected)


def _femur_made(tmp_path: Path, ratio: float) -> Path:
    """HDM_mm's clip 012 with its left femur made ``ratio`` times its right one (in a copy of its ASF)."""
    clip = next(p for p in CLIPS if "_012_" in p.name)
    text = (SNEAK / "HDM_mm.asf").read_text(encoding="latin-1")
    skeleton = read_asf(SNEAK / "HDM_mm.asf")
    right = skeleton.bones[skeleton.index("rfemur")].length
    block = text[text.index("name lfemur") :]
    old = block[block.index("length") : block.index("\n", block.index("length"))]
    (tmp_path / "HDM_mm.asf").write_text(text.replace(old, f"length {right * ratio / 0.0254 * 0.45:.6f}", 1),
                                         encoding="latin-1")
    (tmp_path / clip.name).write_bytes(clip.read_bytes())
    return tmp_path / clip.name


@real_data
def test_a_left_femur_longer_by_16_percent_refuses_the_trial_and_7_percent_is_warned_of(tmp_path: Path) -> None:
    """HDM_mm's femurs (1.5 % apart) made 52 vs 45 cm apart: no person's (the 28 of the default database
    differ by at most 4.8 %): the trial is refused with the figure; made 7 % apart, its cycles are kept
    and say so; the symmetric ones do not."""
    from gaitexport.capture.cycles import MAX_ASYMMETRY, WARN_ASYMMETRY, extract_cycles

    clip = next(p for p in CLIPS if "_012_" in p.name)
    symmetric, _ = extract_cycles(asf_trial(clip, builtin_maps()))
    assert symmetric and all(c.warnings == [] for c in symmetric)
    assert symmetric[0].asymmetry["femur"] == pytest.approx(0.0152, abs=1e-3)
    with pytest.raises(CaptureError) as refused:
        extract_cycles(asf_trial(_femur_made(tmp_path, 52 / 45), builtin_maps()))
    assert refused.value.field == "left-right asymmetry"
    assert refused.value.problem.startswith("left and right femurs differ by 16 % (")
    assert "more than 10 %, twice the worst of 28 persons (4.8 %)" in refused.value.problem
    assert MAX_ASYMMETRY == 0.10 and WARN_ASYMMETRY == 0.05
    found, _ = extract_cycles(asf_trial(_femur_made(tmp_path, 1.07), builtin_maps()))
    assert found
    for cycle in found:
        assert cycle.asymmetry["femur"] == pytest.approx(0.07, abs=2e-3)
        assert len(cycle.warnings) == 1 and "femurs differ by 7 %" in cycle.warnings[0]


PREDICT = DATA / "predictcpgait"


@pytest.mark.skipif(not PREDICT.is_dir(), reason=f"the predictcpgait data are not at {PREDICT}")
@pytest.mark.parametrize("leg", ["r", "l"])
def test_predictcpgait_pelvis_axes_of_the_converted_cycles_are_the_mat_files(leg: str) -> None:
    """The converted .mot's pelvis_tilt/list/rotation are the .mat's lower_torso_RZ/RX/RY exactly, as the
    authors' extractExperimentalData.m names them (jointi.pelvis.list = 1, rot = 2, tilt = 3); the tilt
    (RZ) has the largest second harmonic (it rises twice per cycle), the rotation (RY) the largest first;
    the durations are the script's contact times (timeICoff - timeICon)."""
    import re

    from scipy.io import loadmat

    from gaitexport.capture.mot import read_mot

    q = loadmat(PREDICT / f"ExperimentalData_{leg}.mat", squeeze_me=True, struct_as_record=False)
    qs = q["ExperimentalData"].Q.subject1.Qs
    names = list(qs.colheaders)
    script = (PREDICT / "extractExperimentalData.m").read_text(encoding="latin-1")
    block = script[script.index("strcmp(leg,'r')") :]
    block = block if leg == "r" else block[block.index("else") :]
    on, off = (np.array(re.search(rf"{key}\.subject1 =\s*\[([^\]]*)\]", block).group(1).split(","), dtype=float)
               for key in ("timeICon", "timeICoff"))
    files = sorted((PREDICT / "cycles_gait2392").glob(f"cp_child1_{leg}_cycle*.mot"))
    assert len(files) == qs.all.shape[2] == len(on)
    shares = []
    for k, path in enumerate(files):
        time, columns, _ = read_mot(path)
        for mot_name, mat_name in (("pelvis_tilt", "lower_torso_RZ"), ("pelvis_list", "lower_torso_RX"),
                                   ("pelvis_rotation", "lower_torso_RY")):
            np.testing.assert_allclose(np.degrees(columns[mot_name]), qs.all[:, names.index(mat_name), k], atol=1e-4)
        assert time[-1] == pytest.approx(off[k] - on[k], abs=1e-3)
        spectrum = {n: np.abs(np.fft.rfft(qs.all[:99, names.index(n), k]))[1:4] for n in
                    ("lower_torso_RX", "lower_torso_RY", "lower_torso_RZ")}
        shares.append({n: s / s.sum() for n, s in spectrum.items()})
    mean = {n: np.mean([s[n] for s in shares], axis=0) for n in shares[0]}
    assert max(mean, key=lambda n: mean[n][1]) == "lower_torso_RZ"
    assert max(mean, key=lambda n: mean[n][0]) == "lower_torso_RY"


@real_data
def test_db_build_prints_and_stores_the_asymmetry_warning_and_refuses_the_16_percent(tmp_path: Path) -> None:
    """The 7 % femurs of the test above, through ``db build``: each walk stores its asymmetry and warning,
    and the build prints the warning once per file; the 16 % ones are a rejected file, in one line."""
    import io
    import json

    from gaitexport.cli.main import main

    err = io.StringIO()
    assert main(["db", "build", str(_femur_made(tmp_path, 1.07)), "-o", str(tmp_path / "db.json"), "-q"],
                out=io.StringIO(), err=err) == 0
    lines = [line for line in err.getvalue().splitlines() if "femurs differ by 7 %" in line]
    assert len(lines) == 1 and "walk(s) kept" in lines[0]
    walks = json.loads((tmp_path / "db.json").read_text())["walks"]
    assert walks and all(w["asymmetry"]["femur"] == pytest.approx(0.07, abs=2e-3) for w in walks)
    assert all(w["provenance"]["licence"] == "CC-BY-SA-3.0" and w["timing"]["how"] == "measured" for w in walks)
    err = io.StringIO()
    assert main(["db", "build", str(_femur_made(tmp_path, 52 / 45)), "-o", str(tmp_path / "db16.json")],
                out=io.StringIO(), err=err) == 2
    lines = err.getvalue().splitlines()
    assert any("femurs differ by 16 %" in line for line in lines) and not (tmp_path / "db16.json").exists()
    assert lines[-1].startswith("gaitexport: error: ") and "no walk could be built from 1 file(s)" in lines[-1]


def test_cycle_tables_name_their_person_not_their_cycle() -> None:
    from gaitexport.capture.mot import subject_of

    assert subject_of(Path("cp_child1_l_cycle1.mot")) == "cp_child1"
    assert subject_of(Path("cp_child1_R_cycle12.mot")) == "cp_child1"
    assert subject_of(Path("crouch1.mot")) == "crouch1"
    assert subject_of(Path("_cycle1.mot")) == "_cycle1"
