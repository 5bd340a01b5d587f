"""The Hermite (Coons) model of the poulaine and the speed profiles."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.model.poulaine import HermiteLoop, characteristic_points, fit_loop, fit_rms, speed_profile
from gaitexport.model.speed import average_speed_profile, fit_profile

RNG = np.random.default_rng(0)


def random_loop() -> HermiteLoop:
    points = np.array([[0.0, 0.05, -0.6], [0.3, 0.06, -0.78], [0.0, 0.05, -0.8], [-0.3, 0.04, -0.78]])
    points = points + RNG.normal(scale=0.01, size=(4, 3))
    tangents = np.array([[1.5, 0.0, -0.2], [0.1, 0.0, -0.3], [-0.9, 0.0, 0.0], [0.5, 0.0, 1.0]])
    return HermiteLoop(points, tangents + RNG.normal(scale=0.05, size=(4, 3)), np.array([0.0, 0.2, 0.5, 0.8]))


def test_loop_passes_through_its_points_with_its_tangents():
    loop = random_loop()
    np.testing.assert_allclose(loop.evaluate(loop.phases), loop.points, atol=1e-14)
    np.testing.assert_allclose(loop.evaluate(np.array([1.0])), loop.points[:1], atol=1e-14)
    np.testing.assert_allclose(loop.derivative(loop.phases), loop.tangents, atol=1e-12)


def test_loop_is_c1_at_every_point():
    loop = random_loop()
    eps = 1e-7
    for phase in loop.phases[1:]:
        before, after = loop.derivative(np.array([phase - eps])), loop.derivative(np.array([phase + eps]))
        np.testing.assert_allclose(before, after, atol=1e-5)


def test_fit_recovers_the_tangents_of_an_exact_model():
    loop = random_loop()
    time = np.linspace(0.0, 1.1, 111)
    samples = loop.evaluate(time / time[-1])
    points = np.rint(loop.phases * 110).astype(int)  # the phases lie on the sample grid
    fitted = fit_loop(samples, time, points)
    np.testing.assert_allclose(fitted.tangents, loop.tangents, atol=1e-9)
    assert fit_rms(fitted, samples, time).max() < 1e-12


def test_characteristic_points_in_loop_order():
    loop = random_loop()
    samples = loop.evaluate(np.linspace(0, 1, 201))
    p1, p2, p3, p4 = characteristic_points(samples)
    x = samples[:, 0]
    assert p1 == 0 and p2 == np.argmax(x[1:-2]) + 1 and p4 == p2 + np.argmin(x[p2:-1])
    assert abs(x[p3]) == np.min(np.abs(x[p2 : p4 + 1]))


def test_speed_profile_of_uniform_circle_is_one():
    time = np.linspace(0.0, 2.0, 401)
    angle = 2 * np.pi * time / 2.0
    circle = np.stack([np.cos(angle), np.sin(angle), 0 * angle], axis=1)
    np.testing.assert_allclose(speed_profile(circle, time), 1.0, atol=1e-3)


@pytest.mark.parametrize("basis", ["chebyshev", "fourier"])
def test_profile_fits_reproduce_their_own_basis_and_integrate_to_one(basis):
    phase = np.linspace(0, 1, 101)
    samples = 1.0 + 0.5 * np.cos(2 * np.pi * phase) + 0.2 * np.sin(4 * np.pi * phase)
    fit = fit_profile(samples, basis)
    assert fit.error_pct < 1e-6 if basis == "fourier" else fit.error_pct < 1e-3
    distance = fit.distance(phase)
    assert distance[0] == pytest.approx(0.0, abs=1e-12) and distance[-1] == pytest.approx(1.0, abs=1e-9)
    # The integral of 1 + 0.5 cos(2 pi p) + 0.2 sin(4 pi p) from 0 to p, over its value at 1 (= 1).
    expected = phase + 0.5 * np.sin(2 * np.pi * phase) / (2 * np.pi) + 0.2 * (1 - np.cos(4 * np.pi * phase)) / (4 * np.pi)
    np.testing.assert_allclose(distance, expected, atol=1e-5)


def test_average_speed_profile_is_the_mean_of_the_walks():
    profiles = 1.0 + RNG.normal(scale=0.1, size=(7, 101))
    fits = average_speed_profile(profiles)
    assert set(fits) == {"chebyshev", "fourier"}
    np.testing.assert_allclose(fits["chebyshev"].samples, profiles.mean(axis=0), atol=1e-15)


def test_characteristic_points_only_when_the_ankle_passes_under_the_pelvis():
    """An ankle always behind the pelvis has its x closest to 0 at point 2 itself: no points (a fit on them
    would have two equal phases); shifted forward to cross 0, point 3 lies strictly between 2 and 4."""
    samples = random_loop().evaluate(np.linspace(0, 1, 201))
    behind = samples - [samples[:, 0].max() + 0.01, 0.0, 0.0]
    assert characteristic_points(behind) is None
    crossing = samples - [samples[:, 0].max() - 0.001, 0.0, 0.0]  # x > 0 at point 2 alone
    p1, p2, p3, p4 = characteristic_points(crossing)
    assert p2 < p3 < p4 and crossing[p2, 0] > 0 > crossing[p4, 0]


def test_extent_is_the_range_of_the_curve_sampled_finely():
    """A loop's exact extent per axis against a million-point sampling of it (the sampling misses an
    extremum between two samples 1e-6 of a phase apart by a small fraction of 1e-7 m on these loops;
    leaving out the extrema inside the segments misses them by millimetres), and against SciPy's own
    piecewise cubic of the same points and tangents (``CubicHermiteSpline``: its values at the knots and
    at the roots of its derivative, found by SciPy), on loops of every shape: extrema inside the
    segments and at the points, and flat segments (no roots)."""
    from scipy.interpolate import CubicHermiteSpline

    rng = np.random.default_rng(5)
    phases_fine = np.linspace(0.0, 1.0, 1_000_001)
    for k in range(20):
        points, tangents = rng.normal(scale=0.2, size=(4, 3)), rng.normal(scale=0.5, size=(4, 3))
        if k % 5 == 0:
            tangents[:, 0], points[:, 0] = 0.0, 0.1  # a flat x: every segment constant
        loop = HermiteLoop(points, tangents, np.r_[0.0, np.sort(rng.uniform(0.05, 0.95, 3))])
        sampled = loop.evaluate(phases_fine)
        knots = np.r_[loop.phases, 1.0]
        for axis in range(3):
            low, high = loop.extent(axis)
            assert low <= sampled[:, axis].min() + 1e-12 and high >= sampled[:, axis].max() - 1e-12
            assert sampled[:, axis].min() - low < 1e-7 and high - sampled[:, axis].max() < 1e-7
            spline = CubicHermiteSpline(knots, np.r_[points[:, axis], points[0, axis]],
                                        np.r_[tangents[:, axis], tangents[0, axis]])
            turning = spline.derivative().roots(extrapolate=False)
            values = spline(np.r_[knots, turning[np.isfinite(turning)]])
            assert abs(low - values.min()) < 1e-12 and abs(high - values.max()) < 1e-12
