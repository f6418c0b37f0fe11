"""Every controller of the paper as a named preset, each derived in one line from another.

Derived presets are re-validated (`_derive`): pydantic's `model_copy(update=...)` does not
validate, so a bad derivation would otherwise slip through.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agent.spec import CognitiveSpec, ControllerSpec, GoalSpec, QNetSpec, ScriptSpec, TriggerSpec


@dataclass(frozen=True)
class Preset:
    """A named controller with the paper table and row it reproduces."""

    name: str
    description: str
    paper_ref: str
    spec: ControllerSpec
    diagnostic: bool = False
    """A probe of the world (docs/calibration.md), not a controller of the paper."""


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _derive(base: ControllerSpec, name: str, **update: Any) -> ControllerSpec:
    """`base` with nested fields replaced, validated again from scratch."""
    data = _merge(base.model_dump(), {"name": name, **update})
    return ControllerSpec.model_validate(data)


WEIGHT_DECAY = 0.003
"""[DEFAULT D14] `QNetSpec.weight_decay` of every Q-learning preset, calibrated on EBII in
`gadanho2003v3` with η 0.015 and T 0.1 (docs/calibration.md §12, 20 trials, last 500,000 steps):
without decay the weights grow for 3 M steps and energy sinks after 2.5 M (0.427 by 4.5 M steps);
0.003 held 0.623 and 0.616 at 3 M steps on two seed sets and 0.576 at 4.5 M, 0.001 0.611 / 0.617
and 0.521, 0.01 learned too slowly (0.557 / 0.544 at 3 M). Set here, not as the field's default,
because that default (0) is what every spec stored before the field existed ran with."""

EBII = ControllerSpec(
    name="ebii", goal=GoalSpec(), triggers=TriggerSpec(), qnet=QNetSpec(weight_decay=WEIGHT_DECAY)
)
RANDOM = ControllerSpec(
    name="random", selector="random", qnet=None, triggers=TriggerSpec(mode="interval", interval=35)
)
ALEC_II = _derive(EBII, "alec-ii", cognitive=CognitiveSpec(version="II").model_dump())
_FROZEN = {"learning": False}

_TABLE: list[tuple[str, str, str, ControllerSpec]] = [
    ("random", "uniformly random behaviour every 35 steps (may repeat)", "Table 3, Random", RANDOM),
    ("ebii", "EBII: homeostatic goal system, event triggers, Q-nets", "Table 3, EBII", EBII),
    (
        "eb",
        "EB reconstructed (spec §6.3): feelings → four emotions with hormone feedback on"
        " perception, φ = ± intensity of the dominant emotion, triggers on emotional change;"
        " feelings, weights, hormones, thresholds and the unhappy timeout are assumed, not from"
        " Gadanho & Hallam 2001b (not retrieved)",
        "Table 3, EB",
        _derive(EBII, "eb", goal={"model": "eb"}),
    ),
    (
        "ebii-no-state",
        "EBII, reinforcement without the state term (c_s = 0)",
        "Table 4, reinforcement independent of: State",
        _derive(EBII, "ebii-no-state", goal={"c_s": 0.0}),
    ),
    (
        "ebii-no-state-change",
        "EBII, reinforcement without state transitions (c_t = 0)",
        "Table 4, reinforcement independent of: State change",
        _derive(
            EBII,
            "ebii-no-state-change",
            goal={
                "c_t_to_target": 0.0,
                "c_t_to_danger": 0.0,
                "c_t_target_to_recovery": 0.0,
                "c_t_danger_to_recovery": 0.0,
            },
        ),
    ),
    (
        "ebii-no-prediction",
        "EBII, reinforcement without predictions (c_p = 0)",
        "Table 4, reinforcement independent of: Prediction",
        _derive(EBII, "ebii-no-prediction", goal={"c_p": 0.0}),
    ),
    (
        "ebii-no-energy",
        "EBII, energy dropped from the reinforcement (H = {welfare, activity})",
        "Table 4, reinforcement independent of: Energy",
        _derive(EBII, "ebii-no-energy", goal={"variables": ("welfare", "activity")}),
    ),
    (
        "ebii-no-welfare",
        "EBII, welfare dropped from the reinforcement (H = {energy, activity})",
        "Table 4, reinforcement independent of: Welfare",
        _derive(EBII, "ebii-no-welfare", goal={"variables": ("energy", "activity")}),
    ),
    (
        "ebii-no-activity",
        "EBII, activity dropped from the reinforcement (H = {energy, welfare})",
        "Table 4, reinforcement independent of: Activity",
        _derive(EBII, "ebii-no-activity", goal={"variables": ("energy", "welfare")}),
    ),
    (
        "ebii-switch-no-state-change",
        "EBII, state changes do not trigger behaviour switching",
        "Table 4, behaviour switching independent of: State change",
        _derive(EBII, "ebii-switch-no-state-change", triggers={"on_state_change": False}),
    ),
    (
        "ebii-switch-no-prediction",
        "EBII, no prediction triggers behaviour switching",
        "Table 4, behaviour switching independent of: Prediction (all)",
        _derive(
            EBII,
            "ebii-switch-no-prediction",
            triggers={"on_energy_prediction": False, "on_activity_prediction": False},
        ),
    ),
    (
        "ebii-switch-no-energy-prediction",
        "EBII, energy predictions do not trigger switching",
        "Table 4, behaviour switching independent of: Prediction (energy)",
        _derive(EBII, "ebii-switch-no-energy-prediction", triggers={"on_energy_prediction": False}),
    ),
    (
        "ebii-switch-no-activity-prediction",
        "EBII, the activity prediction does not trigger",
        "Table 4, behaviour switching independent of: Prediction (activity)",
        _derive(
            EBII, "ebii-switch-no-activity-prediction", triggers={"on_activity_prediction": False}
        ),
    ),
    (
        "alec-i",
        "ALEC I: EBII plus rules; success = TD error above T_success (Eq. 5)",
        "Table 5, ALEC I",
        _derive(EBII, "alec-i", cognitive=CognitiveSpec(version="I").model_dump()),
    ),
    (
        "alec-i-two-criteria",
        "ALEC I with CLARION's two success criteria: Eq. 5 at T_success extracts rules, the TD"
        " error above 0 counts a match as positive (the second criterion's form and threshold"
        " are assumed; the paper found no difference)",
        "§4.2.1, footnote 2 (not in a table)",
        _derive(
            EBII,
            "alec-i-two-criteria",
            cognitive=CognitiveSpec(version="I", t_modify=0.0).model_dump(),
        ),
    ),
    (
        "alec-ii",
        "ALEC II: EBII plus rules; success = a positive homeostatic transition",
        "Table 5, ALEC II",
        ALEC_II,
    ),
    (
        "alec-iii",
        "ALEC III: ALEC II rewarded by the state term only (c_t = 0, c_p = 0)",
        "Table 5, ALEC III",
        _derive(
            ALEC_II,
            "alec-iii",
            goal={
                "c_p": 0.0,
                "c_t_to_target": 0.0,
                "c_t_to_danger": 0.0,
                "c_t_target_to_recovery": 0.0,
                "c_t_danger_to_recovery": 0.0,
            },
        ),
    ),
    (
        "only-emotional",
        "ALEC II with rule acquisition off (equivalent to EBII)",
        "Table 5, Only emotional learning",
        _derive(ALEC_II, "only-emotional", cognitive={"learning": False}),
    ),
    (
        "only-cognitive",
        "ALEC II with the Q-networks frozen at their initial weights",
        "Table 5, Only cognitive learning",
        _derive(ALEC_II, "only-cognitive", qnet=_FROZEN),
    ),
    (
        "no-learning",
        "ALEC II with frozen Q-networks and no rule acquisition",
        "Table 5, No learning",
        _derive(ALEC_II, "no-learning", qnet=_FROZEN, cognitive={"learning": False}),
    ),
    (
        "lec",
        "LEC: ALEC II switching behaviour at a fixed 35-step interval (CLARION-like)",
        "Table 5, LEC",
        _derive(
            ALEC_II,
            "lec",
            triggers={"mode": "interval", "interval": 35},
            cognitive={"success_window": "interval"},
        ),
    ),
]

SCRIPTED = ControllerSpec(
    name="scripted",
    selector="scripted",
    qnet=None,
    script=ScriptSpec(unstick_activity=0.2),  # docs/calibration.md §9: free itself when stalled
    triggers=TriggerSpec(mode="interval", interval=1),
)
_DIAGNOSTICS: list[tuple[str, str, ControllerSpec]] = [
    (
        "scripted",
        "DIAGNOSTIC, not from the paper: seeks light while energy is below 0.7, avoids obstacles"
        " (turns its back) while a nearby source releases, frees itself when pinned or stalled,"
        " and rests (avoid obstacles, still in the open) otherwise",
        SCRIPTED,
    ),
    (
        "scripted-search",
        "DIAGNOSTIC, not from the paper: as scripted, but wall following when hungry and no"
        " light is in sight (a tour of the arena instead of a straight search)",
        _derive(SCRIPTED, "scripted-search", script={"search": "wall_following"}),
    ),
]

PRESETS: dict[str, Preset] = {
    name: Preset(name=name, description=desc, paper_ref=ref, spec=spec)
    for name, desc, ref, spec in _TABLE
} | {
    name: Preset(name, desc, "diagnostic (not in the paper)", spec, diagnostic=True)
    for name, desc, spec in _DIAGNOSTICS
}


def get_preset(name: str) -> ControllerSpec:
    """The spec of a named preset; KeyError lists the known names."""
    try:
        return PRESETS[name].spec
    except KeyError:
        known = ", ".join(PRESETS)
        raise KeyError(f"unknown controller {name!r}; known: {known}") from None
