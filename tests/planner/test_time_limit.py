"""A run cut by its time budget ends ``time_limit`` with a feasible plan (:mod:`planner.timelimit`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from planner import ProblemSpec, plan
from planner.checks import check_paths, make_result, score_paths
from planner.objective import problem_objective
from planner.problem import build_problem
from planner.repair import hold_feasible, path_feasible
from planner.timelimit import feasible_at_time_limit

from .conftest import small_problem

MOTIONS: dict[str, dict[str, Any]] = {
    "integrator": {"model": "integrator", "max_speed": 0.02},
    "diff_drive": {"model": "diff_drive", "max_speed": 0.02, "max_curvature": 10.0},
}


def corner_problem(motion: str, **options: Any) -> ProblemSpec:
    """Four robots fixed at a corner over a long horizon: a cut iterate of a diff drive leaves the domain."""
    doc = small_problem(horizon_steps=3000, method="fixed", starts=[[0.01, 0.01]] * 4)
    doc["team"][0].update(count=4, motion=MOTIONS[motion], start_candidates=[[0.01, 0.01], [0.99, 0.01]])
    doc["options"] = {**doc["options"], "max_iterations": 400, "levels": 3, **options}
    return ProblemSpec.model_validate(doc)


@pytest.mark.parametrize("motion", list(MOTIONS))
def test_a_run_cut_mid_level_ends_time_limit_with_a_feasible_plan(motion: str) -> None:
    t0 = time.perf_counter()
    result = plan(corner_problem(motion, time_budget_s=0.05))
    wall = time.perf_counter() - t0
    assert result.status == "time_limit", result.message
    assert result.success and len(result.trajectories) == 4
    assert np.isfinite(result.objective_value)
    assert wall < 0.05 + 10.0  # the overrun bound: the penalty grace, the repair and the checks


def test_a_diff_drive_path_leaving_the_domain_is_held_where_it_was_last_inside() -> None:
    problem = build_problem(corner_problem("diff_drive"))
    t = problem.types[0]
    xy = np.column_stack([np.linspace(0.01, 0.5, 3000), np.full(3000, 0.5)])
    xy[:, 1] -= np.linspace(0.0, 0.0001, 3000)  # straight: every step within the speed, no turn
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1).max()
    assert step <= t.step
    bad = xy.copy()
    bad[1200:, 1] = np.linspace(0.5, -0.3, 1800)  # leaves through the bottom edge, too fast
    assert not path_feasible(bad, t, 1.0, 1.0, 1e-9)
    held, kept = hold_feasible(bad, t, 1.0, 1.0, 1e-9)
    assert 1 <= kept <= 1201
    assert path_feasible(held, t, 1.0, 1.0, 1e-9)
    assert np.array_equal(held[:kept], bad[:kept]) and np.all(held[kept:] == bad[kept - 1])
    same, n = hold_feasible(xy, t, 1.0, 1.0, 1e-9)
    assert n == len(xy) and np.array_equal(same, xy)  # a feasible path is kept as it is


def test_a_returning_robot_is_held_at_its_last_visit_near_the_start() -> None:
    spec = corner_problem("diff_drive")
    doc = spec.model_dump()
    doc["team"][0]["return_to_start"] = True
    problem = build_problem(ProblemSpec.model_validate(doc))
    t = problem.types[0]
    out = np.linspace([0.01, 0.01], [0.3, 0.01], 1500)
    xy = np.concatenate([out, out[::-1]])  # out and back, then a final step out of the domain
    xy[-1] = [0.01, -0.2]
    held, kept = hold_feasible(xy, t, 1.0, 1.0, 1e-9)
    assert path_feasible(held, t, 1.0, 1.0, 1e-9)
    assert np.hypot(*(held[-1] - held[0])) <= t.step


def test_the_time_limit_fallback_makes_every_path_pass_the_final_checks() -> None:
    problem = build_problem(corner_problem("diff_drive"))
    rng = np.random.default_rng(0)
    paths = []
    for _ in range(4):  # drifting out of the domain through its bottom-left corner
        steps = rng.normal(-0.004, 0.002, (2999, 2))
        paths.append(np.concatenate([[[0.01, 0.01]], 0.01 + np.cumsum(steps, axis=0)]))
    starts = np.full((4, 2), 0.01)
    refs: list[dict[str, Any]] = [{}] * 4
    before = make_result(problem, method="fixed", planner="joint", positions=paths, starts=starts, refs=refs, how="")
    assert before.status == "failed"
    scoring = problem_objective(problem, constraints=False)
    fixed, notes = feasible_at_time_limit(problem, paths, starts, scoring)
    assert notes
    after = make_result(
        problem, method="fixed", planner="joint", positions=fixed, starts=starts, refs=refs, how="", status="time_limit"
    )
    assert after.status == "time_limit" and after.success
    assert not check_paths(problem, after.trajectories)
    assert np.isfinite(score_paths(problem, scoring, fixed)[0])
