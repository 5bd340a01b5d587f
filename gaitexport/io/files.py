"""Reading input files that may be hostile: regular files only, bounded in size, never blocking;
JSON parsed strictly. (Writing is in :mod:`gaitexport.io.writing`.)
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any, BinaryIO

from ..errors import InputError

__all__ = ["MAX_FILE_BYTES", "MAX_XML_DEPTH", "XINCLUDE_NAMESPACES", "file_sha256", "open_regular", "read_regular_bytes", "read_regular_text", "read_json", "parse_json", "read_xml"]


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


MAX_FILE_BYTES = 1 << 30
"""The largest input file read unless a reader says less (1 GiB)."""


def open_regular(path: str | Path, what: str, error: type[InputError] = InputError, max_bytes: int = MAX_FILE_BYTES,
                 source: str | Path | None = None, field: str = "-",
                 longer_ok: bool = False) -> tuple[BinaryIO, int]:
    """Open a regular file for binary reading, never a folder, a device or a FIFO, and never blocking.

    The file is opened non-blocking (a FIFO without a writer cannot hang the open) and checked with
    ``fstat`` on the open descriptor (so that the check and the read are about the same file).

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the messages ("a C3D file").
    error : subclass of InputError
        The error to raise.
    max_bytes : int
        Files larger than this are refused, unless ``longer_ok`` (the caller then reads at most that).
    source, field : optional
        The file and field to name in an error when ``path`` is a file another one refers to (a
        glTF buffer): the message then names ``path`` too.

    Returns
    -------
    handle : binary file object, blocking, at offset 0
    size : int
        The file's size, bytes.

    Raises
    ------
    InputError (or ``error``)
        Missing, not a regular file, unreadable, or larger than ``max_bytes``.
    """
    path = Path(path)
    named = "" if source is None else f"{str(path)!r} "
    source = path if source is None else source
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise error(source, field, f"{named}no such file".strip(), f"give the path of {what}") from None
    except OSError as exc:
        raise error(source, field, f"{named}cannot be opened ({exc.strerror})", f"give the path of {what}") from None
    try:
        status = os.fstat(descriptor)
        if not stat.S_ISREG(status.st_mode):
            kind = "a folder" if stat.S_ISDIR(status.st_mode) else "not a regular file (a device, pipe or socket)"
            raise error(source, field, f"{named}is {kind}", f"give the path of {what}")
        if status.st_size > max_bytes and not longer_ok:
            raise error(source, field, f"{named}holds {status.st_size} bytes, more than the {max_bytes} read",
                        f"give {what} of a sensible size")
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb"), status.st_size
    except BaseException:
        os.close(descriptor)
        raise


def read_regular_bytes(path: str | Path, what: str, error: type[InputError] = InputError,
                       max_bytes: int = MAX_FILE_BYTES, source: str | Path | None = None, field: str = "-",
                       longer_ok: bool = False) -> bytes:
    """The bytes of a regular file, at most ``max_bytes`` (see :func:`open_regular`).

    ``longer_ok``: the first ``max_bytes`` bytes of a bigger file instead of an error.
    """
    handle, size = open_regular(path, what, error, max_bytes, source, field, longer_ok)
    with handle:
        data = _read_at_most(handle, size, max_bytes + 1)
    if len(data) > max_bytes:
        if longer_ok:
            return data[:max_bytes]
        raise error(path if source is None else source, field, f"holds more than the {max_bytes} bytes read",
                    f"give {what} of a sensible size")
    return data


_BLOCK_BYTES = 16 << 20
"""The bytes read at once past a file's stated size (16 MiB): a file that grows while it is read, or
one whose size says 0 (``/proc``)."""


def _read_at_most(handle: BinaryIO, size: int, limit: int) -> bytes:
    """At most ``limit`` bytes of ``handle``, memory in proportion to what is read, never to ``limit``.

    ``handle.read(n)`` reserves ``n`` bytes before it reads (a limit of 4 GiB fails under a 4 GB
    address-space cap, ``ulimit -v``): the file's stated ``size`` is read first, in one block, then
    blocks of :data:`_BLOCK_BYTES` until the file ends or ``limit`` is reached.
    """
    blocks = [handle.read(min(size, limit))]
    total = len(blocks[0])
    while total < limit:
        block = handle.read(min(_BLOCK_BYTES, limit - total))
        if not block:
            break
        blocks.append(block)
        total += len(block)
    return blocks[0] if len(blocks) == 1 else b"".join(blocks)


def read_regular_text(path: str | Path, what: str, error: type[InputError] = InputError,
                      max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file (see :func:`open_regular`).

    Raises
    ------
    InputError (or ``error``)
        As :func:`open_regular`, or bytes that are not UTF-8 (the offset of the first bad one is given).
    """
    data = read_regular_bytes(path, what, error, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(path, "-", f"not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x})",
                    f"give {what}") from None


def file_sha256(path: str | Path, error: type[InputError] = InputError) -> str:
    """SHA-256 of a regular file's bytes, hexadecimal, read in blocks (see :func:`open_regular`)."""
    handle, _ = open_regular(path, "a file", error, longer_ok=True)
    digest = hashlib.sha256()
    with handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:20]} overflows a float")
    return value


def _bounded_int(text: str) -> int:
    value = int(text)
    if abs(value) >= 1 << 63:
        raise ValueError(f"{text[:20]}... is beyond the 64-bit integers")
    return value


def parse_json(data: bytes | str, source: str | Path, what: str, error: type[InputError] = InputError,
               check_floats: bool = True) -> Any:
    """Parse JSON strictly: UTF-8, finite numbers only (no ``NaN``, ``Infinity`` or ``1e999``),
    integers within 64 bits, nesting bounded by the interpreter's recursion limit.

    ``check_floats=False`` leaves floats to the C parser (twice as fast on a large document): one
    that overflows (``1e999``) is then infinite, for a caller whose schema check refuses it (the
    schema validator sees an infinity as no number).

    Raises
    ------
    InputError (or ``error``)
        Not UTF-8, not JSON, a non-finite number or nesting too deep; the message names the position.
    """
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
        floats = {"parse_float": _finite} if check_floats else {}
        return json.loads(text, parse_constant=_no_constant, parse_int=_bounded_int, **floats)
    except UnicodeDecodeError as exc:
        raise error(source, "-", f"not UTF-8 text (byte {exc.start})", f"give {what}") from None
    except json.JSONDecodeError as exc:
        raise error(source, "-", f"not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})",
                    f"give {what}") from None
    except ValueError as exc:
        raise error(source, "-", f"not valid JSON ({exc})", f"give {what}") from None
    except RecursionError:
        raise error(source, "-", "not valid JSON (nested too deep)", f"give {what}") from None


MAX_XML_DEPTH = 64
"""The deepest nesting of XML elements read (OpenSim models nest about 12 deep, VTK files 6): a deeper
document would overflow the recursion of ElementTree's writer (a copied .osim) and of any walk over it."""
XINCLUDE_NAMESPACES = ("http://www.w3.org/2001/XInclude", "http://www.w3.org/2003/XInclude")
"""XInclude's namespaces: an element of theirs asks the reader to fetch another file."""
_XML_BLOCK = 1 << 20


def read_xml(path: str | Path, what: str, error: type[InputError] = InputError,
             max_bytes: int = MAX_FILE_BYTES) -> ElementTree.Element:
    """The root element of an XML file (a regular file, see :func:`open_regular`), refusing document
    type and entity declarations — and so every entity bomb: OpenSim models and VTK files use none —,
    XInclude elements (which name other files: never fetched, nor copied into a file written) and
    nesting deeper than :data:`MAX_XML_DEPTH` (refused as it is parsed, before it is all built).

    Raises
    ------
    InputError (or ``error``)
        As :func:`read_regular_text`, a declaration, an XInclude element, too deep a nesting, or XML
        that does not parse.
    """
    text = read_regular_text(path, what, error, max_bytes)
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise error(path, "DOCTYPE", "document type and entity declarations are not allowed", f"give {what}")
    parser = ElementTree.XMLPullParser(events=("start", "end"))
    root, depth = None, 0
    try:
        for start in range(0, len(text), _XML_BLOCK):
            parser.feed(text[start : start + _XML_BLOCK])
            for event, element in parser.read_events():
                depth += 1 if event == "start" else -1
                root = element if root is None else root
                _check_element(path, what, error, element, depth)
        parser.close()
    except ElementTree.ParseError as exc:
        raise error(path, "-", f"not valid XML ({exc})", f"give {what}") from None
    if root is None:
        raise error(path, "-", "not valid XML (no element found)", f"give {what}")
    return root


def _check_element(path: str | Path, what: str, error: type[InputError], element: ElementTree.Element,
                   depth: int) -> None:
    """Raise ``error`` for an XInclude element, or one nested deeper than :data:`MAX_XML_DEPTH`."""
    namespace = element.tag[1:].partition("}")[0] if element.tag.startswith("{") else ""
    if namespace in XINCLUDE_NAMESPACES:
        raise error(path, "XInclude", "an XInclude element names another file to include",
                    f"give {what} that holds its content itself")
    if depth > MAX_XML_DEPTH:
        raise error(path, element.tag[:40], f"elements nested more than {MAX_XML_DEPTH} deep",
                    f"give {what} of a sensible structure")
