"""A user's rigged character as gaitexport holds it (:class:`Rig`: its joints, their roles, its bind
pose and frame), and its UsdSkel file opened safely (:func:`open_usd_rig`: its root layer only, read
whole in a bounded child process first) with its skeletons (:func:`usd_skeletons`), up axis and ground.

How the legs, arms and trunk are found is :mod:`gaitexport.targets.character`'s; what is measured on the
skinned meshes, :mod:`gaitexport.targets.skin`'s.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SkeletonError
from ..io import sandbox
from ..io.files import read_regular_bytes, read_regular_text
from ..io.sandbox import CHILD_SECONDS, USD_LAYER_IMPORT, run_bounded
from ..units import SINGULAR

__all__ = ["Rig", "SIDES", "open_usd_rig", "usd_skeletons", "usd_up", "usd_ground", "MAX_JOINTS", "MAX_USD_BYTES"]

SIDES = ("left", "right")
MAX_JOINTS = 10000
"""The most joints a skeleton may have."""
MAX_USD_BYTES = 1 << 30
"""The largest UsdSkel character read, bytes."""


@dataclass(frozen=True)
class Rig:
    """A rigged character, what the writers of :mod:`gaitexport.export.character` need of it.

    Attributes
    ----------
    kind : {"gltf", "usd"}
    source : str
        The file (re-read, and its SHA-256 checked, when the assets are written).
    sha256 : str
    names : tuple of str
        The joints' names (glTF node names; UsdSkel joint paths' last element).
    parents : tuple of int
        Each joint's parent joint (-1 for a root joint).
    roles : dict of str to int
        Role (:data:`ROLES`) -> joint index.
    how : str
        How the legs were found (a convention's name, ``--joints FILE`` or ``topology``).
    bind : (n_joints, 4, 4) float array
        Bind transforms, column-vector convention, in the scene's (glTF) or the skeleton's (USD) space and unit.
    frame : (3, 3) float array
        Columns: the character's forward, left and up axes in that space (internal x, y, z).
    meters_per_unit : float
    skin : int
        glTF: the skin's index; USD: unused (0).
    nodes : tuple of int
        glTF: each joint's node index; USD: empty.
    skeleton_path : str
        USD: the Skeleton prim's path; glTF: empty.
    ground : float
        The ground's level along the up axis (``frame[:, 2]``), the rig's unit: where the scene's
        up coordinate is 0.
    """

    kind: str
    source: str
    sha256: str
    names: tuple[str, ...]
    parents: tuple[int, ...]
    roles: dict[str, int]
    how: str
    bind: np.ndarray
    frame: np.ndarray
    meters_per_unit: float = 1.0
    skin: int = 0
    nodes: tuple[int, ...] = ()
    skeleton_path: str = ""
    ground: float = 0.0

    def position(self, role: str) -> np.ndarray:
        """(3,) the bind-pose origin of a role's joint, metres, the rig's axes."""
        return self.bind[self.roles[role]][:3, 3] * self.meters_per_unit

    def pelvis_centre(self) -> np.ndarray:
        """(3,) the mid-point of the thighs' origins in the bind pose, rig units."""
        return 0.5 * (self.bind[self.roles["thigh_left"]][:3, 3] + self.bind[self.roles["thigh_right"]][:3, 3])


def _check_self_contained(layer: Any, path: Path) -> None:
    """Refuse a layer that names other files (sublayers, references, payloads, value clips)."""
    from pxr import Sdf

    if list(layer.subLayerPaths):
        raise SkeletonError(path, "subLayers", f"names {list(layer.subLayerPaths)[0][:60]!r}",
                            "flatten the stage into one file (usdcat --flatten)")
    outside: list[str] = []

    def visit(spec_path: Any) -> None:
        if outside or not spec_path.IsPrimPath():
            return
        spec = layer.GetPrimAtPath(spec_path)
        if spec is None:
            return
        for arcs in (spec.referenceList, spec.payloadList):
            for item in list(arcs.GetAddedOrExplicitItems()) + list(arcs.prependedItems) + list(arcs.appendedItems):
                if item.assetPath:
                    outside.append(f"{spec_path}: {item.assetPath[:60]!r}")
        if spec.HasInfo("clips") or spec.HasInfo("clipSets"):
            outside.append(f"{spec_path}: value clips")

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    if outside:
        raise SkeletonError(path, "composition", f"names another file ({outside[0]})",
                            "flatten the stage into one file (usdcat --flatten)")


_READ_EVERY_VALUE = USD_LAYER_IMPORT + """
layer = Sdf.Layer.OpenAsAnonymous(sys.argv[1])
if layer is None:
    sys.exit(3)
def visit(path):
    if path.IsPropertyPath():
        spec = layer.GetPropertyAtPath(path)
        if spec is not None and spec.HasDefaultValue():
            spec.default
        for time in layer.ListTimeSamplesForPath(path):
            layer.QueryTimeSample(path, time)
layer.Traverse(Sdf.Path.absoluteRootPath, visit)
"""
"""What the child process runs on a character's USD layer: the layer parsed and every value read
(a binary layer reads its values when they are asked for)."""


def _probe_usd_layer(path: Path) -> None:
    """Read the whole layer first in a child process of bounded memory and time
    (:func:`~gaitexport.io.sandbox.run_bounded`): a damaged layer that makes USD's reader allocate
    without bound or crash is refused before it is opened here."""
    done = run_bounded(_READ_EVERY_VALUE, path)
    if not done.finished:
        raise SkeletonError(path, "-", f"USD's reader did not finish within {CHILD_SECONDS:g} s",
                            "export the character again")
    if not done.ok:
        raise SkeletonError(path, "-", "not a readable USD layer", "export the character again")


@functools.lru_cache(maxsize=16)
def _probed(path: str, sha256: str, limits: tuple[int, float]) -> None:
    """:func:`_probe_usd_layer` once per layer's content and the child's limits (a character's layer is
    opened when it is read, and again by each writer of its formats; the probe is a child process).
    ``sha256``: of the bytes just read, so that a layer changed in between is probed again; ``limits``:
    the child's memory and time (:mod:`gaitexport.io.sandbox`), under which the verdict was found; a
    refusal is not kept."""
    _probe_usd_layer(Path(path))


def open_usd_rig(path: str | Path):
    """The root layer of a USD file composed in memory: (stage, layer); nothing else is read, and the
    layer is read whole in a bounded child process before it is opened here.

    Raises
    ------
    SkeletonError
        Not a regular file of bounded size, not USD, or a layer that names other files.
    """
    from pxr import Sdf, Tf, Usd

    path = Path(path)
    read = read_regular_text if path.suffix.lower() == ".usda" else read_regular_bytes  # text: UTF-8 checked
    content = read(path, "a UsdSkel character (.usda/.usdc)", SkeletonError, MAX_USD_BYTES)
    if path.suffix.lower() == ".usdz":
        raise SkeletonError(path, "-", "a .usdz package is not read as a character", "give its .usdc or .usda layer")
    data = content.encode("utf-8") if isinstance(content, str) else content
    _probed(str(path.resolve()), hashlib.sha256(data).hexdigest(), (sandbox.CHILD_MEMORY_BYTES, sandbox.CHILD_SECONDS))
    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
    except (Tf.ErrorException, RuntimeError, UnicodeDecodeError, ValueError):
        raise SkeletonError(path, "-", "not a readable USD layer", "export the character again") from None
    if layer is None:
        raise SkeletonError(path, "-", "not a readable USD layer", "export the character again")
    _check_self_contained(layer, path)
    return Usd.Stage.Open(layer), layer


def _matrices(values: Any) -> np.ndarray:
    """USD Matrix4d values (row vectors) -> (n, 4, 4) column-vector matrices."""
    return np.array([np.array(m, float).T for m in values]).reshape(-1, 4, 4)


def usd_skeletons(stage) -> list[tuple[Any, tuple[str, ...], tuple[int, ...], np.ndarray, np.ndarray]]:
    """Each Skeleton of a stage: (prim, joint paths, parent joints, bind (n, 4, 4), rest (n, 4, 4) local)."""
    from pxr import UsdSkel

    found = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Skeleton):
            continue
        skeleton = UsdSkel.Skeleton(prim)
        joints = tuple(str(j) for j in (skeleton.GetJointsAttr().Get() or []))
        if not joints or len(joints) > MAX_JOINTS:
            continue
        topology = UsdSkel.Topology(joints)
        valid, _ = topology.Validate()
        bind = _matrices(skeleton.GetBindTransformsAttr().Get() or [])
        rest = _matrices(skeleton.GetRestTransformsAttr().Get() or [])
        if not valid or len(bind) != len(joints) or not np.isfinite(bind).all():
            continue
        parents = tuple(int(p) for p in topology.GetParentIndices())
        if np.any(np.abs(np.linalg.det(bind)) < SINGULAR):
            continue
        if len(rest) != len(joints) or not np.isfinite(rest).all():
            rest = np.array([bind[j] if p < 0 else np.linalg.inv(bind[p]) @ bind[j] for j, p in enumerate(parents)])
        found.append((prim, joints, parents, bind, rest))
    return found


def usd_up(stage, prim) -> np.ndarray:
    """(3,) the stage's up axis in a prim's local space (its transform at the default time removed), unit."""
    from pxr import Usd, UsdGeom

    world_up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array([0.0, 1.0, 0.0])
    to_world = np.array(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float).T
    up = np.linalg.solve(to_world[:3, :3], world_up) if np.isfinite(to_world).all() else world_up
    return up / np.linalg.norm(up)


def usd_ground(stage, prim) -> float:
    """The ground's level (the stage's up coordinate 0) along a prim's up axis (:func:`usd_up`), in its
    local space and unit (0 when its transform is not finite or flattens the up axis)."""
    from pxr import Usd, UsdGeom

    world_up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array([0.0, 1.0, 0.0])
    to_world = np.array(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float).T
    gradient = to_world[:3, :3].T @ world_up
    if not np.isfinite(to_world).all() or np.linalg.norm(gradient) < SINGULAR:
        return 0.0
    return float(-(world_up @ to_world[:3, 3]) / np.linalg.norm(gradient))
