"""The job function, the same in embedded and distributed mode.

:func:`run_job` claims a job in the store (one worker wins, with a lease), starts the heartbeat of its
:class:`~service.jobs.context.JobContext`, runs the process, and writes the results or a problem document,
each write conditional on the lease. A job whose worker dies is claimed again once its heartbeat is stale.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import sqlalchemy as sa

from planner.parallel import Executor, use_executor
from service.jobs.artifacts import ArtifactStore
from service.jobs.context import JobCancelledError, JobContext, worker_name
from service.jobs.store import JobStatus, JobStore
from service.problems import STORAGE_FULL, problem_for_exception
from service.processes import get_process
from service.settings import Settings

logger = logging.getLogger("ergosar.jobs")
T = TypeVar("T")


def _persist(write: Callable[[], T], job_id: str, retry_s: float) -> T:
    """Run a store call (the final write: complete, fail, release), retrying while the database is unreachable.

    The work is done and would be lost (the job rerun) if its outcome could not be written: while the
    database restarts, keep trying for ``retry_s`` seconds. Nobody takes the job over meanwhile, because the
    store judges no heartbeat stale until the database has been back for ``stale_after_s``.
    """
    deadline = time.monotonic() + retry_s
    delay = 0.2
    while True:
        try:
            return write()
        except (sa.exc.OperationalError, sa.exc.InterfaceError):
            if time.monotonic() >= deadline:
                raise
            logger.warning("job %s: the database is unreachable; writing its outcome again in %.1f s", job_id, delay)
            time.sleep(delay)
            delay = min(2 * delay, 2.0)


def run_job(
    job_id: str,
    settings: Settings,
    *,
    store: JobStore | None = None,
    lease: str | None = None,
    hard_stop: bool = False,
    shutdown: threading.Event | None = None,
    executor: Executor | None = None,
) -> JobStatus | None:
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
    executor
        Spreads the job's planning over processes (:mod:`planner.parallel`): the worker's local pool in
        embedded mode, a group of Celery tasks in distributed mode; None plans in this process.
    """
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
        job = _persist(lambda: store.get_job(job_id), job_id, settings.store_retry_s)
        if job is None:  # pragma: no cover - deleted under our feet
            return None
        artifacts = ArtifactStore(settings.data_dir)
        ctx = JobContext(job, lease, store, artifacts, settings, hard_stop=hard_stop, shutdown=shutdown)
        ctx.start()
        try:
            process = get_process(job.process_id, settings)
            with use_executor(executor):
                result = process.run(ctx, job.inputs)
            ctx.check()
        except (JobCancelledError, StopIteration):
            ctx.stop()
            if ctx.shutdown.is_set() and not ctx.lost.is_set():
                _persist(
                    lambda: store.release(job_id, lease, message="the worker stopped; queued to run again"),
                    job_id,
                    settings.store_retry_s,
                )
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
            if problem.type == STORAGE_FULL:  # what was written is partial: give the space back
                artifacts.delete_job(job_id)
            error = problem.to_dict(f"/jobs/{job_id}")
            _persist(lambda: store.fail(job_id, lease, error, message=problem.detail), job_id, settings.store_retry_s)
            return "failed"
        ctx.stop()
        results, message = result.stored(), result.message or "done"
        if _persist(lambda: store.complete(job_id, lease, results, message=message), job_id, settings.store_retry_s):
            return "successful"
        logger.info("job %s finished but its lease was lost; result discarded", job_id)
        return None
    finally:
        if own_store:
            store.dispose()
