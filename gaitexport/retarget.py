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
4. Space constraint: at every instant of the timed cycle (400 of them), one pelvis orientation
   within its list and rotation limits must put both ankles within 0.999 (femur + tibia) of
   their hips (the pelvis drops and turns toward the swinging leg in real gait: measured walks
   reach up to 3 % beyond a fixed hip; both legs share the pelvis); an unreachable hypothesis
   is an error that names the largest feasible value for this skeleton.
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
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import HypothesisError
from .poulaine import MIRROR_Y, HermiteLoop, hermite_basis
from .skeleton import Skeleton
from .speed import AverageSpeedProfile
from .units import CM, GRAVITY

if TYPE_CHECKING:  # annotations only: the command line imports DEFAULT_BLEND without the database's weight
    from .walks import Database, Walk, WalkPool

__all__ = ["Hypotheses", "Retargeted", "ChosenWalks", "Timing", "retarget", "timing_of", "default_duration",
           "stance_height_of", "REACH_FRACTION", "DEFAULT_BLEND", "BANDWIDTHS"]

REACH_FRACTION = 0.999
"""The ankle must stay within this fraction of femur + tibia from the hip."""
DEFAULT_BLEND = 40
"""Walks blended per axis by default (the nearest in the axis's parameter, kernel-weighted). Measured by
``gaitexport validate --loso`` on the default database (79 walks, mean RMS): nearest walk 3.43 cm;
kernel blends of 10 and 40 walks 2.41 and 2.25 cm."""
BANDWIDTHS = {"x": 0.05, "y": 0.2, "z": 0.05}
"""Kernel bandwidths per axis (standard deviations, leg lengths) of the blend in each axis's own
parameter: step, spacing and stance height over the leg length. Chosen by leave-one-subject-out
on the default database (:func:`gaitexport.validate.bandwidth_search`)."""
PARAMETERS = {"x": "step", "y": "spacing", "z": "stance_height"}
"""The parameter that each axis's walks are chosen by (paper §3.3)."""
_SMALLEST_WEIGHT = 1e-4
"""Donors weighing less than this fraction of the nearest walk are left out."""
_EXACT = 1e-6
"""A walk whose parameter is within this (relative, or metres below 1 m) of the hypothesis is
reproduced as it is: ten times the resolution lengths are stored at (1e-7 m), so that a leg
length and its femur and tibia, each rounded, still match their own walk."""
_ARC_SAMPLES = 1000
"""Chords per segment of the arc-length table (4,000 per cycle)."""
_ARC_U = np.linspace(0.0, 1.0, _ARC_SAMPLES + 1)
_ARC_BASIS = hermite_basis(_ARC_U)
"""The cubic Hermite basis (h00, h10, h01, h11) at the table's parameters within a segment."""
MIN_STEP_RATIO = 0.05
"""The shortest step, as a fraction of the leg length (femur + tibia): shorter is shuffling in place."""
MAX_FROUDE = 1.0
"""The largest Froude number ``v^2 / (g leg)`` of a walk: beyond 1, gravity cannot hold the body on
its arc over the stance leg (the inverted pendulum's limit; Alexander 1989)."""
RUNNING_FROUDE = 0.5
"""Above this Froude number humans choose to run (walk-run transition near 0.5; Alexander 1989)."""


@dataclass(frozen=True)
class Hypotheses:
    """Locomotor hypotheses, SI units.

    Attributes
    ----------
    step : float
        Step length: the ankle's x extent over the cycle, metres.
    spacing : float
        Foot spacing: twice the ankle's lateral distance from the walking axis in support, metres.
    stance_height : float or None
        Pelvis-to-ankle height at the reference stance, metres (None: the target's rest stance).
    speed : float or None
        Walking speed, m/s.
    cadence : float or None
        Steps per minute (used when no speed is given).
    froude : float or None
        ``v^2 / (g leg)`` (used when neither speed nor cadence is given).
    """

    step: float
    spacing: float
    stance_height: float | None = None
    speed: float | None = None
    cadence: float | None = None
    froude: float | None = None

    def check(self) -> None:
        """Raise HypothesisError for values that cannot describe a walk."""
        for name in ("step", "spacing", "stance_height", "speed", "cadence", "froude"):
            value = getattr(self, name)
            if value is None:
                continue
            if not (math.isfinite(value) and (value > 0 or (name == "spacing" and value == 0))):
                unit = {"speed": " m/s", "cadence": " steps/min", "froude": ""}.get(name, " cm")
                shown = value / CM if unit == " cm" else value
                raise HypothesisError("-", name, f"{shown:g}{unit} is not a positive value",
                                      f"give a {name.replace('_', ' ')} greater than 0")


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
        ``step_scale``, ``spacing_shift_m``, ``stance_shift_m``.
    skeleton : Skeleton
        The target it was made for.
    double_support : list of (float, float)
        Phase intervals (of the left cycle) with both feet in support.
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
    double_support: list[tuple[float, float]]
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
        copy = replace(self, **changes)
        copy.derived.update((key, self.derived[key]) for key in ("arc", "segment_ends", "event_times") if key in self.derived)
        if "reach_margin" in self.__dict__:  # the cached property's value
            copy.__dict__["reach_margin"] = self.__dict__["reach_margin"]
        return copy

    def phases_at(self, time: np.ndarray) -> np.ndarray:
        """Phases of the left loop at the given times (s from point 1), by the ASP along the arc.

        ``placement == "cycle"`` (the paper): the fraction of the whole path covered at time ``t``
        is the ASP's integral at ``t / duration``. ``"segments"``: the same within each segment
        between characteristic points, which the ankle passes at the x walk's phases (so that it
        is at point 2 when that walk was, and so on)."""
        cycles, within = np.divmod(np.asarray(time, float) / self.duration, 1.0)
        return cycles + self._phases_within(within, self.speed_profile.distance(within))

    def _phases_within(self, within: np.ndarray, covered: np.ndarray) -> np.ndarray:
        """(n,) phases of the left loop at (n,) fractions of the cycle in [0, 1), given the ASP's
        fractions of the path covered at them (:meth:`AverageSpeedProfile.distance`)."""
        phase_grid, distance = self._arc
        if self.placement == "segments":
            inner, profile_start, profile_width, arc_start, arc_width = self._segment_ends
            segment = np.searchsorted(inner, within, side="right")  # 0 to 3 (3 for NaN)
            covered = arc_start[segment] + (covered - profile_start[segment]) / profile_width[segment] * arc_width[segment]
        return np.interp(covered, distance, phase_grid)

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


def _choose(values: np.ndarray, wanted: float, blend: int, bandwidth: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights of the walks for one axis, in its own parameter.

    Parameters
    ----------
    values : (n_walks,) float array
        The walks' parameter on this axis over their leg length (step, spacing or stance height).
    wanted : float
        The hypothesis's, over the target's leg length.
    blend : int
        1: the nearest walk (the paper). k > 1: the k nearest, weighted by a Gaussian kernel of
        ``bandwidth`` (leg lengths) in that parameter, relative to the nearest (so that a hypothesis
        beyond every walk takes the nearest ones rather than none); a walk whose parameter equals
        the hypothesis is reproduced as it is.
    bandwidth : float
        The kernel's standard deviation, leg lengths (:data:`BANDWIDTHS`).
    """
    distance = np.abs(values - wanted)
    order = _nearest(distance, blend)
    if blend == 1:
        return order, np.ones(1)
    nearest = distance[order]
    if nearest[0] <= _EXACT * max(abs(wanted), 1.0):
        return order[:1], np.ones(1)
    weights = np.exp(-0.5 * (nearest**2 - nearest[0] ** 2) / bandwidth**2)
    keep = weights >= _SMALLEST_WEIGHT * weights[0]
    return order[keep], weights[keep] / weights[keep].sum()


def _nearest(distance: np.ndarray, count: int) -> np.ndarray:
    """Positions of the ``count`` smallest distances, nearest first, ties in position order (as a
    stable sort of all of them), in linear time: only the candidates up to the count-th are sorted."""
    if count >= len(distance):
        return np.argsort(distance, kind="stable")
    candidates = np.flatnonzero(distance <= np.partition(distance, count - 1)[count - 1])
    return candidates[np.argsort(distance[candidates], kind="stable")][:count]


def donors_of(walks: WalkPool, indices: np.ndarray, weights: np.ndarray) -> dict[str, Any]:
    """The donors of an axis as the record states them: ``donors`` (walk, subject, stance class,
    weight; heaviest first) and ``effective_donors`` (1 / sum of squared weights)."""
    order = np.argsort(-weights, kind="stable")
    labels = walks.labels(indices)
    donors = [{"walk": labels[k][0], "subject": labels[k][1], "stance_class": labels[k][2], "weight": float(weights[k])}
              for k in order]
    return {"donors": donors, "effective_donors": float(1.0 / np.sum(weights**2))}


def _axis_blend(walks: WalkPool, axis: int, indices: np.ndarray, weights: np.ndarray,
                leg: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis of the blended loop scaled to the leg: the weighted sum of its donors' left-side
    templates, (4,) points (metres) and (4,) tangents (metres per cycle)."""
    donor_points, donor_tangents, _ = walks.models(indices)
    return leg * (weights @ donor_points[:, :, axis]), leg * (weights @ donor_tangents[:, :, axis])


def _forward_axis(walks: WalkPool, indices: np.ndarray, weights: np.ndarray,
                  leg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """What the x axis's donors give the blended loop: x's (4,) points (metres) and (4,)
    tangents (metres per cycle) before the step's scaling, the (4,) phases (the donors' blended), and
    the curve's x extent (metres, exact: :meth:`HermiteLoop.extent`)."""
    points, tangents = _axis_blend(walks, 0, indices, weights, leg)
    phases = weights @ walks.models(indices)[2]
    low, high = HermiteLoop(np.c_[points, np.zeros((4, 2))], np.c_[tangents, np.zeros((4, 2))], phases).extent(0)
    return points, tangents, phases, high - low


def _corrected_loop(forward: tuple[np.ndarray, np.ndarray, np.ndarray, float],
                    lateral: tuple[np.ndarray, np.ndarray], vertical: tuple[np.ndarray, np.ndarray],
                    step: float, spacing: float, height: float) -> tuple[HermiteLoop, dict[str, float]]:
    """The blended loop, corrected (step 3): x (:func:`_forward_axis`) scaled so that its extent is the
    step, y and z (:func:`_axis_blend`) shifted so that the spacing and the stance height at point 3
    are the hypothesis's (metres); and the ``step_scale``, ``spacing_shift_m`` and ``stance_shift_m``."""
    forward_points, forward_tangents, phases, extent = forward
    if extent <= 0:
        raise HypothesisError("database", "step", "the chosen x walk has no forward extent", "rebuild the database")
    scale = step / extent
    spacing_shift = 0.5 * spacing - lateral[0][2]
    stance_shift = -height - vertical[0][2]
    points = np.empty((4, 3))
    points[:, 0], points[:, 1], points[:, 2] = forward_points * scale, lateral[0] + spacing_shift, vertical[0] + stance_shift
    tangents = np.empty((4, 3))
    tangents[:, 0], tangents[:, 1], tangents[:, 2] = forward_tangents * scale, lateral[1], vertical[1]
    corrections = {"step_scale": scale, "spacing_shift_m": spacing_shift, "stance_shift_m": stance_shift}
    return HermiteLoop(points, tangents, phases), corrections


def _hip_positions(skeleton: Skeleton, steps: int = 9) -> np.ndarray:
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


def _reach_margin(walk: Retargeted, samples: int = REACH_SAMPLES) -> float:
    """Smallest reach margin over the cycle, metres: at each instant, the best pelvis orientation
    (within its list and rotation limits) for both ankles at once; for that orientation, the
    smaller of the two legs' margins (0.999 (femur + tibia) minus the hip-ankle distance). The
    instants are ``samples`` (even) fractions of the cycle: the right ankle's, half a cycle later,
    are the left's turned by half of them."""
    skeleton = walk.skeleton
    profile = walk.speed_profile
    fractions = np.arange(samples) / samples
    phases = np.mod(walk._phases_within(fractions, _uniform_distance(
        profile.basis, tuple(profile.coefficients.tolist()), samples)), 1.0)
    left = walk.loop_left.evaluate(phases)
    right = np.concatenate([left[samples // 2:], left[:samples // 2]]) * MIRROR_Y  # the right loop's, as exactly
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


@dataclass(frozen=True)
class Timing:
    """How a retargeted walk's duration and speed were set.

    Attributes
    ----------
    how : str
        In words, naming the walks the speed came from.
    donors : list of dict
        The walks with measured timing that gave the speed (``walk``, ``subject``, ``stance_class``,
        ``weight``), or that gave the stride per step when the speed or cadence was given.
    froude : float
        The speed's Froude number ``v^2 / (g leg)``.
    """

    how: str
    donors: list[dict[str, Any]]
    froude: float


def _stride_per_step(walks: WalkPool, step: float, leg: float, blend: int) -> tuple[float, list[dict[str, Any]]]:
    """Distance travelled per cycle over the step, from the measured walks nearest in step (the x axis's
    kernel), and those walks (the pool keeps the last one, list and all: a validation asks twice per
    walk; copy the list before handing it on)."""
    def make() -> tuple[float, list[dict[str, Any]]]:
        timed = walks.timed
        indices, weights = _axis_choice(timed, "x", step, leg, blend)
        ratio = float(weights @ (timed.speed[indices] * timed.duration[indices] / timed.step[indices]))
        return ratio, donors_of(timed, indices, weights)["donors"]

    return walks.remembered("stride", (step, leg, blend), make)


def default_duration(walks: WalkPool, leg: float, stance_height: float, blend: int = DEFAULT_BLEND) -> Timing:
    """The cycle duration of a target given no speed, cadence nor Froude number: dynamic similarity.

    Dynamically similar walks (equal Froude numbers) have equal dimensionless cycle durations
    ``T sqrt(g / leg)``; that of the target is the kernel-weighted mean over the walks with measured
    timing, stance-matched (the z axis's weights: stance height over leg length, bandwidth
    :data:`BANDWIDTHS` ``["z"]``). The speed follows from the step: distance per cycle over this
    duration, so that a shorter step than the donors' walks slower rather than faster in cadence.

    Parameters
    ----------
    walks : WalkPool
    leg, stance_height : float
        The target's femur + tibia and stance height, metres.
    blend : int
        Walks blended (1: the nearest in stance only).

    Returns
    -------
    Timing
        ``froude`` holds the dimensionless duration here; :func:`timing_of` replaces it by the
        Froude number of the resulting speed. (The timed pool keeps the last one: a sweep asks the
        same of every hypothesis.)
    """
    similar = _kept_duration(walks, leg, stance_height, blend)
    return replace(similar, donors=[dict(donor) for donor in similar.donors])


def _kept_duration(walks: WalkPool, leg: float, stance_height: float, blend: int) -> Timing:
    """:func:`default_duration` as the pool of the walks with measured timing keeps it (its donors
    the kept list: copy it before handing it on)."""
    timed = walks.timed
    if not len(timed):
        raise HypothesisError("database", "timing", "no walk with measured timing",
                              "give --speed, or a database with overground or treadmill walks")
    return timed.remembered("duration", (leg, stance_height, blend),
                            lambda: _similar_duration(timed, leg, stance_height, blend))


def _similar_duration(timed: WalkPool, leg: float, stance_height: float, blend: int) -> Timing:
    """:func:`default_duration` from the pool of the walks with measured timing (not empty)."""
    indices, weights = _axis_choice(timed, "z", stance_height, leg, blend)
    tau = float(weights @ (timed.duration[indices] * np.sqrt(GRAVITY / timed.leg_length[indices])))
    donors = donors_of(timed, indices, weights)
    named = ", ".join(f"{d['walk']} {d['weight']:.2f}" for d in donors["donors"][:5])
    more = len(donors["donors"]) - 5
    how = (f"dynamic similarity, stance-matched: cycle duration {tau:.3f} sqrt(leg / g), the weighted mean of "
           f"{len(donors['donors'])} walks with measured timing ({named}{f' and {more} more' if more > 0 else ''}; "
           f"{donors['effective_donors']:.1f} effective)")
    return Timing(how, donors["donors"], tau)


def timing_of(walks: WalkPool, hypotheses: Hypotheses, leg: float, blend: int = DEFAULT_BLEND) -> tuple[float, float, Timing]:
    """Step 5 alone, as :func:`retarget` does it: the duration (s), speed (m/s) and how, for
    hypotheses whose stance height is given, on a leg (metres), from a pool's walks with measured
    timing; speed = distance travelled per cycle / duration (the validation's default speed of a
    walk, without the loop it does not need)."""
    stride_per_step, kept_donors = _stride_per_step(walks, hypotheses.step, leg, blend)
    stride = stride_per_step * hypotheses.step
    if hypotheses.cadence is None and hypotheses.speed is None and hypotheses.froude is None:
        similar = _kept_duration(walks, leg, hypotheses.stance_height, blend)
        duration = similar.froude * math.sqrt(leg / GRAVITY)
        speed = stride / duration
        return duration, speed, Timing(similar.how, [dict(donor) for donor in similar.donors], froude_number(speed, leg))
    stride_donors = [dict(donor) for donor in kept_donors]
    if hypotheses.cadence is not None and hypotheses.speed is None:
        duration = 120.0 / hypotheses.cadence
        timing = Timing("cadence hypothesis; stride from the measured walks nearest in step", stride_donors,
                        froude_number(stride / duration, leg))
        return duration, stride / duration, timing
    if hypotheses.speed is not None:
        speed, timing = hypotheses.speed, Timing("speed hypothesis", stride_donors, froude_number(hypotheses.speed, leg))
    else:
        speed = math.sqrt(hypotheses.froude * GRAVITY * leg)
        timing = Timing("Froude number hypothesis", stride_donors, hypotheses.froude)
    return stride / speed, speed, timing


_SUPPORT_SAMPLES = 1000
"""Phases per cycle at which the double-support intervals are found (a resolution of 0.1 %)."""


def _double_support(walk: Walk) -> list[tuple[float, float]]:
    """Phase intervals with both feet in support, for the x walk's foot strike and foot off."""
    return list(_support_intervals(walk.record["parameters"]["foot_strike_phase"],
                                   walk.record["parameters"]["foot_off_phase"]))


@lru_cache(maxsize=4096)
def _support_intervals(strike: float, off: float) -> tuple[tuple[float, float], ...]:
    def support(shift: float) -> np.ndarray:
        phase = np.mod(np.linspace(0.0, 1.0, _SUPPORT_SAMPLES, endpoint=False) - shift, 1.0)
        return (phase >= strike) & (phase < off) if strike < off else (phase >= strike) | (phase < off)

    both = support(0.0) & support(0.5)
    edges = np.flatnonzero(np.diff(np.r_[0, both.astype(int), 0]))
    return tuple((a / _SUPPORT_SAMPLES, b / _SUPPORT_SAMPLES) for a, b in zip(edges[::2], edges[1::2]))


def retarget(database: Database, skeleton: Skeleton, hypotheses: Hypotheses,
             walks: WalkPool | None = None, speed_profile: AverageSpeedProfile | None = None,
             placement: str = "segments", check_reach: bool = True, blend: int = DEFAULT_BLEND,
             bandwidths: dict[str, float] | None = None) -> Retargeted:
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
        Apply the space constraint (the validation, which compares curves, does not).
    blend : int
        Walks blended per axis: 1 is the paper's nearest walk; k > 1 a kernel blend of the k nearest
        in the axis's parameter (default :data:`DEFAULT_BLEND`).
    bandwidths : dict of axis to float, optional
        Kernel bandwidths (leg lengths) replacing :data:`BANDWIDTHS` for some axes (their choice by
        leave-one-subject-out: :func:`gaitexport.validate.bandwidth_search`).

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
        return _build(walks, skeleton, resolved, profile, placement, blend, {**BANDWIDTHS, **(bandwidths or {})})

    result = build(hypotheses.step, hypotheses.stance_height)
    _check_froude(result.speed, skeleton.leg_length)
    if check_reach and result.reach_margin < 0:
        _unreachable(lambda step, height: build(step, height).reach_margin, hypotheses, skeleton)
    return result


def check_blend(blend: int) -> None:
    """Raise HypothesisError for a number of walks to blend that is not a whole number of 1 or more."""
    if not (isinstance(blend, int) and blend >= 1):
        raise HypothesisError("-", "blend", f"{blend} is not a number of walks", "give 1 or more")


def froude_number(speed: float, leg: float) -> float:
    """``v^2 / (g leg)`` of a walk at ``speed`` (m/s) on legs of ``leg`` (femur + tibia, metres)."""
    return speed**2 / (GRAVITY * leg)


def _check_froude(speed: float, leg: float) -> None:
    """Raise HypothesisError for a speed no walk can reach on this leg (Froude number beyond 1)."""
    froude = froude_number(speed, leg)
    if not froude <= MAX_FROUDE:
        raise HypothesisError("-", "speed", f"{speed:.2f} m/s on a {leg / CM:.1f} cm leg is a Froude number of "
                              f"{froude:.2f}, beyond walking (at most {MAX_FROUDE:g}; humans run above {RUNNING_FROUDE:g})",
                              f"give a speed of at most {math.sqrt(MAX_FROUDE * GRAVITY * leg):.2f} m/s")


def _axis_choice(walks: WalkPool, axis: str, wanted: float, leg: float, blend: int,
                 bandwidth: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights of an axis's walks for a hypothesis value (metres) on a leg (metres), with the
    axis's bandwidth (leg lengths; default :data:`BANDWIDTHS`)."""
    return _choose(walks.ratio[PARAMETERS[axis]], wanted / leg, blend,
                   BANDWIDTHS[axis] if bandwidth is None else bandwidth)


def _chosen_record(walks: WalkPool, indices: np.ndarray, weights: np.ndarray, wanted: float, leg: float,
                   parameter: str, blend: int) -> dict[str, Any]:
    """An axis's record: the nearest walk (the paper's choice), its distance, and every donor."""
    walk = walks[indices[0]]
    value = getattr(walk, parameter) * leg / walk.leg_length
    chosen = {"walk": walk.id, "subject": walk.subject, "side": walk.side, "stance_class": walk.record["stance_class"],
              "distance_m": float(abs(value - wanted)), "value_m": float(value)}
    if blend > 1:
        chosen["blend"] = [{"walk": label[0], "weight": float(w)} for label, w in zip(walks.labels(indices), weights)]
    return {**chosen, **donors_of(walks, indices, weights)}


class ChosenWalks(Mapping):
    """Per axis (x, y, z, :data:`PARAMETERS`), the record of the walks chosen for it
    (:func:`_chosen_record`: the nearest walk, its distance, the blend and the donors), each made on
    first use: a sweep's row needs only the nearest walks' ids (:meth:`nearest`), the assets' record
    every field.

    Parameters
    ----------
    walks : WalkPool
        The pool the walks were chosen from.
    choices : dict of str to ((k,) int array, (k,) float array)
        Per axis, the positions in ``walks`` of its walks, nearest first, and their weights.
    hypotheses : Hypotheses
        Resolved (the stance height given), metres.
    leg : float
        The target's femur + tibia, metres.
    blend : int
        Walks blended per axis.
    """

    def __init__(self, walks: WalkPool, choices: dict[str, tuple[np.ndarray, np.ndarray]], hypotheses: Hypotheses,
                 leg: float, blend: int) -> None:
        self.choices, self._walks, self._hypotheses, self._leg, self._blend = choices, walks, hypotheses, leg, blend
        self._records: dict[str, dict[str, Any]] = {}

    def __getitem__(self, axis: str) -> dict[str, Any]:
        if axis not in self._records:
            indices, weights = self.choices[axis]
            parameter = PARAMETERS[axis]
            self._records[axis] = _chosen_record(self._walks, indices, weights, getattr(self._hypotheses, parameter),
                                                 self._leg, parameter, self._blend)
        return self._records[axis]

    def __iter__(self) -> Iterator[str]:
        return iter(self.choices)

    def __len__(self) -> int:
        return len(self.choices)

    @property
    def pool(self) -> WalkPool:
        """The pool the walks were chosen from (the positions of :attr:`choices` are its rows)."""
        return self._walks

    def nearest(self, axis: str) -> str:
        """The id of an axis's nearest walk (``self[axis]["walk"]``), without making its record."""
        return self._walks.labels(self.choices[axis][0][:1])[0][0]


_KEPT_AXES = {"x": 1, "y": 64, "z": 1}
"""Hypotheses per axis whose donors a pool keeps: a sweep's grid goes step by step (one x, one z),
through its spacings (up to 64 of them) in each."""


def _remembered_axis(walks: WalkPool, axis: str, hypotheses: Hypotheses, leg: float, blend: int,
                     bandwidths: dict[str, float], blended: Callable[[np.ndarray, np.ndarray], Any]) -> tuple[Any, Any]:
    """An axis's donors (:func:`_axis_choice`: (k,) positions, (k,) weights) and ``blended(positions,
    weights)``, kept by the pool per axis (read-only, :data:`_KEPT_AXES`): a sweep's hypotheses of one
    step share the x axis's, those of one spacing the y axis's, those of one stance height the z axis's."""
    wanted = getattr(hypotheses, PARAMETERS[axis])

    def make() -> tuple[Any, Any]:
        choice = _axis_choice(walks, axis, wanted, leg, blend, bandwidths[axis])
        made = blended(*choice)
        for array in (*choice, *(part for part in made if isinstance(part, np.ndarray))):
            array.setflags(write=False)
        return choice, made

    return walks.remembered(f"axis_{axis}", (wanted, leg, blend, bandwidths[axis]), make, _KEPT_AXES[axis])


def _build(walks: WalkPool, skeleton: Skeleton, hypotheses: Hypotheses, profile: AverageSpeedProfile,
           placement: str, blend: int, bandwidths: dict[str, float]) -> Retargeted:
    """Steps 1-3, 5 and 6 of the method for resolved hypotheses (the stance height given)."""
    leg = skeleton.leg_length
    x_choice, forward = _remembered_axis(walks, "x", hypotheses, leg, blend, bandwidths,
                                         lambda indices, weights: _forward_axis(walks, indices, weights, leg))
    y_choice, lateral = _remembered_axis(walks, "y", hypotheses, leg, blend, bandwidths,
                                         lambda indices, weights: _axis_blend(walks, 1, indices, weights, leg))
    z_choice, vertical = _remembered_axis(walks, "z", hypotheses, leg, blend, bandwidths,
                                          lambda indices, weights: _axis_blend(walks, 2, indices, weights, leg))
    chosen_index = {"x": x_choice, "y": y_choice, "z": z_choice}
    chosen = ChosenWalks(walks, chosen_index, hypotheses, leg, blend)
    x_walk = walks[x_choice[0][0]]
    loop, corrections = _corrected_loop(forward, lateral, vertical, hypotheses.step, hypotheses.spacing,
                                        hypotheses.stance_height)
    duration, speed, timing = timing_of(walks, hypotheses, leg, blend)
    right = HermiteLoop(loop.points * MIRROR_Y, loop.tangents * MIRROR_Y, loop.phases)
    return Retargeted(loop, right, duration, speed, replace(hypotheses, speed=speed), chosen, corrections, skeleton,
                      _double_support(x_walk), timing.how, profile, placement, blend, speed_donors=timing.donors)


def _unreachable(margin, hypotheses: Hypotheses, skeleton: Skeleton) -> None:
    leg = skeleton.leg_length
    step = _largest_feasible(lambda s: margin(s, hypotheses.stance_height), 0.01 * leg, hypotheses.step)
    if step is not None:
        raise HypothesisError(
            "-", "step", f"{hypotheses.step / CM:.1f} cm takes the ankle beyond the leg's reach "
            f"({REACH_FRACTION} x (femur + tibia) from the hip)",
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
