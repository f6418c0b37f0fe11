"""`/live/` on the backend: HTTP and websocket proxied to the viser server, with the API's auth.

In-process (FastAPI's TestClient; the app's lifespan, dispatcher and workers are not started):
the settings' host decides whether the app counts as on loopback.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import uvicorn
import viser
from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from websockets.sync.client import connect as ws_connect

from backend import live_proxy
from backend.auth import hash_token, new_token
from backend.main import create_app
from backend.services import Services
from backend.settings import Settings
from live.server import LiveHandle, start_in_thread
from live.session import Selection

from .conftest import ShortRun, free_port
from .test_server import CAMERA

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def live(short_run: ShortRun) -> Iterator[LiveHandle]:
    handle = start_in_thread("http://127.0.0.1:9", port=free_port())
    assert handle.server is not None
    handle.server.source = short_run.source()
    yield handle
    handle.stop()


def _app(tmp_path: Path, host: str, live_port: int) -> tuple[TestClient, str]:
    settings = Settings(
        host=host, database_url=f"sqlite:///{tmp_path / 'alec.db'}", live_port=live_port
    )
    services = Services(settings)
    services.store.migrate()
    token = new_token()
    services.store.add_token(hash_token(token), "submit", "live test")
    app = create_app(settings, services=services)
    live_proxy.install(app, live_port, live_proxy.read_access(services))
    return TestClient(app), token


def test_not_on_loopback_a_request_without_a_valid_token_is_refused(
    tmp_path: Path, live: LiveHandle
) -> None:
    client, token = _app(tmp_path, "0.0.0.0", live.port)
    r = client.get("/live/")
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    assert "token" in r.json()["detail"]
    assert client.get("/live/", headers={"Authorization": "Bearer nope"}).status_code == 401
    assert client.get("/live/?token=nope", follow_redirects=False).status_code == 401
    assert client.get("/live/", headers={"cookie": f"{live_proxy.COOKIE}=nope"}).status_code == 401
    with (
        pytest.raises(WebSocketDisconnect) as err,
        client.websocket_connect("/live", subprotocols=[PROTOCOL]),
    ):
        pass
    assert err.value.code == 1008
    # the checkpoint blob follows the API's read rule too
    assert client.get("/api/experiments/1/trials/0/checkpoints/0").status_code == 401

    r = client.get("/live/", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "<html" in r.text.lower()
    r = client.get(
        "/api/experiments/1/trials/0/checkpoints/0", headers={"Authorization": f"Bearer {token}"}
    )
    assert r.status_code == 404  # authorised; there is no such experiment


def test_a_token_in_the_query_becomes_a_cookie_that_opens_the_websocket(
    tmp_path: Path, live: LiveHandle
) -> None:
    client, token = _app(tmp_path, "0.0.0.0", live.port)
    r = client.get(f"/live/?token={token}", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/live/"
    cookie = r.headers["set-cookie"]
    assert cookie.startswith(f"{live_proxy.COOKIE}={token}")
    assert "HttpOnly" in cookie and "Path=/live" in cookie and "SameSite=strict" in cookie
    r = client.get("/live/", headers={"cookie": f"{live_proxy.COOKIE}={token}"})
    assert r.status_code == 200
    headers = {"cookie": f"{live_proxy.COOKIE}={token}"}
    with client.websocket_connect("/live", subprotocols=[PROTOCOL], headers=headers) as ws:
        assert ws.accepted_subprotocol == PROTOCOL
        assert len(ws.receive_bytes()) > 0  # viser's first messages, relayed


def test_on_loopback_watching_is_open(tmp_path: Path, live: LiveHandle) -> None:
    client, _ = _app(tmp_path, "127.0.0.1", live.port)
    assert client.get("/live/").status_code == 200
    r = client.get("/live", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/live/"
    with client.websocket_connect("/live", subprotocols=[PROTOCOL]) as ws:
        assert len(ws.receive_bytes()) > 0


def test_the_live_server_being_down_is_a_503(tmp_path: Path) -> None:
    client, _ = _app(tmp_path, "127.0.0.1", free_port())
    r = client.get("/live/")
    assert r.status_code == 503 and "not running" in r.json()["detail"]


def test_live_routes_go_before_a_catch_all_static_mount(tmp_path: Path, live: LiveHandle) -> None:
    (tmp_path / "index.html").write_text("<p>dashboard</p>")
    app = FastAPI()
    app.mount("/", StaticFiles(directory=tmp_path, html=True), name="dashboard")
    live_proxy.install(app, live.port, lambda _token: True)
    client = TestClient(app)
    assert "viser" in client.get("/live/").text.lower()
    assert client.get("/").text == "<p>dashboard</p>"


def test_start_live_refuses_a_taken_port_at_once() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(live_proxy.LivePortInUseError, match=f"port {port}"):
            live_proxy.start_live("http://127.0.0.1:9", port)


def test_start_for_reads_the_api_where_this_machine_reaches_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    started: list[tuple[str, int]] = []
    monkeypatch.setattr(live_proxy, "start_live", lambda url, port: started.append((url, port)))
    monkeypatch.delenv("ALEC_LIVE_TOKEN", raising=False)
    live_proxy.start_for(Settings(host="127.0.0.1", port=8123, live_port=8124))
    assert capsys.readouterr().err == ""
    live_proxy.start_for(Settings(host="0.0.0.0", port=8123, live_port=8124))
    assert "ALEC_LIVE_TOKEN" in capsys.readouterr().err  # the API will want a token
    live_proxy.start_for(Settings(host="::1", port=8123, live_port=8124))
    assert started == [("http://127.0.0.1:8123", 8124)] * 3


@contextmanager
def _uvicorn(app: FastAPI) -> Iterator[int]:
    """The app served by a real uvicorn on a free loopback port, in a thread (no log config of
    its own: its records reach the root logger, where caplog sees them)."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_closing_a_live_tab_logs_no_traceback(
    tmp_path: Path, live: LiveHandle, caplog: pytest.LogCaptureFixture
) -> None:
    """A browser closing its socket is normal: no 'Exception in ASGI application', at most one
    debug line per connection — whether the tab says goodbye (close frame) or just vanishes."""
    client, _ = _app(tmp_path, "127.0.0.1", live.port)
    caplog.set_level(logging.DEBUG)
    with _uvicorn(client.app) as port:  # type: ignore[arg-type]
        url = f"ws://127.0.0.1:{port}/live/experiment/1/trial/1"
        for abrupt in (False, True):
            ws = ws_connect(url, subprotocols=[PROTOCOL], max_size=None)  # type: ignore[list-item]
            ws.send(CAMERA)
            assert len(ws.recv(timeout=30)) > 0  # relayed from the live view
            if abrupt:  # the tab vanished: no close frame, the TCP connection just ends
                ws.socket.shutdown(socket.SHUT_RDWR)
                ws.socket.close()
            else:
                ws.close()
        time.sleep(2.0)  # let the proxy notice and tear its relays down
    logged = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert not logged, [r.getMessage() for r in logged]
    assert not any("Exception in ASGI application" in r.getMessage() for r in caplog.records)
    closed = [r for r in caplog.records if r.name == "alec.live_proxy"]
    assert len(closed) == 2 and all(r.levelno == logging.DEBUG for r in closed), closed


def test_the_address_chooses_what_the_live_view_opens(tmp_path: Path, live: LiveHandle) -> None:
    client, _ = _app(tmp_path, "127.0.0.1", live.port)
    r = client.get("/live/?experiment=1&trial=1&period=2", follow_redirects=False)
    assert r.status_code == 307
    assert r.headers["location"] == "/live/experiment/1/trial/1/period/2/"
    r = client.get("/live/experiment/1/trial/1/period/2/")
    assert r.status_code == 200 and "<html" in r.text.lower()
    r = client.get("/live/?experiment=1&trial=five")
    assert r.status_code == 422 and r.json()["detail"].startswith("trial: must be a whole number")
    assert live.server is not None
    before = set(live.server.sessions)
    with client.websocket_connect(
        "/live/experiment/1/trial/1/step/700", subprotocols=[PROTOCOL]
    ) as ws:
        ws.send_bytes(CAMERA)
        deadline = time.monotonic() + 30
        while not set(live.server.sessions) - before:
            assert time.monotonic() < deadline, "no session"
            time.sleep(0.05)
        [new] = set(live.server.sessions) - before
        session = live.server.sessions[new]
        assert session.selection == Selection(experiment=1, trial=1, step=700)
        # from the checkpoint before step 700 (period 0 ends at 500), fast-forwarded to it
        while not (
            session.loaded == 0
            and session.seek_to is None
            and session.replay is not None
            and session.replay.t >= 700
        ):
            assert time.monotonic() < deadline, "did not start from period 0's checkpoint"
            time.sleep(0.05)
        assert session.trial == 1 and session.error == ""
