"""Rigged characters (gaitexport.targets.character, gaitexport.export.character): the Blender 5.0.1 Rigify
meta-rig of ../shared/data/rigs (glb and usda from Blender's own exporters, and the glb under
Mixamo names), and rigs made from it here (Unreal names at 0.7x, nameless bones found by topology).

The written files are evaluated independently: glTF node TRS and animation samplers decoded with
pygltflib and composed here; USD through UsdSkel's own skeleton query.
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
from gaitexport.errors import SkeletonError
from gaitexport.targets.character import rig_target

from reports import printed_cm

ROOT = Path(__file__).resolve().parents[1]
RIGS = Path(__file__).resolve().parents[2] / "shared" / "data" / "rigs"
pytestmark = pytest.mark.skipif(not RIGS.is_dir(), reason=f"the rigged characters are not at {RIGS}")
BLENDER_GLB, BLENDER_USDA, MIXAMO_GLB = (RIGS / n for n in (
    "blender_human_metarig.glb", "blender_human_metarig.usda", "blender_human_mixamo_names.glb"))
FEMUR, TIBIA, SPACING = 0.5364, 0.4542, 0.1960
"""The rig's bind-pose joint centres (data/README.md), metres."""
LENGTH_TOL = 0.002
ANKLE_TOL = 0.001
UNREAL = {"spine": "pelvis", "thigh.L": "thigh_l", "shin.L": "calf_l", "foot.L": "foot_l", "toe.L": "ball_l",
          "thigh.R": "thigh_r", "shin.R": "calf_r", "foot.R": "foot_r", "toe.R": "ball_r"}


@lru_cache(maxsize=None)
def _walk(path: str):
    from gaitexport.database.document import load_database
    from gaitexport.method.hypotheses import Hypotheses
    from gaitexport.pipeline import generate, record_of

    database = load_database()
    target, _ = rig_target(path)
    scale = target.skeleton.leg_length / (FEMUR + TIBIA)  # the hypotheses scaled with the character
    walk = generate(database, target, Hypotheses(step=0.60 * scale, spacing=0.10 * scale))
    return walk, record_of(walk, database)


def _write(path: Path, folder: Path, suffix: str) -> tuple[object, Path]:
    from gaitexport.export import FORMATS

    walk, record = _walk(str(path))
    written = FORMATS[suffix].write(walk, record, folder / f"walk.{suffix}")
    return walk, written[0]


# --- independent glTF evaluation ---------------------------------------------------------------


def _gltf(path: Path):
    import pygltflib

    return pygltflib.GLTF2().load(str(path))


def _accessor(gltf, index: int) -> np.ndarray:
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    data = gltf.binary_blob() if gltf.buffers[0].uri is None else gltf.get_data_from_buffer_uri(gltf.buffers[0].uri)
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    start = view.byteOffset + (accessor.byteOffset or 0)
    return np.frombuffer(data, np.float32, accessor.count * width, start).reshape(accessor.count, width)


def _trs(translation, rotation, scale) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(rotation if rotation is not None else [0, 0, 0, 1]).as_matrix() * (
        scale if scale is not None else [1, 1, 1])
    matrix[:3, 3] = translation if translation is not None else [0, 0, 0]
    return matrix


def _gltf_worlds(gltf, frame: int | None) -> np.ndarray:
    """(n_nodes, 4, 4) world transforms at an animation frame of "Walk" (None: the rest pose)."""
    trs = {i: [n.translation, n.rotation, n.scale] for i, n in enumerate(gltf.nodes)}
    if frame is not None:
        walk = next(a for a in gltf.animations if a.name == "Walk")
        for channel in walk.channels:
            sampler = walk.samplers[channel.sampler]
            if sampler.interpolation != "LINEAR":
                continue
            value = _accessor(gltf, sampler.output)[frame].astype(float)
            trs[channel.target.node][{"translation": 0, "rotation": 1, "scale": 2}[channel.target.path]] = value
    parents = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    worlds: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in worlds:
            local = np.array(gltf.nodes[i].matrix).reshape(4, 4).T if gltf.nodes[i].matrix else _trs(*trs[i])
            worlds[i] = local if i not in parents else world(parents[i]) @ local
        return worlds[i]

    return np.array([world(i) for i in range(len(gltf.nodes))])


def _node(gltf, name: str) -> int:
    return next(i for i, n in enumerate(gltf.nodes) if n.name == name)


def _internal_axes(hip_left: np.ndarray, hip_right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(3, 3) rows: the character's forward, left, up (left from the right hip to the left one)."""
    left = hip_left - hip_right
    left = left - up * (left @ up)
    left /= np.linalg.norm(left)
    return np.stack([np.cross(left, up), left, up])


def _check_legs(walk, positions: dict[str, np.ndarray], axes: np.ndarray) -> None:
    """The rig's ankles (relative to its hips' mid-point, in its forward/left/up axes) on the generated
    poulaine within 1 mm at every frame; its hips on the walk's root; its knees bent forward."""
    centre = 0.5 * (positions["hip_left"] + positions["hip_right"])
    chain = walk.chain  # the solved ankles: the poulaines with the stance ankle planted (gaitexport.method.feet)
    target_left, target_right = chain.ankle_left, chain.ankle_right
    for side, target in (("left", target_left), ("right", target_right)):
        relative = (positions[f"ankle_{side}"] - centre) @ axes.T
        assert np.abs(relative - target).max() < ANKLE_TOL, np.abs(relative - target).max()
        femur = positions[f"knee_{side}"] - positions[f"hip_{side}"]
        tibia = positions[f"ankle_{side}"] - positions[f"knee_{side}"]
        hinge = np.cross(femur, tibia) @ axes[1]
        knee = walk.angles[:, 6 if side == "right" else 10]
        bent = knee < np.radians(-5)
        assert bent.sum() > len(knee) / 2 and (hinge[bent] > 0).all()  # flexed: the knee ahead of the leg
    travel = (centre - centre[0]) @ axes.T
    assert np.abs(travel - (walk.root - walk.root[0])).max() < ANKLE_TOL


def _gltf_leg_positions(gltf, names: dict[str, str], frames: int) -> dict[str, np.ndarray]:
    nodes = {role: _node(gltf, name) for role, name in names.items()}
    worlds = [_gltf_worlds(gltf, k) for k in range(frames)]
    return {role: np.array([w[node][:3, 3] for w in worlds]) for role, node in nodes.items()}


def _names(convention: dict[str, str]) -> dict[str, str]:
    return {f"{joint}_{side}": convention[f"{bone}.{side[0].upper()}"] for side in ("left", "right")
            for joint, bone in (("hip", "thigh"), ("knee", "shin"), ("ankle", "foot"))}


BLENDER = {name: name for name in UNREAL}
MIXAMO = {"thigh.L": "mixamorig:LeftUpLeg", "shin.L": "mixamorig:LeftLeg", "foot.L": "mixamorig:LeftFoot",
          "thigh.R": "mixamorig:RightUpLeg", "shin.R": "mixamorig:RightLeg", "foot.R": "mixamorig:RightFoot",
          "toe.L": "mixamorig:LeftToeBase", "toe.R": "mixamorig:RightToeBase"}


# --- reading ------------------------------------------------------------------------------------


@pytest.mark.parametrize("path, how", [(BLENDER_GLB, "Blender/Rigify names"), (BLENDER_USDA, "Blender/Rigify names"),
                                       (MIXAMO_GLB, "Mixamo names")])
def test_lengths_are_the_bind_pose_joint_centres(path, how):
    target, _ = rig_target(path)
    s = target.skeleton
    assert max(abs(v - FEMUR) for v in (s.femur_left, s.femur_right)) < LENGTH_TOL
    assert max(abs(v - TIBIA) for v in (s.tibia_left, s.tibia_right)) < LENGTH_TOL
    assert abs(s.hip_spacing - SPACING) < LENGTH_TOL
    assert target.rig.how == how and how in target.notes
    # the bind pose's knees are bent 10 deg: the rest stance is the bind pose's, not the default
    assert np.degrees(s.rest_knee) == pytest.approx(-10.0, abs=0.5) and not target.defaults


def test_measure_reports_what_it_found_in_the_rig():
    out, err = io.StringIO(), io.StringIO()
    assert main(["measure", str(MIXAMO_GLB)], out, err) == 0, err.getvalue()
    text = out.getvalue()
    assert "Mixamo names" in text and "mixamorig:LeftUpLeg" in text and "mixamorig:Hips" in text
    assert (printed_cm(text, "femur left"), printed_cm(text, "hip spacing")) == pytest.approx((53.64, 19.60), abs=0.01)


def _edited_glb(source: Path, folder: Path, rename: dict[str, str], scale: float = 1.0) -> Path:
    """The Blender glb with nodes renamed and the whole character scaled (nodes, meshes, bind matrices)."""
    gltf = _gltf(source)
    blob = bytearray(gltf.binary_blob())
    for node in gltf.nodes:
        node.name = rename.get(node.name, node.name)
        if node.translation:
            node.translation = [scale * v for v in node.translation]
    skin = gltf.skins[0]
    views = {skin.inverseBindMatrices: (4, 16, [12, 13, 14])}
    views.update({p.attributes.POSITION: (4, 3, [0, 1, 2]) for m in gltf.meshes for p in m.primitives})
    for index, (_, width, columns) in views.items():
        accessor = gltf.accessors[index]
        start = gltf.bufferViews[accessor.bufferView].byteOffset + (accessor.byteOffset or 0)
        values = np.frombuffer(bytes(blob), np.float32, accessor.count * width, start).reshape(-1, width).copy()
        values[:, columns] *= scale
        blob[start:start + values.nbytes] = values.tobytes()
        if accessor.min:
            accessor.min = [v * scale if k in columns else v for k, v in enumerate(accessor.min)]
            accessor.max = [v * scale if k in columns else v for k, v in enumerate(accessor.max)]
    gltf.set_binary_blob(bytes(blob))
    path = folder / "edited.glb"
    gltf.save_binary(str(path))
    return path


def test_an_unreal_named_rig_at_another_scale(tmp_path):
    path = _edited_glb(BLENDER_GLB, tmp_path, UNREAL, 0.7)
    target, _ = rig_target(path)
    s = target.skeleton
    assert target.rig.how == "Unreal names"
    assert abs(s.femur_left - 0.7 * FEMUR) < LENGTH_TOL and abs(s.tibia_right - 0.7 * TIBIA) < LENGTH_TOL
    assert abs(s.hip_spacing - 0.7 * SPACING) < LENGTH_TOL
    walk, written = _write(path, tmp_path, "glb")
    gltf = _gltf(written)
    positions = _gltf_leg_positions(gltf, _names(UNREAL), len(walk.time))
    rest = _gltf_worlds(gltf, None)
    axes = _internal_axes(rest[_node(gltf, "thigh_l")][:3, 3], rest[_node(gltf, "thigh_r")][:3, 3], np.array([0, 1.0, 0]))
    _check_legs(walk, positions, axes)


def test_nameless_legs_are_found_by_topology_and_by_a_joint_map(tmp_path):
    nameless = {name: f"Bone.{k:03d}" for k, name in enumerate(UNREAL)}
    path = _edited_glb(BLENDER_GLB, tmp_path, nameless)
    target, _ = rig_target(path)
    assert target.rig.how.startswith("topology")
    assert [target.rig.names[target.rig.roles[r]] for r in ("thigh_left", "shin_left", "foot_left", "thigh_right")] == \
        [nameless["thigh.L"], nameless["shin.L"], nameless["foot.L"], nameless["thigh.R"]]
    assert abs(target.skeleton.femur_left - FEMUR) < LENGTH_TOL and abs(target.skeleton.hip_spacing - SPACING) < LENGTH_TOL
    joints = tmp_path / "joints.json"
    joints.write_text(json.dumps({f"{part}_{side}": nameless[f"{bone}.{side[0].upper()}"] for side in ("left", "right")
                                  for part, bone in (("thigh", "thigh"), ("shin", "shin"), ("foot", "foot"))}))
    mapped, _ = rig_target(path, joints)
    assert mapped.rig.how == f"--joints {joints.name}"  # the map's name, never its folder (it goes into the assets)
    assert all(mapped.rig.roles[r] == target.rig.roles[r] for r in ("thigh_left", "shin_left", "foot_left", "foot_right"))
    assert mapped.rig.names[mapped.rig.roles["pelvis"]] == nameless["spine"]


def test_a_rig_without_legs_is_one_line_naming_its_joints(tmp_path):
    document = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
                "nodes": [{"name": "root", "children": [1]}, {"name": "spine", "translation": [0, 1, 0], "children": [2]},
                          {"name": "head", "translation": [0, 0.5, 0]}],
                "skins": [{"joints": [0, 1, 2]}]}
    path = tmp_path / "tower.gltf"
    path.write_text(json.dumps(document))
    out, err = io.StringIO(), io.StringIO()
    assert main(["measure", str(path)], out, err) == 2
    line = err.getvalue().strip()
    assert "\n" not in line and "no legs recognised among the 3 joints (root, spine, head)" in line and "--joints" in line
    joints = tmp_path / "bad.json"
    joints.write_text(json.dumps({"thigh_left": "spine", "knee": "head"}))
    with pytest.raises(SkeletonError, match="/knee: is not a role"):
        rig_target(path, joints)


# --- writing ------------------------------------------------------------------------------------


@pytest.mark.parametrize("path, names", [(BLENDER_GLB, BLENDER), (MIXAMO_GLB, {**BLENDER, **MIXAMO})])
@pytest.mark.parametrize("suffix", ["glb", "gltf"])
def test_gltf_character_written_back_with_its_ankles_on_the_poulaine(tmp_path, path, names, suffix):
    walk, written = _write(path, tmp_path, suffix)
    before, after = _gltf(path), _gltf(written)
    joints = [before.nodes[j].name for j in before.skins[0].joints]
    assert [after.nodes[j].name for j in after.skins[0].joints] == joints and len(joints) == 159
    assert [n.name for n in after.nodes[:len(before.nodes)]] == [n.name for n in before.nodes]
    assert [n.children for n in after.nodes[:len(before.nodes)]] == [n.children for n in before.nodes]
    assert np.array_equal(_accessor(after, after.skins[0].inverseBindMatrices),
                          _accessor(before, before.skins[0].inverseBindMatrices))
    assert np.array_equal(_accessor(after, 0), _accessor(before, 0))  # the body's vertices
    # the pelvis, legs, feet, toes, trunk and arms move: every other joint keeps its rest transform (the Rigify
    # names of the arms and toes found beside the Mixamo names of the legs)
    animation = next(a for a in after.animations if a.name == "Walk")
    moved = {after.nodes[c.target.node].name for c in animation.channels if c.target.node in after.skins[0].joints}
    pelvis = "spine" if path == BLENDER_GLB else "mixamorig:Hips"
    legs = {names[f"{bone}.{s}"] for bone in ("thigh", "shin", "foot", "toe") for s in "LR"}
    assert moved == {pelvis, "spine.001"} | legs | {f"{bone}.{s}" for bone in ("upper_arm", "forearm") for s in "LR"}
    positions = _gltf_leg_positions(after, _names(names), len(walk.time))
    rest = _gltf_worlds(before, None)
    axes = _internal_axes(rest[_node(before, names["thigh.L"])][:3, 3], rest[_node(before, names["thigh.R"])][:3, 3],
                          np.array([0, 1.0, 0]))
    assert axes[0] @ [0, 0, 1] > 0.99  # Blender's character faces glTF's +Z
    _check_legs(walk, positions, axes)
    # the record rides along
    from gaitexport.export import read_record

    record, angles = read_record(written)
    assert record == _walk(str(path))[1] and np.allclose(angles, walk.angles)


def _validator_dir() -> Path | None:
    for candidate in (os.environ.get("GLTF_VALIDATOR_DIR"), ROOT / ".ci" / "node" / "node_modules"):
        if candidate and (Path(candidate) / "gltf-validator").is_dir():
            return Path(candidate)
    return None


def _validate(path: Path) -> dict:
    run = subprocess.run(["node", str(ROOT / "tests" / "gltf_validate.js"), str(path)], capture_output=True, text=True,
                         env={**os.environ, "NODE_PATH": str(_validator_dir())}, timeout=120)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.mark.parametrize("suffix", ["glb", "gltf"])
def test_khronos_validator_adds_no_error_or_warning_to_the_input(tmp_path, suffix):
    if _validator_dir() is None or shutil.which("node") is None:
        pytest.skip("the Khronos glTF-Validator (npm gltf-validator) is not installed: bash .ci/run installs it")
    _, written = _write(BLENDER_GLB, tmp_path, suffix)
    before, after = _validate(BLENDER_GLB), _validate(written)
    assert after["numErrors"] == before["numErrors"] == 0
    warnings = sorted(m["code"] for m in after["messages"] if m["severity"] == 1)
    assert warnings == sorted(m["code"] for m in before["messages"] if m["severity"] == 1)  # NODE_SKINNED_MESH_NON_ROOT


@pytest.mark.parametrize("suffix", ["usda", "usdc"])
def test_usd_character_written_back_with_its_ankles_on_the_poulaine(tmp_path, suffix):
    from pxr import Usd, UsdSkel, UsdValidation

    walk, written = _write(BLENDER_USDA, tmp_path, suffix)
    stage = Usd.Stage.Open(str(written))
    errors = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)
    assert errors == []
    original = Usd.Stage.Open(str(BLENDER_USDA))
    skeleton, before = (UsdSkel.Skeleton(s.GetPrimAtPath("/root/rig/metarig")) for s in (stage, original))
    assert list(skeleton.GetJointsAttr().Get()) == list(before.GetJointsAttr().Get())
    assert skeleton.GetBindTransformsAttr().Get() == before.GetBindTransformsAttr().Get()
    mesh, mesh_before = (s.GetPrimAtPath("/root/rig/body/Cylinder") for s in (stage, original))
    assert mesh.GetAttribute("points").Get() == mesh_before.GetAttribute("points").Get()
    query = UsdSkel.Cache().GetSkelQuery(skeleton)
    joints = [str(j).rsplit("/", 1)[-1] for j in skeleton.GetJointsAttr().Get()]
    index = {role: joints.index(name.replace(".", "_")) for role, name in _names(BLENDER).items()}
    frames = [np.array([np.array(m).T for m in query.ComputeJointSkelTransforms(Usd.TimeCode(k))])
              for k in range(len(walk.time))]
    assert all(len(f) == len(joints) for f in frames)
    positions = {role: np.array([f[j][:3, 3] for f in frames]) for role, j in index.items()}
    bind = np.array([np.array(m).T for m in before.GetBindTransformsAttr().Get()])
    axes = _internal_axes(bind[index["hip_left"]][:3, 3], bind[index["hip_right"]][:3, 3], np.array([0, 0, 1.0]))
    assert axes[0] @ [0, -1, 0] > 0.99  # Blender's character faces -Y
    _check_legs(walk, positions, axes)
    # the joints that do not move ride rigidly on those that do: the neck on the trunk, a hand on its forearm
    for rider, carrier in (("spine_004", "spine_001"), ("hand_L", "forearm_L")):
        rider, carrier = joints.index(rider), joints.index(carrier)
        relative = [np.linalg.inv(f[carrier]) @ f[rider] for f in frames]
        assert np.abs(np.array(relative) - np.linalg.inv(bind[carrier]) @ bind[rider]).max() < 1e-4
    from gaitexport.export import read_record

    record, angles = read_record(written)
    assert record == _walk(str(BLENDER_USDA))[1] and np.allclose(angles, walk.angles)


def test_the_main_command_writes_the_character(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    code = main([str(BLENDER_GLB), "--step", "60", "--spacing", "10", "-o", str(tmp_path / "walk"), "--format", "glb"],
                out, err)
    assert code == 0, err.getvalue()
    gltf = _gltf(tmp_path / "walk.glb")
    assert len(gltf.skins[0].joints) == 159 and any(a.name == "Walk" for a in gltf.animations)


def test_blender_imports_the_character_with_the_legs_moving(tmp_path):
    bpy = pytest.importorskip("bpy", reason="Blender's Python module (bpy) is not installed")
    _, glb = _write(BLENDER_GLB, tmp_path, "glb")
    _, usda = _write(BLENDER_USDA, tmp_path, "usda")
    for path, importer in ((glb, bpy.ops.import_scene.gltf), (usda, bpy.ops.wm.usd_import)):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        importer(filepath=str(path))
        armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
        scene = bpy.context.scene
        heads, in_trunk, in_hips = {}, {}, {}
        names = [b.name for b in armature.pose.bones]
        foot = next(n for n in names if n.startswith("foot") and n.endswith("L"))
        hand = next(n for n in names if n.startswith("hand") and n.endswith("L"))
        spine, trunk, neck = "spine", next(n for n in names if n in ("spine.001", "spine_001")), \
            next(n for n in names if n in ("spine.004", "spine_004"))

        def held(carrier: str, bone: str, bones=armature.pose.bones) -> np.ndarray:
            pose = np.array(bones[carrier].matrix)
            return (np.linalg.inv(pose) @ np.r_[np.array(bones[bone].head), 1.0])[:3]

        for frame in (0, 6, 12):
            scene.frame_set(frame)
            heads[frame] = {b.name: np.array(armature.matrix_world @ b.head) for b in armature.pose.bones}
            in_trunk[frame], in_hips[frame] = held(trunk, neck), held(spine, hand)
        assert np.linalg.norm((heads[6][foot] - heads[6][spine]) - (heads[0][foot] - heads[0][spine])) > 0.05
        assert np.linalg.norm(in_trunk[6] - in_trunk[0]) < 0.002  # the neck rides on the trunk
        assert np.linalg.norm(in_hips[6] - in_hips[0]) > 0.02  # the arms swing: the hand moves against the hips
