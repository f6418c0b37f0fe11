"""FastAPI dependencies and their `Annotated` aliases (routes → deps → store → models)."""

from __future__ import annotations

from typing import Annotated

import anyio
from fastapi import Depends, HTTPException, Path, Query, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from backend.auth import Role, hash_token, role_allows
from backend.dispatcher import Dispatcher
from backend.services import ResponseCache, Services
from backend.store import ExperimentRecord, Store, TokenRecord

bearer = HTTPBearer(auto_error=False, description="An API token from `alec token create`.")


# Dependencies that do no I/O are `async def`: FastAPI runs sync ones in the thread pool, and
# each hop costs more than the work. The ones that read the database hop once, explicitly.


async def get_services(request: Request) -> Services:
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


async def get_store(services: ServicesDep) -> Store:
    return services.store


async def get_dispatcher(services: ServicesDep) -> Dispatcher:
    if services.dispatcher is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the dispatcher is not running")
    return services.dispatcher


async def get_cache(services: ServicesDep) -> ResponseCache:
    return services.cache


StoreDep = Annotated[Store, Depends(get_store)]
DispatcherDep = Annotated[Dispatcher, Depends(get_dispatcher)]
CacheDep = Annotated[ResponseCache, Depends(get_cache)]
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]


def _unauthorized(detail: str) -> HTTPException:
    return HTTPException(
        status.HTTP_401_UNAUTHORIZED, detail, headers={"WWW-Authenticate": "Bearer"}
    )


async def current_token(services: ServicesDep, creds: Credentials) -> TokenRecord | None:
    """The caller's token, if any; a token that is given but unknown is a 401."""
    if creds is None:
        return None
    digest = hash_token(creds.credentials)
    token = await anyio.to_thread.run_sync(services.store.token_by_hash, digest)
    if token is None:
        raise _unauthorized("invalid API token")
    if services.dispatcher is not None:
        services.dispatcher.touch_token(token.id)
    return token


TokenDep = Annotated[TokenRecord | None, Depends(current_token)]


async def require_read(services: ServicesDep, token: TokenDep) -> None:
    """Reads are open while the server binds to loopback; otherwise any valid token."""
    if token is None and not services.settings.loopback_only:
        raise _unauthorized("reading needs an API token when the server is not on loopback")


async def require_metrics(services: ServicesDep, token: TokenDep) -> None:
    """/metrics: open on loopback or with `ALEC_METRICS_PUBLIC=1`, otherwise any valid token
    (experiment counts and throughput are nobody else's business)."""
    settings = services.settings
    if token is None and not (settings.loopback_only or settings.metrics_public):
        raise _unauthorized("metrics need an API token when the server is not on loopback")


MetricsAccess = Annotated[None, Depends(require_metrics)]


def _require(role: Role) -> object:
    async def dep(token: TokenDep) -> TokenRecord:
        if token is None:
            raise _unauthorized(f"this needs an API token with role {role!r}")
        if not role_allows(token.role, role):
            raise HTTPException(
                status.HTTP_403_FORBIDDEN, f"this needs role {role!r}; the token has {token.role!r}"
            )
        return token

    return dep


ReadAccess = Annotated[None, Depends(require_read)]


async def current_stream_token(
    services: ServicesDep,
    creds: Credentials,
    token: Annotated[
        str | None,
        Query(description="API token, for event streams only: EventSource cannot send headers."),
    ] = None,
) -> TokenRecord | None:
    """The caller's token from the Authorization header or, on event streams, `?token=`.

    On loopback, where reads are open, an unknown query token is ignored rather than refused:
    unlike fetch, EventSource cannot retry without a stale token the browser saved."""
    if creds is not None or not token:
        return await current_token(services, creds)
    try:
        return await current_token(
            services, HTTPAuthorizationCredentials(scheme="Bearer", credentials=token)
        )
    except HTTPException:
        if services.settings.loopback_only:
            return None
        raise


async def require_stream_read(
    services: ServicesDep, token: Annotated[TokenRecord | None, Depends(current_stream_token)]
) -> None:
    """`require_read` for server-sent-event routes, which also take the token as a query."""
    if token is None and not services.settings.loopback_only:
        raise _unauthorized("reading needs an API token when the server is not on loopback")


StreamReadAccess = Annotated[None, Depends(require_stream_read)]
SubmitToken = Annotated[TokenRecord, Depends(_require("submit"))]
AdminToken = Annotated[TokenRecord, Depends(_require("admin"))]

ExperimentId = Annotated[int, Path(ge=1, le=2**62, description="Experiment id.")]


async def get_experiment(
    services: ServicesDep, experiment_id: ExperimentId, _read: ReadAccess
) -> ExperimentRecord:
    """The experiment of the path. Finished experiments never change (only deletion, which
    goes through the dispatcher, removes them), so they are served from memory."""
    return await _experiment(services, experiment_id)


async def get_stream_experiment(
    services: ServicesDep, experiment_id: ExperimentId, _read: StreamReadAccess
) -> ExperimentRecord:
    """`get_experiment` for event streams (token also as `?token=`)."""
    return await _experiment(services, experiment_id)


async def _experiment(services: Services, experiment_id: int) -> ExperimentRecord:
    """From memory when nothing was written since it was read (`Store.generation`)."""
    generation = services.store.generation  # before the read: a write meanwhile makes it stale
    rec = services.finished.get(experiment_id) or services.current.get(experiment_id, generation)
    if rec is None:
        rec = await anyio.to_thread.run_sync(services.store.get_experiment, experiment_id)
        if rec is not None:
            services.finished.remember(rec)
            services.current.put(generation, rec)
    if rec is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {experiment_id} not found")
    return rec


ExperimentDep = Annotated[ExperimentRecord, Depends(get_experiment)]
StreamExperimentDep = Annotated[ExperimentRecord, Depends(get_stream_experiment)]
