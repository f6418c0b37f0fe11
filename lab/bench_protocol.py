"""`alec bench --protocol`: how long the paper's protocol would take on this machine.

The protocol is `make reproduce REPRO_TRIALS=100`: every controller of
`lab.reproduce.reproduction_controllers()` × 100 trials × 3,000,000 steps in the reproduction
world (`lab.reproduce.Plan`'s defaults), in chunks of `PROTOCOL_CHUNK` trials on `PROTOCOL_JOBS`
processes. Running it takes hours, so this measures a slice and extrapolates:

1. Slice. For every controller, one batch of `chunk` trials — the batch `alec reproduce` gives
   a chunk (`lab.reproduce.run_chunk`), of the same experiment spec, so the same seeds — steps
   through `lab.runner.Batch` (the production hot loop) for `lab.bench.WARMUP_STEPS` untimed
   steps, then `slice_steps` timed ones. The rate is CPU time of this single-threaded process:
   the one-core cost, whatever else the shared machine is doing.
2. Late-trial correction. A trial's cost per step changes as it learns (trigger rate, contact
   frequency, rule count), so the slice's first steps need not stand for all 3,000,000.
   The 20-trial reproduction this estimate was first made for cannot calibrate this: its
   results files keep one wall-time throughput per controller, merged over chunks (no per-chunk
   or per-period CPU time), and those were taken beside the slow test suite and two calibration
   studies: no-learning, whose behaviour does not change over a trial, ran 3.2 times slower
   there than in a slice, about as much as ALEC II (2.7). So the correction is
   `LATE_TRIAL_COST`, measured on whole trials (see there), and printed with the estimate.
3. Schedule. Each controller's chunks cost chunk trials × 3,000,000 steps at the corrected
   rate. `lab.reproduce.reproduce` submits every chunk, controllers in order and chunks in
   order, to a process pool, which starts each on the first free process: the wall time is
   that list schedule's makespan (`makespan`), printed beside the lower bound no order of the
   chunks beats, max(total / jobs, longest chunk). Each process is assumed to run at the
   one-core rate measured here; process start-up and writing part files (seconds per chunk of
   minutes) are left out.
"""

from __future__ import annotations

import heapq
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

from lab.bench import WARMUP_STEPS
from lab.reproduce import Plan
from lab.runner import Batch

PROTOCOL_CHUNK: Final = 100
"""Trials per chunk of the 100-trial protocol (the Makefile's REPRO_CHUNK when REPRO_TRIALS=100).
Measured with this benchmark (10,000-step slices, before the late-trial correction): chunks of
20 trials, 7 h 40 min of CPU and 3 h 51 min on 2 processes; of 50, 6 h 11 min and 3 h 05 min; of
100, 4 h 35 min and 2 h 21 min. A batch of 100 runs more trial-steps per CPU second (the per-step
overhead of the lockstep loop is shared by more trials), and 21 chunks of about 13 min still keep
both processes busy to within a few minutes of the lower bound."""
PROTOCOL_JOBS: Final = 2
"""Worker processes, as the Makefile's REPRO_JOBS."""
SLICE_STEPS: Final = 20_000
"""Timed steps of every controller's slice. At chunks of 100 trials the 21 slices take about 2 min
of CPU in all. On this shared machine the estimate varied by about 10 % between runs (2 h 13 min
and 2 h 27 min), single rows by up to a third while the other core ran a benchmark: CPU time does
not count the neighbours' time, but their share of caches and memory still slows the slice."""
LATE_TRIAL_COST: Final = 0.88
"""CPU per trial-step over a whole 3,000,000-step trial ÷ CPU per trial-step in the slice. Measured
once at N = 20 (trials 0–19 of the reproduction's spec, 150,000-step windows through all 3,000,000
steps, against three 20,000-step slices): ALEC II 0.79 (its trigger rate falls from 19 to 15 per
1,000 steps as it learns, and its collisions from 2.9 % to about 1 %), EB 0.96 (its trigger rate
rises from 40 to 60 and ends at 49; more of its robots end against walls). Whole trials are no
dearer than the slice; this is the mean of the two, applied to every controller."""


@dataclass(frozen=True)
class ControllerCost:
    """One controller's share of the protocol."""

    controller: str
    trial_steps_per_s: float
    """Measured in the slice (CPU time of one process)."""
    cpu_s: float
    """CPU seconds of all the controller's chunks, corrected by `LATE_TRIAL_COST`."""
    share: float
    """Of the protocol's total CPU, 0–1."""


@dataclass(frozen=True)
class ProtocolEstimate:
    """The extrapolated protocol: per-controller costs and the wall time on `jobs` processes."""

    controllers: list[ControllerCost]
    trials: int
    steps: int
    chunk: int
    jobs: int
    slice_steps: int
    late_trial_cost: float
    total_cpu_s: float
    lower_bound_s: float
    """max(total / jobs, longest chunk): no schedule of these chunks is faster."""
    wall_s: float
    """The makespan of the chunks in `reproduce`'s order on `jobs` processes."""

    def as_json(self) -> dict[str, Any]:
        return asdict(self)


def protocol_plan(controllers: Sequence[str], chunk: int) -> Plan:
    """The 100-trial protocol's plan (nothing is written: the benchmark only reads its specs)."""
    return Plan(Path(os.devnull), tuple(controllers), chunk=chunk)


def measure_slice(plan: Plan, controller: str, slice_steps: int) -> float:
    """CPU trial-steps/s of one chunk-sized batch of `controller` over `slice_steps` steps."""
    exp = plan.experiment(controller)
    batch = Batch(exp, range(min(plan.chunk, plan.trials)))
    batch.run_steps(0, WARMUP_STEPS)  # numba kernels load from their cache; torch warms up
    started = time.process_time()
    batch.run_steps(WARMUP_STEPS, slice_steps)
    return len(batch.indices) * slice_steps / max(time.process_time() - started, 1e-9)


def makespan(durations: Sequence[float], jobs: int) -> float:
    """When the last task ends if each, in order, starts on the first free of `jobs` workers
    (what a process pool does with tasks submitted in order)."""
    free = [0.0] * jobs
    for d in durations:
        heapq.heappush(free, heapq.heappop(free) + d)
    return max(free)


def estimate(
    plan: Plan,
    rates: Mapping[str, float],
    jobs: int,
    slice_steps: int,
    late: float = LATE_TRIAL_COST,
) -> ProtocolEstimate:
    """The protocol's CPU and wall time from each controller's slice rate (trial-steps/s)."""
    chunks = list(plan.chunks())
    durations = [
        (hi - lo) * plan.steps * late / rates[c] for c in plan.controllers for lo, hi in chunks
    ]
    total = sum(durations)
    per = {c: plan.trials * plan.steps * late / rates[c] for c in plan.controllers}
    return ProtocolEstimate(
        [ControllerCost(c, rates[c], per[c], per[c] / total) for c in plan.controllers],
        plan.trials,
        plan.steps,
        plan.chunk,
        jobs,
        slice_steps,
        late,
        total,
        max(total / jobs, max(durations)),
        makespan(durations, jobs),
    )


def run_protocol_bench(
    controllers: Sequence[str],
    chunk: int = PROTOCOL_CHUNK,
    slice_steps: int = SLICE_STEPS,
    jobs: int = PROTOCOL_JOBS,
    on_rate: Callable[[str, float], None] | None = None,
) -> ProtocolEstimate:
    """Measure every controller's slice, one after the other in this process, and extrapolate.

    `on_rate(controller, rate)` is called as each slice finishes (progress)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    plan = protocol_plan(controllers, chunk)
    rates = {}
    for controller in plan.controllers:
        rates[controller] = measure_slice(plan, controller, slice_steps)
        if on_rate is not None:
            on_rate(controller, rates[controller])
    return estimate(plan, rates, jobs, slice_steps)


def hours_minutes(seconds: float) -> str:
    """`2 h 05 min`, rounded to the minute."""
    h, m = divmod(round(seconds / 60), 60)
    return f"{h} h {m:02d} min"


def report_lines(est: ProtocolEstimate) -> list[str]:
    """The benchmark's printed report; its last line is the estimate."""
    n = len(est.controllers)
    width = max(len("controller"), *(len(c.controller) for c in est.controllers))
    lines = [
        f"protocol: {n} controllers × {est.trials} trials × {est.steps:,} steps, "
        f"chunks of {est.chunk} trials on {est.jobs} processes",
        f"slice: {min(est.chunk, est.trials)} trials × {est.slice_steps:,} steps per controller "
        f"after {WARMUP_STEPS} warm-up steps (CPU time of one process)",
        f"{'controller':<{width}}  {'trial-steps/s':>13}  {'protocol CPU':>12}  {'share':>6}",
    ]
    lines += [
        f"{c.controller:<{width}}  {c.trial_steps_per_s:>13,.0f}  {hours_minutes(c.cpu_s):>12}  "
        f"{100 * c.share:>5.1f}%"
        for c in est.controllers
    ]
    n_chunks = n * len(range(0, est.trials, est.chunk))
    lines += [
        f"total CPU {hours_minutes(est.total_cpu_s)}, late-trial correction "
        f"×{est.late_trial_cost:.2f} included (lab/bench_protocol.py LATE_TRIAL_COST)",
        f"schedule: {n_chunks} chunks in reproduce's order on {est.jobs} processes; lower bound "
        f"max(total / {est.jobs}, longest chunk) {hours_minutes(est.lower_bound_s)}",
        f"paper protocol: {hours_minutes(est.wall_s)} on this machine "
        f"({est.jobs} core{'s' if est.jobs != 1 else ''})",
    ]
    return lines
