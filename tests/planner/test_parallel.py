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
