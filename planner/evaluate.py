"""Evaluation of a plan beyond the ergodic metric: coverage over time and expected time to detect.

Sensor model used here (documented in the README): a robot of a type with a Gaussian sensor of
standard deviation ``sigma`` sees a disc of radius ``2 sigma`` around itself, and each sample (every
``dt`` seconds) inside that disc detects a target with probability ``detection_prob``; a point sensor
sees a disc of ``options.coverage_radius`` (default 2% of the domain diagonal) with probability 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.problem import Problem, build_problem
from planner.result import PlanResult
from planner.spec import ProblemSpec

Array = NDArray[np.float64]


@dataclass
class Evaluation:
    """What a plan achieves on its map.

    Attributes
    ----------
    times_s : (T,) array
        Seconds from the start.
    coverage : (T,) array
        Share of the information mass seen by some robot by each time (0..1, non-decreasing).
    time_to_detect_s : float
        Expected time to the first detection of a target drawn from the map, with undetected targets
        counted at the horizon (seconds).
    detection_prob : float
        Probability that such a target is detected within the horizon.
    n_targets : int
        Monte-Carlo targets drawn (seeded by the problem's seed).
    """

    times_s: Array
    coverage: Array
    time_to_detect_s: float
    detection_prob: float
    n_targets: int

    def coverage_at(self, fraction: float) -> float:
        """Coverage at ``fraction`` (0..1) of the horizon."""
        i = int(round(fraction * (len(self.coverage) - 1)))
        return float(self.coverage[i])

    def to_dict(self, max_points: int = 101) -> dict[str, object]:
        """A JSON-ready summary with the coverage curve subsampled to at most ``max_points`` points."""
        idx = np.unique(np.linspace(0, len(self.times_s) - 1, min(max_points, len(self.times_s))).round().astype(int))
        return {
            "times_s": np.round(self.times_s[idx], 6).tolist(),
            "coverage": np.round(self.coverage[idx], 6).tolist(),
            "coverage_25": self.coverage_at(0.25),
            "coverage_50": self.coverage_at(0.5),
            "coverage_100": self.coverage_at(1.0),
            "time_to_detect_s": self.time_to_detect_s,
            "detection_prob": self.detection_prob,
            "n_targets": self.n_targets,
        }


def _sensor(problem: Problem, ti: int) -> tuple[float, float]:
    t = problem.types[ti]
    if t.sigma is not None:
        return 2.0 * t.sigma, t.detection_prob
    r = problem.spec.options.coverage_radius
    if r is None:
        r = 0.02 * float(np.hypot(problem.basis.width, problem.basis.height))
    return float(r), 1.0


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


def evaluate_plan(problem: Problem | ProblemSpec, result: PlanResult, n_targets: int = 2000) -> Evaluation:
    """Coverage of the information mass over time and expected time to detect (see module docstring)."""
    if isinstance(problem, ProblemSpec):
        problem = build_problem(problem)
    T = problem.horizon_steps
    times = np.arange(T, dtype=np.float64) * problem.dt
    if not result.trajectories:
        return Evaluation(times, np.zeros(T), float(times[-1]), 0.0, 0)
    cells, mass = _coarse_grid(problem)
    mass = mass / mass.sum()
    tree = cKDTree(cells)
    first = np.full(len(cells), np.inf)
    rng = np.random.default_rng([problem.seed, 31337])
    # targets drawn from the map: a cell by mass, uniform inside it
    g = problem.grid
    ny, nx = g.shape
    flat = g.ravel() / g.sum()
    pick = rng.choice(flat.size, size=n_targets, p=flat)
    ty, tx = np.divmod(pick, nx)
    targets = np.stack(
        [
            (tx + rng.random(n_targets)) * (problem.basis.width / nx),
            (ty + rng.random(n_targets)) * (problem.basis.height / ny),
        ],
        axis=1,
    )
    ttree = cKDTree(targets)
    ev_target: list[Array] = []
    ev_time: list[Array] = []
    ev_prob: list[Array] = []
    for tr in result.trajectories:
        ti = problem.robot_type[tr.robot]
        radius, pd = _sensor(problem, ti)
        xy = tr.positions
        hits = tree.query_ball_point(xy, radius)
        for t_idx, cl in enumerate(hits):
            if cl:
                idx = np.asarray(cl)
                np.minimum.at(first, idx, t_idx)
        thits = ttree.query_ball_point(xy, radius)
        lens = np.fromiter((len(h) for h in thits), dtype=np.int64, count=len(thits))
        if lens.sum():
            ev_target.append(np.concatenate([np.asarray(h, dtype=np.int64) for h in thits if h]))
            ev_time.append(np.repeat(np.arange(len(thits)), lens))
            ev_prob.append(np.full(int(lens.sum()), pd))
    order_t = np.arange(T)
    covered = np.array([0.0])
    if np.isfinite(first).any():
        fin = np.isfinite(first)
        hist = np.bincount(first[fin].astype(np.int64), weights=mass[fin], minlength=T)[:T]
        covered = np.cumsum(hist)
    coverage = np.minimum(covered if covered.size == T else np.zeros(T), 1.0)
    horizon = float(times[-1])
    if not ev_target:
        return Evaluation(times, coverage, horizon, 0.0, n_targets)
    tg = np.concatenate(ev_target)
    tt = np.concatenate(ev_time)
    tp = np.concatenate(ev_prob)
    order = np.lexsort((tt, tg))
    tg, tt, tp = tg[order], tt[order], tp[order]
    log_miss = np.log1p(-np.minimum(tp, 1 - 1e-12))
    csum = np.cumsum(log_miss)
    starts = np.r_[0, np.flatnonzero(np.diff(tg)) + 1]
    group_base = np.repeat(np.r_[0.0, csum][starts], np.diff(np.r_[starts, len(tg)]))
    before = np.r_[0.0, csum[:-1]] - group_base  # log P(no detection before this event), same target
    p_here = np.exp(before) * tp
    e_time = np.bincount(tg, weights=p_here * times[order_t[tt]], minlength=n_targets)
    p_det = np.bincount(tg, weights=p_here, minlength=n_targets)
    expected = float(np.mean(e_time + (1 - p_det) * horizon))
    return Evaluation(times, coverage, expected, float(np.mean(p_det)), n_targets)
