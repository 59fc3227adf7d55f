"""Security properties that need no live server: ids and paths, secrets, CORS, key comparison."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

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


def _preflight(app_settings: Settings) -> dict[str, str]:
    client = TestClient(create_app(app_settings))  # no lifespan: CORS answers before any route
    r = client.options(
        "/processes",
        headers={"Origin": "https://gis.example", "Access-Control-Request-Method": "POST"},
    )
    return {k.lower(): v for k, v in r.headers.items()}


def test_cors_is_off_by_default_and_configurable(tmp_path: Path) -> None:
    off = _preflight(Settings(data_dir=tmp_path))
    assert "access-control-allow-origin" not in off
    on = _preflight(Settings(data_dir=tmp_path, cors_origins="https://gis.example"))  # type: ignore[arg-type]
    assert on["access-control-allow-origin"] == "https://gis.example"
    other = TestClient(create_app(Settings(data_dir=tmp_path, cors_origins="https://gis.example")))  # type: ignore[arg-type]
    r = other.options("/processes", headers={"Origin": "https://evil.example", "Access-Control-Request-Method": "GET"})
    assert "access-control-allow-origin" not in {k.lower() for k in r.headers}
