"""The planning-problem file: what it accepts and how it refuses, and the `ergosar plan` command."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from ergosar.cli import main
from planner import InfeasibleTeamError, ProblemSpec, build_problem, format_validation_error
from planner.errors import InvalidProblemError
from planner.geometry import triangle_areas, triangulate

from .conftest import small_problem

ROOT = Path(__file__).resolve().parents[2]


def test_issue_example_file_is_accepted() -> None:
    spec = ProblemSpec.model_validate(json.loads((ROOT / "examples" / "ref-gmm3.json").read_text()))
    assert spec.team[0].count == 4 and spec.method == "multi_optimized"
    problem = build_problem(spec)
    assert problem.grid.shape == (200, 200)
    assert problem.grid.sum() == pytest.approx(1.0)


def test_grid_map_rows_are_bottom_up() -> None:
    doc = small_problem()
    grid = [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]  # mass in the top-left cell (last row = top)
    doc["information_map"] = {"grid": grid}
    problem = build_problem(ProblemSpec.model_validate(doc))
    assert problem.centre[0] < 0.5 and problem.centre[1] > 0.5


def _error(doc: dict[str, Any]) -> str:
    with pytest.raises(ValidationError) as ei:
        ProblemSpec.model_validate(doc)
    return format_validation_error(ei.value)


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda d: d["domain"].update(width=-1), "domain.width"),
        (lambda d: d.pop("horizon_steps"), "horizon_steps"),
        (lambda d: d["team"][0].update(count=0), "team.0.count"),
        (lambda d: d["team"][0]["motion"].update(model="teleport"), "team.0.motion"),
        (lambda d: d["team"][0]["motion"].pop("max_speed"), "team.0.motion.integrator.max_speed"),
        (lambda d: d["team"][0]["sensor"].update(model="gaussian"), "sigma"),
        (lambda d: d["team"][0].update(start_candidates=[[0.5]]), "team.0.start_candidates.0"),
        (lambda d: d["team"][0].update(start_candidates=[[1.5, 0.5]]), "outside the domain"),
        (lambda d: d.update(method="best"), "method"),
        (lambda d: d.update(method="fixed"), "needs 'starts'"),
        (lambda d: d.update(starts=[[0.1, 0.1]]), "the team has 2 robots"),
        (lambda d: d.update(information_map={"grid": [[0, 1], [2]]}), "same length"),
        (lambda d: d["information_map"].update(grid=[[0, 1], [2, 3]]), "exactly one"),
        (lambda d: d.update(information_map={"grid": [[0, 0], [0, 0]]}), "all zero"),
        (lambda d: d.update(information_map={"grid": [[0, -1], [0, 1]]}), "non-negative"),
        (lambda d: d["information_map"]["gmm"].update(weights=[1.0]), "same length"),
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["team"].append(dict(d["team"][0])), "unique"),
    ],
)
def test_bad_files_are_refused_naming_the_field(mutate: Any, expect: str) -> None:
    doc = json.loads(json.dumps(small_problem()))
    mutate(doc)
    assert expect in _error(doc)


def test_start_outside_allowed_set_is_refused() -> None:
    doc = small_problem(method="fixed", starts=[[0.05, 0.05], [0.5, 0.5]])
    with pytest.raises(InfeasibleTeamError, match=r"starts\[1\]"):
        build_problem(ProblemSpec.model_validate(doc))


def test_degenerate_region_is_refused() -> None:
    doc = small_problem()
    doc["team"][0]["start_regions"] = [[[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]]
    with pytest.raises(InvalidProblemError, match=r"start_regions\[0\]"):
        build_problem(ProblemSpec.model_validate(doc))


def test_triangulation_of_a_non_convex_polygon() -> None:
    poly = np.array([[0, 0], [4, 0], [4, 3], [3, 3], [3, 1], [1, 1], [1, 3], [0, 3]], dtype=float)  # a U
    tris = triangulate(poly)
    assert len(tris) == 6
    assert triangle_areas(tris).sum() == pytest.approx(4 * 3 - 2 * 2)
    with pytest.raises(InvalidProblemError, match="self-intersecting"):
        triangulate(np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float))  # a bowtie


def test_cli_plan_writes_the_result_document(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    problem = tmp_path / "p.json"
    problem.write_text(json.dumps(small_problem()))
    out = tmp_path / "r.json"
    assert main(["plan", str(problem), "-o", str(out), "--evaluate"]) == 0
    doc = json.loads(out.read_text())
    for key in (
        "method",
        "success",
        "message",
        "ergodic_metric",
        "iterations",
        "wall_s",
        "starts",
        "trajectories",
    ):
        assert key in doc
    assert doc["success"] is True
    assert len(doc["trajectories"]) == 2
    assert all(len(t["positions"]) == 120 and t["type"] == "uav" for t in doc["trajectories"])
    assert [t["index"] for t in doc["trajectories"]] == [0, 1]
    assert 0 < doc["evaluation"]["coverage_100"] <= 1
    assert "ergodic metric" in capsys.readouterr().err


def test_cli_plan_refuses_a_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    doc = small_problem()
    doc["team"][0]["motion"]["max_speed"] = "fast"
    bad.write_text(json.dumps(doc))
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "team.0.motion.integrator.max_speed" in err
    notjson = tmp_path / "x.json"
    notjson.write_text("{oops")
    assert main(["plan", str(notjson)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_self_intersecting_region_with_nonzero_area_is_refused() -> None:
    # a bowtie with unequal lobes: non-zero signed area, but edges cross
    with pytest.raises(InvalidProblemError, match="simple"):
        triangulate(np.array([[0, 0], [3, 3], [3, 0], [0, 1]], dtype=float))


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda d: d.update(objective="fastest"), "objective"),
        (lambda d: d.update(n_coefficients=129), "n_coefficients"),
        (lambda d: d.update(n_coefficients=1), "n_coefficients"),
        (lambda d: d.update(n_coefficients="many"), "n_coefficients"),
        (lambda d: d["options"].update(initial_paths=["spiral"]), "options.initial_paths.0"),
        (lambda d: d["options"].update(initial_paths=[]), "options.initial_paths"),
        (lambda d: d["options"].update(ergodic_weight=-1), "options.ergodic_weight"),
        (lambda d: d["options"].update(time_budget_s=0), "options.time_budget_s"),
        (lambda d: d["options"].update(coefficients="fft"), "options.coefficients"),
    ],
)
def test_new_fields_are_refused_naming_the_field(mutate: Any, expect: str) -> None:
    doc = json.loads(json.dumps(small_problem()))
    mutate(doc)
    assert expect in _error(doc)


def test_objective_and_basis_defaults_keep_existing_files_meaning() -> None:
    spec = ProblemSpec.model_validate(json.loads((ROOT / "examples" / "ref-gmm3.json").read_text()))
    assert spec.objective == "ergodic" and spec.n_coefficients == 10
    assert (
        ProblemSpec.model_validate(small_problem(n_coefficients="auto", objective="detection")).objective == "detection"
    )
    assert ProblemSpec.model_validate(small_problem(n_coefficients=128)).n_coefficients == 128


def test_every_example_problem_file_is_accepted() -> None:
    files = sorted((ROOT / "examples").glob("*.json"))
    assert len(files) >= 2
    for f in files:
        build_problem(ProblemSpec.model_validate(json.loads(f.read_text())))
