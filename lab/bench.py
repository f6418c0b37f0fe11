"""`alec bench`: trial-steps per second on one core, batched versus the naive reference.

All modes run in one process, so the ratio is robust to a noisy machine:
batched at N = 1, N = 100 and N = 1,000 (`lab.runner.Batch`, the production path) and the naive
reference, all set up first and then timed in turns (`ROUNDS`), so that a drift of the machine's
speed slows them alike; each row reports the process's peak RSS with every batch alive, which
bounds the N = 1,000 batch's memory. The naive reference is
one trial at a time in plain Python (`sim/naive.py`: a pymunk Space stepped every step, one
`segment_query_first` per ray) with the scalar goal system, a per-trial `torch.nn.Module` per
behaviour with autograd at each trigger, and the scalar rule system.
"""

from __future__ import annotations

import gc
import os
import resource
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agent.behaviours import behaviour_reference
from agent.presets import get_preset
from agent.reference.eb import EmotionReference
from agent.reference.goals import GoalReference
from agent.selection import boltzmann_select
from agent.spec import ControllerSpec
from lab.runner import Batch
from lab.spec import ExperimentSpec, trial_seed
from sim.naive import NaiveTrial

WARMUP_STEPS = 300
"""Steps run before timing (numba kernels load from their cache on first call)."""


ROUNDS = 6
"""Each measurement is split into this many slices, taken in turn with the other modes' (round
robin), and reported as the median slice: a machine whose speed drifts (a noisy neighbour on the
host) then slows every mode alike, so the ratios of one run stay honest."""

Stepper = Callable[[int], None]


def _timed(step: Stepper, budget_s: float, chunk: int) -> float:
    """Call step(chunk) until budget_s of CPU time has passed; returns steps per CPU second.

    CPU time of this (single-threaded) process is the one-core cost, whatever else the machine
    is doing; wall time on a shared 2-core machine would mostly measure the neighbours."""
    steps, started = 0, time.process_time()
    while time.process_time() - started < budget_s:
        step(chunk)
        steps += chunk
    return steps / (time.process_time() - started)


def batched_stepper(ctrl: ControllerSpec, trials: int) -> tuple[Stepper, int]:
    """A warmed-up batch of `trials` (the production path) and its steps per call."""
    exp = ExperimentSpec(controller=ctrl, trials=trials, steps=10_000_000, period=10_000_000)
    batch = Batch(exp, range(trials))
    warmup = WARMUP_STEPS if trials <= 100 else WARMUP_STEPS // 6  # kernels are loaded by now
    batch.run_steps(0, warmup)
    t = [warmup]

    def step(n: int) -> None:
        batch.run_steps(t[0], n)
        t[0] += n

    return step, 500 if trials <= 100 else 50


class NaiveController:
    """One trial's controller in plain Python: scalar goal system, nn.Module Q-nets, rules."""

    def __init__(self, spec: ControllerSpec, seed: int) -> None:
        self.spec = spec
        self.rng = np.random.default_rng(seed)
        self.eb = spec.goal.model == "eb"
        self.goal: Any = (EmotionReference if self.eb else GoalReference)(spec.goal, spec.triggers)
        self.q: Any = None
        if spec.qnet is not None:
            from agent.adaptive import NaiveQAgent  # torch only where there are Q-nets

            self.q = NaiveQAgent(spec.qnet, seed)
        self.rules: Any = None
        if spec.cognitive is not None:
            from agent.reference.rules import ScalarRuleSystem

            self.rules = ScalarRuleSystem(spec.cognitive, 3, 6)
        self.behaviour, self.x_prev, self.decided = 0, np.zeros(6), False

    def step(
        self,
        t: int,
        trial: NaiveTrial,
        prox: list[float],
        light: list[float],
        avail: float,
        bump: bool,
        disp: float,
    ) -> tuple[float, float]:
        if self.eb:  # EB's feelings also read obstacle density
            r = self.goal.step(t, trial.energy, bump, disp, max(light), max(prox), avail)
        else:
            r = self.goal.step(t, trial.energy, bump, disp, max(light), avail)
        if r.trigger:
            self._decide(t, r, [trial.energy, *self.goal.value[1:], max(light), max(prox), avail])
        return behaviour_reference(self.behaviour, prox, light, self.spec.behaviours)

    def _decide(self, t: int, r: Any, x: list[float]) -> None:
        if self.q is None:
            self.behaviour = int(self.rng.integers(3))
            return
        x_now = np.array(x)
        if self.decided:
            res = self.q.trigger(self.x_prev, self.behaviour, r.phi, x_now)
            q_now = np.asarray(res.q_now, dtype=np.float64).reshape(-1)
            if self.rules is not None and self.spec.cognitive and self.spec.cognitive.learning:
                cog, pos = self.spec.cognitive, None
                if cog.version == "II":
                    ok = r.positive
                else:
                    td = np.asarray(res.td, dtype=np.float64).item()
                    ok = td > cog.t_success
                    pos = None if cog.t_modify is None else td > cog.t_modify
                self.rules.learn(self.x_prev, self.behaviour, bool(ok), t, pos)
        else:
            q_now = self.q.q_values(x_now).reshape(-1)
        bonus = np.zeros(3)
        if self.rules is not None:
            bonus = np.asarray(self.rules.add_bonus(x_now, t), dtype=np.float64)
        assert self.spec.qnet is not None
        u = np.array([self.rng.random()])
        self.behaviour = int(
            boltzmann_select((q_now + bonus)[None, :], self.spec.qnet.temperature, u)[0]
        )
        self.x_prev, self.decided = x_now, True


def naive_stepper(ctrl: ControllerSpec) -> tuple[Stepper, int]:
    """One warmed-up trial of the naive reference and its steps per call."""
    exp = ExperimentSpec(controller=ctrl, trials=1, steps=1_000_000, period=1_000_000)
    seed = trial_seed(0, 0)
    trial, agent = NaiveTrial(exp.world, seed), NaiveController(ctrl, seed)
    clock = [0]
    last: list[tuple[bool, float]] = [(False, 0.0)]

    def step(n: int) -> None:
        for _ in range(n):
            prox, light, avail = trial.sense()
            bump, disp = last[0]
            vl, vr = agent.step(clock[0], trial, prox, light, avail, bump, disp)
            last[0] = trial.move(vl, vr)
            clock[0] += 1

    step(WARMUP_STEPS)
    return step, 200


MODES: tuple[tuple[str, int, float], ...] = (
    ("batched", 1, 0.5),
    ("batched", 100, 1.0),
    ("batched", 1000, 1.0),
    ("naive", 1, 1.0),
)
"""(mode, trials, share of the time budget) of `run_bench`'s rows, in order."""


def run_bench(controller: str, budget_s: float = 6.0) -> list[dict[str, Any]]:
    """The measurements of `MODES`, each `budget_s` × its share of CPU time in `ROUNDS` slices
    taken round robin; each row also carries the peak RSS once every mode is set up (MB)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ctrl = get_preset(controller)
    if ctrl.qnet is not None:
        import torch

        torch.set_num_threads(1)
    steppers = [
        naive_stepper(ctrl) if mode == "naive" else batched_stepper(ctrl, trials)
        for mode, trials, _ in MODES
    ]
    # The other modes' objects (a thousand pymunk spaces) would otherwise lengthen every garbage
    # collection of the one being timed, a cost production, with one batch alive, never pays.
    gc.collect()
    gc.freeze()
    rates: list[list[float]] = [[] for _ in MODES]
    for _ in range(ROUNDS):
        for k, ((_, trials, share), (step, chunk)) in enumerate(zip(MODES, steppers, strict=True)):
            rates[k].append(trials * _timed(step, budget_s * share / ROUNDS, chunk))
    gc.unfreeze()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return [
        {
            "controller": controller,
            "mode": mode,
            "trials": trials,
            "trial_steps_per_s": statistics.median(rates[k]),
            "peak_rss_mb": rss,
        }
        for k, (mode, trials, _) in enumerate(MODES)
    ]
