"""``ergosar prepare``: site files -> information map, candidate start sets and a planning-problem file.

Writes ``DIR/information_map.tif``, ``DIR/candidates.geojson``, ``DIR/problem.json`` and
``DIR/report.json``. A team file (JSON, or YAML for ``.yaml`` / ``.yml``) is either a list of team entries
(``name``, ``count``, ``motion``, optional ``sensor``) or an object with ``team`` and optionally ``method``,
``horizon_steps``, ``dt``, ``seed``, ``objective`` (default ``detection``), ``n_coefficients`` (default
``auto``), ``options`` (solver options) and, for method
``fixed``, ``starts`` (domain metres) or ``starts_wgs84`` (``[lon, lat]`` per robot); command-line flags
override it. Without ``--team``, one integrator robot (5 m/s) per robot type named by the start zones
(``uav`` when they name none).

Exit codes: 0 done, 2 bad input (the message says what to fix).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from ergosar.cli.options import Subparsers, add_site_options, fail

if TYPE_CHECKING:
    from geo import Scene
    from planner import ProblemSpec

DEFAULT_ROBOT: dict[str, Any] = {"count": 1, "motion": {"model": "integrator", "max_speed": 5.0}}
"""Team entry used per robot type when ``prepare`` gets no ``--team``."""
SITE_OBJECTIVE = "detection"
"""Objective of a site's problem when neither the team file nor ``--objective`` says (as the service)."""
SITE_N_COEFFICIENTS = "auto"
"""``n_coefficients`` of a site's problem when neither the team file nor ``--n-coefficients`` says."""


def register(sub: Subparsers) -> None:
    """Add the ``prepare`` sub-command."""
    p = sub.add_parser("prepare", help="orthomosaic + damage + start zones -> information map and problem file")
    add_site_options(p)
    p.add_argument("--team", type=Path, default=None, help="team file, JSON or YAML")
    p.set_defaults(func=run)


def team_document(args: argparse.Namespace, zone_names: list[str]) -> dict[str, Any]:
    """The team file of ``--team`` (or the default team) as an object, with the command-line overrides."""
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
    for key, flag in (
        ("method", "method"),
        ("horizon_steps", "horizon_steps"),
        ("dt", "dt"),
        ("seed", "seed"),
        ("objective", "objective"),
        ("n_coefficients", "n_coefficients"),
    ):
        if getattr(args, flag) is not None:
            doc[key] = getattr(args, flag)
    if args.max_iterations is not None:
        doc["options"] = {**(doc.get("options") or {}), "max_iterations": args.max_iterations}
    return doc


def fixed_starts(doc: dict[str, Any], scene: Scene) -> Any:
    """``starts`` (domain metres) or ``starts_wgs84`` (``[lon, lat]`` per robot) of the team file."""
    if doc.get("starts_wgs84") is not None:
        return scene.georef.wgs84_to_domain(doc["starts_wgs84"]).tolist()
    return doc.get("starts")


def prepare_site(cmd: str, args: argparse.Namespace) -> tuple[Scene, ProblemSpec] | int:
    """Build the scene and the problem and write the prepare outputs; an int is an exit code instead."""
    import geo
    from geo.errors import GeoError
    from geo.io import read_json_file, write_json_file
    from planner import PlannerError, format_validation_error

    geo.configure_gdal()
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
        doc = team_document(args, zone_names)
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
            n_coefficients=doc.get("n_coefficients", SITE_N_COEFFICIENTS),
            objective=str(doc.get("objective", SITE_OBJECTIVE)),
            starts=fixed_starts(doc, scene),
            options=doc.get("options"),
        )
    except ValidationError as exc:
        return fail(cmd, f"invalid input: {format_validation_error(exc)}")
    except (GeoError, PlannerError, ValueError, OSError) as exc:
        return fail(cmd, str(exc))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    scene.write_information_map(out / "information_map.tif")
    write_json_file(out / "candidates.geojson", geo.candidates_feature_collection(scene))
    write_json_file(out / "problem.json", spec.model_dump(mode="json"))
    write_json_file(out / "report.json", scene.report, indent=1)
    print(f"ergosar {cmd}: {scene.report['message']}", file=sys.stderr)
    return scene, spec


def run(args: argparse.Namespace) -> int:
    """Run ``ergosar prepare``; 0 on success, 2 on bad input."""
    res = prepare_site("prepare", args)
    if isinstance(res, int):
        return res
    print(
        f"ergosar prepare: wrote information_map.tif, candidates.geojson, problem.json in {args.out}", file=sys.stderr
    )
    return 0
