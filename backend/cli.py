"""What `alec serve` and `alec token create` do (commands declared in `lab/cli_serve.py`).

Also runnable on its own: `python -m backend.cli serve …` / `python -m backend.cli token create`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from fastapi.exceptions import RequestValidationError

from backend.settings import Settings
from lab.cli_errors import fail

DEMO = {"preset": "ebii", "trials": 4, "steps": 100_000, "period": 5_000, "seed": 0}


def settings_with(**overrides: Any) -> Settings:
    """Settings from the environment, with the given non-None values on top."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})


def _queue_demo(services: Any) -> None:
    from backend.schemas import ExperimentCreate
    from backend.services import code_version
    from backend.validation import build_spec

    _, total = services.store.list_experiments(limit=1, offset=0)
    if total:
        return
    spec, preset, name = build_spec(ExperimentCreate.model_validate(DEMO))
    rec, _ = services.dispatcher.create(spec, f"demo: {name}", preset, None, code_version())
    typer.echo(f"queued demo experiment {rec.id} ({name}, 4 trials × 100,000 steps)")


def _import_results(services: Any, files: list[Path]) -> None:
    """Load results files as completed experiments, as `POST /api/experiments/import` does."""
    from backend.validation import readable, results_document
    from lab.report import read_document

    for path in files:
        try:
            doc = results_document(read_document(path))
        except ValueError as exc:
            fail(f"--import {path}: {exc}")
        except RequestValidationError as exc:
            fail(f"--import {path}: {readable(exc)[0]}")
        name = f"{doc.controller} ({path.parent.name})"
        rec, created = services.dispatcher.import_results(
            doc.spec, doc.rows, name, doc.preset, doc.key, doc.stored_version
        )
        if created:
            typer.echo(f"imported {path} as experiment {rec.id}")


def run_server(
    *,
    host: str | None = None,
    port: int | None = None,
    workers: int | None = None,
    executor: str | None = None,
    demo: bool = False,
    imports: list[Path] | None = None,
) -> None:
    """Serve the API with uvicorn; the app's lifespan starts dispatcher and executor."""
    import uvicorn

    from backend.main import FRONTEND, create_app
    from backend.services import Services

    settings = settings_with(host=host, port=port, workers=workers, executor=executor)
    services = Services(settings)
    services.start()
    live = None
    try:
        live = _start_live(settings)
        if demo:
            _queue_demo(services)
        _import_results(services, imports or [])  # after: the demo only goes into an empty db
        base = f"http://{settings.host}:{settings.port}"
        if FRONTEND.is_dir():  # the built dashboard, mounted at /
            typer.echo(f"dashboard       {base}/")
        typer.echo(f"ALEC Lab API    {base}/api/experiments")
        typer.echo(f"OpenAPI docs    {base}/docs")
        if live is not None:
            typer.echo(f"live view       {base}/live/ (viser on 127.0.0.1:{settings.live_port})")
        typer.echo(
            f"database {services.store.engine.url.render_as_string(hide_password=True)}; "
            f"executor {settings.executor} × {settings.workers}"
        )
        app = create_app(settings, services=services)
        uvicorn.run(app, host=settings.host, port=settings.port, log_level="info")
    finally:
        if live is not None:
            live.stop()
        services.stop()


def _start_live(settings: Settings) -> Any:
    """The live view as a child process, or None (disabled, or its port is taken: the API
    still serves, /live/ answers 503)."""
    if not settings.live:
        return None
    from backend import live_proxy

    try:
        return live_proxy.start_for(settings)
    except live_proxy.LivePortInUseError as exc:
        typer.echo(f"warning: {exc}", err=True)
        return None


def create_token(*, role: str, name: str | None = None) -> str:
    """Create a token of `role`, print it alone on the last line, return it."""
    from backend.auth import ROLES, hash_token, new_token
    from backend.store import Store

    if role not in ROLES:
        raise typer.BadParameter(f"role must be one of {', '.join(ROLES)}", param_hint="--role")
    settings = Settings()
    store = Store(settings.resolved_database_url)
    try:
        store.migrate()
        token = new_token()
        rec = store.add_token(hash_token(token), role, name)
    finally:
        store.dispose()
    typer.echo(f"created {role} token {rec.id}; it is shown only once:", err=True)
    typer.echo(token)
    return token


def main() -> None:
    from lab.cli_serve import register

    app = typer.Typer(help="ALEC Lab experiment service.", no_args_is_help=True)
    register(app)
    app()


if __name__ == "__main__":
    main()
