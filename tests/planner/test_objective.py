"""Objective terms: NUFFT against direct sums, the detection model against a brute-force count, gradients."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from planner import (
    INITIAL_PATHS,
    OBJECTIVES,
    Basis,
    BoundaryTerm,
    DetectionModel,
    DetectionTerm,
    ErgodicTerm,
    Level,
    Objective,
    PrefixErgodicTerm,
    ProblemSpec,
    SensorKernel,
    build_problem,
)
from planner.basis import DirectPoints, NufftPoints, choose_method
from planner.detection import WINDOW
from planner.motion import DiffDrive, Integrator
from planner.objective import OBJECTIVE_KINDS, BlockLayout, problem_objective
from planner.trajectory import Block, Program

from .conftest import hetero_problem


@pytest.mark.parametrize("k", [5, 12, 40, 100])
def test_nufft_sums_and_gradients_match_direct_sums(k: int) -> None:
    basis = Basis.make(3.0, 2.0, k)
    rng = np.random.default_rng(0)
    xy = rng.uniform(-2.0, 5.0, (700, 2))  # unfolded points outside the domain too
    w = rng.random(700)
    d, n = DirectPoints(basis, xy), NufftPoints(basis, xy)
    cd, cn = d.coefficients(w), n.coefficients(w)
    assert np.max(np.abs(cn - cd)) <= 1e-5 * np.max(np.abs(cd))
    adj = rng.normal(size=(k, k))
    gd, gn = d.gradient(adj), n.gradient(adj)
    assert gd.shape == gn.shape == (2, 700)
    assert np.max(np.abs(gn - gd)) <= 1e-5 * np.max(np.abs(gd))


def test_direct_gradient_is_the_derivative_of_the_sums() -> None:
    basis = Basis.make(1.0, 1.5, 7)
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 1, (30, 2))
    adj = rng.normal(size=(7, 7))
    g = DirectPoints(basis, xy).gradient(adj)
    eps = 1e-6
    for p in (0, 7, 29):
        for axis in (0, 1):
            a, b = xy.copy(), xy.copy()
            a[p, axis] += eps
            b[p, axis] -= eps
            fd = (
                np.sum(adj * DirectPoints(basis, a).coefficients())
                - np.sum(adj * DirectPoints(basis, b).coefficients())
            ) / (2 * eps)
            assert g[axis, p] == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_the_cost_model_keeps_direct_sums_for_small_bases_and_the_nufft_for_large_ones() -> None:
    assert choose_method(10, 4000) == "direct"
    assert choose_method(6, 500) == "direct"
    assert choose_method(64, 14_400) == "nufft"
    assert choose_method(128, 2000) == "nufft"


def _level(blocks: list[tuple[int, str, int]], steps: int, factor: int = 1) -> Level:
    """A level of blocks ``(type, motion model name, robots)`` (models of step 0.02, curvature 10)."""
    models = {"integrator": Integrator(0.02), "diff_drive": DiffDrive(0.02, 10.0)}
    return Level(factor, steps, steps * factor + 1, tuple(BlockLayout(t, models[m], n) for t, m, n in blocks))


def _fd(term: Any, level: Level, positions: list[np.ndarray], picks: int = 12, eps: float = 1e-6) -> None:
    _, grads = term.value_and_grad(level, positions)
    rng = np.random.default_rng(2)
    for _ in range(picks):
        b = int(rng.integers(len(positions)))
        idx = tuple(int(rng.integers(s)) for s in positions[b].shape)
        up = [p.copy() for p in positions]
        dn = [p.copy() for p in positions]
        up[b][idx] += eps
        dn[b][idx] -= eps
        fd = (term.value_and_grad(level, up)[0] - term.value_and_grad(level, dn)[0]) / (2 * eps)
        assert grads[b][idx] == pytest.approx(fd, rel=1e-4, abs=1e-8), (b, idx)


def _walk(n: int, s: int, step: float, start: tuple[float, float], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(0, step, (2, n, s)), axis=2) + np.array(start)[:, None, None]
    return np.clip(pos, 0.01, 0.99)


@pytest.mark.parametrize("method", ["direct", "nufft"])
def test_ergodic_and_prefix_terms_have_exact_gradients(method: str) -> None:
    basis = Basis.make(1.0, 1.0, 8)
    rng = np.random.default_rng(3)
    phi = basis.map_coefficients(rng.random((20, 20)))
    weights = {0: basis.footprint_filter(0.05, 0.8) / 2.8, 1: basis.footprint_filter(None) / 2.8}
    level = _level([(0, "integrator", 2), (1, "diff_drive", 1)], 39)
    positions = [_walk(2, 40, 0.02, (0.3, 0.4), 4), _walk(1, 40, 0.02, (0.6, 0.5), 5)]
    _fd(ErgodicTerm(basis, phi, weights, method), level, positions)
    _fd(PrefixErgodicTerm(basis, phi, weights, method=method), level, positions)


def test_prefix_term_is_the_mean_of_the_prefix_metrics() -> None:
    basis = Basis.make(1.0, 1.0, 6)
    phi = basis.map_coefficients(np.random.default_rng(4).random((16, 16)))
    weights = {0: np.full((6, 6), 0.5)}
    pos = _walk(2, 64, 0.02, (0.5, 0.5), 6)
    prefix = PrefixErgodicTerm(basis, phi, weights, fractions=(0.25, 1.0))
    erg = ErgodicTerm(basis, phi, weights)
    whole = erg.value_and_grad(_level([(0, "integrator", 2)], 63), [pos])[0]
    first = erg.value_and_grad(_level([(0, "integrator", 2)], 15), [pos[:, :, :16]])[0]
    got = prefix.value_and_grad(_level([(0, "integrator", 2)], 63), [pos])[0]
    assert got == pytest.approx(0.5 * (whole + first), rel=1e-12)


def test_matched_kernel_sweeps_as_wide_as_the_evaluator() -> None:
    point = SensorKernel.matched(0.028, 1.0, 0.005)
    assert point.sigma / point.radius == pytest.approx(0.62, abs=0.01)
    assert point.pass_hazard == pytest.approx(2.77)
    assert point.stride == 4  # samples 0.02 apart against s = 0.0175
    weak = SensorKernel.matched(10.0, 0.05, 8.0)  # centre hazard 2.5 x 0.051 = 0.13: below the cap
    assert weak.pass_hazard == pytest.approx(-(20.0 / 8.0) * math.log1p(-0.05), rel=1e-9)
    # the model's pass detects over the same width as the evaluator's pass (integral of P over the offset)
    for k in (point, weak, SensorKernel.matched(50.0, 0.6, 16.0)):
        y = np.linspace(-WINDOW * k.sigma, WINDOW * k.sigma, 4001)
        model = 1 - np.exp(
            -k.pass_hazard
            * (np.exp(-0.5 * (y / k.sigma) ** 2) - math.exp(-0.5 * WINDOW**2))
            / (1 - math.exp(-0.5 * WINDOW**2))
        )
        chord = 2 * np.sqrt(np.maximum(k.radius**2 - y**2, 0)) / k.step
        evaluator = np.where(chord > 0, 1 - (1 - k.detection_prob) ** chord if k.detection_prob < 1 else 1.0, 0.0)
        dy = y[1] - y[0]
        assert np.sum(model) * dy == pytest.approx(np.sum(evaluator) * dy, rel=0.01)


def _brute_force_j(model: DetectionModel, samples: list[tuple[int, np.ndarray]], m: int, factor: int) -> float:
    """J by accumulating every kept sample's hazard on every cell, time by time (no events, no sorting)."""
    ny, nx = model.ny, model.nx
    cx = (np.arange(nx) + 0.5) * model.hx
    cy = (np.arange(ny) + 0.5) * model.hy
    CX, CY = np.meshgrid(cx, cy)
    lam_t = np.zeros((m + 1, ny, nx))
    edge = math.exp(-0.5 * WINDOW**2)
    for ti, pos in samples:
        k = model.kernels[ti]
        stride = max(1, k.stride // factor)
        for r in range(pos.shape[0]):
            for t in range(0, pos.shape[1], stride):
                r2 = (CX - pos[r, t, 0]) ** 2 + (CY - pos[r, t, 1]) ** 2
                e = np.exp(-0.5 * r2 / k.sigma**2)
                lam_t[t] += np.where(e > edge, factor * stride * k.hazard * (e - edge) / (1 - edge), 0.0)
    surv = np.exp(-np.cumsum(lam_t, axis=0))[:m]  # survival after samples 0..t, t = 0..m-1
    index = model.index.reshape(ny + 2 * model.pad_y, -1)[
        model.pad_y : model.pad_y + ny, model.pad_x : model.pad_x + nx
    ]
    full = np.r_[model.mass, 0.0][index.ravel()]  # dropped cells hold no mass in the model
    return float((surv.reshape(m, -1) @ full).sum() / m + model.dropped_mass)


@pytest.mark.parametrize("factor", [1, 2])
def test_detection_model_matches_a_brute_force_count_and_its_gradient_is_exact(factor: int) -> None:
    rng = np.random.default_rng(7)
    grid = rng.random((30, 40)) ** 3
    kernels = [SensorKernel.matched(0.06, 1.0, 0.01), SensorKernel.matched(0.12, 0.6, 0.02)]
    model = DetectionModel(grid, 1.0, 0.8, kernels, horizon_weight=0.0)
    s = 31
    a = np.moveaxis(_walk(2, s, 0.01 * factor, (0.4, 0.4), 8), 0, -1)
    b = np.moveaxis(_walk(1, s, 0.02 * factor, (0.6, 0.3), 9), 0, -1)
    samples = [(0, a), (1, b)]
    value, grads = model.value_and_grad(samples, s - 1, factor)
    assert value == pytest.approx(_brute_force_j(model, samples, s - 1, factor), rel=1e-10)
    assert 0 < value < 1
    term = DetectionTerm(model)
    level = _level([(0, "integrator", 2), (1, "integrator", 1)], s - 1, factor)
    _fd(term, level, [np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)], picks=20)


def test_robots_that_see_nothing_leave_every_target_undetected() -> None:
    grid = np.zeros((10, 10))
    grid[9, 9] = 1.0
    model = DetectionModel(grid, 1.0, 1.0, [SensorKernel.matched(0.05, 1.0, 0.01)])
    parked = np.full((1, 20, 2), 0.05)
    value, grads = model.value_and_grad([(0, parked)], 19)
    assert value == pytest.approx(1.0)
    assert not np.any(grads[0])


@dataclass
class PullTerm:
    """A stand-in for a later term (return to start, no-go zone): pull the last sample towards a point."""

    point: np.ndarray
    name: str = "pull"
    constraint: bool = False

    def value_and_grad(self, level: Level, positions: list[np.ndarray]) -> tuple[float, list[np.ndarray]]:
        value = 0.0
        grads = []
        for pos in positions:
            d = pos[:, :, -1] - self.point[:, None]
            value += float(np.sum(d * d))
            g = np.zeros_like(pos)
            g[:, :, -1] = 2 * d
            grads.append(g)
        return value, grads


def test_a_new_term_composes_with_the_rest_without_touching_the_runner() -> None:
    basis = Basis.make(1.0, 1.0, 6)
    phi = basis.map_coefficients(np.random.default_rng(10).random((12, 12)))
    target = np.array([0.2, 0.8])
    obj = Objective(
        [
            (1.0, ErgodicTerm(basis, phi, {0: np.full((6, 6), 0.5)})),
            (5.0, PullTerm(target)),
            (1.0, BoundaryTerm(1.0, 1.0)),
        ]
    )
    blocks = [Block(0, DiffDrive(0.02, 10.0), np.array([[0.5, 0.5], [0.6, 0.4]]), [None, None])]
    prog = Program(blocks, [], 60, 1, obj, 1.0, 1.0)
    x0 = np.random.default_rng(11).normal(0, 0.3, prog.size)
    _, g = prog(x0)
    eps = 1e-6
    for i in np.random.default_rng(12).choice(prog.size, 10, replace=False):
        e = np.zeros_like(x0)
        e[i] = eps
        assert g[i] == pytest.approx((prog(x0 + e)[0] - prog(x0 - e)[0]) / (2 * eps), rel=1e-4, abs=1e-8)
    res = prog.optimize(x0, 200)
    end = prog.rollout(res.x)[0][:, :, -1]
    assert np.all(np.linalg.norm(end - target[:, None], axis=0) < 0.05)
    assert set(res.parts) == {"ergodic", "pull", "boundary"}
    # the constraint term is left out of the score plans are compared by
    assert res.score == pytest.approx(res.parts["ergodic"] + 5.0 * res.parts["pull"])


def test_every_objective_has_one_policy_record() -> None:
    assert tuple(OBJECTIVE_KINDS) == OBJECTIVES
    for name, kind in OBJECTIVE_KINDS.items():
        assert kind.name == name and kind.preferred_initial_path in INITIAL_PATHS and kind.screen_iterations >= 1
    assert [k.allows_spectral for k in OBJECTIVE_KINDS.values()] == [True, False]
    problem = build_problem(ProblemSpec.model_validate(hetero_problem(objective="detection")))
    assert [t.name for _, t in problem_objective(problem).terms] == ["detection", "ergodic", "boundary"]
    assert [t.name for _, t in problem_objective(problem, constraints=False).terms] == ["detection", "ergodic"]
