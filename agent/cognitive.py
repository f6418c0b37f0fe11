"""The ALEC cognitive system: CLARION-style rules learned from successful decisions.

Paper §4.2 (Gadanho 2003), spec §7. A rule is (condition, behaviour); a condition is one inclusive
granule interval per input on the `granules` grid (the paper's 0.2 grid for 5 granules). Each rule
keeps time-weighted success counts PM/NM, and so do the match-all rule of each behaviour and every
one-step expansion and shrinkage candidate of each rule. Per trigger step (spec §7.3):

1. decay every count by (1 − decay);
2. update match-all(a), the rules of behaviour a whose condition contains x and every candidate of
   a rule of behaviour a that contains x; stamp the LRU clock of every rule containing x;
3. extract a single-cell rule if the decision succeeded and no rule of behaviour a covers x
   (deleting the least recently used rule first when `max_rules` exist);
4. refine each pre-existing matching rule of behaviour a: expand (Eq. 6), else shrink or delete
   (Eq. 7), comparing success rates (Eq. 9) by information gain (Eq. 8);
5. merge rules of one behaviour that are identical in all dimensions but one and overlapping or
   adjacent in it, and absorb a rule contained in another;
6. reset the counts of every rule changed in 3–5.

`RuleBank` holds the rules of all trials of a batch in preallocated arrays with a leading trial
dimension; the numba kernels of `agent.rule_kernels` process the trials that trigger at a step.
`agent.reference.rules.ScalarRuleSystem` is a plain Python reference for one trial with the same
semantics, used by the tests.

Array layout (per trial, R = max_rules slots, D inputs, B behaviours, C = 4·D candidates):
- `cond` int8 (R, 2, D): row 0 the lower, row 1 the upper granule of each interval (inclusive).
- `meta` int64 (R, 4): behaviour (−1 = free slot), id, creation step, last-use step.
- `counts` float64 (R, 1 + C, 2): [rule, candidate 0, …, candidate C−1] × [PM, NM].
- `match_all` float64 (B, 2): PM/NM of the match-all rule of each behaviour.
- `trial` int64 (2,): the next rule id and the clock (the latest step seen).
- `events` int64 (len(EVENTS),): how often each structural change happened.

Candidate c = 4·d + kind modifies dimension d: kind 0 widens the lower end (lo − 1), 1 widens the
upper end (hi + 1), 2 narrows the lower end (lo + 1), 3 narrows the upper end (hi − 1). A candidate
that would leave the grid or empty the interval is invalid; its counts stay zero.

Determinism: no randomness; every tie is broken by rule id (creation order) or candidate index,
never by slot position, and each trial's arrays depend only on the calls made for that trial.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agent.rule_kernels import (
    BEH,
    CLOCK,
    CREATED,
    EMPTY,
    EVENTS,
    ID,
    KINDS,
    LAST,
    NM,
    PM,
    BoolArray,
    FloatArray,
    IntArray,
    _bonus_batch,
    _learn_batch,
    granule,
    success_rate,
)
from agent.spec import BEHAVIOURS, INPUTS, CognitiveSpec

# --- the batched bank --------------------------------------------------------------------------

STATE_KEYS = ("slots", "cond", "meta", "counts", "match_all", "trial", "events")
"""Keys of `RuleBank.get_state` (the reference's state has all but `slots`)."""


class RuleBank:
    """The rule systems of all trials of a batch, in arrays with a leading trial dimension."""

    def __init__(
        self,
        n_trials: int,
        spec: CognitiveSpec,
        n_behaviours: int = len(BEHAVIOURS),
        n_inputs: int = len(INPUTS),
    ) -> None:
        if not 1 <= n_behaviours <= 62:
            raise ValueError("n_behaviours: need 1..62 (a bit mask holds the suggestions)")
        self.spec = spec
        self.n_trials = n_trials
        self.n_behaviours = n_behaviours
        self.n_inputs = n_inputs
        R, D = spec.max_rules, n_inputs
        self.cond = np.zeros((n_trials, R, 2, D), dtype=np.int8)
        self.meta = np.zeros((n_trials, R, 4), dtype=np.int64)
        self.meta[..., BEH] = EMPTY
        self.counts = np.zeros((n_trials, R, 1 + KINDS * D, 2), dtype=np.float64)
        self.match_all = np.zeros((n_trials, n_behaviours, 2), dtype=np.float64)
        self.trial = np.zeros((n_trials, 2), dtype=np.int64)
        self.events = np.zeros((n_trials, len(EVENTS)), dtype=np.int64)
        # Scratch for the kernels (trials are processed one after the other).
        self._dirty = np.zeros(R, dtype=np.bool_)
        self._g = np.zeros(D, dtype=np.int64)
        self._keep = 1.0 - spec.decay

    def learn(
        self,
        idx: IntArray,
        x_prev: FloatArray,
        a_prev: IntArray,
        success: BoolArray,
        t: int,
        positive: BoolArray | None = None,
    ) -> None:
        """Learn from the previous decision (x_prev[k], a_prev[k]) of trial idx[k] at trigger
        step t; `success` by the controller's criterion (Eq. 5 or a positive transition) decides
        extraction and, unless `positive` is given (CLARION's second criterion), PM/NM too.

        A no-op when the spec disables rule learning.
        """
        if not self.spec.learning or len(idx) == 0:
            return
        _learn_batch(
            self.cond,
            self.meta,
            self.counts,
            self.match_all,
            self.trial,
            self.events,
            self._dirty,
            self._g,
            np.asarray(idx, dtype=np.int64),
            np.ascontiguousarray(x_prev, dtype=np.float64),
            np.asarray(a_prev, dtype=np.int64),
            np.asarray(success, dtype=np.bool_),
            np.asarray(success if positive is None else positive, dtype=np.bool_),
            int(t),
            self.spec.granules,
            self._keep,
            self.spec.t_expand,
            self.spec.t_shrink,
        )

    def add_bonus(
        self, idx: IntArray, x_now: FloatArray, bonus: FloatArray, t: int | None = None
    ) -> None:
        """Add `rule_bonus` to bonus[k, b] once for each behaviour b suggested by a rule of trial
        idx[k] whose condition contains x_now[k], and record that use for the LRU clock.

        t defaults to each trial's clock, i.e. the step of its latest `learn` at this trigger.
        """
        if len(idx) == 0:
            return
        _bonus_batch(
            self.cond,
            self.meta,
            self.trial,
            self._g,
            np.asarray(idx, dtype=np.int64),
            np.ascontiguousarray(x_now, dtype=np.float64),
            bonus,
            -1 if t is None else int(t),
            self.spec.granules,
            self.spec.rule_bonus,
        )

    def n_rules(self, i: int) -> int:
        """Number of rules of trial i."""
        return int(np.count_nonzero(self.meta[i, :, BEH] != EMPTY))

    def n_rules_all(self) -> IntArray:
        """Number of rules of every trial, shape (n_trials,)."""
        return np.count_nonzero(self.meta[:, :, BEH] != EMPTY, axis=1).astype(np.int64)

    def clear(self, i: int) -> None:
        """Reset trial i to an empty rule system."""
        self.cond[i] = 0
        self.meta[i] = 0
        self.meta[i, :, BEH] = EMPTY
        self.counts[i] = 0.0
        self.match_all[i] = 0.0
        self.trial[i] = 0
        self.events[i] = 0

    def rules(
        self, i: int, x_now: FloatArray | None = None, t: int | None = None
    ) -> list[dict[str, Any]]:
        """Trial i's rules, oldest first, as JSON-ready dicts (intervals in input units).

        `age` counts steps from creation to t (default: the trial's clock); `matches` says
        whether the condition contains x_now (False without x_now).
        """
        state = self.get_state(i)
        return describe_rules(
            state,
            self.spec.granules,
            self.n_inputs,
            x_now,
            int(state["trial"][CLOCK] if t is None else t),
        )

    def get_state(self, i: int) -> dict[str, np.ndarray]:
        """Trial i's rule system, compact (active slots only); `set_state` restores it exactly."""
        slots = np.flatnonzero(self.meta[i, :, BEH] != EMPTY).astype(np.int64)
        return {
            "slots": slots,
            "cond": self.cond[i, slots].copy(),
            "meta": self.meta[i, slots].copy(),
            "counts": self.counts[i, slots].copy(),
            "match_all": self.match_all[i].copy(),
            "trial": self.trial[i].copy(),
            "events": self.events[i].copy(),
        }

    def set_state(self, i: int, state: dict[str, np.ndarray]) -> None:
        """Restore trial i from `get_state` output (same slots, so the arrays are identical)."""
        slots = np.asarray(state["slots"], dtype=np.int64)
        n = len(slots)
        R, D, C1 = self.counts.shape[1], self.n_inputs, self.counts.shape[2]
        shapes = {
            "cond": (n, 2, D),
            "meta": (n, 4),
            "counts": (n, C1, 2),
            "match_all": (self.n_behaviours, 2),
            "trial": (2,),
            "events": (len(EVENTS),),
        }
        for key, shape in shapes.items():
            if np.shape(state[key]) != shape:
                raise ValueError(f"{key}: expected shape {shape}, got {np.shape(state[key])}")
        if n and (slots.min() < 0 or slots.max() >= R or len(np.unique(slots)) != n):
            raise ValueError(f"slots: need {n} distinct slots in [0, {R})")
        self.clear(i)
        self.cond[i, slots] = state["cond"]
        self.meta[i, slots] = state["meta"]
        self.counts[i, slots] = state["counts"]
        self.match_all[i] = state["match_all"]
        self.trial[i] = state["trial"]
        self.events[i] = state["events"]


def describe_rules(
    state: dict[str, np.ndarray], granules: int, n_inputs: int, x_now: FloatArray | None, now: int
) -> list[dict[str, Any]]:
    """The introspection dicts of a compact state (see `RuleBank.rules`), sorted by id."""
    names = INPUTS if n_inputs == len(INPUTS) else tuple(f"x{d}" for d in range(n_inputs))
    g = None if x_now is None else [granule(float(v), granules) for v in x_now]
    out = []
    for j in np.argsort(state["meta"][:, ID], kind="stable"):
        lo, hi = state["cond"][j, 0], state["cond"][j, 1]
        beh = int(state["meta"][j, BEH])
        pm, nm = float(state["counts"][j, 0, PM]), float(state["counts"][j, 0, NM])
        out.append(
            {
                "id": int(state["meta"][j, ID]),
                "condition": {
                    name: [int(lo[d]) / granules, (int(hi[d]) + 1) / granules]
                    for d, name in enumerate(names)
                },
                "behaviour": BEHAVIOURS[beh] if beh < len(BEHAVIOURS) else str(beh),
                "pm": pm,
                "nm": nm,
                "sr": success_rate(pm, nm),
                "age": now - int(state["meta"][j, CREATED]),
                "last_use": int(state["meta"][j, LAST]),
                "matches": g is not None
                and all(int(lo[d]) <= g[d] <= int(hi[d]) for d in range(n_inputs)),
            }
        )
    return out
