"""In the user's own tools: the OpenSim model and events (.osim, .sto), C3D virtual markers and
events (.c3d), the browser view (.html).

The model is replayed twice: by OpenSim's API where it is installed, and by this module's own
forward kinematics of the written XML (independent of the writer and of gaitexport's readers)."""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

from gaitexport.capture.mot import read_mot
from gaitexport.database.document import load_database
from gaitexport.export import FORMATS, write_assets
from gaitexport.export.events import gait_events
from gaitexport.export.osim import EVENT_COLUMNS
from gaitexport.method.feet import CONTACT_HEIGHT
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import default_step_spacing
from gaitexport.pipeline import RunSettings, generate, record_of
from gaitexport.targets import load_target
from gaitexport.targets.descriptor import load_descriptor
from gaitexport.units import MM

from paths import FIXTURES

DATABASE = load_database()
REPLAY_TOLERANCE = 1 * MM
"""Largest distance between a replayed joint centre and the walk's, metres."""
EVENT_RESOLUTION = 2e-8
"""Event times are written to 1e-8 s: two roundings."""
TO_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Internal (x forward, y left, z up) -> OpenSim (X forward, Y up, Z right)."""


def _walk(name: str):
    target, _ = load_target(FIXTURES / name)
    step, spacing = default_step_spacing(DATABASE, target.skeleton)
    walk = generate(DATABASE, target, Hypotheses(step=step, spacing=spacing), RunSettings(cycles=2))
    return walk, record_of(walk, DATABASE)


@pytest.fixture(scope="module", params=["man1.json", "lucy.glb"])
def written(request, tmp_path_factory):
    """A Gait2392-sized walk of a descriptor (man1: generated bones) and a Lucy-sized one measured from
    her bones (lucy.glb), written as osim, mot, c3d, html, and the usda, glb and csv to compare them with:
    the walk, its record, and its files by suffix ("events" for the .sto, "all": every path written)."""
    walk, record = _walk(request.param)
    stem = Path(request.param).stem
    paths = write_assets(walk, record, tmp_path_factory.mktemp(stem) / stem,
                         ["osim", "mot", "c3d", "html", "usda", "glb", "csv"])
    named = {p.suffix if "_events" not in p.name else "events": p for p in paths if p.suffix != ".vtp"}
    return walk, record, {**named, "all": paths}


def _world_centres(walk, field: str) -> np.ndarray:
    """(n_frames, 3) a joint centre of the walk in the world, OpenSim axes, metres."""
    return (walk.root + getattr(walk.chain, field)) @ TO_OPENSIM.T


# --- the model's forward kinematics, from its XML -------------------------------------------------

def _rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about ``axis`` (normalised) by ``angle`` (n,) radians."""
    x, y, z = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def _offset(frame: ElementTree.Element) -> np.ndarray:
    matrix = np.eye(4)
    for axis, angle in zip(np.eye(3), np.array(frame.findtext("orientation").split(), float)):
        matrix[:3, :3] = matrix[:3, :3] @ _rotation(axis, np.array([angle]))[0]
    matrix[:3, 3] = np.array(frame.findtext("translation").split(), float)
    return matrix


def _function(axis: ElementTree.Element, coordinates: dict[str, np.ndarray], n: int) -> np.ndarray:
    function = next(child for child in axis if child.get("name") == "function")
    if function.tag == "Constant":
        return np.full(n, float(function.findtext("value")))
    assert function.tag == "LinearFunction", f"the model's FK here evaluates no {function.tag}"
    slope, intercept = (float(v) for v in function.findtext("coefficients").split())
    return slope * coordinates.get((axis.findtext("coordinates") or "").strip(), np.zeros(n)) + intercept


def _joint_transform(joint: ElementTree.Element, coordinates: dict[str, np.ndarray], n: int) -> np.ndarray:
    """(n, 4, 4) the child frame in the parent frame: rotations in order, then translations in the parent."""
    matrix = np.tile(np.eye(4), (n, 1, 1))
    for axis in joint.iterfind("SpatialTransform/TransformAxis"):
        direction = np.array(axis.findtext("axis").split(), float)
        value = _function(axis, coordinates, n)
        if axis.get("name").startswith("rotation"):
            matrix[:, :3, :3] = matrix[:, :3, :3] @ _rotation(direction, value)
        else:
            matrix[:, :3, 3] += value[:, None] * direction / np.linalg.norm(direction)
    return matrix


def model_joint_centres(osim_path, coordinates: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """(n, 3) ground position of every joint's child frame, for the given coordinate values."""
    model = ElementTree.parse(osim_path).getroot().find("Model")
    bodies, centres = {"ground": np.tile(np.eye(4), (n, 1, 1))}, {}
    pending = list(model.iterfind("JointSet/objects/*"))
    while pending:
        for joint in list(pending):
            frames = {f.get("name"): f for f in joint.iterfind("frames/PhysicalOffsetFrame")}
            parent_frame, child_frame = frames[joint.findtext("socket_parent_frame")], frames[joint.findtext("socket_child_frame")]
            parent = parent_frame.findtext("socket_parent").rsplit("/", 1)[-1]
            if parent not in bodies:
                continue
            child = child_frame.findtext("socket_parent").rsplit("/", 1)[-1]
            placed = bodies[parent] @ _offset(parent_frame) @ _joint_transform(joint, coordinates, n)
            centres[joint.get("name")] = placed[:, :3, 3]
            bodies[child] = placed @ np.linalg.inv(_offset(child_frame))
            pending.remove(joint)
    return centres


def test_the_model_replays_the_walk_by_its_own_kinematics(written):
    walk, _, paths = written
    time, coordinates, _ = read_mot(paths[".mot"])
    assert len(time) == len(walk.time)
    centres = model_joint_centres(paths[".osim"], coordinates, len(time))
    for joint, field in (("knee_r", "knee_right"), ("ankle_r", "ankle_right"), ("knee_l", "knee_left"),
                         ("ankle_l", "ankle_left"), ("hip_r", "hip_right"), ("hip_l", "hip_left")):
        error = np.linalg.norm(centres[joint] - _world_centres(walk, field), axis=1).max()
        assert error < REPLAY_TOLERANCE, f"{joint}: {error / MM:.3f} mm"


def test_opensim_opens_the_model_with_the_motion(written):
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    walk, _, paths = written
    model = opensim.Model(str(paths[".osim"]))
    state = model.initSystem()
    assert opensim.TimeSeriesTable(str(paths[".mot"])).getNumRows() == len(walk.time)
    joints = {"knee_r": "knee_right", "ankle_r": "ankle_right", "knee_l": "knee_left", "ankle_l": "ankle_left"}
    replayed = {joint: np.zeros((len(walk.time), 3)) for joint in joints}
    for k in _replayed(opensim, model, state, paths[".mot"]):
        for joint in joints:
            position = model.getJointSet().get(joint).getChildFrame().getPositionInGround(state)
            replayed[joint][k] = [position.get(i) for i in range(3)]
    for joint, field in joints.items():
        error = np.linalg.norm(replayed[joint] - _world_centres(walk, field), axis=1).max()
        assert error < REPLAY_TOLERANCE, f"{joint}: {error / MM:.3f} mm"


# --- the model in OpenSim 4.6: its meshes, its coordinates, its feet --------------------------------

FEET_TOLERANCE = 0.01 * MM
"""Largest distance between a point of the model replayed by OpenSim and the same point in the USD or
glTF asset (float32 there), metres."""
FLOOR_TOLERANCE = 1 * MM
"""Largest height above or below OpenSim's floor (Y = 0) of a foot that stands on it, metres."""
BOX_CORNER_DEPTH = 3 * MM
"""Deepest a corner of a generated foot box may go below the floor in the replay: the box is wider than
the sole line the walk keeps on the ground (36 % of the foot's length), so it dips when the foot rolls."""


def _opensim(paths):
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    model = opensim.Model(str(paths[".osim"]))
    return opensim, model, model.initSystem()


def _pose(model, state, body: str) -> tuple[np.ndarray, np.ndarray]:
    """A body's (3, 3) rotation and (3,) origin in OpenSim's ground."""
    transform = model.getBodySet().get(body).getTransformInGround(state)
    rotation = np.array([[transform.R().get(i, j) for j in range(3)] for i in range(3)])
    return rotation, np.array([transform.p().get(i) for i in range(3)])


def _opensim_meshes(opensim, model, state) -> dict[str, list[tuple[Path, np.ndarray]]]:
    """Body -> its meshes as OpenSim finds them (its own search for the file) and Simbody reads them:
    (file found, (n, 3) vertices in the body's frame, scaled, metres)."""

    class Found(opensim.DecorativeGeometryImplementation):
        def implementMeshFileGeometry(self, geometry):
            self.file, self.scale = geometry.getMeshFile(), geometry.getScaleFactors()

    meshes = {}
    for body in model.getBodySet():
        for index in range(body.getPropertyByName("attached_geometry").size()):
            decorations = opensim.ArrayDecorativeGeometry()
            body.get_attached_geometry(index).generateDecorations(True, opensim.ModelDisplayHints(), state, decorations)
            assert decorations.size() == 1, f"OpenSim found no file for a mesh of {body.getName()}"
            found = Found()
            decorations.getElt(0).implementGeometry(found)
            mesh = opensim.PolygonalMesh()
            mesh.loadFile(found.file)
            vertices = np.array([[mesh.getVertexPosition(k).get(i) for i in range(3)] for k in range(mesh.getNumVertices())])
            meshes.setdefault(body.getName(), []).append(
                (Path(found.file), vertices * np.array([found.scale.get(i) for i in range(3)])))
    return meshes


def _replayed(opensim, model, state, mot: Path):
    """Each row of the .mot set on the model (OpenSim's TimeSeriesTable, degrees to radians for the
    rotations), the state realised: yields the row's index."""
    table = opensim.TimeSeriesTable(str(mot))
    labels, coordinates = list(table.getColumnLabels()), model.getCoordinateSet()
    for k in range(table.getNumRows()):
        row = table.getRowAtIndex(k)
        for index, label in enumerate(labels):
            coordinate = coordinates.get(label)
            rotational = coordinate.getMotionType() == opensim.Coordinate.Rotational
            coordinate.setValue(state, np.radians(row[index]) if rotational else row[index], False)
        model.realizePosition(state)
        yield k


def _usd_skeleton(path: Path):
    """The written USD's skeleton as UsdSkel computes it: its query and joint names."""
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Skeleton")))
    return stage, query, [str(name) for name in query.GetJointOrder()]


def _usd_bones(stage, query, frame: int) -> dict[str, np.ndarray]:
    """Bone name -> (n, 3) its points at a frame, skinned by UsdSkel's own skinning transforms (each
    bone rigidly bound to one joint), metres, internal axes (the stage is Z up)."""
    from pxr import UsdGeom, UsdSkel

    transforms = np.array([np.array(m) for m in query.ComputeSkinningTransforms(frame)])
    bones = {}
    for prim in stage.GetPrimAtPath("/Walk/Bones").GetChildren():
        joint = UsdSkel.BindingAPI(prim).GetJointIndicesPrimvar().Get()[0]
        points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)
        bones[prim.GetName()] = (np.c_[points, np.ones(len(points))] @ transforms[joint])[:, :3]
    return bones


def test_every_mesh_the_model_names_is_beside_it(written):
    """Each mesh_file of the written .osim is a file of the set written, in Geometry/ beside it; OpenSim's own
    search finds each there and Simbody's reader reads it as gaitexport's does."""
    from gaitexport.io.vtp import read_vtp

    walk, _, paths = written
    folder = paths[".osim"].parent
    named = [m.findtext("mesh_file") for m in ElementTree.parse(paths[".osim"]).getroot().iter("Mesh")]
    assert len(named) == 9 == len(set(named))  # pelvis, femora, tibiae, feet, toes
    assert {folder / "Geometry" / name for name in named} == {p for p in paths["all"] if p.suffix == ".vtp"}
    opensim, model, state = _opensim(paths)
    meshes = _opensim_meshes(opensim, model, state)
    assert sorted(meshes) == sorted(["pelvis", *(f"{b}_{s}" for b in ("femur", "tibia", "calcn", "toes") for s in "rl")])
    for files in meshes.values():
        for found, vertices in files:
            assert found.parent == folder / "Geometry", found
            assert np.abs(read_vtp(found)[0] - vertices).max() < 1e-9


def test_every_unlocked_coordinate_of_the_model_is_a_column_of_the_mot(written):
    walk, _, paths = written
    opensim, model, _ = _opensim(paths)
    coordinates = model.getCoordinateSet()
    free = {coordinates.get(k).getName() for k in range(coordinates.getSize()) if not coordinates.get(k).get_locked()}
    columns = list(opensim.TimeSeriesTable(str(paths[".mot"])).getColumnLabels())
    assert len(free) == 27 and set(columns) == free and len(columns) == len(free)


def test_opensim_replays_the_bones_of_the_usd(written):
    """Every vertex of every bone, at every frame: OpenSim's replay of the .mot against UsdSkel's skinning
    of the USD written beside it (two readers, two files, the same points)."""
    walk, _, paths = written
    opensim, model, state = _opensim(paths)
    meshes = _opensim_meshes(opensim, model, state)
    stage, query, _ = _usd_skeleton(paths[".usda"])
    worst = 0.0
    for k in _replayed(opensim, model, state, paths[".mot"]):
        usd = _usd_bones(stage, query, k)
        for body, files in meshes.items():
            rotation, origin = _pose(model, state, body)
            for found, vertices in files:
                bone = found.stem.rsplit("_", 1)[-1]  # <stem>_<bone>.vtp
                worst = max(worst, np.abs((vertices @ rotation.T + origin) @ TO_OPENSIM - usd[bone]).max())
    assert worst < FEET_TOLERANCE, f"{worst / MM:.4f} mm"


def test_opensim_bends_the_toes_and_sets_the_heels_on_its_floor_as_the_glb(written):
    """The heel, ball and toe tip of each foot, placed in OpenSim's calcaneus and toes bodies where the glb
    has them at the first frame, follow the glb's (gaitexport's reader of the written file) at every frame;
    where the glb's heel is on the ground (within the walk's contact height), OpenSim's is on its floor (Y = 0)."""
    from gaitexport.export.gltf import joint_positions

    walk, _, paths = written
    opensim, model, state = _opensim(paths)
    _, joints = joint_positions(paths[".glb"])
    stations, worst, heels = {}, 0.0, {"L": [], "R": []}
    mtp = read_mot(paths[".mot"])[1]
    assert max(np.ptp(mtp["mtp_angle_r"]), np.ptp(mtp["mtp_angle_l"])) > np.radians(5)  # the toes do bend
    for k in _replayed(opensim, model, state, paths[".mot"]):
        for letter in "LR":
            for point, body in (("Heel", "calcn"), ("Ball", "calcn"), ("Toe", "toes")):
                rotation, origin = _pose(model, state, f"{body}_{letter.lower()}")
                glb = TO_OPENSIM @ joints[f"{point}{letter}"][k]
                station = stations.setdefault((point, letter), rotation.T @ (glb - origin))
                placed = rotation @ station + origin
                worst = max(worst, np.linalg.norm(placed - glb))
                if point == "Heel" and joints[f"Heel{letter}"][k, 2] <= CONTACT_HEIGHT:
                    heels[letter].append(placed[1])
    assert worst < FEET_TOLERANCE, f"{worst / MM:.4f} mm"
    for letter, heights in heels.items():
        # each heel is on the ground (the walk's contact height) from its strike to its rise: at 24 fps man1's
        # heels are down 10-13 of 54 frames, Lucy's 13-14 (about a fifth of the cycle; Perry: the heel rises at
        # about 30 % of it), and on OpenSim's floor there
        assert len(heights) >= 0.15 * len(walk.time), letter
        assert np.max(heights) < CONTACT_HEIGHT + FLOOR_TOLERANCE and np.min(heights) > -FLOOR_TOLERANCE, letter


def test_the_default_pose_stands_on_opensims_floor(written):
    """At the model's default pose each foot's lowest vertex (its calcaneus and toes meshes, as OpenSim finds
    and places them) is on the floor, and over the replay no foot goes more than a box corner's depth below."""
    walk, _, paths = written
    opensim, model, state = _opensim(paths)
    meshes = _opensim_meshes(opensim, model, state)

    def lowest(side: str) -> float:
        heights = []
        for body in (f"calcn_{side}", f"toes_{side}"):
            rotation, origin = _pose(model, state, body)
            heights += [float((vertices @ rotation.T + origin)[:, 1].min()) for _, vertices in meshes[body]]
        return min(heights)

    model.realizePosition(state)
    for side in "rl":
        assert abs(lowest(side)) < FLOOR_TOLERANCE, f"{side}: {lowest(side) / MM:.2f} mm"
    deepest = min(min(lowest("r"), lowest("l")) for _ in _replayed(opensim, model, state, paths[".mot"]))
    assert -BOX_CORNER_DEPTH < deepest < FLOOR_TOLERANCE, f"{deepest / MM:.2f} mm"


def test_the_model_is_scaled_to_the_target(written):
    walk, _, paths = written
    skeleton = walk.target.skeleton
    rest = walk.target.skeleton.rest_angles()
    n = 1
    model = ElementTree.parse(paths[".osim"]).getroot().find("Model")
    zero = {c.get("name"): np.zeros(n) for c in model.iter("Coordinate")}
    centres = model_joint_centres(paths[".osim"], zero, n)
    assert np.linalg.norm(centres["hip_r"] - centres["hip_l"]) == pytest.approx(skeleton.hip_spacing, abs=1e-9)
    assert np.linalg.norm(centres["knee_r"] - centres["hip_r"]) == pytest.approx(skeleton.femur_right, abs=1e-9)
    assert np.linalg.norm(centres["ankle_l"] - centres["knee_l"]) == pytest.approx(skeleton.tibia_left, abs=1e-9)
    assert "CC BY" in model.findtext("credits") or "CCBY" in model.findtext("credits")
    assert not list(model.iterfind("ForceSet/objects/*")), "the template carries no muscle"
    defaults = {c.get("name"): float(c.findtext("default_value")) for c in model.iter("Coordinate")}
    assert defaults["knee_angle_r"] == pytest.approx(rest[6], abs=1e-9)


def test_events_alternate_and_match_the_record(written):
    walk, record, paths = written
    time, columns, _ = read_mot(paths["events"])
    assert [c for c in columns if c != "time"] == list(EVENT_COLUMNS)
    table = np.column_stack([columns[c] for c in EVENT_COLUMNS])
    assert np.all(table.sum(axis=1) == 1) and np.all(np.diff(time) > 0)
    duration = walk.retargeted.duration
    strikes = {side: time[columns[f"{side}_foot_strike"] == 1] for side in ("left", "right")}
    offs = {side: time[columns[f"{side}_foot_off"] == 1] for side in ("left", "right")}
    for side in ("left", "right"):
        assert len(strikes[side]) == walk.cycles and len(offs[side]) == walk.cycles
        np.testing.assert_allclose(np.diff(strikes[side]), duration, atol=EVENT_RESOLUTION)
    # Left and right strike about half a cycle apart (each side's events are read from its own foot: Lucy's
    # are 1 ms from symmetric); the double support starts at a strike and ends at a foot off.
    assert abs(abs(strikes["left"][0] - strikes["right"][0]) - 0.5 * duration) < 0.01 * duration
    recorded = sorted(e["time_s"] for e in record["metrics"]["events"])
    np.testing.assert_allclose(time, recorded, atol=EVENT_RESOLUTION)  # the record's events are the .sto's
    # Where the record says a double support starts, both feet of the written glb are on the ground (a
    # contact point within the contact height, at the frame before or after: the feet move between frames).
    from gaitexport.export.gltf import joint_positions

    glb_time, joints = joint_positions(paths[".glb"])
    lowest = {letter: np.min([joints[f"{point}{letter}"][:, 2] for point in ("Heel", "Ball", "Toe")], axis=0)
              for letter in "LR"}
    for start in (a * duration for a, _ in record["metrics"]["double_support"]):
        near = np.argsort(np.abs(glb_time - start))[:2]
        for letter, heights in lowest.items():
            assert heights[near].min() <= CONTACT_HEIGHT + 1e-4, (letter, start, heights[near])
    # At each strike the striking ankle is in front of the other.
    for event in gait_events(walk):
        left, right = walk.retargeted.ankles_at(np.array([event.time]))
        front = "left" if left[0, 0] > right[0, 0] else "right"
        if event.kind == "foot_strike":
            assert front == event.side


def _c3d_tolerance_mm(positions_mm: np.ndarray) -> float:
    """Largest difference between a marker read back and the walk's, millimetres: the positions kept to
    1e-7 m (0.5e-4 mm) and stored as float32 millimetres (half a unit in the last place of the largest)."""
    return 0.5e-4 + float(np.abs(positions_mm).max()) * 2.0**-24 + 1e-9


C3D_TIME_TOLERANCE = 1e-5
"""Largest difference between an event time read back and the walk's, seconds (float32 seconds, well
within a frame)."""
USD_TOLERANCE_MM = 1e-3
"""Largest difference between a C3D marker and the same point in the USD (float32 metres there), millimetres."""
C3D_MARKERS = ["PELVIS", "LHJC", "RHJC", "LKJC", "RKJC", "LAJC", "RAJC", "LHEE", "RHEE", "LTOE", "RTOE", "LMT5", "RMT5"]


def _read_c3d(path):
    import warnings

    import c3d

    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "No analog data found in file."
        reader = c3d.Reader(handle)
        points = np.array([p[:, :4] for _, p, _ in reader.read_frames()])
        strings = {name: [s.strip() for s in reader.get(f"EVENT:{name}").string_array]
                   for name in ("LABELS", "CONTEXTS", "DESCRIPTIONS")}
        meta = {"rate": reader.point_rate, "units": reader.get("POINT:UNITS").string_value.strip(),
                "labels": [s.strip() for s in reader.point_labels], "first": reader.first_frame,
                "times": np.asarray(reader.get("EVENT:TIMES").float_array, float).reshape(-1, 2),
                "used": reader.get("EVENT:USED").int16_value,
                "legs": [reader.get(f"PROCESSING:{side}LEGLENGTH").float_value for side in "LR"]}
    return points, strings, meta


def _expected_events(walk):
    return [(e.side.capitalize(), {"foot_strike": "Foot Strike", "foot_off": "Foot Off"}[e.kind], e.time)
            for e in gait_events(walk)]


def test_c3d_round_trip(written):
    from gaitexport.export.c3d import marker_positions

    walk, _, paths = written
    points, strings, meta = _read_c3d(paths[".c3d"])
    assert meta["rate"] == walk.fps and meta["units"] == "mm" and meta["first"] == 1
    assert meta["labels"] == C3D_MARKERS
    assert points.shape == (len(walk.time), len(C3D_MARKERS), 4) and np.all(points[..., 3] >= 0)
    expected = marker_positions(walk) / MM
    assert np.abs(points[..., :3] - expected).max() <= _c3d_tolerance_mm(expected)
    assert np.abs(points[:, 0, :3] - walk.root / MM).max() <= _c3d_tolerance_mm(expected)
    events = _expected_events(walk)
    assert meta["used"] == len(events)
    times = 60 * meta["times"][:, 0] + meta["times"][:, 1]
    assert list(zip(strings["CONTEXTS"], strings["LABELS"])) == [(side, label) for side, label, _ in events]
    assert np.abs(times - [t for *_, t in events]).max() < C3D_TIME_TOLERANCE
    assert set(strings["DESCRIPTIONS"]) == {"The instant the heel strikes the ground", "The instant the toe leaves the ground"}
    skeleton = walk.target.skeleton
    np.testing.assert_allclose(meta["legs"], [skeleton.leg_left / MM, skeleton.leg_right / MM], atol=1e-3)


def test_c3d_reads_in_ezc3d_with_four_events_per_cycle_and_the_legs(written):
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d (pip ezc3d) is not installed")
    from gaitexport.export.c3d import marker_positions

    walk, record, paths = written
    document = ezc3d.c3d(str(paths[".c3d"]))
    parameters = document["parameters"]
    assert parameters["POINT"]["LABELS"]["value"] == C3D_MARKERS
    assert parameters["POINT"]["RATE"]["value"][0] == walk.fps
    points = document["data"]["points"][:3].transpose(2, 1, 0)
    expected = marker_positions(walk) / MM
    assert np.abs(points - expected).max() <= _c3d_tolerance_mm(expected)
    events = _expected_events(walk)
    assert parameters["EVENT"]["LABELS"]["value"] == [label for _, label, _ in events]
    assert parameters["EVENT"]["CONTEXTS"]["value"] == [side for side, _, _ in events]
    times = parameters["EVENT"]["TIMES"]["value"]
    times = 60 * times[0] + times[1]
    assert np.abs(times - [t for *_, t in events]).max() < C3D_TIME_TOLERANCE
    duration = record["timing"]["duration_s"]
    for cycle in range(walk.cycles):  # each cycle of the clip holds its four events, one of each
        within = [(side, label) for (side, label, _), t in zip(events, times) if cycle * duration <= t < (cycle + 1) * duration]
        assert sorted(within) == sorted((side, label) for side in ("Left", "Right") for label in ("Foot Strike", "Foot Off"))
    legs = [parameters["PROCESSING"][f"{side}LegLength"]["value"][0] for side in "LR"]  # Plug-in Gait's names, its case
    skeleton = walk.target.skeleton
    np.testing.assert_allclose(legs, [skeleton.leg_left / MM, skeleton.leg_right / MM], atol=1e-3)


def test_the_c3d_markers_are_where_the_usd_has_the_joints_and_the_feet(written):
    """ezc3d's markers against UsdSkel's joints of the USD written beside it: the joint centres and the heels
    (HEE) at the rig's joints, the toe markers (TOE) at the balls, the fifth metatarsal heads (MT5) half the
    foot's width (36 % of its length: heel to ball plus ball to tip, in the USD) lateral of the ball."""
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d (pip ezc3d) is not installed")
    walk, _, paths = written
    document = ezc3d.c3d(str(paths[".c3d"]))
    markers = dict(zip(document["parameters"]["POINT"]["LABELS"]["value"],
                       document["data"]["points"][:3].transpose(1, 2, 0) * MM))
    _, query, names = _usd_skeleton(paths[".usda"])
    transforms = np.array([[np.array(m) for m in query.ComputeJointSkelTransforms(k)] for k in range(len(walk.time))])
    joint = {name.rsplit("/", 1)[-1]: transforms[:, index] for index, name in enumerate(names)}  # row vectors: [3, :3] the origin
    at = {"PELVIS": "Pelvis", **{f"{s}{what}": f"{part}{s}" for s in "LR" for what, part in
                                (("HJC", "Hip"), ("KJC", "Knee"), ("AJC", "Ankle"), ("HEE", "Heel"), ("TOE", "Ball"))}}
    worst = max(np.abs(markers[label] - joint[name][:, 3, :3]).max() for label, name in at.items())
    for side, sign in (("L", 1.0), ("R", -1.0)):
        heel, ball, toe = (joint[f"{part}{side}"][:, 3, :3] for part in ("Heel", "Ball", "Toe"))
        length = np.linalg.norm(ball - heel, axis=1) + np.linalg.norm(toe - ball, axis=1)
        lateral = sign * joint[f"Ball{side}"][:, 1, :3]  # the ball's y axis (left), its lateral side
        mt5 = ball + (0.5 * 0.36 * length)[:, None] * lateral
        worst = max(worst, np.abs(markers[f"{side}MT5"] - mt5).max())
    assert worst < USD_TOLERANCE_MM * MM, f"{worst / MM:.5f} mm"


CHROMIUM = Path("/usr/bin/chromium")
needs_chromium = pytest.mark.skipif(not CHROMIUM.is_file(), reason=f"no headless browser at {CHROMIUM} "
                                    "(Debian: apt-get install chromium)")
_BROWSER_NOISE = re.compile(r"GL Driver Message \(OpenGL, Performance")
"""The one console line the page does not write: SwiftShader's note on reading pixels back (the screenshot)."""
MIN_LEG_PIXELS = 1000
"""Fewest coloured (bone or poulaine) pixels in an 800 x 600 view of the walk."""


def _chromium(tmp_path: Path, url: str, *options: str) -> tuple[str, list[str]]:
    """Run headless Chromium offline on ``url``: its standard output and the page's console lines."""
    command = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
               "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
               f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
               "--window-size=800,600", "--virtual-time-budget=3000", *options, url]
    done = subprocess.run(command, capture_output=True, timeout=120, cwd=tmp_path)
    # split at newlines only: a console line quoting binary bytes (a form feed, 0x0c) stays one line
    console = [line for line in done.stderr.decode("utf-8", "replace").split("\n") if ":CONSOLE" in line]
    return done.stdout.decode("utf-8", "replace"), console


def _status(dom: str) -> str | None:
    match = re.search(r'<body[^>]*data-status="([a-z]+)"', dom)
    return match[1] if match else None


def _leg_mask(png: Path) -> np.ndarray:
    """(height, width) bool: the coloured pixels (bones, poulaines), not the grey background, grid or text."""
    from PIL import Image

    pixels = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    return (pixels.max(axis=2) - pixels.min(axis=2)) > 25


@needs_chromium
def test_the_page_loads_without_a_console_error(written, tmp_path):
    walk, _, paths = written
    dom, console = _chromium(tmp_path, paths[".html"].as_uri() + "#t=0.1", "--dump-dom")
    assert _status(dom) == "ready"
    assert [line for line in console if not _BROWSER_NOISE.search(line)] == []


@needs_chromium
def test_the_check_sees_a_broken_page(written, tmp_path):
    _, _, paths = written
    broken = tmp_path / "broken.html"
    broken.write_text(paths[".html"].read_text().replace('id="walk-glb">Z2xURg', 'id="walk-glb">Z2xURx'))
    dom, console = _chromium(tmp_path, broken.as_uri(), "--dump-dom")
    assert _status(dom) == "error"
    assert any("not valid JSON" in line for line in console)


@needs_chromium
def test_two_times_of_the_walk_differ_where_the_legs_are(written, tmp_path):
    walk, _, paths = written
    duration = walk.retargeted.duration
    masks = []
    for index, fraction in enumerate((0.1, 0.35)):
        shot = tmp_path / f"shot{index}.png"
        _chromium(tmp_path, paths[".html"].as_uri() + f"#t={fraction * duration:.4f}", f"--screenshot={shot}")
        masks.append(_leg_mask(shot))
    assert all(mask.sum() > MIN_LEG_PIXELS for mask in masks), [int(mask.sum()) for mask in masks]
    moved = masks[0] ^ masks[1]
    assert moved.sum() > 0.3 * min(mask.sum() for mask in masks), int(moved.sum())


_MEASURE_HEADER = """<script>
(function () {
  function boxes(id) {
    return Array.from(document.getElementById(id).getClientRects()).map(function (r) { return [r.left, r.top, r.right, r.bottom]; });
  }
  function measure() {
    if (document.body.dataset.status !== "ready") { setTimeout(measure, 20); return; }
    document.body.dataset.layout = JSON.stringify({width: window.innerWidth, title: boxes("title"), time: boxes("time"),
      status: boxes("status"), info: boxes("info"), record: boxes("record")});
  }
  measure();
})();
</script>
</body>"""
"""The tests' own probe, added to a copy of the page: the header's boxes in the page once it is ready."""
LONG_TITLE = "A skeleton with a very long name, " * 12
"""A title of 408 characters: a few lines at 1280 px, a dozen at 500 px."""


def _header_boxes(tmp_path: Path, page: Path, width: int, title: str | None) -> dict:
    """The header's boxes (left, top, right, bottom, CSS pixels) in headless Chromium at ``width`` px,
    the page's title or ``title`` instead."""
    import json

    text = page.read_text()
    if title is not None:
        text = re.sub(r'<span id="title">[^<]*</span>', f'<span id="title">{title}</span>', text, count=1)
    probe = tmp_path / f"probe_{width}_{title is None}.html"
    probe.write_text(text.replace("</body>", _MEASURE_HEADER, 1))
    dom, _ = _chromium(tmp_path, probe.as_uri() + "#t=0.1", "--dump-dom", f"--window-size={width},800")
    match = re.search(r'data-layout="([^"]*)"', dom)
    assert match, f"no layout measured at {width} px"
    return json.loads(match[1].replace("&quot;", '"'))


def _overlap(a: list[float], b: list[float]) -> float:
    """The area two boxes (left, top, right, bottom) share, square pixels."""
    return max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))


@needs_chromium
@pytest.mark.parametrize("width", [1280, 500])  # 500 px: the narrowest window headless Chromium opens
@pytest.mark.parametrize("title", [None, LONG_TITLE], ids=["its title", "a long title"])
def test_the_header_overlaps_nothing_at_any_width(written, tmp_path, width, title):
    """The title, time and status (the "ready" label) against the record's toggle, measured in the page
    by the browser (getClientRects, one box per line of a wrapped text): no two share a pixel, and none
    leaves the window."""
    _, _, paths = written
    layout = _header_boxes(tmp_path, paths[".html"], width, title)
    assert layout["width"] == width and layout["status"] and layout["record"]
    texts = layout["title"] + layout["time"] + layout["status"]
    shared = [_overlap(box, record) for box in texts + layout["info"] for record in layout["record"]]
    assert max(shared) == 0.0, layout
    assert all(0 <= box[0] and box[2] <= width for box in texts + layout["record"]), layout


def test_the_page_carries_the_copyright_and_licence_of_three_js(written):
    """The MIT licence asks for its notice in every copy: the page inlines three.js, and with it the
    licence's text (three@0.187.0's own LICENSE file) and its copyright line."""
    _, _, paths = written
    text = paths[".html"].read_text()
    licence = (Path(__file__).resolve().parents[1] / "gaitexport" / "data" / "viewer" / "LICENSE.three.txt").read_text()
    assert licence.strip() in text and "Copyright \u00a9 2010-2026 three.js authors" in text
    assert "The above copyright notice and this permission notice shall be included in\nall copies" in text
    assert text.index("Copyright \u00a9 2010-2026 three.js authors") < text.index("var THREE=")  # at the head of the script


def test_the_page_is_self_contained(written):
    _, record, paths = written
    text = paths[".html"].read_text()
    assert 0.5e6 < len(text) < 2e6
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", text)
    assert "default-src 'none'" in text and record["database"]["id"] in text


def test_the_formats_are_listed():
    assert {"osim", "c3d", "html"} <= set(FORMATS)


def test_an_input_model_whose_knee_flexes_positive_gets_the_scaled_gait2392(tmp_path):
    """Rajagopal 2016's knee flexes positive (0 to 120 deg), the .mot's negative: the model written
    beside the .mot is then the scaled Gait2392 (said in its credits), which OpenSim replays on the walk."""
    from gaitexport.targets import load_target

    from paths import DATA

    model = DATA / "opensim-models" / "rajagopal" / "Rajagopal2016.osim"
    if not model.is_file():
        pytest.skip(f"the Rajagopal model is not at {model}")
    target, _ = load_target(model)
    step, spacing = default_step_spacing(DATABASE, target.skeleton)
    walk = generate(DATABASE, target, Hypotheses(step=step, spacing=spacing))
    paths = write_assets(walk, record_of(walk, DATABASE), tmp_path / "raj", ["osim", "mot"])
    written = {path.suffix: path for path in paths}
    credits = ElementTree.parse(written[".osim"]).getroot().find("Model/credits").text
    assert credits.startswith("Scaled by gaitexport") and "Gait2392" in credits
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    osim_model = opensim.Model(str(written[".osim"]))
    state = osim_model.initSystem()
    table = opensim.TimeSeriesTable(str(written[".mot"]))
    labels = list(table.getColumnLabels())
    worst = 0.0
    for k in range(table.getNumRows()):
        row = table.getRowAtIndex(k)
        for index, label in enumerate(labels):
            coordinate = osim_model.getCoordinateSet().get(label)
            rotational = coordinate.getMotionType() == opensim.Coordinate.Rotational
            coordinate.setValue(state, np.radians(row[index]) if rotational else row[index], False)
        osim_model.realizePosition(state)
        for joint, field in (("knee_r", "knee_right"), ("ankle_l", "ankle_left")):
            position = osim_model.getJointSet().get(joint).getChildFrame().getPositionInGround(state)
            want = _world_centres(walk, field)[k]
            worst = max(worst, float(np.linalg.norm([position.get(i) - want[i] for i in range(3)])))
    assert worst < REPLAY_TOLERANCE, f"{worst / MM:.3f} mm"


def test_an_input_model_is_written_with_the_meshes_found_beside_it_and_no_other(tmp_path):
    """A user's Gait2392 (OpenSim's own, whose knee flexes negative: written back, not replaced) with one of
    its 20 meshes beside it: the written model names that one, written again in Geometry/ (found there by
    OpenSim, read by Simbody as the original), and none of the 19 missing ones (the ground's treadmill too)."""
    import shutil

    from paths import DATA

    source = DATA / "opensim-models" / "gait2392_millard2012muscle.osim"
    mesh = DATA / "opensim-models" / "rajagopal" / "Geometry" / "r_femur.vtp"
    if not (source.is_file() and mesh.is_file()):
        pytest.skip(f"OpenSim's Gait2392 or Rajagopal's femur mesh is not in {DATA}")
    (tmp_path / "user" / "Geometry").mkdir(parents=True)
    model_path = Path(shutil.copy(source, tmp_path / "user" / "gait2392.osim"))
    shutil.copy(mesh, tmp_path / "user" / "Geometry" / "femur_r.vtp")
    assert len(list(ElementTree.parse(model_path).getroot().iter("Mesh"))) == 20
    target, _ = load_target(model_path)
    walk = generate(DATABASE, target, Hypotheses(step=0.6, spacing=0.1))
    paths = write_assets(walk, record_of(walk, DATABASE), tmp_path / "out" / "g", ["osim"])
    assert [p.relative_to(tmp_path / "out").as_posix() for p in paths] == ["g.osim", "g_events.sto", "Geometry/g_femur_r.vtp"]
    written = ElementTree.parse(paths[0]).getroot()
    assert not written.findtext("Model/credits").startswith("Scaled")  # the user's model, not the scaled Gait2392
    assert [(m.findtext("mesh_file"), m.findtext("scale_factors").split()) for m in written.iter("Mesh")] == [
        ("g_femur_r.vtp", ["1", "1", "1"])]
    opensim, model, state = _opensim({".osim": paths[0]})
    (found, vertices), = _opensim_meshes(opensim, model, state)["femur_r"]
    original = opensim.PolygonalMesh()
    original.loadFile(str(mesh))
    expected = np.array([[original.getVertexPosition(k).get(i) for i in range(3)] for k in range(original.getNumVertices())])
    assert found == paths[2] and np.abs(vertices - expected).max() < 1e-7


def test_every_position_of_the_csv_is_in_the_world_where_the_usd_has_it(written):
    """Root, ankles, heels, balls and toe tips: every position column named in the world frame, and each where
    UsdSkel puts that joint of the USD written beside it (float32 there), at every frame."""
    walk, _, paths = written
    header, *rows = paths[".csv"].read_text().splitlines()
    names = header.split(",")
    table = np.array([[float(v) for v in row.split(",")] for row in rows])
    positions = [name for name in names if name.endswith("_m")]
    assert len(positions) == 27 and all(name.split("_world_")[1] in ("x_m", "y_m", "z_m") for name in positions)
    _, query, joints = _usd_skeleton(paths[".usda"])
    usd = np.array([[np.array(m)[3, :3] for m in query.ComputeJointSkelTransforms(k)] for k in range(len(walk.time))])
    of = {"root": "Pelvis", **{f"{p}_{side}": f"{p.title()}{side[0].upper()}" for p in ("ankle", "heel", "ball", "toe")
                              for side in ("left", "right")}}
    worst = 0.0
    for point, joint in of.items():
        index = next(k for k, name in enumerate(joints) if name.rsplit("/", 1)[-1] == joint)
        columns = [names.index(f"{point}_world_{axis}_m") for axis in "xyz"]
        worst = max(worst, np.abs(table[:, columns] - usd[:, index]).max())
    assert worst < USD_TOLERANCE_MM * MM, f"{worst / MM:.5f} mm"


def _gltf_last_keys(document) -> set[float]:
    """The last key time (s) of every sampler of a glTF document (pygltflib's), decoded from its buffer."""
    blob = document.binary_blob()
    last = set()
    for animation in document.animations:
        for sampler in animation.samplers:
            accessor = document.accessors[sampler.input]
            view = document.bufferViews[accessor.bufferView]
            start = view.byteOffset + accessor.byteOffset
            keys = np.frombuffer(blob[start:start + 4 * accessor.count], dtype="<f4")
            assert keys[-1] == accessor.max[0], "an accessor's max is not its last key"
            last.add(float(keys[-1]))
    return last


def _last_times(paths: dict) -> dict[str, float]:
    """The last time (s) of the animation or table each written format holds, read by others' readers:
    pxr (the USD's end time code and its attributes' last samples), pygltflib (the glb's and the html's
    glb: every sampler's last key), OpenSim (the .mot), ezc3d (the C3D's frames at its rate), the CSV's
    last row; and the .sto's last event."""
    import base64

    import ezc3d
    import pygltflib
    from pxr import Usd

    stage = Usd.Stage.Open(str(paths[".usda"]))
    rate = stage.GetTimeCodesPerSecond()
    samples = {a.GetTimeSamples()[-1] for prim in stage.Traverse() for a in prim.GetAttributes() if a.GetNumTimeSamples()}
    assert samples == {stage.GetEndTimeCode()}, samples
    glb = _gltf_last_keys(pygltflib.GLTF2().load_binary(str(paths[".glb"])))
    embedded = re.search(r'id="walk-glb">([^<]*)<', paths[".html"].read_text())[1]
    html = _gltf_last_keys(pygltflib.GLTF2.load_from_bytes(base64.b64decode(embedded)))
    assert len(glb) == 1 and html == glb, (glb, html)
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    c3d = ezc3d.c3d(str(paths[".c3d"]))
    frames = c3d["header"]["points"]["last_frame"] - c3d["header"]["points"]["first_frame"] + 1
    return {"usd": stage.GetEndTimeCode() / rate, "glb": glb.pop(), "html": html.pop(),
            "mot": opensim.TimeSeriesTable(str(paths[".mot"])).getIndependentColumn()[-1],
            "c3d": (frames - 1) / c3d["header"]["points"]["frame_rate"],
            "csv": float(paths[".csv"].read_text().splitlines()[-1].split(",")[0]),
            "sto": read_mot(paths["events"])[0][-1]}


def _assert_same_last_frame(walk, paths) -> None:
    last = _last_times(paths)
    events = last.pop("sto")
    assert events <= walk.time[-1] + 1e-8, (events, walk.time[-1])  # no event after the last frame
    for name, time in last.items():  # float32 in the glTF, 1e-8 s in the tables
        assert time == pytest.approx(walk.time[-1], abs=1e-7), (name, last)


def test_every_format_ends_on_the_same_last_frame(written):
    walk, _, paths = written
    _assert_same_last_frame(walk, paths)


def test_lucys_one_cycle_ends_on_the_same_last_frame_in_every_format_after_its_four_events(tmp_path):
    """Lucy's one-cycle walk (0.893 s at 24 fps): its glb had a key more than its USD and .mot (the
    poulaine targets, to the cycle's end at 21.44 frames), and its clip ended (0.875 s) before her left
    foot came off (0.886 s). Every format now ends on the one last frame, after all four events."""
    target, _ = load_target(FIXTURES / "lucy.glb")
    walk = generate(DATABASE, target, Hypotheses(step=0.35, spacing=0.04))
    written = write_assets(walk, record_of(walk, DATABASE), tmp_path / "lucy", ["usda", "glb", "mot", "csv", "c3d", "html"])
    paths = {p.suffix if "_events" not in p.name else "events": p for p in written if p.suffix != ".vtp"}
    _assert_same_last_frame(walk, paths)
    assert walk.time[-1] >= walk.retargeted.duration and walk.time[-2] < walk.retargeted.duration
    assert sorted((e.side, e.kind) for e in gait_events(walk)) == sorted(
        (side, kind) for side in ("left", "right") for kind in ("foot_strike", "foot_off"))


def test_the_csv_carries_clinical_knee_flexion_and_the_foot_contacts(tmp_path):
    walk = generate(DATABASE, load_descriptor(FIXTURES / "man1.json"), Hypotheses(step=0.65, spacing=0.12))
    record = record_of(walk, DATABASE)
    assert "knee flexion positive" in record["conventions"]["clinical"]  # the record names the CSV's signs
    path = write_assets(walk, record, tmp_path / "man1", ["csv"])[0]
    header, *rows = path.read_text().splitlines()
    names = header.split(",")
    table = np.array([[float(v) for v in row.split(",")] for row in rows])
    column = {name: table[:, k] for k, name in enumerate(names)}
    np.testing.assert_allclose(column["knee_flexion_r_clinical_deg"], -column["knee_angle_r_deg"], atol=1e-6)
    assert column["knee_flexion_r_clinical_deg"].max() > 30.0  # flexion positive, as clinical plots show it
    for side in ("left", "right"):
        contact = column[f"{side}_contact"]
        assert set(np.unique(contact)) == {0.0, 1.0}
        assert 0.45 < contact.mean() < 0.75  # stance is about 55 % of a cycle here (a person's: 60 %)
    both = column["left_contact"] * column["right_contact"]
    assert 0.0 < both.mean() < 0.3  # double support, twice a cycle


def test_the_cycle_csv_is_time_normalised_to_101_points_from_the_right_strike(tmp_path):
    walk = generate(DATABASE, load_descriptor(FIXTURES / "man1.json"), Hypotheses(step=0.65, spacing=0.12))
    path = write_assets(walk, record_of(walk, DATABASE), tmp_path / "man1", ["cycle"])[0]
    comment, header, *rows = path.read_text().splitlines()
    table = np.array([[float(v) for v in row.split(",")] for row in rows])
    column = {name: table[:, k] for k, name in enumerate(header.split(","))}
    assert path.name == "man1_cycle.csv" and len(rows) == 101
    np.testing.assert_allclose(column["cycle_pct"], np.arange(101), atol=1e-9)
    assert "right foot strike 0.0 %" in comment and "left foot strike 50.0 %" in comment
    np.testing.assert_allclose(column["knee_flexion_r_clinical_deg"], -column["knee_angle_r_deg"], atol=1e-6)
    assert abs(column["knee_angle_r_deg"][0] - column["knee_angle_r_deg"][-1]) < 2.0  # the cycle closes
