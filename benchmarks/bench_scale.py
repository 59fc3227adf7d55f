"""Teams of real size: the planner's cost against robots x samples x site, and its speed-up with processes.

    python benchmarks/bench_scale.py --out bench-results/scale.md [--parts curve,speedup,celery,team24,api]

On the Lahaina-like site of benchmarks/detection_problems.py (detection objective, multi_optimized):

- ``curve``: for a few teams (robots, samples per robot, site scale) the cost of one screening (wall and
  CPU seconds), of one fine-level evaluation, and the screening budget the planner sizes for a 600 s
  budget with 1 and 2 processes;
- ``speedup``: one problem planned with 1 process, then with 2 (:class:`planner.parallel.ProcessMap`),
  side by side in this run: wall times, their ratio (target >= 1.7x), the CPU seconds on the critical
  path (load-independent) and whether the plans are equal;
- ``celery``: the same problem alone, then as a distributed job's task with one Celery worker taking the
  helper tasks (Redis ``--redis-url``, default db 12);
- ``team24``: the 24-robot team (16 UAV + 8 UGV) over 1800 s at dt 2 s in this process with 2 processes;
- ``api``: the 24-robot 1800 s job and the 4-robot 600 s job through an embedded ``ergosar serve`` (2
  workers, each job over 2 processes), wall time and detected share by the horizon.

Each run writes the section ``scale-<parts>`` of docs/benchmarks.md, headed by the command as it was typed;
the load before and after is in the section. Wall-time ratios need a machine nothing else loads (and, on
Linux, ``/proc/sys/kernel/sched_autogroup_enabled`` at 0 if other sessions run, or niceness does not
count across them); ``--repeat`` takes the medians of several pairs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detection_problems import lahaina_doc

from planner import ProblemSpec, build_problem, evaluate_plan, plan
from planner.methods import sized_screen_budget
from planner.parallel import ProcessMap
from planner.progress import Tracker
from planner.runner import Runner
from planner.runtime import keep_freed_memory
from planner.starts import single_random_starts


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def team_doc(uav: int, ugv: int, steps: int, scale: float = 1.0, **over: Any) -> dict[str, Any]:
    """The Lahaina problem with ``uav`` + ``ugv`` robots, ``steps`` samples (dt 2 s), the site scaled by
    ``scale`` (domain and start zones; the map resampled by the planner's grid reader)."""
    doc = lahaina_doc(objective="detection", horizon_steps=steps, **over)
    doc["team"][0]["count"] = uav
    doc["team"][1]["count"] = ugv
    if scale != 1.0:
        doc["domain"] = {"width": doc["domain"]["width"] * scale, "height": doc["domain"]["height"] * scale}
        for member in doc["team"]:
            member["start_regions"] = [[[x * scale, y * scale] for x, y in r] for r in member["start_regions"]]
    return doc


def curve_point(uav: int, ugv: int, steps: int, scale: float) -> dict[str, Any]:
    """One screening and one fine iteration's cost for a team (single process)."""
    spec = ProblemSpec.model_validate(team_doc(uav, ugv, steps, scale))
    problem = build_problem(spec)
    runner = Runner(problem, Tracker(None, 1.0))
    runner.tracker.cap = 10**12
    t0, c0 = time.perf_counter(), time.process_time()
    runner.screen(runner.groups(single_random_starts(problem)))
    screen_wall, screen_cpu = time.perf_counter() - t0, time.process_time() - c0
    prog, x = runner.timing_program(runner.groups(single_random_starts(problem))[0], 1)
    prog.evaluate(x)
    t0 = time.perf_counter()
    for _ in range(3):
        prog.evaluate(x)
    fine_eval = (time.perf_counter() - t0) / 3
    budgeted = build_problem(
        ProblemSpec.model_validate(team_doc(uav, ugv, steps, scale, options={"time_budget_s": 600.0}))
    )
    return {
        "robots": uav + ugv,
        "samples": steps,
        "site": f"{2.2 * scale:.1f} x {1.8 * scale:.1f} km",
        "screen_wall": screen_wall,
        "screen_cpu": screen_cpu,
        "fine_eval": fine_eval,
        "budget_1": sized_screen_budget(budgeted, "multi_optimized", 1),
        "budget_2": sized_screen_budget(budgeted, "multi_optimized", 2),
    }


def same_plan(a: Any, b: Any) -> bool:
    return bool(
        a.objective_value == b.objective_value
        and np.array_equal(np.asarray(a.starts), np.asarray(b.starts))
        and all(
            np.array_equal(np.asarray(p.positions), np.asarray(q.positions))
            for p, q in zip(a.trajectories, b.trajectories, strict=True)
        )
    )


def speedup(doc: dict[str, Any], two_first: bool = False) -> dict[str, Any]:
    """The same plan with 1 and with 2 processes (the pool's start-up counted), 2 first if ``two_first``."""
    spec = ProblemSpec.model_validate(doc)

    def run_one() -> tuple[Any, float]:
        t0 = time.perf_counter()
        return plan(spec), time.perf_counter() - t0

    def run_two() -> tuple[Any, float]:
        t0 = time.perf_counter()
        with ProcessMap(2) as executor:
            return plan(spec, executor=executor), time.perf_counter() - t0

    if two_first:
        (two, t_two), (one, t_one) = run_two(), run_one()
    else:
        (one, t_one), (two, t_two) = run_one(), run_two()
    same = same_plan(one, two)
    cpu1, cpu2 = one.info.get("cpu_s", {}), two.info.get("cpu_s", {})
    return {
        "one": t_one,
        "two": t_two,
        "same": same,
        "screened": one.screened,
        "obj": one.objective_value,
        "cpu_one": cpu1.get("own", float("nan")),
        "cpu_two_own": cpu2.get("own", float("nan")),
        "cpu_two_critical": cpu2.get("critical", float("nan")),
        "cpu_two_workers": cpu2.get("workers", float("nan")),
    }


def repeated(run: Callable[[bool], dict[str, Any]], n: int) -> tuple[dict[str, Any], str]:
    """``n`` pairs of a 1-against-2 measurement, in turn 1 first and 2 first (the machine's speed drifts over
    minutes on a shared host); the median of every number over the pairs, "same" only if every pair's plans
    were, and a line listing each pair's wall times and ratio."""
    rows = [run(i % 2 == 1) for i in range(max(1, n))]
    out: dict[str, Any] = {}
    for key, value in rows[0].items():
        if isinstance(value, bool):
            out[key] = all(r[key] for r in rows)
        elif isinstance(value, int | float):
            out[key] = float(np.median([r[key] for r in rows]))
        else:
            out[key] = value
    listed = "; ".join(
        f"{'2 first' if i % 2 else '1 first'}: {r['one']:.1f} s against {r['two']:.1f} s ({r['one'] / r['two']:.2f}x)"
        for i, r in enumerate(rows)
    )
    return out, (f" Pairs ({len(rows)}, medians above): {listed}." if len(rows) > 1 else "")


def team24(budget_s: float) -> dict[str, Any]:
    """The 24-robot 1800 s plan with 2 processes under ``budget_s``, and the 4-robot 600 s plan's detection."""
    spec = ProblemSpec.model_validate(team_doc(16, 8, 901, options={"time_budget_s": budget_s}))
    problem = build_problem(spec)
    t0 = time.perf_counter()
    with ProcessMap(2) as executor:
        big = plan(problem, executor=executor)
    wall = time.perf_counter() - t0
    ev = evaluate_plan(problem, big)
    small_spec = ProblemSpec.model_validate(team_doc(2, 2, 301))
    small_problem = build_problem(small_spec)
    t0 = time.perf_counter()
    with ProcessMap(2) as executor:
        small = plan(small_problem, executor=executor)
    small_wall = time.perf_counter() - t0
    ev_small = evaluate_plan(small_problem, small)
    return {
        "wall": wall,
        "status": big.status,
        "screened": big.screened,
        "screen_budget": big.info.get("screen_budget"),
        "timings": big.timings,
        "detected": ev.detected_100,
        "small_detected": ev_small.detected_100,
        "small_wall": small_wall,
    }


# ---- through the API ------------------------------------------------------------------------------------


def site_raster(path: Path) -> list[float]:
    """A grey GeoTIFF over the site's canvas (UTM 4N, 2 m pixels); returns the canvas's UTM bounds."""
    import json

    import pyproj
    import rasterio
    from detection_problems import LAHAINA, SITE_H, SITE_W
    from rasterio.transform import from_origin

    doc = json.loads(LAHAINA.read_text())
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32604", always_xy=True)
    xs, ys = [], []
    for f in doc["features"]:
        if f["properties"].get("class", "") not in ("Building", "Damaged Building"):
            continue
        for ring in f["geometry"]["coordinates"] if f["geometry"]["type"] == "Polygon" else []:
            for lon, lat in ring:
                x, y = to_utm.transform(lon, lat)
                xs.append(x)
                ys.append(y)
    cx, cy = 0.5 * (min(xs) + max(xs)), 0.5 * (min(ys) + max(ys))
    x0, y0 = cx - SITE_W / 2, cy - SITE_H / 2
    px = 2.0
    w, h = int(SITE_W / px), int(SITE_H / px)
    data = np.full((3, h, w), 128, dtype=np.uint8)
    with rasterio.open(
        path, "w", driver="GTiff", width=w, height=h, count=3, dtype="uint8", crs="EPSG:32604",
        transform=from_origin(x0, y0 + SITE_H, px, px),
    ) as dst:  # fmt: skip
        dst.write(data)
    return [x0, y0, x0 + SITE_W, y0 + SITE_H]


def api_inputs(raster_id: str, bounds: list[float], uav: int, ugv: int, horizon_s: float, budget_s: float) -> dict:
    """plan-search inputs: the site, the Lahaina damage labels, the start zones of lahaina_doc in lon/lat."""
    import json

    import pyproj
    from detection_problems import LAHAINA

    to_ll = pyproj.Transformer.from_crs("EPSG:32604", "EPSG:4326", always_xy=True)
    x0, y0 = bounds[0], bounds[1]
    base = lahaina_doc()
    features = []
    for member in base["team"]:
        for k, region in enumerate(member["start_regions"]):
            ring = [list(to_ll.transform(x0 + x, y0 + y)) for x, y in region]
            ring.append(ring[0])
            features.append(
                {
                    "type": "Feature",
                    "properties": {"name": f"{member['name']}-{k}", "robot_types": [member["name"]]},
                    "geometry": {"type": "Polygon", "coordinates": [ring]},
                }
            )
    labels = json.loads(LAHAINA.read_text())
    damage = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": f["geometry"], "properties": {"damage": "destroyed"}}
            for f in labels["features"]
            if f["properties"].get("class", "") == "Damaged Building" and f["geometry"]["type"] == "Polygon"
        ],
    }
    uav_member = {"name": "uav", "count": uav, "motion": {"model": "integrator", "max_speed": 8.0},
                  "sensor": {"model": "gaussian", "sigma": 25.0, "detection_prob": 0.6}}  # fmt: skip
    ugv_member = {"name": "ugv", "count": ugv,
                  "motion": {"model": "diff_drive", "max_speed": 2.0, "max_curvature": 0.2},
                  "sensor": {"model": "gaussian", "sigma": 6.0, "detection_prob": 0.95}}  # fmt: skip
    return {
        "orthomosaic": {"href": f"/rasters/{raster_id}"},
        "damage": damage,
        "start_zones": {"type": "FeatureCollection", "features": features},
        "team": [uav_member, ugv_member],
        "horizon_s": horizon_s,
        "dt_s": 2.0,
        "method": "multi_optimized",
        "seed": 0,
        "options": {"objective": "detection", "planning_grid": 440, "time_budget_s": budget_s},
    }


def through_api(jobs: dict[str, tuple[int, int, float, float]]) -> dict[str, Any]:
    """Jobs (name: uav, ugv, horizon_s, time_budget_s) one after the other through an embedded service with
    2 workers (each job's planning over 2 processes)."""
    import subprocess
    import tempfile

    import httpx

    tmp = Path(tempfile.mkdtemp(prefix="ergosar-scale-"))
    raster = tmp / "site.tif"
    bounds = site_raster(raster)
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOSAR_")}
    # the workers at normal priority: on a machine shared with niced work, SCHED_IDLE workers would get
    # only its leftovers, and the measurement would be of the others' load
    env.update(ERGOSAR_DATA_DIR=str(tmp / "data"), ERGOSAR_WORKERS="2", OPENBLAS_NUM_THREADS="1",
               ERGOSAR_WORKER_NICE="0", ERGOSAR_WORKER_IDLE="false")  # fmt: skip
    log = (tmp / "serve.log").open("ab")
    server = subprocess.Popen(
        [sys.executable, "-m", "ergosar", "serve", "--port", str(port), "--log-level", "warning"],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    out: dict[str, Any] = {"log": str(tmp / "serve.log")}
    try:
        for _ in range(300):
            try:
                if httpx.get(url + "/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        with raster.open("rb") as fh:
            rid = httpx.post(url + "/rasters", files={"file": ("site.tif", fh, "image/tiff")}, timeout=120).json()["id"]
        for name, (uav, ugv, horizon, budget) in jobs.items():
            body = {"inputs": api_inputs(rid, bounds, uav, ugv, horizon, budget)}
            t0 = time.perf_counter()
            r = httpx.post(url + "/processes/plan-search/execution", json=body, timeout=120)
            if r.status_code >= 300:
                out[name] = {"error": r.text[:500]}
                continue
            job = r.json()["jobID"]
            status: dict[str, Any] = {}
            while True:
                status = httpx.get(f"{url}/jobs/{job}", timeout=30).json()
                if status["status"] in ("successful", "failed", "dismissed"):
                    break
                time.sleep(2.0)
            wall = time.perf_counter() - t0
            res: dict[str, Any] = {"wall": wall, "status": status["status"], "message": status.get("message")}
            if status["status"] == "successful":
                doc = httpx.get(f"{url}/jobs/{job}/results", timeout=60).json()
                metrics = doc.get("metrics", doc)
                res["detected"] = _find(metrics, "detected_100")
                res["estimate_s"] = status.get("estimate_s")
            out[name] = res
            print(name, res, flush=True)
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def celery_speedup(doc: dict[str, Any], redis_url: str, two_first: bool = False) -> dict[str, Any]:
    """The same plan in this process alone, then as a distributed job's task with one other Celery worker
    (``ergosar worker --concurrency 1``) taking the helper tasks: two workers' worth of processes."""
    import subprocess
    import tempfile
    import uuid

    from service.settings import Settings
    from service.workers.celery_app import make_celery
    from service.workers.celery_map import celery_executor

    spec = ProblemSpec.model_validate(doc)
    tmp = Path(tempfile.mkdtemp(prefix="ergosar-scale-celery-"))
    queue = f"ergosar-scale-{uuid.uuid4().hex[:8]}"
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOSAR_")}
    env.update(ERGOSAR_BROKER_URL=redis_url, ERGOSAR_DATA_DIR=str(tmp), ERGOSAR_CELERY_QUEUE=queue,
               ERGOSAR_PLAN_PROCESSES="2", OPENBLAS_NUM_THREADS="1", ERGOSAR_WORKER_NICE="0",
               ERGOSAR_WORKER_IDLE="false")  # fmt: skip
    log_path = tmp / "worker.log"
    log = log_path.open("ab")
    worker = subprocess.Popen(
        [sys.executable, "-m", "ergosar", "worker", "--concurrency", "1", "--hostname", f"{queue}@%h"],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        for _ in range(600):
            if "ready" in log_path.read_text(errors="replace"):
                break
            time.sleep(0.2)
        settings = Settings(broker_url=redis_url, data_dir=tmp, celery_queue=queue, plan_processes=2)
        app = make_celery(settings)

        def run_one() -> tuple[Any, float]:
            t0 = time.perf_counter()
            return plan(spec), time.perf_counter() - t0

        def run_two() -> tuple[Any, float]:
            t0 = time.perf_counter()
            with celery_executor(app, settings) as executor:
                return plan(spec, executor=executor), time.perf_counter() - t0

        if two_first:
            (two, t_two), (one, t_one) = run_two(), run_one()
        else:
            (one, t_one), (two, t_two) = run_one(), run_two()
        app.close()
    finally:
        worker.terminate()
        try:
            worker.wait(timeout=30)
        except subprocess.TimeoutExpired:
            worker.kill()
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
    cpu1, cpu2 = one.info.get("cpu_s", {}), two.info.get("cpu_s", {})
    nan = float("nan")
    return {
        "one": t_one,
        "two": t_two,
        "same": same_plan(one, two),
        "screened": one.screened,
        "cpu_one": cpu1.get("own", nan),
        # the job's task's own work outside the maps, plus for each map its busiest process's items
        "cpu_two_critical": cpu2.get("own", nan) - cpu2.get("workers_here", nan) + cpu2.get("critical", nan),
        "cpu_two_items": cpu2.get("workers", nan),
    }


def _find(doc: Any, key: str) -> Any:
    """The first value of ``key`` anywhere in a JSON document (None if absent)."""
    if isinstance(doc, dict):
        if key in doc:
            return doc[key]
        for v in doc.values():
            found = _find(v, key)
            if found is not None:
                return found
    if isinstance(doc, list):
        for v in doc:
            found = _find(v, key)
            if found is not None:
                return found
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-results/scale.md"))
    ap.add_argument("--parts", default="curve,speedup,team24")
    ap.add_argument("--speedup-steps", type=int, default=151)
    ap.add_argument("--team24-budget", type=float, default=540.0)
    ap.add_argument("--api-budget", type=float, default=560.0, help="time_budget_s of the 24-robot API job")
    ap.add_argument("--redis-url", default=os.environ.get("ERGOSAR_BENCH_REDIS_URL", "redis://127.0.0.1:6379/12"))
    ap.add_argument("--api-jobs", default="team24,team4", help="part api: which of the two jobs")
    ap.add_argument("--api-smoke", action="store_true", help="part api with two tiny jobs (a check of the set-up)")
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/benchmarks.md")
    ap.add_argument(
        "--repeat", type=int, default=1, help="parts speedup and celery: pairs of runs, in turn 1 first and 2 first"
    )
    args = ap.parse_args(argv)
    keep_freed_memory()  # this process plans as the workers and the pool's processes do (planner/runtime.py)
    parts = set(args.parts.split(","))
    before = load()
    lines: list[str] = [f"Load average (1, 5, 15 min) before: {before}."]
    if "curve" in parts:
        lines += [
            "",
            "**Cost against team size** (one process; one screening = the coarse optimisation of one start "
            "assignment; the screening budget sized for a 600 s `time_budget_s`, with 1 and 2 processes):",
            "",
            "| robots | samples per robot | site | one screening, wall s | CPU s | one fine evaluation, s "
            "| screenings (1 / 2 processes) |",
            "|---|---|---|---|---|---|---|",
        ]
        for uav, ugv, steps, scale in [
            (2, 2, 151, 0.5),
            (2, 2, 301, 1.0),
            (4, 4, 301, 1.0),
            (8, 4, 601, 1.0),
            (16, 8, 451, 1.0),
            (16, 8, 901, 1.0),
        ]:
            r = curve_point(uav, ugv, steps, scale)
            row = (
                f"| {r['robots']} | {r['samples']} | {r['site']} | {r['screen_wall']:.1f} | {r['screen_cpu']:.1f} "
                f"| {r['fine_eval']:.3f} | {r['budget_1']} / {r['budget_2']} |"
            )
            print(row, flush=True)
            lines.append(row)
    if "speedup" in parts:
        doc = team_doc(2, 2, args.speedup_steps)
        r, pairs = repeated(lambda two_first: speedup(doc, two_first), args.repeat)
        ratio = r["one"] / r["two"]
        verdict = "met" if ratio >= 1.7 else f"missed by {1.7 - ratio:.2f}x"
        critical = r["cpu_two_own"] + r["cpu_two_critical"]
        modelled = r["cpu_one"] / critical
        lines += [
            "",
            f"**1 against 2 processes** (4 robots, {args.speedup_steps} samples, the full site, "
            f"multi_optimized, {r['screened']:.0f} assignments screened):",
            "",
            "| processes | wall s | CPU s | plan |",
            "|---|---|---|---|",
            f"| 1 | {r['one']:.1f} | {r['cpu_one']:.1f} | objective {r['obj']:.6e} |",
            f"| 2 | {r['two']:.1f} | {r['cpu_two_own']:.1f} here + {r['cpu_two_workers']:.1f} in the pool "
            f"| {'the same (starts, paths, objective)' if r['same'] else 'DIFFERENT'} |",
            "",
            f"Speed-up in wall time {ratio:.2f}x (target >= 1.7x: {verdict}). In CPU seconds on the critical path "
            f"(this process's own, plus for each map the busiest pool process's: the wall time with a free core "
            f"per process) {r['cpu_one']:.1f} s against {critical:.1f} s: {modelled:.2f}x." + pairs,
        ]
        print(lines[-5:], flush=True)
    if "team24" in parts:
        r = team24(args.team24_budget)
        ok_time = r["wall"] <= 600
        ok_det = r["detected"] >= r["small_detected"]
        lines += [
            "",
            f"**24 robots (16 UAV + 8 UGV), 1800 s at dt 2 s**, 2 processes, `time_budget_s` {args.team24_budget:g}:"
            f" {r['wall']:.0f} s wall (target <= 600 s: {'met' if ok_time else 'missed'}), status {r['status']}, "
            f"{r['screened']} assignments screened (budget {r['screen_budget']}); detected by the horizon "
            f"{r['detected']:.3f} against the 4-robot 600 s plan's {r['small_detected']:.3f} "
            f"({r['small_wall']:.0f} s with 2 processes): {'met' if ok_det else 'missed'}. Stage seconds: "
            + ", ".join(f"{k} {v:.0f}" for k, v in r["timings"].items()),
        ]
        print(lines[-1], flush=True)
    if "celery" in parts:
        r, pairs = repeated(
            lambda two_first: celery_speedup(team_doc(2, 2, args.speedup_steps), args.redis_url, two_first), args.repeat
        )
        ratio = r["one"] / r["two"]
        verdict = "met" if ratio >= 1.7 else f"missed by {1.7 - ratio:.2f}x"
        lines += [
            "",
            f"**Distributed: 1 against 2 Celery workers** (the same problem; the job's task and one other "
            f"worker's helper tasks through Redis): {r['one']:.1f} s alone, {r['two']:.1f} s with the helper, "
            f"speed-up {ratio:.2f}x (target >= 1.7x: {verdict}); plans "
            f"{'the same' if r['same'] else 'DIFFERENT'}. In CPU seconds: {r['cpu_one']:.1f} s alone; with the helper "
            f"{r['cpu_two_items']:.1f} s of items, {r['cpu_two_critical']:.1f} s on the critical path (the job's "
            f"task's own outside the maps, plus for each map its busiest process's): "
            f"{r['cpu_one'] / r['cpu_two_critical']:.2f}x." + pairs,
        ]
        print(lines[-1], flush=True)
    if "api" in parts:
        if args.api_smoke:
            r = through_api({"team24": (2, 1, 60.0, 40.0), "team4": (1, 1, 40.0, 30.0)})
        else:
            jobs = {"team24": (16, 8, 1800.0, args.api_budget), "team4": (2, 2, 600.0, 600.0)}
            r = through_api({k: v for k, v in jobs.items() if k in args.api_jobs.split(",")})
        big, small = r.get("team24", {}), r.get("team4", {})
        lines += ["", "**Through the API** (embedded `ergosar serve`, 2 workers, 2 planning processes per job, "
                  "a grey 2 m GeoTIFF over the site with the Lahaina damage labels):", "",
                  "| job | time_budget_s | wall s | status | detected by the horizon |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for name, label, budget in (
            ("team24", "24 robots, 1800 s", args.api_budget),
            ("team4", "4 robots, 600 s", 600),
        ):
            j = r.get(name, {})
            det = j.get("detected")
            lines.append(
                f"| {label} | {budget:g} | {j.get('wall', float('nan')):.0f} | {j.get('status', j.get('error'))} "
                f"| {det if det is None else f'{det:.3f}'} |"
            )
        if big.get("wall") is not None and small.get("detected") is not None and big.get("detected") is not None:
            lines += ["", f"24 robots within 10 minutes: {'met' if big['wall'] <= 600 else 'missed'} "
                      f"({big['wall']:.0f} s); detecting at least the 4-robot plan's share: "
                      f"{'met' if big['detected'] >= small['detected'] else 'missed'}."]  # fmt: skip
        print("\n".join(lines[-6:]), flush=True)
    lines.append("")
    lines.append(f"Load average after: {load()}.")
    text = "\n".join(lines)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n")
    if not args.no_doc:
        from report import write_section

        # one section per set of parts run together (each measured under its own load)
        name = "scale-" + "-".join(p for p in ("curve", "speedup", "celery", "team24", "api") if p in parts)
        if "api" in parts and args.api_jobs != "team24,team4":
            name += "-" + args.api_jobs.replace(",", "-")
        write_section(name, text, command=f"python {' '.join(sys.argv)}")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
