"""The viewer's and the API docs' front-end assets: built by ``make viewer-assets`` into ``static/``.

``package.json`` / ``package-lock.json`` pin Leaflet and swagger-ui-dist from the npm registry;
``build.mjs`` copies them and ``src/`` (the viewer page, script and style) into ``static/`` (not
committed), which the app serves at ``/static``. A wheel or image built after ``make viewer-assets``
carries ``static/`` as package data.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

HERE = Path(__file__).resolve().parent
STATIC_DIR = HERE / "static"
SWAGGER_JS = "vendor/swagger-ui/swagger-ui-bundle.js"
SWAGGER_CSS = "vendor/swagger-ui/swagger-ui.css"
FAVICON = "vendor/swagger-ui/favicon-32x32.png"
REQUIRED = ("viewer.html", "viewer.js", "viewer.css", "vendor/leaflet/leaflet.js", SWAGGER_JS, SWAGGER_CSS)


def missing_assets() -> list[str]:
    """The built files that are not there (empty when ``make viewer-assets`` has run)."""
    return [name for name in REQUIRED if not (STATIC_DIR / name).is_file()]


@lru_cache(maxsize=1)
def _template() -> str:
    path = STATIC_DIR / "viewer.html"
    if not path.is_file():
        path = HERE / "src" / "viewer.html"
    return path.read_text(encoding="utf-8")


def viewer_html(*, static: str, data: str) -> str:
    """The viewer page with its asset prefix and data URL filled in (both relative to the page)."""
    return _template().replace("__STATIC__", static).replace("__DATA__", data)
