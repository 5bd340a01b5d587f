"""The hypothesis record embedded in every asset: how it was made, so that it can be reproduced.

The record (``schemas/hypothesis.schema.json``) holds the gaitexport version; the target
skeleton (its values, its source file and that file's SHA-256); the hypotheses with their units;
the database (content hash, name, number of walks); the walks chosen per axis; the corrections;
the timing; the solver settings; and the metrics (IK maximum error, reach margin). It holds no
timestamp: the same inputs give byte-identical assets.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from . import __version__
from .database import Database
from .descriptor import descriptor_from_target
from .errors import InputError
from .motion import Motion
from .schema import check_document
from .units import CM

__all__ = ["record_of", "check_record", "FORMAT"]

FORMAT = "gaitexport-hypothesis"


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


def record_of(walk: Motion, database: Database) -> dict[str, Any]:
    """The hypothesis record of a walk (JSON-ready, validated against its schema)."""
    h = walk.hypotheses
    result = walk.retargeted
    skeleton = walk.target.skeleton
    record = {
        "format": FORMAT,
        "version": 1,
        "gaitexport": __version__,
        "target": {
            "descriptor": descriptor_from_target(walk.target),
            "source": walk.target.source,
            "source_sha256": walk.target.source_sha256,
            "defaults": list(walk.target.defaults),
        },
        "hypotheses": {
            "step_cm": h.step / CM,
            "spacing_cm": h.spacing / CM,
            "stance_height_cm": h.stance_height / CM,
            "rest_stance_deg": {"hip": math.degrees(skeleton.rest_hip), "knee": math.degrees(skeleton.rest_knee)},
            "speed_m_s": h.speed,
            "cadence_steps_min": h.cadence,
            "froude": h.froude,
        },
        "database": {"id": database.id, "name": database.name, "walks": len(database.walks)},
        "retargeting": {"blend": result.blend, "placement": result.placement},
        "chosen": result.chosen,
        "corrections": result.corrections,
        "timing": {"duration_s": result.duration, "how": result.timing, "speed_donors": result.speed_donors,
                   "speed_profile_basis": result.speed_profile.basis, "fps": walk.fps, "cycles": walk.cycles,
                   "frames": len(walk.time)},
        "solver": dataclasses.asdict(walk.ik.settings),
        "metrics": {"ik_max_error_mm": walk.ik.max_error * 1000, "reach_margin_cm": result.reach_margin / CM,
                    "double_support": [list(pair) for pair in result.double_support]},
    }
    record = _clean(record)
    check_record(record, "record")
    return record


def check_record(record: Any, source: str) -> None:
    """Validate a record against ``schemas/hypothesis.schema.json``.

    Raises
    ------
    InputError
        The first error, with its JSON path.
    """
    check_document(record, "hypothesis", source, InputError, "give an asset made by gaitexport, unedited")
