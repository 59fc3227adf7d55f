"""Process set-up of a worker: lower CPU priority, heavy layers imported once, GDAL configured."""

from __future__ import annotations

import logging
import os

logger = logging.getLogger("ergosar.worker")


def lower_priority(increment: int) -> None:
    """Run this process at a lower CPU priority (planning yields to the API's requests)."""
    if increment > 0:
        try:
            os.nice(increment)
        except OSError:  # pragma: no cover - not permitted
            logger.warning("could not lower the worker's priority")


def preload() -> None:
    """Configure GDAL and import the heavy layers once, before the first job (and any heartbeat thread)."""
    import geo
    import planner  # noqa: F401

    geo.configure_gdal()
