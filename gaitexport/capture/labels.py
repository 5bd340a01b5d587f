"""Marker and joint labels -> anatomical landmarks, through label maps kept as data.

A label map is a JSON file (``gaitexport/data/labels/*.json``)::

    {"name": "plug-in-gait",
     "landmarks": {"knee_centre": ["{S}KJC", "{S}FEO"], "sacrum": ["SACR"], ...}}

``{S}`` stands for ``L``/``R`` and ``{side}`` for ``Left``/``Right``; a landmark whose labels
have no side placeholder is unsided (``sacrum``). Keys may also name a side explicitly
(``"knee_centre_left": ["LKNEE_JC"]``). Matching ignores case and a Vicon subject prefix
(``Subject:LASI``). The candidates of a landmark are tried in order, user maps first, so the
first label that a file has wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..io.files import read_json
from ..resources import DATA_DIR

__all__ = ["LabelMap", "SIDES", "SIDED_LANDMARKS", "builtin_maps", "load_label_map", "resolve"]

SIDES = ("left", "right")
SIDED_LANDMARKS = (
    "hip_centre",
    "knee_centre",
    "ankle_centre",
    "asis",
    "psis",
    "lateral_epicondyle",
    "medial_epicondyle",
    "knee_marker",
    "lateral_malleolus",
    "medial_malleolus",
    "ankle_marker",
    "heel",
    "toe",
    "shoulder",
    "elbow",
    "wrist",
    "pelvis_angles",
    "hip_angles",
    "knee_angles",
    "ankle_angles",
    "shoulder_angles",
    "elbow_angles",
)
UNSIDED_LANDMARKS = ("sacrum", "trunk_top")
_PLACEHOLDERS = {"left": {"S": "L", "side": "Left"}, "right": {"S": "R", "side": "Right"}}


@dataclass(frozen=True)
class LabelMap:
    """Candidate labels per landmark key (``knee_centre_left``, ``sacrum``, ...), in priority order."""

    name: str
    candidates: dict[str, tuple[str, ...]]

    def merged(self, other: LabelMap) -> LabelMap:
        """This map's candidates first, then ``other``'s."""
        keys = list(dict.fromkeys([*self.candidates, *other.candidates]))
        merged = {
            key: tuple(dict.fromkeys(self.candidates.get(key, ()) + other.candidates.get(key, ())))
            for key in keys
        }
        return LabelMap(f"{self.name}+{other.name}", merged)


def _expand(name: str, landmarks: dict[str, list[str]], source: str) -> LabelMap:
    candidates: dict[str, tuple[str, ...]] = {}
    for key, labels in landmarks.items():
        if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
            raise InputError(source, f"landmarks/{key}", "is not a list of labels", 'write ["LABEL", ...]')
        base = key.removesuffix("_left").removesuffix("_right")
        if base not in SIDED_LANDMARKS + UNSIDED_LANDMARKS:
            known = ", ".join(SIDED_LANDMARKS + UNSIDED_LANDMARKS)
            raise InputError(source, f"landmarks/{key}", "is not a known landmark", f"use one of {known}")
        if base in UNSIDED_LANDMARKS or key != base:
            candidates[key] = tuple(labels)
            continue
        for side in SIDES:
            candidates[f"{key}_{side}"] = tuple(label.format(**_PLACEHOLDERS[side]) for label in labels)
    return LabelMap(name, candidates)


def load_label_map(path: str | Path) -> LabelMap:
    """Read a label map file (the format in the module docstring).

    Raises
    ------
    InputError
        When the file is missing, is not JSON or names an unknown landmark.
    """
    path = Path(path)
    document = read_json(path, "a label map JSON file")
    if not isinstance(document, dict) or not isinstance(document.get("landmarks"), dict):
        raise InputError(path, "landmarks", "missing or not an object", 'write {"landmarks": {...}}')
    return _expand(str(document.get("name", path.stem)), document["landmarks"], str(path))


def builtin_maps() -> LabelMap:
    """All label maps shipped with gaitexport, merged (alphabetical order of their files)."""
    maps = [load_label_map(path) for path in sorted((DATA_DIR / "labels").glob("*.json"))]
    merged = maps[0]
    for other in maps[1:]:
        merged = merged.merged(other)
    return merged


def _normalise(label: str) -> str:
    """Upper case, without a Vicon subject prefix (``Subject:LASI``; ``mixamorig:`` is kept)."""
    label = label.strip().upper()
    prefix, colon, rest = label.partition(":")
    return rest if colon and prefix != "MIXAMORIG" else label


def resolve(labels: list[str], label_map: LabelMap) -> dict[str, str]:
    """Landmark key -> the file's label, for every landmark the file has.

    Parameters
    ----------
    labels : list of str
        The labels as they appear in the file.
    label_map : LabelMap
    """
    by_name: dict[str, str] = {}
    for label in labels:
        by_name.setdefault(_normalise(label), label)
    found: dict[str, str] = {}
    for key, candidates in label_map.candidates.items():
        for candidate in candidates:
            hit = by_name.get(_normalise(candidate))
            if hit is not None:
                found[key] = hit
                break
    return found
