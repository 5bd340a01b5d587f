"""A walk's measured sagittal angles: the leg's (hip, knee, ankle) and the arm's (shoulder, elbow).

Signs (:data:`gaitexport.capture.trial.SIGNALS`, docs/database.md "The walk's angles"), radians:

* hip: the thigh (hip to knee centre) against the vertical in the sagittal plane, positive when the
  knee is ahead of the hip: the paper's hip angle, the chain's ``pelvis_tilt + hip_flexion``. It is
  the one hip angle every source gives without its own pelvis frame (Plug-in Gait's ASIS-PSIS line,
  Gait2392's pelvis, an ASF root differ by about 10 degrees standing): from Plug-in Gait,
  ``HipAngles[0] - PelvisAngles[0]`` (hip flexion relative to the pelvis less its anterior tilt);
  from a ``.mot``, ``pelvis_tilt + hip_flexion`` (Gait2392's pelvis tilt is posterior positive);
* knee: flexion, the shank against the prolongation of the thigh, positive flexed (the chain's
  ``-knee_angle``);
* ankle: dorsiflexion, the foot against the shank, positive toe up, 0 at the neutral standing foot
  (Plug-in Gait's and Gait2392's own zero; from heel and toe markers, the foot flat with the shank
  vertical: :func:`centre_angles`);
* shoulder: the upper arm (shoulder to elbow) against the trunk's long axis (its top, C7 or the
  neck, to the pelvis centre) in the sagittal plane, positive with the elbow forward (flexion);
* elbow: flexion, the forearm against the prolongation of the upper arm, positive flexed.

Where a file gives them (Plug-in Gait model outputs, a ``.mot``'s coordinates) the readers put them
in :attr:`Trial.signals`; otherwise :func:`centre_angles` measures them per cycle from the joint
centres and the trial's other points, in the cycle's frame (x forward, y left, z up).
:func:`gaitexport.capture.members.angles_members` samples either over 101 points from the side's foot
strike.
"""

from __future__ import annotations

import numpy as np

__all__ = ["centre_angles", "at_samples", "filled", "flat_median", "sagittal_inclination", "included_angle", "ANGLE_SAMPLES",
           "FLAT_FOOT", "MAX_UNSEEN"]

ANGLE_SAMPLES = 101
"""Points of a walk's angle curves: 0 to 100 % of the cycle from the side's foot strike."""
FLAT_FOOT = (0.15, 0.40)
"""The part of stance (fractions of the way from foot strike to toe off) where the foot is flat
(Perry 1992: foot flat at 7-12 % of the cycle, heel rise from 31 %, of a stance 0-62 %): the heel and
toe markers' pitch there is the neutral foot's."""
MAX_UNSEEN = 0.1
"""The largest share of a cycle's samples an angle may be unseen in (interpolated over); beyond it the
angle is absent."""


def sagittal_inclination(vectors: np.ndarray) -> np.ndarray:
    """(n,) the angle of (n, 3) vectors (x forward, z up) from the downward vertical in the sagittal
    (x, z) plane, radians, positive when the vector's end is ahead of its start."""
    return np.arctan2(vectors[:, 0], -vectors[:, 2])


def included_angle(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(n,) the angle between (n, 3) vectors ``first`` (prolonged) and ``second``, radians in [0, pi]: the
    flexion of a hinge from its proximal segment's vector to its distal one's."""
    cross = np.linalg.norm(np.cross(first, second), axis=1)
    return np.arctan2(cross, np.sum(first * second, axis=1))


def _foot_pitch(heel: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """(n,) the heel-to-toe line against the horizontal, toe up positive (frame x forward, z up)."""
    line = toe - heel
    return np.arctan2(line[:, 2], np.hypot(line[:, 0], line[:, 1]))


def flat_median(values: np.ndarray, strike: float, off: float) -> float:
    """The median of a cycle's (n,) values over :data:`FLAT_FOOT` of its stance (phases of the cycle)."""
    phases = np.linspace(0.0, 1.0, len(values))
    stance = (off - strike) % 1.0
    flat = np.mod(strike + stance * np.linspace(*FLAT_FOOT, 25), 1.0)
    return float(np.median(np.interp(flat, phases, values)))


def centre_angles(joints: dict[str, np.ndarray], side: str, strike: float, off: float) -> dict[str, np.ndarray]:
    """The sagittal angles of one side over a cycle, from joint centres and the trial's other points.

    Parameters
    ----------
    joints : dict of str to (n, 3) float arrays, metres
        In the cycle's frame (x forward, y left, z up): ``pelvis``, ``hip_<side>``, ``knee_<side>``,
        ``ankle_<side>``, and any of ``point:heel_<side>``, ``point:toe_<side>``,
        ``point:shoulder_<side>``, ``point:elbow_<side>``, ``point:wrist_<side>``, ``point:trunk_top``.
    side : {"left", "right"}
    strike, off : float
        The cycle's foot strike and foot off, phases in [0, 1).

    Returns
    -------
    dict of str to (n,) float arrays, radians
        ``hip`` and ``knee`` always; ``ankle`` with the heel and toe points (dorsiflexion: the foot's
        pitch less its median over the flat foot, less the shank's inclination); ``shoulder`` with
        the trunk's top, the shoulder and the elbow; ``elbow`` with the shoulder, elbow and wrist.
        NaN where a point is unseen.
    """
    def point(name: str) -> np.ndarray | None:
        return joints.get(f"point:{name}")

    thigh = joints[f"knee_{side}"] - joints[f"hip_{side}"]
    shank = joints[f"ankle_{side}"] - joints[f"knee_{side}"]
    with np.errstate(all="ignore"):
        femur, tibia = sagittal_inclination(thigh), sagittal_inclination(shank)
        found = {"hip": femur, "knee": femur - tibia}
        heel, toe = point(f"heel_{side}"), point(f"toe_{side}")
        if heel is not None and toe is not None:
            pitch = _foot_pitch(heel, toe)
            seen = filled(pitch)
            if seen is not None:
                found["ankle"] = pitch - flat_median(seen, strike, off) - tibia
        top, shoulder, elbow, wrist = (point(name) for name in ("trunk_top", f"shoulder_{side}", f"elbow_{side}",
                                                                f"wrist_{side}"))
        if top is not None and shoulder is not None and elbow is not None:
            found["shoulder"] = sagittal_inclination(elbow - shoulder) - sagittal_inclination(joints["pelvis"] - top)
        if shoulder is not None and elbow is not None and wrist is not None:
            found["elbow"] = included_angle(elbow - shoulder, wrist - elbow)
    return found


def filled(values: np.ndarray) -> np.ndarray | None:
    """(n,) values with unseen (NaN) samples interpolated; None when more than :data:`MAX_UNSEEN` are unseen."""
    seen = np.isfinite(values)
    if seen.sum() < max(2, (1.0 - MAX_UNSEEN) * len(values)):
        return None
    index = np.arange(len(values))
    return np.interp(index, index[seen], values[seen])


def at_samples(values: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """A trial's per-frame values at a cycle's samples (:attr:`Cycle.samples`).

    Parameters
    ----------
    values : (n_frames, ...) float array (NaN where unseen)
    samples : (n,) float array
        Trial samples: whole ones taken as they are, fractional ones (a bridged loop's) interpolated
        between their neighbours, NaN ones NaN.

    Returns
    -------
    (n, ...) float array
    """
    out = np.full((len(samples), *values.shape[1:]), np.nan)
    known = np.isfinite(samples) & (samples >= 0) & (samples <= len(values) - 1)
    whole = known & (samples == np.round(samples))
    out[whole] = values[samples[whole].astype(int)]
    part = np.flatnonzero(known & ~whole)
    if len(part):
        low = np.floor(samples[part]).astype(int)
        weight = (samples[part] - low).reshape(-1, *([1] * (values.ndim - 1)))
        out[part] = (1.0 - weight) * values[low] + weight * values[np.minimum(low + 1, len(values) - 1)]
    return out
