"""What the fuzz tests share: running the command line in-process under a time bound, and seeded
mutations of bytes and of JSON documents.

Every case is determined by its source file, its mutation and its seed (numpy's ``default_rng``).
"""

from __future__ import annotations

import io
import json
import signal
import time
import traceback
import warnings
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from gaitexport.cli.main import main

HOSTILE_VALUES = [None, True, -1, 0, 1e308, -1e308, 1e-300, 10**400, "abc", "", "\u0000", [], {}, [[[[[]]]]],
                  {"a": {"b": {"c": None}}}, 2**63, -(2**63), 3.5, "NaN"]
"""Values that replace a member of a JSON document (wrong types, extremes, empties)."""


_DEEP = "\u2063deep\u2063"
"""Stands for a member nested 100,000 deep until :func:`json_text` writes it."""


class CaseTimeout(Exception):
    """A case ran past its time bound."""


@contextmanager
def time_bound(seconds: float):
    """Raise :class:`CaseTimeout` in the main thread when the block runs longer than ``seconds``."""
    def expire(signum, frame):
        raise CaseTimeout(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Outcome:
    """What one in-process run of the command line did."""

    code: int | None
    out: str
    err: str
    seconds: float
    crash: str = ""
    warnings: tuple[str, ...] = ()

    def problem(self) -> str | None:
        """Why the run is not a success or a one-line user's error (exit 2); None when it is one of them."""
        if self.crash:
            return f"crashed: {self.crash.strip().splitlines()[-1]}"
        if self.warnings:
            return f"warned: {self.warnings[0]}"
        if self.code not in (0, 2):
            return f"exit code {self.code}: {self.err.strip()[-200:]}"
        if "Traceback" in self.err:
            return "traceback on stderr"
        errors = [line for line in self.err.splitlines() if line.startswith("gaitexport: error: ")]
        if self.code == 2 and len(errors) != 1:
            return f"exit 2 with {len(errors)} error lines: {self.err.strip()[-200:]}"
        return None


def run_cli(argv: list[str], seconds: float = 5.0) -> Outcome:
    """``gaitexport *argv`` in-process, stopped after ``seconds``; a crash is kept as its traceback,
    Python warnings are recorded."""
    out, err = io.StringIO(), io.StringIO()
    start = time.monotonic()
    code, crash = None, ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with time_bound(seconds):
                code = main(argv, out=out, err=err)
        except BaseException:  # noqa: BLE001 - the very thing a case must not do
            crash = traceback.format_exc()
    return Outcome(code, out.getvalue(), err.getvalue(), time.monotonic() - start, crash,
                   tuple(f"{w.category.__name__}: {w.message}" for w in caught))


def flip_bits(data: bytes, rng: np.random.Generator) -> bytes:
    """1 to 16 random bits flipped."""
    buffer = bytearray(data)
    for _ in range(int(rng.integers(1, 17))):
        index = int(rng.integers(0, len(buffer)))
        buffer[index] ^= 1 << int(rng.integers(0, 8))
    return bytes(buffer)


def truncate(data: bytes, rng: np.random.Generator) -> bytes:
    """The file cut at a random byte."""
    return data[: int(rng.integers(0, len(data)))]


def scribble(data: bytes, rng: np.random.Generator) -> bytes:
    """1 to 64 consecutive bytes overwritten with random ones."""
    start = int(rng.integers(0, len(data)))
    length = int(rng.integers(1, 65))
    return data[:start] + rng.integers(0, 256, length, dtype=np.uint8).tobytes() + data[start + length:]


BYTE_MUTATIONS = [flip_bits, truncate, scribble]


def members(value, prefix=()):
    """Every member's path in a JSON tree (keys and indices), the root first."""
    yield prefix
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    for key, child in items:
        yield from members(child, (*prefix, key))


def mutate_json(document, rng: np.random.Generator):
    """A copy of a JSON document with one member replaced by a hostile value, removed, or nested
    100,000 deep (in the text :func:`json_text` writes)."""
    document = json.loads(json.dumps(document))
    paths = [p for p in members(document) if p]
    path = paths[int(rng.integers(0, len(paths)))]
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    choice = int(rng.integers(0, 8))
    if choice == 0 and isinstance(parent, dict):
        del parent[path[-1]]
    elif choice == 1:
        parent[path[-1]] = _DEEP
    else:
        parent[path[-1]] = HOSTILE_VALUES[int(rng.integers(0, len(HOSTILE_VALUES)))]
    return document


def json_text(document) -> str:
    """A mutated document as JSON text (NaN and Infinity as Python's json writes them; the deep marker
    as 100,000 nested arrays)."""
    return json.dumps(document).replace(json.dumps(_DEEP), "[" * 100_000 + "]" * 100_000)
