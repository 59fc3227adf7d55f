"""Workers: the dispatch protocol, the embedded local pool, and Celery for the distributed mode."""

from __future__ import annotations

from service.jobs.store import JobStore
from service.settings import Settings
from service.workers.dispatch import Dispatcher, Mode
from service.workers.local import ExternalPoolDispatcher, LocalDispatcher

__all__ = ["Dispatcher", "Mode", "make_dispatcher"]


def make_dispatcher(settings: Settings, store: JobStore) -> Dispatcher:
    """Return the dispatcher for these settings (Celery when a broker URL is set)."""
    if settings.distributed:
        # imported only in distributed mode: an embedded API never loads Celery and its transports
        from service.workers.celery_app import CeleryDispatcher

        return CeleryDispatcher(settings, store)
    if settings.external_pool:
        return ExternalPoolDispatcher(settings)
    return LocalDispatcher(settings)
