"""Studies: one base experiment varied along axes (dotted field paths × values), as a grid or
zipped, plus optional baseline controllers; and the per-setting table of a finished study.

A study is data (`StudySpec`, pydantic, JSON): `settings()` turns it into plain, fully validated
`ExperimentSpec`s, which run like any other experiment (`alec sweep`, `POST /api/studies`). The
table gives each setting's indicators as mean ± 95 % CI over trials in the summary window
(`lab.stats.summary`) and the verdict of the paper's test (RANOVA + §5.3 rule,
`lab.stats.ranova`) of the setting against the baseline. Pure science: no web or database.
"""

from __future__ import annotations

import gzip
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from agent.presets import PRESETS
from lab.errors import validation_message
from lab.indicators import INDICATORS
from lab.search import SearchSpec
from lab.spec import ExperimentSpec
from lab.stats import ranova, summary

JsonScalar = bool | int | float | str | None
MAX_SETTINGS: Final = 1000
"""The most experiments one study may generate (settings + baselines)."""
STUDY_PERMUTATIONS: Final = 10_000
"""RANOVA's K for a study's verdicts (p counted as #{F* ≥ F}/K, as `alec compare` does): enough
for "different" (p < 1e-4) to be reachable at a tenth of the paper's 100,000."""


class StudyError(ValueError):
    """A study that cannot generate its experiments: the message names the axis and value."""


class Axis(BaseModel):
    """One varied field: a dotted path into the experiment spec and the values it takes."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    path: Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[A-Za-z_][\w.]*$")]
    """A dotted field path into the ExperimentSpec, e.g. `controller.qnet.temperature` or
    `world.energy.gain` (`trials`, `steps`, … are fields too)."""
    values: Annotated[list[Any], Field(min_length=1, max_length=MAX_SETTINGS)]
    """The values the field takes, in order (each validated by the field)."""


class StudySpec(BaseModel):
    """A base experiment, the axes varied over it and the baselines it is tested against."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    name: Annotated[str, Field(min_length=1, max_length=200)]
    """The study's label; each setting's experiment is named after it and its axis values."""
    base: ExperimentSpec
    """The experiment every setting starts from."""
    base_label: Annotated[str, Field(min_length=1, max_length=100)] = "base"
    """How the base controller is called in labels (its preset name, usually)."""
    axes: Annotated[list[Axis], Field(max_length=8)] = []
    """The varied fields (none with a search, which has its own ranges)."""
    mode: Literal["grid", "zip"] = "grid"
    """'grid': every combination of the axes' values; 'zip': the i-th value of every axis
    together (the axes must have equally many values)."""
    baselines: Annotated[list[str], Field(max_length=8)] = []
    """Controller presets run with the base's world and protocol (e.g. 'random'); the first is
    the baseline of every verdict."""
    summary_periods: Annotated[int | None, Field(ge=1, le=100_000)] = None
    """The summary window: the last k periods of each trial (default: the base's
    `summary_periods()`, the last 500,000 steps)."""
    permutations: Annotated[int, Field(ge=1, le=1_000_000)] = STUDY_PERMUTATIONS
    """RANOVA permutations K of each verdict."""
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    """Seed of the RANOVA permutations."""
    search: SearchSpec | None = None
    """Search ranges with an Optuna sampler instead of a grid of axes (`lab.search`)."""

    @model_validator(mode="after")
    def _check(self) -> StudySpec:
        if self.search is None and not self.axes:
            raise ValueError("axes: give at least one axis (or a search)")
        if self.search is not None and self.axes:
            raise ValueError("axes: a search varies its own ranges (search.ranges); give no axes")
        paths = [a.path for a in self.axes]
        if len(set(paths)) != len(paths):
            raise ValueError("axes: a path is given twice")
        if self.mode == "zip" and len({len(a.values) for a in self.axes}) > 1:
            raise ValueError("axes: zipped axes must have equally many values")
        for b in self.baselines:
            if b not in PRESETS:
                raise ValueError(f"baselines: unknown preset {b!r}; known: {', '.join(PRESETS)}")
        if self.summary_periods is not None and self.summary_periods > self.base.n_periods:
            raise ValueError(
                f"summary_periods: must be at most the base's {self.base.n_periods} periods"
            )
        return self

    def window(self) -> int:
        """The summary window in periods."""
        return self.summary_periods or self.base.summary_periods()


@dataclass(frozen=True)
class Setting:
    """One experiment of a study: a combination of axis values, or a baseline."""

    label: str
    """Unique within the study: 'base T=0.05 lr=0.01' style, or the baseline preset's name."""
    values: Mapping[str, Any]
    """Axis path → value (empty for a baseline)."""
    spec: ExperimentSpec
    baseline: str | None = None
    """The preset name when this is a baseline."""


def short_names(paths: Sequence[str]) -> list[str]:
    """Each path's shortest dotted suffix that no other path ends with: `hunger` alone when it
    is the only one, `feelings.hunger` and `hormone.hunger` beside each other."""
    out = []
    for path in paths:
        parts = path.split(".")
        others = [q for q in paths if q != path]
        for k in range(1, len(parts) + 1):
            suffix = ".".join(parts[-k:])
            if not any(q == suffix or q.endswith("." + suffix) for q in others):
                break
        out.append(suffix)
    return out


MAX_LABEL: Final = 100
"""Longest setting label: the name its results file and experiment carry
(`ResultsDocument.controller`, the API's experiment name) holds at most this many characters."""


def bounded_label(label: str) -> str:
    """`label`, or if it is longer than `MAX_LABEL` its start and a digest of the whole, so
    that distinct long labels stay distinct and every results file reads back."""
    if len(label) <= MAX_LABEL:
        return label
    digest = hashlib.sha1(label.encode()).hexdigest()[:8]
    return f"{label[: MAX_LABEL - 10]}… {digest}"


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """data[a][b][c] = value for path 'a.b.c'; every key must exist already (the dump of a spec
    has every field), else StudyError naming the missing part."""
    keys = path.split(".")
    node: Any = data
    for depth, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            where = ".".join(keys[:depth]) or "the experiment spec"
            known = ", ".join(sorted(node)) if isinstance(node, dict) else "none (not an object)"
            raise StudyError(f"axis {path}: {where} has no field {key!r} (fields: {known})")
        if depth == len(keys) - 1:
            node[key] = value
        else:
            node = node[key]


def _combinations(study: StudySpec) -> list[tuple[Any, ...]]:
    if study.search is not None:  # its settings come one by one from the sampler
        return []
    values = [a.values for a in study.axes]
    if study.mode == "zip":
        return list(zip(*values, strict=True))
    return list(itertools.product(*values))


def value_text(v: Any) -> str:
    """An axis value as labels show it (floats to 4 significant digits)."""
    if isinstance(v, float):
        return f"{v:.4g}"
    return v if isinstance(v, str) else json.dumps(v)


def settings_of(
    study: StudySpec, combos: Sequence[Mapping[str, Any]], label: str | None = None
) -> list[Setting]:
    """One setting per mapping path → value (a search's suggestions), validated from scratch;
    labelled `label` (default the base label) and the values."""
    base = study.base.model_dump(mode="json")
    out = []
    for values in combos:
        data = json.loads(json.dumps(base))
        for path, value in values.items():
            _set_path(data, path, value)
        try:
            spec = ExperimentSpec.model_validate(data)
        except ValidationError as exc:
            raise StudyError(
                f"search: {json.dumps(dict(values))} refused ({validation_message(exc)})"
            ) from None
        names = short_names(list(values))
        text = [f"{n}={value_text(v)}" for n, v in zip(names, values.values(), strict=True)]
        name = bounded_label(" ".join([label or study.base_label, *text]))
        out.append(Setting(name, dict(values), spec))
    return out


def settings(study: StudySpec) -> list[Setting]:
    """Every experiment of the study, axes' settings first (in grid or zip order), then the
    baselines; each spec validated from scratch. A bad path or a value its field refuses is a
    StudyError naming the axis and the value."""
    combos = _combinations(study)
    if len(combos) + len(study.baselines) > MAX_SETTINGS:
        raise StudyError(
            f"axes: {len(combos)} settings and {len(study.baselines)} baselines exceed "
            f"{MAX_SETTINGS} experiments"
        )
    base = study.base.model_dump(mode="json")
    for axis in study.axes:  # a bad path is reported once, whatever its values
        _set_path(json.loads(json.dumps(base)), axis.path, axis.values[0])
    shorts = short_names([a.path for a in study.axes])
    out: list[Setting] = []
    for combo in combos:
        data = json.loads(json.dumps(base))
        for axis, value in zip(study.axes, combo, strict=True):
            _set_path(data, axis.path, value)
        try:
            spec = ExperimentSpec.model_validate(data)
        except ValidationError as exc:
            path, value = _culprit(study, base, combo)
            raise StudyError(
                f"axis {path}: value {json.dumps(value)} refused ({validation_message(exc)})"
            ) from None
        label = bounded_label(
            " ".join(
                [study.base_label]
                + [f"{s}={value_text(v)}" for s, v in zip(shorts, combo, strict=True)]
            )
        )
        values = {a.path: v for a, v in zip(study.axes, combo, strict=True)}
        out.append(Setting(label=label, values=values, spec=spec))
    for name in study.baselines:
        spec = study.base.model_copy(update={"controller": PRESETS[name].spec})
        out.append(Setting(name, {}, ExperimentSpec.model_validate(spec.model_dump()), name))
    labels = [s.label for s in out]
    if len(set(labels)) != len(labels):
        raise StudyError("axes: two settings have the same values (a value is given twice)")
    return out


def member_preset(study: StudySpec, member: Setting) -> str | None:
    """The controller preset an experiment of the study runs, as the service stores it: a
    baseline's preset; else the preset the study started from (its `base_label` names a preset
    whose spec is the base's controller) when the member keeps that controller unchanged (an
    axis or search range over the world or the protocol); None for any other controller."""
    if member.baseline is not None:
        return member.baseline
    preset = PRESETS.get(study.base_label)
    if preset is None or preset.spec != study.base.controller:
        return None
    return study.base_label if member.spec.controller == study.base.controller else None


def _culprit(study: StudySpec, base: dict[str, Any], combo: tuple[Any, ...]) -> tuple[str, Any]:
    """The first axis whose value alone makes the base invalid (else the last axis: the values
    are refused only together)."""
    for axis, value in zip(study.axes, combo, strict=True):
        data = json.loads(json.dumps(base))
        _set_path(data, axis.path, value)
        try:
            ExperimentSpec.model_validate(data)
        except ValidationError:
            return axis.path, value
    return study.axes[-1].path, combo[-1]


# --- the per-setting table ----------------------------------------------------------------------

Curves = Mapping[str, np.ndarray]
"""Indicator → trials × periods matrix of one setting's complete trials."""


def _cell(values: np.ndarray, window: int) -> dict[str, Any]:
    """Mean ± 95 % CI over trials of each trial's mean over the last `window` periods."""
    n, window = values.shape[0], min(window, values.shape[1])
    if n == 0:
        return {"mean": None, "ci95": None, "n": 0}
    if n == 1:
        return {"mean": float(values[0, -window:].mean()), "ci95": None, "n": 1}
    s = summary(values, window)
    return {"mean": s["mean"], "ci95": s["ci95"] if math.isfinite(s["ci95"]) else None, "n": n}


def verdicts(
    curves: Curves, baseline: Curves, indicators: Sequence[str], permutations: int, seed: int
) -> dict[str, str | None]:
    """Per indicator, the paper's verdict (RANOVA + §5.3 rule) of `curves` against `baseline`,
    over whole curves as `alec compare` tests them; None when one side has fewer than two
    trials."""
    out: dict[str, str | None] = {}
    for name in indicators:
        a, b = curves.get(name), baseline.get(name)
        if a is None or b is None or a.shape[0] < 2 or b.shape[0] < 2:
            out[name] = None
            continue
        try:
            out[name] = ranova(a, b, permutations=permutations, seed=seed).verdict
        except ValueError:  # e.g. different period counts (an axis varied `steps`)
            out[name] = None
    return out


def table(
    study: StudySpec, members: Sequence[Setting], curves: Sequence[Curves | None]
) -> list[dict[str, Any]]:
    """One row per setting (and baseline): its label, axis values, each indicator's cell and
    verdict against the first baseline. `curves[i]` belongs to `members[i]`; None (not run yet)
    gives empty cells."""
    window = study.window()
    base_index = next((i for i, m in enumerate(members) if m.baseline is not None), None)
    base_curves = curves[base_index] if base_index is not None else None
    rows: list[dict[str, Any]] = []
    for i, (member, c) in enumerate(zip(members, curves, strict=True)):
        names = [n for n in INDICATORS if c is not None and n in c]
        row: dict[str, Any] = {
            "label": member.label,
            "values": dict(member.values),
            "baseline": member.baseline,
            "indicators": {n: _cell(c[n], window) for n in names} if c is not None else {},
            "verdicts": {},
        }
        if c is not None and base_curves is not None and i != base_index:
            row["verdicts"] = verdicts(c, base_curves, names, study.permutations, study.seed)
        rows.append(row)
    return rows


# --- running a study on this machine, and its files -----------------------------------------------

STUDY_FORMAT: Final = "alec-study/1"
"""The `format` of a study document (`alec sweep --out`)."""
CHUNK_TRIALS: Final = 10
"""Trials per task of the local process pool: small enough to keep every core busy."""


def _run_chunk(spec_json: dict[str, Any], lo: int, hi: int) -> tuple[int, list[Any], float]:
    """Trials lo..hi-1 of one experiment (in a worker process)."""
    from lab.results import run_experiment

    exp = ExperimentSpec.model_validate(spec_json)
    logs, _, sps = run_experiment(exp, indices=list(range(lo, hi)), batch_size=hi - lo)
    return lo, logs, sps


def run_local(
    members: Sequence[Setting], jobs: int = 1, on_trials: Callable[[int], None] | None = None
) -> list[dict[str, Any]]:
    """Run every experiment of a study here (`jobs` processes; in this process for 1) and return
    their results documents (the `alec run --out` format), named by their labels. A trial's
    results depend only on its spec and index, so chunking changes no number.

    `on_trials(n)` is called as n trial-periods finish (per period in-process, per chunk in a
    pool)."""
    from lab.results import ResultsDocument, TrialLog, run_experiment

    if jobs <= 1:
        docs = []
        for m in members:
            logs, _, sps = run_experiment(m.spec, on_period=on_trials)
            docs.append(ResultsDocument.from_run(m.spec, logs, sps, m.label).dump())
        return docs
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    parts: list[dict[int, list[TrialLog]]] = [{} for _ in members]
    rates: list[list[float]] = [[] for _ in members]
    # spawn: torch and numba's threads do not survive fork cleanly.
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = {
            pool.submit(
                _run_chunk,
                m.spec.model_dump(mode="json"),
                lo,
                min(lo + CHUNK_TRIALS, m.spec.trials),
            ): i
            for i, m in enumerate(members)
            for lo in range(0, m.spec.trials, CHUNK_TRIALS)
        }
        for fut in as_completed(futures):
            i = futures[fut]
            lo, logs, sps = fut.result()
            parts[i][lo] = logs
            rates[i].append(sps)
            if on_trials is not None:
                on_trials(len(logs) * members[i].spec.n_periods)
    docs = []
    for m, part, chunk_rates in zip(members, parts, rates, strict=True):
        merged = [t for lo in sorted(part) for t in part[lo]]
        docs.append(
            ResultsDocument.from_run(m.spec, merged, float(sum(chunk_rates)), m.label).dump()
        )
    return docs


def curves_of(doc: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """A results document's trials × periods matrix per indicator it records."""
    trials = doc["trials"]
    first = trials[0]["periods"][0]
    return {
        n: np.array([[p[n] for p in t["periods"]] for t in trials], dtype=np.float64)
        for n in INDICATORS
        if n in first
    }


def _slug(text: str) -> str:
    keep = "".join(c if c.isalnum() or c in ".-" else "-" for c in text)
    return "-".join(p for p in keep.split("-") if p)[:80] or "setting"


def write_study(
    out: Path,
    study: StudySpec,
    members: Sequence[Setting],
    docs: Sequence[Mapping[str, Any]],
    search: Mapping[str, Any] | None = None,
    compress: bool = False,
) -> dict[str, Any]:
    """Write the study document to `out` and every experiment's results file (the `alec run
    --out` format, so `alec report` and `alec compare` read each) into the directory beside it
    named after it (`study.json` → `study/`); `compress`: as `.json.gz` (byte-identical for the
    same results). Returns the study document, which lists the files relative to its own
    directory; `alec report study.json` reads them all."""
    folder = out.with_suffix("") if out.suffix else out.with_name(out.name + ".d")
    folder.mkdir(parents=True, exist_ok=True)
    rows = table(study, members, [curves_of(d) for d in docs])
    entries = []
    for i, (m, doc, row) in enumerate(zip(members, docs, rows, strict=True)):
        path = folder / f"{i:03d}-{_slug(m.label)}.json"
        text = json.dumps(doc, allow_nan=False)
        if compress:
            path = path.with_name(path.name + ".gz")
            path.write_bytes(gzip.compress(text.encode(), mtime=0))
        else:
            path.write_text(text, encoding="utf-8")
        entries.append({**row, "results": str(path.relative_to(out.parent))})
    document = {
        "format": STUDY_FORMAT,
        "study": study.model_dump(mode="json"),
        "summary_periods": study.window(),
        "settings": entries,
    }
    if search is not None:
        document["search"] = dict(search)
    out.write_text(json.dumps(document, allow_nan=False, indent=1), encoding="utf-8")
    return document


def results_paths(path: Path, doc: Any) -> list[Path] | None:
    """The results files a study document lists (relative to its directory), or None when
    `doc` (decoded JSON) is not a study document."""
    if not isinstance(doc, dict) or doc.get("format") != STUDY_FORMAT:
        return None
    settings_ = doc.get("settings")
    if not isinstance(settings_, list) or not all(
        isinstance(s, dict) and isinstance(s.get("results"), str) for s in settings_
    ):
        raise StudyError(f"{path}: a study document needs 'settings' with a 'results' file each")
    return [path.parent / s["results"] for s in settings_]
