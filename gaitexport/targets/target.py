"""The target skeleton of a walk (:class:`Target`), whatever input it was read or measured from, what
its readers may be given besides the file (:class:`TargetOptions`), and the defaults every input shares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SkeletonError
from ..model.chain import DEFAULT_REST_DEG, LENGTH_RANGE, Skeleton
from ..model.foot import Foot
from ..units import CM

__all__ = ["Target", "TargetOptions", "check_alone", "source_names", "SOURCES_SEPARATOR", "HIP_SPACING_RATIO",
           "DEFAULT_REST_DEG", "STANCE_DEFAULT_NOTE"]


HIP_SPACING_RATIO = 0.20
"""Default hip joint spacing / mean leg length (Gait2392: 0.167 m / 0.826 m)."""
STANCE_DEFAULT_NOTE = f"rest_stance = the database's normal walks at point 3 on a rigid leg, {DEFAULT_REST_DEG[0]:g} / {DEFAULT_REST_DEG[1]:g} deg"
"""How a target's default rest stance is reported (its ``defaults``)."""


@dataclass(frozen=True)
class Target:
    """A target skeleton and where it came from.

    Attributes
    ----------
    skeleton : Skeleton
        SI values.
    source : str
        The file it was read or measured from.
    source_sha256 : str or None
    defaults : list of str
        The fields that took their default value (reported to the user).
    landmarks : dict of str to (3,) float arrays, metres
        Measured landmark positions, when measured from meshes.
    notes : str
    bone_meshes : dict of str to (str, (n, 3) float array, (m, 3) int array)
        Measured bones by asset name (``FemurL``, ``TibiaR``, ``Pelvis``): the joint they are bound
        to and their vertices in that joint's frame at the rest pose (metres), and their faces.
    rig : gaitexport.targets.rig.Rig or None
        The user's rigged character the target was read from (its file, joints, the legs' mapping
        and bind transforms): the assets then animate that character's own joints.
    feet : dict of str to Foot, or None
        The feet by side ("left", "right"), when given (their lengths) or measured (a character's);
        None for the default proportions of the legs (:func:`gaitexport.model.foot.default_foot`).
    character : dict
        For a rigged character, what was measured on it besides its legs (its roles, its feet, its
        soles' height above the ground in the bind pose, centimetres): reported; empty otherwise.
    given : list of str
        The fields an option set in place of what the input gave or defaulted to, and where they came
        from (``rest_stance = 30 / -60 deg (--stance)``): reported, and recorded beside ``defaults``.
    model : Path or None
        The OpenSim model (.osim) the target was read from, written back with the walk
        (:mod:`gaitexport.export.osim`); None for every other input, and for a target remade from an
        asset's record (which keeps its file's name, never its path: :func:`source_names`).
    """

    skeleton: Skeleton
    source: str
    source_sha256: str | None = None
    defaults: list[str] = field(default_factory=list)
    landmarks: dict[str, np.ndarray] = field(default_factory=dict)
    notes: str = ""
    bone_meshes: dict[str, tuple[str, np.ndarray, np.ndarray]] = field(default_factory=dict)
    rig: Any = None
    feet: dict[str, Foot] | None = None
    character: dict[str, Any] = field(default_factory=dict)
    given: list[str] = field(default_factory=list)
    model: Path | None = None

    def __post_init__(self) -> None:
        low, high = LENGTH_RANGE
        for side, foot in sorted((self.feet or {}).items()):
            if not low <= foot.length <= high:
                raise SkeletonError(self.skeleton.name, f"foot_{side}", f"{foot.length:g} m is outside the {low:g}-{high:g} m "
                                    "of a segment", "check the unit of the lengths")

    def summary(self) -> dict[str, Any]:
        """The measured values in the command line's units (the ``measure --json`` form)."""
        s = self.skeleton
        return {
            "name": s.name,
            "femur_cm": {"left": s.femur_left / CM, "right": s.femur_right / CM},
            "tibia_cm": {"left": s.tibia_left / CM, "right": s.tibia_right / CM},
            "hip_spacing_cm": s.hip_spacing / CM,
            "rest_stance_deg": {"hip": math.degrees(s.rest_hip), "knee": math.degrees(s.rest_knee)},
            "source": self.source,
            "source_sha256": self.source_sha256,
            "defaults": list(self.defaults),
            "given": list(self.given),
            "notes": self.notes,
            "landmarks": {name: (np.asarray(p) / CM).tolist() for name, p in self.landmarks.items()},
            **({"character": self.character} if self.character else {}),
        }


@dataclass(frozen=True)
class TargetOptions:
    """What the readers of target inputs may need besides the file.

    Attributes
    ----------
    meshes : dict of str to Path
        Role (``femur_l``, ``tibia_r``, ``pelvis``...) -> mesh file, given beside or instead of a file.
    units : {"m", "cm", "mm"}
        Unit of mesh files.
    up, forward : str or None
        The scene's axes (``x``, ``-y``...; None: the format's convention).
    name : str
        The skeleton's name (empty: the input's stem).
    joints : Path or None
        A rigged character's joint map (JSON: role -> joint name), when its names are not known.
    """

    meshes: dict[str, Path] = field(default_factory=dict)
    units: str = "m"
    up: str | None = None
    forward: str | None = None
    name: str = ""
    joints: Path | None = None


SOURCES_SEPARATOR = ", "
"""Between the files of a target read from several (bone meshes), in :attr:`Target.source`."""


def source_names(source: str) -> str:
    """The file names of a target's source (:attr:`Target.source`: a path, or several joined by
    :data:`SOURCES_SEPARATOR`), without their folders: what an asset, a record or a written
    descriptor keeps of where the target came from (a folder, a user's home, stays on the machine)."""
    return SOURCES_SEPARATOR.join(Path(part).name for part in str(source).split(SOURCES_SEPARATOR))


def check_alone(options: TargetOptions, what: str) -> None:
    """Raise InputError when mesh files are given beside an input that is a whole skeleton."""
    if options.meshes:
        raise InputError("-", "meshes", f"{', '.join(options.meshes)} cannot be combined with {what}",
                         "give one or the other")
