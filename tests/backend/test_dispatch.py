"""The dispatcher with real worker processes: results, cancel, delete, SIGKILLed workers,
bounded retries, progress events. Every stored indicator is compared with `run_batch` run
directly in this process (results depend only on the experiment and the trial index)."""

from __future__ import annotations

import json
import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from backend.executors import LocalExecutor
from lab.spec import ExperimentSpec
from tests.backend.helpers import Api, make_settings, start_api

SMALL = {"preset": "alec-ii", "trials": 3, "steps": 4000, "period": 1000, "seed": 3}


def reference(spec_json: object) -> dict[tuple[int, int], dict[str, float]]:
    """Every (trial, period) of an uninterrupted run, straight from lab.runner."""
    from lab.runner import run_batch

    spec = ExperimentSpec.model_validate(spec_json)
    out = {}
    for ev in run_batch(spec, range(spec.trials)):
        for r in ev.records:
            out[(r.trial, r.period)] = r.values
    return out


def stored(api: Api, exp: dict[str, object]) -> dict[tuple[int, int], dict[str, float]]:
    out = {}
    for t in range(int(exp["trials_total"])):  # type: ignore[call-overload]
        body = api.client.get(f"/api/experiments/{exp['id']}/trials/{t}/periods").json()
        for p in body["data"]:
            out[(t, p["period"])] = p["values"]
    return out


def wait_progress(api: Api, exp_id: object, at_least: float, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        e = api.client.get(f"/api/experiments/{exp_id}").json()
        if e["progress"] >= at_least:
            return
        assert e["status"] == "running" or e["status"] == "queued", e
        time.sleep(0.02)
    raise AssertionError(f"progress never reached {at_least}")


def test_experiment_completes_with_the_runner_s_results(api: Api) -> None:
    exp = api.create(SMALL)
    done = api.wait(exp["id"])
    assert done["status"] == "completed", done["error"]
    assert done["progress"] == 1.0 and done["trials_done"] == 3
    assert done["started_at"] and done["finished_at"]
    got = stored(api, done)
    assert got == reference(done["spec"])  # bit-identical, nothing lost or duplicated

    curves = api.client.get(f"/api/experiments/{exp['id']}/curves?trials=true").json()
    assert curves["periods"] == [0, 1, 2, 3]
    energy = np.array([[got[(t, p)]["energy"] for p in range(4)] for t in range(3)])
    np.testing.assert_allclose(curves["indicators"]["energy"]["mean"], energy.mean(axis=0))
    assert curves["indicators"]["energy"]["n"] == [3, 3, 3, 3]
    assert curves["trials"]["energy"] == energy.tolist()
    assert set(curves["indicators"]) >= {"reinforcement", "energy", "distance", "collisions"}

    summary = api.client.get(f"/api/experiments/{exp['id']}/summary").json()
    assert summary["last_periods"] == 1 and summary["indicators"]["energy"]["n"] == 3
    assert summary["indicators"]["energy"]["mean"] == pytest.approx(energy[:, -1].mean())

    cps = api.client.get(f"/api/experiments/{exp['id']}/trials/1/checkpoints").json()
    assert cps["periods"][-1] == 3
    blob = api.client.get(f"/api/experiments/{exp['id']}/trials/1/checkpoints/3")
    assert blob.headers["content-type"] == "application/octet-stream"
    from lab.runner import checkpoint_period

    assert checkpoint_period(blob.content) == 3
    assert api.client.get(f"/api/experiments/{exp['id']}/trials/1/checkpoints/2").status_code == 404
    rules = api.client.get(f"/api/experiments/{exp['id']}/trials/1/rules?period=3").json()
    assert rules["period"] == 3 and isinstance(rules["rules"], list)

    trials = api.client.get(f"/api/experiments/{exp['id']}/trials").json()["data"]
    assert all(t["status"] == "completed" and t["periods_done"] == 4 for t in trials)


def test_curves_are_cached_per_revision_with_etag(api: Api) -> None:
    exp = api.create({**SMALL, "trials": 2, "steps": 2000})
    api.wait(exp["id"])
    url = f"/api/experiments/{exp['id']}/curves"
    first = api.client.get(url)
    etag = first.headers["etag"]
    assert api.client.get(url, headers={"If-None-Match": etag}).status_code == 304
    assert api.client.get(url).content == first.content


def test_progress_events_stream_until_completion(api: Api) -> None:
    exp = api.create({**SMALL, "steps": 6000})
    seen = []
    with api.client.stream("GET", f"/api/experiments/{exp['id']}/events") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("data:"):
                seen.append(json.loads(line[5:]))
    assert seen[-1]["status"] == "completed" and seen[-1]["progress"] == 1.0
    progress = [e["progress"] for e in seen]
    assert progress == sorted(progress) and len(seen) >= 3


@pytest.fixture
def long_api(sqlite_db: str, tmp_path: Path, executor: LocalExecutor) -> Iterator[Api]:
    yield from start_api(make_settings(sqlite_db, tmp_path, batch_size=1), executor)


LONG = {"preset": "ebii", "trials": 2, "steps": 400_000, "period": 1000}


def test_cancel_stops_within_one_period(long_api: Api, executor: LocalExecutor) -> None:
    exp = long_api.create(LONG)
    wait_progress(long_api, exp["id"], 0.005)
    r = long_api.client.post(f"/api/experiments/{exp['id']}/cancel", headers=long_api.submit)
    assert r.json()["status"] == "cancelled"
    at_cancel = r.json()["periods_done"]
    deadline = time.monotonic() + 30
    while executor.free_slots() < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert executor.free_slots() == 2  # both workers stopped
    after = long_api.client.get(f"/api/experiments/{exp['id']}").json()
    assert after["status"] == "cancelled" and after["periods_done"] == at_cancel
    trials = long_api.client.get(f"/api/experiments/{exp['id']}/trials").json()["data"]
    assert {t["status"] for t in trials} == {"cancelled"}


def test_delete_a_running_experiment(long_api: Api, executor: LocalExecutor) -> None:
    exp = long_api.create(LONG)
    wait_progress(long_api, exp["id"], 0.002)
    r = long_api.client.delete(f"/api/experiments/{exp['id']}", headers=long_api.admin)
    assert r.status_code == 204
    assert long_api.client.get(f"/api/experiments/{exp['id']}").status_code == 404
    deadline = time.monotonic() + 30
    while executor.free_slots() < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert executor.free_slots() == 2
    assert long_api.services.store.period_results_raw(int(exp["id"])) == []  # type: ignore[call-overload]


KILL = {"preset": "alec-ii", "trials": 2, "steps": 30_000, "period": 1000, "seed": 11}


def wait_every_trial(api: Api, exp_id: object, periods: int, timeout: float = 120) -> None:
    """Until every trial has stored `periods` periods: whichever worker is killed then, its
    trial has checkpoints to resume from (the experiment's progress alone can be one trial's)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        trials = api.client.get(f"/api/experiments/{exp_id}/trials").json()["data"]
        if trials and min(t["periods_done"] for t in trials) >= periods:
            return
        time.sleep(0.02)
    raise AssertionError(f"not every trial reached {periods} periods")


def test_sigkilled_worker_resumes_from_checkpoints(long_api: Api, executor: LocalExecutor) -> None:
    exp = long_api.create(KILL)
    wait_every_trial(long_api, exp["id"], 6)
    victim = executor.busy_pids()[0]
    os.kill(victim, signal.SIGKILL)
    done = long_api.wait(exp["id"], timeout=180)
    assert done["status"] == "completed", done["error"]
    assert victim not in executor.worker_pids()
    trials = long_api.client.get(f"/api/experiments/{exp['id']}/trials").json()["data"]
    assert sorted(t["attempts"] for t in trials) == [0, 1]
    assert "died" in next(t["error"] for t in trials if t["attempts"])
    assert stored(long_api, done) == reference(done["spec"])
    metrics = long_api.client.get("/metrics").text
    assert "alec_batches_retried_total 1" in metrics
    resumed = int(re.search(r"^alec_periods_resumed_total (\d+)$", metrics, re.M)[1])  # type: ignore[index]
    assert resumed >= 3  # the retry started from a checkpoint (killed after >= 6 of 30 periods)


def test_a_trial_fails_after_max_attempts(
    sqlite_db: str, tmp_path: Path, executor: LocalExecutor
) -> None:
    settings = make_settings(sqlite_db, tmp_path, batch_size=1, max_attempts=1)
    for api in start_api(settings, executor):
        exp = api.create({**KILL, "steps": 200_000})
        wait_progress(api, exp["id"], 0.01)
        os.kill(executor.busy_pids()[0], signal.SIGKILL)
        done = api.wait(exp["id"], timeout=60)
        assert done["status"] == "failed"
        assert "failed 1 times" in str(done["error"]) and "died" in str(done["error"])
        trials = api.client.get(f"/api/experiments/{exp['id']}/trials").json()["data"]
        assert "failed" in {t["status"] for t in trials}
        assert "running" not in {t["status"] for t in trials}
