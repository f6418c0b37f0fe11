"""The event bits of a goal-system step: what happened to each trial (`GoalOut.events`, one
int32 per trial and step). Both goal systems write them — ALEC's (`agent.goals`: state
transitions, predictions, significant changes) and EB's (`agent.eb`: emotion events) — the
controller counts them and the live view's event log names them (`describe_events`).
"""

from __future__ import annotations

from agent.spec import VARIABLES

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
"""EB (`agent/eb.py`): another emotion became dominant."""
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
        for h in range(len(VARIABLES))
        for k in range(len(TRANSITION_KINDS))
        if mask & transition_bit(h, k)
    ]
    names += [name for bit, name in _FLAG_NAMES if mask & bit]
    return names
