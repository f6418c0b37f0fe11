"""The paper's statistical comparisons (spec §10.4) and qualitative claims (spec §11.4), judged
on finished runs.

RANOVA verdicts follow the paper's rule (§5.3, lab/stats.py::verdict). A claim is a list of
checks on the per-trial summary values (each trial's mean over the table's last periods):

- "a > b" / "a < b": Welch's t-test, p < `ALPHA` in the claimed direction passes; p < `ALPHA`
  the other way fails; otherwise the check is inconclusive.
- "a ≈ b": passes when Welch's p ≥ `ALPHA`, fails when p < `ALPHA`.
- "faster": the same directional test on the trials' convergence periods (`convergence`).
- "≈ 0": the upper 95 % CI bound of the mean is below `NEAR_ZERO`.
- "stops": more trials ended still (stationary or bumping) than moving (spec §11.2).

A claim is *reproduced* when every check passes, *not reproduced* when any check fails, and
*inconclusive* otherwise. Claims whose controllers were not all run are *not run*.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np

from lab.stats import DIFFERENT_ALPHA, FloatArray, RanovaResult, across_trials, format_p, ranova

ALPHA: Final = 0.05
"""[DEFAULT] Significance level of the claim checks (the paper's own "same" threshold, §5.3)."""
NEAR_ZERO: Final = 0.02
"""[DEFAULT] "Never acquires energy": the CI's upper bound below Random's paper energy (Table 3,
0.02 ± 0.01)."""
CONVERGED_FRACTION: Final = 0.9
"""[DEFAULT] A trial has converged at the first period whose 3-period moving mean is within 10 %
of the way from its first period's value to its final (summary) value."""
SMOOTHING_PERIODS: Final = 3

Relation = Literal[">", "<", "≈", "faster", "≈ 0", "stops"]
Outcome = Literal["pass", "fail", "inconclusive", "not run"]


@dataclass(frozen=True)
class Curves:
    """What the checks need of one controller's run."""

    curves: Mapping[str, FloatArray]
    """Indicator → trials × periods."""
    summary_periods: int
    end_states: Mapping[str, int] | None = None

    def final(self, indicator: str) -> FloatArray:
        return self.curves[indicator][:, -self.summary_periods :].mean(axis=1)


@dataclass(frozen=True)
class Check:
    a: str
    relation: Relation
    indicator: str
    b: str | None = None

    def text(self) -> str:
        if self.relation in ("≈ 0", "stops"):
            return f"{self.a} {self.indicator} {self.relation}"
        if self.relation == "faster":
            return f"{self.a} converges faster than {self.b} on {self.indicator}"
        return f"{self.a} {self.indicator} {self.relation} {self.b}"


@dataclass(frozen=True)
class Claim:
    text: str
    """The paper's claim, paraphrased from §5.4 (spec §11.4)."""
    source: str
    checks: tuple[Check, ...]


@dataclass(frozen=True)
class Comparison:
    """A RANOVA comparison the paper reports (spec §10.4)."""

    a: str
    b: str
    paper: Mapping[str, str]
    """Indicator → what the paper found: "different", or a phrase for partial findings."""
    source: str


_ALL4 = ("reinforcement", "energy", "distance", "collisions")
_NO_R = ("energy", "distance", "collisions")  # "—" in Table 5: the reward functions differ

COMPARISONS: Final = (
    Comparison("ebii", "eb", dict.fromkeys(_NO_R, "different"), "§5.4.1"),
    Comparison("alec-i", "ebii", dict.fromkeys(_ALL4, "different"), "§5.4.2"),
    Comparison("alec-ii", "ebii", dict.fromkeys(_ALL4, "different"), "§5.4.2"),
    Comparison("alec-ii", "alec-i", dict.fromkeys(_ALL4, "different"), "§5.4.2"),
    # Footnote 2: one criterion or CLARION's two "did not affect the performance", "confirmed by
    # the RANOVA test" (§4.2.1).
    Comparison("alec-i-two-criteria", "alec-i", dict.fromkeys(_ALL4, "same"), "§4.2.1, footnote 2"),
    Comparison(
        "alec-ii",
        "alec-iii",
        {"energy": "different", "distance": "different", "collisions": "controller effect only"},
        "§5.4.3, footnote 7",
    ),
)


def _c(a: str, relation: Relation, indicator: str, b: str | None = None) -> Check:
    return Check(a, relation, indicator, b)


CLAIMS: Final = (
    Claim(
        "EBII is close to EB but statistically different: better energy and collisions, "
        "slightly lower distance.",
        "§5.4.1",
        (
            _c("ebii", ">", "energy", "eb"),
            _c("ebii", "<", "collisions", "eb"),
            _c("ebii", "<", "distance", "eb"),
        ),
    ),
    Claim(
        "Omitting state transitions or predictions from the reward hardly changes the final "
        "values but slows convergence, transitions more so; without the state term (c_s = 0) "
        "the agent keeps some proficiency.",
        "§5.4.1",
        (
            _c("ebii-no-state-change", "≈", "energy", "ebii"),
            _c("ebii-no-prediction", "≈", "energy", "ebii"),
            _c("ebii", "faster", "energy", "ebii-no-state-change"),
            _c("ebii", "faster", "energy", "ebii-no-prediction"),
            _c("ebii-no-prediction", "faster", "energy", "ebii-no-state-change"),
            _c("ebii-no-state", ">", "energy", "random"),
        ),
    ),
    Claim(
        "No energy reward: energy is not maintained; no welfare reward: more collisions; no "
        "activity reward: the robot moves only as a last resort.",
        "§5.4.1",
        (
            _c("ebii-no-energy", "<", "energy", "ebii"),
            _c("ebii-no-welfare", ">", "collisions", "ebii"),
            _c("ebii-no-activity", "<", "distance", "ebii"),
        ),
    ),
    Claim(
        "Without energy predictions the agent never acquires energy; without activity "
        "predictions it eventually stops.",
        "§5.4.1",
        (
            _c("ebii-switch-no-energy-prediction", "≈ 0", "energy"),
            _c("ebii-switch-no-activity-prediction", "stops", "distance"),
        ),
    ),
    Claim(
        "ALEC I against EBII: faster learning, fewer collisions (−39 %), more distance "
        "(+19 %), reinforcement only slightly higher.",
        "§5.4.2",
        (
            _c("alec-i", "faster", "reinforcement", "ebii"),
            _c("alec-i", "<", "collisions", "ebii"),
            _c("alec-i", ">", "distance", "ebii"),
            _c("alec-i", ">", "reinforcement", "ebii"),
        ),
    ),
    Claim(
        "ALEC II against EBII: faster learning, higher reinforcement, energy and distance, "
        "fewer collisions.",
        "§5.4.2",
        (
            _c("alec-ii", "faster", "reinforcement", "ebii"),
            _c("alec-ii", ">", "reinforcement", "ebii"),
            _c("alec-ii", ">", "energy", "ebii"),
            _c("alec-ii", ">", "distance", "ebii"),
            _c("alec-ii", "<", "collisions", "ebii"),
        ),
    ),
    Claim(
        "Version II achieves higher reinforcement than version I (0.31 against 0.22).",
        "§5.4.2",
        (_c("alec-ii", ">", "reinforcement", "alec-i"),),
    ),
    Claim(
        "Only cognitive learning and no learning are both worse than EBII; LEC is worst, "
        "worse than no learning.",
        "§5.4.2",
        (
            _c("only-cognitive", "<", "reinforcement", "ebii"),
            _c("no-learning", "<", "reinforcement", "ebii"),
            _c("lec", "<", "reinforcement", "no-learning"),
        ),
    ),
    Claim(
        "ALEC III ends close to ALEC II.",
        "§5.4.3, footnote 7",
        (
            _c("alec-iii", "≈", "energy", "alec-ii"),
            _c("alec-iii", "≈", "distance", "alec-ii"),
            _c("alec-iii", "≈", "collisions", "alec-ii"),
        ),
    ),
)


# --- checks ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckResult:
    check: Check
    outcome: Outcome
    detail: str
    """The numbers behind the outcome."""


def convergence(values: FloatArray, summary_periods: int) -> FloatArray:
    """Per trial, the first period where the moving mean has covered `CONVERGED_FRACTION` of the
    way from the first period's value to the final value (never: the last period)."""
    k = SMOOTHING_PERIODS
    kernel = np.ones(k) / k
    out = np.empty(values.shape[0])
    for i, row in enumerate(values):
        smooth = np.convolve(row, kernel, mode="valid")
        final = row[-summary_periods:].mean()
        start = row[0]
        target = start + CONVERGED_FRACTION * (final - start)
        reached = smooth >= target if final >= start else smooth <= target
        hits = np.flatnonzero(reached)
        out[i] = (hits[0] + k - 1) if hits.size else row.size - 1
    return out


def _welch(x: FloatArray, y: FloatArray) -> tuple[float, float]:
    """(t, two-sided p) of Welch's test; identical constant samples give (0, 1)."""
    from scipy import stats as sps  # imported here: scipy.stats is slow to load

    if np.ptp(np.concatenate([x, y])) == 0.0:
        return 0.0, 1.0
    res = sps.ttest_ind(x, y, equal_var=False)
    return float(res.statistic), float(res.pvalue)


def _directional(check: Check, x: FloatArray, y: FloatArray, what: str) -> CheckResult:
    t, p = _welch(x, y)
    want_greater = check.relation == ">"
    detail = f"{what}: {x.mean():.3f} vs {y.mean():.3f}, Welch p = {p:.2g}"
    if p >= ALPHA:
        return CheckResult(check, "inconclusive", detail)
    return CheckResult(check, "pass" if (t > 0) == want_greater else "fail", detail)


def run_check(check: Check, runs: Mapping[str, Curves]) -> CheckResult:
    names = [check.a] + ([check.b] if check.b else [])
    missing = [n for n in names if n not in runs or check.indicator not in runs[n].curves]
    if missing:
        return CheckResult(check, "not run", f"no run of {', '.join(missing)}")
    a = runs[check.a]
    if check.relation == "≈ 0":
        x = a.final(check.indicator)
        cell = across_trials(x) if x.size > 1 else None
        upper = cell["mean"] + cell["ci95"] if cell else float(x.mean())
        ok = upper < NEAR_ZERO
        return CheckResult(
            check, "pass" if ok else "fail", f"mean {x.mean():.3f}, CI upper bound {upper:.3f}"
        )
    if check.relation == "stops":
        ends = a.end_states or {}
        still, moving = ends.get("stationary", 0) + ends.get("bumping", 0), ends.get("moving", 0)
        ok = still > moving
        return CheckResult(
            check, "pass" if ok else "fail", f"{still} trials ended still, {moving} moving"
        )
    assert check.b is not None
    b = runs[check.b]
    if check.relation == "faster":
        ca = convergence(a.curves[check.indicator], a.summary_periods)
        cb = convergence(b.curves[check.indicator], b.summary_periods)
        inverted = Check(check.a, "<", check.indicator, check.b)
        r = _directional(inverted, ca, cb, "convergence period")
        return CheckResult(check, r.outcome, r.detail)
    x, y = a.final(check.indicator), b.final(check.indicator)
    if check.relation == "≈":
        _, p = _welch(x, y)
        detail = f"{x.mean():.3f} vs {y.mean():.3f}, Welch p = {p:.2g}"
        return CheckResult(check, "pass" if p >= ALPHA else "fail", detail)
    return _directional(check, x, y, check.indicator)


ClaimVerdict = Literal["reproduced", "not reproduced", "inconclusive", "not run"]


def judge(claim: Claim, runs: Mapping[str, Curves]) -> tuple[ClaimVerdict, list[CheckResult]]:
    results = [run_check(c, runs) for c in claim.checks]
    outcomes = {r.outcome for r in results}
    if "not run" in outcomes:
        return "not run", results
    if "fail" in outcomes:
        return "not reproduced", results
    if outcomes == {"pass"}:
        return "reproduced", results
    return "inconclusive", results


def compare(
    comparison: Comparison, runs: Mapping[str, Curves], permutations: int, seed: int
) -> dict[str, RanovaResult]:
    """RANOVA of the pair on each indicator the paper reports (both runs must have it)."""
    a, b = runs[comparison.a], runs[comparison.b]
    return {
        ind: ranova(
            a.curves[ind],
            b.curves[ind],
            permutations=permutations,
            seed=seed,
            labels=(comparison.a, comparison.b),
        )
        for ind in comparison.paper
        if ind in a.curves and ind in b.curves
    }


def agrees_with_paper(paper: str, res: RanovaResult) -> bool:
    """Our RANOVA says what the paper says: "different" by the paper's rule, or (footnote 7)
    a controller effect at p < 0.0001 without an interaction effect at that level."""
    if paper == "controller effect only":
        return res.p_controller < DIFFERENT_ALPHA <= res.p_interaction
    return res.verdict == paper


def available(comparisons: Sequence[Comparison], runs: Mapping[str, Curves]) -> list[Comparison]:
    return [c for c in comparisons if c.a in runs and c.b in runs]


# --- Markdown ----------------------------------------------------------------------------------


def comparisons_markdown(runs: Mapping[str, Curves], permutations: int, seed: int) -> list[str]:
    """The §10.4 table: per pair and indicator, the paper's finding beside our RANOVA."""
    pairs = available(COMPARISONS, runs)
    lines = [
        "## Statistical comparisons (RANOVA, spec §10.2 and §10.4)",
        "",
        f"Randomised two-way ANOVA over whole curves, K = {permutations:,} permutations "
        f"(seed {seed}); p_A is the controller effect, p_AB the controller × period interaction, "
        "both also from the F distribution (parametric). The paper's rule (§5.3): **different** "
        "when both p < 0.0001, **same** when both p ≥ 0.05, otherwise no claim (inconclusive).",
        "",
    ]
    if not pairs:
        return [*lines, "None of the paper's pairs were run.", ""]
    lines += [
        "| Pair | Indicator | Paper | Ours | Agrees | p_A | p_AB | p_A (F) | p_AB (F) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for comp in pairs:
        for ind, res in compare(comp, runs, permutations, seed).items():
            agrees = "yes" if agrees_with_paper(comp.paper[ind], res) else "no"
            lines.append(
                f"| {comp.a} vs {comp.b} | {ind} | {comp.paper[ind]} ({comp.source}) | "
                f"**{res.verdict}** | {agrees} | {format_p(res.p_controller, permutations)} | "
                f"{format_p(res.p_interaction, permutations)} | {res.p_controller_anova:.2g} | "
                f"{res.p_interaction_anova:.2g} |"
            )
    missing = [f"{c.a} vs {c.b}" for c in COMPARISONS if c not in pairs]
    if missing:
        lines += ["", f"Not run: {', '.join(missing)}."]
    return [*lines, ""]


_MARK: Final = {"pass": "✓", "fail": "✗", "inconclusive": "?", "not run": "–"}


def claims_markdown(runs: Mapping[str, Curves]) -> tuple[list[str], dict[str, int]]:
    """The §11.4 claims, each with its verdict and the checks behind it; and verdict counts."""
    lines = [
        "## The paper's qualitative claims (spec §11.4)",
        "",
        "Each claim is split into checks on the per-trial summary values (Welch's t-test, "
        f"α = {ALPHA}; convergence = first period whose 3-period moving mean covers "
        f"{CONVERGED_FRACTION:.0%} of the way to the final value). A claim is *reproduced* when "
        "every check passes (✓), *not reproduced* when one fails (✗: significant the other "
        "way, or a difference where the paper saw none), *inconclusive* otherwise (?).",
        "",
    ]
    counts: dict[str, int] = {}
    for number, claim in enumerate(CLAIMS, start=1):
        verdict, results = judge(claim, runs)
        counts[verdict] = counts.get(verdict, 0) + 1
        lines += [f"{number}. **{verdict}** — {claim.text} ({claim.source})", ""]
        for r in results:
            lines.append(f"   - {_MARK[r.outcome]} {r.check.text()}: {r.detail}")
        lines.append("")
    summary = ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    return [*lines, f"In all: {summary}.", ""], counts
