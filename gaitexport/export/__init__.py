"""Writers of a walk's assets, one module per format, behind a table keyed by format name.

The writers are the only places that reorder quaternions or cast to float32.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ExportError
from ..motion import Motion

__all__ = ["FORMATS", "DEFAULT_FORMATS", "write_assets"]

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


def check_output(prefix: Path, formats: list[str]) -> None:
    """Raise ExportError before any work for an unknown format or an unwritable folder."""
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ExportError("--format", ",".join(unknown), "unknown format", f"use some of {','.join(FORMATS)}")
    folder = prefix.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise ExportError(folder, "-", "the output folder does not exist or cannot be written",
                          "create it, or give -o in a writable folder")


def write_assets(walk: Motion, record: dict[str, Any], prefix: Path, formats: list[str]) -> list[Path]:
    """Write every asset, all or none: into a scratch folder beside them, then moved into place."""
    check_output(prefix, formats)
    folder = prefix.parent
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{prefix.name}.") as scratch:
        staged: list[Path] = []
        for name in formats:
            staged += FORMATS[name](walk, record, Path(scratch) / f"{prefix.name}.{name}")
        final = [folder / path.name for path in staged]
        try:
            for source, target in zip(staged, final):
                os.replace(source, target)
        except OSError as exc:
            raise ExportError(folder, "-", f"cannot move the assets into place ({exc.strerror})",
                              "check the folder's permissions") from None
    return final
