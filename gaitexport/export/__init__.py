"""Writers of a walk's assets, one module per format, behind a table keyed by format name.

The writers are the only places that reorder quaternions or cast to float32.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ExportError
from ..motion import Motion
from ..writing import write_set

__all__ = ["FORMATS", "DEFAULT_FORMATS", "write_assets", "output_prefix", "check_output"]

DEFAULT_FORMATS = ("usda", "glb")


def _usd(walk: Motion, record: dict[str, Any], stem: Path) -> list[Path]:
    from .usd import write_usd

    return [write_usd(walk, record, stem)]


def _gltf(walk: Motion, record: dict[str, Any], stem: Path) -> list[Path]:
    from .gltf import write_gltf

    return [write_gltf(walk, record, stem)]


def _mot(walk: Motion, record: dict[str, Any], stem: Path) -> list[Path]:
    from .tables import write_mot

    return [write_mot(walk, stem)]


def _csv(walk: Motion, record: dict[str, Any], stem: Path) -> list[Path]:
    from .tables import write_csv

    return [write_csv(walk, stem)]


def _png(walk: Motion, record: dict[str, Any], stem: Path) -> list[Path]:
    from .plots import write_angles_png, write_poulaines_png

    base = stem.with_suffix("")
    return [write_angles_png([walk], [walk.target.skeleton.name], base.with_name(base.name + "_angles.png")),
            write_poulaines_png([walk], [walk.target.skeleton.name], base.with_name(base.name + "_poulaines.png"))]


FORMATS: dict[str, Callable[[Motion, dict[str, Any], Path], list[Path]]] = {
    "usda": _usd, "usdc": _usd, "usdz": _usd, "glb": _gltf, "gltf": _gltf, "mot": _mot, "csv": _csv, "png": _png,
}
"""Format name (the file extension) -> writer."""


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
    """Write every asset, all or none (see :func:`gaitexport.writing.write_set`).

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
            staged += FORMATS[name](walk, record, scratch / f"{prefix.name}.{name}")
        return staged

    return write_set(prefix.parent, prefix.name, stage)
