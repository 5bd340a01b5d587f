"""Assets: USD (validators, AnimQuery, USD's transforms vs FK), glTF (Khronos validator, decoded
accessors), .mot round trip, the archived record, determinism, atomic writes."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture.mot import read_mot
from gaitexport.database.document import load_database
from gaitexport.export import read_record, write_assets
from gaitexport.export.gltf import TO_GLTF
from gaitexport.export.rig import JOINTS
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.model.chain import DOF_NAMES
from gaitexport.model.rotations import axis_rotation
from gaitexport.pipeline import RunSettings, generate, record_of
from gaitexport.targets.bones import measure_files

from paths import FIXTURES

ROOT = Path(__file__).resolve().parents[1]
DATABASE = load_database()


@pytest.fixture(scope="module")
def lucy_walk():
    target, _ = measure_files(FIXTURES / "lucy.glb")
    walk = generate(DATABASE, target, Hypotheses(step=0.35, spacing=0.04), RunSettings(cycles=2))
    return walk, record_of(walk, DATABASE)


@pytest.fixture(scope="module")
def assets(lucy_walk, tmp_path_factory):
    walk, record = lucy_walk
    folder = tmp_path_factory.mktemp("assets")
    paths = write_assets(walk, record, folder / "lucy", ["usda", "usdc", "usdz", "glb", "gltf", "mot", "csv", "png"])
    return {p.name: p for p in paths}


@pytest.mark.parametrize("name", ["lucy.usda", "lucy.usdc", "lucy.usdz"])
def test_usd_passes_every_registered_validator(assets, name):
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(str(assets[name]))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert [e.GetMessage() for e in errors] == []


def test_usd_stage_metadata(assets, lucy_walk):
    from pxr import Usd, UsdGeom

    walk, _ = lucy_walk
    stage = Usd.Stage.Open(str(assets["lucy.usda"]))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 24.0
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == len(walk.time) - 1
    assert stage.GetDefaultPrim().GetPath() == "/Walk"


def test_usd_anim_query_and_ankles_match_forward_kinematics(assets, lucy_walk):
    from pxr import Usd, UsdSkel

    walk, _ = lucy_walk
    stage = Usd.Stage.Open(str(assets["lucy.usdc"]))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Skeleton")))
    chain = walk.chain
    rotations = {side: axis_rotation(np.array([0.0, -1.0, 0.0]), walk.placement.pitch[:, column])  # the planned feet
                 for column, side in enumerate(("left", "right"))}
    for frame in range(len(walk.time)):
        assert len(query.GetAnimQuery().ComputeJointLocalTransforms(frame)) == len(JOINTS) == 13
        transforms = query.ComputeJointSkelTransforms(frame)
        for side, letter in (("left", "L"), ("right", "R")):
            ankle = walk.root[frame] + getattr(chain, f"ankle_{side}")[frame]
            ball = ankle + rotations[side][frame] @ walk.feet[side].ball
            np.testing.assert_allclose(np.array(transforms[JOINTS.index(f"Pelvis/Hip{letter}/Knee{letter}/Ankle{letter}")]
                                                .ExtractTranslation()), ankle, atol=1e-5)
            np.testing.assert_allclose(np.array(transforms[JOINTS.index(f"Pelvis/Hip{letter}/Knee{letter}/Ankle{letter}/"
                                                                        f"Ball{letter}")].ExtractTranslation()), ball, atol=1e-5)


def test_usd_poulaines_hermite_and_bezier_are_the_model(assets, lucy_walk):
    from pxr import Usd

    walk, _ = lucy_walk
    stage = Usd.Stage.Open(str(assets["lucy.usda"]))
    hermite = stage.GetPrimAtPath("/Walk/Poulaines/LeftHermite")
    points = np.array(hermite.GetAttribute("points").Get())
    tangents = np.array(hermite.GetAttribute("tangents").Get())
    controls = walk.retargeted.loop_left.segment_controls()
    np.testing.assert_allclose(points, controls[:, [0, 2]].reshape(-1, 3), atol=1e-6)
    np.testing.assert_allclose(tangents, controls[:, [1, 3]].reshape(-1, 3), atol=1e-6)
    bezier = np.array(stage.GetPrimAtPath("/Walk/Poulaines/LeftBezier").GetAttribute("points").Get())
    u = 0.37  # a point of segment 2 evaluated in Bezier form equals the Hermite model
    b0, b1, b2, b3 = bezier[3:7]
    value = (1 - u) ** 3 * b0 + 3 * (1 - u) ** 2 * u * b1 + 3 * (1 - u) * u**2 * b2 + u**3 * b3
    phase = walk.retargeted.loop_left.bounds[1] + u * np.diff(walk.retargeted.loop_left.bounds)[1]
    np.testing.assert_allclose(value, walk.retargeted.loop_left.evaluate(np.array([phase]))[0], atol=1e-6)


def test_usd_record_as_attributes_and_layer_data(assets, lucy_walk):
    from pxr import Usd

    _, record = lucy_walk
    stage = Usd.Stage.Open(str(assets["lucy.usda"]))
    prim = stage.GetDefaultPrim()
    assert prim.GetAttribute("gaitexport:step_cm").Get() == pytest.approx(35.0)
    assert prim.GetAttribute("gaitexport:database_id").Get() == DATABASE.id
    assert json.loads(stage.GetRootLayer().customLayerData["gaitexport:record"]) == record


def _validator_dir() -> Path | None:
    for candidate in (os.environ.get("GLTF_VALIDATOR_DIR"), ROOT / ".ci" / "node" / "node_modules"):
        if candidate and (Path(candidate) / "gltf-validator").is_dir():
            return Path(candidate)
    return None


@pytest.mark.parametrize("name", ["lucy.glb", "lucy.gltf"])
def test_gltf_khronos_validator_zero_errors_zero_warnings(assets, name):
    modules = _validator_dir()
    if modules is None or shutil.which("node") is None:
        pytest.skip("the Khronos glTF-Validator (npm gltf-validator) is not installed: bash .ci/run installs it")
    run = subprocess.run(["node", str(ROOT / "tests" / "gltf_validate.js"), str(assets[name])], capture_output=True,
                         text=True, env={**os.environ, "NODE_PATH": str(modules)}, timeout=120)
    assert run.returncode == 0, run.stderr
    issues = json.loads(run.stdout)
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"]


def _accessor(gltf, index: int) -> np.ndarray:
    import pygltflib

    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    data = gltf.binary_blob()
    dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_SHORT: np.uint16}[accessor.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    return np.frombuffer(data[view.byteOffset:view.byteOffset + view.byteLength], dtype).reshape(accessor.count, width)


def test_gltf_accessors_decode_to_the_solvers_values(assets, lucy_walk):
    import pygltflib
    from scipy.spatial.transform import Rotation

    from gaitexport.export.rig import joint_local_transforms

    walk, record = lucy_walk
    gltf = pygltflib.GLTF2().load(str(assets["lucy.glb"]))
    animation = gltf.animations[0]
    _, rotations = joint_local_transforms(walk)
    knee = next(i for i, n in enumerate(gltf.nodes) if n.name == "KneeL")
    channel = next(c for c in animation.channels if c.target.node == knee and c.target.path == "rotation")
    sampler = animation.samplers[channel.sampler]
    times = _accessor(gltf, sampler.input)[:, 0]
    quaternions = _accessor(gltf, sampler.output)
    np.testing.assert_allclose(times, walk.time, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-6)
    expected = Rotation.from_matrix(TO_GLTF @ rotations[:, 2] @ TO_GLTF.T)
    angle = (Rotation.from_quat(quaternions.astype(float)).inv() * expected).magnitude()
    assert angle.max() < 1e-5  # radians, q and -q alike
    root = next(c for c in animation.channels if c.target.node == 1 and c.target.path == "translation")
    np.testing.assert_allclose(_accessor(gltf, animation.samplers[root.sampler].output), walk.root @ TO_GLTF.T, atol=1e-5)
    assert json.loads(gltf.nodes[0].extras["gaitexport:record"]) == record
    assert gltf.nodes[0].extras["gaitexport"]["step_cm"] == pytest.approx(35.0)
    skin = gltf.skins[0]
    bones = next(i for i, n in enumerate(gltf.nodes) if n.skin is not None)
    assert bones in gltf.scenes[0].nodes and skin.skeleton == skin.joints[0]


def test_mot_round_trip(assets, lucy_walk):
    walk, _ = lucy_walk
    time, columns, name = read_mot(assets["lucy.mot"])
    assert name == "lucy"
    np.testing.assert_allclose(time, walk.time, atol=1e-8)
    for index, dof in enumerate(DOF_NAMES):
        np.testing.assert_allclose(columns[dof], walk.angles[:, index], atol=1e-7)  # read back in radians
    header = assets["lucy.mot"].read_text().splitlines()[:6]
    assert header[1:] == ["version=1", f"nRows={len(walk.time)}", "nColumns=28", "inDegrees=yes", "endheader"]
    for index, name in enumerate(("ankle_angle_r", "ankle_angle_l")):
        np.testing.assert_allclose(columns[name], walk.ankle_angles[:, index], atol=1e-7)
    for index, name in enumerate(("mtp_angle_r", "mtp_angle_l")):
        np.testing.assert_allclose(columns[name], walk.toe_angles[:, index], atol=1e-7)
    for name in ("subtalar_angle_r", "subtalar_angle_l", "lumbar_extension", "lumbar_bending", "lumbar_rotation"):
        assert np.all(columns[name] == 0.0), name
    # the foot's turn and tilt against the shank: rebuilt as OpenSim turns the written model's ankle (intrinsic
    # Z, Y, X, the last two mirrored on the left), the ankle joint's whole rotation of the walk
    from scipy.spatial.transform import Rotation

    to_opensim = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    for k, (side, sign) in enumerate((("r", 1.0), ("l", -1.0))):
        euler = np.column_stack([columns[f"ankle_angle_{side}"], sign * columns[f"ankle_adduction_{side}"],
                                 sign * columns[f"ankle_inversion_{side}"]])
        rebuilt = to_opensim.T @ Rotation.from_euler("ZYX", euler).as_matrix() @ to_opensim
        assert np.abs(rebuilt - walk.ankle_rotations[:, k]).max() < 1e-6
        assert np.ptp(columns[f"ankle_adduction_{side}"]) > np.radians(2)


def test_csv_has_units_in_headers(assets, lucy_walk):
    walk, _ = lucy_walk
    lines = assets["lucy.csv"].read_text().splitlines()
    header = lines[0].split(",")
    assert header[:2] == ["time_s", "pelvis_tilt_deg"] and "ankle_right_world_z_m" in header
    assert {"ankle_angle_r_deg", "ankle_angle_l_deg", "toe_left_world_z_m", "heel_right_world_x_m"} <= set(header)
    assert all("_world_" in name for name in header if name.endswith("_m"))  # every position in one frame, named
    assert len(lines) == len(walk.time) + 1


def test_pngs_written(assets):
    for name in ("lucy_angles.png", "lucy_poulaines.png"):
        assert assets[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_inputs_give_byte_identical_assets(lucy_walk, tmp_path):
    walk, record = lucy_walk
    formats = ["usda", "usdc", "glb", "gltf", "mot", "csv", "png"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = write_assets(walk, record, tmp_path / "a" / "walk", formats)
    again = generate(DATABASE, walk.target, Hypotheses(step=0.35, spacing=0.04), RunSettings(cycles=2))
    second = write_assets(again, record_of(again, DATABASE), tmp_path / "b" / "walk", formats)
    for a, b in zip(first, second):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.mark.parametrize("name", ["lucy.usda", "lucy.glb"])
def test_record_reads_back_and_validates(assets, lucy_walk, name):
    walk, record = lucy_walk
    archived, angles = read_record(assets[name])
    assert archived == record
    np.testing.assert_allclose(angles, walk.angles, atol=1e-12)
    assert archived["target"]["source_sha256"] == walk.target.source_sha256
    assert archived["database"]["id"] == DATABASE.id


def test_failed_write_leaves_nothing(lucy_walk, tmp_path, monkeypatch):
    import gaitexport.export as export

    walk, record = lucy_walk

    def broken(*_):
        raise KeyboardInterrupt

    monkeypatch.setitem(export.FORMATS, "csv", dataclasses.replace(export.FORMATS["csv"], write=broken))
    with pytest.raises(KeyboardInterrupt):
        write_assets(walk, record, tmp_path / "lucy", ["usda", "glb", "csv"])
    assert list(tmp_path.iterdir()) == []


def test_input_bone_meshes_bound_to_their_joints(assets, lucy_walk):
    """Lucy was measured from meshes: the assets carry her own bones, each placed so that its
    landmarks sit on its joints at the rest pose (the femoral head, refitted on the asset's
    points, is at the hip joint within a millimetre)."""
    from pxr import Usd, UsdSkel

    from gaitexport.targets.bones import load_bones
    from gaitexport.targets.landmarks import ball_sphere

    walk, _ = lucy_walk
    stage = Usd.Stage.Open(str(assets["lucy.usda"]))
    bones, _ = load_bones(FIXTURES / "lucy.glb")
    femur = next(b for b in bones if b.kind == "femur" and b.side == "left")
    points = np.array(stage.GetPrimAtPath("/Walk/Bones/FemurL").GetAttribute("points").Get(), float)
    assert len(points) == len(femur.vertices)
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Skeleton"))
    hip = np.array(skeleton.GetBindTransformsAttr().Get()[1].ExtractTranslation())
    length = points[:, 2].max() - points[:, 2].min()
    head = ball_sphere(points[points[:, 2] > points[:, 2].max() - 0.3 * length], length, np.array([0.0, 0.0, 1.0]))[0]
    np.testing.assert_allclose(head, hip, atol=1e-3)
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Walk/Bones/FemurL"))
    assert list(binding.GetJointIndicesPrimvar().Get()) == [1]


def test_descriptor_targets_get_generated_bones(tmp_path):
    from pxr import Usd

    from gaitexport.targets.descriptor import load_descriptor

    walk = generate(DATABASE, load_descriptor(FIXTURES / "lucy.json"), Hypotheses(step=0.35, spacing=0.04))
    paths = write_assets(walk, record_of(walk, DATABASE), tmp_path / "d", ["usda"])
    stage = Usd.Stage.Open(str(paths[0]))
    assert len(stage.GetPrimAtPath("/Walk/Bones/FemurL").GetAttribute("points").Get()) == 26  # a 12-sided cylinder


def _target_track(gltf, side: str) -> tuple[np.ndarray, np.ndarray]:
    animation = gltf.animations[0]
    node = next(i for i, n in enumerate(gltf.nodes) if n.name == f"Ankle{side}Target")
    channel = next(c for c in animation.channels if c.target.node == node)
    sampler = animation.samplers[channel.sampler]
    assert (channel.target.path, sampler.interpolation) == ("translation", "LINEAR")
    return _accessor(gltf, sampler.input)[:, 0].astype(float), _accessor(gltf, sampler.output).astype(float)


def test_gltf_linear_targets_stay_within_1_mm_of_the_hermite_loops(assets, lucy_walk):
    """What a LINEAR-only importer (Blender) shows: the keys, and linear interpolation between them
    at each interval's mid-point and quarters, within 1 mm of the Hermite loop (the right one half
    a cycle later), over the whole animation (two cycles here)."""
    import pygltflib

    walk, _ = lucy_walk
    gltf = pygltflib.GLTF2().load(str(assets["lucy.glb"]))
    duration = walk.retargeted.duration
    for side, loop, offset in (("Left", walk.retargeted.loop_left, 0.0), ("Right", walk.retargeted.loop_right, 0.5)):
        times, keys = _target_track(gltf, side)
        assert times[0] == 0.0 and times[-1] == pytest.approx(walk.time[-1], abs=1e-6)
        assert np.all(np.diff(times) > 0) and len(times) >= len(walk.time)
        for fraction in (0.0, 0.25, 0.5, 0.75):
            t = times[:-1] + fraction * np.diff(times)
            shown = np.stack([np.interp(t, times, keys[:, axis]) for axis in range(3)], axis=1)
            exact = loop.evaluate(np.mod(t / duration + offset, 1.0)) @ TO_GLTF.T
            drift = np.linalg.norm(shown - exact, axis=1).max()
            assert drift < 1e-3, (side, fraction, drift)
        corners = np.mod(loop.phases - offset, 1.0) * duration
        assert np.abs(times[:, None] - corners[None, :]).min(axis=0).max() < 1e-6  # the characteristic points are keys


def test_gltf_linear_key_density_follows_the_tolerance(lucy_walk, monkeypatch):
    """Keys from the frame rate on, doubled until within the tolerance: a looser tolerance gives
    fewer keys, and the frame rate alone (8 mm here) would not do."""
    from gaitexport.export import gltf as module

    walk, _ = lucy_walk
    loop, duration = walk.retargeted.loop_left, walk.retargeted.duration
    times, _ = module._linear_keys(loop, duration, 0.0, duration, walk.fps)
    assert len(times) >= 4 * duration * walk.fps
    monkeypatch.setattr(module, "LINEAR_TOLERANCE", 0.02)
    frame_rate, values = module._linear_keys(loop, duration, 0.0, duration, walk.fps)
    assert len(frame_rate) < len(times) / 4
    mid = frame_rate[:-1] + np.diff(frame_rate) / 2
    shown = np.stack([np.interp(mid, frame_rate, values[:, axis]) for axis in range(3)], axis=1)
    assert np.linalg.norm(shown - loop.evaluate(mid / duration) @ TO_GLTF.T, axis=1).max() > 3e-3


def test_gltf_xmp_packet_names_the_provenance(assets, lucy_walk):
    """KHR_xmp_json_ld: declared, one packet referenced from the asset, with the title, creator,
    source, hypotheses and the licence of every walk the record names."""
    walk, record = lucy_walk
    document = json.loads(assets["lucy.gltf"].read_text())
    assert "KHR_xmp_json_ld" in document["extensionsUsed"]
    assert "KHR_xmp_json_ld" not in document.get("extensionsRequired", [])
    packets = document["extensions"]["KHR_xmp_json_ld"]["packets"]
    packet = packets[document["asset"]["extensions"]["KHR_xmp_json_ld"]["packet"]]
    assert packet["@context"]["dc"] == "http://purl.org/dc/elements/1.1/"
    assert packet["dc:creator"] == {"@list": [f"gaitexport {record['gaitexport']}"]}
    assert packet["dc:source"] == "lucy.glb"  # its file name, not its path
    assert "step 35.0 cm" in packet["dc:description"]["rdf:_1"]["@value"]
    rights = packet["dc:rights"]["rdf:_1"]["@value"]
    assert packet["xmpRights:UsageTerms"]["rdf:_1"]["@value"] == rights
    licences = {w.id: w.record["provenance"]["licence"] for w in DATABASE.walks}
    used = {e["walk"] for axis in record["chosen"].values() for e in [axis, *axis["blend"]]}
    used |= {e["walk"] for e in record["timing"]["speed_donors"]}
    assert {"CC-BY-SA-3.0", "Apache-2.0"} <= {licences[w] for w in used}
    for walk_id in used:
        assert walk_id in rights and licences[walk_id] in rights
    assert "unrecorded" not in rights
