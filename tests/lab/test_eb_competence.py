"""Slow test of issue 20's target 8, EB is competent, over the whole trial length: the
reconstructed EB (`agent/eb.py`, `agent.spec.EmotionSpec`) in the reproduction world, 8 trials
× 3,000,000 steps (seed 1), as docs/calibration.md §10 measured it on 20 trials and two seeds.

The trap it guards against comes late: the first reconstruction's trials were pinned against a
guard's outer corner after 2–2.8 M steps (14 of 20 with seed 1; 7 of the first 8), so a shorter
run would not see it come back."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from agent.presets import get_preset
from lab.results import end_state, summarise
from lab.spec import ExperimentSpec
from sim.spec import DEFAULT_WORLD, world_preset

EB = ExperimentSpec(
    controller=get_preset("eb"),
    world=world_preset(DEFAULT_WORLD),
    trials=8,
    steps=3_000_000,
    period=50_000,
    seed=1,
)

pytestmark = [pytest.mark.slow, pytest.mark.background(EB)]


def test_eb_avoids_walls_never_ends_pinned_and_feeds(
    background_run: Callable[[ExperimentSpec], Any],
) -> None:
    """Target 8: collisions ≤ 3 % (on the CI's upper bound), no trial stationary or bumping at the
    end, and none pinned in any period (a period of ≥ 50 % collisions: the pinned trials of the
    first reconstruction spent 95–100 % there), energy ≥ 0.3 (the mean: 20 trials gave 0.322 ±
    0.017 and, with seed 2, 0.331 ± 0.015) over the last 500,000 steps."""
    logs, _, _ = background_run(EB)
    cells = summarise(EB, logs)
    collisions, energy = cells["collisions"], cells["energy"]
    assert [end_state(t.periods[-1], EB) for t in logs] == ["moving"] * EB.trials
    worst = max(p["collisions"] for t in logs for p in t.periods)
    assert worst < 50.0, "a trial was pinned against a wall for a period"
    assert collisions["mean"] + collisions["ci95"] <= 3.0, collisions
    assert energy["mean"] >= 0.3, energy
