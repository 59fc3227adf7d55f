"""The paths a run cut by its time budget returns: the best feasible plan so far.

When ``options.time_budget_s`` runs out, the optimisations stop at their current iterate and the constraint
penalties get only a short grace to hold (:meth:`planner.runner.Runner.finish`). The paths of models that
are repaired exactly (the integrator, :mod:`planner.repair`) are then feasible; a diff drive's iterate may
still leave the domain or touch a zone. :func:`feasible_at_time_limit` makes every path pass the final
checks: a robot whose path breaks one keeps the feasible beginning of it and waits there
(:func:`planner.repair.hold_feasible`), or, when the team's objective ranks it better, drives the lawnmower
sweep from its start instead (:func:`planner.lawnmower.sweep_paths`, made feasible the same way).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from planner.checks import score_paths
from planner.lawnmower import sweep_paths
from planner.objective import Objective
from planner.problem import Problem
from planner.repair import Router, hold_feasible_plan, repair_plan

Array = NDArray[np.float64]


def feasible_at_time_limit(
    problem: Problem,
    paths: Sequence[Array],
    starts: Array,
    scoring: Objective,
    routers: dict[int, Router] | None = None,
) -> tuple[list[Array], list[str]]:
    """Feasible paths (one ``(T, 2)`` per robot, team order) from a time-limited run's paths, and a note per
    robot changed.

    ``starts`` ``(n, 2)`` the robots' starts, ``scoring`` the problem's objective without constraint terms
    (the better of the held paths and the sweep for the robots cut is kept).
    """
    held, notes = hold_feasible_plan(problem, list(paths))
    if not notes:
        return held, notes
    cut = [r for r, (a, b) in enumerate(zip(paths, held, strict=True)) if not np.array_equal(a, b)]
    try:
        sweeps = sweep_paths(problem, cut, np.asarray(starts, dtype=np.float64)[cut])
    except Exception:  # the sweep is only an alternative: without it the held paths stand
        return held, notes
    if problem.zones or any(t.return_to_start for t in problem.types):
        sweeps, _ = repair_plan(problem, list(sweeps), cut, routers)
    alt = list(held)
    for r, xy in zip(cut, sweeps, strict=True):
        alt[r] = xy
    alt, _ = hold_feasible_plan(problem, alt)
    if score_paths(problem, scoring, alt)[0] < score_paths(problem, scoring, held)[0]:
        names = ", ".join(str(r) for r in cut)
        return alt, [f"robots {names}: the lawnmower sweep from their starts (their paths were cut by the time budget)"]
    return held, notes
