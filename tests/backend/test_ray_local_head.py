"""`alec serve` with `ALEC_EXECUTOR=ray` and no `RAY_ADDRESS` starts its own Ray head: every
listener of it (GCS, raylet, object manager, agents, workers, the server's own driver) is on
loopback, the experiment runs on it, and after a SIGKILL of the server the head's processes are
gone within 30 s."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import httpx
import pytest

from backend.ray_node import LOOPBACK_ONLY_ENV, session_members
from tests.backend.ray_procs import command_line, is_loopback, kill_session, listeners, wait_gone
from tests.backend.test_server_restart import (
    cli,
    free_port,
    kill_group,
    serve,
    submit,
    wait_healthy,
)

SPEC = {"preset": "ebii", "trials": 1, "steps": 2000, "period": 1000, "seed": 3}


def _watchdog(server_pid: int) -> int:
    """The pid (and session) of the watchdog the server started for its head."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and "backend.ray_node" in command_line(int(entry.name)):
            stat = (entry / "stat").read_text()
            if int(stat[stat.rindex(")") + 2 :].split()[1]) == server_pid:
                return int(entry.name)
    raise AssertionError("the server started no Ray head watchdog")


@pytest.mark.slow
def test_local_head_listens_on_loopback_only_and_dies_with_the_server(tmp_path: Path) -> None:
    port = free_port()
    env = {
        k: v
        for k, v in os.environ.items()
        # The executor's own path: it must set Ray up itself (tests/conftest.py sets these).
        if k not in {"RAY_ADDRESS", "RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH", *LOOPBACK_ONLY_ENV}
    }
    env |= {
        "ALEC_DATABASE_URL": f"sqlite:///{tmp_path / 'alec.db'}",
        "ALEC_PORT": str(port),
        "ALEC_EXECUTOR": "ray",
        "ALEC_WORKERS": "1",
        "ALEC_LIVE": "false",
    }
    token = cli("token", "create", "--role", "submit", env=env).stdout.strip().splitlines()[-1]
    base = f"http://127.0.0.1:{port}"
    proc = serve(env, tmp_path / "serve.log")
    sid = None
    try:
        wait_healthy(base, proc, timeout=180)  # the lifespan starts the head before serving
        sid = _watchdog(proc.pid)
        exp_id = submit(base, token, SPEC)
        deadline = time.monotonic() + 120
        while (e := httpx.get(f"{base}/api/experiments/{exp_id}").json())["status"] in {
            "queued",
            "running",
        }:
            assert time.monotonic() < deadline, "the experiment did not finish on the head"
            time.sleep(0.2)
        assert e["status"] == "completed", e["error"]

        head = session_members(sid)
        names = {command_line(p).split(" ")[0].rsplit("/", 1)[-1] for p in head}
        assert {"gcs_server", "raylet"} <= names, names
        found = listeners({proc.pid, *head})
        held = {command_line(pid).split(" ")[0].rsplit("/", 1)[-1] for _, _, pid in found}
        assert {"gcs_server", "raylet"} <= held, found  # not a vacuous check
        wide = [(a, p, command_line(pid)[:60]) for a, p, pid in found if not is_loopback(a)]
        assert not wide, f"listening beyond loopback: {wide}"
        temp_dir = Path(command_line(sid).split()[3])  # python -m backend.ray_node TEMP_DIR ...
        assert temp_dir.name.startswith("alec-ray-") and temp_dir.is_dir()

        os.kill(proc.pid, signal.SIGKILL)  # the server only: the head has a session of its own
        proc.wait(timeout=30)
        gone_after = wait_gone(sid, timeout=30)
        print(f"head gone {gone_after:.1f} s after the server's SIGKILL")
        assert not temp_dir.exists()
    finally:
        kill_group(proc)
        if sid is not None:
            kill_session(sid)
