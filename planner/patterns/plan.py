"""An IAMSAR pattern as a plan: waypoints driven by each type's motion model, zones respected, scored.

For each robot type (:mod:`planner.patterns.base`): the track spacing is the type's sweep width
(:func:`~planner.patterns.base.sweep_width_m`), the pattern module gives one waypoint polyline per robot of
the type (the area split among them), and each robot:

- transits straight from its start to the polyline's first waypoint;
- has every stretch of the polyline inside a no-go zone closed to its type cut out and the pieces joined
  by zone-free routes (:class:`planner.repair.Router`): legs clipped and rerouted;
- flies it at full speed with its motion model's follower (integrators exactly, diff drives by pure
  pursuit within their turning radius; waypoints kept the model's turn margin in from the domain's edges),
  back and forth until the horizon;
- and the finished paths of repairable models are made exact (zones, return to base, endurance:
  :func:`planner.repair.repair_plan`).

:func:`plan_pattern` returns a :class:`~planner.result.PlanResult` like any method's (``planner`` is
``"pattern"``), so it is exported like any plan; :func:`best_pattern` plans every pattern from given starts
and keeps the one an evaluation ranks best (the ``pattern`` baseline of :func:`planner.report.plan_metrics`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from planner.checks import make_result
from planner.errors import InvalidProblemError
from planner.patterns import PATTERN_TABLE
from planner.patterns.base import (
    Array,
    PatternContext,
    SearchArea,
    datum,
    heading_vector,
    searchable_area,
    sweep_width_m,
)
from planner.problem import AgentTypeModel, Problem, build_problem
from planner.progress import Tracker
from planner.repair import Router, repair_plan
from planner.result import PlanResult
from planner.spec import PATTERNS, ProblemSpec
from planner.starts import given_starts
from planner.zones import any_contains


def _densify(poly: Array, step: float) -> Array:
    """The polyline's vertices with points added so that none is more than ``step`` from the next."""
    out = [poly[:1]]
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        m = max(1, int(np.ceil(float(np.hypot(*(b - a))) / step)))
        f = np.arange(1, m + 1)[:, None] / m
        out.append(a[None] + f * (b - a)[None])
    return np.concatenate(out)


def route_around(poly: Array, t: AgentTypeModel, router: Router | None) -> Array:
    """``poly`` with the stretches inside the type's zones cut out and the pieces joined by zone-free routes
    (a piece no route reaches is dropped).
    """
    if router is None or len(poly) < 2:
        return poly
    dense = _densify(poly, t.step)
    bad = any_contains(t.zones, dense, router.tol)
    if not bad.any():
        return poly
    out: list[Array] = []
    i = 0
    n = len(dense)
    while i < n:
        if bad[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and not bad[j + 1]:
            j += 1
        run = dense[i : j + 1]
        if out:
            path = router.route(out[-1], run[0])
            if path is None:
                i = j + 1
                continue
            out.extend(path[1:-1])
        out.extend(run)
        i = j + 1
    return np.array(out) if len(out) >= 2 else poly[:1]


def drive(problem: Problem, robot: int, start: Array, poly: Array, router: Router | None) -> Array:
    """``(T, 2)`` samples of one robot: straight to the polyline, then along it back and forth."""
    t = problem.types[problem.robot_type[robot]]
    n = problem.horizon_steps
    need = 2.0 * (n + 4) * t.step
    base = route_around(np.concatenate([start[None], poly]), t, router)
    pieces = [base]
    sweep = base[1:] if len(base) > 1 else base
    length = float(np.sum(np.hypot(*np.diff(base, axis=0).T)))
    forward = False
    guard = 0
    while length < need and guard < 100_000 and len(sweep) > 1:
        nxt = sweep if forward else sweep[::-1]
        pieces.append(nxt)
        length += float(np.sum(np.hypot(*np.diff(nxt, axis=0).T))) + 1e-12
        forward = not forward
        guard += 1
    return t.motion.drive(np.concatenate(pieces), start, n)


def pattern_context(problem: Problem, type_index: int, starts: Array, area: SearchArea | None = None) -> PatternContext:
    """The context a pattern module plans one type from (starts ``(n, 2)`` of its robots, team order)."""
    t = problem.types[type_index]
    spacing = sweep_width_m(problem, type_index)
    area = area or searchable_area(problem)
    wind = problem.spec.options.wind_from_deg
    heading = area.u.copy() if wind is None else heading_vector(float(wind))
    return PatternContext(
        problem=problem,
        type_index=type_index,
        starts=np.asarray(starts, dtype=np.float64).reshape(-1, 2),
        spacing=spacing,
        margin=t.motion.turn_margin,
        area=area,
        datum=datum(problem, spacing),
        heading=heading,
        length=t.step * max(1, t.active - 1),
    )


def pattern_polylines(problem: Problem, name: str, starts: Array, area: SearchArea | None = None) -> list[Array]:
    """Each robot's waypoint polyline of pattern ``name`` (team order), from ``starts`` ``(N, 2)``."""
    if name not in PATTERN_TABLE:
        raise InvalidProblemError(f"unknown pattern {name!r}; expected one of {', '.join(PATTERNS)}")
    area = area or searchable_area(problem)
    out: list[Array] = [np.zeros((0, 2))] * problem.n_robots
    for ti in range(len(problem.types)):
        robots = [r for r in range(problem.n_robots) if problem.robot_type[r] == ti]
        ctx = pattern_context(problem, ti, starts[robots], area)
        for r, poly in zip(robots, PATTERN_TABLE[name](ctx), strict=True):
            out[r] = poly
    return out


def _nearest_starts(problem: Problem, name: str, area: SearchArea) -> tuple[Array, list[dict[str, object]]]:
    """Starts for robots without given ones: the allowed point nearest each robot's first waypoint."""
    anchors = np.array([np.mean([o.point for o in problem.types[ti].options], axis=0) for ti in problem.robot_type])
    polys = pattern_polylines(problem, name, anchors, area)
    starts = np.empty((problem.n_robots, 2))
    refs: list[dict[str, object]] = []
    for r, poly in enumerate(polys):
        entry = poly[0] if len(poly) else anchors[r]
        t = problem.types[problem.robot_type[r]]
        best = min(t.places, key=lambda pl: float(np.linalg.norm(pl.nearest(entry) - entry)))
        starts[r] = best.nearest(entry)
        refs.append({"kind": best.kind, "index": best.index})
    return starts, refs


def plan_pattern(
    problem: Problem | ProblemSpec,
    name: str,
    starts: ArrayLike | None = None,
    *,
    tracker: Tracker | None = None,
    routers: dict[int, Router] | None = None,
) -> PlanResult:
    """Pattern ``name`` as a plan (module docstring).

    Parameters
    ----------
    problem : Problem or ProblemSpec
    name : str
        One of :data:`planner.spec.PATTERNS`.
    starts : (N, 2) array-like, optional
        One start per robot in team order (domain units), e.g. a plan's starts to compare with. Default: the
        problem's ``starts``; without them each robot starts at the allowed point nearest its first waypoint.
    tracker : Tracker, optional
        Progress of :func:`planner.plan`: the stages ``laying out`` (one unit per sample laid out) and
        ``checking`` (one unit per robot).
    routers : dict, optional
        Zone routers per type index, shared between calls on the same problem.

    Returns
    -------
    PlanResult
        ``method`` is ``name``, ``planner`` ``"pattern"``; ``info["pattern"]`` holds per type the track
        spacing (m), and the pattern's datum and long axis.
    """
    t0 = time.perf_counter()
    if isinstance(problem, ProblemSpec):
        problem = build_problem(problem)
    if name not in PATTERN_TABLE:
        raise InvalidProblemError(f"unknown pattern {name!r}; expected one of {', '.join(PATTERNS)}")
    routers = {} if routers is None else routers
    area = searchable_area(problem)
    given = given_starts(problem, starts)
    refs: list[dict[str, object]]
    if given is not None:
        st = given
        refs = [{"kind": "fixed"} for _ in range(problem.n_robots)]
        how = f"IAMSAR {name.replace('_', ' ')} pattern from the given starts"
    else:
        st, refs = _nearest_starts(problem, name, area)
        how = f"IAMSAR {name.replace('_', ' ')} pattern from the allowed starts nearest each robot's first waypoint"
    n_samples = problem.n_robots * problem.horizon_steps
    work = {"laying out": n_samples, "checking": problem.n_robots}
    if tracker is not None:
        tracker.total = max(1, sum(work.values()))
    w, h = problem.basis.width, problem.basis.height
    tol = 1e-9 * max(w, h)
    for ti, t in enumerate(problem.types):
        if t.zones and ti not in routers:
            routers[ti] = Router(t, w, h, tol)
    polys = pattern_polylines(problem, name, st, area)
    paths: list[Array] = []
    with tracker.stage("laying out", work["laying out"]) if tracker is not None else contextlib.nullcontext():
        for r in range(problem.n_robots):
            paths.append(drive(problem, r, st[r], polys[r], routers.get(problem.robot_type[r])))
            if tracker is not None:
                tracker.tick(problem.horizon_steps)
                tracker.report("laying out", f"{name}: robot {r + 1} of {problem.n_robots} laid out")
    with tracker.stage("checking", work["checking"]) if tracker is not None else contextlib.nullcontext():
        if tracker is not None:
            tracker.report("checking", f"{name}: checking the paths", force=True)
        t_rep = time.perf_counter()
        repaired: list[str] = []
        if problem.zones or any(t.return_to_start or t.active < problem.horizon_steps for t in problem.types):
            paths, repaired = repair_plan(problem, paths, routers=routers)
            if repaired:
                how += " (paths routed around no-go zones / back to base)"
        t_repaired = time.perf_counter() - t_rep
        spacings = [sweep_width_m(problem, ti) for ti in range(len(problem.types))]
        info: dict[str, object] = {
            "pattern": {
                "name": name,
                "long_axis_deg": float(np.degrees(np.arctan2(area.u[0], area.u[1])) % 180.0),
                "types": [
                    {"type": t.name, "track_spacing_m": spacings[ti], "datum": datum(problem, spacings[ti]).tolist()}
                    for ti, t in enumerate(problem.types)
                ],
            },
            "repaired": repaired,
        }
        wall = time.perf_counter() - t0
        result = make_result(
            problem,
            method=name,
            planner="pattern",
            positions=paths,
            starts=st,
            refs=refs,
            how=how,
            wall_s=wall,
            timings={"repair_s": t_repaired, "total_s": wall},
            info=info,
        )
        if tracker is not None:
            tracker.tick(work["checking"])
    if tracker is not None:
        result.info["work"] = {
            "stages": dict(tracker.stages),
            "planned": tracker.total,
            "overflow": tracker.overflow,
            "shortfall": tracker.shortfall,
        }
    return result


def best_pattern(
    problem: Problem,
    starts: ArrayLike,
    score: Callable[[PlanResult], float],
    names: Sequence[str] = PATTERNS,
    deadline: float | None = None,
) -> tuple[PlanResult, dict[str, float]]:
    """Every pattern of ``names`` from ``starts``, and the one with the lowest ``score`` (a failed plan only
    when every one failed); with each pattern's score by name (``inf`` for a failed plan).

    ``deadline`` (``time.monotonic()`` seconds): a pattern after the first is planned only when the slowest
    one so far (its plan and score) would end before it; those left out have no score.
    """
    routers: dict[int, Router] = {}
    scored: list[tuple[float, int, PlanResult]] = []
    scores: dict[str, float] = {}
    slowest = 0.0
    for i, name in enumerate(names):
        t0 = time.monotonic()
        if deadline is not None and i > 0 and t0 + slowest > deadline:
            break
        res = plan_pattern(problem, name, starts, routers=routers)
        s = score(res) if res.status != "failed" else float("inf")
        scores[name] = s
        scored.append((s, i, res))
        slowest = max(slowest, time.monotonic() - t0)
    best = min(scored, key=lambda x: (x[0], x[1]))[2]
    return best, scores
