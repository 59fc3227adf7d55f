"""Building absolute links from the request."""

from __future__ import annotations

from fastapi import Request

from service.api.models import Link


def url(request: Request, path: str) -> str:
    """Return the absolute URL of ``path`` (starting with ``/``) on this server."""
    return str(request.base_url).rstrip("/") + path


def link(
    request: Request, path: str, rel: str, type_: str | None = "application/json", title: str | None = None
) -> Link:
    """Return a :class:`Link` to ``path``."""
    return Link(href=url(request, path), rel=rel, type=type_, title=title)
