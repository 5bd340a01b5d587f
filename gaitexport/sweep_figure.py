"""The figure of a sweep (:mod:`gaitexport.sweep`), of one size whatever the grid: a heat map per
score over the grid's cells in cm (binned into at most :data:`~gaitexport.sweep.PLOT_BINS` cells per
axis), the best hypothesis starred on each, and the envelopes of the best hypotheses' angles.

matplotlib (Agg) is imported when a figure is drawn, or ahead of it by :func:`preload` on a thread
of its own while the sweep's workers run (started once they are forked: a process forked while a
thread imports would inherit its import locks held), so that the import is not part of the sweep's
serial end.
"""

from __future__ import annotations

import io
import threading
from pathlib import Path

import numpy as np

from .motion import Motion
from .skeleton import DOF_NAMES
from .sweep import ENVELOPE_DOFS, ENVELOPE_SAMPLES, HEAT_MAPS, SweepGrid, SweepSummary
from .units import m_to_cm

__all__ = ["preload", "score_label", "sweep_figure", "write_sweep_png"]


def preload() -> threading.Thread:
    """Import matplotlib (Agg) on a daemon thread, started; :func:`sweep_figure` then finds it loaded."""
    thread = threading.Thread(target=_import_matplotlib, name="gaitexport-preload-matplotlib", daemon=True)
    thread.start()
    return thread


def _import_matplotlib() -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401
    except Exception:  # noqa: BLE001 - the figure imports it again, and says what is wrong in one line
        return


SINGLE_VALUE_HALF_WIDTH_CM = 0.5
"""Half the width, cm, of the heat maps' cells along an axis of one value (no increment to go by)."""
FIGURE_SIZE_IN = (16.0, 7.5)
FIGURE_DPI = 100
"""The figure's size and resolution: 1600 x 750 pixels whatever the grid."""
TICKS_PER_AXIS = 5
"""The most ticks a heat map's axis or colour bar gets (at least 2): labels never overprint."""
_UNITS = (("_j_per_kg_m", "J/(kg m)"), ("_m_s", "m/s"), ("_mm", "mm"), ("_cm", "cm"), ("_deg", "deg"), ("_s", "s"))
"""A score's unit from its name's suffix (the table's convention); no suffix: dimensionless."""
_NO_FEASIBLE = {"facecolor": "0.85", "edgecolor": "0.45", "hatch": "///", "linewidth": 0.0}
_NOT_RUN = {"facecolor": "white", "edgecolor": "0.45", "linewidth": 0.5}
_BEST = {"marker": "*", "markersize": 13, "markerfacecolor": "white", "markeredgecolor": "black",
         "markeredgewidth": 1.0, "linestyle": "none"}
_LAYOUT = {"left": 0.04, "right": 0.955, "bottom": 0.075, "top": 0.88, "wspace": 0.85, "hspace": 0.38}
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
    feasible, or run; whether the colour range is the share's [0, 1])."""
    aggregate = summary.aggregate
    shape = aggregate.bins[1], aggregate.bins[0]
    share = np.where(aggregate.counts > 0, aggregate.feasible_counts / np.maximum(aggregate.counts, 1), np.nan)
    maps = [("feasible share (fraction)", share.reshape(shape), True)]
    with np.errstate(invalid="ignore", divide="ignore"):
        for k, name in enumerate(HEAT_MAPS):
            mean = np.where(aggregate.feasible_counts > 0, aggregate.sums[k] / aggregate.feasible_counts, np.nan)
            maps.append((score_label(name), mean.reshape(shape), False))
    return maps


def _draw_heat_map(figure, axis, edges: tuple[np.ndarray, np.ndarray], places: tuple[np.ndarray, np.ndarray],
                   values: np.ndarray, not_run: np.ndarray, share: bool, label: str) -> None:
    """One heat map on its cells' edges (cm; ``places``: the grid's values on each axis): hatched
    grey under the cells with no feasible hypothesis, white where none was run, a colour bar
    labelled with its unit."""
    from matplotlib import colormaps, patches
    from matplotlib.ticker import MaxNLocator

    (x_edges, y_edges), (x_values, y_values) = edges, places
    axis.add_patch(patches.Rectangle((x_edges[0], y_edges[0]), x_edges[-1] - x_edges[0], y_edges[-1] - y_edges[0],
                                     zorder=0, **_NO_FEASIBLE))
    if not_run.any():
        axis.pcolormesh(x_edges, y_edges, np.ma.masked_where(~not_run, np.zeros(values.shape)), zorder=1,
                        cmap=_single_colour("white"), shading="flat")
    low, high = (0.0, 1.0) if share else _colour_range(values)
    mesh = axis.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(values), cmap=colormaps["viridis"].resampled(COLOUR_LEVELS), vmin=low, vmax=high,
                           shading="flat", zorder=2)
    bar = figure.colorbar(mesh, ax=axis, fraction=0.09, pad=0.04)
    bar.set_label(label)
    bar.locator = MaxNLocator(TICKS_PER_AXIS)
    bar.update_ticks()
    axis.set_xlim(x_edges[0], x_edges[-1])
    axis.set_ylim(y_edges[0], y_edges[-1])
    axis.xaxis.set_major_locator(_locator(x_edges, x_values))
    axis.yaxis.set_major_locator(_locator(y_edges, y_values))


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


def _locator(edges: np.ndarray, values: np.ndarray):
    """An axis's ticks: at its values when they are few and evenly spaced (one value: at it and its
    cell's edges), else at most :data:`TICKS_PER_AXIS` round numbers (at least 2)."""
    from matplotlib.ticker import FixedLocator, MaxNLocator

    if len(values) == 1:
        return FixedLocator([edges[0], values[0], edges[-1]])
    increments = np.diff(values)
    if len(values) <= TICKS_PER_AXIS and np.allclose(increments, increments[0], rtol=1e-6):
        return FixedLocator(values)
    return MaxNLocator(TICKS_PER_AXIS, min_n_ticks=2)


def _single_colour(colour: str):
    from matplotlib.colors import ListedColormap

    return ListedColormap([colour])


def _draw_envelopes(axes, walks: list[Motion]) -> None:
    """The range over the best hypotheses' walks of each :data:`ENVELOPE_DOFS` angle, and the best walk's."""
    from matplotlib.ticker import MaxNLocator, NullLocator

    cycle = np.linspace(0.0, 100.0, ENVELOPE_SAMPLES)
    for axis, dof in zip(axes, ENVELOPE_DOFS):
        curves = np.array([_resampled(np.degrees(w.angles[:, DOF_NAMES.index(dof)])) for w in walks])
        if len(curves):
            axis.fill_between(cycle, curves.min(axis=0), curves.max(axis=0), color=_ENVELOPE_COLOR, alpha=0.4,
                              linewidth=0)
            axis.plot(cycle, curves[0], color=_BEST_COLOR, lw=1.5)
        else:
            axis.text(0.5, 0.5, "no feasible hypothesis", transform=axis.transAxes, ha="center", va="center")
        axis.set_title(dof)
        axis.set(xlabel="cycle (%)", ylabel="angle (deg)", xlim=(0.0, 100.0))
        axis.yaxis.set_major_locator(MaxNLocator(TICKS_PER_AXIS, min_n_ticks=2) if len(curves) else NullLocator())


def _legend(axis, summary: SweepSummary, envelopes: int) -> None:
    from matplotlib import lines, patches

    handles = [patches.Patch(label="no feasible hypothesis", **_NO_FEASIBLE),
               patches.Patch(label="not run (yet)", **_NOT_RUN),
               lines.Line2D([], [], label="best hypothesis (least internal work)", **_BEST)]
    if envelopes:
        handles += [patches.Patch(color=_ENVELOPE_COLOR, alpha=0.4, label=f"angles' range, best {envelopes}"),
                    lines.Line2D([], [], color=_BEST_COLOR, lw=1.5, label="angles of the best")]
    axis.axis("off")
    legend = axis.legend(handles=handles, loc="center", frameon=False, fontsize=8, title_fontsize=9,
                         title=f"{summary.total:,} hypotheses, {summary.feasible:,} feasible")
    legend.set_in_layout(False)  # its column keeps the width of the others


def sweep_figure(summary: SweepSummary, grid: SweepGrid, walks: list[Motion], name: str, database: str):
    """The sweep's figure (matplotlib, Agg), of bounded size whatever the grid: a heat map per score
    on the grid's cells in cm (binned into at most :data:`PLOT_BINS` cells per axis, the mean of the
    feasible hypotheses in each; the share of feasible ones in the first; hatched where none is
    feasible), the best hypothesis starred on each, and the envelopes (range over the cycle) of the
    angles of the best hypotheses' ``walks``, the best one drawn. ``name``: the target's; ``database``:
    the database as the title names it. The caller closes it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    aggregate = summary.aggregate
    x_edges, x_values, x_unit = _axis_of(grid.steps, aggregate.bins[0])
    y_edges, y_values, y_unit = _axis_of(grid.spacings, aggregate.bins[1])
    not_run = (aggregate.counts == 0).reshape(aggregate.bins[1], aggregate.bins[0])
    with plt.rc_context({"font.size": 9, "axes.titlesize": 9, "legend.fontsize": 9, "svg.hashsalt": "gaitexport"}):
        figure, axes = plt.subplots(2, 5, figsize=FIGURE_SIZE_IN, gridspec_kw=_LAYOUT)
        for axis, (label, values, share) in zip(axes[0], _heat_maps(summary)):
            _draw_heat_map(figure, axis, (x_edges, y_edges), (x_values, y_values), values, not_run, share, label)
            axis.set(xlabel=f"step ({x_unit})", ylabel=f"spacing ({y_unit})")
            if summary.best:
                step, spacing = divmod(summary.best[0], len(grid.spacings))
                axis.plot([x_values[step]], [y_values[spacing]], zorder=3, clip_on=False, **_BEST)
        _draw_envelopes(axes[1][:len(ENVELOPE_DOFS)], walks)
        _legend(axes[1][-1], summary, len(walks))
        bins = f"{aggregate.bins[0]} x {aggregate.bins[1]} cells" + (
            ", binned" if aggregate.bins != aggregate.shape else "")
        figure.suptitle(f"Sweep of {name}: {_range_text('step', grid.steps)} x {_range_text('spacing', grid.spacings)}"
                        f" = {len(grid):,} hypotheses\nheat maps: {bins}, each the mean of its feasible hypotheses; "
                        f"database {database}", fontsize=11)
    return figure


def write_sweep_png(summary: SweepSummary, grid: SweepGrid, walks: list[Motion], name: str, path: str | Path,
                    database: str) -> Path:
    """The sweep's figure (:func:`sweep_figure`) as PNG, :data:`FIGURE_SIZE_IN` at :data:`FIGURE_DPI`
    whatever the grid; the file written (atomically)."""
    import matplotlib.pyplot as plt

    from .writing import atomic_write_bytes

    figure = sweep_figure(summary, grid, walks, name, database)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI, metadata={"Software": None})
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


def _resampled(curve: np.ndarray) -> np.ndarray:
    """A curve over one cycle's frames at :data:`ENVELOPE_SAMPLES` evenly spaced phases."""
    return np.interp(np.linspace(0.0, 1.0, ENVELOPE_SAMPLES), np.linspace(0.0, 1.0, len(curve)), curve)
