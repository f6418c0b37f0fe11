"""The REST contract without running trials (dispatcher paused): validation, auth, paging,
idempotency, presets, health and metrics."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from agent.presets import PRESETS
from backend.main import create_app
from backend.schemas import ExperimentCreate
from backend.services import Services
from lab.spec import ExperimentSpec, trial_seed
from tests.backend.helpers import Api, add_token, make_settings

SMALL = {"preset": "ebii", "trials": 2, "steps": 2000, "period": 1000}


def test_create_returns_201_with_id_and_spec(paused_api: Api) -> None:
    e = paused_api.create({**SMALL, "name": "smoke", "world": "michel", "seed": 7})
    assert e["id"] == 1
    assert e["status"] == "queued"
    assert e["progress"] == 0.0
    assert e["trials_total"] == 2 and e["periods_total"] == 4
    spec = ExperimentSpec.model_validate(e["spec"])
    assert spec.world.name == "michel" and spec.seed == 7
    assert spec.controller == PRESETS["ebii"].spec
    got = paused_api.client.get("/api/experiments/1").json()
    assert got["name"] == "smoke" and got["preset"] == "ebii"


def test_custom_controller_and_world_object(paused_api: Api) -> None:
    body = {
        "controller": {"name": "mine", "goal": {"c_s": 0.3}},
        "world": {"name": "box", "width_mm": 400, "height_mm": 400},
        "trials": 1,
        "steps": 1000,
        "period": 500,
    }
    e = paused_api.create(body)
    assert e["preset"] is None and e["name"] == "mine"
    assert e["spec"]["controller"]["goal"]["c_s"] == 0.3  # type: ignore[index]
    assert e["spec"]["world"]["width_mm"] == 400  # type: ignore[index]


@pytest.mark.parametrize(
    ("body", "loc", "words"),
    [
        (
            {"controller": {"goal": {"c_s": -1}}, "steps": 2000, "period": 1000},
            ["body", "controller", "goal", "c_s"],
            "greater than or equal to 0",
        ),
        ({"preset": "nope"}, ["body", "preset"], "unknown preset 'nope'"),
        ({}, ["body", "preset"], "give preset"),
        ({**SMALL, "controller": {}}, ["body", "controller"], "not both"),
        ({**SMALL, "period": 1500}, ["body", "period"], "must divide steps"),
        ({**SMALL, "period": 150, "steps": 300}, ["body", "period"], "distance window"),
        ({**SMALL, "trials": 0}, ["body", "trials"], "greater than or equal to 1"),
        (
            {"controller": {"selector": "random"}, "steps": 2000, "period": 1000},
            ["body", "controller", "qnet"],
            "must be null",
        ),
        ({**SMALL, "world": "mars"}, ["body", "world"], "unknown world 'mars'"),
        ({**SMALL, "world": {"width_mm": -5}}, ["body", "world", "width_mm"], "greater than 0"),
        ({**SMALL, "world": 3}, ["body", "world"], "WorldSpec object or a world preset"),
        ({**SMALL, "colour": "red"}, ["body", "colour"], "Extra inputs"),
    ],
    ids=[
        "nested-c_s",
        "unknown-preset",
        "no-controller",
        "both",
        "period-divides",
        "distance-window",
        "trials",
        "random-with-qnet",
        "unknown-world",
        "bad-world-field",
        "world-type",
        "extra-field",
    ],
)
def test_bad_input_is_422_naming_the_field(
    paused_api: Api, body: dict[str, object], loc: list[str], words: str
) -> None:
    r = paused_api.client.post("/api/experiments", json=body, headers=paused_api.submit)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert any(d["loc"] == loc and words in d["msg"] for d in problem["detail"]), problem
    assert ".".join(loc[1:]) in problem["message"]
    # nothing was stored
    assert paused_api.client.get("/api/experiments").json()["count"] == 0


def test_malformed_json_is_422(paused_api: Api) -> None:
    r = paused_api.client.post(
        "/api/experiments",
        content=b"{not json",
        headers={**paused_api.submit, "Content-Type": "application/json"},
    )
    assert r.status_code == 422


def test_writes_need_a_token_and_the_right_role(paused_api: Api) -> None:
    c = paused_api.client
    assert c.post("/api/experiments", json=SMALL).status_code == 401
    bad = {"Authorization": "Bearer alec_not-a-token"}
    assert c.post("/api/experiments", json=SMALL, headers=bad).status_code == 401
    e = paused_api.create(SMALL)
    assert c.post(f"/api/experiments/{e['id']}/cancel").status_code == 401
    assert c.delete(f"/api/experiments/{e['id']}").status_code == 401
    r = c.delete(f"/api/experiments/{e['id']}", headers=paused_api.submit)
    assert r.status_code == 403 and "admin" in r.json()["detail"]
    assert c.delete(f"/api/experiments/{e['id']}", headers=paused_api.admin).status_code == 204
    assert c.get(f"/api/experiments/{e['id']}").status_code == 404
    # the admin role can submit too
    r = c.post("/api/experiments", json=SMALL, headers=paused_api.admin)
    assert r.status_code == 201


def test_tokens_are_stored_hashed(paused_api: Api) -> None:
    token = paused_api.submit["Authorization"].split()[1]
    raw = Path(paused_api.services.store.url.removeprefix("sqlite:///")).read_bytes()
    assert token.encode() not in raw


def test_idempotency_key(paused_api: Api) -> None:
    c, h = paused_api.client, {**paused_api.submit, "Idempotency-Key": "abc"}
    first = c.post("/api/experiments", json=SMALL, headers=h)
    again = c.post("/api/experiments", json=SMALL, headers=h)
    assert (first.status_code, again.status_code) == (201, 200)
    assert first.json()["id"] == again.json()["id"]
    other = c.post("/api/experiments", json={**SMALL, "trials": 3}, headers=h)
    assert other.status_code == 409
    assert c.get("/api/experiments").json()["count"] == 1


def test_list_paging_and_filters(paused_api: Api) -> None:
    for preset in ("ebii", "random", "ebii", "alec-ii", "ebii"):
        paused_api.create({**SMALL, "preset": preset})
    c = paused_api.client
    page = c.get("/api/experiments?limit=2&offset=1").json()
    assert page["count"] == 5 and [e["id"] for e in page["data"]] == [4, 3]
    assert c.get("/api/experiments?preset=ebii").json()["count"] == 3
    c.post("/api/experiments/2/cancel", headers=paused_api.submit)
    cancelled = c.get("/api/experiments?status=cancelled").json()
    assert [e["id"] for e in cancelled["data"]] == [2]
    assert c.get("/api/experiments?status=bogus").status_code == 422
    assert c.get("/api/experiments?limit=0").status_code == 422


def test_text_filter_counts_only_the_matches(paused_api: Api) -> None:
    """`q` filters on the server, so `count` is the number of matches, not the page size."""
    for preset, name in (("ebii", "EBII a"), ("alec-ii", "ALEC run"), ("random", "50%_off")):
        paused_api.create({**SMALL, "preset": preset, "name": name})
    c = paused_api.client
    page = c.get("/api/experiments", params={"q": "alec"}).json()
    assert page["count"] == 1 and [e["name"] for e in page["data"]] == ["ALEC run"]
    assert c.get("/api/experiments", params={"q": "EBII"}).json()["count"] == 1
    assert c.get("/api/experiments", params={"q": "random"}).json()["count"] == 1  # the preset
    assert c.get("/api/experiments", params={"q": "%"}).json()["count"] == 1  # literal, no LIKE
    assert c.get("/api/experiments", params={"q": "0_"}).json()["count"] == 0


def test_seeds_above_2_53_round_trip_exactly(paused_api: Api) -> None:
    """Trial seeds are 64-bit: the JSON carries them as decimal strings (a JSON number would
    come out of JavaScript's JSON.parse rounded), and the root seed stays exact too."""
    root = 2**62 + 12345
    e = paused_api.create({**SMALL, "seed": root})
    assert ExperimentSpec.model_validate(e["spec"]).seed == root
    r = paused_api.client.get(f"/api/experiments/{e['id']}/trials")
    seeds = [t["seed"] for t in r.json()["data"]]
    assert seeds == [str(trial_seed(root, i)) for i in range(2)]
    assert all(int(s) > 2**53 for s in seeds)
    assert f'"seed":"{seeds[0]}"' in r.text  # a string in the JSON text, not a number
    assert float(seeds[0]) != int(seeds[0])  # what a float64 parse of a number would lose
    schema = paused_api.client.get("/openapi.json").json()["components"]["schemas"]
    assert schema["TrialPublic"]["properties"]["seed"]["type"] == "string"


def test_cancel_semantics(paused_api: Api) -> None:
    e = paused_api.create(SMALL)
    c, h = paused_api.client, paused_api.submit
    r = c.post(f"/api/experiments/{e['id']}/cancel", headers=h)
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    assert r.json()["finished_at"] is not None
    assert c.post(f"/api/experiments/{e['id']}/cancel", headers=h).status_code == 200
    trials = c.get(f"/api/experiments/{e['id']}/trials").json()
    assert {t["status"] for t in trials["data"]} == {"cancelled"}
    assert c.post("/api/experiments/999/cancel", headers=h).status_code == 404


def test_reads_of_missing_things_are_404(paused_api: Api) -> None:
    c = paused_api.client
    assert c.get("/api/experiments/5").status_code == 404
    e = paused_api.create(SMALL)
    for path in ("periods", "checkpoints", "rules"):
        r = c.get(f"/api/experiments/{e['id']}/trials/9/{path}")
        assert r.status_code == 404 and "no trial 9" in r.json()["detail"]
    r = c.get(f"/api/experiments/{e['id']}/trials/0/rules?period=3")
    assert r.status_code == 404 and "no checkpoint at or before period 3" in r.json()["detail"]


def test_presets(paused_api: Api) -> None:
    body = paused_api.client.get("/api/presets").json()
    assert body["count"] == len(PRESETS)
    ebii = next(p for p in body["data"] if p["name"] == "ebii")
    assert ebii["paper_ref"] == PRESETS["ebii"].paper_ref
    assert ebii["spec"] == PRESETS["ebii"].spec.model_dump(mode="json")


def test_health_and_metrics(paused_api: Api) -> None:
    c = paused_api.client
    assert c.get("/healthz").json()["status"] == "ok"
    paused_api.create(SMALL)
    text = c.get("/metrics").text
    assert 'alec_experiments{status="queued"} 1' in text
    for name in (
        "alec_trials_running",
        "alec_period_results_written_total",
        "alec_trial_steps_per_second",
    ):
        assert f"# TYPE {name}" in text


def test_openapi_documents_fields_and_examples(paused_api: Api) -> None:
    schema = paused_api.client.get("/openapi.json").json()
    create = schema["components"]["schemas"]["ExperimentCreate"]
    assert create["examples"]
    assert all(p.get("description") for p in create["properties"].values())
    for name in ("ExperimentPublic", "CurvesPublic", "SummaryPublic", "CompareResponse"):
        s = schema["components"]["schemas"][name]
        assert s["examples"] and all(p.get("description") for p in s["properties"].values())
    # the spec models' field docstrings (use_attribute_docstrings): the dashboard form's help
    specs = ("ControllerSpec", "GoalSpec", "TriggerSpec", "QNetSpec", "CognitiveSpec")
    for name in (*specs, "Categories", "BehaviourSpec", "EmotionSpec", "ExperimentSpec"):
        props = schema["components"]["schemas"][name]["properties"]
        undocumented = [k for k, p in props.items() if not p.get("description")]
        assert not undocumented, (name, undocumented)


def test_every_body_the_api_returns_is_documented(paused_api: Api) -> None:
    """Routes that return pre-serialised bytes (cached JSON, the metrics text, a checkpoint
    blob) still declare their body: every 2xx answer with content has a schema."""
    paths = paused_api.client.get("/openapi.json").json()["paths"]
    undocumented = [
        f"{method.upper()} {path} {code} {media}"
        for path, ops in paths.items()
        for method, op in ops.items()
        for code, answer in op["responses"].items()
        if code.startswith("2")
        for media, body in answer.get("content", {}).items()
        if not body.get("schema")
    ]
    assert undocumented == []
    without_body = [
        f"{method.upper()} {path}"
        for path, ops in paths.items()
        for method, op in ops.items()
        if not any(
            code == "204" or a.get("content")
            for code, a in op["responses"].items()
            if code[0] == "2"
        )
    ]
    assert without_body == []


def test_create_schema_bounds_match_experiment_spec() -> None:
    spec = ExperimentSpec.model_json_schema()["properties"]
    ours = ExperimentCreate.model_json_schema()["properties"]
    for name in ("trials", "steps", "period", "seed", "summary_steps"):
        bounds = {
            k: v for k, v in spec[name].items() if k in ("minimum", "maximum", "exclusiveMaximum")
        }
        theirs = next(o for o in ours[name]["anyOf"] if o.get("type") == "integer")
        assert {k: theirs.get(k) for k in bounds} == bounds, name


def test_reads_need_a_token_off_loopback(sqlite_db: str, tmp_path: Path, executor: object) -> None:
    settings = make_settings(sqlite_db, tmp_path, host="0.0.0.0")
    services = Services(settings, executor=executor, paused=True)  # type: ignore[arg-type]
    with TestClient(create_app(settings, services=services)) as c:
        token = add_token(services.store, "submit")
        assert c.get("/api/experiments").status_code == 401
        assert c.get("/api/presets").status_code == 401
        ok = c.get("/api/experiments", headers={"Authorization": f"Bearer {token}"})
        assert ok.status_code == 200


def test_event_streams_take_the_token_as_a_query_off_loopback(
    sqlite_db: str, tmp_path: Path, executor: object
) -> None:
    """EventSource cannot send headers, so the two event streams also accept `?token=`."""
    settings = make_settings(sqlite_db, tmp_path, host="0.0.0.0")
    services = Services(settings, executor=executor, paused=True)  # type: ignore[arg-type]
    with TestClient(create_app(settings, services=services)) as c:
        token = add_token(services.store, "submit")
        auth = {"Authorization": f"Bearer {token}"}
        exp = c.post("/api/experiments", json=SMALL, headers=auth).json()["id"]
        assert c.get("/api/events").status_code == 401
        assert c.get(f"/api/experiments/{exp}/events").status_code == 401
        assert c.get(f"/api/experiments/{exp}/events?token=wrong").status_code == 401
        with c.stream("GET", f"/api/experiments/{exp}/events?token={token}") as r:
            assert r.status_code == 200
            first = next(r.iter_lines())
            assert first.startswith(("event:", "data:", "id:"))
        # elsewhere the query is not a credential
        assert c.get(f"/api/experiments?token={token}").status_code == 401


def test_a_stale_stream_token_is_ignored_on_loopback(paused_api: Api) -> None:
    c = paused_api.client
    exp = c.post("/api/experiments", json=SMALL, headers=paused_api.submit).json()["id"]
    with c.stream("GET", f"/api/experiments/{exp}/events?token=stale") as r:
        assert r.status_code == 200


def test_cors_closed_by_default_and_opened_by_setting(
    sqlite_db: str, tmp_path: Path, executor: object
) -> None:
    preflight = {"Origin": "http://dash.example", "Access-Control-Request-Method": "GET"}
    for origins, allowed in (([], False), (["http://dash.example"], True)):
        settings = make_settings(sqlite_db, tmp_path, cors_origins=origins)
        services = Services(settings, executor=executor, paused=True)  # type: ignore[arg-type]
        with TestClient(create_app(settings, services=services)) as c:
            r = c.options("/api/experiments", headers=preflight)
            got = r.headers.get("access-control-allow-origin")
            assert (got == "http://dash.example") is allowed


def test_cors_origins_env_is_comma_separated(monkeypatch: pytest.MonkeyPatch) -> None:
    from backend.settings import Settings

    monkeypatch.setenv("ALEC_CORS_ORIGINS", "http://a.example, http://b.example")
    assert Settings().cors_origins == ["http://a.example", "http://b.example"]


def test_global_event_stream_announces_new_experiments(paused_api: Api) -> None:
    import json
    import threading

    timer = threading.Timer(0.3, lambda: paused_api.create(SMALL))
    timer.start()
    try:
        with paused_api.client.stream("GET", "/api/events") as r:
            for line in r.iter_lines():
                if line.startswith("data:"):
                    event = json.loads(line[5:])
                    break
    finally:
        timer.join()
    assert event["type"] == "created" and event["id"] == 1 and event["status"] == "queued"


def test_demo_is_queued_once(paused_api: Api) -> None:
    from backend.server import queue_demo

    said: list[str] = []
    queue_demo(paused_api.services, said.append)
    queue_demo(paused_api.services, said.append)
    assert said == ["queued demo experiment 1 (ebii, 4 trials × 100,000 steps)"]
    page = paused_api.client.get("/api/experiments").json()
    assert page["count"] == 1
    demo = page["data"][0]
    assert demo["trials_total"] == 4 and demo["spec"]["steps"] == 100_000


def test_docs_are_served_without_any_external_url(paused_api: Api) -> None:
    """/docs loads Swagger UI from the app itself (the dashboard build's swagger/ folder) and
    names no other host; FastAPI's CDN-based /redoc is gone."""
    from backend.main import FRONTEND

    html = paused_api.client.get("/docs")
    assert html.status_code == 200
    assert "http://" not in html.text and "https://" not in html.text
    assert "cdn.jsdelivr" not in paused_api.client.get("/redoc").text
    if (FRONTEND / "swagger" / "swagger-ui-bundle.js").is_file():
        assert "/swagger/swagger-ui-bundle.js" in html.text
        js = paused_api.client.get("/swagger/swagger-ui-bundle.js")
        assert js.status_code == 200 and "SwaggerUIBundle" in js.text
    else:
        assert "make setup-frontend" in html.text
