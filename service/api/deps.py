"""FastAPI dependencies as ``Annotated`` aliases: settings, stores, dispatcher and the caller's identity.

They are ``async`` because none of them blocks: FastAPI then calls them on the event loop instead of
handing each one to the thread pool.
"""

from __future__ import annotations

import hashlib
import hmac
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from service.jobs.artifacts import ArtifactStore
from service.jobs.store import JobStore
from service.problems import UNAUTHORIZED, ServiceError
from service.settings import Settings
from service.workers.dispatch import Dispatcher


async def get_app_settings(request: Request) -> Settings:
    """Return the settings the app was created with."""
    settings: Settings = request.app.state.settings
    return settings


async def get_job_store(request: Request) -> JobStore:
    """Return the app's job store."""
    store: JobStore = request.app.state.store
    return store


async def get_artifacts(request: Request) -> ArtifactStore:
    """Return the app's artifact store."""
    artifacts: ArtifactStore = request.app.state.artifacts
    return artifacts


async def get_dispatcher(request: Request) -> Dispatcher:
    """Return the app's dispatcher."""
    dispatcher: Dispatcher = request.app.state.dispatcher
    return dispatcher


SettingsDep = Annotated[Settings, Depends(get_app_settings)]
JobStoreDep = Annotated[JobStore, Depends(get_job_store)]
ArtifactsDep = Annotated[ArtifactStore, Depends(get_artifacts)]
DispatcherDep = Annotated[Dispatcher, Depends(get_dispatcher)]

bearer = HTTPBearer(auto_error=False, description="an API key (only when the service has ERGOSAR_API_KEYS)")


def owner_of_key(key: str) -> str:
    """Return the owner id stored with rasters and jobs of an API key (a hash, never the key)."""
    return hashlib.sha256(key.encode()).hexdigest()[:32]


async def get_owner(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> str:
    """Return the caller's owner id: ``""`` without API keys, else the hash of a valid key (401 otherwise)."""
    if not settings.api_keys:
        return ""
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise ServiceError(
            401,
            UNAUTHORIZED,
            "Unauthorized",
            "send an API key as 'Authorization: Bearer <key>'",
            headers={"WWW-Authenticate": "Bearer"},
        )
    # constant time: every key is compared (digests of equal length), whichever matches, and no early exit
    given = hashlib.sha256(credentials.credentials.encode()).digest()
    owner = ""
    for secret in settings.api_keys:
        key = secret.get_secret_value()
        if hmac.compare_digest(given, hashlib.sha256(key.encode()).digest()):
            owner = owner_of_key(key)
    if owner:
        return owner
    raise ServiceError(
        401,
        UNAUTHORIZED,
        "Unauthorized",
        "the API key is not valid",
        headers={"WWW-Authenticate": 'Bearer error="invalid_token"'},
    )


OwnerDep = Annotated[str, Depends(get_owner)]
