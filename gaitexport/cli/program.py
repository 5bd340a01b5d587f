"""The ``gaitexport`` program (its console script and ``python -m gaitexport``): the signal handlers
first (:mod:`gaitexport.io.signals`), then the command line (:mod:`gaitexport.cli.main`), whose imports
(numpy and the readers' tables) take a few tenths of a second: a Ctrl-C or a SIGTERM at any moment of
them ends the run in one line, exit 130 or 143, nothing written.

This module imports nothing heavy: only the signals' module (the commands' to print a stopped run's
line, once it is stopped).
"""

from __future__ import annotations

import gc
import sys

from ..io import signals

__all__ = ["entry"]


def entry() -> int:
    """The program: the handlers installed, then :func:`gaitexport.cli.main.main`, after which the
    process ends without a last garbage collection walking every object the run made (``gc.freeze``:
    0.1 s of a sweep's 2.4 s, 0.02 s of the main command's; what is left then is freed as the
    interpreter ends, and every file the run wrote is closed).

    Returns
    -------
    int
        :func:`~gaitexport.cli.main.main`'s exit code; 130 or 143 when a signal stopped the run before
        or after it (its line printed).
    """
    restore = signals.install()
    try:
        from .main import main

        code = main()
        gc.freeze()
    except BaseException as exc:  # a signal during the imports, the parsing or the end: its line; else raised
        signum = signals.stopped_by(exc)
        if signum is None:
            raise
        from .commands import stopped

        code = stopped(signum, sys.stderr)
    finally:
        restore()
    return code
