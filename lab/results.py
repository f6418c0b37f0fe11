"""The results document: what `alec run --out` writes and `alec report`, `alec compare`,
`alec import`, `alec verify`, the service's import and the reproduction read. `ResultsDocument`
is the only reader and writer of results files (`.json`, or gzip-compressed `.json.gz`).

    {"controller": ..., "seed": ..., "steps": ..., "period": ..., "summary_periods": ...,
     "spec": {...}, "trials": [{"index": i, "seed": s, "end_state": ..., "triggers": ...,
     "trigger_rate_per_1000": ..., "periods": [{"period": p, "energy": ..., ...}], "rules": n}],
     "summary": {"energy": {"mean": ..., "ci95": ..., "n": ...}, ...},
     "end_states": {"moving": n, "bumping": n, "stationary": n}, "trial_steps_per_s": ...}

Three levels of checking (`Level`). "curves" (the report and compare): types, finite numbers,
every trial with the same number of periods, `reinforcement` in every period or none, each
indicator inside its range (`lab.indicators`). "spec" (verify, the reproduction's part files):
also a valid ExperimentSpec whose trials these are — distinct indices with their derived seeds,
every period in order with every stored indicator, header copies that match the spec.
"complete" (the service's import): also every trial 0…trials−1 of the spec, and a `controller`
and `code_version` the database can store. A problem is a ResultsFormatError naming the field,
e.g. `trials[3].periods[7].energy: not a finite number (nan)`.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import time
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Final, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    SerializerFunctionWrapHandler,
    ValidationError,
    ValidationInfo,
    ValidatorFunctionWrapHandler,
    field_validator,
    model_serializer,
)
from pydantic_core import PydanticCustomError

from lab.errors import FIELD_MESSAGE
from lab.indicators import OPTIONAL_INDICATORS, STORED_INDICATORS, indicator_ranges, out_of_range
from lab.runner import Batch, PeriodRecord
from lab.spec import ExperimentSpec, trial_seed
from lab.stats import summary as stats_summary
from sim.spec import storable_text

MAX_PROBLEMS: Final = 20
"""A document reports at most this many problems at once."""
TEXT_LIMIT: Final = 100
"""Longest `controller` and `code_version` of a complete document (the service stores them)."""
EndState = Literal["moving", "bumping", "stationary"]
Level = Literal["curves", "spec", "complete"]
"""How much a reader checks (see the module docstring)."""
Loc = tuple[str | int, ...]


class ResultsFormatError(ValueError):
    """A results file that cannot be read or is not a results document. `errors` holds every
    problem found (up to MAX_PROBLEMS) as `{"type", "loc", "msg"}` with `loc` a field path
    inside the document (empty for the file as a whole); the message is one line naming the
    file (if any) and each field."""

    def __init__(self, errors: Sequence[dict[str, Any]], path: Path | None = None) -> None:
        self.errors = list(errors)[:MAX_PROBLEMS]
        self.path = path
        lines = [
            f"{field_path(e['loc'])}: {e['msg']}" if e["loc"] else e["msg"] for e in self.errors
        ]
        super().__init__((f"{path}: " if path else "") + "; ".join(lines))


def field_path(loc: Iterable[str | int]) -> str:
    """A field path as written in Python: `trials[3].periods[7].energy`."""
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else f"{'.' if out else ''}{p}"
    return out


def _problem(loc: Loc, msg: str, kind: str = "value_error") -> dict[str, Any]:
    return {"type": kind, "loc": list(loc), "msg": msg}


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


_EXPECTED: Final = {
    "float_type": "a number",
    "int_type": "an integer",
    "string_type": "a string",
    "list_type": "a list",
    "model_type": "an object",
    "model_attributes_type": "an object",
    "dict_type": "an object",
}


def _readable(e: Mapping[str, Any]) -> dict[str, Any]:
    """One pydantic error in our words: what was expected and what came; a model validator's
    'field: problem' message extends the path by its field (as `lab.errors` does)."""
    loc = [p for p in e["loc"] if isinstance(p, str | int)]
    kind, msg = str(e["type"]), str(e["msg"])
    if kind in _EXPECTED:
        msg = f"expected {_EXPECTED[kind]}, got {_kind(e.get('input'))}"
    elif kind == "finite_number":
        msg = f"not a finite number ({e.get('input')})"
    elif kind == "value_error" and (m := FIELD_MESSAGE.match(msg)):
        loc.append(m[1])
        if m[2]:
            loc.append(int(m[2][1:-1]))
        msg = m[3]
    return {"type": kind, "loc": loc, "msg": msg}


class _Part(BaseModel):
    """A part of a results document: strict types (`true` is not a number, "5" not an
    integer), finite numbers, unknown keys kept; the `omit_none` fields are written only when
    set, so a document reads and writes back to the same JSON."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="allow")
    omit_none: ClassVar[frozenset[str]] = frozenset()
    """Fields written only when set."""

    @model_serializer(mode="wrap")
    def _omit(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data: dict[str, Any] = handler(self)
        for name in self.omit_none:
            if data.get(name, 0) is None:
                del data[name]
        self._written(data)
        return data

    def _written(self, data: dict[str, Any]) -> None:
        """Adjust what is written (a hook)."""


class ResultsPeriod(_Part):
    """One trial × period: the stored indicators (`lab.indicators`), in the order a worker
    writes them."""

    omit_none: ClassVar[frozenset[str]] = frozenset(OPTIONAL_INDICATORS | {"distance_mm"})

    period: int
    """The period's number, 0…n−1."""
    reinforcement: float | None = None
    """Mean well-being φ per step; absent from every period of an EB-less run."""
    energy: float
    """Mean energy level, 0–1."""
    distance: float
    """Mean bounding-box diagonal, in the paper's unit (≈ 200 mm)."""
    distance_mm: float | None = None
    """The same distance in mm (every document of a spec has it)."""
    collisions: float
    """% of steps with BUMP."""

    def values(self) -> dict[str, float]:
        """The stored indicators this period has, by name (`STORED_INDICATORS` order)."""
        return {n: v for n in STORED_INDICATORS if (v := getattr(self, n)) is not None}


class ResultsTrial(_Part):
    """One trial: its index and seed, how it ended, and its periods."""

    omit_none: ClassVar[frozenset[str]] = frozenset({"rules"})

    index: int
    seed: int
    """`lab.spec.trial_seed(spec.seed, index)`."""
    end_state: EndState | None = None
    """How the trial ended (spec §11.2); None for a trial that did not run every period."""
    triggers: int | None = None
    """Trigger (decision) steps over the whole trial."""
    trigger_rate_per_1000: float | None = None
    """Trigger steps per 1,000 steps (older files lack it)."""
    periods: list[ResultsPeriod]
    rules: int | None = None
    """The final rule count (controllers with a cognitive system only)."""


class ResultsDocument(_Part):
    """A results file (see the module docstring). Read with `read` or `parse`, written with
    `write` or `to_json`; built from a run by `from_run`."""

    omit_none: ClassVar[frozenset[str]] = frozenset({"code_version"})

    controller: str
    """The controller's label: a preset name for `alec run --controller NAME`."""
    seed: int | None = None
    steps: int | None = None
    period: int | None = None
    """Steps per period (a document for the report must say)."""
    summary_periods: int | None = None
    """How many final periods the summary averages (a document for the report must say)."""
    spec: ExperimentSpec | None = Field(default=None, validate_default=True)
    """The experiment that made it (levels "spec" and "complete" need a valid one)."""
    trials: list[ResultsTrial]
    summary: dict[str, Any] | None = None
    """Indicator → mean ± 95 % CI over trials of each trial's mean over the summary periods."""
    end_states: dict[str, int] | None = None
    """How many trials ended moving, bumping, stationary."""
    trial_steps_per_s: float | None = None
    code_version: str | None = None

    _digest: str = PrivateAttr(default="")
    _spec_json: Any = PrivateAttr(default=None)
    """The `spec` as read: written back unchanged (a file made by older code lacks fields
    that today's spec has, and their order may differ)."""

    @field_validator("spec", mode="wrap")
    @classmethod
    def _spec(
        cls, value: Any, handler: ValidatorFunctionWrapHandler, info: ValidationInfo
    ) -> ExperimentSpec | None:
        """A spec that is not a valid ExperimentSpec is no spec at level "curves"; at the other
        levels a spec is required and its problems are the document's."""
        of_spec = (info.context or {}).get("level", "curves") != "curves"
        if value is None and of_spec:
            raise PydanticCustomError("missing", "Field required")
        try:
            spec: ExperimentSpec | None = handler(value)
        except ValidationError:
            if of_spec:
                raise
            return None
        return spec

    # --- reading ---------------------------------------------------------------------------

    @classmethod
    def parse(
        cls, raw: Any, *, level: Level = "curves", path: Path | None = None
    ) -> ResultsDocument:
        """The document of a decoded JSON value; ResultsFormatError (naming `path`, if given)
        listing every problem found (up to MAX_PROBLEMS)."""
        if not isinstance(raw, dict):
            raise ResultsFormatError([_problem((), "the top level must be a JSON object")], path)
        try:
            doc = cls.model_validate(raw, context={"level": level})
        except ValidationError as exc:
            raise ResultsFormatError([_readable(e) for e in exc.errors()], path) from None
        problems = list(doc._problems(level))
        if problems:
            raise ResultsFormatError(
                [_problem(loc, msg, kind) for loc, msg, kind in problems], path
            )
        doc._spec_json = raw.get("spec")
        doc._digest = hashlib.sha256(
            json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()
        ).hexdigest()
        return doc

    @classmethod
    def read(cls, path: str | Path, *, level: Level = "curves") -> ResultsDocument:
        """Read and check one results file (`.json`, or gzip-compressed: any `.gz`)."""
        path = Path(path)
        return cls.parse(read_json(path), level=level, path=path)

    @property
    def digest(self) -> str:
        """sha256 of the canonical JSON (sorted keys) of the value it was parsed from: the
        service's idempotency key for an import."""
        return self._digest

    @property
    def spec_json(self) -> Any:
        """The `spec` as written: as read, for a document read from a file."""
        return self.dump().get("spec")

    # --- writing ---------------------------------------------------------------------------

    def _written(self, data: dict[str, Any]) -> None:
        if self._spec_json is not None:
            data["spec"] = self._spec_json

    def dump(self) -> dict[str, Any]:
        """The document as JSON-ready Python values."""
        return self.model_dump(mode="json")

    def to_json(self) -> str:
        """The JSON text of `alec run --out` and `--json`."""
        return json.dumps(self.dump())

    def write(self, path: Path) -> None:
        """`.gz`: compact gzip JSON written atomically (a crash leaves the old file or none) and
        byte-stable (mtime 0: the same results give the same bytes); else plain JSON text."""
        if path.suffix != ".gz":
            path.write_text(self.to_json(), encoding="utf-8")
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        text = json.dumps(self.dump(), allow_nan=False, separators=(",", ":"))
        with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as gz:
            gz.write(text.encode())
        os.replace(tmp, path)

    @classmethod
    def from_run(
        cls, exp: ExperimentSpec, logs: Sequence[TrialLog], sps: float, name: str
    ) -> ResultsDocument:
        """The document of a run of `exp`: trials `logs`, `sps` trial-steps per second."""
        ends = {"moving": 0, "bumping": 0, "stationary": 0}
        trials = []
        for t in logs:
            state = end_state(t.periods[-1], exp) if len(t.periods) == exp.n_periods else None
            if state:
                ends[state] += 1
            trials.append(
                ResultsTrial(
                    index=t.index,
                    seed=trial_seed(exp.seed, t.index),
                    end_state=state,
                    triggers=t.triggers,
                    trigger_rate_per_1000=1000.0 * t.triggers / max(1, len(t.periods) * exp.period),
                    periods=[ResultsPeriod(period=p, **v) for p, v in enumerate(t.periods)],
                    rules=None if t.rules is None else len(t.rules),
                )
            )
        return cls(
            controller=name,
            seed=exp.seed,
            steps=exp.steps,
            period=exp.period,
            summary_periods=exp.summary_periods(),
            spec=exp,
            trials=trials,
            summary=summarise(exp, logs),
            end_states=ends,
            trial_steps_per_s=sps,
        )

    def logs(self) -> list[TrialLog]:
        """The trial logs the document was made from (rule sets are not kept, only counts)."""
        return [
            TrialLog(t.index, [p.values() for p in t.periods], t.triggers or 0) for t in self.trials
        ]

    # --- checking --------------------------------------------------------------------------

    def _problems(self, level: Level) -> Iterator[tuple[Loc, str, str]]:
        complete = level != "curves"  # the trials of a spec
        if complete:
            yield from self._against_spec(level == "complete")
        else:
            for name in ("period", "summary_periods"):
                if getattr(self, name) is None:
                    yield (name,), "Field required", "missing"
            if self.period is not None and self.period < 1:
                yield ("period",), f"must be positive, got {self.period}", "value_error"
        if not self.trials:
            yield ("trials",), "is empty", "value_error"
            return
        n = len(self.trials[0].periods)
        for i, t in enumerate(self.trials):
            if not t.periods:
                yield ("trials", i, "periods"), "is empty", "value_error"
            elif not complete and len(t.periods) != n:
                msg = f"has {len(t.periods)} periods, trials[0] has {n}"
                yield ("trials", i, "periods"), msg, "value_error"
        k = self.summary_periods
        if not complete and k is not None and not 1 <= k <= n:
            yield ("summary_periods",), f"must be in 1..{n}, got {k}", "value_error"
        yield from self._indicators(complete)
        for key in ("trigger_rate_per_1000", "rules"):
            have = [getattr(t, key) is not None for t in self.trials]
            if any(have) and not all(have):
                yield ("trials", have.index(False), key), "Field required", "missing"
            for i, t in enumerate(self.trials):
                if (v := getattr(t, key)) is not None and v < 0:
                    yield ("trials", i, key), f"must not be negative, got {v}", "value_error"

    def _indicators(self, complete: bool) -> Iterator[tuple[Loc, str, str]]:
        """Every stored indicator in every period (`reinforcement` in all or none; the report
        needs no `distance_mm`), each inside its range."""
        with_r = any(p.reinforcement is not None for t in self.trials for p in t.periods)
        required = [
            n
            for n in STORED_INDICATORS
            if (n not in OPTIONAL_INDICATORS or with_r) and (complete or n != "distance_mm")
        ]
        ranges = indicator_ranges(self.spec.controller if self.spec else None)
        for i, t in enumerate(self.trials):
            for j, p in enumerate(t.periods):
                where = ("trials", i, "periods", j)
                if complete and p.period != j:
                    yield (
                        (*where, "period"),
                        f"expected period {j} here, got {p.period}",
                        "value_error",
                    )
                for name in required:
                    value = getattr(p, name)
                    if value is None:
                        yield (*where, name), "Field required", "missing"
                    elif (problem := out_of_range(name, value, ranges)) is not None:
                        yield (*where, name), problem, "value_error"

    def _against_spec(self, every_trial: bool) -> Iterator[tuple[Loc, str, str]]:
        spec = self.spec
        if spec is None:
            yield ("spec",), "Field required", "missing"
            return
        for name in ("controller", "code_version"):
            value = getattr(self, name)
            if value is None or not every_trial:
                continue
            if not 1 <= len(value) <= TEXT_LIMIT:
                yield (name,), f"expected a string of 1 to {TEXT_LIMIT} characters", "value_error"
            else:
                try:
                    storable_text(value)
                except ValueError as exc:
                    yield (name,), str(exc), "value_error"
        copies = {
            "seed": spec.seed,
            "steps": spec.steps,
            "period": spec.period,
            "summary_periods": spec.summary_periods(),
        }
        for name, want in copies.items():
            have = getattr(self, name)
            if have is not None and have != want:
                where = f"spec.{name}" if name != "summary_periods" else "spec.summary_periods()"
                yield (name,), f"{have} does not match {where} = {want}", "value_error"
        if every_trial and len(self.trials) != spec.trials:
            msg = f"expected {spec.trials} trials (spec.trials), got {len(self.trials)}"
            yield ("trials",), msg, "value_error"
        seen: dict[int, int] = {}
        for i, t in enumerate(self.trials):
            if not 0 <= t.index < spec.trials:
                msg = f"{t.index} is not a trial index 0…{spec.trials - 1}"
                yield ("trials", i, "index"), msg, "value_error"
            elif t.index in seen:
                msg = f"{t.index} repeats trials[{seen[t.index]}].index"
                yield ("trials", i, "index"), msg, "value_error"
            else:
                seen[t.index] = i
                if t.seed != (want := trial_seed(spec.seed, t.index)):
                    msg = (
                        f"{t.seed} is not trial {t.index}'s seed "
                        f"trial_seed(spec.seed, {t.index}) = {want}"
                    )
                    yield ("trials", i, "seed"), msg, "value_error"
            if len(t.periods) != spec.n_periods:
                msg = (
                    f"expected {spec.n_periods} periods (spec.steps / spec.period), "
                    f"got {len(t.periods)}"
                )
                yield ("trials", i, "periods"), msg, "value_error"


def read_json(path: Path) -> Any:
    """The decoded JSON of a results file, plain or gzip-compressed (any `.gz`); a
    ResultsFormatError naming the file when it cannot be read or is not JSON."""

    def bad(msg: str) -> ResultsFormatError:
        return ResultsFormatError([_problem((), msg)], path)

    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as f:
                text = f.read()
        else:
            text = path.read_text(encoding="utf-8")
    except OSError as exc:  # gzip.BadGzipFile is an OSError
        raise bad(f"cannot read ({exc.strerror or exc})") from exc
    except (EOFError, zlib.error) as exc:
        raise bad(f"cannot read (corrupt gzip data: {exc})") from exc
    except UnicodeDecodeError as exc:
        raise bad(f"not UTF-8 text ({exc.reason})") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        msg = f"not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})"
        raise bad(msg) from exc


# --- making one: run an experiment headless ------------------------------------------------------


@dataclass
class TrialLog:
    """What a run keeps of one trial."""

    index: int
    periods: list[dict[str, float]] = field(default_factory=list)
    triggers: int = 0
    rules: list[dict[str, Any]] | None = None


def end_state(last: Mapping[str, float], exp: ExperimentSpec) -> EndState:
    """Table 4's text cells: how a trial ended, judged on its last period (spec §11.2)."""
    if last["distance_mm"] >= exp.end_moving_mm:
        return "moving"
    if last["collisions"] >= exp.end_bumping_pct:
        return "bumping"
    return "stationary"


def summarise(exp: ExperimentSpec, trials: Iterable[TrialLog]) -> dict[str, dict[str, Any]]:
    """Mean ± 95 % CI over trials of each trial's mean over the last summary periods."""
    logs = list(trials)
    out: dict[str, dict[str, Any]] = {}
    k = exp.summary_periods()
    for name in STORED_INDICATORS:
        values = np.array([[p[name] for p in t.periods] for t in logs], dtype=np.float64)
        if len(logs) >= 2:
            out[name] = dict(stats_summary(values, min(k, values.shape[1])))
        else:  # one trial: a mean, no interval
            out[name] = {"mean": float(values[:, -k:].mean()), "ci95": None, "n": len(logs)}
    return out


def run_experiment(
    exp: ExperimentSpec,
    indices: list[int] | None = None,
    batch_size: int = 100,
    on_period: Callable[[int], None] | None = None,
    stop_after_period: int | None = None,
    resume: tuple[Mapping[int, bytes], Mapping[int, list[dict[str, float]]]] | None = None,
) -> tuple[list[TrialLog], dict[int, bytes], float]:
    """Run trials `indices` (all by default) in batches; returns the trial logs, the final
    checkpoints (trial → bytes) and the throughput in trial-steps/s.

    `stop_after_period` ends every batch after that period (for `--save-checkpoint`); `resume`
    continues from checkpoints, with the period records already made."""
    idx = list(range(exp.trials)) if indices is None else indices
    logs = {i: TrialLog(i) for i in idx}
    if resume:
        for i, periods in resume[1].items():
            logs[i].periods = list(periods)
    checkpoints: dict[int, bytes] = {}
    steps, started = 0, time.perf_counter()
    for lo in range(0, len(idx), batch_size):
        part = idx[lo : lo + batch_size]
        batch = Batch(exp, part)
        if resume:
            batch.resume(resume[0])
        last = exp.n_periods - 1 if stop_after_period is None else stop_after_period
        while batch.next_period <= last:
            batch.run_period()
            period = batch.next_period - 1
            steps += exp.period * len(part)
            for rec in batch.records(period):
                _append(logs[rec.trial], rec)
            if on_period is not None:
                on_period(len(part))
        for k, i in enumerate(part):
            checkpoints[i] = batch.checkpoint(k)
            logs[i].triggers = int(batch.ctrl.triggers[k])
            logs[i].rules = batch.ctrl.rule_set(k, batch.ctrl.x_prev[k])
    sps = steps / max(time.perf_counter() - started, 1e-9)
    return [logs[i] for i in idx], checkpoints, sps


def _append(log: TrialLog, rec: PeriodRecord) -> None:
    if rec.period != len(log.periods):
        raise RuntimeError(f"trial {rec.trial}: period {rec.period} after {len(log.periods)}")
    log.periods.append(rec.values)
