"""One entry point, :func:`plan`, and the start-location methods as a table of small functions.

Each method is a pair (:class:`MethodSpec`, ``_work_<name>`` and ``_run_<name>``): ``work(runner)``
declares the work units of each of its stages from the runner's own schedule
(:meth:`~planner.runner.Runner.optimisation_units`, :meth:`~planner.runner.Runner.halving_units`), and
``run(runner, work)`` does that work, stage by stage, under :meth:`~planner.progress.Tracker.stage`; so the
progress bar is the schedule, and a mismatch shows as ``overflow`` or ``shortfall`` in
``PlanResult.info["work"]`` (tested for every method).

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
objective couples the types through the targets' survival, so its optimisations are always joint (its
:class:`~planner.objective.ObjectiveKind` does not allow ``spectral``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.checks import cancelled_result, make_result
from planner.errors import InfeasibleTeamError, InvalidProblemError
from planner.estimate import Estimate, estimate_work
from planner.estimate import work_cost as _work_cost
from planner.parallel import Executor, current_executor
from planner.patterns import PATTERN_TABLE
from planner.patterns.plan import plan_pattern
from planner.problem import Problem, build_problem
from planner.progress import Callback, Cancelled, Tracker
from planner.repair import repair_plan
from planner.result import PlanResult
from planner.runner import Runner, Solution, spectral_targets
from planner.spec import METHODS, ProblemSpec, ranged_types, with_altitudes
from planner.starts import (
    RobotStart,
    assignment_starts,
    fixed_starts,
    multiset_search,
    n_multisets,
    random_draw_rng,
    random_starts,
    shared_assignments,
    single_random_starts,
    spectral_seeded_search,
    type_budget,
)
from planner.timelimit import feasible_at_time_limit

Array = NDArray[np.float64]
Work = dict[str, int]


def _priced_work(method: str) -> Callable[[Runner], Work]:
    """The declared work of ``method``; an IAMSAR pattern (:mod:`planner.patterns`: geometry and one
    evaluation) costs less than the cheapest optimising method and is priced as that one, an upper bound.
    """
    entry = METHOD_TABLE.get(method) or METHOD_TABLE["single_random"]
    return entry.work


def work_cost(problem: Problem, method: str | None = None) -> dict[str, float]:
    """Model microseconds of each stage of planning ``problem`` with ``method`` (default: the problem's)."""
    return _work_cost(problem, _priced_work(method or problem.spec.method))


def estimate(problem: Problem, method: str | None = None, *, setup_s: float = 0.0, parallelism: int = 1) -> Estimate:
    """Predict the wall time of planning ``problem`` with ``method`` (default: the problem's) on this machine
    (:func:`planner.estimate.estimate_work`); ``setup_s`` the seconds already spent building it,
    ``parallelism`` the processes its screening and refinement are spread over (:mod:`planner.parallel`).
    """
    return estimate_work(problem, _priced_work(method or problem.spec.method), setup_s=setup_s, parallelism=parallelism)


def estimate_spec(spec: ProblemSpec, method: str | None = None) -> Estimate:
    """:func:`estimate` of a problem file (building it is timed and counted as ``setup``)."""
    t0 = time.perf_counter()
    problem = build_problem(spec)
    return estimate(problem, method, setup_s=time.perf_counter() - t0)


__all__ = ["METHODS", "METHOD_TABLE", "estimate", "estimate_spec", "plan", "plan_spec", "spectral_targets", "work_cost"]


@dataclass(frozen=True)
class MethodSpec:
    """A start-location method: its declared work per stage and the function doing it."""

    work: Callable[[Runner], Work]
    run: Callable[[Runner, Work], tuple[list[Solution], str]]
    elastic: tuple[str, ...] = ()
    """Stages declared at their expected units that follow the work done (:attr:`Tracker.elastic`)."""


# --------------------------------------------------------------------------------------------------
# one optimisation for the team: fixed, single_random, multi_random
# --------------------------------------------------------------------------------------------------


def _work_one(runner: Runner) -> Work:
    return {"refining": runner.n_groups * runner.optimisation_units(runner.schedule, runner.inits)}


def _run_fixed(runner: Runner, work: Work) -> tuple[list[Solution], str]:
    problem = runner.problem
    if problem.spec.starts is None:
        raise InfeasibleTeamError("method 'fixed' needs 'starts'")
    robot_starts = fixed_starts(problem, np.asarray(problem.spec.starts, dtype=np.float64))
    with runner.tracker.stage("refining", work["refining"]):
        return runner.solve_groups(runner.groups(robot_starts)), "starts given"


def _run_single_random(runner: Runner, work: Work) -> tuple[list[Solution], str]:
    problem = runner.problem
    with runner.tracker.stage("refining", work["refining"]):
        sols = runner.solve_groups(runner.groups(single_random_starts(problem)))
    return sols, f"one random start for the team (seed {problem.seed})"


def _run_multi_random(runner: Runner, work: Work) -> tuple[list[Solution], str]:
    problem = runner.problem
    robot_starts = random_starts(problem, random_draw_rng(problem), single=False)
    with runner.tracker.stage("refining", work["refining"]):
        sols = runner.solve_groups(runner.groups(robot_starts))
    return sols, f"a random start per robot (seed {problem.seed})"


# --------------------------------------------------------------------------------------------------
# single_optimized: one screened start for the team
# --------------------------------------------------------------------------------------------------


def _work_single_optimized(runner: Runner) -> Work:
    n_candidates = len(shared_assignments(runner.problem))
    return {
        "screening": n_candidates * runner.screen_units(),
        "refining": runner.halving_units(min(n_candidates, runner.options.refine_top), protected=True),
    }


def _run_single_optimized(runner: Runner, work: Work) -> tuple[list[Solution], str]:
    problem = runner.problem
    candidates = shared_assignments(problem)
    with runner.tracker.stage("screening", work["screening"]):
        values = runner.screen_many([runner.groups(starts) for starts in candidates])
        scored = sorted(((value, index) for index, value in enumerate(values)), key=lambda pair: pair[0])
    top = [runner.groups(candidates[index], refine=True) for _, index in scored[: runner.options.refine_top]]
    with runner.tracker.stage("refining", work["refining"]):
        best = runner.best_of(top, runner.groups(single_random_starts(problem)))
    return best, f"one optimised start for the team ({len(candidates)} screened)"


# --------------------------------------------------------------------------------------------------
# multi_optimized: a screened start per robot
# --------------------------------------------------------------------------------------------------


def _per_type_seeding(runner: Runner) -> bool:
    """Whether the joint start search is seeded type by type on the spectral bands (``auto``)."""
    problem = runner.problem
    return (
        len(problem.types) > 1
        and not runner.spectral
        and runner.options.heterogeneous == "auto"
        and n_multisets(problem, range(len(problem.types))) > runner.options.screen_budget
    )


SEARCH_ROUNDS = 1.5
"""Rounds of single-robot moves a coordinate-descent start search is expected to screen after its first
phase (measured on the benchmark problems: 1.0 when the best shared option is already a local optimum, 1.5
on the heterogeneous team); the search's stage is elastic, so its declaration follows what it does."""


def _expected_screened(problem: Problem, type_indices: list[int], budget: int) -> int:
    """Assignments :func:`planner.starts.multiset_search` is expected to screen: every multiset within the
    budget, else its coordinate descent's first phase (each type's options with every robot of the type on
    it) and :data:`SEARCH_ROUNDS` rounds of moving one robot of each type to each other option.
    """
    total = n_multisets(problem, type_indices)
    if total <= budget:
        return total
    options = [len(problem.types[ti].options) for ti in type_indices]
    first = sum(options)
    rounds = SEARCH_ROUNDS * sum(n - 1 for n in options)
    return max(1, min(budget, math.ceil(first + rounds)))


def _work_multi_optimized(runner: Runner) -> Work:
    problem = runner.problem
    budget = runner.options.screen_budget
    keep = runner.options.refine_top
    one = runner.optimisation_units(runner.screen_schedule, runner.screen_inits)
    n_types = len(problem.types)
    if runner.spectral:
        counts = [_expected_screened(problem, [ti], budget) for ti in range(n_types)]
        return {
            "screening": sum(counts) * one,
            "refining": sum(runner.halving_units(min(keep, c), protected=False) // runner.n_groups for c in counts)
            + runner.n_groups * runner.optimisation_units(runner.schedule, runner.inits),
        }
    if _per_type_seeding(runner):
        share = type_budget(problem, budget, max(2, keep))
        per_type = [_expected_screened(problem, [ti], share) for ti in range(n_types)]
        n_candidates = sum(per_type) + 1 + sum(min(max(2, keep), n) - 1 for n in per_type)
    else:
        n_candidates = _expected_screened(problem, list(range(n_types)), budget)
    return {
        "screening": n_candidates * one,
        "refining": runner.halving_units(min(n_candidates, keep), protected=True),
    }


def _run_multi_optimized(runner: Runner, work: Work) -> tuple[list[Solution], str]:
    problem = runner.problem
    budget = runner.options.screen_budget
    keep = runner.options.refine_top
    n_types = len(problem.types)

    def on_band(ti: int, robot_starts: list[RobotStart]) -> float:
        """Screening score of type ``ti``'s starts alone, on its spectral band."""
        return runner.screen([runner.group(robot_starts, ti)])

    def on_band_many(ti: int, batch: list[list[RobotStart]]) -> list[float]:
        return runner.screen_many([[runner.group(robot_starts, ti)] for robot_starts in batch])

    def jointly(robot_starts: list[RobotStart]) -> float:
        return runner.screen(runner.groups(robot_starts))

    def jointly_many(batch: list[list[RobotStart]]) -> list[float]:
        return runner.screen_many([runner.groups(robot_starts) for robot_starts in batch])

    if runner.spectral:
        sols: list[Solution] = []
        with runner.tracker.stage("screening", work["screening"]):
            ranked_by_type = [
                multiset_search(
                    problem, [ti], functools.partial(on_band, ti), budget, functools.partial(on_band_many, ti)
                )
                for ti in range(n_types)
            ]
        with runner.tracker.stage("refining", work["refining"]):
            for ti, ranked in enumerate(ranked_by_type):
                band = [
                    [runner.group(assignment_starts(problem, [ti], assign), ti, refine=True)]
                    for _, assign in ranked[:keep]
                ]
                sols.extend(runner.best_of(band, None))
            fallback = runner.solve_groups(runner.groups(single_random_starts(problem)))
            if runner.team_score(fallback) < runner.team_score(sols):
                sols = fallback
        return sols, f"an optimised start per robot ({runner.screened} assignments screened)"
    how = "an optimised start per robot"
    all_types = list(range(n_types))
    with runner.tracker.stage("screening", work["screening"]):
        if _per_type_seeding(runner):
            ranked = spectral_seeded_search(problem, on_band, jointly, budget, max(2, keep), on_band_many, jointly_many)
            how += " (start search type by type on the spectral bands, then jointly)"
        else:
            ranked = multiset_search(problem, all_types, jointly, budget, jointly_many)
    candidates = [
        runner.groups(assignment_starts(problem, all_types, assign), refine=True) for _, assign in ranked[:keep]
    ]
    with runner.tracker.stage("refining", work["refining"]):
        best = runner.best_of(candidates, runner.groups(single_random_starts(problem)))
    return best, f"{how} ({runner.screened} assignments screened)"


FLOOR_METHODS = ("single_optimized", "multi_optimized")
"""The methods whose detection plans get the exact-law floor (:mod:`planner.exact`): the optimised ones; the
baselines (``fixed``, ``single_random``, ``multi_random``) are planned as before."""


SCREEN_SHARE = 0.35
"""Share of ``time_budget_s`` (times the processes) that ``multi_optimized``'s screening is sized to take
(:func:`sized_screen_budget`)."""


def team_screen_budget(problem: Problem) -> int:
    """The screening a team deserves: at least ``options.screen_budget``'s default, and at least one full
    pass of the start search (every type's shared options, then every robot's moves to each other option),
    so a team of 24 is not judged on the screenings that suit 4.
    """
    default = type(problem.spec.options).model_fields["screen_budget"].default
    one_pass = sum(len(t.options) + t.count * max(0, len(t.options) - 1) for t in problem.types)
    return max(int(default), one_pass)


def sized_screen_budget(problem: Problem, method: str, processes: int = 1) -> int:
    """How many start assignments ``multi_optimized`` screens on ``problem`` with ``processes`` processes.

    ``options.screen_budget`` when the problem file sets it. Otherwise the team's budget
    (:func:`team_screen_budget`), and, under a ``time_budget_s``, at most what fits in :data:`SCREEN_SHARE`
    of it by this machine's measured speed (the work model of one screening, :func:`estimate_work`,
    spread over ``processes``): a large team then screens fewer assignments rather than spending its whole
    budget screening; never fewer than ``refine_top + 1``.
    """
    options = problem.spec.options
    if method != "multi_optimized" or "screen_budget" in options.model_fields_set:
        return options.screen_budget
    budget = team_screen_budget(problem)
    if options.time_budget_s is None:
        return budget
    trial = _with_screen_budget(problem, budget)
    runner = Runner(trial, Tracker(None, 1.0))
    work = _work_multi_optimized(runner)
    n_screens = work["screening"] / max(1, runner.screen_units())
    screening_s = estimate_work(trial, _work_multi_optimized).stages.get("screening", 0.0)
    if n_screens <= 0 or screening_s <= 0:
        return budget
    per_screen_s = screening_s / n_screens
    fit = int(SCREEN_SHARE * options.time_budget_s * max(1, processes) / per_screen_s)
    return max(options.refine_top + 1, min(budget, fit))


def _with_screen_budget(problem: Problem, budget: int) -> Problem:
    """``problem`` with ``options.screen_budget`` set to ``budget`` (the same problem when it already is)."""
    spec = problem.spec
    if spec.options.screen_budget == budget:
        return problem
    options = spec.options.model_copy(update={"screen_budget": budget})
    return dataclasses.replace(problem, spec=spec.model_copy(update={"options": options}))


METHOD_TABLE: dict[str, MethodSpec] = {
    "fixed": MethodSpec(_work_one, _run_fixed),
    "single_random": MethodSpec(_work_one, _run_single_random),
    "multi_random": MethodSpec(_work_one, _run_multi_random),
    "single_optimized": MethodSpec(_work_single_optimized, _run_single_optimized),
    "multi_optimized": MethodSpec(_work_multi_optimized, _run_multi_optimized, elastic=("screening",)),
}
"""Every start-location method of :data:`METHODS`, by name (the rest are the IAMSAR patterns,
:data:`planner.patterns.PATTERN_TABLE`)."""
assert (*METHOD_TABLE, *PATTERN_TABLE) == METHODS


# --------------------------------------------------------------------------------------------------
# the entry point
# --------------------------------------------------------------------------------------------------


def _problem_of(problem: Problem | ProblemSpec, seed: int | None) -> Problem:
    """The problem to plan: a spec resolved, or a copy of ``problem`` with ``seed`` (never ``problem`` changed)."""
    if isinstance(problem, ProblemSpec):
        spec = problem
        if seed is not None:
            spec = spec.model_copy(update={"seed": seed})
        return build_problem(spec)
    if seed is not None:
        return dataclasses.replace(problem, seed=seed)
    return problem


def _plan_altitudes(
    spec: ProblemSpec, method: str | None, callback: Callback | None, seed: int | None, interval_s: float
) -> PlanResult:
    """Choose the ranged cameras' altitudes (:mod:`planner.altitude`), then plan at them."""
    from planner import altitude

    update: dict[str, object] = {}
    if method is not None:
        update["method"] = method
    if seed is not None:
        update["seed"] = seed
    spec = spec.model_copy(update=update) if update else spec
    share = 0.3

    def plan_fixed(s: ProblemSpec, callback: Callback | None = None) -> PlanResult:
        return plan(s, callback=callback, callback_interval_s=interval_s)

    t_start = time.perf_counter()
    chosen, info, cancelled = altitude.choose_altitudes(spec, plan_fixed, callback=callback, share=share)
    if cancelled is not None:
        return cancelled
    fixed = with_altitudes(spec, chosen)
    budget = spec.options.time_budget_s
    if budget is not None:  # the whole run keeps to the budget: the plan gets what the screening left
        left = max(0.1 * budget, budget - (time.perf_counter() - t_start))
        fixed = fixed.model_copy(update={"options": fixed.options.model_copy(update={"time_budget_s": left})})
    result = plan(
        fixed,
        callback=altitude.scaled_callback(callback, share, 1.0, None),
        callback_interval_s=interval_s,
    )
    result.sensor_altitudes_m = dict(chosen)
    result.info["altitude"] = info
    total = time.perf_counter() - t_start
    result.timings["altitude_s"] = total - result.wall_s  # the screening plans
    result.wall_s = total
    result.timings["total_s"] = result.wall_s
    return result


def plan(
    problem: Problem | ProblemSpec,
    *,
    method: str | None = None,
    callback: Callback | None = None,
    seed: int | None = None,
    callback_interval_s: float = 0.1,
    executor: Executor | None = None,
) -> PlanResult:
    """Plan start locations and trajectories for a team.

    Parameters
    ----------
    problem : Problem or ProblemSpec
        The problem (a spec is resolved with :func:`planner.problem.build_problem`); it is not modified. A
        spec whose cameras give altitude ranges gets those altitudes chosen first (:mod:`planner.altitude`),
        then is planned at them: ``result.sensor_altitudes_m`` names them, ``info["altitude"]`` holds the
        candidates screened.
    method : str, optional
        One of :data:`METHODS`; default: the problem's ``method``.
    callback : callable, optional
        Called with a :class:`PlanProgress` at most every ``callback_interval_s`` seconds (and at each
        stage change). Raise ``StopIteration`` in it to stop: the result then has status ``"cancelled"``.
    seed : int, optional
        Overrides the problem's ``seed`` (random draws and initial controls).
    executor : Executor, optional
        Spreads the screenings and each round of successive halving over processes
        (:mod:`planner.parallel`); default: the one set by :func:`planner.parallel.use_executor`, else none
        (all in this process). The plan is the same whatever the number of processes.

    Returns
    -------
    PlanResult
        ``info["work"]`` holds the declared work units per stage and any ``overflow`` / ``shortfall``;
        ``info["initial_paths"]`` the initial path each group kept.

    Raises
    ------
    InvalidProblemError
        If ``method`` is not one of :data:`METHODS`.
    InfeasibleTeamError
        If the team cannot be placed (e.g. method ``fixed`` without ``starts``).
    """
    if isinstance(problem, ProblemSpec) and ranged_types(problem):
        return _plan_altitudes(problem, method, callback, seed, callback_interval_s)
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    problem = _problem_of(problem, seed)
    method = method or problem.spec.method
    if method not in METHOD_TABLE and method not in PATTERN_TABLE:
        raise InvalidProblemError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if method in PATTERN_TABLE:
        return _plan_pattern(problem, method, callback, callback_interval_s, t_start)
    executor = executor if executor is not None else current_executor()
    processes = 1 if executor is None else executor.processes
    problem = _with_screen_budget(problem, sized_screen_budget(problem, method, processes))
    options = problem.spec.options
    deadline = None if options.time_budget_s is None else t_start + options.time_budget_s
    tracker = Tracker(callback, callback_interval_s)
    runner = Runner(problem, tracker, deadline, executor)
    entry = METHOD_TABLE[method]
    work = entry.work(runner)
    tracker.elastic = set(entry.elastic)
    tracker.total = max(1, sum(work.values()))
    tracker.price(
        estimate_work(problem, entry.work, setup_s=time.perf_counter() - t_start, parallelism=processes),
        t_start,
        deadline,
    )
    timings: dict[str, float] = {}
    planner_mode = "spectral" if runner.spectral else "joint"
    try:
        tracker.report("screening", f"planning with method {method} ({problem.objective} objective)", force=True)
        t0 = time.perf_counter()
        sols, how = entry.run(runner, work)
        timings["search_s"] = time.perf_counter() - t0
        timings.update({f"{stage}_s": seconds for stage, seconds in tracker.seconds.items()})
    except (Cancelled, StopIteration):
        # StopIteration: the callback stopped the run at its first report, before any optimisation
        return cancelled_result(
            problem,
            method=method,
            planner=planner_mode,
            iterations=tracker.iterations,
            wall_s=time.perf_counter() - t_start,
            timings=timings,
            screened=runner.screened,
        )
    pos = runner.positions(sols)
    refs: dict[int, dict[str, object]] = {rs.robot: rs.ref for sol in sols for rs in sol.robot_starts}
    robots = sorted(pos)
    t_rep = time.perf_counter()
    paths, repaired = repair_plan(problem, [pos[robot][0] for robot in robots], routers=runner.routers)
    if runner.timed_out:  # a cut iterate may break a constraint the penalties had no time to enforce
        starts = np.array([pos[robot][1] for robot in robots])
        paths, held = feasible_at_time_limit(problem, paths, starts, runner.scoring, runner.routers)
        repaired += held
        how += "; paths cut by the time budget made feasible (see info['repaired'])" if held else ""
    timings["repair_s"] = time.perf_counter() - t_rep
    problems = ["the objective became non-finite during optimisation (numerical failure)"] if runner.nonfinite else []
    status = "time_limit" if runner.timed_out else ("max_iterations" if runner.hit_limit else "converged")
    wall = time.perf_counter() - t_start
    timings["total_s"] = wall
    final_starts = np.array([pos[robot][1] for robot in robots])

    def package(paths: list[NDArray[np.float64]], how: str, repaired: list[str]) -> PlanResult:
        return make_result(
            problem,
            method=method,
            positions=paths,
            how=how,
            planner=planner_mode,
            starts=final_starts,
            refs=[refs[robot] for robot in robots],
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
                    "resized": tracker.resized,
                },
                "initial_paths": [sol.initial for sol in sols],
                "repaired": list(repaired),
                "estimate_s": tracker.estimate.seconds if tracker.estimate is not None else None,
                "processes": runner.processes,
                "screen_budget": options.screen_budget,
                # this process's, and the maps' items' (their busiest process per map: "critical"; those run
                # in this process: "workers_here", also in "own")
                "cpu_s": {
                    "own": time.process_time() - cpu_start,
                    "workers": runner.map_cpu_s,
                    "critical": runner.critical_cpu_s,
                    "workers_here": runner.here_cpu_s,
                },
            },
        )

    result = package(paths, how, repaired)
    if problem.objective == "detection" and method in FLOOR_METHODS:
        t_floor = time.perf_counter()
        if runner.deadline is not None and t_floor > runner.deadline:  # the floor would run past the budget
            result.info["floor"] = {"kept": "optimised", "skipped": "the time budget was spent"}
        else:
            result = _exact_floor(problem, result, final_starts, how, package, runner)
            result.timings["floor_s"] = time.perf_counter() - t_floor
            result.wall_s = result.timings["total_s"] = time.perf_counter() - t_start
    tracker.done = tracker.total
    tracker.best = result.objective_value
    with contextlib.suppress(StopIteration):  # a stop asked for after the work is done changes nothing
        tracker.report("done", f"done: {problem.objective} objective {result.objective_value:.4e}", force=True)
    return result


def _exact_floor(
    problem: Problem,
    result: PlanResult,
    starts: NDArray[np.float64],
    how: str,
    package: Callable[[list[NDArray[np.float64]], str, list[str]], PlanResult],
    runner: Runner,
) -> PlanResult:
    """The optimised plan or an unoptimised initial path from its starts, whichever the exact detection law
    on the map's cells ranks best (:mod:`planner.exact`); ``info["floor"]`` holds every candidate's figures.
    """
    from planner.exact import floor_candidates, pick_by_exact_law

    def build(paths: list[NDArray[np.float64]]) -> PlanResult:
        fixed, repaired = repair_plan(problem, paths, routers=runner.routers)
        note = "; paths: the unoptimised initial path the exact detection law ranks above the optimised plan"
        return package(fixed, how + note, repaired)

    pick = pick_by_exact_law(problem, [("optimised", result), *floor_candidates(problem, starts, build)])
    chosen = pick.result
    if chosen is not result:
        chosen.info["initial_paths"] = [pick.kept]
    chosen.info["floor"] = {"kept": pick.kept, "candidates": pick.scores}
    return chosen


def _plan_pattern(
    problem: Problem, method: str, callback: Callback | None, callback_interval_s: float, t_start: float
) -> PlanResult:
    """An IAMSAR pattern as :func:`plan`'s result (:func:`planner.patterns.plan.plan_pattern`)."""
    tracker = Tracker(callback, callback_interval_s)
    try:
        tracker.report("laying out", f"planning the IAMSAR pattern {method}", force=True)
        result = plan_pattern(problem, method, tracker=tracker)
    except (Cancelled, StopIteration):
        return cancelled_result(
            problem,
            method=method,
            planner="pattern",
            iterations=0,
            wall_s=time.perf_counter() - t_start,
            timings=dict(tracker.seconds),
            screened=0,
        )
    result.wall_s = time.perf_counter() - t_start
    tracker.done = tracker.total
    tracker.best = result.objective_value
    with contextlib.suppress(StopIteration):
        tracker.report(
            "done", f"done: {method} pattern, {problem.objective} objective {result.objective_value:.4e}", force=True
        )
    return result


def plan_spec(spec: ProblemSpec, *, callback: Callback | None = None, callback_interval_s: float = 0.1) -> PlanResult:
    """Plan a validated problem file (see :func:`plan`)."""
    return plan(spec, callback=callback, callback_interval_s=callback_interval_s)
