"""Imported trials can be watched: asking for one (its rule table, or `POST .../resimulate` as
the live view does) re-simulates it on the executor, stores its checkpoints and compares every
period with the imported indicators — `verified` for a faithful file, `mismatch` at the first
altered period and indicator otherwise. The dispatcher writes; the worker only computes."""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend.executors import LocalExecutor
from lab.spec import ExperimentSpec
from tests.backend.helpers import Api, make_settings, start_api

Doc = dict[str, Any]


@pytest.fixture(scope="module")
def doc() -> Doc:
    """A small results document of a controller with rules: alec-ii, 2 trials × 3 periods."""
    from agent.presets import get_preset
    from lab.results import ResultsDocument, run_experiment

    spec = ExperimentSpec(controller=get_preset("alec-ii"), trials=2, steps=3000, period=1000)
    logs, _, sps = run_experiment(spec)
    return ResultsDocument.from_run(spec, logs, sps, "alec-ii").dump()


@pytest.fixture
def api(sqlite_db: str, tmp_path: Path, executor: LocalExecutor) -> Iterator[Api]:
    yield from start_api(make_settings(sqlite_db, tmp_path), executor)


def _import(api: Api, doc: Doc) -> int:
    r = api.client.post(
        "/api/experiments/import",
        content=json.dumps(doc),
        headers={**api.submit, "Content-Type": "application/json"},
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def _trial(api: Api, exp: int, index: int) -> dict[str, Any]:
    trials = api.client.get(f"/api/experiments/{exp}/trials").json()["data"]
    out: dict[str, Any] = trials[index]
    return out


def _settled(api: Api, exp: int, index: int, timeout: float = 120.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        t = _trial(api, exp, index)
        if t["verification"] in ("verified", "mismatch"):
            return t
        assert time.monotonic() < deadline, t
        time.sleep(0.2)


def test_asking_for_an_imported_trials_rules_rebuilds_and_verifies_it(api: Api, doc: Doc) -> None:
    exp = _import(api, doc)
    assert _trial(api, exp, 1)["verification"] is None  # nothing happens until someone asks
    r = api.client.get(f"/api/experiments/{exp}/trials/1/rules")
    assert r.status_code == 404 and "being re-simulated" in r.json()["detail"], r.text
    t = _settled(api, exp, 1)
    assert t["verification"] == "verified" and t["verification_detail"] is None, t
    assert t["resimulation"] is None and t["status"] == "completed" and t["periods_done"] == 3
    periods = api.client.get(f"/api/experiments/{exp}/trials/1/checkpoints").json()["periods"]
    assert periods[-1] == 2  # the last period's checkpoint, at least
    r = api.client.get(f"/api/experiments/{exp}/trials/1/rules")
    assert r.status_code == 200 and r.json()["period"] == 2
    # the imported results are untouched, and the other trial was never asked for
    got = api.client.get(f"/api/experiments/{exp}/trials/1/periods").json()["data"]
    assert [p["values"]["energy"] for p in got] == [
        p["energy"] for p in doc["trials"][1]["periods"]
    ]
    assert _trial(api, exp, 0)["verification"] is None
    # once checkpointed, asking again does nothing
    r = api.client.post(f"/api/experiments/{exp}/trials/1/resimulate")
    assert r.status_code == 200 and r.json()["verification"] == "verified"


def test_an_altered_period_is_a_mismatch_at_that_period(api: Api, doc: Doc) -> None:
    altered = copy.deepcopy(doc)
    altered["trials"][0]["periods"][1]["energy"] *= 0.75  # still a valid energy (0–1)
    exp = _import(api, altered)
    r = api.client.post(f"/api/experiments/{exp}/trials/0/resimulate")
    assert r.status_code == 202, r.text
    assert r.json()["verification"] == "resimulating"
    assert r.json()["resimulation"]["periods_total"] == 3
    t = _settled(api, exp, 0)
    assert t["verification"] == "mismatch", t
    assert t["verification_detail"].startswith("period 1, energy: the file has "), t


def test_experiments_run_here_are_not_resimulated(api: Api) -> None:
    made = api.create({"preset": "random", "trials": 1, "steps": 1000, "period": 500})
    api.wait(made["id"])
    r = api.client.post(f"/api/experiments/{made['id']}/trials/0/resimulate")
    assert r.status_code == 200 and r.json()["verification"] is None


def test_a_resimulation_left_unfinished_continues_after_a_restart(
    sqlite_db: str, tmp_path: Path, executor: LocalExecutor, doc: Doc
) -> None:
    from lab.runner import run_batch

    settings = make_settings(sqlite_db, tmp_path)
    first = start_api(settings, executor, paused=True)
    api = next(first)
    exp = _import(api, doc)
    # What a server stopped after period 0 of trial 1's re-simulation leaves behind.
    spec = ExperimentSpec.model_validate(doc["spec"])
    blob = next(iter(run_batch(spec, [1]))).checkpoints[1]
    api.services.store.record_resimulation(exp, 1, {1: (0, blob)}, "resimulating", None, 10)
    first.close()
    again = start_api(settings, executor)
    api = next(again)
    try:
        t = _settled(api, exp, 1)
        assert t["verification"] == "verified", t
        periods = api.client.get(f"/api/experiments/{exp}/trials/1/checkpoints").json()
        assert periods["periods"][-1] == 2
    finally:
        again.close()


def test_deleting_an_experiment_under_re_simulation_stops_it(
    api: Api, doc: Doc, caplog: pytest.LogCaptureFixture
) -> None:
    exp = _import(api, doc)
    assert api.client.post(f"/api/experiments/{exp}/trials/0/resimulate").status_code == 202
    assert api.client.delete(f"/api/experiments/{exp}", headers=api.admin).status_code == 204
    assert api.services.dispatcher is not None
    assert api.services.dispatcher.resimulation(exp, 0) is None
    again = _import(api, doc)  # the same document, stored anew: the service goes on
    assert api.client.post(f"/api/experiments/{again}/trials/1/resimulate").status_code == 202
    assert _settled(api, again, 1)["verification"] == "verified"
    assert not [r for r in caplog.records if r.name == "alec.dispatcher" and r.levelno >= 40]
