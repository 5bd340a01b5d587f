"""Searches and linear interpolation in many tables at once: what ``np.searchsorted`` and ``np.interp``
give in each, the tables stacked (or, for long ones, each read where it is: :func:`interp_each`).

Many walks planned together (:mod:`gaitexport.method.contacts`) each read their own tables (the arc
length along their loop, their feet's pitch, their segments' ends) at their own instants; one call
over all the instants replaces a call per walk, with the same values to the bit (the same search, the
same formula; one table, or many values per row, are left to numpy itself, row by row).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["count_at_most", "interp_rows", "interp_each"]

PER_ROW = 64
"""Values per row of a table from which its rows are read one by one by numpy (a search in C per row)
rather than all at once (a bisection of a dozen array operations per halving, over every value)."""


def _by_row(rows: np.ndarray, count: int) -> list[tuple[int, np.ndarray]]:
    """Per row of ``count`` that (n,) ``rows`` name, the row and the (k,) positions of its values."""
    order = np.argsort(rows, kind="stable")
    starts = np.searchsorted(rows[order], np.arange(count + 1))
    return [(row, order[starts[row]:starts[row + 1]]) for row in np.flatnonzero(np.diff(starts)).tolist()]


def count_at_most(values: np.ndarray, rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    """(n,) int: per value, how many entries of its row of ``table`` are at most it: ``np.searchsorted(
    table[row], value, side="right")`` (m for NaN, which numpy sorts last).

    Parameters
    ----------
    values : (n,) float array
    rows : (n,) int array
        Each value's row of the table.
    table : (h, m) float array
        Each row non-decreasing.
    """
    m = table.shape[1]
    if table.shape[0] == 1:
        return np.searchsorted(table[0], values, side="right")
    if len(values) >= PER_ROW * table.shape[0]:
        counts = np.empty(len(values), dtype=np.intp)
        for row, mine in _by_row(rows, table.shape[0]):
            counts[mine] = np.searchsorted(table[row], values[mine], side="right")
        return counts
    flat, base, last = table.ravel(), rows * m, np.isnan(values)
    low, high = np.zeros(len(values), dtype=np.intp), np.full(len(values), m, dtype=np.intp)
    for _ in range(int(m).bit_length()):  # the range halves each time: m < 2^bit_length
        middle = (low + high) // 2
        open_ = low < high
        at_most = open_ & ((flat[base + np.minimum(middle, m - 1)] <= values) | last)
        low = np.where(at_most, middle + 1, low)
        high = np.where(open_ & ~at_most, middle, high)
    return low


def interp_rows(x: np.ndarray, rows: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """(n,) ``np.interp(x[i], xp[rows[i]], fp[rows[i]])`` for every i: the values at or beyond a row's
    ends its end values, NaN for NaN.

    Parameters
    ----------
    x : (n,) float array
    rows : (n,) int array
        Each value's row of the tables.
    xp : (h, m) float array, m >= 2
        Each row increasing (a tie's first entry is never read, as in ``np.interp``), finite.
    fp : (h, m) float array
        The values at ``xp``, finite.
    """
    if xp.shape[0] == 1:
        return np.interp(x, xp[0], fp[0])
    if len(x) >= PER_ROW * xp.shape[0]:
        value = np.empty(len(x))
        for row, mine in _by_row(rows, xp.shape[0]):
            value[mine] = np.interp(x[mine], xp[row], fp[row])
        return value
    m = xp.shape[1]
    j = count_at_most(x, rows, xp) - 1
    inner = np.clip(j, 0, m - 2)
    flat_x, flat_f, base = xp.ravel(), fp.ravel(), rows * m
    x0, x1 = flat_x[base + inner], flat_x[base + inner + 1]
    f0, f1 = flat_f[base + inner], flat_f[base + inner + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (f1 - f0) / (x1 - x0)
        value = slope * (x - x0) + f0
    value = np.where(x0 == x, f0, value)
    value = np.where(j < 0, flat_f[base], value)
    value = np.where(j >= m - 1, flat_f[base + m - 1], value)
    return np.where(np.isnan(x), x, value)


def interp_each(x: np.ndarray, rows: np.ndarray, xp: Sequence[np.ndarray], fp: Sequence[np.ndarray]) -> np.ndarray:
    """(n,) ``np.interp(x[i], xp[rows[i]], fp[rows[i]])`` for every i, each row's tables its own arrays,
    never stacked: for long tables (a loop's arc length, thousands of entries), which a copy into one
    array would cost more to gather, in time and memory, than the values read from them.

    Parameters
    ----------
    x : (n,) float array
        Of any shape (a float too) when there is one row.
    rows : (n,) int array
        Each value's row.
    xp, fp : sequences of (m_row,) float arrays
        Per row, as ``np.interp`` reads them.
    """
    if len(xp) == 1:
        return np.interp(x, xp[0], fp[0])
    value = np.empty(len(x))
    for row, mine in _by_row(rows, len(xp)):
        value[mine] = np.interp(x[mine], xp[row], fp[row])
    return value
