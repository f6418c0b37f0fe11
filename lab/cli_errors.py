"""How every `alec` command reports bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import re
import sys
from typing import Final, NoReturn

import typer
from pydantic import ValidationError

USAGE_ERROR: Final = 2
"""The exit code of bad input."""


def fail(message: str) -> NoReturn:
    """`error: message` as one line on stderr (whitespace folded), then exit 2."""
    sys.stderr.write(f"error: {' '.join(message.split())}\n")
    raise typer.Exit(USAGE_ERROR)


FIELD_MESSAGE: Final = re.compile(r"^(?:Value error, )?([A-Za-z_]\w*)(\[\d+\])?: (.+)$", re.S)
"""A model validator's 'field: problem' (or 'field[i]: problem') message: it names the field."""


def validation_message(e: ValidationError) -> str:
    """pydantic's errors as 'field.path[i]: problem; …' on one line (paths written as the API
    writes them); a model validator's 'field: problem' extends the path by its field."""
    parts = []
    for item in e.errors():
        path = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in item["loc"])
        path = path.removeprefix(".")
        msg = item["msg"]
        m = FIELD_MESSAGE.match(msg)
        if m and item["type"] == "value_error":
            path = ".".join(p for p in (path, m[1] + (m[2] or "")) if p)
            msg = m[3]
        parts.append(f"{path or 'spec'}: {msg}")
    return "; ".join(parts)
