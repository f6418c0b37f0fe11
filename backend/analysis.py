"""Server-side aggregates over the stored period results: learning curves (mean, n, 95 % CI per
period), table summaries and comparisons. The statistics are `lab.stats`'; this module only
shapes the stored rows into its trials × periods matrices (and handles running experiments,
whose later periods not every trial has reached yet)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lab import stats as lab_stats
from lab.indicators import INDICATORS
from lab.stats import Z95


@dataclass(frozen=True)
class Matrices:
    """Indicator -> trials × periods array (NaN where a trial has no result yet)."""

    indicators: tuple[str, ...]
    values: dict[str, np.ndarray]
    present: np.ndarray  # trials × periods, bool


def matrices(
    rows: Sequence[tuple[int, int, Mapping[str, float]]], trials: int, periods: int
) -> Matrices:
    """Build the arrays from the store's raw (trial, period, indicators) rows."""
    present = np.zeros((trials, periods), dtype=bool)
    if not rows:
        return Matrices(
            INDICATORS, {k: np.full((trials, periods), np.nan) for k in INDICATORS}, present
        )
    ti = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
    pi = np.fromiter((r[1] for r in rows), dtype=np.int64, count=len(rows))
    dicts = [r[2] for r in rows]
    keys = set().union(*(d.keys() for d in dicts[:: max(1, len(dicts) // 64)]), dicts[-1].keys())
    names = tuple(k for k in INDICATORS if k in keys) + tuple(
        sorted(k for k in keys if k not in INDICATORS)
    )
    present[ti, pi] = True
    values: dict[str, np.ndarray] = {}
    for name in names:
        col = np.fromiter(
            (float(d.get(name, np.nan)) for d in dicts), dtype=np.float64, count=len(dicts)
        )
        m = np.full((trials, periods), np.nan)
        m[ti, pi] = col
        values[name] = m
    return Matrices(names, values, present)


def _partial_stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`lab.stats.curve_stats`'s definition (mean, n, z·s/√n) column by column over the non-NaN
    entries, for periods that not every trial has reached yet (NaN CI with n < 2)."""
    ok = ~np.isnan(values)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(ok, values, 0.0).sum(axis=0) / n
        var = (np.where(ok, values - mean, 0.0) ** 2).sum(axis=0) / (n - 1)
        ci = np.where(n >= 2, Z95 * np.sqrt(var / n), np.nan)
    return mean, n, ci


def curve_stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per period (column): mean, n and 95 % CI half-width across trials (rows). Periods every
    trial has go through `lab.stats.curve_stats`; the others through `_partial_stats`."""
    mean, n, ci = _partial_stats(values)
    full = ~np.isnan(values).any(axis=0)
    if values.shape[0] >= 2 and full.any():
        stats = lab_stats.curve_stats(values[:, full])
        mean[full], ci[full], n[full] = stats.mean, stats.ci95, stats.n
    return mean, n, ci


def as_list(a: np.ndarray) -> list[float | None]:
    """JSON-safe floats (NaN → null)."""
    return [None if not np.isfinite(x) else float(x) for x in a.tolist()]


def curves(m: Matrices, with_trials: bool) -> dict[str, Any]:
    """The body of GET /curves (without the experiment header)."""
    periods = np.flatnonzero(m.present.any(axis=0))
    out: dict[str, Any] = {"periods": periods.tolist(), "indicators": {}, "trials": None}
    for name in m.indicators:
        mean, n, ci = curve_stats(m.values[name][:, periods])
        out["indicators"][name] = {"mean": as_list(mean), "n": n.tolist(), "ci95": as_list(ci)}
    if with_trials:
        out["trials"] = {
            name: [as_list(row) for row in m.values[name][:, periods]] for name in m.indicators
        }
    return out


def complete_trials(m: Matrices, name: str, last_periods: int | None = None) -> np.ndarray:
    """The rows of `name` for trials that have every period (or the last `last_periods`)."""
    total = m.present.shape[1]
    cols = slice(0 if last_periods is None else total - last_periods, total)
    window = m.values[name][:, cols]
    return np.asarray(window[np.isfinite(window).all(axis=1)])


def experiment_curves(
    rows: Sequence[tuple[int, int, Mapping[str, float]]], trials: int, periods: int
) -> dict[str, np.ndarray]:
    """A finished experiment's trials × periods matrix per indicator, complete trials only
    (what `lab.study` tabulates and a search scores)."""
    m = matrices(rows, trials, periods)
    return {n: complete_trials(m, n) for n in m.indicators if n in INDICATORS}


def summary(m: Matrices, last_periods: int) -> dict[str, Any]:
    """Per indicator, `lab.stats.summary` over the trials that have the last `last_periods`
    periods (mean ± 95 % CI of the per-trial means), plus the sd across trials."""
    out: dict[str, Any] = {}
    for name in m.indicators:
        values = complete_trials(m, name, last_periods)
        n = values.shape[0]
        per_trial = values.mean(axis=1) if n else np.zeros(0)
        cell: dict[str, Any] = {"mean": None, "sd": None, "n": n, "ci95": None}
        if n == 1:
            cell["mean"] = float(per_trial[0])
        elif n >= 2:
            s = lab_stats.summary(values, last_periods)
            cell.update(mean=s["mean"], ci95=s["ci95"], sd=float(per_trial.std(ddof=1)))
        out[name] = {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in cell.items()
        }
    return out


# --- can two experiments be tested together? -----------------------------------------------------

MIN_COMPARE_TRIALS = 2
"""RANOVA needs at least two complete trials per side (a CI, a within-group variance)."""


@dataclass(frozen=True)
class Comparability:
    """Why two experiments cannot be tested together (`problems`), and how they differ where
    they can (`warnings`): both in words, for the compare page to show before any test runs."""

    problems: tuple[str, ...]
    warnings: tuple[str, ...]

    @property
    def testable(self) -> bool:
        return not self.problems

    def message(self, labels: tuple[str, str]) -> str:
        """The one-line reason, as the 422 of POST /api/compare says it."""
        why = "; ".join((*self.problems, *self.warnings))
        return f"{labels[0]} and {labels[1]} cannot be tested together: {why}"


def _world_name(spec: dict[str, Any]) -> str:
    world = spec.get("world")
    return str(world.get("name", "?")) if isinstance(world, dict) else "default"


def _world_difference(a: dict[str, Any], b: dict[str, Any], labels: tuple[str, str]) -> str | None:
    wa, wb = a.get("world"), b.get("world")
    if wa == wb:
        return None
    na, nb = _world_name(a), _world_name(b)
    if na != nb:
        return f"different worlds: {labels[0]} ran in '{na}', {labels[1]} in '{nb}'"
    fields = sorted(
        k for k in set(wa or {}) | set(wb or {}) if (wa or {}).get(k) != (wb or {}).get(k)
    )
    shown = ", ".join(fields[:4]) + (" …" if len(fields) > 4 else "")
    return f"different worlds: both are called '{na}' but differ in {shown}"


def comparability(
    a: dict[str, Any], b: dict[str, Any], complete: tuple[int, int], labels: tuple[str, str]
) -> Comparability:
    """Compare two stored experiment specs (their JSON) and complete-trial counts. Different
    trial lengths or periods make the controller × period layouts incompatible (a problem);
    a different world, trial count or summary window still allows the tests, but a difference
    found may not be the controllers' (a warning)."""
    la, lb = labels
    problems: list[str] = []
    warnings: list[str] = []
    if a["steps"] != b["steps"]:
        problems.append(
            f"different trial lengths: {la} has {a['steps']:,} steps per trial, {lb} {b['steps']:,}"
        )
    if a["period"] != b["period"]:
        problems.append(
            f"different periods: {la} records every {a['period']:,} steps "
            f"({a['steps'] // a['period']} periods), {lb} every {b['period']:,} "
            f"({b['steps'] // b['period']} periods)"
        )
    for label, n in zip(labels, complete, strict=True):
        if n < MIN_COMPARE_TRIALS:
            problems.append(
                f"{label} has {n} complete trial{'' if n == 1 else 's'}; the tests need "
                f"at least {MIN_COMPARE_TRIALS} per side"
            )
    world = _world_difference(a, b, labels)
    if world:
        warnings.append(f"{world}, so a difference may come from the world, not the controller")
    if a.get("trials") != b.get("trials"):
        warnings.append(
            f"different trial counts: {la} has {a.get('trials')}, {lb} {b.get('trials')}"
        )
    if a.get("summary_steps") != b.get("summary_steps"):
        warnings.append(
            f"different summary windows: {la} summarises the last {a.get('summary_steps'):,} "
            f"steps, {lb} the last {b.get('summary_steps'):,}"
        )
    return Comparability(tuple(problems), tuple(warnings))
