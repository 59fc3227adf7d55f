"""The ``metrics`` of a plan: ergodic metric, detection (POS(t)) and the baselines it is compared with.

:func:`plan_metrics` is what every ``plan-search`` job and ``ergosar plan-site`` report:

- ``ergodic_metric`` / ``ergodic_metric_normalized``: the plan's (footprint-aware) ergodic metric, and the
  same times ``width x height`` (m^2), its value on the unit square;
- ``coverage``: :func:`planner.evaluate_plan`'s summary (coverage and POS curves, per-robot figures);
- ``detection``: the search-and-rescue figures of the plan (:func:`detection_summary`): POS(t), the
  expected time to first detection and the shares detected by 25 / 50 / 100% of the horizon, with the
  sensor model they were computed with;
- ``baselines``: the same numbers for what a user would compare the plan with, from the same problem:
  ``single_random`` (objective ``ergodic``, one random start for the team, a small solver budget:
  :data:`BASELINE_MAX_ITERATIONS`, :data:`BASELINE_TIME_BUDGET_S`) and ``lawnmower`` (a boustrophedon sweep
  of the box holding 90% of the map's mass, from the plan's own starts, :func:`planner.plan_lawnmower`);
- ``ergodic_metric_single_random``: the ``single_random`` baseline's ergodic metric (``None`` without it).

Targets are drawn from the information map with a fixed seed, so the plan and its baselines are scored on
the same targets.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from planner import Evaluation, PlanProgress, PlanResult, Problem, ProblemSpec

BASELINE_MAX_ITERATIONS = 100
"""Cap on the finest-level L-BFGS iterations of the ``single_random`` baseline (it is for comparison)."""
BASELINE_TIME_BUDGET_S = 30.0
"""Wall-clock cap of the ``single_random`` baseline (seconds)."""
N_TARGETS = 10_000
"""Monte-Carlo targets drawn from the map to score a plan (the same draw for the plan and its baselines)."""

DETECTION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "detection of targets drawn from the information map (planner.evaluate_plan)",
    "properties": {
        "t_s": {"type": "array", "items": {"type": "number"}, "description": "seconds from the start"},
        "pos": {
            "type": "array",
            "items": {"type": "number", "minimum": 0, "maximum": 1},
            "description": "probability of success POS(t): expected share of targets detected by t_s",
        },
        "time_to_detect_s": {
            "type": "number",
            "description": "expected time to the first detection, undetected targets counted at the horizon (s)",
        },
        "detected_25": {"type": "number", "description": "share detected by 25% of the horizon (0..1)"},
        "detected_50": {"type": "number", "description": "share detected by half the horizon (0..1)"},
        "detected_100": {"type": "number", "description": "share detected by the horizon (0..1)"},
        "horizon_s": {"type": "number"},
        "n_targets": {"type": "integer"},
        "sensor_model": {
            "type": "array",
            "description": "per robot type: sensor, detection radius (m) and detection probability per sample",
            "items": {"type": "object"},
        },
    },
}

METRICS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "objective": {"type": "string", "enum": ["ergodic", "detection"], "description": "what the plan minimised"},
        "n_coefficients": {"type": "integer", "description": "K the plan used ('auto' resolved)"},
        "ergodic_metric": {"type": "number"},
        "ergodic_metric_single_random": {"type": ["number", "null"]},
        "ergodic_metric_normalized": {
            "type": "number",
            "description": "ergodic_metric x width x height (m^2): the same plan's metric on the unit square",
        },
        "coverage": {"type": "object", "description": "planner.evaluate_plan: coverage over time"},
        "detection": DETECTION_SCHEMA,
        "no_go": {
            "type": "object",
            "description": "the planner's no-go report: zones, dropped_mass (information closed to every type), "
            "reachable_mass per type",
        },
        "prior": {
            "enum": ["damage", "buildings", "uniform"],
            "description": "what the information map was built from: damage classes, unlabelled buildings, uniform",
        },
        "baselines": {
            "type": "object",
            "description": "single_random (ergodic objective, small budget) and lawnmower (sweep of the 90%-mass "
            "box from the plan's starts): method, status, ergodic_metric, detection",
            "additionalProperties": {
                "type": "object",
                "properties": {
                    "method": {"type": "string"},
                    "status": {"type": "string"},
                    "ergodic_metric": {"type": "number"},
                    "wall_s": {"type": "number"},
                    "detection": DETECTION_SCHEMA,
                },
            },
        },
    },
}


def sensor_model(spec: ProblemSpec, evaluation: Evaluation) -> list[dict[str, Any]]:
    """Per robot type: the sensor of the problem and the detection radius / probability the evaluator used.

    ``radius_m`` is ``2 sigma`` for a Gaussian sensor and the coverage radius for a point sensor (domain
    units: metres for a site); ``detection_prob`` is per sample (every ``dt`` seconds) inside that disc.
    """
    by_type = {r.type_name: r for r in evaluation.robots}
    out = []
    for t in spec.team:
        ev = by_type.get(t.name)
        entry: dict[str, Any] = {"type": t.name, "model": t.sensor.model}
        sigma = getattr(t.sensor, "sigma", None)
        if sigma is not None:
            entry["sigma_m"] = float(sigma)
        if ev is not None:
            entry["radius_m"] = float(ev.sensor_radius)
            entry["detection_prob"] = float(ev.sensor_detection_prob)
        out.append(entry)
    return out


def detection_summary(spec: ProblemSpec, evaluation: Evaluation) -> dict[str, Any]:
    """The detection figures of one evaluated plan (keys of :data:`DETECTION_SCHEMA`)."""
    d = evaluation.to_dict()
    return {
        "t_s": d["times_s"],
        "pos": d["pos"],
        "time_to_detect_s": float(evaluation.time_to_detect_s),
        "time_to_detect_fraction": d["time_to_detect_fraction"],
        "detected_25": evaluation.detected_25,
        "detected_50": evaluation.detected_50,
        "detected_100": evaluation.detected_100,
        "horizon_s": evaluation.horizon_s,
        "n_targets": evaluation.n_targets,
        "sensor_model": sensor_model(spec, evaluation),
    }


def _baseline_entry(spec: ProblemSpec, problem: Problem, result: PlanResult) -> dict[str, Any]:
    from planner import evaluate_plan

    entry: dict[str, Any] = {"method": result.method, "status": result.status, "wall_s": float(result.wall_s)}
    if result.status == "failed":
        entry["message"] = result.message
        return entry
    entry["ergodic_metric"] = float(result.ergodic_metric)
    entry["detection"] = detection_summary(spec, evaluate_plan(problem, result, n_targets=N_TARGETS))
    return entry


def single_random_spec(spec: ProblemSpec) -> ProblemSpec:
    """The ``single_random`` baseline's problem: objective ``ergodic``, a small budget, no given starts."""
    budget = BASELINE_TIME_BUDGET_S
    if spec.options.time_budget_s is not None:
        budget = min(budget, spec.options.time_budget_s)
    options = spec.options.model_copy(
        update={"max_iterations": min(spec.options.max_iterations, BASELINE_MAX_ITERATIONS), "time_budget_s": budget}
    )
    return spec.model_copy(
        update={"method": "single_random", "starts": None, "objective": "ergodic", "options": options}
    )


def plan_metrics(
    spec: ProblemSpec,
    result: PlanResult,
    *,
    single_random: bool = True,
    callback: Callable[[PlanProgress], None] | None = None,
) -> dict[str, Any]:
    """The ``metrics`` of a plan (module docstring).

    Parameters
    ----------
    spec, result
        The problem and its plan.
    single_random
        Plan the ``single_random`` baseline (the lawnmower is always computed: it costs no optimisation).
        When the plan itself is an ergodic ``single_random`` plan, it is its own baseline.
    callback
        Progress of the baseline's planner (it may raise ``StopIteration`` to cancel).

    Raises
    ------
    StopIteration
        The callback cancelled the baseline.
    """
    import planner

    problem = planner.build_problem(spec)  # the map, team and horizon every evaluation below shares
    evaluation = planner.evaluate_plan(problem, result, n_targets=N_TARGETS)
    baselines: dict[str, Any] = {}
    metric_random: float | None = None
    if single_random:
        if spec.method == "single_random" and spec.objective == "ergodic":
            base_spec, base = spec, result
        else:
            base_spec = single_random_spec(spec)
            base = planner.plan_spec(base_spec, callback=callback)
            if base.status == "cancelled":
                raise StopIteration
        baselines["single_random"] = _baseline_entry(base_spec, problem, base)
        if base.status != "failed":
            metric_random = float(base.ergodic_metric)
    baselines["lawnmower"] = _baseline_entry(spec, problem, planner.plan_lawnmower(problem, starts=result.starts))
    return {
        "objective": spec.objective,
        "n_coefficients": int(result.n_coefficients),
        "ergodic_metric": float(result.ergodic_metric),
        "ergodic_metric_single_random": metric_random,
        "ergodic_metric_normalized": float(result.ergodic_metric_normalized),
        "coverage": evaluation.to_dict(),
        "detection": detection_summary(spec, evaluation),
        "baselines": baselines,
    }


def summary_line(metrics: dict[str, Any]) -> str:
    """One line for a person: detection of the plan and of its baselines."""
    det = metrics.get("detection") or {}
    parts = [
        f"detected {det.get('detected_50', 0.0):.1%} by half the horizon, {det.get('detected_100', 0.0):.1%} by "
        f"the horizon, expected time to detect {det.get('time_to_detect_s', 0.0):.0f} s"
    ]
    for name, b in (metrics.get("baselines") or {}).items():
        bd = b.get("detection")
        if bd:
            parts.append(f"{name} {bd['detected_100']:.1%} / {bd['time_to_detect_s']:.0f} s")
    return "; ".join(parts)
