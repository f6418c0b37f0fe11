"""The committed reproduction results stay loadable and stay the results of this code: every
file reads, names its frozen world, and reruns bit for bit from the spec it stores, so
`alec import` and `alec report` work on them and nobody mistakes stale numbers for current ones.

`results/gadanho2003-20x3000000` is the first reproduction (issue 9), in the first calibration's
world and behaviours; its specs state the values of fields added since
(`scripts/migrate_results.py`). A reproduction in the current world also holds the spec the
current preset would run (`make reproduce`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lab.report import load_results, read_document
from lab.reproduce import Plan, paper_controllers
from lab.results import run_experiment
from lab.spec import ExperimentSpec
from sim.spec import world_preset

ROOT = Path(__file__).resolve().parents[2]
FIRST = Plan(
    ROOT / "results" / "gadanho2003-20x3000000",
    tuple(paper_controllers()),
    trials=20,
    steps=3_000_000,
    world="gadanho2003",
)
"""What `make reproduce` wrote in the first world with the committed budget."""


def test_every_paper_controller_has_its_results_file() -> None:
    missing = [c for c in FIRST.controllers if not FIRST.final_path(c).is_file()]
    assert not missing, f"missing results of the first reproduction: {missing}"


@pytest.mark.parametrize("controller", paper_controllers())
def test_first_reproduction_is_its_preset_in_the_frozen_world(controller: str) -> None:
    path = FIRST.final_path(controller)
    doc = read_document(path)
    spec = ExperimentSpec.model_validate(doc["spec"])
    assert spec.world == world_preset("gadanho2003")
    assert spec.controller.name == controller
    assert (spec.trials, spec.steps, spec.seed) == (20, 3_000_000, 2003)
    run = load_results(path)
    assert run.trials == 20 and run.periods == 60 and run.summary_periods == 10
    assert run.end_states is not None and sum(run.end_states.values()) == 20


@pytest.mark.parametrize("controller", ["random", "alec-ii"])
def test_first_reproduction_holds_what_this_code_computes(controller: str) -> None:
    """A matching spec is not enough: a code change (a start pose, a kernel, a new field's
    default) can change the numbers under the same spec. Rerun the first period of trial 0 and
    of trial 11 (the one that started inside a lamp's guard before the start-position fix) from
    the stored spec and compare bit for bit."""
    doc = read_document(FIRST.final_path(controller))
    exp = ExperimentSpec.model_validate(doc["spec"])
    logs, _, _ = run_experiment(exp, indices=[0, 11], stop_after_period=0)
    for log in logs:
        stored = dict(doc["trials"][log.index]["periods"][0])
        stored.pop("period", None)
        assert log.periods[0] == stored, f"{controller} trial {log.index} no longer reruns"
