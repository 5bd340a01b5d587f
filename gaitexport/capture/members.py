"""A walk's measured angle members, sampled from the side's foot strike: ``angles`` (hip, knee, ankle)
and ``arms`` (shoulder, elbow), the signs and sources of :mod:`gaitexport.capture.angles`.

Per angle, the file's own (:attr:`Trial.signals`: Plug-in Gait's model outputs, a ``.mot``'s
coordinates, the ASF's ankle) where the trial has it, read at the cycle's samples
(:attr:`Cycle.samples`), else the joint centres' and other points' (:attr:`Cycle.centre_angles`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .angles import ANGLE_SAMPLES, at_samples, filled
from .trial import ANGLE_JOINTS, ARM_JOINTS

if TYPE_CHECKING:
    from .cycles import Cycle
    from .trial import Trial

__all__ = ["angles_members"]


def _cycle_values(cycle: Cycle, trial: Trial, joint: str) -> tuple[np.ndarray | None, str | None]:
    """(n,) one angle at the cycle's samples, the file's own when the trial has it, else the joint
    centres'; and whether it is the file's ("file") or the centres' ("centres")."""
    key = f"{joint}_{cycle.side}"
    signal = trial.signals.get(key)
    if signal is not None:
        values = at_samples(signal, cycle.samples)
        if np.isfinite(values).any():
            return values, "file"
    values = cycle.centre_angles.get(joint)
    return (values, "centres") if values is not None else (None, None)


def _sampled(values: np.ndarray, strike: float) -> np.ndarray | None:
    """(ANGLE_SAMPLES,) a cycle's (n,) values at 0..100 % of the cycle from the foot strike: from the strike
    to the cycle's end, then on from its start, so that the last point is the first."""
    seen = filled(values)
    if seen is None:
        return None
    phases = np.linspace(0.0, 1.0, len(seen))
    curve = np.interp(np.mod(strike + np.linspace(0.0, 1.0, ANGLE_SAMPLES), 1.0), phases, seen)
    curve[-1] = curve[0]  # 100 % of the cycle is its 0 %: the same instant, whatever the rounding of the phase
    return curve


def _member(cycle: Cycle, trial: Trial, joints: tuple[str, ...], group: str,
            required: tuple[str, ...]) -> dict[str, Any] | None:
    """One member (``angles`` or ``arms``): its curves and where they come from; None without ``required``."""
    curves, kinds = {}, {}
    for joint in joints:
        values, kind = _cycle_values(cycle, trial, joint)
        curve = None if values is None else _sampled(values, cycle.foot_strike)
        if curve is not None and np.isfinite(curve).all():
            curves[f"{joint}_rad"], kinds[joint] = curve.tolist(), kind
    if not all(f"{joint}_rad" in curves for joint in required):
        return None
    file_joints = [j for j in joints if kinds.get(j) == "file"]
    centre_joints = [j for j in joints if kinds.get(j) == "centres"]
    parts = []
    if file_joints:
        parts.append(f"{', '.join(file_joints)}: {trial.signal_sources[f'{group}_{cycle.side}']}")
    if centre_joints:
        parts.append(f"{', '.join(centre_joints)}: {_centre_source(trial, cycle.side, group)}")
    return {**curves, "source": "; ".join(parts)}


def _centre_source(trial: Trial, side: str, group: str) -> str:
    methods = trial.methods
    if group == "angles":
        return (f"joint centres ({methods.get(f'hip_{side}', 'hip')}; {methods.get(f'knee_{side}', 'knee')}; "
                f"{methods.get(f'ankle_{side}', 'ankle')}) and the heel and toe points, in the cycle's sagittal plane")
    return "the trunk's top, shoulder, elbow and wrist points, in the cycle's sagittal plane"


def angles_members(cycle: Cycle, trial: Trial) -> dict[str, Any]:
    """The walk's ``angles`` (hip, knee, and the ankle where something gives the foot) and ``arms`` (where
    the capture carries the arms) members, over :data:`ANGLE_SAMPLES` points from the foot strike.

    Returns
    -------
    dict
        ``{"angles": {"hip_rad": [101], "knee_rad": [101], "ankle_rad": [101], "source": str},
        "arms": {"shoulder_rad": [101], "elbow_rad": [101], "source": str}}``, radians, the signs of
        :mod:`gaitexport.capture.angles`; ``ankle_rad`` absent without the foot, ``arms`` absent without the arms (both
        curves needed), ``angles`` absent when the hip or knee is unseen for more than
        :data:`gaitexport.capture.angles.MAX_UNSEEN` of the cycle.
    """
    members = {}
    angles = _member(cycle, trial, ANGLE_JOINTS, "angles", ("hip", "knee"))
    if angles is not None:
        members["angles"] = angles
    arms = _member(cycle, trial, ARM_JOINTS, "arms", ARM_JOINTS)
    if arms is not None:
        members["arms"] = arms
    return members
