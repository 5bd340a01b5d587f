"""The walk database (the paper's D): build from captures, save, load, check.

A database is one file, validated against ``schemas/database.schema.json``: JSON (the default's
form, below), or for thousands of walks the columns form (``.npz``, :mod:`gaitexport.database.columns`:
the walks' numbers as arrays, loaded ten times faster), by its suffix (:data:`CONTAINERS`). Per walk (one
gait cycle of one side) it holds the Hermite model normalised by the leg length (as the paper
does), the measured poulaine resampled on 101 phases with its times, the walk's parameters, its
speed profile, how its timing is known (``measured`` or ``nominal``: time-normalised), its
left-right asymmetry and warnings, the fit RMS and its provenance (source file and SHA-256,
subject, side, frames, licence). Per rejected cycle or file it holds the reason. The average speed
profile of the walks with measured timing closes the file.

The database's ``id`` is the SHA-256 of its canonical content: every field but ``id`` and
``generator``, as JSON with sorted keys, no blanks, ASCII escapes and Python's shortest
round-trip numbers, after every float is rounded to a stated resolution of its unit (see
:data:`RESOLUTION_DIGITS`: 1e-7 m, 1e-8 s and rad, ...). The resolution is far coarser than the
differences between processors' floating-point kernels (at most about 1e-14 m on these
computations) and far finer than anything a capture measures, so the same captures give the same
id on any machine, and assets cite it.

The file is that canonical content with ``id`` and ``generator`` put first::

    {"id":"<64 hex digits>","generator":"gaitexport 0.1.0",<the canonical content without its brace>

so that loading hashes the file's bytes once, without serialising anything again.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..capture import ReadOptions, capture_suffixes, read_trial
from ..capture.foot_pitch import foot_member
from ..capture.trial import MAX_TEXT_BYTES
from ..errors import DatabaseError, GaitExportError, InputError
from ..io.files import file_sha256, parse_json, read_regular_bytes, read_regular_text
from ..io.schema import check_document
from ..io.writing import atomic_write_bytes
from ..model.poulaine import PHASE_SAMPLES, fit_loop, fit_rms, speed_profile
from ..model.speed import AverageSpeedProfile, average_speed_profile
from ..resources import DEFAULT_DATABASE
from ..units import ANGLE_DECIMALS, LENGTH_DECIMALS
from .walks import Columns, Database, WalkList

if TYPE_CHECKING:  # the capture readers (scipy.signal, c3d...) load only when a database is built
    from ..capture.cycles import Cycle, Rejection
    from ..capture.labels import LabelMap

__all__ = [
    "FORMAT",
    "VERSION",
    "STANCE_CLASSES",
    "SourceReport",
    "stance_class",
    "build_database",
    "timed_profiles",
    "database_id",
    "write_database",
    "load_database",
    "whole_document",
    "CONTAINERS",
    "check_output_form",
]

FORMAT = "gaitexport-walk-database"
VERSION = 3
"""Version 3: each walk states its timing (measured or nominal), its left-right asymmetry and its
warnings. Version 2: canonical content at stated resolutions, hashed as written (version 1 hashed
floats rounded to 10 significant digits, which the last bits of a kernel could change)."""
STANCE_CLASSES: dict[str, tuple[float, float]] = {
    # Typical reference-stance angles, degrees (hip, knee): Pronost et al. 2005 §3.1.
    "normal": (10.0, -22.0),
    "intermediate": (28.0, -50.0),
    "bent": (37.0, -80.0),
}
RESOLUTION_DIGITS: tuple[tuple[str, int], ...] = (
    ("_m_s", 7),    # speeds: 1e-7 m/s
    ("_m", LENGTH_DECIMALS),  # lengths: 1e-7 m (0.1 micrometre)
    ("_s", 8),      # times: 1e-8 s
    ("_rad", ANGLE_DECIMALS),  # angles: 1e-8 rad
    ("_phase", 8),  # phases of the cycle: 1e-8
    ("_pct", 6),    # percentages: 1e-6 %
    ("_min", 5),    # cadences: 1e-5 steps/min
)
"""Decimal digits kept per unit, by the suffix of the nearest key that names a unit (``step_m``,
``fit_rms_m`` -> ``x``, ``measured`` -> ``time_s``). Floats under no such key are normalised
values (model points and tangents over the leg length, speed profiles, phases): 1e-7."""
NORMALISED_DIGITS = 7
_MAX_DATABASE_BYTES = 4 << 30
"""The largest database file read (4 GiB: 100 times the default database is 86 MB)."""
_HEAD = re.compile(rb'\A\{"id":"([0-9a-f]{64})","generator":"([^"\\]{0,200})",')


def stance_class(hip: float, knee: float) -> str:
    """The paper's stance class nearest to reference-stance angles (radians).

    The distance is Euclidean in (hip, knee) degrees to the typical values of §3.1.
    """
    point = np.degrees([hip, knee])
    return min(STANCE_CLASSES, key=lambda name: float(np.linalg.norm(point - STANCE_CLASSES[name])))


@dataclass
class SourceReport:
    """What became of one input file in a build."""

    source: str
    sha256: str
    licence: str
    walks: int
    rejected: int
    error: str | None = None


def _digits(key: str, inherited: int) -> int:
    """Decimal digits for the floats under ``key`` (see :data:`RESOLUTION_DIGITS`)."""
    return next((digits for suffix, digits in RESOLUTION_DIGITS if key.endswith(suffix)), inherited)


def _rounded(value: Any, digits: int = NORMALISED_DIGITS) -> Any:
    """``value`` with every float rounded to ``digits`` decimals (by its unit's key), JSON types only."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return round(float(value), digits) + 0.0  # + 0.0: -0.0 becomes 0.0
    if isinstance(value, np.ndarray):
        return _rounded(value.tolist(), digits)
    if isinstance(value, dict):
        return {key: _rounded(item, _digits(key, digits)) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(item, digits) for item in value]
    return value


def _canonical(document: dict[str, Any]) -> bytes:
    """The canonical content of a document: rounded, without ``id`` and ``generator``."""
    content = {key: value for key, value in document.items() if key not in ("id", "generator")}
    return json.dumps(_rounded(content), sort_keys=True, separators=(",", ":"), allow_nan=False).encode("ascii")


def database_id(document: dict[str, Any]) -> str:
    """The content hash of a database document (see the module docstring)."""
    return hashlib.sha256(_canonical(document)).hexdigest()


def database_bytes(document: dict[str, Any]) -> bytes:
    """The file of a database document: its id and generator, then its canonical content."""
    content = _canonical(document)
    head = json.dumps({"id": hashlib.sha256(content).hexdigest(), "generator": document.get("generator", "")},
                      separators=(",", ":")).encode("ascii")
    return head[:-1] + b"," + content[1:] + b"\n"


_LICENCES = (
    ("Apache-2.0", ("apache license", "version 2.0")),
    ("MIT", ("permission is hereby granted, free of charge",)),
    ("BSD-3-Clause", ("redistribution and use in source and binary forms", "neither the name")),
    ("CC-BY-4.0", ("creative commons", "attribution 4.0")),
    ("CC-BY-3.0", ("creative commons", "ccby 3.0")),
)


def _identify_licence(text: str) -> str | None:
    lowered = " ".join(text.lower().split())
    for spdx, needles in _LICENCES:
        if all(needle in lowered for needle in needles):
            return spdx
    return None


_LICENCE_FILES = ("LICENSE", "LICENSE.txt", "LICENSE.md", "LICENCE", "LICENCE.txt", "COPYING")


@lru_cache(maxsize=None)
def _folder_licence(folder: Path, root: Path) -> str:
    """The licence that applies in a folder (resolved paths), looked up once per folder."""
    for name in _LICENCE_FILES:
        candidate = folder / name
        if candidate.is_file():
            text = candidate.read_text(encoding="utf-8", errors="replace")
            shown = candidate.relative_to(root) if candidate.is_relative_to(root) else candidate.name
            return _identify_licence(text) or f"see {shown}"
    if folder == root or folder.parent == folder or not folder.is_relative_to(root):
        return "unstated"
    return _folder_licence(folder.parent, root)


_PUBLISHED_LICENCES = (
    # HDM05 (Mueller et al. 2007) publishes its licence on its web page and in its documentation, not
    # in its files, which it names HDM_<actor>_<motion>...: Creative Commons BY-SA 3.0 Unported.
    (re.compile(r"HDM_[a-z]{2}(_[^/]*)?\.(amc|asf)", re.IGNORECASE), "CC-BY-SA-3.0"),
)
"""Collections whose licence is published outside their files, by their files' names."""


def find_licence(path: Path, root: Path) -> str:
    """The licence of a capture: the nearest LICENSE file between its folder and the build root, else
    the published licence of a collection named in :data:`_PUBLISHED_LICENCES`.

    Returns an SPDX identifier, ``"see <file>"`` for a licence file that is not recognised, or
    ``"unstated"``.
    """
    found = _folder_licence(path.parent.resolve(), root.resolve())
    if found != "unstated":
        return found
    return next((spdx for pattern, spdx in _PUBLISHED_LICENCES if pattern.fullmatch(path.name)), found)


def capture_files(paths: Iterable[str | Path]) -> list[Path]:
    """The capture files named by ``paths`` (files, or folders searched recursively), sorted.

    Raises
    ------
    InputError
        A path that does not exist.
    """
    found: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found.extend(p for p in sorted(path.rglob("*")) if p.suffix.lower() in capture_suffixes() and p.is_file())
        elif path.is_file():
            found.append(path)
        else:
            raise InputError(path, "-", "no such file or folder", "give capture files or folders that exist")
    return sorted(dict.fromkeys(found), key=lambda p: str(p))


def _build_root(paths: list[str | Path]) -> Path:
    """The folder that source names are relative to: the common folder of the inputs."""
    bases = [Path(p).resolve() if Path(p).is_dir() else Path(p).resolve().parent for p in paths]
    return Path(os.path.commonpath([str(b) for b in bases]))


def _describer(root: Path) -> Callable[[Path], dict[str, Any]]:
    """``describe(path)`` of a companion file (an OpenSim model, an Acclaim skeleton) for the record:
    its name under the build root, SHA-256 and licence (its own text's, else its folder's)."""

    def describe(path: Path) -> dict[str, Any]:
        text = read_regular_text(path, "a companion file of a capture", InputError, MAX_TEXT_BYTES)
        return {"source": _source_name(path, root), "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
                "licence": _identify_licence(text) or find_licence(path, root)}

    return describe


def _source_name(path: Path, root: Path) -> str:
    """A file's name as the database records it: relative to the build root, else its bare name."""
    resolved = path.resolve()
    return resolved.relative_to(root).as_posix() if resolved.is_relative_to(root) else path.name


def _walk_record(cycle: Cycle, walk_id: str, provenance: dict[str, Any], foot: dict[str, Any]) -> dict[str, Any]:
    """A walk as stored; ``foot`` is the cycle's :func:`foot_member` (read where its file was)."""
    loop = fit_loop(cycle.poulaine, cycle.time, cycle.points)
    rms = fit_rms(loop, cycle.poulaine, cycle.time)
    leg = cycle.femur + cycle.tibia
    hip, knee = cycle.stance_angles
    phases = np.linspace(0.0, 1.0, PHASE_SAMPLES)
    measured = np.stack([np.interp(phases, cycle.time / cycle.duration, axis) for axis in cycle.poulaine.T], axis=1)
    p2, p3, p4 = loop.points[1:]
    stated = cycle.anthropometrics.get(f"leg_length_{cycle.side}")
    return {
        "id": walk_id,
        "subject": cycle.subject,
        "side": cycle.side,
        "stance_class": stance_class(hip, knee),
        "timing": dict(cycle.timing),
        "asymmetry": {segment: cycle.asymmetry.get(segment, 0.0) for segment in ("femur", "tibia")},
        "warnings": list(cycle.warnings),
        "parameters": {
            "leg_length_m": leg,
            "femur_m": cycle.femur,
            "tibia_m": cycle.tibia,
            "leg_length_stated_m": stated,
            "step_m": p2[0] - p4[0],
            "spacing_m": 2.0 * abs(p3[1]),
            "stance_height_m": -p3[2],
            "hip_rad": hip,
            "knee_rad": knee,
            "duration_s": cycle.duration,
            "speed_m_s": cycle.speed,
            "cadence_steps_min": 120.0 / cycle.duration,
            "foot_strike_phase": cycle.foot_strike,
            "foot_off_phase": cycle.foot_off,
            "events_from_file": cycle.events_from_file,
            "treadmill": cycle.treadmill,
            "heading_change_rad": cycle.heading_change,
        },
        "model": {
            "points": loop.points / leg,
            "tangents": loop.tangents / leg,
            "phases": loop.phases,
        },
        "fit_rms_m": {"x": rms[0], "y": rms[1], "z": rms[2], "mean": float(rms.mean())},
        "measured": {"time_s": phases * cycle.duration, "poulaine_m": measured},
        "speed_profile": speed_profile(cycle.poulaine, cycle.time),
        "provenance": {**provenance, "frames": list(cycle.frames), "filled_gaps": cycle.filled_gaps,
                       "joint_centres": cycle.methods},
        **foot,
    }


def _rejection_record(source: str, reason: str, side: str | None = None,
                      frames: tuple[int, int] | None = None) -> dict[str, Any]:
    """A rejected cycle (side and frames given) or file, as stored."""
    return {"source": source, "side": side, "frames": list(frames) if frames else None, "reason": reason}


IN_PROCESS_BELOW = 3
"""Builds of fewer capture files are read in this process whatever the executor: a pool's start-up
would cost more than the one or two files it could read at once."""


@dataclass(frozen=True)
class _BuildContext:
    """What every worker reading a build's files receives once; ``token`` tells one build from another."""

    labels: LabelMap
    osim: Path | None
    bvh_unit: float | None
    root: Path
    token: str = field(default_factory=lambda: uuid.uuid4().hex)


@dataclass(frozen=True)
class _FileRead:
    """What one capture file gave: its cycles, their feet (:func:`foot_member`) and its rejected
    cycles, or the one-line error that stopped it (``error``, and ``reason`` as a rejection records
    it); the Python warnings raised meanwhile."""

    source: str
    sha256: str
    licence: str
    cycles: list[Cycle]
    feet: list[dict[str, Any]]
    rejections: list[Rejection]
    extra: dict[str, Any]
    error: str | None
    reason: str | None
    caught: list[tuple[str, type[Warning], str, int]]


def _prepare_build(context: _BuildContext) -> tuple[ReadOptions, Path]:
    """A worker's read options and build root (the licence lookups forgotten: a LICENSE may change between builds)."""
    _folder_licence.cache_clear()
    options = ReadOptions(context.labels, context.osim, context.bvh_unit, _describer(context.root))
    return options, context.root


def _initialize_build(context: _BuildContext) -> None:
    from ..executors import worker_state  # deferred, as below: loading a database needs no worker machinery

    worker_state(context, _prepare_build)


def _read_in_worker(path: Path) -> _FileRead:
    """One capture file read on an executor's worker (after :func:`_initialize_build`)."""
    from ..executors import current_state

    return _read_file(path, *current_state())


def _read_file(path: Path, options: ReadOptions, root: Path) -> _FileRead:
    """One capture file read and cut into cycles; a user's error kept as its one line, anything else
    raised. The warnings are caught, for the main process to show once (:func:`_reissue`)."""
    from ..capture.cycles import extract_cycles

    source, licence, sha = _source_name(path, root), find_licence(path, root), ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sha = file_sha256(path)
            trial, extra = read_trial(path, options)
            cycles, rejections = extract_cycles(trial)
            if not cycles and not rejections:
                raise InputError(path, "cycles", "no complete gait cycle (point 1 to point 1) in the trial",
                                 "give walking trials of at least one full stride per side")
        except GaitExportError as error:
            cycles, rejections, extra = [], [], {}
            failure: tuple[str | None, str | None] = (error.one_line(), f"{error.field}: {error.problem}")
        else:
            failure = (None, None)
        feet = [foot_member(cycle, PHASE_SAMPLES) for cycle in cycles]
    shown = [(str(w.message), w.category, w.filename, w.lineno) for w in caught]
    return _FileRead(source, sha, licence, cycles, feet, rejections, extra, *failure, shown)


def _reissue(caught: list[tuple[str, type[Warning], str, int]], shown: set) -> None:
    """Show a file's warnings in this process, under its filters: each once per build (``shown``), whichever
    worker raised it and however often."""
    for warning in caught:
        if warning not in shown:
            shown.add(warning)
            warnings.warn_explicit(*warning)


def _in_process(files: int, executor) -> bool:
    from ..executors import ProcessExecutor

    return executor is None or files < IN_PROCESS_BELOW or isinstance(executor, ProcessExecutor) and executor.workers == 1


def _file_reads(files: list[Path], context: _BuildContext, executor) -> Iterator[_FileRead]:
    """The files read in order: in this process without an executor, for fewer than
    :data:`IN_PROCESS_BELOW` files or for a single local worker; else on the executor."""
    if _in_process(len(files), executor):
        state = _prepare_build(context)
        return (_read_file(path, *state) for path in files)
    _import_readers(files)
    return executor.map(_read_in_worker, _initialize_build, context, [(path,) for path in files])


def _import_readers(files: list[Path]) -> None:
    """The readers of these files and the cycle cutter imported here, before the workers start: forked
    local workers inherit them instead of each importing them again (seconds: scipy, c3d...)."""
    import importlib

    from ..capture import READERS

    for suffix in sorted({path.suffix.lower() for path in files} & set(READERS)):
        importlib.import_module(f"..capture.{READERS[suffix][0]}", __package__)
    importlib.import_module("..capture.cycles", __package__)


def _gathered(reads: Iterator[_FileRead], files: list[Path], progress: Callable[[int, int, Path], None] | None
              ) -> Iterator[_FileRead]:
    """The reads as they arrive (in file order), their warnings shown and ``progress`` told of each."""
    shown: set = set()
    for done, read in enumerate(reads, start=1):
        _reissue(read.caught, shown)
        if progress:
            progress(done, len(files), files[done - 1])
        yield read


def build_database(
    paths: Iterable[str | Path],
    name: str = "walks",
    label_map: LabelMap | None = None,
    osim: str | Path | None = None,
    bvh_unit: float | None = None,
    progress: Callable[[int, int, Path], None] | None = None,
    executor=None,
) -> tuple[dict[str, Any], list[SourceReport]]:
    """Build a database document from capture files and folders.

    The files are read on ``executor``, their results gathered in file order: the document is the
    same, byte for byte, whatever the executor and its number of workers.

    Parameters
    ----------
    paths : iterable of str or Path
        Files (.c3d, .bvh, .mot) or folders searched recursively. On a Dask cluster they must name
        the same files on every worker (a shared file system, absolute paths).
    name : str
    label_map : LabelMap, optional
        User labels; merged before the built-in maps.
    osim : str or Path, optional
        OpenSim model for .mot files (default: the .osim beside each .mot).
    bvh_unit : float, optional
        Metres per BVH unit (default: inferred).
    progress : callable, optional
        Called as ``progress(done, total, path)`` after each file, in file order.
    executor : ProcessExecutor or DaskExecutor, optional
        Where the files are read (default: in this process; fewer than :data:`IN_PROCESS_BELOW`
        files, or one local worker, are read in this process anyway); closed at the end.

    Returns
    -------
    document : dict
        The database (not yet written); ``document["walks"]`` may be empty.
    reports : list of SourceReport
        One per file: its walks and rejections, or the error that stopped it.
    """
    from ..capture.labels import builtin_maps

    paths = list(paths)
    labels = label_map.merged(builtin_maps()) if label_map else builtin_maps()
    kept: list[tuple[Cycle, str, dict[str, Any], dict[str, Any]]] = []
    rejected, reports = [], []
    try:
        files = capture_files(paths)
        context = _BuildContext(labels, Path(osim) if osim else None, bvh_unit, _build_root(paths))
        reads = list(_gathered(_file_reads(files, context, executor), files, progress))
    finally:
        if executor is not None:
            executor.close()
    for read in reads:
        if read.error is not None:
            reports.append(SourceReport(read.source, read.sha256, read.licence, 0, 0, read.error))
            rejected.append(_rejection_record(read.source, read.reason))
        else:
            provenance = {"source": read.source, "sha256": read.sha256, "licence": read.licence, **read.extra}
            kept.extend((cycle, f"{Path(read.source).stem}-{cycle.side[0].upper()}{cycle.frames[0]}", provenance, foot)
                        for cycle, foot in zip(read.cycles, read.feet))
            rejected.extend(_rejection_record(read.source, r.reason, r.side, r.frames) for r in read.rejections)
            reports.append(SourceReport(read.source, read.sha256, read.licence, len(read.cycles), len(read.rejections)))
    _subject_lengths([cycle for cycle, *_ in kept])
    walks = [_walk_record(*walk) for walk in kept]
    document = _assemble(name, walks, rejected, reports)
    return document, reports


def _subject_lengths(cycles: list[Cycle]) -> None:
    """Give every cycle its subject's femur and tibia (per side): the median over the subject's trials."""
    groups: dict[tuple[str, str], list[Cycle]] = {}
    for cycle in cycles:
        groups.setdefault((cycle.subject, cycle.side), []).append(cycle)
    for group in groups.values():
        by_trial = {cycle.source: (cycle.femur, cycle.tibia) for cycle in group}
        femur, tibia = np.median(np.array(list(by_trial.values())), axis=0)
        for cycle in group:
            cycle.femur, cycle.tibia = float(femur), float(tibia)


def timed_profiles(records: list[dict[str, Any]]) -> np.ndarray:
    """The speed profiles of the walks with measured timing, (n, PHASE_SAMPLES): what the average speed
    profile is made of (nominal walks give shape, never timing); every walk's when none is measured."""
    timed = [r["speed_profile"] for r in records if r["timing"]["how"] == "measured"]
    return np.array(timed or [r["speed_profile"] for r in records])


def _assemble(name: str, walks: list, rejected: list, reports: list[SourceReport]) -> dict[str, Any]:
    document: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "generator": f"gaitexport {__version__}",
        "name": name,
        "units": "SI: metres, seconds, radians; model points and tangents divided by the walk's leg length",
        "walks": walks,
        "rejected": rejected,
        "sources": [
            {"source": r.source, "sha256": r.sha256, "licence": r.licence, "walks": r.walks,
             "rejected_cycles": r.rejected, "error": r.error}
            for r in reports
        ],
    }
    if walks:
        fits = average_speed_profile(timed_profiles(walks))
        best = min(fits.values(), key=lambda fit: fit.error_pct)
        document["average_speed_profile"] = {
            "samples": best.samples,
            "basis": best.basis,
            "fits": {
                basis: {"coefficients": fit.coefficients, "error_pct": fit.error_pct, "domain": [0.0, 1.0]}
                for basis, fit in fits.items()
            },
        }
    document = _rounded(document)
    document["id"] = database_id(document)
    return document


def _validate(document: Any, source: str) -> None:
    check_document(document, "database", source, DatabaseError, "rebuild it with 'gaitexport db build'")


def _columns_file(document: dict[str, Any]) -> tuple[bytes, str]:
    from .columns import columns_bytes

    content = _rounded({key: value for key, value in document.items() if key not in ("id", "generator")})
    return columns_bytes(content, document.get("generator", ""))


def _json_file(document: dict[str, Any]) -> tuple[bytes, str]:
    data = database_bytes(document)
    return data, _HEAD.match(data).group(1).decode("ascii")


def _parse_columns(path: Path, data: bytes) -> tuple[dict[str, Any], Columns]:
    from .columns import parse_columns

    return parse_columns(path, data)


def _parse_json_file(path: Path, data: bytes) -> tuple[dict[str, Any], None]:
    return _parse(path, data), None


def write_database(document: dict[str, Any], path: str | Path) -> Path:
    """Validate a database document against its schema and write it atomically, in the form its
    suffix names (:data:`CONTAINERS`; see the module docstring for the JSON layout). The document's
    ``id`` becomes the written file's (the ``.npz`` form has its own). Raises DatabaseError for
    another suffix (:func:`check_output_form`)."""
    check_output_form(path)
    _validate(document, str(path))
    data, document["id"] = _container(Path(path))[0](document)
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
    _validate(document, str(path))
    content = b"{" + data[head.end():].rstrip(b"\n") if head else b""
    if head is None or hashlib.sha256(content).hexdigest() != document["id"]:
        raise DatabaseError(path, "id", "the content does not match its hash (corrupt or edited)",
                            "rebuild it with 'gaitexport db build'")
    return document


CONTAINERS: dict[str, tuple[Callable[[dict[str, Any]], tuple[bytes, str]],
                             Callable[[Path, bytes], tuple[dict[str, Any], Columns | None]]]] = {
    ".json": (_json_file, _parse_json_file),
    ".npz": (_columns_file, _parse_columns),
}
"""Database file forms by suffix: (bytes and id of a document, the document of a file's bytes and
its columns: walk member path -> (values, which walks have it), None when the records are whole). JSON is
the default's (text, diffable); ``.npz`` holds the walks' numbers as arrays, for thousands of walks
(:mod:`gaitexport.database.columns`). A file of any other suffix is read as JSON; one is written only by these."""


def _container(path: Path) -> tuple[Callable, Callable]:
    return CONTAINERS.get(path.suffix.lower(), CONTAINERS[".json"])


def check_output_form(path: str | Path) -> None:
    """Raise DatabaseError (field ``output``) before any work for a database to be written whose
    suffix names none of the :data:`CONTAINERS` forms."""
    suffix = Path(path).suffix.lower()
    if suffix not in CONTAINERS:
        raise DatabaseError("-", "output", f"{Path(path).name} names no database form by its suffix ({suffix or 'none'})",
                            f"name it {' or '.join(CONTAINERS)} (.npz: the columns form, for thousands of walks)")


def load_database(path: str | Path | None = None) -> Database:
    """Load and check a database (the embedded default when ``path`` is None).

    The file is checked against its schema on every load, and its bytes against its id.

    Raises
    ------
    DatabaseError
        Missing, not JSON, another format or version, failing its schema, or whose content does
        not match its id (corrupt or edited).
    """
    path = Path(path) if path is not None else DEFAULT_DATABASE
    data = read_regular_bytes(path, "a database built by 'gaitexport db build'", DatabaseError, _MAX_DATABASE_BYTES)
    document, columns = _container(path)[1](path, data)
    asp = document["average_speed_profile"]
    walks = WalkList(document["walks"], columns)
    if columns:  # the columns form's records are made whole on first use
        document["walks"] = walks.records
    return Database(
        path=path,
        document=document,
        walks=walks,
        speed_profile=AverageSpeedProfile(
            asp["basis"], np.asarray(asp["fits"][asp["basis"]]["coefficients"]), np.asarray(asp["samples"])
        ),
    )
