"""One embedded-mode worker process: ``python -m service.local_worker INDEX`` (started by the API).

It claims the oldest runnable job from the store, runs it, and waits for more. Its stdin is the wake-up
pipe (any byte: look for work now; end of file: the API is gone, exit after the current job). SIGTERM
asks it to stop: a running job is handed back to the queue.
"""

from __future__ import annotations

import logging
import os
import select
import signal
import sys
import threading
from typing import Any

from service.dispatch import BLAS_ENV, SETTINGS_ENV
from service.settings import Settings

logger = logging.getLogger("ergosar.worker")


def lower_priority(increment: int) -> None:
    """Run this process at a lower CPU priority (planning yields to the API's requests)."""
    if increment > 0:
        try:
            os.nice(increment)
        except OSError:  # pragma: no cover - not permitted
            logger.warning("could not lower the worker's priority")


def preload() -> None:
    """Import the heavy layers once, before the first job (and before any heartbeat thread exists)."""
    try:
        import geo  # noqa: F401
        import planner  # noqa: F401
    except ImportError:  # pragma: no cover - a layer is missing: jobs that need it fail with a problem
        logger.warning("geo or planner cannot be imported", exc_info=True)


def main(argv: list[str] | None = None) -> int:
    """Run the worker loop until SIGTERM or the API goes away."""
    args = sys.argv[1:] if argv is None else argv
    index = args[0] if args else "0"
    for name in BLAS_ENV:
        os.environ[name] = "1"
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s worker-{index} %(levelname)s %(name)s: %(message)s")
    settings = Settings.model_validate_json(os.environ[SETTINGS_ENV])
    lower_priority(settings.worker_nice)
    preload()
    from service.jobs import run_job, worker_name
    from service.store import JobStore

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
            try:
                run_job(job_id, settings, store=store, lease=lease, hard_stop=True, shutdown=shutdown)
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


if __name__ == "__main__":
    sys.exit(main())
