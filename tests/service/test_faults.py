"""Faults a test can stage within the CI budget: a full artifact disk (a small tmpfs as the data directory).

The rest (SIGKILL of the API and of workers under load, PostgreSQL and Redis restarted during a run, 500
submissions with workers killed and restarted) is `make bench-faults` (benchmarks/bench_faults.py); the
single kills are in test_e2e.py.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from service_testkit import ORTHOPHOTO, TERMINAL, Server, base_env, scene_inputs, upload, wait_status, wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 6 MiB tmpfs (root may mount one; CI runs as root)."""
    mnt = tmp_path / "data"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(mnt)], capture_output=True, text=True)
    assert proc.returncode == 0, f"this test mounts a small tmpfs as the data directory: {proc.stderr}"
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(path: Path) -> None:
    """Write zeros into ``path`` until the file system is full."""
    with path.open("wb", buffering=0) as fh:
        for size in (1 << 20, 1 << 16, 1 << 12, 1):  # down to the last byte: small files must not fit
            chunk = b"\1" * size
            try:
                while True:
                    fh.write(chunk)
            except OSError:
                continue


def _map_inputs(raster: dict) -> dict:
    full = scene_inputs(raster["bounds_wgs84"], f"/rasters/{raster['id']}")
    return {**{k: full[k] for k in ("orthomosaic", "damage", "start_zones")}, "options": {"planning_grid": 32}}


def test_a_full_artifact_disk_fails_the_job_clearly_and_the_service_stays_up(small_disk: Path, tmp_path: Path) -> None:
    env = base_env(
        {
            "ERGOSAR_DATA_DIR": str(small_disk),
            "ERGOSAR_DATABASE_URL": f"sqlite:///{tmp_path / 'jobs.sqlite3'}",  # the database lives elsewhere
            "ERGOSAR_WORKERS": "1",
        }
    )
    srv = Server(env, tmp_path).start()
    filler = small_disk / "filler.bin"
    try:
        with srv.client() as c:
            raster = upload(c, ORTHOPHOTO)
            _fill(filler)
            health = c.get("/health")
            assert health.status_code == 503 and health.json()["artifacts"] is False, health.text
            r = c.post("/processes/information-map/execution", json={"inputs": _map_inputs(raster)})
            assert r.status_code == 201, r.text
            done = wait_status(c, r.json()["jobID"], TERMINAL, 60)
            assert done["status"] == "failed", done
            assert done["error"]["status"] == 507 and done["error"]["type"].endswith("storage-full"), done
            assert "storage is full" in done["message"] and "Traceback" not in done["message"]
            assert not (small_disk / "jobs" / done["jobID"]).exists(), "the partial output is removed"
            with ORTHOPHOTO.open("rb") as fh:
                up = c.post("/rasters", files={"file": ("o.tif", fh, "image/tiff")})
            assert up.status_code == 507 and up.headers["content-type"].startswith("application/problem+json")
            assert list((small_disk / "uploads").iterdir()) == [], "the refused upload left nothing behind"
            assert c.get("/jobs").status_code == 200  # still answering
            filler.unlink()
            wait_until(lambda: c.get("/health").status_code == 200, 10, "health to recover")
            again = c.post("/processes/information-map/execution", json={"inputs": _map_inputs(raster)})
            assert wait_status(c, again.json()["jobID"], TERMINAL, 60)["status"] == "successful"
            assert httpx.get(srv.url + "/health").json()["status"] == "ok"
    finally:
        srv.stop()
