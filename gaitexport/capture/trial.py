"""The format-neutral record every capture reader produces: joint centres over time.

C3D markers, BVH joints and OpenSim joint angles all end up as a :class:`Trial`; gait cycles and
poulaines are extracted from it without knowing where it came from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CaptureError

__all__ = ["Event", "MarkerTrial", "Trial", "JOINTS", "SIGNALS", "ANGLE_JOINTS", "ARM_JOINTS", "MIN_RATE", "MAX_RATE",
           "MAX_TEXT_BYTES", "MAX_POSITION_M", "check_positions"]

MIN_RATE = 1.0
"""Slowest sampling of a capture accepted, samples per second."""
MAX_RATE = 100_000.0
"""Fastest sampling of a capture accepted, samples per second."""
MAX_TEXT_BYTES = 256 << 20
"""Largest text capture (BVH, .mot/.sto, .osim, .asf/.amc) read, bytes."""
MAX_POSITION_M = 1e4
"""Farthest a joint centre may be from the capture's origin, metres (10 km: a lab or a treadmill is tens
of metres; beyond, a wrong unit or a damaged file, whose squares would overflow)."""

JOINTS = ("pelvis", "hip_left", "hip_right", "knee_left", "knee_right", "ankle_left", "ankle_right")
"""Keys of :attr:`Trial.joints`. ``pelvis`` is the pelvis centre, mid-point of the hip centres."""
SIGNALS = {
    # joint -> its sagittal angle's sign (docs/database.md, "The walk's angles")
    "hip": "the thigh against the vertical in the sagittal plane, positive when the knee is ahead of the hip",
    "knee": "flexion: the shank against the prolongation of the thigh, positive flexed",
    "ankle": "dorsiflexion: the foot against the shank, positive toe up, 0 at the neutral standing foot",
    "shoulder": "the upper arm against the trunk's long axis in the sagittal plane, positive forward (flexion)",
    "elbow": "flexion: the forearm against the prolongation of the upper arm, positive flexed",
}
"""The sagittal angles a trial may carry (:attr:`Trial.signals`) and a walk records, with their signs."""
ANGLE_JOINTS = ("hip", "knee", "ankle")
"""The leg's joints of a walk's ``angles`` member."""
ARM_JOINTS = ("shoulder", "elbow")
"""The arm's joints of a walk's ``arms`` member."""


@dataclass(frozen=True)
class Event:
    """A gait event of the file.

    Parameters
    ----------
    side : {"left", "right"}
    kind : {"foot_strike", "foot_off"}
    time : float
        Seconds from the trial's first sample.
    """

    side: str
    kind: str
    time: float


@dataclass
class Trial:
    """Joint centres of one capture.

    Parameters
    ----------
    source : Path
        The file it was read from.
    subject : str
    rate : float
        Samples per second.
    joints : dict of str to (n_frames, 3) float arrays
        Every key of :data:`JOINTS`, metres, in the file's axes (NaN where unseen).
    methods : dict of str to str
        How each joint centre was obtained ("file LHJC", "Harrington 2007 regression", ...).
    events : list of Event
        The file's gait events (empty when it has none).
    anthropometrics : dict of str to float
        What the file states: ``height`` (m), ``mass`` (kg), ``leg_length_left`` /
        ``leg_length_right`` (m), ...
    up : (3,) float array or None
        The file's vertical axis when the format fixes it; None to detect it.
    forward : (3,) float array or None
        The walking direction when the format fixes it; None to detect it.
    periodic : bool
        True when the samples are exactly one gait cycle that wraps around, the last sample being
        the first instant of the next cycle (OpenSim cycle tables).
    first_frame : int
        Frame number of the first sample in the file's own numbering.
    stride_side : {"left", "right"} or None
        Set when the samples are one measured stride of that side, from its foot strike to its next
        (a time-normalised cycle table that need not close: :mod:`gaitexport.capture.cycles`'s
        one-stride mode); ``periodic`` is then False.
    points : dict of str to (n_frames, 3) float arrays
        Other points of the body the angles are measured from, metres, the file's axes (NaN where
        unseen): ``heel_<side>``, ``toe_<side>`` (the foot), ``shoulder_<side>``, ``elbow_<side>``,
        ``wrist_<side>`` and ``trunk_top`` (the arms and the trunk's long axis, with the pelvis
        centre); any of them may be absent.
    signals : dict of str to (n_frames,) float arrays
        Sagittal angles the file itself gives (:data:`SIGNALS` keys ``<joint>_<side>``), radians,
        in the signs of :data:`SIGNALS`; NaN where unseen.
    signal_sources : dict of str to str
        Where the signals of a group come from, keyed ``angles_<side>`` and ``arms_<side>``.
    point_labels : dict of str to str
        The file's label of each of :attr:`points` (``heel_left`` -> ``LHEE``).
    """

    source: Path
    subject: str
    rate: float
    joints: dict[str, np.ndarray]
    methods: dict[str, str] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    anthropometrics: dict[str, float] = field(default_factory=dict)
    up: np.ndarray | None = None
    forward: np.ndarray | None = None
    periodic: bool = False
    first_frame: int = 0
    stride_side: str | None = None
    points: dict[str, np.ndarray] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    signal_sources: dict[str, str] = field(default_factory=dict)
    point_labels: dict[str, str] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Number of samples."""
        return len(self.joints["pelvis"])


def skeleton_joints(centres: dict[str, np.ndarray], describe: Callable[[str], str]) -> tuple[dict[str, np.ndarray],
                                                                                         dict[str, str]]:
    """The :data:`JOINTS` of a skeleton's joint centres and how each was obtained: the hips, knees and
    ankles as given, the pelvis the mid-point of the hips (the chain's origin).

    Parameters
    ----------
    centres : dict of str to (n_frames, 3) float arrays
        ``hip_left`` ... ``ankle_right``, metres.
    describe : callable
        Joint name -> how it was obtained ("BVH joint LeftUpLeg").

    Returns
    -------
    joints : dict of str to (n_frames, 3) float arrays, metres, keyed in :data:`JOINTS` order
    methods : dict of str to str
    """
    joints = {"pelvis": 0.5 * (centres["hip_left"] + centres["hip_right"])}
    joints.update((key, centres[key]) for key in JOINTS[1:])
    methods = {"pelvis": "mid-point of the hip joints", **{key: describe(key) for key in JOINTS[1:]}}
    return joints, methods


@dataclass
class MarkerTrial:
    """The markers of a C3D file.

    Parameters
    ----------
    source : Path
    subject : str
        ``SUBJECTS:NAMES`` when present, else the file's stem.
    rate : float
        Frames per second.
    first_frame : int
        1-based number of the first frame.
    markers : dict of str to (n_frames, 3) float arrays
        Marker label -> positions, metres, the file's axes; NaN where not seen.
    events : list of Event
        Times in seconds from the first frame.
    anthropometrics : dict of str to float
        SI values from ``PROCESSING`` (see ``_PROCESSING``).
    unit : float
        Metres per unit of the file's points: the model's angles a C3D stores as points (in degrees)
        are the markers' values divided by it.
    """

    source: Path
    subject: str
    rate: float
    first_frame: int
    markers: dict[str, np.ndarray]
    events: list[Event] = field(default_factory=list)
    anthropometrics: dict[str, float] = field(default_factory=dict)
    unit: float = 1.0




def check_positions(trial: Trial) -> Trial:
    """The trial, when each joint centre is unseen (NaN) or within :data:`MAX_POSITION_M` of the origin.

    Raises
    ------
    CaptureError
        Naming the joint and the first frame beyond the bound (an infinite value included).
    """
    for name, samples in trial.joints.items():
        beyond = np.flatnonzero(np.any(np.abs(np.nan_to_num(samples, nan=0.0)) > MAX_POSITION_M, axis=1))
        if len(beyond):
            frame = int(beyond[0])
            raise CaptureError(trial.source, name, f"{np.abs(samples[frame]).max():g} m from the origin at frame "
                               f"{trial.first_frame + frame}, beyond the {MAX_POSITION_M:g} m accepted",
                               "check the file's unit (--bvh-unit for BVH) or re-export it")
    return trial
