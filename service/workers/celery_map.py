"""Distributed mode: a job's planning spread over the Celery workers (:class:`CeleryMap`).

A map puts its items in the broker's Redis (one key per item, their indices in a to-do list), then sends
a group of ``processes - 1`` helper tasks (``ergosar.map_help``). Every helper, and the job's own task
too, takes the next index off the to-do list, runs the item and stores its result; the job's task then
gathers the results of the items others took. The job's task never only waits on its group: with two
workers of concurrency 1 and two jobs at once, each job would otherwise hold a worker while its helpers
queue behind the other job, for good. Here a helper that starts late finds nothing to do and returns at
once, and a job whose helpers never start does all the work itself, at one worker's speed.

Each helper keeps a lease on the item it runs (a key that expires unless refreshed); the job's task runs
again any item whose helper's lease ran out without a result (the helper's worker died). A stopped map
(cancelled, or out of time) empties its to-do list: helpers end after their current item.

The state of the run (the problem) travels as a :class:`~planner.parallel.Shipment`: a file in the
artifact directory, which every worker shares in distributed mode.
"""

from __future__ import annotations

import contextlib
import logging
import pickle
import shutil
import threading
import time
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import redis
from celery import Celery, group

from planner.parallel import Poll, Shipment, Task, run_task, write_shipment
from service.settings import Settings

logger = logging.getLogger("ergosar.celery")

HELP_TASK = "ergosar.map_help"
KEY_TTL_S = 6 * 3600
"""Every key of a map expires after this long, whatever happens to its job."""
LEASE_S = 20.0
"""A helper's lease on its item: refreshed every third of it while the item runs."""


def _bytes(blob: object) -> bytes:
    """A Redis reply as bytes (the client is not asked to decode)."""
    assert isinstance(blob, bytes)
    return blob


def _keys(token: str) -> dict[str, str]:
    base = f"ergosar:map:{token}"
    return {"todo": f"{base}:todo", "done": f"{base}:done", "item": f"{base}:item:", "result": f"{base}:result:"}


def _take_and_run(client: redis.Redis, token: str, shipment: Shipment, who: str) -> int | None:
    """Take one index off the map's to-do list and run it (its lease refreshed meanwhile); None when empty."""
    keys = _keys(token)
    raw = client.lpop(keys["todo"])
    if raw is None:
        return None
    index = int(_bytes(raw))
    lease = f"{keys['item']}{index}:lease"
    client.set(lease, who, ex=int(LEASE_S))
    stop = threading.Event()

    def _refresh() -> None:
        while not stop.wait(LEASE_S / 3):
            with contextlib.suppress(Exception):
                client.expire(lease, int(LEASE_S))

    beat = threading.Thread(target=_refresh, name=f"map-lease-{index}", daemon=True)
    beat.start()
    try:
        blob = client.get(f"{keys['item']}{index}")
        if blob is None:  # the map was stopped and cleaned up
            return index
        fn, item = pickle.loads(_bytes(blob))  # written by a job of this deployment into its own broker
        result = run_task(fn, shipment, item)
        pipe = client.pipeline()
        pipe.set(f"{keys['result']}{index}", pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL), ex=KEY_TTL_S)
        pipe.rpush(keys["done"], index)
        pipe.expire(keys["done"], KEY_TTL_S)
        pipe.execute()
    finally:
        stop.set()
        beat.join(timeout=2)
        with contextlib.suppress(Exception):
            client.delete(lease)
    return index


def help_map(broker_url: str, token: str, shipment: Shipment) -> int:
    """The body of a helper task: run the map's items until its to-do list is empty; returns how many."""
    client = redis.Redis.from_url(broker_url)
    who = f"helper-{uuid.uuid4().hex[:8]}"
    n = 0
    try:
        while _take_and_run(client, token, shipment, who) is not None:
            n += 1
    finally:
        client.close()
    return n


class CeleryMap:
    """A :class:`planner.parallel.Executor` over the Celery workers (see the module docstring).

    Parameters
    ----------
    app
        The Celery app (its ``ergosar.map_help`` task registered, :func:`register_help_task`).
    settings
        ``broker_url`` (Redis: the items and results), ``data_dir`` (the shipments),
        ``plan_process_count`` (the job's task and its helpers).
    """

    def __init__(self, app: Celery, settings: Settings) -> None:
        assert settings.broker_url is not None
        self._app = app
        self._settings = settings
        self._client = redis.Redis.from_url(settings.broker_url)
        self._dir: Path | None = None

    @property
    def processes(self) -> int:
        """The job's task and its helpers."""
        return self._settings.plan_process_count

    def ship(self, recipe: object) -> Shipment:
        """Write ``recipe`` under the shared artifact directory (see :class:`~planner.parallel.Executor`)."""
        if self._dir is None:
            self._dir = Path(self._settings.data_dir) / "shipments" / uuid.uuid4().hex
            self._dir.mkdir(parents=True, exist_ok=True)
        return write_shipment(recipe, self._dir)

    def map(self, fn: Task, shipment: Shipment, items: Sequence[Any], poll: Poll | None = None) -> list[Any]:
        """See :class:`~planner.parallel.Executor`."""
        client = self._client
        token = uuid.uuid4().hex
        keys = _keys(token)
        n = len(items)
        pipe = client.pipeline()
        for i, item in enumerate(items):
            pipe.set(f"{keys['item']}{i}", pickle.dumps((fn, item), protocol=pickle.HIGHEST_PROTOCOL), ex=KEY_TTL_S)
        pipe.rpush(keys["todo"], *range(n))
        pipe.expire(keys["todo"], KEY_TTL_S)
        pipe.execute()
        helpers = min(self.processes - 1, n - 1)
        if helpers > 0:
            try:
                sig = self._app.signature(HELP_TASK, args=[token, shipment.token, shipment.path])
                group(sig.clone() for _ in range(helpers)).apply_async(queue=self._settings.celery_queue)
            except Exception:  # the broker refused: this task does it all
                logger.warning("could not send the map's helper tasks; running them here", exc_info=True)
        results: dict[int, Any] = {}
        reported: set[int] = set()
        try:
            while len(results) < n:
                took = _take_and_run(client, token, shipment, "owner")
                if took is None:  # nothing left to take: wait for the helpers' items
                    client.blpop([keys["done"]], timeout=0.5)
                    self._rerun_orphans(token, shipment, n, results)
                self._collect(token, n, results)
                if poll is not None:
                    fresh = [results[i] for i in sorted(results) if i not in reported]
                    reported.update(results)
                    poll(fresh)
            return [results[i] for i in range(n)]
        finally:
            self._cleanup(token, n)

    def _collect(self, token: str, n: int, results: dict[int, Any]) -> None:
        keys = _keys(token)
        missing = [i for i in range(n) if i not in results]
        if not missing:
            return
        blobs = self._client.mget([f"{keys['result']}{i}" for i in missing])
        for i, blob in zip(missing, blobs, strict=True):
            if blob is not None:
                results[i] = pickle.loads(_bytes(blob))

    def _rerun_orphans(self, token: str, shipment: Shipment, n: int, results: dict[int, Any]) -> None:
        """Run here the items taken by a helper whose lease expired without a result (its worker died)."""
        keys = _keys(token)
        self._collect(token, n, results)
        for i in range(n):
            if i in results or self._client.exists(f"{keys['item']}{i}:lease"):
                continue
            if self._client.get(f"{keys['result']}{i}") is not None:
                continue
            if self._client.lpos(keys["todo"], str(i)) is not None:
                continue
            logger.warning("map %s: item %d lost its helper; running it here", token[:8], i)
            blob = self._client.get(f"{keys['item']}{i}")
            if blob is None:
                continue
            fn, item = pickle.loads(_bytes(blob))
            results[i] = run_task(fn, shipment, item)

    def _cleanup(self, token: str, n: int) -> None:
        keys = _keys(token)
        with contextlib.suppress(Exception):
            self._client.delete(
                keys["todo"],
                keys["done"],
                *(f"{keys['item']}{i}" for i in range(n)),
                *(f"{keys['result']}{i}" for i in range(n)),
            )

    def close(self) -> None:
        """Remove the shipments and close the Redis connection."""
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
        self._client.close()


@contextlib.contextmanager
def celery_executor(app: Celery, settings: Settings) -> Iterator[CeleryMap | None]:
    """The executor of one job in distributed mode (None when ``plan_process_count`` is 1)."""
    if settings.plan_process_count <= 1 or not settings.broker_url:
        yield None
        return
    executor = CeleryMap(app, settings)
    try:
        yield executor
    finally:
        executor.close()


def register_help_task(app: Celery, settings: Settings) -> None:
    """Register ``ergosar.map_help`` on ``app``."""

    @app.task(name=HELP_TASK, ignore_result=True)  # type: ignore[untyped-decorator]  # Celery is untyped
    def map_help_task(token: str, shipment_token: str, shipment_path: str) -> int:
        t0 = time.perf_counter()
        assert settings.broker_url is not None
        n = help_map(settings.broker_url, token, Shipment(shipment_token, shipment_path))
        logger.info("map %s: %d items helped in %.1f s", token[:8], n, time.perf_counter() - t0)
        return n
