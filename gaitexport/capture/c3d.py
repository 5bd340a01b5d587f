"""C3D files (the `c3d` package): markers in metres, events, anthropometrics.

Conventions of the format that matter here:

* a point whose residual (4th column) is negative was not seen in that frame: it becomes NaN,
  never a point at the origin;
* ``POINT:UNITS`` gives the unit of the coordinates (mm, cm or m);
* ``EVENT:TIMES`` holds (minutes, seconds) pairs. Vicon, and so biomechZoo, write absolute times
  that include the first frame's offset; frame ``f`` (1-based, ``TRIAL``/header numbering) is at
  ``(f - 1) / rate``, so the trial's first sample is at ``(first_frame - 1) / rate``;
* ``PROCESSING`` holds the anthropometrics a Vicon session measured, in millimetres and kilograms;
* strings are padded with blanks, and by some writers with NULs: both are stripped.

The file is untrusted: the counts of its header are checked against its size before any frame is
read, and whatever the ``c3d`` package raises on a corrupt parameter section becomes a
:class:`CaptureError`.
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import c3d as c3dlib
import numpy as np

from ..errors import CaptureError
from ..io.files import open_regular
from ..units import MM, unit_scale
from .trial import MAX_RATE, MIN_RATE, Event, MarkerTrial

if TYPE_CHECKING:
    from . import ReadOptions
    from .trial import Trial

__all__ = ["read_trial", "MarkerTrial", "read_c3d"]

_PADDING = " \t\r\n\x00"
# What the c3d package raises on corrupt bytes (an UnboundLocalError, a NameError, on a truncated
# parameter section; an OverflowError on absurd dimensions; ...).
_LIBRARY_ERRORS = (ValueError, TypeError, AttributeError, NameError, ArithmeticError, LookupError,
                   struct.error, EOFError, OSError, AssertionError, MemoryError)

_EVENT_KINDS = {
    # Event labels (lower case, words separated by one blank) -> kind.
    "foot strike": "foot_strike", "heel strike": "foot_strike", "initial contact": "foot_strike",
    "hs": "foot_strike", "fs": "foot_strike", "ic": "foot_strike",
    "foot off": "foot_off", "toe off": "foot_off", "to": "foot_off", "fo": "foot_off",
}
_EVENT_SIDES = {"l": "left", "left": "left", "r": "right", "right": "right"}
_PROCESSING = {
    # PROCESSING parameter -> (anthropometrics key, scale to SI)
    "HEIGHT": ("height", MM),
    "BODYMASS": ("mass", 1.0),
    "LLEGLENGTH": ("leg_length_left", MM),
    "RLEGLENGTH": ("leg_length_right", MM),
    "LKNEEWIDTH": ("knee_width_left", MM),
    "RKNEEWIDTH": ("knee_width_right", MM),
    "LANKLEWIDTH": ("ankle_width_left", MM),
    "RANKLEWIDTH": ("ankle_width_right", MM),
    "MARKERDIAMETER": ("marker_diameter", MM),
    "INTERASISDISTANCE": ("inter_asis_distance", MM),
}


def _strings(reader: c3dlib.Reader, name: str) -> list[str]:
    param = reader.get(name)
    if param is None:
        return []
    try:
        return [s.strip(_PADDING) for s in param.string_array]
    except _LIBRARY_ERRORS:
        return []


def _point_labels(reader: c3dlib.Reader) -> list[str]:
    """``POINT:LABELS`` continued by ``LABELS2``, ``LABELS3``... (255 labels each), ``POINT:USED`` long."""
    labels = _strings(reader, "POINT:LABELS")
    block = 2
    while len(labels) < reader.point_used and reader.get(f"POINT:LABELS{block}") is not None:
        labels += _strings(reader, f"POINT:LABELS{block}")
        block += 1
    return labels[: reader.point_used]


def _events(reader: c3dlib.Reader, start_time: float, duration: float) -> list[Event]:
    used = reader.get("EVENT:USED")
    times = reader.get("EVENT:TIMES")
    if used is None or times is None or used.int16_value <= 0:
        return []
    pairs = np.asarray(times.float_array, dtype=float).reshape(-1, 2)[: used.int16_value]
    padding = [""] * len(pairs)  # a missing or short LABELS or CONTEXTS parameter
    labels = (_strings(reader, "EVENT:LABELS") + padding)[: len(pairs)]
    contexts = (_strings(reader, "EVENT:CONTEXTS") + padding)[: len(pairs)]
    events = []
    for (minutes, seconds), label, context in zip(pairs, labels, contexts):
        side, kind = _side_and_kind(label, context)
        time = float(60.0 * minutes + seconds - start_time)
        # Files cut from a longer capture keep events outside their frames: drop those.
        if kind is None or side is None or not 0.0 <= time <= duration:
            continue
        events.append(Event(side, kind, time))
    return sorted(events, key=lambda e: e.time)


def _side_and_kind(label: str, context: str) -> tuple[str | None, str | None]:
    """The side and kind of an event from its label and context; None for what they do not say.

    The side is the context's (``Left``, ``Right``), else the label's: a leading ``Left``/``Right``
    word (``Left Foot Strike``) or ``L``/``R`` letter (``LHS``, ``RTO``, ``L_FS``). The kind is the
    rest of the label: Foot Strike, Heel Strike, Initial Contact, HS, FS, IC -> ``foot_strike``;
    Foot Off, Toe Off, TO, FO -> ``foot_off``.
    """
    text = " ".join(label.lower().replace("_", " ").replace("-", " ").split())
    side = context.strip().lower() if context.strip().lower() in ("left", "right") else None
    first, _, rest = text.partition(" ")
    if text in _EVENT_KINDS:
        return side, _EVENT_KINDS[text]
    if first in ("left", "right") and rest in _EVENT_KINDS:
        return side or first, _EVENT_KINDS[rest]
    if text[:1] in ("l", "r") and text[1:].strip() in _EVENT_KINDS:
        return side or _EVENT_SIDES[text[:1]], _EVENT_KINDS[text[1:].strip()]
    return side, None


def _anthropometrics(reader: c3dlib.Reader) -> dict[str, float]:
    values = {}
    for name, (key, scale) in _PROCESSING.items():
        param = reader.get(f"PROCESSING:{name}")
        if param is None:
            continue
        try:
            value = float(param.float_value)
        except _LIBRARY_ERRORS:
            continue
        if np.isfinite(value) and value > 0:
            values[key] = value * scale
    return values


def _check_header(reader: c3dlib.Reader, path: Path, size: int) -> tuple[float, int]:
    """The point rate and the number of frames, once the file is known to hold every declared frame.

    Raises
    ------
    CaptureError
        A rate that is not finite or outside [MIN_RATE, MAX_RATE], a scale that is not finite, no
        frame, or more frames of points and analog samples than the file's bytes can hold.
    """
    rate = float(reader.point_rate)
    if not MIN_RATE <= rate <= MAX_RATE:
        raise CaptureError(path, "POINT:RATE", f"{rate!r} frames per second",
                           f"give a rate between {MIN_RATE:g} and {MAX_RATE:g}")
    scale = float(reader.point_scale)
    if not np.isfinite(scale):
        raise CaptureError(path, "POINT:SCALE", f"{scale!r} is not a number", "re-export the trial as C3D")
    n_frames = int(reader.last_frame) - int(reader.first_frame) + 1
    if n_frames <= 0:
        raise CaptureError(path, "POINT:FRAMES", "the file has no frames", "export the whole trial")
    word = 4 if scale < 0 else 2
    analog_words = int(reader.analog_used) * int(reader.analog_per_frame)
    if analog_words < 0:
        raise CaptureError(path, "ANALOG:RATE", f"{analog_words} analog samples per frame",
                           "re-export the trial as C3D")
    frame_bytes = word * (4 * int(reader.point_used) + analog_words)
    data_start = (int(reader.header.data_block) - 1) * 512
    if data_start < 512 or data_start + n_frames * frame_bytes > size:
        raise CaptureError(path, "POINT:FRAMES",
                           f"truncated: {n_frames} frames of {frame_bytes} bytes from byte {data_start} "
                           f"need {data_start + n_frames * frame_bytes} bytes, the file has {size}",
                           "copy or export the file again")
    return rate, n_frames


def _read_points(reader: c3dlib.Reader, path: Path, size: int) -> tuple[list[str], np.ndarray, float, str]:
    """Labels, (n_frames, n_labels, 4) point data (file units), rate and units."""
    labels = _point_labels(reader)
    if reader.point_used <= 0 or not labels:
        raise CaptureError(path, "POINT:USED", "the file has no 3-D points", "export the markers with the trial")
    units_param = reader.get("POINT:UNITS")
    units = units_param.string_value.strip(_PADDING) if units_param is not None else "mm"
    if unit_scale(units) is None:
        raise CaptureError(path, "POINT:UNITS", f"unknown unit {units!r}", "use mm, cm or m")
    rate, n_frames = _check_header(reader, path, size)
    frames = [points[:, :4] for _, points, _ in reader.read_frames()]
    if len(frames) < n_frames:
        raise CaptureError(path, "POINT:DATA", f"truncated: {len(frames)} of {n_frames} frames",
                           "copy or export the file again")
    if len({len(frame) for frame in frames}) != 1 or len(frames[0]) < len(labels):
        raise CaptureError(path, "POINT:DATA", "frames of unequal size (truncated file)", "re-export the trial")
    return labels, np.stack(frames)[:, : len(labels)].astype(float), rate, units


def read_c3d(path: str | Path) -> MarkerTrial:
    """Read the markers, events and anthropometrics of a C3D file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    MarkerTrial

    Raises
    ------
    CaptureError
        Not a regular C3D file, truncated, no 3-D points, unknown units, an absurd rate, or no
        marker ever seen.
    """
    path = Path(path)
    handle, size = open_regular(path, "a C3D file", CaptureError)
    try:
        with handle, warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")  # c3d warns about files without analog data
            reader = c3dlib.Reader(handle)
            labels, data, rate, units = _read_points(reader, path, size)
            first_frame = int(reader.first_frame)
            subject = next((s for s in _strings(reader, "SUBJECTS:NAMES") if s), path.stem)
            events = _events(reader, (first_frame - 1) / rate, (len(data) - 1) / rate)
            anthropometrics = _anthropometrics(reader)
    except CaptureError:
        raise
    except _LIBRARY_ERRORS as exc:
        raise CaptureError(
            path, "header", f"not a readable C3D file ({type(exc).__name__}: {exc})", "re-export the trial as C3D"
        ) from None
    with np.errstate(all="ignore"):
        xyz = data[..., :3] * unit_scale(units)
    xyz[data[..., 3] < 0] = np.nan
    xyz[~np.isfinite(xyz)] = np.nan
    if np.isnan(xyz).all():
        raise CaptureError(path, "POINT:DATA", "no marker is seen in any frame", "check the labelling of the trial")
    markers = {}
    for index, label in enumerate(labels):
        markers.setdefault(label, xyz[:, index])
    return MarkerTrial(path, subject, rate, first_frame, markers, events, anthropometrics, unit_scale(units))


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The joint centres of a C3D file (the reader of the capture table, :mod:`gaitexport.capture`)."""
    from .joints import joint_centres

    return joint_centres(read_c3d(path), options.label_map), {}
