"""How long a planning run takes here: the progress bar's work model priced at this machine's measured speed.

Every method declares its work as budgeted L-BFGS iterations per time level (:mod:`planner.progress`,
``Runner.level_units``). This module prices each level: an iteration costs about
:data:`EVALS_PER_ITERATION` evaluations of the objective and its gradient, and one evaluation of ``R`` robots
x ``m`` samples costs, in *model microseconds* (:func:`evaluation_cost`),

    C0 + (C_TYPE + C_STEP m) x (types) + C_SAMPLE R m + basis(R m, K) + P (C_PAIR + C_PAIR_LARGE P / (P + PAIR_SCALE))

``basis`` the basis's own cost model (:func:`planner.basis.choose_method`: direct sums or the NUFFT, whichever
the run uses), ``P`` the (sample, cell) pairs the detection model keeps (each type's robots x its strided
samples x its stencil's cells x the share of them inside the kernel's window,
:meth:`planner.detection.DetectionModel.kept_share`), whose
price per pair grows as they outgrow the caches. The constants were fitted to timed runs of 60 iterations at one
level (ergodic and detection, 1-16 robots, 250-4000 steps, K 5-128; ``python benchmarks/bench_estimate.py
--calibrate`` prints the model against the measurement: 0.8-1.2x when they were fitted), the detection pairs'
to the CPU time of single evaluations of the detection objective (a synthetic map's 37-cell stencils and the
real site's 293-cell ones, 2e4-3e5 kept pairs: 0.8-1.1x), relative to the speed kernel, so only their
ratios matter. Each level is expected to use a measured share of its
iteration cap before the tolerance stops it (:data:`LEVEL_SHARE`), and the work outside the levels is a
measured share of theirs (:data:`OUTSIDE_SHARE`). A start search that may end before its budget (coordinate
descent) is priced by the assignments it is expected to screen (:mod:`planner.methods`).

Model microseconds become seconds through :func:`machine_speed`: a short timed kernel (evaluations of a small
fixed detection problem, both terms, about 0.1 s, the median of five rounds) divided by the model's cost of
that kernel, kept for a minute and then measured again. So the estimate follows the machine it runs on,
loaded or quiet, without a constant of any one machine. While a run goes, the seconds left follow its own
pace (:func:`planner.progress.remaining_seconds`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from planner.basis import choose_method
from planner.motion import DEFAULT_MOTION
from planner.problem import Problem, build_problem
from planner.runner import Group, LevelSpec, Runner
from planner.spec import ProblemSpec
from planner.starts import single_random_starts
from planner.trajectory import n_steps

if TYPE_CHECKING:
    from planner.progress import Tracker

C0 = 100.0
"""Fixed cost of one evaluation (model microseconds): the objective's Python calls."""
C_TYPE = 100.0
"""Fixed cost of one evaluation per robot type in it (model microseconds): its block's terms and
footprint-weighted coefficients."""
C_SAMPLE = 1.0
"""Cost per robot-sample of one evaluation (model microseconds): rollout, penalties, L-BFGS-B's vectors."""
C_STEP = 1.0
"""Cost per time step of each type's block of one evaluation (model microseconds): the per-step work that
does not grow with the robots (cumulative sums along time, the endurance and return terms)."""
C_PAIR = 0.18
"""Cost per (sample, cell) pair the detection model keeps (inside its kernel's window) when they are few
(model microseconds): the hazards, their sort by cell and time, the survival sums and the gradient."""
C_PAIR_LARGE = 0.53
"""Extra cost per kept pair as their number grows past :data:`PAIR_SCALE` (model microseconds): the
pairs' arrays and the sort outgrow the caches (measured 120-150 ns per pair at 2e4 pairs, 260-280 ns at
3e5; the two constants are those times' shape, scaled so that the speed kernel's evaluation keeps the
price the other constants were fitted against, 4430 model microseconds)."""
PAIR_SCALE = 5e4
"""Kept pairs at which half of :data:`C_PAIR_LARGE` applies (per evaluation)."""
EVALS_PER_ITERATION = 1.07
"""Objective evaluations per L-BFGS-B iteration (line searches), measured on the benchmark problems."""
LEVEL_SHARE: dict[tuple[str, str], float] = {
    ("ergodic", "rest"): 0.9,
    ("ergodic", "middle"): 0.6,
    ("ergodic", "final"): 0.25,
    ("spectral", "rest"): 0.4,
    ("spectral", "middle"): 0.15,
    ("spectral", "final"): 0.1,
    ("detection", "rest"): 0.9,
    ("detection", "middle"): 0.25,
    ("detection", "final"): 0.1,
}
"""Share of a level's iteration cap an optimisation is expected to use before ``tolerance`` stops it, by
planner (``ergodic`` joint, ``spectral`` ergodic by bands, ``detection``) and by the level's place: the
first level's ``rest`` after its initial-path trials (the trials and the screening level run to their cap),
the ``middle`` levels and the ``final`` one. Measured on the benchmark problems (levels timed one by one):
the trials and screening 0.9-1.0; the first level's rest 0.66-1.0 joint, 0.16-0.4 spectral; the middle
levels 0.05-1.0 joint (one problem converges, the next runs to the cap), 0.07 spectral, 0.02 (synthetic
maps) to 0.5 (the real site) detection; the final level 0.02-1.0 joint, 0.05 spectral, 0.01 detection.
Which end a problem is at is not known before it runs: these values sit nearer the shares of the problems
that converge, and a problem that runs every level to its cap is estimated at about a third of its time
(docs/benchmarks.md, section estimate). With ``tolerance`` 0 every level runs to its cap (share 1)."""
OUTSIDE_SHARE = 0.12
"""Time spent outside the levels' optimisations (initial paths, the penalty raising, the repair, checks and
scores) as a share of the levels' (measured 0.05-0.2 on the benchmark problems)."""
KERNEL_SECONDS = 0.1
"""How long the speed kernel times evaluations (seconds)."""
KERNEL_ROUNDS = 5
"""Rounds the kernel's time is split into (their median is kept)."""
SPEED_TTL_S = 60.0
"""Seconds a measured speed is kept before the kernel runs again (the load of a shared machine drifts)."""
PARALLEL_STAGES = ("screening", "refining")
"""Stages whose optimisations are independent and may run in parallel processes
(:func:`estimate_work`'s ``parallelism`` divides their time)."""
PARALLEL_EFFICIENCY = 0.8
"""Share of a core each process beyond the first adds to those stages. With 2 processes a plan was 1.91x
faster in wall time on a quiet machine and 1.63x on the critical path's CPU time on a loaded one (0.91 and
0.63 of a core; docs/benchmarks.md, section scale): the rest is lost to the pool's overhead and to the
last, uneven batch of each map."""


@dataclass(frozen=True)
class Estimate:
    """A planning run's predicted wall time.

    Attributes
    ----------
    seconds : float
        Predicted wall time of :func:`planner.plan` on this machine (seconds), the problem's set-up included.
    stages : dict
        Predicted seconds per stage (``screening``, ``refining``; ``setup`` the building already done).
    speed_s_per_unit : float
        Seconds per model microsecond measured here (:func:`machine_speed`; 1e-6 on the machine the model
        constants were measured on when it was quiet).
    """

    seconds: float
    stages: dict[str, float] = field(default_factory=dict)
    speed_s_per_unit: float = 1e-6


def evaluation_cost(problem: Problem, factor: int, robots: Sequence[int]) -> float:
    """Model microseconds of one evaluation of the objective and its gradient at time factor ``factor``.

    ``robots`` the number of robots of each type in the optimisation (team order).
    """
    m = n_steps(problem.horizon_steps, factor) + 1
    samples = sum(robots) * m
    types = sum(1 for n in robots if n > 0)
    cost = C0 + (C_TYPE + C_STEP * m) * types + C_SAMPLE * samples
    options = problem.spec.options
    detection = problem.objective == "detection"
    if not detection or options.ergodic_weight > 0:
        k = problem.basis.K
        method = options.coefficients if options.coefficients != "auto" else choose_method(k, samples)
        if method == "nufft":  # the grid's transform once per type with a footprint of its own
            m2 = 2 * k
            cost += types * (300.0 + 0.023 * m2 * m2 * math.log2(m2)) + 0.4 * samples
        else:
            cost += samples * k * (0.015 + 0.0006 * k)
    if detection:
        model = problem.detection_model()
        pairs = 0.0
        for ti, n in enumerate(robots):
            if n == 0:
                continue
            kernel = model.kernels[ti]
            stride = max(1, kernel.stride // max(1, factor))
            pairs += n * math.ceil(m / stride) * model.stencil_size(ti) * model.kept_share(ti)
        cost += pairs * (C_PAIR + C_PAIR_LARGE * pairs / (pairs + PAIR_SCALE))
    return cost


class _PricedRunner(Runner):
    """A runner whose work units are model microseconds: each level's expected iterations times their price.

    ``expected`` tells the methods' declarations (:mod:`planner.methods`) to count a start search by the
    assignments it is expected to screen, not by its budget.
    """

    expected = True

    def __init__(self, problem: Problem, tracker: Tracker) -> None:
        super().__init__(problem, tracker)
        counts = [t.count for t in problem.types]
        # one optimisation holds the whole team, or (spectral planning, ergodic only) one type's robots: priced
        # as one type of the team's mean count
        self.robots = [sum(counts) / self.n_groups] if self.spectral else [float(c) for c in counts]
        self.first_ids = {id(level) for level in (self.schedule[:1] + self.screen_schedule)}
        self.final_id = id(self.schedule[-1]) if self.schedule else None
        self.kind = "spectral" if self.spectral else ("detection" if problem.objective == "detection" else "ergodic")

    def share(self, place: str) -> float:
        """Expected share of an iteration cap used at a level's ``place`` (:data:`LEVEL_SHARE`)."""
        if self.options.tolerance <= 0:
            return 1.0
        return LEVEL_SHARE[(self.kind, place)]

    def level_units(self, level: LevelSpec, inits: Sequence[str]) -> int:
        final = id(level) == self.final_id
        if id(level) in self.first_ids:
            trial = self.trial_iterations(level, inits)
            tried = float(trial * (len(inits) + (1 if "prefix" in inits else 0)))
            rest = (level.iterations - trial) * self.share("final" if final else "rest")
        else:
            tried = 0.0
            rest = level.iterations * self.share("final" if final else "middle")
        iterations = (tried + rest) * EVALS_PER_ITERATION + 1 + len(inits)
        robots = [round(r) for r in self.robots]
        cost = iterations * evaluation_cost(self.problem, level.factor, robots) * (1.0 + OUTSIDE_SHARE)
        return max(1, round(cost))


WorkOf = Callable[[Runner], Mapping[str, float]]
"""A method's declared work per stage on a runner (:attr:`planner.methods.MethodSpec.work`)."""


def work_cost(problem: Problem, work: WorkOf) -> dict[str, float]:
    """Model microseconds of each stage of a run declaring ``work`` on ``problem``.

    By name: :func:`planner.methods.work_cost` (the methods' table lives there, which prices its runs here).
    """
    from planner.progress import Tracker

    runner = _PricedRunner(problem, Tracker(None, 1.0))
    return {stage: float(units) for stage, units in work(runner).items()}


_KERNEL_SPEC = {
    "domain": {"width": 1.0, "height": 1.0},
    "information_map": {"gmm": {"weights": [1.0], "means": [[0.5, 0.5]], "covariances": [[[0.02, 0], [0, 0.02]]]}},
    "n_coefficients": 10,
    "horizon_steps": 400,
    "objective": "detection",
    "team": [
        {
            "name": "uav",
            "count": 4,
            "motion": {"model": DEFAULT_MOTION, "max_speed": 0.005},
            "sensor": {"model": "gaussian", "sigma": 0.02, "detection_prob": 0.9},
            "start_candidates": [[0.1, 0.1]],
        }
    ],
    "method": "single_random",
}


_SPEED: list[tuple[float, float]] = []
"""The last measured speed and when (``time.monotonic``), at most one entry."""


def _measure_speed() -> float:
    """Seconds per model microsecond now: the kernel's median round (see :func:`machine_speed`)."""
    from planner.progress import Tracker

    spec = ProblemSpec.model_validate(_KERNEL_SPEC)
    problem = build_problem(spec)
    runner = Runner(problem, Tracker(None, 1.0))
    prog, x = runner.timing_program(Group(single_random_starts(problem), runner.objective()), 1)
    prog(x)  # first call: caches and lazy set-up
    rounds = []
    for _ in range(KERNEL_ROUNDS):
        n = 0
        t0 = time.perf_counter()
        while True:
            prog(x)
            n += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= KERNEL_SECONDS / KERNEL_ROUNDS:
                break
        rounds.append(elapsed / n)
    typical = sorted(rounds)[len(rounds) // 2]  # the median: robust to a round interrupted by another process
    return typical / evaluation_cost(problem, 1, [t.count for t in problem.types])


def machine_speed(max_age_s: float = SPEED_TTL_S) -> float:
    """Seconds per model microsecond on this machine now.

    A short timed kernel evaluates the objective of a small fixed detection problem (4 robots x 400
    samples, K = 10: rollout, ergodic and detection terms and their gradients) for about
    :data:`KERNEL_SECONDS` in :data:`KERNEL_ROUNDS` rounds, keeps the median round and divides it by the
    model's cost of one evaluation (:func:`evaluation_cost`). The result is kept for ``max_age_s`` seconds
    (:data:`SPEED_TTL_S`), then measured again: the estimate follows the machine's load as it drifts.
    """
    now = time.monotonic()
    if _SPEED and now - _SPEED[0][1] <= max_age_s:
        return _SPEED[0][0]
    speed = _measure_speed()
    _SPEED[:] = [(speed, time.monotonic())]
    return speed


def estimate_work(problem: Problem, work: WorkOf, *, setup_s: float = 0.0, parallelism: int = 1) -> Estimate:
    """Predict the wall time of a run declaring ``work`` on ``problem`` on this machine.

    ``setup_s`` the time already spent building the problem (seconds), added as stage ``setup`` with the
    speed kernel's time when it ran for this estimate. ``parallelism`` the number of processes the run's
    independent optimisations are spread over: the time of the stages in :data:`PARALLEL_STAGES` is divided
    by ``1 + (parallelism - 1) x PARALLEL_EFFICIENCY`` (the one place the estimate accounts for parallel
    screening and refinement; 1: one process). By method name: :func:`planner.methods.estimate`.
    """
    t0 = time.perf_counter()
    speed = machine_speed()
    setup_s += time.perf_counter() - t0
    share = 1.0 / (1.0 + (max(1, parallelism) - 1) * PARALLEL_EFFICIENCY)
    stages = {
        stage: cost * speed * (share if stage in PARALLEL_STAGES else 1.0)
        for stage, cost in work_cost(problem, work).items()
    }
    if setup_s > 0:
        stages = {"setup": setup_s, **stages}
    return Estimate(float(sum(stages.values())), stages, speed)


__all__ = [
    "Estimate",
    "estimate_work",
    "evaluation_cost",
    "machine_speed",
    "work_cost",
]
