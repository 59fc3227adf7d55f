"""Exporters for field teams: QGroundControl ``.plan`` / ``QGC WPL 110`` (one per vehicle), KML 2.2, GPX 1.1,
GeoPackage layers.

All of them start from the georeferenced plan of :func:`geo.plan_to_geojson` (lon/lat WGS84), so they
agree with the GeoJSON to the 7th decimal. The builders here are pure (they return dicts / strings /
arrays); :func:`geo.io.write_geopackage` writes the GeoPackage.

Waypoints: a trajectory sampled every ``dt`` seconds has far more points than an autopilot mission
wants; :func:`waypoints` keeps the vertices of a Douglas-Peucker simplification (tolerance in metres,
default 0.5 m), capped at ``max_waypoints`` by uniform thinning, always keeping the start and the end.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import shapely

from geo.output import DECIMALS, plan_to_geojson
from geo.scene import Scene

if TYPE_CHECKING:  # the planner's types only: geo builds plans' outputs, it never runs the planner
    from planner import PlanResult
    from planner.spec import ProblemSpec

QGC_WAYPOINT, QGC_TAKEOFF, QGC_LAND, QGC_RTL = 16, 22, 21, 20
FIRMWARE = {"px4": 12, "ardupilot": 3}
VEHICLE = {"quad": 2, "rover": 10}
KML_NS = "http://www.opengis.net/kml/2.2"
GPX_NS = "http://www.topografix.com/GPX/1/1"


def waypoints(positions: npt.ArrayLike, *, tolerance_m: float = 0.5, max_waypoints: int = 200) -> npt.NDArray[np.int64]:
    """Indices of the trajectory samples kept as waypoints (domain metres in, first and last kept).

    Parameters
    ----------
    positions
        ``(T, 2)`` domain metres.
    tolerance_m
        Douglas-Peucker tolerance in metres (0 keeps every sample).
    max_waypoints
        Upper bound on the number kept (at least 2).
    """
    pos = np.asarray(positions, dtype=np.float64)
    n = len(pos)
    if n <= 2:
        return np.arange(n)
    if tolerance_m > 0:
        simple = np.asarray(shapely.LineString(pos).simplify(tolerance_m, preserve_topology=False).coords)
        # map simplified vertices back to sample indices (they are a subset of the samples, in order)
        idx: list[int] = []
        j = 0
        for v in simple:
            while j < n and not np.array_equal(pos[j], v):
                j += 1
            if j < n:
                idx.append(j)
        keep = np.unique(np.asarray([0, *idx, n - 1], dtype=np.int64))
    else:
        keep = np.arange(n)
    cap = max(2, int(max_waypoints))
    if len(keep) > cap:
        sel = np.unique(np.round(np.linspace(0, len(keep) - 1, cap)).astype(np.int64))
        keep = keep[sel]
    return keep


def _robots(scene: Scene, spec: ProblemSpec, result: PlanResult) -> list[dict[str, Any]]:
    """One entry per robot: properties, lon/lat coordinates, times and the motion of its type."""
    geo_plan = plan_to_geojson(scene, spec, result)
    motions = {t.name: t.motion for t in spec.team}
    out = []
    for f, tr in zip(geo_plan["trajectories"]["features"], result.trajectories, strict=True):
        out.append(
            {
                "props": f["properties"],
                "coords": f["geometry"]["coordinates"],
                "positions": np.asarray(tr.positions, dtype=np.float64),
                "motion": motions.get(tr.type_name),
            }
        )
    return out


def _name(props: dict[str, Any]) -> str:
    return f"robot-{props['robot_index']}-{props['robot_type']}"


def _qgc_item(jump_id: int, cmd: int, lat: float, lon: float, alt: float, hold_s: float = 0.0) -> dict[str, Any]:
    """One QGC ``SimpleItem``: params ``[hold_s, accept_radius_m, 0, yaw, lat, lon, alt]``, frame 3."""
    return {
        "type": "SimpleItem",
        "autoContinue": True,
        "command": cmd,
        "doJumpId": jump_id,
        "frame": 3,
        "params": [hold_s, 1.0 if cmd == QGC_WAYPOINT else 0.0, 0, None, lat, lon, alt],
        "AMSLAltAboveTerrain": None,
        "Altitude": alt,
        "AltitudeMode": 1,
    }


def qgc_plans(
    scene: Scene,
    spec: Any,
    result: Any,
    *,
    altitude_m: float = 30.0,
    firmware: str = "px4",
    tolerance_m: float = 0.5,
    max_waypoints: int = 200,
    ground_station: str = "ergosar",
) -> dict[str, dict[str, Any]]:
    """QGroundControl ``.plan`` documents, one per vehicle, keyed by file name (``robot-<i>-<type>.plan``).

    Integrator robots are flown as quadrotors (takeoff, waypoints at ``altitude_m`` relative to home,
    land); diff-drive robots as rovers (waypoints at altitude 0, no takeoff / land). Waypoint params are
    ``[hold_s, accept_radius_m, 0, yaw (null), lat, lon, alt]`` (lat before lon, frame 3 = relative
    altitude); the home position is the start.
    """
    fw = FIRMWARE[firmware]
    plans: dict[str, dict[str, Any]] = {}
    for r in _robots(scene, spec, result):
        props, coords, motion = r["props"], r["coords"], r["motion"]
        rover = getattr(motion, "model", "integrator") == "diff_drive"
        speed = float(getattr(motion, "max_speed", 5.0))
        alt = 0.0 if rover else float(altitude_m)
        keep = waypoints(r["positions"], tolerance_m=tolerance_m, max_waypoints=max_waypoints)
        lon0, lat0 = coords[0]
        items: list[dict[str, Any]] = []
        if not rover:
            items.append(_qgc_item(len(items) + 1, QGC_TAKEOFF, lat0, lon0, alt))
        for k in keep:
            lon, lat = coords[int(k)]
            items.append(_qgc_item(len(items) + 1, QGC_WAYPOINT, lat, lon, alt))
        if not rover:
            lon, lat = coords[-1]
            items.append(_qgc_item(len(items) + 1, QGC_LAND, lat, lon, 0.0))
        plans[_name(props) + ".plan"] = {
            "fileType": "Plan",
            "version": 1,
            "groundStation": ground_station,
            "mission": {
                "version": 2,
                "firmwareType": fw,
                "vehicleType": VEHICLE["rover" if rover else "quad"],
                "cruiseSpeed": speed,
                "hoverSpeed": speed,
                "globalPlanAltitudeMode": 1,
                "plannedHomePosition": [lat0, lon0, 0],
                "items": items,
            },
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
        }
    return plans


def qgc_wpl(plan: dict[str, Any]) -> str:
    """A QGroundControl ``.plan`` document (from :func:`qgc_plans`) as ``QGC WPL 110`` text waypoints.

    Line 0 is the home position; each item becomes ``index, current, frame, command, p1, p2, p3, p4, lat,
    lon, alt, autocontinue`` separated by tabs (the format pymavlink's ``MAVWPLoader`` reads).
    """
    m = plan["mission"]
    lat0, lon0, alt0 = m["plannedHomePosition"]
    lines = ["QGC WPL 110", f"0\t1\t0\t{QGC_WAYPOINT}\t0\t0\t0\t0\t{lat0}\t{lon0}\t{alt0}\t1"]
    for i, it in enumerate(m["items"], start=1):
        p1, p2, p3, p4, lat, lon, alt = it["params"]
        p4 = 0 if p4 is None else p4
        lines.append(
            f"{i}\t0\t{it['frame']}\t{it['command']}\t{p1}\t{p2}\t{p3}\t{p4}\t{lat}\t{lon}\t{alt}\t"
            f"{1 if it['autoContinue'] else 0}"
        )
    return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    return f"{v:.{DECIMALS}f}".rstrip("0").rstrip(".")


def to_kml(scene: Scene, spec: ProblemSpec, result: PlanResult, *, altitude_m: float = 0.0) -> str:
    """A KML 2.2 document: one ``Placemark/LineString`` per robot (``lon,lat,alt``) and one start Point each."""
    ET.register_namespace("", KML_NS)
    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = ET.SubElement(kml, f"{{{KML_NS}}}Document")
    ET.SubElement(doc, f"{{{KML_NS}}}name").text = "ergosar plan"
    for r in _robots(scene, spec, result):
        props = r["props"]
        for kind in ("path", "start"):
            pm = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
            ET.SubElement(pm, f"{{{KML_NS}}}name").text = f"{_name(props)} {kind}"
            ET.SubElement(
                pm, f"{{{KML_NS}}}description"
            ).text = (
                f"robot_type={props['robot_type']}; start_zone={props['start_zone']}; duration_s={props['t_s'][-1]}"
            )
            coords = r["coords"] if kind == "path" else r["coords"][:1]
            geom = ET.SubElement(pm, f"{{{KML_NS}}}{'LineString' if kind == 'path' else 'Point'}")
            ET.SubElement(geom, f"{{{KML_NS}}}coordinates").text = " ".join(
                f"{_fmt(lon)},{_fmt(lat)},{_fmt(altitude_m)}" for lon, lat in coords
            )
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(kml, encoding="unicode") + "\n"


def to_gpx(
    scene: Scene, spec: ProblemSpec, result: PlanResult, *, tolerance_m: float = 0.5, max_waypoints: int = 500
) -> str:
    """A GPX 1.1 document with one ``rte`` per robot (``rtept`` at the kept waypoints, lat/lon attributes)."""
    ET.register_namespace("", GPX_NS)
    gpx = ET.Element(f"{{{GPX_NS}}}gpx", {"version": "1.1", "creator": "ergosar"})
    for r in _robots(scene, spec, result):
        props = r["props"]
        rte = ET.SubElement(gpx, f"{{{GPX_NS}}}rte")
        ET.SubElement(rte, f"{{{GPX_NS}}}name").text = _name(props)
        ET.SubElement(rte, f"{{{GPX_NS}}}desc").text = f"start_zone={props['start_zone']}"
        ET.SubElement(rte, f"{{{GPX_NS}}}type").text = str(props["robot_type"])
        for k in waypoints(r["positions"], tolerance_m=tolerance_m, max_waypoints=max_waypoints):
            lon, lat = r["coords"][int(k)]
            pt = ET.SubElement(rte, f"{{{GPX_NS}}}rtept", {"lat": _fmt(lat), "lon": _fmt(lon)})
            ET.SubElement(pt, f"{{{GPX_NS}}}name").text = f"t={props['t_s'][int(k)]:g}s"
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(gpx, encoding="unicode") + "\n"


def geopackage_layers(scene: Scene, spec: ProblemSpec, result: PlanResult) -> dict[str, dict[str, Any]]:
    """Layers for a GeoPackage in the scene's working CRS (metres): trajectories, starts, start regions.

    Returns ``{layer: {"geometry": WKB array, "fields": {name: array}, "geometry_type": str, "crs": str}}``
    for :func:`geo.io.write_geopackage`.
    """
    robots = _robots(scene, spec, result)
    to_crs = scene.georef.domain_to_crs
    lines = [shapely.LineString(to_crs(r["positions"])) for r in robots]
    starts = [shapely.Point(to_crs(r["positions"][0])) for r in robots]
    fields = {
        "robot_type": np.asarray([r["props"]["robot_type"] for r in robots], dtype=object),
        "robot_index": np.asarray([r["props"]["robot_index"] for r in robots], dtype=np.int64),
        "start_zone": np.asarray([r["props"]["start_zone"] or "" for r in robots], dtype=object),
        "duration_s": np.asarray([float(r["props"]["t_s"][-1]) for r in robots], dtype=np.float64),
    }
    regions, rtype, rzone = [], [], []
    for name, tc in scene.candidates.items():
        for ring, zn in zip(tc.regions, tc.region_zones, strict=True):
            regions.append(shapely.Polygon(to_crs(np.asarray(ring))))
            rtype.append(name)
            rzone.append(zn)
    layers: dict[str, dict[str, Any]] = {
        "trajectories": {"geometry": shapely.to_wkb(lines), "fields": fields, "geometry_type": "LineString"},
        "starts": {"geometry": shapely.to_wkb(starts), "fields": dict(fields), "geometry_type": "Point"},
    }
    if regions:
        layers["start_regions"] = {
            "geometry": shapely.to_wkb(regions),
            "fields": {"robot_type": np.asarray(rtype, dtype=object), "start_zone": np.asarray(rzone, dtype=object)},
            "geometry_type": "Polygon",
        }
    for layer in layers.values():
        layer["crs"] = scene.georef.crs
    return layers
