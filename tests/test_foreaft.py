"""The loop's fore-aft place and point 2's phase from the speed (gaitexport.method.foreaft): an option,
not the default; its leave-one-subject-out figures, its fold independence and the exact corrections."""

from __future__ import annotations

import functools
import io
import json

import numpy as np
import pytest
from loso import rebuilt_without_its_subject

from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.database.walks import WalkList, WalkPool
from gaitexport.method.foreaft import RIDGE_STRENGTHS, fit_fore_aft, fore_aft_model
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import retarget
from gaitexport.studies.validate import own_skeleton, validate

DATABASE = load_database()  # the embedded default: 125 walks of 25 subjects


@functools.lru_cache(maxsize=2)
def _loso(fore_aft: bool) -> dict:
    return validate(DATABASE, leave_one_subject_out=True, plan=False, fore_aft=fore_aft).table()


def _class(table: dict, name: str) -> float:
    return table["by_class"][name]["mean_cm"]["mean"]


def test_by_leave_one_subject_out_the_fore_aft_model_lowers_every_class_s_error_a_little():
    """Mean RMS, cm (tolerance 0.005; 0.01 for the smaller classes): 2.906 -> 2.829 over the 125 walks
    (x 5.157 -> 4.915), normal 1.739 -> 1.695, intermediate 4.239 -> 4.134, bent 4.113 -> 3.974: lower in
    every class, far from the issue's targets (1.6 cm overall, 1.5 normal, 3.0 the others)."""
    plain, placed = _loso(False), _loso(True)
    assert plain["mean_cm"]["mean"] == pytest.approx(2.906, abs=0.005)
    assert placed["mean_cm"]["mean"] == pytest.approx(2.829, abs=0.005)
    assert placed["mean_cm"]["x"] == pytest.approx(4.915, abs=0.005)
    assert _class(placed, "normal") == pytest.approx(1.695, abs=0.005)
    assert _class(placed, "intermediate") == pytest.approx(4.134, abs=0.01)
    assert _class(placed, "bent") == pytest.approx(3.974, abs=0.01)
    for name in ("normal", "intermediate", "bent"):
        assert _class(placed, name) < _class(plain, name)
    assert placed["refused"] == 0


def test_the_model_of_a_fold_is_the_model_of_the_other_subjects_walks_alone():
    """Fold independence: the model a leave-one-subject-out fold fits over its pool (the database without
    the subject) is, to the bit, the one fitted over a database holding only the other subjects' walks:
    the subject left out informs neither the fit nor its strength."""
    pool = DATABASE.pool
    for subject in ("HC002D", "bcn_cp1", "crouch2"):
        keep = np.array([w.subject != subject for w in pool])
        fold = fit_fore_aft(pool.rows(keep))
        alone = fit_fore_aft(WalkPool(WalkList([DATABASE.walks.record(k) for k in np.flatnonzero(keep)])))
        for name in ("feature_mean", "feature_scale", "strength", "walks", "subjects"):
            assert getattr(fold, name) == getattr(alone, name)
        for name in ("feature_range", "intercept", "slope", "phase_range"):
            assert getattr(fold, name).tobytes() == getattr(alone, name).tobytes()


def test_the_model_over_the_database_places_faster_walks_further_back_and_their_point_2_later():
    """Over the default database's 118 timed walks of 21 subjects: the x mid-point is -0.061 of the step at
    the mean sqrt(Froude) and falls by 0.021 per standard deviation; point 2 is at 0.294 of the cycle and
    rises by 0.025 (tolerances 0.002); predictions stay within the fitted walks' range; fitted the same
    twice (deterministic)."""
    model = fit_fore_aft(DATABASE.pool)
    assert (model.walks, model.subjects) == (118, 21) and model.strength in RIDGE_STRENGTHS
    assert model.intercept == pytest.approx([-0.061, 0.294], abs=0.002)
    assert model.slope == pytest.approx([-0.021, 0.025], abs=0.002)
    low, high = model.predict(0.0), model.predict(10.0)  # beyond the walks' speeds: held at their edges
    assert low == model.predict(model.feature_range[0] ** 2) and high == model.predict(model.feature_range[1] ** 2)
    assert model.phase_range[0] <= low[1] < high[1] <= model.phase_range[1]
    again = fit_fore_aft(DATABASE.pool)
    assert again.intercept.tobytes() == model.intercept.tobytes() and again.slope.tobytes() == model.slope.tobytes()
    assert fore_aft_model(DATABASE.pool) is fore_aft_model(DATABASE.pool)  # fitted once per pool


def test_the_placed_loop_keeps_the_step_spacing_and_stance_exact_and_the_reach_check_lowers_it():
    """HC036A10-L127 rebuilt without its subject, placed fore and aft (its loop moved back by 0.56 cm, point
    2 moved in phase): the x extent is the step, 2 |y| and -z at point 3 the spacing and the stance height
    (to 1e-9 m), and the reach check lowers its pelvis by 0.94 cm (1.00 cm as blended) into reach."""
    walk, placed = rebuilt_without_its_subject(DATABASE, "HC036A10-L127", fore_aft=True)
    _, plain = rebuilt_without_its_subject(DATABASE, "HC036A10-L127")
    assert placed.corrections["fore_aft_shift_m"] == pytest.approx(-0.0056, abs=0.0002)
    assert "fore_aft_shift_m" not in plain.corrections
    assert placed.loop_left.phases[1] != plain.loop_left.phases[1]
    low, high = placed.loop_left.extent(0)
    assert high - low == pytest.approx(walk.step, abs=1e-9)
    points = placed.loop_left.points
    assert 2 * abs(points[2, 1]) == pytest.approx(walk.spacing, abs=1e-9)
    assert -points[2, 2] == pytest.approx(walk.stance_height, abs=1e-9)
    assert placed.reach_margin >= 0
    assert placed.corrections["pelvis_drop_m"] == pytest.approx(0.0094, abs=0.0002)
    assert plain.corrections["pelvis_drop_m"] == pytest.approx(0.0100, abs=0.0002)


def test_a_walk_matched_exactly_keeps_its_own_place_so_the_self_coherent_figures_do_not_move():
    """A loop whose x is one walk's (the walk's own parameters, or the paper's nearest walk) is not moved:
    self-coherent validation is the same with and without the model (0.885 cm)."""
    walk = DATABASE.walks[0]
    hypotheses = Hypotheses(step=walk.step, spacing=walk.spacing, stance_height=walk.stance_height)
    assert "fore_aft_shift_m" not in retarget(DATABASE, own_skeleton(walk), hypotheses, fore_aft=True).corrections
    nearest = retarget(DATABASE, own_skeleton(walk), Hypotheses(step=0.9 * walk.step, spacing=walk.spacing),
                       blend=1, fore_aft=True)
    assert "fore_aft_shift_m" not in nearest.corrections
    plain = validate(DATABASE, plan=False).table()["mean_cm"]
    placed = validate(DATABASE, plan=False, fore_aft=True).table()["mean_cm"]
    assert placed == plain and plain["mean"] == pytest.approx(0.885, abs=0.002)


def test_validate_fore_aft_on_the_command_line_reports_the_option():
    """``validate --loso --no-plan --fore-aft --json`` gives the figures of ``fore_aft=True`` and says so;
    without the flag, the default's."""
    out = io.StringIO()
    assert main(["validate", "--loso", "--no-plan", "--fore-aft", "--json"], out=out, err=io.StringIO()) == 0
    report = json.loads(out.getvalue())
    assert report["fore_aft"] is True and report["mean_cm"] == pytest.approx(_loso(True)["mean_cm"]["mean"], abs=1e-12)
