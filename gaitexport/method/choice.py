"""Per-axis choice of the database's walks (paper §3.3): for each axis of the poulaine, the walks
nearest in that axis's own parameter (x: step, y: spacing, z: stance height, all over the leg
length), one (the paper's nearest walk) or a Gaussian kernel blend of the nearest, and the record of
what was chosen.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HypothesisError

if TYPE_CHECKING:
    from ..database.walks import WalkPool
    from .hypotheses import Hypotheses

__all__ = ["ChosenWalks", "DEFAULT_BLEND", "BANDWIDTHS", "PARAMETERS", "axis_choice", "joint_choice", "donors_of",
           "check_blend", "remembered_axis"]


DEFAULT_BLEND = 40
"""Walks blended per axis by default (the nearest in the axis's parameter, kernel-weighted). Measured by
``gaitexport validate --loso`` on the default database (79 walks, mean RMS): nearest walk 3.43 cm;
kernel blends of 10 and 40 walks 2.41 and 2.25 cm."""
BANDWIDTHS = {"x": 0.05, "y": 0.2, "z": 0.05}
"""Kernel bandwidths per axis (standard deviations, leg lengths) of the blend in each axis's own
parameter: step, spacing and stance height over the leg length. Chosen by leave-one-subject-out
on the default database (:func:`gaitexport.studies.validate.bandwidth_search`)."""
PARAMETERS = {"x": "step", "y": "spacing", "z": "stance_height"}
"""The parameter that each axis's walks are chosen by (paper §3.3)."""
_SMALLEST_WEIGHT = 1e-4
"""Donors weighing less than this fraction of the nearest walk are left out."""
_EXACT = 1e-6
"""A walk whose parameter is within this (relative, or metres below 1 m) of the hypothesis is
reproduced as it is: ten times the resolution lengths are stored at (1e-7 m), so that a leg
length and its femur and tibia, each rounded, still match their own walk."""


def _choose(values: np.ndarray, wanted: float, blend: int, bandwidth: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights of the walks for one axis, in its own parameter.

    Parameters
    ----------
    values : (n_walks,) float array
        The walks' parameter on this axis over their leg length (step, spacing or stance height).
    wanted : float
        The hypothesis's, over the target's leg length.
    blend : int
        1: the nearest walk (the paper). k > 1: the k nearest, weighted by a Gaussian kernel of
        ``bandwidth`` (leg lengths) in that parameter, relative to the nearest (so that a hypothesis
        beyond every walk takes the nearest ones rather than none); a walk whose parameter equals
        the hypothesis is reproduced as it is.
    bandwidth : float
        The kernel's standard deviation, leg lengths (:data:`BANDWIDTHS`).
    """
    distance = np.abs(values - wanted)
    order = _nearest(distance, blend)
    if blend == 1:
        return order, np.ones(1)
    nearest = distance[order]
    if nearest[0] <= _EXACT * max(abs(wanted), 1.0):
        return order[:1], np.ones(1)
    weights = np.exp(-0.5 * (nearest**2 - nearest[0] ** 2) / bandwidth**2)
    keep = weights >= _SMALLEST_WEIGHT * weights[0]
    return order[keep], weights[keep] / weights[keep].sum()


def joint_choice(walks: WalkPool, wanted: dict[str, float], leg: float, blend: int,
                 bandwidths: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights of the walks nearest in several parameters at once: the ``blend`` nearest in
    the sum of their squared distances in bandwidths, weighted by the product of Gaussian kernels,
    relative to the nearest, as :func:`_choose` weighs one parameter (a walk equal to the hypothesis in
    every parameter is taken alone; ``blend=1``: the nearest).

    Parameters
    ----------
    walks : WalkPool
    wanted : dict of str to float
        Per parameter of ``walks.ratio`` (``step``, ``spacing``, ``stance_height``), the hypothesis's
        value, metres.
    leg : float
        The target's femur + tibia, metres.
    blend : int
    bandwidths : dict of str to float
        Per parameter, the kernel's standard deviation, leg lengths.
    """
    scaled = sum(((walks.ratio[name] - value / leg) / bandwidths[name]) ** 2 for name, value in wanted.items())
    exact = np.all([np.abs(walks.ratio[name] - value / leg) <= _EXACT * max(abs(value / leg), 1.0)
                    for name, value in wanted.items()], axis=0)
    order = _nearest(scaled, blend)
    if blend == 1:
        return order, np.ones(1)
    if exact[order[0]]:
        return order[:1], np.ones(1)
    weights = np.exp(-0.5 * (scaled[order] - scaled[order[0]]))
    keep = weights >= _SMALLEST_WEIGHT * weights[0]
    return order[keep], weights[keep] / weights[keep].sum()


def _nearest(distance: np.ndarray, count: int) -> np.ndarray:
    """Positions of the ``count`` smallest distances, nearest first, ties in position order (as a
    stable sort of all of them), in linear time: only the candidates up to the count-th are sorted."""
    if count >= len(distance):
        return np.argsort(distance, kind="stable")
    candidates = np.flatnonzero(distance <= np.partition(distance, count - 1)[count - 1])
    return candidates[np.argsort(distance[candidates], kind="stable")][:count]


def donors_of(walks: WalkPool, indices: np.ndarray, weights: np.ndarray) -> dict[str, Any]:
    """The donors of an axis as the record states them: ``donors`` (walk, subject, stance class,
    weight; heaviest first) and ``effective_donors`` (1 / sum of squared weights)."""
    order = np.argsort(-weights, kind="stable")
    labels = walks.labels(indices)
    donors = [{"walk": labels[k][0], "subject": labels[k][1], "stance_class": labels[k][2], "weight": float(weights[k])}
              for k in order]
    return {"donors": donors, "effective_donors": float(1.0 / np.sum(weights**2))}


def check_blend(blend: int) -> None:
    """Raise HypothesisError for a number of walks to blend that is not a whole number of 1 or more."""
    if not (isinstance(blend, int) and blend >= 1):
        raise HypothesisError("-", "blend", f"{blend} is not a number of walks", "give 1 or more")


def axis_choice(walks: WalkPool, axis: str, wanted: float, leg: float, blend: int,
                 bandwidth: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights of an axis's walks for a hypothesis value (metres) on a leg (metres), with the
    axis's bandwidth (leg lengths; default :data:`BANDWIDTHS`)."""
    return _choose(walks.ratio[PARAMETERS[axis]], wanted / leg, blend,
                   BANDWIDTHS[axis] if bandwidth is None else bandwidth)


def _chosen_record(walks: WalkPool, indices: np.ndarray, weights: np.ndarray, wanted: float, leg: float,
                   parameter: str, blend: int) -> dict[str, Any]:
    """An axis's record: the nearest walk (the paper's choice), its distance, and every donor."""
    walk = walks[indices[0]]
    value = getattr(walk, parameter) * leg / walk.leg_length
    chosen = {"walk": walk.id, "subject": walk.subject, "side": walk.side, "stance_class": walk.record["stance_class"],
              "distance_m": float(abs(value - wanted)), "value_m": float(value)}
    if blend > 1:
        chosen["blend"] = [{"walk": label[0], "weight": float(w)} for label, w in zip(walks.labels(indices), weights)]
    return {**chosen, **donors_of(walks, indices, weights)}


class ChosenWalks(Mapping):
    """Per axis (x, y, z, :data:`PARAMETERS`), the record of the walks chosen for it
    (:func:`_chosen_record`: the nearest walk, its distance, the blend and the donors), each made on
    first use: a sweep's row needs only the nearest walks' ids (:meth:`nearest`), the assets' record
    every field.

    Parameters
    ----------
    walks : WalkPool
        The pool the walks were chosen from.
    choices : dict of str to ((k,) int array, (k,) float array)
        Per axis, the positions in ``walks`` of its walks, nearest first, and their weights.
    hypotheses : Hypotheses
        Resolved (the stance height given), metres.
    leg : float
        The target's femur + tibia, metres.
    blend : int
        Walks blended per axis.
    """

    def __init__(self, walks: WalkPool, choices: dict[str, tuple[np.ndarray, np.ndarray]], hypotheses: Hypotheses,
                 leg: float, blend: int) -> None:
        self.choices, self._walks, self._hypotheses, self._leg, self._blend = choices, walks, hypotheses, leg, blend
        self._records: dict[str, dict[str, Any]] = {}

    def __getitem__(self, axis: str) -> dict[str, Any]:
        if axis not in self._records:
            indices, weights = self.choices[axis]
            parameter = PARAMETERS[axis]
            self._records[axis] = _chosen_record(self._walks, indices, weights, getattr(self._hypotheses, parameter),
                                                 self._leg, parameter, self._blend)
        return self._records[axis]

    def __iter__(self) -> Iterator[str]:
        return iter(self.choices)

    def __len__(self) -> int:
        return len(self.choices)

    @property
    def pool(self) -> WalkPool:
        """The pool the walks were chosen from (the positions of :attr:`choices` are its rows)."""
        return self._walks

    def nearest(self, axis: str) -> str:
        """The id of an axis's nearest walk (``self[axis]["walk"]``), without making its record."""
        return self._walks.labels(self.choices[axis][0][:1])[0][0]


_KEPT_AXES = {"x": 1, "y": 64, "z": 1}
"""Hypotheses per axis whose donors a pool keeps: a sweep's grid goes step by step (one x, one z),
through its spacings (up to 64 of them) in each."""


def remembered_axis(walks: WalkPool, axis: str, hypotheses: Hypotheses, leg: float, blend: int,
                     bandwidths: dict[str, float], blended: Callable[[np.ndarray, np.ndarray], Any]) -> tuple[Any, Any]:
    """An axis's donors (:func:`axis_choice`: (k,) positions, (k,) weights) and ``blended(positions,
    weights)``, kept by the pool per axis (read-only, :data:`_KEPT_AXES`): a sweep's hypotheses of one
    step share the x axis's, those of one spacing the y axis's, those of one stance height the z axis's."""
    wanted = getattr(hypotheses, PARAMETERS[axis])

    def make() -> tuple[Any, Any]:
        choice = axis_choice(walks, axis, wanted, leg, blend, bandwidths[axis])
        made = blended(*choice)
        for array in (*choice, *(part for part in made if isinstance(part, np.ndarray))):
            array.setflags(write=False)
        return choice, made

    return walks.remembered(f"axis_{axis}", (wanted, leg, blend, bandwidths[axis]), make, _KEPT_AXES[axis])
