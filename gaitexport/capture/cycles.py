"""Gait cycles and their poulaines from a trial's joint centres.

Steps, per trial:

1. Fill gaps up to ``max_gap`` seconds (cubic spline through the seen samples); longer gaps stay
   NaN and every cycle touching one is rejected with the reason.
2. The vertical: the lab axis along which the pelvis centre stands above the ankles.
3. The walking direction: the pelvis's horizontal travel over the trial; on a treadmill (the pelvis
   travels at under 0.15 m/s) the horizontal axis along which the ankles move most relative to
   the pelvis, pointing the way they move during the (longer) support phase's opposite.
4. Per side, the ankle relative to the pelvis centre: its forward coordinate rises during swing
   from its minimum (point 4, near foot off) to its maximum (point 2, near foot strike). Point 1,
   the start of a cycle (paper §3.2), is the highest ankle position of each swing; a cycle runs
   from one point 1 to the next of the same side. In a trial where no side has two points 1 (the
   HDM05 two-step clips: one swing per foot), a side's cycle is the one full period of its ankle's
   loop relative to the pelvis, wherever it starts, rotated to begin at point 1, its small missing
   part bridged or its opening spread, or rejected (:func:`_loop_cycle_joints`).
5. Per cycle: the frame (x along the pelvis's travel over the cycle, z up, y left), the turn
   check (heading change of the pelvis's path over the ground between the cycle's ends, at the
   same phase of the gait; the line of the hips on a treadmill: :func:`_heading_change`), the
   left-right segment asymmetry (recorded, warned of over 5 %, the trial refused over 10 %:
   :data:`MAX_ASYMMETRY`), the facing check (the
   paper's x axis is both the direction of travel and the normal of the pelvis's frontal plane:
   the line of the hips may turn from the frame's y axis only within the chain's pelvis rotation
   limits), the poulaine, the speed, the events, the reference stance, and the side's sagittal
   angles from the joint centres and the trial's other points (:mod:`gaitexport.capture.angles`).

A one-stride table (:attr:`Trial.stride_side`: a measured stride of one side from foot strike to foot
strike, as the predictcpgait tables are) gives that side's one cycle, rotated to start at point 1
(:func:`_stride_span`).

The file's gait events (``EVENT`` group) are attached to the cycles they fall in; without them,
foot strike and foot off are detected from the heel and toe points as Zeni et al. (2008) do, else
estimated at points 2 and 4 (:func:`_detected_events`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import find_peaks

from ..errors import CaptureError
from ..model.chain import DEFAULT_LIMITS_DEG, sagittal_angles
from ..model.poulaine import characteristic_points
from ..model.rotations import unit_vector
from ..units import MM
from .angles import centre_angles
from .trial import Trial, check_positions

__all__ = ["Cycle", "Rejection", "extract_cycles", "fill_gaps", "swing_peaks", "MAX_STRIDE_GAP", "MAX_GAP_S",
           "MAX_CYCLE_OPENING",
           "MAX_HEADING_CHANGE_DEG", "MAX_ASYMMETRY", "WARN_ASYMMETRY"]

MAX_GAP_S = 0.1
"""Longest gap filled by interpolation, seconds; cycles touching a longer one are rejected."""
MAX_HEADING_CHANGE_DEG = 7.0
"""Largest change of walking direction over a cycle for it to count as straight walking, degrees.

A walk turning by an angle over a cycle has its ankle loop's start rotated by that angle against its
end, relative to the pelvis: the ankle at point 1 (0.279 m from the pelvis, the median over the 146
cycles of the default database's captures) moves sideways by the angle times that distance. 7 degrees
is where that equals the 3.5 cm the database accepts as a loop's opening (:data:`MAX_LOOP_GAP`). The
captures agree: the cycles turning less than 6 degrees are open sideways by 0.9-1.0 cm (median), those
turning 6-9 degrees by 2.5 cm. Straight walks turn 1.4 degrees over a cycle (median; at most 7.9, the
95th percentile 5.0: 57 cycles of the biomechZoo, gaitalytics and OpenSim adults and children), the
KU Leuven children on their straight walkway 2.0 (at most 11.3), HDM05's sneaking clips 9.5 (0.6-16.4),
biomechZoo's turning trials 17-48 over the turning cycles. The limit was 10 degrees, a round figure."""
EDGE_PEAK = 0.01
"""Height (m) by which point 1 of a swing cut by the data's edge must stand above the rest of it."""
HEADING_WINDOW_S = 0.1
"""Span (s) over which the pelvis's travel gives its direction at a cycle's ends."""
MAX_ASYMMETRY = 0.10
"""Relative left-right difference of a segment's length (femur or tibia, over the shorter side) over
which a trial is refused: its joint centres are not a person's (a marker swapped between sides or
segments, a wrong label). The 28 subjects of the default database differ by at most 4.8 % (95th
percentile 3.5 %, median 0.8 %, over 92 trial segments); a person's leg length discrepancy is
clinically notable from about 2 cm, 3 % of a leg."""
WARN_ASYMMETRY = 0.05
"""Relative left-right difference of a segment's length over which the cycles carry a warning (just
over the worst of the default database's subjects)."""
MAX_LOOP_GAP = 0.035
"""Largest opening (m) of an ankle loop spread over it (see :func:`_loop_cycle_joints`)."""
MAX_STRIDE_GAP = 0.065
"""Largest opening (m) at foot strike of a one-stride table (:func:`_stride_span`): how far a measured
stride's ankle, relative to the pelvis, may land from where it started, calibrated on the marker walks
whose consecutive strides are measured. Between consecutive foot strikes of a side the ankle lands
1.9 cm (median) from where the stride started, over 60 stride pairs of the default database's marker
captures: the biomechZoo and gaitalytics walkers 1.1-1.6 (at most 2.6), the KU Leuven children with
cerebral palsy (the predictcpgait child's population) 2.5 cm, 6.5 at their 90th percentile (the
percentile :data:`MAX_LOOP_GAP` is set at), 10.8 at worst. The predictcpgait strides open by 2.7-11.7
cm at foot strike: the two at 11.6 and 11.7 cm are beyond any measured stride, the other five (2.7-5.2) within
the children's own variation from one stride to the next."""
MAX_CYCLE_OPENING = 0.15
"""Largest distance (m) between a cycle's first and last ankle positions relative to the pelvis (the same
phase: point 1). A swing whose height stays within a few millimetres of its top for a quarter of a second
(the stiff, dragging swings of some children with cerebral palsy) can put point 1 anywhere in it: bcn_cp2's
trial 08 has one at frame 387 instead of about 360, which makes two cycles of 1.32 and 0.96 s open by 24.7
and 25.3 cm. Every other cycle of the default database's captures is open by at most 12.4 cm (median 2.0,
95th percentile 8.1, over 134 cycles)."""
MAX_BRIDGE_S = 0.05
"""Longest part (s) missing from an ankle loop that is bridged (see :func:`_loop_cycle_joints`)."""
TREADMILL_SPEED = 0.15
"""Pelvis travel speed (m/s) under which a trial is taken as treadmill walking."""
MIN_TREADMILL_SAMPLES = 3
"""The fewest samples of each ankle seen with the pelvis that give a treadmill's walking direction."""


@dataclass
class Rejection:
    """A gait cycle (or a whole file) left out of the database, and why."""

    source: Path
    reason: str
    side: str | None = None
    frames: tuple[int, int] | None = None


@dataclass
class Cycle:
    """One gait cycle of one side: the poulaine and what was measured with it.

    Attributes
    ----------
    source : Path
    subject : str
    side : {"left", "right"}
    frames : (int, int)
        First and last sample of the cycle in the file's frame numbering.
    time : (n_samples,) float array, seconds from point 1
    poulaine : (n_samples, 3) float array, metres
        Ankle centre relative to the pelvis centre, x forward, y left, z up. The last sample is
        the next cycle's point 1.
    points : (4,) int array
        Sample indices of the characteristic points 1-4 (point 1 is 0).
    hip_knee_ankle : (3, 3) float array, metres
        Hip, knee and ankle centres of this side at point 3, same frame.
    speed : float
        Walking speed, m/s.
    femur, tibia : float
        This side's segment lengths over the trial (median), metres.
    foot_strike, foot_off : float
        Phases in [0, 1) of the cycle.
    events_from_file : bool
        Whether foot strike and foot off came from the file (else points 2 and 4).
    treadmill : bool
    heading_change : float
        Change of walking direction over the cycle, radians.
    timing : dict of str to str
        ``how``: ``"measured"`` or ``"nominal"``; ``speed_from``: what the speed was measured from
        (:func:`_speed`).
    filled_gaps : int
        Number of gaps filled by interpolation within the cycle (per joint, bridged loops included).
    methods : dict of str to str
        How the joint centres were found.
    asymmetry : dict of str to float
        ``femur`` and ``tibia``: the difference between the trial's left and right segment lengths
        over the shorter one (0.156 for 52 vs 45 cm).
    warnings : list of str
        What the cycle was kept despite (a left-right asymmetry over :data:`MAX_ASYMMETRY`).
    samples : (n_samples,) float array
        The trial's sample each of the cycle's samples is (a periodic table's, modulo its period; a
        rotated loop's in its order), NaN where a loop was bridged: where the file's own angles are read.
    centre_angles : dict of str to (n_samples,) float arrays
        The side's sagittal angles measured from the joint centres and the trial's other points in the
        cycle's frame (:func:`gaitexport.capture.angles.centre_angles`), radians.
    """

    source: Path
    subject: str
    side: str
    frames: tuple[int, int]
    time: np.ndarray
    poulaine: np.ndarray
    points: np.ndarray
    hip_knee_ankle: np.ndarray
    speed: float
    femur: float
    tibia: float
    foot_strike: float
    foot_off: float
    events_from_file: bool
    treadmill: bool
    heading_change: float
    timing: dict[str, str] = field(default_factory=dict)
    filled_gaps: int = 0
    methods: dict[str, str] = field(default_factory=dict)
    anthropometrics: dict[str, float] = field(default_factory=dict)
    asymmetry: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    samples: np.ndarray = field(default_factory=lambda: np.zeros(0))
    centre_angles: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Cycle duration, seconds."""
        return float(self.time[-1])

    @property
    def stance_angles(self) -> tuple[float, float]:
        """Hip and knee angles at the reference stance (point 3), radians, paper conventions."""
        hip, knee, ankle = self.hip_knee_ankle
        hip_angle, knee_angle = sagittal_angles(hip, knee, ankle)
        return float(hip_angle), float(knee_angle)


def _nan_runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in a boolean array."""
    edges = np.flatnonzero(np.diff(np.r_[0, missing.astype(np.int8), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def fill_gaps(samples: np.ndarray, max_samples: int) -> tuple[np.ndarray, int]:
    """Fill the interior NaN runs of at most ``max_samples`` samples by a cubic spline.

    Parameters
    ----------
    samples : (n_frames, 3) float array
    max_samples : int

    Returns
    -------
    filled : (n_frames, 3) float array
        A copy; longer runs and runs at either end stay NaN.
    n_filled : int
        Number of runs filled.
    """
    missing = ~np.isfinite(samples).all(axis=1)
    runs = [(a, b) for a, b in _nan_runs(missing) if a > 0 and b < len(samples) and b - a <= max_samples]
    filled = samples.copy()
    if not runs or (~missing).sum() < 4:
        return filled, 0
    seen = np.flatnonzero(~missing)
    spline = CubicSpline(seen, samples[seen], axis=0)
    for a, b in runs:
        filled[a:b] = spline(np.arange(a, b))
    return filled, len(runs)


MIN_TRAVEL_M = 0.01
"""The least pelvis travel over an overground cycle that gives a walking direction, metres."""


def _up_axis(trial: Trial) -> np.ndarray:
    if trial.up is not None:
        return unit_vector(np.asarray(trial.up, dtype=float))
    ankles = 0.5 * (trial.joints["ankle_left"] + trial.joints["ankle_right"])
    heights = trial.joints["pelvis"] - ankles
    heights = heights[np.isfinite(heights).all(axis=1)]
    if not len(heights):
        raise CaptureError(trial.source, "ankles", "the pelvis and the ankles are never seen together: no vertical",
                           "give a trial where the pelvis and both ankles are seen over whole strides")
    mean = heights.mean(axis=0)
    axis = int(np.argmax(np.abs(mean)))
    up = np.zeros(3)
    up[axis] = np.sign(mean[axis])
    return up


def _horizontal(vectors: np.ndarray, up: np.ndarray) -> np.ndarray:
    return vectors - np.sum(vectors * up, axis=-1, keepdims=True) * up


def _forward_axis(trial: Trial, joints: dict[str, np.ndarray], up: np.ndarray) -> tuple[np.ndarray, bool]:
    """Walking direction of the trial (unit, horizontal) and whether it is a treadmill trial."""
    pelvis = joints["pelvis"]
    seen = np.flatnonzero(np.isfinite(pelvis).all(axis=1))
    travel = _horizontal(pelvis[seen[-1]] - pelvis[seen[0]], up) if len(seen) > 1 else np.zeros(3)
    duration = (seen[-1] - seen[0]) / trial.rate if len(seen) > 1 else 0.0
    treadmill = bool(duration == 0.0 or np.linalg.norm(travel) / duration < TREADMILL_SPEED)
    if trial.forward is not None:
        return unit_vector(np.asarray(trial.forward, dtype=float)), treadmill
    if not treadmill:
        return unit_vector(travel), False
    axis = _treadmill_axis(joints, up, {side: slice(None) for side in ("left", "right")})
    if axis is None:
        raise CaptureError(trial.source, "ankles", f"an ankle is seen with the pelvis in fewer than "
                           f"{MIN_TREADMILL_SAMPLES} frames: no walking direction",
                           "give a trial where the pelvis and both ankles are seen over whole strides")
    return axis, True


def _treadmill_axis(joints: dict[str, np.ndarray], up: np.ndarray, spans: dict[str, slice]) -> np.ndarray | None:
    """The walking direction on a treadmill, from the feet; None when an ankle is seen with the pelvis
    in fewer than :data:`MIN_TREADMILL_SAMPLES` of the samples.

    Per side, the horizontal axis along which the ankle moves most relative to the pelvis over the
    given samples (principal axis); the two sides' axes are averaged, which cancels their mirrored
    lateral tilt whatever their lengths or number of samples. The axis points forward: the ankle
    drifts backward during the support phase, the longer phase, so the median of its velocity
    along the walking direction is negative.
    """
    axes, velocities = [], []
    for side in ("left", "right"):
        relative = _horizontal(joints[f"ankle_{side}"][spans[side]] - joints["pelvis"][spans[side]], up)
        relative = relative[np.isfinite(relative).all(axis=1)]
        if len(relative) < MIN_TREADMILL_SAMPLES:
            return None
        _, _, principal = np.linalg.svd(relative - relative.mean(axis=0), full_matrices=False)
        axis = unit_vector(_horizontal(principal[0], up))
        axes.append(axis if not axes or axis @ axes[0] > 0 else -axis)
        velocities.append(np.diff(relative @ axes[0]))
    axis = unit_vector(axes[0] + axes[1])
    return axis if np.median(np.concatenate(velocities)) < 0 else -axis


def _interpolate_nans(values: np.ndarray) -> np.ndarray:
    seen = np.isfinite(values)
    if seen.sum() < 2:
        return np.zeros_like(values)
    index = np.arange(len(values))
    return np.interp(index, index[seen], values[seen])


def swing_peaks(x: np.ndarray, z: np.ndarray, rate: float) -> list[int]:
    """Sample indices of point 1 (highest ankle) of every swing.

    A swing runs from a minimum of the ankle's forward coordinate to the next maximum. A swing cut
    by the start or the end of the seen samples counts when its highest point lies inside them (a
    true maximum, at least a few samples from the edge), since point 1 is defined by height alone.
    """
    seen = np.flatnonzero(np.isfinite(x) & np.isfinite(z))
    if len(seen) < 4 or np.ptp(x[seen]) < 0.05:
        return []
    first, last = int(seen[0]), int(seen[-1])
    x_detect = _interpolate_nans(x)
    z_detect = _interpolate_nans(z)
    options = {"prominence": 0.3 * np.ptp(x[seen]), "distance": max(1, int(0.25 * rate))}
    maxima, _ = find_peaks(x_detect[first : last + 1], **options)
    minima, _ = find_peaks(-x_detect[first : last + 1], **options)
    maxima, minima = maxima + first, minima + first
    swings = [(low, maxima[maxima > low][0], False) for low in minima if (maxima > low).any()]
    if len(maxima) and (not len(minima) or maxima[0] < minima[0]):
        swings.insert(0, (first, maxima[0], True))
    if len(minima) and (not len(maxima) or minima[-1] > maxima[-1]):
        swings.append((minima[-1], last, True))
    margin = max(2, int(0.02 * rate))
    peaks = []
    for low, high, cut in swings:
        window = z_detect[low : high + 1]
        top = int(np.argmax(window))
        # A swing cut by the data's edge counts only with a real peak in it: 1 cm above the
        # lowest point on either side (not the small rise some ankles make before heel strike).
        if cut and min(window[top] - window[: top + 1].min(), window[top] - window[top:].min()) < EDGE_PEAK:
            continue
        if first + margin <= low + top <= last - margin:
            peaks.append(low + top)
    return peaks


def _cycle_starts(
    trial: Trial, joints: dict[str, np.ndarray], side: str, forward: np.ndarray, up: np.ndarray
) -> list[int]:
    """Samples of point 1 of one side; for a periodic trial, the first complete cycle only."""
    relative = joints[f"ankle_{side}"] - joints["pelvis"]
    starts = swing_peaks(relative @ forward, relative @ up, trial.rate)
    return starts[:2] if trial.periodic else starts


def _loop_span(relative: np.ndarray, forward: np.ndarray, start: int, rate: float) -> tuple[int, int, float] | None:
    """The one full period of an ankle's loop around a lone point 1, and how open it is.

    Parameters
    ----------
    relative : (n_frames, 3) float array
        The ankle relative to the pelvis centre, metres (gaps filled; NaN outside the seen samples).
    forward : (3,) float array
        The walking direction.
    start : int
        The side's only point 1.
    rate : float

    Returns
    -------
    (a, b, gap) or None
        ``a < start < b``: the span whose ends are closest (``gap``, metres, the distance between the
        ankle's positions relative to the pelvis at ``a`` and ``b``) among the spans holding exactly
        one maximum and one minimum of the ankle's forward coordinate (points 2 and 4) and whose ends
        move the same way along it (both in swing or both in support). None when no span holds both.
    """
    seen = np.flatnonzero(np.isfinite(relative).all(axis=1))
    if len(seen) < 4:
        return None
    first, last = int(seen[0]), int(seen[-1])
    x = relative[first : last + 1] @ forward
    options = {"prominence": 0.3 * np.ptp(x), "distance": max(1, int(0.25 * rate))}
    turns = np.sort(np.concatenate([find_peaks(x, **options)[0], find_peaks(-x, **options)[0]])) + first
    moving = np.sign(np.gradient(x))
    a = np.arange(first, start)
    b = np.arange(start + 1, last + 1)
    turns_before = np.searchsorted(turns, a, side="right")
    turns_until = np.searchsorted(turns, b, side="left")
    holds_two = (turns_until[None, :] - turns_before[:, None]) == 2
    same_way = moving[a - first][:, None] == moving[b - first][None, :]
    gaps = np.linalg.norm(relative[b][None, :, :] - relative[a][:, None, :], axis=2)
    gaps = np.where(holds_two & same_way, gaps, np.inf)
    if not np.isfinite(gaps).any():
        return None
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    return int(a[i]), int(b[j]), float(gaps[i, j])


def _joints_of(side: str) -> tuple[str, ...]:
    """The joints a cycle of one side uses: the pelvis and both hips (frame, heading), its knee and ankle."""
    return ("pelvis", "hip_left", "hip_right", f"knee_{side}", f"ankle_{side}")


def _gap_reason(joints: dict[str, np.ndarray], a: int, b: int, rate: float, first_frame: int) -> str | None:
    worst = None
    for name, samples in joints.items():
        for start, stop in _nan_runs(~np.isfinite(samples[a : b + 1]).all(axis=1)):
            if worst is None or stop - start > worst[1] - worst[0]:
                worst = (start + a, stop + a, name)
    if worst is None:
        return None
    start, stop, name = worst
    return (
        f"{name} missing for {(stop - start) / rate:.2f} s (frames {first_frame + start}-"
        f"{first_frame + stop - 1}), longer than the {MAX_GAP_S:.2f} s that are filled"
    )


def _angle_between(first: np.ndarray, last: np.ndarray, up: np.ndarray) -> float:
    """Unsigned angle between two horizontal vectors, radians, as atan2 of their cross and dot products
    (exact near 0, where the arccos of a dot product is not)."""
    return float(abs(np.arctan2(np.cross(first, last) @ up, first @ last)))


def _heading_change(joints: dict[str, np.ndarray], a: int, b: int, up: np.ndarray, rate: float,
                    treadmill: bool) -> float:
    """Change of walking direction over the cycle ``a``-``b``, radians.

    Overground, from the pelvis's path over the ground, not from its axial rotation (which swings by
    several degrees each step): the direction of its travel over :data:`HEADING_WINDOW_S` from
    point 1 at the start against the same from point 1 at the end, the same phase of the gait, so
    that the side-to-side sway cancels. The windows are taken before point 1 when the samples end
    too soon after it, and inside the cycle (after its start, before its end) when neither fits.
    On a treadmill (the pelvis does not travel) the line of the hip centres at both ends is
    compared instead.
    """
    if treadmill:
        lines = _horizontal(joints["hip_left"][[a, b]] - joints["hip_right"][[a, b]], up)
        return _angle_between(lines[0], lines[1], up)
    pelvis = joints["pelvis"]
    window = max(1, min(int(round(HEADING_WINDOW_S * rate)), (b - a) // 2))
    if b + window < len(pelvis) and np.isfinite(pelvis[b + window]).all():
        steps = [(a, a + window), (b, b + window)]
    elif a - window >= 0 and np.isfinite(pelvis[a - window]).all():
        steps = [(a - window, a), (b - window, b)]
    else:
        steps = [(a, a + window), (b - window, b)]
    first, last = (_horizontal(pelvis[j] - pelvis[i], up) for i, j in steps)
    return _angle_between(first, last, up)


def _events_of(trial: Trial, side: str, t0: float, t1: float) -> tuple[float | None, float | None]:
    phases = {}
    for event in trial.events:
        if event.side == side and t0 <= event.time < t1 and event.kind not in phases:
            phases[event.kind] = (event.time - t0) / (t1 - t0)
    return phases.get("foot_strike"), phases.get("foot_off")


def _periodic_copy(tracked: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], int, dict[str, float]]:
    """The joints of a one-cycle periodic trial laid out three times, so that a whole cycle can start
    anywhere, even on the first sample (which the edge margin of the swing detection excludes),
    the period of that copy in samples, and the opening of each side's ankle (metres).

    The last sample of a periodic trial is the first instant of the next cycle (OpenSim cycle
    tables run from foot strike to foot strike inclusive): it is dropped before tiling, so the copy
    repeats every ``n_frames - 1`` samples. Each repetition is moved by the pelvis's travel over the
    cycle (zero for a table without the pelvis's translation), so that the path continues.

    The table's angles need not close (a cycle cut from foot strike to foot strike of one side:
    the other joints' angles at its ends differ): each joint's opening relative to the pelvis (its
    offset from the pelvis at the last sample minus at the first) is spread linearly over the table,
    as a drifting loop's is (:func:`_loop_cycle_joints`), so that the tiled path has no jump; the
    ankles' openings are returned, and a side whose ankle is open by more than
    :data:`MAX_LOOP_GAP` is rejected by the caller.
    """
    pelvis = tracked["pelvis"]
    n_frames = len(pelvis)
    travel = pelvis[-1] - pelvis[0]
    ramp = np.linspace(0.0, 1.0, n_frames)[:, None]
    closed, openings = {}, {}
    for name, samples in tracked.items():
        offset = samples - pelvis
        opening = offset[-1] - offset[0]
        closed[name] = samples - ramp * opening
        openings[name] = float(np.linalg.norm(opening))
    joints = {name: np.concatenate([s[:-1] + k * travel for k in range(3)] + [s[:1] + 3 * travel])
              for name, s in closed.items()}
    return joints, n_frames - 1, {side: openings[f"ankle_{side}"] for side in ("left", "right")}


def _segment_lengths(joints: dict[str, np.ndarray], side: str) -> tuple[float, float]:
    femur = np.linalg.norm(joints[f"hip_{side}"] - joints[f"knee_{side}"], axis=1)
    tibia = np.linalg.norm(joints[f"knee_{side}"] - joints[f"ankle_{side}"], axis=1)
    return float(np.nanmedian(femur)), float(np.nanmedian(tibia))


POINT = "point:"
"""Prefix of a trial's other points (:attr:`Trial.points`) among the tracked positions of a cycle."""


@dataclass
class _Span:
    """A candidate cycle: the tracked positions it is cut from (gaps filled, and as read), its first and
    last samples there, its frames in the file, its heading change when already measured (a rotated
    loop's), the trial's sample of each of its samples (NaN where bridged), and its foot strike when the
    table's edges give it (a one-stride table's)."""

    filled: dict[str, np.ndarray]
    raw: dict[str, np.ndarray]
    a: int
    b: int
    frames: tuple[int, int]
    order: np.ndarray
    heading: float | None = None
    strike: float | None = None


def _tracked(trial: Trial) -> dict[str, np.ndarray]:
    """The trial's joints and its other points (prefixed :data:`POINT`), as cycles cut them."""
    return {**trial.joints, **{POINT + name: samples for name, samples in trial.points.items()}}


def extract_cycles(
    trial: Trial, max_gap: float = MAX_GAP_S, max_heading_change: float = np.radians(MAX_HEADING_CHANGE_DEG)
) -> tuple[list[Cycle], list[Rejection]]:
    """Every complete gait cycle of a trial, per side, and the cycles rejected with their reason.

    Parameters
    ----------
    trial : Trial
    max_gap : float
        Longest gap to fill, seconds.
    max_heading_change : float
        Largest change of walking direction over a cycle, radians.

    Returns
    -------
    cycles : list of Cycle
    rejections : list of Rejection

    Raises
    ------
    CaptureError
        Joint centres beyond :data:`~gaitexport.capture.trial.MAX_POSITION_M` of the origin, or no
        vertical or walking direction to be found (the pelvis and the ankles never seen together); a
        trial whose left and right femurs or tibias differ by more than :data:`MAX_ASYMMETRY`.
    """
    check_positions(trial)
    tracked = _tracked(trial)
    if trial.periodic:
        joints, period, openings = _periodic_copy(tracked)
        order = np.r_[np.tile(np.arange(period), 3), 0].astype(float)
    else:
        joints, period, openings = tracked, trial.n_frames, {}
        order = np.arange(trial.n_frames, dtype=float)
    filled = {name: fill_gaps(samples, int(round(max_gap * trial.rate)))[0] for name, samples in joints.items()}
    up = _up_axis(trial)
    forward, treadmill = _forward_axis(trial, filled, up)
    starts = {side: _cycle_starts(trial, filled, side, forward, up) for side in ("left", "right")}
    if treadmill and trial.forward is None and all(len(v) > 1 for v in starts.values()):
        # Second pass: the walking direction over whole cycles only (the first pass's if too few are seen).
        over_cycles = _treadmill_axis(filled, up, {side: slice(v[0], v[-1] + 1) for side, v in starts.items()})
        if over_cycles is not None:
            forward = over_cycles
            starts = {side: _cycle_starts(trial, filled, side, forward, up) for side in ("left", "right")}
    cycles: list[Cycle] = []
    rejections: list[Rejection] = []
    lengths = {side: _segment_lengths(filled, side) for side in ("left", "right")}
    asymmetry, warnings, refused = _asymmetry(lengths)
    if refused is not None:
        raise CaptureError(trial.source, "left-right asymmetry", *refused)
    frame = _Frame(up, forward, treadmill)
    for side in ("left", "right"):
        spans, refused = _side_spans(trial, filled, joints, side, starts, order, period, frame)
        rejections.extend(refused)
        for span in spans:
            cycle, reason = _judged(trial, span, side, lengths[side], openings, frame, max_heading_change)
            if reason is not None:
                rejections.append(Rejection(trial.source, reason, side, span.frames))
                continue
            cycle.asymmetry, cycle.warnings = dict(asymmetry), list(warnings)
            cycles.append(cycle)
    return cycles, rejections


@dataclass(frozen=True)
class _Frame:
    """A trial's vertical, walking direction (overground: refined per cycle) and whether it is on a treadmill."""

    up: np.ndarray
    forward: np.ndarray
    treadmill: bool


def _side_spans(trial: Trial, filled: dict[str, np.ndarray], joints: dict[str, np.ndarray], side: str,
                starts: dict[str, list[int]], order: np.ndarray, period: int, frame: _Frame
                ) -> tuple[list[_Span], list[Rejection]]:
    """The candidate cycles of one side: from each point 1 to the next; a one-stride table's stride of
    its side; a clip's one ankle loop around its lone point 1. With the rejections met on the way."""
    if trial.stride_side is not None:
        if side != trial.stride_side:
            return [], []
        span = _stride_span(trial, filled, joints, side, frame)
        if isinstance(span, str):
            return [], [Rejection(trial.source, span, side, (trial.first_frame, trial.first_frame + trial.n_frames - 1))]
        return [span], []
    spans = [_Span(filled, joints, a, b, (trial.first_frame + a % period, trial.first_frame + b % period), order)
             for a, b in zip(starts[side][:-1], starts[side][1:])]
    if len(starts[side]) == 1 and not trial.periodic and all(len(v) < 2 for v in starts.values()):
        first = trial.first_frame + int(starts[side][0])
        loop = _loop_cycle_joints(filled, joints, side, frame.forward, starts[side][0], trial.rate)
        if isinstance(loop, str):
            return spans, [Rejection(trial.source, loop, side, (first, first))]
        copy, raw, a, b, loop_order = loop
        heading = _heading_change(filled, a, b, frame.up, trial.rate, frame.treadmill)
        spans.append(_Span(copy, raw, 0, len(copy["pelvis"]) - 1, (first, first), loop_order, heading))
    return spans, []


def _judged(trial: Trial, span: _Span, side: str, lengths: tuple[float, float], openings: dict[str, float],
            frame: _Frame, max_heading_change: float) -> tuple[Cycle | None, str | None]:
    """A candidate cycle made a cycle, or why it is rejected (gaps, a table that does not close, a turn...)."""
    needed = {name: span.filled[name] for name in _joints_of(side)}
    reason = _gap_reason(needed, span.a, span.b, trial.rate, trial.first_frame)
    if reason is None and openings.get(side, 0.0) > MAX_LOOP_GAP:
        reason = (f"the cycle table does not close: the ankle's last sample is {100 * openings[side]:.1f} cm "
                  f"from its first (relative to the pelvis; at most {100 * MAX_LOOP_GAP:.1f} cm spread)")
    heading = span.heading if span.heading is not None else (
        _heading_change(span.filled, span.a, span.b, frame.up, trial.rate, frame.treadmill) if reason is None else 0.0)
    if reason is None and heading > max_heading_change:
        reason = (f"turning: the walking direction changes by {np.degrees(heading):.1f} deg over the "
                  f"cycle (at most {np.degrees(max_heading_change):.0f} deg for straight walking)")
    if reason is not None:
        return None, reason
    gaps = sum(len(_nan_runs(~np.isfinite(span.raw[name][span.a : span.b + 1]).all(axis=1))) for name in needed)
    contiguous = span.heading is None and not trial.periodic and span.strike is None
    measured = _Measured(span.frames, *lengths, heading, gaps, contiguous, span.strike)
    cycle, reason = _make_cycle(trial, span.filled, side, span.a, span.b, frame.up, frame.forward, frame.treadmill,
                                measured)
    if cycle is not None:
        cycle.samples = span.order[span.a : span.b + 1]
    return cycle, reason


def _stride_span(trial: Trial, filled: dict[str, np.ndarray], raw: dict[str, np.ndarray], side: str,
                 frame: _Frame) -> _Span | str:
    """The cycle of a one-stride table (:attr:`Trial.stride_side`), or why there is none.

    The table is one measured stride of ``side``, from its foot strike (the first row) to its next
    (the last): point 1 (the ankle's highest in swing) lies inside it. The cycle runs from point 1 to
    the table's end, then from its second row to point 1 moved by the pelvis's travel over the
    stride, this side's knee and ankle taking the opening at foot strike spread over that part
    (:func:`_spread`); its foot strike is the table's end. The other side is not cut: its cycle would
    be spliced across the edge from a stride that is not its own. The opening at foot strike (the
    ankle relative to the pelvis, last row against first) may be at most :data:`MAX_STRIDE_GAP`.
    """
    relative = filled[f"ankle_{side}"] - filled["pelvis"]
    peaks = swing_peaks(relative @ frame.forward, relative @ frame.up, trial.rate)
    if len(peaks) != 1:
        return f"a one-stride table whose {side} ankle swings {len(peaks)} times (once expected)"
    end = trial.n_frames - 1
    opening = float(np.linalg.norm(relative[end] - relative[0]))
    if not opening <= MAX_STRIDE_GAP:
        return (f"the stride does not close at foot strike: the ankle's last sample is {100 * opening:.1f} cm from "
                f"its first (relative to the pelvis; at most {100 * MAX_STRIDE_GAP:.1f} cm, measured at foot strike)")
    start = int(peaks[0])
    copy, copy_raw = _spread(filled, raw, side, start, 0, end)
    order = np.r_[start : end + 1, 1 : start + 1].astype(float)
    first = trial.first_frame + start
    return _Span(copy, copy_raw, 0, len(order) - 1, (first, first), order, strike=(end - start) / (len(order) - 1))


def _asymmetry(lengths: dict[str, tuple[float, float]]
               ) -> tuple[dict[str, float], list[str], tuple[str, str] | None]:
    """Relative left-right differences of the femur and tibia (over the shorter side), a warning for
    each over :data:`WARN_ASYMMETRY`, and why the trial is refused and what to do (problem, remedy) when
    one is over :data:`MAX_ASYMMETRY`.

    Parameters
    ----------
    lengths : dict of side to (femur, tibia), metres
    """
    asymmetry, warnings, refused = {}, [], None
    for k, segment in enumerate(("femur", "tibia")):
        left, right = lengths["left"][k], lengths["right"][k]
        shorter = min(left, right)
        asymmetry[segment] = float(abs(left - right) / shorter) if np.isfinite(shorter) and shorter > 0 else 0.0
        figure = (f"left and right {segment}s differ by {100 * asymmetry[segment]:.0f} % ({100 * left:.1f} vs "
                  f"{100 * right:.1f} cm; leg {100 * (lengths['left'][0] + lengths['left'][1]):.1f} / "
                  f"{100 * (lengths['right'][0] + lengths['right'][1]):.1f} cm)")
        if asymmetry[segment] > MAX_ASYMMETRY and refused is None:
            refused = (f"{figure}: more than {100 * MAX_ASYMMETRY:.0f} %, twice the worst of 28 persons (4.8 %): the "
                       f"joint centres are not a person's",
                       "check the labels (a marker swapped between sides or segments) or give the joint centres")
        elif asymmetry[segment] > WARN_ASYMMETRY:
            warnings.append(f"{figure}: over {100 * WARN_ASYMMETRY:.0f} %: check the joint centres and the labels")
    return asymmetry, warnings, refused


def _loop_cycle_joints(
    filled: dict[str, np.ndarray], raw: dict[str, np.ndarray], side: str, forward: np.ndarray, start: int,
    rate: float,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], int, int, np.ndarray] | str:
    """The joints of one side's only full ankle loop, rotated to run from point 1 to point 1; or why not.

    A clip that holds one swing of a foot (the HDM05 two-step clips: one point 1 per side) holds
    about one period of its ankle's loop relative to the pelvis: the span ``a``-``b`` of
    :func:`_loop_span`, open by ``gap``. Its samples are laid out from point 1 to ``b``, then from
    ``a`` to point 1, the second part moved by the pelvis's travel (so that its path continues).
    The opening is closed one of two ways:

    - bridged: when the ankle, at its speed relative to the pelvis at the loop's ends, covers the
      gap in at most :data:`MAX_BRIDGE_S`, that many samples are missing at the clip's edges and
      are put in (cubic Hermite curves of every joint from ``b`` to ``a``, with their velocities;
      the pelvis's travel over them is added to the second part); they count as a filled gap;
    - spread: otherwise, when the gap is at most :data:`MAX_LOOP_GAP`, the second part of this
      side's knee and ankle is moved by the opening tapered linearly to zero at the closing point 1
      (the loop is a drifting one: a walk that starts or stops, not a missing piece);
    - else the loop is rejected with its opening.

    Decision, by measurement: the 57 cycles that the point-1-to-point-1 rule keeps in the default
    database's captures are themselves open by 1.65 cm (median), 3.43 cm (90th percentile) and
    4.54 cm (worst) between their first and last samples: :data:`MAX_LOOP_GAP` is 3.5 cm. The 24
    loops of the 13 HDM05 clips are open by 0.4 to 6.4 cm; the 11 left loops (the clip starts and
    ends in the left foot's swing) miss 2 to 44 ms of swing (1 to 5 samples at 120 Hz, at most 2 %
    of the cycle): bridged. The right loops (both ends in the right foot's support, slow) are
    28 to 182 ms apart, a walk's start and stop rather than missing samples: bridged only up to
    :data:`MAX_BRIDGE_S`, else spread when within :data:`MAX_LOOP_GAP`.

    Returns
    -------
    (filled, raw, a, b, order)
        The rotated copies (dicts of str to (n_samples, 3) float arrays, gaps filled and as read,
        NaN where bridged: the cycle is all of their samples), the loop's span in the trial's
        samples (its heading change is measured there) and the trial's sample of each of the
        copies' samples ((n_samples,) float array, NaN where bridged).
    str
        The rejection reason.
    """
    relative = filled[f"ankle_{side}"] - filled["pelvis"]
    span = _loop_span(relative, forward, start, rate)
    if span is None:
        return "one swing only, and no full period of the ankle's loop around it (points 2 and 4) in the samples"
    a, b, gap = span
    step = 0.5 * (np.linalg.norm(relative[b] - relative[b - 1]) + np.linalg.norm(relative[a + 1] - relative[a]))
    missing = int(round(gap / step)) if step > 0 else len(relative)
    if missing <= MAX_BRIDGE_S * rate:
        first, second = np.arange(start, b + 1), np.arange(a + (missing == 0), start + 1)
        return (*_bridged(filled, raw, start, a, b, missing), a, b, np.r_[first, np.full(missing, np.nan), second])
    if gap <= MAX_LOOP_GAP:
        return (*_spread(filled, raw, side, start, a, b), a, b, np.r_[start : b + 1, a + 1 : start + 1].astype(float))
    return (f"one swing only, and the ankle's loop around it is open by {100 * gap:.1f} cm, "
            f"{1000 * missing / rate:.0f} ms at its speed (at most {100 * MAX_LOOP_GAP:.1f} cm "
            f"or {1000 * MAX_BRIDGE_S:.0f} ms closed)")


def _bridged(filled: dict[str, np.ndarray], raw: dict[str, np.ndarray], start: int, a: int, b: int,
             missing: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The loop laid out point 1 .. b, ``missing`` Hermite samples, a .. point 1 (a + 1 when none is missing)."""
    first, second = np.arange(start, b + 1), np.arange(a + (missing == 0), start + 1)
    pelvis = filled["pelvis"]
    pace = 0.5 * (pelvis[b] - pelvis[b - 1] + pelvis[a + 1] - pelvis[a])
    shift = pelvis[b] - pelvis[a] + (missing if missing else 1) * pace - (pace if missing == 0 else 0)
    u = (np.arange(1, missing + 1) / (missing + 1))[:, None]
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    out_filled, out_raw = {}, {}
    for name, samples in filled.items():
        p0, v0 = samples[b], (samples[b] - samples[b - 1]) * (missing + 1)
        p1, v1 = samples[a] + shift, (samples[a + 1] - samples[a]) * (missing + 1)
        bridge = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
        out_filled[name] = np.concatenate([samples[first], bridge, samples[second] + shift])
        out_raw[name] = np.concatenate([raw[name][first], np.full((missing, 3), np.nan), raw[name][second] + shift])
    return out_filled, out_raw


def _spread(filled: dict[str, np.ndarray], raw: dict[str, np.ndarray], side: str, start: int, a: int,
            b: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The loop laid out point 1 .. b, a + 1 .. point 1, its opening spread over the second part of this
    side's knee and ankle."""
    order = np.r_[start : b + 1, a + 1 : start + 1]
    second = np.arange(len(order)) > b - start
    travel = filled["pelvis"][b] - filled["pelvis"][a]
    opening = (filled[f"ankle_{side}"][b] - filled["pelvis"][b]) - (filled[f"ankle_{side}"][a] - filled["pelvis"][a])
    taper = np.where(second, (len(order) - 1 - np.arange(len(order))) / max(1, len(order) - 1 - (b - start)), 0.0)
    copies = []
    for joints in (filled, raw):
        copy = {}
        for name, samples in joints.items():
            moved = samples[order] + second[:, None] * travel
            if name in (f"knee_{side}", f"ankle_{side}"):
                moved = moved + taper[:, None] * opening
            copy[name] = moved
        copies.append(copy)
    return copies[0], copies[1]


@dataclass(frozen=True)
class _Measured:
    """What is known of a cycle before its poulaine: file frames, segment lengths, heading change, gaps,
    whether the file's events apply (not to periodic trials nor to rotated ankle loops), and the foot
    strike's phase when the table's edges give it (a one-stride table)."""

    frames: tuple[int, int]
    femur: float
    tibia: float
    heading: float
    gaps: int
    file_events: bool = True
    strike: float | None = None


def _facing_reason(joints: dict[str, np.ndarray], span: slice, to_frame: np.ndarray) -> str | None:
    """Why a cycle's pelvis does not face its walking direction, or None.

    The pelvis rotation (the chain's ``pelvis_rotation``: the turn about z from the frame's y axis
    to the line of the hips, right hip to left) must stay within the chain's limits at every frame.
    Beyond them, the paper's x axis (the direction of travel, and the normal of the frontal plane)
    has two values, and the chain cannot take the pelvis there.
    """
    line = (joints["hip_left"][span] - joints["hip_right"][span]) @ to_frame.T
    rotation = np.degrees(np.arctan2(-line[:, 0], line[:, 1]))
    low, high = DEFAULT_LIMITS_DEG["pelvis_rotation"]
    if low <= rotation.min() and rotation.max() <= high:
        return None
    return (f"pelvis not facing the walking direction: turned {rotation.min():.0f} to {rotation.max():.0f} deg "
            f"from it over the cycle (the chain's pelvis rotation limits are {low:.0f} to {high:.0f} deg)")


NOMINAL = "a time-normalised cycle table without the pelvis's translation: duration and speed are nominal"
"""What a nominal walk's ``speed_from`` says."""


def _speed(poulaine: np.ndarray, time: np.ndarray, points: np.ndarray, travel: float, treadmill: bool,
           periodic: bool) -> tuple[float, dict[str, str]]:
    """The walking speed of a cycle (distance travelled per cycle over its duration, m/s) and how it is known.

    Overground (the pelvis travels: markers, or the recorded root translation of a skeleton capture
    or a cycle table), the pelvis's horizontal travel over the cycle. On a treadmill, the belt's
    speed from the stance foot: the ankle's backward speed relative to the pelvis from point 2 to
    point 4 (support). A periodic table whose pelvis does not travel is
    time-normalised: its speed (computed as on a treadmill) is nominal.
    """
    duration = time[-1]
    if not treadmill:
        return float(travel / duration), {"how": "measured", "speed_from": "the pelvis's travel over the cycle"}
    p2, p4 = points[1], points[3]
    belt = (poulaine[p2, 0] - poulaine[p4, 0]) / (time[p4] - time[p2])
    if periodic:
        return float(belt), {"how": "nominal", "speed_from": NOMINAL}
    return float(belt), {"how": "measured", "speed_from": "the belt's speed under the stance foot (points 2 to 4)"}


EVENT_WINDOW = 0.15
"""How far (fraction of the cycle) from points 2 and 4 the heel's and the toe's extremes are looked for."""


def _detected_events(in_frame: dict[str, np.ndarray], side: str, points: np.ndarray) -> tuple[float, float]:
    """Foot strike and foot off (phases of the cycle) for a trial without events.

    With the side's heel and toe points, as Zeni et al. (2008, Gait Posture 27:710) detect them from
    markers: the foot strikes when the heel is farthest ahead of the pelvis, and leaves the ground when
    the toe is farthest behind it (each looked for within :data:`EVENT_WINDOW` of the cycle around
    points 2 and 4, where the ankle turns). Without them, at points 2 and 4 (the ankle's extremes).
    """
    n = len(in_frame["pelvis"])
    phases = []
    for point, name, sign in ((points[1], f"{POINT}heel_{side}", 1.0), (points[3], f"{POINT}toe_{side}", -1.0)):
        found = float(point)
        track = in_frame.get(name)
        if track is not None:
            window = np.arange(point - int(EVENT_WINDOW * (n - 1)), point + int(EVENT_WINDOW * (n - 1)) + 1)
            window = window[(window >= 0) & (window < n)]
            x = sign * track[window, 0]
            if np.isfinite(x).all():
                found = float(window[int(np.argmax(x))])
        phases.append(found / (n - 1))
    return phases[0], phases[1]


def _make_cycle(
    trial: Trial,
    joints: dict[str, np.ndarray],
    side: str,
    a: int,
    b: int,
    up: np.ndarray,
    forward: np.ndarray,
    treadmill: bool,
    measured: _Measured,
) -> tuple[Cycle | None, str | None]:
    pelvis = joints["pelvis"]
    if not treadmill:
        travel = _horizontal(pelvis[b] - pelvis[a], up)
        if not np.linalg.norm(travel) > MIN_TRAVEL_M:
            return None, (f"no walking direction: the pelvis travels {np.linalg.norm(travel) / MM:.1f} mm over the "
                          f"cycle (at least {MIN_TRAVEL_M / MM:.0f} mm overground)")
        forward = unit_vector(travel)
    left = np.cross(up, forward)
    to_frame = np.stack([forward, left, up])
    span = slice(a, b + 1)
    reason = _facing_reason(joints, span, to_frame)
    if reason is not None:
        return None, reason
    poulaine = (joints[f"ankle_{side}"][span] - pelvis[span]) @ to_frame.T
    points = characteristic_points(poulaine)
    if points is None:
        return None, ("not a gait cycle: the ankle's forward extremes are out of order, or it does not pass "
                      "under the pelvis between them")
    opening = float(np.linalg.norm(poulaine[-1] - poulaine[0]))
    if opening > MAX_CYCLE_OPENING:
        return None, (f"not one gait cycle: its ends are {100 * opening:.1f} cm apart (the ankle relative to the "
                      f"pelvis; at most {100 * MAX_CYCLE_OPENING:.0f} cm): point 1 misplaced on a flat swing")
    time = np.arange(b - a + 1) / trial.rate
    duration = time[-1]
    p2, p3, p4 = points[1:]
    speed, timing = _speed(poulaine, time, points, np.linalg.norm(_horizontal(pelvis[b] - pelvis[a], up)),
                           treadmill, trial.periodic)
    t0 = a / trial.rate
    in_frame = {name: (samples[span] - pelvis[span]) @ to_frame.T for name, samples in joints.items()
                if name in _joints_of(side) or name.startswith(POINT)}
    strike, off = _events_of(trial, side, t0, t0 + duration) if measured.file_events else (None, None)
    from_file = strike is not None and off is not None
    if not from_file:
        strike, off = _detected_events(in_frame, side, points)
    if measured.strike is not None:
        strike = measured.strike
    at_p3 = np.stack([joints[f"{j}_{side}"][a + p3] - pelvis[a + p3] for j in ("hip", "knee", "ankle")])
    cycle = Cycle(
        source=trial.source,
        subject=trial.subject,
        side=side,
        frames=measured.frames,
        time=time,
        poulaine=poulaine,
        points=points,
        hip_knee_ankle=at_p3 @ to_frame.T,
        speed=float(speed),
        femur=measured.femur,
        tibia=measured.tibia,
        foot_strike=float(strike),
        foot_off=float(off),
        events_from_file=from_file,
        treadmill=treadmill,
        heading_change=measured.heading,
        timing=timing,
        filled_gaps=measured.gaps,
        methods=dict(trial.methods),
        anthropometrics=dict(trial.anthropometrics),
        centre_angles=centre_angles(in_frame, side, float(strike), float(off)),
    )
    return cycle, None
