"""``plan-search``: the whole pipeline (geo scene, planner, georeferenced trajectories and metrics)."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from service.problems import PLANNING_FAILED, ServiceError, invalid_input
from service.processes.base import Process, ProcessContext, RasterLookup, feature_collection_schema, to_jsonable
from service.processes.inputs import PlanSearchInputs
from service.processes.outputs import write_plan_outputs
from service.processes.scene import (
    GEOTIFF,
    INFORMATION_MAP_FILE,
    build_job_scene,
    check_scene_inputs,
    no_go_problem,
    report_message,
    scene_zones,
)
from service.settings import Settings

_METRICS_SCHEMA = {
    "type": "object",
    "properties": {
        "ergodic_metric": {"type": "number"},
        "ergodic_metric_single_random": {"type": ["number", "null"]},
        "ergodic_metric_normalized": {
            "type": "number",
            "description": "ergodic_metric x width x height (m^2): the same plan's metric on the unit square",
        },
        "coverage": {"type": "object", "description": "planner.evaluate_plan: coverage over time"},
        "no_go": {
            "type": "object",
            "description": "the planner's no-go report: zones, dropped_mass (information closed to every type), "
            "reachable_mass per type",
        },
        "prior": {
            "enum": ["damage", "buildings", "uniform"],
            "description": "what the information map was built from: damage classes, unlabelled buildings, uniform",
        },
    },
}


def check(inputs: PlanSearchInputs, rasters: RasterLookup, settings: Settings) -> None:
    """Every team entry is one the planner accepts, then the scene checks (see :func:`check_scene_inputs`)."""
    from planner.spec import AgentType

    for i, entry in enumerate(inputs.team):
        try:
            AgentType.model_validate(entry.to_problem_dict())
        except ValidationError as exc:
            raise invalid_input(exc, f"inputs.team.{i}") from exc
    check_scene_inputs(inputs, rasters, settings, [t.name for t in inputs.team])


def work(ctx: ProcessContext, inputs: PlanSearchInputs) -> dict[str, Any]:
    """Build the scene, plan (and the ``single_random`` baseline), evaluate and georeference the plan."""
    # imported here, not at module level: the API imports this module at start-up to describe the process,
    # and only workers need the planner and the geo pipeline
    import geo
    import planner

    scene = build_job_scene(ctx, inputs, [t.name for t in inputs.team])
    team = [t.to_problem_dict() for t in inputs.team]
    starts = None
    if inputs.starts is not None:
        starts = scene.georef.wgs84_to_domain(inputs.starts).tolist()
    spec = geo.scene_to_problem(
        scene,
        team,
        method=inputs.method,
        horizon_steps=inputs.horizon_steps,
        dt=inputs.dt_s,
        seed=inputs.seed,
        n_coefficients=inputs.options.n_coefficients,
        starts=starts,
        options=inputs.options.solver_options(),
    )
    ctx.check()
    baseline = inputs.options.baseline and inputs.method != "single_random"
    hi = 0.75 if baseline else 0.92
    try:
        result = planner.plan_spec(spec, callback=ctx.planner_callback(0.12, hi, f"planning ({inputs.method})"))
    except planner.errors.ZoneInfeasibleError as exc:
        raise no_go_problem(exc, scene_zones(inputs)) from exc
    if result.status == "cancelled":
        ctx.check()
        raise StopIteration
    if result.status == "failed":
        raise ServiceError(500, PLANNING_FAILED, "Planning failed", f"the planner failed: {result.message}")
    metric_random: float | None = None
    if inputs.method == "single_random":
        metric_random = float(result.ergodic_metric)
    elif baseline:
        spec_random = spec.model_copy(update={"method": "single_random", "starts": None})
        base = planner.plan_spec(spec_random, callback=ctx.planner_callback(hi, 0.92, "planning (single_random)"))
        if base.status == "cancelled":
            ctx.check()
            raise StopIteration
        metric_random = float(base.ergodic_metric) if base.status != "failed" else None
    ctx.progress(0.93, "evaluating coverage")
    coverage = planner.evaluate_plan(spec, result).to_dict()
    ctx.progress(0.96, "georeferencing the trajectories")
    out = geo.plan_to_geojson(scene, spec, result)
    width, height = scene.domain
    results: dict[str, Any] = {
        "trajectories": to_jsonable(out["trajectories"]),
        "starts": to_jsonable(out["starts"]),
        "no_go_zones": to_jsonable(geo.no_go_feature_collection(scene)),
        "metrics": {
            "prior": scene.prior,
            "ergodic_metric": float(result.ergodic_metric),
            "ergodic_metric_single_random": metric_random,
            "ergodic_metric_normalized": float(result.ergodic_metric_normalized),
            "coverage": to_jsonable(coverage),
            "no_go": to_jsonable(result.no_go),
        },
        "plan": {
            "method": inputs.method,
            "status": result.status,
            "message": result.message,
            "horizon_steps": inputs.horizon_steps,
            "dt_s": inputs.dt_s,
            "domain": {"width_m": float(width), "height_m": float(height)},
        },
        "report": to_jsonable(scene.report),
        "artifacts": {"information_map": INFORMATION_MAP_FILE},
        "_message": f"{result.status}: ergodic metric {float(result.ergodic_metric):.4g}; " + report_message(scene),
    }
    ctx.progress(0.97, "writing the exports and the viewer's layers")
    results["artifacts"] |= write_plan_outputs(
        ctx.output_dir(),
        scene,
        spec,
        result,
        team=[t.model_dump(exclude_none=True) for t in inputs.team],
        orthomosaic=ctx.raster_path(inputs.orthomosaic.raster_id),
        results=results,
        title=f"{inputs.method} plan, {sum(t.count for t in inputs.team)} robots",
    )
    return results


PLAN_SEARCH: Process[PlanSearchInputs] = Process(
    id="plan-search",
    title="Plan an ergodic search",
    description="Build the information map from an orthomosaic and damage polygons (or buildings, or uniform), "
    "choose start locations inside the allowed zones and plan ergodic trajectories for a heterogeneous robot team "
    "that keep out of the no-go zones.",
    inputs_model=PlanSearchInputs,
    outputs={
        "trajectories": {
            "title": "Trajectories",
            "description": "one LineString per robot (robot_type, robot_index, start_zone, t_s)",
            "schema": feature_collection_schema("LineString"),
        },
        "starts": {
            "title": "Start locations",
            "description": "one Point per robot (same properties)",
            "schema": feature_collection_schema("Point"),
        },
        "no_go_zones": {
            "title": "No-go zones",
            "description": "one Polygon / MultiPolygon per zone (name, robot_types, source: input, obstacles, "
            "outside_imagery)",
            "schema": feature_collection_schema("Polygon"),
        },
        "metrics": {
            "title": "Metrics",
            "description": "ergodic metric, the single_random baseline for the same map, coverage over time",
            "schema": _METRICS_SCHEMA,
        },
        "information_map": {
            "title": "Information map",
            "description": "the information map as a GeoTIFF (link in the results document)",
            "schema": {"type": "string", "contentMediaType": GEOTIFF, "contentEncoding": "binary"},
        },
    },
    work=work,
    check=check,
)
