"""Tests of lab.stats: CIs, table summaries, RANOVA, the two-way ANOVA and the verdict rule."""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps
from statsmodels.formula.api import ols
from statsmodels.stats.anova import anova_lm

from lab.stats import (
    MIN_TRIALS_SAME,
    Z95,
    RanovaResult,
    across_trials,
    across_trials_text,
    curve_stats,
    draw_selections,
    format_p,
    ranova,
    summary,
    two_way_anova,
    verdict,
)

# --- helpers ------------------------------------------------------------------------------------


def ar1_curves(
    rng: np.random.Generator, trials: int, periods: int, rho: float, offset_sd: float = 0.0
) -> np.ndarray:
    """Serially correlated curves: stationary AR(1) noise plus an optional per-curve offset."""
    y = np.empty((trials, periods))
    y[:, 0] = rng.standard_normal(trials)
    innovation_sd = math.sqrt(1.0 - rho * rho)
    for j in range(1, periods):
        y[:, j] = rho * y[:, j - 1] + innovation_sd * rng.standard_normal(trials)
    return y + offset_sd * rng.standard_normal((trials, 1))


def reference_f(group_a: list[list[float]], group_b: list[list[float]]) -> tuple[float, float]:
    """F_A and F_AB of the two-way layout, straight from the textbook definitions."""
    groups = [group_a, group_b]
    periods = len(group_a[0])
    total = len(group_a) + len(group_b)
    grand = sum(v for g in groups for curve in g for v in curve) / (total * periods)
    group_mean = [sum(v for curve in g for v in curve) / (len(g) * periods) for g in groups]
    period_mean = [sum(curve[j] for g in groups for curve in g) / total for j in range(periods)]
    cell = [[sum(curve[j] for curve in g) / len(g) for j in range(periods)] for g in groups]
    ss_a = 0.0
    ss_ab = 0.0
    ss_e = 0.0
    for i, g in enumerate(groups):
        ss_a += len(g) * periods * (group_mean[i] - grand) ** 2
        for j in range(periods):
            ss_ab += len(g) * (cell[i][j] - group_mean[i] - period_mean[j] + grand) ** 2
            for curve in g:
                ss_e += (curve[j] - cell[i][j]) ** 2
    ms_e = ss_e / ((total - 2) * periods)
    return ss_a / ms_e, ss_ab / (periods - 1) / ms_e


def reference_ranova(
    a: np.ndarray, b: np.ndarray, permutations: int, seed: int, plus_one: bool
) -> tuple[float, float, float, float]:
    """Slow RANOVA: per permutation, relabel the curves and recompute everything with loops.

    The k-th relabelling puts curve i in group A iff ``rng.permutation(n)[i] < n_a``, the stream
    lab.stats documents for `draw_selections`.
    """
    pooled = [list(row) for row in a] + [list(row) for row in b]
    n_a, n = len(a), len(pooled)
    f_a_obs, f_ab_obs = reference_f(pooled[:n_a], pooled[n_a:])
    rng = np.random.default_rng(seed)
    hits_a = hits_ab = 0
    for _ in range(permutations):
        perm = rng.permutation(n)
        group_a = [pooled[i] for i in range(n) if perm[i] < n_a]
        group_b = [pooled[i] for i in range(n) if perm[i] >= n_a]
        f_a, f_ab = reference_f(group_a, group_b)
        hits_a += f_a >= f_a_obs * (1 - 1e-10)
        hits_ab += f_ab >= f_ab_obs * (1 - 1e-10)
    if plus_one:
        return (
            f_a_obs,
            f_ab_obs,
            (1 + hits_a) / (1 + permutations),
            (1 + hits_ab) / (1 + permutations),
        )
    return f_a_obs, f_ab_obs, hits_a / permutations, hits_ab / permutations


# --- confidence intervals and summaries ------------------------------------------------------


def test_curve_stats_normal_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    values = rng.normal(2.0, 3.0, size=(100, 7))
    stats = curve_stats(values)
    sem = values.std(axis=0, ddof=1) / np.sqrt(100)
    assert stats.n == 100
    np.testing.assert_allclose(stats.mean, values.mean(axis=0))
    # 1.96 is z_0.975 rounded [PAPER fn 5]; scipy's exact quantile differs by 2e-5 relative.
    np.testing.assert_allclose(stats.ci95, sps.norm.ppf(0.975) * sem, rtol=3e-5)
    np.testing.assert_allclose(stats.ci95, Z95 * sem, rtol=1e-12)


def test_curve_stats_t_matches_scipy_interval() -> None:
    rng = np.random.default_rng(1)
    values = rng.normal(size=(8, 3))
    stats = curve_stats(values, method="t")
    for j in range(3):
        low, high = sps.t.interval(
            0.95, 7, loc=values[:, j].mean(), scale=sps.sem(values[:, j], ddof=1)
        )
        assert stats.ci95[j] == pytest.approx((high - low) / 2, rel=1e-12)
    # With 8 trials t is visibly wider than z: the option is not a no-op.
    assert np.all(stats.ci95 > curve_stats(values).ci95 * 1.1)


def test_summary_uses_per_trial_means_of_the_last_periods() -> None:
    # Early periods are wild, the last two are each trial's constant level; only those count.
    levels = np.array([1.0, 2.0, 3.0, 6.0])
    values = np.column_stack([np.array([100.0, -50.0, 7.0, 0.0]), levels, levels])
    cell = summary(values, last_periods=2)
    assert cell["n"] == 4
    assert cell["mean"] == pytest.approx(3.0)
    assert cell["ci95"] == pytest.approx(1.96 * levels.std(ddof=1) / 2.0)
    wide = summary(values, last_periods=3)
    assert wide["mean"] != pytest.approx(cell["mean"])


@pytest.mark.parametrize(
    ("values", "match"),
    [
        (np.ones((1, 4)), "at least 2 trials"),
        (np.ones(5), "trials × periods"),
        (np.array([[1.0, np.nan], [2.0, 3.0]]), r"non-finite.*trial 0, period 1"),
        (np.array([[1.0, 2.0], [np.inf, 3.0]]), r"non-finite.*trial 1, period 0"),
        ([["a", "b"], ["c", "d"]], "numeric"),
    ],
)
def test_curve_stats_refuses_bad_input(values: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        curve_stats(values)  # type: ignore[arg-type]


@pytest.mark.parametrize("last", [0, 4])
def test_summary_refuses_bad_last_periods(last: int) -> None:
    with pytest.raises(ValueError, match="last_periods"):
        summary(np.ones((3, 3)), last_periods=last)


# --- two-way ANOVA against statsmodels ----------------------------------------------------------


def statsmodels_anova(a: np.ndarray, b: np.ndarray) -> pd.DataFrame:
    rows = [
        (name, j, v) for name, m in (("A", a), ("B", b)) for curve in m for j, v in enumerate(curve)
    ]
    frame = pd.DataFrame(rows, columns=["ctrl", "period", "y"])
    return anova_lm(ols("y ~ C(ctrl) * C(period)", data=frame).fit(), typ=2)


@pytest.mark.parametrize(("n_a", "n_b", "periods"), [(10, 10, 6), (7, 4, 5), (3, 12, 2)])
def test_two_way_anova_matches_statsmodels(n_a: int, n_b: int, periods: int) -> None:
    rng = np.random.default_rng(n_a * 100 + n_b)
    a = rng.normal(size=(n_a, periods)) + np.linspace(0, 1, periods)
    b = rng.normal(0.4, 1.3, size=(n_b, periods))
    ours = two_way_anova(a, b)
    ref = statsmodels_anova(a, b)
    rows = {
        "C(ctrl)": (ours.ss_controller, ours.df_controller, ours.f_controller, ours.p_controller),
        "C(period)": (ours.ss_period, ours.df_period, ours.f_period, ours.p_period),
        "C(ctrl):C(period)": (
            ours.ss_interaction,
            ours.df_interaction,
            ours.f_interaction,
            ours.p_interaction,
        ),
    }
    for term, (ss, df, f, p) in rows.items():
        assert ss == pytest.approx(ref.loc[term, "sum_sq"], rel=1e-9)
        assert df == ref.loc[term, "df"]
        assert f == pytest.approx(ref.loc[term, "F"], rel=1e-9)
        assert p == pytest.approx(ref.loc[term, "PR(>F)"], rel=1e-7, abs=1e-300)
    assert ours.ss_error == pytest.approx(ref.loc["Residual", "sum_sq"], rel=1e-9)
    assert ours.df_error == ref.loc["Residual", "df"]


# --- RANOVA -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n_a", "n_b", "shift", "plus_one"),
    [(6, 6, 0.3, False), (6, 5, 0.0, True), (4, 7, 0.8, False), (5, 5, 0.0, False)],
)
def test_ranova_matches_slow_reference(n_a: int, n_b: int, shift: float, plus_one: bool) -> None:
    rng = np.random.default_rng(n_a * 10 + n_b)
    a = ar1_curves(rng, n_a, 4, rho=0.6)
    b = ar1_curves(rng, n_b, 4, rho=0.6) + shift + np.array([0.0, 0.1, 0.3, 0.2]) * shift
    k, seed = 300, 1234
    fast = ranova(a, b, permutations=k, seed=seed, p_rule="plus-one" if plus_one else "count")
    f_a, f_ab, p_a, p_ab = reference_ranova(a, b, k, seed, plus_one)
    assert fast.f_controller == pytest.approx(f_a, rel=1e-9)
    assert fast.f_interaction == pytest.approx(f_ab, rel=1e-9)
    assert fast.p_controller == p_a
    assert fast.p_interaction == p_ab
    # Not degenerate: the reference comparison would be hollow if every p were 0 or 1.
    assert 0.0 < p_a < 1.0 or 0.0 < p_ab < 1.0


def test_ranova_does_not_depend_on_chunk_size() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(9, 5)), rng.normal(size=(8, 5))
    results = {ranova(a, b, permutations=1000, seed=7, chunk_size=c) for c in (1, 33, 1000, 4096)}
    assert len(results) == 1


def test_ranova_seed_matters() -> None:
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(9, 5)), rng.normal(size=(8, 5))
    p = {ranova(a, b, permutations=500, seed=s).p_interaction for s in range(5)}
    assert len(p) > 1


def test_draw_selections_keep_group_sizes() -> None:
    sel = draw_selections(np.random.default_rng(0), 3, 10, 50)
    assert sel.shape == (50, 10)
    np.testing.assert_array_equal(sel.sum(axis=1), 3)
    assert len({tuple(row) for row in sel}) > 10


def test_ranova_reports_parametric_p_and_metadata() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(6, 4)), rng.normal(size=(7, 4))
    result = ranova(a, b, permutations=50, seed=11)
    anova = two_way_anova(a, b)
    assert isinstance(result, RanovaResult)
    assert result.f_controller == pytest.approx(anova.f_controller)
    assert result.p_controller_anova == anova.p_controller
    assert result.p_interaction_anova == anova.p_interaction
    assert (result.permutations, result.seed, result.n_a, result.n_b, result.periods) == (
        50,
        11,
        6,
        7,
        4,
    )
    assert result.verdict == verdict(result.p_controller, result.p_interaction, trials=(6, 7))


def null_rejection_rates(
    repetitions: int, seed: int
) -> tuple[float, float, float, float]:  # ranova A, ranova AB, anova A, anova AB
    rng = np.random.default_rng(seed)
    rejected = np.zeros(4)
    for rep in range(repetitions):
        # One process for both groups; curves carry an offset and AR(1) noise (carryover).
        a = ar1_curves(rng, 15, 12, rho=0.8, offset_sd=0.5)
        b = ar1_curves(rng, 15, 12, rho=0.8, offset_sd=0.5)
        r = ranova(a, b, permutations=200, seed=rep)
        rejected += (
            np.array([r.p_controller, r.p_interaction, r.p_controller_anova, r.p_interaction_anova])
            < 0.05
        )
    ra, rab, fa, fab = rejected / repetitions
    return float(ra), float(rab), float(fa), float(fab)


def test_ranova_type_one_error_under_serial_correlation() -> None:
    ranova_a, ranova_ab, anova_a, _ = null_rejection_rates(1000, seed=2024)
    assert 0.03 <= ranova_a <= 0.07
    assert 0.03 <= ranova_ab <= 0.07
    # The reason for RANOVA (spec §10.2): the parametric controller test is far too liberal here.
    assert anova_a > 0.2


def test_ranova_power_against_planted_differences() -> None:
    rng = np.random.default_rng(99)
    ramp = np.linspace(0.0, 1.0, 12)
    hits_a = hits_ab = 0
    repetitions = 40
    for rep in range(repetitions):
        a = ar1_curves(rng, 20, 12, rho=0.5)
        shifted = ar1_curves(rng, 20, 12, rho=0.5) + 1.0
        faster = ar1_curves(rng, 20, 12, rho=0.5) + 2.0 * ramp - 1.0  # same mean, other shape
        hits_a += ranova(a, shifted, permutations=500, seed=rep).p_controller < 0.01
        hits_ab += ranova(a, faster, permutations=500, seed=rep).p_interaction < 0.01
    assert hits_a >= 0.9 * repetitions
    assert hits_ab >= 0.9 * repetitions


def test_clearly_different_controllers_get_verdict_different() -> None:
    rng = np.random.default_rng(8)
    ramp = np.linspace(0.0, 1.0, 10)
    a = ar1_curves(rng, 30, 10, rho=0.5)
    b = ar1_curves(rng, 30, 10, rho=0.5) + 2.0 + 3.0 * ramp
    result = ranova(a, b, permutations=20_000, seed=0)
    assert result.p_controller == 0.0
    assert result.p_interaction == 0.0
    assert result.verdict == "different"
    plus_one = ranova(a, b, permutations=20_000, seed=0, p_rule="plus-one")
    assert plus_one.p_controller == pytest.approx(1 / 20_001)


def test_identical_constant_curves_are_the_same() -> None:
    a = np.tile([0.1, 0.2, 0.3], (MIN_TRIALS_SAME, 1))
    result = ranova(a, a.copy(), permutations=200, seed=0)
    assert (result.f_controller, result.f_interaction) == (0.0, 0.0)
    assert (result.p_controller, result.p_interaction) == (1.0, 1.0)
    assert result.verdict == "same"


def test_same_needs_ten_trials_per_side() -> None:
    """Nothing rejected with 5 trials a side is "too few trials", not "same"; a difference
    found with few trials is still "different"."""
    a = np.tile([0.1, 0.2, 0.3], (5, 1))
    assert ranova(a, a.copy(), permutations=200, seed=0).verdict == "too few trials"
    assert verdict(0.5, 0.5, trials=(MIN_TRIALS_SAME - 1, 100)) == "too few trials"
    assert verdict(0.5, 0.5, trials=(MIN_TRIALS_SAME, MIN_TRIALS_SAME)) == "same"
    assert verdict(0.0, 0.0, trials=(3, 3)) == "different"
    assert verdict(0.01, 0.5, trials=(3, 3)) == "inconclusive"


def test_a_p_value_at_the_permutation_floor_is_below_one_over_k() -> None:
    assert format_p(0.0, 10_000) == "< 1e-4"
    assert format_p(0.0, 100_000) == "< 1e-5"
    assert format_p(0.0, 5_000) == "< 2e-4"
    assert format_p(0.0312, 10_000) == "0.031"
    assert format_p(0.0) == "0"


def test_constant_but_different_groups_are_perfectly_separated() -> None:
    a = np.zeros((5, 3))
    b = np.ones((5, 3))
    result = ranova(a, b, permutations=2000, seed=0)
    assert result.f_controller == math.inf
    # Only the identity and the swapped relabelling (2 of C(10, 5) = 252) reach F = inf.
    assert result.p_controller == pytest.approx(2 / 252, abs=0.01)
    assert result.p_controller_anova == 0.0


@pytest.mark.parametrize(
    ("a", "b", "match"),
    [
        (np.ones((3, 4)), np.ones((3, 5)), "period counts differ: A has 4, B has 5"),
        (np.ones((1, 4)), np.ones((3, 4)), "A: needs at least 2 trials, got 1"),
        (np.ones((3, 4)), np.ones((1, 4)), "B: needs at least 2 trials, got 1"),
        (np.ones((3, 1)), np.ones((3, 1)), "at least 2 periods"),
        (np.ones((3, 2)), np.array([[1.0, 2.0], [np.nan, 1.0]]), "B: 1 non-finite"),
    ],
)
def test_ranova_refuses_bad_input(a: np.ndarray, b: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ranova(a, b, permutations=10)
    with pytest.raises(ValueError, match=match):
        two_way_anova(a, b)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"permutations": 0}, "permutations"),
        ({"chunk_size": 0}, "chunk_size"),
        ({"p_rule": "exact"}, "p_rule"),
    ],
)
def test_ranova_refuses_bad_options(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ranova(np.eye(3), np.eye(3), **kwargs)  # type: ignore[arg-type]


def test_ranova_labels_name_the_groups() -> None:
    with pytest.raises(ValueError, match=re.escape("ebii.json: needs at least 2 trials")):
        ranova(np.ones((1, 3)), np.ones((4, 3)), labels=("ebii.json", "eb.json"))


# --- properties ---------------------------------------------------------------------------------

_curves = st.tuples(st.integers(2, 6), st.integers(2, 6), st.integers(2, 5), st.integers(0, 2**32))


@settings(max_examples=40, deadline=None)
@given(_curves, st.floats(0.01, 100.0) | st.floats(-100.0, -0.01), st.floats(-1e3, 1e3))
def test_f_is_invariant_under_affine_maps_and_group_swap(
    shape: tuple[int, int, int, int], scale: float, shift: float
) -> None:
    n_a, n_b, periods, seed = shape
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n_a, periods)), rng.normal(size=(n_b, periods))
    base = two_way_anova(a, b)
    mapped = two_way_anova(scale * a + shift, scale * b + shift)
    swapped = two_way_anova(b, a)
    for other in (mapped, swapped):
        assert other.f_controller == pytest.approx(base.f_controller, rel=1e-6, abs=1e-9)
        assert other.f_interaction == pytest.approx(base.f_interaction, rel=1e-6, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(_curves)
def test_sums_of_squares_add_up_to_the_total(shape: tuple[int, int, int, int]) -> None:
    n_a, n_b, periods, seed = shape
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n_a, periods)), rng.normal(2.0, 0.5, size=(n_b, periods))
    r = two_way_anova(a, b)
    y = np.vstack([a, b])
    total = float(np.sum((y - y.mean()) ** 2))
    parts = r.ss_controller + r.ss_period + r.ss_interaction + r.ss_error
    assert parts == pytest.approx(total, rel=1e-9)


# --- verdict ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("p_a", "p_ab", "expected"),
    [
        (0.0, 0.0, "different"),
        (0.00009, 0.00009, "different"),
        (0.0001, 0.0, "inconclusive"),  # the paper's bound is strict: p < 0.0001
        (0.0, 0.2, "inconclusive"),
        (0.01, 0.01, "inconclusive"),
        (0.05, 0.05, "same"),  # "could not be rejected at p < 0.05"
        (0.049, 0.5, "inconclusive"),
        (0.9, 1.0, "same"),
    ],
)
def test_verdict_follows_the_paper(p_a: float, p_ab: float, expected: str) -> None:
    assert verdict(p_a, p_ab) == expected


@pytest.mark.parametrize("bad", [math.nan, -0.1, 1.5])
def test_verdict_refuses_non_p_values(bad: float) -> None:
    with pytest.raises(ValueError, match="p-value"):
        verdict(bad, 0.5)


def test_across_trials_text_is_the_cell_rounded() -> None:
    values = [0.5, 0.7, 0.9, 0.65]
    cell = across_trials(values)
    assert across_trials_text(values, 3) == f"{cell['mean']:.3f} ± {cell['ci95']:.3f}"
    assert across_trials_text([0.25], 2) == "0.25 (1 trial)"
