"""A job's planning spread over processes: the local pool of embedded mode, the Celery helpers of distributed
mode; the plan is the one a single process makes."""

from __future__ import annotations

import sys
import uuid
from pathlib import Path

import numpy as np

from planner import ProblemSpec
from planner.methods import plan
from service.settings import Settings
from service.workers.local import job_executor
from tests.planner.conftest import hetero_problem
from tests.service.testkit import Proc, base_env, wait_until


def _doc() -> ProblemSpec:
    return ProblemSpec.model_validate(hetero_problem(objective="detection"))


def test_embedded_job_executor_ends_its_processes(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, workers=2)
    assert settings.plan_process_count == 2
    with job_executor(settings) as executor:
        assert executor is not None and executor.processes == 2
        two = plan(_doc(), executor=executor)
        pids = executor.pids()
        assert pids
    assert executor.pids() == []
    cpu = two.info["cpu_s"]
    assert cpu["workers"] > 0 and cpu["workers_here"] == 0, cpu  # the pool's processes ran every item
    one = plan(_doc())
    assert two.objective_value == one.objective_value
    with job_executor(Settings(data_dir=tmp_path, workers=2, plan_processes=1)) as none:
        assert none is None


def test_celery_helpers_plan_as_one_process(tmp_path: Path, redis_url: str) -> None:
    from service.workers.celery_app import make_celery
    from service.workers.celery_map import celery_executor

    queue = f"test-map-{uuid.uuid4().hex[:8]}"
    env = base_env(
        {
            "ERGOSAR_BROKER_URL": redis_url,
            "ERGOSAR_DATA_DIR": str(tmp_path),
            "ERGOSAR_CELERY_QUEUE": queue,
            "ERGOSAR_PLAN_PROCESSES": "2",
        }
    )
    log = tmp_path / "worker.log"
    worker = Proc(
        [sys.executable, "-m", "ergosar", "worker", "--concurrency", "1", "--hostname", f"{queue}@%h"], env, log
    )
    try:
        wait_until(lambda: "ready" in log.read_text(errors="replace"), 60, "the Celery worker to start")
        settings = Settings(broker_url=redis_url, data_dir=tmp_path, celery_queue=queue, plan_processes=2)
        app = make_celery(settings)
        with celery_executor(app, settings) as executor:
            assert executor is not None
            two = plan(_doc(), executor=executor)
        app.close()
        one = plan(_doc())
        assert two.objective_value == one.objective_value
        np.testing.assert_array_equal(np.asarray(two.starts), np.asarray(one.starts))
        cpu = two.info["cpu_s"]
        # the job's task took items too, and the helper the rest: both counted, the job's own share apart
        assert 0 < cpu["workers_here"] < cpu["workers"], cpu
        assert cpu["workers_here"] <= cpu["own"], cpu
        helped = [line for line in log.read_text(errors="replace").splitlines() if "items helped" in line]
        assert any(" 0 items" not in line for line in helped), worker.tail()
        assert not list((tmp_path / "shipments").glob("*/*")), "the shipments are removed"
    finally:
        worker.stop()
