"""Turning a request into an `ExperimentSpec` (or a results document into a finished
experiment), and 422 bodies that name the field."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from agent.presets import PRESETS
from agent.spec import ControllerSpec
from backend.schemas import ExperimentCreate
from backend.store import PeriodRow
from lab.errors import FIELD_MESSAGE
from lab.results import ResultsDocument, ResultsFormatError, field_path
from lab.spec import ExperimentSpec
from sim.spec import WORLD_PRESETS, WorldSpec, world_preset

_FIELD_MSG = FIELD_MESSAGE


def _error(loc: Sequence[str | int], msg: str, kind: str = "value_error") -> dict[str, Any]:
    return {"type": kind, "loc": list(loc), "msg": msg}


def _prefixed(exc: ValidationError, prefix: Sequence[str | int]) -> list[dict[str, Any]]:
    return [_error([*prefix, *e["loc"]], e["msg"], e["type"]) for e in exc.errors()]


def clean_error(e: dict[str, Any]) -> dict[str, Any]:
    """Keep type, loc and msg; a model-level message 'field: problem' extends loc by field."""
    loc = [p for p in e.get("loc", ()) if isinstance(p, str | int)]
    msg = str(e.get("msg", ""))
    m = _FIELD_MSG.match(msg)
    if m and e.get("type") == "value_error":
        field, index, problem = m.groups()
        loc.append(field)
        if index:
            loc.append(int(index[1:-1]))
        msg = problem
    return {"type": str(e.get("type", "value_error")), "loc": loc, "msg": msg}


def message(errors: Sequence[dict[str, Any]]) -> str:
    parts = []
    for e in errors:
        loc = list(e["loc"])
        if loc and loc[0] in ("body", "query", "path", "header"):
            loc = loc[1:] or loc
        parts.append(f"{field_path(loc) or 'body'}: {e['msg']}")
    return "; ".join(parts)


def readable(exc: RequestValidationError) -> tuple[str, list[dict[str, Any]]]:
    """The one-line message and the cleaned errors of a 422, as the API answers them."""
    errors = [clean_error(e) for e in exc.errors()]
    return message(errors), errors


async def validation_handler(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    text, errors = readable(exc)
    return JSONResponse(status_code=422, content={"message": text, "detail": errors})


def _world(value: Any) -> tuple[WorldSpec | None, list[dict[str, Any]]]:
    if value is None:
        return None, []
    if isinstance(value, str):
        if value not in WORLD_PRESETS:
            known = ", ".join(sorted(WORLD_PRESETS))
            return None, [_error(["body", "world"], f"unknown world {value!r}; known: {known}")]
        return world_preset(value), []
    if isinstance(value, WorldSpec):
        return value, []
    if isinstance(value, dict):
        try:
            return WorldSpec.model_validate(value), []
        except ValidationError as exc:
            return None, _prefixed(exc, ["body", "world"])
    return None, [_error(["body", "world"], "expected a WorldSpec object or a world preset name")]


def build_spec(body: ExperimentCreate) -> tuple[ExperimentSpec, str | None, str]:
    """The experiment spec, preset name and label of a create request; every problem is
    reported at once as a 422 naming its field."""
    errors: list[dict[str, Any]] = []
    controller: ControllerSpec | None = body.controller
    if body.preset is not None and body.controller is not None:
        errors.append(_error(["body", "controller"], "give either preset or controller, not both"))
    elif body.preset is not None:
        preset = PRESETS.get(body.preset)
        if preset is None:
            known = ", ".join(PRESETS)
            errors.append(
                _error(["body", "preset"], f"unknown preset {body.preset!r}; known: {known}")
            )
        else:
            controller = preset.spec
    elif body.controller is None:
        errors.append(
            _error(
                ["body", "preset"],
                "give preset (a name from GET /api/presets) or controller (a ControllerSpec)",
                "missing",
            )
        )
    world, world_errors = _world(body.world)
    errors += world_errors
    if errors:
        raise RequestValidationError(errors)
    assert controller is not None
    fields: dict[str, Any] = {"controller": controller}
    if world is not None:
        fields["world"] = world
    for name in ("trials", "steps", "period", "seed", "summary_steps"):
        value = getattr(body, name)
        if value is not None:
            fields[name] = value
    try:
        spec = ExperimentSpec(**fields)
    except ValidationError as exc:
        raise RequestValidationError(_prefixed(exc, ["body"])) from None
    return spec, body.preset, body.name or body.preset or controller.name


# -- results documents (POST /api/experiments/import) ---------------------------------------------


@dataclass(frozen=True)
class ImportedResults:
    """A validated results document, ready to store as a finished experiment."""

    spec: ExperimentSpec
    controller: str
    """The document's controller label (a preset name for `alec run --controller NAME`)."""
    code_version: str | None
    """The document's `code_version`, if it has one."""
    rows: list[PeriodRow]
    """Every trial × period, by trial index then period, with the stored indicators."""
    key: str
    """The idempotency key: "import:" + sha256 of the document's canonical JSON."""

    @property
    def preset(self) -> str | None:
        """The preset the experiment is listed under: the controller, if it names one."""
        return self.controller if self.controller in PRESETS else None

    @property
    def stored_version(self) -> str:
        """The code version to store: the document's, else "imported"."""
        return self.code_version or "imported"


def results_document(doc: Any) -> ImportedResults:
    """A results document (`alec run --out`) checked as complete (`lab.results`): its `spec` is
    an ExperimentSpec; its trials are exactly 0…trials−1, each with its derived seed and every
    period in order with finite indicators inside their ranges. Every problem (up to
    `lab.results.MAX_PROBLEMS`) is reported at once as a 422 naming its field, e.g.
    `trials[3].periods[7].energy: not a finite number (nan)`."""
    try:
        parsed = ResultsDocument.parse(doc, level="complete")
    except ResultsFormatError as exc:
        errors = [{**e, "loc": ["body", *e["loc"]]} for e in exc.errors]
        raise RequestValidationError(errors) from None
    assert parsed.spec is not None  # level "complete" needs one
    rows = [
        PeriodRow(t.index, p.period, p.values())
        for t in sorted(parsed.trials, key=lambda t: t.index)
        for p in t.periods
    ]
    return ImportedResults(
        spec=parsed.spec,
        controller=parsed.controller,
        code_version=parsed.code_version,
        rows=rows,
        key="import:" + parsed.digest,
    )
