"""The Celery application of distributed mode: one task, which calls the same job function as embedded mode.

Tasks are acknowledged late and rejected (requeued) when their worker process is lost; a worker takes one
task at a time (prefetch 1). Delivery is at least once; :meth:`service.store.JobStore.claim` makes sure a
job runs to completion once.
"""

from __future__ import annotations

import logging
from typing import Any

from celery import Celery

from service.settings import Settings, get_settings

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
        broker_transport_options={"visibility_timeout": 6 * 3600},
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        task_send_sent_event=False,
        worker_enable_remote_control=False,
    )

    @app.task(name=TASK_NAME, bind=True, ignore_result=True)
    def run_job_task(self: Any, job_id: str) -> str | None:
        from service.jobs import run_job

        return run_job(job_id, get_settings(), hard_stop=True)

    return app
