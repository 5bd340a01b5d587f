"""Figures of a walk (matplotlib, no screen needed), as PNG (300 dpi), SVG or PDF: the angles over one
gait cycle (paper Fig. 10, and the ankles) and the poulaines in the (y, z), (x, z) and (x, y) planes
with their characteristic points (Fig. 11); an overlay of several walks on demand.

The angles are not the animation's frames: the cycle is sampled at :data:`CYCLE_SAMPLES` phases from
the right foot's strike (where its heel comes to the ground, as the assets' events have it), the
walk's plan evaluated there (:meth:`gaitexport.method.contacts.ContactPlan.at`) and the inverse
kinematics solved on its targets with the walk's settings, after a cycle of warm-up (the solver's
secondary tasks depend on the path), then the ankles that give the planned feet (:func:`sample_cycle`). The right foot's stance is shaded and each
foot's toe off marked. Right is solid blue, left dashed vermilion (Okabe-Ito colours) in every view.

Same inputs, same bytes: no dates or software versions in the files, a fixed SVG hash salt.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io.writing import atomic_write_bytes
from ..method.contacts import Placement
from ..method.feet import contact_events, foot_points, solved_at, toe_angles
from ..method.motion import Motion
from ..model.chain import DOF_NAMES
from ..units import ANGLE_DECIMALS, quantised

__all__ = ["CycleCurves", "sample_cycle", "write_png", "write_svg", "write_pdf", "write_angles", "write_poulaines",
           "CYCLE_SAMPLES", "PNG_DPI"]

CYCLE_SAMPLES = 201
"""Samples of the plotted cycle, both ends included (every 0.5 % of the cycle; gait labs use 101)."""
PNG_DPI = 300
"""Resolution of the PNG figures, dots per inch."""
_SIDES = {"right": {"color": "#0072B2", "linestyle": "-"}, "left": {"color": "#D55E00", "linestyle": "--"}}
"""How each side is drawn in every view (Okabe-Ito colours, distinguishable without colour too)."""
_WALK_COLORS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
"""Colours of the walks of an overlay (then the line style tells the side)."""
_STYLE = {"font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 8, "xtick.labelsize": 7,
          "ytick.labelsize": 7, "svg.hashsalt": "gaitexport", "svg.fonttype": "none", "pdf.fonttype": 42,
          "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.5}
"""Matplotlib settings of the figures: readable at a journal's two-column width (7.2 in), text kept as
text (SVG) and TrueType (PDF) so that it can be edited, a fixed salt for the SVG's ids."""
_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
             "pdf": {"CreationDate": None, "ModDate": None, "Creator": None, "Producer": None}}
"""Metadata left out of each format (a date or a version would change the bytes)."""
_PANELS = [("pelvis_tilt", "pelvis tilt (anterior +)"), ("pelvis_list", "pelvis list (left up +)"),
           ("pelvis_rotation", "pelvis rotation (left forward +)"), ("hip_flexion_", "hip flexion (+)"),
           ("hip_adduction_", "hip adduction (+)"), ("hip_rotation_", "hip rotation (internal +)"),
           ("knee_flexion_", "knee flexion (+)"), ("ankle_angle_", "ankle dorsiflexion (+)")]
"""The angle panels: a column of the 11 DOFs (a side's prefix ends with ``_``; the knee in clinical signs,
the ankles from the feet) and its title."""


@dataclass(frozen=True)
class CycleCurves:
    """One gait cycle of a walk, sampled from the continuous solution (:func:`sample_cycle`).

    Attributes
    ----------
    percent : (n,) float array
        Percent of the cycle from the right foot's strike, 0 to 100.
    time : (n,) float array, seconds
        The walk's time of each sample (the cycle repeats: it may run past the walk's last frame).
    angles : (n, 11) float array, radians
        The joint angles, columns :data:`gaitexport.model.chain.DOF_NAMES` (the chain's signs).
    ankle_angles : (n, 2) float array, radians
        ankle_angle_r and ankle_angle_l (dorsiflexion positive).
    events : dict of (str, str) to float
        Percent of the cycle of each event, keyed (side, kind): ``("right", "foot_strike")`` is 0.
    """

    percent: np.ndarray
    time: np.ndarray
    angles: np.ndarray
    ankle_angles: np.ndarray
    events: dict[tuple[str, str], float]

    def column(self, name: str) -> np.ndarray:
        """(n,) degrees of a panel's angle: a DOF, ``knee_flexion_r``/``_l`` (clinical: flexion positive)
        or ``ankle_angle_r``/``_l``."""
        if name.startswith("ankle_angle_"):
            return np.degrees(self.ankle_angles[:, 0 if name.endswith("r") else 1])
        if name.startswith("knee_flexion_"):
            return -np.degrees(self.angles[:, DOF_NAMES.index("knee_angle_" + name[-1])])
        return np.degrees(self.angles[:, DOF_NAMES.index(name)])


def _cycle_events(walk: Motion, time: np.ndarray, placement: Placement) -> dict[tuple[str, str], float]:
    """Seconds of the events of the cycle that begins at the first right foot strike of the (n,) instants
    ``time`` (two cycles or more, where ``placement`` is the walk's plan), keyed (side, kind): the
    events of :func:`gaitexport.method.feet.contact_events`, as the assets carry them."""
    events = contact_events(time, foot_points(placement, toe_angles(placement, walk.plan), walk.feet))
    start = next(t for t, side, kind in events if side == "right" and kind == "foot_strike")
    times: dict[tuple[str, str], float] = {}
    for t, side, kind in events:
        if t >= start:
            times.setdefault((side, kind), t)
    return times


def sample_cycle(walk: Motion, samples: int = CYCLE_SAMPLES) -> CycleCurves:
    """One cycle of a walk from its right foot's strike, solved again at ``samples`` phases (see the
    module docstring): the plan's ankle targets, the inverse kinematics with the walk's settings after
    a cycle of warm-up at the same resolution, and the ankles that give the planned feet.

    Parameters
    ----------
    walk : Motion
    samples : int
        Samples of the cycle, both ends included (at least 2).

    Returns
    -------
    CycleCurves
    """
    duration = walk.retargeted.duration
    scan = np.linspace(0.0, 3.0 * duration, 6 * samples)  # the events of a cycle that starts within the first
    events = _cycle_events(walk, scan, walk.plan.at(scan))
    start = events[("right", "foot_strike")]
    time = start + duration * np.linspace(-1.0, 1.0, 2 * samples - 1)  # the warm-up cycle, then the cycle
    angles, ankles, _ = solved_at(walk, time)
    # at the main command's resolution: the solver's last bits follow the processor's kernels, the files must not
    angles, ankles = quantised(angles, ANGLE_DECIMALS), quantised(ankles, ANGLE_DECIMALS)
    cycle = slice(samples - 1, None)
    percent = {key: 100.0 * (t - start) / duration for key, t in events.items()}
    return CycleCurves(np.linspace(0.0, 100.0, samples), time[cycle], angles[cycle], ankles[cycle], percent)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure: Any, path: Path) -> Path:
    """Write a figure in its path's format (png, svg or pdf), without metadata that changes between runs."""
    kind = path.suffix.lstrip(".")
    buffer = io.BytesIO()
    figure.savefig(buffer, format=kind, dpi=PNG_DPI, metadata=_METADATA[kind])
    _pyplot().close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


def _style(index: int, side: str, overlay: bool) -> dict[str, str]:
    """A line's colour and style: by side for one walk; by walk (colour) and side (style) for an overlay."""
    style = dict(_SIDES[side])
    if overlay:
        style["color"] = _WALK_COLORS[index % len(_WALK_COLORS)]
    return style


def _mark_events(axis: Any, curves: CycleCurves) -> None:
    """Shade the right foot's stance and draw each side's toe off."""
    axis.axvspan(0.0, curves.events[("right", "foot_off")], color="0.85", alpha=0.6, linewidth=0, zorder=0)
    for side in ("right", "left"):
        axis.axvline(curves.events[(side, "foot_off")], color=_SIDES[side]["color"],
                     linestyle=_SIDES[side]["linestyle"], linewidth=0.8, alpha=0.7, zorder=1)


def _angle_legend(figure: Any, walks: int, labels: Sequence[str]) -> None:
    """One legend for the figure: the sides (and walks), the stance and the toe offs."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], **_SIDES["right"], label="right"), Line2D([], [], **_SIDES["left"], label="left")]
    if walks > 1:
        handles += [Line2D([], [], color=_WALK_COLORS[k % len(_WALK_COLORS)], label=label)
                    for k, label in enumerate(labels)]
    handles += [Patch(color="0.85", alpha=0.6, label="right stance")]
    handles += [Line2D([], [], **_SIDES[side], linewidth=0.8, alpha=0.7, label=f"{side} toe off") for side in _SIDES]
    figure.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, handlelength=2.5)


def write_angles(walks: Sequence[Motion], labels: Sequence[str], path: str | Path, title: str = "") -> Path:
    """The 11 angles, the knee in clinical signs, and the two ankle angles over one cycle from the right
    foot's strike (:func:`sample_cycle` of each walk), in percent of the cycle, degrees; the right
    foot's stance and the toe offs of the first walk marked. The format is the path's suffix."""
    plt = _pyplot()
    with plt.rc_context(_STYLE):
        figure, axes = plt.subplots(2, 4, figsize=(7.2, 4.6), sharex=True, layout="constrained")
        curves = [sample_cycle(walk) for walk in walks]
        for axis, (name, panel) in zip(axes.ravel(), _PANELS):
            _mark_events(axis, curves[0])
            for index, walk_curves in enumerate(curves):
                sides = (("right", "r"), ("left", "l")) if name.endswith("_") else (("right", ""),)
                for side, suffix in sides:
                    style = _style(index, side, len(walks) > 1) if suffix else {"color": "k", "linestyle": "-"}
                    axis.plot(walk_curves.percent, walk_curves.column(name + suffix), linewidth=1.1, **style)
            axis.set_title(panel)
            axis.set_xlim(0.0, 100.0)
            axis.set_ylabel("angle (deg)")
        for axis in axes[-1]:
            axis.set_xlabel("gait cycle (%)")
        figure.suptitle(title)
        figure.get_layout_engine().set(rect=(0.0, 0.06, 1.0, 0.94))
        _angle_legend(figure, len(walks), labels)
        return _save(figure, Path(path))


def _stance_arc(loop: Any, phase: np.ndarray) -> np.ndarray:
    """(n,) bool: the loop's phases between its strike (point 2) and its toe off (point 4)."""
    return (phase >= loop.phases[1]) & (phase <= loop.phases[3])


def write_poulaines(walks: Sequence[Motion], labels: Sequence[str], path: str | Path, title: str = "") -> Path:
    """Both poulaines (pelvis-centred, centimetres) in the frontal (y, z), sagittal (x, z) and transverse
    (x, y) planes, with points 1-4 (2: foot strike, 4: toe off) and the stance arc shaded. The format is
    the path's suffix."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    planes = [(1, 2, "lateral y (cm, left +)", "vertical z (cm)", "frontal (y, z)"),
              (0, 2, "forward x (cm)", "vertical z (cm)", "sagittal (x, z): the sides coincide"),
              (0, 1, "forward x (cm)", "lateral y (cm, left +)", "transverse (x, y)")]
    phase = np.linspace(0.0, 1.0, 801)
    with plt.rc_context(_STYLE):
        figure, axes = plt.subplots(1, 3, figsize=(7.2, 3.2), layout="constrained")
        for index, (walk, label) in enumerate(zip(walks, labels)):
            for side in ("right", "left"):
                loop = getattr(walk.retargeted, f"loop_{side}")
                curve, points = loop.evaluate(phase) * 100.0, loop.points * 100.0
                stance = np.where(_stance_arc(loop, phase)[:, None], curve, np.nan)
                style = _style(index, side, len(walks) > 1)
                name = f"{label} {side}" if len(walks) > 1 else side
                for axis, (a, b, xlabel, ylabel, panel) in zip(axes, planes):
                    axis.plot(stance[:, a], stance[:, b], color=style["color"], linewidth=5, alpha=0.2,
                              solid_capstyle="round", label=f"{name} stance")
                    axis.plot(curve[:, a], curve[:, b], linewidth=1.1, label=name, **style)
                    axis.plot(points[:, a], points[:, b], "o", color=style["color"], markersize=3)
                    for k, point in enumerate(points, start=1):
                        axis.annotate(str(k), (point[a], point[b]), fontsize=7, color=style["color"],
                                      xytext=(3, 3), textcoords="offset points")
                    axis.set(xlabel=xlabel, ylabel=ylabel, title=panel)
                    axis.set_aspect("equal", adjustable="datalim")
        figure.suptitle(title)
        figure.get_layout_engine().set(rect=(0.0, 0.1, 1.0, 0.9))
        handles, _ = axes[0].get_legend_handles_labels()
        handles.append(Line2D([], [], color="0.4", marker="o", markersize=3, linestyle="none",
                              label="points 1-4 (2: foot strike, 4: toe off)"))
        figure.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
        return _save(figure, Path(path))


def _title(walk: Motion, record: dict[str, Any]) -> str:
    """The figure's title: the target, the hypothesis and the database."""
    h, database = record["hypotheses"], record["database"]
    timing = f"{h['speed_m_s']:.2f} m/s" if h.get("speed_m_s") is not None else ""
    return (f"{walk.target.skeleton.name}: step {h['step_cm']:g} cm, spacing {h['spacing_cm']:g} cm, {timing}, "
            f"cycle {walk.retargeted.duration:.2f} s\ndatabase {database['name']} ({database['walks']} walks, "
            f"{database['id'][:12]})")


def _write_figures(walk: Motion, record: dict[str, Any], path: str | Path, kind: str) -> list[Path]:
    """``<stem>_angles.<kind>`` and ``<stem>_poulaines.<kind>``; the files written."""
    base = Path(path).with_suffix("")
    name, title = walk.target.skeleton.name, _title(walk, record)
    return [write_angles([walk], [name], base.with_name(f"{base.name}_angles.{kind}"), title),
            write_poulaines([walk], [name], base.with_name(f"{base.name}_poulaines.{kind}"), title)]


def write_png(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """The walk's two figures at :data:`PNG_DPI`, ``<stem>_angles.png`` and ``<stem>_poulaines.png``."""
    return _write_figures(walk, record, path, "png")


def write_svg(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """The walk's two figures as SVG (text as text), ``<stem>_angles.svg`` and ``<stem>_poulaines.svg``."""
    return _write_figures(walk, record, path, "svg")


def write_pdf(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """The walk's two figures as PDF (TrueType text), ``<stem>_angles.pdf`` and ``<stem>_poulaines.pdf``."""
    return _write_figures(walk, record, path, "pdf")
