"""A per-step probe of a controller over the last part of a run (docs/calibration.md §5): what a
study cannot say, since it reads each step rather than a period's indicators.

Per trial: the share of steps in each behaviour, the positive homeostatic transitions (version
II's success events, spec §7.2), the decisions a rule's bonus (§7.4) took part in, the rules and
the energy at the end. Over all trials: energy releases started, the share of them in which the
robot is avoiding obstacles `LOOK_AFTER` steps after the start (the turn that puts its back to
the lamp), and the energy gained per release. `alec probe` prints it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from agent.spec import BEHAVIOURS
from lab.runner import Batch
from lab.spec import ExperimentSpec
from sim.kernels import SRC_WINDOW

AVOID: Final = BEHAVIOURS.index("avoid_obstacles")
LOOK_AFTER: Final = 10
"""Steps after a release starts at which the running behaviour is read."""
DOMINANT: Final = 0.95
"""A trial 'spends its steps in one behaviour' when one has at least this share."""


@dataclass
class Tally:
    """What the probed steps add up to."""

    trials: int
    use: np.ndarray = field(init=False)
    """Trials × behaviours: steps spent in each."""
    positive: np.ndarray = field(init=False)
    """Per trial: positive homeostatic transitions."""
    with_bonus: np.ndarray = field(init=False)
    """Per trial: decisions a rule's bonus took part in."""
    releases: int = 0
    avoiding: int = 0
    gained: float = 0.0

    def __post_init__(self) -> None:
        self.use = np.zeros((self.trials, len(BEHAVIOURS)))
        self.positive = np.zeros(self.trials)
        self.with_bonus = np.zeros(self.trials)


@dataclass(frozen=True)
class Probe:
    """The probe of one experiment's last `steps` steps."""

    steps: int
    tally: Tally
    rules: np.ndarray
    """Per trial: rules at the end (0 without a cognitive system)."""
    energy: np.ndarray
    """Per trial: energy at the end."""

    def share(self) -> np.ndarray:
        """Trials × behaviours: the share of the probed steps in each behaviour."""
        return self.tally.use / self.tally.use.sum(axis=1, keepdims=True)

    def report(self, name: str) -> list[str]:
        """The probe as lines of text."""
        t, share, n = self.tally, self.share(), self.tally.trials
        lines = [
            f"{name}: trial, share of steps {' / '.join(BEHAVIOURS)}, positive transitions per",
            "1,000 steps, decisions with a rule bonus, rules at the end, energy at the end",
        ]
        for i in range(n):
            lines.append(
                f"{i:3d}  {' '.join(f'{s:.2f}' for s in share[i])}  "
                f"{1000 * t.positive[i] / self.steps:5.2f}  {int(t.with_bonus[i]):4d}  "
                f"{int(self.rules[i]):3d}  {self.energy[i]:.3f}"
            )
        dominant = int((share.max(axis=1) >= DOMINANT).sum())
        per = max(t.releases, 1)
        lines += [
            f"{dominant} of {n} trials spend ≥ {100 * DOMINANT:.0f} % of their steps in one "
            "behaviour",
            "share of all steps: " + " / ".join(f"{s:.2f}" for s in t.use.sum(0) / t.use.sum()),
            f"releases per 1,000 steps {1000 * t.releases / (n * self.steps):.2f}, "
            f"avoiding {LOOK_AFTER} steps after the start {t.avoiding / per:.2f}, "
            f"energy gained per release {t.gained / per:.3f}",
        ]
        return lines


def _tally(batch: Batch, start: int, steps: int) -> Tally:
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


def probe(exp: ExperimentSpec, last: int | None = None) -> Probe:
    """Run every trial of `exp` and probe its last `last` steps (default: the last sixth)."""
    last = exp.steps // 6 if last is None else last
    if not 1 <= last <= exp.steps:
        raise ValueError(f"last: must be 1 to {exp.steps} steps, got {last}")
    batch = Batch(exp, range(exp.trials))
    start = exp.steps - last
    if start:
        batch.run_steps(0, start)
    out = _tally(batch, start, exp.steps)
    rules = (
        batch.ctrl.rules.n_rules_all()
        if batch.ctrl.rules is not None
        else np.zeros(exp.trials, dtype=np.int64)
    )
    return Probe(last, out, np.asarray(rules), batch.world.energy.copy())
