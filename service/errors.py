"""The one place where exceptions become RFC 7807 problem documents (``application/problem+json``).

``geo`` and ``planner`` raise their own errors and know nothing of HTTP. :data:`ERROR_TABLE` maps their
classes (by qualified name, walking the exception's MRO, so subclasses inherit their parent's entry and
this module needs neither layer to import) to a status, a type URI and a title; the message of those
errors is user-safe by contract and becomes the ``detail``. The API's own errors are :class:`ServiceError`
instances. Anything unmapped is a 500 whose traceback goes to the log and whose detail says nothing
internal. The job function uses :func:`problem_for_exception` too, so a failed job carries the same
document the API would have answered with.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

logger = logging.getLogger("ergosar.service")

PROBLEM_MEDIA_TYPE = "application/problem+json"
OGC = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/"
NO_SUCH_PROCESS = OGC + "no-such-process"
NO_SUCH_JOB = OGC + "no-such-job"
RESULT_NOT_READY = OGC + "result-not-ready"
_URN = "urn:ergosar:problem:"
INVALID_INPUT = _URN + "invalid-input"
NO_SUCH_RASTER = _URN + "no-such-raster"
PAYLOAD_TOO_LARGE = _URN + "payload-too-large"
UNAUTHORIZED = _URN + "unauthorized"
IDEMPOTENCY_CONFLICT = _URN + "idempotency-conflict"
INTERNAL = _URN + "internal"
WORKER_LOST = _URN + "worker-lost"
PLANNING_FAILED = _URN + "planning-failed"

ERROR_TABLE: dict[str, tuple[int, str, str]] = {
    # geo: bad rasters, polygons, CRSs are the client's input
    "geo.errors.RasterError": (422, _URN + "invalid-raster", "Invalid raster"),
    "geo.errors.InvalidGeometryError": (422, _URN + "invalid-geometry", "Invalid geometry"),
    "geo.errors.CRSError": (422, _URN + "crs", "Coordinate reference system problem"),
    "geo.errors.EmptySceneError": (422, _URN + "empty-scene", "Nothing to search"),
    "geo.errors.NoStartZoneError": (422, _URN + "no-start-zone", "No start zone for a robot type"),
    "geo.errors.GeoError": (422, _URN + "geo", "Geospatial input problem"),
    # planner
    "planner.errors.InvalidProblemError": (422, _URN + "invalid-problem", "The problem cannot be planned"),
    "planner.errors.InfeasibleTeamError": (422, _URN + "infeasible-team", "The team cannot be placed"),
    "planner.errors.PlannerError": (500, _URN + "planner", "Planning failed"),
    # pydantic (inputs validated outside FastAPI's own request parsing)
    "pydantic_core._pydantic_core.ValidationError": (422, INVALID_INPUT, "Invalid input"),
    # the store
    "service.store.IdempotencyConflictError": (409, IDEMPOTENCY_CONFLICT, "Idempotency key reused"),
}
"""Exception class (module.qualname) -> (HTTP status, problem type URI, title)."""

_HTTP_TITLES = {
    400: "Bad request",
    401: "Unauthorized",
    403: "Forbidden",
    404: "Not found",
    405: "Method not allowed",
    406: "Not acceptable",
    409: "Conflict",
    413: "Payload too large",
    415: "Unsupported media type",
    422: "Invalid input",
}


@dataclass
class Problem:
    """An RFC 7807 problem document (``errors`` lists ``{field, message}`` for validation problems)."""

    status: int
    type: str
    title: str
    detail: str
    errors: list[dict[str, str]] = field(default_factory=list)
    headers: dict[str, str] = field(default_factory=dict)

    def to_dict(self, instance: str | None = None) -> dict[str, Any]:
        """Return the JSON body."""
        body: dict[str, Any] = {
            "type": self.type,
            "title": self.title,
            "status": self.status,
            "detail": self.detail,
        }
        if instance is not None:
            body["instance"] = instance
        if self.errors:
            body["errors"] = self.errors
        return body


class ServiceError(Exception):
    """An error the API raises itself, with its problem document fields."""

    def __init__(
        self, status: int, type_: str, title: str, detail: str, *, headers: dict[str, str] | None = None
    ) -> None:
        super().__init__(detail)
        self.problem = Problem(status=status, type=type_, title=title, detail=detail, headers=headers or {})


def no_such_job(job_id: str) -> ServiceError:
    """Return the OGC ``no-such-job`` error."""
    return ServiceError(404, NO_SUCH_JOB, "No such job", f"there is no job {job_id!r}")


def no_such_process(process_id: str) -> ServiceError:
    """Return the OGC ``no-such-process`` error."""
    return ServiceError(404, NO_SUCH_PROCESS, "No such process", f"there is no process {process_id!r}")


def invalid_input(exc: Any, prefix: str) -> ServiceError:
    """Return a 422 error for a pydantic ``ValidationError`` whose fields are named under ``prefix``."""
    errs = _validation_errors(list(exc.errors()), prefix)
    err = ServiceError(422, INVALID_INPUT, "Invalid input", "; ".join(f"{e['field']}: {e['message']}" for e in errs))
    err.problem.errors = errs
    return err


def invalid_field(name: str, message: str) -> ServiceError:
    """Return a 422 error naming one input field."""
    err = ServiceError(422, INVALID_INPUT, "Invalid input", f"{name}: {message}")
    err.problem.errors = [{"field": name, "message": message}]
    return err


def _loc_to_field(loc: Any) -> str:
    parts = [str(p) for p in loc if p not in ("body",)]
    return ".".join(parts) or "(root)"


def _validation_errors(errors: list[Any], prefix: str = "") -> list[dict[str, str]]:
    out = []
    for e in errors:
        name = _loc_to_field(e.get("loc", ()))
        if prefix and not name.startswith(prefix):
            name = f"{prefix}.{name}" if name != "(root)" else prefix
        out.append({"field": name, "message": str(e.get("msg", ""))})
    return out


def _qualnames(exc: BaseException) -> list[str]:
    return [f"{cls.__module__}.{cls.__qualname__}" for cls in type(exc).__mro__]


def problem_for_exception(exc: BaseException) -> Problem:
    """Return the problem document for any exception (the one mapping used by the API and the jobs)."""
    if isinstance(exc, ServiceError):
        return exc.problem
    if isinstance(exc, RequestValidationError):
        errs = _validation_errors(list(exc.errors()))
        return Problem(
            422,
            INVALID_INPUT,
            "Invalid input",
            "; ".join(f"{e['field']}: {e['message']}" for e in errs),
            errs,
        )
    if isinstance(exc, StarletteHTTPException):
        title = _HTTP_TITLES.get(exc.status_code, "HTTP error")
        return Problem(exc.status_code, "about:blank", title, str(exc.detail), headers=dict(exc.headers or {}))
    for name in _qualnames(exc):
        entry = ERROR_TABLE.get(name)
        if entry is None:
            continue
        status, type_, title = entry
        errors_fn = getattr(exc, "errors", None)
        if callable(errors_fn) and name.startswith("pydantic"):
            errs = _validation_errors(list(errors_fn()))
            detail = "; ".join(f"{e['field']}: {e['message']}" for e in errs)
            return Problem(status, type_, title, detail, errs)
        detail = str(exc) or title
        if status >= 500:
            detail = f"{title}: {detail}" if name.startswith("planner") else "internal error; see the service log"
        return Problem(status, type_, title, detail)
    return Problem(500, INTERNAL, "Internal error", "the service failed unexpectedly; see the service log")


def problem_response(problem: Problem, instance: str | None = None) -> JSONResponse:
    """Render a problem as an ``application/problem+json`` response."""
    return JSONResponse(
        problem.to_dict(instance),
        status_code=problem.status,
        media_type=PROBLEM_MEDIA_TYPE,
        headers=problem.headers,
    )


def _log(problem: Problem, exc: BaseException, path: str) -> None:
    if problem.status >= 500:
        logger.error("%s %s -> %s", path, type(exc).__name__, problem.status, exc_info=exc)


class ProblemMiddleware:
    """ASGI middleware turning any exception escaping a route into a problem document (5xx logged)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Run the app; on an exception before the response started, answer with its problem."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def _send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, _send)
        except Exception as exc:
            if started:
                raise
            problem = problem_for_exception(exc)
            _log(problem, exc, scope.get("path", ""))
            await problem_response(problem, scope.get("path"))(scope, receive, send)


class BodyLimitMiddleware:
    """ASGI middleware answering 413 (a problem document) for request bodies over ``max_bytes``.

    Paths starting with one of ``exempt`` (the raster upload, which streams to disk under its own limit)
    are not limited here. A declared ``Content-Length`` is refused before anything is read; a chunked body
    is counted as it arrives.
    """

    def __init__(self, app: ASGIApp, max_bytes: int, exempt: tuple[str, ...] = ()) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.exempt = exempt

    def _too_large(self) -> Problem:
        return Problem(413, PAYLOAD_TOO_LARGE, "Payload too large", f"the request body exceeds {self.max_bytes} bytes")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Check the declared length, then count the body while the app reads it."""
        if scope["type"] != "http" or str(scope.get("path", "")).startswith(self.exempt):
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", []):
            if name == b"content-length" and value.isdigit() and int(value) > self.max_bytes:
                await problem_response(self._too_large(), scope.get("path"))(scope, receive, send)
                return
        seen = 0

        async def _receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise ServiceError(413, PAYLOAD_TOO_LARGE, "Payload too large", self._too_large().detail)
            return message

        await self.app(scope, _receive, send)


async def _handle(request: Request, exc: Exception) -> JSONResponse:
    problem = problem_for_exception(exc)
    _log(problem, exc, request.url.path)
    return problem_response(problem, request.url.path)


def add_exception_handlers(app: FastAPI) -> None:
    """Install the problem-document handlers and middleware on ``app``."""
    app.add_exception_handler(StarletteHTTPException, _handle)
    app.add_exception_handler(RequestValidationError, _handle)
    app.add_exception_handler(ServiceError, _handle)
    app.add_middleware(ProblemMiddleware)
