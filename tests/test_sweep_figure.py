"""The sweep's figure read as its reader would: every heat map on the grid's cm range whatever the
grid (1 x 1, 1 x 7, 7 x 1, 3 x 3, 400 x 400 binned), cells with no feasible hypothesis grey and
hatched (never a colour of the map), units on every colour bar, the best hypothesis starred, tick
labels that never overprint, a title naming the target, the database and the grid, a PNG of one
size whatever the grid, the same bytes on a rerun.

The aggregates are built through the sweep's own accumulation (``_Aggregate.add``) from synthetic
scores (no solving); one real 3 x 2 sweep of Lucy goes through the command line.
"""

from __future__ import annotations

import io
import itertools
import struct
from functools import lru_cache

import numpy as np
import pytest

import gaitexport.studies.sweep_figure as sweep_figure
from gaitexport.cli.main import main
from gaitexport.studies.sweep import HEAT_MAPS, SCORES, SweepGrid, SweepSummary, _Aggregate

from paths import FIXTURES

GRIDS = {"1x1": (1, 1), "1x7": (1, 7), "7x1": (7, 1), "3x3": (3, 3), "400x400": (400, 400)}
"""Steps x spacings of the synthetic grids."""
STEP_CM, SPACING_CM = (20.0, 50.0), (0.0, 10.0)
"""The synthetic grids' ranges (one value: the first)."""
INFEASIBLE_STEP_CM = 40.0
"""Synthetic hypotheses of longer steps are infeasible (none in the 1-step grids): the last third
of the step range, on a 3-step grid as on a 400-step one."""
DATABASE = "default (79 walks, 33f018fc64ef)"
LIMIT_PX = (1600, 750)
"""The figure's pixel size (sweep_figure.FIGURE_SIZE_IN at sweep_figure.FIGURE_DPI)."""
MAX_BYTES = 400_000


def _values(count: int, span: tuple[float, float]) -> tuple[float, ...]:
    """``count`` evenly spaced values over ``span`` (cm), in metres."""
    return tuple(float(v) / 100 for v in (np.linspace(*span, count) if count > 1 else [span[0]]))


def _grid(key: str) -> SweepGrid:
    steps, spacings = GRIDS[key]
    return SweepGrid(_values(steps, STEP_CM), _values(spacings, SPACING_CM))


@lru_cache(maxsize=None)
def _summary(key: str) -> SweepSummary:
    """The grid's aggregate of smooth synthetic scores, the long steps infeasible."""
    grid = _grid(key)
    indices = np.arange(len(grid))
    step = np.array(grid.steps)[indices // len(grid.spacings)] * 100
    spacing = np.array(grid.spacings)[indices % len(grid.spacings)] * 100
    return _scored(grid, step, spacing, step - 30)


def _scored(grid: SweepGrid, step_cm: np.ndarray, spacing_cm: np.ndarray, off_best_cm: np.ndarray) -> SweepSummary:
    """The aggregate of smooth synthetic scores of every hypothesis of ``grid`` (its steps and spacings,
    and how far its step is from the least internal work), the long steps infeasible, added in chunks
    as the sweep adds them."""
    indices = np.arange(len(grid))
    feasible = step_cm <= INFEASIBLE_STEP_CM
    scores = np.full((len(grid), len(SCORES)), np.nan)
    fields = {"reach_margin_cm": 10 - step_cm / 5, "limit_margin_deg": 20 - spacing_cm, "froude": step_cm ** 2 / 1e4,
              "internal_work_j_per_kg_m": 0.1 + (off_best_cm / 30) ** 2 + spacing_cm / 50}
    for name, values in fields.items():
        scores[feasible, SCORES.index(name)] = values[feasible]
    aggregate = _Aggregate(grid, best=10)
    for start in range(0, len(grid), 4096):
        part = slice(start, start + 4096)
        aggregate.add(indices[part], feasible[part], scores[part])
    return SweepSummary(aggregate.total, aggregate.feasible, aggregate.total, True,
                        [index for _, index in aggregate.best], aggregate)


@lru_cache(maxsize=None)
def _drawn(key: str):
    """(figure, renderer) of the grid's figure, drawn; (kept open for the module's tests)."""
    figure = sweep_figure.sweep_figure(_summary(key), _grid(key), [], "synthetic", DATABASE)
    figure.canvas.draw()
    return figure, figure.canvas.get_renderer()


@lru_cache(maxsize=None)
def _png(key: str, folder: str) -> bytes:
    from pathlib import Path

    path = Path(folder) / f"{key}.png"
    sweep_figure.write_sweep_png(_summary(key), _grid(key), [], "synthetic", path, DATABASE)
    return path.read_bytes()


def _heat_map_axes(figure):
    return [axis for axis in figure.axes if axis.get_xlabel().startswith("step")]


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _half_increment(values_cm: np.ndarray) -> float:
    return float(np.diff(values_cm).min()) / 2 if len(values_cm) > 1 else sweep_figure.SINGLE_VALUE_HALF_WIDTH_CM


@pytest.mark.parametrize("key", GRIDS)
def test_every_heat_map_spans_the_grids_cm_range(key):
    figure, _ = _drawn(key)
    grid = _grid(key)
    axes = _heat_map_axes(figure)
    assert len(axes) == 1 + len(HEAT_MAPS)
    for values_m, limits in [(grid.steps, [a.get_xlim() for a in axes]), (grid.spacings, [a.get_ylim() for a in axes])]:
        values = np.array(values_m) * 100
        tolerance = _half_increment(values) + 1e-9
        for low, high in limits:
            assert values.min() - tolerance <= low <= values.min() and values.max() <= high <= values.max() + tolerance
    assert all(a.get_xlabel() == "step (cm)" and a.get_ylabel() == "spacing (cm)" for a in axes)


def _labels(axis, which: str, renderer):
    """The tick labels drawn on an axis's ``which`` ("x" or "y"), within its view, with text."""
    low, high = sorted(axis.get_xlim() if which == "x" else axis.get_ylim())
    ticks = axis.get_xticks() if which == "x" else axis.get_yticks()
    labels = axis.get_xticklabels() if which == "x" else axis.get_yticklabels()
    span = high - low
    return [label.get_window_extent(renderer) for tick, label in zip(ticks, labels)
            if low - 1e-9 * span <= tick <= high + 1e-9 * span and label.get_visible() and label.get_text()]


@pytest.mark.parametrize("key", GRIDS)
def test_tick_labels_never_overprint_and_at_least_two_per_axis(key):
    figure, renderer = _drawn(key)
    heat_maps = _heat_map_axes(figure)
    for axis in figure.axes:
        bar = axis.get_label() == "<colorbar>"
        for which in "xy":
            boxes = _labels(axis, which, renderer)
            if axis in heat_maps or (bar and which == "y"):
                assert len(boxes) >= 2, (key, axis.get_xlabel(), axis.get_ylabel(), which)
            for first, second in itertools.combinations(boxes, 2):
                assert not first.overlaps(second), (key, axis.get_xlabel(), axis.get_ylabel(), which)


@pytest.mark.parametrize("key", GRIDS)
def test_colour_bars_name_their_units_and_the_best_is_starred(key):
    figure, _ = _drawn(key)
    bars = [axis.get_ylabel() for axis in figure.axes if axis.get_label() == "<colorbar>"]
    assert bars == ["feasible share (fraction)", "reach margin (cm)", "limit margin (deg)", "froude (dimensionless)",
                    "internal work (J/(kg m))"]
    grid, best = _grid(key), _summary(key).best[0]
    expected = np.array([grid.hypotheses(best).step, grid.hypotheses(best).spacing]) * 100
    for axis in _heat_map_axes(figure):
        stars = [line for line in axis.get_lines() if line.get_marker() == "*"]
        assert len(stars) == 1
        assert np.allclose(np.ravel(stars[0].get_xydata()), expected, atol=1e-9)
    # the synthetic work is least at spacing 0 and the step nearest 30 cm
    assert expected[1] == 0.0
    assert expected[0] == min(np.array(grid.steps) * 100, key=lambda step: abs(step - 30.0))


def _suptitle(figure) -> str:
    """The figure's title: the one text of the figure itself (Figure.get_suptitle is matplotlib 3.8's)."""
    (title,) = figure.texts
    return title.get_text()


def test_the_title_names_the_target_the_database_and_the_grid():
    figure, _ = _drawn("400x400")
    title = _suptitle(figure)
    for text in ("synthetic", DATABASE, "step 20-50 cm (400 values)", "spacing 0-10 cm (400 values)",
                 "160,000 hypotheses", "60 x 60 cells, binned"):
        assert text in title, text
    assert "step 20 cm (1 value)" in _suptitle(_drawn("1x7")[0])
    assert "spacing 0 cm (1 value)" in _suptitle(_drawn("7x1")[0])


def _pixels(figure):
    """The figure as rendered: (height, width, 3) uint8."""
    return np.asarray(figure.canvas.buffer_rgba())[:, :, :3]


def _cell_pixels(figure, axis, step_cm: float, spacing_cm: float) -> np.ndarray:
    """The rendered pixels of a small square (7 x 7 px) around a point of a heat map."""
    x, y = axis.transData.transform((step_cm, spacing_cm))
    height = figure.canvas.get_width_height()[1]
    row, column = int(round(height - y)), int(round(x))
    return _pixels(figure)[row - 3:row + 4, column - 3:column + 4].reshape(-1, 3).astype(int)


@pytest.mark.parametrize("key", ["3x3", "400x400", "7x1"])
def test_cells_without_a_feasible_hypothesis_are_grey_and_hatched(key):
    figure, _ = _drawn(key)
    for axis in _heat_map_axes(figure)[1:]:  # the share map shows 0 for them, a value
        infeasible = _cell_pixels(figure, axis, 50.0, 5.0 if key != "7x1" else 0.0)
        feasible = _cell_pixels(figure, axis, 25.0, 5.0 if key != "7x1" else 0.0)
        assert np.ptp(infeasible, axis=1).max() <= 2  # grey: no colour of viridis is
        assert len({tuple(p) for p in infeasible}) >= 2  # hatched: two greys
        assert np.ptp(feasible, axis=1).min() > 20  # a colour of the map
    legend = [text.get_text() for legend in figure.legends for text in legend.get_texts()]
    assert "no feasible hypothesis" in legend


def test_png_of_one_size_whatever_the_grid_and_the_same_bytes_again(tmp_path):
    small, large = _png("3x3", str(tmp_path)), _png("400x400", str(tmp_path))
    assert _png_size(small) == _png_size(large) == LIMIT_PX
    assert len(small) < MAX_BYTES and len(large) < MAX_BYTES
    assert abs(len(small) - len(large)) <= 0.1 * len(small), (len(small), len(large))
    again = tmp_path / "again.png"
    sweep_figure.write_sweep_png(_summary("3x3"), _grid("3x3"), [], "synthetic", again, DATABASE)
    assert again.read_bytes() == small


def test_a_real_sweep_through_the_command_line(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    code = main(["sweep", str(FIXTURES / "lucy.json"), "--step", "30:40:5", "--spacing", "2,4", "-o",
                 str(tmp_path / "s"), "--jobs", "1", "-q"], out, err)
    assert code == 0, err.getvalue()
    data = (tmp_path / "s.png").read_bytes()
    assert _png_size(data) == LIMIT_PX and len(data) < MAX_BYTES


@pytest.mark.parametrize("key", GRIDS)
def test_no_text_of_one_panel_overprints_another_panels(key):
    figure, renderer = _drawn(key)
    boxes = []
    for number, axis in enumerate(figure.axes):
        texts = [axis.xaxis.label, axis.yaxis.label, axis.title]
        boxes += [(number, text.get_window_extent(renderer)) for text in texts if text.get_visible() and text.get_text()]
        boxes += [(number, box) for which in "xy" for box in _labels(axis, which, renderer)]
    for (first, one), (second, other) in itertools.combinations(boxes, 2):
        assert first == second or not one.overlaps(other), (key, figure.axes[first].get_label(),
                                                           figure.axes[second].get_label())


def test_a_list_out_of_order_is_drawn_by_position_and_cells_not_run_are_white():
    grid = SweepGrid((0.40, 0.30, 0.35), (0.02, 0.04))
    aggregate = _Aggregate(grid, best=10)
    scores = np.ones((2, len(SCORES)))
    aggregate.add(np.array([0, 1]), np.array([True, True]), scores)  # step 40 cm only: the others not run
    summary = SweepSummary(2, 2, 2, False, [index for _, index in aggregate.best], aggregate)
    figure = sweep_figure.sweep_figure(summary, grid, [], "partial", DATABASE)
    figure.canvas.draw()
    for axis in _heat_map_axes(figure):
        assert axis.get_xlabel() == "step (position in the list given)" and axis.get_ylabel() == "spacing (cm)"
        assert axis.get_xlim() == (-0.5, 2.5) and axis.get_ylim() == (1.0, 5.0)
        white = _cell_pixels(figure, axis, 2.0, 3.0)
        assert (white == 255).all()


def test_a_blank_made_ahead_on_the_preload_thread_gives_the_same_png(tmp_path):
    preloaded = sweep_figure.preload(_grid("3x3"))
    blank = preloaded.blank()
    assert blank is not None and preloaded.blank() is None  # handed over once
    path = tmp_path / "ahead.png"
    sweep_figure.write_sweep_png(_summary("3x3"), _grid("3x3"), [], "synthetic", path, DATABASE, blank)
    assert path.read_bytes() == _png("3x3", str(tmp_path))


def test_a_blank_made_ahead_is_filled_when_the_grid_is_binned_as_it_was():
    blank = sweep_figure.preload(_grid("400x400")).blank()
    assert blank.bins == _summary("400x400").aggregate.bins == (60, 60)
    assert sweep_figure.sweep_figure(_summary("400x400"), _grid("400x400"), [], "synthetic", DATABASE,
                                     blank) is blank.figure


def test_a_blank_for_another_grid_is_not_used(tmp_path):
    other = sweep_figure.blank_figure(_grid("3x3"), (3, 3))
    figure = sweep_figure.sweep_figure(_summary("1x7"), _grid("1x7"), [], "synthetic", DATABASE, other)
    assert figure is not other.figure
    path = tmp_path / "other.png"
    sweep_figure.write_sweep_png(_summary("1x7"), _grid("1x7"), [], "synthetic", path, DATABASE, other)
    assert path.read_bytes() == _png("1x7", str(tmp_path))


STANCE_GRIDS = {"3x3x5": 5, "7x1x10": 10}
"""Grids of several stance heights (44 cm upwards, 2 cm apart): 5 drawn each, 10 binned into 6."""


@lru_cache(maxsize=None)
def _stance_grid(key: str) -> SweepGrid:
    from gaitexport.studies.sweep import Stance

    steps, spacings = (3, 3) if key.startswith("3x3") else (7, 1)
    return SweepGrid(_values(steps, STEP_CM), _values(spacings, SPACING_CM),
                     tuple(Stance(height=0.44 + 0.02 * k) for k in range(STANCE_GRIDS[key])))


@lru_cache(maxsize=None)
def _stance_summary(key: str) -> SweepSummary:
    """Synthetic scores whose internal work is least at a step that grows with the stance (the best of
    each stance is then at another step); the long steps infeasible."""
    grid = _stance_grid(key)
    indices = np.arange(len(grid))
    stance, step, spacing = np.array([grid.split(int(i)) for i in indices]).T
    step_cm, spacing_cm = np.array(grid.steps)[step] * 100, np.array(grid.spacings)[spacing] * 100
    return _scored(grid, step_cm, spacing_cm, step_cm - 20 - 5 * stance)


@lru_cache(maxsize=None)
def _stance_drawn(key: str):
    figure = sweep_figure.sweep_figure(_stance_summary(key), _stance_grid(key), [], "synthetic", DATABASE)
    figure.canvas.draw()
    return figure, figure.canvas.get_renderer()


@pytest.mark.parametrize("key", STANCE_GRIDS)
def test_a_grid_of_stances_draws_a_heat_map_per_stance_with_its_best_starred(key):
    figure, renderer = _stance_drawn(key)
    grid, aggregate = _stance_grid(key), _stance_summary(key).aggregate
    by_stance = [axis for axis in _heat_map_axes(figure) if axis.get_title()]
    assert len(by_stance) == min(STANCE_GRIDS[key], sweep_figure.STANCE_PANELS) == aggregate.stance_bins
    titles = [axis.get_title() for axis in by_stance]
    if key == "3x3x5":
        assert titles == [f"stance height {h} cm" for h in (44, 46, 48, 50, 52)]
    else:  # ten into six, consecutive values together
        assert titles[0] == "stance height 44 cm to\n46 cm (2 values)" and titles[-1] == "stance height 62 cm"
    for b, axis in enumerate(by_stance):
        (star,) = [line for line in axis.get_lines() if line.get_marker() == "*"]
        _, step, spacing = grid.split(aggregate.best_by_stance[b][1])
        assert np.allclose(np.ravel(star.get_xydata()), [grid.steps[step] * 100, grid.spacings[spacing] * 100])
    stars = {tuple(np.ravel(line.get_xydata())) for axis in by_stance for line in axis.get_lines()}
    assert len(stars) > 1  # the stances' best are at other steps
    bars = [axis.get_ylabel() for axis in figure.axes if axis.get_label() == "<colorbar>"]
    assert bars[-1] == "internal work (J/(kg m)), by stance"
    assert "stance height 44-" in _suptitle(figure) and "over every stance" in _suptitle(figure)
    boxes = []
    for number, axis in enumerate(figure.axes):
        texts = [axis.xaxis.label, axis.yaxis.label, axis.title]
        boxes += [(number, text.get_window_extent(renderer)) for text in texts if text.get_visible() and text.get_text()]
        boxes += [(number, box) for which in "xy" for box in _labels(axis, which, renderer)]
    for (first, one), (second, other) in itertools.combinations(boxes, 2):
        assert first == second or not one.overlaps(other)


def test_the_figure_of_a_grid_of_stances_is_of_one_size_and_the_same_bytes_again(tmp_path):
    for key in STANCE_GRIDS:
        path = tmp_path / f"{key}.png"
        sweep_figure.write_sweep_png(_stance_summary(key), _stance_grid(key), [], "synthetic", path, DATABASE)
        again = tmp_path / f"{key}-again.png"
        sweep_figure.write_sweep_png(_stance_summary(key), _stance_grid(key), [], "synthetic", again, DATABASE)
        data = path.read_bytes()
        assert _png_size(data) == (1600, 1100) and len(data) < MAX_BYTES and again.read_bytes() == data
