"""The figure of a sweep (:mod:`gaitexport.studies.sweep`), of one size whatever the grid: a heat map per
score over the grid's cells in cm (binned into at most :data:`~gaitexport.studies.sweep.PLOT_BINS` cells per
axis), the best hypothesis starred on each, and the envelopes of the best hypotheses' angles. A grid of
several stances adds a row of small multiples: the ranking score's heat map for each stance value (at
most :data:`~gaitexport.studies.sweep.STANCE_PANELS`, consecutive values binned beyond), each with its
stance's best starred, on one colour scale; the figure is then taller (:data:`STANCE_FIGURE_SIZE_IN`).

matplotlib's pieces (a Figure on an Agg canvas; no pyplot) are imported when a figure is drawn, or
ahead of it by :func:`preload` on a thread of its own while the sweep's workers run (started once
they are forked: a process forked while a thread imports would inherit its import locks held),
which also makes there the figure's blank for the grid (:func:`blank_figure`: its Axes, their
limits, ticks and labels), so that neither is part of the sweep's serial end.
"""

from __future__ import annotations

import io
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..units import m_to_cm
from .sweep import ENVELOPE_DOFS, ENVELOPE_SAMPLES, HEAT_MAPS, RANK, STANCE_PANELS, SweepGrid, SweepSummary

__all__ = ["Blank", "Preloaded", "blank_figure", "preload", "score_label", "sweep_figure", "write_sweep_png"]


def preload(grid: SweepGrid | None = None) -> Preloaded:
    """Import matplotlib's pieces on a daemon thread, started, and make there the figure's blank for
    ``grid`` when given (:class:`Preloaded`); :func:`sweep_figure` then finds them ready."""
    return Preloaded(grid)


class Preloaded:
    """matplotlib imported on a daemon thread, and the figure's blank for a grid made there (binned as
    the sweep bins it: :attr:`SweepGrid.plot_bins`). A failure leaves no blank: the
    figure is then made whole, and says what is wrong in one line."""

    def __init__(self, grid: SweepGrid | None) -> None:
        self._blank: Blank | None = None
        self._thread = threading.Thread(target=self._run, args=(grid,), name="gaitexport-preload-figure", daemon=True)
        self._thread.start()

    def _run(self, grid: SweepGrid | None) -> None:
        try:
            _import_matplotlib()
            if grid is not None:
                self._blank = blank_figure(grid, grid.plot_bins)
        except Exception:  # noqa: BLE001 - the figure is made again, and says what is wrong in one line
            return

    def blank(self) -> Blank | None:
        """The blank made (once the thread is done), handed over once; None if none was made."""
        self._thread.join()
        blank, self._blank = self._blank, None
        return blank


def _import_matplotlib() -> None:
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import PIL.Image

    PIL.Image.preinit()  # the image plugins its first save imports


SINGLE_VALUE_HALF_WIDTH_CM = 0.5
"""Half the width, cm, of the heat maps' cells along an axis of one value (no increment to go by)."""
FIGURE_SIZE_IN = (16.0, 7.5)
FIGURE_DPI = 100
"""The figure's size and resolution: 1600 x 750 pixels whatever the grid (of one stance)."""
STANCE_FIGURE_SIZE_IN = (16.0, 11.0)
"""The figure of a grid of several stances: 1600 x 1100 pixels whatever the grid, a row of heat maps by
stance between the scores' and the envelopes'."""
TICKS_PER_AXIS = 5
"""The most ticks a heat map's axis or colour bar gets (at least 2): labels never overprint."""
_UNITS = (("_j_per_kg_m", "J/(kg m)"), ("_m_s", "m/s"), ("_mm", "mm"), ("_cm", "cm"), ("_deg", "deg"), ("_s", "s"))
"""A score's unit from its name's suffix (the table's convention); no suffix: dimensionless."""
_NO_FEASIBLE = {"facecolor": "0.85", "edgecolor": "0.45", "hatch": "///", "linewidth": 0.0}
_NOT_RUN = {"facecolor": "white", "edgecolor": "0.45", "linewidth": 0.5}
_BEST = {"marker": "*", "markersize": 13, "markerfacecolor": "white", "markeredgecolor": "black",
         "markeredgewidth": 1.0, "linestyle": "none"}
_LAYOUT = {"left": 0.04, "right": 0.955, "bottom": 0.075, "top": 0.88, "wspace": 0.85, "hspace": 0.38}
_STANCE_LAYOUT = {"left": 0.04, "right": 0.955, "bottom": 0.05, "top": 0.915, "wspace": 0.85, "hspace": 0.45}
"""The panels' places (a fixed layout: the figure is the same size whatever the grid, its tick
labels at most :data:`TICKS_PER_AXIS` short numbers)."""
COLOUR_LEVELS = 10
"""The heat maps' colours: viridis in this many steps, each a band of the colour bar (values read
by class; a PNG of about the same size for any grid)."""
_ENVELOPE_COLOR, _BEST_COLOR = "#56B4E9", "#0072B2"


def score_label(name: str) -> str:
    """A score's name as a colour bar's label, its unit from the name's suffix: ``"reach margin (cm)"``."""
    for suffix, unit in _UNITS:
        if name.endswith(suffix):
            return f"{name[:-len(suffix)].replace('_', ' ')} ({unit})"
    return f"{name.replace('_', ' ')} (dimensionless)"


def _value_edges(values: np.ndarray) -> np.ndarray:
    """(n + 1,) edges of the cells of ``n`` increasing values: the midpoints between neighbours, the
    outer ones half a neighbouring increment out (:data:`SINGLE_VALUE_HALF_WIDTH_CM` for one value)."""
    if len(values) == 1:
        return values[0] + np.array([-SINGLE_VALUE_HALF_WIDTH_CM, SINGLE_VALUE_HALF_WIDTH_CM])
    middle = (values[:-1] + values[1:]) / 2
    return np.r_[values[0] - (values[1] - values[0]) / 2, middle, values[-1] + (values[-1] - values[-2]) / 2]


def _axis_of(values_m: tuple[float, ...], bins: int) -> tuple[np.ndarray, np.ndarray, str]:
    """A heat-map axis: ((bins + 1,) cell edges, (n,) the values' places on it, the unit's label).

    Values in cm when they increase strictly; otherwise (a list given out of order, or with repeats)
    their positions in the list. Bin ``b`` holds the values ``i`` with ``i * bins // n == b``
    (:meth:`_Aggregate.cells`), its edges those of its first value's cell and of its last value's."""
    values = np.array([m_to_cm(v) for v in values_m])
    unit = "cm"
    if len(values) > 1 and not np.all(np.diff(values) > 0):
        values, unit = np.arange(len(values), dtype=float), "position in the list given"
    first = [-(-b * len(values) // bins) for b in range(bins)] + [len(values)]
    return _value_edges(values)[first], values, unit


def _range_text(label: str, values_m: tuple[float, ...]) -> str:
    values = [m_to_cm(v) for v in values_m]
    if len(values) == 1:
        return f"{label} {values[0]:g} cm (1 value)"
    return f"{label} {min(values):g}-{max(values):g} cm ({len(values)} values)"


def _heat_maps(summary: SweepSummary) -> list[tuple[str, np.ndarray, bool]]:
    """The heat maps: (colour bar label, (y_bins, x_bins) values, NaN where no hypothesis is
    feasible, or run; whether the colour range is the share's [0, 1]), over every stance."""
    aggregate = summary.aggregate
    counts, feasible = _planes(aggregate, aggregate.counts).sum(axis=0), _planes(aggregate, aggregate.feasible_counts).sum(axis=0)
    share = np.where(counts > 0, feasible / np.maximum(counts, 1), np.nan)
    maps = [("feasible share (fraction)", share, True)]
    with np.errstate(invalid="ignore", divide="ignore"):
        for k, name in enumerate(HEAT_MAPS):
            mean = np.where(feasible > 0, _planes(aggregate, aggregate.sums[k]).sum(axis=0) / feasible, np.nan)
            maps.append((score_label(name), mean, False))
    return maps


def _planes(aggregate, values: np.ndarray) -> np.ndarray:
    """(stance_bins, y_bins, x_bins) of an aggregate's per-cell ``values``."""
    return values.reshape(aggregate.stance_bins, aggregate.bins[1], aggregate.bins[0])


def _stance_maps(summary: SweepSummary) -> list[np.ndarray]:
    """Per stance bin, the (y_bins, x_bins) mean of the ranking score (:data:`~gaitexport.studies.sweep.RANK`)
    over its feasible hypotheses, NaN where none is."""
    aggregate = summary.aggregate
    feasible = _planes(aggregate, aggregate.feasible_counts)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(feasible > 0, _planes(aggregate, aggregate.sums[HEAT_MAPS.index(RANK)]) / feasible, np.nan)
    return list(mean)


def _stance_titles(grid: SweepGrid) -> list[str]:
    """The small multiples' titles: each stance's, or a bin's first and last and how many."""
    bins, count = grid.stance_bins, len(grid.stances)
    titles = []
    for b in range(bins):
        members = [k for k in range(count) if k * bins // count == b]
        (kind, first), (_, last) = grid.stances[members[0]].parts(), grid.stances[members[-1]].parts()
        titles.append(f"{kind} {first}" if len(members) == 1 else f"{kind} {first} to\n{last} ({len(members)} values)")
    return titles


def _set_heat_map_axes(axis, edges: tuple[np.ndarray, np.ndarray], places: tuple[np.ndarray, np.ndarray],
                       units: tuple[str, str]) -> None:
    """A heat map's Axes on its cells' edges (cm; ``places``: the grid's values on each axis), hatched
    grey all over (what no cell of a feasible hypothesis covers), its ticks and labels."""
    from matplotlib import patches

    (x_edges, y_edges), (x_values, y_values) = edges, places
    axis.add_patch(patches.Rectangle((x_edges[0], y_edges[0]), x_edges[-1] - x_edges[0], y_edges[-1] - y_edges[0],
                                     zorder=0, **_NO_FEASIBLE))
    axis.set_xlim(x_edges[0], x_edges[-1])
    axis.set_ylim(y_edges[0], y_edges[-1])
    axis.set_xticks(_ticks(x_edges, x_values))
    axis.set_yticks(_ticks(y_edges, y_values))
    axis.set(xlabel=f"step ({units[0]})", ylabel=f"spacing ({units[1]})")


def _draw_heat_map(axis, bar_axis, edges: tuple[np.ndarray, np.ndarray], values: np.ndarray, not_run: np.ndarray,
                   share: bool, label: str) -> None:
    """One heat map's (y_bins, x_bins) ``values`` on its cells' edges (cm), NaN left hatched grey,
    white where no hypothesis was run, a colour bar on ``bar_axis`` labelled with its unit."""
    from matplotlib.colorbar import Colorbar

    low, high = (0.0, 1.0) if share else _colour_range(values)
    bar = Colorbar(bar_axis, _mesh(axis, edges, values, not_run, (low, high)))
    bar.set_label(label)
    bar.set_ticks(_round_ticks(low, high))


def _mesh(axis, edges: tuple[np.ndarray, np.ndarray], values: np.ndarray, not_run: np.ndarray,
          limits: tuple[float, float]):
    """A heat map's cells: white where not run, the values coloured within ``limits`` (NaN left to the
    hatched grey beneath); the mesh of the values."""
    from matplotlib import colormaps

    x_edges, y_edges = edges
    if not_run.any():
        axis.pcolormesh(x_edges, y_edges, np.ma.masked_where(~not_run, np.zeros(values.shape)), zorder=1,
                        cmap=_single_colour("white"), shading="flat")
    return axis.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(values), cmap=colormaps["viridis"].resampled(COLOUR_LEVELS),
                           vmin=limits[0], vmax=limits[1], shading="flat", zorder=2)


def _colour_range(values: np.ndarray) -> tuple[float, float]:
    """A heat map's colour range: its finite values' (widened by 5 % of their size, or by 1, when
    they are all equal; (0, 1) when there are none)."""
    finite = values[np.isfinite(values)]
    if not len(finite):
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    if high > low:
        return low, high
    pad = 0.05 * abs(low) or 1.0
    return low - pad, high + pad


def _ticks(edges: np.ndarray, values: np.ndarray) -> np.ndarray:
    """An axis's ticks: at its values when they are few and evenly spaced (one value: at it and its
    cell's edges), else :func:`_round_ticks` over its edges."""
    if len(values) == 1:
        return np.array([edges[0], values[0], edges[-1]])
    increments = np.diff(values)
    if len(values) <= TICKS_PER_AXIS and np.allclose(increments, increments[0], rtol=1e-6):
        return values
    return _round_ticks(edges[0], edges[-1])


MOST_ROUND_TICKS = TICKS_PER_AXIS + 1
"""The most ticks :func:`_round_ticks` gives (:data:`TICKS_PER_AXIS` intervals between them)."""


def _round_ticks(low: float, high: float) -> np.ndarray:
    """Round numbers in [``low``, ``high``], at most :data:`TICKS_PER_AXIS` intervals between them (at
    least 2 ticks): only those drawn, so that no tick is made to be hidden."""
    from matplotlib.ticker import MaxNLocator

    ticks = MaxNLocator(TICKS_PER_AXIS, min_n_ticks=2).tick_values(low, high)
    slack = 1e-10 * (high - low)
    return ticks[(ticks >= low - slack) & (ticks <= high + slack)]


def _single_colour(colour: str):
    from matplotlib.colors import ListedColormap

    return ListedColormap([colour])


def _set_envelope_axes(axes) -> None:
    """The envelopes' Axes: one per :data:`ENVELOPE_DOFS` angle, over the cycle in %."""
    for axis, dof in zip(axes, ENVELOPE_DOFS):
        axis.set_title(dof)
        axis.set(xlabel="cycle (%)", ylabel="angle (deg)", xlim=(0.0, 100.0), xticks=CYCLE_TICKS_PERCENT)


def _draw_envelopes(axes, envelopes: list[np.ndarray]) -> None:
    """The range over the best hypotheses' walks of each :data:`ENVELOPE_DOFS` angle, and the best
    walk's, from their :func:`gaitexport.studies.sweep.envelope_of` (best first)."""
    cycle = np.linspace(0.0, 100.0, ENVELOPE_SAMPLES)
    for row, axis in enumerate(axes):
        curves = np.array([envelope[row] for envelope in envelopes])
        if len(curves):
            low, high = curves.min(axis=0), curves.max(axis=0)
            axis.fill_between(cycle, low, high, color=_ENVELOPE_COLOR, alpha=0.4, linewidth=0)
            axis.plot(cycle, curves[0], color=_BEST_COLOR, lw=1.5)
            axis.set_ylim(*_with_margins(float(low.min()), float(high.max())))
            axis.set_yticks(_round_ticks(*axis.get_ylim()))
        else:
            axis.text(0.5, 0.5, "no feasible hypothesis", transform=axis.transAxes, ha="center", va="center")
            axis.set_yticks([])


CYCLE_TICKS_PERCENT = (0.0, 25.0, 50.0, 75.0, 100.0)
"""The envelopes' ticks over the cycle, %."""
ENVELOPE_MARGIN = 0.05
"""The envelopes' angle axes extend this share of their range beyond it each way (matplotlib's margins)."""


def _with_margins(low: float, high: float) -> tuple[float, float]:
    """An angle axis's limits: ``low``-``high`` widened by :data:`ENVELOPE_MARGIN` of their range
    each way (by 1 when they are equal)."""
    margin = ENVELOPE_MARGIN * (high - low) or 1.0
    return low - margin, high + margin


def _legend(figure, place: tuple[float, float], summary: SweepSummary, envelopes: int) -> None:
    """The legend, centred at ``place`` (figure fraction)."""
    from matplotlib import lines, patches

    handles = [patches.Patch(label="no feasible hypothesis", **_NO_FEASIBLE),
               patches.Patch(label="not run (yet)", **_NOT_RUN),
               lines.Line2D([], [], label="best hypothesis (least internal work)", **_BEST)]
    if envelopes:
        handles += [patches.Patch(color=_ENVELOPE_COLOR, alpha=0.4, label=f"angles' range, best {envelopes}"),
                    lines.Line2D([], [], color=_BEST_COLOR, lw=1.5, label="angles of the best")]
    figure.legend(handles=handles, loc="center", bbox_to_anchor=place, frameon=False, fontsize=8, title_fontsize=9,
                  title=f"{summary.total:,} hypotheses, {summary.feasible:,} feasible")


COLOUR_BAR_FRACTION, COLOUR_BAR_PAD, COLOUR_BAR_ASPECT = 0.09, 0.04, 20
"""A colour bar's share of its heat map's panel width, the gap between them (same unit), and its
height over its width (matplotlib's ``colorbar(fraction, pad, aspect)``)."""


@dataclass
class Blank:
    """A sweep figure's blank for a grid binned into ``bins`` (x, y) cells: the Figure (on an Agg
    canvas), its 5 heat maps' Axes (limits, ticks, labels set), their 5 colour bars', the 4
    envelopes', and the legend's place (figure fraction); for several stances, the small multiples'
    Axes and their one colour bar's; :func:`sweep_figure` fills it, once."""

    grid: SweepGrid
    bins: tuple[int, int]
    figure: object
    heat_maps: list
    bars: list
    envelopes: list
    legend_place: tuple[float, float]
    stance_maps: list = field(default_factory=list)
    stance_bar: object = None


def blank_figure(grid: SweepGrid, bins: tuple[int, int]) -> Blank:
    """The figure's blank for ``grid`` binned into ``bins`` (x, y) cells: a fixed layout
    (:data:`_LAYOUT`, or :data:`_STANCE_LAYOUT` for several stances, made once and never recomputed as it
    is drawn), every Axes' limits, ticks and labels that the grid decides (the angles' come with the
    walks)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x_edges, x_values, x_unit = _axis_of(grid.steps, bins[0])
    y_edges, y_values, y_unit = _axis_of(grid.spacings, bins[1])
    several = len(grid.stances) > 1
    with matplotlib.rc_context(_RC):
        figure = Figure(figsize=STANCE_FIGURE_SIZE_IN if several else FIGURE_SIZE_IN, dpi=FIGURE_DPI)
        FigureCanvasAgg(figure)
        layout = figure.add_gridspec(3 if several else 2, 5, **(_STANCE_LAYOUT if several else _LAYOUT))
        heat_maps, bars = [], []
        for column in range(5):
            map_axis, bar = _with_bar(figure, layout[0, column])
            heat_maps.append(map_axis)
            bars.append(bar)
            _set_heat_map_axes(heat_maps[-1], (x_edges, y_edges), (x_values, y_values), (x_unit, y_unit))
        stance_maps, stance_bar = [], None
        if several:
            row = layout[1, :].subgridspec(1, STANCE_PANELS + 1, wspace=0.55,
                                           width_ratios=[1.0] * STANCE_PANELS + [COLOUR_BAR_FRACTION * 2])
            for panel, title in zip(range(grid.stance_bins), _stance_titles(grid)):
                stance_maps.append(figure.add_subplot(row[panel]))
                _set_heat_map_axes(stance_maps[-1], (x_edges, y_edges), (x_values, y_values), (x_unit, y_unit))
                stance_maps[-1].set_title(title)
            stance_bar = figure.add_subplot(row[grid.stance_bins], label="<colorbar>", anchor=(0.0, 0.5),
                                            box_aspect=COLOUR_BAR_ASPECT / 2, xticks=[])  # beside the last map
        envelopes = [figure.add_subplot(layout[-1, column]) for column in range(len(ENVELOPE_DOFS))]
        _set_envelope_axes(envelopes)
        _fix_x_labels(figure)
        for axis in bars + envelopes + ([stance_bar] if several else []):  # their ticks made here, then only moved
            axis.yaxis.get_major_ticks(MOST_ROUND_TICKS)
    legend = layout[-1, 4].get_position(figure)
    return Blank(grid, bins, figure, heat_maps, bars, envelopes, ((legend.x0 + legend.x1) / 2, (legend.y0 + legend.y1) / 2),
                 stance_maps, stance_bar)


def _with_bar(figure, cell):
    """A heat map's Axes and its colour bar's, in one cell of the layout."""
    panel = cell.subgridspec(1, 2, wspace=2 * COLOUR_BAR_PAD / (1 - COLOUR_BAR_PAD), width_ratios=[
        1 - COLOUR_BAR_FRACTION - COLOUR_BAR_PAD, COLOUR_BAR_FRACTION])
    return figure.add_subplot(panel[0]), figure.add_subplot(panel[1], label="<colorbar>", anchor=(0.0, 0.5),
                                                            box_aspect=COLOUR_BAR_ASPECT, xticks=[])


_RC = {"font.size": 9, "axes.titlesize": 9, "legend.fontsize": 9, "axes.titley": 1.0, "text.hinting": "none",
       "svg.hashsalt": "gaitexport"}
"""The figure's settings while it is made and drawn (a title's height fixed: no tick label above any
panel; text unhinted: as readable at this size, and cheaper to draw)."""
PNG_COMPRESSION = 3
"""zlib's level for the PNG (of RGB pixels): about 150 kB, a third quicker to write than level 6."""


def _fix_x_labels(figure) -> None:
    """Each Axes' x-axis label set below its tick labels once, where matplotlib would find it at every
    draw (tick labels are one line of one font: their height, the font's line, is known beforehand)."""
    from matplotlib.text import Text
    from matplotlib.transforms import ScaledTranslation

    renderer = figure.canvas.get_renderer()
    for axis in figure.axes:
        below_pt = axis.xaxis.labelpad
        if len(axis.get_xticks()):
            tick = axis.xaxis.get_major_ticks()[0]
            line = Text(text="0", fontproperties=tick.label1.get_fontproperties(), figure=figure)
            below_pt += tick.get_tick_padding() + tick.get_pad() + line.get_window_extent(renderer).height * 72 / figure.dpi
        axis.xaxis.set_label_coords(0.5, 0.0, transform=axis.transAxes + ScaledTranslation(
            0.0, -below_pt / 72, figure.dpi_scale_trans))


def sweep_figure(summary: SweepSummary, grid: SweepGrid, envelopes: list[np.ndarray], name: str, database: str,
                 blank: Blank | None = None):
    """The sweep's figure (a matplotlib Figure on an Agg canvas, no pyplot), of bounded size whatever
    the grid: a heat map per score on the grid's cells in cm (binned into at most :data:`~gaitexport.studies.sweep.PLOT_BINS`
    cells per axis, the mean of the feasible hypotheses in each, over every stance; the share of feasible
    ones in the first; hatched where none is feasible), the best hypothesis starred on each, for several
    stances the ranking score's heat map per stance (:func:`_stance_maps`, each stance's best starred),
    and the envelopes (range over the cycle) of the angles of the best hypotheses' walks (``envelopes``:
    their :func:`gaitexport.studies.sweep.envelope_of`, best first), the best one drawn.
    ``name``: the target's; ``database``: the database as the title names it; ``blank``: the
    figure's blank (:func:`blank_figure`) to fill, if it was made for this grid and binning."""
    import matplotlib

    aggregate = summary.aggregate
    if blank is None or (blank.grid, blank.bins) != (grid, aggregate.bins):
        blank = blank_figure(grid, aggregate.bins)
    edges = _axis_of(grid.steps, aggregate.bins[0])[0], _axis_of(grid.spacings, aggregate.bins[1])[0]
    not_run = _planes(aggregate, aggregate.counts).sum(axis=0) == 0
    figure = blank.figure
    with matplotlib.rc_context(_RC):
        for axis, bar, (label, values, share) in zip(blank.heat_maps, blank.bars, _heat_maps(summary)):
            _draw_heat_map(axis, bar, edges, values, not_run, share, label)
            if summary.best:
                _star(axis, grid, summary.best[0], aggregate.bins)
        if blank.stance_maps:
            _draw_stance_maps(blank, summary, grid, edges)
        _draw_envelopes(blank.envelopes, envelopes)
        _legend(figure, blank.legend_place, summary, len(envelopes))
        bins = f"{aggregate.bins[0]} x {aggregate.bins[1]} cells" + (
            ", binned" if aggregate.bins != aggregate.shape else "")
        stances = f" x {_stance_text(grid)}" if len(grid.stances) > 1 else ""
        figure.suptitle(f"Sweep of {name}: {_range_text('step', grid.steps)} x {_range_text('spacing', grid.spacings)}"
                        f"{stances} = {len(grid):,} hypotheses\nheat maps: {bins}, each the mean of its feasible "
                        f"hypotheses{' over every stance' if stances else ''}; database {database}", fontsize=11)
    return figure


def _star(axis, grid: SweepGrid, index: int, bins: tuple[int, int]) -> None:
    """The star of hypothesis ``index`` on a heat map, at its step and spacing."""
    _, step, spacing = grid.split(index)
    x_values, y_values = _axis_of(grid.steps, bins[0])[1], _axis_of(grid.spacings, bins[1])[1]
    axis.plot([x_values[step]], [y_values[spacing]], zorder=3, clip_on=False, **_BEST)


def _draw_stance_maps(blank: Blank, summary: SweepSummary, grid: SweepGrid, edges) -> None:
    """The small multiples: the ranking score's heat map per stance bin, on one colour range and bar,
    each bin's best starred."""
    from matplotlib.colorbar import Colorbar

    aggregate = summary.aggregate
    maps = _stance_maps(summary)
    low, high = _colour_range(np.array(maps))
    not_run = _planes(aggregate, aggregate.counts) == 0
    mesh = None
    for b, (axis, values) in enumerate(zip(blank.stance_maps, maps)):
        mesh = _mesh(axis, edges, values, not_run[b], (low, high))
        if b in aggregate.best_by_stance:
            _star(axis, grid, aggregate.best_by_stance[b][1], aggregate.bins)
    bar = Colorbar(blank.stance_bar, mesh)
    bar.set_label(f"{score_label(RANK)}, by stance")
    bar.set_ticks(_round_ticks(low, high))


def _stance_text(grid: SweepGrid) -> str:
    """The stance axis as the title names it."""
    heights = [stance.height for stance in grid.stances if stance.height is not None]
    if len(heights) == len(grid.stances):
        return _range_text("stance height", tuple(heights))
    return f"{len(grid.stances)} stances ({grid.stances[0].label()} to {grid.stances[-1].label()})"


def write_sweep_png(summary: SweepSummary, grid: SweepGrid, envelopes: list[np.ndarray], name: str, path: str | Path,
                    database: str, blank: Blank | None = None) -> Path:
    """The sweep's figure (:func:`sweep_figure`, filling ``blank`` if it fits) as PNG of RGB pixels,
    :data:`FIGURE_SIZE_IN` at :data:`FIGURE_DPI` whatever the grid; the file written (atomically)."""
    import matplotlib
    from PIL import Image

    from ..io.writing import atomic_write_bytes

    with matplotlib.rc_context(_RC):
        figure = sweep_figure(summary, grid, envelopes, name, database, blank)
        figure.canvas.draw()
    buffer = io.BytesIO()
    Image.fromarray(np.asarray(figure.canvas.buffer_rgba())[:, :, :3]).save(
        buffer, format="png", compress_level=PNG_COMPRESSION, dpi=(FIGURE_DPI, FIGURE_DPI))
    return atomic_write_bytes(path, buffer.getvalue())

