"""The committed reproduction results stay loadable and stay the results of this code: every
file reads, names its frozen world, and reruns bit for bit from the spec it stores, so
`alec import` and `alec report` work on them and nobody mistakes stale numbers for current ones.

`results/gadanho2003-20x3000000` is the first reproduction (issue 9), in the first calibration's
world and behaviours; its specs state the values of fields added since
(`scripts/migrate_results.py`). A reproduction in the current world also holds the spec the
current preset would run (`make reproduce`)."""

from __future__ import annotations

import functools
import gzip
import json
from pathlib import Path

import pytest
from scipy import stats

from lab.report import Results, load_results
from lab.reproduce import REPRODUCTION_WORLD, Plan, paper_controllers, reproduction_controllers
from lab.results import ResultsDocument, run_experiment
from lab.stats import summary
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
CURRENT = Plan(
    ROOT / "results" / f"{REPRODUCTION_WORLD}-100x3000000",
    tuple(reproduction_controllers()),
    trials=100,
    steps=3_000_000,
    chunk=100,
)
"""What `make reproduce` writes today (the current world, the paper's protocol): the
reproduction `docs/reproduction.md` reports and the dashboard shows by default."""


def assert_first_period_reruns(path: Path, indices: list[int]) -> None:
    """Rerun the first period of those trials from the file's spec; compare bit for bit."""
    doc = ResultsDocument.read(path, level="complete")
    assert doc.spec is not None
    logs, _, _ = run_experiment(doc.spec, indices=indices, stop_after_period=0)
    for log in logs:
        stored = doc.trials[log.index].periods[0].values()
        assert log.periods[0] == stored, f"{path.name} trial {log.index} no longer reruns"


def test_the_current_reproduction_is_what_make_reproduce_would_run_today() -> None:
    """Every controller's file holds exactly the spec `alec reproduce` would run now (its
    preset, the current world, the budget), so a changed preset, default or world makes this
    fail until the reproduction is rerun."""
    missing = [c for c in CURRENT.controllers if not CURRENT.final_path(c).is_file()]
    assert not missing, f"missing results of the current reproduction: {missing}"
    for controller in CURRENT.controllers:
        doc = ResultsDocument.read(CURRENT.final_path(controller), level="complete")
        assert doc.spec == CURRENT.experiment(controller), f"{controller}: rerun the reproduction"
        assert len(doc.trials) == CURRENT.trials
        assert all(t.end_state is not None for t in doc.trials)


@functools.cache
def current_run(controller: str) -> Results:
    """The current reproduction's results of one controller, read once per test session."""
    return load_results(CURRENT.final_path(controller))


def test_only_cognitive_learning_beats_no_learning_over_the_papers_protocol() -> None:
    """Issue 4's learnability criterion, on the reproduction (100 trials × 3,000,000 steps, the
    last 500,000): only-cognitive's reinforcement above no-learning's, Welch p < 0.01 (measured
    −0.470 against −0.487, p = 1 · 10⁻⁵). The files are this code's results: the tests above
    and below pin their specs and rerun their trials."""
    runs = [current_run(c) for c in ("only-cognitive", "no-learning")]
    rules, none = (r.curves["reinforcement"][:, -r.summary_periods :].mean(axis=1) for r in runs)
    assert rules.mean() > none.mean()
    assert stats.ttest_ind(rules, none, equal_var=False).pvalue < 0.01


def ci95(controller: str, indicator: str) -> tuple[float, float]:
    """The 95 % CI (Student t over trials) of the reproduction's table cell for `indicator`
    (`lab.stats.summary`: each trial's mean over the summary window)."""
    run = current_run(controller)
    cell = summary(run.curves[indicator], run.summary_periods, "t")
    return cell["mean"] - cell["ci95"], cell["mean"] + cell["ci95"]


def test_ebii_learns_the_task_over_the_papers_protocol() -> None:
    """Issue 20's property 5 on the reproduction's EBII (100 trials, seed 2003; the Q-nets were
    chosen on seeds 1 and 2, docs/calibration.md §11–§12): energy ≥ 0.45, collisions ≤ 2.5 %,
    reinforcement > 0, each bound outside the CI (measured 0.620 ± 0.005, 0.77 ± 0.01 %,
    +0.116 ± 0.007), and no trial pinned (a period of ≥ 50 % collisions)."""
    assert ci95("ebii", "energy")[0] >= 0.45
    assert ci95("ebii", "collisions")[1] <= 2.5
    assert ci95("ebii", "reinforcement")[0] > 0
    assert not (current_run("ebii").curves["collisions"] >= 50).any()


def test_eb_is_competent_over_the_papers_protocol() -> None:
    """Issue 20's target 8 on the reproduction's EB: collisions ≤ 3 %, energy ≥ 0.3, every trial
    ends moving (measured 0.85 ± 0.01 %, 0.553 ± 0.005, 100 of 100)."""
    assert ci95("eb", "collisions")[1] <= 3.0
    assert ci95("eb", "energy")[0] >= 0.3
    run = current_run("eb")
    assert run.end_states is not None and run.end_states.get("moving") == CURRENT.trials


@pytest.mark.parametrize("controller", ["ebii", "alec-ii", "eb"])
def test_current_reproduction_holds_what_this_code_computes(controller: str) -> None:
    """The first period of trials 0 and 99 rerun bit for bit from the stored spec."""
    assert_first_period_reruns(CURRENT.final_path(controller), [0, 99])


def test_every_paper_controller_has_its_results_file() -> None:
    missing = [c for c in FIRST.controllers if not FIRST.final_path(c).is_file()]
    assert not missing, f"missing results of the first reproduction: {missing}"


@pytest.mark.parametrize("controller", paper_controllers())
def test_first_reproduction_is_its_preset_in_the_frozen_world(controller: str) -> None:
    path = FIRST.final_path(controller)
    spec = ResultsDocument.read(path, level="complete").spec
    assert spec is not None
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
    assert_first_period_reruns(FIRST.final_path(controller), [0, 11])


@pytest.mark.parametrize("controller", paper_controllers())
def test_a_committed_file_reads_and_writes_back_byte_for_byte(
    controller: str, tmp_path: Path
) -> None:
    """`ResultsDocument` is the one reader and writer: what it reads it writes back unchanged
    (the spec as stored, even where today's ExperimentSpec has fields the file predates)."""
    path = FIRST.final_path(controller)
    doc = ResultsDocument.read(path, level="complete")
    doc.write(tmp_path / path.name)
    assert (tmp_path / path.name).read_bytes() == path.read_bytes()
    assert json.loads(gzip.decompress(path.read_bytes())) == doc.dump()
