"""`alec serve --import`: a real server process on a fresh SQLite file answers before its imports
are stored, lists each imported experiment once it is, and names a bad file in one line (exit 2).

The import that is "still running" is made deterministic with a named pipe: the server's import
blocks reading it until the test writes the results file into it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from tests.backend.test_server_restart import free_port, kill_group, wait_healthy

RESULTS = Path(__file__).resolve().parents[2] / "results" / "gadanho2003-20x3000000"
FILES = ("random.json.gz", "ebii.json.gz")


def _env(tmp_path: Path, port: int) -> dict[str, str]:
    return {
        **os.environ,
        "ALEC_DATABASE_URL": f"sqlite:///{tmp_path / 'alec.db'}",
        "ALEC_DATA_DIR": str(tmp_path),
        "ALEC_PORT": str(port),
        "ALEC_WORKERS": "1",
        "ALEC_LIVE": "false",
    }


def _serve(tmp_path: Path, *imports: Path) -> tuple[subprocess.Popen[bytes], str, Path]:
    port, log = free_port(), tmp_path / "server.log"
    args = [a for p in imports for a in ("--import", str(p))]
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli.main", "serve", *args],
        env=_env(tmp_path, port),
        stdout=log.open("ab"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    return proc, f"http://127.0.0.1:{port}", log


def _names(base: str) -> list[str]:
    data = httpx.get(f"{base}/api/experiments", timeout=10).json()["data"]
    return sorted(e["name"] for e in data)


def _wait_for(base: str, n: int, timeout: float = 90) -> list[str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        names = _names(base)
        if len(names) >= n:
            return names
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n} experiments listed after {timeout:.0f} s")


def test_serve_answers_while_importing_and_lists_the_imports_as_they_arrive(tmp_path: Path) -> None:
    results = tmp_path / "gadanho2003-20x3000000"
    results.mkdir()
    first, late = results / "a.json.gz", results / "b.json.gz"  # imported in name order
    shutil.copy(RESULTS / FILES[0], first)
    os.mkfifo(late)  # the import of this one waits until the test writes into it
    proc, base, log = _serve(tmp_path, results)
    try:
        wait_healthy(base, proc)
        names = _wait_for(base, 1)
        assert names == ["random (gadanho2003-20x3000000)"]
        time.sleep(0.5)
        assert _names(base) == names, "the import is waiting for the pipe"
        assert httpx.get(f"{base}/healthz", timeout=5).status_code == 200

        def feed() -> None:
            with late.open("wb") as pipe:
                pipe.write((RESULTS / FILES[1]).read_bytes())

        writer = threading.Thread(target=feed, daemon=True)
        writer.start()
        assert _wait_for(base, 2) == [
            "ebii (gadanho2003-20x3000000)",
            "random (gadanho2003-20x3000000)",
        ]
        writer.join(timeout=10)
        listed = httpx.get(f"{base}/api/experiments", timeout=10).json()["data"]
        assert {e["status"] for e in listed} == {"completed"}
        assert proc.poll() is None
    finally:
        kill_group(proc)
    out = log.read_text()
    assert f"imported {first} as experiment 1" in out
    assert f"imported {late} as experiment 2" in out


def test_serve_stops_with_one_line_naming_a_bad_import_file(tmp_path: Path) -> None:
    results = tmp_path / "mine"
    results.mkdir()
    shutil.copy(RESULTS / FILES[0], results / "a.json.gz")
    bad = results / "b.json.gz"
    bad.write_bytes(b"not gzip")
    proc, _, log = _serve(tmp_path, results)
    try:
        code = proc.wait(timeout=120)
    finally:
        kill_group(proc)
    out = log.read_text()
    assert code == 2, out
    assert f"error: --import {bad}: " in out
    assert f"imported {results / 'a.json.gz'} as experiment 1" in out  # the one before it stays


def test_serve_refuses_a_missing_import_path_before_starting(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere"
    res = subprocess.run(
        [sys.executable, "-m", "cli.main", "serve", "--import", str(missing)],
        env=_env(tmp_path, free_port()),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert res.returncode == 2
    assert res.stderr == f"error: --import: no such file or directory {missing}\n"
    assert not (tmp_path / "alec.db").exists()


@pytest.fixture(autouse=True)
def _committed_results() -> None:
    if not all((RESULTS / f).is_file() for f in FILES):
        pytest.skip(f"no committed reproduction at {RESULTS}")
