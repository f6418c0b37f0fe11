"""Issue 18's dashboard half in headless Chromium, against a real `alec serve` that imported the
committed reproduction (results/gadanho2003-20x3000000: 20 experiments × 20 trials × 60
periods): exact seeds in the trials table and CSV, the rules CSV's columns, Finished and the rule
set from the event stream, compare's reasons and warnings in words, the list's filter counter,
/docs offline, no table overflow at 1280×800 and 1920×1080, honest verdicts and clipped bands,
the paper page, twenty curves and their tests, the paper-protocol preset. The browser part is
tests/frontend/watch_compare.mjs; screenshots go to artifacts/screenshots/issue18-*.png.
"""

from __future__ import annotations

import os
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.frontend.conftest import REPO, Server, alec_command, free_port

pytestmark = pytest.mark.browser

RESULTS = REPO / "results" / "gadanho2003-20x3000000"
TIMEOUT_S = 480


@pytest.fixture
def reproduction_server(tmp_path: Path) -> Iterator[Server]:
    """`alec serve --import` of the committed reproduction, with a submit token."""
    if not RESULTS.is_dir():
        pytest.skip(f"no committed reproduction at {RESULTS}")
    env = {
        **os.environ,
        "ALEC_DATABASE_URL": f"sqlite:///{(tmp_path / 'alec.db').as_posix()}",
        "ALEC_DATA_DIR": str(tmp_path),
        "ALEC_WORKERS": os.environ.get("ALEC_TEST_WORKERS", "1"),
        "PYTHONUNBUFFERED": "1",
    }
    alec = alec_command()
    made = subprocess.run(
        [*alec, "token", "create", "--role", "submit", "--name", "issue18"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    token = made.stdout.strip().splitlines()[-1].strip()
    port = free_port()
    log = tmp_path / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [*alec, "serve", "--host", "127.0.0.1", "--port", str(port), "--import", str(RESULTS)],
            env=env,
            cwd=tmp_path,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    server = Server(f"http://127.0.0.1:{port}", token, log)
    try:
        deadline = time.monotonic() + 180
        while True:
            if proc.poll() is not None:
                pytest.fail(f"alec serve exited with {proc.returncode}:\n{server.output()}")
            try:
                with urllib.request.urlopen(f"{server.url}/healthz", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"alec serve did not answer within 180 s:\n{server.output()}")
            time.sleep(0.25)
        yield server
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def test_watch_and_compare(browser_tools: Any, reproduction_server: Server) -> None:
    repo = browser_tools.repo
    env = {
        **os.environ,
        "ALEC_URL": reproduction_server.url,
        "ALEC_TOKEN": reproduction_server.token,
        "ALEC_SCREENSHOTS": os.environ.get(
            "ALEC_SCREENSHOTS", str(repo / "artifacts" / "screenshots")
        ),
    }
    script = repo / "tests" / "frontend" / "watch_compare.mjs"
    try:
        run = subprocess.run(
            [browser_tools.node, str(script)],
            env=env,
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        pytest.fail(
            f"watch_compare.mjs timed out after {TIMEOUT_S} s:\n{exc.stdout}\n{exc.stderr}\n"
            f"--- server log ---\n{reproduction_server.output()}",
            pytrace=False,
        )
    if run.returncode != 0:
        pytest.fail(
            f"watch_compare.mjs exited with {run.returncode}:\n{run.stdout}\n{run.stderr}\n"
            f"--- server log ---\n{reproduction_server.output()}",
            pytrace=False,
        )
    print(run.stdout)
