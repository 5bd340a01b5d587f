"""The poulaine's generic model: four characteristic points and four cubic Hermite segments.

Pronost et al. 2005, §3.2. A cycle starts at point 1 and the points are, on the curve:

1. the ankle's highest position (greatest z);
2. the leg's maximum extension (greatest x);
3. the ankle under the pelvis centre in support (x closest to 0 between points 2 and 4);
4. the leg's maximum inflection (smallest x).

The curve is parameterised by the phase of the cycle, ``phase = t / duration`` in [0, 1]. Each
point ``j`` has a position ``P_j``, a phase ``phi_j`` and a tangent ``d_j = dC/dphase`` (metres
per cycle). Segment ``i`` joins ``P_i`` to ``P_{i+1}`` (``P_5 = P_1`` at phase 1) as a cubic
Hermite (Coons) curve in ``u = (phase - phi_i) / (phi_{i+1} - phi_i)`` with end tangents
``(phi_{i+1} - phi_i) d``: the loop is C1 in phase at every point, and the tangents are the
least-squares best fit to the measured curve (a linear problem, solved exactly with
``scipy.linalg.lstsq``; the paper iterated to a threshold).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..units import ROUNDOFF, TINY
from .interpolation import count_at_most

__all__ = ["HermiteLoop", "evaluate_loops", "hermite_basis", "MIRROR_Y", "fit_loop", "fit_rms", "characteristic_points", "speed_profile", "PHASE_SAMPLES"]

PHASE_SAMPLES = 101
"""Samples of a cycle on the uniform phase grid ``linspace(0, 1, PHASE_SAMPLES)``."""
MIRROR_Y = np.array([1.0, -1.0, 1.0])
"""(3,) the other side's loop from one side's: y -> -y (x forward, y left, z up)."""


def hermite_basis(u: np.ndarray) -> np.ndarray:
    """Cubic Hermite basis (h00, h10, h01, h11) at parameters u: (n,) -> (n, 4)."""
    u2 = u * u
    u3 = u2 * u
    basis = np.empty((len(u), 4))  # np.stack's array at a third of its cost
    # h01 = -2 u^3 + 3 u^2 and h00 = 2 u^3 - 3 u^2 + 1 = 1 - h01 in floating point as well (negation is exact)
    h01 = np.subtract(3 * u2, 2 * u3, out=basis[:, 2])
    np.subtract(1.0, h01, out=basis[:, 0])
    np.add(u3 - 2 * u2, u, out=basis[:, 1])
    np.subtract(u3, u2, out=basis[:, 3])
    return basis


def _basis_derivative(u: np.ndarray) -> np.ndarray:
    u2 = u * u
    return np.stack([6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u], axis=1)


@dataclass(frozen=True)
class HermiteLoop:
    """A closed poulaine model.

    Parameters
    ----------
    points : (4, 3) float array, metres
        Characteristic points 1-4 (x forward, y left, z up, pelvis-centred).
    tangents : (4, 3) float array, metres per cycle
        dC/dphase at each point.
    phases : (4,) float array
        Phases of the points in [0, 1); ``phases[0] == 0``.
    """

    points: np.ndarray
    tangents: np.ndarray
    phases: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", np.asarray(self.points, dtype=float).reshape(4, 3))
        object.__setattr__(self, "tangents", np.asarray(self.tangents, dtype=float).reshape(4, 3))
        phases = np.asarray(self.phases, dtype=float).reshape(4)
        if not (phases[0] == 0.0 and phases[1] > 0.0 and phases[2] > phases[1] and 1.0 > phases[3] > phases[2]):
            raise ValueError(f"phases must start at 0 and increase below 1, got {phases}")
        object.__setattr__(self, "phases", phases)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(5,) phases of the segment ends: the four points and 1 (read-only)."""
        bounds = np.append(self.phases, 1.0)
        bounds.setflags(write=False)
        return bounds

    def _locate(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        phase = np.mod(np.asarray(phase, dtype=float), 1.0 + ROUNDOFF)
        segment = np.searchsorted(self._inner, phase, side="right")  # 0 to 3 (3 for NaN and 1 + ROUNDOFF)
        width = self._widths[segment]
        return segment, (phase - self.bounds[segment]) / width, width

    @cached_property
    def _inner(self) -> np.ndarray:
        """(3,) phases of points 2-4: the segments' ends within the cycle."""
        return self.bounds[1:4]

    @cached_property
    def _widths(self) -> np.ndarray:
        return np.diff(self.bounds)

    @cached_property
    def _segment_controls(self) -> np.ndarray:
        width = self._widths[:, None]
        controls = np.empty((4, 4, 3))  # np.stack's array at half its cost
        controls[:, 0], controls[:, 1] = self.points, width * self.tangents
        controls[:3, 2], controls[3, 2] = self.points[1:], self.points[0]  # the following point's
        controls[:3, 3], controls[3, 3] = width[:3] * self.tangents[1:], width[3] * self.tangents[0]
        controls.setflags(write=False)
        return controls

    def evaluate(self, phase: np.ndarray) -> np.ndarray:
        """Positions at the given phases: (n,) -> (n, 3) float array, metres."""
        segment, u, _ = self._locate(np.atleast_1d(phase))
        return np.einsum("nk,nkd->nd", hermite_basis(u), self._segment_controls[segment])

    def derivative(self, phase: np.ndarray) -> np.ndarray:
        """dC/dphase at the given phases: (n,) -> (n, 3) float array, metres per cycle."""
        segment, u, width = self._locate(np.atleast_1d(phase))
        return np.einsum("nk,nkd->nd", _basis_derivative(u), self._segment_controls[segment]) / width[:, None]

    def segment_controls(self) -> np.ndarray:
        """(4, 4, 3) float array: per segment P_a, m_a, P_b, m_b, the Coons form in u in [0, 1]
        (read-only, computed once per loop)."""
        return self._segment_controls

    def extent(self, axis: int) -> tuple[float, float]:
        """Exact minimum and maximum of one coordinate over the loop (extrema of each cubic), metres.

        Each segment's four numbers in plain floats (the same operations, in the same order, as on arrays:
        the same bits, at a fifth of the cost of numpy's on four segments)."""
        values = []
        for p0, m0, p1, m1 in self.segment_controls()[:, :, axis].tolist():
            # x(u) = a u^3 + b u^2 + c u + p0 in Hermite form; extrema where x'(u) = 0.
            a, b, c = 2 * p0 + m0 - 2 * p1 + m1, -3 * p0 - 2 * m0 + 3 * p1 - m1, m0
            values.extend(((a * u + b) * u + c) * u + p0 for u in (0.0, 1.0, *_roots_within(3 * a, 2 * b, c)))
        finite = [value for value in values if not math.isnan(value)]
        return (min(finite), max(finite)) if finite else (math.nan, math.nan)


def evaluate_loops(loops: Sequence[HermiteLoop], rows: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(n, 3) positions, metres, of ``loops[rows]`` ((n,) ints) at (n,) phases: each loop's
    :meth:`HermiteLoop.evaluate`, for many loops at once (the same values)."""
    if len(loops) == 1:
        return loops[0].evaluate(phase)
    bounds = np.stack([loop.bounds for loop in loops])
    controls = np.stack([loop.segment_controls() for loop in loops])
    phase = np.mod(phase, 1.0 + ROUNDOFF)
    segment = count_at_most(phase, rows, bounds[:, 1:4])  # 0 to 3 (3 for NaN and 1 + ROUNDOFF)
    u = (phase - bounds[rows, segment]) / (bounds[:, 1:] - bounds[:, :-1])[rows, segment]
    return np.einsum("nk,nkd->nd", hermite_basis(u), controls[rows, segment])


def _roots_within(a: float, b: float, c: float) -> tuple[float, ...]:
    """Real roots in (0, 1) of ``a u^2 + b u + c`` (a double root, where the cubic inflects without an
    extremum, counts as none). The stable form: ``q = -(b + sign(b) sqrt(b^2 - 4ac)) / 2``, roots ``q / a``
    and ``c / q``; linear when ``|a|`` is under :data:`~gaitexport.units.TINY`."""
    if abs(a) > TINY:
        discriminant = b * b - 4 * a * c
        if not discriminant > 0:
            return ()
        q = -0.5 * (b + math.copysign(math.sqrt(discriminant), b))
        roots: tuple[float, ...] = (q / a, c / q) if q != 0 else (q / a,)
    elif abs(b) > TINY:
        roots = (-c / b,)
    else:
        return ()
    return tuple(root for root in roots if 0 < root < 1)


def characteristic_points(poulaine: np.ndarray) -> np.ndarray | None:
    """Sample indices of the four characteristic points of a cycle that starts at point 1.

    Read in the loop's order: point 2 is the greatest x of the cycle, point 4 the smallest x after
    point 2 (in crouch gait the highest ankle position, point 1, is also near the most backward
    one, so a minimum over the whole cycle could fall on point 1 itself), point 3 the x closest
    to 0 strictly between them (never point 2 or 4 itself: the model's phases increase).

    Parameters
    ----------
    poulaine : (n_samples, 3) float array, metres

    Returns
    -------
    (4,) int array, or None when the points cannot be ordered 1 < 2 < 3 < 4 < end, or when the ankle
    does not pass under the pelvis between points 2 and 4 (x > 0 at point 2, x < 0 at point 4).
    """
    x = poulaine[:, 0]
    if len(x) < 8:
        return None
    p2 = 1 + int(np.argmax(x[1:-2]))
    p4 = p2 + int(np.argmin(x[p2:-1]))
    if not (0 < p2 < p4 - 1 < len(x) - 2 and x[p2] > 0.0 > x[p4]):
        return None
    p3 = p2 + 1 + int(np.argmin(np.abs(x[p2 + 1 : p4])))
    return np.array([0, p2, p3, p4])


def fit_loop(poulaine: np.ndarray, time: np.ndarray, points: np.ndarray) -> HermiteLoop:
    """Fit the Hermite loop to a measured cycle.

    Parameters
    ----------
    poulaine : (n_samples, 3) float array, metres
        The cycle from point 1 to the next point 1 (both ends included).
    time : (n_samples,) float array, seconds from point 1
    points : (4,) int array
        Sample indices of the characteristic points (``points[0] == 0``).

    Returns
    -------
    HermiteLoop
        Points at the measured positions (point 1: the mean of the cycle's two ends, which splits
        the cycle's small non-closure), tangents by least squares over every sample.
    """
    phase = time / time[-1]
    positions = poulaine[points].copy()
    positions[0] = 0.5 * (poulaine[0] + poulaine[-1])
    phases = phase[points]
    bounds = np.r_[phases, 1.0]
    segment = np.clip(np.searchsorted(bounds, phase, side="right") - 1, 0, 3)
    width = np.diff(bounds)[segment]
    basis = hermite_basis((phase - bounds[segment]) / width)
    following = (segment + 1) % 4
    design = np.zeros((len(phase), 4))
    np.add.at(design, (np.arange(len(phase)), segment), basis[:, 1] * width)
    np.add.at(design, (np.arange(len(phase)), following), basis[:, 3] * width)
    fixed = basis[:, :1] * positions[segment] + basis[:, 2:3] * positions[following]
    from scipy.linalg import lstsq  # deferred: only building a database fits

    tangents, *_ = lstsq(design, poulaine - fixed)
    return HermiteLoop(positions, tangents, phases)


def fit_rms(loop: HermiteLoop, poulaine: np.ndarray, time: np.ndarray) -> np.ndarray:
    """RMS distance per axis between a model and the measured cycle (paper eq. 2).

    Returns
    -------
    (3,) float array, metres: x, y, z.
    """
    model = loop.evaluate(time / time[-1])
    return np.sqrt(np.mean((model - poulaine) ** 2, axis=0))


def speed_profile(poulaine: np.ndarray, time: np.ndarray, samples: int = PHASE_SAMPLES) -> np.ndarray:
    """The ankle's speed along the poulaine, normalised by cycle time and distance (paper §3.2).

    Parameters
    ----------
    poulaine : (n_samples, 3) float array, metres
    time : (n_samples,) float array, seconds

    Returns
    -------
    (samples,) float array, dimensionless
        ``|v| * duration / path length`` on the uniform phase grid: its mean over the cycle is 1,
        and its integral over phase is the fraction of the path covered.
    """
    velocity = np.gradient(poulaine, time, axis=0)
    path = np.linalg.norm(np.diff(poulaine, axis=0), axis=1).sum()
    normalised = np.linalg.norm(velocity, axis=1) * time[-1] / path
    return np.interp(np.linspace(0.0, 1.0, samples), time / time[-1], normalised)


def swing_lift(heights: np.ndarray, phase: np.ndarray, foot_off: float, foot_strike: float) -> float:
    """How high the ankle lifts in swing: its largest minus its smallest height between foot off and
    foot strike (the swing wraps through phase 0, point 1, for cycles that start there), metres.

    Parameters
    ----------
    heights : (n,) float array, metres
    phase : (n,) float array in [0, 1]
        The samples' phases.
    foot_off, foot_strike : float
        Phases of points 4 and 2 (or the events).
    """
    swing = (phase >= foot_off) | (phase <= foot_strike) if foot_strike < foot_off else (
        (phase >= foot_off) & (phase <= foot_strike))
    return float(np.ptp(heights[swing]))


def loop_swing_lift(loop: HermiteLoop, samples: int = 2001) -> float:
    """:func:`swing_lift` of a model, its swing from point 4 through point 1 to point 2, metres."""
    phase = np.linspace(0.0, 1.0, samples)
    return swing_lift(loop.evaluate(phase)[:, 2], phase, loop.phases[3], loop.phases[1])
