"""``ergosar plan-site``: the site pipeline (:mod:`geo.pipeline`): prepare, plan, metrics, layers, exports.

Writes what ``prepare`` writes (:mod:`ergosar.cli.prepare`), then ``DIR/plan.json``,
``DIR/trajectories.geojson``, ``DIR/starts.geojson``, ``DIR/layers.json`` (read by ``ergosar export`` and
``ergosar plot``), ``DIR/metrics.json`` (:func:`planner.report.plan_metrics`: ergodic metric, detection
(POS(t), expected time to detect, shares detected by 25/50/100% of the horizon) and the same for the
baselines ``single_random``, ``lawnmower`` and ``pattern``) and the exports of ``--export`` (default all of
:class:`geo.formats.ExportFormat`: ``plan.geojson``, ``plan-qgc.zip`` and ``plan-wpl.zip`` (one robot's
own ``robot-0-<type>.plan`` / ``.waypoints`` for a single robot), ``plan.kml``, ``plan.gpx``, ``plan.gpkg``):
the files and names a ``plan-search`` job writes (:data:`geo.formats.SITE_FILES`). The objective defaults
to ``detection`` and ``n_coefficients`` to ``auto``, as in the service (``--objective``,
``--n-coefficients``, or the team file). The site flags are ``prepare``'s: ``--no-go-zones`` and
``--obstacles-from-damage`` become the problem's ``no_go_zones`` (the planner keeps every sample and step
of a type out of the zones closed to it; they are layers of the exports and exclusion geofences of the
QGroundControl plans), ``--buildings`` weights the map when there is no ``--damage``.

Exit codes: 0 done, 1 the planner did not succeed, 2 bad input (the message says what to fix).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ergosar.cli.options import (
    EXPORT_FORMATS_HELP,
    RegistryHelpFormatter,
    Subparsers,
    add_site_options,
    fail,
    site_progress,
)
from ergosar.cli.prepare import prepare_site

if TYPE_CHECKING:
    from geo.formats import ExportFormat

QGC_ALIAS = ("plan", "wpl")
"""``--export qgc`` (the name before the registry): the QGroundControl ``.plan`` and WPL files."""


def register(sub: Subparsers) -> None:
    """Add the ``plan-site`` sub-command."""
    q = sub.add_parser(
        "plan-site",
        help="prepare, plan and georeference the trajectories (GeoJSON and the field exports)",
        formatter_class=RegistryHelpFormatter,
    )
    add_site_options(q)
    q.add_argument("--team", type=Path, required=True, help="team file, JSON or YAML")
    q.add_argument(
        "--export",
        default="all",
        help=f"export formats besides trajectories.geojson, comma-separated: {EXPORT_FORMATS_HELP}; 'all' "
        "(default) or 'none'",
    )
    q.add_argument("--altitude-m", type=float, default=30.0, help="flight altitude of aerial robots (QGC / KML)")
    q.add_argument(
        "--searched",
        type=Path,
        action="append",
        default=[],
        metavar="FILE",
        help="effort already spent: a searched GeoJSON (LineString tracks with robot_type, t_s; Polygon areas "
        "with pod), or a flight log (GPX, KML; TYPE=FILE names the team entry that flew it); repeatable",
    )
    q.add_argument(
        "--positions",
        type=Path,
        default=None,
        help="JSON {team entry: [[lon, lat], ...]}: where each robot is now; those entries start there",
    )
    q.add_argument(
        "--separation-m",
        type=float,
        default=None,
        help="aerial robots never closer than this horizontally unless in different altitude layers (default 15; "
        "0: off)",
    )
    q.add_argument(
        "--vertical-separation-m", type=float, default=None, help="altitude between layers, metres (default 10)"
    )
    q.add_argument(
        "--mission-start", default=None, help="ISO 8601 mission start for GPX / KML times (default: the plan's time)"
    )
    q.add_argument(
        "--elevation", type=Path, default=None, help="DEM / DSM GeoTIFF (metres AMSL) for each robot's home altitude"
    )
    q.set_defaults(func=run)


def export_formats(value: str) -> tuple[ExportFormat, ...]:
    """The formats of ``--export``: registry names (``qgc`` for ``plan,wpl``), ``all`` or ``none``.

    Raises ``ValueError`` listing the registry's names for an unknown one.
    """
    from geo.formats import ExportFormat

    names = [n.strip().lower() for n in str(value).split(",") if n.strip()]
    if names == ["all"]:
        return tuple(ExportFormat)
    if names in ([], ["none"]):
        return ()
    found: list[ExportFormat] = []
    unknown = []
    for n in names:
        fmts = [ExportFormat[a] for a in QGC_ALIAS] if n == "qgc" else [f for f in [ExportFormat.lookup(n)] if f]
        if not fmts:
            unknown.append(n)
        found += [f for f in fmts if f not in found]
    if unknown:
        raise ValueError(f"unknown --export format(s) {unknown}; use {', '.join(ExportFormat)}, all or none")
    return tuple(found)


def _with_altitude(altitude_m: float, args: argparse.Namespace | None = None) -> Any:
    """A team-document hook: ``--altitude-m`` as the ``vehicle.altitude_m`` of aerial entries without one, and
    ``--separation-m``, ``--vertical-separation-m``, ``--mission-start``, ``--elevation`` over the file's.
    """
    from geo.layers import is_ground_motion

    flags = ("separation_m", "vertical_separation_m", "mission_start", "elevation")
    given = {k: getattr(args, k, None) for k in flags}

    def hook(doc: dict[str, Any]) -> dict[str, Any]:
        doc = {**doc, **{k: str(v) if isinstance(v, Path) else v for k, v in given.items() if v is not None}}
        team = []
        for t in doc["team"]:
            if isinstance(t, dict) and not is_ground_motion(str((t.get("motion") or {}).get("model"))):
                t = {**t, "vehicle": {"altitude_m": altitude_m, **(t.get("vehicle") or {})}}
            team.append(t)
        return {**doc, "team": team}

    return hook


def loop_inputs(args: argparse.Namespace) -> tuple[dict[str, Any] | None, dict[str, Any] | None] | str:
    """``--searched`` files merged into one collection and ``--positions`` read (or a message for the user)."""
    import json

    from geo.errors import GeoError
    from geo.searched import merge_searched, read_searched_file

    docs = []
    for item in args.searched:
        text = str(item)
        robot_type = None
        if "=" in text and not Path(text).exists():
            robot_type, text = text.split("=", 1)
        try:
            docs.append(read_searched_file(Path(text), robot_type=robot_type))
        except GeoError as exc:
            return f"--searched: {exc}"
    positions = None
    if args.positions is not None:
        try:
            positions = json.loads(Path(args.positions).read_text())
        except (OSError, ValueError) as exc:
            return f"--positions: cannot read {args.positions}: {exc}"
        if not isinstance(positions, dict):
            return "--positions: a JSON object {team entry: [[lon, lat], ...]}"
    return merge_searched(docs), positions


def run(args: argparse.Namespace) -> int:
    """Run ``ergosar plan-site``; 0 on success, 1 when the planner did not succeed, 2 on bad input."""
    from geo.formats import SITE_FILES
    from geo.pipeline import plan_scene, write_plan_files
    from planner import PlannerError
    from planner.report import summary_line
    from planner.runtime import keep_freed_memory

    keep_freed_memory()  # planning runs as the workers' processes do (planner/runtime.py)

    try:
        formats = export_formats(args.export)
    except ValueError as exc:
        return fail("plan-site", str(exc))
    res = prepare_site("plan-site", args, doc_hook=_with_altitude(args.altitude_m, args))
    if isinstance(res, int):
        return res
    scene, spec, request = res
    if args.searched or args.positions is not None:
        loaded = loop_inputs(args)
        if isinstance(loaded, str):
            return fail("plan-site", loaded)
        from geo.errors import GeoError
        from geo.pipeline import site_problem

        request = dataclasses.replace(request, searched=loaded[0], positions_wgs84=loaded[1])
        try:
            spec = site_problem(scene, request)
        except (GeoError, ValueError) as exc:
            return fail("plan-site", f"--searched / --positions: {exc}")
    try:
        with site_progress(args.no_progress) as progress:
            plan = plan_scene(scene, request, spec=spec, progress=progress, mosaic=args.orthomosaic)
    except PlannerError as exc:
        return fail("plan-site", str(exc))
    out: Path = args.out
    write_plan_files(out, plan, formats=formats)
    if plan.posterior is not None:
        plan.write_information_map(out / SITE_FILES.information_map)
    result = plan.result
    if result.status == "failed":
        print(f"ergosar plan-site: the planner failed: {result.message}", file=sys.stderr)
        return 1
    print(
        f"ergosar plan-site: {result.status} (objective {plan.spec.objective}, K = {result.n_coefficients}), ergodic "
        f"metric {result.ergodic_metric:.4e} (normalised {result.ergodic_metric_normalized:.4e}); "
        f"{summary_line(plan.metrics or {})} -> {out / SITE_FILES.trajectories}",
        file=sys.stderr,
    )
    return 0 if result.success else 1
