"""The scripted diagnostic policy (`ScriptSpec`, `agent.controller._script_step`): its order of
rules, one step at a time, for trials in every situation at once."""

from __future__ import annotations

import numpy as np

from agent.controller import _script_step, pack_script
from agent.presets import get_preset
from agent.spec import BEHAVIOURS, ScriptSpec

AVOID, SEEK, WALL = map(BEHAVIOURS.index, ("avoid_obstacles", "seek_light", "wall_following"))

# Trials: releasing nearby; pinned; stalled while hungry; hungry in the dark; hungry in the
# light; fed; fed and still (resting is not stalling).
ENERGY = np.array([0.3, 0.3, 0.3, 0.3, 0.3, 0.9, 0.9])
WELFARE = np.array([1.0, 0.05, 1.0, 1.0, 1.0, 1.0, 1.0])
ACTIVITY = np.array([1.0, 1.0, 0.1, 1.0, 1.0, 1.0, 0.0])
LIGHT = np.array([0.5, 0.5, 0.5, 0.0, 0.5, 0.5, 0.5])
AVAIL = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def step(spec: ScriptSpec, t: int) -> list[int]:
    control = get_preset("scripted").model_copy(update={"script": spec})
    behaviour = np.zeros(len(ENERGY), dtype=np.int64)
    state = np.zeros(len(ENERGY), dtype=np.int64)  # energy's state: only read by 'until_target'
    _script_step(t, pack_script(control), ENERGY, state, WELFARE, ACTIVITY, LIGHT, AVAIL, behaviour)
    return behaviour.tolist()


def test_the_rules_in_their_order_and_the_unstick_blocks() -> None:
    spec = ScriptSpec(unstick_activity=0.2, search="wall_following", unstick_period=25)
    #                    release pinned stalled dark light fed  resting
    assert step(spec, 0) == [AVOID, AVOID, AVOID, WALL, SEEK, AVOID, AVOID]
    assert step(spec, 25) == [AVOID, WALL, WALL, WALL, SEEK, AVOID, AVOID]


def test_a_stalled_robot_is_left_alone_when_the_spec_says_never() -> None:
    """`unstick_activity` 0 is the first two calibrations' policy: only welfare says 'pinned'."""
    assert step(ScriptSpec(unstick_activity=0.0), 25)[2] == SEEK


def test_the_preset_frees_itself_when_stalled() -> None:
    script = get_preset("scripted").script
    assert script is not None and script.unstick_activity == 0.2
