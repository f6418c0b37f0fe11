"""Run a whole experiment headless and build its results document (the `alec run --json` format).

{"controller": ..., "seed": ..., "steps": ..., "period": ..., "summary_periods": ...,
 "spec": {...}, "trials": [{"index": i, "seed": s, "end_state": ..., "triggers": ...,
 "periods": [{"period": p, "energy": ..., ...}]}],
 "summary": {"energy": {"mean": ..., "ci95": ..., "n": ...}, ...},
 "end_states": {"moving": n, "bumping": n, "stationary": n}, "trial_steps_per_s": ...}
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lab.indicators import STORED_INDICATORS
from lab.runner import Batch, PeriodRecord
from lab.spec import ExperimentSpec, trial_seed
from lab.stats import summary as stats_summary


@dataclass
class TrialLog:
    """What a run keeps of one trial."""

    index: int
    periods: list[dict[str, float]] = field(default_factory=list)
    triggers: int = 0
    rules: list[dict[str, Any]] | None = None


def end_state(last: Mapping[str, float], exp: ExperimentSpec) -> str:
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


def document(exp: ExperimentSpec, logs: list[TrialLog], sps: float, name: str) -> dict[str, Any]:
    ends = {"moving": 0, "bumping": 0, "stationary": 0}
    trials = []
    for t in logs:
        state = end_state(t.periods[-1], exp) if len(t.periods) == exp.n_periods else None
        if state:
            ends[state] += 1
        row: dict[str, Any] = {
            "index": t.index,
            "seed": trial_seed(exp.seed, t.index),
            "end_state": state,
            "triggers": t.triggers,
            "trigger_rate_per_1000": 1000.0 * t.triggers / max(1, len(t.periods) * exp.period),
            "periods": [{"period": p, **v} for p, v in enumerate(t.periods)],
        }
        if t.rules is not None:
            row["rules"] = len(t.rules)
        trials.append(row)
    return {
        "controller": name,
        "seed": exp.seed,
        "steps": exp.steps,
        "period": exp.period,
        "summary_periods": exp.summary_periods(),
        "spec": exp.model_dump(mode="json"),
        "trials": trials,
        "summary": summarise(exp, logs),
        "end_states": ends,
        "trial_steps_per_s": sps,
    }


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
