"""The schedule and the runner: optimisations through coarse-to-fine time levels, screening, halving.

An :class:`Optimisation` optimises the paths of a group of robots at their starts for an objective through
the levels of a schedule. At its first level it tries several initial paths (``options.initial_paths``,
:mod:`planner.initial_paths`) and keeps the one the objective ranks best; every later level starts from
the previous one's controls, repeated. Each level stops on ``tolerance`` (the objective fell by less than
that fraction per iteration over the last 10 iterations), on L-BFGS-B's own tests, on its iteration cap or
on the run's deadline.

The :class:`Runner` holds one planning run: the schedule and the screening level, the work units each
method declares (:meth:`Runner.optimisation_units`, :meth:`Runner.halving_units`, counted by the
:class:`~planner.progress.Tracker` against the work done), screening, successive halving over start
assignments and the raising of constraint penalties until they hold.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.checks import score_paths
from planner.initial_paths import initial_controls
from planner.objective import (
    BoundaryTerm,
    ErgodicTerm,
    Objective,
    ReturnTerm,
    ZoneTerm,
    objective_kind,
    prefix_objective,
    problem_objective,
)
from planner.parallel import Executor, Shipment
from planner.problem import Problem
from planner.progress import Cancelled, Tracker
from planner.repair import Router
from planner.starts import RobotStart
from planner.trajectory import Block, LevelResult, Program, StartVar, n_steps, refine_params

Array = NDArray[np.float64]

FINISH_GRACE = 0.1
"""Share of ``time_budget_s`` the final penalty raising may run past the deadline (at least
:data:`FINISH_GRACE_MIN_S`, at most :data:`FINISH_GRACE_MAX_S`)."""
FINISH_GRACE_MIN_S = 1.0
"""Fewest seconds the final penalty raising may run past the deadline."""
FINISH_GRACE_MAX_S = 5.0
"""Most seconds the final penalty raising may run past the deadline."""
FINISH_RESERVE = 0.15
"""Share of ``time_budget_s`` that successive halving leaves before the deadline for the penalty raising
of its winner (:meth:`Runner.finish`): a large team's paths cut short at a coarse level need it to get
back inside the domain."""


# --------------------------------------------------------------------------------------------------
# levels, groups, optimisations and solutions
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LevelSpec:
    """One level of a schedule: time factor, iteration cap and stopping tolerance."""

    factor: int
    iterations: int
    tolerance: float


@dataclass
class Group:
    """Robot starts optimised together for one objective (the whole team, or one type under spectral
    planning); ``refine``: starts in region triangles become variables of the optimisation; ``band``: the
    type whose spectral band is the ergodic target (None: the whole map), so that another process can
    rebuild the objective (:meth:`Runner.group`).
    """

    robot_starts: list[RobotStart]
    objective: Objective
    refine: bool = False
    band: int | None = None

    def shipped(self) -> tuple[list[RobotStart], int | None, bool]:
        """What another process needs to rebuild this group (:meth:`Runner.group`)."""
        return self.robot_starts, self.band, self.refine


@dataclass
class Solution:
    """A finished optimisation: its program at the finest level, parameters and scores."""

    program: Program
    x: Array
    robot_starts: list[RobotStart]
    objective: Objective
    result: LevelResult
    initial: str = ""

    @property
    def score(self) -> float:
        """The objective without its constraint terms."""
        return self.result.score


@dataclass
class Optimisation:
    """An optimisation in progress: its group, blocks, start variables and the state after its last level.

    ``by_type`` holds the group's robot starts per type, in robot order (block ``i`` holds the robots of
    the ``i``-th type in sorted order); ``initial`` names the initial path the first level kept.
    """

    group: Group
    blocks: list[Block]
    start_vars: list[StartVar]
    by_type: dict[int, list[RobotStart]]
    x: Array | None = None
    program: Program | None = None
    result: LevelResult | None = None
    initial: str = ""

    def block_starts(self) -> list[list[RobotStart]]:
        """The robot starts of each block, in block order."""
        return [self.by_type[b.type_index] for b in self.blocks]

    def solution(self) -> Solution:
        """The current state as a solution."""
        assert self.program is not None and self.x is not None and self.result is not None
        return Solution(self.program, self.x, self.group.robot_starts, self.group.objective, self.result, self.initial)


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


def schedule(horizon_steps: int, levels: int, iterations: int, tolerance: float) -> list[LevelSpec]:
    """Coarse-to-fine levels (factors ``2^(levels-1) .. 1``, skipping levels with fewer than 16 steps).

    The finest level gets ``iterations``, coarser ones half (at least 10); every level stops on
    ``tolerance``.
    """
    out = []
    for exponent in range(levels - 1, -1, -1):
        factor = 2**exponent
        if factor > 1 and n_steps(horizon_steps, factor) < 16:
            continue
        out.append(LevelSpec(factor, iterations if factor == 1 else max(10, iterations // 2), tolerance))
    return out


def screening_factor(problem: Problem) -> int:
    """The screening level's time factor: the coarsest at which the objective still ranks assignments like
    the fine level (its kind's ``ranks_at``, :class:`~planner.objective.ObjectiveKind`), with at least 24
    steps per robot; at most 16.
    """
    ranks_at = objective_kind(problem).ranks_at
    factor = 1
    while factor < 16 and ranks_at(problem, 2 * factor) and n_steps(problem.horizon_steps, 2 * factor) >= 24:
        factor *= 2
    return factor


ShippedGroup = tuple[list[RobotStart], int | None, bool]
ShippedState = tuple[Array, int, str, LevelResult] | None
"""An optimisation's state after a level: parameters, the level's time factor, initial path, result."""


@dataclass
class RunnerRecipe:
    """What a worker process needs to run a planning run's tasks: the problem and the run's deadline
    (wall-clock seconds since the epoch, so it holds in another process).
    """

    problem: Problem
    wall_deadline: float | None

    def build(self) -> Runner:
        """A runner of the problem in this process, with the run's deadline and a tracker of its own."""
        deadline = None if self.wall_deadline is None else time.perf_counter() + (self.wall_deadline - time.time())
        tracker = Tracker(None, 1.0)
        tracker.cap = sys.maxsize  # counts everything: the parent adds the units to its own stage
        return Runner(self.problem, tracker, deadline)


@dataclass
class Remote:
    """A task's value and what it counted in its process (added to the parent runner's counts)."""

    value: Any
    units: int
    iterations: int
    screened: int
    timed_out: bool
    nonfinite: bool
    cpu_s: float = 0.0
    pid: int = 0


def _remote(runner: Runner, item: tuple[Any, Any, float | None]) -> Remote:
    """Run ``fn(runner, payload)`` in a worker process under the map's deadline (wall-clock seconds since the
    epoch), counting its work units and flags.
    """
    fn, payload, wall = item
    runner.deadline = None if wall is None else time.perf_counter() + (wall - time.time())
    tracker = runner.tracker
    done, iterations, screened = tracker.done, tracker.iterations, runner.screened
    runner.timed_out = runner.nonfinite = False
    cpu = time.process_time()
    value = fn(runner, payload)
    return Remote(
        value,
        tracker.done - done,
        tracker.iterations - iterations,
        runner.screened - screened,
        runner.timed_out,
        runner.nonfinite,
        time.process_time() - cpu,
        os.getpid(),
    )


def _screen_task(runner: Runner, groups: list[ShippedGroup]) -> float:
    """Screen one start assignment (:meth:`Runner.screen`)."""
    return runner.screen([runner.group(*g) for g in groups])


def _advance_task(
    runner: Runner, item: tuple[list[ShippedGroup], list[ShippedState], int, str]
) -> tuple[float, list[ShippedState]]:
    """Advance one candidate's optimisations by one level of the schedule (:meth:`Runner.advance_many`)."""
    shipped, states, level_index, stage = item
    runs = [runner.setup(runner.group(*g)) for g in shipped]
    for opt, state in zip(runs, states, strict=True):
        runner.restore(opt, state)
    level = runner.schedule[level_index]
    total = sum(runner.advance(opt, level, stage) for opt in runs)
    return total, [runner.state_of(opt) for opt in runs]


def _trial_task(runner: Runner, item: tuple[ShippedGroup, str, list[str], int, str]) -> LevelResult:
    """One initial path's trial at the first level of a group's optimisation (:meth:`Runner.trial`)."""
    shipped, kind, kinds, level_index, stage = item
    opt = runner.setup(runner.group(*shipped))
    return runner.trial(opt, runner.schedule[level_index], stage, kind, kinds)


def _rest_task(
    runner: Runner, item: tuple[list[ShippedGroup], list[tuple[LevelResult, str]], list[str], int, str]
) -> tuple[float, list[ShippedState]]:
    """The rest of the first level of a candidate's optimisations from their best trials (:meth:`Runner.rest`)."""
    shipped, bests, kinds, level_index, stage = item
    level = runner.schedule[level_index]
    runs = [runner.setup(runner.group(*g)) for g in shipped]
    total = sum(runner.rest(opt, level, stage, res, kind, kinds) for opt, (res, kind) in zip(runs, bests, strict=True))
    return total, [runner.state_of(opt) for opt in runs]


class Runner:
    """Holds a problem, its progress tracker and deadline, and runs the optimisations of one planning run.

    ``executor`` (:mod:`planner.parallel`) runs the independent pieces of screening and successive halving
    in other processes; without one (or with one process) everything runs here, with the same result.
    """

    def __init__(
        self, problem: Problem, tracker: Tracker, deadline: float | None = None, executor: Executor | None = None
    ) -> None:
        self.problem = problem
        self.tracker = tracker
        self.deadline = deadline
        self.executor = executor if executor is not None and executor.processes > 1 else None
        self._shipment: Shipment | None = None
        self.map_cpu_s = 0.0
        """CPU seconds the executor's processes spent on this run's tasks."""
        self.critical_cpu_s = 0.0
        """Sum over the maps of the busiest process's CPU seconds in it: with a core per process and nothing
        else running, the maps' share of the wall time (a load-independent measure of the spread)."""
        self.here_cpu_s = 0.0
        """The part of :attr:`map_cpu_s` spent in this process (an executor whose caller takes items too, as
        the distributed one does; 0 for a local pool)."""
        self.options = options = problem.spec.options
        kind = objective_kind(problem)
        self.schedule = schedule(problem.horizon_steps, options.levels, options.max_iterations, options.tolerance)
        screen_iterations = options.screen_iterations or kind.screen_iterations
        self.screen_schedule = [LevelSpec(screening_factor(problem), screen_iterations, options.tolerance)]
        self.inits: list[str] = list(dict.fromkeys(options.initial_paths))
        # screening starts from one initial path, the objective's preferred one when it is allowed
        preferred = kind.preferred_initial_path
        self.screen_inits: list[str] = [preferred if preferred in self.inits else self.inits[0]]
        self.targets = spectral_targets(problem)
        n_types = len(problem.types)
        self.spectral = n_types > 1 and options.heterogeneous == "spectral" and kind.allows_spectral
        self.n_groups = n_types if self.spectral else 1
        self.screened = 0
        self.nonfinite = False
        self.timed_out = False
        self.hit_limit = False
        self.scoring = problem_objective(problem, constraints=False)
        self.routers: dict[int, Router] = {}

    # ---- objectives --------------------------------------------------------------------------------
    def objective(self, target: Array | None = None) -> Objective:
        """The problem's objective against an ergodic ``target`` (default: the whole map's ``phi``)."""
        return problem_objective(self.problem, target)

    def group(self, robot_starts: list[RobotStart], band: int | None = None, refine: bool = False) -> Group:
        """A group of robot starts against the whole map (``band`` None) or type ``band``'s spectral band."""
        target = None if band is None else self.targets[band]
        return Group(robot_starts, self.objective(target), refine, band)

    def groups(self, robot_starts: list[RobotStart], refine: bool = False) -> list[Group]:
        """Robot starts as optimisation groups: the whole team, or one group per type on its spectral band."""
        if not self.spectral:
            return [self.group(robot_starts, None, refine)]
        return [
            self.group([s for s in robot_starts if s.type_index == ti], ti, refine)
            for ti in range(len(self.problem.types))
        ]

    # ---- maps over processes -------------------------------------------------------------------------
    @property
    def processes(self) -> int:
        """How many processes the independent pieces of work are spread over."""
        return 1 if self.executor is None else self.executor.processes

    def _parallel(self, n_items: int) -> bool:
        return self.executor is not None and n_items > 1

    def _map(self, fn: Any, payloads: Sequence[Any]) -> list[Any]:
        """``[fn(runner, payload) ...]`` over the executor's processes; their counts are added to this
        runner's as each finishes (so the progress moves), the values returned in order.
        """
        assert self.executor is not None
        if self._shipment is None:
            wall = None if self.deadline is None else time.time() + (self.deadline - time.perf_counter())
            self._shipment = self.executor.ship(RunnerRecipe(self.problem, wall))
        tracker = self.tracker
        stage = tracker.current or "planning"
        n = len(payloads)

        def poll(finished: list[Remote]) -> None:
            for r in finished:
                tracker.tick(r.units)
                tracker.iterations += r.iterations
                self.screened += r.screened
                self.timed_out |= r.timed_out
                self.nonfinite |= r.nonfinite
            tracker.report(stage, f"{stage}: {n} optimisations in {self.processes} processes")

        wall = None if self.deadline is None else time.time() + (self.deadline - time.perf_counter())
        items = [(fn, p, wall) for p in payloads]
        results: list[Remote] = self.executor.map(_remote, self._shipment, items, poll)
        per_process: dict[int, float] = {}
        for r in results:
            per_process[r.pid] = per_process.get(r.pid, 0.0) + r.cpu_s
        self.map_cpu_s += sum(per_process.values())
        self.critical_cpu_s += max(per_process.values(), default=0.0)
        self.here_cpu_s += per_process.get(os.getpid(), 0.0)
        return [r.value for r in results]

    def screen_many(self, candidates: Sequence[list[Group]]) -> list[float]:
        """:meth:`screen` of each start assignment (in other processes when there is an executor)."""
        if not self._parallel(len(candidates)):
            return [self.screen(groups) for groups in candidates]
        if self._stop():
            self.timed_out = True
            return [math.inf] * len(candidates)
        values: list[float] = self._map(_screen_task, [[g.shipped() for g in groups] for groups in candidates])
        best = self.tracker.best
        low = min(values)
        if best is None or low < best:
            self.tracker.best = low
        return values

    def state_of(self, opt: Optimisation) -> ShippedState:
        """An optimisation's state after its last level, to move it to another process."""
        if opt.x is None or opt.program is None or opt.result is None:
            return None
        return opt.x, opt.program.factor, opt.initial, opt.result

    def restore(self, opt: Optimisation, state: ShippedState) -> None:
        """Put a state from :meth:`state_of` into a freshly set up optimisation of the same group."""
        if state is None:
            return
        x, factor, initial, result = state
        opt.x, opt.program, opt.initial, opt.result = x, self._program(opt, factor), initial, result

    def advance_many(self, candidates: Sequence[list[Optimisation]], level_index: int, stage: str) -> list[float]:
        """:meth:`advance` every optimisation of each candidate by level ``level_index`` of the schedule;
        returns each candidate's summed objective (candidates in other processes when there is an executor).
        """
        level = self.schedule[level_index]
        if not self._parallel(len(candidates)):
            return [sum(self.advance(opt, level, stage) for opt in runs) for runs in candidates]
        kinds = self.first_kinds()
        if len(kinds) > 1 and all(opt.x is None for runs in candidates for opt in runs):
            return self._first_level_many(candidates, level_index, stage, kinds)
        payloads = [
            ([opt.group.shipped() for opt in runs], [self.state_of(opt) for opt in runs], level_index, stage)
            for runs in candidates
        ]
        out: list[tuple[float, list[ShippedState]]] = self._map(_advance_task, payloads)
        for runs, (_, states) in zip(candidates, out, strict=True):
            for opt, state in zip(runs, states, strict=True):
                self.restore(opt, state)
        return [total for total, _ in out]

    def _first_level_many(
        self, candidates: Sequence[list[Optimisation]], level_index: int, stage: str, kinds: list[str]
    ) -> list[float]:
        """The first level of every candidate's optimisations in two maps: every initial path's trial of every
        optimisation, then the rest of the level from each one's best trial (the first best, in the order of
        ``kinds``, as :meth:`advance` picks it); finer pieces than whole candidates, so the processes stay busy.
        """
        trials = [
            (opt.group.shipped(), kind, kinds, level_index, stage)
            for runs in candidates
            for opt in runs
            for kind in kinds
        ]
        results: list[LevelResult] = self._map(_trial_task, trials)
        bests: list[list[tuple[LevelResult, str]]] = []
        at = 0
        for runs in candidates:
            per_run = []
            for _ in runs:
                best: tuple[LevelResult, str] | None = None
                for kind in kinds:
                    res = results[at]
                    at += 1
                    if best is None or res.value < best[0].value:
                        best = (res, kind)
                assert best is not None
                per_run.append(best)
            bests.append(per_run)
        payloads = [
            ([opt.group.shipped() for opt in runs], per_run, kinds, level_index, stage)
            for runs, per_run in zip(candidates, bests, strict=True)
        ]
        out: list[tuple[float, list[ShippedState]]] = self._map(_rest_task, payloads)
        for runs, (_, states) in zip(candidates, out, strict=True):
            for opt, state in zip(runs, states, strict=True):
                self.restore(opt, state)
        return [total for total, _ in out]

    # ---- work units --------------------------------------------------------------------------------
    def level_units(self, level: LevelSpec, inits: Sequence[str]) -> int:
        """Units of one level of one optimisation: at its first level a trial per initial path (and the
        warm start), then the rest of the level for the best one.
        """
        trial = self.trial_iterations(level, inits)
        return trial * (len(inits) + (1 if "prefix" in inits else 0)) + level.iterations - trial

    def optimisation_units(self, levels: Sequence[LevelSpec], inits: Sequence[str]) -> int:
        """Units of one optimisation through ``levels`` (``inits`` tried at the first)."""
        return sum(self.level_units(level, inits if index == 0 else ["random"]) for index, level in enumerate(levels))

    def screen_units(self) -> int:
        """Units of screening one assignment (all its groups)."""
        return self.n_groups * self.optimisation_units(self.screen_schedule, self.screen_inits)

    def halving_units(self, n_candidates: int, protected: bool) -> int:
        """Units of :meth:`best_of` with ``n_candidates`` candidates (and a protected one)."""
        total = 0
        alive = n_candidates
        for index, level in enumerate(self.schedule):
            inits = self.inits if index == 0 else ["random"]
            total += (alive + (1 if protected else 0)) * self.level_units(level, inits) * self.n_groups
            alive = max(1, math.ceil(alive / 2))
        return total

    # ---- one optimisation ------------------------------------------------------------------------
    def setup(self, group: Group) -> Optimisation:
        """Set up the optimisation of a group (starts refined inside triangles when ``group.refine``)."""
        by_type: dict[int, list[RobotStart]] = {}
        for rs in sorted(group.robot_starts, key=lambda rs: rs.robot):
            by_type.setdefault(rs.type_index, []).append(rs)
        start_vars: list[StartVar] = []
        share_var: dict[int, int] = {}
        blocks: list[Block] = []
        for ti in sorted(by_type):
            agent_type = self.problem.types[ti]
            links: list[int | None] = []
            for rs in by_type[ti]:
                if group.refine and rs.triangle is not None:
                    if rs.share is not None and rs.share in share_var:
                        links.append(share_var[rs.share])
                        continue
                    start_vars.append(StartVar.at(rs.triangle, rs.point, unit=agent_type.step))
                    links.append(len(start_vars) - 1)
                    if rs.share is not None:
                        share_var[rs.share] = len(start_vars) - 1
                else:
                    links.append(None)
            starts = np.array([rs.point for rs in by_type[ti]], dtype=np.float64)
            blocks.append(Block(ti, agent_type.motion, starts, links, agent_type.active))
        return Optimisation(group, blocks, start_vars, by_type)

    def _program(self, opt: Optimisation, factor: int, objective: Objective | None = None) -> Program:
        problem = self.problem
        return Program(
            opt.blocks,
            opt.start_vars,
            problem.horizon_steps,
            factor,
            objective or opt.group.objective,
            problem.basis.width,
            problem.basis.height,
        )

    def timing_program(self, group: Group, factor: int) -> tuple[Program, Array]:
        """A program of ``group`` at time factor ``factor`` and a parameter vector (random initial path) to
        time its evaluations with (:func:`planner.estimate.machine_speed`).
        """
        opt = self.setup(group)
        prog = self._program(opt, factor)
        return prog, self._initial_x(opt, prog, "random")

    def _stop(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline

    def _stop_finish(self) -> bool:
        """The deadline of the penalty raising (:meth:`finish`): the run's, plus a little to make the
        constraints hold (:data:`FINISH_GRACE` of the budget).
        """
        if self.deadline is None or self.options.time_budget_s is None:
            return False
        grace = min(FINISH_GRACE_MAX_S, max(FINISH_GRACE_MIN_S, FINISH_GRACE * self.options.time_budget_s))
        return time.perf_counter() > self.deadline + grace

    def _run_level(self, prog: Program, x0: Array, level: LevelSpec, stage: str, message: str) -> LevelResult:
        tracker = self.tracker

        def progress(nit: int, _fun: float) -> None:
            tracker.iterations += 1
            if nit <= level.iterations:
                tracker.tick()
            tracker.report(stage, message)

        done_before = tracker.done
        res = prog.optimize(x0, level.iterations, progress, tolerance=level.tolerance, should_stop=self._stop)
        # the level's budget is spent whatever stopped it
        tracker.tick(max(0, level.iterations - (tracker.done - done_before)))
        if res.cancelled:
            raise Cancelled
        if res.nonfinite or not math.isfinite(res.value):
            self.nonfinite = True
        if res.status == "time_limit":
            self.timed_out = True
        return res

    def _initial_x(self, opt: Optimisation, prog: Program, kind: str) -> Array:
        """The parameter vector of ``prog`` for one kind of initial path (:func:`initial_controls`)."""
        params = initial_controls(self.problem, kind, opt.blocks, opt.block_starts(), prog.m, prog.factor, self.routers)
        return prog.pack(params)

    def trial_iterations(self, level: LevelSpec, inits: Sequence[str]) -> int:
        """Iterations each initial path gets before the best one goes on (all of them for a single path)."""
        if len(inits) <= 1:
            return level.iterations
        return max(10, level.iterations // 4)

    def advance(self, opt: Optimisation, level: LevelSpec, stage: str, inits: Sequence[str] | None = None) -> float:
        """Run one level of an optimisation (from its previous level, or from the best of the initial paths).

        At the first level every initial path is optimised for :meth:`trial_iterations`; the one the
        objective ranks best goes on for the rest of the level's iterations. Returns the level's objective.
        """
        message = f"{stage}: time level {level.factor}"
        if opt.x is None or opt.program is None:
            kinds = self.first_kinds(inits)
            prog = self._program(opt, level.factor)
            best: tuple[float, LevelResult, str] | None = None
            for kind in kinds:
                if best is not None and self._stop():  # out of time: the initial paths tried so far
                    self.timed_out = True
                    break
                res = self.trial(opt, level, stage, kind, kinds)
                if best is None or res.value < best[0]:
                    best = (res.value, res, kind)
            assert best is not None
            return self.rest(opt, level, stage, best[1], best[2], kinds, prog)
        else:
            prev = opt.program
            prog = self._program(opt, level.factor)
            params = [
                refine_params(block, prev.block_params(opt.x, index), prog.m, prev.factor // level.factor)
                for index, block in enumerate(opt.blocks)
            ]
            x0 = prog.pack(params)
            x0[prog.start_offset :] = opt.x[prev.start_offset :]
            res = self._run_level(prog, x0, level, stage, message)
        opt.result, opt.x, opt.program = res, res.x, prog
        return res.value

    def first_kinds(self, inits: Sequence[str] | None = None) -> list[str]:
        """The initial paths tried at an optimisation's first level (one, the sweep where allowed, when out
        of time: cheap, and in bounds).
        """
        kinds = list(inits or self.inits)
        if self._stop():
            kinds = ["sweep"] if "sweep" in kinds else kinds[:1]
        return kinds

    def trial(self, opt: Optimisation, level: LevelSpec, stage: str, kind: str, kinds: Sequence[str]) -> LevelResult:
        """One initial path of an optimisation's first level, optimised for :meth:`trial_iterations`."""
        message = f"{stage}: time level {level.factor}"
        prog = self._program(opt, level.factor)
        first = LevelSpec(level.factor, self.trial_iterations(level, kinds), level.tolerance)
        if kind == "prefix":
            erg = opt.group.objective.term("ergodic")
            target = erg.target if isinstance(erg, ErgodicTerm) else self.problem.phi
            warm_prog = self._program(opt, level.factor, prefix_objective(self.problem, target))
            x_random = self._initial_x(opt, warm_prog, "random")
            warm = self._run_level(warm_prog, x_random, first, stage, message + " (prefix warm start)")
            x0 = warm.x
        else:
            x0 = self._initial_x(opt, prog, kind)
        return self._run_level(prog, x0, first, stage, message + f" ({kind} initial path)")

    def rest(
        self,
        opt: Optimisation,
        level: LevelSpec,
        stage: str,
        best: LevelResult,
        kind: str,
        kinds: Sequence[str],
        prog: Program | None = None,
    ) -> float:
        """The rest of an optimisation's first level from its best trial ``best`` (initial path ``kind``)."""
        message = f"{stage}: time level {level.factor}"
        prog = prog or self._program(opt, level.factor)
        opt.result, opt.initial = best, kind
        left = level.iterations - self.trial_iterations(level, kinds)
        if left > 0:
            more = LevelSpec(level.factor, left, level.tolerance)
            opt.result = self._run_level(prog, best.x, more, stage, message + f" ({kind} initial path)")
        opt.x, opt.program = opt.result.x, prog
        return opt.result.value

    def solve(
        self, group: Group, levels: Sequence[LevelSpec], stage: str, inits: Sequence[str] | None = None
    ) -> Solution:
        """Optimise a group through every level of ``levels``."""
        opt = self.setup(group)
        for index, level in enumerate(levels):
            self.advance(opt, level, stage, inits if index == 0 else None)
        return opt.solution()

    def solve_groups(self, groups: list[Group], stage: str = "refining") -> list[Solution]:
        """Each group through the full schedule, finished (:meth:`finish`: constraint penalties raised)."""
        sols = [self.solve(group, self.schedule, stage) for group in groups]
        for sol in sols:
            self.hit_limit |= sol.result.status == "max_iterations"
        return [self.finish(sol) for sol in sols]

    def screen(self, groups: list[Group]) -> float:
        """Score a start assignment by the objective a short coarse optimisation reaches (infinite, without
        any work, once the deadline has passed: the assignments screened so far are ranked first).
        """
        if self._stop():
            self.timed_out = True
            return math.inf
        self.screened += 1
        total = 0.0
        for group in groups:
            sol = self.solve(group, self.screen_schedule, "screening", self.screen_inits)
            total += sol.result.value
        best = self.tracker.best
        if best is None or total < best:
            self.tracker.best = total
        return total

    def best_of(
        self, candidates: list[list[Group]], protected: list[Group] | None, stage: str = "refining"
    ) -> list[Solution]:
        """Successive halving over start assignments through the full schedule.

        Every level runs for all surviving candidates, then the better half (by the summed objective) goes
        on; the finest level runs for one or two of them. ``protected`` (the ``single_random``
        assignment, planned exactly as that method plans it) runs every level and replaces the winner if
        it ends better, so an optimised method never returns a plan worse than ``single_random``'s.
        """
        runs = [[self.setup(group) for group in groups] for groups in candidates]
        protected_runs = [self.setup(group) for group in protected] if protected else []
        alive = list(range(len(runs)))
        score = dict.fromkeys(alive, math.inf)
        run_deadline = self.deadline
        budget = self.options.time_budget_s
        if run_deadline is not None and budget is not None:  # time left for the winner's penalty raising
            self.deadline = run_deadline - FINISH_RESERVE * budget
        try:
            for index in range(len(self.schedule)):
                if self._stop():  # out of time: the best candidate so far goes on alone
                    self.timed_out = True
                    alive = alive[:1]
                    if index == 0:
                        protected_runs = []
                batch = [runs[cand] for cand in alive] + ([protected_runs] if protected_runs else [])
                values = self.advance_many(batch, index, stage)
                for cand, value in zip(alive, values, strict=False):
                    score[cand] = value
                alive.sort(key=lambda cand: score[cand])
                if index < len(self.schedule) - 1:
                    alive = alive[: max(1, math.ceil(len(alive) / 2))]
        finally:
            self.deadline = run_deadline
        winner = [self.finish(opt.solution()) for opt in runs[alive[0]]]
        self.hit_limit |= any(sol.result.status == "max_iterations" for sol in winner)
        if protected_runs and not self._stop():  # out of time, it could not be finished: the winner stays
            kept = [self.finish(opt.solution()) for opt in protected_runs]
            if self.team_score(kept) < self.team_score(winner):
                self.hit_limit = any(sol.result.status == "max_iterations" for sol in kept)
                return kept
        return winner

    def finish(self, sol: Solution) -> Solution:
        """Raise the constraint penalties until they hold (up to 4 times each round): the domain penalty
        until every sample of a model that does not fold is inside the domain, the zone penalty until every
        sample of a closed type is clear of its zones by half the margin, the return penalty until every
        returning robot ends near its start (:meth:`violations`).
        """
        prog = sol.program
        x = sol.x
        res = sol.result
        for _ in range(4):
            raised = False
            for name, bad in self.violations(prog, x).items():
                term = prog.objective.term(name)
                if bad and isinstance(term, BoundaryTerm | ZoneTerm | ReturnTerm):
                    term.weight *= 10
                    raised = True
            if not raised:
                break
            res = prog.optimize(x, max(20, self.options.max_iterations // 4), should_stop=self._stop_finish)
            x = res.x
            if res.nonfinite:
                self.nonfinite = True
        return Solution(prog, x, sol.robot_starts, sol.objective, res, sol.initial)

    def violations(self, prog: Program, x: Array) -> dict[str, bool]:
        """Which constraint terms of a program are violated at ``x`` (the program's own level).

        Zones: a sample of a motion model that is not repaired (the diff drive) nearer a zone closed to its
        type than half the margin (those paths keep a clearance). Paths of repairable models (the
        integrator) are made exact afterwards (:mod:`planner.repair`), so their zone penalty is not raised,
        and their return penalty only when the last active sample is more than 8 steps from the start (a
        long way back would cost the repair much of the path); the others' when it is more than one step.
        """
        out = {"boundary": prog.max_violation(x) > 0}
        zone = prog.objective.term("no_go")
        ret = prog.objective.term("return")
        if zone is None and ret is None:
            return out
        rolled = prog.rollout(x)
        bad_zone = False
        bad_ret = False
        for index, (block, pos) in enumerate(zip(prog.blocks, rolled, strict=True)):
            ti = block.type_index
            if isinstance(zone, ZoneTerm) and ti in zone.fields and not block.motion.repairable:
                dist, _ = zone.fields[ti].sample(pos.reshape(2, -1).T)
                bad_zone |= bool(np.any(dist < 0.5 * zone.margins[ti]))
            if isinstance(ret, ReturnTerm) and ti in ret.tol:
                end = prog.level.active_samples(index) - 1
                gap = np.linalg.norm(pos[:, :, end] - pos[:, :, 0], axis=0)
                allowed = 16.0 if block.motion.repairable else 2.0  # in units of the tolerance, half a step
                bad_ret |= bool(np.any(gap > allowed * ret.tol[ti]))
        out["no_go"] = bad_zone
        out["return"] = bad_ret
        return out

    # ---- results ----------------------------------------------------------------------------------
    def positions(self, sols: Sequence[Solution]) -> dict[int, tuple[Array, Array]]:
        """Fine-level positions ``(T, 2)`` (inside the domain) and the start of each robot, by team index."""
        out: dict[int, tuple[Array, Array]] = {}
        for sol in sols:
            prog = sol.program
            rolled = prog.rollout(sol.x)
            starts_by_type: dict[int, list[RobotStart]] = {}
            for rs in sorted(sol.robot_starts, key=lambda rs: rs.robot):
                starts_by_type.setdefault(rs.type_index, []).append(rs)
            for index, (block, pos) in enumerate(zip(prog.blocks, rolled, strict=True)):
                starts = prog.starts_of(sol.x, index)
                for j, rs in enumerate(starts_by_type[block.type_index]):
                    out[rs.robot] = (pos[:, j, :].T[: prog.T].copy(), starts[j])
        return out

    def team_score(self, sols: Sequence[Solution]) -> float:
        """The team's objective for a set of solutions (one per group)."""
        pos = self.positions(sols)
        return score_paths(self.problem, self.scoring, [pos[r][0] for r in sorted(pos)])[0]
