"""``/jobs/{id}/results``: the results document and the files a job wrote."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse

from service.api.deps import ArtifactsDep, JobStoreDep, OwnerDep, get_owner
from service.api.jobs import PROBLEMS, find_job
from service.api.links import link, url
from service.api.models import JobResults, Link
from service.jobs.store import FAILED, SUCCESSFUL, JobRecord
from service.problems import RESULT_NOT_READY, ServiceError
from service.processes.scene import GEOTIFF, INFORMATION_MAP_FILE

router = APIRouter(prefix="/jobs", tags=["jobs"], dependencies=[Depends(get_owner)])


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
    responses=PROBLEMS,
)
def get_job_results(job_id: str, request: Request, store: JobStoreDep, owner: OwnerDep) -> dict[str, Any]:
    """Return the results document (404 ``result-not-ready`` until the job is successful)."""
    job = find_job(store, job_id, owner, with_results=True)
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
        **PROBLEMS,
        200: {"content": {"image/tiff": {"schema": {"type": "string", "format": "binary"}}}, "description": "GeoTIFF"},
    },
)
def get_information_map(job_id: str, store: JobStoreDep, artifacts: ArtifactsDep, owner: OwnerDep) -> FileResponse:
    """Return the job's information map as a GeoTIFF."""
    job = find_job(store, job_id, owner)
    if job.status != SUCCESSFUL:
        raise _not_ready(job)
    path = artifacts.job_file(job.id, INFORMATION_MAP_FILE)
    if not path.is_file():
        raise ServiceError(404, RESULT_NOT_READY, "Result not ready", "this job has no information map")
    return FileResponse(path, media_type=GEOTIFF, filename=f"information-map-{job.id[:8]}.tif")
