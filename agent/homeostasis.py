"""What both goal systems share (ALEC's `agent.goals` and EB's `agent.eb`): the homeostatic
variables — their codes, categories and states [PAPER §3.1, Table 2, spec §5.3], their values'
dynamics (spec §5.4) — the significance detector of footnote 3, and the packed parameters, state
and output arrays of a batch. The compiled helpers here are inlined into both kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from agent.events import K_DANGER_TO_RECOVERY, K_TARGET_TO_RECOVERY, K_TO_DANGER, K_TO_TARGET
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
# Kernel helpers (inlined into both goal-system kernels)
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def category(v: float, optimal: float, acceptable: float, deficient: float) -> int:
    """[PAPER Table 2] category of value v from the lower bounds of its bands (high → low)."""
    if v >= optimal:
        return OPTIMAL
    if v >= acceptable:
        return ACCEPTABLE
    if v >= deficient:
        return DEFICIENT
    return DANGEROUS


@njit(cache=True, inline="always")
def next_state(s: int, cat: int) -> int:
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
def transition_kind(s_old: int, s_new: int) -> int:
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
def advance_state(
    f: NDArray[np.float64], value: NDArray[np.float64], state: NDArray[np.int64], i: int, h: int
) -> tuple[int, int, int]:
    """Step 2 for variable h of trial i: its value's category (Table 2) moves its state
    (spec §5.3 hysteresis), written to `state[i, h]`. Returns (old state, new state, the
    transition kind or −1). `f` is `GoalParams.f`. Shared by both goal-system kernels."""
    s_old = state[i, h]
    cat = category(value[i, h], f[F_OPTIMAL + h], f[F_ACCEPTABLE + h], f[F_DEFICIENT + h])
    s_new = next_state(s_old, cat)
    state[i, h] = s_new
    return s_old, s_new, transition_kind(s_old, s_new)


@njit(cache=True, inline="always")
def significant(x: float, s: float, s2: float, n: int, tol: float, xi: float) -> int:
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
def prediction(x: float, direction: int) -> float:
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
    kernel (`agent/eb.py`), so both goal systems feed the Q-nets the same values."""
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
