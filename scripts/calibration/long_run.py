"""Calibration step 4: one controller's long run in the default world, with optional energy
(D6–D9) and Q-net (D14–D15) overrides; prints the last-sixth summary and the mean curves.

.venv/bin/python scripts/calibration/long_run.py ebii 10 2000000 \
    '{"qnet": {"learning_rate": 0.03, "temperature": 0.05}}' eta03-T05
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from agent.presets import get_preset
from lab.results import run_experiment
from lab.spec import ExperimentSpec
from sim.spec import default_world


def experiment(controller: str, trials: int, steps: int, over: dict) -> ExperimentSpec:
    world = default_world()
    if "energy" in over:
        world = world.model_copy(update={"energy": world.energy.model_copy(update=over["energy"])})
    ctrl = get_preset(controller)
    if "qnet" in over and ctrl.qnet is not None:
        ctrl = ctrl.model_copy(update={"qnet": ctrl.qnet.model_copy(update=over["qnet"])})
    period = 100_000 if steps >= 600_000 else steps // 6
    return ExperimentSpec(
        controller=ctrl, world=world, trials=trials, steps=steps, period=period, seed=1
    )


def main(controller: str, trials: int, steps: int, over: dict, tag: str) -> None:
    exp = experiment(controller, trials, steps, over)
    started = time.time()
    logs, _, _ = run_experiment(exp)
    k = exp.summary_periods()
    curves = {
        name: np.array([[p.get(name, np.nan) for p in t.periods] for t in logs])
        for name in ("energy", "collisions", "reinforcement", "distance")
    }
    e = curves["energy"][:, -k:].mean(axis=1)
    print(
        f"{tag}: {time.time() - started:.0f} s  energy {e.mean():.3f}±"
        f"{1.96 * e.std(ddof=1) / np.sqrt(trials):.3f} "
        f"collisions {curves['collisions'][:, -k:].mean():.2f} "
        f"reinforcement {np.nanmean(curves['reinforcement'][:, -k:]):+.3f} "
        f"distance {curves['distance'][:, -k:].mean():.2f}"
    )
    for name, c in curves.items():
        print(f" {name:13s}", " ".join(f"{x:.2f}" for x in np.nanmean(c, axis=0)))
    print(" energy per trial", " ".join(f"{x:.2f}" for x in e))


if __name__ == "__main__":
    args = sys.argv[1:]
    main(
        args[0],
        int(args[1]),
        int(args[2]),
        json.loads(args[3]) if len(args) > 3 else {},
        args[4] if len(args) > 4 else args[0],
    )
