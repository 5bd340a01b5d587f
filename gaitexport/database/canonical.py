"""The canonical content of a walk database and its id.

The database's ``id`` is the SHA-256 of its canonical content: every field but ``id`` and
``generator``, as JSON with sorted keys, no blanks, ASCII escapes and Python's shortest
round-trip numbers, after every float is rounded to a stated resolution of its unit (see
:data:`RESOLUTION_DIGITS`: 1e-7 m, 1e-8 s and rad, ...). The resolution is far coarser than the
differences between processors' floating-point kernels (at most about 1e-14 m on these
computations) and far finer than anything a capture measures, so the same captures give the same
id on any machine, and assets cite it.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS

__all__ = ["RESOLUTION_DIGITS", "NORMALISED_DIGITS", "rounded", "canonical_bytes", "database_id"]


RESOLUTION_DIGITS: tuple[tuple[str, int], ...] = (
    ("_m_s", 7),    # speeds: 1e-7 m/s
    ("_m", LENGTH_DECIMALS),  # lengths: 1e-7 m (0.1 micrometre)
    ("_s", 8),      # times: 1e-8 s
    ("_rad", ANGLE_DECIMALS),  # angles: 1e-8 rad
    ("_phase", 8),  # phases of the cycle: 1e-8
    ("_pct", 6),    # percentages: 1e-6 %
    ("_min", 5),    # cadences: 1e-5 steps/min
)
"""Decimal digits kept per unit, by the suffix of the nearest key that names a unit (``step_m``,
``fit_rms_m`` -> ``x``, ``measured`` -> ``time_s``). Floats under no such key are normalised
values (model points and tangents over the leg length, speed profiles, phases): 1e-7."""
NORMALISED_DIGITS = 7


def _digits(key: str, inherited: int) -> int:
    """Decimal digits for the floats under ``key`` (see :data:`RESOLUTION_DIGITS`)."""
    return next((digits for suffix, digits in RESOLUTION_DIGITS if key.endswith(suffix)), inherited)


def rounded(value: Any, digits: int = NORMALISED_DIGITS) -> Any:
    """``value`` with every float rounded to ``digits`` decimals (by its unit's key), JSON types only."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return round(float(value), digits) + 0.0  # + 0.0: -0.0 becomes 0.0
    if isinstance(value, np.ndarray):
        return rounded(value.tolist(), digits)
    if isinstance(value, dict):
        return {key: rounded(item, _digits(key, digits)) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [rounded(item, digits) for item in value]
    return value


def canonical_bytes(document: dict[str, Any]) -> bytes:
    """The canonical content of a document: rounded, without ``id`` and ``generator``."""
    content = {key: value for key, value in document.items() if key not in ("id", "generator")}
    return json.dumps(rounded(content), sort_keys=True, separators=(",", ":"), allow_nan=False).encode("ascii")


def database_id(document: dict[str, Any]) -> str:
    """The content hash of a database document (see the module docstring)."""
    return hashlib.sha256(canonical_bytes(document)).hexdigest()
