"""The ALEC rule system (paper §4.2, spec §7): equations, hand-driven scenarios, properties, the
numba kernels against the scalar reference, batch invariance and checkpoints."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.cognitive import STATE_KEYS, RuleBank
from agent.reference.rules import ScalarRule, ScalarRuleSystem
from agent.rule_kernels import (
    BEH,
    CREATED,
    EMPTY,
    EVENTS,
    ID,
    LAST,
    NM,
    PM,
    _merge,
    granule,
    information_gain,
    success_rate,
    success_v1,
)
from agent.spec import BEHAVIOURS, INPUTS, CognitiveSpec

PROPERTY = settings(max_examples=25, deadline=None)
ONE = np.array([0], dtype=np.int64)
FROZEN = {"t_expand": 1e9, "t_shrink": -1e9}
"""Thresholds under which no rule is ever refined (only statistics move)."""


# --- helpers -----------------------------------------------------------------------------------


def state_x(cell: tuple[int, ...] | list[int] | np.ndarray, granules: int = 5) -> np.ndarray:
    """An input vector in the middle of the given cell."""
    return (np.asarray(cell, dtype=np.float64) + 0.5) / granules


def learn(bank: RuleBank, cell: tuple[int, ...], a: int, success: bool, t: int) -> None:
    """One learn call for trial 0."""
    bank.learn(ONE, state_x(cell)[None], np.array([a]), np.array([success]), t)


def canon(state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A state without slot positions, rules in id order (comparable with the reference)."""
    order = np.argsort(state["meta"][:, ID], kind="stable")
    return {
        key: state[key][order] if key in ("cond", "meta", "counts") else state[key]
        for key in STATE_KEYS
        if key != "slots"
    }


def assert_same_state(a: dict[str, np.ndarray], b: dict[str, np.ndarray], where: str) -> None:
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=f"{key} differs {where}")


def trial_arrays(bank: RuleBank, i: int) -> dict[str, np.ndarray]:
    """Every raw array of trial i."""
    return {
        "cond": bank.cond[i],
        "meta": bank.meta[i],
        "counts": bank.counts[i],
        "match_all": bank.match_all[i],
        "trial": bank.trial[i],
        "events": bank.events[i],
    }


def decisions(
    seed: int, n: int, n_inputs: int = 6, n_behaviours: int = 3, granules: int = 5
) -> Iterator[tuple[np.ndarray, int, bool]]:
    """A random stream of (x, a, success) that revisits a few regions of the state space, where
    some behaviours succeed often and most rarely, so that every rule operation happens."""
    rng = np.random.default_rng(seed)
    protos = rng.integers(0, granules, size=(8, n_inputs))
    p_success = rng.random((8, n_behaviours)) ** 4
    for _ in range(n):
        j = rng.integers(len(protos))
        cell = protos[j].copy()
        moved = rng.random(n_inputs) < 0.3
        cell[moved] = np.clip(cell[moved] + rng.integers(-1, 2, moved.sum()), 0, granules - 1)
        x = (cell + rng.random(n_inputs)) / granules
        a = int(rng.integers(n_behaviours))
        yield x, a, bool(rng.random() < p_success[j, a])


def seeded_bank(spec: CognitiveSpec, seed: int, n: int) -> RuleBank:
    """A one-trial bank after n random decisions."""
    bank = RuleBank(1, spec)
    for t, (x, a, s) in enumerate(decisions(seed, n), start=1):
        bank.learn(ONE, x[None], np.array([a]), np.array([s]), 10 * t)
    return bank


# --- the equations -----------------------------------------------------------------------------

counts_st = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)


@given(counts_st, counts_st)
def test_success_rate_stays_in_the_open_unit_interval(pm: float, nm: float) -> None:
    assert 0.0 < success_rate(pm, nm) < 1.0


def test_success_rate_is_eq_9() -> None:
    assert success_rate(0.0, 0.0) == 0.5
    assert success_rate(3.0, 1.0) == 4.0 / 6.0


@given(counts_st, counts_st, counts_st, counts_st)
def test_information_gain_is_antisymmetric(a: float, b: float, c: float, d: float) -> None:
    assert information_gain(a, b, c, d) == -information_gain(c, d, a, b)
    assert information_gain(a, b, a, b) == 0.0


def test_information_gain_is_eq_8() -> None:
    assert information_gain(1.0, 0.0, 0.0, 1.0) == pytest.approx(
        math.log2(2 / 3) - math.log2(1 / 3)
    )


def test_success_v1_is_eq_5() -> None:
    np.testing.assert_array_equal(success_v1([0.1, 0.2, 0.3], 0.2), [False, False, True])


@pytest.mark.parametrize(
    ("x", "cell"), [(0.0, 0), (0.1999, 0), (0.2, 1), (0.6, 3), (0.8, 4), (1.0, 4), (-0.1, 0)]
)
def test_granules_are_half_open_with_the_last_closed(x: float, cell: int) -> None:
    assert granule(x, 5) == cell


@PROPERTY
@given(
    outcomes=st.lists(st.booleans(), min_size=1, max_size=30),
    decay=st.sampled_from([0.05, 0.3, 0.6]),
)
def test_success_rate_tends_to_half_without_matches(outcomes: list[bool], decay: float) -> None:
    bank = RuleBank(1, CognitiveSpec(decay=decay, **FROZEN))
    cell = (1, 2, 3, 4, 0, 1)
    learn(bank, cell, 1, True, 1)
    for t, s in enumerate(outcomes, start=2):
        learn(bank, cell, 1, s, t)
    pm, nm = bank.get_state(0)["counts"][0, 0]
    keep = 1.0 - decay
    gaps = []
    for t in range(100, 160):
        sr = bank.rules(0)[0]["sr"]
        assert 0.0 < sr < 1.0
        gaps.append(abs(sr - 0.5))
        learn(bank, (4, 4, 4, 4, 4, 4), 2, False, t)  # decays the rule without matching it
    # |SR − 1/2| = |PM − NM| / (2 (PM + NM + 2)) shrinks with every decay and is at most
    # (1 − decay)^n · |PM − NM| / 4 after n of them
    assert all(later <= earlier + 1e-15 for earlier, later in itertools.pairwise(gaps))
    assert all(gap <= keep**n * abs(pm - nm) / 4 + 1e-15 for n, gap in enumerate(gaps))
    assert gaps[-1] < 0.03 * max(gaps[0], 1e-9) or decay < 0.1


# --- hand-built scenarios (Eq. 5–9 step by step) -----------------------------------------------

X0 = (2, 2, 2, 2, 2, 2)
X1 = (3, 2, 2, 2, 2, 2)  # X0's neighbour above in energy
FAR = (4, 0, 4, 0, 4, 0)


def test_extraction_creates_a_single_cell_rule_without_counting_its_success() -> None:
    spec = CognitiveSpec()
    bank = RuleBank(1, spec)
    learn(bank, X0, 1, True, 10)
    (rule,) = bank.rules(0, state_x(X0))
    assert rule["condition"] == {key: [0.4, 0.6] for key in INPUTS}
    assert rule["behaviour"] == "seek_light"
    assert (rule["pm"], rule["nm"], rule["sr"]) == (0.0, 0.0, 0.5)
    assert (rule["id"], rule["age"], rule["last_use"], rule["matches"]) == (0, 0, 10, True)
    assert bank.match_all[0, 1].tolist() == [1.0, 0.0]
    assert bank.match_all[0, 0].tolist() == [0.0, 0.0]
    bonus = np.zeros((1, 3))
    bank.add_bonus(ONE, state_x(X0)[None], bonus, t=15)
    assert bonus.tolist() == [[0.0, spec.rule_bonus, 0.0]]
    assert bank.rules(0)[0]["last_use"] == 15
    assert bank.rules(0)[0]["matches"] is False
    # no extraction from a failure, nor when a rule of the behaviour already covers x
    learn(bank, FAR, 1, False, 20)
    learn(bank, FAR, 0, False, 30)
    assert bank.n_rules(0) == 1


def test_a_new_rule_that_fails_at_its_first_rematch_is_deleted() -> None:
    """With the default decay: SR = 1/3 against SR_all ≈ 1/2 gives IG < T_shrink (Eq. 7), and a
    single cell cannot shrink."""
    spec = CognitiveSpec()
    bank = RuleBank(1, spec)
    learn(bank, X0, 1, True, 10)
    learn(bank, X0, 1, False, 20)
    keep = 1 - spec.decay
    pm_all, nm_all = 1.0 * keep, 1.0
    assert bank.match_all[0, 1].tolist() == [pm_all, nm_all]
    ig = math.log2(success_rate(0.0, 1.0)) - math.log2((pm_all + 1) / (pm_all + nm_all + 2))
    assert ig == pytest.approx(-0.5845, abs=1e-3)
    assert ig < spec.t_shrink
    assert bank.n_rules(0) == 0
    assert bank.events[0].tolist() == [1, 0, 0, 0, 1, 0]


@pytest.mark.parametrize(("n_fail", "survives"), [(7, False), (9, True)])
def test_failing_single_cell_is_deleted_iff_sr_all_above_one_sixth(
    n_fail: int, survives: bool
) -> None:
    """Spec §7.3 implication: after a failed re-match SR = 1/3, so IG(R, all) < 1 iff SR_all >
    1/6. With decay 0, n failures elsewhere give SR_all = 2 / (n + 4)."""
    bank = RuleBank(1, CognitiveSpec(decay=0.0))
    for t in range(n_fail):
        learn(bank, FAR, 1, False, t)
    learn(bank, X0, 1, True, 100)
    learn(bank, X0, 1, False, 110)
    sr_all = 2 / (n_fail + 4)
    assert success_rate(*bank.match_all[0, 1]) == pytest.approx(sr_all)
    assert (sr_all > 1 / 6) is not survives
    assert (bank.n_rules(0) == 1) is survives


@pytest.mark.parametrize(("n_fail", "survives"), [(4, False), (6, True)])
def test_succeeding_single_cell_is_deleted_iff_sr_all_above_one_third(
    n_fail: int, survives: bool
) -> None:
    """After a successful re-match SR = 2/3, so IG(R, all) < 1 iff SR_all > 1/3; here SR_all =
    3 / (n + 4)."""
    bank = RuleBank(1, CognitiveSpec(decay=0.0))
    for t in range(n_fail):
        learn(bank, FAR, 1, False, t)
    learn(bank, X0, 1, True, 100)
    learn(bank, X0, 1, True, 110)
    sr_all = 3 / (n_fail + 4)
    assert (sr_all > 1 / 3) is not survives
    assert (bank.n_rules(0) == 1) is survives
    if survives:
        assert bank.rules(0)[0]["pm"] == 1.0


@pytest.mark.parametrize("t_expand", [2.0, 3.0])
def test_expansion_takes_the_best_valid_one_step_widening(t_expand: float) -> None:
    """Eq. 6 by hand, decay 0. The rule sits at energy 0 (no lower widening) and welfare 4 (no
    upper widening); a failure next to it in energy spoils that widening, so the best is the first
    remaining one: welfare widened downwards."""
    x = (0, 4, 2, 2, 2, 2)
    bank = RuleBank(1, CognitiveSpec(decay=0.0, t_expand=t_expand))
    for t in range(30):
        learn(bank, FAR, 1, False, t)
    learn(bank, x, 1, True, 100)  # extraction
    learn(bank, (1, 4, 2, 2, 2, 2), 1, False, 110)  # only the energy widening contains it
    counts = bank.get_state(0)["counts"][0]
    assert counts[1 + 1].tolist() == [0.0, 1.0]  # candidate 1 = energy widened upwards
    assert counts[0].tolist() == [0.0, 0.0]
    learn(bank, x, 1, True, 120)
    ig_all = math.log2(success_rate(1, 0)) - math.log2(success_rate(2, 31))
    assert ig_all == pytest.approx(math.log2(70 / 9))
    (rule,) = bank.rules(0)
    if ig_all > t_expand:  # 2.96 > 2 expands; 2.96 < 3 leaves the rule alone
        assert information_gain(1, 0, 1, 0) >= 0  # IG(welfare widening, R)
        assert information_gain(1, 1, 1, 0) < 0  # IG(energy widening, R)
        expected = {key: [0.4, 0.6] for key in INPUTS} | {
            "energy": [0.0, 0.2],
            "welfare": [0.6, 1.0],
        }
        assert rule["condition"] == expected
        assert not bank.get_state(0)["counts"].any()  # reset on change, candidates too
        assert bank.events[0, EVENTS.index("expansions")] == 1
    else:
        assert rule["condition"]["welfare"] == [0.8, 1.0]
        assert (rule["pm"], rule["nm"]) == (1.0, 0.0)


def test_adjacent_cells_merge_then_shrink_then_delete() -> None:
    """Merge, Eq. 7 shrink and Eq. 7 delete by hand, decay 0."""
    bank = RuleBank(1, CognitiveSpec(decay=0.0))
    learn(bank, X0, 1, True, 10)
    learn(bank, X1, 1, True, 20)  # second cell, adjacent in energy: merged into rule 0
    (rule,) = bank.rules(0)
    assert rule["id"] == 0
    assert rule["condition"]["energy"] == [0.4, 0.8]
    assert rule["last_use"] == 20
    assert not bank.get_state(0)["counts"].any()
    assert bank.events[0].tolist() == [2, 0, 0, 0, 0, 1]

    # A failure at X0: SR = 1/3 vs SR_all = 3/5. Narrowing the lower end ([3, 3]) has no data
    # (SR 1/2), narrowing the upper end ([2, 2]) contains X0 (SR 1/3): shrink to energy [3, 3].
    learn(bank, X0, 1, False, 30)
    ig_all = math.log2(1 / 3) - math.log2(3 / 5)
    assert ig_all < 1.0
    assert information_gain(0, 0, 0, 1) > 0 > information_gain(0, 1, 0, 1) - 1e-12
    (rule,) = bank.rules(0)
    assert rule["condition"]["energy"] == [0.6, 0.8]
    assert (rule["pm"], rule["nm"]) == (0.0, 0.0)
    assert bank.events[0, EVENTS.index("shrinks")] == 1

    # Rebuild the two-cell rule, then succeed at X0: SR = 2/3 vs SR_all = 5/7 (IG < 1); the best
    # shrink ([2, 2], SR 2/3) does not improve (IG = 0, Eq. 7 needs > 0): the rule is deleted.
    learn(bank, X0, 1, True, 40)  # extraction at X0, merged with [3, 3] back into [2, 3]
    assert bank.rules(0)[0]["condition"]["energy"] == [0.4, 0.8]
    pm_all, nm_all = bank.match_all[0, 1]
    assert (pm_all, nm_all) == (3.0, 1.0)
    learn(bank, X0, 1, True, 50)
    assert math.log2(2 / 3) - math.log2(success_rate(4.0, 1.0)) < 1.0
    assert bank.n_rules(0) == 0
    assert bank.events[0, EVENTS.index("deletions")] == 1


def test_the_least_recently_used_rule_goes_when_full() -> None:
    bank = RuleBank(1, CognitiveSpec(max_rules=2, **FROZEN))
    learn(bank, (0, 0, 0, 0, 0, 0), 1, True, 10)  # rule 0
    learn(bank, (4, 4, 4, 4, 4, 4), 0, True, 20)  # rule 1
    bank.add_bonus(ONE, state_x((0, 0, 0, 0, 0, 0))[None], np.zeros((1, 3)), t=30)
    learn(bank, (2, 2, 2, 2, 2, 2), 2, True, 40)  # full: rule 1 (last used at 20) goes
    assert [r["id"] for r in bank.rules(0)] == [0, 2]
    assert bank.events[0, EVENTS.index("lru_deletions")] == 1
    learn(bank, (0, 0, 0, 0, 0, 0), 2, False, 50)  # stamps rule 0 (any behaviour) at 50
    learn(bank, (2, 4, 2, 2, 2, 2), 1, True, 60)  # now rule 2 (used at 40) goes
    assert [r["id"] for r in bank.rules(0)] == [0, 3]


def test_learning_off_changes_nothing() -> None:
    bank = RuleBank(1, CognitiveSpec(learning=False))
    learn(bank, X0, 1, True, 10)
    assert bank.n_rules(0) == 0
    assert not bank.match_all.any()


# --- properties over random decision streams ---------------------------------------------------


@PROPERTY
@given(
    seed=st.integers(0, 2**32 - 1),
    max_rules=st.integers(1, 12),
    decay=st.sampled_from([0.0, 0.001, 0.05]),
    granules=st.integers(2, 7),
    thresholds=st.sampled_from([(2.0, 1.0), (0.5, 0.2), (1.0, -0.5)]),
)
def test_rule_invariants_hold_on_random_streams(
    seed: int, max_rules: int, decay: float, granules: int, thresholds: tuple[float, float]
) -> None:
    spec = CognitiveSpec(
        max_rules=max_rules,
        decay=decay,
        granules=granules,
        t_expand=thresholds[0],
        t_shrink=thresholds[1],
    )
    bank = RuleBank(1, spec)
    before = bank.get_state(0)
    for t, (x, a, s) in enumerate(decisions(seed, 150, granules=granules), start=1):
        bank.learn(ONE, x[None], np.array([a]), np.array([s]), t)
        after = bank.get_state(0)
        lo, hi = after["cond"][:, 0], after["cond"][:, 1]
        assert ((lo >= 0) & (lo <= hi) & (hi <= granules - 1)).all()  # on the grid
        assert len(after["slots"]) <= max_rules
        old = {int(m[ID]): j for j, m in enumerate(before["meta"])}
        for j, m in enumerate(after["meta"]):
            k = old.get(int(m[ID]))
            if k is None or not np.array_equal(before["cond"][k], after["cond"][j]):
                # created, expanded, shrunk or merged: its statistics start from zero
                assert not after["counts"][j].any()
        # spec §7.3 implication: IG(R, all) < −log2 SR_all since SR(R) < 1, so nothing expands
        # while SR_all ≥ 2^−T_expand (0.25 for the paper's T_expand = 2)
        if success_rate(*after["match_all"][a]) >= 2.0**-spec.t_expand:
            expansions = EVENTS.index("expansions")
            assert after["events"][expansions] == before["events"][expansions]
        before = after


def cells_covered(rules: list[ScalarRule], behaviour: int, granules: int, n_inputs: int) -> set:
    """The cells covered by the rules of one behaviour."""
    grid = np.stack(np.meshgrid(*[range(granules)] * n_inputs, indexing="ij"), -1)
    grid = grid.reshape(-1, n_inputs)
    covered: set = set()
    for r in rules:
        if r.behaviour == behaviour:
            inside = ((grid >= r.lo) & (grid <= r.hi)).all(1)
            covered |= {tuple(c) for c in grid[inside]}
    return covered


@PROPERTY
@given(
    st.lists(
        st.tuples(
            st.integers(0, 1),
            st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2)), min_size=3, max_size=3),
        ),
        min_size=1,
        max_size=10,
    )
)
def test_merging_never_loses_coverage(raw: list[tuple[int, list[tuple[int, int]]]]) -> None:
    """Both merge implementations keep exactly the covered cells of each behaviour, leave no
    mergeable pair and agree with each other."""
    spec = CognitiveSpec(granules=3)
    ref = ScalarRuleSystem(spec, n_behaviours=2, n_inputs=3)
    for b, intervals in raw:
        rule = ref.new_rule([min(iv) for iv in intervals], b, t=0)
        rule.hi = [max(iv) for iv in intervals]
        rule.pm = 1.0
        ref.rules.append(rule)
    covered = [cells_covered(ref.rules, b, 3, 3) for b in range(2)]
    state = ref.get_state()
    cond, meta, counts = state["cond"].copy(), state["meta"].copy(), state["counts"].copy()
    events = np.zeros(len(EVENTS), dtype=np.int64)
    _merge(cond, meta, counts, events, np.ones(len(meta), dtype=np.bool_))
    ref.merge()
    assert [cells_covered(ref.rules, b, 3, 3) for b in range(2)] == covered
    assert all(
        ref.merge_kind(p, q) == 0
        for j, p in enumerate(ref.rules)
        for q in ref.rules[j + 1 :]
        if p.behaviour == q.behaviour
    )
    alive = meta[:, BEH] != EMPTY
    merged = {
        "cond": cond[alive],
        "meta": meta[alive],
        "counts": counts[alive],
        "match_all": state["match_all"],
        "trial": state["trial"],
        "events": events,
    }
    ref_state = ref.get_state()
    ref_state["events"] = events  # the reference counts merges in its own dict
    assert_same_state(canon(merged | {"slots": np.zeros(0)}), ref_state, "after merging")
    assert events[EVENTS.index("merges")] == ref.events["merges"]


# --- the numba kernels against the reference ---------------------------------------------------

REFERENCE_CASES = {
    "default": (CognitiveSpec(), 3, 6),
    "lru": (CognitiveSpec(max_rules=5), 3, 6),
    "fast-decay": (CognitiveSpec(decay=0.05, max_rules=30), 3, 6),
    "low-thresholds": (CognitiveSpec(t_expand=0.6, t_shrink=0.3, max_rules=8), 3, 6),
    "small": (CognitiveSpec(granules=3, max_rules=4, t_expand=1.0, t_shrink=0.5), 2, 3),
}


@pytest.mark.parametrize("case", REFERENCE_CASES)
def test_kernels_match_the_scalar_reference(case: str) -> None:
    spec, n_behaviours, n_inputs = REFERENCE_CASES[case]
    totals = dict.fromkeys(EVENTS, 0)
    for seed in range(3):
        bank = RuleBank(2, spec, n_behaviours=n_behaviours, n_inputs=n_inputs)
        ref = ScalarRuleSystem(spec, n_behaviours=n_behaviours, n_inputs=n_inputs)
        trial = np.array([1])
        stream = decisions(seed, 300, n_inputs, n_behaviours, spec.granules)
        for t, (x, a, s) in enumerate(stream, start=1):
            bank.learn(trial, x[None], np.array([a]), np.array([s]), 7 * t)
            ref.learn(x, a, s, 7 * t)
            bonus = np.zeros((1, n_behaviours))
            bank.add_bonus(trial, x[None], bonus)
            assert bonus[0].tolist() == ref.add_bonus(x), f"bonus at step {t}"
            assert_same_state(canon(bank.get_state(1)), ref.get_state(), f"at step {t}")
        assert bank.n_rules(0) == 0
        for e in EVENTS:
            totals[e] += ref.events[e]
    assert totals["extractions"] > 0
    assert totals["deletions"] + totals["shrinks"] > 0
    if case in ("lru", "small", "low-thresholds"):
        assert totals["lru_deletions"] > 0
    if case in ("low-thresholds", "small"):
        assert min(totals.values()) > 0, totals  # every operation was exercised


def test_two_criteria_kernels_match_the_reference() -> None:
    """CLARION's two criteria (footnote 2): extraction by one, PM/NM by an independent other."""
    spec = CognitiveSpec(version="I", t_modify=0.0, t_expand=0.6, t_shrink=0.3, max_rules=8)
    bank, ref = RuleBank(1, spec), ScalarRuleSystem(spec)
    rng = np.random.default_rng(5)
    for t, (x, a, s) in enumerate(decisions(11, 400), start=1):
        positive = bool(rng.random() < 0.5)
        bank.learn(ONE, x[None], np.array([a]), np.array([s]), 7 * t, np.array([positive]))
        ref.learn(x, a, s, 7 * t, positive)
        assert_same_state(canon(bank.get_state(0)), ref.get_state(), f"at step {t}")
    assert ref.events["extractions"] > 0


def test_the_second_criterion_counts_matches_and_the_first_extracts() -> None:
    spec = CognitiveSpec(version="I", t_modify=0.0, **FROZEN)
    bank = RuleBank(1, spec)
    cell, x = (1, 2, 3, 4, 0, 1), state_x((1, 2, 3, 4, 0, 1))[None]
    # A failure by the first criterion extracts nothing, even when the second calls it positive.
    bank.learn(ONE, x, np.array([2]), np.array([False]), 1, np.array([True]))
    assert bank.n_rules(0) == 0 and bank.match_all[0, 2, PM] == 1.0
    learn(bank, cell, 2, True, 2)  # extracted by the first criterion
    assert bank.n_rules(0) == 1
    # The rule's counts follow the second criterion only.
    bank.learn(ONE, x, np.array([2]), np.array([True]), 3, np.array([False]))
    bank.learn(ONE, x, np.array([2]), np.array([False]), 4, np.array([True]))
    slot = int(np.flatnonzero(bank.meta[0, :, BEH] == 2)[0])
    keep = 1.0 - spec.decay
    assert bank.counts[0, slot, 0, PM] == pytest.approx(1.0)
    assert bank.counts[0, slot, 0, NM] == pytest.approx(keep)


def test_a_second_criterion_needs_version_one() -> None:
    with pytest.raises(ValueError, match="t_modify"):
        CognitiveSpec(version="II", t_modify=0.0)


# --- batch invariance and checkpoints ----------------------------------------------------------


def test_a_trial_is_independent_of_the_batch() -> None:
    """Trial 3 alone vs trial 3 among 10 trials whose calls interleave with its own."""
    spec = CognitiveSpec(max_rules=6)
    rng = np.random.default_rng(0)
    alone, batch = RuleBank(10, spec), RuleBank(10, spec)
    streams = [decisions(100 + i, 400) for i in range(10)]
    for t in range(1, 400):
        triggering = rng.random(10) < 0.5
        idx = rng.permutation(np.flatnonzero(triggering)).astype(np.int64)
        if len(idx) == 0:
            continue
        data = [next(streams[i]) for i in idx]
        x = np.stack([d[0] for d in data])
        a = np.array([d[1] for d in data])
        s = np.array([d[2] for d in data])
        batch.learn(idx, x, a, s, t)
        bonus = np.zeros((len(idx), 3))
        batch.add_bonus(idx, x, bonus)
        if triggering[3]:
            k = int(np.flatnonzero(idx == 3)[0])
            alone.learn(ONE + 3, x[k : k + 1], a[k : k + 1], s[k : k + 1], t)
            own = np.zeros((1, 3))
            alone.add_bonus(ONE + 3, x[k : k + 1], own)
            assert own[0].tolist() == bonus[k].tolist()
    assert batch.n_rules(3) > 0
    assert batch.n_rules_all().tolist() == [batch.n_rules(i) for i in range(10)]
    for key, value in trial_arrays(alone, 3).items():
        np.testing.assert_array_equal(value, trial_arrays(batch, 3)[key], err_msg=key)
    assert not any(trial_arrays(alone, 4)[key].any() for key in ("cond", "counts", "match_all"))


def test_state_round_trip_is_exact_and_resumes_identically() -> None:
    spec = CognitiveSpec(max_rules=8)
    original, restored = RuleBank(10, spec), RuleBank(10, spec)
    idx = np.array([3])
    stream = decisions(7, 600)
    for t in range(1, 300):
        x, a, s = next(stream)
        original.learn(idx, x[None], np.array([a]), np.array([s]), t)
    state = original.get_state(3)
    assert len(state["slots"]) == original.n_rules(3) > 0
    restored.set_state(3, {k: v.copy() for k, v in state.items()})
    for key, value in trial_arrays(original, 3).items():
        np.testing.assert_array_equal(value, trial_arrays(restored, 3)[key], err_msg=key)
    for t in range(300, 600):
        x, a, s = next(stream)
        for bank in (original, restored):
            bank.learn(idx, x[None], np.array([a]), np.array([s]), t)
    for key, value in trial_arrays(original, 3).items():
        np.testing.assert_array_equal(value, trial_arrays(restored, 3)[key], err_msg=key)


def test_set_state_names_a_bad_field() -> None:
    bank = seeded_bank(CognitiveSpec(), 1, 50)
    state = bank.get_state(0)
    state["match_all"] = np.zeros((2, 2))
    with pytest.raises(ValueError, match="match_all"):
        RuleBank(1, CognitiveSpec()).set_state(0, state)


def test_introspection_is_json_ready() -> None:
    bank = seeded_bank(CognitiveSpec(decay=0.05), 3, 200)
    rules = bank.rules(0, np.full(6, 0.5), t=5000)
    assert rules
    for rule in rules:
        assert set(rule) == {
            "id",
            "condition",
            "behaviour",
            "pm",
            "nm",
            "sr",
            "age",
            "last_use",
            "matches",
        }
        assert list(rule["condition"]) == list(INPUTS)
        assert all(0 <= lo < hi <= 1 for lo, hi in rule["condition"].values())
        assert rule["behaviour"] in BEHAVIOURS
        assert rule["sr"] == success_rate(rule["pm"], rule["nm"])
        assert rule["age"] >= 0
    state = bank.get_state(0)
    assert [r["age"] for r in rules] == (5000 - canon(state)["meta"][:, CREATED]).tolist()
    assert max(r["last_use"] for r in rules) <= state["meta"][:, LAST].max()
    assert [r["pm"] for r in rules] == [float(p) for p in canon(state)["counts"][:, 0, PM]]
    assert [r["nm"] for r in rules] == [float(p) for p in canon(state)["counts"][:, 0, NM]]
