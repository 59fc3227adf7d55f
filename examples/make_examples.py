"""Regenerate the example inputs and the CRASAR / xBD test fixtures from the real data in ../shared.

Run from the repository root: ``.venv/bin/python examples/make_examples.py``. Every output is derived from
the real files in ``../shared/data/real`` (nothing is invented except the start zones, which are drawn by
hand on the imagery, and the Atlanta damage labels, which follow the rule in ``examples/README.md``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import shapely
from shapely.geometry import mapping, shape

from geo.georef import transform_xy
from geo.io import write_canvas

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real"
EX = ROOT / "examples"
FIX = ROOT / "tests" / "data" / "geo"


def _round(obj: Any, nd: int = 7) -> Any:
    if isinstance(obj, float):
        return round(obj, nd)
    if isinstance(obj, (list, tuple)):
        return [_round(v, nd) for v in obj]
    if isinstance(obj, dict):
        return {k: _round(v, nd) for k, v in obj.items()}
    return obj


def _write(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")


def _zones_from_pixels(
    tif: Path, zones: list[tuple[str, list[str] | None, list[tuple[float, float]]]]
) -> dict[str, Any]:
    """Zones drawn in pixel (col, row) coordinates of ``tif`` -> CRS84 GeoJSON (a single pair = a Point)."""
    with rasterio.open(tif) as ds:
        t, crs = ds.transform, ds.crs.to_string()
    feats = []
    for name, types, px in zones:
        xy = np.array([t @ p for p in px])
        ll = transform_xy(crs, "EPSG:4326", xy)
        if len(px) == 1:
            geom: dict[str, Any] = {"type": "Point", "coordinates": ll[0].tolist()}
        else:
            ring = ll.tolist() + [ll[0].tolist()]
            geom = {"type": "Polygon", "coordinates": [ring]}
        props: dict[str, Any] = {"name": name}
        if types is not None:
            props["robot_types"] = types
        feats.append({"type": "Feature", "properties": props, "geometry": _round(geom)})
    return {"type": "FeatureCollection", "features": feats}


def webodm() -> None:
    """Start zones drawn on the WebODM park's roads and parking lot (pixel coordinates)."""
    tif = REAL / "webodm" / "orthophoto.tif"
    zones = _zones_from_pixels(
        tif,
        [
            ("parking-lot", ["uav", "ugv"], [(146, 126), (174, 116), (181, 128), (153, 141)]),
            ("park-road", ["uav"], [(10, 160), (134, 32), (143, 40), (17, 170)]),
            ("junction", None, [(93, 99), (117, 99), (117, 111), (93, 111)]),
            ("lower-lot", ["ugv"], [(99, 162), (114, 162), (114, 177), (99, 177)]),
            ("truck", ["uav"], [(160, 134)]),
        ],
    )
    _write(EX / "webodm" / "start_zones.geojson", zones)


def atlanta_labels() -> list[str]:
    """Damage by a simulated tornado track: distance of each footprint's centroid to a line."""
    src = json.loads((REAL / "atlanta" / "buildings.geojson").read_text())
    geoms = [shape(f["geometry"]) for f in src["features"]]
    # track: from the chip's north-west corner area towards the south-east, through (733826, 3724914)
    p0, d = np.array([733826.0, 3724914.0]), np.array([np.cos(np.radians(-35)), np.sin(np.radians(-35))])
    labels = []
    for g in geoms:
        c = np.array(g.centroid.coords[0]) - p0
        dist = abs(c[0] * d[1] - c[1] * d[0])
        labels.append(
            "destroyed" if dist < 40 else "major damage" if dist < 80 else "minor damage" if dist < 130 else "no damage"
        )
    return labels


def atlanta() -> None:
    """Atlanta: rule-labelled damage GeoJSON (legacy crs member), zones, CRASAR and xBD fixtures."""
    src = json.loads((REAL / "atlanta" / "buildings.geojson").read_text())
    labels = atlanta_labels()
    feats = [
        {
            "type": "Feature",
            "properties": {"osm_id": f["properties"]["osm_id"], "damage": lab},
            "geometry": f["geometry"],
        }
        for f, lab in zip(src["features"], labels, strict=True)
    ]
    out = {"type": "FeatureCollection", "crs": src["crs"], "features": feats}
    _write(EX / "atlanta" / "damage.geojson", out)
    tif = REAL / "atlanta" / "panchromatic.tif"
    _write(
        EX / "atlanta" / "start_zones.geojson",
        _zones_from_pixels(
            tif,
            [
                ("north-west-staging", None, [(10, 10), (120, 10), (120, 90), (10, 90)]),
                ("south-east-staging", ["ugv"], [(780, 800), (890, 800), (890, 890), (780, 890)]),
            ],
        ),
    )
    # CRASAR-U-DROIDs and xBD fixtures from the same real footprints
    with rasterio.open(tif) as ds:
        inv = ~ds.transform
    crasar, xbd_ll, xbd_xy = [], [], []
    for i, (f, lab) in enumerate(zip(src["features"], labels, strict=True)):
        ring = np.asarray(f["geometry"]["coordinates"][0], dtype=float)
        px = np.array([inv @ tuple(p) for p in ring])
        ll = transform_xy("EPSG:32616", "EPSG:4326", ring)
        crasar.append(
            {
                "id": f"atl-{i}",
                "building_id": str(f["properties"]["osm_id"]),
                "label": lab,
                "payload_version": "2.0",
                "source": "Microsoft",
                "pixels": [{"x": round(float(x), 3), "y": round(float(y), 3)} for x, y in px],
                "EPSG:4326": [{"lat": round(float(b), 8), "lon": round(float(a), 8)} for a, b in ll],
            }
        )
        props = {"feature_type": "building", "subtype": lab.replace(" ", "-"), "uid": f"atl-{i}"}
        xbd_ll.append({"properties": props, "wkt": shapely.Polygon(np.round(ll, 8)).wkt})
        xbd_xy.append({"properties": props, "wkt": shapely.Polygon(np.round(px, 3)).wkt})
    _write(FIX / "atlanta_crasar.geo.tif.json", crasar)
    _write(
        FIX / "atlanta_xbd.json",
        {"metadata": {"img_name": "panchromatic.tif"}, "features": {"lng_lat": xbd_ll, "xy": xbd_xy}},
    )


def alexandria() -> None:
    """Alexandria: start zones on two streets of the DSM."""
    tif = REAL / "alexandria" / "dsm.tif"
    _write(
        EX / "alexandria" / "start_zones.geojson",
        _zones_from_pixels(
            tif,
            [
                ("west-street", None, [(8, 40), (22, 40), (22, 250), (8, 250)]),
                ("south-street", ["ugv"], [(30, 244), (270, 244), (270, 254), (30, 254)]),
            ],
        ),
    )


def lahaina() -> None:
    """Lahaina: a blank canvas GeoTIFF in UTM 4N over the labels' bounds, and start zones."""
    src = json.loads((REAL / "lahaina" / "damage_labels.geojson").read_text())
    geoms = [shape(f["geometry"]) for f in src["features"]]
    b = np.array([g.bounds for g in geoms])
    ll = np.array([[b[:, 0].min(), b[:, 1].min()], [b[:, 2].max(), b[:, 3].max()]])
    xy = transform_xy("EPSG:4326", "EPSG:32604", ll)
    res = 10.0
    left, bottom = np.floor(xy[0] / res) * res - 50
    right, top = np.ceil(xy[1] / res) * res + 50
    out = EX / "lahaina" / "canvas.tif"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_canvas(out, (float(left), float(bottom), float(right), float(top)), "EPSG:32604", res, value=128)
    centre = shapely.box(*ll.ravel()).centroid
    zone = shapely.Point(centre.x, centre.y).buffer(0.0015, 4)
    coast = shapely.box(ll[0, 0] + 0.001, ll[0, 1] + 0.001, ll[0, 0] + 0.004, ll[0, 1] + 0.004)
    _write(
        EX / "lahaina" / "start_zones.geojson",
        {
            "type": "FeatureCollection",
            "features": [
                {"type": "Feature", "properties": {"name": "centre"}, "geometry": _round(mapping(zone))},
                {
                    "type": "Feature",
                    "properties": {"name": "south-west", "robot_types": ["ugv"]},
                    "geometry": _round(mapping(coast)),
                },
            ],
        },
    )


if __name__ == "__main__":
    webodm()
    atlanta()
    alexandria()
    lahaina()
