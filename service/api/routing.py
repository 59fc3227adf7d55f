"""The route class of operations with JSON request bodies: the body is decoded with orjson.

FastAPI decodes a JSON body with ``await request.json()`` on the event loop; with the standard library a
job submission's damage file holds the loop for about a millisecond per request, with orjson a fifth of it.
Decode errors stay :class:`json.JSONDecodeError` (orjson's is a subclass), so FastAPI still answers them
with a 422 ``json_invalid`` naming the position.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.routing import APIRoute

from service import json_codec


class JSONBodyRequest(Request):
    """A request whose :meth:`json` decodes the body with orjson (once)."""

    async def json(self) -> Any:
        """Return the decoded JSON body."""
        if not hasattr(self, "_json"):
            self._json = json_codec.loads(await self.body())
        return self._json


class JSONBodyRoute(APIRoute):
    """An :class:`~fastapi.routing.APIRoute` handing its handler a :class:`JSONBodyRequest`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        """Wrap FastAPI's handler so that it reads the body through :class:`JSONBodyRequest`."""
        handler = super().get_route_handler()

        async def route_handler(request: Request) -> Response:
            return await handler(JSONBodyRequest(request.scope, request.receive))

        return route_handler
