"""50 concurrent readers against a real uvicorn while the dispatcher writes: no errors (no
'database is locked'), every response well-formed, nothing lost."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import uvicorn

from backend.executors import LocalExecutor
from backend.main import create_app
from backend.services import Services
from tests.backend.helpers import add_token, make_settings
from tests.backend.test_dispatch import reference
from tests.backend.test_server_restart import free_port


class LiveServer:
    def __init__(self, services: Services) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        config = uvicorn.Config(
            create_app(services.settings, services=services),
            host="127.0.0.1",
            port=self.port,
            log_level="warning",
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)


@pytest.fixture
def live(db_url: str, tmp_path: Path, executor: LocalExecutor) -> Iterator[LiveServer]:
    settings = make_settings(db_url, tmp_path, batch_size=1)
    services = Services(settings, executor=executor)
    services.start()
    try:
        with LiveServer(services) as server:
            yield server
    finally:
        services.stop()


SPEC = {"preset": "ebii", "trials": 2, "steps": 30_000, "period": 1000, "seed": 9}


async def _reader(
    client: httpx.AsyncClient, exp_id: int, stop: asyncio.Event, errors: list[str], count: list[int]
) -> None:
    paths = [
        f"/api/experiments/{exp_id}",
        f"/api/experiments/{exp_id}/curves",
        f"/api/experiments/{exp_id}/trials/0/periods",
        "/api/experiments?limit=5",
        f"/api/experiments/{exp_id}/summary",
    ]
    i = 0
    while not stop.is_set() and count[0] < 20_000:
        r = await client.get(paths[i % len(paths)])
        i += 1
        count[0] += 1
        if r.status_code != 200:
            errors.append(f"{r.status_code} {r.text[:200]}")


def test_fifty_readers_while_the_dispatcher_writes(live: LiveServer) -> None:
    services_store = None

    async def main() -> tuple[list[str], int, dict[str, object]]:
        limits = httpx.Limits(max_connections=60)
        async with httpx.AsyncClient(base_url=live.base, timeout=60, limits=limits) as client:
            app_services = live.server.config.app.state.services  # type: ignore[attr-defined]
            token = add_token(app_services.store, "submit")
            r = await client.post(
                "/api/experiments", json=SPEC, headers={"Authorization": f"Bearer {token}"}
            )
            assert r.status_code == 201, r.text
            exp_id = r.json()["id"]
            stop, errors, count = asyncio.Event(), [], [0]
            readers = [
                asyncio.create_task(_reader(client, exp_id, stop, errors, count)) for _ in range(50)
            ]
            deadline = time.monotonic() + 180
            while True:
                e = (await client.get(f"/api/experiments/{exp_id}")).json()
                if e["status"] != "running" and e["status"] != "queued":
                    break
                assert time.monotonic() < deadline
                await asyncio.sleep(0.2)
            during = count[0]  # reads completed while the dispatcher was writing
            stop.set()
            await asyncio.gather(*readers)
            return errors, during, e

    errors, during, final = asyncio.run(main())
    del services_store
    assert errors == []
    assert final["status"] == "completed"
    # The readers really overlapped the writes: at least one read per reader, on average,
    # completed before the run finished (a count, not a speed: it holds on a loaded machine).
    assert during >= 50
    store = live.server.config.app.state.services.store  # type: ignore[attr-defined]
    rows = store.period_results_raw(final["id"])
    assert len(rows) == 2 * 30
    got = {(t, p): v for t, p, v in rows}
    assert got == reference(final["spec"])
