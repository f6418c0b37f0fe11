"""Re-simulate the trials of a results file and compare every period with what the file says.

    doc = ResultsDocument.read("results/…/ebii.json.gz", level="spec")  # ResultsFormatError
    plan = verification_plan(doc)
    for trial, period, mismatch in verify_trials(plan):                   # one per trial × period
        ...
    mismatch.describe()   # "trial 3, period 5, energy: the file has 0.61, re-simulated 0.62"

Trials are deterministic (same spec + seed → the same indicators bit for bit), so a trial whose
every period equals the file's is *verified*; the first period and indicator that differ make
it a *mismatch*. `alec verify FILE` and the service's re-simulation of imported trials both use
`compare_period`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from lab.indicators import INDICATORS, STORED_INDICATORS
from lab.results import ResultsDocument
from lab.runner import run_batch
from lab.spec import ExperimentSpec

COMPARED = (*INDICATORS, *(n for n in STORED_INDICATORS if n not in INDICATORS))
"""The per-period indicators compared (those the file has; `reinforcement` may be absent)."""


class VerifyError(ValueError):
    """The results file cannot be re-simulated; the message names the problem."""


@dataclass(frozen=True)
class Mismatch:
    """The first difference found in one trial."""

    trial: int
    period: int
    field: str
    imported: float | None
    """What the file has (None: the file has no such period)."""
    recomputed: float | None

    def describe(self) -> str:
        had = "nothing" if self.imported is None else repr(self.imported)
        got = "nothing" if self.recomputed is None else repr(self.recomputed)
        return (
            f"trial {self.trial}, period {self.period}, {self.field}: the file has {had}, "
            f"re-simulated {got}"
        )


@dataclass(frozen=True)
class Plan:
    """What to re-simulate: the spec and, per trial index, the file's periods."""

    exp: ExperimentSpec
    periods: Mapping[int, Sequence[Mapping[str, Any]]]

    @property
    def total_periods(self) -> int:
        return len(self.periods) * self.exp.n_periods


def compare_period(
    trial: int, period: int, imported: Mapping[str, Any] | None, recomputed: Mapping[str, float]
) -> Mismatch | None:
    """The first indicator (COMPARED order) whose value differs bit for bit, else None."""
    if imported is None:
        return Mismatch(trial, period, "period", None, None)
    for name in COMPARED:
        if name not in imported or name not in recomputed:
            continue
        had, got = imported[name], float(recomputed[name])
        if not isinstance(had, int | float) or isinstance(had, bool):
            return Mismatch(trial, period, name, None, got)
        if float(had) != got and not (math.isnan(float(had)) and math.isnan(got)):
            return Mismatch(trial, period, name, float(had), got)
    return None


def verification_plan(doc: ResultsDocument) -> Plan:
    """What to re-simulate of a results document read at level "spec" (a valid spec; trials
    of it with their derived seeds and every period)."""
    if doc.spec is None or not doc.trials:
        raise VerifyError("spec: missing" if doc.spec is None else "trials: missing or empty")
    return Plan(doc.spec, {t.index: [p.values() for p in t.periods] for t in doc.trials})


def verify_trials(plan: Plan, batch_size: int = 20) -> Iterator[tuple[int, int, Mismatch | None]]:
    """Re-simulate every trial of the plan, batch by batch; yields (trial, period, the
    mismatch of that period or None) as each period finishes."""
    indices = sorted(plan.periods)
    for lo in range(0, len(indices), batch_size):
        part = indices[lo : lo + batch_size]
        for event in run_batch(plan.exp, part, checkpoint_every=0):
            for rec in event.records:
                rows = plan.periods[rec.trial]
                had = rows[rec.period] if rec.period < len(rows) else None
                yield rec.trial, rec.period, compare_period(rec.trial, rec.period, had, rec.values)
