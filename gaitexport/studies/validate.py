"""Validation of the method (paper §3.5), overall and per stance class.

* Self-coherent (the paper's): every walk of the database, with its own skeleton (femur, tibia)
  and its own parameters (step, spacing, stance height, cycle duration as a cadence), goes through
  the method; the reconstructed poulaine is compared frame by frame with the measured one, at the
  measured times (RMS per axis, the paper's equation 2, and their mean). On an exact parameter
  match a walk retrieves itself, so this mostly measures the Hermite fit: it is kept for the
  comparison with the paper's 1.73 cm.
* Leave-one-walk-out: each walk rebuilt from the database without it (its other cycles stay).
* Leave-one-subject-out (the headline: how the method does on a person it has never seen): each
  subject's walks rebuilt from the database without that subject (its walks and its speed
  profiles), so the method must interpolate from other people.

Each walk also gets the speed the method would give it by default, from its step, stance and leg
(:func:`~gaitexport.method.timing.default_duration`: stance-matched dynamic similarity over the pool's
walks with measured timing), against its measured speed (walks with nominal timing have none).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..database.build import STANCE_CLASSES
from ..database.document import load_database
from ..database.walks import Database, Walk, WalkPool
from ..executors import ProcessExecutor, current_state, worker_state
from ..method.choice import DEFAULT_BLEND, check_blend
from ..method.hypotheses import Hypotheses
from ..method.retarget import retarget
from ..method.timing import timing_of
from ..model.chain import Skeleton
from ..model.speed import fit_profile
from ..targets.target import HIP_SPACING_RATIO
from ..units import m_to_cm

__all__ = ["WalkError", "Validation", "validate", "bandwidth_search", "PAPER", "MODES"]

PAPER = {
    "example_cm": {"x": 3.65, "y": 0.70, "z": 1.48, "mean": 1.94},
    "mean_cm": {"x": 2.74, "y": 1.22, "z": 1.24, "mean": 1.73},
    "sd_cm": {"x": 1.18, "y": 1.12, "z": 0.76, "mean": 0.82},
}
"""The paper's self-coherent validation tables (§3.5), centimetres."""
MODES = ("self-coherent", "leave-one-walk-out", "leave-one-subject-out")


@dataclass(frozen=True)
class WalkError:
    """Reconstruction error of one walk.

    Attributes
    ----------
    walk : str
    subject : str
    stance_class : str
    rms : (3,) float array, metres: x, y, z
    speed_generated : float
        The default speed the method gives this walk's skeleton and stance, m/s.
    speed_measured : float or None
        The walk's measured speed, m/s (None: nominal timing).
    """

    walk: str
    subject: str
    stance_class: str
    rms: np.ndarray
    speed_generated: float
    speed_measured: float | None

    @property
    def mean(self) -> float:
        """Mean of the three axes' RMS, metres."""
        return float(self.rms.mean())


def _summary(walks: list[WalkError]) -> dict[str, Any]:
    """Mean, SD and worst walk over some walks, per axis and of the per-walk mean, centimetres."""
    rms = m_to_cm(np.array([w.rms for w in walks]))
    means = rms.mean(axis=1)
    worst = int(np.argmax(means))
    return {
        "mean_cm": {"x": rms[:, 0].mean(), "y": rms[:, 1].mean(), "z": rms[:, 2].mean(), "mean": means.mean()},
        "sd_cm": {"x": rms[:, 0].std(), "y": rms[:, 1].std(), "z": rms[:, 2].std(), "mean": means.std()},
        "worst_cm": {"x": rms[:, 0].max(), "y": rms[:, 1].max(), "z": rms[:, 2].max(), "mean": float(means[worst])},
        "worst_walk": walks[worst].walk,
        "walks": len(walks),
    }


@dataclass(frozen=True)
class Validation:
    """The validation of a database."""

    mode: str
    walks: list[WalkError]

    def table(self) -> dict[str, Any]:
        """Over all walks: ``mean_cm``, ``sd_cm``, ``worst_cm`` (per axis and ``mean``), ``worst_walk``,
        ``walks``; and ``by_class``: the same per stance class that has walks."""
        table = _summary(self.walks)
        table["by_class"] = {name: _summary(members) for name in STANCE_CLASSES
                             if (members := [w for w in self.walks if w.stance_class == name])}
        return table

    def speeds(self) -> dict[str, float]:
        """Generated against measured speed over the walks with measured timing: ``mean_error_m_s``
        (generated minus measured), ``mean_abs_error_m_s``, ``mean_ratio`` and ``walks``."""
        pairs = np.array([(w.speed_generated, w.speed_measured) for w in self.walks if w.speed_measured is not None])
        if not len(pairs):
            return {"walks": 0}
        error = pairs[:, 0] - pairs[:, 1]
        return {"walks": len(pairs), "mean_error_m_s": float(error.mean()), "mean_abs_error_m_s": float(np.abs(error).mean()),
                "mean_ratio": float(np.mean(pairs[:, 0] / pairs[:, 1]))}

    def example(self) -> WalkError:
        """The paper's example is an intermediate-stance walk: the first of that class, else the first."""
        return next((w for w in self.walks if w.stance_class == "intermediate"), self.walks[0])


def _skeleton_of(walk: Walk) -> Skeleton:
    parameters = walk.record["parameters"]
    femur, tibia = parameters["femur_m"], parameters["tibia_m"]
    return Skeleton.symmetric(femur, tibia, HIP_SPACING_RATIO * (femur + tibia), rest_hip=walk.hip,
                              rest_knee=walk.knee, name=walk.id)


def _error(database: Database, walk: Walk, pool: WalkPool | None, profile, placement: str, blend: int,
           bandwidths: dict[str, float] | None) -> WalkError:
    hypotheses = Hypotheses(step=walk.step, spacing=walk.spacing, stance_height=walk.stance_height,
                            cadence=120.0 / walk.duration)
    skeleton = _skeleton_of(walk)
    # The reach check is a property of a target skeleton; a subject's is known only roughly here
    # (hip spacing by the default proportion, skin-marker joint centres): curves are compared.
    result = retarget(database, skeleton, hypotheses, walks=pool, speed_profile=profile,
                      placement=placement, check_reach=False, blend=blend, bandwidths=bandwidths)
    # Each measured cycle starts at its own point 1: compare it with its side's loop from point 1.
    loop = result.loop_left if walk.side == "left" else result.loop_right
    reconstructed = loop.evaluate(np.mod(result.phases_at(walk.time), 1.0))
    rms = np.sqrt(np.mean((reconstructed - walk.poulaine) ** 2, axis=0))
    _, speed_by_default, _ = timing_of(pool if pool is not None else database.pool, replace(hypotheses, cadence=None),
                                       skeleton.leg_length, blend)
    return WalkError(walk.id, walk.subject, walk.record["stance_class"], rms, speed_by_default,
                     walk.speed if walk.timing == "measured" else None)


def _groups(database: Database, mode: str) -> list[np.ndarray] | None:
    """Rows of the database's pool rebuilt together, each from the pool without them (None: every
    walk from the whole database, self-coherent)."""
    pool = database.pool
    if mode == "self-coherent":
        return None
    if mode == "leave-one-walk-out":
        return [np.array([k]) for k in range(len(pool))]
    return list(pool.subjects().values())


@dataclass(frozen=True)
class _Settings:
    """What every worker of a validation receives once: the database (loaded, for local processes,
    which inherit it when they fork; else its path, which each worker loads) and how to validate."""

    database: Database | str
    mode: str
    placement: str
    blend: int
    bandwidths: dict[str, float] | None
    token: str = field(default_factory=lambda: uuid.uuid4().hex)


def _errors_of(database: Database, settings: _Settings, groups: list[np.ndarray] | None) -> list[WalkError]:
    """The errors of the walks of ``groups`` (None: self-coherent, every walk)."""
    basis = database.speed_profile.basis
    if groups is None:
        return [_error(database, walk, None, None, settings.placement, settings.blend, settings.bandwidths)
                for walk in database.walks]
    errors = []
    pool = database.pool
    for rows in groups:
        keep = np.ones(len(pool), dtype=bool)
        keep[rows] = False
        left = pool.rows(keep)
        profile = fit_profile(left.profile_samples(), basis)
        errors.extend(_error(database, pool[k], left, profile, settings.placement, settings.blend, settings.bandwidths)
                      for k in rows)
    return errors


def _initialize(settings: _Settings) -> None:
    worker_state(settings, lambda s: (s.database if isinstance(s.database, Database) else load_database(s.database), s))


def _run_groups(start: int, stop: int) -> list[WalkError]:
    """Groups ``start`` to ``stop`` (excluded) of the worker's database."""
    database, settings = current_state()
    return _errors_of(database, settings, _groups(database, settings.mode)[start:stop])


PARALLEL_FROM = 1000
"""Walks from which a validation runs on the executor it is given (below, the workers' start-up
costs more than they save: the default database validates in half a second)."""
GROUPS_PER_CHUNK = 64


def validate(database: Database, leave_one_subject_out: bool = False, placement: str = "segments",
             blend: int = DEFAULT_BLEND, leave_one_walk_out: bool = False,
             bandwidths: dict[str, float] | None = None, executor: Any = None) -> Validation:
    """Reconstruct every walk of the database and measure the error.

    Parameters
    ----------
    database : Database
    leave_one_subject_out : bool
        Rebuild each subject's walks from the other subjects only.
    placement : {"segments", "cycle"}
        How the average speed profile places the ankle (:meth:`Retargeted.phases_at`).
    blend : int
        Walks blended per axis (1: the paper's nearest walk; default
        :data:`~gaitexport.method.retarget.DEFAULT_BLEND`).
    leave_one_walk_out : bool
        Rebuild each walk from all the others (ignored with ``leave_one_subject_out``).
    bandwidths : dict of axis to float, optional
        Kernel bandwidths replacing :data:`~gaitexport.method.retarget.BANDWIDTHS`.
    executor : ProcessExecutor or DaskExecutor, optional
        Where the groups of a database of :data:`PARALLEL_FROM` walks or more are rebuilt, in chunks
        of :data:`GROUPS_PER_CHUNK` (local processes inherit the loaded database; a Dask worker
        loads it from its path once); the same errors in the same order as in this process. Closed here.
    """
    check_blend(blend)
    mode = MODES[2] if leave_one_subject_out else MODES[1] if leave_one_walk_out else MODES[0]
    shared = database if isinstance(executor, ProcessExecutor) else str(database.path)
    settings = _Settings(shared, mode, placement, blend, bandwidths)
    groups = _groups(database, mode)
    try:
        if executor is None or groups is None or len(database.walks) < PARALLEL_FROM:
            errors = _errors_of(database, settings, groups)
        else:
            chunks = ((start, min(start + GROUPS_PER_CHUNK, len(groups)))
                      for start in range(0, len(groups), GROUPS_PER_CHUNK))
            errors = [e for chunk in executor.map(_run_groups, _initialize, settings, chunks) for e in chunk]
    finally:
        if executor is not None:
            executor.close()
    order = {walk_id: k for k, walk_id in enumerate(database.walks.member(("id",)))}
    return Validation(mode, sorted(errors, key=lambda e: order[e.walk]))


STANCE_CHECKS_DEG = ((30.0, -60.0), (37.0, -80.0))
"""Bent reference stances (hip, knee; degrees) whose z axis must come from walks that are not normal."""
MIN_NON_NORMAL_Z_WEIGHT = 0.7
"""The least z weight of walks that are not normal for the stances of :data:`STANCE_CHECKS_DEG`."""
GRID = (0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.08, 0.12, 0.2)
"""Bandwidths tried (leg lengths)."""


def non_normal_z_weight(database: Database, skeleton: Skeleton, bandwidth: float | None = None,
                        blend: int = DEFAULT_BLEND) -> float:
    """The weight of the walks that are not normal in the z axis of a walk for ``skeleton`` at its rest stance."""
    hypotheses = Hypotheses(step=0.6 * skeleton.leg_length, spacing=0.1 * skeleton.leg_length)
    result = retarget(database, skeleton, hypotheses, check_reach=False, blend=blend,
                      bandwidths=None if bandwidth is None else {"z": bandwidth})
    return float(sum(d["weight"] for d in result.chosen["z"]["donors"] if d["stance_class"] != "normal"))


def bandwidth_search(database: Database, adult: Skeleton, grid: tuple[float, ...] = GRID) -> dict[str, Any]:
    """The kernel bandwidth per axis chosen by leave-one-subject-out.

    Each axis's walks are chosen by its own parameter only, so every grid value is tried on the three
    axes at once. x and y keep the bandwidth of least mean RMS. z keeps the bandwidth of least mean
    RMS among those that keep the stance: at least :data:`MIN_NON_NORMAL_Z_WEIGHT` of the z weight
    from walks that are not normal for an ``adult`` at the stances of :data:`STANCE_CHECKS_DEG`
    (leave-one-subject-out alone, dominated by the normal walks, prefers the widest kernel: the mean
    walk, whose z axis is normal whatever the stance).

    Returns
    -------
    dict
        ``best``: axis -> bandwidth (leg lengths); ``table``: axis -> {bandwidth: mean RMS, cm};
        ``non_normal_z_weight``: bandwidth -> the least such weight over the stances.
    """
    table: dict[str, dict[float, float]] = {axis: {} for axis in "xyz"}
    kept: dict[float, float] = {}
    for value in grid:
        means = validate(database, True, bandwidths=dict.fromkeys("xyz", value)).table()["mean_cm"]
        for axis in "xyz":
            table[axis][value] = float(means[axis])
        kept[value] = min(non_normal_z_weight(database, adult.with_rest(*np.radians(angles)), value)
                          for angles in STANCE_CHECKS_DEG)
    best = {axis: min(table[axis], key=table[axis].get) for axis in "xy"}
    stance_kept = [value for value in grid if kept[value] >= MIN_NON_NORMAL_Z_WEIGHT] or [min(grid)]
    best["z"] = min(stance_kept, key=table["z"].get)
    return {"best": best, "table": table, "non_normal_z_weight": kept}
