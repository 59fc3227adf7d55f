"""The exact detection law on the map's cells and the floor it gives the detection objective's plans."""

from __future__ import annotations

import numpy as np
import pytest

from planner import ProblemSpec, build_problem, plan
from planner.checks import make_result
from planner.exact import DETECTED_TOLERANCE, FLOOR_KINDS, grid_detection, pick_by_exact_law
from planner.problem import Problem
from planner.result import PlanResult

from .conftest import small_problem


def _result(problem: Problem, paths: list[np.ndarray]) -> PlanResult:
    starts = np.array([p[0] for p in paths])
    refs: list[dict[str, object]] = [{"kind": "fixed"} for _ in paths]
    return make_result(problem, method="fixed", planner="joint", positions=paths, starts=starts, refs=refs, how="")


def _problem(**over: object) -> Problem:
    doc = small_problem(objective="detection", **over)
    doc["team"][0]["sensor"] = {"model": "gaussian", "sigma": 0.04, "detection_prob": 0.6}
    doc["team"][0]["start_candidates"] = [[0.3, 0.3], [0.7, 0.7], [0.1, 0.3], [0.1, 0.7]]
    return build_problem(ProblemSpec.model_validate(doc))


def test_the_grid_law_of_a_parked_robot_is_the_geometric_law_on_the_mass_of_its_disc() -> None:
    problem = _problem(information_map={"grid": [[1.0] * 10] * 10}, horizon_steps=40)
    n = problem.horizon_steps
    here = np.array([0.45, 0.55])
    far = np.array([0.05, 0.05])
    law = grid_detection(problem, _result(problem, [np.tile(here, (n, 1)), np.tile(far, (n, 1))]))
    # disc radius 0.08 around (0.45, 0.55): the centres (0.45, 0.55) and its four neighbours at 0.1 are out,
    # so one cell of 100; the far robot sits on the corner cell's centre (0.05, 0.05): one more cell
    t = np.arange(n)
    np.testing.assert_allclose(law.pos, 2 * 0.01 * (1 - 0.4 ** (t + 1)), atol=1e-12)
    assert law.detection_prob == pytest.approx(0.02 * (1 - 0.4**n))
    horizon = (n - 1) * problem.dt
    expected = 0.02 * float(np.sum(0.4 ** (t[:-1] + 1))) * problem.dt + 0.98 * horizon
    assert law.time_to_detect_s == pytest.approx(expected, rel=1e-9)


def test_the_exact_pick_returns_an_initial_path_that_beats_the_optimised_plan() -> None:
    problem = _problem(information_map={"grid": [[1.0] * 24] * 24}, horizon_steps=40)
    n = problem.horizon_steps
    step = problem.types[0].step
    parked = [np.tile([0.3, 0.3], (n, 1)), np.tile([0.7, 0.7], (n, 1))]
    line = [np.c_[0.1 + step * np.arange(n), np.full(n, y)] for y in (0.3, 0.7)]
    worse, better = _result(problem, parked), _result(problem, line)
    assert worse.success and better.success
    pick = pick_by_exact_law(problem, [("optimised", worse), ("coverage", better)])
    assert pick.kept == "coverage" and pick.result is better
    assert pick.scores["coverage"]["detected"] > pick.scores["optimised"]["detected"] + DETECTED_TOLERANCE
    assert pick.scores["coverage"]["detected"] == pytest.approx(grid_detection(problem, better).detection_prob)
    # the better plan first: it stays
    assert pick_by_exact_law(problem, [("optimised", better), ("coverage", worse)]).kept == "optimised"


def test_an_optimised_detection_plan_is_the_best_of_the_floor_by_the_exact_law() -> None:
    problem = _problem(horizon_steps=60)
    result = plan(problem)
    floor = result.info["floor"]
    assert set(floor["candidates"]) == {"optimised", *FLOOR_KINDS}
    detected = {k: v["detected"] for k, v in floor["candidates"].items()}
    top = max(detected.values())
    assert detected[floor["kept"]] >= top - DETECTED_TOLERANCE
    near = [v["time_to_detect_s"] for v in floor["candidates"].values() if v["detected"] >= top - DETECTED_TOLERANCE]
    assert floor["candidates"][floor["kept"]]["time_to_detect_s"] == min(near)
    assert grid_detection(problem, result).detection_prob == pytest.approx(detected[floor["kept"]], rel=1e-12)
    assert result.success


def test_among_candidates_detecting_about_as_much_the_earlier_finds_decide() -> None:
    grid = np.zeros((24, 24))
    grid[7, 11] = 1.0  # one cell, centre (0.479, 0.312)
    problem = _problem(information_map={"grid": grid.tolist()}, horizon_steps=40)
    n = problem.horizon_steps
    step = problem.types[0].step
    goal = np.array([11.5 / 24, 7.5 / 24])

    def drive(speed: float) -> np.ndarray:
        start = np.array([0.1, 0.3])
        d = goal - start
        k = np.minimum(np.arange(n) * speed * step, float(np.linalg.norm(d)))
        return start + k[:, None] * (d / np.linalg.norm(d))

    parked = np.tile([0.7, 0.7], (n, 1))
    fast, slow = _result(problem, [drive(1.0), parked]), _result(problem, [drive(0.5), parked])
    lf, ls = grid_detection(problem, fast), grid_detection(problem, slow)
    assert abs(lf.detection_prob - ls.detection_prob) <= DETECTED_TOLERANCE and lf.detection_prob > 0.99
    assert lf.time_to_detect_s < ls.time_to_detect_s
    assert pick_by_exact_law(problem, [("optimised", slow), ("coverage", fast)]).kept == "coverage"
    assert pick_by_exact_law(problem, [("optimised", fast), ("coverage", slow)]).kept == "optimised"


def test_a_run_out_of_time_skips_the_floor_and_says_so() -> None:
    doc = small_problem(objective="detection", horizon_steps=60)
    doc["team"][0]["sensor"] = {"model": "gaussian", "sigma": 0.04, "detection_prob": 0.6}
    doc["options"] = {"time_budget_s": 0.01}
    result = plan(build_problem(ProblemSpec.model_validate(doc)))
    assert result.status == "time_limit"
    assert result.info["floor"] == {"kept": "optimised", "skipped": "the time budget was spent"}
    assert "floor_s" not in result.timings
