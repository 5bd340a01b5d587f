"""Real bones: the Rajagopal 2016 model's meshes measured without the model, .osim models as targets,
and the .vtp reader.

The model's own numbers (OpenSim 4.6 API, default pose): femur 40.80 cm hip to knee, tibia 39.65 cm
knee to ankle, hip spacing 15.45 cm. Skipped, with the reason, when ../shared/data is absent.
"""

from __future__ import annotations

import io
import math
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
import trimesh

from gaitexport.capture.mot import read_osim_skeleton
from gaitexport.cli.main import main
from gaitexport.errors import SkeletonError
from gaitexport.io.vtp import read_vtp
from gaitexport.model.chain import sagittal_angles
from gaitexport.targets import load_target
from gaitexport.targets.bones import Bone, identify, measure, measure_files
from gaitexport.targets.osim import read_osim_model, target_from_osim

import make_fixtures
from paths import DATA as SHARED_DATA
from reports import printed_cm

DATA = SHARED_DATA / "opensim-models"
RAJAGOPAL = DATA / "rajagopal" / "Rajagopal2016.osim"
GAIT2392 = DATA / "gait2392_millard2012muscle.osim"
needs_model = pytest.mark.skipif(not RAJAGOPAL.is_file(), reason=f"the Rajagopal model is not at {RAJAGOPAL}")
TRUTH_CM = {"femur": 40.80, "tibia": 39.65, "hip_spacing": 15.45}
UP, FORWARD = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])  # OpenSim's ground axes
OPENSIM_TO_INTERNAL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
BODIES = {"pelvis": ("pelvis", None), "femur_l": ("femur", "left"), "femur_r": ("femur", "right"),
          "tibia_l": ("tibia", "left"), "tibia_r": ("tibia", "right")}


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    return main(argv, out=out, err=err), out.getvalue(), err.getvalue()


def standing_bones(model_path: Path = RAJAGOPAL, skip: tuple[str, ...] = (), separate: tuple[str, ...] = (),
                   talus: bool = False) -> list[Bone]:
    """The model's pelvis, femora and tibiae (with fibulae) placed by its joints at the default pose;
    ``separate`` mesh files are bones of their own, named after the file (``r_fibula``); ``talus``:
    the tali too (``talus_r``, ``talus_l``)."""
    model = read_osim_model(model_path)
    bodies = {**BODIES, **({"talus_l": ("talus", "left"), "talus_r": ("talus", "right")} if talus else {})}
    bones = []
    for body, (kind, side) in bodies.items():
        pose, vertices, faces = model.body_poses[body], [], []
        for mesh_file, scale in model.meshes[body]:
            if mesh_file in skip:
                continue
            points, triangles = read_vtp(model_path.parent / "Geometry" / mesh_file)
            points = (points * scale) @ pose[:3, :3].T + pose[:3, 3]
            if mesh_file in separate:
                bones.append(Bone(Path(mesh_file).stem, *identify(Path(mesh_file).stem), points, triangles))
                continue
            faces.append(triangles + sum(len(v) for v in vertices))
            vertices.append(points)
        bones.append(Bone(body, kind, side, np.vstack(vertices), np.vstack(faces)))
    return bones


def model_stance_deg() -> tuple[float, float]:
    model = read_osim_model(RAJAGOPAL)
    centres = [OPENSIM_TO_INTERNAL @ model.joint_centre(j) for j in ("hip_r", "walker_knee_r", "ankle_r")]
    return tuple(math.degrees(float(a)) for a in sagittal_angles(*centres))


def write_scene(bones: list[Bone], path: Path) -> Path:
    scene = trimesh.Scene()
    for bone in bones:
        scene.add_geometry(trimesh.Trimesh(bone.vertices, bone.faces, process=False), node_name=bone.name,
                           geom_name=f"{bone.name}_mesh")
    path.write_bytes(scene.export(file_type="glb"))
    return path


def assert_model_lengths(skeleton, tolerance_cm: float) -> None:
    for femur in (skeleton.femur_left, skeleton.femur_right):
        assert femur * 100 == pytest.approx(TRUTH_CM["femur"], abs=tolerance_cm)
    for tibia in (skeleton.tibia_left, skeleton.tibia_right):
        assert tibia * 100 == pytest.approx(TRUTH_CM["tibia"], abs=tolerance_cm)
    assert skeleton.hip_spacing * 100 == pytest.approx(TRUTH_CM["hip_spacing"], abs=tolerance_cm)


# --- meshes measured without the model -----------------------------------------------------------

@needs_model
def test_rajagopal_bones_standing_measure_as_the_model(tmp_path):
    """Measured: femur 40.77 / 40.62, tibia 39.71 / 39.75, hip spacing 15.51 cm; stance -0.89 / 0.39 deg
    against the model's -1.14 / 0.86 (README's accuracy table)."""
    scene = write_scene(standing_bones(), tmp_path / "rajagopal.glb")
    target, warnings = measure_files(scene, up="y", forward="x")
    s = target.skeleton
    assert not warnings and not target.defaults
    assert_model_lengths(s, 1.0)
    assert_model_lengths(s, 0.25)  # what it does today: a regression guard
    hip, knee = model_stance_deg()
    assert math.degrees(s.rest_hip) == pytest.approx(hip, abs=2.0)
    assert math.degrees(s.rest_knee) == pytest.approx(knee, abs=2.0)
    assert abs(math.degrees(s.rest_knee) - knee) < 0.6


@needs_model
def test_rajagopal_joint_centres_are_near_the_models(tmp_path):
    """Each landmark against the model's joint centre (mm): head <= 2, knee <= 3.5, ankle <= 2 (measured: 0.2 / 1.7, 2.0 / 3.0, 1.9 / 1.9)."""
    model = read_osim_model(RAJAGOPAL)
    target, _ = measure(standing_bones(), "rajagopal", UP, FORWARD)
    for side, s in (("left", "l"), ("right", "r")):
        for landmark, joint, limit_mm in (("hip", "hip", 2.0), ("knee", "walker_knee", 3.5), ("ankle", "ankle", 2.0)):
            error = np.linalg.norm(target.landmarks[f"{landmark}_{side}"] - model.joint_centre(f"{joint}_{s}"))
            assert error * 1000 < limit_mm, (landmark, side, error)


@needs_model
def test_dense_subdivided_bones_measure_alike():
    """About 10^5 vertices per leg bone (loop-free midpoint subdivision): the same lengths within 0.3 cm."""
    dense = []
    for bone in standing_bones():
        vertices, faces = bone.vertices, bone.faces
        while len(vertices) < 50_000 and bone.kind != "pelvis":
            vertices, faces = trimesh.remesh.subdivide(vertices, faces)
        dense.append(Bone(bone.name, bone.kind, bone.side, vertices, faces))
    assert min(len(b.vertices) for b in dense if b.kind != "pelvis") > 50_000
    target, warnings = measure(dense, "dense", UP, FORWARD)
    assert not warnings
    assert_model_lengths(target.skeleton, 0.3)


@needs_model
def test_tibia_without_fibula_is_estimated_with_a_warning():
    bones = standing_bones(skip=("r_fibula.vtp", "l_fibula.vtp"))
    target, warnings = measure(bones, "no fibula", UP, FORWARD)
    assert sum("no lateral malleolus" in w and "the ankle centre is estimated" in w for w in warnings) == 2
    assert any("no lateral malleolus" in d for d in target.defaults)
    assert target.skeleton.tibia_left * 100 == pytest.approx(TRUTH_CM["tibia"], abs=1.0)


FIBULAE = ("r_fibula.vtp", "l_fibula.vtp")
MALLEOLI = "the malleoli (medial on the tibia, lateral on the fibula)"


@needs_model
@pytest.mark.parametrize("options, ankle_from, tibia_cm, ankle_mm", [
    ({"separate": FIBULAE}, MALLEOLI, (39.71, 39.75), 2.0),
    ({"skip": FIBULAE, "talus": True}, "the talus's surface centroid", (39.68, 39.72), 6.5),
    ({"separate": FIBULAE, "talus": True}, MALLEOLI, (39.71, 39.75), 2.0),
    ({"skip": FIBULAE}, "an estimate on the distal tibia (no fibula, no talus)", (39.65, 39.69), 11.0),
], ids=["fibula separate", "talus given", "both", "neither"])
def test_separate_fibula_and_talus_nodes(tmp_path, options, ankle_from, tibia_cm, ankle_mm):
    """Fibulae (r_fibula, l_fibula) and tali (talus_r, talus_l) as nodes of their own in the scene:
    the tibia (knee to ankle) within 1.0 cm of the model's 39.65 (measured: the figures given, held
    to 0.05 cm as a regression guard), the ankle centre within ``ankle_mm`` of the model's, and the
    notes say what the ankle was measured on (README's accuracy table)."""
    model = read_osim_model(RAJAGOPAL)
    scene = write_scene(standing_bones(**options), tmp_path / "rajagopal.glb")
    target, warnings = measure_files(scene, up="y", forward="x")
    s = target.skeleton
    tibiae = (s.tibia_left * 100, s.tibia_right * 100)
    assert tibiae == pytest.approx((TRUTH_CM["tibia"],) * 2, abs=1.0)
    assert tibiae == pytest.approx(tibia_cm, abs=0.05)
    for side in ("left", "right"):
        assert f"the {side} ankle centre from {ankle_from}" in target.notes
        error = np.linalg.norm(target.landmarks[f"ankle_{side}"] - model.joint_centre(f"ankle_{side[0]}"))
        assert error * 1000 < ankle_mm, (side, error)
    assert bool(warnings) == ("skip" in options and "talus" not in options)
    assert len(target.defaults) == len(warnings)


def _moved(bones: list[Bone], kind: str, offset: tuple[float, float, float]) -> list[Bone]:
    return [Bone(b.name, b.kind, b.side, b.vertices + offset, b.faces) if b.kind == kind else b for b in bones]


@needs_model
def test_fibula_and_talus_out_of_place_are_not_used():
    """A fibula 30 cm in front of its tibia, a talus 30 cm above its own: both said not used, the ankle estimated."""
    bones = _moved(standing_bones(separate=FIBULAE, talus=True), "fibula", (0.3, 0.0, 0.0))
    target, warnings = measure(_moved(bones, "talus", (0.0, 0.3, 0.0)), "moved", UP, FORWARD)
    assert sum("the fibula's distal tip lies" in w and "not used" in w for w in warnings) == 2
    assert sum("the talus is not in place under the tibia" in w for w in warnings) == 2
    assert sum("the ankle centre is estimated" in w for w in warnings) == 2
    assert target.skeleton.tibia_left * 100 == pytest.approx(TRUTH_CM["tibia"], abs=1.0)


@needs_model
def test_separate_fibula_moves_with_its_tibia_in_the_assets():
    bones = standing_bones(separate=FIBULAE, talus=True)
    target, _ = measure(bones, "separate", UP, FORWARD)
    count = {b.name: len(b.vertices) for b in bones}
    assert len(target.bone_meshes["TibiaR"][1]) == count["tibia_r"] + count["r_fibula"]
    assert set(target.bone_meshes) == {"Pelvis", "FemurL", "FemurR", "TibiaL", "TibiaR"}


@needs_model
def test_femur_without_its_head_warns_what_was_assumed():
    bones = standing_bones()
    femur = next(b for b in bones if b.name == "femur_l")
    top = femur.vertices[:, 1].max()
    keep = femur.vertices[:, 1] < top - 0.06  # the head and neck cut off
    index = np.cumsum(keep) - 1
    faces = index[femur.faces[keep[femur.faces].all(axis=1)]]
    bones[bones.index(femur)] = Bone("femur_l", "femur", "left", femur.vertices[keep], faces)
    _, warnings = measure(bones, "cut", UP, FORWARD)
    assert any(("femur_l: no femoral head found" in w or "femur_l: the ball taken for the femoral head" in w)
               and "assumed" in w for w in warnings)


@needs_model
def test_lucy_fixture_is_the_rajagopal_bones_at_table_2():
    """The committed fixture's construction: the model's joint centres scaled and posed exactly."""
    bones = make_fixtures.opensim_bones()
    assert set(bones) == set(BODIES)
    target, _ = measure([Bone(n, *BODIES[n], v, f) for n, (v, f) in bones.items()], "lucy", UP, FORWARD)
    s = target.skeleton
    assert (s.femur_left * 100, s.femur_right * 100) == pytest.approx((26.50, 26.50), abs=0.3)
    assert (s.tibia_left * 100, s.tibia_right * 100) == pytest.approx((27.29, 27.29), abs=0.3)
    assert (math.degrees(s.rest_hip), math.degrees(s.rest_knee)) == pytest.approx((17.14, -31.62), abs=1.0)


# --- OpenSim models as targets -------------------------------------------------------------------

def _offset(root: ElementTree.Element, joint: str, which: int) -> np.ndarray:
    frames = root.find(f".//JointSet/objects/*[@name='{joint}']/frames")
    return np.array(frames[which].findtext("translation").split(), float)


def _offset_lengths(path: Path, knee: str) -> tuple[float, float, float]:
    """Femur, tibia and hip spacing from the joint frames' translations alone (metres)."""
    root = ElementTree.parse(path).getroot()
    femur = np.linalg.norm(_offset(root, f"{knee}_r", 0) - _offset(root, "hip_r", 1))
    tibia = np.linalg.norm(_offset(root, "ankle_r", 0) - _offset(root, f"{knee}_r", 1))
    return float(femur), float(tibia), float(np.linalg.norm(_offset(root, "hip_r", 0) - _offset(root, "hip_l", 0)))


@needs_model
def test_osim_target_is_the_models_joint_offsets():
    target, warnings = load_target(RAJAGOPAL)
    s = target.skeleton
    femur, tibia, spacing = _offset_lengths(RAJAGOPAL, "walker_knee")
    assert not warnings
    assert (s.femur_left, s.femur_right) == pytest.approx((femur, femur), abs=1e-3)
    assert (s.tibia_left, s.tibia_right) == pytest.approx((tibia, tibia), abs=1e-3)
    assert s.hip_spacing == pytest.approx(spacing, abs=1e-3)
    assert_model_lengths(s, 0.01)
    assert any("the database's normal walks at point 3" in d for d in target.defaults)
    assert set(target.bone_meshes) == {"Pelvis", "FemurL", "FemurR", "TibiaL", "TibiaR"}


SCALE = {"pelvis": (1.05, 0.9, 0.95), "femur_r": (0.8, 0.85, 0.9), "femur_l": (0.82, 0.86, 0.88),
         "tibia_r": (0.9, 0.75, 1.1), "tibia_l": (0.9, 0.76, 1.1)}


def write_scaled(path: Path, source: Path = RAJAGOPAL) -> Path:
    """A scaled model as OpenSim's Scale tool writes one: every offset frame's translation times its
    body's factors, the meshes' scale factors too, the knee's translation splines wrapped in
    MultiplierFunctions of the parent's factors; the Geometry folder beside it by a link."""
    tree = ElementTree.parse(source)
    for frame in tree.getroot().iter("PhysicalOffsetFrame"):
        body = frame.findtext("socket_parent").split("/")[-1]
        factors = np.array(SCALE.get(body, (1.0, 1.0, 1.0)))
        translation = frame.find("translation")
        translation.text = " ".join(str(float(v)) for v in np.array(translation.text.split(), float) * factors)
    for body in tree.getroot().iter("Body"):
        for mesh in body.iter("Mesh"):
            mesh.find("scale_factors").text = " ".join(map(repr, SCALE.get(body.get("name"), (1.0, 1.0, 1.0))))
    for joint in tree.getroot().iter("CustomJoint"):
        if "knee" not in joint.get("name"):
            continue
        for axis in joint.iter("TransformAxis"):
            spline = axis.find("SimmSpline")
            if axis.get("name").startswith("translation") and spline is not None:
                wrapper = ElementTree.Element("MultiplierFunction", name="function")
                inner = ElementTree.SubElement(wrapper, "function")
                spline.set("name", "")
                axis.remove(spline)
                inner.append(spline)
                ElementTree.SubElement(wrapper, "scale").text = "0.85"
                axis.append(wrapper)
    tree.write(path)
    (path.parent / "Geometry").symlink_to(source.parent / "Geometry")
    return path


@needs_model
def test_scaled_osim_target(tmp_path):
    scaled = write_scaled(tmp_path / "scaled.osim")
    femur, tibia, spacing = _offset_lengths(scaled, "walker_knee")
    assert femur == pytest.approx(0.85 * 0.408, abs=0.005)  # the femur's y factor dominates
    s = target_from_osim(scaled)[0].skeleton
    assert s.femur_right == pytest.approx(femur, abs=1e-3) and s.tibia_right == pytest.approx(tibia, abs=1e-3)
    assert s.hip_spacing == pytest.approx(spacing, abs=1e-3)
    assert s.femur_left != pytest.approx(s.femur_right, abs=1e-3)  # the sides' own factors


@needs_model
def test_scaled_model_meshes_measure_as_its_joints(tmp_path):
    """The scaled model's meshes assembled standing, measured without it: within 1 cm of its joints."""
    scaled = write_scaled(tmp_path / "scaled.osim")
    expected = target_from_osim(scaled)[0].skeleton
    target, _ = measure(standing_bones(scaled), "scaled", UP, FORWARD)
    s = target.skeleton
    for measured, truth in ((s.femur_left, expected.femur_left), (s.tibia_right, expected.tibia_right),
                            (s.hip_spacing, expected.hip_spacing)):
        assert measured == pytest.approx(truth, abs=0.01)


@pytest.mark.skipif(not GAIT2392.is_file(), reason=f"the Gait2392 model is not at {GAIT2392}")
def test_gait2392_target_agrees_with_the_mot_reader():
    """Both readers of Gait2392 (knee translation splines at 0): the same chain within 1 mm."""
    target, warnings = target_from_osim(GAIT2392)
    chain = read_osim_skeleton(GAIT2392)
    s = target.skeleton
    for name in ("femur_left", "femur_right", "tibia_left", "tibia_right", "hip_spacing"):
        assert getattr(s, name) == pytest.approx(getattr(chain, name), abs=1e-3)
    assert warnings and "bone meshes not found beside the model" in warnings[0]


@needs_model
def test_measure_command_reads_an_osim(tmp_path):
    code, out, err = run(["measure", str(RAJAGOPAL)])
    assert code == 0
    assert (printed_cm(out, "femur left"), printed_cm(out, "hip spacing")) == pytest.approx((40.80, 15.45), abs=0.01)


@needs_model
def test_main_command_on_an_osim(tmp_path):
    code, out, err = run([str(RAJAGOPAL), "--step", "60", "--spacing", "10", "-o", str(tmp_path / "walk")])
    assert code == 0, err
    assert any(tmp_path.iterdir())


# --- the .vtp reader -----------------------------------------------------------------------------

TRIANGLE = """<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1">
 <PolyData>
  <Piece NumberOfPoints="{n}" NumberOfPolys="{p}">
   <Points><DataArray type="Float32" NumberOfComponents="3" format="{fmt}">{points}</DataArray></Points>
   <Polys>
    <DataArray type="Int32" Name="connectivity" format="ascii">{connectivity}</DataArray>
    <DataArray type="Int32" Name="offsets" format="ascii">{offsets}</DataArray>
   </Polys>
  </Piece>
 </PolyData>
</VTKFile>
"""
SQUARE = {"n": 4, "p": 1, "fmt": "ascii", "points": "0 0 0 1 0 0 1 1 0 0 1 0", "connectivity": "0 1 2 3",
          "offsets": "4"}


def test_vtp_square_is_fanned_into_two_triangles(tmp_path):
    path = tmp_path / "square.vtp"
    path.write_text(TRIANGLE.format(**SQUARE))
    vertices, faces = read_vtp(path)
    assert vertices.shape == (4, 3) and faces.tolist() == [[0, 1, 2], [0, 2, 3]]


@needs_model
def test_vtp_reads_opensim_meshes():
    vertices, faces = read_vtp(RAJAGOPAL.parent / "Geometry" / "r_femur.vtp")
    assert vertices.shape == (132, 3) and faces.shape == (265, 3)
    assert vertices[:, 1].min() == pytest.approx(-0.43, abs=0.005)  # metres, +Y along the femur


@needs_model
def test_vtp_written_reads_back_in_gaitexport_and_opensim(tmp_path):
    """A bone written by vtp_text (Rajagopal's femur) reads back through read_vtp and through Simbody's
    own VTP reader (OpenSim 4.6's PolygonalMesh): the same 132 points within the 1e-7 m written, the same triangles."""
    from gaitexport.io.vtp import vtp_text

    vertices, faces = read_vtp(RAJAGOPAL.parent / "Geometry" / "r_femur.vtp")
    path = tmp_path / "femur.vtp"
    path.write_text(vtp_text(vertices, faces))
    again, again_faces = read_vtp(path)
    assert np.abs(again - vertices).max() <= 0.5e-7 + 1e-12 and np.array_equal(again_faces, faces)
    assert vtp_text(again, again_faces) == path.read_text()  # what it writes, it writes again the same
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    mesh = opensim.PolygonalMesh()
    mesh.loadFile(str(path))
    assert (mesh.getNumVertices(), mesh.getNumFaces()) == (len(vertices), len(faces))
    read = np.array([[mesh.getVertexPosition(k).get(i) for i in range(3)] for k in range(mesh.getNumVertices())])
    assert np.abs(read - vertices).max() <= 0.5e-7 + 1e-12
    corners = np.array([[mesh.getFaceVertex(f, c) for c in range(3)] for f in range(mesh.getNumFaces())])
    assert np.array_equal(corners, faces)


@pytest.mark.parametrize("change, message", [
    ({"fmt": "binary"}, "format 'binary' is not read"),
    ({"n": 5}, "12 numbers for 5 points"),
    ({"connectivity": "0 1 2 9"}, "names a point beyond the 4 points"),
    ({"offsets": "2"}, "do not cut the connectivity"),
    ({"points": "0 0 0 1 0 0 1 1 nan 0 1 0"}, "not finite"),
    ({"points": "0 0 0 1 0 0 1 1 x 0 1 0"}, "is not a list of numbers"),
    ({"n": 10**9}, "is outside 0-2000000"),
    ({"p": 3}, "1 polygons listed for 3 declared"),
    ({"connectivity": "0 1 -2 3"}, "not a non-negative integer"),
])
def test_vtp_errors_are_one_line(tmp_path, change, message):
    path = tmp_path / "bad.vtp"
    path.write_text(TRIANGLE.format(**{**SQUARE, **change}))
    with pytest.raises(SkeletonError) as error:
        read_vtp(path)
    assert message in error.value.one_line() and "\n" not in error.value.one_line()


@pytest.mark.parametrize("text, message", [
    ("<VTKFile type='PolyData'><PolyData>", "not valid XML"),
    ("<!DOCTYPE x [<!ENTITY a 'b'>]><VTKFile/>", "document type and entity declarations are not allowed"),
    ("<VTKFile type='UnstructuredGrid'/>", "not a VTK PolyData file"),
    ("<VTKFile type='PolyData'><PolyData/></VTKFile>", "0 pieces"),
])
def test_vtp_not_polydata(tmp_path, text, message):
    path = tmp_path / "bad.vtp"
    path.write_text(text)
    code, _, err = run(["measure", "--mesh", f"femur_l={path}", "--mesh", f"tibia_l={path}"])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0]


@needs_model
def test_measure_vtp_files_in_opensim_axes():
    """Loose .vtp bones in their body frames: measured, with the tibia's knee estimated and said so."""
    geometry = RAJAGOPAL.parent / "Geometry"
    code, out, err = run(["measure", "--mesh", f"femur_r={geometry / 'r_femur.vtp'}",
                          "--mesh", f"tibia_r={geometry / 'r_tibia.vtp'}", "--json"])
    assert code == 0
    femur = float(re.search(r'"right": ([0-9.]+)', out[out.index("femur_cm"):]).group(1))
    assert femur == pytest.approx(TRUTH_CM["femur"], abs=1.0)
    assert "no lateral malleolus" in err and "not in place under its femur" in err


@pytest.mark.parametrize("edit, message", [
    (lambda t: "<OpenSimDocument><Model", "not valid XML"),
    (lambda t: "<Something/>", "not an OpenSim model"),
    (lambda t: t.replace('name="walker_knee_r"', 'name="walker_knee_r_"').replace("/bodyset/tibia_r<", "/bodyset/nothing<"),
     "no knee, ankle joint on the right side"),
    (lambda t: t.replace("<x> 0 0.174533", "<x> zero 0.174533", 1), "cannot be posed"),
    (lambda t: t.replace("<axis>0 0 1</axis>", "<axis>0 0 0</axis>", 1), "a rotation axis of zero length"),
    (lambda t: t.replace("-0.056276 -0.078490000000000004 0.077259999999999995", "1 2", 1), "holds 2 numbers, not 3"),
])
@needs_model
def test_bad_osim_one_line_exit_2(tmp_path, edit, message):
    path = tmp_path / "bad.osim"
    path.write_text(edit(RAJAGOPAL.read_text()))
    code, _, err = run(["measure", str(path)])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err
