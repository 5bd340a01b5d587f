"""The walk database (the paper's D): built from captures (:mod:`~gaitexport.database.build`), a
document with its canonical content and id (:mod:`~gaitexport.database.document`), loaded as
walks and retrieval arrays (:mod:`~gaitexport.database.walks`), in one of the file forms of
:data:`CONTAINERS`.

A form is a module of this package with two functions: ``file_bytes(document) -> (bytes, id)``, the
file of a validated document and its id, and ``read_file(path, data) -> (document, columns)``, the
document of a file's bytes, checked (:class:`~gaitexport.errors.DatabaseError` naming the field), and
its columns (walk member path -> (values, which walks have it); None when the records are whole).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

__all__ = ["DatabaseForm", "CONTAINERS", "form_of"]


@dataclass(frozen=True)
class DatabaseForm:
    """A database file form: what it is, and the module of this package that writes and reads it."""

    description: str
    module: str

    def load(self) -> ModuleType:
        """The form's module (imported on first use), with its ``file_bytes`` and ``read_file``."""
        return importlib.import_module(f".{self.module}", __name__)


CONTAINERS: dict[str, DatabaseForm] = {
    ".json": DatabaseForm("JSON, the default's form (text, diffable)", "document"),
    ".npz": DatabaseForm("the columns form: the walks' numbers as arrays, for thousands of walks", "columns"),
}
"""Database file forms by suffix. A file of any other suffix is read as JSON; one is written only by these."""


def form_of(path: str | Path) -> ModuleType:
    """The module of the form a database file's suffix names (JSON for any other suffix)."""
    return CONTAINERS.get(Path(path).suffix.lower(), CONTAINERS[".json"]).load()
