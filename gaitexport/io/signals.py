"""The signals that stop a run, SIGINT (Ctrl-C) and SIGTERM: raised in the main thread as exceptions
(``KeyboardInterrupt``, :class:`Terminated`) so that the writes in progress are undone, and remembered,
so that nothing a library does with the exception can make the run go on to write.

- The program installs the handlers first thing (:func:`gaitexport.cli.program.entry`), before the
  command line's imports, which take a few tenths of a second.
- A signal that comes while a module is being imported is remembered and delivered again every
  :data:`RETRY_S` until it comes outside an import: raised inside one, a third-party module's
  initialisation swallowed it (pxr's: the run went on to write and exit 0), printed a traceback of
  its own, or turned it into another exception (jsonschema_rs's: ``pyo3_runtime.PanicException``).
- :func:`raise_received` raises the signal remembered, if any: :mod:`gaitexport.io.writing` calls it
  before every file it moves into place, and the command line before it reports success, so that a
  signal swallowed all the same still stops the run with nothing written.
- An inherited ``SIG_IGN`` is kept: a job started in the background by a shell, or under ``nohup``,
  ignores the terminal's Ctrl-C as its parent meant it to (a test that sends SIGINT to a child sets
  the child's SIGINT to its default first).
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable
from types import FrameType

__all__ = ["Terminated", "STOPPING", "MESSAGES", "RETRY_S", "install", "received", "raise_received", "forget",
           "stopped_by", "exit_code"]


class Terminated(BaseException):
    """SIGTERM, raised in the main thread (``KeyboardInterrupt`` is SIGINT's)."""


STOPPING = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a run."""
MESSAGES = {signal.SIGINT: "interrupted; nothing was written",
            signal.SIGTERM: "terminated (SIGTERM); nothing was written"}
"""What the command line prints for each, after ``gaitexport: error: ``."""
RETRY_S = 0.05
"""How soon a signal that came during an import is delivered again, seconds."""

_received: list[int] = []
_retries: list = []
"""The timers of the deliveries to come (threading.Timer: threading, typing and their like are imported only
once a signal needs them, so that the handlers are installed as early as they can be)."""


def exit_code(signum: int) -> int:
    """The exit code of a run stopped by ``signum``, as shells report it: 128 + the signal (130, 143)."""
    return 128 + signum


def received() -> int | None:
    """The first stopping signal received since the handlers were installed (or :func:`forget`), or None."""
    return _received[0] if _received else None


def raise_received() -> None:
    """Raise the signal received, if any (``KeyboardInterrupt`` for SIGINT, :class:`Terminated` for SIGTERM)."""
    if _received:
        _raise(_received[0])


def stopped_by(exc: BaseException) -> int | None:
    """The signal that stopped a run which raised ``exc``: the one received (whatever a library made of
    it), else SIGINT for a ``KeyboardInterrupt`` and SIGTERM for :class:`Terminated`; None when no
    signal stopped it."""
    if _received:
        return _received[0]
    if isinstance(exc, KeyboardInterrupt):
        return signal.SIGINT
    return signal.SIGTERM if isinstance(exc, Terminated) else None


def forget() -> None:
    """Forget the signals received (once reported) and cancel their deliveries to come."""
    _received.clear()
    while _retries:
        _retries.pop().cancel()


def _raise(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated


def _importing(frame: FrameType | None) -> bool:
    """Whether the interrupted code runs inside an import (a frame of importlib's bootstrap on the stack)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _deliver_again(signum: int) -> None:
    """``signum`` sent to this process again in :data:`RETRY_S`, by a timer thread; not while threading
    itself is being imported (the signal stays received: the next write or the end of the run raises it)."""
    threading = sys.modules.get("threading")
    if threading is None:
        import threading
    if not hasattr(threading, "Timer"):
        return
    timer = threading.Timer(RETRY_S, os.kill, (os.getpid(), signum))
    timer.daemon = True
    _retries.append(timer)
    timer.start()


def install() -> Callable[[], None]:
    """Install the stopping handlers in this process (the main thread only: others cannot); the
    function that puts the previous ones back. A signal whose handler is ``SIG_IGN`` is left ignored.

    A worker forked meanwhile (a local executor's) handles them as before: SIGTERM ends it, SIGINT
    raises ``KeyboardInterrupt`` in it.
    """
    owner = os.getpid()

    def stop(signum: int, frame: FrameType | None) -> None:
        if os.getpid() != owner:
            if signum == signal.SIGTERM:
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                os.kill(os.getpid(), signal.SIGTERM)
            raise KeyboardInterrupt
        _received.append(signum)
        if _importing(frame):
            _deliver_again(signum)
            return
        _raise(signum)

    try:
        previous = {signum: signal.signal(signum, stop) for signum in STOPPING
                    if signal.getsignal(signum) is not signal.SIG_IGN}
    except ValueError:  # not the main thread: signals go to the main thread only
        return lambda: None

    def restore() -> None:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        forget()

    return restore
