"""``ergosar serve`` (the API with its embedded workers) and ``ergosar worker`` (a Celery worker)."""

from __future__ import annotations

import argparse
import logging
import os
import socket
import sys
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``serve`` and ``worker`` sub-commands."""
    serve = subparsers.add_parser("serve", help="run the HTTP API (OGC API - Processes)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    serve.add_argument(
        "--api-workers", type=int, default=None, help="HTTP server processes (default ERGOSAR_API_WORKERS, 1)"
    )
    serve.set_defaults(func=_serve)

    worker = subparsers.add_parser("worker", help="run a Celery worker (distributed mode, ERGOSAR_BROKER_URL)")
    worker.add_argument("--concurrency", type=int, default=None, help="job processes (default: ERGOSAR_WORKERS)")
    worker.add_argument("--hostname", default=None, help="Celery node name (default ergosar@<host>-<pid>)")
    worker.add_argument("--log-level", default="info")
    worker.set_defaults(func=_worker)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from service.app import create_app
    from service.settings import get_settings

    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = get_settings()
    processes = args.api_workers or settings.api_workers
    common: dict[str, Any] = {"host": args.host, "port": args.port, "log_level": args.log_level}
    if processes == 1:
        uvicorn.run(create_app(settings), timeout_graceful_shutdown=15, **common)
        return 0
    return _serve_multiprocess(settings, processes, common)


def _serve_multiprocess(settings: Any, processes: int, common: dict[str, Any]) -> int:
    """Several uvicorn processes; in embedded mode this process owns the one local worker pool."""
    import uvicorn

    from service.artifacts import ArtifactStore
    from service.dispatch import LocalDispatcher
    from service.store import JobStore

    pool = None
    if not settings.distributed:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        store = JobStore(settings.sqlalchemy_url, schema=settings.database_schema)
        store.create_tables()
        store.dispose()
        ArtifactStore(settings.data_dir).ensure()
        pool = LocalDispatcher(settings.model_copy(update={"idle_poll_s": min(settings.idle_poll_s, 0.25)}))
        pool.start()
        os.environ["ERGOSAR_EXTERNAL_POOL"] = "1"
    try:
        uvicorn.run("service.app:app_from_env", factory=True, workers=processes, **common)
    finally:
        if pool is not None:
            pool.stop()
    return 0


def _worker(args: argparse.Namespace) -> int:
    from service.celery_app import make_celery
    from service.dispatch import limit_blas_threads
    from service.settings import get_settings

    settings = get_settings()
    if not settings.broker_url:
        print("ergosar worker needs ERGOSAR_BROKER_URL (e.g. redis://127.0.0.1:6379/0)", file=sys.stderr)
        return 2
    limit_blas_threads()
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from service.local_worker import preload
    from service.store import JobStore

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


def main(argv: list[str] | None = None) -> int:
    """Run ``serve`` or ``worker`` without the rest of the ``ergosar`` command line."""
    parser = argparse.ArgumentParser(prog="ergosar")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
