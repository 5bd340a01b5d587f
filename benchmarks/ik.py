"""Benchmark: the IK solver on one 100-frame gait cycle (both legs) against scipy least_squares.

What a user would write instead: ``scipy.optimize.least_squares`` per frame on the ankles'
residuals through the same forward kinematics, warm-started from the previous frame, bounded by
the joint limits, with its default tolerances. Both solve the same targets (the synthetic
walker's cycle, made here). gaitexport's solver runs at its 0.1 mm tolerance, and again at the
tightest of 0.1 mm and the error least_squares reached, so that the ratio compares equal or
smaller errors. Prints the median times of several runs, the largest errors, and the ratio on
the last line as ``ratio: N``.

Run: ``python benchmarks/ik.py``
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # the source tree, and the walker of the tests
from gaitexport.method.ik import IKSettings, solve  # noqa: E402
from gaitexport.model.chain import forward_kinematics  # noqa: E402

import walker  # noqa: E402

FRAMES = 100
TOLERANCE = 1e-4


def targets():
    phase = np.linspace(0.0, 1.0, FRAMES, endpoint=False)
    chain = forward_kinematics(walker.SKELETON, walker.walker_angles(phase))
    return chain.ankle_left, chain.ankle_right


def with_least_squares(left, right):
    skeleton = walker.SKELETON
    q = skeleton.rest_angles()
    errors = []
    for target in np.concatenate([left, right], axis=1):
        def residual(angles, target=target):
            chain = forward_kinematics(skeleton, angles)
            return np.concatenate([chain.ankle_left[0], chain.ankle_right[0]]) - target

        fit = least_squares(residual, q, bounds=(skeleton.limits[:, 0], skeleton.limits[:, 1]))
        q = fit.x
        offset = fit.fun.reshape(2, 3)
        errors.append(float(np.max(np.linalg.norm(offset, axis=1))))
    return max(errors)


def median_time(job, runs):
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        job()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    left, right = targets()
    theirs_error = with_least_squares(left, right)
    theirs_time = median_time(lambda: with_least_squares(left, right), 1)  # tens of seconds: once
    rows = []
    for tolerance in sorted({TOLERANCE, min(TOLERANCE, max(theirs_error, 1e-9))}, reverse=True):
        settings = IKSettings(tolerance=tolerance)
        result = solve(walker.SKELETON, left, right, settings)
        elapsed = median_time(lambda settings=settings: solve(walker.SKELETON, left, right, settings), 15)
        rows.append((tolerance, result.max_error, elapsed))
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"one {FRAMES}-frame cycle, both legs")
    for tolerance, error, elapsed in rows:
        target = "   (target <= 20 ms)" if tolerance == TOLERANCE else ""
        print(f"gaitexport.method.ik.solve (tolerance {tolerance * 1000:.2g} mm): {elapsed * 1000:8.1f} ms   "
              f"max error {error * 1000:.2g} mm{target}")
    print(f"least_squares per frame (defaults):   {theirs_time * 1000:8.1f} ms   max error {theirs_error * 1000:.2g} mm")
    comparable = next(elapsed for tolerance, error, elapsed in reversed(rows) if error <= max(theirs_error, TOLERANCE))
    print(f"ratio: {theirs_time / comparable:.1f}")


if __name__ == "__main__":
    main()
