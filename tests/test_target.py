"""Target skeletons: descriptors (JSON Schema) and bone meshes (trimesh), and `gaitexport measure`."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from gaitexport.cli.main import main
from gaitexport.errors import HypothesisError, InputError, SkeletonError
from gaitexport.io.gltf import scene_meshes
from gaitexport.model.chain import DEFAULT_REST_DEG
from gaitexport.targets.bones import identify, load_bones, measure_files, robust_sphere
from gaitexport.targets.descriptor import load_descriptor, rest_angles_from_height

import make_fixtures
from paths import FIXTURES
from reports import printed_cm

MAN2 = {name: FIXTURES / "man2" / f"{name}.stl" for name in ("pelvis", "femur_l", "femur_r", "tibia_l", "tibia_r")}


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    return main(argv, out=out, err=err), out.getvalue(), err.getvalue()


# --- descriptors -------------------------------------------------------------------------------

def test_lucy_descriptor_is_table_2():
    target = load_descriptor(FIXTURES / "lucy.json")
    s = target.skeleton
    assert (s.femur_left, s.tibia_right) == pytest.approx((0.2650, 0.2729), abs=1e-12)
    assert math.degrees(s.rest_hip) == pytest.approx(17.14) and math.degrees(s.rest_knee) == pytest.approx(-31.62)
    assert s.hip_spacing == pytest.approx(0.20 * 0.5379, abs=1e-12)
    assert target.defaults == ["hip_spacing = 0.2 x leg length"] and len(target.source_sha256) == 64


@pytest.mark.parametrize("name, leg_cm", [("woman1", 85.6), ("woman2", 86.6), ("child", 38.6), ("man1", 85.6),
                                          ("man2", 97.2)])
def test_table_1_subjects(name, leg_cm):
    target = load_descriptor(FIXTURES / f"{name}.json")
    assert target.skeleton.leg_length * 100 == pytest.approx(leg_cm, abs=0.01)  # the paper's leg column
    assert math.degrees(target.skeleton.rest_knee) == pytest.approx(DEFAULT_REST_DEG[1])


@pytest.mark.parametrize(  # a limit is in gaitexport's words; the enums' candidates are listed as the validator does
    "change, message",
    [
        ({"femur": -3}, "lucy.json: /femur: -3 is not greater than 0"),
        ({"units": "furlong"}, 'lucy.json: /units: "furlong" is not one of '),
        ({"tibia": {"left": 27.0}}, 'lucy.json: /tibia: "right" is a required property'),
        ({"rest_stance": {"hip_deg": 17.1, "knee_deg": 12}}, "lucy.json: /rest_stance/knee_deg: 12 is more than 0"),
        ({"joint_limits_deg": {"elbow": [0, 1]}}, 'lucy.json: /joint_limits_deg: "elbow" is not one of '),
        ({"colour": "brown"}, "lucy.json: /: Additional properties are not allowed ('colour' was unexpected)"),
    ],
)
def test_descriptor_errors_name_the_json_path(tmp_path, change, message):
    document = json.loads((FIXTURES / "lucy.json").read_text())
    document.update(change)
    path = tmp_path / "lucy.json"
    path.write_text(json.dumps(document))
    with pytest.raises(SkeletonError) as error:
        load_descriptor(path)
    assert error.value.one_line().startswith(str(tmp_path / message)) or message in error.value.one_line()


def test_descriptor_in_metres_with_sides_limits_and_spacing(tmp_path):
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({"name": "robot", "units": "m", "femur": {"left": 0.4, "right": 0.41}, "tibia": 0.38,
                                "hip_spacing": 0.2, "rest_stance": {"hip_deg": 12, "knee_deg": -20},
                                "joint_limits_deg": {"knee_angle_r": [-90, 0]}}))
    target = load_descriptor(path)
    s = target.skeleton
    assert (s.femur_left, s.femur_right, s.tibia_left, s.hip_spacing) == (0.4, 0.41, 0.38, 0.2)
    assert np.degrees(s.limits[6]) == pytest.approx([-90, 0]) and not target.defaults


def test_stance_height_gives_the_angles_with_the_ankle_under_the_hip(tmp_path):
    femur, tibia = 0.265, 0.2729
    hip, knee = rest_angles_from_height(femur, tibia, 0.48)
    assert femur * math.sin(hip) + tibia * math.sin(hip + knee) == pytest.approx(0.0, abs=1e-12)
    assert femur * math.cos(hip) + tibia * math.cos(hip + knee) == pytest.approx(0.48, abs=1e-12)
    path = tmp_path / "h.json"
    path.write_text(json.dumps({"name": "h", "units": "cm", "femur": 26.5, "tibia": 27.29,
                                "rest_stance": {"stance_height": 48}}))
    assert load_descriptor(path).skeleton.rest_hip == pytest.approx(hip, abs=1e-9)


def test_stance_deeper_or_taller_than_the_legs(tmp_path):
    with pytest.raises(HypothesisError, match="stance_height: 60.00 cm is outside the reachable"):
        rest_angles_from_height(0.265, 0.2729, 0.60)


def test_descriptor_not_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text("{femur: 3")
    with pytest.raises(SkeletonError, match="x.json: not valid JSON"):
        load_descriptor(path)


# --- bone meshes -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "name, kind, side",
    [("femur_l", "femur", "left"), ("LeftThigh", "femur", "left"), ("tibia.R", "tibia", "right"),
     ("L_shin", "tibia", "left"), ("Femur Left", "femur", "left"), ("r_femur", "femur", "right"),
     ("pelvis", "pelvis", None), ("os_coxae", "pelvis", None), ("hip_bone", "pelvis", None),
     ("RightLowerLeg", "tibia", "right"), ("femur_right_001", "femur", "right"), ("Cube", None, None),
     ("fibula_l", "fibula", "left"), ("L_fibula", "fibula", "left"), ("fibula.R", "fibula", "right"),
     ("r_fibula", "fibula", "right"), ("talus_l", "talus", "left"), ("RightTalus", "talus", "right"),
     ("r_tibia_fibula", "tibia", "right"), ("calcn_r", None, "right")],
)
def test_bones_identified_by_name(name, kind, side):
    assert identify(name) == (kind, side)


def test_lucy_glb_measures_as_table_2():
    target, warnings = measure_files(FIXTURES / "lucy.glb")
    s = target.skeleton
    assert not warnings and not target.defaults
    for femur in (s.femur_left, s.femur_right):
        assert femur * 100 == pytest.approx(26.50, abs=0.3)
    for tibia in (s.tibia_left, s.tibia_right):
        assert tibia * 100 == pytest.approx(27.29, abs=0.3)
    assert math.degrees(s.rest_hip) == pytest.approx(17.14, abs=1.0)
    assert math.degrees(s.rest_knee) == pytest.approx(-31.62, abs=1.0)
    assert s.hip_spacing * 100 == pytest.approx(11.0, abs=0.3)  # between the two femoral heads


def test_man2_stl_in_millimetres():
    target, warnings = measure_files(None, MAN2, units="mm")
    s = target.skeleton
    assert not warnings
    assert s.femur_left * 100 == pytest.approx(50.6, abs=0.3) and s.tibia_right * 100 == pytest.approx(46.6, abs=0.3)
    assert math.degrees(s.rest_hip) == pytest.approx(10.0, abs=1.0)  # measured from the assembled bones
    assert math.degrees(s.rest_knee) == pytest.approx(-22.0, abs=1.0)


def test_wrong_units_warn_about_the_femur_length():
    _, warnings = measure_files(None, MAN2, units="m")
    assert warnings and "femur_left: measures 50600.0 cm, outside 5-80 cm; check the mesh's unit (--units)" in warnings[0]


def test_one_side_with_pelvis_is_mirrored_and_spaced_from_the_pelvis():
    meshes = {k: MAN2[k] for k in ("pelvis", "femur_r", "tibia_r")}
    target, _ = measure_files(None, meshes, units="mm")
    s = target.skeleton
    assert s.femur_left == s.femur_right and s.hip_spacing * 100 == pytest.approx(18.0, abs=0.3)
    assert "right side was measured and mirrored" in target.notes


def test_one_side_alone_takes_the_default_spacing():
    target, _ = measure_files(None, {k: MAN2[k] for k in ("femur_l", "tibia_l")}, units="mm")
    assert any(d.startswith("hip_spacing = 0.2 x leg length") for d in target.defaults)


def test_loose_bones_take_the_default_stance(tmp_path):
    tibia = trimesh.load(MAN2["tibia_l"])
    tibia.apply_translation([0, 0, -800])  # 80 cm away from the knee
    moved = tmp_path / "tibia_l.stl"
    moved.write_bytes(tibia.export(file_type="stl"))
    target, warnings = measure_files(None, {"femur_l": MAN2["femur_l"], "tibia_l": moved}, units="mm")
    assert any("bones not assembled" in d for d in target.defaults)
    assert any("tibia_l: not in place under its femur; the knee centre is assumed 3.8 % of the tibia" in w
               for w in warnings)
    # The knee centre estimated from the plateau (Rajagopal's proportion): 0.6 cm off on this procedural tibia.
    assert target.skeleton.tibia_left * 100 == pytest.approx(46.6, abs=1.0)


def test_measurement_is_robust_to_surface_noise(tmp_path):
    """Seeded 0.5 mm vertex noise on Lucy: the issue's tolerances still hold."""
    rng = np.random.default_rng(0)
    scene = trimesh.load(FIXTURES / "lucy.glb")
    for geometry in scene.geometry.values():
        geometry.vertices = geometry.vertices + rng.normal(scale=0.0005, size=geometry.vertices.shape)
    noisy = tmp_path / "noisy.glb"
    noisy.write_bytes(scene.export(file_type="glb"))
    s = measure_files(noisy)[0].skeleton
    assert s.femur_left * 100 == pytest.approx(26.50, abs=0.3) and s.tibia_left * 100 == pytest.approx(27.29, abs=0.3)
    assert math.degrees(s.rest_hip) == pytest.approx(17.14, abs=1.0)
    assert math.degrees(s.rest_knee) == pytest.approx(-31.62, abs=1.0)


def test_robust_sphere_ignores_outliers():
    rng = np.random.default_rng(1)
    direction = rng.normal(size=(600, 3))
    sphere = 0.02 * direction / np.linalg.norm(direction, axis=1, keepdims=True) + [0.1, 0.2, 0.3]
    clutter = rng.uniform(-0.05, 0.05, size=(150, 3)) + [0.1, 0.2, 0.25]
    centre, radius = robust_sphere(np.vstack([sphere, clutter]))
    np.testing.assert_allclose(centre, [0.1, 0.2, 0.3], atol=1e-4)
    assert radius == pytest.approx(0.02, abs=1e-4)


@pytest.mark.skipif(not make_fixtures.RAJAGOPAL.is_file(), reason=f"the Rajagopal model is not at {make_fixtures.RAJAGOPAL}")
def test_fixture_script_rebuilds_what_is_committed(tmp_path):
    """The same mesh nodes, meshes, float32 vertices (world transforms applied) and triangles; not the
    same bytes: trimesh's scene graph differs between its versions (4.0 adds a ``world`` root node)."""
    regenerated = make_fixtures.write_lucy(tmp_path / "lucy.glb")
    ours, committed = scene_meshes(regenerated), scene_meshes(FIXTURES / "lucy.glb")
    assert [m[:2] for m in ours] == [m[:2] for m in committed] and len(ours) == 5
    for (name, _, vertices, triangles), (_, _, vertices_then, triangles_then) in zip(ours, committed):
        assert np.array_equal(vertices.astype(np.float32), vertices_then.astype(np.float32)), name
        assert np.array_equal(triangles, triangles_then), name
    assert len(regenerated.read_bytes()) < 300_000


def test_synthetic_lucy_is_exact(tmp_path):
    """The procedural bones (spheres and cylinders): lengths to 0.01 cm; the angles to 0.3 deg (the
    flat distal end's 24-gon, split in two unequal halves, puts the ankle 1 mm off the axis)."""
    s = measure_files(make_fixtures.write_synthetic_lucy(tmp_path / "synthetic.glb"))[0].skeleton
    assert (s.femur_left * 100, s.tibia_right * 100, s.hip_spacing * 100) == pytest.approx((26.50, 27.29, 11.0), abs=0.01)
    assert (math.degrees(s.rest_hip), math.degrees(s.rest_knee)) == pytest.approx((17.14, -31.62), abs=0.3)


# --- bad meshes: one line, exit 2, nothing written -----------------------------------------------

def bad_inputs(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 this is not a mesh" * 10)
    junk_scene = tmp_path / "junk.glb"
    junk_scene.write_bytes(b"glTF but not really" * 10)
    novertex = tmp_path / "novertex.obj"
    novertex.write_text("# nothing here\n")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    point = tmp_path / "point.obj"
    point.write_text("v 0 0 0\nv 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\nf 1 3 4\n")
    cube = tmp_path / "cube.glb"
    cube.write_bytes(trimesh.Scene({"Cube": trimesh.creation.box()}).export(file_type="glb"))
    tibia = str(MAN2["tibia_l"])
    return {
        "empty": (["--mesh", f"femur_l={empty}", "--mesh", f"tibia_l={tibia}"], "the file is empty"),
        "not a mesh": ([str(junk_scene)], "not a readable mesh"),
        "junk stl": (["--mesh", f"femur_l={junk}", "--mesh", f"tibia_l={tibia}"], "holds no vertices or faces"),
        "no vertices": (["--mesh", f"femur_l={novertex}", "--mesh", f"tibia_l={tibia}"], "holds no vertices or faces"),
        "non-finite": (["--mesh", f"femur_l={nan}", "--mesh", f"tibia_l={tibia}"], "non-finite vertex"),
        "zero-length": (["--mesh", f"femur_l={point}", "--mesh", f"tibia_l={tibia}"],
                        "point.obj: femur_l: a zero-length bone"),
        "no bones": ([str(cube)], "no pelvis, femur or tibia among the nodes (Cube)"),
        "missing": (["--mesh", f"femur_l={tmp_path / 'absent.stl'}"], "no such file"),
        "bad role": (["--mesh", f"elbow={tibia}"], "elbow: does not name a pelvis, femur, tibia, fibula or talus"),
        "not ROLE=PATH": (["--mesh", tibia], "is not ROLE=PATH"),
    }


@pytest.mark.parametrize("case", ["empty", "not a mesh", "junk stl", "no vertices", "non-finite", "zero-length", "no bones",
                                  "missing", "bad role", "not ROLE=PATH"])
def test_bad_meshes_one_line_exit_2_nothing_written(tmp_path, case):
    argv, message = bad_inputs(tmp_path)[case]
    output = tmp_path / "out.json"
    code, out, err = run(["measure", *argv, "--units", "mm", "-o", str(output)])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("gaitexport: error: ")
    assert message in lines[0] and not output.exists()


def test_measure_writes_a_descriptor_that_reads_back(tmp_path):
    output = tmp_path / "lucy.json"
    code, out, err = run(["measure", str(FIXTURES / "lucy.glb"), "--name", "Lucy (A.L. 288-1)", "-o", str(output)])
    assert code == 0 and f"written: {output}" in out and printed_cm(out, "femur left") == pytest.approx(26.47, abs=0.01)
    again = load_descriptor(output)
    original = measure_files(FIXTURES / "lucy.glb")[0].skeleton
    assert again.skeleton.femur_left == pytest.approx(original.femur_left, abs=0.5e-7)  # the stated 1e-7 m
    assert again.skeleton.rest_knee == pytest.approx(original.rest_knee, abs=1e-7)
    assert again.skeleton.name == "Lucy (A.L. 288-1)" and set(again.landmarks) >= {"hip_left", "knee_right"}
    document = json.loads(output.read_text())
    assert document["provenance"]["source_sha256"] == measure_files(FIXTURES / "lucy.glb")[0].source_sha256


def test_measure_json_output():
    code, out, _ = run(["measure", str(FIXTURES / "lucy.glb"), "--json"])
    summary = json.loads(out)
    assert code == 0
    assert set(summary) >= {"femur_cm", "tibia_cm", "hip_spacing_cm", "rest_stance_deg", "source", "landmarks"}
    assert set(summary["femur_cm"]) == {"left", "right"} and set(summary["rest_stance_deg"]) == {"hip", "knee"}
    assert summary["femur_cm"]["left"] == pytest.approx(26.50, abs=0.3)


def test_measure_a_descriptor_prints_it():
    code, out, _ = run(["measure", str(FIXTURES / "lucy.json")])
    assert code == 0 and "Lucy (A.L. 288-1)" in out and "default: hip_spacing = 0.2 x leg length" in out


def test_unknown_axis_option():
    with pytest.raises(InputError, match="up: 'w' is not an axis"):
        measure_files(FIXTURES / "lucy.glb", up="w")


def test_load_bones_scene_transforms_applied():
    bones, _ = load_bones(FIXTURES / "lucy.glb")
    pelvis = next(b for b in bones if b.kind == "pelvis")
    femur = next(b for b in bones if b.kind == "femur" and b.side == "left")
    # glTF +Y up: the pelvis stands above the femur, the left femur on +X.
    assert pelvis.vertices[:, 1].mean() > femur.vertices[:, 1].mean() and femur.vertices[:, 0].mean() > 0
