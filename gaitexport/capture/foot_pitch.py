"""The foot's pitch over a captured gait cycle, for the database (a walk's ``foot`` member).

* From the heel and toe points of a marker trial (C3D, ``.trc``: the label maps' ``heel`` and
  ``toe`` landmarks, Plug-in Gait's ``LHEE``/``LTOE``, OpenSim's ``LCAL``/``LMT2``, ...): the pitch
  of the heel-to-toe line against the horizontal, toe up positive. The vertical is the lab axis
  along which the pelvis is farthest above the ankles (as for the cycles).
* From an OpenSim ``.mot`` table's recorded ``ankle_angle_l``/``_r``: the sum of the sagittal
  rotations from the ground to the foot (``pelvis_tilt + hip_flexion + knee_angle + ankle_angle``,
  all about the same axis in Gait2392's conventions; hip adduction and rotation left out), which is
  the trial's hip signal less its knee's plus its ankle's (:mod:`gaitexport.capture.angles`).

Either at every sample of the cycle (the trial's samples it is made of, :attr:`Cycle.samples`),
less its median over the flat-foot part of stance (:data:`~gaitexport.capture.angles.FLAT_FOOT`), since the markers sit at
different heights on the foot and a model's foot frame need not be level at 0. Other formats, and
cycles where a marker is unseen for more than :data:`~gaitexport.capture.angles.MAX_UNSEEN` of the samples, have none.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .angles import at_samples, filled, flat_median

if TYPE_CHECKING:
    from .cycles import Cycle
    from .trial import Trial

__all__ = ["foot_member"]


def foot_member(cycle: Cycle, trial: Trial, samples: int) -> dict[str, Any]:
    """``{"foot": {"pitch_rad": (samples,) list, "markers": [heel, toe]}}``, the pitch on the uniform
    phase grid of the cycle, to add to its walk; ``{}`` when the trial has no heel and toe points nor
    recorded ankle angles."""
    found = _marker_pitch(cycle, trial)
    if found is None:
        found = _signal_pitch(cycle, trial)
    if found is None:
        return {}
    pitch, names = found
    pitch = np.interp(np.linspace(0.0, 1.0, samples), np.linspace(0.0, 1.0, len(pitch)), pitch)
    pitch = pitch - flat_median(pitch, cycle.foot_strike, cycle.foot_off)
    return {"foot": {"pitch_rad": pitch.tolist(), "markers": names}}


def _signal_pitch(cycle: Cycle, trial: Trial) -> tuple[np.ndarray, list[str]] | None:
    """(n,) the foot's sagittal pitch from a .mot table's angles at the cycle's samples, and the columns used."""
    keys = [f"{joint}_{cycle.side}" for joint in ("hip", "knee", "ankle")]
    if trial.source.suffix.lower() != ".mot" or not all(key in trial.signals for key in keys):
        return None
    hip, knee, ankle = (trial.signals[key] for key in keys)
    pitch = filled(at_samples(hip - knee + ankle, cycle.samples))
    s = cycle.side[0]
    names = [f"ankle_angle_{s} (+ pelvis_tilt, hip_flexion_{s}, knee_angle_{s})"]
    return None if pitch is None or not np.isfinite(pitch).all() else (pitch, names)


def _marker_pitch(cycle: Cycle, trial: Trial) -> tuple[np.ndarray, list[str]] | None:
    """(n,) the heel-to-toe line's pitch at the cycle's samples of a marker trial, and the markers."""
    heel, toe = trial.points.get(f"heel_{cycle.side}"), trial.points.get(f"toe_{cycle.side}")
    names = [trial.point_labels.get(f"heel_{cycle.side}"), trial.point_labels.get(f"toe_{cycle.side}")]
    if heel is None or toe is None or None in names:
        return None
    with np.errstate(all="ignore"):
        height = np.nanmean(trial.joints["pelvis"] - 0.5 * (trial.joints["ankle_left"] + trial.joints["ankle_right"]),
                            axis=0)
    if not np.isfinite(height).all():
        return None
    up = np.zeros(3)
    axis = int(np.argmax(np.abs(height)))
    up[axis] = np.sign(height[axis])
    line = at_samples(toe - heel, cycle.samples)
    rise = line @ up
    pitch = filled(np.arctan2(rise, np.linalg.norm(line - np.outer(rise, up), axis=1)))
    return None if pitch is None or not np.isfinite(pitch).all() else (pitch, names)
