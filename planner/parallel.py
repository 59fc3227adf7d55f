"""Parallel maps for the planner: a small executor protocol, the in-process default and a process pool.

The runner hands independent, deterministic pieces of work (the screenings of one batch of start
assignments, the candidates of one successive-halving round) to an :class:`Executor`. What a process
needs once per planning run (the problem) travels as a :class:`Shipment`: pickled once, written to a
file, loaded by each process the first time it meets the shipment's token and kept for the run; each task
then carries only its item (a few robot starts, or a candidate's parameter vector). Results come back in
the items' order, so a plan is the same whatever the number of processes.

:func:`use_executor` makes an executor the default of :func:`planner.plan` inside a ``with`` block (the
service's job function sets its pool this way, so the layers between it and the planner pass nothing).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import contextvars
import multiprocessing
import os
import pickle
import shutil
import signal
import sys
import tempfile
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

Task = Callable[[Any, Any], Any]
"""A task: ``fn(state, item) -> result``, a module-level function (pickled by reference)."""
Poll = Callable[[list[Any]], None]
"""Called by a map while it waits (at least every half second), with the results finished since its last
call (in the order they finished); it may raise to stop the map."""


@dataclass(frozen=True)
class Shipment:
    """What each process loads once per planning run: ``path`` holds a pickle of an object whose ``build()``
    returns the state every task of the run is called with; ``token`` names the run.
    """

    token: str
    path: str


class Executor(Protocol):
    """Runs ``fn(state, item)`` for every item, in other processes; returns the results in order."""

    @property
    def processes(self) -> int:
        """How many processes work at once (1: the planner maps in its own process and needs no executor)."""
        ...

    def ship(self, recipe: object) -> Shipment:
        """Make ``recipe`` (picklable, with ``build() -> state``) loadable by every process of the map."""
        ...

    def map(self, fn: Task, shipment: Shipment, items: Sequence[Any], poll: Poll | None = None) -> list[Any]:
        """``[fn(state, item) for item in items]`` with ``state`` built from ``shipment`` once per process.

        ``poll(finished)`` is called at least every half second while waiting (and once every result is in);
        an exception it raises ends the map (the work in flight is abandoned) and propagates.
        """
        ...


_CURRENT: contextvars.ContextVar[Executor | None] = contextvars.ContextVar("ergosar_planner_executor", default=None)


@contextlib.contextmanager
def use_executor(executor: Executor | None) -> Iterator[None]:
    """Make ``executor`` the default of :func:`planner.plan` (and every plan it makes) inside the block."""
    token = _CURRENT.set(executor)
    try:
        yield
    finally:
        _CURRENT.reset(token)


def current_executor() -> Executor | None:
    """The executor set by :func:`use_executor`, if any."""
    return _CURRENT.get()


# ---- the process side ------------------------------------------------------------------------------

_STATE: dict[str, Any] = {}
_STATE_LOCK = threading.Lock()


def shipped_state(shipment: Shipment) -> Any:
    """The state of ``shipment`` in this process (built on first use; one run's state kept at a time)."""
    with _STATE_LOCK:
        state = _STATE.get(shipment.token)
        if state is None:
            with open(shipment.path, "rb") as fh:
                recipe = pickle.load(fh)  # written by this run's own parent process
            state = recipe.build()
            _STATE.clear()
            _STATE[shipment.token] = state
        return state


def run_task(fn: Task, shipment: Shipment, item: Any) -> Any:
    """One task in a worker process: ``fn(state, item)``."""
    return fn(shipped_state(shipment), item)


def write_shipment(recipe: object, directory: str | os.PathLike[str]) -> Shipment:
    """Pickle ``recipe`` into a new file under ``directory`` (the caller removes the directory)."""
    token = uuid.uuid4().hex
    path = Path(directory) / f"shipment-{token}.pickle"
    with open(path, "wb") as fh:
        pickle.dump(recipe, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return Shipment(token, str(path))


def _init_process() -> None:
    """Set-up of a pool process: one BLAS thread, a heap that keeps what it frees (:mod:`planner.runtime`),
    ended with its parent (Linux), Ctrl-C left to the parent.
    """
    from planner.runtime import keep_freed_memory, limit_blas_threads

    limit_blas_threads()
    keep_freed_memory()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: killed when the process that started it dies
            if os.getppid() == 1:  # the parent died before the line above
                os._exit(1)


class ProcessMap:
    """An :class:`Executor` over ``processes`` local processes (``concurrent.futures``, ``spawn`` context).

    The pool starts on the first map and lives until :meth:`close` (use it as a context manager); a map that
    is stopped (its ``poll`` raised) ends the pool's processes, and the next map starts a new pool.
    Shipments are files in a private temporary directory removed on close.
    """

    def __init__(self, processes: int) -> None:
        if processes < 1:
            raise ValueError("processes must be >= 1")
        self._processes = processes
        self._pool: cf.ProcessPoolExecutor | None = None
        self._dir: str | None = None

    @property
    def processes(self) -> int:
        """Number of worker processes."""
        return self._processes

    def __enter__(self) -> ProcessMap:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def ship(self, recipe: object) -> Shipment:
        """Write ``recipe`` for the pool's processes (see :class:`Executor`)."""
        if self._dir is None:
            self._dir = tempfile.mkdtemp(prefix="ergosar-ship-")
        return write_shipment(recipe, self._dir)

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=self._processes,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_process,
            )
        return self._pool

    def map(self, fn: Task, shipment: Shipment, items: Sequence[Any], poll: Poll | None = None) -> list[Any]:
        """See :class:`Executor`."""
        pool = self._ensure_pool()
        futures = [pool.submit(run_task, fn, shipment, item) for item in items]
        try:
            pending = set(futures)
            while pending:
                done, pending = cf.wait(pending, timeout=0.5, return_when=cf.FIRST_COMPLETED)
                finished = [f.result() for f in futures if f in done]
                if poll is not None:
                    poll(finished)
            return [f.result() for f in futures]
        except BaseException:
            self._kill()
            raise

    def _kill(self) -> None:
        """End the pool's processes now (work in flight is lost) and forget the pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(getattr(pool, "_processes", {}).values())  # CPython's ProcessPoolExecutor keeps them here
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)

    def pids(self) -> list[int]:
        """Pids of the pool's live processes (for tests and supervision)."""
        if self._pool is None:
            return []
        return [p.pid for p in getattr(self._pool, "_processes", {}).values() if p.is_alive() and p.pid is not None]

    def close(self) -> None:
        """End the pool (processes finish their task first) and remove the shipments."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
