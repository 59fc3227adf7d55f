"""One entry point, :func:`plan`, dispatching to the start-location methods.

Start locations are chosen *jointly* with the trajectories: every start assignment considered is scored
by the ergodic metric its trajectories reach after a short, coarse-in-time optimisation (screening), and
the best few are optimised in full, their starts refined continuously inside start regions. On small
instances the screening is exhaustive over all multisets of candidates (robots of a type are
interchangeable); on larger ones a coordinate descent over robots explores it within a budget.

Heterogeneous teams are planned by spectral allocation (``spectral``: each type on its band of the map's
spectrum, see :func:`spectral_targets`), or jointly (``joint``: one centralised optimisation of the whole
team's metric). ``auto`` (the default) plans jointly, which measured far better than spectral planning in
this centralised optimiser (README), and uses the spectral bands only where they pay: when the joint space
of start assignments exceeds the screening budget, each type's starts are screened on its own band
(separable, so the budget goes much further) and the best per-type choices are then screened jointly.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.basis import ergodic_metric, footprint_metric
from planner.errors import InfeasibleTeamError
from planner.problem import Problem, StartOption, build_problem, check_starts
from planner.result import PlanProgress, PlanResult, Trajectory
from planner.spec import METHODS, ProblemSpec
from planner.trajectory import Block, Program, StartVar, fold, n_steps, refine_params

Array = NDArray[np.float64]
Callback = Callable[[PlanProgress], None]

__all__ = ["METHODS", "plan", "plan_spec", "spectral_targets"]


class _Cancelled(Exception):
    """Raised inside the planner when the callback asked to stop."""


# --------------------------------------------------------------------------------------------------
# progress
# --------------------------------------------------------------------------------------------------


class _Tracker:
    """Counts optimiser iterations against a planned total and calls the user's callback (throttled)."""

    def __init__(self, callback: Callback | None, total: int, interval_s: float) -> None:
        self.callback = callback
        self.total = max(1, total)
        self.done = 0
        self.interval = interval_s
        self.last = -math.inf
        self.fraction = 0.0
        self.best: float | None = None
        self.iterations = 0

    def report(self, stage: str, message: str, force: bool = False) -> None:
        if self.callback is None:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        self.fraction = max(self.fraction, min(1.0, self.done / self.total))
        self.callback(PlanProgress(self.fraction, stage, message, self.best))

    def level(self, stage: str, message: str) -> Callable[[int, float], None]:
        def progress(nit: int, fun: float) -> None:
            self.done += 1
            self.iterations += 1
            self.report(stage, message)

        return progress


# --------------------------------------------------------------------------------------------------
# seats, solutions
# --------------------------------------------------------------------------------------------------


@dataclass
class _Seat:
    """One robot's start in an assignment."""

    robot: int
    type_index: int
    point: Array
    triangle: Array | None
    ref: dict[str, object]
    share: int | None = None


@dataclass
class _Solution:
    metric: float
    program: Program
    x: Array
    seats: list[_Seat]
    block_types: list[int]
    hit_limit: bool = False


@dataclass
class _Job:
    """An optimisation in progress: its robots, target, blocks and the state after the last level."""

    seats: list[_Seat]
    target: Array
    blocks: list[Block]
    start_vars: list[StartVar]
    block_types: list[int]
    by_type: dict[int, list[_Seat]]
    init: dict[int, Array] | None = None
    x: Array | None = None
    prog: Program | None = None
    metric: float = math.inf
    hit_limit: bool = False

    def solution(self) -> _Solution:
        assert self.prog is not None and self.x is not None
        return _Solution(self.metric, self.prog, self.x, self.seats, self.block_types, self.hit_limit)


def spectral_targets(problem: Problem) -> list[Array]:
    """Split the map's spectrum between robot types (the spectral allocation).

    Type ``j`` (``n_j`` robots, per-robot coefficient weight ``w_j(k) = p_j F_j(k) / sum_i p_i`` with
    ``F_j`` its footprint's low-pass filter) gets ``phi_j(k) = a_j(k) phi(k)`` with
    ``a_j(k) = n_j w_j(k)^2 / sum_l n_l w_l(k)^2``. This is the split that asks the least total effort:
    a robot of type ``j`` must reach time-averaged coefficient ``u_j`` to deliver ``n_j w_j u_j``, and
    minimising ``sum_j n_j u_j^2`` subject to ``sum_j n_j w_j u_j = phi`` gives ``u_j`` proportional to
    ``w_j``, hence the shares above. Wide footprints (large ``sigma``) have ``w_j -> 0`` at high
    frequencies, so the fine band goes to narrow sensors and the coarse band is shared by count and
    fidelity; the shares sum to one, so if each type reproduces its band the team reproduces the map.
    """
    ws = [problem.weight(t) for t in problem.types]
    num = [t.count * w * w for t, w in zip(problem.types, ws, strict=True)]
    den = np.sum(num, axis=0)
    den = np.where(den > 0, den, 1.0)
    return [n / den * problem.phi for n in num]


class _Runner:
    """Holds a problem, its progress tracker and the screening cache for one planning run."""

    def __init__(self, problem: Problem, tracker: _Tracker) -> None:
        self.p = problem
        self.tracker = tracker
        spec = problem.spec
        self.opts = spec.options
        t = problem.horizon_steps
        self.full_schedule = self._schedule(t, self.opts.levels, self.opts.max_iterations)
        # screening level: the coarsest time factor whose samples are at most 0.6 rad apart in phase at
        # the highest frequency of the basis (so the coarse metric still ranks assignments like the fine
        # one), with at least 24 steps per robot
        k_max = (problem.basis.K - 1) * np.pi / min(problem.basis.width, problem.basis.height)
        step = max(ty.step for ty in problem.types)
        f = 1
        while f < 16 and k_max * step * 2 * f <= 0.6 and n_steps(t, 2 * f) >= 24:
            f *= 2
        self.screen_schedule = [(f, self.opts.screen_iterations)]
        self.targets = spectral_targets(problem)
        self.screened = 0
        self.nonfinite = False

    @staticmethod
    def _schedule(t: int, levels: int, iters: int) -> list[tuple[int, int]]:
        out = []
        for lv in range(levels - 1, -1, -1):
            f = 2**lv
            if f > 1 and n_steps(t, f) < 16:
                continue
            out.append((f, iters if f == 1 else max(10, iters // 2)))
        return out

    # ---- one optimisation ------------------------------------------------------------------------
    def start(
        self,
        seats: list[_Seat],
        target: Array,
        *,
        refine: bool,
        init: dict[int, Array] | None = None,
    ) -> _Job:
        """Set up the optimisation of ``seats`` (starts refined inside triangles when ``refine``)."""
        p = self.p
        by_type: dict[int, list[_Seat]] = {}
        for s in sorted(seats, key=lambda s: s.robot):
            by_type.setdefault(s.type_index, []).append(s)
        block_types = sorted(by_type)
        start_vars: list[StartVar] = []
        share_var: dict[int, int] = {}
        blocks: list[Block] = []
        for ti in block_types:
            t = p.types[ti]
            links: list[int | None] = []
            for s in by_type[ti]:
                if refine and s.triangle is not None:
                    if s.share is not None and s.share in share_var:
                        links.append(share_var[s.share])
                        continue
                    start_vars.append(StartVar.at(s.triangle, s.point))
                    links.append(len(start_vars) - 1)
                    if s.share is not None:
                        share_var[s.share] = len(start_vars) - 1
                else:
                    links.append(None)
            starts = np.array([s.point for s in by_type[ti]], dtype=np.float64)
            blocks.append(Block(t.motion, t.step, t.curvature, p.weight(t), starts, links))
        return _Job(seats, target, blocks, start_vars, block_types, by_type, init)

    def advance(self, job: _Job, factor: int, iters: int, stage: str) -> float:
        """Run one time level of a job (from its previous level, or from the initial controls)."""
        p = self.p
        prog = Program(
            p.basis, job.target, job.blocks, job.start_vars, p.horizon_steps, factor, self.opts.boundary_weight
        )
        if job.x is None or job.prog is None:
            params = []
            for bi, b in enumerate(job.blocks):
                ti = job.block_types[bi]
                if job.init is not None and ti in job.init:
                    params.append(job.init[ti])
                else:
                    params.append(self._initial(b, prog.m, factor, job.by_type[ti]))
            x0 = prog.pack(params)
        else:
            prev = job.prog
            params = [
                refine_params(b, prev.block_params(job.x, bi), prog.m, prev.factor // factor)
                for bi, b in enumerate(job.blocks)
            ]
            x0 = prog.pack(params)
            x0[prog._start_offset :] = job.x[prev._start_offset :]
        res = prog.optimize(x0, iters, self.tracker.level(stage, f"{stage}: time level {factor}"))
        if res.cancelled:
            raise _Cancelled
        if res.nonfinite or not math.isfinite(res.metric):
            self.nonfinite = True
        job.x, job.prog, job.metric = res.x, prog, res.metric
        job.hit_limit = res.status == 1  # L-BFGS-B stopped by max_iterations, not by its tolerances
        return res.metric

    def solve(
        self,
        seats: list[_Seat],
        target: Array,
        schedule: list[tuple[int, int]],
        *,
        refine: bool,
        stage: str,
        init: dict[int, Array] | None = None,
    ) -> _Solution:
        """Optimise the trajectories of ``seats`` through every level of ``schedule``."""
        job = self.start(seats, target, refine=refine, init=init)
        for f, iters in schedule:
            self.advance(job, f, iters, stage)
        return job.solution()

    def best_of(self, candidates: list[list[list[_Seat]]], targets: list[Array], stage: str) -> list[_Solution]:
        """Successive halving over start assignments through the full schedule.

        Each candidate is a list of seat groups (one group, or one per type under spectral planning), the
        groups planned against ``targets``. Every level of the schedule is run for all survivors, then the
        better half (by the summed metric) goes on; the finest level runs for one or two of them.
        Returns the winner's per-group solutions.
        """
        jobs = [[self.start(g, t, refine=True) for g, t in zip(groups, targets, strict=True)] for groups in candidates]
        alive = list(range(len(jobs)))
        score = dict.fromkeys(alive, math.inf)
        for li, (f, iters) in enumerate(self.full_schedule):
            for c in alive:
                score[c] = sum(self.advance(j, f, iters, stage) for j in jobs[c])
            alive.sort(key=lambda c: score[c])
            if li < len(self.full_schedule) - 1:
                alive = alive[: max(1, math.ceil(len(alive) / 2))]
        return [j.solution() for j in jobs[alive[0]]]

    def _initial(self, block: Block, m: int, factor: int, seats: list[_Seat]) -> Array:
        """Initial controls: small random steps with a slight drift, seeded by problem seed and robot.

        Robots that share a start drift apart in directions fanned over 90 degrees around the direction
        to the map's centre of mass; without that, robots parked together stay together (a symmetric
        saddle the optimiser does not leave). Small, nearly isotropic initial steps reach better optima
        than long initial sweeps (measured on REF-GMM3, see the README).
        """
        keys = [tuple(np.round(s.point, 9).tolist()) for s in seats]
        out_r = []
        for j, s in enumerate(seats):
            rng = np.random.default_rng([self.p.seed, s.robot, 7919])
            same = [i for i, k in enumerate(keys) if k == keys[j]]
            c = self.p.centre - s.point
            ang = math.atan2(c[1], c[0])
            if len(same) > 1:
                ang += (same.index(j) / (len(same) - 1) - 0.5) * (math.pi / 2)
            if block.motion == "integrator":
                drift = 0.1 * np.array([[math.cos(ang)], [math.sin(ang)]])
                out_r.append(rng.normal(0.0, 0.1, (2, m)) + drift)
            else:
                a = rng.normal(0.0, 0.1, m)
                b = rng.normal(0.0, 0.3, m)
                out_r.append(np.concatenate([[ang], a, b]))
        if block.motion == "integrator":
            return np.stack(out_r, axis=1)
        return np.stack(out_r)

    # ---- screening --------------------------------------------------------------------------------
    def screen(self, seats: list[_Seat], target: Array) -> float:
        """Score a start assignment by the metric a short coarse optimisation reaches."""
        self.screened += 1
        sol = self.solve(seats, target, self.screen_schedule, refine=False, stage="screening")
        best = self.tracker.best
        if best is None or sol.metric < best:
            self.tracker.best = sol.metric
        return sol.metric


# --------------------------------------------------------------------------------------------------
# start assignments
# --------------------------------------------------------------------------------------------------


def _seat_from_option(robot: int, ti: int, opt: StartOption, share: int | None = None) -> _Seat:
    return _Seat(robot, ti, opt.point.copy(), opt.triangle, {"kind": opt.kind, "index": opt.index}, share)


def _robots_of(problem: Problem, ti: int) -> list[int]:
    return [i for i, t in enumerate(problem.robot_type) if t == ti]


def _nearest_seat(problem: Problem, robot: int, ti: int, point: Array, share: int | None) -> _Seat:
    """The seat of a robot of type ``ti`` nearest to a shared ``point`` (the point itself if allowed)."""
    t = problem.types[ti]
    best = None
    for pl in t.places:
        q = pl.nearest(point)
        d = float(np.linalg.norm(q - point))
        if best is None or d < best[0]:
            best = (d, q, pl)
    assert best is not None
    d, q, pl = best
    tri = None
    if pl.triangles is not None:
        from planner.geometry import contains

        for tr in pl.triangles:
            if contains(tr, q[None], tol=1e-9)[0]:
                tri = tr
                break
    return _Seat(robot, ti, q, tri, {"kind": pl.kind, "index": pl.index}, share)


def _random_seats(problem: Problem, rng: np.random.Generator, single: bool) -> list[_Seat]:
    seats: list[_Seat] = []
    if not single:
        for robot, ti in enumerate(problem.robot_type):
            places = problem.types[ti].places
            pl = places[int(rng.integers(len(places)))]
            seats.append(_Seat(robot, ti, pl.draw(rng), None, {"kind": pl.kind, "index": pl.index}))
        return seats
    union = [(ti, pl) for ti, t in enumerate(problem.types) for pl in t.places]
    # prefer a candidate point every type may use; otherwise any place, the other types taking their
    # nearest allowed point
    tol = 1e-9 * max(problem.basis.width, problem.basis.height)
    common = [
        (ti, pl)
        for ti, pl in union
        if len(problem.types) > 1
        and pl.point is not None
        and all(any(q.contains(pl.point, tol) for q in t.places) for t in problem.types)
    ]
    pool = common or union
    ti0, pl0 = pool[int(rng.integers(len(pool)))]
    point = pl0.draw(rng)
    for robot, ti in enumerate(problem.robot_type):
        if ti == ti0:
            seats.append(_Seat(robot, ti, point.copy(), None, {"kind": pl0.kind, "index": pl0.index}))
        else:
            s = _nearest_seat(problem, robot, ti, point, None)
            s.triangle = None
            seats.append(s)
    return seats


def _shared_assignments(problem: Problem) -> list[list[_Seat]]:
    """Every 'one start for the team' assignment: each option of each type, mapped to the others."""
    out: list[list[_Seat]] = []
    seen: set[tuple[float, ...]] = set()
    for ti0, t0 in enumerate(problem.types):
        for opt in t0.options:
            key = tuple(np.round(opt.point, 9).tolist())
            if key in seen:
                continue
            seen.add(key)
            seats = []
            for robot, ti in enumerate(problem.robot_type):
                if ti == ti0:
                    seats.append(_seat_from_option(robot, ti, opt, share=0))
                else:
                    seats.append(_nearest_seat(problem, robot, ti, opt.point, share=None))
            out.append(seats)
    return out


# --------------------------------------------------------------------------------------------------
# the methods
# --------------------------------------------------------------------------------------------------


def _fixed_seats(problem: Problem, starts: Array) -> list[_Seat]:
    check_starts(problem, starts)
    return [_Seat(i, ti, starts[i].copy(), None, {"kind": "fixed"}) for i, ti in enumerate(problem.robot_type)]


def _multiset_search(
    runner: _Runner, type_indices: Sequence[int], target_of: Callable[[list[_Seat]], float]
) -> list[tuple[float, tuple[tuple[int, ...], ...]]]:
    """Screen per-robot start assignments of the given types; returns ``(score, assignment)`` best first.

    An assignment gives, per type, a sorted tuple of option indices (robots of a type are
    interchangeable). Exhaustive when the number of multisets is within the screening budget, otherwise
    coordinate descent over robots from the best shared option.
    """
    p = runner.p
    types = [p.types[ti] for ti in type_indices]
    cache: dict[tuple[tuple[int, ...], ...], float] = {}

    def seats_of(assign: tuple[tuple[int, ...], ...]) -> list[_Seat]:
        seats = []
        for ti, t, combo in zip(type_indices, types, assign, strict=True):
            for robot, oi in zip(_robots_of(p, ti), combo, strict=True):
                seats.append(_seat_from_option(robot, ti, t.options[oi]))
        return seats

    def score(assign: tuple[tuple[int, ...], ...]) -> float:
        key = tuple(tuple(sorted(c)) for c in assign)
        if key not in cache:
            cache[key] = target_of(seats_of(key))
        return cache[key]

    per_type = [list(itertools.combinations_with_replacement(range(len(t.options)), t.count)) for t in types]
    total = math.prod(len(c) for c in per_type)
    budget = runner.opts.screen_budget
    if total <= budget:
        for assign in itertools.product(*per_type):
            score(assign)
    else:
        # start: every robot of a type at the same option, the best such by screening
        current = tuple((0,) * t.count for t in types)
        for k, t in enumerate(types):
            best_o, best_s = 0, math.inf
            for o in range(len(t.options)):
                if len(cache) >= budget:
                    break
                trial = tuple(
                    (o,) * tt.count if j == k else c for j, (tt, c) in enumerate(zip(types, current, strict=True))
                )
                s = score(trial)
                if s < best_s:
                    best_o, best_s = o, s
            current = tuple(
                (best_o,) * tt.count if j == k else c for j, (tt, c) in enumerate(zip(types, current, strict=True))
            )
        improved = True
        while improved and len(cache) < budget:
            improved = False
            for k, t in enumerate(types):
                for r in range(t.count):
                    base = score(current)
                    best_assign, best_s = current, base
                    for o in range(len(t.options)):
                        if o == current[k][r] or len(cache) >= budget:
                            continue
                        combo = list(current[k])
                        combo[r] = o
                        trial = tuple(tuple(combo) if j == k else c for j, c in enumerate(current))
                        s = score(trial)
                        if s < best_s - 1e-15:
                            best_assign, best_s = trial, s
                    if best_assign != current:
                        current = tuple(tuple(sorted(c)) for c in best_assign)
                        improved = True
    ranked = sorted((s, a) for a, s in cache.items())
    return ranked


def _plan(
    problem: Problem, method: str, tracker: _Tracker, runner: _Runner, hetero_mode: str
) -> tuple[list[_Solution], str]:
    """Return the per-group solutions (one for joint, one per type for spectral) and how starts were chosen."""
    p = problem
    rng = np.random.default_rng([p.seed, 104729])
    n_types = len(p.types)
    spectral = n_types > 1 and hetero_mode == "spectral"
    full = runner.full_schedule
    refine_top = runner.opts.refine_top

    def solve_groups(seats: list[_Seat], refine: bool, stage: str) -> list[_Solution]:
        if not spectral:
            return [runner.solve(seats, p.phi, full, refine=refine, stage=stage)]
        sols = []
        for ti in range(n_types):
            mine = [s for s in seats if s.type_index == ti]
            sols.append(runner.solve(mine, runner.targets[ti], full, refine=refine, stage=stage))
        return sols

    def screen_groups(seats: list[_Seat]) -> float:
        if not spectral:
            return runner.screen(seats, p.phi)
        return sum(runner.screen([s for s in seats if s.type_index == ti], runner.targets[ti]) for ti in range(n_types))

    if method == "fixed":
        if p.spec.starts is None:
            raise InfeasibleTeamError("method 'fixed' needs 'starts'")
        seats = _fixed_seats(p, np.asarray(p.spec.starts, dtype=np.float64))
        return solve_groups(seats, False, "refining"), "starts given"
    if method in ("single_random", "multi_random"):
        seats = _random_seats(p, rng, single=method == "single_random")
        return solve_groups(seats, False, "refining"), f"random starts (seed {p.seed})"
    groups_of: Callable[[list[_Seat]], list[list[_Seat]]]
    if spectral:
        targets = runner.targets

        def groups_of(seats: list[_Seat]) -> list[list[_Seat]]:
            return [[s for s in seats if s.type_index == ti] for ti in range(n_types)]
    else:
        targets = [p.phi]

        def groups_of(seats: list[_Seat]) -> list[list[_Seat]]:
            return [seats]

    if method == "single_optimized":
        cands = _shared_assignments(p)
        scored = sorted(((screen_groups(s), i) for i, s in enumerate(cands)), key=lambda t: t[0])
        if n_types > 1:
            # the shared point is mapped to the nearest allowed point of the other types: no continuous
            # refinement of a start shared across types
            for _, i in scored[:refine_top]:
                for seat in cands[i]:
                    seat.triangle = None
        best = runner.best_of([groups_of(cands[i]) for _, i in scored[:refine_top]], targets, "refining")
        return best, f"one optimised start for the team ({len(cands)} screened)"
    # multi_optimized
    if spectral:
        sols = []
        for ti in range(n_types):
            target = runner.targets[ti]
            ranked = _multiset_search(runner, [ti], functools.partial(runner.screen, target=target))
            cand_seats = [
                [
                    [
                        _seat_from_option(robot, ti, p.types[ti].options[oi])
                        for robot, oi in zip(_robots_of(p, ti), assign[0], strict=True)
                    ]
                ]
                for _, assign in ranked[:refine_top]
            ]
            sols.extend(runner.best_of(cand_seats, [target], "refining"))
        return sols, f"an optimised start per robot ({runner.screened} assignments screened)"
    tis = list(range(n_types))
    n_joint = math.prod(math.comb(len(t.options) + t.count - 1, t.count) for t in p.types)
    how = "an optimised start per robot"
    if n_types > 1 and hetero_mode == "auto" and n_joint > runner.opts.screen_budget:
        ranked = _spectral_seeded_search(runner)
        how += " (start search type by type on the spectral bands, then jointly)"
    else:
        ranked = _multiset_search(runner, tis, lambda seats: runner.screen(seats, p.phi))
    cands_j = []
    for _, assign in ranked[:refine_top]:
        seats = []
        for ti, combo in zip(tis, assign, strict=True):
            for robot, oi in zip(_robots_of(p, ti), combo, strict=True):
                seats.append(_seat_from_option(robot, ti, p.types[ti].options[oi]))
        cands_j.append([seats])
    best = runner.best_of(cands_j, [p.phi], "refining")
    return best, f"{how} ({runner.screened} assignments screened)"


def _spectral_seeded_search(runner: _Runner) -> list[tuple[float, tuple[tuple[int, ...], ...]]]:
    """Start search for a heterogeneous team whose joint assignment space exceeds the screening budget.

    Each type's assignments are screened on its spectral band (separable: the budget is spent per type),
    then the per-type best ones are combined (the best of every type, and each type's runners-up with the
    others' best) and the combinations screened jointly on the full map.
    """
    p = runner.p
    k = max(2, runner.opts.refine_top)
    per_type = []
    for ti in range(len(p.types)):
        target = runner.targets[ti]
        ranked = _multiset_search(runner, [ti], functools.partial(runner.screen, target=target))
        per_type.append([a[0] for _, a in ranked[:k]])
    combos = {tuple(best[0] for best in per_type)}
    for ti, lst in enumerate(per_type):
        for alt in lst[1:]:
            combos.add(tuple(alt if j == ti else per_type[j][0] for j in range(len(per_type))))
    scored = []
    for combo in sorted(combos):
        seats = []
        for ti, assign in enumerate(combo):
            for robot, oi in zip(_robots_of(p, ti), assign, strict=True):
                seats.append(_seat_from_option(robot, ti, p.types[ti].options[oi]))
        scored.append((runner.screen(seats, p.phi), combo))
    return sorted(scored)


def _positions(sol: _Solution) -> dict[int, tuple[Array, Array]]:
    """Fine-level positions ``(T, 2)`` (folded for integrators) and the start of each robot."""
    prog = sol.program
    out: dict[int, tuple[Array, Array]] = {}
    rolled = prog.rollout(sol.x)
    seats_by_type: dict[int, list[_Seat]] = {}
    for s in sorted(sol.seats, key=lambda s: s.robot):
        seats_by_type.setdefault(s.type_index, []).append(s)
    for bi, (ti, pos) in enumerate(zip(sol.block_types, rolled, strict=True)):
        block = prog.blocks[bi]
        starts = prog.starts_of(sol.x, bi)
        for j, seat in enumerate(seats_by_type[ti]):
            xy = pos[:, j, :].T[: prog.T].copy()
            if block.motion == "integrator":
                xy[:, 0] = fold(xy[:, 0], prog.basis.width)
                xy[:, 1] = fold(xy[:, 1], prog.basis.height)
            out[seat.robot] = (xy, starts[j])
    return out


def _team_metric_of(problem: Problem, sols: list[_Solution]) -> float:
    pos = {}
    for s in sols:
        pos.update(_positions(s))
    return _team_metric(problem, [pos[i][0] for i in range(len(pos))], sorted(pos))


def _team_metric(problem: Problem, positions: list[Array], robots: list[int]) -> float:
    filters = [problem.types[problem.robot_type[r]].filter for r in robots]
    probs = [problem.types[problem.robot_type[r]].detection_prob for r in robots]
    return footprint_metric(problem.basis, problem.phi, positions, filters, probs)


def _estimate_work(problem: Problem, method: str, runner: _Runner, hetero: str) -> int:
    full = sum(it for _, it in runner.full_schedule)
    screen = runner.screen_schedule[0][1]
    n_types = len(problem.types)
    groups = n_types if (n_types > 1 and hetero == "spectral") else 1
    if method in ("fixed", "single_random", "multi_random"):
        return groups * full
    # successive halving: every level for the survivors, half of them going on
    halving = 0
    alive = runner.opts.refine_top
    for _, it in runner.full_schedule:
        halving += alive * it
        alive = max(1, math.ceil(alive / 2))
    if method == "single_optimized":
        n = sum(len(t.options) for t in problem.types)
        return n * screen * groups + halving * groups
    if n_types > 1 and hetero != "spectral":
        n_assign = min(
            runner.opts.screen_budget,
            math.prod(math.comb(len(t.options) + t.count - 1, t.count) for t in problem.types),
        )
    else:
        n_assign = sum(
            min(runner.opts.screen_budget, math.comb(len(t.options) + t.count - 1, t.count)) for t in problem.types
        )
    return n_assign * screen + halving * groups


def _check(problem: Problem, trajs: list[Trajectory]) -> list[str]:
    """Verify bounds, domain and starts on the final paths; returns the violations found."""
    bad: list[str] = []
    w, h = problem.basis.width, problem.basis.height
    tol = 1e-9 * max(w, h)
    for tr in trajs:
        t = problem.types[problem.robot_type[tr.robot]]
        xy = tr.positions
        if not np.all(np.isfinite(xy)):
            bad.append(f"robot {tr.robot}: non-finite positions")
            continue
        if xy[:, 0].min() < -tol or xy[:, 1].min() < -tol or xy[:, 0].max() > w + tol or xy[:, 1].max() > h + tol:
            bad.append(f"robot {tr.robot} leaves the domain")
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        if steps.size and steps.max() > t.step * (1 + 1e-9) + tol:
            bad.append(f"robot {tr.robot} exceeds its speed")
    return bad


def plan(
    problem: Problem | ProblemSpec,
    *,
    method: str | None = None,
    callback: Callback | None = None,
    seed: int | None = None,
    callback_interval_s: float = 0.1,
) -> PlanResult:
    """Plan start locations and trajectories for a team.

    Parameters
    ----------
    problem : Problem or ProblemSpec
        The problem (a spec is resolved with :func:`planner.problem.build_problem`).
    method : str, optional
        One of :data:`METHODS`; default: the problem's ``method``.
    callback : callable, optional
        Called with a :class:`PlanProgress` at most every ``callback_interval_s`` seconds (and at each
        stage change). Raise ``StopIteration`` in it to stop: the result then has status ``"cancelled"``.
    seed : int, optional
        Overrides the problem's ``seed`` (random draws and initial controls).

    Returns
    -------
    PlanResult
    """
    t_start = time.perf_counter()
    if isinstance(problem, ProblemSpec):
        spec = problem
        if seed is not None:
            spec = spec.model_copy(update={"seed": seed})
        problem = build_problem(spec)
    elif seed is not None:
        problem.seed = seed
    method = method or problem.spec.method
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    hetero = problem.spec.options.heterogeneous
    tracker = _Tracker(callback, 1, callback_interval_s)
    runner = _Runner(problem, tracker)
    tracker.total = _estimate_work(problem, method, runner, hetero)
    timings: dict[str, float] = {}
    n_types = len(problem.types)
    planner_mode = "spectral" if n_types > 1 and hetero == "spectral" else "joint"
    times = np.arange(problem.horizon_steps, dtype=np.float64) * problem.dt
    try:
        tracker.report("screening", f"planning with method {method}", force=True)
        t0 = time.perf_counter()
        sols, how = _plan(problem, method, tracker, runner, hetero)
        timings["search_s"] = time.perf_counter() - t0
    except _Cancelled:
        wall = time.perf_counter() - t_start
        return PlanResult(
            method,
            False,
            "cancelled",
            "cancelled by the callback",
            math.nan,
            math.nan,
            tracker.iterations,
            wall,
            np.zeros((0, 2)),
            [],
            times,
            planner_mode,
            timings,
            runner.screened,
            domain_area=problem.basis.width * problem.basis.height,
        )
    # diff-drive robots outside the domain: raise the penalty and continue
    for k in range(len(sols)):
        sol = sols[k]
        weight = runner.opts.boundary_weight
        for _ in range(4):
            if sol.program.max_violation(sol.x) <= 0:
                break
            weight *= 10
            prog = sol.program
            prog.boundary_weight = weight
            res = prog.optimize(sol.x, max(20, runner.opts.max_iterations // 4))
            sol = _Solution(res.metric, prog, res.x, sol.seats, sol.block_types, sol.hit_limit or res.status == 1)
        sols[k] = sol
    pos: dict[int, tuple[Array, Array]] = {}
    refs: dict[int, dict[str, object]] = {}
    for sol in sols:
        pos.update(_positions(sol))
        for s in sol.seats:
            refs[s.robot] = s.ref
    robots = sorted(pos)
    trajs = []
    counters: dict[int, int] = {}
    for r in robots:
        ti = problem.robot_type[r]
        idx = counters.get(ti, 0)
        counters[ti] = idx + 1
        trajs.append(Trajectory(problem.types[ti].name, idx, r, pos[r][0], dict(refs[r])))
    starts = np.array([pos[r][1] for r in robots])
    team = _team_metric(problem, [t.positions for t in trajs], robots)
    point = ergodic_metric(problem.basis, problem.phi, [t.positions for t in trajs])
    problems = _check(problem, trajs)
    try:
        check_starts(problem, starts)
    except InfeasibleTeamError as exc:
        problems.append(str(exc))
    if runner.nonfinite:
        problems.append("the objective became non-finite during optimisation (numerical failure)")
    ok = math.isfinite(team) and not problems
    # converged: the finest level stopped on L-BFGS-B's tolerances; max_iterations: it ran out of
    # iterations first (a valid plan that more iterations may still improve)
    status = ("max_iterations" if any(sol.hit_limit for sol in sols) else "converged") if ok else "failed"
    message = how + ("" if ok else "; " + "; ".join(problems))
    wall = time.perf_counter() - t_start
    timings["total_s"] = wall
    tracker.done = tracker.total
    tracker.best = team
    tracker.report("done", f"done: ergodic metric {team:.3e}", force=True)
    return PlanResult(
        method,
        ok,
        status,
        message,
        team,
        point,
        tracker.iterations,
        wall,
        starts,
        trajs,
        times,
        planner_mode,
        timings,
        runner.screened,
        domain_area=problem.basis.width * problem.basis.height,
    )


def plan_spec(spec: ProblemSpec, *, callback: Callback | None = None, callback_interval_s: float = 0.1) -> PlanResult:
    """Plan a validated problem file (see :func:`plan`)."""
    return plan(spec, callback=callback, callback_interval_s=callback_interval_s)
