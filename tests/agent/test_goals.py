"""The EBII goal system: well-being (Eq. 1–4, Table 1), hysteresis (Table 2, spec §5.3), the
significance detector (footnote 3), predictions (Eq. 10), triggers (spec §5.8), and the batched
kernel against the scalar reference."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agent.events import (
    EV_AVAIL_DOWN,
    EV_AVAIL_SIGNIFICANT,
    EV_AVAIL_UP,
    EV_ENERGY_PREDICTION_MASK,
    EV_LIGHT_DOWN,
    EV_LIGHT_SIGNIFICANT,
    EV_LIGHT_UP,
    EV_NO_PROGRESS,
    EV_STATE_CHANGE_MASK,
    EV_TRIGGER,
    K_DANGER_TO_RECOVERY,
    K_TARGET_TO_RECOVERY,
    K_TO_DANGER,
    K_TO_TARGET,
    describe_events,
    transition_bit,
)
from agent.goals import goal_step
from agent.homeostasis import (
    ACCEPTABLE,
    ACTIVITY,
    AVAILABILITY,
    CATEGORY_NAMES,
    DANGER,
    DANGEROUS,
    DEFICIENT,
    ENERGY,
    LIGHT,
    OPTIMAL,
    RECOVERY,
    TARGET,
    WELFARE,
    GoalOut,
    GoalState,
    get_state,
    goal_params,
    set_state,
)
from agent.reference.goals import GoalReference, StepResult
from agent.spec import VARIABLES, GoalSpec, TriggerSpec

DEFAULT = GoalSpec()
STILL, MOVING = 0.0, 5.0  # displacements (mm) below / above activity_move_mm


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def out_row(out: GoalOut, i: int) -> StepResult:
    """Trial i's kernel outputs in the reference's format."""
    return StepResult(
        phi=float(out.phi[i]),
        trigger=bool(out.trigger[i]),
        positive=bool(out.positive[i]),
        positive_since=bool(out.positive_since[i]),
        events=int(out.events[i]),
        r_s=float(out.r_s[i]),
        r_p=(float(out.r_p[i, 0]), float(out.r_p[i, 1]), float(out.r_p[i, 2])),
    )


def assert_same_state(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


class Both:
    """One trial run through the scalar reference and the kernel (N = 1), checked bit for bit."""

    def __init__(self, goal: GoalSpec = DEFAULT, triggers: TriggerSpec | None = None) -> None:
        self.ref = GoalReference(goal, triggers or TriggerSpec())
        self.params = goal_params(goal, triggers or TriggerSpec())
        self.gs = GoalState.create(1)
        self.out = GoalOut.create(1)
        self.t = 0

    def set(self, **per_field: dict[int, Any] | Any) -> None:
        """Overwrite state fields in both; a dict value sets single entries (variable → value)."""
        d = self.ref.state_dict()
        for name, v in per_field.items():
            if isinstance(v, dict):
                for k, x in v.items():
                    d[name][k] = x
            else:
                d[name] = np.array(v, dtype=d[name].dtype)
        self.ref.load_state_dict(d)
        set_state(self.gs, 0, d)

    def step(
        self,
        energy: float = 1.0,
        bump: bool = False,
        disp: float = MOVING,
        light: float = 0.0,
        avail: float = 0.0,
    ) -> StepResult:
        r = self.ref.step(self.t, energy, bump, disp, light, avail)
        goal_step(
            self.params,
            self.gs,
            self.t,
            np.array([energy]),
            np.array([bump]),
            np.array([disp]),
            np.array([light]),
            np.array([avail]),
            self.out,
        )
        assert out_row(self.out, 0) == r, f"kernel != reference at t={self.t}"
        assert_same_state(get_state(self.gs, 0), self.ref.state_dict())
        self.t += 1
        return r


def started(goal: GoalSpec = DEFAULT, triggers: TriggerSpec | None = None, **kw: Any) -> Both:
    """A trial past its step-0 trigger, all Target at 1.0, with a one-value history."""
    b = Both(goal, triggers)
    b.step(**kw)
    return b


# ---------------------------------------------------------------------------------------------
# Categories (Table 2) and hysteresis (spec §5.3)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("h", "v", "cat"),
    [
        (ENERGY, 1.0, OPTIMAL),
        (ENERGY, 0.9, OPTIMAL),
        (ENERGY, 0.8999, ACCEPTABLE),
        (ENERGY, 0.6, ACCEPTABLE),
        (ENERGY, 0.5999, DEFICIENT),
        (ENERGY, 0.2, DEFICIENT),
        (ENERGY, 0.1999, DANGEROUS),
        (ENERGY, 0.0, DANGEROUS),
        (WELFARE, 0.9, OPTIMAL),
        (WELFARE, 0.7, ACCEPTABLE),
        (WELFARE, 0.6999, DANGEROUS),
        (ACTIVITY, 1.0, OPTIMAL),
        (ACTIVITY, 0.95, ACCEPTABLE),  # Table 2's (1.0, 0.9) gap, closed as spec §5.2 says
        (ACTIVITY, 0.8, ACCEPTABLE),
        (ACTIVITY, 0.7999, DANGEROUS),
    ],
    ids=lambda x: str(x),
)
def test_category_bounds(h: int, v: float, cat: int) -> None:
    assert GoalReference(DEFAULT, TriggerSpec()).category(h, v) == cat


HYSTERESIS = {  # spec §5.3, written out independently of agent.goals
    ("target", "optimal"): "target",
    ("target", "acceptable"): "target",
    ("target", "deficient"): "recovery",
    ("target", "dangerous"): "danger",
    ("recovery", "optimal"): "target",
    ("recovery", "acceptable"): "recovery",
    ("recovery", "deficient"): "recovery",
    ("recovery", "dangerous"): "danger",
    ("danger", "optimal"): "target",
    ("danger", "acceptable"): "recovery",
    ("danger", "deficient"): "recovery",
    ("danger", "dangerous"): "danger",
}
STATE = {"target": TARGET, "recovery": RECOVERY, "danger": DANGER}
# Values inside each band; welfare and activity are stored 0.01 below (a clean moving step adds
# 0.01), energy is the input itself. Welfare and activity have no deficient band.
BAND_VALUE = {
    "energy": {"optimal": 0.95, "acceptable": 0.75, "deficient": 0.4, "dangerous": 0.1},
    "welfare": {"optimal": 0.95, "acceptable": 0.8, "dangerous": 0.3},
    "activity": {"optimal": 1.0, "acceptable": 0.9, "dangerous": 0.5},
}
CASES = [(var, s, c) for var in VARIABLES for (s, c) in HYSTERESIS if c in BAND_VALUE[var]]


@pytest.mark.parametrize(("var", "state", "cat"), CASES, ids=["-".join(c) for c in CASES])
def test_hysteresis(var: str, state: str, cat: str) -> None:
    h = VARIABLES.index(var)
    v = BAND_VALUE[var][cat]
    b = started()
    stored = 1.0 if h == ENERGY or v == 1.0 else v - DEFAULT.welfare_recovery
    b.set(state={h: STATE[state]}, value={h: stored})
    r = b.step(energy=v if h == ENERGY else 1.0)
    assert b.ref.value[h] == pytest.approx(v)
    assert CATEGORY_NAMES[b.ref.category(h, b.ref.value[h])] == cat
    assert b.ref.state[h] == STATE[HYSTERESIS[(state, cat)]]
    assert all(b.ref.state[k] == TARGET for k in range(3) if k != h)
    changed = HYSTERESIS[(state, cat)] != state
    assert bool(r.events & EV_STATE_CHANGE_MASK) == changed
    assert r.trigger == changed  # events mode: a state change triggers, nothing else happened


def test_hysteresis_holds_target_through_acceptable_but_returns_only_at_optimal() -> None:
    b = started()
    states = []
    for e in (0.85, 0.7, 0.55, 0.7, 0.85, 0.9, 0.85):
        b.step(energy=e)
        states.append(b.ref.state[ENERGY])
    assert states == [TARGET, TARGET, RECOVERY, RECOVERY, RECOVERY, TARGET, TARGET]


def test_welfare_and_activity_dynamics() -> None:
    b = started()
    b.step(bump=True)
    assert b.ref.value[WELFARE] == pytest.approx(1.0 - DEFAULT.welfare_bump_drop)
    assert b.ref.state[WELFARE] == DANGER  # one bump from 1.0 lands in Danger (spec §5.4)
    for _ in range(3):
        b.step(bump=True)
    assert b.ref.value[WELFARE] == 0.0  # clipped
    b.step(disp=STILL)
    assert b.ref.value[WELFARE] == pytest.approx(DEFAULT.welfare_recovery)
    assert b.ref.value[ACTIVITY] == pytest.approx(1.0 - DEFAULT.activity_loss)
    b.step(disp=DEFAULT.activity_move_mm)  # reaching the threshold counts as moving
    assert b.ref.value[ACTIVITY] == 1.0  # clipped back to exactly optimal


def test_step_zero_ignores_the_previous_move() -> None:
    b = Both()
    r = b.step(bump=True, disp=STILL)
    assert b.ref.value == [1.0, 1.0, 1.0]
    assert r.trigger
    assert r.events == EV_TRIGGER
    assert r.phi == DEFAULT.c_s


# ---------------------------------------------------------------------------------------------
# Well-being, Eq. 1–4 with Table 1 (hand-computed)
# ---------------------------------------------------------------------------------------------


def test_phi_nothing_happens() -> None:
    """Table 1 'state of h did not change' (c_t = 0) and Eq. 2 with H⁻ = ∅ (all Target)."""
    b = started()
    r = b.step()
    assert (r.phi, r.r_s, r.events, r.trigger) == (0.6, 1.0, 0, False)


def test_phi_target_to_recovery() -> None:
    b = started()
    r = b.step(energy=0.5)
    dn = (0.9 - 0.5) / 0.9  # Eq. 3, d^max = 0.9; d rose from 0 (did not decrease) → H⁻ = {energy}
    assert r.r_s == pytest.approx(-dn * 1.0, abs=1e-15)
    assert r.phi == pytest.approx(0.6 * -dn + -0.4 * 1.0, abs=1e-15)
    assert r.events == transition_bit(ENERGY, K_TARGET_TO_RECOVERY) | EV_TRIGGER
    assert not r.positive


def test_phi_recovery_to_target() -> None:
    b = started()
    b.set(state={ENERGY: RECOVERY}, value={ENERGY: 0.85}, dist={ENERGY: 0.05})
    r = b.step(energy=0.95)
    assert r.phi == pytest.approx(0.6 * 1.0 + 1.0 * 1.0, abs=1e-15)
    assert r.positive
    assert r.events & transition_bit(ENERGY, K_TO_TARGET)


def test_phi_target_to_danger() -> None:
    b = started()
    r = b.step(bump=True)  # welfare 1.0 → 0.65
    dn = (0.9 - 0.65) / 0.9
    assert r.phi == pytest.approx(0.6 * -(dn * 0.6) + -1.0 * 0.6, abs=1e-12)
    assert r.events == transition_bit(WELFARE, K_TO_DANGER) | EV_TRIGGER
    assert not r.positive


def test_phi_recovery_to_danger() -> None:
    b = started()
    b.set(state={ENERGY: RECOVERY}, value={ENERGY: 0.3}, dist={ENERGY: 0.6})
    r = b.step(energy=0.1)
    dn = (0.9 - 0.1) / 0.9
    assert r.phi == pytest.approx(0.6 * -dn + -1.0 * 1.0, abs=1e-12)
    assert r.events & transition_bit(ENERGY, K_TO_DANGER)


def test_phi_danger_to_recovery() -> None:
    b = started()
    b.set(state={WELFARE: DANGER}, value={WELFARE: 0.75}, dist={WELFARE: 0.15})
    r = b.step()  # welfare 0.76: acceptable, d fell 0.15 → 0.14 so H⁻ = ∅
    assert r.r_s == 1.0
    assert r.phi == pytest.approx(0.6 * 1.0 + 0.4 * 0.6, abs=1e-15)
    assert r.positive  # from Danger
    assert r.events & transition_bit(WELFARE, K_DANGER_TO_RECOVERY)


def test_phi_danger_to_target() -> None:
    b = started()
    b.set(state={ACTIVITY: DANGER}, value={ACTIVITY: 0.995}, dist={ACTIVITY: 0.005})
    r = b.step()  # activity → 1.0
    assert r.phi == pytest.approx(0.6 + 1.0 * 0.4, abs=1e-15)
    assert r.positive
    assert r.events & transition_bit(ACTIVITY, K_TO_TARGET)


def test_phi_several_transitions_add_up() -> None:
    b = started()
    b.set(
        state={ENERGY: RECOVERY, WELFARE: DANGER, ACTIVITY: DANGER},
        value={ENERGY: 0.85, WELFARE: 0.95, ACTIVITY: 0.995},
        dist={ENERGY: 0.05, WELFARE: 0.5, ACTIVITY: 0.5},
    )
    r = b.step(energy=0.95)
    assert r.phi == pytest.approx(0.6 + 1.0 * (1.0 + 0.6 + 0.4), abs=1e-15)  # the maximum, 2.6


def test_r_s_takes_the_max_over_h_minus_and_ties_count_as_not_decreasing() -> None:
    b = started()
    b.set(
        state={ENERGY: RECOVERY, ACTIVITY: DANGER},
        value={ENERGY: 0.5, ACTIVITY: 0.5},
        dist={ENERGY: 0.9 - 0.5, ACTIVITY: 0.5},
    )
    r = b.step(energy=0.5, disp=STILL)  # energy d = 0.4 (tie), activity d = 0.502 (rose)
    d_e, d_a = 0.4 / 0.9 * 1.0, (1.0 - (0.5 - 0.002)) / 1.0 * 0.4
    assert d_e > d_a
    assert r.r_s == pytest.approx(-d_e, abs=1e-15)
    assert r.phi == pytest.approx(0.6 * -d_e, abs=1e-15)


def test_r_s_ignores_improving_variables() -> None:
    b = started()
    b.set(
        state={ENERGY: RECOVERY, ACTIVITY: DANGER},
        value={ENERGY: 0.5, ACTIVITY: 0.5},
        dist={ENERGY: 0.45, ACTIVITY: 0.5},
    )
    r = b.step(energy=0.5, disp=STILL)  # energy improving → only activity is in H⁻
    assert r.r_s == pytest.approx(-(1.0 - (0.5 - 0.002)) * 0.4, abs=1e-15)
    b.set(dist={ACTIVITY: 0.6})
    r = b.step(energy=0.51, disp=MOVING)  # both improving: H⁻ = ∅ although none is Target
    assert r.r_s == 1.0
    assert r.phi == 0.6


def test_variables_outside_h_do_not_count() -> None:
    goal = GoalSpec(variables=("welfare", "activity"))
    b = started(goal)
    r = b.step(energy=0.5)  # energy Target → Recovery: triggers, but no term of φ
    assert r.trigger
    assert (r.phi, r.r_s) == (0.6, 1.0)
    assert started(goal).step(bump=True).phi < 0.0  # welfare still counts


# ---------------------------------------------------------------------------------------------
# Predictions (Eq. 10, §5.2) and the no-progress prediction
# ---------------------------------------------------------------------------------------------


SHORT_HISTORY = GoalSpec(light_min_history=1)
"""Footnote 3's light test from the first value after a trigger (the first calibration's
reading): the unit tests of Eq. 10 below step a few values at a time."""


def low_energy() -> Both:
    """Energy deficient (Recovery, not optimal) and settled; availability 0, light 0.3."""
    b = Both(SHORT_HISTORY)
    for _ in range(3):
        b.step(energy=0.5, light=0.3, avail=0.0)
    return b


def test_availability_predictions() -> None:
    b = low_energy()
    r_s = -(0.4 / 0.9)
    r = b.step(energy=0.5, light=0.3, avail=1.0)
    assert r.r_p == (1.0, 0.0, 0.0)  # p(1) = 1
    assert r.phi == pytest.approx(0.6 * r_s + 0.2 * 1.0 * 1.0, abs=1e-15)
    assert r.events == EV_AVAIL_SIGNIFICANT | EV_AVAIL_UP | EV_TRIGGER
    r = b.step(energy=0.5, light=0.3, avail=1.0)  # history restarted at the trigger: {1}
    assert r.r_p == (0.0, 0.0, 0.0)
    assert not r.trigger
    r = b.step(energy=0.5, light=0.3, avail=0.0)
    assert r.r_p == (-0.5, 0.0, 0.0)  # p(0) = −0.5 (1 − 0)
    assert r.phi == pytest.approx(0.6 * r_s + 0.2 * -0.5, abs=1e-15)
    assert r.events == EV_AVAIL_SIGNIFICANT | EV_AVAIL_DOWN | EV_TRIGGER


def test_light_predictions() -> None:
    b = low_energy()
    r = b.step(energy=0.5, light=0.8)
    assert r.r_p[ENERGY] == pytest.approx(0.8 / 2)
    assert r.events == EV_LIGHT_SIGNIFICANT | EV_LIGHT_UP | EV_TRIGGER
    r = b.step(energy=0.5, light=0.5)
    assert r.r_p[ENERGY] == pytest.approx(-0.5 * (1 - 0.5) / 2)
    assert r.events == EV_LIGHT_SIGNIFICANT | EV_LIGHT_DOWN | EV_TRIGGER
    r = b.step(energy=0.5, light=0.3)  # significant, but I_l ≤ light_prediction_min
    assert r.r_p == (0.0, 0.0, 0.0)
    assert r.events == EV_LIGHT_SIGNIFICANT
    r = b.step(energy=0.5, light=0.9, avail=1.0)  # both changed: availability wins ("solely")
    assert r.r_p[ENERGY] == 1.0
    assert r.events & EV_ENERGY_PREDICTION_MASK == EV_AVAIL_UP


def test_no_energy_prediction_while_energy_optimal() -> None:
    b = started(SHORT_HISTORY, light=0.3)
    r = b.step(energy=0.95, light=0.9, avail=1.0)
    assert r.events == EV_LIGHT_SIGNIFICANT | EV_AVAIL_SIGNIFICANT
    assert (r.r_p, r.phi, r.trigger) == ((0.0, 0.0, 0.0), 0.6, False)


def test_light_test_waits_for_a_minimum_history() -> None:
    """[DEFAULT D13] light_min_history: no light significance (hence no light prediction and no
    trigger) until that many values were recorded since the last trigger; availability is tested
    from the first value."""
    b = Both(GoalSpec(light_min_history=4))
    b.step(energy=0.5, light=0.3)  # step 0 triggers: history {0.3}
    for n in (1, 2, 3):  # histories of 1, 2, 3 values: the jump to 0.9 is not tested
        r = b.step(energy=0.5, light=0.9 if n == 3 else 0.3)
        assert not r.events & EV_LIGHT_SIGNIFICANT, n
    b = Both(GoalSpec(light_min_history=4))
    for _ in range(4):
        b.step(energy=0.5, light=0.3)  # t = 0 triggered; then a history of 4 values
    r = b.step(energy=0.5, light=0.9)
    assert r.events == EV_LIGHT_SIGNIFICANT | EV_LIGHT_UP | EV_TRIGGER
    r = b.step(energy=0.5, light=0.3, avail=1.0)  # one value since the trigger: availability only
    assert r.events & EV_AVAIL_SIGNIFICANT and not r.events & EV_LIGHT_SIGNIFICANT


def test_significance_needs_tolerance_and_sd() -> None:
    b = low_energy()  # light history {0.3, 0.3, 0.3}: sd = 0, only the tolerance applies
    assert not b.step(energy=0.5, light=0.315).events & EV_LIGHT_SIGNIFICANT
    b = low_energy()
    assert b.step(energy=0.5, light=0.33).events & EV_LIGHT_SIGNIFICANT
    b = low_energy()
    assert b.step(energy=0.5, light=0.5).trigger  # a light prediction: history restarts {0.5}
    for x in (0.3, 0.5, 0.3, 0.5):  # history {0.5, 0.3, 0.5, 0.3, 0.5}: mean 0.42, sd ≈ 0.098
        b.step(energy=0.5, light=x)
    assert not b.step(energy=0.5, light=0.6).events & EV_LIGHT_SIGNIFICANT  # 0.18 < 2.5 sd
    assert b.step(energy=0.5, light=0.9).events & EV_LIGHT_SIGNIFICANT


def test_no_progress_prediction_repeats_every_interval() -> None:
    goal = GoalSpec(activity_loss=0.0015)  # still: activity < 0.8 (Danger) from t = 134 on
    for triggers in (TriggerSpec(), TriggerSpec(on_activity_prediction=False)):
        b = Both(goal, triggers)
        fired = []
        for t in range(200):
            r = b.step(disp=STILL)
            if r.events & EV_NO_PROGRESS:
                fired.append(t)
                assert r.r_p == (0.0, 0.0, -1.0)
                assert r.trigger == triggers.on_activity_prediction
            elif t > 0:
                assert r.trigger == bool(r.events & EV_STATE_CHANGE_MASK)
        # Every 50 steps since the last trigger; the Danger transition at t = 134 restarts the
        # count. Whether the prediction itself triggers or not, the schedule is the same.
        assert fired == [50, 100, 184]


def test_no_progress_prediction_while_a_trigger_is_ignored() -> None:
    triggers = TriggerSpec(on_state_change=False, on_activity_prediction=False)
    b = Both(triggers=triggers)
    fired = [t for t in range(260) if b.step(disp=STILL).events & EV_NO_PROGRESS]
    assert fired == [50, 100, 150, 200, 250]  # regular, not every step after the first 50


def test_no_progress_needs_activity_below_optimal() -> None:
    b = Both()
    assert not any(b.step(disp=MOVING).events & EV_NO_PROGRESS for _ in range(120))
    b.set(value={ACTIVITY: 0.9})
    r = [b.step(disp=MOVING) for _ in range(60)]  # climbs back to optimal within 10 steps
    assert not any(x.events & EV_NO_PROGRESS for x in r)


def test_phi_with_no_progress() -> None:
    b = Both()
    phis = [b.step(disp=STILL).phi for _ in range(51)]
    assert phis[50] == pytest.approx(0.6 + 0.2 * -1.0 * 0.4, abs=1e-15)  # activity Target: r_s = 1
    assert set(phis[:50]) == {0.6}


def test_prediction_enters_phi_without_triggering() -> None:
    b = Both(triggers=TriggerSpec(on_energy_prediction=False))
    for _ in range(10):
        b.step(energy=0.5)
    r = b.step(energy=0.5, avail=1.0)
    assert r.r_p[ENERGY] == 1.0
    assert not r.trigger
    # No trigger, so the history is not cleared: ten 0s and a 1 (mean 1/11, sd ≈ 0.29), and
    # the next 1 is significant again (1 − 1/11 > 2.5 sd).
    r = b.step(energy=0.5, avail=1.0)
    assert r.events & EV_AVAIL_UP


# ---------------------------------------------------------------------------------------------
# Triggers (§5.8) and positive transitions
# ---------------------------------------------------------------------------------------------


def test_interval_mode_triggers_on_schedule_only() -> None:
    b = Both(triggers=TriggerSpec(mode="interval", interval=35))
    trig = [b.step(bump=t % 7 == 3, disp=STILL).trigger for t in range(106)]
    assert [t for t, x in enumerate(trig) if x] == [0, 35, 70, 105]


def test_switch_without_state_change() -> None:
    b = Both(triggers=TriggerSpec(on_state_change=False))
    assert b.step().trigger  # step 0
    r = b.step(bump=True)
    assert r.events & transition_bit(WELFARE, K_TO_DANGER)
    assert not r.trigger
    assert r.phi < 0  # the event still enters φ (spec §8)


def test_positive_since_spans_steps_until_the_next_trigger() -> None:
    b = Both(triggers=TriggerSpec(mode="interval", interval=10))
    b.step()
    b.set(state={WELFARE: DANGER}, value={WELFARE: 0.75}, dist={WELFARE: 0.15})
    r = b.step()  # Danger → Recovery at t = 1: positive, no trigger in interval mode
    assert (r.positive, r.positive_since, r.trigger) == (True, True, False)
    rs = [b.step() for _ in range(9)]  # t = 2 … 10; welfare reaches 0.9 (Target) at t = 15
    assert [x.positive_since for x in rs] == [True] * 9
    assert [x.positive for x in rs] == [False] * 9
    assert rs[-1].trigger
    r = b.step()
    assert not r.positive_since  # cleared by the trigger at t = 10


# ---------------------------------------------------------------------------------------------
# Random sequences: kernel vs reference, significance vs direct, batch invariance, round trip
# ---------------------------------------------------------------------------------------------

Inputs = tuple[np.ndarray, ...]


def random_inputs(seed: int, n: int, steps: int) -> Inputs:
    """(steps, n) arrays of energy, bump, disp, light, avail with regimes that visit every state."""
    rng = np.random.default_rng(seed)
    energy = np.empty((steps, n))
    bump = np.empty((steps, n), dtype=np.bool_)
    disp = np.empty((steps, n))
    light = np.empty((steps, n))
    avail = np.empty((steps, n))
    e = rng.uniform(0.3, 1.0, n)
    bumpy = rng.random(n) < 0.3
    still = rng.random(n) < 0.3
    level = rng.random(n)
    a = (rng.random(n) < 0.5).astype(np.float64)
    edges = np.array([1.0, 0.9, 0.6, 0.2, 0.0])
    for t in range(steps):
        e = np.clip(e - rng.uniform(0.0, 0.004, n) + (rng.random(n) < 0.01) * 0.5, 0.0, 1.0)
        on_edge = rng.random(n) < 0.02
        energy[t] = np.where(on_edge, rng.choice(edges, n), e)
        bumpy ^= rng.random(n) < 0.02
        bump[t] = rng.random(n) < np.where(bumpy, 0.5, 0.01)
        still ^= rng.random(n) < 0.01
        disp[t] = np.where(still, rng.choice([0.0, 0.5], n), rng.choice([5.0, 1.0, 0.99], n))
        level = np.where(rng.random(n) < 0.02, rng.random(n), level)
        light[t] = np.clip(level + rng.normal(0.0, 0.005, n), 0.0, 1.0)
        a = np.where(rng.random(n) < 0.02, 1.0 - a, a)
        avail[t] = a
    return energy, bump, disp, light, avail


CONFIGS: dict[str, tuple[GoalSpec, TriggerSpec]] = {
    "ebii": (DEFAULT, TriggerSpec()),
    "interval35": (DEFAULT, TriggerSpec(mode="interval")),
    "switch-state": (DEFAULT, TriggerSpec(on_state_change=False)),
    "switch-pred-all": (
        DEFAULT,
        TriggerSpec(on_energy_prediction=False, on_activity_prediction=False),
    ),
    "switch-pred-energy": (DEFAULT, TriggerSpec(on_energy_prediction=False)),
    "switch-pred-activity": (DEFAULT, TriggerSpec(on_activity_prediction=False)),
    "minus-energy": (GoalSpec(variables=("welfare", "activity")), TriggerSpec()),
    "minus-welfare": (GoalSpec(variables=("energy", "activity")), TriggerSpec()),
    "minus-activity": (GoalSpec(variables=("energy", "welfare")), TriggerSpec()),
    "alec3": (
        GoalSpec(
            c_t_to_target=0.0,
            c_t_to_danger=0.0,
            c_t_target_to_recovery=0.0,
            c_t_danger_to_recovery=0.0,
            c_p=0.0,
        ),
        TriggerSpec(),
    ),
    "odd": (
        GoalSpec(
            variables=("activity", "energy"),
            no_progress_interval=7,
            significance_tolerance=0.0,
            significance_sd=1.0,
            c_s=1.3,
        ),
        TriggerSpec(on_state_change=False),
    ),
}


def run_batch(
    params: Any, inputs: Inputs, gs: GoalState | None = None, t0: int = 0
) -> Iterator[tuple[int, GoalOut, GoalState]]:
    """Run the kernel over all steps of `inputs`, yielding after each step."""
    n = inputs[0].shape[1]
    gs = gs or GoalState.create(n)
    out = GoalOut.create(n)
    for k in range(inputs[0].shape[0]):
        e, b, d, li, a = (x[k] for x in inputs)
        goal_step(params, gs, t0 + k, e, b, d, li, a, out)
        yield t0 + k, out, gs


@pytest.mark.parametrize("name", list(CONFIGS))
def test_kernel_matches_reference(name: str) -> None:
    goal, triggers = CONFIGS[name]
    n, steps = 5, 1500
    inputs = random_inputs(seed=len(name), n=n, steps=steps)
    refs = [GoalReference(goal, triggers) for _ in range(n)]
    seen_events = 0
    seen_states: set[int] = set()
    gs = GoalState.create(n)
    for t, out, _ in run_batch(goal_params(goal, triggers), inputs, gs):
        for i, ref in enumerate(refs):
            e, _, d, li, a = (float(x[t, i]) for x in inputs)
            r = ref.step(t, e, bool(inputs[1][t, i]), d, li, a)
            assert out_row(out, i) == r, f"trial {i} step {t}"
            seen_events |= r.events
            seen_states.update(ref.state)
            quiet = not r.events & (
                EV_STATE_CHANGE_MASK | EV_ENERGY_PREDICTION_MASK | EV_NO_PROGRESS
            )
            if quiet and ref.state == [TARGET] * 3:
                assert r.phi == goal.c_s  # φ = c_s · 1 when all is Target and nothing happens
    for i, ref in enumerate(refs):
        assert_same_state(get_state(gs, i), ref.state_dict())
    assert seen_states == {TARGET, RECOVERY, DANGER}
    if triggers.mode == "events" or triggers.interval > goal.no_progress_interval:
        assert seen_events & EV_NO_PROGRESS  # (never fires when triggers come more often)
    assert seen_events & EV_ENERGY_PREDICTION_MASK


@pytest.mark.parametrize("name", ["ebii", "interval35", "switch-pred-all", "odd"])
def test_significance_and_predictions_against_direct(name: str) -> None:
    """Recompute footnote 3 and Eq. 10 from the full list of values since the last trigger."""
    goal, triggers = CONFIGS[name]
    n, steps = 4, 1500
    inputs = random_inputs(seed=100 + len(name), n=n, steps=steps)
    hist: list[list[list[float]]] = [[[], []] for _ in range(n)]
    last = [-1] * n
    checked = ambiguous = 0
    predictions = 0
    for t, out, gs in run_batch(goal_params(goal, triggers), inputs):
        for i in range(n):
            x = {LIGHT: float(inputs[3][t, i]), AVAILABILITY: float(inputs[4][t, i])}
            sig: dict[int, int] = {}
            clear = True
            for k, values in enumerate(hist[i]):
                sig[k] = 0
                enough = k != LIGHT or len(values) >= goal.light_min_history
                if values and enough and x[k] != float(np.mean(values)):
                    diff = x[k] - float(np.mean(values))
                    sd = float(np.std(values))
                    m1 = abs(diff) - goal.significance_tolerance
                    m2 = abs(diff) - goal.significance_sd * sd
                    if min(abs(m1), abs(m2)) < 1e-9:
                        clear = False
                    elif m1 > 0 and m2 > 0:
                        sig[k] = 1 if diff > 0 else -1
            events = int(out.events[i])
            if clear:
                checked += 1
                assert bool(events & EV_LIGHT_SIGNIFICANT) == (sig[LIGHT] != 0)
                assert bool(events & EV_AVAIL_SIGNIFICANT) == (sig[AVAILABILITY] != 0)
                rp_e = 0.0
                if gs.value[i, ENERGY] < goal.energy.optimal:
                    if sig[AVAILABILITY] > 0:
                        rp_e = x[AVAILABILITY]
                    elif sig[AVAILABILITY] < 0:
                        rp_e = -0.5 * (1 - x[AVAILABILITY])
                    elif sig[LIGHT] and x[LIGHT] > goal.light_prediction_min:
                        rp_e = (x[LIGHT] if sig[LIGHT] > 0 else -0.5 * (1 - x[LIGHT])) / 2
                assert out.r_p[i, ENERGY] == pytest.approx(rp_e, abs=1e-15)
                predictions += rp_e != 0.0
            else:
                ambiguous += 1
            since = t - last[i]
            low = gs.value[i, ACTIVITY] < goal.activity.optimal
            no_progress = low and since > 0 and since % goal.no_progress_interval == 0
            assert out.r_p[i, ACTIVITY] == (-1.0 if no_progress else 0.0)
            for k in (LIGHT, AVAILABILITY):
                if out.trigger[i]:
                    hist[i][k] = [x[k]]  # restart with the current value
                else:
                    hist[i][k].append(x[k])
            if out.trigger[i]:
                last[i] = t
    assert ambiguous < checked / 100
    assert predictions > 10


def test_batch_invariance() -> None:
    goal, triggers = CONFIGS["ebii"]
    params = goal_params(goal, triggers)
    batch = random_inputs(seed=7, n=50, steps=1000)
    alone = tuple(x[:, 17:18].copy() for x in batch)
    rows_batch = [out_row(out, 17) for _, out, _ in run_batch(params, batch)]
    rows_alone = [out_row(out, 0) for _, out, _ in run_batch(params, alone)]
    assert rows_batch == rows_alone
    assert len({r.events for r in rows_alone}) > 5


def test_state_round_trip_resumes_identically() -> None:
    goal, triggers = CONFIGS["switch-pred-all"]
    params = goal_params(goal, triggers)
    inputs = random_inputs(seed=3, n=6, steps=1200)
    first = tuple(x[:600] for x in inputs)
    second = tuple(x[600:] for x in inputs)
    gs = GoalState.create(6)
    for _ in run_batch(params, first, gs):
        pass
    restored = GoalState.create(6)
    for i in range(6):
        set_state(restored, 5 - i, get_state(gs, i))  # also permutes the trials
    for i in range(6):
        assert_same_state(get_state(restored, 5 - i), get_state(gs, i))
    perm = tuple(x[:, ::-1].copy() for x in second)
    a = [out_row(o, 0) for _, o, _ in run_batch(params, second, gs, 600)]
    b = [out_row(o, 5) for _, o, _ in run_batch(params, perm, restored, 600)]
    assert a == b
    with pytest.raises(ValueError, match="state keys"):
        set_state(gs, 0, {"value": np.ones(3)})


def test_goal_params_packing() -> None:
    p = goal_params(GoalSpec(variables=("activity", "energy"), w_energy=0.7), TriggerSpec())
    assert list(p.f[:3]) == [0.7, 0.0, 0.4]
    assert list(p.i[:3]) == [1, 0, 1]
    with pytest.raises(ValueError, match="model"):
        goal_params(GoalSpec(model="eb"), TriggerSpec())


def test_describe_events() -> None:
    mask = transition_bit(WELFARE, K_TO_DANGER) | EV_NO_PROGRESS | EV_TRIGGER
    assert describe_events(mask) == ["welfare to danger", "no-progress prediction", "trigger"]
    assert describe_events(0) == []
    all_bits = describe_events((1 << 20) - 1)
    assert len(all_bits) == len(set(all_bits)) == 20


# ---------------------------------------------------------------------------------------------
# Hypothesis properties
# ---------------------------------------------------------------------------------------------

unit = st.floats(0.0, 1.0)
step_inputs = st.tuples(
    unit, st.booleans(), st.floats(0.0, 10.0), unit, st.sampled_from([0.0, 1.0])
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    states=st.lists(st.sampled_from([TARGET, RECOVERY, DANGER]), min_size=3, max_size=3),
    values=st.lists(unit, min_size=3, max_size=3),
    dists=st.lists(unit, min_size=3, max_size=3),
    histories=st.lists(st.lists(unit, max_size=6), min_size=2, max_size=2),
    since=st.integers(1, 120),
    steps=st.lists(step_inputs, min_size=1, max_size=8),
)
def test_phi_is_bounded(
    states: list[int],
    values: list[float],
    dists: list[float],
    histories: list[list[float]],
    since: int,
    steps: list[tuple[float, bool, float, float, float]],
) -> None:
    """φ ∈ [−2.8, 2.8] for the Table 1 coefficients, from any state (spec §5.5)."""
    b = Both()
    b.t = 200
    b.set(
        state=states,
        value=values,
        dist=dists,
        sig_sum=[sum(h) for h in histories],
        sig_sumsq=[sum(x * x for x in h) for h in histories],
        sig_count=[len(h) for h in histories],
        last_trigger=200 - since,
    )
    for e, bump, d, li, a in steps:
        r = b.step(e, bump, d, li, a)
        assert -2.8 <= r.phi <= 2.8
        assert -1.0 <= r.r_s <= 1.0


@settings(max_examples=100, deadline=None)
@given(
    energies=st.lists(st.floats(0.6, 1.0), min_size=1, max_size=150),
    disp=st.floats(DEFAULT.activity_move_mm, 50.0),
    light=unit,
    avail=st.sampled_from([0.0, 1.0]),
)
def test_phi_is_c_s_when_all_target_and_nothing_happens(
    energies: list[float], disp: float, light: float, avail: float
) -> None:
    b = Both()
    for t, e in enumerate(energies):
        r = b.step(e, False, disp, light, avail)
        assert r.phi == 0.6
        assert r.trigger == (t == 0)
        assert r.events == (EV_TRIGGER if t == 0 else 0)


def test_phi_extremes() -> None:
    """Every variable to Target (2.6; no energy prediction is possible then) and every variable
    to Danger with energy at 0 (r_s = −1): −2.6."""
    b = started()
    b.set(state=[RECOVERY, DANGER, DANGER], value=[0.85, 0.95, 0.995], dist=[0.5, 0.5, 0.5])
    assert b.step(energy=0.95).phi == pytest.approx(2.6, abs=1e-15)
    b = started()
    b.set(value={ACTIVITY: 0.8})
    r = b.step(energy=0.0, bump=True, disp=STILL)
    assert r.events & EV_STATE_CHANGE_MASK == sum(transition_bit(h, K_TO_DANGER) for h in range(3))
    assert r.phi == pytest.approx(0.6 * -1.0 - 1.0 - 0.6 - 0.4, abs=1e-15)
