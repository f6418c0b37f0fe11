"""`alec import FILE…`: load finished results files into a running service, over HTTP.

Each file (`alec run --out`, `.json` or gzip-compressed `.json.gz`) becomes a completed
experiment (`POST /api/experiments/import`), so the dashboard shows it like one run there.
Importing a file again finds the experiment it made. Each file is checked here first, as the
server checks it (`lab.results.ResultsDocument`, level "complete"), and posted as read. A file
that cannot be read, that is not a complete results document, that the server rejects (422), or
a server that cannot be reached prints one line naming the file (and field) or the URL and exits
with code 2; the files before it stay imported.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Final

import typer

from cli.errors import fail

DEFAULT_SERVER: Final = "http://127.0.0.1:8000"
"""Where `alec serve` listens by default (ALEC_HOST 127.0.0.1, ALEC_PORT 8000)."""
SERVER_ENV: Final = "ALEC_API_URL"
"""The service's base URL, as the dashboard's dev server and `npm run gen:api` read it."""
TOKEN_ENV: Final = "ALEC_TOKEN"
"""A submit token, as the dashboard's browser tests and benchmark read it."""
TIMEOUT_S: Final = 300.0
"""A paper-sized document (100 trials × 60 periods) is a few MB; the server may be busy."""


def _detail(response: Any) -> str:
    """The server's words for an error answer: `message` (422), `detail`, or the raw text."""
    try:
        body = response.json()
    except ValueError:
        return response.text[:200] or response.reason_phrase
    if isinstance(body, dict):
        for key in ("message", "detail"):
            if isinstance(body.get(key), str):
                return str(body[key])
    return json.dumps(body)[:200]


def check_answer(r: Any, base: str, what: str = "") -> None:
    """Exit 2 with one line (prefixed by `what`) unless the server answered 200 or 201."""
    if r.status_code == 422:
        fail(f"{what}rejected by the server: {_detail(r)}")
    if r.status_code in (401, 403):
        fail(
            f"{what}the server at {base} refused it ({r.status_code}: {_detail(r)}); "
            f"give a submit token with --token or {TOKEN_ENV}"
        )
    if r.status_code not in (200, 201):
        fail(f"{what}the server at {base} answered {r.status_code}: {_detail(r)}")


def import_files(
    files: Annotated[
        list[Path], typer.Argument(help="Results files (`alec run --out`): .json or .json.gz.")
    ],
    server: Annotated[
        str, typer.Option(envvar=SERVER_ENV, help="Base URL of the service (`alec serve`).")
    ] = DEFAULT_SERVER,
    token: Annotated[
        str | None,
        typer.Option(envvar=TOKEN_ENV, help="A submit token (`alec token create --role submit`)."),
    ] = None,
    name: Annotated[
        str | None,
        typer.Option(help="Label of the experiments (default: '<controller> (imported)')."),
    ] = None,
) -> None:
    """Load finished results files into a running service as completed experiments."""
    import httpx

    from lab.results import ResultsDocument, ResultsFormatError, read_json

    base = server.rstrip("/")
    headers = {"Content-Type": "application/json"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    params = {"name": name} if name else {}
    timeout = httpx.Timeout(TIMEOUT_S, connect=10.0)
    with httpx.Client(headers=headers, timeout=timeout) as client:
        for path in files:
            try:
                doc = read_json(path)  # posted as read: the server's key is its digest
                ResultsDocument.parse(doc, level="complete", path=path)
            except ResultsFormatError as exc:
                fail(str(exc))
            try:
                r = client.post(
                    f"{base}/api/experiments/import", content=json.dumps(doc), params=params
                )
            except (httpx.HTTPError, httpx.InvalidURL) as exc:
                fail(
                    f"cannot reach the ALEC Lab server at {base} ({type(exc).__name__}: {exc}); "
                    "start it with `alec serve` or give --server URL"
                )
            check_answer(r, base, f"{path}: ")
            try:
                exp = r.json()
                exp_id, trials = int(exp["id"]), int(exp["trials_total"])
            except (ValueError, KeyError, TypeError):
                fail(f"{path}: {base} did not answer like an ALEC Lab server")
            if r.status_code == 201:
                typer.echo(f"imported {path} as experiment {exp_id} ({trials} trials)")
            else:
                typer.echo(f"already imported {path} as experiment {exp_id}")


def register(app: typer.Typer) -> None:
    """Add `import` to the `alec` CLI."""
    app.command("import")(import_files)
