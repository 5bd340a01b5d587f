"""The sweep: the same table on either executor, streamed in grid order, resumable, interruptible,
scored; a plot of bounded size."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

import gaitexport.studies.sweep as sweep
from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.executors import ProcessExecutor
from gaitexport.method.hypotheses import froude_number
from gaitexport.method.retarget import stance_height_of
from gaitexport.pipeline import RunSettings, generate_many
from gaitexport.studies.sweep import COLUMNS, PLOT_BINS, Stance, SweepGrid, _Aggregate, run_sweep
from gaitexport.targets.descriptor import load_descriptor

from paths import FIXTURES

DATABASE = load_database()
LUCY = load_descriptor(FIXTURES / "lucy.json")
GRID = SweepGrid((0.30, 0.35, 0.40, 0.90), (0.02, 0.04))
"""Eight hypotheses, two of them (step 90 cm) beyond Lucy's reach."""


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(sweep, "CHUNK", 3)  # several chunks, one of them cut by the grid's end


def _sweep(path, executor=None, **options):
    return run_sweep(LUCY, GRID, path, DATABASE, executor=executor or ProcessExecutor(2), **options)


def _rows(path):
    with open(path, newline="") as table:
        return list(csv.DictReader(table))


def test_rows_in_grid_order_scored_with_units(tmp_path, small_chunks):
    summary = _sweep(tmp_path / "s.csv")
    rows = _rows(tmp_path / "s.csv")
    assert summary.finished and summary.total == summary.made == 8 and summary.feasible == 6
    assert [(float(r["step_cm"]), float(r["spacing_cm"])) for r in rows] == [
        (s, w) for s in (30, 35, 40, 90) for w in (2, 4)]
    assert list(rows[0]) == list(COLUMNS)
    for row in rows:
        if row["feasible"] == "False":
            assert "largest feasible step" in row["reason"] and math.isnan(float(row["reach_margin_cm"]))
            continue
        assert float(row["reach_margin_cm"]) > 0 and float(row["limit_margin_deg"]) > 0
        assert float(row["limit_margin_deg"]) == pytest.approx(
            min(float(row[f"limit_margin_{name}_deg"]) for name in sweep.DOF_NAMES), rel=1e-5)
        froude = froude_number(float(row["speed_m_s"]), LUCY.skeleton.leg_length)
        assert float(row["froude"]) == pytest.approx(froude, rel=1e-5)
        assert 0.01 < float(row["internal_work_j_per_kg_m"]) < 5.0  # J/(kg m): a fraction of walking's ~2
        assert 1.0 <= float(row["toe_clearance_cm"]) <= 6.0  # cm: at least the feet's designed 1.06 in mid-swing
    assert summary.best[0] in range(6) and len(summary.best) == 6


def test_dask_local_cluster_gives_the_same_table(tmp_path, small_chunks):
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install 'gaitexport[dask]'")
    from gaitexport.executors import DaskExecutor

    _sweep(tmp_path / "processes.csv")
    _sweep(tmp_path / "dask.csv", DaskExecutor(jobs=2))  # worker processes: the context pickled to each
    assert (tmp_path / "dask.csv").read_bytes() == (tmp_path / "processes.csv").read_bytes()


def test_resume_after_a_kill_makes_only_the_missing_rows(tmp_path, small_chunks):
    _sweep(tmp_path / "whole.csv")
    whole = (tmp_path / "whole.csv").read_bytes()
    lines = whole.splitlines(keepends=True)
    # rows 0-2 kept, then a row cut short by a kill
    (tmp_path / "cut.csv").write_bytes(b"".join(lines[:4]) + lines[4][:20])
    summary = _sweep(tmp_path / "cut.csv", resume=True)
    assert summary.made == 5 and summary.total == 8 and (tmp_path / "cut.csv").read_bytes() == whole
    # rows missing in the middle: the two runs are merged into grid order
    (tmp_path / "gaps.csv").write_bytes(b"".join(lines[:2] + lines[5:7]))
    summary = _sweep(tmp_path / "gaps.csv", resume=True)
    assert summary.made == 5 and (tmp_path / "gaps.csv").read_bytes() == whole


def test_envelopes_sent_by_the_chunks_are_the_walks_made_again(tmp_path, small_chunks):
    whole = _sweep(tmp_path / "whole.csv")
    assert sorted(whole.aggregate.envelopes) == sorted(whole.best)  # 6 feasible, all among the drawn 10
    lines = (tmp_path / "whole.csv").read_bytes().splitlines(keepends=True)
    (tmp_path / "cut.csv").write_bytes(b"".join(lines[:4]))  # rows 0-2 resumed: their scores only
    resumed = _sweep(tmp_path / "cut.csv", resume=True)
    assert resumed.best == whole.best and not {0, 1, 2} & set(resumed.aggregate.envelopes)
    sent = sweep.best_envelopes(whole, DATABASE, LUCY, GRID, RunSettings())
    made = sweep.best_envelopes(resumed, DATABASE, LUCY, GRID, RunSettings())  # rows 0-2's walks made again
    again = [sweep.envelope_of(walk) for walk in generate_many(DATABASE, LUCY, [GRID.hypotheses(i) for i in whole.best])]
    assert len(sent) == 6 and all(e.shape == (len(sweep.ENVELOPE_DOFS), sweep.ENVELOPE_SAMPLES) for e in sent)
    for s, m, a in zip(sent, made, again):  # degrees: the same bits whichever walks were solved together
        assert np.array_equal(s, a) and np.array_equal(m, a)
    knee = sweep.ENVELOPE_DOFS.index("knee_angle_r")
    assert -80.0 < again[0][knee].min() < -20.0  # deg: the knee's flexion in swing (OpenSim's sign)


def test_ctrl_c_leaves_a_valid_table_of_what_finished(tmp_path, small_chunks):
    def interrupt(rows):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _sweep(tmp_path / "s.csv", progress=interrupt)
    rows = _rows(tmp_path / "s.csv")
    assert len(rows) == 3 and all(len(r) == len(COLUMNS) for r in rows)
    assert _sweep(tmp_path / "s.csv", resume=True).made == 5


def test_resume_refuses_another_grid(tmp_path):
    _sweep(tmp_path / "s.csv")
    code, _, err = _cli(["--step", "31,32", "--spacing", "2", "-o", str(tmp_path / "s"), "--resume"])
    assert code == 2 and "is not a row of this grid" in err and "Traceback" not in err


def test_plot_aggregates_are_bounded_for_a_million_hypotheses():
    grid = SweepGrid(tuple(np.linspace(0.2, 0.5, 1000)), tuple(np.linspace(0.0, 0.1, 1000)))
    aggregate = _Aggregate(grid, best=10)
    indices = np.arange(0, len(grid), 997)
    scores = np.ones((len(indices), len(sweep.SCORES)))
    aggregate.add(indices, np.ones(len(indices), bool), scores)
    assert aggregate.sums.shape == (len(sweep.HEAT_MAPS), PLOT_BINS * PLOT_BINS)
    assert aggregate.counts.sum() == len(indices) and len(aggregate.best) == 10


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    return main(["sweep", str(FIXTURES / "lucy.json"), *argv], out, err), out.getvalue(), err.getvalue()


def test_top_k_writes_the_best_assets_and_a_bounded_plot(tmp_path):
    code, out, err = _cli(["--step", "30:40:5", "--spacing", "2,4", "-o", str(tmp_path / "s"), "--top", "2",
                           "--jobs", "2"])
    assert code == 0, err
    assert (tmp_path / "s_top1.usda").exists() and (tmp_path / "s_top2.glb").exists()
    assert "6 hypotheses for" in out and "best 1:" in out
    assert (tmp_path / "s.png").stat().st_size < 400_000


def test_parquet_beside_the_csv_when_pyarrow_is_installed(tmp_path):
    parquet = pytest.importorskip("pyarrow.parquet", reason="Parquet is written only when pyarrow is installed")
    _sweep(tmp_path / "s.csv")
    path = sweep.write_parquet(tmp_path / "s.csv", tmp_path / "s.parquet")
    table = parquet.read_table(path)
    assert table.num_rows == 8 and table.column_names == list(COLUMNS)


def test_the_toe_clearance_is_the_animations(tmp_path):
    """A row's toe clearance is what the main command measures on the walk's glTF animation (the toe
    joints' positions as written, float32: gaitexport.pipeline.feet_of_animation), within 0.01 cm (the
    row's is the plan's, the animation's the solved legs': the inverse kinematics' 0.1 mm tolerance)."""
    from gaitexport.pipeline import RunSettings, run

    _sweep(tmp_path / "s.csv")
    rows = [row for row in _rows(tmp_path / "s.csv") if row["feasible"] == "True"]
    assert len(rows) == 6
    for row in rows:
        hypotheses = GRID.hypotheses(GRID.keys(LUCY)[tuple(row[name] for name in COLUMNS[:5])])
        feet = run(DATABASE, LUCY, hypotheses, RunSettings()).feet
        animated = min(feet[side]["toe_clearance_cm"] for side in ("left", "right"))
        assert float(row["toe_clearance_cm"]) == pytest.approx(animated, abs=1e-2)


STANCES = SweepGrid((0.30, 0.40), (0.02, 0.04), (Stance(height=0.44), Stance(height=0.50), Stance(rest=(0.35, -0.70))))
"""Twelve hypotheses: two stance heights and a rest stance (20/-40 deg), each with two steps and two spacings."""


def test_a_grid_of_stances_carries_each_row_s_stance_and_is_the_sweeps_of_each_stance(tmp_path, small_chunks):
    """Stance outermost, then step, then spacing; each row carries its stance (the hypothesis's stance
    height, or its rest stance's, and the rest stance the inverse kinematics holds near), and is the row
    a sweep of that one stance writes, byte for byte."""
    run_sweep(LUCY, STANCES, tmp_path / "all.csv", DATABASE, executor=ProcessExecutor(2))
    rows = _rows(tmp_path / "all.csv")
    rest_height = 100 * stance_height_of(LUCY.skeleton.with_rest(0.35, -0.70))
    assert [(float(r["stance_height_cm"]), float(r["step_cm"]), float(r["spacing_cm"])) for r in rows] == [
        (h, s, w) for h in (44.0, 50.0, pytest.approx(rest_height, abs=1e-4)) for s in (30, 40) for w in (2, 4)]
    assert {(r["stance_hip_deg"], r["stance_knee_deg"]) for r in rows[:8]} == {
        (f"{np.degrees(LUCY.skeleton.rest_hip):.6g}", f"{np.degrees(LUCY.skeleton.rest_knee):.6g}")}
    for row in rows[8:]:
        assert float(row["stance_hip_deg"]) == pytest.approx(np.degrees(0.35), abs=1e-4)
        assert float(row["stance_knee_deg"]) == pytest.approx(np.degrees(-0.70), abs=1e-4)
    lines = (tmp_path / "all.csv").read_bytes().splitlines(keepends=True)
    for k, stance in enumerate(STANCES.stances):
        run_sweep(LUCY, SweepGrid(STANCES.steps, STANCES.spacings, (stance,)), tmp_path / f"{k}.csv", DATABASE,
                  executor=ProcessExecutor(1))
        assert (tmp_path / f"{k}.csv").read_bytes().splitlines(keepends=True)[1:] == lines[1 + 4 * k:5 + 4 * k]
    assert float(rows[4]["speed_m_s"]) != float(rows[0]["speed_m_s"])  # the stances give other walks


def test_a_grid_of_stances_resumes_and_runs_on_dask_as_one_stance_does(tmp_path, small_chunks):
    run_sweep(LUCY, STANCES, tmp_path / "whole.csv", DATABASE, executor=ProcessExecutor(2))
    whole = (tmp_path / "whole.csv").read_bytes()
    lines = whole.splitlines(keepends=True)
    (tmp_path / "gaps.csv").write_bytes(b"".join(lines[:3] + lines[7:10]))  # rows of each stance kept
    summary = run_sweep(LUCY, STANCES, tmp_path / "gaps.csv", DATABASE, executor=ProcessExecutor(2), resume=True)
    assert summary.made == 7 and summary.total == 12 and (tmp_path / "gaps.csv").read_bytes() == whole
    pytest.importorskip("distributed", reason="dask is an optional extra: pip install 'gaitexport[dask]'")
    from gaitexport.executors import DaskExecutor

    run_sweep(LUCY, STANCES, tmp_path / "dask.csv", DATABASE, executor=DaskExecutor(jobs=2))
    assert (tmp_path / "dask.csv").read_bytes() == whole


def test_the_lucy_sweep_over_stance_heights(tmp_path):
    """The issue's command: a table whose rows carry each of the five stance heights (100 rows) and a
    figure of one heat map per stance height, each stance's best starred."""
    code, out, err = _cli(["--step", "25:45:5", "--spacing", "2:8:2", "--stance-height", "44:52:2", "-o",
                           str(tmp_path / "s"), "--jobs", "2"])
    assert code == 0, err
    rows = _rows(tmp_path / "s.csv")
    assert len(rows) == 100 and [float(r["stance_height_cm"]) for r in rows[::20]] == [44, 46, 48, 50, 52]
    assert "100 hypotheses for" in out and "stance height" in out.split("best 1:")[1].splitlines()[0]


@pytest.mark.parametrize("text, stances", [
    ("20/-40", [(20.0, -40.0)]),
    ("10/-20,20/-40", [(10.0, -20.0), (20.0, -40.0)]),
    ("10:30:10/-20:-60:-20", [(10.0, -20.0), (20.0, -40.0), (30.0, -60.0)]),
])
def test_stance_options_of_the_sweep(tmp_path, text, stances):
    code, out, err = _cli(["--step", "30", "--spacing", "4", "--stance", text, "-o", str(tmp_path / "s"), "--jobs", "1"])
    assert code == 0, err
    rows = _rows(tmp_path / "s.csv")
    assert [(float(r["stance_hip_deg"]), float(r["stance_knee_deg"])) for r in rows] == stances


@pytest.mark.parametrize("option, text, message", [
    ("--stance", "10:30:10/-20:-80:-10", "pairs 3 hip angles with 7 knee angles"),
    ("--stance", "10/x", "is not HIP/KNEE in degrees, or a list of them"),
    ("--stance", "a:30:-10/-20:-60:-20", "a:30:-10 is not START:STOP:INCREMENT"),  # a falling range, not numbers
    ("--stance", "10:30:10/-20:x:-20", "-20:x:-20 is not START:STOP:INCREMENT"),
    ("--stance", "200/-40", "the hip angle 200 deg is outside the chain's limits"),
    ("--stance-height", "44:x:2", "is not START:STOP:INCREMENT"),
])
def test_a_stance_range_that_is_not_one_is_one_line_and_exit_2(tmp_path, option, text, message):
    code, _, err = _cli(["--step", "30", "--spacing", "4", option, text, "-o", str(tmp_path / "s")])
    assert code == 2 and message in err and err.count("\n") == 1 and not (tmp_path / "s.csv").exists()
