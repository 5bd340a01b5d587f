"""Target skeletons from their inputs, behind one table keyed by file suffix: bone scenes and
mesh files are measured (:mod:`gaitexport.targets.bones`), rigged characters read from their bind pose
(:mod:`gaitexport.targets.character`), OpenSim models read for their joints (:mod:`gaitexport.targets.osim`),
descriptors validated (:mod:`gaitexport.targets.descriptor`).

A reader is ``read(path, options) -> (Target, warnings)``; adding an input kind is one module and
one row of :data:`TARGET_READERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS, quantised
from .target import Target

__all__ = ["TargetOptions", "TARGET_READERS", "load_target"]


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


def _alone(path: Path, options: TargetOptions, what: str) -> None:
    """Raise InputError when mesh files are given beside an input that is a whole skeleton."""
    if options.meshes:
        raise InputError("-", "meshes", f"{', '.join(options.meshes)} cannot be combined with {what}",
                         "give one or the other")


def _descriptor(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    from .descriptor import load_descriptor

    _alone(path, options, "a descriptor")
    return load_descriptor(path), []


def _osim(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    from .osim import target_from_osim

    _alone(path, options, "an OpenSim model")
    return target_from_osim(path, options.name)


def _measured(path: Path | None, options: TargetOptions) -> tuple[Target, list[str]]:
    from .bones import measure_files

    if options.joints is not None:
        raise InputError("-", "joints", "a joint map applies to a rigged character only",
                         "give a .glb/.gltf with a skin or a UsdSkel .usda/.usdc")
    return measure_files(path, options.meshes, options.units, options.up, options.forward, options.name)


def _scene(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    """A glTF file: a rigged character when it holds a skin with legs, else a bone scene."""
    from .character import rig_or_none

    found = None if options.meshes else rig_or_none(path, options.joints, options.name)
    return found if found is not None else _measured(path, options)


def _rig(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    from .character import rig_target

    _alone(path, options, "a rigged character")
    return rig_target(path, options.joints, options.name)


TARGET_READERS: dict[str, tuple[Callable[[Path, TargetOptions], tuple[Target, list[str]]], str]] = {
    ".json": (_descriptor, "a skeleton descriptor (schemas/skeleton.schema.json)"),
    ".osim": (_osim, "an OpenSim model: its joint centres, and its bone meshes when found"),
    ".glb": (_scene, "a rigged character (a skin) or a bone scene (glTF)"),
    ".gltf": (_scene, "a rigged character (a skin) or a bone scene (glTF)"),
    ".usda": (_rig, "a rigged character (a UsdSkel Skeleton)"),
    ".usdc": (_rig, "a rigged character (a UsdSkel Skeleton)"),
    ".usdz": (_rig, "a rigged character (a UsdSkel Skeleton)"),
    ".usd": (_rig, "a rigged character (a UsdSkel Skeleton)"),
    ".obj": (_measured, "one bone's mesh, named after its bone"),
    ".stl": (_measured, "one bone's mesh, named after its bone"),
    ".ply": (_measured, "one bone's mesh, named after its bone"),
    ".off": (_measured, "one bone's mesh, named after its bone"),
    ".vtp": (_measured, "one bone's mesh, named after its bone"),
}
"""Input suffix (lower case) -> (reader, what the input is)."""


def load_target(path: str | Path | None, options: TargetOptions | None = None) -> tuple[Target, list[str]]:
    """The target skeleton of an input, by its suffix, or of mesh files alone (``path`` None).

    Returns
    -------
    target : Target
    warnings : list of str
        What was assumed or could not be measured.

    Raises
    ------
    InputError
        An unknown suffix, nothing given, or what the readers raise.
    """
    options = options or TargetOptions()
    if path is None:
        if not options.meshes:
            raise InputError("-", "INPUT", "no skeleton given", "give a descriptor, a mesh scene or --mesh ROLE=PATH")
        target, warnings = _measured(None, options)
        return _at_resolution(target), warnings
    path = Path(path)
    entry = TARGET_READERS.get(path.suffix.lower())
    if entry is None:
        raise InputError(path, "-", f"unknown input format {path.suffix!r}",
                         f"give one of {', '.join(TARGET_READERS)}")
    target, warnings = entry[0](path, options)
    return (target, warnings) if entry[0] is _descriptor else (_at_resolution(target), warnings)


def _at_resolution(target: Target) -> Target:
    """A measured target with its skeleton's lengths, rest stance and landmarks at the stated resolutions
    (:data:`~gaitexport.units.LENGTH_DECIMALS`, :data:`~gaitexport.units.ANGLE_DECIMALS`): a measured
    joint centre comes from fits whose last bits follow the processor's kernels (a descriptor's
    values are the user's, and are kept as given)."""
    skeleton = target.skeleton
    lengths = {name: float(quantised(getattr(skeleton, name), LENGTH_DECIMALS))
               for name in ("femur_left", "femur_right", "tibia_left", "tibia_right", "hip_spacing")}
    angles = {name: float(quantised(getattr(skeleton, name), ANGLE_DECIMALS)) for name in ("rest_hip", "rest_knee")}
    landmarks = {name: quantised(np.asarray(point, float), LENGTH_DECIMALS) for name, point in target.landmarks.items()}
    return replace(target, skeleton=replace(skeleton, **lengths, **angles), landmarks=landmarks)
