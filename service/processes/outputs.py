"""What a finished ``plan-search`` job leaves for the viewer and the exports, written once by the worker.

:func:`write_plan_outputs` writes into the job's directory

- ``layers.json`` and one file per export format, through :func:`geo.pipeline.write_plan_files` (the
  names of :data:`geo.formats.SITE_FILES` and :class:`geo.formats.ExportFormat`, as ``ergosar
  plan-site`` writes them): ``plan.geojson``, ``plan-qgc.zip`` (or ``robot-0-<type>.plan`` for a single
  robot), ``plan-wpl.zip`` (or ``.waypoints``), ``plan.kml``, ``plan.gpx``, ``plan.gpkg``;
- ``orthomosaic.png`` and ``information-map.png``: Web Mercator previews (:mod:`geo.preview`);
- ``view.json``: the viewer's document (:func:`view_document`), with links relative to ``/jobs/{id}/view``

and returns them as the job's :class:`~service.processes.base.JobArtifacts`. The API serves these files
as they are: no request opens a raster.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import geo
import planner
from geo.formats import FORMATS, media_type_of
from service.processes.base import JobArtifacts

if TYPE_CHECKING:  # the submodules reached as attributes at call time (loaded on first use)
    import geo.formats
    import geo.io
    import geo.output
    import geo.pipeline
    import geo.preview
    import geo.styles
    import planner.report
    from geo.layers import PlanLayers
    from geo.pipeline import SitePlan
    from geo.preview import Preview

VIEW_FILE = "view.json"
ORTHO_PREVIEW_FILE = "orthomosaic.png"
INFO_PREVIEW_FILE = "information-map.png"


def view_document(
    layers: PlanLayers,
    document: Mapping[str, Any],
    previews: Mapping[str, tuple[Preview, str]],
    exports: Mapping[str, str],
    title: str,
) -> dict[str, Any]:
    """The viewer's JSON (see ``service/api/viewer/src/viewer.js``); links relative to ``/jobs/{id}/view``.

    ``document`` is the job's results document (its ``metrics`` and ``plan``), ``previews`` name ->
    (preview, file name), ``exports`` format -> file name.
    """
    metrics = document.get("metrics") or {}
    plan = document.get("plan") or {}
    curve_title, curves = planner.report.detection_curves(metrics, plan.get("method"))
    w, s, e, n = layers.bounds_wgs84()
    return {
        "title": title,
        "bbox": [w, s, e, n],
        "images": {name: p.to_dict(f"view/{fname}") for name, (p, fname) in previews.items()},
        "layers": layers.collections(),
        "colours": geo.styles.type_colours(r.robot_type for r in layers.robots),
        "robot_colours": geo.styles.robot_colours(r.name for r in layers.robots),
        "damage_colours": geo.styles.DAMAGE_COLOURS,
        "curve_title": curve_title,
        "curves": curves,
        "metrics": planner.report.metric_rows(metrics, plan),
        "downloads": [
            {
                "format": fmt,
                "title": FORMATS[fmt].spec.title if fmt in FORMATS else fmt,
                "href": f"results?f={fmt}",
                "media_type": media_type_of(fname),
                "file": fname,
            }
            for fmt, fname in exports.items()
        ],
    }


def write_plan_outputs(
    job_dir: Path,
    plan: SitePlan,
    *,
    orthomosaic: Path,
    document: Mapping[str, Any],
    title: str,
    replan: Mapping[str, Any] | None = None,
    briefing: Callable[[], bool] | None = None,
) -> JobArtifacts:
    """Write the layers, exports, previews and the viewer document of a finished plan (module docstring).

    ``plan`` must not have failed (it has its layers). ``replan``, when given, is the viewer document's
    ``replan`` member: what the viewer's "Re-plan from here" form sends back with ``inputs.replan_from``
    (the job's ``orthomosaic`` reference, ``horizon_s`` and ``dt_s`` in seconds). Returns the artifacts,
    the information map (written with the scene) included. ``briefing``, when given, is asked after the
    other exports whether the PDF briefing still fits (e.g. :meth:`service.processes.job_time.Deadlines.
    briefing_fits`): when it says no, the briefing is not written (nor among the exports).
    """
    if plan.layers is None:
        raise ValueError("a failed plan has no layers to write")
    pdf = geo.formats.ExportFormat.pdf
    formats = [f for f in geo.formats.ExportFormat if f is not pdf]
    written = geo.pipeline.write_plan_files(job_dir, plan, files=("layers",), formats=formats)
    exports: dict[str, str] = written.get("exports", {})
    if briefing is None or briefing():
        exports.update(geo.pipeline.write_plan_files(job_dir, plan, files=(), formats=[pdf]).get("exports", {}))
    opts = plan.scene.options
    ortho = geo.preview.orthomosaic_preview(orthomosaic, fill_value=opts.fill_value, fill_tolerance=opts.fill_tolerance)
    heat = geo.preview.information_preview(plan.scene.information_map, plan.scene.georef)
    geo.files.write_bytes_file(job_dir / ORTHO_PREVIEW_FILE, ortho.png)
    geo.files.write_bytes_file(job_dir / INFO_PREVIEW_FILE, heat.png)
    previews = {"orthomosaic": (ortho, ORTHO_PREVIEW_FILE), "information_map": (heat, INFO_PREVIEW_FILE)}
    view = view_document(plan.layers, document, previews, exports, title)
    if plan.spec.searched:
        view["layers"]["searched"] = geo.output.searched_feature_collection(plan.scene, plan.spec)
    if replan is not None:
        view["replan"] = dict(replan)
    geo.files.write_json_file(job_dir / VIEW_FILE, view)
    return JobArtifacts(
        information_map=geo.formats.SITE_FILES.information_map,
        layers=written["layers"],
        view=VIEW_FILE,
        exports=exports,
        previews={"orthomosaic": ORTHO_PREVIEW_FILE, "information_map": INFO_PREVIEW_FILE},
    )
