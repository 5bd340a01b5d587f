"""Reading captures and extracting poulaines, on the synthetic walker (known answers)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import extract_cycles, fill_gaps
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps, load_label_map
from gaitexport.errors import CaptureError, InputError

import walker

MM = 1e-3
LABELS = builtin_maps()


def cycles_of(path, label_map=LABELS):
    return extract_cycles(joint_centres(read_c3d(path), label_map))


@pytest.fixture(scope="module")
def straight_walk():
    return walker.walk()


@pytest.mark.parametrize("protocol", ["model", "anatomical", "plug-in-gait"])
def test_walker_poulaine_parameters_and_lengths_recovered(tmp_path, straight_walk, protocol):
    w = straight_walk
    path = walker.write_c3d(tmp_path / f"{protocol}.c3d", walker.markers(w, protocol),
                            processing=walker.pig_processing())
    cycles, rejected = cycles_of(path)
    assert not rejected
    # 3.6 s at 1.1 s per cycle: 2 complete point-1-to-point-1 cycles per side (at least).
    assert {c.side for c in cycles} == {"left", "right"} and len(cycles) >= 4
    for cycle in cycles:
        a, b = cycle.frames[0] - 101, cycle.frames[1] - 101
        truth = walker.truth_cycle(w, cycle.side, a, b)
        np.testing.assert_allclose(cycle.poulaine, truth, atol=0.5 * MM)
        # Characteristic points at the right frames (the true curve's extremes).
        x, z = truth[:, 0], truth[:, 2]
        assert cycle.points[0] == 0 and np.argmax(z) in (0, len(z) - 1)
        assert cycle.points[1] == np.argmax(x[1:-2]) + 1
        assert cycle.points[3] == cycle.points[1] + np.argmin(x[cycle.points[1]:-1])
        # Parameters (paper §3.3) to 1 mm.
        p2, p3, p4 = truth[cycle.points[1:]]
        step = cycle.poulaine[cycle.points[1], 0] - cycle.poulaine[cycle.points[3], 0]
        assert step == pytest.approx(p2[0] - p4[0], abs=MM)
        assert 2 * abs(cycle.poulaine[cycle.points[2], 1]) == pytest.approx(2 * abs(p3[1]), abs=MM)
        assert -cycle.poulaine[cycle.points[2], 2] == pytest.approx(-p3[2], abs=MM)
        femur = getattr(walker.SKELETON, f"femur_{cycle.side}")
        tibia = getattr(walker.SKELETON, f"tibia_{cycle.side}")
        assert cycle.femur == pytest.approx(femur, abs=MM) and cycle.tibia == pytest.approx(tibia, abs=MM)
        assert cycle.speed == pytest.approx(walker.SPEED, abs=0.01)
        assert cycle.duration == pytest.approx(walker.CYCLE_S, abs=1.5 / walker.RATE)
        assert not cycle.treadmill


def test_units_cm_and_m_give_the_same_poulaine(tmp_path, straight_walk):
    marks = walker.markers(straight_walk, "model")
    reference, _ = cycles_of(walker.write_c3d(tmp_path / "mm.c3d", marks, units="mm"))
    for units in ("cm", "m"):
        other, _ = cycles_of(walker.write_c3d(tmp_path / f"{units}.c3d", marks, units=units))
        for c1, c2 in zip(reference, other):
            np.testing.assert_allclose(c1.poulaine, c2.poulaine, atol=0.01 * MM)


def test_unknown_units_are_a_one_line_error(tmp_path, straight_walk):
    path = walker.write_c3d(tmp_path / "furlong.c3d", walker.markers(straight_walk, "model"), units="fl")
    with pytest.raises(CaptureError, match=r"POINT:UNITS: unknown unit 'fl'; use mm, cm or m"):
        read_c3d(path)


def test_negative_residual_is_missing_not_origin(tmp_path, straight_walk):
    marks = walker.markers(straight_walk, "model")
    marks["LAJC"] = marks["LAJC"].copy()
    marks["LAJC"][10:14] = np.nan
    trial = read_c3d(walker.write_c3d(tmp_path / "gap.c3d", marks))
    assert np.isnan(trial.markers["LAJC"][10:14]).all()
    assert np.isfinite(trial.markers["LAJC"][14]).all()


def test_events_absolute_times_become_relative(tmp_path, straight_walk):
    w = straight_walk
    events = walker.truth_events(w, "left") + walker.truth_events(w, "right")
    path = walker.write_c3d(tmp_path / "events.c3d", walker.markers(w, "model"), first_frame=351, events=events)
    trial = read_c3d(path)
    assert len(trial.events) == len(events)
    assert min(e.time for e in trial.events) >= 0
    cycles, _ = cycles_of(path)
    for cycle in cycles:
        assert cycle.events_from_file
        # Foot strike written at point 2, foot off at point 4 (float32 times: within one frame).
        phase = cycle.time / cycle.duration
        assert cycle.foot_strike == pytest.approx(phase[cycle.points[1]], abs=1.01 / (walker.CYCLE_S * walker.RATE))
        assert cycle.foot_off == pytest.approx(phase[cycle.points[3]], abs=1.01 / (walker.CYCLE_S * walker.RATE))


def test_without_events_foot_strike_and_off_are_estimated(tmp_path, straight_walk):
    cycles, _ = cycles_of(walker.write_c3d(tmp_path / "noevents.c3d", walker.markers(straight_walk, "model")))
    assert cycles and not any(c.events_from_file for c in cycles)


def test_short_gap_filled_long_gap_rejects_the_cycles_it_touches(tmp_path, straight_walk):
    w = straight_walk
    marks = walker.markers(w, "model")
    reference, _ = cycles_of(walker.write_c3d(tmp_path / "full.c3d", marks))
    marks["LAJC"] = marks["LAJC"].copy()
    marks["LAJC"][150:155] = np.nan  # 0.05 s: filled
    marks["LAJC"][250:280] = np.nan  # 0.30 s: too long
    cycles, rejected = cycles_of(walker.write_c3d(tmp_path / "gaps.c3d", marks))
    filled = [c for c in cycles if c.side == "left" and c.frames[0] - 101 <= 150 <= c.frames[1] - 101]
    assert filled and filled[0].filled_gaps >= 1
    truth = walker.truth_cycle(w, "left", filled[0].frames[0] - 101, filled[0].frames[1] - 101)
    np.testing.assert_allclose(filled[0].poulaine, truth, atol=1 * MM)
    assert rejected and all(r.side == "left" for r in rejected)
    assert "ankle_left missing for 0.30 s (frames 351-380)" in rejected[0].reason
    assert len(cycles) + len(rejected) == len(reference)


def test_fill_gaps_leaves_ends_and_long_runs():
    samples = np.tile(np.arange(20.0)[:, None], (1, 3)) ** 2
    samples[0:2] = np.nan
    samples[5:7] = np.nan
    samples[10:16] = np.nan
    filled, count = fill_gaps(samples, 3)
    assert count == 1
    np.testing.assert_allclose(filled[5:7, 0], [25.0, 36.0], atol=1e-9)  # a cubic reproduces x^2
    assert np.isnan(filled[0:2]).all() and np.isnan(filled[10:16]).all()


def test_treadmill_walking_direction_from_the_feet(tmp_path):
    """The pelvis stays put: the direction comes from the feet, averaged over both sides, which
    cancels the walker's 1 cm leg-length asymmetry."""
    w = walker.walk(speed=0.0)
    cycles, _ = cycles_of(walker.write_c3d(tmp_path / "treadmill.c3d", walker.markers(w, "model")))
    assert cycles and all(c.treadmill for c in cycles)
    for cycle in cycles:
        truth = walker.truth_cycle(w, cycle.side, cycle.frames[0] - 101, cycle.frames[1] - 101)
        np.testing.assert_allclose(cycle.poulaine, truth, atol=0.5 * MM)


def test_turning_cycles_are_rejected_with_the_heading_change(tmp_path):
    w = walker.walk(duration=4.5, turn_rate=np.radians(20.0))  # 22 deg per 1.1 s cycle
    cycles, rejected = cycles_of(walker.write_c3d(tmp_path / "turn.c3d", walker.markers(w, "model")))
    assert not cycles and len(rejected) >= 4
    for r in rejected:
        assert r.reason.startswith("turning: the walking direction changes by 22.")


@pytest.mark.parametrize("turn_deg, kept", [(25.0, True), (40.0, False)])
def test_cycles_whose_pelvis_does_not_face_the_walking_direction_are_rejected(tmp_path, turn_deg, kept):
    """The walker's pelvis rotation (amplitude 4.6 deg) turned by a constant: kept within the
    chain's limits (30 deg), rejected beyond them with the range of the turn."""
    w = walker.walk(duration=3.6, pelvis_turn=np.radians(turn_deg))
    cycles, rejected = cycles_of(walker.write_c3d(tmp_path / "turned.c3d", walker.markers(w, "model")))
    if kept:
        assert cycles and not rejected
        return
    assert not cycles and len(rejected) >= 4
    for r in rejected:
        assert r.reason.startswith("pelvis not facing the walking direction: turned 35 to 45 deg from it")
        assert r.reason.endswith("(the chain's pelvis rotation limits are -30 to 30 deg)")


def test_missing_landmarks_listed_with_labels_seen(tmp_path, straight_walk):
    marks = walker.markers(straight_walk, "model")
    del marks["LAJC"]
    with pytest.raises(CaptureError) as error:
        joint_centres(read_c3d(walker.write_c3d(tmp_path / "noankle.c3d", marks)), LABELS)
    line = error.value.one_line()
    assert "ankle_centre_left" in line and "labels seen: LHJC, LKJC, RAJC, RHJC, RKJC;" in line
    assert line.endswith("add a label map with --labels FILE naming this file's markers")


def test_user_label_map_adds_a_protocol(tmp_path, straight_walk):
    marks = {k.replace("JC", "_JOINT"): v for k, v in walker.markers(straight_walk, "model").items()}
    path = walker.write_c3d(tmp_path / "custom.c3d", marks)
    with pytest.raises(CaptureError):
        cycles_of(path)
    user = tmp_path / "labels.json"
    user.write_text('{"name": "lab", "landmarks": {"hip_centre": ["{S}H_JOINT"], "knee_centre": ["{S}K_JOINT"],'
                    ' "ankle_centre": ["{S}A_JOINT"]}}')
    cycles, _ = cycles_of(path, load_label_map(user).merged(LABELS))
    assert len(cycles) >= 4


def test_label_map_with_unknown_landmark_names_the_field(tmp_path):
    user = tmp_path / "bad.json"
    user.write_text('{"landmarks": {"spleen": ["X"]}}')
    with pytest.raises(InputError, match=r"bad.json: landmarks/spleen: is not a known landmark"):
        load_label_map(user)


@pytest.mark.parametrize(
    "content, field",
    [
        (b"", "header"),
        (b"this is not a c3d file at all" * 40, "header"),
    ],
)
def test_not_a_c3d_file(tmp_path, content, field):
    path = tmp_path / "bad.c3d"
    path.write_bytes(content)
    with pytest.raises(CaptureError) as error:
        read_c3d(path)
    assert error.value.field == field and "\n" not in error.value.one_line()


def test_truncated_c3d(tmp_path, straight_walk):
    path = walker.write_c3d(tmp_path / "full.c3d", walker.markers(straight_walk, "model"))
    data = path.read_bytes()
    truncated = tmp_path / "truncated.c3d"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(CaptureError, match="truncated|not a readable C3D"):
        read_c3d(truncated)


def test_all_markers_unseen(tmp_path, straight_walk):
    marks = {k: np.full_like(v, np.nan) for k, v in walker.markers(straight_walk, "model").items()}
    with pytest.raises(CaptureError, match="no marker is seen in any frame"):
        read_c3d(walker.write_c3d(tmp_path / "blind.c3d", marks))


def test_ankle_never_seen_names_the_joint(tmp_path, straight_walk):
    marks = walker.markers(straight_walk, "model")
    marks["RAJC"] = np.full_like(marks["RAJC"], np.nan)
    with pytest.raises(CaptureError, match=r"ankle_centre_right: cannot locate it: .*; never seen: RAJC;"):
        joint_centres(read_c3d(walker.write_c3d(tmp_path / "blind_ankle.c3d", marks)), LABELS)


def test_c3d_without_points(tmp_path, straight_walk):
    """A header and POINT:USED of zero points (c3d.Writer cannot write one: patch a valid file)."""
    path = walker.write_c3d(tmp_path / "one.c3d", {"LHEE": walker.markers(straight_walk, "model")["LAJC"]})
    data = bytearray(path.read_bytes())
    data[2:4] = (0).to_bytes(2, "little")  # header word 2: number of 3-D points
    empty = tmp_path / "empty.c3d"
    empty.write_bytes(bytes(data))
    with pytest.raises(CaptureError) as error:
        read_c3d(empty)
    assert error.value.field in ("POINT:USED", "header") and "\n" not in error.value.one_line()
