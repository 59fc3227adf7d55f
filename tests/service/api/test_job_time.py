"""A job's estimate and bound: ``estimate_s`` / ``remaining_s`` in its status, a 422 at submit for a job
estimated past ``ERGOSAR_MAX_JOB_SECONDS``, and every job ending within its time budget with the best plan
so far (the job run in this process, as a local worker runs it).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.jobs.run import run_job
from service.processes import job_time
from tests.service.api.conftest import MakeClient
from tests.service.testkit import ORTHOPHOTO, PROBLEM, scene_inputs, upload

README_TEAM = [
    {"name": "uav", "count": 2, "motion": {"model": "integrator", "max_speed": 6.0}},
    {"name": "ugv", "count": 1, "motion": {"model": "diff_drive", "max_speed": 1.5, "max_curvature": 0.2}},
]


def _raster(client: TestClient) -> dict[str, Any]:
    if not ORTHOPHOTO.is_file():
        pytest.skip(f"{ORTHOPHOTO} is not there")
    return upload(client, ORTHOPHOTO)


def _readme_inputs(raster: dict[str, Any], **over: Any) -> dict[str, Any]:
    """The README's request (its team, horizon and dt) on the test orthophoto, default options."""
    inputs = scene_inputs(raster["bounds_wgs84"], f"/rasters/{raster['id']}")
    inputs.update({"team": README_TEAM, "horizon_s": 300, "dt_s": 1.0, "method": "multi_optimized", "options": {}})
    inputs.update(over)
    return inputs


def test_a_day_long_horizon_is_refused_at_submit_saying_what_to_shorten(make_client: MakeClient) -> None:
    client = make_client()
    raster = _raster(client)
    body = {"inputs": _readme_inputs(raster, horizon_s=100000)}
    client.post("/processes/plan-search/execution", json=body)  # the first submission times the machine once
    t0 = time.perf_counter()
    r = client.post("/processes/plan-search/execution", json=body)
    elapsed = time.perf_counter() - t0
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    doc = r.json()
    assert doc["type"].endswith("job-too-long")
    assert "ERGOSAR_MAX_JOB_SECONDS" in doc["detail"] and "1800" in doc["detail"]
    assert "horizon_s" in doc["detail"] and "dt_s" in doc["detail"] and "team" in doc["detail"]
    assert {e["field"] for e in doc["errors"]} == {"inputs.horizon_s", "inputs.dt_s", "inputs.team"}
    assert elapsed < 1.0, f"the refusal took {elapsed:.2f} s"
    assert client.get("/jobs").json()["numberMatched"] == 0  # nothing was stored


def test_an_accepted_job_carries_its_estimate_and_a_short_one_is_under_the_bound(make_client: MakeClient) -> None:
    client = make_client()
    raster = _raster(client)
    r = client.post("/processes/plan-search/execution", json={"inputs": _readme_inputs(raster)})
    assert r.status_code == 201, r.text
    status = r.json()
    assert 0 < status["estimate_s"] <= 1800
    assert "remaining_s" not in status  # only while running (null members are left out)
    again = client.get(f"/jobs/{status['jobID']}").json()
    assert again["estimate_s"] == status["estimate_s"]
    longer = client.post("/processes/plan-search/execution", json={"inputs": _readme_inputs(raster, horizon_s=900)})
    assert longer.status_code == 201, longer.text
    assert longer.json()["estimate_s"] > status["estimate_s"]  # three times the horizon costs more


def test_a_tiny_server_bound_refuses_what_the_default_accepts(make_client: MakeClient) -> None:
    client = make_client(max_job_seconds=0.5)
    raster = _raster(client)
    r = client.post("/processes/plan-search/execution", json={"inputs": _readme_inputs(raster)})
    assert r.status_code == 422, r.text
    assert "bound of 0 s" in r.json()["detail"] or "bound of 1 s" in r.json()["detail"]


def _run_bounded(client: TestClient, inputs: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """Submit, then run the job here as a worker would; the final status and the job's wall time."""
    r = client.post("/processes/plan-search/execution", json={"inputs": inputs})
    assert r.status_code == 201, r.text
    job_id = r.json()["jobID"]
    settings = client.app.state.settings  # type: ignore[attr-defined]
    outcome: list[Any] = []
    t0 = time.monotonic()
    worker = threading.Thread(target=lambda: outcome.append(run_job(job_id, settings)))
    worker.start()
    seen: list[dict[str, Any]] = []
    while worker.is_alive():
        status = client.get(f"/jobs/{job_id}").json()
        if status["status"] == "running" and status.get("remaining_s") is not None:
            seen.append(status)
        time.sleep(0.2)
    worker.join()
    wall = time.monotonic() - t0
    assert outcome == ["successful"]
    assert seen, "no status showed the seconds left while the job ran"
    assert all(s["remaining_s"] >= 0 and s["estimate_s"] > 0 for s in seen)
    status = client.get(f"/jobs/{job_id}").json()
    assert status["status"] == "successful", status
    assert "remaining_s" not in status
    return client.get(f"/jobs/{job_id}/results").json(), wall


def _long_inputs(raster: dict[str, Any], *, diff_drive: bool = False, **options: Any) -> dict[str, Any]:
    """A plan that takes minutes without a budget: the README's UAVs over a long horizon at high iteration caps
    (``diff_drive``: the README's whole team, its UGV a diff drive).
    """
    inputs = _readme_inputs(raster, horizon_s=1200, options={"max_iterations": 5000, **options})
    if diff_drive:
        return inputs
    inputs["team"] = README_TEAM[:1]
    zones = inputs["start_zones"]["features"]
    inputs["start_zones"]["features"] = [z for z in zones if z["properties"]["robot_types"] == ["uav"]]
    return inputs


def test_a_job_runs_under_the_server_bound_and_ends_time_limit(
    make_client: MakeClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    bound = 4.0
    client = make_client(max_job_seconds=bound)
    raster = _raster(client)
    # an estimate that is far too low: the bound must still hold while the job runs
    monkeypatch.setattr(job_time, "estimate_job", lambda inputs, raster, processes=1: 1.0)
    results, wall = _run_bounded(client, _long_inputs(raster))
    assert results["plan"]["status"] == "time_limit"
    assert len(results["trajectories"]["features"]) == 2  # the best plan so far, every robot
    assert wall <= bound + 10, f"the job ran {wall:.1f} s against a bound of {bound} s"


def test_the_users_time_budget_bounds_the_job(make_client: MakeClient) -> None:
    client = make_client()
    raster = _raster(client)
    budget = 3.0
    results, wall = _run_bounded(client, _long_inputs(raster, time_budget_s=budget, baseline=False))
    assert results["plan"]["status"] == "time_limit"
    assert wall <= budget + 10, f"the job ran {wall:.1f} s against a budget of {budget} s"


def test_a_short_budget_with_baselines_ends_near_its_bound_and_names_what_it_left_out(
    make_client: MakeClient,
) -> None:
    # the README's UAVs with every baseline asked for: the IAMSAR patterns alone take several seconds on a
    # loaded machine, so a 3 s budget can only be met by leaving some out
    client = make_client()
    raster = _raster(client)
    budget = 3.0
    results, wall = _run_bounded(client, _long_inputs(raster, time_budget_s=budget, baseline=True))
    assert wall <= budget + 10, f"the job ran {wall:.1f} s against a budget of {budget} s"
    metrics = results["metrics"]
    cut = " ".join(metrics["cut"])
    assert "single_random" in cut  # 3 s leave no room for the baseline's plan
    for name in ("lawnmower", "pattern"):  # whatever is missing is named
        assert name in metrics["baselines"] or name in cut, (name, metrics["cut"])
    assert metrics["detection"]["detected_100"] > 0  # the plan's own figures are always there


def test_work_past_the_deadlines_is_left_out_and_named(
    make_client: MakeClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    # metrics and exports predicted to take longer than the whole bound: every optional part is left out
    client = make_client()
    raster = _raster(client)
    monkeypatch.setattr(job_time, "output_seconds", lambda inputs: 1e4)
    monkeypatch.setattr(job_time, "BRIEFING_S", 1e4)
    results, _ = _run_bounded(client, _long_inputs(raster, time_budget_s=20.0, baseline=False))
    metrics = results["metrics"]
    assert set(metrics["baselines"]) == set()
    assert [c.split(" (")[0] for c in metrics["cut"]] == ["baseline lawnmower", "baseline pattern", "the PDF briefing"]
    assert len(results["trajectories"]["features"]) == 2 and metrics["detection"]["detected_100"] > 0


def test_a_diff_drive_cut_by_the_budget_ends_time_limit_with_every_robot(make_client: MakeClient) -> None:
    # a diff drive's iterate cut mid-optimisation may leave the domain: the job still returns a feasible plan
    # (the bound on the job's wall time is the test above's)
    client = make_client()
    raster = _raster(client)
    inputs = _long_inputs(raster, diff_drive=True, time_budget_s=3.0, baseline=False)
    results, _ = _run_bounded(client, inputs)
    assert results["plan"]["status"] == "time_limit", results["plan"]
    assert len(results["trajectories"]["features"]) == 3  # the UAVs and the UGV


def test_the_budget_is_split_between_the_plan_its_baseline_and_the_exports() -> None:
    b = job_time.planner_budget(100.0, baseline=True)
    assert b.planner_s + b.after_s == pytest.approx(100.0)
    assert b.planner_s == pytest.approx(100.0 - 10.0 - 30.0)  # reserve 10 s, the baseline at most 30 s
    assert b.baseline
    small = job_time.planner_budget(30.0, baseline=True)
    assert small.planner_s == pytest.approx(13.5) and small.baseline  # 3 s reserved, the rest halved
    tiny = job_time.planner_budget(10.0, baseline=True)
    assert not tiny.baseline and tiny.planner_s == pytest.approx(9.0)  # no room for a baseline
    assert job_time.planner_budget(-3.0, baseline=False).planner_s > 0  # always a (tiny) budget to plan with
    slow_exports = job_time.planner_budget(10.0, baseline=False, output_s=4.0)
    assert slow_exports.planner_s == pytest.approx(6.0)  # their estimate kept for the exports
    assert job_time.planner_budget(10.0, baseline=False, output_s=9.0).planner_s == pytest.approx(5.0)  # half


@pytest.mark.parametrize(
    "over",
    [
        {"method": "parallel_track"},  # an IAMSAR pattern: priced as the cheapest optimising method
        {
            "team": [
                {
                    **README_TEAM[0],
                    "sensor": {"model": "camera", "preset": "m30t_wide", "altitude_m": {"min": 30, "max": 90}},
                }
            ]
        },
    ],
    ids=["pattern", "camera-altitude-range"],
)
def test_patterns_and_altitude_ranges_are_estimated_at_submit(make_client: MakeClient, over: dict[str, Any]) -> None:
    client = make_client()
    raster = _raster(client)
    r = client.post("/processes/plan-search/execution", json={"inputs": _readme_inputs(raster, **over)})
    assert r.status_code == 201, r.text
    status = client.get(r.headers["Location"]).json()
    assert status["estimate_s"] > 0
