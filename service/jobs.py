"""The job function, the same in embedded and distributed mode.

:func:`run_job` claims a job in the store (one worker wins, with a lease), starts a heartbeat thread that
writes progress and notices when the lease is lost (the job was dismissed or taken over), runs the
process, and writes the results or a problem document, each write conditional on the lease. A job whose
worker dies is claimed again once its heartbeat is stale.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from service.artifacts import ArtifactStore
from service.errors import problem_for_exception
from service.settings import Settings
from service.store import JobRecord, JobStore

logger = logging.getLogger("ergosar.jobs")


class JobCancelledError(Exception):
    """The job was dismissed, taken over, or the worker is shutting down."""


def worker_name() -> str:
    """Return ``host:pid`` of this process (stored with a claimed job)."""
    return f"{socket.gethostname()}:{os.getpid()}"


class JobContext:
    """What a process sees while it runs: progress reporting and the cancel flag.

    Parameters
    ----------
    job
        The claimed job.
    lease
        The lease the claim returned.
    store, artifacts, settings
        Where to write.
    hard_stop
        When True, a job that ignores a dismissal for ``settings.cancel_grace_s`` ends this process
        (``os._exit``): only for dedicated worker processes, whose supervisor starts a new one.
    shutdown
        Set when the worker is asked to stop; the job then gives its claim back.
    """

    def __init__(
        self,
        job: JobRecord,
        lease: str,
        store: JobStore,
        artifacts: ArtifactStore,
        settings: Settings,
        *,
        hard_stop: bool = False,
        shutdown: threading.Event | None = None,
    ) -> None:
        self.job = job
        self.lease = lease
        self.store = store
        self.artifacts = artifacts
        self.settings = settings
        self.hard_stop = hard_stop
        self.shutdown = shutdown or threading.Event()
        self.lost = threading.Event()
        self._progress = 0
        self._message = "running"
        self._dirty = True
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._beat_loop, name=f"heartbeat-{job.id[:8]}", daemon=True)

    # -- used by processes ------------------------------------------------------------------------------
    @property
    def cancelled(self) -> bool:
        """True when the job should stop now."""
        return self.lost.is_set() or self.shutdown.is_set()

    def check(self) -> None:
        """Raise :class:`JobCancelledError` when the job should stop."""
        if self.cancelled:
            raise JobCancelledError("the job was dismissed or its worker is stopping")

    def progress(self, fraction: float, message: str | None = None) -> None:
        """Report progress (``fraction`` 0..1, never going back) and an optional message."""
        pct = max(0, min(99, int(round(100 * fraction))))
        with self._lock:
            if pct > self._progress:
                self._progress = pct
                self._dirty = True
            if message and message != self._message:
                self._message = message
                self._dirty = True
        self.check()

    def planner_callback(self, lo: float, hi: float, label: str = "planning") -> Callable[[Any], None]:
        """Return a planner callback mapping progress into ``[lo, hi]``; it raises StopIteration to cancel."""

        def _cb(p: Any) -> None:
            frac = float(getattr(p, "fraction", 0.0) or 0.0)
            stage = getattr(p, "stage", "") or ""
            metric = getattr(p, "metric", None)
            msg = f"{label}: {stage}" if stage else label
            if isinstance(metric, int | float):
                msg += f" (ergodic metric {metric:.4g})"
            try:
                self.progress(lo + (hi - lo) * min(max(frac, 0.0), 1.0), msg)
            except JobCancelledError as exc:
                raise StopIteration from exc

        return _cb

    # -- heartbeat --------------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the heartbeat thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the heartbeat thread."""
        self._done.set()
        self._thread.join(timeout=5)

    def _beat_loop(self) -> None:
        interval = self.settings.heartbeat_interval_s
        tick = min(0.25, interval)
        last = 0.0
        lost_at: float | None = None
        while not self._done.wait(tick):
            now = time.monotonic()
            if lost_at is not None:
                if self.hard_stop and now - lost_at > self.settings.cancel_grace_s:
                    logger.warning(
                        "job %s ignored its dismissal for %.1f s: ending the worker",
                        self.job.id,
                        now - lost_at,
                    )
                    os._exit(3)
                continue
            with self._lock:
                dirty = self._dirty
                progress, message = self._progress, self._message
                self._dirty = False
            if not dirty and now - last < interval:
                continue
            try:
                ok = self.store.beat(self.job.id, self.lease, progress=progress, message=message)
            except Exception:  # a database hiccup: try again on the next tick
                logger.warning("heartbeat of job %s failed", self.job.id, exc_info=True)
                with self._lock:
                    self._dirty = True
                continue
            last = now
            if not ok:
                logger.info("job %s: lease lost (dismissed or taken over); stopping", self.job.id)
                self.lost.set()
                lost_at = now


def run_job(
    job_id: str,
    settings: Settings,
    *,
    store: JobStore | None = None,
    lease: str | None = None,
    hard_stop: bool = False,
    shutdown: threading.Event | None = None,
) -> str | None:
    """Claim (unless ``lease`` is given) and run one job; return its final status, None if not claimed.

    Parameters
    ----------
    job_id
        The job to run.
    settings
        Service settings (database, artifact directory, heartbeat timings).
    store
        An open job store (one is created from the settings otherwise).
    lease
        A lease already obtained by :meth:`JobStore.claim_next`.
    hard_stop, shutdown
        See :class:`JobContext`.
    """
    from service.processes import get_process

    own_store = store is None
    store = store or JobStore(settings.sqlalchemy_url, schema=settings.database_schema)
    try:
        if lease is None:
            lease = store.claim(
                job_id,
                worker_name(),
                stale_after_s=settings.stale_after_s,
                max_attempts=settings.max_attempts,
            )
            if lease is None:
                logger.info("job %s is not runnable (done, dismissed or running elsewhere)", job_id)
                return None
        job = store.get_job(job_id)
        if job is None:  # pragma: no cover - deleted under our feet
            return None
        artifacts = ArtifactStore(settings.data_dir)
        ctx = JobContext(job, lease, store, artifacts, settings, hard_stop=hard_stop, shutdown=shutdown)
        ctx.start()
        try:
            process = get_process(job.process_id, settings)
            results = process.run(ctx, job.inputs)
            ctx.check()
        except (JobCancelledError, StopIteration):
            ctx.stop()
            if ctx.shutdown.is_set() and not ctx.lost.is_set():
                store.release(job_id, lease, message="the worker stopped; queued to run again")
                return "accepted"
            logger.info("job %s stopped after its dismissal", job_id)
            return "dismissed"
        except Exception as exc:
            ctx.stop()
            problem = problem_for_exception(exc)
            if problem.status >= 500:
                logger.error("job %s failed", job_id, exc_info=exc)
            else:
                logger.info("job %s failed: %s", job_id, problem.detail)
            store.fail(job_id, lease, problem.to_dict(f"/jobs/{job_id}"), message=problem.detail)
            return "failed"
        ctx.stop()
        message = str(results.pop("_message", "") or "done")
        if store.complete(job_id, lease, results, message=message):
            return "successful"
        logger.info("job %s finished but its lease was lost; result discarded", job_id)
        return None
    finally:
        if own_store:
            store.dispose()
