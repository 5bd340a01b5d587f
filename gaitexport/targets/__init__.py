"""Target skeletons from their inputs, behind one table keyed by file suffix: bone scenes and
mesh files are measured (:mod:`gaitexport.targets.bones`), rigged characters read from their bind pose
(:mod:`gaitexport.targets.character`), OpenSim models read for their joints (:mod:`gaitexport.targets.osim`),
descriptors validated (:mod:`gaitexport.targets.descriptor`).

A reader is a function ``read_target(path, options) -> (Target, warnings)`` of a module of this
package; adding an input kind is one module and one row of :data:`TARGET_READERS`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS, quantised
from .target import Target, TargetOptions

__all__ = ["TargetInput", "TARGET_READERS", "load_target"]


@dataclass(frozen=True)
class TargetInput:
    """A row of :data:`TARGET_READERS`: what the input is, and the function of a module of this package
    that reads it, ``function(path, options) -> (Target, warnings)`` (imported on first use); ``rounded``:
    whether its values come from fits, kept at the stated resolutions (a descriptor's are the user's,
    kept as given)."""

    description: str
    module: str
    function: str = "read_target"
    rounded: bool = True

    def load(self) -> Callable[[Path, TargetOptions], tuple[Target, list[str]]]:
        """The reader, its module imported on first use."""
        return getattr(importlib.import_module(f".{self.module}", __name__), self.function)


_RIG = TargetInput("a rigged character (a UsdSkel Skeleton)", "character")
_SCENE = TargetInput("a rigged character (a skin) or a bone scene (glTF)", "character", "read_scene")
_MESH = TargetInput("one bone's mesh, named after its bone", "bones")
TARGET_READERS: dict[str, TargetInput] = {
    ".json": TargetInput("a skeleton descriptor (schemas/skeleton.schema.json)", "descriptor", rounded=False),
    ".osim": TargetInput("an OpenSim model: its joint centres, and its bone meshes when found", "osim"),
    ".glb": _SCENE, ".gltf": _SCENE,
    ".usda": _RIG, ".usdc": _RIG, ".usdz": _RIG, ".usd": _RIG,
    ".obj": _MESH, ".stl": _MESH, ".ply": _MESH, ".off": _MESH, ".vtp": _MESH,
}
"""Input suffix (lower case) -> the target input it is."""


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
        target, warnings = TARGET_READERS[".stl"].load()(None, options)
        return _at_resolution(target), warnings
    path = Path(path)
    entry = TARGET_READERS.get(path.suffix.lower())
    if entry is None:
        raise InputError(path, "-", f"unknown input format {path.suffix!r}",
                         f"give one of {', '.join(TARGET_READERS)}")
    target, warnings = entry.load()(path, options)
    return (_at_resolution(target), warnings) if entry.rounded else (target, warnings)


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
