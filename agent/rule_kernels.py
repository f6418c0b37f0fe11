"""The rule system's array layout, equations and compiled kernels (`agent.cognitive` has the
semantics and the `RuleBank` that calls them).

This module is longer than 400 lines because it is one kernel: `_learn_batch` runs `_learn_one`
per triggering trial, and `_learn_one` is steps 1–6 of `agent.cognitive`'s docstring calling the
helpers above it (`_contains`, `_lru_victim`, `_best_candidate`, `_apply_candidate`, `_merge`, …)
on the layout below; numba compiles them together, and cutting them apart would only scatter one
algorithm over several files.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

# Columns of `meta`.
BEH, ID, CREATED, LAST = 0, 1, 2, 3
EMPTY = -1
"""`meta[r, BEH]` of a free slot."""
# Columns of the count pairs and of `trial`.
PM, NM = 0, 1
NEXT_ID, CLOCK = 0, 1
# Candidate kinds (c = 4·d + kind).
WIDEN_LO, WIDEN_HI, NARROW_LO, NARROW_HI = 0, 1, 2, 3
KINDS = 4
EVENTS = ("extractions", "lru_deletions", "expansions", "shrinks", "deletions", "merges")
"""Names of the `events` counters, in array order."""
EXTRACT, LRU_DELETE, EXPAND, SHRINK, DELETE, MERGE = range(len(EVENTS))
# Outcomes of comparing two rules P (older) and Q (newer) for merging.
NO_MERGE, ABSORB_Q, ABSORB_P, UNION = 0, 1, 2, 3


# --- the equations -----------------------------------------------------------------------------


def success_rate(pm: float, nm: float) -> float:
    """SR = (PM + 1) / (PM + NM + 2) (Eq. 9); 0.5 without statistics."""
    return (pm + 1.0) / (pm + nm + 2.0)


def information_gain(pm_a: float, nm_a: float, pm_b: float, nm_b: float) -> float:
    """IG(A, B) = log2 SR(A) − log2 SR(B) (Eq. 8): how much better A's success rate is than B's."""
    return math.log2(success_rate(pm_a, nm_a)) - math.log2(success_rate(pm_b, nm_b))


def success_v1(td_error: npt.ArrayLike, t_success: float) -> BoolArray:
    """Version I success: r + γ·max_b Q(y, b) − Q(x, a) > T_success (Eq. 5).

    `td_error` is the left-hand side, computed by the caller with the Q-values from before that
    trigger's network update (spec §7.2, D17).
    """
    return np.asarray(td_error, dtype=np.float64) > t_success


def granule(x: float, granules: int) -> int:
    """Cell index of an input value: half-open cells, the last one closed (spec D18)."""
    return min(max(int(x * granules), 0), granules - 1)


sr_kernel = njit(cache=True)(success_rate)


# --- numba kernels -----------------------------------------------------------------------------


@njit(cache=True)
def _granules(x: FloatArray, granules: int, g: IntArray) -> None:
    """Write the cell of state `x` into `g` (same rule as `granule`)."""
    for d in range(x.shape[0]):
        v = int(x[d] * granules)
        g[d] = min(max(v, 0), granules - 1)


@njit(cache=True)
def _contains(cond_r: Any, g: IntArray) -> bool:
    """Whether the condition (2, D) contains the cell `g`."""
    # An explicit loop with early exit: numba compiles it tightly, unlike all() over a generator.
    for d in range(g.shape[0]):  # noqa: SIM110
        if g[d] < cond_r[0, d] or g[d] > cond_r[1, d]:
            return False
    return True


@njit(cache=True)
def _clear_slot(cond: Any, meta: Any, counts: Any, r: int) -> None:
    """Free slot r and zero its data, so that equal rule sets give equal arrays."""
    cond[r] = 0
    meta[r] = 0
    meta[r, BEH] = EMPTY
    counts[r] = 0.0


@njit(cache=True)
def _lru_victim(meta: Any) -> int:
    """The active rule unused for the longest time (paper §4.2.1); ties go to the oldest id."""
    best = -1
    for r in range(meta.shape[0]):
        if meta[r, BEH] == EMPTY:
            continue
        if (
            best < 0
            or meta[r, LAST] < meta[best, LAST]
            or (meta[r, LAST] == meta[best, LAST] and meta[r, ID] < meta[best, ID])
        ):
            best = r
    return best


@njit(cache=True)
def _merge_kind(cond_p: Any, cond_q: Any) -> int:
    """How rule Q merges into the older rule P (spec §7.3 step 5, D19).

    ABSORB_Q if Q ⊆ P, ABSORB_P if P ⊆ Q, UNION if they are identical in all dimensions but one
    and overlap or touch in that one (their union is then again one box), else NO_MERGE.
    """
    q_in_p = True
    p_in_q = True
    n_diff = 0
    dd = 0
    for d in range(cond_p.shape[1]):
        lp, hp, lq, hq = cond_p[0, d], cond_p[1, d], cond_q[0, d], cond_q[1, d]
        if lq < lp or hq > hp:
            q_in_p = False
        if lp < lq or hp > hq:
            p_in_q = False
        if lp != lq or hp != hq:
            n_diff += 1
            dd = d
    if q_in_p:
        return ABSORB_Q
    if p_in_q:
        return ABSORB_P
    if n_diff == 1 and max(cond_p[0, dd], cond_q[0, dd]) <= min(cond_p[1, dd], cond_q[1, dd]) + 1:
        return UNION
    return NO_MERGE


@njit(cache=True)
def _merge(cond: Any, meta: Any, counts: Any, events: Any, dirty: Any) -> None:
    """Merge rules of one behaviour until none can merge (spec §7.3 step 5).

    Only pairs with a dirty (created or changed) member are examined: the rule set was at a
    fixpoint before this trigger, so no other pair can merge. The pair with the smallest
    (older id, newer id) merges first, which matches the reference's full scan in id order.
    """
    R = meta.shape[0]
    while True:
        bp = -1
        bq = -1
        bkind = NO_MERGE
        for s in range(R):
            if meta[s, BEH] == EMPTY or not dirty[s]:
                continue
            for u in range(R):
                if u == s or meta[u, BEH] != meta[s, BEH]:
                    continue
                p, q = (s, u) if meta[s, ID] < meta[u, ID] else (u, s)
                if bp >= 0 and (
                    meta[p, ID] > meta[bp, ID]
                    or (meta[p, ID] == meta[bp, ID] and meta[q, ID] >= meta[bq, ID])
                ):
                    continue
                kind = _merge_kind(cond[p], cond[q])
                if kind != NO_MERGE:
                    bp, bq, bkind = p, q, kind
        if bp < 0:
            return
        # The surviving rule inherits the later use. A union changes its condition, so its
        # statistics restart (paper §4.2.1: "reset whenever the rule is modified by a merging");
        # an absorbing rule keeps its condition and hence its statistics.
        last = max(meta[bp, LAST], meta[bq, LAST])
        if bkind == ABSORB_P:
            keep, gone = bq, bp
        else:
            keep, gone = bp, bq
        if bkind == UNION:
            for d in range(cond.shape[2]):
                cond[bp, 0, d] = min(cond[bp, 0, d], cond[bq, 0, d])
                cond[bp, 1, d] = max(cond[bp, 1, d], cond[bq, 1, d])
            counts[bp] = 0.0
        meta[keep, LAST] = last
        _clear_slot(cond, meta, counts, gone)
        dirty[gone] = False
        dirty[keep] = True
        events[MERGE] += 1


@njit(cache=True)
def _best_candidate(
    counts_r: Any, cond_r: Any, first_kind: int, granules: int
) -> tuple[int, float]:
    """The valid expansion (first_kind = WIDEN_LO) or shrink (NARROW_LO) with the largest
    IG(candidate, rule) (Eq. 8) and that IG; (−1, −inf) if none is valid. Ties go to the lower
    candidate index."""
    log_sr = math.log2(sr_kernel(counts_r[0, PM], counts_r[0, NM]))
    best = -1
    best_ig = -np.inf
    for d in range(cond_r.shape[1]):
        lo, hi = cond_r[0, d], cond_r[1, d]
        for kind in range(first_kind, first_kind + 2):
            if kind == WIDEN_LO:
                valid = lo > 0
            elif kind == WIDEN_HI:
                valid = hi < granules - 1
            else:
                valid = hi > lo
            if not valid:
                continue
            c = KINDS * d + kind
            ig = math.log2(sr_kernel(counts_r[1 + c, PM], counts_r[1 + c, NM])) - log_sr
            if best < 0 or ig > best_ig:
                best = c
                best_ig = ig
    return best, best_ig


@njit(cache=True)
def _apply_candidate(cond_r: Any, c: int) -> None:
    """Replace the condition by candidate c."""
    d = c // KINDS
    kind = c % KINDS
    if kind == WIDEN_LO:
        cond_r[0, d] -= 1
    elif kind == WIDEN_HI:
        cond_r[1, d] += 1
    elif kind == NARROW_LO:
        cond_r[0, d] += 1
    else:
        cond_r[1, d] -= 1


@njit(cache=True)
def _learn_one(
    cond: Any,
    meta: Any,
    counts: Any,
    match_all: Any,
    trial: Any,
    events: Any,
    dirty: Any,
    g: Any,
    a: int,
    success: bool,
    positive: bool,
    t: int,
    granules: int,
    keep: float,
    t_expand: float,
    t_shrink: float,
) -> None:
    """One trial's learning step for the decision (cell g, behaviour a) (spec §7.3 steps 1–6):
    `success` decides extraction, `positive` whether a match counts in PM or NM (the same
    criterion in the paper's ALEC; CLARION's two criteria, footnote 2, may differ)."""
    R = meta.shape[0]
    D = g.shape[0]
    col = PM if positive else NM
    trial[CLOCK] = t

    # 1. Decay: "decreased by 0.001 of their value in every trigger step" (paper §4.2.1).
    for b in range(match_all.shape[0]):
        match_all[b, PM] *= keep
        match_all[b, NM] *= keep
    for r in range(R):
        if meta[r, BEH] != EMPTY:
            for c in range(counts.shape[1]):
                counts[r, c, PM] *= keep
                counts[r, c, NM] *= keep

    # 2. Update the match-all rule, the matching rules of behaviour a and every candidate of a
    #    rule of behaviour a that contains g; stamp the LRU clock of every rule containing g.
    # Counts are "incremented by one in the appropriate trigger steps" (paper §4.2.1).
    match_all[a, col] += 1.0
    covered = False
    for r in range(R):
        beh = meta[r, BEH]
        if beh == EMPTY:
            continue
        # Count the dimensions where g lies outside the interval: a candidate differs from its
        # rule in one dimension only, so with two or more outside none of them contains g.
        n_out = 0
        d_out = 0
        for d in range(D):
            if g[d] < cond[r, 0, d] or g[d] > cond[r, 1, d]:
                n_out += 1
                d_out = d
                if n_out > 1:
                    break
        if n_out == 0:
            meta[r, LAST] = t
        if beh != a or n_out > 1:
            continue
        if n_out == 0:
            covered = True
            counts[r, 0, col] += 1.0
            for d in range(D):
                lo, hi = cond[r, 0, d], cond[r, 1, d]
                base = 1 + KINDS * d
                # Widenings contain everything the rule contains.
                if lo > 0:
                    counts[r, base + WIDEN_LO, col] += 1.0
                if hi < granules - 1:
                    counts[r, base + WIDEN_HI, col] += 1.0
                if hi > lo:
                    if g[d] >= lo + 1:
                        counts[r, base + NARROW_LO, col] += 1.0
                    if g[d] <= hi - 1:
                        counts[r, base + NARROW_HI, col] += 1.0
        else:
            # g is just outside in d_out: only the widening towards it can contain g.
            base = 1 + KINDS * d_out
            if g[d_out] == cond[r, 0, d_out] - 1:
                counts[r, base + WIDEN_LO, col] += 1.0
            elif g[d_out] == cond[r, 1, d_out] + 1:
                counts[r, base + WIDEN_HI, col] += 1.0

    dirty[:] = False
    if success and not covered:
        # 3. Extraction of the single-cell rule (cell(x), a), PM = NM = 0 (spec §7.3 step 3).
        slot = -1
        for r in range(R):
            if meta[r, BEH] == EMPTY:
                slot = r
                break
        if slot < 0:
            # "the creation of a new rule requires the elimination of the rule that has not
            # been used for the longest time" (paper §4.2.1).
            slot = _lru_victim(meta)
            _clear_slot(cond, meta, counts, slot)
            events[LRU_DELETE] += 1
        for d in range(D):
            cond[slot, 0, d] = g[d]
            cond[slot, 1, d] = g[d]
        meta[slot, BEH] = a
        meta[slot, ID] = trial[NEXT_ID]
        meta[slot, CREATED] = t
        meta[slot, LAST] = t
        trial[NEXT_ID] += 1
        dirty[slot] = True
        events[EXTRACT] += 1
    elif covered:
        # 4. Refinement of every matching rule of behaviour a (none was just created: extraction
        #    only happens when no rule of a covers g).
        log_sr_all = math.log2(sr_kernel(match_all[a, PM], match_all[a, NM]))
        for r in range(R):
            if meta[r, BEH] != a or not _contains(cond[r], g):
                continue
            ig_all = math.log2(sr_kernel(counts[r, 0, PM], counts[r, 0, NM])) - log_sr_all
            if ig_all > t_expand:
                c, ig = _best_candidate(counts[r], cond[r], WIDEN_LO, granules)
                if c >= 0 and ig >= 0.0:
                    # Eq. 6: IG(R, all) > T_expand ∧ IG(R_expand, R) ≥ 0.
                    _apply_candidate(cond[r], c)
                    counts[r] = 0.0
                    dirty[r] = True
                    events[EXPAND] += 1
                    continue
            if ig_all < t_shrink:
                c, ig = _best_candidate(counts[r], cond[r], NARROW_LO, granules)
                if c >= 0 and ig > 0.0:
                    # Eq. 7: IG(R, all) < T_shrink ∧ IG(R_shrink, R) > 0.
                    _apply_candidate(cond[r], c)
                    counts[r] = 0.0
                    dirty[r] = True
                    events[SHRINK] += 1
                else:
                    # "shrunk if this results in an improvement or otherwise is deleted"; a
                    # single cell has no shrink and is deleted (paper §4.2.1).
                    _clear_slot(cond, meta, counts, r)
                    events[DELETE] += 1

    # 5.–6. Merge (statistics of a changed rule were reset where it changed).
    _merge(cond, meta, counts, events, dirty)


@njit(cache=True)
def _learn_batch(
    cond: Any,
    meta: Any,
    counts: Any,
    match_all: Any,
    trial: Any,
    events: Any,
    dirty: Any,
    g: Any,
    idx: Any,
    x: Any,
    a: Any,
    success: Any,
    positive: Any,
    t: int,
    granules: int,
    keep: float,
    t_expand: float,
    t_shrink: float,
) -> None:
    """`_learn_one` for each trial idx[k]; the scratch arrays are rewritten for every trial."""
    for k in range(idx.shape[0]):
        i = idx[k]
        _granules(x[k], granules, g)
        _learn_one(
            cond[i],
            meta[i],
            counts[i],
            match_all[i],
            trial[i],
            events[i],
            dirty,
            g,
            a[k],
            success[k],
            positive[k],
            t,
            granules,
            keep,
            t_expand,
            t_shrink,
        )


@njit(cache=True)
def _bonus_batch(
    cond: Any,
    meta: Any,
    trial: Any,
    g: Any,
    idx: Any,
    x: Any,
    bonus: Any,
    t: int,
    granules: int,
    rule_bonus: float,
) -> None:
    """Add `rule_bonus` once per behaviour suggested by a rule containing x (paper §4.2.1, D21)
    and stamp those rules' LRU clock. t < 0 means each trial's own clock."""
    R = meta.shape[1]
    for k in range(idx.shape[0]):
        i = idx[k]
        tt = t if t >= 0 else trial[i, CLOCK]
        trial[i, CLOCK] = tt
        _granules(x[k], granules, g)
        suggested = 0
        for r in range(R):
            beh = meta[i, r, BEH]
            if beh != EMPTY and _contains(cond[i, r], g):
                meta[i, r, LAST] = tt
                suggested |= 1 << beh
        for b in range(bonus.shape[1]):
            if suggested & (1 << b):
                bonus[k, b] += rule_bonus
