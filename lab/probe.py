"""A per-step probe of a controller over the last part of a run (docs/calibration.md §5): what a
study cannot say, since it reads each step rather than a period's indicators.

Per trial: the share of steps in each behaviour, the positive homeostatic transitions (version
II's success events, spec §7.2), the decisions a rule's bonus (§7.4) took part in, the rules and
the energy at the end. Over all trials: energy releases started, the share of them in which the
robot is avoiding obstacles `LOOK_AFTER` steps after the start (the turn that puts its back to
the lamp), and the energy gained per release; and how releases begin (`START_GROUPS`: already
avoiding obstacles, with a trigger at the first step, or neither), with the avoiding share of
each, and what the triggering first steps hold (welfare's transition to Danger: the bump that
starts the release; an energy prediction); that split measures issue 20's claim 4 (a robot
without energy-prediction triggers still turns its back in time). And the energy balance: the
level's falls and rises, steps with no energy left, the share of the time sources are dark, and
the behaviour shares in each energy category of Table 2 (docs/calibration.md §13). `alec probe`
prints it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from agent.events import EV_ENERGY_PREDICTION_MASK, EV_TRIGGER, K_TO_DANGER, transition_bit
from agent.homeostasis import CATEGORY_NAMES
from agent.spec import BEHAVIOURS, VARIABLES, Categories
from lab.runner import Batch
from lab.spec import ExperimentSpec
from lab.stats import across_trials_text
from sim.kernels import SRC_ON, SRC_WINDOW

AVOID: Final = BEHAVIOURS.index("avoid_obstacles")
LOOK_AFTER: Final = 10
"""Steps after a release starts at which the running behaviour is read."""
WELFARE_TO_DANGER: Final = transition_bit(VARIABLES.index("welfare"), K_TO_DANGER)
"""The event bit of welfare's transition to Danger: a bump (spec §5.3)."""
START_GROUPS: Final = ("already avoiding", "triggered at its first step", "neither")
"""How a release begins: the robot is avoiding obstacles already (and keeps at it until the next
trigger), or its first step is a trigger step, or neither."""
DOMINANT: Final = 0.95
"""A trial 'spends its steps in one behaviour' when one has at least this share."""


@dataclass
class Tally:
    """What the probed steps add up to, per trial or pooled over trials."""

    trials: int
    use: np.ndarray = field(init=False)
    """Trials × behaviours: steps spent in each."""
    positive: np.ndarray = field(init=False)
    """Per trial: positive homeostatic transitions."""
    with_bonus: np.ndarray = field(init=False)
    """Per trial: decisions a rule's bonus took part in."""
    released: np.ndarray = field(init=False)
    """Per trial: energy releases started."""
    gained: np.ndarray = field(init=False)
    """Per trial: the energy level's rises while a release window is open."""
    used: np.ndarray = field(init=False)
    """Per trial: the energy level's falls (what the robot uses, net of any gain that step)."""
    empty: np.ndarray = field(init=False)
    """Per trial: steps with no energy left."""
    dark: np.ndarray = field(init=False)
    """Per trial: steps × the share of its sources with the lamp off, exhausted and recovering
    (`SRC_ON` 0)."""
    started: np.ndarray = field(init=False)
    """Releases by how they began (`START_GROUPS` order)."""
    avoiding_by: np.ndarray = field(init=False)
    """… and of them, those avoiding obstacles `LOOK_AFTER` steps after the start."""
    by_welfare: int = 0
    """Releases whose first step triggered with welfare's transition to Danger there."""
    by_prediction: int = 0
    """Releases whose first step triggered with an energy prediction there."""
    by_energy: np.ndarray = field(init=False)
    """Energy categories (Table 2, `CATEGORY_NAMES` order) × behaviours: steps in each."""

    def __post_init__(self) -> None:
        self.use = np.zeros((self.trials, len(BEHAVIOURS)))
        self.positive = np.zeros(self.trials)
        self.with_bonus = np.zeros(self.trials)
        self.released = np.zeros(self.trials)
        self.gained = np.zeros(self.trials)
        self.used = np.zeros(self.trials)
        self.empty = np.zeros(self.trials)
        self.dark = np.zeros(self.trials)
        self.by_energy = np.zeros((len(CATEGORY_NAMES), len(BEHAVIOURS)))
        self.started = np.zeros(len(START_GROUPS), dtype=np.int64)
        self.avoiding_by = np.zeros(len(START_GROUPS), dtype=np.int64)

    @property
    def releases(self) -> int:
        """Energy releases started, over all trials."""
        return int(self.released.sum())

    @property
    def avoiding(self) -> int:
        """Releases with the robot avoiding obstacles `LOOK_AFTER` steps after the start."""
        return int(self.avoiding_by.sum())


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
            "share of all steps: " + " / ".join(across_trials_text(s, 3) for s in share.T),
            f"releases per 1,000 steps {across_trials_text(1000 * t.released / self.steps, 2)}, "
            f"avoiding {LOOK_AFTER} steps after the start {t.avoiding / per:.2f}, "
            f"energy gained per release {t.gained.sum() / per:.3f}",
            *self._release_triggers(),
            *self._by_energy(),
        ]
        return lines

    def _by_energy(self) -> list[str]:
        t, k, ci = self.tally, 1000 / self.steps, across_trials_text
        steps = t.by_energy.sum()
        lines = [
            f"per 1,000 steps the energy level falls by {ci(k * t.used, 4)} and rises by "
            f"{ci(k * t.gained, 4)} in release windows; steps with no energy left "
            f"{ci(t.empty / self.steps, 3)}; sources dark (exhausted) "
            f"{ci(t.dark / self.steps, 2)} of the time"
        ]
        for name, row in zip(CATEGORY_NAMES, t.by_energy, strict=True):
            shares = " / ".join(f"{s:.2f}" for s in row / max(row.sum(), 1))
            lines.append(
                f"energy {name}: share of steps {row.sum() / steps:.2f}, behaviours {shares}"
            )
        return lines

    def _release_triggers(self) -> list[str]:
        t = self.tally
        triggered = max(int(t.started[1]), 1)
        groups = ", ".join(
            f"{name} {n / max(t.releases, 1):.2f} (avoiding {LOOK_AFTER} steps after: "
            f"{k / max(n, 1):.2f})"
            for name, n, k in zip(START_GROUPS, t.started, t.avoiding_by, strict=True)
        )
        return [
            f"releases begin {groups}",
            f"first steps that trigger: welfare to Danger there {t.by_welfare / triggered:.2f}, "
            f"an energy prediction {t.by_prediction / triggered:.2f}",
        ]


def _energy_category(energy: np.ndarray, bands: Categories) -> np.ndarray:
    """[PAPER Table 2] each value's category (`CATEGORY_NAMES` index), as `homeostasis.category`."""
    bounds = np.array([bands.optimal, bands.acceptable, bands.deficient])
    return (energy[:, None] < bounds).sum(axis=1)


def _tally(batch: Batch, start: int, steps: int) -> Tally:
    n, rows = len(batch.indices), np.arange(len(batch.indices))
    bands = batch.exp.controller.goal.energy
    out, world, ctrl = Tally(n), batch.world, batch.ctrl
    window, energy = world.src[:, :, SRC_WINDOW].copy(), world.energy.copy()
    look: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for t in range(start, steps):  # one step at a time: the tally reads the per-step state
        before = ctrl.behaviour.copy()
        batch.run_steps(t, 1)
        out.use[rows, ctrl.behaviour] += 1
        _count_energy(out, batch, bands, energy)
        out.positive += ctrl.out.positive
        out.with_bonus += ctrl.out.trigger & (ctrl.bonus.max(axis=1) > 0)
        now = world.src[:, :, SRC_WINDOW]
        # A release opens a closed window (≤ 0). A rise from −1 to 0 only re-arms the source (the
        # robot left the obstacle, `release_needs_new_hit`): it starts nothing.
        started = np.flatnonzero(((now > 0) & (window <= 0)).any(axis=1))
        out.released[started] += 1
        group = _count_start(out, before[started], ctrl.out.events[started])
        look[t + LOOK_AFTER] = (started, group)
        seen, seen_group = look.pop(t, (started[:0], group[:0]))
        avoiding = ctrl.behaviour[seen] == AVOID
        np.add.at(out.avoiding_by, seen_group[avoiding], 1)
        open_ = (window > 0).any(axis=1) | (now > 0).any(axis=1)
        out.gained += np.where(open_, np.clip(world.energy - energy, 0, None), 0.0)
        window, energy = now.copy(), world.energy.copy()
    return out


def _count_energy(out: Tally, batch: Batch, bands: Categories, before: np.ndarray) -> None:
    """Count this step's energy category by behaviour, an empty battery, dark sources and the
    level's fall from `before`, last step's energy."""
    world, behaviour = batch.world, batch.ctrl.behaviour
    np.add.at(out.by_energy, (_energy_category(world.energy, bands), behaviour), 1)
    out.empty += world.energy <= 0
    out.dark += (world.src[:, :, SRC_ON] == 0).mean(axis=1)
    out.used += np.clip(before - world.energy, 0, None)


def _count_start(out: Tally, before: np.ndarray, events: np.ndarray) -> np.ndarray:
    """Count the releases starting now: `before` is their trials' behaviour before this step,
    `events` their event bits at it. Returns each one's `START_GROUPS` index. The sense step
    opens the window, so the controller's step in the same call already sees the bump and the
    availability that came with it."""
    triggered = (events & EV_TRIGGER) != 0
    group = np.where(before == AVOID, 0, np.where(triggered, 1, 2))
    np.add.at(out.started, group, 1)
    first = group == 1
    out.by_welfare += int((first & ((events & WELFARE_TO_DANGER) != 0)).sum())
    out.by_prediction += int((first & ((events & EV_ENERGY_PREDICTION_MASK) != 0)).sum())
    return group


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
