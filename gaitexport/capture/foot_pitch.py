"""The foot's pitch over a captured gait cycle, for the database (a walk's ``foot`` member).

* From the heel and toe markers of a C3D file (the label maps' ``heel`` and ``toe`` landmarks:
  Plug-in Gait's ``LHEE``/``LTOE``, OpenSim's ``LCAL``/``LMT2``, ...): the pitch of the heel-to-toe
  line against the horizontal, toe up positive. The vertical is the lab axis along which the
  pelvis is farthest above the ankles (as for the cycles).
* From an OpenSim ``.mot`` table's recorded ``ankle_angle_l``/``_r``: the sum of the sagittal
  rotations from the ground to the foot (``pelvis_tilt + hip_flexion + knee_angle + ankle_angle``,
  all about the same axis in Gait2392's conventions; hip adduction and rotation left out).

Either at every sample of the cycle, less its median over the flat-foot part of stance
(:data:`FLAT_FOOT`), since the markers sit at different heights on the foot and a model's foot
frame need not be level at 0. Other formats, and cycles where a marker is unseen for more than
:data:`MAX_UNSEEN` of the samples, have none.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .cycles import Cycle
    from .trial import MarkerTrial

__all__ = ["foot_member", "FLAT_FOOT", "MAX_UNSEEN"]

FLAT_FOOT = (0.15, 0.40)
"""The part of stance (fractions of the way from the foot strike to the toe off) where the foot is
flat: after the loading response, before the heel rises (Perry 1992: foot flat at 7-12 % of the
cycle, heel rise from 31 %, of a stance 0-62 %)."""
MAX_UNSEEN = 0.1
"""The largest fraction of a cycle's samples a marker may be unseen in (interpolated over)."""


@lru_cache(maxsize=2)
def _markers(path: Path, size: int, mtime_ns: int) -> tuple[MarkerTrial, np.ndarray] | None:
    """The file's markers and its vertical axis (cached per file: a trial holds several cycles)."""
    from .c3d import read_c3d
    from .joints import joint_centres
    from .labels import builtin_maps

    trial = read_c3d(path)
    joints = joint_centres(trial, builtin_maps()).joints
    height = np.nanmean(joints["pelvis"] - 0.5 * (joints["ankle_left"] + joints["ankle_right"]), axis=0)
    if not np.isfinite(height).all():
        return None
    up = np.zeros(3)
    axis = int(np.argmax(np.abs(height)))
    up[axis] = np.sign(height[axis])
    return trial, up


def _interpolated(values: np.ndarray) -> np.ndarray | None:
    """(n,) values with unseen (NaN) samples interpolated, or None when too many are unseen."""
    seen = np.isfinite(values)
    if seen.sum() < max(2, (1.0 - MAX_UNSEEN) * len(values)):
        return None
    index = np.arange(len(values))
    return np.interp(index, index[seen], values[seen])


def foot_member(cycle: Cycle, samples: int) -> dict[str, Any]:
    """``{"foot": {"pitch_rad": (samples,) list, "markers": [heel, toe]}}``, the pitch on the uniform
    phase grid of the cycle, to add to its walk; ``{}`` when the cycle's file has no heel and toe markers."""
    foot = _foot(cycle, samples)
    return {} if foot is None else {"foot": foot}


def _foot(cycle: Cycle, samples: int) -> dict[str, Any] | None:
    path = Path(cycle.source)
    suffix = path.suffix.lower()
    found = _marker_pitch(cycle, path) if suffix == ".c3d" else _mot_pitch(cycle, path) if suffix == ".mot" else None
    if found is None:
        return None
    pitch, names = found
    phases = np.linspace(0.0, 1.0, samples)
    pitch = np.interp(phases, np.linspace(0.0, 1.0, len(pitch)), pitch)
    stance = (cycle.foot_off - cycle.foot_strike) % 1.0
    flat = np.mod(cycle.foot_strike + stance * np.linspace(*FLAT_FOOT, 25), 1.0)
    pitch = pitch - float(np.median(np.interp(flat, phases, pitch)))
    return {"pitch_rad": pitch.tolist(), "markers": names}


def _mot_pitch(cycle: Cycle, path: Path) -> tuple[np.ndarray, list[str]] | None:
    """(n,) the foot's sagittal pitch at the cycle's samples of a periodic .mot table, and the columns used."""
    from .mot import read_mot

    s = cycle.side[0]
    names = ["pelvis_tilt", f"hip_flexion_{s}", f"knee_angle_{s}", f"ankle_angle_{s}"]
    time, columns, _ = read_mot(path)
    if not all(name in columns for name in names):
        return None
    pitch = sum(columns[name] for name in names)
    steps = np.diff(time)
    step = float(np.median(steps))
    if not np.allclose(steps, step, rtol=1e-3):  # resampled as the reader does (its rows are the cycle's frames)
        pitch = np.interp(np.arange(time[0], time[-1] + 0.5 * step, step), time, pitch)
    period = len(pitch) - 1  # the last row is the next cycle's first
    start, stop = cycle.frames
    stop = stop if stop > start else stop + period
    if not (np.isfinite(pitch).all() and 0 <= start < period):
        return None
    return pitch[np.arange(start, stop + 1) % period], [f"{names[-1]} (+ {', '.join(names[:-1])})"]


def _marker_pitch(cycle: Cycle, path: Path) -> tuple[np.ndarray, list[str]] | None:
    """(n,) the heel-to-toe marker line's pitch at the cycle's frames of a C3D file, and the markers."""
    from .labels import builtin_maps, resolve

    stat = path.stat()
    loaded = _markers(path, stat.st_size, stat.st_mtime_ns)
    if loaded is None:
        return None
    trial, up = loaded
    labels = resolve(list(trial.markers), builtin_maps())
    heel, toe = labels.get(f"heel_{cycle.side}"), labels.get(f"toe_{cycle.side}")
    if heel is None or toe is None:
        return None
    start, stop = (frame - trial.first_frame for frame in cycle.frames)
    if not 0 <= start < stop < len(trial.markers[heel]):
        return None
    line = trial.markers[toe][start:stop + 1] - trial.markers[heel][start:stop + 1]
    rise = line @ up
    pitch = _interpolated(np.arctan2(rise, np.linalg.norm(line - np.outer(rise, up), axis=1)))
    return None if pitch is None or not np.isfinite(pitch).all() else (pitch, [heel, toe])
