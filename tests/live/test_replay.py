"""The replay engine: a checkpoint's continuation is exactly what the run computed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agent.events import describe_events
from agent.spec import BEHAVIOURS, INPUTS
from lab.bundle import save_bundle
from live.replay import TRAIL_STEPS, Replay
from live.session import default_start
from live.source import SourceError, bundle_source

from .conftest import ShortRun


@pytest.mark.parametrize("trial", [0, 1])
@pytest.mark.parametrize("period", [1, 2, 3])
def test_replay_from_checkpoint_reproduces_the_next_period(
    short_run: ShortRun, trial: int, period: int
) -> None:
    exp = short_run.exp
    replay = Replay(exp, trial, short_run.blobs[trial][period - 1])
    assert replay.t == period * exp.period
    assert replay.advance(exp.period) == exp.period
    [record] = replay.completed
    assert record.period == period
    assert record.values == short_run.values[trial][period]  # bit-identical floats


def test_replay_from_step_0_reproduces_the_first_periods(short_run: ShortRun) -> None:
    replay = Replay(short_run.exp, 1)
    assert (replay.t, replay.start_period) == (0, -1)
    replay.advance(2 * short_run.exp.period)
    assert [r.values for r in replay.completed] == [short_run.values[1][p] for p in (0, 1)]


def test_replay_stops_at_the_end_of_the_trial(short_run: ShortRun) -> None:
    exp = short_run.exp
    replay = Replay(exp, 0, short_run.blobs[0][exp.n_periods - 2])
    assert replay.advance(10 * exp.period) == exp.period
    assert replay.done and replay.t == exp.steps
    assert replay.advance(5) == 0


def test_trigger_log_trail_and_snapshot(short_run: ShortRun) -> None:
    replay = Replay(short_run.exp, 0, short_run.blobs[0][0])
    replay.advance(TRAIL_STEPS + 50)
    assert replay.triggers > 0 and replay.events
    for e in replay.events:
        assert e.behaviour in BEHAVIOURS and e.previous in BEHAVIOURS
        assert "trigger" not in e.events
        assert set(e.events) <= set(describe_events((1 << 20) - 1))
    trail = replay.trail_points()
    assert trail.shape == (TRAIL_STEPS, 2)
    assert tuple(trail[-1]) == (replay.world.x[0], replay.world.y[0])
    snap = replay.snapshot()
    assert snap.t == replay.t and snap.behaviour in BEHAVIOURS
    assert set(snap.inputs) == set(INPUTS)
    assert all(s in (0, 1, 2) for s in snap.states)
    json.dumps(snap.__dict__)  # plain values only


def test_rules_mark_the_current_state(short_run: ShortRun) -> None:
    replay = Replay(short_run.exp, 1, short_run.blobs[1][2])  # trial 1 has extracted rules
    replay.advance(10)
    rules = replay.rules()
    assert rules, "ALEC II has rules after a few periods"
    x = replay.inputs()
    for r in rules:
        inside = all(
            lo <= v <= hi or np.isclose(v, hi)
            for (lo, hi), v in zip((r["condition"][n] for n in INPUTS), x, strict=True)
        )
        if r["matches"]:
            assert inside


def test_a_checkpoint_of_another_trial_is_refused(short_run: ShortRun) -> None:
    with pytest.raises(ValueError, match="checkpoint of trial 1"):
        Replay(short_run.exp, 0, short_run.blobs[1][0])


def test_default_start_is_the_newest_checkpoint_with_steps_after_it() -> None:
    assert default_start([], 4) == -1
    assert default_start([0, 1, 2], 4) == 2
    assert default_start([0, 1, 2, 3], 4) == 2
    assert default_start([3], 4) == -1


def test_bundle_source(short_run: ShortRun, tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    last = short_run.exp.n_periods - 1
    save_bundle(path, short_run.exp, "alec-ii", [], {t: short_run.blobs[t][last] for t in (0, 1)})
    source = bundle_source(path)
    [info] = source.experiments()
    assert info.trials == 2 and "alec-ii" in info.name
    assert source.checkpoints(info.id, 1) == [last]
    assert source.checkpoint(info.id, 1, last) == short_run.blobs[1][last]
    with pytest.raises(SourceError):
        source.checkpoint(info.id, 1, 0)
    (tmp_path / "bad.npz").write_bytes(b"not a bundle")
    with pytest.raises(SourceError, match="not an alec checkpoint bundle"):
        bundle_source(tmp_path / "bad.npz")
