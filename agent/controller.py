"""The single builder: a `ControllerSpec` becomes the runtime controller of a batch of trials.

Nothing else branches on preset names: every variant is a combination of the goal system
(`agent/goals.py`, or EB's emotion model `agent/eb.py` when `goal.model` is 'eb'), the
adaptive system (`agent/adaptive.py`), the cognitive system
(`agent/cognitive.py`) and the behaviours (`agent/behaviours.py`), switched by spec fields.

Per step, for all trials at once (spec §9.1 steps 3–5):
    goal system → φ, trigger flags
    for the trials that trigger: Q-update of the previous decision, rule learning, selection
    behaviours → wheel speeds
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from agent import eb as emotion
from agent import goals, homeostasis
from agent.behaviours import behaviours_kernel, pack_behaviours
from agent.cognitive import RuleBank
from agent.selection import boltzmann_pick
from agent.spec import BEHAVIOURS, INPUTS, ControllerSpec
from sim.observation import Observation
from sim.rng import STREAM_AGENT, rnd, uniform

if TYPE_CHECKING:
    from agent.adaptive import QBank

N_BEHAVIOURS = len(BEHAVIOURS)
N_INPUTS = len(INPUTS)


@njit(cache=True)
def _random_choice(rng: np.ndarray, idx: np.ndarray, n: int, out: np.ndarray) -> None:
    for j in range(idx.shape[0]):
        out[idx[j]] = rnd(rng, idx[j], STREAM_AGENT, n)


@njit(cache=True)
def _accumulate(phi: np.ndarray, trigger: np.ndarray, phi_sum: np.ndarray, idx: np.ndarray) -> int:
    """φ summed since each trial's last decision; idx[:n] the n trials triggering now."""
    n = 0
    for i in range(phi.shape[0]):
        phi_sum[i] += phi[i]
        if trigger[i]:
            idx[n] = i
            n += 1
    return n


@njit(cache=True)
def _select_and_commit(
    idx: np.ndarray,
    q_now: np.ndarray,
    bonus: np.ndarray,
    x_now: np.ndarray,
    temperature: float,
    rng: np.ndarray,
    behaviour: np.ndarray,
    q: np.ndarray,
    bonus_out: np.ndarray,
    x_prev: np.ndarray,
    decided: np.ndarray,
    scratch: np.ndarray,
) -> None:
    """Boltzmann–Gibbs selection on Q + rule bonus for trials idx (a uniform from each trial's
    STREAM_AGENT), and the record of each decision: the state it was taken in, for the next
    update. `scratch` (B,) holds a row of Q + bonus."""
    for j in range(idx.shape[0]):
        i = idx[j]
        u = uniform(rng, i, STREAM_AGENT)
        for b in range(q.shape[1]):
            scratch[b] = q_now[j, b] + bonus[j, b]
        behaviour[i] = boltzmann_pick(scratch, temperature, u)
        decided[i] = True
        for b in range(q.shape[1]):
            q[i, b], bonus_out[i, b] = q_now[j, b], bonus[j, b]
        for d in range(x_prev.shape[1]):
            x_prev[i, d] = x_now[j, d]


@njit(cache=True)
def _begin_decisions(
    idx: np.ndarray,
    t: int,
    interval_reward: bool,
    value: np.ndarray,
    light: np.ndarray,
    obstacle: np.ndarray,
    avail: np.ndarray,
    phi: np.ndarray,
    decided: np.ndarray,
    triggers: np.ndarray,
    phi_sum: np.ndarray,
    decided_at: np.ndarray,
    x_now: np.ndarray,
    prev: np.ndarray,
    reward: np.ndarray,
    x_prev: np.ndarray,
    behaviour: np.ndarray,
    x_last: np.ndarray,
    a_last: np.ndarray,
) -> int:
    """The bookkeeping of trials idx triggering at step t, before any learning: count the
    trigger, their six state inputs (spec §3.4, INPUTS order), which have a previous decision
    to learn from, and the reward of the RL step ending now (`QNetSpec.reward`: this step's φ,
    or the mean φ over the steps the behaviour ran, this one included), which resets the
    interval sums; and the previous decision, x_last (k, 6) and a_last (k,), gathered from
    x_prev and behaviour. Returns how many have a previous decision."""
    _inputs(idx, value, light, obstacle, avail, x_now)
    n_prev = 0
    for j in range(idx.shape[0]):
        i = idx[j]
        triggers[i] += 1
        prev[j] = decided[i]
        a_last[j] = behaviour[i]
        for d in range(x_prev.shape[1]):
            x_last[j, d] = x_prev[i, d]
        n_prev += decided[i]
        reward[j] = phi_sum[i] / max(t - decided_at[i], 1) if interval_reward else phi[i]
        phi_sum[i] = 0.0
        decided_at[i] = t
    return n_prev


@njit(cache=True)
def _inputs(
    idx: np.ndarray,
    value: np.ndarray,
    light: np.ndarray,
    obstacle: np.ndarray,
    avail: np.ndarray,
    out: np.ndarray,
) -> None:
    """The six state inputs of spec §3.4 for trials idx, INPUTS order."""
    for j in range(idx.shape[0]):
        i = idx[j]
        out[j, 0], out[j, 1], out[j, 2] = value[i, 0], value[i, 1], value[i, 2]
        out[j, 3], out[j, 4], out[j, 5] = light[i], obstacle[i], avail[i]


@njit(cache=True)
def _script_step(
    t: int,
    script: np.ndarray,
    energy: np.ndarray,
    energy_state: np.ndarray,
    welfare: np.ndarray,
    activity: np.ndarray,
    light: np.ndarray,
    avail: np.ndarray,
    behaviour: np.ndarray,
) -> None:
    """The scripted diagnostic policy (`ScriptSpec`) for every trial; `script` is packed by
    `pack_script`."""
    seek_below, dark_below = script[0], script[1]
    search, otherwise, pinned, period = int(script[2]), int(script[3]), script[4], int(script[5])
    until_target, stalled = script[6] != 0.0, script[7]
    for i in range(energy.shape[0]):
        hungry = (energy_state[i] != 0) if until_target else (energy[i] < seek_below)
        if avail[i] > 0.0:
            behaviour[i] = 0  # avoid obstacles: turn the back to the releasing source
        elif welfare[i] < pinned or (hungry and activity[i] < stalled):
            behaviour[i] = 2 * ((t // period) % 2)  # 0: avoid obstacles, 2: wall following
        elif hungry:
            behaviour[i] = search if light[i] <= dark_below else 1  # 1: seek light
        else:
            behaviour[i] = otherwise


def pack_script(spec: ControllerSpec) -> np.ndarray:
    """ScriptSpec as the array `_script_step` reads (zeros when there is no script)."""
    s = spec.script
    if s is None:
        return np.zeros(8)
    index = BEHAVIOURS.index
    values = [s.seek_below, s.dark_below, index(s.search), index(s.otherwise)]
    values += [s.unstick_welfare, s.unstick_period, float(s.seek == "until_target")]
    values += [s.unstick_activity]
    return np.array(values, dtype=np.float64)


STATE_FIELDS = ("behaviour", "x_prev", "decided", "q", "bonus", "triggers", "phi_sum", "decided_at")


class BatchController:
    """One controller spec for N trials. `step` returns the wheel speeds of every robot."""

    def __init__(self, spec: ControllerSpec, seeds: np.ndarray, rng: np.ndarray) -> None:
        n = len(seeds)
        self.spec = spec
        self.n = n
        self.rng = rng
        """The trials' random streams (shared with the world; this uses STREAM_AGENT)."""
        eb = spec.goal.model == "eb"
        self.goal_params = None if eb else homeostasis.goal_params(spec.goal, spec.triggers)
        self.emotion_params = emotion.emotion_params(spec.goal, spec.triggers) if eb else None
        self.gs = homeostasis.GoalState.create(n)
        self.es = emotion.EmotionState.create(n) if eb else None
        """EB's emotion state (None for the homeostatic goal system)."""
        self.out = homeostasis.GoalOut.create(n)
        self.qbank: QBank | None = None
        if spec.qnet is not None:
            from agent.adaptive import QBank  # torch only for controllers with Q-nets

            self.qbank = QBank(spec.qnet, [int(s) for s in seeds])
        cog = spec.cognitive
        self.rules = RuleBank(n, cog, N_BEHAVIOURS, N_INPUTS) if cog else None
        self.bq = pack_behaviours(spec.behaviours)
        self.script = pack_script(spec)
        self.behaviour = np.zeros(n, dtype=np.int64)
        """(N,) the running behaviour (BEHAVIOURS order)."""
        self.x_prev = np.zeros((n, N_INPUTS))
        """(N, 6) the state of the last decision."""
        self.decided = np.zeros(n, dtype=np.bool_)
        """(N,) a decision has been made (the first trigger has no previous one to learn from)."""
        self.q = np.zeros((n, N_BEHAVIOURS))
        """(N, 3) Q-values at the last decision (for the live view)."""
        self.bonus = np.zeros((n, N_BEHAVIOURS))
        """(N, 3) rule bonus at the last decision."""
        self.triggers = np.zeros(n, dtype=np.int64)
        """(N,) trigger steps so far (for the trigger rate)."""
        self.phi_sum = np.zeros(n)
        """(N,) φ summed over the steps since the last decision (the 'interval_mean' reward)."""
        self.decided_at = np.zeros(n, dtype=np.int64)
        """(N,) step of the last decision."""
        self.cmd = np.zeros((n, 2))
        self._row = np.zeros(N_BEHAVIOURS)
        """Scratch: one trial's Q + rule bonus at selection."""
        self._idx = np.zeros(n, dtype=np.int64)
        """Scratch: the trials that trigger at this step (`_accumulate`)."""

    def since_trigger(self, t: int) -> np.ndarray:
        """(N,) steps from the last trigger step to step t."""
        return t - self.gs.last_trigger

    @property
    def phi(self) -> np.ndarray:
        """(N,) this step's well-being φ (Eq. 1)."""
        return self.out.phi

    def step(self, t: int, obs: Observation) -> np.ndarray:
        """One control step at step index t: returns (N, 2) wheel speeds (v_L, v_R)."""
        # 1. goal system: homeostasis (and EB's emotions), φ, trigger flags (all trials)
        if self.es is None:
            assert self.goal_params is not None
            goals.goal_step(
                self.goal_params,
                self.gs,
                t,
                obs.energy,
                obs.bump,
                obs.disp,
                obs.light_intensity,
                obs.availability,
                self.out,
            )
        else:
            assert self.emotion_params is not None
            emotion.emotion_step(
                self.emotion_params,
                self.gs,
                self.es,
                t,
                obs.energy,
                obs.bump,
                obs.disp,
                obs.light_intensity,
                obs.obstacle,
                obs.availability,
                self.out,
            )
        n_trig = _accumulate(self.out.phi, self.out.trigger, self.phi_sum, self._idx)
        # 2. decide for the trials that hit a trigger step (a script decides at every step)
        if self.spec.selector == "scripted":
            self.triggers += self.out.trigger
            _script_step(
                t,
                self.script,
                obs.energy,
                self.gs.state[:, 0],
                self.gs.value[:, 1],
                self.gs.value[:, 2],
                obs.light_intensity,
                obs.availability,
                self.behaviour,
            )
        elif n_trig:
            self._decide(t, self._idx[:n_trig], obs)
        # 3. act: the running behaviour maps sensors to wheel speeds
        behaviours_kernel(self.behaviour, obs.prox, obs.light, self.bq, self.cmd)
        return self.cmd

    def _decide(self, t: int, idx: np.ndarray, obs: Observation) -> None:
        """Learn from the previous decision of trials idx and select their next behaviour. The
        Python here is per call, not per trial: a handful of compiled calls serve all trials
        that trigger at step t (issue 16)."""
        if self.spec.selector == "random":
            self.triggers[idx] += 1
            _random_choice(self.rng, idx, N_BEHAVIOURS, self.behaviour)
            return
        qnet = self.spec.qnet
        assert qnet is not None
        k = len(idx)
        x_now, prev, reward = np.empty((k, N_INPUTS)), np.empty(k, dtype=np.bool_), np.empty(k)
        x_last, a_last = np.empty((k, N_INPUTS)), np.empty(k, dtype=np.int64)
        n_prev = _begin_decisions(
            idx,
            t,
            qnet.reward != "trigger",
            self.gs.value,
            obs.light_intensity,
            obs.obstacle,
            obs.availability,
            self.out.phi,
            self.decided,
            self.triggers,
            self.phi_sum,
            self.decided_at,
            x_now,
            prev,
            reward,
            self.x_prev,
            self.behaviour,
            x_last,
            a_last,
        )
        last = (x_last, a_last)
        q_now, td = self._learn_q(idx, prev, n_prev, x_now, reward, last)
        bonus = np.zeros((k, N_BEHAVIOURS))
        if self.rules is not None:
            self._learn_rules(t, idx, prev, n_prev, td, last)
            self.rules.add_bonus(idx, x_now, bonus)
        _select_and_commit(
            idx,
            q_now,
            bonus,
            x_now,
            qnet.temperature,
            self.rng,
            self.behaviour,
            self.q,
            self.bonus,
            self.x_prev,
            self.decided,
            self._row,
        )

    def _learn_q(
        self,
        idx: np.ndarray,
        prev: np.ndarray,
        n_prev: int,
        x_now: np.ndarray,
        reward: np.ndarray,
        last: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray]:
        """Q-learning step for trials with a previous decision (n_prev of them, `last` their
        state and behaviour); Q(x_now) for all of idx."""
        assert self.qbank is not None
        x_last, a_last = last
        if n_prev == len(idx):
            res = self.qbank.trigger(idx, x_last, a_last, reward, x_now)
            return res.q_now, res.td
        td = np.zeros(len(idx))
        q_now = self.qbank.q_values(idx, x_now)
        if n_prev:
            p = prev.nonzero()[0]
            ip = idx[p]
            res = self.qbank.trigger(ip, x_last[p], a_last[p], reward[p], x_now[p])
            q_now[p], td[p] = res.q_now, res.td
        return q_now, td

    def _learn_rules(
        self,
        t: int,
        idx: np.ndarray,
        prev: np.ndarray,
        n_prev: int,
        td: np.ndarray,
        last: tuple[np.ndarray, np.ndarray],
    ) -> None:
        """Rule extraction and refinement from the previous decision (spec §7.3)."""
        cog, rules = self.spec.cognitive, self.rules
        assert cog is not None
        assert rules is not None
        if not cog.learning:
            return
        x_last, a_last = last
        if n_prev == len(idx):
            ip, td_p = idx, td
        elif n_prev:
            sel = prev.nonzero()[0]
            ip, td_p, x_last, a_last = idx[sel], td[sel], x_last[sel], a_last[sel]
        else:
            return
        positive = None
        if cog.version == "I":  # Eq. 5: the TD error of the emotion system's Q-nets
            success = td_p > cog.t_success
            if cog.t_modify is not None:  # CLARION's second criterion (footnote 2)
                positive = td_p > cog.t_modify
        elif cog.success_window == "interval":
            success = self.out.positive_since[ip]
        else:
            success = self.out.positive[ip]
        rules.learn(ip, x_last, a_last, success, t, positive)

    # --- checkpoints --------------------------------------------------------------------------

    def get_state(self, i: int) -> dict[str, np.ndarray]:
        """Trial i's complete controller state (copies), flat names."""
        d = {f"c.{f}": np.array(getattr(self, f)[i]) for f in STATE_FIELDS}
        d.update({f"g.{k}": v for k, v in homeostasis.get_state(self.gs, i).items()})
        if self.es is not None:
            d.update({f"e.{k}": v for k, v in emotion.get_state(self.es, i).items()})
        if self.qbank is not None:
            d.update({f"q.{k}": v for k, v in self.qbank.get_state(i).items()})
        if self.rules is not None:
            d.update({f"r.{k}": v for k, v in self.rules.get_state(i).items()})
        return d

    def set_state(self, i: int, d: dict[str, np.ndarray]) -> None:
        for f in STATE_FIELDS:
            getattr(self, f)[i] = d[f"c.{f}"]
        homeostasis.set_state(self.gs, i, _strip(d, "g."))
        if self.es is not None:
            emotion.set_state(self.es, i, _strip(d, "e."))
        if self.qbank is not None:
            self.qbank.set_state(i, _strip(d, "q."))
        if self.rules is not None:
            self.rules.set_state(i, _strip(d, "r."))

    def rule_set(self, i: int, x_now: np.ndarray | None = None) -> list[dict[str, object]] | None:
        """Trial i's rules as JSON-able dicts (None without a cognitive system)."""
        return None if self.rules is None else self.rules.rules(i, x_now)

    def current_inputs(self, i: int, obs: Observation) -> np.ndarray:
        """Trial i's six state inputs now (INPUTS order)."""
        out = np.empty((1, N_INPUTS))
        _inputs(
            np.array([i]), self.gs.value, obs.light_intensity, obs.obstacle, obs.availability, out
        )
        return out[0]


def _strip(d: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    return {k[len(prefix) :]: v for k, v in d.items() if k.startswith(prefix)}
