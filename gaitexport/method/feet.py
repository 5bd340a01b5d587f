"""The feet: their pitch from the database, the ankle and toe angles that give the planned feet
(:mod:`gaitexport.method.contacts`) on the solved legs, and the feet's figures.

The pitch over the cycle comes from the database's walks (their heel and toe markers, their ankle
angles: :mod:`gaitexport.capture.foot_pitch`), blended with the step's donors and weights
(:func:`donor_pitch`); a database without foot data gives a textbook profile (:func:`textbook_pitch`).
The foot's orientation in the world is planned (along the walking direction, without roll, at that
pitch); the ankle joint is what turns the shank's orientation, as the inverse kinematics solved it,
into the foot's (:func:`ankle_rotations`): its dorsiflexion (about the shank's -y axis, the ankle
angle of the tables and OpenSim's ``ankle_angle``) and what the chain's 1-DOF ankle cannot hold, the
foot's small turn and tilt against the shank (the tibia's rotation over the subtalar joint: the
foot stays planted while the shank turns over it). The toes stay flat on the ground while the heel
is up, and bend in swing only as far as keeps their tip :data:`~gaitexport.method.contacts.SWING_CLEARANCE`
(x sin^2 of the swing's progress) above the ground (:func:`toe_angles`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..model.chain import chain_rotations
from ..model.foot import Foot, default_foot
from ..model.interpolation import interp_rows
from ..model.poulaine import PHASE_SAMPLES
from .contacts import SIDES, Pitch, pitch_rotation, settled_events_many

if TYPE_CHECKING:
    from ..database.walks import Database
    from ..targets.target import Target
    from .contacts import ContactPlan, Placement
    from .motion import Motion
    from .retarget import Retargeted

__all__ = ["feet_of", "donor_pitch", "foot_pitch", "settled_with_pitch", "settled_with_pitches", "textbook_pitch", "ankle_rotations", "toe_angles", "toe_clearance", "foot_points", "contact_events", "feet_metrics", "solved_at",
           "ANKLE_RANGE_DEG", "MID_SWING", "CONTACT_HEIGHT", "TOE_RANGE_DEG"]

ANKLE_RANGE_DEG = (-40.0, 30.0)
"""OpenSim Gait2392's ankle_angle range, degrees (plantarflexion negative): the plausibility warnings
name a walk whose ankle leaves it."""
TOE_RANGE_DEG = (0.0, 80.0)
"""The toes' extension at the ball, degrees: from straight to the metatarsophalangeal joint's limit."""
MID_SWING = (0.25, 0.75)
"""The part of each swing (fractions of its duration from the toe off) over which the toe clearance
is the toe tip's lowest height (the swing's ends touch the ground at the toe off and the strike)."""
CONTACT_HEIGHT = 0.003
"""A foot point this close to the ground (metres) or closer counts as on it: the threshold at which
the events are read from the motion and the contact points' drift is measured (a marker-height
rule, as kinematic event detection uses when no force plate is at hand)."""


def feet_of(target: Target) -> dict[str, Foot]:
    """The target's feet by side: its own (:attr:`~gaitexport.targets.target.Target.feet`: measured from
    a character, or their lengths given), else the default proportions of its legs
    (:func:`gaitexport.model.foot.default_foot`)."""
    if target.feet is not None:
        return dict(target.feet)
    skeleton = target.skeleton
    return {side: default_foot(leg, skeleton.leg_length)
            for side, leg in (("left", skeleton.leg_left), ("right", skeleton.leg_right))}


def donor_pitch(database: Database, walk: Retargeted) -> np.ndarray | None:
    """(PHASE_SAMPLES,) the foot's pitch in the world over the generated cycle (uniform grid of the
    left loop's phase), radians, toe up positive: the database walks' pitches (their ``foot``
    member) blended with the x axis's donors and weights (the step's, which give the loop its
    phases), each donor's cycle warped piecewise linearly so that its characteristic points fall on
    the loop's; the donors without one are left out and the weights of the others renormalised; the
    blend's small non-closure (a measured cycle's last pitch is not quite its first: up to a degree)
    spread linearly over the cycle, so that the pitch is periodic. None when no donor has one."""
    indices, weights = walk.chosen.choices["x"]
    key = (indices.tobytes(), weights.tobytes(), walk.loop_left.bounds.tobytes())
    pitch = walk.chosen.pool.remembered("donor_pitch", key, lambda: _donor_pitch(database, walk))
    return None if pitch is None else pitch.copy()


def _donor_pitch(database: Database, walk: Retargeted) -> np.ndarray | None:
    """:func:`donor_pitch`, computed (the same for every hypothesis of one step: the x donors and the
    loop's phases)."""
    chosen = walk.chosen["x"]
    donors = chosen.get("blend", [{"walk": chosen["walk"], "weight": 1.0}])
    records = [(database.walks.record(database.walks.position(donor["walk"])), donor["weight"]) for donor in donors]
    kept = [(record, weight) for record, weight in records if "foot" in record]
    if not kept:
        return None
    grid = np.linspace(0.0, 1.0, PHASE_SAMPLES)
    rows = np.repeat(np.arange(len(kept)), PHASE_SAMPLES)
    ends = np.array([np.append(record["model"]["phases"], 1.0) for record, _ in kept])
    warped = interp_rows(np.tile(grid, len(kept)), rows, np.broadcast_to(walk.loop_left.bounds, ends.shape), ends)
    pitches = np.array([record["foot"]["pitch_rad"] for record, _ in kept])
    values = interp_rows(warped, rows, np.broadcast_to(grid, pitches.shape), pitches).reshape(pitches.shape)
    total, weight = np.zeros(PHASE_SAMPLES), 0.0
    for (_, donor_weight), value in zip(kept, values):  # summed in the donors' order, as they are weighed
        total += donor_weight * value
        weight += donor_weight
    if weight == 0:
        return None
    pitch = total / weight
    return pitch - grid * (pitch[-1] - pitch[0])


_TEXTBOOK = ((0.0, 18.0), (0.12, 0.0), (0.40, 0.0), (1.0, -40.0), (1.15, -45.0), (1.55, 20.0))
"""A healthy adult's foot pitch, degrees, at fractions of the stance from the strike (1: the foot off)
and, beyond 1, of the swing past it (2: the next strike): 18 deg toe up at the strike, flat from 12 %
to 40 % of the stance (the ankle rocker: Perry & Burnfield), 40 deg toe down at the foot off and 45
deg at 15 % of the swing, 20 deg toe up before the strike (the default database's walks: +13 to +24
deg at the strike, -48 to -62 deg at their recorded foot off, which comes a little after the instant
the feet can leave: :func:`gaitexport.method.contacts.settled_events`)."""


def textbook_pitch(walk: Retargeted) -> np.ndarray:
    """(PHASE_SAMPLES,) :data:`_TEXTBOOK`'s pitch over the left loop's phases, radians (periodic), for a
    database without foot data: the knots placed by the walk's stance events, joined linearly."""
    strike, off = walk.strike_phase, walk.off_phase
    stance = (off - strike) % 1.0
    knots = [strike + (f * stance if f <= 1.0 else stance + (f - 1.0) * (1.0 - stance)) for f, _ in _TEXTBOOK]
    values = np.radians([v for _, v in _TEXTBOOK])
    phases = np.mod(knots, 1.0)
    order = np.argsort(phases)
    grid = np.linspace(0.0, 1.0, PHASE_SAMPLES)
    return np.interp(grid, phases[order], values[order], period=1.0)


def foot_pitch(database: Database, walk: Retargeted) -> Pitch:
    """The feet's pitch of a retargeted walk: its donors' (:func:`donor_pitch`), else the textbook's,
    flat in mid-stance (:meth:`gaitexport.method.contacts.Pitch.of`)."""
    return _pitch_of(walk, donor_pitch(database, walk))


def _pitch_of(walk: Retargeted, samples: np.ndarray | None) -> Pitch:
    """:func:`foot_pitch` of a walk whose donors' pitch is ``samples`` (:func:`donor_pitch`)."""
    return Pitch.of(textbook_pitch(walk) if samples is None else samples, walk.strike_phase, walk.off_phase)


def settled_with_pitch(database: Database, walk: Retargeted, feet: dict[str, Foot]) -> tuple[Retargeted, Pitch]:
    """The walk with its events settled where its ``feet`` can take them
    (:func:`~gaitexport.method.contacts.settled_events`, at its donors' pitch), and its feet's pitch
    then (:func:`foot_pitch`: the flat part of the stance follows the settled events): how the main
    command and the validation plan a walk."""
    settled, pitches = settled_with_pitches(database, [walk], [feet])
    return settled[0], pitches[0]


def settled_with_pitches(database: Database, walks: Sequence[Retargeted],
                         feet: Sequence[dict[str, Foot]]) -> tuple[list[Retargeted], list[Pitch]]:
    """:func:`settled_with_pitch` of each walk with its feet, their events settled all at once."""
    donors = [donor_pitch(database, walk) for walk in walks]  # the same once settled: the x donors and the loop's phases
    settled = settled_events_many(walks, feet, [_pitch_of(walk, samples) for walk, samples in zip(walks, donors)])
    return settled, [_pitch_of(walk, samples) for walk, samples in zip(settled, donors)]


def ankle_rotations(shanks: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ankle joint that turns a shank into its planned foot.

    Parameters
    ----------
    shanks : (n, 3, 3) float array
        The shank's rotations in the world (:func:`gaitexport.model.chain.chain_rotations`).
    pitch : (n,) float array, radians
        The foot's planned pitch (along the walking direction, without roll).

    Returns
    -------
    rotations : (n, 3, 3) float array
        The ankle joint's rotation in the shank's frame: ``shank^T foot``.
    angles : (n,) float array, radians
        Its dorsiflexion: the foot's forward axis against the shank's, about the shank's -y axis
        (positive lifts the toe, OpenSim's ``ankle_angle``).
    """
    feet = pitch_rotation(pitch)
    local = np.swapaxes(shanks, 1, 2) @ feet
    return local, np.arctan2(local[:, 2, 0], local[:, 0, 0])


def toe_angles(placement: Placement, plan: ContactPlan) -> np.ndarray:
    """(n, 2) the toes' extension at the ball, radians, columns right and left, of a placement of a
    plan: on the ground, flat (the extension that cancels the foot's
    toe-down pitch); in swing, the least that keeps the tip the swing's margin above the ground, and
    after the foot off :func:`_toe_lift` (0 once the straight toe clears them), within :data:`TOE_RANGE_DEG`."""
    columns = []
    for side in ("right", "left"):
        k = SIDES.index(side)
        pitch, ball = placement.pitch[:, k], placement.ball_height[:, k]
        margin = np.maximum(placement.margin[:, k], _toe_lift(placement.swing[:, k] * plan.swing_duration))
        reach, dip = _toe_reach(plan.feet[side])
        clear = np.arcsin(np.clip((margin - ball) / reach, -1.0, 1.0)) - (pitch + dip)
        bent = np.where(placement.stance[:, k], -pitch, clear)
        columns.append(np.clip(bent, *np.radians(TOE_RANGE_DEG)))
    return np.stack(columns, axis=1)


def _toe_reach(foot: Foot) -> tuple[float, float]:
    """The toe tip's distance from the ball, metres, and the angle below the sole's line at which it lies
    from it when the toes are straight, radians (0 when the ball is on the sole)."""
    toes = foot.toes
    return float(np.hypot(toes[0], toes[2])), float(np.arctan2(toes[2], toes[0]))


TOE_LIFT = (100.0, 0.01)
"""How the toe tip leaves the ground at the foot off: at least as high as it would rise at this upward
acceleration (m/s^2) from rest, up to this height (m). The foot leaves the ground without a jump in its
speed, so that its ball rises slowly at first; the toes, folding back, lift the tip over the first 3 mm
within a frame at 120 frames per second (a person's toe leaves the ground within a few milliseconds)."""


def _toe_lift(seconds: np.ndarray) -> np.ndarray:
    """(n,) the toe tip's least height, metres, at (n,) seconds after the foot off (NaN on the ground: 0)."""
    acceleration, height = TOE_LIFT
    return np.where(np.isnan(seconds), 0.0, np.minimum(0.5 * acceleration * np.nan_to_num(seconds) ** 2, height))


def toe_clearance(placement: Placement, toes: np.ndarray, feet: dict[str, Foot]) -> float | None:
    """The toe tips' lowest height in mid-swing (:data:`MID_SWING`) over both feet, metres, of a placement
    and its (n, 2) toe angles (columns right and left); None when no instant is in mid-swing."""
    lowest = []
    for k, side in enumerate(SIDES):
        mid = (placement.swing[:, k] >= MID_SWING[0]) & (placement.swing[:, k] <= MID_SWING[1])
        if mid.any():
            bend = toes[mid, 1 - k]
            reach, dip = _toe_reach(feet[side])
            tip = placement.ball_height[mid, k] + reach * np.sin(placement.pitch[mid, k] + bend + dip)
            lowest.append(float(tip.min()))
    return min(lowest) if lowest else None


def foot_points(placement: Placement, toes: np.ndarray, feet: dict[str, Foot]) -> dict[str, tuple[np.ndarray, ...]]:
    """Per side, the (n, 3) world positions of the heel, the ball and the toe tip, metres, of a placement
    and its (n, 2) toe angles (columns right and left): where the plan puts them (the written rig's are
    these within the inverse kinematics' tolerance)."""
    points = {}
    for k, side in enumerate(SIDES):
        ankle = placement.root + (placement.left if side == "left" else placement.right)
        turned = pitch_rotation(placement.pitch[:, k])
        ball = ankle + turned @ feet[side].ball
        bent = pitch_rotation(placement.pitch[:, k] + toes[:, 1 - k])
        points[side] = (ankle + turned @ feet[side].heel, ball, ball + bent @ feet[side].toes)
    return points


def contact_events(time: np.ndarray, points: dict[str, tuple[np.ndarray, ...]],
                   refine: Callable[[np.ndarray], dict[str, tuple[np.ndarray, ...]]] | None = None
                   ) -> list[tuple[float, str, str]]:
    """The gait events of feet moving over the ground: ``(time, side, kind)``, kind ``foot_strike``
    where a foot's lowest point (heel, ball or toe tip) comes within :data:`CONTACT_HEIGHT` of the
    ground, ``foot_off`` where it leaves it, sorted by time.

    Parameters
    ----------
    time : (n,) float array, seconds
    points : dict
        Per side, the (n, 3) world positions of the heel, the ball and the toe tip at ``time``.
    refine : callable, optional
        The same points at any (m,) instants: the crossing is then found on :data:`_REFINED`
        instants from the frame before the two of ``time`` that bracket it to the frame after (the one
        nearest the frames' own crossing; else linearly between the two frames).
    """
    crossings = []  # per crossing: (its side, landing, the frame before and after its two, the frames' instant)
    for side, parts in points.items():
        lowest = _lowest(parts)
        on = lowest <= 0.0
        for k in np.flatnonzero(on[1:] != on[:-1]):
            crossings.append((side, bool(on[k + 1]), time[max(k - 1, 0)], time[min(k + 2, len(time) - 1)],
                              _crossing_time(time[k:k + 2], lowest[k:k + 2])))
    instants = [crossing[-1] for crossing in crossings]
    if refine is not None and crossings:
        instants = _refined(refine, crossings)
    return sorted((float(instant), side, "foot_strike" if landing else "foot_off")
                  for instant, (side, landing, *_) in zip(instants, crossings))


def _refined(refine: Callable[[np.ndarray], dict[str, tuple[np.ndarray, ...]]],
             crossings: list[tuple[str, bool, float, float, float]]) -> list[float]:
    """Per crossing ``(side, landing, start, end, guess)``, the instant in [start, end] at which its foot's
    lowest point crosses :data:`CONTACT_HEIGHT` the way ``landing`` says, nearest ``guess``: on
    :data:`_REFINED` instants, then as many within the pair that bracket it (a few nanoseconds); ``guess``
    when the points never cross there. Every crossing's instants are asked of ``refine`` at once, each
    round (its points at an instant do not depend on the other instants asked)."""
    found = [guess for *_, guess in crossings]
    windows = {k: (start, end) for k, (_, _, start, end, _) in enumerate(crossings)}
    for _ in range(2):
        if not windows:
            break
        near = {k: np.linspace(start, end, _REFINED) for k, (start, end) in windows.items()}
        feet = refine(np.concatenate(list(near.values())))
        for slot, (k, instants) in enumerate(near.items()):
            side, landing = crossings[k][:2]
            heights = _lowest(tuple(part[slot * _REFINED:(slot + 1) * _REFINED] for part in feet[side]))
            pairs = [j for j in np.flatnonzero((heights[1:] <= 0.0) != (heights[:-1] <= 0.0))
                     if (heights[j + 1] <= 0.0) == landing]
            if not pairs:
                del windows[k]
                continue
            j = min(pairs, key=lambda j: abs(_crossing_time(instants[j:j + 2], heights[j:j + 2]) - found[k]))
            found[k], windows[k] = _crossing_time(instants[j:j + 2], heights[j:j + 2]), (instants[j], instants[j + 1])
    return found


def _crossing_time(instants: np.ndarray, heights: np.ndarray) -> float:
    """The instant between two at which a height, linear between them, crosses 0."""
    a, b = heights
    return float(instants[0] + (instants[1] - instants[0]) * (a / (a - b) if a != b else 0.0))


_REFINED = 65
"""Instants between two frames on which an event's crossing is found (:func:`contact_events`)."""


def _lowest(parts: tuple[np.ndarray, ...]) -> np.ndarray:
    """(n,) the lowest of a foot's points' heights less :data:`CONTACT_HEIGHT`."""
    return np.min([part[:, 2] for part in parts], axis=0) - CONTACT_HEIGHT


def solved_at(walk: Motion, time: np.ndarray) -> tuple[np.ndarray, np.ndarray, Placement]:
    """A walk solved again at other instants: its plan there (:meth:`ContactPlan.at`), the inverse
    kinematics on the plan's targets with the walk's settings, and the ankles that give the planned
    feet. Returns the (n, 11) angles, the (n, 2) ankle angles (columns right and left), radians, and
    the placement."""
    from .ik import solve  # deferred: the solver's tables load when a walk is solved again

    placement = walk.plan.at(time)
    ik = solve(walk.target.skeleton, placement.left, placement.right, walk.ik.settings)
    shanks = chain_rotations(ik.angles)
    ankles = [ankle_rotations(shanks[f"shank_{side}"], placement.pitch[:, SIDES.index(side)])[1]
              for side in ("right", "left")]
    return ik.angles, np.stack(ankles, axis=1), placement


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) frame ranges where ``mask`` holds."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _drift(point: np.ndarray) -> float:
    """The largest horizontal travel, metres, of a (n, 3) point from where it came within
    :data:`CONTACT_HEIGHT` of the ground while it stays so."""
    on = point[:, 2] <= CONTACT_HEIGHT
    return max((float(np.max(np.linalg.norm(point[a:b, :2] - point[a, :2], axis=1))) for a, b in _runs(on)),
               default=0.0)


def feet_metrics(time: np.ndarray, swing: dict[str, np.ndarray], points: dict[str, tuple[np.ndarray, ...]],
                 lowest: float | None) -> dict[str, object]:
    """How the feet keep to the ground, from their positions in an animation.

    Parameters
    ----------
    time : (n,) float array, seconds
    swing : dict of str to (n,) float array
        Per side, how far through its swing the foot is (0 at the foot off, 1 at the strike; NaN on
        the ground).
    points : dict
        ``{"left" | "right": (heel, ball, toe)}``, each (n, 3) float array, world positions in metres
        (z up, ground at z = 0); ``toe`` is the toe tip.
    lowest : float or None
        The lowest vertex of the feet's meshes over the animation, metres (None: no mesh).

    Returns
    -------
    dict
        ``{"left" | "right": {"heel_drift_mm", "ball_drift_mm", "toe_drift_mm", "toe_clearance_cm"},
        "max_penetration_mm", "lowest_vertex_mm"}``: each contact point's largest horizontal travel
        while within :data:`CONTACT_HEIGHT` of the ground; the toe tip's lowest height in mid-swing
        (:data:`MID_SWING`); the deepest any heel, ball or toe tip goes below the ground (0 when none
        does); and the lowest vertex of the feet's meshes.
    """
    result: dict[str, object] = {}
    deepest = 0.0
    for side, (heel, ball, toe) in points.items():
        mid = (swing[side] >= MID_SWING[0]) & (swing[side] <= MID_SWING[1])
        result[side] = {"heel_drift_mm": _drift(heel) / 1e-3, "ball_drift_mm": _drift(ball) / 1e-3,
                        "toe_drift_mm": _drift(toe) / 1e-3,
                        "toe_clearance_cm": float(toe[mid, 2].min()) / 1e-2 if mid.any() else None}
        deepest = max(deepest, -float(min(heel[:, 2].min(), ball[:, 2].min(), toe[:, 2].min())))
    result["max_penetration_mm"] = deepest / 1e-3
    result["lowest_vertex_mm"] = None if lowest is None else lowest / 1e-3
    return result
