"""`alec live`: the viser live view on its own (watch and replay stored trials).

The implementation lives in `live`, imported inside the command body so that the rest of the
CLI starts without viser.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cli.errors import fail, requires_extra


def register(app: typer.Typer) -> None:
    """Add `live` to the `alec` app."""

    @app.command()
    def live(
        port: Annotated[
            int,
            typer.Option(
                min=1,
                max=65535,
                envvar="ALEC_LIVE_PORT",
                help="Port on 127.0.0.1 (the backend's ALEC_LIVE_PORT).",
            ),
        ] = 8081,  # live.server.DEFAULT_PORT
        api: Annotated[
            str, typer.Option(envvar="ALEC_LIVE_API", help="Base URL of the ALEC Lab API.")
        ] = "http://127.0.0.1:8000",
        token: Annotated[
            str | None,
            typer.Option(
                envvar="ALEC_LIVE_TOKEN",
                help="API token (needed when the API is not on loopback).",
                show_default=False,
            ),
        ] = None,
        bundle: Annotated[
            Path | None,
            typer.Option(help="Watch a bundle from `alec run --save-checkpoint` instead."),
        ] = None,
    ) -> None:
        """Serve the live view on 127.0.0.1: pick an experiment, a trial and a stored checkpoint
        (or follow a running trial) and watch its deterministic replay. Remote browsers reach
        it through `alec serve`'s /live/."""
        with requires_extra("live", "live"):
            from live.server import PortInUseError, serve_forever
            from live.source import CheckpointSource, HttpSource, SourceError, bundle_source

        try:
            source: CheckpointSource = (
                bundle_source(bundle) if bundle is not None else HttpSource(api, token)
            )
            serve_forever(source, port)
        except (PortInUseError, SourceError) as e:
            fail(str(e))
