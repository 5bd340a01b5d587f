"""C3D (.c3d) of a walk: the joint centres as virtual markers, and the gait events (the `c3d` package).

Markers, millimetres (``POINT:UNITS`` ``mm``), float storage (``POINT:SCALE`` -1), one frame per
frame of the walk at its rate (``POINT:RATE``), the first frame numbered 1, in the world frame of
the assets (X forward, Y left, Z up; ground at Z = 0), residual 0 (seen) everywhere:
``PELVIS`` (the pelvis centre, the root), ``LHJC``/``RHJC`` (hips), ``LKJC``/``RKJC`` (knees),
``LAJC``/``RAJC`` (ankles), Plug-in Gait's names for the joint centres.

Events (``EVENT`` group, as Vicon Nexus writes them): ``USED``, ``CONTEXTS`` (``Left``/``Right``),
``LABELS`` (``Foot Strike``/``Foot Off``), ``DESCRIPTIONS``, ``TIMES`` ((minutes, seconds) pairs;
frame ``f`` is at ``(f - 1) / rate``, so the first frame is at 0), ``ICON_IDS`` and
``GENERIC_FLAGS`` (see :mod:`gaitexport.export.events`).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..io.writing import atomic_write_bytes
from ..method.motion import Motion
from ..units import MM
from .events import gait_events

__all__ = ["write_c3d", "MARKERS", "EVENT_LABELS"]

MARKERS = {"PELVIS": None, "LHJC": "hip_left", "RHJC": "hip_right", "LKJC": "knee_left", "RKJC": "knee_right",
           "LAJC": "ankle_left", "RAJC": "ankle_right"}
"""Marker label -> the chain's joint centre (None: the pelvis centre itself)."""
EVENT_LABELS = {"foot_strike": "Foot Strike", "foot_off": "Foot Off"}
_ICON_IDS = {"foot_strike": 1, "foot_off": 2}
"""Nexus's icons: 1 a foot strike, 2 a foot off."""


def marker_positions(walk: Motion) -> np.ndarray:
    """(n_frames, len(MARKERS), 3) world positions of the virtual markers, metres."""
    chain = walk.chain
    return np.stack([walk.root + (0.0 if field is None else getattr(chain, field)) for field in MARKERS.values()],
                    axis=1)


def _strings(group, name: str, description: str, values: list[str]) -> None:
    width = max(1, *(len(v) for v in values)) if values else 1
    group.add_str(name, description, "".join(v.ljust(width) for v in values), width, len(values))


def _add_events(writer, walk: Motion) -> None:
    events = gait_events(walk)
    group = writer.add_group(3, "EVENT", "Gait events")
    group.add("USED", "Number of events", 2, "<H", len(events))
    _strings(group, "CONTEXTS", "Event sides", [e.side.capitalize() for e in events])
    _strings(group, "LABELS", "Event labels", [EVENT_LABELS[e.kind] for e in events])
    _strings(group, "DESCRIPTIONS", "Event descriptions",
             [f"The instant the {e.side} foot {'strikes the ground' if e.kind == 'foot_strike' else 'leaves it'}"
              for e in events])
    minutes = np.floor(np.array([e.time for e in events]) / 60.0)
    times = np.stack([minutes, np.array([e.time for e in events]) - 60.0 * minutes], axis=0) if events else np.zeros((2, 0))
    # TIMES is (2, n) in C3D's Fortran order: the first dimension varies fastest.
    group.add_param("TIMES", desc="Event times (minutes, seconds)", bytes_per_element=4,
                    bytes=np.ascontiguousarray(times.T, dtype="<f4").tobytes(), dimensions=[2, len(events)])
    group.add_array("ICON_IDS", "Event icons", np.array([_ICON_IDS[e.kind] for e in events], dtype="<i2"))
    group.add_array("GENERIC_FLAGS", "Event flags", np.zeros(len(events), dtype="<i2"))


def c3d_bytes(walk: Motion) -> bytes:
    """The walk as C3D bytes (see the module docstring)."""
    import c3d as c3dlib

    writer = c3dlib.Writer(point_rate=float(walk.fps), analog_rate=0.0, point_scale=-1.0, point_units="mm  ")
    positions = marker_positions(walk) / MM
    seen = np.zeros((len(MARKERS), 2))
    for frame in positions:
        writer.add_frames([(np.column_stack([frame, seen]), np.zeros((0, 0)))])
    writer.set_point_labels(list(MARKERS))
    _strings(writer.point_group, "DESCRIPTIONS", "Point descriptions",
             ["pelvis centre"] + [f"{field.replace('_', ' ')} joint centre" for field in list(MARKERS.values())[1:]])
    _add_events(writer, walk)
    out = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the package warns about the analog group it leaves empty
        writer.write(out)
    return out.getvalue()


def write_c3d(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk's virtual markers and gait events as C3D, atomically; the file written."""
    return [atomic_write_bytes(Path(path), c3d_bytes(walk))]
