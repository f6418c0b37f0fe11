"""lab.study: grid and zip expansion, bad paths and values named, the table by hand."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from agent.presets import get_preset
from lab.results import ResultsDocument
from lab.spec import ExperimentSpec
from lab.stats import Z95, ranova
from lab.study import (
    MAX_LABEL,
    Axis,
    StudyError,
    StudySpec,
    bounded_label,
    results_paths,
    run_local,
    settings,
    short_names,
    table,
    write_study,
)

BASE = ExperimentSpec(controller=get_preset("ebii"), trials=2, steps=4000, period=2000)
temps = st.lists(
    st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.3, 1.0]), min_size=1, max_size=4, unique=True
)
rates = st.lists(st.sampled_from([0.001, 0.01, 0.03, 0.1]), min_size=1, max_size=3, unique=True)


def _study(*axes: Axis, **kw: object) -> StudySpec:
    return StudySpec.model_validate({"name": "s", "base": BASE, "axes": axes, **kw})


@hsettings(max_examples=25, deadline=None)
@given(temps, rates)
def test_grid_is_every_combination_in_order(t: list[float], lr: list[float]) -> None:
    s = settings(
        _study(
            Axis(path="controller.qnet.temperature", values=t),
            Axis(path="controller.qnet.learning_rate", values=lr),
        )
    )
    assert [
        (x.spec.controller.qnet.temperature, x.spec.controller.qnet.learning_rate) for x in s
    ] == [  # type: ignore[union-attr]
        (a, b) for a in t for b in lr
    ]
    assert len({x.label for x in s}) == len(s)
    for x in s:  # nothing else changed
        assert x.spec.model_copy(update={"controller": BASE.controller}) == BASE


@hsettings(max_examples=25, deadline=None)
@given(temps)
def test_zip_pairs_the_ith_values(t: list[float]) -> None:
    g = [round(0.1 + 0.1 * i, 2) for i in range(len(t))]
    s = settings(
        _study(
            Axis(path="controller.qnet.temperature", values=t),
            Axis(path="controller.qnet.gamma", values=g),
            mode="zip",
            baselines=["random"],
        )
    )
    assert [x.values for x in s[:-1]] == [
        {"controller.qnet.temperature": a, "controller.qnet.gamma": b}
        for a, b in zip(t, g, strict=True)
    ]
    assert s[-1].baseline == "random" and s[-1].spec.controller == get_preset("random")
    assert s[-1].spec.world == BASE.world and s[-1].spec.trials == BASE.trials


@pytest.mark.parametrize(
    ("path", "value", "words"),
    [
        (
            "controller.qnet.temprature",
            0.1,
            "axis controller.qnet.temprature: controller.qnet has no field 'temprature'",
        ),
        ("nope", 1, "axis nope: the experiment spec has no field 'nope'"),
        ("trials.x", 1, "axis trials.x: trials has no field 'x'"),
        ("controller.qnet.temperature", -1, "axis controller.qnet.temperature: value -1 refused"),
        (
            "controller.qnet.temperature",
            "hot",
            'axis controller.qnet.temperature: value "hot" refused',
        ),
        ("trials", 1.5, "axis trials: value 1.5 refused"),
        ("period", 3, "axis period: value 3 refused (period: must divide steps)"),
    ],
)
def test_bad_axis_names_axis_and_value(path: str, value: object, words: str) -> None:
    with pytest.raises(StudyError) as e:
        settings(_study(Axis(path=path, values=[value])))
    assert words in str(e.value)


def test_spec_checks() -> None:
    t = Axis(path="controller.qnet.temperature", values=[0.1, 0.2])
    with pytest.raises(ValueError, match="equally many"):
        _study(t, Axis(path="controller.qnet.gamma", values=[0.5]), mode="zip")
    with pytest.raises(ValueError, match="given twice"):
        _study(t, t)
    with pytest.raises(ValueError, match="unknown preset"):
        _study(t, baselines=["nope"])


def test_table_by_hand() -> None:
    rng = np.random.default_rng(0)
    study = _study(
        Axis(path="controller.qnet.temperature", values=[0.1]),
        baselines=["random"],
        permutations=500,
    )
    members = settings(study)
    a = {"energy": rng.random((5, 2)), "collisions": rng.random((5, 2))}
    b = {"energy": rng.random((4, 2)), "collisions": rng.random((4, 2))}
    rows = table(study, members, [a, b])
    per_trial = a["energy"][:, -1]
    cell = rows[0]["indicators"]["energy"]
    assert cell["n"] == 5 and math.isclose(cell["mean"], per_trial.mean())
    assert math.isclose(cell["ci95"], Z95 * per_trial.std(ddof=1) / math.sqrt(5))
    assert (
        rows[0]["verdicts"]["energy"] == ranova(a["energy"], b["energy"], permutations=500).verdict
    )
    assert rows[1]["verdicts"] == {} and rows[1]["baseline"] == "random"
    assert table(study, members, [None, b])[0]["indicators"] == {}


def test_member_preset_is_the_presets_while_the_controller_is_unchanged() -> None:
    from lab.study import member_preset

    axes = (
        Axis(path="world.energy.gain", values=[0.05]),
        Axis(path="controller.qnet.temperature", values=[0.05]),
    )
    study = _study(axes[0], base_label="ebii", baselines=["random"])
    world, baseline = settings(study)
    assert member_preset(study, world) == "ebii" and member_preset(study, baseline) == "random"
    tuned = _study(axes[1], base_label="ebii")
    assert member_preset(tuned, settings(tuned)[0]) is None  # no longer the preset's controller
    custom = _study(axes[0], base_label="my-ebii")  # not a preset's name
    assert member_preset(custom, settings(custom)[0]) is None
    renamed = _study(axes[0], base_label="random")  # a preset's name, another controller
    assert member_preset(renamed, settings(renamed)[0]) is None


def test_axes_ending_alike_are_named_by_their_shortest_distinct_suffixes() -> None:
    assert short_names(["a.feelings.hunger", "a.hormone.hunger", "b.bias"]) == [
        "feelings.hunger",
        "hormone.hunger",
        "bias",
    ]
    assert short_names(["x.gamma", "x.y.gamma"]) == ["x.gamma", "y.gamma"]


def test_long_labels_are_bounded_distinct_and_their_results_files_read_back(tmp_path: Path) -> None:
    """Three zipped EB axes, two of them ending in `hunger`: the labels once ran to ~150
    characters, over the 100 a results file's controller label holds, so the sweep wrote files
    that `alec report` then refused. Now every label fits, they stay distinct, and each file
    reads."""
    emotion = "controller.goal.emotion.sadness"
    base = ExperimentSpec(controller=get_preset("eb"), trials=1, steps=400, period=200)
    study = StudySpec.model_validate(
        {
            "name": "eb",
            "base": base,
            "base_label": "eb with a long label " * 3,
            "mode": "zip",
            "axes": [
                Axis(path=f"{emotion}.feelings.hunger", values=[1.0, 0.7]),
                Axis(path=f"{emotion}.hormone.hunger", values=[0.2, 0.0]),
            ],
        }
    )
    members = settings(study)
    assert all(len(m.label) <= MAX_LABEL for m in members)
    assert len({m.label for m in members}) == len(members)
    assert "hormone.hunger=0" in bounded_label("eb hormone.hunger=0")
    doc = write_study(tmp_path / "eb.json", study, members, run_local(members))
    for path in results_paths(tmp_path / "eb.json", doc) or []:
        assert ResultsDocument.read(path, level="complete").controller in {m.label for m in members}
