"""`alec serve` and `alec token create`: the experiment service's commands.

The implementation lives in `backend.server`, imported inside the command bodies so that the
rest of the CLI starts without the web stack; this module prints and picks the exit codes.
"""

from __future__ import annotations

import os
from enum import StrEnum
from importlib.util import find_spec
from pathlib import Path
from typing import Annotated

import typer

from cli.errors import fail, needs_extra, requires_extra


class ExecutorKind(StrEnum):
    local = "local"
    ray = "ray"


class RoleName(StrEnum):
    submit = "submit"
    admin = "admin"


def _result_files(paths: list[Path]) -> list[Path]:
    """Files as given; directories expanded to their *.json.gz in name order."""
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            files += sorted(path.glob("*.json.gz"))
        elif path.is_file():
            files.append(path)
        else:
            fail(f"--import: no such file or directory {path}")
    return files


def register(app: typer.Typer) -> None:
    """Add `serve` and the `token` group to the `alec` app."""

    @app.command()
    def serve(
        host: Annotated[
            str | None, typer.Option(help="Interface to bind (env ALEC_HOST, default 127.0.0.1).")
        ] = None,
        port: Annotated[
            int | None, typer.Option(help="TCP port (env ALEC_PORT, default 8000).")
        ] = None,
        workers: Annotated[
            int | None,
            typer.Option(min=1, help="Worker processes (env ALEC_WORKERS, default cores)."),
        ] = None,
        executor: Annotated[
            ExecutorKind | None,
            typer.Option(help="Where trials run (env ALEC_EXECUTOR, default local)."),
        ] = None,
        demo: Annotated[
            bool, typer.Option(help="Queue a small demo experiment if the database has none.")
        ] = False,
        import_results: Annotated[
            list[Path] | None,
            typer.Option(
                "--import",
                help="Results files, or directories of *.json.gz, to load as completed "
                "experiments at start (skipped if already imported).",
            ),
        ] = None,
    ) -> None:
        """Start the API, the dispatcher and the executor (one command, one machine)."""
        with requires_extra("serve", "service"):
            from backend.server import StartupImportError, run_server
        chosen = executor.value if executor else os.environ.get("ALEC_EXECUTOR", "local").lower()
        if chosen == ExecutorKind.ray.value and find_spec("ray") is None:
            needs_extra("serve --executor ray", "ray")
        try:
            run_server(
                host=host,
                port=port,
                workers=workers,
                executor=executor.value if executor else None,
                demo=demo,
                imports=_result_files(import_results or []),
                echo=typer.echo,
                warn=lambda line: typer.echo(line, err=True),
            )
        except StartupImportError as exc:
            fail(str(exc))

    token_app = typer.Typer(help="API tokens.", no_args_is_help=True)

    @token_app.command("create")
    def token_create(
        role: Annotated[RoleName, typer.Option(help="submit: create/cancel; admin: also delete.")],
        name: Annotated[str | None, typer.Option(help="A label for the token.")] = None,
    ) -> None:
        """Create an API token; it is printed once, alone on the last line (stored hashed)."""
        with requires_extra("token create", "service"):
            from backend.server import create_token

        rec, token = create_token(role=role.value, name=name)
        typer.echo(f"created {role.value} token {rec.id}; it is shown only once:", err=True)
        typer.echo(token)

    app.add_typer(token_app, name="token")
