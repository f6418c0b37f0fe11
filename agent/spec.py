"""Controllers as data: one frozen `ControllerSpec` describes every controller of the paper.

EB, EBII, ALEC I/II/III, LEC, Random and every ablation are values of this type
(`agent/presets.py`); a single builder turns a spec into runtime objects. Each field carries its
provenance: [PAPER] Gadanho 2003 (equation/table given), [DEFAULT] ours to calibrate (spec §12).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Self

from pydantic import (
    BaseModel,
    Field,
    SerializerFunctionWrapHandler,
    model_serializer,
    model_validator,
)

from sim.spec import SPEC_CONFIG, Name, reject_loose_ints

Variable = Literal["energy", "welfare", "activity"]
VARIABLES: tuple[Variable, ...] = ("energy", "welfare", "activity")
"""The homeostatic variables, in the order used by every array (spec §5.1)."""

INPUTS = ("energy", "welfare", "activity", "light", "obstacle", "availability")
"""The six state inputs of the Q-nets and rules, in array order (spec §3.4)."""

BEHAVIOURS = ("avoid_obstacles", "seek_light", "wall_following")
"""The three behaviours, in array order (spec §4)."""

FEELINGS = ("hunger", "pain", "restlessness", "eating", "smell", "warmth", "proximity")
"""The feelings of the reconstructed EB emotion model, in array order (`agent/eb.py`)."""

EMOTIONS = ("happiness", "sadness", "fear", "anger")
"""The four emotions of EB [spec §6.3, RECALLED], in array order; ties of intensity go to the
earlier one."""

Unit = Annotated[float, Field(ge=0, le=1)]
Coefficient = Annotated[float, Field(ge=-10, le=10)]
"""A c_t(s_h) of Table 1 (±1 and ±0.4 in the paper); the bound keeps φ's range finite."""


class Frozen(BaseModel):
    # finite floats only, as every spec; each field's docstring is its OpenAPI description
    model_config = SPEC_CONFIG

    @model_validator(mode="before")
    @classmethod
    def _strict_ints(cls, data: Any) -> Any:
        return reject_loose_ints(cls, data)


class Categories(Frozen):
    """Lower bounds of the value categories of one variable (Table 2; intervals high→low)."""

    optimal: Unit
    """Values ≥ this are optimal."""
    acceptable: Unit
    """Values in [acceptable, optimal) are acceptable."""
    deficient: Unit
    """Values in [deficient, acceptable) are deficient; below is dangerous. Equal to
    `acceptable` for variables without a deficient band (welfare, activity)."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not (self.optimal >= self.acceptable >= self.deficient):
            raise ValueError("need optimal >= acceptable >= deficient")
        return self


Weight = Annotated[float, Field(ge=-10, le=10)]


class FeelingWeights(Frozen):
    """One weight per EB feeling (`FEELINGS`); all [DEFAULT], 0 unless set."""

    hunger: Weight = 0.0
    """hunger = 1 − energy."""
    pain: Weight = 0.0
    """pain = 1 on a step with BUMP, then decaying by `EmotionSpec.pain_decay` per step."""
    restlessness: Weight = 0.0
    """restlessness = (1 − activity) / `EmotionSpec.restlessness_span`, clipped to [0, 1]."""
    eating: Weight = 0.0
    """eating = energy gained this step / `EmotionSpec.eating_scale`, clipped to [0, 1]."""
    smell: Weight = 0.0
    """smell = light intensity I_l."""
    warmth: Weight = 0.0
    """warmth = energy availability I_a (a nearby source is releasing)."""
    proximity: Weight = 0.0
    """proximity = obstacle density I_o."""

    def vector(self) -> tuple[float, ...]:
        """The weights in `FEELINGS` order."""
        return tuple(float(getattr(self, f)) for f in FEELINGS)


class EmotionWeights(Frozen):
    """One EB emotion e [DEFAULT]: intensity E_e = clip(bias + Σ_f feelings_f · F̃_f, 0, 1) from the
    perceived feelings F̃; its hormone level H_e adds hormone_f · H_e to each perceived feeling f
    of the next step (the recurrent "emotions influence perception" of Gadanho & Hallam 2001b)."""

    bias: Weight = 0.0
    """Intensity with every feeling at 0 (happiness: the resting well-being)."""
    feelings: FeelingWeights = FeelingWeights()
    """How strongly each perceived feeling drives this emotion (negative: inhibits it)."""
    hormone: FeelingWeights = FeelingWeights()
    """How strongly this emotion's hormone biases the perception of each feeling."""


class EmotionSpec(Frozen):
    """The reconstructed EB emotion model (spec §6.3; `agent/eb.py`). Gadanho & Hallam (2001b)
    were not retrievable: the structure (feelings → four emotions, hormone feedback on perception,
    φ = ± intensity of the dominant emotion, triggers on emotional change) follows spec §6.3 and
    the paper's §3.1 summary; every number below is [DEFAULT], not from the original."""

    happiness: EmotionWeights = EmotionWeights(
        bias=0.5,
        feelings=FeelingWeights(
            hunger=-0.3, pain=-0.5, restlessness=-0.5, eating=1.0, smell=0.1, warmth=0.3
        ),
        hormone=FeelingWeights(hunger=-0.2, pain=-0.2),
    )
    """[DEFAULT] content at rest (0.5, cf. EBII's 0.6 when all is Target); eating is joy; hunger,
    pain and restlessness spoil it; light and a releasing source please a little. Its hormone
    dulls perceived hunger and pain. Hunger −0.3 (was −0.5; `docs/calibration.md` §10): happiness
    outweighs sadness down to energy ≈ 0.5."""
    sadness: EmotionWeights = EmotionWeights(
        bias=0.0, feelings=FeelingWeights(hunger=0.75, restlessness=0.3, smell=-0.3, warmth=-0.3)
    )
    """[DEFAULT] hunger (and inactivity); overtakes resting happiness below energy ≈ 0.5. Light
    and a releasing source relieve it, so that a hungry robot notices food coming (the role of
    EBII's energy predictions). At most 0.75 from hunger and no hormone loop (`docs/calibration.md`
    §10): the first reconstruction's sadness (hunger 1.0, bias −0.1, its hormone adding 0.2 to
    perceived hunger) reached 1 at low energy, where a robot pinned against a guard then felt no
    worse than a free one (every negative emotion at 1, φ = −1), and half its trials were pinned
    by 3 M steps. Now a free starving robot feels −0.75 and a pinned one −1 (anger)."""
    fear: EmotionWeights = EmotionWeights(
        bias=-0.3,
        feelings=FeelingWeights(pain=0.4, proximity=0.7),
        hormone=FeelingWeights(pain=0.3, proximity=0.3),
    )
    """[DEFAULT] obstacles close by and pain; dominant after a bump. Its hormone makes pain and
    obstacles felt more. Pain 0.4 and proximity 0.7 (were 0.5, 0.8; `docs/calibration.md` §10):
    a bump alone stays short of 1, so that fear near a wall is not already the worst feeling."""
    anger: EmotionWeights = EmotionWeights(
        bias=-0.2,
        feelings=FeelingWeights(pain=0.4, restlessness=1.0),
        hormone=FeelingWeights(pain=0.2, restlessness=0.3),
    )
    """[DEFAULT] frustrated movement: restlessness (and pain). Its hormone makes both felt more."""
    pain_decay: Annotated[float, Field(ge=0, lt=1)] = 0.9
    """[DEFAULT] pain is 1 on a step with BUMP and is multiplied by this on every other step."""
    eating_scale: Annotated[float, Field(gt=0, le=1)] = 0.005
    """[DEFAULT] eating = clip(net energy gained this step / this, 0, 1): saturated on a step
    with the back to a releasing lamp (gain ≈ 0.015–0.025 with the world's G = 0.05, θ = 0.2),
    partial when the rear sensors catch only a little of its light."""
    restlessness_span: Annotated[float, Field(gt=0, le=1)] = 0.5
    """[DEFAULT] restlessness = clip((1 − activity) / this, 0, 1): 1 once activity falls to 0.5,
    after 250 steps standing still. 0.5 (was 0.2, 1 at activity 0.8, Table 2's dangerous bound;
    `docs/calibration.md` §11): with §11's Q-nets (T 0.1) a robot standing in a lamp's light
    while it charges was fully restless within 100 steps, so EB learned to shun avoid obstacles,
    the behaviour that stands still once clear (5 % of its steps, EBII's 30 %), and collided in
    4.2 % of its steps with 0.29 energy; at 0.5, 1.1 % and 0.49 (20 × 3,000,000, seed 1)."""
    hormone_decay: Annotated[float, Field(ge=0, lt=1)] = 0.95
    """[DEFAULT] H_e ← max(E_e, this · H_e): a hormone rises at once with its emotion and decays
    slowly (half-life ≈ 14 steps)."""
    intensity_tolerance: Annotated[float, Field(ge=0, le=1)] = 0.05
    """[DEFAULT] a change of the dominant intensity must exceed this (footnote 3's test; its 0.02
    would let the proximity sensors' noise, through fear, trigger every few steps near walls)."""
    intensity_sd: Annotated[float, Field(ge=0, le=100)] = 2.5
    """[DEFAULT; PAPER fn 3's ξ] and this many standard deviations of the intensities
    recorded since the last trigger."""
    unhappy_timeout: Annotated[int, Field(ge=0, le=1_000_000)] = 50
    """[DEFAULT, like D12] while an emotion other than happiness is dominant, re-select every this
    many steps since the last trigger (0: never). Without it a robot stuck in a steady bad state
    (pushing a wall) would never switch again: slow drifts never pass the footnote 3 test."""

    def emotions(self) -> tuple[EmotionWeights, ...]:
        """The four emotions in `EMOTIONS` order."""
        return tuple(getattr(self, e) for e in EMOTIONS)


class GoalSpec(Frozen):
    """The EBII goal system: homeostasis, well-being φ (Eq. 1–4), predictions (Eq. 10)."""

    model: Literal["homeostatic", "eb"] = "homeostatic"
    """'homeostatic' is EBII's goal system (paper §3.1); 'eb' the reconstructed EB emotion model."""
    variables: Annotated[tuple[Variable, ...], Field(max_length=len(VARIABLES))] = VARIABLES
    """H of Eq. 1–4: the variables whose terms count in φ (Table 4 drops one at a time)."""
    w_energy: Unit = 1.0
    """[PAPER §5.2] weight w_h of energy."""
    w_welfare: Unit = 0.6
    """[PAPER §5.2] weight w_h of welfare."""
    w_activity: Unit = 0.4
    """[PAPER §5.2] weight w_h of activity."""
    energy: Categories = Categories(optimal=0.9, acceptable=0.6, deficient=0.2)
    """[PAPER Table 2] energy: optimal [1, 0.9], acceptable (0.9, 0.6], deficient (0.6, 0.2]."""
    welfare: Categories = Categories(optimal=0.9, acceptable=0.7, deficient=0.7)
    """[PAPER Table 2] welfare: optimal [1, 0.9], acceptable (0.9, 0.7], no deficient band."""
    activity: Categories = Categories(optimal=1.0, acceptable=0.8, deficient=0.8)
    """[PAPER Table 2] activity: optimal [1, 1]; acceptable read as (1.0, 0.8] (spec §5.2 closes
    the table's (1.0, 0.9) gap), no deficient band."""
    c_s: Annotated[float, Field(ge=0, le=10)] = 0.6
    """[PAPER Table 1] state coefficient c_s of Eq. 1."""
    c_t_to_target: Coefficient = 1.0
    """[PAPER Table 1] c_t(s_h) when s_h changed to Target."""
    c_t_to_danger: Coefficient = -1.0
    """[PAPER Table 1] c_t(s_h) when s_h changed to Danger."""
    c_t_target_to_recovery: Coefficient = -0.4
    """[PAPER Table 1] c_t(s_h) for Target → Recovery."""
    c_t_danger_to_recovery: Coefficient = 0.4
    """[PAPER Table 1] c_t(s_h) for Danger → Recovery."""
    c_p: Annotated[float, Field(ge=0, le=10)] = 0.2
    """[PAPER Table 1] prediction coefficient c_p of Eq. 1."""
    welfare_bump_drop: Unit = 0.35
    """[DEFAULT D10] welfare lost on a step with BUMP (one bump from 1.0 lands in Danger)."""
    welfare_recovery: Unit = 0.01
    """[DEFAULT D10] welfare regained on a collision-free step."""
    activity_move_mm: Annotated[float, Field(ge=0, le=100)] = 1.0
    """[DEFAULT D11] a step whose displacement reaches this counts as moving."""
    activity_gain: Unit = 0.01
    """[DEFAULT D11] activity gained on a moving step."""
    activity_loss: Unit = 0.002
    """[DEFAULT D11] activity lost on a still step ([PAPER] 'slowly decreases')."""
    significance_tolerance: Annotated[float, Field(ge=0, le=1)] = 0.02
    """[PAPER fn 3] a change must exceed this absolute tolerance."""
    significance_sd: Annotated[float, Field(ge=0, le=100)] = 2.5
    """[PAPER fn 3] and this many standard deviations of the values since the last trigger."""
    light_min_history: Annotated[int, Field(ge=1, le=1_000_000)] = 10
    """[DEFAULT D13] footnote 3's test of the light intensity needs at least this many values
    recorded since the last trigger: a *statistical* difference needs a sample to estimate the
    spread from. With 1 (the first calibration) the value right after a trigger is tested
    against a single value with no spread, so near a lamp Michel's ±5 % light noise alone
    passes, and light predictions re-trigger every 3–4 steps (an EBII robot pinned against a
    guard re-selected 25,624 times in 105,000 steps, its φ alternating −0.54/−0.62, which held
    the pinned behaviour's Q at its fixed point). 10 (docs/calibration.md §7): no-learning
    0.22 ± 0.07 energy against 0.16 with 5 and 0.004 with 1 (12 × 150,000 steps)."""
    light_prediction_min: Unit = 0.4
    """[PAPER §5.2] a light prediction needs light intensity above this."""
    no_progress_interval: Annotated[int, Field(ge=1, le=1_000_000)] = 50
    """[DEFAULT D12] while activity < 1, a negative activity prediction (r_p = −1) is emitted
    when this many steps have passed since the last trigger ([PAPER] 'regular intervals')."""
    emotion: EmotionSpec = EmotionSpec()
    """The EB emotion model; used only when `model` is 'eb' (the value dynamics above, spec
    §5.4, stay in force for the Q-net inputs)."""

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler):  # type: ignore[no-untyped-def]
        # An unused, default emotion block is left out of dumps: the JSON of a homeostatic spec
        # and its experiment hash (lab.runner; checkpoints carry it) then neither carry nor
        # depend on EB's parameters, so recalibrating EB's defaults does not invalidate EBII
        # runs. Validation fills the default back in. (No return annotation: pydantic would
        # take it as the serialization JSON schema of GoalSpec.)
        data: dict[str, Any] = handler(self)
        if self.model == "homeostatic" and self.emotion == EmotionSpec():
            data.pop("emotion", None)
        return data

    @model_validator(mode="after")
    def _variables(self) -> Self:
        if len(set(self.variables)) != len(self.variables):
            raise ValueError("variables: each variable may appear once")
        return self

    def weights(self) -> tuple[float, float, float]:
        """w_h in VARIABLES order, zero for a variable outside H."""
        w = {"energy": self.w_energy, "welfare": self.w_welfare, "activity": self.w_activity}
        return tuple(w[v] if v in self.variables else 0.0 for v in VARIABLES)  # type: ignore[return-value]


class TriggerSpec(Frozen):
    """When the controller re-selects a behaviour (paper §3.1, Table 4 'behaviour switching')."""

    mode: Literal["events", "interval"] = "events"
    """'events': EBII's asynchronous triggers; 'interval': a fixed schedule (Random, LEC)."""
    interval: Annotated[int, Field(ge=1, le=1_000_000)] = 35
    """[PAPER fn 6] steps between selections in 'interval' mode (Random; LEC [DEFAULT D22])."""
    on_state_change: bool = True
    """A homeostatic state change of any variable triggers."""
    on_energy_prediction: bool = True
    """A significant change of energy availability or light intensity (Eq. 10) triggers."""
    on_activity_prediction: bool = True
    """The activity no-progress prediction triggers."""


class QNetSpec(Frozen):
    """The adaptive system: one small Q-network per behaviour (paper §3.2, spec §6.2)."""

    hidden: Annotated[int, Field(ge=1, le=256)] = 10
    """[DEFAULT D14] hidden units of each 6 → hidden → 1 network."""
    activation: Literal["sigmoid", "tanh"] = "sigmoid"
    """[DEFAULT D14] hidden-unit activation; the output is linear."""
    init_scale: Annotated[float, Field(gt=0, le=10)] = 0.01
    """[DEFAULT D14] weights start U(−init_scale, init_scale), biases 0. 0.01 (docs/calibration.md
    §7; the first calibration's 0.1): frozen nets then choose almost uniformly, as the paper's
    no-learning (tight CI, low collisions) suggests its did; with 0.1 they are near-fixed
    policies that pin themselves against walls (collisions 14–22 %). On EBII, 8 × 1,500,000
    steps, 0.01 lost fewer trials to a pinned collapse than 0.1 (1 of 8 against 3)."""
    learning_rate: Annotated[float, Field(ge=0, le=10)] = 0.015
    """[DEFAULT D14] η of online SGD on the squared TD error (no momentum, no replay).
    Calibrated on EBII in `gadanho2003v3` with `temperature` (docs/calibration.md §11, 20 trials
    × 3,000,000 steps, last 500,000): at T 0.2, 0.05 pinned 17 of 20 trials against a wall, 0.03
    held energy 0.521 ± 0.010 and pinned 5 of the reproduction's 100 late, 0.02 0.528, 0.015
    0.551 and 0.01 0.545 (still rising) with none pinned; a smaller step lets a lower T exploit
    without the weights drifting into the trap (0.015 at T 0.1: 0.601 and 0.603 on two seed
    sets). Not stable for ever without weight decay: run to 4,500,000 steps, EBII's energy falls
    after 2.5 M (0.427 over the last 500,000; §11; 0.576 with the presets' decay, §12). The
    first calibration (§4) had chosen 0.03 over the spec's 0.1."""
    weight_decay: Annotated[float, Field(ge=0, le=10)] = 0.0
    """[DEFAULT D14] λ of an L2 penalty ½λ‖θ‖² on the updated net's parameters (weights and
    biases): each SGD step is θ ← θ·(1 − η·λ) + η·td·∂Q/∂θ on net a_prev only, as
    `torch.optim.SGD(weight_decay=λ)` on the one net that has a gradient. The paper names no
    regulariser. 0 is plain SGD, bit for bit the nets before this field existed, so a stored spec
    without it reads as what it ran; the paper's controllers use the calibrated
    `agent.presets.WEIGHT_DECAY` (0.003, docs/calibration.md §12)."""
    gamma: Annotated[float, Field(ge=0, lt=1)] = 0.7
    """[DEFAULT D15] discount factor γ, per trigger (per decision, not per step). Calibrated on
    EBII (docs/calibration.md §7, 8 × 1,500,000 steps): with the spec's 0.9 EBII learned the
    task (energy 0.6) and then lost trials to a trap after 0.8–1.5 M steps: pinned against a
    wall, the running behaviour's Q sits at its fixed point φ/(1 − γ) ≈ −6 while the others'
    extrapolated values there are lower, so it is chosen again at every trigger; with 0.7
    no trial collapsed in those 1.5 M steps (energy 0.65, reinforcement +0.14 over the last
    period), but at T = 0.05 they still did by 3 M steps: `temperature` finishes the job."""
    temperature: Annotated[float, Field(gt=0, le=100)] = 0.1
    """[DEFAULT D15] Boltzmann–Gibbs temperature T. Calibrated on EBII with γ = 0.7 and η 0.015
    in `gadanho2003v3` (docs/calibration.md §11, 20 × 3,000,000 steps, last 500,000): 0.2 held
    energy 0.551 ± 0.017, 0.15 0.574 and 0.581 (two seed sets), 0.1 0.601 ± 0.025 and 0.603
    with collisions 0.74 % (paper 1.21) and reinforcement +0.10, none pinned: the setting nearest
    the paper's EBII energy (0.61 ± 0.03) on two seed sets (0.075 held 0.629, and η 0.01 at 0.1
    0.636). With η 0.03 (§9) a T below 0.2 pinned trials against a wall (in `gadanho2003v2`, §7,
    already at 0.2, so 0.3 was chosen there)."""
    learning: bool = True
    """False freezes the networks at their initial weights (only-cognitive, no-learning)."""
    reward: Literal["trigger", "interval_mean"] = "trigger"
    """The reward of an RL step. 'trigger': φ at the trigger step that ends the behaviour
    (spec §6.2, D16). 'interval_mean': the mean φ over the steps the behaviour ran, this trigger
    step included. The paper has the goal system determine 'the reinforcement due at each step'
    (§3.1) and the adaptive system 'evaluate the current behavior' at trigger steps (§3.1): a
    behaviour is judged by what it earned while it ran. With 'trigger' the energy gained between
    triggers reaches the Q-nets only through state changes and predictions. (Measured on
    EBII, 8 trials × 400,000 steps: 'interval_mean' learned less — energy 0.01 against 0.06 —
    because averaging dilutes the event terms; `docs/calibration.md`.)"""

    @model_validator(mode="after")
    def _decay_below_one_step(self) -> Self:
        if self.learning_rate * self.weight_decay >= 1:
            raise ValueError(
                "weight_decay: learning_rate × weight_decay must be below 1 (each step scales"
                " the net by 1 − η·λ)"
            )
        return self


class CognitiveSpec(Frozen):
    """The ALEC cognitive system: CLARION-style rules (paper §4, spec §7)."""

    version: Literal["I", "II"] = "II"
    """Success criterion: 'I' the TD error of Eq. 5, 'II' a positive homeostatic transition."""
    learning: bool = True
    """False disables rule acquisition (only-emotional ≡ EBII)."""
    max_rules: Annotated[int, Field(ge=1, le=10_000)] = 100
    """[PAPER §5.2] at most this many rules; the least recently used is deleted first."""
    t_success: float = 0.2
    """[PAPER §5.2] T_success of Eq. 5 (version I)."""
    t_modify: float | None = None
    """Version I only: CLARION's second success criterion (paper §4.2.1 and footnote 2), used to
    count a matching decision as a positive (PM) or negative (NM) match, while Eq. 5 with
    `t_success` still decides extraction. None (the paper's ALEC) applies Eq. 5 to both. The
    paper gives neither the form nor the threshold of CLARION's second criterion; [DEFAULT D23]
    it is Eq. 5's TD error against this threshold (preset `alec-i-two-criteria`: 0, a positive
    match is a decision that did better than the nets expected)."""
    t_expand: float = 2.0
    """[PAPER §5.2] T_expand of Eq. 6."""
    t_shrink: float = 1.0
    """[PAPER §5.2] T_shrink of Eq. 7."""
    rule_bonus: Annotated[float, Field(ge=0, le=100)] = 1.0
    """[PAPER §4.2.1] added to the Q-value of each behaviour a matching rule suggests."""
    decay: Annotated[float, Field(ge=0, lt=1)] = 0.001
    """[PAPER §4.2.1] PM and NM lose this fraction of their value at every trigger step."""
    granules: Annotated[int, Field(ge=2, le=20)] = 5
    """[PAPER §5.2] each input is split into intervals of 0.2 (5 granules on [0, 1])."""
    success_window: Literal["trigger", "interval"] = "trigger"
    """Version II: 'trigger' looks at the trigger step only; 'interval' at any step since the
    previous trigger ([DEFAULT D22] for LEC, whose fixed schedule misses the event steps)."""

    @model_validator(mode="after")
    def _criteria(self) -> Self:
        if self.t_modify is not None and self.version != "I":
            raise ValueError("t_modify: a second success criterion needs version 'I' (Eq. 5)")
        return self


Speed = Annotated[int, Field(ge=-100, le=100)]


class BehaviourSpec(Frozen):
    """The three hand-designed behaviours (spec §4.2, all [DEFAULT D3]); the same for every
    controller. Speeds are Michel motor units (10 = 5 mm per step); thresholds act on the
    normalised proximity p_i and light ℓ_i of spec §3.4."""

    forward: Speed = 10
    """[DEFAULT D3] straight-ahead wheel speed of every behaviour."""
    spin: Speed = 10
    """[DEFAULT D3] wheel speed magnitude of an on-the-spot turn: 10, Michel's motor limit
    [SRC manual], turns 0.2 rad per step, 180° in 16 steps. The first calibration's 8 needed
    about 20 steps before the back faced a lamp, half a release window (docs/calibration.md §6)."""
    avoid_threshold: Unit = 0.30
    """[DEFAULT D3] avoid obstacles turns away when max(L, R) of the front sensors exceeds this."""
    avoid_clear: Literal["forward", "still"] = "still"
    """[DEFAULT D3] what avoid obstacles does once nothing is in front. 'forward' drives straight
    on (the first calibration: the rear sensors then saw the lamp for a few steps only).
    'still' (docs/calibration.md §6) drives on only while some sensor still sees an
    obstacle above `avoid_still_below` (backing off from it) and then stands still: it avoids
    obstacles and nothing else, so a robot that turned its back to a source stays in its light."""
    avoid_still_below: Unit = 0.05
    """[DEFAULT D3] with `avoid_clear` 'still': stand still once no sensor reads more than this
    (above Michel's noise floor of 6/1023). A contact between two sensors' directions (a guard's
    corner at 135°) reads only faintly: with 0.2 the scripted policy stopped closer to the lamp
    and charged more (energy 0.71 against 0.63), but EBII stood still touching guards and
    collided in 15 % of its steps against 4.5 % (docs/calibration.md §6)."""
    light_seen: Unit = 0.1
    """[DEFAULT D3] seek light wanders straight ahead when no sensor sees more light than this.
    The spec's 0.05 lies inside Michel's ±5 % light noise (±25/450 = 0.056 in the dark), where
    seek light would chase noise and spin on the spot; 0.1 is just above it."""
    seek_commit_light: Unit = 0.15
    """[DEFAULT D3] seek light steers around obstacles like avoid obstacles unless the brightest
    light exceeds this; near a lamp it drives on regardless, which is how it bumps a source's
    guard. (The spec's seek light ignores obstacles everywhere; the paper says only wall
    following crashes, so here the paper wins.)"""
    light_turn_inner: Speed = 4
    """[DEFAULT D3] seek light's inner wheel speed when the brightest sensor is at ±45°/90°."""
    wall_front: Unit = 0.6
    """[DEFAULT D3] wall following spins left when the front proximity exceeds this. The first
    calibration's 0.85 let it drive into walls head-on; 0.6 (docs/calibration.md §7) keeps
    Random's collisions within the property's 7.5 % with the wider search arc. It still
    sometimes meets a wall at a diagonal no front sensor faces and stays there (the paper's
    'crash', `tests/sim/test_physics.py`)."""
    wall_lost: Unit = 0.10
    """[DEFAULT D3] below this right-side proximity the wall is lost: curve right to find one."""
    wall_far: Unit = 0.30
    """[DEFAULT D3] below this the wall is far: veer right."""
    wall_near: Unit = 0.60
    """[DEFAULT D3] above this the wall is near: veer left."""
    wall_search_inner: Speed = 7
    """[DEFAULT D3] inner wheel speed while curving right to find a wall. The first
    calibration's 5 drove a 150 mm circle that fits in the open arena and produces no events: an
    absorbing state for event-triggered controllers (near-uniform no-learning spent 89 % of its
    steps there). 7 drives a 283 mm circle, which meets a wall or a guard anywhere in the arena
    (docs/calibration.md §7); 10 (straight) crashed into walls for good."""
    wall_veer_inner: Speed = 5
    """[DEFAULT D3] inner wheel speed while veering toward or away from the wall. The first
    calibration's 7 turned too gently to keep off the wall: wall following alone collided in 19 %
    of its steps (5 % with 5), and Random in 12 % against the paper's 3.74 %
    (docs/calibration.md §6); it still sometimes hits a wall head-on and stays (paper §5.2)."""

    @model_validator(mode="after")
    def _bands(self) -> Self:
        if not (self.wall_lost <= self.wall_far <= self.wall_near):
            raise ValueError("behaviours: need wall_lost <= wall_far <= wall_near")
        return self


Behaviour = Literal["avoid_obstacles", "seek_light", "wall_following"]


class ScriptSpec(Frozen):
    """A scripted diagnostic policy (not a controller of the paper): it probes what the world
    offers a robot that does the right thing, the reference the world is calibrated against
    (docs/calibration.md). Every step: while a nearby source is releasing (I_a = 1) avoid
    obstacles, which turns the back to the source; else try to get free when pinned against
    an obstacle; else seek light when energy is low; else `otherwise`."""

    seek: Literal["below", "until_target"] = "below"
    """[DEFAULT] when it is hungry: 'below' while energy is below `seek_below`; 'until_target'
    from the moment energy leaves its Target state (below 0.6, Table 2) until it is back
    (0.9), the goal system's own hysteresis, so that one visit fills the battery."""
    seek_below: Unit = 0.7
    """[DEFAULT] with `seek` 'below': seek light while energy is below this."""
    search: Behaviour = "seek_light"
    """[DEFAULT] what it does with low energy when no light is seen (I_l ≤ `dark_below`):
    seek light wanders straight ahead; wall following tours the arena."""
    dark_below: Unit = 0.1
    """[DEFAULT] light intensity I_l at or below which no source is in sight."""
    otherwise: Behaviour = "avoid_obstacles"
    """[DEFAULT] what it does with enough energy: avoid obstacles stands still in the open, which
    spends the least energy and wastes no release (wall following bumps sources it does not need:
    energy 0.62 against 0.74, docs/calibration.md §6)."""
    unstick_welfare: Unit = 0.1
    """[DEFAULT] below this welfare (three or more bumps in a row) the robot is pinned: seek
    light held against a wall by Michel's no-slide rule never frees itself, and avoid
    obstacles stands still when the contact is where no sensor looks (a guard's corner)."""
    unstick_activity: Unit = 0.0
    """[DEFAULT] a hungry robot whose activity is below this is stalled and gets free as when
    pinned: seek light steering around obstacles in a corner turns left and right by turns
    without moving (both sides see a wall) and bumps nothing, so welfare never says so
    (docs/calibration.md §9). 0: never (the first two calibrations)."""
    unstick_period: Annotated[int, Field(ge=1, le=10_000)] = 25
    """[DEFAULT] while pinned it alternates avoid obstacles and wall following in blocks of this
    many steps (each frees the robot from where the other is stuck)."""


class ControllerSpec(Frozen):
    """One controller. Variants are data; see `agent/presets.py`."""

    name: Name = "custom"
    """A label; presets set their own name."""
    selector: Literal["boltzmann", "random", "scripted"] = "boltzmann"
    """'boltzmann' selects by Q-values (+ rule bonus); 'random' uniformly (Random, fn 6);
    'scripted' follows `script` every step (a diagnostic, not a controller of the paper)."""
    goal: GoalSpec = GoalSpec()
    """The goal system: ALEC's homeostatic one (EBII) or EB's emotion model, and its
    well-being coefficients."""
    triggers: TriggerSpec = TriggerSpec()
    """When behaviour is re-selected: on goal-system events, or at a fixed interval."""
    qnet: QNetSpec | None = QNetSpec()
    """The adaptive system; must be null when selector is 'random'."""
    cognitive: CognitiveSpec | None = None
    """The cognitive system (ALEC); null for EB, EBII and Random."""
    behaviours: BehaviourSpec = BehaviourSpec()
    """The behaviours the controller switches between (the same for every preset)."""
    script: ScriptSpec | None = None
    """The scripted policy; required when selector is 'scripted', null otherwise."""

    @model_validator(mode="after")
    def _coherent(self) -> Self:
        if self.selector == "random" and self.qnet is not None:
            raise ValueError("qnet: must be null when selector is 'random'")
        if self.selector == "random" and self.cognitive is not None:
            raise ValueError("cognitive: must be null when selector is 'random'")
        if self.selector == "boltzmann" and self.qnet is None:
            raise ValueError("qnet: required when selector is 'boltzmann'")
        if self.selector == "scripted" and (self.qnet is not None or self.cognitive is not None):
            raise ValueError("qnet, cognitive: must be null when selector is 'scripted'")
        if (self.selector == "scripted") != (self.script is not None):
            raise ValueError("script: required when selector is 'scripted', null otherwise")
        t = self.triggers
        if t.mode == "events" and not (
            t.on_state_change or t.on_energy_prediction or t.on_activity_prediction
        ):
            raise ValueError("triggers: 'events' mode needs at least one trigger event")
        return self
