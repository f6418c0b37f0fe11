"""What `alec serve` and `alec token create` do (the commands are `cli/serve.py`).

Plain functions: what they have to say goes to the `echo` (stdout) and `warn` (stderr)
callbacks they are given; problems raise (`StartupImportError`, `ValueError`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from importlib.util import find_spec
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from fastapi.exceptions import RequestValidationError

from backend.settings import Settings

if TYPE_CHECKING:
    from backend.dispatcher import Dispatcher
    from backend.services import Services
    from backend.store import TokenRecord

Echo = Callable[[str], None]
"""Where a function's messages go: one line per call."""

DEMO: Final = {"preset": "ebii", "trials": 4, "steps": 100_000, "period": 5_000, "seed": 0}


class StartupImportError(ValueError):
    """A results file given to `alec serve --import` that cannot be imported (the message
    names the file and the problem)."""


def settings_with(**overrides: Any) -> Settings:
    """Settings from the environment, with the given non-None values on top."""
    return Settings(**{k: v for k, v in overrides.items() if v is not None})


def _dispatcher(services: Services) -> Dispatcher:
    assert services.dispatcher is not None, "services.start() first"
    return services.dispatcher


def queue_demo(services: Services, echo: Echo) -> None:
    """Queue the small demo experiment, if the database has no experiment yet (the services
    started)."""
    from backend.schemas import ExperimentCreate
    from backend.services import code_version
    from backend.validation import build_spec

    _, total = services.store.list_experiments(limit=1, offset=0)
    if total:
        return
    spec, preset, name = build_spec(ExperimentCreate.model_validate(DEMO))
    rec, _ = _dispatcher(services).create(spec, f"demo: {name}", preset, None, code_version())
    echo(f"queued demo experiment {rec.id} ({name}, 4 trials × 100,000 steps)")


def import_results(services: Services, files: list[Path], echo: Echo) -> None:
    """Load results files as completed experiments, as `POST /api/experiments/import` does
    (the services started); a file already imported is skipped. Raises StartupImportError at
    the first bad file (the files before it stay imported)."""
    from backend.validation import readable, results_document
    from lab.results import read_json

    for path in files:
        try:
            doc = results_document(read_json(path))
        except ValueError as exc:
            raise StartupImportError(f"--import {path}: {exc}") from exc
        except RequestValidationError as exc:
            raise StartupImportError(f"--import {path}: {readable(exc)[0]}") from exc
        name = f"{doc.controller} ({path.parent.name})"
        rec, created = _dispatcher(services).import_results(
            doc.spec, doc.rows, name, doc.preset, doc.key, doc.stored_version
        )
        if created:
            echo(f"imported {path} as experiment {rec.id}")


def run_server(
    *,
    host: str | None = None,
    port: int | None = None,
    workers: int | None = None,
    executor: str | None = None,
    demo: bool = False,
    imports: list[Path] | None = None,
    echo: Echo,
    warn: Echo,
) -> None:
    """Serve the API with uvicorn until it stops; the app's lifespan starts dispatcher and
    executor. The `imports` are stored in the background once the server answers (the
    experiments list shows each as it arrives); a bad file stops the server, and this raises
    StartupImportError naming it (the files before it stay imported)."""
    import uvicorn

    from backend.main import FRONTEND, create_app
    from backend.services import Services

    settings = settings_with(host=host, port=port, workers=workers, executor=executor)
    services = Services(settings)
    services.start()
    live = None
    try:
        live = _start_live(settings, warn)
        if demo:
            queue_demo(services, echo)  # before the imports: the demo only goes into an empty db
        base = f"http://{settings.host}:{settings.port}"
        if FRONTEND.is_dir():  # the built dashboard, mounted at /
            echo(f"dashboard       {base}/")
        echo(f"ALEC Lab API    {base}/api/experiments")
        echo(f"OpenAPI docs    {base}/docs")
        if live is not None:
            echo(f"live view       {base}/live/ (viser on 127.0.0.1:{settings.live_port})")
        echo(
            f"database {services.store.engine.url.render_as_string(hide_password=True)}; "
            f"executor {settings.executor} × {settings.workers}"
        )
        app = create_app(settings, services=services)
        server = uvicorn.Server(
            uvicorn.Config(app, host=settings.host, port=settings.port, log_level="info")
        )
        failed: list[StartupImportError] = []
        if imports:
            threading.Thread(
                target=_import_when_up,
                args=(server, services, imports, echo, failed),
                name="alec-import",
                daemon=True,
            ).start()
        server.run()
        if failed:
            raise failed[0]
    finally:
        if live is not None:
            live.stop()
        services.stop()


def _import_when_up(
    server: Any, services: Services, files: list[Path], echo: Echo, failed: list[Any]
) -> None:
    """`import_results` once uvicorn serves (`server.started`); a bad file is put in `failed`
    and stops the server."""
    while not server.started:
        if server.should_exit:
            return
        time.sleep(0.05)
    try:
        import_results(services, files, echo)
    except Exception as exc:
        bad = exc if isinstance(exc, StartupImportError) else StartupImportError(f"--import: {exc}")
        failed.append(bad)
        server.should_exit = True


def _start_live(settings: Settings, warn: Echo) -> Any:
    """The live view as a child process, or None (disabled, or its port is taken: the API
    still serves, /live/ answers 503)."""
    if not settings.live:
        return None
    if find_spec("viser") is None:
        warn("warning: live view off: it needs the live extra (pip install 'alec-lab[live]')")
        return None
    from backend import live_proxy

    try:
        return live_proxy.start_for(settings)
    except live_proxy.LivePortInUseError as exc:
        warn(f"warning: {exc}")
        return None


def create_token(*, role: str, name: str | None = None) -> tuple[TokenRecord, str]:
    """Create and store a token of `role` (hashed); returns its record and the token itself,
    which is nowhere else. Raises ValueError for an unknown role."""
    from backend.auth import ROLES, hash_token, new_token
    from backend.store import Store

    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}")
    settings = Settings()
    store = Store(settings.resolved_database_url)
    try:
        store.migrate()
        token = new_token()
        rec = store.add_token(hash_token(token), role, name)
    finally:
        store.dispose()
    return rec, token
