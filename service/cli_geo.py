"""``ergosar prepare`` and ``ergosar plan-site``: from site files to a planning problem and a georeferenced plan.

``prepare`` writes ``DIR/information_map.tif``, ``DIR/candidates.geojson``, ``DIR/problem.json`` (and
``DIR/report.json``); ``plan-site`` does the same, runs the planner and writes ``DIR/trajectories.geojson``,
``DIR/starts.geojson``, ``DIR/plan.json`` and, unless ``--export none``, ``DIR/qgc/robot-<i>-<type>.plan``,
``DIR/plan.kml``, ``DIR/plan.gpx`` and ``DIR/plan.gpkg``.

A team file (JSON, or YAML for ``.yaml`` / ``.yml``) is either a list of team entries (``name``, ``count``,
``motion``, optional ``sensor``) or an object with ``team`` and optionally ``method``, ``horizon_steps``,
``dt``, ``seed``, ``n_coefficients``, ``options`` (solver options) and, for method ``fixed``, ``starts``
(domain metres) or ``starts_wgs84`` (``[lon, lat]`` per robot); command-line flags override it.
Without ``--team``, ``prepare`` uses one integrator robot (5 m/s) per robot type named by the start zones
(``uav`` when they name none).

Exit codes: 0 done, 1 the planner did not succeed, 2 bad input (the message says what to fix).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from pydantic import ValidationError

DEFAULT_ROBOT: dict[str, Any] = {"count": 1, "motion": {"model": "integrator", "max_speed": 5.0}}
"""Team entry used per robot type when ``prepare`` gets no ``--team``."""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--orthomosaic", type=Path, required=True, help="orthomosaic GeoTIFF (projected or lon/lat)")
    p.add_argument("--damage", type=Path, default=None, help="damage polygons: CRASAR JSON, GeoJSON or xBD JSON")
    p.add_argument("--start-zones", type=Path, default=None, help="start zones GeoJSON (robot_types, name)")
    p.add_argument("--out", type=Path, required=True, help="output directory (created)")
    p.add_argument("--grid", type=int, default=None, help="planning cells on the long side (default 256)")
    p.add_argument("--label-property", default=None, help="GeoJSON property holding the damage label")
    p.add_argument("--smoothing-m", type=float, default=None, help="Gaussian smoothing of the damage, metres")
    p.add_argument("--fill-value", type=float, default=None, help="colour value meaning 'no imagery' (e.g. 255)")
    p.add_argument("--fill-tolerance", type=float, default=None, help="tolerance of --fill-value")
    p.add_argument("--method", default=None, help="start-location method (default multi_optimized)")
    p.add_argument("--horizon-steps", type=int, default=None, help="samples per robot (default 600)")
    p.add_argument("--dt", type=float, default=None, help="seconds between samples (default 1)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    p.add_argument("--max-iterations", type=int, default=None, help="solver iterations (finest level)")


def register(sub: Any) -> None:
    """Add the ``prepare`` and ``plan-site`` sub-commands."""
    p = sub.add_parser("prepare", help="orthomosaic + damage + start zones -> information map and problem file")
    _common(p)
    p.add_argument("--team", type=Path, default=None, help="team file, JSON or YAML")
    p.set_defaults(func=run_prepare)
    q = sub.add_parser("plan-site", help="prepare, plan and georeference the trajectories (GeoJSON)")
    _common(q)
    q.add_argument("--team", type=Path, required=True, help="team file, JSON or YAML")
    q.add_argument(
        "--export",
        default="qgc,kml,gpx,gpkg",
        help="extra formats besides GeoJSON, comma-separated: qgc (one .plan per vehicle), kml, gpx, gpkg; "
        "'none' for GeoJSON only",
    )
    q.add_argument("--altitude-m", type=float, default=30.0, help="flight altitude of aerial robots (QGC / KML)")
    q.set_defaults(func=run_plan_site)


def _fail(cmd: str, msg: str) -> int:
    print(f"ergosar {cmd}: {msg}", file=sys.stderr)
    return 2


def _team_doc(args: argparse.Namespace, zone_names: list[str]) -> dict[str, Any]:
    from geo.io import read_team_file

    if args.team is None:
        names = zone_names or ["uav"]
        doc: dict[str, Any] = {"team": [{"name": n, **DEFAULT_ROBOT} for n in names]}
    else:
        raw = read_team_file(args.team)
        if isinstance(raw, list):
            doc = {"team": raw}
        elif isinstance(raw, dict) and isinstance(raw.get("team"), list):
            doc = dict(raw)
        else:
            raise ValueError(f"{args.team.name}: a team file is a list of team entries or an object with 'team'")
    for key, flag in (("method", "method"), ("horizon_steps", "horizon_steps"), ("dt", "dt"), ("seed", "seed")):
        if getattr(args, flag) is not None:
            doc[key] = getattr(args, flag)
    if args.max_iterations is not None:
        doc["options"] = {**(doc.get("options") or {}), "max_iterations": args.max_iterations}
    return doc


def _starts(doc: dict[str, Any], scene: Any) -> Any:
    """``starts`` (domain metres) or ``starts_wgs84`` (``[lon, lat]`` per robot) of the team file."""
    if doc.get("starts_wgs84") is not None:
        return scene.georef.wgs84_to_domain(doc["starts_wgs84"]).tolist()
    return doc.get("starts")


def _prepare(cmd: str, args: argparse.Namespace) -> tuple[Any, Any, list[Any]] | int:
    """Build the scene and the problem and write the prepare outputs; an int is an exit code."""
    import geo
    from geo.errors import GeoError
    from geo.io import read_json_file, write_json_file
    from planner import PlannerError, format_validation_error

    try:
        damage = read_json_file(args.damage) if args.damage is not None else None
        zones = read_json_file(args.start_zones) if args.start_zones is not None else None
        opts: dict[str, Any] = {
            "grid": args.grid,
            "label_property": args.label_property,
            "smoothing_m": args.smoothing_m,
            "fill_value": args.fill_value,
            "fill_tolerance": args.fill_tolerance,
        }
        options = geo.SceneOptions(**{k: v for k, v in opts.items() if v is not None})
        zone_names = geo.zones.zone_types(geo.parse_start_zones(zones)) if zones is not None else []
        doc = _team_doc(args, zone_names)
        team = doc["team"]
        names = [t.get("name") for t in team if isinstance(t, dict)]
        scene = geo.build_scene(
            args.orthomosaic,
            damage=damage,
            start_zones=zones,
            team_names=[n for n in names if isinstance(n, str)],
            options=options,
        )
        spec = geo.scene_to_problem(
            scene,
            team,
            method=doc.get("method", "multi_optimized"),
            horizon_steps=int(doc.get("horizon_steps", 600)),
            dt=float(doc.get("dt", 1.0)),
            seed=int(doc.get("seed", 0)),
            n_coefficients=int(doc.get("n_coefficients", 10)),
            starts=_starts(doc, scene),
            options=doc.get("options"),
        )
    except ValidationError as exc:
        return _fail(cmd, f"invalid input: {format_validation_error(exc)}")
    except (GeoError, PlannerError, ValueError, OSError) as exc:
        return _fail(cmd, str(exc))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    scene.write_information_map(out / "information_map.tif")
    write_json_file(out / "candidates.geojson", scene.candidates_geojson())
    write_json_file(out / "problem.json", spec.model_dump(mode="json"))
    write_json_file(out / "report.json", scene.report, indent=1)
    print(f"ergosar {cmd}: {scene.report['message']}", file=sys.stderr)
    return scene, spec, list(team)


def run_prepare(args: argparse.Namespace) -> int:
    """Run ``ergosar prepare``; 0 on success, 2 on bad input."""
    res = _prepare("prepare", args)
    if isinstance(res, int):
        return res
    print(
        f"ergosar prepare: wrote information_map.tif, candidates.geojson, problem.json in {args.out}", file=sys.stderr
    )
    return 0


def _exports(
    out: Path, wanted: set[str], scene: Any, spec: Any, result: Any, altitude_m: float, team: list[Any]
) -> None:
    """Write ``layers.json`` (what ``ergosar export`` reads) and the wanted export formats."""
    from geo import export
    from geo.io import write_json_file, write_text_file
    from geo.layers import build_layers

    entries = []
    for t in team:  # --altitude-m for the aerial types whose entry sets no vehicle.altitude_m
        if isinstance(t, dict) and t.get("motion", {}).get("model") != "diff_drive":
            vehicle = {"altitude_m": altitude_m, **(t.get("vehicle") or {})}
            t = {**t, "vehicle": vehicle}
        entries.append(t)
    layers = build_layers(scene, spec, result, team=entries)
    write_json_file(out / "layers.json", layers.to_dict())
    if "qgc" in wanted:
        (out / "qgc").mkdir(exist_ok=True)
        for name, doc in export.qgc_plans(layers).items():
            write_json_file(out / "qgc" / name, doc, indent=1)
            write_text_file(out / "qgc" / (name.removesuffix(".plan") + ".waypoints"), export.qgc_wpl(doc))
    for fmt in ("kml", "gpx", "gpkg"):
        if fmt in wanted:
            export.write_export(layers, fmt, out)


def run_plan_site(args: argparse.Namespace) -> int:
    """Run ``ergosar plan-site``; 0 on success, 1 when the planner did not succeed, 2 on bad input."""
    import geo
    from geo.io import write_json_file
    from planner import PlannerError, plan_spec

    res = _prepare("plan-site", args)
    if isinstance(res, int):
        return res
    scene, spec, team = res
    try:
        result = plan_spec(spec)
    except PlannerError as exc:
        return _fail("plan-site", str(exc))
    out: Path = args.out
    (out / "plan.json").write_text(json.dumps(result.to_dict()))
    if result.status == "failed":
        print(f"ergosar plan-site: the planner failed: {result.message}", file=sys.stderr)
        return 1
    geoj = geo.plan_to_geojson(scene, spec, result)
    write_json_file(out / "trajectories.geojson", geoj["trajectories"])
    write_json_file(out / "starts.geojson", geoj["starts"])
    wanted = {f.strip() for f in str(args.export).split(",") if f.strip() and f.strip() != "none"}
    unknown = wanted - {"qgc", "kml", "gpx", "gpkg"}
    if unknown:
        return _fail("plan-site", f"unknown --export format(s) {sorted(unknown)}; use qgc, kml, gpx, gpkg")
    _exports(out, wanted, scene, spec, result, args.altitude_m, team)
    print(
        f"ergosar plan-site: {result.status}, ergodic metric {result.ergodic_metric:.4e} "
        f"(normalised {result.ergodic_metric_normalized:.4e}) -> "
        f"{out / 'trajectories.geojson'}",
        file=sys.stderr,
    )
    return 0 if result.success else 1
