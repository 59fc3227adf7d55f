"""Planning: every method, start constraints, exact motion bounds, determinism, progress and cancel."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from planner import METHODS, PlanProgress, ProblemSpec, build_problem, evaluate_plan, plan, spectral_targets
from planner.errors import InvalidProblemError
from planner.geometry import contains
from planner.motion import DiffDriveMotion
from planner.spec import PATTERNS

from .conftest import hetero_problem, small_problem


def _spec(doc: dict[str, Any], **over: Any) -> ProblemSpec:
    d = dict(doc)
    d.update(over)
    return ProblemSpec.model_validate(d)


def _assert_valid(spec: ProblemSpec, result: Any) -> None:
    """Every start in its type's allowed set, every bound exact, every position inside the domain."""
    assert result.success, result.message
    assert math.isfinite(result.ergodic_metric)
    w, h = spec.domain.width, spec.domain.height
    assert len(result.trajectories) == sum(t.count for t in spec.team)
    for tr, start in zip(result.trajectories, result.starts, strict=True):
        t = next(t for t in spec.team if t.name == tr.type_name)
        xy = tr.positions
        assert xy.shape == (spec.horizon_steps, 2)
        np.testing.assert_allclose(xy[0], start, atol=1e-12)
        assert xy[:, 0].min() >= 0 and xy[:, 0].max() <= w
        assert xy[:, 1].min() >= 0 and xy[:, 1].max() <= h
        step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        d = t.motion.max_speed * spec.dt
        assert step.max() <= d * (1 + 1e-12)
        if isinstance(t.motion, DiffDriveMotion):
            seg = np.diff(xy, axis=0)
            heading = np.arctan2(seg[:, 1], seg[:, 0])
            turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
            # the heading change into segment s is at most kappa * |segment s|
            moving = step[1:] > 1e-9 * d
            assert np.all(turn[moving] <= t.motion.max_curvature * step[1:][moving] * (1 + 1e-9) + 1e-12)
        # the start lies in the allowed set of its type
        if t.start_candidates or t.start_regions:
            in_pt = any(np.allclose(start, c, atol=1e-12) for c in t.start_candidates)
            in_reg = any(contains(np.asarray(r), start[None], tol=1e-9)[0] for r in t.start_regions)
            assert in_pt or in_reg, (tr.type_name, start)
        if tr.start_ref["kind"] == "candidate":
            np.testing.assert_allclose(start, t.start_candidates[tr.start_ref["index"]], atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_runs_and_respects_constraints(small: dict[str, Any], method: str) -> None:
    starts = [[0.05, 0.05], [0.95, 0.05]] if method == "fixed" else None
    spec = _spec(small, method=method, starts=starts)
    result = plan(spec)
    assert result.method == method
    _assert_valid(spec, result)
    if method == "fixed":
        np.testing.assert_allclose(result.starts, starts)
    if method.startswith("single"):
        assert np.allclose(result.starts, result.starts[0])


@pytest.mark.parametrize("method", METHODS)
def test_heterogeneous_team_every_method(method: str) -> None:
    starts = [[0.05, 0.05], [0.5, 0.05], [0.6, 0.1]] if method == "fixed" else None
    spec = _spec(hetero_problem(), method=method, starts=starts)
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.planner == ("pattern" if method in PATTERNS else "joint")


def test_optimized_beats_random_on_average(small: dict[str, Any]) -> None:
    rnd = [plan(_spec(small, method="single_random", seed=s)).ergodic_metric for s in range(4)]
    opt = plan(_spec(small, method="multi_optimized")).ergodic_metric
    assert opt < np.mean(rnd)
    assert opt <= min(rnd) * 1.05


def test_multi_optimized_matches_exhaustive_enumeration_on_a_tiny_instance(small: dict[str, Any]) -> None:
    # 2 robots, 3 candidates: 6 multisets; enumerate them all with the same optimiser as 'fixed'
    spec = _spec(small, method="multi_optimized", options={**small["options"], "refine_top": 6})
    best = plan(spec)
    cands = small["team"][0]["start_candidates"]
    exhaustive = []
    for i in range(3):
        for j in range(i, 3):
            s = _spec(small, method="fixed", starts=[cands[i], cands[j]])
            exhaustive.append(plan(s).ergodic_metric)
    assert best.ergodic_metric <= min(exhaustive) * 1.001
    assert best.screened == 6


def test_region_starts_are_refined_inside_the_region() -> None:
    doc = small_problem()
    doc["team"][0]["start_candidates"] = []
    # an L-shaped (non-convex) region along the bottom and left edges
    doc["team"][0]["start_regions"] = [[[0.0, 0.0], [0.6, 0.0], [0.6, 0.1], [0.1, 0.1], [0.1, 0.6], [0.0, 0.6]]]
    spec = _spec(doc)
    result = plan(spec)
    _assert_valid(spec, result)
    assert all(t.start_ref == {"kind": "region", "index": 0} for t in result.trajectories)


def test_no_start_set_means_anywhere() -> None:
    doc = small_problem()
    doc["team"][0]["start_candidates"] = []
    spec = _spec(doc, method="multi_random")
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.trajectories[0].start_ref["kind"] == "domain"


def test_deterministic_for_a_seed(small: dict[str, Any]) -> None:
    a = plan(_spec(small, method="multi_random", seed=11))
    b = plan(_spec(small, method="multi_random", seed=11))
    c = plan(_spec(small, method="multi_random", seed=12))
    np.testing.assert_array_equal(a.starts, b.starts)
    for ta, tb in zip(a.trajectories, b.trajectories, strict=True):
        np.testing.assert_array_equal(ta.positions, tb.positions)
    assert a.ergodic_metric == b.ergodic_metric
    assert not (np.array_equal(a.starts, c.starts) and a.ergodic_metric == c.ergodic_metric)


def test_progress_is_monotone_and_reaches_one(small: dict[str, Any]) -> None:
    seen: list[PlanProgress] = []
    plan(_spec(small), callback=seen.append, callback_interval_s=0.0)
    fr = [p.fraction for p in seen]
    assert len(fr) > 5
    assert fr == sorted(fr)
    assert fr[-1] == 1.0 and seen[-1].stage == "done"
    assert 0.0 <= fr[0] < 0.5


def test_callback_can_cancel(small: dict[str, Any]) -> None:
    calls = 0

    def cb(p: PlanProgress) -> None:
        nonlocal calls
        calls += 1
        if calls > 3:
            raise StopIteration

    result = plan(_spec(small), callback=cb, callback_interval_s=0.0)
    assert result.status == "cancelled"
    assert not result.success
    assert calls == 4


def test_spectral_targets_split_the_map(hetero: dict[str, Any]) -> None:
    problem = build_problem(_spec(hetero))
    parts = spectral_targets(problem)
    np.testing.assert_allclose(sum(parts), problem.phi, atol=1e-15)
    uav, ugv = (np.abs(p) / np.maximum(np.abs(problem.phi), 1e-300) for p in parts)
    # the coarsest band is shared by count and fidelity (1 UAV at p=0.8 vs 2 UGVs at p=0.95 -> ~0.25),
    # the UAV's share falls with frequency and the narrow-sensor UGVs take the finest band
    assert uav[0, 1] == pytest.approx(0.64 * 0.969**2 / (0.64 * 0.969**2 + 2 * 0.95**2 * 0.9996**2), rel=0.02)
    assert uav[0, 1] > uav[2, 2] > uav[4, 4] > uav[-1, -1]
    assert ugv[-1, -1] > 0.95


@pytest.mark.parametrize("mode", ["spectral", "joint", "auto"])
def test_heterogeneous_planner_modes(hetero: dict[str, Any], mode: str) -> None:
    spec = _spec(hetero, method="multi_random", options={**hetero["options"], "heterogeneous": mode})
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.planner == {"spectral": "spectral", "joint": "joint", "auto": "joint"}[mode]


def test_auto_screens_type_by_type_when_the_joint_start_space_is_too_large(hetero: dict[str, Any]) -> None:
    # 2 UAV candidates for 1 robot x 6 region samples for 2 robots = 2 x 21 = 42 joint assignments
    opts = {**hetero["options"], "screen_budget": 10, "refine_top": 2}
    spec = _spec(hetero, method="multi_optimized", options=opts)
    result = plan(spec)
    _assert_valid(spec, result)
    assert "type by type" in result.message
    # per type (2 + 21 multisets, each within the budget) plus the joint combinations, not 42 joint ones
    assert result.screened < 42
    joint = plan(_spec(hetero, method="multi_optimized", options={**opts, "heterogeneous": "joint"}))
    assert "type by type" not in joint.message
    assert joint.screened <= 10 + 1


def test_evaluation_of_a_plan(small: dict[str, Any]) -> None:
    spec = _spec(small)
    result = plan(spec)
    ev = evaluate_plan(spec, result)
    assert ev.coverage.shape == (spec.horizon_steps,)
    assert np.all(np.diff(ev.coverage) >= -1e-12)
    assert 0 < ev.coverage[-1] <= 1.0
    assert 0 < ev.time_to_detect_s <= (spec.horizon_steps - 1) * spec.dt
    assert 0 < ev.detection_prob <= 1


def test_evaluation_of_a_robot_that_never_sees_the_mass() -> None:
    doc = small_problem()
    # all the information in the top-right corner, a robot parked (speed tiny) bottom-left
    grid = [[0.0] * 10 for _ in range(10)]
    grid[9][9] = 1.0
    doc["information_map"] = {"grid": grid}
    doc["team"][0]["count"] = 1
    doc["team"][0]["motion"]["max_speed"] = 1e-6
    spec = _spec(doc, method="fixed", starts=[[0.05, 0.05]])
    ev = evaluate_plan(spec, plan(spec))
    assert ev.coverage[-1] == 0.0
    assert ev.detection_prob == 0.0
    assert ev.time_to_detect_s == pytest.approx((spec.horizon_steps - 1) * spec.dt)


def test_non_finite_objective_is_never_success(small: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.trajectory import Program

    original = Program.__call__
    calls = {"n": 0}

    def poisoned(self: Program, x: np.ndarray) -> tuple[float, np.ndarray]:
        calls["n"] += 1
        value, grad = original(self, x)
        return (math.nan, grad) if calls["n"] % 7 == 0 else (value, grad)

    monkeypatch.setattr(Program, "__call__", poisoned)
    result = plan(_spec(small, method="multi_random"))
    assert not result.success
    assert result.status == "failed"
    assert "non-finite" in result.message


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_random_prefers_a_point_every_type_may_use(seed: int) -> None:
    doc = hetero_problem(method="single_random", seed=seed)
    doc["team"][1]["start_candidates"] = [[0.95, 0.95]]
    result = plan(_spec(doc))
    assert result.success
    np.testing.assert_allclose(result.starts, [[0.95, 0.95]] * 3)
    assert result.trajectories[1].start_ref == {"kind": "candidate", "index": 0}


def test_single_random_without_a_common_point_uses_the_nearest_allowed_point(hetero: dict[str, Any]) -> None:
    spec = _spec(hetero, method="single_random", seed=5)
    result = plan(spec)
    _assert_valid(spec, result)
    uav, ugv1, ugv2 = result.starts
    np.testing.assert_allclose(ugv1, ugv2)
    # one of the two types drew the point; the other took its nearest allowed point
    from planner.geometry import nearest_point_in

    region = np.array(hetero["team"][1]["start_regions"][0])
    cands = np.array(hetero["team"][0]["start_candidates"])
    ugv_took_nearest = np.allclose(ugv1, nearest_point_in(region, uav), atol=1e-12)
    uav_took_nearest = np.allclose(uav, cands[np.argmin(np.linalg.norm(cands - ugv1, axis=1))], atol=1e-12)
    assert ugv_took_nearest or uav_took_nearest


@pytest.mark.parametrize("motion", ["integrator", "diff_drive"])
def test_planning_does_not_depend_on_the_length_unit(motion: str) -> None:
    """A site in metres plans like the same site on a unit square (the metric scales as 1 / (W H))."""

    def scaled(k: float) -> ProblemSpec:
        doc = small_problem(method="multi_optimized")
        doc["domain"] = {"width": 1.0 * k, "height": 1.0 * k}
        g = doc["information_map"]["gmm"]
        doc["information_map"]["gmm"] = {
            "weights": g["weights"],
            "means": [[m[0] * k, m[1] * k] for m in g["means"]],
            "covariances": [[[c * k * k for c in row] for row in cov] for cov in g["covariances"]],
        }
        t = doc["team"][0]
        t["motion"] = (
            {"model": "integrator", "max_speed": 0.02 * k}
            if motion == "integrator"
            else {"model": "diff_drive", "max_speed": 0.02 * k, "max_curvature": 10.0 / k}
        )
        t["start_candidates"] = [[x * k, y * k] for x, y in t["start_candidates"]]
        return ProblemSpec.model_validate(doc)

    unit = plan(scaled(1.0))
    site = plan(scaled(400.0))
    assert site.success and unit.success
    assert site.ergodic_metric * 400.0**2 == pytest.approx(unit.ergodic_metric, rel=1e-3)
    np.testing.assert_allclose(site.starts / 400.0, unit.starts, atol=1e-9)
    for a, b in zip(site.trajectories, unit.trajectories, strict=True):
        np.testing.assert_allclose(a.positions / 400.0, b.positions, atol=1e-3)


def test_normalized_metric_is_the_unit_square_metric(small: dict[str, Any]) -> None:
    doc = small_problem()
    doc["domain"] = {"width": 2.0, "height": 0.5}
    doc["information_map"] = {"grid": [[1.0, 2.0], [3.0, 4.0]]}
    doc["team"][0]["start_candidates"] = [[0.1, 0.1], [1.9, 0.4]]
    result = plan(_spec(doc))
    assert result.ergodic_metric_normalized == pytest.approx(result.ergodic_metric * 1.0)
    assert result.to_dict()["ergodic_metric_normalized"] == pytest.approx(result.ergodic_metric)
    doc["domain"] = {"width": 200.0, "height": 50.0}
    doc["team"][0]["start_candidates"] = [[10.0, 10.0], [190.0, 40.0]]
    doc["team"][0]["motion"]["max_speed"] = 2.0
    big = plan(_spec(doc))
    assert big.ergodic_metric_normalized == pytest.approx(result.ergodic_metric_normalized, rel=1e-3)
    assert big.ergodic_metric == pytest.approx(result.ergodic_metric / 1e4, rel=1e-3)


def test_single_random_of_one_type_draws_regions_as_well_as_points() -> None:
    doc = small_problem(method="single_random")
    doc["team"][0]["start_candidates"] = [[0.05, 0.05]]
    doc["team"][0]["start_regions"] = [[[0.6, 0.6], [0.9, 0.6], [0.9, 0.9], [0.6, 0.9]]]
    doc["options"] = {**doc["options"], "max_iterations": 5, "levels": 1}
    kinds = {plan(_spec(doc, seed=s)).trajectories[0].start_ref["kind"] for s in range(12)}
    assert kinds == {"candidate", "region"}


def test_status_says_whether_the_iteration_limit_stopped_the_run() -> None:
    doc = small_problem(method="fixed", starts=[[0.05, 0.05], [0.95, 0.05]], horizon_steps=30, n_coefficients=4)
    doc["options"] = {"max_iterations": 3, "levels": 1}
    short = plan(_spec(doc))
    assert short.success and short.status == "max_iterations"
    doc["options"] = {"max_iterations": 20000, "levels": 1}
    long = plan(_spec(doc))
    assert long.success and long.status == "converged"
    assert long.ergodic_metric < short.ergodic_metric


# ---- objectives, robustness, work accounting ----------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_every_method_plans_for_detection(method: str) -> None:
    starts = [[0.05, 0.05], [0.5, 0.05], [0.6, 0.1]] if method == "fixed" else None
    spec = _spec(hetero_problem(objective="detection"), method=method, starts=starts)
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.objective == "detection"
    assert set(result.objective_terms) == {"detection", "ergodic"}
    ergodic_weight = spec.options.ergodic_weight
    expected = result.objective_terms["detection"] + ergodic_weight * result.objective_terms["ergodic"]
    assert result.objective_value == pytest.approx(expected)
    assert 0 < result.objective_terms["detection"] < 1


def test_the_detection_objective_finds_targets_sooner_than_the_ergodic_one() -> None:
    doc = small_problem(method="multi_optimized", horizon_steps=200)
    erg = plan(_spec(doc))
    det_spec = _spec(doc, objective="detection")
    det = plan(det_spec)
    assert erg.objective == "ergodic" and erg.objective_terms.keys() == {"ergodic"}
    assert erg.objective_value == pytest.approx(erg.ergodic_metric_normalized)
    ev_erg, ev_det = evaluate_plan(det_spec, erg), evaluate_plan(det_spec, det)
    assert ev_det.time_to_detect_s < ev_erg.time_to_detect_s
    assert ev_det.detected_50 > ev_erg.detected_50


@pytest.mark.parametrize("objective", ["ergodic", "detection"])
@pytest.mark.parametrize("make", [small_problem, hetero_problem])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optimised_methods_never_lose_to_single_random(objective: str, make: Any, seed: int) -> None:
    doc = make(objective=objective, seed=seed)
    doc["options"] = {**doc["options"], "screen_budget": 6, "refine_top": 2}
    rnd = plan(_spec(doc, method="single_random"))
    for method in ("single_optimized", "multi_optimized"):
        opt = plan(_spec(doc, method=method))
        assert opt.success
        assert opt.objective_value <= rnd.objective_value * (1 + 1e-12), method


def test_single_random_is_planned_inside_multi_optimized_exactly_as_alone(small: dict[str, Any]) -> None:
    # a budget of one screened assignment: the protected single_random candidate must win or tie, and when it
    # wins its paths are bit-identical to the single_random run's
    doc = dict(small, seed=5)
    doc["options"] = {**small["options"], "screen_budget": 1, "refine_top": 1, "screen_iterations": 1}
    rnd = plan(_spec(doc, method="single_random"))
    opt = plan(_spec(doc, method="multi_optimized"))
    assert opt.objective_value <= rnd.objective_value
    if np.allclose(opt.starts, rnd.starts):
        for a, b in zip(opt.trajectories, rnd.trajectories, strict=True):
            np.testing.assert_array_equal(a.positions, b.positions)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("mode", ["joint", "spectral", "auto"])
def test_the_progress_estimate_is_the_work_done(method: str, mode: str) -> None:
    starts = [[0.05, 0.05], [0.5, 0.05], [0.6, 0.1]] if method == "fixed" else None
    doc = hetero_problem(method=method, starts=starts)
    doc["options"] = {**doc["options"], "heterogeneous": mode, "screen_budget": 8 if mode == "auto" else 100}
    seen: list[PlanProgress] = []
    result = plan(_spec(doc), callback=seen.append, callback_interval_s=0.0)
    work = result.info["work"]
    # every stage did what it declared (a coordinate-descent search is elastic: its declaration follows it)
    assert work["overflow"] == 0 and work["shortfall"] == 0
    assert work["planned"] == sum(work["stages"].values())
    fr = [p.fraction for p in seen]
    assert fr == sorted(fr) and fr[-1] == 1.0
    # just before the end the bar is near its end: the estimate is not far off
    assert fr[-2] >= 0.95


def test_n_coefficients_auto_is_sized_to_the_smallest_footprint() -> None:
    from planner import auto_n_coefficients

    doc = hetero_problem(n_coefficients="auto")
    problem = build_problem(_spec(doc))
    # UGV: sigma 0.01 -> disc 0.02 -> 1.25 / 0.02 + 1 = 64
    assert problem.basis.K == auto_n_coefficients(1.0, 1.0, 0.02) == 64
    assert auto_n_coefficients(2200.0, 1800.0, 12.0) == 128
    assert auto_n_coefficients(1.0, 1.0, 0.5) == 10
    doc["options"] = {**doc["options"], "max_iterations": 10, "levels": 1}
    result = plan(_spec(doc, method="multi_random"))
    assert result.success and result.n_coefficients == 64
    assert result.to_dict()["n_coefficients"] == 64


def test_a_time_budget_returns_a_valid_plan_marked_time_limit(small: dict[str, Any]) -> None:
    doc = dict(small)
    doc["options"] = {**small["options"], "time_budget_s": 1e-3, "max_iterations": 5000}
    spec = _spec(doc)
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.status == "time_limit"
    assert result.iterations < 200


def test_levels_stop_on_their_tolerance(small: dict[str, Any]) -> None:
    doc = dict(small, method="fixed", starts=[[0.05, 0.05], [0.95, 0.05]])
    doc["options"] = {"max_iterations": 5000, "levels": 2, "tolerance": 1e-3}
    result = plan(_spec(doc))
    assert result.status == "converged"
    assert result.iterations < 2000
    assert result.info["initial_paths"][0] in ("random", "sweep", "prefix", "tour")


@pytest.mark.parametrize("kind", ["random", "sweep", "prefix", "tour"])
def test_each_initial_path_alone(kind: str) -> None:
    doc = hetero_problem(method="multi_random")
    doc["options"] = {**doc["options"], "initial_paths": [kind]}
    spec = _spec(doc)
    result = plan(spec)
    _assert_valid(spec, result)
    assert result.info["initial_paths"] == [kind]


def test_start_variables_move_about_one_step_per_unit() -> None:
    from planner.trajectory import StartVar

    tri = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    sv = StartVar.at(tri, np.array([33.0, 33.0]), unit=2.0)
    base = sv.value()
    moved = [np.linalg.norm(sv.value(sv.zeta + e) - base) for e in np.eye(3)]
    assert 0.5 < max(moved) < 2.0


def test_plan_leaves_its_problem_unchanged_and_a_seed_override_is_the_seed(small: dict[str, Any]) -> None:
    problem = build_problem(_spec(small, method="multi_random", seed=3))
    overridden = plan(problem, seed=11)
    assert problem.seed == 3 and problem.spec.seed == 3
    direct = plan(_spec(small, method="multi_random", seed=11))
    np.testing.assert_array_equal(overridden.starts, direct.starts)
    for a, b in zip(overridden.trajectories, direct.trajectories, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)


def test_an_unknown_method_is_an_invalid_problem(small: dict[str, Any]) -> None:
    with pytest.raises(InvalidProblemError, match="unknown method 'best'.*multi_optimized"):
        plan(_spec(small), method="best")


def test_a_cancelled_result_carries_the_problems_fields(small: dict[str, Any]) -> None:
    def stop(_: PlanProgress) -> None:
        raise StopIteration

    result = plan(_spec(small), callback=stop, callback_interval_s=0.0)
    assert result.status == "cancelled" and result.trajectories == [] and result.starts.shape == (0, 2)
    assert result.n_coefficients == 6 and result.objective == "ergodic" and len(result.times_s) == 120


def test_a_stop_asked_for_after_the_work_is_done_returns_the_plan(small: dict[str, Any]) -> None:
    def stop_when_done(progress: PlanProgress) -> None:
        if progress.stage == "done":
            raise StopIteration

    result = plan(_spec(small, method="multi_random"), callback=stop_when_done, callback_interval_s=0.0)
    assert result.success and result.status != "cancelled"
