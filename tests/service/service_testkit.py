"""Helpers of the service tests: live servers and workers on free ports, the real orthophoto, inputs.

Every wait polls with a timeout; nothing sleeps for a fixed time.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data" / "real"
ORTHOPHOTO = DATA / "webodm" / "orthophoto.tif"
PG_ADMIN_URL = os.environ.get("ERGOSAR_TEST_PG_URL", "postgresql://postgres@127.0.0.1:5432/test")
REDIS_URL = os.environ.get("ERGOSAR_TEST_REDIS_URL", "redis://127.0.0.1:6379/11")
TERMINAL = {"successful", "failed", "dismissed"}

# fast timings for tests: beats every 0.2 s, a job silent for 3 s is rerun
FAST_ENV = {
    "ERGOSAR_HEARTBEAT_INTERVAL_S": "0.2",
    "ERGOSAR_STALE_AFTER_S": "3",
    "ERGOSAR_REAPER_INTERVAL_S": "0.5",
    "ERGOSAR_IDLE_POLL_S": "0.5",
    "ERGOSAR_CANCEL_GRACE_S": "2",
    "ERGOSAR_ENABLE_TEST_PROCESSES": "1",
}


def wait_until(fn: Callable[[], Any], timeout: float, what: str, interval: float = 0.1) -> Any:
    """Poll ``fn`` until it returns something truthy; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    last: Any = None
    while time.monotonic() < deadline:
        last = fn()
        if last:
            return last
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


def free_port() -> int:
    """Return a TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    """A subprocess in its own session (so SIGKILL takes its children too), logging to a file."""

    def __init__(self, args: list[str], env: dict[str, str], log: Path) -> None:
        self.args = args
        self.log = log
        self._fh = log.open("ab")
        self.popen = subprocess.Popen(
            args, env=env, stdout=self._fh, stderr=subprocess.STDOUT, start_new_session=True, cwd=REPO
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def kill(self) -> None:
        """SIGKILL the whole process group (a crash: no clean-up runs)."""
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.popen.wait(timeout=10)
        self._fh.close()

    def stop(self, timeout: float = 20) -> None:
        """SIGTERM, then SIGKILL the group if it does not end."""
        if self.alive():
            self.popen.terminate()
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
        self.kill()

    def tail(self, n: int = 60) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-n:])


def base_env(extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOSAR_")}
    env.update(FAST_ENV)
    env.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"})
    env.update(extra)
    return env


class Server:
    """``ergosar serve`` on a free port (started with :meth:`start`, restartable)."""

    def __init__(self, env: dict[str, str], workdir: Path) -> None:
        self.env = env
        self.workdir = workdir
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: Proc | None = None

    def start(self, timeout: float = 60) -> Server:
        args = [sys.executable, "-m", "ergosar", "serve", "--port", str(self.port), "--log-level", "info"]
        self.proc = Proc(args, self.env, self.workdir / f"server-{self.port}.log")

        def _up() -> bool:
            assert self.proc is not None
            if not self.proc.alive():
                raise AssertionError("server exited:\n" + self.proc.tail())
            try:
                return httpx.get(self.url + "/health", timeout=2).status_code == 200
            except httpx.HTTPError:
                return False

        wait_until(_up, timeout, "the server to answer /health", interval=0.2)
        return self

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.kill()

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stop()

    def client(self, key: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30)


class Worker:
    """``ergosar worker`` (Celery) with one job process."""

    def __init__(self, env: dict[str, str], workdir: Path, name: str) -> None:
        args = [
            sys.executable,
            "-m",
            "ergosar",
            "worker",
            "--concurrency",
            "1",
            "--hostname",
            f"{name}@%h",
            "--log-level",
            "info",
        ]
        self.proc = Proc(args, env, workdir / f"worker-{name}.log")

    def stop(self) -> None:
        self.proc.stop()


def _lonlat_box(w: float, s: float, e: float, n: float, fx0: float, fy0: float, fx1: float, fy1: float) -> list:
    x0, x1 = w + (e - w) * fx0, w + (e - w) * fx1
    y0, y1 = s + (n - s) * fy0, s + (n - s) * fy1
    return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]


def scene_inputs(bounds_wgs84: list[float], raster_href: str) -> dict[str, Any]:
    """Plan-search inputs on the WebODM orthophoto: two damage polygons, a zone per type, a mixed team.

    The footprint is an octagon (alpha corners), so the zones sit well inside the bounding box: the UAV
    launch zone in the south-west quarter, the UGV zone along the east side.
    """
    w, s, e, n = bounds_wgs84
    damage = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"damage": "destroyed"},
                "geometry": {"type": "Polygon", "coordinates": _lonlat_box(w, s, e, n, 0.55, 0.55, 0.7, 0.7)},
            },
            {
                "type": "Feature",
                "properties": {"damage": "major-damage"},
                "geometry": {"type": "Polygon", "coordinates": _lonlat_box(w, s, e, n, 0.3, 0.6, 0.4, 0.75)},
            },
        ],
    }
    zones = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "uav-launch", "robot_types": ["uav"]},
                "geometry": {"type": "Polygon", "coordinates": _lonlat_box(w, s, e, n, 0.25, 0.25, 0.4, 0.4)},
            },
            {
                "type": "Feature",
                "properties": {"name": "ugv-road", "robot_types": ["ugv"]},
                "geometry": {"type": "Polygon", "coordinates": _lonlat_box(w, s, e, n, 0.65, 0.3, 0.75, 0.5)},
            },
        ],
    }
    return {
        "orthomosaic": {"href": raster_href, "type": "image/tiff; application=geotiff"},
        "damage": damage,
        "start_zones": zones,
        "team": [
            {
                "name": "uav",
                "count": 2,
                "motion": {"model": "integrator", "max_speed": 3.0},
                "sensor": {"model": "gaussian", "sigma": 4.0, "detection_prob": 0.9},
            },
            {"name": "ugv", "count": 1, "motion": {"model": "diff_drive", "max_speed": 1.5, "max_curvature": 0.5}},
        ],
        "horizon_s": 60,
        "dt_s": 1.0,
        "method": "multi_optimized",
        "seed": 3,
        "options": {
            "planning_grid": 32,
            "n_coefficients": 6,
            "max_iterations": 30,
            "screen_iterations": 10,
            "screen_budget": 8,
            "refine_top": 1,
            "levels": 1,
        },
    }


def upload(client: httpx.Client, path: Path) -> dict[str, Any]:
    with path.open("rb") as fh:
        r = client.post("/rasters", files={"file": (path.name, fh, "image/tiff")})
    assert r.status_code == 201, r.text
    body: dict[str, Any] = r.json()
    return body


def wait_status(client: httpx.Client, job_id: str, statuses: set[str], timeout: float) -> dict[str, Any]:
    def _get() -> dict[str, Any] | None:
        doc: dict[str, Any] = client.get(f"/jobs/{job_id}").json()
        return doc if doc["status"] in statuses else None

    result: dict[str, Any] = wait_until(_get, timeout, f"job {job_id} to be {sorted(statuses)}", interval=0.2)
    return result
