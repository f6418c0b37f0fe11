"""A deterministic re-simulation of one trial, stepped at watchable speed (no viser here).

    replay = Replay(exp, trial=3, blob=source.checkpoint(exp_id, 3, period=9))
    replay.advance(30)            # steps (10 + 0)·period … +29, exactly what the worker computed
    replay.t, replay.world.x[0]   # the step index reached and the pose
    replay.completed              # indicators of every period replayed to its end

A checkpoint of period p holds the state at the end of period p, so the replay continues at step
(p + 1) · period; without a blob it is the trial from step 0. Each step is the runner's own hot
loop (`Batch.run_steps(t, 1)`) with the runner's own per-period accumulators, so a replayed
period's indicators are bit-identical to the stored ones.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from agent.controller import BatchController
from agent.events import EV_TRIGGER, describe_events
from agent.spec import BEHAVIOURS, INPUTS
from lab import accumulators as ind
from lab.runner import Batch, PeriodRecord
from lab.spec import ExperimentSpec
from sim.world import BatchWorld

TRAIL_STEPS = 600
"""Positions kept for the fading trail (steps, whatever the speed)."""
EVENT_LOG = 40
"""Trigger events kept for the event log."""


@dataclass(frozen=True)
class TriggerEvent:
    """One trigger step: what fired it and what was chosen."""

    t: int
    events: tuple[str, ...]
    """`describe_events` of the step's mask, without the bare 'trigger' flag."""
    behaviour: str
    """The behaviour selected at this step."""
    previous: str
    """The behaviour that ran until this step."""


@dataclass(frozen=True)
class Snapshot:
    """What the panels show of the replay at one instant."""

    t: int
    """Steps done (the index of the next step)."""
    period: int
    pose: tuple[float, float, float]
    """x, y (mm, Michel's frame), α (rad)."""
    energy: float
    bump: bool
    behaviour: str
    since_trigger: int
    values: tuple[float, ...]
    """Energy, welfare, activity."""
    states: tuple[int, ...]
    """Their states: 0 Target, 1 Recovery, 2 Danger."""
    phi: float
    """This step's well-being."""
    q: tuple[float, ...]
    """Q-values at the last decision, BEHAVIOURS order."""
    bonus: tuple[float, ...]
    """Rule bonus at the last decision."""
    inputs: dict[str, float]
    """The six state inputs now."""


class Replay:
    """One trial of `exp` in a batch of one, from a checkpoint or from step 0."""

    def __init__(self, exp: ExperimentSpec, trial: int, blob: bytes | None = None) -> None:
        self.exp = exp
        self.trial = trial
        self.batch = Batch(exp, [trial])
        self.start_period = -1 if blob is None else self.batch.restore(0, blob)
        """The checkpoint's period (−1: from step 0)."""
        self.t = (self.start_period + 1) * exp.period
        """Index of the next step to run (= steps done since the trial's start)."""
        self.batch.next_period = self.start_period + 1
        ind.reset(self.batch.acc)
        self.stepped = False
        """At least one step ran (before that, sensor readings are not yet valid)."""
        self.trail = np.full((TRAIL_STEPS, 2), np.nan)
        self._trail_i = 0
        self._trail_n = 0
        self._push_trail()
        self.events: deque[TriggerEvent] = deque(maxlen=EVENT_LOG)
        self.completed: list[PeriodRecord] = []
        """Indicators of the periods replayed to their end, in order."""
        self.triggers = 0
        """Trigger steps seen by this replay."""

    # --- the live objects ---------------------------------------------------------------------

    @property
    def world(self) -> BatchWorld:
        return self.batch.world

    @property
    def ctrl(self) -> BatchController:
        return self.batch.ctrl

    @property
    def done(self) -> bool:
        """The trial's last step has run."""
        return self.t >= self.exp.steps

    @property
    def period(self) -> int:
        """The period the next step belongs to."""
        return min(self.t, self.exp.steps - 1) // self.exp.period

    # --- stepping -----------------------------------------------------------------------------

    def advance(self, n: int) -> int:
        """Run up to n steps (stops at the trial's end); returns how many ran."""
        ran = 0
        batch, ctrl, period = self.batch, self.batch.ctrl, self.exp.period
        while ran < n and self.t < self.exp.steps:
            before = int(ctrl.behaviour[0])
            batch.run_steps(self.t, 1)
            self.t += 1
            ran += 1
            self._push_trail()
            if ctrl.out.trigger[0]:
                self._log_trigger(before)
            if self.t % period == 0:  # a period ended: the runner's own record of it
                p = self.t // period - 1
                self.completed.extend(batch.records(p))
                ind.reset(batch.acc)
                batch.next_period = p + 1
        if ran:
            self.stepped = True
        return ran

    def _log_trigger(self, before: int) -> None:
        self.triggers += 1
        mask = int(self.ctrl.out.events[0]) & ~EV_TRIGGER
        now = int(self.ctrl.behaviour[0])
        self.events.append(
            TriggerEvent(
                self.t - 1, tuple(describe_events(mask)), BEHAVIOURS[now], BEHAVIOURS[before]
            )
        )

    def _push_trail(self) -> None:
        w = self.batch.world
        self.trail[self._trail_i] = (w.x[0], w.y[0])
        self._trail_i = (self._trail_i + 1) % TRAIL_STEPS
        self._trail_n = min(self._trail_n + 1, TRAIL_STEPS)

    def trail_points(self) -> np.ndarray:
        """(k, 2) the last k ≤ TRAIL_STEPS positions, oldest first (mm, Michel's frame)."""
        n, i = self._trail_n, self._trail_i
        if n < TRAIL_STEPS:
            return self.trail[:n].copy()
        return np.concatenate([self.trail[i:], self.trail[:i]])

    # --- introspection ------------------------------------------------------------------------

    def inputs(self) -> np.ndarray:
        """The six state inputs now (`agent.spec.INPUTS` order)."""
        return np.asarray(self.ctrl.current_inputs(0, self.world.obs))

    def rules(self) -> list[dict[str, object]] | None:
        """The rule set, `matches` against the current state (None without rules)."""
        return self.ctrl.rule_set(0, self.inputs())

    def snapshot(self) -> Snapshot:
        """The numbers the panels show, as plain Python values."""
        w, c = self.world, self.ctrl
        x = self.inputs()
        return Snapshot(
            t=self.t,
            period=self.period,
            pose=(float(w.x[0]), float(w.y[0]), float(w.a[0])),
            energy=float(w.energy[0]),
            bump=bool(w.bump[0]),
            behaviour=BEHAVIOURS[int(c.behaviour[0])],
            since_trigger=int(c.since_trigger(self.t - 1)[0]),  # self.t is the next step
            values=tuple(float(v) for v in c.gs.value[0]),
            states=tuple(int(s) for s in c.gs.state[0]),
            phi=float(c.out.phi[0]),
            q=tuple(float(v) for v in c.q[0]),
            bonus=tuple(float(v) for v in c.bonus[0]),
            inputs=dict(zip(INPUTS, (float(v) for v in x), strict=True)),
        )
