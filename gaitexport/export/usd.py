"""UsdSkel assets (.usda, .usdc, .usdz) of a walk.

Layout::

    /Walk                 SkelRoot; gaitexport:* attributes (the hypothesis record)
      Skeleton            joints Pelvis, Pelvis/HipL, Pelvis/HipL/KneeL, Pelvis/HipL/KneeL/AnkleL,
                          Pelvis/HipL/KneeL/AnkleL/HeelL, .../AnkleL/BallL, .../BallL/ToeL, ... R (export/rig.py)
        Animation         translations, rotations, scales at every frame
      Bones/*             bone shapes (the feet included), each rigidly bound to its joint
      Ground              the ground plane, z = 0, under the walk
      Poulaines           Xform following the pelvis centre (translates, does not rotate)
        LeftHermite, RightHermite    HermiteCurves: the exact model, one 2-point curve per segment
        LeftBezier, RightBezier      BasisCurves (cubic Bezier): the same curves, displayable
        LeftPoints, RightPoints      the characteristic points 1-4

Stage: Z up (the internal frame: x forward, y left, z up), metres, ``timeCodesPerSecond`` =
``framesPerSecond`` = the walk's frame rate. The full record is in the root layer's
``customLayerData["gaitexport:record"]`` (JSON). Quaternions are converted here only
(``Gf.Quatf(real, i, j, k)``).
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError, InputError
from ..io.files import parse_json, read_regular_bytes, read_regular_text
from ..io.sandbox import CHILD_SECONDS, USD_LAYER_IMPORT, run_bounded
from ..method.motion import Motion
from ..model.chain import N_DOF
from ..model.rotations import matrix_to_quaternion
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS, quantised, quantised_transforms
from .rig import (
    JOINTS,
    ground_quad,
    joint_local_transforms,
    rest_local_transforms,
    rest_world_transforms,
    segment_shapes,
)

__all__ = ["write_usd", "write_layer", "read_record", "usd_matrix", "poulaine_prims", "ground_prim", "record_attributes",
           "USD_SUFFIXES", "MAX_ASSET_BYTES"]

MAX_ASSET_BYTES = 1 << 30
"""The largest asset whose record is read, bytes."""

USD_SUFFIXES = (".usda", ".usdc", ".usdz")


def usd_matrix(transform: np.ndarray):
    """A (4, 4) transform as USD's Matrix4d, at the stated resolutions
    (:func:`~gaitexport.units.quantised_transforms`: double precision would carry the last bits of
    the processor's kernels into the file)."""
    from pxr import Gf

    return Gf.Matrix4d(quantised_transforms(transform).T.tolist())  # USD: row vectors, translation last row


def _quaternions(rotations: np.ndarray):
    from pxr import Gf, Vt

    xyzw = quantised(matrix_to_quaternion(rotations), ANGLE_DECIMALS)
    return Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for x, y, z, w in xyzw])


def _skeleton(stage, walk: Motion):
    from pxr import UsdSkel, Vt

    skeleton = UsdSkel.Skeleton.Define(stage, "/Walk/Skeleton")
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
    skeleton.CreateJointsAttr(Vt.TokenArray(JOINTS))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([usd_matrix(m) for m in rest_local_transforms(walk)]))
    world = rest_world_transforms(walk)
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([usd_matrix(m) for m in world]))
    animation = UsdSkel.Animation.Define(stage, "/Walk/Skeleton/Animation")
    animation.CreateJointsAttr(Vt.TokenArray(JOINTS))
    translations, rotations = joint_local_transforms(walk)
    translation_attr = animation.CreateTranslationsAttr()
    rotation_attr = animation.CreateRotationsAttr()
    scale_attr = animation.CreateScalesAttr()
    ones = Vt.Vec3hArray([(1.0, 1.0, 1.0)] * len(JOINTS))
    for frame in range(len(walk.time)):
        translation_attr.Set(Vt.Vec3fArray(quantised(translations[frame], LENGTH_DECIMALS).tolist()), frame)
        rotation_attr.Set(_quaternions(rotations[frame]), frame)
        scale_attr.Set(ones, frame)
    UsdSkel.BindingAPI(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([animation.GetPath()])
    return skeleton, world


def _bones(stage, walk: Motion, skeleton, world: np.ndarray) -> None:
    from pxr import UsdGeom, UsdSkel, Vt

    for name, joint, vertices, faces in segment_shapes(walk):
        mesh = UsdGeom.Mesh.Define(stage, f"/Walk/Bones/{name}")
        placed = vertices @ world[JOINTS.index(joint)][:3, :3].T + world[JOINTS.index(joint)][:3, 3]
        mesh.CreatePointsAttr(Vt.Vec3fArray(placed.tolist()))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(faces)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(faces.ravel().tolist()))
        mesh.CreateExtentAttr(Vt.Vec3fArray([placed.min(axis=0).tolist(), placed.max(axis=0).tolist()]))
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
        binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([JOINTS.index(joint)]))
        binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
        binding.CreateGeomBindTransformAttr(usd_matrix(np.eye(4)))


def ground_prim(stage, walk: Motion) -> None:
    """``/Walk/Ground``: the ground plane under the walk (:func:`gaitexport.export.rig.ground_quad`)."""
    from pxr import UsdGeom, Vt

    corners = ground_quad(walk)
    mesh = UsdGeom.Mesh.Define(stage, "/Walk/Ground")
    mesh.CreatePointsAttr(Vt.Vec3fArray(corners.tolist()))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4]))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2, 3]))
    mesh.CreateExtentAttr(Vt.Vec3fArray([corners.min(axis=0).tolist(), corners.max(axis=0).tolist()]))


def poulaine_prims(stage, walk: Motion) -> None:
    from pxr import Gf, UsdGeom, Vt

    group = UsdGeom.Xform.Define(stage, "/Walk/Poulaines")
    translate = group.AddTranslateOp()
    for frame, position in enumerate(quantised(walk.root, LENGTH_DECIMALS)):
        translate.Set(Gf.Vec3d(*position.tolist()), frame)
    for side, loop in (("Left", walk.retargeted.loop_left), ("Right", walk.retargeted.loop_right)):
        controls = loop.segment_controls()  # (4 segments, [P_a, m_a, P_b, m_b], 3)
        hermite = UsdGeom.HermiteCurves.Define(stage, f"/Walk/Poulaines/{side}Hermite")
        hermite.CreateCurveVertexCountsAttr(Vt.IntArray([2] * 4))
        hermite.CreatePointsAttr(Vt.Vec3fArray(controls[:, [0, 2]].reshape(-1, 3).tolist()))
        hermite.CreateTangentsAttr(Vt.Vec3fArray(controls[:, [1, 3]].reshape(-1, 3).tolist()))
        hermite.CreateWidthsAttr(Vt.FloatArray([0.004]))
        hermite.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        bezier = UsdGeom.BasisCurves.Define(stage, f"/Walk/Poulaines/{side}Bezier")
        points = [controls[0, 0]]
        for p0, m0, p1, m1 in controls:
            points += [p0 + m0 / 3.0, p1 - m1 / 3.0, p1]
        bezier.CreateTypeAttr(UsdGeom.Tokens.cubic)
        bezier.CreateBasisAttr(UsdGeom.Tokens.bezier)
        bezier.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
        bezier.CreateCurveVertexCountsAttr(Vt.IntArray([len(points)]))
        bezier.CreatePointsAttr(Vt.Vec3fArray(np.array(points).tolist()))
        bezier.CreateWidthsAttr(Vt.FloatArray([0.004]))
        bezier.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        marks = UsdGeom.Points.Define(stage, f"/Walk/Poulaines/{side}Points")
        marks.CreatePointsAttr(Vt.Vec3fArray(loop.points.tolist()))
        marks.CreateWidthsAttr(Vt.FloatArray([0.012] * 4))
        for prim in (hermite, bezier, marks):
            extent = prim.ComputeExtent(prim.GetPointsAttr().Get(), prim.GetWidthsAttr().Get())
            prim.CreateExtentAttr(extent)


def record_attributes(prim, record: dict[str, Any], walk: Motion) -> None:
    """The record as gaitexport:* attributes, and the joint angles (n_frames x 11, radians, row-major)."""
    from pxr import Sdf, Vt

    angles = Vt.DoubleArray(walk.angles.ravel().tolist())
    h, chosen, metrics = record["hypotheses"], record["chosen"], record["metrics"]
    values = {
        "gaitexport:version": (Sdf.ValueTypeNames.String, record["gaitexport"]),
        "gaitexport:step_cm": (Sdf.ValueTypeNames.Double, h["step_cm"]),
        "gaitexport:spacing_cm": (Sdf.ValueTypeNames.Double, h["spacing_cm"]),
        "gaitexport:stance_height_cm": (Sdf.ValueTypeNames.Double, h["stance_height_cm"]),
        "gaitexport:speed_m_s": (Sdf.ValueTypeNames.Double, h["speed_m_s"]),
        "gaitexport:database_id": (Sdf.ValueTypeNames.String, record["database"]["id"]),
        "gaitexport:target_source": (Sdf.ValueTypeNames.String, record["target"]["source"]),
        "gaitexport:target_sha256": (Sdf.ValueTypeNames.String, record["target"]["source_sha256"] or ""),
        "gaitexport:chosen_x": (Sdf.ValueTypeNames.String, chosen["x"]["walk"]),
        "gaitexport:chosen_y": (Sdf.ValueTypeNames.String, chosen["y"]["walk"]),
        "gaitexport:chosen_z": (Sdf.ValueTypeNames.String, chosen["z"]["walk"]),
        "gaitexport:ik_max_error_mm": (Sdf.ValueTypeNames.Double, metrics["ik_max_error_mm"]),
        "gaitexport:reach_margin_cm": (Sdf.ValueTypeNames.Double, metrics["reach_margin_cm"]),
        "gaitexport:record": (Sdf.ValueTypeNames.String, json.dumps(record, sort_keys=True)),
    }
    values["gaitexport:joint_angles"] = (Sdf.ValueTypeNames.DoubleArray, angles)
    for name, (kind, value) in values.items():
        prim.CreateAttribute(name, kind, custom=True).Set(value)


def build_stage(walk: Motion, record: dict[str, Any]):
    """The walk as an in-memory USD stage."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(walk.fps)
    stage.SetFramesPerSecond(walk.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(len(walk.time) - 1)
    root = UsdSkel.Root.Define(stage, "/Walk")
    stage.SetDefaultPrim(root.GetPrim())
    skeleton, world = _skeleton(stage, walk)
    _bones(stage, walk, skeleton, world)
    ground_prim(stage, walk)
    poulaine_prims(stage, walk)
    record_attributes(root.GetPrim(), record, walk)
    stage.GetRootLayer().customLayerData = {"gaitexport:record": json.dumps(record, sort_keys=True)}
    return stage


_ZIP_EPOCH = (0, (1 << 5) | 1)
"""MS-DOS time and date of 1980-01-01 00:00:00, the earliest a zip entry can carry."""


def _fix_zip_times(package: Path) -> None:
    """Set every entry's time in a zip file to 1980-01-01, in place, so that the same layers give the
    same bytes (USD stamps the packaging time). Sizes, offsets and the 64-byte alignment of the
    entries' data that a .usdz needs are unchanged."""
    with zipfile.ZipFile(package) as archive:
        entries = archive.infolist()
        central = archive.start_dir
    data = bytearray(package.read_bytes())
    for entry in entries:  # local header: signature, version, flags, method, time, date
        struct.pack_into("<HH", data, entry.header_offset + 10, *_ZIP_EPOCH)
    for _ in entries:  # central directory record: ... method, time, date at 12; name, extra, comment lengths at 28
        struct.pack_into("<HH", data, central + 12, *_ZIP_EPOCH)
        name, extra, comment = struct.unpack_from("<HHH", data, central + 28)
        central += 46 + name + extra + comment
    package.write_bytes(bytes(data))


def write_usd(walk: Motion, record: dict[str, Any], path: str | Path) -> list[Path]:
    """Write the walk as .usda, .usdc or .usdz (by extension), atomically; the file written."""
    stage = build_stage(walk, record)  # held while its layer is written: the layer lives as long as its stage
    return write_layer(stage.GetRootLayer(), Path(path))


def write_layer(layer: Any, path: Path) -> list[Path]:
    """Write a USD layer as .usda, .usdc or .usdz (by ``path``'s extension), atomically; the file
    written. A package's zip entries get fixed times, so that the same layer gives the same bytes."""
    suffix = path.suffix.lower()
    if suffix not in USD_SUFFIXES:
        raise ExportError(path, "-", f"not a USD extension {suffix!r}", "use .usda, .usdc or .usdz")
    try:
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=f".{path.name}.") as scratch:
            layer_path = Path(scratch) / ("walk.usdc" if suffix == ".usdz" else f"walk{suffix}")
            if not layer.Export(str(layer_path)):
                raise ExportError(path, "-", "USD could not write the layer", "check the folder is writable")
            if suffix == ".usdz":
                from pxr import UsdUtils  # deferred: slow to import, needed for packages only

                package = Path(scratch) / "walk.usdz"
                if not UsdUtils.CreateNewUsdzPackage(str(layer_path), str(package)):
                    raise ExportError(path, "-", "USD could not package the .usdz", "write .usdc instead")
                _fix_zip_times(package)
                layer_path = package
            os.chmod(layer_path, 0o644)
            os.replace(layer_path, path)
    except OSError as exc:
        raise ExportError(path, "-", f"cannot write ({exc.strerror})", "choose a folder that exists and is writable") from None
    return [path]


def read_record(path: Path) -> tuple[dict[str, Any], np.ndarray]:
    """The record (JSON of ``gaitexport:record``) and joint angles ((n_frames, 11), radians) of a USD asset.

    Only the asset's own root layer is opened (no sublayer, reference or payload it names is
    read), after the file is checked to be a regular file of bounded size; and it is opened in a
    child process with bounded memory and time (:func:`~gaitexport.io.sandbox.run_bounded`).

    Raises
    ------
    InputError
        Not readable as USD, or without a record.
    """
    read = read_regular_text if path.suffix.lower() == ".usda" else read_regular_bytes  # text: UTF-8 checked
    read(path, "a USD asset made by gaitexport", InputError, MAX_ASSET_BYTES)
    done = run_bounded(_READ_RECORD, path)
    if not done.finished:
        raise InputError(path, "-", f"USD's reader did not finish within {CHILD_SECONDS:g} s",
                         "give an intact asset")
    if not done.ok:  # a damaged layer: USD's messages may hold the file's bytes, so none is shown
        raise InputError(path, "-", "not a readable USD layer", "give an intact asset")
    found = parse_json(done.stdout, path, "a hypothesis record", InputError)
    text, angles = found.get("record"), found.get("angles")
    if not isinstance(text, str) or angles is None:
        raise InputError(path, "gaitexport:record", "no hypothesis record in the asset", "give an asset made by gaitexport")
    try:
        angles = np.asarray(angles, dtype=float).reshape(-1, N_DOF)
    except (TypeError, ValueError):
        raise InputError(path, "gaitexport:joint_angles", f"{np.size(angles)} values are not rows of {N_DOF} "
                         "angles", "give an asset made by gaitexport, unedited") from None
    return parse_json(text, path, "a hypothesis record", InputError), angles


_READ_RECORD = USD_LAYER_IMPORT + """
import json
layer = Sdf.Layer.OpenAsAnonymous(sys.argv[1])
found = {}
if layer is not None and Sdf.Path.IsValidIdentifier(layer.defaultPrim):
    prim = layer.GetPrimAtPath(Sdf.Path.absoluteRootPath.AppendChild(layer.defaultPrim))
    if prim is not None:
        for key, name in (("record", "gaitexport:record"), ("angles", "gaitexport:joint_angles")):
            spec = prim.attributes.get(name)
            value = spec.default if spec is not None else None
            found[key] = value if key == "record" and isinstance(value, str) else (
                [float(v) for v in value] if key == "angles" and value is not None else None)
sys.stdout.write(json.dumps(found))
"""
"""What the child process runs: the record's JSON and the angles of the layer's default prim."""

