"""Turning a request into an `ExperimentSpec` (or a results document into a finished
experiment), and 422 bodies that name the field."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from agent.presets import PRESETS
from agent.spec import ControllerSpec
from backend.schemas import ExperimentCreate
from backend.store import PeriodRow
from lab.errors import FIELD_MESSAGE
from lab.indicators import OPTIONAL_INDICATORS, STORED_INDICATORS, indicator_ranges, out_of_range
from lab.spec import ExperimentSpec, trial_seed
from sim.spec import WORLD_PRESETS, WorldSpec, storable_text, world_preset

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


def _path(loc: Sequence[str | int]) -> str:
    """A field path as written in Python: `trials[3].periods[7].energy`."""
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else f"{'.' if out else ''}{p}"
    return out


def message(errors: Sequence[dict[str, Any]]) -> str:
    parts = []
    for e in errors:
        loc = list(e["loc"])
        if loc and loc[0] in ("body", "query", "path", "header"):
            loc = loc[1:] or loc
        parts.append(f"{_path(loc) or 'body'}: {e['msg']}")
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

MAX_PROBLEMS: Final = 20
"""A results document reports at most this many problems at once."""
TEXT_LIMIT: Final = 100
"""Longest `controller` and `code_version` (the columns they are stored in)."""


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


class _TooManyProblemsError(Exception):
    """Raised once MAX_PROBLEMS are collected: the rest of the document is not checked."""


class _Problems:
    """422 errors at body paths, up to MAX_PROBLEMS."""

    def __init__(self) -> None:
        self.errors: list[dict[str, Any]] = []

    def add(self, loc: Sequence[str | int], msg: str, kind: str = "value_error") -> None:
        self.errors.append(_error(["body", *loc], msg, kind))
        if len(self.errors) >= MAX_PROBLEMS:
            raise _TooManyProblemsError

    def missing(self, loc: Sequence[str | int]) -> None:
        self.add(loc, "Field required", "missing")


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value: Any) -> float | str:
    """The value as a float, or what is wrong with it."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"expected a number, got {_kind(value)}"
    try:
        f = float(value)
    except OverflowError:
        return "not a finite number (too large)"
    return f if math.isfinite(f) else f"not a finite number ({f})"


def import_key(doc: Mapping[str, Any]) -> str:
    canonical = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return "import:" + hashlib.sha256(canonical.encode()).hexdigest()


def results_document(doc: Mapping[str, Any]) -> ImportedResults:
    """Validate a results document (`alec run --out`): its `spec` is an ExperimentSpec; its
    trials are exactly 0…trials−1, each with its derived seed and every period in order with
    finite indicators inside their ranges (`lab.indicators.indicator_ranges`). Every problem
    (up to MAX_PROBLEMS) is reported at once as a 422 naming its field, e.g.
    `trials[3].periods[7].energy: not a finite number (nan)`."""
    if "spec" not in doc:
        raise RequestValidationError([_error(["body", "spec"], "Field required", "missing")])
    try:
        spec = ExperimentSpec.model_validate(doc["spec"])
    except ValidationError as exc:
        raise RequestValidationError(_prefixed(exc, ["body", "spec"])) from None
    problems = _Problems()
    rows: list[PeriodRow] = []
    try:
        _check_header(doc, spec, problems)
        rows = _check_trials(doc, spec, problems)
    except _TooManyProblemsError:
        pass
    if problems.errors:
        raise RequestValidationError(problems.errors)
    version = doc.get("code_version")
    return ImportedResults(
        spec=spec,
        controller=doc["controller"],
        code_version=version if isinstance(version, str) else None,
        rows=rows,
        key=import_key(doc),
    )


def _check_header(doc: Mapping[str, Any], spec: ExperimentSpec, problems: _Problems) -> None:
    for field in ("controller", "code_version"):
        value = doc.get(field)
        if value is None:
            if field == "controller":
                problems.missing([field])
        elif not isinstance(value, str) or not 1 <= len(value) <= TEXT_LIMIT:
            problems.add([field], f"expected a string of 1 to {TEXT_LIMIT} characters")
        else:
            try:
                storable_text(value)
            except ValueError as exc:
                problems.add([field], str(exc))
    expected = {
        "seed": spec.seed,
        "steps": spec.steps,
        "period": spec.period,
        "summary_periods": spec.summary_periods(),
    }
    for field, want in expected.items():  # copies of the spec's values, when present
        if field in doc and not (_is_int(doc[field]) and doc[field] == want):
            where = f"spec.{field}" if field != "summary_periods" else "spec.summary_periods()"
            problems.add([field], f"{_show(doc[field])} does not match {where} = {want}")


def _check_trials(
    doc: Mapping[str, Any], spec: ExperimentSpec, problems: _Problems
) -> list[PeriodRow]:
    trials = doc.get("trials")
    if trials is None:
        problems.missing(["trials"])
        return []
    if not isinstance(trials, list):
        problems.add(["trials"], f"expected a list, got {_kind(trials)}")
        return []
    if len(trials) != spec.trials:
        problems.add(["trials"], f"expected {spec.trials} trials (spec.trials), got {len(trials)}")
    with_r = any(
        isinstance(t, dict)
        and isinstance(t.get("periods"), list)
        and any(isinstance(p, dict) and "reinforcement" in p for p in t["periods"])
        for t in trials
    )
    # the stored indicators (other keys of a period are not stored)
    names = [n for n in STORED_INDICATORS if with_r or n not in OPTIONAL_INDICATORS]
    ranges = indicator_ranges(spec.controller)
    seen: dict[int, int] = {}
    rows: list[PeriodRow] = []
    for i, trial in enumerate(trials):
        if not isinstance(trial, dict):
            problems.add(["trials", i], f"expected an object, got {_kind(trial)}")
            continue
        index = trial.get("index")
        if index is None:
            problems.missing(["trials", i, "index"])
        elif not _is_int(index) or not 0 <= index < spec.trials:
            problems.add(
                ["trials", i, "index"], f"{_show(index)} is not a trial index 0…{spec.trials - 1}"
            )
        elif index in seen:
            problems.add(["trials", i, "index"], f"{index} repeats trials[{seen[index]}].index")
        else:
            seen[index] = i
            want = trial_seed(spec.seed, index)
            seed = trial.get("seed")
            if seed is None:
                problems.missing(["trials", i, "seed"])
            elif not _is_int(seed) or seed != want:
                problems.add(
                    ["trials", i, "seed"],
                    f"{_show(seed)} is not trial {index}'s seed "
                    f"trial_seed(spec.seed, {index}) = {want}",
                )
        rows += _check_periods(trial, i, index, spec, names, ranges, problems)
    rows.sort(key=lambda r: (r.trial, r.period))
    return rows


def _check_periods(
    trial: Mapping[str, Any],
    i: int,
    index: Any,
    spec: ExperimentSpec,
    names: Sequence[str],
    ranges: dict[str, tuple[float, float]],
    problems: _Problems,
) -> list[PeriodRow]:
    periods = trial.get("periods")
    if periods is None:
        problems.missing(["trials", i, "periods"])
        return []
    if not isinstance(periods, list):
        problems.add(["trials", i, "periods"], f"expected a list, got {_kind(periods)}")
        return []
    n = spec.n_periods
    if len(periods) != n:
        problems.add(
            ["trials", i, "periods"],
            f"expected {n} periods (spec.steps / spec.period), got {len(periods)}",
        )
    rows = []
    for j, entry in enumerate(periods):
        where: list[str | int] = ["trials", i, "periods", j]
        if not isinstance(entry, dict):
            problems.add(where, f"expected an object, got {_kind(entry)}")
            continue
        number = entry.get("period")
        if number is None:
            problems.missing([*where, "period"])
        elif not _is_int(number) or number != j:
            problems.add([*where, "period"], f"expected period {j} here, got {_show(number)}")
        values: dict[str, float] = {}
        for name in names:
            if name not in entry:
                problems.missing([*where, name])
                continue
            value = _finite(entry[name])
            problem = value if isinstance(value, str) else out_of_range(name, value, ranges)
            if problem is not None:
                problems.add([*where, name], problem)
            else:
                values[name] = float(value)
        if _is_int(index) and len(values) == len(names):
            rows.append(PeriodRow(index, j, values))
    return rows
