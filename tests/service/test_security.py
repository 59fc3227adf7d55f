"""Security properties that need no live server: ids and paths, secrets, CORS, key comparison."""

from __future__ import annotations

import asyncio
import uuid
from pathlib import Path

import httpx
import pytest

from service.api.deps import owner_of_key
from service.app import create_app
from service.jobs.artifacts import ArtifactStore
from service.settings import Settings


@pytest.mark.parametrize("bad", ["../../etc/passwd", "..", "", "a/b", "5b1f", str(uuid.uuid4()).upper() + "/.."])
def test_paths_are_built_from_service_ids_only(tmp_path: Path, bad: str) -> None:
    store = ArtifactStore(tmp_path)
    with pytest.raises(ValueError):
        store.raster_path(bad)
    with pytest.raises(ValueError):
        store.job_dir(bad)
    good = str(uuid.uuid4())
    for name in ("../x", "/etc/passwd", ".hidden", "a/b", ""):
        with pytest.raises(ValueError):
            store.job_file(good, name)
    inside = [store.raster_path(good), store.job_file(good, "information-map.tif"), store.upload_tmp(good)]
    assert all(p.resolve().is_relative_to(tmp_path.resolve()) for p in inside)


def test_api_keys_are_secrets(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ERGOSAR_API_KEYS", "very-secret-1,very-secret-2")
    s = Settings()
    assert "very-secret" not in repr(s) and "very-secret" not in str(s.model_dump())
    owner = owner_of_key("very-secret-1")
    assert len(owner) == 32 and "very-secret" not in owner and owner != owner_of_key("very-secret-2")


def _preflight(app_settings: Settings, origin: str = "https://gis.example") -> dict[str, str]:
    async def _go() -> httpx.Response:
        # no lifespan: CORS answers before any route
        transport = httpx.ASGITransport(app=create_app(app_settings))
        async with httpx.AsyncClient(transport=transport, base_url="http://ergosar.test") as client:
            return await client.options(
                "/processes", headers={"Origin": origin, "Access-Control-Request-Method": "POST"}
            )

    return {k.lower(): v for k, v in asyncio.run(_go()).headers.items()}


def test_cors_is_off_by_default_and_configurable(tmp_path: Path) -> None:
    assert "access-control-allow-origin" not in _preflight(Settings(data_dir=tmp_path))
    on = Settings(data_dir=tmp_path, cors_origins="https://gis.example")  # type: ignore[arg-type]
    assert _preflight(on)["access-control-allow-origin"] == "https://gis.example"
    assert "access-control-allow-origin" not in _preflight(on, "https://evil.example")
