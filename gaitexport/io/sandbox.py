"""A third-party reader run on an untrusted file in a child process of bounded memory and time.

USD's reader (the C++ ``Sdf`` layer parsers) is the one that needs it: a damaged binary layer can
make it allocate from a corrupt count (4.5 GB seen) or crash the interpreter, and neither may reach
the command line. The child runs isolated (``python -I``: no user site, no ``PYTHON*`` variables,
no current folder on the path), its address space limited and core dumps off before the reader is
imported, its standard error discarded; what it prints to its standard output is the answer.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CHILD_MEMORY_BYTES", "CHILD_SECONDS", "USD_LAYER_IMPORT", "ChildOutcome", "run_bounded"]

CHILD_MEMORY_BYTES = 2 << 30
"""Address space of the child process (2 GiB: an intact asset or character needs about 80 MB
resident, USD's own start-up more address space)."""
CHILD_SECONDS = 60.0
"""Time the child process may take."""
_PROLOGUE = ("import resource, sys\nresource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[2]), int(sys.argv[2])))\n"
             "resource.setrlimit(resource.RLIMIT_CORE, (0, 0))\n")
"""Run first in the child: the memory bound, before anything allocates, and no core file if it crashes."""
USD_LAYER_IMPORT = "from pxr import Sdf, Usd\n"
"""How a child script imports USD's layer reader: ``Usd`` with ``Sdf``, though only ``Sdf`` is used.
In usd-core's wheels before 25.8 the .usda, .usdc and .usdz formats are the ``usd`` library's
plugin, which cannot load unless ``pxr.Usd`` has loaded that library's own dependencies first
(``Sdf`` alone opens no layer: "Cannot determine file format")."""


@dataclass(frozen=True)
class ChildOutcome:
    """How the child ended: ``finished`` within its time, ``ok`` when it exited 0, and its output."""

    finished: bool
    ok: bool
    stdout: bytes


def run_bounded(script: str, path: str | Path) -> ChildOutcome:
    """Run ``script`` (Python source; the file is ``sys.argv[1]``) on ``path`` in a child process of
    :data:`CHILD_MEMORY_BYTES` of address space and :data:`CHILD_SECONDS` of time.

    Its standard error is never shown: a damaged file's messages may hold the file's bytes.
    """
    try:
        done = subprocess.run([sys.executable, "-I", "-c", _PROLOGUE + script, str(path), str(CHILD_MEMORY_BYTES)],
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              timeout=CHILD_SECONDS, check=False)
    except subprocess.TimeoutExpired:
        return ChildOutcome(False, False, b"")
    return ChildOutcome(True, done.returncode == 0, done.stdout)
