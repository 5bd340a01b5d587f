"""OpenSim marker files (.trc): the walker written as a .trc gives the C3D's joint centres and cycles;
malformed headers and tables are refused in one line; the KU Leuven children's trials (Y up, walking
along +X and -X, NaN ends, no medial knee markers) give their cycles, their subject and lengths that
agree with the scaled model beside them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture import ReadOptions, read_trial
from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.joints import KNEE_TO_ANKLE_WIDTH, joint_centres
from gaitexport.capture.labels import builtin_maps
from gaitexport.capture.mot import read_osim_skeleton
from gaitexport.capture.trc import read_trc
from gaitexport.errors import CaptureError

import walker
from paths import DATA

LABELS = builtin_maps()
OPTIONS = ReadOptions(LABELS)
BCN = DATA / "predsim-cp"
REAL = pytest.mark.skipif(not BCN.is_dir(), reason=f"the KU Leuven captures are not at {BCN}")


@pytest.fixture(scope="module")
def walk():
    return walker.walk()


@pytest.fixture(scope="module")
def anatomical(walk):
    """The walker's ASIS, PSIS, epicondyles and malleoli, with a 0.3 s gap in one knee marker."""
    marks = walker.markers(walk, "anatomical")
    marks["LLEK"] = marks["LLEK"].copy()
    marks["LLEK"][150:180] = np.nan
    return marks


@pytest.mark.parametrize("units, empty_gaps", [("mm", False), ("m", True)])
def test_trc_gives_the_c3d_cycles(tmp_path, anatomical, units, empty_gaps):
    trc = walker.write_trc(tmp_path / "walk.trc", anatomical, units=units, empty_gaps=empty_gaps)
    c3d = walker.write_c3d(tmp_path / "walk.c3d", anatomical, first_frame=1)
    markers = read_trc(trc)
    assert markers.rate == walker.RATE and markers.first_frame == 1 and len(markers.markers) == len(anatomical)
    # Y up in the file: (x, z, -y) of the lab's; unseen frames NaN (written as NaN or as empty fields).
    np.testing.assert_allclose(markers.markers["LASIS"][:, 1], anatomical["LASIS"][:, 2], atol=6e-6)
    assert np.isnan(markers.markers["LLEK"][150:180]).all() and np.isfinite(markers.markers["LLEK"][:150]).all()
    from_trc, rejected_trc = extract_cycles(joint_centres(markers, LABELS))
    from_c3d, rejected_c3d = extract_cycles(joint_centres(read_c3d(c3d), LABELS))
    assert len(from_trc) == len(from_c3d) >= 4 and len(rejected_trc) == len(rejected_c3d)
    for a, b in zip(from_trc, from_c3d):
        assert a.side == b.side and a.frames == b.frames
        # The C3D stores float32 millimetres, the .trc 1e-5 of its unit: both within 0.01 mm.
        np.testing.assert_allclose(a.poulaine, b.poulaine, atol=1e-5)
        assert a.femur == pytest.approx(b.femur, abs=1e-5)


def test_knee_width_from_the_ankles_without_medial_knee_markers(tmp_path, walk):
    """Lateral knee and ankle markers with medial malleoli, no widths: the knee centre is the lateral
    marker moved medially by half of KNEE_TO_ANKLE_WIDTH x the measured ankle width + a marker radius."""
    marks = walker.markers(walk, "plug-in-gait")
    for s, side in (("L", "left"), ("R", "right")):
        outward = marks[f"{s}ANK"] - walk.joint_lab(f"ankle_{side}")
        marks[f"{s}MM"] = walk.joint_lab(f"ankle_{side}") - outward
    marks["LMEK"] = np.full_like(marks["LKNE"], np.nan)  # left empty, as in walking trials
    trial = joint_centres(read_trc(walker.write_trc(tmp_path / "pig.trc", marks)), LABELS)
    assert trial.methods["ankle_left"] == "mid-point of LANK and LMM"
    assert trial.methods["knee_left"].startswith("LKNE moved medially by half the knee width + marker radius")
    np.testing.assert_allclose(trial.joints["ankle_left"], walker_in_trc(walk.joint_lab("ankle_left")), atol=1e-6)
    # The walker's knee is 10 cm wide, its ankle 7 cm: 1.5 x 7 = 10.5 cm puts the centre 2.5 mm medial.
    offset = 0.5 * (KNEE_TO_ANKLE_WIDTH * walker.ANKLE_WIDTH - walker.KNEE_WIDTH)
    error = np.linalg.norm(trial.joints["knee_left"] - walker_in_trc(walk.joint_lab("knee_left")), axis=1)
    np.testing.assert_allclose(error, offset, atol=1e-5)


def walker_in_trc(lab: np.ndarray) -> np.ndarray:
    """The walker's lab positions in the axes write_trc uses (Y up)."""
    return np.stack([lab[:, 0], lab[:, 2], -lab[:, 1]], axis=1)


def _trc_text(tmp_path: Path, walk) -> str:
    return walker.write_trc(tmp_path / "good.trc", walker.markers(walk, "anatomical")).read_text()


@pytest.mark.parametrize("edit, field, problem", [
    (lambda t: t.replace("PathFileType", "FileType", 1), "PathFileType", "not an OpenSim .trc marker file"),
    (lambda t: t.replace("100.000000\t100.000000", "0.000000\t100.000000", 1), "DataRate", "frames per second"),
    (lambda t: t.replace("\tmm\t", "\tfurlong\t", 1), "Units", "unknown unit 'furlong'"),
    (lambda t: t.replace("\t14\tmm", "\t15\tmm", 1), "NumMarkers", "15 declared, 14 names in line 4"),
    (lambda t: t.replace("\t14\tmm", "\t-3\tmm", 1), "NumMarkers", "'-3' markers"),
    (lambda t: "\n".join(t.splitlines()[:5]) + "\n", "data", "no frames"),
    (lambda t: t.replace("\tX1\t", "\tA1\t", 1).replace("\t\tX1", "\t\tA1", 1), "line 5", "no coordinate names row"),
])
def test_malformed_headers_are_refused_naming_the_field(tmp_path, walk, edit, field, problem):
    path = tmp_path / "bad.trc"
    path.write_text(edit(_trc_text(tmp_path, walk)))
    with pytest.raises(CaptureError) as error:
        read_trc(path)
    assert error.value.field == field and problem in error.value.problem
    assert "\n" not in error.value.one_line()


def test_a_word_in_the_table_is_named_by_line_and_column_and_a_long_row_refused(tmp_path, walk):
    lines = _trc_text(tmp_path, walk).splitlines()
    words = lines[10].split("\t")
    words[7] = "twelve"
    path = tmp_path / "word.trc"
    path.write_text("\n".join(lines[:10] + ["\t".join(words)] + lines[11:]))
    with pytest.raises(CaptureError, match=r"word.trc: line 11, column 8: 'twelve' is not a number"):
        read_trc(path)
    path.write_text("\n".join(lines[:10] + [lines[10] + "\t1.0\t2.0\t3.0"] + lines[11:]))
    with pytest.raises(CaptureError, match=r"line 11: 45 values for 42 coordinates"):
        read_trc(path)


def test_infinite_values_are_unseen_and_a_file_never_seen_is_refused(tmp_path, walk):
    marks = walker.markers(walk, "anatomical")
    lines = walker.write_trc(tmp_path / "inf.trc", marks).read_text().splitlines()
    words = lines[20].split("\t")
    words[2] = "inf"  # LASIS's X of frame 15
    (tmp_path / "inf.trc").write_text("\n".join(lines[:20] + ["\t".join(words)] + lines[21:]))
    markers = read_trc(tmp_path / "inf.trc").markers
    assert np.isnan(markers["LASIS"][14, 0]) and np.isfinite(markers["LASIS"][13]).all()
    blind = {name: np.full_like(v, np.nan) for name, v in marks.items()}
    with pytest.raises(CaptureError, match="no marker is seen in any frame"):
        read_trc(walker.write_trc(tmp_path / "blind.trc", blind))


# --- the KU Leuven children -------------------------------------------------------------------

@pytest.fixture(scope="module")
def bcn():
    """Per person, the cycles of its trials and the scaled model beside them."""
    found = {}
    for person in ("bcn_cp1", "bcn_cp2"):
        cycles, rejections, extras = [], [], []
        for path in sorted((BCN / person).glob("*.trc")):
            trial, extra = read_trial(path, OPTIONS)
            kept, rejected = extract_cycles(trial)
            cycles += kept
            rejections += rejected
            extras.append((trial, extra))
        found[person] = (cycles, rejections, extras, read_osim_skeleton(next((BCN / person).glob("*.osim"))))
    return found


@REAL
def test_bcn_trials_name_their_person_and_model(bcn):
    for person, (cycles, _, extras, _) in bcn.items():
        assert {c.subject for c in cycles} == {person}
        assert all(extra["model"]["source"].endswith("_PredSim_noSphere.osim") for _, extra in extras)


@REAL
def test_bcn_directions_y_up_and_cycles(bcn):
    cycles, rejections, extras, _ = bcn["bcn_cp1"]
    # Y up; trials 06, 12 and 16 walk along -X, the others +X: every poulaine has its step forward.
    assert all(c.poulaine[c.points[1], 0] > 0.15 > -0.15 > c.poulaine[c.points[3], 0] for c in cycles)
    travel = {}
    for trial, _ in extras:
        x = trial.joints["pelvis"][:, 0]
        seen = x[np.isfinite(x)]
        travel[trial.source.name[7:9]] = seen[-1] - seen[0]
    assert sorted(k for k, x in travel.items() if x < -4) == ["06", "12", "16"]
    assert sorted(k for k, x in travel.items() if x > 4) == ["07", "09", "10", "13", "15"]
    assert {c.source.name[7:9] for c in cycles} == set(travel)
    # 8 trials of about 5.5 m: at least 34 point-1-to-point-1 cycles of both sides (37 measured).
    assert len(cycles) >= 34 and {c.side for c in cycles} == {"left", "right"}
    assert all(0.85 < c.duration < 1.3 for c in cycles)


@REAL
def test_bcn_legs_agree_with_the_scaled_models(bcn):
    """femur + tibia from the markers' joint centres within 2 cm of the scaled model's (0.8-1.4 cm measured);
    the split between femur and tibia is the model's own (its knee sits 2-3 cm lower)."""
    for person, (cycles, _, _, model) in bcn.items():
        for side in ("left", "right"):
            legs = [c.femur + c.tibia for c in cycles if c.side == side]
            model_leg = getattr(model, f"femur_{side}") + getattr(model, f"tibia_{side}")
            assert abs(np.median(legs) - model_leg) < 0.02, (person, side, np.median(legs), model_leg)


@REAL
def test_bcn_knee_centres_how_and_the_pelvis_filled(bcn):
    _, _, cp1, _ = bcn["bcn_cp1"]
    _, _, cp2, _ = bcn["bcn_cp2"]
    # bcn_cp1's medial knee markers are empty (trial 06 sees LMEK in 3 frames, never with LKNE): widths.
    assert all(t.methods["knee_left"].startswith("LKNE moved medially") for t, _ in cp1)
    assert all(t.methods["knee_left"] == "mid-point of LKNE and LMEK" for t, _ in cp2)
    # The ASIS are lost for 30-80 frames at the walkway's ends while the PSIS are seen: filled rigidly.
    assert all("filled as a rigid body" in t.methods["hip_left"] for t, _ in cp1 + cp2)


def test_db_build_on_a_bad_trc_is_one_line_and_exit_2(tmp_path, walk):
    """A .trc whose table holds a word: db build writes nothing, and says so in one line (its warning
    names the file, line and column); beside a good .trc, the good one is kept."""
    import io

    from gaitexport.cli.main import main

    good = walker.write_trc(tmp_path / "good.trc", walker.markers(walk, "anatomical"))
    lines = good.read_text().splitlines()
    words = lines[12].split("\t")
    words[5] = "oops"
    bad = tmp_path / "bad" / "bad.trc"
    bad.parent.mkdir()
    bad.write_text("\n".join(lines[:12] + ["\t".join(words)] + lines[13:]))
    err = io.StringIO()
    assert main(["db", "build", str(bad), "-o", str(tmp_path / "db.json")], out=io.StringIO(), err=err) == 2
    assert not (tmp_path / "db.json").exists()
    assert "bad.trc: line 13, column 6: 'oops' is not a number" in err.getvalue()
    assert err.getvalue().splitlines()[-1].startswith("gaitexport: error: ")
    err = io.StringIO()
    assert main(["db", "build", str(good), str(bad), "-o", str(tmp_path / "db.json"), "-q"],
                out=io.StringIO(), err=err) == 0
    assert (tmp_path / "db.json").exists() and "bad.trc" in err.getvalue()


@pytest.mark.parametrize("units", ["mm", "m"])
def test_model_angles_stored_as_markers_are_read_in_degrees(tmp_path, anatomical, units):
    """Plug-in Gait's model outputs (``LHipAngles``...) are degrees stored as marker coordinates, in the
    file's unit of length: a .trc in millimetres or in metres gives the angles written (the knee as
    given, the hip less the pelvis's tilt), and the C3D of the same markers the same."""
    frames = len(anatomical["LASIS"])
    per_unit = {"mm": 1e-3, "m": 1.0}[units]  # the writers take metres: a raw value of 1 is this

    def angle(degrees: np.ndarray) -> np.ndarray:
        return np.stack([degrees, np.zeros(frames), np.zeros(frames)], axis=1) * per_unit

    knee, hip, tilt = (30.0 + 25.0 * np.sin(np.linspace(0.0, 12.0, frames)), 20.0 + 15.0 * np.cos(np.linspace(0.0, 12.0, frames)),
                       np.full(frames, 8.0))
    marks = {**anatomical, "LKneeAngles": angle(knee), "LHipAngles": angle(hip), "LPelvisAngles": angle(tilt)}
    trial = joint_centres(read_trc(walker.write_trc(tmp_path / "walk.trc", marks, units=units)), LABELS)
    np.testing.assert_allclose(np.degrees(trial.signals["knee_left"]), knee, atol=1e-3)
    np.testing.assert_allclose(np.degrees(trial.signals["hip_left"]), hip - tilt, atol=1e-3)
    if units == "mm":  # the C3D writer stores millimetres
        c3d = joint_centres(read_c3d(walker.write_c3d(tmp_path / "walk.c3d", marks, first_frame=1)), LABELS)
        np.testing.assert_allclose(c3d.signals["knee_left"], trial.signals["knee_left"], atol=1e-6)
