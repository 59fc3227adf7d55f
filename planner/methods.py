"""One entry point, :func:`plan`, and the start-location methods as a table of small functions.

Each method (``_plan_<name>``) is a pair: ``work(runner)`` declares the work units of each of its stages
from the runner's own schedule (:meth:`~planner.runner.Runner.job_units`,
:meth:`~planner.runner.Runner.halving_units`), and ``run(runner, work)`` does that work, stage by stage,
under :meth:`~planner.runner.Tracker.stage`; so the progress bar is the schedule, and a mismatch shows as
``overflow`` or ``shortfall`` in ``PlanResult.info["work"]`` (tested for every method).

Start locations are chosen *jointly* with the trajectories: every start assignment considered is scored
by the objective its trajectories reach after a short, coarse-in-time optimisation (screening), and the
best few are optimised in full by successive halving, their starts refined continuously inside start
regions. The ``single_random`` assignment is always among them, planned exactly as ``single_random``
plans it, so an optimised method never returns a worse plan than ``single_random`` on the same problem.

Heterogeneous teams with the ergodic objective are planned jointly (one centralised optimisation of the
team's metric; ``auto`` and ``joint``) or by spectral allocation (``spectral``: each type on its band of
the map's spectrum, :func:`~planner.runner.spectral_targets`). ``auto`` uses the bands only where they
pay: when the joint space of start assignments exceeds the screening budget, each type's starts are
screened on its own band and the best per-type choices are then screened jointly. The detection
objective couples the types through the targets' survival, so it always plans the team jointly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.checks import make_result
from planner.errors import InfeasibleTeamError
from planner.problem import Problem, build_problem
from planner.repair import repair_plan
from planner.result import PlanProgress, PlanResult
from planner.runner import Cancelled, Group, Runner, Solution, Tracker, spectral_targets
from planner.spec import METHODS, ProblemSpec
from planner.starts import (
    Seat,
    fixed_seats,
    multiset_search,
    n_multisets,
    random_draw_rng,
    random_seats,
    seats_of,
    shared_assignments,
    single_random_seats,
    spectral_seeded_count,
    spectral_seeded_search,
)

Array = NDArray[np.float64]
Callback = Callable[[PlanProgress], None]
Work = dict[str, int]

__all__ = ["METHODS", "METHOD_TABLE", "plan", "plan_spec", "spectral_targets"]


@dataclass(frozen=True)
class MethodSpec:
    """A start-location method: its declared work per stage and the function doing it."""

    work: Callable[[Runner], Work]
    run: Callable[[Runner, Work], tuple[list[Solution], str]]


# --------------------------------------------------------------------------------------------------
# one job for the team: fixed, single_random, multi_random
# --------------------------------------------------------------------------------------------------


def _work_one(r: Runner) -> Work:
    return {"refining": r.n_groups * r.job_units(r.schedule, r.inits)}


def _run_fixed(r: Runner, work: Work) -> tuple[list[Solution], str]:
    if r.p.spec.starts is None:
        raise InfeasibleTeamError("method 'fixed' needs 'starts'")
    seats = fixed_seats(r.p, np.asarray(r.p.spec.starts, dtype=np.float64))
    with r.tracker.stage("refining", work["refining"]):
        return r.solve_groups(r.groups(seats)), "starts given"


def _run_single_random(r: Runner, work: Work) -> tuple[list[Solution], str]:
    with r.tracker.stage("refining", work["refining"]):
        return r.solve_groups(r.groups(single_random_seats(r.p))), f"one random start for the team (seed {r.p.seed})"


def _run_multi_random(r: Runner, work: Work) -> tuple[list[Solution], str]:
    seats = random_seats(r.p, random_draw_rng(r.p), single=False)
    with r.tracker.stage("refining", work["refining"]):
        return r.solve_groups(r.groups(seats)), f"a random start per robot (seed {r.p.seed})"


# --------------------------------------------------------------------------------------------------
# single_optimized: one screened start for the team
# --------------------------------------------------------------------------------------------------


def _work_single_optimized(r: Runner) -> Work:
    n = len(shared_assignments(r.p))
    return {
        "screening": n * r.screen_units(),
        "refining": r.halving_units(min(n, r.opts.refine_top), protected=True),
    }


def _run_single_optimized(r: Runner, work: Work) -> tuple[list[Solution], str]:
    cands = shared_assignments(r.p)
    with r.tracker.stage("screening", work["screening"]):
        scored = sorted(((r.screen(r.groups(s)), i) for i, s in enumerate(cands)), key=lambda t: t[0])
    top = [r.groups(cands[i], refine=True) for _, i in scored[: r.opts.refine_top]]
    with r.tracker.stage("refining", work["refining"]):
        best = r.best_of(top, r.groups(single_random_seats(r.p)))
    return best, f"one optimised start for the team ({len(cands)} screened)"


# --------------------------------------------------------------------------------------------------
# multi_optimized: a screened start per robot
# --------------------------------------------------------------------------------------------------


def _per_type_seeding(r: Runner) -> bool:
    """Whether the joint start search is seeded type by type on the spectral bands (``auto``)."""
    p = r.p
    return (
        len(p.types) > 1
        and not r.spectral
        and r.opts.heterogeneous == "auto"
        and n_multisets(p, range(len(p.types))) > r.opts.screen_budget
    )


def _work_multi_optimized(r: Runner) -> Work:
    p = r.p
    budget = r.opts.screen_budget
    k = r.opts.refine_top
    one = r.job_units(r.screen_schedule, r.screen_inits)
    if r.spectral:
        counts = [min(budget, n_multisets(p, [ti])) for ti in range(len(p.types))]
        return {
            "screening": sum(counts) * one,
            "refining": sum(r.halving_units(min(k, c), protected=False) // r.n_groups for c in counts)
            + r.n_groups * r.job_units(r.schedule, r.inits),
        }
    if _per_type_seeding(r):
        n = spectral_seeded_count(p, budget, max(2, k))
    else:
        n = min(budget, n_multisets(p, range(len(p.types))))
    return {"screening": n * one, "refining": r.halving_units(min(n, k), protected=True)}


def _run_multi_optimized(r: Runner, work: Work) -> tuple[list[Solution], str]:
    p = r.p
    budget = r.opts.screen_budget
    k = r.opts.refine_top
    n_types = len(p.types)
    if r.spectral:
        sols: list[Solution] = []

        def on_band(ti: int) -> Callable[[list[Seat]], float]:
            return lambda seats: r.screen([Group(seats, r.objective(r.targets[ti]))])

        with r.tracker.stage("screening", work["screening"]):
            ranked_by_type = [multiset_search(p, [ti], on_band(ti), budget) for ti in range(n_types)]
        with r.tracker.stage("refining", work["refining"]):
            for ti, ranked in enumerate(ranked_by_type):
                cands = [[Group(seats_of(p, [ti], a), r.objective(r.targets[ti]), True)] for _, a in ranked[:k]]
                sols.extend(r.best_of(cands, None))
            prot = r.solve_groups(r.groups(single_random_seats(p)))
            if r.team_score(prot) < r.team_score(sols):
                sols = prot
        return sols, f"an optimised start per robot ({r.screened} assignments screened)"
    how = "an optimised start per robot"
    tis = list(range(n_types))
    with r.tracker.stage("screening", work["screening"]):
        if _per_type_seeding(r):

            def alone(ti: int, seats: list[Seat]) -> float:
                return r.screen([Group(seats, r.objective(r.targets[ti]))])

            ranked = spectral_seeded_search(p, alone, lambda seats: r.screen(r.groups(seats)), budget, max(2, k))
            how += " (start search type by type on the spectral bands, then jointly)"
        else:
            ranked = multiset_search(p, tis, lambda seats: r.screen(r.groups(seats)), budget)
    cands_j = [r.groups(seats_of(p, tis, a), refine=True) for _, a in ranked[:k]]
    with r.tracker.stage("refining", work["refining"]):
        best = r.best_of(cands_j, r.groups(single_random_seats(p)))
    return best, f"{how} ({r.screened} assignments screened)"


METHOD_TABLE: dict[str, MethodSpec] = {
    "fixed": MethodSpec(_work_one, _run_fixed),
    "single_random": MethodSpec(_work_one, _run_single_random),
    "multi_random": MethodSpec(_work_one, _run_multi_random),
    "single_optimized": MethodSpec(_work_single_optimized, _run_single_optimized),
    "multi_optimized": MethodSpec(_work_multi_optimized, _run_multi_optimized),
}
"""Every method of :data:`METHODS`, by name."""
assert tuple(METHOD_TABLE) == METHODS


# --------------------------------------------------------------------------------------------------
# the entry point
# --------------------------------------------------------------------------------------------------


def _problem_of(problem: Problem | ProblemSpec, seed: int | None) -> Problem:
    if isinstance(problem, ProblemSpec):
        spec = problem
        if seed is not None:
            spec = spec.model_copy(update={"seed": seed})
        return build_problem(spec)
    if seed is not None:
        problem.seed = seed
    return problem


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
        ``info["work"]`` holds the declared work units per stage and any ``overflow`` / ``shortfall``;
        ``info["initial_paths"]`` the initial path each group kept.
    """
    t_start = time.perf_counter()
    problem = _problem_of(problem, seed)
    method = method or problem.spec.method
    if method not in METHOD_TABLE:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    opts = problem.spec.options
    deadline = None if opts.time_budget_s is None else t_start + opts.time_budget_s
    tracker = Tracker(callback, callback_interval_s)
    runner = Runner(problem, tracker, deadline)
    entry = METHOD_TABLE[method]
    work = entry.work(runner)
    tracker.total = max(1, sum(work.values()))
    timings: dict[str, float] = {}
    planner_mode = "spectral" if runner.spectral else "joint"
    try:
        tracker.report("screening", f"planning with method {method} ({problem.objective} objective)", force=True)
        t0 = time.perf_counter()
        sols, how = entry.run(runner, work)
        timings["search_s"] = time.perf_counter() - t0
        timings.update({f"{k}_s": v for k, v in tracker.seconds.items()})
    except Cancelled:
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
            np.arange(problem.horizon_steps, dtype=np.float64) * problem.dt,
            planner_mode,
            timings,
            runner.screened,
            domain_area=problem.basis.width * problem.basis.height,
            objective=problem.objective,
            n_coefficients=problem.basis.K,
        )
    pos = runner.positions(sols)
    refs: dict[int, dict[str, object]] = {s.robot: s.ref for sol in sols for s in sol.seats}
    robots = sorted(pos)
    t_rep = time.perf_counter()
    paths, repaired = repair_plan(problem, [pos[r][0] for r in robots], routers=runner.routers)
    timings["repair_s"] = time.perf_counter() - t_rep
    problems = ["the objective became non-finite during optimisation (numerical failure)"] if runner.nonfinite else []
    status = "time_limit" if runner.timed_out else ("max_iterations" if runner.hit_limit else "converged")
    wall = time.perf_counter() - t_start
    timings["total_s"] = wall
    result = make_result(
        problem,
        method=method,
        planner=planner_mode,
        positions=paths,
        starts=np.array([pos[r][1] for r in robots]),
        refs=[refs[r] for r in robots],
        how=how,
        iterations=tracker.iterations,
        wall_s=wall,
        timings=timings,
        screened=runner.screened,
        status=status,
        problems=problems,
        info={
            "work": {
                "stages": dict(tracker.stages),
                "planned": tracker.total,
                "overflow": tracker.overflow,
                "shortfall": tracker.shortfall,
            },
            "initial_paths": [s.initial for s in sols],
            "repaired": repaired,
        },
    )
    tracker.done = tracker.total
    tracker.best = result.objective_value
    tracker.report("done", f"done: {problem.objective} objective {result.objective_value:.4e}", force=True)
    return result


def plan_spec(spec: ProblemSpec, *, callback: Callback | None = None, callback_interval_s: float = 0.1) -> PlanResult:
    """Plan a validated problem file (see :func:`plan`)."""
    return plan(spec, callback=callback, callback_interval_s=callback_interval_s)
