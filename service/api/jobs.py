"""``/jobs``: the job list, status documents, dismissal, results and result files."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import FileResponse, JSONResponse

from service.api.links import link, url
from service.deps import ArtifactsDep, JobStoreDep, OwnerDep, get_owner
from service.errors import RESULT_NOT_READY, ServiceError, invalid_field, no_such_job
from service.models import JobList, JobResults, Link, ProblemDetails, StatusInfo
from service.processes import GEOTIFF, INFORMATION_MAP_FILE
from service.store import FAILED, STATUSES, SUCCESSFUL, JobRecord

router = APIRouter(prefix="/jobs", tags=["jobs"], dependencies=[Depends(get_owner)])
_PROBLEMS: dict[int | str, dict[str, Any]] = {
    401: {"model": ProblemDetails, "description": "missing or invalid API key"},
    404: {"model": ProblemDetails, "description": "no such job"},
}
RESULTS_REL = "http://www.opengis.net/def/rel/ogc/1.0/results"


def status_info(request: Request, job: JobRecord) -> StatusInfo:
    """Return the OGC status document of a job."""
    links = [link(request, f"/jobs/{job.id}", "self", title="status")]
    if job.status == SUCCESSFUL:
        links.append(link(request, f"/jobs/{job.id}/results", RESULTS_REL, title="results"))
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


@router.get(
    "/{job_id}/results",
    response_model=JobResults,
    name="get_job_results",
    summary="Job results",
    responses=_PROBLEMS,
)
def get_job_results(job_id: str, request: Request, store: JobStoreDep, owner: OwnerDep) -> dict[str, Any]:
    """Return the results document (404 ``result-not-ready`` until the job is successful)."""
    job = _job(store, job_id, owner, with_results=True)
    if job.status != SUCCESSFUL or job.results is None:
        raise _not_ready(job)
    results = dict(job.results)
    artifacts = results.pop("artifacts", {}) or {}
    links = [link(request, f"/jobs/{job.id}/results", "self")]
    if "information_map" in artifacts:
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
    results["links"] = [lk.model_dump(exclude_none=True) for lk in links]
    return results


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
