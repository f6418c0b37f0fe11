"""Issue 16's throughput targets, checked against one `alec bench --targets` run.

The absolute targets hold on a quiet machine of this kind; machines of this kind differ by up to
2× in speed, so each also holds as a ratio measured in the same run (against the naive reference
and the batched N = 1 of the same controller), which travels between machines.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

CONTROLLERS: Final = ("random", "ebii", "alec-ii")
"""The controllers `alec bench --targets` measures, in its order."""

ABSOLUTE: Final = {"alec-ii": 500_000.0, "ebii": 600_000.0, "random": 900_000.0}
"""Trial-steps/s on one core at N = 100, end to end (issue 16 target 1)."""
VS_NAIVE: Final = {"alec-ii": 80.0, "ebii": 100.0, "random": 150.0}
"""Batched N = 100 over the naive reference of the same run."""
VS_N1: Final = 8.0
"""Batched N = 100 over batched N = 1 of the same controller: batching works."""
LEARNING_SHARE: Final = 0.5
"""ALEC II at N = 100 over Random at N = 100: learning costs little."""
RSS_LIMIT_MB: Final = 2048.0
"""Peak RSS of the ALEC II process once it has run N = 1,000."""


@dataclass(frozen=True)
class Target:
    name: str
    measured: float
    bound: float
    unit: str

    @property
    def met(self) -> bool:
        """A lower bound, except for memory (an upper bound)."""
        return self.measured < self.bound if self.unit == "MB" else self.measured >= self.bound


def _rate(rows: Sequence[Mapping[str, Any]], mode: str, trials: int) -> float:
    return next(
        float(r["trial_steps_per_s"])
        for r in rows
        if r["mode"] == mode and int(r["trials"]) == trials
    )


def targets(results: Mapping[str, Sequence[Mapping[str, Any]]]) -> list[Target]:
    """Every target, from `lab.bench.run_bench`'s rows of each of `CONTROLLERS`."""
    out = []
    for c in CONTROLLERS:
        rows = results[c]
        n100 = _rate(rows, "batched", 100)
        out.append(Target(f"{c} at N = 100", n100, ABSOLUTE[c], "trial-steps/s"))
        out.append(Target(f"{c} × naive", n100 / _rate(rows, "naive", 1), VS_NAIVE[c], "×"))
        out.append(Target(f"{c} × batched N = 1", n100 / _rate(rows, "batched", 1), VS_N1, "×"))
    share = _rate(results["alec-ii"], "batched", 100) / _rate(results["random"], "batched", 100)
    out.append(Target("alec-ii ÷ random at N = 100", share, LEARNING_SHARE, "×"))
    rss = max(float(r["peak_rss_mb"]) for r in results["alec-ii"] if int(r["trials"]) == 1000)
    out.append(Target("alec-ii peak RSS at N = 1,000", rss, RSS_LIMIT_MB, "MB"))
    return out
