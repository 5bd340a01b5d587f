"""Where a sweep's chunks of work run: local processes by default, or a Dask cluster.

An executor maps one module-level function over chunks of work, with a context every worker
receives once (the database, the target, the settings), and yields the results **in the order the
chunks were given**, keeping at most ``window`` chunks in flight: whatever the number of chunks,
memory holds a window's results, and the same chunks give the same results in the same order on
either executor.

* :class:`ProcessExecutor`: :class:`concurrent.futures.ProcessPoolExecutor`, the context given to
  each process's initializer.
* :class:`DaskExecutor`: a ``dask.distributed`` client, of the scheduler at an address
  (``tcp://host:8786``) or of a local cluster it starts; the context is scattered once to every
  worker, which keeps what it makes of it (:func:`worker_state`). Dask is an optional extra
  (``pip install "gaitexport[dask]"``).
"""

from __future__ import annotations

import os
import signal
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from .errors import GaitExportError

__all__ = ["ProcessExecutor", "DaskExecutor", "make_executor", "worker_state", "current_state", "DEFAULT_WINDOW_PER_WORKER"]

DEFAULT_WINDOW_PER_WORKER = 4
"""Chunks in flight per worker: enough to keep every worker busy while the oldest chunk finishes."""

_STATE: dict[str, Any] = {}


def worker_state(context: Any, prepare: Callable[[Any], Any]) -> Any:
    """What ``prepare(context)`` makes, made once per worker process and context (keyed by the
    context's ``token`` attribute) and kept for the chunks that follow."""
    token = getattr(context, "token", id(context))
    if _STATE.get("token") != token:
        _STATE.clear()
        _STATE.update(token=token, value=prepare(context))
    return _STATE["value"]


def current_state() -> Any:
    """What :func:`worker_state` made last in this worker."""
    return _STATE["value"]


def _process_initializer(initializer: Callable, context: Any) -> None:
    """A local worker's set-up: Ctrl-C is the main process's to handle (it stops the sweep), then ``initializer``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    initializer(context)


def _ordered(submit: Callable[[tuple], Future], chunks: Iterable[tuple], window: int) -> Iterator[Any]:
    """Results of ``submit(chunk)`` in the order of ``chunks``, at most ``window`` in flight."""
    pending: deque = deque()
    for chunk in chunks:
        pending.append(submit(chunk))
        if len(pending) >= window:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


class ProcessExecutor:
    """Local worker processes (``jobs``, default: the cores).

    Parameters
    ----------
    jobs : int, optional
    """

    def __init__(self, jobs: int | None = None) -> None:
        self.workers = max(1, jobs or os.cpu_count() or 1)
        self._pool: ProcessPoolExecutor | None = None

    def map(self, function: Callable, initializer: Callable, context: Any, chunks: Iterable[tuple],
            window: int | None = None) -> Iterator[Any]:
        """``function(*chunk)`` in the workers, after ``initializer(context)`` in each; results in order."""
        self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_process_initializer,
                                         initargs=(initializer, context))
        window = window or DEFAULT_WINDOW_PER_WORKER * self.workers
        return _ordered(lambda chunk: self._pool.submit(function, *chunk), chunks, window)

    def close(self) -> None:
        """Stop the workers, dropping the chunks not started."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """A ``dask.distributed`` cluster: the scheduler at ``address``, or a local cluster of ``jobs``
    single-threaded workers (``processes=False``: threads of this process, for tests).

    Raises
    ------
    GaitExportError
        Dask is not installed, or the scheduler cannot be reached.
    """

    def __init__(self, address: str | None = None, jobs: int | None = None, processes: bool = True) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise GaitExportError("-", "scheduler", "dask.distributed is not installed",
                                  'install it with pip install "gaitexport[dask]"') from None
        self._cluster = None
        try:
            if address is None:
                self._cluster = LocalCluster(n_workers=max(1, jobs or os.cpu_count() or 1), threads_per_worker=1,
                                             processes=processes, dashboard_address=None)
                self._client = Client(self._cluster)
            else:
                self._client = Client(address, timeout="10s")
        except OSError as error:
            raise GaitExportError("-", "scheduler", f"cannot reach the scheduler at {address} ({error})",
                                  "give the address a running dask scheduler listens on, e.g. tcp://host:8786") from None
        self.workers = max(1, sum(self._client.nthreads().values()))

    def map(self, function: Callable, initializer: Callable, context: Any, chunks: Iterable[tuple],
            window: int | None = None) -> Iterator[Any]:
        """``function(*chunk)`` on the workers, the context scattered to each once; results in order."""
        shared = self._client.scatter(context, broadcast=True)
        window = window or DEFAULT_WINDOW_PER_WORKER * self.workers
        return _ordered(lambda chunk: self._client.submit(_with_context, function, initializer, shared, *chunk,
                                                          pure=False), chunks, window)

    def close(self) -> None:
        """Close the client (and the local cluster it started)."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _with_context(function: Callable, initializer: Callable, context: Any, *chunk: Any) -> Any:
    """On a Dask worker: the context set up (once per worker, :func:`worker_state`), then the chunk."""
    initializer(context)
    return function(*chunk)


def make_executor(scheduler: str | None = None, dask: bool = False, jobs: int | None = None):
    """The executor the options ask for: Dask at ``scheduler``, a local Dask cluster (``dask``), or local processes."""
    if scheduler is not None or dask:
        return DaskExecutor(scheduler, jobs)
    return ProcessExecutor(jobs)
