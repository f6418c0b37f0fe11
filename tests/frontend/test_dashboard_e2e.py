"""The dashboard end to end in headless Chromium against a real `alec serve`.

The browser part is `tests/frontend/e2e.mjs` (playwright-core driving Debian's Chromium): submit
through the form (a 422 shown next to its field first), progress to 100 % by server-sent
events, curves drawn on canvas, individual trials, the rule browser, the compare page, PNG and
CSV export. It builds nothing: `make setup-frontend` (npm ci + npm run build) comes first.
Screenshots of every page land in artifacts/screenshots/ (or $ALEC_SCREENSHOTS).
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.frontend.conftest import run_browser_script

pytestmark = pytest.mark.browser

TIMEOUT_S = 150


def test_dashboard_end_to_end(browser_tools: Any, alec_server: Any) -> None:
    print(run_browser_script(browser_tools, "e2e.mjs", alec_server, TIMEOUT_S))


def test_the_form_shows_each_fields_description_and_bounds(
    browser_tools: Any, alec_server: Any
) -> None:
    """The help text under a field is what the spec's docstring and bounds say (through the
    OpenAPI schema): `tests/frontend/form_help.mjs` reads it as rendered, e.g. the temperature's."""
    print(run_browser_script(browser_tools, "form_help.mjs", alec_server, 60))
