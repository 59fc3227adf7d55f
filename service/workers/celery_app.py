"""The Celery application of distributed mode: one task, which calls the same job function as embedded mode,
and the helper task that spreads a job's planning over the workers (:mod:`service.workers.celery_map`).

:class:`CeleryDispatcher` sends the tasks (in the API) and reaps jobs whose worker stopped answering.
Tasks are acknowledged late and rejected (requeued) when their worker process is lost; a worker takes one
task at a time (prefetch 1). Delivery is at least once; :meth:`service.jobs.store.JobStore.claim` makes sure a
job runs to completion once.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from celery import Celery
from celery.signals import task_received, worker_process_init, worker_ready

from service.jobs.store import JobStore
from service.settings import Settings, get_settings
from service.workers.celery_map import celery_executor, register_help_task
from service.workers.dispatch import Mode

TASK_NAME = "ergosar.run_job"
logger = logging.getLogger("ergosar.celery")


def make_celery(settings: Settings) -> Celery:
    """Return a Celery app for ``settings.broker_url`` with the ``ergosar.run_job`` task registered."""
    app = Celery("ergosar", broker=settings.broker_url, set_as_current=False)
    app.conf.update(
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_serializer="json",
        accept_content=["json"],
        task_ignore_result=True,
        task_default_queue=settings.celery_queue,
        broker_connection_retry_on_startup=True,
        # a lost message (the broker restarted without its data) is sent again from the store: see the reaper
        broker_transport_options={"visibility_timeout": 6 * 3600, "socket_connect_timeout": 3},
        # a broker that is down must not hold a submission: the job is stored, the reaper sends it later
        task_publish_retry_policy={"max_retries": 2, "interval_start": 0, "interval_step": 0.5, "interval_max": 1},
        # a running job goes on while the broker restarts (its outcome is in the store, not in the broker)
        worker_cancel_long_running_tasks_on_connection_loss=False,
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        task_send_sent_event=False,
        worker_enable_remote_control=False,
    )

    @worker_process_init.connect(weak=False, dispatch_uid="ergosar-lower-priority")  # type: ignore[untyped-decorator]  # Celery is untyped
    def _lower_priority(**_: Any) -> None:
        # each prefork child that runs jobs; the parent (broker connection, supervision) keeps its priority
        from service.workers.runtime import lower_priority

        lower_priority(settings.worker_nice, idle=settings.worker_idle)

    watchdog = ConsumerWatchdog(settings)

    @worker_ready.connect(weak=False, dispatch_uid="ergosar-watchdog-start")  # type: ignore[untyped-decorator]  # Celery is untyped
    def _start_watchdog(**_: Any) -> None:
        watchdog.start()

    @task_received.connect(weak=False, dispatch_uid="ergosar-watchdog-received")  # type: ignore[untyped-decorator]  # Celery is untyped
    def _received(**_: Any) -> None:
        watchdog.received()

    @app.task(name=TASK_NAME, ignore_result=True)  # type: ignore[untyped-decorator]  # Celery is untyped
    def run_job_task(job_id: str) -> str | None:
        # imported when a task runs: the API builds this app only to send tasks
        from service.jobs.run import run_job

        worker_settings = get_settings()
        # the job's planning spread over the workers: a group of helper tasks (service.workers.celery_map)
        with celery_executor(app, worker_settings) as executor:
            return run_job(job_id, worker_settings, hard_stop=True, executor=executor)

    register_help_task(app, settings)
    return app


def _children() -> set[int]:
    """The pids of this process's children (Linux ``/proc``), i.e. the worker's job processes."""
    pids: set[int] = set()
    for task in Path("/proc/self/task").glob("*"):
        try:
            pids.update(int(p) for p in (task / "children").read_text().split())
        except OSError:
            continue
    return pids


class ConsumerWatchdog:
    """Restart this Celery worker when its broker consumer is stuck (in the worker's main process).

    After the broker restarts, Celery 5's consumer sometimes reconnects but never takes a task again (a
    known bug of the Redis transport: the worker looks alive and is idle for good). The store tells: if
    this worker has received no task for ``worker_stuck_after_s`` while none of its job processes runs a
    job and jobs have waited in the store for that long, the worker ends its idle job processes and
    replaces itself with a fresh one (``exec`` of the same command line).

    The API sends lost messages again after ``redispatch_after_s``, so ``worker_stuck_after_s`` must be
    longer than that.
    """

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._last = time.monotonic()
        self._thread: threading.Thread | None = None

    def received(self) -> None:
        """A task arrived: the consumer works."""
        self._last = time.monotonic()

    def start(self) -> None:
        """Start the watchdog thread (once, when the worker is ready)."""
        if self._thread is None and self.settings.worker_stuck_after_s > 0:
            self._last = time.monotonic()
            self._thread = threading.Thread(target=self._loop, name="ergosar-watchdog", daemon=True)
            self._thread.start()

    def stuck(self, store: JobStore) -> bool:
        """True when the consumer is idle, no job process of this worker runs a job, and jobs wait."""
        limit = self.settings.worker_stuck_after_s
        if time.monotonic() - self._last < limit:
            return False
        if store.oldest_accepted_age_s() < limit:
            return False
        host, mine = socket.gethostname(), _children()
        running, _ = store.list_jobs(statuses=["running"], limit=1000)
        for job in running:
            if job.worker and job.worker.rsplit(":", 1)[0] == host and int(job.worker.rsplit(":", 1)[1]) in mine:
                return False
        return True

    def _loop(self) -> None:
        store = JobStore(self.settings.sqlalchemy_url, schema=self.settings.database_schema)
        period = max(1.0, min(10.0, self.settings.worker_stuck_after_s / 4))
        while True:
            time.sleep(period)
            try:
                if not self.stuck(store):
                    continue
            except Exception:  # the database is down: nothing to judge by
                continue
            logger.error(
                "this worker received no task for %.0f s while jobs wait: its broker consumer is stuck; "
                "starting a fresh worker",
                time.monotonic() - self._last,
            )
            for pid in _children():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            logging.shutdown()
            os.execv(sys.executable, sys.orig_argv)


class CeleryDispatcher:
    """Send jobs to ``ergosar worker`` processes through Celery; reap stale jobs.

    Parameters
    ----------
    settings
        Service settings; ``broker_url`` must be set.
    store
        The API's job store (the reaper uses it).
    """

    mode: Mode = "distributed"

    def __init__(self, settings: Settings, store: JobStore) -> None:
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
        try:
            pending = self.store.pending_job_ids()
        except Exception:  # the database is down: the reaper sends them once it is back
            logger.warning("could not list the accepted jobs to send them again", exc_info=True)
            pending = []
        for job_id in pending:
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
                lost = self.store.undispatched(older_than_s=self.settings.redispatch_after_s)
                if lost:
                    logger.warning(
                        "%d accepted jobs waited %.0f s: sending them again",
                        len(lost),
                        self.settings.redispatch_after_s,
                    )
                for job_id in lost:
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
        """Send the job as a Celery task; with the broker down, log it and leave it to the reaper.

        The job is already stored (accepted), so the submission succeeds: the reaper sends every accepted
        job that waited ``redispatch_after_s`` again.
        """
        try:
            self.app.send_task(TASK_NAME, args=[job_id], queue=self.settings.celery_queue)
        except Exception:
            logger.warning("job %s: the broker is unreachable; it will be sent again later", job_id, exc_info=True)

    def healthy(self) -> bool:
        """True when the broker answers."""
        try:
            with self.app.connection_for_write() as conn:
                conn.ensure_connection(max_retries=1, timeout=2)
            return True
        except Exception:
            return False
