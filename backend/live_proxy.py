"""`/live/`: the viser live view, reverse-proxied from its loopback port with the API's auth.

    from backend import live_proxy
    live_proxy.install(app, settings.live_port, live_proxy.read_access(services))   # create_app
    live = live_proxy.start_for(settings)     # run_server, before uvicorn.run
    ...
    live.stop()                               # run_server, finally

The live server (`live.server`) listens on 127.0.0.1 only; browsers reach it here. Its page is
one self-contained index.html that opens a websocket to its own URL without the query string
(`/live/` → `ws(s)://host/live`), so both HTTP and the websocket go through this router.

What to show comes from the address: `/live/?experiment=16&trial=5&period=3` (or `&step=S`)
redirects to `/live/experiment/16/trial/5/period/3/`, the same page under a path that carries
the choice, because the page's websocket URL keeps the path but drops the query. The websocket
of that page (`/live/experiment/16/trial/5/period/3`) is relayed to the live server as
`ws://127.0.0.1:PORT/?experiment=16&trial=5&period=3`, where the session reads it
(`live.server`). A value that is not a whole number is a 422 naming the parameter.

Authentication follows the API's read rule: open while the API binds to loopback, otherwise a
valid token is needed. Browsers cannot set headers on a websocket, so besides
`Authorization: Bearer TOKEN` the token is accepted as `?token=` (the page is then redirected
to itself without it, with the token kept in an HttpOnly cookie scoped to `/live`) or as that
cookie.

The backend never imports `live` (import contract: backend and live are independent layers);
`start_live` runs it as a child process, `python -m live`.

`install` also adds `GET /api/experiments/{id}/trials/{index}/checkpoints/{period}` (the
checkpoint blob the live view replays from) unless the app already has that route.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Annotated
from urllib.parse import urlencode

import anyio
import httpx
import websockets
from fastapi import APIRouter, FastAPI, HTTPException, Path, Request, Response, WebSocket, status
from fastapi.responses import RedirectResponse, StreamingResponse
from starlette.background import BackgroundTask
from starlette.routing import Mount
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import connect as ws_connect

from backend.auth import hash_token
from backend.deps import ExperimentDep, StoreDep
from backend.routes.common import R401, R404
from backend.services import Services
from backend.settings import Settings, is_loopback

log = logging.getLogger("alec.live_proxy")

PREFIX = "/live"
SELECTION = ("experiment", "trial", "period", "step")
"""URL parameters that choose what the live view opens (each a whole number ≥ 0)."""
COOKIE = "alec_live_token"
"""The cookie that carries the token for the page's websocket (HttpOnly, Path=/live)."""
TokenCheck = Callable[[str | None], bool]
"""Is a request that carries this token (None: no token) allowed to watch?"""
_HOP_BY_HOP = {
    "connection",
    "keep-alive",
    "proxy-authenticate",
    "proxy-authorization",
    "te",
    "trailers",
    "transfer-encoding",
    "upgrade",
    "content-length",
    "server",
    "date",
}


def read_access(services: Services) -> TokenCheck:
    """The API's read rule (`backend.deps.require_read`) as a token check: anyone while the
    server binds to loopback, otherwise any valid API token."""

    def check(token: str | None) -> bool:
        if services.settings.loopback_only:
            return True
        if not token:
            return False
        return services.store.token_by_hash(hash_token(token)) is not None

    return check


def _token(
    headers: Mapping[str, str], query: Mapping[str, str], cookies: Mapping[str, str]
) -> str | None:
    """The caller's token: the Authorization header, else `?token=`, else the cookie."""
    auth = headers.get("authorization")
    if auth and auth.lower().startswith("bearer "):
        return auth[7:].strip() or None
    return query.get("token") or cookies.get(COOKIE) or None


def _unauthorized() -> HTTPException:
    return HTTPException(
        status.HTTP_401_UNAUTHORIZED,
        "watching needs an API token when the server is not on loopback: send "
        "`Authorization: Bearer TOKEN` or open /live/?token=TOKEN",
        headers={"WWW-Authenticate": "Bearer"},
    )


def _whole(name: str, raw: str) -> int:
    if not raw.isdigit() or len(raw) > 12:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_ENTITY, f"{name}: must be a whole number ≥ 0, got {raw!r}"
        )
    return int(raw)


def split_selection(path: str) -> tuple[dict[str, int], str]:
    """`experiment/16/trial/5/rest` -> ({experiment: 16, trial: 5}, "rest"): the leading
    key/value segments that choose what to show, and the path left for the live server."""
    parts = path.split("/")
    chosen: dict[str, int] = {}
    while len(parts) >= 2 and parts[0] in SELECTION:
        chosen[parts[0]] = _whole(parts[0], parts[1])
        parts = parts[2:]
    return chosen, "/".join(parts)


def selection_path(chosen: Mapping[str, int]) -> str:
    """{experiment: 16, trial: 5} -> "experiment/16/trial/5/" (SELECTION order)."""
    return "".join(f"{k}/{chosen[k]}/" for k in SELECTION if k in chosen)


def live_router(live_port: int, token_check: TokenCheck) -> APIRouter:
    """The `/live` routes proxying to the viser server at 127.0.0.1:`live_port`."""
    router = APIRouter(prefix=PREFIX, include_in_schema=False)
    upstream = f"127.0.0.1:{live_port}"

    async def allowed(token: str | None) -> bool:
        return await anyio.to_thread.run_sync(token_check, token)

    @router.get("")
    async def live_root(request: Request) -> Response:
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"{PREFIX}/{query}", status.HTTP_307_TEMPORARY_REDIRECT)

    @router.api_route("/{path:path}", methods=["GET", "HEAD"])
    async def live_http(request: Request, path: str) -> Response:
        query = dict(request.query_params)
        token = _token(request.headers, query, dict(request.cookies))
        if not await allowed(token):
            raise _unauthorized()
        if "token" in query:  # keep the token out of the address bar and of the history
            query.pop("token")
            rest = f"?{urlencode(query)}" if query else ""
            response: Response = RedirectResponse(
                f"{PREFIX}/{path}{rest}", status.HTTP_303_SEE_OTHER
            )
            _set_cookie(response, request, token)
            return response
        chosen, path = split_selection(path)
        asked = {k: _whole(k, query.pop(k)) for k in SELECTION if k in query}
        if asked:  # the page's websocket drops the query: carry the choice in the path
            rest = f"?{urlencode(query)}" if query else ""
            where = selection_path({**chosen, **asked})
            return RedirectResponse(
                f"{PREFIX}/{where}{path}{rest}", status.HTTP_307_TEMPORARY_REDIRECT
            )
        client = httpx.AsyncClient(timeout=30.0)
        headers = {  # pass the client's encodings (httpx would add its own)
            "Accept": request.headers.get("accept", "*/*"),
            "Accept-Encoding": request.headers.get("accept-encoding", "identity"),
        }
        url = f"http://{upstream}/{path}" + (f"?{urlencode(query)}" if query else "")
        try:
            up = await client.send(client.build_request("GET", url, headers=headers), stream=True)
        except httpx.HTTPError:
            await client.aclose()
            raise HTTPException(
                status.HTTP_503_SERVICE_UNAVAILABLE, "the live view is not running"
            ) from None
        out_headers = {k: v for k, v in up.headers.items() if k.lower() not in _HOP_BY_HOP}
        out_headers["Cache-Control"] = "no-store"

        async def close() -> None:
            await up.aclose()
            await client.aclose()

        return StreamingResponse(
            up.aiter_raw(),
            status_code=up.status_code,
            headers=out_headers,
            background=BackgroundTask(close),
        )

    async def live_ws(websocket: WebSocket, path: str = "") -> None:
        token = _token(websocket.headers, dict(websocket.query_params), dict(websocket.cookies))
        if not await allowed(token):
            await websocket.close(code=1008, reason="an API token is needed")
            return
        try:
            chosen, _ = split_selection(path.strip("/"))
        except HTTPException:
            await websocket.close(code=1008, reason="a live view parameter is not a number")
            return
        offered = [
            p.strip()
            for p in websocket.headers.get("sec-websocket-protocol", "").split(",")
            if p.strip()
        ]
        try:
            upstream_ws = await ws_connect(
                f"ws://{upstream}/" + (f"?{urlencode(chosen)}" if chosen else ""),
                subprotocols=[websockets.Subprotocol(p) for p in offered] or None,
                max_size=None,
                compression=None,
                open_timeout=10,
            )
        except (OSError, websockets.WebSocketException, TimeoutError):
            await websocket.close(code=1013, reason="the live view is not running")
            return
        await websocket.accept(subprotocol=upstream_ws.subprotocol)

        async def browser_to_live() -> None:
            while True:
                msg = await websocket.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                if msg.get("bytes") is not None:
                    await upstream_ws.send(msg["bytes"])
                elif msg.get("text") is not None:
                    await upstream_ws.send(msg["text"])

        async def live_to_browser() -> None:
            async for data in upstream_ws:
                if isinstance(data, bytes):
                    await websocket.send_bytes(data)
                else:
                    await websocket.send_text(data)

        tasks = [asyncio.create_task(browser_to_live()), asyncio.create_task(live_to_browser())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(  # either side hanging up ends the relay
                    asyncio.CancelledError,
                    WebSocketDisconnect,
                    websockets.WebSocketException,
                    RuntimeError,
                    OSError,
                ):
                    await t
            await upstream_ws.close()
            # A browser closing its tab is the normal end of a session, not an error: the
            # socket may already be gone when we close our side.
            with contextlib.suppress(RuntimeError, WebSocketDisconnect, OSError):
                await websocket.close()
            log.debug("live view websocket closed (%s)", websocket.client)

    router.add_api_websocket_route("", live_ws)
    router.add_api_websocket_route("/", live_ws)
    router.add_api_websocket_route("/{path:path}", live_ws)
    return router


def _set_cookie(response: Response, request: Request, token: str | None) -> None:
    if token:
        response.set_cookie(
            COOKIE,
            token,
            path=PREFIX,
            httponly=True,
            samesite="strict",
            secure=request.url.scheme == "https",
        )


# --- the checkpoint blob the live view replays from ---------------------------------------------

checkpoints = APIRouter(prefix="/api/experiments", tags=["experiments"])
CHECKPOINT_PATH = "/api/experiments/{experiment_id}/trials/{index}/checkpoints/{period}"


@checkpoints.get(
    "/{experiment_id}/trials/{index}/checkpoints/{period}",
    response_class=Response,
    responses={
        200: {
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
            "description": "The checkpoint blob (`lab.runner` format).",
        },
        **R401,
        **R404,
    },
)
def trial_checkpoint(
    exp: ExperimentDep,
    store: StoreDep,
    index: Annotated[int, Path(ge=0, le=2**31, description="Trial index (0-based).")],
    period: Annotated[int, Path(ge=0, le=2**31, description="Checkpointed period (0-based).")],
) -> Response:
    """The complete state of one trial at the end of `period` (sim, agent, RNG): the live view
    replays from it. Only periods listed by `.../checkpoints` are stored."""
    blob = store.checkpoints(exp.id, {index: period}).get(index)
    if blob is None:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"trial {index} of experiment {exp.id} has no checkpoint of period {period}",
        )
    return Response(blob, media_type="application/octet-stream")


def install(app: FastAPI, live_port: int, token_check: TokenCheck) -> None:
    """Mount `/live/` (HTTP + websocket proxy to 127.0.0.1:`live_port`) and, unless the app
    already serves it, the checkpoint blob route."""
    routes = app.router.routes
    before = len(routes)
    if CHECKPOINT_PATH not in {getattr(r, "path", None) for r in routes}:
        app.include_router(checkpoints)
    app.include_router(live_router(live_port, token_check))
    # A catch-all mount (the dashboard's static files at "/") would shadow routes added after
    # it: move ours in front of the first mount.
    added = routes[before:]
    del routes[before:]
    first_mount = next((i for i, r in enumerate(routes) if isinstance(r, Mount)), len(routes))
    routes[first_mount:first_mount] = added


# --- starting the live server (a child process: `python -m live`) ------------------------------


class LivePortInUseError(RuntimeError):
    """The live view's port is taken (viser would silently move to another port)."""


@dataclass
class LiveProcess:
    """The live view running as a child process; `stop()` ends it."""

    port: int
    process: subprocess.Popen[bytes]

    def ready(self, timeout: float = 120.0) -> None:
        """Wait until it listens; raises if it exits first or does not listen in time."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            code = self.process.poll()
            if code is not None:
                if code == 3:
                    raise LivePortInUseError(_port_message(self.port))
                raise RuntimeError(f"the live view exited with code {code}")
            try:  # a plain HTTP request: viser logs a bare TCP probe as a failed handshake
                httpx.get(f"http://127.0.0.1:{self.port}/alec-live-ready", timeout=2.0)
                return
            except httpx.HTTPError:
                time.sleep(0.3)
        raise RuntimeError(f"the live view did not listen on port {self.port} in {timeout:.0f} s")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _port_message(port: int) -> str:
    return (
        f"the live view cannot start: port {port} on 127.0.0.1 is already in use. Stop what "
        "listens there or set another port with ALEC_LIVE_PORT."
    )


def start_live(
    api_url: str, live_port: int, token: str | None = None, wait: bool = False
) -> LiveProcess:
    """Start the live view (`python -m live`) on 127.0.0.1:`live_port`, reading the API at
    `api_url` (with `token`, default `ALEC_LIVE_TOKEN`, needed when the API is not on
    loopback). Raises `LivePortInUseError` at once when the port is taken. With `wait`, returns once
    it listens (it takes a few seconds to import torch and numba); otherwise a failure to start
    is reported on stderr by the child. The child exits when this process dies."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", live_port))
        except OSError as e:
            if e.errno in (errno.EADDRINUSE, errno.EACCES):
                raise LivePortInUseError(_port_message(live_port)) from e
            raise
    env = dict(os.environ, ALEC_LIVE_PARENT_PID=str(os.getpid()))
    token = token if token is not None else os.environ.get("ALEC_LIVE_TOKEN")
    env.pop("ALEC_LIVE_TOKEN", None)
    if token:
        env["ALEC_LIVE_TOKEN"] = token  # the environment, never the command line
    cmd = [sys.executable, "-m", "live", "--port", str(live_port), "--api", api_url]
    live = LiveProcess(live_port, subprocess.Popen(cmd, env=env))
    if wait:
        live.ready()
    else:
        threading.Thread(target=_watch, args=(live,), name="alec-live-watch", daemon=True).start()
    return live


def start_for(settings: Settings) -> LiveProcess:
    """`start_live` for `alec serve`'s settings: the API as reachable from this machine, the
    live port, the token from `ALEC_LIVE_TOKEN` (warns when the API needs one and there is
    none)."""
    host = settings.host
    if host in ("", "0.0.0.0", "::", "[::]") or is_loopback(host):
        host = "127.0.0.1"
    elif ":" in host and not host.startswith("["):
        host = f"[{host}]"
    if not settings.loopback_only and not os.environ.get("ALEC_LIVE_TOKEN"):
        sys.stderr.write(
            "warning: the API is not on loopback, so the live view needs a token to read it: "
            "set ALEC_LIVE_TOKEN (alec token create --role submit)\n"
        )
    return start_live(f"http://{host}:{settings.port}", settings.live_port)


def _watch(live: LiveProcess) -> None:
    with contextlib.suppress(Exception):
        live.ready()
        return
    sys.stderr.write(f"warning: the live view on port {live.port} did not start; /live/ is 503\n")
