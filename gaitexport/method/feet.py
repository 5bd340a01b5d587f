"""Feet on the ground: the pelvis's height and the ankle and toe angles that keep the feet on the
ground, the feet's pitch from the database, and the feet's figures.

The foot (:class:`gaitexport.method.foot.Foot`): a rigid sole from the heel to the ball below the
ankle, and the toes beyond the ball, which bend up where the ground stops them (:func:`toe_angles`).
Its pitch over the cycle comes from the database's walks (their heel and toe markers,
:mod:`gaitexport.capture.foot_pitch`), blended with the step's donors and weights
(:func:`donor_pitch`); the pelvis's height is the lowest that keeps every foot above the ground and
lets the support foot touch it at that pitch (:func:`root_heights`), and the ankle angles
(:func:`foot_angles`, within :data:`ANKLE_RANGE_DEG`) put the stance foot on its heel, flat or on its
ball, and the swing foot at the donors' pitch :data:`SWING_CLEARANCE` above the ground where it can.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from .foot import Foot, ankle_rotation
from .stance import events_of, in_stance, phases_of, smoothstep, stance_of

if TYPE_CHECKING:
    from ..database.walks import Database
    from .motion import Motion
    from .retarget import Retargeted

__all__ = ["plan_feet", "foot_angles", "toe_angles", "donor_pitch", "root_heights", "ANKLE_RANGE_DEG", "feet_metrics",
           "MID_SWING", "SWING_CLEARANCE", "toe_clearance", "release_grids", "GROUND_ROUNDING"]


_TOE_GRID = np.radians(np.arange(0.0, 80.0 + 1e-9, 0.1))
"""Toe extension angles searched, radians."""
_TOE_COS, _TOE_SIN = np.cos(_TOE_GRID), np.sin(_TOE_GRID)
ANKLE_RANGE_DEG = (-40.0, 30.0)
"""The ankle angles of the generated walks, degrees (plantarflexion negative): the range of
OpenSim Gait2392's ankle_angle coordinate (-0.698 to 0.524 rad); once the shank leans past 30 deg
of dorsiflexion the heel rises and the foot rolls over its toes."""
GROUND_ROUNDING = 1e-9
"""Metres below the ground at which a foot point still counts as on it: the root's height puts the
support foot's lowest point on the ground exactly (:func:`root_heights`), which its height then
misses by a rounding error (~1e-16 m) of either sign; without this slack, that sign chose between
two ankle angles 0.1 deg apart."""
_ANKLE_GRID = np.radians(np.arange(ANKLE_RANGE_DEG[0], ANKLE_RANGE_DEG[1] + 1e-9, 0.1))
"""Ankle angles searched, radians (0.1 deg apart: 0.4 mm at the toe of a 25 cm foot)."""
_ANKLE_COS, _ANKLE_SIN = np.cos(_ANKLE_GRID), np.sin(_ANKLE_GRID)


@functools.lru_cache(maxsize=8)
def _sole_points(length: float, height: float) -> np.ndarray:
    """(2, 3, k) the heel's and the ball's sole points in the shank's frame over the ankle-angle grid
    (k,), for a :class:`Foot` of that length and ankle height, metres (kept: a sweep's walks share
    their feet)."""
    foot = Foot(length, height)
    cos, sin = _ANKLE_COS, _ANKLE_SIN
    points = np.array([np.stack([point[0] * cos - point[2] * sin, np.zeros_like(cos), point[0] * sin + point[2] * cos])
                       for point in (foot.heel, foot.ball)])
    points.flags.writeable = False
    return points


def _lowest_heights(shank: np.ndarray, foot: Foot) -> np.ndarray:
    """(n, k) heights of the sole's lowest point (heel or ball) above the ankle over the ankle-angle
    grid (k,), metres, for (n, 3, 3) shank rotations."""
    heel, ball = _sole_points(foot.length, foot.height)
    up = shank[:, 2, :]
    return np.minimum(up @ heel, up @ ball)


def _pitch_grid(shank: np.ndarray) -> np.ndarray:
    """(n, k) world pitch of the foot (toe up positive), radians, over the ankle-angle grid (the
    outer products by einsum: the same values as by broadcasting, at less cost)."""
    forward = np.einsum("i,j->ij", shank[:, 2, 0], _ANKLE_COS)
    forward += np.einsum("i,j->ij", shank[:, 2, 2], _ANKLE_SIN)
    return np.arcsin(np.clip(forward, -1.0, 1.0, out=forward), out=forward)


def _contact_range(lowest: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices into the ankle-angle grid, per frame, from the (n, k) heights of the sole's lowest
    point and the (n, k) pitches over the grid: the flattest angle that keeps the foot above the
    ground (the highest lowest point when none does), and the smallest (toe down) and largest (heel
    down) angles of the feasible range around it; (n,) int arrays.

    The range is found among the grid's infeasible cells, row after row with one more on each side
    of each row (``blocked``): its ends are next to the last of them before the flattest angle and
    the first after it."""
    n, k = lowest.shape
    blocked = np.ones((n, k + 2), dtype=bool)
    infeasible = np.less(lowest, -GROUND_ROUNDING, out=blocked[:, 1:-1])
    score = np.abs(pitch)  # <= pi / 2; the infeasible angles' is above it
    np.copyto(score, 4.0, where=infeasible)
    best = np.argmin(score, axis=1)
    frames = np.arange(n)
    none = infeasible[frames, best]  # the flattest is infeasible only where every angle is
    if none.any():
        best[none] = np.argmax(lowest[none], axis=1)
    edges = np.flatnonzero(blocked)
    start = frames * (k + 2)
    after = np.searchsorted(edges, start + best + 1)
    low = np.where(none, best, edges[after - 1] - start)
    high = np.where(none, best, edges[after] - start - 2)  # each row's last sentinel is after its best
    return best, low, high


_CHUNK = 256
"""Frames evaluated at once over the ankle-angle grid (bounded memory: about 2.4 MB per array)."""


def _shank(walk: Motion, side: str) -> np.ndarray:
    """(n_frames, 3, 3) :func:`shank_rotations` of a walk's side (computed once for its angles, with its chain)."""
    return walk.rotations[f"shank_{side}"]


def _sole(walk: Motion, side: str, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Over the ankle-angle grid (k,), for the m <= :data:`_CHUNK` frames from ``start``: the (m, k)
    height of the side's sole's lowest point (heel or ball) above its ankle, metres, and the foot's
    (m, k) pitch, radians (:func:`_pitch_grid`); and the (m,) grid indices nearest :func:`_wanted`,
    None without it. Computed once for the walk's angles and feet when its frames fit in one chunk
    (the root's height and the ankle angles both need them), else for each use."""
    def make() -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        shank = _shank(walk, side)[start:start + _CHUNK]
        pitch, wanted = _pitch_grid(shank), _wanted(walk, side)
        nearest = None if wanted is None else _nearest(pitch, wanted[start:start + _CHUNK])
        return _lowest_heights(shank, walk.feet[side]), pitch, nearest

    return walk.memo(f"sole_{side}", make) if len(walk.time) <= _CHUNK else make()


def _nearest(pitch_grid: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(n,) indices into the ankle-angle grid of the (n, k) pitch grid's nearest to (n,) pitches (radians)."""
    return np.argmin(np.abs(pitch_grid - pitch[:, None]), axis=1)


def release_grids(walk: Motion) -> None:
    """Drop what the feet's planning kept of a walk over the ankle-angle grid (:func:`_sole`: (n, 701)
    arrays per side), once its root, ankle and toe angles are set: a sweep holds the 128 walks of a
    chunk at once."""
    for side in ("left", "right"):
        walk.derived.pop(f"sole_{side}", None)


def foot_angles(walk: Motion, side: str, ankle_z: np.ndarray, stance: np.ndarray,
                early: np.ndarray, wanted: np.ndarray | None = None) -> np.ndarray:
    """The ankle angles of one foot that honour the ground.

    In stance the sole touches the ground: flat when the ankle stands at its height, else on the
    heel (``early``) or on the ball; with ``wanted``, only where the ankle's range lets the heel or
    the ball reach the ground (else the foot keeps the wanted pitch, just above it). In swing the
    foot's pitch in the world is ``wanted`` (without it, it goes from the toe off's to the next
    strike's, a smoothstep in time); no part of the sole goes below the ground (``ankle_z`` may be
    lowered by a clearance to keep).

    Parameters
    ----------
    walk : Motion
        Its angles (the shank's rotations) and feet.
    side : {"left", "right"}
    ankle_z : (n,) float array
        World heights of the ankle, metres.
    stance, early : (n,) bool arrays
        Frames in stance; and, of those, on the heel (from the strike to mid-stance without ``wanted``;
        while the wanted pitch is toe up with it).
    wanted : (n,) float array or None
        The foot's pitch in the world to follow in swing, radians (:func:`donor_pitch`).

    Returns
    -------
    (n,) float array
        The ankle angles, radians.
    """
    shank = _shank(walk, side)
    soles = [_sole(walk, side, k) for k in range(0, len(ankle_z), _CHUNK)]
    parts = [_contact_range(ankle_z[k:k + _CHUNK, None] + lowest, pitch)
             for k, (lowest, pitch, _) in zip(range(0, len(ankle_z), _CHUNK), soles)]
    best, low, high = (np.concatenate(column) for column in zip(*parts))
    chosen = np.where(stance, np.where(early, high, low), best)
    pitch = _pitch_at(shank, _ANKLE_GRID[chosen])
    swing = _swing_pitch(pitch, stance) if wanted is None else wanted
    kept = wanted is not None and wanted is _wanted(walk, side)  # the nearest the soles keep are to this pitch
    nearest = np.concatenate([toward if kept else _nearest(grid, swing[k:k + _CHUNK])
                              for k, (_, grid, toward) in zip(range(0, len(ankle_z), _CHUNK), soles)])
    nearest = np.minimum(np.maximum(nearest, low), high)  # np.clip's values at a third of its cost
    if wanted is not None:  # in stance, the heel (toe up) or the ball (toe down) on the ground when it can reach it
        heel_down, toe_down = high < _ANKLE_GRID.size - 1, low > 0  # ends set by the ground, not the ankle's range
        touching = np.where(early, np.where(heel_down, high, nearest), np.where(toe_down, low, nearest))
        chosen = np.where(stance, touching, chosen)
    chosen = np.where(stance, chosen, nearest)
    return _ANKLE_GRID[chosen]


def _pitch_at(shank: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(n,) world pitch of the foot (toe up positive), radians, at (n,) ankle angles."""
    forward = shank[:, 2, 0] * np.cos(angles) + shank[:, 2, 2] * np.sin(angles)
    return np.arcsin(np.minimum(np.maximum(forward, -1.0), 1.0))  # np.clip's values at a third of its cost


def _swing_pitch(pitch: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """(n,) pitch in swing: from the last stance frame's to the next one's, by a smoothstep in frames
    (frames wrap around: the walk is periodic); stance frames keep theirs."""
    result = pitch.copy()
    n = len(pitch)
    if stance.all() or not stance.any():
        return result
    start = int(np.flatnonzero(stance)[0])
    order = np.roll(np.arange(n), -start)  # begins in stance
    frames = order[~stance[order]]
    runs = np.split(frames, np.flatnonzero(np.diff(np.flatnonzero(~stance[order])) > 1) + 1)
    for run in runs:
        before, after = (run[0] - 1) % n, (run[-1] + 1) % n
        x = (np.arange(len(run)) + 1) / (len(run) + 1)
        result[run] = pitch[before] + (pitch[after] - pitch[before]) * smoothstep(x)
    return result


def _contact_weight(walk: Retargeted, time: np.ndarray, side: str) -> np.ndarray:
    """(n,) how much a side's stance foot holds the pelvis up at its pitch: 1 in single support, 0 in
    swing, a smoothstep through each double support (so that the pelvis moves on without a jump as
    the support passes from one foot to the other)."""
    events = events_of(walk)
    other = "right" if side == "left" else "left"
    strike, off = events.times(side)
    stance = (off - strike) % walk.duration
    loading = (events.times(other)[1] - strike) % walk.duration  # to the other foot's toe off
    unloading = (off - events.times(other)[0]) % walk.duration  # from the other foot's strike
    since = np.mod(np.asarray(time, float) - strike, walk.duration)
    within = since <= stance
    rise = smoothstep(since / max(loading, 1e-9)) if loading < stance else np.ones_like(since)
    fall = smoothstep((stance - since) / max(unloading, 1e-9)) if unloading < stance else np.ones_like(since)
    return np.where(within, rise * fall, 0.0)


def root_heights(walk: Motion) -> np.ndarray:
    """(n_frames,) height of the pelvis centre above the ground, metres.

    The lowest at which every foot, its ankle within :data:`ANKLE_RANGE_DEG`, stays above the ground;
    and, when the database gives the feet's pitch (:func:`donor_pitch`), at least the height at which
    the support foot touches the ground at that pitch (as near as its ankle allows), weighed from one
    foot to the other through each double support (:func:`_contact_weight`): the heel rises as the
    donors' did. Without a pitch the support foot touches flat, or on its toes once the shank leans
    past the ankle's range."""
    chain = walk.chain
    clear, touch = [], np.zeros(len(walk.time))
    for side in ("left", "right"):
        ankle = getattr(chain, f"ankle_{side}")[:, 2]
        weight = _contact_weight(walk.retargeted, walk.time, side)
        for k in range(0, len(ankle), _CHUNK):
            part = slice(k, k + _CHUNK)
            lowest, _, nearest = _sole(walk, side, k)
            clear.append(-ankle[part] - lowest.max(axis=1))
            if nearest is not None:
                touch[part] += weight[part] * (-ankle[part] - lowest[np.arange(len(nearest)), nearest])
    frames = len(walk.time)
    clear = np.concatenate(clear)
    lowest_clear = np.maximum(clear[:frames], clear[frames:])
    return lowest_clear if walk.foot_pitch is None else np.maximum(lowest_clear, touch)


def donor_pitch(database: Database, walk: Retargeted) -> np.ndarray | None:
    """(PHASE_SAMPLES,) the foot's pitch in the world over the generated cycle (uniform grid of the
    left loop's phase), radians, toe up positive: the database walks' pitches (their ``foot``
    member) blended with the x axis's donors and weights (the step's, which give the loop its
    phases), each donor's cycle warped piecewise linearly so that its characteristic points fall on
    the loop's (point 2 the strike, point 4 the toe off); the donors without one are left out and the
    weights of the others renormalised; the blend's small non-closure (a measured cycle's last pitch
    is not quite its first: up to a degree) spread linearly over the cycle, so that the pitch is
    periodic and a loop's last frame equals its first whichever side of phase 1 it rounds to. None
    when no donor has one."""
    indices, weights = walk.chosen.choices["x"]
    key = (indices.tobytes(), weights.tobytes(), walk.loop_left.bounds.tobytes())
    pitch = walk.chosen.pool.remembered("donor_pitch", key, lambda: _donor_pitch(database, walk))
    return None if pitch is None else pitch.copy()


def _donor_pitch(database: Database, walk: Retargeted) -> np.ndarray | None:
    """:func:`donor_pitch`, computed (the same for every hypothesis of one step: the x donors and the
    loop's phases)."""
    from ..model.poulaine import PHASE_SAMPLES

    chosen = walk.chosen["x"]
    donors = chosen.get("blend", [{"walk": chosen["walk"], "weight": 1.0}])
    grid = np.linspace(0.0, 1.0, PHASE_SAMPLES)
    total, weight = np.zeros(PHASE_SAMPLES), 0.0
    for donor in donors:
        record = database.walks.record(database.walks.position(donor["walk"]))
        if "foot" not in record:
            continue
        warped = np.interp(grid, walk.loop_left.bounds, np.r_[record["model"]["phases"], 1.0])
        total += donor["weight"] * np.interp(warped, grid, record["foot"]["pitch_rad"])
        weight += donor["weight"]
    if weight == 0:
        return None
    pitch = total / weight
    return pitch - grid * (pitch[-1] - pitch[0])


def _wanted(walk: Motion, side: str) -> np.ndarray | None:
    """(n_frames,) the donors' foot pitch at a side's phases of the walk, radians, or None without one
    (computed once: the root's height and the ankle angles both follow it; the walk's times and
    foot pitch are set before either)."""
    if walk.foot_pitch is None:
        return None

    def make() -> np.ndarray:
        phase = np.mod(phases_of(walk.retargeted, walk.time, side), 1.0)
        return np.interp(phase, np.linspace(0.0, 1.0, len(walk.foot_pitch)), walk.foot_pitch)

    return walk.memo(f"wanted_{side}", make)


SWING_CLEARANCE = 0.015
"""The clearance the swing foot keeps from the ground where its ankle is high enough, at mid-swing
(a sine over the swing), metres: the toe's minimum clearance in walking, 1.3-1.6 cm (Winter 1992;
Begg et al. 2007)."""


def _swing_fraction(walk: Retargeted, time: np.ndarray, side: str) -> np.ndarray:
    """(n,) how far a side's foot is through its swing at the given times, from 0 at the toe off to 1 at
    the strike; NaN in stance."""
    strike, off = events_of(walk).times(side)
    swing = (strike - off) % walk.duration
    since = np.mod(np.asarray(time, float) - off, walk.duration)
    return np.where(since < swing, since / swing, np.nan)


def _swing_margin(walk: Retargeted, time: np.ndarray, side: str) -> np.ndarray:
    """(n,) the clearance a side's foot keeps from the ground: :data:`SWING_CLEARANCE` x sin(pi s) at the
    fraction s of its swing, 0 in stance; metres."""
    margin = SWING_CLEARANCE * np.sin(np.pi * _swing_fraction(walk, time, side))
    margin[np.isnan(margin)] = 0.0
    return margin


def _margin(walk: Motion, side: str) -> np.ndarray:
    """(n_frames,) :func:`_swing_margin` at a walk's frames (computed once: the ankle and toe angles
    both keep it)."""
    return walk.memo(f"margin_{side}", lambda: _swing_margin(walk.retargeted, walk.time, side), walk.time)


def toe_angles(walk: Motion) -> np.ndarray:
    """(n_frames, 2) toe extension angles (at the ball, positive up), radians, columns right and left:
    the least that keeps each toe tip above the ground, by :func:`_swing_margin` in swing (0 when the
    foot is clear of it; the toe angle grid is searched only in the frames where it is not, both
    sides' at once: :func:`_first_clear`)."""
    sides = ("right", "left")
    ball, forward, up = (np.concatenate(part) for part in zip(*(_toe_base(walk, side, _margin(walk, side))
                                                                for side in sides)))  # right's frames, then left's
    length = np.repeat([walk.feet[side].toes[0] for side in sides], len(walk.time))
    straight = _toe_tip_heights(ball, forward, up, length, _TOE_COS[:1], _TOE_SIN[:1])[:, 0]
    bent = np.flatnonzero(straight < -GROUND_ROUNDING)
    result = np.zeros(len(ball))
    if bent.size:
        result[bent] = _TOE_GRID[_first_clear(ball[bent], forward[bent], up[bent], length[bent])]
    return np.ascontiguousarray(result.reshape(len(sides), -1).T)


_TOE_STEP = 10
"""Cells of the toe angle grid in each step of its coarse search (:func:`_first_clear`): 1 deg."""


def _first_clear(ball: np.ndarray, forward: np.ndarray, up: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(m,) indices into the toe angle grid of the least angles whose toe tips are above the ground
    (the last angle where none is), for m frames' :func:`_toe_base` whose straight toe is below it
    and their (m,) toes' lengths (metres).

    The same as over the whole grid, found on every :data:`_TOE_STEP`-th angle first, then within the
    step before the first coarse angle that is clear: the tip's height is a sinusoid of the toe
    angle, which cannot have both a maximum and a minimum within the grid's 80 deg (they are 180 deg
    apart), as an angle clear before that step, the coarse angle after it below the ground and a later
    coarse angle clear would need (by far more than rounding errors: over a step of 1 deg a toe at
    least 1 cm long moves by more than a micrometre). The frames without a coarse angle clear are
    searched over the whole grid (a maximum between two coarse angles may be)."""
    coarse = _toe_tip_heights(ball, forward, up, length, _TOE_COS[::_TOE_STEP], _TOE_SIN[::_TOE_STEP])
    clear = coarse >= -GROUND_ROUNDING
    first = np.argmax(clear, axis=1)  # coarse index
    sure = clear[np.arange(len(first)), first] & (first > 0)
    result = np.empty(len(ball), dtype=np.intp)
    rows = np.flatnonzero(sure)
    cells = (first[rows] - 1)[:, None] * _TOE_STEP + np.arange(_TOE_STEP + 1)
    window = _toe_tip_heights(ball[rows], forward[rows], up[rows], length[rows], _TOE_COS[cells], _TOE_SIN[cells])
    result[rows] = cells[np.arange(len(rows)), np.argmax(window >= -GROUND_ROUNDING, axis=1)]
    if len(rows) < len(ball):
        others = np.flatnonzero(~sure)
        tip = _toe_tip_heights(ball[others], forward[others], up[others], length[others], _TOE_COS, _TOE_SIN)
        every = tip >= -GROUND_ROUNDING
        result[others] = np.where(every.any(axis=1), np.argmax(every, axis=1), _TOE_GRID.size - 1)
    return result


def _toe_base(walk: Motion, side: str, lowered: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A side's ball and foot at every frame, its root and ankle angles placed: the ball's world
    height less ``lowered`` ((n_frames,) or a float), metres, and the z components of the foot's
    forward (x) and up (z) axes in the world; three (n_frames,) float arrays."""
    def make() -> tuple[np.ndarray, np.ndarray]:
        foot = _shank(walk, side) @ ankle_rotation(walk.ankle_angles[:, ("right", "left").index(side)])
        return foot[:, 2, :], foot[:, 2, :] @ walk.feet[side].ball

    up, ball = walk.memo(f"foot_{side}", make, walk.ankle_angles, walk.feet[side])  # for toe_clearance too
    return walk.root[:, 2] + getattr(walk.chain, f"ankle_{side}")[:, 2] + ball - lowered, up[:, 0], up[:, 2]


def _toe_tip_heights(ball: np.ndarray, forward: np.ndarray, up: np.ndarray, length: float | np.ndarray,
                     cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """(m, k) world heights of a toe tip, metres, from m frames' :func:`_toe_base` (its three (m,)
    arrays) and the toes' length (metres: a float, or (m,) per frame), for the toe angles whose
    cosines and sines are (k,), (m, 1) or (m, k) arrays."""
    return ball[:, None] + np.reshape(length, (-1, 1)) * (forward[:, None] * cos + up[:, None] * sin)


def toe_clearance(walk: Motion) -> float | None:
    """The toe tips' lowest height in mid-swing (:data:`MID_SWING`), over both feet, metres: the
    walk's own, its root, ankle and toe angles placed (what :func:`feet_metrics` measures on its
    animation); None when no frame is in mid-swing."""
    lowest = []
    for column, side in enumerate(("right", "left")):
        swing = _swing_fraction(walk.retargeted, walk.time, side)
        mid = (swing >= MID_SWING[0]) & (swing <= MID_SWING[1])
        if mid.any():
            toe = walk.toe_angles[:, column:column + 1]
            tip = _toe_tip_heights(*_toe_base(walk, side), walk.feet[side].toes[0], np.cos(toe), np.sin(toe))
            lowest.append(float(tip[mid, 0].min()))
    return min(lowest) if lowest else None


def plan_feet(walk: Motion) -> np.ndarray:
    """(n_frames, 2) ankle angles of a walk whose root is placed, radians, columns ankle_angle_r and
    ankle_angle_l (OpenSim's order and sign: dorsiflexion positive); see :func:`foot_angles`."""
    chain = walk.chain
    columns = []
    for side in ("right", "left"):
        stance, early = stance_of(walk.retargeted, walk.time, side)
        wanted = _wanted(walk, side)
        if wanted is not None:  # heel down while the donors' foot is toe up, toes down once it pitches forward
            early = wanted >= 0.0
        margin = _margin(walk, side)
        ankle_z = walk.root[:, 2] + getattr(chain, f"ankle_{side}")[:, 2] - margin
        columns.append(foot_angles(walk, side, ankle_z, stance, stance & early, wanted))
    return np.stack(columns, axis=1)


MID_SWING = (0.25, 0.75)
"""The part of each swing (fractions of its duration from the toe off) over which the toe clearance
is the toe tip's lowest height (the swing's ends touch the ground at the toe off and the strike)."""


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) frame ranges where ``mask`` holds."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def feet_metrics(walk: Retargeted, time: np.ndarray, points: dict[str, tuple[np.ndarray, ...]]) -> dict[str, object]:
    """How well the feet keep to the ground, from their positions in an animation.

    Parameters
    ----------
    walk : Retargeted
        Gives the stance phases at ``time``.
    time : (n,) float array, seconds
    points : dict
        ``{"left" | "right": (ankle, heel, ball, toe)}``, each (n, 3) float array, world positions in
        metres (z up, ground at z = 0); ``toe`` is the toe tip.

    Returns
    -------
    dict
        ``{"left" | "right": {"stance_drift_mm", "toe_clearance_cm", "sole_gap_mm"}, "max_penetration_mm"}``:
        the largest horizontal travel of the ankle within one stance; the toe tip's lowest height in
        mid-swing (:data:`MID_SWING`); the largest height of the foot's lowest sole point (heel or
        ball) while it alone supports the body (flat foot and heel rise); the deepest any heel, ball or
        toe tip goes below the ground (0 when none does).
    """
    stance = dict(zip(("left", "right"), in_stance(walk, time)))
    result: dict[str, object] = {}
    deepest = 0.0
    for side, (ankle, heel, ball, toe) in points.items():
        drift = max((float(np.ptp(ankle[a:b, :2], axis=0).max()) for a, b in _runs(stance[side])), default=0.0)
        swing = _swing_fraction(walk, time, side)
        mid = (swing >= MID_SWING[0]) & (swing <= MID_SWING[1])
        sole = np.minimum(heel[:, 2], ball[:, 2])
        alone = stance[side] & ~stance["right" if side == "left" else "left"]
        result[side] = {"stance_drift_mm": drift / 1e-3,
                        "toe_clearance_cm": float(toe[mid, 2].min()) / 1e-2 if mid.any() else None,
                        "sole_gap_mm": float(sole[alone].max()) / 1e-3 if alone.any() else None}
        deepest = max(deepest, float(-min(sole.min(), toe[:, 2].min())))
    result["max_penetration_mm"] = deepest / 1e-3
    return result
