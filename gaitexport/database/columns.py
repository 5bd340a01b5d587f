"""The walk database as columns (``.npz``): for databases of thousands of walks.

The JSON file holds every number as text, which must all be parsed and schema-checked before the
first walk is used: 3.7 s for 7,900 walks. This container holds the same content with the walks'
numbers as NumPy arrays, one per numeric member of a walk (``measured/poulaine_m``: shape
(n_walks, 101, 3)), beside a JSON header with the rest. It is a ZIP file whose members are stored
(never compressed: every size is the file's, nothing expands) at fixed times, in a fixed order:

* ``header.json``: the database document in canonical JSON without its walks; ``layout``
  (:data:`LAYOUT`); ``columns``: per column its shape and the SHA-256 of its member; and
  ``shared``: the walks' records without their column members, as tables: ``walks`` (their
  number), ``members``: per top-level member of a walk its distinct values, each stored once
  (the provenance a source's walks share, the labels), and the SHA-256 of ``rows.npy``;
* ``<column>.npy`` per column (``/`` written ``.``): little-endian float64, NPY format 1.0; a
  walk without an optional member (a foot pitch) has a row of NaN there;
* ``rows.npy``: little-endian int32 (n_walks, n_members), the members' names sorted: where
  each walk's value of a member is in its table, -1 when it has none;
* ``generator.txt``: the gaitexport that wrote it.

The database's id is the SHA-256 of ``header.json``, which names every other member's hash:
loading hashes every byte once, as for the JSON form (the same walks have another id in each
form: an id names a file's content as written). ``numpy.load`` opens the arrays.

Every load checks the header against the database schema less the column members (each
distinct value of a table against its member's schema, once; the required members by the rows),
and each column against its member's schema (shape, finite, bounds): a bad value is reported at
its JSON path (``/walks/17/measured/poulaine_m``, a table's at the first walk that has it) as in
the JSON form. A walk's record is made from the tables when it is used (:class:`SharedRecords`),
its own copy once made whole (:meth:`gaitexport.database.walks.WalkList.record`).
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import struct
import zipfile
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DatabaseError
from ..io.files import parse_json
from ..io.schema import check_document
from ..resources import load_schema
from .canonical import rounded

__all__ = ["columns_bytes", "parse_columns", "SharedRecords"]

HEADER = "header.json"
ROWS = "rows.npy"
GENERATOR = "generator.txt"
LAYOUT = 2
"""The version of this layout (1: the walks' records whole in the header, before ``shared``)."""
_MAX_MEMBERS = 256
_MAX_WALKS = 10_000_000
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_FLOAT = np.dtype("<f8")
_INDEX = np.dtype("<i4")
_CHECKED_KEYWORDS = {"type", "items", "minItems", "maxItems", "minimum", "maximum", "exclusiveMinimum",
                     "exclusiveMaximum", "description", "$ref"}
_WHAT = "a database built by 'gaitexport db build'"
_REMEDY = "rebuild it with 'gaitexport db build'"


def _walk_schema() -> tuple[dict[str, Any], dict[str, Any]]:
    schema = load_schema("database")
    return schema["$defs"]["walk"], schema["$defs"]


def _resolved(node: dict[str, Any], definitions: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in node:
        node = definitions[node["$ref"].rsplit("/", 1)[-1]]
    return node


def _leaf(path: tuple[str, ...]) -> tuple[dict[str, Any] | None, bool]:
    """The schema of a walk member and whether it is required all the way down (None: no such member)."""
    node, definitions = _walk_schema()
    required = True
    for key in path:
        node = _resolved(node, definitions)
        if key not in node.get("properties", {}):
            return None, False
        required &= key in node.get("required", [])
        node = node["properties"][key]
    return node, required


def _levels(node: dict[str, Any], depth: int) -> list[dict[str, Any]] | None:
    """The schemas of an array member's levels, outermost first, ``depth`` arrays deep then the
    number (None when the member is not nested so)."""
    _, definitions = _walk_schema()
    levels = []
    for _ in range(depth):
        node = _resolved(node, definitions)
        if "items" not in node:
            return None
        levels.append(node)
        node = node["items"]
    node = _resolved(node, definitions)
    return None if "items" in node else [*levels, node]


def _checkable(node: dict[str, Any], shape: tuple[int, ...]) -> bool:
    """Whether a member of this schema and shape is checked exactly by :func:`_check_column`: arrays
    of numbers nested ``len(shape)`` deep, each level of at least one item (a row has a minimum and a
    maximum), with no keyword but counts, bounds and types."""
    levels = _levels(node, len(shape))
    if levels is None or any(set(level) - _CHECKED_KEYWORDS for level in levels) or any(
            level.get("minItems", 0) < 1 for level in levels[:-1]):
        return False
    kinds = levels[-1].get("type")
    return "number" in (kinds if isinstance(kinds, list) else [kinds])


def _float_shape(value: Any) -> tuple[int, ...] | None:
    """The shape of a member made of floats only, as nested lists (None: anything else; ints and
    bools stay JSON, so that the content keeps its types)."""
    if isinstance(value, float):
        return ()
    if not isinstance(value, list) or not value:
        return None
    first = _float_shape(value[0])
    if first is None or any(_float_shape(item) != first for item in value[1:]):
        return None
    return (len(value), *first)


def _leaves(record: dict[str, Any], prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], tuple[int, ...]]:
    """Path -> shape of every member of a record made of floats only."""
    found = {}
    for key, value in record.items():
        if isinstance(value, dict):
            found.update(_leaves(value, (*prefix, key)))
        elif (shape := _float_shape(value)) is not None:
            found[(*prefix, key)] = shape
    return found


def _column_paths(walks: list[dict[str, Any]]) -> dict[tuple[str, ...], tuple[int, ...]]:
    """The walk members kept as columns, with their shape per walk: those made of floats only, of
    one shape in every walk that has them, present in every walk unless optional, and checkable."""
    per_walk = [_leaves(walk) for walk in walks]
    shapes: dict[tuple[str, ...], set] = {}
    for leaves in per_walk:
        for path, shape in leaves.items():
            shapes.setdefault(path, set()).add(shape)
    chosen = {}
    for path, found in sorted(shapes.items()):
        node, required = _leaf(path)
        present = sum(path in leaves for leaves in per_walk)
        if (len(found) == 1 and node is not None and (present == len(walks) or not required)
                and _checkable(node, next(iter(found)))):
            chosen[path] = next(iter(found))
    return chosen


def _pop(record: dict[str, Any], path: tuple[str, ...], shape: tuple[int, ...] | None = None) -> Any:
    """The member at ``path`` taken out of the record (None when absent); with ``shape``, only when it is
    floats of that shape (anything else stays in the record, to be checked as JSON)."""
    node = record
    for key in path[:-1]:
        node = node.get(key)
        if not isinstance(node, dict):
            return None
    if shape is not None and _float_shape(node.get(path[-1])) != shape:
        return None
    return node.pop(path[-1], None)


def _npy(array: np.ndarray, dtype: np.dtype = _FLOAT) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.ascontiguousarray(array, dtype=dtype), version=(1, 0), allow_pickle=False)
    return buffer.getvalue()


def _shared_members(walks: list[dict[str, Any]]) -> tuple[dict[str, list[Any]], np.ndarray]:
    """The walks' records (their column members taken out) as tables: per top-level member its
    distinct values, in order of first use, and (n_walks, n_members) int32 rows, member ``j`` of
    the sorted names: the position of walk ``i``'s value in its table, -1 when it has none."""
    names = sorted({key for walk in walks for key in walk})
    tables: dict[str, list[Any]] = {name: [] for name in names}
    rows = np.full((len(walks), len(names)), -1, dtype=_INDEX)
    for j, name in enumerate(names):
        positions: dict[bytes, int] = {}
        for i, walk in enumerate(walks):
            if name in walk:
                text = _canonical_json(walk[name])
                if text not in positions:
                    positions[text] = len(tables[name])
                    tables[name].append(walk[name])
                rows[i, j] = positions[text]
    return tables, rows


def _member_name(path: tuple[str, ...]) -> str:
    return ".".join(path) + ".npy"


def _canonical_json(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("ascii")


def columns_bytes(content: dict[str, Any], generator: str) -> tuple[bytes, str]:
    """The ``.npz`` file of a database's canonical content (rounded, without ``id`` and
    ``generator``), and its id.

    Returns
    -------
    data : bytes
    id : str
        The SHA-256 of its header.
    """
    walks = [json.loads(_canonical_json(walk)) for walk in content["walks"]]  # copies: the members are taken out
    paths = _column_paths(walks)
    members, columns = [], {}
    for path, shape in paths.items():
        array = np.full((len(walks), *shape), np.nan)
        for row, walk in enumerate(walks):
            value = _pop(walk, path, shape)
            if value is not None:
                array[row] = value
        blob = _npy(array)
        members.append((_member_name(path), blob))
        columns["/".join(path)] = {"shape": list(shape), "sha256": hashlib.sha256(blob).hexdigest()}
    values, rows = _shared_members(walks)
    rows_blob = _npy(rows, _INDEX)
    shared = {"walks": len(walks), "members": values, "sha256": hashlib.sha256(rows_blob).hexdigest()}
    rest = {key: value for key, value in content.items() if key != "walks"}
    header = _canonical_json({**rest, "layout": LAYOUT, "columns": columns, "shared": shared})
    members = [(HEADER, header), *members, (ROWS, rows_blob), (GENERATOR, generator.encode("utf-8"))]
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for name, blob in members:
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.create_system, info.external_attr = 3, 0o644 << 16
            archive.writestr(info, blob)
    return buffer.getvalue(), hashlib.sha256(header).hexdigest()


@dataclass(frozen=True)
class _WithoutColumns:
    """The database schema for a header whose walks lack ``columns`` (paths of walk members): those
    members not required (the columns hold them), ``columns`` and ``layout`` allowed, the walks
    as ``shared`` tables, each distinct value checked against its member's schema (the required
    members' rows are :meth:`required`'s), no ``id`` stored (it is the header's hash). Hashable
    by value, so that each set of columns compiles once."""

    columns: frozenset[tuple[str, ...]]

    def __call__(self, schema: dict[str, Any]) -> dict[str, Any]:
        schema = json.loads(json.dumps(schema))
        definitions = schema["$defs"]
        for path in self.columns:
            node = definitions["walk"]
            for key in path[:-1]:
                node = _resolved(node["properties"][key], definitions) if key in node.get("properties", {}) else {}
            if path[-1] in node.get("required", []):
                node["required"] = [key for key in node["required"] if key != path[-1]]
        walk = definitions["walk"]
        if set(walk) - _WALK_KEYWORDS or set(schema["properties"]["walks"]) - _WALKS_KEYWORDS:
            raise ValueError("the walk schema has keywords the columns form's tables do not check")
        schema["required"] = [key for key in schema["required"] if key not in ("id", "walks")]
        schema["properties"]["walks"] = False
        schema["properties"]["columns"] = {"type": "object", "maxProperties": _MAX_MEMBERS, "additionalProperties": {
            "type": "object", "required": ["shape", "sha256"], "additionalProperties": False,
            "properties": {"shape": {"type": "array", "items": {"type": "integer", "minimum": 1, "maximum": 100000},
                                     "maxItems": 3},
                           "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"}}}}
        schema["properties"]["layout"] = {"const": LAYOUT}
        schema["properties"]["shared"] = {
            "type": "object", "required": ["walks", "members", "sha256"], "additionalProperties": False,
            "properties": {
                "walks": {"type": "integer", "minimum": 1, "maximum": _MAX_WALKS},
                "members": {"type": "object", "additionalProperties": False, "properties": {
                    name: {"type": "array", "items": member} for name, member in walk["properties"].items()
                    if (name,) not in self.columns}},
                "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"}}}
        return schema

    def required(self) -> list[str]:
        """The members every walk's record has in the tables."""
        walk, _ = _walk_schema()
        return [name for name in walk["required"] if (name,) not in self.columns]


_WALK_KEYWORDS = {"type", "required", "additionalProperties", "properties", "description"}
_WALKS_KEYWORDS = {"type", "minItems", "items", "description"}
"""What the walk's and the walks' schemas may say: the tables' checks (each distinct value against
its member's schema, the required members' rows, the number of walks) are then the schema's."""


def _fail(path: Any, field: str, problem: str) -> DatabaseError:
    return DatabaseError(path, field, problem, _REMEDY)


_LOCAL_HEADER = struct.Struct("<4s5H3I2H")
"""A ZIP local file header: signature, version, flags, method, time, date, CRC-32, sizes, name and
extra field lengths (APPNOTE 4.3.7)."""


def _members(path: Any, data: bytes) -> dict[str, memoryview]:
    """The members of the ZIP as views of its bytes (no copy), checked: stored, unique, within the
    file, no more than a database has. Their hashes are checked against the header; the header's
    own CRC-32 here."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            infos = archive.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, NotImplementedError, EOFError, OSError,
            RuntimeError, OverflowError, KeyError) as exc:
        raise _fail(path, "-", f"not a database's ZIP ({type(exc).__name__}: {str(exc)[:120]})") from None
    if len(infos) > _MAX_MEMBERS or len({i.filename for i in infos}) != len(infos):
        raise _fail(path, "-", f"{len(infos)} members, some repeated or more than a database has")
    view, members = memoryview(data), {}
    for info in infos:
        local = view[info.header_offset:info.header_offset + _LOCAL_HEADER.size]
        if len(local) < _LOCAL_HEADER.size or bytes(local[:4]) != b"PK\x03\x04":
            raise _fail(path, info.filename, "its local header is not where the ZIP's directory says")
        *_, name_length, extra_length = _LOCAL_HEADER.unpack(local)
        start = info.header_offset + _LOCAL_HEADER.size + name_length + extra_length
        if (info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 1 or info.compress_size != info.file_size
                or start + info.file_size > len(data)):
            raise _fail(path, info.filename, "compressed, encrypted or beyond the file (the writer stores members)")
        members[info.filename] = view[start:start + info.file_size]
    if HEADER in members and zlib.crc32(members[HEADER]) != next(i.CRC for i in infos if i.filename == HEADER):
        raise _fail(path, HEADER, "its CRC-32 does not match (corrupt)")
    return members


def _array(path: Any, name: str, blob: memoryview, shape: tuple[int, ...], dtype: np.dtype = _FLOAT) -> np.ndarray:
    """An array from its NPY bytes: ``dtype`` (float64), C order, of exactly ``shape`` (never a pickle)."""
    stream = io.BytesIO(blob[:_MAX_NPY_HEADER])
    try:
        if np.lib.format.read_magic(stream) != (1, 0):
            raise ValueError("not NPY format 1.0")
        stored, fortran, stored_dtype = np.lib.format.read_array_header_1_0(stream)
    except (ValueError, SyntaxError, TypeError, OverflowError) as exc:
        raise _fail(path, name, f"not an NPY array ({str(exc)[:120]})") from None
    if stored_dtype != dtype or fortran or tuple(stored) != shape:
        raise _fail(path, name, f"{stored_dtype} {tuple(stored)}{' Fortran order' if fortran else ''}, "
                                f"not little-endian {dtype.name} {shape}")
    count = int(np.prod(shape))
    if len(blob) - stream.tell() != count * dtype.itemsize:
        raise _fail(path, name, "its data is not the size its header says")
    return np.frombuffer(blob, dtype=dtype, count=count, offset=stream.tell()).reshape(shape)


_MAX_NPY_HEADER = 4096
"""The most bytes an NPY header of a column takes (numpy writes 128 for these shapes)."""


_BREACH = {"minimum": (np.less, 0, "is less than"), "maximum": (np.greater, 1, "is more than"),
           "exclusiveMinimum": (np.less_equal, 0, "is not greater than"),
           "exclusiveMaximum": (np.greater_equal, 1, "is not less than")}
"""Per bound of the schema: the comparison a value breaks it by, which of a row's extremes (0: its
minimum, 1: its maximum) breaks it first, and the schema's words."""


def _check_column(path: Any, key: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    """(n_walks,) whether each walk has the member (a row not all NaN), its values checked as the
    schema checks them in JSON (counts, finite, bounds); raises at the first bad walk's JSON path.
    Whether a walk may lack it is :func:`_merge`'s to say.

    Each row's minimum and maximum say both whether its values are all finite and whether they
    break a bound (two reductions over the column, no array of comparisons); only a broken row is
    compared value by value."""
    node, _ = _leaf(key)
    levels = None if node is None else _levels(node, values.ndim - 1)
    if levels is None or not _checkable(node, values.shape[1:]):
        raise _fail(path, "/".join(key), "not a numeric member of a walk")
    for level, size in zip(levels, values.shape[1:]):
        if not level.get("minItems", 0) <= size <= level.get("maxItems", size):
            raise _fail(path, "/".join(key), f"{size} values where the schema allows "
                                             f"{level.get('minItems', 0)} to {level.get('maxItems', 'any')}")
    flat = values.reshape(len(values), -1)
    extremes = flat.min(axis=1), flat.max(axis=1)  # NaN in a row with one, infinite with one
    finite = np.isfinite(extremes[0]) & np.isfinite(extremes[1])  # a row not finite is that, whatever its bounds
    doubtful = np.flatnonzero(~finite)  # absent (all NaN) or with a value not finite
    present = finite.copy()
    present[doubtful] = ~np.isnan(flat[doubtful]).all(axis=1)
    problems = [(doubtful[present[doubtful]], "not a finite number")]
    for bound, (breaks, extreme, words) in _BREACH.items():
        if bound in levels[-1]:
            limit = levels[-1][bound]
            rows = np.flatnonzero(finite & breaks(extremes[extreme], limit))
            if len(rows):  # the first offending value, as the schema's message names it
                value = float(flat[rows[0]][breaks(flat[rows[0]], limit)][0])
                problems.append((rows, f"{value!r} {words} {limit!r}"))
    first = min(((rows[0], words) for rows, words in problems if len(rows)), default=None)
    if first is not None:
        raise _fail(path, f"/walks/{first[0]}/{'/'.join(key)}", first[1])
    return present


def _check_parents(path: Any, key: tuple[str, ...], present: np.ndarray, parents: np.ndarray) -> None:
    """A column's rows against which walks have its parent member (``parents``, (n_walks,) bool):
    a row without its parent member is refused, a parent without its required row is a missing member."""
    stray = np.flatnonzero(present & ~parents)
    if len(stray):
        raise _fail(path, f"/walks/{stray[0]}/{'/'.join(key[:-1])}", "missing, yet its column has a value")
    missing = np.flatnonzero(parents & ~present) if key[-1] in _parent_required(key) else []
    if len(missing):
        raise _fail(path, f"/walks/{missing[0]}/{'/'.join(key)}", "missing")


def _parent(walk: dict[str, Any], key: tuple[str, ...]) -> Any:
    node: Any = walk
    for part in key[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
    return node


def _parent_required(key: tuple[str, ...]) -> list[str]:
    node, definitions = _walk_schema()
    for part in key[:-1]:
        node = _resolved(_resolved(node, definitions)["properties"][part], definitions)
    return node.get("required", [])


def _tables(path: Any, header: dict[str, Any]) -> tuple[list[str], list[list[Any]], int]:
    """The header's ``shared`` tables: member names (sorted), their tables of values, the number of walks."""
    if "walks" in header:
        raise _fail(path, "/walks", "in the header, where this layout keeps the walks' records in /shared")
    shared = header.get("shared")
    tables = shared.get("members") if isinstance(shared, dict) else None
    count = shared.get("walks") if isinstance(shared, dict) else None
    if (not isinstance(tables, dict) or not tables or not all(isinstance(table, list) for table in tables.values())
            or type(count) is not int or not 1 <= count <= _MAX_WALKS or not isinstance(shared.get("sha256"), str)):
        raise _fail(path, "/shared", "missing or not the walks' tables (walks, members, sha256)")
    names = sorted(tables)
    return names, [tables[name] for name in names], count


class SharedRecords(Sequence):
    """The walks' records of a header's tables (their column members apart), each made on use; a
    member of every walk read from its table's distinct values (each once).

    Parameters
    ----------
    names : list of str
        The walks' top-level members, sorted.
    tables : list of list
        Per member its distinct values.
    rows : (n_walks, n_members) int array
        ``rows[i, j]``: where walk ``i``'s value of ``names[j]`` is in its table, -1 none.
    """

    def __init__(self, names: list[str], tables: list[list[Any]], rows: np.ndarray) -> None:
        self._names, self._tables, self._rows = names, tables, rows

    def __len__(self) -> int:
        return len(self._rows)

    def __getitem__(self, k: int) -> dict[str, Any]:
        """Walk ``k``'s record: a new dict of its values (shared with the walks of the same value)."""
        return {name: table[position] for name, table, position in zip(self._names, self._tables, self._rows[k].tolist())
                if position >= 0}

    def member(self, key: tuple[str, ...]) -> list[Any]:
        """A member of every walk (``("timing", "how")``); KeyError when a walk lacks it."""
        j = self._names.index(key[0]) if key[0] in self._names else None
        if j is None or (self._rows[:, j] < 0).any():
            raise KeyError(key[0])
        values = [_member(value, key[1:]) for value in self._tables[j]]
        return [values[position] for position in self._rows[:, j].tolist()]

    def having(self, name: str, test: Callable[[Any], bool] = lambda value: True) -> np.ndarray:
        """(n_walks,) bool: whether each walk has member ``name`` (with a value passing ``test``),
        ``test`` asked once per distinct value."""
        if name not in self._names:
            return np.zeros(len(self), dtype=bool)
        j = self._names.index(name)
        passing = np.array([test(value) for value in self._tables[j]] + [False], dtype=bool)
        return passing[self._rows[:, j]]  # -1, no value: the last, False

    def first_walk(self, name: str, position: int) -> int | None:
        """The first walk whose value of ``name`` is its table's ``position`` (None: no walk's)."""
        walks = np.flatnonzero(self._rows[:, self._names.index(name)] == position)
        return int(walks[0]) if len(walks) else None


def _member(value: Any, key: tuple[str, ...]) -> Any:
    for part in key:
        value = value[part]
    return value


def _shared_records(path: Any, names: list[str], tables: list[list[Any]], rows: np.ndarray) -> SharedRecords:
    """The walks' records of the tables and their rows, the rows checked to be within their tables."""
    sizes = np.array([len(table) for table in tables])
    bad = np.argwhere((rows < -1) | (rows >= sizes))
    if len(bad):
        walk, member = bad[0]
        raise _fail(path, f"/walks/{walk}/{names[member]}", f"its row in {ROWS} is beyond its table")
    return SharedRecords(names, tables, rows)


_TABLE_POINTER = re.compile(r"/shared/members/([^/]+)/(\d+)(.*)")


def _check_tables(path: Any, header: dict[str, Any], records: SharedRecords, schema: _WithoutColumns) -> None:
    """The header against the schema, each table's value at the first walk that has it, and every
    walk's required members."""
    try:
        check_document(header, "database", str(path), DatabaseError, _REMEDY, derive=schema)
    except DatabaseError as exc:
        where = _TABLE_POINTER.fullmatch(exc.field)
        walk = records.first_walk(where.group(1), int(where.group(2))) if where else None
        if walk is None:
            raise
        raise _fail(path, f"/walks/{walk}/{where.group(1)}{where.group(3)}", exc.problem) from None
    for name in schema.required():
        lacking = np.flatnonzero(~records.having(name))
        if len(lacking):
            raise _fail(path, f"/walks/{lacking[0]}", f'"{name}" is a required property')


def _parents(records: SharedRecords) -> Callable[[tuple[str, ...]], np.ndarray]:
    """Which walks have a column's parent member (n_walks,) bool, found once per parent from the
    tables' distinct values: every walk for a top-level column (its parent is the record)."""
    found: dict[tuple[str, ...], np.ndarray] = {}

    def of(key: tuple[str, ...]) -> np.ndarray:
        parent = key[:-1]
        if parent not in found:
            if not parent:
                found[parent] = np.ones(len(records), dtype=bool)
            else:
                found[parent] = records.having(parent[0], lambda value: isinstance(_parent({parent[0]: value}, key), dict))
        return found[parent]

    return of


class _Hashes:
    """The SHA-256 of members (views of the file's bytes, no copy), hashed on two threads in the order
    given while this one reads the header and checks the members already hashed (hashlib lets go of the
    interpreter's lock); :meth:`close` drops those not begun (a member refused: the rest are not read) and
    waits for the threads to end, so that no thread outlives the load (a sweep's workers fork after it)."""

    def __init__(self, members: dict[str, memoryview], names: Sequence[str]) -> None:
        self._executor = ThreadPoolExecutor(max_workers=2, thread_name_prefix="gaitexport-sha256")
        self._hashes = {name: self._executor.submit(_sha256, members[name]) for name in names}

    def of(self, name: str) -> str:
        """A member's SHA-256, hexadecimal, once hashed."""
        return self._hashes[name].result()

    def close(self) -> None:
        """End the threads once the hashes begun are done (all of them, when every member was checked),
        the others not begun."""
        self._executor.shutdown(wait=True, cancel_futures=True)


def _sha256(member: memoryview) -> str:
    return hashlib.sha256(member).hexdigest()


def _checked_member(path: Any, members: dict[str, memoryview], name: str, sha256: Any,
                    hashes: _Hashes | None = None) -> memoryview:
    """A member, its hash (from ``hashes``, or found now) that the header names."""
    found = hashes.of(name) if hashes is not None else _sha256(members[name])
    if found != sha256:
        raise _fail(path, name, "does not match its hash in the header (corrupt or edited)")
    return members[name]


def parse_columns(path: Any, data: bytes) -> tuple[dict[str, Any], dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]]]:
    """The document of a ``.npz`` database's bytes, every member checked against the header's hash
    and the schema, its walks' records without their column members; and the columns: walk member
    path -> (values (n_walks, ...) read-only float array, (n_walks,) bool: which walks have it).
    :meth:`gaitexport.database.walks.WalkList.record` makes a walk's whole record.

    Raises
    ------
    DatabaseError
        Not such a ZIP, of another layout, a member missing, extra or not matching its hash, the
        header failing the schema, a column of another type or shape or with a value its schema refuses.
    """
    members = _members(path, data)
    if HEADER not in members:
        raise _fail(path, HEADER, "missing: not a gaitexport database")
    header = parse_json(bytes(members[HEADER]), path, _WHAT, DatabaseError, check_floats=False)
    if not isinstance(header, dict) or header.get("layout") != LAYOUT:
        layout = header.get("layout", 1) if isinstance(header, dict) else None
        raise _fail(path, "/layout", f"layout {layout!r} of the columns form, this gaitexport reads {LAYOUT}")
    columns = header.get("columns")
    if not isinstance(columns, dict) or not all(isinstance(key, str) and key for key in columns):
        raise _fail(path, "/columns", "missing or not an object of column names")
    keys = {name: tuple(name.split("/")) for name in columns}
    if any(_leaf(key)[0] is None for key in keys.values()):
        raise _fail(path, "/columns", f"{sorted(n for n, k in keys.items() if _leaf(k)[0] is None)[0]!r} "
                                      "is not a member of a walk")
    expected = {HEADER, ROWS, GENERATOR} | {_member_name(key) for key in keys.values()}
    if set(members) != expected:
        raise _fail(path, "-", f"members {sorted(set(members) ^ expected)[:3]} missing or unexpected")
    order = sorted(columns)  # the order in which they are hashed and checked
    hashes = _Hashes(members, [_member_name(keys[name]) for name in order])
    try:
        header["walks"], checked = _checked_columns(path, header, members, hashes, keys, order)
    finally:
        hashes.close()
    header["id"] = hashlib.sha256(members[HEADER]).hexdigest()
    header["generator"] = bytes(members[GENERATOR][:200]).decode("utf-8", "replace")
    return header, checked


def _checked_columns(path: Any, header: dict[str, Any], members: dict[str, memoryview], hashes: _Hashes,
                     keys: dict[str, tuple[str, ...]], order: list[str]
                     ) -> tuple[SharedRecords, dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]]]:
    """The walks' records (from the header's tables and rows) and their columns, each checked against its
    hash and its schema in ``order`` (:func:`parse_columns`); the header keeps only what is not the walks'."""
    columns = header["columns"]
    names, tables, count = _tables(path, header)
    rows = _array(path, ROWS, _checked_member(path, members, ROWS, header["shared"]["sha256"]),
                  (count, len(names)), _INDEX)
    records = _shared_records(path, names, tables, rows)
    _check_tables(path, header, records, _WithoutColumns(frozenset(keys.values())))
    for name in ("columns", "shared", "layout"):
        del header[name]
    checked, parents = {}, _parents(records)
    for name in order:
        key = keys[name]
        member = _member_name(key)
        values = _array(path, member, _checked_member(path, members, member, columns[name]["sha256"], hashes),
                        (len(records), *columns[name]["shape"]))
        present = _check_column(path, key, values)
        _check_parents(path, key, present, parents(key))
        checked[key] = (values, present)
    return records, checked


def file_bytes(document: dict[str, Any]) -> tuple[bytes, str]:
    """The ``.npz`` file of a validated database document (:func:`columns_bytes`), and its id."""
    content = rounded({key: value for key, value in document.items() if key not in ("id", "generator")})
    return columns_bytes(content, document.get("generator", ""))


def read_file(path: Any, data: bytes) -> tuple[dict[str, Any], dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]]]:
    """The document of a ``.npz`` database file's bytes and its columns (:func:`parse_columns`)."""
    return parse_columns(path, data)
