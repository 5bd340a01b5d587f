"""The arms' swing and the trunk's counter-rotation of a walk, for a character that has arms.

Each arm swings opposite its leg: the shoulder's flexion (the upper arm against the trunk's long
axis in the sagittal plane, positive forward) and the elbow's (the forearm against the upper arm,
positive flexed) over each side's cycle from its foot strike, from the database's walks that carry
their arms (their ``arms`` member: the shoulder and the elbow over 101 points of the cycle from the side's foot
strike) in this order:

1. the step's donors (the poulaine's x axis) that carry them, with their weights;
2. else the database's walks of the x walk's stance class that carry them, equally;
3. else every walk that carries them, equally;
4. else :data:`DEFAULT_SHOULDER_DEG` and :data:`DEFAULT_ELBOW_DEG`, stated in the record.

The trunk turns about the vertical against the pelvis by :data:`TRUNK_COUNTER` of the pelvis's
rotation (the thorax and the pelvis rotate in opposite directions in walking at free speed; the
trunk is not tilted or listed with the pelvis: it stays upright as it stands).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..database.walks import Database
    from .retarget import Retargeted

__all__ = ["ArmSwing", "arm_profile", "arm_swing", "ARMS", "DEFAULT_SHOULDER_DEG", "DEFAULT_ELBOW_DEG", "TRUNK_COUNTER",
           "PROFILE_SAMPLES"]

ARMS = ("swing", "none")
"""What a character's arms do: swing (this module's), or keep their bind pose."""
PROFILE_SAMPLES = 101
"""Points of an arm's profile: 0 to 100 % of its side's cycle from the foot strike."""
DEFAULT_SHOULDER_DEG = (-4.0, 12.0)
"""The default shoulder flexion, degrees: mean and amplitude of a cosine peaking at the other foot's
strike (the arm farthest forward when its leg is farthest back): a 24-degree swing about a slightly
extended arm, of the order gait studies report at free speed."""
DEFAULT_ELBOW_DEG = (20.0, 8.0)
"""The default elbow flexion, degrees: mean and amplitude, in phase with the shoulder's (the elbow bends
as the arm swings forward)."""
TRUNK_COUNTER = 1.0
"""The trunk's rotation about the vertical against the pelvis's, as a fraction of it (opposite)."""


@dataclass(frozen=True)
class ArmSwing:
    """The arms and trunk of a walk at its frames.

    Attributes
    ----------
    shoulder : (n_frames, 2) float array, radians
        Shoulder flexion, columns left and right (positive forward).
    elbow : (n_frames, 2) float array, radians
        Elbow flexion, columns left and right (positive flexed).
    trunk : (n_frames,) float array, radians
        The trunk's rotation about the vertical (internal z, positive to the left), in the world.
    source : str
        Where the profiles come from.
    """

    shoulder: np.ndarray
    elbow: np.ndarray
    trunk: np.ndarray
    source: str


def _default_profile() -> tuple[np.ndarray, np.ndarray, str]:
    phase = np.linspace(0.0, 1.0, PROFILE_SAMPLES)
    wave = np.cos(2.0 * np.pi * (phase - 0.5))
    shoulder = np.radians(DEFAULT_SHOULDER_DEG[0] + DEFAULT_SHOULDER_DEG[1] * wave)
    elbow = np.radians(DEFAULT_ELBOW_DEG[0] + DEFAULT_ELBOW_DEG[1] * wave)
    return shoulder, elbow, (f"the default, shoulder {DEFAULT_SHOULDER_DEG[0]:g} +/- {DEFAULT_SHOULDER_DEG[1]:g} deg, "
                             f"elbow {DEFAULT_ELBOW_DEG[0]:g} +/- {DEFAULT_ELBOW_DEG[1]:g} deg (no walk of the "
                             "database carries its arms)")


def _mean_arms(records: list[tuple[dict, float]]) -> tuple[np.ndarray, np.ndarray]:
    """The weighted mean of walks' ``arms`` curves ((record, weight) pairs), each resampled over
    :data:`PROFILE_SAMPLES` points of its cycle."""
    grid = np.linspace(0.0, 1.0, PROFILE_SAMPLES)
    total = sum(weight for _, weight in records)
    curves = []
    for name in ("shoulder_rad", "elbow_rad"):
        curves.append(sum(weight * np.interp(grid, np.linspace(0.0, 1.0, len(record["arms"][name])),
                                             np.asarray(record["arms"][name], float))
                          for record, weight in records) / total)
    return curves[0], curves[1]


def arm_profile(database: Database, walk: Retargeted) -> tuple[np.ndarray, np.ndarray, str]:
    """The shoulder's and the elbow's flexion over a side's cycle from its foot strike, (PROFILE_SAMPLES,)
    each, radians, and where they come from (see the module's doc), for a retargeted walk."""
    walks = database.walks
    chosen = walk.chosen["x"]
    donors = chosen.get("blend", [{"walk": chosen["walk"], "weight": 1.0}])
    picked = [(walks.record(walks.position(d["walk"])), float(d["weight"])) for d in donors]
    picked = [(record, weight) for record, weight in picked if "arms" in record and weight > 0.0]
    how = "the step's donors"
    if not picked:
        carrying = [walks.record(k) for k in range(len(walks)) if "arms" in walks.record(k)]
        same = [record for record in carrying if record["stance_class"] == chosen.get("stance_class")]
        picked, how = ([(record, 1.0) for record in same], f"the database's {chosen.get('stance_class')} walks") if same \
            else ([(record, 1.0) for record in carrying], "the database's walks")
    if not picked:
        return _default_profile()
    shoulder, elbow = _mean_arms(picked)
    names = ", ".join(sorted({record["id"] for record, _ in picked})[:6]) + (" ..." if len(picked) > 6 else "")
    return shoulder, elbow, f"{how} that carry their arms ({len(picked)}: {names})"


def arm_swing(database: Database, walk: Retargeted, time: np.ndarray, pelvis_rotation: np.ndarray) -> ArmSwing:
    """The arms and trunk of a walk at its frames (see the module's doc).

    Parameters
    ----------
    database : Database
    walk : Retargeted
        The walk as timed (its contact plan's): its donors, duration and left foot strike.
    time : (n_frames,) float array, seconds
    pelvis_rotation : (n_frames,) float array, radians
        The pelvis's rotation DOF at those frames.
    """
    from .stance import events_of  # deferred: the command line reads ARMS at start-up

    shoulder, elbow, source = arm_profile(database, walk)
    strike = events_of(walk).strike_time
    grid = np.linspace(0.0, 1.0, PROFILE_SAMPLES)
    columns = {"shoulder": [], "elbow": []}
    for offset in (0.0, 0.5):  # the left's cycle from its strike, the right's half a cycle later
        phase = np.mod((time - strike) / walk.duration - offset, 1.0)
        columns["shoulder"].append(np.interp(phase, grid, shoulder))
        columns["elbow"].append(np.interp(phase, grid, elbow))
    trunk = -TRUNK_COUNTER * pelvis_rotation
    return ArmSwing(np.stack(columns["shoulder"], axis=1), np.stack(columns["elbow"], axis=1), trunk, source)
