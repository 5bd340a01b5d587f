"""A grid of locomotor hypotheses for one skeleton, scored and streamed to a table.

Each hypothesis (step x spacing x stance: a stance height hypothesis, or a rest stance of the target's
skeleton) is made like the main command (:func:`gaitexport.pipeline.generate`),
without writing assets, on an executor (:mod:`gaitexport.executors`: local processes or Dask), in
chunks of consecutive hypotheses whose inverse kinematics are solved together
(:func:`gaitexport.pipeline.generate_many`). Its row (:data:`COLUMNS`, units in the names) says whether it
is feasible and why not, and scores it so that a grid can be ranked: the reach margin, the
joint-limit margins, the speed and Froude number, and a mechanical cost proxy (the positive work
of the chain's internal kinetic energy per metre walked, from the IK's angles and its Winter
segment inertias). Rows reach the table in grid order as their chunks finish; an interrupted
sweep leaves a table of what finished, which ``resume`` continues. Memory holds a window of chunks
and the plot's binned grids, whatever the grid's size.
"""

from __future__ import annotations

import csv
import heapq
import io
import math
import os
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..database.document import load_database
from ..database.walks import Database
from ..errors import GaitExportError, HypothesisError, InputError
from ..executors import ProcessExecutor, current_state, worker_state
from ..method.feet import toe_clearance
from ..method.hypotheses import Hypotheses, froude_number
from ..method.motion import Motion
from ..method.retarget import stance_height_of
from ..model.chain import DOF_NAMES
from ..pipeline import RunSettings, generate_many
from ..targets.target import Target
from ..units import MM, ROUNDOFF, m_to_cm, rad_to_deg

__all__ = ["COLUMNS", "RANK", "Stance", "SweepGrid", "SweepSummary", "run_sweep", "scores_of", "parse_range",
           "MAX_RANGE_VALUES", "CHUNK", "STANCE_PANELS", "envelope_of", "best_envelopes"]

MAX_RANGE_VALUES = 1_000_000
"""The most values one range of a sweep may hold."""
CHUNK = 128
"""Hypotheses per chunk of work, which a worker plans and solves together. The larger the chunk, the
less each hypothesis costs (on the Lucy grid, in one process: 2.6-2.7 ms of CPU per hypothesis in
chunks of 128, 2.9-3.0 in chunks of 64, 2.4-2.5 in chunks of 256: the inverse kinematics solved side
by side, the contact plans made together), and the more memory the chunk's walks take while they are
planned (24 MB at 128, 13 MB at 64, traced; a million-point sweep on two workers 228-230 MB against
210-214 at 64). 256 would leave a small grid fewer chunks to share among the cores."""
PLOT_BINS = 60
"""The heat maps' largest number of cells per axis: a larger grid is binned (the mean of each cell)."""
ENVELOPE_OF = 10
"""The envelopes show the angles of this many best hypotheses."""
ENVELOPE_SAMPLES = 101

SCORES = ("ik_max_error_mm", "reach_margin_cm", "limit_margin_deg", "speed_m_s", "froude", "duration_s",
          "internal_work_j_per_kg_m", "toe_clearance_cm")
"""The numeric scores of a row, in table order. ``toe_clearance_cm``: the toe tips' lowest height in
mid-swing (:func:`gaitexport.method.feet.toe_clearance`), the walk's feet placed as the main command places them."""
STANCE_COLUMNS = ("stance_height_cm", "stance_hip_deg", "stance_knee_deg")
"""A row's stance: the stance height of its hypothesis (the target's rest stance's when none is given)
and the target's rest stance (hip, knee) its inverse kinematics holds near."""
COLUMNS = ("step_cm", "spacing_cm", *STANCE_COLUMNS, "feasible", "reason", "chosen_x", "chosen_y", "chosen_z", *SCORES,
           "limit_margin_dof", *(f"limit_margin_{name}_deg" for name in DOF_NAMES),
           *(f"range_{name}_deg" for name in DOF_NAMES))
"""The table's columns. Margins are the smallest over the cycle (reach: the ankle from the edge of
the leg's reach; limits: each DOF from the nearer of its limits, ``limit_margin_deg`` the smallest
of them, on ``limit_margin_dof``); ``internal_work_j_per_kg_m`` is the sum of the rises of the
chain's kinetic energy ``q'^T M(q) q' / 2`` (M: the IK's joint-space inertia, Winter's segments, per
unit body mass) over the cycle, divided by the distance walked: a cost proxy, joules per kg per m."""
RANK = "internal_work_j_per_kg_m"
"""Best hypotheses: the feasible ones of least internal work per metre (ties: grid order)."""
STANCE_PANELS = 6
"""The most stance values the figure draws a heat map of each (more are binned, consecutively)."""
_KEY_COLUMNS = 2 + len(STANCE_COLUMNS)
"""The columns that name a row's hypothesis (step, spacing, stance): a resumed table's rows by them."""
_SCORE_INDEX = {name: k for k, name in enumerate(SCORES)}
HEAT_MAPS = ("reach_margin_cm", "limit_margin_deg", "froude", "internal_work_j_per_kg_m")
ENVELOPE_DOFS = ("hip_flexion_r", "knee_angle_r", "hip_adduction_r", "pelvis_list")


def parse_range(text: str, field: str) -> list[float]:
    """``"30:45:5"`` (start:stop:increment, inclusive), ``"30,35"`` or ``"35"`` -> values (finite).

    Raises
    ------
    HypothesisError
        Text that is none of these forms, values that are not finite, an increment that is not
        positive, or more than :data:`MAX_RANGE_VALUES` values; the field names what the range is of.
    """
    try:
        if ":" in text:
            start, stop, increment = (float(v) for v in text.split(":"))
            if not all(map(math.isfinite, (start, stop, increment))) or increment <= 0 or stop < start:
                raise ValueError
            count = math.floor((stop - start) / increment + ROUNDOFF) + 1
            if count > MAX_RANGE_VALUES:
                raise HypothesisError("-", field, f"{text} holds {count:.3g} values, more than {MAX_RANGE_VALUES}",
                                      "give a larger increment or a shorter range")
            return [round(start + k * increment, 9) for k in range(count)]
        values = [float(v) for v in text.split(",")]
        if len(values) > MAX_RANGE_VALUES or not all(map(math.isfinite, values)):
            raise ValueError
        return values
    except ValueError:
        raise HypothesisError("-", field, f"{text} is not START:STOP:INCREMENT (finite, increment > 0), a list or a "
                              "number", "write e.g. 30:45:5") from None


@dataclass(frozen=True)
class Stance:
    """One stance of a sweep: a stance height hypothesis (``height``, metres), or a rest stance of the
    target's skeleton (``rest``: hip and knee, radians, paper signs), or neither (the target's own)."""

    height: float | None = None
    rest: tuple[float, float] | None = None

    def target(self, target: Target) -> Target:
        """The target this stance's hypotheses are made for (raises SkeletonError for a rest stance
        outside the skeleton's joint limits)."""
        if self.rest is None:
            return target
        return replace(target, skeleton=target.skeleton.with_rest(*self.rest))

    def columns(self, target: Target) -> list[str]:
        """The row's :data:`STANCE_COLUMNS`, as the table writes them, for hypotheses on ``target``."""
        skeleton = self.target(target).skeleton
        height = stance_height_of(skeleton) if self.height is None else self.height
        return [_number(m_to_cm(height)), _number(rad_to_deg(skeleton.rest_hip)), _number(rad_to_deg(skeleton.rest_knee))]

    def label(self) -> str:
        """In words, for the figure: ``stance height 44 cm``, ``stance 20/-40 deg``, ``rest stance``."""
        return " ".join(self.parts())

    def parts(self) -> tuple[str, str]:
        """The :meth:`label`'s kind and value: ``("stance height", "44 cm")``, ``("stance", "20/-40 deg")``,
        ``("rest stance", "")``."""
        if self.height is not None:
            return "stance height", f"{m_to_cm(self.height):g} cm"
        if self.rest is not None:
            return "stance", f"{rad_to_deg(self.rest[0]):g}/{rad_to_deg(self.rest[1]):g} deg"
        return "rest stance", ""


@dataclass(frozen=True)
class SweepGrid:
    """The hypotheses of a sweep, metres: every stance with every step with every spacing, hypothesis
    ``i`` being ``(stances[i // (len(steps) len(spacings))], steps[i // len(spacings) % len(steps)],
    spacings[i % len(spacings)])`` (one stance: the step x spacing grid as it was)."""

    steps: tuple[float, ...]
    spacings: tuple[float, ...]
    stances: tuple[Stance, ...] = (Stance(),)

    def __len__(self) -> int:
        return len(self.stances) * len(self.steps) * len(self.spacings)

    def split(self, index: int) -> tuple[int, int, int]:
        """Hypothesis ``index``'s positions in :attr:`stances`, :attr:`steps` and :attr:`spacings`."""
        stance, rest = divmod(index, len(self.steps) * len(self.spacings))
        return (stance, *divmod(rest, len(self.spacings)))

    def hypotheses(self, index: int) -> Hypotheses:
        """Hypothesis ``index`` of the grid (its stance height, when its stance is one)."""
        stance, step, spacing = self.split(index)
        return Hypotheses(step=self.steps[step], spacing=self.spacings[spacing], stance_height=self.stances[stance].height)

    def stance_of(self, index: int) -> Stance:
        """Hypothesis ``index``'s stance."""
        return self.stances[index // (len(self.steps) * len(self.spacings))]

    @property
    def plot_bins(self) -> tuple[int, int]:
        """The heat maps' cells (steps, spacings): each axis's values, at most :data:`PLOT_BINS`."""
        return min(len(self.steps), PLOT_BINS), min(len(self.spacings), PLOT_BINS)

    @property
    def stance_bins(self) -> int:
        """The figure's heat maps by stance: one per stance value, at most :data:`STANCE_PANELS`."""
        return min(len(self.stances), STANCE_PANELS)

    def keys(self, target: Target) -> dict[tuple[str, ...], int]:
        """A row's :data:`_KEY_COLUMNS` as the table writes them (step, spacing, stance) -> grid index (for
        a table being resumed), for hypotheses on ``target``."""
        steps, spacings = [_number(m_to_cm(s)) for s in self.steps], [_number(m_to_cm(w)) for w in self.spacings]
        keys = {}
        for k, stance in enumerate(self.stances):
            columns = tuple(stance.columns(target))
            first = k * len(steps) * len(spacings)
            keys.update(((s, w, *columns), first + i * len(spacings) + j)
                        for i, s in enumerate(steps) for j, w in enumerate(spacings))
        return keys


@dataclass(frozen=True)
class _Context:
    """What every worker receives once: the database (loaded, or a path to load), the target,
    the settings and the grid; ``token`` tells one sweep's context from another's."""

    database: Database | str | None
    target: Target
    settings: RunSettings
    grid: SweepGrid
    token: str = field(default_factory=lambda: uuid.uuid4().hex)


def _prepare(context: _Context) -> tuple[Database, _Context, list[Target], list[list[str]]]:
    database = context.database if isinstance(context.database, Database) else load_database(context.database, compact=True)
    stances = context.grid.stances
    return database, context, [stance.target(context.target) for stance in stances], \
        [stance.columns(context.target) for stance in stances]


def _initialize(context: _Context) -> None:
    worker_state(context, _prepare)


def _number(value: float) -> str:
    return f"{value:.6g}"


def scores_of(walk: Motion) -> dict[str, Any]:
    """A feasible walk's scores (:data:`COLUMNS` but the hypothesis, its feasibility and reason)."""
    angles, time, result = walk.angles, walk.time, walk.retargeted
    lower, upper = walk.target.skeleton.limits[:, 0], walk.target.skeleton.limits[:, 1]
    limit_margins = np.degrees(np.minimum(angles - lower, upper - angles).min(axis=0))
    rates = np.gradient(angles, time, axis=0)
    energy = 0.5 * np.einsum("fi,fij,fj->f", rates, walk.ik.inertia, rates)
    distance = result.speed * (time[-1] - time[0])
    weakest = int(np.argmin(limit_margins))
    clearance = toe_clearance(walk.placement, walk.toe_angles, walk.feet)
    row = {"chosen_" + axis: result.chosen.nearest(axis) for axis in result.chosen}
    row.update(ik_max_error_mm=walk.ik.max_error / MM, reach_margin_cm=m_to_cm(result.reach_margin),
               limit_margin_deg=float(limit_margins[weakest]), speed_m_s=result.speed,
               froude=froude_number(result.speed, walk.target.skeleton.leg_length), duration_s=result.duration,
               internal_work_j_per_kg_m=float(np.clip(np.diff(energy), 0.0, None).sum() / distance),
               toe_clearance_cm=math.nan if clearance is None else m_to_cm(clearance), limit_margin_dof=DOF_NAMES[weakest])
    row.update({f"limit_margin_{name}_deg": float(v) for name, v in zip(DOF_NAMES, limit_margins)})
    row.update({f"range_{name}_deg": float(v) for name, v in zip(DOF_NAMES, np.degrees(np.ptp(angles, axis=0)))})
    return row


def _row(hypotheses: Hypotheses, stance: list[str], made: Motion | GaitExportError) -> tuple[list[str], bool, list[float]]:
    """One hypothesis, from its stance's :data:`STANCE_COLUMNS` (text) and its walk or the error that
    refused it: its table row (text), whether it is feasible, and its :data:`SCORES`."""
    try:
        if isinstance(made, GaitExportError):
            raise made
        scores = scores_of(made)
        feasible, reason = True, ""
    except GaitExportError as error:
        scores, feasible, reason = {}, False, f"{error.problem}; {error.remedy}"
    values = {"step_cm": m_to_cm(hypotheses.step), "spacing_cm": m_to_cm(hypotheses.spacing), "feasible": feasible,
              "reason": reason, **scores}
    text = [_number(v) if isinstance(v, float) else str(v) for v in (values.get(c, math.nan) for c in COLUMNS)]
    text[2:_KEY_COLUMNS] = stance
    for name in ("chosen_x", "chosen_y", "chosen_z", "limit_margin_dof"):
        text[COLUMNS.index(name)] = str(values.get(name, ""))
    return text, feasible, [float(values.get(name, math.nan)) for name in SCORES]


def envelope_of(walk: Motion) -> np.ndarray:
    """(len(ENVELOPE_DOFS), ENVELOPE_SAMPLES) a walk's :data:`ENVELOPE_DOFS` angles, degrees, over its
    frames resampled at :data:`ENVELOPE_SAMPLES` evenly spaced fractions of the cycle (what the
    figure's envelopes are drawn from)."""
    fractions, frames = np.linspace(0.0, 1.0, ENVELOPE_SAMPLES), np.linspace(0.0, 1.0, len(walk.angles))
    return np.array([np.interp(fractions, frames, np.degrees(walk.angles[:, DOF_NAMES.index(dof)]))
                     for dof in ENVELOPE_DOFS])


@dataclass
class _Chunk:
    """The rows of consecutive hypotheses: their grid indices, table text, feasibility and scores,
    and the :func:`envelope_of` of its :data:`ENVELOPE_OF` best by grid index (those of the whole
    grid are among the chunks' best)."""

    indices: np.ndarray
    text: str
    feasible: np.ndarray
    scores: np.ndarray
    envelopes: dict[int, np.ndarray]


def _run_chunk(start: int, stop: int) -> _Chunk:
    """Hypotheses ``start`` to ``stop`` (excluded) of the worker's grid."""
    database, context, targets, stances = current_state()
    grid = context.grid
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    feasible, scores, ranked = [], [], []
    for stance, indices in _by_stance(grid, start, stop):
        hypotheses = [grid.hypotheses(index) for index in indices]
        for index, hypothesis, made in zip(indices, hypotheses, generate_many(database, targets[stance], hypotheses,
                                                                              context.settings)):
            text, ok, values = _row(hypothesis, stances[stance], made)
            writer.writerow(text)
            feasible.append(ok)
            scores.append(values)
            if ok:
                ranked.append((values[_SCORE_INDEX[RANK]], index, made))
    best = heapq.nsmallest(ENVELOPE_OF, ranked, key=lambda entry: entry[:2])
    return _Chunk(np.arange(start, stop), buffer.getvalue(), np.array(feasible), np.array(scores).reshape(-1, len(SCORES)),
                  {index: envelope_of(walk) for _, index, walk in best})


def _by_stance(grid: SweepGrid, start: int, stop: int) -> Iterator[tuple[int, range]]:
    """(stance position, grid indices) of the runs of one stance among indices ``start`` to ``stop``: the
    hypotheses whose inverse kinematics are solved together (on one target)."""
    block = len(grid.steps) * len(grid.spacings)
    while start < stop:
        end = min(stop, (start // block + 1) * block)
        yield start // block, range(start, end)
        start = end


class _Aggregate:
    """What the plot and ``--top`` need, of bounded size: per score, the sum and count of the
    feasible hypotheses in each heat-map cell (by stance bin: :attr:`SweepGrid.stance_bins`, then spacing
    and step), the count of all hypotheses per cell, the grid indices of the best hypotheses
    (:data:`RANK`), and the best of each stance bin."""

    def __init__(self, grid: SweepGrid, best: int) -> None:
        self.shape = (len(grid.steps), len(grid.spacings))
        self.stances = len(grid.stances)
        self.bins = grid.plot_bins
        self.stance_bins = grid.stance_bins
        cells = self.stance_bins * self.bins[1] * self.bins[0]
        self.sums = np.zeros((len(HEAT_MAPS), cells))
        self.counts = np.zeros(cells)
        self.feasible_counts = np.zeros(cells)
        self.total = self.feasible = 0
        self.keep = best
        self.best: list[tuple[float, int]] = []
        self.best_by_stance: dict[int, tuple[float, int]] = {}
        self.envelopes: dict[int, np.ndarray] = {}

    def cells(self, indices: np.ndarray) -> np.ndarray:
        stance, rest = np.divmod(indices, self.shape[0] * self.shape[1])
        step, spacing = np.divmod(rest, self.shape[1])
        plane = (spacing * self.bins[1] // self.shape[1]) * self.bins[0] + step * self.bins[0] // self.shape[0]
        return self.stance_bin(stance) * (self.bins[1] * self.bins[0]) + plane

    def stance_bin(self, stance: np.ndarray) -> np.ndarray:
        """The stance bins of (n,) stance positions (consecutive values together)."""
        return stance * self.stance_bins // self.stances

    def add(self, indices: np.ndarray, feasible: np.ndarray, scores: np.ndarray,
            envelopes: dict[int, np.ndarray] | None = None) -> None:
        cells = self.cells(indices)
        np.add.at(self.counts, cells, 1.0)
        np.add.at(self.feasible_counts, cells[feasible], 1.0)
        for k, name in enumerate(HEAT_MAPS):
            np.add.at(self.sums[k], cells[feasible], scores[feasible, _SCORE_INDEX[name]])
        self.total += len(indices)
        self.feasible += int(feasible.sum())
        ranks = scores[feasible, _SCORE_INDEX[RANK]]
        candidates = list(zip(ranks.tolist(), indices[feasible].tolist()))
        self.best = heapq.nsmallest(self.keep, self.best + candidates)
        for candidate, stance in zip(candidates, self.stance_bin(indices[feasible] // (self.shape[0] * self.shape[1]))):
            if candidate < self.best_by_stance.get(int(stance), (math.inf, -1)):
                self.best_by_stance[int(stance)] = candidate
        drawn = {index for _, index in self.best[:ENVELOPE_OF]}
        self.envelopes = {i: e for i, e in {**self.envelopes, **(envelopes or {})}.items() if i in drawn}


@dataclass
class SweepSummary:
    """What a sweep did: hypotheses in the table (``total``, of them ``feasible``), those this run
    made (``made``), whether it finished, and the grid indices of the best (:data:`RANK`, best first)."""

    total: int
    feasible: int
    made: int
    finished: bool
    best: list[int]
    aggregate: _Aggregate = field(repr=False)


def _resumed(path: Path, grid: SweepGrid, aggregate: _Aggregate, target: Target) -> tuple[np.ndarray, int, int]:
    """The rows of a table being resumed (of hypotheses on ``target``): (done mask over the grid, the
    largest index in it, the byte length of its whole rows); its scores go to the aggregate.

    Raises
    ------
    InputError
        Another header, a row not of this grid or out of grid order."""
    done = np.zeros(len(grid), dtype=bool)
    keys, last, length = grid.keys(target), -1, 0
    with open(path, newline="", encoding="utf-8") as table:
        header = table.readline()
        if header.rstrip("\n").split(",") != list(COLUMNS):
            raise InputError(path, "header", "is not a sweep table of this version",
                             "give another output, or remove the file to start again")
        length = len(header.encode())
        for number, line in enumerate(table, start=2):
            if not line.endswith("\n"):  # a row cut short by a kill: it is made again
                break
            row = next(csv.reader([line]))
            index = keys.get(tuple(row[:_KEY_COLUMNS]), -1) if len(row) == len(COLUMNS) else -1
            if index <= last:
                raise InputError(path, f"line {number}", "is not a row of this grid, in grid order",
                                 "resume with the grid that made the table, or give another output")
            done[index], last = True, index
            length += len(line.encode())
            feasible = row[COLUMNS.index("feasible")] == "True"
            scores = np.array([[float(row[COLUMNS.index(name)] or "nan") for name in SCORES]])
            aggregate.add(np.array([index]), np.array([feasible]), scores)
    return done, last, length


def _chunks(done: np.ndarray) -> Iterator[tuple[int, int]]:
    """(start, stop) runs of at most :data:`CHUNK` hypotheses not yet in the table, in grid order."""
    for block in range(0, len(done), CHUNK):
        todo = np.flatnonzero(~done[block:block + CHUNK]) + block
        if len(todo) == 0:
            continue
        breaks = np.flatnonzero(np.diff(todo) > 1)
        for start, stop in zip(np.r_[0, breaks + 1], np.r_[breaks + 1, len(todo)]):
            yield int(todo[start]), int(todo[stop - 1]) + 1


def _index_of(line: str, keys: dict[tuple[str, ...], int]) -> int:
    return keys[tuple(line.split(",", _KEY_COLUMNS)[:_KEY_COLUMNS])]


def _merge_runs(path: Path, boundary: int, grid: SweepGrid, target: Target) -> None:
    """A table of two runs of rows each in grid order (those resumed, then those made after
    ``boundary`` bytes) rewritten as one, in grid order, streaming (atomically replaced)."""
    keys = grid.keys(target)
    scratch = path.with_name(f".{path.name}.merging")
    with open(path, encoding="utf-8", newline="") as old, open(path, encoding="utf-8", newline="") as new, \
            open(scratch, "w", encoding="utf-8", newline="") as merged:
        merged.write(old.readline())
        new.seek(boundary)

        def first_run() -> Iterator[str]:
            while old.tell() < boundary:
                yield old.readline()

        merged.writelines(heapq.merge(first_run(), new, key=lambda line: _index_of(line, keys)))
    os.replace(scratch, path)


def run_sweep(target: Target, grid: SweepGrid, table: Path, database: Database | str | None = None,
              settings: RunSettings | None = None, executor=None, resume: bool = False, best: int = ENVELOPE_OF,
              progress: Callable[[int], None] | None = None, started: Callable[[int, int], None] | None = None
              ) -> SweepSummary:
    """Every hypothesis of ``grid`` to a CSV table (:data:`COLUMNS`), in grid order, row by row as
    they finish.

    Parameters
    ----------
    target : Target
    grid : SweepGrid
    table : Path
        The CSV file, written as the sweep goes (its rows always whole: an interruption leaves a
        table of what finished).
    database : Database, str or None
        The database, or its path (None: the embedded one) for each worker to load.
    settings : RunSettings, optional
    executor : ProcessExecutor or DaskExecutor, optional
        Where the chunks run (default: local processes, one per core); closed at the end.
    resume : bool
        Keep the rows already in ``table`` (of this grid, in grid order) and make only the others.
    best : int
        How many of the best hypotheses to keep the indices of.
    progress : callable, optional
        ``progress(rows)`` after each chunk, with the number of rows it made.
    started : callable, optional
        ``started(in_table, to_make)`` before the work starts.

    Returns
    -------
    SweepSummary
    """
    settings = settings or RunSettings()
    executor = executor or ProcessExecutor()
    aggregate = _Aggregate(grid, best)
    done, last, boundary = np.zeros(len(grid), bool), -1, 0
    if resume and table.exists():
        done, last, boundary = _resumed(Path(table), grid, aggregate, target)
    if started:
        started(int(done.sum()), len(grid) - int(done.sum()))
    context = _Context(database if isinstance(database, Database) or database is None else str(database),
                       target, settings, grid)
    made, first_new, finished = 0, None, False
    mode = "r+" if boundary else "w"
    with open(table, mode, encoding="utf-8", newline="") as out:
        if boundary:
            out.truncate(boundary)
            out.seek(boundary)
        else:
            out.write(",".join(COLUMNS) + "\n")
        try:
            for chunk in executor.map(_run_chunk, _initialize, context, _chunks(done)):
                out.write(chunk.text)
                out.flush()
                first_new = int(chunk.indices[0]) if first_new is None else first_new
                aggregate.add(chunk.indices, chunk.feasible, chunk.scores, chunk.envelopes)
                made += len(chunk.indices)
                if progress:
                    progress(len(chunk.indices))
            finished = True
        finally:
            executor.close()
            out.flush()
    if first_new is not None and first_new < last:
        _merge_runs(Path(table), boundary, grid, target)
    return SweepSummary(aggregate.total, aggregate.feasible, made, finished,
                        [index for _, index in aggregate.best], aggregate)


def write_parquet(table: Path, path: Path) -> Path | None:
    """The CSV table as Parquet, streaming (block by block), when pyarrow is installed; else None."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pa_csv
        import pyarrow.parquet as pq
    except ImportError:
        return None
    text = {"reason", "chosen_x", "chosen_y", "chosen_z", "limit_margin_dof"}
    types = {name: pa.string() if name in text else pa.bool_() if name == "feasible" else pa.float64()
             for name in COLUMNS}
    reader = pa_csv.open_csv(table, convert_options=pa_csv.ConvertOptions(
        column_types=types, strings_can_be_null=False, quoted_strings_can_be_null=False))
    scratch = path.with_name(f".{path.name}.writing")
    with pq.ParquetWriter(scratch, reader.schema) as writer:
        for batch in reader:
            writer.write_batch(batch)
    os.replace(scratch, path)
    return path


def best_envelopes(summary: SweepSummary, database: Database, target: Target, grid: SweepGrid,
                   settings: RunSettings) -> list[np.ndarray]:
    """The :func:`envelope_of` of the sweep's :data:`ENVELOPE_OF` best hypotheses, best first: as
    their chunks sent them, those of rows resumed from a table (which keeps only their scores) made
    again together, stance by stance."""
    best = summary.best[:ENVELOPE_OF]
    kept = dict(summary.aggregate.envelopes)
    missing = [index for index in best if index not in kept]
    for stance in sorted({grid.split(index)[0] for index in missing}):
        indices = [index for index in missing if grid.split(index)[0] == stance]
        made = generate_many(database, grid.stances[stance].target(target), [grid.hypotheses(i) for i in indices], settings)
        kept.update((index, envelope_of(walk)) for index, walk in zip(indices, made))
    return [kept[index] for index in best]
