"""How every `alec` command reports bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Final, NoReturn

import typer

USAGE_ERROR: Final = 2
"""The exit code of bad input."""


def fail(message: str) -> NoReturn:
    """`error: message` as one line on stderr (whitespace folded), then exit 2."""
    sys.stderr.write(f"error: {' '.join(message.split())}\n")
    raise typer.Exit(USAGE_ERROR)


EXTRAS: Final = {
    "service": frozenset(
        {
            "fastapi",
            "starlette",
            "uvicorn",
            "websockets",
            "sqlalchemy",
            "alembic",
            "pydantic_settings",
            "psycopg",
        }
    ),
    "live": frozenset({"viser"}),
    "ray": frozenset({"ray"}),
}
"""The optional parts of `alec-lab` (pyproject's extras) and the modules each brings."""


def needs_extra(command: str, extra: str) -> NoReturn:
    """`error: alec COMMAND needs the EXTRA extra: pip install 'alec-lab[EXTRA]'`, exit 2."""
    fail(f"alec {command} needs the {extra} extra: pip install 'alec-lab[{extra}]'")


@contextmanager
def requires_extra(command: str, *extras: str) -> Iterator[None]:
    """Inside, a missing module of one of `extras` is `needs_extra`, not a traceback."""
    try:
        yield
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        for extra in extras:
            if top in EXTRAS[extra]:
                needs_extra(command, extra)
        raise
