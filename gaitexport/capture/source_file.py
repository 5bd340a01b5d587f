"""Opening a capture file that may be hostile: regular files only, bounded in size, never blocking.

A path to a folder, a device (``/dev/zero``) or a FIFO is refused before anything is read from it:
the file is opened non-blocking (so that a FIFO without a writer cannot hang the open) and checked
with ``fstat`` on the open descriptor (so that the check and the read are about the same file).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

from ..errors import CaptureError

__all__ = ["MAX_BINARY_BYTES", "MAX_TEXT_BYTES", "MAX_RATE", "MIN_RATE", "open_capture", "read_capture_text"]

MAX_BINARY_BYTES = 1 << 30
"""Largest C3D file read, bytes (1 GiB; gait captures are a few MB)."""
MAX_TEXT_BYTES = 256 << 20
"""Largest BVH, .mot/.sto or .osim file read, bytes (256 MiB)."""
MIN_RATE = 1.0
"""Slowest sampling accepted, samples per second."""
MAX_RATE = 100_000.0
"""Fastest sampling accepted, samples per second."""


def open_capture(path: Path, what: str, max_bytes: int) -> tuple[BinaryIO, int]:
    """Open a regular file for binary reading.

    Parameters
    ----------
    path : Path
    what : str
        What the file should be, for the messages ("a C3D file").
    max_bytes : int
        Files larger than this are refused.

    Returns
    -------
    handle : binary file object, blocking, positioned at 0
    size : int
        The file's size, bytes (an empty file is left to the reader, whose header is then missing).

    Raises
    ------
    CaptureError
        Missing, not a regular file, unreadable or larger than ``max_bytes``.
    """
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise CaptureError(path, "-", "no such file", "check the path") from None
    except OSError as exc:
        raise CaptureError(path, "-", f"cannot open ({exc.strerror})", f"give {what}") from None
    try:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file (a device, pipe or socket)"
            raise CaptureError(path, "-", f"is {kind}", f"give {what}")
        if info.st_size > max_bytes:
            raise CaptureError(path, "-", f"{info.st_size} bytes, more than the {max_bytes} bytes read at most",
                               f"give {what} of a single trial")
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb"), info.st_size
    except BaseException:
        os.close(descriptor)
        raise


def read_capture_text(path: Path, what: str) -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_TEXT_BYTES`.

    Raises
    ------
    CaptureError
        As :func:`open_capture`, or when the bytes are not UTF-8 (the offset of the first bad byte is given).
    """
    handle, _ = open_capture(path, what, MAX_TEXT_BYTES)
    with handle:
        data = handle.read(MAX_TEXT_BYTES + 1)
    if len(data) > MAX_TEXT_BYTES:
        raise CaptureError(path, "-", f"more than {MAX_TEXT_BYTES} bytes", f"give {what} of a single trial")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CaptureError(path, "-", f"not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x})",
                           f"give {what}") from None
