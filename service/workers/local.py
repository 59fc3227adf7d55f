"""Embedded mode: a supervised pool of local worker processes fed from the job store.

:class:`LocalDispatcher` (in the API) starts ``python -m service.workers.local_worker INDEX`` per worker;
each runs :func:`main`: it claims the oldest runnable job from the store, runs it, and waits for more. Its stdin
is the wake-up pipe (any byte: look for work now; end of file: the API is gone, exit after the current
job). SIGTERM asks it to stop: a running job is handed back to the queue.
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

from planner.parallel import ProcessMap
from planner.runtime import keep_freed_memory, limit_blas_threads, single_thread_env
from service.settings import Settings
from service.workers.dispatch import Mode

logger = logging.getLogger("ergosar.dispatch")

SETTINGS_ENV = "ERGOSAR_WORKER_SETTINGS_JSON"


class LocalDispatcher:
    """A supervised pool of local worker processes (``python -m service.workers.local_worker``) fed from the store.

    The workers are plain subprocesses (not ``multiprocessing``), so embedding the app never re-imports the
    caller's main module. Each worker's stdin is its wake-up pipe: ``submit`` writes a byte to it, and an
    end of file tells the worker that the API is gone (it finishes its job, then exits).

    Parameters
    ----------
    settings
        Service settings; ``settings.worker_count`` processes are started.
    """

    mode: Mode = "embedded"

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._procs: list[subprocess.Popen[bytes]] = []
        self._stopping = threading.Event()
        self._supervisor: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def worker_count(self) -> int:
        """Number of worker processes."""
        return self.settings.worker_count

    def worker_pids(self) -> list[int]:
        """Return the pids of the live worker processes."""
        with self._lock:
            return [p.pid for p in self._procs if p.poll() is None]

    def _spawn(self, index: int) -> subprocess.Popen[bytes]:
        env = single_thread_env()
        env[SETTINGS_ENV] = self.settings.model_dump_json(exclude={"api_keys"})  # workers need no keys
        proc = subprocess.Popen(
            [sys.executable, "-m", "service.workers.local_worker", str(index)],
            stdin=subprocess.PIPE,
            env=env,
        )
        assert proc.stdin is not None
        os.set_blocking(proc.stdin.fileno(), False)
        return proc

    def start(self) -> None:
        """Start the worker processes and the supervisor thread."""
        with self._lock:
            self._procs = [self._spawn(i) for i in range(self.worker_count)]
        self._supervisor = threading.Thread(target=self._supervise, name="ergosar-supervisor", daemon=True)
        self._supervisor.start()

    def _supervise(self) -> None:
        while not self._stopping.wait(0.5):
            with self._lock:
                for i, p in enumerate(self._procs):
                    code = p.poll()
                    if code is not None and not self._stopping.is_set():
                        logger.warning("worker %d (pid %s) ended with code %s; starting another", i, p.pid, code)
                        self._close_pipe(p)
                        self._procs[i] = self._spawn(i)

    @staticmethod
    def _close_pipe(p: subprocess.Popen[bytes]) -> None:
        try:
            if p.stdin is not None:
                p.stdin.close()
        except OSError:
            pass

    def stop(self, timeout: float = 10.0) -> None:
        """Ask the workers to stop (SIGTERM: a running job is handed back to the queue), then end them."""
        self._stopping.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout=2)
        with self._lock:
            procs = list(self._procs)
        for p in procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + timeout
        for p in procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
            self._close_pipe(p)

    def submit(self, job_id: str) -> None:  # noqa: ARG002 - the Dispatcher protocol; every idle worker is woken
        """Wake the idle workers (the job is already in the store)."""
        with self._lock:
            procs = list(self._procs)
        for p in procs:
            try:
                if p.stdin is not None:
                    os.write(p.stdin.fileno(), b"\n")
            except (BlockingIOError, BrokenPipeError, OSError, ValueError):
                pass  # a full pipe already means "wake up"; a dead worker is restarted

    def healthy(self) -> bool:
        """True when at least one worker process is alive."""
        return bool(self.worker_pids())


class ExternalPoolDispatcher:
    """Embedded mode with several API processes: the local pool runs in the parent ``ergosar serve``.

    The workers find new jobs in the store on their own (they poll), so there is nothing to send.
    """

    mode: Mode = "embedded"

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._parent = os.getppid()
        """The supervising ``ergosar serve`` (in a container it is PID 1, so "parent is not 1" would not do)."""

    @property
    def worker_count(self) -> int:
        """Number of worker processes of the parent's pool."""
        return self.settings.worker_count

    def start(self) -> None:
        """Nothing to start: the parent owns the pool."""

    def stop(self) -> None:
        """Nothing to stop."""

    def submit(self, job_id: str) -> None:
        """Nothing to do: an idle worker finds the job within ``idle_poll_s``."""

    def healthy(self) -> bool:
        """True while the parent (the pool's supervisor) is alive: this process has not been re-parented."""
        return os.getppid() == self._parent


@contextlib.contextmanager
def job_executor(settings: Settings) -> Iterator[ProcessMap | None]:
    """The local processes one job's planning is spread over (``settings.plan_process_count``; none for 1).

    The pool's processes start on the job's first parallel step (``spawn``: a fresh interpreter each, about
    a second), run at the worker's priority, end with the job, and die with the worker if it is killed.
    """
    n = settings.plan_process_count
    if n <= 1:
        yield None
        return
    with ProcessMap(n) as executor:
        yield executor


def main(argv: list[str] | None = None) -> int:
    """Run the worker loop until SIGTERM or the API goes away."""
    args = sys.argv[1:] if argv is None else argv
    index = args[0] if args else "0"
    limit_blas_threads()
    keep_freed_memory()
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s worker-{index} %(levelname)s %(name)s: %(message)s")
    settings = Settings.model_validate_json(os.environ[SETTINGS_ENV])
    from service.workers.runtime import lower_priority, preload

    # the heavy imports first, at normal priority: on a busy machine a worker under SCHED_IDLE would take
    # many seconds to start, and the jobs waiting for it with it; the jobs then run at the low priority
    preload()
    lower_priority(settings.worker_nice, idle=settings.worker_idle)
    # the job machinery is imported here, in the worker process only: the API imports this module for
    # LocalDispatcher and does not need it
    from service.jobs.context import worker_name
    from service.jobs.run import run_job
    from service.jobs.store import JobStore

    shutdown = threading.Event()

    def _term(_sig: int, _frame: Any) -> None:
        shutdown.set()

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    store = JobStore(settings.sqlalchemy_url, schema=settings.database_schema)
    name = worker_name()
    stdin = sys.stdin.fileno()
    parent_alive = True
    while not shutdown.is_set():
        try:
            claimed = store.claim_next(name, stale_after_s=settings.stale_after_s, max_attempts=settings.max_attempts)
        except Exception:
            logger.warning("worker %s could not reach the job store", name, exc_info=True)
            claimed = None
        if claimed is not None:
            job_id, lease = claimed
            # the job's own pool of planning processes, ended with the job (none is left between jobs)
            with job_executor(settings) as executor:
                try:
                    run_job(
                        job_id,
                        settings,
                        store=store,
                        lease=lease,
                        hard_stop=True,
                        shutdown=shutdown,
                        executor=executor,
                    )
                except Exception:
                    logger.exception("job %s crashed the worker loop", job_id)
            continue
        if not parent_alive:
            break
        try:
            ready, _, _ = select.select([stdin], [], [], settings.idle_poll_s)
        except InterruptedError:  # pragma: no cover - PEP 475 retries
            continue
        if ready:
            data = os.read(stdin, 65536)
            if not data:
                parent_alive = False
    store.dispose()
    return 0
