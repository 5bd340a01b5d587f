"""Targets read from a user's rigged character: a glTF skin (.glb/.gltf) or a UsdSkel Skeleton (.usd*).

The legs are found among the skeleton's joints, in this order:

1. ``--joints FILE``: a JSON map of roles to joint names, ``{"thigh_left": "L_Thigh", ...}``
   (roles: ``pelvis``, ``thigh_``, ``shin_``, ``foot_``, ``toe_``, ``upper_arm_``, ``forearm_`` +
   ``left``/``right``; thighs, shins and feet are required);
2. by name, through the conventions of ``gaitexport/data/rigs.json`` (Blender/Rigify ``thigh.L``,
   Mixamo ``mixamorig:LeftUpLeg``, Unreal ``thigh_l``, VRM ``leftUpperLeg``...);
3. by topology: the joint with two mirrored chains of three or more joints that reach lowest
   below it; the left one is the one at +X (a glTF character faces +Z, a Z-up USD one -Y).

The pelvis joint is the named one when it is an ancestor of both thighs, else the thighs'
nearest common ancestor. The arms (upper arm and forearm of each side) are found by name or map
only; the trunk is the joint below the pelvis on the way to the arms (``spine_01``, Rigify's
``spine.001``, Mixamo's ``Spine``), when the pelvis is above them. Joint centres are the joints' origins in the bind pose (glTF: the
inverse of the inverse bind matrices, in the scene's space; UsdSkel: ``bindTransforms``, in the
skeleton's space): femur = thigh to shin, tibia = shin to foot, hip spacing = between the
thighs. The character's frame: up = the scene's (glTF +Y; the stage's ``upAxis`` in the
skeleton's space), left = from the right thigh to the left one, forward = left x up; the ground
is the scene's (glTF: y = 0; USD: the stage's up coordinate 0, in the skeleton's space). The feet
are measured on the rig and its skinned meshes (:func:`gaitexport.targets.skin.character_feet`). The rest
stance is the bind pose's (the sagittal hip and knee angles, mean of both sides) when its knees
are bent by :data:`BENT_KNEE_DEG` or more, else the descriptor's default.

Reading is safe as everywhere in gaitexport: glTF through :func:`gaitexport.io.gltf.read_skins`
(no file outside the scene's folder, every index checked); USD through its root layer only
(``Sdf.Layer``, bounded, regular file), refused when it names any other file (sublayers,
references, payloads, value clips), so that composing it in memory reads nothing else.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SkeletonError
from ..io.files import file_sha256, read_json
from ..model.chain import Skeleton, sagittal_angles
from ..model.foot import Foot
from ..resources import DATA_DIR
from ..units import CM, FILE_UNIT_RANGE, SINGULAR
from .rig import MAX_JOINTS, SIDES, Rig, open_usd_rig, usd_ground, usd_skeletons, usd_up
from .target import DEFAULT_REST_DEG, STANCE_DEFAULT_NOTE, Target, TargetOptions, check_alone

__all__ = ["RIG_SUFFIXES", "USD_RIG_SUFFIXES", "ROLES", "is_rig", "load_rig", "rig_target", "rig_or_none"]

GLTF_RIG_SUFFIXES = (".glb", ".gltf")
USD_RIG_SUFFIXES = (".usda", ".usdc", ".usd", ".usdz")
RIG_SUFFIXES = GLTF_RIG_SUFFIXES + USD_RIG_SUFFIXES
PARTS = ("thigh", "shin", "foot", "toe")
ARM_PARTS = ("upper_arm", "forearm")
ROLES = ("pelvis", "trunk") + tuple(f"{part}_{side}" for side in SIDES for part in PARTS + ARM_PARTS)
REQUIRED = tuple(f"{part}_{side}" for side in SIDES for part in PARTS[:3])
BENT_KNEE_DEG = 5.0
"""A bind pose whose knees are flexed by this much or more gives the rest stance."""
_REMEDY = "give --joints FILE, a JSON map of roles to joint names: " \
          '{"thigh_left": ..., "shin_left": ..., "foot_left": ..., "thigh_right": ..., "shin_right": ..., "foot_right": ...}'


@lru_cache(maxsize=1)
def _conventions() -> list[dict]:
    return read_json(DATA_DIR / "rigs.json", "the rig name map")["conventions"]


def _normal(name: str, strip: str = "") -> str:
    name = name.replace(".", "_").replace(":", "_")
    return re.sub(strip, "", name) if strip else name


def _ancestors(parents: tuple[int, ...], joint: int) -> list[int]:
    """The joint and its ancestors, nearest first."""
    chain = [joint]
    while parents[chain[-1]] >= 0:
        chain.append(parents[chain[-1]])
    return chain


def _pelvis(parents: tuple[int, ...], roles: dict[str, int], named: list[int]) -> int | None:
    """The named pelvis joint that is an ancestor of both thighs, else their nearest common ancestor."""
    left, right = (_ancestors(parents, roles[f"thigh_{side}"])[1:] for side in SIDES)
    common = [joint for joint in left if joint in right]
    for joint in named:
        if joint in common:
            return joint
    return common[0] if common else None


def _with_trunk(parents: tuple[int, ...], roles: dict[str, int]) -> dict[str, int]:
    """The roles with the trunk joint (see the module's doc) when both arms are known and the pelvis is
    above them, and none was given."""
    arms = [f"upper_arm_{side}" for side in SIDES]
    if "trunk" in roles or not all(arm in roles for arm in arms):
        return roles
    left, right = (_ancestors(parents, roles[arm]) for arm in arms)
    common = next((joint for joint in left if joint in right), None)
    if common is None or roles["pelvis"] not in _ancestors(parents, common)[1:]:
        return roles
    path = _ancestors(parents, common)
    return {**roles, "trunk": path[path.index(roles["pelvis"]) - 1]}


def _named_roles(names: tuple[str, ...], convention: dict) -> tuple[dict[str, int], dict[str, int]]:
    """The roles a convention's names find among the joints, and its normalised name -> joint lookup."""
    lookup: dict[str, int] = {}
    for index, name in enumerate(names):
        lookup.setdefault(_normal(name, convention["strip"]), index)
    roles = {}
    for role in ROLES[2:]:
        found = [lookup[_normal(n)] for n in convention.get(role, []) if _normal(n) in lookup]
        if found:
            roles[role] = found[0]
    return roles, lookup


def _by_convention(names: tuple[str, ...], parents: tuple[int, ...]) -> tuple[dict[str, int], str] | None:
    """The roles of the first convention whose names find the legs; the roles it misses (toes, arms) by
    any other convention's names (a rig renamed in part)."""
    conventions = _conventions()
    for convention in conventions:
        roles, lookup = _named_roles(names, convention)
        if all(role in roles for role in REQUIRED):
            pelvis = _pelvis(parents, roles, [lookup[_normal(n)] for n in convention["pelvis"] if _normal(n) in lookup])
            if pelvis is not None:
                for other in conventions:
                    roles = {**_named_roles(names, other)[0], **roles}
                return {"pelvis": pelvis, **roles}, f"{convention['name']} names"
    return None


def _by_map(path: Path, names: tuple[str, ...], parents: tuple[int, ...]) -> tuple[dict[str, int], str]:
    """The roles of a ``--joints FILE`` map, checked."""
    document = read_json(path, "a joint map (JSON: role -> joint name)", SkeletonError)
    if not isinstance(document, dict):
        raise SkeletonError(path, "/", "is not a JSON object of roles to joint names", _REMEDY)
    index = {name: k for k, name in reversed(list(enumerate(names)))}
    roles = {}
    for role, name in document.items():
        if role not in ROLES:
            raise SkeletonError(path, f"/{role}", "is not a role", f"use roles among {', '.join(ROLES)}")
        if not isinstance(name, str) or name not in index:
            raise SkeletonError(path, f"/{role}", f"{str(name)[:60]!r} is not a joint of the rig",
                                f"use one of its joints ({', '.join(names[:8])}...)")
        roles[role] = index[name]
    missing = [role for role in REQUIRED if role not in roles]
    if missing:
        raise SkeletonError(path, f"/{missing[0]}", "is missing", f"map every one of {', '.join(REQUIRED)}")
    pelvis = _pelvis(parents, roles, [roles["pelvis"]] if "pelvis" in roles else [])
    if pelvis is None:
        raise SkeletonError(path, "/thigh_left", "the thighs have no common ancestor joint",
                            "map thighs that hang from one pelvis joint")
    return {**roles, "pelvis": pelvis}, f"--joints {path.name}"


def _lowest_chain(children: list[list[int]], lowest: np.ndarray, joint: int) -> list[int]:
    """From ``joint`` down, each time to the child whose subtree reaches lowest."""
    chain = [joint]
    while children[chain[-1]]:
        chain.append(min(children[chain[-1]], key=lambda c: lowest[c]))
    return chain


def _by_topology(parents: tuple[int, ...], heads: np.ndarray, up: np.ndarray) -> dict[str, int] | None:
    """Two mirrored chains of three or more joints, reaching lowest, below one joint."""
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for joint, parent in enumerate(parents):
        if parent >= 0:
            children[parent].append(joint)
    height = heads @ up
    lowest = height.copy()
    for joint in sorted(range(n), key=lambda j: -len(_ancestors(parents, j))):  # deepest first
        if parents[joint] >= 0:
            lowest[parents[joint]] = min(lowest[parents[joint]], lowest[joint])
    extent = float(np.ptp(height)) or 1.0
    best = None
    for pelvis in range(n):
        chains = [_lowest_chain(children, lowest, c)[:4] for c in children[pelvis]]
        chains = [c for c in chains if len(c) >= 3]
        for a in range(len(chains)):
            for b in range(a + 1, len(chains)):
                first, second = chains[a], chains[b]
                mirrored = all(abs(height[i] - height[j]) < 0.05 * extent for i, j in zip(first[:3], second[:3]))
                apart = np.linalg.norm((heads[first[0]] - heads[second[0]]) - up * ((heads[first[0]] - heads[second[0]]) @ up))
                score = max(lowest[first[0]], lowest[second[0]])
                if mirrored and apart > 1e-6 * extent and (best is None or score < best[0]):
                    best = (score, pelvis, first, second)
    if best is None:
        return None
    _, pelvis, first, second = best
    left, right = (first, second) if heads[first[0]][0] >= heads[second[0]][0] else (second, first)
    roles = {"pelvis": pelvis}
    for side, chain in (("left", left), ("right", right)):
        roles.update({f"{part}_{side}": joint for part, joint in zip(PARTS, chain)})
    return roles


def find_legs(names: tuple[str, ...], parents: tuple[int, ...], bind: np.ndarray, up: np.ndarray, source: str,
              joints: str | Path | None = None) -> tuple[dict[str, int], str]:
    """The role -> joint index of a skeleton's legs, and how they were found (see the module's doc).

    Raises
    ------
    SkeletonError
        No legs: the message lists the joints seen and how to give a map.
    """
    if joints is not None:
        return _by_map(Path(joints), names, parents)
    found = _by_convention(names, parents)
    if found is not None:
        return found
    roles = _by_topology(parents, bind[:, :3, 3], up)
    if roles is not None:
        return roles, "topology (two mirrored chains below one joint; left at +X)"
    shown = ", ".join(names[:12]) + (f" and {len(names) - 12} more" if len(names) > 12 else "")
    raise SkeletonError(source, "joints", f"no legs recognised among the {len(names)} joints ({shown})", _REMEDY)


def _frame(rig_bind: np.ndarray, roles: dict[str, int], up: np.ndarray, source: str) -> np.ndarray:
    """(3, 3) columns forward, left, up of a character (left from the right thigh to the left one)."""
    across = rig_bind[roles["thigh_left"]][:3, 3] - rig_bind[roles["thigh_right"]][:3, 3]
    left = across - up * (across @ up)
    if np.linalg.norm(left) < 1e-9 * max(1.0, float(np.abs(rig_bind[:, :3, 3]).max())):
        raise SkeletonError(source, "thigh_left", "the thighs' origins are not apart sideways",
                            "check the leg joints (--joints FILE)")
    left /= np.linalg.norm(left)
    return np.stack([np.cross(left, up), left, up], axis=1)


def _rest_stance(rig: Rig) -> tuple[float, float, str | None]:
    """Hip and knee angles (radians) of the bind pose when its knees are bent, else the default, with the note."""
    centre = rig.pelvis_centre() * rig.meters_per_unit
    angles = []
    for side in SIDES:
        hip, knee, ankle = ((rig.position(f"{part}_{side}") - centre) @ rig.frame for part in PARTS[:3])
        angles.append(sagittal_angles(hip, knee, ankle))
    hip, knee = (float(np.mean(values)) for values in zip(*angles))
    if math.degrees(knee) <= -BENT_KNEE_DEG:
        return hip, knee, None
    default = tuple(math.radians(a) for a in DEFAULT_REST_DEG)
    return (*default, f"{STANCE_DEFAULT_NOTE} (the bind pose's knees are {math.degrees(knee):.1f} deg: straight)")


def _gltf_skeleton(path: Path) -> tuple[dict, list[tuple[tuple[str, ...], tuple[int, ...], np.ndarray, list[int]]]]:
    """Each skin of a glTF scene as (joint names, parent joints, bind transforms, joint nodes)."""
    from ..io.gltf import node_world, read_skins

    scene = read_skins(path)
    nodes, parents_of, local = scene["document"].get("nodes", []), scene["parents"], scene["local"]

    skins = []
    for position, (joints, inverse_bind) in enumerate(scene["skins"]):
        names = tuple(str(nodes[n].get("name", f"node{n}")) if isinstance(nodes[n].get("name"), str) else f"node{n}"
                      for n in joints)
        index = {node: k for k, node in enumerate(joints)}
        parents = []
        for node in joints:
            above = parents_of[node]
            while above >= 0 and above not in index:
                above = parents_of[above]
            parents.append(index.get(above, -1))
        if inverse_bind is None:
            bind = np.array([node_world(local, parents_of, n) for n in joints])
        else:
            with np.errstate(all="ignore"):
                if np.any(np.abs(np.linalg.det(inverse_bind)) < SINGULAR):
                    raise SkeletonError(path, f"/skins/{position}/inverseBindMatrices", "holds a singular matrix",
                                        "export the character again")
                bind = np.linalg.inv(inverse_bind)
        if not np.isfinite(bind).all():
            raise SkeletonError(path, f"/skins/{position}", "the joints' transforms are not finite", "export the character again")
        skins.append((names, tuple(parents), bind, list(joints)))
    return scene, skins


def gltf_has_legs(path: str | Path) -> bool:
    """Whether a glTF scene has a skin (the dispatch of :func:`gaitexport.targets.load_target`).

    Only the JSON is read (:func:`gaitexport.io.gltf.load_document`): a bone scene has no skin.
    """
    from ..io.gltf import load_document

    skins = load_document(path).get("skins")
    return isinstance(skins, list) and len(skins) > 0


def is_rig(path: str | Path | None) -> bool:
    """Whether an input is a rigged character: a USD file, or a glTF scene with a skin."""
    if path is None:
        return False
    suffix = Path(path).suffix.lower()
    return suffix in USD_RIG_SUFFIXES or (suffix in GLTF_RIG_SUFFIXES and gltf_has_legs(path))


def _load_gltf_rig(path: Path, joints: str | Path | None) -> Rig:
    _, skins = _gltf_skeleton(path)
    up = np.array([0.0, 1.0, 0.0])
    def candidates() -> Iterator[tuple]:
        for position, (names, parents, bind, nodes) in enumerate(skins):
            if len(names) > MAX_JOINTS:
                raise SkeletonError(path, f"/skins/{position}/joints", f"{len(names)} joints, more than {MAX_JOINTS}",
                                    "export a smaller skeleton")
            yield names, parents, bind, up, {"meters_per_unit": 1.0, "skin": position, "nodes": tuple(nodes)}

    return _first_with_legs(path, joints, "gltf", candidates())


def _first_with_legs(path: Path, joints: str | Path | None, kind: str,
                     skeletons: Iterable[tuple[tuple[str, ...], tuple[int, ...], np.ndarray, np.ndarray, dict[str, Any]]]
                     ) -> Rig:
    """The rig of the first skeleton whose legs are found, the skeletons tried in turn (names, parents,
    bind (n, 4, 4), up (3,), and what else its :class:`Rig` holds); the first one's reason when none
    has legs."""
    errors = []
    for names, parents, bind, up, extra in skeletons:
        try:
            roles, how = find_legs(names, parents, bind, up, str(path), joints)
        except SkeletonError as exc:
            errors.append(exc)
            continue
        return Rig(kind, str(path), file_sha256(path), names, parents, _with_trunk(parents, roles), how, bind,
                   _frame(bind, roles, up, str(path)), **extra)
    raise errors[0]


def _load_usd_rig(path: Path, joints: str | Path | None) -> Rig:
    from pxr import Tf, UsdGeom

    try:
        stage, _ = open_usd_rig(path)
        skeletons = usd_skeletons(stage)
        meters = float(UsdGeom.GetStageMetersPerUnit(stage))
    except Tf.ErrorException:
        raise SkeletonError(path, "-", "not a readable UsdSkel stage", "export the character again") from None
    if not skeletons:
        raise SkeletonError(path, "Skeleton", "no UsdSkel Skeleton with joints and bindTransforms in the file",
                            "export the character with its armature (UsdSkel)")
    low, high = FILE_UNIT_RANGE
    if not low <= meters <= high:
        raise SkeletonError(path, "metersPerUnit", f"is {meters:g}, outside {low:g}-{high:g}",
                            "give the stage's metres per unit (0.01 for centimetres)")
    return _first_with_legs(path, joints, "usd", (
        (tuple(p.rsplit("/", 1)[-1] for p in joint_paths), parents, bind, usd_up(stage, prim),
         {"meters_per_unit": meters, "skeleton_path": str(prim.GetPath()), "ground": usd_ground(stage, prim)})
        for prim, joint_paths, parents, bind, _ in skeletons))


def load_rig(path: str | Path, joints: str | Path | None = None) -> Rig:
    """Read a rigged character and find its legs (see the module's doc).

    Raises
    ------
    SkeletonError
        Unreadable, no skin or Skeleton, no recognisable legs (the joints seen are listed).
    """
    path = Path(path)
    if path.suffix.lower() in USD_RIG_SUFFIXES:
        return _load_usd_rig(path, joints)
    return _load_gltf_rig(path, joints)


def _describe(rig: Rig) -> str:
    def pair(part: str) -> str:
        return "/".join(rig.names[rig.roles[f"{part}_{side}"]] for side in SIDES if f"{part}_{side}" in rig.roles)

    plural = {"thigh": "thighs", "shin": "shins", "foot": "feet", "toe": "toes", "upper_arm": "upper arms",
              "forearm": "forearms"}
    parts = [f"pelvis {rig.names[rig.roles['pelvis']]}"] + [f"{plural[part]} {pair(part)}" for part in PARTS + ARM_PARTS
                                                            if pair(part)]
    if "trunk" in rig.roles:
        parts.append(f"trunk {rig.names[rig.roles['trunk']]}")
    return f"rigged character ({rig.kind}, {len(rig.names)} joints), legs by {rig.how}: " + ", ".join(parts)


def _what_moves(rig: Rig, lacking: list[str]) -> list[str]:
    """The warnings of a character whose toes, arms or trunk the walk cannot move, and why."""
    warnings = [f"{side} foot: no toe joint: the toes keep their bind pose (give toe_{side} in --joints FILE)"
                for side in SIDES if f"toe_{side}" not in rig.roles]
    missing = [f"{part}_{side}" for side in SIDES for part in ARM_PARTS if f"{part}_{side}" not in rig.roles]
    if missing:
        warnings.append(f"no {', '.join(missing)} joint{'s' if len(missing) > 1 else ''} found by name: the arms keep "
                        "their bind pose (give them in --joints FILE)")
    elif "trunk" not in rig.roles:
        warnings.append("the arms do not hang below the pelvis joint: the trunk does not turn against the pelvis")
    return warnings + [note for note in lacking if "no toe joint" not in note]


def _character_summary(rig: Rig, feet: dict[str, Foot], soles: dict[str, float]) -> dict[str, Any]:
    """What was measured on a character besides its legs, centimetres (:attr:`Target.character`)."""
    def cm(value: float) -> float:
        return round(value / CM, 4)

    return {
        "joints": len(rig.names), "legs_by": rig.how,
        "roles": {role: rig.names[joint] for role, joint in sorted(rig.roles.items())},
        "bind_sole_height_cm": {side: cm(soles[side]) for side in SIDES},
        "feet_cm": {side: {"ankle_height": cm(foot.height), "heel": cm(-foot.heel[0]), "ball": cm(foot.ball[0]),
                           "ball_height": cm(foot.ball_height), "toe_tip": cm(foot.ball[0] + foot.toes[0])}
                    for side, foot in feet.items()},
    }


def rig_target(path: str | Path, joints: str | Path | None = None, name: str = "") -> tuple[Target, list[str]]:
    """The target skeleton of a rigged character (:func:`load_rig`), carrying the rig.

    Returns
    -------
    target : Target
        Lengths and hip spacing from the bind pose's joint centres; ``rig`` set; ``notes`` say
        what was found; ``landmarks`` the joint centres (metres, the rig's axes).
    warnings : list of str
    """
    rig = load_rig(path, joints)
    lengths = {}
    for side in SIDES:
        hip, knee, ankle = (rig.position(f"{part}_{side}") for part in PARTS[:3])
        lengths[f"femur_{side}"], lengths[f"tibia_{side}"] = np.linalg.norm(knee - hip), np.linalg.norm(ankle - knee)
    spacing = float(np.linalg.norm(rig.position("thigh_left") - rig.position("thigh_right")))
    for key, value in lengths.items():
        if not value > 1e-6:
            raise SkeletonError(path, key, "the joints of the segment coincide in the bind pose", _REMEDY)
    hip, knee, default = _rest_stance(rig)
    skeleton = Skeleton(float(lengths["femur_left"]), float(lengths["femur_right"]), float(lengths["tibia_left"]),
                        float(lengths["tibia_right"]), spacing, hip, knee, name=name or Path(path).stem)
    warnings = []
    try:
        skeleton.check_rest()
    except SkeletonError:
        warnings.append(f"the bind pose's stance ({math.degrees(hip):.1f} / {math.degrees(knee):.1f} deg) is outside "
                        "the joint limits: the default stance is used")
        hip, knee = (math.radians(a) for a in DEFAULT_REST_DEG)
        default = f"{STANCE_DEFAULT_NOTE} (the bind pose's is outside the limits)"
        skeleton = skeleton.with_rest(hip, knee)
    landmarks = {f"{joint}_{side}": rig.position(f"{part}_{side}") for side in SIDES
                 for joint, part in zip(("hip", "knee", "ankle"), PARTS)}
    from .skin import character_feet, read_skin  # deferred: the skin is read only for a character

    legs = {side: lengths[f"femur_{side}"] + lengths[f"tibia_{side}"] for side in SIDES}
    feet, soles, lacking = character_feet(rig, read_skin(rig), legs)
    warnings += _what_moves(rig, lacking)
    notes = _describe(rig) + ("" if default else "; rest stance from the bind pose")
    return Target(skeleton, str(path), rig.sha256, [default] if default else [], landmarks, notes, rig=rig, feet=feet,
                  character=_character_summary(rig, feet, soles)), warnings


def rig_or_none(path: str | Path | None, joints: str | Path | None = None,
                name: str = "") -> tuple[Target, list[str]] | None:
    """:func:`rig_target` for a rigged character; None for a glTF scene without a skin (a bone scene).

    A glTF skin without recognisable legs is measured as a bone scene when it holds bones; when it
    does not, the error is the rig's (the joints seen, and how to give a map).
    """
    if path is None or not is_rig(path):
        if joints is not None:
            raise InputError("-", "joints", f"{joints} applies to a rigged character only",
                             "give a .glb/.gltf with a skin or a UsdSkel .usda/.usdc")
        return None
    if Path(path).suffix.lower() in USD_RIG_SUFFIXES or joints is not None:
        return rig_target(path, joints, name)
    try:
        return rig_target(path, joints, name)
    except SkeletonError as no_legs:
        from .bones import measure_files

        try:
            return measure_files(path, None, "m", None, None, name)
        except SkeletonError:
            raise no_legs from None


def read_target(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    """The target of a rigged character (:data:`gaitexport.targets.TARGET_READERS`'s reader)."""
    check_alone(options, "a rigged character")
    return rig_target(path, options.joints, options.name)


def read_scene(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    """A glTF file's target: a rigged character when it holds a skin with legs, else a bone scene."""
    found = None if options.meshes else rig_or_none(path, options.joints, options.name)
    from .bones import read_target as read_bones

    return found if found is not None else read_bones(path, options)
