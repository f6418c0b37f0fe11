"""`alec bench --protocol`: the schedule, the extrapolation and the report (no timing asserted)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from lab.bench_protocol import (
    PROTOCOL_CHUNK,
    estimate,
    hours_minutes,
    makespan,
    protocol_plan,
    report_lines,
)

ROOT = Path(__file__).resolve().parents[2]


def test_makespan_starts_each_task_in_order_on_the_first_free_worker() -> None:
    # workers: 3 → 3+2 = 5 → 5+4 = 9, and 3 → 3+2 = 5 → 5 + 1 = 6; in longest-first order it
    # would be 8, so this is the pool's order, not LPT's
    assert makespan([3, 3, 2, 2, 4, 1], jobs=2) == 9
    assert makespan([5, 1, 1], jobs=1) == 7
    assert makespan([], jobs=2) == 0


def test_estimate_spreads_chunks_over_the_processes() -> None:
    plan = protocol_plan(["random", "ebii"], chunk=20)
    rates = {"random": 300_000.0, "ebii": 100_000.0}
    est = estimate(plan, rates, jobs=2, slice_steps=1000, late=1.5)
    cpu = {c.controller: c.cpu_s for c in est.controllers}
    assert cpu["random"] == pytest.approx(100 * 3_000_000 * 1.5 / 300_000)
    assert est.total_cpu_s == pytest.approx(sum(cpu.values()))
    assert sum(c.share for c in est.controllers) == pytest.approx(1)
    # 5 chunks of 300 s, then 5 of 900 s: the process that ran 2 of the first runs 3 of these
    assert est.wall_s == pytest.approx(2 * 300 + 3 * 900)
    assert est.lower_bound_s == pytest.approx(est.total_cpu_s / 2)
    assert estimate(plan, rates, jobs=1, slice_steps=1000).wall_s == pytest.approx(
        estimate(plan, rates, jobs=1, slice_steps=1000).total_cpu_s
    )


def test_report_ends_with_the_estimate_line() -> None:
    est = estimate(protocol_plan(["random"], chunk=100), {"random": 60_000.0}, 2, 1000, late=1)
    assert report_lines(est)[-1] == "paper protocol: 1 h 23 min on this machine (2 cores)"
    assert hours_minutes(3599.0) == "1 h 00 min"


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_makefile_chunks_the_100_trial_protocol_as_the_benchmark_does() -> None:
    def chunk(*args: str) -> str:
        show = "--eval=show-chunk: ; @echo $(REPRO_CHUNK)"
        res = subprocess.run(
            ["make", "-s", "--no-print-directory", show, "show-chunk", *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        )
        return res.stdout.strip()

    assert chunk() == str(PROTOCOL_CHUNK)  # the default is the paper's 100 trials
    assert chunk("REPRO_TRIALS=100") == str(PROTOCOL_CHUNK)
    assert chunk("REPRO_TRIALS=20") == "20"  # a smaller run keeps chunks of 20
