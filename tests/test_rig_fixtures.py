"""The rigged test characters of fixtures/rigs/ (made by fixtures/make_rigs.py with Blender 5.0.1) are
what their README says.

Without Blender: each glb read with pygltflib (one skin, the expected joint names, the joint
centres from the inverse bind matrices), the usda with USD's own UsdSkel API. With Blender's
Python module (bpy): each file imported by Blender's own importers and measured again in the bind
pose through tests/blender_rig_figures.py, against the README's table.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from paths import FIXTURES

RIGS = FIXTURES / "rigs"
README = RIGS / "README.md"
LENGTH_TOL = 0.001
"""Metres: the README's figures are given to 0.1 mm."""
ANGLE_TOL = 0.5
"""Degrees."""

CHILD_BODY = ("pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head") + tuple(
    f"{bone}_{s}" for s in "lr" for bone in ("clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot", "ball"))
MIXAMO_BODY = tuple(f"mixamorig:{b}" for b in ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head")) + tuple(
    f"mixamorig:{s}{bone}" for s in ("Left", "Right")
    for bone in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase"))
RIG = {
    # file: (joint count, the body's joints, the roles' joints per side L, R)
    "child_unreal.glb": (159, CHILD_BODY, {
        role: (f"{name}_l", f"{name}_r") for role, name in (
            ("thigh", "thigh"), ("shin", "calf"), ("foot", "foot"), ("toe", "ball"),
            ("upper_arm", "upperarm"), ("forearm", "lowerarm"))}),
    "stocky_mixamo.glb": (66, MIXAMO_BODY, {
        role: (f"mixamorig:Left{name}", f"mixamorig:Right{name}") for role, name in (
            ("thigh", "UpLeg"), ("shin", "Leg"), ("foot", "Foot"), ("toe", "ToeBase"),
            ("upper_arm", "Arm"), ("forearm", "ForeArm"))}),
}
RIG["stocky_mixamo.usda"] = RIG["stocky_mixamo.glb"]
README_COLUMN = {"child_unreal.glb": "child_unreal.glb", "stocky_mixamo.glb": "stocky_mixamo.glb",
                 "stocky_mixamo.usda": "stocky_mixamo.glb"}
"""The README's column for each file (the usda is the stocky glb's character)."""


def readme_figures() -> dict[str, dict[str, tuple[float, float]]]:
    """The README's table: file -> figure -> (left, right)."""
    lines = README.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| figure |"))
    columns = [re.fullmatch(r"`([^`]+)` ([LR])", c.strip()).groups() for c in lines[start].strip("|").split("|")[2:]]
    table: dict[str, dict[str, list[float]]] = {}
    for line in lines[start + 2:]:
        if not line.startswith("| `"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        key = cells[0].strip("`")
        for (file, side), value in zip(columns, cells[2:]):
            table.setdefault(file, {}).setdefault(key, [math.nan, math.nan])["LR".index(side)] = float(value)
    return {file: {key: tuple(v) for key, v in figures.items()} for file, figures in table.items()}


def test_the_readme_has_a_figure_of_each_kind_for_each_glb():
    table = readme_figures()
    assert sorted(table) == ["child_unreal.glb", "stocky_mixamo.glb"]
    for figures in table.values():
        assert {"femur", "tibia", "hip_spacing", "ankle_height", "ball_height", "heel_back", "toe_tip", "sole_z",
                "upper_arm_deg", "toe_out_deg"} <= set(figures)
        assert all(np.isfinite(v).all() for v in figures.values())


def _check_joints(file: str, names: list[str], bind: dict[str, np.ndarray], up: np.ndarray, forward: np.ndarray):
    """The joint names and the README's figures that joint centres give alone (bind: name -> 4x4, metres)."""
    count, body, roles = RIG[file]
    expected = readme_figures()[README_COLUMN[file]]
    assert len(names) == count == len(set(names))
    assert set(body) <= set(names), sorted(set(body) - set(names))
    at = {role: [bind[n][:3, 3] for n in pair] for role, pair in roles.items()}
    for i, side in enumerate((1.0, -1.0)):  # left, right
        assert np.linalg.norm(at["shin"][i] - at["thigh"][i]) == pytest.approx(expected["femur"][i], abs=LENGTH_TOL)
        assert np.linalg.norm(at["foot"][i] - at["shin"][i]) == pytest.approx(expected["tibia"][i], abs=LENGTH_TOL)
        assert np.linalg.norm(at["thigh"][0] - at["thigh"][1]) == pytest.approx(expected["hip_spacing"][i],
                                                                                abs=LENGTH_TOL)
        arm = at["forearm"][i] - at["upper_arm"][i]
        assert math.degrees(math.acos(-arm @ up / np.linalg.norm(arm))) == pytest.approx(
            expected["upper_arm_deg"][i], abs=ANGLE_TOL)
        foot = at["toe"][i] - at["foot"][i]
        foot = foot - (foot @ up) * up
        left = np.cross(up, forward)
        toe_out = math.degrees(math.atan2(side * (foot @ left), foot @ forward))
        assert toe_out == pytest.approx(expected["toe_out_deg"][i], abs=ANGLE_TOL)
        assert (at["foot"][i] - at["toe"][i]) @ up == pytest.approx(
            expected["ankle_height"][i] - expected["ball_height"][i], abs=LENGTH_TOL)


@pytest.mark.parametrize("file", ["child_unreal.glb", "stocky_mixamo.glb"])
def test_the_glb_has_one_skin_whose_bind_pose_gives_the_readme_figures(file):
    """pygltflib: one skin, its joints' names, and the joint centres as the inverses of the inverse bind
    matrices (the skin's space: +Y up, the character facing +Z, its left at +X)."""
    from pygltflib import GLTF2

    gltf = GLTF2().load(str(RIGS / file))
    assert len(gltf.skins) == 1
    skin = gltf.skins[0]
    names = [gltf.nodes[j].name for j in skin.joints]
    accessor = gltf.accessors[skin.inverseBindMatrices]
    view = gltf.bufferViews[accessor.bufferView]
    assert (accessor.componentType, accessor.type, accessor.count) == (5126, "MAT4", len(names))
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    data = np.frombuffer(gltf.binary_blob(), dtype="<f4", count=16 * accessor.count, offset=start)
    inverse_bind = data.reshape(-1, 4, 4).transpose(0, 2, 1).astype(float)  # column-major -> row-major
    bind = dict(zip(names, np.linalg.inv(inverse_bind)))
    _check_joints(file, names, bind, up=np.array([0.0, 1.0, 0.0]), forward=np.array([0.0, 0.0, 1.0]))


def test_the_usda_skeleton_gives_the_readme_figures():
    """USD's own API: the Skeleton's joints (Blender's exporter writes ``:`` as ``_``) and bindTransforms
    (skeleton space: Z up, the character facing -Y, its left at +X), metres."""
    pytest.importorskip("pxr", reason="USD's Python API (usd-core) is not installed")
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(RIGS / "stocky_mixamo.usda"))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    (skeleton,) = [UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    paths = [str(t) for t in skeleton.GetJointsAttr().Get()]
    names = [p.rsplit("/", 1)[-1] for p in paths]
    assert names[0] == "mixamorig_Hips" and all(":" not in p for p in paths)
    matrices = skeleton.GetBindTransformsAttr().Get()
    bind = {n.replace("mixamorig_", "mixamorig:", 1): np.array(m).T for n, m in zip(names, matrices)}  # row vectors
    _check_joints("stocky_mixamo.usda", list(bind), bind, up=np.array([0.0, 0.0, 1.0]),
                  forward=np.array([0.0, -1.0, 0.0]))


def _measured(path, roles) -> dict[str, tuple[float, float]]:
    """The README's figures, from Blender's import of the file, in the bind pose."""
    from blender_rig_figures import figures

    bones = [name for pair in roles.values() for name in pair]
    groups = [name for role in ("foot", "toe") for name in roles[role]]
    seen = figures(path, bones, frames=[1], groups=groups)  # no animation: any frame is the bind pose
    at = {role: [seen["heads"][n][0] for n in pair] for role, pair in roles.items()}
    out: dict[str, list[float]] = {}
    for i, side in enumerate((1.0, -1.0)):
        hip, knee, ankle, ball = (at[r][i] for r in ("thigh", "shin", "foot", "toe"))
        foot = np.concatenate([seen["groups"][roles[r][i]][0] for r in ("foot", "toe")])
        sole = foot[:, 2].min()
        along = np.array([ball[0] - ankle[0], ball[1] - ankle[1], 0.0])
        along /= np.linalg.norm(along)
        reach = (foot - ankle) @ along
        arm = at["forearm"][i] - at["upper_arm"][i]
        for key, value in {
            "femur": np.linalg.norm(knee - hip), "tibia": np.linalg.norm(ankle - knee),
            "hip_spacing": np.linalg.norm(at["thigh"][0] - at["thigh"][1]),
            "ankle_height": ankle[2] - sole, "ball_height": ball[2] - sole,
            "heel_back": -reach.min(), "toe_tip": reach.max(), "sole_z": sole,
            "upper_arm_deg": math.degrees(math.acos(-arm[2] / np.linalg.norm(arm))),
            "toe_out_deg": math.degrees(math.atan2(side * along[0], -along[1])),
            "height": seen["highest_z"][0] - seen["lowest_z"][0],
            "lowest_z": seen["lowest_z"][0],
        }.items():
            out.setdefault(key, []).append(float(value))
    return {key: tuple(v) for key, v in out.items()}


@pytest.mark.parametrize("file", ["child_unreal.glb", "stocky_mixamo.glb", "stocky_mixamo.usda"])
def test_blender_imports_the_rig_with_the_readme_figures(file):
    """Blender's own importers (glTF, USD) see the README's figures in the bind pose, and the lowest
    point of the skinned body is the soles'."""
    pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    expected = readme_figures()[README_COLUMN[file]]
    measured = _measured(RIGS / file, RIG[file][2])
    for key, values in expected.items():
        tol = ANGLE_TOL if key.endswith("_deg") else LENGTH_TOL
        assert measured[key] == pytest.approx(values, abs=tol), key
    assert measured["lowest_z"] == pytest.approx(expected["sole_z"], abs=LENGTH_TOL)
