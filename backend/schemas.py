"""API schemas, one family per resource (`XCreate`, `XPublic`, `XsPublic`).

Field docstrings become OpenAPI descriptions (`use_attribute_docstrings`); every schema carries
an example.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, SkipValidation
from pydantic.config import JsonDict

from agent.presets import PRESETS
from agent.spec import ControllerSpec
from lab.spec import ExperimentSpec
from sim.spec import Name, WorldSpec

Status = Literal["queued", "running", "completed", "failed", "cancelled"]
TrialStatus = Literal["queued", "running", "completed", "failed", "cancelled"]


def _config(example: dict[str, Any]) -> ConfigDict:
    return ConfigDict(use_attribute_docstrings=True, json_schema_extra={"examples": [example]})


class Message(BaseModel):
    """An error or status message."""

    model_config = _config({"detail": "experiment 7 not found"})

    detail: str
    """What happened, in words."""


class FieldError(BaseModel):
    """One validation problem."""

    model_config = _config(
        {
            "type": "greater_than_equal",
            "loc": ["body", "controller", "goal", "c_s"],
            "msg": "Input should be greater than or equal to 0",
        }
    )

    type: str
    """pydantic's error type."""
    loc: list[str | int]
    """Path of the offending field, starting with where it came from (body, query, path)."""
    msg: str
    """The problem."""


class ValidationProblem(BaseModel):
    """422: the request names an invalid field."""

    model_config = _config(
        {
            "message": "controller.goal.c_s: Input should be greater than or equal to 0",
            "detail": [
                {
                    "type": "greater_than_equal",
                    "loc": ["body", "controller", "goal", "c_s"],
                    "msg": "Input should be greater than or equal to 0",
                }
            ],
        }
    )

    message: str
    """Every problem as `field.path: problem`, joined by '; '."""
    detail: list[FieldError]
    """The problems one by one."""


# -- experiments ---------------------------------------------------------------------------------

_CREATE_EXAMPLE: JsonDict = {
    "preset": "ebii",
    "trials": 4,
    "steps": 100_000,
    "period": 5_000,
    "seed": 0,
    "world": "default",
    "name": "EBII smoke test",
}


class ExperimentCreate(BaseModel):
    """A new experiment: a controller (a preset name or a full spec) × a world × N trials.

    Omitted numbers take the paper's protocol (100 trials × 3,000,000 steps, 50,000-step
    periods)."""

    model_config = ConfigDict(
        use_attribute_docstrings=True,
        extra="forbid",
        json_schema_extra={
            "examples": [
                _CREATE_EXAMPLE,
                {
                    "controller": {"name": "ebii-c_s-0.3", "goal": {"c_s": 0.3}},
                    "trials": 2,
                    "steps": 20_000,
                    "period": 1_000,
                },
            ]
        },
    )

    name: Name | None = None
    """A label (default: the preset or controller name)."""
    preset: Annotated[
        str | None,
        Field(max_length=100, examples=["ebii", "alec-ii"], json_schema_extra={"enum": [*PRESETS]}),
    ] = None
    """A controller preset name from `GET /api/presets`; give this or `controller`."""
    controller: ControllerSpec | None = None
    """A full controller spec (omitted fields take their defaults); give this or `preset`."""
    world: SkipValidation[WorldSpec | str | None] = None
    """A WorldSpec object or a world preset name ('default', 'michel'); default: 'default'."""
    trials: Annotated[int | None, Field(ge=1, le=10_000, strict=True)] = None
    """Independent trials (default 100)."""
    steps: Annotated[int | None, Field(ge=1, le=100_000_000, strict=True)] = None
    """Steps per trial (default 3,000,000)."""
    period: Annotated[int | None, Field(ge=1, le=100_000_000, strict=True)] = None
    """Steps per period; must divide `steps` and be a multiple of the world's distance window
    (default 50,000)."""
    seed: Annotated[int | None, Field(ge=0, lt=2**63, strict=True)] = None
    """Root seed; trial i's seed derives from (seed, i) alone (default 0)."""
    summary_steps: Annotated[int | None, Field(ge=1, le=100_000_000, strict=True)] = None
    """Steps summarised by `/summary` at the end of each trial (default 500,000)."""


class ExperimentPublic(BaseModel):
    """An experiment with its progress."""

    model_config = _config(
        {
            "id": 1,
            "name": "EBII smoke test",
            "preset": "ebii",
            "status": "running",
            "progress": 0.25,
            "trials_done": 1,
            "trials_total": 4,
            "periods_done": 20,
            "periods_total": 80,
            "eta_seconds": 42.0,
            "created_at": "2025-01-01T12:00:00Z",
            "started_at": "2025-01-01T12:00:01Z",
            "finished_at": None,
            "code_version": "0.1.0+abc1234",
            "error": None,
            "spec": {"controller": {"name": "ebii"}, "trials": 4, "steps": 100000},
        }
    )

    id: int
    """Experiment id."""
    name: str
    """Label."""
    preset: str | None
    """The controller preset it was created from (null for a custom controller)."""
    status: Status
    """queued → running → completed | failed | cancelled."""
    progress: Annotated[float, Field(ge=0, le=1)]
    """Periods done / periods total, 0–1."""
    trials_done: int
    """Trials that have completed every period."""
    trials_total: int
    """Trials of the experiment."""
    periods_done: int
    """Trial-periods stored so far."""
    periods_total: int
    """trials × periods."""
    eta_seconds: float | None
    """Estimated seconds to completion (null when unknown or finished)."""
    created_at: datetime
    """Submission time (UTC)."""
    started_at: datetime | None
    """When the first batch started (UTC)."""
    finished_at: datetime | None
    """When it reached a terminal status (UTC)."""
    code_version: str
    """Version of the service that accepted it."""
    error: str | None
    """Why it failed (null otherwise)."""
    spec: ExperimentSpec
    """The full, immutable experiment spec."""
    spec_problem: str | None = None
    """Set when the stored spec does not validate with this code version (it was stored by
    another one): what is wrong; the fields named show their defaults in `spec`."""


class ExperimentsPublic(BaseModel):
    """A page of experiments, newest first."""

    model_config = _config({"data": [], "count": 0, "limit": 50, "offset": 0})

    data: list[ExperimentPublic]
    """The experiments of this page."""
    count: int
    """Experiments matching the filters in total."""
    limit: int
    """Page size asked for."""
    offset: int
    """Experiments skipped."""


class TrialPublic(BaseModel):
    """One trial of an experiment."""

    model_config = _config(
        {
            "index": 0,
            "seed": 1234,
            "status": "running",
            "attempts": 0,
            "heartbeat": "2025-01-01T12:00:05Z",
            "error": None,
            "periods_done": 5,
        }
    )

    index: int
    """Trial index (0-based)."""
    seed: int
    """The trial's seed, derived from (root seed, index)."""
    status: TrialStatus
    """queued, running, completed, failed or cancelled."""
    attempts: int
    """Failed runs so far (each is retried from the last checkpoint up to max_attempts)."""
    heartbeat: datetime | None
    """Last time a worker reported on it (UTC)."""
    error: str | None
    """The last error of a failed run."""
    periods_done: int
    """Periods stored."""


class TrialsPublic(BaseModel):
    """The trials of an experiment."""

    model_config = _config({"data": [], "count": 0})

    data: list[TrialPublic]
    """Trials by index."""
    count: int
    """Number of trials."""


class PeriodPublic(BaseModel):
    """The indicators of one trial × period."""

    model_config = _config(
        {
            "period": 0,
            "values": {"reinforcement": 0.12, "energy": 0.8, "distance": 1.4, "collisions": 3.0},
        }
    )

    period: int
    """Period index (0-based)."""
    values: dict[str, float]
    """Indicator -> value (reinforcement, energy, distance, distance_mm, collisions, …)."""


class PeriodsPublic(BaseModel):
    """The stored periods of one trial."""

    model_config = _config({"experiment_id": 1, "trial": 0, "data": [], "count": 0})

    experiment_id: int
    """Experiment id."""
    trial: int
    """Trial index."""
    data: list[PeriodPublic]
    """Periods in order."""
    count: int
    """Number of periods stored."""


class CurveStats(BaseModel):
    """Across-trial statistics of one indicator, one entry per period of `periods`."""

    model_config = _config({"mean": [0.1, 0.2], "n": [4, 4], "ci95": [0.05, 0.04]})

    mean: list[float | None]
    """Mean over the trials that have the period."""
    n: list[int]
    """Number of trials that have the period."""
    ci95: list[float | None]
    """Half-width of the 95 % confidence interval of the mean (null with n < 2)."""


class CurvesPublic(BaseModel):
    """Learning curves computed on the server, at most one point per period."""

    model_config = _config(
        {
            "experiment_id": 1,
            "status": "completed",
            "period_steps": 5000,
            "periods": [0, 1],
            "indicators": {
                "reinforcement": {"mean": [0.1, 0.2], "n": [4, 4], "ci95": [0.05, 0.04]}
            },
            "trials": None,
        }
    )

    experiment_id: int
    """Experiment id."""
    status: Status
    """Experiment status when computed."""
    period_steps: int
    """Steps per period (x axis: (period + 1) × period_steps)."""
    periods: list[int]
    """Periods with at least one result."""
    indicators: dict[str, CurveStats]
    """Indicator -> curve."""
    trials: dict[str, list[list[float | None]]] | None
    """With `?trials=true`: indicator -> per-trial series aligned with `periods`."""


class SummaryStats(BaseModel):
    """One indicator summarised over the last periods of each complete trial."""

    model_config = _config({"mean": 0.2, "sd": 0.05, "n": 4, "ci95": 0.08})

    mean: float | None
    """Mean over trials of the per-trial mean."""
    sd: float | None
    """Standard deviation across trials."""
    n: int
    """Trials that have all the summarised periods."""
    ci95: float | None
    """Half-width of the 95 % confidence interval."""


class SummaryPublic(BaseModel):
    """The table summary: the last `summary_steps` of each trial (paper §5.3)."""

    model_config = _config(
        {
            "experiment_id": 1,
            "last_periods": 10,
            "last_steps": 500000,
            "indicators": {"energy": {"mean": 0.6, "sd": 0.1, "n": 100, "ci95": 0.02}},
        }
    )

    experiment_id: int
    """Experiment id."""
    last_periods: int
    """Periods summarised (ExperimentSpec.summary_periods())."""
    last_steps: int
    """Steps summarised."""
    indicators: dict[str, SummaryStats]
    """Indicator -> summary."""


class RulesPublic(BaseModel):
    """The rule set of a trial, from the checkpoint at or before the asked period."""

    model_config = _config(
        {"experiment_id": 1, "trial": 0, "period": 9, "requested_period": 12, "rules": []}
    )

    experiment_id: int
    """Experiment id."""
    trial: int
    """Trial index."""
    period: int
    """The period of the checkpoint the rules come from."""
    requested_period: int
    """The period asked for."""
    rules: list[dict[str, Any]]
    """The rules as `lab.runner.rules_at` describes them."""


class CheckpointsPublic(BaseModel):
    """Periods of a trial with a stored checkpoint (replay points)."""

    model_config = _config({"experiment_id": 1, "trial": 0, "periods": [9, 19, 23]})

    experiment_id: int
    """Experiment id."""
    trial: int
    """Trial index."""
    periods: list[int]
    """Checkpointed periods, ascending."""


# -- presets, comparison, service ----------------------------------------------------------------


class PresetPublic(BaseModel):
    """A named controller of the paper."""

    model_config = _config(
        {
            "name": "ebii",
            "description": "EBII: homeostatic goal system, event triggers, Q-nets",
            "paper_ref": "Table 3, EBII",
            "spec": {"name": "ebii"},
        }
    )

    name: str
    """Preset name (use as `preset` in POST /api/experiments)."""
    description: str
    """What it is."""
    paper_ref: str
    """The paper table and row it reproduces."""
    spec: ControllerSpec
    """The full controller spec."""


class PresetsPublic(BaseModel):
    """Every controller preset."""

    model_config = _config({"data": [], "count": 0})

    data: list[PresetPublic]
    """Presets in paper order."""
    count: int
    """Number of presets."""


class CompareRequest(BaseModel):
    """Two experiments to compare with the paper's tests (spec §10.2–10.3)."""

    model_config = ConfigDict(
        use_attribute_docstrings=True,
        extra="forbid",
        json_schema_extra={"examples": [{"experiments": [1, 2], "permutations": 10000}]},
    )

    experiments: Annotated[
        list[Annotated[int, Field(ge=1, strict=True)]], Field(min_length=2, max_length=2)
    ]
    """The two experiment ids (A, B)."""
    indicator: Annotated[str | None, Field(max_length=100, examples=["energy"])] = None
    """Compare this indicator only (default: every indicator both experiments have)."""
    permutations: Annotated[int, Field(ge=1, le=100_000, strict=True)] = 10_000
    """Random relabellings for the RANOVA null distribution (the paper used 100,000)."""
    seed: Annotated[int, Field(ge=0, lt=2**32, strict=True)] = 0
    """Seed of the permutations (the p-values are reproducible)."""


class Comparison(BaseModel):
    """RANOVA and two-way ANOVA (controller × period) of one indicator, and the verdict."""

    model_config = _config(
        {
            "ranova_p_controller": 0.0,
            "ranova_p_interaction": 0.0,
            "anova_p_controller": 1e-9,
            "anova_p_interaction": 2e-7,
            "f_controller": 51.3,
            "f_interaction": 3.2,
            "verdict": "different",
            "n": [100, 100],
            "periods": 60,
            "permutations": 10000,
        }
    )

    ranova_p_controller: float
    """Permutation p-value of the controller effect."""
    ranova_p_interaction: float
    """Permutation p-value of the controller × period interaction."""
    anova_p_controller: float
    """F-distribution p-value of the controller effect."""
    anova_p_interaction: float
    """F-distribution p-value of the interaction."""
    f_controller: float | None
    """Observed F of the controller effect."""
    f_interaction: float | None
    """Observed F of the interaction."""
    verdict: Literal["different", "same", "inconclusive"]
    """Paper §5.3: different iff both RANOVA nulls are rejected at p < 0.0001, the same iff
    neither is at p < 0.05."""
    n: list[int]
    """Complete trials of A and B that entered the tests."""
    periods: int
    """Periods compared."""
    permutations: int
    """Relabellings drawn."""


class CompareResponse(BaseModel):
    """Comparison results per indicator."""

    model_config = _config({"experiments": [1, 2], "indicators": {}})

    experiments: list[int]
    """The two experiment ids (A, B)."""
    indicators: dict[str, Comparison]
    """Indicator -> tests."""


class ProgressEvent(BaseModel):
    """The `data` of an SSE event on /events streams."""

    model_config = _config(
        {
            "type": "progress",
            "id": 1,
            "status": "running",
            "progress": 0.5,
            "trials_done": 2,
            "trials_total": 4,
            "periods_done": 40,
            "periods_total": 80,
            "eta_seconds": 12.5,
        }
    )

    type: Literal["created", "progress", "deleted"]
    """What happened."""
    id: int
    """Experiment id."""
    status: str
    """Status after the event ('deleted' for deletions)."""
    progress: float | None = None
    """0–1."""
    trials_done: int | None = None
    """Completed trials."""
    trials_total: int | None = None
    """Trials."""
    periods_done: int | None = None
    """Stored trial-periods."""
    periods_total: int | None = None
    """trials × periods."""
    eta_seconds: float | None = None
    """Estimated seconds left."""


class Health(BaseModel):
    """Liveness and configuration summary."""

    model_config = _config(
        {
            "status": "ok",
            "version": "0.1.0",
            "database": "sqlite",
            "executor": "local",
            "workers": 2,
            "workers_ready": 2,
        }
    )

    status: Literal["ok"]
    """Always 'ok' when the service answers."""
    version: str
    """Code version."""
    database: str
    """Database dialect."""
    executor: str
    """Executor kind."""
    workers: int
    """Worker processes (local) or concurrent batches (ray)."""
    workers_ready: int | None
    """Local workers that have started and imported the simulator (null for ray)."""
