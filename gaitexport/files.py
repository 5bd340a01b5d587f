"""Reading input files that may be hostile: regular files only, bounded in size, never blocking;
JSON parsed strictly. (Writing is in :mod:`gaitexport.writing`.)
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from .errors import InputError

__all__ = ["read_json", "read_regular_bytes", "parse_json"]


def read_json(path: str | Path, what: str, error: type[InputError] = InputError, max_bytes: int = 64 << 20) -> Any:
    """Parse a JSON input file (a regular file of at most ``max_bytes``; see :func:`parse_json`).

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the message ("a label map JSON file").
    error : subclass of InputError
        The error to raise.
    max_bytes : int
        The largest file read.

    Raises
    ------
    InputError (or ``error``)
        Missing, not a regular file, too large, not UTF-8, or not valid JSON; the message names
        the file and the position.
    """
    return parse_json(read_regular_bytes(path, what, error, max_bytes), path, what, error)


def read_regular_bytes(path: str | Path, what: str, error: type[InputError] = InputError,
                       max_bytes: int = 1 << 30) -> bytes:
    """The bytes of a regular file, at most ``max_bytes``: never a device, a FIFO or a folder.

    The file is opened without blocking (a FIFO cannot hang the reader) and checked to be a
    regular file on the opened descriptor, so that nothing else is read.

    Raises
    ------
    InputError (or ``error``)
        Missing, not a regular file, larger than ``max_bytes``, or unreadable.
    """
    path = Path(path)
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise error(path, "-", "no such file", f"give the path of {what}") from None
    except IsADirectoryError:
        raise error(path, "-", "is a folder", f"give the path of {what}") from None
    except OSError as exc:
        raise error(path, "-", f"cannot be opened ({exc.strerror})", f"give the path of {what}") from None
    with os.fdopen(descriptor, "rb") as stream:
        status = os.fstat(stream.fileno())
        if not stat.S_ISREG(status.st_mode):
            raise error(path, "-", "is not a regular file (a folder, device or pipe)", f"give the path of {what}")
        if status.st_size > max_bytes:
            raise error(path, "-", f"is {status.st_size} bytes, more than the {max_bytes} read",
                        f"give the path of {what}")
        data = stream.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(path, "-", f"holds more than the {max_bytes} bytes read", f"give the path of {what}")
    return data


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:20]} overflows a float")
    return value


def parse_json(data: bytes | str, source: str | Path, what: str, error: type[InputError] = InputError) -> Any:
    """Parse JSON strictly: UTF-8, finite numbers only (no ``NaN``, ``Infinity`` or ``1e999``),
    nesting bounded by the interpreter's recursion limit.

    Raises
    ------
    InputError (or ``error``)
        Not UTF-8, not JSON, a non-finite number or nesting too deep; the message names the position.
    """
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
        return json.loads(text, parse_constant=_no_constant, parse_float=_finite)
    except UnicodeDecodeError as exc:
        raise error(source, "-", f"not UTF-8 text (byte {exc.start})", f"give {what}") from None
    except json.JSONDecodeError as exc:
        raise error(source, "-", f"not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})",
                    f"give {what}") from None
    except ValueError as exc:
        raise error(source, "-", f"not valid JSON ({exc})", f"give {what}") from None
    except RecursionError:
        raise error(source, "-", "not valid JSON (nested too deep)", f"give {what}") from None
