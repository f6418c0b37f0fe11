"""The EBII goal system (ALEC's "emotion system"): homeostasis, well-being φ, predictions, triggers.

Paper §3.1 and §5.2 (Eq. 1–4, Eq. 10, Tables 1–2, footnote 3); spec §5, §8 and §9.1 step 3.

`goal_step` advances N trials in lockstep with one compiled kernel (`_goal_kernel`) on the
preallocated arrays of a `GoalState` and a `GoalOut` (`agent.homeostasis`); nothing is allocated
per step and no value of one trial ever reaches another (no cross-trial reductions). The tests
compare it with the plain-Python one-trial `agent.reference.goals.GoalReference`.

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

import numpy as np
from numba import njit
from numpy.typing import NDArray

from agent.events import (
    EV_AVAIL_DOWN,
    EV_AVAIL_SIGNIFICANT,
    EV_AVAIL_UP,
    EV_LIGHT_DOWN,
    EV_LIGHT_SIGNIFICANT,
    EV_LIGHT_UP,
    EV_NO_PROGRESS,
    EV_TRIGGER,
    K_TARGET_TO_RECOVERY,
    K_TO_DANGER,
    K_TO_TARGET,
)
from agent.homeostasis import (
    ACTIVITY,
    AVAILABILITY,
    DANGER,
    ENERGY,
    F_C_P,
    F_C_S,
    F_C_T_DANGER_TO_RECOVERY,
    F_C_T_TARGET_TO_RECOVERY,
    F_C_T_TO_DANGER,
    F_C_T_TO_TARGET,
    F_LIGHT_PREDICTION_MIN,
    F_OPTIMAL,
    F_SIG_SD,
    F_SIG_TOLERANCE,
    F_WEIGHT,
    I_IN_H,
    I_INTERVAL,
    I_LIGHT_MIN_HISTORY,
    I_MODE_INTERVAL,
    I_NO_PROGRESS_INTERVAL,
    I_ON_ACTIVITY_PREDICTION,
    I_ON_ENERGY_PREDICTION,
    I_ON_STATE_CHANGE,
    LIGHT,
    LIGHT_PREDICTION_DIVISOR,
    N_VARIABLES,
    NO_PROGRESS_PREDICTION,
    TARGET,
    WELFARE,
    GoalOut,
    GoalParams,
    GoalState,
    advance_state,
    advance_values,
    prediction,
    significant,
)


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
            s_old, s_new, kind = advance_state(f, value, state, i, h)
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
            dir_l = significant(
                x_l, sig_sum[i, LIGHT], sig_sumsq[i, LIGHT], sig_count[i, LIGHT], tol, xi
            )
        dir_a = significant(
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
                rp_e = prediction(x_a, dir_a)
                energy_prediction = True
                events |= EV_AVAIL_UP if dir_a > 0 else EV_AVAIL_DOWN
            elif dir_l != 0 and x_l > f[F_LIGHT_PREDICTION_MIN]:
                rp_e = prediction(x_l, dir_l) / LIGHT_PREDICTION_DIVISOR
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
