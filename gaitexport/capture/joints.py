"""Joint centres from markers: the file's model outputs first, then published methods.

For each side, in order of preference:

* hip: the file's hip joint centre (``LHJC``); else the Harrington et al. 2007 regression
  (J. Biomech. 40:595) from the ASIS and the PSIS (or the sacrum marker as mid-PSIS);
* knee: the file's knee centre (``LKJC``, Plug-in Gait's femur origin ``LFEO``); else the
  mid-point of the epicondyles; else the lateral knee marker moved medially by half the knee
  width plus the marker radius (``PROCESSING`` widths, Plug-in Gait's convention);
* ankle: likewise with ``LAJC`` / ``LTIO``, the malleoli, or the ankle marker and ankle width;
* pelvis centre: the mid-point of the hip centres, as in the chain (never Plug-in Gait's pelvis
  origin ``PELO``, which is the mid-point of the ASIS markers, several centimetres in front of
  the hips: Vicon's Plug-in Gait output specification).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import CaptureError
from .labels import LabelMap, resolve
from .trial import JOINTS, MarkerTrial, Trial

__all__ = ["joint_centres", "harrington_hip_centres"]

_DEFAULT_MARKER_DIAMETER = 0.014  # m, the usual 14 mm marker
_DISTAL_KEYS = {
    # joint -> centre, lateral landmark, medial landmark, lateral marker, PROCESSING width
    "knee": ("knee_centre", "lateral_epicondyle", "medial_epicondyle", "knee_marker", "knee_width"),
    "ankle": ("ankle_centre", "lateral_malleolus", "medial_malleolus", "ankle_marker", "ankle_width"),
}


def _unit_rows(vectors: np.ndarray) -> np.ndarray:
    """(n, 3) each row over its length; NaN (a frame unseen) where the length is 0 or unknown: two
    markers at one place give no direction."""
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, length, out=np.full_like(vectors, np.nan), where=length > 0)


def harrington_hip_centres(
    asis_left: np.ndarray, asis_right: np.ndarray, mid_psis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Hip joint centres by the Harrington et al. (2007) regression.

    Parameters
    ----------
    asis_left, asis_right, mid_psis : (n_frames, 3) float arrays, metres
        Left and right anterior superior iliac spines and the mid-point of the posterior ones.

    Returns
    -------
    hip_left, hip_right : (n_frames, 3) float arrays, metres
        In the same axes. In the pelvis frame (origin mid-ASIS, x anterior, y superior, z right),
        with PW the inter-ASIS width and PD the ASIS-PSIS depth:
        x = -0.24 PD - 9.9 mm, y = -0.30 PW - 10.9 mm, z = +/-(0.33 PW + 7.3 mm). NaN (unseen) in a
        frame whose ASIS coincide or whose mid-PSIS lies on their line: no pelvis frame there.
    """
    mid_asis = 0.5 * (asis_left + asis_right)
    right = asis_right - asis_left
    width = np.linalg.norm(right, axis=1, keepdims=True)
    z_axis = _unit_rows(right)
    anterior = mid_asis - mid_psis
    anterior = anterior - np.sum(anterior * z_axis, axis=1, keepdims=True) * z_axis
    depth = np.linalg.norm(anterior, axis=1, keepdims=True)
    x_axis = _unit_rows(anterior)
    y_axis = np.cross(z_axis, x_axis)
    x = -0.24 * depth - 0.0099
    y = -0.30 * width - 0.0109
    z = 0.33 * width + 0.0073
    base = mid_asis + x * x_axis + y * y_axis
    return base - z * z_axis, base + z * z_axis


class _Landmarks:
    """The markers of a trial looked up by landmark key."""

    def __init__(self, trial: MarkerTrial, label_map: LabelMap) -> None:
        self.trial = trial
        self.found = resolve(list(trial.markers), label_map)

    def has(self, *keys: str) -> bool:
        return all(key in self.found for key in keys)

    def get(self, key: str) -> np.ndarray:
        return self.trial.markers[self.found[key]]

    def label(self, key: str) -> str:
        return self.found[key]


def _missing(trial: MarkerTrial, what: str, options: list[str]) -> CaptureError:
    seen = ", ".join(sorted(trial.markers)[:60])
    return CaptureError(
        trial.source,
        what,
        f"cannot locate it: needs {' or '.join(options)}; labels seen: {seen}",
        "add a label map with --labels FILE naming this file's markers",
    )


def _distal_centre(
    marks: _Landmarks, joint: str, side: str, medial: Callable[[], np.ndarray]
) -> tuple[np.ndarray, str]:
    """Knee or ankle centre of one side, and how it was found."""
    centre, lateral, medial_key, marker, width_key = (f"{key}_{side}" for key in _DISTAL_KEYS[joint])
    if marks.has(centre):
        return marks.get(centre), f"file {marks.label(centre)}"
    if marks.has(lateral, medial_key):
        return 0.5 * (marks.get(lateral) + marks.get(medial_key)), (
            f"mid-point of {marks.label(lateral)} and {marks.label(medial_key)}"
        )
    width = marks.trial.anthropometrics.get(width_key)
    for key in (marker, lateral):
        if marks.has(key) and width is not None:
            radius = 0.5 * marks.trial.anthropometrics.get("marker_diameter", _DEFAULT_MARKER_DIAMETER)
            offset = 0.5 * width + radius
            return marks.get(key) + offset * medial(), (
                f"{marks.label(key)} moved medially by half the {joint} width + marker radius"
            )
    raise _missing(
        marks.trial,
        f"{joint}_centre_{side}",
        [f"a {joint} centre", f"both {'epicondyles' if joint == 'knee' else 'malleoli'}",
         f"a lateral marker with PROCESSING:{side[0].upper()}{joint.upper()}WIDTH"],
    )


def _hips(marks: _Landmarks) -> tuple[np.ndarray, np.ndarray, str]:
    if marks.has("hip_centre_left", "hip_centre_right"):
        return (marks.get("hip_centre_left"), marks.get("hip_centre_right"),
                f"file {marks.label('hip_centre_left')}/{marks.label('hip_centre_right')}")
    if marks.has("asis_left", "asis_right"):
        if marks.has("psis_left", "psis_right"):
            mid_psis, how = 0.5 * (marks.get("psis_left") + marks.get("psis_right")), "PSIS"
        elif marks.has("sacrum"):
            mid_psis, how = marks.get("sacrum"), marks.label("sacrum")
        else:
            raise _missing(marks.trial, "hip_centre", ["both PSIS", "a sacrum marker"])
        left, right = harrington_hip_centres(marks.get("asis_left"), marks.get("asis_right"), mid_psis)
        return left, right, f"Harrington 2007 regression from the ASIS and {how}"
    raise _missing(marks.trial, "hip_centre", ["hip centres", "both ASIS with the PSIS or the sacrum"])


def joint_centres(trial: MarkerTrial, label_map: LabelMap) -> Trial:
    """The joint centres of a marker trial.

    Parameters
    ----------
    trial : MarkerTrial
    label_map : LabelMap
        Labels of the protocols to recognise (user maps first).

    Returns
    -------
    Trial
        Joint centres in the file's axes, metres, NaN where a marker was not seen.

    Raises
    ------
    CaptureError
        When a landmark is missing; the message lists what is needed and the labels seen.
    """
    marks = _Landmarks(trial, label_map)
    hip_left, hip_right, hip_how = _hips(marks)
    lateral_axis = _unit_rows(hip_left - hip_right)
    joints = {"hip_left": hip_left, "hip_right": hip_right}
    methods = {"hip_left": hip_how, "hip_right": hip_how}
    for side, medial_sign in (("left", -1.0), ("right", 1.0)):
        for joint in ("knee", "ankle"):
            centre, how = _distal_centre(marks, joint, side, lambda s=medial_sign: s * lateral_axis)
            joints[f"{joint}_{side}"], methods[f"{joint}_{side}"] = centre, how
    joints["pelvis"] = 0.5 * (hip_left + hip_right)
    regressed = "" if hip_how.startswith("file") else "regressed "
    methods["pelvis"] = f"mid-point of the {regressed}hip centres"
    for name, samples in joints.items():
        if not np.isfinite(samples).all(axis=1).any():
            raise CaptureError(trial.source, name, f"never seen in the trial ({methods[name]})",
                               "check the markers it is made from are labelled and visible")
    return Trial(
        source=trial.source,
        subject=trial.subject,
        rate=trial.rate,
        joints={key: joints[key] for key in JOINTS},
        methods=methods,
        events=trial.events,
        anthropometrics=trial.anthropometrics,
        first_frame=trial.first_frame,
    )
