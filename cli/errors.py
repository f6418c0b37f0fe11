"""How every `alec` command reports bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import sys
from typing import Final, NoReturn

import typer

USAGE_ERROR: Final = 2
"""The exit code of bad input."""


def fail(message: str) -> NoReturn:
    """`error: message` as one line on stderr (whitespace folded), then exit 2."""
    sys.stderr.write(f"error: {' '.join(message.split())}\n")
    raise typer.Exit(USAGE_ERROR)
