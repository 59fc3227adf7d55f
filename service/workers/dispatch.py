"""Dispatch: how accepted jobs reach a worker, behind one protocol for the API.

Embedded mode (:class:`~service.workers.local.LocalDispatcher`): a pool of worker processes started with
the app (one per core, one BLAS thread each) that take their work from the job store itself, so the queue
is the database: nothing is lost when the API dies, a job whose worker was killed is claimed again once
its heartbeat is stale, and a supervisor thread replaces dead workers.

Distributed mode (:class:`~service.workers.celery_app.CeleryDispatcher`): jobs are sent as Celery tasks
(acks late, rejected on worker loss) to ``ergosar worker`` processes; a reaper thread in the API puts
jobs with a stale heartbeat back. In both modes the job function is :func:`service.jobs.run.run_job`.
:func:`service.workers.make_dispatcher` picks one from the settings.
"""

from __future__ import annotations

from typing import Literal, Protocol

Mode = Literal["embedded", "distributed"]


class Dispatcher(Protocol):
    """What the API needs from a dispatcher."""

    mode: Mode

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
