"""The real captures of ../shared/data: cycles per file, each quirk of its README, the default database.

Skipped, with the reason, when ../shared/data is not beside the repository; the synthetic walker
covers the same code paths (test_capture, test_formats, test_database).
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np
import pytest

from gaitexport.capture.c3d import read_c3d
from gaitexport.capture.cycles import extract_cycles
from gaitexport.capture.joints import joint_centres
from gaitexport.capture.labels import builtin_maps
from gaitexport.cli.main import main
from gaitexport.database.build import build_database
from gaitexport.database.canonical import NORMALISED_DIGITS, RESOLUTION_DIGITS
from gaitexport.database.document import load_database
from gaitexport.resources import DATA_DIR, DEFAULT_DATABASE

from paths import DATA

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"the real captures are not at {DATA}")

# (walks, rejected cycles) per file (the .mot files without a model beside them are refused: no --osim here).
EXPECTED = {
    "biomechzoo/HC002D/Straight/HC002D06.c3d": (3, 0),
    "biomechzoo/HC003B/Straight/HC003B08.c3d": (3, 0),
    "biomechzoo/HC021A/Straight/HC21A06.c3d": (1, 0),
    "biomechzoo/HC030A/Straight/HC030A05.c3d": (0, 1),
    "biomechzoo/HC030A/Turn/HC030A22.c3d": (1, 6),
    "biomechzoo/HC031A/Straight/HC031A06.c3d": (4, 0),
    "biomechzoo/HC032A/Straight/HC032A03.c3d": (2, 0),
    "biomechzoo/HC033A/Straight/HC033A10.c3d": (3, 0),
    "biomechzoo/HC034A/Straight/HC034A07.c3d": (2, 0),
    "biomechzoo/HC036A/Straight/HC036A10.c3d": (3, 0),
    "biomechzoo/HC036A/Turn/HC036A23.c3d": (0, 2),
    "biomechzoo/HC038A/Straight/HC038A11.c3d": (2, 0),
    "biomechzoo/HC039A/Straight/HC039A17.c3d": (2, 0),
    "biomechzoo/HC040A/Straight/HC040A14.c3d": (2, 0),
    "biomechzoo/HC042A/Straight/HC042A13.c3d": (2, 0),
    "gaitalytics/test_small.c3d": (5, 0),
    "gaitalytics/treadmill_events.c3d": (19, 0),
    "hdm05-sneak/HDM_bd_sneak2StepsLStart_001_120.amc": (0, 2),
    "hdm05-sneak/HDM_bd_sneak2StepsLStart_002_120.amc": (0, 2),
    "hdm05-sneak/HDM_bd_sneak2StepsLStart_003_120.amc": (0, 2),
    "hdm05-sneak/HDM_bk_sneak2StepsLStart_004_120.amc": (1, 0),
    "hdm05-sneak/HDM_bk_sneak2StepsLStart_005_120.amc": (0, 1),
    "hdm05-sneak/HDM_bk_sneak2StepsLStart_006_120.AMC": (1, 1),
    "hdm05-sneak/HDM_dg_sneak2StepsLStart_007_120.amc": (0, 2),
    "hdm05-sneak/HDM_dg_sneak2StepsLStart_008_120.amc": (0, 2),
    "hdm05-sneak/HDM_dg_sneak2StepsLStart_009_120.amc": (2, 0),
    "hdm05-sneak/HDM_dg_sneak2StepsLStart_010_120.amc": (1, 1),
    "hdm05-sneak/HDM_mm_sneak2StepsLStart_011_120.amc": (0, 2),
    "hdm05-sneak/HDM_mm_sneak2StepsLStart_012_120.amc": (2, 0),
    "hdm05-sneak/HDM_mm_sneak2StepsLStart_013_120.amc": (0, 2),
    "opensim-core/walking2.c3d": (1, 0),
    "opensim-core/walking5.c3d": (2, 0),
    "opensim-models/crouch1.mot": (2, 0),
    "opensim-models/crouch2.mot": (1, 1),  # its left ankle's table is open by 5.3 cm
    "opensim-models/crouch3.mot": (2, 0),
    "opensim-models/crouch4.mot": (0, 2),
    "opensim-models/normal.mot": (2, 0),
    "predsim-cp/bcn_cp1/CP4_T0_06_gapFilled.trc": (4, 2),  # the pelvis turned 32 deg from the walking direction
    "predsim-cp/bcn_cp1/CP4_T0_07_gapFilled.trc": (6, 0),
    "predsim-cp/bcn_cp1/CP4_T0_09_gapFilled.trc": (6, 0),
    "predsim-cp/bcn_cp1/CP4_T0_10_gapFilled.trc": (6, 0),
    "predsim-cp/bcn_cp1/CP4_T0_12_gapFilled.trc": (5, 0),
    "predsim-cp/bcn_cp1/CP4_T0_13_gapFilled.trc": (4, 0),
    "predsim-cp/bcn_cp1/CP4_T0_15_gapFilled.trc": (3, 0),
    "predsim-cp/bcn_cp1/CP4_T0_16_gapFilled.trc": (3, 0),
    "predsim-cp/bcn_cp2/CP16_T0_08_gapFilled.trc": (3, 6),  # turning 7.4-10.1 deg; point 1 misplaced on a flat swing
    "predsim-cp/bcn_cp2/CP16_T0_11_gapFilled.trc": (6, 2),
}


@pytest.fixture(scope="module")
def everything():
    return build_database([DATA], name="all")


def cycles(relative: str):
    return extract_cycles(joint_centres(read_c3d(DATA / relative), builtin_maps()))


def test_cycles_per_file(everything):
    _, reports = everything
    got = {r.source: (r.walks, r.rejected) for r in reports if r.error is None}
    assert got == EXPECTED
    statics = [r for r in reports if "/Static/" in r.source]
    assert len(statics) == 9 and all("no complete gait cycle" in r.error for r in statics)


def test_biomechzoo_event_times_are_absolute():
    """HC002D06 starts at frame 125 (1.24 s); its left foot strike is stored as 2.28 s."""
    trial = read_c3d(DATA / "biomechzoo/HC002D/Straight/HC002D06.c3d")
    strike = next(e for e in trial.events if e.side == "left" and e.kind == "foot_strike")
    assert trial.first_frame == 125 and strike.time == pytest.approx(2.28 - 1.24, abs=1e-6)
    found, _ = cycles("biomechzoo/HC002D/Straight/HC002D06.c3d")
    left = next(c for c in found if c.side == "left" and c.events_from_file)
    # The foot strikes near the leg's maximum extension (point 2), not 1.24 s away from it.
    assert abs(left.foot_strike - left.time[left.points[1]] / left.duration) < 0.1


def test_events_outside_the_trial_are_dropped():
    """HC040A14 keeps events of the longer capture it was cut from (1.04 s to 5.91 s)."""
    trial = read_c3d(DATA / "biomechzoo/HC040A/Straight/HC040A14.c3d")
    duration = (len(trial.markers["LAJC"]) - 1) / trial.rate
    assert trial.events and all(0 <= e.time <= duration for e in trial.events)


def test_treadmill_direction_from_the_feet():
    found, _ = cycles("gaitalytics/treadmill_events.c3d")
    assert len(found) == 19 and all(c.treadmill for c in found)
    # Adult treadmill walking: speed from the support phase near 0.9 m/s, steps forward of the pelvis.
    speeds = np.array([c.speed for c in found])
    assert 0.8 < np.median(speeds) < 1.1
    assert all(c.poulaine[c.points[1], 0] > 0.2 and c.poulaine[c.points[3], 0] < -0.2 for c in found)


def test_opensim_walks_have_long_gaps_and_no_events():
    for name, count in (("walking2", 1), ("walking5", 2)):
        trial = read_c3d(DATA / f"opensim-core/{name}.c3d")
        assert not trial.events
        seen = np.isfinite(trial.markers["LAJC"]).all(axis=1)
        assert 0.25 < seen.mean() < 0.5  # markers seen in about a third of the frames
        found, _ = cycles(f"opensim-core/{name}.c3d")
        assert len(found) == count and not any(c.events_from_file for c in found)


def test_unseen_markers_are_missing_not_at_the_origin():
    trial = read_c3d(DATA / "opensim-core/walking2.c3d")
    lasi = trial.markers["LASI"]
    assert np.isnan(lasi[0]).all()
    assert not np.any(np.all(lasi == 0.0, axis=1))


def test_turning_trial_keeps_only_straight_cycles(everything):
    document, _ = everything
    turning = [r for r in document["rejected"] if r["source"] == "biomechzoo/HC030A/Turn/HC030A22.c3d"]
    assert len(turning) == 6 and all(r["reason"].startswith("turning:") for r in turning)


def test_anthropometrics_from_processing_reported_beside_measured_lengths():
    found, _ = cycles("gaitalytics/treadmill_events.c3d")
    cycle = found[0]
    assert cycle.anthropometrics["height"] == pytest.approx(1.72, abs=0.001)
    assert cycle.anthropometrics["mass"] == pytest.approx(55.3, abs=0.05)
    assert cycle.anthropometrics["leg_length_left"] == pytest.approx(0.899, abs=0.001)
    assert 0.80 < cycle.femur + cycle.tibia < cycle.anthropometrics["leg_length_left"]


def default_sources() -> list[str]:
    lines = (DATA_DIR / "default_database.sources").read_text().splitlines()
    return [str(DATA / line) for line in lines if line and not line.startswith("#")]


def _differences(ours: Any, shipped: Any, digits: int = NORMALISED_DIGITS,
                 pointer: str = "") -> tuple[list[str], list[str]]:
    """Where two database documents differ, value by value: (floats one resolution step apart at
    most, every other difference), each as JSON pointers. A float's step is its unit's, by the rules
    of the database's canonical content (:data:`~gaitexport.database.canonical.RESOLUTION_DIGITS`:
    the suffix of the nearest key that names a unit)."""
    def number(value: Any) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool)

    if isinstance(ours, dict) and isinstance(shipped, dict):
        if list(ours) != list(shipped):
            return [], [f"{pointer or '/'}: keys {sorted(set(ours) ^ set(shipped))} or their order differ"]
        near: list[str] = []
        far: list[str] = []
        for key in ours:
            inherited = next((d for suffix, d in RESOLUTION_DIGITS if key.endswith(suffix)), digits)
            found = _differences(ours[key], shipped[key], inherited, f"{pointer}/{key}")
            near, far = near + found[0], far + found[1]
        return near, far
    if isinstance(ours, list) and isinstance(shipped, list):
        if len(ours) != len(shipped):
            return [], [f"{pointer}: {len(ours)} items, shipped {len(shipped)}"]
        near, far = [], []
        for index, (a, b) in enumerate(zip(ours, shipped)):
            found = _differences(a, b, digits, f"{pointer}/{index}")
            near, far = near + found[0], far + found[1]
        return near, far
    if type(ours) is type(shipped) and ours == shipped:
        return [], []
    if number(ours) and number(shipped) and (isinstance(ours, float) or isinstance(shipped, float)):
        step = 10.0 ** -digits  # both rounded to it: one step apart, within the decimal's binary rounding
        if abs(ours - shipped) <= step + 4 * np.finfo(float).eps * max(abs(ours), abs(shipped)):
            return [f"{pointer}: {ours!r}, shipped {shipped!r}"], []
    return [], [f"{pointer}: {ours!r:.60}, shipped {shipped!r:.60}"]


def test_default_database_rebuilds_to_the_shipped_file(tmp_path):
    """The same bytes; or, where another processor's kernels round a value to the neighbouring step of
    its unit's resolution, the same document but for such floats (and the id, their hash): those are
    named in a warning. Any larger or structural difference fails."""
    output = tmp_path / "default_database.json"
    model = str(DATA / "opensim-models" / "gait2392_millard2012muscle.osim")
    assert main(["db", "build", *default_sources(), "--osim", model, "--name", "default", "-o", str(output), "-q"]) == 0
    if output.read_bytes() == DEFAULT_DATABASE.read_bytes():
        return
    ours, shipped = json.loads(output.read_text()), json.loads(DEFAULT_DATABASE.read_text())
    near, far = _differences({**ours, "id": ""}, {**shipped, "id": ""})
    assert not far and near, "the rebuilt database differs from the shipped one:\n" + "\n".join(
        (far or ["in its bytes only"])[:20])
    warnings.warn(f"the rebuilt database differs from the shipped one by one resolution step in {len(near)} of its floats "
                  f"(the id follows them): {'; '.join(near[:10])}", stacklevel=1)


def test_default_database_content():
    database = load_database()
    walks = database.walks
    assert len(walks) >= 40 and len({w.subject for w in walks}) >= 15
    classes = {w.record["stance_class"] for w in walks}
    assert {"normal", "intermediate"} <= classes
    assert min(w.knee for w in walks) < np.radians(-55)  # crouch gait: knee bent beyond 55 deg
    fit = np.array([[w.record["fit_rms_m"][a] for a in "xyz"] for w in walks])
    assert fit.mean() < 0.008  # the target: mean fit RMS <= 0.8 cm
    asp = database.document["average_speed_profile"]
    assert asp["fits"][asp["basis"]]["error_pct"] < 1.36  # the paper's figure
    licences = {w.record["provenance"]["licence"] for w in walks}
    assert licences == {"Apache-2.0", "MIT", "unstated", "CC-BY-SA-3.0"}
    assert all(w.record["provenance"]["licence"] == "CC-BY-SA-3.0" for w in walks if "/HDM_" in w.source)
    assert all(w.record["provenance"]["licence"] == "MIT" for w in walks if w.source.startswith("predictcpgait/"))
    mot = [w for w in walks if w.source.endswith(".mot")]
    assert mot and all(w.record["provenance"]["model"]["licence"] == "CC-BY-3.0" for w in mot)


def test_default_database_is_json_with_no_absolute_paths():
    text = DEFAULT_DATABASE.read_text()
    assert str(DATA) not in text and "/work/" not in text
    json.loads(text)


def _opensim_cycle(cycle):
    from gaitexport.capture.mot import read_mot, read_osim_skeleton
    from gaitexport.model.chain import DOF_NAMES, forward_kinematics

    skeleton = read_osim_skeleton(DATA / "opensim-models/gait2392_millard2012muscle.osim")
    _, columns, _ = read_mot(DATA / f"opensim-models/{cycle}.mot")
    recorded = np.stack([columns[name] for name in DOF_NAMES], axis=1)
    return skeleton, recorded, forward_kinematics(skeleton, recorded)


@pytest.mark.parametrize("cycle", ["normal", "crouch1", "crouch2", "crouch3", "crouch4"])
def test_ik_tracks_the_opensim_cycles(cycle):
    """Targets: forward kinematics of the recorded angles through the Gait2392 geometry. The solver
    tracks them to 0.1 mm within the chain's limits; its angles differ from the recorded ones by
    the redundancy (printed: RMS per DOF)."""
    from gaitexport.method.ik import solve
    from gaitexport.model.chain import DOF_NAMES

    skeleton, recorded, chain = _opensim_cycle(cycle)
    result = solve(skeleton, chain.ankle_left, chain.ankle_right)
    assert result.max_error <= 1e-4 and result.converged.all()
    assert np.all(result.angles >= skeleton.limits[:, 0]) and np.all(result.angles <= skeleton.limits[:, 1])
    difference = np.degrees(np.sqrt(np.mean((result.angles - recorded) ** 2, axis=0)))
    print(f"\n{cycle}: RMS difference from the recorded angles (deg): "
          + ", ".join(f"{name} {d:.1f}" for name, d in zip(DOF_NAMES, difference)))
    tilt = np.degrees(result.angles[:, 0] - skeleton.rest_angles()[0])
    if cycle == "normal":
        assert np.abs(tilt).max() < 4.0  # pelvis inclination constant within a few degrees (measured 3.8)
        assert difference.mean() < 6.0


def test_which_task_drives_the_difference_from_the_recorded_angles():
    """Each task switched off in turn (RMS difference from the recorded angles, degrees, printed).
    Measured: on the normal cycle the rest-stance task brings the angles closer to the recorded
    ones (3.8 against 5.0 without it); on the crouch cycles it holds the pelvis away from their
    tilted pelvis (crouch 1: 9.7 against 7.6, crouch 3: 9.8 against 8.4), but most of the
    difference remains without any task: the redundancy itself."""
    from gaitexport.method.ik import IKSettings, solve

    settings = {"default": IKSettings(), "no stance": IKSettings(weight_stance=0.0),
                "no energy": IKSettings(weight_energy=0.0), "no limits": IKSettings(weight_limits=0.0)}
    table = {}
    for cycle in ("normal", "crouch1", "crouch3"):
        skeleton, recorded, chain = _opensim_cycle(cycle)
        for label, options in settings.items():
            angles = solve(skeleton, chain.ankle_left, chain.ankle_right, options).angles
            difference = np.degrees(np.sqrt(np.mean((angles - recorded) ** 2, axis=0)))
            table[cycle, label] = (difference[:3].mean(), difference.mean())
        print(f"\n{cycle}: " + " | ".join(f"{label}: pelvis {table[cycle, label][0]:.1f}, all {table[cycle, label][1]:.1f}"
                                       for label in settings))
    assert table["normal", "default"][1] < table["normal", "no stance"][1]
    for cycle in ("crouch1", "crouch3"):
        assert table[cycle, "no stance"][0] < table[cycle, "default"][0]
        assert table[cycle, "no stance"][0] > 0.5 * table[cycle, "default"][0]  # most of it is redundancy


def test_db_build_names_a_rejected_whole_loop_by_its_first_frame(tmp_path):
    """A cycle table's (and an HDM05 clip's) rejected loop runs from a frame back round to it: the
    warning says so rather than printing a span of one frame ("28-28")."""
    import io

    err = io.StringIO()
    sources = [str(DATA / "opensim-models" / "crouch4.mot"), str(DATA / "opensim-models" / "normal.mot")]
    assert main(["db", "build", *sources, "-o", str(tmp_path / "c.json"), "-q"], io.StringIO(), err) == 0
    warnings = [line for line in err.getvalue().splitlines() if "crouch4.mot" in line]
    assert len(warnings) == 2 and all("the whole loop from frame" in line and "back to it" in line for line in warnings)
    assert "left cycle, the whole loop from frame 28 back to it: the cycle table does not close: the ankle's last " \
           "sample is 6.9 cm" in warnings[0]
