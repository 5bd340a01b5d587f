"""The .mot replayed on OpenSim's Gait2392 by this test's own forward kinematics of that model (OpenSim
is not needed): the model's heels on the ground where the walk's heels are, the pelvis origin where
the .mot puts it."""

from __future__ import annotations

import numpy as np
import pytest

from gaitexport.capture.mot import read_mot
from gaitexport.database.document import load_database
from gaitexport.export import write_assets
from gaitexport.export.osim import GAIT2392_PELVIS_ORIGIN
from gaitexport.export.rig import JOINTS, joint_local_transforms, world_positions
from gaitexport.method.hypotheses import Hypotheses
from gaitexport.method.retarget import default_step_spacing
from gaitexport.pipeline import RunSettings, generate, record_of
from gaitexport.targets.osim import _custom_transform, read_osim_model, target_from_osim

from paths import DATA

MODEL = DATA / "opensim-models" / "gait2392_millard2012muscle.osim"
pytestmark = pytest.mark.skipif(not MODEL.is_file(), reason=f"OpenSim's Gait2392 model is not at {MODEL}")
CHAIN = {"right": ("ground_pelvis", "hip_r", "knee_r", "ankle_r", "subtalar_r"),
         "left": ("ground_pelvis", "hip_l", "knee_l", "ankle_l", "subtalar_l")}
"""The joints from the ground to each calcaneus (its origin: the back of the heel)."""
HEEL_TOLERANCE = 0.01


def _heel(model, side: str, coordinates: dict[str, float]) -> np.ndarray:
    """(3,) the calcaneus origin in the ground frame (OpenSim axes, Y up), metres."""
    pose = np.eye(4)
    for name in CHAIN[side]:
        joint = model.joints[name]
        pose = pose @ joint.parent_offset @ _custom_transform(model.source, joint.element, coordinates) \
            @ np.linalg.inv(joint.child_offset)
    return pose[:3, 3]


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    model = read_osim_model(MODEL)
    target, _ = target_from_osim(MODEL)
    database = load_database(None)
    step, spacing = default_step_spacing(database, target.skeleton)
    walk = generate(database, target, Hypotheses(step=step, spacing=spacing), RunSettings(fps=60))
    path = write_assets(walk, record_of(walk, database), tmp_path_factory.mktemp("mot") / "g", ["mot"])[0]
    time, columns, _ = read_mot(path)
    defaults = {c.get("name"): float(c.findtext("default_value", "0")) for c in model.joints["ground_pelvis"].element.iter("Coordinate")}
    standing = {name: 0.0 for name in columns} | defaults  # Gait2392 stands on y = 0 at its default pose
    sole = {side: _heel(model, side, standing)[1] for side in CHAIN}  # the heel's height above its sole
    heels = {side: np.array([_heel(model, side, {n: float(v[k]) for n, v in columns.items()})[1] - sole[side]
                             for k in range(len(time))]) for side in CHAIN}
    ours = world_positions(*joint_local_transforms(walk))
    return walk, model, columns, heels, ours


def test_pelvis_origin_is_the_models(replay):
    """The proportion the .mot writer uses is the model's own offset of its pelvis origin from its hips."""
    _, model, _, _, _ = replay
    hips = 0.5 * (model.joints["hip_r"].parent_offset[:3, 3] + model.joints["hip_l"].parent_offset[:3, 3])
    target, _ = target_from_osim(MODEL)
    origin = -hips[[0, 2, 1]] * [1.0, -1.0, 1.0]  # OpenSim (X, Y, Z) -> internal (x, -z, y)
    np.testing.assert_allclose(GAIT2392_PELVIS_ORIGIN * target.skeleton.leg_length, origin, atol=2e-4)


@pytest.mark.parametrize("side", ["left", "right"])
def test_replayed_heels_are_on_the_ground_where_ours_are(replay, side):
    walk, _, _, heels, ours = replay
    letter = side[0].upper()
    our_heel = ours[:, JOINTS.index(f"Pelvis/Hip{letter}/Knee{letter}/Ankle{letter}/Heel{letter}"), 2]
    grounded = our_heel < 2e-3  # the walk's heel on the ground: heel strike and flat foot
    assert grounded.sum() >= 0.1 * len(grounded)
    assert np.abs(heels[side][grounded]).max() <= HEEL_TOLERANCE, f"{np.abs(heels[side][grounded]).max() / 1e-2:.2f} cm"
    assert heels[side].min() >= -HEEL_TOLERANCE  # never through the floor


def test_the_chain_read_from_gait2392_is_opensims_own():
    """The femur, tibia and hip spacing that the database's .mot replay (capture.opensim) and a target
    (osim_target) read from Gait2392, against OpenSim 4's own joint centres at zero coordinates.
    Measured: OpenSim's femur 395.846 mm; the target's reading (cubic splines) 395.850, the capture's
    (the knee's translation splines interpolated linearly at zero) 395.922; tibia 430.000 and spacing
    167.000 mm in all three."""
    opensim = pytest.importorskip("opensim", reason="OpenSim's Python API (pip opensim) is not installed")
    from gaitexport.capture.mot import read_osim_skeleton

    model = opensim.Model(str(MODEL))
    state = model.initSystem()
    for coordinate in model.getCoordinateSet():
        coordinate.setValue(state, 0.0)
    model.realizePosition(state)

    def centre(name):
        place = model.getJointSet().get(name).getChildFrame().getPositionInGround(state)
        return np.array([place.get(k) for k in range(3)])

    truth = {"femur_right": np.linalg.norm(centre("knee_r") - centre("hip_r")),
             "femur_left": np.linalg.norm(centre("knee_l") - centre("hip_l")),
             "tibia_right": np.linalg.norm(centre("ankle_r") - centre("knee_r")),
             "tibia_left": np.linalg.norm(centre("ankle_l") - centre("knee_l")),
             "hip_spacing": np.linalg.norm(centre("hip_r") - centre("hip_l"))}
    target, _ = target_from_osim(MODEL)
    for skeleton, femur_tolerance in ((target.skeleton, 1e-5), (read_osim_skeleton(MODEL), 1e-4)):  # metres
        for name, value in truth.items():
            tolerance = femur_tolerance if name.startswith("femur") else 1e-9
            assert getattr(skeleton, name) == pytest.approx(value, abs=tolerance), name
