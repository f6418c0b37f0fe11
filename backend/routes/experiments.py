"""/api/experiments: submit, import, list, inspect, curves, summaries, trials, rules, cancel,
delete."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Body, Header, HTTPException, Path, Query, Request, Response, status
from fastapi.exceptions import RequestValidationError
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import ValidationError

from backend import analysis
from backend.deps import (
    AdminToken,
    CacheDep,
    DispatcherDep,
    ExperimentDep,
    ReadAccess,
    ServicesDep,
    StoreDep,
    StreamExperimentDep,
    SubmitToken,
)
from backend.dispatcher import Dispatcher, is_imported, progress_payload
from backend.routes.common import (
    R401,
    R403,
    R404,
    R409,
    R413,
    R422,
    R503,
    dumps,
    json_response,
    public,
    revision,
)
from backend.schemas import (
    CheckpointsPublic,
    CurvesPublic,
    ExperimentCreate,
    ExperimentPublic,
    ExperimentsPublic,
    PeriodPublic,
    PeriodsPublic,
    ProgressEvent,
    ResimulationPublic,
    RulesPublic,
    Status,
    SummaryPublic,
    TrialPublic,
    TrialsPublic,
)
from backend.services import code_version
from backend.store import TERMINAL, ExperimentRecord, Store, TrialRecord
from backend.validation import build_spec, results_document
from sim.spec import storable_text

router = APIRouter(prefix="/api/experiments", tags=["experiments"])

TrialIndex = Annotated[int, Path(ge=0, le=2**31, description="Trial index (0-based).")]


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=ExperimentPublic,
    responses={
        200: {
            "model": ExperimentPublic,
            "description": "An experiment with this Idempotency-Key exists already: it is "
            "returned unchanged and nothing new is queued.",
        },
        201: {"description": "Queued a new experiment."},
        **R401,
        **R403,
        **R409,
        **R413,
        **R422,
    },
)
def create_experiment(
    _token: SubmitToken,
    body: ExperimentCreate,
    dispatcher: DispatcherDep,
    response: Response,
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            max_length=200,
            description="Retry-safe submission: the same key returns the same experiment "
            "(200) instead of queueing another; reusing a key with a different request is 409.",
        ),
    ] = None,
) -> ExperimentPublic:
    """Queue an experiment: `preset` or `controller`, plus trials, steps, period, seed and
    optionally `world` and `name`. Answers 201 with the experiment (and its `id`)."""
    spec, preset, name = build_spec(body)
    rec, created = dispatcher.create(spec, name, preset, idempotency_key, code_version())
    if not created:
        same = rec.spec_json == spec.model_dump(mode="json") and rec.preset == preset
        if not same or rec.name != name:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                f"Idempotency-Key already used for experiment {rec.id} with a different request",
            )
        response.status_code = status.HTTP_200_OK
    return public(rec, dispatcher)


_IMPORT_EXAMPLE: dict[str, Any] = {  # (OpenAPI drops nulls from examples)
    "controller": "ebii",
    "seed": 0,
    "steps": 2000,
    "period": 1000,
    "summary_periods": 1,
    "spec": {"controller": {"name": "ebii"}, "trials": 1, "steps": 2000, "period": 1000, "seed": 0},
    "trials": [
        {
            "index": 0,
            "seed": 4334430513956379144,
            "periods": [
                {
                    "period": p,
                    "reinforcement": 0.1,
                    "energy": 0.5,
                    "distance": 1.2,
                    "distance_mm": 240.0,
                    "collisions": 3.0,
                }
                for p in range(2)
            ],
        }
    ],
}


@router.post(
    "/import",
    status_code=status.HTTP_201_CREATED,
    response_model=ExperimentPublic,
    responses={
        200: {
            "model": ExperimentPublic,
            "description": "This document was imported already: that experiment is returned "
            "unchanged.",
        },
        201: {"description": "Stored a new, completed experiment."},
        **R401,
        **R403,
        **R413,
        **R422,
    },
)
def import_experiment(
    _token: SubmitToken,
    dispatcher: DispatcherDep,
    response: Response,
    document: Annotated[
        dict[str, Any],
        Body(
            description="A results document as `alec run --out` writes it (`controller`, "
            "`spec`, `trials` with their `periods`, …).",
            examples=[_IMPORT_EXAMPLE],
        ),
    ],
    name: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=200,
            description="A label (default: '<controller> (imported)').",
        ),
    ] = None,
) -> ExperimentPublic:
    """Store the results of a finished run (`alec run --out`, or `alec import FILE`) as a
    completed experiment: every view, curve, summary and comparison then works on it as on one
    run here. Nothing is scheduled. The `spec` must validate, the trials must be exactly
    0…trials−1 with their derived seeds and every period with finite indicators; a bad
    document is a 422 naming the field and stores nothing. Importing the same document again
    answers 200 with the experiment it made."""
    try:
        storable_text(name or "")
    except ValueError as exc:
        raise RequestValidationError(
            [{"type": "value_error", "loc": ["query", "name"], "msg": str(exc)}]
        ) from None
    doc = results_document(document)
    rec, created = dispatcher.import_results(
        doc.spec,
        doc.rows,
        name or f"{doc.controller} (imported)",
        doc.preset,
        doc.key,
        doc.stored_version,
    )
    if not created:
        response.status_code = status.HTTP_200_OK
    return public(rec, dispatcher)


@router.get("", response_model=ExperimentsPublic, responses={**R401, **R422})
async def list_experiments(
    store: StoreDep,
    services: ServicesDep,
    cache: CacheDep,
    _read: ReadAccess,
    limit: Annotated[int, Query(ge=1, le=200, description="Page size.")] = 50,
    offset: Annotated[int, Query(ge=0, le=2**31, description="Experiments to skip.")] = 0,
    status_: Annotated[Status | None, Query(alias="status", description="Only this status.")] = (
        None
    ),
    preset: Annotated[
        str | None, Query(max_length=100, description="Only this controller preset.")
    ] = None,
    q: Annotated[
        str | None,
        Query(
            max_length=200,
            description="Only experiments whose name or preset contains this text (any case).",
        ),
    ] = None,
) -> Response:
    """A page of experiments, newest first, with the total count of those matching."""

    # Served from memory until the next write (`Store.generation`, read before the query).
    def page() -> bytes:
        rows, total = store.list_experiments(
            limit=limit, offset=offset, status=status_, preset=preset, text=q
        )
        data = [public(r, services.dispatcher) for r in rows]
        body = ExperimentsPublic(data=data, count=total, limit=limit, offset=offset)
        return body.model_dump_json(by_alias=True).encode()

    key = ("list", limit, offset, status_, preset, q)
    return Response(
        await cache.get_or_make(key, store.generation, page), media_type="application/json"
    )


@router.get("/{experiment_id}", response_model=ExperimentPublic, responses={**R401, **R404})
async def get_experiment(exp: ExperimentDep, services: ServicesDep, cache: CacheDep) -> Response:
    """One experiment: status, progress (0–1), trials done/total and ETA."""
    # The view changes with the stored progress (the ETA too: it is updated with each write).
    body = cache.get(("experiment", exp.id), revision(exp))
    if body is None:
        body = public(exp, services.dispatcher).model_dump_json(by_alias=True).encode()
        cache.put(("experiment", exp.id), revision(exp), body)
    return Response(body, media_type="application/json")


def _etag(kind: str, exp: ExperimentRecord, variant: object) -> str:
    stamp = int(exp.created_at.timestamp() * 1e6)
    return f'W/"{kind}-{exp.id}-{stamp}-{exp.periods_done}-{exp.status}-{variant}"'


def _cached(
    request: Request, cache: CacheDep, kind: str, exp: ExperimentRecord, variant: object
) -> tuple[str, Response | None, bytes | None]:
    etag = _etag(kind, exp, variant)
    if request.headers.get("if-none-match") == etag:
        return etag, Response(status_code=304, headers={"ETag": etag}), None
    return etag, None, cache.get((kind, exp.id, variant), revision(exp))


def _matrices(store: Store, exp: ExperimentRecord) -> analysis.Matrices:
    spec = exp.layout()
    return analysis.matrices(store.period_results_raw(exp.id), spec.trials, spec.n_periods)


@router.get(
    "/{experiment_id}/curves",
    response_model=CurvesPublic,
    responses={**R401, **R404, 304: {"description": "Unchanged since the given ETag."}},
)
async def get_curves(
    exp: ExperimentDep,
    store: StoreDep,
    cache: CacheDep,
    request: Request,
    trials: Annotated[bool, Query(description="Add the per-trial series.")] = False,
) -> Response:
    """Learning curves: per period, the mean, n and 95 % CI of each indicator across trials
    (computed here; at most one point per period). Sends an ETag; If-None-Match → 304."""
    etag, not_modified, body = _cached(request, cache, "curves", exp, trials)
    if not_modified is not None:
        return not_modified
    if body is None:
        body = await cache.get_or_make(
            ("curves", exp.id, trials), revision(exp), lambda: _curves_body(store, exp, trials)
        )
    return json_response(body, etag)


def _curves_body(store: Store, exp: ExperimentRecord, trials: bool) -> bytes:
    data = analysis.curves(_matrices(store, exp), with_trials=trials)
    data.update(experiment_id=exp.id, status=exp.status, period_steps=exp.layout().period)
    return dumps(data)


@router.get(
    "/{experiment_id}/summary",
    response_model=SummaryPublic,
    responses={**R401, **R404, 304: {"description": "Unchanged since the given ETag."}},
)
async def get_summary(
    exp: ExperimentDep, store: StoreDep, cache: CacheDep, request: Request
) -> Response:
    """The paper's table summary: each indicator over the last `summary_steps` (500,000 by
    default) of every trial that has them: mean, sd, n, 95 % CI."""
    etag, not_modified, body = _cached(request, cache, "summary", exp, 0)
    if not_modified is not None:
        return not_modified
    if body is None:
        body = await cache.get_or_make(
            ("summary", exp.id, 0), revision(exp), lambda: _summary_body(store, exp)
        )
    return json_response(body, etag)


def _summary_body(store: Store, exp: ExperimentRecord) -> bytes:
    spec = exp.layout()
    last = spec.summary_periods()
    data = {
        "experiment_id": exp.id,
        "last_periods": last,
        "last_steps": last * spec.period,
        "indicators": analysis.summary(_matrices(store, exp), last),
    }
    return dumps(data)


def _trial_public(t: TrialRecord, exp: ExperimentRecord, dispatcher: Dispatcher) -> TrialPublic:
    resim = dispatcher.resimulation(exp.id, t.index)
    progress = None
    if resim is not None:
        progress = ResimulationPublic(
            periods_done=resim.periods_done,
            periods_total=resim.periods_total,
            steps_done=resim.periods_done * exp.spec_json.get("period", 0),
            eta_seconds=resim.eta_seconds,
        )
    return TrialPublic(
        index=t.index,
        seed=str(t.seed),
        status=t.status,
        attempts=t.attempts,
        heartbeat=t.heartbeat,
        error=t.error,
        periods_done=t.last_period + 1,
        verification=t.verification,
        verification_detail=t.verification_detail,
        resimulation=progress,
    )


@router.get("/{experiment_id}/trials", response_model=TrialsPublic, responses={**R401, **R404})
def list_trials(exp: ExperimentDep, store: StoreDep, dispatcher: DispatcherDep) -> TrialsPublic:
    """Every trial: seed, status, attempts, heartbeat, periods done, verification."""
    data = [_trial_public(t, exp, dispatcher) for t in store.trials(exp.id)]
    return TrialsPublic(data=data, count=len(data))


@router.post(
    "/{experiment_id}/trials/{index}/resimulate",
    response_model=TrialPublic,
    responses={
        202: {"model": TrialPublic, "description": "Re-simulation queued or under way."},
        **R401,
        **R404,
    },
)
def resimulate_trial(
    exp: ExperimentDep,
    store: StoreDep,
    dispatcher: DispatcherDep,
    index: TrialIndex,
    response: Response,
) -> TrialPublic:
    """Rebuild an imported trial's checkpoints so that it can be watched and its rules read:
    the trial is re-simulated on the executor at low priority (after any waiting batch) and
    every period compared with the imported indicators (`verification`). Answers 202 while it
    waits or runs (`resimulation` has the progress), 200 when there is nothing to do: not
    imported, or verified (or a mismatch) before. Needs read access only: it derives
    what the stored spec and seed determine, and changes no result."""
    _trial_or_404(store, exp, index)
    if dispatcher.resimulate(exp.id, index):
        response.status_code = status.HTTP_202_ACCEPTED
    t = store.trial(exp.id, index)
    assert t is not None
    return _trial_public(t, exp, dispatcher)


def _trial_or_404(store: Store, exp: ExperimentRecord, index: int) -> None:
    if store.trial(exp.id, index) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {exp.id} has no trial {index}")


@router.get(
    "/{experiment_id}/trials/{index}/periods",
    response_model=PeriodsPublic,
    responses={**R401, **R404},
)
def trial_periods(exp: ExperimentDep, store: StoreDep, index: TrialIndex) -> PeriodsPublic:
    """The stored indicators of one trial, period by period."""
    _trial_or_404(store, exp, index)
    rows = store.trial_periods(exp.id, index)
    data = [PeriodPublic(period=p, values=v) for p, v in rows]
    return PeriodsPublic(experiment_id=exp.id, trial=index, data=data, count=len(data))


@router.get(
    "/{experiment_id}/trials/{index}/checkpoints",
    response_model=CheckpointsPublic,
    responses={**R401, **R404},
)
def trial_checkpoints(exp: ExperimentDep, store: StoreDep, index: TrialIndex) -> CheckpointsPublic:
    """Periods with a stored checkpoint (the latest plus every K-th): replay points."""
    _trial_or_404(store, exp, index)
    return CheckpointsPublic(
        experiment_id=exp.id, trial=index, periods=store.checkpoint_periods(exp.id, index)
    )


@router.get(
    "/{experiment_id}/trials/{index}/rules",
    response_model=RulesPublic,
    responses={**R401, **R404, **R409, **R503},
)
def trial_rules(
    exp: ExperimentDep,
    store: StoreDep,
    dispatcher: DispatcherDep,
    index: TrialIndex,
    period: Annotated[
        int | None,
        Query(ge=0, le=2**31, description="Rules as of this period (default: the latest)."),
    ] = None,
) -> RulesPublic:
    """The rule set of a trial, from its checkpoint at or before `period`."""
    _trial_or_404(store, exp, index)
    asked = 2**31 if period is None else period
    found = store.checkpoint_at_or_before(exp.id, index, asked)
    if found is None:
        where = "yet" if period is None else f"at or before period {period}"
        if is_imported(exp) and dispatcher.resimulate(exp.id, index):
            where += "; this imported trial is being re-simulated to rebuild its checkpoints"
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"trial {index} of experiment {exp.id} has no checkpoint {where}",
        )
    try:
        from lab.runner import rules_at
    except ImportError:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE, "lab.runner is not available"
        ) from None
    try:
        spec = exp.spec()
    except ValidationError as exc:
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            f"experiment {exp.id} was stored by code version {exp.code_version} and its spec "
            f"does not validate with this one: {exc.errors()[0]['msg']}",
        ) from None
    rules = rules_at(spec, found[1])
    if rules is None:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"experiment {exp.id}'s controller has no cognitive system, so no rules",
        )
    return RulesPublic(
        experiment_id=exp.id,
        trial=index,
        period=found[0],
        requested_period=found[0] if period is None else period,
        rules=rules,
    )


@router.post(
    "/{experiment_id}/cancel",
    response_model=ExperimentPublic,
    responses={**R401, **R403, **R404, **R409, **R413, **R422},
)
def cancel_experiment(
    _token: SubmitToken, exp: ExperimentDep, dispatcher: DispatcherDep
) -> ExperimentPublic:
    """Cancel a queued or running experiment (its batches stop within one period). Cancelling
    a cancelled experiment is a no-op; a completed or failed one is 409."""
    if exp.status in ("completed", "failed"):
        raise HTTPException(
            status.HTTP_409_CONFLICT, f"experiment {exp.id} is already {exp.status}"
        )
    rec = dispatcher.cancel(exp.id)
    if rec is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {exp.id} not found")
    return public(rec, dispatcher)


@router.delete(
    "/{experiment_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses={**R401, **R403, **R404, **R413, **R422},
)
def delete_experiment(
    _token: AdminToken, exp: ExperimentDep, dispatcher: DispatcherDep
) -> Response:
    """Delete an experiment and everything stored for it (cancels it first). Needs admin."""
    if not dispatcher.delete(exp.id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {exp.id} not found")
    return Response(status_code=status.HTTP_204_NO_CONTENT)


_SSE_DOC: dict[int | str, dict[str, object]] = {
    200: {
        "description": "`text/event-stream` of `progress` events whose data is a "
        "ProgressEvent; ends when the experiment reaches a terminal status.",
        "content": {"text/event-stream": {"schema": ProgressEvent.model_json_schema()}},
    },
    **R401,
    **R404,
}


@router.get("/{experiment_id}/events", response_class=EventSourceResponse, responses=_SSE_DOC)
async def experiment_events(
    exp: StreamExperimentDep, services: ServicesDep
) -> AsyncIterator[ServerSentEvent]:
    """Server-sent progress events of one experiment (the current state first)."""
    sub = services.broker.subscribe(exp.id)
    try:
        rec = await anyio.to_thread.run_sync(services.store.get_experiment, exp.id)
        if rec is None:
            return
        eta = services.dispatcher.eta(rec.id) if services.dispatcher else None
        yield ServerSentEvent(data=progress_payload(rec, eta), event="progress")
        if rec.status in TERMINAL:
            return
        while True:
            payload = await asyncio.wait_for(sub.queue.get(), timeout=None)
            yield ServerSentEvent(data=payload, event=str(payload.get("type", "progress")))
            if payload.get("status") in (*TERMINAL, "deleted"):
                return
    finally:
        services.broker.unsubscribe(sub)
