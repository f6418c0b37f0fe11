"""Slow tests of the properties the reproduction world was calibrated to have (issue 20,
docs/calibration.md §6–§7, §9), on short deterministic runs in `gadanho2003v2` and
`gadanho2003v3` with the default controllers: a good policy can live, Random starves, one
source is not enough, frozen nets beat chance. Each asserts its inequality on the 95 % CI bound
or with a test, not only on the mean, so a change to the world or the behaviours that erodes a
property fails here.

The thresholds are those of the issue, on short runs (8 trials × 120,000 steps, last sixth);
docs/calibration.md §7 gives the 20 × 300,000 numbers on two seed sets."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy import stats

from agent.presets import get_preset
from lab.spec import ExperimentSpec
from lab.stats import summary
from sim.spec import DEFAULT_WORLD, WorldSpec, world_preset

TRIALS, STEPS = 8, 120_000


WORLDS = ("gadanho2003v2", DEFAULT_WORLD)
"""The second calibration's world (§6–§7) and the reproduction world, the third's (§9)."""


def one_source_world(name: str) -> WorldSpec:
    w = world_preset(name)
    return w.model_copy(update={"sources": w.sources[:1], "name": f"{name}-one-source"})


def spec(controller: str, world: WorldSpec) -> ExperimentSpec:
    return ExperimentSpec(
        controller=get_preset(controller),
        world=world,
        trials=TRIALS,
        steps=STEPS,
        period=STEPS // 6,
        seed=1,
    )


SPECS = {
    key: value
    for name in WORLDS
    for key, value in {
        ("scripted", False, name): spec("scripted", world_preset(name)),
        ("random", False, name): spec("random", world_preset(name)),
        ("scripted", True, name): spec("scripted", one_source_world(name)),
        ("no-learning", False, name): spec("no-learning", world_preset(name)),
    }.items()
}

pytestmark = [pytest.mark.slow, pytest.mark.background(*SPECS.values())]

Runs = Callable[[ExperimentSpec], Any]


def last_sixth(
    runs: Runs, controller: str, world: str, one_source: bool = False
) -> dict[str, tuple[float, float]]:
    """(mean, 95 % CI half-width) over trials of each indicator's last sixth."""
    logs, _, _ = runs(SPECS[controller, one_source, world])
    out = {}
    for k in ("energy", "collisions", "distance"):
        s = summary(np.array([[p[k] for p in t.periods] for t in logs]), 1)
        out[k] = (s["mean"], s["ci95"])
    return out


@pytest.mark.parametrize("world", WORLDS)
def test_a_good_policy_can_live(background_run: Runs, world: str) -> None:
    """Property 1 is on the mean (20 × 300,000: 0.737 ± 0.078 and 0.721 ± 0.083 on two seed
    sets in gadanho2003v2, docs/calibration.md §7; 0.810 ± 0.011 and 0.821 ± 0.008 in
    gadanho2003v3, §9); the short run's CI lower bound is held to 0.65."""
    mean, ci = last_sixth(background_run, "scripted", world)["energy"]
    assert mean >= 0.70, (mean, ci)
    assert mean - ci >= 0.65, (mean, ci)


@pytest.mark.parametrize("world", WORLDS)
def test_random_starves_collides_little_and_travels_little(
    background_run: Runs, world: str
) -> None:
    """Table 3's Random: 0.02 ± 0.01 energy, 3.74 % collisions, distance 0.83. Measured 0.028 ±
    0.010, 7.1–7.3 %, 1.07 over 20 × 300,000 steps in gadanho2003v2 (docs/calibration.md §7),
    0.013–0.020, 4.5–4.6 %, 1.07 in gadanho2003v3 (§9): collisions under the issue's 7.5 %
    bound on the mean, which a short run's CI bound cannot show in v2, hence 9 % here."""
    r = last_sixth(background_run, "random", world)
    assert r["energy"][0] + r["energy"][1] <= 0.05, r["energy"]
    assert r["collisions"][0] + r["collisions"][1] <= 9.0, r["collisions"]
    assert r["distance"][0] + r["distance"][1] <= 1.25, r["distance"]


@pytest.mark.parametrize("world", WORLDS)
def test_one_source_is_not_enough(background_run: Runs, world: str) -> None:
    """[PAPER §5.1] 'the robot cannot be successful by relying on a single energy source':
    the scripted policy with source A alone holds 0.196 ± 0.080 against 0.737 ± 0.078 with both
    (20 × 300,000 steps, gadanho2003v2; 0.398 ± 0.083 against 0.810 ± 0.011 in gadanho2003v3).
    (A full battery lasts 6,667 steps at full speed, 20,000 standing still; a source recovers
    in 8,000.)"""
    two, one = (
        last_sixth(background_run, "scripted", world)["energy"],
        last_sixth(background_run, "scripted", world, one_source=True)["energy"],
    )
    assert one[0] + one[1] < two[0] - two[1], (one, two)
    assert one[0] < 0.45, one


@pytest.mark.parametrize("world", WORLDS)
def test_doing_nothing_clever_is_better_than_chance(background_run: Runs, world: str) -> None:
    """Property 4 (paper Table 5: no-learning 0.25, twelve times its Random): frozen initial
    networks choosing at the emotion system's triggers hold at least twice Random's energy,
    Welch p < 0.01; and stay far from the scripted policy."""

    def energies(controller: str) -> np.ndarray:
        logs, _, _ = background_run(SPECS[controller, False, world])
        return np.array([t.periods[-1]["energy"] for t in logs])

    frozen, chance = energies("no-learning"), energies("random")
    assert frozen.mean() >= 2 * chance.mean(), (frozen.mean(), chance.mean())
    assert stats.ttest_ind(frozen, chance, equal_var=False).pvalue < 0.01
    assert frozen.mean() < last_sixth(background_run, "scripted", world)["energy"][0] - 0.2
