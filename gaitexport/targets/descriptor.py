"""Target skeletons given as a JSON descriptor (``schemas/skeleton.schema.json``), and a target written as one.

A descriptor gives a skeleton in a few numbers::

    {"name": "Lucy (A.L. 288-1)", "units": "cm", "femur": 26.50, "tibia": 27.29,
     "rest_stance": {"hip_deg": 17.14, "knee_deg": -31.62}}

Defaults, when a field is absent:

* ``hip_spacing``: 0.20 x the mean leg length, the proportion of OpenSim's Gait2392 model
  (16.7 cm for a 82.6 cm leg; about 11 cm for Lucy);
* ``rest_stance``: the paper's typical normal stance, hip 10 deg, knee -22 deg (§3.1);
* a ``stance_height`` (pelvis centre to ankle at the reference stance) is turned into angles with
  the ankle under the hip in the sagittal plane (the reference stance's definition, §3.1);
* ``joint_limits_deg``: :data:`gaitexport.model.chain.DEFAULT_LIMITS_DEG` for every DOF not named.

Validation errors name the JSON path: ``lucy.json: /femur: -3 is not greater than 0; ...``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HypothesisError, SkeletonError
from ..io.files import file_sha256, read_json
from ..io.schema import check_document
from ..io.writing import atomic_write_text
from ..model.chain import DEFAULT_LIMITS_DEG, DOF_NAMES, Skeleton
from ..model.foot import ANKLE_HEIGHT_RATIO, Foot, default_foot
from ..units import CM
from .target import (
    DEFAULT_REST_DEG,
    HIP_SPACING_RATIO,
    STANCE_DEFAULT_NOTE,
    Target,
    TargetOptions,
    check_alone,
    source_names,
)

__all__ = [
    "load_descriptor",
    "descriptor_from_target",
    "write_descriptor",
    "rest_angles_from_height",
    "validate_document",
]


def validate_document(document: Any, source: str, schema: str = "skeleton") -> None:
    """Check a document against a shipped schema.

    Raises
    ------
    SkeletonError
        The first error, with its JSON path (``/femur``) and a remedy.
    """
    check_document(document, schema, source, SkeletonError)


def _sided(value: Any) -> tuple[float, float]:
    if isinstance(value, dict):
        return float(value["left"]), float(value["right"])
    return float(value), float(value)


def rest_angles_from_height(femur: float, tibia: float, height: float, source: str = "-") -> tuple[float, float]:
    """Hip and knee angles of the reference stance from the pelvis-to-ankle height.

    With the ankle under the hip in the sagittal plane (``femur sin h + tibia sin(h + k) = 0``), the
    height ``femur cos h + tibia cos(h + k)`` fixes the hip angle ``h``; ``k`` is the knee angle
    (negative). Lengths in metres; angles in radians.

    Raises
    ------
    HypothesisError
        A height not shorter than the leg, or too short for the knee to reach.
    """
    def knee_of(hip: float) -> float:
        return -hip - math.asin(min(1.0, femur * math.sin(hip) / tibia))

    def height_of(hip: float) -> float:
        return femur * math.cos(hip) + tibia * math.cos(hip + knee_of(hip))

    top = math.asin(min(1.0, tibia / femur)) if femur > tibia else math.pi / 2
    lowest = height_of(top)
    leg = femur + tibia
    if not lowest < height < leg:
        raise HypothesisError(
            source, "rest_stance/stance_height", f"{height / CM:.2f} cm is outside the reachable "
            f"{lowest / CM:.2f}-{leg / CM:.2f} cm for this leg", "give a height shorter than femur + tibia"
        )
    from scipy.optimize import brentq  # deferred: scipy.optimize is slow to import

    hip = brentq(lambda h: height_of(h) - height, 0.0, top, xtol=1e-14)
    return hip, knee_of(hip)


def _limits(document: dict[str, Any]) -> np.ndarray:
    given = document.get("joint_limits_deg", {})
    return np.radians([given.get(name, DEFAULT_LIMITS_DEG[name]) for name in DOF_NAMES])


def target_from_document(document: dict[str, Any], source: str, sha256: str | None = None) -> Target:
    """A target from a validated descriptor document."""
    scale = CM if document["units"] == "cm" else 1.0
    femur_left, femur_right = (scale * v for v in _sided(document["femur"]))
    tibia_left, tibia_right = (scale * v for v in _sided(document["tibia"]))
    defaults = []
    if "hip_spacing" in document:
        hip_spacing = scale * float(document["hip_spacing"])
    else:
        hip_spacing = HIP_SPACING_RATIO * 0.5 * (femur_left + tibia_left + femur_right + tibia_right)
        defaults.append(f"hip_spacing = {HIP_SPACING_RATIO} x leg length")
    stance = document.get("rest_stance")
    if stance is None:
        hip, knee = (math.radians(a) for a in DEFAULT_REST_DEG)
        defaults.append(STANCE_DEFAULT_NOTE)
    elif "stance_height" in stance:
        hip, knee = rest_angles_from_height(
            0.5 * (femur_left + femur_right), 0.5 * (tibia_left + tibia_right), scale * stance["stance_height"], source
        )
    else:
        hip, knee = math.radians(stance["hip_deg"]), math.radians(stance["knee_deg"])
    limits = _limits(document)
    if np.any(limits[:, 0] >= limits[:, 1]):
        bad = DOF_NAMES[int(np.argmax(limits[:, 0] >= limits[:, 1]))]
        raise SkeletonError(source, f"/joint_limits_deg/{bad}", "the lower bound is not below the upper",
                            "give [lower, upper]")
    skeleton = Skeleton(femur_left, femur_right, tibia_left, tibia_right, hip_spacing, hip, knee, limits,
                        name=document["name"])
    landmarks = {k: scale * np.asarray(v, dtype=float) for k, v in document.get("landmarks", {}).items()}
    notes = document.get("provenance", {}).get("notes", "")
    return Target(skeleton, source, sha256, defaults, landmarks, notes, feet=_feet(document, skeleton, scale, source))


def _feet(document: dict[str, Any], skeleton: Skeleton, scale: float, source: str) -> dict[str, Foot] | None:
    """The feet of a descriptor: its ``foot`` lengths, of its ``foot_shape`` when it gives one, else of the
    default proportions; None when it gives no foot.

    Raises
    ------
    SkeletonError
        A shape whose heel and ball do not fit in the foot's length.
    """
    if "foot" not in document:
        return None
    lengths = dict(zip(("left", "right"), (scale * v for v in _sided(document["foot"]))))
    legs = {"left": skeleton.leg_left, "right": skeleton.leg_right}
    shapes = document.get("foot_shape")
    if shapes is None:
        return {side: default_foot(legs[side], skeleton.leg_length, lengths[side]) for side in ("left", "right")}
    feet = {}
    for side in ("left", "right"):
        shape, length = shapes[side], lengths[side]
        heel, ball = scale * shape["heel"], scale * shape["ball"]
        if not heel + ball < length:
            raise SkeletonError(source, f"/foot_shape/{side}/ball", f"the heel and the ball ({(heel + ball) / CM:.2f} cm "
                                f"from the heel) do not fit in the foot ({length / CM:.2f} cm)",
                                "give a ball nearer the ankle or a longer foot")
        feet[side] = Foot(length, scale * shape["ankle_height"], heel / length, (heel + ball) / length,
                          scale * shape["ball_height"])
    return feet


def load_descriptor(path: str | Path) -> Target:
    """Read and validate a skeleton descriptor.

    Raises
    ------
    SkeletonError
        Not JSON, or not valid against the schema (the message names the JSON path).
    HypothesisError
        A stance height the legs cannot take.
    """
    path = Path(path)
    document = read_json(path, "a skeleton descriptor JSON file", SkeletonError)
    validate_document(document, str(path))
    return target_from_document(document, str(path), file_sha256(path))


def descriptor_from_target(target: Target, units: str = "cm") -> dict[str, Any]:
    """A descriptor document for a target (lengths in ``units``, angles in degrees); its provenance names
    the target's files, not their folders (:func:`~gaitexport.targets.target.source_names`)."""
    scale = CM if units == "cm" else 1.0
    s = target.skeleton

    def length(value: float) -> float:
        return round(value / scale, 6)

    document: dict[str, Any] = {
        "name": s.name,
        "units": units,
        "femur": {"left": length(s.femur_left), "right": length(s.femur_right)},
        "tibia": {"left": length(s.tibia_left), "right": length(s.tibia_right)},
        "hip_spacing": length(s.hip_spacing),
        "rest_stance": {"hip_deg": round(math.degrees(s.rest_hip), 6), "knee_deg": round(math.degrees(s.rest_knee), 6)},
    }
    if target.feet:
        document["foot"] = {side: length(target.feet[side].length) for side in ("left", "right")}
        if not all(foot.is_default_shape() and foot.height == ANKLE_HEIGHT_RATIO * s.leg_length
                   for foot in target.feet.values()):
            document["foot_shape"] = {side: {
                "ankle_height": length(foot.height), "heel": length(-foot.heel[0]), "ball": length(foot.ball[0]),
                "ball_height": length(foot.ball_height)} for side, foot in sorted(target.feet.items())}
    limits = np.degrees(s.limits)
    changed = {name: [round(float(lo), 6), round(float(hi), 6)] for name, (lo, hi) in zip(DOF_NAMES, limits)
               if not np.allclose([lo, hi], DEFAULT_LIMITS_DEG[name])}
    if changed:
        document["joint_limits_deg"] = changed
    provenance = {"source": source_names(target.source)}
    if target.source_sha256:
        provenance["source_sha256"] = target.source_sha256
    if target.notes:
        provenance["notes"] = target.notes
    document["provenance"] = provenance
    if target.landmarks:
        document["landmarks"] = {k: [round(float(x) / scale, 6) for x in v] for k, v in sorted(target.landmarks.items())}
    return document


def write_descriptor(target: Target, path: str | Path, units: str = "cm") -> Path:
    """Write a target as a validated descriptor, atomically."""
    document = descriptor_from_target(target, units)
    validate_document(document, str(path))
    return atomic_write_text(path, json.dumps(document, indent=2) + "\n")


def read_target(path: Path, options: TargetOptions) -> tuple[Target, list[str]]:
    """The target of a descriptor file (:data:`gaitexport.targets.TARGET_READERS`'s reader)."""
    check_alone(options, "a descriptor")
    return load_descriptor(path), []
