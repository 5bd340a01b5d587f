"""OpenSim marker files (``.trc``): markers in metres, then joint centres as for C3D.

The format (OpenSim's "Marker (.trc) Files" page), tab-separated text::

    PathFileType  4  (X/Y/Z)  <the file's path when written>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    100.0     100.0       756        47          mm     100.0         1                   756
    Frame#  Time  C7        T10 ...             (each name over its three columns)
                  X1 Y1 Z1  X2 Y2 Z2 ...
    <blank line>
    1       0     NaN NaN NaN  ...               (a marker unseen in a frame: NaN or empty fields)

Conventions that matter here:

* ``Units`` (mm, cm, m) scales every coordinate to metres; ``DataRate`` is the sampling rate
  (``NumFrames`` and ``NumMarkers`` are checked against the table, never trusted to allocate);
* any axis may be up (OpenSim's own files are Y up, the KU Leuven exports walk along +X or -X): the
  vertical and the walking direction are found by :mod:`gaitexport.capture.cycles`;
* a value that is ``NaN``, empty, or not finite is an unseen marker; anything else that is not a
  number is refused with its line and column;
* the file has no events and no anthropometrics (no knee or ankle widths): the cycles' events are
  detected, and the knee centre comes from the medial knee marker or the ankle's measured width
  (:mod:`gaitexport.capture.joints`).

Subject: a ``.trc`` names no person. An OpenSim model beside the file (the subject's scaled
model, which the OpenSim workflow keeps with the trials it was fitted to) makes the folder one
person's: the subject is the folder's name, and the model is recorded with the walk. Without one,
the subject is the file's stem.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CaptureError
from ..io.files import read_regular_bytes
from ..units import unit_scale
from .trial import MAX_POSITION_M, MAX_RATE, MAX_TEXT_BYTES, MIN_RATE, MarkerTrial

if TYPE_CHECKING:
    from . import ReadOptions
    from .trial import Trial

__all__ = ["read_trial", "read_trc", "MAX_VALUES"]

MAX_VALUES = 40_000_000
"""Most coordinates read from one file (320 MB as float64: 100 markers for 18 minutes at 120 Hz)."""
_MAX_MARKERS = 10_000
_UNSEEN = {"", "nan", "-nan", "+nan"}


def _text(path: Path) -> list[str]:
    data = read_regular_bytes(path, "an OpenSim .trc marker file", CaptureError, MAX_TEXT_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # Windows paths in the first line; the table itself is ASCII
    return text.splitlines()


def _header(path: Path, lines: list[str]) -> tuple[float, float, int]:
    """The rate (frames per second), the unit (metres) and the declared number of markers.

    Raises
    ------
    CaptureError
        No ``PathFileType`` line, no header of names and values, or a rate, unit or marker count that
        is absent or out of bounds.
    """
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise CaptureError(path, "PathFileType", "not an OpenSim .trc marker file (no PathFileType line)",
                           "give a .trc file as OpenSim writes it")
    header = dict(zip((k.strip() for k in lines[1].split("\t")), (v.strip() for v in lines[2].split("\t"))))
    try:
        rate = float(header.get("DataRate", "nan"))
    except ValueError:
        rate = float("nan")
    if not MIN_RATE <= rate <= MAX_RATE:
        raise CaptureError(path, "DataRate", f"{header.get('DataRate', 'missing')[:40]!r} frames per second",
                           f"give a rate between {MIN_RATE:g} and {MAX_RATE:g}")
    scale = unit_scale(header.get("Units", ""))
    if scale is None:
        raise CaptureError(path, "Units", f"unknown unit {header.get('Units', 'missing')[:40]!r}", "use mm, cm or m")
    declared = header.get("NumMarkers", "")
    if not declared.isdigit() or not 1 <= int(declared) <= _MAX_MARKERS:
        raise CaptureError(path, "NumMarkers", f"{declared[:40]!r} markers",
                           f"give the number of markers, 1 to {_MAX_MARKERS}")
    return rate, scale, int(declared)


def _names(path: Path, line: str, declared: int) -> list[str]:
    fields = line.split("\t")
    if len(fields) < 3 or fields[0].strip().lower() not in ("frame#", "frame"):
        raise CaptureError(path, "line 4", "no marker names row (Frame# Time name ...)", "give the .trc's names row")
    names = [name.strip() for name in fields[2:] if name.strip()]
    if len(names) != declared:
        raise CaptureError(path, "NumMarkers", f"{declared} declared, {len(names)} names in line 4",
                           "fix the header or re-export the file")
    return names


def _value(path: Path, number: int, column: int, word: str, bound: float) -> float:
    """One coordinate in the file's unit: NaN when unseen (``NaN``, empty, not finite); ``bound``: the
    largest magnitude accepted."""
    if word.strip().lower() in _UNSEEN:
        return np.nan
    try:
        value = float(word)
    except ValueError:
        raise CaptureError(path, f"line {number}, column {column + 1}", f"{word[:40]!r} is not a number",
                           "fix or re-export the file") from None
    if not np.isfinite(value):
        return np.nan
    if abs(value) > bound:
        raise CaptureError(path, f"line {number}, column {column + 1}",
                           f"{word[:40]!r} is beyond {MAX_POSITION_M:g} m", "fix or re-export the file")
    return value


def _table(path: Path, lines: list[str], width: int, scale: float) -> tuple[np.ndarray, int]:
    """(n_frames, width) coordinates in the file's unit (``scale`` metres; NaN where unseen) and the first
    row's frame number.

    A row may stop short of ``width`` (trailing markers unseen); a longer row is refused.
    """
    rows = [(number, line) for number, line in enumerate(lines[5:], start=6) if line.strip()]
    if not rows:
        raise CaptureError(path, "data", "no frames", "export the whole trial")
    if len(rows) * width > MAX_VALUES:
        raise CaptureError(path, "data", f"{len(rows)} frames of {width} coordinates, more than {MAX_VALUES}",
                           "export a shorter trial or fewer markers")
    table = np.full((len(rows), width), np.nan)
    for k, (number, line) in enumerate(rows):
        fields = line.rstrip("\r\n").split("\t")
        values = fields[2:]
        if len(values) > width and any(v.strip() for v in values[width:]):
            raise CaptureError(path, f"line {number}", f"{len(values)} values for {width} coordinates",
                               "re-export the file")
        table[k, : min(width, len(values))] = [_value(path, number, column + 2, word, MAX_POSITION_M / scale)
                                              for column, word in enumerate(values[:width])]
    first = rows[0][1].split("\t")[0].strip()
    return table, int(first) if first.isdigit() and len(first) < 10 else 1


def read_trc(path: str | Path) -> MarkerTrial:
    """Read the markers of an OpenSim ``.trc`` file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    MarkerTrial
        Markers in metres in the file's axes, NaN where unseen; no events, no anthropometrics; the
        subject is the file's stem (:func:`read_trial` names the person).

    Raises
    ------
    CaptureError
        Not a regular file, not a .trc, an absurd rate, unit or marker count, names that do not match
        it, a value that is not a number, too many values, or no marker ever seen.
    """
    path = Path(path)
    lines = _text(path)
    rate, scale, declared = _header(path, lines)
    names = _names(path, lines[3], declared)
    if not lines[4].strip()[:1].upper() == "X":
        raise CaptureError(path, "line 5", "no coordinate names row (X1 Y1 Z1 ...)", "give the .trc's second names row")
    table, first_frame = _table(path, lines, 3 * len(names), scale)
    xyz = table.reshape(len(table), len(names), 3) * scale  # each value NaN or within MAX_POSITION_M (_value)
    if np.isnan(xyz).all():
        raise CaptureError(path, "data", "no marker is seen in any frame", "check the labelling of the trial")
    markers: dict[str, np.ndarray] = {}
    for index, name in enumerate(names):
        markers.setdefault(name, xyz[:, index])
    return MarkerTrial(path, path.stem, rate, first_frame, markers, unit=scale)


def _model_beside(path: Path) -> Path | None:
    """The one OpenSim model in the file's folder, or None (none, or several)."""
    models = sorted(p for p in path.parent.glob("*.osim") if p.is_file())
    return models[0] if len(models) == 1 else None


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The joint centres of a ``.trc`` file (the reader of the capture table, :mod:`gaitexport.capture`).

    The subject is the folder's name when the subject's scaled OpenSim model sits beside the file
    (recorded as the walk's ``model``), else the file's stem.
    """
    from .joints import joint_centres

    markers = read_trc(path)
    model = _model_beside(path)
    if model is not None:
        markers.subject = path.resolve().parent.name
    extra = {"model": options.describe(model)} if model is not None else {}
    return joint_centres(markers, options.label_map), extra
