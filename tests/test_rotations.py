"""gaitexport.model.rotations against scipy's Rotation (the outside reference): the same values within a
few units in the last place (scipy's own kernels differ between its versions and processors) on valid
rotations, on nearly orthogonal matrices (orthogonalised first), and on unnormalised quaternions."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitexport.model.rotations import matrix_to_quaternion, quaternion_to_matrix


def _matrices(seed: int) -> np.ndarray:
    """(n, 3, 3) rotations: random ones, tiny ones, the half turns about the axes (trace -1) and the identity."""
    rng = np.random.default_rng(seed)
    random = Rotation.from_quat(rng.normal(size=(3000, 4))).as_matrix()  # uniform on SO(3), any scipy
    tiny = Rotation.from_rotvec(rng.normal(size=(300, 3)) * 1e-7).as_matrix()
    near_half = Rotation.from_rotvec(rng.normal(size=(300, 3)) * 1e-7).as_matrix() @ np.diag([1.0, -1.0, -1.0])
    special = np.array([np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])])
    return np.concatenate([random, tiny, near_half, special])


ULP = 4 * np.finfo(float).eps
"""Components of unit quaternions and rotation matrices are at most 1: a few of their last places."""


def _same_rotation(ours: np.ndarray, theirs: np.ndarray) -> bool:
    """Quaternions equal within :data:`ULP`, each as it is or opposite (q and -q are one rotation: at a
    half turn the side Markley's method picks may follow the last bit)."""
    side = np.where(np.sum(ours * theirs, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return bool(np.abs(ours - side * theirs).max() <= ULP)


@pytest.mark.parametrize("seed", [0, 1])
def test_matrix_to_quaternion_is_scipys(seed):
    matrices = _matrices(seed)
    assert _same_rotation(matrix_to_quaternion(matrices), Rotation.from_matrix(matrices).as_quat())


@pytest.mark.parametrize("noise", [1e-13, 1e-9, 1e-3])
def test_nearly_orthogonal_matrices_are_orthogonalised_first(noise):
    """A matrix whose M M^T is off the identity by more than 1e-12 is replaced by U V^T (its nearest
    orthogonal matrix) before Markley's method, one closer is taken as it is: the quaternions are
    scipy's of those matrices (scipy itself orthogonalises in some versions only)."""
    matrices = _matrices(2)
    crooked = matrices + np.random.default_rng(3).normal(size=matrices.shape) * noise
    off = ~np.isclose(crooked @ np.swapaxes(crooked, -1, -2), np.eye(3), atol=1e-12).all(axis=(1, 2))
    assert off.all() if noise >= 1e-9 else not off.any()  # both branches (1e-13: M M^T within 8e-13)
    u, _, vt = np.linalg.svd(crooked)
    orthogonalised = np.where(off[:, None, None], u @ vt, crooked)
    ours = matrix_to_quaternion(crooked)
    assert _same_rotation(ours, Rotation.from_matrix(orthogonalised).as_quat())
    assert np.abs(np.linalg.norm(ours, axis=-1) - 1.0).max() <= 1e-15


def test_quaternion_to_matrix_is_scipys_and_normalises():
    rng = np.random.default_rng(4)
    quaternions = rng.normal(size=(3000, 4)) * rng.uniform(0.1, 10.0, size=(3000, 1))
    for q in (quaternions, quaternions.astype(np.float32)):
        assert np.abs(quaternion_to_matrix(q) - Rotation.from_quat(q).as_matrix()).max() <= ULP


def test_round_trip_and_shapes():
    """Any leading shape, a single matrix too; a quaternion comes back as itself or its opposite (1e-15)."""
    matrices = _matrices(5)[:3000].reshape(30, 100, 3, 3)
    quaternions = matrix_to_quaternion(matrices)
    assert quaternions.shape == (30, 100, 4)
    assert np.abs(quaternion_to_matrix(quaternions) - matrices).max() <= 1e-15 * 4
    again = matrix_to_quaternion(quaternion_to_matrix(quaternions))
    same_side = np.sign(np.sum(again * quaternions, axis=-1, keepdims=True))
    assert np.abs(again * same_side - quaternions).max() <= 1e-15 * 4
    assert matrix_to_quaternion(np.eye(3)).tolist() == [0.0, 0.0, 0.0, 1.0]
    assert quaternion_to_matrix(np.array([0.0, 0.0, 2.0, 0.0])).tolist() == np.diag([-1.0, -1.0, 1.0]).tolist()
