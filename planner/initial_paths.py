"""The optimiser's initial paths: the controls an optimisation starts from at its first time level.

The kinds (``options.initial_paths``, :data:`planner.spec.INITIAL_PATHS`):

- ``random``: small random steps with a slight drift, seeded by the problem's seed and the robot
  (:func:`random_controls`);
- ``sweep``: the lawnmower's paths from the assignment's starts (:func:`planner.lawnmower.sweep_paths`);
- ``tour``: greedy tours through the map's mass peaks (:func:`tour_paths`);
- ``prefix``: ``random``, first optimised for the prefix-weighted ergodic metric
  (:func:`planner.objective.prefix_objective`); the runner runs that warm start;
- ``warm``: the problem's ``warm_start`` paths, e.g. the rest of an older plan when re-planning
  (:func:`warm_paths`).

A kind given as paths (:data:`PATH_KINDS`) is routed around the no-go zones and back to base
(:mod:`planner.repair`) before the optimiser sees it, then turned into each block's controls by its motion
model (:meth:`~planner.motion.base.MotionModel.controls_from_positions`). Which of the kinds tried wins is
the runner's business (:meth:`planner.runner.Runner.advance`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from planner.errors import InvalidProblemError
from planner.geometry import cell_centres
from planner.lawnmower import best_by_model, lane_paths, sweep_paths
from planner.problem import AgentTypeModel, Problem
from planner.repair import Router, repair_plan
from planner.starts import RobotStart
from planner.trajectory import Block

Array = NDArray[np.float64]
PathFn = Callable[[Problem, Sequence[int], Array], list[Array]]
"""``paths(problem, robots, starts)``: one ``(T, 2)`` path per robot (team indices) from starts ``(n, 2)``."""


def _mass_grid(problem: Problem) -> tuple[float, float, int, int, float, float, Array, Array, Array]:
    """The map's grid for the greedy paths: domain width and height, cells along x and y, cell width and
    height, cell centres along x and y (domain units), and the map's mass normalised to sum to 1 (``(ny, nx)``).
    """
    w, h = problem.basis.width, problem.basis.height
    g = np.asarray(problem.grid, dtype=np.float64)
    ny, nx = g.shape
    xs, ys = cell_centres(w, h, g.shape)
    return w, h, nx, ny, w / nx, h / ny, xs, ys, g / g.sum()


def _widest_first(problem: Problem, robots: Sequence[int]) -> list[int]:
    """Indices into ``robots`` by falling sweep rate (step x sensor radius), ties in team order."""
    rate = [problem.types[problem.robot_type[r]].step * problem.types[problem.robot_type[r]].radius for r in robots]
    return sorted(range(len(robots)), key=lambda i: (-rate[i], i))


def _segment_d2(X: Array, Y: Array, a: Array, b: Array) -> Array:
    """Squared distance from the points ``(X, Y)`` to the segment from ``a`` to ``b`` (domain units^2)."""
    ab = b - a
    tt = np.clip(((X - a[0]) * ab[0] + (Y - a[1]) * ab[1]) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    out: Array = (X - a[0] - tt * ab[0]) ** 2 + (Y - a[1] - tt * ab[1]) ** 2
    return out


def _pass_miss(t: AgentTypeModel, d2: Array) -> Array:
    """Probability that one straight full-speed pass misses a target at squared offset ``d2`` from it:
    ``(1 - p)^(chord / step)`` inside the sensor's radius, as :func:`planner.evaluate_plan` counts; 1 outside.
    """
    chord = 2.0 * np.sqrt(np.maximum(t.radius * t.radius - d2, 0.0))
    out: Array = np.exp((chord / t.step) * math.log1p(-min(t.detection_prob, 1.0 - 1e-12)))
    return out


def tour_paths(problem: Problem, robots: Sequence[int], starts: Array, *, n_peaks: int = 80) -> list[Array]:
    """Greedy tours through the map's mass peaks, one per robot, at full speed from ``starts``.

    The map is blurred at each type's sensor radius (the mass one pass would see); its local maxima are the
    waypoints. Types go widest sweep first; each robot in turn takes the waypoint with the best ratio of
    unseen mass to distance that its remaining path length still reaches, and the mass within its radius is
    then discounted by its detection probability. A path that runs out of waypoints holds its last one.
    """
    from scipy.ndimage import gaussian_filter, maximum_filter

    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    w, h, nx, ny, cw, ch, xs, ys, remaining = _mass_grid(problem)
    order = _widest_first(problem, robots)
    route: dict[int, list[Array]] = {i: [starts[i]] for i in range(len(robots))}
    budget = {
        i: (problem.horizon_steps - 1) * problem.types[problem.robot_type[robots[i]]].step for i in range(len(robots))
    }
    by_type: dict[int, list[int]] = {}
    for i in order:
        by_type.setdefault(problem.robot_type[robots[i]], []).append(i)
    for ti, mine in by_type.items():
        t = problem.types[ti]
        sig = (0.5 * t.radius / cw, 0.5 * t.radius / ch)
        X, Y = np.meshgrid(xs, ys)
        active = True
        while active:
            active = False
            for i in mine:
                blurred = gaussian_filter(remaining, sig, mode="constant")
                peaks = (
                    blurred
                    == maximum_filter(blurred, size=(max(3, int(2 * t.radius / ch)), max(3, int(2 * t.radius / cw))))
                ) & (blurred > 0)
                jj, ii = np.nonzero(peaks)
                if jj.size == 0:
                    continue
                val = blurred[jj, ii]
                top = np.argsort(-val)[:n_peaks]
                pts = np.stack([xs[ii[top]], ys[jj[top]]], axis=1)
                here = route[i][-1]
                dist = np.linalg.norm(pts - here, axis=1)
                ok = (dist <= budget[i]) & (dist > 0.5 * t.radius)
                if not ok.any():
                    continue
                score = np.where(ok, val[top] / (dist + 2.0 * t.radius), -np.inf)
                k = int(np.argmax(score))
                route[i].append(pts[k])
                budget[i] -= float(dist[k])
                # what the leg's sensor sees: the segment's neighbourhood, discounted by the detection prob
                d2 = _segment_d2(X, Y, here, pts[k])
                if problem.objective == "detection":
                    remaining = np.where(d2 <= t.radius * t.radius, remaining * _pass_miss(t, d2), remaining)
                else:
                    remaining = np.where(d2 <= t.radius * t.radius, remaining * (1.0 - t.detection_prob), remaining)
                active = True
    out = []
    for i, r in enumerate(robots):
        poly = np.array(route[i])
        t = problem.types[problem.robot_type[r]]
        n = problem.horizon_steps
        if len(poly) < 2:
            out.append(np.repeat(starts[i][None, :], n, axis=0))
            continue
        if not t.motion.stops_at_path_end:
            # keep driving past the last waypoint: back along the route
            poly = np.concatenate([poly, poly[::-1][1:], poly[1:]])
        margin = t.motion.turn_margin
        if margin > 0:
            # waypoints where the robot has room to turn, from its start
            poly = np.clip(poly, [margin, margin], [w - margin, h - margin])
            poly[0] = starts[i]
        out.append(t.motion.follow(poly, n))
    return out


def coverage_paths(
    problem: Problem, robots: Sequence[int], starts: Array, *, n_peaks: int = 40, n_headings: int = 16
) -> list[Array]:
    """Greedy legs that see new ground: one ``(T, 2)`` path per robot at full speed from ``starts``.

    What the capacity bound (:mod:`planner.bound`) asks of a plan: every sample on ground no sample has
    seen, the densest ground first. The robots take turns (widest sweep first, as :func:`tour_paths`), each
    choosing its next straight leg among the legs to the peaks of the unseen mass (the map blurred at its
    sensor's radius, the peaks well above the ground around them) and straight legs of four detection
    diameters in ``n_headings`` directions, by the unseen mass the leg's swath would see per unit
    length; the mass a leg sees is then discounted by what one pass detects at each offset
    (``(1 - p)^(chord / step)`` missed, as :func:`planner.evaluate_plan` counts), so later legs of any robot
    avoid it. Legs keep the sensor's radius (and the motion model's turn margin) in from the domain's edges,
    where a swath would see outside. Each robot follows its legs with its motion model's follower.
    """
    from scipy import fft
    from scipy.ndimage import maximum_filter, uniform_filter

    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    w, h, nx, ny, cw, ch, xs, ys, remaining = _mass_grid(problem)
    n = problem.horizon_steps
    types = {r: problem.types[problem.robot_type[r]] for r in robots}
    order = _widest_first(problem, robots)
    route: dict[int, list[Array]] = {i: [starts[i]] for i in range(len(robots))}
    budget = {i: (n - 1) * types[robots[i]].step for i in range(len(robots))}
    # per type, the FFT of its disc (the cells within its radius), for the unseen mass each cell's disc holds
    disc: dict[int, tuple[Array, tuple[int, int], int, int]] = {}
    for ti in {problem.robot_type[r] for r in robots}:
        t = problem.types[ti]
        ry, rx = max(1, int(round(t.radius / ch))), max(1, int(round(t.radius / cw)))
        jj, ii = np.mgrid[-ry : ry + 1, -rx : rx + 1]
        kernel = (((ii * cw) ** 2 + (jj * ch) ** 2) <= t.radius * t.radius).astype(np.float64)
        shape = (fft.next_fast_len(ny + 2 * ry, real=True), fft.next_fast_len(nx + 2 * rx, real=True))
        disc[ti] = (fft.rfft2(kernel, shape), shape, ry, rx)

    def disc_mass(ti: int) -> Array:
        k_hat, shape, ry, rx = disc[ti]
        full = fft.irfft2(fft.rfft2(remaining, shape) * k_hat, shape)
        out: Array = full[ry : ry + ny, rx : rx + nx]
        return out

    angles = np.arange(n_headings) * (2.0 * math.pi / n_headings)
    heads = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    live = set(range(len(robots)))
    while live:
        for i in order:
            if i not in live:
                continue
            r = robots[i]
            ti = problem.robot_type[r]
            t = types[r]
            if budget[i] < 0.5 * t.step:
                live.discard(i)
                continue
            inset = max(t.radius, min(t.motion.turn_margin, 0.25 * min(w, h)))
            lo = np.array([min(inset, 0.5 * w), min(inset, 0.5 * h)])
            hi = np.array([w, h]) - lo
            seen = disc_mass(ti)  # unseen mass within the radius of each cell
            here = route[i][-1]
            cands = []
            # peaks of the unseen mass well above the ground around them
            size = (max(3, int(4 * t.radius / ch) | 1), max(3, int(4 * t.radius / cw) | 1))
            local = uniform_filter(seen, size=(3 * size[0], 3 * size[1]), mode="constant")
            pk = (seen == maximum_filter(seen, size=size)) & (seen > 1.5 * local) & (seen > 0)
            jj, ii = np.nonzero(pk)
            if jj.size:
                top = np.argsort(-seen[jj, ii])[:n_peaks]
                pts = np.stack([xs[ii[top]], ys[jj[top]]], axis=1)
                d = np.linalg.norm(pts - here, axis=1)
                cands.extend(pts[(d <= budget[i]) & (d > 0.5 * t.radius)])
            reach = min(budget[i], 8.0 * t.radius)
            for u in heads:
                end = np.clip(here + reach * u, lo, hi)
                if float(np.linalg.norm(end - here)) > 0.5 * t.radius:
                    cands.append(end)
            if not cands:
                live.discard(i)
                continue
            ends = np.array(cands)
            lengths = np.linalg.norm(ends - here, axis=1)
            k = max(2, int(math.ceil(float(lengths.max()) / (0.5 * t.radius))))
            f = (np.arange(k) + 0.5) / k
            pts = here[None, None, :] + f[None, :, None] * (ends - here)[:, None, :]
            pi = np.clip((pts[..., 0] / cw).astype(np.int64), 0, nx - 1)
            pj = np.clip((pts[..., 1] / ch).astype(np.int64), 0, ny - 1)
            # the leg's swath sees about seen / (pi R^2) x W per unit length; sampled at k points along it
            gain = seen[pj, pi].mean(axis=1) * lengths
            score = gain / np.maximum(lengths, 1e-9)
            # the leg that sees the most unseen mass per unit length
            best = int(np.argmax(score))
            if score[best] <= 0:
                live.discard(i)
                continue
            end = ends[best]
            length = float(lengths[best])
            route[i].append(end)
            budget[i] -= length
            # discount what the pass sees (cells within the radius of the leg)
            a, b = here, end
            x0, x1 = min(a[0], b[0]) - t.radius, max(a[0], b[0]) + t.radius
            y0, y1 = min(a[1], b[1]) - t.radius, max(a[1], b[1]) + t.radius
            i0, i1 = max(0, int(x0 / cw)), min(nx, int(x1 / cw) + 1)
            j0, j1 = max(0, int(y0 / ch)), min(ny, int(y1 / ch) + 1)
            X, Y = np.meshgrid(xs[i0:i1], ys[j0:j1])
            remaining[j0:j1, i0:i1] *= _pass_miss(t, _segment_d2(X, Y, a, b))
    return [types[r].motion.drive(np.array(route[i]), starts[i], n) for i, r in enumerate(robots)]


def warm_paths(problem: Problem, robots: Sequence[int], starts: Array) -> list[Array]:
    """The problem's ``warm_start`` paths (e.g. what is left of an older plan) from ``starts`` ``(n, 2)``.

    Each robot's path is its ``warm_start`` entry shifted so that it begins at the robot's start, cut or
    held at its end to the horizon; without ``warm_start``, the sweep (:func:`planner.lawnmower.sweep_paths`).
    """
    given = problem.spec.warm_start
    if given is None:
        return sweep_paths(problem, robots, starts)
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    w, h = problem.basis.width, problem.basis.height
    n = problem.horizon_steps
    out = []
    for i, r in enumerate(robots):
        old = np.asarray(given[r], dtype=np.float64).reshape(-1, 2)
        xy = np.empty((n, 2))
        k = min(n, len(old))
        xy[:k] = old[:k]
        xy[k:] = old[-1]
        # the offset from where the old path began to the start, faded out over the first tenth of the path
        fade = np.clip(1.0 - np.arange(n) / max(1.0, 0.1 * n), 0.0, 1.0)[:, None]
        xy = xy + fade * (starts[i] - xy[0])
        xy[:, 0] = np.clip(xy[:, 0], 0.0, w)
        xy[:, 1] = np.clip(xy[:, 1], 0.0, h)
        out.append(xy)
    return out


def tour_or_coverage(problem: Problem, robots: Sequence[int], starts: Array) -> list[Array]:
    """The ``tour`` initial path: for the detection objective the greedy tours (:func:`tour_paths`), the
    greedy legs on new ground (:func:`coverage_paths`) or the lane cover (:func:`planner.lawnmower.lane_paths`),
    whichever the detection model ranks best; for the ergodic objective the tours.
    """
    if problem.objective != "detection":
        return tour_paths(problem, robots, starts)
    return best_by_model(
        problem, robots, (fn(problem, robots, starts) for fn in (tour_paths, coverage_paths, lane_paths))
    )


PATH_KINDS: dict[str, PathFn] = {"sweep": sweep_paths, "tour": tour_or_coverage, "warm": warm_paths}
"""The initial paths given as paths (the others are controls: ``random``, and ``prefix`` built on it)."""


def initial_controls(
    problem: Problem,
    kind: str,
    blocks: Sequence[Block],
    starts: Sequence[Sequence[RobotStart]],
    m: int,
    factor: int,
    routers: dict[int, Router],
) -> list[Array]:
    """Initial controls of every block for one kind of initial path (``random`` or one of :data:`PATH_KINDS`).

    ``starts[i]`` are block ``i``'s robot starts, in the block's order; ``m`` and ``factor`` the level's
    steps and time factor; ``routers`` caches each type's zone router between calls.

    Raises
    ------
    InvalidProblemError
        For a kind that is neither.
    """
    if kind in PATH_KINDS:
        flat = [s for block_starts in starts for s in block_starts]
        robots = [s.robot for s in flat]
        points = np.array([s.point for s in flat])
        paths = PATH_KINDS[kind](problem, robots, points)
        if problem.zones or any(t.return_to_start for t in problem.types):
            paths, _ = repair_plan(problem, list(paths), robots, routers)
        out = []
        first = 0
        for block in blocks:
            xy = np.stack(paths[first : first + block.n])
            first += block.n
            out.append(block.motion.controls_from_positions(xy, m, factor))
        return out
    if kind == "random":
        return [random_controls(problem, b, s, m) for b, s in zip(blocks, starts, strict=True)]
    raise InvalidProblemError(f"unknown initial path {kind!r}; expected random or one of {', '.join(PATH_KINDS)}")


def random_controls(problem: Problem, block: Block, starts: Sequence[RobotStart], m: int) -> Array:
    """Small random steps with a slight drift, seeded by the problem's seed and the robot (``m`` steps).

    Robots that share a start drift apart in directions fanned over 90 degrees around the direction to the
    map's centre of mass; without that, robots parked together stay together (a symmetric saddle the
    optimiser does not leave).
    """
    keys = [tuple(np.round(s.point, 9).tolist()) for s in starts]
    rngs = [np.random.default_rng([problem.seed, s.robot, 7919]) for s in starts]
    headings = []
    for j, s in enumerate(starts):
        same = [i for i, k in enumerate(keys) if k == keys[j]]
        headings.append(_fan_angle(problem.centre, s.point, same.index(j), len(same)))
    return block.motion.random_controls(rngs, headings, m)


def _fan_angle(centre: Array, point: Array, index: int, count: int) -> float:
    """Heading (radians from +x) of robot ``index`` of ``count`` sharing ``point``: towards ``centre``, fanned."""
    c = centre - point
    ang = math.atan2(c[1], c[0])
    if count > 1:
        ang += (index / (count - 1) - 0.5) * (math.pi / 2)
    return ang
