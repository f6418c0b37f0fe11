"""Settings every test process shares.

Starlette's TestClient sends `Host: testserver`. The service refuses Host names that are not
loopback while it listens on loopback (DNS rebinding, `ALEC_ALLOWED_HOSTS`); the in-process tests
name the TestClient's host as allowed. `tests/backend/test_hardening.py` checks the refusal with
settings that do not.

Ray reads its local-only switch and its authentication mode once, at import, and `RayExecutor`
sets them before it imports Ray to start its own loopback head (`backend.ray_node`). A test
process imports Ray once for all its tests, so it takes the same settings from the start, with one
token for the session: any in-process test may then start a loopback head, whatever ran before.
`tests/backend/test_ray_local_head.py` checks the executor's own path in a real `alec serve`.
"""

from __future__ import annotations

import atexit
import os
import secrets
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("ALEC_ALLOWED_HOSTS", "testserver")

if "RAY_AUTH_TOKEN_PATH" not in os.environ:
    _token_dir = Path(tempfile.mkdtemp(prefix="alec-test-ray-token-"))
    atexit.register(shutil.rmtree, _token_dir, ignore_errors=True)
    (_token_dir / "auth_token").write_text(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(_token_dir / "auth_token")
os.environ.setdefault("RAY_AUTH_MODE", "token")
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

# --- slow experiments on the idle core ----------------------------------------------------------
#
# The slow statistical tests (`tests/lab/test_learnability.py`, `test_world_properties.py`) need
# about 14 minutes of simulation, while the rest of the suite keeps only one of this machine's
# cores busy. A test module declares the experiments it reads with
# `pytest.mark.background(spec, …)`; once collection and deselection are done, every declared
# experiment of a selected test is submitted, in test order, to one spawned worker process, and
# the test reads its result with the `background_run` fixture. The runs are deterministic, so
# where they run changes nothing but the wall time.

from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing import get_context
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from lab.spec import ExperimentSpec

_pool: ProcessPoolExecutor | None = None
_futures: dict[str, Future[Any]] = {}


def _key(exp: ExperimentSpec) -> str:
    return exp.model_dump_json()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "background(*specs): experiments the test reads from `background_run`"
    )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests that read background experiments run last, so that the rest of the suite keeps the
    first core busy while the worker computes them."""
    items.sort(key=lambda item: item.get_closest_marker("background") is not None)


def pytest_collection_finish(session: pytest.Session) -> None:
    """Selection (-m, -k, paths) is final: start the experiments the selected tests need."""
    global _pool
    if session.config.option.collectonly:
        return
    specs = [s for item in session.items for m in item.iter_markers("background") for s in m.args]
    wanted = {_key(s): s for s in specs if _key(s) not in _futures}
    if not wanted:
        return
    from lab.results import run_experiment

    _pool = _pool or ProcessPoolExecutor(1, mp_context=get_context("spawn"))
    for key, spec in wanted.items():
        _futures[key] = _pool.submit(run_experiment, spec)


def pytest_sessionfinish(session: pytest.Session) -> None:
    """Stop the worker even mid-run (a session that ends early, e.g. with -x, does not wait)."""
    if _pool is not None:
        for proc in list(_pool._processes.values()):  # no public API to stop a running task
            proc.terminate()
        _pool.shutdown(wait=True, cancel_futures=True)


@pytest.fixture
def background_run() -> Callable[[ExperimentSpec], Any]:
    """spec → `lab.results.run_experiment(spec)`: (logs, checkpoints, throughput), computed in
    the background when the spec was declared with `pytest.mark.background`."""

    def result(exp: ExperimentSpec) -> Any:
        future = _futures.get(_key(exp))
        if future is None:  # not declared: run it here
            from lab.results import run_experiment

            return run_experiment(exp)
        return future.result()

    return result
