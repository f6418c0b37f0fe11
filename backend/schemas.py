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
from lab.spec import ExperimentSpec, Seed, Steps, Trials
from sim.spec import DEFAULT_WORLD, Name, WorldSpec

Status = Literal["queued", "running", "completed", "failed", "cancelled"]
TrialStatus = Literal["queued", "running", "completed", "failed", "cancelled"]
Verification = Literal["resimulating", "verified", "mismatch"]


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
    "world": DEFAULT_WORLD,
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
    """A WorldSpec object or a world preset name (`GET /api/presets` lists them); default: the
    calibrated reproduction world, 'gadanho2003v3'."""
    trials: Annotated[Trials | None, Field(strict=True)] = None
    """Independent trials (default 100)."""
    steps: Annotated[Steps | None, Field(strict=True)] = None
    """Steps per trial (default 3,000,000)."""
    period: Annotated[Steps | None, Field(strict=True)] = None
    """Steps per period; must divide `steps` and be a multiple of the world's distance window
    (default 50,000)."""
    seed: Annotated[Seed | None, Field(strict=True)] = None
    """Root seed; trial i's seed derives from (seed, i) alone (default 0)."""
    summary_steps: Annotated[Steps | None, Field(strict=True)] = None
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
            "seed": "7224678797418390616",
            "status": "running",
            "attempts": 0,
            "heartbeat": "2025-01-01T12:00:05Z",
            "error": None,
            "periods_done": 5,
        }
    )

    index: int
    """Trial index (0-based)."""
    seed: Annotated[str, Field(pattern=r"^[0-9]+$")]
    """The trial's seed, derived from (root seed, index), as a decimal string: trial seeds are
    64-bit integers above 2^53, which a JSON number loses in JavaScript and most JSON parsers."""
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
    verification: Verification | None = None
    """An imported trial re-simulated here to rebuild its checkpoints: `resimulating`, then
    `verified` (every period's indicators equal the imported ones bit for bit) or `mismatch`
    (see `verification_detail`). None: never re-simulated (or not imported)."""
    verification_detail: str | None = None
    """A mismatch's first differing period and indicator, e.g. `period 5, energy: the file has
    0.61, re-simulated 0.62`."""
    resimulation: ResimulationPublic | None = None
    """Progress of the re-simulation under way (None when none is)."""


class ResimulationPublic(BaseModel):
    """The re-simulation of one imported trial, under way."""

    model_config = _config(
        {"periods_done": 12, "periods_total": 60, "steps_done": 600000, "eta_seconds": 95.0}
    )

    periods_done: int
    """Periods re-simulated so far (0 while waiting for a free worker)."""
    periods_total: int
    """The trial's periods."""
    steps_done: int
    """periods_done × the period length."""
    eta_seconds: float | None
    """Estimated seconds to the end (None until the first period is done)."""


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
    """A named controller of the paper, or a diagnostic probe of the world."""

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
    """The paper table and row it reproduces ('diagnostic (not in the paper)' for probes)."""
    diagnostic: bool = False
    """A scripted probe of the world (docs/calibration.md §6), not a controller of the paper."""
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
    verdict: Literal["different", "same", "inconclusive", "too few trials"]
    """Paper §5.3: different iff both RANOVA nulls are rejected at p < 0.0001, the same iff
    neither is at p < 0.05 — and then only with at least 10 trials per side (fewer: "too few
    trials", since the test could hardly have seen a difference)."""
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
    warnings: list[str] = []
    """How A and B differ besides the controller (world, trial count, summary window), in
    words: the tests ran, but a difference may not be the controllers'."""


class CompareCheckRequest(BaseModel):
    """Experiments to be compared, the first one the baseline."""

    model_config = ConfigDict(
        use_attribute_docstrings=True,
        extra="forbid",
        json_schema_extra={"examples": [{"experiments": [1, 2, 3]}]},
    )

    experiments: Annotated[
        list[Annotated[int, Field(ge=1, le=2**31)]], Field(min_length=2, max_length=20)
    ]
    """Experiment ids; each of the others is checked against the first."""


class PairCheck(BaseModel):
    """Whether one experiment can be tested against the baseline, and why not."""

    model_config = _config(
        {
            "experiment": 2,
            "testable": False,
            "problems": [
                "different trial lengths: experiment 1 has 3,000,000 steps per trial, "
                "experiment 2 100,000"
            ],
            "warnings": [],
        }
    )

    experiment: int
    """The experiment checked against the baseline."""
    testable: bool
    """True when POST /api/compare can test it against the baseline."""
    problems: list[str]
    """Why it cannot be tested against the baseline, in words (empty when it can)."""
    warnings: list[str]
    """How it differs from the baseline besides the controller, in words."""


class CompareCheckResponse(BaseModel):
    """Per experiment after the first: can it be tested against the baseline?"""

    model_config = _config({"baseline": 1, "pairs": []})

    baseline: int
    """The first experiment."""
    pairs: list[PairCheck]
    """One entry per other experiment, in the order asked."""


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

    type: Literal["created", "progress", "deleted", "study"]
    """What happened ('study': a study was created or cancelled; only on /api/events)."""
    id: int
    """Experiment id (the study's id for 'study' events)."""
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


# -- the paper page ------------------------------------------------------------------------------


class PaperValue(BaseModel):
    """A numeric cell: mean ± 95 % CI half-width (ci95 null from a single trial)."""

    model_config = _config({"mean": 0.61, "ci95": 0.03, "n": 100})

    mean: float
    """Mean over trials of each trial's mean over its last summary periods."""
    ci95: float | None
    """Half-width of the 95 % CI."""
    n: int | None = None
    """Trials (ours; null for the paper's cells, which are over 100 trials)."""


class PaperTableCell(BaseModel):
    """Ours beside the paper's for one indicator of one row."""

    model_config = _config(
        {"ours": {"mean": 0.12, "ci95": 0.03, "n": 20}, "paper": {"mean": 0.61, "ci95": 0.03}}
    )

    ours: PaperValue | None
    """Our value (null: not run, or the run has no such indicator)."""
    paper: PaperValue | None = None
    """The paper's value, when it printed a number."""
    paper_text: str | None = None
    """The paper's text, when it printed text ("8 bumping", "—")."""
    differs: bool = False
    """Ours and the paper's differ by more than both CIs together (the intervals do not
    touch)."""


class PaperTableRowPublic(BaseModel):
    """One row as printed: a paper row, filled by one experiment or not run."""

    model_config = _config(
        {"label": "EBII", "section": "", "preset": "ebii", "experiment_id": 15, "cells": {}}
    )

    label: str
    """The paper's row label (with the experiment where it needs naming)."""
    section: str
    """The sub-heading it sits under ("" for none)."""
    preset: str
    """The preset that reproduces the row."""
    experiment_id: int | None
    """The experiment that fills it (null: not run)."""
    cells: dict[str, PaperTableCell]
    """Indicator -> cell, for the table's indicators."""


class PaperTablePublic(BaseModel):
    """One of the paper's Tables 3–5 with ours beside the paper's."""

    model_config = _config(
        {"number": 3, "caption": "…", "indicators": ["energy"], "sections": [""], "rows": []}
    )

    number: int
    caption: str
    indicators: list[str]
    """Columns, in the paper's order."""
    sections: list[str]
    """Row sub-headings in order ("" = none)."""
    rows: list[PaperTableRowPublic]
    """Rows in the paper's order."""


class EndStatesPublic(BaseModel):
    """How one trigger ablation's trials ended (Table 4's text cells), beside the paper's."""

    model_config = _config(
        {
            "experiment_id": 13,
            "label": "ebii-switch-no-prediction",
            "trials": 20,
            "moving": 3,
            "bumping": 2,
            "stationary": 15,
            "paper": "8 bumping, 15 moving, 77 stationary",
        }
    )

    experiment_id: int
    label: str
    trials: int
    """Complete trials counted."""
    moving: int
    bumping: int
    stationary: int
    paper: str
    """The paper's counts (of 100 trials), as spec §11.2 reads Table 4."""


class PaperTest(BaseModel):
    """One indicator of one of the paper's RANOVA comparisons, ours beside the paper's."""

    model_config = _config(
        {
            "indicator": "energy",
            "paper": "different",
            "verdict": "different",
            "agrees": True,
            "p_controller": "< 1e-4",
            "p_interaction": "< 1e-4",
            "p_controller_anova": 1e-9,
            "p_interaction_anova": 1e-7,
            "n": [20, 20],
        }
    )

    indicator: str
    paper: str
    """What the paper found ("different", "controller effect only")."""
    verdict: Literal["different", "same", "inconclusive", "too few trials"]
    """Our verdict by the paper's rule (§5.3), "too few trials" under 10 a side."""
    agrees: bool
    """Our RANOVA says what the paper says."""
    p_controller: str
    """RANOVA p of the controller effect as text ("< 1e-4" at the permutation floor)."""
    p_interaction: str
    """RANOVA p of the controller × period interaction as text."""
    p_controller_anova: float
    p_interaction_anova: float
    n: list[int]
    """Complete trials of each side."""


class PaperComparisonPublic(BaseModel):
    """One of the paper's controller pairs (spec §10.4)."""

    model_config = _config(
        {"a": "ebii", "b": "eb", "a_id": 15, "b_id": 4, "source": "§5.4.1", "tests": []}
    )

    a: str
    b: str
    a_id: int
    b_id: int
    source: str
    tests: list[PaperTest]


class ClaimCheckPublic(BaseModel):
    """One check of a claim."""

    model_config = _config(
        {"text": "ebii energy > eb", "outcome": "fail", "detail": "0.12 vs 0.30, Welch p = 1e-5"}
    )

    text: str
    outcome: Literal["pass", "fail", "inconclusive", "not run"]
    detail: str
    """The numbers behind the outcome."""


class ClaimPublic(BaseModel):
    """One of the paper's qualitative claims (spec §11.4), judged on the chosen experiments."""

    model_config = _config(
        {"number": 1, "text": "…", "source": "§5.4.1", "verdict": "not reproduced", "checks": []}
    )

    number: int
    text: str
    source: str
    verdict: Literal["reproduced", "not reproduced", "inconclusive", "not run"]
    checks: list[ClaimCheckPublic]


class PaperGap(BaseModel):
    """Where one experiment's value differs from the paper's by more than both CIs."""

    model_config = _config(
        {
            "experiment_id": 15,
            "table": 3,
            "row": "EBII",
            "indicator": "energy",
            "ours": 0.12,
            "paper": 0.61,
            "text": "energy: ours 0.12, paper 0.61",
        }
    )

    experiment_id: int
    table: int
    row: str
    indicator: str
    ours: float
    paper: float
    text: str
    """One line: "energy: ours 0.12, paper 0.61"."""


class PaperExperiment(BaseModel):
    """An experiment the page is computed from."""

    model_config = _config(
        {"id": 15, "name": "ebii", "preset": "ebii", "world": "gadanho2003", "trials": 20}
    )

    id: int
    name: str
    preset: str | None
    world: str
    trials: int
    """Complete trials that entered the tables."""


class PaperPublic(BaseModel):
    """The paper's Tables 3–5, RANOVA comparisons and claims, computed from experiments."""

    model_config = _config(
        {
            "world": "gadanho2003",
            "chosen": "default",
            "experiments": [],
            "tables": [],
            "end_states": [],
            "comparisons": [],
            "claims": [],
            "gaps": [],
            "permutations": 10000,
            "notes": "/api/paper/notes",
        }
    )

    world: str
    """The world of the experiments shown: by default the reproduction world
    (lab.reproduce.REPRODUCTION_WORLD), or the first calibration's while the current world has
    no imported reproduction."""
    chosen: Literal["default", "ids"]
    """default: the newest complete experiment of each paper controller in that world;
    ids: the experiments asked for."""
    experiments: list[PaperExperiment]
    tables: list[PaperTablePublic]
    end_states: list[EndStatesPublic]
    comparisons: list[PaperComparisonPublic]
    claims: list[ClaimPublic]
    gaps: list[PaperGap]
    """Every cell where ours differs from the paper's by more than both CIs."""
    permutations: int
    """RANOVA permutations of the comparisons."""
    notes: str
    """Where the hand-written reproduction notes are (GET, Markdown)."""


class NotesPublic(BaseModel):
    """The hand-written reproduction notes (docs/reproduction-notes.md)."""

    model_config = _config({"path": "docs/reproduction-notes.md", "markdown": "### The budget…"})

    path: str
    markdown: str
