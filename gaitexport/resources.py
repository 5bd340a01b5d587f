"""Where the files gaitexport ships live: JSON Schemas, label maps, the default database.

The schemas live in the repository's top-level ``schemas/`` folder and are copied into the
wheel as ``gaitexport/schemas``; both places are looked up, the installed one first.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["PACKAGE_DIR", "DATA_DIR", "schema_path", "load_schema", "DEFAULT_DATABASE", "DEFAULT_DATABASE_ID"]

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"
DEFAULT_DATABASE = DATA_DIR / "default_database.json"
"""The embedded default walk database (built from ../shared/data; see NOTICE)."""
DEFAULT_DATABASE_ID = "cc97e81ec73f5888058c4d915aa10e48f65095b43ac1a6295dae7e905bc39b8e"
"""The id of the embedded default database as shipped (the SHA-256 of its canonical content). That
content is checked against the database schema by the tests (``tests/test_database.py``, which also
hold this id to the file's); a database whose content hashes to it is that content, and its load skips
the schema check: the check's library and compiled validator take about 11 MB and 25 ms in each
process that loads a database (the main command, a sweep, whose local workers inherit what it loaded,
each Dask worker). Any other content, the default edited included, is checked whole."""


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
