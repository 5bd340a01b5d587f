"""The user's character walks whole: its feet and toes, the ground it stands on, its arms, every format
asked. On the characters of fixtures/rigs (made with Blender 5.0.1 by fixtures/make_rigs.py, of other
proportions than an adult's): a child under Unreal names whose bind pose stands 10 cm above the ground,
and a stocky character under Mixamo names in a T-pose, its feet toed out, as glb and as Blender's usda.

Every figure is read back from the written file by a reader gaitexport did not write: USD's own
skeleton query and skinning (UsdSkel), pygltflib's decoding with glTF's linear blend skinning composed
here, the Khronos validator, and Blender 5's importers (bpy; the tests named ``blender``). The targets
are the issue's: each ankle (shin against foot bone) over 15 degrees or more in a cycle; the ball (the
toe bone's head) moving 5 mm or less while within 3 mm of its lowest; the lowest skinned vertex over the
clip within -5 to +10 mm of the ground; the upper arms within 35 degrees of hanging straight down at
every frame, swinging 8 degrees or more fore and aft.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitexport.cli.main import main
from gaitexport.database.document import load_database
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.pipeline import RunSettings, run
from gaitexport.targets import load_target

from paths import FIXTURES, ROOT

RIGS = FIXTURES / "rigs"
CHILD, STOCKY_GLB, STOCKY_USDA = RIGS / "child_unreal.glb", RIGS / "stocky_mixamo.glb", RIGS / "stocky_mixamo.usda"
ANKLE_RANGE_DEG = 15.0
BALL_DRIFT = 0.005
"""The ball's largest horizontal travel while within :data:`BALL_BAND` of its lowest, metres."""
BALL_BAND = 0.003
LOWEST = (-0.005, 0.010)
"""The lowest skinned vertex over the clip, metres from the ground."""
ARM_FROM_HANGING_DEG = 35.0
ARM_SWING_DEG = 8.0
BONES = {
    "child": {f"{part}_{side}": f"{name}_{side[0]}" for side in ("left", "right") for part, name in (
        ("thigh", "thigh"), ("shin", "calf"), ("foot", "foot"), ("toe", "ball"), ("upper_arm", "upperarm"),
        ("forearm", "lowerarm"))},
    "stocky": {f"{part}_{side}": f"mixamorig:{side.title()}{name}" for side in ("left", "right") for part, name in (
        ("thigh", "UpLeg"), ("shin", "Leg"), ("foot", "Foot"), ("toe", "ToeBase"), ("upper_arm", "Arm"),
        ("forearm", "ForeArm"))},
}
"""The joints followed, by role, as the glb names them (USD names hold no ':': Blender writes '_')."""


@lru_cache(maxsize=1)
def _database():
    return load_database()


_FOLDER: dict[str, Path] = {}


@pytest.fixture(scope="module", autouse=True)
def _scratch(tmp_path_factory):
    _FOLDER["path"] = tmp_path_factory.mktemp("characters")


@lru_cache(maxsize=None)
def _written(source: Path, formats: tuple[str, ...], arms: str = "swing"):
    """The walk on a character, written: (run, {suffix: path})."""
    target, _ = load_target(source)
    leg = target.skeleton.leg_length
    hypotheses = Hypotheses(step=0.80 * leg, spacing=0.14 * leg)
    prefix = _FOLDER["path"] / f"{source.stem}_{source.suffix[1:]}_{arms}"
    done = run(_database(), target, hypotheses, RunSettings(arms=arms), prefix, list(formats))
    return done, {path.suffix[1:]: path for path in done.outputs}


# --- what a reader of the written file sees ------------------------------------------------------


def _key(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


class Seen:
    """A written character as a reader evaluates it at every frame, in a Z-up world, metres.

    Attributes: ``joints`` name -> (n, 3) origins; ``lowest`` (n,) the lowest skinned vertex's height;
    ``forward``, ``up`` (3,) the character's axes (from its thighs, as gaitexport finds them).
    """

    def __init__(self, joints: dict[str, np.ndarray], lowest: np.ndarray):
        self.joints, self.lowest = joints, lowest
        self.up = np.array([0.0, 0.0, 1.0])

    def joint(self, name: str) -> np.ndarray:
        found = [k for k in self.joints if k == name] or [k for k in self.joints if _key(k) == _key(name)]
        assert len(found) == 1, (name, found)
        return self.joints[found[0]]

    def forward(self, bones: dict[str, str]) -> np.ndarray:
        left = self.joint(bones["thigh_left"])[0] - self.joint(bones["thigh_right"])[0]
        left = left - self.up * (left @ self.up)
        return np.cross(left / np.linalg.norm(left), self.up)


def _usd_seen(path: Path) -> Seen:
    """UsdSkel's own evaluation: joints' skeleton-space transforms and skinned points at every time code,
    placed in the world by the skeleton's transform and turned Z up."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    skeleton = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    root = UsdSkel.Root.Find(skeleton.GetPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(skeleton)
    to_world = np.array(UsdGeom.Xformable(skeleton.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default())).T
    scale = UsdGeom.GetStageMetersPerUnit(stage)
    z_up = np.eye(4) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array(
        [[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    place = z_up @ np.diag([scale, scale, scale, 1.0]) @ to_world
    names = [str(j).rsplit("/", 1)[-1] for j in query.GetJointOrder()]
    targets = [t for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate) for t in b.GetSkinningTargets()]
    frames = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    joints = {name: np.zeros((len(frames), 3)) for name in names}
    lowest = np.zeros(len(frames))
    for k, frame in enumerate(frames):
        time = Usd.TimeCode(frame)
        transforms = [np.array(m).T for m in query.ComputeJointSkelTransforms(time)]
        for name, matrix in zip(names, transforms):
            joints[name][k] = (place @ matrix)[:3, 3]
        heights = []
        for target in targets:
            points = target.GetPrim().GetAttribute("points").Get()
            assert target.ComputeSkinnedPoints(query.ComputeSkinningTransforms(time), points, time)
            placed = np.array(points, float) @ place[:3, :3].T + place[:3, 3]
            heights.append(placed[:, 2].min())
        lowest[k] = min(heights)
    return Seen(joints, lowest)


def _gltf_seen(path: Path) -> Seen:
    """pygltflib's decoding, the "Walk" animation's LINEAR keys applied to the nodes and composed here,
    each skinned vertex placed by glTF's linear blend skinning; glTF's Y up turned Z up."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob() if gltf.buffers[0].uri is None else gltf.get_data_from_buffer_uri(gltf.buffers[0].uri)

    def accessor(index: int, dtype=np.float32) -> np.ndarray:
        a = gltf.accessors[index]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
        start = gltf.bufferViews[a.bufferView].byteOffset + (a.byteOffset or 0)
        return np.frombuffer(blob, dtype, a.count * width, start).reshape(a.count, width).astype(float)

    walk = next(a for a in gltf.animations if a.name == "Walk")
    skin = gltf.skins[0]
    times = accessor(walk.samplers[next(c.sampler for c in walk.channels if c.target.node in skin.joints)].input)[:, 0]
    parts = {i: [np.tile(n.translation or [0, 0, 0], (len(times), 1)), np.tile(n.rotation or [0, 0, 0, 1], (len(times), 1)),
                 np.tile(n.scale or [1, 1, 1], (len(times), 1))] for i, n in enumerate(gltf.nodes)}
    for channel in walk.channels:
        sampler = walk.samplers[channel.sampler]
        keys, values = accessor(sampler.input)[:, 0], accessor(sampler.output)
        parts[channel.target.node][["translation", "rotation", "scale"].index(channel.target.path)] = np.stack(
            [np.interp(times, keys, values[:, j]) for j in range(values.shape[1])], axis=1)
    parents = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    worlds: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in worlds:
            node = gltf.nodes[i]
            if node.matrix:
                local = np.tile(np.array(node.matrix).reshape(4, 4).T, (len(times), 1, 1))
            else:
                t, r, s = parts[i]
                local = np.tile(np.eye(4), (len(times), 1, 1))
                local[:, :3, :3] = Rotation.from_quat(r).as_matrix() * s[:, None, :]
                local[:, :3, 3] = t
            worlds[i] = local if i not in parents else world(parents[i]) @ local
        return worlds[i]

    y_to_z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    joints = {gltf.nodes[j].name: (y_to_z @ world(j))[:, :3, 3] for j in skin.joints}
    inverse = accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    skinning = np.stack([world(j) for j in skin.joints], axis=1) @ inverse
    lowest = np.full(len(times), np.inf)
    for node in gltf.nodes:
        if node.mesh is None or node.skin is None:
            continue
        for primitive in gltf.meshes[node.mesh].primitives:
            points = accessor(primitive.attributes.POSITION)
            dtype = {5121: np.uint8, 5123: np.uint16}[gltf.accessors[primitive.attributes.JOINTS_0].componentType]
            influences = accessor(primitive.attributes.JOINTS_0, dtype).astype(int)
            weights = accessor(primitive.attributes.WEIGHTS_0)
            blended = np.einsum("vk,nvkij->nvij", weights, skinning[:, influences])
            placed = np.einsum("nvij,vj->nvi", blended[..., :3, :3], points) + blended[..., :3, 3]
            lowest = np.minimum(lowest, (placed @ y_to_z[:3, :3].T)[..., 2].min(axis=1))
    return Seen(joints, lowest)


def _seen(path: Path) -> Seen:
    return _gltf_seen(path) if path.suffix in (".glb", ".gltf") else _usd_seen(path)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cosine = np.einsum("ni,ni->n", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def _figures(seen: Seen, bones: dict[str, str]) -> dict[str, float]:
    """The issue's figures of a seen character, both sides' worst."""
    forward = seen.forward(bones)
    figures = {"ankle_range_deg": np.inf, "ball_drift_m": 0.0, "arm_from_hanging_deg": 0.0, "arm_swing_deg": np.inf}
    for side in ("left", "right"):
        knee, ankle, ball = (seen.joint(bones[f"{part}_{side}"]) for part in ("shin", "foot", "toe"))
        figures["ankle_range_deg"] = min(figures["ankle_range_deg"], float(np.ptp(_angle(ankle - knee, ball - ankle))))
        near = ball[:, 2] <= ball[:, 2].min() + BALL_BAND
        edges = np.flatnonzero(np.diff(np.r_[0, near.astype(int), 0]))
        for start, stop in zip(edges[::2], edges[1::2]):
            travel = np.linalg.norm(ball[start:stop, :2] - ball[start, :2], axis=1).max()
            figures["ball_drift_m"] = max(figures["ball_drift_m"], float(travel))
        arm = seen.joint(bones[f"forearm_{side}"]) - seen.joint(bones[f"upper_arm_{side}"])
        down = _angle(arm, np.tile(-seen.up, (len(arm), 1)))
        fore_aft = np.degrees(np.arctan2(arm @ forward, -(arm @ seen.up)))
        figures["arm_from_hanging_deg"] = max(figures["arm_from_hanging_deg"], float(down.max()))
        figures["arm_swing_deg"] = min(figures["arm_swing_deg"], float(np.ptp(fore_aft)))
    figures["lowest_m"] = float(seen.lowest.min())
    return figures


def _check(figures: dict[str, float]) -> None:
    assert figures["ankle_range_deg"] >= ANKLE_RANGE_DEG, figures
    assert figures["ball_drift_m"] <= BALL_DRIFT, figures
    assert LOWEST[0] <= figures["lowest_m"] <= LOWEST[1], figures
    assert figures["arm_from_hanging_deg"] <= ARM_FROM_HANGING_DEG, figures
    assert figures["arm_swing_deg"] >= ARM_SWING_DEG, figures


# --- the feet measured on the character ------------------------------------------------------------


@pytest.mark.parametrize("source, ankle, ball_height, heel, tip, sole", [
    (CHILD, 0.0665, 0.0130, 0.0500, 0.1379, 0.1000),  # fixtures/rigs/README.md, measured in Blender
    (STOCKY_USDA, 0.0809, 0.0159, 0.0650, 0.1680, 0.0),
])
def test_the_feet_are_the_characters_own(source, ankle, ball_height, heel, tip, sole):
    """Ankle, ball, heel and toe tip from the rig and its skinned mesh, as the README's Blender figures: to
    1 mm for the child; the stocky's heel and tip the README gives along its foot, toed out 10 degrees,
    gaitexport along the walk, where the boxes' rear and front corners reach up to 7 mm farther."""
    target, warnings = load_target(source)
    assert warnings == []
    reach = 0.007 if source == STOCKY_USDA else 0.001
    for side in ("left", "right"):
        foot = target.feet[side]
        assert foot.height == pytest.approx(ankle, abs=1e-3) and foot.ball_height == pytest.approx(ball_height, abs=1e-3)
        assert -1e-3 <= -foot.heel[0] - heel * np.cos(np.radians(10.0 if reach > 0.001 else 0.0)) <= reach
        assert abs(foot.ball[0] + foot.toes[0] - tip) <= reach
        assert target.character["bind_sole_height_cm"][side] == pytest.approx(sole / 0.01, abs=0.1)


# --- what the readers see ------------------------------------------------------------------------------


@pytest.mark.parametrize("source, written, bones", [
    (CHILD, "glb", "child"), (CHILD, "usda", "child"),            # its own format, and the glTF character as UsdSkel
    (STOCKY_USDA, "usda", "stocky"), (STOCKY_USDA, "glb", "stocky"),  # its own, and the UsdSkel character as a glTF skin
    (STOCKY_GLB, "glb", "stocky"),
])
def test_the_character_walks_on_the_ground_with_its_feet_and_arms(source, written, bones):
    done, paths = _written(source, ("usda", "glb"))
    figures = _figures(_seen(paths[written]), BONES[bones])
    _check(figures)
    # the report's feet are the character's, read back from its files: the same lowest vertex
    assert done.feet["lowest_vertex_mm"] == pytest.approx(figures["lowest_m"] / 1e-3, abs=0.5)


def test_a_glb_character_as_usda_holds_all_its_joints_and_skinned_meshes():
    """The default formats (usda, glb) of a glb character: the .usda is a UsdSkel character with the glb's 159
    joints, its skinned mesh bound to them, the walk as the skeleton's animation, a ground, the record on its
    root; USD's validators find nothing."""
    import pygltflib
    from pxr import Usd, UsdSkel, UsdValidation

    _, paths = _written(CHILD, ("usda", "glb"))
    stage = Usd.Stage.Open(str(paths["usda"]))
    errors = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)
    assert errors == []
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton"))
    joints = [str(j).rsplit("/", 1)[-1] for j in skeleton.GetJointsAttr().Get()]
    source = pygltflib.GLTF2().load(str(CHILD))
    assert joints == [_key(source.nodes[j].name) for j in source.skins[0].joints] and len(joints) == 159
    meshes = [p for p in stage.Traverse() if p.HasAPI(UsdSkel.BindingAPI) and p.GetTypeName() == "Mesh"]
    assert [m.GetName() for m in meshes] == ["Body"]
    assert UsdSkel.BindingAPI(meshes[0]).GetSkeletonRel().GetTargets() == [skeleton.GetPath()]
    assert len(meshes[0].GetAttribute("points").Get()) == 1452
    animation = UsdSkel.BindingAPI(skeleton.GetPrim()).GetAnimationSourceRel().GetTargets()
    assert stage.GetPrimAtPath(animation[0]).IsA(UsdSkel.Animation)
    assert stage.GetPrimAtPath("/Walk/Ground") and stage.GetDefaultPrim().GetPath() == "/Character"
    record = json.loads(stage.GetDefaultPrim().GetAttribute("gaitexport:record").Get())
    assert record["character"]["roles"]["foot_left"] == "foot_l"


def test_the_record_is_on_the_skeletons_root_and_the_ground_in_the_glb():
    import pygltflib

    _, paths = _written(CHILD, ("usda", "glb"))
    gltf = pygltflib.GLTF2().load(str(paths["glb"]))
    holders = [n.name for n in gltf.nodes if isinstance(n.extras, dict) and "gaitexport:record" in n.extras]
    assert holders == ["Child"]  # the armature's node, the root above the skin's joints (not nose.004)
    assert [n.name for n in gltf.nodes].count("Ground") == 1


def test_with_arms_none_the_arms_keep_the_bind_pose():
    _, paths = _written(CHILD, ("glb",), arms="none")
    seen = _seen(paths["glb"])
    bones = BONES["child"]
    arm = seen.joint(bones["forearm_left"]) - seen.joint(bones["upper_arm_left"])
    assert _angle(arm, np.tile([0.0, 0.0, -1.0], (len(arm), 1))).min() > 50.0  # the bind pose's 62 degrees, and the pelvis's sway


def _validator_dir() -> Path | None:
    for candidate in (os.environ.get("GLTF_VALIDATOR_DIR"), ROOT / ".ci" / "node" / "node_modules"):
        if candidate and (Path(candidate) / "gltf-validator").is_dir():
            return Path(candidate)
    return None


def test_a_usd_character_as_glb_is_a_valid_skin():
    if _validator_dir() is None or shutil.which("node") is None:
        pytest.skip("the Khronos glTF-Validator (npm gltf-validator) is not installed: bash .ci/run installs it")
    _, paths = _written(STOCKY_USDA, ("usda", "glb"))
    done = subprocess.run(["node", str(ROOT / "tests" / "gltf_validate.js"), str(paths["glb"])], capture_output=True,
                          text=True, env={**os.environ, "NODE_PATH": str(_validator_dir())}, timeout=120)
    report = json.loads(done.stdout)
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"][:5]


def test_the_main_command_reports_the_character(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    assert main([str(CHILD), "--step", "45", "--spacing", "8", "-o", str(tmp_path / "child"), "--format", "glb"], out, err) == 0
    text = out.getvalue()
    assert "its soles stand 10.00 / 10.00 cm above the ground in its bind pose: the walk puts them on the ground" in text
    assert "upper arms upperarm_l/upperarm_r" in text and "trunk spine_01" in text
    assert "lowest vertex of the character's skinned meshes" in text and err.getvalue() == ""
    out, err = io.StringIO(), io.StringIO()
    assert main([str(CHILD), "-o", str(tmp_path / "model"), "--format", "osim,c3d"], out, err) == 0
    assert "the .osim (osim) is OpenSim's Gait2392 scaled to the character's legs" in err.getvalue()


# --- Blender -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("source, written, bones", [(CHILD, "glb", "child"), (STOCKY_USDA, "glb", "stocky"),
                                                    (STOCKY_USDA, "usda", "stocky")])
def test_blender_sees_the_character_walk_on_the_ground(source, written, bones):
    """Blender 5's own importers evaluate the written file: the bones' heads and the deformed meshes at
    every frame of the walk's action."""
    bpy = pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    from blender_rig_figures import figures

    _, paths = _written(source, ("usda", "glb"))
    names = BONES[bones]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    figures(paths[written], list(names.values()), frames=[0])  # imported once: the walk's action gives its frames
    ranges = [action.frame_range for action in bpy.data.actions]
    first, last = int(min(r[0] for r in ranges)), int(max(r[1] for r in ranges))
    seen = figures(paths[written], list(names.values()), frames=range(first, last + 1))
    _check(_figures(Seen({name: seen["heads"][name] for name in names.values()}, seen["lowest_z"]), names))
