"""Service benchmark: latency under load, throughput against workers, no job lost.

Starts ``ergosar serve`` (embedded mode: SQLite and the local worker pool) on a free loopback port with a
fresh data directory, uploads the real Atlanta satellite chip and submits ``plan-search`` jobs with its
real building-footprint file (43 polygons, legacy ``crs`` member) inline as the damage input.

1. Throughput: for each worker count, ``--jobs`` standard jobs; jobs completed per minute.
2. Load, for each count of API processes (``--api-workers``): ``--clients`` concurrent clients submit
   ``--submissions`` jobs (submission latency), then poll job status for ``--poll-seconds`` while the
   workers are busy planning (polling latency). Flat out, the clients are wrk's connections (a C load
   generator, one thread: it takes a few percent of a core, where Python clients took most of the one
   the API needed); paced, they are Python httpx clients, each at its own fixed interval.
3. Nothing lost: every submitted job must reach a final state and be listed exactly once.

Usage: ``python benchmarks/bench_service.py --out bench-results/service.md`` (prints the markdown table).
Needs ``wrk`` on the PATH (Debian's package; ``make bench-service`` installs it).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from service.settings import Settings

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import write_section  # noqa: E402

POLL_TARGET_MS = 50.0
SUBMIT_TARGET_MS = 300.0
ATLANTA = REPO.parent / "shared" / "data" / "real" / "atlanta"
RASTER = ATLANTA / "panchromatic.tif"
DAMAGE = ATLANTA / "buildings.geojson"
TERMINAL = {"successful", "failed", "dismissed"}
WRK_SCRIPTS = Path(__file__).resolve().parent / "wrk"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


PG_ADMIN_URL = os.environ.get("ERGOSAR_BENCH_PG_URL", "postgresql://postgres@127.0.0.1:5432/test")
REDIS_URL = os.environ.get("ERGOSAR_BENCH_REDIS_URL", "redis://127.0.0.1:6379/12")


class Server:
    """``ergosar serve`` on a free port; in distributed mode also ``workers`` x ``ergosar worker`` (one job each)
    on a fresh PostgreSQL database and a fresh Celery queue."""

    def __init__(self, workers: int, data_dir: Path, mode: str = "embedded", api_workers: int = 1) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.mode = mode
        self.database: str | None = None
        self.queue: str | None = None
        env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOSAR_")}
        env.update(
            ERGOSAR_DATA_DIR=str(data_dir),
            ERGOSAR_WORKERS=str(workers),
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
        )
        if mode == "distributed":
            import psycopg

            self.database = f"ergosar_bench_{uuid.uuid4().hex[:10]}"
            with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
                conn.execute(f'CREATE DATABASE "{self.database}"')
            env.update(
                ERGOSAR_DATABASE_URL=PG_ADMIN_URL.rsplit("/", 1)[0] + "/" + self.database,
                ERGOSAR_BROKER_URL=REDIS_URL,
                ERGOSAR_CELERY_QUEUE=f"ergosar-bench-{uuid.uuid4().hex[:8]}",
            )
            self.queue = env["ERGOSAR_CELERY_QUEUE"]
        data_dir.mkdir(parents=True, exist_ok=True)
        self.log = (data_dir.parent / f"{mode}-{workers}-{self.port}.log").open("ab")
        self.scratch = data_dir.parent / f"scratch-{self.port}"  # the load generator's files
        self.scratch.mkdir()
        self.procs: list[subprocess.Popen[bytes]] = []
        if mode == "distributed":
            for i in range(workers):
                self.procs.append(self._spawn(["worker", "--concurrency", "1", "--hostname", f"bench{i}@%h"], env))
        self.api = self._spawn(
            ["serve", "--port", str(self.port), "--log-level", "warning", "--api-workers", str(api_workers)], env
        )
        self.procs.append(self.api)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            if self.api.poll() is not None:
                raise RuntimeError("the server exited during start-up")
            time.sleep(0.2)
        raise RuntimeError("the server did not start within 60 s")

    def _spawn(self, args: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [sys.executable, "-m", "ergosar", *args],
            env=env, cwd=REPO, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip

    def stop(self) -> None:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                p.wait()
        self.log.close()
        if self.database is not None:
            import psycopg

            with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
                conn.execute(f'DROP DATABASE IF EXISTS "{self.database}" WITH (FORCE)')
        if self.queue is not None:
            import redis

            with redis.Redis.from_url(REDIS_URL) as r:
                r.delete(self.queue, f"_kombu.binding.{self.queue}", f"_kombu.binding_permanent.{self.queue}")


def lonlat_box(b: list[float], fx0: float, fy0: float, fx1: float, fy1: float) -> list[list[list[float]]]:
    w, s, e, n = b
    x0, x1, y0, y1 = w + (e - w) * fx0, w + (e - w) * fx1, s + (n - s) * fy0, s + (n - s) * fy1
    return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]


def job_inputs(raster: dict[str, Any], damage: Any, light: bool) -> dict[str, Any]:
    b = raster["bounds_wgs84"]
    zones = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"name": "west", "robot_types": ["uav"]},
             "geometry": {"type": "Polygon", "coordinates": lonlat_box(b, 0.05, 0.05, 0.25, 0.25)}},
            {"type": "Feature", "properties": {"name": "east", "robot_types": ["ugv"]},
             "geometry": {"type": "Polygon", "coordinates": lonlat_box(b, 0.75, 0.1, 0.95, 0.3)}},
        ],
    }  # fmt: skip
    # the standard job: the planner's default screening and levels, fewer iterations (several seconds)
    options: dict[str, Any] = {"planning_grid": 32, "n_coefficients": 8, "max_iterations": 60}
    horizon = 100
    if light:
        options = {
            "planning_grid": 16,
            "n_coefficients": 4,
            "max_iterations": 5,
            "screen_iterations": 3,
            "screen_budget": 2,
            "refine_top": 1,
            "levels": 1,
            "baseline": False,
        }
        horizon = 20
    return {
        "orthomosaic": {"href": f"/rasters/{raster['id']}"},
        "damage": damage,
        "start_zones": zones,
        "team": [
            {"name": "uav", "count": 2, "motion": {"model": "integrator", "max_speed": 5.0},
             "sensor": {"model": "gaussian", "sigma": 8.0, "detection_prob": 0.9}},
            {"name": "ugv", "count": 1, "motion": {"model": "diff_drive", "max_speed": 2.0, "max_curvature": 0.2}},
        ],
        "horizon_s": horizon,
        "dt_s": 1.0,
        "method": "multi_optimized",
        "seed": 1,
        "options": options,
    }  # fmt: skip


def upload(url: str) -> dict[str, Any]:
    with RASTER.open("rb") as fh:
        r = httpx.post(url + "/rasters", files={"file": (RASTER.name, fh, "image/tiff")}, timeout=60)
    r.raise_for_status()
    body: dict[str, Any] = r.json()
    return body


def wait_all(url: str, ids: list[str], timeout: float) -> dict[str, str]:
    """Poll until every job is final (or the timeout); returns id -> status."""
    status: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    with httpx.Client(base_url=url, timeout=30) as c:
        pending = list(ids)
        while pending and time.monotonic() < deadline:
            still = []
            for job_id in pending:
                s = c.get(f"/jobs/{job_id}").json()["status"]
                status[job_id] = s
                if s not in TERMINAL:
                    still.append(job_id)
            pending = still
            if pending:
                time.sleep(0.5)
    return status


def throughput(workers: int, n_jobs: int, damage: Any, tmp: Path, mode: str) -> dict[str, Any]:
    data = tmp / f"tp-{mode}-{workers}"
    server = Server(workers, data, mode)
    try:
        raster = upload(server.url)
        body = {"inputs": job_inputs(raster, damage, light=False)}
        t0 = time.monotonic()
        ids = [httpx.post(server.url + "/processes/plan-search/execution", json=body, timeout=60).json()["jobID"]
               for _ in range(n_jobs)]  # fmt: skip
        status = wait_all(server.url, ids, timeout=60 * n_jobs)
        elapsed = time.monotonic() - t0
    finally:
        server.stop()
    ok = sum(s == "successful" for s in status.values())
    return {"mode": mode, "workers": workers, "jobs": n_jobs, "successful": ok, "elapsed_s": elapsed,
            "per_minute": ok / elapsed * 60}  # fmt: skip


async def _pace(next_tick: float, interval: float) -> float:
    """Sleep until ``next_tick`` (open-loop pacing, every ``interval`` seconds); returns the following tick."""
    delay = next_tick - time.monotonic()
    if delay > 0:
        await asyncio.sleep(delay)
    return max(next_tick + interval, time.monotonic())


async def _submit_all(
    url: str, body: dict[str, Any], n: int, clients: int, interval: float, key: str = "bench"
) -> tuple[list[float], list[str], int]:
    latencies: list[float] = []
    ids: list[str] = []
    errors = 0
    counter = iter(range(n))
    rng = random.Random(1)
    # encoded once: the load generator shares the cores with the service, and encoding the 77 KB damage file
    # per request would be its own CPU time measured as the service's latency
    content = json.dumps(body).encode()

    async def client_loop(c: httpx.AsyncClient) -> None:
        nonlocal errors
        tick = time.monotonic() + rng.uniform(0, interval)
        for i in counter:
            tick = await _pace(tick, interval)
            headers = {"Idempotency-Key": f"{key}-{i}", "Content-Type": "application/json"}
            t = time.perf_counter()
            r = await c.post("/processes/plan-search/execution", content=content, headers=headers)
            latencies.append(time.perf_counter() - t)
            if r.status_code == 201:
                ids.append(r.json()["jobID"])
            else:
                if not errors:
                    print(f"submission answered {r.status_code}: {r.text[:300]}", file=sys.stderr, flush=True)
                errors += 1

    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, timeout=60, limits=limits) as c:
        await asyncio.gather(*(client_loop(c) for _ in range(clients)))
    return latencies, ids, errors


async def _poll(url: str, ids: list[str], seconds: float, clients: int, interval: float) -> tuple[list[float], int]:
    latencies: list[float] = []
    errors = 0
    stop = time.monotonic() + seconds
    rng = random.Random(0)

    async def client_loop(c: httpx.AsyncClient) -> None:
        nonlocal errors
        tick = time.monotonic() + rng.uniform(0, interval)
        while time.monotonic() < stop:
            tick = await _pace(tick, interval)
            t = time.perf_counter()
            r = await c.get(f"/jobs/{rng.choice(ids)}")
            latencies.append(time.perf_counter() - t)
            if r.status_code != 200:
                errors += 1

    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, timeout=60, limits=limits) as c:
        await asyncio.gather(*(client_loop(c) for _ in range(clients)))
    return latencies, errors


def _wrk(args: list[str], env: dict[str, str], stop_when: Any = None, timeout: float = 600) -> dict[str, Any]:
    """Run wrk (one thread) with ``args``; SIGINT it once ``stop_when()`` is true; its script's JSON line."""
    wrk = shutil.which("wrk")
    if wrk is None:
        raise SystemExit("the flat-out load needs wrk on the PATH: apt-get install wrk (make bench-service does)")
    env = {**os.environ, **env, "WRK_SCRIPTS": str(WRK_SCRIPTS)}
    proc = subprocess.Popen([wrk, "-t1", *args], env=env, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if stop_when is not None and stop_when():
            proc.send_signal(signal.SIGINT)
            break
        time.sleep(0.05)
    out, _ = proc.communicate(timeout=60)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError("wrk printed no summary:\n" + out[-2000:])
    stats: dict[str, Any] = json.loads(lines[-1])
    return stats


def _wrk_submit(
    url: str, body: dict[str, Any], n: int, clients: int, key: str, tmp: Path
) -> tuple[dict[str, Any], list[str], int]:
    """``n`` submissions flat out from ``clients`` wrk connections: (latency stats, accepted ids, errors)."""
    body_file, out_file = tmp / f"{key}-body.json", tmp / f"{key}-responses.txt"
    body_file.write_text(json.dumps(body))
    out_file.write_text("")

    def answered() -> bool:
        with out_file.open() as fh:
            return sum(1 for _ in fh) >= n

    env = {"BODY_FILE": str(body_file), "OUT_FILE": str(out_file), "KEY_PREFIX": key, "LIMIT": str(n)}
    stats = _wrk([f"-c{clients}", "-d600s", "--timeout", "60s", "-s", str(WRK_SCRIPTS / "submit.lua"), url], env,
                 stop_when=answered)  # fmt: skip
    rows = [ln.split() for ln in out_file.read_text().splitlines() if ln.strip()]
    ids = [job for status, job in rows if status == "201"]
    return stats, ids, len(rows) - len(ids) + int(stats["socket_errors"])


def _wrk_poll(url: str, ids: list[str], seconds: float, clients: int, tmp: Path) -> dict[str, Any]:
    """``GET /jobs/{id}`` of random ``ids`` flat out from ``clients`` wrk connections for ``seconds``."""
    id_file = tmp / f"poll-ids-{uuid.uuid4().hex[:8]}.txt"
    id_file.write_text("\n".join(ids) + "\n")
    script = str(WRK_SCRIPTS / "poll.lua")
    return _wrk([f"-c{clients}", f"-d{seconds:g}s", "--timeout", "60s", "-s", script, url], {"ID_FILE": str(id_file)})


def load(
    workers: int,
    n: int,
    clients: int,
    poll_s: float,
    damage: Any,
    tmp: Path,
    mode: str,
    api_workers: int = 1,
    poll_interval: float = 0.25,
    submit_interval: float = 1.0,
    drain_s: float | None = None,
) -> dict[str, Any]:
    """Latency under load, flat out (closed loop: each client sends its next request at once, so latency is
    clients / throughput) and paced (open loop: each client every ``*_interval`` seconds, as pollers do);
    half of the ``n`` submissions each way."""
    server = Server(workers, tmp / f"load-{mode}-{uuid.uuid4().hex[:8]}", mode, api_workers)  # fresh store per run
    try:
        raster = upload(server.url)
        body = {"inputs": job_inputs(raster, damage, light=True)}
        # the workers are busy planning before the measurement starts
        warm = [httpx.post(server.url + "/processes/plan-search/execution", json={"inputs": job_inputs(
            raster, damage, light=False)}, timeout=60).json()["jobID"] for _ in range(2 * workers)]  # fmt: skip
        sub, ids, sub_err = _wrk_submit(server.url, body, n // 2, clients, "flat", server.scratch)
        psub_lat, pids, psub_err = asyncio.run(
            _submit_all(server.url, body, n - n // 2, clients, submit_interval, key="paced")
        )
        ids = ids + pids
        poll = _wrk_poll(server.url, ids, poll_s, clients, server.scratch)
        ppoll_lat, ppoll_err = asyncio.run(_poll(server.url, ids, poll_s, clients, poll_interval))
        loadavg = os.getloadavg()[0]  # over the last minute: the measurement
        status = wait_all(server.url, ids + warm, timeout=drain_s if drain_s is not None else max(600, 3 * n))
        listed = httpx.get(server.url + "/jobs", params={"limit": 1000}, timeout=60).json()
    finally:
        server.stop()
    listed_ids = [j["jobID"] for j in listed["jobs"]]
    final = [s for j, s in status.items() if j in set(ids) and s in TERMINAL]
    lost = len(set(ids) - set(listed_ids))  # accepted (201) and not listed
    unfinished = len(ids) - len(final)
    return {
        "mode": mode,
        "workers": workers,
        "api_workers": api_workers,
        "clients": clients,
        "submissions": int(sub["requests"]) + len(psub_lat),  # answered; wrk may answer a few over n // 2
        "accepted": len(ids),
        "submit_errors": sub_err,
        "submits_flat": int(sub["requests"]),
        "submit_p50_ms": float(sub["p50_ms"]),
        "submit_p99_ms": float(sub["p99_ms"]),
        "psubmit_errors": psub_err,
        "submits_paced": len(psub_lat),
        "psubmit_p50_ms": 1000 * float(np.percentile(psub_lat, 50)),
        "psubmit_p99_ms": 1000 * float(np.percentile(psub_lat, 99)),
        "submit_interval": submit_interval,
        "polls": int(poll["requests"]),
        "poll_errors": int(poll["non2xx"]) + int(poll["socket_errors"]),
        "poll_p50_ms": float(poll["p50_ms"]),
        "poll_p99_ms": float(poll["p99_ms"]),
        "ppolls": len(ppoll_lat),
        "ppoll_errors": ppoll_err,
        "ppoll_p50_ms": 1000 * float(np.percentile(ppoll_lat, 50)),
        "ppoll_p99_ms": 1000 * float(np.percentile(ppoll_lat, 99)),
        "poll_interval": poll_interval,
        "successful": sum(s == "successful" for j, s in status.items() if j in set(ids)),
        "failed": sum(s == "failed" for j, s in status.items() if j in set(ids)),
        "lost": lost,
        "unfinished": unfinished,
        "duplicates": len(listed_ids) - len(set(listed_ids)),
        "loadavg": loadavg,
    }


MODE_TEXT = {
    "embedded": "embedded (SQLite + local worker pool)",
    "distributed": "distributed (PostgreSQL + Redis/Celery, one `ergosar worker` process per worker)",
}


def render(tp: list[dict[str, Any]], loads: list[dict[str, Any]], damage_kb: float) -> str:
    cores = len(os.sched_getaffinity(0))
    lines = [
        "# Service benchmark",
        "",
        f"`ergosar serve` on 127.0.0.1, {cores} cores, load average {os.getloadavg()[0]:.1f} at the end; the real "
        f"Atlanta chip (900x900) and its 43 building footprints ({damage_kb:.0f} kB inline) as damage; "
        "heterogeneous team (2 UAV + 1 UGV). Modes: " + "; ".join(MODE_TEXT[m] for m in dict.fromkeys(
            [t["mode"] for t in tp] + [ld["mode"] for ld in loads])) + ".",
        "",
        "## Latency with the workers busy planning",
        "",
        "| mode | API processes | what | clients | requests | p50 (ms) | p99 (ms) | target p99 | errors |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]  # fmt: skip
    for ld in loads:
        lines += [
            f"| {ld['mode']} | {ld['api_workers']} | status polling `GET /jobs/{{id}}`, flat out | {ld['clients']} | "
            f"{ld['polls']} | {ld['poll_p50_ms']:.1f} | {ld['poll_p99_ms']:.1f} | 50 | {ld['poll_errors']} |",
            f"| {ld['mode']} | {ld['api_workers']} | status polling, each client every {ld['poll_interval']} s | "
            f"{ld['clients']} | {ld['ppolls']} | {ld['ppoll_p50_ms']:.1f} | {ld['ppoll_p99_ms']:.1f} | 50 | "
            f"{ld['ppoll_errors']} |",
            f"| {ld['mode']} | {ld['api_workers']} | job submission `POST .../execution`, flat out | "
            f"{ld['clients']} | {ld['submits_flat']} | {ld['submit_p50_ms']:.1f} | {ld['submit_p99_ms']:.1f} | 300 | "
            f"{ld['submit_errors']} |",
            f"| {ld['mode']} | {ld['api_workers']} | job submission, each client every {ld['submit_interval']} s | "
            f"{ld['clients']} | {ld['submits_paced']} | {ld['psubmit_p50_ms']:.1f} | {ld['psubmit_p99_ms']:.1f} | "
            f"300 | {ld['psubmit_errors']} |",
        ]
    lines += [
        "",
        "Flat out, every client sends its next request as soon as the last one is answered: the server is "
        "saturated and latency is about clients / throughput (a throughput measure); the clients are the "
        "connections of one wrk thread (C), so the load generator takes little of the CPU the API needs. "
        "Paced, each client (Python, httpx) polls or submits at a fixed interval (open loop), as a GIS "
        "client or script polling a job does. With several API processes each has its own socket on the "
        "port (SO_REUSEPORT) and the kernel spreads the connections over them. Each run starts a fresh server; "
        "its p99 is over the requests column (the flat-out submissions of one run last a few seconds).",
    ]
    lines += [
        "",
        "## Throughput (standard job: grid 32, K = 8, 101 samples, 3 robots, default screening, + single_random)",
        "",
        "| mode | workers | jobs | successful | wall (s) | jobs / minute |",
        "|---|---:|---:|---:|---:|---:|",
        *[
            f"| {t['mode']} | {t['workers']} | {t['jobs']} | {t['successful']} | {t['elapsed_s']:.1f} | "
            f"{t['per_minute']:.1f} |"
            for t in tp
        ],
        "",
        "## Nothing lost",
        "",
        "| mode | submitted | accepted | successful | failed | not final after the drain | lost | listed twice |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        *[
            f"| {ld['mode']} | {ld['submissions']} | {ld['accepted']} | {ld['successful']} | {ld['failed']} | "
            f"{ld['unfinished']} | {ld['lost']} | {ld['duplicates']} |"
            for ld in loads
        ],
        "",
    ]
    return "\n".join(lines)


def _verdict(values: list[float], target: float) -> str:
    worst = max(values)
    median = float(np.median(values))
    runs = " / ".join(f"{v:.1f}" for v in values)
    verdict = "met" if median < target else "missed"
    ratio = f"{target / median:.1f}x under" if median < target else f"{median / target:.2f}x"
    met = sum(v < target for v in values)
    return (
        f"{runs}: median {median:.1f} ms, **{verdict}** ({ratio} the {target:.0f} ms target; met in {met} of "
        f"{len(values)} runs, worst {worst:.1f} ms)"
    )


def targets(loads: list[dict[str, Any]]) -> str:
    """The targets of issue 9, flat out with the workers planning: lines per mode and API processes over all runs."""
    lines = ["### Targets (flat out, 32 clients, workers planning)", ""]
    default = Settings(api_workers=None).api_worker_count  # what `ergosar serve` starts here unless told
    for mode, api in dict.fromkeys((ld["mode"], ld["api_workers"]) for ld in loads):
        runs = [ld for ld in loads if ld["mode"] == mode and ld["api_workers"] == api]
        what = f"{mode}, {api} API process{'es' if api > 1 else ''}" + (" (the default here)" if api == default else "")
        loadavg = " / ".join(f"{ld['loadavg']:.1f}" for ld in runs)
        lines.append(f"- {what}: 1-minute load average after each run's measurement {loadavg} ({os.cpu_count()} cores)")
        lines.append(
            f"- {what}, status polling p99 < {POLL_TARGET_MS:.0f} ms, runs "
            + _verdict([ld["poll_p99_ms"] for ld in runs], POLL_TARGET_MS)
        )
        lines.append(
            f"- {what}, submission p99 < {SUBMIT_TARGET_MS:.0f} ms (Atlanta damage inline), runs "
            + _verdict([ld["submit_p99_ms"] for ld in runs], SUBMIT_TARGET_MS)
        )
        lost = sum(ld["lost"] for ld in runs)
        dup = sum(ld["duplicates"] for ld in runs)
        unfinished = sum(ld["unfinished"] for ld in runs)
        lines.append(
            f"- {what}, nothing lost: {sum(ld['accepted'] for ld in runs)} accepted, {lost} lost, "
            f"{dup} listed twice, {unfinished} not final when the drain stopped, over {len(runs)} runs"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument(
        "--submissions", type=int, default=600,
        help="per load run: half flat out, half paced (a p99 of 100 was the second-worst request of a 1 s burst)",
    )  # fmt: skip
    parser.add_argument("--poll-seconds", type=float, default=10.0)
    parser.add_argument("--poll-interval", type=float, default=0.25, help="seconds between a paced client's polls")
    parser.add_argument("--submit-interval", type=float, default=1.0, help="seconds between paced submissions")
    parser.add_argument("--jobs", type=int, default=6, help="jobs per worker count in the throughput run")
    parser.add_argument("--workers", default="1,2", help="worker counts for the throughput run")
    parser.add_argument(
        "--api-workers",
        default="1,2",
        help="counts of HTTP server processes (ergosar serve --api-workers) in the load run",
    )
    parser.add_argument("--runs", type=int, default=3, help="load runs per mode (each a fresh server)")
    parser.add_argument(
        "--drain-seconds", type=float, default=60.0,
        help="stop waiting for the load run's jobs after this long and report those not final (the fault benchmark, "
        "make bench-faults, is the one that waits for every job)",
    )  # fmt: skip
    parser.add_argument(
        "--drain-all", action="store_true",
        help="wait for every job of a load run (up to max(600, 3 x submissions) s); one not final is a failure",
    )  # fmt: skip
    parser.add_argument("--no-report", action="store_true", help="do not write the section of docs/benchmarks.md")
    parser.add_argument(
        "--mode", choices=["embedded", "distributed", "both"], default="embedded",
        help="distributed needs PostgreSQL (ERGOSAR_BENCH_PG_URL) and Redis (ERGOSAR_BENCH_REDIS_URL)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    modes = ["embedded", "distributed"] if args.mode == "both" else [args.mode]
    damage = json.loads(DAMAGE.read_text())
    tmp = Path(tempfile.mkdtemp(prefix="ergosar-bench-"))
    try:
        counts = [int(w) for w in args.workers.split(",") if w]
        tp = [throughput(w, args.jobs, damage, tmp, mode) for mode in modes for w in counts]
        api_counts = [int(a) for a in args.api_workers.split(",") if a]
        loads = [
            load(
                max(counts),
                args.submissions,
                args.clients,
                args.poll_seconds,
                damage,
                tmp,
                m,
                api,
                args.poll_interval,
                args.submit_interval,
                None if args.drain_all else args.drain_seconds,
            )
            for m in modes
            for _ in range(args.runs)
            for api in api_counts  # side by side in each run: the machine's mood is the same for both
        ]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    body = render(tp, loads, DAMAGE.stat().st_size / 1024).replace("\n## ", "\n### ")
    table = body.replace("# Service benchmark", "## Service", 1) + "\n" + targets(loads)
    print(table)
    if not args.no_report:
        command = "make bench-service" if len(sys.argv) <= 3 else "python " + " ".join(sys.argv)
        write_section("service", table, command=command)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(table + "\n", encoding="utf-8")
    drained = args.drain_all
    return 0 if all(ld["lost"] == 0 and ld["duplicates"] == 0 and (ld["unfinished"] == 0 or not drained)
                    for ld in loads) else 1  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
