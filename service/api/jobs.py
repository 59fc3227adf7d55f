"""``/jobs``: the job list, status documents, dismissal, results and result files."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse

from service.api.links import link, url
from service.deps import ArtifactsDep, JobStoreDep, OwnerDep, get_owner
from service.errors import INVALID_INPUT, RESULT_NOT_READY, ServiceError, invalid_field, no_such_job
from service.models import JobList, JobResults, Link, ProblemDetails, StatusInfo
from service.processes import GEOTIFF, INFORMATION_MAP_FILE
from service.store import FAILED, STATUSES, SUCCESSFUL, JobRecord

router = APIRouter(prefix="/jobs", tags=["jobs"], dependencies=[Depends(get_owner)])
_PROBLEMS: dict[int | str, dict[str, Any]] = {
    401: {"model": ProblemDetails, "description": "missing or invalid API key"},
    404: {"model": ProblemDetails, "description": "no such job"},
}
RESULTS_REL = "http://www.opengis.net/def/rel/ogc/1.0/results"
VIEW_REL = "alternate"


def status_info(request: Request, job: JobRecord) -> StatusInfo:
    """Return the OGC status document of a job."""
    links = [link(request, f"/jobs/{job.id}", "self", title="status")]
    if job.status == SUCCESSFUL:
        links.append(link(request, f"/jobs/{job.id}/results", RESULTS_REL, title="results"))
        if job.process_id == "plan-search":
            links.append(link(request, f"/jobs/{job.id}/view", VIEW_REL, "text/html", title="map viewer"))
    return StatusInfo(
        jobID=job.id,
        processID=job.process_id,
        status=job.status,  # type: ignore[arg-type]
        message=job.message,
        progress=job.progress,
        created=job.created,
        started=job.started,
        finished=job.finished,
        updated=job.updated,
        attempts=job.attempts,
        error=job.error,
        links=links,
    )


@router.get("", response_model=JobList, name="list_jobs", summary="List jobs (newest first)")
def list_jobs(
    request: Request,
    store: JobStoreDep,
    owner: OwnerDep,
    status: Annotated[list[str] | None, Query(description="filter: accepted, running, ...")] = None,
    process_id: Annotated[list[str] | None, Query(alias="processID", description="filter by process")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 10,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> JobList:
    """Return one page of the caller's jobs, newest first, with ``next``/``prev`` links."""
    statuses = [s for value in status or [] for s in value.split(",") if s]
    for s in statuses:
        if s not in STATUSES:
            raise invalid_field("status", f"{s!r} is not one of {list(STATUSES)}")
    processes = [p for value in process_id or [] for p in value.split(",") if p]
    jobs, total = store.list_jobs(owner=owner, statuses=statuses, process_ids=processes, limit=limit, offset=offset)
    base = str(request.url.remove_query_params(["offset"]))
    sep = "&" if "?" in base else "?"
    links = [Link(href=str(request.url), rel="self", type="application/json")]
    if offset + len(jobs) < total:
        links.append(Link(href=f"{base}{sep}offset={offset + limit}", rel="next", type="application/json"))
    if offset > 0:
        links.append(Link(href=f"{base}{sep}offset={max(0, offset - limit)}", rel="prev", type="application/json"))
    return JobList(
        jobs=[status_info(request, j) for j in jobs],
        numberMatched=total,
        numberReturned=len(jobs),
        links=links,
    )


def _job(store: Any, job_id: str, owner: str, *, with_results: bool = False) -> JobRecord:
    job = store.get_job(job_id, owner=owner, with_results=with_results)
    if job is None:
        raise no_such_job(job_id)
    return job  # type: ignore[no-any-return]


@router.get("/{job_id}", response_model=StatusInfo, name="get_job", summary="Job status", responses=_PROBLEMS)
async def get_job(job_id: str, request: Request, store: JobStoreDep, owner: OwnerDep) -> JSONResponse:
    """Return a job's status document (progress 0-100, message, timestamps, links)."""
    # Clients poll this, so it runs on the event loop: one primary-key read (WAL readers never wait for
    # writers) costs less than the hop to the thread pool, and the document is serialised once.
    job = _job(store, job_id, owner)
    return JSONResponse(status_info(request, job).model_dump(mode="json"))


@router.delete("/{job_id}", response_model=StatusInfo, name="dismiss_job", summary="Dismiss a job", responses=_PROBLEMS)
def dismiss_job(job_id: str, request: Request, store: JobStoreDep, owner: OwnerDep) -> StatusInfo:
    """Dismiss a job: an unfinished one is ``dismissed`` at once and its worker stops within seconds."""
    _job(store, job_id, owner)
    job = store.dismiss(job_id, owner=owner)
    if job is None:  # pragma: no cover - deleted meanwhile
        raise no_such_job(job_id)
    return status_info(request, job)


def _not_ready(job: JobRecord) -> ServiceError:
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
    # the exports are files to save (binary to generated clients), whatever their own syntax
    "application/geo+json": _BINARY,
    "application/vnd.qgroundcontrol.plan+json": _BINARY,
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
        **_PROBLEMS,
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
    job = _job(store, job_id, owner, with_results=True)
    if job.status != SUCCESSFUL or job.results is None:
        raise _not_ready(job)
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
        **_PROBLEMS,
        200: {"content": {"image/tiff": {"schema": {"type": "string", "format": "binary"}}}, "description": "GeoTIFF"},
    },
)
def get_information_map(job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep) -> FileResponse:
    """Return the job's information map as a GeoTIFF."""
    job = _job(store, job_id, owner)
    if job.status != SUCCESSFUL:
        raise _not_ready(job)
    path = artifacts.job_file(job.id, INFORMATION_MAP_FILE)
    if not path.is_file():
        raise ServiceError(404, RESULT_NOT_READY, "Result not ready", "this job has no information map")
    return FileResponse(path, media_type=GEOTIFF, filename=f"information-map-{job.id[:8]}.tif")


# -- the viewer -------------------------------------------------------------------------------------------

viewer = APIRouter(prefix="/jobs", tags=["viewer"])
"""The viewer's HTML shell: public (it holds no data; its script fetches ``view/data`` with the key)."""


@viewer.get(
    "/{job_id}/view",
    name="get_job_view",
    summary="Map viewer of a plan (HTML)",
    response_class=HTMLResponse,
    responses={200: {"content": {"text/html": {"schema": {"type": "string"}}}, "description": "the viewer page"}},
)
def get_job_view(job_id: str) -> HTMLResponse:
    """Return the viewer page; it loads ``/jobs/{job_id}/view/data`` and the previews (relative links)."""
    from service.api.viewer import viewer_html

    return HTMLResponse(viewer_html(static="../../static", data="view/data"))


@router.get(
    "/{job_id}/view/data",
    name="get_job_view_data",
    summary="The viewer's data (layers, curves, metrics, downloads)",
    responses={
        **_PROBLEMS,
        200: {"content": {"application/json": {"schema": {"type": "object"}}}, "description": "view data"},
    },
    response_class=FileResponse,
)
def get_job_view_data(job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep) -> FileResponse:
    """Return what the viewer draws: WGS84 layers, preview bounds, POS(t) curves, metrics, export links.

    Links in it are relative to ``/jobs/{job_id}/view``.
    """
    return _view_file(job_id, store, artifacts, owner, "view", "application/json")


_PNG: dict[int | str, dict[str, Any]] = {
    200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}, "description": "PNG"}
}


@router.get(
    "/{job_id}/view/orthomosaic.png",
    name="get_job_view_orthomosaic",
    summary="The orthomosaic preview (PNG, Web Mercator)",
    response_class=FileResponse,
    responses={**_PROBLEMS, **_PNG},
)
def get_job_view_orthomosaic(job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep) -> FileResponse:
    """Return the downsampled orthomosaic warped to Web Mercator (bounds in the view data)."""
    return _view_file(job_id, store, artifacts, owner, "orthomosaic", "image/png")


@router.get(
    "/{job_id}/view/information-map.png",
    name="get_job_view_information_map",
    summary="The information map as a heat PNG (Web Mercator)",
    response_class=FileResponse,
    responses={**_PROBLEMS, **_PNG},
)
def get_job_view_information_map(
    job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep
) -> FileResponse:
    """Return the translucent heat image of the information map (bounds in the view data)."""
    return _view_file(job_id, store, artifacts, owner, "information_map", "image/png")


def _view_file(job_id: str, store: Any, artifacts: Any, owner: str, what: str, media: str) -> FileResponse:
    job = _job(store, job_id, owner, with_results=True)
    if job.status != SUCCESSFUL or job.results is None:
        raise _not_ready(job)
    arts = job.results.get("artifacts") or {}
    name = arts.get("view") if what == "view" else (arts.get("previews") or {}).get(what)
    path = artifacts.job_file(job.id, name) if isinstance(name, str) else None
    if path is None or not path.is_file():
        raise ServiceError(404, RESULT_NOT_READY, "Result not ready", f"job {job.id} has nothing to view ({what})")
    return FileResponse(path, media_type=media)
