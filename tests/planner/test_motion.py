"""Motion models: the registry, its agreement with the problem file, and every model against the protocol.

Each registered model is checked the same way: bounds held by its rollout for any controls, the adjoint
against finite differences, refinement to a finer level, controls recovered from positions, the path
follower and the bound check of finished paths. A new model needs only an entry in :data:`EXAMPLES`.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest
from pydantic import ValidationError

import planner
from planner.errors import InvalidProblemError
from planner.motion import MOTION_MODELS, MOTION_NAMES, MotionModel, get_motion, motion_of
from planner.spec import AgentType, Motion, ProblemSpec

from .conftest import small_problem

EXAMPLES: dict[str, dict[str, Any]] = {
    "integrator": {"model": "integrator", "max_speed": 2.0},
    "diff_drive": {"model": "diff_drive", "max_speed": 2.0, "max_curvature": 0.5},
}
"""A valid problem-file ``motion`` entry of every registered model (domain units of metres, dt 0.5 s)."""
DT = 0.5


def model(name: str) -> MotionModel:
    entry = AgentType.model_validate({"name": "r", "count": 1, "motion": EXAMPLES[name]}).motion
    return motion_of(entry, DT)


def test_the_registry_lists_the_models_by_their_names() -> None:
    assert MOTION_NAMES == ("integrator", "diff_drive")
    assert set(EXAMPLES) == set(MOTION_MODELS)
    for name, cls in MOTION_MODELS.items():
        assert cls.name == name and get_motion(name) is cls
        assert get_args(cls.spec.model_fields["model"].annotation) == (name,)


def test_the_problem_files_motion_union_is_the_registry() -> None:
    union = get_args(Motion)[0]
    assert get_args(union) == tuple(cls.spec for cls in MOTION_MODELS.values())
    for name in MOTION_NAMES:
        entry = AgentType.model_validate({"name": "r", "count": 1, "motion": EXAMPLES[name]}).motion
        assert type(entry) is MOTION_MODELS[name].spec
        assert isinstance(motion_of(entry, DT), MOTION_MODELS[name])


def test_an_unknown_model_is_refused_naming_the_known_ones() -> None:
    with pytest.raises(InvalidProblemError, match="'fixed_wing'.*integrator, diff_drive"):
        get_motion("fixed_wing")
    doc = small_problem()
    doc["team"][0]["motion"] = {"model": "fixed_wing", "max_speed": 1.0}
    with pytest.raises(ValidationError, match="'integrator', 'diff_drive'"):
        ProblemSpec.model_validate(doc)


def test_no_planner_module_outside_the_motion_package_names_a_model() -> None:
    root = Path(planner.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.parent.name == "motion":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in MOTION_NAMES:
                found.append(f"{path.relative_to(root)}:{node.lineno}: {node.value!r}")
    assert not found, found


def test_no_module_outside_the_motion_package_compares_model_names() -> None:
    """Across every layer (geo, service, the application too), no comparison, membership test or dict key
    spells a model's name: they ask the registry (``get_motion(name).ground``, ``MOTION_NAMES``)."""
    root = Path(planner.__file__).parent.parent
    found = []
    for package in ("planner", "geo", "service", "ergosar"):
        for path in sorted((root / package).rglob("*.py")):
            if path.parent.name == "motion" and path.parent.parent.name == "planner":
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                consts: list[ast.expr] = []
                if isinstance(node, ast.Compare):
                    consts = [node.left, *node.comparators]
                elif isinstance(node, ast.Dict):
                    consts = [k for k in node.keys if k is not None]
                for c in consts:
                    if isinstance(c, ast.Constant) and c.value in MOTION_NAMES:
                        found.append(f"{path.relative_to(root)}:{c.lineno}: {c.value!r}")
    assert not found, found


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_the_model_is_built_from_its_entry(name: str) -> None:
    m = model(name)
    assert m.step == pytest.approx(EXAMPLES[name]["max_speed"] * DT)
    assert m.needs_boundary == (not m.folds)
    assert m.turn_margin >= 0
    assert m.param_width(7) == int(np.prod(m.param_shape(1, 7)))


def _controls(m: MotionModel, n: int, steps: int, seed: int, scale: float = 2.0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, scale, m.param_shape(n, steps))


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_any_controls_keep_the_bounds(name: str) -> None:
    m = model(name)
    starts = np.array([[10.0, 10.0], [20.0, 5.0], [3.0, 30.0]])
    pos, _ = m.rollout(_controls(m, 3, 50, 0, scale=3.0), m.step, starts)
    assert pos.shape == (2, 3, 51)
    np.testing.assert_array_equal(pos[:, :, 0], starts.T)
    for robot in range(3):
        assert m.violations(pos[:, robot, :].T, 1e-12) == []


def test_a_diff_drive_that_barely_moves_while_turning_at_its_bound_passes_the_check() -> None:
    m = model("diff_drive")
    steps = 400
    params = np.zeros(m.param_shape(1, steps))
    params[0, 1 : 1 + steps] = -18.0  # speed ~ 1.5e-8 of the top one: nearly stopped
    params[0, 1 + steps :] = 40.0  # tanh(b) = 1: every step turns at the curvature bound
    params[0, 1 + steps // 2 : 1 + steps] = -16.0  # the second half a little faster, still barely moving
    pos, _ = m.rollout(params, m.step, np.array([[123.456, 78.9]]))
    assert m.violations(pos[:, 0, :].T, 1e-12) == []
    xy = pos[:, 0, :].T.copy()
    xy[200:] = xy[200] + (xy[200:] - xy[200]) @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # a 90-degree kink
    assert "turns tighter than its max_curvature" in m.violations(xy, 1e-12)


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_a_path_too_fast_is_reported(name: str) -> None:
    m = model(name)
    pos, _ = m.rollout(_controls(m, 1, 40, 1), m.step, np.array([[10.0, 10.0]]))
    xy = pos[:, 0, :].T
    assert "exceeds its speed" in m.violations(10.0 + 3.0 * (xy - 10.0), 1e-12)


@pytest.mark.parametrize("name", MOTION_NAMES)
@pytest.mark.parametrize("per_step", [False, True])
def test_the_adjoint_matches_finite_differences(name: str, per_step: bool) -> None:
    m = model(name)
    rng = np.random.default_rng(2)
    steps = 12
    params = _controls(m, 2, steps, 3, scale=0.7)
    starts = rng.random((2, 2)) * 10.0
    d: float | np.ndarray = m.step * np.clip(rng.random(steps) * 1.5, 0, 1) if per_step else m.step
    weights = rng.normal(size=(2, 2, steps + 1))

    def energy(p: np.ndarray, s: np.ndarray) -> float:
        return float(np.sum(weights * m.rollout(p, d, s)[0] ** 2))

    pos, cache = m.rollout(params, d, starts)
    dparams, dstarts = m.backward(2.0 * weights * pos, params, cache, d)
    eps = 1e-6
    for idx in [tuple(int(rng.integers(k)) for k in params.shape) for _ in range(12)]:
        e = np.zeros_like(params)
        e[idx] = eps
        fd = (energy(params + e, starts) - energy(params - e, starts)) / (2 * eps)
        assert dparams[idx] == pytest.approx(fd, rel=1e-5, abs=1e-7)
    for idx in [(0, 0), (1, 1)]:
        e = np.zeros_like(starts)
        e[idx] = eps
        fd = (energy(params, starts + e) - energy(params, starts - e)) / (2 * eps)
        assert dstarts[idx] == pytest.approx(fd, rel=1e-6, abs=1e-7)


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_refined_controls_drive_nearly_the_same_path_within_the_bounds(name: str) -> None:
    m = model(name)
    coarse = _controls(m, 2, 20, 4, scale=0.5)
    starts = np.array([[10.0, 10.0], [15.0, 12.0]])
    pos, _ = m.rollout(coarse, 2 * m.step, starts)
    fine = m.refine(coarse, 40, 2)
    assert fine.shape == m.param_shape(2, 40)
    pos_fine, _ = m.rollout(fine, m.step, starts)
    for robot in range(2):
        assert m.violations(pos_fine[:, robot, :].T, 1e-12) == []
    np.testing.assert_allclose(pos_fine[:, :, ::2], pos, atol=m.step)


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_controls_from_positions_follow_the_positions(name: str) -> None:
    m = model(name)
    starts = np.array([[10.0, 10.0], [15.0, 12.0]])
    pos, _ = m.rollout(_controls(m, 2, 60, 5, scale=0.3), m.step, starts)
    xy = np.transpose(pos, (1, 2, 0))  # (n, T, 2)
    again, _ = m.rollout(m.controls_from_positions(xy, 30, 2), 2 * m.step, starts)
    assert again.shape == (2, 2, 31)
    gap = np.max(np.linalg.norm(again - pos[:, :, ::2], axis=0))
    assert gap < 3.0 * m.step


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_random_controls_have_the_models_layout(name: str) -> None:
    m = model(name)
    rngs = [np.random.default_rng(k) for k in range(3)]
    out = m.random_controls(rngs, [0.0, 1.0, 2.0], 9)
    assert out.shape == m.param_shape(3, 9)
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("name", MOTION_NAMES)
def test_the_follower_drives_a_lawnmower_pattern_within_the_bounds(name: str) -> None:
    m = model(name)
    lanes = [[5.0, 5.0], [60.0, 5.0], [60.0, 25.0], [5.0, 25.0], [5.0, 45.0], [60.0, 45.0]]
    poly = np.array(lanes * 3)
    xy = m.follow(poly, 200)
    assert xy.shape == (200, 2)
    np.testing.assert_array_equal(xy[0], poly[0])
    assert m.violations(xy, 1e-9) == []
    # it goes somewhere along the pattern: past the first lane's end
    assert xy[:, 1].max() > 20.0
