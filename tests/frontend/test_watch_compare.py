"""Issue 18's dashboard half in headless Chromium, against a real `alec serve` that imported the
committed reproduction (results/gadanho2003-20x3000000: 20 experiments × 20 trials × 60
periods): exact seeds in the trials table and CSV, the rules CSV's columns, Finished and the rule
set from the event stream, compare's reasons and warnings in words, the list's filter counter,
/docs offline, no table overflow at 1280×800 and 1920×1080, honest verdicts and clipped bands,
the paper page, twenty curves and their tests, the paper-protocol preset. The browser part is
tests/frontend/watch_compare.mjs; screenshots go to artifacts/screenshots/issue18-*.png.
"""

from __future__ import annotations

import json
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.frontend.conftest import REPO, Server, run_browser_script, serve

pytestmark = pytest.mark.browser

RESULTS = REPO / "results" / "gadanho2003-20x3000000"
TIMEOUT_S = 480


@pytest.fixture
def reproduction_server(tmp_path: Path) -> Iterator[Server]:
    """`alec serve --import` of the committed reproduction, with a submit token."""
    if not RESULTS.is_dir():
        pytest.skip(f"no committed reproduction at {RESULTS}")
    for server in serve(tmp_path, "--import", str(RESULTS), startup_s=180):
        # `alec serve` answers first and imports in the background: wait for all of them.
        expected = len(list(RESULTS.glob("*.json.gz")))
        deadline = time.monotonic() + 180
        while True:
            with urllib.request.urlopen(f"{server.url}/api/experiments?limit=1") as r:
                if json.load(r)["count"] >= expected:
                    break
            assert time.monotonic() < deadline, f"the imports did not arrive:\n{server.output()}"
            time.sleep(0.25)
        yield server


def test_watch_and_compare(browser_tools: Any, reproduction_server: Server) -> None:
    print(run_browser_script(browser_tools, "watch_compare.mjs", reproduction_server, TIMEOUT_S))
