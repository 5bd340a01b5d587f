"""Warnings about a generated walk that is possible but implausible: faster than walking, a cycle
shorter than any measured walk's (in dimensionless time), hypotheses outside what the database holds.

Each warning states the figure and what it is compared with, so that a user can judge it; none
stops the run (the limits that do are :mod:`gaitexport.method.retarget`'s and :mod:`gaitexport.pipeline`'s).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..units import CM, GRAVITY
from .hypotheses import RUNNING_FROUDE, froude_number

if TYPE_CHECKING:
    from ..database.walks import Database
    from .motion import Motion

__all__ = ["plausibility_warnings"]


def _dimensionless_duration(duration: Any, leg: Any) -> Any:
    """A cycle's duration in units of ``sqrt(leg / g)``: equal for dynamically similar walks (floats
    or arrays of them: seconds, metres)."""
    return duration * np.sqrt(GRAVITY / leg)


def _outside(name: str, value: float, values: np.ndarray, unit: str) -> str | None:
    """A warning when ``value`` (per leg length) lies outside the range of ``values`` ((n_walks,) array)."""
    low, high = float(values.min()), float(values.max())
    if low <= value <= high:
        return None
    side = "below" if value < low else "above"
    return (f"{name} {value:.3f} {unit} is {side} every walk of the database ({low:.3f}-{high:.3f}): the walk is "
            "extrapolated from the nearest ones")


def plausibility_warnings(walk: Motion, database: Database) -> list[str]:
    """What is implausible about a walk, one sentence each (empty when nothing is).

    Parameters
    ----------
    walk : Motion
    database : Database
        The database it was made from: its walks bound what is measured.
    """
    skeleton, h, result = walk.target.skeleton, walk.hypotheses, walk.retargeted
    leg = skeleton.leg_length
    warnings = []
    froude = froude_number(result.speed, leg)
    if froude > RUNNING_FROUDE:
        warnings.append(f"speed {result.speed:.2f} m/s on a {leg / CM:.1f} cm leg is a Froude number of {froude:.2f}: "
                        f"above {RUNNING_FROUDE:g} humans run rather than walk")
    pool = database.pool
    if pool.measured.any():
        shortest = float(np.min(_dimensionless_duration(pool.duration[pool.measured], pool.leg_length[pool.measured])))
        mine = _dimensionless_duration(result.duration, leg)
        if mine < shortest:
            warnings.append(f"a {result.duration:.3f} s cycle is {mine:.2f} sqrt(leg/g), shorter than any measured walk "
                            f"of the database ({shortest:.2f}, equal to {shortest * math.sqrt(leg / GRAVITY):.3f} s "
                            "on this leg)")
    for name, value, values in (
        ("stance height", h.stance_height / leg, pool.ratio["stance_height"]),
        ("step", h.step / leg, pool.ratio["step"]),
    ):
        warning = _outside(name, value, values, "leg lengths")
        if warning:
            warnings.append(warning)
    return warnings
