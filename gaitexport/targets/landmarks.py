"""Joint centres on bone surfaces: the femoral head, the knee's flexion axis, the malleoli.

Every landmark is found in the bone's own frame (:func:`principal_frame`: the principal axis of
the area-weighted triangle centroids, oriented proximally), with sizes in fractions of the bone's
length, so that a 26 cm and a 45 cm femur, a 132-vertex and a 10^5-vertex mesh are measured alike.

* Hip: the femoral head is the largest ball-shaped patch of the proximal 30 %: a sphere found by
  RANSAC (4-point fits; radius 3-9 % of the bone's length; inliers within 0.4 % of it; the
  inliers must surround their centre, so that a patch of a sphere across the neck and the
  greater trochanter is refused; the ball must not stand out of the bone's proximal end, and its
  centre must be medial of the proximal end's centroid), then refitted on all its inliers.
* Knee: the midpoint of two spheres fitted to the posterior surfaces of the condyles (the distal
  12 %, split medio-laterally, 2.5 % of the length or more behind the lowest point: the trochlea
  in front and the flatter distal surfaces are left out); their centres lie on the flexion axis,
  where the models' knee joint centre is.
* Ankle: the midpoint of the malleoli's distal tips: the medial one the lowest point of the medial
  half of the distal 8 % of the tibia, the lateral one the fibula's lowest point when the fibula is
  a bone of its own, else the lowest point of the lateral half when the tibia's mesh holds the
  fibula (it must reach below the medial tip). Without a fibula, the talus's surface centroid when
  the talus is given (on the Rajagopal model 5.9 mm from the ankle joint centre, 5.7 of them
  anterior and 0.3 along the tibia; a sphere fitted to the talus's superior articular surface is
  9.4 mm off, 5.8 mm below, a sagittal circle 12 mm off, 10 mm below: the 99-vertex trochlea is
  too coarse to fit);
  without either, estimated on the distal tibia's centre line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SkeletonError
from ..units import ROUNDOFF, TINY

__all__ = ["fit_sphere", "robust_sphere", "ball_sphere", "Frame", "principal_frame", "surface_centroid", "region",
           "femur_landmarks", "tibia_landmarks", "ANKLE_BELOW_MEDIAL_TIP", "KNEE_ABOVE_PLATEAU", "ANKLE_BONE_REACH"]

ANKLE_BELOW_MEDIAL_TIP = 0.015
"""Without the fibula: the ankle centre below the medial malleolus's tip, x the tibia's length
(Rajagopal 2016: 5.6 mm for a 37.6 cm tibia)."""
KNEE_ABOVE_PLATEAU = 0.038
"""Without the femur in place: the knee centre above the tibia's proximal end, x the tibia's length
(Rajagopal 2016: 14.3 mm for a 37.6 cm tibia)."""
POSTERIOR_CONDYLE = 0.025
"""The condyle surfaces fitted lie this far (x the femur's length) or more behind the lowest point:
the posterior condyles, whose centres of curvature are on the flexion axis (Rajagopal 2016: the
knee centre within 3 mm; with the distal surfaces too, 5.5 mm anterior)."""
HEAD_SHARE = 0.3
"""Fewest vertices of the proximal 30 % on the femoral head before a warning (Rajagopal: 42 and 50 %)."""
ANKLE_BONE_REACH = 0.2
"""A separate fibula's distal tip or talus's centroid farther than this (x the tibia's length) from
the centre of the tibia's distal 8 % is not in place beside or under it, and is not used
(Rajagopal 2016: 11.5 % and 5.5 %)."""
HEAD_REGION, CONDYLE_REGION, MALLEOLUS_REGION = 0.30, 0.12, 0.08
_RANSAC_TRIALS, _RANSAC_POINTS, _SEED = 2000, 2000, 0


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points (algebraic fit: |p|^2 = 2 c.p + r^2 - |c|^2).

    Parameters
    ----------
    points : (n, 3) float array, n >= 4

    Returns
    -------
    centre : (3,) float array
    radius : float
    """
    design = np.c_[2.0 * points, np.ones(len(points))]
    solution, *_ = np.linalg.lstsq(design, np.sum(points * points, axis=1), rcond=None)
    centre = solution[:3]
    return centre, float(math.sqrt(max(solution[3] + centre @ centre, 0.0)))


def robust_sphere(points: np.ndarray, keep: float = 0.7, rounds: int = 20) -> tuple[np.ndarray, float]:
    """A sphere fitted to the largest spherical patch of a point set.

    Least-trimmed-squares concentration steps: refit on the ``keep`` fraction of points nearest
    the last sphere until the kept set no longer changes; then a last fit on every point within
    three median residuals of it.
    """
    centre, radius = fit_sphere(points)
    count = max(10, int(keep * len(points)))
    kept = None
    for _ in range(rounds):
        residual = np.abs(np.linalg.norm(points - centre, axis=1) - radius)
        chosen = np.argsort(residual, kind="stable")[:count]
        if kept is not None and np.array_equal(np.sort(chosen), kept):
            break
        kept = np.sort(chosen)
        centre, radius = fit_sphere(points[kept])
    residual = np.abs(np.linalg.norm(points - centre, axis=1) - radius)
    inliers = residual <= 3.0 * np.median(residual[kept]) + ROUNDOFF
    return fit_sphere(points[inliers]) if inliers.sum() >= 10 else (centre, radius)


def _surrounds(points: np.ndarray, centre: np.ndarray) -> bool:
    """Whether points surround a centre, as a femoral head does (about two thirds of a sphere):
    their mean direction from it is short (< 0.25: a cap of less than about 120 deg is refused) and
    they spread in all three dimensions (each eigenvalue of the directions' second moment > 0.2,
    1/3 for a whole sphere). On the Rajagopal femora: 0.11-0.14 and 0.26-0.28."""
    directions = points - centre
    directions /= np.linalg.norm(directions, axis=1, keepdims=True) + TINY
    spread = np.linalg.eigvalsh(directions.T @ directions / len(directions))
    return bool(np.linalg.norm(directions.mean(axis=0)) < 0.25 and spread[0] > 0.2)


_WELL_POSED = 1e-6
"""Smallest singular value, x the largest, of a 4-point sphere fit's design matrix that
:func:`_spheres_through` solves directly; below it (four points nearly on a plane) it fits by
:func:`fit_sphere`'s least squares, as the trials always did."""
_COUNT_CHUNK = 256
"""Candidate spheres whose inliers are counted at once (bounded memory: 256 x 2000 x 3 floats)."""


_LOW32 = 0xFFFFFFFF


def _quadruples(rng: np.random.Generator, population: int, trials: int) -> np.ndarray:
    """(trials, 4) int indices: what ``trials`` calls of ``rng.choice(population, 4, replace=False)``
    give (``rng`` a PCG64 generator, ``population`` >= 4), drawn at once (0.5 ms instead of 20).

    Each call is numpy's Floyd sampling of 4 of ``population`` (a repeated draw replaced by the
    upper bound), then a shuffle of the 4: 7 integers, each by Lemire's method from one 32-bit half
    of PCG64's 64-bit words, low half first. When a draw would be rejected by Lemire's method (one
    in 10^6 or fewer), the calls are made one by one instead. The tests hold the two equal."""
    bits = np.random.PCG64()
    bits.state = state = rng.bit_generator.state
    words = bits.random_raw((7 * trials + 1) // 2 + 1)
    halves = np.empty(2 * len(words), np.uint64)
    halves[0::2], halves[1::2] = words & _LOW32, words >> 32
    if state["has_uint32"]:  # the high half of the generator's last word, not yet used
        halves = np.r_[np.uint64(state["uinteger"]), halves]
    highs = np.array([population - 4, population - 3, population - 2, population - 1, 3, 2, 1], np.uint64)
    scaled = halves[:7 * trials].reshape(trials, 7) * (highs + 1)
    if ((scaled & _LOW32) < (_LOW32 - highs) % (highs + 1)).any():
        return np.array([rng.choice(population, 4, replace=False) for _ in range(trials)])
    values = (scaled >> 32).astype(np.int64)
    chosen = values[:, :4].copy()
    for k in range(1, 4):  # Floyd: a value drawn before is replaced by this draw's upper bound
        chosen[:, k] = np.where((chosen[:, :k] == values[:, k:k + 1]).any(axis=1), population - 4 + k, values[:, k])
    rows = np.arange(trials)
    for position, column in ((3, 4), (2, 5), (1, 6)):  # the shuffle: swap each position with a draw at or before it
        other = values[:, column]
        chosen[rows, other], chosen[rows, position] = chosen[rows, position], chosen[rows, other].copy()
    return chosen


def _spheres_through(quadruples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spheres through point quadruples: (t, 4, 3) metres -> (t, 3) centres and (t,) radii,
    metres; :func:`fit_sphere`'s algebraic fit, solved for all at once."""
    design = np.concatenate([2.0 * quadruples, np.ones((*quadruples.shape[:2], 1))], axis=2)
    values = np.sum(quadruples * quadruples, axis=2)
    singular = np.linalg.svd(design, compute_uv=False)
    direct = singular[:, -1] > _WELL_POSED * singular[:, 0]
    solution = np.empty((len(quadruples), 4))
    solution[direct] = np.linalg.solve(design[direct], values[direct][..., None])[..., 0]
    centres = solution[:, :3]
    with np.errstate(over="ignore", invalid="ignore"):  # a nearly flat quadruple's sphere: huge, never plausible
        radii = np.sqrt(np.maximum(solution[:, 3] + np.sum(centres * centres, axis=1), 0.0))
    for k in np.flatnonzero(~direct):
        centres[k], radii[k] = fit_sphere(quadruples[k])
    radii[~(np.isfinite(radii) & np.isfinite(centres).all(axis=1))] = np.inf
    return centres, radii


def _inlier_counts(points: np.ndarray, centres: np.ndarray, radii: np.ndarray, tolerance: float) -> np.ndarray:
    """(t,) how many of the (n, 3) points lie within ``tolerance`` of each of t spheres (metres)."""
    with np.errstate(over="ignore", invalid="ignore"):  # huge spheres (of flat quadruples) count no inlier
        counts = [np.count_nonzero(np.abs(np.linalg.norm(points - centres[k:k + _COUNT_CHUNK, None], axis=2)
                                          - radii[k:k + _COUNT_CHUNK, None]) < tolerance, axis=1)
                  for k in range(0, len(centres), _COUNT_CHUNK)]
    return np.concatenate(counts) if counts else np.zeros(0, int)


def _plausible(centres: np.ndarray, radii: np.ndarray, length: float, top: float, axis: np.ndarray,
               medial: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """(t,) which of t spheres ((t, 3) centres, (t,) radii, metres) may be a femoral head: a radius of
    3-9 % of the bone's ``length``, not beyond ``top`` along ``axis``, medial enough (see
    :func:`ball_sphere`)."""
    plausible = (0.03 * length < radii) & (radii < 0.09 * length) & ~(centres @ axis + radii > top)
    if medial is not None:
        plausible &= ~((centres - medial[0]) @ medial[1] < 0.02 * length)
    return plausible


def ball_sphere(points: np.ndarray, length: float, axis: np.ndarray,
                medial: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, float, int] | None:
    """The largest ball-shaped patch of a point set (RANSAC, seeded: the same points, the same ball).

    Parameters
    ----------
    points : (n, 3) float array, metres
    length : float
        The bone's length, metres: the radius is searched in 3-9 % of it, inliers within 0.4 %.
    axis : (3,) unit float array
        The bone's proximal direction: the ball must not reach beyond the points' proximal end by
        more than 1 % of the length (a head is the end of the bone; a ball standing out of a cut
        femur is no head).
    medial : ((3,) float array, (3,) unit float array), optional
        A point of the bone's axis and the direction across it toward the body's midline: the
        ball's centre must lie 2 % of the length or more on that side of the axis (the head, not
        the greater trochanter).

    Returns
    -------
    (centre (3,), radius, number of inliers), or None when no ball is found.
    """
    rng = np.random.default_rng(_SEED)
    sample = points if len(points) <= _RANSAC_POINTS else points[rng.choice(len(points), _RANSAC_POINTS, replace=False)]
    if len(sample) < 8:
        return None
    quadruples = _quadruples(rng, len(sample), _RANSAC_TRIALS)
    centres, radii = _spheres_through(sample[quadruples])
    plausible = _plausible(centres, radii, length, float((points @ axis).max()) + 0.01 * length, axis, medial)
    centres, radii = centres[plausible], radii[plausible]
    tolerance, best, best_count = 0.004 * length, None, 0
    for centre, radius, count in zip(centres, radii.tolist(), _inlier_counts(sample, centres, radii, tolerance).tolist()):
        if count > best_count and count >= 8:
            inliers = np.abs(np.linalg.norm(sample - centre, axis=1) - radius) < tolerance
            if _surrounds(sample[inliers], centre):
                best, best_count = (centre, radius), count
    if best is None:
        return None
    inliers = np.abs(np.linalg.norm(points - best[0], axis=1) - best[1]) < tolerance
    centre, radius = fit_sphere(points[inliers])
    return centre, radius, int(inliers.sum())


@dataclass
class Frame:
    """A bone's principal axis, oriented proximally, and its vertices' coordinates along it.

    Attributes
    ----------
    centroid : (3,) float array, metres
    axis : (3,) unit float array
    along : (n,) float array, metres
    """

    centroid: np.ndarray
    axis: np.ndarray
    along: np.ndarray

    @property
    def length(self) -> float:
        """Extent of the bone along its axis, metres."""
        return float(self.along.max() - self.along.min())


def _triangles(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m,) areas, m^2, and (m, 3) centroids, metres, of a mesh's triangles."""
    triangles = vertices[faces]
    areas = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    return areas, triangles.mean(axis=1)


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """(3,) area-weighted centroid of a mesh's surface, metres (None for a mesh of no area): the
    mesh's density does not count."""
    areas, centres = _triangles(vertices, faces)
    return (areas[:, None] * centres).sum(axis=0) / areas.sum() if areas.sum() > 0 else None


def principal_frame(vertices: np.ndarray, faces: np.ndarray, proximal_hint: np.ndarray, source: str,
                    name: str) -> Frame:
    """The bone's frame from its surface (area-weighted, so that the mesh's density does not count)."""
    areas, centres = _triangles(vertices, faces)
    if not areas.sum() > 0:
        raise SkeletonError(source, name, "a zero-length bone: its mesh has no area", "export the bone's surface")
    centroid = (areas[:, None] * centres).sum(axis=0) / areas.sum()
    covariance = ((centres - centroid).T * areas) @ (centres - centroid) / areas.sum()
    axis = np.linalg.eigh(covariance)[1][:, -1]
    if axis @ (proximal_hint - centroid) < 0:
        axis = -axis
    frame = Frame(centroid, axis, (vertices - centroid) @ axis)
    if frame.length < 1e-6:
        raise SkeletonError(source, name, "a zero-length bone", "check the mesh and its units")
    return frame


def region(vertices: np.ndarray, frame: Frame, fraction: float, proximal: bool) -> np.ndarray:
    """(k, 3) vertices of the proximal or distal ``fraction`` of the bone's length."""
    if proximal:
        return vertices[frame.along >= frame.along.max() - fraction * frame.length]
    return vertices[frame.along <= frame.along.min() + fraction * frame.length]


def _across(points: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(3,) unit direction of the largest spread of points across an axis."""
    spread = points - points.mean(axis=0)
    spread -= np.outer(spread @ axis, axis)
    return np.linalg.eigh(spread.T @ spread)[1][:, -1]


def _lowest(points: np.ndarray, axis: np.ndarray, tolerance: float) -> np.ndarray:
    """(3,) mean of the points within ``tolerance`` of the lowest along an axis (the distal tip)."""
    along = points @ axis
    return points[along <= along.min() + tolerance].mean(axis=0)


def femur_landmarks(vertices: np.ndarray, frame: Frame, forward: np.ndarray, lateral: np.ndarray,
                    label: str) -> tuple[dict, list[str]]:
    """Hip and knee centres of a femur.

    Parameters
    ----------
    vertices : (n, 3) float array, metres
    frame : Frame
    forward : (3,) float array
        The scene's walking direction (which side of the condyles is posterior).
    lateral : (3,) float array
        The scene's lateral direction for this leg (the head is on the other side).
    label : str
        The bone, as warnings name it.

    Returns
    -------
    landmarks : dict of str to (3,) float arrays
        ``hip``, ``knee``, ``condyle_a``, ``condyle_b``.
    warnings : list of str
        What could not be measured and what was assumed instead.
    """
    notes = []
    length = frame.length
    proximal = region(vertices, frame, HEAD_REGION, proximal=True)
    medial = -(lateral - (lateral @ frame.axis) * frame.axis)
    ball = ball_sphere(proximal, length, frame.axis, (frame.centroid, medial / (np.linalg.norm(medial) + TINY)))
    if ball is None:
        head, _ = fit_sphere(proximal)
        notes.append(f"{label}: no femoral head found (no ball-shaped patch in the proximal 30 %); the hip centre "
                     "is assumed at the centre of the sphere fitted to the whole proximal end")
    else:
        head, _, count = ball
        share = count / len(proximal)
        if count < 12 or share < HEAD_SHARE:
            notes.append(f"{label}: the ball taken for the femoral head holds only {count} vertices "
                         f"({share:.0%} of the proximal 30 %); it may be a damaged head or the greater trochanter: "
                         "its centre is assumed to be the hip centre")
    distal = region(vertices, frame, CONDYLE_REGION, proximal=False)
    medial_lateral = _across(distal, frame.axis)
    posterior = np.cross(frame.axis, medial_lateral)
    posterior *= -1.0 if posterior @ forward > 0 else 1.0
    depth = (distal - _lowest(distal, frame.axis, 0.005 * length)) @ posterior
    half = (distal - distal.mean(axis=0)) @ medial_lateral > 0
    condyles = [distal[(depth >= POSTERIOR_CONDYLE * length) & side] for side in (half, ~half)]
    if min(len(c) for c in condyles) < 6:  # a coarse mesh: the distal surfaces too
        condyles = [distal[(depth >= 0.0) & side] for side in (half, ~half)]
    if min(len(c) for c in condyles) < 4:
        centre = distal.mean(axis=0)
        knee = centre + (frame.along.min() + 0.05 * length - (centre - frame.centroid) @ frame.axis) * frame.axis
        notes.append(f"{label}: the condyles are too coarse to fit (fewer than 4 vertices each); the knee centre is "
                     "assumed on the distal end's centre line, 5 % of the femur above its lowest point")
        return {"hip": head, "knee": knee, "condyle_a": knee - 0.04 * medial_lateral * length,
                "condyle_b": knee + 0.04 * medial_lateral * length}, notes
    centres = [fit_sphere(c)[0] for c in condyles]
    return {"hip": head, "knee": 0.5 * (centres[0] + centres[1]), "condyle_a": centres[0], "condyle_b": centres[1]}, notes


def tibia_landmarks(vertices: np.ndarray, frame: Frame, lateral: np.ndarray, knee: np.ndarray | None, label: str,
                    fibula: np.ndarray | None = None,
                    talus: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[dict, list[str], str]:
    """Knee and ankle centres of a tibia (with its fibula when the mesh holds it).

    Parameters
    ----------
    vertices : (n, 3) float array, metres
    frame : Frame
    lateral : (3,) float array
        The scene's lateral direction for this leg.
    knee : (3,) float array or None
        The femur's knee centre when the bones are assembled (the tibia's upper end is that point).
    label : str
    fibula : (k, 3) float array, metres, optional
        The vertices of the fibula, a bone of its own, in place beside the tibia.
    talus : ((j, 3) float array, (i, 3) int array), optional
        The talus's vertices (metres) and faces, in place under the tibia.

    Returns
    -------
    landmarks : dict of str to (3,) float arrays
        ``knee``, ``ankle``, ``malleolus_medial``, ``malleolus_lateral``.
    warnings : list of str
    ankle_from : str
        What the ankle centre was measured on.
    """
    notes = []
    length = frame.length
    if knee is None:
        top = region(vertices, frame, 0.04, proximal=True).mean(axis=0)
        knee = top + (frame.along.max() + KNEE_ABOVE_PLATEAU * length - (top - frame.centroid) @ frame.axis) * frame.axis
        notes.append(f"{label}: not in place under its femur; the knee centre is assumed "
                     f"{KNEE_ABOVE_PLATEAU * 100:.1f} % of the tibia above its proximal end's centre")
    distal = region(vertices, frame, MALLEOLUS_REGION, proximal=False)
    medial_lateral = _across(distal, frame.axis)
    medial_lateral *= 1.0 if medial_lateral @ lateral > 0 else -1.0
    outer = (distal - distal.mean(axis=0)) @ medial_lateral > 0
    tolerance = 0.002 * length
    medial = _lowest(distal[~outer], frame.axis, tolerance)
    reach = ANKLE_BONE_REACH * length
    if fibula is not None:
        fibular = _lowest(fibula, frame.axis, tolerance)
        if np.linalg.norm(fibular - distal.mean(axis=0)) <= reach:
            return _malleoli(knee, medial, fibular), notes, "the malleoli (medial on the tibia, lateral on the fibula)"
        notes.append(f"{label}: the fibula's distal tip lies {np.linalg.norm(fibular - distal.mean(axis=0)) * 100:.1f} cm "
                     f"from the tibia's distal end, more than {ANKLE_BONE_REACH:.0%} of the tibia: not in place beside "
                     "it, not used")
    if outer.sum() and (distal[outer] @ frame.axis).min() <= medial @ frame.axis:
        fibular = _lowest(distal[outer], frame.axis, tolerance)
        return _malleoli(knee, medial, fibular), notes, "the malleoli (the fibula in the tibia's mesh)"
    centroid = None if talus is None else surface_centroid(*talus)
    if centroid is not None and np.linalg.norm(centroid - distal.mean(axis=0)) <= reach:
        return {"knee": knee, "ankle": centroid, "malleolus_medial": medial, "malleolus_lateral": centroid}, notes, \
            "the talus's surface centroid"
    if talus is not None:
        notes.append(f"{label}: the talus is not in place under the tibia (its centroid farther than "
                     f"{ANKLE_BONE_REACH:.0%} of the tibia from the tibia's distal end, or a mesh of no area), not used")
    centre = distal.mean(axis=0)
    height = (medial - frame.centroid) @ frame.axis - ANKLE_BELOW_MEDIAL_TIP * length
    ankle = centre + (height - (centre - frame.centroid) @ frame.axis) * frame.axis
    notes.append(f"{label}: no lateral malleolus (no fibula in the mesh, or a fibula that does not reach below the "
                 f"medial malleolus) and no talus; the ankle centre is estimated on the distal tibia's centre line, "
                 f"{ANKLE_BELOW_MEDIAL_TIP * 100:.1f} % of the tibia below the medial malleolus's tip")
    return {"knee": knee, "ankle": ankle, "malleolus_medial": medial, "malleolus_lateral": ankle}, notes, \
        "an estimate on the distal tibia (no fibula, no talus)"


def _malleoli(knee: np.ndarray, medial: np.ndarray, lateral: np.ndarray) -> dict:
    """The tibia's landmarks with the ankle centre between the malleoli's tips ((3,) arrays, metres)."""
    return {"knee": knee, "ankle": 0.5 * (medial + lateral), "malleolus_medial": medial, "malleolus_lateral": lateral}
