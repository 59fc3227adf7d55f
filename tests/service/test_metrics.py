"""The metrics of a plan (detection and the baselines) and the viewer's curves, in process, on a small problem."""

from __future__ import annotations

import time
from typing import Any

import pytest

import planner
from planner.report import detection_curves, metric_rows, plan_metrics, single_random_spec
from planner.spec import PATTERNS
from service.processes.inputs import PlanOptions


def _spec(**over: Any) -> planner.ProblemSpec:
    doc: dict[str, Any] = {
        "domain": {"width": 200.0, "height": 150.0},
        "information_map": {
            "gmm": {
                "weights": [0.6, 0.4],
                "means": [[70.0, 60.0], [140.0, 100.0]],
                "covariances": [[[300.0, 0.0], [0.0, 300.0]], [[200.0, 0.0], [0.0, 400.0]]],
            },
            "resolution": 40,
        },
        "n_coefficients": 8,
        "horizon_steps": 61,
        "team": [
            {
                "name": "uav",
                "count": 2,
                "motion": {"model": "integrator", "max_speed": 3.0},
                "sensor": {"model": "gaussian", "sigma": 5.0, "detection_prob": 0.9},
                "start_candidates": [[5.0, 5.0], [195.0, 5.0], [100.0, 145.0]],
            }
        ],
        "objective": "detection",
        "seed": 2,
        "options": {"max_iterations": 20, "levels": 1, "screen_iterations": 5, "screen_budget": 4, "refine_top": 1},
    }
    doc.update(over)
    return planner.ProblemSpec.model_validate(doc)


@pytest.fixture(scope="module")
def planned() -> tuple[planner.ProblemSpec, planner.PlanResult, dict[str, Any]]:
    spec = _spec()
    result = planner.plan_spec(spec)
    return spec, result, plan_metrics(spec, result)


def _check_detection(det: dict[str, Any], horizon_s: float) -> None:
    pos = det["pos"]
    assert len(pos) == len(det["t_s"]) > 10
    assert det["t_s"][0] == 0 and det["t_s"][-1] == pytest.approx(horizon_s)
    assert all(b >= a for a, b in zip(pos, pos[1:], strict=False)) and 0 <= pos[0] and pos[-1] <= 1
    assert 0 <= det["detected_25"] <= det["detected_50"] <= det["detected_100"] <= 1
    assert det["detected_100"] == pytest.approx(pos[-1], abs=1e-6)
    # undetected targets count at the horizon: the expectation lies between 0 and the horizon, and it can
    # only be as short as the detected share allows
    assert (1 - det["detected_100"]) * horizon_s <= det["time_to_detect_s"] <= horizon_s
    assert det["sensor_model"] == [
        {
            "type": "uav",
            "model": "gaussian",
            "altitude_m": None,
            "gsd_m": None,
            "swath_m": None,
            "pixels_on_target": None,
            "sigma_m": 5.0,
            "radius_m": 10.0,
            "detection_prob": 0.9,
            "sweep_width_m": pytest.approx(det["sensor_model"][0]["sweep_width_m"]),
        }
    ]
    assert 0 < det["sensor_model"][0]["sweep_width_m"] < 20.0


def test_metrics_carry_detection_and_the_baselines(
    planned: tuple[planner.ProblemSpec, planner.PlanResult, dict[str, Any]],
) -> None:
    spec, result, m = planned
    assert m["objective"] == "detection" and m["n_coefficients"] == 8
    assert m["ergodic_metric"] == pytest.approx(result.ergodic_metric)
    assert set(m["baselines"]) == {"single_random", "lawnmower", "pattern"}
    _check_detection(m["detection"], 60.0)
    for name, b in m["baselines"].items():
        assert b["method"] == name or name == "pattern", name
        assert b["status"] != "failed" and b["ergodic_metric"] > 0, name
        _check_detection(b["detection"], 60.0)
    # the pattern baseline: the best of the four IAMSAR patterns from the plan's starts, by E[TTD]
    pattern = m["baselines"]["pattern"]
    assert set(pattern["patterns"]) == set(PATTERNS) and pattern["method"] in pattern["patterns"]
    assert pattern["detection"]["time_to_detect_s"] == pytest.approx(min(pattern["patterns"].values()))
    assert m["ergodic_metric_single_random"] == m["baselines"]["single_random"]["ergodic_metric"]
    assert m["detection"]["detected_100"] > 0
    # the plan and its baselines are scored on the same targets: the same plan scores the same
    again = plan_metrics(spec, result, single_random=False)
    assert again["detection"] == m["detection"] and set(again["baselines"]) == {"lawnmower", "pattern"}
    assert again["baselines"]["pattern"] == {
        **m["baselines"]["pattern"],
        "wall_s": again["baselines"]["pattern"]["wall_s"],
    }
    assert again["ergodic_metric_single_random"] is None


def test_baselines_past_the_deadline_are_left_out_and_named(
    planned: tuple[planner.ProblemSpec, planner.PlanResult, dict[str, Any]],
) -> None:
    spec, result, m = planned
    assert m["cut"] == []  # no deadline: nothing left out
    late = plan_metrics(spec, result, deadline=time.monotonic() - 1.0)
    assert late["baselines"] == {} and late["detection"] == m["detection"]
    assert [c.split(" (")[0] for c in late["cut"]] == [
        "baseline single_random",
        "baseline lawnmower",
        "baseline pattern",
    ]
    # a deadline that leaves room for the first pattern only: the others are named
    first = planner.report.best_pattern_baseline(spec, planner.problem.build_problem(spec), result, time.monotonic())
    assert list(first["patterns"]) == [PATTERNS[0]]


def test_lawnmower_starts_where_the_plan_starts(
    planned: tuple[planner.ProblemSpec, planner.PlanResult, dict[str, Any]],
) -> None:
    spec, result, _ = planned
    mower = planner.plan_lawnmower(spec, starts=result.starts)
    assert mower.starts.tolist() == result.starts.tolist()


def test_single_random_baseline_is_ergodic_and_small() -> None:
    spec = _spec(options={"max_iterations": 1000, "time_budget_s": 5.0})
    base = single_random_spec(spec)
    assert base.method == "single_random" and base.objective == "ergodic" and base.starts is None
    assert base.options.max_iterations == 100 and base.options.time_budget_s == 5.0
    assert single_random_spec(_spec()).options.time_budget_s == 30.0


def test_viewer_curves_plan_then_baselines(
    planned: tuple[planner.ProblemSpec, planner.PlanResult, dict[str, Any]],
) -> None:
    _, _, m = planned
    title, curves = detection_curves(m, "multi_optimized")
    assert title.startswith("Probability of success")
    assert [c["label"] for c in curves] == [
        "plan (multi_optimized, objective detection)",
        "single_random (ergodic)",
        "lawnmower sweep",
        f"best IAMSAR pattern ({m['baselines']['pattern']['method']})",
    ]
    assert (
        curves[0]["pos"] == m["detection"]["pos"]
        and curves[2]["pos"] == m["baselines"]["lawnmower"]["detection"]["pos"]
    )
    rows = {r["label"]: r["value"] for r in metric_rows(m, {"method": "multi_optimized"})}
    assert rows["objective"] == "detection"
    assert rows["detected by the horizon"] == m["detection"]["detected_100"]
    assert rows["expected time to detect, lawnmower"] == m["baselines"]["lawnmower"]["detection"]["time_to_detect_s"]
    assert rows["detected by the horizon, pattern"] == m["baselines"]["pattern"]["detection"]["detected_100"]
    # results without detection (older jobs) fall back to the coverage curve
    title, curves = detection_curves({"coverage": m["coverage"]}, "multi_optimized")
    assert title.startswith("Coverage") and len(curves) == 1


def test_service_options_objective_and_basis() -> None:
    opts = PlanOptions()
    assert opts.objective == "detection" and opts.n_coefficients == "auto"
    assert PlanOptions(n_coefficients=128).n_coefficients == 128
    for bad in ({"n_coefficients": 129}, {"n_coefficients": 1}, {"n_coefficients": "many"}, {"time_budget_s": 0}):
        with pytest.raises(ValueError):
            PlanOptions.model_validate(bad)
    with pytest.raises(ValueError):
        PlanOptions.model_validate({"time_budget_s": 4000})
    with pytest.raises(ValueError):
        PlanOptions.model_validate({"objective": "coverage"})
    solver = PlanOptions(ergodic_weight=3.0, time_budget_s=20).solver_options()
    assert solver == {"ergodic_weight": 3.0, "time_budget_s": 20.0}
