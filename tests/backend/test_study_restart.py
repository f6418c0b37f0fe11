"""A real `alec serve` SIGKILLed mid-study and started again on the same SQLite file: the study's
experiments resume from their checkpoints and complete with the results of uninterrupted runs;
a second study, cancelled after the restart, cancels every one of its experiments."""

from __future__ import annotations

import time
from pathlib import Path

import httpx
import pytest

from tests.backend.test_dispatch import reference
from tests.backend.test_server_restart import kill_group, serve, service_env, wait_healthy

STUDY = {
    "name": "resumed",
    "preset": "ebii",
    "trials": 2,
    "steps": 20_000,
    "period": 1000,
    "seed": 2,
    "axes": [{"path": "controller.qnet.temperature", "values": [0.05, 0.3]}],
    "permutations": 100,
}


@pytest.mark.slow
def test_study_resumes_after_a_kill_and_cancels_after_a_restart(tmp_path: Path) -> None:
    env, token, base, log = service_env(tmp_path)
    auth = {"Authorization": f"Bearer {token}"}
    proc = serve(env, log)
    try:
        wait_healthy(base, proc)
        first = httpx.post(f"{base}/api/studies", json=STUDY, headers=auth, timeout=30).json()
        second = httpx.post(
            f"{base}/api/studies", json={**STUDY, "name": "cancelled"}, headers=auth, timeout=30
        ).json()
        deadline = time.monotonic() + 120
        while httpx.get(f"{base}/api/studies/{first['id']}").json()["progress"] < 0.2:
            assert time.monotonic() < deadline, "no progress"
            time.sleep(0.05)
        kill_group(proc)

        proc = serve(env, log)
        wait_healthy(base, proc)
        r = httpx.post(f"{base}/api/studies/{second['id']}/cancel", headers=auth, timeout=30)
        assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
        for i in second["experiments"]:
            assert httpx.get(f"{base}/api/experiments/{i}").json()["status"] == "cancelled"
        deadline = time.monotonic() + 240
        while (s := httpx.get(f"{base}/api/studies/{first['id']}").json())["status"] != "completed":
            assert s["status"] in ("queued", "running"), s
            assert time.monotonic() < deadline, "did not complete after the restart"
            time.sleep(0.2)
        got = []
        for i in first["experiments"]:
            e = httpx.get(f"{base}/api/experiments/{i}").json()
            periods = {}
            for t in range(2):
                body = httpx.get(f"{base}/api/experiments/{i}/trials/{t}/periods").json()
                periods.update({(t, p["period"]): p["values"] for p in body["data"]})
            got.append((e["spec"], periods))
        assert [row["indicators"]["energy"]["n"] for row in s["settings"]] == [2, 2]
    finally:
        kill_group(proc)
    for spec, periods in got:
        assert periods == reference(spec)
