"""The 11-DOF kinematic chain of the lower body (Pronost et al. 2005, §2.2, Fig. 3).

::

                 z (up)
                 |   x (walking direction)
                 |  /
        y <------O            O: pelvis centre, root; 3 rotations (tilt, list, rotation)
      (left)    / \\
      hip_l  o-----o  hip_r   hips at +/- hip_spacing / 2 on y; 3 rotations each
             |     |          (flexion, adduction, rotation)
             |     |  femur
      knee_l o     o  knee_r  knees: 1 rotation each (flexion)
             |     |  tibia
     ankle_l *     *  ankle_r ankles: the effectors (no foot)

Angle conventions (the paper's; docs/conventions.md), all radians:

* hip flexion: angle between the vertical and the femur in the sagittal plane, positive when the
  knee comes forward (flexion);
* knee angle: angle between the prolongation of the femur and the tibia, negative in flexion;
* adduction positive when the knee moves toward the midline, rotation positive inward, for both
  sides (axes of the left side mirrored);
* pelvis tilt, list and rotation exactly as OpenSim's Gait2392 (body-fixed tilt, then list, then
  rotation), so that OpenSim ``.mot`` coordinates drive this chain unchanged.

Gait2392's axes (X forward, Y up, Z right) map to the internal frame (x forward, y left, z up) as
X -> x, Y -> z, Z -> -y. At zero angles both legs hang straight down.

The degrees of freedom, in this order (the order of OpenSim's coordinate columns)::

    pelvis_tilt pelvis_list pelvis_rotation
    hip_flexion_r hip_adduction_r hip_rotation_r knee_angle_r
    hip_flexion_l hip_adduction_l hip_rotation_l knee_angle_l
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ..errors import SkeletonError
from .rotations import axis_rotation, coordinate_axis_entries, coordinate_rotations

__all__ = [
    "DOF_NAMES",
    "N_DOF",
    "DEFAULT_LIMITS_DEG",
    "DEFAULT_REST_DEG",
    "LENGTH_RANGE",
    "Skeleton",
    "ChainPositions",
    "forward_kinematics",
    "chain_rotations",
    "dof_rotations",
    "sagittal_angles",
]

DEFAULT_REST_DEG = (9.2, -18.5)
"""The rest stance (hip, knee), degrees, of a target that states none: that of the default database's
normal walks at point 3 (the ankle under the pelvis centre in support, the paper's definition of the
reference stance), measured as the target is, on a rigid leg: their hip-ankle distance there is 0.987
of the leg's reach in stance. The paper's typical normal stance, 10 / -22 deg (§3.1), is measured on
markers, whose segments lengthen and shorten by about 1 % over a cycle: given to a rigid leg, it
walks crouched (an adult's knee 24-32 deg through stance at a 60 cm step)."""
DOF_NAMES: tuple[str, ...] = (
    "pelvis_tilt",
    "pelvis_list",
    "pelvis_rotation",
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "hip_flexion_l",
    "hip_adduction_l",
    "hip_rotation_l",
    "knee_angle_l",
)
"""Names of the 11 degrees of freedom, in the column order of every angle array."""

N_DOF = len(DOF_NAMES)

_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])

DOF_AXES: dict[str, np.ndarray] = {
    "pelvis_tilt": -_Y,
    "pelvis_list": _X,
    "pelvis_rotation": _Z,
    "hip_flexion_r": -_Y,
    "hip_adduction_r": _X,
    "hip_rotation_r": _Z,
    "knee_angle_r": -_Y,
    "hip_flexion_l": -_Y,
    "hip_adduction_l": -_X,
    "hip_rotation_l": -_Z,
    "knee_angle_l": -_Y,
}
"""Rotation axis of each DOF in its parent's frame (internal axes), unit vectors."""

DEFAULT_LIMITS_DEG: dict[str, tuple[float, float]] = {
    # Pelvis: wide bounds around its excursion in gait (under +/-10 deg, Perry 1992).
    "pelvis_tilt": (-30.0, 30.0),
    "pelvis_list": (-20.0, 20.0),
    "pelvis_rotation": (-30.0, 30.0),
    # Hip: OpenSim Gait2392 coordinate ranges (Delp et al. 1990).
    "hip_flexion_r": (-30.0, 120.0),
    "hip_adduction_r": (-50.0, 30.0),
    "hip_rotation_r": (-40.0, 40.0),
    # Knee: 0-140 deg of flexion, no hyperextension (AAOS, Greene & Heckman 1994).
    "knee_angle_r": (-140.0, 0.0),
    "hip_flexion_l": (-30.0, 120.0),
    "hip_adduction_l": (-50.0, 30.0),
    "hip_rotation_l": (-40.0, 40.0),
    "knee_angle_l": (-140.0, 0.0),
}
"""Default joint limits, degrees (lower, upper) per DOF; overridable per skeleton."""


LENGTH_RANGE = (1e-4, 1e3)
"""The femur, tibia, foot and hip spacing a skeleton may have, metres: a tenth of a millimetre to a
kilometre (Lucy's femur is 26 cm; bones of millimetres read as metres make a 500 m femur, which is
measured and warned of); beyond, a unit or a file gone wrong, whose squares and frames overflow."""


def _default_limits() -> np.ndarray:
    return np.deg2rad(np.array([DEFAULT_LIMITS_DEG[name] for name in DOF_NAMES]))


@dataclass(frozen=True)
class Skeleton:
    """A target skeleton of the 11-DOF chain.

    Parameters
    ----------
    femur_left, femur_right, tibia_left, tibia_right : float
        Segment lengths, metres: hip centre to knee centre, knee centre to ankle centre.
    hip_spacing : float
        Distance between the two hip joint centres, metres.
    rest_hip, rest_knee : float
        Reference stance (ankle under the pelvis centre in support), radians, paper
        conventions: hip flexion positive, knee flexion negative.
    limits : (11, 2) float ndarray, radians
        Lower and upper bound of each DOF in :data:`DOF_NAMES` order.
    name : str
        What the skeleton is ("Lucy (A.L. 288-1)", a subject id, ...).
    """

    femur_left: float
    femur_right: float
    tibia_left: float
    tibia_right: float
    hip_spacing: float
    rest_hip: float = math.radians(DEFAULT_REST_DEG[0])
    rest_knee: float = math.radians(DEFAULT_REST_DEG[1])
    limits: np.ndarray = field(default_factory=_default_limits)
    name: str = "skeleton"

    def __post_init__(self) -> None:
        lengths = {
            "femur_left": self.femur_left,
            "femur_right": self.femur_right,
            "tibia_left": self.tibia_left,
            "tibia_right": self.tibia_right,
            "hip_spacing": self.hip_spacing,
        }
        low, high = LENGTH_RANGE
        for key, value in lengths.items():
            if not (math.isfinite(value) and value > 0.0):
                raise SkeletonError(
                    self.name, key, f"{value!r} m is not a positive length", "give a length > 0"
                )
            if not low <= value <= high:
                raise SkeletonError(self.name, key, f"{value:g} m is outside the {low:g}-{high:g} m of a segment",
                                    "check the unit of the lengths")
        limits = np.asarray(self.limits, dtype=float)
        if limits.shape != (N_DOF, 2) or not np.all(limits[:, 0] < limits[:, 1]):
            raise SkeletonError(
                self.name,
                "limits",
                f"expected ({N_DOF}, 2) increasing bounds, got shape {limits.shape}",
                "give a lower and an upper bound per DOF",
            )
        object.__setattr__(self, "limits", limits)
        if not (math.isfinite(self.rest_hip) and math.isfinite(self.rest_knee)):
            raise SkeletonError(self.name, "rest_stance", "the reference stance's angles are not finite",
                                "give finite hip and knee angles")

    def check_rest(self) -> None:
        """Raise SkeletonError for a reference stance that leaves the joint limits.

        Applied to the stances users give; a captured walk's own stance may pass a limit by a
        fraction of a degree (a knee hyperextended by 0.06 deg) and is kept as measured.
        """
        for name, angle, dofs in (("hip", self.rest_hip, ("hip_flexion_l", "hip_flexion_r")),
                                  ("knee", self.rest_knee, ("knee_angle_l", "knee_angle_r"))):
            low = max(self.limits[DOF_NAMES.index(dof), 0] for dof in dofs)
            high = min(self.limits[DOF_NAMES.index(dof), 1] for dof in dofs)
            if not (math.isfinite(angle) and low <= angle <= high):
                raise SkeletonError(
                    "-", "rest_stance", f"the {name} angle {math.degrees(angle):g} deg is outside the chain's "
                    f"limits for it ({math.degrees(low):g} to {math.degrees(high):g} deg; hip flexion positive, knee "
                    "flexion negative)", f"give a {name} angle within them")

    @classmethod
    def symmetric(cls, femur: float, tibia: float, hip_spacing: float, **kwargs) -> Skeleton:
        """A skeleton with equal sides (lengths in metres)."""
        return cls(femur, femur, tibia, tibia, hip_spacing, **kwargs)

    @property
    def leg_left(self) -> float:
        """Left leg length, femur + tibia, metres."""
        return self.femur_left + self.tibia_left

    @property
    def leg_right(self) -> float:
        """Right leg length, femur + tibia, metres."""
        return self.femur_right + self.tibia_right

    @property
    def leg_length(self) -> float:
        """Mean leg length of both sides, metres (the scale of the morphological scaling)."""
        return 0.5 * (self.leg_left + self.leg_right)

    def rest_angles(self) -> np.ndarray:
        """The reference stance as an (11,) float array of DOF angles, radians."""
        angles = np.zeros(N_DOF)
        for side in ("r", "l"):
            angles[DOF_NAMES.index(f"hip_flexion_{side}")] = self.rest_hip
            angles[DOF_NAMES.index(f"knee_angle_{side}")] = self.rest_knee
        return angles

    def with_rest(self, hip: float, knee: float) -> Skeleton:
        """A copy with another reference stance (radians), checked against the joint limits.

        Raises
        ------
        SkeletonError
            Angles that are not finite or leave the limits.
        """
        skeleton = replace(self, rest_hip=hip, rest_knee=knee)
        skeleton.check_rest()
        return skeleton


class ChainPositions(NamedTuple):
    """Joint centres of the chain relative to the pelvis centre, internal axes.

    Every field is an (n_frames, 3) float array, metres, in the non-rotating pelvis-centred frame.
    """

    hip_right: np.ndarray
    knee_right: np.ndarray
    ankle_right: np.ndarray
    hip_left: np.ndarray
    knee_left: np.ndarray
    ankle_left: np.ndarray


def dof_rotations(angles: np.ndarray, names: list[str]) -> np.ndarray:
    """(n, 3, 3) the product, in the order given, of the rotations of the named DOFs (:data:`DOF_NAMES`)
    about their axes (:data:`DOF_AXES`) at (n, 11) angles in radians."""
    result = np.tile(np.eye(3), (len(angles), 1, 1))
    for name in names:
        result = result @ axis_rotation(DOF_AXES[name], angles[:, DOF_NAMES.index(name)])
    return result


_DOF_ENTRIES = coordinate_axis_entries(np.array([DOF_AXES[name] for name in DOF_NAMES]))
""":func:`~gaitexport.model.rotations.coordinate_axis_entries` of the DOFs' axes (:data:`DOF_AXES`), in :data:`DOF_NAMES` order."""
_DOF = {name: k for k, name in enumerate(DOF_NAMES)}


def chain_rotations(angles: np.ndarray) -> dict[str, np.ndarray]:
    """The segments' rotations in the non-rotating pelvis-centred frame for a sequence of poses.

    Parameters
    ----------
    angles : (n_frames, 11) float array, radians
        DOF angles in :data:`DOF_NAMES` order.

    Returns
    -------
    dict of str to (n_frames, 3, 3) float array
        ``"pelvis"`` (tilt, list, rotation), ``"thigh_right"``, ``"thigh_left"`` (the pelvis's then the
        hip's flexion, adduction and rotation) and ``"shank_right"``, ``"shank_left"`` (the thigh's then
        the knee's), each the product of the DOFs' :func:`axis_rotation` in that order, from the left.
    """
    rotation = coordinate_rotations(_DOF_ENTRIES, np.asarray(angles, dtype=float).T)
    result = {"pelvis": rotation[_DOF["pelvis_tilt"]] @ rotation[_DOF["pelvis_list"]]
              @ rotation[_DOF["pelvis_rotation"]]}
    for side, s in (("right", "r"), ("left", "l")):
        thigh = (result["pelvis"] @ rotation[_DOF[f"hip_flexion_{s}"]] @ rotation[_DOF[f"hip_adduction_{s}"]]
                 @ rotation[_DOF[f"hip_rotation_{s}"]])
        result[f"thigh_{side}"], result[f"shank_{side}"] = thigh, thigh @ rotation[_DOF[f"knee_angle_{s}"]]
    return result


def forward_kinematics(skeleton: Skeleton, angles: np.ndarray,
                       rotations: dict[str, np.ndarray] | None = None) -> ChainPositions:
    """Joint centres of the chain for a sequence of poses.

    Parameters
    ----------
    skeleton : Skeleton
    angles : (n_frames, 11) or (11,) float array, radians
        DOF angles in :data:`DOF_NAMES` order.
    rotations : dict of str to (n_frames, 3, 3) float array, optional
        :func:`chain_rotations` of these angles, when already computed.

    Returns
    -------
    ChainPositions
        Hips, knees and ankles, each (n_frames, 3), metres, relative to the pelvis centre in the
        non-rotating internal frame (x forward, y left, z up).
    """
    angles = np.atleast_2d(np.asarray(angles, dtype=float))
    if angles.shape[1] != N_DOF:
        raise ValueError(f"expected angles of shape (n_frames, {N_DOF}), got {angles.shape}")
    rotations = chain_rotations(angles) if rotations is None else rotations
    out = {}
    for side, sign, femur, tibia in (
        ("right", -1.0, skeleton.femur_right, skeleton.tibia_right),
        ("left", 1.0, skeleton.femur_left, skeleton.tibia_left),
    ):
        hip = rotations["pelvis"] @ np.array([0.0, sign * 0.5 * skeleton.hip_spacing, 0.0])
        knee = hip + rotations[f"thigh_{side}"] @ np.array([0.0, 0.0, -femur])
        ankle = knee + rotations[f"shank_{side}"] @ np.array([0.0, 0.0, -tibia])
        out[f"hip_{side}"], out[f"knee_{side}"], out[f"ankle_{side}"] = hip, knee, ankle
    return ChainPositions(**out)


def sagittal_angles(
    hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles of the paper's Fig. 5 from joint centres, in the sagittal (x, z) plane.

    Parameters
    ----------
    hip, knee, ankle : (..., 3) float arrays, metres
        Joint centres in a frame with x forward and z up.

    Returns
    -------
    hip_angle, knee_angle : (...) float arrays, radians
        Hip: femur against the vertical, positive when the knee is forward of the hip.
        Knee: tibia against the prolongation of the femur, negative in flexion.
    """
    femur = knee - hip
    tibia = ankle - knee
    femur_angle = np.arctan2(femur[..., 0], -femur[..., 2])
    tibia_angle = np.arctan2(tibia[..., 0], -tibia[..., 2])
    return femur_angle, tibia_angle - femur_angle
