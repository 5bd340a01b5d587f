"""Retargeting (per-axis selection, exact corrections, reach, timing, other side) and validation."""

from __future__ import annotations

import functools
import io
import json

import numpy as np
import pytest
from loso import rebuilt_without_its_subject

from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.errors import GaitExportError, HypothesisError
from gaitexport.method.choice import DEFAULT_BLEND
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import REACH_FRACTION, retarget, stance_height_of
from gaitexport.studies.validate import validate
from gaitexport.targets.descriptor import load_descriptor
from gaitexport.units import GRAVITY

from paths import FIXTURES

DATABASE = load_database()  # the embedded default: shipped with the package, no ../shared needed


@functools.cache
def _validation(leave_one_subject_out: bool = False, blend: int = DEFAULT_BLEND, placement: str = "segments") -> dict:
    """The validation table of the default database, computed once per setting for all the tests."""
    return validate(DATABASE, leave_one_subject_out=leave_one_subject_out, blend=blend, placement=placement).table()
LUCY = load_descriptor(FIXTURES / "lucy.json").skeleton


def lucy(**kwargs) -> Hypotheses:
    return Hypotheses(step=kwargs.pop("step", 0.35), spacing=kwargs.pop("spacing", 0.04), **kwargs)


def test_corrections_are_exact():
    result = retarget(DATABASE, LUCY, lucy())
    p = result.loop_left.points
    low, high = result.loop_left.extent(0)
    assert high - low == pytest.approx(0.35, abs=1e-9)  # step: the curve's x extent
    assert 2 * abs(p[2, 1]) == pytest.approx(0.04, abs=1e-9)  # spacing at point 3
    assert -p[2, 2] == pytest.approx(stance_height_of(LUCY), abs=1e-9)  # the rest stance's height
    curve = result.loop_left.evaluate(np.linspace(0, 1, 200001))
    assert np.ptp(curve[:, 0]) == pytest.approx(0.35, abs=1e-8)  # the exact extent, checked densely


def test_loop_is_c1_at_the_characteristic_points():
    loop = retarget(DATABASE, LUCY, lucy()).loop_left
    for phase in loop.phases[1:]:
        before, after = loop.derivative(np.array([phase - 1e-8])), loop.derivative(np.array([phase + 1e-8]))
        np.testing.assert_allclose(before, after, atol=1e-5)


def test_per_axis_choice_is_the_nearest_in_the_scaled_database():
    result = retarget(DATABASE, LUCY, lucy())
    leg = LUCY.leg_length
    for axis, attribute, wanted in (("x", "step", 0.35), ("y", "spacing", 0.04), ("z", "stance_height", stance_height_of(LUCY))):
        scaled = np.array([getattr(w, attribute) * leg / w.leg_length for w in DATABASE.walks])
        best = DATABASE.walks[int(np.argmin(np.abs(scaled - wanted)))]
        assert result.chosen[axis]["walk"] == best.id
        assert result.chosen[axis]["distance_m"] == pytest.approx(np.min(np.abs(scaled - wanted)), abs=1e-12)


def test_other_side_mirrored_half_a_cycle_later():
    result = retarget(DATABASE, LUCY, lucy())
    time = np.linspace(0.0, result.duration, 50, endpoint=False)
    left, right = result.ankles_at(time)
    later, _ = result.ankles_at(time + 0.5 * result.duration)
    np.testing.assert_allclose(right, later * [1, -1, 1], atol=1e-12)
    stance = (result.off_phase - result.strike_phase) % 1.0
    assert 0.5 < stance < 0.75  # both feet on the ground twice a cycle


def test_timing_by_speed_cadence_froude_or_dynamic_similarity():
    """Speed = distance per cycle / duration; the distance per cycle is the step times the stride per
    step of the measured walks nearest in stance and step; by default, the dimensionless duration of
    the same walks (dynamic similarity). Nominal walks take no part."""
    timed = DATABASE.pool.timed
    assert 0 < len(timed) < len(DATABASE.walks)
    by_speed = retarget(DATABASE, LUCY, lucy(speed=0.8))
    stride = sum(d["weight"] * next(w.speed * w.duration / w.step for w in timed if w.id == d["walk"])
                 for d in by_speed.speed_donors) * 0.35
    assert by_speed.duration == pytest.approx(stride / 0.8, rel=1e-9)
    assert {d["walk"] for d in by_speed.speed_donors} <= {w.id for w in timed}
    assert retarget(DATABASE, LUCY, lucy(cadence=120.0)).duration == pytest.approx(1.0)
    similar = retarget(DATABASE, LUCY, lucy())
    tau = sum(d["weight"] * next(w.duration * np.sqrt(GRAVITY / w.leg_length) for w in timed if w.id == d["walk"])
              for d in similar.speed_donors)
    assert similar.duration == pytest.approx(tau * np.sqrt(LUCY.leg_length / GRAVITY), rel=1e-9)
    assert sum(d["weight"] for d in similar.speed_donors) == pytest.approx(1.0, abs=1e-12)
    assert similar.speed_donors[0]["walk"] in similar.timing and "measured timing" in similar.timing


def test_asp_places_the_ankle_at_the_points_at_their_phases():
    result = retarget(DATABASE, LUCY, lucy())
    times = result.loop_left.phases * result.duration
    np.testing.assert_allclose(result.phases_at(times), result.loop_left.phases, atol=1e-9)


def test_unreachable_step_names_the_largest_feasible():
    with pytest.raises(HypothesisError) as error:
        retarget(DATABASE, LUCY, lucy(step=0.90))
    line = error.value.one_line()
    assert error.value.field == "step" and line.startswith("step: 90.0 cm takes the ankle beyond the leg's reach")
    largest = float(line.split("largest feasible step with this stance and spacing is ")[1].split(" cm")[0]) / 100
    assert retarget(DATABASE, LUCY, lucy(step=largest - 0.001)).reach_margin >= 0
    with pytest.raises(HypothesisError):
        retarget(DATABASE, LUCY, lucy(step=largest + 0.002))


def test_stance_deeper_than_the_legs():
    with pytest.raises(HypothesisError, match="stance_height"):
        retarget(DATABASE, LUCY, lucy(stance_height=LUCY.leg_length * 1.1))  # beyond even a dropped hip


@pytest.mark.parametrize("field, value", [("step", 0.0), ("step", -0.3), ("spacing", -0.01), ("speed", 0.0)])
def test_non_positive_hypotheses(field, value):
    kwargs = {"step": 0.35, "spacing": 0.04, field: value}
    with pytest.raises(HypothesisError, match="is not a positive value"):
        retarget(DATABASE, LUCY, Hypotheses(**kwargs))


def test_reach_margin_is_reported_and_honoured():
    result = retarget(DATABASE, LUCY, lucy())
    curve = result.loop_left.evaluate(np.linspace(0, 1, 4001))
    hip = np.array([0.0, LUCY.hip_spacing / 2, 0.0])
    assert result.reach_margin >= 0
    # The fixed hip bounds the margin from below: the pelvis can only bring the hip nearer.
    assert result.reach_margin >= REACH_FRACTION * LUCY.leg_length - np.linalg.norm(curve - hip, axis=1).max() - 1e-12


def test_self_coherent_validation_beats_the_paper():
    """Paper: mean 1.73 cm (x 2.74, y 1.22, z 1.24). Target: mean <= 1.0 cm on the default database."""
    table = _validation()
    assert table["mean_cm"]["mean"] <= 1.0
    for axis, paper in (("x", 2.74), ("y", 1.22), ("z", 1.24)):
        assert table["mean_cm"][axis] < paper


def test_leave_one_subject_out_validation():
    """Measured on the default database (125 walks, 59 not normal): 2.91 cm overall (x 5.16, y 1.91,
    z 1.66); normal walks 1.74 cm, intermediate 4.24, bent 4.11; the nearest walk 3.78 overall. (On
    the 79 walks before the KU Leuven children and the stance classes by the knee at mid-stance:
    2.25, normal 1.67, intermediate 4.51.) Held against regression at 0.05 cm above what it measures.
    (The issue's targets, 1.6 overall and 3.0 per class, are not met: see the README, "Retargeting
    and validation".)"""
    table = _validation(leave_one_subject_out=True)
    assert table["mean_cm"]["mean"] <= 2.96
    assert table["by_class"]["normal"]["mean_cm"]["mean"] <= 1.79
    assert table["by_class"]["intermediate"]["mean_cm"]["mean"] <= 4.29
    assert table["by_class"]["bent"]["mean_cm"]["mean"] <= 4.16
    assert _validation(leave_one_subject_out=True, blend=1)["mean_cm"]["mean"] <= 3.83


def test_default_blend_validates_better_than_the_nearest_walk():
    """The issue's rule for the default: whichever validates better. The inverse-distance blend
    reproduces a walk it is given as it is (self-coherent: equal to the nearest walk, 0.69 cm,
    within 1e-3) and rebuilds unseen subjects better (1.96 against 2.54 cm; 2.08 with 10 walks)."""
    blended, nearest = _validation(), _validation(blend=1)
    assert blended["mean_cm"]["mean"] == pytest.approx(nearest["mean_cm"]["mean"], abs=1e-3)
    unseen = {blend: _validation(leave_one_subject_out=True, blend=blend)["mean_cm"]["mean"]
              for blend in (1, 10, DEFAULT_BLEND)}
    assert unseen[DEFAULT_BLEND] < unseen[10] < unseen[1] and unseen[DEFAULT_BLEND] < unseen[1] - 0.5


def test_paper_placement_is_worse_than_segments():
    cycle = _validation(placement="cycle")["mean_cm"]["mean"]
    segments = _validation()["mean_cm"]["mean"]
    assert segments < cycle < 1.73


def test_validate_command_json():
    out, err = io.StringIO(), io.StringIO()
    assert main(["validate", "--json"], out=out, err=err) == 0
    summary = json.loads(out.getvalue())
    assert summary["walks"] == len(DATABASE.walks) and summary["mean_cm"] <= 1.0
    assert set(summary["per_axis_cm"]) == {"x", "y", "z"} and summary["sd_cm"] > 0


def test_validate_command_table():
    out = io.StringIO()
    assert main(["validate"], out=out, err=io.StringIO()) == 0
    text = out.getvalue()
    assert "  paper's example                       3.65    0.70    1.48    1.94" in text
    assert "  paper                                 2.74    1.22    1.24    1.73" in text
    assert "intermediate (" in text and "speed generated" in text


def test_validation_on_worker_processes_gives_the_same_errors(monkeypatch):
    """A database of PARALLEL_FROM walks or more is rebuilt on the executor, group by group: the
    same walks' errors, in the same order, as in one process (forced here on the default database)."""
    import gaitexport.studies.validate as validation
    from gaitexport.executors import ProcessExecutor

    here = validate(DATABASE, leave_one_subject_out=True)
    monkeypatch.setattr(validation, "PARALLEL_FROM", 1)
    monkeypatch.setattr(validation, "GROUPS_PER_CHUNK", 4)
    executors = [ProcessExecutor(2)]
    try:
        from gaitexport.executors import DaskExecutor

        executors.append(DaskExecutor(jobs=2, processes=False))  # its workers load the database from its path
    except GaitExportError:  # Dask is an optional extra
        pass
    for executor in executors:
        there = validate(DATABASE, leave_one_subject_out=True, executor=executor)
        assert [w.walk for w in there.walks] == [w.walk for w in here.walks]
        np.testing.assert_array_equal([w.rms for w in there.walks], [w.rms for w in here.walks])
        assert [w.speed_generated for w in there.walks] == [w.speed_generated for w in here.walks]
        assert [(w.duration_ratio, w.refused, w.drop) for w in there.walks] == \
            [(w.duration_ratio, w.refused, w.drop) for w in here.walks]


def test_a_database_tested_against_itself_is_its_leave_one_subject_out_validation(monkeypatch):
    """``--test`` rebuilds each walk from the reference less its subject's walks: the default database
    tested against itself is its leave-one-subject-out validation, walk by walk, in this process and on
    worker processes (each loading nothing: they inherit both databases)."""
    import dataclasses

    import gaitexport.studies.validate as validation
    from gaitexport.executors import ProcessExecutor

    loso = validate(DATABASE, leave_one_subject_out=True)
    fields = [field.name for field in dataclasses.fields(validation.WalkError)]

    def rows(result):
        return [[np.asarray(getattr(w, name)).tolist() for name in fields] for w in result.walks]

    tested = validate(DATABASE, test=DATABASE)
    assert tested.mode == "test" and tested.left_out == len(DATABASE.walks) and rows(tested) == rows(loso)
    monkeypatch.setattr(validation, "PARALLEL_FROM", 1)
    monkeypatch.setattr(validation, "GROUPS_PER_CHUNK", 4)
    assert rows(validate(DATABASE, test=DATABASE, executor=ProcessExecutor(2))) == rows(loso)


def test_the_pelvis_drops_about_the_double_supports_as_little_as_brings_the_ankles_within_reach():
    """HC036A10-L127 (a child whose marker-measured hip-ankle distance reaches 1.030 of its femur + tibia),
    rebuilt from the others at its own step, is 0.84 cm beyond reach with a level pelvis (its ankles 58 cm
    below the pelvis, 26 cm ahead and 23 cm behind, on 61.4 cm legs); lowered by 1.00 cm about its double
    supports it is within reach, the stance height and the step exact, and 0.99 cm would not do."""
    from gaitexport.method.retarget import DROP_RESOLUTION, MAX_DROP, _dropped

    walk, level = rebuilt_without_its_subject(DATABASE, "HC036A10-L127", check_reach=False)
    _, lowered = rebuilt_without_its_subject(DATABASE, "HC036A10-L127", check_reach=True)
    drop = lowered.corrections["pelvis_drop_m"]
    assert level.reach_margin == pytest.approx(-0.0084, abs=0.0005) and "pelvis_drop_m" not in level.corrections
    assert drop == pytest.approx(0.0100, abs=0.0002) and drop <= MAX_DROP * walk.leg_length
    assert drop / DROP_RESOLUTION == pytest.approx(round(drop / DROP_RESOLUTION), abs=1e-9)  # whole steps
    assert lowered.reach_margin >= 0 > _dropped(level, drop - DROP_RESOLUTION).reach_margin
    points = lowered.loop_left.points
    assert -points[2, 2] == pytest.approx(walk.stance_height, abs=1e-9)  # none at point 3: the stance stays
    low, high = lowered.loop_left.extent(0)
    assert high - low == pytest.approx(walk.step, abs=1e-9)
    np.testing.assert_array_equal(lowered.loop_left.points[:, :2], level.loop_left.points[:, :2])
    raised = lowered.loop_left.evaluate(np.linspace(0, 1, 1001))[:, 2] - level.loop_left.evaluate(np.linspace(0, 1, 1001))[:, 2]
    assert raised.min() >= -1e-4 and raised.max() == pytest.approx(drop, abs=0.001)  # raised, by the drop at most


def test_the_database_s_marker_legs_reach_beyond_their_femur_and_tibia_by_at_most_the_drop_allowed():
    """The bound of the drop: the default database's walks, measured on markers, put the ankle up to 1.030
    of their femur + tibia from a level hip (half of 0.2 of the leg from the pelvis centre), the median
    walk 0.993."""
    from gaitexport.method.retarget import MAX_DROP

    reach = []
    for walk in DATABASE.walks:
        poulaine = walk.poulaine * ([1, -1, 1] if walk.side == "right" else 1)
        reach.append(np.linalg.norm(poulaine - [0.0, 0.1 * walk.leg_length, 0.0], axis=1).max() / walk.leg_length)
    assert max(reach) == pytest.approx(1.030, abs=0.001) and max(reach) <= 1.0 + MAX_DROP + 1e-3
    assert np.median(reach) == pytest.approx(0.993, abs=0.002)


def test_a_walk_the_drop_makes_feasible_is_solved_by_the_main_command(lucy):
    """Lucy's largest step at her stance was 56.0 cm with a level pelvis; lowered (at most 3 % of her
    leg) it is 62.9 cm, and the main command solves a 62 cm step (drop 1.40 cm) to 0.1 mm."""
    from gaitexport.pipeline import generate

    with pytest.raises(HypothesisError, match="the largest feasible step with this stance and spacing is 62.9 cm"):
        retarget(DATABASE, lucy.skeleton, lucy_hypotheses(step=0.95))
    walk = generate(DATABASE, lucy, lucy_hypotheses(step=0.62))
    assert walk.retargeted.corrections["pelvis_drop_m"] == pytest.approx(0.0140, abs=0.0002)
    assert walk.retargeted.reach_margin >= 0 and walk.ik.max_error <= 1e-4


def lucy_hypotheses(**kwargs) -> Hypotheses:
    return Hypotheses(step=kwargs.pop("step"), spacing=0.04, **kwargs)


def test_the_speed_donors_are_the_timed_walks_nearest_in_stance_and_step(lucy):
    """The walks that time a walk are weighted by a kernel of 0.05 leg lengths in stance height and 0.05
    in step, jointly: by leave-one-subject-out, the default speed of the 118 timed walks is 1.020 of the
    measured on average (on the 72 of database version 3: 1.040, and 1.095 with the stance-matched
    duration and the x axis's stride per step). Lucy at a 35 cm step (0.65 of her leg, shorter than every
    normal walk's) takes short-stepping donors and walks 0.63 m/s (0.67 before); at her default step
    (44.2 cm) 0.87 m/s, within the 0.6-1.3 m/s
    published for A.L. 288-1."""
    from gaitexport.method.timing import SPEED_BANDWIDTHS, speed_donors

    skeleton = lucy.skeleton
    walk = retarget(DATABASE, skeleton, lucy_hypotheses(step=0.35))
    timed, indices, weights = speed_donors(DATABASE.pool, 0.35, stance_height_of(skeleton), skeleton.leg_length)
    scaled = sum(((timed.ratio[name][indices] - value / skeleton.leg_length) / SPEED_BANDWIDTHS[name]) ** 2
                 for name, value in (("stance_height", stance_height_of(skeleton)), ("step", 0.35)))
    np.testing.assert_allclose(weights, np.exp(-0.5 * scaled) / np.exp(-0.5 * scaled).sum(), rtol=1e-9)
    assert [d["walk"] for d in walk.speed_donors] == [timed[k].id for k in indices[np.argsort(-weights, kind="stable")]]
    assert walk.speed == pytest.approx(0.629, abs=0.005)
    assert retarget(DATABASE, skeleton, lucy_hypotheses(step=0.442)).speed == pytest.approx(0.87, abs=0.01)
    loso = validate(DATABASE, leave_one_subject_out=True).speeds()
    assert loso["walks"] == 118 and loso["mean_ratio"] == pytest.approx(1.020, abs=0.003)
