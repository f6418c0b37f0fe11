"""The request guard: what every request passes before a route sees it (one ASGI middleware).

1. host   — while bound to loopback, the Host header must be a loopback name or address (or in
            `ALEC_ALLOWED_HOSTS`): DNS rebinding cannot reach the open reads;
2. method — HEAD runs the GET route without its body, OPTIONS answers 204 with `Allow`, and a
            method a path does not take is a 405 with `Allow` (the dashboard's static mount at
            `/` would otherwise answer them as missing files);
3. token  — a write route refuses a request without a valid token before reading its body;
4. size   — a body over `ALEC_MAX_BODY_BYTES` (imports: `ALEC_MAX_IMPORT_BYTES`) is a 413,
            from its Content-Length or as soon as the stream passes the limit, never read whole;
5. JSON   — a body that is not UTF-8, not JSON, nested too deeply, or holds NaN/±Infinity (which
            Python's JSON parser accepts) is a 422 naming the field, before anything is stored.
"""

from __future__ import annotations

import ipaddress
import json
import math
import re
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any, Final

import anyio
from starlette.routing import Match, Mount
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.auth import hash_token
from backend.services import Services
from backend.validation import message

MAX_JSON_DEPTH: Final = 64
"""Deepest JSON nesting a body may have (a full experiment spec is 5 levels deep)."""
MAX_INT_DIGITS: Final = 100
"""Longest integer a body may hold (no field takes more than 19 digits; Python refuses to
convert more than 4300)."""
IMPORT_PATH: Final = "/api/experiments/import"
OPEN_POSTS: Final = ("/api/compare", "/api/compare/check")
"""POST routes that are reads: open without a token while on loopback (as `deps.require_read`)."""
OPEN_POST_PATTERN: Final = re.compile(r"^/api/experiments/[0-9]+/trials/[0-9]+/resimulate$")
"""Re-simulating an imported trial changes no result (issue 18): a read, like OPEN_POSTS."""
BODY_METHODS: Final = frozenset({"POST", "PUT", "PATCH", "DELETE"})
ROUTE_METHODS: Final = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")


class _TooLargeError(Exception):
    """The request body passed its limit while streaming in."""


def host_allowed(host_header: str, extra: list[str]) -> bool:
    """Whether a Host header names this machine's loopback (or one of `extra`)."""
    host = host_header.strip().lower()
    if host.startswith("["):  # [::1]:8000
        host = host[1 : host.find("]")] if "]" in host else host
    elif host.count(":") == 1:
        host = host.split(":", 1)[0]
    if host == "localhost" or host.endswith(".localhost") or host in (e.lower() for e in extra):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _problem(loc: list[str | int], msg: str) -> dict[str, Any]:
    """A 422 body as `backend.validation.validation_handler` writes them."""
    errors = [{"type": "value_error", "loc": loc, "msg": msg}]
    return {"message": message(errors), "detail": errors}


class _NonFinite:
    """What the JSON parser returns for NaN, Infinity, -Infinity and numbers that overflow."""

    def __init__(self, text: str) -> None:
        self.text = text


def _non_finite_float(text: str) -> float | _NonFinite:
    value = float(text)
    return value if math.isfinite(value) else _NonFinite(text)


class _HugeInt:
    """What the JSON parser returns for an integer too long to convert (and to be any field)."""

    def __init__(self, text: str) -> None:
        self.digits = len(text.lstrip("-"))


def _bounded_int(text: str) -> int | _HugeInt:
    return int(text) if len(text) <= MAX_INT_DIGITS else _HugeInt(text)


def json_problem(body: bytes) -> dict[str, Any] | None:
    """What is wrong with a JSON body, as a 422 answer, or None."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        return _problem(["body"], f"not UTF-8 text (byte {exc.start})")
    try:
        doc = json.loads(
            text, parse_constant=_NonFinite, parse_float=_non_finite_float, parse_int=_bounded_int
        )
    except RecursionError:
        return _problem(["body"], f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
    except ValueError as exc:  # JSONDecodeError, or an integer of more than 4300 digits
        return _problem(["body"], f"not valid JSON ({exc})")
    stack: list[tuple[Any, list[str | int]]] = [(doc, ["body"])]
    while stack:
        value, loc = stack.pop()
        if len(loc) > MAX_JSON_DEPTH + 1:
            return _problem(["body"], f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
        if isinstance(value, _NonFinite):
            return _problem(loc, f"not a finite number ({value.text})")
        if isinstance(value, _HugeInt):
            return _problem(loc, f"integer too large ({value.digits} digits)")
        if isinstance(value, dict):
            stack += [(v, [*loc, k]) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(v, [*loc, i]) for i, v in enumerate(value)]
    return None


async def _answer(
    send: Send, status: int, body: dict[str, Any] | None, headers: dict[str, str] | None = None
) -> None:
    raw = b"" if body is None else json.dumps(body).encode()
    head = [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    if body is not None:
        head.append((b"content-type", b"application/json"))
    head.append((b"content-length", str(len(raw)).encode()))
    await send({"type": "http.response.start", "status": status, "headers": head})
    await send({"type": "http.response.body", "body": raw})


class RequestGuard:
    """The ASGI middleware of the module docstring, around the whole app."""

    def __init__(self, app: ASGIApp, services: Services, routes: Callable[[], list[Any]]) -> None:
        self.app = app
        self.services = services
        self.routes = routes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        settings = self.services.settings
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if settings.loopback_only and not host_allowed(host, settings.allowed_hosts):
            if scope["type"] == "websocket":
                return await send({"type": "websocket.close", "code": 1008})
            msg = (
                f"Host {host!r} is not a loopback name: this server listens on loopback only "
                "(add the name to ALEC_ALLOWED_HOSTS to allow it)"
            )
            return await _answer(send, 400, {"detail": msg})
        if scope["type"] == "websocket":
            return await self.app(scope, receive, send)
        method, path = scope["method"], scope["path"]
        if not self._routed(scope):
            allowed = self._methods(scope)
            if allowed:  # a route's path, not this method: never the dashboard's mount
                return await self._other_method(scope, receive, send, allowed)
        if method in BODY_METHODS and path.startswith("/api/"):
            return await self._body_route(scope, receive, send, headers)
        return await self.app(scope, receive, send)

    # 2. method -------------------------------------------------------------------------------

    def _routed(self, scope: Scope) -> bool:
        """Whether a route (not the dashboard's catch-all mount) takes this method here."""
        return any(
            r.matches(scope)[0] == Match.FULL for r in self.routes() if not isinstance(r, Mount)
        )

    def _methods(self, scope: Scope) -> set[str]:
        """The methods the routes take at this path (empty: no route's path). Needed only for
        a request no route takes as it is: the common case costs one match."""
        return {m for m in ROUTE_METHODS if self._routed({**scope, "method": m})}

    async def _other_method(
        self, scope: Scope, receive: Receive, send: Send, allowed: set[str]
    ) -> None:
        allow = sorted(allowed | ({"HEAD"} if "GET" in allowed else set()) | {"OPTIONS"})
        if scope["method"] == "OPTIONS":
            return await _answer(send, 204, None, {"Allow": ", ".join(allow)})
        if scope["method"] != "HEAD" or "GET" not in allowed:
            return await _answer(
                send, 405, {"detail": "Method Not Allowed"}, {"Allow": ", ".join(allow)}
            )

        async def headless(message: Message) -> None:
            if message["type"] == "http.response.body":
                message = {**message, "body": b""}
            await send(message)

        await self.app({**scope, "method": "GET"}, receive, headless)

    # 3.-5. token, size, JSON -----------------------------------------------------------------

    async def _body_route(
        self, scope: Scope, receive: Receive, send: Send, headers: dict[str, str]
    ) -> None:
        settings = self.services.settings
        path = scope["path"]
        open_post = path in OPEN_POSTS or OPEN_POST_PATTERN.match(path) is not None
        if not (open_post and settings.loopback_only):
            refusal = await self._token_refusal(headers.get("authorization"))
            if refusal is not None:
                return await _answer(send, 401, {"detail": refusal}, {"WWW-Authenticate": "Bearer"})
        limit = settings.max_import_bytes if path == IMPORT_PATH else settings.max_body_bytes
        too_large = {"detail": f"the request body exceeds {limit} bytes (the limit of {path})"}
        declared = headers.get("content-length", "")
        if declared.isdigit() and int(declared) > limit:
            return await _answer(send, 413, too_large, {"Connection": "close"})
        try:
            body = await _read_body(receive, limit)
        except _TooLargeError:
            return await _answer(send, 413, too_large, {"Connection": "close"})
        kind = headers.get("content-type", "application/json").split(";")[0].strip().lower()
        if body and (kind == "application/json" or kind.endswith("+json")):
            problem = json_problem(body)
            if problem is not None:
                return await _answer(send, 422, problem)
        await self.app(scope, _replay(body, receive), send)

    async def _token_refusal(self, authorization: str | None) -> str | None:
        """Why a write without reading its body is refused, or None for a known token."""
        scheme, _, credentials = (authorization or "").partition(" ")
        if scheme.lower() != "bearer" or not credentials.strip():
            return "this needs an API token (Authorization: Bearer TOKEN)"
        digest = hash_token(credentials.strip())
        token = await anyio.to_thread.run_sync(self.services.store.token_by_hash, digest)
        return None if token is not None else "invalid API token"


async def _read_body(receive: Receive, limit: int) -> bytes:
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            break
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > limit:
            raise _TooLargeError
        chunks.append(chunk)
        if not message.get("more_body", False):
            break
    return b"".join(chunks)


def _replay(body: bytes, receive: Receive) -> Callable[[], Awaitable[MutableMapping[str, Any]]]:
    """A receive channel that hands the app the body read already, then the real channel (for
    the disconnect a streaming response waits for)."""
    sent = False

    async def replay() -> MutableMapping[str, Any]:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay
