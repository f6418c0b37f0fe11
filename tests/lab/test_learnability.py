"""Slow learnability tests: learners beat non-learners on short runs (Welch t, p < 0.01), in the
default world (`gadanho2003v3`) with the controller defaults (docs/calibration.md §7, §9).

Runs are deterministic (fixed seeds), so these p-values are properties of the code, not luck.
Measured in gadanho2003v2 at T 0.3 (20 × 300,000 steps, seed 1, last sixth): energy EBII 0.213 ±
0.033 against Random's 0.028 ± 0.010; reinforcement ALEC II −0.315 ± 0.048 against no-learning's
−0.446 ± 0.045 (issue 4's first criterion, a strict xfail until §7, now passing). Issue 4 also
asks that only-cognitive beat no-learning on reinforcement. On these short runs the rules have
not had the time (gadanho2003v2: −0.412 ± 0.044 against −0.446 ± 0.045; the 20-trial
reproduction in gadanho2003v3: −0.481 ± 0.011 against −0.488 ± 0.009, p = 0.33); over the paper's
protocol, 100 trials × 3,000,000 steps, it holds at p = 1 · 10⁻¹⁰, and
`tests/lab/test_reproduction_data.py` asserts it on the committed reproduction (which another
test there reruns bit for bit), so the strict xfail that stood here is gone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy import stats

from agent.presets import get_preset
from lab.spec import ExperimentSpec

TRIALS, STEPS = 20, 300_000
"""The issues' 'short run': 20 trials × 300,000 steps; one period is the last sixth."""

CONTROLLERS = ("ebii", "random", "alec-ii", "no-learning")
SPECS = {
    name: ExperimentSpec(
        controller=get_preset(name), trials=TRIALS, steps=STEPS, period=STEPS // 6, seed=1
    )
    for name in CONTROLLERS
}

LONG_STEPS = 1_200_000
"""EBII needs about a million steps to learn the task (docs/calibration.md §7, §9)."""
EBII_LONG = ExperimentSpec(
    controller=get_preset("ebii"), trials=TRIALS, steps=LONG_STEPS, period=LONG_STEPS // 6, seed=1
)
"""Only EBII runs long: no-learning's frozen nets are a stationary policy, so the last sixth of
its 300,000-step run is a sample of the same distribution as a longer run's."""

pytestmark = [pytest.mark.slow, pytest.mark.background(*SPECS.values(), EBII_LONG)]

Runs = Callable[[ExperimentSpec], Any]


def last_sixth(background_run: Runs, run: str | ExperimentSpec) -> dict[str, np.ndarray]:
    """Each indicator's per-trial values over the last sixth; `run` a SPECS name or a spec."""
    logs, _, _ = background_run(SPECS[run] if isinstance(run, str) else run)
    return {k: np.array([t.periods[-1][k] for t in logs]) for k in logs[0].periods[-1]}


def welch_p(a: np.ndarray, b: np.ndarray) -> float:
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def test_ebii_beats_random_on_energy_and_reinforcement(background_run: Runs) -> None:
    ebii, rand = last_sixth(background_run, "ebii"), last_sixth(background_run, "random")
    for indicator in ("energy", "reinforcement"):
        assert ebii[indicator].mean() > rand[indicator].mean(), indicator
        assert welch_p(ebii[indicator], rand[indicator]) < 0.01, indicator


def test_alec_ii_beats_no_learning_on_reinforcement(background_run: Runs) -> None:
    alec, none = last_sixth(background_run, "alec-ii"), last_sixth(background_run, "no-learning")
    assert alec["reinforcement"].mean() > none["reinforcement"].mean()
    assert welch_p(alec["reinforcement"], none["reinforcement"]) < 0.01


def test_ebii_learns_more_energy_than_no_learning_and_random(background_run: Runs) -> None:
    """Issue 20: after learning (20 trials × 1,200,000 steps, last sixth), EBII holds more energy
    than the frozen nets it started from and than Random (both from their 300,000-step runs),
    p < 0.01 each."""
    ebii = last_sixth(background_run, EBII_LONG)["energy"]
    frozen = last_sixth(background_run, "no-learning")["energy"]
    rand = last_sixth(background_run, "random")["energy"]
    for other in (frozen, rand):
        assert ebii.mean() > other.mean()
        assert welch_p(ebii, other) < 0.01
