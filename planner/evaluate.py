"""Evaluation of a plan by detection: POS(t), expected time to first detection, coverage, per-robot figures.

Sensor model (documented in docs/planner.md): a robot of a type with a Gaussian sensor of standard
deviation ``sigma`` sees a disc of radius ``2 sigma`` around itself, and each sample (every ``dt`` seconds)
inside that disc detects a target with probability ``detection_prob``, independently; a point sensor sees
a disc of ``options.coverage_radius`` (default 2% of the domain diagonal) with probability 1; a camera half
its swath with the probability of its pixels on the target (:mod:`planner.sensors`).

Endurance: a robot detects only at its active samples (``Trajectory.active_steps``); after its type's
``endurance_s`` it has stopped and sees nothing.

Launch delays: a robot with ``Trajectory.launch_delay_s`` ``d`` takes off ``d`` seconds late, so its
sample ``k`` happens at time ``k dt + d``; before take-off it sees nothing, and samples falling after the
horizon are not counted (POS(t) is over the horizon of the mission start).

Targets: ``n_targets`` points drawn from the map (a cell by its mass, uniform inside it) with a fixed
``seed`` (default 0, *not* the problem's seed: every plan on one map is scored on the same targets, so
differences between plans are not noise of the draw). For each target the probability that its first
detection happens at each sample follows from the events (target inside a robot's disc) in time order;
averaging gives

- ``pos``: the probability of success POS(t), the share of targets detected by each time;
- ``time_to_detect_s``: the expected time to the first detection, undetected targets counted at the horizon;
- ``detected_25/50/100``: POS at 25%, 50% and 100% of the horizon.

``coverage`` is the share of the map's mass that some robot's disc has passed over by each time (a target
there could have been seen), on the map pooled to at most 128 cells per side.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.problem import Problem, build_problem
from planner.result import PlanResult, Trajectory
from planner.spec import ProblemSpec, with_altitudes

Array = NDArray[np.float64]


@dataclass
class RobotEvaluation:
    """Per-robot figures of a plan.

    Attributes
    ----------
    robot : int
        Index in the team (team order).
    type_name : str
    index : int
        Index within its type.
    path_length : float
        Length of the path (domain units).
    duration_s : float
        Time from the first to the last active sample (seconds): the horizon, or the type's endurance.
    mean_speed : float
        ``path_length / duration_s`` (domain units per second).
    end_to_start : float
        Distance from the last active position back to the start (domain units).
    detected_first : float
        Expected share of all targets whose first detection is by this robot.
    sensor_radius : float
        The evaluator's detection radius of its sensor (domain units).
    sensor_detection_prob : float
        Its detection probability per sample inside that radius.
    """

    robot: int
    type_name: str
    index: int
    path_length: float
    duration_s: float
    mean_speed: float
    end_to_start: float
    detected_first: float
    sensor_radius: float
    sensor_detection_prob: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "robot": self.robot,
            "type": self.type_name,
            "index": self.index,
            "path_length": round(self.path_length, 6),
            "duration_s": round(self.duration_s, 6),
            "mean_speed": round(self.mean_speed, 6),
            "end_to_start": round(self.end_to_start, 6),
            "detected_first": round(self.detected_first, 6),
            "sensor_radius": self.sensor_radius,
            "sensor_detection_prob": self.sensor_detection_prob,
        }


@dataclass
class Evaluation:
    """What a plan achieves on its map (see the module docstring).

    Attributes
    ----------
    times_s : (T,) array
        Seconds from the start.
    pos : (T,) array
        Probability of success POS(t): expected share of targets detected by each time (0..1,
        non-decreasing).
    coverage : (T,) array
        Share of the information mass some robot's disc has passed over by each time (0..1).
    time_to_detect_s : float
        Expected time to the first detection, undetected targets counted at the horizon (seconds).
    detection_prob : float
        ``pos`` at the horizon: the probability that a target is detected at all.
    n_targets : int
        Monte-Carlo targets drawn.
    seed : int
        Seed of the target draw.
    robots : list of RobotEvaluation
    """

    times_s: Array
    pos: Array
    coverage: Array
    time_to_detect_s: float
    detection_prob: float
    n_targets: int
    seed: int = 0
    robots: list[RobotEvaluation] = field(default_factory=list)

    @property
    def horizon_s(self) -> float:
        """The horizon (seconds)."""
        return float(self.times_s[-1]) if len(self.times_s) else 0.0

    def _at(self, curve: Array, fraction: float) -> float:
        i = int(round(fraction * (len(curve) - 1)))
        return float(curve[i])

    def coverage_at(self, fraction: float) -> float:
        """Coverage at ``fraction`` (0..1) of the horizon."""
        return self._at(self.coverage, fraction)

    def pos_at(self, fraction: float) -> float:
        """POS (share detected) at ``fraction`` (0..1) of the horizon."""
        return self._at(self.pos, fraction)

    @property
    def detected_25(self) -> float:
        """Share of targets detected by 25% of the horizon."""
        return self.pos_at(0.25)

    @property
    def detected_50(self) -> float:
        """Share of targets detected by half the horizon."""
        return self.pos_at(0.5)

    @property
    def detected_100(self) -> float:
        """Share of targets detected by the horizon."""
        return self.pos_at(1.0)

    def to_dict(self, max_points: int = 101) -> dict[str, object]:
        """A JSON-ready summary with the curves subsampled to at most ``max_points`` points."""
        n = len(self.times_s)
        idx = np.unique(np.linspace(0, n - 1, min(max_points, n)).round().astype(int))
        return {
            "times_s": np.round(self.times_s[idx], 6).tolist(),
            "pos": np.round(self.pos[idx], 6).tolist(),
            "coverage": np.round(self.coverage[idx], 6).tolist(),
            "detected_25": self.detected_25,
            "detected_50": self.detected_50,
            "detected_100": self.detected_100,
            "coverage_25": self.coverage_at(0.25),
            "coverage_50": self.coverage_at(0.5),
            "coverage_100": self.coverage_at(1.0),
            "time_to_detect_s": self.time_to_detect_s,
            "time_to_detect_fraction": self.time_to_detect_s / self.horizon_s if self.horizon_s > 0 else 0.0,
            "detection_prob": self.detection_prob,
            "horizon_s": self.horizon_s,
            "n_targets": self.n_targets,
            "seed": self.seed,
            "robots": [r.to_dict() for r in self.robots],
        }


def _coarse_grid(problem: Problem, max_side: int = 128) -> tuple[Array, Array]:
    """Cell centres ``(C, 2)`` and masses ``(C,)`` of the map, pooled to at most ``max_side`` per side."""
    g = problem.grid
    ny, nx = g.shape
    fy = max(1, -(-ny // max_side))
    fx = max(1, -(-nx // max_side))
    py, px = -(-ny // fy) * fy, -(-nx // fx) * fx
    padded = np.zeros((py, px))
    padded[:ny, :nx] = g
    pooled = padded.reshape(py // fy, fy, px // fx, fx).sum(axis=(1, 3))
    w, h = problem.basis.width, problem.basis.height
    xs = (np.arange(px // fx) + 0.5) * fx * (w / nx)
    ys = (np.arange(py // fy) + 0.5) * fy * (h / ny)
    X, Y = np.meshgrid(xs, ys)
    keep = pooled.ravel() > 0
    return np.stack([X.ravel(), Y.ravel()], axis=1)[keep], pooled.ravel()[keep]


def draw_targets(problem: Problem, n: int, seed: int = 0) -> Array:
    """``n`` targets ``(n, 2)`` drawn from the map: a cell by its mass, uniform inside the cell."""
    rng = np.random.default_rng([seed, 31337])
    g = problem.grid
    ny, nx = g.shape
    flat = g.ravel() / g.sum()
    pick = rng.choice(flat.size, size=n, p=flat)
    ty, tx = np.divmod(pick, nx)
    return np.stack(
        [(tx + rng.random(n)) * (problem.basis.width / nx), (ty + rng.random(n)) * (problem.basis.height / ny)],
        axis=1,
    )


def _shift(problem: Problem, tr: Trajectory) -> int:
    """A trajectory's launch delay in samples."""
    return max(0, int(round(float(tr.launch_delay_s) / problem.dt)))


def _coverage(problem: Problem, result: PlanResult, T: int) -> Array:
    cells, mass = _coarse_grid(problem)
    mass = mass / mass.sum()
    tree = cKDTree(cells)
    first = np.full(len(cells), np.inf)
    for tr in result.trajectories:
        t = problem.types[problem.robot_type[tr.robot]]
        shift = _shift(problem, tr)
        for t_idx, cl in enumerate(tree.query_ball_point(tr.active_positions, t.radius), start=shift):
            if cl and t_idx < T:
                np.minimum.at(first, np.asarray(cl), t_idx)
    fin = np.isfinite(first)
    if not fin.any():
        return np.zeros(T)
    hist = np.bincount(first[fin].astype(np.int64), weights=mass[fin], minlength=T)[:T]
    out: Array = np.minimum(np.cumsum(hist), 1.0)
    return out


@dataclass
class DetectionLaw:
    """First-detection figures of a plan on weighted points (:func:`first_detection`).

    Attributes
    ----------
    pos : (T,) array
        Weighted share of the points detected by each sample (0..1, non-decreasing).
    time_to_detect_s : float
        Expected time to the first detection, undetected weight counted at the horizon (seconds).
    detection_prob : float
        Weighted share detected by the horizon.
    first_by_robot : (n_robots,) array
        Weighted share whose first detection is by each robot (team order).
    """

    pos: Array
    time_to_detect_s: float
    detection_prob: float
    first_by_robot: Array


def first_detection(problem: Problem, result: PlanResult, points: Array, weights: Array) -> DetectionLaw:
    """The evaluator's detection law on ``points`` ``(n, 2)`` weighted by ``weights`` ``(n,)`` (summing to 1).

    A point inside a robot's disc (its type's ``radius``) at an active sample is detected there with the
    type's ``detection_prob``, independently of every other sample; launch delays shift a robot's samples
    and samples after the horizon do not count (the module docstring). :func:`evaluate_plan` calls it with
    random targets of equal weight, :func:`planner.exact.grid_detection` with the map's cells and masses.
    """
    T = problem.horizon_steps
    times = np.arange(T, dtype=np.float64) * problem.dt
    horizon = float(times[-1]) if T else 0.0
    ttree = cKDTree(points)
    ev_target: list[Array] = []
    ev_time: list[Array] = []
    ev_prob: list[Array] = []
    ev_robot: list[Array] = []
    for tr in result.trajectories:
        t = problem.types[problem.robot_type[tr.robot]]
        shift = _shift(problem, tr)
        active = tr.active_positions[: max(0, T - shift)]
        thits = ttree.query_ball_point(active, t.radius) if len(active) else []
        lens = np.fromiter((len(h) for h in thits), dtype=np.int64, count=len(thits))
        total = int(lens.sum())
        if total:
            ev_target.append(np.concatenate([np.asarray(h, dtype=np.int64) for h in thits if h]))
            ev_time.append(np.repeat(np.arange(len(thits)) + shift, lens))
            ev_prob.append(np.full(total, t.detection_prob))
            ev_robot.append(np.full(total, tr.robot, dtype=np.int64))
    n_robots = len(result.trajectories)
    if not ev_target:
        return DetectionLaw(np.zeros(T), horizon, 0.0, np.zeros(n_robots))
    tg = np.concatenate(ev_target)
    tt = np.concatenate(ev_time)
    tp = np.concatenate(ev_prob)
    tr_ = np.concatenate(ev_robot)
    order = np.lexsort((tr_, tt, tg))
    tg, tt, tp, tr_ = tg[order], tt[order], tp[order], tr_[order]
    log_miss = np.log1p(-np.minimum(tp, 1 - 1e-15))
    csum = np.cumsum(log_miss)
    starts = np.r_[0, np.flatnonzero(np.diff(tg)) + 1]
    group_base = np.repeat(np.r_[0.0, csum][starts], np.diff(np.r_[starts, len(tg)]))
    before = np.r_[0.0, csum[:-1]] - group_base  # log P(no detection before this event), same point
    p_here = np.exp(before) * tp * weights[tg]
    pos = np.minimum(np.cumsum(np.bincount(tt, weights=p_here, minlength=T)[:T]), 1.0)
    e_time = float(p_here @ times[tt])
    detection = float(p_here.sum())
    expected = e_time + (float(np.sum(weights)) - detection) * horizon
    first: Array = np.bincount(tr_, weights=p_here, minlength=n_robots).astype(np.float64)
    return DetectionLaw(pos, expected, detection, first)


def evaluate_plan(
    problem: Problem | ProblemSpec, result: PlanResult, n_targets: int = 10_000, seed: int = 0
) -> Evaluation:
    """POS(t), expected time to first detection, coverage and per-robot figures of a plan.

    Parameters
    ----------
    problem : Problem or ProblemSpec
        The problem the plan was made for (its map, team and horizon); a spec's camera altitude ranges
        are read at the altitudes the plan chose (``result.sensor_altitudes_m``).
    result : PlanResult
        The plan (any method, or a baseline).
    n_targets : int
        Monte-Carlo targets drawn from the map.
    seed : int
        Seed of the draw (the same for every plan by default, see the module docstring).
    """
    if isinstance(problem, ProblemSpec):
        problem = build_problem(with_altitudes(problem, result.sensor_altitudes_m))
    T = problem.horizon_steps
    times = np.arange(T, dtype=np.float64) * problem.dt
    horizon = float(times[-1])
    if not result.trajectories:
        return Evaluation(times, np.zeros(T), np.zeros(T), horizon, 0.0, 0, seed)
    targets = draw_targets(problem, n_targets, seed)
    law = first_detection(problem, result, targets, np.full(n_targets, 1.0 / n_targets))
    pos, expected, detection, p_first_by_robot = law.pos, law.time_to_detect_s, law.detection_prob, law.first_by_robot
    robots = []
    for tr in result.trajectories:
        t = problem.types[problem.robot_type[tr.robot]]
        xy = tr.active_positions
        length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
        duration = float(times[len(xy) - 1])
        robots.append(
            RobotEvaluation(
                tr.robot,
                tr.type_name,
                tr.index,
                length,
                duration,
                length / duration if duration > 0 else 0.0,
                float(np.linalg.norm(xy[-1] - xy[0])),
                float(p_first_by_robot[tr.robot]),
                float(t.radius),
                float(t.detection_prob),
            )
        )
    return Evaluation(times, pos, _coverage(problem, result, T), expected, detection, n_targets, seed, robots)
