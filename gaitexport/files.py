"""Reading JSON inputs, and atomic writes: a temporary file in the destination's folder, then a rename.

An error or an interrupt never leaves a partial file where the output should be.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import ExportError, InputError

__all__ = ["atomic_write_bytes", "atomic_write_text", "read_json"]


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Raises
    ------
    ExportError
        When the folder does not exist or cannot be written.
    """
    path = Path(path)
    folder = path.parent
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ExportError(path, "-", f"cannot write in {folder} ({exc.strerror})",
                          "choose a folder that exists and is writable") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except OSError as exc:
        Path(temporary).unlink(missing_ok=True)
        raise ExportError(path, "-", f"cannot write ({exc.strerror})", "choose another output path") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def read_json(path: str | Path, what: str, error: type[InputError] = InputError) -> Any:
    """Parse a JSON input file.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the message ("a label map JSON file").
    error : subclass of InputError
        The error to raise.

    Raises
    ------
    InputError (or ``error``)
        Missing file, not UTF-8, or not valid JSON; the message names the file and the position.
    """
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(path, "-", "no such file", f"give the path of {what}") from None
    except IsADirectoryError:
        raise error(path, "-", "is a folder", f"give the path of {what}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(path, "-", f"not valid JSON ({exc})", f"give {what}") from None
