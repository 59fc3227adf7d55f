"""``/processes``: the process list, descriptions and (always asynchronous) execution."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Request, Response

from geo import RasterInfo
from service.api.deps import DispatcherDep, JobStoreDep, OwnerDep, SettingsDep, get_owner
from service.api.jobs import status_info
from service.api.links import link, url
from service.api.models import (
    ExecuteRequest,
    ProblemDetails,
    ProcessDescription,
    ProcessList,
    ProcessSummary,
    StatusInfo,
)
from service.problems import invalid_field
from service.processes import Process, all_processes, get_process

router = APIRouter(prefix="/processes", tags=["processes"], dependencies=[Depends(get_owner)])
_PROBLEMS: dict[int | str, dict[str, Any]] = {
    401: {"model": ProblemDetails, "description": "missing or invalid API key"},
    404: {"model": ProblemDetails, "description": "no such process"},
}


def _summary(request: Request, p: Process[Any]) -> dict[str, Any]:
    return {
        "id": p.id,
        "title": p.title,
        "description": p.description,
        "version": p.version,
        "jobControlOptions": ["async-execute", "dismiss"],
        "outputTransmission": ["value", "reference"],
        "links": [
            link(request, f"/processes/{p.id}", "self", title="process description"),
            link(request, f"/processes/{p.id}/execution", "http://www.opengis.net/def/rel/ogc/1.0/execute"),
        ],
    }


@router.get("", response_model=ProcessList, name="list_processes", summary="List the processes")
def list_processes(request: Request, settings: SettingsDep) -> ProcessList:
    """Return the processes this service runs."""
    return ProcessList(
        processes=[ProcessSummary(**_summary(request, p)) for p in all_processes(settings)],
        links=[link(request, "/processes", "self")],
    )


@router.get(
    "/{process_id}",
    response_model=ProcessDescription,
    name="get_process",
    summary="Describe a process",
    responses=_PROBLEMS,
    response_model_by_alias=True,
)
def get_process_description(process_id: str, request: Request, settings: SettingsDep) -> ProcessDescription:
    """Return a process with the JSON schema of every input and output."""
    p = get_process(process_id, settings)
    return ProcessDescription.model_validate(
        {**_summary(request, p), "inputs": p.input_descriptions(), "outputs": p.outputs}
    )


@router.post(
    "/{process_id}/execution",
    status_code=201,
    response_model=StatusInfo,
    name="execute_process",
    summary="Execute a process (asynchronously)",
    responses={
        **_PROBLEMS,
        409: {"model": ProblemDetails, "description": "Idempotency-Key reused for another request"},
        422: {"model": ProblemDetails, "description": "invalid inputs (the field is named)"},
    },
)
def execute_process(
    process_id: str,
    body: ExecuteRequest,
    request: Request,
    response: Response,
    settings: SettingsDep,
    store: JobStoreDep,
    dispatcher: DispatcherDep,
    owner: OwnerDep,
    idempotency_key: Annotated[
        str | None, Header(max_length=255, description="same key and body: the same job, not a second one")
    ] = None,
    prefer: Annotated[str | None, Header(description="respond-async (the only mode)")] = None,
) -> StatusInfo:
    """Validate the inputs, store the job, dispatch it and answer 201 with ``Location: /jobs/{jobID}``.

    Every execution is asynchronous (``Preference-Applied: respond-async``).
    """
    p = get_process(process_id, settings)
    if body.response == "raw":
        raise invalid_field("response", "only 'document' responses are offered")

    def raster_info(raster_id: str) -> RasterInfo | None:
        rec = store.get_raster(raster_id, owner=owner)
        return rec.info if rec is not None else None

    inputs = p.validate_inputs(body.inputs, settings, raster_info)
    stored = inputs.model_dump(mode="json", exclude_unset=False)
    job, created = store.create_job(p.id, stored, owner=owner, idempotency_key=idempotency_key)
    if created:
        dispatcher.submit(job.id)
    response.headers["Location"] = url(request, f"/jobs/{job.id}")
    response.headers["Preference-Applied"] = "respond-async"
    if not created:
        response.headers["Idempotent-Replayed"] = "true"
    return status_info(request, job)
