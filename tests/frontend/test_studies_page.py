"""Issue 15's dashboard half in headless Chromium against a real `alec serve`: the Studies list
and a study's sortable table, per-indicator plot, heat maps and a search's objective over its
history with its best setting (tests/frontend/studies.mjs; screenshots
artifacts/screenshots/issue15-*.png)."""

from __future__ import annotations

from typing import Any

import pytest

from tests.frontend.conftest import Server, run_browser_script

pytestmark = pytest.mark.browser


def test_studies_pages(browser_tools: Any, alec_server: Server) -> None:
    print(run_browser_script(browser_tools, "studies.mjs", alec_server, 480))
