"""The FastAPI application: `create_app(settings)`; uvicorn runs `backend.main:app`."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from backend import live_proxy, logs
from backend.executors import Executor
from backend.guard import RequestGuard
from backend.routes import experiments, misc, paper, studies
from backend.services import Services, code_version
from backend.settings import Settings
from backend.validation import validation_handler

DESCRIPTION = """\
Run robot-learning experiments from Gadanho's ALEC paper (JMLR 2003): submit a controller
(a preset or a full spec) × a world × N trials, follow progress, read learning curves and table
summaries computed on the server, compare two controllers with RANOVA.

Writes need `Authorization: Bearer TOKEN` (`alec token create --role submit|admin`), checked
before the body is read; reads (and /metrics) are open while the server listens on loopback only,
and then only to requests whose Host is a loopback name. Request bodies are limited to
`ALEC_MAX_BODY_BYTES` (imports: `ALEC_MAX_IMPORT_BYTES`): 413 beyond.
"""


def create_app(
    settings: Settings | None = None,
    *,
    services: Services | None = None,
    executor: Executor | None = None,
) -> FastAPI:
    """The app. Its lifespan migrates the database and starts the dispatcher and executor
    (unless `services` were started by the caller)."""
    settings = settings or (services.settings if services else Settings())
    services = services or Services(settings, executor=executor)

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        owned = not services.started
        if owned:
            await anyio.to_thread.run_sync(services.start)
        try:
            yield
        finally:
            if owned:
                await anyio.to_thread.run_sync(services.stop)

    app = FastAPI(
        title="ALEC Lab",
        version=code_version(),
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # FastAPI's own /docs and /redoc load their scripts from a CDN
        redoc_url=None,
    )
    _install_docs(app)
    app.state.services = services
    app.add_exception_handler(RequestValidationError, validation_handler)
    logs.redact_tokens()
    app.add_middleware(RequestGuard, services=services, routes=lambda: app.router.routes)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "If-None-Match"],
            expose_headers=["ETag"],
        )
    app.include_router(experiments.router)
    app.include_router(studies.router)
    app.include_router(misc.api)
    app.include_router(paper.router)
    app.include_router(misc.root)
    if settings.live:  # the live view's proxy (/live/, HTTP + websocket), API read rule
        live_proxy.install(app, settings.live_port, live_proxy.read_access(services))
    else:  # install() adds the checkpoint-blob route too; without the live view, only that
        app.include_router(live_proxy.checkpoints)
    _document_open_reads(app, settings)
    if FRONTEND.is_dir():  # the built dashboard (`make setup-frontend`), after every API route
        app.mount("/", StaticFiles(directory=FRONTEND, html=True), name="dashboard")
    return app


FRONTEND = Path(__file__).resolve().parent.parent / "frontend" / "dist"
SWAGGER = "/swagger"
"""Where the dashboard build puts Swagger UI's assets (frontend/scripts/copy-swagger.mjs, from
the swagger-ui-dist package): served by the app itself, so /docs works offline."""


def _install_docs(app: FastAPI) -> None:
    """/docs: Swagger UI from the app's own files; without the dashboard build, a page that
    says how to get it (and where the OpenAPI document is), never a CDN."""

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        if not (FRONTEND / SWAGGER.strip("/") / "swagger-ui-bundle.js").is_file():
            return HTMLResponse(
                "<!doctype html><title>ALEC Lab API</title><h1>ALEC Lab API</h1>"
                "<p>The interactive docs need the dashboard build (<code>make setup-frontend"
                "</code>). The OpenAPI document is at <a href='/openapi.json'>/openapi.json</a>."
                "</p>"
            )
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} — API",
            swagger_js_url=f"{SWAGGER}/swagger-ui-bundle.js",
            swagger_css_url=f"{SWAGGER}/swagger-ui.css",
            swagger_favicon_url=f"{SWAGGER}/favicon-32x32.png",
            # Swagger UI's default validator badge fetches an image from the internet.
            swagger_ui_parameters={"validatorUrl": None},
        )


READS_WITHOUT_TOKEN = ("get", "head")
READ_POSTS = ("/api/compare", "/api/compare/check")


def _document_open_reads(app: FastAPI, settings: Settings) -> None:
    """On loopback, reads take a token but do not need one: say so in OpenAPI (an empty
    security requirement is the alternative to the bearer token)."""
    base = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = base()
        if settings.loopback_only:
            for path, ops in schema.get("paths", {}).items():
                for method, op in ops.items():
                    read = method in READS_WITHOUT_TOKEN or path in READ_POSTS
                    if read and op.get("security") and {} not in op["security"]:
                        op["security"] = [{}, *op["security"]]
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def app() -> FastAPI:
    """uvicorn factory: `uvicorn --factory backend.main:app` (settings from the environment)."""
    return create_app()
