"""Experiment tasks: one planning run (suite, team, map, run, method, planner mode) each.

A task carries its planning problem as a JSON-ready dict, so it pickles cheaply to a worker process and
can be written out as a planning-problem file.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ergosar.experiments.settings import DETECTION_METHOD, METHODS, ExperimentSettings

TEAMS: tuple[str, ...] = ("homogeneous", "heterogeneous")
SUITES: tuple[str, ...] = ("synthetic", "real")


@dataclass(frozen=True)
class Task:
    """One planning run.

    Attributes
    ----------
    suite, team : str
        ``synthetic`` / ``real`` and ``homogeneous`` / ``heterogeneous``.
    map_index : int
        Map number within the suite.
    map_name : str
        Human-readable map name (``gmm-03``, ``lahaina`` ...).
    run : int
        Run number; the planner seed (random starts and initial controls) is ``run``.
    method : str
        Start-location method.
    planner : str
        ``spectral`` (the paper's planner), ``auto`` (spectral then joint refinement), or ``joint`` (one
        type: the plain planner).
    problem : dict
        The planning-problem document (:class:`planner.spec.ProblemSpec` fields).
    kind : str
        ``protocol`` (a row of ``runs.csv``) or ``exhaustive`` (a row of ``exhaustive.csv``).
    assignment : str
        For ``exhaustive`` tasks: the candidate multiset (``c0+c0+c3``), else empty.
    keep_paths : bool
        Return the trajectories (for the figures).
    lawnmower : bool
        Also evaluate the lawnmower sweep from this plan's starts (a second row, method ``lawnmower``).
    """

    suite: str
    team: str
    map_index: int
    map_name: str
    run: int
    method: str
    planner: str
    problem: dict[str, Any] = field(repr=False)
    kind: str = "protocol"
    assignment: str = ""
    keep_paths: bool = False
    lawnmower: bool = False


def solver_options(settings: ExperimentSettings, planner: str) -> dict[str, Any]:
    """Solver options of a task: the settings' solver plus the heterogeneous planner mode."""
    opts = dict(settings.solver)
    if planner in ("spectral", "auto", "joint"):
        opts["heterogeneous"] = planner
    return opts


def planner_modes(team: str) -> tuple[str, ...]:
    """Planner modes run for a team: spectral (and joint refinement, ``auto``) for heterogeneous teams."""
    return ("spectral", "auto") if team == "heterogeneous" else ("spectral",)


def _in_polygon(x: float, y: float, ring: Sequence[Sequence[float]]) -> bool:
    """Even-odd rule point-in-polygon test."""
    inside = False
    n = len(ring)
    for i in range(n):
        (x1, y1), (x2, y2) = ring[i], ring[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def single_random_start(team: Mapping[str, Any], seed: int) -> list[float]:
    """The paper's "one random start for all" for a one-type team: a uniformly chosen start place.

    A place is a candidate point or a start region, each as likely; inside a region the point is uniform
    (rejection sampling in its bounding box). Seeded by ``(seed, 104729, 1)``.
    """
    import numpy as np

    rng = np.random.default_rng([seed, 104729, 1])
    places: list[Any] = [("point", p) for p in team.get("start_candidates", [])]
    places += [("region", r) for r in team.get("start_regions", [])]
    if not places:
        raise ValueError("the team has no start candidates or regions")
    kind, place = places[int(rng.integers(len(places)))]
    if kind == "point":
        return [float(place[0]), float(place[1])]
    xs = [v[0] for v in place]
    ys = [v[1] for v in place]
    for _ in range(10_000):
        x, y = float(rng.uniform(min(xs), max(xs))), float(rng.uniform(min(ys), max(ys)))
        if _in_polygon(x, y, place):
            return [x, y]
    return [float(np.mean(xs)), float(np.mean(ys))]


def protocol_tasks(
    suite: str,
    team: str,
    maps: Sequence[tuple[str, Mapping[str, Any]]],
    runs: int,
    settings: ExperimentSettings,
    methods: Sequence[str] = METHODS,
) -> list[Task]:
    """The protocol's tasks: every map x run x method x planner mode (objective ``ergodic``), and the comparisons.

    With ``settings.comparisons``, each map x run x planner mode also gets a ``multi_optimized`` task with
    objective ``detection`` (method :data:`~ergosar.experiments.settings.DETECTION_METHOD`) whose row is
    followed by the lawnmower sweep from its starts.

    Parameters
    ----------
    suite, team : str
        Suite and team names.
    maps : sequence of (name, problem dict)
        Each map's planning problem (without method, seed and options, which are set per task).
    runs : int
        Runs per map (seeds ``0 .. runs - 1``).
    settings : ExperimentSettings
        Solver options.
    methods : sequence of str
        Methods to compare.

    Notes
    -----
    With ``settings.own_single_random``, ``single_random`` of a one-type team is planned as method
    ``fixed`` at the start drawn by :func:`single_random_start` (uniform over all start places, regions
    included), independent of how the planner draws its own.
    """
    tasks = []
    for (mi, (name, doc)), run, method in itertools.product(enumerate(maps), range(runs), methods):
        for planner in planner_modes(team):
            problem = dict(doc)
            problem.update(method=method, seed=run, options=solver_options(settings, planner))
            if method == "single_random" and len(doc["team"]) == 1 and settings.own_single_random:
                start = single_random_start(doc["team"][0], run)
                problem.update(method="fixed", starts=[start] * int(doc["team"][0]["count"]))
            problem.setdefault("objective", "ergodic")
            tasks.append(Task(suite, team, mi, name, run, method, planner, problem, keep_paths=(mi == 0 and run == 0)))
    if settings.comparisons:
        for (mi, (name, doc)), run in itertools.product(enumerate(maps), range(runs)):
            for planner in planner_modes(team):
                problem = dict(doc)
                problem.update(
                    method="multi_optimized", objective="detection", seed=run, options=solver_options(settings, planner)
                )
                tasks.append(Task(suite, team, mi, name, run, DETECTION_METHOD, planner, problem, lawnmower=True))
    return tasks


def synthetic_maps(
    team: str, n_maps: int, settings: ExperimentSettings, *, candidates_only: bool = False
) -> list[tuple[str, dict[str, Any]]]:
    """The synthetic suite's problems (see :mod:`ergosar.experiments.synthetic`), as ``(name, problem dict)``."""
    from ergosar.experiments.synthetic import HETEROGENEOUS_TEAM, HOMOGENEOUS_TEAM, draw_map, synthetic_problem

    members = HOMOGENEOUS_TEAM if team == "homogeneous" else HETEROGENEOUS_TEAM
    out = []
    for i in range(n_maps):
        smap = draw_map(i, seed=settings.seed, type_names=[str(t["name"]) for t in members])
        spec = synthetic_problem(
            smap,
            members,
            horizon_steps=settings.horizon_steps,
            dt=settings.dt,
            n_coefficients=settings.n_coefficients,
            candidates_only=candidates_only,
        )
        out.append((f"gmm-{i:02d}", spec.model_dump(mode="json")))
    return out


def synthetic_tasks(team: str, n_maps: int, runs: int, settings: ExperimentSettings) -> list[Task]:
    """The synthetic suite's protocol tasks for a team."""
    return protocol_tasks("synthetic", team, synthetic_maps(team, n_maps, settings), runs, settings)


def exhaustive_tasks(n_maps: int, settings: ExperimentSettings) -> list[Task]:
    """Exhaustive enumeration on the homogeneous synthetic maps with candidate points only.

    Per map: ``multi_optimized`` (seed 0) and method ``fixed`` at every multiset of the candidates (each
    start region replaced by its centroid, so a map has 3 to 5 candidates; 3 robots give at most 35
    multisets), all with the same solver settings and seed 0.
    """
    tasks = []
    opts = solver_options(settings, "spectral")
    for mi, (name, doc) in enumerate(synthetic_maps("homogeneous", n_maps, settings, candidates_only=True)):
        team = doc["team"][0]
        cands = team["start_candidates"]
        p = dict(doc, method="multi_optimized", seed=0, options=opts)
        tasks.append(Task("synthetic", "homogeneous", mi, name, 0, "multi_optimized", "spectral", p, "exhaustive"))
        for combo in itertools.combinations_with_replacement(range(len(cands)), int(team["count"])):
            starts = [list(cands[c]) for c in combo]
            p = dict(doc, method="fixed", seed=0, options=opts, starts=starts)
            key = "+".join(f"c{c}" for c in combo)
            tasks.append(Task("synthetic", "homogeneous", mi, name, 0, "fixed", "spectral", p, "exhaustive", key))
    return tasks
