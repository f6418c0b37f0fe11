"""ALEC's goal system of one trial in plain Python (`GoalReference`): the specification the
batched kernel `agent.goals.goal_step` is tested against, and the naive benchmark's goal system
(`lab.bench`). Same step order and semantics as the `agent.goals` module docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.events import (
    EV_AVAIL_DOWN,
    EV_AVAIL_SIGNIFICANT,
    EV_AVAIL_UP,
    EV_LIGHT_DOWN,
    EV_LIGHT_SIGNIFICANT,
    EV_LIGHT_UP,
    EV_NO_PROGRESS,
    EV_TRIGGER,
    K_DANGER_TO_RECOVERY,
    K_TARGET_TO_RECOVERY,
    K_TO_DANGER,
    K_TO_TARGET,
    transition_bit,
)
from agent.homeostasis import (
    ACCEPTABLE,
    ACTIVITY,
    AVAILABILITY,
    DANGER,
    DANGEROUS,
    DEFICIENT,
    ENERGY,
    INITIAL_VALUE,
    LIGHT,
    LIGHT_PREDICTION_DIVISOR,
    N_SIGNALS,
    N_VARIABLES,
    NO_PROGRESS_PREDICTION,
    OPTIMAL,
    P_DECREASE,
    RECOVERY,
    TARGET,
    WELFARE,
)
from agent.spec import VARIABLES, Categories, GoalSpec, TriggerSpec

NEXT_STATE: dict[tuple[int, int], int] = {
    # [spec §5.3] (current state, value category) → next state.
    (TARGET, OPTIMAL): TARGET,
    (TARGET, ACCEPTABLE): TARGET,
    (TARGET, DEFICIENT): RECOVERY,
    (TARGET, DANGEROUS): DANGER,
    (RECOVERY, OPTIMAL): TARGET,
    (RECOVERY, ACCEPTABLE): RECOVERY,
    (RECOVERY, DEFICIENT): RECOVERY,
    (RECOVERY, DANGEROUS): DANGER,
    (DANGER, OPTIMAL): TARGET,
    (DANGER, ACCEPTABLE): RECOVERY,
    (DANGER, DEFICIENT): RECOVERY,
    (DANGER, DANGEROUS): DANGER,
}


TRANSITION_KIND: dict[tuple[int, int], int] = {
    # [PAPER Table 1] (old state, new state) → row of the c_t table, for changed states.
    (RECOVERY, TARGET): K_TO_TARGET,
    (DANGER, TARGET): K_TO_TARGET,
    (TARGET, DANGER): K_TO_DANGER,
    (RECOVERY, DANGER): K_TO_DANGER,
    (TARGET, RECOVERY): K_TARGET_TO_RECOVERY,
    (DANGER, RECOVERY): K_DANGER_TO_RECOVERY,
}


@dataclass
class StepResult:
    """The outputs of one `GoalReference.step` (the fields of `GoalOut` for one trial)."""

    phi: float
    trigger: bool
    positive: bool
    positive_since: bool
    events: int
    r_s: float
    r_p: tuple[float, float, float]


class GoalReference:
    """The goal system of one trial in plain Python: the specification the kernel is tested against.

    Reads GoalSpec / TriggerSpec directly (not the packed parameters). The significance histories
    are kept as running sums like the kernel's so the two agree bit for bit; the tests check them
    against mean and std recomputed from the full list of values.
    """

    def __init__(self, goal: GoalSpec, triggers: TriggerSpec) -> None:
        self.goal = goal
        self.triggers = triggers
        self.cats: list[Categories] = [goal.energy, goal.welfare, goal.activity]
        self.weights = goal.weights()
        self.value = [INITIAL_VALUE] * N_VARIABLES
        self.state = [TARGET] * N_VARIABLES
        self.dist = [0.0] * N_VARIABLES
        self.sig_sum = [0.0] * N_SIGNALS
        self.sig_sumsq = [0.0] * N_SIGNALS
        self.sig_count = [0] * N_SIGNALS
        self.last_trigger = -1
        self.positive_since = False

    def state_dict(self) -> dict[str, np.ndarray]:
        """This trial's state in the format of `get_state`."""
        return {
            "value": np.array(self.value, dtype=np.float64),
            "state": np.array(self.state, dtype=np.int64),
            "dist": np.array(self.dist, dtype=np.float64),
            "sig_sum": np.array(self.sig_sum, dtype=np.float64),
            "sig_sumsq": np.array(self.sig_sumsq, dtype=np.float64),
            "sig_count": np.array(self.sig_count, dtype=np.int64),
            "last_trigger": np.array(self.last_trigger, dtype=np.int64),
            "positive_since": np.array(self.positive_since, dtype=np.bool_),
        }

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        """Restore a `state_dict` / `get_state` dict."""
        self.value = [float(x) for x in d["value"]]
        self.state = [int(x) for x in d["state"]]
        self.dist = [float(x) for x in d["dist"]]
        self.sig_sum = [float(x) for x in d["sig_sum"]]
        self.sig_sumsq = [float(x) for x in d["sig_sumsq"]]
        self.sig_count = [int(x) for x in d["sig_count"]]
        self.last_trigger = int(d["last_trigger"])
        self.positive_since = bool(d["positive_since"])

    def category(self, h: int, v: float) -> int:
        """[PAPER Table 2] the category of value v of variable h."""
        c = self.cats[h]
        if v >= c.optimal:
            return OPTIMAL
        if v >= c.acceptable:
            return ACCEPTABLE
        if v >= c.deficient:
            return DEFICIENT
        return DANGEROUS

    def c_t(self, old: int, new: int) -> float:
        """[PAPER Table 1] the state-transition coefficient c_t(s_h)."""
        g = self.goal
        if old == new:
            return 0.0
        if new == TARGET:
            return g.c_t_to_target
        if new == DANGER:
            return g.c_t_to_danger
        if old == TARGET:
            return g.c_t_target_to_recovery
        return g.c_t_danger_to_recovery

    def significant(self, k: int, x: float) -> int:
        """[PAPER fn 3] +1 / −1 / 0: x against the values of signal k since the last trigger."""
        n = self.sig_count[k]
        if n == 0:
            return 0
        mean = self.sig_sum[k] / n
        std = math.sqrt(max(0.0, self.sig_sumsq[k] / n - mean * mean))
        diff = x - mean
        if abs(diff) > self.goal.significance_tolerance and abs(diff) > (
            self.goal.significance_sd * std
        ):
            return 1 if diff > 0 else -1
        return 0

    @staticmethod
    def p(x: float, direction: int) -> float:
        """[PAPER Eq. 10]."""
        return x if direction > 0 else P_DECREASE * (1.0 - x)

    def advance_homeostasis(
        self, t: int, energy: float, bump: bool, disp_mm: float
    ) -> tuple[list[int], list[int]]:
        """Steps 1–2 of `step`: the values (spec §5.4) and states (spec §5.3) of the three
        variables; returns the (old, new) states. Shared with EB's `EmotionReference`."""
        g = self.goal
        self.value[ENERGY] = energy
        if t > 0:
            w, a = self.value[WELFARE], self.value[ACTIVITY]
            w = max(0.0, w - g.welfare_bump_drop) if bump else min(1.0, w + g.welfare_recovery)
            if disp_mm >= g.activity_move_mm:
                a = min(1.0, a + g.activity_gain)
            else:
                a = max(0.0, a - g.activity_loss)
            self.value[WELFARE], self.value[ACTIVITY] = w, a
        old = list(self.state)
        new = [NEXT_STATE[(old[h], self.category(h, self.value[h]))] for h in range(3)]
        self.state = new
        return old, new

    def step(
        self, t: int, energy: float, bump: bool, disp_mm: float, light: float, avail: float
    ) -> StepResult:
        """Advance this trial by step t; the arguments are one trial's `goal_step` inputs."""
        g = self.goal
        in_h = [v in g.variables for v in VARIABLES]

        # 1–2. Values, states and state changes.
        old, new = self.advance_homeostasis(t, energy, bump, disp_mm)
        events = 0
        for h in range(N_VARIABLES):
            if new[h] != old[h]:
                events |= transition_bit(h, TRANSITION_KIND[(old[h], new[h])])
        changed = new != old
        positive = any(
            n != o and (n == TARGET or o == DANGER) for o, n in zip(old, new, strict=True)
        )
        sum_ct = 0.0
        for h in range(N_VARIABLES):
            if in_h[h]:
                sum_ct += self.c_t(old[h], new[h]) * self.weights[h]

        # 3. r_s (Eq. 2–4).
        d = [max(0.0, self.cats[h].optimal - self.value[h]) for h in range(N_VARIABLES)]
        h_minus = [
            h for h in range(N_VARIABLES) if in_h[h] and new[h] != TARGET and d[h] >= self.dist[h]
        ]
        dn = [d[h] / self.cats[h].optimal if self.cats[h].optimal > 0 else 0.0 for h in range(3)]
        r_s = 1.0 if not h_minus else -max(dn[h] * self.weights[h] for h in h_minus)
        self.dist = d

        # 4. Significance and predictions.
        dir_l = (
            self.significant(LIGHT, light) if self.sig_count[LIGHT] >= g.light_min_history else 0
        )
        dir_a = self.significant(AVAILABILITY, avail)
        events |= EV_LIGHT_SIGNIFICANT if dir_l else 0
        events |= EV_AVAIL_SIGNIFICANT if dir_a else 0
        rp_e, energy_prediction = 0.0, False
        if self.value[ENERGY] < g.energy.optimal:
            if dir_a:
                rp_e, energy_prediction = self.p(avail, dir_a), True
                events |= EV_AVAIL_UP if dir_a > 0 else EV_AVAIL_DOWN
            elif dir_l and light > g.light_prediction_min:
                rp_e, energy_prediction = self.p(light, dir_l) / LIGHT_PREDICTION_DIVISOR, True
                events |= EV_LIGHT_UP if dir_l > 0 else EV_LIGHT_DOWN
        since = t - self.last_trigger
        activity_prediction = (
            self.value[ACTIVITY] < g.activity.optimal
            and since > 0
            and since % g.no_progress_interval == 0
        )
        rp_a = NO_PROGRESS_PREDICTION if activity_prediction else 0.0
        events |= EV_NO_PROGRESS if activity_prediction else 0

        # 5. φ and trigger.
        sum_rp = 0.0
        if in_h[ENERGY]:
            sum_rp += rp_e * self.weights[ENERGY]
        if in_h[ACTIVITY]:
            sum_rp += rp_a * self.weights[ACTIVITY]
        phi = g.c_s * r_s + sum_ct + g.c_p * sum_rp
        tr = self.triggers
        if tr.mode == "interval":
            trigger = t % tr.interval == 0
        else:
            trigger = (
                t == 0
                or (changed and tr.on_state_change)
                or (energy_prediction and tr.on_energy_prediction)
                or (activity_prediction and tr.on_activity_prediction)
            )
        events |= EV_TRIGGER if trigger else 0

        # 6. Bookkeeping.
        positive_since = self.positive_since or positive
        self.positive_since = positive_since and not trigger
        for k, x in ((LIGHT, light), (AVAILABILITY, avail)):
            if trigger:
                self.sig_sum[k], self.sig_sumsq[k], self.sig_count[k] = x, x * x, 1
            else:
                self.sig_sum[k] += x
                self.sig_sumsq[k] += x * x
                self.sig_count[k] += 1
        if trigger:
            self.last_trigger = t
        return StepResult(phi, trigger, positive, positive_since, events, r_s, (rp_e, 0.0, rp_a))
