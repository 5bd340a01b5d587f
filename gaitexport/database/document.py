"""The walk database's document: its canonical content and id, and its files (written and loaded
through the forms of :data:`gaitexport.database.CONTAINERS`; the JSON form is this module's).

A database is one file, validated against ``schemas/database.schema.json`` on every load (but the
shipped default's content, known by its id: :data:`~gaitexport.resources.DEFAULT_DATABASE_ID`): JSON (the
default's form, below), or for thousands of walks the columns form (``.npz``,
:mod:`gaitexport.database.columns`: the walks' numbers as arrays, loaded ten times faster), by its
suffix. Per walk (one gait cycle of one side) it holds the Hermite model normalised by the leg
length (as the paper does), the measured poulaine resampled on 101 phases with its times, the walk's
parameters, its speed profile, how its timing is known (``measured`` or ``nominal``:
time-normalised), its left-right asymmetry and warnings, the fit RMS and its provenance (source file
and SHA-256, subject, side, frames, licence). Per rejected cycle or file it holds the reason. The
average speed profile of the walks with measured timing closes the file.

Its ``id`` is the SHA-256 of its canonical content (:mod:`gaitexport.database.canonical`).

The JSON file is that canonical content with ``id`` and ``generator`` put first::

    {"id":"<64 hex digits>","generator":"gaitexport 0.1.0",<the canonical content without its brace>

so that loading hashes the file's bytes once, without serialising anything again.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DatabaseError
from ..io.files import parse_json, read_regular_bytes
from ..io.schema import check_document
from ..io.writing import atomic_write_bytes
from ..model.speed import AverageSpeedProfile
from ..resources import DEFAULT_DATABASE, DEFAULT_DATABASE_ID
from . import CONTAINERS, form_of
from .canonical import canonical_bytes
from .walks import Database, WalkList, held_as_columns

__all__ = ["FORMAT", "VERSION", "database_bytes", "validate_document", "write_database",
           "load_database", "whole_document", "check_output_form", "file_bytes", "read_file"]


FORMAT = "gaitexport-walk-database"


VERSION = 4
"""Version 4: each walk holds its measured sagittal angles (``angles``: hip, knee, ankle; ``arms``:
shoulder, elbow, where the capture has them) over 101 points from its foot strike, and its knee at
mid-stance (``parameters.mid_stance_knee_rad``), which its stance class is measured by. Version 3:
each walk states its timing (measured or nominal), its left-right asymmetry and its warnings. Version 2: canonical content at stated resolutions, hashed as written (version 1 hashed
floats rounded to 10 significant digits, which the last bits of a kernel could change)."""


_MAX_DATABASE_BYTES = 4 << 30
"""The largest database file read (4 GiB: 100 times the default database is 86 MB)."""


_HEAD = re.compile(rb'\A\{"id":"([0-9a-f]{64})","generator":"([^"\\]{0,200})",')


def database_bytes(document: dict[str, Any]) -> bytes:
    """The file of a database document: its id and generator, then its canonical content."""
    content = canonical_bytes(document)
    head = json.dumps({"id": hashlib.sha256(content).hexdigest(), "generator": document.get("generator", "")},
                      separators=(",", ":")).encode("ascii")
    return head[:-1] + b"," + content[1:] + b"\n"


def validate_document(document: Any, source: str) -> None:
    check_document(document, "database", source, DatabaseError, "rebuild it with 'gaitexport db build'")


def file_bytes(document: dict[str, Any]) -> tuple[bytes, str]:
    """The JSON file of a validated database document (:func:`database_bytes`), and its id."""
    data = database_bytes(document)
    return data, _HEAD.match(data).group(1).decode("ascii")


def read_file(path: Path, data: bytes) -> tuple[dict[str, Any], None]:
    """The document of a JSON database file's bytes (its hash and schema checked); no columns."""
    return _parse(path, data), None


def write_database(document: dict[str, Any], path: str | Path) -> Path:
    """Validate a database document against its schema and write it atomically, in the form its
    suffix names (:data:`CONTAINERS`; see the module docstring for the JSON layout). The document's
    ``id`` becomes the written file's (the ``.npz`` form has its own). Raises DatabaseError for
    another suffix (:func:`check_output_form`)."""
    check_output_form(path)
    validate_document(document, str(path))
    data, document["id"] = form_of(path).file_bytes(document)
    return atomic_write_bytes(path, data)


def _plain(value: Any) -> Any:
    """A record's arrays as lists and numpy scalars as Python's (the columns form keeps its numbers
    as arrays)."""
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_plain(item) for item in value]
    return value.tolist() if isinstance(value, np.ndarray | np.generic) else value


def whole_document(database: Database) -> dict[str, Any]:
    """A loaded database's document with every walk's record whole and plain, as
    :func:`build_database` makes it: what :func:`write_database` writes in either form."""
    return {**database.document, "walks": [_plain(record) for record in database.walks.records]}


def _parse(path: Path, data: bytes) -> dict[str, Any]:
    """The document of a database file's bytes, its hash checked on the bytes as written."""
    head = _HEAD.match(data)
    document = parse_json(data, path, "a database built by 'gaitexport db build'", DatabaseError, check_floats=False)
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise DatabaseError(path, "format", "not a gaitexport walk database", "give a file made by 'gaitexport db build'")
    if document.get("version") != VERSION:
        raise DatabaseError(path, "version", f"version {document.get('version')!r}, this gaitexport reads {VERSION}",
                            "rebuild the database with this version of gaitexport")
    content = b"{" + data[head.end():].rstrip(b"\n") if head else b""
    digest = hashlib.sha256(content).hexdigest() if head else None
    if digest != DEFAULT_DATABASE_ID:  # the shipped default's content, checked by the tests
        validate_document(document, str(path))
    if digest != document["id"]:  # None without a head: never an id
        raise DatabaseError(path, "id", "the content does not match its hash (corrupt or edited)",
                            "rebuild it with 'gaitexport db build'")
    return document


def check_output_form(path: str | Path) -> None:
    """Raise DatabaseError (field ``output``) before any work for a database to be written whose
    suffix names none of the :data:`CONTAINERS` forms."""
    suffix = Path(path).suffix.lower()
    if suffix not in CONTAINERS:
        raise DatabaseError("-", "output", f"{Path(path).name} names no database form by its suffix ({suffix or 'none'})",
                            f"name it {' or '.join(CONTAINERS)} (.npz: the columns form, for thousands of walks)")


def load_database(path: str | Path | None = None, compact: bool = False) -> Database:
    """Load and check a database (the embedded default when ``path`` is None).

    The file is checked against its schema on every load (but the embedded default's content, known
    by its id, :data:`~gaitexport.resources.DEFAULT_DATABASE_ID`, which the tests check), and its
    bytes against its id.

    Parameters
    ----------
    path : str or Path, optional
        A ``.json`` or ``.npz`` database file.
    compact : bool
        Hold the JSON form's numbers as arrays, as the columns form's are (:func:`held_as_columns`:
        4.0 MB less for the default database, for 11 ms more: what a sweep's processes keep all
        their life).

    Raises
    ------
    DatabaseError
        Missing, not JSON, another format or version, failing its schema (its values within physical
        bounds: legs and lengths, durations, speeds, 101 samples per cycle), two walks of one id, a
        model's phases or a cycle's times that do not increase from 0, or whose content does not
        match its id (corrupt or edited).
    """
    path = Path(path) if path is not None else DEFAULT_DATABASE
    data = read_regular_bytes(path, "a database built by 'gaitexport db build'", DatabaseError, _MAX_DATABASE_BYTES)
    document, columns = form_of(path).read_file(path, data)
    asp = document["average_speed_profile"]
    if columns is None and compact:
        columns = held_as_columns(document["walks"])
    walks = WalkList(document["walks"], columns)
    _check_walks(path, walks)
    if columns:  # the records are made whole on first use
        document["walks"] = walks.records
    return Database(
        path=path,
        document=document,
        walks=walks,
        speed_profile=AverageSpeedProfile(
            asp["basis"], np.asarray(asp["fits"][asp["basis"]]["coefficients"]), np.asarray(asp["samples"])
        ),
    )


_INCREASING_FROM_0 = (("model", "phases"), ("measured", "time_s"))
"""The walk members that start at 0 and increase (the Hermite loop's phases, a cycle's sample times)."""


def _check_walks(path: Path, walks: WalkList) -> None:
    """What the schema cannot say of the walks, in either form: their ids unique (a walk is found by
    its id), and the members of :data:`_INCREASING_FROM_0` starting at 0 and increasing.

    Raises
    ------
    DatabaseError
        At the JSON path of the first walk at fault.
    """
    first: dict[str, int] = {}
    for k, walk_id in enumerate(walks.member(("id",))):
        if first.setdefault(walk_id, k) != k:
            raise DatabaseError(path, f"/walks/{k}/id", f"{walk_id[:60]!r} is also the id of walk {first[walk_id]}",
                                "rebuild it with 'gaitexport db build' (each walk has its own id)")
    for key in _INCREASING_FROM_0:
        values = walks.column(key)
        bad = np.flatnonzero((values[:, 0] != 0.0) | (np.diff(values, axis=1) <= 0.0).any(axis=1))
        if len(bad):
            raise DatabaseError(path, f"/walks/{bad[0]}/{'/'.join(key)}", "does not start at 0 and increase",
                                "rebuild it with 'gaitexport db build'")
