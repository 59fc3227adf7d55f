"""The job store: idempotency, claims and leases, heartbeats, the stale-job reaper, on SQLite and PostgreSQL."""

from __future__ import annotations

import hashlib
import json
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
import sqlalchemy as sa

from service.jobs.store import (
    ACCEPTED,
    DISMISSED,
    FAILED,
    RUNNING,
    SUCCESSFUL,
    IdempotencyConflictError,
    JobStore,
    jobs_table,
    request_hash,
)
from service.settings import Settings


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.distributed)])
def store(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[JobStore]:
    if request.param == "sqlite":
        s = JobStore(Settings(data_dir=tmp_path).sqlalchemy_url)
    else:
        url = request.getfixturevalue("pg_database")
        schema = f"t_{uuid.uuid4().hex[:10]}"
        s = JobStore(Settings(database_url=url).sqlalchemy_url, schema=schema)
    s.create_tables()
    yield s
    s.dispose()


def _age_heartbeat(store: JobStore, job_id: str, seconds: float) -> None:
    """Move a job's heartbeat into the past (as if its worker had died ``seconds`` ago)."""
    from datetime import timedelta

    from service.jobs.store import utcnow

    with store.engine.connect() as conn:
        conn.execute(
            jobs_table.update().where(jobs_table.c.id == job_id).values(heartbeat=utcnow() - timedelta(seconds=seconds))
        )


def test_create_and_idempotency(store: JobStore) -> None:
    a, created = store.create_job("sleep", {"seconds": 1}, owner="o", idempotency_key="k1")
    assert created and a.status == ACCEPTED
    b, created2 = store.create_job("sleep", {"seconds": 1}, owner="o", idempotency_key="k1")
    assert not created2 and b.id == a.id
    other, created3 = store.create_job("sleep", {"seconds": 1}, owner="someone-else", idempotency_key="k1")
    assert created3 and other.id != a.id  # keys are per owner
    with pytest.raises(IdempotencyConflictError):
        store.create_job("sleep", {"seconds": 2}, owner="o", idempotency_key="k1")


def test_inputs_round_trip_and_the_request_hash_ignores_key_order(store: JobStore) -> None:
    inputs = {"b": [1.5, -2, None, True], "a": {"y": "é ✓", "x": {"1": 1e-7, "2": 12345678901234567}}}
    job, _ = store.create_job("sleep", inputs, owner="o", idempotency_key="k-order")
    got = store.get_job(job.id, owner="o", with_results=True)
    assert got is not None and got.inputs == inputs
    reordered = {"a": {"x": {"2": 12345678901234567, "1": 1e-7}, "y": "é ✓"}, "b": [1.5, -2, None, True]}
    again, created = store.create_job("sleep", reordered, owner="o", idempotency_key="k-order")
    assert not created and again.id == job.id
    with pytest.raises(IdempotencyConflictError):
        store.create_job("sleep", {**inputs, "b": [1.5, -2, None, False]}, owner="o", idempotency_key="k-order")


def test_a_keyed_job_stores_the_inputs_it_hashed_and_the_digest_keeps_its_definition(store: JobStore) -> None:
    # the digest of jobs stored before the inputs were encoded once: sha256 of the canonical request document
    inputs = {"team": [{"name": "uav", "count": 2}], "damage": {"type": "FeatureCollection", "features": []}}
    document = json.dumps({"process": "sleep", "inputs": inputs}, sort_keys=True, separators=(",", ":"))
    assert request_hash("sleep", inputs) == hashlib.sha256(document.encode()).hexdigest()
    job, _ = store.create_job("sleep", inputs, owner="o", idempotency_key="k-digest")
    assert job.inputs == inputs and job.inputs is inputs  # the record keeps the caller's dict, not the text
    with store.engine.connect() as conn:
        row = conn.execute(
            sa.select(jobs_table.c.inputs, jobs_table.c.request_hash).where(jobs_table.c.id == job.id)
        ).one()
    assert row.inputs == inputs and row.request_hash == request_hash("sleep", inputs)


def test_concurrent_idempotent_creates_make_one_job(store: JobStore) -> None:
    ids: list[str] = []
    lock = threading.Lock()

    def _create() -> None:
        job, _ = store.create_job("sleep", {"seconds": 1}, owner="", idempotency_key="same")
        with lock:
            ids.append(job.id)

    threads = [threading.Thread(target=_create) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(ids)) == 1


def test_claim_is_exclusive_and_completion_needs_the_lease(store: JobStore) -> None:
    job, _ = store.create_job("sleep", {}, owner="")
    lease = store.claim(job.id, "w1", stale_after_s=5, max_attempts=3)
    assert lease is not None
    assert store.claim(job.id, "w2", stale_after_s=5, max_attempts=3) is None
    assert store.beat(job.id, lease, progress=40, message="half")
    assert not store.complete(job.id, "not-the-lease", {"x": 1})
    assert store.complete(job.id, lease, {"x": 1})
    assert not store.complete(job.id, lease, {"x": 2}), "a job completes once"
    done = store.get_job(job.id)
    assert done is not None and done.status == SUCCESSFUL and done.results == {"x": 1} and done.progress == 100


def test_stale_job_is_claimed_again_and_the_zombie_cannot_finish(store: JobStore) -> None:
    job, _ = store.create_job("sleep", {}, owner="")
    first = store.claim(job.id, "w1", stale_after_s=5, max_attempts=3)
    assert first is not None
    _age_heartbeat(store, job.id, 60)
    claimed = store.claim_next("w2", stale_after_s=5, max_attempts=3)
    assert claimed is not None and claimed[0] == job.id
    second = claimed[1]
    assert not store.beat(job.id, first), "the old worker lost its lease"
    assert not store.complete(job.id, first, {"by": "w1"})
    assert store.complete(job.id, second, {"by": "w2"})
    rec = store.get_job(job.id)
    assert rec is not None and rec.attempts == 2 and rec.results == {"by": "w2"}


def test_reaper_requeues_then_fails_after_max_attempts(store: JobStore) -> None:
    job, _ = store.create_job("sleep", {}, owner="")
    for attempt in range(1, 3):
        lease = store.claim(job.id, "w", stale_after_s=5, max_attempts=2)
        assert lease is not None, attempt
        _age_heartbeat(store, job.id, 60)
        requeued = store.reap_stale(stale_after_s=5, max_attempts=2)
        if attempt == 1:
            assert requeued == [job.id]
            rec = store.get_job(job.id)
            assert rec is not None and rec.status == ACCEPTED
    rec = store.get_job(job.id)
    assert rec is not None and rec.status == FAILED and rec.error is not None
    assert "interrupted" in rec.message


def test_dismiss_takes_the_lease_away(store: JobStore) -> None:
    job, _ = store.create_job("sleep", {}, owner="a")
    lease = store.claim(job.id, "w", stale_after_s=5, max_attempts=3)
    assert lease is not None
    assert store.dismiss(job.id, owner="b") is None, "another owner cannot see it"
    rec = store.dismiss(job.id, owner="a")
    assert rec is not None and rec.status == DISMISSED and rec.cancel_requested
    assert not store.beat(job.id, lease)
    assert not store.complete(job.id, lease, {})
    assert store.claim(job.id, "w2", stale_after_s=0, max_attempts=3) is None


def test_list_is_filtered_paged_and_newest_first(store: JobStore) -> None:
    ids = [store.create_job("sleep" if i % 2 else "plan-search", {"i": i}, owner="me")[0].id for i in range(5)]
    store.create_job("sleep", {}, owner="not-me")
    page, total = store.list_jobs(owner="me", limit=2)
    assert total == 5 and [j.id for j in page] == ids[::-1][:2]
    page2, _ = store.list_jobs(owner="me", limit=2, offset=2)
    assert [j.id for j in page2] == ids[::-1][2:4]
    sleeps, n = store.list_jobs(owner="me", process_ids=["sleep"])
    assert n == 2 and all(j.process_id == "sleep" for j in sleeps)
    lease = store.claim(ids[0], "w", stale_after_s=5, max_attempts=3)
    assert lease
    running, n = store.list_jobs(owner="me", statuses=[RUNNING])
    assert n == 1 and running[0].id == ids[0]


def test_postgres_url_is_rewritten_to_psycopg() -> None:
    s = Settings(database_url="postgresql://user@db.example/ergosar")
    assert s.sqlalchemy_url == "postgresql+psycopg://user@db.example/ergosar"
    assert sa.engine.make_url(s.sqlalchemy_url).get_driver_name() == "psycopg"
    assert Settings(database_url="postgres://u@h/d").sqlalchemy_url.startswith("postgresql+psycopg://")
    assert Settings(data_dir=Path("/x/y")).sqlalchemy_url == "sqlite:////x/y/ergosar.sqlite3"


def test_settings_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from service.settings import get_settings

    get_settings.cache_clear()
    monkeypatch.setenv("ERGOSAR_API_KEYS", "alpha, beta,")
    monkeypatch.setenv("ERGOSAR_WORKERS", "3")
    monkeypatch.setenv("ERGOSAR_BROKER_URL", "redis://127.0.0.1:6379/5")
    try:
        s = get_settings()
        assert [k.get_secret_value() for k in s.api_keys] == ["alpha", "beta"]
        assert s.worker_count == 3 and s.distributed and "alpha" not in repr(s)
        assert get_settings() is s
    finally:
        get_settings.cache_clear()


def test_no_job_counts_as_abandoned_right_after_the_database_was_lost(store: JobStore) -> None:
    """A heartbeat that failed while the database was down proves nothing: wait until it has been back a while."""
    job, _ = store.create_job("sleep", {}, owner="")
    assert store.claim(job.id, "w1", stale_after_s=5, max_attempts=3) is not None
    _age_heartbeat(store, job.id, 60)
    store._lost_at = time.monotonic()  # this process just lost its connection (as handle_error records it)
    assert store.claim_next("w2", stale_after_s=5, max_attempts=3) is None
    assert store.claim(job.id, "w2", stale_after_s=5, max_attempts=3) is None
    assert store.reap_stale(stale_after_s=5, max_attempts=3) == []
    store._lost_at -= 6  # back for longer than stale_after_s: the silence now means a dead worker
    assert store.reap_stale(stale_after_s=5, max_attempts=3) == [job.id]


def test_a_lost_connection_is_recorded(tmp_path: Path) -> None:
    store = JobStore("postgresql+psycopg://nobody@127.0.0.1:9/none")  # port 9 (discard): nothing listens
    try:
        before = time.monotonic()
        assert store.ping() is False
        assert store._lost_at >= before
    finally:
        store.dispose()


def test_undispatched_returns_each_waiting_job_once_per_period(store: JobStore) -> None:
    job, _ = store.create_job("sleep", {}, owner="")
    assert store.undispatched(older_than_s=60) == []
    _age_updated(store, job.id, 120)
    assert store.undispatched(older_than_s=60) == [job.id]
    assert store.undispatched(older_than_s=60) == [], "touched: not again before another period"
    assert store.oldest_accepted_age_s() >= 0


def _age_updated(store: JobStore, job_id: str, seconds: float) -> None:
    from datetime import timedelta

    from service.jobs.store import utcnow

    with store.engine.connect() as conn:
        conn.execute(
            jobs_table.update().where(jobs_table.c.id == job_id).values(updated=utcnow() - timedelta(seconds=seconds))
        )
