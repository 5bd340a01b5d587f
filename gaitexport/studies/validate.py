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

* Test (external validation): each walk of another database (a lab's own captures, built with ``db
  build``) rebuilt from the reference database, without the reference's walks of a subject of the
  same name (a person in both is rebuilt as one the reference never saw).

Each walk is rebuilt as the main command would make it: the reach check applied (the pelvis lowered
about the double supports where it must: :func:`~gaitexport.method.retarget.retarget`); a walk the
check refuses at its own hypotheses is counted (``refused``) and compared as built without it. Each
walk also gets the speed the method would give it by default, from its step, stance and leg
(:func:`~gaitexport.method.timing.timing_of` with no speed: dynamic similarity over the pool's walks
with measured timing), against its measured speed (walks with nominal timing have none); the cycle
duration its contact plan gives at its measured speed (the stride of the planted feet,
:func:`~gaitexport.method.contacts.stride_of`, over the speed) against its measured duration; and,
for a walk whose database holds its own measured sagittal angles (its ``angles`` member), the RMS
difference of the rebuilt walk's hip, knee and ankle angles from them (:func:`~gaitexport.method.contacts.planned_leg_angles`).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from ..capture.angles import ANGLE_SAMPLES
from ..database.build import STANCE_CLASSES
from ..database.document import load_database
from ..database.walks import Database, Walk, WalkPool
from ..errors import HypothesisError
from ..executors import ProcessExecutor, current_state, worker_state
from ..method.choice import DEFAULT_BLEND, check_blend
from ..method.contacts import ContactPlan, has_double_support, plan_many, planned_leg_angles_many, strides_of
from ..method.feet import feet_of, settled_with_pitches
from ..method.hypotheses import Hypotheses
from ..method.retarget import Retargeted, phases_of, retarget
from ..method.timing import timing_of
from ..model.chain import Skeleton
from ..model.poulaine import evaluate_loops
from ..model.speed import fit_profile
from ..targets.target import HIP_SPACING_RATIO, Target
from ..units import m_to_cm

__all__ = ["WalkError", "Validation", "validate", "bandwidth_search", "own_hypotheses", "own_skeleton",
           "rebuilt_walks", "PAPER", "MODES", "JOINTS"]

PAPER = {
    "example_cm": {"x": 3.65, "y": 0.70, "z": 1.48, "mean": 1.94},
    "mean_cm": {"x": 2.74, "y": 1.22, "z": 1.24, "mean": 1.73},
    "sd_cm": {"x": 1.18, "y": 1.12, "z": 0.76, "mean": 0.82},
}
"""The paper's self-coherent validation tables (§3.5), centimetres."""
MODES = ("self-coherent", "leave-one-walk-out", "leave-one-subject-out", "test")
JOINTS = ("hip", "knee", "ankle")
"""The sagittal angles compared with a walk's own (its ``angles`` member's ``hip_rad``, ``knee_rad``,
``ankle_rad``): hip flexion, knee flexion and ankle dorsiflexion positive."""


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
    refused : bool
        The reach check refused the walk at its own hypotheses (it is compared as built without it).
    drop : float
        How far the reach check lowered the pelvis about the double supports, metres (0: not at all).
    duration_ratio : float or None
        The cycle duration the walk's contact plan gives at its measured speed over its measured
        duration (None: nominal timing).
    angles_rms : (3,) float array or None
        Radians: the RMS difference of the rebuilt hip, knee and ankle angles (:data:`JOINTS`) from the
        walk's own over :data:`~gaitexport.capture.angles.ANGLE_SAMPLES` points from its side's foot strike; NaN for a joint its
        angles lack; None for a walk without angles, or that cannot be planned.
    unplanned : bool
        Its contact plan has no double support (a foot leaves the ground before the other strikes), so
        that the main command would refuse it (only known of walks with measured timing or angles).
    """

    walk: str
    subject: str
    stance_class: str
    rms: np.ndarray
    speed_generated: float
    speed_measured: float | None
    refused: bool = False
    drop: float = 0.0
    duration_ratio: float | None = None
    angles_rms: np.ndarray | None = None
    unplanned: bool = False

    @property
    def mean(self) -> float:
        """Mean of the three axes' RMS, metres."""
        return float(self.rms.mean())


def _summary(walks: list[WalkError]) -> dict[str, Any]:
    """Mean, SD and worst walk over some walks, per axis and of the per-walk mean, centimetres; the
    angles' RMS per joint (:func:`_angle_summary`)."""
    rms = m_to_cm(np.array([w.rms for w in walks]))
    means = rms.mean(axis=1)
    worst = int(np.argmax(means))
    return {
        "mean_cm": {"x": rms[:, 0].mean(), "y": rms[:, 1].mean(), "z": rms[:, 2].mean(), "mean": means.mean()},
        "sd_cm": {"x": rms[:, 0].std(), "y": rms[:, 1].std(), "z": rms[:, 2].std(), "mean": means.std()},
        "worst_cm": {"x": rms[:, 0].max(), "y": rms[:, 1].max(), "z": rms[:, 2].max(), "mean": float(means[worst])},
        "worst_walk": walks[worst].walk,
        "walks": len(walks),
        **_angle_summary(walks),
    }


def _angle_summary(walks: list[WalkError]) -> dict[str, Any]:
    """``angles_deg``: per joint of :data:`JOINTS`, the mean over the walks with that joint's angles of
    their RMS difference, degrees (None for a joint none has); ``angle_walks``: how many walks have
    angles."""
    rows = np.array([w.angles_rms for w in walks if w.angles_rms is not None]).reshape(-1, len(JOINTS))
    with np.errstate(invalid="ignore"):
        means = [float(np.degrees(np.nanmean(column))) if np.isfinite(column).any() else None for column in rows.T]
    return {"angles_deg": dict(zip(JOINTS, means)), "angle_walks": len(rows)}


def _ratio_summary(ratios: list[float]) -> dict[str, float]:
    """``walks``, ``mean_ratio`` and ``ratio_sd`` (the population's) of some ratios (only ``walks``, 0,
    when there are none)."""
    if not ratios:
        return {"walks": 0}
    values = np.array(ratios)
    return {"walks": len(values), "mean_ratio": float(values.mean()), "ratio_sd": float(values.std())}


@dataclass(frozen=True)
class Validation:
    """The validation of a database (in mode ``test``, of another database's walks rebuilt from this
    one; ``left_out``: the reference's walks left out because their subject is in the test set)."""

    mode: str
    walks: list[WalkError]
    left_out: int = 0

    def table(self) -> dict[str, Any]:
        """Over all walks: ``mean_cm``, ``sd_cm``, ``worst_cm`` (per axis and ``mean``), ``worst_walk``,
        ``walks``, ``angles_deg`` and ``angle_walks`` (:func:`_angle_summary`); ``by_class``: the same per
        stance class that has walks; ``refused``: the walks the reach check refused at their own
        hypotheses; ``unplanned``: those whose contact plan has no double support;
        ``largest_drop_cm``: the deepest pelvis drop it applied."""
        table = _summary(self.walks)
        table["by_class"] = {name: _summary(members) for name in STANCE_CLASSES
                             if (members := [w for w in self.walks if w.stance_class == name])}
        table["refused"] = sum(w.refused for w in self.walks)
        table["unplanned"] = sum(w.unplanned for w in self.walks)
        table["largest_drop_cm"] = m_to_cm(max(w.drop for w in self.walks))
        return table

    def speeds(self) -> dict[str, float]:
        """Generated against measured speed over the walks with measured timing: ``mean_error_m_s``
        (generated minus measured), ``mean_abs_error_m_s``, ``mean_ratio``, ``ratio_sd`` (generated over
        measured) and ``walks``."""
        pairs = np.array([(w.speed_generated, w.speed_measured) for w in self.walks if w.speed_measured is not None])
        if not len(pairs):
            return {"walks": 0}
        error = pairs[:, 0] - pairs[:, 1]
        return {"mean_error_m_s": float(error.mean()), "mean_abs_error_m_s": float(np.abs(error).mean()),
                **_ratio_summary((pairs[:, 0] / pairs[:, 1]).tolist())}

    def durations(self) -> dict[str, float]:
        """The cycle duration the contact plan gives at the measured speed over the measured one, over
        the walks with measured timing: ``walks``, ``mean_ratio``, ``ratio_sd``."""
        return _ratio_summary([w.duration_ratio for w in self.walks if w.duration_ratio is not None])

    def example(self) -> WalkError:
        """The paper's example is an intermediate-stance walk: the first of that class, else the first."""
        return next((w for w in self.walks if w.stance_class == "intermediate"), self.walks[0])


def own_hypotheses(walk: Walk) -> Hypotheses:
    """A database walk's own hypotheses: its step, spacing, stance height and cadence (SI), as
    validation rebuilds it."""
    return Hypotheses(step=walk.step, spacing=walk.spacing, stance_height=walk.stance_height,
                      cadence=120.0 / walk.duration)


def own_skeleton(walk: Walk) -> Skeleton:
    """A database walk's own skeleton: its femur and tibia, both sides alike, the hip spacing in
    proportion, its reference stance for the rest posture, named after the walk."""
    parameters = walk.record["parameters"]
    femur, tibia = parameters["femur_m"], parameters["tibia_m"]
    return Skeleton.symmetric(femur, tibia, HIP_SPACING_RATIO * (femur + tibia), rest_hip=walk.hip,
                              rest_knee=walk.knee, name=walk.id)


class _Rebuilt(NamedTuple):
    """A walk rebuilt (:func:`_rebuilt`): the retargeted walk, the database's walk, the default speed the
    method gives its skeleton and stance (m/s), and whether the reach check refused it."""

    result: Retargeted
    walk: Walk
    speed_generated: float
    refused: bool


def _rebuilt(database: Database, walk: Walk, pool: WalkPool | None, profile, placement: str, blend: int,
             bandwidths: dict[str, float] | None, fore_aft: bool = False) -> _Rebuilt:
    """One walk rebuilt from ``pool`` (of ``database``; None: all its walks) with its ASP ``profile``
    (its error: :func:`_measured`, for many walks at once; what its contact plan gives: :func:`_with_plans`;
    ``fore_aft``: the loop placed fore and aft from the speed, the model fitted over ``pool`` only)."""
    hypotheses, skeleton = own_hypotheses(walk), own_skeleton(walk)
    options = {"walks": pool, "speed_profile": profile, "placement": placement, "blend": blend, "bandwidths": bandwidths,
               "fore_aft": fore_aft}
    try:
        result, refused = retarget(database, skeleton, hypotheses, **options), False
    except HypothesisError:  # the reach's refusal, when it is built without the check (else it raises again)
        result, refused = retarget(database, skeleton, hypotheses, check_reach=False, **options), True
    _, speed_by_default, _ = timing_of(pool if pool is not None else database.pool, replace(hypotheses, cadence=None),
                                       skeleton.leg_length, blend)
    return _Rebuilt(result, walk, speed_by_default, refused)


MEASURED_TOGETHER = 64
"""Rebuilt walks whose poulaines :func:`_measured` reads at once (what it stacks, their arc-length tables
and their samples' segments, takes about 0.2 MB a walk while it reads them)."""


def _measured(rebuilt: list[_Rebuilt]) -> list[WalkError]:
    """The rebuilt walks' errors without what their plans give: their ``rms``, each measured cycle (which
    starts at its own point 1) against its side's loop from point 1 at the measured times, read
    :data:`MEASURED_TOGETHER` walks at a time (:func:`~gaitexport.method.retarget.phases_of`,
    :func:`~gaitexport.model.poulaine.evaluate_loops`: the same values as walk by walk)."""
    return [item for start in range(0, len(rebuilt), MEASURED_TOGETHER)
            for item in _measured_together(rebuilt[start:start + MEASURED_TOGETHER])]


def _measured_together(rebuilt: list[_Rebuilt]) -> list[WalkError]:
    """:func:`_measured` of walks read at once."""
    lengths = [len(item.walk.time) for item in rebuilt]
    rows = np.repeat(np.arange(len(rebuilt)), lengths)
    phases = np.mod(phases_of([item.result for item in rebuilt], rows, np.concatenate([item.walk.time for item in rebuilt])),
                    1.0)
    loops = [item.result.loop_left if item.walk.side == "left" else item.result.loop_right for item in rebuilt]
    reconstructed = np.split(evaluate_loops(loops, rows, phases), np.cumsum(lengths)[:-1])
    return [WalkError(item.walk.id, item.walk.subject, item.walk.record["stance_class"],
                      np.sqrt(np.mean((points - item.walk.poulaine) ** 2, axis=0)), item.speed_generated,
                      item.walk.speed if item.walk.timing == "measured" else None, item.refused,
                      item.result.corrections.get("pelvis_drop_m", 0.0))
            for item, points in zip(rebuilt, reconstructed)]


def _with_plans(database: Database, rebuilt: list[_Rebuilt], errors: list[WalkError]) -> list[WalkError]:
    """The walks' ``errors`` (:func:`_measured`) with what their contact plans give, planned together as the main command plans a
    walk (its events settled, its feet from its own skeleton, their pitch from the step's donors): the
    duration ratio at the measured speed (the stride over the speed, over the measured duration; None
    without a speed), the RMS of its angles against the walk's own (:func:`_angle_errors`; None without
    angles, or when it cannot be planned), and whether it can be planned (each foot alone on the ground at
    times: else the main command refuses it)."""
    asked = [k for k, item in enumerate(rebuilt) if errors[k].speed_measured is not None or "angles" in item.walk.record]
    if not asked:
        return errors
    feet = [feet_of(Target(rebuilt[k].result.skeleton, rebuilt[k].walk.id)) for k in asked]
    settled, pitches = settled_with_pitches(database, [rebuilt[k].result for k in asked], feet)
    plannable = [has_double_support(walk) for walk in settled]
    planned = [j for j, k in enumerate(asked) if plannable[j] and "angles" in rebuilt[k].walk.record]
    plans = plan_many([settled[j] for j in planned], [feet[j] for j in planned], [pitches[j] for j in planned])
    angles = dict(zip(planned, _angle_errors(plans, [rebuilt[asked[j]].walk for j in planned])))
    strides = dict(zip(planned, (plan.stride for plan in plans)))  # the other timed walks' from their landings alone
    alone = [j for j, k in enumerate(asked) if j not in strides and errors[k].speed_measured is not None]
    strides.update(zip(alone, strides_of([settled[j] for j in alone], [feet[j] for j in alone], [pitches[j] for j in alone])))
    errors = list(errors)
    for j, k in enumerate(asked):
        error, walk = errors[k], rebuilt[k].walk
        ratio = None if error.speed_measured is None else strides[j] / error.speed_measured / walk.duration
        errors[k] = replace(error, duration_ratio=None if ratio is None else float(ratio), angles_rms=angles.get(j),
                            unplanned=not plannable[j])
    return errors


def _angle_errors(plans: list[ContactPlan], walks: list[Walk]) -> list[np.ndarray]:
    """Per plan, (3,) the RMS difference, radians, of its walk's side's angles
    (:func:`~gaitexport.method.contacts.planned_leg_angles`, from that side's foot strike) from the walk's
    own (its ``angles`` member: ``hip_rad``, ``knee_rad`` and, when known, ``ankle_rad``,
    :data:`~gaitexport.capture.angles.ANGLE_SAMPLES` points from its side's foot strike); NaN for a joint
    it lacks."""
    every = []
    for generated, walk in zip(planned_leg_angles_many(plans, [walk.side for walk in walks], ANGLE_SAMPLES), walks):
        measured = walk.record["angles"]
        errors = np.full(len(JOINTS), np.nan)
        for k, joint in enumerate(JOINTS):
            values = measured.get(f"{joint}_rad")
            if values is not None:
                errors[k] = np.sqrt(np.mean((generated[k] - np.asarray(values, dtype=float)) ** 2))
        every.append(errors)
    return every


def _groups(database: Database, mode: str, test: Database | None = None) -> list[np.ndarray] | None:
    """Rows rebuilt together (None: every walk from the whole database, self-coherent): of the database's
    pool, each group from the pool without it; in mode ``test``, of the test database's pool, a subject's
    walks each, from the whole reference but its walks of a subject of that name."""
    if mode == "self-coherent":
        return None
    if mode == "test":
        return list(test.pool.subjects().values())
    pool = database.pool
    if mode == "leave-one-walk-out":
        return [np.array([k]) for k in range(len(pool))]
    return list(pool.subjects().values())


@dataclass(frozen=True)
class _Settings:
    """What every worker of a validation receives once: the database and the test database (loaded, for
    local processes, which inherit them when they fork; else their paths, which each worker loads) and
    how to validate."""

    database: Database | str
    mode: str
    placement: str
    blend: int
    bandwidths: dict[str, float] | None
    test: Database | str | None = None
    plan: bool = True
    fore_aft: bool = False
    token: str = field(default_factory=lambda: uuid.uuid4().hex)


def _without(database: Database, drop: np.ndarray) -> tuple[WalkPool, Any]:
    """The database's pool without rows ``drop`` (a bool mask of them) and its ASP (the database's own
    when none is dropped)."""
    pool = database.pool
    if not drop.any():
        return pool, database.speed_profile
    left = pool.rows(~drop)
    return left, fit_profile(left.profile_samples(), database.speed_profile.basis)


def _errors_of(database: Database, settings: _Settings, groups: list[np.ndarray] | None,
               test: Database | None = None) -> list[WalkError]:
    """The errors of the walks of ``groups`` (None: self-coherent, every walk; in mode ``test``, rows of
    ``test``'s pool), their contact plans made together (unless ``settings.plan`` is False)."""
    rebuilt = _rebuilt_of(database, settings, groups, test)
    errors = _measured(rebuilt)
    return _with_plans(database, rebuilt, errors) if settings.plan else errors


def _rebuilt_of(database: Database, settings: _Settings, groups: list[np.ndarray] | None,
                test: Database | None = None) -> list[_Rebuilt]:
    """The walks of ``groups`` rebuilt (:func:`_errors_of`), each from the database without its group."""
    arguments = settings.placement, settings.blend, settings.bandwidths, settings.fore_aft
    if groups is None:
        return [_rebuilt(database, walk, None, None, *arguments) for walk in database.walks]
    rebuilt = []
    pool = database.pool
    for rows in groups:
        if test is not None:
            left, profile = _without(database, _subject_rows(pool, test.pool[rows[0]].subject))
            rebuilt.extend(_rebuilt(database, test.pool[k], left, profile, *arguments) for k in rows)
            continue
        drop = np.zeros(len(pool), dtype=bool)
        drop[rows] = True
        left, profile = _without(database, drop)
        rebuilt.extend(_rebuilt(database, pool[k], left, profile, *arguments) for k in rows)
    return rebuilt


def rebuilt_walks(database: Database, mode: str = "leave-one-subject-out") -> list[tuple[Walk, Retargeted]]:
    """Each walk of the database and the walk :func:`validate` rebuilds of it in ``mode`` (of
    :data:`MODES` but ``test``), before its contact plan: for studies of where its errors come from
    (``docs/angles_study.py``)."""
    settings = _Settings(database, mode, placement="segments", blend=DEFAULT_BLEND, bandwidths=None)
    return [(entry.walk, entry.result) for entry in _rebuilt_of(database, settings, _groups(database, mode))]


def _subject_rows(pool: WalkPool, subject: str) -> np.ndarray:
    """(len(pool),) bool: the pool's walks of ``subject``."""
    drop = np.zeros(len(pool), dtype=bool)
    drop[pool.subjects().get(subject, np.zeros(0, dtype=int))] = True
    return drop


def _loaded(settings: _Settings) -> tuple[Database, Database | None, _Settings]:
    database = settings.database if isinstance(settings.database, Database) else load_database(settings.database)
    test = settings.test if settings.test is None or isinstance(settings.test, Database) else load_database(settings.test)
    return database, test, settings


def _initialize(settings: _Settings) -> None:
    worker_state(settings, _loaded)


def _run_groups(start: int, stop: int) -> list[WalkError]:
    """Groups ``start`` to ``stop`` (excluded) of the worker's database."""
    database, test, settings = current_state()
    return _errors_of(database, settings, _groups(database, settings.mode, test)[start:stop], test)


PARALLEL_FROM = 1000
"""Walks from which a validation runs on the executor it is given (below, the workers' start-up
costs more than they save: the default database validates in half a second)."""
GROUPS_PER_CHUNK = 64


def validate(database: Database, leave_one_subject_out: bool = False, placement: str = "segments",
             blend: int = DEFAULT_BLEND, leave_one_walk_out: bool = False,
             bandwidths: dict[str, float] | None = None, executor: Any = None,
             test: Database | None = None, plan: bool = True, fore_aft: bool = False) -> Validation:
    """Reconstruct every walk of the database (or of ``test``) and measure the error.

    Parameters
    ----------
    database : Database
        The walks rebuilt, or with ``test`` the reference they are rebuilt from.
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
    test : Database, optional
        Another database, each of whose walks is rebuilt from ``database`` without the walks of a
        subject of the same name (mode ``test``; the two others are then ignored).
    plan : bool
        Plan each walk's contacts for its duration at its measured speed and its angles (False: the
        curves, speeds and reach only, about 1.7 times faster on a database of timed walks).
    fore_aft : bool
        Place each loop fore and aft from the speed (:mod:`~gaitexport.method.foreaft`; in a fold, the
        model fitted over the pool without the subject). False (the default): as the x walks' blend has it.
    """
    check_blend(blend)
    mode = MODES[3] if test is not None else MODES[2] if leave_one_subject_out else MODES[1] if leave_one_walk_out \
        else MODES[0]
    local = isinstance(executor, ProcessExecutor)
    settings = _Settings(database if local else str(database.path), mode, placement, blend, bandwidths,
                         None if test is None else test if local else str(test.path), plan, fore_aft)
    groups = _groups(database, mode, test)
    rebuilt = test if test is not None else database
    try:
        if executor is None or groups is None or len(rebuilt.walks) < PARALLEL_FROM:
            errors = _errors_of(database, settings, groups, test)
        else:
            chunks = ((start, min(start + GROUPS_PER_CHUNK, len(groups)))
                      for start in range(0, len(groups), GROUPS_PER_CHUNK))
            errors = [e for chunk in executor.map(_run_groups, _initialize, settings, chunks) for e in chunk]
    finally:
        if executor is not None:
            executor.close()
    order = {walk_id: k for k, walk_id in enumerate(rebuilt.walks.member(("id",)))}
    left_out = 0 if test is None else sum(len(database.pool.subjects().get(subject, ()))
                                          for subject in test.pool.subjects())
    return Validation(mode, sorted(errors, key=lambda e: order[e.walk]), left_out)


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
