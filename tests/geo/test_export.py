"""Exporters read back: QGroundControl .plan, KML 2.2, GPX 1.1 (through GDAL), GeoPackage (pyogrio)."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pyogrio
import pytest
from pyogrio.raw import read

import geo
from geo.export import geopackage_layers, qgc_plans, qgc_wpl, to_gpx, to_kml, waypoints
from geo.io import write_geopackage, write_text_file
from planner import Trajectory

from .conftest import EXAMPLES, REAL, PlanStub, requires_shared

TEAM = [
    {"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 2.0}},
    {"name": "ugv", "count": 1, "motion": {"model": "diff_drive", "max_speed": 1.0, "max_curvature": 0.5}},
]


@pytest.fixture(scope="module")
def plan() -> tuple[geo.Scene, Any, PlanStub]:
    requires_shared()
    zones = json.loads((EXAMPLES / "webodm" / "start_zones.geojson").read_text())
    scene = geo.build_scene(
        REAL / "webodm" / "orthophoto.tif",
        start_zones=zones,
        team_names=["uav", "ugv"],
        options=geo.SceneOptions(grid=32, fill_value=255, fill_tolerance=5),
    )
    spec = geo.scene_to_problem(scene, TEAM, method="multi_optimized", horizon_steps=50, dt=1.0, seed=0)
    t = np.arange(50.0)
    square = np.column_stack([50 + 10 * np.cos(t / 8), 50 + 10 * np.sin(t / 8)])
    line = np.column_stack([40 + 0.5 * t, np.full(50, 60.0)])  # straight: simplifies to 2 waypoints
    res = PlanStub(
        [Trajectory("uav", 0, 0, square, {"kind": "domain"}), Trajectory("ugv", 0, 1, line, {"kind": "domain"})], t
    )
    return scene, spec, res


def test_waypoints_keep_ends_and_respect_the_cap() -> None:
    t = np.arange(100.0)
    straight = np.column_stack([t, 2 * t])
    assert list(waypoints(straight)) == [0, 99]
    zig = np.column_stack([t, (t % 2) * 5])
    k = waypoints(zig, max_waypoints=10)
    assert k[0] == 0 and k[-1] == 99 and len(k) <= 10
    assert list(waypoints(zig, tolerance_m=0, max_waypoints=1000)) == list(range(100))


def test_qgc_plan_per_vehicle(plan: tuple[geo.Scene, Any, PlanStub], tmp_path: Path) -> None:
    scene, spec, res = plan
    plans = qgc_plans(scene, spec, res, altitude_m=25.0)
    assert sorted(plans) == ["robot-0-uav.plan", "robot-1-ugv.plan"]
    for name, doc in plans.items():
        write_text_file(tmp_path / name, json.dumps(doc))
    uav = json.loads((tmp_path / "robot-0-uav.plan").read_text())
    gj = geo.plan_to_geojson(scene, spec, res)["trajectories"]["features"]
    assert uav["fileType"] == "Plan" and uav["version"] == 1
    m = uav["mission"]
    assert m["firmwareType"] == 12 and m["vehicleType"] == 2 and m["cruiseSpeed"] == 2.0
    cmds = [it["command"] for it in m["items"]]
    assert cmds[0] == 22 and cmds[-1] == 21 and set(cmds[1:-1]) == {16}
    assert [it["doJumpId"] for it in m["items"]] == list(range(1, len(cmds) + 1))
    lon0, lat0 = gj[0]["geometry"]["coordinates"][0]
    assert m["plannedHomePosition"] == [lat0, lon0, 0]
    first_wp = m["items"][1]["params"]
    assert first_wp[4:] == [lat0, lon0, 25.0]  # lat before lon
    assert all(it["frame"] == 3 for it in m["items"])
    ugv = plans["robot-1-ugv.plan"]["mission"]
    assert ugv["vehicleType"] == 10 and [it["command"] for it in ugv["items"]] == [16, 16]
    assert uav["geoFence"] == {"circles": [], "polygons": [], "version": 2}


def test_kml_reads_back(plan: tuple[geo.Scene, Any, PlanStub], tmp_path: Path) -> None:
    scene, spec, res = plan
    text = to_kml(scene, spec, res)
    p = write_text_file(tmp_path / "plan.kml", text)
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(p).getroot()
    coords = root.findall(".//k:Placemark/k:LineString/k:coordinates", ns)
    assert len(coords) == 2
    pts = [tuple(map(float, c.split(","))) for c in coords[0].text.split()]
    gj = geo.plan_to_geojson(scene, spec, res)["trajectories"]["features"][0]["geometry"]["coordinates"]
    assert len(pts) == 50
    np.testing.assert_allclose([p[:2] for p in pts], gj, atol=1e-7)
    if "KML" in pyogrio.list_drivers() or "LIBKML" in pyogrio.list_drivers():
        info = pyogrio.read_info(p)
        assert info["features"] >= 2


def test_gpx_reads_back_through_gdal(plan: tuple[geo.Scene, Any, PlanStub], tmp_path: Path) -> None:
    scene, spec, res = plan
    p = write_text_file(tmp_path / "plan.gpx", to_gpx(scene, spec, res))
    root = ET.parse(p).getroot()
    assert root.tag == "{http://www.topografix.com/GPX/1/1}gpx" and root.attrib["version"] == "1.1"
    _, _, geom, fields = read(p, layer="routes")
    assert len(geom) == 2
    _, _, pgeom, pfields = read(p, layer="route_points")
    import shapely

    first = shapely.from_wkb(pgeom[0])
    gj = geo.plan_to_geojson(scene, spec, res)["trajectories"]["features"][0]["geometry"]["coordinates"][0]
    assert (first.x, first.y) == pytest.approx(tuple(gj), abs=1e-7)


def test_geopackage_layers_in_utm(plan: tuple[geo.Scene, Any, PlanStub], tmp_path: Path) -> None:
    scene, spec, res = plan
    p = write_geopackage(tmp_path / "plan.gpkg", geopackage_layers(scene, spec, res))
    layers = {name for name, _ in pyogrio.list_layers(p)}
    assert {"trajectories", "starts", "start_regions"} <= layers
    meta, _, geom, fields = read(p, layer="trajectories")
    assert meta["crs"] == "EPSG:32615"
    assert list(fields[meta["fields"].tolist().index("robot_type")]) == ["uav", "ugv"]
    import shapely

    line = shapely.from_wkb(geom[0])
    np.testing.assert_allclose(np.asarray(line.coords)[0], scene.georef.domain_to_crs(res.trajectories[0].positions[0]))


def test_qgc_wpl_text(plan: tuple[geo.Scene, Any, PlanStub]) -> None:
    scene, spec, res = plan
    doc = qgc_plans(scene, spec, res)["robot-0-uav.plan"]
    lines = qgc_wpl(doc).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [ln.split("\t") for ln in lines[1:]]
    assert all(len(r) == 12 for r in rows) and [int(r[0]) for r in rows] == list(range(len(rows)))
    items = doc["mission"]["items"]
    assert len(rows) == len(items) + 1
    assert int(rows[1][3]) == 22 and int(rows[-1][3]) == 21
    assert float(rows[2][8]) == items[1]["params"][4] and float(rows[2][9]) == items[1]["params"][5]
