"""Planning over several processes gives the plan of one process (planner.parallel)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from planner import ProblemSpec
from planner.methods import plan
from planner.parallel import ProcessMap, use_executor
from planner.progress import PlanProgress
from tests.planner.conftest import hetero_problem, small_problem


def _spectral(doc: dict[str, Any]) -> dict[str, Any]:
    doc["options"] = {**doc["options"], "heterogeneous": "spectral"}
    return doc


def _same(a: Any, b: Any) -> None:
    assert a.objective_value == b.objective_value
    assert a.screened == b.screened
    np.testing.assert_array_equal(np.asarray(a.starts), np.asarray(b.starts))
    for pa, pb in zip(a.trajectories, b.trajectories, strict=True):
        np.testing.assert_array_equal(np.asarray(pa.positions), np.asarray(pb.positions))


@pytest.fixture(scope="module")
def pool() -> Any:
    with ProcessMap(2) as executor:
        yield executor


@pytest.mark.parametrize(
    "doc",
    [
        small_problem(),
        hetero_problem(method="multi_optimized", objective="detection"),
        _spectral(hetero_problem(method="multi_optimized")),
        small_problem(method="single_optimized"),
    ],
    ids=["multi", "hetero-detection", "multi-spectral", "single"],
)
def test_two_processes_plan_as_one(doc: dict[str, Any], pool: ProcessMap) -> None:
    spec = ProblemSpec.model_validate(doc)
    one = plan(spec)
    seen: list[PlanProgress] = []
    with use_executor(pool):
        two = plan(spec, callback=seen.append)
    _same(one, two)
    assert one.info["work"]["planned"] == two.info["work"]["planned"]
    assert two.info["work"]["overflow"] == one.info["work"]["overflow"]
    assert pool.pids(), "the pool's processes did the work"
    assert seen[-1].stage == "done"


def test_cancel_ends_the_pool() -> None:
    spec = ProblemSpec.model_validate(small_problem())
    calls = 0

    def stop_soon(_p: PlanProgress) -> None:
        nonlocal calls
        calls += 1
        if calls > 2:
            raise StopIteration

    with ProcessMap(2) as executor:
        result = plan(spec, callback=stop_soon, callback_interval_s=0.0, executor=executor)
        assert result.status == "cancelled"
        assert executor.pids() == []


def test_screen_budget_grows_with_the_team_and_fits_the_time() -> None:
    from planner.methods import sized_screen_budget, team_screen_budget
    from planner.problem import build_problem

    doc = small_problem()
    doc["options"] = {k: v for k, v in doc["options"].items() if k != "screen_budget"}
    small = build_problem(ProblemSpec.model_validate(doc))
    assert sized_screen_budget(small, "multi_optimized") == 120  # a small team keeps the default
    big_doc = small_problem()
    big_doc["team"][0]["count"] = 24
    big_doc["team"][0]["start_candidates"] = [[0.05 + 0.1 * i, 0.05] for i in range(10)]
    big = build_problem(ProblemSpec.model_validate(big_doc))
    assert team_screen_budget(big) == 10 + 24 * 9  # one pass of the start search
    assert sized_screen_budget(big, "multi_optimized") == 226
    tight = dict(big_doc, options={**big_doc["options"], "time_budget_s": 2.0})
    one = sized_screen_budget(build_problem(ProblemSpec.model_validate(tight)), "multi_optimized", 1)
    two = sized_screen_budget(build_problem(ProblemSpec.model_validate(tight)), "multi_optimized", 2)
    assert 3 <= one < 226 and one <= two <= 2 * one + 1
    given = dict(big_doc, options={**big_doc["options"], "screen_budget": 7, "time_budget_s": 2.0})
    assert sized_screen_budget(build_problem(ProblemSpec.model_validate(given)), "multi_optimized", 2) == 7
