"""The wall-time estimate (:mod:`planner.estimate`) and the time budget of a planning run."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from planner import ProblemSpec, plan
from planner.estimate import KERNEL_SECONDS, PARALLEL_EFFICIENCY, estimate_work, machine_speed
from planner.methods import METHOD_TABLE, estimate, estimate_spec, work_cost
from planner.problem import build_problem
from planner.progress import remaining_seconds
from planner.result import PlanProgress

REF = json.loads((Path(__file__).resolve().parents[2] / "examples" / "ref-gmm3.json").read_text())


def small(**over: Any) -> ProblemSpec:
    """REF-GMM3 made small: 2 robots, 200 steps, short schedules."""
    doc = json.loads(json.dumps(REF))
    doc["team"][0]["count"] = 2
    doc.update({"horizon_steps": 200, "method": "multi_optimized"})
    doc["options"] = {"max_iterations": 60, "screen_iterations": 10, "screen_budget": 6, "refine_top": 2}
    doc.update(over)
    return ProblemSpec.model_validate(doc)


def test_the_machine_speed_is_kept_for_a_while_then_measured_again() -> None:
    first = machine_speed()
    assert 0 < first < 1e-3  # seconds per model microsecond
    t0 = time.perf_counter()
    assert machine_speed() == first
    assert time.perf_counter() - t0 < 0.01  # cached
    t0 = time.perf_counter()
    again = machine_speed(max_age_s=0.0)  # older than allowed: the kernel runs again
    assert time.perf_counter() - t0 >= 0.8 * KERNEL_SECONDS
    assert 0 < again < 1e-3 and machine_speed() == again


def test_parallel_processes_divide_the_parallel_stages_only() -> None:
    problem = build_problem(small())
    one = estimate_work(problem, METHOD_TABLE["multi_optimized"].work, setup_s=0.5)
    two = estimate_work(problem, METHOD_TABLE["multi_optimized"].work, setup_s=0.5, parallelism=2)
    assert two.stages["setup"] >= 0.5 and two.stages["setup"] == pytest.approx(one.stages["setup"], abs=0.2)
    for stage in ("screening", "refining"):
        assert two.stages[stage] == pytest.approx(one.stages[stage] / (1 + PARALLEL_EFFICIENCY), rel=0.05)
        assert two.stages[stage] < one.stages[stage]


def test_the_estimate_grows_with_the_horizon_the_team_and_the_screening() -> None:
    assert estimate_spec(small()).seconds > 0
    base = estimate(build_problem(small())).seconds  # without the (measured) set-up: the work model alone
    assert estimate(build_problem(small(horizon_steps=800))).seconds > 1.3 * base  # fixed costs per evaluation
    bigger = small()
    bigger.team[0].count = 4
    assert estimate(build_problem(bigger)).seconds > base
    screened = small(options={"max_iterations": 60, "screen_iterations": 10, "screen_budget": 12, "refine_top": 2})
    costs, costs_more = work_cost(build_problem(small())), work_cost(build_problem(screened))
    assert costs_more["screening"] > costs["screening"] and costs_more["refining"] == costs["refining"]


def test_a_run_reports_its_estimate_and_the_seconds_left() -> None:
    reports: list[PlanProgress] = []
    result = plan(small(method="single_random"), callback=reports.append, callback_interval_s=0.0)
    assert result.success
    est = result.info["estimate_s"]
    assert est is not None and est > 0
    assert all(p.estimate_s == est for p in reports)
    left = [p.remaining_s for p in reports]
    assert all(x is not None and x >= 0 for x in left)
    assert reports[-1].stage == "done" and reports[-1].remaining_s == 0.0
    assert left[0] is not None and left[0] <= est


def test_the_seconds_left_follow_the_pace_once_a_tenth_is_done() -> None:
    assert remaining_seconds(100.0, 10.0, 0.05) == pytest.approx(90.0)  # early: the estimate's rest
    on_pace = remaining_seconds(100.0, 50.0, 0.5)
    assert on_pace == pytest.approx(50.0)
    assert remaining_seconds(100.0, 100.0, 0.5) == pytest.approx(100.0)  # twice as slow: twice the rest
    assert remaining_seconds(100.0, 100.0, 1.0) == 0.0


def test_a_run_past_its_budget_stops_soon_with_the_best_plan_so_far() -> None:
    spec = small(horizon_steps=1500)
    spec.options.max_iterations = 3000
    spec.options.screen_budget = 60
    spec.options.time_budget_s = 1.0
    t0 = time.perf_counter()
    result = plan(spec)
    wall = time.perf_counter() - t0
    assert result.status == "time_limit"
    assert result.success and len(result.trajectories) == 2
    assert result.info["estimate_s"] > 1.0  # it would have taken longer
    assert wall < 1.0 + 5.0 + 3.0, f"{wall:.1f} s against a budget of 1 s"  # the penalty grace and the set-up


def test_detection_is_priced_by_the_pairs_it_keeps_at_a_price_that_grows_with_them() -> None:
    from planner.estimate import C_PAIR, evaluation_cost

    def cost(count: int) -> tuple[float, float]:
        spec = small(objective="detection")
        spec.team[0].count = count
        problem = build_problem(spec)
        model = problem.detection_model()
        share = model.kept_share(0)
        assert 0.05 <= share <= 1.0
        pairs = count * -(-201 // model.kernels[0].stride) * model.stencil_size(0) * share
        return evaluation_cost(problem, 1, [count]), pairs

    one, one_pairs = cost(1)
    two, _ = cost(2)
    many, many_pairs = cost(16)
    fewer, _ = cost(15)
    assert many_pairs == pytest.approx(16 * one_pairs)
    assert many > 16 * C_PAIR * one_pairs  # at least the base price per kept pair
    # a robot more costs more in a large team than in a small one: the price per pair grows with them
    assert many - fewer > 1.3 * (two - one)
