"""A real `alec serve` process killed with SIGKILL mid-experiment (workers and all) and
started again on the same SQLite file: the experiment resumes from its checkpoints and
completes with the results of an uninterrupted run. Also checks the CLI's token output."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.backend.test_dispatch import reference

SPEC = {"preset": "alec-ii", "trials": 2, "steps": 40_000, "period": 1000, "seed": 5}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cli(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )


def serve(env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "cli.main", "serve"],
        env=env,
        stdout=log.open("ab"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def wait_healthy(base: str, proc: subprocess.Popen[bytes], timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, "server exited"
        try:
            if httpx.get(f"{base}/healthz", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError("server did not come up")


def submit(base: str, token: str, spec: dict[str, object]) -> int:
    """POST an experiment to a running `alec serve`; its id."""
    r = httpx.post(
        f"{base}/api/experiments",
        json=spec,
        headers={"Authorization": f"Bearer {token}"},
        timeout=30,
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def kill_group(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def service_env(tmp_path: Path) -> tuple[dict[str, str], str, str, Path]:
    """`alec serve`'s environment on a fresh SQLite file (2 workers, batches of one trial), a
    submit token for it, its base URL and its log file."""
    port = free_port()
    env = {
        **os.environ,
        "ALEC_DATABASE_URL": f"sqlite:///{tmp_path / 'alec.db'}",
        "ALEC_PORT": str(port),
        "ALEC_WORKERS": "2",
        "ALEC_BATCH_SIZE": "1",
        "ALEC_LIVE": "false",  # the viser child is tested in tests/live
    }
    token = cli("token", "create", "--role", "submit", env=env).stdout.strip().splitlines()[-1]
    return env, token, f"http://127.0.0.1:{port}", tmp_path / "serve.log"


@pytest.mark.slow
def test_server_killed_and_restarted_completes_with_the_same_results(tmp_path: Path) -> None:
    env, token, base, log = service_env(tmp_path)
    assert token.startswith("alec_") and " " not in token
    proc = serve(env, log)
    try:
        wait_healthy(base, proc)
        exp_id = submit(base, token, SPEC)
        deadline = time.monotonic() + 120
        while httpx.get(f"{base}/api/experiments/{exp_id}").json()["progress"] < 0.3:
            assert time.monotonic() < deadline, "no progress"
            time.sleep(0.05)
        kill_group(proc)  # the server and its workers, mid-batch
        with pytest.raises(httpx.ConnectError):
            httpx.get(f"{base}/healthz", timeout=2)

        proc = serve(env, log)
        wait_healthy(base, proc)
        deadline = time.monotonic() + 180
        while (e := httpx.get(f"{base}/api/experiments/{exp_id}").json())["status"] == "running":
            assert time.monotonic() < deadline, "did not complete after the restart"
            time.sleep(0.2)
        assert e["status"] == "completed", e["error"]
        metrics = httpx.get(f"{base}/metrics").text
        resumed = re.search(r"^alec_periods_resumed_total (\d+)$", metrics, re.M)
        assert resumed is not None and int(resumed[1]) > 0  # from checkpoints, not from zero
        got = {}
        for t in range(2):
            body = httpx.get(f"{base}/api/experiments/{exp_id}/trials/{t}/periods").json()
            got.update({(t, p["period"]): p["values"] for p in body["data"]})
    finally:
        kill_group(proc)
    assert got == reference(e["spec"])
