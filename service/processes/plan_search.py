"""``plan-search``: the site pipeline (:mod:`geo.pipeline`) in a job: scene, plan, metrics, layers, exports."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import ValidationError

import geo
import planner
from geo.formats import GEOTIFF
from service.problems import NO_SUCH_RASTER, PLANNING_FAILED, ServiceError, invalid_field, invalid_input
from service.processes import job_time
from service.processes.base import (
    JobLookup,
    Process,
    ProcessContext,
    ProcessResult,
    RasterLookup,
    feature_collection_schema,
    to_jsonable,
)
from service.processes.inputs import PlanSearchInputs
from service.processes.metrics import METRICS_SCHEMA
from service.processes.outputs import write_plan_outputs
from service.processes.scene import check_scene_inputs, job_scene, no_go_problem, read_job_site, report_message
from service.settings import Settings

if TYPE_CHECKING:  # the submodules reached as attributes at call time (loaded on first use)
    import geo.errors
    import geo.formats
    import geo.pipeline
    import geo.searched
    import planner.errors
    import planner.report
    import planner.spec


def check(inputs: PlanSearchInputs, rasters: RasterLookup, settings: Settings) -> None:
    """Every team entry is one the planner accepts, then the scene checks (see :func:`check_scene_inputs`)."""
    for i, entry in enumerate(inputs.team):
        try:
            planner.spec.AgentType.model_validate(entry.to_problem_dict())
        except ValidationError as exc:
            raise invalid_input(exc, f"inputs.team.{i}") from exc
    west, south, east, north = _raster_bounds(inputs, rasters)
    for i, entry in enumerate(inputs.team):
        for k, (lon, lat, *_) in enumerate(entry.positions or []):
            if not (west <= lon <= east and south <= lat <= north):
                raise invalid_field(
                    f"inputs.team.{i}.positions.{k}",
                    f"robot {entry.name} {k} at [{lon}, {lat}] is off the imagery (its bounds are "
                    f"[{west:.6f}, {south:.6f}, {east:.6f}, {north:.6f}])",
                )
    if inputs.searched is not None:
        try:
            geo.searched.parse_searched(inputs.searched.model_dump(exclude_none=True), team=inputs.problem_team())
        except geo.errors.InvalidGeometryError as exc:
            raise invalid_field("inputs.searched", str(exc)) from exc
    check_scene_inputs(inputs, rasters, settings, [t.name for t in inputs.team])
    if inputs.elevation is not None:
        try:
            raster_id = inputs.elevation.raster_id
        except ValueError as exc:
            raise invalid_field("inputs.elevation.href", str(exc)) from exc
        if rasters(raster_id) is None:
            raise invalid_field(
                "inputs.elevation.href", f"there is no uploaded raster {raster_id!r}; upload the DEM with POST /rasters"
            )


REPLAN_CONFLICT = "urn:ergosar:problem:replan-from-unfinished-job"
"""Problem type of a re-plan from a job that did not succeed (409)."""


def _cut(coords: list[Any], t_s: list[float], t: float) -> tuple[list[list[float]], list[float], list[float]]:
    """A trajectory's vertices up to ``t`` seconds (the position at ``t`` interpolated) and the position at ``t``."""
    xy = np.asarray([c[:2] for c in coords], dtype=np.float64)
    ts = np.asarray(t_s, dtype=np.float64)
    t = float(min(max(t, ts[0]), ts[-1]))
    at = [float(np.interp(t, ts, xy[:, 0])), float(np.interp(t, ts, xy[:, 1]))]
    keep = ts < t - 1e-9
    flown = xy[keep].tolist() + [at]
    times = ts[keep].tolist() + [t]
    return flown, times, at


def _rest(coords: list[Any], t_s: list[float], t: float, dt: float) -> list[list[float]]:
    """A trajectory's positions from ``t`` on, one per ``dt`` seconds."""
    xy = np.asarray([c[:2] for c in coords], dtype=np.float64)
    ts = np.asarray(t_s, dtype=np.float64)
    q = np.arange(min(t, ts[-1]), ts[-1] + 1e-9, dt)
    out: list[list[float]] = np.stack([np.interp(q, ts, xy[:, 0]), np.interp(q, ts, xy[:, 1])], axis=1).tolist()
    return out


def expand(inputs: PlanSearchInputs, jobs: JobLookup) -> PlanSearchInputs:
    """Inputs with ``replan_from`` completed from the old job (:class:`~service.processes.inputs.ReplanFrom`).

    What the old job's robots flew up to ``elapsed_s`` joins ``searched`` (with the old job's own
    ``searched``), the survivors' positions at ``elapsed_s`` become their entries' ``positions`` (the
    ``endurance_s`` left shrinks by ``elapsed_s``), the old job's team, sensors, map inputs, options and
    no-go zones are kept (``no_go_zones`` given here are added) and the rest of each survivor's old path
    is the warm start. ``horizon_s`` defaults to what is left of the old plan.

    Raises
    ------
    ServiceError
        409 when the job is not a successful plan-search job (dismissed, failed, still running); 422 for
        an unknown job, a lost robot that is not in its team, or nothing left to plan.
    """
    rf = inputs.replan_from
    if rf is None or (rf.warm_start is not None and inputs.team and inputs.horizon_s > 0):
        return inputs  # not a re-plan, or one completed already
    job = jobs(rf.job)
    if job is None or job.process_id != PLAN_SEARCH_ID:
        raise invalid_field("inputs.replan_from.job", f"there is no plan-search job {rf.job!r} of yours")
    if job.status != "successful" or not job.results:
        raise ServiceError(
            409,
            REPLAN_CONFLICT,
            "The job cannot be re-planned from",
            f"inputs.replan_from.job: job {rf.job!r} is {job.status}; re-plan from a successful plan-search job",
        )
    old = PlanSearchInputs.model_validate(job.inputs)
    t = rf.elapsed_s
    if t > old.horizon_s + 1e-9:
        raise invalid_field(
            "inputs.replan_from.elapsed_s", f"{t} s is past the end of job {rf.job!r}'s plan ({old.horizon_s} s)"
        )
    entries = {e.name: e for e in old.team}
    for i, lost in enumerate(rf.lost):
        e = entries.get(lost.robot_type)
        if e is None or lost.index >= e.count:
            raise invalid_field(
                f"inputs.replan_from.lost.{i}",
                f"job {rf.job!r} has no robot {lost.robot_type} {lost.index} (team: "
                + ", ".join(f"{x.name} x {x.count}" for x in old.team)
                + ")",
            )
    out = {(lost.robot_type, lost.index) for lost in rf.lost}
    alive = {e.name: sum(1 for k in range(e.count) if (e.name, k) not in out) for e in old.team}
    dt = inputs.dt_s if "dt_s" in inputs.model_fields_set else old.dt_s
    features: list[dict[str, Any]] = (
        list(old.searched.model_dump(exclude_none=True)["features"]) if old.searched else []
    )
    positions: dict[str, list[tuple[int, list[float]]]] = {}
    warm: dict[tuple[str, int], list[list[float]]] = {}
    for f in (job.results.get("trajectories") or {}).get("features", []):
        props = f.get("properties") or {}
        rtype, k, ts = str(props.get("robot_type")), int(props.get("type_index", 0)), props.get("t_s")
        coords = (f.get("geometry") or {}).get("coordinates") or []
        if rtype not in entries or not ts or len(ts) != len(coords):
            continue
        flown, times, at = _cut(coords, ts, t)
        if len(flown) >= 2:
            fp: dict[str, Any] = {"name": f"job {rf.job} {rtype} {k}", "robot_type": rtype, "t_s": times}
            if alive[rtype] == 0:  # the type leaves the team: its tracks carry its sensor
                fp["sensor"] = entries[rtype].sensor.model_dump(exclude_none=True)
            features.append(
                {"type": "Feature", "geometry": {"type": "LineString", "coordinates": flown}, "properties": fp}
            )
        if (rtype, k) not in out:
            positions.setdefault(rtype, []).append((k, at))
            warm[(rtype, k)] = _rest(coords, ts, t, dt)
    team = []
    warm_paths = []
    for e in old.team:
        mine = sorted(positions.get(e.name, []))
        if not mine:
            continue
        left = None if e.endurance_s is None else e.endurance_s - t
        if left is not None and left <= 0:
            continue
        team.append(
            {
                **e.model_dump(exclude_none=True),
                "count": len(mine),
                "positions": [p for _, p in mine],
                "endurance_s": left,
            }
        )
        warm_paths += [warm[(e.name, k)] for k, _ in mine]
    if not team:
        raise invalid_field("inputs.replan_from.lost", f"no robot of job {rf.job!r} is left to plan for")
    for entry in team:
        if entry["endurance_s"] is None:
            del entry["endurance_s"]
    horizon = inputs.horizon_s if inputs.horizon_s > 0 else old.horizon_s - t
    if horizon <= 0:
        raise invalid_field("inputs.horizon_s", f"job {rf.job!r}'s plan is over at {t} s: give horizon_s")
    zones = list(old.no_go_zones.model_dump(exclude_none=True)["features"]) if old.no_go_zones else []
    taken = {(z.get("properties") or {}).get("name") for z in zones}
    for z in inputs.no_go_zones.model_dump(exclude_none=True)["features"] if inputs.no_go_zones else []:
        name = (z.get("properties") or {}).get("name")
        if name in taken and name is not None:
            z = {**z, "properties": {**z["properties"], "name": f"{name} (re-plan)"}}
        zones.append(z)
    if inputs.searched is not None:
        features += inputs.searched.model_dump(exclude_none=True)["features"]
    doc = old.model_dump(exclude_none=True, exclude={"start_zones", "starts", "replan_from"})
    given = inputs.model_dump(exclude_none=True, include=inputs.model_fields_set)
    for key in ("orthomosaic", "damage", "buildings", "method", "seed"):
        if key in given:
            doc[key] = given[key]
    doc["options"] = {
        **doc.get("options", {}),
        **inputs.options.model_dump(exclude_none=True, include=inputs.options.model_fields_set),
    }
    doc.update(
        team=team,
        horizon_s=horizon,
        dt_s=dt,
        searched={"type": "FeatureCollection", "features": features},
        replan_from={**rf.model_dump(exclude_none=True), "warm_start": warm_paths},
    )
    if zones:
        doc["no_go_zones"] = {"type": "FeatureCollection", "features": zones}
    if doc.get("method") == "fixed":
        doc["method"] = "multi_optimized"
    try:
        return PlanSearchInputs.model_validate(doc)
    except ValidationError as exc:
        raise invalid_input(exc, "inputs") from exc


def _raster_bounds(inputs: PlanSearchInputs, rasters: RasterLookup) -> tuple[float, float, float, float]:
    """The orthomosaic's lon/lat bounds (everything, when the raster is unknown: the scene checks name that)."""
    try:
        info = rasters(inputs.orthomosaic.raster_id)
    except ValueError:
        info = None
    if info is None:
        return (-180.0, -90.0, 180.0, 90.0)
    w, s, e, n = info.bounds_wgs84
    return float(w), float(s), float(e), float(n)


def plan_request(inputs: PlanSearchInputs, elevation: Path | None = None) -> geo.pipeline.PlanRequest:
    """The pipeline's request of a job: the team (with its ``vehicle`` settings) and the problem's settings.

    ``elevation`` is the local path of ``inputs.elevation`` (the job looks it up).
    """
    team = []
    for t in inputs.team:
        entry = t.to_problem_dict()
        if t.vehicle is not None:
            entry["vehicle"] = t.vehicle.model_dump(exclude_none=True)
        team.append(entry)
    return geo.pipeline.PlanRequest(
        team=team,
        method=inputs.method,
        horizon_steps=inputs.horizon_steps,
        dt=inputs.dt_s,
        seed=inputs.seed,
        objective=inputs.options.objective,
        n_coefficients=inputs.options.n_coefficients,
        solver_options=inputs.options.solver_options(),
        starts_wgs84=inputs.starts,
        baseline=inputs.options.baseline,
        searched=inputs.searched.model_dump(exclude_none=True) if inputs.searched is not None else None,
        positions_wgs84=inputs.positions_wgs84(),
        warm_start_wgs84=inputs.replan_from.warm_start if inputs.replan_from is not None else None,
        separation_m=inputs.options.separation_m,
        vertical_separation_m=inputs.options.vertical_separation_m,
        mission_start=inputs.mission_start_iso(),
        elevation=elevation,
    )


def results_document(plan: geo.pipeline.SitePlan, inputs: PlanSearchInputs) -> dict[str, Any]:
    """The job's results document (the members of the process's ``outputs``) of a plan that did not fail."""
    scene, result = plan.scene, plan.result
    width, height = scene.domain
    return {
        **{name: to_jsonable(fc) for name, fc in plan.collections().items()},
        "metrics": to_jsonable({"prior": scene.prior, **(plan.metrics or {}), "no_go": result.no_go}),
        "plan": {
            "method": inputs.method,
            "objective": plan.spec.objective,
            "n_coefficients": int(result.n_coefficients),
            "status": result.status,
            "message": result.message,
            "horizon_steps": inputs.horizon_steps,
            "dt_s": inputs.dt_s,
            "domain": {"width_m": float(width), "height_m": float(height)},
        },
        "report": to_jsonable(scene.report),
    }


def bounded_problem(
    ctx: ProcessContext, inputs: PlanSearchInputs, request: geo.pipeline.PlanRequest, scene: geo.Scene
) -> tuple[planner.spec.ProblemSpec, geo.pipeline.PlanRequest, job_time.Deadlines]:
    """The job's problem with the planner's share of the time the job has left (:func:`job_time.planner_budget`
    of its bound, :func:`job_time.job_bound`), its request (without the baseline when that no longer fits)
    and the deadlines of the work after the plan (:func:`job_time.deadlines`); tells ``ctx`` the seconds of
    work after the plan.
    """
    spec = geo.pipeline.site_problem(scene, request)
    baseline = planner.report.plans_single_random(spec, request.baseline)
    left = job_time.job_bound(inputs, ctx.settings) - ctx.elapsed_s
    output_s = job_time.output_seconds(inputs)
    budget = job_time.planner_budget(left, baseline, output_s)
    ctx.expect(after_s=budget.after_s)
    if baseline and not budget.baseline:
        request = dataclasses.replace(request, baseline=False)
    options = spec.options.model_copy(update={"time_budget_s": budget.planner_s})
    return spec.model_copy(update={"options": options}), request, job_time.deadlines(left, output_s)


def work(ctx: ProcessContext, inputs: PlanSearchInputs) -> ProcessResult:
    """Run the site pipeline (:func:`geo.pipeline.plan_scene`) under the job's time budget and write the
    viewer's files and the exports.
    """
    site = read_job_site(ctx, inputs)
    elevation = None
    if inputs.elevation is not None:
        elevation = ctx.raster_path(inputs.elevation.raster_id)
        if not elevation.exists():
            raise ServiceError(
                422, NO_SUCH_RASTER, "No such raster", "the elevation raster was deleted before the job ran"
            )
    request = plan_request(inputs, elevation)
    scene = job_scene(ctx, site, request.team_names())
    try:
        wanted = request.baseline
        spec, request, deadlines = bounded_problem(ctx, inputs, request, scene)
        plan = geo.pipeline.plan_scene(
            scene, request, spec=spec, progress=ctx, mosaic=site.orthomosaic, deadline=deadlines.baselines
        )
    except planner.errors.ZoneInfeasibleError as exc:
        raise no_go_problem(exc, list(site.no_go_zones)) from exc
    except planner.errors.NothingLeftError as exc:
        raise invalid_field("inputs.searched", str(exc)) from exc
    except geo.errors.InvalidGeometryError as exc:
        raise invalid_field("inputs.searched", str(exc)) from exc
    except geo.errors.PositionError as exc:
        i = next((k for k, t in enumerate(inputs.team) if t.name == exc.robot_type), 0)
        raise invalid_field(f"inputs.team.{i}.positions.{exc.index}", str(exc)) from exc
    if plan.result.status == "failed":
        raise ServiceError(500, PLANNING_FAILED, "Planning failed", f"the planner failed: {plan.result.message}")
    if plan.posterior is not None:
        plan.write_information_map(ctx.output_dir() / geo.formats.SITE_FILES.information_map)
    document = results_document(plan, inputs)
    ctx.progress(0.97, "writing the exports and the viewer's layers")
    assert site.orthomosaic is not None  # read_job_site reads the job's GeoTIFF
    artifacts = write_plan_outputs(
        ctx.output_dir(),
        plan,
        orthomosaic=site.orthomosaic,
        document=document,
        title=f"{inputs.method} plan, {sum(t.count for t in inputs.team)} robots",
        replan={
            "orthomosaic": inputs.orthomosaic.model_dump(exclude_none=True),
            "horizon_s": inputs.horizon_s,
            "dt_s": inputs.dt_s,
        },
        briefing=deadlines.briefing_fits,
    )
    cut = document["metrics"].setdefault("cut", [])
    if wanted and not request.baseline and planner.report.plans_single_random(spec, wanted):
        cut.insert(0, "baseline single_random (too little time in the job's bound)")
    if geo.formats.ExportFormat.pdf.value not in artifacts.exports:
        cut.append("the PDF briefing (it would end past the job's time bound)")
    message = (
        f"{plan.result.status}: ergodic metric {float(plan.result.ergodic_metric):.4g}; "
        f"{planner.report.summary_line(plan.metrics or {})}; {report_message(scene)}"
    )
    if cut:
        message += f"; left out to end within the job's time bound: {'; '.join(cut)}"
    return ProcessResult(document, message, artifacts)


PLAN_SEARCH_ID = "plan-search"

PLAN_SEARCH: Process[PlanSearchInputs] = Process(
    id=PLAN_SEARCH_ID,
    title="Plan a search",
    description="Build the information map from an orthomosaic and damage polygons (or buildings, or "
    "uniform), choose start locations inside the allowed zones and plan trajectories for a heterogeneous "
    "robot team that keep out of the no-go zones and detect targets early (options.objective 'detection', "
    "the default) or spread their effort like the map (objective 'ergodic').",
    inputs_model=PlanSearchInputs,
    outputs={
        "trajectories": {
            "title": "Trajectories",
            "description": "one LineString per robot (name, robot_type, robot_index, type_index, start_zone, "
            "start_kind, motion, duration_s, t_s: one time per vertex in seconds, start), the features of the "
            "geojson export's trajectories layer",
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
            "description": "ergodic metric; detection: POS(t), expected time to first detection, shares detected "
            "by 25/50/100% of the horizon and the sensor model; the same for the baselines single_random "
            "(ergodic objective) and lawnmower (from the plan's starts); coverage over time",
            "schema": METRICS_SCHEMA,
        },
        "information_map": {
            "title": "Information map",
            "description": "the information map as a GeoTIFF (link in the results document)",
            "schema": {"type": "string", "contentMediaType": GEOTIFF, "contentEncoding": "binary"},
        },
    },
    work=work,
    check=check,
    estimate=job_time.plan_search_estimate,
    has_viewer=True,
    expand=expand,
)
