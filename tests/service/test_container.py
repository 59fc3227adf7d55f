"""The container image: build ``docker/Dockerfile`` with podman and run a job in it (opt-in).

Slow (it installs the wheels from PyPI), so it runs only with ``ERGOSAR_TEST_CONTAINER=1``, podman and
the base image present; ``../shared/docs/container-testing.md`` says how to make the base image locally.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from service_testkit import ORTHOPHOTO, REPO, TERMINAL, free_port, scene_inputs, upload, wait_status, wait_until

pytestmark = [pytest.mark.slow, pytest.mark.e2e, pytest.mark.container]
BASE = "docker.io/library/debian:bookworm-slim"
TAG = "localhost/ergosar:test"
PODMAN = ["podman"]
RUN_FLAGS = ["--runtime", "runc", "--network", "host", "--ulimit", "nofile=1024:1024"]


def _podman(*args: str, timeout: float = 60, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*PODMAN, *args], capture_output=True, text=True, timeout=timeout, check=check)


@pytest.fixture(scope="module")
def image(tmp_path_factory: pytest.TempPathFactory) -> str:
    if os.environ.get("ERGOSAR_TEST_CONTAINER") != "1":
        pytest.skip("set ERGOSAR_TEST_CONTAINER=1 to build and run the container image")
    if shutil.which("podman") is None:
        pytest.skip("podman is not installed")
    if _podman("image", "exists", BASE, check=False).returncode != 0:
        pytest.skip(f"base image {BASE} missing (see ../shared/docs/container-testing.md)")
    ctx = tmp_path_factory.mktemp("image-context")
    for name in ("planner", "geo", "service", "ergosar", "docker"):
        shutil.copytree(REPO / name, ctx / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    shutil.copy2(REPO / "pyproject.toml", ctx / "pyproject.toml")
    if (REPO / "README.md").is_file():
        shutil.copy2(REPO / "README.md", ctx / "README.md")
    bundle = Path("/etc/ssl/certs/ca-certificates.crt")
    if bundle.is_file():
        shutil.copy2(bundle, ctx / "docker" / "extra-ca.crt")
    build = subprocess.run(
        [*PODMAN, "build", *RUN_FLAGS, "-t", TAG, "-f", "docker/Dockerfile", "."],
        cwd=ctx, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    return TAG


@pytest.fixture
def container(image: str, tmp_path: Path) -> Iterator[str]:
    port = free_port()
    name = f"ergosar-test-{port}"
    _podman(
        "run", *RUN_FLAGS, "--ulimit", "nproc=4096:4096", "-d", "--rm", "--name", name,
        "-e", "ERGOSAR_WORKERS=1", image, "ergosar", "serve", "--host", "127.0.0.1", "--port", str(port),
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    try:

        def _up() -> bool:
            try:
                return httpx.get(url + "/health", timeout=2).status_code == 200
            except httpx.HTTPError:
                return False

        wait_until(_up, 90, "the container's API", interval=0.5)
        yield url
    finally:
        logs = _podman("logs", name, check=False).stdout
        _podman("stop", "-t", "10", name, check=False, timeout=60)
        (tmp_path / "container.log").write_text(logs)


def _run(image: str, name: str, env: dict[str, str], volume: Path, *command: str) -> None:
    flags = [f"--env={k}={v}" for k, v in env.items()]
    _podman(
        "run", *RUN_FLAGS, "--ulimit", "nproc=4096:4096", "-d", "--rm", "--name", name, *flags,
        "-v", f"{volume}:/data", image, *command,
    )  # fmt: skip


@pytest.mark.distributed
def test_image_in_distributed_mode(image: str, tmp_path: Path, pg_database: str, redis_url: str) -> None:
    """The API and two workers from the same image, on PostgreSQL and Redis, sharing a data volume."""
    import uuid

    volume = tmp_path / "shared-data"
    volume.mkdir()
    volume.chmod(0o777)
    port = free_port()
    tag = uuid.uuid4().hex[:8]
    env = {
        "ERGOSAR_DATABASE_URL": pg_database,
        "ERGOSAR_DATABASE_SCHEMA": f"img_{tag}",
        "ERGOSAR_BROKER_URL": redis_url,
        "ERGOSAR_CELERY_QUEUE": f"ergosar-img-{tag}",
    }
    names = [f"ergosar-api-{tag}", f"ergosar-w0-{tag}", f"ergosar-w1-{tag}"]
    try:
        _run(image, names[0], env, volume, "ergosar", "serve", "--host", "127.0.0.1", "--port", str(port))
        for name in names[1:]:
            _run(image, name, env, volume, "ergosar", "worker", "--concurrency", "1")
        url = f"http://127.0.0.1:{port}"

        def _up() -> bool:
            try:
                r = httpx.get(url + "/health", timeout=2)
                return r.status_code == 200 and r.json()["mode"] == "distributed"
            except httpx.HTTPError:
                return False

        wait_until(_up, 90, "the API container", interval=0.5)
        with httpx.Client(base_url=url, timeout=60) as c:
            raster = upload(c, ORTHOPHOTO)
            inputs = scene_inputs(raster["bounds_wgs84"], f"/rasters/{raster['id']}")
            jobs = [c.post("/processes/plan-search/execution", json={"inputs": inputs}).json() for _ in range(2)]
            for job in jobs:
                done = wait_status(c, job["jobID"], TERMINAL, 180)
                assert done["status"] == "successful", done
    finally:
        for name in names:
            logs = _podman("logs", name, check=False).stdout
            (tmp_path / f"{name}.log").write_text(logs)
            _podman("stop", "-t", "10", name, check=False, timeout=60)


def test_image_serves_and_plans(container: str) -> None:
    with httpx.Client(base_url=container, timeout=60) as c:
        raster = upload(c, ORTHOPHOTO)
        inputs = scene_inputs(raster["bounds_wgs84"], f"/rasters/{raster['id']}")
        job = c.post("/processes/plan-search/execution", json={"inputs": inputs}).json()
        done = wait_status(c, job["jobID"], TERMINAL, 180)
        assert done["status"] == "successful", done
        assert len(c.get(f"/jobs/{job['jobID']}/results").json()["trajectories"]["features"]) == 3
