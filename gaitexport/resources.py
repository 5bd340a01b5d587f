"""Where the files gaitexport ships live: JSON Schemas, label maps, the default database.

The schemas live in the repository's top-level ``schemas/`` folder and are copied into the
wheel as ``gaitexport/schemas``; both places are looked up, the installed one first.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["PACKAGE_DIR", "DATA_DIR", "schema_path", "load_schema", "DEFAULT_DATABASE"]

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"
DEFAULT_DATABASE = DATA_DIR / "default_database.json"
"""The embedded default walk database (built from ../shared/data; see NOTICE)."""


def schema_path(name: str) -> Path:
    """Path of a shipped JSON Schema, e.g. ``schema_path("database")``.

    Raises
    ------
    FileNotFoundError
        When neither the installed copy nor the source tree has it (a broken install).
    """
    filename = f"{name}.schema.json"
    for folder in (PACKAGE_DIR / "schemas", PACKAGE_DIR.parent / "schemas"):
        if (folder / filename).is_file():
            return folder / filename
    raise FileNotFoundError(f"schema {filename} is not installed with gaitexport")


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict[str, Any]:
    """A shipped JSON Schema as a dictionary (cached)."""
    return json.loads(schema_path(name).read_text(encoding="utf-8"))
