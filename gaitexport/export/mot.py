"""OpenSim joint angles (.mot), with the model they animate (.osim) and the gait events beside them.

OpenSim's header (name, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes``, ``endheader``),
then tab-separated ``time``, the 11 coordinates under OpenSim's names in degrees, ``ankle_angle_r``
and ``ankle_angle_l`` (degrees, dorsiflexion positive), and the pelvis translations
``pelvis_tx``/``ty``/``tz`` in metres in OpenSim's axes (X forward, Y up, Z right) of Gait2392's
pelvis origin (:func:`gaitexport.export.osim.pelvis_origin`).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io.numbers import format_number
from ..io.writing import atomic_write_text
from ..method.motion import Motion
from ..model.chain import DOF_NAMES
from .osim import pelvis_origin, write_osim

__all__ = ["write_mot"]


def write_mot(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write the joint angles as an OpenSim .mot file, atomically; the file written."""
    path = Path(path)
    origin = pelvis_origin(walk)
    translations = np.stack([origin[:, 0], origin[:, 2], -origin[:, 1]], axis=1)
    table = np.column_stack([walk.time, np.degrees(walk.angles), np.degrees(walk.ankle_angles), translations])
    names = ["time", *DOF_NAMES, "ankle_angle_r", "ankle_angle_l", "pelvis_tx", "pelvis_ty", "pelvis_tz"]
    out = io.StringIO()
    out.write(f"{path.stem}\nversion=1\nnRows={len(table)}\nnColumns={len(names)}\ninDegrees=yes\nendheader\n")
    out.write("\t".join(names) + "\n")
    for row in table:
        out.write("\t".join(format_number(v) for v in row) + "\n")
    return [atomic_write_text(path, out.getvalue()), *write_osim(walk, record, path.with_suffix(".osim"))]
