"""/api/studies: submit a study (a base experiment varied along axes, plus baselines), list,
inspect (status, progress, the per-setting table with mean ± CI and verdicts), cancel.

A study's experiments are ordinary experiments: the dispatcher queues, batches, retries,
resumes and cancels them as any other, and every experiment view works on them."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, status
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from backend import analysis
from backend.deps import CacheDep, DispatcherDep, ReadAccess, StoreDep, SubmitToken
from backend.routes.common import R401, R403, R404, R413, R422, revision
from backend.schemas import ExperimentCreate
from backend.services import code_version
from backend.store import TERMINAL, ExperimentRecord, NewMember, Store, StudyRecord
from backend.validation import build_spec
from lab.indicators import INDICATORS
from lab.search import SearchSpec, best_of, replay
from lab.study import Axis, Setting, StudyError, StudySpec, member_preset, settings, table

router = APIRouter(prefix="/api/studies", tags=["studies"])

StudyId = Annotated[int, Path(ge=1, le=2**62, description="Study id.")]
StudyStatus = Literal["queued", "running", "completed", "failed", "cancelled"]


class StudyCreate(ExperimentCreate):
    """A study: the base experiment (as `POST /api/experiments` takes it), the axes varied over
    it, and the baseline presets each setting is tested against."""

    model_config = ConfigDict(
        use_attribute_docstrings=True,
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "name": "EBII temperature",
                    "preset": "ebii",
                    "trials": 2,
                    "steps": 4000,
                    "period": 2000,
                    "axes": [{"path": "controller.qnet.temperature", "values": [0.05, 0.3]}],
                    "baselines": ["random"],
                }
            ]
        },
    )

    axes: Annotated[list[Axis], Field(max_length=8, default_factory=list)]
    """The varied fields: a dotted path into the experiment spec and its values (none with a
    search)."""
    mode: Literal["grid", "zip"] = "grid"
    """'grid': every combination of the axes' values; 'zip': their i-th values together."""
    baselines: Annotated[list[str], Field(max_length=8, default_factory=list)]
    """Controller presets run with the base's world and protocol; the first is the baseline
    of every verdict."""
    summary_periods: Annotated[int | None, Field(ge=1, le=100_000, strict=True)] = None
    """The summary window, the last k periods (default: the last `summary_steps`)."""
    permutations: Annotated[int, Field(ge=1, le=1_000_000, strict=True)] = 10_000
    """RANOVA permutations of each verdict."""
    search: SearchSpec | None = None
    """A search (Optuna TPE, seeded) over ranges instead of a grid of axes: its experiments are
    queued one at a time, each next setting suggested once the previous one completed, as
    `alec sweep --search` suggests them (same seed, same settings)."""


class Cell(BaseModel):
    """Mean ± 95 % CI half-width over trials of each trial's mean in the summary window."""

    mean: float | None
    ci95: float | None
    n: int


class SettingPublic(BaseModel):
    """One row of a study's table: a setting (or a baseline) and its experiment."""

    label: str
    """e.g. 'ebii temperature=0.05', or the baseline preset's name."""
    values: dict[str, Any]
    """Axis path → value (empty for a baseline)."""
    baseline: str | None
    """The preset name when this row is a baseline."""
    experiment_id: int | None
    """The experiment that runs it (None once deleted)."""
    status: str
    """The experiment's status ('deleted' once deleted)."""
    progress: float
    indicators: dict[str, Cell]
    """Per indicator, over the complete trials (empty until the experiment completes)."""
    verdicts: dict[str, str | None]
    """Per indicator, the paper's verdict (RANOVA + §5.3) against the first baseline, once
    both have completed."""


class SearchTrial(BaseModel):
    """One completed trial of a search: its setting and how it scored."""

    number: int
    label: str
    values: dict[str, Any]
    """Searched path → the suggested value."""
    objective: float | None
    """The objective's indicator, mean over seeds in the summary window (None: not measured)."""
    feasible: bool
    """Every constraint met."""
    violations: list[float | None]
    """Per constraint, by how much it is violated (≤ 0: met)."""
    experiment_id: int | None


class SearchBest(BaseModel):
    """The best feasible trial of a search so far."""

    number: int
    label: str
    values: dict[str, Any]
    objective: Cell
    """The objective's indicator: mean ± 95 % CI over seeds in the summary window."""
    experiment_id: int | None


class SearchPublic(BaseModel):
    """A search's spec, its history (the completed trials, in order) and the best so far."""

    n: int
    objective: str
    seed: int
    direction: Literal["maximize", "minimize"]
    indicator: str
    """The objective's indicator."""
    history: list[SearchTrial]
    best: SearchBest | None


class StudyHead(BaseModel):
    """What the list and the study page both say of a study."""

    id: int
    name: str
    status: StudyStatus
    progress: float
    """Stored trial-periods of all its experiments over their total, 0–1."""
    created_at: datetime
    axes: list[str]
    """The varied paths, in order."""


class StudyPublic(StudyHead):
    """A study with its status, progress and per-setting table."""

    mode: Literal["grid", "zip"]
    baseline: str | None
    """The baseline of the verdicts."""
    summary_periods: int
    indicators: list[str]
    """The indicators of the table, in report order."""
    experiments: list[int]
    """Its experiment ids."""
    settings: list[SettingPublic]
    search: SearchPublic | None = None
    """A search's history and best setting (None for a grid study)."""
    spec: dict[str, Any]
    """The StudySpec."""


class StudySummary(StudyHead):
    """A study in the list."""

    settings: int
    """Experiments (settings and baselines)."""


class StudiesPublic(BaseModel):
    """A page of studies, newest first."""

    data: list[StudySummary]
    count: int
    limit: int
    offset: int


def _bad(loc: list[str | int], msg: str) -> RequestValidationError:
    return RequestValidationError([{"type": "value_error", "loc": ["body", *loc], "msg": msg}])


def build_study(body: StudyCreate) -> tuple[StudySpec, list[Setting]]:
    """The study of a create request and its experiments; every problem is a 422 naming the
    field (a bad axis: the axis and the value)."""
    base, preset, name = build_spec(body)
    try:
        study = StudySpec(
            name=body.name or f"{name} study",
            base=base,
            base_label=preset or base.controller.name,
            axes=body.axes,
            mode=body.mode,
            baselines=body.baselines,
            summary_periods=body.summary_periods,
            permutations=body.permutations,
            search=body.search,
        )
    except ValidationError as exc:
        raise RequestValidationError(
            [{**e, "loc": ["body", *e["loc"]], "msg": str(e["msg"])} for e in exc.errors()]
        ) from None
    try:
        return study, settings(study)
    except StudyError as exc:
        raise _bad(["axes"], str(exc)) from None


def _to_come(study: StudyRecord) -> int:
    """A search's trials not queued yet."""
    search = study.spec_json.get("search")
    if search is None:
        return 0
    return max(0, int(search["n"]) - sum(m.baseline is None for m in study.members))


def _status(study: StudyRecord, exps: list[ExperimentRecord | None]) -> StudyStatus:
    live = [e for e in exps if e is not None]
    states = {e.status for e in live}
    if study.cancelled_at is not None and (states - {"completed"} or _to_come(study)):
        return "cancelled"
    if "failed" in states:
        return "failed"
    if states <= {"completed"} and _to_come(study):
        return "running" if live else "queued"
    if states <= {"completed"}:
        return "completed"
    if states <= TERMINAL:
        return "cancelled"
    if "running" in states or any(e.periods_done for e in live):
        return "running"
    return "queued"


def _progress(study: StudyRecord, exps: list[ExperimentRecord | None]) -> float:
    live = [e for e in exps if e is not None]
    total = sum(e.periods_total for e in live)
    if study.cancelled_at is None and _to_come(study):
        base = study.spec_json["base"]
        total += _to_come(study) * int(base["trials"]) * (int(base["steps"]) // int(base["period"]))
    return min(1.0, sum(e.periods_done for e in live) / total) if total else 0.0


def _head(study: StudyRecord, exps: list[ExperimentRecord | None]) -> dict[str, Any]:
    """The StudyHead fields."""
    return {
        "id": study.id,
        "name": study.name,
        "status": _status(study, exps),
        "progress": _progress(study, exps),
        "created_at": study.created_at,
        "axes": [a["path"] for a in study.spec_json.get("axes", [])],
    }


def _experiments(store: Store, study: StudyRecord) -> list[ExperimentRecord | None]:
    ids = [m.experiment_id for m in study.members if m.experiment_id is not None]
    by_id = store.experiments_by_id(ids)
    return [by_id.get(m.experiment_id) if m.experiment_id else None for m in study.members]


def _curves(store: Store, rec: ExperimentRecord | None) -> dict[str, Any] | None:
    if rec is None or rec.status != "completed":
        return None
    spec = rec.layout()
    return analysis.experiment_curves(store.period_results_raw(rec.id), spec.trials, spec.n_periods)


def _search(
    spec: StudySpec,
    study: StudyRecord,
    curves: list[dict[str, Any] | None],
    rows: list[dict[str, Any]],
) -> SearchPublic | None:
    """The history of a search's completed trials (the sampler replayed over them) and the best
    feasible one with its CI."""
    if spec.search is None:
        return None
    done: list[dict[str, Any]] = []
    ids: list[int | None] = []
    for m, c in zip(study.members, curves, strict=True):
        if m.baseline is not None:
            continue
        if c is None:
            break
        done.append(c)
        ids.append(m.experiment_id)
    objective = spec.search.parsed()
    history = replay(spec, done)[0] if done else []
    best = best_of(history, objective)
    best_public = None
    if best is not None:
        row = rows[best]  # search trials come first, in order
        cell = row["indicators"].get(objective.indicator, {"mean": None, "ci95": None, "n": 0})
        best_public = SearchBest(
            number=best,
            label=history[best]["label"],
            values=history[best]["values"],
            objective=Cell(**cell),
            experiment_id=ids[best],
        )
    return SearchPublic(
        n=spec.search.n,
        objective=spec.search.objective,
        seed=spec.search.seed,
        direction=objective.direction,
        indicator=objective.indicator,
        history=[SearchTrial(**h, experiment_id=i) for h, i in zip(history, ids, strict=True)],
        best=best_public,
    )


def _public(store: Store, cache: Any, study: StudyRecord) -> StudyPublic:
    spec = StudySpec.model_validate(study.spec_json)
    exps = _experiments(store, study)
    key = ("study", study.id)
    rev = (study.cancelled_at, tuple(revision(e) if e else None for e in exps))
    cached = cache.get(key, rev)
    if cached is not None:
        return StudyPublic.model_validate_json(cached)
    members = [
        Setting(m.label, m.values, spec.base, m.baseline)  # the spec is not needed for the table
        for m in study.members
    ]
    curves = [_curves(store, e) for e in exps]
    rows = table(spec, members, curves)
    out = StudyPublic(
        **_head(study, exps),
        mode=spec.mode,
        baseline=spec.baselines[0] if spec.baselines else None,
        summary_periods=spec.window(),
        indicators=[n for n in INDICATORS if any(n in r["indicators"] for r in rows)],
        experiments=[e.id for e in exps if e is not None],
        settings=[
            SettingPublic(
                **row,
                experiment_id=m.experiment_id,
                status=e.status if e is not None else "deleted",
                progress=min(1.0, max(0.0, e.progress)) if e is not None else 0.0,
            )
            for row, m, e in zip(rows, study.members, exps, strict=True)
        ],
        search=_search(spec, study, curves, rows),
        spec=study.spec_json,
    )
    cache.put(key, rev, out.model_dump_json().encode())
    return out


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=StudyPublic,
    responses={
        201: {"description": "Queued the study's experiments."},
        **R401,
        **R403,
        **R413,
        **R422,
    },
)
def create_study(
    _token: SubmitToken,
    body: StudyCreate,
    dispatcher: DispatcherDep,
    store: StoreDep,
    cache: CacheDep,
) -> StudyPublic:
    """Queue a study: one experiment per setting of the axes (grid or zip) and one per
    baseline, each validated as `POST /api/experiments` validates one. A path the spec does
    not have, or a value its field refuses, is a 422 naming the axis and the value."""
    study, members = build_study(body)
    new = [
        NewMember(
            spec=s.spec,
            name=f"{study.name}: {s.label}",
            preset=member_preset(study, s),
            label=s.label,
            values=s.values,
            baseline=s.baseline,
        )
        for s in members
    ]
    rec = dispatcher.create_study(study.model_dump(mode="json"), new, study.name, code_version())
    return _public(store, cache, rec)


@router.get("", response_model=StudiesPublic, responses={**R401})
def list_studies(
    store: StoreDep,
    _read: ReadAccess,
    limit: Annotated[int, Query(ge=1, le=200, description="Page size.")] = 50,
    offset: Annotated[int, Query(ge=0, le=2**31, description="Studies to skip.")] = 0,
) -> StudiesPublic:
    """Studies, newest first, with their status and progress."""
    studies, total = store.list_studies(limit=limit, offset=offset)
    data = [
        StudySummary(**_head(st, _experiments(store, st)), settings=len(st.members))
        for st in studies
    ]
    return StudiesPublic(data=data, count=total, limit=limit, offset=offset)


def _study(store: Store, study_id: int) -> StudyRecord:
    study = store.get_study(study_id)
    if study is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no study {study_id}")
    return study


@router.get("/{study_id}", response_model=StudyPublic, responses={**R401, **R404})
def get_study(
    study_id: StudyId, store: StoreDep, cache: CacheDep, _read: ReadAccess
) -> StudyPublic:
    """A study: status, progress and per setting each indicator's mean ± 95 % CI over trials
    in the summary window, with the paper's verdict against the baseline."""
    return _public(store, cache, _study(store, study_id))


@router.post("/{study_id}/cancel", response_model=StudyPublic, responses={**R401, **R403, **R404})
def cancel_study(
    _token: SubmitToken,
    study_id: StudyId,
    dispatcher: DispatcherDep,
    store: StoreDep,
    cache: CacheDep,
) -> StudyPublic:
    """Cancel every experiment of the study that has not finished (finished ones are kept)."""
    _study(store, study_id)
    rec = dispatcher.cancel_study(study_id)
    if rec is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no study {study_id}")
    return _public(store, cache, rec)
