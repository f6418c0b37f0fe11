"""`alec reproduce`: every controller of the paper's Tables 3–5 in a frozen world (by default
`sim.spec.DEFAULT_WORLD`), resumable, in parallel processes, one compact results file per
controller.

Layout under the output directory:

    <controller>.json.gz          the finished results document (`alec run --out` format, gzip)
    parts/<controller>/<lo>-<hi>.json.gz
                                  trials lo..hi-1, written as each chunk finishes

A chunk or controller whose file exists with the same experiment spec is skipped, so an
interrupted run continues where it stopped; a file made with another spec is an error, never
silently mixed in. Trial i's results depend on (seed, i) only (lab/spec.py::trial_seed), so the
chunking and the number of processes do not change a single number.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Final

from pydantic import ValidationError

from agent.presets import get_preset
from lab.paper import TABLES
from lab.results import ResultsDocument, ResultsFormatError, run_experiment
from lab.spec import ExperimentSpec
from sim.spec import DEFAULT_WORLD, world_preset

REPRODUCTION_WORLD: Final = DEFAULT_WORLD
"""The frozen world `make reproduce` uses (docs/calibration.md §6). The first reproduction, in
`gadanho2003`, is kept as committed results (results/gadanho2003-20x3000000)."""
RESULTS_SUFFIX: Final = ".json.gz"


class ReproductionError(ValueError):
    """Existing output that does not belong to the requested reproduction."""


EXTRA_CONTROLLERS: Final = ("alec-i-two-criteria",)
"""Presets that are in no table but in a comparison the paper reports (footnote 2's CLARION
variant against ALEC I, `lab.claims.COMPARISONS`); reproduced after the tables' rows."""


def paper_controllers() -> list[str]:
    """The presets of every row of Tables 3, 4 and 5, in the paper's order, each once."""
    names: list[str] = []
    for table in TABLES:
        names += [row.preset for row in table.rows if row.preset not in names]
    return names


def reproduction_controllers() -> list[str]:
    """What `alec reproduce` runs by default: the tables' rows, then `EXTRA_CONTROLLERS`."""
    return [*paper_controllers(), *EXTRA_CONTROLLERS]


@dataclass(frozen=True)
class Plan:
    """What to reproduce: the protocol (paper's by default) and where the files go."""

    out: Path
    controllers: tuple[str, ...]
    trials: int = 100
    steps: int = 3_000_000
    period: int = 50_000
    seed: int = 2003
    chunk: int = 20
    world: str = REPRODUCTION_WORLD

    def experiment(self, controller: str) -> ExperimentSpec:
        return ExperimentSpec(
            controller=get_preset(controller),
            world=world_preset(self.world),
            trials=self.trials,
            steps=self.steps,
            period=self.period,
            seed=self.seed,
        )

    def chunks(self) -> Iterator[tuple[int, int]]:
        for lo in range(0, self.trials, self.chunk):
            yield lo, min(lo + self.chunk, self.trials)

    def final_path(self, controller: str) -> Path:
        return self.out / f"{controller}{RESULTS_SUFFIX}"

    def part_path(self, controller: str, lo: int, hi: int) -> Path:
        return self.out / "parts" / controller / f"{lo}-{hi}{RESULTS_SUFFIX}"


# --- files ---------------------------------------------------------------------------------------


def _done(path: Path, exp: ExperimentSpec) -> bool:
    """True if `path` holds results of `exp`; ReproductionError if it holds another spec's."""
    if not path.exists():
        return False
    try:
        doc = ResultsDocument.read(path, level="spec")
    except ResultsFormatError as exc:
        raise ReproductionError(f"{path}: unreadable ({exc}); remove it to re-run") from exc
    # Compared as specs, not as JSON: a file written before a field with a neutral default was
    # added (e.g. QNetSpec.weight_decay 0, bit for bit the older nets) still holds `exp`'s results.
    try:
        same = ExperimentSpec.model_validate(doc.spec_json) == exp
    except ValidationError as exc:
        raise ReproductionError(f"{path}: its spec is no longer valid ({exc}); remove it") from exc
    if not same:
        raise ReproductionError(
            f"{path}: made with a different experiment spec; remove it or choose another --out"
        )
    return True


# --- running -------------------------------------------------------------------------------------


def run_chunk(plan: Plan, controller: str, lo: int, hi: int) -> tuple[str, int, int, float]:
    """Run trials lo..hi-1 of one controller and write their part file (in a worker process)."""
    exp = plan.experiment(controller)
    started = time.process_time()
    logs, _, sps = run_experiment(exp, indices=list(range(lo, hi)), batch_size=hi - lo)
    ResultsDocument.from_run(exp, logs, sps, controller).write(plan.part_path(controller, lo, hi))
    return controller, lo, hi, time.process_time() - started


def merge(plan: Plan, controller: str) -> Path:
    """Join a controller's part files into its results file (rule counts carried over)."""
    exp = plan.experiment(controller)
    parts = [
        ResultsDocument.read(plan.part_path(controller, lo, hi), level="spec")
        for lo, hi in plan.chunks()
    ]
    logs = [log for part in parts for log in part.logs()]
    steps = sum(exp.steps * len(p.trials) for p in parts)
    seconds = sum(exp.steps * len(p.trials) / (p.trial_steps_per_s or 1.0) for p in parts)
    doc = ResultsDocument.from_run(exp, logs, steps / seconds, controller)
    rules = {t.index: t.rules for p in parts for t in p.trials if t.rules is not None}
    for trial in doc.trials:
        trial.rules = rules.get(trial.index)
    path = plan.final_path(controller)
    doc.write(path)
    return path


def pending(plan: Plan) -> list[tuple[str, int, int]]:
    """The chunks still to run, controllers in order. Raises ReproductionError on foreign files."""
    todo = []
    for controller in plan.controllers:
        exp = plan.experiment(controller)
        if _done(plan.final_path(controller), exp):
            continue
        todo += [
            (controller, lo, hi)
            for lo, hi in plan.chunks()
            if not _done(plan.part_path(controller, lo, hi), exp)
        ]
    return todo


def reproduce(plan: Plan, jobs: int = 1, echo: Callable[[str], None] = print) -> list[Path]:
    """Run what is missing with `jobs` processes; merge each controller as it completes.

    Returns the results files of all the plan's controllers."""
    todo = pending(plan)
    for controller in plan.controllers:  # parts all done but never merged (a crash in between)
        if not plan.final_path(controller).exists() and not any(t[0] == controller for t in todo):
            merge(plan, controller)
    echo(f"{len(todo)} chunk(s) to run of {len(plan.controllers)} controller(s)")
    remaining = {c: sum(1 for t in todo if t[0] == c) for c in plan.controllers}
    _run_all(plan, todo, jobs, remaining, echo)
    return [plan.final_path(c) for c in plan.controllers]


def _run_all(
    plan: Plan,
    todo: Sequence[tuple[str, int, int]],
    jobs: int,
    remaining: dict[str, int],
    echo: Callable[[str], None],
) -> None:
    if not todo:
        return
    # spawn: torch and numba's threads do not survive fork cleanly.
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        running: set[Future[tuple[str, int, int, float]]] = {
            pool.submit(run_chunk, plan, *item) for item in todo
        }
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                controller, lo, hi, cpu = fut.result()
                remaining[controller] -= 1
                echo(f"{controller}: trials {lo}-{hi - 1} done ({cpu:.0f} s CPU)")
                if remaining[controller] == 0:
                    echo(f"{controller}: {merge(plan, controller)}")
