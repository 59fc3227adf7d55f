"""The OpenAPI document: FastAPI's, with every error response a ``ProblemDetails`` problem document.

FastAPI documents request-validation errors as its own ``HTTPValidationError``; this API answers them
(and every other error) as RFC 7807 problems, so the document says so, and generated clients get one
error model. ``ergosar openapi openapi/openapi.json`` writes the committed document (``make openapi``);
a test checks that it matches the app.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from service.problems import PROBLEM_MEDIA_TYPE

_PROBLEM_REF = {"$ref": "#/components/schemas/ProblemDetails"}


def build_openapi(app: FastAPI) -> dict[str, Any]:
    """Return (and cache on the app) the patched OpenAPI document."""
    if app.openapi_schema:
        return app.openapi_schema
    doc = get_openapi(
        title=app.title,
        version=app.version,
        description=app.description,
        routes=app.routes,
        servers=[{"url": "/"}],
    )
    for path_item in doc.get("paths", {}).values():
        for op in path_item.values():
            responses = op.get("responses", {})
            for code, resp in responses.items():
                if not str(code).startswith(("4", "5")):
                    continue
                resp["content"] = {PROBLEM_MEDIA_TYPE: {"schema": _PROBLEM_REF}}
                if code == "422":
                    resp["description"] = "invalid input: a problem document naming the field"
    schemas = doc.get("components", {}).get("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        schemas.pop(name, None)
    app.openapi_schema = doc
    return doc


def install(app: FastAPI) -> None:
    """Make ``app.openapi()`` return the patched document."""
    app.openapi = lambda: build_openapi(app)  # type: ignore[method-assign]
