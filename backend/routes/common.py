"""Shared pieces of the routes: documented error responses, record → schema conversion."""

from __future__ import annotations

import json
from typing import Any

from fastapi import Response

from backend.dispatcher import Dispatcher
from backend.schemas import ExperimentPublic, Message, ValidationProblem
from backend.store import TERMINAL, ExperimentRecord

R401: dict[int | str, dict[str, Any]] = {
    401: {"model": Message, "description": "Missing or invalid API token."}
}
R403: dict[int | str, dict[str, Any]] = {
    403: {"model": Message, "description": "The token's role does not allow this."}
}
R404: dict[int | str, dict[str, Any]] = {404: {"model": Message, "description": "Not found."}}
R409: dict[int | str, dict[str, Any]] = {
    409: {"model": Message, "description": "Conflicts with the resource's state."}
}
R422: dict[int | str, dict[str, Any]] = {
    422: {"model": ValidationProblem, "description": "Invalid input; names the field."}
}
R503: dict[int | str, dict[str, Any]] = {
    503: {"model": Message, "description": "A component this needs is not available."}
}


def public(rec: ExperimentRecord, dispatcher: Dispatcher | None) -> ExperimentPublic:
    eta = None
    if rec.status not in TERMINAL and dispatcher is not None:
        eta = dispatcher.eta(rec.id)
    return ExperimentPublic.model_validate(
        {
            "id": rec.id,
            "name": rec.name,
            "preset": rec.preset,
            "status": rec.status,
            "progress": min(1.0, max(0.0, rec.progress)),
            "trials_done": rec.trials_done,
            "trials_total": rec.trials_total,
            "periods_done": rec.periods_done,
            "periods_total": rec.periods_total,
            "eta_seconds": eta,
            "created_at": rec.created_at,
            "started_at": rec.started_at,
            "finished_at": rec.finished_at,
            "code_version": rec.code_version,
            "error": rec.error,
            "spec": rec.spec_json,
        }
    )


def revision(exp: ExperimentRecord) -> tuple[object, ...]:
    """What a cached response of `exp` is valid for: its stored period count and status (a
    completed experiment's results never change again)."""
    return (exp.created_at.isoformat(), exp.periods_done, exp.status)


def json_response(body: bytes, etag: str, status_code: int = 200) -> Response:
    return Response(
        body,
        status_code=status_code,
        media_type="application/json",
        headers={"ETag": etag, "Cache-Control": "no-cache"},
    )


def dumps(data: Any) -> bytes:
    return json.dumps(data, separators=(",", ":"), allow_nan=False).encode()
