"""OpenSim joint angles (.mot), with the model they animate (.osim) and the gait events beside them.

OpenSim's header (name, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes``, ``endheader``),
then tab-separated ``time`` and every coordinate of the model that is not locked
(:data:`COORDINATES`): the 11 of the chain under OpenSim's names in degrees; ``ankle_angle_r`` and
``ankle_angle_l`` (degrees, dorsiflexion positive), ``ankle_adduction_r``/``_l`` and
``ankle_inversion_r``/``_l`` (degrees: the foot's turn and tilt against the shank,
:func:`gaitexport.export.osim.ankle_coordinates`); ``subtalar_angle_r``/``_l`` (0: the walk's foot
has no subtalar motion); ``mtp_angle_r``/``_l``, the toes' extension at the ball (degrees, positive
lifting the toes, OpenSim's sign about the model's mtp axis: :mod:`gaitexport.export.osim`);
``lumbar_extension``, ``lumbar_bending``, ``lumbar_rotation`` (0: the walk has no trunk motion, the
torso turns with the pelvis); and the pelvis translations ``pelvis_tx``/``ty``/``tz`` in metres in
OpenSim's axes (X forward, Y up, Z right) of Gait2392's pelvis origin
(:func:`gaitexport.export.osim.pelvis_origin`).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io.numbers import format_number
from ..io.writing import atomic_write_text
from ..method.motion import Motion
from ..model.chain import DOF_NAMES
from ..units import ANGLE_DECIMALS, quantised
from .osim import TO_OPENSIM, ankle_coordinates, pelvis_origin, write_osim

__all__ = ["write_mot", "COORDINATES"]

COORDINATES = (*DOF_NAMES, "ankle_angle_r", "ankle_angle_l", "ankle_adduction_r", "ankle_adduction_l",
               "ankle_inversion_r", "ankle_inversion_l", "subtalar_angle_r", "subtalar_angle_l",
               "mtp_angle_r", "mtp_angle_l", "lumbar_extension", "lumbar_bending", "lumbar_rotation",
               "pelvis_tx", "pelvis_ty", "pelvis_tz")
"""The .mot's columns after ``time``: every coordinate of the written model that is not locked."""


def _table(walk: Motion) -> np.ndarray:
    """(n_frames, 1 + len(COORDINATES)) time (s), then the coordinates (degrees; the translations in metres)."""
    n = len(walk.time)
    turns = [quantised(ankle_coordinates(walk.ankle_rotations[:, k], side)[:, 1:], ANGLE_DECIMALS)
             for k, side in enumerate("rl")]
    return np.column_stack([walk.time, np.degrees(walk.angles), np.degrees(walk.ankle_angles),
                            np.degrees(np.stack([turns[0], turns[1]], axis=2).reshape(n, 4)), np.zeros((n, 2)),
                            np.degrees(walk.toe_angles), np.zeros((n, 3)), pelvis_origin(walk) @ TO_OPENSIM.T])


def write_mot(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write the model's coordinates as an OpenSim .mot file, atomically, and the model beside it
    (:func:`gaitexport.export.osim.write_osim`); the files written."""
    path = Path(path)
    table = _table(walk)
    names = ["time", *COORDINATES]
    out = io.StringIO()
    out.write(f"{path.stem}\nversion=1\nnRows={len(table)}\nnColumns={len(names)}\ninDegrees=yes\nendheader\n")
    out.write("\t".join(names) + "\n")
    for row in table:
        out.write("\t".join(format_number(v) for v in row) + "\n")
    return [atomic_write_text(path, out.getvalue()), *write_osim(walk, record, path.with_suffix(".osim"))]
