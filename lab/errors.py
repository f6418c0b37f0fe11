"""How a validation problem names its field: pydantic's errors as one line, `field.path: problem`.

The command line prints it after `error:`; the API's 422 bodies split the same way
(`backend/validation.py`).
"""

from __future__ import annotations

import re
from typing import Final

from pydantic import ValidationError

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
