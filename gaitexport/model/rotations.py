"""Rotation matrices and unit quaternions, vectorised with numpy.

The writers need only these two conversions; scipy's ``Rotation`` costs about 80 ms to import (its
array-API layer), which the main command does not pay. Quaternions are ``[x, y, z, w]`` (scalar
last, as glTF and scipy store them), of unit norm; matrices rotate column vectors.

:func:`matrix_to_quaternion` is Markley's (2008) method, which for each matrix picks the largest of
the trace and the diagonal entries, so that the component it divides by is the largest: accurate
at every angle. The operations and their order are scipy's, so the results are the same bits
(the tests hold them equal to ``scipy.spatial.transform.Rotation``).

F. L. Markley, "Unit quaternion from rotation matrix", Journal of Guidance, Control, and Dynamics
31(2), 440-442, 2008.
"""

from __future__ import annotations

import numpy as np

__all__ = ["matrix_to_quaternion", "quaternion_to_matrix"]

_NEXT = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
"""For a largest diagonal entry ``i`` (row), the axes ``i, j, k`` in cyclic order."""


def _unit(quaternions: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions divided by their norms, summed in component order (scipy's rounding)."""
    x, y, z, w = np.moveaxis(quaternions, -1, 0)
    return quaternions / np.sqrt(x * x + y * y + z * z + w * w)[..., None]


def _orthogonal(matrices: np.ndarray) -> np.ndarray:
    """(n, 3, 3) matrices, those whose ``M M^T`` is not the identity within 1e-12 replaced by the
    nearest orthogonal matrices (``U V^T`` of their singular value decompositions), as scipy does."""
    gramians = matrices @ np.swapaxes(matrices, -1, -2)
    crooked = ~np.isclose(gramians, np.eye(3), atol=1e-12).all(axis=(1, 2))
    if not crooked.any():
        return matrices
    u, _, vt = np.linalg.svd(matrices[crooked])
    straightened = matrices.copy()
    straightened[crooked] = u @ vt
    return straightened


def matrix_to_quaternion(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation matrices.

    Parameters
    ----------
    matrices : np.ndarray
        (..., 3, 3) rotation matrices, determinant > 0; those not orthogonal within 1e-12 are
        replaced by the nearest orthogonal matrices first.

    Returns
    -------
    np.ndarray
        (..., 4) float64 quaternions ``[x, y, z, w]``, unit norm, not made canonical (``w`` may be
        negative), as scipy's ``Rotation.from_matrix(...).as_quat()`` gives them.
    """
    m = np.asarray(matrices, dtype=float)
    flat = _orthogonal(m.reshape(-1, 3, 3))
    diagonal = np.diagonal(flat, axis1=1, axis2=2)
    trace = diagonal[:, 0] + diagonal[:, 1] + diagonal[:, 2]
    choice = np.argmax(np.column_stack([diagonal, trace]), axis=1)
    quaternions = np.empty((len(flat), 4))
    axis = choice < 3
    i, j, k = _NEXT[choice[axis]].T
    on_axis, r = flat[axis], np.arange(axis.sum())
    quaternions[axis, i] = 1.0 - trace[axis] + 2.0 * on_axis[r, i, i]
    quaternions[axis, j] = on_axis[r, j, i] + on_axis[r, i, j]
    quaternions[axis, k] = on_axis[r, k, i] + on_axis[r, i, k]
    quaternions[axis, 3] = on_axis[r, k, j] - on_axis[r, j, k]
    turn = flat[~axis]
    quaternions[~axis] = np.column_stack([turn[:, 2, 1] - turn[:, 1, 2], turn[:, 0, 2] - turn[:, 2, 0],
                                          turn[:, 1, 0] - turn[:, 0, 1], 1.0 + trace[~axis]])
    return _unit(quaternions).reshape(*m.shape[:-2], 4)


def quaternion_to_matrix(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions, normalised first.

    Parameters
    ----------
    quaternions : np.ndarray
        (..., 4) quaternions ``[x, y, z, w]`` of non-zero norm (a zero one gives NaN).

    Returns
    -------
    np.ndarray
        (..., 3, 3) float64 rotation matrices, as scipy's ``Rotation.from_quat(...).as_matrix()``.
    """
    q = _unit(np.asarray(quaternions, dtype=float))
    x, y, z, w = np.moveaxis(q, -1, 0)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    elements = [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
                2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
                2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2]
    return np.stack(elements, axis=-1).reshape(*q.shape[:-1], 3, 3)
