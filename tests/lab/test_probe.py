"""`lab.probe`'s per-step tally (docs/reproduction-notes.md quotes it for claims 2 and 4): its
counts add up, its energy balance closes, and its energy categories are Table 2's."""

from __future__ import annotations

import numpy as np
import pytest

from agent.homeostasis import category
from agent.presets import get_preset
from agent.spec import GoalSpec
from lab.probe import START_GROUPS, Probe, _energy_category, probe
from lab.runner import Batch
from lab.spec import ExperimentSpec
from sim.kernels import SRC_RELEASES, SRC_WINDOW
from sim.spec import DEFAULT_WORLD, world_preset

STEPS, LAST = 60_000, 30_000


@pytest.fixture(scope="module")
def ebii_probe() -> tuple[ExperimentSpec, Probe]:
    exp = ExperimentSpec(
        controller=get_preset("ebii"),
        world=world_preset(DEFAULT_WORLD),
        trials=3,
        steps=STEPS,
        period=STEPS,
        seed=5,
    )
    return exp, probe(exp, LAST)


def test_every_release_falls_in_one_start_group(ebii_probe: tuple[ExperimentSpec, Probe]) -> None:
    _, p = ebii_probe
    t = p.tally
    assert t.releases > 20, "the run must charge for the split to say anything"
    assert t.started.sum() == t.releases and len(t.started) == len(START_GROUPS)
    assert (t.avoiding_by <= t.started).all()
    assert t.by_welfare <= t.started[1] and t.by_prediction <= t.started[1]
    assert t.by_energy.sum() == t.use.sum() == 3 * LAST


def test_the_energy_balance_closes(ebii_probe: tuple[ExperimentSpec, Probe]) -> None:
    """Energy at the end − energy at the probe's start = what rose in windows − what fell: the
    level never rises outside a release window."""
    exp, p = ebii_probe
    batch = Batch(exp, range(exp.trials))
    batch.run_steps(0, STEPS - LAST)
    start = batch.world.energy.copy()
    assert p.energy - start == pytest.approx(p.tally.gained - p.tally.used, abs=1e-9)
    lines = p.report("ebii")
    assert any(line.startswith("releases begin already avoiding") for line in lines)
    assert sum(line.startswith("energy ") for line in lines) == 4


def test_energy_categories_are_table_2s() -> None:
    bands = GoalSpec().energy
    values = np.array([0.0, 0.1, 0.2, 0.2 - 1e-12, 0.5, 0.6, 0.75, 0.9, 0.95, 1.0])
    want = [category(v, bands.optimal, bands.acceptable, bands.deficient) for v in values]
    assert _energy_category(values, bands).tolist() == want


def test_releases_are_counted_once_each(ebii_probe: tuple[ExperimentSpec, Probe]) -> None:
    """Releases started = releases ended (each takes one from the source's count) + windows
    open at the end − windows open at the start. A source re-armed by the robot leaving it
    (`release_needs_new_hit`, window −1 → 0) starts nothing."""
    exp, p = ebii_probe
    assert exp.world.energy.release_needs_new_hit
    batch = Batch(exp, range(exp.trials))
    batch.run_steps(0, STEPS - LAST)
    src = batch.world.src
    open_at_start = (src[:, :, SRC_WINDOW] > 0).sum(axis=1)
    ended = np.zeros(exp.trials, dtype=np.int64)
    for t in range(STEPS - LAST, STEPS):
        left = src[:, :, SRC_RELEASES].copy()
        batch.run_steps(t, 1)
        ended += np.clip(left - src[:, :, SRC_RELEASES], 0, None).sum(axis=1).astype(np.int64)
    open_at_end = (src[:, :, SRC_WINDOW] > 0).sum(axis=1)
    want = ended + open_at_end - open_at_start
    assert p.tally.released.tolist() == want.tolist() and want.sum() > 20
