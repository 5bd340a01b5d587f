"""The data defects of issue 3 of 6, each on a capture that shows it: a Plug-in Gait sacrum named VSAC, a
file with Plug-in Gait's own hip centres (LFEP/RFEP), every missing landmark named at once, the turn limit
(7 deg per cycle, from the loop opening it makes), the asymmetry bound (tests/test_sneak.py holds the
16 % trial)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import MAX_HEADING_CHANGE_DEG, MAX_LOOP_GAP, extract_cycles
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps
from gaitexport.errors import CaptureError

import walker
from paths import DATA

LABELS = builtin_maps()
SMALL = DATA / "gaitalytics" / "test_small.c3d"
REAL = pytest.mark.skipif(not SMALL.is_file(), reason=f"gaitalytics' captures are not at {SMALL.parent}")


TREADMILL = DATA / "gaitalytics" / "treadmill_events.c3d"


def _relabelled(tmp_path, rename: dict[str, str | None], name: str, source=SMALL):
    """A file's markers and PROCESSING widths with some labels renamed (None: dropped), written again."""
    trial = read_c3d(source)
    markers = {}
    for label, samples in trial.markers.items():
        new = rename.get(label, label)
        if new is not None and label[1:] not in ("HipAngles", "KneeAngles"):  # points of mm only
            markers[new] = samples
    processing = {"LKNEEWIDTH": 1000 * trial.anthropometrics["knee_width_left"],
                  "RKNEEWIDTH": 1000 * trial.anthropometrics["knee_width_right"],
                  "LANKLEWIDTH": 1000 * trial.anthropometrics["ankle_width_left"],
                  "RANKLEWIDTH": 1000 * trial.anthropometrics["ankle_width_right"]}
    return walker.write_c3d(tmp_path / name, markers, first_frame=trial.first_frame, processing=processing,
                            rate=trial.rate)


@REAL
def test_the_files_own_hip_centres_lfep_are_used_not_the_regression(tmp_path):
    """gaitalytics' two files have Plug-in Gait's LFEP/RFEP (the femur's proximal point: within 2 mm of LHJC
    in the biomechZoo files that hold both) and no LHJC. The treadmill walker's femurs are FEP-FEO, 40.9 and
    41.0 cm; the Harrington regression from its ASIS and PSIS made them 2.0 and 2.2 cm longer (test_small's,
    from its ASIS and sacrum, 0.2 cm shorter)."""
    for source, lengths, longer in ((TREADMILL, (0.408, 0.412), (0.018, 0.024)), (SMALL, (0.354, 0.375), (-0.004, 0.0))):
        own = joint_centres(read_c3d(source), LABELS)
        assert own.methods["hip_left"] == "file LFEP/RFEP"
        copy = _relabelled(tmp_path, {"LFEP": None, "RFEP": None}, "nofep.c3d", source)
        regressed = joint_centres(read_c3d(copy), LABELS)
        assert regressed.methods["hip_left"].startswith("Harrington 2007 regression from the ASIS")
        for side in ("left", "right"):
            femur = {name: float(np.nanmedian(np.linalg.norm(t.joints[f"hip_{side}"] - t.joints[f"knee_{side}"],
                                                             axis=1)))
                     for name, t in (("own", own), ("regressed", regressed))}
            assert lengths[0] < femur["own"] < lengths[1]
            assert longer[0] < femur["regressed"] - femur["own"] < longer[1], (source.name, side, femur)


@REAL
def test_a_vsac_sacrum_gives_the_hip_centres(tmp_path):
    """Plug-in Gait's virtual sacrum VSAC (the mid-point of the PSIS it writes) stands for SACR: the same
    regressed hip centres to 1e-9 m, where it was refused as 'hip_centre' alone."""
    with_sacr = joint_centres(read_c3d(_relabelled(tmp_path, {"LFEP": None, "RFEP": None}, "sacr.c3d")), LABELS)
    renamed = {"LFEP": None, "RFEP": None, "SACR": "VSAC"}
    with_vsac = joint_centres(read_c3d(_relabelled(tmp_path, renamed, "vsac.c3d")), LABELS)
    assert with_vsac.methods["hip_left"].startswith("Harrington 2007 regression from the ASIS and VSAC")
    np.testing.assert_allclose(with_vsac.joints["hip_left"], with_sacr.joints["hip_left"], atol=1e-9, equal_nan=True)
    cycles, _ = extract_cycles(with_vsac)
    assert len(cycles) == 5


@REAL
def test_every_missing_landmark_is_named_in_one_line(tmp_path):
    """Without a sacrum, the hip centres, the knee and ankle centres' widths: one error naming every
    landmark missing and what would give it, with the labels seen."""
    path = _relabelled(tmp_path, {"LFEP": None, "RFEP": None, "SACR": None, "LFEO": None, "RFEO": None,
                                  "LTIO": None, "RTIO": None}, "bare.c3d")
    trial = read_c3d(path)
    trial.anthropometrics = {}
    with pytest.raises(CaptureError) as error:
        joint_centres(trial, LABELS)
    line = error.value.one_line()
    assert "\n" not in line
    assert error.value.field == ("hip_centre_left, hip_centre_right, knee_centre_left, ankle_centre_left, "
                                 "knee_centre_right, ankle_centre_right")
    assert "(lacking psis_left, psis_right or sacrum)" in line and "SACR, VSAC" in line
    assert "knee_centre_left needs a knee centre, both epicondyles, or a lateral marker with PROCESSING:LKNEEWIDTH" in line
    assert "labels seen: " in line and "LASI" in line


@pytest.mark.parametrize("degrees_per_cycle, kept", [(6.0, True), (8.5, False)])
def test_the_turn_limit_is_seven_degrees_per_cycle(tmp_path, degrees_per_cycle, kept):
    """The walker turning 6 deg per 1.1 s cycle is straight enough, 8.5 deg is a turn. 7 deg: where the loop's
    start, rotated against its end, moves the ankle at point 1 (0.279 m from the pelvis, the default
    database's median) by the 3.5 cm a loop may be open."""
    assert MAX_HEADING_CHANGE_DEG == 7.0
    assert np.degrees(MAX_LOOP_GAP / 0.279) == pytest.approx(7.2, abs=0.05)
    w = walker.walk(duration=4.5, turn_rate=np.radians(degrees_per_cycle / walker.CYCLE_S))
    cycles, rejected = extract_cycles(joint_centres(read_c3d(walker.write_c3d(tmp_path / "t.c3d",
                                                                              walker.markers(w, "model"))), LABELS))
    if kept:
        assert cycles and not rejected
        assert all(np.degrees(c.heading_change) == pytest.approx(degrees_per_cycle, abs=0.5) for c in cycles)
    else:
        assert not cycles and rejected
        assert all(r.reason.endswith("(at most 7 deg for straight walking)") for r in rejected)
