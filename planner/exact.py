"""The exact detection law on the map's cells, and the floor it gives the detection objective's plans.

The optimiser ranks plans by a smooth model of detection (:mod:`planner.detection`: Gaussian kernels, a
capped hazard), which can rank an optimised plan above a path it started from that detects more. The
floor compares the finished plan with the unoptimised initial paths from the same starts by the law
:func:`planner.evaluate_plan` uses (a disc of radius ``R``, probability ``p`` per sample inside it),
computed deterministically on the map's own cells: each cell a point at its centre weighted by its mass
(:func:`grid_detection`), not the evaluator's random targets. The rule (:func:`pick_by_exact_law`): the
candidates within :data:`DETECTED_TOLERANCE` of the highest share detected by the horizon are kept, and of
those the one with the lowest expected time to first detection (E[TTD], undetected mass counted at the
horizon) is returned. So a plan never detects less by the horizon than the coverage legs, the tours, the
lane cover or the sweep from its own starts, less that tolerance, and where several detect about as much
(a map the team can cover) the earliest finds decide.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.evaluate import DetectionLaw, first_detection
from planner.geometry import cell_centres
from planner.problem import Problem
from planner.result import PlanResult

Array = NDArray[np.float64]

DETECTED_TOLERANCE = 0.002
"""Share of the map's mass within which candidates count as detecting as much by the horizon (then the lower
E[TTD] decides)."""

FLOOR_KINDS = ("coverage", "tour", "lane", "sweep")
"""The unoptimised initial paths the floor compares the optimised plan with (:func:`floor_candidates`)."""


def grid_cells(problem: Problem) -> tuple[Array, Array]:
    """Centres ``(C, 2)`` (domain units) and masses ``(C,)`` (summing to 1) of the map's cells with mass."""
    g = np.asarray(problem.grid, dtype=np.float64)
    xs, ys = cell_centres(problem.basis.width, problem.basis.height, g.shape)
    X, Y = np.meshgrid(xs, ys)
    mass = g.ravel() / g.sum()
    keep = mass > 0
    return np.stack([X.ravel(), Y.ravel()], axis=1)[keep], mass[keep]


def grid_detection(problem: Problem, result: PlanResult) -> DetectionLaw:
    """The evaluator's detection law of a plan with a target at each cell centre, weighted by its mass."""
    points, mass = grid_cells(problem)
    return first_detection(problem, result, points, mass)


@dataclass
class FloorPick:
    """What the floor chose: the plan, the candidate's name and every candidate's exact figures."""

    result: PlanResult
    kept: str
    scores: dict[str, dict[str, float]]


def pick_by_exact_law(problem: Problem, candidates: Sequence[tuple[str, PlanResult]]) -> FloorPick:
    """The candidate the module's rule picks by the exact law on the map's cells (module docstring).

    ``candidates`` are ``(name, plan)`` pairs, the optimised plan first (it is kept on exact ties); plans
    whose checks failed (``success`` False) are skipped unless every one failed. ``scores`` holds each
    candidate's share detected by the horizon (0..1) and E[TTD] (seconds).
    """
    if not candidates:
        raise ValueError("pick_by_exact_law needs at least one candidate")
    usable = [(name, res) for name, res in candidates if res.success] or list(candidates[:1])
    laws = [grid_detection(problem, res) for _, res in usable]
    scores = {
        name: {"detected": law.detection_prob, "time_to_detect_s": law.time_to_detect_s}
        for (name, _), law in zip(usable, laws, strict=True)
    }
    top = max(law.detection_prob for law in laws)
    near = [i for i, law in enumerate(laws) if law.detection_prob >= top - DETECTED_TOLERANCE]
    best = min(near, key=lambda i: (laws[i].time_to_detect_s, i))
    name, res = usable[best]
    return FloorPick(res, name, scores)


def floor_candidates(
    problem: Problem, starts: Array, build: Callable[[list[Array]], PlanResult]
) -> list[tuple[str, PlanResult]]:
    """The unoptimised initial paths of :data:`FLOOR_KINDS` from ``starts`` ``(n_robots, 2)`` (team order),
    each made into a plan by ``build`` (which routes, checks and scores them as the optimised plan is).
    """
    from planner.initial_paths import PathFn, coverage_paths, tour_paths
    from planner.lawnmower import lane_paths, sweep_paths

    makers: dict[str, PathFn] = {
        "coverage": coverage_paths,
        "tour": tour_paths,
        "lane": lane_paths,
        "sweep": sweep_paths,
    }
    robots = list(range(problem.n_robots))
    return [(kind, build(list(makers[kind](problem, robots, starts)))) for kind in FLOOR_KINDS]
