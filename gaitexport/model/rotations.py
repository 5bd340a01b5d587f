"""Rotations, vectorised with numpy: about an axis (the chain's DOFs, a skeleton file's X/Y/Z
channels, OpenSim's frames), composed, and between matrices and unit quaternions; unit and
perpendicular vectors. Every rotation helper of the package is here.

scipy's ``Rotation`` costs about 80 ms to import (its array-API layer), which the main command does
not pay. Quaternions are ``[x, y, z, w]`` (scalar
last, as glTF and scipy store them), of unit norm; matrices rotate column vectors.

:func:`matrix_to_quaternion` is Markley's (2008) method, which for each matrix picks the largest of
the trace and the diagonal entries, so that the component it divides by is the largest: accurate
at every angle. The operations and their order are scipy's, so the results are
``scipy.spatial.transform.Rotation``'s within a few units in the last place (the tests hold them
within 4 eps: scipy's own kernels differ between its versions and processors).

F. L. Markley, "Unit quaternion from rotation matrix", Journal of Guidance, Control, and Dynamics
31(2), 440-442, 2008.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["matrix_to_quaternion", "quaternion_to_matrix", "unit_quaternion_matrix", "axis_rotation", "coordinate_axis_entries",
           "coordinate_rotations", "named_axis_rotations", "composed_rotations", "rotation_about", "body_xyz_rotation",
           "unit_vector", "perpendicular_unit"]

_NEXT = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
"""For a largest diagonal entry ``i`` (row), the axes ``i, j, k`` in cyclic order."""


def _normalised(quaternions: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions divided by their norms, summed in component order (scipy's rounding)."""
    x, y, z, w = np.moveaxis(quaternions, -1, 0)
    return quaternions / np.sqrt(x * x + y * y + z * z + w * w)[..., None]


def _nearest_orthogonal(matrices: np.ndarray) -> np.ndarray:
    """(n, 3, 3) matrices, those whose ``M M^T`` is not the identity within 1e-12 replaced by the
    nearest orthogonal matrices (``U V^T`` of their singular value decompositions)."""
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
    flat = _nearest_orthogonal(m.reshape(-1, 3, 3))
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
    return _normalised(quaternions).reshape(*m.shape[:-2], 4)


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
    q = _normalised(np.asarray(quaternions, dtype=float))
    x, y, z, w = np.moveaxis(q, -1, 0)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    elements = [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
                2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
                2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2]
    return np.stack(elements, axis=-1).reshape(*q.shape[:-1], 3, 3)


def unit_quaternion_matrix(quaternion: list[float] | np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a (4,) quaternion [x, y, z, w] taken as unit, as glTF's nodes state theirs
    (not normalised first: :func:`quaternion_to_matrix` is)."""
    x, y, z, w = quaternion
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def axis_rotation(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices about a fixed unit axis (Rodrigues' formula), vectorized.

    About a coordinate axis (x, y or z, either sign: every DOF's), the matrices are filled from the
    sines and cosines directly, with the same bits as Rodrigues' formula gives
    (:func:`coordinate_rotations`).

    Parameters
    ----------
    axis : (3,) float array
        Unit rotation axis.
    angles : (n,) float array, radians

    Returns
    -------
    (n, 3, 3) float array
        One rotation matrix per angle.
    """
    angles = np.asarray(angles, dtype=float)
    axis = np.asarray(axis, dtype=float)
    entries = _AXIS_ENTRIES.get((axis + 0.0).tobytes())  # + 0.0: -0.0 components as 0.0
    if entries is not None:
        return coordinate_rotations(entries, angles[None, :])[0]
    kx, ky, kz = axis
    skew = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    sin = np.sin(angles)[:, None, None]
    cos = np.cos(angles)[:, None, None]
    return np.eye(3) + sin * skew + (1.0 - cos) * (skew @ skew)


def coordinate_axis_entries(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (m, 3) signed coordinate axes: which of :func:`coordinate_rotations`' five values each
    of the 9 entries of each axis's rotation matrix is, (m, 9) int array, and the axes' (m,) signs."""
    index = np.argmax(np.abs(axes), axis=1)
    rows = np.arange(len(axes))
    after, before = (index + 1) % 3, (index + 2) % 3
    choice = np.zeros((len(axes), 3, 3), dtype=np.intp)
    choice[rows, index, index] = 1
    choice[rows, after, after] = choice[rows, before, before] = 2
    choice[rows, before, after], choice[rows, after, before] = 3, 4
    choice, sign = choice.reshape(len(axes), 9), axes[rows, index]
    choice.flags.writeable = sign.flags.writeable = False  # kept and shared (_AXIS_ENTRIES, _DOF_ENTRIES)
    return choice, sign


_AXIS_ENTRIES = {(axis + 0.0).tobytes(): coordinate_axis_entries(axis[None, :])
                 for axis in np.vstack([np.eye(3), -np.eye(3)])}
""":func:`coordinate_axis_entries` of each of the six signed coordinate axes, by the bytes of the axis."""


def coordinate_rotations(entries: tuple[np.ndarray, np.ndarray], angles: np.ndarray) -> np.ndarray:
    """(m, n, 3, 3) rotations about m signed coordinate axes (their :func:`coordinate_axis_entries`) by
    (m, n) angles (radians), each entry what Rodrigues' formula ``I + sin K + (1 - cos) K^2`` rounds to:
    ``1 - (1 - cos)`` on the diagonal off the axis, ``0 + sin`` and ``0 - sin`` where K is +1 and -1,
    1 and +0 elsewhere (NaN everywhere for an angle that is not finite, as the formula gives)."""
    choice, sign = entries
    sin, cos = np.sin(angles), np.cos(angles)
    signed = sin * sign[:, None]
    zero = 0.0 + sin * 0.0
    values = np.stack([zero, 1.0 + zero, 1.0 - (1.0 - cos), 0.0 + signed, 0.0 - signed])
    picked = values[choice, np.arange(len(choice))[:, None]]  # (m, 9, n)
    return np.ascontiguousarray(picked.transpose(0, 2, 1)).reshape(len(choice), -1, 3, 3)


def named_axis_rotations(axis: str, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about one of a skeleton file's axes (``X``, ``Y``, ``Z``) by ``angles``
    ((n,) radians), for the column vectors of BVH and Acclaim files."""
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros((len(angles), 3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    out[:, k, k] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


def composed_rotations(order: str, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation of ``angles`` (n, len(order)) radians applied in ``order`` (first one first)."""
    out = np.tile(np.eye(3), (len(angles), 1, 1))
    for column, axis in enumerate(order):
        out = named_axis_rotations(axis, angles[:, column]) @ out
    return out


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about a non-zero (3,) ``axis`` (Rodrigues)."""
    x, y, z = axis / float(np.linalg.norm(axis))
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def body_xyz_rotation(angles: np.ndarray) -> np.ndarray:
    """Body-fixed X-Y-Z Euler angles, (3,) radians (OpenSim's frame ``orientation``), as a (3, 3) rotation."""
    matrix = np.eye(3)
    for axis, angle in zip(np.eye(3), angles):
        matrix = matrix @ rotation_about(axis, float(angle))
    return matrix


def unit_vector(vectors: np.ndarray) -> np.ndarray:
    """(..., 3) vectors divided by their lengths."""
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def perpendicular_unit(vector: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(3,) ``vector`` made perpendicular to the (3,) unit ``axis``, unit."""
    return unit_vector(vector - axis * (vector @ axis))
