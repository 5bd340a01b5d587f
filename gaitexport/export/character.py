"""The walk on the user's own character: its joints posed at every frame, and the writer of its files.

The character (:class:`gaitexport.targets.rig.Rig`, read again from its file, whose SHA-256 must
not have changed) is written back with its meshes, skin, names and hierarchy, in the format asked:
its own (:mod:`gaitexport.export.character_gltf` for a glTF character as .glb/.gltf,
:mod:`gaitexport.export.character_usd` for a UsdSkel one as .usda/.usdc/.usdz), or the other one (a
glTF character as a UsdSkel character, a UsdSkel one as a glTF skin). Either way it gets an
animation ``Walk`` of the joints below, the poulaines, a ground (z = 0 of the walk) and the
hypothesis record on the skeleton's root.

The posing. Each leg segment of the chain (pelvis, thigh, shank) has a frame; in the bind pose
the rig's segments have one too: z along the bone from the distal joint centre to the proximal
one (thigh: knee to hip), y the knee's hinge (the normal of the bind pose's leg plane when the
knee is bent, else the pelvis's left axis made perpendicular), x = y x z. A segment's motion is
the rigid transform taking its bind frame to the chain's frame at that instant, both in the
character's space (internal x forward, y left, z up -> the rig's forward, left, up: ``Rig.frame``);
every joint of the segment gets it: world(t) = motion(t) @ bind. So bone rolls and rest
orientations never enter: the skin moves rigidly with each segment, the rig's thigh, shin and
foot origins are the chain's hip, knee and ankle centres, and its knees bend as the chain's.

* The feet: the foot joint turns about the ankle as the walk's foot does (the shank's rotation and
  the ankle joint's, :attr:`gaitexport.method.motion.Motion.ankle_rotations`), from its bind pose,
  whose sole is taken as flat; the toe joint about the ball (the toe joint's origin) by the toes'
  extension. The feet were measured on the character (:mod:`gaitexport.targets.skin`): the walk plants
  its own heels, balls and toes.
* The ground: the walk's z = 0 is the character's ground (the scene's up coordinate 0), whatever
  height its bind pose stands at; the pelvis moves from where the character stands.
* The trunk and the arms (:attr:`gaitexport.method.motion.Motion.arms`): the trunk joint turns about
  the vertical by the walk's trunk rotation, upright; each upper arm from its bind direction to
  hanging :data:`ARM_ABDUCTION_DEG` out from the trunk's long axis, then forward by the shoulder's
  flexion; each forearm likewise, by the shoulder's and the elbow's. The joints between ride on
  their parents.

Each animated joint's local transform is then its parent's world at that instant inverted, times
its world (rest scale kept); the other joints keep their rest transforms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..io.files import file_sha256
from ..method.contacts import PITCH_AXIS, pitch_rotation
from ..method.motion import Motion
from ..model.chain import dof_rotations
from ..model.rotations import axis_rotation, matrix_to_quaternion, perpendicular_unit, unit_vector
from ..targets.rig import SIDES, Rig
from ..units import ANGLE_DECIMALS, quantised

__all__ = ["segment_motions", "joint_worlds", "local_transforms", "placement", "polar_rotations",
           "walk_quaternions", "trs", "check_unchanged", "WALK_ANIMATION", "ARM_ABDUCTION_DEG"]

WALK_ANIMATION = "Walk"
HINGE_MIN_BEND_DEG = 2.0
"""Below this bind-pose knee bend, the hinge is the pelvis's left axis, not the leg plane's normal."""
ARM_ABDUCTION_DEG = 8.0
"""How far out from the trunk's long axis a hanging arm is (the hands clear the thighs), degrees."""
_UP = np.array([0.0, 0.0, 1.0])
_COLUMNS = {"right": 0, "left": 1}
"""The column of each side in the walk's (n, 2) ankle and toe arrays."""


def _frame(hinge: np.ndarray, down: np.ndarray) -> np.ndarray:
    """(3, 3) columns x, y, z of a segment frame: z = -down, y = the hinge made perpendicular to z."""
    z = -unit_vector(down)
    y = perpendicular_unit(hinge, z)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _bind_frames(rig: Rig) -> dict[str, np.ndarray]:
    """Bind-pose frames (3, 3) of the pelvis, thighs and shins, the rig's axes (see the module's doc)."""
    hip = {side: rig.bind[rig.roles[f"thigh_{side}"]][:3, 3] for side in SIDES}
    up = rig.frame[:, 2]
    left = unit_vector(hip["left"] - hip["right"])
    frames = {"pelvis": np.stack([np.cross(left, perpendicular_unit(up, left)), left, perpendicular_unit(up, left)], axis=1)}
    for side in SIDES:
        knee, ankle = (rig.bind[rig.roles[f"{part}_{side}"]][:3, 3] for part in ("shin", "foot"))
        femur, tibia = knee - hip[side], ankle - knee
        normal = np.cross(femur, tibia)
        bent = np.linalg.norm(normal) > np.sin(np.radians(HINGE_MIN_BEND_DEG)) * np.linalg.norm(femur) * np.linalg.norm(tibia)
        hinge = unit_vector(normal) if bent and normal @ left > 0 else left
        frames[f"thigh_{side}"] = _frame(hinge, femur)
        frames[f"shin_{side}"] = _frame(hinge, tibia)
    return frames


def _rigid(rotation: np.ndarray, moved_from: np.ndarray, moved_to: np.ndarray) -> np.ndarray:
    """(n, 4, 4) transforms x -> moved_to + rotation (x - moved_from); ``rotation`` (n, 3, 3), points (n, 3) or (3,)."""
    transform = np.tile(np.eye(4), (len(rotation), 1, 1))
    transform[:, :3, :3] = rotation
    transform[:, :3, 3] = moved_to - np.einsum("nij,nj->ni", rotation, np.broadcast_to(moved_from, (len(rotation), 3)))
    return transform


def _moved(motion: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(n, 3) where (n, 4, 4) motions take a (3,) point."""
    return motion[:, :3, :3] @ point + motion[:, :3, 3]


def _in_rig(rig: Rig, rotations: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of the internal axes as the rig's axes turn them."""
    return rig.frame @ rotations @ rig.frame.T


def placement(rig: Rig) -> np.ndarray:
    """(4, 4) internal frame (metres) -> the rig's space (its unit): where the walk's world lies on the
    character: its ground (z = 0) on the character's, its origin below the character's pelvis centre."""
    scale = rig.meters_per_unit
    up = rig.frame[:, 2]
    centre = rig.pelvis_centre()
    matrix = np.eye(4)
    matrix[:3, :3] = rig.frame / scale
    matrix[:3, 3] = centre - up * (centre @ up) + up * rig.ground
    return matrix


def _legs(walk: Motion, rig: Rig, point) -> dict[str, np.ndarray]:
    """The rigid motions of the pelvis, thighs, shins, feet and toes (see the module's doc)."""
    bind = _bind_frames(rig)
    chain, angles, rotations = walk.chain, walk.angles, walk.rotations
    pelvis = dof_rotations(angles, ["pelvis_tilt", "pelvis_list", "pelvis_rotation"])
    motions = {"pelvis": _rigid(rig.frame @ pelvis @ bind["pelvis"].T, rig.pelvis_centre(), point(walk.root))}
    for side, s in (("left", "l"), ("right", "r")):
        thigh = pelvis @ dof_rotations(angles, [f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}"])
        shank = thigh @ dof_rotations(angles, [f"knee_angle_{s}"])
        hip, knee, ankle = (rig.bind[rig.roles[f"{part}_{side}"]][:3, 3] for part in ("thigh", "shin", "foot"))
        motions[f"thigh_{side}"] = _rigid(rig.frame @ thigh @ bind[f"thigh_{side}"].T, hip,
                                          point(walk.root + getattr(chain, f"hip_{side}")))
        motions[f"shin_{side}"] = _rigid(rig.frame @ shank @ bind[f"shin_{side}"].T, knee,
                                         point(walk.root + getattr(chain, f"knee_{side}")))
        foot = rotations[f"shank_{side}"] @ walk.ankle_rotations[:, _COLUMNS[side]]
        motions[f"foot_{side}"] = _rigid(_in_rig(rig, foot), ankle, point(walk.root + getattr(chain, f"ankle_{side}")))
        if f"toe_{side}" in rig.roles:
            ball = rig.bind[rig.roles[f"toe_{side}"]][:3, 3]
            toes = foot @ pitch_rotation(walk.toe_angles[:, _COLUMNS[side]])
            motions[f"toe_{side}"] = _rigid(_in_rig(rig, toes), ball, _moved(motions[f"foot_{side}"], ball))
    return motions


def _turn(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(3, 3) the least rotation taking unit vector ``start`` to unit vector ``end``."""
    axis = np.cross(start, end)
    sine, cosine = np.linalg.norm(axis), float(start @ end)
    if sine < 1e-9:
        if cosine > 0.0:
            return np.eye(3)
        axis = perpendicular_unit(np.array([1.0, 0.0, 0.0]) if abs(start[0]) < 0.9 else np.array([0.0, 1.0, 0.0]), start)
        return axis_rotation(axis, np.array([np.pi]))[0]
    return axis_rotation(axis / sine, np.array([np.arctan2(sine, cosine)]))[0]


def _distal(rig: Rig, joint: int, proximal: np.ndarray) -> np.ndarray:
    """(3,) the far end of a joint's bone in the bind pose: its first child's origin (the rig's space),
    else as far again along the line from ``proximal`` (its parent's origin)."""
    child = next((k for k, parent in enumerate(rig.parents) if parent == joint), None)
    origin = rig.bind[joint][:3, 3]
    return rig.bind[child][:3, 3] if child is not None else 2.0 * origin - proximal


def _carrier(rig: Rig, joint: int, motions: dict[int, np.ndarray], frames: int) -> np.ndarray:
    """(n, 4, 4) the motion a joint rides on: its nearest moving ancestor's (the identity when none moves)."""
    above = rig.parents[joint]
    while above >= 0 and above not in motions:
        above = rig.parents[above]
    return motions[above] if above >= 0 else np.tile(np.eye(4), (frames, 1, 1))


def _upper_body(walk: Motion, rig: Rig, legs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The rigid motions of the trunk, the upper arms and the forearms (see the module's doc)."""
    arms, n = walk.arms, len(walk.time)
    yaw = axis_rotation(_UP, arms.trunk)
    moving = {rig.roles[role]: motion for role, motion in legs.items()}
    motions = {}
    if "trunk" in rig.roles:
        trunk = rig.roles["trunk"]
        origin = rig.bind[trunk][:3, 3]
        motions["trunk"] = moving[trunk] = _rigid(_in_rig(rig, yaw), origin, _moved(_carrier(rig, trunk, moving, n), origin))
    else:
        yaw = np.tile(np.eye(3), (n, 1, 1))
    abduction = np.radians(ARM_ABDUCTION_DEG)
    for side, k, outward in (("left", 0, 1.0), ("right", 1, -1.0)):
        if f"upper_arm_{side}" not in rig.roles or f"forearm_{side}" not in rig.roles:
            continue
        upper, fore = rig.roles[f"upper_arm_{side}"], rig.roles[f"forearm_{side}"]
        shoulder, elbow = rig.bind[upper][:3, 3], rig.bind[fore][:3, 3]
        hanging = np.array([0.0, outward * np.sin(abduction), -np.cos(abduction)])
        segments = ((upper, shoulder, elbow, arms.shoulder[:, k]),
                    (fore, elbow, _distal(rig, fore, shoulder), arms.shoulder[:, k] + arms.elbow[:, k]))
        for joint, start, end, flexion in segments:
            bone = unit_vector(rig.frame.T @ (end - start))
            turned = yaw @ axis_rotation(PITCH_AXIS, flexion) @ _turn(bone, hanging)
            role = "upper_arm" if joint == upper else "forearm"
            motions[f"{role}_{side}"] = moving[joint] = _rigid(_in_rig(rig, turned), start,
                                                               _moved(_carrier(rig, joint, moving, n), start))
    return motions


def segment_motions(walk: Motion, rig: Rig) -> dict[str, np.ndarray]:
    """The rigid motion (n_frames, 4, 4), the rig's space and unit, of each moving role: the pelvis,
    thighs, shins, feet and toes, and, when the walk swings the arms, the trunk, upper arms and forearms
    (see the module's doc)."""
    place = placement(rig)

    def point(internal: np.ndarray) -> np.ndarray:
        return internal @ place[:3, :3].T + place[:3, 3]

    motions = _legs(walk, rig, point)
    if walk.arms is not None:
        motions.update(_upper_body(walk, rig, motions))
    return motions


def joint_worlds(walk: Motion, rig: Rig) -> dict[int, np.ndarray]:
    """Joint index -> its world transform (n_frames, 4, 4), the rig's space: the moving roles' joints
    (:func:`segment_motions`)."""
    return {rig.roles[role]: motion @ rig.bind[rig.roles[role]] for role, motion in segment_motions(walk, rig).items()}


def local_transforms(walk: Motion, rig: Rig, rest: np.ndarray) -> np.ndarray:
    """(n_frames, n_joints, 4, 4) joint-local transforms of the walk: the moving joints' from their
    worlds, the others' ``rest`` (n_joints, 4, 4); joints ordered parents first (UsdSkel's order)."""
    desired = joint_worlds(walk, rig)
    n = len(walk.time)
    world = np.empty((n, len(rig.names), 4, 4))
    local = np.broadcast_to(rest, (n, *rest.shape)).copy()
    for joint, parent in enumerate(rig.parents):
        above = np.eye(4)[None] if parent < 0 else world[:, parent]
        if joint in desired:
            world[:, joint] = desired[joint]
            local[:, joint] = np.linalg.inv(above) @ desired[joint]
        else:
            world[:, joint] = above @ rest[joint]
    return local


def polar_rotations(matrices: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of linear parts ``matrices`` (n, 3, 3) = R diag(scale), by polar decomposition."""
    u, _, vt = np.linalg.svd(matrices / scale)
    rotation = u @ vt
    flip = np.linalg.det(rotation) < 0
    u[flip, :, -1] *= -1
    return np.where(flip[:, None, None], u @ vt, rotation)


def walk_quaternions(rotations: np.ndarray) -> np.ndarray:
    """(n, 3, 3) -> (n, 4) [x, y, z, w], each on the side of the previous one (LINEAR keys interpolate short)."""
    quaternions = matrix_to_quaternion(rotations)
    for k in range(1, len(quaternions)):
        if quaternions[k] @ quaternions[k - 1] < 0:
            quaternions[k] = -quaternions[k]
    return quantised(quaternions, ANGLE_DECIMALS)


def trs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4 x 4 local transform's translation (3,), rotation [x, y, z, w] (4,) and scale (3,)."""
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    rotation = polar_rotations(matrix[None, :3, :3], scale)[0]
    return matrix[:3, 3], matrix_to_quaternion(rotation), scale


def check_unchanged(rig: Rig, path: Path) -> None:
    """Raise ExportError when the character's file changed since it was read (it is read again to be written)."""
    if file_sha256(rig.source) != rig.sha256:
        raise ExportError(path, "-", f"the character {rig.source} changed since it was read",
                          "run gaitexport again on the file as it is now")
