"""The paper's comparisons and claims judged on runs: each kind of check can pass, fail or stay
inconclusive, and a claim's verdict follows its checks."""

from __future__ import annotations

import numpy as np
import pytest

from lab.claims import (
    CLAIMS,
    Check,
    Claim,
    Curves,
    claims_markdown,
    comparisons_markdown,
    convergence,
    judge,
    run_check,
)
from lab.reproduce import paper_controllers

rng = np.random.default_rng(3)
PERIODS = 12


def runs_with(level: float, trials: int = 20, noise: float = 0.01, rise: int = 0) -> Curves:
    """Curves at `level` plus noise, climbing linearly from 0 over the first `rise` periods."""
    ramp = np.minimum(1.0, np.arange(PERIODS) / rise) if rise else np.ones(PERIODS)
    base = level * ramp
    curves = {
        ind: base + noise * rng.standard_normal((trials, PERIODS))
        for ind in ("reinforcement", "energy", "distance", "collisions")
    }
    return Curves(curves, summary_periods=2)


def test_every_claim_and_check_names_a_paper_controller() -> None:
    known = set(paper_controllers())
    for claim in CLAIMS:
        for check in claim.checks:
            assert check.a in known and (check.b is None or check.b in known), check


def test_convergence_finds_the_first_period_near_the_final_value() -> None:
    step = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0]])
    assert convergence(step, 2)[0] == 5  # the 3-period mean reaches 0.9 at periods 3..5
    falling = 1.0 - step
    assert convergence(falling, 2)[0] == 5
    never = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    assert convergence(never, 1)[0] == 7


@pytest.mark.parametrize(
    ("a", "b", "relation", "outcome"),
    [
        (0.6, 0.3, ">", "pass"),
        (0.3, 0.6, ">", "fail"),
        (0.5, 0.5, ">", "inconclusive"),
        (0.3, 0.6, "<", "pass"),
        (0.5, 0.5, "≈", "pass"),
        (0.6, 0.3, "≈", "fail"),
    ],
)
def test_comparing_checks(a: float, b: float, relation: str, outcome: str) -> None:
    runs = {"ebii": runs_with(a), "eb": runs_with(b)}
    check = Check("ebii", relation, "energy", "eb")  # type: ignore[arg-type]
    assert run_check(check, runs).outcome == outcome


def test_faster_compares_convergence_periods() -> None:
    runs = {"alec-ii": runs_with(0.5, rise=2), "ebii": runs_with(0.5, rise=9)}
    assert run_check(Check("alec-ii", "faster", "energy", "ebii"), runs).outcome == "pass"
    assert run_check(Check("ebii", "faster", "energy", "alec-ii"), runs).outcome == "fail"


def test_near_zero_and_stops() -> None:
    zero = runs_with(0.0, noise=0.001)
    some = runs_with(0.3)
    runs = {"a": zero, "b": some}
    assert run_check(Check("a", "≈ 0", "energy"), runs).outcome == "pass"
    assert run_check(Check("b", "≈ 0", "energy"), runs).outcome == "fail"
    still = Curves(zero.curves, 2, {"moving": 3, "bumping": 8, "stationary": 9})
    moving = Curves(zero.curves, 2, {"moving": 15, "bumping": 0, "stationary": 5})
    runs = {"still": still, "moving": moving}
    assert run_check(Check("still", "stops", "distance"), runs).outcome == "pass"
    assert run_check(Check("moving", "stops", "distance"), runs).outcome == "fail"


def test_claim_verdicts_follow_their_checks() -> None:
    runs = {"x": runs_with(0.6), "y": runs_with(0.3), "z": runs_with(0.3)}
    good = Check("x", ">", "energy", "y")
    even = Check("y", ">", "energy", "z")
    bad = Check("y", ">", "energy", "x")
    assert judge(Claim("", "", (good,)), runs)[0] == "reproduced"
    assert judge(Claim("", "", (good, even)), runs)[0] == "inconclusive"
    assert judge(Claim("", "", (good, even, bad)), runs)[0] == "not reproduced"
    assert judge(Claim("", "", (good, Check("q", ">", "energy", "x"))), runs)[0] == "not run"


def test_ranova_table_marks_clearly_different_controllers() -> None:
    runs = {"ebii": runs_with(0.6, rise=3), "eb": runs_with(0.3, rise=8)}
    lines = comparisons_markdown(runs, permutations=2000, seed=1)
    rows = [line for line in lines if line.startswith("| ebii vs eb |")]
    assert len(rows) == 3  # energy, distance, collisions: reinforcement is not comparable
    assert all("**different**" in row for row in rows)
    assert any("Not run: alec-i vs ebii" in line for line in lines)


def test_claims_markdown_counts_verdicts() -> None:
    runs = {"ebii": runs_with(0.6), "eb": runs_with(0.3)}
    lines, counts = claims_markdown(runs)
    assert counts["not run"] == len(CLAIMS) - 1
    assert sum(counts.values()) == len(CLAIMS)
    assert any("**not reproduced** — EBII is close to EB" in line for line in lines)
