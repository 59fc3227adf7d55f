"""``ergosar prepare`` and ``ergosar plan-site`` on the real data."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import rasterio
import yaml

from ergosar.cli import main

from .conftest import EXAMPLES, FIXTURES, REAL, requires_shared


def test_prepare_writes_map_candidates_and_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    requires_shared()
    out = tmp_path / "out"
    code = main(
        [
            "prepare",
            "--orthomosaic",
            str(REAL / "atlanta" / "panchromatic.tif"),
            "--damage",
            str(FIXTURES / "atlanta_crasar.geo.tif.json"),
            "--start-zones",
            str(EXAMPLES / "atlanta" / "start_zones.geojson"),
            "--team",
            str(EXAMPLES / "atlanta" / "team.json"),
            "--grid",
            "64",
            "--out",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out / "information_map.tif") as ds:
        assert ds.crs.to_epsg() == 32616 and ds.shape == (64, 64)
        assert abs(float(ds.read(1).sum()) - 1.0) < 1e-5
    problem = json.loads((out / "problem.json").read_text())
    assert len(problem["information_map"]["grid"]) == 64 and [t["name"] for t in problem["team"]] == ["uav", "ugv"]
    assert problem["team"][1]["start_regions"]  # the ugv may start in both zones
    cands = json.loads((out / "candidates.geojson").read_text())
    assert cands["type"] == "FeatureCollection"
    assert "43 polygons read" in capsys.readouterr().err


def test_prepare_without_team_uses_zone_types(tmp_path: Path) -> None:
    requires_shared()
    out = tmp_path / "out"
    code = main(
        [
            "prepare",
            "--orthomosaic",
            str(REAL / "webodm" / "orthophoto.tif"),
            "--start-zones",
            str(EXAMPLES / "webodm" / "start_zones.geojson"),
            "--grid",
            "32",
            "--out",
            str(out),
            "--fill-value",
            "255",
            "--fill-tolerance",
            "5",
        ]
    )
    assert code == 0
    problem = json.loads((out / "problem.json").read_text())
    assert [t["name"] for t in problem["team"]] == ["uav", "ugv"]


def test_prepare_bad_input_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fake = tmp_path / "fake.tif"
    fake.write_text("<VRTDataset></VRTDataset>")
    code = main(["prepare", "--orthomosaic", str(fake), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "not a GeoTIFF" in capsys.readouterr().err


def test_plan_site_yaml_team_writes_geojson(tmp_path: Path) -> None:
    requires_shared()
    team = {
        "method": "multi_optimized",
        "horizon_steps": 60,
        "dt": 1.0,
        "options": {"max_iterations": 20, "levels": 1, "screen_budget": 4, "screen_iterations": 5, "refine_top": 1},
        "team": [{"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 3.0}}],
    }
    tf = tmp_path / "team.yaml"
    tf.write_text(yaml.safe_dump(team))
    out = tmp_path / "site"
    code = main(
        [
            "plan-site",
            "--orthomosaic",
            str(REAL / "alexandria" / "dsm.tif"),
            "--damage",
            str(REAL / "alexandria" / "buildings.geojson"),
            "--start-zones",
            str(EXAMPLES / "alexandria" / "start_zones.geojson"),
            "--team",
            str(tf),
            "--grid",
            "32",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    fc = json.loads((out / "trajectories.geojson").read_text())
    (f,) = fc["features"]
    assert f["geometry"]["type"] == "LineString" and len(f["geometry"]["coordinates"]) == 60
    assert f["properties"]["start_zone"] == "west-street" or f["properties"]["start_zone"] == "south-street"
    assert f["properties"]["robot_type"] == "uav"
    assert json.loads((out / "starts.geojson").read_text())["features"][0]["geometry"]["type"] == "Point"
    assert (out / "qgc" / "robot-0-uav.plan").is_file() and (out / "plan.gpkg").is_file()
    assert (out / "plan.kml").read_text().startswith("<?xml") and "<rte>" in (out / "plan.gpx").read_text()
    # the site's default objective is detection, as in the service; metrics.json carries the service's metrics
    assert json.loads((out / "problem.json").read_text())["objective"] == "detection"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["objective"] == "detection" and set(metrics["baselines"]) == {"single_random", "lawnmower"}
    for det in (metrics["detection"], *(b["detection"] for b in metrics["baselines"].values())):
        assert det["pos"] == sorted(det["pos"]) and 0 <= det["detected_50"] <= det["detected_100"] <= 1
        assert 0 < det["time_to_detect_s"] <= det["horizon_s"] == 59


def test_plan_site_objective_and_basis_flags(tmp_path: Path) -> None:
    requires_shared()
    team = {
        "horizon_steps": 40,
        "options": {"max_iterations": 10, "levels": 1, "screen_budget": 2, "screen_iterations": 3, "refine_top": 1},
        "team": [{"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 3.0}}],
    }
    tf = tmp_path / "team.json"
    tf.write_text(json.dumps(team))
    out = tmp_path / "site"
    args = ["plan-site", "--orthomosaic", str(REAL / "alexandria" / "dsm.tif"), "--team", str(tf), "--grid", "24"]
    args += ["--start-zones", str(EXAMPLES / "alexandria" / "start_zones.geojson"), "--export", "none"]
    assert main([*args, "--out", str(out), "--objective", "ergodic", "--n-coefficients", "7"]) == 0
    problem = json.loads((out / "problem.json").read_text())
    assert problem["objective"] == "ergodic" and problem["n_coefficients"] == 7
    assert json.loads((out / "metrics.json").read_text())["n_coefficients"] == 7
    assert main([*args, "--out", str(tmp_path / "bad"), "--n-coefficients", "1"]) == 2


def test_prepare_fixed_starts_in_lonlat(tmp_path: Path) -> None:
    requires_shared()
    zones = json.loads((EXAMPLES / "webodm" / "start_zones.geojson").read_text())
    truck = next(f for f in zones["features"] if f["properties"]["name"] == "truck")["geometry"]["coordinates"]
    team = {
        "method": "fixed",
        "horizon_steps": 20,
        "starts_wgs84": [truck],
        "team": [{"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 2.0}}],
    }
    tf = tmp_path / "team.json"
    tf.write_text(json.dumps(team))
    out = tmp_path / "out"
    code = main(
        [
            "prepare",
            "--orthomosaic",
            str(REAL / "webodm" / "orthophoto.tif"),
            "--start-zones",
            str(EXAMPLES / "webodm" / "start_zones.geojson"),
            "--team",
            str(tf),
            "--grid",
            "32",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    problem = json.loads((out / "problem.json").read_text())
    (start,) = problem["starts"]
    assert start == pytest.approx(problem["team"][0]["start_candidates"][0], abs=1e-3)
