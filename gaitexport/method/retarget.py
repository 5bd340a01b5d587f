"""Retargeting by multidimensional interpolation in the walk database (paper §3, §3.3).

1. Morphological scaling: every walk's model, stored divided by its leg length, is multiplied by
   the target's leg length (femur + tibia); its step, spacing and stance height scale alike.
2. Per-axis selection, each axis in its own parameter: x from the walks nearest in step length, y
   in foot spacing, z in stance height, all over the leg length. ``blend=1`` takes the nearest
   walk (the paper); by default each axis blends its nearest walks by a Gaussian kernel in that
   parameter (:func:`_choose`, bandwidths :data:`BANDWIDTHS` chosen by leave-one-subject-out), so
   that a bent stance takes its z axis from bent walks whatever their step. Right-side walks are
   mirrored (y -> -y) into the left side's template. The loop takes the x blend's phases; each
   axis keeps its tangents per unit phase, so that the loop is C1 in phase at the characteristic
   points.
3. Exact corrections: x is scaled so that the step (the curve's x extent, computed exactly from
   the extrema of its cubics) equals the hypothesis; y and z are shifted so that the spacing
   (2 |y| at point 3) and the stance height (-z at point 3) do. Scaling and shifting keep C1.
   With ``fore_aft=True`` (not the default: see :mod:`~gaitexport.method.foreaft`) the loop's fore-aft
   place and its point 2's phase come first from the speed (a ridge regression on sqrt(Froude) fitted
   over the pool): point 2 is put at the predicted phase, and x, once scaled, is shifted so that the middle of
   its extent is the predicted fraction of the step (the step, spacing and stance stay exact); a loop
   whose x comes from one walk (``blend=1``, or a walk matched exactly) keeps that walk's.
4. Space constraint: at every instant of the timed cycle (400 of them), one pelvis orientation
   within its list and rotation limits must put both ankles within 0.999 (femur + tibia) of
   their hips (the pelvis drops and turns toward the swinging leg in real gait: measured walks
   reach up to 3 % beyond a fixed hip; both legs share the pelvis). Where it does not, the pelvis
   is lowered about the double supports, at most :data:`MAX_DROP` of the leg (:func:`_dropped`:
   the loop raised by ``D sin^2(2 pi (phase - phase_3))``, none at point 3, so that the stance
   height stays exact), by the least ``D`` that does; a hypothesis that even the deepest drop
   leaves beyond reach is an error that names the largest feasible value for this skeleton.
5. Timing, from the walks whose timing is measured only (nominal, time-normalised walks give
   shape, never timing): the cycle's duration is the distance travelled per cycle over the speed,
   the distance per cycle being the step times the stride-per-step ratio of the measured walks
   nearest in step; the speed is the hypothesis's, or a cadence's or a Froude number's, else by
   dynamic similarity, stance-matched (:func:`default_duration`). The average speed profile places
   the ankle along the curve: the fraction of the path covered at time ``t`` is the ASP's integral
   at ``t / duration``, turned into a phase through the curve's arc length.
6. The other side: mirrored in y and half a cycle later; with support longer than half a
   cycle, both feet are in support during the double-support phases, which are reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HypothesisError
from ..model.chain import Skeleton
from ..model.interpolation import count_at_most, interp_each
from ..model.poulaine import MIRROR_Y, HermiteLoop, hermite_basis
from ..model.speed import AverageSpeedProfile, distances
from ..units import CM
from .choice import BANDWIDTHS, DEFAULT_BLEND, ChosenWalks, check_blend, remembered_axis
from .foreaft import PHASE_GAP, ForeAftModel, fore_aft_model
from .hypotheses import MIN_STEP_RATIO, Hypotheses, froude_number
from .timing import check_froude, timing_of

if TYPE_CHECKING:  # annotations only
    from ..database.walks import Database, WalkPool

__all__ = ["Retargeted", "retarget", "phases_of", "stance_height_of", "default_step_spacing", "REACH_FRACTION", "MAX_DROP"]

REACH_FRACTION = 0.999
"""The ankle must stay within this fraction of femur + tibia from the hip."""
MAX_DROP = 0.03
"""The most the pelvis may be lowered about the double supports to bring both ankles within reach,
as a fraction of the leg (femur + tibia): a walk's blended loop comes from legs measured on skin
markers, whose hip-ankle distance exceeds their femur + tibia by up to 3.0 % (the default
database's children about their strikes), which a rigid leg makes up by lowering the pelvis. Every
walk of the default database, rebuilt from the others at its own hypotheses and on its own femur
and tibia, needs at most 1.8 % (``gaitexport validate --loso``: ``drop``)."""
_ARC_SAMPLES = 1000
"""Chords per segment of the arc-length table (4,000 per cycle)."""
_ARC_U = np.linspace(0.0, 1.0, _ARC_SAMPLES + 1)
_ARC_BASIS = hermite_basis(_ARC_U)
"""The cubic Hermite basis (h00, h10, h01, h11) at the table's parameters within a segment."""


@dataclass
class Retargeted:
    """A retargeted walk.

    Attributes
    ----------
    loop_left, loop_right : HermiteLoop
        The poulaines, metres, pelvis-centred frame (right = left mirrored, half a cycle later).
    duration : float
        Cycle duration, seconds.
    speed : float
        Walking speed, m/s.
    hypotheses : Hypotheses
        As applied (stance height and speed resolved).
    chosen : ChosenWalks
        Per axis (a mapping, each axis's record made on first use), the nearest walk (``walk``,
        ``subject``, ``side``, ``stance_class``, ``distance_m``, ``value_m``), the ``blend`` (walk,
        weight), the ``donors`` (walk, subject, stance class, weight; heaviest first, weights
        summing to 1) and ``effective_donors`` (1 / sum of squared weights).
    corrections : dict
        ``step_scale``, ``spacing_shift_m``, ``stance_shift_m``; ``fore_aft_shift_m`` (the x shift, metres,
        with ``fore_aft=True``) and ``pelvis_drop_m`` when made.
    skeleton : Skeleton
        The target it was made for.
    strike_phase, off_phase : float
        Phases of the left loop at which the left foot strikes the ground and leaves it (the right's
        half a cycle later; :func:`_stance_events`).
    timing : str
        How the duration was set.
    speed_profile : AverageSpeedProfile
    placement : {"segments", "cycle"}
        How the ASP places the ankle (:meth:`phases_at`).
    blend : int
        Walks blended per axis (1: the paper's nearest walk).
    speed_donors : list of dict
        The walks with measured timing the speed came from (``walk``, ``subject``,
        ``stance_class``, ``weight``; the stride per step's when a speed or cadence was given).
    """

    loop_left: HermiteLoop
    loop_right: HermiteLoop
    duration: float
    speed: float
    hypotheses: Hypotheses
    chosen: ChosenWalks
    corrections: dict[str, float]
    skeleton: Skeleton
    strike_phase: float
    off_phase: float
    timing: str
    speed_profile: AverageSpeedProfile
    placement: str = "segments"
    blend: int = DEFAULT_BLEND
    speed_donors: list[dict[str, Any]] = field(default_factory=list)
    derived: dict[str, Any] = field(init=False, default_factory=dict, repr=False, compare=False)
    """What is computed once per walk (the arc-length table, the feet's events...): empty in a copy
    made by ``dataclasses.replace``, whose loop or timing may differ."""

    @cached_property
    def reach_margin(self) -> float:
        """Smallest distance between an ankle and the edge of its reach (0.999 (femur + tibia) from
        its hip, the pelvis placed at best within its limits) over the cycle, metres (computed on
        first use: the validation, which compares curves, never needs it)."""
        return _reach_margin(self)

    def retimed(self, **changes: Any) -> Retargeted:
        """A copy with another ``duration``, ``speed``, ``hypotheses`` or ``timing``: what depends only
        on the loops and the fractions of the cycle (the arc-length table, the segment ends, the reach
        margin, which samples the cycle at fixed fractions of it) is kept, not computed again."""
        if not changes.keys() <= _RETIMED:
            raise ValueError(f"only {sorted(_RETIMED)} can change in a retimed walk, not {sorted(changes.keys() - _RETIMED)}")
        return self._copy(changes, ("arc", "segment_ends", "event_times", "reach_instants"))

    def with_events(self, strike_phase: float, off_phase: float) -> Retargeted:
        """A copy whose feet strike and leave at other loop phases: what depends only on the loops and
        the fractions of the cycle (as :meth:`retimed` keeps) is kept, the events' times found again."""
        return self._copy({"strike_phase": strike_phase, "off_phase": off_phase}, ("arc", "segment_ends", "reach_instants"))

    def release_arc_table(self) -> None:
        """Let go of the arc-length table once every frame of the walk is placed (32 kB a walk: a sweep's
        chunk of 128 walks, :func:`gaitexport.pipeline.generate_many`, holds 4 MB less while their inverse
        kinematics is solved); :meth:`phases_at` makes it again if asked. A walk made alone keeps it for
        its exports' events and figures."""
        self.derived.pop("arc", None)

    def _copy(self, changes: dict[str, Any], kept: tuple[str, ...]) -> Retargeted:
        copy = replace(self, **changes)
        copy.derived.update((key, self.derived[key]) for key in kept if key in self.derived)
        if "reach_margin" in self.__dict__:  # the cached property's value
            copy.__dict__["reach_margin"] = self.__dict__["reach_margin"]
        return copy

    def phases_at(self, time: np.ndarray) -> np.ndarray:
        """Phases of the left loop at the given times (s from point 1; an array of any shape, or a
        float), of their shape, by the ASP along the arc.

        ``placement == "cycle"`` (the paper): the fraction of the whole path covered at time ``t``
        is the ASP's integral at ``t / duration``. ``"segments"``: the same within each segment
        between characteristic points, which the ankle passes at the x walk's phases (so that it
        is at point 2 when that walk was, and so on)."""
        time = np.asarray(time, float)
        return phases_of((self,), np.zeros(time.shape, dtype=np.intp), time)

    @property
    def _arc(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`_arc_table` of the left loop (computed once per walk, kept by :meth:`retimed`)."""
        arc = self.derived.get("arc")
        if arc is None:
            arc = self.derived["arc"] = _arc_table(self.loop_left)
        return arc

    @property
    def _segment_ends(self) -> tuple[np.ndarray, ...]:
        """What ``placement == "segments"`` reads per segment, (4,) arrays (computed once per walk, kept
        by :meth:`retimed`): the phases of points 2-4 (between the segments), and per segment the ASP's
        fraction of the path covered at its start and its rise over it, and the arc's."""
        ends = self.derived.get("segment_ends")
        if ends is None:
            bounds = self.loop_left.bounds
            phase_grid, distance = self._arc
            profile_ends, arc_ends = self.speed_profile.distance(bounds), np.interp(bounds, phase_grid, distance)
            ends = self.derived["segment_ends"] = (bounds[1:4], profile_ends[:-1], np.diff(profile_ends),
                                                   arc_ends[:-1], np.diff(arc_ends))
        return ends

    def ankles_at(self, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right ankle positions at the given times: two (n, 3) arrays, metres."""
        time = np.asarray(time, float)
        return self.ankles_of(self.phases_at(time), self.phases_at(time + 0.5 * self.duration))

    def ankles_of(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right ankle positions, two (n, 3) arrays (metres), at (n,) phases of the left loop:
        the left ankle's, and the right ankle's (the left's half a cycle later)."""
        both = self.loop_left.evaluate(np.mod(np.concatenate([left, right]), 1.0))
        return both[:len(left)], both[len(left):] * MIRROR_Y  # the right loop's positions, as exactly


_RETIMED = frozenset({"duration", "speed", "hypotheses", "timing"})
"""The fields :meth:`Retargeted.retimed` may change."""


def phases_of(walks: Sequence[Retargeted], rows: np.ndarray, time: np.ndarray) -> np.ndarray:
    """(n,) the phases of the left loops of ``walks[rows]`` ((n,) ints) at (n,) times, seconds: each walk's
    :meth:`Retargeted.phases_at`, for many walks at once (the same values)."""
    duration = np.array([walk.duration for walk in walks])[rows]
    cycles, within = np.divmod(time / duration, 1.0)
    return cycles + _phases_within(walks, rows, within, _distances(walks, rows, within))


def _distances(walks: Sequence[Retargeted], rows: np.ndarray, within: np.ndarray) -> np.ndarray:
    """(n,) the fractions of the path that each walk's ASP covers at (n,) fractions of its cycle
    (:func:`~gaitexport.model.speed.distances`: the validation's folds have each their own profile)."""
    profiles: dict[int, tuple[int, AverageSpeedProfile]] = {}  # by identity: each profile's row, and it
    owner = np.array([profiles.setdefault(id(walk.speed_profile), (len(profiles), walk.speed_profile))[0] for walk in walks])
    return distances([profile for _, profile in profiles.values()], owner[rows], within)


def _stacked(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """The arrays stacked on a new first axis (one array's as a view)."""
    return arrays[0][None] if len(arrays) == 1 else np.stack(arrays)


def _phases_within(walks: Sequence[Retargeted], rows: np.ndarray, within: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(n,) phases of the left loops of ``walks[rows]`` at (n,) fractions of the cycle in [0, 1), given the
    ASP's fractions of the path covered at them (:meth:`AverageSpeedProfile.distance`)."""
    phase_grid, distance = zip(*(walk._arc for walk in walks))
    by_segment = np.array([walk.placement == "segments" for walk in walks])
    if by_segment.any():
        inner, profile_start, profile_width, arc_start, arc_width = (
            _stacked(part) for part in zip(*(walk._segment_ends for walk in walks)))
        segment = rows * 4 + count_at_most(within, rows, inner)  # 0 to 3 in its walk (3 for NaN)
        place = (arc_start.ravel()[segment] + (covered - profile_start.ravel()[segment]) / profile_width.ravel()[segment]
                 * arc_width.ravel()[segment])
        covered = place if by_segment.all() else np.where(by_segment[rows], place, covered)
    return interp_each(covered, rows, distance, phase_grid)


def stance_height_of(skeleton: Skeleton) -> float:
    """Pelvis-to-ankle height of the skeleton's rest stance (sagittal plane, mean of the sides), metres."""
    femur = 0.5 * (skeleton.femur_left + skeleton.femur_right)
    tibia = 0.5 * (skeleton.tibia_left + skeleton.tibia_right)
    return femur * math.cos(skeleton.rest_hip) + tibia * math.cos(skeleton.rest_hip + skeleton.rest_knee)


def _arc_table(loop: HermiteLoop) -> tuple[np.ndarray, np.ndarray]:
    """The fraction of the loop's length covered at each phase of a table: (4 x
    :data:`_ARC_SAMPLES` + 1,) phases, evenly spaced within each segment (:func:`_arc_phases`), and
    their fractions (chord lengths, summed), from one product of the segments' Coons forms with a
    basis computed once."""
    points = _ARC_BASIS @ loop.segment_controls()  # (segment, sample, xyz); a segment's last is the next's first
    chord = np.diff(points, axis=1).reshape(-1, 3)
    length = np.empty(len(chord) + 1)
    length[0] = 0.0
    # |chord| as np.linalg.norm(chord, axis=1) sums the squares (x, then y, then z), at a third of its cost
    np.cumsum(np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1] + chord[:, 2] * chord[:, 2]),
              out=length[1:])
    return _arc_phases(loop.bounds.tobytes()), length / length[-1]


@lru_cache(maxsize=4)
def _arc_phases(bounds: bytes) -> np.ndarray:
    """(4 x :data:`_ARC_SAMPLES` + 1,) phases of the arc-length table of a loop whose (5,) segment ends
    are ``bounds`` (their float64 bytes), read-only: computed once for a sweep's hypotheses of one
    step, whose loops take their phases from the same x walks."""
    ends = np.frombuffer(bounds)
    phase = np.concatenate([(ends[:-1, None] + np.diff(ends)[:, None] * _ARC_U[None, :-1]).ravel(), [1.0]])
    phase.setflags(write=False)
    return phase


def _axis_blend(walks: WalkPool, axis: int, indices: np.ndarray, weights: np.ndarray,
                leg: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis of the blended loop scaled to the leg: the weighted sum of its donors' left-side
    templates, (4,) points (metres) and (4,) tangents (metres per cycle)."""
    donor_points, donor_tangents, _ = walks.models(indices)
    return leg * (weights @ donor_points[:, :, axis]), leg * (weights @ donor_tangents[:, :, axis])


def _forward_axis(walks: WalkPool, indices: np.ndarray, weights: np.ndarray,
                  leg: float, phases: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float,
                                                                          np.ndarray, float]:
    """What the x axis's donors give the blended loop: x's (4,) points (metres) and (4,)
    tangents (metres per cycle) before the step's scaling, the (4,) phases (the donors' blended, or
    ``phases``), the curve's x extent (metres, exact: :meth:`HermiteLoop.extent`), the (2,) phases of
    the left foot's strike and toe off (:func:`_stance_events`), and the middle of the x extent
    (metres)."""
    points, tangents = _axis_blend(walks, 0, indices, weights, leg)
    phases = weights @ walks.models(indices)[2] if phases is None else phases
    low, high = HermiteLoop(np.c_[points, np.zeros((4, 2))], np.c_[tangents, np.zeros((4, 2))], phases).extent(0)
    return points, tangents, phases, high - low, _stance_events(walks, indices, weights, phases), 0.5 * (low + high)


def _placed_forward(walks: WalkPool, choice: tuple[np.ndarray, np.ndarray], forward: tuple, leg: float,
                    model: ForeAftModel, froude: float) -> tuple[tuple, float]:
    """The x axis's :func:`_forward_axis` with point 2 at the phase ``model`` predicts at Froude number
    ``froude`` (kept :data:`PHASE_GAP` from points 1 and 3), and the predicted middle of the x extent
    over the step (dimensionless)."""
    middle, phase = model.predict(froude)
    phases = np.array(forward[2], dtype=float)
    phases[1] = min(max(phase, phases[0] + PHASE_GAP), phases[2] - PHASE_GAP)
    return _forward_axis(walks, *choice, leg, phases), middle


def _stance_events(walks: WalkPool, indices: np.ndarray, weights: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """(2,) phases of the loop at which the left foot strikes and leaves the ground: its points 2 and 4
    plus the weighted mean offsets of the donors' recorded events from their own points 2 and 4 (the
    donors whose files recorded them, their weights renormalised; the database's mean offsets when
    none did). In the default database a foot strikes 0.037 of the cycle after point 2 (SD 0.012:
    the foot retracts before it lands) and leaves 0.028 after point 4, over the 43 walks whose files
    record their events."""
    offsets = walks.event_offsets(indices)
    known = np.isfinite(offsets).all(axis=1)
    mean = weights[known] @ offsets[known] / weights[known].sum() if known.any() else walks.mean_event_offsets()
    return np.mod(phases[[1, 3]] + mean, 1.0)


def _corrected_loop(forward: tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, float],
                    lateral: tuple[np.ndarray, np.ndarray], vertical: tuple[np.ndarray, np.ndarray],
                    step: float, spacing: float, height: float,
                    middle: float | None = None) -> tuple[HermiteLoop, dict[str, float]]:
    """The blended loop, corrected (step 3): x (:func:`_forward_axis`) scaled so that its extent is the
    step, y and z (:func:`_axis_blend`) shifted so that the spacing and the stance height at point 3
    are the hypothesis's (metres); and the ``step_scale``, ``spacing_shift_m`` and ``stance_shift_m``.
    With ``middle`` (the fore-aft place: the middle of the x extent over the step, dimensionless), x is
    then shifted so that it is (``fore_aft_shift_m``); the extent, the step, is kept."""
    forward_points, forward_tangents, phases, extent, _, blended_middle = forward
    if extent <= 0:
        raise HypothesisError("database", "step", "the chosen x walk has no forward extent", "rebuild the database")
    scale = step / extent
    fore_aft_shift = 0.0 if middle is None else middle * step - blended_middle * scale
    spacing_shift = 0.5 * spacing - lateral[0][2]
    stance_shift = -height - vertical[0][2]
    points = np.empty((4, 3))
    points[:, 0] = forward_points * scale if middle is None else forward_points * scale + fore_aft_shift
    points[:, 1], points[:, 2] = lateral[0] + spacing_shift, vertical[0] + stance_shift
    tangents = np.empty((4, 3))
    tangents[:, 0], tangents[:, 1], tangents[:, 2] = forward_tangents * scale, lateral[1], vertical[1]
    corrections = {"step_scale": scale, "spacing_shift_m": spacing_shift, "stance_shift_m": stance_shift}
    if middle is not None:
        corrections["fore_aft_shift_m"] = fore_aft_shift
    return HermiteLoop(points, tangents, phases), corrections


_HIP_STEPS = 9
"""Pelvis lists and rotations, each evenly spaced over its limits, that the reach margin tries."""


def _hip_positions(skeleton: Skeleton, steps: int = _HIP_STEPS) -> np.ndarray:
    """Where the pelvis can put the left hip within its list and rotation limits: (steps^2, 3), m.
    (Tilt turns about the line of the hips and does not move them.)"""
    return _hip_grid(skeleton.hip_spacing, tuple(skeleton.limits[1].tolist()), tuple(skeleton.limits[2].tolist()),
                     steps)


@lru_cache(maxsize=8)
def _hip_grid(spacing: float, list_limits: tuple[float, float], rotation_limits: tuple[float, float],
              steps: int) -> np.ndarray:
    """:func:`_hip_positions` of a skeleton's hip spacing and pelvis limits (radians), computed once
    (read-only)."""
    lists = np.linspace(*list_limits, steps)
    rotations = np.linspace(*rotation_limits, steps)
    lst, rot = np.meshgrid(lists, rotations, indexing="ij")
    half = 0.5 * spacing
    # R_list(about x) @ R_rotation(about z) applied to (0, half, 0).
    y0, x0 = half * np.cos(rot), -half * np.sin(rot)
    grid = np.stack([x0, y0 * np.cos(lst), y0 * np.sin(lst)], axis=-1).reshape(-1, 3)
    grid.setflags(write=False)
    return grid


REACH_SAMPLES = 400
"""Instants of the cycle, evenly spaced, at which the reach margin is found."""


@lru_cache(maxsize=8)
def _uniform_distance(basis: str, coefficients: tuple[float, ...], samples: int) -> np.ndarray:
    """(samples,) an ASP's fractions of the path covered at the fractions ``k / samples`` of the
    cycle: the same for every walk of a database (computed once)."""
    profile = AverageSpeedProfile(basis, np.array(coefficients), np.empty(0))
    distance = profile.distance(np.arange(samples) / samples)
    distance.flags.writeable = False  # shared by every later call (lru_cache)
    return distance


def _uniform_phases(walk: Retargeted, samples: int) -> np.ndarray:
    """(samples,) the left loop's phases, in [0, 1), at ``samples`` evenly spaced fractions of the cycle from 0."""
    profile = walk.speed_profile
    distance = _uniform_distance(profile.basis, tuple(profile.coefficients.tolist()), samples)
    return np.mod(_phases_within((walk,), np.zeros(samples, dtype=np.intp), np.arange(samples) / samples, distance), 1.0)


def _reach_instants(walk: Retargeted, samples: int = REACH_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """The (samples, 3) left and right ankles, metres, at ``samples`` (even) fractions of the cycle: the
    right ankle's, half a cycle later, are the left's turned by half of them (kept by the walk for
    :data:`REACH_SAMPLES`)."""
    if samples == REACH_SAMPLES and "reach_instants" in walk.derived:
        return walk.derived["reach_instants"]
    phases = _uniform_phases(walk, samples)
    left = walk.loop_left.evaluate(phases)
    instants = left, np.concatenate([left[samples // 2:], left[:samples // 2]]) * MIRROR_Y  # the right loop's, as exactly
    if samples == REACH_SAMPLES:
        walk.derived["reach_instants"] = instants
    return instants


LEVEL_SLACK = 1e-9
"""How far within reach, metres, some of the pelvis's orientations must hold both ankles for a walk to be
known within reach without its margin (:func:`_within_reach`): more than the margin's rounding."""
_FEW_HIPS = np.ravel_multi_index(np.meshgrid(*[[0, _HIP_STEPS // 2, _HIP_STEPS - 1]] * 2, indexing="ij"),
                                 (_HIP_STEPS, _HIP_STEPS)).ravel()
"""The rows of :func:`_hip_positions` that :func:`_within_reach` tries: its grid's corners, the middles of
its sides and its centre (the level pelvis when the limits are symmetric)."""


def _within_reach(walk: Retargeted) -> bool:
    """Whether at every instant one of a few of the pelvis's orientations (:data:`_FEW_HIPS`, among those
    the margin tries) holds both ankles within reach, by :data:`LEVEL_SLACK`: then the walk's margin is not
    negative, and need not be found (the validation's check; the main command's record finds it). It costs
    a ninth of the margin; of the default database's 125 walks rebuilt from the other subjects it passes
    111 (the level pelvis alone 83); 10 of the other 14 have a negative margin."""
    left, right = _reach_instants(walk)
    hips = _hip_positions(walk.skeleton)[_FEW_HIPS]  # left hips; the right hip is opposite
    reach = REACH_FRACTION * np.array([walk.skeleton.leg_left, walk.skeleton.leg_right]) - LEVEL_SLACK
    held = (_squared_distances(hips, left) <= reach[0] ** 2) & (_squared_distances(-hips, right) <= reach[1] ** 2)
    return bool(np.all(np.any(held, axis=0)))


def _reach_margin(walk: Retargeted, samples: int = REACH_SAMPLES) -> float:
    """Smallest reach margin over the cycle, metres: at each instant, the best pelvis orientation
    (within its list and rotation limits) for both ankles at once; for that orientation, the
    smaller of the two legs' margins (0.999 (femur + tibia) minus the hip-ankle distance). The
    instants are ``samples`` (even) fractions of the cycle: the right ankle's, half a cycle later,
    are the left's turned by half of them."""
    skeleton = walk.skeleton
    left, right = _reach_instants(walk, samples)
    hips = _hip_positions(skeleton)  # left hips; the right hip is opposite, about the pelvis centre
    return _margin(REACH_FRACTION * skeleton.leg_left, REACH_FRACTION * skeleton.leg_right, left, right, hips)


def _margin(reach_left: float, reach_right: float, left: np.ndarray, right: np.ndarray, hips: np.ndarray) -> float:
    """``min_i max_j min(reach_left - |left_i - hip_j|, reach_right - |right_i + hip_j|)``, metres: the
    reach margin of (n, 3) left and right ankles (reaches in metres) over (m, 3) left hip positions.

    The square roots of the instants that cannot hold the minimum are not taken: ``reach - sqrt(d^2)``
    falls as ``d^2`` rises (rounding keeps the order), so that an instant's margin lies between the
    shorter and the longer reach less the root of ``min_j max(d_left^2, d_right^2)``; only the
    instants whose lower bound is under every instant's upper bound (those within the legs'
    difference of the minimum) are computed whole. The same bits as all of them."""
    squared_left, squared_right = _squared_distances(hips, left), _squared_distances(-hips, right)  # (m, n)
    nearest = _root(np.min(np.maximum(squared_left, squared_right), axis=0))
    lowest = min(reach_left, reach_right) - nearest
    rows = np.flatnonzero(lowest <= (max(reach_left, reach_right) - nearest).min())  # none only when one is NaN
    if not len(rows):
        return math.nan
    margins = np.minimum(reach_left - _root(squared_left[:, rows]), reach_right - _root(squared_right[:, rows]))
    return float(np.min(np.max(margins, axis=0)))


DROP_RESOLUTION = 1e-4
"""The step, metres, of the drops tried (:func:`_least_drop`): a tenth of a millimetre, so that the
drop chosen is a whole number of them, the same on any machine."""


def _drop_data(loop: HermiteLoop) -> tuple[np.ndarray, np.ndarray]:
    """(4,) values and (4,) slopes per cycle of the drop of 1 m at the loop's points (:func:`_dropped`)."""
    turn = 2.0 * math.pi * (loop.phases - loop.phases[2])
    return np.sin(turn) ** 2, 2.0 * math.pi * np.sin(2.0 * turn)


def _dropped(walk: Retargeted, drop: float) -> Retargeted:
    """The walk with its pelvis lowered about the double supports by up to ``drop`` (metres): both loops
    raised by ``drop sin^2(2 pi (phase - phase_3))`` (phase_3: point 3's; none and flat there, so that
    the stance height stays exact; ``drop`` about the strike and the foot off, a quarter of a cycle
    away), as the Hermite data of that correction at the four points (values and slopes per cycle: the
    loop stays C1); its ``corrections`` say how much (``pelvis_drop_m``). The loops' x and y, the
    phases and the events are the walk's."""
    loop = walk.loop_left
    values, slopes = _drop_data(loop)
    points, tangents = loop.points.copy(), loop.tangents.copy()
    points[:, 2] += drop * values
    tangents[:, 2] += drop * slopes
    left = HermiteLoop(points, tangents, loop.phases)
    right = HermiteLoop(points * MIRROR_Y, tangents * MIRROR_Y, loop.phases)
    return replace(walk, loop_left=left, loop_right=right, corrections={**walk.corrections, "pelvis_drop_m": drop})


def _least_drop(walk: Retargeted) -> Retargeted | None:
    """The walk with the least drop (:func:`_dropped`, a whole number of :data:`DROP_RESOLUTION`, at most
    :data:`MAX_DROP` of the leg) that puts both ankles within reach at every instant; the walk itself
    when it needs none; None when even the deepest leaves them beyond it.

    The drop's step is found first on the walk's own instants (:func:`_drop_guess`: its ankles raised at
    their phases, which a drop moves only through the loop's arc length), then checked on the dropped
    walk itself, a step at a time down while it holds and up while it does not: the least step of the
    dropped walks' margins (which rise with the drop) in two or three of them, not ten."""
    if walk.reach_margin >= 0:
        return walk
    high = math.floor(MAX_DROP * walk.skeleton.leg_length / DROP_RESOLUTION)
    steps = _drop_guess(walk, high)
    if steps is None:  # beyond reach at its own instants even the deepest: so it is, unless the phases move
        deepest = _dropped(walk, high * DROP_RESOLUTION)
        return (_least_drop_below(walk, high) or deepest) if deepest.reach_margin >= 0 else None
    trial = _dropped(walk, steps * DROP_RESOLUTION)
    while not trial.reach_margin >= 0:
        steps += 1
        if steps > high:
            return None
        trial = _dropped(walk, steps * DROP_RESOLUTION)
    return _least_drop_below(walk, steps) or trial


def _least_drop_below(walk: Retargeted, steps: int) -> Retargeted | None:
    """The dropped walk of the least step below ``steps`` (whose walk is within reach) that is still
    within reach, stepping down while it holds; None when the step below ``steps`` is not."""
    found = None
    while steps > 1:
        trial = _dropped(walk, (steps - 1) * DROP_RESOLUTION)
        if not trial.reach_margin >= 0:
            break
        found, steps = trial, steps - 1
    return found


def _drop_guess(walk: Retargeted, high: int) -> int | None:
    """The least number of :data:`DROP_RESOLUTION` steps, 1 to ``high``, that puts the walk's ankles within
    reach at its own instants' phases, raised as a drop raises them (:func:`_margin` of them, by
    bisection); None when ``high`` does not."""
    left, right = _reach_instants(walk)
    loop = walk.loop_left
    values, slopes = _drop_data(loop)
    phases = _uniform_phases(walk, REACH_SAMPLES)
    unit = np.zeros((4, 3))
    unit_tangents = np.zeros((4, 3))
    unit[:, 2], unit_tangents[:, 2] = values, slopes
    rise = HermiteLoop(unit, unit_tangents, loop.phases).evaluate(phases)[:, 2]
    rise_right = np.concatenate([rise[REACH_SAMPLES // 2:], rise[:REACH_SAMPLES // 2]])
    hips = _hip_positions(walk.skeleton)
    reaches = REACH_FRACTION * walk.skeleton.leg_left, REACH_FRACTION * walk.skeleton.leg_right

    def holds(steps: int) -> bool:
        lift = np.zeros((REACH_SAMPLES, 3))
        lift[:, 2] = steps * DROP_RESOLUTION * rise
        lift_right = np.zeros((REACH_SAMPLES, 3))
        lift_right[:, 2] = steps * DROP_RESOLUTION * rise_right
        return _margin(*reaches, left + lift, right + lift_right, hips) >= 0

    if not holds(high):
        return None
    low = 0
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (low, middle) if holds(middle) else (middle, high)
    return high


def _deepest_margin(walk: Retargeted) -> float:
    """The reach margin of a walk with the deepest drop allowed (:data:`MAX_DROP`), metres; its own
    when it needs none."""
    if walk.reach_margin >= 0:
        return walk.reach_margin
    return _dropped(walk, math.floor(MAX_DROP * walk.skeleton.leg_length / DROP_RESOLUTION) * DROP_RESOLUTION).reach_margin


def _root(squared: np.ndarray) -> np.ndarray:
    """Square roots of squared distances, a rounding error below 0 taken as 0."""
    return np.sqrt(np.maximum(squared, 0.0))


def _squared_distances(centres: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(m, n) squared distances, metres squared, between (m, 3) centres and (n, 3) points, by one
    matrix product: ``|p - c|^2 = [p, |p|^2, 1] . [-2 c, 1, |c|^2]`` (numpy broadcasting over every
    pair costs ten times as much; the rounding, ~1e-16 m at leg lengths, is far under the margins that
    matter, and may put a distance a rounding error below 0: see :func:`_root`). Centres by points:
    the reductions over the centres then run along the rows, at half the cost of along the columns."""
    right = np.empty((len(centres), 5))
    right[:, :3], right[:, 3], right[:, 4] = -2.0 * centres, 1.0, np.einsum("ij,ij->i", centres, centres)
    left = np.empty((5, len(points)))
    left[:3], left[3], left[4] = points.T, np.einsum("ij,ij->i", points, points), 1.0
    return right @ left


REACH_SEARCH_RESOLUTION = 1e-4
"""Width, metres, to which the largest feasible value is bracketed: a tenth of the millimetre the
messages floor it to."""
_REACH_SEARCH_CAP = 60


def _largest_feasible(make, low: float, high: float) -> float | None:
    """Largest value in [low, high] for which ``make(value)`` (a reach margin, metres, falling as
    the value grows) is non-negative, to :data:`REACH_SEARCH_RESOLUTION` from below; None when
    not even ``low`` is.

    The margin is nearly linear in the step and the stance height, so that false position
    (Illinois: the end that stays has its margin halved) brackets the root in a handful of
    margins where bisection needs 14: an infeasible hypothesis costs a few feasible ones, not 50."""
    low_margin = make(low)
    if low_margin < 0:
        return None
    high_margin = make(high)
    if high_margin >= 0:
        return high
    kept = 0  # which end stayed last: -1 low, +1 high
    for _ in range(_REACH_SEARCH_CAP):
        if high - low <= REACH_SEARCH_RESOLUTION:
            break
        guess = high - high_margin * (high - low) / (high_margin - low_margin)
        guess = min(max(guess, low + 0.25 * REACH_SEARCH_RESOLUTION), high - 0.25 * REACH_SEARCH_RESOLUTION)
        margin = make(guess)
        if margin >= 0:
            low, low_margin = guess, margin
            high_margin = 0.5 * high_margin if kept == 1 else high_margin
            kept = 1
        else:
            high, high_margin = guess, margin
            low_margin = 0.5 * low_margin if kept == -1 else low_margin
            kept = -1
    return low


def retarget(database: Database, skeleton: Skeleton, hypotheses: Hypotheses,
             walks: WalkPool | None = None, speed_profile: AverageSpeedProfile | None = None,
             placement: str = "segments", check_reach: bool = True, blend: int = DEFAULT_BLEND,
             bandwidths: dict[str, float] | None = None, fore_aft: bool = False) -> Retargeted:
    """A new walk for ``skeleton`` under ``hypotheses``.

    Parameters
    ----------
    database : Database
    skeleton : Skeleton
    hypotheses : Hypotheses
    walks, speed_profile : optional
        A pool of some of the database's walks and its ASP (leave-one-subject-out validation).
    placement : {"segments", "cycle"}
        How the ASP places the ankle along the curve (see :meth:`Retargeted.phases_at`).
    check_reach : bool
        Apply the space constraint (step 4): the pelvis lowered about the double supports where the
        ankles would be beyond reach, an error where even :data:`MAX_DROP` of the leg leaves them there.
        False: the loop as blended and corrected, whatever the reach.
    blend : int
        Walks blended per axis: 1 is the paper's nearest walk; k > 1 a kernel blend of the k nearest
        in the axis's parameter (default :data:`DEFAULT_BLEND`).
    bandwidths : dict of axis to float, optional
        Kernel bandwidths (leg lengths) replacing :data:`BANDWIDTHS` for some axes (their choice by
        leave-one-subject-out: :func:`gaitexport.studies.validate.bandwidth_search`).
    fore_aft : bool
        Place the loop fore and aft and set its point 2's phase from the speed (step 3,
        :mod:`~gaitexport.method.foreaft`; fitted over ``walks``). False (the default): as the x walks'
        blend has them.

    Raises
    ------
    HypothesisError
        Hypotheses that are not positive, or that put the ankle beyond the leg's reach (the
        message names the largest feasible value).
    """
    hypotheses.check()
    check_blend(blend)
    if hypotheses.step < MIN_STEP_RATIO * skeleton.leg_length:
        raise HypothesisError("-", "step", f"{hypotheses.step / CM:.2f} cm is shorter than {MIN_STEP_RATIO:.0%} of "
                              f"the leg ({MIN_STEP_RATIO * skeleton.leg_length / CM:.1f} cm), the shortest step of a walk",
                              "give a longer step")
    walks = walks if walks is not None else database.pool
    profile = speed_profile if speed_profile is not None else database.speed_profile
    if hypotheses.stance_height is None:
        hypotheses = replace(hypotheses, stance_height=stance_height_of(skeleton))

    def build(step: float, height: float) -> Retargeted:
        resolved = hypotheses if (step, height) == (hypotheses.step, hypotheses.stance_height) else replace(
            hypotheses, step=step, stance_height=height)
        return _build(walks, skeleton, resolved, profile, placement, blend, {**BANDWIDTHS, **(bandwidths or {})},
                      fore_aft)

    result = build(hypotheses.step, hypotheses.stance_height)
    # before the speed: a step beyond reach is that first
    if check_reach and not _within_reach(result) and result.reach_margin < 0:
        lowered = _least_drop(result)
        if lowered is None:
            _unreachable(lambda step, height: _deepest_margin(build(step, height)), hypotheses, skeleton)
        result = lowered
    check_froude(result.speed, skeleton.leg_length)
    return result


def _build(walks: WalkPool, skeleton: Skeleton, hypotheses: Hypotheses, profile: AverageSpeedProfile,
           placement: str, blend: int, bandwidths: dict[str, float], fore_aft: bool = False) -> Retargeted:
    """Steps 1-3, 5 and 6 of the method for resolved hypotheses (the stance height given); ``fore_aft``:
    the loop placed fore and aft, and its point 2 timed, from the speed (:func:`_placed_forward`)."""
    leg = skeleton.leg_length
    x_choice, forward = remembered_axis(walks, "x", hypotheses, leg, blend, bandwidths,
                                         lambda indices, weights: _forward_axis(walks, indices, weights, leg))
    y_choice, lateral = remembered_axis(walks, "y", hypotheses, leg, blend, bandwidths,
                                         lambda indices, weights: _axis_blend(walks, 1, indices, weights, leg))
    z_choice, vertical = remembered_axis(walks, "z", hypotheses, leg, blend, bandwidths,
                                          lambda indices, weights: _axis_blend(walks, 2, indices, weights, leg))
    chosen_index = {"x": x_choice, "y": y_choice, "z": z_choice}
    chosen = ChosenWalks(walks, chosen_index, hypotheses, leg, blend)
    duration, speed, timing = timing_of(walks, hypotheses, leg, blend)
    # a loop whose x is one walk's (the paper's nearest walk, or a walk matched exactly) keeps its place
    model = fore_aft_model(walks) if fore_aft and len(x_choice[0]) > 1 else None
    middle = None
    if model is not None:
        forward, middle = _placed_forward(walks, x_choice, forward, leg, model, froude_number(speed, leg))
    loop, corrections = _corrected_loop(forward, lateral, vertical, hypotheses.step, hypotheses.spacing,
                                        hypotheses.stance_height, middle)
    right = HermiteLoop(loop.points * MIRROR_Y, loop.tangents * MIRROR_Y, loop.phases)
    return Retargeted(loop, right, duration, speed, replace(hypotheses, speed=speed), chosen, corrections, skeleton,
                      *forward[4].tolist(), timing.how, profile, placement, blend, speed_donors=timing.donors)


def _unreachable(margin, hypotheses: Hypotheses, skeleton: Skeleton) -> None:
    leg = skeleton.leg_length
    step = _largest_feasible(lambda s: margin(s, hypotheses.stance_height), 0.01 * leg, hypotheses.step)
    if step is not None:
        raise HypothesisError(
            "-", "step", f"{hypotheses.step / CM:.1f} cm takes the ankle beyond the leg's reach "
            f"({REACH_FRACTION} x (femur + tibia) from the hip, the pelvis lowered by up to {MAX_DROP:.0%} of the leg)",
            f"the largest feasible step with this stance and spacing is {math.floor(step / CM * 10) / 10:.1f} cm")
    height = _largest_feasible(lambda h: margin(0.01 * leg, h), 0.3 * leg, hypotheses.stance_height)
    advice = (f"the highest feasible stance is {math.floor(height / CM * 10) / 10:.1f} cm" if height is not None
              else "lower the stance or narrow the spacing")
    raise HypothesisError("-", "stance_height", f"{hypotheses.stance_height / CM:.1f} cm leaves the ankle "
                          "beyond the leg's reach at every step length", advice)


def default_step_spacing(database: Database, skeleton: Skeleton) -> tuple[float, float]:
    """Step and spacing for a skeleton when the user gives none: the mean step and spacing per unit
    of leg length over the database's walks, times the skeleton's leg (metres). (The mean, not the
    median: a median is one walk's own value, which the blend reproduces alone.)"""
    ratio = database.pool.ratio
    return float(np.mean(ratio["step"])) * skeleton.leg_length, float(np.mean(ratio["spacing"])) * skeleton.leg_length
