"""lab.search: the objective grammar, ranges, and the seeded TPE search — the same seed gives
the same suggestions and results, constraints keep infeasible settings from being the best."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pytest
from pydantic import ValidationError

from agent.presets import get_preset
from lab.search import (
    Constraint,
    ObjectiveError,
    Range,
    SearchSpec,
    parse_objective,
    parse_range,
    run_search,
)
from lab.spec import ExperimentSpec
from lab.study import Setting, StudySpec, settings
from sim.spec import world_preset

BASE = ExperimentSpec(
    controller=get_preset("ebii"),
    world=world_preset("gadanho2003"),
    trials=3,
    steps=4000,
    period=2000,
    seed=1,
)
RANGES = [
    Range(path="controller.qnet.temperature", low=0.02, high=0.5, log=True),
    Range(path="controller.qnet.hidden", low=2, high=12),
]


def test_objective_grammar() -> None:
    o = parse_objective("maximize energy; collisions <= 3; distance >= 0.5")
    assert (o.direction, o.indicator) == ("maximize", "energy")
    assert o.constraints == (Constraint("collisions", "<=", 3.0), Constraint("distance", ">=", 0.5))
    assert parse_objective("  minimise collisions ").direction == "minimize"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("", "empty"),
        ("increase energy", "first clause"),
        ("maximize joy", "unknown indicator 'joy'"),
        ("maximize energy; collisions < 3", "use <= or >="),
        ("maximize energy; collisions <= lots", "'lots' is not a number"),
        ("maximize energy; collisions <= inf", "finite"),
        ("maximize energy;", "empty clause"),
        ("maximize energy; pain <= 3", "unknown indicator 'pain'"),
        ("maximize energy; collisions", "a constraint is"),
    ],
)
def test_objective_errors_name_the_problem(text: str, words: str) -> None:
    with pytest.raises(ObjectiveError, match="objective") as exc:
        parse_objective(text)
    assert words in str(exc.value)


def test_ranges_and_search_spec_validate() -> None:
    assert parse_range("a.b", "0.1:2:log") == Range(path="a.b", low=0.1, high=2, log=True)
    for text in ("1", "1:2:lin", "a:2"):
        with pytest.raises(ValueError, match=r"a\.b"):
            parse_range("a.b", text)
    with pytest.raises(ValidationError, match="above low"):
        Range(path="x", low=2, high=1)
    with pytest.raises(ValidationError, match="above 0"):
        Range(path="x", low=0, high=1, log=True)
    with pytest.raises(ValidationError, match="unknown indicator"):
        SearchSpec(n=2, objective="maximize joy", ranges=RANGES)
    search = SearchSpec(n=2, objective="maximize energy", ranges=RANGES)
    with pytest.raises(ValidationError, match="no axes"):
        StudySpec(name="s", base=BASE, search=search, axes=[{"path": "seed", "values": [1]}])
    with pytest.raises(ValidationError, match="at least one axis"):
        StudySpec(name="s", base=BASE)
    study = StudySpec(name="s", base=BASE, search=search, baselines=["random"])
    assert [m.label for m in settings(study)] == ["random"]


def _fake_run(calls: list[dict[str, Any]]) -> Any:
    """A results document whose energy is 1 − |T − 0.2| and whose collisions are the hidden
    units, per trial and period (no simulation)."""

    def run(m: Setting) -> Mapping[str, Any]:
        calls.append(dict(m.values))
        q = m.spec.controller.qnet
        assert q is not None
        period = {
            "energy": 1 - abs(q.temperature - 0.2),
            "collisions": float(q.hidden),
            "reinforcement": 0.0,
            "distance": 1.0,
        }
        return {"trials": [{"periods": [period, period]} for _ in range(m.spec.trials)]}

    return run


def _study(objective: str, n: int = 14, seed: int = 3) -> StudySpec:
    search = SearchSpec(n=n, objective=objective, ranges=RANGES, seed=seed, startup=4)
    return StudySpec(name="s", base=BASE, search=search)


def test_same_seed_same_search_other_seed_other_search() -> None:
    a, b, c = [], [], []
    ra = run_search(_study("maximize energy"), _fake_run(a))
    rb = run_search(_study("maximize energy"), _fake_run(b))
    run_search(_study("maximize energy", seed=4), _fake_run(c))
    assert a == b and ra.history == rb.history and ra.best == rb.best
    assert a != c
    assert all(isinstance(v["controller.qnet.hidden"], int) for v in a)
    assert all(0.02 <= v["controller.qnet.temperature"] <= 0.5 for v in a)
    assert [m.label.split()[0] for m in ra.members] == [f"#{i}" for i in range(14)]


def test_constraints_keep_infeasible_settings_from_the_best() -> None:
    calls: list[dict[str, Any]] = []
    result = run_search(_study("maximize energy; collisions <= 5"), _fake_run(calls))
    feasible = [h for h in result.history if h["feasible"]]
    assert feasible and len(feasible) < len(result.history)
    assert all(
        (h["values"]["controller.qnet.hidden"] <= 5) == h["feasible"] for h in result.history
    )
    best = result.history[result.best]  # type: ignore[index]
    assert best["feasible"] and best["objective"] == max(h["objective"] for h in feasible)
    for h in result.history:
        assert math.isclose(h["violations"][0], h["values"]["controller.qnet.hidden"] - 5)

    none = run_search(_study("minimize energy; collisions <= 1", n=3), _fake_run([]))
    assert none.best is None and not any(h["feasible"] for h in none.history)
