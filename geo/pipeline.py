"""The site pipeline, the one both front doors run: inputs -> scene -> problem -> plan -> metrics -> layers.

``ergosar plan-site`` and the service's ``plan-search`` job (and, up to the scene, ``ergosar prepare``
and the ``information-map`` job) call these functions; each front door only reads its inputs, maps errors
to its own field names and decides what to do with a failed plan::

    site = geo.site.SiteInputs.read(path, damage=..., start_zones=..., options=geo.SceneOptions(...))
    request = geo.pipeline.PlanRequest(team=[...], method="multi_optimized", horizon_steps=601, dt=1.0)
    plan = geo.pipeline.plan_site(site, request, progress=ctx)        # a geo.pipeline.SitePlan
    files = geo.pipeline.write_plan_files(out_dir, plan)              # one set of file names

Stages and the progress they report (fractions of the whole, 0..1, never going back): reading the inputs
and building the scene (0.02 -> 0.12), planning (0.12 -> 0.75, or 0.9 without a baseline to plan), the
baselines and detection (-> 0.93), georeferencing (0.96). ``progress`` is any object with ``progress``,
``check`` and ``planner_callback`` (:class:`Progress`; the service's job context is one): a callback that
raises ``StopIteration`` cancels, and :func:`plan_site` then raises ``StopIteration`` too.

File names: :data:`geo.formats.SITE_FILES` and the export registry :class:`geo.formats.ExportFormat`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from geo import scene as _scene
from geo.errors import PositionError
from geo.export import applies, write_export
from geo.files import write_json_file
from geo.formats import SITE_FILES, ExportFormat
from geo.io import sample_raster
from geo.layers import PlanLayers, build_layers, flown_vehicle, is_ground_motion, vehicle_settings
from geo.output import candidates_feature_collection, no_go_feature_collection
from geo.problem import scene_to_problem
from geo.scene import Scene
from geo.searched import parse_searched, searched_to_spec
from geo.site import SiteInputs
from planner.methods import plan_spec
from planner.report import detection_curves, plan_metrics, plans_single_random
from planner.result import PlanProgress, PlanResult
from planner.separation import DEFAULT_SEPARATION_M, DEFAULT_VERTICAL_SEPARATION_M, Deconfliction, deconflict
from planner.spec import ProblemSpec, with_altitudes

SCENE_DONE = 0.12
"""Progress when the scene (the information map and the start sets) is built."""
METRICS_DONE = 0.93
"""Progress when the baselines and the detection figures are done."""
GEOREFERENCED = 0.96
"""Progress when the layers (working CRS and WGS84) are built."""


class Progress(Protocol):
    """Where a pipeline reports progress and learns it must stop (the service's job context is one)."""

    def progress(self, fraction: float, message: str | None = None) -> None:
        """Report progress (0..1, never going back); raises when the work must stop."""

    def check(self) -> None:
        """Raise when the work must stop."""

    def planner_callback(self, lo: float, hi: float, label: str = "planning") -> Callable[[PlanProgress], None]:
        """A planner callback mapping its progress into ``[lo, hi]``; it raises ``StopIteration`` to cancel."""


class Quiet:
    """A :class:`Progress` that reports nothing and never stops the work."""

    def progress(self, fraction: float, message: str | None = None) -> None:
        """Report nothing."""

    def check(self) -> None:
        """Never stop."""

    def planner_callback(
        self,
        lo: float,  # noqa: ARG002 (the Progress protocol's signature)
        hi: float,  # noqa: ARG002
        label: str = "planning",  # noqa: ARG002
    ) -> Callable[[PlanProgress], None]:
        """A callback that does nothing."""
        return lambda _p: None


@dataclass(frozen=True)
class PlanRequest:
    """What to plan on a site: the team and the problem's settings (units: metres, seconds).

    Attributes
    ----------
    team
        Team entries as in the problem file (``name``, ``count``, ``motion``, optional ``sensor``, ...),
        without start sets (those come from the start zones); an optional ``vehicle`` member holds the
        mission settings of the exports (:func:`geo.layers.vehicle_settings`).
    method, horizon_steps, dt, seed, objective, n_coefficients
        As in the problem file (:class:`planner.spec.ProblemSpec`): ``horizon_steps`` samples per robot,
        the start included, ``dt`` seconds apart.
    solver_options
        :class:`planner.spec.SolverOptions` members (``None``: the defaults).
    starts
        Method ``fixed``: one ``[x, y]`` per robot in team order, domain metres.
    starts_wgs84
        Method ``fixed``: one ``[lon, lat]`` per robot in team order (wins over ``starts``).
    baseline
        Also plan the ``single_random`` baseline for the metrics (the lawnmower is always reported).
    searched
        Effort already spent: a ``searched`` GeoJSON FeatureCollection (:mod:`geo.searched`), or ``None``.
    positions_wgs84
        Per team entry name, where its robots are now: one ``[lon, lat]`` per robot (a team entry's own
        ``positions`` member says the same). That entry's plan starts there (no start search, no start
        zone needed); when every entry has positions the method is ``fixed`` with those starts.
    warm_start_wgs84
        One path per robot in team order (``[lon, lat]`` per ``dt``), e.g. the rest of an older plan: the
        planner's initial path ``warm`` (tried with ``sweep``) starts from it.
    separation_m, vertical_separation_m
        Deconfliction of the aerial robots (:mod:`planner.separation`): never closer than ``separation_m``
        horizontally at one time unless their altitudes differ by ``vertical_separation_m`` (metres);
        ``separation_m`` 0 turns it off.
    mission_start
        ISO 8601 time the mission starts (GPX / KML times, the briefing's launch times); default the plan's
        creation.
    elevation
        A DEM / DSM GeoTIFF (metres above mean sea level) sampled at each robot's start for its home
        altitude (``home_amsl_m`` of the layers; :func:`apply_elevation`); ``None``: homes at 0.
    """

    team: Sequence[Mapping[str, Any]]
    method: str = "multi_optimized"
    horizon_steps: int = 600
    dt: float = 1.0
    seed: int = 0
    objective: str = "detection"
    n_coefficients: int | str = "auto"
    solver_options: Mapping[str, Any] | None = None
    starts: Sequence[Sequence[float]] | None = None
    starts_wgs84: Sequence[Sequence[float]] | None = None
    baseline: bool = True
    searched: Mapping[str, Any] | None = None
    positions_wgs84: Mapping[str, Sequence[Sequence[float]]] | None = None
    warm_start_wgs84: Sequence[Sequence[Sequence[float]]] | None = None
    separation_m: float = DEFAULT_SEPARATION_M
    vertical_separation_m: float = DEFAULT_VERTICAL_SEPARATION_M
    mission_start: str | None = None
    elevation: str | Path | None = None

    def team_names(self) -> list[str]:
        """The team entries' names, in team order (entries without a string name are skipped)."""
        return [n for n in (t.get("name") for t in self.team) if isinstance(n, str)]


@dataclass
class SitePlan:
    """A planned site: the scene, the problem and the plan, and when the plan did not fail, its report.

    Attributes
    ----------
    scene
        :class:`geo.Scene` (information map, start sets, georeference, report).
    spec
        The planning problem built from it.
    result
        The planner's result (``status`` ``failed`` leaves the two below ``None``).
    metrics
        :func:`planner.report.plan_metrics` of the plan (launch delays applied), with ``separation``
        (:func:`planner.separation.separation_report`).
    layers
        :class:`geo.layers.PlanLayers` of the plan (the exports, the viewer and the trajectories GeoJSON
        are all made from it).
    request
        What was asked.
    posterior
        With effort already spent (``spec.searched``): the scene's map updated by it
        (:func:`planner.searched.update_map`), the map the plan searched; else ``None``.
    deconfliction
        The altitudes and launch delays given to the robots (:func:`deconflict_plan`).
    """

    scene: Scene
    spec: ProblemSpec
    result: PlanResult
    metrics: dict[str, Any] | None = None
    layers: PlanLayers | None = None
    request: PlanRequest | None = field(default=None, repr=False)
    deconfliction: Deconfliction | None = None
    posterior: Any = field(default=None, repr=False)

    def write_information_map(self, path: str | Path) -> str:
        """The information-map GeoTIFF: with effort already spent, band 1 the posterior (the map the plan
        searched) and a band ``prior`` (:attr:`Scene.information_map`); else the scene's own file.
        """
        if self.posterior is None:
            return self.scene.write_information_map(path)
        from geo import io as geo_io

        closed = self.scene.closed_fraction() if self.scene.no_go_zones else None
        return str(
            geo_io.write_information_map(
                path, self.posterior, self.scene.georef, closed=closed, prior=self.scene.information_map
            )
        )

    def collections(self) -> dict[str, dict[str, Any]]:
        """``trajectories``, ``starts`` (from :attr:`layers`) and ``no_go_zones`` as WGS84 FeatureCollections."""
        out = {"no_go_zones": no_go_feature_collection(self.scene)}
        if self.layers is not None:
            out = {name: self.layers.collection(name) for name in ("trajectories", "starts")} | out
        return out


def build_site_scene(site: SiteInputs, team_names: Sequence[str] | None, *, progress: Progress | None = None) -> Scene:
    """Build the scene of parsed inputs (:func:`geo.build_scene`): progress 0.02 -> :data:`SCENE_DONE`.

    ``team_names`` default to the types the start zones name.

    Raises
    ------
    ValueError
        ``site`` has no orthomosaic path (it was parsed from a header only).
    GeoError
        As :func:`geo.build_scene` (the orthomosaic, an empty scene, a type without a start zone, no-go
        feasibility).
    """
    p = progress or Quiet()
    if site.orthomosaic is None:
        raise ValueError("these site inputs were parsed from a raster header; give SiteInputs.read a GeoTIFF path")
    p.progress(0.02, "reading the orthomosaic and the damage polygons")
    scene = _scene.build_scene(
        site.orthomosaic,
        damage=site.damage,
        start_zones=site.start_zones,
        team_names=list(team_names) if team_names is not None else None,
        options=site.options,
        no_go_zones=list(site.no_go_zones),
        buildings=site.buildings,
    )
    p.progress(SCENE_DONE, "information map ready")
    return scene


def site_problem(scene: Scene, request: PlanRequest) -> ProblemSpec:
    """The planning problem of a scene (:func:`geo.scene_to_problem`), ``starts_wgs84`` moved to the domain.

    Raises
    ------
    pydantic.ValidationError
        The problem is invalid (names the field).
    GeoError
        A team type has no start zone (:class:`geo.errors.NoStartZoneError`), or an entry carries start sets.
    """
    starts = request.starts
    if request.starts_wgs84 is not None:
        starts = scene.georef.wgs84_to_domain(request.starts_wgs84).tolist()
    method = request.method
    positions: dict[str, list[list[float]]] | None = None
    given = {str(t["name"]): t["positions"] for t in request.team if t.get("positions") is not None}
    given.update(request.positions_wgs84 or {})
    if given:
        positions = {}
        for name, pts in given.items():
            xy = scene.georef.wgs84_to_domain(np.asarray(pts, dtype=np.float64)[:, :2])
            check_positions(scene, name, xy)
            positions[name] = xy.tolist()
        names = request.team_names()
        if all(n in positions for n in names):
            method = "fixed"
            starts = [p for n in names for p in positions[n]]
    searched = None
    if request.searched is not None:
        features = parse_searched(request.searched, team=request.team)
        searched = searched_to_spec(
            features,
            to_domain=scene.georef.crs_to_domain,
            working_crs=scene.georef.crs,
            team=request.team,
            dt=request.dt,
        )
    options = dict(request.solver_options or {})
    warm = None
    if request.warm_start_wgs84 is not None:
        warm = [
            scene.georef.wgs84_to_domain(np.asarray(p, dtype=np.float64)[:, :2]).tolist()
            for p in request.warm_start_wgs84
        ]
        options.setdefault("initial_paths", ["warm", "sweep"])
    spec = scene_to_problem(
        scene,
        request.team,
        method=method,
        positions=positions,
        searched=searched,
        horizon_steps=request.horizon_steps,
        dt=request.dt,
        seed=request.seed,
        n_coefficients=request.n_coefficients,
        objective=request.objective,
        starts=starts,
        options=options or None,
    )
    if warm is not None:
        from planner.spec import ProblemSpec

        spec = ProblemSpec.model_validate({**spec.model_dump(), "warm_start": warm})
    return spec


def check_positions(scene: Scene, robot_type: str, xy: Any) -> None:
    """Each robot's position ``(n, 2)`` (domain metres) lies on the imagery and outside the zones closed to it.

    Raises
    ------
    PositionError
        Naming the robot (``robot_type`` and its index) and the zone, or the imagery.
    """
    import shapely

    for k, (x, y) in enumerate(np.asarray(xy, dtype=np.float64)):
        pt = shapely.Point(float(x), float(y))
        w, h = scene.domain
        on = 0 <= x <= w and 0 <= y <= h and scene.footprint_geometry.buffer(1.0).covers(pt)
        if not on:
            raise PositionError(
                robot_type,
                k,
                f"robot {robot_type} {k} (team entry {robot_type!r}, positions[{k}]) is off the imagery: give a "
                "position on the orthomosaic's footprint",
            )
        for z in scene.no_go_zones:
            if z.applies_to(robot_type) and z.geometry.contains(pt):
                raise PositionError(
                    robot_type,
                    k,
                    f"robot {robot_type} {k} (team entry {robot_type!r}, positions[{k}]) lies inside no-go zone "
                    f"{z.name!r}, closed to {robot_type!r}: move the position out of the zone or open the zone",
                )


def plan_scene(
    scene: Scene,
    request: PlanRequest,
    *,
    spec: ProblemSpec | None = None,
    progress: Progress | None = None,
    created: str | None = None,
    mosaic: str | Path | None = None,
    deadline: float | None = None,
) -> SitePlan:
    """Plan a built scene, then (unless the plan failed) its metrics and layers: :data:`SCENE_DONE` -> 0.96.

    ``spec`` is the scene's problem when the caller has built it already (:func:`site_problem`); ``created``
    the plan's ISO 8601 time (default now, UTC); ``mosaic`` the orthomosaic's path (the briefing's map);
    ``deadline`` the ``time.monotonic()`` seconds by which the baselines should be done (those that do not
    fit are left out and named in the metrics' ``cut``: :func:`planner.report.plan_metrics`).

    Raises
    ------
    StopIteration
        The progress's callbacks cancelled the work (after ``progress.check()`` had its say).
    planner.errors.PlannerError
        The problem cannot be planned (e.g. ``ZoneInfeasibleError``: no-go zones block a type).
    pydantic.ValidationError, GeoError
        As :func:`site_problem`.
    """
    p = progress or Quiet()
    spec = spec if spec is not None else site_problem(scene, request)
    p.check()
    baseline = plans_single_random(spec, request.baseline)
    hi = 0.75 if baseline else 0.9
    result = plan_spec(
        spec, callback=p.planner_callback(SCENE_DONE, hi, f"planning ({spec.method}, objective {spec.objective})")
    )
    if result.status == "cancelled":
        p.check()
        raise StopIteration
    spec = with_altitudes(spec, result.sensor_altitudes_m)  # the cameras at the altitudes the plan flies
    plan = SitePlan(scene=scene, spec=spec, result=result, request=request)
    if spec.searched:
        from planner.searched import update_map

        plan.posterior = update_map(spec, scene.information_map).posterior
    if result.status == "failed":
        return plan
    plan.deconfliction = deconfliction = deconflict_plan(spec, result, request)
    p.progress(hi, "baselines (single_random, lawnmower, IAMSAR patterns) and detection")
    try:
        metrics = plan_metrics(
            spec,
            result,
            single_random=request.baseline,
            callback=p.planner_callback(hi, METRICS_DONE, "planning the baseline (single_random)"),
            deadline=deadline,
        )
    except StopIteration:
        p.check()
        raise
    metrics["separation"] = deconfliction.report
    p.progress(GEOREFERENCED, "georeferencing the trajectories")
    plan.layers = build_layers(
        scene, spec, result, team=request.team, created=created, mission_start=request.mission_start
    )
    for robot, alt in zip(plan.layers.robots, deconfliction.altitude_m, strict=True):
        if not robot.is_ground:
            robot.vehicle["altitude_m"] = float(alt)
    if request.elevation is not None:
        metrics["elevation"] = apply_elevation(plan.layers, request.elevation)
    plan.metrics = metrics
    plan.layers.briefing = briefing_summary(metrics, spec.method)
    plan.layers.mosaic = str(mosaic) if mosaic is not None else ""
    return plan


def briefing_summary(metrics: Mapping[str, Any], method: str | None) -> dict[str, Any]:
    """The members of :attr:`PlanLayers.briefing` from a plan's metrics (:func:`planner.report.plan_metrics`)."""
    title, curves = detection_curves(dict(metrics), method)
    robots = (metrics.get("coverage") or {}).get("robots") or []
    shares = {int(r["robot"]): float(r["detected_first"]) for r in robots if "robot" in r and "detected_first" in r}
    det = metrics.get("detection") or {}
    return {
        "curve_title": title,
        "curves": curves,
        "pos_share": [shares.get(i) for i in range(max(shares, default=-1) + 1)],
        "pos_final": det.get("detected_100"),
        "time_to_detect_s": det.get("time_to_detect_s"),
        "separation": metrics.get("separation"),
    }


def apply_elevation(layers: PlanLayers, path: str | Path) -> dict[str, Any]:
    """Set each robot's ``home_amsl_m`` from a DEM / DSM sampled at its start (nearest pixel), in place.

    A start outside the raster or on a nodata pixel keeps 0 and is listed in ``missing``. Returns the
    report the metrics carry: ``home_amsl_m`` per robot (team order, metres above mean sea level) and
    ``missing`` (robot indices without a value).

    Raises
    ------
    geo.errors.RasterError
        The raster is not a readable, georeferenced GeoTIFF.
    """
    values = sample_raster(path, [r.xy[0] for r in layers.robots], layers.crs)
    missing = []
    for robot, v in zip(layers.robots, values, strict=True):
        if np.isfinite(v):
            robot.home_amsl_m = float(v)
        else:
            missing.append(robot.robot_index)
    return {"home_amsl_m": [float(r.home_amsl_m) for r in layers.robots], "missing": missing}


def deconflict_plan(spec: ProblemSpec, result: PlanResult, request: PlanRequest) -> Deconfliction:
    """Keep the plan's aerial robots apart (:func:`planner.separation.deconflict`), in place on ``result``.

    Each robot's requested altitude, the lowest layer it may get, is its camera's (fixed or chosen by the
    planner, :func:`geo.layers.flown_vehicle`), else its team entry's ``vehicle.altitude_m`` (or the default,
    :func:`geo.layers.vehicle_settings`); the launch delays are written on the
    trajectories (``launch_delay_s``), so the metrics evaluate robots taking off late. Returns what was
    assigned (altitudes the layers then carry) and the separation report.
    """
    entries = {str(t.get("name")): t for t in request.team if isinstance(t, Mapping)}
    types = {t.name: t for t in spec.team}
    aerial: list[bool] = []
    altitude: list[float] = []
    for tr in result.trajectories:
        t = types.get(tr.type_name)
        motion = t.motion.model_dump() if t is not None else {}
        v = flown_vehicle(t, vehicle_settings(motion, entries.get(tr.type_name, {}).get("vehicle")))
        ground = is_ground_motion(str(motion.get("model"))) or v.get("frame") == "rover"
        aerial.append(not ground)
        altitude.append(0.0 if ground else float(v["altitude_m"]))
    out = deconflict(
        [np.asarray(tr.active_positions, dtype=np.float64) for tr in result.trajectories],
        aerial=aerial,
        altitude_m=altitude,
        dt=float(spec.dt),
        separation_m=float(request.separation_m),
        vertical_separation_m=float(request.vertical_separation_m),
    )
    for tr, delay in zip(result.trajectories, out.launch_delay_s, strict=True):
        tr.launch_delay_s = float(delay)
    return out


def plan_site(
    site: SiteInputs, request: PlanRequest, *, progress: Progress | None = None, created: str | None = None
) -> SitePlan:
    """The whole pipeline: :func:`build_site_scene` for the request's team, then :func:`plan_scene`.

    Raises
    ------
    As :func:`build_site_scene` and :func:`plan_scene`.
    """
    scene = build_site_scene(site, request.team_names(), progress=progress)
    return plan_scene(scene, request, progress=progress, created=created, mosaic=site.orthomosaic)


SCENE_FILES: tuple[str, ...] = ("information_map", "candidates", "no_go_zones", "problem", "report")
"""The :data:`geo.formats.SITE_FILES` a scene writes (``problem`` when a problem is given)."""
PLAN_FILES: tuple[str, ...] = ("plan", "trajectories", "starts", "metrics", "layers")
"""The :data:`geo.formats.SITE_FILES` a plan adds (only ``plan`` when it failed)."""


def write_scene_files(
    directory: str | Path, scene: Scene, *, spec: ProblemSpec | None = None, files: Iterable[str] = SCENE_FILES
) -> dict[str, str]:
    """Write a scene's files (:data:`SCENE_FILES`, or those of ``files``) into ``directory`` (created).

    Returns ``{name: file name}`` of what was written (names of :class:`geo.formats.SiteFiles`).
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    wanted = set(files)
    written: dict[str, str] = {}

    def put(name: str, write: Callable[[Path], object]) -> None:
        if name in wanted:
            fname = getattr(SITE_FILES, name)
            write(out / fname)
            written[name] = fname

    put("information_map", scene.write_information_map)
    put("candidates", lambda path: write_json_file(path, candidates_feature_collection(scene)))
    put("no_go_zones", lambda path: write_json_file(path, no_go_feature_collection(scene)))
    if spec is not None:
        put("problem", lambda path: write_json_file(path, spec.model_dump(mode="json")))
    put("report", lambda path: write_json_file(path, scene.report, indent=1))
    return written


def write_plan_files(
    directory: str | Path,
    plan: SitePlan,
    *,
    files: Iterable[str] = PLAN_FILES,
    formats: Iterable[ExportFormat] = tuple(ExportFormat),
    **export_options: Any,
) -> dict[str, Any]:
    """Write a plan's files (:data:`PLAN_FILES`, or those of ``files``) and its exports into ``directory``.

    ``export_options`` go to the formats that take them (e.g. ``tolerance_m``). A failed plan writes only
    ``plan``. Returns ``{name: file name}`` of what was written, exports as ``{"exports": {format: file
    name}}``.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    wanted = set(files)
    written: dict[str, Any] = {}
    if "plan" in wanted:
        (out / SITE_FILES.plan).write_text(json.dumps(plan.result.to_dict()))
        written["plan"] = SITE_FILES.plan
    if plan.layers is None:
        return written
    for name in ("trajectories", "starts"):
        if name in wanted:
            written[name] = write_json_file(out / getattr(SITE_FILES, name), plan.layers.collection(name)).name
    if "metrics" in wanted and plan.metrics is not None:
        written["metrics"] = write_json_file(out / SITE_FILES.metrics, plan.metrics).name
    if "layers" in wanted:
        written["layers"] = write_json_file(out / SITE_FILES.layers, plan.layers.to_dict()).name
    exports = {
        f.value: write_export(plan.layers, f, out, **export_options).name for f in formats if applies(plan.layers, f)
    }
    if exports:
        written["exports"] = exports
    return written
