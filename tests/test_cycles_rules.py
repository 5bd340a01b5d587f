"""The cycle rules on synthetic paths: the heading change comes from the pelvis's path over the ground."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.capture.cycles import _angle_between, _heading_change

RATE = 100.0
UP = np.array([0.0, 0.0, 1.0])


def _walk(turn_deg: float, hip_twist_deg: float, n_cycles: float = 2.0) -> tuple[dict[str, np.ndarray], int, int]:
    """A pelvis walking at 1.2 m/s along +x, its path turning by ``turn_deg`` per 1.1 s cycle, swaying 3 cm
    side to side once per cycle, its line of the hips twisting by ``hip_twist_deg`` (axial rotation, a
    drift of the pelvis's own orientation) over each cycle. Returns the joints and one cycle's ends."""
    period = 1.1
    t = np.arange(int(n_cycles * period * RATE) + 1) / RATE
    heading = np.radians(turn_deg) * t / period
    speed = 1.2
    step = np.stack([np.cos(heading), np.sin(heading), 0 * t], axis=1) * speed / RATE
    path = np.cumsum(step, axis=0)
    lateral = np.stack([-np.sin(heading), np.cos(heading), 0 * t], axis=1)
    pelvis = path + 0.03 * np.sin(2 * np.pi * t / period)[:, None] * lateral + np.array([0, 0, 0.9])
    twist = heading + np.radians(hip_twist_deg) * t / period + np.radians(8) * np.sin(2 * np.pi * t / period)
    half = 0.1 * np.stack([-np.sin(twist), np.cos(twist), 0 * t], axis=1)
    joints = {"pelvis": pelvis, "hip_left": pelvis + half, "hip_right": pelvis - half}
    a = int(0.3 * period * RATE)
    return joints, a, a + int(period * RATE)


def test_axial_rotation_of_the_pelvis_is_not_a_turn() -> None:
    """A straight walk whose pelvis twists by 11.3 deg over the cycle: the line of the hips turns by
    11.3 deg (the old measure), the pelvis's path by nothing."""
    joints, a, b = _walk(0.0, 11.3)
    assert np.degrees(_heading_change(joints, a, b, UP, RATE, treadmill=True)) == pytest.approx(11.3, abs=0.1)
    assert np.degrees(_heading_change(joints, a, b, UP, RATE, treadmill=False)) < 0.2


@pytest.mark.parametrize("turn", [3.9, 15.0])
def test_a_curved_path_turns_by_its_curve(turn: float) -> None:
    joints, a, b = _walk(turn, -6.0)
    assert np.degrees(_heading_change(joints, a, b, UP, RATE, treadmill=False)) == pytest.approx(turn, abs=0.2)


def test_near_parallel_directions_give_a_clean_small_angle() -> None:
    """atan2 of cross and dot: 1e-9 rad is 1e-9 rad (arccos of the dot would give about 1.5e-8 or 0)."""
    first = np.array([1.0, 0.0, 0.0])
    last = np.array([np.cos(1e-9), np.sin(1e-9), 0.0])
    assert _angle_between(first, last, UP) == pytest.approx(1e-9, rel=1e-6)
    assert _angle_between(first, first, UP) == 0.0
