"""A plan's report: the ``metrics`` document (ergodic metric, detection POS(t), baselines) and its curves.

Pure planner data (numpy, no geography, no I/O, no JSON schema: the service publishes the schema of the
same document). :func:`plan_metrics` is what every ``plan-search`` job, ``ergosar plan-site`` and the
pipeline of :mod:`geo.pipeline` report:

- ``ergodic_metric`` / ``ergodic_metric_normalized``: the plan's (footprint-aware) ergodic metric, and the
  same times ``width x height`` (m^2), its value on the unit square;
- ``coverage``: :func:`planner.evaluate_plan`'s summary (coverage and POS curves, per-robot figures);
- ``detection``: the search-and-rescue figures of the plan (:func:`detection_summary`): POS(t), the
  expected time to first detection (seconds) and the shares detected by 25 / 50 / 100% of the horizon,
  with the sensor model they were computed with;
- ``baselines``: the same numbers for what a user would compare the plan with, from the same problem:
  ``single_random`` (objective ``ergodic``, one random start for the team, a small solver budget:
  :data:`BASELINE_MAX_ITERATIONS`, :data:`BASELINE_TIME_BUDGET_S`) and ``lawnmower`` (a boustrophedon sweep
  of the box holding 90% of the map's mass, from the plan's own starts, :func:`planner.plan_lawnmower`) and
  ``pattern`` (the best of the IAMSAR patterns from the plan's own starts, :func:`best_pattern_baseline`:
  ``method`` names it, ``patterns`` holds every pattern's expected time to detect);
- ``ergodic_metric_single_random``: the ``single_random`` baseline's ergodic metric (``None`` without it);
- with effort already spent (``spec.searched``): ``searched`` (:meth:`planner.searched.SearchedUpdate.report`:
  ``probability_searched`` and per feature its ``probability`` and ``share``) and ``detection_cumulative``
  (:func:`cumulative_detection`: POS(t) of the search so far plus this plan, on the prior). The plan's own
  ``detection`` and ``coverage`` are on the posterior.

Targets are drawn from the information map with a fixed seed, so the plan and its baselines are scored on
the same targets. :func:`detection_curves` and :func:`metric_rows` turn that document into the curves and
the table a person reads (the map viewer, ``ergosar plot``); :func:`summary_line` into one line.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from planner.evaluate import Evaluation, evaluate_plan
from planner.lawnmower import plan_lawnmower
from planner.methods import plan_spec
from planner.patterns.plan import best_pattern
from planner.problem import Problem, build_problem, sweep_width
from planner.result import PlanProgress, PlanResult
from planner.spec import PATTERNS, ProblemSpec, sensor_footprint_of, with_altitudes

BASELINE_MAX_ITERATIONS = 100
"""Cap on the finest-level L-BFGS iterations of the ``single_random`` baseline (it is for comparison)."""
BASELINE_TIME_BUDGET_S = 30.0
"""Wall-clock cap of the ``single_random`` baseline (seconds)."""
BASELINE_MIN_LEFT_S = 2.0
"""Fewest seconds left before :func:`plan_metrics`'s deadline to plan the ``single_random`` baseline."""
BASELINE_LEFT_SHARE = 0.5
"""Largest share of the seconds left before :func:`plan_metrics`'s deadline the ``single_random`` baseline's
budget may take (its penalty raising may run a little past its budget)."""
N_TARGETS = 10_000
"""Monte-Carlo targets drawn from the map to score a plan (the same draw for the plan and its baselines)."""
BASELINE_LABELS: dict[str, str] = {
    "single_random": "single_random (ergodic)",
    "lawnmower": "lawnmower sweep",
    "pattern": "best IAMSAR pattern",
}
"""The baselines of :func:`plan_metrics`, in the order people read them, with their curve labels."""


SENSOR_FIGURES: tuple[str, ...] = ("altitude_m", "gsd_m", "swath_m", "pixels_on_target")
"""The camera figures every ``sensor_model`` entry carries (``None`` for sensors without a camera)."""


def sensor_model(spec: ProblemSpec, evaluation: Evaluation) -> list[dict[str, Any]]:
    """Per robot type: the sensor of the problem and the detection radius / probability the evaluator used.

    ``radius_m`` is ``2 sigma`` for a Gaussian sensor, the coverage radius for a point sensor and half the
    swath for a camera (domain units: metres for a site); ``detection_prob`` is per sample (every ``dt``
    seconds) inside that disc. ``altitude_m`` (m above the ground), ``gsd_m`` (m per pixel), ``swath_m`` (m)
    and ``pixels_on_target`` are a camera's (:mod:`planner.sensors.camera`), ``None`` for other sensors;
    ``sweep_width_m`` is the effective sweep width of a full-speed pass (:func:`planner.sweep_width`).
    """
    by_type = {r.type_name: r for r in evaluation.robots}
    out = []
    for ti, t in enumerate(spec.team):
        ev = by_type.get(t.name)
        fp = sensor_footprint_of(spec, t.sensor)
        entry: dict[str, Any] = {"type": t.name, "model": t.sensor.model}
        for key in SENSOR_FIGURES:
            entry[key] = fp.figures.get(key)
        for key, value in fp.figures.items():
            entry.setdefault(key, value)
        entry["radius_m"] = float(ev.sensor_radius) if ev is not None else fp.radius
        entry["detection_prob"] = float(ev.sensor_detection_prob) if ev is not None else fp.detection_prob
        entry["sweep_width_m"] = sweep_width(spec, ti)
        out.append(entry)
    return out


def detection_figures(evaluation: Evaluation) -> dict[str, float]:
    """The scalar detection figures of one evaluated plan.

    ``detected_25`` / ``detected_50`` / ``detected_100``: POS at 25%, 50% and 100% of the horizon (0..1);
    ``time_to_detect_s``: expected time to the first detection, undetected targets counted at the horizon
    (seconds).
    """
    return {
        "detected_25": float(evaluation.detected_25),
        "detected_50": float(evaluation.detected_50),
        "detected_100": float(evaluation.detected_100),
        "time_to_detect_s": float(evaluation.time_to_detect_s),
    }


def detection_summary(spec: ProblemSpec, evaluation: Evaluation) -> dict[str, Any]:
    """The detection figures of one evaluated plan: POS(t) (``t_s`` seconds, ``pos`` 0..1) and more.

    The service publishes the JSON schema of these keys (its ``DETECTION_SCHEMA``).
    """
    d = evaluation.to_dict()
    figures = detection_figures(evaluation)
    return {
        "t_s": d["times_s"],
        "pos": d["pos"],
        "time_to_detect_s": figures["time_to_detect_s"],
        "time_to_detect_fraction": d["time_to_detect_fraction"],
        "detected_25": figures["detected_25"],
        "detected_50": figures["detected_50"],
        "detected_100": figures["detected_100"],
        "horizon_s": evaluation.horizon_s,
        "n_targets": evaluation.n_targets,
        "sensor_model": sensor_model(spec, evaluation),
    }


def _baseline_entry(spec: ProblemSpec, problem: Problem, result: PlanResult) -> dict[str, Any]:
    entry: dict[str, Any] = {"method": result.method, "status": result.status, "wall_s": float(result.wall_s)}
    if result.status == "failed":
        entry["message"] = result.message
        return entry
    entry["ergodic_metric"] = float(result.ergodic_metric)
    entry["detection"] = detection_summary(spec, evaluate_plan(problem, result, n_targets=N_TARGETS))
    return entry


def best_pattern_baseline(
    spec: ProblemSpec, problem: Problem, result: PlanResult, deadline: float | None = None
) -> dict[str, Any]:
    """The ``pattern`` baseline: every IAMSAR pattern from the plan's starts, the one with the lowest expected
    time to detect on the plan's targets (its entry as for the other baselines, ``method`` its name, and
    ``patterns``: each pattern's expected time to detect in seconds, ``None`` for a failed one).

    Patterns are geometry: no optimisation, one evaluation each. ``deadline`` (``time.monotonic()``
    seconds): the patterns that would end past it are left out (:func:`planner.patterns.plan.best_pattern`).
    """
    evaluations: dict[int, Evaluation] = {}

    def score(res: PlanResult) -> float:
        ev = evaluate_plan(problem, res, n_targets=N_TARGETS)
        evaluations[id(res)] = ev
        return float(ev.time_to_detect_s)

    best, scores = best_pattern(problem, result.starts, score, deadline=deadline)
    entry: dict[str, Any] = {"method": best.method, "status": best.status, "wall_s": float(best.wall_s)}
    if best.status == "failed":
        entry["message"] = best.message
    else:
        entry["ergodic_metric"] = float(best.ergodic_metric)
        ev = evaluations.get(id(best)) or evaluate_plan(problem, best, n_targets=N_TARGETS)
        entry["detection"] = detection_summary(spec, ev)
    entry["patterns"] = {name: (v if math.isfinite(v) else None) for name, v in scores.items()}
    return entry


def single_random_spec(spec: ProblemSpec, max_budget_s: float = math.inf) -> ProblemSpec:
    """The ``single_random`` baseline's problem: objective ``ergodic``, a small budget (at most the plan's and
    ``max_budget_s`` seconds), no given starts.
    """
    budget = min(BASELINE_TIME_BUDGET_S, max_budget_s)
    if spec.options.time_budget_s is not None:
        budget = min(budget, spec.options.time_budget_s)
    options = spec.options.model_copy(
        update={"max_iterations": min(spec.options.max_iterations, BASELINE_MAX_ITERATIONS), "time_budget_s": budget}
    )
    return spec.model_copy(
        update={"method": "single_random", "starts": None, "objective": "ergodic", "options": options}
    )


def plans_single_random(spec: ProblemSpec, single_random: bool = True) -> bool:
    """Whether :func:`plan_metrics` runs the planner again for the ``single_random`` baseline.

    Not when it is not wanted, nor when the plan is itself an ergodic ``single_random`` plan (its own
    baseline).
    """
    return single_random and not (spec.method == "single_random" and spec.objective == "ergodic")


def plan_metrics(
    spec: ProblemSpec,
    result: PlanResult,
    *,
    single_random: bool = True,
    callback: Callable[[PlanProgress], None] | None = None,
    deadline: float | None = None,
) -> dict[str, Any]:
    """The ``metrics`` document of a plan (module docstring), with ``cut``: what was left out for ``deadline``.

    Parameters
    ----------
    spec, result
        The problem and its plan.
    single_random
        Plan the ``single_random`` baseline (the lawnmower and the patterns are always computed: they cost
        no optimisation).
        When the plan itself is an ergodic ``single_random`` plan, it is its own baseline.
    callback
        Progress of the baseline's planner (it may raise ``StopIteration`` to cancel).
    deadline
        ``time.monotonic()`` seconds by which the baselines should be done (None: no bound). The plan's own
        figures are always computed; a baseline that no longer fits is left out and named in ``cut``: the
        ``single_random`` baseline with less than :data:`BASELINE_MIN_LEFT_S` left (else its budget is at most
        :data:`BASELINE_LEFT_SHARE` of what is left), the lawnmower and the patterns once the deadline has
        passed, and each IAMSAR pattern after the first that the slowest one so far would take past it
        (:func:`planner.patterns.plan.best_pattern`).

    Raises
    ------
    StopIteration
        The callback cancelled the baseline.
    """
    spec = with_altitudes(spec, result.sensor_altitudes_m)  # the altitudes the plan flies
    problem = build_problem(spec)  # the map, team and horizon every evaluation below shares
    evaluation = evaluate_plan(problem, result, n_targets=N_TARGETS)
    baselines: dict[str, Any] = {}
    cut: list[str] = []
    metric_random: float | None = None

    def left_s() -> float:
        return math.inf if deadline is None else deadline - time.monotonic()

    if single_random:
        base: PlanResult | None = None
        if not plans_single_random(spec, single_random):
            base_spec, base = spec, result
        elif left_s() < BASELINE_MIN_LEFT_S:
            cut.append("baseline single_random (no time left in the job's bound)")
        else:
            base_spec = single_random_spec(spec, max_budget_s=BASELINE_LEFT_SHARE * left_s())
            base = plan_spec(base_spec, callback=callback)
            if base.status == "cancelled":
                raise StopIteration
        if base is not None:
            baselines["single_random"] = _baseline_entry(base_spec, problem, base)
            if base.status != "failed":
                metric_random = float(base.ergodic_metric)
    if left_s() > 0:
        baselines["lawnmower"] = _baseline_entry(spec, problem, plan_lawnmower(problem, starts=result.starts))
    else:
        cut.append("baseline lawnmower (no time left in the job's bound)")
    if left_s() > 0:
        baselines["pattern"] = best_pattern_baseline(spec, problem, result, deadline=deadline)
        skipped = [name for name in PATTERNS if name not in baselines["pattern"]["patterns"]]
        if skipped:
            cut.append(f"IAMSAR patterns {', '.join(skipped)} (they would end past the job's bound)")
    else:
        cut.append("baseline pattern (no time left in the job's bound)")
    detection = detection_summary(spec, evaluation)
    chosen = result.info.get("altitude") or {}
    for entry in detection["sensor_model"]:
        if entry["type"] in chosen:  # the range the planner chose the altitude in (metres)
            entry["altitude_range_m"] = list(chosen[entry["type"]]["range_m"])
    out: dict[str, Any] = {
        "objective": spec.objective,
        "n_coefficients": int(result.n_coefficients),
        "ergodic_metric": float(result.ergodic_metric),
        "ergodic_metric_single_random": metric_random,
        "ergodic_metric_normalized": float(result.ergodic_metric_normalized),
        "coverage": evaluation.to_dict(),
        "detection": detection,
        "baselines": baselines,
        "cut": cut,
    }
    if problem.searched is not None:
        out["searched"] = problem.searched.report()
        out["detection_cumulative"] = cumulative_detection(problem.searched.probability_searched, out["detection"])
    return out


def cumulative_detection(searched: float, detection: dict[str, Any]) -> dict[str, Any]:
    """POS(t) of the whole search on the prior: the effort already spent (``searched``, 0..1) then the plan,
    ``s + (1 - s) POS_plan(t)`` (the plan's POS is on the posterior), at the plan's ``t_s`` (seconds).
    """
    pos = [searched + (1.0 - searched) * float(p) for p in detection.get("pos", [])]
    return {
        "t_s": list(detection.get("t_s", [])),
        "pos": pos,
        "probability_searched": searched,
        "detected_100": pos[-1] if pos else searched,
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


def detection_curves(metrics: dict[str, Any], method: str | None) -> tuple[str, list[dict[str, Any]]]:
    """The curves the viewer plots: POS(t) of the plan and of each baseline, else coverage over time.

    Reads ``metrics.detection`` (``t_s`` seconds, ``pos`` 0..1; :func:`plan_metrics`) and
    ``metrics.baselines.<name>.detection`` (``single_random``, ``lawnmower``, ``pattern``, in that order; the
    pattern's curve is labelled with its name), then the whole search's ``metrics.detection_cumulative`` when
    there was effort already spent; without a plan curve, the coverage curve of ``metrics.coverage``
    (``times_s``, ``coverage``). Returns ``(title, curves)``, each curve ``{"label", "t_s", "pos"}``, the
    plan's first.
    """

    def curve(d: Any, label: str) -> dict[str, Any] | None:
        if not isinstance(d, dict):
            return None
        t, p = d.get("t_s", d.get("pos_t_s")), d.get("pos")
        if isinstance(t, list) and isinstance(p, list) and len(t) == len(p) and t:
            return {"label": label, "t_s": t, "pos": [None if v is None else float(v) for v in p]}
        return None

    objective = metrics.get("objective")
    name = ", ".join(str(x) for x in (method, objective and f"objective {objective}") if x)
    plan = curve(metrics.get("detection"), f"plan ({name})" if name else "plan")
    if plan is not None:
        curves = [plan]
        raw = metrics.get("baselines")
        baselines: dict[str, Any] = raw if isinstance(raw, dict) else {}
        labels = BASELINE_LABELS
        for key in [k for k in labels if k in baselines] + sorted(k for k in baselines if k not in labels):
            b = baselines[key]
            label = labels.get(key, key)
            if key == "pattern" and isinstance(b, dict) and isinstance(b.get("method"), str):
                label = f"{label} ({b['method']})"
            c = curve(b.get("detection") if isinstance(b, dict) else None, label)
            if c is not None:
                curves.append(c)
        cum = curve(metrics.get("detection_cumulative"), "whole search (effort already spent, then the plan)")
        if cum is not None:
            curves.append(cum)
        return "Probability of success, POS(t)", curves
    cov = metrics.get("coverage")
    if isinstance(cov, dict) and isinstance(cov.get("times_s"), list) and isinstance(cov.get("coverage"), list):
        return "Coverage of the information map (no POS(t) in these results)", [
            {"label": f"plan ({method})" if method else "plan", "t_s": cov["times_s"], "pos": cov["coverage"]}
        ]
    return "Probability of success, POS(t)", []


def metric_rows(metrics: dict[str, Any], plan: dict[str, Any]) -> list[dict[str, Any]]:
    """The metrics table of the viewer: label, value, unit (numbers only where they are finite).

    Camera types add their altitude, ground sample distance, swath, pixels on the target and detection
    probability per image (``metrics.detection.sensor_model``).
    """

    def num(v: Any) -> float | None:
        return float(v) if isinstance(v, int | float) and math.isfinite(float(v)) else None

    rows: list[dict[str, Any]] = [
        {"label": "method", "value": plan.get("method"), "unit": ""},
        {"label": "planner status", "value": plan.get("status"), "unit": ""},
        {
            "label": "horizon",
            "value": num((int(plan.get("horizon_steps") or 1) - 1) * float(plan.get("dt_s") or 1)),
            "unit": "s",
        },
        {"label": "ergodic metric", "value": num(metrics.get("ergodic_metric")), "unit": ""},
        {
            "label": "ergodic metric, single_random",
            "value": num(metrics.get("ergodic_metric_single_random")),
            "unit": "",
        },
        {"label": "ergodic metric, normalised", "value": num(metrics.get("ergodic_metric_normalized")), "unit": ""},
    ]
    if isinstance(metrics.get("objective"), str):
        rows.insert(1, {"label": "objective", "value": metrics["objective"], "unit": ""})
    cov_raw = metrics.get("coverage")
    cov: dict[str, Any] = cov_raw if isinstance(cov_raw, dict) else {}
    for key, label, unit in (
        ("coverage_50", "coverage at half the horizon", ""),
        ("coverage_100", "coverage at the horizon", ""),
    ):
        if key in cov:
            rows.append({"label": label, "value": num(cov[key]), "unit": unit})
    det_raw = metrics.get("detection")
    sensors = det_raw.get("sensor_model") if isinstance(det_raw, dict) else None
    for entry in sensors if isinstance(sensors, list) else []:
        if not isinstance(entry, dict) or num(entry.get("altitude_m")) is None:
            continue
        name = entry.get("type")
        for key, label, unit in (
            ("altitude_m", "camera altitude", "m"),
            ("gsd_m", "ground sample distance", "m/px"),
            ("swath_m", "swath", "m"),
            ("pixels_on_target", "pixels on the target", "px"),
            ("detection_prob", "detection probability per image", ""),
        ):
            rows.append({"label": f"{label}, {name}", "value": num(entry.get(key)), "unit": unit})
    det_rows = (
        ("detected_25", "detected by 25% of the horizon", ""),
        ("detected_50", "detected by half the horizon", ""),
        ("detected_100", "detected by the horizon", ""),
        ("time_to_detect_s", "expected time to detect", "s"),
    )
    raw = metrics.get("baselines")
    baselines: dict[str, Any] = raw if isinstance(raw, dict) else {}
    sources = [("", metrics.get("detection"))] + [
        (f", {name}", b.get("detection")) for name, b in baselines.items() if isinstance(b, dict)
    ]
    for suffix, det in sources:
        if not isinstance(det, dict):
            continue
        for key, label, unit in det_rows:
            if key in det:
                rows.append({"label": label + suffix, "value": num(det[key]), "unit": unit})
    return rows
