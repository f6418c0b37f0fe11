"""Search: instead of a grid, an Optuna study (TPE, seeded) over ranges of spec fields, each of
its trials one experiment of `trials` seeds, scored on the mean over seeds in the summary window.

The objective is text, `maximize energy; collisions <= 3`: a direction and an indicator, then
any constraints `INDICATOR (<=|>=) NUMBER`, separated by `;`. Constraints go to the sampler as
Optuna's trial constraints (`Trial.set_constraint`; infeasible trials stay in the history,
marked, and are never the best). Given the seed the search is deterministic: the sampler's
suggestions depend only on the seed and the earlier results, and each experiment's results
only on its spec. Pure science: no web or database (Optuna runs in memory).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from lab.indicators import INDICATORS

if TYPE_CHECKING:
    from lab.study import Curves, Setting, StudySpec

MAX_SEARCH: Final = 1000
"""The most experiments one search may run."""


class ObjectiveError(ValueError):
    """An objective that does not parse: the message names the clause and the problem."""


@dataclass(frozen=True)
class Constraint:
    """`indicator op bound`, with op '<=' or '>='."""

    indicator: str
    op: Literal["<=", ">="]
    bound: float

    def violation(self, value: float) -> float:
        """Optuna's convention: ≤ 0 when satisfied, else by how much it is violated."""
        return value - self.bound if self.op == "<=" else self.bound - value


@dataclass(frozen=True)
class Objective:
    """What a search optimises: a direction, an indicator and constraints on others."""

    direction: Literal["maximize", "minimize"]
    indicator: str
    constraints: tuple[Constraint, ...] = ()


_GOAL = re.compile(r"^(maximi[sz]e|minimi[sz]e)\s+(\w+)$")
_BOUND = re.compile(r"^(\w+)\s*(<=|>=|<|>|=)\s*(\S+)$")


def _indicator(name: str, clause: str) -> str:
    if name not in INDICATORS:
        raise ObjectiveError(
            f"objective: {clause!r}: unknown indicator {name!r}; known: {', '.join(INDICATORS)}"
        )
    return name


def parse_objective(text: str) -> Objective:
    """`maximize energy; collisions <= 3` → Objective; an ObjectiveError names the clause."""
    clauses = [c.strip() for c in text.split(";")]
    if not clauses[0]:
        raise ObjectiveError("objective: empty; expected e.g. 'maximize energy; collisions <= 3'")
    goal = _GOAL.match(clauses[0])
    if goal is None:
        raise ObjectiveError(
            f"objective: {clauses[0]!r}: the first clause must be 'maximize INDICATOR' or "
            "'minimize INDICATOR'"
        )
    direction: Literal["maximize", "minimize"] = (
        "maximize" if goal.group(1).startswith("maxim") else "minimize"
    )
    constraints = []
    for clause in clauses[1:]:
        if not clause:
            raise ObjectiveError("objective: an empty clause (two ';' in a row, or one at the end)")
        m = _BOUND.match(clause)
        if m is None:
            raise ObjectiveError(
                f"objective: {clause!r}: a constraint is 'INDICATOR <= NUMBER' or "
                "'INDICATOR >= NUMBER'"
            )
        name, op, number = m.groups()
        if op not in ("<=", ">="):
            raise ObjectiveError(f"objective: {clause!r}: use <= or >= (not {op})")
        try:
            bound = float(number)
        except ValueError:
            raise ObjectiveError(f"objective: {clause!r}: {number!r} is not a number") from None
        if not math.isfinite(bound):
            raise ObjectiveError(f"objective: {clause!r}: the bound must be finite")
        constraints.append(Constraint(_indicator(name, clause), op, bound))  # type: ignore[arg-type]
    return Objective(direction, _indicator(goal.group(2), clauses[0]), tuple(constraints))


class Range(BaseModel):
    """One searched field: a dotted path into the experiment spec and the range it is drawn
    from (integers for an integer field)."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    path: Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[A-Za-z_][\w.]*$")]
    """A dotted field path into the ExperimentSpec, e.g. `controller.qnet.temperature`."""
    low: float
    """The smallest value."""
    high: float
    """The largest value."""
    log: bool = False
    """Draw on a log scale (low must be > 0)."""

    @model_validator(mode="after")
    def _check(self) -> Range:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low >= self.high:
            raise ValueError("high: must be above low (both finite)")
        if self.log and self.low <= 0:
            raise ValueError("low: must be above 0 on a log scale")
        return self


def parse_range(path: str, text: str) -> Range:
    """`PATH` and `LOW:HIGH` or `LOW:HIGH:log` → Range (pydantic's ValidationError, or a
    ValueError naming the problem)."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
        raise ValueError(f"--vary {path}: with --search, give a range LOW:HIGH or LOW:HIGH:log")
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--vary {path}: {text!r}: LOW and HIGH must be numbers") from None
    return Range(path=path, low=low, high=high, log=len(parts) == 3)


class SearchSpec(BaseModel):
    """A search instead of a grid: how many experiments, what they optimise, over which ranges."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    n: Annotated[int, Field(ge=1, le=MAX_SEARCH)]
    """Experiments the search runs (each of the base's `trials` seeds)."""
    objective: Annotated[str, Field(min_length=1, max_length=500)]
    """e.g. 'maximize energy; collisions <= 3': a direction and an indicator, then constraints
    'INDICATOR <= NUMBER' or '>=', on the mean over seeds in the summary window."""
    ranges: Annotated[list[Range], Field(min_length=1, max_length=8)]
    """The searched fields and their ranges."""
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0
    """Seed of the TPE sampler: the same seed gives the same suggestions and results."""
    startup: Annotated[int, Field(ge=1, le=MAX_SEARCH)] = 10
    """Random suggestions before TPE takes over (Optuna's n_startup_trials)."""

    @model_validator(mode="after")
    def _check(self) -> SearchSpec:
        try:
            parse_objective(self.objective)
        except ObjectiveError as exc:
            raise ValueError(str(exc)) from None
        paths = [r.path for r in self.ranges]
        if len(set(paths)) != len(paths):
            raise ValueError("ranges: a path is given twice")
        return self

    def parsed(self) -> Objective:
        return parse_objective(self.objective)


def _integer_paths(study: StudySpec) -> set[str]:
    """The searched paths whose field holds an integer in the base spec."""
    from lab.study import StudyError, _set_path

    assert study.search is not None
    base = study.base.model_dump(mode="json")
    out = set()
    for r in study.search.ranges:
        _set_path(json.loads(json.dumps(base)), r.path, r.low)  # a bad path: StudyError
        node: Any = base
        for key in r.path.split("."):
            node = node[key]
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise StudyError(f"search {r.path}: not a number field (it holds {json.dumps(node)})")
        if isinstance(node, int):
            out.add(r.path)
    return out


def _suggest(trial: Any, study: StudySpec, ints: set[str]) -> dict[str, Any]:
    assert study.search is not None
    values: dict[str, Any] = {}
    for r in study.search.ranges:
        if r.path in ints:
            lo, hi = math.ceil(r.low), math.floor(r.high)
            if lo > hi:
                from lab.study import StudyError

                raise StudyError(f"search {r.path}: no integer in {r.low}..{r.high}")
            values[r.path] = trial.suggest_int(r.path, lo, hi, log=r.log)
        else:
            values[r.path] = trial.suggest_float(r.path, r.low, r.high, log=r.log)
    return values


def score(
    cells: Mapping[str, Mapping[str, Any]], objective: Objective
) -> tuple[float, list[float]]:
    """The objective's value and the constraints' violations (≤ 0: met) of one setting's cells."""

    def mean(name: str) -> float:
        cell = cells.get(name)
        if cell is None or cell.get("mean") is None:
            return math.nan
        return float(cell["mean"])

    value = mean(objective.indicator)
    violations = [c.violation(mean(c.indicator)) for c in objective.constraints]
    return value, [v if math.isfinite(v) else math.inf for v in violations]


RunOne = Callable[["Setting"], Mapping[str, Any]]
"""Runs one setting's experiment and returns its results document."""


@dataclass(frozen=True)
class SearchResult:
    """The search's experiments (in the order run), their documents and the history."""

    members: list[Setting]
    docs: list[Mapping[str, Any]]
    history: list[dict[str, Any]]
    best: int | None
    """Index into history (and members) of the best feasible trial, if any."""


def _sampler(search: SearchSpec) -> Any:
    """A fresh Optuna study with the search's seeded TPE sampler."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=search.seed, n_startup_trials=search.startup)
    return optuna.create_study(direction=search.parsed().direction, sampler=sampler)


def _tell(
    opt: Any, trial: Any, objective: Objective, curves: Curves, window: int
) -> tuple[float, list[float]]:
    """Score one trial's curves and tell the sampler (constraints first)."""
    import optuna

    from lab.study import _cell

    cells = {n: _cell(curves[n], window) for n in INDICATORS if n in curves}
    value, violations = score(cells, objective)
    for c, v in zip(objective.constraints, violations, strict=True):
        trial.set_constraint(f"{c.indicator} {c.op} {c.bound:g}", v)
    if math.isfinite(value):
        opt.tell(trial, value)
    else:
        opt.tell(trial, state=optuna.trial.TrialState.FAIL)
    return value, violations


def history_entry(
    number: int, member: Setting, value: float, violations: list[float]
) -> dict[str, Any]:
    """One row of a search's history."""
    return {
        "number": number,
        "label": member.label,
        "values": dict(member.values),
        "objective": value if math.isfinite(value) else None,
        "feasible": all(v <= 0 for v in violations),
        "violations": [v if math.isfinite(v) else None for v in violations],
    }


def best_of(history: Sequence[Mapping[str, Any]], objective: Objective) -> int | None:
    """The number of the best feasible trial of a history (the earliest of equals), if any."""
    sign = 1.0 if objective.direction == "maximize" else -1.0
    ok = [h for h in history if h["feasible"] and h["objective"] is not None]
    return max(ok, key=lambda h: (sign * h["objective"], -h["number"]))["number"] if ok else None


def replay(study: StudySpec, done: Sequence[Curves]) -> tuple[list[dict[str, Any]], Setting | None]:
    """The history of a search whose first `len(done)` trials gave these curves, and its next
    setting (None once `search.n` have run): the seeded sampler asked and told again in order,
    so the suggestions are those `run_search` makes (a service recomputes them from its
    database instead of keeping a sampler in memory)."""
    from lab.study import StudyError, settings_of

    search = study.search
    if search is None:
        raise StudyError("search: the study has none")
    objective, ints, window = search.parsed(), _integer_paths(study), study.window()
    opt = _sampler(search)
    history: list[dict[str, Any]] = []
    for number, curves in enumerate(done):
        trial = opt.ask()
        member = settings_of(study, [_suggest(trial, study, ints)], label=f"#{number}")[0]
        history.append(history_entry(number, member, *_tell(opt, trial, objective, curves, window)))
    if len(done) >= search.n:
        return history, None
    number = len(done)
    values = _suggest(opt.ask(), study, ints)
    return history, settings_of(study, [values], label=f"#{number}")[0]


def run_search(study: StudySpec, run_one: RunOne) -> SearchResult:
    """Run the study's search: ask TPE for a setting, run it with `run_one`, tell TPE its
    objective (and constraints), `search.n` times, one after another."""
    from lab.study import StudyError, curves_of, settings_of

    search = study.search
    if search is None:
        raise StudyError("search: the study has none")
    objective, ints, window = search.parsed(), _integer_paths(study), study.window()
    opt = _sampler(search)
    members: list[Setting] = []
    docs: list[Mapping[str, Any]] = []
    history: list[dict[str, Any]] = []
    for number in range(search.n):
        trial = opt.ask()
        member = settings_of(study, [_suggest(trial, study, ints)], label=f"#{number}")[0]
        doc = run_one(member)
        value, violations = _tell(opt, trial, objective, curves_of(doc), window)
        members.append(member)
        docs.append(doc)
        history.append(history_entry(number, member, value, violations))
    return SearchResult(members, docs, history, best_of(history, objective))


def search_block(study: StudySpec, result: SearchResult) -> dict[str, Any]:
    """The `search` part of a study document: objective, history and the best trial."""
    assert study.search is not None
    return {**study.search.model_dump(mode="json"), "history": result.history, "best": result.best}
