"""Shared pieces of the routes: documented error responses, record → schema conversion."""

from __future__ import annotations

import copy
import json
from typing import Any, Final

from fastapi import Response
from pydantic import ValidationError

from agent.spec import ControllerSpec
from backend.dispatcher import Dispatcher
from backend.schemas import ExperimentPublic, Message, ValidationProblem
from backend.store import TERMINAL, ExperimentRecord
from lab.spec import ExperimentSpec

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
R413: dict[int | str, dict[str, Any]] = {
    413: {
        "model": Message,
        "description": "The body exceeds ALEC_MAX_BODY_BYTES (imports: ALEC_MAX_IMPORT_BYTES).",
    }
}
R503: dict[int | str, dict[str, Any]] = {
    503: {"model": Message, "description": "A component this needs is not available."}
}


MAX_REPAIRS: Final = 8
"""Rounds of dropping refused fields before a stored spec is shown as the defaults alone."""


def _drop(data: Any, loc: tuple[int | str, ...]) -> bool:
    """Remove the value at `loc` (or the smallest container holding it) from nested dicts."""
    for depth in range(len(loc), 0, -1):
        parent, path = data, loc[: depth - 1]
        for key in path:
            parent = parent.get(key) if isinstance(parent, dict) else None
        if isinstance(parent, dict) and loc[depth - 1] in parent:
            del parent[loc[depth - 1]]
            return True
    return False


def servable_spec(stored: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """A stored spec that this code refuses (another code version stored it, or an old one let
    a NaN in) as something a response can carry: each refused field is dropped, so it shows
    its default, and what was dropped is said in words."""
    data = copy.deepcopy(stored)
    problems: list[str] = []
    for _ in range(MAX_REPAIRS):
        try:
            spec = ExperimentSpec.model_validate(data)
            break
        except ValidationError as exc:
            errors = exc.errors()
            problems += [f"{'.'.join(map(str, e['loc'])) or 'spec'}: {e['msg']}" for e in errors]
            dropped = [_drop(data, tuple(e["loc"])) for e in errors]  # every one, no short cut
            if not any(dropped):
                spec = ExperimentSpec(controller=ControllerSpec())
                break
    else:
        spec = ExperimentSpec(controller=ControllerSpec())
    text = "; ".join(dict.fromkeys(problems))
    return spec.model_dump(mode="json"), (
        f"the stored spec does not validate with this code version ({text}); "
        "those fields show their defaults"
    )


def public(rec: ExperimentRecord, dispatcher: Dispatcher | None) -> ExperimentPublic:
    """The API view of a stored experiment. A stored spec this code refuses is reported in its
    own entry (`spec_problem`), never as an error of the whole page."""
    eta = None
    if rec.status not in TERMINAL and dispatcher is not None:
        eta = dispatcher.eta(rec.id)
    fields = {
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
    }
    try:
        return ExperimentPublic.model_validate({**fields, "spec": rec.spec_json})
    except ValidationError:
        spec, problem = servable_spec(rec.spec_json)
        return ExperimentPublic.model_validate({**fields, "spec": spec, "spec_problem": problem})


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
