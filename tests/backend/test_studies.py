"""/api/studies on SQLite and PostgreSQL with the real local executor: a study's experiments are
ordinary experiments (bit-identical to submitting them one by one), its table is lab.stats'
summary and verdict, bad axes are 422s naming the axis and value, cancel cancels them all."""

from __future__ import annotations

import json
import math
from collections.abc import Generator
from typing import Any, cast

import numpy as np

from lab.indicators import INDICATORS
from lab.stats import Z95
from tests.backend.helpers import Api

INDICATOR_NAMES = set(INDICATORS)
TINY: dict[str, Any] = {"trials": 2, "steps": 4000, "period": 2000, "seed": 3}
STUDY: dict[str, Any] = {
    "name": "T sweep",
    "preset": "ebii",
    **TINY,
    "axes": [{"path": "controller.qnet.temperature", "values": [0.05, 0.3]}],
    "baselines": ["random"],
    "permutations": 200,
}


def _post(api: Api, body: dict[str, Any]) -> Any:
    return api.client.post("/api/studies", json=body, headers=api.submit)


def _raw(api: Api, exp_id: int) -> list[tuple[int, int, dict[str, float]]]:
    rows = api.services.store.period_results_raw(exp_id)
    return [(t, p, {k: float(x) for k, x in v.items()}) for t, p, v in rows]


def _bits(api: Api, exp_id: int) -> list[tuple[int, int, dict[str, str]]]:
    """Every stored period result, each float as its exact hex (bit for bit)."""
    return [(t, p, {k: x.hex() for k, x in v.items()}) for t, p, v in _raw(api, exp_id)]


def test_study_runs_like_its_experiments_one_by_one(api: Api) -> None:
    r = _post(api, STUDY)
    assert r.status_code == 201, r.text
    study = r.json()
    assert [s["label"] for s in study["settings"]] == [
        "ebii temperature=0.05",
        "ebii temperature=0.3",
        "random",
    ]
    # the local executor may already have picked the first experiment up
    assert study["status"] in ("queued", "running")
    ids = study["experiments"]
    for i in ids:
        assert api.wait(i)["status"] == "completed"
    done = api.client.get(f"/api/studies/{study['id']}").json()
    assert done["status"] == "completed" and done["progress"] == 1.0
    assert done["baseline"] == "random" and done["summary_periods"] == 1

    # The same experiments submitted one by one give the same stored numbers, bit for bit.
    for i in ids:
        spec = api.client.get(f"/api/experiments/{i}").json()["spec"]
        body = {k: spec[k] for k in ("controller", "world", "trials", "steps", "period", "seed")}
        alone = api.create(body)
        assert api.wait(alone["id"])["status"] == "completed"
        assert _bits(api, alone["id"]) == _bits(api, i)
    temps = [api.client.get(f"/api/experiments/{i}").json()["spec"] for i in ids]
    assert [t["controller"]["qnet"]["temperature"] for t in temps[:2]] == [0.05, 0.3]
    assert temps[2]["controller"]["selector"] == "random"

    # The table's cells by hand: each trial's last period, mean ± 1.96 s/√n over the 2 trials.
    for row, i in zip(done["settings"], ids, strict=True):
        assert row["experiment_id"] == i and row["status"] == "completed"
        last = {t: v for t, p, v in _raw(api, i) if p == 1}
        for name, cell in row["indicators"].items():
            x = np.array([last[0][name], last[1][name]])
            assert cell["n"] == 2
            assert math.isclose(cell["mean"], x.mean(), rel_tol=1e-12, abs_tol=1e-12)
            half = Z95 * x.std(ddof=1) / math.sqrt(2)
            assert math.isclose(cell["ci95"], half, rel_tol=1e-9, abs_tol=1e-12)
        if row["baseline"] is None:
            assert set(row["verdicts"]) == set(row["indicators"])
            # 2 trials: nothing can be "different" at K=200, and "same" has too few trials
            assert all(v in ("inconclusive", "too few trials") for v in row["verdicts"].values())
        else:
            assert row["verdicts"] == {}

    listed = api.client.get("/api/studies").json()
    assert listed["count"] == 1
    assert listed["data"][0]["status"] == "completed" and listed["data"][0]["settings"] == 3


def test_bad_axes_are_422_naming_axis_and_value(paused_api: Api) -> None:
    cases = [
        ({"path": "controller.qnet.temprature", "values": [0.1]}, "controller.qnet.temprature"),
        ({"path": "controller.qnet.temperature", "values": [0.1, -1]}, "value -1"),
        ({"path": "controller.qnet.temperature", "values": ["hot"]}, 'value "hot"'),
        ({"path": "period", "values": [3]}, "axis period: value 3"),
    ]
    for axis, words in cases:
        r = _post(paused_api, {**STUDY, "axes": [axis]})
        assert r.status_code == 422, r.text
        msg = r.json()["message"]
        assert words in msg and axis["path"] in msg, msg
    r = _post(paused_api, {**STUDY, "baselines": ["nope"]})
    assert r.status_code == 422 and "unknown preset" in r.text
    r = _post(
        paused_api,
        {
            **STUDY,
            "mode": "zip",
            "axes": [*STUDY["axes"], {"path": "controller.qnet.gamma", "values": [0.7]}],
        },
    )
    assert r.status_code == 422 and "equally many" in r.text
    assert paused_api.client.get("/api/experiments").json()["count"] == 0
    assert paused_api.client.get("/api/studies").json()["count"] == 0
    assert paused_api.client.post("/api/studies", json=STUDY).status_code == 401


def test_grid_and_zip_expand(paused_api: Api) -> None:
    axes = [
        {"path": "controller.qnet.temperature", "values": [0.05, 0.1]},
        {"path": "controller.qnet.learning_rate", "values": [0.01, 0.03]},
    ]
    grid = _post(paused_api, {**STUDY, "axes": axes, "baselines": []}).json()
    assert [s["values"] for s in grid["settings"]] == [
        {"controller.qnet.temperature": t, "controller.qnet.learning_rate": lr}
        for t in (0.05, 0.1)
        for lr in (0.01, 0.03)
    ]
    zipped = _post(paused_api, {**STUDY, "axes": axes, "mode": "zip"}).json()
    assert [s["label"] for s in zipped["settings"]] == [
        "ebii temperature=0.05 learning_rate=0.01",
        "ebii temperature=0.1 learning_rate=0.03",
        "random",
    ]


def test_cancel_cancels_its_experiments(paused_api: Api) -> None:
    study = _post(paused_api, STUDY).json()
    r = paused_api.client.post(f"/api/studies/{study['id']}/cancel", headers=paused_api.submit)
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "cancelled"
    for i in study["experiments"]:
        assert paused_api.client.get(f"/api/experiments/{i}").json()["status"] == "cancelled"
    assert paused_api.client.get("/api/studies/999").status_code == 404


def test_event_stream_announces_the_study_and_its_experiments(paused_api: Api) -> None:
    import threading

    events: list[dict[str, Any]] = []
    timer = threading.Timer(0.3, lambda: _post(paused_api, STUDY))
    timer.start()
    try:
        with paused_api.client.stream("GET", "/api/events") as r:
            for line in r.iter_lines():
                if line.startswith("data:"):
                    events.append(json.loads(line[5:]))
                    if events[-1]["type"] == "study":
                        break
    finally:
        timer.join()
    assert [(e["type"], e["id"]) for e in events] == [
        ("created", 1),
        ("created", 2),
        ("created", 3),
        ("study", 1),
    ]


def test_study_events_stay_off_the_experiment_streams(paused_api: Api) -> None:
    """Study 1's event is not experiment 1's: an experiment's stream carries only its own."""
    import threading

    first = paused_api.create({"preset": "random", **TINY})

    def then() -> None:
        _post(paused_api, STUDY)  # study 1, experiments 2-4
        paused_api.client.post(f"/api/experiments/{first['id']}/cancel", headers=paused_api.submit)

    timer = threading.Timer(0.3, then)
    timer.start()
    try:
        with paused_api.client.stream("GET", f"/api/experiments/{first['id']}/events") as r:
            seen: list[dict[str, Any]] = []
            for line in r.iter_lines():
                if line.startswith("data:"):
                    seen.append(json.loads(line[5:]))
                    if seen[-1]["status"] == "cancelled":
                        break
    finally:
        timer.join()
    assert [e["type"] for e in seen if e["type"] != "progress"] == []
    assert {e["id"] for e in seen} == {first["id"]}


SEARCH: dict[str, Any] = {
    "n": 3,
    "objective": "maximize energy; collisions <= 3",
    "ranges": [{"path": "controller.qnet.temperature", "low": 0.02, "high": 0.5, "log": True}],
    "seed": 5,
    "startup": 2,
}
SEARCH_STUDY: dict[str, Any] = {
    **STUDY,
    "name": "T search",
    "axes": [],
    "search": SEARCH,
    "baselines": [],
}


def test_search_block_is_validated(paused_api: Api) -> None:
    body = {**STUDY, "axes": [], "search": SEARCH}
    bad = _post(paused_api, {**body, "search": {**SEARCH, "objective": "maximize joy"}})
    assert bad.status_code == 422 and "unknown indicator 'joy'" in bad.json()["message"], bad.text
    assert "search" in bad.json()["message"]
    both = _post(paused_api, {**body, "axes": STUDY["axes"]})
    assert both.status_code == 422 and "no axes" in both.json()["message"], both.text
    assert paused_api.client.get("/api/studies").json()["count"] == 0


def wait_study(api: Api, study_id: int, timeout: float = 300.0) -> dict[str, Any]:
    import time

    deadline = time.monotonic() + timeout
    while (s := api.client.get(f"/api/studies/{study_id}").json())["status"] != "completed":
        assert s["status"] in ("queued", "running"), s
        assert time.monotonic() < deadline, f"study {study_id} still {s['status']}"
        time.sleep(0.2)
    out: dict[str, Any] = s
    return out


def local_search(study: dict[str, Any]) -> Any:
    """`alec sweep --search`'s run of the same StudySpec, here."""
    from lab.search import run_search
    from lab.study import StudySpec, run_local

    return run_search(StudySpec.model_validate(study["spec"]), lambda m: run_local([m])[0])


def assert_same_as_local(api: Api, study: dict[str, Any], found: Any) -> None:
    """The service's search suggested the local search's settings, in order, and every stored
    period result equals the local one bit for bit; its history and best are the local ones."""
    trials = [s for s in study["settings"] if s["baseline"] is None]
    assert [s["values"] for s in trials] == [dict(m.values) for m in found.members]
    assert [s["label"] for s in trials] == [m.label for m in found.members]
    for row, doc in zip(trials, found.docs, strict=True):
        local = [
            (t, p, {k: float(v).hex() for k, v in period.items() if k in INDICATOR_NAMES})
            for t, trial in enumerate(doc["trials"])
            for p, period in enumerate(trial["periods"])
        ]
        stored = [
            (t, p, {k: v for k, v in vals.items() if k in INDICATOR_NAMES})
            for t, p, vals in _bits(api, row["experiment_id"])
        ]
        assert sorted(stored) == sorted(local)
    search = study["search"]
    got = [{k: v for k, v in h.items() if k != "experiment_id"} for h in search["history"]]
    assert got == found.history
    assert [h["experiment_id"] for h in search["history"]] == [s["experiment_id"] for s in trials]
    if found.best is None:
        assert search["best"] is None
    else:
        best = search["best"]
        assert best["number"] == found.best
        assert best["values"] == found.history[found.best]["values"]
        cell = trials[found.best]["indicators"]["energy"]
        assert best["objective"] == cell and cell["n"] == 2
        assert math.isclose(cell["mean"], found.history[found.best]["objective"], rel_tol=1e-12)


def test_search_runs_one_at_a_time_as_alec_sweep_search(api: Api) -> None:
    r = _post(api, {**SEARCH_STUDY, "baselines": ["random"]})
    assert r.status_code == 201, r.text
    first = r.json()
    # The first trial is queued at once, the baseline with it; the next come one by one.
    assert [s["label"] for s in first["settings"]][1:] == ["random"]
    assert first["settings"][0]["label"].startswith("#0 temperature=")
    assert first["search"]["history"] == [] and first["search"]["best"] is None
    assert first["progress"] == 0.0 and first["status"] in ("queued", "running")
    done = wait_study(api, first["id"])
    assert [s["label"][:2] for s in done["settings"]] == ["#0", "#1", "#2", "ra"]
    assert done["progress"] == 1.0
    assert_same_as_local(api, done, local_search(done))
    again = local_search(done)  # the seeded search gives the same history twice
    assert_same_as_local(api, done, again)


def test_search_survives_a_server_restart(tmp_path: Any, executor: Any) -> None:
    """The server stopped after the first trial: the next suggestions come from the database."""
    import time

    from tests.backend.helpers import make_settings, sqlite_url, start_api

    settings = make_settings(sqlite_url(tmp_path), tmp_path)
    run = cast(Generator[Api, None, None], start_api(settings, executor))
    api = next(run)
    study_id = _post(api, SEARCH_STUDY).json()["id"]
    deadline = time.monotonic() + 120
    while len(api.client.get(f"/api/studies/{study_id}").json()["settings"]) < 2:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    run.close()
    again = cast(Generator[Api, None, None], start_api(settings, executor))
    api = next(again)
    try:
        done = wait_study(api, study_id)
        assert_same_as_local(api, done, local_search(done))
    finally:
        again.close()


def test_cancelling_a_search_stops_its_suggestions(api: Api) -> None:
    import time

    study = _post(api, SEARCH_STUDY).json()
    first = study["experiments"][0]
    api.wait(first, until=("running", "completed"))
    r = api.client.post(f"/api/studies/{study['id']}/cancel", headers=api.submit)
    assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
    time.sleep(1.0)
    after = api.client.get(f"/api/studies/{study['id']}").json()
    assert after["status"] == "cancelled"
    if api.client.get(f"/api/experiments/{first}").json()["status"] == "cancelled":
        assert after["experiments"] == [first]  # no next suggestion
    assert len(after["experiments"]) <= 2
    assert {
        api.client.get(f"/api/experiments/{i}").json()["status"] for i in after["experiments"]
    } <= {"cancelled", "completed"}


def test_search_trials_carry_the_preset_like_grid_members(api: Api) -> None:
    """A search from a preset over a world field keeps the preset's controller: each trial's
    experiment is stored with the preset name, as a grid member over a world field is; a search
    over a controller field stores none (the controller is no longer the preset's)."""
    gain = {"path": "world.energy.gain", "low": 0.05, "high": 0.2}
    world_search = {**SEARCH, "n": 2, "objective": "maximize energy", "ranges": [gain]}
    body = {**SEARCH_STUDY, "preset": "random", "search": world_search, "baselines": ["random"]}
    done = wait_study(api, _post(api, body).json()["id"])
    grid = _post(api, {**body, "search": None, "axes": [{"path": gain["path"], "values": [0.1]}]})
    controller_search = _post(api, {**SEARCH_STUDY, "search": {**SEARCH, "n": 1}}).json()

    def presets(study: dict[str, Any]) -> list[str | None]:
        exps = [api.client.get(f"/api/experiments/{i}").json() for i in study["experiments"]]
        return [e["preset"] for e in exps]

    assert [s["label"][:2] for s in done["settings"]] == ["#0", "#1", "ra"]
    assert presets(done) == ["random", "random", "random"]
    assert presets(grid.json()) == ["random", "random"]
    assert presets(controller_search) == [None]
