"""Exact repair of finished paths: no-go zones, return to start, endurance.

The optimiser's penalties (:class:`~planner.objective.ZoneTerm`, :class:`~planner.objective.ReturnTerm`)
bring paths close to what is asked; this module makes it exact for the robots whose motion model is
``repairable`` (the integrator: straight steps in any direction), keeping every step within
``max_speed * dt``:

- **zones**: the path is walked in time order; a sample inside a zone closed to the robot's type, a step
  across one, or a sample cut off from the start by zones is skipped, and the robot goes from the last good
  sample to the next good one along a zone-free route (straight when the chord is clear, else a shortest
  path on the type's zone raster through cells clear of the zones, pulled taut with exact segment tests).
  The route is driven in steps of at most one step length that land on its corners (a chord across a
  corner could clip the zone). When the detour takes longer than the samples it replaces, the rest of the
  path is delayed and its end dropped.
- **return to start**: when the last active sample is more than one step from the start, the path is cut
  at the latest sample from which a zone-free route back to the start fits in the remaining time, and
  that route is driven; the robot then waits at its start.
- **endurance**: samples after the last active one are set to it (the robot has stopped).

Paths of the other models are not repaired here (the diff drive: a route with bounded curvature is a
different problem): their penalties are raised until they hold, and the final checks report any violation.
Any robot is held still after its endurance.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import label
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planner.problem import AgentTypeModel, Problem
from planner.zones import ZoneGeometry, any_contains, any_crosses

Array = NDArray[np.float64]


class Router:
    """Zone-free routes for one type on its zone raster (cells clear of the zones by 1.5 cells)."""

    def __init__(self, t: AgentTypeModel, width: float, height: float, tol: float) -> None:
        assert t.sdf is not None
        self.zones: list[ZoneGeometry] = t.zones
        self.tol = tol
        vals = t.sdf.values
        self.ny, self.nx = vals.shape
        self.cw, self.ch = width / self.nx, height / self.ny
        cell = math.hypot(self.cw, self.ch)
        self.free = vals > 1.5 * cell
        self.labels, _ = label(vals > 0, structure=np.ones((3, 3), dtype=bool))
        self.graph = self._graph()
        self.free_idx = np.flatnonzero(self.free.ravel())
        self.free_xy = self.centres(self.free_idx)

    def _graph(self) -> csr_matrix:
        ny, nx = self.ny, self.nx
        idx = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, wts = [], [], []
        for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
            j0, j1 = 0, ny - dj
            i0, i1 = max(0, -di), nx - max(0, di)
            a = idx[j0:j1, i0:i1]
            b = idx[j0 + dj : j1 + dj, i0 + di : i1 + di]
            ok = self.free[j0:j1, i0:i1] & self.free[j0 + dj : j1 + dj, i0 + di : i1 + di]
            length = math.hypot(di * self.cw, dj * self.ch)
            rows.append(a[ok])
            cols.append(b[ok])
            wts.append(np.full(int(ok.sum()), length))
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        w = np.concatenate(wts)
        n = ny * nx
        return csr_matrix((np.r_[w, w], (np.r_[r, c], np.r_[c, r])), shape=(n, n))

    def centres(self, flat: NDArray[np.intp]) -> Array:
        """Centres ``(n, 2)`` of cells by flat index."""
        j, i = np.divmod(np.asarray(flat), self.nx)
        return np.stack([(i + 0.5) * self.cw, (j + 0.5) * self.ch], axis=1)

    def cell_of(self, p: Array) -> int:
        """Flat index of the cell holding ``p``."""
        i = min(self.nx - 1, max(0, int(p[0] / self.cw)))
        j = min(self.ny - 1, max(0, int(p[1] / self.ch)))
        return int(j * self.nx + i)

    def component(self, pts: Array) -> NDArray[np.intp]:
        """Label of the zone-free component (8-connected raster cells) holding each point (0: a zone cell)."""
        i = np.clip((pts[:, 0] / self.cw).astype(int), 0, self.nx - 1)
        j = np.clip((pts[:, 1] / self.ch).astype(int), 0, self.ny - 1)
        out: NDArray[np.intp] = self.labels[j, i]
        return out

    def clear(self, a: Array, b: Array) -> bool:
        """Whether the segment ``a-b`` stays out of every zone (exact)."""
        return not bool(any_crosses(self.zones, a[None], b[None], self.tol)[0])

    def _entry(self, p: Array) -> int | None:
        """A free cell whose centre ``p`` sees directly (the nearest such among the 64 nearest free cells)."""
        if self.free_idx.size == 0:
            return None
        d = np.hypot(*(self.free_xy - p).T)
        for k in np.argsort(d)[:64]:
            if self.clear(p, self.free_xy[k]):
                return int(self.free_idx[k])
        return None

    def route(self, a: Array, b: Array) -> Array | None:
        """A zone-free polyline ``(k, 2)`` from ``a`` to ``b`` (both ends included), or None."""
        if self.clear(a, b):
            return np.stack([a, b])
        ca, cb = self._entry(a), self._entry(b)
        if ca is None or cb is None:
            return None
        limit = 4.0 * float(np.hypot(*(b - a))) + 20.0 * max(self.cw, self.ch) * 10
        dist, pred = dijkstra(self.graph, indices=ca, return_predecessors=True, limit=limit)
        if not np.isfinite(dist[cb]):
            dist, pred = dijkstra(self.graph, indices=ca, return_predecessors=True)
            if not np.isfinite(dist[cb]):
                return None
        cells = [cb]
        while cells[-1] != ca:
            cells.append(int(pred[cells[-1]]))
        pts = np.concatenate([a[None], self.centres(np.array(cells[::-1])), b[None]])
        return self.pull(pts)

    def pull(self, pts: Array) -> Array:
        """Shortcut a zone-free polyline: from each kept vertex, jump to the farthest one seen directly."""
        out = [pts[0]]
        k = 0
        n = len(pts)
        while k < n - 1:
            # gallop then bisect for the farthest visible vertex (visibility is nearly monotone along a path)
            lo, step = k + 1, 1
            while lo + step < n and self.clear(pts[k], pts[lo + step]):
                lo += step
                step *= 2
            hi = min(n - 1, lo + step)
            while hi > lo:
                if self.clear(pts[k], pts[hi]):
                    lo = hi
                    break
                mid = (lo + hi + 1) // 2
                if mid == hi:
                    hi -= 1
                elif self.clear(pts[k], pts[mid]):
                    lo = mid
                else:
                    hi = mid - 1
            k = lo
            out.append(pts[k])
        return np.array(out)


def drive(poly: Array, step: float, min_steps: int = 0) -> Array:
    """Samples ``(k, 2)`` after ``poly[0]`` along a polyline, each step at most ``step``, on every corner.

    Each edge of length ``L`` gets ``ceil(L / step)`` equal steps; with ``min_steps`` more than that, the
    extra steps go to the edges with the longest steps (slower driving), so the route takes that long.
    """
    seg = np.diff(poly, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    keep = lengths > 0
    seg, lengths = seg[keep], lengths[keep]
    starts = poly[:-1][keep]
    if lengths.size == 0:
        return np.repeat(poly[-1][None], max(0, min_steps), axis=0)
    n = np.maximum(1, np.ceil(lengths / step * (1.0 - 1e-12))).astype(int)
    extra = min_steps - int(n.sum())
    while extra > 0:
        k = int(np.argmax(lengths / n))
        n[k] += 1
        extra -= 1
    out = []
    for a, e, m in zip(starts, seg, n, strict=True):
        f = np.arange(1, m + 1)[:, None] / m
        out.append(a[None] + f * e[None])
    return np.concatenate(out)


def repair_zones(xy: Array, step: float, router: Router, active: int) -> Array:
    """The first ``active`` samples of a path with every zone violation routed around (see the module)."""
    zones = router.zones
    tol = router.tol
    pts = xy[:active]
    start_comp = int(router.component(pts[:1])[0])
    bad_pt = any_contains(zones, pts, tol)
    if start_comp > 0:
        # cut off from the start (a sample in a raster cell on a zone's edge, label 0, is judged exactly only)
        comp = router.component(pts)
        bad_pt |= (comp != start_comp) & (comp > 0)
    bad_pt[0] = False
    bad_seg = any_crosses(zones, pts[:-1], pts[1:], tol) if active > 1 else np.zeros(0, dtype=bool)
    if not bad_pt.any() and not bad_seg.any():
        return pts.copy()
    out: list[Array] = [pts[0]]
    i = 0
    good = np.flatnonzero(~bad_pt)
    while len(out) < active and i < active - 1:
        j = i + 1
        if not bad_pt[j] and not bad_seg[i]:
            out.append(pts[j])
            i = j
            continue
        later = good[good > i]
        routed = False
        for k in later[:8]:
            poly = router.route(out[-1], pts[int(k)])
            if poly is None:
                continue
            out.extend(drive(poly, step, int(k) - i))
            i = int(k)
            routed = True
            break
        if not routed:
            break
    res = np.array(out[:active])
    if len(res) < active:
        res = np.concatenate([res, np.repeat(res[-1:], active - len(res), axis=0)])
    return res


def repair_return(xy: Array, step: float, router: Router | None) -> Array:
    """A path (its active samples) whose last sample is within one step of the first (see the module)."""
    n = len(xy)
    start = xy[0]
    if n < 2 or float(np.hypot(*(xy[-1] - start))) <= step:
        return xy
    geo: Array
    if router is None:
        geo = np.hypot(*(xy - start).T)
    else:
        dist = dijkstra(router.graph, indices=router._entry(start) or router.cell_of(start))
        cells = np.array([router.cell_of(p) for p in xy])
        geo = np.where(np.isfinite(dist[cells]), dist[cells], np.inf) + 2.0 * max(router.cw, router.ch)
    remaining = (n - 1) - np.arange(n)
    for cut in range(n - 2, -1, -1):
        if geo[cut] > remaining[cut] * step:
            continue
        if router is None:
            poly: Array | None = np.stack([xy[cut], start])
        else:
            poly = router.route(xy[cut], start)
        if poly is None:
            continue
        back = drive(poly, step)
        if len(back) > remaining[cut]:
            continue
        out = np.concatenate([xy[: cut + 1], back])
        if len(out) < n:
            out = np.concatenate([out, np.repeat(start[None], n - len(out), axis=0)])
        return out
    return np.repeat(start[None], n, axis=0)


def needs_repair(xy: Array, t: AgentTypeModel, tol: float) -> bool:
    """Whether a path breaks a zone, return or endurance requirement of its type."""
    act = xy[: t.active]
    if t.zones and (any_contains(t.zones, act, tol).any() or any_crosses(t.zones, act[:-1], act[1:], tol).any()):
        return True
    if t.return_to_start and float(np.hypot(*(act[-1] - act[0]))) > t.step:
        return True
    return bool(np.any(xy[t.active :] != act[-1]))


def repair_plan(
    problem: Problem,
    paths: list[Array],
    robots: list[int] | None = None,
    routers: dict[int, Router] | None = None,
) -> tuple[list[Array], list[str]]:
    """Paths made exact (those of repairable motion models; the others only held after their endurance),
    and a note per robot changed.

    ``paths`` are the robots' ``(T, 2)`` paths, in team order or for the team indices ``robots``;
    ``routers`` caches each type's :class:`Router` between calls.
    """
    w, h = problem.basis.width, problem.basis.height
    tol = 1e-9 * max(w, h)
    routers = {} if routers is None else routers
    out = []
    notes = []
    for r, xy in zip(robots or range(len(paths)), paths, strict=True):
        ti = problem.robot_type[r]
        t = problem.types[ti]
        if not t.motion.repairable or not needs_repair(xy, t, tol):
            if t.active < len(xy) and np.any(xy[t.active :] != xy[t.active - 1]):
                # any robot can stop: hold after the endurance (the rest is checked, not repaired)
                xy = np.concatenate([xy[: t.active], np.repeat(xy[t.active - 1 : t.active], len(xy) - t.active, 0)])
                notes.append(f"robot {r} ({t.name}): held after its endurance")
            out.append(xy)
            continue
        if t.zones and ti not in routers:
            routers[ti] = Router(t, w, h, tol)
        fixed, changed = repair_path(xy, t, routers.get(ti), problem.horizon_steps)
        out.append(fixed)
        if changed:
            notes.append(f"robot {r} ({t.name}): " + ", ".join(changed))
    return out, notes


def repair_path(xy: Array, t: AgentTypeModel, router: Router | None, horizon: int) -> tuple[Array, list[str]]:
    """A path of a repairable motion model made exact for zones, return and endurance; and what was changed
    (sentences).
    """
    changed: list[str] = []
    active = t.active
    pts = np.asarray(xy, dtype=np.float64)
    act = pts[:active].copy()
    if router is not None:
        fixed = repair_zones(pts, t.step, router, active)
        if not np.array_equal(fixed, act):
            changed.append("rerouted around no-go zones")
        act = fixed
    if t.return_to_start:
        back = repair_return(act, t.step, router)
        if not np.array_equal(back, act):
            changed.append("return to start rerouted")
        act = back
    out = np.concatenate([act, np.repeat(act[-1:], horizon - active, axis=0)]) if active < horizon else act
    return out, changed


def path_feasible(
    xy: Array, t: AgentTypeModel, width: float, height: float, tol: float, *, check_return: bool = True
) -> bool:
    """Whether a finished path ``(T, 2)`` of type ``t`` passes every check of :func:`planner.checks.check_paths`:
    inside the domain (``width`` x ``height``, domain units, ``tol`` absolute), the motion model's bounds,
    zones, return to start (unless not ``check_return``) and endurance.
    """
    if not np.all(np.isfinite(xy)):
        return False
    if xy[:, 0].min() < -tol or xy[:, 1].min() < -tol or xy[:, 0].max() > width + tol or xy[:, 1].max() > height + tol:
        return False
    if t.motion.violations(xy, tol):
        return False
    act = xy[: t.active]
    if t.zones and (any_contains(t.zones, act, tol).any() or any_crosses(t.zones, act[:-1], act[1:], tol).any()):
        return False
    if check_return and t.return_to_start and float(np.hypot(*(act[-1] - act[0]))) > t.step * (1 + 1e-9) + tol:
        return False
    return not bool(np.any(xy[t.active :] != act[-1]))


def held_from(xy: Array, k: int) -> Array:
    """The path's first ``k`` samples (at least one), then the robot held still at the last of them."""
    k = max(1, min(k, len(xy)))
    return np.concatenate([xy[:k], np.repeat(xy[k - 1 : k], len(xy) - k, axis=0)])


def hold_feasible(xy: Array, t: AgentTypeModel, width: float, height: float, tol: float) -> tuple[Array, int]:
    """A feasible path from a path that may break a constraint: the longest prefix that passes every check
    (:func:`path_feasible`) with the robot held still after it, and the number of samples kept (``len(xy)``
    when the path is feasible as it is).

    A prefix of a feasible path is feasible (held still: no step, no turn, nothing after the endurance), so
    the longest one is found by bisection. A type that returns to its start keeps the prefix up to the last
    sample within one step of the start; the start alone, held, is always feasible.
    """
    xy = np.asarray(xy, dtype=np.float64)
    n = len(xy)
    if path_feasible(xy, t, width, height, tol):
        return xy, n

    def ok(k: int) -> bool:
        return path_feasible(held_from(xy, k), t, width, height, tol, check_return=False)

    lo, hi = 1, min(n, max(1, t.active))  # the answer lies in lo..hi
    if not ok(lo):
        return held_from(xy, 1), 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid - 1
    if t.return_to_start:
        near = np.flatnonzero(np.hypot(*(xy[:lo] - xy[0]).T) <= t.step * (1 + 1e-9) + tol)
        lo = int(near[-1]) + 1
    return held_from(xy, lo), lo


def hold_feasible_plan(problem: Problem, paths: list[Array]) -> tuple[list[Array], list[str]]:
    """:func:`hold_feasible` for every robot's path (team order), and a note per robot cut.

    What a run cut by its time budget returns: a mid-optimisation iterate of a model that is not repaired
    (the diff drive) may still break the domain or a zone before the penalties hold; each such path keeps
    its feasible beginning and the robot waits there.
    """
    w, h = problem.basis.width, problem.basis.height
    tol = 1e-9 * max(w, h)
    out = []
    notes = []
    for r, xy in enumerate(paths):
        t = problem.types[problem.robot_type[r]]
        held, kept = hold_feasible(xy, t, w, h, tol)
        out.append(held)
        if kept < len(xy):
            notes.append(f"robot {r} ({t.name}): held still from sample {kept - 1} (cut by the time budget)")
    return out, notes
