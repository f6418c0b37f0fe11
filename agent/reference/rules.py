"""The rule system of one trial in plain Python (`ScalarRuleSystem`): the specification the
batched `agent.cognitive.RuleBank` is tested against, and the naive benchmark's (`lab.bench`).
Same semantics as the `agent.cognitive` module docstring, written for clarity, not speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agent.rule_kernels import (
    ABSORB_P,
    ABSORB_Q,
    EVENTS,
    KINDS,
    NARROW_HI,
    NARROW_LO,
    NM,
    NO_MERGE,
    PM,
    UNION,
    WIDEN_HI,
    WIDEN_LO,
    FloatArray,
    granule,
    information_gain,
)
from agent.spec import BEHAVIOURS, INPUTS, CognitiveSpec


@dataclass
class ScalarRule:
    """One rule of the reference implementation."""

    id: int
    behaviour: int
    lo: list[int]
    hi: list[int]
    created: int
    last_use: int
    pm: float = 0.0
    nm: float = 0.0
    cand: list[list[float]] = field(default_factory=list)
    """[PM, NM] of each candidate index c = 4·d + kind."""


class ScalarRuleSystem:
    """Plain-Python reference of one trial's rule system, written for clarity, not speed.

    Same semantics as `RuleBank` (module docstring); the tests compare the two.
    """

    def __init__(
        self, spec: CognitiveSpec, n_behaviours: int = len(BEHAVIOURS), n_inputs: int = len(INPUTS)
    ) -> None:
        self.spec = spec
        self.n_behaviours = n_behaviours
        self.n_inputs = n_inputs
        self.rules: list[ScalarRule] = []
        """Kept in id order: new rules get the largest id and go last."""
        self.match_all = [[0.0, 0.0] for _ in range(n_behaviours)]
        self.next_id = 0
        self.clock = 0
        self.events = dict.fromkeys(EVENTS, 0)

    # conditions

    def cell(self, x: FloatArray) -> list[int]:
        """The granule of each input."""
        return [granule(float(v), self.spec.granules) for v in x]

    @staticmethod
    def contains(lo: list[int], hi: list[int], g: list[int]) -> bool:
        """Whether the condition [lo, hi] contains cell g."""
        return all(lo[d] <= g[d] <= hi[d] for d in range(len(g)))

    def candidate(self, rule: ScalarRule, c: int) -> tuple[list[int], list[int]] | None:
        """Candidate c's condition, or None if it would leave the grid or empty an interval."""
        d, kind = divmod(c, KINDS)
        lo, hi = list(rule.lo), list(rule.hi)
        if kind == WIDEN_LO:
            lo[d] -= 1
        elif kind == WIDEN_HI:
            hi[d] += 1
        elif kind == NARROW_LO:
            lo[d] += 1
        else:
            hi[d] -= 1
        if lo[d] < 0 or hi[d] > self.spec.granules - 1 or lo[d] > hi[d]:
            return None
        return lo, hi

    def new_rule(self, g: list[int], a: int, t: int) -> ScalarRule:
        """A single-cell rule with zero statistics."""
        rule = ScalarRule(self.next_id, a, list(g), list(g), created=t, last_use=t)
        rule.cand = [[0.0, 0.0] for _ in range(KINDS * self.n_inputs)]
        self.next_id += 1
        return rule

    @staticmethod
    def reset(rule: ScalarRule) -> None:
        """Restart the statistics of a changed rule."""
        rule.pm = rule.nm = 0.0
        rule.cand = [[0.0, 0.0] for _ in rule.cand]

    def replace(self, rule: ScalarRule, c: int) -> None:
        """Give the rule candidate c's condition and fresh statistics."""
        cand = self.candidate(rule, c)
        assert cand is not None
        rule.lo, rule.hi = cand
        self.reset(rule)

    # learning

    def learn(
        self, x: FloatArray, a: int, success: bool, t: int, positive: bool | None = None
    ) -> None:
        """Spec §7.3 steps 1–6 for the decision (x, a); `positive` (default: `success`) decides
        whether a match counts in PM or NM, `success` whether a rule is extracted."""
        if not self.spec.learning:
            return
        self.clock = t
        g = self.cell(x)
        keep = 1.0 - self.spec.decay
        positive = success if positive is None else positive
        col = PM if positive else NM
        # 1. decay everything
        for counts in self.match_all:
            counts[PM] *= keep
            counts[NM] *= keep
        for rule in self.rules:
            rule.pm *= keep
            rule.nm *= keep
            for counts in rule.cand:
                counts[PM] *= keep
                counts[NM] *= keep
        # 2. update
        self.match_all[a][col] += 1.0
        for rule in self.rules:
            if self.contains(rule.lo, rule.hi, g):
                rule.last_use = t
            if rule.behaviour != a:
                continue
            if self.contains(rule.lo, rule.hi, g):
                if positive:
                    rule.pm += 1.0
                else:
                    rule.nm += 1.0
            for c in range(len(rule.cand)):
                cand = self.candidate(rule, c)
                if cand is not None and self.contains(cand[0], cand[1], g):
                    rule.cand[c][col] += 1.0
        matching = [r for r in self.rules if r.behaviour == a and self.contains(r.lo, r.hi, g)]
        # 3. extraction
        if success and not matching:
            if len(self.rules) >= self.spec.max_rules:
                victim = min(self.rules, key=lambda r: (r.last_use, r.id))
                self.rules.remove(victim)
                self.events["lru_deletions"] += 1
            self.rules.append(self.new_rule(g, a, t))
            self.events["extractions"] += 1
        # 4. refinement
        for rule in matching:
            self.refine(rule, a)
        # 5. merge
        self.merge()

    def best(self, rule: ScalarRule, kinds: tuple[int, int]) -> tuple[int, float]:
        """Valid candidate of the given kinds with the largest IG(candidate, rule); first wins."""
        best, best_ig = -1, -math.inf
        for c in range(len(rule.cand)):
            if c % KINDS not in kinds or self.candidate(rule, c) is None:
                continue
            ig = information_gain(rule.cand[c][PM], rule.cand[c][NM], rule.pm, rule.nm)
            if best < 0 or ig > best_ig:
                best, best_ig = c, ig
        return best, best_ig

    def refine(self, rule: ScalarRule, a: int) -> None:
        """Expand (Eq. 6), else shrink or delete (Eq. 7)."""
        all_pm, all_nm = self.match_all[a]
        ig_all = information_gain(rule.pm, rule.nm, all_pm, all_nm)
        if ig_all > self.spec.t_expand:
            c, ig = self.best(rule, (WIDEN_LO, WIDEN_HI))
            if c >= 0 and ig >= 0.0:
                self.replace(rule, c)
                self.events["expansions"] += 1
                return
        if ig_all < self.spec.t_shrink:
            c, ig = self.best(rule, (NARROW_LO, NARROW_HI))
            if c >= 0 and ig > 0.0:
                self.replace(rule, c)
                self.events["shrinks"] += 1
            else:
                self.rules.remove(rule)
                self.events["deletions"] += 1

    def merge(self) -> None:
        """Merge the first mergeable pair in id order until none is left (full scan)."""
        while True:
            pair = next(
                (
                    (p, q)
                    for j, p in enumerate(self.rules)
                    for q in self.rules[j + 1 :]
                    if p.behaviour == q.behaviour and self.merge_kind(p, q) != NO_MERGE
                ),
                None,
            )
            if pair is None:
                return
            p, q = pair
            kind = self.merge_kind(p, q)
            keep, gone = (q, p) if kind == ABSORB_P else (p, q)
            if kind == UNION:
                p.lo = [min(u, v) for u, v in zip(p.lo, q.lo, strict=True)]
                p.hi = [max(u, v) for u, v in zip(p.hi, q.hi, strict=True)]
                self.reset(p)
            keep.last_use = max(p.last_use, q.last_use)
            self.rules.remove(gone)
            self.events["merges"] += 1

    @staticmethod
    def merge_kind(p: ScalarRule, q: ScalarRule) -> int:
        """NO_MERGE, ABSORB_Q (q ⊆ p), ABSORB_P (p ⊆ q) or UNION (equal but in one dimension,
        where they overlap or touch)."""
        dims = range(len(p.lo))
        if all(p.lo[d] <= q.lo[d] and q.hi[d] <= p.hi[d] for d in dims):
            return ABSORB_Q
        if all(q.lo[d] <= p.lo[d] and p.hi[d] <= q.hi[d] for d in dims):
            return ABSORB_P
        diff = [d for d in dims if (p.lo[d], p.hi[d]) != (q.lo[d], q.hi[d])]
        if len(diff) == 1:
            d = diff[0]
            if max(p.lo[d], q.lo[d]) <= min(p.hi[d], q.hi[d]) + 1:
                return UNION
        return NO_MERGE

    # acting and introspection

    def add_bonus(self, x: FloatArray, t: int | None = None) -> list[float]:
        """The bonus of each behaviour for state x; stamps the LRU clock of matching rules."""
        t = self.clock if t is None else t
        self.clock = t
        g = self.cell(x)
        bonus = [0.0] * self.n_behaviours
        for rule in self.rules:
            if self.contains(rule.lo, rule.hi, g):
                rule.last_use = t
                bonus[rule.behaviour] = self.spec.rule_bonus
        return bonus

    def get_state(self) -> dict[str, np.ndarray]:
        """The state in `RuleBank.get_state`'s format, rules in id order, without `slots`."""
        n, D = len(self.rules), self.n_inputs
        cond = np.zeros((n, 2, D), dtype=np.int8)
        meta = np.zeros((n, 4), dtype=np.int64)
        counts = np.zeros((n, 1 + KINDS * D, 2), dtype=np.float64)
        for j, rule in enumerate(self.rules):
            cond[j, 0], cond[j, 1] = rule.lo, rule.hi
            meta[j] = rule.behaviour, rule.id, rule.created, rule.last_use
            counts[j, 0] = rule.pm, rule.nm
            counts[j, 1:] = rule.cand
        return {
            "cond": cond,
            "meta": meta,
            "counts": counts,
            "match_all": np.array(self.match_all, dtype=np.float64),
            "trial": np.array([self.next_id, self.clock], dtype=np.int64),
            "events": np.array([self.events[e] for e in EVENTS], dtype=np.int64),
        }
