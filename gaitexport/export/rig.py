"""The rig of the assets: the chain's joints as a hierarchy with joint-local transforms.

Joints (parents before children)::

    Pelvis, Pelvis/HipL, Pelvis/HipL/KneeL, Pelvis/HipL/KneeL/AnkleL,
            Pelvis/HipL/KneeL/AnkleL/HeelL, Pelvis/HipL/KneeL/AnkleL/BallL,
            Pelvis/HipL/KneeL/AnkleL/BallL/ToeL, ... R

Local transforms, internal axes (x forward, y left, z up), metres:

* Pelvis: translation = the pelvis centre in the world (the root motion), rotation = pelvis
  tilt, list and rotation;
* Hip: translation (0, +/- hip spacing / 2, 0) in the pelvis, rotation = flexion, adduction,
  rotation;
* Knee: translation (0, 0, -femur) in the thigh, rotation = knee flexion;
* Ankle: translation (0, 0, -tibia) in the shank, rotation = the ankle joint that gives the planned
  foot (its dorsiflexion about the shank's -y axis, and the foot's small turn and tilt against the
  shank: :func:`gaitexport.method.feet.ankle_rotations`);
* Heel: the heel's sole point (:class:`gaitexport.model.foot.Foot`) in the ankle's frame, no rotation
  (an end joint); Ball: the ball of the foot in the ankle's frame, rotation = the toes' extension
  (:func:`gaitexport.method.feet.toe_angles`); Toe: the toe tip in the ball's frame (an end joint).

The rest pose is the reference stance standing on the ground, the ankle angles 0.
"""

from __future__ import annotations

import numpy as np

from ..method.contacts import pitch_rotation
from ..method.motion import Motion
from ..model.chain import dof_rotations

__all__ = ["JOINTS", "joint_local_transforms", "rest_local_transforms", "rest_world_transforms", "segment_shapes",
           "ground_quad", "world_positions", "world_transforms", "walk_world_transforms", "FOOT_WIDTH_RATIO"]

JOINTS = [
    "Pelvis",
    "Pelvis/HipL", "Pelvis/HipL/KneeL", "Pelvis/HipL/KneeL/AnkleL",
    "Pelvis/HipL/KneeL/AnkleL/HeelL", "Pelvis/HipL/KneeL/AnkleL/BallL", "Pelvis/HipL/KneeL/AnkleL/BallL/ToeL",
    "Pelvis/HipR", "Pelvis/HipR/KneeR", "Pelvis/HipR/KneeR/AnkleR",
    "Pelvis/HipR/KneeR/AnkleR/HeelR", "Pelvis/HipR/KneeR/AnkleR/BallR", "Pelvis/HipR/KneeR/AnkleR/BallR/ToeR",
]
FOOT_WIDTH_RATIO = 0.36
"""A foot's width / its length (Winter 2009, Fig. 4.1: 0.055 / 0.152 of stature): its generated shape's."""
_SIDE_OFFSET = {"L": 1, "R": 7}
"""Index in :data:`JOINTS` of each side's hip; its knee, ankle, heel, ball and toe follow."""


def _local(angles: np.ndarray, ankles: np.ndarray, toes: np.ndarray, root: np.ndarray,
           walk: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Translations (n, 13, 3) and rotations (n, 13, 3, 3) of the joints for (n, 11) angles, (n, 2, 3, 3)
    ankle rotations and (n, 2) toe angles (columns right and left), and (n, 3) root positions."""
    skeleton = walk.target.skeleton
    n = len(angles)
    translations = np.zeros((n, len(JOINTS), 3))
    rotations = np.tile(np.eye(3), (n, len(JOINTS), 1, 1))
    translations[:, 0] = root
    rotations[:, 0] = dof_rotations(angles, ["pelvis_tilt", "pelvis_list", "pelvis_rotation"])
    for side, s, sign, femur, tibia, column in (("left", "l", 1.0, skeleton.femur_left, skeleton.tibia_left, 1),
                                                ("right", "r", -1.0, skeleton.femur_right, skeleton.tibia_right, 0)):
        offset = _SIDE_OFFSET[s.upper()]
        translations[:, offset] = [0.0, sign * 0.5 * skeleton.hip_spacing, 0.0]
        rotations[:, offset] = dof_rotations(angles, [f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}"])
        translations[:, offset + 1] = [0.0, 0.0, -femur]
        rotations[:, offset + 1] = dof_rotations(angles, [f"knee_angle_{s}"])
        translations[:, offset + 2] = [0.0, 0.0, -tibia]
        rotations[:, offset + 2] = ankles[:, column]
        translations[:, offset + 3] = walk.feet[side].heel
        translations[:, offset + 4] = walk.feet[side].ball
        rotations[:, offset + 4] = pitch_rotation(toes[:, column])
        translations[:, offset + 5] = walk.feet[side].toes
    return translations, rotations


def joint_local_transforms(walk: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Per frame and joint: translations (n_frames, 13, 3), metres, and rotations (n_frames, 13, 3, 3)."""
    return _local(walk.angles, walk.ankle_rotations, walk.toe_angles, walk.root, walk)


def rest_local_transforms(walk: Motion) -> np.ndarray:
    """(13, 4, 4) joint-local transforms of the rest pose (column-vector convention)."""
    rest = walk.target.skeleton.rest_angles()[None, :]
    translations, rotations = _local(rest, np.tile(np.eye(3), (1, 2, 1, 1)), np.zeros((1, 2)), walk.rest_root()[None, :],
                                     walk)
    matrices = np.tile(np.eye(4), (len(JOINTS), 1, 1))
    matrices[:, :3, :3], matrices[:, :3, 3] = rotations[0], translations[0]
    return matrices


def rest_world_transforms(walk: Motion) -> np.ndarray:
    """(13, 4, 4) skeleton-space (world) transforms of the joints at the rest pose, internal axes."""
    local = rest_local_transforms(walk)
    world = np.empty_like(local)
    for index, joint in enumerate(JOINTS):  # parents come before children
        parent = JOINTS.index(joint.rsplit("/", 1)[0]) if "/" in joint else None
        world[index] = local[index] if parent is None else world[parent] @ local[index]
    return world


def world_positions(translations: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(n_frames, 13, 3) world positions of the joints from their local transforms ((n, 13, 3) metres,
    (n, 13, 3, 3)), parents before children as in :data:`JOINTS`."""
    return world_transforms(translations, rotations)[0]


def walk_world_transforms(walk: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The rig's joints' world positions (n_frames, 13, 3), metres, and orientations (n_frames, 13, 3, 3)
    over the walk (:func:`world_transforms` of :func:`joint_local_transforms`), computed once per walk
    for the writers that read them (events, CSV, C3D); not to be changed in place."""
    return walk.memo("rig_world_transforms", lambda: world_transforms(*joint_local_transforms(walk)),
                     walk.root, walk.ankle_rotations, walk.toe_angles)


def world_transforms(translations: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joints' world positions (n_frames, 13, 3), metres, and orientations (n_frames, 13, 3, 3)
    from their local transforms (as :func:`world_positions`)."""
    positions = np.empty_like(translations)
    orientations = np.empty_like(rotations)
    for index, joint in enumerate(JOINTS):
        if "/" not in joint:
            positions[:, index], orientations[:, index] = translations[:, index], rotations[:, index]
            continue
        parent = JOINTS.index(joint.rsplit("/", 1)[0])
        offset = np.einsum("nij,nj->ni", orientations[:, parent], translations[:, index])
        positions[:, index] = positions[:, parent] + offset
        orientations[:, index] = orientations[:, parent] @ rotations[:, index]
    return positions, orientations


def _cylinder(length: float, radius: float, sections: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder from z = 0 down to z = -length: vertices (2 s + 2, 3), faces (4 s, 3)."""
    angle = 2 * np.pi * np.arange(sections) / sections
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(sections)], axis=1)
    vertices = np.vstack([ring, ring - [0, 0, length], [[0, 0, 0], [0, 0, -length]]])
    faces = []
    for k in range(sections):
        a, b = k, (k + 1) % sections
        faces += [[a, b, sections + b], [a, sections + b, sections + a],
                  [2 * sections, b, a], [2 * sections + 1, sections + a, sections + b]]
    return vertices, np.array(faces)


def _box(extent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * extent / 2
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners, faces


def segment_shapes(walk: Motion) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """The bone shapes: (name, joint, vertices in the joint's frame (m), faces): the input's own
    bones when the target was measured from meshes, generated shapes for the others."""
    measured = walk.target.bone_meshes
    generated = _generated_shapes(walk)
    return [(name, *measured[name]) if name in measured else (name, joint, vertices, faces)
            for name, joint, vertices, faces in generated]


def _generated_shapes(walk: Motion) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """A box for the pelvis, cylinders for the femora and tibiae, a box for each foot (heel to ball,
    sole to ankle, :data:`FOOT_WIDTH_RATIO` of its length wide) and one for
    its toes (ball to tip)."""
    skeleton = walk.target.skeleton
    leg = skeleton.leg_length
    radius = 0.025 * leg
    shapes = [("Pelvis", "Pelvis", *_box(np.array([0.2, 1.4, 0.25]) * skeleton.hip_spacing))]
    for side, femur, tibia in (("L", skeleton.femur_left, skeleton.tibia_left),
                               ("R", skeleton.femur_right, skeleton.tibia_right)):
        shapes.append((f"Femur{side}", f"Pelvis/Hip{side}", *_cylinder(femur, radius)))
        shapes.append((f"Tibia{side}", f"Pelvis/Hip{side}/Knee{side}", *_cylinder(tibia, 0.8 * radius)))
        foot = walk.feet["left" if side == "L" else "right"]
        ankle = f"Pelvis/Hip{side}/Knee{side}/Ankle{side}"
        width = FOOT_WIDTH_RATIO * foot.length
        vertices, faces = _box(np.array([foot.ball[0] - foot.heel[0], width, foot.height]))
        centre = 0.5 * (foot.heel + foot.ball) + [0.0, 0.0, 0.5 * foot.height]
        shapes.append((f"Foot{side}", ankle, vertices + centre, faces))
        vertices, faces = _box(np.array([foot.toes[0], width, 0.4 * foot.height]))
        centre = [0.5 * foot.toes[0], 0.0, 0.2 * foot.height]
        shapes.append((f"Toes{side}", f"{ankle}/Ball{side}", vertices + centre, faces))
    return shapes


def ground_quad(walk: Motion) -> np.ndarray:
    """(4, 3) corners of the ground plane (z = 0) under the walk, metres, counter-clockwise seen from
    above: the root's travel and a leg length around it."""
    leg = walk.target.skeleton.leg_length
    x0, x1 = walk.root[:, 0].min() - leg, walk.root[:, 0].max() + leg
    return np.array([[x0, -0.5 * leg, 0.0], [x1, -0.5 * leg, 0.0], [x1, 0.5 * leg, 0.0], [x0, 0.5 * leg, 0.0]])
