"""/api/presets, /api/compare, /api/events, /healthz, /metrics."""

from __future__ import annotations

import math
from collections.abc import AsyncIterator

from fastapi import APIRouter, HTTPException, Response, status
from fastapi.exceptions import RequestValidationError
from fastapi.sse import EventSourceResponse, ServerSentEvent

from agent.presets import PRESETS
from backend import analysis
from backend.deps import (
    CacheDep,
    MetricsAccess,
    ReadAccess,
    ServicesDep,
    StoreDep,
    StreamReadAccess,
)
from backend.routes.common import R401, R404, R413, R422, revision
from backend.schemas import (
    CompareCheckRequest,
    CompareCheckResponse,
    CompareRequest,
    CompareResponse,
    Comparison,
    Health,
    PairCheck,
    PresetPublic,
    PresetsPublic,
    ProgressEvent,
)
from backend.services import code_version
from backend.store import ExperimentRecord, Store
from lab import stats as lab_stats
from lab.indicators import STORED_INDICATORS

api = APIRouter(prefix="/api", tags=["service"])
MAX_EXPERIMENT_ID = 2**62
"""The largest experiment id a path takes (`backend.deps.ExperimentId`)."""
root = APIRouter(tags=["service"])


@api.get("/presets", response_model=PresetsPublic, responses={**R401})
def list_presets(_read: ReadAccess) -> PresetsPublic:
    """Every controller preset of the paper (and the diagnostic probes of the world): name,
    description, paper reference, full spec."""
    data = [
        PresetPublic(
            name=p.name,
            description=p.description,
            paper_ref=p.paper_ref,
            diagnostic=p.diagnostic,
            spec=p.spec,
        )
        for p in PRESETS.values()
    ]
    return PresetsPublic(data=data, count=len(data))


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _experiment(store: Store, exp_id: int) -> ExperimentRecord:
    # ids beyond the path's bound (a BIGINT on PostgreSQL) name no experiment
    rec = store.get_experiment(exp_id) if exp_id <= MAX_EXPERIMENT_ID else None
    if rec is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"experiment {exp_id} not found")
    return rec


def _label(rec: ExperimentRecord) -> str:
    return f"experiment {rec.id}"


def _comparability(a: ExperimentRecord, b: ExperimentRecord) -> analysis.Comparability:
    return analysis.comparability(
        a.spec_json, b.spec_json, (a.trials_done, b.trials_done), (_label(a), _label(b))
    )


@api.post("/compare/check", response_model=CompareCheckResponse, responses={**R401, **R404, **R422})
def compare_check(
    body: CompareCheckRequest, store: StoreDep, _read: ReadAccess
) -> CompareCheckResponse:
    """Before any test runs: can each experiment be tested against the first (same trial
    length and periods, two complete trials a side), and how else do they differ (world,
    trial count, summary window)? In words, from the stored specs only."""
    recs = [_experiment(store, i) for i in body.experiments]
    pairs = []
    for rec in recs[1:]:
        c = _comparability(recs[0], rec)
        pairs.append(
            PairCheck(
                experiment=rec.id,
                testable=c.testable,
                problems=list(c.problems),
                warnings=list(c.warnings),
            )
        )
    return CompareCheckResponse(baseline=recs[0].id, pairs=pairs)


@api.post("/compare", response_model=CompareResponse, responses={**R401, **R404, **R413, **R422})
def compare(body: CompareRequest, store: StoreDep, cache: CacheDep, _read: ReadAccess) -> Response:
    """RANOVA (permutation) and two-way ANOVA p-values of A vs B and the paper's verdict, per
    indicator, over the trials of each experiment that have every period. Experiments that
    cannot be tested together (different trial lengths or periods, fewer than two complete
    trials) are a 422 saying why; other differences come back as `warnings`. Results are
    cached while neither experiment changes (a completed one never does)."""
    a_rec, b_rec = (_experiment(store, i) for i in body.experiments)
    key = ("compare", a_rec.id, b_rec.id, body.indicator, body.permutations, body.seed)
    revisions = (revision(a_rec), revision(b_rec))
    cached = cache.get(key, revisions)
    if cached is not None:
        return Response(cached, media_type="application/json")
    if body.indicator is not None and body.indicator not in STORED_INDICATORS:
        known = ", ".join(STORED_INDICATORS)  # a name no experiment records, whatever its runs
        raise _bad("indicator", f"{body.indicator!r} is not an indicator; known: {known}")
    check = _comparability(a_rec, b_rec)
    if not check.testable:
        raise _bad("experiments", check.message((_label(a_rec), _label(b_rec))))
    mats = []
    for rec in (a_rec, b_rec):
        spec = rec.layout()
        mats.append(
            analysis.matrices(store.period_results_raw(rec.id), spec.trials, spec.n_periods)
        )
    shared = [k for k in mats[0].indicators if k in mats[1].indicators]
    if body.indicator is not None:
        if body.indicator not in shared:
            raise _bad(
                "indicator",
                f"{body.indicator!r} is not an indicator of both; known: {', '.join(shared)}",
            )
        shared = [body.indicator]
    out: dict[str, Comparison] = {}
    for name in shared:
        a = analysis.complete_trials(mats[0], name)
        b = analysis.complete_trials(mats[1], name)
        try:
            r = lab_stats.ranova(
                a,
                b,
                permutations=body.permutations,
                seed=body.seed,
                labels=(_label(a_rec), _label(b_rec)),
            )
        except ValueError as exc:
            raise _bad("experiments", f"{name}: {exc}") from None
        out[name] = Comparison(
            ranova_p_controller=r.p_controller,
            ranova_p_interaction=r.p_interaction,
            anova_p_controller=r.p_controller_anova,
            anova_p_interaction=r.p_interaction_anova,
            f_controller=_finite(r.f_controller),
            f_interaction=_finite(r.f_interaction),
            verdict=r.verdict,
            n=[r.n_a, r.n_b],
            periods=r.periods,
            permutations=r.permutations,
        )
    result = CompareResponse(
        experiments=[a_rec.id, b_rec.id], indicators=out, warnings=list(check.warnings)
    )
    data = result.model_dump_json().encode()
    cache.put(key, revisions, data)
    return Response(data, media_type="application/json")


def _bad(field: str, msg: str) -> RequestValidationError:
    return RequestValidationError([{"type": "value_error", "loc": ["body", field], "msg": msg}])


@api.get(
    "/events",
    response_class=EventSourceResponse,
    responses={
        200: {
            "description": "`text/event-stream` of every experiment's events (created, "
            "progress, deleted); data is a ProgressEvent. Never ends by itself.",
            "content": {"text/event-stream": {"schema": ProgressEvent.model_json_schema()}},
        },
        **R401,
    },
)
async def all_events(
    services: ServicesDep, _read: StreamReadAccess
) -> AsyncIterator[ServerSentEvent]:
    """Server-sent events for the experiments list."""
    sub = services.broker.subscribe(None)
    try:
        async for payload in sub:
            yield ServerSentEvent(data=payload, event=str(payload.get("type", "progress")))
    finally:
        services.broker.unsubscribe(sub)


@root.get("/healthz", response_model=Health)
async def healthz(services: ServicesDep) -> Health:
    """Liveness: answers while the server runs."""
    return Health(
        status="ok",
        version=code_version(),
        database=services.store.dialect,
        executor=services.settings.executor,
        workers=services.settings.workers,
        workers_ready=services.workers_ready(),
    )


@root.get(
    "/metrics",
    response_class=Response,
    responses={
        200: {
            "content": {"text/plain": {"schema": {"type": "string"}}},
            "description": "Prometheus text format.",
        },
        **R401,
    },
)
def metrics(services: ServicesDep, store: StoreDep, _access: MetricsAccess) -> Response:
    """Prometheus metrics: experiments by status, trials running, period results written,
    trial-steps per second."""
    counts = store.status_counts()
    d = services.dispatcher
    lines = [
        "# HELP alec_experiments Experiments by status.",
        "# TYPE alec_experiments gauge",
        *(
            f'alec_experiments{{status="{s}"}} {counts.get(s, 0)}'
            for s in ("queued", "running", "completed", "failed", "cancelled")
        ),
        "# HELP alec_trials_running Trials currently assigned to a worker.",
        "# TYPE alec_trials_running gauge",
        f"alec_trials_running {store.running_trials()}",
        "# HELP alec_period_results_written_total Period results stored by this process.",
        "# TYPE alec_period_results_written_total counter",
        f"alec_period_results_written_total {d.counters.period_results_written if d else 0}",
        "# HELP alec_batches_retried_total Failed batches retried from their checkpoints.",
        "# TYPE alec_batches_retried_total counter",
        f"alec_batches_retried_total {d.counters.batches_retried if d else 0}",
        "# HELP alec_periods_resumed_total Trial-periods restored from checkpoints, not rerun.",
        "# TYPE alec_periods_resumed_total counter",
        f"alec_periods_resumed_total {d.counters.periods_resumed if d else 0}",
        "# HELP alec_trial_steps_per_second Simulation throughput of the running batches.",
        "# TYPE alec_trial_steps_per_second gauge",
        f"alec_trial_steps_per_second {d.trial_steps_per_s() if d else 0.0}",
    ]
    return Response("\n".join(lines) + "\n", media_type="text/plain; version=0.0.4")
