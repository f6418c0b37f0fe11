"""EB's goal system: the emotion model of Gadanho & Hallam (2001b), **reconstructed**.

The ALEC paper compares EBII with EB (Tables 3 and 5) but describes EB's goal system only in one
paragraph (§3.1): "A mixture of perceptual values and internal values were used in the calculation
of a single multi-dimensional emotional state. This state, in turn, was used to determine the
reinforcement at each time step and significant differences in its value were considered to be
relevant events used to trigger the behavior selection mechanism." The abstract of Gadanho &
Hallam (2001b, Adaptive Behavior 9(1); first page only, https://www.scribd.com/document/354376222)
adds that the model is "a recurrent artificial neural network where emotions both depend on and
influence the perception of the state of the world", with three roles: influencing perception,
providing reinforcement, and determining when to re-evaluate decisions. Spec §6.3 recalls
(unverified) feelings such as hunger, pain, restlessness, temperature, eating, smell, warmth and
proximity, four emotions (happiness, sadness, fear, anger), hormone-like feedback, reinforcement =
± intensity of the dominant emotion, and triggers on significant emotional change. The paper's
equations and constants were not found; **everything below beyond that outline is assumed**
([DEFAULT], `agent.spec.EmotionSpec`).

One step of one trial, in order:

1. Values (energy, welfare, activity): exactly EBII's (`homeostasis.advance_values`), so the
   Q-nets get the same six inputs; the homeostatic states (spec §5.3) are kept too (for the live
   view; their transitions appear in `events` but play no part in EB's φ or triggers).
2. Raw feelings F (all in [0, 1], `agent.spec.FEELINGS` order):
       hunger       = 1 − energy
       pain         = 1 on a step with BUMP (of the previous move), else pain_decay · pain_{t−1}
       restlessness = clip((1 − activity) / restlessness_span, 0, 1)
       eating       = clip((energy_t − energy_{t−1}) / eating_scale, 0, 1)   (0 at t = 0)
       smell        = light intensity I_l;  warmth = energy availability I_a;
       proximity    = obstacle density I_o
   (No "temperature": this simulator has no motor heating.)
3. Perceived feelings, biased by the hormones of the previous step:
       F̃_f = clip(F_f + Σ_e M[f, e] · H_e,  0, 1)        M = EmotionSpec.<e>.hormone
4. Emotions: E_e = clip(b_e + Σ_f W[e, f] · F̃_f, 0, 1)   b, W = EmotionSpec.<e>.bias / .feelings
5. Dominant emotion d = argmax_e E_e (ties to the earlier of happiness, sadness, fear, anger);
   reinforcement φ = +E_d if d is happiness, else −E_d.
6. Hormones: H_e ← max(E_e, hormone_decay · H_e) (rise with the emotion, decay slowly).
7. Trigger (events mode): step 0; or the dominant emotion changed; or the dominant intensity E_d
   changed significantly against the intensities recorded since the last trigger (the footnote 3
   detector `homeostasis.significant`: |x − mean| > tolerance and > ξ · population sd); or, while
   d is not happiness, `unhappy_timeout` steps have passed since the last trigger (like EBII's
   no-progress prediction: without it a steady bad state — pushing a wall — would never trigger).
   In 'interval' mode the fixed schedule replaces these (the TriggerSpec `on_*` flags are EBII's
   and are not used here).
8. `positive` (ALEC II's success signal, should EB ever get rules): happiness became dominant this
   step (it was not at the previous step; never at step 0). `positive_since` as in EBII.
   `r_s` and `r_p` (EBII's Eq. 2 and Eq. 10 terms) are 0.

`emotion_step` is the batched numba kernel (preallocated arrays, no cross-trial reductions);
the tests compare it with the plain-Python one-trial `agent.reference.eb.EmotionReference`.
Checkpoints: `get_state` / `set_state` of an `EmotionState`, next to `homeostasis.get_state`.
This module is a little over 400 lines because it is one kernel, `_emotion_kernel` (steps 1–8
above), with the parameters and state arrays it reads and writes; half of the rest is this
docstring, the only description of the reconstructed model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from agent.events import (
    EV_EMOTION_DOMINANT,
    EV_EMOTION_DOWN,
    EV_EMOTION_TIMEOUT,
    EV_EMOTION_UP,
    EV_TRIGGER,
)
from agent.homeostasis import (
    ACTIVITY,
    ENERGY,
    INITIAL_VALUE,
    N_VARIABLES,
    GoalOut,
    GoalParams,
    GoalState,
    advance_state,
    advance_values,
    goal_params,
    set_trial_rows,
    significant,
    trial_rows,
)
from agent.spec import EMOTIONS, FEELINGS, GoalSpec, TriggerSpec

N_FEELINGS = len(FEELINGS)
N_EMOTIONS = len(EMOTIONS)
HUNGER, PAIN, RESTLESSNESS, EATING, SMELL, WARMTH, PROXIMITY = range(N_FEELINGS)
"""Indices of the feelings, in `agent.spec.FEELINGS` order."""
HAPPINESS, SADNESS, FEAR, ANGER = range(N_EMOTIONS)
"""Indices of the emotions, in `agent.spec.EMOTIONS` order."""

# Float parameters: index of each EmotionSpec field in `EmotionParams.f`.
E_PAIN_DECAY = 0
E_EATING_SCALE = 1
E_RESTLESSNESS_SPAN = 2
E_HORMONE_DECAY = 3
E_TOLERANCE = 4
E_SD = 5
N_EF = 6

# Integer parameters: index in `EmotionParams.i`.
EI_MODE_INTERVAL = 0  # 1 for TriggerSpec.mode == 'interval'
EI_INTERVAL = 1
EI_TIMEOUT = 2  # EmotionSpec.unhappy_timeout (0: off)
N_EI = 3


class EmotionParams(NamedTuple):
    """GoalSpec (with its EmotionSpec) and TriggerSpec packed for the kernel (`emotion_params`)."""

    home: GoalParams
    """EBII's packed parameters, for the shared value dynamics and the category bounds."""
    f: NDArray[np.float64]
    """Float parameters, indexed by the `E_*` constants."""
    i: NDArray[np.int64]
    """Integer parameters, indexed by the `EI_*` constants."""
    bias: NDArray[np.float64]
    """(4,) b_e, EMOTIONS order."""
    w: NDArray[np.float64]
    """(4, 7) W[e, f]: drive of emotion e by perceived feeling f."""
    m: NDArray[np.float64]
    """(7, 4) M[f, e]: bias of feeling f's perception by the hormone of emotion e."""


def emotion_params(goal: GoalSpec, triggers: TriggerSpec) -> EmotionParams:
    """Pack an EB goal spec for `emotion_step`; ValueError unless `goal.model` is 'eb'."""
    if goal.model != "eb":
        raise ValueError(f"model: the emotion system implements 'eb', not {goal.model!r}")
    spec = goal.emotion
    home = goal_params(goal.model_copy(update={"model": "homeostatic"}), triggers)
    f = np.zeros(N_EF, dtype=np.float64)
    f[E_PAIN_DECAY] = spec.pain_decay
    f[E_EATING_SCALE] = spec.eating_scale
    f[E_RESTLESSNESS_SPAN] = spec.restlessness_span
    f[E_HORMONE_DECAY] = spec.hormone_decay
    f[E_TOLERANCE] = spec.intensity_tolerance
    f[E_SD] = spec.intensity_sd
    i = np.zeros(N_EI, dtype=np.int64)
    i[EI_MODE_INTERVAL] = int(triggers.mode == "interval")
    i[EI_INTERVAL] = triggers.interval
    i[EI_TIMEOUT] = spec.unhappy_timeout
    emotions = spec.emotions()
    bias = np.array([e.bias for e in emotions], dtype=np.float64)
    w = np.array([e.feelings.vector() for e in emotions], dtype=np.float64)
    m = np.ascontiguousarray(np.array([e.hormone.vector() for e in emotions]).T)
    for a in (f, i, bias, w, m):
        a.flags.writeable = False
    return EmotionParams(home, f, i, bias, w, m)


# ----------------------------------------------------------------------------------------------
# State
# ----------------------------------------------------------------------------------------------


@dataclass
class EmotionState:
    """What EB carries from one step to the next beyond the `GoalState`, for N trials.

    The `GoalState` keeps the values and states (as in EBII), `last_trigger` and `positive_since`
    (EB's own triggers); EB leaves its `dist` and significance fields at their initial zeros.
    """

    hormone: NDArray[np.float64]
    """(N, 4) hormone levels H_e, EMOTIONS order."""
    emotion: NDArray[np.float64]
    """(N, 4) the last step's emotion intensities E_e."""
    feeling: NDArray[np.float64]
    """(N, 7) the last step's perceived feelings F̃_f, FEELINGS order."""
    dominant: NDArray[np.int64]
    """(N,) the last step's dominant emotion (−1 before step 0)."""
    pain: NDArray[np.float64]
    """(N,) the last step's raw pain."""
    energy_prev: NDArray[np.float64]
    """(N,) the last step's energy (eating is the gain over it)."""
    sig_sum: NDArray[np.float64]
    """(N,) sum of the dominant intensities recorded since the last trigger."""
    sig_sumsq: NDArray[np.float64]
    """(N,) sum of their squares."""
    sig_count: NDArray[np.int64]
    """(N,) how many are recorded (0 before step 0)."""

    @classmethod
    def create(cls, n_trials: int) -> EmotionState:
        """N fresh trials: no hormones, no emotion yet, full energy."""
        return cls(
            hormone=np.zeros((n_trials, N_EMOTIONS)),
            emotion=np.zeros((n_trials, N_EMOTIONS)),
            feeling=np.zeros((n_trials, N_FEELINGS)),
            dominant=np.full(n_trials, -1, dtype=np.int64),
            pain=np.zeros(n_trials),
            energy_prev=np.full(n_trials, INITIAL_VALUE),
            sig_sum=np.zeros(n_trials),
            sig_sumsq=np.zeros(n_trials),
            sig_count=np.zeros(n_trials, dtype=np.int64),
        )


def get_state(es: EmotionState, i: int) -> dict[str, np.ndarray]:
    """A copy of trial i's emotion state, one array per `EmotionState` field (for checkpoints)."""
    return trial_rows(es, i)


def set_state(es: EmotionState, i: int, d: dict[str, np.ndarray]) -> None:
    """Overwrite trial i's emotion state with a `get_state` dict (exact round trip)."""
    set_trial_rows(es, i, d, "emotion state")


# ----------------------------------------------------------------------------------------------
# The batched kernel
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _clip01(x: float) -> float:
    return min(1.0, max(0.0, x))


@njit(cache=True)
def _emotion_kernel(
    hf: NDArray[np.float64],
    f: NDArray[np.float64],
    ip: NDArray[np.int64],
    bias: NDArray[np.float64],
    w: NDArray[np.float64],
    m: NDArray[np.float64],
    t: int,
    energy: NDArray[np.float64],
    bump: NDArray[np.bool_],
    disp_mm: NDArray[np.float64],
    light: NDArray[np.float64],
    obstacle: NDArray[np.float64],
    avail: NDArray[np.float64],
    value: NDArray[np.float64],
    state: NDArray[np.int64],
    last_trigger: NDArray[np.int64],
    pos_since: NDArray[np.bool_],
    hormone: NDArray[np.float64],
    emotion: NDArray[np.float64],
    feeling: NDArray[np.float64],
    dominant: NDArray[np.int64],
    pain: NDArray[np.float64],
    energy_prev: NDArray[np.float64],
    sig_sum: NDArray[np.float64],
    sig_sumsq: NDArray[np.float64],
    sig_count: NDArray[np.int64],
    out_phi: NDArray[np.float64],
    out_trigger: NDArray[np.bool_],
    out_positive: NDArray[np.bool_],
    out_positive_since: NDArray[np.bool_],
    out_events: NDArray[np.int32],
    out_r_s: NDArray[np.float64],
    out_r_p: NDArray[np.float64],
) -> None:
    """One EB step for every trial; see the module docstring for the order."""
    tol = f[E_TOLERANCE]
    xi = f[E_SD]
    lam = f[E_HORMONE_DECAY]
    timeout = ip[EI_TIMEOUT]
    interval_mode = ip[EI_MODE_INTERVAL] != 0
    for i in range(energy.shape[0]):
        # 1. Values (EBII's dynamics) and homeostatic states (informational).
        advance_values(hf, t, i, energy[i], bump[i], disp_mm[i], value)
        events = 0
        for h in range(N_VARIABLES):
            kind = advance_state(hf, value, state, i, h)[2]
            if kind >= 0:
                events |= 1 << (4 * h + kind)

        # 2. Raw feelings.
        e_now = value[i, ENERGY]
        p = 1.0 if (t > 0 and bump[i]) else f[E_PAIN_DECAY] * pain[i]
        eat = 0.0
        if t > 0:
            eat = _clip01((e_now - energy_prev[i]) / f[E_EATING_SCALE])
        feeling[i, HUNGER] = _clip01(1.0 - e_now)
        feeling[i, PAIN] = p
        feeling[i, RESTLESSNESS] = _clip01((1.0 - value[i, ACTIVITY]) / f[E_RESTLESSNESS_SPAN])
        feeling[i, EATING] = eat
        feeling[i, SMELL] = light[i]
        feeling[i, WARMTH] = avail[i]
        feeling[i, PROXIMITY] = obstacle[i]

        # 3. Perception biased by the previous step's hormones.
        for k in range(N_FEELINGS):
            x = feeling[i, k]
            for e in range(N_EMOTIONS):
                x += m[k, e] * hormone[i, e]
            feeling[i, k] = _clip01(x)

        # 4–5. Emotions, the dominant one, φ.
        d = 0
        best = 0.0
        for e in range(N_EMOTIONS):
            a = bias[e]
            for k in range(N_FEELINGS):
                a += w[e, k] * feeling[i, k]
            a = _clip01(a)
            emotion[i, e] = a
            if e == 0 or a > best:
                d = e
                best = a
        phi = best if d == HAPPINESS else -best

        # 6. Hormones.
        for e in range(N_EMOTIONS):
            hormone[i, e] = max(emotion[i, e], lam * hormone[i, e])

        # 7. Trigger.
        d_prev = dominant[i]
        if d_prev >= 0 and d != d_prev:
            events |= EV_EMOTION_DOMINANT
        direction = significant(best, sig_sum[i], sig_sumsq[i], sig_count[i], tol, xi)
        if direction > 0:
            events |= EV_EMOTION_UP
        elif direction < 0:
            events |= EV_EMOTION_DOWN
        since = t - last_trigger[i]
        if timeout > 0 and d != HAPPINESS and since > 0 and since % timeout == 0:
            events |= EV_EMOTION_TIMEOUT
        if interval_mode:
            trig = t % ip[EI_INTERVAL] == 0
        else:
            trig = (
                t == 0
                or (
                    events
                    & (EV_EMOTION_DOMINANT | EV_EMOTION_UP | EV_EMOTION_DOWN | EV_EMOTION_TIMEOUT)
                )
                != 0
            )
        if trig:
            events |= EV_TRIGGER

        # 8. Outputs and bookkeeping.
        positive = d == HAPPINESS and d_prev >= 0 and d_prev != HAPPINESS
        since_any = pos_since[i] or positive
        out_phi[i] = phi
        out_trigger[i] = trig
        out_positive[i] = positive
        out_positive_since[i] = since_any
        out_events[i] = events
        out_r_s[i] = 0.0
        for h in range(N_VARIABLES):
            out_r_p[i, h] = 0.0
        dominant[i] = d
        pain[i] = p
        energy_prev[i] = e_now
        if trig:
            last_trigger[i] = t
            pos_since[i] = False
            sig_sum[i] = best
            sig_sumsq[i] = best * best
            sig_count[i] = 1
        else:
            pos_since[i] = since_any
            sig_sum[i] += best
            sig_sumsq[i] += best * best
            sig_count[i] += 1


def emotion_step(
    params: EmotionParams,
    gs: GoalState,
    es: EmotionState,
    t: int,
    energy: NDArray[np.float64],
    bump: NDArray[np.bool_],
    disp_mm: NDArray[np.float64],
    light: NDArray[np.float64],
    obstacle: NDArray[np.float64],
    avail: NDArray[np.float64],
    out: GoalOut,
) -> None:
    """Advance EB's goal system of all N trials by step t (0-based, the same for every trial).

    Inputs as `goals.goal_step`, plus obstacle density I_o (the proximity feeling). Updates `gs`
    and `es` in place and overwrites `out`. Dtypes must match the annotations.
    """
    _emotion_kernel(
        params.home.f,
        params.f,
        params.i,
        params.bias,
        params.w,
        params.m,
        t,
        energy,
        bump,
        disp_mm,
        light,
        obstacle,
        avail,
        gs.value,
        gs.state,
        gs.last_trigger,
        gs.positive_since,
        es.hormone,
        es.emotion,
        es.feeling,
        es.dominant,
        es.pain,
        es.energy_prev,
        es.sig_sum,
        es.sig_sumsq,
        es.sig_count,
        out.phi,
        out.trigger,
        out.positive,
        out.positive_since,
        out.events,
        out.r_s,
        out.r_p,
    )
