"""The scene on tiny synthetic rasters: footprint, weights, orientation, start zones, geographic mosaics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import shapely

import geo
from geo.errors import EmptySceneError, InvalidGeometryError, NoStartZoneError
from geo.georef import transform_xy
from geo.zones import simple_parts

from .conftest import MakeTif

X0, Y0 = 500000.0, 4000000.0  # lower-left of the default 1 m rasters is (X0, Y0 + 10 - rows)


def _utm_fc(polys: list[tuple[list[tuple[float, float]], dict[str, Any]]]) -> dict[str, Any]:
    feats = [
        {
            "type": "Feature",
            "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in ring]]},
        }
        for ring, props in polys
    ]
    return {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "EPSG:32615"}},
        "features": feats,
    }


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


def _zone_lonlat(x0: float, y0: float, x1: float, y1: float, **props: Any) -> dict[str, Any]:
    ll = transform_xy("EPSG:32615", "EPSG:4326", np.array(_box(x0, y0, x1, y1)))
    return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ll.tolist()]}}


def _zones(*features: dict[str, Any]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": list(features)}


@pytest.fixture
def rgb4(make_tif: MakeTif) -> Path:
    # 4 x 4 px at 1 m: x in [X0, X0 + 4], y in [Y0 + 6, Y0 + 10]
    return make_tif(np.full((3, 4, 4), 90, dtype=np.uint8))


def test_information_map_by_hand_and_row_0_is_south(rgb4: Path) -> None:
    # a destroyed building covering exactly the south-west cell: domain [0, 1] x [0, 1]
    damage = _utm_fc([(_box(X0, Y0 + 6, X0 + 1, Y0 + 7), {"label": "destroyed"})])
    scene = geo.build_scene(rgb4, damage=damage, options=geo.SceneOptions(grid=4, background_weight=0.01))
    m = scene.information_map
    assert m.shape == (4, 4) and scene.domain == (4.0, 4.0)
    total = 16 * 0.01 + 1.0
    assert m[0, 0] == pytest.approx(1.01 / total)  # row 0 = south, column 0 = west
    assert m[3, 0] == pytest.approx(0.01 / total)
    assert m.sum() == pytest.approx(1.0)
    assert scene.report["damage"]["used"] == 1


def test_class_weights_order(make_tif: MakeTif) -> None:
    p = make_tif(np.zeros((1, 10, 50), dtype=np.uint8))  # x in [X0, X0 + 50], y in [Y0, Y0 + 10]
    labels = ["destroyed", "major damage", "minor damage", "un-classified", "no damage"]
    damage = _utm_fc(
        [(_box(X0 + 10 * i + 2, Y0 + 2, X0 + 10 * i + 8, Y0 + 8), {"label": lab}) for i, lab in enumerate(labels)]
    )
    scene = geo.build_scene(p, damage=damage, options=geo.SceneOptions(grid=50))
    mass = [scene.information_map[:, 10 * i : 10 * i + 10].sum() for i in range(5)]
    d, ma, mi, un, no = mass
    assert d > ma > mi > no and mi > un > no  # destroyed > major > minor > no damage, un-classified between
    w = geo.DEFAULT_DAMAGE_WEIGHTS
    assert w["destroyed"] > w["major_damage"] > w["minor_damage"] > w["unclassified"] > w["no_damage"] > 0


def test_alpha_footprint_zero_outside_and_candidates_inside(make_tif: MakeTif) -> None:
    a = np.full((4, 10, 20), 200, dtype=np.uint8)
    a[3, :, :10] = 0  # alpha: west half transparent
    p = make_tif(a, photometric="RGB", alpha="YES")
    scene = geo.build_scene(p, team_names=["uav"], options=geo.SceneOptions(grid=20))
    m = scene.information_map
    assert m.shape == (10, 20)
    assert m[:, :10].sum() == 0.0 and m[:, 10:].min() > 0 and m.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(m[:, 10:], 1 / 100)
    fp = scene.footprint_geometry
    assert fp.bounds[0] >= 10.0 - 1e-9  # the start set is the valid east half (shrunk by one mask pixel)
    (region,) = scene.candidates["uav"].regions
    assert min(x for x, _ in region) >= 10.0


def test_smoothing_keeps_mass_and_zero_outside(make_tif: MakeTif) -> None:
    a = np.ones((1, 20, 20), dtype=np.float32)
    a[0, :, :5] = -9999
    p = make_tif(a, nodata=-9999)
    damage = _utm_fc([(_box(X0 + 9, Y0 - 10 + 9, X0 + 11, Y0 - 10 + 11), {"label": "destroyed"})])
    sharp = geo.build_scene(p, damage=damage, options=geo.SceneOptions(grid=20))
    smooth = geo.build_scene(p, damage=damage, options=geo.SceneOptions(grid=20, smoothing_m=3.0))
    assert smooth.information_map.sum() == pytest.approx(1.0)
    assert smooth.information_map.max() < sharp.information_map.max()
    assert smooth.information_map[:, :5].sum() == 0.0


def test_damage_all_outside_is_an_error(rgb4: Path) -> None:
    damage = _utm_fc([(_box(X0 + 100, Y0, X0 + 110, Y0 + 10), {"label": "destroyed"})])
    with pytest.raises(EmptySceneError, match="none of the 1 damage polygons"):
        geo.build_scene(rgb4, damage=damage)


def test_all_zero_map_is_an_error(rgb4: Path) -> None:
    with pytest.raises(EmptySceneError, match="all zero"):
        geo.build_scene(rgb4, options=geo.SceneOptions(background_weight=0.0))


def test_fully_transparent_mosaic_is_an_error(make_tif: MakeTif) -> None:
    a = np.zeros((1, 8, 8), dtype=np.float32)
    p = make_tif(a, nodata=0)
    with pytest.raises(EmptySceneError, match="no valid pixels"):
        geo.build_scene(p)


def test_grid_never_finer_than_pixels_and_long_side_capped(make_tif: MakeTif) -> None:
    p = make_tif(np.zeros((1, 30, 60), dtype=np.uint8))
    assert geo.build_scene(p).information_map.shape == (30, 60)
    assert geo.build_scene(p, options=geo.SceneOptions(grid=20)).information_map.shape == (10, 20)


def test_information_map_geotiff_round_trip(rgb4: Path, tmp_path: Path) -> None:
    damage = _utm_fc([(_box(X0, Y0 + 6, X0 + 1, Y0 + 7), {"label": "destroyed"})])
    scene = geo.build_scene(rgb4, damage=damage, options=geo.SceneOptions(grid=4))
    out = scene.write_information_map(tmp_path / "info.tif")
    with rasterio.open(out) as ds:
        assert ds.crs.to_epsg() == 32615
        assert tuple(ds.transform)[:6] == (1.0, 0.0, X0, 0.0, -1.0, Y0 + 10)
        a = ds.read(1)
    assert a[3, 0] == pytest.approx(scene.information_map[0, 0], rel=1e-6)  # file row 3 = south = planner row 0
    assert a.sum() == pytest.approx(1.0, rel=1e-6)


def test_start_zones_per_type_and_errors(make_tif: MakeTif) -> None:
    p = make_tif(np.zeros((1, 10, 20), dtype=np.uint8))
    zones = _zones(
        _zone_lonlat(X0 + 1, Y0 + 1, X0 + 5, Y0 + 5, name="lot", robot_types=["ugv"]),
        _zone_lonlat(X0 + 12, Y0 + 2, X0 + 30, Y0 + 8, name="road"),  # crosses the east edge: clipped
    )
    scene = geo.build_scene(p, start_zones=zones, team_names=["uav", "ugv"])
    assert scene.candidates["uav"].region_zones == ["road"]
    assert sorted(scene.candidates["ugv"].region_zones) == ["lot", "road"]
    (road,) = scene.candidates["uav"].regions
    xs = [x for x, _ in road]
    assert max(xs) == pytest.approx(20.0, abs=1e-6) and min(xs) == pytest.approx(12.0, abs=1e-3)
    with pytest.raises(NoStartZoneError, match="'boat'") as exc:
        geo.build_scene(
            p,
            start_zones=_zones(_zone_lonlat(X0 + 1, Y0 + 1, X0 + 5, Y0 + 5, robot_types=["uav"])),
            team_names=["uav", "boat"],
        )
    assert exc.value.robot_type == "boat"
    outside = _zones(_zone_lonlat(X0 + 100, Y0, X0 + 110, Y0 + 10, name="far", robot_types=["uav"]))
    with pytest.raises(NoStartZoneError, match="outside the imagery"):
        geo.build_scene(p, start_zones=outside, team_names=["uav"])


def test_point_zone_becomes_a_candidate(make_tif: MakeTif) -> None:
    p = make_tif(np.zeros((1, 10, 20), dtype=np.uint8))
    lon, lat = transform_xy("EPSG:32615", "EPSG:4326", np.array([[X0 + 3.5, Y0 + 4.25]]))[0]
    zones = _zones(
        {"type": "Feature", "properties": {"name": "truck"}, "geometry": {"type": "Point", "coordinates": [lon, lat]}}
    )
    scene = geo.build_scene(p, start_zones=zones, team_names=["uav"])
    tc = scene.candidates["uav"]
    assert tc.point_zones == ["truck"] and tc.regions == []
    assert tc.points[0] == pytest.approx([3.5, 4.25], abs=1e-6)


def test_bad_start_zone_inputs_refused() -> None:
    with pytest.raises(InvalidGeometryError, match="FeatureCollection"):
        geo.parse_start_zones([1, 2])
    line = {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}}
    with pytest.raises(InvalidGeometryError, match="LineString"):
        geo.parse_start_zones(_zones(line))
    bad_types = _zone_lonlat(X0, Y0, X0 + 1, Y0 + 1, robot_types=[1, 2])
    with pytest.raises(InvalidGeometryError, match="robot_types"):
        geo.parse_start_zones(_zones(bad_types))
    far = {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [500000, 10]}}
    with pytest.raises(geo.errors.CRSError, match="lon/lat"):
        geo.parse_start_zones(_zones(far))


def test_simple_parts_of_a_polygon_with_holes_keep_the_area_and_exclude_the_holes() -> None:
    outer = shapely.box(0, 0, 10, 10)
    poly = outer.difference(shapely.box(2, 2, 4, 4)).difference(shapely.box(6, 5, 8, 8))
    parts = simple_parts(shapely.MultiPolygon([poly, shapely.box(20, 0, 21, 1)]))
    assert all(not p.interiors for p in parts)
    assert sum(p.area for p in parts) == pytest.approx(poly.area + 1.0)
    union = shapely.union_all(parts)
    assert not union.contains(shapely.Point(3, 3)) and not union.contains(shapely.Point(7, 6))
    assert all(p.exterior.is_ccw for p in parts)


def test_zone_with_a_hole_yields_simple_regions(make_tif: MakeTif) -> None:
    p = make_tif(np.zeros((1, 20, 20), dtype=np.uint8))  # y in [Y0 - 10, Y0 + 10]
    ring = _box(X0 + 2, Y0 - 8, X0 + 18, Y0 + 8)
    hole = _box(X0 + 6, Y0 - 4, X0 + 14, Y0 + 4)
    fc = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "EPSG:32615"}},
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "ring"},
                "geometry": {"type": "Polygon", "coordinates": [[list(q) for q in ring], [list(q) for q in hole]]},
            }
        ],
    }
    scene = geo.build_scene(p, start_zones=fc, team_names=["uav"])
    regions = [shapely.Polygon(r) for r in scene.candidates["uav"].regions]
    assert len(regions) >= 2 and all(r.is_valid for r in regions)
    assert sum(r.area for r in regions) == pytest.approx(16 * 16 - 8 * 8)
    assert not any(r.contains(shapely.Point(10, 10)) for r in regions)  # the hole's centre, in domain metres


def test_geographic_mosaic_is_regridded_to_utm(make_tif: MakeTif) -> None:
    from affine import Affine

    # 0.001 deg pixels at the equator near -93: about 111 m per pixel
    p = make_tif(
        np.zeros((1, 10, 10), dtype=np.uint8), crs="EPSG:4326", transform=Affine(0.001, 0, -93.005, 0, -0.001, 0.005)
    )
    scene = geo.build_scene(p, team_names=["uav"])
    assert scene.georef.crs == "EPSG:32615"
    w, h = scene.domain
    assert w == pytest.approx(1113, rel=0.01) and h == pytest.approx(1106, rel=0.01)
    assert scene.information_map.sum() == pytest.approx(1.0)
    assert scene.footprint.mean() > 0.9
    ll = scene.georef.domain_to_wgs84([[w / 2, h / 2]])[0]
    assert ll == pytest.approx([-93.0, 0.0], abs=2e-4)


def test_options_validation() -> None:
    with pytest.raises(ValueError, match="unknown damage class"):
        geo.SceneOptions(damage_weights={"terrible": 1.0})
    with pytest.raises(ValueError):
        geo.SceneOptions(grid=1)


def test_geographic_mosaic_crasar_pixels_agree_with_the_lonlat_rings(make_tif: MakeTif) -> None:
    from affine import Affine

    t = Affine(0.001, 0, -93.005, 0, -0.001, 0.005)
    p = make_tif(np.zeros((1, 10, 10), dtype=np.uint8), crs="EPSG:4326", transform=t)
    px = [(2, 1), (5, 1), (5, 3), (2, 3)]
    ll = [t @ q for q in px]
    item = {
        "label": "destroyed",
        "pixels": [{"x": x, "y": y} for x, y in px],
        "EPSG:4326": [{"lat": b, "lon": a} for a, b in ll],
    }
    by_pixels = geo.build_scene(p, damage=[item], options=geo.SceneOptions(grid=50))
    by_lonlat = geo.build_scene(p, damage=[item], options=geo.SceneOptions(grid=50, prefer_pixels=False))
    np.testing.assert_allclose(by_pixels.information_map, by_lonlat.information_map, atol=1e-12)
    # 3 x 2 pixels of 0.001 deg (about 334 m x 221 m), west and north of the centre; the grid stays at the
    # mosaic's 10 x 10 pixels (never finer)
    m = by_pixels.information_map
    hot = m > 10 * m.min()
    rows, cols = np.nonzero(hot)
    dx, dy = by_pixels.georef.cell_size_m
    assert (cols.max() - cols.min() + 1) * dx == pytest.approx(334, abs=2 * dx)
    assert (rows.max() - rows.min() + 1) * dy == pytest.approx(221, abs=2 * dy)
    ny, nx = m.shape
    assert cols.mean() < nx / 2 < rows.mean()  # row 0 is south: pixel rows 1-3 from the top are north


def test_label_table_label_property_and_weights_are_honoured(rgb4: Path) -> None:
    damage = _utm_fc(
        [
            (_box(X0, Y0 + 6, X0 + 1, Y0 + 7), {"state": "Flooded"}),  # south-west cell
            (_box(X0 + 3, Y0 + 9, X0 + 4, Y0 + 10), {"state": "destroyed"}),  # north-east cell
        ]
    )
    opts = geo.SceneOptions(
        grid=4,
        label_property="state",
        label_table={"flooded": "destroyed"},
        damage_weights={"destroyed": 2.0},
        background_weight=0.0,
    )
    scene = geo.build_scene(rgb4, damage=damage, options=opts)
    m = scene.information_map
    assert m[0, 0] == pytest.approx(0.5) and m[3, 3] == pytest.approx(0.5)
    assert scene.report["damage"]["classes"] == {"destroyed": 2}
    unknown = geo.build_scene(rgb4, damage=damage, options=geo.SceneOptions(grid=4, label_property="state"))
    assert unknown.report["damage"]["unknown_labels"] == {"Flooded": 1}
    assert "unknown labels" in unknown.report["message"]
