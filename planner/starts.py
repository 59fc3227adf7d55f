"""Start assignments: which start each robot is screened or planned from.

A :class:`RobotStart` is one robot's start in an assignment. Robots of a type are interchangeable, so the
per-robot start search works on *multisets* of a type's start options (:func:`multiset_search`):
exhaustive when their number fits the screening budget, else a coordinate descent over robots from the
best shared option. ``single_*`` methods draw or screen one point from the union of all types' start sets;
types that may not start there take their nearest allowed point (:func:`nearest_start`).

Scores come from a ``score(robot_starts) -> float`` callable (the runner's screening), so this module knows
nothing about the objective.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InfeasibleTeamError
from planner.geometry import contains
from planner.problem import Problem, StartOption, check_starts

Array = NDArray[np.float64]
Assignment = tuple[tuple[int, ...], ...]
"""Per type, a sorted tuple of option indices (one per robot of the type)."""
Score = Callable[[list["RobotStart"]], float]
ScoreMany = Callable[[list[list["RobotStart"]]], list[float]]
"""Scores of a batch of assignments (each a list of robot starts), in order."""


@dataclass
class RobotStart:
    """One robot's start in an assignment.

    ``triangle`` is the region triangle the start may be refined in (None: fixed point), ``ref`` where the
    start came from (``{"kind": ..., "index": ...}``), ``share`` a key shared by robots that must keep one
    common start (``single_optimized``).
    """

    robot: int
    type_index: int
    point: Array
    triangle: Array | None
    ref: dict[str, object]
    share: int | None = None


def random_draw_rng(problem: Problem) -> np.random.Generator:
    """The generator every random start draw of a run uses (seeded by the problem's seed)."""
    return np.random.default_rng([problem.seed, 104729])


def start_from_option(robot: int, ti: int, opt: StartOption, share: int | None = None) -> RobotStart:
    """The robot_start of ``robot`` (of type ``ti``) at a start option."""
    return RobotStart(robot, ti, opt.point.copy(), opt.triangle, {"kind": opt.kind, "index": opt.index}, share)


def robots_of(problem: Problem, ti: int) -> list[int]:
    """Team indices of the robots of type ``ti``."""
    return [i for i, t in enumerate(problem.robot_type) if t == ti]


def nearest_start(problem: Problem, robot: int, ti: int, point: Array, share: int | None) -> RobotStart:
    """The robot_start of a robot of type ``ti`` nearest to a shared ``point`` (the point itself if allowed)."""
    t = problem.types[ti]
    best = None
    for pl in t.places:
        q = pl.nearest(point)
        d = float(np.linalg.norm(q - point))
        if best is None or d < best[0]:
            best = (d, q, pl)
    assert best is not None
    _, q, pl = best
    tri = None
    if pl.triangles is not None:
        for tr in pl.triangles:
            if contains(tr, q[None], tol=1e-9)[0]:
                tri = tr
                break
    return RobotStart(robot, ti, q, tri, {"kind": pl.kind, "index": pl.index}, share)


def given_starts(problem: Problem, starts: ArrayLike | None) -> Array | None:
    """The starts a plan is told to fly from: ``starts``, else the problem file's ``starts``, as
    ``(n_robots, 2)`` points (domain units); None when neither gives them.

    Raises :class:`~planner.errors.InfeasibleTeamError` when their number is not the team's.
    """
    if starts is None:
        starts = problem.spec.starts
    if starts is None:
        return None
    st = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    if st.shape[0] != problem.n_robots:
        raise InfeasibleTeamError(f"starts has {st.shape[0]} points, the team has {problem.n_robots} robots")
    return st


def fixed_starts(problem: Problem, starts: Array) -> list[RobotStart]:
    """Robot starts at given points (checked against each type's allowed set)."""
    check_starts(problem, starts)
    return [RobotStart(i, ti, starts[i].copy(), None, {"kind": "fixed"}) for i, ti in enumerate(problem.robot_type)]


def random_starts(problem: Problem, rng: np.random.Generator, single: bool) -> list[RobotStart]:
    """A random start per robot (``single=False``) or one random start for the team."""
    robot_starts: list[RobotStart] = []
    if not single:
        for robot, ti in enumerate(problem.robot_type):
            places = problem.types[ti].places
            pl = places[int(rng.integers(len(places)))]
            robot_starts.append(RobotStart(robot, ti, pl.draw(rng), None, {"kind": pl.kind, "index": pl.index}))
        return robot_starts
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
            robot_starts.append(RobotStart(robot, ti, point.copy(), None, {"kind": pl0.kind, "index": pl0.index}))
        else:
            s = nearest_start(problem, robot, ti, point, None)
            s.triangle = None
            robot_starts.append(s)
    return robot_starts


def single_random_starts(problem: Problem) -> list[RobotStart]:
    """Exactly the robot_starts method ``single_random`` plans from (the same seeded draw)."""
    return random_starts(problem, random_draw_rng(problem), single=True)


def shared_assignments(problem: Problem) -> list[list[RobotStart]]:
    """Every 'one start for the team' assignment: each option of each type, mapped to the others."""
    out: list[list[RobotStart]] = []
    seen: set[tuple[float, ...]] = set()
    multi_type = len(problem.types) > 1
    for ti0, t0 in enumerate(problem.types):
        for opt in t0.options:
            key = tuple(np.round(opt.point, 9).tolist())
            if key in seen:
                continue
            seen.add(key)
            robot_starts = []
            for robot, ti in enumerate(problem.robot_type):
                if ti == ti0:
                    robot_starts.append(start_from_option(robot, ti, opt, share=0))
                else:
                    robot_starts.append(nearest_start(problem, robot, ti, opt.point, share=None))
                if multi_type:
                    # a start shared across types is not refined continuously
                    robot_starts[-1].triangle = None
            out.append(robot_starts)
    return out


def n_multisets(problem: Problem, type_indices: Sequence[int]) -> int:
    """Number of per-robot assignments (multisets of options per type) of the given types."""
    return math.prod(
        math.comb(len(problem.types[ti].options) + problem.types[ti].count - 1, problem.types[ti].count)
        for ti in type_indices
    )


def assignment_starts(problem: Problem, type_indices: Sequence[int], assign: Assignment) -> list[RobotStart]:
    """The robot_starts of an assignment (per type, one option index per robot)."""
    robot_starts = []
    for ti, combo in zip(type_indices, assign, strict=True):
        for robot, oi in zip(robots_of(problem, ti), combo, strict=True):
            robot_starts.append(start_from_option(robot, ti, problem.types[ti].options[oi]))
    return robot_starts


def multiset_search(
    problem: Problem,
    type_indices: Sequence[int],
    score: Score,
    budget: int,
    score_many: ScoreMany | None = None,
) -> list[tuple[float, Assignment]]:
    """Screen per-robot start assignments of the given types; returns ``(score, assignment)`` best first.

    Exhaustive when the number of multisets is within ``budget``, otherwise coordinate descent over robots
    from the best shared option, screening at most ``budget`` assignments. The assignments that do not
    depend on one another's scores (all of them when exhaustive; one type's shared options; one robot's
    moves) are scored as one batch by ``score_many`` when given (e.g. in several processes), else one by
    one by ``score``; the search and its result are the same either way.
    """
    types = [problem.types[ti] for ti in type_indices]
    cache: dict[Assignment, float] = {}

    def key_of(assign: Assignment) -> Assignment:
        return tuple(tuple(sorted(c)) for c in assign)

    def batch(assigns: Sequence[Assignment], force: bool = False) -> int:
        """Score, in order, the assignments not seen yet while the budget lasts (``force``: whatever the
        budget); returns how many of ``assigns`` the budget allowed (seen or scored), a prefix.
        """
        new: list[Assignment] = []
        allowed = 0
        for assign in assigns:
            if not force and len(cache) + len(new) >= budget:
                break
            key = key_of(assign)
            if key not in cache and key not in new:
                new.append(key)
            allowed += 1
        if new:
            starts = [assignment_starts(problem, type_indices, key) for key in new]
            values = score_many(starts) if score_many is not None else [score(s) for s in starts]
            cache.update(zip(new, values, strict=True))
        return allowed

    per_type = [list(itertools.combinations_with_replacement(range(len(t.options)), t.count)) for t in types]
    total = math.prod(len(c) for c in per_type)
    if total <= budget:
        batch(list(itertools.product(*per_type)))
    else:
        # start: every robot of a type at the same option, the best such by screening
        current: Assignment = tuple((0,) * t.count for t in types)
        for k, t in enumerate(types):
            trials = [
                tuple((o,) * tt.count if j == k else c for j, (tt, c) in enumerate(zip(types, current, strict=True)))
                for o in range(len(t.options))
            ]
            allowed = batch(trials)
            best_o, best_s = 0, math.inf
            for o, trial in enumerate(trials[:allowed]):
                s = cache[key_of(trial)]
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
                    batch([current], force=True)
                    base = cache[key_of(current)]
                    moves: list[Assignment] = []
                    for o in range(len(t.options)):
                        if o == current[k][r]:
                            continue
                        combo = list(current[k])
                        combo[r] = o
                        moves.append(tuple(tuple(combo) if j == k else c for j, c in enumerate(current)))
                    allowed = batch(moves)
                    best_assign, best_s = current, base
                    for trial in moves[:allowed]:
                        s = cache[key_of(trial)]
                        if s < best_s - 1e-15:
                            best_assign, best_s = trial, s
                    if best_assign != current:
                        current = key_of(best_assign)
                        improved = True
    return sorted((s, a) for a, s in cache.items())


def spectral_seeded_search(
    problem: Problem,
    score_type: Callable[[int, list[RobotStart]], float],
    score_joint: Score,
    budget: int,
    keep: int,
    score_type_many: Callable[[int, list[list[RobotStart]]], list[float]] | None = None,
    score_joint_many: ScoreMany | None = None,
) -> list[tuple[float, Assignment]]:
    """Start search for a heterogeneous team whose joint assignment space exceeds the screening budget.

    Each type's assignments are screened on their own (``score_type(ti, robot_starts)``: the type alone, on its
    spectral band; separable, so the budget goes much further), each type getting an equal share of
    ``budget`` (:func:`type_budget`), then the per-type best ``keep`` are combined (the best of every type,
    and each type's runners-up with the others' best) and the combinations screened jointly
    (``score_joint``). The ``*_many`` variants score a batch at once (see :func:`multiset_search`).
    """
    n_types = len(problem.types)
    per_type = []
    share = type_budget(problem, budget, keep)
    for ti in range(n_types):
        many = functools.partial(score_type_many, ti) if score_type_many is not None else None
        ranked = multiset_search(problem, [ti], functools.partial(score_type, ti), share, many)
        per_type.append([a[0] for _, a in ranked[:keep]])
    combos = {tuple(best[0] for best in per_type)}
    for ti, lst in enumerate(per_type):
        for alt in lst[1:]:
            combos.add(tuple(alt if j == ti else per_type[j][0] for j in range(n_types)))
    ordered = sorted(combos)
    starts = [assignment_starts(problem, list(range(n_types)), combo) for combo in ordered]
    values = score_joint_many(starts) if score_joint_many is not None else [score_joint(s) for s in starts]
    return sorted(zip(values, ordered, strict=True))


def type_budget(problem: Problem, budget: int, keep: int) -> int:
    """Each type's share of the screening budget in :func:`spectral_seeded_search` (at least ``keep``)."""
    return max(keep, budget // len(problem.types))


def spectral_seeded_count(problem: Problem, budget: int, keep: int) -> int:
    """Most assignments :func:`spectral_seeded_search` screens (per type, then the joint combinations)."""
    share = type_budget(problem, budget, keep)
    per_type = [min(share, n_multisets(problem, [ti])) for ti in range(len(problem.types))]
    kept = [min(keep, n) for n in per_type]
    return sum(per_type) + 1 + sum(k - 1 for k in kept)
