"""Issue 19's defects, one regression test (or a few) each: every one failed before its fix.

Real components throughout: the app in-process over real SQLite files and the real PostgreSQL
server (`db_url`), a real uvicorn server on a free port where the wire matters (the body limit,
the access log), and the real `alec` CLI.
"""

from __future__ import annotations

import json
import logging
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from backend.executors import LocalExecutor
from backend.main import create_app
from backend.models import Experiment
from backend.services import Services
from backend.settings import Settings
from lab.spec import ExperimentSpec
from tests.backend.helpers import Api, add_token, live_service, make_settings, start_api

SMALL: dict[str, Any] = {"trials": 1, "steps": 1000, "period": 500}
BRICK = {"x0": 0, "y0": 0, "x1": 1, "y1": 1}
NAN_BODY = '{"controller":{"goal":{"c_t_to_target":NaN}},"trials":1,"steps":1000,"period":500}'


@pytest.fixture
def guarded(db_url: str, tmp_path: Path, executor: LocalExecutor) -> Iterator[Api]:
    """The service on each database kind with its dispatcher paused (nothing runs)."""
    yield from start_api(make_settings(db_url, tmp_path), executor, paused=True)


def post_text(api: Api, text: str, path: str = "/api/experiments", **kw: Any) -> Any:
    headers = {**api.submit, "Content-Type": "application/json", **kw.pop("headers", {})}
    return api.client.post(path, content=text, headers=headers, **kw)


def assert_422(r: Any, field: str) -> None:
    assert r.status_code == 422, (r.status_code, r.text)
    assert field in r.json()["message"], r.json()["message"]


def count(api: Api) -> int:
    r = api.client.get("/api/experiments")
    assert r.status_code == 200, r.text
    return int(r.json()["count"])


def alec(*args: str | Path) -> Any:
    from cli.main import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def one_line(result: Any, *fragments: str) -> None:
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


# 1. one NaN --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (NAN_BODY, "controller.goal.c_t_to_target"),
        ('{"preset":"ebii","world":{"start_pose":[NaN,NaN,0]},"trials":1}', "world.start_pose"),
        ('{"preset":"ebii","world":{"width_mm":Infinity},"trials":1}', "world.width_mm"),
        ('{"preset":"ebii","world":{"height_mm":-Infinity}}', "world.height_mm"),
        ('{"controller":{"qnet":{"gamma":1e400}},"trials":1}', "controller.qnet.gamma"),
    ],
    ids=["controller-nan", "start-pose-nan", "width-inf", "height-minus-inf", "overflow"],
)
def test_non_finite_numbers_are_422_and_store_nothing(guarded: Api, text: str, field: str) -> None:
    for _ in range(2):  # a retry without an idempotency key stores no duplicate either
        assert_422(post_text(guarded, text), field)
    assert count(guarded) == 0


def test_non_finite_numbers_in_an_import_are_422(guarded: Api) -> None:
    doc = '{"controller":"x","spec":{"controller":{"goal":{"c_p":NaN}}},"trials":[]}'
    assert_422(post_text(guarded, doc, "/api/experiments/import"), "spec.controller.goal.c_p")
    assert count(guarded) == 0


def _store_spec_text(api: Api, exp_id: int, text: str) -> None:
    """Overwrite a stored spec as an older code version could have left it."""
    with api.services.store._write() as s:
        s.get_one(Experiment, exp_id).spec = text


def test_a_stored_row_that_cannot_be_served_breaks_no_read(guarded: Api) -> None:
    good = guarded.create({"preset": "ebii", **SMALL})
    bad = guarded.create({"preset": "ebii", **SMALL, "name": "bad"})
    old = guarded.create({"preset": "ebii", **SMALL, "name": "old"})
    spec = bad["spec"]
    spec["controller"]["goal"]["c_t_to_target"] = float("nan")
    _store_spec_text(guarded, int(bad["id"]), json.dumps(spec))
    spec = dict(old["spec"], retired_field=1)  # stored by a version with another field
    _store_spec_text(guarded, int(old["id"]), json.dumps(spec))
    c = guarded.client
    for url in ("/api/experiments", "/api/experiments?status=queued"):
        r = c.get(url)
        assert r.status_code == 200, r.text
        entries = {e["id"]: e for e in r.json()["data"]}
        assert entries[good["id"]]["spec_problem"] is None
        assert "controller.goal.c_t_to_target" in entries[bad["id"]]["spec_problem"]
        assert "retired_field" in entries[old["id"]]["spec_problem"]
        assert entries[bad["id"]]["spec"]["controller"]["goal"]["c_t_to_target"] == 1.0
    r = c.get(f"/api/experiments/{bad['id']}")
    assert r.status_code == 200 and r.json()["spec_problem"], r.text


def test_the_cli_refuses_non_finite_specs_and_worlds(tmp_path: Path) -> None:
    spec = tmp_path / "spec.json"
    spec.write_text('{"goal": {"c_t_to_target": NaN}}')
    one_line(alec("run", "--spec", spec, "--trials", "1"), "goal.c_t_to_target", "finite")
    world = tmp_path / "world.json"
    world.write_text('{"width_mm": Infinity}')
    one_line(alec("run", "--controller", "random", "--world", world), "width_mm", "finite")


# 2. absurd world values --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("world", "field"),
    [
        ({"width_mm": 1e300}, "world.width_mm"),
        ({"start_pose": [-1000, -1000, 0]}, "world.start_pose"),
        ({"start_pose": [300, 300, 1e6]}, "world.start_pose[2]"),
        ({"obstacles": [{"x0": 5000, "y0": 0, "x1": 5100, "y1": 10}]}, "world.obstacles[0]"),
        ({"sources": [{"x": -5, "y": 10}]}, "world.sources[0].x"),
        ({"wall_mm": 1e9}, "world.wall_mm"),
        ({"sensors": {"light_gain": 1e200}}, "world.sensors.light_gain"),
    ],
    ids=["huge-arena", "start-outside", "heading", "obstacle-outside", "source", "wall", "gain"],
)
def test_world_values_have_physical_bounds(
    paused_api: Api, world: dict[str, Any], field: str
) -> None:
    r = paused_api.client.post(
        "/api/experiments", json={"preset": "ebii", "world": world}, headers=paused_api.submit
    )
    assert_422(r, field)
    assert count(paused_api) == 0


# 3. body limit, token before body ----------------------------------------------------------------


def _raw(port: int, head: str, timeout: float = 20.0) -> str:
    """Send request headers only (no body) and read the status line the server answers."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        sock.sendall(head.encode())
        try:
            return sock.recv(4096).decode("latin-1").split("\r\n", 1)[0]
        except TimeoutError:
            return "no answer within the timeout (the server waits for the body)"


def test_writes_check_the_token_before_reading_and_limit_the_body(
    tmp_path: Path, executor: LocalExecutor
) -> None:
    with live_service(tmp_path, executor) as (services, port):
        token = add_token(services.store, "submit")
        head = (
            "POST /api/experiments HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            "Content-Type: application/json\r\nContent-Length: 300000000\r\n"
        )
        started = time.monotonic()
        assert " 401 " in _raw(port, head + "\r\n")
        auth = f"Authorization: Bearer {token}\r\n"
        assert " 413 " in _raw(port, head + auth + "\r\n")
        assert time.monotonic() - started < 30  # the old code never answered: it awaited the body


def test_a_streamed_body_over_the_limit_is_413(paused_api: Api) -> None:
    def chunks() -> Iterator[bytes]:
        yield b'{"name": "'
        for _ in range(40):
            yield b"x" * 65536
        yield b'"}'

    r = paused_api.client.post("/api/experiments", content=chunks(), headers=paused_api.submit)
    assert r.status_code == 413, r.text
    # an import may be larger (ALEC_MAX_IMPORT_BYTES): 1.5 MB is read and judged as a document
    doc = json.dumps({"controller": "x", "padding": "y" * 1_500_000})
    assert_422(post_text(paused_api, doc, "/api/experiments/import"), "spec")


# 4. and 5. bounded strings and lists, no NUL, the same answer on both databases ------------------


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"controller": {"name": "x" * 201}}, "controller.name"),
        ({"preset": "ebii", "world": {"name": "w" * 201}}, "world.name"),
        ({"preset": "ebii", "name": "n" * 201}, "name"),
        ({"preset": "ebii", "name": "a\u0000b"}, "name"),
        ({"controller": {"name": "a\u0000b"}}, "controller.name"),
        ({"preset": "ebii", "world": {"name": "\u0000"}}, "world.name"),
        ({"preset": "ebii", "world": {"obstacles": [BRICK] * 257}}, "world.obstacles"),
        ({"controller": {"goal": {"variables": ["energy"] * 4}}}, "controller.goal.variables"),
    ],
    ids=["long-controller", "long-world", "long-label", "nul", "nul-controller", "nul-world",
         "obstacles", "variables"],
)  # fmt: skip
def test_strings_and_lists_are_bounded_and_nul_free(
    guarded: Api, body: dict[str, Any], field: str
) -> None:
    r = guarded.client.post("/api/experiments", json={**SMALL, **body}, headers=guarded.submit)
    assert_422(r, field)
    assert count(guarded) == 0


def test_import_refuses_nul_in_its_texts(guarded: Api) -> None:
    doc = json.dumps({"controller": "a\u0000b", "spec": {"controller": {}}, "trials": []})
    assert_422(post_text(guarded, doc, "/api/experiments/import"), "controller")
    r = post_text(guarded, "{}", "/api/experiments/import", params={"name": "a\u0000b"})
    assert_422(r, "name")


# 6. strictness -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"preset": "ebii", "trials": True}, "trials"),
        ({"preset": "ebii", "steps": 2000.0}, "steps"),
        ({"controller": {"qnet": {"hidden": True}}}, "controller.qnet.hidden"),
        ({"controller": {"cognitive": {"max_rules": 1.0}}}, "controller.cognitive.max_rules"),
        ({"preset": "ebii", "world": {"distance_window": False}}, "world.distance_window"),
    ],
    ids=["trials-true", "steps-float", "hidden-true", "max-rules-float", "window-false"],
)
def test_integers_are_integers(paused_api: Api, body: dict[str, Any], field: str) -> None:
    r = paused_api.client.post("/api/experiments", json=body, headers=paused_api.submit)
    assert_422(r, field)


@pytest.fixture(scope="module")
def results_doc() -> dict[str, Any]:
    """A real results document (`random`, 1 trial × 2 periods)."""
    from agent.presets import get_preset
    from lab.results import ResultsDocument, run_experiment

    spec = ExperimentSpec(controller=get_preset("random"), trials=1, steps=2000, period=1000)
    logs, _, sps = run_experiment(spec)
    return ResultsDocument.from_run(spec, logs, sps, "random").dump()


OUT_OF_RANGE = [("collisions", 12345.0), ("energy", 1.5), ("distance", -1.0), ("distance_mm", -2.0)]


@pytest.mark.parametrize(("name", "value"), OUT_OF_RANGE, ids=[n for n, _ in OUT_OF_RANGE])
def test_import_checks_indicator_ranges(
    paused_api: Api, results_doc: dict[str, Any], name: str, value: float
) -> None:
    doc = json.loads(json.dumps(results_doc))
    doc["trials"][0]["periods"][1][name] = value
    r = post_text(paused_api, json.dumps(doc), "/api/experiments/import")
    assert_422(r, f"trials[0].periods[1].{name}")
    assert count(paused_api) == 0


def test_reinforcement_is_bounded_by_eq_1(paused_api: Api, results_doc: dict[str, Any]) -> None:
    doc = json.loads(json.dumps(results_doc))
    doc["trials"][0]["periods"][0]["reinforcement"] = 3.5  # random's Eq. 1 bound is 3.0
    assert_422(post_text(paused_api, json.dumps(doc), "/api/experiments/import"), "reinforcement")


def test_report_and_compare_check_indicator_ranges(
    results_doc: dict[str, Any], tmp_path: Path
) -> None:
    doc = json.loads(json.dumps(results_doc))
    doc["trials"][0]["periods"][0]["collisions"] = 12345.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    good = tmp_path / "good.json"
    good.write_text(json.dumps(results_doc))
    field = "trials[0].periods[0].collisions"
    one_line(alec("report", bad, "--out", tmp_path / "out"), field)
    one_line(alec("compare", good, bad), field)


# 7. tokens in logs -------------------------------------------------------------------------------


class _Lines(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def test_token_query_values_never_reach_the_logs(tmp_path: Path, executor: LocalExecutor) -> None:
    lines = _Lines()
    loggers = [logging.getLogger(n) for n in ("uvicorn.access", "alec.test")]
    try:
        with live_service(tmp_path, executor, log_level="info") as (_services, port):
            for logger in loggers:
                logger.addHandler(lines)
            import httpx

            httpx.get(f"http://127.0.0.1:{port}/api/presets?token=SECRET-1&x=1")
            httpx.get(f"http://127.0.0.1:{port}/live/?token=SECRET-2")
            logging.getLogger("alec.test").warning("proxying /live/?token=%s", "SECRET-3")
            time.sleep(0.2)
    finally:
        for logger in loggers:
            logger.removeHandler(lines)
    text = "\n".join(lines.lines)
    assert "/api/presets?token=[redacted]&x=1" in text, text
    assert "SECRET" not in text, text


# 8. and 9. Host header on loopback, metrics off loopback -----------------------------------------


def _client(tmp_path: Path, executor: LocalExecutor, **settings: Any) -> Iterator[TestClient]:
    cfg = make_settings(f"sqlite:///{tmp_path / 'alec.db'}", tmp_path, **settings)
    services = Services(cfg, executor=executor, paused=True)
    with TestClient(create_app(cfg, services=services)) as client:
        client.headers["Authorization"] = f"Bearer {add_token(services.store, 'submit')}"
        yield client


@pytest.fixture
def loopback(tmp_path: Path, executor: LocalExecutor) -> Iterator[TestClient]:
    yield from _client(tmp_path, executor, allowed_hosts=["lab.example"])


@pytest.mark.parametrize(
    ("host", "status"),
    [
        ("attacker.example", 400),
        ("attacker.example:8000", 400),
        ("127.0.0.1.attacker.example", 400),
        ("localhost:8000", 200),
        ("127.0.0.1:8000", 200),
        ("[::1]:8000", 200),
        ("app.localhost", 200),
        ("lab.example", 200),
    ],
)
def test_on_loopback_the_host_must_be_a_loopback_name(
    loopback: TestClient, host: str, status: int
) -> None:
    r = loopback.get("/api/experiments", headers={"Host": host})
    assert r.status_code == status, r.text
    if status == 400:
        assert "ALEC_ALLOWED_HOSTS" in r.json()["detail"]


def test_off_loopback_metrics_need_a_token(tmp_path: Path, executor: LocalExecutor) -> None:
    for client in _client(tmp_path, executor, host="0.0.0.0"):
        assert client.get("/metrics", headers={"Authorization": ""}).status_code == 401
        assert client.get("/metrics").status_code == 200
    for client in _client(tmp_path, executor, host="0.0.0.0", metrics_public=True):
        assert client.get("/metrics", headers={"Authorization": ""}).status_code == 200


def test_settings_read_the_new_knobs_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ALEC_ALLOWED_HOSTS", "a.example, b.example")
    monkeypatch.setenv("ALEC_METRICS_PUBLIC", "1")
    monkeypatch.setenv("ALEC_MAX_BODY_BYTES", "4096")
    s = Settings()
    assert s.allowed_hosts == ["a.example", "b.example"]
    assert s.metrics_public and s.max_body_bytes == 4096
    assert Settings(_env_file=None).max_import_bytes > Settings().max_body_bytes  # type: ignore[call-arg]


# 10. an unrunnable experiment --------------------------------------------------------------------


def test_an_unrunnable_experiment_fails_and_the_scheduler_never_raises(
    api: Api, caplog: pytest.LogCaptureFixture
) -> None:
    dispatcher = api.services.dispatcher
    assert dispatcher is not None
    with caplog.at_level(logging.ERROR):
        dispatcher.paused = True  # until the stored spec is one this code refuses
        bad = api.create({"preset": "random", **SMALL})
        _store_spec_text(api, int(bad["id"]), json.dumps({"controller": {}, "gone": 1}))
        good = api.create({"preset": "random", **SMALL})
        dispatcher.paused = False
        deadline = time.monotonic() + 60
        while (rec := api.services.store.get_experiment(int(bad["id"]))).status == "queued":
            assert time.monotonic() < deadline, "the unrunnable experiment stayed queued"
            time.sleep(0.1)
        assert rec.status == "failed"
        assert rec.error and "gone" in rec.error and "does not validate" in rec.error
        assert api.wait(good["id"])["status"] == "completed"
    assert not [r for r in caplog.records if r.name == "alec.dispatcher"], caplog.text


# 11. HTTP details --------------------------------------------------------------------------------


def test_head_and_options_follow_http(paused_api: Api) -> None:
    c = paused_api.client
    get, head = c.get("/api/experiments"), c.head("/api/experiments")
    assert head.status_code == 200 and head.content == b""
    assert head.headers["content-length"] == get.headers["content-length"]
    assert c.head("/api/experiments/99").status_code == 404
    assert c.head("/healthz").status_code == 200
    r = c.options("/api/experiments")
    assert r.status_code == 204 and r.headers["allow"] == "GET, HEAD, OPTIONS, POST"
    r = c.options("/api/experiments/1/cancel")
    assert r.status_code == 204 and r.headers["allow"] == "OPTIONS, POST"
    r = c.put("/api/experiments", headers=paused_api.submit)
    assert r.status_code == 405 and "POST" in r.headers["allow"]
    r = c.head("/api/experiments/1/cancel")
    assert r.status_code == 405 and r.headers["allow"] == "OPTIONS, POST"


def test_a_non_utf8_body_is_a_documented_422(paused_api: Api) -> None:
    r = paused_api.client.post(
        "/api/experiments",
        content=b'{"name": "\xff\xfe"}',
        headers={**paused_api.submit, "Content-Type": "application/json"},
    )
    assert_422(r, "UTF-8")
    ops = paused_api.client.get("/openapi.json").json()["paths"]
    for path in ("/api/experiments", "/api/experiments/import", "/api/compare"):
        assert {"413", "422"} <= set(ops[path]["post"]["responses"]), path
    assert "401" in ops["/metrics"]["get"]["responses"]
