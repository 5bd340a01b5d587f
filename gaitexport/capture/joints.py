"""Joint centres from markers: the file's model outputs first, then published methods.

For each side, in order of preference:

* hip: the file's hip joint centre (``LHJC``, or Plug-in Gait's femur proximal point ``LFEP``,
  which is the hip centre: within 2 mm of ``LHJC`` in the biomechZoo files that hold both); else
  the Harrington et al. 2007 regression (J. Biomech. 40:595) from the ASIS and the PSIS (or the
  sacrum marker, ``SACR`` or Plug-in Gait's virtual ``VSAC``, as mid-PSIS);
* knee: the file's knee centre (``LKJC``, Plug-in Gait's femur origin ``LFEO``); else the
  mid-point of the epicondyles (the lateral knee marker ``LKNE`` standing for the lateral one);
  else the lateral knee marker moved medially by half the knee width plus the marker radius
  (``PROCESSING`` widths, Plug-in Gait's convention), the width, when the file states none,
  :data:`KNEE_TO_ANKLE_WIDTH` times the ankle's width measured between the malleoli markers;
* ankle: likewise with ``LAJC`` / ``LTIO``, the malleoli (``LANK`` standing for the lateral one),
  or the ankle marker and ankle width;
* pelvis centre: the mid-point of the hip centres, as in the chain (never Plug-in Gait's pelvis
  origin ``PELO``, which is the mid-point of the ASIS markers, several centimetres in front of
  the hips: Vicon's Plug-in Gait output specification).

Markers that are never seen in the trial (a static trial's medial knee markers left empty in the
walking trials) count as absent. Pelvis markers missing in a frame where at least three of them
are seen are put back where the pelvis, as a rigid body, carries them (:func:`rigid_fill`). A trial
that lacks landmarks is refused with every missing landmark named at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import CaptureError
from .labels import LabelMap, resolve
from .trial import JOINTS, MarkerTrial, Trial

__all__ = ["joint_centres", "harrington_hip_centres", "rigid_fill", "KNEE_TO_ANKLE_WIDTH", "MIN_RIGID_FRAMES", "MIN_PAIRED"]

_DEFAULT_MARKER_DIAMETER = 0.014  # m, the usual 14 mm marker
KNEE_TO_ANKLE_WIDTH = 1.5
"""The knee's width over the ankle's, for a trial that states neither width and has no medial knee
marker. Measured on 16 persons (32 sides): the biomechZoo children's and the gaitalytics adults'
``PROCESSING`` widths and the bcn_cp2 child's markers (epicondyles and malleoli, less a marker
diameter): median 1.49, mean 1.53, SD 0.17, range 1.25-1.94. One SD is 0.25 cm of the knee centre's
medial offset per 3 cm of ankle width."""
MIN_RIGID_FRAMES = 10
"""The fewest frames seeing every pelvis marker that give the pelvis's rigid shape (:func:`rigid_fill`)."""
_PELVIS = ("asis_left", "asis_right", "psis_left", "psis_right", "sacrum")
_DISTAL_KEYS = {
    # joint -> centre, lateral landmarks (the anatomical one first), medial landmark
    "knee": ("knee_centre", ("lateral_epicondyle", "knee_marker"), "medial_epicondyle"),
    "ankle": ("ankle_centre", ("lateral_malleolus", "ankle_marker"), "medial_malleolus"),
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


def _rigid_transforms(template: np.ndarray, points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotations and translations that best carry ``template`` onto each frame's seen points (Kabsch).

    Parameters
    ----------
    template : (k, 3) float array, metres
    points : (m, k, 3) float array, metres (unseen points any finite value)
    weights : (m, k) float array
        1 for a seen point, 0 for an unseen one.

    Returns
    -------
    rotations : (m, 3, 3) float array
    translations : (m, 3) float array
    """
    w = weights[..., None]
    count = w.sum(axis=1)
    mean_t = (w * template).sum(axis=1) / count
    mean_p = (w * points).sum(axis=1) / count
    covariance = np.einsum("mki,mkj->mij", w * (template - mean_t[:, None]), points - mean_p[:, None])
    u, _, vt = np.linalg.svd(covariance)
    sign = np.sign(np.linalg.det(np.einsum("mij,mjk->mik", u, vt)))
    u[:, :, 2] *= sign[:, None]
    rotations = np.einsum("mij,mjk->mki", u, vt)
    return rotations, mean_p - np.einsum("mij,mj->mi", rotations, mean_t)


def rigid_fill(markers: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], int]:
    """Markers of one rigid segment (the pelvis) put back in the frames that miss some of them.

    In each frame where at least three of the markers are seen and some are not, the missing ones
    are placed where the segment's shape (the median of the markers' positions relative to their
    centroid over the frames seeing them all, aligned on the first such frame) puts them once it is
    fitted to the seen ones (least squares, rotation and translation). Vicon's "rigid body fill".

    Parameters
    ----------
    markers : dict of str to (n_frames, 3) float arrays, metres (NaN where unseen)

    Returns
    -------
    filled : dict of str to (n_frames, 3) float arrays
        Copies; unchanged with fewer than four markers or fewer than :data:`MIN_RIGID_FRAMES` frames
        seeing them all.
    frames : int
        The number of frames in which a marker was put back.
    """
    names = list(markers)
    stack = np.stack([markers[name] for name in names], axis=1)
    seen = np.isfinite(stack).all(axis=2)
    full = np.flatnonzero(seen.all(axis=1))
    partial = np.flatnonzero((seen.sum(axis=1) >= 3) & ~seen.all(axis=1))
    if len(names) < 4 or len(full) < MIN_RIGID_FRAMES or not len(partial):
        return {name: markers[name].copy() for name in names}, 0
    centred = stack[full] - stack[full].mean(axis=1, keepdims=True)
    rotations, _ = _rigid_transforms(centred[0], centred, np.ones(centred.shape[:2]))
    template = np.median(np.einsum("mji,mkj->mki", rotations, centred), axis=0)
    weights = seen[partial].astype(float)
    points = np.where(seen[partial][..., None], stack[partial], 0.0)
    rotations, translations = _rigid_transforms(template, points, weights)
    placed = np.einsum("mij,kj->mki", rotations, template) + translations[:, None]
    filled = stack.copy()
    filled[partial] = np.where(seen[partial][..., None], stack[partial], placed)
    return {name: filled[:, k] for k, name in enumerate(names)}, len(partial)


class _Landmarks:
    """The markers of a trial looked up by landmark key; markers never seen count as absent."""

    def __init__(self, trial: MarkerTrial, label_map: LabelMap) -> None:
        self.trial = trial
        seen = [label for label, samples in trial.markers.items() if np.isfinite(samples).all(axis=1).any()]
        self.found = resolve(seen, label_map)
        self.markers = dict(trial.markers)
        self.filled_frames = 0

    def has(self, *keys: str) -> bool:
        return all(key in self.found for key in keys)

    def get(self, key: str) -> np.ndarray:
        return self.markers[self.found[key]]

    def label(self, key: str) -> str:
        return self.found[key]

    def fill_pelvis(self) -> None:
        """The pelvis markers the trial has, filled as a rigid body (:func:`rigid_fill`)."""
        keys = [key for key in _PELVIS if self.has(key)]
        filled, self.filled_frames = rigid_fill({self.label(key): self.get(key) for key in keys})
        self.markers.update(filled)


@dataclass(frozen=True)
class _Missing:
    """A landmark a trial lacks: its key and what would give it."""

    key: str
    needs: str


class _Lacking(Exception):
    """Raised inside this module for one joint centre that cannot be located; gathered into one error."""

    def __init__(self, *missing: _Missing) -> None:
        super().__init__(missing)
        self.missing = missing


def _missing_error(trial: MarkerTrial, missing: list[_Missing]) -> CaptureError:
    visible = {label: bool(np.isfinite(v).all(axis=1).any()) for label, v in trial.markers.items()}
    seen = ", ".join(sorted(label for label, shown in visible.items() if shown)[:60])
    blind = sorted(label for label, shown in visible.items() if not shown)[:20]
    keys = ", ".join(m.key for m in missing)
    needs = "; ".join(f"{m.key} needs {m.needs}" for m in missing)
    unseen = f"; never seen: {', '.join(blind)}" if blind else ""
    return CaptureError(trial.source, keys, f"cannot locate {'them' if len(missing) > 1 else 'it'}: {needs}; "
                        f"labels seen: {seen}{unseen}", "add a label map with --labels FILE naming this file's markers")


MIN_PAIRED = 0.5
"""The least share of a lateral marker's frames in which its medial partner must be seen too for the
pair to give the centre (a medial marker of the static trial left over in a few frames of a walk
does not)."""


def _mostly_together(lateral: np.ndarray, medial: np.ndarray) -> bool:
    """Whether the medial marker is seen in at least :data:`MIN_PAIRED` of the lateral one's frames."""
    seen = np.isfinite(lateral).all(axis=1)
    return bool((seen & np.isfinite(medial).all(axis=1)).sum() >= MIN_PAIRED * seen.sum())


def _ankle_width(marks: _Landmarks, side: str) -> tuple[float, str] | None:
    """The ankle's width measured between the malleoli markers (median distance less a marker diameter)."""
    lateral = next((key for key in (f"lateral_malleolus_{side}", f"ankle_marker_{side}") if marks.has(key)), None)
    if lateral is None or not marks.has(f"medial_malleolus_{side}") \
            or not _mostly_together(marks.get(lateral), marks.get(f"medial_malleolus_{side}")):
        return None
    distance = np.linalg.norm(marks.get(lateral) - marks.get(f"medial_malleolus_{side}"), axis=1)
    diameter = marks.trial.anthropometrics.get("marker_diameter", _DEFAULT_MARKER_DIAMETER)
    width = float(np.nanmedian(distance)) - diameter
    return (width, f"{marks.label(lateral)}-{marks.label(f'medial_malleolus_{side}')}") if width > 0 else None


def _width(marks: _Landmarks, joint: str, side: str) -> tuple[float, str] | None:
    """The joint's width (metres) and where it comes from: the file's, else (knee) from the ankle's."""
    stated = marks.trial.anthropometrics.get(f"{joint}_width_{side}")
    if stated is not None:
        return stated, f"PROCESSING {joint} width"
    ankle = _ankle_width(marks, side) if joint == "knee" else None
    if ankle is None:
        return None
    return KNEE_TO_ANKLE_WIDTH * ankle[0], f"knee width {KNEE_TO_ANKLE_WIDTH:g} x the ankle's ({ankle[1]})"


def _distal_centre(
    marks: _Landmarks, joint: str, side: str, medial: Callable[[], np.ndarray]
) -> tuple[np.ndarray, str]:
    """Knee or ankle centre of one side, and how it was found."""
    centre_key, lateral_keys, medial_key = _DISTAL_KEYS[joint]
    centre, inner = f"{centre_key}_{side}", f"{medial_key}_{side}"
    if marks.has(centre):
        return marks.get(centre), f"file {marks.label(centre)}"
    laterals = [f"{key}_{side}" for key in lateral_keys if marks.has(f"{key}_{side}")]
    if laterals and marks.has(inner) and _mostly_together(marks.get(laterals[0]), marks.get(inner)):
        return 0.5 * (marks.get(laterals[0]) + marks.get(inner)), (
            f"mid-point of {marks.label(laterals[0])} and {marks.label(inner)}"
        )
    width = _width(marks, joint, side)
    if laterals and width is not None:
        radius = 0.5 * marks.trial.anthropometrics.get("marker_diameter", _DEFAULT_MARKER_DIAMETER)
        return marks.get(laterals[0]) + (0.5 * width[0] + radius) * medial(), (
            f"{marks.label(laterals[0])} moved medially by half the {joint} width + marker radius ({width[1]})"
        )
    pair = "epicondyles" if joint == "knee" else "malleoli"
    raise _Lacking(_Missing(centre, f"{'an' if joint == 'ankle' else 'a'} {joint} centre, both {pair}, or a lateral marker with "
                            f"PROCESSING:{side[0].upper()}{joint.upper()}WIDTH"
                            + (" or both malleoli" if joint == "knee" else "")))


def _hips(marks: _Landmarks) -> tuple[np.ndarray, np.ndarray, str]:
    if marks.has("hip_centre_left", "hip_centre_right"):
        return (marks.get("hip_centre_left"), marks.get("hip_centre_right"),
                f"file {marks.label('hip_centre_left')}/{marks.label('hip_centre_right')}")
    needs = "hip centres (LHJC/RHJC, LFEP/RFEP) or both ASIS with both PSIS or a sacrum marker (SACR, VSAC)"
    if not marks.has("asis_left", "asis_right") or not (marks.has("psis_left", "psis_right") or marks.has("sacrum")):
        lacking = [key for key in ("asis_left", "asis_right") if not marks.has(key)]
        if not (marks.has("psis_left", "psis_right") or marks.has("sacrum")):
            lacking.append("psis_left, psis_right or sacrum")
        raise _Lacking(_Missing("hip_centre_left, hip_centre_right", f"{needs} (lacking {', '.join(lacking)})"))
    marks.fill_pelvis()
    if marks.has("psis_left", "psis_right"):
        mid_psis, how = 0.5 * (marks.get("psis_left") + marks.get("psis_right")), "PSIS"
    else:
        mid_psis, how = marks.get("sacrum"), marks.label("sacrum")
    left, right = harrington_hip_centres(marks.get("asis_left"), marks.get("asis_right"), mid_psis)
    filled = f"; the pelvis markers of {marks.filled_frames} frames filled as a rigid body" if marks.filled_frames else ""
    return left, right, f"Harrington 2007 regression from the ASIS and {how}{filled}"


def _located(marks: _Landmarks) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Every joint centre of a trial and how it was found; one error naming every landmark missing."""
    missing: list[_Missing] = []
    joints, methods = {}, {}
    try:
        hip_left, hip_right, hip_how = _hips(marks)
    except _Lacking as lacking:
        missing.extend(lacking.missing)
        hip_left = hip_right = None
    else:
        joints.update(hip_left=hip_left, hip_right=hip_right)
        methods.update(hip_left=hip_how, hip_right=hip_how)
    # Without hips the knees and ankles are still looked for, so that the error names all that is missing.
    lateral_axis = np.zeros(3) if hip_left is None else _unit_rows(hip_left - hip_right)
    for side, medial_sign in (("left", -1.0), ("right", 1.0)):
        for joint in ("knee", "ankle"):
            try:
                centre, how = _distal_centre(marks, joint, side, lambda s=medial_sign: s * lateral_axis)
            except _Lacking as lacking:
                missing.extend(lacking.missing)
                continue
            joints[f"{joint}_{side}"], methods[f"{joint}_{side}"] = centre, how
    if missing:
        raise _missing_error(marks.trial, missing)
    return joints, methods


_POINTS = ("heel", "toe", "shoulder", "elbow", "wrist")
"""The sided landmarks kept as a trial's other points (:attr:`Trial.points`), with ``trunk_top``."""


def _points(marks: _Landmarks) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The trial's other points (the feet, the arms, the trunk's top) and their labels."""
    keys = [f"{name}_{side}" for name in _POINTS for side in ("left", "right")] + ["trunk_top"]
    found = [key for key in keys if marks.has(key)]
    return {key: marks.get(key) for key in found}, {key: marks.label(key) for key in found}


def _model_angle(marks: _Landmarks, key: str) -> np.ndarray | None:
    """(n_frames,) the first (sagittal) component of a model output angle, radians; None when absent."""
    if not marks.has(key):
        return None
    return np.radians(marks.get(key)[:, 0] / marks.trial.unit)


def _signals(marks: _Landmarks) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The sagittal angles of the file's own model outputs (Plug-in Gait's, in degrees, first components):
    hip ``HipAngles - PelvisAngles`` (flexion relative to the pelvis less its anterior tilt: the thigh
    against the vertical), knee, ankle, shoulder and elbow as given (:mod:`gaitexport.capture.angles`)."""
    signals, sources = {}, {}
    for side in ("left", "right"):
        hip, pelvis = _model_angle(marks, f"hip_angles_{side}"), _model_angle(marks, f"pelvis_angles_{side}")
        knee, ankle = _model_angle(marks, f"knee_angles_{side}"), _model_angle(marks, f"ankle_angles_{side}")
        if hip is not None and pelvis is not None and knee is not None:
            signals[f"hip_{side}"], signals[f"knee_{side}"] = hip - pelvis, knee
            names = [marks.label(f"hip_angles_{side}"), marks.label(f"pelvis_angles_{side}"),
                     marks.label(f"knee_angles_{side}")]
            text = f"{names[0]} - {names[1]}, {names[2]}"
            if ankle is not None:
                signals[f"ankle_{side}"] = ankle
                text += f", {marks.label(f'ankle_angles_{side}')}"
            sources[f"angles_{side}"] = f"the file's model outputs ({text}; first components, degrees)"
        shoulder, elbow = _model_angle(marks, f"shoulder_angles_{side}"), _model_angle(marks, f"elbow_angles_{side}")
        if shoulder is not None and elbow is not None:
            signals[f"shoulder_{side}"], signals[f"elbow_{side}"] = shoulder, elbow
            sources[f"arms_{side}"] = (f"the file's model outputs ({marks.label(f'shoulder_angles_{side}')}, "
                                       f"{marks.label(f'elbow_angles_{side}')}; first components, degrees)")
    return signals, sources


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
        When landmarks are missing: the message names every one, what would give it and the labels seen.
    """
    marks = _Landmarks(trial, label_map)
    with np.errstate(all="ignore"):
        joints, methods = _located(marks)
    joints["pelvis"] = 0.5 * (joints["hip_left"] + joints["hip_right"])
    regressed = "" if methods["hip_left"].startswith("file") else "regressed "
    methods["pelvis"] = f"mid-point of the {regressed}hip centres"
    for name, samples in joints.items():
        if not np.isfinite(samples).all(axis=1).any():
            raise CaptureError(trial.source, name, f"never seen in the trial ({methods[name]})",
                               "check the markers it is made from are labelled and visible")
    points, labels = _points(marks)
    signals, sources = _signals(marks)
    return Trial(
        source=trial.source,
        subject=trial.subject,
        rate=trial.rate,
        joints={key: joints[key] for key in JOINTS},
        methods=methods,
        events=trial.events,
        anthropometrics=trial.anthropometrics,
        first_frame=trial.first_frame,
        points=points,
        signals=signals,
        signal_sources=sources,
        point_labels=labels,
    )
