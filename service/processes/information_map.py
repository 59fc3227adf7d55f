"""``information-map``: only the geospatial preparation (the map GeoTIFF and the candidate start sets)."""

from __future__ import annotations

from typing import Any

from service.processes.base import Process, ProcessContext, RasterLookup, to_jsonable
from service.processes.inputs import InformationMapInputs
from service.processes.scene import GEOTIFF, INFORMATION_MAP_FILE, build_job_scene, check_scene_inputs, report_message
from service.settings import Settings


def check(inputs: InformationMapInputs, rasters: RasterLookup, settings: Settings) -> None:
    """The scene checks (:func:`check_scene_inputs`) for the types the scene is built for."""
    check_scene_inputs(inputs, rasters, settings, inputs.names())


def work(ctx: ProcessContext, inputs: InformationMapInputs) -> dict[str, Any]:
    """Build the scene and return its georeference, candidate sets and report."""
    # imported here: the API imports this module at start-up to describe the process; only workers run it
    import geo

    scene = build_job_scene(ctx, inputs, inputs.names())
    width, height = scene.domain
    return {
        "domain": {"width_m": float(width), "height_m": float(height)},
        "georeference": to_jsonable(scene.georef),
        "candidates": to_jsonable(geo.candidates_feature_collection(scene)),
        "no_go_zones": to_jsonable(geo.no_go_feature_collection(scene)),
        "prior": scene.prior,
        "report": to_jsonable(scene.report),
        "artifacts": {"information_map": INFORMATION_MAP_FILE},
        "_message": report_message(scene),
    }


INFORMATION_MAP: Process[InformationMapInputs] = Process(
    id="information-map",
    title="Prepare the information map",
    description="Only the geospatial preparation: the information map GeoTIFF and the candidate start sets.",
    inputs_model=InformationMapInputs,
    outputs={
        "information_map": {
            "title": "Information map",
            "description": "the information map as a GeoTIFF (link in the results document)",
            "schema": {"type": "string", "contentMediaType": GEOTIFF, "contentEncoding": "binary"},
        },
        "candidates": {
            "title": "Candidate start sets",
            "description": "per robot type, in domain metres",
            "schema": {"type": "object"},
        },
        "no_go_zones": {
            "title": "No-go zones",
            "description": "drawn, obstacle and outside-the-imagery zones (name, robot_types, source), lon/lat",
            "schema": {"type": "object"},
        },
        "report": {"title": "Report", "description": "polygons read, repaired, dropped", "schema": {"type": "object"}},
    },
    work=work,
    check=check,
)
