"""Numbers read from untrusted files, and numbers written to tables.

Every reader that takes numbers out of a text (a BVH line, an .osim element, a .vtp array) or a JSON
list (a glTF node) goes through :func:`parse_numbers` or :func:`finite_array`: the values are finite
(and within a bound when one is given) or the reader raises its own error class, naming the file and
the field.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["parse_numbers", "finite_array", "format_number"]

_EXCERPT = 40
"""Characters of a text that is not numbers shown in the message."""


def finite_array(values: Sequence[float] | np.ndarray, source: str | Path, field: str, error: type[InputError],
                 remedy: str, *, limit: float | None = None, count: int | None = None) -> np.ndarray:
    """(n,) float64 array of ``values``, each finite (and of magnitude at most ``limit``); ``count`` of
    them when given.

    Raises
    ------
    InputError
        Of class ``error``, naming ``source`` and ``field``, with ``remedy`` as the way out.
    """
    array = np.asarray(values, dtype=float).ravel()
    bounded = np.isfinite(array) if limit is None else np.isfinite(array) & (np.abs(array) <= limit)
    if not bounded.all():
        beyond = "" if limit is None else f" or beyond {limit:g}"
        raise error(source, field, f"holds a value that is not finite{beyond}", remedy)
    if count is not None and len(array) != count:
        raise error(source, field, f"holds {len(array)} numbers, not {count}", remedy)
    return array


def parse_numbers(text: str | Sequence[str], source: str | Path, field: str, error: type[InputError], remedy: str,
                  *, limit: float | None = None, count: int | None = None) -> np.ndarray:
    """(n,) float64 array of the whitespace-separated numbers of ``text`` (or of its words, already
    split), checked by :func:`finite_array`.

    Raises
    ------
    InputError
        Of class ``error``: a word that is not a number, a value not finite or beyond ``limit``, or not
        ``count`` of them.
    """
    words = text.split() if isinstance(text, str) else text
    try:
        values = np.array(words, dtype=float)
    except ValueError:
        shown = " ".join(words)[:_EXCERPT]
        raise error(source, field, f"{shown!r} is not a list of numbers", remedy) from None
    return finite_array(values, source, field, error, remedy, limit=limit, count=count)


def format_number(value: float, decimals: int = 8) -> str:
    """A table's text of a float: ``decimals`` decimals, trailing zeros dropped; a value that rounds to
    zero is "0" (never "-0": its sign is round-off, which another processor's kernels may give the
    other way)."""
    value = round(value, decimals) + 0.0
    return f"{value:.{decimals}f}".rstrip("0").rstrip(".") if value != 0 else "0"
