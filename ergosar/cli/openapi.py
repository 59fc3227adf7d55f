"""``ergosar openapi FILE``: write the API's OpenAPI document (the committed ``openapi/openapi.json``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ergosar.cli.options import Subparsers


def register(sub: Subparsers) -> None:
    """Add the ``openapi`` sub-command."""
    p = sub.add_parser("openapi", help="write the OpenAPI document of the HTTP API")
    p.add_argument("out", type=Path, help="file to write (e.g. openapi/openapi.json)")
    p.set_defaults(func=run)


def openapi_document() -> dict[str, Any]:
    """Return the OpenAPI document (independent of the environment: default settings)."""
    from service.app import create_app
    from service.settings import Settings

    return create_app(Settings(_env_file=None)).openapi()


def _ordered(node: Any, key: str = "") -> Any:
    """Keys sorted, except that a ``content`` map lists ``application/json`` first.

    Generated clients (openapi-python-client) type a response by the first media type they can parse;
    ``get_job_results`` also answers ``application/geo+json``, which sorts before ``application/json``.
    """
    if isinstance(node, dict):
        keys = sorted(node)
        if key == "content" and "application/json" in node:
            keys.remove("application/json")
            keys.insert(0, "application/json")
        return {k: _ordered(node[k], k) for k in keys}
    if isinstance(node, list):
        return [_ordered(v) for v in node]
    return node


def render(doc: dict[str, Any]) -> str:
    """Return the document as the committed text (indented, keys in a stable order, newline at the end)."""
    return json.dumps(_ordered(doc), indent=2, ensure_ascii=False) + "\n"


def run(args: argparse.Namespace) -> int:
    """Write the document to ``args.out``; returns 0."""
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(render(openapi_document()), encoding="utf-8")
    return 0
