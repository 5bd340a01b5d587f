"""The sweep's fast paths against the plain computations they replace, on the Lucy fixture and the
default database: events found on a block of the fine grid, a retimed walk's kept quantities, the walk's memo of
what its angles give."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gaitexport import feet
from gaitexport.database import load_database
from gaitexport.errors import GaitExportError
from gaitexport.feet import _EVENT_GRID, events_of, plan_feet, planted_targets, planted_timing, root_heights, toe_angles
from gaitexport.pipeline import generate
from gaitexport.retarget import Hypotheses, _reach_margin, retarget
from gaitexport.skeleton import forward_kinematics
from gaitexport.targets import TargetOptions, load_target

from paths import FIXTURES

HYPOTHESES = [(step, spacing) for step in (0.2, 0.27, 0.35, 0.42, 0.5) for spacing in (0.0, 0.04, 0.1)]


@pytest.fixture(scope="module")
def database():
    return load_database(None)


@pytest.fixture(scope="module")
def lucy():
    return load_target(FIXTURES / "lucy.glb", TargetOptions())[0]


def _walks(database, lucy, placement="segments"):
    for step, spacing in HYPOTHESES:
        try:
            yield retarget(database, lucy.skeleton, Hypotheses(step=step, spacing=spacing), placement=placement)
        except GaitExportError:  # beyond reach: nothing to compare
            continue


@pytest.mark.parametrize("placement", ["segments", "cycle"])
def test_events_equal_the_interpolation_over_the_whole_grid(database, lucy, placement):
    compared = 0
    for walk in _walks(database, lucy, placement):
        events = events_of(walk)
        grid = np.linspace(0.0, walk.duration, _EVENT_GRID + 1)
        reached = walk.phases_at(grid)
        expected = np.interp([events.strike, events.off], reached, grid)
        assert np.abs(np.array([events.strike_time, events.off_time]) - expected).max() <= 1e-12 * walk.duration
        compared += 1
    assert compared >= 10


def test_a_retimed_walk_keeps_what_does_not_depend_on_its_duration(database, lucy):
    for walk in _walks(database, lucy):
        timed = planted_timing(walk)
        assert timed.duration != walk.duration
        assert timed.reach_margin == pytest.approx(_reach_margin(timed), abs=1e-12)
        fractions = np.linspace(0.0, 1.0, 11)
        assert np.abs(timed.phases_at(fractions * timed.duration) - walk.phases_at(fractions * walk.duration)).max() <= 1e-12


def test_a_retimed_walk_refuses_another_loop(database, lucy):
    walk = next(_walks(database, lucy))
    with pytest.raises(ValueError, match="loop_left"):
        walk.retimed(loop_left=walk.loop_right)


def test_the_walks_memo_follows_its_angles(database, lucy):
    walk = generate(database, lucy, Hypotheses(step=0.35, spacing=0.04))
    assert walk.chain is walk.chain
    bent = walk.angles + 0.01
    walk.angles = bent
    assert np.array_equal(walk.chain.ankle_left, forward_kinematics(lucy.skeleton, bent).ankle_left)


def test_feet_kept_for_one_chunk_equal_those_computed_chunk_by_chunk(database, lucy, monkeypatch):
    walk = generate(database, lucy, Hypotheses(step=0.35, spacing=0.04))
    kept = root_heights(walk), plan_feet(walk), toe_angles(walk)
    monkeypatch.setattr(feet, "_CHUNK", 5)  # the walk's 22 frames in 5 chunks, nothing kept
    chunked = replace(walk, angles=walk.angles.copy())
    chunked.feet, chunked.root, chunked.ankle_angles = walk.feet, walk.root, walk.ankle_angles
    assert len(walk.time) > 4 * feet._CHUNK
    for mine, theirs in zip(kept, (root_heights(chunked), plan_feet(chunked), toe_angles(chunked))):
        assert np.array_equal(mine, theirs)


def _carried_one_by_one(walk, time, trailing):
    """The carried shift of planted_targets, each instant's ankles evaluated on its own."""
    events = events_of(walk)
    leading = "right" if trailing == "left" else "left"
    strike, off = events.times(leading)[0], events.times(trailing)[1]
    overlap = (off - strike) % walk.duration
    shift = np.zeros((len(time), 3))
    if overlap >= 0.5 * walk.duration:
        return shift
    for k, t in enumerate(time):
        since = (t - strike) % walk.duration
        start = t - since
        at = t if since <= overlap else start + overlap
        (now_left, now_right), (then_left, then_right) = walk.ankles_at(np.array([at])), walk.ankles_at(np.array([start]))
        now, then = {"left": now_left[0], "right": now_right[0]}, {"left": then_left[0], "right": then_right[0]}
        fading = min(max((since - overlap) / (feet.SWING_BLEND * walk.duration), 0.0), 1.0)
        weight = 1.0 - fading * fading * (3.0 - 2.0 * fading)
        shift[k, :2] = (((now[leading] - then[leading]) - (now[trailing] - then[trailing])) * weight)[:2]
    return shift


def test_planted_targets_equal_their_instants_evaluated_one_by_one(database, lucy):
    for walk in list(_walks(database, lucy))[::3]:
        time = np.linspace(-0.2, 2.0, 37) * walk.duration
        left, right = planted_targets(walk, time)
        plain_left, plain_right = walk.ankles_at(time)
        assert np.abs(left - plain_left).max() > 1e-3 and np.abs(right - plain_right).max() > 1e-3  # carried, cm
        assert np.abs(left - plain_left - _carried_one_by_one(walk, time, "left")).max() <= 1e-12
        assert np.abs(right - plain_right - _carried_one_by_one(walk, time, "right")).max() <= 1e-12
