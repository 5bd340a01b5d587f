"""Writers of a walk's assets, one module per format, behind a table keyed by format name
(:data:`FORMATS`), and the readers of the record the assets carry.

The writers are the only places that reorder quaternions or cast to float32.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError, InputError
from ..io.writing import write_set
from ..method.motion import Motion
from ..model.chain import N_DOF

__all__ = ["AssetFormat", "FORMATS", "DEFAULT_FORMATS", "write_assets", "read_record", "output_prefix", "check_output"]

DEFAULT_FORMATS = ("usda", "glb")


@dataclass(frozen=True)
class AssetFormat:
    """One row of :data:`FORMATS`: how a format is written and, when it carries the record, read back.

    Attributes
    ----------
    description : str
        What the format is, for the command line's help.
    write : callable
        ``write(walk, record, path) -> list of Path``: the files written for ``path`` (its stem
        names them; the figures are two files).
    read_record : callable or None
        ``read_record(path) -> (record, angles)``: the hypothesis record (a dict, not yet checked)
        and the joint angles ((n_frames, 11) float, radians) an asset of this format carries.
    """

    description: str
    write: Callable[[Motion, dict[str, Any], Path], list[Path]]
    read_record: Callable[[Path], tuple[dict[str, Any], np.ndarray]] | None = None


def _deferred(module: str, function: str) -> Callable[..., Any]:
    """``module.function`` of this package, imported on the first call (the writers' libraries are heavy)."""

    def call(*args: Any) -> Any:
        return getattr(importlib.import_module(f".{module}", __name__), function)(*args)

    call.__qualname__ = call.__name__ = f"{module}.{function}"
    return call


def _character_or(write: Callable[..., Any], character: Callable[..., Any]) -> Callable[..., Any]:
    """``write``, or ``character`` (the writer of the walk on a user's character in this format:
    :mod:`gaitexport.export.character_gltf`, :mod:`gaitexport.export.character_usd`) when the walk's target
    is a rigged character (glTF or UsdSkel)."""

    def call(walk: Motion, record: dict[str, Any], path: Path) -> list[Path]:
        return (character if getattr(walk.target, "rig", None) is not None else write)(walk, record, path)

    call.__qualname__ = call.__name__ = write.__name__
    return call


_USD = _character_or(_deferred("usd", "write_usd"), _deferred("character_usd", "write_character_usd"))
_GLTF = _character_or(_deferred("gltf", "write_gltf"), _deferred("character_gltf", "write_character_gltf"))
FORMATS: dict[str, AssetFormat] = {
    "usda": AssetFormat("UsdSkel, text", _USD, _deferred("usd", "read_record")),
    "usdc": AssetFormat("UsdSkel, binary", _USD, _deferred("usd", "read_record")),
    "usdz": AssetFormat("UsdSkel, packaged", _USD, _deferred("usd", "read_record")),
    "glb": AssetFormat("glTF 2.0, binary", _GLTF, _deferred("gltf", "read_record")),
    "gltf": AssetFormat("glTF 2.0, one JSON file", _GLTF, _deferred("gltf", "read_record")),
    "mot": AssetFormat("OpenSim coordinates, degrees, with the model they animate (.osim) and the gait events",
                       _deferred("mot", "write_mot")),
    "csv": AssetFormat("angles, contacts, and the root, ankles, heels and toes in the world, per frame",
                       _deferred("csv", "write_csv")),
    "cycle": AssetFormat("one cycle time-normalised to 101 points from the right foot strike (_cycle.csv)",
                         _deferred("csv", "write_cycle_csv")),
    "png": AssetFormat("figures of the angles and the poulaines, 300 dpi", _deferred("plots", "write_png")),
    "svg": AssetFormat("the figures as SVG (vector, text editable)", _deferred("plots", "write_svg")),
    "pdf": AssetFormat("the figures as PDF (vector)", _deferred("plots", "write_pdf")),
    "osim": AssetFormat("OpenSim model of the target, its bones (Geometry/*.vtp), and the gait events (.sto)",
                        _deferred("osim", "write_osim")),
    "c3d": AssetFormat("C3D virtual markers at the joint centres and on the feet (mm), the gait events and the legs",
                       _deferred("c3d", "write_c3d")),
    "html": AssetFormat("a page that plays the walk in a browser (self-contained)", _deferred("html", "write_html")),
}
"""Format name (the file extension) -> its writer and record reader. Adding a format: a module in
this package with a ``write_<name>(walk, record, path) -> list[Path]`` function (and, if its files
carry the record, ``read_record(path)``), and one row here."""


def read_record(path: str | Path) -> tuple[dict[str, Any], np.ndarray]:
    """The hypothesis record and joint angles ((n_frames, 11), radians) of an asset, by its extension,
    the record checked against ``schemas/hypothesis.schema.json``.

    Raises
    ------
    InputError
        Not a format that carries a record, not a gaitexport asset, damaged, or a record that fails
        its schema.
    """
    from ..method.record import check_record

    path = Path(path)
    entry = FORMATS.get(path.suffix.lower().lstrip("."))
    if entry is None or entry.read_record is None:
        readable = ", ".join(f".{name}" for name, row in FORMATS.items() if row.read_record)
        raise InputError(path, "-", f"not an asset that carries a record ({path.suffix or 'no extension'})",
                         f"give a {readable} asset made by gaitexport")
    record, angles = entry.read_record(path)
    check_record(record, str(path))
    angles = np.asarray(angles, dtype=float)
    if angles.ndim != 2 or angles.shape[1] != N_DOF or len(angles) != record["timing"]["frames"]:
        raise InputError(path, "gaitexport:joint_angles", f"{angles.shape} angles for {record['timing']['frames']} "
                         f"frames of {N_DOF} DOFs", "give an asset made by gaitexport, unedited")
    return record, angles


def output_prefix(requested: str | Path | None, default_name: str, formats: list[str]) -> Path:
    """The path prefix of the assets for ``-o``.

    Parameters
    ----------
    requested : str or Path or None
        What ``-o`` gave: None for ``default_name`` in the working folder; an existing folder, or a
        path ending with a separator (``out/``), for ``default_name`` inside it; otherwise the prefix
        itself, without an extension that is one of ``formats`` (``walk.usda`` gives ``walk``).
    default_name : str
        The assets' name when ``-o`` names none (``lucy_walk``).
    formats : list of str
        The formats requested.
    """
    if requested is None:
        return Path(default_name)
    text = str(requested)
    if text.endswith(("/", os.sep)) or Path(text).is_dir():
        return Path(text) / default_name
    prefix = Path(text)
    if prefix.suffix.lower().lstrip(".") in formats:
        prefix = prefix.with_suffix("")
    return prefix


def check_output(prefix: Path, formats: list[str]) -> None:
    """Raise ExportError before any work for an unknown format or an output folder that cannot be made.

    The folder itself need not exist: :func:`write_assets` creates it; its nearest existing parent must be
    a writable folder.
    """
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ExportError("-", "format", f"unknown format {','.join(unknown)}", f"use some of {','.join(FORMATS)}")
    folder = Path(prefix).parent
    existing = folder
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise ExportError(folder, "-", f"the output folder cannot be created or written ({existing} is "
                          f"{'not writable' if existing.is_dir() else 'not a folder'})",
                          "give -o in a writable folder")


def write_assets(walk: Motion, record: dict[str, Any], prefix: Path, formats: list[str]) -> list[Path]:
    """Write every asset, all or none (see :func:`gaitexport.io.writing.write_set`).

    Returns
    -------
    list of Path
        The assets written, in the order of ``formats`` (each format once).
    """
    prefix = Path(prefix)
    formats = list(dict.fromkeys(formats))
    check_output(prefix, formats)

    def stage(scratch: Path) -> list[Path]:
        staged: list[Path] = []
        for name in formats:
            staged += FORMATS[name].write(walk, record, scratch / f"{prefix.name}.{name}")
        return list(dict.fromkeys(staged))  # mot writes its model too: with osim asked as well, once

    return write_set(prefix.parent, prefix.name, stage)
