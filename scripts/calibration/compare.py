"""Calibration step 5: controllers side by side on the last sixth of a run (Welch t against the
first one), in gadanho2003 with optional energy (D6–D9), Q-net (D14–D15), rule and behaviour
(D3) overrides.

.venv/bin/python scripts/calibration/compare.py 20 300000 \
    '{"recovery_steps": 2000, "qnet": {"init_scale": 0.01}}' no-learning only-cognitive
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import numpy as np
from scipy import stats

from agent.presets import get_preset
from agent.spec import ControllerSpec
from lab.results import run_experiment
from lab.spec import ExperimentSpec
from sim.spec import WorldSpec, gadanho2003_world

INDICATORS = ("reinforcement", "energy", "collisions", "distance")


def world(energy: dict[str, Any]) -> WorldSpec:
    w = gadanho2003_world()
    return w.model_copy(update={"energy": w.energy.model_copy(update=energy)})


def controller(name: str, over: dict[str, dict[str, Any]]) -> ControllerSpec:
    c = get_preset(name)
    qnet, cognitive = over.get("qnet"), over.get("cognitive")
    if over.get("behaviours"):
        c = c.model_copy(update={"behaviours": c.behaviours.model_copy(update=over["behaviours"])})
    if qnet and c.qnet is not None:
        c = c.model_copy(update={"qnet": c.qnet.model_copy(update=qnet)})
    if cognitive and c.cognitive is not None:
        c = c.model_copy(update={"cognitive": c.cognitive.model_copy(update=cognitive)})
    return c


def last_sixth(exp: ExperimentSpec) -> dict[str, np.ndarray]:
    logs, _, _ = run_experiment(exp)
    return {k: np.array([t.periods[-1][k] for t in logs]) for k in INDICATORS}


def main(trials: int, steps: int, over: dict[str, Any], names: list[str]) -> None:
    parts = {k: over.pop(k, {}) for k in ("qnet", "cognitive", "behaviours")}
    started, res = time.time(), {}
    for name in names:
        exp = ExperimentSpec(
            controller=controller(name, parts),
            world=world(over),
            trials=trials,
            steps=steps,
            period=steps // 6,
            seed=1,
        )
        res[name] = last_sixth(exp)
    print(f"energy {over} {parts}: {time.time() - started:.0f} s")
    for name in names:
        print(f"{name:16s}", " ".join(f"{k[:4]} {res[name][k].mean():+.3f}" for k in INDICATORS))
    for name in names[1:]:
        p = {k: stats.ttest_ind(res[name][k], res[names[0]][k], equal_var=False) for k in res[name]}
        print(f"{name} vs {names[0]}:", " ".join(f"{k[:4]} p={p[k].pvalue:.2g}" for k in p))


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4:])
