"""C3D (.c3d) of a walk: the joint centres and the feet as virtual markers, the gait events and the
subject's leg lengths (the `c3d` package).

Markers, millimetres (``POINT:UNITS`` ``mm``; the positions at :data:`~gaitexport.units.LENGTH_DECIMALS`
decimals of metres), float storage (``POINT:SCALE`` -1), one frame per
frame of the walk at its rate (``POINT:RATE``), the first frame numbered 1, in the world frame of
the assets (X forward, Y left, Z up; ground at Z = 0), residual 0 (seen) everywhere, under Plug-in
Gait's names (:data:`MARKERS`):

* the joint centres: ``PELVIS`` (the pelvis centre, the root), ``LHJC``/``RHJC`` (hips),
  ``LKJC``/``RKJC`` (knees), ``LAJC``/``RAJC`` (ankles);
* the feet, from the walk's foot model (:class:`gaitexport.model.foot.Foot`, the rig's joints of
  :mod:`gaitexport.export.rig`), points of its sole: ``LHEE``/``RHEE`` the heel; ``LTOE``/``RTOE``
  the ball, where Plug-in Gait puts its toe marker (over the second metatarsal head: the metatarsal
  heads are where the walk's toes bend); ``LMT5``/``RMT5`` the fifth metatarsal head, lateral of the
  ball by half the foot's width (:data:`MT5_LATERAL` of it; Plug-in Gait's name, which some labs
  write ``L5MT``).

Events (``EVENT`` group, as Vicon Nexus writes them): ``USED``, ``CONTEXTS`` (``Left``/``Right``),
``LABELS`` (``Foot Strike``/``Foot Off``), ``DESCRIPTIONS`` (Nexus's own), ``SUBJECTS``, ``TIMES``
((minutes, seconds) pairs; frame ``f`` is at ``(f - 1) / rate``, so the first frame is at 0),
``ICON_IDS`` and ``GENERIC_FLAGS``, from :func:`gaitexport.export.events.gait_events`.

The subject (``PROCESSING``, as Plug-in Gait names its measurements): ``LLegLength`` and
``RLegLength`` in millimetres, the walk's own legs (hip joint centre to knee to ankle joint centre,
femur + tibia; Plug-in Gait's own measure runs from the anterior superior iliac spine to the medial
malleolus, a few centimetres longer); neither height nor body mass, which the target does not give.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..io.writing import atomic_write_bytes
from ..method.motion import Motion
from ..units import LENGTH_DECIMALS, MM, quantised
from .events import gait_events
from .rig import FOOT_WIDTH_RATIO, JOINTS, walk_world_transforms

__all__ = ["write_c3d", "MARKERS", "EVENT_LABELS", "MT5_LATERAL", "marker_positions"]

_JOINT_CENTRES = {"PELVIS": None, "LHJC": "hip_left", "RHJC": "hip_right", "LKJC": "knee_left", "RKJC": "knee_right",
                  "LAJC": "ankle_left", "RAJC": "ankle_right"}
"""Marker label -> the chain's joint centre (None: the pelvis centre itself)."""
_FOOT_POINTS = {"LHEE": ("L", "Heel"), "RHEE": ("R", "Heel"), "LTOE": ("L", "Ball"), "RTOE": ("R", "Ball"),
                "LMT5": ("L", "MT5"), "RMT5": ("R", "MT5")}
"""Marker label -> the side and the rig's joint it sits at (``MT5``: lateral of the ball)."""
_FOOT_DESCRIPTIONS = {"Heel": "heel", "Ball": "second metatarsal head (the ball)", "MT5": "fifth metatarsal head"}
MARKERS = {**{label: "pelvis centre" if field is None else f"{field.replace('_', ' ')} joint centre"
              for label, field in _JOINT_CENTRES.items()},
           **{label: f"{'left' if side == 'L' else 'right'} {_FOOT_DESCRIPTIONS[point]}, on the sole"
              for label, (side, point) in _FOOT_POINTS.items()}}
"""Marker label -> its description (``POINT:DESCRIPTIONS``), in the order written."""
MT5_LATERAL = 0.5
"""The fifth metatarsal head's distance lateral of the ball / the foot's width
(:data:`gaitexport.export.rig.FOOT_WIDTH_RATIO` of its length): at the lateral edge of the foot."""
EVENT_LABELS = {"foot_strike": "Foot Strike", "foot_off": "Foot Off"}
_EVENT_DESCRIPTIONS = {"foot_strike": "The instant the heel strikes the ground",
                       "foot_off": "The instant the toe leaves the ground"}
"""Nexus's descriptions of its two gait events."""
_ICON_IDS = {"foot_strike": 1, "foot_off": 2}
"""Nexus's icons: 1 a foot strike, 2 a foot off."""


def _foot_positions(walk: Motion) -> np.ndarray:
    """(n_frames, len(_FOOT_POINTS), 3) world positions of the feet's markers, metres."""
    positions, orientations = walk_world_transforms(walk)
    columns = []
    for side, point in _FOOT_POINTS.values():
        ball = JOINTS.index(f"Pelvis/Hip{side}/Knee{side}/Ankle{side}/Ball{side}")
        if point != "MT5":
            columns.append(positions[:, JOINTS.index(f"{JOINTS[ball].rsplit('/', 1)[0]}/{point}{side}")])
            continue
        foot = walk.feet["left" if side == "L" else "right"]
        lateral = (1.0 if side == "L" else -1.0) * MT5_LATERAL * FOOT_WIDTH_RATIO * foot.length  # the foot's +y is left
        columns.append(positions[:, ball] + lateral * orientations[:, ball, :, 1])  # the toes turn about y
    return np.stack(columns, axis=1)


def marker_positions(walk: Motion) -> np.ndarray:
    """(n_frames, len(MARKERS), 3) world positions of the virtual markers, metres, in the order of :data:`MARKERS`."""
    chain = walk.chain
    centres = [walk.root + (0.0 if field is None else getattr(chain, field)) for field in _JOINT_CENTRES.values()]
    return np.concatenate([np.stack(centres, axis=1), _foot_positions(walk)], axis=1)


def _strings(group, name: str, description: str, values: list[str]) -> None:
    width = max(1, *(len(v) for v in values)) if values else 1
    group.add_str(name, description, "".join(v.ljust(width) for v in values), width, len(values))


def _add_events(writer, walk: Motion) -> None:
    events = gait_events(walk)
    group = writer.add_group(3, "EVENT", "Gait events")
    group.add("USED", "Number of events", 2, "<H", len(events))
    _strings(group, "CONTEXTS", "Event sides", [e.side.capitalize() for e in events])
    _strings(group, "LABELS", "Event labels", [EVENT_LABELS[e.kind] for e in events])
    _strings(group, "DESCRIPTIONS", "Event descriptions", [_EVENT_DESCRIPTIONS[e.kind] for e in events])
    _strings(group, "SUBJECTS", "Event subjects", [walk.target.skeleton.name] * len(events))
    minutes = np.floor(np.array([e.time for e in events]) / 60.0)
    times = np.stack([minutes, np.array([e.time for e in events]) - 60.0 * minutes], axis=0) if events else np.zeros((2, 0))
    # TIMES is (2, n) in C3D's Fortran order: the first dimension varies fastest.
    group.add_param("TIMES", desc="Event times (minutes, seconds)", bytes_per_element=4,
                    bytes=np.ascontiguousarray(times.T, dtype="<f4").tobytes(), dimensions=[2, len(events)])
    group.add_array("ICON_IDS", "Event icons", np.array([_ICON_IDS[e.kind] for e in events], dtype="<i2"))
    group.add_array("GENERIC_FLAGS", "Event flags", np.zeros(len(events), dtype="<i2"))


def _add_subject(writer, walk: Motion) -> None:
    """``PROCESSING``: the legs as Plug-in Gait names them, in mm (the names in its own mixed case, as
    Nexus writes them: the `c3d` package upper-cases a name it is given)."""
    skeleton = walk.target.skeleton
    group = writer.add_group(4, "PROCESSING", "Subject measurements")
    for name, side, length in (("LLegLength", "left", skeleton.leg_left), ("RLegLength", "right", skeleton.leg_right)):
        group.add(name, f"The {side} leg, hip to knee to ankle joint centre (mm)", 4, "<f", float(length / MM))
        group.get(name.upper()).name = name


def c3d_bytes(walk: Motion) -> bytes:
    """The walk as C3D bytes (see the module docstring)."""
    import c3d as c3dlib

    writer = c3dlib.Writer(point_rate=float(walk.fps), analog_rate=0.0, point_scale=-1.0, point_units="mm  ")
    positions = quantised(marker_positions(walk), LENGTH_DECIMALS) / MM  # the feet's come out of matrix kernels
    seen = np.zeros((len(MARKERS), 2))
    for frame in positions:
        writer.add_frames([(np.column_stack([frame, seen]), np.zeros((0, 0)))])
    writer.set_point_labels(list(MARKERS))
    _strings(writer.point_group, "DESCRIPTIONS", "Point descriptions", list(MARKERS.values()))
    _add_events(writer, walk)
    _add_subject(writer, walk)
    out = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the package warns about the analog group it leaves empty
        writer.write(out)
    return out.getvalue()


def write_c3d(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk's virtual markers, gait events and leg lengths as C3D, atomically; the file written."""
    return [atomic_write_bytes(Path(path), c3d_bytes(walk))]
