"""Helpers shared by the backend tests (the fixtures are in conftest.py)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import uvicorn
from fastapi import FastAPI
from fastapi.testclient import TestClient

from backend.auth import hash_token, new_token
from backend.executors import Executor
from backend.main import create_app
from backend.services import Services
from backend.settings import Settings
from backend.store import Store


def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{(tmp_path / 'alec.db').as_posix()}"


def make_settings(db: str, tmp_path: Path, **kw: object) -> Settings:
    base: dict[str, object] = {
        "database_url": db,
        "data_dir": tmp_path,
        "workers": 2,
        "batch_size": 2,
    }
    base.update(kw)
    return Settings(**base)  # type: ignore[arg-type]


def add_token(store: Store, role: str) -> str:
    token = new_token()
    store.add_token(hash_token(token), role)
    return token


class Api:
    """A started service with a TestClient and tokens of each role."""

    def __init__(self, services: Services, client: TestClient) -> None:
        self.services = services
        self.client = client
        self.submit = {"Authorization": f"Bearer {add_token(services.store, 'submit')}"}
        self.admin = {"Authorization": f"Bearer {add_token(services.store, 'admin')}"}

    def create(self, body: dict[str, object], **kw: object) -> dict[str, object]:
        r = self.client.post("/api/experiments", json=body, headers=self.submit, **kw)  # type: ignore[arg-type]
        assert r.status_code == 201, r.text
        out: dict[str, object] = r.json()
        return out

    def wait(
        self,
        exp_id: object,
        timeout: float = 120.0,
        until: tuple[str, ...] = ("completed", "failed", "cancelled"),
    ) -> dict[str, object]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            e: dict[str, object] = self.client.get(f"/api/experiments/{exp_id}").json()
            if e["status"] in until:
                return e
            time.sleep(0.1)
        raise AssertionError(f"experiment {exp_id} still {e['status']} after {timeout} s")


def start_api(settings: Settings, executor: Executor | None, paused: bool = False) -> Iterator[Api]:
    services = Services(settings, executor=executor, paused=paused)
    app = create_app(settings, services=services)
    with TestClient(app) as client:
        yield Api(services, client)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def uvicorn_server(app: FastAPI, **config: object) -> Iterator[int]:
    """The app under a real uvicorn server in a thread on a free loopback port (yielded)."""
    port = free_port()
    options: dict[str, object] = {"log_level": "warning", **config}
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, **options))  # type: ignore[arg-type]
    thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while not server.started:
            assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.05)
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=30)


@contextmanager
def live_service(
    tmp_path: Path, executor: Executor, **config: object
) -> Iterator[tuple[Services, int]]:
    """The service on a fresh SQLite file (dispatcher paused) under uvicorn: (services, port)."""
    settings = make_settings(f"sqlite:///{tmp_path / 'alec.db'}", tmp_path)
    services = Services(settings, executor=executor, paused=True)
    services.start()
    try:
        with uvicorn_server(create_app(settings, services=services), **config) as port:
            yield services, port
    finally:
        services.stop()
