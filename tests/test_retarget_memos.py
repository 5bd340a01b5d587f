"""What retargeting and timing keep from one hypothesis to the next, or from a walk to its retimed
copy, against the plain computations they replace, on the Lucy fixture and the default database: the
axes' donors kept by the pool, a retimed walk's events, the phases the feet's pitch reads, the right
ankle as the left's mirror, the Hermite basis and the ASP's integral."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.database.walks import WalkPool
from gaitexport.errors import GaitExportError
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import retarget
from gaitexport.method.stance import events_of, times_at
from gaitexport.model.poulaine import hermite_basis
from gaitexport.model.speed import distances, fit_profile

GRID = [(step, spacing) for step in (0.22, 0.3, 0.38, 0.46) for spacing in (0.0, 0.03, 0.07)]
"""A sweep's order: the spacings within each step."""


def _walk(database, lucy, step, spacing, walks=None):
    try:
        return retarget(database, lucy.skeleton, Hypotheses(step=step, spacing=spacing), walks=walks)
    except GaitExportError:  # beyond reach: nothing to compare
        return None


def test_walks_retargeted_in_a_sweeps_order_equal_those_from_a_fresh_pool(database, lucy):
    compared = 0
    for step, spacing in GRID:
        kept = _walk(database, lucy, step, spacing)  # the database's pool, its memos kept from the last ones
        fresh = _walk(database, lucy, step, spacing, walks=WalkPool(database.walks))
        assert (kept is None) == (fresh is None)
        if kept is None:
            continue
        for name in ("points", "tangents", "phases"):
            assert np.array_equal(getattr(kept.loop_left, name), getattr(fresh.loop_left, name))
        assert kept.corrections == fresh.corrections and kept.duration == fresh.duration
        assert kept.reach_margin == fresh.reach_margin
        for axis in "xyz":
            assert all(np.array_equal(a, b) for a, b in zip(kept.chosen.choices[axis], fresh.chosen.choices[axis]))
        compared += 1
    assert compared >= 8


def test_the_pool_keeps_the_last_keys_it_is_told(database):
    pool = WalkPool(database.walks)
    made = []

    def make(key):
        made.append(key)
        return key * 10

    for key in (1, 2, 3, 1, 2, 4, 1):
        assert pool.remembered("test", key, lambda key=key: make(key), size=3) == key * 10
    assert made == [1, 2, 3, 4, 1]  # 4 took the place of 1, the oldest; 1 then that of 2
    assert pool.remembered("other", 5, lambda: make(5)) == 50 and pool.remembered("other", 5, lambda: make(6)) == 50


def test_a_retimed_walks_events_equal_those_found_again(database, lucy):
    for step, spacing in GRID[::2]:
        walk = _walk(database, lucy, step, spacing)
        if walk is None:
            continue
        timed = walk.retimed(duration=0.83 * walk.duration)
        events = events_of(timed)
        found = times_at([timed], np.array([[events.strike, events.off]]))[0]
        assert timed.duration != walk.duration
        assert np.abs(np.array([events.strike_time, events.off_time]) - found).max() <= 1e-12 * timed.duration


def test_the_right_ankle_is_the_right_loops(database, lucy):
    walk = _walk(database, lucy, 0.35, 0.04)
    time = np.linspace(-0.3, 1.7, 41) * walk.duration
    left, right = walk.ankles_at(time)
    assert np.array_equal(left, walk.loop_left.evaluate(np.mod(walk.phases_at(time), 1.0)))
    assert np.array_equal(right, walk.loop_right.evaluate(np.mod(walk.phases_at(time + 0.5 * walk.duration), 1.0)))


def test_the_hermite_basis_equals_its_polynomials():
    u = np.r_[0.0, 1.0, np.random.default_rng(7).random(500), 1e-9, 1.0 - 1e-12]
    u2, u3 = u * u, u * u * u
    plain = np.stack([2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2], axis=1)
    assert np.array_equal(hermite_basis(u), plain)


def test_the_asps_integral_equals_its_formula(database):
    profile = database.speed_profile
    c = profile.coefficients
    phase = np.linspace(0.0, 1.0, 97)
    w = 2.0 * np.pi * np.arange(1, (len(c) - 1) // 2 + 1)
    angle = np.multiply.outer(phase, w)
    plain = (c[0] * phase + (np.sin(angle) @ (c[1::2] / w) + (1 - np.cos(angle)) @ (c[2::2] / w))) / c[0]
    # The harmonics by the angle-sum recurrence: ten steps of a few roundings each, on values of order 1.
    assert profile.basis == "fourier" and np.abs(profile.distance(phase) - plain).max() <= 1e-14
    assert profile.distance(np.array([0.0, 1.0])) == pytest.approx([0.0, 1.0], abs=1e-12)
    # Phase by phase: the same bits whether asked one at a time or all at once (no matrix product's sums).
    assert np.array_equal(profile.distance(phase), np.concatenate([profile.distance(phase[k:k + 1]) for k in range(len(phase))]))


def test_many_profiles_distances_asked_together_equal_each_alone(database):
    """Two Fourier fits and a Chebyshev one (the validation's folds have each their own), phases mixed."""
    samples = database.speed_profile.samples
    profiles = [database.speed_profile, fit_profile(samples[::-1], "fourier"), fit_profile(samples, "chebyshev")]
    phase = np.linspace(0.0, 1.0, 61)
    owner = np.arange(len(phase)) % 3
    together = distances(profiles, owner, phase)
    for k, profile in enumerate(profiles):
        assert np.array_equal(together[owner == k], profile.distance(phase[owner == k]))
