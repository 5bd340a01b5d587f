"""A grid of locomotor hypotheses for one skeleton, run in parallel processes.

Each hypothesis (step x spacing) is retargeted and solved like the main command, without writing
assets; its outcome is feasible or not (and why), the walks chosen, the angle ranges and the IK
error. The outcomes go to a CSV and a comparison plot: an anthropologist's question is which
hypotheses are plausible for a skeleton.
"""

from __future__ import annotations

import csv
import io
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .database import Database, load_database
from .descriptor import Target
from .errors import GaitExportError, HypothesisError
from .pipeline import RunSettings, generate
from .retarget import Hypotheses
from .skeleton import DOF_NAMES
from .units import MM, ROUNDOFF, m_to_cm
from .writing import atomic_write_bytes, atomic_write_text

__all__ = ["Outcome", "run_sweep", "write_sweep_csv", "write_sweep_png", "parse_range"]


MAX_RANGE_VALUES = 1_000_000
"""The most values one range of a sweep may hold."""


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
class Outcome:
    """What one hypothesis gave (SI units; the table converts).

    Attributes
    ----------
    step, spacing : float
        The hypothesis, metres.
    feasible : bool
    reason : str
        Why not, when not.
    chosen : dict of str to str
        The nearest walk per axis.
    ranges_deg : dict of str to float
        Each DOF's range over the cycle, degrees.
    ik_max_error, reach_margin : float
        Metres (NaN when infeasible).
    hip_flexion_deg, knee_angle_deg : list of float
        The right side's curves over the cycle, degrees.
    """

    step: float
    spacing: float
    feasible: bool
    reason: str
    chosen: dict[str, str]
    ranges_deg: dict[str, float]
    ik_max_error: float
    reach_margin: float
    hip_flexion_deg: list[float]
    knee_angle_deg: list[float]

    @property
    def step_cm(self) -> float:
        """The step, centimetres (the table's unit)."""
        return m_to_cm(self.step)

    @property
    def spacing_cm(self) -> float:
        """The spacing, centimetres (the table's unit)."""
        return m_to_cm(self.spacing)

    def row(self) -> dict[str, Any]:
        """The outcome as one CSV row."""
        row = {"step_cm": self.step_cm, "spacing_cm": self.spacing_cm, "feasible": self.feasible,
               "reason": self.reason, "chosen_x": self.chosen.get("x", ""), "chosen_y": self.chosen.get("y", ""),
               "chosen_z": self.chosen.get("z", ""), "ik_max_error_mm": self.ik_max_error / MM,
               "reach_margin_cm": m_to_cm(self.reach_margin)}
        row.update({f"range_{name}_deg": self.ranges_deg.get(name, float("nan")) for name in DOF_NAMES})
        return row


_WORKER: dict[str, Any] = {}


def _init(database_path: str | None, target: Target, settings: RunSettings, stance_height: float | None) -> None:
    _WORKER.update(database=load_database(database_path), target=target, settings=settings,
                   stance_height=stance_height)


def _one(step: float, spacing: float) -> Outcome:
    database: Database = _WORKER["database"]
    hypotheses = Hypotheses(step=step, spacing=spacing, stance_height=_WORKER["stance_height"])
    try:
        walk = generate(database, _WORKER["target"], hypotheses, _WORKER["settings"])
    except GaitExportError as error:
        return Outcome(step, spacing, False, f"{error.problem}; {error.remedy}", {}, {}, math.nan, math.nan, [], [])
    ranges = dict(zip(DOF_NAMES, np.degrees(np.ptp(walk.angles, axis=0)).tolist()))
    chosen = {axis: c["walk"] for axis, c in walk.retargeted.chosen.items()}
    hip = np.degrees(walk.angles[:, DOF_NAMES.index("hip_flexion_r")]).tolist()
    knee = np.degrees(walk.angles[:, DOF_NAMES.index("knee_angle_r")]).tolist()
    return Outcome(step, spacing, True, "", chosen, ranges, walk.ik.max_error, walk.retargeted.reach_margin, hip, knee)


def run_sweep(target: Target, steps: list[float], spacings: list[float], database_path: str | None = None,
              settings: RunSettings | None = None, stance_height: float | None = None, jobs: int | None = None,
              progress=None) -> list[Outcome]:
    """Every (step, spacing) hypothesis (metres), in parallel processes (``jobs``, default: the cores)."""
    grid = [(s, w) for s in steps for w in spacings]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(grid)))
    outcomes: list[Outcome] = []
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init,
                             initargs=(database_path, target, settings or RunSettings(), stance_height)) as pool:
        for done, outcome in enumerate(pool.map(_one, *zip(*grid)), start=1):
            outcomes.append(outcome)
            if progress:
                progress(done, len(grid))
    return outcomes


def write_sweep_csv(outcomes: list[Outcome], path: str | Path) -> Path:
    """The outcomes as CSV, atomically."""
    buffer = io.StringIO()
    rows = [o.row() for o in outcomes]
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return atomic_write_text(path, buffer.getvalue())


def write_sweep_png(outcomes: list[Outcome], name: str, path: str | Path) -> Path:
    """The grid (peak knee flexion, infeasible hypotheses crossed out) and the hip and knee
    flexion curves of every feasible hypothesis, overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = sorted({o.step_cm for o in outcomes})
    spacings = sorted({o.spacing_cm for o in outcomes})
    grid = np.full((len(spacings), len(steps)), np.nan)
    figure, (heat, hips, knees) = plt.subplots(1, 3, figsize=(14, 4.2))
    for o in outcomes:
        i, j = spacings.index(o.spacing_cm), steps.index(o.step_cm)
        if o.feasible:
            grid[i, j] = -min(o.knee_angle_deg)
            cycle = np.linspace(0, 100, len(o.hip_flexion_deg))
            hips.plot(cycle, o.hip_flexion_deg, lw=0.8, label=f"{o.step_cm:g}/{o.spacing_cm:g}")
            knees.plot(cycle, o.knee_angle_deg, lw=0.8)
        else:
            heat.plot(j, i, "kx", markersize=12)
    image = heat.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
    figure.colorbar(image, ax=heat, label="peak knee flexion (deg)")
    heat.set_xticks(range(len(steps)), [f"{s:g}" for s in steps])
    heat.set_yticks(range(len(spacings)), [f"{s:g}" for s in spacings])
    heat.set_xlabel("step (cm)")
    heat.set_ylabel("spacing (cm)")
    heat.set_title(f"{name}: hypotheses (x: infeasible)")
    hips.set_title("hip flexion (right)")
    knees.set_title("knee angle (right)")
    for axis in (hips, knees):
        axis.set_xlabel("cycle (%)")
        axis.set_ylabel("deg")
    if len(outcomes) <= 20:
        hips.legend(fontsize=6, title="step/spacing")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())
