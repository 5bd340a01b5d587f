"""The sweep's fast paths against the plain computations they replace, on the Lucy fixture and the
default database: events found on a block of the fine grid, a retimed walk's kept quantities, the walk's memo of
what its angles give, walks solved together."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gaitexport.errors import GaitExportError, SolveError
from gaitexport.method.contacts import plan_contacts, timed_by_stride
from gaitexport.method.feet import feet_of, foot_pitch
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.ik import IKSettings, solve, solve_many
from gaitexport.method.retarget import _reach_margin, retarget
from gaitexport.method.stance import _EVENT_GRID, events_of
from gaitexport.model.chain import forward_kinematics
from gaitexport.pipeline import generate

HYPOTHESES = [(step, spacing) for step in (0.2, 0.27, 0.35, 0.42, 0.5) for spacing in (0.0, 0.04, 0.1)]


def _targets(database, lucy, walk, time):
    """The ankles' targets of a retargeted walk at some instants, its feet planted as the pipeline plants them."""
    feet = feet_of(lucy)
    placement = timed_by_stride(plan_contacts(walk, feet, foot_pitch(database, walk))).at(time)
    return placement.left, placement.right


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
        timed = walk.retimed(duration=1.37 * walk.duration)
        assert timed.duration != walk.duration
        assert timed.reach_margin == pytest.approx(_reach_margin(timed), abs=1e-12)
        fractions = np.linspace(0.0, 1.0, 11)
        assert np.abs(timed.phases_at(fractions * timed.duration) - walk.phases_at(fractions * walk.duration)).max() <= 1e-12


def test_a_walk_whose_arc_table_was_let_go_gives_the_same_phases(database, lucy):
    """What a planned walk lets go of (pipeline: once every frame is placed) is made again, the same."""
    for walk in _walks(database, lucy):
        times = np.linspace(-0.3, 2.1, 37) * walk.duration
        before = walk.phases_at(times)
        walk.release_arc_table()
        assert "arc" not in walk.derived
        np.testing.assert_array_equal(walk.phases_at(times), before)
        assert walk.phases_at(times[5]) == before[5] and walk.phases_at(times.reshape(1, -1, 1)).shape == (1, 37, 1)


def test_walks_made_together_let_go_of_their_arc_tables_and_one_made_alone_keeps_it(database, lucy):
    """A sweep's batch holds no arc-length table once its frames are placed; the main command's walk keeps
    its own for its exports (their events read the plan again)."""
    from gaitexport.pipeline import RunSettings, generate, generate_many

    made = generate_many(database, lucy, [Hypotheses(step=0.35, spacing=0.04), Hypotheses(step=0.33, spacing=0.03)],
                         RunSettings(fps=24))
    assert all("arc" not in walk.retargeted.derived and "reach_instants" in walk.retargeted.derived for walk in made)
    alone = generate(database, lucy, Hypotheses(step=0.35, spacing=0.04), RunSettings(fps=24))
    assert "arc" in alone.retargeted.derived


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


def test_walks_solved_together_equal_those_solved_one_by_one(database, lucy):
    targets = []
    for k, walk in enumerate(_walks(database, lucy)):
        time = np.arange(int(walk.duration * (24 + 12 * (k % 3))) + 1) / (24 + 12 * (k % 3))  # frame counts differ
        targets.append(_targets(database, lucy, walk, time))
    left, right = targets[2]
    targets.insert(3, (left * 1.5, right))  # the left ankle beyond its reach: an error of its own
    together = solve_many(lucy.skeleton, targets)
    assert len(together) == len(targets) >= 10
    for (left, right), mine in zip(targets, together):
        try:
            alone = solve(lucy.skeleton, left, right)
        except SolveError as error:
            assert isinstance(mine, SolveError) and str(mine) == str(error)
            continue
        assert np.abs(mine.angles - alone.angles).max() <= 1e-12
        assert np.abs(mine.inertia - alone.inertia).max() <= 1e-12
        for name in ("error", "iterations", "damping", "limits_active", "converged"):
            assert np.allclose(getattr(mine, name), getattr(alone, name), rtol=0, atol=1e-12), name
    assert sum(isinstance(result, SolveError) for result in together) == 1


def test_walks_retried_together_equal_those_retried_one_by_one(database, lucy):
    """One iteration per frame: frames left short are retried (from the stance, then unweighted), as alone."""
    settings = IKSettings(max_iterations=1)
    targets = [_targets(database, lucy, walk, np.arange(25) / 24) for walk in _walks(database, lucy)][:6]
    retried = 0
    for (left, right), mine in zip(targets, solve_many(lucy.skeleton, targets, settings)):
        try:
            alone = solve(lucy.skeleton, left, right, settings)
        except SolveError as error:
            assert str(mine) == str(error)
            continue
        retried += int((alone.iterations > 1).sum())
        assert np.abs(mine.angles - alone.angles).max() <= 1e-12
        assert np.array_equal(mine.iterations, alone.iterations)
    assert retried > 0


def test_hypotheses_made_together_equal_those_made_one_by_one(database, lucy):
    from gaitexport.pipeline import RunSettings, generate_many

    hypotheses = [Hypotheses(step=step, spacing=spacing) for step, spacing in HYPOTHESES]
    for settings in (RunSettings(), RunSettings(loop=True), RunSettings(fps=1e4)):
        for h, made in zip(hypotheses, generate_many(database, lucy, hypotheses, settings)):
            try:
                alone = generate(database, lucy, h, settings)
            except GaitExportError as error:
                assert type(made) is type(error) and str(made) == str(error)
                continue
            for name in ("angles", "root", "ankle_angles", "toe_angles", "time"):
                assert np.abs(getattr(made, name) - getattr(alone, name)).max() <= 1e-12, name


def test_the_chosen_walks_records_made_on_use_equal_those_made_at_once(database, lucy):
    from gaitexport.method.choice import PARAMETERS, _chosen_record

    for walk in _walks(database, lucy):
        chosen = walk.chosen
        assert list(chosen) == ["x", "y", "z"] and len(chosen) == 3
        for axis, parameter in PARAMETERS.items():
            indices, weights = chosen.choices[axis]
            plain = _chosen_record(database.pool, indices, weights, getattr(walk.hypotheses, parameter),
                                   lucy.skeleton.leg_length, parameter, walk.blend)
            assert chosen.nearest(axis) == plain["walk"] == database.pool[indices[0]].id
            assert chosen[axis] == plain and chosen[axis] is chosen[axis]
        assert dict(chosen) == {axis: chosen[axis] for axis in "xyz"}


def test_the_duration_kept_by_the_pool_equals_the_one_made_again(database, lucy):
    from gaitexport.method.retarget import stance_height_of
    from gaitexport.method.timing import _similar_duration, default_duration

    leg, pool = lucy.skeleton.leg_length, database.pool
    for stance in (stance_height_of(lucy.skeleton), 0.9 * stance_height_of(lucy.skeleton)):
        plain = _similar_duration(pool, leg, stance, 0.35, 40)
        for _ in range(2):  # made, then kept
            timing = default_duration(pool, leg, stance, 0.35, 40)
            assert timing == plain
            timing.donors[0]["weight"] = -1.0  # a caller's copy: the kept one is untouched
    assert default_duration(pool, leg, stance, 0.35, 40) == plain


def test_the_reach_margin_from_the_instants_that_can_hold_it_equals_the_margin_of_all(database, lucy):
    from gaitexport.method.retarget import REACH_FRACTION, _hip_positions, _margin, _root, _squared_distances

    def _distances(points, centres):  # (n, m) every instant's distance to every hip, metres
        return _root(_squared_distances(centres, points)).T

    symmetric = replace(lucy.skeleton, femur_right=lucy.skeleton.femur_left, tibia_right=lucy.skeleton.tibia_left)
    assert lucy.skeleton.leg_left != lucy.skeleton.leg_right and symmetric.leg_left == symmetric.leg_right
    beyond = 0
    for skeleton in (lucy.skeleton, symmetric):
        hips = _hip_positions(skeleton)
        reaches = REACH_FRACTION * skeleton.leg_left, REACH_FRACTION * skeleton.leg_right
        for step, spacing in [(step, spacing) for step in (0.2, 0.35, 0.5, 0.65, 0.8) for spacing in (0.0, 0.1)]:
            walk = retarget(database, skeleton, Hypotheses(step=step, spacing=spacing), check_reach=False)
            phases = np.linspace(0.0, 1.0, 400, endpoint=False)
            left, right = walk.loop_left.evaluate(phases), walk.loop_right.evaluate(np.roll(phases, -200))
            plain = float(np.min(np.max(np.minimum(reaches[0] - _distances(left, hips),
                                                   reaches[1] - _distances(right, -hips)), axis=1)))
            assert _margin(*reaches, left, right, hips) == plain
            assert _margin(*reaches[::-1], right, left, -hips) == plain  # the other leg the longer
            beyond += plain < 0
    assert 0 < beyond < 20  # some within reach, some beyond
    left[7, 1] = np.nan
    assert np.isnan(_margin(*reaches, left, right, hips))


def test_the_arc_table_equals_the_one_of_numpys_norm(database, lucy):
    from gaitexport.method.retarget import _ARC_BASIS, _arc_table

    compared = 0
    for walk in _walks(database, lucy):
        for loop in (walk.loop_left, walk.loop_right):
            points = _ARC_BASIS @ loop.segment_controls()
            path = np.concatenate([points[:, :-1].reshape(-1, 3), points[-1, -1:]])
            length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
            phase, fraction = _arc_table(loop)
            assert np.array_equal(fraction, length / length[-1]) and len(phase) == len(fraction) == 4001
            compared += 1
    assert compared >= 20


def test_a_walk_a_few_pelvis_orientations_hold_within_reach_has_a_margin_of_at_least_0(database, lucy):
    """The reach check's first test (nine of the orientations the margin tries, the level pelvis among
    them) never passes a walk whose margin is negative; of 69 walks of Lucy (steps 20-64 cm), 54 are
    within reach and it passes 51 of them without their margin (the level pelvis alone passed 44)."""
    from gaitexport.method.retarget import _within_reach

    passed = 0
    for step in np.arange(0.20, 0.66, 0.02):
        for spacing in (0.0, 0.04, 0.10):
            walk = retarget(database, lucy.skeleton, Hypotheses(step=step, spacing=spacing), check_reach=False)
            if _within_reach(walk):
                passed += 1
                assert walk.reach_margin >= 0
    assert passed == 51


def test_tables_read_together_equal_numpys_one_by_one():
    """Searches and interpolation in many tables at once, against numpy's in each: ties, the ends,
    values beyond them and NaN; few values per row (read all at once) and many (row by row)."""
    from gaitexport.model.interpolation import PER_ROW, count_at_most, interp_each, interp_rows

    rng = np.random.default_rng(7)
    for trial in range(200):
        h, m = int(rng.integers(2, 6)), int(rng.integers(2, 40))
        xp = np.sort(rng.random((h, m)) if trial % 3 else np.round(rng.random((h, m)), 1), axis=1)
        fp = rng.normal(size=(h, m))
        n = PER_ROW * h + trial % 5 if trial % 2 else PER_ROW * h - 1 - trial % 5  # row by row, or all at once
        rows = rng.integers(0, h, n)
        x = rng.random(n) * 1.4 - 0.2
        x[:20] = xp[rows[:20], rng.integers(0, m, 20)]  # on a knot
        x[20] = np.nan
        plain = np.array([np.interp(value, xp[row], fp[row]) for value, row in zip(x, rows)])
        counted = np.array([np.searchsorted(xp[row], value, side="right") for value, row in zip(x, rows)])
        assert np.array_equal(interp_rows(x, rows, xp, fp), plain, equal_nan=True)
        assert np.array_equal(interp_each(x, rows, list(xp), list(fp)), plain, equal_nan=True)
        assert np.array_equal(count_at_most(x, rows, xp), counted)


def test_tables_read_each_where_it_is_equal_numpys_one_by_one():
    """Interpolation in tables of their own lengths (never stacked), against numpy's in each: rows
    with no values, ties, the ends, values beyond them and NaN."""
    from gaitexport.model.interpolation import interp_each

    rng = np.random.default_rng(11)
    for trial in range(100):
        h = int(rng.integers(1, 8))
        xp = [np.sort(rng.random(int(rng.integers(2, 50)))) for _ in range(h)]
        fp = [rng.normal(size=len(table)) for table in xp]
        rows = rng.integers(0, max(1, h - trial % 2), int(rng.integers(1, 300)))  # the last row unread, half the time
        x = rng.random(len(rows)) * 1.4 - 0.2
        x[::7] = [xp[row][rng.integers(0, len(xp[row]))] for row in rows[::7]]  # on a knot
        x[-1] = np.nan
        plain = np.array([np.interp(value, xp[row], fp[row]) for value, row in zip(x, rows)])
        assert np.array_equal(interp_each(x, rows, xp, fp), plain, equal_nan=True)


def _mixed_walks(database, lucy):
    """Walks of two skeletons (other feet and legs), both placements and two speed profiles, and their feet."""
    from gaitexport.model.speed import fit_profile
    from gaitexport.targets import load_target
    from gaitexport.targets.target import TargetOptions

    from paths import FIXTURES

    man = load_target(FIXTURES / "man1.json", TargetOptions())[0]
    chebyshev = fit_profile(database.pool.profile_samples(), "chebyshev")
    walks, feet = [], []
    for k, (step, spacing) in enumerate(HYPOTHESES):
        target = lucy if k % 2 else man
        options = {"placement": "cycle" if k % 5 == 0 else "segments", "speed_profile": chebyshev if k % 3 == 0 else None}
        try:
            walks.append(retarget(database, target.skeleton, Hypotheses(step=1.5 * step if target is man else step,
                                                                      spacing=spacing), **options))
        except GaitExportError:
            continue
        feet.append(feet_of(target))
    return walks, feet


def test_walks_planned_together_equal_those_planned_one_by_one(database, lucy, monkeypatch):
    """The contact plans of walks of two skeletons, both placements and two speed profiles, made together
    (their events, their plans, the plans at their frames, their strides), to the bit as one by one, and
    in groups; a walk without double support among them is its own error."""
    from gaitexport.errors import HypothesisError
    from gaitexport.method import contacts
    from gaitexport.method.contacts import placements, plan_many, stride_of, strides_of
    from gaitexport.method.feet import settled_with_pitch, settled_with_pitches
    from gaitexport.method.stance import events_of, events_of_many

    walks, feet = _mixed_walks(database, lucy)
    assert len(walks) >= 12 and len({walk.placement for walk in walks}) == len({id(walk.speed_profile) for walk in walks}) == 2
    alone = [settled_with_pitch(database, replace(walk), walk_feet) for walk, walk_feet in zip(walks, feet)]
    settled, pitches = settled_with_pitches(database, walks, feet)
    for (walk, pitch), mine, my_pitch in zip(alone, settled, pitches):
        assert (mine.strike_phase, mine.off_phase) == (walk.strike_phase, walk.off_phase)
        assert events_of(mine) == events_of(walk) and np.array_equal(my_pitch.samples, pitch.samples)
    fresh = [replace(walk) for walk in settled]  # their events found again, together
    assert events_of_many(fresh) == [events_of(walk) for walk in settled]
    run = settled[1].with_events(settled[1].strike_phase, (settled[1].strike_phase + 0.4) % 1.0)
    plans = plan_many([*settled, run], [*feet, feet[1]], [*pitches, pitches[1]])
    assert isinstance(plans[-1], HypothesisError) and "of the cycle" in str(plans[-1])
    plans = plans[:-1]
    times = [np.linspace(-0.3, 1.7, 37 + k) * plan.walk.duration for k, plan in enumerate(plans)]
    for plan, walk, walk_feet, pitch, time, at in zip(plans, settled, feet, pitches, times, placements(plans, times)):
        one = plan_many([walk], [walk_feet], [pitch])[0]
        assert plan.stride == one.stride == stride_of(walk, walk_feet, pitch) and plan.offset == one.offset
        for side in ("left", "right"):
            assert np.array_equal(plan.landings[side], one.landings[side]) and np.array_equal(plan.swing[side], one.swing[side])
            assert plan.lift[side] == one.lift[side]
        for name, part in zip(at._fields, at):
            assert np.array_equal(part, getattr(one.at(time), name), equal_nan=True), name
    assert np.array_equal(strides_of(settled, feet, pitches), [plan.stride for plan in plans])
    together = placements(plans, times)
    monkeypatch.setattr(contacts, "BATCH_INSTANTS", 150)  # a few walks per group of frames, a plan alone
    assert len(contacts._groups([len(time) for time in times])) > 3
    for grouped, at in zip(placements(plans, times), together):
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(grouped, at))
    for grouped, plan in zip(plan_many(settled, feet, pitches), plans):
        assert grouped.stride == plan.stride and grouped.lift == plan.lift
