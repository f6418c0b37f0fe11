"""EB's goal system of one trial in plain Python (`EmotionReference`): the specification the
batched kernel `agent.eb.emotion_step` is tested against, and the naive benchmark's (`lab.bench`).
Same step order and semantics as the `agent.eb` module docstring.
"""

from __future__ import annotations

import math

import numpy as np

from agent.eb import HAPPINESS, N_EMOTIONS, N_FEELINGS
from agent.events import (
    EV_EMOTION_DOMINANT,
    EV_EMOTION_DOWN,
    EV_EMOTION_TIMEOUT,
    EV_EMOTION_UP,
    EV_TRIGGER,
    transition_bit,
)
from agent.homeostasis import ACTIVITY, ENERGY, INITIAL_VALUE, N_VARIABLES
from agent.reference.goals import TRANSITION_KIND, GoalReference, StepResult
from agent.spec import GoalSpec, TriggerSpec


def _clip(x: float) -> float:
    return min(1.0, max(0.0, x))


class EmotionReference:
    """EB's goal system of one trial in plain Python: the specification the kernel is tested
    against. Reads the GoalSpec / TriggerSpec directly. The values and states come from EBII's
    own reference (`GoalReference.advance_homeostasis`); its `last_trigger` and
    `positive_since` hold EB's, so `goal_state_dict` matches `goals.get_state` of the kernel."""

    def __init__(self, goal: GoalSpec, triggers: TriggerSpec) -> None:
        self.goal = goal
        self.spec = goal.emotion
        self.triggers = triggers
        self.home = GoalReference(goal, triggers)
        emotions = self.spec.emotions()
        self.bias = [e.bias for e in emotions]
        self.w = [list(e.feelings.vector()) for e in emotions]
        self.m = [
            [emotions[e].hormone.vector()[k] for e in range(N_EMOTIONS)] for k in range(N_FEELINGS)
        ]
        self.hormone = [0.0] * N_EMOTIONS
        self.emotion = [0.0] * N_EMOTIONS
        self.feeling = [0.0] * N_FEELINGS
        self.dominant = -1
        self.pain = 0.0
        self.energy_prev = INITIAL_VALUE
        self.sig_sum = 0.0
        self.sig_sumsq = 0.0
        self.sig_count = 0

    @property
    def value(self) -> list[float]:
        """The homeostatic values (energy, welfare, activity), as `GoalReference.value`."""
        return self.home.value

    def goal_state_dict(self) -> dict[str, np.ndarray]:
        """The `GoalState` part of this trial's state, in the format of `goals.get_state`."""
        return self.home.state_dict()

    def state_dict(self) -> dict[str, np.ndarray]:
        """The `EmotionState` part, in the format of `get_state`."""
        return {
            "hormone": np.array(self.hormone, dtype=np.float64),
            "emotion": np.array(self.emotion, dtype=np.float64),
            "feeling": np.array(self.feeling, dtype=np.float64),
            "dominant": np.array(self.dominant, dtype=np.int64),
            "pain": np.array(self.pain, dtype=np.float64),
            "energy_prev": np.array(self.energy_prev, dtype=np.float64),
            "sig_sum": np.array(self.sig_sum, dtype=np.float64),
            "sig_sumsq": np.array(self.sig_sumsq, dtype=np.float64),
            "sig_count": np.array(self.sig_count, dtype=np.int64),
        }

    def load_state_dicts(self, goal_d: dict[str, np.ndarray], d: dict[str, np.ndarray]) -> None:
        """Restore a `goal_state_dict` and a `state_dict`."""
        self.home.load_state_dict(goal_d)
        self.hormone = [float(x) for x in d["hormone"]]
        self.emotion = [float(x) for x in d["emotion"]]
        self.feeling = [float(x) for x in d["feeling"]]
        self.dominant = int(d["dominant"])
        self.pain = float(d["pain"])
        self.energy_prev = float(d["energy_prev"])
        self.sig_sum = float(d["sig_sum"])
        self.sig_sumsq = float(d["sig_sumsq"])
        self.sig_count = int(d["sig_count"])

    def significant(self, x: float) -> int:
        """[PAPER fn 3 detector] +1 / −1 / 0: x against the intensities since the last trigger."""
        n = self.sig_count
        if n == 0:
            return 0
        mean = self.sig_sum / n
        sd = math.sqrt(max(0.0, self.sig_sumsq / n - mean * mean))
        diff = x - mean
        if abs(diff) > self.spec.intensity_tolerance and abs(diff) > self.spec.intensity_sd * sd:
            return 1 if diff > 0 else -1
        return 0

    def step(
        self,
        t: int,
        energy: float,
        bump: bool,
        disp_mm: float,
        light: float,
        obstacle: float,
        avail: float,
    ) -> StepResult:
        """Advance this trial by step t; the arguments are one trial's `emotion_step` inputs."""
        s = self.spec
        home = self.home

        # 1. Values and states (EBII's reference code).
        old, new = home.advance_homeostasis(t, energy, bump, disp_mm)
        events = 0
        for h in range(N_VARIABLES):
            if new[h] != old[h]:
                events |= transition_bit(h, TRANSITION_KIND[(old[h], new[h])])

        # 2. Raw feelings.
        e_now = home.value[ENERGY]
        pain = 1.0 if (t > 0 and bump) else s.pain_decay * self.pain
        eating = _clip((e_now - self.energy_prev) / s.eating_scale) if t > 0 else 0.0
        raw = [
            _clip(1.0 - e_now),
            pain,
            _clip((1.0 - home.value[ACTIVITY]) / s.restlessness_span),
            eating,
            light,
            avail,
            obstacle,
        ]

        # 3. Perception biased by the previous hormones.
        felt = []
        for k in range(N_FEELINGS):
            x = raw[k]
            for e in range(N_EMOTIONS):
                x += self.m[k][e] * self.hormone[e]
            felt.append(_clip(x))

        # 4–5. Emotions, dominant, φ.
        emo = []
        for e in range(N_EMOTIONS):
            a = self.bias[e]
            for k in range(N_FEELINGS):
                a += self.w[e][k] * felt[k]
            emo.append(_clip(a))
        best = max(emo)
        d = emo.index(best)  # the first maximum
        phi = best if d == HAPPINESS else -best

        # 6. Hormones.
        self.hormone = [max(emo[e], s.hormone_decay * self.hormone[e]) for e in range(N_EMOTIONS)]

        # 7. Trigger.
        d_prev = self.dominant
        if d_prev >= 0 and d != d_prev:
            events |= EV_EMOTION_DOMINANT
        direction = self.significant(best)
        events |= EV_EMOTION_UP if direction > 0 else EV_EMOTION_DOWN if direction < 0 else 0
        since = t - home.last_trigger
        if (
            s.unhappy_timeout > 0
            and d != HAPPINESS
            and since > 0
            and since % s.unhappy_timeout == 0
        ):
            events |= EV_EMOTION_TIMEOUT
        emotional = EV_EMOTION_DOMINANT | EV_EMOTION_UP | EV_EMOTION_DOWN | EV_EMOTION_TIMEOUT
        if self.triggers.mode == "interval":
            trigger = t % self.triggers.interval == 0
        else:
            trigger = t == 0 or bool(events & emotional)
        events |= EV_TRIGGER if trigger else 0

        # 8. Bookkeeping.
        positive = d == HAPPINESS and d_prev >= 0 and d_prev != HAPPINESS
        positive_since = home.positive_since or positive
        home.positive_since = positive_since and not trigger
        self.feeling, self.emotion, self.dominant = felt, emo, d
        self.pain, self.energy_prev = pain, e_now
        if trigger:
            home.last_trigger = t
            self.sig_sum, self.sig_sumsq, self.sig_count = best, best * best, 1
        else:
            self.sig_sum += best
            self.sig_sumsq += best * best
            self.sig_count += 1
        return StepResult(phi, trigger, positive, positive_since, events, 0.0, (0.0, 0.0, 0.0))
