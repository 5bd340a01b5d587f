"""PNG plots (matplotlib, no screen needed): the angles over the cycle (paper Fig. 10, and the ankles) and the
poulaines in the (y, z), (x, z) and (x, y) planes with their characteristic points (Fig. 11);
an overlay of several walks on demand. PNGs carry no timestamp (same inputs, same bytes)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..motion import Motion
from ..skeleton import DOF_NAMES
from ..writing import atomic_write_bytes

__all__ = ["write_png", "write_angles_png", "write_poulaines_png"]

_PANELS = [("pelvis", ["pelvis_tilt", "pelvis_list", "pelvis_rotation"]),
           ("hips", ["hip_flexion_", "hip_adduction_", "hip_rotation_"]), ("knees", ["knee_angle_"])]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure, path: Path) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    _pyplot().close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


def write_angles_png(walks: Sequence[Motion], labels: Sequence[str], path: str | Path) -> Path:
    """The 11 angles and the two ankle angles over the (first) cycle, in percent of the cycle, degrees."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, 4, figsize=(16, 4))
    for walk, label in zip(walks, labels):
        frames = int(round(walk.retargeted.duration * walk.fps)) + 1
        cycle = 100.0 * walk.time[:frames] / walk.retargeted.duration
        for axis, (title, names) in zip(axes, _PANELS):
            for name in names:
                for side, style in (("r", "-"), ("l", "--")) if name.endswith("_") else (("", "-"),):
                    column = DOF_NAMES.index(name + side)
                    axis.plot(cycle, np.degrees(walk.angles[:frames, column]), style,
                              label=f"{label} {name + side}" if len(walks) > 1 else name + side)
            axis.set_title(title)
            axis.set_xlabel("cycle (%)")
        for column, (side, style) in enumerate((("r", "-"), ("l", "--"))):
            axes[3].plot(cycle, np.degrees(walk.ankle_angles[:frames, column]), style,
                         label=f"{label} ankle_angle_{side}" if len(walks) > 1 else f"ankle_angle_{side}")
        axes[3].set_title("ankles (dorsiflexion +)")
        axes[3].set_xlabel("cycle (%)")
    axes[0].set_ylabel("angle (deg)")
    for axis in axes:
        axis.legend(fontsize=6)
    figure.tight_layout()
    return _save(figure, Path(path))


def write_poulaines_png(walks: Sequence[Motion], labels: Sequence[str], path: str | Path) -> Path:
    """Both poulaines in the (y, z), (x, z) and (x, y) planes, centimetres, with points 1-4."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, 3, figsize=(13, 4.5))
    planes = [(1, 2, "y (cm)", "z (cm)"), (0, 2, "x (cm)", "z (cm)"), (0, 1, "x (cm)", "y (cm)")]
    phase = np.linspace(0.0, 1.0, 400)
    for walk, label in zip(walks, labels):
        for loop, side in ((walk.retargeted.loop_left, "left"), (walk.retargeted.loop_right, "right")):
            curve = loop.evaluate(phase) * 100.0
            points = loop.points * 100.0
            for axis, (a, b, xlabel, ylabel) in zip(axes, planes):
                line, = axis.plot(curve[:, a], curve[:, b], label=f"{label} {side}" if len(walks) > 1 else side)
                axis.plot(points[:, a], points[:, b], "o", color=line.get_color(), markersize=4)
                for k, point in enumerate(points, start=1):
                    axis.annotate(str(k), (point[a], point[b]), fontsize=7, xytext=(3, 3), textcoords="offset points")
                axis.set_xlabel(xlabel)
                axis.set_ylabel(ylabel)
                axis.set_aspect("equal", adjustable="datalim")
    axes[0].set_title("frontal (y, z)")
    axes[1].set_title("sagittal (x, z)")
    axes[2].set_title("transverse (x, y)")
    axes[2].legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, Path(path))


def write_png(walk: Motion, record: dict, path: str | Path) -> list[Path]:
    """The walk's two figures, ``<stem>_angles.png`` and ``<stem>_poulaines.png``; the files written."""
    base = Path(path).with_suffix("")
    name = walk.target.skeleton.name
    return [write_angles_png([walk], [name], base.with_name(base.name + "_angles.png")),
            write_poulaines_png([walk], [name], base.with_name(base.name + "_poulaines.png"))]
