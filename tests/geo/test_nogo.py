"""No-go zones in the scene: parsing, reprojection, holes, robot types, obstacles, the outside-imagery zone,
priors without damage, the feasibility errors and the closed band of the information map.

The raster: 100 x 100 px at 1 m in EPSG:32615, x in [X0, X0 + 100], y in [Y0, Y0 + 100], so domain
metres are (x - X0, y - Y0).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import shapely
from affine import Affine
from pyproj import Transformer

import geo
import planner
from geo.errors import (
    CRSError,
    EmptySceneError,
    InvalidGeometryError,
    NoGoZoneError,
    StartZoneInNoGoZoneError,
    StartZonesBlockedError,
    UnreachableInformationError,
)
from geo.georef import transform_xy
from geo.nogo import OBSTACLES, OUTSIDE_IMAGERY, START_CLEARANCE_M, check_start_zones, parse_no_go_zones

from .conftest import REAL, MakeTif, requires_shared

X0, Y0 = 500000.0, 4000000.0
UTM = {"type": "name", "properties": {"name": "EPSG:32615"}}
TEAM = ["uav", "ugv"]


def _ring(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    """A closed box ring in UTM from domain metres."""
    return [[X0 + x0, Y0 + y0], [X0 + x1, Y0 + y0], [X0 + x1, Y0 + y1], [X0 + x0, Y0 + y1], [X0 + x0, Y0 + y0]]


def _feature(rings: list[list[list[float]]], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": rings}}


def _fc(*features: dict[str, Any], utm: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "FeatureCollection", "features": list(features)}
    if utm:
        out["crs"] = UTM
    return out


def _lonlat(feature: dict[str, Any]) -> dict[str, Any]:
    rings = [
        transform_xy("EPSG:32615", "EPSG:4326", np.asarray(r)).tolist() for r in feature["geometry"]["coordinates"]
    ]
    return {**feature, "geometry": {"type": "Polygon", "coordinates": rings}}


STARTS = _fc(
    _feature([_ring(5, 5, 20, 20)], name="uav-pad", robot_types=["uav"]),
    _feature([_ring(80, 5, 95, 20)], name="ugv-gate", robot_types=["ugv"]),
)


@pytest.fixture
def site(make_tif: MakeTif) -> Path:
    return make_tif(np.full((3, 100, 100), 90, dtype=np.uint8), transform=Affine(1.0, 0.0, X0, 0.0, -1.0, Y0 + 100))


@pytest.fixture
def half_site(make_tif: MakeTif) -> Path:
    """Imagery only east of x = 30 m (nodata 0 on the west)."""
    data = np.full((3, 100, 100), 90, dtype=np.uint8)
    data[:, :, :30] = 0
    return make_tif(data, transform=Affine(1.0, 0.0, X0, 0.0, -1.0, Y0 + 100), nodata=0)


def _scene(path: Path, no_go: Any = None, **kw: Any) -> geo.Scene:
    opts = {"grid": 50, "outside_imagery": "allowed", **kw.pop("options", {})}
    return geo.build_scene(
        path,
        start_zones=kw.pop("start_zones", STARTS),
        team_names=kw.pop("team_names", TEAM),
        no_go_zones=no_go,
        options=geo.SceneOptions(**opts),
        **kw,
    )


def _problem(scene: geo.Scene, names: list[str] = TEAM) -> Any:
    team = [{"name": n, "count": 1, "motion": {"model": "integrator", "max_speed": 2.0}} for n in names]
    return geo.scene_to_problem(scene, team, method="multi_random", horizon_steps=5, dt=1.0, seed=0)


def test_a_zone_with_a_hole_in_the_mosaic_crs_reaches_the_problem(site: Path) -> None:
    donut = _feature([_ring(30, 30, 70, 70), _ring(40, 40, 60, 60)], name="fire", robot_types=None)
    scene = _scene(site, _fc(donut))
    (zone,) = scene.no_go_zones
    assert zone.name == "fire" and zone.robot_types is None and zone.source == "input"
    assert zone.geometry.area == pytest.approx(40 * 40 - 20 * 20, rel=1e-9)
    spec = _problem(scene)
    (entry,) = spec.no_go_zones
    assert entry.name == "fire" and entry.robot_types is None
    assert shapely.Polygon(entry.polygon, entry.holes).area == pytest.approx(1200.0, rel=1e-9)
    assert len(entry.holes) == 1 and shapely.Polygon(entry.holes[0]).area == pytest.approx(400.0)
    assert scene.report["no_go"]["zones"][0]["name"] == "fire"


def test_zones_in_lon_lat_land_where_the_same_zones_in_utm_do(site: Path) -> None:
    donut = _feature([_ring(30, 30, 70, 70), _ring(40, 40, 60, 60)], name="fire")
    utm = _scene(site, _fc(donut)).no_go_zones[0].geometry
    ll = _scene(site, _fc(_lonlat(donut), utm=False)).no_go_zones[0].geometry
    # a box in UTM is not a box in lon/lat: the edges were densified, so the two agree to centimetres
    assert shapely.symmetric_difference(utm, ll).area < 0.05
    assert shapely.hausdorff_distance(utm, ll) < 0.02


def test_a_multipolygon_becomes_one_entry_per_part(site: Path) -> None:
    multi = {
        "type": "Feature",
        "properties": {"name": "debris", "robot_types": ["ugv"]},
        "geometry": {"type": "MultiPolygon", "coordinates": [[_ring(30, 30, 40, 40)], [_ring(60, 60, 70, 70)]]},
    }
    spec = _problem(_scene(site, _fc(multi)))
    assert [z.name for z in spec.no_go_zones] == ["debris (part 1)", "debris (part 2)"]
    assert all(z.robot_types == ["ugv"] for z in spec.no_go_zones)


def test_robot_types_close_a_zone_to_their_types_only(site: Path) -> None:
    # the zone covers the west half of both start zones' column at x in [0, 12.5] and [80, 87.5]
    zones = _fc(
        _feature([_ring(0, 0, 12.5, 50)], name="uav-only", robot_types=["uav"]),
        _feature([_ring(80, 0, 87.5, 50)], name="ugv-only", robot_types=["ugv"]),
    )
    scene = _scene(site, zones)
    uav = shapely.union_all([shapely.Polygon(r) for r in scene.candidates["uav"].regions])
    ugv = shapely.union_all([shapely.Polygon(r) for r in scene.candidates["ugv"].regions])
    assert uav.area == pytest.approx(15 * (20 - 12.5 - START_CLEARANCE_M), rel=1e-6)
    assert ugv.area == pytest.approx(15 * (95 - 87.5 - START_CLEARANCE_M), rel=1e-6)
    assert uav.bounds[0] == pytest.approx(13.0) and ugv.bounds[0] == pytest.approx(88.0)
    # a team of UAVs only: the UGV zone does not reach its problem
    only_uav = _scene(site, zones, team_names=["uav"])
    assert [z.name for z in _problem(only_uav, ["uav"]).no_go_zones] == ["uav-only"]


@pytest.mark.parametrize(
    ("feature", "error", "words"),
    [
        (
            {"type": "Feature", "properties": {"name": "pole"}, "geometry": {"type": "Point", "coordinates": [0, 0]}},
            InvalidGeometryError,
            "feature 1 ('pole') is a 'Point'",
        ),
        (
            _feature([[[0, 0], [1, 1], [1, 1], [0, 0]]], name="flat"),
            InvalidGeometryError,
            "feature 1 ('flat') has no area",
        ),
        (_feature([_ring(1, 1, 2, 2)], name="x", robot_types=[]), InvalidGeometryError, "'robot_types' must be"),
        (_feature([_ring(1, 1, 2, 2)], name="fire"), InvalidGeometryError, "also used by feature 0"),
        (_feature([[[0, 0], ["a", 1], [1, 1], [0, 0]]], name="junk"), InvalidGeometryError, "malformed coordinates"),
    ],
)
def test_bad_zones_are_refused_naming_the_feature(feature: dict[str, Any], error: type, words: str) -> None:
    with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)")):
        parse_no_go_zones(_fc(_feature([_ring(1, 1, 2, 2)], name="fire"), feature))


def test_projected_coordinates_without_a_crs_member_are_a_crs_error() -> None:
    with pytest.raises(CRSError, match="feature 0 \\('fire'\\) has coordinates outside lon/lat range"):
        parse_no_go_zones(_fc(_feature([_ring(1, 1, 2, 2)], name="fire"), utm=False))


def test_damage_footprints_become_obstacles_for_the_listed_types(site: Path) -> None:
    damage = _fc(
        _feature([_ring(40, 40, 50, 50)], label="destroyed"),
        _feature([_ring(60, 40, 70, 50)], label="no damage"),
        _feature([_ring(40, 70, 70, 90)], label="Background"),  # labelled background is not a building
    )
    scene = _scene(site, damage=damage, options={"obstacles_from_damage": ["ugv"], "obstacle_buffer_m": 2.0})
    (zone,) = scene.no_go_zones
    assert zone.name == OBSTACLES and zone.robot_types == ("ugv",) and zone.source == "obstacles"
    assert zone.geometry.area == pytest.approx(2 * 14 * 14, rel=1e-9)  # mitred corners: squares grown by 2 m
    assert not zone.geometry.intersects(shapely.box(40, 70, 70, 90))
    (entry, entry2) = _problem(scene).no_go_zones
    assert entry.robot_types == ["ugv"] and entry.name.startswith(OBSTACLES)
    assert scene.prior == "damage"


def test_without_damage_the_buildings_are_the_prior_and_the_obstacles(site: Path) -> None:
    buildings = _fc(_feature([_ring(40, 40, 50, 50)]), _feature([_ring(60, 60, 64, 64)]))
    scene = _scene(site, buildings=buildings, options={"obstacles_from_damage": ["ugv"], "obstacle_buffer_m": 0.0})
    assert scene.prior == "buildings" and scene.report["prior"] == "buildings"
    assert scene.report["buildings"]["used"] == 2
    m = scene.information_map  # 2 m cells, row 0 south: the building [40, 50]^2 is rows / cols 20..24
    assert m[20:25, 20:25].min() > 10 * m[0, 0]
    assert scene.no_go_zones[0].geometry.area == pytest.approx(116.0)
    assert "weighted by 2 building footprints" in scene.report["message"]


@pytest.mark.parametrize("damage", [None, {"type": "FeatureCollection", "features": []}, []])
def test_absent_or_empty_damage_is_a_uniform_prior(site: Path, damage: Any) -> None:
    scene = _scene(site, damage=damage)
    assert scene.prior == "uniform" and scene.report["damage"] is None
    m = scene.information_map
    assert m.min() == pytest.approx(m.max()) and m.sum() == pytest.approx(1.0)


def test_buildings_off_the_imagery_are_an_error_as_damage_is(site: Path) -> None:
    far = _fc(_feature([_ring(500, 500, 510, 510)]))
    with pytest.raises(EmptySceneError, match="none of the 1 building polygons lies on the orthomosaic"):
        _scene(site, buildings=far)
    with pytest.raises(EmptySceneError, match="none of the 1 damage polygons"):
        _scene(site, damage=far)


def test_outside_the_imagery_is_a_simplified_zone_for_every_type(half_site: Path) -> None:
    starts = _fc(_feature([_ring(50, 5, 70, 20)], name="pad"))
    scene = _scene(
        half_site, start_zones=starts, options={"outside_imagery": "no_go", "outside_imagery_tolerance_m": 1.0}
    )
    (zone,) = scene.no_go_zones
    assert zone.name == OUTSIDE_IMAGERY and zone.robot_types is None and zone.source == "outside_imagery"
    assert zone.geometry.covers(shapely.box(0, 0, 30, 100))  # every point off the imagery
    assert zone.geometry.bounds[2] == pytest.approx(31.0, abs=0.6)  # grown by the tolerance, not more
    assert shapely.get_num_coordinates(zone.geometry) <= 10
    assert scene.report["no_go"]["outside_imagery"] == "no_go"
    allowed = _scene(half_site, start_zones=starts, options={"outside_imagery": "allowed"})
    assert allowed.no_go_zones == []


def test_a_round_footprint_gives_few_vertices(make_tif: MakeTif) -> None:
    yy, xx = np.mgrid[0:400, 0:400]
    data = np.where((xx - 200) ** 2 + (yy - 200) ** 2 < 190**2, 90, 0).astype(np.uint8)
    path = make_tif(np.stack([data] * 3), transform=Affine(0.25, 0.0, X0, 0.0, -0.25, Y0 + 100), nodata=0)
    starts = _fc(_feature([_ring(45, 45, 55, 55)], name="pad"))
    scene = _scene(path, start_zones=starts, options={"outside_imagery": "no_go", "grid": 100})
    (zone,) = scene.no_go_zones
    disc = shapely.Point(50, 50).buffer(47.5, quad_segs=64)
    assert zone.geometry.covers(shapely.box(0, 0, 100, 100).difference(disc.buffer(0.6)))
    assert shapely.get_num_coordinates(zone.geometry) < 120  # the 0.25 m mask outline has thousands


def test_a_start_zone_inside_a_no_go_zone_is_refused_naming_both(site: Path) -> None:
    zones = _fc(_feature([_ring(0, 0, 30, 30)], name="burning block"))
    with pytest.raises(StartZoneInNoGoZoneError, match="start zone 'uav-pad' lies entirely inside") as ei:
        _scene(site, zones)
    assert ei.value.no_go_zones == ("burning block",) and ei.value.start_zone == "uav-pad"
    assert ei.value.robot_type == "uav"


def test_zones_that_block_every_start_zone_of_one_type(site: Path) -> None:
    starts = _fc(_feature([_ring(5, 5, 20, 20)], name="shared pad"))  # both types start here
    zones = _fc(_feature([_ring(0, 0, 30, 30)], name="debris", robot_types=["ugv"]))
    with pytest.raises(StartZonesBlockedError, match="'debris'.*every start zone of robot type 'ugv'") as ei:
        _scene(site, zones, start_zones=starts)
    assert ei.value.robot_type == "ugv" and ei.value.no_go_zones == ("debris",)


def test_a_wall_across_the_site_that_cuts_a_type_off_the_information(site: Path) -> None:
    wall = _fc(_feature([_ring(0, 45, 100, 55)], name="fire front", robot_types=["ugv"]))
    damage = _fc(_feature([_ring(40, 70, 60, 90)], label="destroyed"))  # north of the wall; starts are south
    with pytest.raises(UnreachableInformationError, match="'fire front'.*'ugv' can reach only") as ei:
        _scene(site, wall, damage=damage)
    assert ei.value.robot_type == "ugv" and ei.value.no_go_zones == ("fire front",)
    # the UAV flies over it; a UGV start zone north of the wall makes it fine too
    starts = _fc(*STARTS["features"], _feature([_ring(80, 80, 95, 95)], name="north gate", robot_types=["ugv"]))
    scene = _scene(site, wall, damage=damage, start_zones=starts)
    assert scene.report["no_go"]["reachable_fraction"]["ugv"] == pytest.approx(1.0)


def test_the_information_map_geotiff_has_a_closed_band(site: Path, tmp_path: Path) -> None:
    zones = _fc(
        _feature([_ring(30, 30, 70, 70)], name="fire"),
        _feature([_ring(0, 80, 50, 100)], name="harbour", robot_types=["ugv"]),  # open to UAVs
    )
    scene = _scene(site, zones)
    assert scene.report["no_go"]["closed_information_fraction"] == pytest.approx(0.16, abs=1e-6)
    path = scene.write_information_map(tmp_path / "info.tif")
    with rasterio.open(path) as ds:
        assert ds.count == 2 and ds.descriptions == ("information", "closed")
        info, closed = ds.read(1), ds.read(2)
    # 2 m cells, file row 0 north: the fire covers rows / cols 15..34, the harbour is not closed to all
    assert closed[15:35, 15:35].min() == 1.0 and closed.sum() == pytest.approx(400.0)
    assert info.sum() == pytest.approx(1.0, abs=1e-5)


def test_the_check_before_the_job_sees_the_same_conflicts(site: Path) -> None:
    starts = geo.parse_start_zones(STARTS)
    bounds = (X0, Y0, X0 + 100, Y0 + 100)
    inside = parse_no_go_zones(_fc(_feature([_ring(0, 0, 30, 30)], name="burning block")))
    with pytest.raises(StartZoneInNoGoZoneError, match="'uav-pad'"):
        check_start_zones(starts, inside, TEAM, raster_crs="EPSG:32615", raster_bounds=bounds)
    ll = parse_no_go_zones(_fc(_lonlat(_feature([_ring(75, 0, 100, 30)], name="yard", robot_types=["ugv"])), utm=False))
    with pytest.raises(NoGoZoneError, match="'ugv-gate' lies entirely inside no-go zone\\(s\\) \\['yard'\\]"):
        check_start_zones(starts, ll, TEAM, raster_crs="EPSG:32615", raster_bounds=bounds)
    obstacles = [shapely.box(X0 + 75, Y0, X0 + 100, Y0 + 30)]
    with pytest.raises(StartZoneInNoGoZoneError, match=OBSTACLES):
        check_start_zones(
            starts, [], TEAM, raster_crs="EPSG:32615", raster_bounds=bounds, obstacles=obstacles, obstacle_types=["ugv"]
        )
    assert check_start_zones(starts, ll[:0], TEAM, raster_crs="EPSG:32615", raster_bounds=bounds) == []


def test_a_real_plan_keeps_out_of_concave_zones_with_holes_exactly() -> None:
    """The WebODM orthophoto: an L-shaped fire with an unburnt courtyard (a hole) closed to all, a debris
    field of two parts closed to the UGV. Checked in the mosaic's CRS against the input polygons moved there
    by pyproj (not through geo), 0.5 m tolerance: no sample inside, no step across."""
    requires_shared()
    ortho = REAL / "webodm" / "orthophoto.tif"
    info = geo.inspect_raster(ortho)
    left, bottom, right, top = info.bounds
    wdt, hgt = right - left, top - bottom
    to_ll = Transformer.from_crs(info.crs, "EPSG:4326", always_xy=True)

    def ring(*fxy: tuple[float, float]) -> list[list[float]]:
        pts = [(left + fx * wdt, bottom + fy * hgt) for fx, fy in (*fxy, fxy[0])]
        return [list(to_ll.transform(x, y)) for x, y in pts]

    fire = [
        ring((0.35, 0.45), (0.65, 0.45), (0.65, 0.6), (0.5, 0.6), (0.5, 0.8), (0.35, 0.8)),
        ring((0.4, 0.5), (0.45, 0.5), (0.45, 0.55), (0.4, 0.55)),
    ]
    debris = [
        [ring((0.7, 0.6), (0.8, 0.6), (0.8, 0.7), (0.7, 0.7))],
        [ring((0.55, 0.25), (0.62, 0.25), (0.62, 0.35), (0.55, 0.35))],
    ]
    zones = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"name": "fire"}, "geometry": {"type": "Polygon", "coordinates": fire}},
            {
                "type": "Feature",
                "properties": {"name": "debris", "robot_types": ["ugv"]},
                "geometry": {"type": "MultiPolygon", "coordinates": debris},
            },
        ],
    }
    starts = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "pad"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [ring((0.3, 0.25), (0.4, 0.25), (0.4, 0.35), (0.3, 0.35))],
                },
            }
        ],
    }
    scene = geo.build_scene(
        ortho,
        start_zones=starts,
        team_names=TEAM,
        no_go_zones=zones,
        options=geo.SceneOptions(grid=32, fill_value=255, fill_tolerance=5),
    )
    team = [
        {"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 3.0}},
        {"name": "ugv", "count": 1, "motion": {"model": "integrator", "max_speed": 1.5}},
    ]
    spec = geo.scene_to_problem(
        scene, team, method="multi_random", horizon_steps=41, dt=1.0, seed=1, options={"max_iterations": 40}
    )
    assert {z.name for z in spec.no_go_zones} == {"fire", "debris (part 1)", "debris (part 2)", OUTSIDE_IMAGERY}
    result = planner.plan_spec(spec)
    assert result.success, result.message
    to_crs = Transformer.from_crs("EPSG:4326", info.crs, always_xy=True)

    def in_crs(geometry: dict[str, Any]) -> Any:
        return shapely.transform(
            shapely.geometry.shape(geometry), lambda a: np.column_stack(to_crs.transform(a[:, 0], a[:, 1]))
        )

    cores = {
        f["properties"]["name"]: (f["properties"].get("robot_types"), in_crs(f["geometry"]).buffer(-0.5))
        for f in zones["features"]
    }
    assert cores["fire"][1].interiors  # the courtyard is a hole, allowed ground
    for tr in result.trajectories:
        xy = scene.georef.domain_to_crs(np.asarray(tr.positions))
        steps = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
        for name, (types, core) in cores.items():
            if types is not None and tr.type_name not in types:
                continue
            assert not shapely.intersects(core, shapely.points(xy)).any(), f"{tr.type_name} sample in {name}"
            assert not shapely.intersects(core, steps).any(), f"{tr.type_name} step across {name}"


@pytest.mark.parametrize("tolerance", [1e-6, 0.1, None])
def test_the_webodm_collar_zone_is_simplified_and_the_start_area_survives(tolerance: float | None) -> None:
    """The WebODM octagon (white corners as no imagery): the zone's mask outline has hundreds of vertices at a
    tolerance near 0, tens at the default; with any tolerance the footprint start area is kept (rounding a
    spike the clip left used to make its ring self-intersect and drop it)."""
    requires_shared()
    opts = geo.SceneOptions(grid=32, fill_value=255, fill_tolerance=5, outside_imagery_tolerance_m=tolerance)
    scene = geo.build_scene(REAL / "webodm" / "orthophoto.tif", team_names=["uav"], options=opts)
    (zone,) = scene.report["no_go"]["zones"]
    assert (zone["vertices"] > 150) if tolerance == 1e-6 else (zone["vertices"] < 100 if tolerance is None else True)
    regions = shapely.union_all([shapely.Polygon(r) for r in scene.candidates["uav"].regions])
    assert regions.area > 0.7 * scene.footprint_geometry.area
    assert not regions.intersects(scene.no_go_zones[0].geometry)
