"""The lawnmower baseline: a boustrophedon sweep of the box holding most of the map's mass.

What a response team would fly without an optimiser, and what the optimised plans are compared with:

- the box: the axis-aligned box holding ``mass`` (default 90%) of the map, trimmed by equal quantiles of
  the two marginals (:func:`mass_box`);
- one strip per robot: the box is cut across the lanes into strips whose widths are proportional to each
  robot's sweep rate (speed x lane spacing), robots taking the strips in the order of their starts along
  the cut (no two transits cross);
- lanes ``0.95 x 2 r`` apart (``r`` the evaluator's detection radius of the robot's sensor), swept at full
  speed, back and forth; when the strip is done the robot sweeps it again in reverse;
- each robot transits straight from its start to the nearest corner of its strip's lane pattern;
- each robot follows the polyline with its motion model's follower
  (:meth:`~planner.motion.base.MotionModel.follow`): integrators exactly (one step of ``max_speed x dt`` per
  sample), diff-drive robots by pure pursuit with every turn within ``max_curvature``; lanes are kept the
  model's ``turn_margin`` (``2 / max_curvature`` for the diff drive, at most a quarter of the domain) in from
  the domain's edges so the turns stay inside;
- the orientation of the lanes (along x or along y) is the one the detection model ranks better.

:func:`sweep_paths` is also the optimiser's ``sweep`` initial path (:mod:`planner.initial_paths`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.checks import make_result
from planner.problem import Problem, build_problem
from planner.repair import repair_plan
from planner.result import PlanResult
from planner.spec import ProblemSpec
from planner.starts import given_starts

Array = NDArray[np.float64]


def mass_box(grid: Array, width: float, height: float, mass: float = 0.9) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)``: the box holding ``mass`` of the map, trimmed by equal marginal quantiles.

    The grid's rows are bottom-up, values at cell centres; the result is in domain units.
    """
    g = np.asarray(grid, dtype=np.float64)
    g = g / g.sum()
    ny, nx = g.shape
    ex = np.linspace(0.0, width, nx + 1)
    ey = np.linspace(0.0, height, ny + 1)
    cx = np.r_[0.0, np.cumsum(g.sum(axis=0))]
    cy = np.r_[0.0, np.cumsum(g.sum(axis=1))]

    def overlap(edges: Array, lo: float, hi: float) -> Array:
        out: Array = np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0.0, None) / np.diff(edges)
        return out

    def box(q: float) -> tuple[float, float, float, float]:
        x0, x1 = np.interp([q, 1.0 - q], cx, ex)
        y0, y1 = np.interp([q, 1.0 - q], cy, ey)
        return float(x0), float(x1), float(y0), float(y1)

    def held(q: float) -> float:
        x0, x1, y0, y1 = box(q)
        return float(overlap(ey, y0, y1) @ g @ overlap(ex, x0, x1))

    lo, hi = 0.0, 0.5 - 1e-9
    if held(0.0) <= mass:
        return box(0.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if held(mid) >= mass:
            lo = mid
        else:
            hi = mid
    return box(lo)


def _lanes(a0: float, a1: float, b0: float, b1: float, spacing: float) -> list[tuple[float, float, float]]:
    """Lanes ``(a, b_from, b_to)`` covering ``[a0, a1]`` at most ``spacing`` apart, alternating direction."""
    n = max(1, math.ceil((a1 - a0) / spacing - 1e-9))
    gap = (a1 - a0) / n
    out = []
    for i in range(n):
        a = a0 + (i + 0.5) * gap
        out.append((a, b0, b1) if i % 2 == 0 else (a, b1, b0))
    return out


def _pattern(lanes: list[tuple[float, float, float]], along_x: bool) -> Array:
    pts = []
    for a, b_from, b_to in lanes:
        pts.append((b_from, a) if along_x else (a, b_from))
        pts.append((b_to, a) if along_x else (a, b_to))
    return np.array(pts, dtype=np.float64)


def _strip_pattern(start: Array, pattern: Array) -> Array:
    """The pattern entered at the corner nearest ``start`` (reversed or mirrored as needed)."""
    options = [pattern, pattern[::-1]]
    # mirror each lane's direction: swap the two ends of every lane
    mirrored = pattern.reshape(-1, 2, 2)[:, ::-1, :].reshape(-1, 2)
    options += [mirrored, mirrored[::-1]]
    return min(options, key=lambda p: float(np.linalg.norm(p[0] - start)))


def _robot_path(problem: Problem, robot: int, start: Array, pattern: Array) -> Array:
    t = problem.types[problem.robot_type[robot]]
    n = problem.horizon_steps
    need = 2.0 * (n + 4) * t.step
    sweep = _strip_pattern(start, pattern)
    pieces = [start[None, :], sweep]
    length = float(np.linalg.norm(sweep[0] - start)) + float(np.sum(np.linalg.norm(np.diff(sweep, axis=0), axis=1)))
    forward = False
    guard = 0
    while length < need and guard < 100_000:
        nxt = sweep if forward else sweep[::-1]
        pieces.append(nxt)
        length += float(np.sum(np.linalg.norm(np.diff(nxt, axis=0), axis=1))) + 1e-12
        forward = not forward
        guard += 1
    return t.motion.drive(np.concatenate(pieces), start, n)


def _layout(
    problem: Problem, robots: Sequence[int], anchors: Array, along_x: bool, box: tuple[float, float, float, float]
) -> list[Array]:
    """Each robot's lane pattern (polyline of lane ends) for one orientation."""
    w, h = problem.basis.width, problem.basis.height
    x0, x1, y0, y1 = box
    # a: the coordinate across the lanes (cut into strips), b: along the lanes
    a0, a1, b0, b1 = (y0, y1, x0, x1) if along_x else (x0, x1, y0, y1)
    la, lb = (h, w) if along_x else (w, h)
    types = [problem.types[problem.robot_type[r]] for r in robots]
    spacing = [0.95 * 2.0 * t.radius for t in types]
    rate = np.array([t.step * sp for t, sp in zip(types, spacing, strict=True)])
    order = sorted(range(len(robots)), key=lambda i: (float(anchors[i][1] if along_x else anchors[i][0]), i))
    edges = a0 + (a1 - a0) * np.r_[0.0, np.cumsum(rate[order]) / rate.sum()]
    patterns: list[Array] = [np.zeros((0, 2))] * len(robots)
    for slot, i in enumerate(order):
        t = types[i]
        lo, hi = float(edges[slot]), float(edges[slot + 1])
        blo, bhi = b0, b1
        if t.motion.turn_margin > 0:
            # lanes kept in from the domain's edges so that the turns between them stay inside
            m = min(t.motion.turn_margin, 0.25 * min(la, lb))
            lo, hi = max(lo, m), min(hi, la - m)
            blo, bhi = max(blo, m), min(bhi, lb - m)
            if hi < lo:
                lo = hi = 0.5 * (lo + hi)
            if bhi < blo:
                blo = bhi = 0.5 * (blo + bhi)
        patterns[i] = _pattern(_lanes(lo, hi, blo, bhi, spacing[i]), along_x)
    return patterns


def sweep_paths(
    problem: Problem, robots: Sequence[int], starts: Array, *, mass: float = 0.9, orientation: str = "auto"
) -> list[Array]:
    """Lawnmower paths ``(T, 2)`` of the given robots (team indices) from ``starts`` ``(n, 2)``.

    ``orientation``: ``"x"`` (lanes along x), ``"y"`` or ``"auto"`` (the one the detection model ranks
    better; see the module docstring).
    """
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    box = mass_box(problem.grid, problem.basis.width, problem.basis.height, mass)

    def along(along_x: bool) -> list[Array]:
        patterns = _layout(problem, robots, starts, along_x, box)
        return [_robot_path(problem, r, starts[i], patterns[i]) for i, r in enumerate(robots)]

    return best_orientation(problem, robots, orientation, along)


def best_orientation(
    problem: Problem, robots: Sequence[int], orientation: str, paths_along: Callable[[bool], list[Array]]
) -> list[Array]:
    """The paths ``paths_along(along_x)`` of the given robots for ``orientation`` ``"x"`` (lanes along x) or
    ``"y"``; for ``"auto"`` those of the two the detection model ranks better (the lower value; x on a tie).
    """
    if orientation != "auto":
        return paths_along(orientation == "x")
    return best_by_model(problem, robots, (paths_along(along_x) for along_x in (True, False)))


def best_by_model(problem: Problem, robots: Sequence[int], candidates: Iterable[list[Array]]) -> list[Array]:
    """Of the candidate path sets (each one ``(T, 2)`` path per robot of ``robots``, team indices, built as
    they are ranked), the one the detection model ranks best (the lowest value; the first on a tie).
    """
    model = problem.detection_model()
    return min(
        candidates,
        key=lambda paths: model.value([(problem.robot_type[r], p) for r, p in zip(robots, paths, strict=True)]),
    )


def plan_lawnmower(
    problem: Problem | ProblemSpec,
    starts: ArrayLike | None = None,
    *,
    mass: float = 0.9,
    orientation: str = "auto",
) -> PlanResult:
    """The lawnmower baseline as a plan (see the module docstring).

    Parameters
    ----------
    problem : Problem or ProblemSpec
    starts : (N, 2) array-like, optional
        One start per robot in team order (domain units), e.g. the starts of a plan to compare with.
        Default: the problem's ``starts``; without them each robot starts at the allowed point nearest to
        its strip.
    mass : float
        Share of the map's mass the swept box holds.
    orientation : {"auto", "x", "y"}
        Direction of the lanes.

    Returns
    -------
    PlanResult
        ``method`` and ``planner`` are ``"lawnmower"``; scored and checked like any plan.
    """
    t0 = time.perf_counter()
    if isinstance(problem, ProblemSpec):
        problem = build_problem(problem)
    robots = list(range(problem.n_robots))
    given = given_starts(problem, starts)
    refs: list[dict[str, object]]
    if given is not None:
        st = given
        refs = [{"kind": "fixed"} for _ in robots]
        how = "lawnmower sweep of the 90%-mass box from the given starts"
    else:
        st, refs = _nearest_starts(problem, mass, orientation)
        how = "lawnmower sweep of the 90%-mass box from the allowed starts nearest each strip"
    paths = sweep_paths(problem, robots, st, mass=mass, orientation=orientation)
    if problem.zones or any(t.return_to_start or t.active < problem.horizon_steps for t in problem.types):
        paths, repaired = repair_plan(problem, list(paths))
        if repaired:
            how += " (paths routed around no-go zones / back to base)"
    wall = time.perf_counter() - t0
    return make_result(
        problem,
        method="lawnmower",
        planner="lawnmower",
        positions=paths,
        starts=st,
        refs=refs,
        how=how,
        wall_s=wall,
        timings={"total_s": wall},
    )


def _nearest_starts(problem: Problem, mass: float, orientation: str) -> tuple[Array, list[dict[str, object]]]:
    """Starts for robots without given ones: the allowed point nearest to the entry of each one's strip."""
    robots = list(range(problem.n_robots))
    anchors = np.array([np.mean([o.point for o in problem.types[ti].options], axis=0) for ti in problem.robot_type])
    box = mass_box(problem.grid, problem.basis.width, problem.basis.height, mass)
    along_x = orientation != "y"
    patterns = _layout(problem, robots, anchors, along_x, box)
    starts = np.empty((len(robots), 2))
    refs: list[dict[str, object]] = []
    for i, r in enumerate(robots):
        entry = _strip_pattern(anchors[i], patterns[i])[0]
        t = problem.types[problem.robot_type[r]]
        best = min(t.places, key=lambda pl: float(np.linalg.norm(pl.nearest(entry) - entry)))
        starts[i] = best.nearest(entry)
        refs.append({"kind": best.kind, "index": best.index})
    return starts, refs


# --------------------------------------------------------------------------------------------------
# the lane cover: lanes of the whole team that never overlap, entered where each robot starts
# --------------------------------------------------------------------------------------------------


def lane_spacing(radius: float, sweep_width: float) -> float:
    """Spacing of a robot's lanes in the lane cover: the sweep width, or 97% of the disc's diameter when
    wider (adjacent passes then barely overlap: a pass detects at most ``W`` per unit length whatever the
    spacing, so spacing them up to ``2 R`` apart loses nothing and saves the overlap; domain units).
    """
    return max(float(sweep_width), 0.97 * 2.0 * float(radius))


def _band_route(start: Array, lanes: list[tuple[float, float, float]], along_x: bool, budget: float) -> Array:
    """A boustrophedon over a band's lanes ``(a, b_lo, b_hi)`` from ``start``, entered on the lane nearest
    the start at the start's own position along it (no transit flown over the lane), the longer side of
    that lane first, then lane after lane towards the side of the band with more lanes.
    """
    sa, sb = (start[1], start[0]) if along_x else (start[0], start[1])
    k0 = int(np.argmin([abs(a - sa) for a, _, _ in lanes]))
    a, lo, hi = lanes[k0]
    b_in = float(np.clip(sb, lo, hi))
    to_hi = hi - b_in >= b_in - lo
    pts = [(b_in, a), (hi if to_hi else lo, a)]
    step = 1 if (len(lanes) - 1 - k0) >= k0 else -1
    order = list(range(k0 + step, len(lanes) if step > 0 else -1, step)) + list(
        range(k0 - step, -1 if step > 0 else len(lanes), -step)
    )
    at_hi = to_hi
    length = abs(pts[1][0] - pts[0][0])
    for k in order:
        if length >= budget:
            break
        a, lo, hi = lanes[k]
        first, last = (hi, lo) if at_hi else (lo, hi)
        pts.append((first, a))
        pts.append((last, a))
        length += abs(hi - lo)
        at_hi = not at_hi
    out = np.array([(b, a) if along_x else (a, b) for b, a in pts], dtype=np.float64)
    return out


def lane_paths(problem: Problem, robots: Sequence[int], starts: Array, *, orientation: str = "auto") -> list[Array]:
    """The lane cover: ``(T, 2)`` paths of the given robots (team indices) from ``starts`` ``(n, 2)``.

    The domain is cut across the lanes into one band per robot (widths proportional to each robot's sweep
    rate, robots taking the bands in the order of their starts across them, as the lawnmower's strips);
    each band holds lanes :func:`lane_spacing` apart, half a spacing (at least the motion model's turn
    margin) in from the domain's edges and the band's, along the whole domain. A robot enters the lane
    nearest its start where it starts and flies the longer side of it first, then lane after lane
    (:func:`_band_route`), so no two samples of the team see the same ground except at the turns. The
    orientation (lanes along x or along y) is the one the detection model ranks better.
    """
    from planner.patterns.base import sweep_width_m

    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    w, h = problem.basis.width, problem.basis.height
    types = [problem.types[problem.robot_type[r]] for r in robots]
    spacing = [
        lane_spacing(t.radius, sweep_width_m(problem, problem.robot_type[r]))
        for r, t in zip(robots, types, strict=True)
    ]
    rate = np.array([t.step * s for t, s in zip(types, spacing, strict=True)])

    def along(along_x: bool) -> list[Array]:
        la, lb = (h, w) if along_x else (w, h)
        order = sorted(range(len(robots)), key=lambda i: (float(starts[i][1] if along_x else starts[i][0]), i))
        edges = la * np.r_[0.0, np.cumsum(rate[order]) / rate.sum()]
        paths: list[Array] = [np.zeros((0, 2))] * len(robots)
        for slot, i in enumerate(order):
            t = types[i]
            s = spacing[i]
            m = min(t.motion.turn_margin, 0.25 * min(la, lb))
            lo = max(float(edges[slot]), m)
            hi = min(float(edges[slot + 1]), la - m)
            if hi < lo:
                lo = hi = 0.5 * (lo + hi)
            n_lanes = max(1, int((hi - lo) / s + 1e-9))
            a0 = 0.5 * (lo + hi) - 0.5 * (n_lanes - 1) * s
            b_lo, b_hi = max(0.5 * s, m), min(lb - 0.5 * s, lb - m)
            if b_hi < b_lo:
                b_lo = b_hi = 0.5 * lb
            lanes = [(a0 + k * s, b_lo, b_hi) for k in range(n_lanes)]
            n = problem.horizon_steps
            route = _band_route(starts[i], lanes, along_x, 2.0 * (n + 4) * t.step)
            poly = np.concatenate([starts[i][None, :], route])
            if float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1))) < 2.0 * (n + 4) * t.step:
                poly = np.concatenate([poly, poly[::-1][1:]])
            paths[i] = t.motion.drive(poly, starts[i], n)
        return paths

    return best_orientation(problem, robots, orientation, along)
