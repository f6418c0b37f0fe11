"""Statistics of the paper's protocol: confidence intervals, table summaries, RANOVA and ANOVA.

Every function takes indicator values as a ``trials × periods`` matrix (one row per trial, i.e.
one learning curve per row). Bad inputs — wrong shape, non-finite values, too few trials,
mismatched period counts — raise ``ValueError`` with a message that names the problem.

The comparison of two controllers follows spec §10.2: a two-way layout controller × period whose
F statistics for the controller effect (F_A) and the interaction (F_AB) get a null distribution
from permuting whole curves between the controllers (Piater et al.'s randomised ANOVA, which the
paper calls RANOVA), and, as the paper's confirmation (spec §10.3), p-values from the F
distribution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal, NamedTuple, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

Z95: Final = 1.96
"""[PAPER fn 5] the CI "assumes a normal distribution of the raw values": z_0.975, rounded to
1.96 as in spec §10.1 / D26."""
CI_LEVEL: Final = 0.95
"""[PAPER §5.4] "error bars depicting 95% confidence intervals"; used by the Student-t option."""
PAPER_PERMUTATIONS: Final = 100_000
"""[PAPER §5.3] "a sampling distribution F with 100000 elements" (Piater et al. suggest 1000)."""
DIFFERENT_ALPHA: Final = 1e-4
"""[PAPER §5.3] different iff both nulls are rejected "at p < 0.0001"."""
SAME_ALPHA: Final = 0.05
"""[PAPER §5.3] the same iff neither null can be rejected "at p < 0.05"."""
MIN_TRIALS_SAME: Final = 10
"""[DEFAULT] "same" claims the test could have seen a difference: with fewer complete trials
than this on either side, a test that rejects nothing reads "too few trials" instead (the
paper's 100 trials per controller are far above it)."""
DEFAULT_CHUNK: Final = 4096
"""Permutations per matrix product: 4096 × 200 curves × 8 B ≈ 6.5 MB of selection matrix."""
TIE_RTOL: Final = 1e-10
"""A permuted F within this relative distance of the observed one counts as a tie (≥): the
relabelling that reproduces the observed split (and, for n_a = n_b, the swapped one) must count,
but its F comes out of different floating-point sums than the observed F."""
_SS_FLOOR: Final = 1e-12
"""Sums of squares below this fraction of the total are rounding noise of the subtraction
SS_E = SS_within_periods − SS_cells, and are treated as exactly zero."""

CIMethod = Literal["normal", "t"]
PValueRule = Literal["count", "plus-one"]
Verdict = Literal["different", "same", "inconclusive", "too few trials"]

FloatArray = NDArray[np.float64]


class CurveStats(NamedTuple):
    """Per-period statistics of a set of learning curves."""

    mean: FloatArray
    """Mean over trials, one value per period."""
    n: int
    """Number of trials (the same in every period: non-finite values are refused)."""
    ci95: FloatArray
    """Half-width of the 95 % confidence interval of the mean, one value per period."""


class Summary(TypedDict):
    """A table cell: mean ± 95 % CI half-width across trials, and the trial count."""

    mean: float
    ci95: float
    n: int


# --- validation -------------------------------------------------------------------------------


def as_curves(values: ArrayLike, name: str = "values", *, min_trials: int = 1) -> FloatArray:
    """`values` as a finite float ``trials × periods`` matrix, or a ValueError naming `name`."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a numeric trials × periods matrix ({exc})") from exc
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected a trials × periods matrix, got {arr.ndim} dimension(s)")
    trials, periods = arr.shape
    if periods < 1:
        raise ValueError(f"{name}: no periods")
    if trials < min_trials:
        raise ValueError(f"{name}: needs at least {min_trials} trials, got {trials}")
    bad = ~np.isfinite(arr)
    if bad.any():
        trial, period = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name}: {int(bad.sum())} non-finite value(s) (NaN or inf), "
            f"first at trial {trial}, period {period}"
        )
    return arr


def _quantile(method: CIMethod, n: int, z: float) -> float:
    """The multiplier of s/√n: the paper's z, or Student's t with n − 1 degrees of freedom."""
    if method == "normal":
        return z
    if method == "t":
        from scipy import stats as sps  # imported here: scipy.stats costs ~80 MB at start-up

        return float(sps.t.ppf(0.5 + CI_LEVEL / 2, n - 1))
    raise ValueError(f"method: expected 'normal' or 't', got {method!r}")


# --- confidence intervals and table summaries ---------------------------------------------------


def curve_stats(values: ArrayLike, method: CIMethod = "normal", *, z: float = Z95) -> CurveStats:
    """Per period: mean over trials, trial count and 95 % CI half-width (spec §10.1).

    `method` "normal" uses the paper's z (footnote 5); "t" uses Student's t with n − 1 degrees of
    freedom. The CI uses the sample standard deviation (ddof = 1), so at least 2 trials are needed.
    """
    arr = as_curves(values, min_trials=2)
    n = arr.shape[0]
    half = _quantile(method, n, z) * arr.std(axis=0, ddof=1) / np.sqrt(n)
    return CurveStats(mean=arr.mean(axis=0), n=n, ci95=half)


def summary(
    values: ArrayLike, last_periods: int, method: CIMethod = "normal", *, z: float = Z95
) -> Summary:
    """A table cell (spec §9): each trial's mean over its last `last_periods` periods, then the
    mean ± 95 % CI half-width of those per-trial means across trials."""
    arr = as_curves(values, min_trials=2)
    periods = arr.shape[1]
    if not 1 <= last_periods <= periods:
        raise ValueError(f"last_periods: must be in 1..{periods}, got {last_periods}")
    per_trial = arr[:, periods - last_periods :].mean(axis=1)
    n = per_trial.size
    half = _quantile(method, n, z) * per_trial.std(ddof=1) / np.sqrt(n)
    return Summary(mean=float(per_trial.mean()), ci95=float(half), n=n)


def across_trials(values: ArrayLike) -> Summary:
    """The same cell for one value per trial (a rule count, a trigger rate, a final indicator)."""
    return summary(np.asarray(values, dtype=float)[:, None], 1)


def across_trials_text(values: ArrayLike, digits: int) -> str:
    """`across_trials` as text, "mean ± CI" to `digits` decimals; "mean (1 trial)" for one."""
    arr = np.asarray(values, dtype=float)
    if arr.size < 2:
        return f"{arr.mean():.{digits}f} (1 trial)"
    cell = across_trials(arr)
    return f"{cell['mean']:.{digits}f} ± {cell['ci95']:.{digits}f}"


# --- two-way layout controller × period ---------------------------------------------------------


@dataclass(frozen=True)
class AnovaResult:
    """Conventional between-subjects two-way ANOVA, controller (A) × period (B) (spec §10.3)."""

    f_controller: float
    """F_A = MS_A / MS_E."""
    f_period: float
    """F_B = MS_B / MS_E."""
    f_interaction: float
    """F_AB = MS_AB / MS_E."""
    p_controller: float
    """P(F(df_A, df_E) ≥ F_A)."""
    p_period: float
    """P(F(df_B, df_E) ≥ F_B)."""
    p_interaction: float
    """P(F(df_AB, df_E) ≥ F_AB)."""
    ss_controller: float
    ss_period: float
    ss_interaction: float
    ss_error: float
    df_controller: int
    df_period: int
    df_interaction: int
    df_error: int


@dataclass(frozen=True)
class RanovaResult:
    """RANOVA of one indicator for two controllers (spec §10.2), with the parametric p-values."""

    f_controller: float
    """Observed F_A (controller effect)."""
    f_interaction: float
    """Observed F_AB (controller × period interaction)."""
    p_controller: float
    """Randomised p-value of F_A."""
    p_interaction: float
    """Randomised p-value of F_AB."""
    p_controller_anova: float
    """p-value of F_A from F(1, df_E)."""
    p_interaction_anova: float
    """p-value of F_AB from F(periods − 1, df_E)."""
    permutations: int
    """K, the size of the permutation distribution."""
    seed: int
    """Seed of the numpy Generator that drew the permutations."""
    p_rule: PValueRule
    """"count": #{F* ≥ F}/K (the paper's default, spec D27); "plus-one": (1 + #)/(1 + K)."""
    n_a: int
    n_b: int
    periods: int

    @property
    def verdict(self) -> Verdict:
        """The paper's decision rule applied to the randomised p-values (and the trial counts:
        "same" needs `MIN_TRIALS_SAME` trials per side)."""
        return verdict(self.p_controller, self.p_interaction, trials=(self.n_a, self.n_b))


class _Layout(NamedTuple):
    """The two groups stacked, with the period effect removed (see `_layout`)."""

    z: FloatArray
    """(n_a + n_b) × periods, A's curves first, every period column centred on its mean."""
    n_a: int
    n_b: int
    ss_within: float
    """Σ z², i.e. SS_T − SS_B: the same for every relabelling of the curves."""
    ss_period: float
    """SS_B: the same for every relabelling of the curves."""


def _layout(a: ArrayLike, b: ArrayLike, labels: tuple[str, str]) -> _Layout:
    """Validate the pair and stack it, centring each period on its mean over all curves.

    Subtracting a per-period constant from every curve leaves SS_A, SS_AB and SS_E unchanged (it
    is the period effect), so afterwards the column sums are zero, the group-B per-period sums are
    minus group A's, and each relabelling needs only group A's sums (see `_f_stats`).
    """
    ya = as_curves(a, labels[0], min_trials=2)
    yb = as_curves(b, labels[1], min_trials=2)
    if ya.shape[1] != yb.shape[1]:
        raise ValueError(
            f"period counts differ: {labels[0]} has {ya.shape[1]}, {labels[1]} has {yb.shape[1]}"
        )
    if ya.shape[1] < 2:
        raise ValueError("the interaction effect needs at least 2 periods, got 1")
    y = np.vstack([ya, yb])
    col_mean = y.mean(axis=0)
    z = y - col_mean
    # A period in which every curve has the same value carries no information; make its centred
    # column exactly zero rather than the rounding residue of (value − mean).
    z[:, np.ptp(y, axis=0) == 0.0] = 0.0
    ss_period = float(y.shape[0] * np.sum((col_mean - col_mean.mean()) ** 2))
    return _Layout(z, ya.shape[0], yb.shape[0], float(np.sum(z * z)), ss_period)


def _sums_of_squares(
    group_a_sums: FloatArray, lay: _Layout
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """SS_A, SS_AB, SS_E for each row of group-A per-period sums (rows × periods).

    With centred columns, the cell sums are T_j (group A) and −T_j (group B), so (for the
    proportional layout, every curve spanning all b periods, any n_a, n_b):
    SS_A + SS_AB = c·Σ_j T_j², SS_A = c·(Σ_j T_j)²/b, SS_E = Σ z² − c·Σ_j T_j²,
    with c = 1/n_a + 1/n_b.
    """
    periods = group_a_sums.shape[1]
    c = 1.0 / lay.n_a + 1.0 / lay.n_b
    cells = c * np.einsum("ij,ij->i", group_a_sums, group_a_sums)
    ss_a = c * group_a_sums.sum(axis=1) ** 2 / periods
    ss_ab = cells - ss_a
    ss_e = lay.ss_within - cells
    floor = _SS_FLOOR * lay.ss_within

    def clean(ss: FloatArray) -> FloatArray:
        return np.where(ss > floor, ss, 0.0)

    return clean(ss_a), clean(ss_ab), clean(ss_e)


def _f_ratio(
    ss_effect: FloatArray, df_effect: int, ss_error: FloatArray, df_error: int
) -> FloatArray:
    """MS_effect / MS_E, with x/0 = inf (groups separated without error) and 0/0 = 0 (nothing
    varies, nothing to detect) so that every F is comparable."""
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (ss_effect / df_effect) / (ss_error / df_error)
    return np.where(ss_effect == 0.0, 0.0, f)


def _f_stats(group_a_sums: FloatArray, lay: _Layout) -> tuple[FloatArray, FloatArray]:
    """F_A and F_AB for each row of group-A per-period sums."""
    periods = group_a_sums.shape[1]
    df_error = (lay.n_a + lay.n_b - 2) * periods
    ss_a, ss_ab, ss_e = _sums_of_squares(group_a_sums, lay)
    return _f_ratio(ss_a, 1, ss_e, df_error), _f_ratio(ss_ab, periods - 1, ss_e, df_error)


def _observed_sums(lay: _Layout) -> FloatArray:
    """Group-A per-period sums of the real labelling, as a 1 × periods matrix."""
    selection = np.zeros((1, lay.z.shape[0]))
    selection[0, : lay.n_a] = 1.0
    # The same matrix product as for the permutations, so the identity relabelling reproduces F.
    result: FloatArray = selection @ lay.z
    return result


def two_way_anova(
    a: ArrayLike, b: ArrayLike, *, labels: tuple[str, str] = ("A", "B")
) -> AnovaResult:
    """The conventional two-way ANOVA on the layout controller × period, p from the F
    distribution (spec §10.3). `a` and `b` are trials × periods; trial counts may differ."""
    return _anova(_layout(a, b, labels))


def _anova(lay: _Layout) -> AnovaResult:
    """The two-way ANOVA of the real labelling; its F_A, F_AB are RANOVA's observed values."""
    periods = lay.z.shape[1]
    ss_a, ss_ab, ss_e = (float(x[0]) for x in _sums_of_squares(_observed_sums(lay), lay))
    df_a, df_b, df_ab = 1, periods - 1, periods - 1
    df_e = (lay.n_a + lay.n_b - 2) * periods

    def f_of(ss: float, df: int) -> float:
        return float(_f_ratio(np.array([ss]), df, np.array([ss_e]), df_e)[0])

    f_a, f_b, f_ab = f_of(ss_a, df_a), f_of(lay.ss_period, df_b), f_of(ss_ab, df_ab)
    from scipy import stats as sps  # imported here: scipy.stats costs ~80 MB at start-up

    return AnovaResult(
        f_controller=f_a,
        f_period=f_b,
        f_interaction=f_ab,
        p_controller=float(sps.f.sf(f_a, df_a, df_e)),
        p_period=float(sps.f.sf(f_b, df_b, df_e)),
        p_interaction=float(sps.f.sf(f_ab, df_ab, df_e)),
        ss_controller=ss_a,
        ss_period=lay.ss_period,
        ss_interaction=ss_ab,
        ss_error=ss_e,
        df_controller=df_a,
        df_period=df_b,
        df_interaction=df_ab,
        df_error=df_e,
    )


def draw_selections(rng: np.random.Generator, n_a: int, n: int, count: int) -> FloatArray:
    """`count` random relabellings as a count × n 0/1 matrix (1 = the curve goes to group A).

    Row k equals ``rng.permutation(n) < n_a`` for the k-th call in sequence: `Generator.permuted`
    shuffles row after row with the same Fisher–Yates draws, so p-values do not depend on the
    chunk size and a plain loop over `rng.permutation` reproduces them.
    """
    base = np.zeros(n)
    base[:n_a] = 1.0
    result: FloatArray = rng.permuted(np.broadcast_to(base, (count, n)), axis=1)
    return result


def ranova(
    a: ArrayLike,
    b: ArrayLike,
    *,
    permutations: int = PAPER_PERMUTATIONS,
    seed: int = 0,
    p_rule: PValueRule = "count",
    chunk_size: int = DEFAULT_CHUNK,
    labels: tuple[str, str] = ("A", "B"),
) -> RanovaResult:
    """Randomised two-way ANOVA of two controllers' curves (spec §10.2).

    The null distribution of F_A and F_AB comes from `permutations` random splits of the pooled
    curves into groups of the original sizes (whole curves move, which keeps their serial
    dependence). Per split only group A's per-period sums are needed: a chunk of 0/1 selection
    rows times the stacked curves. `labels` name the groups in error messages.

    With the "plus-one" rule the smallest p is 1/(K + 1), so "different" (p < 1e-4) needs
    K ≥ 10,000; with "count" a p of 0 means no permuted F reached the observed one.
    """
    if permutations < 1:
        raise ValueError(f"permutations: must be at least 1, got {permutations}")
    if chunk_size < 1:
        raise ValueError(f"chunk_size: must be at least 1, got {chunk_size}")
    if p_rule not in ("count", "plus-one"):
        raise ValueError(f"p_rule: expected 'count' or 'plus-one', got {p_rule!r}")
    lay = _layout(a, b, labels)
    anova = _anova(lay)
    f_a_obs, f_ab_obs = anova.f_controller, anova.f_interaction
    # Multiplying keeps inf thresholds inf; 0 thresholds make every F* count (p = 1).
    thr_a, thr_ab = f_a_obs * (1.0 - TIE_RTOL), f_ab_obs * (1.0 - TIE_RTOL)

    rng = np.random.default_rng(seed)
    n = lay.z.shape[0]
    hits_a = hits_ab = 0
    for start in range(0, permutations, chunk_size):
        selection = draw_selections(rng, lay.n_a, n, min(chunk_size, permutations - start))
        f_a, f_ab = _f_stats(selection @ lay.z, lay)
        hits_a += int(np.count_nonzero(f_a >= thr_a))
        hits_ab += int(np.count_nonzero(f_ab >= thr_ab))

    def p_of(hits: int) -> float:
        return hits / permutations if p_rule == "count" else (1 + hits) / (1 + permutations)

    return RanovaResult(
        f_controller=f_a_obs,
        f_interaction=f_ab_obs,
        p_controller=p_of(hits_a),
        p_interaction=p_of(hits_ab),
        p_controller_anova=anova.p_controller,
        p_interaction_anova=anova.p_interaction,
        permutations=permutations,
        seed=seed,
        p_rule=p_rule,
        n_a=lay.n_a,
        n_b=lay.n_b,
        periods=lay.z.shape[1],
    )


def verdict(
    p_controller: float,
    p_interaction: float,
    *,
    different_alpha: float = DIFFERENT_ALPHA,
    same_alpha: float = SAME_ALPHA,
    trials: tuple[int, int] | None = None,
) -> Verdict:
    """The paper's rule (§5.3): "different" when both the controller and the interaction nulls
    are rejected at p < `different_alpha`, "same" when neither is rejected at p < `same_alpha`,
    otherwise "inconclusive". Given the two groups' `trials`, "same" with fewer than
    `MIN_TRIALS_SAME` on either side is "too few trials": nothing was seen, but little could be."""
    for name, p in (("p_controller", p_controller), ("p_interaction", p_interaction)):
        if not 0.0 <= p <= 1.0:  # also refuses NaN
            raise ValueError(f"{name}: a p-value must lie in [0, 1], got {p}")
    if p_controller < different_alpha and p_interaction < different_alpha:
        return "different"
    if p_controller >= same_alpha and p_interaction >= same_alpha:
        if trials is not None and min(trials) < MIN_TRIALS_SAME:
            return "too few trials"
        return "same"
    return "inconclusive"


def format_p(p: float, permutations: int | None = None) -> str:
    """A p-value as text. A permutation p of 0 (no relabelling reached the observed F) is only
    known to be below 1/K: it reads "< 1e-4" for K = 10,000, never "0"."""
    if permutations and p == 0.0:
        floor = f"{1 / permutations:.0e}"  # "1e-04"
        mantissa, exponent = floor.split("e")
        return f"< {mantissa}e{int(exponent)}"
    return f"{p:.2g}"
