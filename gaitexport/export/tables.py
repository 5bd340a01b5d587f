"""Joint-angle tables: OpenSim .mot and .csv.

``.mot``: OpenSim's header (name, ``version=1``, ``nRows``, ``nColumns``, ``inDegrees=yes``,
``endheader``), then tab-separated ``time``, the 11 coordinates under OpenSim's names in degrees,
and the pelvis translations ``pelvis_tx``/``ty``/``tz`` in metres in OpenSim's axes (X forward,
Y up, Z right). ``.csv``: time (s), the 11 angles (deg), the root (m) and both ankles relative
to the pelvis centre (m), internal axes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..motion import Motion
from ..skeleton import DOF_NAMES
from ..writing import atomic_write_text

__all__ = ["write_mot", "write_csv"]


def _number(value: float) -> str:
    return f"{value:.8f}".rstrip("0").rstrip(".") if abs(value) > 0 else "0"


def write_mot(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write the joint angles as an OpenSim .mot file, atomically; the file written."""
    path = Path(path)
    translations = np.stack([walk.root[:, 0], walk.root[:, 2], -walk.root[:, 1]], axis=1)
    table = np.column_stack([walk.time, np.degrees(walk.angles), translations])
    names = ["time", *DOF_NAMES, "pelvis_tx", "pelvis_ty", "pelvis_tz"]
    out = io.StringIO()
    out.write(f"{path.stem}\nversion=1\nnRows={len(table)}\nnColumns={len(names)}\ninDegrees=yes\nendheader\n")
    out.write("\t".join(names) + "\n")
    for row in table:
        out.write("\t".join(_number(v) for v in row) + "\n")
    return [atomic_write_text(path, out.getvalue())]


def write_csv(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """Write time, angles, root and ankles as CSV (units in the headers), atomically; the file written."""
    chain = walk.chain
    columns = {"time_s": walk.time}
    for index, name in enumerate(DOF_NAMES):
        columns[f"{name}_deg"] = np.degrees(walk.angles[:, index])
    for axis, name in enumerate("xyz"):
        columns[f"root_{name}_m"] = walk.root[:, axis]
    for side in ("left", "right"):
        ankle = getattr(chain, f"ankle_{side}")
        for axis, name in enumerate("xyz"):
            columns[f"ankle_{side}_{name}_m"] = ankle[:, axis]
    lines = [",".join(columns)]
    lines += [",".join(_number(columns[key][k]) for key in columns) for k in range(len(walk.time))]
    return [atomic_write_text(path, "\n".join(lines) + "\n")]
