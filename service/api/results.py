"""``/jobs/{id}/results``: the results document and the files a job wrote."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import FileResponse

from service.api.deps import ArtifactsDep, JobStoreDep, OwnerDep, get_owner
from service.api.jobs import PROBLEMS, VIEW_REL, find_job
from service.api.links import link, url
from service.api.models import JobResults, Link, ProblemDetails
from service.jobs.store import FAILED, SUCCESSFUL, JobRecord
from service.problems import INVALID_INPUT, RESULT_NOT_READY, ServiceError
from service.processes.scene import GEOTIFF, INFORMATION_MAP_FILE

router = APIRouter(prefix="/jobs", tags=["jobs"], dependencies=[Depends(get_owner)])


def not_ready(job: JobRecord) -> ServiceError:
    """The OGC ``result-not-ready`` problem of a job that is not successful (yet)."""
    if job.status == FAILED:
        detail = f"job {job.id} failed: {job.message}"
    else:
        detail = f"job {job.id} is {job.status}; results exist once it is successful"
    return ServiceError(404, RESULT_NOT_READY, "Result not ready", detail)


_EXPORT_MEDIA = {
    "application/geo+json": "geojson",
    "application/vnd.qgroundcontrol.plan+json": "plan",
    "application/vnd.google-earth.kml+xml": "kml",
    "application/gpx+xml": "gpx",
    "application/geopackage+sqlite3": "gpkg",
}
"""Accept media types that pick an export (the QGC WPL text and the zips need ``f``)."""
_FORMAT_NAMES = ["json", "geojson", "plan", "wpl", "kml", "gpx", "gpkg"]


def negotiate_format(f: str | None, accept: str | None) -> str | None:
    """The export a results request asks for (``None``: the JSON document).

    ``f`` wins; else the ``Accept`` media range with the highest ``q`` that names an export or JSON
    (``application/json``, ``*/*`` and anything else keep the document). An unknown ``f`` is a 400 problem
    listing the formats.
    """
    if f is not None:
        name = f.strip().lower()
        if name == "json":
            return None
        if name not in _FORMAT_NAMES:
            err = ServiceError(
                400,
                INVALID_INPUT,
                "Unknown format",
                f"f={f!r} is not a results format; use one of {_FORMAT_NAMES} (json is the results document)",
            )
            err.problem.errors = [{"field": "f", "message": f"one of {_FORMAT_NAMES}"}]
            raise err
        return name
    if not accept:
        return None
    ranges: list[tuple[float, int, str]] = []
    for i, part in enumerate(accept.split(",")):
        bits = [b.strip() for b in part.split(";")]
        q = 1.0
        for b in bits[1:]:
            if b.startswith("q="):
                try:
                    q = float(b[2:])
                except ValueError:
                    q = 0.0
        if bits[0] and q > 0:
            ranges.append((-q, i, bits[0].lower()))
    for _, _, media in sorted(ranges):
        if media in _EXPORT_MEDIA:
            return _EXPORT_MEDIA[media]
        if media in ("application/json", "*/*", "application/*"):
            return None
    return None


_BINARY = {"schema": {"type": "string", "format": "binary"}}
_RESULT_CONTENT: dict[str, Any] = {
    "application/json": {"schema": {"$ref": "#/components/schemas/JobResults"}},
    # the exports are files to save (binary to generated clients); the two JSON ones say they are objects,
    # which is what a client that parses +json media types (schemathesis does) finds in them
    "application/geo+json": {"schema": {"type": "object", "description": "a GeoJSON FeatureCollection"}},
    "application/vnd.qgroundcontrol.plan+json": {"schema": {"type": "object", "description": "a QGroundControl plan"}},
    "text/plain": _BINARY,
    "application/zip": _BINARY,
    "application/vnd.google-earth.kml+xml": _BINARY,
    "application/gpx+xml": _BINARY,
    "application/geopackage+sqlite3": _BINARY,
}


@router.get(
    "/{job_id}/results",
    response_model=JobResults,
    name="get_job_results",
    summary="Job results (JSON document or an export format)",
    responses={
        **PROBLEMS,
        200: {
            "description": "the results document, or the export asked for with f / Accept",
            "content": _RESULT_CONTENT,
        },
        400: {"model": ProblemDetails, "description": "unknown format f"},
    },
)
def get_job_results(
    job_id: str,
    request: Request,
    store: JobStoreDep,
    artifacts: ArtifactsDep,
    owner: OwnerDep,
    f: Annotated[
        str | None,
        Query(
            description="json (default: the results document), geojson, plan (QGroundControl, a zip when "
            "several robots), wpl (QGC WPL 110, a zip when several), kml, gpx, gpkg",
            json_schema_extra={"enum": _FORMAT_NAMES},
        ),
    ] = None,
    accept: Annotated[str | None, Header(include_in_schema=False)] = None,
) -> Any:
    """Return the results document (404 ``result-not-ready`` until the job is successful), or an export.

    Exports: ``f=geojson|plan|wpl|kml|gpx|gpkg``, or an ``Accept`` of ``application/geo+json``,
    ``application/vnd.qgroundcontrol.plan+json``, ``application/vnd.google-earth.kml+xml``,
    ``application/gpx+xml`` or ``application/geopackage+sqlite3``.
    """
    fmt = negotiate_format(f, accept)
    job = find_job(store, job_id, owner, with_results=True)
    if job.status != SUCCESSFUL or job.results is None:
        raise not_ready(job)
    results = dict(job.results)
    arts = results.pop("artifacts", {}) or {}
    if fmt is not None:
        return _export_file(job, arts, artifacts, fmt)
    links = [link(request, f"/jobs/{job.id}/results", "self")]
    if "information_map" in arts:
        links.append(
            Link(
                href=url(request, f"/jobs/{job.id}/results/information-map"),
                rel="enclosure",
                type=GEOTIFF,
                title="information map (GeoTIFF)",
            )
        )
        results["information_map"] = {
            "href": url(request, f"/jobs/{job.id}/results/information-map"),
            "type": GEOTIFF,
        }
    for name, fname in (arts.get("exports") or {}).items():
        from geo.export import FORMATS, media_type_of

        spec = FORMATS.get(name)
        links.append(
            Link(
                href=url(request, f"/jobs/{job.id}/results?f={name}"),
                rel="alternate",
                type=media_type_of(fname),
                title=spec.title if spec else name,
            )
        )
    if "view" in arts:
        links.append(link(request, f"/jobs/{job.id}/view", VIEW_REL, "text/html", title="map viewer"))
    results["links"] = [lk.model_dump(exclude_none=True) for lk in links]
    return results


def _export_file(job: JobRecord, arts: dict[str, Any], artifacts: Any, fmt: str) -> FileResponse:
    from geo.export import media_type_of

    fname = (arts.get("exports") or {}).get(fmt)
    path = artifacts.job_file(job.id, fname) if isinstance(fname, str) else None
    if path is None or not isinstance(fname, str) or not path.is_file():
        raise ServiceError(
            404,
            RESULT_NOT_READY,
            "Result not ready",
            f"job {job.id} has no {fmt} export ({job.process_id} jobs, and jobs made before exports existed, "
            "have none)",
        )
    stem = f"ergosar-{job.id[:8]}-"
    return FileResponse(path, media_type=media_type_of(fname), filename=stem + fname)


@router.get(
    "/{job_id}/results/information-map",
    name="get_information_map",
    summary="The information map GeoTIFF",
    response_class=FileResponse,
    responses={
        **PROBLEMS,
        200: {"content": {"image/tiff": {"schema": {"type": "string", "format": "binary"}}}, "description": "GeoTIFF"},
    },
)
def get_information_map(job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep) -> FileResponse:
    """Return the job's information map as a GeoTIFF."""
    job = find_job(store, job_id, owner)
    if job.status != SUCCESSFUL:
        raise not_ready(job)
    path = artifacts.job_file(job.id, INFORMATION_MAP_FILE)
    if not path.is_file():
        raise ServiceError(404, RESULT_NOT_READY, "Result not ready", "this job has no information map")
    return FileResponse(path, media_type=GEOTIFF, filename=f"information-map-{job.id[:8]}.tif")
