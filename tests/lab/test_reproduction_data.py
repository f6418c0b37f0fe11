"""The committed reproduction results (issue 9) stay loadable and stay the results of this code:
every file reads, names the frozen world, and holds the spec the current preset would run, so
`alec import` and `alec report` work on them and nobody mistakes stale numbers for current ones.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.report import load_results, read_document
from lab.reproduce import Plan, paper_controllers
from lab.results import run_experiment

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "gadanho2003-20x3000000"
"""What `make reproduce` wrote with the committed budget (Makefile REPRO_TRIALS, REPRO_STEPS)."""
PLAN = Plan(RESULTS, tuple(paper_controllers()), trials=20, steps=3_000_000)


def test_every_paper_controller_has_its_results_file() -> None:
    missing = [c for c in PLAN.controllers if not PLAN.final_path(c).is_file()]
    assert not missing, f"run `make reproduce` for {missing}"


@pytest.mark.parametrize("controller", paper_controllers())
def test_results_file_is_this_codes_run_of_the_preset(controller: str) -> None:
    path = PLAN.final_path(controller)
    doc = read_document(path)
    assert doc["spec"] == PLAN.experiment(controller).model_dump(mode="json"), (
        f"{path} was made with another spec than the current {controller!r} preset in "
        "gadanho2003: re-run `make reproduce` (after removing the stale file)"
    )
    run = load_results(path)
    assert run.trials == 20 and run.periods == 60 and run.summary_periods == 10
    assert run.end_states is not None and sum(run.end_states.values()) == 20


@pytest.mark.parametrize("controller", ["random", "alec-ii"])
def test_results_file_holds_what_this_code_computes(controller: str) -> None:
    """A matching spec is not enough: a code change (a start pose, a kernel) can change the
    numbers under the same spec. Rerun the first period of trial 0 and of trial 11 (the one that
    started inside a lamp's guard before the start-position fix) and compare bit for bit."""
    doc = read_document(PLAN.final_path(controller))
    exp = PLAN.experiment(controller)
    logs, _, _ = run_experiment(exp, indices=[0, 11], stop_after_period=0)
    for log in logs:
        stored = dict(doc["trials"][log.index]["periods"][0])
        stored.pop("period", None)
        assert log.periods[0] == stored, f"{controller} trial {log.index}: re-run `make reproduce`"
