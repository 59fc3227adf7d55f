"""A ``plan-search`` job's time: its estimate at submit and its time budget while it runs.

At submit only the inputs and the raster's header are known, so the estimate plans a *stand-in* problem of
the same size (:func:`stand_in_spec`): the raster's extent in metres as the domain, a uniform map, the team
with as many start options per type as its start zones give (a point zone one, a polygon
``options.region_samples``), the same horizon, dt, method, objective, coefficients and solver options. Its
wall time is :func:`planner.methods.estimate` (the planner's work model at this machine's measured speed),
plus the ``single_random`` baseline's (capped by its budget) and the scene and exports around them.

While a job runs it is bounded (:func:`job_bound`): the user's ``options.time_budget_s``, else
``ERGOSAR_MAX_JOB_SECONDS`` (never more). :func:`planner_budget` splits what is left once the scene is
built between the plan, its baseline and the exports, so the job ends within its bound with the best plan
so far (status ``time_limit``). The work after the plan runs under its own deadlines (:func:`deadlines`):
the baselines that would end too late (the ``single_random`` plan, the lawnmower, each IAMSAR pattern) and
the PDF briefing are left out and named in the metrics' ``cut`` and the job's message, so a job ends
within a few seconds of its bound (the metrics of the plan itself, its layers and the other exports are
always written) even when the plan ran late or the machine is loaded.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import planner  # lazy (PEP 562): the estimate loads the planner at the first submission, not at start-up
from geo import RasterInfo
from planner.sensors import CameraSensor
from planner.spec import ProblemSpec, ranged_types, with_altitudes
from service.processes.base import JobEstimate, RasterLookup
from service.processes.inputs import PlanSearchInputs
from service.settings import Settings

REFERENCE_SPEED = 1e-6
"""Seconds per model microsecond of the machine :mod:`planner.estimate`'s constants were measured on, quiet
(the overheads below are in its seconds and scale with the measured speed)."""
SCENE_S = 1.0
"""Reading the inputs and building the information map: fixed part (reference seconds)."""
SCENE_S_PER_MPIXEL = 1.5
"""Reading the orthomosaic and building the information map: per million raster pixels (reference seconds)."""
OUTPUT_S = 1.0
"""Metrics, layers and exports after the plan: fixed part (reference seconds)."""
OUTPUT_S_PER_MSAMPLE = 20.0
"""Metrics (detection over the horizon for the plan and its baselines), layers and exports: per million
robot-samples (reference seconds)."""
POST_RESERVE = 0.1
"""Share of a job's time left after the scene that is kept for the metrics and exports."""
POST_RESERVE_MAX_S = 10.0
"""Most seconds kept for the metrics and exports by :data:`POST_RESERVE` (their estimate may keep more)."""
POST_RESERVE_MOST = 0.5
"""Largest share of the time left kept for the metrics and exports."""


BRIEFING_S = 1.5
"""The PDF briefing (map, tables and POS curves): reference seconds (about 0.3 s of CPU time on the test
orthophoto, 1.3 s of wall time on a loaded 2-core machine)."""


BASELINE_MIN_LEFT_S = 20.0
"""A job with less time than this left after its scene plans no ``single_random`` baseline (seconds)."""


@dataclass(frozen=True)
class Budget:
    """How a running job spends the time it has left (seconds): the plan's ``time_budget_s``, the rest, and
    whether the ``single_random`` baseline still fits.
    """

    planner_s: float
    after_s: float
    baseline: bool = True


@dataclass(frozen=True)
class Deadlines:
    """When the work after a job's plan must be done (``time.monotonic()`` seconds).

    ``bound`` is when the job's time bound ends; ``baselines`` when its baselines must be done, so that the
    metrics, layers and exports predicted after them (:func:`output_seconds`) still end by ``bound``.
    """

    bound: float
    baselines: float

    def briefing_fits(self) -> bool:
        """Whether the PDF briefing, written after the other exports, is predicted to end by :attr:`bound`
        (:data:`BRIEFING_S` at this machine's measured speed).
        """
        scale = planner.estimate.machine_speed() / REFERENCE_SPEED
        return time.monotonic() + scale * BRIEFING_S <= self.bound


def deadlines(left_s: float, output_s: float) -> Deadlines:
    """The :class:`Deadlines` of a job with ``left_s`` seconds left of its bound now and ``output_s`` seconds
    of metrics and exports predicted after its baselines.
    """
    now = time.monotonic()
    return Deadlines(bound=now + left_s, baselines=now + left_s - output_s)


def job_bound(inputs: PlanSearchInputs, settings: Settings) -> float:
    """The job's time budget (seconds): ``options.time_budget_s`` when given, at most the server's bound."""
    user = inputs.options.time_budget_s
    return min(user, settings.max_job_seconds) if user is not None else settings.max_job_seconds


def output_seconds(inputs: PlanSearchInputs) -> float:
    """Predicted seconds of the metrics, layers and exports after the plan, at this machine's measured speed."""
    samples = sum(t.count for t in inputs.team) * inputs.horizon_steps / 1e6
    scale = planner.estimate.machine_speed() / REFERENCE_SPEED
    return scale * (OUTPUT_S + OUTPUT_S_PER_MSAMPLE * samples)


def planner_budget(left_s: float, baseline: bool, output_s: float = 0.0) -> Budget:
    """Split the ``left_s`` seconds a job has after its scene: a reserve for the metrics and exports (their
    estimate ``output_s``, at least :data:`POST_RESERVE` of the time left up to 10 s, at most half), then the
    plan and (``baseline``) the ``single_random`` baseline, whose own budget is the plan's at most
    :data:`planner.report.BASELINE_TIME_BUDGET_S` (no baseline with less than :data:`BASELINE_MIN_LEFT_S` left).
    """
    left = max(0.0, left_s)
    reserve = min(max(output_s, min(POST_RESERVE_MAX_S, POST_RESERVE * left)), POST_RESERVE_MOST * left)
    room = left - reserve
    baseline = baseline and left >= BASELINE_MIN_LEFT_S
    if not baseline:
        plan_s = room
    elif room <= 2 * planner.report.BASELINE_TIME_BUDGET_S:
        plan_s = room / 2
    else:
        plan_s = room - planner.report.BASELINE_TIME_BUDGET_S
    plan_s = max(0.05, plan_s)
    return Budget(plan_s, max(0.0, left - plan_s), baseline)


def _options_per_type(inputs: PlanSearchInputs, region_samples: int) -> dict[str, int]:
    """Start options of each team entry: one per point zone, ``region_samples`` per polygon (part); one for
    an entry that starts at its given ``positions`` (no start search).
    """
    names = [t.name for t in inputs.team if t.positions is None]
    out = dict.fromkeys(names, 0)
    for feature in inputs.start_zones.features if inputs.start_zones is not None else []:
        geometry = feature.geometry
        n = {
            "Point": 1,
            "MultiPoint": len(geometry.coordinates),
            "Polygon": region_samples,
            "MultiPolygon": region_samples * len(geometry.coordinates),
        }[geometry.type]
        types = feature.properties.robot_types if feature.properties is not None else None
        for name in names if types is None else [t for t in types if t in out]:
            out[name] += n
    return {t.name: max(1, out.get(t.name, 1)) for t in inputs.team}


def stand_in_spec(inputs: PlanSearchInputs, raster: RasterInfo) -> ProblemSpec:
    """A problem of the job's size over the raster's extent (see the module docstring)."""
    res_x, res_y = raster.resolution_m
    width = max(1.0, raster.width * abs(res_x))
    height = max(1.0, raster.height * abs(res_y))
    solver = inputs.options.solver_options()
    solver.pop("time_budget_s", None)
    region_samples = int(solver.get("region_samples", 6))
    per_type = _options_per_type(inputs, region_samples)
    team: list[dict[str, Any]] = []
    for entry in inputs.team:
        member = entry.to_problem_dict()
        n = per_type[entry.name]
        if inputs.method == "fixed":  # the fixed starts below are every type's one candidate
            member["start_candidates"] = [[width / 2, height / 2]]
        else:
            member["start_candidates"] = [[width * (i + 0.5) / n, 0.02 * height] for i in range(n)]
        team.append(member)
    n_robots = sum(t.count for t in inputs.team)
    doc: dict[str, Any] = {
        "domain": {"width": width, "height": height},
        "information_map": {"grid": [[1.0] * 8 for _ in range(8)]},
        "n_coefficients": inputs.options.n_coefficients,
        "horizon_steps": inputs.horizon_steps,
        "dt": inputs.dt_s,
        "team": team,
        "method": inputs.method,
        "objective": inputs.options.objective,
        "options": solver,
    }
    if inputs.method == "fixed":
        doc["starts"] = [[width / 2, height / 2]] * n_robots
    spec = ProblemSpec.model_validate(doc)
    ranged = {}
    for i in ranged_types(spec):  # a camera whose altitude the planner chooses: priced at the range's middle
        sensor = spec.team[i].sensor
        assert isinstance(sensor, CameraSensor) and sensor.altitude_range is not None
        ranged[spec.team[i].name] = 0.5 * (sensor.altitude_range.min + sensor.altitude_range.max)
    return with_altitudes(spec, ranged)


def _advice(inputs: PlanSearchInputs, ratio: float) -> str:
    n_robots = sum(t.count for t in inputs.team)
    parts = [
        f"shorten horizon_s to about {inputs.horizon_s / ratio:.0f} s (now {inputs.horizon_s:g} s)",
        f"sample less often (dt_s about {inputs.dt_s * ratio:.3g} s, now {inputs.dt_s:g} s)",
        f"or plan a smaller team (now {n_robots} robots)",
    ]
    if inputs.method in ("multi_optimized", "single_optimized"):
        parts[-1] += " or a cheaper method ('single_random')"
    return ", ".join(parts)


def estimate_job(inputs: PlanSearchInputs, raster: RasterInfo, processes: int = 1) -> float:
    """Predicted wall time of a ``plan-search`` job with these inputs on this raster (seconds), its planning
    spread over ``processes`` (``Settings.plan_process_count``); at most its ``options.time_budget_s``,
    within which it ends.
    """
    t0 = time.perf_counter()
    spec = stand_in_spec(inputs, raster)
    problem = planner.problem.build_problem(spec)
    setup = time.perf_counter() - t0
    plan = planner.methods.estimate(problem, setup_s=setup, parallelism=processes)
    total = plan.seconds
    if planner.report.plans_single_random(spec, inputs.options.baseline):
        base_spec = planner.report.single_random_spec(spec)
        base = planner.methods.estimate(planner.problem.build_problem(base_spec))
        total += min(base.seconds, planner.report.BASELINE_TIME_BUDGET_S)
    scale = plan.speed_s_per_unit / REFERENCE_SPEED
    pixels = raster.width * raster.height / 1e6
    total += scale * (SCENE_S + SCENE_S_PER_MPIXEL * pixels) + output_seconds(inputs)
    if inputs.options.time_budget_s is not None:  # the job ends within its own budget (time_limit)
        total = min(total, inputs.options.time_budget_s)
    return float(total)


def plan_search_estimate(inputs: PlanSearchInputs, rasters: RasterLookup, settings: Settings) -> JobEstimate:
    """The :class:`JobEstimate` of a checked ``plan-search`` request (its orthomosaic's header from ``rasters``)."""
    raster = rasters(inputs.orthomosaic.raster_id)
    if raster is None:  # the check refuses this request before
        return JobEstimate(0.0)
    seconds = estimate_job(inputs, raster, settings.plan_process_count)
    ratio = 1.1 * seconds / settings.max_job_seconds  # a tenth to spare
    return JobEstimate(seconds, _advice(inputs, max(1.0, ratio)), ("inputs.horizon_s", "inputs.dt_s", "inputs.team"))
