"""``ergosar worker``: a Celery worker of the distributed mode (``ERGOSAR_BROKER_URL``), on any machine."""

from __future__ import annotations

import argparse
import logging
import os
import socket

from ergosar.cli.options import Subparsers, fail


def register(sub: Subparsers) -> None:
    """Add the ``worker`` sub-command."""
    worker = sub.add_parser("worker", help="run a Celery worker (distributed mode, ERGOSAR_BROKER_URL)")
    worker.add_argument("--concurrency", type=int, default=None, help="job processes (default: ERGOSAR_WORKERS)")
    worker.add_argument("--hostname", default=None, help="Celery node name (default ergosar@<host>-<pid>)")
    worker.add_argument("--log-level", default="info")
    worker.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the worker until it is stopped; returns 0, or 2 without a broker URL."""
    from planner.runtime import keep_freed_memory, limit_blas_threads
    from service.settings import get_settings

    settings = get_settings()
    if not settings.broker_url:
        return fail("worker", "needs ERGOSAR_BROKER_URL (e.g. redis://127.0.0.1:6379/0)")
    limit_blas_threads()
    keep_freed_memory()  # the job processes are forked from here and inherit it
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from service.jobs.store import JobStore
    from service.workers.celery_app import make_celery
    from service.workers.runtime import preload

    preload()
    JobStore(settings.sqlalchemy_url, schema=settings.database_schema).create_tables()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    app = make_celery(settings)
    concurrency = args.concurrency or settings.worker_count
    hostname = args.hostname or f"ergosar@{socket.gethostname()}-{os.getpid()}"
    app.worker_main(
        [
            "worker",
            f"--loglevel={args.log_level.upper()}",
            f"--concurrency={concurrency}",
            f"--hostname={hostname}",
            "-Q",
            settings.celery_queue,
            "--without-gossip",
            "--without-mingle",
            "--without-heartbeat",
        ]
    )
    return 0
