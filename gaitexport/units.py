"""Units, the internal frame and named tolerances.

Inside gaitexport everything is SI: metres, seconds, radians. The command line speaks the
paper's units, centimetres and degrees; conversions happen only at that boundary, through the
helpers here.

The internal frame of a poulaine (Pronost et al. 2005, Fig. 5): origin at the pelvis centre (the
mid-point of the hip joint centres), x along the walking direction, z up, y to the left
(right-handed). It translates with the pelvis and does not rotate with it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "CM",
    "MM",
    "LENGTH_UNITS",
    "FILE_UNIT_RANGE",
    "GRAVITY",
    "ROUNDOFF",
    "TINY",
    "SINGULAR",
    "cm_to_m",
    "m_to_cm",
    "deg_to_rad",
    "rad_to_deg",
    "unit_scale",
]

CM = 0.01
"""One centimetre in metres."""
MM = 0.001
"""One millimetre in metres."""

LENGTH_UNITS: dict[str, float] = {
    "m": 1.0,
    "metre": 1.0,
    "meter": 1.0,
    "metres": 1.0,
    "meters": 1.0,
    "cm": CM,
    "centimetre": CM,
    "centimeter": CM,
    "mm": MM,
    "millimetre": MM,
    "millimeter": MM,
    "in": 0.0254,
    "inch": 0.0254,
}
"""Length unit names (lower case) and their size in metres."""

FILE_UNIT_RANGE = (1e-6, 1e3)
"""The metres per unit a file may declare or be given (``--bvh-unit``, a USD stage's ``metersPerUnit``,
an ASF's ``:units length``): a micrometre to a kilometre. Files use millimetres, centimetres, inches,
the CMU unit (0.056444 m) or metres; beyond, a damaged or hostile value."""

GRAVITY = 9.80665
"""Standard gravity, m/s^2 (for Froude numbers)."""

ROUNDOFF = 1e-12
"""Relative size of floating-point round-off in chains of computation here: comparisons of computed
values (a phase at the end of the cycle, a root's imaginary part, a residual at a threshold) allow it."""
TINY = 1e-15
"""Added to a norm before dividing by it, so that a zero vector divides to zero rather than to NaN."""
SINGULAR = 1e-12
"""A determinant below which a transform is taken as singular (not invertible)."""
LENGTH_DECIMALS = 7
"""Decimals of metres a computed length is kept to (1e-7 m) where it leaves a computation whose last
bits depend on the processor's kernels (a fit through LAPACK, a sum in a BLAS kernel's order): the
database's lengths, a measured skeleton's."""
ANGLE_DECIMALS = 8
"""Decimals of radians a computed angle is kept to (1e-8 rad; at the ankle, 1e-8 m), likewise: the
database's angles, a measured rest stance, the solved joint angles. Kernels of another processor
move the solver's angles by about 1e-15 rad: a value straddles a step of 1e-8 once in 10 million."""
TIME_DECIMALS = 8
"""Decimal digits of seconds an asset's event times are kept at (1e-8 s, the database's resolution of
times): they are read from positions that a processor's kernels round in their last bits."""


def quantised(values: np.ndarray | float, decimals: int) -> np.ndarray | float:
    """``values`` rounded to ``decimals`` (numpy's rounding: the same on every processor), -0.0 made 0.0."""
    return np.round(values, decimals) + 0.0


def quantised_transforms(matrices: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms with their rotations at :data:`ANGLE_DECIMALS` and their translations at
    :data:`LENGTH_DECIMALS`, as a file receives them: a component that should be zero then is
    (single precision would keep the 1e-19 of round-off, a different one on another processor)."""
    matrices = np.array(matrices, float)
    matrices[..., :3, :3] = quantised(matrices[..., :3, :3], ANGLE_DECIMALS)
    matrices[..., :3, 3] = quantised(matrices[..., :3, 3], LENGTH_DECIMALS)
    return matrices


def unit_scale(name: str) -> float | None:
    """Size of a length unit in metres, or None when the name is unknown.

    Parameters
    ----------
    name : str
        A unit name such as ``"mm"``, ``"cm"``, ``"m"`` (case and surrounding blanks ignored).
    """
    return LENGTH_UNITS.get(name.strip().lower())


def cm_to_m(value: float) -> float:
    """Centimetres to metres."""
    return float(value) * CM


def m_to_cm(value: float | np.ndarray) -> float | np.ndarray:
    """Metres to centimetres (scalars or arrays)."""
    return np.asarray(value) / CM if isinstance(value, np.ndarray) else float(value) / CM


def deg_to_rad(value: float | np.ndarray) -> float | np.ndarray:
    """Degrees to radians (scalars or arrays)."""
    return np.deg2rad(value) if isinstance(value, np.ndarray) else math.radians(value)


def rad_to_deg(value: float | np.ndarray) -> float | np.ndarray:
    """Radians to degrees (scalars or arrays)."""
    return np.rad2deg(value) if isinstance(value, np.ndarray) else math.degrees(value)
