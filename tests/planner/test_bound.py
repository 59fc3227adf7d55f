"""The capacity bound's companions: the detection model's horizon term and the initial paths that see new ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import DetectionModel, ProblemSpec, SensorKernel, build_problem, evaluate_plan
from planner.bound import capacity_bound
from planner.checks import make_result
from planner.initial_paths import coverage_paths
from planner.lawnmower import lane_paths
from planner.problem import Problem

from .conftest import hetero_problem, small_problem


def _survival_at_horizon(model: DetectionModel, samples: list[tuple[int, np.ndarray]], factor: int) -> float:
    """The share undetected after every sample, by brute force over every cell (dropped cells count undetected)."""
    ny, nx = model.ny, model.nx
    cx, cy = np.meshgrid((np.arange(nx) + 0.5) * model.hx, (np.arange(ny) + 0.5) * model.hy)
    lam = np.zeros((ny, nx))
    edge = math.exp(-0.5 * 3.2**2)
    for ti, pos in samples:
        k = model.kernels[ti]
        stride = max(1, k.stride // factor)
        for r in range(pos.shape[0]):
            for t in range(0, pos.shape[1], stride):
                e = np.exp(-0.5 * ((cx - pos[r, t, 0]) ** 2 + (cy - pos[r, t, 1]) ** 2) / k.sigma**2)
                lam += np.where(e > edge, factor * stride * k.hazard * (e - edge) / (1 - edge), 0.0)
    index = model.index.reshape(ny + 2 * model.pad_y, -1)[
        model.pad_y : model.pad_y + ny, model.pad_x : model.pad_x + nx
    ]
    mass = np.r_[model.mass, 0.0][index.ravel()]
    return float(mass @ np.exp(-lam.ravel()) + model.dropped_mass)


def test_the_horizon_weight_blends_in_the_share_undetected_at_the_horizon_with_an_exact_gradient() -> None:
    rng = np.random.default_rng(3)
    grid = rng.random((12, 16)) ** 3
    kernels = [SensorKernel.matched(0.08, 0.6, 0.02)]
    pos = 0.5 + np.cumsum(rng.normal(0.0, 0.015, (2, 16, 2)), axis=1)
    samples = [(0, pos)]
    plain = DetectionModel(grid, 1.0, 0.8, kernels, horizon_weight=0.0)
    j, _ = plain.value_and_grad(samples, 15)
    end = DetectionModel(grid, 1.0, 0.8, kernels, horizon_weight=1.0)
    s_end, _ = end.value_and_grad(samples, 15)
    assert s_end == pytest.approx(_survival_at_horizon(end, samples, 1), rel=1e-10)
    assert s_end < j  # the survival only falls with time
    blend = DetectionModel(grid, 1.0, 0.8, kernels, horizon_weight=0.4)
    value, grads = blend.value_and_grad(samples, 15)
    assert value == pytest.approx(0.6 * j + 0.4 * s_end, rel=1e-12)
    eps = 1e-6
    for idx in [(0, 3, 0), (1, 7, 1), (0, 14, 1), (1, 0, 0)]:
        up, down = pos.copy(), pos.copy()
        up[idx] += eps
        down[idx] -= eps
        fd = (blend.value_and_grad([(0, up)], 15)[0] - blend.value_and_grad([(0, down)], 15)[0]) / (2 * eps)
        assert grads[0][idx] == pytest.approx(fd, rel=1e-4, abs=1e-9)


def _pos_at_horizon(problem: Problem, paths: list[np.ndarray], starts: np.ndarray) -> float:
    refs: list[dict[str, object]] = [{"kind": "fixed"} for _ in paths]
    res = make_result(problem, method="fixed", planner="joint", positions=paths, starts=starts, refs=refs, how="")
    return float(evaluate_plan(problem, res).detected_100)


def test_lanes_on_a_flat_map_see_new_ground_at_nearly_every_sample() -> None:
    doc = small_problem(information_map={"grid": [[1.0] * 24] * 24}, horizon_steps=100)
    doc["team"][0]["sensor"] = {"model": "gaussian", "sigma": 0.02, "detection_prob": 0.7}
    problem = build_problem(ProblemSpec.model_validate(doc))
    starts = np.array([[0.05, 0.3], [0.95, 0.7]])
    paths = lane_paths(problem, [0, 1], starts)
    for p, s in zip(paths, starts, strict=True):
        np.testing.assert_allclose(p[0], s)
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= 0.02 * (1 + 1e-9)
    assert _pos_at_horizon(problem, paths, starts) >= 0.95 * capacity_bound(problem)[-1]


def test_coverage_paths_find_the_dense_ground_and_keep_to_new_ground() -> None:
    doc = hetero_problem(horizon_steps=100)
    grid = np.ones((40, 40))
    grid[28:31, 6:9] = 300.0  # two dense blocks on a uniform background
    grid[8:11, 30:33] = 300.0
    doc["information_map"] = {"grid": grid.tolist()}
    problem = build_problem(ProblemSpec.model_validate(doc))
    starts = np.array([[0.05, 0.05], [0.45, 0.05], [0.65, 0.05]])
    paths = coverage_paths(problem, [0, 1, 2], starts)
    for r, (p, s) in enumerate(zip(paths, starts, strict=True)):
        t = problem.types[problem.robot_type[r]]
        assert p.shape == (100, 2)
        np.testing.assert_allclose(p[0], s)
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= t.step * (1 + 1e-6)
    pos = _pos_at_horizon(problem, paths, starts)
    assert pos >= 0.85 * capacity_bound(problem)[-1]
