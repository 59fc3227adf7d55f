"""Scene -> ProblemSpec -> planner -> georeferenced GeoJSON, with the real planner on small problems."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

import geo
import planner
from geo.errors import InvalidGeometryError, NoStartZoneError
from planner import Trajectory

from .conftest import EXAMPLES, REAL, PlanStub, requires_shared

TEAM = [
    {"name": "uav", "count": 2, "motion": {"model": "integrator", "max_speed": 2.0}},
    {"name": "ugv", "count": 1, "motion": {"model": "diff_drive", "max_speed": 1.0, "max_curvature": 0.5}},
]
FAST = {"max_iterations": 30, "levels": 1, "screen_budget": 8, "screen_iterations": 10, "refine_top": 1}


@pytest.fixture(scope="module")
def webodm_scene() -> geo.Scene:
    requires_shared()
    zones = json.loads((EXAMPLES / "webodm" / "start_zones.geojson").read_text())
    return geo.build_scene(
        REAL / "webodm" / "orthophoto.tif",
        start_zones=zones,
        team_names=["uav", "ugv"],
        options=geo.SceneOptions(grid=32, fill_value=255, fill_tolerance=5),
    )


def test_scene_to_problem_carries_grid_domain_and_start_sets(webodm_scene: geo.Scene) -> None:
    spec = geo.scene_to_problem(
        webodm_scene, TEAM, method="multi_optimized", horizon_steps=100, dt=1.0, seed=3, options=FAST
    )
    assert isinstance(spec, planner.ProblemSpec)
    assert spec.domain.width == pytest.approx(webodm_scene.domain[0])
    grid = np.asarray(spec.information_map.grid)
    assert grid.shape == (32, 32) and grid.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(grid, webodm_scene.information_map, atol=1e-12)
    uav, ugv = spec.team
    tc = webodm_scene.candidates["uav"]
    assert uav.start_regions == tc.regions and uav.start_candidates == tc.points
    assert len(ugv.start_regions) == len(webodm_scene.candidates["ugv"].regions) and ugv.start_candidates == []
    assert spec.seed == 3 and spec.options.max_iterations == 30
    pts = geo.scene_to_problem(
        webodm_scene, TEAM, method="multi_optimized", horizon_steps=100, dt=1.0, seed=0, use_regions=False
    )
    assert pts.team[0].start_regions == [] and len(pts.team[0].start_candidates) == len(tc.points) + len(tc.samples)


def test_scene_to_problem_refuses_bad_team(webodm_scene: geo.Scene) -> None:
    with pytest.raises(InvalidGeometryError, match="start zones as GeoJSON"):
        geo.scene_to_problem(
            webodm_scene,
            [{**TEAM[0], "start_candidates": [[1, 1]]}],
            method="multi_optimized",
            horizon_steps=10,
            dt=1.0,
            seed=0,
        )
    # a type the scene was not built for gets the zones open to every type (the junction) only
    boat = geo.scene_to_problem(
        webodm_scene, [{**TEAM[0], "name": "boat"}], method="multi_optimized", horizon_steps=10, dt=1.0, seed=0
    )
    assert webodm_scene.candidates["boat"].region_zones == ["junction"] and len(boat.team[0].start_regions) == 1
    typed = geo.build_scene(
        REAL / "webodm" / "orthophoto.tif",
        start_zones={
            "type": "FeatureCollection",
            "features": [
                f
                for f in json.loads((EXAMPLES / "webodm" / "start_zones.geojson").read_text())["features"]
                if "robot_types" in f["properties"]
            ],
        },
        team_names=["uav"],
    )
    with pytest.raises(NoStartZoneError, match="'boat'"):
        geo.scene_to_problem(
            typed, [{**TEAM[0], "name": "boat"}], method="multi_optimized", horizon_steps=10, dt=1.0, seed=0
        )
    with pytest.raises(ValueError, match="horizon_steps"):
        geo.scene_to_problem(webodm_scene, TEAM, method="multi_optimized", horizon_steps=1, dt=1.0, seed=0)


@pytest.mark.parametrize("method", ["multi_optimized", "single_random"])
def test_plan_is_georeferenced_inside_the_zones(webodm_scene: geo.Scene, method: str) -> None:
    spec = geo.scene_to_problem(webodm_scene, TEAM, method=method, horizon_steps=100, dt=1.0, seed=0, options=FAST)
    result = planner.plan_spec(spec)
    assert result.status in ("converged", "max_iterations")
    out = geo.plan_to_geojson(webodm_scene, spec, result)
    trajs, starts = out["trajectories"], out["starts"]
    assert "crs" not in trajs and len(trajs["features"]) == 3 and len(starts["features"]) == 3
    zones = {
        f["properties"]["name"]: f
        for f in json.loads((EXAMPLES / "webodm" / "start_zones.geojson").read_text())["features"]
    }
    for f, s in zip(trajs["features"], starts["features"], strict=True):
        p = f["properties"]
        coords = f["geometry"]["coordinates"]
        assert f["geometry"]["type"] == "LineString" and len(coords) == 100
        assert len(p["t_s"]) == 100 and p["t_s"][0] == 0.0 and p["t_s"][-1] == pytest.approx(99.0)
        assert all(-92 < lon < -91.99 and 46.84 < lat < 46.85 for lon, lat in coords)
        assert all(len(repr(v).split(".")[-1]) <= 7 for pos in coords for v in pos)  # at most 7 decimals
        assert s["geometry"]["coordinates"] == coords[0] == p["start"]
        zone = zones[p["start_zone"]]
        assert p["robot_type"] in zone["properties"].get("robot_types", [p["robot_type"]])
        z = shapely.geometry.shape(zone["geometry"])
        start = shapely.Point(coords[0])
        assert z.buffer(1e-6).covers(start) if z.geom_type != "Point" else z.distance(start) < 1e-6
    assert [f["properties"]["robot_index"] for f in trajs["features"]] == [0, 1, 2]


def test_start_zone_from_start_ref_indices(webodm_scene: geo.Scene) -> None:
    spec = geo.scene_to_problem(webodm_scene, TEAM, method="multi_optimized", horizon_steps=10, dt=2.0, seed=0)
    uav = webodm_scene.candidates["uav"]
    r = uav.regions.index(next(r for r, z in zip(uav.regions, uav.region_zones, strict=True) if z == "junction"))
    start_r = np.asarray(shapely.Polygon(uav.regions[r]).representative_point().coords[0])
    trajs = [
        Trajectory("uav", 0, 0, np.tile(start_r, (10, 1)), {"kind": "region", "index": r}),
        Trajectory("uav", 1, 1, np.tile(uav.points[0], (10, 1)), {"kind": "candidate", "index": 0}),
    ]
    out = geo.plan_to_geojson(webodm_scene, spec, PlanStub(trajs, np.arange(10) * 2.0))
    props = [f["properties"] for f in out["trajectories"]["features"]]
    assert [p["start_zone"] for p in props] == ["junction", "truck"]
    assert [p["start_kind"] for p in props] == ["region", "candidate"]
    assert props[0]["t_s"][-1] == 18.0


def test_non_finite_positions_refused(webodm_scene: geo.Scene) -> None:
    spec = geo.scene_to_problem(webodm_scene, TEAM, method="multi_optimized", horizon_steps=10, dt=1.0, seed=0)
    bad = PlanStub([Trajectory("uav", 0, 0, np.full((10, 2), np.nan), {"kind": "domain"})], np.arange(10.0))
    with pytest.raises(geo.errors.GeoError, match="non-finite"):
        geo.plan_to_geojson(webodm_scene, spec, bad)


def test_candidates_geojson_is_rfc7946(webodm_scene: geo.Scene, tmp_path: Path) -> None:
    fc = geo.candidates_feature_collection(webodm_scene)
    kinds = {f["properties"]["kind"] for f in fc["features"]}
    assert kinds == {"footprint", "region", "candidate", "sample"}
    for f in fc["features"]:
        if f["geometry"]["type"] == "Polygon":
            ring = f["geometry"]["coordinates"][0]
            assert ring[0] == ring[-1]
            assert shapely.LinearRing(ring).is_ccw  # RFC 7946 right-hand rule
    json.dumps(fc, allow_nan=False)


def test_outputs_validate_as_geojson_and_report_is_json(webodm_scene: geo.Scene) -> None:
    from geojson_pydantic import FeatureCollection

    spec = geo.scene_to_problem(
        webodm_scene, TEAM, method="single_random", horizon_steps=20, dt=1.0, seed=0, options=FAST
    )
    out = geo.plan_to_geojson(webodm_scene, spec, planner.plan_spec(spec))
    for fc in (out["trajectories"], out["starts"], geo.candidates_feature_collection(webodm_scene)):
        FeatureCollection.model_validate(fc)
        json.dumps(fc, allow_nan=False)
    json.dumps(webodm_scene.report, allow_nan=False)
    assert isinstance(webodm_scene.report["message"], str)
