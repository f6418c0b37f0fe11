"""Calibration step 5: what a controller does over the last sixth of a run in gadanho2003 —
each trial's share of steps in each behaviour, its positive homeostatic transitions (version
II's success events, spec §7.2) and its decisions that a rule's bonus (§7.4) took part in.

.venv/bin/python scripts/calibration/frozen_policy.py no-learning 10 120000
"""

from __future__ import annotations

import sys

import numpy as np

from agent.presets import get_preset
from agent.spec import BEHAVIOURS
from lab.runner import Batch
from lab.spec import ExperimentSpec
from sim.spec import gadanho2003_world


def main(name: str, trials: int, steps: int) -> None:
    exp = ExperimentSpec(
        controller=get_preset(name),
        world=gadanho2003_world(),
        trials=trials,
        steps=steps,
        period=steps,
        seed=1,
    )
    batch, rows = Batch(exp, range(trials)), np.arange(trials)
    use = np.zeros((trials, len(BEHAVIOURS)))
    positive, with_bonus = np.zeros(trials), np.zeros(trials)
    start = steps - steps // 6
    batch.run_steps(0, start)
    for t in range(start, steps):  # one step at a time: the loop reads the per-step state
        batch.run_steps(t, 1)
        ctrl = batch.ctrl
        use[rows, ctrl.behaviour] += 1
        positive += ctrl.out.positive
        with_bonus += ctrl.out.trigger & (ctrl.bonus.max(axis=1) > 0)
    share = use / use.sum(axis=1, keepdims=True)
    print(f"{name}: trial, share of steps {' / '.join(BEHAVIOURS)}, positive transitions per")
    print("1,000 steps, decisions with a rule bonus, rules at the end, energy at the end")
    rules = batch.ctrl.rules.n_rules_all() if batch.ctrl.rules is not None else np.zeros(trials)
    for i in rows:
        print(
            f"{i:3d}  {' '.join(f'{s:.2f}' for s in share[i])}  "
            f"{1000 * positive[i] / (steps - start):5.2f}  {int(with_bonus[i]):4d}  "
            f"{int(rules[i]):3d}  {batch.world.energy[i]:.3f}"
        )
    dominant = (share.max(axis=1) >= 0.95).sum()
    print(f"{dominant} of {trials} trials spend ≥ 95 % of their steps in one behaviour")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
