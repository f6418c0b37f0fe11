"""Nothing secret in the logs: `token` query values are redacted from every log record.

EventSource and the live view's first page take their token as `?token=…` (they cannot send
headers), and uvicorn's access log writes every request line. Rather than a filter on each
handler (which misses handlers added later, and records of child loggers), the record factory
rewrites the message and its arguments of every record as it is made.
"""

from __future__ import annotations

import logging
import re
from typing import Any, Final

TOKEN_QUERY: Final = re.compile(r"(?i)([?&;](?:access_)?token=)[^&#\s\"']*")
REDACTED: Final = "[redacted]"


def redact(text: str) -> str:
    """`text` with every `token=` query value replaced by [redacted]."""
    return TOKEN_QUERY.sub(rf"\g<1>{REDACTED}", text)


def _clean(value: Any) -> Any:
    return redact(value) if isinstance(value, str) and "token=" in value.lower() else value


def redact_tokens() -> None:
    """Install the redacting record factory (once per process; later calls do nothing)."""
    base = logging.getLogRecordFactory()
    if getattr(base, "redacts_tokens", False):
        return

    def factory(*args: Any, **kwargs: Any) -> logging.LogRecord:
        record = base(*args, **kwargs)
        if isinstance(record.args, tuple):  # arguments one by one: formatters may need them
            record.args = tuple(_clean(a) for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {k: _clean(v) for k, v in record.args.items()}
        if isinstance(record.msg, str) and "token=" in record.msg.lower():
            # `?token=%s`: the value is only there once formatted, so format, then redact
            record.msg, record.args = redact(record.getMessage()), ()
        return record

    factory.redacts_tokens = True  # type: ignore[attr-defined]
    logging.setLogRecordFactory(factory)
