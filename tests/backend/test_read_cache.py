"""Reads served from memory between writes (issue 16): the experiments list and one experiment
are the same bytes until the store is written, and show every write at once after it."""

from __future__ import annotations

from backend.store import PeriodRow
from tests.backend.helpers import Api

BODY = {"preset": "ebii", "trials": 2, "steps": 3000, "period": 1000, "seed": 1}


def _rows(period: int) -> list[PeriodRow]:
    return [PeriodRow(t, period, {"energy": 0.5, "reinforcement": 0.1}) for t in range(2)]


def test_list_and_experiment_show_each_write_and_nothing_stale(paused_api: Api) -> None:
    client, store = paused_api.client, paused_api.services.store
    exp_id = int(paused_api.create(BODY)["id"])  # type: ignore[call-overload]
    first = client.get("/api/experiments")
    assert first.status_code == 200 and first.headers["content-type"] == "application/json"
    assert client.get("/api/experiments").content == first.content  # from memory
    assert first.json()["data"][0]["periods_done"] == 0

    for period in range(3):
        store.record_event(exp_id, _rows(period), {}, range(2) if period == 2 else (), 10)
        listed = client.get("/api/experiments").json()
        one = client.get(f"/api/experiments/{exp_id}").json()
        assert listed["data"][0]["periods_done"] == one["periods_done"] == 2 * (period + 1)
    assert one["status"] == "completed" and one["progress"] == 1.0
    assert client.get(f"/api/experiments/{exp_id}").json() == one

    # a new experiment (a write) shows in the list at once; filters are their own entries
    second = int(paused_api.create({**BODY, "preset": "random"})["id"])  # type: ignore[call-overload]
    assert [e["id"] for e in client.get("/api/experiments").json()["data"]] == [second, exp_id]
    only = client.get("/api/experiments", params={"status": "completed"}).json()
    assert [e["id"] for e in only["data"]] == [exp_id] and only["count"] == 1
    assert client.head("/api/experiments").status_code == 200

    # deleting is a write too
    r = client.delete(f"/api/experiments/{second}", headers=paused_api.admin)
    assert r.status_code in (200, 204), r.text
    assert [e["id"] for e in client.get("/api/experiments").json()["data"]] == [exp_id]
    assert client.get(f"/api/experiments/{second}").status_code == 404


def test_concurrent_misses_make_a_body_once() -> None:
    """The readers a write leaves with a stale body wait for one computation of the new one;
    a failed computation fails its waiters and is tried again by the next request."""
    import asyncio
    import threading
    import time

    from backend.services import ResponseCache

    cache, calls = ResponseCache(), []

    def make() -> bytes:
        calls.append(threading.get_ident())
        time.sleep(0.2)
        return b"body"

    def fail() -> bytes:
        calls.append(0)
        time.sleep(0.1)
        raise RuntimeError("no")

    async def main() -> None:
        bodies = await asyncio.gather(*(cache.get_or_make(("k",), 1, make) for _ in range(20)))
        assert bodies == [b"body"] * 20 and len(calls) == 1
        assert await cache.get_or_make(("k",), 1, make) == b"body" and len(calls) == 1
        failed = await asyncio.gather(
            *(cache.get_or_make(("k",), 2, fail) for _ in range(5)), return_exceptions=True
        )
        assert all(isinstance(e, RuntimeError) for e in failed) and len(calls) == 2
        assert await cache.get_or_make(("k",), 2, make) == b"body" and len(calls) == 3

    asyncio.run(main())
