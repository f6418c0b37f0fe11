"""Calibration step 5: what a controller does over the last sixth of a run in gadanho2003.

Per trial: the share of steps in each behaviour, the positive homeostatic transitions (version
II's success events, spec §7.2) and the decisions a rule's bonus (§7.4) took part in. Over all
trials: energy releases started, the share of them in which the robot is avoiding obstacles
(the turn that puts its back to the lamp) 10 steps after the start, and the energy gained per
release.

.venv/bin/python scripts/calibration/frozen_policy.py no-learning 10 120000 ['{"init_scale": 0.01}']
(the optional last argument overrides Q-net fields)
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field

import numpy as np

from agent.presets import get_preset
from agent.spec import BEHAVIOURS
from lab.runner import Batch
from lab.spec import ExperimentSpec
from sim.kernels import SRC_WINDOW
from sim.spec import gadanho2003_world

AVOID = BEHAVIOURS.index("avoid_obstacles")
LOOK_AFTER = 10
"""Steps after a release starts at which the running behaviour is read."""


@dataclass
class Tally:
    """What the last sixth's steps add up to."""

    trials: int
    use: np.ndarray = field(init=False)
    positive: np.ndarray = field(init=False)
    with_bonus: np.ndarray = field(init=False)
    releases: int = 0
    avoiding: int = 0
    gained: float = 0.0

    def __post_init__(self) -> None:
        self.use = np.zeros((self.trials, len(BEHAVIOURS)))
        self.positive = np.zeros(self.trials)
        self.with_bonus = np.zeros(self.trials)


def tally(batch: Batch, start: int, steps: int) -> Tally:
    n, rows = len(batch.indices), np.arange(len(batch.indices))
    out, world, ctrl = Tally(n), batch.world, batch.ctrl
    window, energy = world.src[:, :, SRC_WINDOW].copy(), world.energy.copy()
    look: dict[int, list[int]] = {}
    for t in range(start, steps):  # one step at a time: the tally reads the per-step state
        batch.run_steps(t, 1)
        out.use[rows, ctrl.behaviour] += 1
        out.positive += ctrl.out.positive
        out.with_bonus += ctrl.out.trigger & (ctrl.bonus.max(axis=1) > 0)
        now = world.src[:, :, SRC_WINDOW]
        started = np.flatnonzero((now > window).any(axis=1))
        out.releases += len(started)
        look.setdefault(t + LOOK_AFTER, []).extend(started.tolist())
        out.avoiding += int((ctrl.behaviour[look.pop(t, [])] == AVOID).sum())
        open_ = (window > 0).any(axis=1) | (now > 0).any(axis=1)
        out.gained += float(np.clip(world.energy - energy, 0, None)[open_].sum())
        window, energy = now.copy(), world.energy.copy()
    return out


def main(name: str, trials: int, steps: int, qnet: dict[str, object]) -> None:
    ctrl = get_preset(name)
    if qnet and ctrl.qnet is not None:
        ctrl = ctrl.model_copy(update={"qnet": ctrl.qnet.model_copy(update=qnet)})
    exp = ExperimentSpec(
        controller=ctrl, world=gadanho2003_world(), trials=trials, steps=steps, period=steps, seed=1
    )
    batch = Batch(exp, range(trials))
    start = steps - steps // 6
    batch.run_steps(0, start)
    out = tally(batch, start, steps)
    share = out.use / out.use.sum(axis=1, keepdims=True)
    print(f"{name}: trial, share of steps {' / '.join(BEHAVIOURS)}, positive transitions per")
    print("1,000 steps, decisions with a rule bonus, rules at the end, energy at the end")
    rules = batch.ctrl.rules.n_rules_all() if batch.ctrl.rules is not None else np.zeros(trials)
    for i in range(trials):
        print(
            f"{i:3d}  {' '.join(f'{s:.2f}' for s in share[i])}  "
            f"{1000 * out.positive[i] / (steps - start):5.2f}  {int(out.with_bonus[i]):4d}  "
            f"{int(rules[i]):3d}  {batch.world.energy[i]:.3f}"
        )
    dominant = (share.max(axis=1) >= 0.95).sum()
    print(f"{dominant} of {trials} trials spend ≥ 95 % of their steps in one behaviour")
    print("share of all steps:", " / ".join(f"{s:.2f}" for s in out.use.sum(0) / out.use.sum()))
    per = max(out.releases, 1)
    print(
        f"releases per 1,000 steps {1000 * out.releases / (trials * (steps - start)):.2f}, "
        f"avoiding {LOOK_AFTER} steps after the start {out.avoiding / per:.2f}, "
        f"energy gained per release {out.gained / per:.3f}"
    )


if __name__ == "__main__":
    main(
        sys.argv[1],
        int(sys.argv[2]),
        int(sys.argv[3]),
        json.loads(sys.argv[4] if sys.argv[4:] else "{}"),
    )
