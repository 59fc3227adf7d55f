"""Dispatch: how accepted jobs reach a worker.

Embedded mode (:class:`LocalDispatcher`): a pool of worker processes started with the app (one per core,
one BLAS thread each). The workers take their work from the job store itself (claim the oldest runnable
job), so the queue is the database: nothing is lost when the API dies, a job whose worker was killed is
claimed again once its heartbeat is stale, and a supervisor thread replaces dead workers. ``submit`` only
wakes an idle worker.

Distributed mode (:class:`CeleryDispatcher`): jobs are sent as Celery tasks (acks late, rejected on worker
loss) to ``ergosar worker`` processes; a reaper thread in the API puts jobs with a stale heartbeat back.
In both modes the job function is :func:`service.jobs.run_job`.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from typing import Any, Protocol

from service.settings import Settings

logger = logging.getLogger("ergosar.dispatch")

BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def limit_blas_threads() -> None:
    """Ask every BLAS / OpenMP runtime loaded later in this process for one thread."""
    for name in BLAS_ENV:
        os.environ[name] = "1"


class Dispatcher(Protocol):
    """What the API needs from a dispatcher."""

    mode: str

    def start(self) -> None:
        """Start workers or connections."""

    def stop(self) -> None:
        """Stop them."""

    def submit(self, job_id: str) -> None:
        """Make sure the job will run (at least once)."""

    def healthy(self) -> bool:
        """True when jobs can be run."""

    @property
    def worker_count(self) -> int:
        """Number of workers (local) or the configured concurrency hint."""


# -- embedded mode ----------------------------------------------------------------------------------------

SETTINGS_ENV = "ERGOSAR_WORKER_SETTINGS_JSON"


class LocalDispatcher:
    """A supervised pool of local worker processes (``python -m service.local_worker``) fed from the store.

    The workers are plain subprocesses (not ``multiprocessing``), so embedding the app never re-imports the
    caller's main module. Each worker's stdin is its wake-up pipe: ``submit`` writes a byte to it, and an
    end of file tells the worker that the API is gone (it finishes its job, then exits).

    Parameters
    ----------
    settings
        Service settings; ``settings.worker_count`` processes are started.
    """

    mode = "embedded"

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
        env = dict(os.environ)
        env.update({k: "1" for k in BLAS_ENV})
        env[SETTINGS_ENV] = self.settings.model_dump_json()
        proc = subprocess.Popen(
            [sys.executable, "-m", "service.local_worker", str(index)],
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

    def submit(self, job_id: str) -> None:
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


# -- distributed mode -------------------------------------------------------------------------------------


class CeleryDispatcher:
    """Send jobs to ``ergosar worker`` processes through Celery; reap stale jobs.

    Parameters
    ----------
    settings
        Service settings; ``broker_url`` must be set.
    store
        The API's job store (the reaper uses it).
    """

    mode = "distributed"

    def __init__(self, settings: Settings, store: Any) -> None:
        from service.celery_app import make_celery

        self.settings = settings
        self.store = store
        self.app = make_celery(settings)
        self._stopping = threading.Event()
        self._reaper: threading.Thread | None = None

    @property
    def worker_count(self) -> int:
        """The configured worker count hint (workers run elsewhere)."""
        return self.settings.worker_count

    def start(self) -> None:
        """Send again every job still accepted (duplicates are harmless) and start the reaper."""
        for job_id in self.store.pending_job_ids():
            self.submit(job_id)
        self._reaper = threading.Thread(target=self._reap_loop, name="ergosar-reaper", daemon=True)
        self._reaper.start()

    def _reap_loop(self) -> None:
        while not self._stopping.wait(self.settings.reaper_interval_s):
            try:
                ids = self.store.reap_stale(
                    stale_after_s=self.settings.stale_after_s, max_attempts=self.settings.max_attempts
                )
                for job_id in ids:
                    logger.warning("job %s: its worker stopped answering; sending it again", job_id)
                    self.submit(job_id)
            except Exception:
                logger.warning("reaper pass failed", exc_info=True)

    def stop(self) -> None:
        """Stop the reaper and close broker connections."""
        self._stopping.set()
        if self._reaper is not None:
            self._reaper.join(timeout=5)
        self.app.close()

    def submit(self, job_id: str) -> None:
        """Send the job as a Celery task."""
        from service.celery_app import TASK_NAME

        self.app.send_task(TASK_NAME, args=[job_id], queue=self.settings.celery_queue)

    def healthy(self) -> bool:
        """True when the broker answers."""
        try:
            with self.app.connection_for_write() as conn:
                conn.ensure_connection(max_retries=1, timeout=2)
            return True
        except Exception:
            return False


class ExternalPoolDispatcher:
    """Embedded mode with several API processes: the local pool runs in the parent ``ergosar serve``.

    The workers find new jobs in the store on their own (they poll), so there is nothing to send.
    """

    mode = "embedded"

    def __init__(self, settings: Settings) -> None:
        self.settings = settings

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
        """True while the parent (the pool's supervisor) is alive."""
        return os.getppid() != 1


def make_dispatcher(settings: Settings, store: Any) -> Dispatcher:
    """Return the dispatcher for these settings (Celery when a broker URL is set)."""
    if settings.distributed:
        return CeleryDispatcher(settings, store)
    if settings.external_pool:
        return ExternalPoolDispatcher(settings)
    return LocalDispatcher(settings)
