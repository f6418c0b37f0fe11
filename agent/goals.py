"""The EBII goal system (ALEC's "emotion system"): homeostasis, well-being φ, predictions, triggers.

Paper §3.1 and §5.2 (Eq. 1–4, Eq. 10, Tables 1–2, footnote 3); spec §5, §8 and §9.1 step 3.

Two implementations of one step, compared by the tests:

- `goal_step` advances N trials in lockstep with one compiled kernel (`_goal_kernel`) on the
  preallocated arrays of a `GoalState` and a `GoalOut`; nothing is allocated per step and no value
  of one trial ever reaches another (no cross-trial reductions).
- `GoalReference` is a plain-Python, one-trial version written for reading, not for speed.

One step of one trial, in order (spec §9.1 step 3):

1. Values: energy comes from the simulator; welfare and activity follow the spec §5.4 dynamics from
   the previous move's BUMP and displacement (not at t = 0: there was no previous move).
2. Categories (Table 2) and states (spec §5.3 hysteresis); state-change events and c_t (Table 1).
3. r_s (Eq. 2–4) from the distances d(v_h) to the optimal band and whether they decreased.
4. Significance tests (footnote 3) of light intensity I_l and energy availability I_a against the
   values recorded since the last trigger; predictions r_p (Eq. 10, §5.2).
5. φ (Eq. 1) and the trigger flag (spec §5.8 / TriggerSpec).
6. Bookkeeping: the significance histories restart with the current value on a trigger step
   (spec §9.1 step 4d) and otherwise grow by it; the last trigger step; the positive-transition
   flag of LEC's interval criterion.

Semantic decisions where the paper and spec leave room (see also each function's docstring):

- "Did not decrease in the last step" (Eq. 4) is d_t ≥ d_{t−1}; before step 0 every variable is
  taken at its initial value 1.0 (d = 0), all states Target [PAPER §5.3 "fully recharged, all
  state values reset"].
- Predictions are made only while the predicted variable's value is below its optimal band
  [PAPER §3.1]; a significant change without a prediction is no event and does not trigger.
- The no-progress prediction fires when a positive multiple of `no_progress_interval` steps has
  passed since the last trigger (while activity is not optimal). When it triggers, this is "every
  interval steps while activity stays low"; when it does not (switch ablations) it still recurs
  at that regular interval instead of firing on every step after the first interval.
- Positive transitions (ALEC II success) are counted over all three variables, whether or not
  they are in H: H only selects the terms of φ (Eq. 1), and triggers also come from every
  variable (spec D23).
- d(v_h) = max(0, optimal_h − v_h) and d_h^max = optimal_h (the distance from v = 0), from the
  GoalSpec category bounds (spec §5.5 [INFERRED]).
- The goal system clears its own significance histories on trigger steps (spec §9.1 step 4d);
  the runner does nothing. A value is recorded whether or not it was significant, so when a
  prediction does not trigger (switch ablations) a binary I_a step stays significant for a few
  more steps, each adding its prediction to φ — the literal reading of footnote 3 and spec §5.6.
- In 'interval' mode with interval ≤ no_progress_interval (Random and LEC: 35 ≤ 50) the
  no-progress prediction can never fire: a trigger always comes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from agent.spec import VARIABLES, Categories, GoalSpec, TriggerSpec

# ----------------------------------------------------------------------------------------------
# Codes and paper constants
# ----------------------------------------------------------------------------------------------

N_VARIABLES = len(VARIABLES)
ENERGY, WELFARE, ACTIVITY = 0, 1, 2
"""Indices of the homeostatic variables, in `agent.spec.VARIABLES` order."""

SIGNALS = ("light", "availability")
"""The perceptual values watched by the significance detector (footnote 3), in array order."""
LIGHT, AVAILABILITY = 0, 1
N_SIGNALS = len(SIGNALS)

TARGET, RECOVERY, DANGER = 0, 1, 2
"""State codes of a homeostatic variable [PAPER §3.1]."""
STATE_NAMES = ("target", "recovery", "danger")

OPTIMAL, ACCEPTABLE, DEFICIENT, DANGEROUS = 0, 1, 2, 3
"""Value categories of a homeostatic variable [PAPER Table 2]."""
CATEGORY_NAMES = ("optimal", "acceptable", "deficient", "dangerous")

INITIAL_VALUE = 1.0
"""[PAPER §5.3] every trial starts with a fully recharged robot, all state values reset (spec §9);
welfare and activity start at 1.0 as well (spec §5.4)."""

P_DECREASE = -0.5
"""[PAPER Eq. 10] p(I) = −0.5 (1 − I) when I has decreased."""
LIGHT_PREDICTION_DIVISOR = 2.0
"""[PAPER §5.2] r_p_energy = p(I_l) / 2 for a light change."""
NO_PROGRESS_PREDICTION = -1.0
"""[PAPER §5.2] r_p_activity = −1 for the no-progress prediction (misprinted r_activity)."""

# Event bits of `GoalOut.events` (one int32 per trial and step). Bits 0–11: a state transition
# of variable h (VARIABLES order) of kind k is bit 4·h + k, with k one of the Table 1 rows:
TRANSITION_KINDS = ("to_target", "to_danger", "target_to_recovery", "danger_to_recovery")
"""Kinds of state transition, in bit order within a variable's nibble [PAPER Table 1]."""
K_TO_TARGET, K_TO_DANGER, K_TARGET_TO_RECOVERY, K_DANGER_TO_RECOVERY = 0, 1, 2, 3
EV_AVAIL_UP = 1 << 12
"""An energy prediction from a significant increase of I_a (r_p_energy = I_a)."""
EV_AVAIL_DOWN = 1 << 13
"""An energy prediction from a significant decrease of I_a (r_p_energy = −0.5 (1 − I_a))."""
EV_LIGHT_UP = 1 << 14
"""An energy prediction from solely a significant increase of I_l > light_prediction_min."""
EV_LIGHT_DOWN = 1 << 15
"""An energy prediction from solely a significant decrease of I_l > light_prediction_min."""
EV_NO_PROGRESS = 1 << 16
"""The activity no-progress prediction (r_p_activity = −1)."""
EV_TRIGGER = 1 << 17
"""This step is a trigger step (behaviour re-selection)."""
EV_AVAIL_SIGNIFICANT = 1 << 18
"""I_a changed significantly (footnote 3), whether or not a prediction was made."""
EV_LIGHT_SIGNIFICANT = 1 << 19
"""I_l changed significantly (footnote 3), whether or not a prediction was made."""
EV_EMOTION_DOMINANT = 1 << 20
"""EB (`agent/emotion.py`): another emotion became dominant."""
EV_EMOTION_UP = 1 << 21
"""EB: the dominant emotion's intensity rose significantly (footnote 3 detector)."""
EV_EMOTION_DOWN = 1 << 22
"""EB: the dominant emotion's intensity fell significantly (footnote 3 detector)."""
EV_EMOTION_TIMEOUT = 1 << 23
"""EB: the timeout re-selection while an emotion other than happiness is dominant."""
EV_STATE_CHANGE_MASK = (1 << 12) - 1
"""All state-transition bits."""
EV_ENERGY_PREDICTION_MASK = EV_AVAIL_UP | EV_AVAIL_DOWN | EV_LIGHT_UP | EV_LIGHT_DOWN
"""All energy-prediction bits."""


def transition_bit(h: int, kind: int) -> int:
    """The event bit of a state transition of kind `kind` of variable `h` (VARIABLES order)."""
    return 1 << (4 * h + kind)


_FLAG_NAMES = (
    (EV_AVAIL_UP, "availability prediction up"),
    (EV_AVAIL_DOWN, "availability prediction down"),
    (EV_LIGHT_UP, "light prediction up"),
    (EV_LIGHT_DOWN, "light prediction down"),
    (EV_NO_PROGRESS, "no-progress prediction"),
    (EV_TRIGGER, "trigger"),
    (EV_AVAIL_SIGNIFICANT, "availability changed"),
    (EV_LIGHT_SIGNIFICANT, "light changed"),
    (EV_EMOTION_DOMINANT, "dominant emotion changed"),
    (EV_EMOTION_UP, "emotion intensity up"),
    (EV_EMOTION_DOWN, "emotion intensity down"),
    (EV_EMOTION_TIMEOUT, "emotion timeout"),
)


def describe_events(mask: int) -> list[str]:
    """Human-readable names of the bits set in an event mask (for the live view's event log)."""
    names = [
        f"{VARIABLES[h]} {TRANSITION_KINDS[k].replace('_', ' ')}"
        for h in range(N_VARIABLES)
        for k in range(len(TRANSITION_KINDS))
        if mask & transition_bit(h, k)
    ]
    names += [name for bit, name in _FLAG_NAMES if mask & bit]
    return names


# ----------------------------------------------------------------------------------------------
# Parameters: GoalSpec + TriggerSpec packed for the kernel
# ----------------------------------------------------------------------------------------------

# Float parameters: index of each field in `GoalParams.f`.
F_WEIGHT = 0  # 3 values: w_h, 0 outside H (GoalSpec.weights())
F_OPTIMAL = 3  # 3 values: Categories.optimal per variable (Table 2)
F_ACCEPTABLE = 6  # 3 values: Categories.acceptable
F_DEFICIENT = 9  # 3 values: Categories.deficient
F_C_S = 12
F_C_T_TO_TARGET = 13
F_C_T_TO_DANGER = 14
F_C_T_TARGET_TO_RECOVERY = 15
F_C_T_DANGER_TO_RECOVERY = 16
F_C_P = 17
F_WELFARE_BUMP_DROP = 18
F_WELFARE_RECOVERY = 19
F_ACTIVITY_MOVE_MM = 20
F_ACTIVITY_GAIN = 21
F_ACTIVITY_LOSS = 22
F_SIG_TOLERANCE = 23
F_SIG_SD = 24
F_LIGHT_PREDICTION_MIN = 25
N_F = 26

# Integer parameters: index of each field in `GoalParams.i`.
I_IN_H = 0  # 3 values: 1 if the variable is in H (GoalSpec.variables)
I_NO_PROGRESS_INTERVAL = 3
I_MODE_INTERVAL = 4  # 1 for TriggerSpec.mode == 'interval', 0 for 'events'
I_INTERVAL = 5
I_ON_STATE_CHANGE = 6
I_ON_ENERGY_PREDICTION = 7
I_ON_ACTIVITY_PREDICTION = 8
I_LIGHT_MIN_HISTORY = 9
N_I = 10


class GoalParams(NamedTuple):
    """GoalSpec and TriggerSpec packed into two arrays for the kernel (see `goal_params`)."""

    f: NDArray[np.float64]
    """Float parameters, indexed by the `F_*` constants."""
    i: NDArray[np.int64]
    """Integer and boolean parameters, indexed by the `I_*` constants."""


def goal_params(goal: GoalSpec, triggers: TriggerSpec) -> GoalParams:
    """Pack every tunable of the goal system into the kernel's parameter arrays.

    Floats (`F_*` indices): the weights w_h of Eq. 1 (zero outside H), the Table 2 category lower
    bounds of each variable, the Table 1 coefficients c_s, c_t(·), c_p, the spec §5.4 welfare and
    activity dynamics, the footnote 3 tolerance and ξ, and the §5.2 light threshold.
    Integers (`I_*` indices): membership of each variable in H, the no-progress interval, and the
    TriggerSpec (mode, interval, which events trigger).
    """
    if goal.model != "homeostatic":
        raise ValueError(f"model: the goal system implements 'homeostatic', not {goal.model!r}")
    cats: list[Categories] = [goal.energy, goal.welfare, goal.activity]
    f = np.zeros(N_F, dtype=np.float64)
    f[F_WEIGHT : F_WEIGHT + 3] = goal.weights()
    f[F_OPTIMAL : F_OPTIMAL + 3] = [c.optimal for c in cats]
    f[F_ACCEPTABLE : F_ACCEPTABLE + 3] = [c.acceptable for c in cats]
    f[F_DEFICIENT : F_DEFICIENT + 3] = [c.deficient for c in cats]
    f[F_C_S] = goal.c_s
    f[F_C_T_TO_TARGET] = goal.c_t_to_target
    f[F_C_T_TO_DANGER] = goal.c_t_to_danger
    f[F_C_T_TARGET_TO_RECOVERY] = goal.c_t_target_to_recovery
    f[F_C_T_DANGER_TO_RECOVERY] = goal.c_t_danger_to_recovery
    f[F_C_P] = goal.c_p
    f[F_WELFARE_BUMP_DROP] = goal.welfare_bump_drop
    f[F_WELFARE_RECOVERY] = goal.welfare_recovery
    f[F_ACTIVITY_MOVE_MM] = goal.activity_move_mm
    f[F_ACTIVITY_GAIN] = goal.activity_gain
    f[F_ACTIVITY_LOSS] = goal.activity_loss
    f[F_SIG_TOLERANCE] = goal.significance_tolerance
    f[F_SIG_SD] = goal.significance_sd
    f[F_LIGHT_PREDICTION_MIN] = goal.light_prediction_min
    i = np.zeros(N_I, dtype=np.int64)
    i[I_IN_H : I_IN_H + 3] = [int(v in goal.variables) for v in VARIABLES]
    i[I_NO_PROGRESS_INTERVAL] = goal.no_progress_interval
    i[I_MODE_INTERVAL] = int(triggers.mode == "interval")
    i[I_INTERVAL] = triggers.interval
    i[I_ON_STATE_CHANGE] = int(triggers.on_state_change)
    i[I_ON_ENERGY_PREDICTION] = int(triggers.on_energy_prediction)
    i[I_ON_ACTIVITY_PREDICTION] = int(triggers.on_activity_prediction)
    i[I_LIGHT_MIN_HISTORY] = goal.light_min_history
    f.flags.writeable = False
    i.flags.writeable = False
    return GoalParams(f, i)


# ----------------------------------------------------------------------------------------------
# State and outputs
# ----------------------------------------------------------------------------------------------


@dataclass
class GoalState:
    """Everything the goal system carries from one step to the next, for N trials (leading dim).

    After a step, `value[:, ENERGY | WELFARE | ACTIVITY]` are that step's homeostatic values —
    welfare and activity are inputs of the Q-nets and rules (spec §3.4) — and `state` their states.
    """

    value: NDArray[np.float64]
    """(N, 3) homeostatic values v_h, VARIABLES order."""
    state: NDArray[np.int64]
    """(N, 3) states s_h: 0 Target, 1 Recovery, 2 Danger."""
    dist: NDArray[np.float64]
    """(N, 3) d(v_h) of the last step, for "did not decrease" (Eq. 4)."""
    sig_sum: NDArray[np.float64]
    """(N, 2) sum of the light / availability values recorded since the last trigger."""
    sig_sumsq: NDArray[np.float64]
    """(N, 2) sum of their squares."""
    sig_count: NDArray[np.int64]
    """(N, 2) how many values are recorded (0 before step 0)."""
    last_trigger: NDArray[np.int64]
    """(N,) step index of the last trigger step (−1 before step 0)."""
    positive_since: NDArray[np.bool_]
    """(N,) a positive transition happened since the last trigger step (excluding it)."""

    @classmethod
    def create(cls, n_trials: int) -> GoalState:
        """The state of N fresh trials: values 1.0, all Target, empty histories."""
        return cls(
            value=np.full((n_trials, N_VARIABLES), INITIAL_VALUE),
            state=np.full((n_trials, N_VARIABLES), TARGET, dtype=np.int64),
            dist=np.zeros((n_trials, N_VARIABLES)),
            sig_sum=np.zeros((n_trials, N_SIGNALS)),
            sig_sumsq=np.zeros((n_trials, N_SIGNALS)),
            sig_count=np.zeros((n_trials, N_SIGNALS), dtype=np.int64),
            last_trigger=np.full(n_trials, -1, dtype=np.int64),
            positive_since=np.zeros(n_trials, dtype=np.bool_),
        )


@dataclass
class GoalOut:
    """Per-step outputs of the goal system for N trials (preallocated, overwritten each step)."""

    phi: NDArray[np.float64]
    """(N,) well-being φ_t (Eq. 1): the reinforcement."""
    trigger: NDArray[np.bool_]
    """(N,) this is a trigger step: learn and re-select a behaviour (spec §5.8)."""
    positive: NDArray[np.bool_]
    """(N,) a positive transition this step: some variable to Target or from Danger (ALEC II)."""
    positive_since: NDArray[np.bool_]
    """(N,) a positive transition since the previous trigger step, this step included (LEC)."""
    events: NDArray[np.int32]
    """(N,) bitmask of this step's events (`EV_*`, `transition_bit`; `describe_events`)."""
    r_s: NDArray[np.float64]
    """(N,) the state term r_s of Eq. 2."""
    r_p: NDArray[np.float64]
    """(N, 3) the predictions r_p_h (VARIABLES order; welfare always 0)."""

    @classmethod
    def create(cls, n_trials: int) -> GoalOut:
        """Output arrays for N trials."""
        return cls(
            phi=np.zeros(n_trials),
            trigger=np.zeros(n_trials, dtype=np.bool_),
            positive=np.zeros(n_trials, dtype=np.bool_),
            positive_since=np.zeros(n_trials, dtype=np.bool_),
            events=np.zeros(n_trials, dtype=np.int32),
            r_s=np.zeros(n_trials),
            r_p=np.zeros((n_trials, N_VARIABLES)),
        )


def trial_rows(state: Any, i: int) -> dict[str, np.ndarray]:
    """A copy of trial i's row of every array field of a batch-state dataclass."""
    return {f.name: np.array(getattr(state, f.name)[i], copy=True) for f in fields(state)}


def set_trial_rows(state: Any, i: int, d: dict[str, np.ndarray], what: str = "state") -> None:
    """Overwrite trial i's rows with a `trial_rows` dict (exact round trip); wrong keys raise."""
    names = {f.name for f in fields(state)}
    if set(d) != names:
        raise ValueError(f"{what} keys {sorted(d)} != {sorted(names)}")
    for name in names:
        getattr(state, name)[i] = d[name]


def get_state(gs: GoalState, i: int) -> dict[str, np.ndarray]:
    """A copy of trial i's goal-system state, one array per `GoalState` field (for checkpoints)."""
    return trial_rows(gs, i)


def set_state(gs: GoalState, i: int, d: dict[str, np.ndarray]) -> None:
    """Overwrite trial i's goal-system state with a `get_state` dict (exact round trip)."""
    set_trial_rows(gs, i, d)


# ----------------------------------------------------------------------------------------------
# The batched kernel
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _category(v: float, optimal: float, acceptable: float, deficient: float) -> int:
    """[PAPER Table 2] category of value v from the lower bounds of its bands (high → low)."""
    if v >= optimal:
        return OPTIMAL
    if v >= acceptable:
        return ACCEPTABLE
    if v >= deficient:
        return DEFICIENT
    return DANGEROUS


@njit(cache=True, inline="always")
def _next_state(s: int, cat: int) -> int:
    """[spec §5.3] hysteresis: Target holds while optimal/acceptable; back to Target only when
    optimal; dangerous values always mean Danger; otherwise Recovery."""
    if cat == DANGEROUS:
        return DANGER
    if cat == OPTIMAL:
        return TARGET
    if s == TARGET and cat == ACCEPTABLE:
        return TARGET
    return RECOVERY


@njit(cache=True, inline="always")
def _transition_kind(s_old: int, s_new: int) -> int:
    """[PAPER Table 1] which c_t row a change s_old → s_new is; −1 if the state did not change."""
    if s_new == s_old:
        return -1
    if s_new == TARGET:
        return K_TO_TARGET
    if s_new == DANGER:
        return K_TO_DANGER
    if s_old == TARGET:
        return K_TARGET_TO_RECOVERY
    return K_DANGER_TO_RECOVERY


@njit(cache=True, inline="always")
def _significant(x: float, s: float, s2: float, n: int, tol: float, xi: float) -> int:
    """[PAPER fn 3] +1 / −1 if x differs significantly up / down from the n recorded values with
    sum s and sum of squares s2, else 0: |x − mean| > tol and > ξ · population std."""
    if n == 0:
        return 0
    mean = s / n
    var = s2 / n - mean * mean
    if var < 0.0:
        var = 0.0
    diff = x - mean
    ad = abs(diff)
    if ad > tol and ad > xi * math.sqrt(var):
        return 1 if diff > 0.0 else -1
    return 0


@njit(cache=True, inline="always")
def _p(x: float, direction: int) -> float:
    """[PAPER Eq. 10] p(I) = I if I increased, −0.5 (1 − I) if it decreased."""
    if direction > 0:
        return x
    return P_DECREASE * (1.0 - x)


@njit(cache=True, inline="always")
def advance_values(
    f: NDArray[np.float64],
    t: int,
    i: int,
    energy: float,
    bump: bool,
    disp_mm: float,
    value: NDArray[np.float64],
) -> None:
    """[spec §5.4] Step 1 of trial i: energy from the sim; welfare and activity from the previous
    move's BUMP and displacement (not at t = 0). `f` is `GoalParams.f`. Shared with the EB
    kernel (`agent/emotion.py`), so both goal systems feed the Q-nets the same values."""
    value[i, ENERGY] = energy
    if t > 0:
        if bump:
            value[i, WELFARE] = max(0.0, value[i, WELFARE] - f[F_WELFARE_BUMP_DROP])
        else:
            value[i, WELFARE] = min(1.0, value[i, WELFARE] + f[F_WELFARE_RECOVERY])
        if disp_mm >= f[F_ACTIVITY_MOVE_MM]:
            value[i, ACTIVITY] = min(1.0, value[i, ACTIVITY] + f[F_ACTIVITY_GAIN])
        else:
            value[i, ACTIVITY] = max(0.0, value[i, ACTIVITY] - f[F_ACTIVITY_LOSS])


@njit(cache=True)
def _goal_kernel(
    f: NDArray[np.float64],
    ip: NDArray[np.int64],
    t: int,
    energy: NDArray[np.float64],
    bump: NDArray[np.bool_],
    disp_mm: NDArray[np.float64],
    light: NDArray[np.float64],
    avail: NDArray[np.float64],
    value: NDArray[np.float64],
    state: NDArray[np.int64],
    dist: NDArray[np.float64],
    sig_sum: NDArray[np.float64],
    sig_sumsq: NDArray[np.float64],
    sig_count: NDArray[np.int64],
    last_trigger: NDArray[np.int64],
    pos_since: NDArray[np.bool_],
    out_phi: NDArray[np.float64],
    out_trigger: NDArray[np.bool_],
    out_positive: NDArray[np.bool_],
    out_positive_since: NDArray[np.bool_],
    out_events: NDArray[np.int32],
    out_r_s: NDArray[np.float64],
    out_r_p: NDArray[np.float64],
) -> None:
    """One goal-system step for every trial; see the module docstring for the order."""
    c_s = f[F_C_S]
    c_p = f[F_C_P]
    tol = f[F_SIG_TOLERANCE]
    xi = f[F_SIG_SD]
    npi = ip[I_NO_PROGRESS_INTERVAL]
    interval_mode = ip[I_MODE_INTERVAL] != 0
    for i in range(energy.shape[0]):
        # 1. Values (spec §5.4): energy from the sim; welfare and activity from the last move.
        advance_values(f, t, i, energy[i], bump[i], disp_mm[i], value)

        # 2–3. Categories, states, c_t (Table 1, Table 2, §5.3) and r_s (Eq. 2–4).
        events = 0
        changed = False
        positive = False
        sum_ct = 0.0
        in_h_minus = False
        max_dn = 0.0
        for h in range(N_VARIABLES):
            v = value[i, h]
            opt = f[F_OPTIMAL + h]
            cat = _category(v, opt, f[F_ACCEPTABLE + h], f[F_DEFICIENT + h])
            s_old = state[i, h]
            s_new = _next_state(s_old, cat)
            state[i, h] = s_new
            kind = _transition_kind(s_old, s_new)
            ct = 0.0  # [PAPER Table 1] state of h did not change
            if kind >= 0:
                changed = True
                events |= 1 << (4 * h + kind)
                if kind == K_TO_TARGET:
                    ct = f[F_C_T_TO_TARGET]
                elif kind == K_TO_DANGER:
                    ct = f[F_C_T_TO_DANGER]
                elif kind == K_TARGET_TO_RECOVERY:
                    ct = f[F_C_T_TARGET_TO_RECOVERY]
                else:
                    ct = f[F_C_T_DANGER_TO_RECOVERY]
                if kind == K_TO_TARGET or s_old == DANGER:
                    positive = True
            # [INFERRED spec §5.5] d = distance to the optimal band, d^max = its lower bound.
            d = max(0.0, opt - v)
            dn = d / opt if opt > 0.0 else 0.0  # Eq. 3
            w = f[F_WEIGHT + h]
            if ip[I_IN_H + h] != 0:
                sum_ct += ct * w  # Eq. 1, second term
                # Eq. 4: not Target and d did not decrease (ties count as not decreasing).
                if s_new != TARGET and d >= dist[i, h]:
                    dnw = dn * w
                    if not in_h_minus or dnw > max_dn:
                        max_dn = dnw
                    in_h_minus = True
            dist[i, h] = d
        r_s = -max_dn if in_h_minus else 1.0  # Eq. 2

        # 4. Significance (footnote 3) and predictions (Eq. 10, §5.2).
        x_l = light[i]
        x_a = avail[i]
        dir_l = 0
        if sig_count[i, LIGHT] >= ip[I_LIGHT_MIN_HISTORY]:
            dir_l = _significant(
                x_l, sig_sum[i, LIGHT], sig_sumsq[i, LIGHT], sig_count[i, LIGHT], tol, xi
            )
        dir_a = _significant(
            x_a,
            sig_sum[i, AVAILABILITY],
            sig_sumsq[i, AVAILABILITY],
            sig_count[i, AVAILABILITY],
            tol,
            xi,
        )
        if dir_l != 0:
            events |= EV_LIGHT_SIGNIFICANT
        if dir_a != 0:
            events |= EV_AVAIL_SIGNIFICANT
        rp_e = 0.0
        energy_prediction = False
        if value[i, ENERGY] < f[F_OPTIMAL + ENERGY]:  # [PAPER §3.1] only if not optimal
            if dir_a != 0:
                rp_e = _p(x_a, dir_a)
                energy_prediction = True
                events |= EV_AVAIL_UP if dir_a > 0 else EV_AVAIL_DOWN
            elif dir_l != 0 and x_l > f[F_LIGHT_PREDICTION_MIN]:
                rp_e = _p(x_l, dir_l) / LIGHT_PREDICTION_DIVISOR
                energy_prediction = True
                events |= EV_LIGHT_UP if dir_l > 0 else EV_LIGHT_DOWN
        rp_a = 0.0
        activity_prediction = False
        since = t - last_trigger[i]
        if value[i, ACTIVITY] < f[F_OPTIMAL + ACTIVITY] and since > 0 and since % npi == 0:
            rp_a = NO_PROGRESS_PREDICTION
            activity_prediction = True
            events |= EV_NO_PROGRESS

        # 5. φ (Eq. 1; r_p_welfare = 0) and the trigger (§5.8).
        sum_rp = 0.0
        if ip[I_IN_H + ENERGY] != 0:
            sum_rp += rp_e * f[F_WEIGHT + ENERGY]
        if ip[I_IN_H + ACTIVITY] != 0:
            sum_rp += rp_a * f[F_WEIGHT + ACTIVITY]
        phi = c_s * r_s + sum_ct + c_p * sum_rp
        if interval_mode:
            trig = t % ip[I_INTERVAL] == 0
        else:
            trig = (
                t == 0
                or (changed and ip[I_ON_STATE_CHANGE] != 0)
                or (energy_prediction and ip[I_ON_ENERGY_PREDICTION] != 0)
                or (activity_prediction and ip[I_ON_ACTIVITY_PREDICTION] != 0)
            )
        if trig:
            events |= EV_TRIGGER

        # 6. Outputs and bookkeeping.
        since_any = pos_since[i] or positive
        out_phi[i] = phi
        out_trigger[i] = trig
        out_positive[i] = positive
        out_positive_since[i] = since_any
        out_events[i] = events
        out_r_s[i] = r_s
        out_r_p[i, ENERGY] = rp_e
        out_r_p[i, WELFARE] = 0.0
        out_r_p[i, ACTIVITY] = rp_a
        if trig:
            last_trigger[i] = t
            pos_since[i] = False
            sig_sum[i, LIGHT] = x_l
            sig_sumsq[i, LIGHT] = x_l * x_l
            sig_count[i, LIGHT] = 1
            sig_sum[i, AVAILABILITY] = x_a
            sig_sumsq[i, AVAILABILITY] = x_a * x_a
            sig_count[i, AVAILABILITY] = 1
        else:
            pos_since[i] = since_any
            sig_sum[i, LIGHT] += x_l
            sig_sumsq[i, LIGHT] += x_l * x_l
            sig_count[i, LIGHT] += 1
            sig_sum[i, AVAILABILITY] += x_a
            sig_sumsq[i, AVAILABILITY] += x_a * x_a
            sig_count[i, AVAILABILITY] += 1


def goal_step(
    params: GoalParams,
    gs: GoalState,
    t: int,
    energy: NDArray[np.float64],
    bump: NDArray[np.bool_],
    disp_mm: NDArray[np.float64],
    light: NDArray[np.float64],
    avail: NDArray[np.float64],
    out: GoalOut,
) -> None:
    """Advance the goal system of all N trials by step t (0-based, the same for every trial).

    energy: this step's energy (the sim applied use and gain); bump, disp_mm: BUMP and
    displacement of the previous step's move (ignored at t = 0); light: I_l; avail: I_a.
    Updates `gs` in place and overwrites `out`. Dtypes must match the annotations (float64, bool).
    """
    _goal_kernel(
        params.f,
        params.i,
        t,
        energy,
        bump,
        disp_mm,
        light,
        avail,
        gs.value,
        gs.state,
        gs.dist,
        gs.sig_sum,
        gs.sig_sumsq,
        gs.sig_count,
        gs.last_trigger,
        gs.positive_since,
        out.phi,
        out.trigger,
        out.positive,
        out.positive_since,
        out.events,
        out.r_s,
        out.r_p,
    )


# ----------------------------------------------------------------------------------------------
# Scalar reference (one trial, plain Python)
# ----------------------------------------------------------------------------------------------

_NEXT_STATE: dict[tuple[int, int], int] = {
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


_TRANSITION_KIND: dict[tuple[int, int], int] = {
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
        variables; returns the (old, new) states. Shared with `agent.emotion.EmotionReference`."""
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
        new = [_NEXT_STATE[(old[h], self.category(h, self.value[h]))] for h in range(3)]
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
                events |= transition_bit(h, _TRANSITION_KIND[(old[h], new[h])])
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
