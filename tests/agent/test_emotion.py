"""EB's reconstructed emotion model (agent/eb.py): the batched kernel against the scalar
reference, hand-computed feeling → emotion → hormone dynamics, triggers, the spec, the preset, and
EB through the runner (determinism, checkpoint resume)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from agent import events, goals, homeostasis
from agent.eb import (
    ANGER,
    EATING,
    FEAR,
    HAPPINESS,
    HUNGER,
    N_EMOTIONS,
    N_FEELINGS,
    PAIN,
    PROXIMITY,
    RESTLESSNESS,
    SADNESS,
    SMELL,
    WARMTH,
    EmotionState,
    emotion_params,
    emotion_step,
    get_state,
    set_state,
)
from agent.events import (
    EV_EMOTION_DOMINANT,
    EV_EMOTION_DOWN,
    EV_EMOTION_TIMEOUT,
    EV_EMOTION_UP,
    EV_TRIGGER,
    transition_bit,
)
from agent.homeostasis import WELFARE, GoalOut, GoalState
from agent.presets import EBII, PRESETS, get_preset
from agent.reference.eb import EmotionReference
from agent.reference.goals import StepResult
from agent.spec import (
    EMOTIONS,
    FEELINGS,
    ControllerSpec,
    EmotionSpec,
    EmotionWeights,
    FeelingWeights,
    GoalSpec,
    TriggerSpec,
)
from lab.runner import Batch, decode_checkpoint, run_batch
from lab.spec import ExperimentSpec

EB = GoalSpec(model="eb")
SPEC = EB.emotion
EMOTIONAL = EV_EMOTION_DOMINANT | EV_EMOTION_UP | EV_EMOTION_DOWN | EV_EMOTION_TIMEOUT
MOVING, STILL = 5.0, 0.0

Inputs = tuple[np.ndarray, ...]  # energy, bump, disp, light, obstacle, avail: (steps, n)


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def out_row(out: GoalOut, i: int) -> StepResult:
    return StepResult(
        phi=float(out.phi[i]),
        trigger=bool(out.trigger[i]),
        positive=bool(out.positive[i]),
        positive_since=bool(out.positive_since[i]),
        events=int(out.events[i]),
        r_s=float(out.r_s[i]),
        r_p=(float(out.r_p[i, 0]), float(out.r_p[i, 1]), float(out.r_p[i, 2])),
    )


def assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


class Both:
    """One trial through the reference and the kernel (N = 1), checked bit for bit every step."""

    def __init__(self, goal: GoalSpec = EB, triggers: TriggerSpec | None = None) -> None:
        tr = triggers or TriggerSpec()
        self.ref = EmotionReference(goal, tr)
        self.params = emotion_params(goal, tr)
        self.gs = GoalState.create(1)
        self.es = EmotionState.create(1)
        self.out = GoalOut.create(1)
        self.t = 0

    def set(self, **fields: Any) -> None:
        """Overwrite EmotionState fields in both (e.g. hormone=[...])."""
        d = self.ref.state_dict()
        for name, v in fields.items():
            d[name] = np.array(v, dtype=d[name].dtype)
        self.ref.load_state_dicts(self.ref.goal_state_dict(), d)
        set_state(self.es, 0, d)

    def step(
        self,
        energy: float = 1.0,
        bump: bool = False,
        disp: float = MOVING,
        light: float = 0.0,
        obstacle: float = 0.0,
        avail: float = 0.0,
    ) -> StepResult:
        r = self.ref.step(self.t, energy, bump, disp, light, obstacle, avail)
        emotion_step(
            self.params,
            self.gs,
            self.es,
            self.t,
            np.array([energy]),
            np.array([bump]),
            np.array([disp]),
            np.array([light]),
            np.array([obstacle]),
            np.array([avail]),
            self.out,
        )
        assert out_row(self.out, 0) == r, f"kernel != reference at t={self.t}"
        assert_same(get_state(self.es, 0), self.ref.state_dict())
        assert_same(homeostasis.get_state(self.gs, 0), self.ref.goal_state_dict())
        self.t += 1
        return r

    @property
    def emotion(self) -> list[float]:
        return [float(x) for x in self.es.emotion[0]]

    @property
    def feeling(self) -> list[float]:
        return [float(x) for x in self.es.feeling[0]]

    @property
    def hormone(self) -> list[float]:
        return [float(x) for x in self.es.hormone[0]]


def random_inputs(seed: int, n: int, steps: int) -> Inputs:
    """(steps, n) inputs with regimes: feeding windows, bumpy and still spells, light jumps."""
    rng = np.random.default_rng(seed)
    shape = (steps, n)
    energy, disp, light, obstacle, avail = (np.empty(shape) for _ in range(5))
    bump = np.empty(shape, dtype=np.bool_)
    e = rng.uniform(0.3, 1.0, n)
    feeding = np.zeros(n, dtype=np.bool_)
    bumpy = rng.random(n) < 0.3
    still = rng.random(n) < 0.3
    level = rng.random(n)
    near = rng.random(n)
    for t in range(steps):
        feeding ^= rng.random(n) < np.where(feeding, 0.05, 0.01)
        gain = feeding * rng.uniform(0.0, 0.012, n)
        e = np.clip(e - rng.uniform(0.0, 0.003, n) + gain, 0.0, 1.0)
        energy[t] = e
        avail[t] = feeding.astype(np.float64)
        bumpy ^= rng.random(n) < 0.02
        bump[t] = rng.random(n) < np.where(bumpy, 0.5, 0.01)
        still ^= rng.random(n) < 0.008
        disp[t] = np.where(still, rng.choice([0.0, 0.5], n), rng.choice([5.0, 1.0, 0.99], n))
        level = np.where(rng.random(n) < 0.02, rng.random(n), level)
        light[t] = np.clip(level + rng.normal(0.0, 0.005, n), 0.0, 1.0)
        near = np.where(rng.random(n) < 0.03, rng.random(n), near)
        obstacle[t] = np.clip(near + rng.normal(0.0, 0.02, n), 0.0, 1.0)
    return energy, bump, disp, light, obstacle, avail


def run_kernel(
    params: Any,
    inputs: Inputs,
    gs: GoalState | None = None,
    es: EmotionState | None = None,
    t0: int = 0,
) -> Iterator[tuple[int, GoalOut, GoalState, EmotionState]]:
    n = inputs[0].shape[1]
    gs = gs or GoalState.create(n)
    es = es or EmotionState.create(n)
    out = GoalOut.create(n)
    for k in range(inputs[0].shape[0]):
        e, b, d, li, o, a = (x[k] for x in inputs)
        emotion_step(params, gs, es, t0 + k, e, b, d, li, o, a, out)
        yield t0 + k, out, gs, es


ODD = EmotionSpec(
    happiness=EmotionWeights(
        bias=0.3, feelings=FeelingWeights(eating=2.0, smell=0.7), hormone=FeelingWeights(smell=0.4)
    ),
    sadness=EmotionWeights(bias=0.1, feelings=FeelingWeights(hunger=0.9, warmth=-0.5)),
    fear=EmotionWeights(
        feelings=FeelingWeights(proximity=1.2), hormone=FeelingWeights(proximity=0.5)
    ),
    anger=EmotionWeights(
        bias=-0.1,
        feelings=FeelingWeights(restlessness=1.5, pain=0.6),
        hormone=FeelingWeights(hunger=0.3),
    ),
    pain_decay=0.5,
    eating_scale=0.002,
    restlessness_span=0.1,
    hormone_decay=0.8,
    intensity_tolerance=0.0,
    intensity_sd=1.0,
    unhappy_timeout=7,
)

CONFIGS: dict[str, tuple[GoalSpec, TriggerSpec]] = {
    "eb": (EB, TriggerSpec()),
    "interval35": (EB, TriggerSpec(mode="interval")),
    "no-timeout": (GoalSpec(model="eb", emotion=EmotionSpec(unhappy_timeout=0)), TriggerSpec()),
    "odd": (GoalSpec(model="eb", emotion=ODD, welfare_bump_drop=0.2), TriggerSpec()),
}


# ---------------------------------------------------------------------------------------------
# Kernel against reference; batch invariance; state round trip
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(CONFIGS))
def test_kernel_matches_reference(name: str) -> None:
    goal, triggers = CONFIGS[name]
    n, steps = 5, 1500
    inputs = random_inputs(seed=len(name), n=n, steps=steps)
    refs = [EmotionReference(goal, triggers) for _ in range(n)]
    seen_events = 0
    dominant = np.zeros(N_EMOTIONS, dtype=np.int64)
    triggers_seen = 0
    gs = GoalState.create(n)
    es = EmotionState.create(n)
    for t, out, _, _ in run_kernel(emotion_params(goal, triggers), inputs, gs, es):
        for i, ref in enumerate(refs):
            e, _, d, li, o, a = (float(x[t, i]) for x in inputs)
            r = ref.step(t, e, bool(inputs[1][t, i]), d, li, o, a)
            assert out_row(out, i) == r, f"trial {i} step {t}"
            seen_events |= r.events
            dominant[ref.dominant] += 1
            triggers_seen += r.trigger
    for i, ref in enumerate(refs):
        assert_same(get_state(es, i), ref.state_dict())
        assert_same(homeostasis.get_state(gs, i), ref.goal_state_dict())
    assert (dominant > 0).all(), f"every emotion should dominate sometimes: {dominant}"
    assert seen_events & EV_EMOTION_DOMINANT
    assert seen_events & EV_EMOTION_UP and seen_events & EV_EMOTION_DOWN
    assert seen_events & events.EV_STATE_CHANGE_MASK  # homeostatic states are still tracked
    timeout = goal.emotion.unhappy_timeout
    if timeout and (triggers.mode == "events" or triggers.interval > timeout):
        assert seen_events & EV_EMOTION_TIMEOUT  # (never when the schedule comes first)
    assert n * 20 < triggers_seen < n * steps / 2


def test_batch_invariance() -> None:
    params = emotion_params(EB, TriggerSpec())
    batch = random_inputs(seed=7, n=40, steps=1000)
    alone = tuple(x[:, 13:14].copy() for x in batch)
    rows_batch = [
        (out_row(o, 13), es.hormone[13].copy()) for _, o, _, es in run_kernel(params, batch)
    ]
    rows_alone = [
        (out_row(o, 0), es.hormone[0].copy()) for _, o, _, es in run_kernel(params, alone)
    ]
    assert [r for r, _ in rows_batch] == [r for r, _ in rows_alone]
    for (_, a), (_, b) in zip(rows_batch, rows_alone, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len({r.events for r, _ in rows_alone}) > 5


def test_state_round_trip_resumes_identically() -> None:
    params = emotion_params(EB, TriggerSpec())
    inputs = random_inputs(seed=3, n=6, steps=1200)
    first = tuple(x[:600] for x in inputs)
    second = tuple(x[600:] for x in inputs)
    gs, es = GoalState.create(6), EmotionState.create(6)
    for _ in run_kernel(params, first, gs, es):
        pass
    gs2, es2 = GoalState.create(6), EmotionState.create(6)
    for i in range(6):  # also permutes the trials
        homeostasis.set_state(gs2, 5 - i, homeostasis.get_state(gs, i))
        set_state(es2, 5 - i, get_state(es, i))
    for i in range(6):
        assert_same(get_state(es2, 5 - i), get_state(es, i))
    assert es.hormone.any() and (es.dominant >= 0).all()
    perm = tuple(x[:, ::-1].copy() for x in second)
    a = [out_row(o, 0) for _, o, _, _ in run_kernel(params, second, gs, es, 600)]
    b = [out_row(o, 5) for _, o, _, _ in run_kernel(params, perm, gs2, es2, 600)]
    assert a == b
    with pytest.raises(ValueError, match="emotion state keys"):
        set_state(es, 0, {"hormone": np.zeros(4)})


def test_values_are_exactly_ebii() -> None:
    """EB feeds the Q-nets the same energy, welfare, activity (and keeps the same states)."""
    inputs = random_inputs(seed=11, n=4, steps=800)
    ebii = homeostasis.goal_params(GoalSpec(), TriggerSpec())
    gs_h = GoalState.create(4)
    out_h = GoalOut.create(4)
    for t, _, gs, _ in run_kernel(emotion_params(EB, TriggerSpec()), inputs):
        e, b, d, li, _, a = (x[t] for x in inputs)
        goals.goal_step(ebii, gs_h, t, e, b, d, li, a, out_h)
        np.testing.assert_array_equal(gs.value, gs_h.value)
        np.testing.assert_array_equal(gs.state, gs_h.state)
    assert gs_h.value[:, 1:].min() < 0.5  # welfare and activity moved


# ---------------------------------------------------------------------------------------------
# Hand-computed dynamics (default EmotionSpec)
# ---------------------------------------------------------------------------------------------


def test_first_step_is_resting_happiness() -> None:
    b = Both()
    r = b.step()
    assert b.feeling == [0.0] * N_FEELINGS
    # happiness = bias 0.5; sadness −0.1, fear −0.3, anger −0.2 clip to 0
    assert b.emotion == [0.5, 0.0, 0.0, 0.0]
    assert r.phi == 0.5
    assert r.trigger and r.events == EV_TRIGGER  # step 0; no "change" without a previous step
    assert not r.positive  # no rise to dominance at step 0
    assert b.hormone == [0.5, 0.0, 0.0, 0.0]
    assert (r.r_s, r.r_p) == (0.0, (0.0, 0.0, 0.0))


def test_bump_makes_fear_dominant_and_hormones_bias_perception() -> None:
    b = Both()
    b.step()
    r = b.step(bump=True, obstacle=0.5)
    # perceived pain = 1 + M[pain, happiness]·H_happiness = 1 − 0.2·0.5 = 0.9
    pain = 1.0 - 0.2 * 0.5
    assert b.feeling[PAIN] == pytest.approx(pain)
    assert b.feeling[HUNGER] == 0.0  # 0 − 0.2·0.5 clips at 0
    assert b.feeling[PROXIMITY] == 0.5
    happiness = 0.5 - 0.5 * pain
    fear = -0.3 + 0.4 * pain + 0.7 * 0.5
    anger = -0.2 + 0.4 * pain
    assert b.emotion == pytest.approx([happiness, 0.0, fear, anger])
    assert r.phi == pytest.approx(-fear)
    assert r.trigger and r.events & EV_EMOTION_DOMINANT
    assert r.events & transition_bit(WELFARE, events.K_TO_DANGER)  # informational
    # hormones: max(E, 0.95·H)
    assert b.hormone == pytest.approx([0.95 * 0.5, 0.0, fear, anger])

    h = b.hormone
    r = b.step(obstacle=0.5)  # no bump: pain decays to 0.9, perceived through three hormones
    pain2 = min(1.0, 0.9 - 0.2 * h[HAPPINESS] + 0.3 * h[FEAR] + 0.2 * h[ANGER])
    prox2 = 0.5 + 0.3 * h[FEAR]
    assert b.feeling[PAIN] == pytest.approx(pain2)
    assert b.feeling[PROXIMITY] == pytest.approx(prox2)
    assert b.emotion[FEAR] == pytest.approx(-0.3 + 0.4 * pain2 + 0.7 * prox2)
    assert b.es.pain[0] == pytest.approx(0.9)  # the raw pain is what decays
    assert r.phi == pytest.approx(-b.emotion[FEAR])


def test_hormones_decay_slowly_after_the_emotion() -> None:
    b = Both()
    b.step()
    b.step(bump=True, obstacle=1.0)
    fear_h = b.hormone[FEAR]
    assert fear_h == pytest.approx(-0.3 + 0.4 * 0.9 + 0.7 * 1.0)
    for k in range(1, 30):
        b.step(obstacle=0.0)
        # the fear felt now is far below the hormone, which only decays
        assert b.emotion[FEAR] < b.hormone[FEAR]
        assert b.hormone[FEAR] == pytest.approx(0.95**k * fear_h)


def test_eating_is_joy_and_hunger_sadness() -> None:
    b = Both()
    b.step(energy=0.5)
    # hunger 0.5: happiness 0.5 − 0.3·0.5 = 0.35; sadness 0.75·0.5 = 0.375 dominates
    assert b.emotion == pytest.approx([0.35, 0.375, 0.0, 0.0])
    assert b.out.phi[0] == pytest.approx(-0.375)
    h = b.hormone
    r = b.step(energy=0.501, avail=1.0)  # gain 0.001 = 0.2 · eating_scale
    hunger = 0.499 - 0.2 * h[HAPPINESS]  # sadness has no hormone on hunger
    assert b.feeling[HUNGER] == pytest.approx(hunger)
    assert b.feeling[EATING] == pytest.approx(0.2)
    assert b.feeling[WARMTH] == 1.0
    happiness = 0.5 - 0.3 * hunger + 0.2 + 0.3
    assert b.emotion[HAPPINESS] == pytest.approx(happiness)
    assert r.phi == pytest.approx(happiness)
    assert r.positive and r.positive_since and r.trigger  # happiness rose to dominance
    r = b.step(energy=0.6)  # a big gain saturates eating, and happiness, at 1
    assert b.feeling[EATING] == 1.0
    assert b.emotion[HAPPINESS] == 1.0
    assert not r.positive


def test_restlessness_from_not_moving() -> None:
    b = Both()
    b.step()
    for _ in range(60):
        b.step(disp=STILL)
    activity = float(b.gs.value[0, 2])
    assert activity == pytest.approx(1.0 - 60 * 0.002)
    raw = (1.0 - activity) / SPEC.restlessness_span
    h = b.es.hormone[0]
    # the anger hormone feeds restlessness: its perceived value is above the raw one
    assert b.feeling[RESTLESSNESS] >= raw
    assert b.feeling[RESTLESSNESS] == pytest.approx(min(1.0, raw + 0.3 * h[ANGER]), abs=0.05)
    for _ in range(60):
        b.step(disp=STILL)
    assert int(b.es.dominant[0]) == ANGER  # stuck still: frustration wins
    assert b.out.phi[0] < 0


def test_smell_pleases_a_little_and_significant_changes_trigger() -> None:
    b = Both()
    for _ in range(5):
        r = b.step(light=0.0)
    assert not r.trigger
    r = b.step(light=0.4)  # happiness +0.1·0.4 = 0.04: within the tolerance 0.05
    assert b.feeling[SMELL] == 0.4
    assert b.emotion[HAPPINESS] == pytest.approx(0.54)
    assert not r.trigger
    r = b.step(light=0.8)  # 0.58 against the mean of 0.5 × 5 and 0.54: +0.073 > 0.05, sd ≈ 0.015
    assert b.emotion[HAPPINESS] == pytest.approx(0.58)
    assert r.trigger and r.events & EV_EMOTION_UP and not r.events & EV_EMOTION_DOMINANT
    r = b.step(light=0.8)  # the history restarted at 0.58
    assert not r.trigger
    r = b.step(light=0.7)  # −0.01
    assert not r.trigger
    r = b.step(light=0.0)
    assert r.trigger and r.events & EV_EMOTION_DOWN
    assert b.emotion[SADNESS] == 0.0  # (light relieves sadness, none here at full energy)


@pytest.mark.parametrize("timeout", [50, 0])
def test_unhappy_timeout_re_selects_a_steady_bad_state(timeout: int) -> None:
    """Pushing a wall: fear at a constant 0.8 (−0.3 + 0.4 · pain + 0.7 · proximity, both felt at
    their ceiling of 1), which no significance test ever flags."""
    b = Both(GoalSpec(model="eb", emotion=EmotionSpec(unhappy_timeout=timeout)))
    trig = [b.step(bump=t > 0, obstacle=1.0).trigger for t in range(200)]
    assert int(b.es.dominant[0]) == FEAR and b.emotion[FEAR] == pytest.approx(0.8)
    steps = [t for t, x in enumerate(trig) if x]
    assert steps == ([0, 1, 51, 101, 151] if timeout else [0, 1])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    hormone=st.lists(st.floats(0, 1), min_size=4, max_size=4),
    dominant=st.integers(-1, 3),
    pain=st.floats(0, 1),
    energy_prev=st.floats(0, 1),
    energy=st.floats(0, 1),
    bump=st.booleans(),
    disp=st.sampled_from([0.0, 5.0]),
    light=st.floats(0, 1),
    obstacle=st.floats(0, 1),
    avail=st.sampled_from([0.0, 1.0]),
)
def test_phi_sign_follows_the_dominant_emotion(
    hormone: list[float],
    dominant: int,
    pain: float,
    energy_prev: float,
    energy: float,
    bump: bool,
    disp: float,
    light: float,
    obstacle: float,
    avail: float,
) -> None:
    b = Both()
    b.t = 5
    b.set(hormone=hormone, dominant=dominant, pain=pain, energy_prev=energy_prev)
    r = b.step(energy, bump, disp, light, obstacle, avail)
    emo = b.emotion
    d = int(b.es.dominant[0])
    assert all(0.0 <= x <= 1.0 for x in emo) and all(0.0 <= x <= 1.0 for x in b.feeling)
    assert d == int(np.argmax(emo))  # the first maximum
    assert abs(r.phi) == max(emo)
    if d == HAPPINESS:
        assert r.phi >= 0.0
    else:
        assert r.phi < 0.0  # strictly: another emotion only dominates above happiness ≥ 0
    assert r.positive == (d == HAPPINESS and dominant not in (-1, HAPPINESS))
    assert bool(r.events & EV_EMOTION_DOMINANT) == (dominant >= 0 and d != dominant)
    assert all(h >= e for h, e in zip(b.hormone, emo, strict=True))


def test_interval_mode_uses_the_schedule_only() -> None:
    b = Both(triggers=TriggerSpec(mode="interval", interval=10))
    trig = [b.step(bump=t % 7 == 3, obstacle=0.6, light=(t % 5) / 5).trigger for t in range(40)]
    assert [t for t, x in enumerate(trig) if x] == [0, 10, 20, 30]


# ---------------------------------------------------------------------------------------------
# Spec, params, preset, builder
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"hormone_decay": 1.0}, "hormone_decay"),
        ({"pain_decay": -0.1}, "pain_decay"),
        ({"eating_scale": 0.0}, "eating_scale"),
        ({"restlessness_span": 1.5}, "restlessness_span"),
        ({"intensity_tolerance": 2.0}, "intensity_tolerance"),
        ({"intensity_sd": -1.0}, "intensity_sd"),
        ({"unhappy_timeout": -1}, "unhappy_timeout"),
        ({"happiness": {"bias": 11.0}}, "happiness.bias"),
        ({"fear": {"feelings": {"proximity": -20.0}}}, "fear.feelings.proximity"),
        ({"anger": {"hormone": {"pain": 10.5}}}, "anger.hormone.pain"),
        ({"sadness": {"feelings": {"temperature": 1.0}}}, "sadness.feelings.temperature"),
        ({"surprise": {}}, "surprise"),
    ],
)
def test_bad_emotion_spec_is_rejected_naming_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValidationError, match=field.replace(".", r"\.")):
        EmotionSpec.model_validate(kwargs)
    with pytest.raises(ValidationError, match=r"emotion\." + field.replace(".", r"\.")):
        GoalSpec.model_validate({"model": "eb", "emotion": kwargs})


def test_spec_tables_and_packing() -> None:
    assert tuple(FeelingWeights.model_fields) == FEELINGS
    assert EMOTIONS == ("happiness", "sadness", "fear", "anger")
    p = emotion_params(EB, TriggerSpec())
    assert p.w.shape == (4, 7) and p.m.shape == (7, 4)
    assert p.w[HAPPINESS, EATING] == SPEC.happiness.feelings.eating == 1.0
    assert p.m[PROXIMITY, FEAR] == SPEC.fear.hormone.proximity == 0.3
    assert list(p.bias) == [0.5, 0.0, -0.3, -0.2]
    assert not p.w.flags.writeable
    with pytest.raises(ValueError, match="model"):
        emotion_params(GoalSpec(), TriggerSpec())
    with pytest.raises(ValueError, match="model"):
        homeostasis.goal_params(EB, TriggerSpec())


def test_dumps_keep_homeostatic_specs_unchanged() -> None:
    """An unused default emotion block is not dumped: EBII's JSON and experiment hash do not
    depend on EB's defaults."""
    assert "emotion" not in GoalSpec().model_dump()
    assert "emotion" in EB.model_dump()
    custom = GoalSpec(emotion=EmotionSpec(hormone_decay=0.5))
    for g in (GoalSpec(), EB, custom, GoalSpec(model="eb", emotion=ODD)):
        assert GoalSpec.model_validate(g.model_dump()) == g
        assert GoalSpec.model_validate_json(g.model_dump_json()) == g
    # the serializer keeps GoalSpec's typed JSON schema (OpenAPI, the frontend's types)
    schema = GoalSpec.model_json_schema(mode="serialization")
    assert {"model", "c_s", "emotion"} <= set(schema["properties"])


def test_eb_preset_is_ebii_with_the_emotion_model() -> None:
    eb = get_preset("eb")
    assert eb.goal.model == "eb" and eb.goal.emotion == EmotionSpec()
    assert PRESETS["eb"].paper_ref == "Table 3, EB"
    assert "reconstructed" in PRESETS["eb"].description
    assert "assumed" in PRESETS["eb"].description
    a, b = eb.model_dump(), EBII.model_dump()
    a["goal"].pop("emotion")
    a["goal"]["model"] = "homeostatic"
    assert {**a, "name": "ebii"} == b


def test_the_builder_branches_on_the_goal_model_not_the_name() -> None:
    def batch(spec: ControllerSpec) -> Batch:
        return Batch(ExperimentSpec(controller=spec, trials=1, steps=300, period=300), [0])

    assert batch(ControllerSpec(name="ebii", goal=EB)).ctrl.es is not None
    assert batch(EBII.model_copy(update={"name": "eb"})).ctrl.es is None
    alec_eb = batch(get_preset("alec-ii").model_copy(update={"goal": EB}))  # EB with rules
    alec_eb.run_steps(0, 300)
    assert alec_eb.ctrl.es is not None and alec_eb.ctrl.triggers[0] > 5
    assert alec_eb.ctrl.es.hormone.any()
    assert alec_eb.ctrl.rules is not None


# ---------------------------------------------------------------------------------------------
# Through the runner
# ---------------------------------------------------------------------------------------------


def test_eb_run_is_deterministic_and_resumes_bit_identically() -> None:
    exp = ExperimentSpec(controller=get_preset("eb"), trials=2, steps=2000, period=1000, seed=5)
    full = list(run_batch(exp, [0, 1]))
    again = list(run_batch(exp, [0, 1]))
    assert [e.records for e in full] == [e.records for e in again]
    assert full[1].checkpoints == again[1].checkpoints
    first = next(iter(run_batch(exp, [1, 0], checkpoint_every=1)))
    resumed = list(run_batch(exp, [0, 1], resume=first.checkpoints))
    assert resumed[0].records == full[1].records
    assert resumed[0].checkpoints == full[1].checkpoints
    _, arrays = decode_checkpoint(full[1].checkpoints[0])
    assert {"e.hormone", "e.dominant", "e.sig_count", "g.value"} <= set(arrays)
    assert arrays["e.hormone"].shape == (N_EMOTIONS,)
    assert full[0].records[0].values["energy"] > 0.0
