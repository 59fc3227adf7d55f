"""Write the OpenAPI document of the app: ``python -m service.openapi_export openapi/openapi.json``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from service.app import create_app
from service.settings import Settings


def openapi_document() -> dict[str, Any]:
    """Return the OpenAPI document (independent of the environment: default settings)."""
    app = create_app(Settings(_env_file=None))  # type: ignore[call-arg]
    return app.openapi()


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


def main(argv: Sequence[str] | None = None) -> int:
    """Write the document to the given path."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(render(openapi_document()), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
