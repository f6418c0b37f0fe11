"""Contract tests over every preset: determinism, batch invariance, checkpoint round trip."""

from __future__ import annotations

import numpy as np
import pytest

from agent.presets import PRESETS, get_preset
from lab.runner import Batch, checkpoint_period, decode_checkpoint, rules_at, run_batch
from lab.spec import ExperimentSpec

NAMES = sorted(PRESETS)


def small(name: str, trials: int = 6) -> ExperimentSpec:
    return ExperimentSpec(
        controller=get_preset(name), trials=trials, steps=2000, period=1000, seed=7
    )


def trajectory(batch: Batch, k: int, steps: int, t0: int = 0) -> np.ndarray:
    """Poses and energy of the k-th trial of a batch over `steps` steps."""
    rows = []
    for t in range(t0, t0 + steps):
        batch.run_steps(t, 1)
        w = batch.world
        rows.append(
            (w.x[k], w.y[k], w.a[k], w.energy[k], batch.ctrl.behaviour[k], batch.ctrl.phi[k])
        )
    return np.array(rows)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_trajectory_and_batch_invariance(name: str) -> None:
    exp = small(name)
    alone = trajectory(Batch(exp, [3]), 0, 1500)
    again = trajectory(Batch(exp, [3]), 0, 1500)
    batched = trajectory(Batch(exp, [5, 0, 3, 1, 4, 2]), 2, 1500)
    assert np.array_equal(alone, again)
    assert np.array_equal(alone, batched), "trial 3 differs when run inside a batch"


@pytest.mark.parametrize("name", NAMES)
def test_checkpoint_resume_is_bit_identical(name: str) -> None:
    exp = small(name, trials=3)
    full = list(run_batch(exp, [0, 1, 2]))
    first = next(iter(run_batch(exp, [2, 0, 1], checkpoint_every=1)))
    assert first.period == 0
    resumed = list(run_batch(exp, [0, 1, 2], resume=first.checkpoints))
    assert [e.period for e in resumed] == [1]
    assert resumed[0].records == full[1].records
    assert resumed[0].checkpoints == full[1].checkpoints
    assert checkpoint_period(resumed[0].checkpoints[1]) == 1


def test_ebii_checkpoint_is_at_most_64_kb() -> None:
    exp = small("ebii", trials=1)
    blob = next(iter(run_batch(exp, [0]))).checkpoints[0]
    assert len(blob) <= 64 * 1024
    meta, arrays = decode_checkpoint(blob)
    assert meta["trial"] == 0
    assert "w.rng" in arrays


def test_different_seeds_differ() -> None:
    a = trajectory(Batch(small("random"), [0]), 0, 300)
    b = trajectory(Batch(small("random").model_copy(update={"seed": 8}), [0]), 0, 300)
    assert not np.array_equal(a, b)


def test_resume_refuses_a_foreign_checkpoint() -> None:
    blob = next(iter(run_batch(small("ebii"), [0]))).checkpoints[0]
    with pytest.raises(ValueError, match="another experiment"):
        list(run_batch(small("ebii").model_copy(update={"seed": 1}), [0], resume={0: blob}))
    with pytest.raises(ValueError, match="trial"):
        list(run_batch(small("ebii"), [1], resume={1: blob}))


def test_rules_at_reads_the_rule_set_of_a_checkpoint() -> None:
    exp = ExperimentSpec(controller=get_preset("alec-ii"), trials=1, steps=10_000, period=5000)
    events = list(run_batch(exp, [0]))
    rules = rules_at(exp, events[-1].checkpoints[0])
    assert rules is not None and len(rules) > 0
    assert {"condition", "behaviour", "pm", "nm", "sr", "matches"} <= set(rules[0])
    assert rules_at(small("ebii"), next(iter(run_batch(small("ebii"), [0]))).checkpoints[0]) is None


def test_indices_are_validated() -> None:
    with pytest.raises(ValueError, match="distinct"):
        Batch(small("random"), [1, 1])
    with pytest.raises(ValueError, match="outside"):
        Batch(small("random"), [6])


def test_clarions_two_criteria_differ_from_alec_i_only_by_the_second() -> None:
    """Footnote 2's preset with its second threshold set to T_success is ALEC I, bit for bit;
    at 0 (the preset) the rule statistics, and so the run, change."""
    one = get_preset("alec-i")
    two = get_preset("alec-i-two-criteria")
    assert two.cognitive is not None and two.cognitive.t_modify == 0.0
    same = two.model_copy(
        update={
            "name": "alec-i",
            "cognitive": two.cognitive.model_copy(update={"t_modify": one.cognitive.t_success}),
        }
    )

    def counts(spec: object) -> tuple[list[object], np.ndarray]:
        exp = ExperimentSpec.model_validate(
            {"controller": spec, "trials": 2, "steps": 20000, "period": 10000, "seed": 3}
        )
        batch = Batch(exp, [0, 1])
        records = [batch.run_period() or batch.acc.copy() for _ in range(2)]
        assert batch.ctrl.rules is not None
        return records, batch.ctrl.rules.match_all.copy()

    base, base_counts = counts(one)
    alike, alike_counts = counts(same)
    _, other_counts = counts(two)
    assert np.array_equal(base_counts, alike_counts)
    assert all(np.array_equal(a, b) for a, b in zip(base, alike, strict=True))
    assert not np.array_equal(base_counts, other_counts)
