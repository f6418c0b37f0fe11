"""Fixtures of the dashboard tests: a real `alec serve` on a free port with a fresh SQLite
database in tmp_path, and a submit token from `alec token create --role submit`.

What the browser tests need from outside Python — Node, frontend/node_modules (npm ci),
frontend/dist (npm run build) and Debian's Chromium — skips the test when missing, except
under CI=true, where a missing piece is a failure.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FRONTEND = REPO / "frontend"
CHROMIUM = Path(os.environ.get("ALEC_CHROMIUM", "/usr/bin/chromium"))


def require(ok: bool, why: str) -> None:
    """Skip without `ok`; under CI=true, fail instead."""
    if ok:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"{why} (CI=true: missing tooling is a failure, not a skip)")
    pytest.skip(why)


def alec_command() -> list[str]:
    """The `alec` CLI of this interpreter's environment."""
    exe = Path(sys.executable).with_name("alec")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("alec")
    require(found is not None, "the `alec` command is not installed (uv sync)")
    assert found is not None
    return [found]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class Tools:
    """Paths of what the dashboard tests run."""

    repo: Path
    node: str
    npm: str


@pytest.fixture
def npm_tools() -> Tools:
    """Node, npm and frontend/node_modules (what vitest needs)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    require(node is not None and npm is not None, "node/npm are not installed")
    require(
        (FRONTEND / "node_modules" / "vitest").is_dir(),
        "frontend/node_modules is missing (npm --prefix frontend ci)",
    )
    assert node is not None and npm is not None
    return Tools(REPO, node, npm)


@pytest.fixture
def browser_tools(npm_tools: Tools) -> Tools:
    """Also the build and Debian's Chromium (what the e2e test needs); it builds nothing."""
    require(
        (FRONTEND / "node_modules" / "playwright-core").is_dir(),
        "playwright-core is missing from frontend/node_modules (npm --prefix frontend ci)",
    )
    require(
        (FRONTEND / "dist" / "index.html").is_file(),
        "frontend/dist is missing (npm --prefix frontend run build)",
    )
    require(CHROMIUM.exists(), f"no Chromium at {CHROMIUM} (apt-get install -y chromium)")
    return npm_tools


@dataclass(frozen=True)
class Server:
    url: str
    token: str
    log: Path

    def output(self) -> str:
        return self.log.read_text(errors="replace")[-4000:]


def serve(tmp_path: Path, *extra: str, startup_s: float = 90) -> Iterator[Server]:
    """Run `alec serve` (plus `extra` arguments, e.g. `--import DIR`) with a fresh database
    in tmp_path, one worker (the machine is shared) and a submit token, until closed."""
    env = {
        **os.environ,
        "ALEC_DATABASE_URL": f"sqlite:///{(tmp_path / 'alec.db').as_posix()}",
        "ALEC_DATA_DIR": str(tmp_path),
        "ALEC_WORKERS": os.environ.get("ALEC_TEST_WORKERS", "1"),
        "PYTHONUNBUFFERED": "1",
    }
    alec = alec_command()
    made = subprocess.run(
        [*alec, "token", "create", "--role", "submit", "--name", "dashboard-e2e"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert made.returncode == 0, f"alec token create failed:\n{made.stdout}\n{made.stderr}"
    token = made.stdout.strip().splitlines()[-1].strip()
    port = free_port()
    log = tmp_path / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [*alec, "serve", "--host", "127.0.0.1", "--port", str(port), *extra],
            env=env,
            cwd=tmp_path,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    server = Server(url, token, log)
    try:
        deadline = time.monotonic() + startup_s
        while True:
            if proc.poll() is not None:
                pytest.fail(f"alec serve exited with {proc.returncode}:\n{server.output()}")
            try:
                with urllib.request.urlopen(f"{url}/healthz", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(
                    f"alec serve did not answer /healthz within {startup_s:.0f} s:\n"
                    f"{server.output()}"
                )
            time.sleep(0.25)
        yield server
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@pytest.fixture
def alec_server(tmp_path: Path) -> Iterator[Server]:
    """`alec serve` with a fresh database, one worker (the machine is shared), and a token."""
    yield from serve(tmp_path)


def run_browser_script(tools: Tools, name: str, server: Server, timeout_s: float) -> str:
    """Run tests/frontend/`name` (a playwright-core script) against `server`; its output, or
    a test failure with the output and the server's log."""
    shots = os.environ.get("ALEC_SCREENSHOTS", str(tools.repo / "artifacts" / "screenshots"))
    env = {
        **os.environ,
        "ALEC_URL": server.url,
        "ALEC_TOKEN": server.token,
        "ALEC_SCREENSHOTS": shots,
    }
    script = tools.repo / "tests" / "frontend" / name
    try:
        run = subprocess.run(
            [tools.node, str(script)],
            env=env,
            cwd=tools.repo,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        pytest.fail(
            f"{name} timed out after {timeout_s:.0f} s:\n{exc.stdout}\n{exc.stderr}\n"
            f"--- server log ---\n{server.output()}",
            pytrace=False,
        )
    if run.returncode != 0:
        pytest.fail(
            f"{name} exited with {run.returncode}:\n{run.stdout}\n{run.stderr}\n"
            f"--- server log ---\n{server.output()}",
            pytrace=False,
        )
    return run.stdout
