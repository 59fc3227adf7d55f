"""The processes: their OGC descriptions, input validation and the work each one does in a job.

``plan-search`` runs the whole pipeline (geo scene, planner, georeferenced trajectories and metrics);
``information-map`` only prepares the scene (the map GeoTIFF and the candidate start sets). ``sleep`` is an
internal test process, listed only when ``ERGOSAR_ENABLE_TEST_PROCESSES`` is set.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ValidationError

from service.errors import (
    NO_SUCH_RASTER,
    PLANNING_FAILED,
    ServiceError,
    invalid_field,
    invalid_input,
    no_such_process,
    problem_for_exception,
)
from service.inputs import InformationMapInputs, PlanSearchInputs, SleepInputs
from service.settings import Settings

if TYPE_CHECKING:
    from service.jobs import JobContext
    from service.store import JobStore

INFORMATION_MAP_FILE = "information-map.tif"
GEOTIFF = "image/tiff; application=geotiff"


def to_jsonable(obj: Any) -> Any:
    """Return ``obj`` as plain JSON data (numpy arrays and scalars, dataclasses, models; NaN -> None)."""
    if obj is None or isinstance(obj, bool | str | int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, BaseModel):
        return to_jsonable(obj.model_dump(mode="json"))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    if isinstance(obj, Path):
        return str(obj)
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):  # numpy arrays and scalars
        return to_jsonable(tolist())
    to_dict = getattr(obj, "to_dict", None)
    if callable(to_dict):
        return to_jsonable(to_dict())
    return str(obj)


@dataclass(frozen=True)
class Process:
    """One process: its description and the function a job runs."""

    id: str
    title: str
    description: str
    inputs_model: type[BaseModel]
    outputs: dict[str, dict[str, Any]]
    work: Callable[[JobContext, Any], dict[str, Any]]
    version: str = "1.0.0"

    def validate_inputs(self, inputs: dict[str, Any], settings: Settings) -> BaseModel:
        """Validate execution inputs; raises a 422 service error naming the field (``inputs.<name>``).

        Beyond the input models, the options are checked by ``geo.SceneOptions`` and every team entry by
        the planner's ``AgentType``, so a job is only accepted when the layers will take its inputs.
        """
        try:
            model = self.inputs_model.model_validate(inputs)
        except ValidationError as exc:
            raise invalid_input(exc, "inputs") from exc
        options = getattr(model, "options", None)
        if options is not None and hasattr(options, "planning_grid"):
            try:
                _scene_options(options, settings)
            except ValidationError as exc:
                raise invalid_input(exc, "inputs.options") from exc
        team = getattr(model, "team", None)
        if team:
            from planner.spec import AgentType

            for i, entry in enumerate(team):
                try:
                    AgentType.model_validate(entry.to_problem_dict())
                except ValidationError as exc:
                    raise invalid_input(exc, f"inputs.team.{i}") from exc
        return model

    def run(self, ctx: JobContext, inputs: dict[str, Any]) -> dict[str, Any]:
        """Validate the stored inputs again and do the work."""
        return self.work(ctx, self.inputs_model.model_validate(inputs))

    def input_descriptions(self) -> dict[str, dict[str, Any]]:
        """Return the OGC input descriptions: title, description, occurrence, a self-contained JSON schema."""
        schema = self.inputs_model.model_json_schema(ref_template="#/$defs/{model}")
        defs = schema.get("$defs", {})
        required = set(schema.get("required", []))
        out = {}
        for name, prop in schema.get("properties", {}).items():
            field = self.inputs_model.model_fields[name]
            sub = dict(prop)
            used = _referenced_defs(sub, defs)
            if used:
                sub["$defs"] = used
            description = field.description or ""
            if not description and isinstance(field.annotation, type) and field.annotation.__doc__:
                description = field.annotation.__doc__.strip().split("\n")[0]
            out[name] = {
                "title": prop.get("title", name),
                "description": description,
                "minOccurs": 1 if name in required else 0,
                "maxOccurs": 1,
                "schema": sub,
            }
        return out


def _referenced_defs(node: Any, defs: dict[str, Any]) -> dict[str, Any]:
    """Return the ``$defs`` entries ``node`` refers to, directly or through other entries."""
    found: dict[str, Any] = {}
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            ref = item.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                key = ref.rsplit("/", 1)[1]
                if key not in found and key in defs:
                    found[key] = defs[key]
                    stack.append(defs[key])
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return found


def _feature_collection_schema(geometry: str) -> dict[str, Any]:
    return {
        "type": "object",
        "description": f"GeoJSON FeatureCollection of {geometry}s (RFC 7946, lon/lat)",
        "required": ["type", "features"],
        "properties": {"type": {"const": "FeatureCollection"}, "features": {"type": "array"}},
    }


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
    },
}

# -- the work ---------------------------------------------------------------------------------------------


def _scene_options(options: Any, settings: Settings | None = None) -> Any:
    """Build ``geo.SceneOptions`` from the options that were set (raises pydantic ``ValidationError``)."""
    import geo

    wanted = {
        "grid": options.planning_grid,
        "damage_weights": options.damage_weights,
        "background_weight": options.background_weight,
        "smoothing_m": options.smoothing_m,
        "label_property": options.label_property,
        "fill_value": options.nodata_fill_value,
        "fill_tolerance": options.nodata_fill_tolerance,
    }
    if settings is not None:
        wanted["max_pixels"] = settings.raster_max_pixels
    return geo.SceneOptions(**{k: v for k, v in wanted.items() if v is not None})


def _raster_path(ctx: JobContext, ref: Any) -> Path:
    path = ctx.artifacts.raster_path(ref.raster_id)
    if not path.exists():
        raise ServiceError(
            422, NO_SUCH_RASTER, "No such raster", "the orthomosaic raster was deleted before the job ran"
        )
    return path


def _build_scene(ctx: JobContext, inputs: Any, team_names: list[str]) -> Any:
    import geo

    ctx.progress(0.02, "reading the orthomosaic and the damage polygons")
    start_zones = inputs.start_zones.model_dump(exclude_none=True) if inputs.start_zones is not None else None
    scene = geo.build_scene(
        _raster_path(ctx, inputs.orthomosaic),
        damage=inputs.damage,
        start_zones=start_zones,
        team_names=team_names,
        options=_scene_options(inputs.options, ctx.settings),
    )
    ctx.progress(0.12, "information map ready")
    job_dir = ctx.artifacts.job_dir(ctx.job.id, create=True)
    scene.write_information_map(job_dir / INFORMATION_MAP_FILE)
    return scene


def _run_information_map(ctx: JobContext, inputs: InformationMapInputs) -> dict[str, Any]:
    scene = _build_scene(ctx, inputs, inputs.names())
    width, height = scene.domain
    return {
        "domain": {"width_m": float(width), "height_m": float(height)},
        "georeference": to_jsonable(scene.georef),
        "candidates": to_jsonable(scene.candidates_geojson()),
        "report": to_jsonable(scene.report),
        "artifacts": {"information_map": INFORMATION_MAP_FILE},
        "_message": _report_message(scene.report),
    }


def _report_message(report: Any) -> str:
    """One line for the job's message: what geo read, repaired and dropped."""
    if isinstance(report, dict) and isinstance(report.get("message"), str) and report["message"]:
        return str(report["message"])
    try:
        from geo.scene import summary_message

        return str(summary_message(report)) or "done"
    except Exception:  # the summary is a courtesy; never fail a finished job over it
        return "done"


def _run_plan_search(ctx: JobContext, inputs: PlanSearchInputs) -> dict[str, Any]:
    import geo
    import planner

    scene = _build_scene(ctx, inputs, [t.name for t in inputs.team])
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
    result = planner.plan_spec(spec, callback=ctx.planner_callback(0.12, hi, f"planning ({inputs.method})"))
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
    results = {
        "trajectories": to_jsonable(out["trajectories"]),
        "starts": to_jsonable(out["starts"]),
        "metrics": {
            "ergodic_metric": float(result.ergodic_metric),
            "ergodic_metric_single_random": metric_random,
            "ergodic_metric_normalized": float(result.ergodic_metric_normalized),
            "coverage": to_jsonable(coverage),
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
        "_message": f"{result.status}: ergodic metric {float(result.ergodic_metric):.4g}; "
        + _report_message(scene.report),
    }
    ctx.progress(0.97, "writing the exports and the viewer's layers")
    from service.outputs import write_plan_outputs

    results["artifacts"] |= write_plan_outputs(
        ctx.artifacts.job_dir(ctx.job.id, create=True),
        scene,
        spec,
        result,
        team=[t.model_dump(exclude_none=True) for t in inputs.team],
        orthomosaic=_raster_path(ctx, inputs.orthomosaic),
        results=results,
        title=f"{inputs.method} plan, {sum(t.count for t in inputs.team)} robots, job {ctx.job.id[:8]}",
    )
    return results


def _run_sleep(ctx: JobContext, inputs: SleepInputs) -> dict[str, Any]:
    t0 = time.monotonic()
    while True:
        elapsed = time.monotonic() - t0
        if elapsed >= inputs.seconds:
            break
        if inputs.ignore_cancel:
            ctx.progress(elapsed / max(inputs.seconds, 1e-9), "sleeping, deaf")
            time.sleep(0.05)
            continue
        ctx.progress(elapsed / max(inputs.seconds, 1e-9), "sleeping")
        time.sleep(0.05)
    if inputs.fail:
        raise ValueError("the sleep process was asked to fail")
    return {"slept_s": inputs.seconds, "attempts": ctx.job.attempts, "_message": "slept"}


# -- registry ---------------------------------------------------------------------------------------------

_INFO_MAP_OUTPUT = {
    "title": "Information map",
    "description": "the information map as a GeoTIFF (link in the results document)",
    "schema": {"type": "string", "contentMediaType": GEOTIFF, "contentEncoding": "binary"},
}

PLAN_SEARCH = Process(
    id="plan-search",
    title="Plan an ergodic search",
    description="Build the information map from an orthomosaic and damage polygons, choose start locations "
    "inside the allowed zones and plan ergodic trajectories for a heterogeneous robot team.",
    inputs_model=PlanSearchInputs,
    outputs={
        "trajectories": {
            "title": "Trajectories",
            "description": "one LineString per robot (robot_type, robot_index, start_zone, t_s)",
            "schema": _feature_collection_schema("LineString"),
        },
        "starts": {
            "title": "Start locations",
            "description": "one Point per robot (same properties)",
            "schema": _feature_collection_schema("Point"),
        },
        "metrics": {
            "title": "Metrics",
            "description": "ergodic metric, the single_random baseline for the same map, coverage over time",
            "schema": _METRICS_SCHEMA,
        },
        "information_map": _INFO_MAP_OUTPUT,
    },
    work=_run_plan_search,
)

INFORMATION_MAP = Process(
    id="information-map",
    title="Prepare the information map",
    description="Only the geospatial preparation: the information map GeoTIFF and the candidate start sets.",
    inputs_model=InformationMapInputs,
    outputs={
        "information_map": _INFO_MAP_OUTPUT,
        "candidates": {
            "title": "Candidate start sets",
            "description": "per robot type, in domain metres",
            "schema": {"type": "object"},
        },
        "report": {
            "title": "Report",
            "description": "polygons read, repaired, dropped",
            "schema": {"type": "object"},
        },
    },
    work=_run_information_map,
)

SLEEP = Process(
    id="sleep",
    title="Sleep (test process)",
    description="Sleeps, reporting progress; for testing the job machinery.",
    inputs_model=SleepInputs,
    outputs={"slept_s": {"title": "Seconds slept", "description": "", "schema": {"type": "number"}}},
    work=_run_sleep,
)


def all_processes(settings: Settings) -> list[Process]:
    """Return the processes this service offers with these settings."""
    procs = [PLAN_SEARCH, INFORMATION_MAP]
    if settings.enable_test_processes:
        procs.append(SLEEP)
    return procs


def get_process(process_id: str, settings: Settings) -> Process:
    """Return a process by id; raises the OGC ``no-such-process`` error."""
    for p in all_processes(settings):
        if p.id == process_id:
            return p
    raise no_such_process(process_id)


def _field_problem(exc: Exception, field: str) -> ServiceError:
    problem = problem_for_exception(exc)
    if problem.status >= 500:
        raise exc
    err = ServiceError(problem.status, problem.type, problem.title, f"{field}: {problem.detail}")
    err.problem.errors = [{"field": field, "message": problem.detail}]
    return err


def check_inputs(inputs: BaseModel, store: JobStore, owner: str) -> None:
    """Check what needs the store or ``geo``: the raster exists and is the caller's, damage and zones parse.

    Raises a 422 service error naming the input (``inputs.orthomosaic.href``, ``inputs.damage``,
    ``inputs.start_zones``) with the type URI of the underlying ``geo`` error.
    """
    ref = getattr(inputs, "orthomosaic", None)
    if ref is None:
        return
    try:
        raster_id = ref.raster_id
    except ValueError as exc:
        raise invalid_field("inputs.orthomosaic.href", str(exc)) from exc
    raster = store.get_raster(raster_id, owner=owner)
    if raster is None:
        raise invalid_field(
            "inputs.orthomosaic.href", f"there is no uploaded raster {raster_id!r}; upload it with POST /rasters"
        )
    from affine import Affine

    import geo

    options = getattr(inputs, "options", None)
    zones = getattr(inputs, "start_zones", None)
    if zones is not None:
        try:
            geo.parse_start_zones(zones.model_dump(exclude_none=True))
        except Exception as exc:
            raise _field_problem(exc, "inputs.start_zones") from exc
    info = raster.info
    try:
        geo.read_damage(
            getattr(inputs, "damage", None),
            target_crs=str(info["crs"]),
            pixel_transform=Affine(*info["transform"]) if info.get("transform") else None,
            pixel_crs=str(info["crs"]),
            label_property=getattr(options, "label_property", None),
        )
    except Exception as exc:
        raise _field_problem(exc, "inputs.damage") from exc
