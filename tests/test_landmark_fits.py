"""The femoral head's RANSAC, vectorised: its batched 4-point fits against fit_sphere's least
squares, and the ball it finds on a synthetic femur's end (a sphere's cap on a shaft)."""

import numpy as np
import pytest

from gaitexport.targets.landmarks import _spheres_through, ball_sphere, fit_sphere


def test_batched_four_point_fits_are_fit_spheres():
    """Well-posed quadruples as fit_sphere's least squares within what their conditioning allows: both
    solve the same 4 x 4 system for (c, d), d = r^2 - |c|^2, by different kernels, whose rounding
    another processor changes; each component of the solution within 16 machine epsilons times the
    system's condition number times the solution's size, and the radius within what that error
    makes of it. Nearly coplanar ones (smallest singular value under 1e-6 of the largest) are fitted
    by fit_sphere itself: the same numbers."""
    rng = np.random.default_rng(20)
    quadruples = rng.normal(size=(500, 4, 3)) * 0.05
    quadruples[:50, 3] = quadruples[:50, 0] + 0.3 * (quadruples[:50, 1] - quadruples[:50, 0]) \
        + 0.2 * (quadruples[:50, 2] - quadruples[:50, 0])  # coplanar: ill-posed
    centres, radii = _spheres_through(quadruples)
    expected = [fit_sphere(q) for q in quadruples]
    reference_centres = np.array([c for c, _ in expected])
    reference_radii = np.array([r for _, r in expected])
    assert np.array_equal(centres[:50], reference_centres[:50]) and np.array_equal(radii[:50], reference_radii[:50])
    design = np.concatenate([2.0 * quadruples, np.ones((500, 4, 1))], axis=2)[50:]
    singular = np.linalg.svd(design, compute_uv=False)
    condition = singular[:, 0] / singular[:, -1]  # up to 1e6 here (the well-posed limit); mostly 10-1000
    c, r = reference_centres[50:], reference_radii[50:]
    d = r * r - np.sum(c * c, axis=1)
    # A backward-stable solve errs by about eps x condition x |solution|: the two differ here by at most
    # 0.31 of that (the centres of these 450 fits), so the factor 16 leaves a margin of 50. Another
    # processor's kernels round differently, by errors of that same order: a 10-fold margin stays.
    error = 16 * np.finfo(float).eps * condition * (1.0 + np.maximum(np.abs(c).max(axis=1), np.abs(d)))
    assert np.all(np.abs(centres[50:] - c).max(axis=1) <= error)
    # r^2 = d + |c|^2, so 2 r dr = dd + 2 c.dc and |dr| <= (|dd| + 2 |c| |dc|) / (2 r), with |dd| and
    # each component of dc within the error (|dc| within sqrt(3) of it): measured here, 1/87 of it.
    radius_error = (error + 2.0 * np.linalg.norm(c, axis=1) * np.sqrt(3.0) * error) / (2.0 * r)
    assert np.all(np.abs(radii[50:] - r) <= radius_error)


def _femur_end(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points of two thirds of a 2.3 cm ball centred at (0.03, 0, 0.40) m on a 1.5 cm shaft along z
    (to z = 0.33 m), 0.1 mm noise; and the true centre."""
    centre = np.array([0.03, 0.0, 0.40])
    directions = rng.normal(size=(1500, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    ball = centre + 0.023 * directions[directions[:, 0] > -0.5]
    angle, height = rng.uniform(0, 2 * np.pi, 1500), rng.uniform(0.33, 0.39, 1500)
    shaft = np.column_stack([0.015 * np.cos(angle), 0.015 * np.sin(angle), height])
    return np.concatenate([ball, shaft]) + rng.normal(size=(len(ball) + 1500, 3)) * 1e-4, centre


def test_ball_found_on_a_femur_end_and_the_same_each_time():
    points, centre = _femur_end(np.random.default_rng(21))
    found = ball_sphere(points, 0.40, np.array([0.0, 0.0, 1.0]), (np.zeros(3), np.array([1.0, 0.0, 0.0])))
    assert found is not None
    assert np.linalg.norm(found[0] - centre) < 2e-4 and found[1] == pytest.approx(0.023, abs=2e-4)
    again = ball_sphere(points, 0.40, np.array([0.0, 0.0, 1.0]), (np.zeros(3), np.array([1.0, 0.0, 0.0])))
    assert np.array_equal(found[0], again[0]) and found[1:] == again[1:]


@pytest.mark.parametrize("seed, population", [(0, 8), (0, 271), (1, 72), (2, 2000), (3, 10000),
                                              (36, 2000)])  # seed 36, 2000: a draw rejected (found by search)
@pytest.mark.parametrize("buffered", [False, True])
def test_quadruples_are_numpys_choice_calls(seed, population, buffered):
    """The RANSAC's quadruples drawn at once equal rng.choice(population, 4, replace=False) called
    2000 times, also from a generator holding half of a 64-bit word (after another draw)."""
    from gaitexport.targets.landmarks import _quadruples

    ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
    if buffered:
        ours.choice(5000, 2000, replace=False), theirs.choice(5000, 2000, replace=False)
        assert ours.bit_generator.state["has_uint32"]
    expected = np.array([theirs.choice(population, 4, replace=False) for _ in range(2000)])
    assert np.array_equal(_quadruples(ours, population, 2000), expected)
