"""The hypothesis record embedded in every asset: how it was made, so that it can be reproduced.

The record (``schemas/hypothesis.schema.json``) holds the gaitexport version; the target
skeleton (its values, its source file's name, never its folder, and that file's SHA-256); the
hypotheses with their units; the database (content hash, name, number of walks); the walks chosen per axis; the corrections;
the timing; the solver settings; and the metrics (IK maximum error, reach margin). It holds no
timestamp: the same inputs give byte-identical assets.

This module is the record's schema, building and reading only: it imports nothing above the
ground floor (errors, schema, units); :mod:`gaitexport.pipeline` gives it the parts.
"""

from __future__ import annotations

import math
from typing import Any

from .. import __version__
from ..errors import InputError
from ..io.schema import check_document
from ..resources import load_schema
from ..units import CM

__all__ = ["build_record", "record_hypotheses", "check_record", "FORMAT", "CONVENTIONS"]

FORMAT = "gaitexport-hypothesis"
CONVENTIONS = {
    "angles": "the chain's (Pronost et al. 2005): hip flexion positive, knee flexion negative, radians in the "
              "record, degrees in the .mot and the CSV's *_deg columns; OpenSim's coordinate names",
    "clinical": "the CSV's *_clinical_deg columns: ISB/clinical signs, knee flexion positive",
    "frame": "x forward, y left, z up, metres, the ground at z = 0 (glTF: Y up, Z forward)",
}
"""The sign conventions of the angles the assets carry, named in every record."""


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return float(f"{value:.12g}")
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):
        return _clean(value.item())
    return value


def build_record(target: dict[str, Any], hypotheses: dict[str, Any], database: dict[str, Any],
                 retargeting: dict[str, Any], chosen: dict[str, Any], corrections: dict[str, Any],
                 timing: dict[str, Any], solver: dict[str, Any], metrics: dict[str, Any],
                 character: dict[str, Any] | None = None) -> dict[str, Any]:
    """The hypothesis record from its parts (see the module docstring), JSON-ready: numpy values made
    plain, floats to 12 significant digits, validated against its schema.

    Parameters
    ----------
    target : dict
        ``descriptor`` (the skeleton as a descriptor document), ``source``, ``source_sha256``, ``defaults``
        (the fields that took their default), ``given`` (the fields an option set, and which).
    hypotheses : dict
        SI values: ``step``, ``spacing``, ``stance_height`` (m), ``rest_hip``, ``rest_knee`` (rad),
        ``speed`` (m/s), ``cadence`` (steps/min) and ``froude``, the last two possibly None.
    database, retargeting, chosen, corrections, timing, solver, metrics : dict
        As the schema names them.
    character : dict, optional
        For a rigged character: what was measured on it and what its arms do (the schema's ``character``).

    Raises
    ------
    InputError
        A part that fails the schema (a bug of the caller).
    """
    record = {
        "format": FORMAT,
        "version": 1,
        "gaitexport": __version__,
        "target": target,
        "hypotheses": {
            "step_cm": hypotheses["step"] / CM,
            "spacing_cm": hypotheses["spacing"] / CM,
            "stance_height_cm": hypotheses["stance_height"] / CM,
            "rest_stance_deg": {"hip": math.degrees(hypotheses["rest_hip"]),
                                "knee": math.degrees(hypotheses["rest_knee"])},
            "speed_m_s": hypotheses["speed"],
            "cadence_steps_min": hypotheses["cadence"],
            "froude": hypotheses["froude"],
        },
        "database": database,
        "retargeting": retargeting,
        "chosen": chosen,
        "corrections": corrections,
        "timing": timing,
        "solver": solver,
        "metrics": metrics,
        "conventions": CONVENTIONS,
    }
    if character is not None:
        record["character"] = character
    record = _clean(record)
    check_record(record, "record")
    return record


def record_hypotheses(record: dict[str, Any]) -> dict[str, Any]:
    """The hypotheses of a checked record in SI units (the inverse of :func:`build_record`'s):
    ``step``, ``spacing``, ``stance_height`` (m), ``speed`` (m/s), ``cadence``, ``froude``."""
    h = record["hypotheses"]
    return {"step": h["step_cm"] * CM, "spacing": h["spacing_cm"] * CM, "stance_height": h["stance_height_cm"] * CM,
            "speed": h["speed_m_s"], "cadence": h["cadence_steps_min"], "froude": h["froude"]}


def _with_descriptor(schema: dict[str, Any]) -> dict[str, Any]:
    """The record's schema with its target's descriptor checked as a descriptor is
    (``schemas/skeleton.schema.json``, its definitions beside the record's): ``reproduce`` makes the
    target from it."""
    skeleton = load_schema("skeleton")
    descriptor = {key: value for key, value in skeleton.items() if key not in ("$schema", "$id", "$defs")}
    target = schema["properties"]["target"]
    return {**schema, "$defs": {**schema.get("$defs", {}), **skeleton.get("$defs", {})},
            "properties": {**schema["properties"], "target": {**target, "properties": {
                **target["properties"], "descriptor": descriptor}}}}


def check_record(record: Any, source: str) -> None:
    """Validate a record against ``schemas/hypothesis.schema.json``, its target's descriptor against
    ``schemas/skeleton.schema.json``.

    Raises
    ------
    InputError
        The first error, with its JSON path.
    """
    check_document(record, "hypothesis", source, InputError, "give an asset made by gaitexport, unedited",
                   _with_descriptor)
