"""Capture readers: each format turns its files into a :class:`~gaitexport.capture.trial.Trial` of
joint centres, behind one table keyed by file suffix.

A reader is a module of this package with a function ``read_trial(path, options) -> (Trial,
provenance)``, where ``provenance`` holds what the walk's record adds about companion files (the
OpenSim model of a ``.mot``, the skeleton of an ``.amc``), described by ``options.describe``.
Adding a format is one module and one row of :data:`READERS`; the modules are imported only when
a file of theirs is read (their libraries are heavy).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..units import FILE_UNIT_RANGE

if TYPE_CHECKING:
    from .labels import LabelMap
    from .trial import Trial

__all__ = ["READERS", "CaptureFormat", "ReadOptions", "read_trial", "capture_suffixes", "check_bvh_unit"]


@dataclass(frozen=True)
class CaptureFormat:
    """A row of :data:`READERS`: what the format is, and the module of this package that reads it
    (its ``read_trial``)."""

    description: str
    module: str

    def load(self) -> ModuleType:
        """The reader's module, imported on first use."""
        return importlib.import_module(f".{self.module}", __name__)


READERS: dict[str, CaptureFormat] = {
    ".c3d": CaptureFormat("C3D markers and model outputs (Vicon, Qualisys, biomechZoo...)", "c3d"),
    ".bvh": CaptureFormat("BVH skeleton motion (CMU, Mixamo...)", "bvh"),
    ".mot": CaptureFormat("OpenSim joint angles (the chain's 11 coordinates), with the .osim model beside them",
                          "mot"),
    ".amc": CaptureFormat("Acclaim motion (CMU, HDM05), with its .asf skeleton beside it", "asf"),
    ".trc": CaptureFormat("OpenSim markers (.trc), joint centres as for C3D", "trc"),
}
"""File suffix (lower case) -> its capture format."""


@dataclass(frozen=True)
class ReadOptions:
    """What a reader may need besides the file.

    Attributes
    ----------
    label_map : LabelMap
        Marker and joint names (the user's first, then the built-in maps).
    osim : Path or None
        OpenSim model for ``.mot`` files (None: the ``.osim`` beside each file).
    bvh_unit : float or None
        Metres per BVH unit (None: inferred from the leg's length).
    describe : callable
        ``describe(path) -> {"source", "sha256", "licence"}`` of a companion file, for the record.
    """

    label_map: LabelMap
    osim: Path | None = None
    bvh_unit: float | None = None
    describe: Callable[[Path], dict[str, Any]] = lambda path: {"source": path.name}


def check_bvh_unit(unit: float | None) -> None:
    """Raise InputError (field ``bvh_unit``) for metres per BVH unit outside
    :data:`~gaitexport.units.FILE_UNIT_RANGE` (not a number, infinite, zero or negative included);
    None (inferred) passes."""
    low, high = FILE_UNIT_RANGE
    if unit is not None and not low <= unit <= high:
        raise InputError("-", "bvh_unit", f"{unit:g} metres per unit is outside {low:g}-{high:g}",
                         "give the metres per BVH unit (0.01 for centimetres, 0.056444 for the CMU files)")


def capture_suffixes() -> tuple[str, ...]:
    """The suffixes of the capture files a folder is searched for."""
    return tuple(READERS)


def read_trial(path: Path, options: ReadOptions) -> tuple[Trial, dict[str, Any]]:
    """The trial of one capture file, by its suffix, and what its provenance adds.

    Raises
    ------
    InputError
        An unknown suffix; the readers raise their own errors (one line each) for bad files.
    """
    entry = READERS.get(path.suffix.lower())
    if entry is None:
        raise InputError(path, "-", f"unknown capture format {path.suffix!r}",
                         f"give {', '.join(READERS)} files")
    return entry.load().read_trial(path, options)
