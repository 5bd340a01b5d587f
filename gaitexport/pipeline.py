"""One run of the method: hypotheses (SI) -> retarget -> timing -> inverse kinematics -> the root and
the feet -> the record -> the writers.

The main command, ``reproduce`` and ``sweep`` all run through here; units are SI (the command line
converts its centimetres and degrees before calling). A run is set by :class:`RunSettings` (frame
rate, cycles, blending, the solver); :func:`generate` makes the walk, :func:`record_of` its
record, :func:`run` both and the assets, :func:`rerun` a walk again from the record an asset
carries.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .errors import DatabaseError, GaitExportError, HypothesisError, SolveError
from .method.arms import ARMS, arm_swing
from .method.choice import DEFAULT_BLEND
from .method.contacts import SIDES, ContactPlan, Placement, placements, plan_many, timed_by_stride
from .method.feet import ankle_rotations, feet_metrics, feet_of, settled_with_pitches, toe_angles
from .method.hypotheses import Hypotheses
from .method.ik import IKResult, IKSettings, solve, solve_many
from .method.motion import DEFAULT_FPS, Motion
from .method.record import build_record, record_hypotheses
from .method.retarget import retarget
from .method.root import in_place, started
from .targets.descriptor import descriptor_from_target, target_from_document
from .targets.target import Target, source_names
from .units import ANGLE_DECIMALS, CM, LENGTH_DECIMALS, MM, ROUNDOFF, quantised

if TYPE_CHECKING:
    from .database.walks import Database

__all__ = ["RunSettings", "Run", "generate", "generate_many", "record_of", "run", "rerun", "feet_of_animation", "FPS_RANGE", "CYCLES_RANGE",
           "MAX_FRAMES", "MIN_FRAMES_PER_CYCLE", "REPRODUCE_TOLERANCE"]

FPS_RANGE = (1.0, 1000.0)
"""Frame rates accepted, frames per second."""
CYCLES_RANGE = (1, 100)
"""Gait cycles accepted in one walk."""
MAX_FRAMES = 100_000
"""The most frames a walk makes (cycles x the cycle's duration x the frame rate): 100 cycles of a
1 s cycle at 1000 fps. Checked before any frame is made."""
MIN_FRAMES_PER_CYCLE = 16
"""The fewest frames that sample a cycle: at 16, a frame falls every 6 % of the cycle, about a
third of the double-support phases and the knee's swing peak."""
REPRODUCE_TOLERANCE = 1e-6
"""Largest difference, radians, between a rerun's joint angles and an asset's archived ones."""


@dataclass(frozen=True)
class RunSettings:
    """How a walk is made, besides its hypotheses.

    Attributes
    ----------
    fps : float
        Frames per second of the assets.
    cycles : int
        Gait cycles (the motion repeats, the root advances).
    blend : int
        Walks blended per axis (1: the paper's nearest walk).
    placement : {"segments", "cycle"}
        How the average speed profile places the ankle along the curve.
    solver : IKSettings
    loop : bool
        One cycle, loopable, in place: its frames span the cycle exactly (the frame rate the nearest
        that does) and the root's travel is removed (:func:`gaitexport.method.root.in_place`).
    arms : {"swing", "none"}
        A character's arms: swinging, and its trunk turning against the pelvis
        (:mod:`gaitexport.method.arms`), or kept as they are in its bind pose.
    """

    fps: float = DEFAULT_FPS
    cycles: int = 1
    blend: int = DEFAULT_BLEND
    placement: str = "segments"
    solver: IKSettings = field(default_factory=IKSettings)
    loop: bool = False
    arms: str = "swing"

    def check(self) -> None:
        """Raise HypothesisError for a frame rate or a cycle count outside :data:`FPS_RANGE`, :data:`CYCLES_RANGE`."""
        if not (math.isfinite(self.fps) and FPS_RANGE[0] <= self.fps <= FPS_RANGE[1]):
            raise HypothesisError("-", "fps", f"{self.fps:g} frames per second is outside "
                                  f"{FPS_RANGE[0]:g}-{FPS_RANGE[1]:g}", "give a frame rate within it (DCC tools play 24)")
        if not (isinstance(self.cycles, int) and CYCLES_RANGE[0] <= self.cycles <= CYCLES_RANGE[1]):
            raise HypothesisError("-", "cycles", f"{self.cycles} cycles is outside {CYCLES_RANGE[0]}-{CYCLES_RANGE[1]}",
                                  "give a number of cycles within it")
        if self.loop and self.cycles != 1:
            raise HypothesisError("-", "cycles", f"a loop is one cycle, not {self.cycles}", "drop --cycles or --loop")
        if self.arms not in ARMS:
            raise HypothesisError("-", "arms", f"{self.arms!r} is not one of {', '.join(ARMS)}", "give --arms swing or none")


@dataclass(frozen=True)
class Run:
    """What a run made: the walk, its record, the assets written (none when none were asked) and how
    its feet keep to the ground in the animation written (:func:`feet_of_animation`)."""

    walk: Motion
    record: dict[str, Any]
    outputs: list[Path]
    feet: dict[str, Any] | None = None


def _frame_times(duration: float, settings: RunSettings) -> np.ndarray:
    """(n_frames,) seconds: ``settings.cycles`` cycles at ``settings.fps``, frame ``k`` at ``k / fps`` and the
    last the first at or after the end of the last cycle, so that the clip holds every event of each
    cycle (for a loop, the last frame closes the cycle exactly: the frames are
    ``duration / round(duration x fps)`` apart).

    Raises
    ------
    HypothesisError
        Fewer than :data:`MIN_FRAMES_PER_CYCLE` frames per cycle, or more than :data:`MAX_FRAMES` in all.
    """
    frames_per_cycle = int(round(duration * settings.fps))
    if frames_per_cycle < MIN_FRAMES_PER_CYCLE:
        raise HypothesisError("-", "fps", f"at {settings.fps:g} fps the {duration:.3f} s cycle has "
                              f"{frames_per_cycle} frames, fewer than the {MIN_FRAMES_PER_CYCLE} that sample it",
                              f"give at least {math.ceil(MIN_FRAMES_PER_CYCLE / duration)} fps")
    frames = frames_per_cycle * (1 if settings.loop else settings.cycles)
    if frames > MAX_FRAMES:
        raise HypothesisError("-", "frames", f"{settings.cycles} cycle(s) of {duration:.3f} s at {settings.fps:g} fps "
                              f"make {frames} frames, more than the {MAX_FRAMES} a walk makes",
                              "give fewer --cycles, a lower --fps or a faster --speed")
    if settings.loop:
        return np.arange(frames_per_cycle + 1) * (duration / frames_per_cycle)
    return np.arange(math.ceil(duration * settings.cycles * settings.fps * (1.0 - ROUNDOFF)) + 1) / settings.fps


def generate(database: Database, target: Target, hypotheses: Hypotheses,
             settings: RunSettings | None = None) -> Motion:
    """Retarget, time, solve and place a walk (SI units throughout): the ankles planted in double support
    and the duration from the planted stride (:mod:`gaitexport.method.feet`), the 11-DOF solve, the root, then
    the feet (their pitch from the database, the ankle and toe angles that keep them on the ground).

    Raises
    ------
    HypothesisError, SolveError
    """
    settings = settings or RunSettings()
    settings.check()
    planned = _planned_many(database, target, [hypotheses], settings)[0]
    if isinstance(planned, GaitExportError):
        raise planned
    return _placed(database, target, settings, planned, solve(target.skeleton, planned.placement.left,
                                                               planned.placement.right, settings.solver))


def generate_many(database: Database, target: Target, hypotheses: Sequence[Hypotheses],
                  settings: RunSettings | None = None) -> list[Motion | GaitExportError]:
    """:func:`generate` of several hypotheses for one target, planned together
    (:func:`gaitexport.method.contacts.plan_many`) and their inverse kinematics solved together
    (:func:`gaitexport.method.ik.solve_many`: the same angles): per hypothesis, its walk or the error
    :func:`generate` would raise for it."""
    settings = settings or RunSettings()
    try:
        settings.check()
    except GaitExportError as error:
        return [error] * len(hypotheses)
    planned = _planned_many(database, target, hypotheses, settings)
    ready = [p for p in planned if isinstance(p, _Planned)]
    for p in ready:  # every frame placed: the walks' arc tables are not held while they are all solved
        p.plan.walk.release_arc_table()
    solved = iter(solve_many(target.skeleton, [(p.placement.left, p.placement.right) for p in ready], settings.solver))
    made: list[Motion | GaitExportError] = []
    for plan in planned:
        ik = next(solved) if isinstance(plan, _Planned) else plan
        made.append(ik if isinstance(ik, GaitExportError)
                    else _attempt(_placed, database, target, settings, plan, ik))
    return made


def _attempt(step: Callable[..., Any], *arguments: Any, **options: Any) -> Any:
    """``step(*arguments, **options)``, or the GaitExportError it raised."""
    try:
        return step(*arguments, **options)
    except GaitExportError as error:
        return error


class _Planned(NamedTuple):
    """A walk before its inverse kinematics: its contact plan (retargeted and timed), its frame times,
    the frames of warm-up solved before them (a loop's), and the plan at all those frames (the ankles'
    targets, the pelvis, the feet)."""

    plan: ContactPlan
    time: np.ndarray
    warm: int
    placement: Placement


def _planned_many(database: Database, target: Target, hypotheses: Sequence[Hypotheses],
                  settings: RunSettings) -> list[_Planned | GaitExportError]:
    """Per hypothesis, its walk retargeted, its feet planted and timed by their stride (the walks planned
    together), or the HypothesisError that refuses it."""
    feet = feet_of(target)
    made: list[Any] = [_attempt(retarget, database, target.skeleton, h, blend=settings.blend, placement=settings.placement)
                       for h in hypotheses]
    _each_ready(made, lambda walks: list(zip(*settled_with_pitches(database, walks, [feet] * len(walks)))))
    _each_ready(made, lambda settled: plan_many([walk for walk, _ in settled], [feet] * len(settled),
                                                [pitch for _, pitch in settled]))
    _each_ready(made, lambda plans: [_attempt(_timed, timed_by_stride(plan), settings) for plan in plans])
    _each_ready(made, _at_frames)
    return made


def _each_ready(made: list[Any], step: Callable[[list[Any]], list[Any]]) -> None:
    """Replace, in place, the entries of ``made`` that are not errors by what ``step`` makes of them all
    at once (an entry per entry: the next stage's, or its error)."""
    ready = [k for k, entry in enumerate(made) if not isinstance(entry, GaitExportError)]
    if ready:
        for k, entry in zip(ready, step([made[k] for k in ready])):
            made[k] = entry


def _timed(plan: ContactPlan, settings: RunSettings) -> tuple[ContactPlan, np.ndarray, int]:
    """A timed plan, its frame times and its frames of warm-up (a loop is solved after a cycle of
    warm-up: see :func:`_closed`) (raises HypothesisError)."""
    time = _frame_times(plan.walk.duration, settings)
    return plan, time, len(time) - 1 if settings.loop else 0


def _at_frames(timed: list[tuple[ContactPlan, np.ndarray, int]]) -> list[_Planned]:
    """Timed plans (:func:`_timed`) at their frames, their warm-up's first, all at once."""
    at = placements([plan for plan, _, _ in timed],
                    [np.r_[time[1:warm + 1] - plan.walk.duration, time] for plan, time, warm in timed])
    return [_Planned(plan, time, warm, placement) for (plan, time, warm), placement in zip(timed, at)]


def _placed(database: Database, target: Target, settings: RunSettings, planned: _Planned, ik: IKResult) -> Motion:
    """The walk of a planned one and its inverse kinematics: the root where the plan puts it, then the
    ankles and toes that give the planned feet (raises SolveError)."""
    plan, time, warm = planned.plan, planned.time, planned.warm
    result = plan.walk
    ik = replace(ik, **{name: getattr(ik, name)[warm:] for name in _PER_FRAME}) if warm else ik
    if not np.isfinite(ik.angles).all():
        raise SolveError("-", "angles", "the inverse kinematics gave angles that are not finite",
                         "check the hypotheses; this is a bug if they are plausible")
    fps = (len(time) - 1) / result.duration if settings.loop else settings.fps
    # At a stated resolution: the solver's last bits follow the processor's kernels, the assets must not.
    angles = quantised(_closed(ik.angles, time) if settings.loop else ik.angles, ANGLE_DECIMALS)
    placement = Placement(*(part[warm:] for part in planned.placement))
    root = started(placement.root, int(round(result.duration * fps)))
    walk = Motion(target, result.hypotheses, result, fps, settings.cycles, time, angles, root, ik, feet=plan.feet,
                  plan=plan, placement=placement)
    joints = [ankle_rotations(walk.rotations[f"shank_{side}"], placement.pitch[:, SIDES.index(side)])
              for side in ("right", "left")]
    walk.ankle_rotations = np.stack([rotation for rotation, _ in joints], axis=1)
    walk.ankle_angles = quantised(np.stack([angle for _, angle in joints], axis=1), ANGLE_DECIMALS)
    walk.toe_angles = quantised(toe_angles(placement, plan), ANGLE_DECIMALS)
    if settings.loop:
        walk.travel = in_place(walk)
    if target.rig is not None and settings.arms == "swing" and {"trunk", "upper_arm_left", "upper_arm_right"} & set(target.rig.roles):
        walk.arms = arm_swing(database, plan.walk, walk.time, walk.angles[:, 2])
    return walk


_PER_FRAME = ("angles", "error", "iterations", "damping", "limits_active", "converged", "inertia")
"""The per-frame arrays of an :class:`gaitexport.method.ik.IKResult`."""


def _closed(angles: np.ndarray, time: np.ndarray) -> np.ndarray:
    """(n_frames, 11) angles of a loop whose last frame equals its first: the solver's difference between
    the two (its secondary tasks depend on the path: about 1.4 deg between a cold first frame and the
    cycle's end, under 0.3 deg after a cycle of warm-up) spread evenly in time."""
    return angles + np.outer(time / time[-1], angles[0] - angles[-1])


def _licences_used(result: Any, database: Database) -> dict[str, list[str]]:
    """Licence -> the sorted ids of the database walks a retargeted walk used (blended per axis, or
    speed donors): what the assets must credit."""
    chosen = [entry for axis in result.chosen.values() for entry in [axis, *axis.get("blend", [])]]
    used = {entry["walk"] for entry in chosen + list(result.speed_donors or [])}
    grouped: dict[str, list[str]] = {}
    for walk_id in sorted(used):
        record = database.walks.record(database.walks.position(walk_id))
        grouped.setdefault(record["provenance"]["licence"], []).append(walk_id)
    return dict(sorted(grouped.items()))


def record_of(walk: Motion, database: Database) -> dict[str, Any]:
    """The hypothesis record of a walk (:func:`gaitexport.method.record.build_record`)."""
    from .export.events import double_support, gait_events

    h, result, skeleton = walk.hypotheses, walk.retargeted, walk.target.skeleton
    events = gait_events(walk)
    return build_record(
        target={"descriptor": descriptor_from_target(walk.target), "source": source_names(walk.target.source),
                "source_sha256": walk.target.source_sha256, "defaults": list(walk.target.defaults),
                "given": list(walk.target.given)},
        hypotheses={"step": h.step, "spacing": h.spacing, "stance_height": h.stance_height,
                    "rest_hip": skeleton.rest_hip, "rest_knee": skeleton.rest_knee, "speed": h.speed,
                    "cadence": h.cadence, "froude": h.froude},
        database={"id": database.id, "name": database.name, "walks": len(database.walks),
                  "licences": _licences_used(result, database)},
        retargeting={"blend": result.blend, "placement": result.placement},
        chosen=dict(result.chosen),
        corrections=result.corrections,
        timing={"duration_s": result.duration, "how": result.timing, "speed_donors": result.speed_donors,
                "speed_profile_basis": result.speed_profile.basis, "fps": walk.fps, "cycles": walk.cycles,
                "frames": len(walk.time), "loop": walk.travel is not None},
        solver=walk.ik.settings.to_record(),
        metrics={"ik_max_error_mm": float(quantised(walk.ik.max_error, LENGTH_DECIMALS) / MM),
                 "reach_margin_cm": float(quantised(result.reach_margin, LENGTH_DECIMALS) / CM),
                 "events": [{"time_s": e.time, "side": e.side, "kind": e.kind} for e in events],
                 "double_support": [list(pair) for pair in double_support(events, result.duration)]},
        character=None if walk.target.rig is None else {
            **walk.target.character, "arms": "kept as in the bind pose" if walk.arms is None else
            f"swinging opposite the legs, the trunk turning against the pelvis; from {walk.arms.source}"},
    )


def run(database: Database, target: Target, hypotheses: Hypotheses, settings: RunSettings | None = None,
        prefix: Path | None = None, formats: list[str] | None = None) -> Run:
    """One whole run: the walk, its record and, when ``prefix`` and ``formats`` are given, its assets
    (all or none; :func:`gaitexport.export.write_assets`)."""
    from .export import write_assets  # deferred: the writers' libraries load only when assets are written

    walk = generate(database, target, hypotheses, settings)
    record = record_of(walk, database)
    outputs = write_assets(walk, record, prefix, formats) if prefix is not None and formats else []
    return Run(walk, record, outputs, feet_of_animation(walk, record, outputs))


def feet_of_animation(walk: Motion, record: dict[str, Any], outputs: list[Path]) -> dict[str, Any]:
    """:func:`gaitexport.method.feet.feet_metrics` of the feet in the glTF asset written (the first of
    ``outputs``), or, when none was, in the one the glTF writer builds in memory: its joints' positions
    and its feet's meshes, evaluated from its nodes and samplers. A user's character is read back from
    its own files (:func:`gaitexport.export.character_figures.character_feet_figures`): its feet's
    joints and its skinned vertices."""
    travel = 0.0 if walk.travel is None else walk.travel  # a loop's feet are judged with the travel put back
    swing = {side: walk.placement.swing[:, k] for k, side in enumerate(SIDES)}
    if walk.target.rig is not None:
        from .export.character_figures import character_feet_figures

        time, points, lowest = character_feet_figures(walk, record, outputs)
        return feet_metrics(time, swing, {side: tuple(p + travel for p in parts) for side, parts in points.items()}, lowest)
    from .export.gltf import GLTF_SUFFIXES, animated_positions, build_gltf, lowest_foot_vertex, read_asset

    animated = next((path for path in outputs if path.suffix.lower() in GLTF_SUFFIXES), None)
    document, blob = read_asset(animated) if animated is not None else build_gltf(walk, record)
    time, positions = animated_positions(document, blob)
    points = {side: tuple(positions[f"{joint}{letter}"] + travel for joint in ("Heel", "Ball", "Toe"))
              for side, letter in (("left", "L"), ("right", "R"))}
    return feet_metrics(time, swing, points, lowest_foot_vertex(document, blob))


def rerun(record: dict[str, Any], archived: np.ndarray, database: Database, source: str | Path) -> tuple[Motion, float]:
    """The walk an asset's record describes, made again and compared with its archived angles.

    Parameters
    ----------
    record : dict
        A checked record (:func:`gaitexport.export.read_record`).
    archived : (n_frames, 11) float array, radians
    database : Database
        The database the record cites (its id is checked).
    source : str or Path
        The asset, for the messages.

    Returns
    -------
    walk : Motion
    difference : float
        The largest difference from the archived angles, radians (at most :data:`REPRODUCE_TOLERANCE`).

    Raises
    ------
    GaitExportError
        Another database, or angles that differ beyond the tolerance.
    """
    if database.id != record["database"]["id"]:
        raise DatabaseError(database.path, "id", f"is {database.id[:16]}, the asset cites "
                            f"{record['database']['id'][:16]}", "give the database the asset cites")
    t, timing = record["target"], record["timing"]
    target = target_from_document(t["descriptor"], t["source"], t["source_sha256"])
    settings = RunSettings(fps=timing["fps"], cycles=timing["cycles"], solver=IKSettings.from_record(record["solver"], str(source)),
                           loop=timing.get("loop", False), **record["retargeting"])
    walk = generate(database, target, Hypotheses(**record_hypotheses(record)), settings)
    difference = float(np.abs(walk.angles - archived).max()) if walk.angles.shape == archived.shape else math.inf
    if not difference <= REPRODUCE_TOLERANCE:
        raise GaitExportError(source, "joint angles", f"the rerun differs from the archive by {difference:.3g} rad",
                              "check the gaitexport version and the database the asset cites")
    return walk, difference
