"""Service settings, read from the environment (prefix ``ERGOSAR_``) by pydantic-settings.

Nothing here reads the environment at import time: :func:`get_settings` builds the settings on first use
and caches them; tests build :class:`Settings` objects directly and hand them to ``create_app``.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

AUTO_API_WORKERS_MAX = 4
"""Most HTTP server processes ``ergosar serve`` starts by itself: one per usable core up to this (~160 MB each)."""


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity on Linux, else the machine's count), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    """Everything the API, the workers and the job function need to know.

    Environment variables are the field names upper-cased with the prefix ``ERGOSAR_``
    (``ERGOSAR_DATABASE_URL``, ``ERGOSAR_BROKER_URL``, ``ERGOSAR_DATA_DIR``, ``ERGOSAR_API_KEYS`` ...).
    """

    model_config = SettingsConfigDict(env_prefix="ERGOSAR_", extra="ignore")

    data_dir: Path = Field(default=Path(".ergosar"), description="artifact store root; the default SQLite file")
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; a plain postgresql:// URL uses psycopg 3; default SQLite"
    )
    database_schema: str | None = Field(
        default=None, description="PostgreSQL schema holding the tables (created if missing); default public"
    )
    broker_url: str | None = Field(default=None, description="redis://... to dispatch through Celery")
    celery_queue: str = Field(default="ergosar", min_length=1, description="Celery queue the jobs go to")
    workers: int | None = Field(default=None, ge=1, le=256, description="local worker processes; default cores")
    api_workers: int | None = Field(
        default=None,
        ge=1,
        le=64,
        description="HTTP server processes of `ergosar serve`; default one per usable core, at most "
        f"{AUTO_API_WORKERS_MAX} (Linux; 1 elsewhere)",
    )
    execution_threads: int = Field(
        default=2,
        ge=1,
        le=64,
        description="threads of an API process that check and store job submissions at once (CPU-bound work: "
        "more threads than cores only make every submission wait longer for the interpreter lock)",
    )
    external_pool: bool = Field(
        default=False, description="internal: the local workers belong to the parent `ergosar serve` process"
    )
    worker_nice: int = Field(
        default=10, ge=0, le=19, description="niceness of job processes: the API stays responsive under load"
    )
    worker_idle: bool = Field(
        default=True, description="job processes run under SCHED_IDLE (Linux): only on cores the API leaves idle"
    )
    max_upload_bytes: int = Field(default=2 * 1024**3, ge=1, description="largest accepted raster upload")
    max_request_bytes: int = Field(
        default=64 * 1024**2, ge=1024, description="largest JSON request body (inline damage included)"
    )
    raster_max_pixels: int | None = Field(
        default=None, ge=1, description="width x height budget of an uploaded raster; default geo's (2e9)"
    )
    api_keys: Annotated[list[SecretStr], NoDecode] = Field(
        default_factory=list,
        description="comma-separated API keys; empty = no authentication (kept secret: never in a repr or log)",
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="comma-separated origins browsers may call the API from ('*' for any); empty = CORS off",
    )
    heartbeat_interval_s: float = Field(default=1.0, gt=0, description="how often a running job beats")
    stale_after_s: float = Field(default=15.0, gt=0, description="a running job silent this long is rerun")
    max_attempts: int = Field(default=3, ge=1, description="runs of one job before it is failed")
    cancel_grace_s: float = Field(default=3.0, gt=0, description="a dismissed job that ignores the flag is killed")
    reaper_interval_s: float = Field(default=2.0, gt=0, description="how often the API looks for stale jobs")
    redispatch_after_s: float = Field(
        default=60.0, gt=0, description="distributed: an accepted job untouched this long is sent to the broker again"
    )
    worker_stuck_after_s: float = Field(
        default=120.0,
        ge=0,
        description="distributed: a worker idle this long while jobs wait restarts itself (0 = never)",
    )
    store_retry_s: float = Field(
        default=300.0,
        ge=0,
        description="how long a finished job retries writing its outcome while the database is down",
    )
    max_job_seconds: float = Field(
        default=1800.0,
        gt=0,
        description="bound on a job's wall time (s): a job estimated to take longer is refused at submit (422), "
        "and every job runs under this time budget (or its options.time_budget_s, when smaller)",
    )
    idle_poll_s: float = Field(default=1.0, gt=0, description="local workers look for work at least this often")
    plan_processes: int | None = Field(
        default=None,
        ge=1,
        le=256,
        description="processes one job's planning is spread over (screening, successive halving): local "
        "processes of the worker in embedded mode, Celery tasks in distributed mode; default: the worker count",
    )
    enable_test_processes: bool = Field(default=False, description="expose the internal 'sleep' process")

    @field_validator("api_keys", "cors_origins", mode="before")
    @classmethod
    def _split_keys(cls, value: object) -> object:
        if isinstance(value, str):
            return [k.strip() for k in value.split(",") if k.strip()]
        return value

    @property
    def worker_count(self) -> int:
        """Number of local worker processes: the setting, else the number of usable cores."""
        return self.workers if self.workers is not None else usable_cores()

    @property
    def plan_process_count(self) -> int:
        """Processes one job's planning is spread over: the setting, else :attr:`worker_count`.

        A job alone on the machine then uses every worker's core; jobs side by side share the cores (the
        extra processes run at the workers' low priority and end with the job).
        """
        return self.plan_processes if self.plan_processes is not None else self.worker_count

    @property
    def api_worker_count(self) -> int:
        """Number of HTTP server processes of ``ergosar serve``: the setting, else one per usable core, at most
        :data:`AUTO_API_WORKERS_MAX`, on Linux (where each gets its own ``SO_REUSEPORT`` socket), and 1 elsewhere.

        One process checks submissions on one core: 32 clients submitting at once queue behind each other
        for the ~5 ms each takes, while a process per core serves them side by side (``make bench-service``).
        """
        if self.api_workers is not None:
            return self.api_workers
        if not sys.platform.startswith("linux"):
            return 1
        return min(AUTO_API_WORKERS_MAX, usable_cores())

    @property
    def sqlalchemy_url(self) -> str:
        """The database URL SQLAlchemy gets: SQLite in ``data_dir`` by default, psycopg 3 for PostgreSQL."""
        if not self.database_url:
            return f"sqlite:///{(self.data_dir / 'ergosar.sqlite3').resolve()}"
        url = self.database_url
        for prefix in ("postgresql://", "postgres://", "postgresql+psycopg2://"):
            if url.startswith(prefix):
                return "postgresql+psycopg://" + url[len(prefix) :]
        return url

    @property
    def distributed(self) -> bool:
        """True when jobs go through Celery (a broker URL is set)."""
        return bool(self.broker_url)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Return the process-wide settings, read from the environment on first call."""
    return Settings()
