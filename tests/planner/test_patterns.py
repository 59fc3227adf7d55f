"""The IAMSAR patterns: legs parallel and one sweep width apart, the square into the wind, zones respected."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from planner import ProblemSpec, build_problem, plan
from planner.patterns import PATTERN_TABLE, sweep_width_m
from planner.patterns.base import searchable_area
from planner.patterns.plan import pattern_polylines, plan_pattern
from planner.spec import PATTERNS
from planner.zones import ZoneGeometry

from .conftest import hetero_problem, small_problem


def _band_doc(**over: Any) -> dict[str, Any]:
    """Mass on a band tilted 30 degrees across a 2 x 1 domain (its long axis at 30 degrees from +x)."""
    n = 64
    xs = (np.arange(2 * n) + 0.5) / n
    ys = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(xs, ys)
    th = math.radians(30.0)
    a = (X - 1.0) * math.cos(th) + (Y - 0.5) * math.sin(th)
    b = -(X - 1.0) * math.sin(th) + (Y - 0.5) * math.cos(th)
    grid = ((np.abs(a) < 0.8) & (np.abs(b) < 0.2)).astype(float)
    doc = small_problem(
        domain={"width": 2.0, "height": 1.0},
        information_map={"grid": grid.tolist()},
        horizon_steps=200,
    )
    doc["team"][0]["count"] = 3
    doc["team"][0]["start_candidates"] = [[0.05, 0.05], [1.95, 0.05], [1.0, 0.95]]
    doc["team"][0]["sensor"] = {"model": "gaussian", "sigma": 0.02, "detection_prob": 0.7}
    doc.update(over)
    return doc


def _legs(poly: np.ndarray) -> list[np.ndarray]:
    return [poly[k : k + 2] for k in range(0, len(poly) - 1, 2)]


@pytest.mark.parametrize("name", ["parallel_track", "creeping_line"])
def test_legs_are_parallel_and_one_sweep_width_apart(name: str) -> None:
    problem = build_problem(ProblemSpec.model_validate(_band_doc()))
    area = searchable_area(problem)
    # the long axis of the band is found, not the domain's
    assert abs(abs(float(area.u @ np.array([math.cos(math.radians(30)), math.sin(math.radians(30))]))) - 1) < 1e-3
    s = sweep_width_m(problem, 0)
    assert 0 < s <= 2 * problem.types[0].radius
    starts = np.array([[0.05, 0.05], [1.95, 0.05], [1.0, 0.95]])
    polys = pattern_polylines(problem, name, starts)
    across = area.v if name == "parallel_track" else area.u
    legs = [leg for poly in polys for leg in _legs(poly)]
    assert len(legs) >= 6
    for leg in legs:
        d = leg[1] - leg[0]
        # every leg along the pattern's axis (sin of the angle within 1e-9)
        assert abs(float(d @ across)) <= 1e-9 * float(np.hypot(*d))
    offsets = np.sort([float((leg[0] - area.centre) @ across) for leg in legs])
    gaps = np.diff(offsets)
    np.testing.assert_allclose(gaps, s, rtol=0.02)
    # each robot's legs are contiguous: a band of its own
    for poly in polys:
        own = np.sort([float((leg[0] - area.centre) @ across) for leg in _legs(poly)])
        np.testing.assert_allclose(np.diff(own), s, rtol=0.02)
    # the integrator robots fly the legs exactly: each robot's path passes along its first leg
    result = plan_pattern(problem, name, starts)
    assert result.success, result.message
    for tr, poly in zip(result.trajectories, polys, strict=True):
        a, b = poly[0], poly[1]
        e = (b - a) / float(np.hypot(*(b - a)))
        rel = tr.positions - a
        on_leg = (np.abs(rel[:, 0] * e[1] - rel[:, 1] * e[0]) < 1e-9) & (rel @ e > 0) & (rel @ e < np.hypot(*(b - a)))
        assert on_leg.sum() >= 0.9 * float(np.hypot(*(b - a))) / problem.types[0].step - 2


@pytest.mark.parametrize("wind", [0.0, 90.0, 225.0])
def test_the_expanding_square_heads_into_the_wind_first(wind: float) -> None:
    doc = small_problem(horizon_steps=300)
    doc["options"] = {**doc["options"], "wind_from_deg": wind}
    result = plan(ProblemSpec.model_validate(doc), method="expanding_square")
    assert result.success, result.message
    problem = build_problem(ProblemSpec.model_validate(doc))
    polys = pattern_polylines(problem, "expanding_square", result.starts)
    into = np.array([math.sin(math.radians(wind)), math.cos(math.radians(wind))])
    first = polys[0][1] - polys[0][0]
    np.testing.assert_allclose(first / np.hypot(*first), into, atol=1e-9)
    # legs S, S, 2S, 2S, ...: parallel legs one sweep width apart
    s = sweep_width_m(problem, 0)
    legs = np.hypot(*np.diff(polys[0][:7], axis=0).T)
    np.testing.assert_allclose(legs, s * np.array([1, 1, 2, 2, 3, 3]), rtol=1e-9)
    # the robot flies it: from the datum it moves along the first leg, into the wind
    tr = result.trajectories[0].positions
    rel = tr - polys[0][0]
    along = rel @ into
    on = (np.abs(rel[:, 0] * into[1] - rel[:, 1] * into[0]) < 1e-9) & (along > 0) & (along < s)
    pairs = np.flatnonzero(on[:-1] & on[1:])
    assert pairs.size >= 1
    step = tr[pairs[0] + 1] - tr[pairs[0]]
    np.testing.assert_allclose(step / np.hypot(*step), into, atol=1e-9)


def test_sector_legs_all_pass_through_the_datum() -> None:
    problem = build_problem(ProblemSpec.model_validate(small_problem(horizon_steps=300)))
    polys = pattern_polylines(problem, "sector", np.array([[0.05, 0.05], [0.95, 0.05]]))
    for poly in polys:
        d = poly[0]
        back = np.flatnonzero(np.hypot(*(poly - d).T) < 1e-12)
        assert len(back) >= 4 and back[1] == 3  # back at the datum after each triangle
        rim = np.hypot(*(poly - d).T)
        r = rim.max()
        assert np.all((rim < 1e-12) | (np.abs(rim - r) < 1e-9 * max(1.0, r)) | (rim < r))


@pytest.mark.parametrize("name", PATTERNS)
def test_no_sample_in_a_closed_zone(name: str) -> None:
    doc = _band_doc()
    ring = [[0.8, 0.3], [1.2, 0.3], [1.2, 0.7], [0.8, 0.7]]
    doc["no_go_zones"] = [{"name": "fire", "polygon": ring}]
    spec = ProblemSpec.model_validate(doc)
    result = plan(spec, method=name)
    assert result.success, result.message
    assert result.method == name and result.planner == "pattern"
    zone = ZoneGeometry.of("fire", ring)
    for tr in result.trajectories:
        assert not zone.contains(tr.positions).any()
        assert not zone.crosses(tr.positions[:-1], tr.positions[1:]).any()
    assert result.to_dict()["method"] == name


@pytest.mark.parametrize("name", PATTERNS)
def test_ground_robots_fly_patterns_within_their_turning_radius(name: str) -> None:
    spec = ProblemSpec.model_validate(hetero_problem(horizon_steps=200))
    result = plan(spec, method=name)
    # success checks every bound of each model: the diff drive's curvature, the domain, the starts
    assert result.success, result.message
    assert set(result.info["pattern"]) >= {"name", "types"}
    assert [t["type"] for t in result.info["pattern"]["types"]] == ["uav", "ugv"]


def test_the_registry_owns_the_patterns() -> None:
    assert tuple(PATTERN_TABLE) == PATTERNS
    from planner.spec import METHODS

    assert METHODS[-len(PATTERNS) :] == PATTERNS


def test_the_capacity_bound_is_above_every_plan_and_exact_on_a_flat_map() -> None:
    from planner import evaluate_plan, plan_lawnmower
    from planner.bound import capacity_bound, swept_area

    spec = ProblemSpec.model_validate(_band_doc(horizon_steps=120))
    problem = build_problem(spec)
    bound = capacity_bound(problem)
    assert bound[0] == 0 and np.all(np.diff(bound) >= 0) and bound[-1] <= 1
    for res in [plan_pattern(problem, n, [[0.05, 0.05], [1.95, 0.05], [1.0, 0.95]]) for n in PATTERNS] + [
        plan_lawnmower(problem)
    ]:
        pos = np.asarray(evaluate_plan(problem, res).pos)
        # 10,000 Monte-Carlo targets: within their sampling error
        assert pos.shape == bound.shape and np.all(pos <= bound + 0.01), res.method
    flat = build_problem(ProblemSpec.model_validate(small_problem(information_map={"grid": [[1.0] * 8] * 8})))
    area = swept_area(flat)
    np.testing.assert_allclose(capacity_bound(flat), np.minimum(1.0, area), rtol=1e-12)
    assert area[1] == pytest.approx(2 * sweep_width_m(flat, 0) * flat.types[0].step)


def test_the_baselines_refuse_starts_that_are_not_one_per_robot() -> None:
    from planner.errors import InfeasibleTeamError
    from planner.lawnmower import plan_lawnmower

    problem = build_problem(ProblemSpec.model_validate(small_problem()))
    three = [[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]
    with pytest.raises(InfeasibleTeamError, match="starts has 3 points, the team has 2 robots"):
        plan_pattern(problem, "parallel_track", three)
    with pytest.raises(InfeasibleTeamError, match="starts has 3 points, the team has 2 robots"):
        plan_lawnmower(problem, three)
