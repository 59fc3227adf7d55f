"""``ergosar serve``: the HTTP API (OGC API - Processes) with its embedded workers, or distributed."""

from __future__ import annotations

import argparse
import logging
import os
from typing import TYPE_CHECKING, Any

from ergosar.cli.options import Subparsers

if TYPE_CHECKING:
    from service.settings import Settings

LOG_LEVELS = ["critical", "error", "warning", "info", "debug"]


def register(sub: Subparsers) -> None:
    """Add the ``serve`` sub-command."""
    serve = sub.add_parser("serve", help="run the HTTP API (OGC API - Processes)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--log-level", default="info", choices=LOG_LEVELS)
    serve.add_argument(
        "--api-workers",
        type=int,
        default=None,
        help="HTTP server processes (default ERGOSAR_API_WORKERS, else one per core, at most 4, on Linux)",
    )
    serve.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the API until interrupted; returns 0."""
    import uvicorn

    from service.app import SERVER_OPTIONS, app_from_env
    from service.settings import get_settings

    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = get_settings()
    processes = args.api_workers or settings.api_worker_count
    common: dict[str, Any] = {"host": args.host, "port": args.port, "log_level": args.log_level}
    if processes == 1:
        uvicorn.run(app_from_env(), **SERVER_OPTIONS, **common)
        return 0
    return _serve_multiprocess(settings, processes, args.host, args.port, args.log_level)


def _serve_multiprocess(settings: Settings, processes: int, host: str, port: int, log_level: str) -> int:
    """Several API processes (one ``SO_REUSEPORT`` socket each on Linux, else uvicorn's ``--workers``).

    In embedded mode this process owns the one local worker pool. Returns the exit status.
    """
    import uvicorn

    from ergosar.cli.api_processes import port_in_use, reuse_port_supported, run_api_processes
    from service.app import SERVER_OPTIONS
    from service.jobs.artifacts import ArtifactStore
    from service.jobs.store import JobStore
    from service.workers.local import LocalDispatcher

    if port_in_use(host, port):
        logging.getLogger("ergosar.serve").error("%s:%d is already in use: stop the other server", host, port)
        return 1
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
        if reuse_port_supported():
            return run_api_processes(processes, host, port, log_level)
        app = "service.app:app_from_env"
        uvicorn.run(app, factory=True, workers=processes, host=host, port=port, log_level=log_level, **SERVER_OPTIONS)
        return 0
    finally:
        if pool is not None:
            pool.stop()
