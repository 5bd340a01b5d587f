"""Building a walk database from captures (``gaitexport db build``): the files read on an executor,
their gait cycles and poulaines made walks, each with its provenance and licence, the rejected
cycles and files with their reasons, and the average speed profile; the document written by
:mod:`gaitexport.database.document`.
"""

from __future__ import annotations

import hashlib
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
from ..capture import ReadOptions, capture_suffixes, check_bvh_unit, read_trial
from ..capture.foot_pitch import foot_member
from ..capture.members import angles_members
from ..capture.trial import MAX_TEXT_BYTES
from ..errors import GaitExportError, InputError
from ..io.files import file_sha256, read_regular_text
from ..model.poulaine import PHASE_SAMPLES, fit_loop, fit_rms, speed_profile
from ..model.speed import average_speed_profile
from .canonical import database_id, rounded
from .document import FORMAT, VERSION

if TYPE_CHECKING:  # the capture readers (scipy.signal, c3d...) load only when a database is built
    from ..capture.cycles import Cycle, Rejection
    from ..capture.labels import LabelMap

__all__ = [
    "STANCE_CLASSES",
    "MID_STANCE",
    "SourceReport",
    "stance_class",
    "mid_stance_knee",
    "build_database",
    "timed_profiles",
]

STANCE_CLASSES: dict[str, tuple[float, float]] = {
    # The knee's least flexion through mid-stance (mid_stance_knee), degrees: [from, to).
    "normal": (-180.0, 20.0),
    "intermediate": (20.0, 45.0),
    "bent": (45.0, 180.0),
}
"""The stance classes as clinicians measure them: by the knee's least flexion over :data:`MID_STANCE` of
the cycle after the side's foot strike (:func:`mid_stance_knee`), degrees.

* ``normal`` below 20: crouch gait is defined by more than 20 degrees of knee flexion throughout
  mid-stance (docs/conventions.md). The default database's typically developing children walk at
  -5.3 to 13.4 degrees, its adults at 0.5 to 20.3 (the gaitalytics treadmill walker 16.2-20.3: 2 of
  its 19 walks are over);
* ``bent`` from 45: in the widest gap between the subjects' medians above 20 degrees (the
  predictcpgait child 42.7, the OpenSim tutorial's crouch 2 54.9), which keeps the deep crouches
  (HDM05 dg, crouch 1 and 2: 52.6-65.0 degrees) apart from the mild and moderate ones (the KU Leuven
  children, the sneaking adults: 16.2-50.2); the paper's bent stance is 30 degrees more flexed than
  its intermediate one;
* ``intermediate`` between.

The distribution, with the stance height at point 3 beside it, is in docs/database.md ("Stance class")."""
MID_STANCE = (0.15, 0.45)
"""The part of the cycle after the foot strike that is mid-stance (single support, from the end of the
loading response to heel rise), as fractions of the cycle."""


def mid_stance_knee(record: dict[str, Any], knee_at_point3: float) -> float:
    """The knee's least flexion over :data:`MID_STANCE` (radians, flexion positive): from the walk's
    ``angles`` (101 points from the foot strike), else the knee at point 3 (``-knee_at_point3``, the
    chain's sign) when the walk has no angles."""
    angles = record.get("angles")
    if angles is None:
        return -float(knee_at_point3)
    knee = np.asarray(angles["knee_rad"])
    phases = np.linspace(0.0, 1.0, len(knee))
    inside = (phases >= MID_STANCE[0] - 1e-12) & (phases <= MID_STANCE[1] + 1e-12)
    return float(knee[inside].min())


def stance_class(knee: float) -> str:
    """The stance class of a walk's knee at mid-stance (:func:`mid_stance_knee`, radians): the entry of
    :data:`STANCE_CLASSES` whose range holds it."""
    degrees = float(np.degrees(knee))
    return next(name for name, (low, high) in STANCE_CLASSES.items() if low <= degrees < high)


@dataclass
class SourceReport:
    """What became of one input file in a build."""

    source: str
    sha256: str
    licence: str
    walks: int
    rejected: int
    error: str | None = None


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


def _walk_record(cycle: Cycle, walk_id: str, provenance: dict[str, Any], members: dict[str, Any]) -> dict[str, Any]:
    """A walk as stored; ``members`` are the cycle's ``foot``, ``angles`` and ``arms`` (:func:`foot_member`,
    :func:`angles_members`: read where its file was)."""
    loop = fit_loop(cycle.poulaine, cycle.time, cycle.points)
    rms = fit_rms(loop, cycle.poulaine, cycle.time)
    leg = cycle.femur + cycle.tibia
    hip, knee = cycle.stance_angles
    phases = np.linspace(0.0, 1.0, PHASE_SAMPLES)
    measured = np.stack([np.interp(phases, cycle.time / cycle.duration, axis) for axis in cycle.poulaine.T], axis=1)
    p2, p3, p4 = loop.points[1:]
    stated = cycle.anthropometrics.get(f"leg_length_{cycle.side}")
    knee_mid = mid_stance_knee(members, knee)
    return {
        "id": walk_id,
        "subject": cycle.subject,
        "side": cycle.side,
        "stance_class": stance_class(knee_mid),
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
            "mid_stance_knee_rad": knee_mid,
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
        **members,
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
    """What one capture file gave: its cycles, their members read with the file (:func:`foot_member`,
    :func:`angles_members`) and its rejected
    cycles, or the one-line error that stopped it (``error``, and ``reason`` as a rejection records
    it); the Python warnings raised meanwhile."""

    source: str
    sha256: str
    licence: str
    cycles: list[Cycle]
    members: list[dict[str, Any]]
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
        members = [{**foot_member(cycle, trial, PHASE_SAMPLES), **angles_members(cycle, trial)} for cycle in cycles]
    shown = [(str(w.message), w.category, w.filename, w.lineno) for w in caught]
    return _FileRead(source, sha, licence, cycles, members, rejections, extra, *failure, shown)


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
        READERS[suffix].load()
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
        Metres per BVH unit (default: inferred), within :data:`~gaitexport.units.FILE_UNIT_RANGE`.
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
        check_bvh_unit(bvh_unit)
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
                        for cycle, foot in zip(read.cycles, read.members))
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
    document = rounded(document)
    document["id"] = database_id(document)
    return document


